//! The declaration macros: [`params!`](crate::params!),
//! [`param_enum!`](crate::param_enum!) and
//! [`param_choice!`](crate::param_choice!). They expand to the types of
//! this module; see each macro's docs.

/// Declares an operator's parameters struct and derives its [`Params`](crate::Params)
/// implementation: the schema, the checks and the decoding.
///
/// Each field is written as a struct field with a default after `=`
/// (leave it out for a required parameter). Its doc comment becomes the
/// parameter's doc; an optional `#[param(...)]` after the doc comment lists
/// constraint and unit calls on the field's [`Field`](crate::params::Field) builder
/// (`range(1, 255)`, `above(0.0)`, `at_most(MAX)`, `one_of(&[4, 8])`,
/// `odd`, `len(8)`, `unit("px")`). The type says the rest: integers, `f64`,
/// `bool`, `String`, enums from [`param_enum!`](crate::param_enum!),
/// choices from [`param_choice!`](crate::param_choice!),
/// [`StructuringElement`](crate::StructuringElement), [`Point`](crate::Point), `Vec<f64>`, [`InputPath`](crate::InputPath),
/// [`OutputPath`](crate::OutputPath).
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
/// and its [`ParamKind`](crate::ParamKind) and [`ParamEnum`](crate::ParamEnum) implementations. Each variant is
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
