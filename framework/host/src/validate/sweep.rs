//! The `[sweep]` table: the swept parameter and its trial values (each
//! checked like the parameter itself, and by the operator's own rules), the
//! metric, goal, table, `keep` and extra columns.

use super::{to_value, Checker};
use crate::codes::Code;
use crate::diagnostic::{did_you_mean, Problem, Span};
use crate::document::{self, Document, SKind, SValue};
use crate::graph::{Goal, Graph, Sweep, SweepColumn};
use crate::outcome::Limits;
use mmpipe_plugin_api::{ParamType, PortKind, Value};

impl Checker<'_> {
    pub(super) fn check_sweep(&mut self, decl: &document::SweepDecl) -> Option<Sweep> {
        let complete = self.nodes.len() == self.doc.nodes.len();
        let mut ok = true;
        let Some((param_text, param_span)) = &decl.param else {
            self.problems.push(
                Problem::error(
                    Code::SweepParam,
                    "[sweep] has no `param`",
                    decl.span,
                    "in this sweep",
                )
                .with_help("name the swept parameter as param = \"node.param\""),
            );
            return None;
        };
        let parts: Vec<&str> = param_text.split('.').collect();
        if parts.len() < 2 || parts.len() > 3 || parts.iter().any(|p| p.is_empty()) {
            self.problems.push(Problem::error(
                Code::SweepParam,
                format!("`{param_text}` is not node.param (or node.param.variant)"),
                *param_span,
                "expected node.param",
            ));
            return None;
        }
        let Some(node_index) = self.doc.nodes.iter().position(|n| n.id == parts[0]) else {
            let mut p = Problem::error(
                Code::UnknownNode,
                format!(
                    "the sweep names node `{}`, which the pipeline does not have",
                    parts[0]
                ),
                *param_span,
                "unknown node",
            );
            if let Some(s) = did_you_mean(parts[0], self.doc.nodes.iter().map(|n| n.id.as_str())) {
                p = p.with_help(format!("did you mean `{s}`?"));
            }
            self.problems.push(p);
            return None;
        };
        let op = self.doc.nodes[node_index]
            .op
            .as_ref()
            .and_then(|(name, _)| self.registry.providers(name).first().cloned())?;
        let Some(spec) = op.schema.find_param(parts[1]).cloned() else {
            let mut p = Problem::error(
                Code::UnknownParam,
                format!(
                    "operator `{}` has no parameter `{}` to sweep",
                    op.schema.name, parts[1]
                ),
                *param_span,
                "unknown parameter",
            );
            if let Some(s) = did_you_mean(parts[1], op.schema.params.iter().map(|p| p.name.as_str())) {
                p = p.with_help(format!("did you mean `{s}`?"));
            }
            self.problems.push(p);
            return None;
        };
        // A variant of a choice parameter is swept through its value.
        let variant = parts.get(2).copied();
        if let Some(v) = variant {
            let valued = matches!(&spec.ty, ParamType::Choice(vs) if vs.iter().any(|x| x.name == v && x.value.is_some()));
            if !valued {
                self.problems.push(Problem::error(
                    Code::SweepParam,
                    format!("`{}` has no variant `{v}` that carries a value", spec.name),
                    *param_span,
                    spec.ty.describe_constraint(&spec.name).unwrap_or_default(),
                ));
                return None;
            }
        }
        // The trial values, as written.
        let written: Vec<SValue> = match (&decl.values, &decl.range) {
            (Some(_), Some(r)) => {
                self.problems.push(Problem::error(
                    Code::SweepValues,
                    "a sweep takes `values` or `range`, not both",
                    r.span,
                    "remove one",
                ));
                return None;
            }
            (None, None) => {
                self.problems.push(
                    Problem::error(
                        Code::SweepValues,
                        "the sweep has no `values` or `range`",
                        decl.span,
                        "in this sweep",
                    )
                    .with_help("add values = [...] or range = { start = ..., stop = ..., step = ... }"),
                );
                return None;
            }
            (Some(v), None) => match &v.kind {
                SKind::Array(items) if !items.is_empty() => items.clone(),
                SKind::Array(_) => {
                    self.problems.push(Problem::error(
                        Code::SweepValues,
                        "the sweep's `values` is empty: nothing to try",
                        v.span,
                        "no values",
                    ));
                    return None;
                }
                _ => {
                    self.problems.push(Problem::error(
                        Code::SweepValues,
                        format!("`values` must be a list, found {}", v.described()),
                        v.span,
                        "expected a list",
                    ));
                    return None;
                }
            },
            (None, Some(r)) => self.range_values(r)?,
        };
        let mut values = Vec::with_capacity(written.len());
        let mut param_values = Vec::with_capacity(written.len());
        // The node as built, when it was, to ask its operator about each trial.
        let built = complete.then(|| self.nodes[node_index].clone());
        for item in &written {
            let full = match variant {
                Some(v) => SValue {
                    kind: SKind::Table(vec![(
                        document::SKey {
                            name: v.to_string(),
                            span: item.span,
                        },
                        item.clone(),
                    )]),
                    span: item.span,
                },
                None => item.clone(),
            };
            match (self.check_value(&spec, &full), to_value(item)) {
                (Ok(pv), Ok(v)) => {
                    if let Some(node) = &built {
                        let mut trial = node.params.clone();
                        if let Some(slot) = trial.iter_mut().find(|(n, _)| *n == spec.name) {
                            slot.1 = pv.clone();
                        }
                        let connected: Vec<bool> = node.inputs.iter().map(Option::is_some).collect();
                        let decl = &self.doc.nodes[node_index];
                        if !self.check_operator_rules(
                            decl,
                            &node.op,
                            &trial,
                            &connected,
                            Some((&spec.name, item.span)),
                        ) {
                            ok = false;
                        }
                    }
                    param_values.push(pv);
                    values.push(v);
                }
                (Err(p), _) | (_, Err(p)) => {
                    ok = false;
                    self.problems.push(p);
                }
            }
        }
        let goal = match &decl.goal {
            None => Goal::Minimize,
            Some((g, _)) if g == "minimize" => Goal::Minimize,
            Some((g, _)) if g == "maximize" => Goal::Maximize,
            Some((g, span)) => {
                self.problems.push(Problem::error(
                    Code::SweepGoal,
                    format!("goal \"{g}\" is neither \"minimize\" nor \"maximize\""),
                    *span,
                    "one of \"minimize\", \"maximize\"",
                ));
                return None;
            }
        };
        let Some((metric_text, metric_span)) = &decl.metric else {
            self.problems.push(
                Problem::error(
                    Code::SweepMetric,
                    "the sweep has no `metric`",
                    decl.span,
                    "in this sweep",
                )
                .with_help("name a scalar output as metric = \"node.port\""),
            );
            return None;
        };
        let metric = self.resolve_scalar(metric_text, *metric_span)?;
        let table = decl
            .table
            .as_ref()
            .map(|t| t.0.clone())
            .unwrap_or_else(|| "sweep".to_string());
        if table.is_empty() || table.contains(['/', '\\']) {
            let span = decl.table.as_ref().map(|t| t.1).unwrap_or(decl.span);
            self.problems.push(Problem::error(
                Code::SweepTable,
                "`table` is a file name stem without folders",
                span,
                "not a plain name",
            ));
            return None;
        }
        let keep_all = match &decl.keep {
            None => false,
            Some((k, _)) if k == "best" => false,
            Some((k, _)) if k == "all" => true,
            Some((k, span)) => {
                self.problems.push(Problem::error(
                    Code::SweepKeep,
                    format!("keep \"{k}\" is neither \"best\" nor \"all\""),
                    *span,
                    "one of \"best\", \"all\"",
                ));
                return None;
            }
        };
        let columns = self.sweep_columns(decl.columns.as_ref())?;
        if keep_all && complete && !self.trial_paths_differ(node_index, decl) {
            return None;
        }
        (ok && complete).then(|| Sweep {
            node: node_index,
            param: spec.name.clone(),
            column: variant.unwrap_or(&spec.name).to_string(),
            values,
            param_values,
            metric,
            metric_name: metric_text.clone(),
            goal,
            table,
            keep_all,
            columns,
            limits: column_limits(&spec.ty, variant),
        })
    }

    /// `columns = [...]`: each `node.port` names a scalar output, each
    /// `node.port.field` a field of a table or path output.
    pub(super) fn sweep_columns(&mut self, written: Option<&SValue>) -> Option<Vec<SweepColumn>> {
        let Some(v) = written else {
            return Some(Vec::new());
        };
        let SKind::Array(items) = &v.kind else {
            self.problems.push(Problem::error(
                Code::SweepColumns,
                format!(
                    "`columns` must be a list of \"node.port\" strings, found {}",
                    v.described()
                ),
                v.span,
                "expected a list",
            ));
            return None;
        };
        let mut columns = Vec::new();
        let mut ok = true;
        for item in items {
            let Some(text) = item.as_str() else {
                self.problems.push(Problem::error(
                    Code::SweepColumns,
                    format!("a column is a \"node.port\" string, found {}", item.described()),
                    item.span,
                    "expected a string",
                ));
                ok = false;
                continue;
            };
            let mut parts = text.splitn(3, '.');
            let (node_id, port) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
            let field = parts.next().map(str::to_string);
            let resolved = self
                .doc
                .nodes
                .iter()
                .position(|n| n.id == node_id)
                .and_then(|index| {
                    let op = self.doc.nodes[index]
                        .op
                        .as_ref()
                        .and_then(|(name, _)| self.registry.providers(name).first().cloned())?;
                    let port_index = op.schema.output_index(port)?;
                    Some((index, port_index, op.schema.outputs[port_index].kind.clone()))
                });
            match (resolved, &field) {
                (Some((node, port, PortKind::Scalar)), None) => columns.push(SweepColumn {
                    name: text.to_string(),
                    node,
                    port,
                    field: None,
                }),
                (Some((node, port, PortKind::Table | PortKind::Path)), Some(_)) => {
                    columns.push(SweepColumn {
                        name: text.to_string(),
                        node,
                        port,
                        field,
                    })
                }
                (Some((_, _, kind)), _) => {
                    self.problems.push(
                        Problem::error(
                            Code::SweepColumns,
                            format!("column `{text}` reads a {} output", kind.name()),
                            item.span,
                            "not a column",
                        )
                        .with_help("a column is a scalar output (node.port) or a field of a table or path output (node.port.field)"),
                    );
                    ok = false;
                }
                (None, _) => {
                    self.problems.push(Problem::error(
                        Code::SweepColumns,
                        format!("column `{text}` names no output of the pipeline"),
                        item.span,
                        "expected node.port or node.port.field",
                    ));
                    ok = false;
                }
            }
        }
        ok.then_some(columns)
    }

    /// With `keep = "all"` every trial runs the writers downstream of the
    /// swept node, so each of their output paths must hold `{value}`.
    pub(super) fn trial_paths_differ(&mut self, swept: usize, decl: &document::SweepDecl) -> bool {
        let n = self.nodes.len();
        let mut downstream = vec![false; n];
        downstream[swept] = true;
        // Nodes are not sorted; iterate to a fixed point (graphs are small).
        let mut changed = true;
        while changed {
            changed = false;
            for i in 0..n {
                if !downstream[i] && self.nodes[i].inputs.iter().flatten().any(|e| downstream[e.node]) {
                    downstream[i] = true;
                    changed = true;
                }
            }
        }
        let mut ok = true;
        for (i, node) in self.nodes.iter().enumerate() {
            if !downstream[i] {
                continue;
            }
            for spec in node
                .op
                .schema
                .params
                .iter()
                .filter(|p| p.ty == ParamType::OutputPath)
            {
                let path = node.param(&spec.name).and_then(Value::as_str).unwrap_or_default();
                if !path.contains("{value}") {
                    let span = decl.keep.as_ref().map(|k| k.1).unwrap_or(decl.span);
                    self.problems.push(
                        Problem::error(
                            Code::SweepKeep,
                            format!(
                                "with keep = \"all\" every trial writes, but `{}.{}` = \"{path}\" would be overwritten by each",
                                node.id, spec.name
                            ),
                            span,
                            "every trial runs its writers",
                        )
                        .with_help("put {value} in the file name, e.g. path = \"overlay-{value}.png\""),
                    );
                    ok = false;
                }
            }
        }
        ok
    }

    pub(super) fn range_values(&mut self, r: &SValue) -> Option<Vec<SValue>> {
        let get = |key: &str| -> Option<f64> {
            r.as_table()?
                .iter()
                .find(|(k, _)| k.name == key)
                .and_then(|(_, v)| match v.kind {
                    SKind::Int(i) => Some(i as f64),
                    SKind::Float(f) if f.is_finite() => Some(f),
                    _ => None,
                })
        };
        let (Some(start), Some(stop), Some(step)) = (get("start"), get("stop"), get("step")) else {
            self.problems.push(Problem::error(
                Code::SweepValues,
                "`range` needs finite numbers start, stop and step",
                r.span,
                "expected { start = ..., stop = ..., step = ... }",
            ));
            return None;
        };
        let count = ((stop - start) / step + 1e-9).floor() + 1.0;
        if step == 0.0 || !(1.0..=10_000.0).contains(&count) {
            self.problems.push(Problem::error(
                Code::SweepValues,
                format!("range from {start} to {stop} by {step} gives no values or more than 10000"),
                r.span,
                "empty or too long",
            ));
            return None;
        }
        let integral = [start, stop, step].iter().all(|v| v.fract() == 0.0)
            && r.as_table()?.iter().all(|(_, v)| matches!(v.kind, SKind::Int(_)));
        Some(
            (0..count as usize)
                .map(|i| {
                    let x = start + i as f64 * step;
                    // Round away binary noise (0.1 * 3 = 0.30000000000000004).
                    let x = (x * 1e12).round() / 1e12;
                    SValue {
                        kind: if integral {
                            SKind::Int(x as i64)
                        } else {
                            SKind::Float(x)
                        },
                        span: r.span,
                    }
                })
                .collect(),
        )
    }

    /// Resolves `node.port` to a scalar output.
    pub(super) fn resolve_scalar(&mut self, text: &str, span: Span) -> Option<(usize, usize)> {
        let Some((node_id, port)) = text.split_once('.') else {
            self.problems.push(Problem::error(
                Code::SweepMetric,
                format!("`{text}` is not node.port"),
                span,
                "expected node.port",
            ));
            return None;
        };
        let Some(index) = self.doc.nodes.iter().position(|n| n.id == node_id) else {
            let mut p = Problem::error(
                Code::UnknownNode,
                format!("the metric names node `{node_id}`, which the pipeline does not have"),
                span,
                "unknown node",
            );
            if let Some(s) = did_you_mean(node_id, self.doc.nodes.iter().map(|n| n.id.as_str())) {
                p = p.with_help(format!("did you mean `{s}`?"));
            }
            self.problems.push(p);
            return None;
        };
        let op = self.doc.nodes[index]
            .op
            .as_ref()
            .and_then(|(name, _)| self.registry.providers(name).first().cloned())?;
        let Some(port_index) = op.schema.output_index(port) else {
            let names: Vec<&str> = op.schema.outputs.iter().map(|p| p.name.as_str()).collect();
            self.problems.push(
                Problem::error(
                    Code::UnknownPort,
                    format!(
                        "node `{node_id}` ({}) has no output port `{port}`",
                        op.schema.name
                    ),
                    span,
                    "unknown output port",
                )
                .with_help(format!("output ports: {}", names.join(", "))),
            );
            return None;
        };
        let kind = &op.schema.outputs[port_index].kind;
        if *kind != PortKind::Scalar {
            self.problems.push(Problem::error(
                Code::SweepMetric,
                format!("the metric `{text}` is {}, not a scalar", kind.describe()),
                span,
                "not a scalar",
            ));
            return None;
        }
        Some((index, port_index))
    }
}

/// Refuses a sweep whose metric does not depend on the swept node: every
/// trial would measure the same thing.
pub(super) fn check_metric_depends_on_sweep(graph: &Graph, doc: &Document, problems: &mut Vec<Problem>) {
    let (Some(sweep), Some(decl)) = (&graph.sweep, &doc.sweep) else {
        return;
    };
    if !graph.descendants(sweep.node)[sweep.metric.0] {
        let span = decl.metric.as_ref().map(|m| m.1).unwrap_or(decl.span);
        problems.push(
            Problem::error(
                Code::SweepMetric,
                format!(
                    "the metric `{}` does not depend on the swept node `{}`",
                    sweep.metric_name, graph.nodes[sweep.node].id
                ),
                span,
                "every trial would measure the same thing",
            )
            .with_help("choose a scalar output downstream of the swept parameter"),
        );
    }
}

/// The declared bounds of a swept parameter, or of the swept variant of a
/// choice parameter.
fn column_limits(ty: &ParamType, variant: Option<&str>) -> Limits {
    let (min, max) = match ty {
        ParamType::Float { min, max, .. } => (*min, *max),
        ParamType::Int { min, max, .. } => (min.map(|m| m as f64), max.map(|m| m as f64)),
        ParamType::Choice(variants) => variants
            .iter()
            .find(|v| Some(v.name.as_str()) == variant)
            .and_then(|v| v.value)
            .unwrap_or((None, None)),
        _ => (None, None),
    };
    Limits { min, max }
}
