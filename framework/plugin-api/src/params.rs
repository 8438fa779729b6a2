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

mod check;
mod field;
mod kinds;
mod macros;
#[cfg(test)]
mod tests;

pub(crate) use check::article;
pub use check::{check_value, Location, ParamError, Violation};
pub use field::{Field, VariantRange};
pub use kinds::{DefaultFor, InputPath, OutputPath, ParamEnum, ParamKind, Point};

use crate::schema::{OpSchema, ParamSpec};
use crate::value::Value;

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
