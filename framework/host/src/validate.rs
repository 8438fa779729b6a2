//! The second phase of reading a pipeline: checking it against the loaded
//! operators' schemas, before any operator runs.
//!
//! Every problem is collected, each pointing at the text it concerns:
//! unknown operators (with a did-you-mean), unknown, missing, ill-typed or
//! out-of-range parameters (quoting the allowed range), unknown nodes and
//! ports, unconnected inputs, port type mismatches naming both ends, cycles
//! (printed as their chain), missing input files and output directories.
//! The result is a resolved [`Graph`]: operators bound, defaults filled in,
//! paths made absolute.

use crate::diagnostic::{did_you_mean, Problem, SourceId, Sources, Span};
use crate::document::{self, Document, NodeDecl, PortSel, SKind, SValue};
use crate::graph::{Edge, Goal, Graph, Node, Sweep, SweepColumn};
use crate::loader::Registry;
use mmpipe_plugin_api::params::Location;
use mmpipe_plugin_api::{ParamError, ParamSpec, ParamType, PixelFormat, PortKind, Value, Violation};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Options that change how a pipeline is read.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// `node.param=value` overrides, applied before validation.
    pub sets: Vec<String>,
    /// Overrides `[pipeline] output_dir`.
    pub output_dir: Option<PathBuf>,
    /// `NAME=FILE`: files replacing the pipeline's named inputs.
    pub inputs: Vec<String>,
}

/// The outcome of reading a pipeline.
#[derive(Debug)]
pub struct Checked {
    /// Texts the problems point into.
    pub sources: Sources,
    /// The graph, when there were no errors.
    pub graph: Option<Graph>,
    /// Errors and warnings, in the order found.
    pub problems: Vec<Problem>,
}

impl Checked {
    /// Whether any problem is an error.
    pub fn has_errors(&self) -> bool {
        self.problems.iter().any(|p| !p.warning)
    }
}

/// Reads, checks and resolves a pipeline file.
pub fn load_file(path: &Path, options: &LoadOptions, registry: &Registry) -> Checked {
    let mut sources = Sources::default();
    let display = path.display().to_string();
    match std::fs::read(path) {
        Ok(bytes) => match String::from_utf8(bytes) {
            Ok(text) => {
                let id = sources.add(display, text);
                let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
                check_source(sources, id, &base, options, registry)
            }
            Err(_) => {
                let id = sources.add(display.clone(), "");
                Checked {
                    problems: vec![Problem::error(
                        "mmpipe::not_text",
                        format!("{display} is not a text file (not UTF-8)"),
                        Span::new(id, 0..0),
                        "",
                    )],
                    sources,
                    graph: None,
                }
            }
        },
        Err(e) => {
            let id = sources.add(display.clone(), "");
            Checked {
                problems: vec![Problem::error(
                    "mmpipe::read_failed",
                    format!("cannot read {display}: {e}"),
                    Span::new(id, 0..0),
                    "",
                )],
                sources,
                graph: None,
            }
        }
    }
}

/// Checks a pipeline given as text (`base_dir` resolves relative paths).
pub fn load_text(
    name: &str,
    text: &str,
    base_dir: &Path,
    options: &LoadOptions,
    registry: &Registry,
) -> Checked {
    let mut sources = Sources::default();
    let id = sources.add(name, text);
    check_source(sources, id, base_dir, options, registry)
}

fn check_source(
    mut sources: Sources,
    id: SourceId,
    base_dir: &Path,
    options: &LoadOptions,
    registry: &Registry,
) -> Checked {
    let (mut doc, mut problems) = document::parse(&sources, id);
    apply_sets(&mut doc, &options.sets, &mut sources, &mut problems);
    apply_inputs(&mut doc, &options.inputs, &mut sources, &mut problems);
    if problems.iter().any(|p| p.code == "mmpipe::toml_syntax") {
        return Checked {
            sources,
            graph: None,
            problems,
        };
    }
    let base_dir = absolute(base_dir);
    let output_dir = match (&options.output_dir, &doc.meta.output_dir) {
        (Some(dir), _) => absolute(dir),
        (None, Some((dir, _))) => clean(&base_dir.join(dir)),
        (None, None) => base_dir.clone(),
    };
    let mut checker = Checker {
        registry,
        doc: &doc,
        base_dir: &base_dir,
        output_dir: &output_dir,
        problems: &mut problems,
        nodes: Vec::new(),
    };
    checker.check_nodes();
    let sweep = doc.sweep.as_ref().and_then(|decl| checker.check_sweep(decl));
    let nodes = std::mem::take(&mut checker.nodes);
    let mut graph = Graph {
        name: doc.meta.name.clone().unwrap_or_else(|| "pipeline".to_string()),
        description: doc.meta.description.clone().unwrap_or_default(),
        nodes,
        base_dir,
        output_dir,
        sweep,
    };
    if !problems.iter().any(|p| !p.warning) {
        check_cycles(&graph, &mut problems);
    }
    if let (Some(sweep), Some(decl), false) = (&graph.sweep, &doc.sweep, problems.iter().any(|p| !p.warning))
    {
        if !graph.descendants(sweep.node)[sweep.metric.0] {
            let span = decl.metric.as_ref().map(|m| m.1).unwrap_or(decl.span);
            problems.push(
                Problem::error(
                    "mmpipe::sweep_metric",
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
    if !problems.iter().any(|p| !p.warning) {
        check_formats(&mut graph, &mut problems);
    }
    let ok = !problems.iter().any(|p| !p.warning);
    Checked {
        sources,
        graph: ok.then_some(graph),
        problems,
    }
}

fn absolute(p: &Path) -> PathBuf {
    if p.is_absolute() {
        clean(p)
    } else {
        clean(
            &std::env::current_dir()
                .map(|d| d.join(p))
                .unwrap_or_else(|_| p.to_path_buf()),
        )
    }
}

/// Removes `.` and `name/..` pairs without touching the file system, so
/// messages show `out/x.png` rather than `pipelines/../out/x.png`.
pub fn clean(p: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => match out.components().next_back() {
                Some(Component::Normal(_)) => {
                    out.pop();
                }
                Some(Component::RootDir | Component::Prefix(_)) => {}
                _ => out.push(".."),
            },
            other => out.push(other.as_os_str()),
        }
    }
    out
}

/// Applies `node.param=value` overrides; each gets a source of its own.
fn apply_sets(doc: &mut Document, sets: &[String], sources: &mut Sources, problems: &mut Vec<Problem>) {
    for set in sets {
        let id = sources.add("--set", set.clone());
        let Some((target, value_text)) = set.split_once('=') else {
            problems.push(Problem::error(
                "mmpipe::bad_set",
                format!("`--set {set}` is not of the form node.param=value"),
                Span::new(id, 0..set.len()),
                "expected node.param=value",
            ));
            continue;
        };
        let Some((node_id, param)) = target.split_once('.') else {
            problems.push(Problem::error(
                "mmpipe::bad_set",
                format!("`--set {set}` does not name a node and a parameter"),
                Span::new(id, 0..target.len()),
                "expected node.param",
            ));
            continue;
        };
        let value = document::parse_cli_value(value_text, id, target.len() + 1);
        let key = document::SKey {
            name: param.to_string(),
            span: Span::new(id, node_id.len() + 1..target.len()),
        };
        if node_id == "sweep" && !doc.nodes.iter().any(|n| n.id == "sweep") {
            set_sweep(doc, &key, value, problems);
            continue;
        }
        match doc.nodes.iter_mut().find(|n| n.id == node_id) {
            Some(node) => match node.params.iter_mut().find(|(k, _)| k.name == param) {
                Some(entry) => *entry = (key, value),
                None => node.params.push((key, value)),
            },
            None => {
                let mut p = Problem::error(
                    "mmpipe::unknown_node",
                    format!("`--set` names node `{node_id}`, which the pipeline does not have"),
                    Span::new(id, 0..node_id.len()),
                    "unknown node",
                );
                if let Some(s) = did_you_mean(node_id, doc.nodes.iter().map(|n| n.id.as_str())) {
                    p = p.with_help(format!("did you mean `{s}`?"));
                }
                problems.push(p);
            }
        }
    }
}

/// Replaces named inputs by `load` nodes reading the given files: every
/// connection from the declared output is rewired to the new node, and a
/// producer left without consumers is dropped (it would compute nothing
/// anyone reads).
fn apply_inputs(doc: &mut Document, inputs: &[String], sources: &mut Sources, problems: &mut Vec<Problem>) {
    for spec in inputs {
        let id = sources.add("--input", spec.clone());
        let Some((name, file)) = spec.split_once('=') else {
            problems.push(Problem::error(
                "mmpipe::bad_input",
                format!("`--input {spec}` is not of the form NAME=FILE"),
                Span::new(id, 0..spec.len()),
                "expected NAME=FILE",
            ));
            continue;
        };
        let Some((_, declared)) = doc.meta.inputs.iter().find(|(k, _)| k.name == name).cloned() else {
            let names: Vec<&str> = doc.meta.inputs.iter().map(|(k, _)| k.name.as_str()).collect();
            let mut p = Problem::error(
                "mmpipe::unknown_input",
                format!("the pipeline has no input named `{name}`"),
                Span::new(id, 0..name.len()),
                "unknown input",
            );
            p = if names.is_empty() {
                p.with_help("declare inputs in [pipeline] as inputs = { image = \"node.port\" }")
            } else {
                p.with_help(format!("inputs: {}", names.join(", ")))
            };
            problems.push(p);
            continue;
        };
        let node_id = format!("input_{name}");
        let path = absolute(Path::new(file)).to_string_lossy().into_owned();
        let value_span = Span::new(id, name.len() + 1..spec.len());
        let matches = |r: &document::OutputRef| {
            r.node == declared.node
                && (r.port == declared.port || r.port.is_none() || declared.port.is_none())
        };
        for node in &mut doc.nodes {
            for input in &mut node.inputs {
                if matches(&input.from) {
                    input.from = document::OutputRef {
                        node: node_id.clone(),
                        port: None,
                        span: input.from.span,
                    };
                }
            }
        }
        let still_used = doc
            .nodes
            .iter()
            .any(|n| n.inputs.iter().any(|i| i.from.node == declared.node));
        if !still_used {
            doc.nodes.retain(|n| n.id != declared.node);
        }
        doc.nodes.insert(
            0,
            NodeDecl {
                id: node_id,
                id_span: Span::new(id, 0..name.len()),
                op: Some(("load".to_string(), Span::new(id, 0..name.len()))),
                plugin: None,
                inputs: Vec::new(),
                params: vec![(
                    document::SKey {
                        name: "path".into(),
                        span: value_span,
                    },
                    SValue {
                        kind: SKind::Str(path),
                        span: value_span,
                    },
                )],
            },
        );
    }
}

/// `--set sweep.KEY=VALUE`: changes the pipeline's `[sweep]`.
fn set_sweep(doc: &mut Document, key: &document::SKey, value: SValue, problems: &mut Vec<Problem>) {
    let Some(sweep) = doc.sweep.as_mut() else {
        problems.push(Problem::error(
            "mmpipe::bad_set",
            "`--set sweep.*` changes a sweep, but the pipeline has no [sweep]",
            key.span,
            "no sweep",
        ));
        return;
    };
    let text = |v: &SValue| v.as_str().map(|s| (s.to_string(), v.span));
    let string_key = |slot: &mut Option<(String, Span)>, problems: &mut Vec<Problem>| match text(&value) {
        Some(t) => *slot = Some(t),
        None => problems.push(Problem::error(
            "mmpipe::wrong_type",
            format!("`sweep.{}` must be a string", key.name),
            value.span,
            "expected a string",
        )),
    };
    match key.name.as_str() {
        "values" => {
            sweep.values = Some(value.clone());
            sweep.range = None;
        }
        "range" => {
            sweep.range = Some(value.clone());
            sweep.values = None;
        }
        "param" => string_key(&mut sweep.param, problems),
        "metric" => string_key(&mut sweep.metric, problems),
        "goal" => string_key(&mut sweep.goal, problems),
        "table" => string_key(&mut sweep.table, problems),
        "keep" => string_key(&mut sweep.keep, problems),
        "columns" => sweep.columns = Some(value.clone()),
        other => problems.push(
            Problem::error(
                "mmpipe::unknown_key",
                format!("unknown key `{other}` in [sweep]"),
                key.span,
                "unknown key",
            )
            .with_help("[sweep] takes param, values, range, metric, goal, table, keep, columns"),
        ),
    }
}

struct Checker<'a> {
    registry: &'a Registry,
    doc: &'a Document,
    base_dir: &'a Path,
    output_dir: &'a Path,
    problems: &'a mut Vec<Problem>,
    nodes: Vec<Node>,
}

impl Checker<'_> {
    fn check_nodes(&mut self) {
        // Bind operators first, so inputs can be checked against producers.
        let bound: Vec<Option<crate::loader::OpHandle>> =
            self.doc.nodes.iter().map(|n| self.bind_op(n)).collect();
        for (decl, op) in self.doc.nodes.iter().zip(&bound) {
            let Some(op) = op else { continue };
            let params = self.check_params(decl, op);
            let inputs = self.check_inputs(decl, op, &bound);
            if let (Some(params), Some(inputs)) = (params, inputs) {
                let connected: Vec<bool> = inputs.iter().map(Option::is_some).collect();
                if !self.check_operator_rules(decl, op, &params, &connected, None) {
                    continue;
                }
                self.nodes.push(Node {
                    id: decl.id.clone(),
                    span: decl.id_span,
                    plugin: self.registry.plugins[op.plugin].name.clone(),
                    op: op.clone(),
                    params,
                    inputs,
                    output_formats: Vec::new(),
                });
            }
        }
        // Node indices in edges refer to declaration order; when a node failed
        // to resolve, the graph is not used, so gaps do not matter.
    }

    fn check_sweep(&mut self, decl: &document::SweepDecl) -> Option<Sweep> {
        let complete = self.nodes.len() == self.doc.nodes.len();
        let mut ok = true;
        let Some((param_text, param_span)) = &decl.param else {
            self.problems.push(
                Problem::error(
                    "mmpipe::sweep_param",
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
                "mmpipe::sweep_param",
                format!("`{param_text}` is not node.param (or node.param.variant)"),
                *param_span,
                "expected node.param",
            ));
            return None;
        }
        let Some(node_index) = self.doc.nodes.iter().position(|n| n.id == parts[0]) else {
            let mut p = Problem::error(
                "mmpipe::unknown_node",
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
                "mmpipe::unknown_param",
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
                    "mmpipe::sweep_param",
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
                    "mmpipe::sweep_values",
                    "a sweep takes `values` or `range`, not both",
                    r.span,
                    "remove one",
                ));
                return None;
            }
            (None, None) => {
                self.problems.push(
                    Problem::error(
                        "mmpipe::sweep_values",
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
                        "mmpipe::sweep_values",
                        "the sweep's `values` is empty: nothing to try",
                        v.span,
                        "no values",
                    ));
                    return None;
                }
                _ => {
                    self.problems.push(Problem::error(
                        "mmpipe::sweep_values",
                        format!("`values` must be a list, found a {}", v.type_name()),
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
                    "mmpipe::sweep_goal",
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
                    "mmpipe::sweep_metric",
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
                "mmpipe::sweep_table",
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
                    "mmpipe::sweep_keep",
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
        })
    }

    /// `columns = [...]`: each `node.port` names a scalar output, each
    /// `node.port.field` a field of a table or path output.
    fn sweep_columns(&mut self, written: Option<&SValue>) -> Option<Vec<SweepColumn>> {
        let Some(v) = written else {
            return Some(Vec::new());
        };
        let SKind::Array(items) = &v.kind else {
            self.problems.push(Problem::error(
                "mmpipe::sweep_columns",
                format!(
                    "`columns` must be a list of \"node.port\" strings, found a {}",
                    v.type_name()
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
                    "mmpipe::sweep_columns",
                    format!("a column is a \"node.port\" string, found a {}", item.type_name()),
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
                            "mmpipe::sweep_columns",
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
                        "mmpipe::sweep_columns",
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
    fn trial_paths_differ(&mut self, swept: usize, decl: &document::SweepDecl) -> bool {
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
                            "mmpipe::sweep_keep",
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

    fn range_values(&mut self, r: &SValue) -> Option<Vec<SValue>> {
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
                "mmpipe::sweep_values",
                "`range` needs finite numbers start, stop and step",
                r.span,
                "expected { start = ..., stop = ..., step = ... }",
            ));
            return None;
        };
        let count = ((stop - start) / step + 1e-9).floor() + 1.0;
        if step == 0.0 || !(1.0..=10_000.0).contains(&count) {
            self.problems.push(Problem::error(
                "mmpipe::sweep_values",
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
    fn resolve_scalar(&mut self, text: &str, span: Span) -> Option<(usize, usize)> {
        let Some((node_id, port)) = text.split_once('.') else {
            self.problems.push(Problem::error(
                "mmpipe::sweep_metric",
                format!("`{text}` is not node.port"),
                span,
                "expected node.port",
            ));
            return None;
        };
        let Some(index) = self.doc.nodes.iter().position(|n| n.id == node_id) else {
            let mut p = Problem::error(
                "mmpipe::unknown_node",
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
                    "mmpipe::unknown_port",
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
                "mmpipe::sweep_metric",
                format!("the metric `{text}` is {}, not a scalar", kind.describe()),
                span,
                "not a scalar",
            ));
            return None;
        }
        Some((index, port_index))
    }

    fn bind_op(&mut self, decl: &NodeDecl) -> Option<crate::loader::OpHandle> {
        let (name, span) = decl.op.as_ref()?;
        let providers = self.registry.providers(name);
        if providers.is_empty() {
            let mut p = Problem::error(
                "mmpipe::unknown_op",
                format!("unknown operator `{name}` in node `{}`", decl.id),
                *span,
                "no loaded plugin provides this operator",
            );
            let dirs: Vec<String> = self
                .registry
                .searched
                .iter()
                .map(|d| d.display().to_string())
                .collect();
            let searched = if dirs.is_empty() {
                "no plugin folders were searched".to_string()
            } else {
                format!("plugins were searched in: {}", dirs.join(", "))
            };
            p = if self.registry.ops.is_empty() {
                p.with_help(format!(
                    "no plugins were found; searched: {}. Put plugin libraries in one of these, or pass --plugin-dir / set MMPIPE_PLUGIN_PATH",
                    dirs.join(", ")
                ))
            } else if let Some(shipped) = crate::catalogue::shipped_provider(name) {
                p.with_help(format!(
                    "`{name}` comes with mmpipe's `{}` plugin ({}, built by the crate {}), which is not loaded; \
                     {searched}. Pass its folder with --plugin-dir or MMPIPE_PLUGIN_PATH \
                     (in a plugin crate's tests: add {} to [dev-dependencies])",
                    shipped.name,
                    crate::catalogue::library_file(shipped.crate_name),
                    shipped.crate_name,
                    shipped.crate_name
                ))
            } else if let Some(s) = did_you_mean(name, self.registry.op_names()) {
                p.with_help(format!("did you mean `{s}`?"))
            } else {
                p.with_help(format!(
                    "available operators: {}; {searched} (add folders with --plugin-dir or MMPIPE_PLUGIN_PATH)",
                    self.registry.op_names().collect::<Vec<_>>().join(", ")
                ))
            };
            self.problems.push(p);
            return None;
        }
        if let Some((pin, pin_span)) = &decl.plugin {
            return match providers
                .iter()
                .find(|h| &self.registry.plugins[h.plugin].name == pin)
            {
                Some(h) => Some(h.clone()),
                None => {
                    let names: Vec<&str> = providers
                        .iter()
                        .map(|h| self.registry.plugins[h.plugin].name.as_str())
                        .collect();
                    self.problems.push(
                        Problem::error(
                            "mmpipe::unknown_plugin",
                            format!("plugin `{pin}` does not provide operator `{name}`"),
                            *pin_span,
                            "no such provider",
                        )
                        .with_help(format!("`{name}` is provided by: {}", names.join(", "))),
                    );
                    None
                }
            };
        }
        if providers.len() > 1 {
            let list: Vec<String> = providers
                .iter()
                .map(|h| {
                    let p = &self.registry.plugins[h.plugin];
                    format!("`{}` ({})", p.name, p.path.display())
                })
                .collect();
            self.problems.push(
                Problem::error(
                    "mmpipe::ambiguous_op",
                    format!(
                        "operator `{name}` is provided by more than one plugin: {}",
                        list.join(" and ")
                    ),
                    *span,
                    "ambiguous",
                )
                .with_help(format!(
                    "pin one in the node, e.g. plugin = \"{}\"",
                    self.registry.plugins[providers[0].plugin].name
                )),
            );
            return None;
        }
        Some(providers[0].clone())
    }

    fn check_params(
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
                        "mmpipe::unknown_param",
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
                                "mmpipe::missing_param",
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
    fn check_value(&self, spec: &ParamSpec, v: &SValue) -> Result<Value, Problem> {
        let value = to_value(v)?;
        let checked =
            mmpipe_plugin_api::params::check_value(spec, &value).map_err(|e| param_problem(spec, &e, v))?;
        match spec.ty {
            ParamType::InputPath => {
                let s = checked.as_str().unwrap_or_default();
                let path = clean(&self.base_dir.join(s));
                if !path.is_file() {
                    return Err(Problem::error(
                        "mmpipe::input_missing",
                        format!("input file {} does not exist", path.display()),
                        v.span,
                        "no such file",
                    )
                    .with_help("relative paths are resolved against the pipeline file's folder"));
                }
                Ok(Value::Str(path.to_string_lossy().into_owned()))
            }
            ParamType::OutputPath => {
                let s = checked.as_str().unwrap_or_default();
                let path = clean(&self.output_dir.join(s));
                if path.is_dir() || s.ends_with('/') {
                    return Err(Problem::error(
                        "mmpipe::output_is_dir",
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
                        "mmpipe::output_dir_missing",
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

    /// Asks the node's operator whether it accepts its parameters (the rules
    /// its schema cannot express); a refusal points at the parameter it
    /// names when the node sets it, else at the node.
    fn check_operator_rules(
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
                "mmpipe::check_panicked",
                format!(
                    "`{}` panicked while checking the parameters of node `{}`: {}",
                    op.schema.name, decl.id, refusal.message
                ),
            )
        } else {
            ("mmpipe::invalid_param", refusal.message)
        };
        self.problems.push(Problem::error(code, message, span, label));
        false
    }

    fn check_inputs(
        &mut self,
        decl: &NodeDecl,
        op: &crate::loader::OpHandle,
        bound: &[Option<crate::loader::OpHandle>],
    ) -> Option<Vec<Option<Edge>>> {
        let schema = &op.schema;
        let mut ok = true;
        let mut edges: Vec<Option<Edge>> = vec![None; schema.inputs.len()];
        let mut spans: Vec<Option<Span>> = vec![None; schema.inputs.len()];
        for input in &decl.inputs {
            let port_index = match &input.port {
                PortSel::Named(name) => schema.input_index(name),
                PortSel::Position(i) => (*i < schema.inputs.len()).then_some(*i),
            };
            let Some(port_index) = port_index else {
                ok = false;
                let p = match &input.port {
                    PortSel::Named(name) => {
                        let mut p = Problem::error(
                            "mmpipe::unknown_port",
                            format!("operator `{}` has no input port `{name}`", schema.name),
                            input.port_span,
                            "unknown input port",
                        );
                        let names = schema.inputs.iter().map(|p| p.name.as_str());
                        p = match did_you_mean(name, names.clone()) {
                            Some(s) => p.with_help(format!("did you mean `{s}`?")),
                            None if schema.inputs.is_empty() => {
                                p.with_help(format!("`{}` takes no inputs", schema.name))
                            }
                            None => {
                                p.with_help(format!("input ports: {}", names.collect::<Vec<_>>().join(", ")))
                            }
                        };
                        p
                    }
                    PortSel::Position(i) => Problem::error(
                        "mmpipe::unknown_port",
                        format!(
                            "operator `{}` has {} input port(s), this is input #{}",
                            schema.name,
                            schema.inputs.len(),
                            i + 1
                        ),
                        input.port_span,
                        "too many inputs",
                    ),
                };
                self.problems.push(p);
                continue;
            };
            if let Some(prev) = spans[port_index] {
                ok = false;
                self.problems.push(
                    Problem::error(
                        "mmpipe::duplicate_input",
                        format!(
                            "input `{}` of node `{}` is connected twice",
                            schema.inputs[port_index].name, decl.id
                        ),
                        input.port_span,
                        "second connection",
                    )
                    .with_label(prev, "first connection"),
                );
                continue;
            }
            spans[port_index] = Some(input.from.span);
            let from = &input.from;
            let Some(producer_index) = self.doc.nodes.iter().position(|n| n.id == from.node) else {
                ok = false;
                let mut p = Problem::error(
                    "mmpipe::unknown_node",
                    format!(
                        "node `{}` takes input from `{}`, which is not a node of this pipeline",
                        decl.id, from.node
                    ),
                    from.span,
                    "unknown node",
                );
                if let Some(s) = did_you_mean(&from.node, self.doc.nodes.iter().map(|n| n.id.as_str())) {
                    p = p.with_help(format!("did you mean `{s}`?"));
                }
                self.problems.push(p);
                continue;
            };
            let Some(producer_op) = &bound[producer_index] else {
                ok = false; // its own problem is already reported
                continue;
            };
            let producer = &producer_op.schema;
            let out_index = match &from.port {
                Some(port) => match producer.output_index(port) {
                    Some(i) => i,
                    None => {
                        ok = false;
                        let names: Vec<&str> = producer.outputs.iter().map(|p| p.name.as_str()).collect();
                        let mut p = Problem::error(
                            "mmpipe::unknown_port",
                            format!(
                                "node `{}` ({}) has no output port `{port}`",
                                from.node, producer.name
                            ),
                            from.span,
                            "unknown output port",
                        );
                        p = match did_you_mean(port, names.iter().copied()) {
                            Some(s) => p.with_help(format!("did you mean `{}.{s}`?", from.node)),
                            None if names.is_empty() => {
                                p.with_help(format!("`{}` has no outputs", producer.name))
                            }
                            None => p.with_help(format!("output ports: {}", names.join(", "))),
                        };
                        self.problems.push(p);
                        continue;
                    }
                },
                None => match producer.outputs.len() {
                    1 => 0,
                    0 => {
                        ok = false;
                        self.problems.push(Problem::error(
                            "mmpipe::unknown_port",
                            format!(
                                "node `{}` ({}) has no outputs to connect",
                                from.node, producer.name
                            ),
                            from.span,
                            "produces nothing",
                        ));
                        continue;
                    }
                    _ => {
                        ok = false;
                        let names: Vec<&str> = producer.outputs.iter().map(|p| p.name.as_str()).collect();
                        self.problems.push(
                            Problem::error(
                                "mmpipe::ambiguous_port",
                                format!("node `{}` ({}) has several outputs", from.node, producer.name),
                                from.span,
                                "which output?",
                            )
                            .with_help(format!(
                                "write one of: {}",
                                names
                                    .iter()
                                    .map(|n| format!("\"{}.{n}\"", from.node))
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            )),
                        );
                        continue;
                    }
                },
            };
            let out_kind = &producer.outputs[out_index].kind;
            let in_kind = &schema.inputs[port_index].kind;
            if out_kind.name() != in_kind.name() {
                ok = false;
                self.problems.push(Problem::error(
                    "mmpipe::type_mismatch",
                    format!(
                        "type mismatch: `{}.{}` ({}) produces {}, but input `{}` of node `{}` ({}) takes {}",
                        from.node,
                        producer.outputs[out_index].name,
                        producer.name,
                        out_kind.describe(),
                        schema.inputs[port_index].name,
                        decl.id,
                        schema.name,
                        in_kind.describe()
                    ),
                    from.span,
                    format!("{} here", out_kind.name()),
                ));
                continue;
            }
            edges[port_index] = Some(Edge {
                node: producer_index,
                port: out_index,
                span: from.span,
            });
        }
        for (i, port) in schema.inputs.iter().enumerate() {
            if edges[i].is_none() && spans[i].is_none() && !port.optional {
                ok = false;
                let mut p = Problem::error(
                    "mmpipe::unconnected_input",
                    format!(
                        "input `{}` of node `{}` ({}) is not connected",
                        port.name, decl.id, schema.name
                    ),
                    decl.id_span,
                    "in this node",
                );
                p = p.with_help(format!("add inputs = {{ {} = \"<node>\" }}", port.name));
                self.problems.push(p);
            }
        }
        ok.then_some(edges)
    }
}

/// The diagnostic for a value the plugin API's check refused, pointing at
/// the part of the written value the check names.
fn param_problem(spec: &ParamSpec, e: &ParamError, v: &SValue) -> Problem {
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
            let p = Problem::error(
                "mmpipe::wrong_type",
                message,
                span,
                format!("expected {expected}"),
            );
            match &e.allowed {
                Some(c) => p.with_help(format!("allowed: {c}")),
                None => p,
            }
        }
        Violation::NotFinite { .. } => Problem::error("mmpipe::not_finite", message, span, "not finite"),
        Violation::OutOfRange { .. } | Violation::ItemOutOfRange { .. } => {
            let p = Problem::error(
                "mmpipe::out_of_range",
                message,
                span,
                format!("allowed: {allowed}"),
            );
            if matches!(e.violation, Violation::OutOfRange { .. }) {
                p.with_help(format!("`{name}` must satisfy {allowed}"))
            } else {
                p
            }
        }
        Violation::NotAllowed { value } => match &spec.ty {
            ParamType::Enum(values) => {
                let mut p = Problem::error("mmpipe::bad_enum", message, span, allowed);
                let given = value.trim_matches('"');
                if let Some(close) = did_you_mean(given, values.iter().map(String::as_str)) {
                    p = p.with_help(format!("did you mean \"{close}\"?"));
                }
                p
            }
            _ => Problem::error(
                "mmpipe::out_of_range",
                message,
                span,
                format!("allowed: {allowed}"),
            )
            .with_help(format!("`{name}` must be {allowed}")),
        },
        Violation::EmptyList => {
            Problem::error("mmpipe::empty_list", message, span, "needs at least one value")
        }
        Violation::WrongLength { expected, .. } => Problem::error(
            "mmpipe::wrong_length",
            message,
            span,
            format!("takes {expected} values"),
        ),
        Violation::StructuringElement(_) => {
            Problem::error("mmpipe::bad_se", message, span, "invalid structuring element").with_help(
                "write square:n, rect:WxH, cross:n (odd sizes), disk:r, or a 0/1 matrix with odd sides",
            )
        }
        Violation::VariantValueOutOfRange { .. } => Problem::error(
            "mmpipe::out_of_range",
            message,
            span,
            format!("allowed: {allowed}"),
        ),
        Violation::ChoiceNeedsValue { .. }
        | Violation::ChoiceTakesNoValue { .. }
        | Violation::UnknownVariant { .. }
        | Violation::NoSuchVariant { .. } => Problem::error("mmpipe::bad_choice", message, span, allowed),
        _ => Problem::error("mmpipe::invalid_param", message, span, "invalid value"),
    }
}

fn to_value(v: &SValue) -> Result<Value, Problem> {
    Ok(match &v.kind {
        SKind::Bool(b) => Value::Bool(*b),
        SKind::Int(i) => Value::Int(*i),
        SKind::Float(f) => Value::Float(*f),
        SKind::Str(s) => Value::Str(s.clone()),
        SKind::Datetime(_) => {
            return Err(Problem::error(
                "mmpipe::wrong_type",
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

/// Reports every cycle's chain (`a → b → c → a`).
fn check_cycles(graph: &Graph, problems: &mut Vec<Problem>) {
    // Iterative DFS with colours; edges go from producer to consumer.
    let n = graph.nodes.len();
    let mut consumers: Vec<Vec<(usize, Span)>> = vec![Vec::new(); n];
    for (i, node) in graph.nodes.iter().enumerate() {
        for e in node.inputs.iter().flatten() {
            consumers[e.node].push((i, e.span));
        }
    }
    let mut colour = vec![0u8; n]; // 0 new, 1 on stack, 2 done
    let mut reported: BTreeSet<Vec<usize>> = BTreeSet::new();
    for start in 0..n {
        if colour[start] != 0 {
            continue;
        }
        let mut stack: Vec<(usize, usize)> = vec![(start, 0)];
        colour[start] = 1;
        while let Some(&mut (node, ref mut next)) = stack.last_mut() {
            if *next < consumers[node].len() {
                let (succ, span) = consumers[node][*next];
                *next += 1;
                match colour[succ] {
                    0 => {
                        colour[succ] = 1;
                        stack.push((succ, 0));
                    }
                    1 => {
                        let pos = stack.iter().position(|(s, _)| *s == succ).unwrap_or(0);
                        let mut chain: Vec<usize> = stack[pos..].iter().map(|(s, _)| *s).collect();
                        let mut key = chain.clone();
                        key.sort_unstable();
                        if reported.insert(key) {
                            chain.push(succ);
                            let names: Vec<&str> =
                                chain.iter().map(|&i| graph.nodes[i].id.as_str()).collect();
                            let message = if chain.len() == 2 {
                                format!("node `{}` takes its own output as input", names[0])
                            } else {
                                format!("the pipeline has a cycle: {}", names.join(" → "))
                            };
                            problems.push(
                                Problem::error("mmpipe::cycle", message, span, "this input closes the cycle")
                                    .with_help("a pipeline is a directed acyclic graph: remove one of these connections"),
                            );
                        }
                    }
                    _ => {}
                }
            } else {
                colour[node] = 2;
                stack.pop();
            }
        }
    }
}

/// Propagates possible image formats along the graph (in topological
/// order) and reports edges whose producer can never produce a format the
/// consumer accepts.
fn check_formats(graph: &mut Graph, problems: &mut Vec<Problem>) {
    let Ok(order) = graph.topological_order() else {
        return;
    };
    let mut formats: Vec<Vec<Vec<PixelFormat>>> = graph.nodes.iter().map(|_| Vec::new()).collect();
    for &i in &order {
        let node = &graph.nodes[i];
        let schema = &node.op.schema;
        let mut input_formats: Vec<Option<Vec<PixelFormat>>> = Vec::with_capacity(schema.inputs.len());
        for (port, edge) in schema.inputs.iter().zip(&node.inputs) {
            let accepted = match &port.kind {
                PortKind::Image(f) => f.clone(),
                _ => {
                    input_formats.push(None);
                    continue;
                }
            };
            let Some(edge) = edge else {
                input_formats.push(None);
                continue;
            };
            let produced = formats[edge.node].get(edge.port).cloned().unwrap_or_default();
            let possible: Vec<PixelFormat> = produced
                .iter()
                .copied()
                .filter(|f| accepted.contains(f))
                .collect();
            if possible.is_empty() && !produced.is_empty() {
                let producer = &graph.nodes[edge.node];
                let out_port = &producer.op.schema.outputs[edge.port];
                problems.push(Problem::error(
                    "mmpipe::type_mismatch",
                    format!(
                        "type mismatch: `{}.{}` ({}) produces {}, but input `{}` of node `{}` ({}) accepts {}",
                        producer.id,
                        out_port.name,
                        producer.op.schema.name,
                        PortKind::Image(produced.clone()).describe(),
                        port.name,
                        node.id,
                        schema.name,
                        PortKind::Image(accepted).describe()
                    ),
                    edge.span,
                    "incompatible pixel format",
                ));
            }
            input_formats.push(Some(possible));
        }
        let outputs: Vec<Vec<PixelFormat>> = schema
            .outputs
            .iter()
            .map(|port| {
                let PortKind::Image(declared) = &port.kind else {
                    return Vec::new();
                };
                let same = port
                    .same_format_as
                    .as_ref()
                    .and_then(|p| schema.input_index(p))
                    .and_then(|i| input_formats[i].clone());
                let from_param = port
                    .format_param
                    .as_ref()
                    .and_then(|p| node.params.iter().find(|(n, _)| n == p))
                    .and_then(|(_, v)| v.as_str())
                    .and_then(PixelFormat::from_name);
                match (from_param, same) {
                    (Some(f), _) => vec![f],
                    (None, Some(s)) => s.into_iter().filter(|f| declared.contains(f)).collect(),
                    (None, None) => declared.clone(),
                }
            })
            .collect();
        formats[i] = outputs;
    }
    for (node, f) in graph.nodes.iter_mut().zip(formats) {
        node.output_formats = f;
    }
}

#[cfg(test)]
mod tests {
    use super::clean;
    use std::path::Path;

    #[test]
    fn paths_are_cleaned_lexically() {
        assert_eq!(clean(Path::new("/a/b/../c/./d")), Path::new("/a/c/d"));
        assert_eq!(clean(Path::new("/a/../../b")), Path::new("/b"));
        assert_eq!(clean(Path::new("x/../../y")), Path::new("../y"));
    }
}
