//! Parameter values: names against the operator's schema, values through
//! the plugin API's own check (the function the operator's decoding runs,
//! so validation and the run cannot disagree), paths against the file
//! system, and finally the operator's own rules through its `check` entry.

use super::{clean, Checker};
use crate::codes::Code;
use crate::diagnostic::{did_you_mean, Problem, Span};
use crate::document::{NodeDecl, PortSel, SKind, SValue};
use mmpipe_plugin_api::params::Location;
use mmpipe_plugin_api::{ParamError, ParamSpec, ParamType, Value, Violation};
use std::path::Path;

impl Checker<'_> {
    pub(super) fn check_params(
        &mut self,
        decl: &NodeDecl,
        op: &crate::loader::OpHandle,
    ) -> Option<Vec<(String, Value)>> {
        let schema = &op.schema;
        let mut ok = true;
        let mut values: Vec<(String, Value)> = Vec::new();
        for (key, value) in &decl.params {
            match schema.find_param(&key.name) {
                None => {
                    ok = false;
                    let mut p = Problem::error(
                        Code::UnknownParam,
                        format!("operator `{}` has no parameter `{}`", schema.name, key.name),
                        key.span,
                        "unknown parameter",
                    );
                    let names = schema.params.iter().map(|p| p.name.as_str());
                    p = match did_you_mean(&key.name, names.clone()) {
                        Some(s) => p.with_help(format!("did you mean `{s}`?")),
                        None if schema.params.is_empty() => {
                            p.with_help(format!("`{}` takes no parameters", schema.name))
                        }
                        None => p.with_help(format!(
                            "`{}` takes: {}",
                            schema.name,
                            names.collect::<Vec<_>>().join(", ")
                        )),
                    };
                    self.problems.push(p);
                }
                Some(spec) => match self.check_value(spec, value) {
                    Ok(v) => values.push((spec.name.clone(), v)),
                    Err(p) => {
                        ok = false;
                        self.problems.push(p);
                    }
                },
            }
        }
        let mut ordered = Vec::with_capacity(schema.params.len());
        for spec in &schema.params {
            match values.iter().position(|(n, _)| *n == spec.name) {
                Some(i) => ordered.push(values.swap_remove(i)),
                None => match &spec.default {
                    Some(d) => ordered.push((spec.name.clone(), d.clone())),
                    None if ok || !decl.params.iter().any(|(k, _)| k.name == spec.name) => {
                        ok = false;
                        let constraint = spec
                            .ty
                            .describe_constraint(&spec.name)
                            .map(|c| format!(", {c}"))
                            .unwrap_or_default();
                        self.problems.push(
                            Problem::error(
                                Code::MissingParam,
                                format!(
                                    "node `{}` ({}) is missing required parameter `{}`",
                                    decl.id, schema.name, spec.name
                                ),
                                decl.id_span,
                                "in this node",
                            )
                            .with_help(format!(
                                "add `{} = ...` ({}{constraint}){}",
                                spec.name,
                                spec.ty.name(),
                                if spec.doc.is_empty() {
                                    String::new()
                                } else {
                                    format!(": {}", spec.doc)
                                }
                            )),
                        );
                    }
                    None => {}
                },
            }
        }
        ok.then_some(ordered)
    }

    /// Checks a value with the plugin API's own check (the one the operator
    /// runs), then, for paths, against the file system.
    pub(super) fn check_value(&self, spec: &ParamSpec, v: &SValue) -> Result<Value, Problem> {
        let value = to_value(v)?;
        let checked =
            mmpipe_plugin_api::params::check_value(spec, &value).map_err(|e| param_problem(spec, &e, v))?;
        match spec.ty {
            ParamType::InputPath => {
                let s = checked.as_str().unwrap_or_default();
                let path = clean(&self.base_dir.join(s));
                if !path.is_file() {
                    return Err(Problem::error(
                        Code::InputMissing,
                        format!("input file {} does not exist", path.display()),
                        v.span,
                        "no such file",
                    )
                    .with_help(self.path_base_help(v)));
                }
                Ok(Value::Str(path.to_string_lossy().into_owned()))
            }
            ParamType::OutputPath => {
                let s = checked.as_str().unwrap_or_default();
                let path = clean(&self.output_dir.join(s));
                if path.is_dir() || s.ends_with('/') {
                    return Err(Problem::error(
                        Code::OutputIsDir,
                        format!("cannot write {}: it is a folder", path.display()),
                        v.span,
                        "a folder",
                    ));
                }
                let parent = path.parent().map(Path::to_path_buf).unwrap_or_default();
                // Folders below the output folder are created before the run;
                // anywhere else the folder must already exist.
                if !parent.is_dir() && !path.starts_with(self.output_dir) {
                    return Err(Problem::error(
                        Code::OutputDirMissing,
                        format!(
                            "cannot write {}: folder {} does not exist",
                            path.display(),
                            parent.display()
                        ),
                        v.span,
                        "folder missing",
                    )
                    .with_help("create the folder first, or write below the pipeline's output_dir"));
                }
                Ok(Value::Str(path.to_string_lossy().into_owned()))
            }
            _ => Ok(checked),
        }
    }

    /// Says which folder a relative path was resolved against: the current
    /// one for a path given on the command line (`--input`, `--set`,
    /// `mmpipe apply --in`), the pipeline file's for one written in it.
    fn path_base_help(&self, v: &SValue) -> String {
        let origin = self.sources.name(v.span.source);
        if origin.starts_with("--") {
            let cwd = std::env::current_dir().unwrap_or_default();
            format!(
                "a relative path given on the command line ({origin}) is resolved against the current folder, {}",
                cwd.display()
            )
        } else {
            format!(
                "relative paths in the pipeline are resolved against its folder, {}",
                self.base_dir.display()
            )
        }
    }

    /// Asks the node's operator whether it accepts its parameters (the rules
    /// its schema cannot express); a refusal points at the parameter it
    /// names when the node sets it, else at the node.
    pub(super) fn check_operator_rules(
        &mut self,
        decl: &NodeDecl,
        op: &crate::loader::OpHandle,
        params: &[(String, Value)],
        connected: &[bool],
        trial: Option<(&str, Span)>,
    ) -> bool {
        let Err(refusal) = op.check_params(params, connected) else {
            return true;
        };
        // The refusal names a parameter, or an input port for a rule about
        // which inputs are connected.
        let written = decl
            .params
            .iter()
            .find(|(k, _)| k.name == refusal.param)
            .map(|(_, v)| v.span);
        let port_index = op.schema.input_index(&refusal.param);
        let wired = decl
            .inputs
            .iter()
            .find(|i| match &i.port {
                PortSel::Named(p) => *p == refusal.param,
                PortSel::Position(k) => Some(*k) == port_index,
            })
            .map(|i| i.port_span);
        let (span, label) = match (trial, written.or(wired)) {
            (Some((swept, span)), _) if swept == refusal.param => (span, "in this trial".to_string()),
            (_, Some(span)) => (span, format!("refused by `{}`", op.schema.name)),
            _ => (decl.id_span, format!("refused by `{}`", op.schema.name)),
        };
        let (code, message) = if refusal.panicked {
            (
                Code::CheckPanicked,
                format!(
                    "`{}` panicked while checking the parameters of node `{}`: {}",
                    op.schema.name, decl.id, refusal.message
                ),
            )
        } else {
            (Code::InvalidParam, refusal.message)
        };
        self.problems.push(Problem::error(code, message, span, label));
        false
    }
}

/// The diagnostic for a value the plugin API's check refused, pointing at
/// the part of the written value the check names.
pub(super) fn param_problem(spec: &ParamSpec, e: &ParamError, v: &SValue) -> Problem {
    let name = &spec.name;
    let span = match (e.location, &v.kind) {
        (Location::Item(i), SKind::Array(items)) => items.get(i).map_or(v.span, |item| item.span),
        (Location::Key, SKind::Table(entries)) if entries.len() == 1 => entries[0].0.span,
        (Location::Entry, SKind::Table(entries)) if entries.len() == 1 => entries[0].1.span,
        _ => v.span,
    };
    let allowed = e.allowed.clone().unwrap_or_default();
    let message = e.to_string();
    match &e.violation {
        Violation::WrongType { expected, .. } => {
            let p = Problem::error(Code::WrongType, message, span, format!("expected {expected}"));
            match &e.allowed {
                Some(c) => p.with_help(format!("allowed: {c}")),
                None => p,
            }
        }
        Violation::NotFinite { .. } => Problem::error(Code::NotFinite, message, span, "not finite"),
        Violation::OutOfRange { .. } | Violation::ItemOutOfRange { .. } => {
            let p = Problem::error(Code::OutOfRange, message, span, format!("allowed: {allowed}"));
            if matches!(e.violation, Violation::OutOfRange { .. }) {
                p.with_help(format!("`{name}` must satisfy {allowed}"))
            } else {
                p
            }
        }
        Violation::NotAllowed { value } => match &spec.ty {
            ParamType::Enum(values) => {
                let mut p = Problem::error(Code::BadEnum, message, span, allowed);
                let given = value.trim_matches('"');
                if let Some(close) = did_you_mean(given, values.iter().map(String::as_str)) {
                    p = p.with_help(format!("did you mean \"{close}\"?"));
                }
                p
            }
            _ => Problem::error(Code::OutOfRange, message, span, format!("allowed: {allowed}"))
                .with_help(format!("`{name}` must be {allowed}")),
        },
        Violation::EmptyList => Problem::error(Code::EmptyList, message, span, "needs at least one value"),
        Violation::WrongLength { expected, .. } => Problem::error(
            Code::WrongLength,
            message,
            span,
            format!("takes {expected} values"),
        ),
        Violation::StructuringElement(_) => {
            Problem::error(Code::BadSe, message, span, "invalid structuring element").with_help(
                "write square:n, rect:WxH, cross:n (odd sizes), disk:r, or a 0/1 matrix with odd sides",
            )
        }
        Violation::VariantValueOutOfRange { .. } => {
            Problem::error(Code::OutOfRange, message, span, format!("allowed: {allowed}"))
        }
        Violation::ChoiceNeedsValue { .. }
        | Violation::ChoiceTakesNoValue { .. }
        | Violation::UnknownVariant { .. }
        | Violation::NoSuchVariant { .. } => Problem::error(Code::BadChoice, message, span, allowed),
        _ => Problem::error(Code::InvalidParam, message, span, "invalid value"),
    }
}

pub(super) fn to_value(v: &SValue) -> Result<Value, Problem> {
    Ok(match &v.kind {
        SKind::Bool(b) => Value::Bool(*b),
        SKind::Int(i) => Value::Int(*i),
        SKind::Float(f) => Value::Float(*f),
        SKind::Str(s) => Value::Str(s.clone()),
        SKind::Datetime(_) => {
            return Err(Problem::error(
                Code::WrongType,
                "dates are not valid parameter values",
                v.span,
                "a date",
            ))
        }
        SKind::Array(items) => Value::List(items.iter().map(to_value).collect::<Result<_, _>>()?),
        SKind::Table(entries) => Value::Table(
            entries
                .iter()
                .map(|(k, v)| Ok((k.name.clone(), to_value(v)?)))
                .collect::<Result<_, Problem>>()?,
        ),
    })
}
