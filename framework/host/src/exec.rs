//! Running a planned graph.
//!
//! Nodes run on one rayon pool, owned by the [`Runtime`] and shared with the
//! plugins through the host's `parallel_for` service, so the process has a
//! single pool whatever the plugins do. Independent branches run in
//! parallel: each node has a count of unfinished producers, and finishing a
//! node spawns the consumers whose count reaches zero. Each output carries a
//! count of its remaining readers and is dropped as soon as it reaches zero.
//!
//! Results never depend on scheduling: operators see whole images and the
//! host's `parallel_for` splits work into chunks fixed by the operator, not
//! by the thread count.
//!
//! When a node fails, the nodes that depend on it are skipped, while
//! independent branches run to completion, so the set of files a failed run
//! writes does not depend on scheduling; every failure is reported. Files are
//! written atomically, so nothing is ever half-written.
//!
//! This module is the scheduler only: one node's operator call, with
//! everything the host checks and provides around it, is `call`'s; what a
//! whole run or a sweep is made of (`Runtime::run`) is the `run` and
//! `sweep` modules', which sit above the scheduler and drive it part by
//! part.

use crate::call::call_operator;
use crate::data::Data;
use crate::graph::{Graph, Node};
pub use crate::outcome::{NodeTiming, RunOutput};
use mmpipe_plugin_api::{ErrorKind, OpError, Value};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Default limit on the pixels of one image (decoded or allocated): 2^28,
/// a 16384 × 16384 image.
pub const DEFAULT_MAX_PIXELS: u64 = 1 << 28;

/// Why a run failed.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum RunError {
    /// An operator reported an error (or panicked).
    #[error("node `{node}` ({op}, plugin {plugin}) failed: {}: {message}", kind.describe())]
    Node {
        /// Node id.
        node: String,
        /// Operator name.
        op: String,
        /// Providing plugin.
        plugin: String,
        /// What went wrong.
        kind: ErrorKind,
        /// The operator's message.
        message: String,
    },
    /// The thread pool could not be created.
    #[error("cannot start {threads} worker threads: {reason}")]
    Pool {
        /// Requested thread count.
        threads: usize,
        /// The system's reason.
        reason: String,
    },
    /// The graph has a cycle (validation prevents this).
    #[error("the graph has a cycle")]
    Cycle,
    /// The run was cancelled.
    #[error("cancelled")]
    Cancelled,
    /// A file the run writes besides its operators' (a sweep's trials
    /// table or chart) could not be written.
    #[error("cannot write {}: {reason}", path.display())]
    OutputFile {
        /// The file.
        path: PathBuf,
        /// The system's reason.
        reason: String,
    },
    /// An output folder could not be created (before anything ran).
    #[error("cannot create output folder {}: {reason}", path.display())]
    OutputFolder {
        /// The folder.
        path: PathBuf,
        /// The system's reason.
        reason: String,
    },
}

impl RunError {
    /// The failure of `node`'s operator call.
    fn node(node: &Node, error: OpError) -> Self {
        RunError::Node {
            node: node.id.clone(),
            op: node.op.schema.name.clone(),
            plugin: node.plugin.clone(),
            kind: error.kind,
            message: error.message,
        }
    }
}

/// The thread pool and limits every run of the process shares.
#[derive(Debug)]
pub struct Runtime {
    pool: rayon::ThreadPool,
    /// Largest image (pixels) an operator may create.
    pub max_pixels: u64,
    /// Set to ask running operators and the scheduler to stop.
    pub cancel: Arc<AtomicBool>,
}

/// Thread pools created by [`Runtime::new`] in this process.
static POOLS_CREATED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// How many thread pools this process has created (one per [`Runtime`]):
/// batches, sweeps and plugins all share the runtime's pool, so a command
/// creates one.
pub fn pools_created() -> usize {
    POOLS_CREATED.load(Ordering::Relaxed)
}

impl Runtime {
    /// A runtime with `threads` workers (default: one per core).
    pub fn new(threads: Option<usize>) -> Result<Runtime, RunError> {
        let threads =
            threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("mmpipe-worker-{i}"))
            .build()
            .map_err(|e| RunError::Pool {
                threads,
                reason: e.to_string(),
            })?;
        POOLS_CREATED.fetch_add(1, Ordering::Relaxed);
        Ok(Runtime {
            pool,
            max_pixels: DEFAULT_MAX_PIXELS,
            cancel: Arc::new(AtomicBool::new(false)),
        })
    }

    /// Worker threads.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Runs `f` on the runtime's pool (so that batch items and the nodes
    /// and loops inside them share the one pool).
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        self.pool.install(f)
    }

    /// Runs the active nodes of `job`; inactive producers must be prefilled.
    pub(crate) fn run_part(&self, graph: &Graph, job: &Job) -> Result<PartOutput, Vec<RunError>> {
        let n = graph.nodes.len();
        let mut dependents: Vec<Vec<usize>> = vec![Vec::new(); n];
        let mut pending = vec![0usize; n];
        let mut readers: Vec<Vec<usize>> = graph
            .nodes
            .iter()
            .map(|g| vec![0; g.op.schema.outputs.len()])
            .collect();
        for (i, node) in graph.nodes.iter().enumerate() {
            if !job.active[i] {
                continue;
            }
            let mut deps: Vec<usize> = Vec::new();
            for e in node.inputs.iter().flatten() {
                if job.active[e.node] {
                    readers[e.node][e.port] += 1;
                    if !deps.contains(&e.node) {
                        deps.push(e.node);
                    }
                }
            }
            pending[i] = deps.len();
            for d in deps {
                dependents[d].push(i);
            }
        }
        let results: Vec<Vec<bool>> = readers
            .iter()
            .enumerate()
            .map(|(i, r)| {
                r.iter()
                    .enumerate()
                    .map(|(p, &c)| c == 0 || job.keep[i][p])
                    .collect()
            })
            .collect();
        let state = Mutex::new(State {
            values: job.prefilled.clone(),
            readers,
            pending,
            failures: Vec::new(),
            files: Vec::new(),
            timings: Vec::new(),
            live_bytes: 0,
            peak_bytes: 0,
        });
        let shared = Shared {
            graph,
            job,
            results: &results,
            dependents: &dependents,
            state: &state,
            max_pixels: self.max_pixels,
            cancel: &self.cancel,
        };
        let order = graph.topological_order().map_err(|_| vec![RunError::Cycle])?;
        self.pool.install(|| {
            rayon::scope_fifo(|scope| {
                let state = shared.lock();
                let ready: Vec<usize> = order
                    .iter()
                    .copied()
                    .filter(|&i| job.active[i] && state.pending[i] == 0)
                    .collect();
                drop(state);
                for i in ready {
                    let shared = &shared;
                    scope.spawn_fifo(move |s| shared.run_node(s, i));
                }
            })
        });
        let state = state.into_inner().unwrap_or_else(|e| e.into_inner());
        if !state.failures.is_empty() {
            let mut failures = state.failures;
            failures.sort_by_key(|(i, _)| *i);
            return Err(failures.into_iter().map(|(_, e)| e).collect());
        }
        if self.cancel.load(Ordering::Relaxed) {
            return Err(vec![RunError::Cancelled]);
        }
        let mut values = state.values;
        // Only active nodes' results and kept outputs leave the part.
        for (i, ports) in values.iter_mut().enumerate() {
            if !job.active[i] {
                ports.iter_mut().for_each(|v| *v = None);
            }
        }
        Ok(PartOutput {
            values,
            files: state.files,
            timings: state.timings,
            peak_bytes: state.peak_bytes,
        })
    }
}

/// Which nodes a part of a run executes, with what.
#[derive(Debug, Clone)]
pub(crate) struct Job {
    /// Nodes to run.
    pub active: Vec<bool>,
    /// Outputs of inactive producers that active nodes read.
    pub prefilled: Vec<Vec<Option<Data>>>,
    /// Outputs to keep even when their readers in this part are done.
    pub keep: Vec<Vec<bool>>,
    /// Parameters replacing a node's own.
    pub params: Vec<Option<Vec<(String, Value)>>>,
}

impl Job {
    /// Every node, nothing prefilled.
    pub fn all(graph: &Graph) -> Job {
        Job {
            active: vec![true; graph.nodes.len()],
            prefilled: graph
                .nodes
                .iter()
                .map(|n| vec![None; n.op.schema.outputs.len()])
                .collect(),
            keep: graph
                .nodes
                .iter()
                .map(|n| vec![false; n.op.schema.outputs.len()])
                .collect(),
            params: vec![None; graph.nodes.len()],
        }
    }

    /// Every node but the `given` ones, whose outputs are the images given.
    pub fn given(graph: &Graph, given: &crate::given::Given) -> Job {
        let mut job = Job::all(graph);
        for (node, data) in &given.values {
            job.active[*node] = false;
            job.prefilled[*node][0] = Some(data.clone());
        }
        job
    }
}

/// What a part of a run produced.
#[derive(Debug)]
pub(crate) struct PartOutput {
    /// Outputs that are results (read by no active node) or kept.
    pub values: Vec<Vec<Option<Data>>>,
    pub files: Vec<PathBuf>,
    pub timings: Vec<NodeTiming>,
    pub peak_bytes: usize,
}

impl PartOutput {
    pub fn into_output(self, graph: &Graph, start: Instant) -> RunOutput {
        let mut results = Vec::new();
        for (i, ports) in self.values.into_iter().enumerate() {
            for (p, v) in ports.into_iter().enumerate() {
                if let Some(v) = v {
                    results.push((
                        graph.nodes[i].id.clone(),
                        graph.nodes[i].op.schema.outputs[p].name.clone(),
                        v,
                    ));
                }
            }
        }
        RunOutput {
            results,
            files: self.files,
            timings: self.timings,
            total: start.elapsed(),
            peak_image_bytes: self.peak_bytes,
            sweep: None,
        }
    }
}

struct State {
    values: Vec<Vec<Option<Data>>>,
    readers: Vec<Vec<usize>>,
    pending: Vec<usize>,
    failures: Vec<(usize, RunError)>,
    files: Vec<PathBuf>,
    timings: Vec<NodeTiming>,
    live_bytes: usize,
    peak_bytes: usize,
}

struct Shared<'a> {
    graph: &'a Graph,
    job: &'a Job,
    /// Outputs that survive their last reader.
    results: &'a [Vec<bool>],
    dependents: &'a [Vec<usize>],
    state: &'a Mutex<State>,
    max_pixels: u64,
    cancel: &'a AtomicBool,
}

fn image_bytes(d: &Data) -> usize {
    match d {
        Data::Image(img) => img.byte_len(),
        _ => 0,
    }
}

impl Shared<'_> {
    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn run_node<'s>(&'s self, scope: &rayon::ScopeFifo<'s>, index: usize) {
        let node = &self.graph.nodes[index];
        let inputs: Vec<Option<Data>> = {
            let state = self.lock();
            if self.cancel.load(Ordering::Relaxed) {
                return;
            }
            node.inputs
                .iter()
                .map(|e| e.and_then(|e| state.values[e.node][e.port].clone()))
                .collect()
        };
        let params = self.job.params[index].as_deref().unwrap_or(&node.params);
        let started = Instant::now();
        let outcome = call_operator(node, params, &inputs, self.max_pixels, self.cancel)
            .map_err(|e| RunError::node(node, e));
        let wall = started.elapsed();
        drop(inputs);
        let mut state = self.lock();
        match outcome {
            Ok(call) => {
                let output_bytes: usize = call.outputs.iter().flatten().map(image_bytes).sum();
                state.timings.push(NodeTiming {
                    node: node.id.clone(),
                    op: node.op.schema.name.clone(),
                    wall,
                    thread: rayon::current_thread_index(),
                    output_bytes,
                });
                state.files.extend(call.files);
                state.live_bytes += output_bytes;
                state.peak_bytes = state.peak_bytes.max(state.live_bytes);
                for (port, value) in call.outputs.into_iter().enumerate() {
                    state.values[index][port] = value;
                }
                // Release inputs whose last reader this was (prefilled
                // values belong to the caller and are never released here).
                for e in node.inputs.iter().flatten() {
                    if !self.job.active[e.node] {
                        continue;
                    }
                    let readers = &mut state.readers[e.node][e.port];
                    *readers -= 1;
                    if *readers == 0 && !self.results[e.node][e.port] {
                        if let Some(v) = state.values[e.node][e.port].take() {
                            state.live_bytes -= image_bytes(&v);
                        }
                    }
                }
                for &d in &self.dependents[index] {
                    state.pending[d] -= 1;
                    if state.pending[d] == 0 {
                        scope.spawn_fifo(move |s| self.run_node(s, d));
                    }
                }
            }
            Err(e) => state.failures.push((index, e)),
        }
    }
}
