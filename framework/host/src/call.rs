//! One operator call: what the host checks and provides around it.
//!
//! The ABI itself (encoding the call, the service table, the trampolines
//! back into the host) is the plugin API's [`mmpipe_plugin_api::host`];
//! this module is what mmpipe's host puts behind it: the inputs' formats
//! checked against the schema before the call, output images from the
//! buffer pool ([`HostImage`]), every output checked against what the
//! schema promises about it (`same_size_as`, `same_format_as`,
//! `format_param`) and against the pixel limit, cancellation, and atomic
//! file writes. It knows nothing of the scheduler that calls it.

use crate::atomic::write_atomic;
use crate::data::{Data, HostImage};
use crate::graph::Node;
use mmpipe_plugin_api::abi::{status, RawImage, Status};
use mmpipe_plugin_api::host::{self, CallInput, OutputValue, Services};
use mmpipe_plugin_api::{ErrorKind, OpError, PixelFormat, PortKind, PortSpec, Value};
use rayon::prelude::*;
use std::borrow::Cow;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

/// What one operator call produced.
#[derive(Debug)]
pub(crate) struct CallResult {
    /// One value per output port of the schema.
    pub outputs: Vec<Option<Data>>,
    /// Files written, in the order written.
    pub files: Vec<PathBuf>,
}

enum Slot {
    Image(HostImage),
    Data(Data),
}

/// The host's services for one call.
struct HostCall<'a> {
    node: &'a Node,
    max_pixels: u64,
    cancel: &'a AtomicBool,
    /// The call's inputs and parameters, to check outputs against what the
    /// schema promises (`same_size_as`, `same_format_as`, `format_param`).
    inputs: &'a [Option<Data>],
    params: &'a [(String, Value)],
    /// What the plugin has produced so far (services may be called from
    /// its parallel tasks).
    state: Mutex<CallState>,
}

struct CallState {
    slots: Vec<Option<Slot>>,
    error: Option<String>,
    /// The first request a host service refused (status and why): it fails
    /// the call whatever the plugin returns or says afterwards.
    refusal: Option<(Status, String)>,
    files: Vec<PathBuf>,
}

impl CallState {
    /// Records a refused request and returns its status for the plugin.
    fn refuse(&mut self, code: Status, message: String) -> Status {
        self.refusal.get_or_insert((code, message));
        code
    }
}

impl HostCall<'_> {
    fn lock(&self) -> MutexGuard<'_, CallState> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// Calls one operator through the ABI. A failure is the operator's error,
/// or the host's refusal of what it produced.
pub(crate) fn call_operator(
    node: &Node,
    params: &[(String, Value)],
    inputs: &[Option<Data>],
    max_pixels: u64,
    cancel: &AtomicBool,
) -> Result<CallResult, OpError> {
    let schema = &node.op.schema;
    // Inputs: check formats the way the schema declares them.
    for (port, input) in schema.inputs.iter().zip(inputs) {
        if let (PortKind::Image(formats), Some(Data::Image(img))) = (&port.kind, input) {
            if !formats.contains(&img.format()) {
                return Err(OpError::new(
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
    let call_inputs: Vec<CallInput<'_>> = inputs
        .iter()
        .map(|input| match input {
            Some(Data::Image(img)) => CallInput::Image(img.raw_readonly()),
            Some(Data::Scalar(v)) => CallInput::Value(Cow::Owned(Value::Float(*v))),
            Some(Data::Value(v)) => CallInput::Value(Cow::Borrowed(&**v)),
            None => CallInput::None,
        })
        .collect();
    let services = HostCall {
        node,
        max_pixels,
        cancel,
        inputs,
        params,
        state: Mutex::new(CallState {
            slots: (0..schema.outputs.len()).map(|_| None).collect(),
            error: None,
            refusal: None,
            files: Vec::new(),
        }),
    };
    // SAFETY: `run` and `user` come from a loaded, never-unloaded plugin's
    // descriptor; the input images are held by `inputs` for the whole call
    // and nobody writes an image once it is an edge's value.
    let code = unsafe {
        host::call(
            node.op.run,
            node.op.user,
            &call_inputs,
            params,
            max_pixels,
            &services,
        )
    };
    let mut state = services.state.into_inner().unwrap_or_else(|e| e.into_inner());
    if let Some((code, message)) = state.refusal.take() {
        return Err(OpError::new(ErrorKind::from_status(code), message));
    }
    if code != status::OK {
        let message = state
            .error
            .take()
            .unwrap_or_else(|| format!("returned status {code} without a message"));
        // Files it wrote before failing are complete (atomic writes).
        return Err(OpError::new(ErrorKind::from_status(code), message));
    }
    let mut outputs = Vec::with_capacity(state.slots.len());
    for (port, slot) in schema.outputs.iter().zip(state.slots) {
        match slot {
            Some(Slot::Image(img)) => outputs.push(Some(Data::Image(Arc::new(img)))),
            Some(Slot::Data(d)) => outputs.push(Some(d)),
            None => {
                return Err(OpError::new(
                    ErrorKind::Internal,
                    format!("returned success without producing its output `{}`", port.name),
                ))
            }
        }
    }
    Ok(CallResult {
        outputs,
        files: state.files,
    })
}

// SAFETY: `alloc_image` hands out a fresh `HostImage` of exactly the
// requested format and size (rows padded and 64-byte aligned, zeroed when
// `clear` is set, otherwise zeros or an earlier image's pixels), which it
// keeps in its slot, unread, until the call has returned; `parallel_for`
// is rayon's, which returns (or unwinds) only when every chunk has run.
unsafe impl Services for HostCall<'_> {
    fn alloc_image(
        &self,
        port: u32,
        format: u32,
        width: u32,
        height: u32,
        clear: bool,
    ) -> Result<RawImage, Status> {
        let mut state = self.lock();
        let schema = &self.node.op.schema;
        let Some(spec) = schema.outputs.get(port as usize) else {
            return Err(state.refuse(
                status::INTERNAL,
                format!(
                    "asked for output port #{port}, the schema has {}",
                    schema.outputs.len()
                ),
            ));
        };
        let Some(pf) = PixelFormat::from_code(format) else {
            return Err(state.refuse(
                status::INTERNAL,
                format!("asked for unknown pixel format code {format}"),
            ));
        };
        match &spec.kind {
            PortKind::Image(formats) if formats.contains(&pf) => {}
            kind => {
                return Err(state.refuse(
                    status::INTERNAL,
                    format!(
                        "produced a {pf} image on output `{}`, which the schema declares as {}",
                        spec.name,
                        kind.describe()
                    ),
                ));
            }
        }
        if state.slots[port as usize].is_some() {
            return Err(state.refuse(
                status::INTERNAL,
                format!("allocated output `{}` twice", spec.name),
            ));
        }
        if let Err(broken) = self.check_promises(spec, pf, width, height) {
            return Err(state.refuse(status::INTERNAL, broken));
        }
        let pixels = u64::from(width) * u64::from(height);
        if pixels > self.max_pixels {
            return Err(state.refuse(status::LIMIT, format!(
                "output `{}` would be {width}x{height} = {pixels} pixels, above the limit of {} (raise it with --max-pixels)",
                spec.name, self.max_pixels
            )));
        }
        let img = if clear {
            HostImage::zeroed(pf, width as usize, height as usize)
        } else {
            HostImage::for_overwrite(pf, width as usize, height as usize)
        };
        let Some(mut img) = img else {
            return Err(state.refuse(
                status::OUT_OF_MEMORY,
                format!("out of memory allocating a {width}x{height} {pf} image"),
            ));
        };
        let raw = img.raw();
        state.slots[port as usize] = Some(Slot::Image(img));
        Ok(raw)
    }

    fn set_output(&self, port: u32, value: OutputValue) -> Status {
        let mut state = self.lock();
        let schema = &self.node.op.schema;
        let Some(spec) = schema.outputs.get(port as usize) else {
            return state.refuse(
                status::INTERNAL,
                format!("set output port #{port}, the schema has {}", schema.outputs.len()),
            );
        };
        let value = match value {
            OutputValue::Value(v) => v,
            OutputValue::Missing => {
                return state.refuse(status::INTERNAL, format!("set output `{}` to nothing", spec.name));
            }
            OutputValue::Invalid(e) => {
                return state.refuse(status::INTERNAL, format!("output `{}`: {e}", spec.name));
            }
        };
        let data = match (&spec.kind, value) {
            (PortKind::Scalar, v) => match v.as_f64() {
                Some(x) => Data::Scalar(x),
                None => {
                    return state.refuse(
                        status::INTERNAL,
                        format!("output `{}` is a scalar, got {v}", spec.name),
                    );
                }
            },
            (PortKind::Path | PortKind::Table, v) => Data::Value(Arc::new(v)),
            (PortKind::Image(_), _) => {
                return state.refuse(
                    status::INTERNAL,
                    format!("output `{}` is an image; allocate it instead", spec.name),
                );
            }
        };
        state.slots[port as usize] = Some(Slot::Data(data));
        status::OK
    }

    fn set_error(&self, message: String) {
        self.lock().error = Some(message);
    }

    fn log(&self, level: u32, message: &str) {
        if level <= 1 {
            let what = if level == 0 { "error" } else { "warning" };
            eprintln!("{what}: node `{}`: {message}", self.node.id);
        }
    }

    /// On the pool the call runs on (the runtime's).
    fn parallel_for(&self, chunks: usize, task: &(dyn Fn(usize) + Sync)) {
        (0..chunks).into_par_iter().for_each(task);
    }

    fn write_file(&self, path: &str, bytes: &[u8]) -> Status {
        let path = PathBuf::from(path);
        match write_atomic(&path, bytes) {
            Ok(()) => {
                self.lock().files.push(path);
                status::OK
            }
            Err(e) => {
                self.lock().error = Some(format!("cannot write {}: {e}", path.display()));
                status::IO
            }
        }
    }

    fn is_cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }
}

impl HostCall<'_> {
    /// Checks an output the plugin is about to allocate against what its
    /// schema promised about it, so that a faulty operator is caught at its
    /// own node instead of confusing the next one.
    fn check_promises(
        &self,
        spec: &PortSpec,
        pf: PixelFormat,
        width: u32,
        height: u32,
    ) -> Result<(), String> {
        let schema = &self.node.op.schema;
        let input_image = |port: &str| {
            let i = schema.input_index(port)?;
            match self.inputs.get(i) {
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
            .and_then(|p| self.params.iter().find(|(n, _)| n == p))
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
}
