//! Typed parameters, declared once.
//!
//! An operator declares its parameters as one Rust struct with
//! [`params!`](crate::params!): each field's type, default, constraint, unit
//! and doc line. Everything else is derived from that declaration:
//!
//! * the schema the host reads ([`Params::specs`], sent across the ABI as
//!   part of the operator's JSON schema);
//! * the check of each value ([`check_value`]), one function that the host's
//!   validator, the in-process test harness and the operator's own decoding
//!   all call, so they cannot disagree about what is valid;
//! * the decoded struct that [`Operator::run`](crate::Operator::run)
//!   receives, with enums as Rust enums and the structuring element parsed.
//!
//! Rules that tie parameters together (or to which inputs are connected) go
//! in the struct's `check`; the host calls it through the ABI while it
//! validates a pipeline (since ABI 1.2), so `mmpipe validate` refuses
//! whatever `run` would refuse.
//!
//! ```
//! use mmpipe_plugin_api::{params, param_enum, StructuringElement};
//!
//! param_enum! {
//!     /// How the image is extended beyond its border.
//!     pub enum Border {
//!         /// dcb|abcd|cba
//!         Reflect101 = "reflect101",
//!         /// aaa|abcd|ddd
//!         Replicate = "replicate",
//!     }
//! }
//!
//! params! {
//!     /// Parameters of a smoothing operator.
//!     #[derive(Debug, Clone)]
//!     pub struct SmoothParams {
//!         /// Standard deviation of the kernel.
//!         #[param(above(0.0), at_most(100.0), unit("px"))]
//!         pub sigma: f64 = 1.0,
//!         /// Values outside the image.
//!         pub border: Border = Border::Reflect101,
//!         /// Neighbourhood the result is restricted to.
//!         pub se: StructuringElement = "square:3",
//!     }
//! }
//!
//! use mmpipe_plugin_api::Params;
//! let specs = SmoothParams::specs();
//! assert_eq!(specs[0].ty.describe_constraint("sigma").unwrap(), "0.0 < sigma <= 100.0");
//! assert_eq!(specs[0].doc, "Standard deviation of the kernel.");
//! ```

use crate::schema::{format_float, ChoiceVariant, OpSchema, ParamSpec, ParamType};
use crate::se::{SeError, StructuringElement};
use crate::value::Value;
use std::marker::PhantomData;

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
    /// message (for [`Params::check`]).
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

// ---------------------------------------------------------------------------
// Rust types of parameters
// ---------------------------------------------------------------------------

/// A Rust type a parameter field can have: its schema type and its
/// conversions from and to [`Value`].
///
/// Implemented for `bool`, the integer types (whose ranges bound the field:
/// a `u8` field takes 0 to 255 unless narrowed), `f64`, `String`,
/// [`StructuringElement`], [`Point`], `Vec<f64>`, [`InputPath`],
/// [`OutputPath`], and the enums and choices declared with
/// [`param_enum!`](crate::param_enum!) and
/// [`param_choice!`](crate::param_choice!).
pub trait ParamKind: Sized {
    /// The schema type of a field of this type, before the field narrows it.
    fn param_type() -> ParamType;

    /// The value as written in a pipeline (defaults are stored this way).
    fn to_value(&self) -> Value;

    /// Converts a value that [`check_value`] accepted.
    fn from_checked(value: &Value) -> Option<Self>;

    /// Checks and converts a value: [`check_value`], then
    /// [`ParamKind::from_checked`].
    fn decode(spec: &ParamSpec, value: &Value) -> Result<Self, ParamError> {
        let checked = check_value(spec, value)?;
        Self::from_checked(&checked).ok_or_else(|| {
            ParamError::invalid(
                &spec.name,
                format!(
                    "parameter `{}` = {checked} does not fit the operator's {} field",
                    spec.name,
                    std::any::type_name::<Self>()
                ),
            )
        })
    }
}

impl ParamKind for bool {
    fn param_type() -> ParamType {
        ParamType::Bool
    }
    fn to_value(&self) -> Value {
        Value::Bool(*self)
    }
    fn from_checked(value: &Value) -> Option<Self> {
        value.as_bool()
    }
}

macro_rules! int_kinds {
    ($($t:ty),*) => {$(
        impl ParamKind for $t {
            fn param_type() -> ParamType {
                // The type's own range, where it is narrower than i64's.
                let min = i64::try_from(<$t>::MIN).ok().filter(|&m| m > i64::MIN);
                let max = i64::try_from(<$t>::MAX).ok().filter(|&m| m < i64::MAX);
                ParamType::Int { min, max, allowed: Vec::new(), odd: false }
            }
            fn to_value(&self) -> Value {
                Value::Int(i64::try_from(*self).unwrap_or(i64::MAX))
            }
            fn from_checked(value: &Value) -> Option<Self> {
                match value {
                    Value::Int(i) => <$t>::try_from(*i).ok(),
                    _ => None,
                }
            }
        }

        impl Field<$t> {
            /// Allows only `lo..=hi` (within the type's own range).
            pub fn range(self, lo: i64, hi: i64) -> Self {
                self.at_least(lo).at_most(hi)
            }

            /// Allows only values `>= lo`.
            pub fn at_least(mut self, lo: i64) -> Self {
                if let ParamType::Int { min, .. } = &mut self.spec.ty {
                    *min = Some(min.map_or(lo, |m| m.max(lo)));
                }
                self
            }

            /// Allows only values `<= hi`.
            pub fn at_most(mut self, hi: i64) -> Self {
                if let ParamType::Int { max, .. } = &mut self.spec.ty {
                    *max = Some(max.map_or(hi, |m| m.min(hi)));
                }
                self
            }

            /// Allows only the listed values (`connectivity`: 4 or 8).
            pub fn one_of(mut self, values: &[i64]) -> Self {
                if let ParamType::Int { allowed, min, max, .. } = &mut self.spec.ty {
                    *allowed = values.to_vec();
                    *min = values.iter().copied().min();
                    *max = values.iter().copied().max();
                }
                self
            }

            /// Allows only odd values (a window side centred on a pixel).
            pub fn odd(mut self) -> Self {
                if let ParamType::Int { odd, .. } = &mut self.spec.ty {
                    *odd = true;
                }
                self
            }
        }
    )*};
}

int_kinds!(i64, i32, u8, u16, u32, u64, usize);

impl ParamKind for f64 {
    fn param_type() -> ParamType {
        ParamType::Float {
            min: None,
            max: None,
            min_exclusive: false,
            max_exclusive: false,
        }
    }
    fn to_value(&self) -> Value {
        Value::Float(*self)
    }
    fn from_checked(value: &Value) -> Option<Self> {
        value.as_f64()
    }
}

impl Field<f64> {
    /// Allows only `lo <= x <= hi`.
    pub fn range(self, lo: f64, hi: f64) -> Self {
        self.at_least(lo).at_most(hi)
    }

    /// Allows only `x >= lo`.
    pub fn at_least(self, lo: f64) -> Self {
        self.lower(lo, false)
    }

    /// Allows only `x > lo`.
    pub fn above(self, lo: f64) -> Self {
        self.lower(lo, true)
    }

    /// Allows only `x <= hi`.
    pub fn at_most(self, hi: f64) -> Self {
        self.upper(hi, false)
    }

    /// Allows only `x < hi`.
    pub fn below(self, hi: f64) -> Self {
        self.upper(hi, true)
    }

    fn lower(mut self, lo: f64, exclusive: bool) -> Self {
        if let ParamType::Float {
            min, min_exclusive, ..
        } = &mut self.spec.ty
        {
            *min = Some(lo);
            *min_exclusive = exclusive;
        }
        self
    }

    fn upper(mut self, hi: f64, exclusive: bool) -> Self {
        if let ParamType::Float {
            max, max_exclusive, ..
        } = &mut self.spec.ty
        {
            *max = Some(hi);
            *max_exclusive = exclusive;
        }
        self
    }
}

impl ParamKind for String {
    fn param_type() -> ParamType {
        ParamType::Str
    }
    fn to_value(&self) -> Value {
        Value::Str(self.clone())
    }
    fn from_checked(value: &Value) -> Option<Self> {
        value.as_str().map(str::to_string)
    }
}

impl ParamKind for StructuringElement {
    fn param_type() -> ParamType {
        ParamType::StructuringElement
    }
    fn to_value(&self) -> Value {
        StructuringElement::to_value(self)
    }
    fn from_checked(value: &Value) -> Option<Self> {
        StructuringElement::parse(value).ok()
    }
    /// Parses once: the parse is the check.
    fn decode(spec: &ParamSpec, value: &Value) -> Result<Self, ParamError> {
        if spec.ty != ParamType::StructuringElement {
            let checked = check_value(spec, value)?;
            return Self::from_checked(&checked)
                .ok_or_else(|| ParamError::invalid(&spec.name, "not a structuring element"));
        }
        StructuringElement::parse(value).map_err(|e| ParamError::new(spec, Violation::StructuringElement(e)))
    }
}

/// A pixel position `[x, y]` (x the column, y the row, origin top-left), as
/// written; whether it lies inside an image is the operator's business.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Point {
    /// Column.
    pub x: i64,
    /// Row.
    pub y: i64,
}

impl Point {
    /// The point `[x, y]`.
    pub const fn new(x: i64, y: i64) -> Self {
        Point { x, y }
    }

    /// The point as `(column, row)` when it lies inside a `width × height`
    /// image.
    pub fn inside(self, width: usize, height: usize) -> Option<(usize, usize)> {
        let x = usize::try_from(self.x).ok().filter(|&x| x < width)?;
        let y = usize::try_from(self.y).ok().filter(|&y| y < height)?;
        Some((x, y))
    }
}

impl std::fmt::Display for Point {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "[{}, {}]", self.x, self.y)
    }
}

impl ParamKind for Point {
    fn param_type() -> ParamType {
        ParamType::Point
    }
    fn to_value(&self) -> Value {
        Value::List(vec![Value::Int(self.x), Value::Int(self.y)])
    }
    fn from_checked(value: &Value) -> Option<Self> {
        match value.as_list()? {
            [Value::Int(x), Value::Int(y)] => Some(Point::new(*x, *y)),
            _ => None,
        }
    }
}

impl ParamKind for Vec<f64> {
    fn param_type() -> ParamType {
        ParamType::FloatList {
            min: None,
            max: None,
            len: None,
        }
    }
    fn to_value(&self) -> Value {
        Value::List(self.iter().map(|&x| Value::Float(x)).collect())
    }
    fn from_checked(value: &Value) -> Option<Self> {
        value.as_list()?.iter().map(Value::as_f64).collect()
    }
}

impl Field<Vec<f64>> {
    /// Allows only items with `lo <= x <= hi`.
    pub fn item_range(mut self, lo: f64, hi: f64) -> Self {
        if let ParamType::FloatList { min, max, .. } = &mut self.spec.ty {
            *min = Some(lo);
            *max = Some(hi);
        }
        self
    }

    /// Allows only items with `x >= lo`.
    pub fn items_at_least(mut self, lo: f64) -> Self {
        if let ParamType::FloatList { min, .. } = &mut self.spec.ty {
            *min = Some(lo);
        }
        self
    }

    /// Allows only lists of exactly `n` items.
    pub fn len(mut self, n: usize) -> Self {
        if let ParamType::FloatList { len, .. } = &mut self.spec.ty {
            *len = Some(n);
        }
        self
    }
}

macro_rules! path_kind {
    ($(#[$meta:meta])* $name:ident, $ty:ident) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, Eq, Hash)]
        pub struct $name(String);

        impl $name {
            /// A path as written.
            pub fn new(path: impl Into<String>) -> Self {
                $name(path.into())
            }

            /// The path.
            pub fn as_str(&self) -> &str {
                &self.0
            }
        }

        impl AsRef<std::path::Path> for $name {
            fn as_ref(&self) -> &std::path::Path {
                std::path::Path::new(&self.0)
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(&self.0)
            }
        }

        impl ParamKind for $name {
            fn param_type() -> ParamType {
                ParamType::$ty
            }
            fn to_value(&self) -> Value {
                Value::Str(self.0.clone())
            }
            fn from_checked(value: &Value) -> Option<Self> {
                value.as_str().map(|s| $name(s.to_string()))
            }
        }

        impl DefaultFor<$name> for &str {
            fn default_value(self) -> Value {
                Value::Str(self.to_string())
            }
        }
    };
}

path_kind!(
    /// A file to read. The host resolves a relative path against the
    /// pipeline file's folder (or, from the command line, the current
    /// folder) and checks that the file exists before anything runs, so the
    /// operator receives an absolute path.
    InputPath,
    InputPath
);
path_kind!(
    /// A file to write. The host resolves a relative path against the
    /// pipeline's output folder and checks the folder before anything runs;
    /// write it with [`RunContext::write_file`](crate::RunContext::write_file),
    /// which replaces it atomically.
    OutputPath,
    OutputPath
);

/// A string enum parameter as a Rust enum; implemented by
/// [`param_enum!`](crate::param_enum!).
pub trait ParamEnum: Copy + 'static {
    /// Every name, in declaration order.
    const NAMES: &'static [&'static str];
    /// The name of this value as written in pipelines.
    fn name(self) -> &'static str;
    /// The value named `name`.
    fn from_name(name: &str) -> Option<Self>;
}

/// What a field's default may be written as: a value of the field's type,
/// or a string for string-like fields (`se = "square:3"`, `path = "out.png"`).
pub trait DefaultFor<T> {
    /// The default as a [`Value`].
    fn default_value(self) -> Value;
}

impl<T: ParamKind> DefaultFor<T> for T {
    fn default_value(self) -> Value {
        self.to_value()
    }
}

impl DefaultFor<String> for &str {
    fn default_value(self) -> Value {
        Value::Str(self.to_string())
    }
}

impl DefaultFor<StructuringElement> for &str {
    fn default_value(self) -> Value {
        Value::Str(self.to_string())
    }
}

// ---------------------------------------------------------------------------
// Declaring fields
// ---------------------------------------------------------------------------

/// The declaration of one parameter field of type `T`: a builder of its
/// [`ParamSpec`], used by [`params!`](crate::params!) (each
/// `#[param(method(args), ...)]` item is one call). The constraint methods
/// exist for the types they apply to: `range`, `at_least`, `at_most`,
/// `one_of` and `odd` for integers; `range`, `at_least`, `above`,
/// `at_most` and `below` for `f64`; `item_range`, `items_at_least` and `len`
/// for `Vec<f64>`; `unit` and `doc` for every type.
#[derive(Debug)]
pub struct Field<T> {
    spec: ParamSpec,
    _type: PhantomData<fn() -> T>,
}

impl<T: ParamKind> Field<T> {
    /// A required parameter called `name`, of `T`'s schema type.
    pub fn new(name: &str) -> Self {
        Field {
            spec: ParamSpec::new(name, T::param_type()),
            _type: PhantomData,
        }
    }

    /// The default (the parameter is required without one).
    pub fn default(mut self, value: impl DefaultFor<T>) -> Self {
        self.spec.default = Some(value.default_value());
        self
    }

    /// The unit (`px`, `grey level`), shown by `mmpipe inspect`.
    pub fn unit(mut self, unit: &str) -> Self {
        self.spec.unit = unit.to_string();
        self
    }

    /// The description, shown by `mmpipe inspect`.
    pub fn doc(mut self, doc: &str) -> Self {
        self.spec.doc = doc.to_string();
        self
    }

    /// The description from doc-comment lines, joined with single spaces.
    pub fn doc_lines(self, lines: &[&str]) -> Self {
        let text: Vec<&str> = lines.iter().map(|l| l.trim()).filter(|l| !l.is_empty()).collect();
        let doc = text.join(" ");
        self.doc(&doc)
    }

    /// The finished spec. Panics when the default breaks the field's own
    /// constraint, so a wrong declaration fails the plugin's first test.
    pub fn into_spec(self) -> ParamSpec {
        if let Some(d) = &self.spec.default {
            if let Err(e) = check_value(&self.spec, d) {
                panic!("the default of parameter `{}` is invalid: {e}", self.spec.name);
            }
        }
        self.spec
    }
}

/// The range of the value a choice variant carries; a builder for
/// [`param_choice!`](crate::param_choice!).
#[derive(Debug, Clone, Copy, Default)]
pub struct VariantRange {
    min: Option<f64>,
    max: Option<f64>,
}

impl VariantRange {
    /// Any finite value.
    pub fn new() -> Self {
        Self::default()
    }

    /// Allows only `lo <= x <= hi`.
    pub fn range(self, lo: f64, hi: f64) -> Self {
        self.at_least(lo).at_most(hi)
    }

    /// Allows only `x >= lo`.
    pub fn at_least(mut self, lo: f64) -> Self {
        self.min = Some(lo);
        self
    }

    /// Allows only `x <= hi`.
    pub fn at_most(mut self, hi: f64) -> Self {
        self.max = Some(hi);
        self
    }

    /// The bounds, as [`ChoiceVariant::value`] holds them.
    pub fn bounds(self) -> (Option<f64>, Option<f64>) {
        (self.min, self.max)
    }
}

// ---------------------------------------------------------------------------
// Parameter structs
// ---------------------------------------------------------------------------

/// An operator's parameters: their schema, and their decoding from the
/// values of one call. Implemented by [`params!`](crate::params!); `()` is
/// the parameters of an operator that has none.
///
/// Implementing it by hand is the escape hatch for schemas a struct cannot
/// express: [`ParamValues::get`] and [`ParamValues::raw`] read values by
/// name.
pub trait Params: Sized + Send + Sync + 'static {
    /// The parameters, in declaration order.
    fn specs() -> Vec<ParamSpec>;

    /// Decodes the values of one call (checking each with [`check_value`]).
    fn from_values(values: &ParamValues<'_>) -> Result<Self, ParamError>;

    /// Rules between parameters, or between parameters and the inputs that
    /// are connected. The host calls this while validating a pipeline, and
    /// the SDK before every run, so a rule written here refuses a pipeline
    /// before anything runs.
    fn check(&self, _ctx: &CheckContext<'_>) -> Result<(), ParamError> {
        Ok(())
    }
}

impl Params for () {
    fn specs() -> Vec<ParamSpec> {
        Vec::new()
    }
    fn from_values(_values: &ParamValues<'_>) -> Result<Self, ParamError> {
        Ok(())
    }
}

/// The parameter values of one call (or one pipeline node), with the specs
/// that declare them.
#[derive(Debug, Clone, Copy)]
pub struct ParamValues<'a> {
    specs: &'a [ParamSpec],
    values: &'a [(String, Value)],
}

impl<'a> ParamValues<'a> {
    /// Values by name, declared by `specs`.
    pub fn new(specs: &'a [ParamSpec], values: &'a [(String, Value)]) -> Self {
        ParamValues { specs, values }
    }

    /// The spec of parameter `name`.
    pub fn spec(&self, name: &str) -> Option<&'a ParamSpec> {
        self.specs.iter().find(|s| s.name == name)
    }

    /// The value of `name` as given, or its default.
    pub fn raw(&self, name: &str) -> Option<&'a Value> {
        self.values
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v)
            .or_else(|| self.spec(name)?.default.as_ref())
    }

    /// Checks and decodes parameter `name` as a `T`.
    pub fn get<T: ParamKind>(&self, name: &str) -> Result<T, ParamError> {
        let spec = self.spec(name).ok_or_else(|| ParamError {
            param: name.to_string(),
            location: Location::Whole,
            violation: Violation::Unknown,
            allowed: None,
        })?;
        let value = self
            .raw(name)
            .ok_or_else(|| ParamError::new(spec, Violation::Missing))?;
        T::decode(spec, value)
    }
}

/// What a [`Params::check`] rule may look at besides the parameters.
#[derive(Debug, Clone, Copy)]
pub struct CheckContext<'a> {
    schema: &'a OpSchema,
    connected: &'a [bool],
}

impl<'a> CheckContext<'a> {
    /// The context of an operator whose input port `i` is connected when
    /// `connected[i]` is true.
    pub fn new(schema: &'a OpSchema, connected: &'a [bool]) -> Self {
        CheckContext { schema, connected }
    }

    /// The operator's schema.
    pub fn schema(&self) -> &'a OpSchema {
        self.schema
    }

    /// Whether input port `port` is connected (always true for required
    /// ports of a valid pipeline).
    pub fn is_connected(&self, port: &str) -> bool {
        self.schema
            .input_index(port)
            .and_then(|i| self.connected.get(i).copied())
            .unwrap_or(false)
    }
}

/// Decodes and checks the parameters of one call: every field through
/// [`check_value`], then the struct's own [`Params::check`].
pub fn decode<P: Params>(
    schema: &OpSchema,
    values: &[(String, Value)],
    connected: &[bool],
) -> Result<P, ParamError> {
    let params = P::from_values(&ParamValues::new(&schema.params, values))?;
    params.check(&CheckContext::new(schema, connected))?;
    Ok(params)
}

/// Declares an operator's parameters struct and derives its [`Params`]
/// implementation: the schema, the checks and the decoding.
///
/// Each field is written as a struct field with a default after `=`
/// (leave it out for a required parameter). Its doc comment becomes the
/// parameter's doc; an optional `#[param(...)]` after the doc comment lists
/// constraint and unit calls on the field's [`Field`] builder
/// (`range(1, 255)`, `above(0.0)`, `at_most(MAX)`, `one_of(&[4, 8])`,
/// `odd`, `len(8)`, `unit("px")`). The type says the rest: integers, `f64`,
/// `bool`, `String`, enums from [`param_enum!`](crate::param_enum!),
/// choices from [`param_choice!`](crate::param_choice!),
/// [`StructuringElement`], [`Point`], `Vec<f64>`, [`InputPath`],
/// [`OutputPath`].
///
/// A rule between parameters follows the struct as
/// `fn check(&self, ctx: &CheckContext<'_>) -> Result<(), ParamError> { .. }`.
///
/// ```
/// use mmpipe_plugin_api::{params, CheckContext, ParamError, Params};
///
/// params! {
///     /// Parameters of a band-pass filter.
///     #[derive(Debug)]
///     pub struct BandParams {
///         /// Lower cut-off.
///         #[param(at_least(0.0), unit("px"))]
///         pub low: f64 = 1.0,
///         /// Upper cut-off.
///         #[param(at_least(0.0), unit("px"))]
///         pub high: f64 = 4.0,
///         /// Window side.
///         #[param(odd, range(1, 255))]
///         pub size: u32 = 5,
///     }
///     fn check(&self, _ctx: &CheckContext<'_>) -> Result<(), ParamError> {
///         if self.low >= self.high {
///             return Err(ParamError::invalid("low", "`low` must be below `high`"));
///         }
///         Ok(())
///     }
/// }
///
/// assert_eq!(BandParams::specs().len(), 3);
/// ```
#[macro_export]
macro_rules! params {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            $(
                $(#[doc = $doc:expr])*
                $(#[param( $( $method:ident $( ( $($arg:expr),* $(,)? ) )? ),* $(,)? )])?
                $fvis:vis $field:ident : $fty:ty $(= $default:expr)?
            ),* $(,)?
        }
        $(
            $(#[$cmeta:meta])*
            fn check(&$this:ident, $cx:ident : $cxty:ty) -> $ret:ty $body:block
        )?
    ) => {
        $(#[$meta])*
        $vis struct $name {
            $(
                $(#[doc = $doc])*
                $fvis $field: $fty,
            )*
        }

        impl $crate::Params for $name {
            fn specs() -> ::std::vec::Vec<$crate::ParamSpec> {
                ::std::vec![$(
                    $crate::params::Field::<$fty>::new(::std::stringify!($field))
                        .doc_lines(&[$($doc),*])
                        $(.default($default))?
                        $($(.$method($($($arg),*)?))*)?
                        .into_spec()
                ),*]
            }

            fn from_values(
                values: &$crate::params::ParamValues<'_>,
            ) -> ::std::result::Result<Self, $crate::ParamError> {
                let _ = values;
                ::std::result::Result::Ok($name {
                    $($field: values.get::<$fty>(::std::stringify!($field))?,)*
                })
            }

            $(
                $(#[$cmeta])*
                fn check(&$this, $cx: $cxty) -> $ret $body
            )?
        }
    };
}

/// Declares a Rust enum for a string enum parameter (`border = "reflect"`)
/// and its [`ParamKind`] and [`ParamEnum`] implementations. Each variant is
/// written `Variant = "name"`. The enum derives `Debug`, `Clone`, `Copy`,
/// `PartialEq`, `Eq` and `Hash`.
///
/// ```
/// mmpipe_plugin_api::param_enum! {
///     /// Which pixels are the targets.
///     pub enum Targets {
///         /// The non-zero pixels.
///         True = "true",
///         /// The zero pixels.
///         False = "false",
///     }
/// }
/// use mmpipe_plugin_api::params::ParamEnum;
/// assert_eq!(Targets::from_name("false"), Some(Targets::False));
/// assert_eq!(Targets::NAMES, &["true", "false"]);
/// ```
#[macro_export]
macro_rules! param_enum {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident {
            $(
                $(#[$vmeta:meta])*
                $variant:ident = $text:literal
            ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        $vis enum $name {
            $(
                $(#[$vmeta])*
                $variant,
            )+
        }

        impl $crate::params::ParamEnum for $name {
            const NAMES: &'static [&'static str] = &[$($text),+];

            fn name(self) -> &'static str {
                match self {
                    $($name::$variant => $text,)+
                }
            }

            fn from_name(name: &str) -> ::std::option::Option<Self> {
                match name {
                    $($text => ::std::option::Option::Some($name::$variant),)+
                    _ => ::std::option::Option::None,
                }
            }
        }

        impl $crate::params::ParamKind for $name {
            fn param_type() -> $crate::ParamType {
                $crate::ParamType::Enum(
                    <$name as $crate::params::ParamEnum>::NAMES
                        .iter()
                        .map(|n| ::std::string::ToString::to_string(n))
                        .collect(),
                )
            }

            fn to_value(&self) -> $crate::Value {
                $crate::Value::Str(::std::string::ToString::to_string(
                    <$name as $crate::params::ParamEnum>::name(*self),
                ))
            }

            fn from_checked(value: &$crate::Value) -> ::std::option::Option<Self> {
                <$name as $crate::params::ParamEnum>::from_name(value.as_str()?)
            }
        }
    };
}

/// Declares a Rust enum for a choice parameter, whose variants are written
/// either as a bare name (`threshold = "otsu"`) or, for a variant carrying
/// a float, as a one-entry table (`threshold = { value = 0.5 }`). Each
/// variant is `Variant = "name"` or `Variant(f64) = "name"`, the latter
/// optionally preceded by `#[param(range(lo, hi))]` (or `at_least`,
/// `at_most`) for the float's range. The enum derives `Debug`, `Clone`,
/// `Copy` and `PartialEq`.
///
/// ```
/// mmpipe_plugin_api::param_choice! {
///     /// How the threshold is chosen.
///     pub enum Threshold {
///         /// Otsu's method.
///         Otsu = "otsu",
///         /// A fixed threshold.
///         #[param(at_least(0.0))]
///         Value(f64) = "value",
///     }
/// }
/// use mmpipe_plugin_api::{params::ParamKind, Value};
/// let v = Value::Table(vec![("value".into(), Value::Float(3.0))]);
/// assert_eq!(Threshold::from_checked(&v), Some(Threshold::Value(3.0)));
/// ```
#[macro_export]
macro_rules! param_choice {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident {
            $(
                $(#[doc = $doc:expr])*
                $(#[param( $( $method:ident ( $($arg:expr),* ) ),* $(,)? )])?
                $variant:ident $( ( $payload:ty ) )? = $text:literal
            ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq)]
        $vis enum $name {
            $(
                $(#[doc = $doc])*
                $variant $( ($payload) )?,
            )+
        }

        impl $crate::params::ParamKind for $name {
            fn param_type() -> $crate::ParamType {
                $crate::ParamType::Choice(::std::vec![$(
                    $crate::ChoiceVariant {
                        name: ::std::string::ToString::to_string($text),
                        value: $crate::__choice_range!(
                            [$($payload)?]
                            $crate::params::VariantRange::new() $($(.$method($($arg),*))*)?
                        ),
                        doc: {
                            let lines: &[&str] = &[$($doc),*];
                            lines.iter().map(|l| l.trim()).filter(|l| !l.is_empty())
                                .collect::<::std::vec::Vec<_>>().join(" ")
                        },
                    }
                ),+])
            }

            fn to_value(&self) -> $crate::Value {
                $(
                    $crate::__choice_to_value!(self, $name::$variant, $text $(, $payload)?);
                )+
                ::std::unreachable!("every variant is listed")
            }

            fn from_checked(value: &$crate::Value) -> ::std::option::Option<Self> {
                $(
                    $crate::__choice_from_value!(value, $name::$variant, $text $(, $payload)?);
                )+
                ::std::option::Option::None
            }
        }
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __choice_range {
    ([] $range:expr) => {{
        let _ = $range;
        ::std::option::Option::None
    }};
    ([$payload:ty] $range:expr) => {
        ::std::option::Option::Some($range.bounds())
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __choice_to_value {
    ($self:ident, $path:path, $text:literal) => {
        if let $path = $self {
            return $crate::Value::Str(::std::string::ToString::to_string($text));
        }
    };
    ($self:ident, $path:path, $text:literal, $payload:ty) => {
        if let $path(x) = $self {
            return $crate::Value::Table(::std::vec![(
                ::std::string::ToString::to_string($text),
                $crate::Value::Float(f64::from(*x)),
            )]);
        }
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __choice_from_value {
    ($value:ident, $path:path, $text:literal) => {
        if $value.as_str() == ::std::option::Option::Some($text) {
            return ::std::option::Option::Some($path);
        }
    };
    ($value:ident, $path:path, $text:literal, $payload:ty) => {
        if let ::std::option::Option::Some(x) = $value.get($text).and_then($crate::Value::as_f64) {
            return ::std::option::Option::Some($path(x as $payload));
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    param_enum! {
        /// A test enum.
        pub enum Border {
            /// First.
            Reflect101 = "reflect101",
            /// Second.
            Constant = "constant",
        }
    }

    param_choice! {
        /// A test choice.
        pub enum Threshold {
            /// Share of the maximum.
            #[param(range(0.0, 1.0))]
            FractionOfMax(f64) = "fraction_of_max",
            /// The mean.
            Mean = "mean",
        }
    }

    crate::params! {
        /// Test parameters.
        #[derive(Debug, Clone, PartialEq)]
        pub struct Demo {
            /// Width of
            /// the kernel.
            #[param(above(0.0), at_most(10.0), unit("px"))]
            pub sigma: f64 = 1.0,
            /// Neighbours.
            #[param(one_of(&[4, 8]))]
            pub connectivity: u8 = 8,
            /// Window.
            #[param(odd, range(1, 99))]
            pub size: usize = 3,
            /// Border.
            pub border: Border = Border::Reflect101,
            /// Threshold.
            pub threshold: Threshold = Threshold::FractionOfMax(0.9),
            /// SE.
            pub se: StructuringElement = "square:3",
            /// Where.
            pub start: Point,
            /// Quad.
            #[param(len(4))]
            pub quad: Vec<f64> = vec![0.0, 0.0, 1.0, 1.0],
        }
        fn check(&self, ctx: &CheckContext<'_>) -> Result<(), ParamError> {
            if self.border == Border::Constant && !ctx.is_connected("image") {
                return Err(ParamError::invalid("border", "constant needs an image"));
            }
            Ok(())
        }
    }

    fn schema() -> OpSchema {
        let mut s =
            OpSchema::new("demo", "d").input(crate::PortSpec::image("image", &crate::PixelFormat::ALL));
        s.params = Demo::specs();
        s
    }

    fn decode_with(values: &[(&str, Value)]) -> Result<Demo, ParamError> {
        let values: Vec<(String, Value)> = values.iter().map(|(k, v)| (k.to_string(), v.clone())).collect();
        decode::<Demo>(&schema(), &values, &[true])
    }

    #[test]
    fn the_declaration_is_the_schema() {
        let specs = Demo::specs();
        let names: Vec<&str> = specs.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "sigma",
                "connectivity",
                "size",
                "border",
                "threshold",
                "se",
                "start",
                "quad"
            ]
        );
        assert_eq!(specs[0].doc, "Width of the kernel.");
        assert_eq!(specs[0].unit, "px");
        assert_eq!(specs[0].default, Some(Value::Float(1.0)));
        assert_eq!(
            specs[0].ty.describe_constraint("sigma").unwrap(),
            "0.0 < sigma <= 10.0"
        );
        assert_eq!(
            specs[1].ty.describe_constraint("connectivity").unwrap(),
            "one of 4, 8"
        );
        assert_eq!(
            specs[2].ty.describe_constraint("size").unwrap(),
            "1 <= size <= 99, size odd"
        );
        assert_eq!(
            specs[3].ty,
            ParamType::Enum(vec!["reflect101".into(), "constant".into()])
        );
        assert_eq!(
            specs[4].default,
            Some(Value::Table(vec![("fraction_of_max".into(), Value::Float(0.9))]))
        );
        assert_eq!(specs[6].default, None, "no default: required");
    }

    #[test]
    fn values_decode_into_the_struct() {
        let p = decode_with(&[
            ("start", Value::List(vec![3.into(), 4.into()])),
            ("sigma", Value::Int(2)),
            ("threshold", "mean".into()),
        ])
        .unwrap();
        assert_eq!(p.sigma, 2.0);
        assert_eq!(p.connectivity, 8);
        assert_eq!(p.border, Border::Reflect101);
        assert_eq!(p.threshold, Threshold::Mean);
        assert_eq!(p.se.width(), 3);
        assert_eq!(p.start, Point::new(3, 4));
    }

    #[test]
    fn every_rule_of_the_declaration_is_checked() {
        let start = ("start", Value::List(vec![0.into(), 0.into()]));
        let refused = |v: (&str, Value)| decode_with(&[start.clone(), v]).unwrap_err();
        assert_eq!(
            refused(("connectivity", 6.into())).to_string(),
            "parameter `connectivity` cannot be 6"
        );
        assert_eq!(
            refused(("size", 4.into())).to_string(),
            "parameter `size` = 4 is out of range"
        );
        assert_eq!(
            refused(("sigma", 0.0.into())).to_string(),
            "parameter `sigma` = 0.0 is out of range"
        );
        assert_eq!(
            refused(("sigma", "wide".into())).to_string(),
            "parameter `sigma` must be a number, found a string"
        );
        assert_eq!(
            refused(("border", "wrap".into())).to_string(),
            "parameter `border` cannot be \"wrap\""
        );
        let e = refused((
            "threshold",
            Value::Table(vec![("fraction_of_max".into(), 2.0.into())]),
        ));
        assert_eq!(e.location, Location::Entry);
        assert_eq!(e.to_string(), "`fraction_of_max` = 2 is out of range");
        assert!(matches!(
            refused(("se", "square:4".into())).violation,
            Violation::StructuringElement(SeError::EvenSide { got: 4, .. })
        ));
        assert_eq!(
            refused(("quad", Value::List(vec![1.into()]))).to_string(),
            "parameter `quad` takes 4 values, found 1"
        );
        assert_eq!(
            decode_with(&[]).unwrap_err().violation,
            Violation::Missing,
            "a required parameter"
        );
        assert_eq!(
            refused(("connectivity", 300.into())).violation,
            Violation::NotAllowed { value: "300".into() }
        );
    }

    #[test]
    fn rules_between_parameters_see_the_connected_inputs() {
        let values = vec![
            ("start".to_string(), Value::List(vec![0.into(), 0.into()])),
            ("border".to_string(), "constant".into()),
        ];
        assert!(decode::<Demo>(&schema(), &values, &[true]).is_ok());
        let e = decode::<Demo>(&schema(), &values, &[false]).unwrap_err();
        assert_eq!(e.to_string(), "constant needs an image");
        assert_eq!(e.param, "border");
    }

    /// Small enough to return by value everywhere (clippy's
    /// `result_large_err` draws the line at 128 bytes).
    #[test]
    fn param_errors_are_small() {
        assert!(
            std::mem::size_of::<ParamError>() <= 128,
            "{}",
            std::mem::size_of::<ParamError>()
        );
    }

    #[test]
    fn integer_types_bound_their_fields() {
        let spec = Field::<u8>::new("step").at_least(1).into_spec();
        assert_eq!(spec.ty.describe_constraint("step").unwrap(), "1 <= step <= 255");
        assert!(check_value(&spec, &Value::Int(256)).is_err());
        let spec = Field::<i64>::new("n").into_spec();
        assert_eq!(spec.ty.describe_constraint("n"), None);
        let spec = Field::<u64>::new("n").into_spec();
        assert_eq!(spec.ty.describe_constraint("n").unwrap(), "n >= 0");
    }

    #[test]
    #[should_panic(expected = "the default of parameter `step` is invalid")]
    fn a_default_that_breaks_its_own_rule_is_a_bug() {
        let _ = Field::<u8>::new("step").range(1, 255).default(0u8).into_spec();
    }

    #[test]
    fn enum_names_written_as_toml_literals_are_read_as_names() {
        param_enum! {
            /// Which pixels.
            pub enum Targets {
                /// Non-zero.
                True = "true",
                /// Zero.
                False = "false",
            }
        }
        let spec = Field::<Targets>::new("to").into_spec();
        assert_eq!(Targets::decode(&spec, &Value::Bool(false)), Ok(Targets::False));
        assert!(Targets::decode(&spec, &Value::Int(3)).is_err());
    }
}
