//! Parameter and data values, and their encoding as [`RawValue`] trees.
//!
//! One owned [`Value`] type serves parameters (`sigma = 2.0`,
//! `threshold = { fraction_of_max = 0.9 }`) and the non-image data on
//! edges (paths, tables). It crosses the ABI as a borrowed tree of
//! [`RawValue`]s that [`encode`] builds and [`decode`] reads back.

use crate::abi::{value_kind, RawStr, RawValue};

/// A parameter or data value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// `true` / `false`.
    Bool(bool),
    /// A 64-bit integer.
    Int(i64),
    /// A 64-bit float.
    Float(f64),
    /// A string.
    Str(String),
    /// A list.
    List(Vec<Value>),
    /// Named entries, in order.
    Table(Vec<(String, Value)>),
}

impl Value {
    /// The float, also for an integer.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Float(f) => Some(*f),
            Value::Int(i) => Some(*i as f64),
            _ => None,
        }
    }

    /// The integer (also a float with an integral value).
    pub fn as_i64(&self) -> Option<i64> {
        match self {
            Value::Int(i) => Some(*i),
            Value::Float(f) if f.fract() == 0.0 && f.abs() < 9.0e15 => Some(*f as i64),
            _ => None,
        }
    }

    /// The boolean.
    pub fn as_bool(&self) -> Option<bool> {
        match self {
            Value::Bool(b) => Some(*b),
            _ => None,
        }
    }

    /// The string.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }

    /// The list items.
    pub fn as_list(&self) -> Option<&[Value]> {
        match self {
            Value::List(items) => Some(items),
            _ => None,
        }
    }

    /// The table entries.
    pub fn as_table(&self) -> Option<&[(String, Value)]> {
        match self {
            Value::Table(entries) => Some(entries),
            _ => None,
        }
    }

    /// A table entry by key.
    pub fn get(&self, key: &str) -> Option<&Value> {
        self.as_table()?.iter().find(|(k, _)| k == key).map(|(_, v)| v)
    }

    /// A short name of the value's type for messages.
    pub fn type_name(&self) -> &'static str {
        match self {
            Value::Bool(_) => "bool",
            Value::Int(_) => "int",
            Value::Float(_) => "float",
            Value::Str(_) => "string",
            Value::List(_) => "list",
            Value::Table(_) => "table",
        }
    }

    /// The value's type as TOML names it (`boolean`, `integer`, `float`,
    /// `string`, `array`, `table`): what a pipeline author wrote.
    pub fn toml_type_name(&self) -> &'static str {
        match self {
            Value::Bool(_) => "boolean",
            Value::Int(_) => "integer",
            Value::Float(_) => "float",
            Value::Str(_) => "string",
            Value::List(_) => "array",
            Value::Table(_) => "table",
        }
    }

    /// The value as JSON text.
    pub fn to_json(&self) -> String {
        let mut out = String::new();
        crate::json::json_value(&mut out, self);
        out
    }
}

impl std::fmt::Display for Value {
    /// TOML-like rendering, as a user writes the value in a pipeline.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Bool(b) => write!(f, "{b}"),
            Value::Int(i) => write!(f, "{i}"),
            Value::Float(x) => f.write_str(&crate::schema::format_float(*x)),
            Value::Str(s) => write!(f, "\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\"")),
            Value::List(items) => {
                f.write_str("[")?;
                for (i, item) in items.iter().enumerate() {
                    if i > 0 {
                        f.write_str(", ")?;
                    }
                    write!(f, "{item}")?;
                }
                f.write_str("]")
            }
            Value::Table(entries) => {
                f.write_str("{ ")?;
                for (i, (k, v)) in entries.iter().enumerate() {
                    if i > 0 {
                        f.write_str(", ")?;
                    }
                    write!(f, "{k} = {v}")?;
                }
                f.write_str(" }")
            }
        }
    }
}

impl From<f64> for Value {
    fn from(v: f64) -> Self {
        Value::Float(v)
    }
}
impl From<i64> for Value {
    fn from(v: i64) -> Self {
        Value::Int(v)
    }
}
impl From<i32> for Value {
    fn from(v: i32) -> Self {
        Value::Int(v.into())
    }
}
impl From<bool> for Value {
    fn from(v: bool) -> Self {
        Value::Bool(v)
    }
}
impl From<&str> for Value {
    fn from(v: &str) -> Self {
        Value::Str(v.to_string())
    }
}
impl From<String> for Value {
    fn from(v: String) -> Self {
        Value::Str(v)
    }
}
impl From<Vec<Value>> for Value {
    fn from(v: Vec<Value>) -> Self {
        Value::List(v)
    }
}

/// A [`RawValue`] tree borrowing from a [`Value`]; keep it alive while the
/// raw root is in use.
#[derive(Debug)]
pub struct Encoded<'a> {
    root: RawValue,
    _lists: Vec<Box<[RawValue]>>,
    _keys: Vec<Box<[RawStr]>>,
    _borrow: std::marker::PhantomData<&'a Value>,
}

impl Encoded<'_> {
    /// The root of the tree.
    pub fn raw(&self) -> &RawValue {
        &self.root
    }
}

/// Encodes a value for a call across the ABI.
pub fn encode(value: &Value) -> Encoded<'_> {
    let mut lists = Vec::new();
    let mut keys = Vec::new();
    let root = encode_into(value, &mut lists, &mut keys);
    Encoded {
        root,
        _lists: lists,
        _keys: keys,
        _borrow: std::marker::PhantomData,
    }
}

fn encode_into(value: &Value, lists: &mut Vec<Box<[RawValue]>>, keys: &mut Vec<Box<[RawStr]>>) -> RawValue {
    let mut raw = RawValue::none();
    match value {
        Value::Bool(b) => {
            raw.kind = value_kind::BOOL;
            raw.int = i64::from(*b);
        }
        Value::Int(i) => {
            raw.kind = value_kind::INT;
            raw.int = *i;
        }
        Value::Float(f) => {
            raw.kind = value_kind::FLOAT;
            raw.float = *f;
        }
        Value::Str(s) => {
            raw.kind = value_kind::STR;
            raw.text = RawStr::borrow(s);
        }
        Value::List(items) => {
            let encoded: Box<[RawValue]> = items.iter().map(|v| encode_into(v, lists, keys)).collect();
            raw.kind = value_kind::LIST;
            raw.len = encoded.len();
            raw.items = encoded.as_ptr();
            lists.push(encoded);
        }
        Value::Table(entries) => {
            let encoded: Box<[RawValue]> = entries.iter().map(|(_, v)| encode_into(v, lists, keys)).collect();
            let names: Box<[RawStr]> = entries.iter().map(|(k, _)| RawStr::borrow(k)).collect();
            raw.kind = value_kind::TABLE;
            raw.len = encoded.len();
            raw.items = encoded.as_ptr();
            raw.keys = names.as_ptr();
            lists.push(encoded);
            keys.push(names);
        }
    }
    raw
}

/// Deepest nesting [`decode`] accepts.
pub const MAX_DEPTH: usize = 64;

/// Reads a [`RawValue`] tree into an owned value. `IMAGE` and `NONE` nodes
/// are errors: images are read through the image views instead.
///
/// # Safety
/// Every pointer in the tree must be valid for the lengths it states.
pub unsafe fn decode(raw: &RawValue) -> Result<Value, String> {
    // SAFETY: forwarded to the caller's guarantee.
    unsafe { decode_at(raw, 0) }
}

unsafe fn decode_at(raw: &RawValue, depth: usize) -> Result<Value, String> {
    if depth > MAX_DEPTH {
        return Err(format!("value nested deeper than {MAX_DEPTH} levels"));
    }
    let items = || -> &[RawValue] {
        if raw.len == 0 || raw.items.is_null() {
            &[]
        } else {
            // SAFETY: the caller guarantees `items` holds `len` values.
            unsafe { std::slice::from_raw_parts(raw.items, raw.len) }
        }
    };
    Ok(match raw.kind {
        value_kind::BOOL => Value::Bool(raw.int != 0),
        value_kind::INT => Value::Int(raw.int),
        value_kind::FLOAT => Value::Float(raw.float),
        value_kind::STR => {
            // SAFETY: the caller guarantees `text` is readable.
            let bytes = unsafe { raw.text.as_bytes() };
            Value::Str(String::from_utf8(bytes.to_vec()).map_err(|_| "string is not UTF-8".to_string())?)
        }
        value_kind::LIST => Value::List(
            items()
                .iter()
                // SAFETY: same tree, same guarantee.
                .map(|v| unsafe { decode_at(v, depth + 1) })
                .collect::<Result<_, _>>()?,
        ),
        value_kind::TABLE => {
            if raw.len > 0 && raw.keys.is_null() {
                return Err("table without keys".to_string());
            }
            let names: &[RawStr] = if raw.len == 0 {
                &[]
            } else {
                // SAFETY: the caller guarantees `keys` holds `len` strings.
                unsafe { std::slice::from_raw_parts(raw.keys, raw.len) }
            };
            let mut entries = Vec::with_capacity(raw.len);
            for (name, v) in names.iter().zip(items()) {
                // SAFETY: same tree, same guarantee.
                let key = String::from_utf8(unsafe { name.as_bytes() }.to_vec())
                    .map_err(|_| "table key is not UTF-8".to_string())?;
                // SAFETY: same tree, same guarantee.
                entries.push((key, unsafe { decode_at(v, depth + 1) }?));
            }
            Value::Table(entries)
        }
        value_kind::NONE => return Err("missing value".to_string()),
        value_kind::IMAGE => return Err("an image where a value was expected".to_string()),
        other => return Err(format!("unknown value kind {other}")),
    })
}

#[cfg(test)]
mod tests {

    #[test]
    fn values_write_as_json_for_path_files() {
        let v = Value::Table(vec![
            ("status".into(), Value::Str("re\"ached".into())),
            (
                "points".into(),
                Value::List(vec![Value::List(vec![Value::Int(1), Value::Int(-2)])]),
            ),
            ("length".into(), Value::Float(2.0)),
            ("nan".into(), Value::Float(f64::NAN)),
            ("ok".into(), Value::Bool(true)),
        ]);
        assert_eq!(
            v.to_json(),
            r#"{"status":"re\"ached","points":[[1,-2]],"length":2.0,"nan":null,"ok":true}"#
        );
    }
    use super::*;

    #[test]
    fn encode_decode_round_trip() {
        let v = Value::Table(vec![
            ("a".into(), Value::Float(0.5)),
            (
                "b".into(),
                Value::List(vec![Value::Int(3), Value::Str("x".into()), Value::Bool(true)]),
            ),
            ("c".into(), Value::Table(vec![])),
        ]);
        let enc = encode(&v);
        // SAFETY: `enc` borrows `v`, both alive here.
        let back = unsafe { decode(enc.raw()) }.unwrap();
        assert_eq!(back, v);
    }

    #[test]
    fn display_reads_like_toml() {
        let v = Value::Table(vec![("fraction_of_max".into(), Value::Float(0.9))]);
        assert_eq!(v.to_string(), "{ fraction_of_max = 0.9 }");
        assert_eq!(Value::List(vec![3.into(), 4.into()]).to_string(), "[3, 4]");
    }
}
