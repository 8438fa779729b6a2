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

use crate::atomic::write_atomic;
use crate::data::{Data, HostImage};
use crate::graph::{Graph, Node, Plan};
use mmpipe_plugin_api::abi::{self, status, RawCall, RawImage, RawParam, RawStr, RawValue, Status};
use mmpipe_plugin_api::value::{self, Encoded};
use mmpipe_plugin_api::{ErrorKind, PixelFormat, PortKind, PortSpec, Value};
use rayon::prelude::*;
use std::ffi::c_void;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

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
    /// An output folder could not be created (before anything ran).
    #[error("cannot create output folder {}: {reason}", path.display())]
    OutputFolder {
        /// The folder.
        path: PathBuf,
        /// The system's reason.
        reason: String,
    },
}

/// Per-node timing, for `--profile`.
#[derive(Debug, Clone)]
pub struct NodeTiming {
    /// Node id.
    pub node: String,
    /// Operator name.
    pub op: String,
    /// Wall time of the operator call.
    pub wall: Duration,
    /// Worker thread that ran it.
    pub thread: Option<usize>,
    /// Bytes of the images it produced.
    pub output_bytes: usize,
}

/// The outcome of a successful run.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// Outputs nobody reads (the pipeline's results), as
    /// `(node id, port name, value)`, in node order.
    pub results: Vec<(String, String, Data)>,
    /// Files written, in the order written.
    pub files: Vec<PathBuf>,
    /// One entry per node, in execution order.
    pub timings: Vec<NodeTiming>,
    /// Wall time of the whole run.
    pub total: Duration,
    /// Largest number of image bytes alive at once.
    pub peak_image_bytes: usize,
    /// The trials of the pipeline's sweep, if it has one.
    pub sweep: Option<crate::sweep::SweepReport>,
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

    /// Runs a validated graph (with its sweep, if it has one).
    pub fn run(&self, graph: &Graph) -> Result<RunOutput, Vec<RunError>> {
        let start = Instant::now();
        Plan::new(graph).map_err(|_| vec![RunError::Cycle])?;
        for dir in graph.output_folders() {
            std::fs::create_dir_all(&dir).map_err(|e| {
                vec![RunError::OutputFolder {
                    path: dir.clone(),
                    reason: e.to_string(),
                }]
            })?;
        }
        if let Some(sweep) = &graph.sweep {
            return crate::sweep::run(self, graph, sweep, start);
        }
        let job = Job::all(graph);
        let part = self.run_part(graph, &job)?;
        Ok(part.into_output(graph, start))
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
        let outcome = call_operator(node, params, &inputs, self.max_pixels, self.cancel);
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

/// What one operator call produced.
struct CallResult {
    outputs: Vec<Option<Data>>,
    files: Vec<PathBuf>,
}

enum Slot {
    Image(HostImage),
    Data(Data),
}

/// The host side of one call: what the plugin has produced so far.
struct CallCtx<'a> {
    node: &'a Node,
    slots: Vec<Option<Slot>>,
    error: Option<String>,
    /// The first request a host service refused (status and why): it fails
    /// the call whatever the plugin returns or says afterwards.
    refusal: Option<(Status, String)>,
    files: Vec<PathBuf>,
    max_pixels: u64,
    cancel: &'a AtomicBool,
    /// The call's inputs and parameters, to check outputs against what the
    /// schema promises (`same_size_as`, `same_format_as`, `format_param`).
    inputs: &'a [Option<Data>],
    params: &'a [(String, Value)],
}

impl CallCtx<'_> {
    /// Records a refused request and returns its status for the plugin.
    fn refuse(&mut self, code: Status, message: String) -> Status {
        self.refusal.get_or_insert((code, message));
        code
    }
}

/// Calls one operator through the ABI.
fn call_operator(
    node: &Node,
    params: &[(String, Value)],
    inputs: &[Option<Data>],
    max_pixels: u64,
    cancel: &AtomicBool,
) -> Result<CallResult, RunError> {
    let schema = &node.op.schema;
    let fail = |kind: ErrorKind, message: String| RunError::Node {
        node: node.id.clone(),
        op: schema.name.clone(),
        plugin: node.plugin.clone(),
        kind,
        message,
    };
    // Inputs: check formats the way the schema declares them.
    for (port, input) in schema.inputs.iter().zip(inputs) {
        if let (PortKind::Image(formats), Some(Data::Image(img))) = (&port.kind, input) {
            if !formats.contains(&img.format()) {
                return Err(fail(
                    ErrorKind::UnsupportedFormat,
                    format!(
                        "input `{}` is a {} image, but `{}` accepts {}",
                        port.name,
                        img.format(),
                        schema.name,
                        port.kind.describe()
                    ),
                ));
            }
        }
    }
    let scalars: Vec<Option<Value>> = inputs
        .iter()
        .map(|i| match i {
            Some(Data::Scalar(v)) => Some(Value::Float(*v)),
            _ => None,
        })
        .collect();
    let encoded: Vec<Option<Encoded<'_>>> = inputs
        .iter()
        .zip(&scalars)
        .map(|(input, scalar)| match (input, scalar) {
            (Some(Data::Value(v)), _) => Some(value::encode(v)),
            (_, Some(s)) => Some(value::encode(s)),
            _ => None,
        })
        .collect();
    let raw_inputs: Vec<RawValue> = inputs
        .iter()
        .zip(&encoded)
        .map(|(input, enc)| match (input, enc) {
            (Some(Data::Image(img)), _) => {
                let mut v = RawValue::none();
                v.kind = abi::value_kind::IMAGE;
                v.image = img.raw_readonly();
                v
            }
            (_, Some(enc)) => *enc.raw(),
            _ => RawValue::none(),
        })
        .collect();
    let param_values: Vec<Encoded<'_>> = params.iter().map(|(_, v)| value::encode(v)).collect();
    let raw_params: Vec<RawParam> = params
        .iter()
        .zip(&param_values)
        .map(|((name, _), enc)| RawParam {
            name: RawStr::borrow(name),
            value: *enc.raw(),
        })
        .collect();
    let mut ctx = CallCtx {
        node,
        slots: (0..schema.outputs.len()).map(|_| None).collect(),
        error: None,
        refusal: None,
        files: Vec::new(),
        max_pixels,
        cancel,
        inputs,
        params,
    };
    let call = RawCall {
        struct_size: abi::CALL_SIZE,
        n_inputs: raw_inputs.len() as u32,
        n_params: raw_params.len() as u32,
        reserved0: 0,
        inputs: raw_inputs.as_ptr(),
        params: raw_params.as_ptr(),
        max_pixels,
        host: &HOST_API,
        ctx: &mut ctx as *mut CallCtx<'_> as *mut c_void,
        reserved: [0; 4],
    };
    // SAFETY: the function pointer comes from a loaded, never-unloaded
    // plugin; `call` and everything it points to outlive the call, input
    // images are not written by anyone during it, and `ctx` is only touched
    // through the host services below while the call runs.
    let code = unsafe { (node.op.run)(node.op.user, &call) };
    let files = std::mem::take(&mut ctx.files);
    if let Some((code, message)) = ctx.refusal.take() {
        return Err(fail(ErrorKind::from_status(code), message));
    }
    if code != status::OK {
        let message = ctx
            .error
            .take()
            .unwrap_or_else(|| format!("returned status {code} without a message"));
        // Files it wrote before failing are complete (atomic writes).
        return Err(fail(ErrorKind::from_status(code), message));
    }
    let mut outputs = Vec::with_capacity(ctx.slots.len());
    for (port, slot) in schema.outputs.iter().zip(ctx.slots) {
        match slot {
            Some(Slot::Image(img)) => outputs.push(Some(Data::Image(Arc::new(img)))),
            Some(Slot::Data(d)) => outputs.push(Some(d)),
            None => {
                return Err(fail(
                    ErrorKind::Internal,
                    format!("returned success without producing its output `{}`", port.name),
                ))
            }
        }
    }
    Ok(CallResult { outputs, files })
}

/// # Safety
/// `ctx` must be the `CallCtx` of a call in progress.
unsafe fn call_ctx<'a>(ctx: *mut c_void) -> &'a mut CallCtx<'a> {
    // SAFETY: guaranteed by the caller; the plugin calls host services
    // from its own thread (or from parallel tasks, which never touch ctx).
    unsafe { &mut *(ctx as *mut CallCtx<'a>) }
}

unsafe extern "C" fn host_set_error(ctx: *mut c_void, message: RawStr) {
    // SAFETY: called by the plugin during its call with the ctx it was given.
    let ctx = unsafe { call_ctx(ctx) };
    // SAFETY: the plugin passes a string valid for the call.
    ctx.error = Some(unsafe { message.to_string_lossy() });
}

unsafe extern "C" fn host_log(ctx: *mut c_void, level: u32, message: RawStr) {
    // SAFETY: as above; read-only, since parallel tasks may log.
    let ctx = unsafe { &*(ctx as *const CallCtx<'_>) };
    if level <= 1 {
        // SAFETY: as above.
        let text = unsafe { message.to_string_lossy() };
        let what = if level == 0 { "error" } else { "warning" };
        eprintln!("{what}: node `{}`: {text}", ctx.node.id);
    }
}

unsafe extern "C" fn host_alloc_image(
    ctx: *mut c_void,
    port: u32,
    format: u32,
    width: u32,
    height: u32,
    out: *mut RawImage,
) -> Status {
    // SAFETY: forwarded as received from the plugin.
    unsafe { alloc_output(ctx, port, format, width, height, out, true) }
}

unsafe extern "C" fn host_alloc_image_for_overwrite(
    ctx: *mut c_void,
    port: u32,
    format: u32,
    width: u32,
    height: u32,
    out: *mut RawImage,
) -> Status {
    // SAFETY: forwarded as received from the plugin.
    unsafe { alloc_output(ctx, port, format, width, height, out, false) }
}

/// Both allocation services; `clear` says whether the plugin was promised
/// zeros.
///
/// # Safety
/// `ctx` is the context of a call in progress and `out` is writable.
unsafe fn alloc_output(
    ctx: *mut c_void,
    port: u32,
    format: u32,
    width: u32,
    height: u32,
    out: *mut RawImage,
    clear: bool,
) -> Status {
    // SAFETY: as above.
    let ctx = unsafe { call_ctx(ctx) };
    let schema = &ctx.node.op.schema;
    let Some(spec) = schema.outputs.get(port as usize) else {
        return ctx.refuse(
            status::INTERNAL,
            format!(
                "asked for output port #{port}, the schema has {}",
                schema.outputs.len()
            ),
        );
    };
    let Some(pf) = PixelFormat::from_code(format) else {
        return ctx.refuse(
            status::INTERNAL,
            format!("asked for unknown pixel format code {format}"),
        );
    };
    match &spec.kind {
        PortKind::Image(formats) if formats.contains(&pf) => {}
        kind => {
            return ctx.refuse(
                status::INTERNAL,
                format!(
                    "produced a {pf} image on output `{}`, which the schema declares as {}",
                    spec.name,
                    kind.describe()
                ),
            );
        }
    }
    if ctx.slots[port as usize].is_some() {
        return ctx.refuse(
            status::INTERNAL,
            format!("allocated output `{}` twice", spec.name),
        );
    }
    if let Err(broken) = check_promises(ctx, spec, pf, width, height) {
        return ctx.refuse(status::INTERNAL, broken);
    }
    let pixels = u64::from(width) * u64::from(height);
    if pixels > ctx.max_pixels {
        return ctx.refuse(status::LIMIT, format!(
            "output `{}` would be {width}x{height} = {pixels} pixels, above the limit of {} (raise it with --max-pixels)",
            spec.name, ctx.max_pixels
        ));
    }
    let img = if clear {
        HostImage::zeroed(pf, width as usize, height as usize)
    } else {
        HostImage::for_overwrite(pf, width as usize, height as usize)
    };
    let Some(mut img) = img else {
        return ctx.refuse(
            status::OUT_OF_MEMORY,
            format!("out of memory allocating a {width}x{height} {pf} image"),
        );
    };
    // SAFETY: the plugin passes a writable descriptor.
    unsafe { *out = img.raw() };
    ctx.slots[port as usize] = Some(Slot::Image(img));
    status::OK
}

/// Checks an output the plugin is about to allocate against what its schema
/// promised about it, so that a faulty operator is caught at its own node
/// instead of confusing the next one.
fn check_promises(
    ctx: &CallCtx<'_>,
    spec: &PortSpec,
    pf: PixelFormat,
    width: u32,
    height: u32,
) -> Result<(), String> {
    let schema = &ctx.node.op.schema;
    let input_image = |port: &str| {
        let i = schema.input_index(port)?;
        match ctx.inputs.get(i) {
            Some(Some(Data::Image(img))) => Some(img.clone()),
            _ => None,
        }
    };
    if let Some(img) = spec.same_size_as.as_deref().and_then(input_image) {
        let (w, h) = (img.width(), img.height());
        if (w, h) != (width as usize, height as usize) {
            return Err(format!(
                "produced a {width}x{height} image on output `{}`, but its schema promises the size of input `{}` ({w}x{h})",
                spec.name,
                spec.same_size_as.as_deref().unwrap_or_default()
            ));
        }
    }
    let named = spec
        .format_param
        .as_ref()
        .and_then(|p| ctx.params.iter().find(|(n, _)| n == p))
        .and_then(|(_, v)| v.as_str())
        .and_then(PixelFormat::from_name);
    let expected = match named {
        Some(f) => Some((
            f,
            format!("parameter `{}`", spec.format_param.as_deref().unwrap_or_default()),
        )),
        None => spec
            .same_format_as
            .as_deref()
            .and_then(|port| input_image(port).map(|img| (img.format(), format!("input `{port}`")))),
    };
    if let Some((want, why)) = expected {
        if want != pf {
            return Err(format!(
                "produced a {pf} image on output `{}`, but its schema promises {want} (from {why})",
                spec.name
            ));
        }
    }
    Ok(())
}

unsafe extern "C" fn host_set_output(ctx: *mut c_void, port: u32, raw: *const RawValue) -> Status {
    // SAFETY: as above.
    let ctx = unsafe { call_ctx(ctx) };
    let schema = &ctx.node.op.schema;
    let Some(spec) = schema.outputs.get(port as usize) else {
        return ctx.refuse(
            status::INTERNAL,
            format!("set output port #{port}, the schema has {}", schema.outputs.len()),
        );
    };
    if raw.is_null() {
        return ctx.refuse(status::INTERNAL, format!("set output `{}` to nothing", spec.name));
    }
    // SAFETY: the plugin passes a tree valid for the call.
    let value = match unsafe { value::decode(&*raw) } {
        Ok(v) => v,
        Err(e) => {
            return ctx.refuse(status::INTERNAL, format!("output `{}`: {e}", spec.name));
        }
    };
    let data = match (&spec.kind, value) {
        (PortKind::Scalar, v) => match v.as_f64() {
            Some(x) => Data::Scalar(x),
            None => {
                return ctx.refuse(
                    status::INTERNAL,
                    format!("output `{}` is a scalar, got {v}", spec.name),
                );
            }
        },
        (PortKind::Path | PortKind::Table, v) => Data::Value(Arc::new(v)),
        (PortKind::Image(_), _) => {
            return ctx.refuse(
                status::INTERNAL,
                format!("output `{}` is an image; allocate it instead", spec.name),
            );
        }
    };
    ctx.slots[port as usize] = Some(Slot::Data(data));
    status::OK
}

struct TaskData {
    task: abi::TaskFn,
    user: *const c_void,
}

// SAFETY: the plugin promises (through the SDK's `Sync` bound) that its task
// may run on several threads at once.
unsafe impl Sync for TaskData {}

unsafe extern "C" fn host_parallel_for(
    _ctx: *mut c_void,
    n: usize,
    grain: usize,
    task: abi::TaskFn,
    user: *const c_void,
) -> Status {
    let grain = grain.max(1);
    let chunks = n.div_ceil(grain);
    let data = TaskData { task, user };
    let data = &data;
    (0..chunks).into_par_iter().for_each(move |c| {
        let begin = c * grain;
        let end = (begin + grain).min(n);
        // SAFETY: the plugin's task and data are valid until this returns.
        unsafe { (data.task)(data.user, begin, end) };
    });
    status::OK
}

unsafe extern "C" fn host_write_file(ctx: *mut c_void, path: RawStr, data: *const u8, len: usize) -> Status {
    // SAFETY: as above.
    let ctx = unsafe { call_ctx(ctx) };
    // SAFETY: the plugin passes a path valid for the call.
    let path = PathBuf::from(unsafe { path.to_string_lossy() });
    let bytes = if len == 0 {
        &[][..]
    } else {
        // SAFETY: the plugin passes `len` readable bytes.
        unsafe { std::slice::from_raw_parts(data, len) }
    };
    match write_atomic(&path, bytes) {
        Ok(()) => {
            ctx.files.push(path);
            status::OK
        }
        Err(e) => {
            ctx.error = Some(format!("cannot write {}: {e}", path.display()));
            status::IO
        }
    }
}

unsafe extern "C" fn host_is_cancelled(ctx: *mut c_void) -> u32 {
    // SAFETY: as above; read-only, since parallel tasks may ask.
    let ctx = unsafe { &*(ctx as *const CallCtx<'_>) };
    u32::from(ctx.cancel.load(Ordering::Relaxed))
}

static HOST_API: abi::HostApi = abi::HostApi {
    struct_size: abi::HOST_API_SIZE,
    abi_major: abi::ABI_MAJOR,
    abi_minor: abi::ABI_MINOR,
    reserved0: 0,
    set_error: host_set_error,
    log: host_log,
    alloc_image: host_alloc_image,
    set_output: host_set_output,
    parallel_for: host_parallel_for,
    write_file: host_write_file,
    is_cancelled: host_is_cancelled,
    alloc_image_for_overwrite: Some(host_alloc_image_for_overwrite),
    reserved: [0; 7],
};
