//! The Rust types a parameter field can have ([`ParamKind`]) and the
//! constraint methods each adds to its [`Field`] builder.

use super::{check_value, Field, ParamError, Violation};
use crate::schema::{ParamSpec, ParamType};
use crate::se::StructuringElement;
use crate::value::Value;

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
