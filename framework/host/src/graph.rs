//! The resolved pipeline graph and its execution plan.
//!
//! A [`Graph`] is what validation produces: every node bound to an operator,
//! every parameter typed and defaulted, every input an edge to a producer's
//! output port. A [`Plan`] is computed once from it: a deterministic
//! topological order and, for every output, how many consumers will read
//! it, so the executor frees each intermediate right after its last use.

use crate::diagnostic::Span;
use crate::loader::OpHandle;
pub use crate::outcome::Limits;
use mmpipe_plugin_api::{PixelFormat, Value};
use std::path::PathBuf;

/// An edge into a node: output `port` of node `node`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Edge {
    /// Producer (index into [`Graph::nodes`]).
    pub node: usize,
    /// Producer's output port.
    pub port: usize,
    /// Where the connection is written.
    pub span: Span,
}

/// A node bound to its operator.
#[derive(Debug, Clone)]
pub struct Node {
    /// Node id.
    pub id: String,
    /// Where the id is written.
    pub span: Span,
    /// The providing plugin's name.
    pub plugin: String,
    /// The operator.
    pub op: OpHandle,
    /// Every parameter of the schema, in schema order, defaults filled in.
    pub params: Vec<(String, Value)>,
    /// One entry per input port of the schema.
    pub inputs: Vec<Option<Edge>>,
    /// Possible formats of each image output port, as far as known before
    /// running.
    pub output_formats: Vec<Vec<PixelFormat>>,
}

impl Node {
    /// A parameter value.
    pub fn param(&self, name: &str) -> Option<&Value> {
        self.params.iter().find(|(n, _)| n == name).map(|(_, v)| v)
    }
}

/// A validated pipeline.
#[derive(Debug, Clone)]
pub struct Graph {
    /// `[pipeline] name`.
    pub name: String,
    /// `[pipeline] description`.
    pub description: String,
    /// Nodes in file order.
    pub nodes: Vec<Node>,
    /// The pipeline file's folder.
    pub base_dir: PathBuf,
    /// Where relative output paths were resolved.
    pub output_dir: PathBuf,
    /// The parameter sweep, if the pipeline has one.
    pub sweep: Option<Sweep>,
}

/// Whether a sweep looks for the smallest or the largest metric.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Goal {
    /// Smallest metric wins.
    Minimize,
    /// Largest metric wins.
    Maximize,
}

impl Goal {
    /// The pipeline language's word for it (`goal = "minimize"`).
    pub fn name(self) -> &'static str {
        match self {
            Goal::Minimize => "minimize",
            Goal::Maximize => "maximize",
        }
    }
}

/// A validated `[sweep]`: one parameter of one node takes each value in
/// turn; a scalar output is the metric; the best trial's outputs become the
/// pipeline's outputs.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The swept node.
    pub node: usize,
    /// The swept parameter.
    pub param: String,
    /// The table column: the parameter, or the variant of a choice
    /// parameter (`fraction_of_max`).
    pub column: String,
    /// The values as written (one per trial), for the table.
    pub values: Vec<Value>,
    /// The parameter's full value for each trial.
    pub param_values: Vec<Value>,
    /// The metric: output `port` of `node`, a scalar.
    pub metric: (usize, usize),
    /// `node.port` of the metric, for the table.
    pub metric_name: String,
    /// Minimize or maximize.
    pub goal: Goal,
    /// File stem of the trials table (`<output_dir>/<table>.csv` and `.md`).
    pub table: String,
    /// Every trial runs its writers (`keep = "all"`, with `{value}` in their
    /// paths), instead of the writers running once on the best trial.
    pub keep_all: bool,
    /// More columns of the trials table.
    pub columns: Vec<SweepColumn>,
    /// The swept column's declared bounds (from the operator's schema), so
    /// that a best value on a bound is not reported as an edge to widen.
    pub limits: Limits,
}

/// A column of a sweep's trials table beyond the value and the metric.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepColumn {
    /// As written: `node.port` or `node.port.field`.
    pub name: String,
    /// The producing node.
    pub node: usize,
    /// Its output port.
    pub port: usize,
    /// For a table or path output, the field shown.
    pub field: Option<String>,
}

impl Graph {
    /// The node and every node that depends on it, directly or not.
    pub fn descendants(&self, node: usize) -> Vec<bool> {
        let consumers = self.consumers();
        let mut mark = vec![false; self.nodes.len()];
        let mut stack = vec![node];
        while let Some(i) = stack.pop() {
            if std::mem::replace(&mut mark[i], true) {
                continue;
            }
            stack.extend(consumers[i].iter().map(|&(c, _)| c));
        }
        mark
    }

    /// Nodes that write files (they have an output-path parameter).
    pub fn writers(&self) -> Vec<bool> {
        self.nodes
            .iter()
            .map(|n| {
                n.op.schema
                    .params
                    .iter()
                    .any(|p| p.ty == mmpipe_plugin_api::ParamType::OutputPath)
            })
            .collect()
    }

    /// Folders the run's output files go to (created before the run).
    pub fn output_folders(&self) -> Vec<PathBuf> {
        let mut dirs: Vec<PathBuf> = self
            .nodes
            .iter()
            .flat_map(|n| {
                n.op.schema
                    .params
                    .iter()
                    .filter(|p| p.ty == mmpipe_plugin_api::ParamType::OutputPath)
                    .filter_map(|p| n.param(&p.name)?.as_str().map(PathBuf::from))
            })
            .filter_map(|p| p.parent().map(PathBuf::from))
            .collect();
        // A sweep's trials table and chart go to the output folder itself,
        // whether or not any node saves a file.
        if self.sweep.is_some() {
            dirs.push(self.output_dir.clone());
        }
        dirs.sort();
        dirs.dedup();
        dirs
    }
}

/// A cycle, as node indices.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Cycle(pub Vec<usize>);

impl Graph {
    /// Index of a node by id.
    pub fn node_index(&self, id: &str) -> Option<usize> {
        self.nodes.iter().position(|n| n.id == id)
    }

    /// Kahn's algorithm, taking ready nodes in file order, so the order is
    /// the same on every run.
    pub fn topological_order(&self) -> Result<Vec<usize>, Cycle> {
        let n = self.nodes.len();
        let mut pending: Vec<usize> = self
            .nodes
            .iter()
            .map(|node| node.inputs.iter().flatten().count())
            .collect();
        let consumers = self.consumers();
        let mut ready: std::collections::BTreeSet<usize> = (0..n).filter(|&i| pending[i] == 0).collect();
        let mut order = Vec::with_capacity(n);
        while let Some(i) = ready.pop_first() {
            order.push(i);
            for &(c, _) in &consumers[i] {
                pending[c] -= 1;
                if pending[c] == 0 {
                    ready.insert(c);
                }
            }
        }
        if order.len() == n {
            Ok(order)
        } else {
            Err(Cycle((0..n).filter(|&i| pending[i] > 0).collect()))
        }
    }

    /// For each node, its consumers as `(consumer, input port)`, one entry
    /// per connection.
    pub fn consumers(&self) -> Vec<Vec<(usize, usize)>> {
        let mut out = vec![Vec::new(); self.nodes.len()];
        for (i, node) in self.nodes.iter().enumerate() {
            for (port, e) in node.inputs.iter().enumerate() {
                if let Some(e) = e {
                    out[e.node].push((i, port));
                }
            }
        }
        out
    }
}

/// How a graph will be run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Plan {
    /// Nodes in a valid execution order (the sequential schedule).
    pub order: Vec<usize>,
    /// `readers[node][port]`: how many inputs read that output.
    pub readers: Vec<Vec<usize>>,
    /// The nodes each node must wait for, deduplicated.
    pub dependencies: Vec<Vec<usize>>,
}

impl Plan {
    /// Plans a validated (acyclic) graph.
    pub fn new(graph: &Graph) -> Result<Plan, Cycle> {
        let order = graph.topological_order()?;
        let mut readers: Vec<Vec<usize>> = graph
            .nodes
            .iter()
            .map(|n| vec![0; n.op.schema.outputs.len()])
            .collect();
        let mut dependencies = vec![Vec::new(); graph.nodes.len()];
        for (i, node) in graph.nodes.iter().enumerate() {
            for e in node.inputs.iter().flatten() {
                readers[e.node][e.port] += 1;
                if !dependencies[i].contains(&e.node) {
                    dependencies[i].push(e.node);
                }
            }
        }
        Ok(Plan {
            order,
            readers,
            dependencies,
        })
    }

    /// The outputs alive after each step of the sequential schedule, as
    /// `(node, port)`; an output is alive from its producer's step until its
    /// last reader's step (outputs nobody reads are kept as results).
    pub fn live_after_each_step(&self, graph: &Graph) -> Vec<Vec<(usize, usize)>> {
        let position: Vec<usize> = {
            let mut p = vec![0; self.order.len()];
            for (step, &node) in self.order.iter().enumerate() {
                p[node] = step;
            }
            p
        };
        let mut last_read: Vec<Vec<Option<usize>>> =
            self.readers.iter().map(|r| vec![None; r.len()]).collect();
        for (i, node) in graph.nodes.iter().enumerate() {
            for e in node.inputs.iter().flatten() {
                let slot = &mut last_read[e.node][e.port];
                *slot = Some(slot.map_or(position[i], |s: usize| s.max(position[i])));
            }
        }
        (0..self.order.len())
            .map(|step| {
                let mut live = Vec::new();
                for &node in &self.order[..=step] {
                    for (port, last) in last_read[node].iter().enumerate() {
                        if last.is_none_or(|l| l > step) {
                            live.push((node, port));
                        }
                    }
                }
                live
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmpipe_plugin_api::abi::{RawCall, Status};
    use mmpipe_plugin_api::{OpSchema, PixelFormat, PortSpec};

    unsafe extern "C" fn never_run(_: *const std::ffi::c_void, _: *const RawCall) -> Status {
        unreachable!("plans are computed without running")
    }

    fn node(id: &str, inputs: Vec<Option<Edge>>) -> Node {
        let mut schema = OpSchema::new(id, "test").output(PortSpec::image("image", &[PixelFormat::Gray8]));
        for i in 0..inputs.len() {
            schema = schema.input(PortSpec::image(&format!("in{i}"), &[PixelFormat::Gray8]));
        }
        Node {
            id: id.into(),
            span: Span::default(),
            plugin: "test".into(),
            op: OpHandle {
                schema,
                plugin: 0,
                run: never_run,
                check: None,
                user: std::ptr::null(),
            },
            params: Vec::new(),
            inputs,
            output_formats: Vec::new(),
        }
    }

    fn edge(node: usize) -> Option<Edge> {
        Some(Edge {
            node,
            port: 0,
            span: Span::default(),
        })
    }

    /// a → b → c, and a → c: `a` stays alive until `c` has run, `b` is freed
    /// right after `c`, and `c` (read by nobody) is a result.
    #[test]
    fn intermediates_live_until_their_last_reader() {
        let graph = Graph {
            name: "t".into(),
            description: String::new(),
            nodes: vec![
                node("a", vec![]),
                node("b", vec![edge(0)]),
                node("c", vec![edge(1), edge(0)]),
            ],
            base_dir: PathBuf::new(),
            output_dir: PathBuf::new(),
            sweep: None,
        };
        let plan = Plan::new(&graph).unwrap();
        assert_eq!(plan.order, [0, 1, 2]);
        assert_eq!(plan.readers, [vec![2], vec![1], vec![0]]);
        assert_eq!(
            plan.live_after_each_step(&graph),
            [vec![(0, 0)], vec![(0, 0), (1, 0)], vec![(2, 0)]]
        );
    }

    #[test]
    fn cycles_are_found() {
        let graph = Graph {
            name: "t".into(),
            description: String::new(),
            nodes: vec![
                node("a", vec![edge(1)]),
                node("b", vec![edge(0)]),
                node("c", vec![]),
            ],
            base_dir: PathBuf::new(),
            output_dir: PathBuf::new(),
            sweep: None,
        };
        assert_eq!(graph.topological_order(), Err(Cycle(vec![0, 1])));
    }
}
