//! `mmpipe graph`: a pipeline as a picture (Graphviz DOT or Mermaid), ports
//! on the edges, the swept node marked.

use mmpipe_host::Graph;
use std::fmt::Write as _;

fn sweep_note(graph: &Graph, index: usize) -> Option<String> {
    let sweep = graph.sweep.as_ref().filter(|s| s.node == index)?;
    let path = if sweep.column == sweep.param {
        sweep.param.clone()
    } else {
        format!("{}.{}", sweep.param, sweep.column)
    };
    Some(format!("swept: {path} ({} values)", sweep.values.len()))
}

fn edges(graph: &Graph) -> Vec<(usize, usize, String)> {
    let mut out = Vec::new();
    for (i, node) in graph.nodes.iter().enumerate() {
        for (port, e) in node.inputs.iter().enumerate() {
            if let Some(e) = e {
                let from = &graph.nodes[e.node].op.schema.outputs[e.port].name;
                let to = &node.op.schema.inputs[port].name;
                out.push((e.node, i, format!("{from} → {to}")));
            }
        }
    }
    out
}

fn escape(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"")
}

/// Graphviz DOT.
pub fn dot(graph: &Graph) -> String {
    let mut s = format!(
        "digraph \"{}\" {{\n  rankdir=LR;\n  node [shape=box, fontname=\"Helvetica\"];\n",
        escape(&graph.name)
    );
    for (i, node) in graph.nodes.iter().enumerate() {
        let mut label = format!("{}\\n({})", escape(&node.id), escape(&node.op.schema.name));
        let mut style = String::new();
        if let Some(note) = sweep_note(graph, i) {
            label.push_str(&format!("\\n{}", escape(&note)));
            style = ", style=filled, fillcolor=\"#ffe9a8\"".to_string();
        } else if node.op.schema.inputs.is_empty() {
            style = ", shape=ellipse".to_string();
        }
        let _ = writeln!(s, "  \"{}\" [label=\"{label}\"{style}];", escape(&node.id));
    }
    for (from, to, label) in edges(graph) {
        let _ = writeln!(
            s,
            "  \"{}\" -> \"{}\" [label=\"{}\"];",
            escape(&graph.nodes[from].id),
            escape(&graph.nodes[to].id),
            escape(&label)
        );
    }
    if let Some(sweep) = &graph.sweep {
        let (m, _) = sweep.metric;
        let _ = writeln!(
            s,
            "  \"{}\" [peripheries=2, xlabel=\"metric: {}\"];",
            escape(&graph.nodes[m].id),
            escape(&sweep.metric_name)
        );
    }
    s.push_str("}\n");
    s
}

fn mermaid_id(id: &str) -> String {
    id.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

/// Mermaid flowchart.
pub fn mermaid(graph: &Graph) -> String {
    let mut s = String::from("flowchart LR\n");
    for (i, node) in graph.nodes.iter().enumerate() {
        let mut label = format!("{}<br/><i>{}</i>", node.id, node.op.schema.name);
        if let Some(note) = sweep_note(graph, i) {
            label.push_str(&format!("<br/>{note}"));
        }
        let _ = writeln!(
            s,
            "  {}[\"{}\"]",
            mermaid_id(&node.id),
            label.replace('"', "#quot;")
        );
    }
    for (from, to, label) in edges(graph) {
        let _ = writeln!(
            s,
            "  {} -- \"{}\" --> {}",
            mermaid_id(&graph.nodes[from].id),
            label,
            mermaid_id(&graph.nodes[to].id)
        );
    }
    if let Some(sweep) = &graph.sweep {
        let _ = writeln!(s, "  classDef swept fill:#ffe9a8,stroke:#b8860b");
        let _ = writeln!(s, "  classDef metric stroke-width:3px");
        let _ = writeln!(s, "  class {} swept", mermaid_id(&graph.nodes[sweep.node].id));
        let _ = writeln!(
            s,
            "  class {} metric",
            mermaid_id(&graph.nodes[sweep.metric.0].id)
        );
    }
    s
}
