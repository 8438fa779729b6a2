//! What is wrong with a value ([`ParamError`]), and the one check of a
//! value against its declaration ([`check_value`]).

use crate::schema::{format_float, ChoiceVariant, ParamSpec, ParamType};
use crate::se::{SeError, StructuringElement};
use crate::value::Value;

/// Where inside a parameter's value a problem lies, so that the host can
/// point at it (an item of a list, the key or the value of `{ key = v }`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Location {
    /// The whole value.
    Whole,
    /// Item `i` of a list.
    Item(usize),
    /// The key of a one-entry table (`{ key = v }`).
    Key,
    /// The value of a one-entry table.
    Entry,
}

/// What is wrong with a parameter value.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Violation {
    /// The value has the wrong type: `expected` is a phrase (`a number`),
    /// `found` the TOML type name of what was written.
    WrongType {
        /// What the parameter takes.
        expected: &'static str,
        /// The TOML type of the value given.
        found: &'static str,
    },
    /// NaN or an infinity.
    NotFinite {
        /// The value given.
        value: f64,
    },
    /// A number outside the declared range (also an even number where only
    /// odd ones are allowed).
    OutOfRange {
        /// The value as written back (`-1.0`).
        value: String,
    },
    /// A value outside a declared set (an enum name, an allowed integer).
    NotAllowed {
        /// The value as written back (`"reflect_101"`, `6`).
        value: String,
    },
    /// An item of a float list outside the declared range.
    ItemOutOfRange {
        /// The item as written back.
        value: String,
    },
    /// An empty list.
    EmptyList,
    /// A list of the wrong length.
    WrongLength {
        /// The number of items the parameter takes.
        expected: usize,
        /// The number given.
        found: usize,
    },
    /// An invalid structuring element.
    StructuringElement(SeError),
    /// A choice variant that carries a value, written without one.
    ChoiceNeedsValue {
        /// The variant.
        variant: String,
    },
    /// A choice variant without a value, written with one.
    ChoiceTakesNoValue {
        /// The variant.
        variant: String,
    },
    /// A bare string that names no variant.
    UnknownVariant {
        /// What was written.
        given: String,
    },
    /// A one-entry table whose key names no variant.
    NoSuchVariant {
        /// The key written.
        key: String,
    },
    /// The value of a choice variant outside the variant's range (which
    /// [`ParamError::allowed`] states).
    VariantValueOutOfRange {
        /// The variant.
        variant: String,
        /// The value given.
        value: f64,
    },
    /// A required parameter was not given.
    Missing,
    /// The operator has no parameter of this name.
    Unknown,
    /// A rule between parameters, or one the schema cannot express; the
    /// message says everything.
    Invalid(String),
}

/// A parameter value refused by its declaration (or by a rule between
/// parameters). `Display` is the message users see.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamError {
    /// The parameter (or, for a rule about which inputs are connected, the
    /// input port) the problem is about.
    pub param: String,
    /// Where in its value.
    pub location: Location,
    /// What is wrong.
    pub violation: Violation,
    /// The parameter's constraint as a phrase (`0.0 < sigma <= 1000.0`,
    /// `one of "a", "b"`), when it has one.
    pub allowed: Option<String>,
}

impl ParamError {
    /// A problem with the whole value of `spec`'s parameter.
    pub fn new(spec: &ParamSpec, violation: Violation) -> Self {
        Self::at(spec, Location::Whole, violation)
    }

    /// A problem at `location` inside the value of `spec`'s parameter.
    pub fn at(spec: &ParamSpec, location: Location, violation: Violation) -> Self {
        ParamError {
            param: spec.name.clone(),
            location,
            violation,
            allowed: spec.ty.describe_constraint(&spec.name),
        }
    }

    /// A rule of the operator's own, about parameter `param`, with the whole
    /// message (for [`Params::check`](crate::Params::check)).
    pub fn invalid(param: &str, message: impl Into<String>) -> Self {
        ParamError {
            param: param.to_string(),
            location: Location::Whole,
            violation: Violation::Invalid(message.into()),
            allowed: None,
        }
    }
}

impl std::fmt::Display for ParamError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let p = &self.param;
        match &self.violation {
            Violation::WrongType { expected, found } => {
                write!(
                    f,
                    "parameter `{p}` must be {expected}, found {} {found}",
                    article(found)
                )
            }
            Violation::NotFinite { value } => {
                write!(f, "parameter `{p}` must be a finite number, found {value}")
            }
            Violation::OutOfRange { value } => write!(f, "parameter `{p}` = {value} is out of range"),
            Violation::NotAllowed { value } => write!(f, "parameter `{p}` cannot be {value}"),
            Violation::ItemOutOfRange { value } => write!(f, "an item of `{p}` is out of range: {value}"),
            Violation::EmptyList => write!(f, "parameter `{p}` is an empty list"),
            Violation::WrongLength { expected, found } => write!(
                f,
                "parameter `{p}` takes {expected} {}, found {found}",
                if *expected == 1 { "value" } else { "values" }
            ),
            Violation::StructuringElement(e) => write!(f, "parameter `{p}`: {e}"),
            Violation::ChoiceNeedsValue { variant } => {
                write!(f, "`{variant}` needs a value: write {{ {variant} = <number> }}")
            }
            Violation::ChoiceTakesNoValue { variant } => {
                write!(f, "`{variant}` takes no value: write \"{variant}\"")
            }
            Violation::UnknownVariant { given } => write!(f, "parameter `{p}` cannot be \"{given}\""),
            Violation::NoSuchVariant { key } => write!(f, "parameter `{p}` has no variant `{key}`"),
            Violation::VariantValueOutOfRange { variant, value, .. } => {
                write!(f, "`{variant}` = {value} is out of range")
            }
            Violation::Missing => write!(f, "parameter `{p}` is required"),
            Violation::Unknown => write!(f, "there is no parameter `{p}`"),
            Violation::Invalid(message) => f.write_str(message),
        }
    }
}

impl std::error::Error for ParamError {}

impl From<ParamError> for crate::OpError {
    fn from(e: ParamError) -> Self {
        crate::OpError::invalid_param(e.to_string())
    }
}

/// `a` or `an` before `word`.
pub(crate) fn article(word: &str) -> &'static str {
    match word.as_bytes().first() {
        Some(b'a' | b'e' | b'i' | b'o' | b'u') => "an",
        _ => "a",
    }
}

/// Checks one value against its parameter's declaration and returns it in
/// canonical form (integers given for a float become floats, an enum name
/// written as a bare `true` or `3` becomes a string, a choice becomes a
/// one-entry table of a float).
///
/// This is the one check of parameter values: the host's validator calls it
/// (on the schema the plugin sent), the in-process test harness calls it,
/// and every operator's decoding calls it again on what it receives. Paths
/// are only type-checked here; the host resolves them and checks the file
/// system.
pub fn check_value(spec: &ParamSpec, value: &Value) -> Result<Value, ParamError> {
    let wrong_type = |expected: &'static str, found: &Value, location: Location| {
        ParamError::at(
            spec,
            location,
            Violation::WrongType {
                expected,
                found: found.toml_type_name(),
            },
        )
    };
    match &spec.ty {
        ParamType::Bool => match value {
            Value::Bool(b) => Ok(Value::Bool(*b)),
            other => Err(wrong_type("a boolean", other, Location::Whole)),
        },
        ParamType::Int {
            min,
            max,
            allowed,
            odd,
        } => {
            let Value::Int(i) = *value else {
                return Err(wrong_type("an integer", value, Location::Whole));
            };
            if !allowed.is_empty() && !allowed.contains(&i) {
                return Err(ParamError::new(
                    spec,
                    Violation::NotAllowed { value: i.to_string() },
                ));
            }
            let outside = min.is_some_and(|m| i < m) || max.is_some_and(|m| i > m);
            if outside || (*odd && i % 2 == 0) {
                return Err(ParamError::new(
                    spec,
                    Violation::OutOfRange { value: i.to_string() },
                ));
            }
            Ok(Value::Int(i))
        }
        ParamType::Float {
            min,
            max,
            min_exclusive,
            max_exclusive,
        } => {
            let x = number(value).ok_or_else(|| wrong_type("a number", value, Location::Whole))?;
            if !x.is_finite() {
                return Err(ParamError::new(spec, Violation::NotFinite { value: x }));
            }
            let below = min.is_some_and(|m| if *min_exclusive { x <= m } else { x < m });
            let above = max.is_some_and(|m| if *max_exclusive { x >= m } else { x > m });
            if below || above {
                return Err(ParamError::new(
                    spec,
                    Violation::OutOfRange {
                        value: format_float(x),
                    },
                ));
            }
            Ok(Value::Float(x))
        }
        ParamType::Str => match value {
            Value::Str(s) => Ok(Value::Str(s.clone())),
            other => Err(wrong_type("a string", other, Location::Whole)),
        },
        ParamType::Enum(names) => {
            // A bare `true` or `3` names the enum value "true" or "3"
            // (command-line values are read as TOML first).
            let literal = match value {
                Value::Bool(b) => Some(b.to_string()),
                Value::Int(i) => Some(i.to_string()),
                _ => None,
            };
            let s = match (&literal, value) {
                (_, Value::Str(s)) => s.as_str(),
                (Some(l), _) if names.contains(l) => l.as_str(),
                _ => return Err(wrong_type("a string", value, Location::Whole)),
            };
            if names.iter().any(|n| n == s) {
                Ok(Value::Str(s.to_string()))
            } else {
                Err(ParamError::new(
                    spec,
                    Violation::NotAllowed {
                        value: format!("\"{s}\""),
                    },
                ))
            }
        }
        ParamType::StructuringElement => StructuringElement::parse(value)
            .map(|_| value.clone())
            .map_err(|e| ParamError::new(spec, Violation::StructuringElement(e))),
        ParamType::Point => match value {
            Value::List(items) if items.len() == 2 => match (&items[0], &items[1]) {
                (Value::Int(x), Value::Int(y)) => Ok(Value::List(vec![Value::Int(*x), Value::Int(*y)])),
                _ => Err(wrong_type("a point [x, y] of integers", value, Location::Whole)),
            },
            other => Err(wrong_type("a point [x, y] of integers", other, Location::Whole)),
        },
        ParamType::FloatList { min, max, len } => {
            let Value::List(items) = value else {
                return Err(wrong_type("a list of numbers", value, Location::Whole));
            };
            if items.is_empty() {
                return Err(ParamError::new(spec, Violation::EmptyList));
            }
            let mut out = Vec::with_capacity(items.len());
            for (i, item) in items.iter().enumerate() {
                let x =
                    number(item).ok_or_else(|| wrong_type("a list of numbers", item, Location::Item(i)))?;
                if !x.is_finite() || min.is_some_and(|m| x < m) || max.is_some_and(|m| x > m) {
                    return Err(ParamError::at(
                        spec,
                        Location::Item(i),
                        Violation::ItemOutOfRange {
                            value: format!("{x}"),
                        },
                    ));
                }
                out.push(Value::Float(x));
            }
            match len {
                Some(n) if *n != out.len() => Err(ParamError::new(
                    spec,
                    Violation::WrongLength {
                        expected: *n,
                        found: out.len(),
                    },
                )),
                _ => Ok(Value::List(out)),
            }
        }
        ParamType::InputPath | ParamType::OutputPath => match value {
            Value::Str(s) => Ok(Value::Str(s.clone())),
            other => Err(wrong_type("a file path", other, Location::Whole)),
        },
        ParamType::Choice(variants) => check_choice(spec, variants, value),
    }
}

fn number(v: &Value) -> Option<f64> {
    match *v {
        Value::Int(i) => Some(i as f64),
        Value::Float(f) => Some(f),
        _ => None,
    }
}

fn check_choice(spec: &ParamSpec, variants: &[ChoiceVariant], value: &Value) -> Result<Value, ParamError> {
    match value {
        Value::Str(s) => match variants.iter().find(|v| &v.name == s) {
            Some(v) if v.value.is_none() => Ok(Value::Str(s.clone())),
            Some(_) => Err(ParamError::new(
                spec,
                Violation::ChoiceNeedsValue { variant: s.clone() },
            )),
            None => Err(ParamError::new(
                spec,
                Violation::UnknownVariant { given: s.clone() },
            )),
        },
        Value::Table(entries) if entries.len() == 1 => {
            let (key, inner) = &entries[0];
            let Some(variant) = variants.iter().find(|v| &v.name == key) else {
                return Err(ParamError::at(
                    spec,
                    Location::Key,
                    Violation::NoSuchVariant { key: key.clone() },
                ));
            };
            let Some((lo, hi)) = variant.value else {
                return Err(ParamError::new(
                    spec,
                    Violation::ChoiceTakesNoValue {
                        variant: variant.name.clone(),
                    },
                ));
            };
            let x = number(inner).ok_or_else(|| {
                ParamError::at(
                    spec,
                    Location::Entry,
                    Violation::WrongType {
                        expected: "a number",
                        found: inner.toml_type_name(),
                    },
                )
            })?;
            if !x.is_finite() || lo.is_some_and(|m| x < m) || hi.is_some_and(|m| x > m) {
                let mut e = ParamError::at(
                    spec,
                    Location::Entry,
                    Violation::VariantValueOutOfRange {
                        variant: variant.name.clone(),
                        value: x,
                    },
                );
                e.allowed = Some(describe_variant_range(&variant.name, lo, hi));
                return Err(e);
            }
            Ok(Value::Table(vec![(variant.name.clone(), Value::Float(x))]))
        }
        other => Err(ParamError::new(
            spec,
            Violation::WrongType {
                expected: "a variant name or a one-entry table",
                found: other.toml_type_name(),
            },
        )),
    }
}

fn describe_variant_range(name: &str, lo: Option<f64>, hi: Option<f64>) -> String {
    match (lo, hi) {
        (Some(a), Some(b)) => format!("{a} <= {name} <= {b}"),
        (Some(a), None) => format!("{name} >= {a}"),
        (None, Some(b)) => format!("{name} <= {b}"),
        (None, None) => "finite".to_string(),
    }
}
