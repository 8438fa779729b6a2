//! Declaring one field: the [`Field`] builder the `params!` macro calls,
//! and the range of a choice variant's value ([`VariantRange`]).

use super::{check_value, DefaultFor, ParamKind};
use crate::schema::ParamSpec;
use std::marker::PhantomData;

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
    pub(super) spec: ParamSpec,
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

    /// The bounds, as [`ChoiceVariant::value`](crate::ChoiceVariant::value) holds them.
    pub fn bounds(self) -> (Option<f64>, Option<f64>) {
        (self.min, self.max)
    }
}
