//! Operators and edges: binding each node's operator (with did-you-mean and
//! the shipped plugin that provides a missing one), connecting inputs to
//! outputs, cycles, and the pixel formats along every edge.

use super::Checker;
use crate::codes::Code;
use crate::diagnostic::{did_you_mean, Problem, Span};
use crate::document::{NodeDecl, PortSel};
use crate::graph::{Edge, Graph};
use mmpipe_plugin_api::{PixelFormat, PortKind};
use std::collections::BTreeSet;

impl Checker<'_> {
    pub(super) fn bind_op(&mut self, decl: &NodeDecl) -> Option<crate::loader::OpHandle> {
        let (name, span) = decl.op.as_ref()?;
        let providers = self.registry.providers(name);
        if providers.is_empty() {
            if self.registry.ops.is_empty() && self.no_plugins_reported {
                return None;
            }
            let message = if self.registry.ops.is_empty() {
                format!(
                    "no operator plugins were found, so no node's operator is known (the first: `{name}` in node `{}`)",
                    decl.id
                )
            } else {
                format!("unknown operator `{name}` in node `{}`", decl.id)
            };
            let mut p = Problem::error(
                Code::UnknownOp,
                message,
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
                self.no_plugins_reported = true;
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
                            Code::UnknownPlugin,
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
                    Code::AmbiguousOp,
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

    pub(super) fn check_inputs(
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
                            Code::UnknownPort,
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
                        Code::UnknownPort,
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
                        Code::DuplicateInput,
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
                    Code::UnknownNode,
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
                            Code::UnknownPort,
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
                            Code::UnknownPort,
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
                                Code::AmbiguousPort,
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
                    Code::TypeMismatch,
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
                    Code::UnconnectedInput,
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

/// Reports every cycle's chain (`a → b → c → a`).
pub(super) fn check_cycles(graph: &Graph, problems: &mut Vec<Problem>) {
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
                                Problem::error(Code::Cycle, message, span, "this input closes the cycle")
                                    .with_help(
                                    "a pipeline is a directed acyclic graph: remove one of these connections",
                                ),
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
pub(super) fn check_formats(graph: &mut Graph, problems: &mut Vec<Problem>) {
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
                    Code::TypeMismatch,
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
