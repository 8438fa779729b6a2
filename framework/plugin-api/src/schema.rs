//! What an operator declares about itself: typed ports and a typed parameter
//! schema.
//!
//! The host validates every pipeline against these declarations before any
//! operator runs, prints them in `mmpipe inspect`, and fills in defaults, so
//! an operator receives only parameters that already have the declared type
//! and lie in the declared range.
//!
//! A schema crosses the ABI as JSON text ([`OpSchema::to_json`]): adding a
//! field to the schema never changes a struct layout.

use crate::value::Value;

/// Pixel formats of images on pipeline edges.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum PixelFormat {
    /// 8-bit grey, `u8`. Binary images are `gray8` holding 0 and 255.
    Gray8,
    /// 16-bit grey, `u16`.
    Gray16,
    /// 32-bit float grey, `f32`.
    GrayF32,
}

impl PixelFormat {
    /// Every format, in a fixed order.
    pub const ALL: [PixelFormat; 3] = [PixelFormat::Gray8, PixelFormat::Gray16, PixelFormat::GrayF32];

    /// The name used in pipelines and messages (`gray8`).
    pub fn name(self) -> &'static str {
        match self {
            PixelFormat::Gray8 => "gray8",
            PixelFormat::Gray16 => "gray16",
            PixelFormat::GrayF32 => "grayf32",
        }
    }

    /// Parses [`PixelFormat::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        PixelFormat::ALL.into_iter().find(|f| f.name() == name)
    }

    /// Bytes per pixel.
    pub const fn bytes_per_pixel(self) -> usize {
        match self {
            PixelFormat::Gray8 => 1,
            PixelFormat::Gray16 => 2,
            PixelFormat::GrayF32 => 4,
        }
    }

    /// The ABI code ([`crate::abi::pixel_format`]).
    pub fn code(self) -> u32 {
        use crate::abi::pixel_format as pf;
        match self {
            PixelFormat::Gray8 => pf::GRAY8,
            PixelFormat::Gray16 => pf::GRAY16,
            PixelFormat::GrayF32 => pf::GRAYF32,
        }
    }

    /// Parses an ABI code.
    pub fn from_code(code: u32) -> Option<Self> {
        PixelFormat::ALL.into_iter().find(|f| f.code() == code)
    }
}

impl std::fmt::Display for PixelFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What flows through a port.
#[derive(Debug, Clone, PartialEq)]
pub enum PortKind {
    /// An image in one of the listed formats.
    Image(Vec<PixelFormat>),
    /// One `f64`.
    Scalar,
    /// A planned path (status, points and metrics).
    Path,
    /// A table of named columns.
    Table,
}

impl PortKind {
    /// An image port accepting (or producing) any format.
    pub fn any_image() -> Self {
        PortKind::Image(PixelFormat::ALL.to_vec())
    }

    /// The kind without formats (`image`, `scalar`, `path`, `table`).
    pub fn name(&self) -> &'static str {
        match self {
            PortKind::Image(_) => "image",
            PortKind::Scalar => "scalar",
            PortKind::Path => "path",
            PortKind::Table => "table",
        }
    }

    /// Human-readable description including formats (`image(gray8|grayf32)`).
    pub fn describe(&self) -> String {
        match self {
            PortKind::Image(formats) => {
                let names: Vec<&str> = formats.iter().map(|f| f.name()).collect();
                format!("image({})", names.join("|"))
            }
            other => other.name().to_string(),
        }
    }
}

/// An input or output port.
#[derive(Debug, Clone, PartialEq)]
pub struct PortSpec {
    /// Port name (`image`).
    pub name: String,
    /// What flows through it.
    pub kind: PortKind,
    /// One line for `mmpipe inspect`.
    pub doc: String,
    /// Inputs only: the operator runs without it.
    pub optional: bool,
    /// Outputs only: the image has the format of this input port (or, with
    /// `format_param`, when that parameter is `"same"`).
    pub same_format_as: Option<String>,
    /// Outputs only: an enum parameter whose value names the output format
    /// (`"gray8"`, `"grayf32"`, ...; `"same"` defers to `same_format_as`).
    pub format_param: Option<String>,
    /// Outputs only: the image has the width and height of this input port.
    /// The host refuses an output of any other size, so a faulty operator
    /// cannot hand a wrongly sized image to the next one.
    pub same_size_as: Option<String>,
}

impl PortSpec {
    /// An image port accepting the listed formats.
    pub fn image(name: &str, formats: &[PixelFormat]) -> Self {
        Self::new(name, PortKind::Image(formats.to_vec()))
    }

    /// A scalar port.
    pub fn scalar(name: &str) -> Self {
        Self::new(name, PortKind::Scalar)
    }

    /// A path port.
    pub fn path(name: &str) -> Self {
        Self::new(name, PortKind::Path)
    }

    /// A table port.
    pub fn table(name: &str) -> Self {
        Self::new(name, PortKind::Table)
    }

    /// A port of any kind.
    pub fn new(name: &str, kind: PortKind) -> Self {
        PortSpec {
            name: name.to_string(),
            kind,
            doc: String::new(),
            optional: false,
            same_format_as: None,
            format_param: None,
            same_size_as: None,
        }
    }

    /// Sets the description.
    pub fn doc(mut self, doc: &str) -> Self {
        self.doc = doc.to_string();
        self
    }

    /// Marks an input port optional.
    pub fn optional(mut self) -> Self {
        self.optional = true;
        self
    }

    /// Declares that an output image has the format of input port `input`,
    /// so the host can check formats along the graph before running.
    pub fn same_format_as(mut self, input: &str) -> Self {
        self.same_format_as = Some(input.to_string());
        self
    }

    /// Declares that an output image has the width and height of input
    /// port `input`; the host checks it when the output is allocated.
    pub fn same_size_as(mut self, input: &str) -> Self {
        self.same_size_as = Some(input.to_string());
        self
    }

    /// Declares that an output image's format is named by the enum
    /// parameter `param` (whose value `"same"` defers to
    /// [`PortSpec::same_format_as`]).
    pub fn format_param(mut self, param: &str) -> Self {
        self.format_param = Some(param.to_string());
        self
    }
}

/// The type of a parameter, with its constraints.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamType {
    /// `true` / `false`.
    Bool,
    /// An integer in `min..=max`.
    Int {
        /// Smallest allowed value.
        min: Option<i64>,
        /// Largest allowed value.
        max: Option<i64>,
        /// When not empty, the only values allowed (within `min..=max`).
        /// Since ABI 1.2; older hosts read only `min` and `max`.
        allowed: Vec<i64>,
        /// Only odd values (window sides centred on a pixel). Since ABI 1.2.
        odd: bool,
    },
    /// A finite float in the range (bounds inclusive unless marked
    /// exclusive).
    Float {
        /// Lower bound.
        min: Option<f64>,
        /// Upper bound.
        max: Option<f64>,
        /// The lower bound itself is not allowed.
        min_exclusive: bool,
        /// The upper bound itself is not allowed.
        max_exclusive: bool,
    },
    /// Any string.
    Str,
    /// One of a fixed set of strings.
    Enum(Vec<String>),
    /// A structuring element: `square:n`, `rect:WxH`, `cross:n`, `disk:r`, or
    /// an explicit 0/1 matrix (see [`crate::StructuringElement`]).
    StructuringElement,
    /// An `[x, y]` pixel position.
    Point,
    /// A non-empty list of finite floats, each within the range.
    FloatList {
        /// Lower bound of every item.
        min: Option<f64>,
        /// Upper bound of every item.
        max: Option<f64>,
        /// When set, the exact number of items (four points are 8 numbers).
        /// Since ABI 1.2.
        len: Option<usize>,
    },
    /// A file to read; relative paths are resolved against the pipeline file
    /// and the host checks that it exists before running.
    InputPath,
    /// A file to write; relative paths are resolved against the pipeline file
    /// and the host checks that its directory exists before running.
    OutputPath,
    /// A choice between named variants, written either as a bare string
    /// (`"mean"`) for a variant without a value or as a one-entry table
    /// (`{ fraction_of_max = 0.9 }`) for a variant carrying a float.
    Choice(Vec<ChoiceVariant>),
}

/// One variant of [`ParamType::Choice`].
#[derive(Debug, Clone, PartialEq)]
pub struct ChoiceVariant {
    /// Variant name.
    pub name: String,
    /// `Some` when the variant carries a float, with its allowed range.
    pub value: Option<(Option<f64>, Option<f64>)>,
    /// One line for `mmpipe inspect`.
    pub doc: String,
}

impl ParamType {
    /// Short type name for messages and `inspect` (`float`, `enum`, ...).
    pub fn name(&self) -> &'static str {
        match self {
            ParamType::Bool => "bool",
            ParamType::Int { .. } => "int",
            ParamType::Float { .. } => "float",
            ParamType::Str => "string",
            ParamType::Enum(_) => "enum",
            ParamType::StructuringElement => "structuring element",
            ParamType::Point => "point",
            ParamType::FloatList { .. } => "float list",
            ParamType::InputPath => "input path",
            ParamType::OutputPath => "output path",
            ParamType::Choice(_) => "choice",
        }
    }

    /// The allowed values or range as a phrase (`0 < sigma <= 100`,
    /// `one of "reflect101", "reflect"`), or `None` when unconstrained.
    pub fn describe_constraint(&self, param: &str) -> Option<String> {
        match self {
            ParamType::Int {
                min,
                max,
                allowed,
                odd,
            } => {
                if !allowed.is_empty() {
                    let values: Vec<String> = allowed.iter().map(i64::to_string).collect();
                    return Some(format!("one of {}", values.join(", ")));
                }
                let range = match (min, max) {
                    (Some(a), Some(b)) => Some(format!("{a} <= {param} <= {b}")),
                    (Some(a), None) => Some(format!("{param} >= {a}")),
                    (None, Some(b)) => Some(format!("{param} <= {b}")),
                    (None, None) => None,
                };
                match (range, odd) {
                    (Some(r), true) => Some(format!("{r}, {param} odd")),
                    (None, true) => Some(format!("{param} odd")),
                    (r, false) => r,
                }
            }
            ParamType::Float {
                min,
                max,
                min_exclusive,
                max_exclusive,
            } => Some(describe_float_range(
                param,
                *min,
                *max,
                *min_exclusive,
                *max_exclusive,
            )),
            ParamType::FloatList { min, max, len } => {
                let items = describe_float_range("each item", *min, *max, false, false);
                Some(match len {
                    Some(n) => format!("{n} numbers, {items}"),
                    None => items,
                })
            }
            ParamType::Enum(values) => Some(format!(
                "one of {}",
                values
                    .iter()
                    .map(|v| format!("\"{v}\""))
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
            ParamType::Choice(variants) => Some(format!(
                "one of {}",
                variants
                    .iter()
                    .map(|v| match &v.value {
                        None => format!("\"{}\"", v.name),
                        Some(_) => format!("{{ {} = <float> }}", v.name),
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
            ParamType::StructuringElement => Some(
                "square:n, rect:WxH, cross:n (odd sizes), disk:r, or a 0/1 matrix with odd sides".to_string(),
            ),
            _ => None,
        }
    }
}

fn describe_float_range(
    subject: &str,
    min: Option<f64>,
    max: Option<f64>,
    min_exclusive: bool,
    max_exclusive: bool,
) -> String {
    let lo = if min_exclusive { "<" } else { "<=" };
    let hi = if max_exclusive { "<" } else { "<=" };
    match (min, max) {
        (Some(a), Some(b)) => format!("{} {lo} {subject} {hi} {}", format_float(a), format_float(b)),
        (Some(a), None) => {
            let op = if min_exclusive { ">" } else { ">=" };
            format!("{subject} {op} {}", format_float(a))
        }
        (None, Some(b)) => format!("{subject} {hi} {}", format_float(b)),
        (None, None) => format!("{subject} finite"),
    }
}

/// A parameter of an operator.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSpec {
    /// Parameter name as written in pipelines.
    pub name: String,
    /// Type and constraints.
    pub ty: ParamType,
    /// Value used when the pipeline does not set it; `None` makes the
    /// parameter required.
    pub default: Option<Value>,
    /// Unit (`px`, `grey level`), shown by `inspect`.
    pub unit: String,
    /// One line for `mmpipe inspect`.
    pub doc: String,
}

impl ParamSpec {
    /// A parameter of the given type, required until a default is set.
    pub fn new(name: &str, ty: ParamType) -> Self {
        ParamSpec {
            name: name.to_string(),
            ty,
            default: None,
            unit: String::new(),
            doc: String::new(),
        }
    }

    /// A boolean.
    pub fn bool(name: &str) -> Self {
        Self::new(name, ParamType::Bool)
    }

    /// An integer in `min..=max`.
    pub fn int(name: &str, min: Option<i64>, max: Option<i64>) -> Self {
        Self::new(
            name,
            ParamType::Int {
                min,
                max,
                allowed: Vec::new(),
                odd: false,
            },
        )
    }

    /// A finite float with inclusive bounds.
    pub fn float(name: &str, min: Option<f64>, max: Option<f64>) -> Self {
        Self::new(
            name,
            ParamType::Float {
                min,
                max,
                min_exclusive: false,
                max_exclusive: false,
            },
        )
    }

    /// A finite float strictly greater than `min`.
    pub fn positive_float(name: &str, min: f64, max: Option<f64>) -> Self {
        Self::new(
            name,
            ParamType::Float {
                min: Some(min),
                max,
                min_exclusive: true,
                max_exclusive: false,
            },
        )
    }

    /// One of the listed strings.
    pub fn enumeration(name: &str, values: &[&str]) -> Self {
        Self::new(
            name,
            ParamType::Enum(values.iter().map(|v| v.to_string()).collect()),
        )
    }

    /// A structuring element.
    pub fn structuring_element(name: &str) -> Self {
        Self::new(name, ParamType::StructuringElement)
    }

    /// Sets the default.
    pub fn default(mut self, value: impl Into<Value>) -> Self {
        self.default = Some(value.into());
        self
    }

    /// Sets the unit.
    pub fn unit(mut self, unit: &str) -> Self {
        self.unit = unit.to_string();
        self
    }

    /// Sets the description.
    pub fn doc(mut self, doc: &str) -> Self {
        self.doc = doc.to_string();
        self
    }
}

/// Everything an operator declares.
#[derive(Debug, Clone, PartialEq)]
pub struct OpSchema {
    /// Operator name (`erode`): lowercase snake case.
    pub name: String,
    /// One-line summary.
    pub summary: String,
    /// Longer description (equations, border rules), shown by `inspect`.
    pub description: String,
    /// Input ports, in the order of [`crate::abi::RawCall::inputs`].
    pub inputs: Vec<PortSpec>,
    /// Output ports, in the order the host numbers them.
    pub outputs: Vec<PortSpec>,
    /// Parameters.
    pub params: Vec<ParamSpec>,
}

impl OpSchema {
    /// A schema with no ports or parameters yet.
    pub fn new(name: &str, summary: &str) -> Self {
        OpSchema {
            name: name.to_string(),
            summary: summary.to_string(),
            description: String::new(),
            inputs: Vec::new(),
            outputs: Vec::new(),
            params: Vec::new(),
        }
    }

    /// Sets the long description.
    pub fn description(mut self, text: &str) -> Self {
        self.description = text.to_string();
        self
    }

    /// Adds an input port.
    pub fn input(mut self, port: PortSpec) -> Self {
        self.inputs.push(port);
        self
    }

    /// Adds an output port.
    pub fn output(mut self, port: PortSpec) -> Self {
        self.outputs.push(port);
        self
    }

    /// Adds a parameter.
    pub fn param(mut self, param: ParamSpec) -> Self {
        self.params.push(param);
        self
    }

    /// Looks up a parameter by name.
    pub fn find_param(&self, name: &str) -> Option<&ParamSpec> {
        self.params.iter().find(|p| p.name == name)
    }

    /// Position of an input port.
    pub fn input_index(&self, name: &str) -> Option<usize> {
        self.inputs.iter().position(|p| p.name == name)
    }

    /// Position of an output port.
    pub fn output_index(&self, name: &str) -> Option<usize> {
        self.outputs.iter().position(|p| p.name == name)
    }

    /// The schema as JSON, the form in which it crosses the ABI.
    pub fn to_json(&self) -> String {
        crate::json::schema(self)
    }
}

/// Writes a [`Value`] as JSON (tables become objects, in order).
pub fn json_value(out: &mut String, v: &Value) {
    crate::json::json_value(out, v);
}

/// Formats a float so that it reads back as the same value and always looks
/// like a float (`1.0`, not `1`).
pub fn format_float(v: f64) -> String {
    if v.is_finite() && v == v.trunc() && v.abs() < 1e15 {
        format!("{v:.1}")
    } else {
        format!("{v}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::json::json_str;

    #[test]
    fn json_escapes_strings() {
        let mut s = String::new();
        json_str(&mut s, "a\"b\\c\nd\u{1}");
        assert_eq!(s, "\"a\\\"b\\\\c\\nd\\u0001\"");
    }

    #[test]
    fn float_formatting_round_trips() {
        assert_eq!(format_float(1.0), "1.0");
        assert_eq!(format_float(0.25), "0.25");
        assert_eq!(format_float(1e-7).parse::<f64>().unwrap(), 1e-7);
    }

    #[test]
    fn constraint_phrases_quote_the_range() {
        let sigma = ParamSpec::positive_float("sigma", 0.0, Some(100.0));
        assert_eq!(
            sigma.ty.describe_constraint("sigma").unwrap(),
            "0.0 < sigma <= 100.0"
        );
        let n = ParamSpec::int("n", Some(1), None);
        assert_eq!(n.ty.describe_constraint("n").unwrap(), "n >= 1");
    }
}
