//! The command line's changes to a pipeline, applied to the document
//! before it is checked: `--set node.param=value` (and `sweep.key=value`),
//! and `--input NAME=FILE`, which replaces a declared input by a `load` node.
//! Each override is a source of its own, so a problem points into the
//! command line.

use super::absolute;
use crate::codes::Code;
use crate::diagnostic::{did_you_mean, Problem, Sources, Span};
use crate::document::{self, Document, NodeDecl, SKind, SValue};
use std::path::Path;

/// Applies `node.param=value` overrides; each gets a source of its own.
pub(super) fn apply_sets(
    doc: &mut Document,
    sets: &[String],
    sources: &mut Sources,
    problems: &mut Vec<Problem>,
) {
    for set in sets {
        let id = sources.add("--set", set.clone());
        let Some((target, value_text)) = set.split_once('=') else {
            problems.push(Problem::error(
                Code::BadSet,
                format!("`--set {set}` is not of the form node.param=value"),
                Span::new(id, 0..set.len()),
                "expected node.param=value",
            ));
            continue;
        };
        let Some((node_id, param)) = target.split_once('.') else {
            problems.push(Problem::error(
                Code::BadSet,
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
                    Code::UnknownNode,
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
pub(super) fn apply_inputs(
    doc: &mut Document,
    inputs: &[String],
    sources: &mut Sources,
    problems: &mut Vec<Problem>,
    notes: &mut Vec<String>,
) {
    for spec in inputs {
        let id = sources.add("--input", spec.clone());
        let Some((name, file)) = spec.split_once('=') else {
            problems.push(Problem::error(
                Code::BadInput,
                format!("`--input {spec}` is not of the form NAME=FILE"),
                Span::new(id, 0..spec.len()),
                "expected NAME=FILE",
            ));
            continue;
        };
        let path = absolute(Path::new(file)).to_string_lossy().into_owned();
        let source = Source {
            name,
            name_span: Span::new(id, 0..name.len()),
            op: "load",
            param: ("path", path),
            param_span: Span::new(id, name.len() + 1..spec.len()),
            how: format!("`--input {name}=...`"),
        };
        replace_input(doc, source, problems, notes);
    }
}

/// Replaces named inputs by nodes of the host's `given` operator, whose
/// images the embedding program hands over at run time (see
/// [`crate::given`]).
pub(super) fn apply_given(
    doc: &mut Document,
    given: &[(String, mmpipe_plugin_api::PixelFormat)],
    sources: &mut Sources,
    problems: &mut Vec<Problem>,
    notes: &mut Vec<String>,
) {
    for (name, format) in given {
        let id = sources.add("given input", name.clone());
        let source = Source {
            name,
            name_span: Span::new(id, 0..name.len()),
            op: crate::given::GIVEN_OP,
            param: ("format", crate::given::GivenFormat::name(*format).to_string()),
            param_span: Span::new(id, 0..name.len()),
            how: format!("the image given as `{name}`"),
        };
        replace_input(doc, source, problems, notes);
    }
}

/// What replaces a declared input: a node `input_NAME` of `op` with one
/// string parameter.
struct Source<'a> {
    name: &'a str,
    name_span: Span,
    op: &'a str,
    param: (&'a str, String),
    param_span: Span,
    /// For the note on what was left out: what replaces the default.
    how: String,
}

fn replace_input(
    doc: &mut Document,
    source: Source<'_>,
    problems: &mut Vec<Problem>,
    notes: &mut Vec<String>,
) {
    let name = source.name;
    let Some((_, declared)) = doc.meta.inputs.iter().find(|(k, _)| k.name == name).cloned() else {
        let names: Vec<&str> = doc.meta.inputs.iter().map(|(k, _)| k.name.as_str()).collect();
        let mut p = Problem::error(
            Code::UnknownInput,
            format!("the pipeline has no input named `{name}`"),
            source.name_span,
            "unknown input",
        );
        p = if names.is_empty() {
            p.with_help("declare inputs in [pipeline] as inputs = { image = \"node.port\" }")
        } else {
            p.with_help(format!("inputs: {}", names.join(", ")))
        };
        problems.push(p);
        return;
    };
    let node_id = crate::given::input_node(name);
    let matches = |r: &document::OutputRef| {
        r.node == declared.node && (r.port == declared.port || r.port.is_none() || declared.port.is_none())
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
    } else if !doc
        .meta
        .inputs
        .iter()
        .any(|(k, r)| k.name != name && r.node == declared.node)
    {
        // The producer now feeds no declared input: what still reads it
        // (a generator's ground truth, say) describes the default that
        // the input replaces, so it is left out, with the producer.
        let dropped = drop_with_dependents(doc, &declared.node);
        notes.push(format!(
            "left out {}: {} only the generated input that {} replaces",
            dropped
                .iter()
                .map(|n| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", "),
            if dropped.len() == 1 {
                "it describes"
            } else {
                "they describe"
            },
            source.how
        ));
    }
    doc.nodes.insert(
        0,
        NodeDecl {
            id: node_id,
            id_span: source.name_span,
            op: Some((source.op.to_string(), source.name_span)),
            plugin: None,
            inputs: Vec::new(),
            params: vec![(
                document::SKey {
                    name: source.param.0.into(),
                    span: source.param_span,
                },
                SValue {
                    kind: SKind::Str(source.param.1),
                    span: source.param_span,
                },
            )],
            frames: None,
        },
    );
}

/// For a run over a sequence of frames: leaves out the nodes marked
/// `frames = false` (pictures for people, say, that a camera loop does not
/// need) and the nodes that need them.
pub(super) fn apply_sequence(doc: &mut Document, notes: &mut Vec<String>) {
    let marked: Vec<String> = doc
        .nodes
        .iter()
        .filter(|n| matches!(n.frames, Some((false, _))))
        .map(|n| n.id.clone())
        .collect();
    for id in marked {
        if !doc.nodes.iter().any(|n| n.id == id) {
            continue;
        }
        let dropped = drop_with_dependents(doc, &id);
        notes.push(format!(
            "left out {} in this run over frames (`frames = false`; --frames-all keeps {})",
            dropped
                .iter()
                .map(|n| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", "),
            if dropped.len() == 1 { "it" } else { "them" }
        ));
    }
}

/// `--set sweep.KEY=VALUE`: changes the pipeline's `[sweep]`.
pub(super) fn set_sweep(
    doc: &mut Document,
    key: &document::SKey,
    value: SValue,
    problems: &mut Vec<Problem>,
) {
    let Some(sweep) = doc.sweep.as_mut() else {
        problems.push(Problem::error(
            Code::BadSet,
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
            Code::WrongType,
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
                Code::UnknownKey,
                format!("unknown key `{other}` in [sweep]"),
                key.span,
                "unknown key",
            )
            .with_help("[sweep] takes param, values, range, metric, goal, table, keep, columns"),
        ),
    }
}

/// Removes node `id` and every node that reads it, directly or not;
/// returns their ids in file order.
fn drop_with_dependents(doc: &mut Document, id: &str) -> Vec<String> {
    let mut gone: Vec<String> = vec![id.to_string()];
    loop {
        let more: Vec<String> = doc
            .nodes
            .iter()
            .filter(|n| !gone.contains(&n.id) && n.inputs.iter().any(|i| gone.contains(&i.from.node)))
            .map(|n| n.id.clone())
            .collect();
        if more.is_empty() {
            break;
        }
        gone.extend(more);
    }
    let order: Vec<String> = doc
        .nodes
        .iter()
        .filter(|n| gone.contains(&n.id))
        .map(|n| n.id.clone())
        .collect();
    doc.nodes.retain(|n| !gone.contains(&n.id));
    order
}
