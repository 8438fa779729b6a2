//! `mmpipe._native`: the host and the shipped plugins, for the Python
//! package (`python/mmpipe`), which builds the user-facing API on top.
//!
//! Everything a user reaches goes through the host's public interface, as
//! the command does: a pipeline (a pipeline file, or for one operator call a
//! two-node pipeline built with the host's builder) is validated against
//! the operators' schemas, then run; numpy arrays come in as images of the
//! host's `given` operator ([`mmpipe_host::given`]) and results go back as
//! numpy arrays, floats and JSON texts. The GIL is released while a graph
//! runs. Values that are not images (tables, paths, sweep reports,
//! problems) cross as JSON or plain tuples, and the Python side shapes them.
//!
//! Copies: an input array whose rows are contiguous is read in place
//! ([`HostImage::borrowed`]); others are copied once into a host image. An
//! image result is shown to Python as a numpy array over the host's own
//! buffer ([`HostBuffer`]), copied only when something else still holds it.

use mmpipe_host::builder::PipelineBuilder;
use mmpipe_host::diagnostic::{render, Problem, Sources};
use mmpipe_host::{Data, Given, Graph, HostImage, LoadOptions, Registry, RunError, Runtime, SearchPath};
use mmpipe_plugin_api::abi::EntryFn;
use mmpipe_plugin_api::{PixelFormat, PortKind};
use numpy::ndarray::{Array2, ArrayView2, ShapeBuilder};
use numpy::{PyArray2, PyArrayDescrMethods, PyReadonlyArray2, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyException, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock, RwLock};

pyo3::create_exception!(
    mmpipe,
    PipelineError,
    PyException,
    "The pipeline is invalid: the message is the rendered diagnostic; `problems` holds each problem."
);
pyo3::create_exception!(
    mmpipe,
    OperatorError,
    PyRuntimeError,
    "An operator failed while running (or panicked): `node` names it."
);

/// The shipped plugins, linked in.
const LINKED: [(&str, EntryFn); 11] = [
    ("io", mmpipe_io::mmpipe_linked_entry),
    ("filters", mmpipe_filters::mmpipe_linked_entry),
    ("morphology", mmpipe_morphology::mmpipe_linked_entry),
    ("distance", mmpipe_distance::mmpipe_linked_entry),
    ("pointwise", mmpipe_pointwise::mmpipe_linked_entry),
    ("segmentation", mmpipe_segmentation::mmpipe_linked_entry),
    ("planning", mmpipe_planning::mmpipe_linked_entry),
    ("geodesic", mmpipe_geodesic::mmpipe_linked_entry),
    ("thinning", mmpipe_thinning::mmpipe_linked_entry),
    ("edges", mmpipe_edges::mmpipe_linked_entry),
    ("synth", mmpipe_synth::mmpipe_linked_entry),
];

/// Operator calls keep their validated two-node graphs, by operator,
/// parameters and input formats, so a repeated call is only a run.
const CALL_CACHE_LIMIT: usize = 512;

struct State {
    registry: RwLock<Arc<Registry>>,
    runtimes: Mutex<HashMap<usize, Arc<Runtime>>>,
    default_threads: Mutex<Option<usize>>,
    calls: Mutex<HashMap<String, Arc<Graph>>>,
}

fn state() -> &'static State {
    static STATE: OnceLock<State> = OnceLock::new();
    STATE.get_or_init(|| State {
        registry: RwLock::new(Arc::new(build_registry(&[]))),
        runtimes: Mutex::new(HashMap::new()),
        default_threads: Mutex::new(None),
        calls: Mutex::new(HashMap::new()),
    })
}

/// The linked plugins, the `given` operator, then the libraries in `extra`
/// and in `MMPIPE_PLUGIN_PATH` (a linked plugin shadows a library of the
/// same name).
fn build_registry(extra: &[PathBuf]) -> Registry {
    let mut registry = Registry::default();
    for (name, entry) in LINKED {
        registry.add_linked(name, entry);
    }
    registry.add_given_operator();
    registry.load_dirs(&SearchPath::user(extra).dirs);
    registry
}

fn registry() -> Arc<Registry> {
    state().registry.read().unwrap_or_else(|e| e.into_inner()).clone()
}

fn runtime(threads: Option<usize>) -> PyResult<Arc<Runtime>> {
    let s = state();
    let threads = threads
        .or(*s.default_threads.lock().unwrap_or_else(|e| e.into_inner()))
        .unwrap_or(0);
    let mut runtimes = s.runtimes.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(rt) = runtimes.get(&threads) {
        return Ok(rt.clone());
    }
    let rt =
        Runtime::new((threads > 0).then_some(threads)).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let rt = Arc::new(rt);
    runtimes.insert(threads, rt.clone());
    Ok(rt)
}

/// Reloads the plugins with `dirs` searched first (then
/// `MMPIPE_PLUGIN_PATH`); returns the refusals, one line each.
#[pyfunction]
fn load_plugins(dirs: Vec<PathBuf>) -> Vec<String> {
    let registry = build_registry(&dirs);
    let errors = registry.errors.iter().map(ToString::to_string).collect();
    *state().registry.write().unwrap_or_else(|e| e.into_inner()) = Arc::new(registry);
    state().calls.lock().unwrap_or_else(|e| e.into_inner()).clear();
    errors
}

/// `(name, version, origin, operators)` of every plugin.
#[pyfunction]
fn plugins() -> Vec<(String, String, String, Vec<String>)> {
    let registry = registry();
    registry
        .plugins
        .iter()
        .enumerate()
        .map(|(index, p)| {
            let ops = registry
                .ops
                .iter()
                .filter(|(_, hs)| hs.iter().any(|h| h.plugin == index))
                .map(|(name, _)| name.clone())
                .collect();
            (
                p.name.clone(),
                p.version.clone(),
                p.path.display().to_string(),
                ops,
            )
        })
        .collect()
}

/// Every operator's schema as JSON (the ABI's own schema text).
#[pyfunction]
fn schemas() -> Vec<String> {
    let registry = registry();
    registry
        .ops
        .values()
        .filter_map(|handles| handles.first())
        .map(|h| h.schema.to_json())
        .collect()
}

/// Sets the number of worker threads of later runs (`None`: every core).
#[pyfunction]
#[pyo3(signature = (threads=None))]
fn set_threads(threads: Option<usize>) -> PyResult<()> {
    if threads == Some(0) {
        return Err(PyValueError::new_err(
            "threads must be at least 1 (or None for every core)",
        ));
    }
    *state().default_threads.lock().unwrap_or_else(|e| e.into_inner()) = threads;
    Ok(())
}

/// The worker threads a run with `threads` uses.
#[pyfunction]
#[pyo3(signature = (threads=None))]
fn threads(threads: Option<usize>) -> PyResult<usize> {
    Ok(runtime(threads)?.threads())
}

/// A 2-D numpy array as a host image, with its format. `what` names it in
/// errors (`input 'image' of erode`).
fn to_image(array: &Bound<'_, PyAny>, what: &str) -> PyResult<HostImage> {
    let untyped = array.cast::<PyUntypedArray>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{what} must be a numpy array, got {}",
            array.get_type().name().map(|n| n.to_string()).unwrap_or_default()
        ))
    })?;
    if untyped.ndim() != 2 {
        return Err(PyValueError::new_err(format!(
            "{what} must be a 2-D array (one grey channel), got {} dimensions of shape {:?}",
            untyped.ndim(),
            untyped.shape()
        )));
    }
    let dtype: String = untyped.dtype().getattr("str")?.extract()?;
    let kind = dtype.trim_start_matches(['<', '>', '=', '|']);
    if untyped.dtype().is_native_byteorder() == Some(false) && matches!(kind, "u2" | "f4" | "f8") {
        // Another byte order (a big-endian file's array): converted first.
        let native = array.call_method1("astype", (format!("={kind}"),))?;
        return to_image(&native, what);
    }
    match kind {
        "u1" => borrowed_or_copied::<u8>(array, PixelFormat::Gray8),
        "u2" => borrowed_or_copied::<u16>(array, PixelFormat::Gray16),
        "f4" => borrowed_or_copied::<f32>(array, PixelFormat::GrayF32),
        // As the `.npy` reader does: rounded to the nearest f32.
        "f8" => copied::<f64, f32>(array, PixelFormat::GrayF32, |v| v as f32),
        _ => Err(PyTypeError::new_err(format!(
            "{what} has dtype {}, but images are uint8, uint16, float32 or float64 (read as float32)",
            untyped.dtype()
        ))),
    }
}

/// Inputs copied into host buffers so far (a diagnostic: the tests check
/// which layouts are read in place).
static INPUT_COPIES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// How many input arrays have been copied (not read in place) so far.
#[pyfunction]
fn input_copies() -> usize {
    INPUT_COPIES.load(std::sync::atomic::Ordering::Relaxed)
}

/// The array read in place when its rows are runs of contiguous pixels
/// (C order, or the padded rows of an earlier result), aligned; else
/// copied into a host buffer.
fn borrowed_or_copied<T: numpy::Element + Copy>(
    array: &Bound<'_, PyAny>,
    format: PixelFormat,
) -> PyResult<HostImage> {
    let readonly: PyReadonlyArray2<'_, T> = array.extract()?;
    let view: ArrayView2<'_, T> = readonly.as_array();
    let (h, w) = view.dim();
    let strides = view.strides();
    if h > 0 && w > 0 && (strides[1] == 1 || w == 1) && strides[0] >= w as isize {
        let stride = strides[0] as usize * std::mem::size_of::<T>();
        let owner: Box<dyn Send + Sync> = Box::new(array.clone().unbind());
        // SAFETY: the view's rows are `w` contiguous pixels `stride` bytes
        // apart with positive strides, so the `(h - 1) * stride + w * size`
        // bytes from the first pixel lie inside the array's buffer, which
        // `owner` (a reference to the array) keeps alive as long as the
        // image lives. The array must not be written while an operator
        // reads it: the package documents inputs as read-only during a call.
        let borrowed =
            unsafe { HostImage::borrowed(format, w, h, stride, view.as_ptr().cast::<u8>(), owner) };
        if let Ok(img) = borrowed {
            return Ok(img);
        }
    }
    copied::<T, T>(array, format, |v| v)
}

/// The array copied, pixel by pixel through `convert`, into a host buffer.
fn copied<T: numpy::Element + Copy, U: numpy::Element + Copy>(
    array: &Bound<'_, PyAny>,
    format: PixelFormat,
    convert: impl Fn(T) -> U,
) -> PyResult<HostImage> {
    INPUT_COPIES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let readonly: PyReadonlyArray2<'_, T> = array.extract()?;
    let view: ArrayView2<'_, T> = readonly.as_array();
    let (h, w) = view.dim();
    let mut img = HostImage::for_overwrite(format, w, h)
        .ok_or_else(|| PyValueError::new_err(format!("a {w}x{h} image does not fit in memory")))?;
    for (y, row) in view.rows().into_iter().enumerate() {
        let out = pixels_mut::<U>(img.row_bytes_mut(y));
        match row.as_slice() {
            Some(slice) => {
                for (o, &v) in out.iter_mut().zip(slice) {
                    *o = convert(v);
                }
            }
            None => {
                for (o, &v) in out.iter_mut().zip(row.iter()) {
                    *o = convert(v);
                }
            }
        }
    }
    Ok(img)
}

/// A host image row's bytes as pixels of type `T` (u8, u16 or f32: the
/// host's rows start 64-byte aligned, so every row is aligned for them).
fn pixels_mut<T: numpy::Element + Copy>(bytes: &mut [u8]) -> &mut [T] {
    let size = std::mem::size_of::<T>();
    assert_eq!(
        bytes.as_ptr() as usize % std::mem::align_of::<T>(),
        0,
        "host rows are aligned"
    );
    // SAFETY: aligned for T (checked), `len / size` whole values inside the
    // slice, and every bit pattern is a valid u8, u16 or f32.
    unsafe { std::slice::from_raw_parts_mut(bytes.as_mut_ptr().cast::<T>(), bytes.len() / size) }
}

/// Owns a host image whose pixels a numpy array shows in place: the
/// array's base object, so the buffer lives as long as the array.
#[pyclass(frozen, module = "mmpipe._native")]
struct HostBuffer {
    _image: HostImage,
}

/// An image result as a numpy array: the host's own buffer, shown in place
/// with its row stride, when the result is the only reference to it (the
/// usual case); a copy when something else still holds it.
fn image_to_numpy(py: Python<'_>, img: Arc<HostImage>) -> PyResult<Py<PyAny>> {
    fn copied<T: numpy::Element>(
        py: Python<'_>,
        (w, h): (usize, usize),
        pixels: Vec<T>,
    ) -> PyResult<Py<PyAny>> {
        let array = Array2::from_shape_vec((h, w), pixels).expect("an image holds width x height pixels");
        Ok(PyArray2::from_owned_array(py, array).into_any().unbind())
    }
    // The host's own copy into packed pixels.
    fn copy_of(py: Python<'_>, img: &HostImage) -> PyResult<Py<PyAny>> {
        let size = (img.width(), img.height());
        match img.to_owned_image() {
            mmpipe_plugin_api::OwnedImage::Gray8(i) => copied(py, size, i.into_vec()),
            mmpipe_plugin_api::OwnedImage::Gray16(i) => copied(py, size, i.into_vec()),
            mmpipe_plugin_api::OwnedImage::GrayF32(i) => copied(py, size, i.into_vec()),
        }
    }
    fn shown<T: numpy::Element>(py: Python<'_>, mut img: HostImage) -> PyResult<Py<PyAny>> {
        let (w, h) = (img.width(), img.height());
        let size = std::mem::size_of::<T>();
        let row_elements = img.stride() / size;
        let first = img.row_bytes_mut(0).as_mut_ptr().cast::<T>();
        // The pixels are on the heap: moving the image into its owner does
        // not move them.
        let owner = Bound::new(py, HostBuffer { _image: img })?;
        // SAFETY: `first` is the first pixel of `h` rows of `row_elements`
        // elements (`stride` is a multiple of the pixel size and every row
        // holds `w` pixels of type `T`, aligned: rows start 64-byte
        // aligned); the owner keeps the buffer alive and unmoved for as
        // long as the array (its base object) lives, and no one else
        // holds the image, so writes from Python alias nothing.
        let view =
            unsafe { ArrayView2::from_shape_ptr((h, w).strides((row_elements, 1)), first as *const T) };
        // SAFETY: as above: `owner` owns the memory `view` points at and
        // becomes the array's base, which it outlives by construction.
        let array = unsafe { PyArray2::borrow_from_array(&view, owner.into_any()) };
        Ok(array.into_any().unbind())
    }
    // Empty, or an input passed through (still the caller's memory).
    if img.width() == 0 || img.height() == 0 || img.is_borrowed() {
        return copy_of(py, &img);
    }
    match Arc::try_unwrap(img) {
        Ok(owned) => match owned.format() {
            PixelFormat::Gray8 => shown::<u8>(py, owned),
            PixelFormat::Gray16 => shown::<u16>(py, owned),
            PixelFormat::GrayF32 => shown::<f32>(py, owned),
        },
        Err(shared) => copy_of(py, &shared),
    }
}

/// `(code, message, location, help, warning)` of each problem.
type ProblemRow = (String, String, Option<String>, Option<String>, bool);

fn problem_rows(problems: &[Problem], sources: &Sources) -> Vec<ProblemRow> {
    problems
        .iter()
        .map(|p| {
            (
                p.code.as_str().to_string(),
                p.message.clone(),
                p.labels.first().map(|(span, _)| sources.location(*span)),
                p.help.clone(),
                p.warning,
            )
        })
        .collect()
}

fn pipeline_error(py: Python<'_>, problems: &[Problem], sources: &Sources) -> PyErr {
    let rendered = render(problems, sources, false);
    let errors = problems.iter().filter(|p| !p.warning).count();
    let err = PipelineError::new_err(format!(
        "the pipeline is invalid ({errors} error{}); nothing was run\n{rendered}",
        if errors == 1 { "" } else { "s" }
    ));
    let _ = err.value(py).setattr("problems", problem_rows(problems, sources));
    let _ = err.value(py).setattr("rendered", rendered);
    err
}

fn run_error(py: Python<'_>, errors: &[RunError]) -> PyErr {
    let message = errors
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join("\n");
    let err = OperatorError::new_err(message);
    let value = err.value(py);
    if let Some(RunError::Node {
        node,
        op,
        kind,
        message,
        ..
    }) = errors.iter().find(|e| matches!(e, RunError::Node { .. }))
    {
        let _ = value.setattr("node", node.clone());
        let _ = value.setattr("op", op.clone());
        let _ = value.setattr("kind", kind.describe());
        let _ = value.setattr("reason", message.clone());
    } else {
        let _ = value.setattr("node", py.None());
    }
    err
}

/// One result: `(node, port, kind, value)` with kind `image` (a numpy
/// array), `scalar` (a float) or `json` (a JSON text).
type ResultRow = (String, String, &'static str, Py<PyAny>);

/// What `Pipeline.run` returns: `(results, files written, the sweep's
/// report as JSON, notes)`.
type RunRows = (Vec<ResultRow>, Vec<String>, Option<String>, Vec<String>);

fn result_rows(py: Python<'_>, results: Vec<(String, String, Data)>) -> PyResult<Vec<ResultRow>> {
    results
        .into_iter()
        .map(|(node, port, data)| {
            let (kind, value) = match data {
                Data::Image(img) => ("image", image_to_numpy(py, img)?),
                Data::Scalar(v) => ("scalar", v.into_pyobject(py)?.into_any().unbind()),
                Data::Value(v) => (
                    "json",
                    mmpipe_host::schema_json::value_to_json(&v)
                        .to_string()
                        .into_pyobject(py)?
                        .into_any()
                        .unbind(),
                ),
            };
            Ok((node, port, kind, value))
        })
        .collect()
}

/// Calls one operator: `inputs` are `(port, array)`, `params` are
/// `(name, TOML value text)`. Returns the operator's outputs.
#[pyfunction]
#[pyo3(signature = (op, inputs, params, threads=None))]
fn call(
    py: Python<'_>,
    op: &str,
    inputs: Vec<(String, Bound<'_, PyAny>)>,
    params: Vec<(String, String)>,
    threads: Option<usize>,
) -> PyResult<Vec<ResultRow>> {
    let registry = registry();
    let Some(handle) = registry.providers(op).first() else {
        return Err(PyValueError::new_err(format!(
            "no loaded plugin provides the operator `{op}`"
        )));
    };
    let schema = &handle.schema;
    // (port, the host operator that gives it, value)
    let mut values: Vec<(String, &'static str, Data)> = Vec::with_capacity(inputs.len());
    for (port, value) in &inputs {
        let Some(spec) = schema.inputs.iter().find(|p| &p.name == port) else {
            let names: Vec<&str> = schema.inputs.iter().map(|p| p.name.as_str()).collect();
            return Err(PyTypeError::new_err(format!(
                "`{op}` has no input port `{port}`; its ports: {}",
                names.join(", ")
            )));
        };
        let what = format!("input `{port}` of {op}");
        let data = match &spec.kind {
            PortKind::Image(formats) => {
                let img = to_image(value, &what)?;
                if !formats.contains(&img.format()) {
                    return Err(PyTypeError::new_err(format!(
                        "{what} is a {} image, but `{op}` accepts {}",
                        img.format(),
                        spec.kind.describe()
                    )));
                }
                Data::Image(Arc::new(img))
            }
            PortKind::Scalar => Data::Scalar(value.extract::<f64>().map_err(|_| {
                PyTypeError::new_err(format!("{what} takes a number, not {}", type_name(value)))
            })?),
            PortKind::Path | PortKind::Table => {
                // Given as its JSON text (the Python layer dumps dicts and lists).
                let text: String = value.extract().map_err(|_| {
                    PyTypeError::new_err(format!(
                        "{what} takes a {} (a dict, as the operators return it), not {}",
                        spec.kind.describe(),
                        type_name(value)
                    ))
                })?;
                let json: serde_json::Value =
                    serde_json::from_str(&text).map_err(|e| PyValueError::new_err(format!("{what}: {e}")))?;
                let v = mmpipe_host::schema_json::json_to_value(&json)
                    .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))?;
                Data::Value(Arc::new(v))
            }
        };
        values.push((port.clone(), mmpipe_host::given::given_op_for(&spec.kind), data));
    }
    for spec in schema.inputs.iter().filter(|p| !p.optional) {
        if !values.iter().any(|(port, _, _)| port == &spec.name) {
            return Err(PyTypeError::new_err(format!(
                "`{op}` needs its input `{}` ({})",
                spec.name,
                spec.kind.describe()
            )));
        }
    }
    let mut key = op.to_string();
    for (port, given_op, data) in &values {
        match data {
            Data::Image(img) => key.push_str(&format!("\u{0}{port}:{}", img.format())),
            _ => key.push_str(&format!("\u{0}{port}:{given_op}")),
        }
    }
    for (name, text) in &params {
        key.push_str(&format!("\u{0}{name}={text}"));
    }
    let cached = state()
        .calls
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .get(&key)
        .cloned();
    let graph = match cached {
        Some(g) => g,
        None => {
            let graph = Arc::new(call_graph(py, &registry, op, &values, &params)?);
            let mut calls = state().calls.lock().unwrap_or_else(|e| e.into_inner());
            if calls.len() >= CALL_CACHE_LIMIT {
                calls.clear();
            }
            calls.insert(key, graph.clone());
            graph
        }
    };
    let mut given = Given::new();
    for (port, _, data) in values {
        given
            .set_input(&graph, &port, data)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    }
    let rt = runtime(threads)?;
    let out = py
        .detach(|| rt.run_given(&graph, &given))
        .map_err(|errors| run_error(py, &errors))?;
    let own = out
        .timings
        .iter()
        .find(|t| t.node == op)
        .map(|t| t.wall.as_secs_f64());
    LAST_OPERATOR_SECONDS.with(|last| last.set(own));
    let results: Vec<(String, String, Data)> = out
        .results
        .into_iter()
        .filter(|(node, _, _)| node == op)
        .collect();
    drop(given);
    result_rows(py, results)
}

thread_local! {
    /// The operator's own time (its call through the ABI, as `--profile`
    /// reports it) in this thread's last `call`.
    static LAST_OPERATOR_SECONDS: std::cell::Cell<Option<f64>> = const { std::cell::Cell::new(None) };
}

/// The operator's own wall time, in seconds, in this thread's last call of
/// an operator function (what `mmpipe run --profile` reports for its node);
/// for measuring what calling from Python adds.
#[pyfunction]
fn last_operator_seconds() -> Option<f64> {
    LAST_OPERATOR_SECONDS.with(|last| last.get())
}

fn type_name(value: &Bound<'_, PyAny>) -> String {
    value.get_type().name().map(|n| n.to_string()).unwrap_or_default()
}

/// The pipeline `given nodes → op`, validated.
fn call_graph(
    py: Python<'_>,
    registry: &Registry,
    op: &str,
    values: &[(String, &'static str, Data)],
    params: &[(String, String)],
) -> PyResult<Graph> {
    let mut p = PipelineBuilder::new(format!("mmpipe.ops.{op}"));
    p.node(op, op);
    for (port, given_op, data) in values {
        let id = mmpipe_host::given::input_node(port);
        p.node(&id, given_op).connect(op, port, &id);
        if let Data::Image(img) = data {
            p.param(&id, "format", mmpipe_host::given::GivenFormat::name(img.format()));
        }
    }
    for (name, value) in params {
        let text = p.text(&format!("{op}({name}=...)"), &format!("{name}={value}"));
        p.param_text(op, text)
            .map_err(|e| PyValueError::new_err(format!("parameter `{name}` of {op}: {e}")))?;
    }
    let checked = p.check(registry, &LoadOptions::default());
    match checked.graph {
        Some(graph) if !checked.problems.iter().any(|p| !p.warning) => Ok(graph),
        _ => Err(pipeline_error(py, &checked.problems, &checked.sources)),
    }
}

/// A pipeline file's text, read and checked when it runs.
#[pyclass(frozen, module = "mmpipe._native")]
struct Pipeline {
    name: String,
    text: String,
    base_dir: PathBuf,
}

#[pymethods]
impl Pipeline {
    #[new]
    fn new(name: String, text: String, base_dir: PathBuf) -> Self {
        Pipeline { name, text, base_dir }
    }

    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    #[getter]
    fn text(&self) -> &str {
        &self.text
    }

    #[getter]
    fn base_dir(&self) -> PathBuf {
        self.base_dir.clone()
    }

    /// Validates with the inputs `(name, dtype-compatible array)` to be
    /// given and `sets` (`node.param=value`); returns `(notes, warnings)`.
    #[pyo3(signature = (inputs, sets, output_dir=None))]
    fn check(
        &self,
        py: Python<'_>,
        inputs: Vec<(String, Bound<'_, PyAny>)>,
        sets: Vec<String>,
        output_dir: Option<PathBuf>,
    ) -> PyResult<(Vec<String>, Vec<ProblemRow>)> {
        let images = self.images(&inputs)?;
        let (_, notes, warnings) = self.graph(py, &images, sets, output_dir)?;
        Ok((notes, warnings))
    }

    /// Runs with `inputs` given as arrays; returns `(results, files,
    /// sweep report as JSON or None, notes)`.
    #[pyo3(signature = (inputs, sets, threads=None, output_dir=None))]
    fn run(
        &self,
        py: Python<'_>,
        inputs: Vec<(String, Bound<'_, PyAny>)>,
        sets: Vec<String>,
        threads: Option<usize>,
        output_dir: Option<PathBuf>,
    ) -> PyResult<RunRows> {
        let images = self.images(&inputs)?;
        let (graph, notes, _) = self.graph(py, &images, sets, output_dir)?;
        let mut given = Given::new();
        for (name, img) in images {
            given
                .set_input(&graph, &name, Data::Image(Arc::new(img)))
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        }
        let rt = runtime(threads)?;
        // As `mmpipe run`: a sweep's trials table and chart are written
        // beside its outputs (and listed among the files).
        let out = py
            .detach(|| rt.run_given_with(&graph, &given, &mmpipe_report::SweepFiles))
            .map_err(|errors| run_error(py, &errors))?;
        let sweep = out.sweep.as_ref().map(sweep_json);
        let files = out.files.iter().map(|f| f.display().to_string()).collect();
        drop(given);
        Ok((result_rows(py, out.results)?, files, sweep, notes))
    }

    /// `mmpipe calibrate`: the sweep measured on every pair of `pairs` (an
    /// index CSV or a folder of images/ and masks/); returns the
    /// calibration as JSON.
    #[pyo3(signature = (pairs, maps, group_by, filters, sets, threads=None))]
    #[allow(clippy::too_many_arguments)] // the keyword arguments of `Pipeline.calibrate`
    fn calibrate(
        &self,
        py: Python<'_>,
        pairs: PathBuf,
        maps: Vec<(String, String)>,
        group_by: Option<String>,
        filters: Vec<(String, String)>,
        sets: Vec<String>,
        threads: Option<usize>,
    ) -> PyResult<String> {
        use mmpipe_host::modes::calibrate::{self, CalibrateOptions};
        let (graph, _, _) = self.graph(py, &[], sets.clone(), None)?;
        if graph.sweep.is_none() {
            return Err(PyValueError::new_err(format!(
                "{}: calibration needs a pipeline with a [sweep]",
                self.name
            )));
        }
        let declared = mmpipe_host::document::declared_inputs(&self.text);
        if declared.is_empty() {
            return Err(PyValueError::new_err(format!(
                "{}: calibration needs named inputs ([pipeline] inputs = {{ image = ..., ideal = ... }})",
                self.name
            )));
        }
        let rows = calibrate::read_rows(&pairs).map_err(PyValueError::new_err)?;
        let maps = maps.into_iter().collect();
        let pairs_found = calibrate::pairs(rows, &pairs, &declared, &maps, &filters);
        if pairs_found.is_empty() {
            return Err(PyValueError::new_err(format!(
                "{} lists no pairs",
                pairs.display()
            )));
        }
        let options = CalibrateOptions {
            base: LoadOptions {
                sets,
                ..LoadOptions::default()
            },
            group_by,
        };
        let source = mmpipe_host::builder::PipelineSource::Text {
            name: self.name.clone(),
            text: self.text.clone(),
            base_dir: self.base_dir.clone(),
        };
        let registry = registry();
        let rt = runtime(threads)?;
        let found = py
            .detach(|| {
                calibrate::run(
                    &rt,
                    &registry,
                    &source,
                    &graph,
                    &pairs_found,
                    &options,
                    &mut |_| {},
                )
            })
            .map_err(PyValueError::new_err)?;
        Ok(calibration_json(&found))
    }
}

impl Pipeline {
    fn images(&self, inputs: &[(String, Bound<'_, PyAny>)]) -> PyResult<Vec<(String, HostImage)>> {
        inputs
            .iter()
            .map(|(name, array)| Ok((name.clone(), to_image(array, &format!("input `{name}`"))?)))
            .collect()
    }

    fn graph(
        &self,
        py: Python<'_>,
        images: &[(String, HostImage)],
        sets: Vec<String>,
        output_dir: Option<PathBuf>,
    ) -> PyResult<(Graph, Vec<String>, Vec<ProblemRow>)> {
        let options = LoadOptions {
            sets,
            output_dir,
            inputs: Vec::new(),
            sequence: false,
            given: images.iter().map(|(n, img)| (n.clone(), img.format())).collect(),
        };
        let registry = registry();
        let checked = mmpipe_host::load_text(&self.name, &self.text, &self.base_dir, &options, &registry);
        match checked.graph {
            Some(graph) => {
                let warnings = problem_rows(&checked.problems, &checked.sources);
                Ok((graph, checked.notes, warnings))
            }
            None => Err(pipeline_error(py, &checked.problems, &checked.sources)),
        }
    }
}

fn edge_json(e: &mmpipe_host::outcome::RangeEdge) -> serde_json::Value {
    serde_json::json!({
        "side": e.side.name(),
        "value": e.value,
        "widen_to": e.beyond(),
        "message": e.message(),
    })
}

fn calibration_json(c: &mmpipe_host::modes::calibrate::Calibration) -> String {
    use mmpipe_host::schema_json::value_to_json;
    let pairs: Vec<serde_json::Value> = c
        .pairs
        .iter()
        .map(|p| match &p.metrics {
            Ok(m) => serde_json::json!({"id": p.id, "metrics": m, "error": null}),
            Err(e) => serde_json::json!({"id": p.id, "metrics": null, "error": e}),
        })
        .collect();
    let groups: Vec<serde_json::Value> = c
        .groups
        .iter()
        .map(|g| serde_json::json!({"name": g.name, "pairs": g.pairs, "means": g.means}))
        .collect();
    serde_json::json!({
        "column": c.column,
        "metric": c.metric,
        "goal": c.goal.name(),
        "node": c.node,
        "param": c.param,
        "values": c.values.iter().map(value_to_json).collect::<Vec<_>>(),
        "pairs": pairs,
        "measured": c.measured,
        "skipped": c.skipped,
        "overall": c.overall.iter().map(|m| serde_json::json!({"mean": m.mean, "count": m.count})).collect::<Vec<_>>(),
        "group_by": c.group_by,
        "groups": groups,
        "best": c.best,
        "best_value": c.best_value().map(value_to_json),
        "best_override": c.best_override(),
        "edge": c.edge().as_ref().map(edge_json),
    })
    .to_string()
}

fn sweep_json(report: &mmpipe_host::SweepReport) -> String {
    use mmpipe_host::schema_json::value_to_json;
    let trials: Vec<serde_json::Value> = report
        .trials
        .iter()
        .map(|t| {
            serde_json::json!({
                "value": value_to_json(&t.value),
                "metric": t.metric,
                "error": t.error,
                "seconds": t.wall.as_secs_f64(),
                "columns": report.columns.iter().zip(&t.columns).map(|(name, v)| {
                    (name.clone(), v.as_ref().map(value_to_json).unwrap_or(serde_json::Value::Null))
                }).collect::<serde_json::Map<_, _>>(),
            })
        })
        .collect();
    let edge = report.edge().as_ref().map(edge_json);
    serde_json::json!({
        "column": report.column,
        "metric": report.metric,
        "goal": report.goal.name(),
        "trials": trials,
        "best": report.best,
        "best_value": report.best_value().map(value_to_json),
        "edge": edge,
    })
    .to_string()
}

/// `(height, width)` of a structuring element as the pipeline language
/// writes it (given as JSON: a string such as `"disk:3"`, or a 0/1 matrix),
/// read by the plugin API's own parser, so the reach `mmpipe.dask` takes is
/// the operators' own.
#[pyfunction]
fn se_extent(json: &str) -> PyResult<(usize, usize)> {
    let refused = |e: String| PyValueError::new_err(format!("{json} is not a structuring element: {e}"));
    let value: serde_json::Value = serde_json::from_str(json).map_err(|e| refused(e.to_string()))?;
    let value = mmpipe_host::schema_json::json_to_value(&value).map_err(refused)?;
    let se = mmpipe_plugin_api::StructuringElement::parse(&value).map_err(|e| refused(e.to_string()))?;
    Ok((se.height(), se.width()))
}

/// Reads a pipeline file.
#[pyfunction]
fn read_pipeline(path: PathBuf) -> PyResult<Pipeline> {
    let text = std::fs::read_to_string(&path)
        .map_err(|e| pyo3::exceptions::PyOSError::new_err(format!("cannot read {}: {e}", path.display())))?;
    let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let base_dir = if base_dir.as_os_str().is_empty() {
        PathBuf::from(".")
    } else {
        base_dir
    };
    Ok(Pipeline {
        name: path.display().to_string(),
        text,
        base_dir,
    })
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("PipelineError", m.py().get_type::<PipelineError>())?;
    m.add("OperatorError", m.py().get_type::<OperatorError>())?;
    m.add_function(wrap_pyfunction!(load_plugins, m)?)?;
    m.add_function(wrap_pyfunction!(plugins, m)?)?;
    m.add_function(wrap_pyfunction!(schemas, m)?)?;
    m.add_function(wrap_pyfunction!(set_threads, m)?)?;
    m.add_function(wrap_pyfunction!(threads, m)?)?;
    m.add_function(wrap_pyfunction!(call, m)?)?;
    m.add_function(wrap_pyfunction!(read_pipeline, m)?)?;
    m.add_function(wrap_pyfunction!(last_operator_seconds, m)?)?;
    m.add_function(wrap_pyfunction!(input_copies, m)?)?;
    m.add_function(wrap_pyfunction!(se_extent, m)?)?;
    m.add_class::<Pipeline>()?;
    m.add_class::<HostBuffer>()?;
    Ok(())
}
