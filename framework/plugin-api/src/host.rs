//! The host's side of the ABI, for hosts: mmpipe's own host and the
//! in-process test harness ([`crate::testing`]).
//!
//! A host implements [`Services`] — output buffers, non-image outputs,
//! error messages, its thread pool, file writes, cancellation — in safe
//! Rust, and runs an operator with [`call`] or asks it about parameters
//! with [`check`]. Everything else about the boundary is written here,
//! once: encoding inputs and parameters into a [`RawCall`] or a
//! [`RawCheck`], the one static [`HostApi`](abi::HostApi) table whose
//! `extern "C"` functions read the plugin's raw arguments and forward them
//! to the host's [`Services`], the fixed chunking of `parallel_for`, and
//! the `report` callback of a check.
//!
//! A call's `ctx` points to a `&dyn Services` on the stack of [`call`], so
//! the table is one static shared by every call, and a service costs one
//! indirect call more than a host-specific table would. Services take
//! `&self`: a plugin may call some of them (`log`, `is_cancelled`, ...)
//! from its parallel tasks, concurrently, so an implementation keeps what
//! it records behind a lock. A panic in a service is caught here and never
//! unwinds into the plugin: the service fails with [`status::INTERNAL`]
//! (or, for those without a status, does nothing).

use crate::abi::{
    self, status, CheckFn, RawCall, RawCheck, RawImage, RawParam, RawStr, RawValue, RunFn, Status, TaskFn,
};
use crate::value::{self, Encoded, Value};
use std::borrow::Cow;
use std::ffi::c_void;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Mutex;

/// What a host offers a running operator, behind the ABI's [`HostApi`](abi::HostApi).
///
/// # Safety
/// The plugin writes through the descriptors [`Services::alloc_image`]
/// returns, so an implementation must return, for `Ok`, a descriptor of
/// exactly the requested format, width and height, whose buffer holds
/// `height` rows of `stride` bytes (at least `width` pixels each, `stride`
/// a multiple of the pixel size), is aligned to the pixel size, is
/// initialized memory (zeros when `clear` is set), is not read or written
/// by anything else, and stays alive and in place until [`call`] returns.
/// An empty image (`width` or `height` 0) may have a null `data`. And
/// [`Services::parallel_for`] must not return, nor unwind, while a task it
/// started is still running (the plugin's task data lives on its stack).
pub unsafe trait Services: Sync {
    /// Allocates the image of output port `port` (a [`abi::pixel_format`]
    /// code, not yet checked). The host keeps the buffer; `clear` says
    /// whether the operator was promised zeros (`alloc_image`) or will
    /// overwrite every pixel (`alloc_image_for_overwrite`, since ABI 1.1).
    /// `Err` is the status the plugin gets (never [`status::OK`]).
    fn alloc_image(
        &self,
        port: u32,
        format: u32,
        width: u32,
        height: u32,
        clear: bool,
    ) -> Result<RawImage, Status>;

    /// Sets non-image output port `port` (not yet checked) to a value,
    /// already copied out of the plugin's tree.
    fn set_output(&self, port: u32, value: OutputValue) -> Status;

    /// Records the message of the error the call is about to return.
    fn set_error(&self, message: String);

    /// A message from the operator (level 0 = error .. 4 = trace).
    fn log(&self, level: u32, message: &str);

    /// Calls `task` once for each chunk index in `0..chunks`, possibly
    /// concurrently and in any order, and returns when all are done. (The
    /// chunk boundaries are fixed by the plugin's `grain`, here: the host
    /// only decides where each chunk runs.)
    fn parallel_for(&self, chunks: usize, task: &(dyn Fn(usize) + Sync));

    /// Writes a whole file (atomically, for a real host).
    fn write_file(&self, path: &str, bytes: &[u8]) -> Status;

    /// Whether the host asks the operator to stop early.
    fn is_cancelled(&self) -> bool;
}

/// The value a plugin handed to `set_output`.
#[derive(Debug, Clone, PartialEq)]
pub enum OutputValue {
    /// The value, decoded.
    Value(Value),
    /// The plugin's tree could not be decoded: why.
    Invalid(String),
    /// The plugin passed a null pointer instead of a value.
    Missing,
}

/// One input of a [`call`], by port position.
#[derive(Debug, Clone)]
pub enum CallInput<'a> {
    /// An unconnected (optional) port.
    None,
    /// An image; its buffer must stay readable, and unwritten, until the
    /// call returns.
    Image(RawImage),
    /// A scalar, path or table.
    Value(Cow<'a, Value>),
}

/// Why an operator refused parameters in [`check`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    /// The parameter the problem is about (empty when none in particular).
    pub param: String,
    /// The operator's message.
    pub message: String,
    /// The check panicked (a bug in the plugin, not in the pipeline).
    pub panicked: bool,
}

/// Parameters encoded for a call or a check: keep it alive while the raw
/// parameters are in use.
struct EncodedParams<'a> {
    _values: Vec<Encoded<'a>>,
    raw: Vec<RawParam>,
}

fn encode_params(params: &[(String, Value)]) -> EncodedParams<'_> {
    let values: Vec<Encoded<'_>> = params.iter().map(|(_, v)| value::encode(v)).collect();
    let raw = params
        .iter()
        .zip(&values)
        .map(|((name, _), enc)| RawParam {
            name: RawStr::borrow(name),
            value: *enc.raw(),
        })
        .collect();
    EncodedParams { _values: values, raw }
}

/// Runs an operator once: encodes `inputs` (one per input port of its
/// schema, in order) and `params` (every parameter, defaults filled in),
/// and calls `run` with a [`RawCall`] whose host services are `services`.
/// Returns the operator's status; what it produced, and its error message,
/// are whatever `services` recorded.
///
/// # Safety
/// `run` and `user` must come from one operator descriptor of a plugin
/// that is still loaded, and every [`CallInput::Image`] must describe a
/// live buffer of its stated shape that nothing writes until this returns.
pub unsafe fn call(
    run: RunFn,
    user: *const c_void,
    inputs: &[CallInput<'_>],
    params: &[(String, Value)],
    max_pixels: u64,
    services: &dyn Services,
) -> Status {
    let params = encode_params(params);
    let values: Vec<Option<Encoded<'_>>> = inputs
        .iter()
        .map(|input| match input {
            CallInput::Value(v) => Some(value::encode(v)),
            _ => None,
        })
        .collect();
    let raw_inputs: Vec<RawValue> = inputs
        .iter()
        .zip(&values)
        .map(|(input, enc)| match (input, enc) {
            (CallInput::Image(image), _) => {
                let mut v = RawValue::none();
                v.kind = abi::value_kind::IMAGE;
                v.image = *image;
                v
            }
            (_, Some(enc)) => *enc.raw(),
            _ => RawValue::none(),
        })
        .collect();
    // What `ctx` points to: the fat pointer, on this stack frame, for the
    // whole call.
    let services: &dyn Services = services;
    let call = RawCall {
        struct_size: abi::CALL_SIZE,
        n_inputs: raw_inputs.len() as u32,
        n_params: params.raw.len() as u32,
        reserved0: 0,
        inputs: raw_inputs.as_ptr(),
        params: params.raw.as_ptr(),
        max_pixels,
        host: &HOST_API,
        ctx: &services as *const &dyn Services as *mut c_void,
        reserved: [0; 4],
    };
    // SAFETY: `run` and `user` are a live operator's (the caller's
    // guarantee); `call`, the arrays and value trees it points to, and the
    // `&dyn Services` behind `ctx` live until `run` returns; input images
    // are live and unwritten (the caller's guarantee); the services only
    // ever read `ctx` as a shared reference.
    unsafe { run(user, &call) }
}

/// Asks an operator whether it accepts `params` (every parameter of its
/// schema, each already checked against its declaration) with the input
/// ports marked in `connected` (one per port, in order) connected. When it
/// refuses without saying why, the message names `op`.
///
/// # Safety
/// `check` and `user` must come from one operator descriptor of a plugin
/// that is still loaded.
pub unsafe fn check(
    check: CheckFn,
    user: *const c_void,
    op: &str,
    params: &[(String, Value)],
    connected: &[bool],
) -> Result<(), Refusal> {
    let params = encode_params(params);
    let flags: Vec<u8> = connected.iter().map(|&c| u8::from(c)).collect();
    let report: Mutex<Option<(String, String)>> = Mutex::new(None);
    let raw = RawCheck {
        struct_size: abi::CHECK_SIZE,
        n_params: params.raw.len() as u32,
        n_inputs: flags.len() as u32,
        reserved0: 0,
        params: params.raw.as_ptr(),
        connected: flags.as_ptr(),
        ctx: &report as *const Mutex<Option<(String, String)>> as *mut c_void,
        report: report_refusal,
        reserved: [0; 4],
    };
    // SAFETY: `check` and `user` are a live operator's (the caller's
    // guarantee); `raw` and everything it points to live until the call
    // returns, and `report_refusal` reads `ctx` as the `Mutex` it is.
    let code = unsafe { check(user, &raw) };
    if code == status::OK {
        return Ok(());
    }
    let reported = report.into_inner().unwrap_or_else(|e| e.into_inner());
    let (param, message) =
        reported.unwrap_or_else(|| (String::new(), format!("`{op}` refused its parameters")));
    Err(Refusal {
        param,
        message,
        panicked: code == status::PANIC,
    })
}

/// The `report` of every [`RawCheck`]: `ctx` is the slot of [`check`]; the
/// last report wins.
unsafe extern "C" fn report_refusal(ctx: *mut c_void, param: RawStr, message: RawStr) {
    if ctx.is_null() {
        return;
    }
    // SAFETY: `ctx` is the `Mutex` of `check`, alive for the call, and the
    // plugin passes strings valid for it.
    let (slot, param, message) = unsafe {
        (
            &*(ctx as *const Mutex<Option<(String, String)>>),
            param.to_string_lossy(),
            message.to_string_lossy(),
        )
    };
    *slot.lock().unwrap_or_else(|e| e.into_inner()) = Some((param, message));
}

/// The services behind a call's `ctx`.
///
/// # Safety
/// `ctx` must be the `ctx` of a [`RawCall`] built by [`call`] that is still
/// running (or null).
unsafe fn services<'a>(ctx: *mut c_void) -> Option<&'a dyn Services> {
    if ctx.is_null() {
        return None;
    }
    // SAFETY: the caller's guarantee: `ctx` points to the `&dyn Services`
    // on the stack of `call`, alive while the call runs.
    Some(unsafe { *(ctx as *const &'a dyn Services) })
}

unsafe extern "C" fn host_set_error(ctx: *mut c_void, message: RawStr) {
    // SAFETY: the plugin passes the `ctx` of its call.
    let Some(services) = (unsafe { services(ctx) }) else {
        return;
    };
    // SAFETY: the plugin passes a string valid for the call.
    let message = unsafe { message.to_string_lossy() };
    let _ = catch_unwind(AssertUnwindSafe(|| services.set_error(message)));
}

unsafe extern "C" fn host_log(ctx: *mut c_void, level: u32, message: RawStr) {
    // SAFETY: the plugin passes the `ctx` of its call.
    let Some(services) = (unsafe { services(ctx) }) else {
        return;
    };
    // SAFETY: the plugin passes a string valid for the call.
    let message = String::from_utf8_lossy(unsafe { message.as_bytes() });
    let _ = catch_unwind(AssertUnwindSafe(|| services.log(level, &message)));
}

/// `alloc_image` (`CLEAR`) and `alloc_image_for_overwrite`.
unsafe extern "C" fn host_alloc_image<const CLEAR: bool>(
    ctx: *mut c_void,
    port: u32,
    format: u32,
    width: u32,
    height: u32,
    out: *mut RawImage,
) -> Status {
    // SAFETY: the plugin passes the `ctx` of its call.
    let Some(services) = (unsafe { services(ctx) }) else {
        return status::INTERNAL;
    };
    if out.is_null() {
        return status::INTERNAL;
    }
    match catch_unwind(AssertUnwindSafe(|| {
        services.alloc_image(port, format, width, height, CLEAR)
    })) {
        Ok(Ok(image)) => {
            // SAFETY: checked non-null; the plugin passes a writable
            // descriptor.
            unsafe { out.write(image) };
            status::OK
        }
        Ok(Err(status::OK)) | Err(_) => status::INTERNAL,
        Ok(Err(code)) => code,
    }
}

unsafe extern "C" fn host_set_output(ctx: *mut c_void, port: u32, raw: *const RawValue) -> Status {
    // SAFETY: the plugin passes the `ctx` of its call.
    let Some(services) = (unsafe { services(ctx) }) else {
        return status::INTERNAL;
    };
    let value = if raw.is_null() {
        OutputValue::Missing
    } else {
        // SAFETY: checked non-null; the plugin passes a tree valid for the
        // call.
        match unsafe { value::decode(&*raw) } {
            Ok(v) => OutputValue::Value(v),
            Err(e) => OutputValue::Invalid(e),
        }
    };
    catch_unwind(AssertUnwindSafe(|| services.set_output(port, value))).unwrap_or(status::INTERNAL)
}

/// The plugin's task and its data, shared by the chunks of one
/// `parallel_for`.
struct Task {
    task: TaskFn,
    user: *const c_void,
}

// SAFETY: the plugin promises (through the SDK's `Sync` bound on the
// closure behind `user`) that its task may run on several threads at once.
unsafe impl Sync for Task {}

unsafe extern "C" fn host_parallel_for(
    ctx: *mut c_void,
    n: usize,
    grain: usize,
    task: TaskFn,
    user: *const c_void,
) -> Status {
    // SAFETY: the plugin passes the `ctx` of its call.
    let Some(services) = (unsafe { services(ctx) }) else {
        return status::INTERNAL;
    };
    // Chunks of exactly `grain` items (the last may be shorter), whatever
    // the host: results never depend on the thread count.
    let grain = grain.max(1);
    let chunks = n.div_ceil(grain);
    let task = &Task { task, user };
    let chunk = move |c: usize| {
        let begin = c * grain;
        let end = begin.saturating_add(grain).min(n);
        // SAFETY: the plugin's task and its data, valid until
        // `parallel_for` returns, which is after every chunk has run.
        unsafe { (task.task)(task.user, begin, end) }
    };
    match catch_unwind(AssertUnwindSafe(|| services.parallel_for(chunks, &chunk))) {
        Ok(()) => status::OK,
        Err(_) => status::INTERNAL,
    }
}

unsafe extern "C" fn host_write_file(ctx: *mut c_void, path: RawStr, data: *const u8, len: usize) -> Status {
    // SAFETY: the plugin passes the `ctx` of its call.
    let Some(services) = (unsafe { services(ctx) }) else {
        return status::INTERNAL;
    };
    // SAFETY: the plugin passes a path valid for the call.
    let path = unsafe { path.to_string_lossy() };
    let bytes = if len == 0 {
        &[][..]
    } else if data.is_null() {
        return status::INTERNAL;
    } else {
        // SAFETY: the plugin passes `len` readable bytes, valid for the call.
        unsafe { std::slice::from_raw_parts(data, len) }
    };
    catch_unwind(AssertUnwindSafe(|| services.write_file(&path, bytes))).unwrap_or(status::INTERNAL)
}

unsafe extern "C" fn host_is_cancelled(ctx: *mut c_void) -> u32 {
    // SAFETY: the plugin passes the `ctx` of its call.
    let Some(services) = (unsafe { services(ctx) }) else {
        return 0;
    };
    catch_unwind(AssertUnwindSafe(|| u32::from(services.is_cancelled()))).unwrap_or(0)
}

/// The one service table: every call's `ctx` says which [`Services`] it
/// reaches.
static HOST_API: abi::HostApi = abi::HostApi {
    struct_size: abi::HOST_API_SIZE,
    abi_major: abi::ABI_MAJOR,
    abi_minor: abi::ABI_MINOR,
    reserved0: 0,
    set_error: host_set_error,
    log: host_log,
    alloc_image: host_alloc_image::<true>,
    set_output: host_set_output,
    parallel_for: host_parallel_for,
    write_file: host_write_file,
    is_cancelled: host_is_cancelled,
    alloc_image_for_overwrite: Some(host_alloc_image::<false>),
    reserved: [0; 7],
};

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicU32, Ordering};

    /// A host that records what it is asked, runs chunks on threads of
    /// their own (last chunk first), and panics in every service when
    /// `panicky`.
    #[derive(Default)]
    struct Recorder {
        panicky: bool,
        logs: Mutex<Vec<String>>,
        outputs: Mutex<Vec<(u32, OutputValue)>>,
        errors: Mutex<Vec<String>>,
    }

    // SAFETY: `alloc_image` never returns an image.
    unsafe impl Services for Recorder {
        fn alloc_image(&self, _: u32, _: u32, _: u32, _: u32, clear: bool) -> Result<RawImage, Status> {
            assert!(!self.panicky, "alloc_image");
            Err(if clear { status::LIMIT } else { status::OK })
        }
        fn set_output(&self, port: u32, value: OutputValue) -> Status {
            assert!(!self.panicky, "set_output");
            self.outputs.lock().unwrap().push((port, value));
            status::OK
        }
        fn set_error(&self, message: String) {
            assert!(!self.panicky, "set_error");
            self.errors.lock().unwrap().push(message);
        }
        fn log(&self, _: u32, message: &str) {
            assert!(!self.panicky, "log");
            self.logs.lock().unwrap().push(message.to_string());
        }
        fn parallel_for(&self, chunks: usize, task: &(dyn Fn(usize) + Sync)) {
            assert!(!self.panicky, "parallel_for");
            std::thread::scope(|s| {
                for c in (0..chunks).rev() {
                    s.spawn(move || task(c));
                }
            });
        }
        fn write_file(&self, _: &str, _: &[u8]) -> Status {
            assert!(!self.panicky, "write_file");
            status::OK
        }
        fn is_cancelled(&self) -> bool {
            assert!(!self.panicky, "is_cancelled");
            true
        }
    }

    /// What `raw_run` saw, through its `user` pointer.
    #[derive(Default)]
    struct Seen {
        statuses: Mutex<Vec<Status>>,
        chunks: Mutex<Vec<(usize, usize)>>,
        cancelled: AtomicU32,
        inputs: Mutex<Vec<u32>>,
    }

    struct Task<'a> {
        seen: &'a Seen,
        host: &'a abi::HostApi,
        ctx: usize,
    }

    unsafe extern "C" fn task(user: *const c_void, begin: usize, end: usize) {
        // SAFETY: `user` is the `Task` of `raw_run`, alive during `parallel_for`.
        let task = unsafe { &*(user as *const Task<'_>) };
        let ctx = task.ctx as *mut c_void;
        // SAFETY: host functions of the call, called from parallel tasks, as
        // the ABI allows for these two.
        unsafe {
            (task.host.log)(ctx, 2, RawStr::borrow("chunk"));
            task.seen
                .cancelled
                .fetch_add((task.host.is_cancelled)(ctx), Ordering::Relaxed);
        }
        task.seen.chunks.lock().unwrap().push((begin, end));
    }

    /// An operator written against the raw ABI, calling every service.
    unsafe extern "C" fn raw_run(user: *const c_void, call: *const RawCall) -> Status {
        // SAFETY: `user` is the test's `Seen`, `call` the host's call.
        let (seen, call) = unsafe { (&*(user as *const Seen), &*call) };
        // SAFETY: `inputs` holds `n_inputs` values.
        let inputs = unsafe { std::slice::from_raw_parts(call.inputs, call.n_inputs as usize) };
        *seen.inputs.lock().unwrap() = inputs.iter().map(|v| v.kind).collect();
        // SAFETY: the host's table, alive for the call.
        let host = unsafe { &*call.host };
        let mut statuses = Vec::new();
        let t = Task {
            seen,
            host,
            ctx: call.ctx as usize,
        };
        let value = Value::List(vec![Value::Int(7)]);
        let enc = value::encode(&value);
        let mut image = RawImage::empty();
        let overwrite = host.alloc_image_for_overwrite.expect("a 1.1 host");
        // SAFETY: host functions of the call, with arguments valid for it.
        unsafe {
            let t = &t as *const Task<'_> as *const c_void;
            statuses.push((host.parallel_for)(call.ctx, 10, 3, task, t));
            statuses.push((host.set_output)(call.ctx, 1, enc.raw()));
            statuses.push((host.set_output)(call.ctx, 2, std::ptr::null()));
            statuses.push((host.alloc_image)(call.ctx, 0, 1, 2, 2, &mut image));
            statuses.push(overwrite(call.ctx, 0, 1, 2, 2, &mut image));
            statuses.push((host.alloc_image)(call.ctx, 0, 1, 2, 2, std::ptr::null_mut()));
            statuses.push((host.write_file)(
                call.ctx,
                RawStr::borrow("f"),
                std::ptr::null(),
                0,
            ));
            statuses.push((host.write_file)(
                call.ctx,
                RawStr::borrow("f"),
                std::ptr::null(),
                3,
            ));
            (host.set_error)(call.ctx, RawStr::borrow("done"));
        }
        *seen.statuses.lock().unwrap() = statuses;
        status::INVALID_INPUT
    }

    fn run_raw(services: &Recorder) -> (Status, Seen) {
        let seen = Seen::default();
        let value = Value::Float(2.5);
        let inputs = [
            CallInput::None,
            CallInput::Value(Cow::Borrowed(&value)),
            CallInput::Image(RawImage::empty()),
        ];
        let params = [("sigma".to_string(), Value::Float(1.0))];
        // SAFETY: `raw_run` reads `user` as the `Seen` it is; the one image
        // input has no pixels.
        let code = unsafe {
            call(
                raw_run,
                &seen as *const Seen as *const c_void,
                &inputs,
                &params,
                100,
                services,
            )
        };
        (code, seen)
    }

    #[test]
    fn every_service_reaches_the_host_and_chunks_are_the_plugins() {
        let services = Recorder::default();
        let (code, seen) = run_raw(&services);
        assert_eq!(code, status::INVALID_INPUT);
        assert_eq!(
            *seen.inputs.lock().unwrap(),
            [
                abi::value_kind::NONE,
                abi::value_kind::FLOAT,
                abi::value_kind::IMAGE
            ]
        );
        let mut chunks = seen.chunks.into_inner().unwrap();
        chunks.sort();
        assert_eq!(chunks, [(0, 3), (3, 6), (6, 9), (9, 10)]);
        assert_eq!(seen.cancelled.load(Ordering::Relaxed), 4);
        assert_eq!(services.logs.lock().unwrap().len(), 4);
        assert_eq!(
            *seen.statuses.lock().unwrap(),
            [
                status::OK,
                status::OK,
                status::OK,
                status::LIMIT,
                // A host that "refuses" with OK, and a null descriptor.
                status::INTERNAL,
                status::INTERNAL,
                status::OK,
                status::INTERNAL,
            ]
        );
        assert_eq!(
            *services.outputs.lock().unwrap(),
            [
                (1, OutputValue::Value(Value::List(vec![Value::Int(7)]))),
                (2, OutputValue::Missing),
            ]
        );
        assert_eq!(*services.errors.lock().unwrap(), ["done"]);
    }

    #[test]
    fn a_panicking_service_fails_without_unwinding_into_the_plugin() {
        let services = Recorder {
            panicky: true,
            ..Default::default()
        };
        let (code, seen) = run_raw(&services);
        assert_eq!(code, status::INVALID_INPUT);
        assert_eq!(seen.cancelled.load(Ordering::Relaxed), 0);
        assert_eq!(*seen.statuses.lock().unwrap(), [status::INTERNAL; 8]);
    }

    unsafe extern "C" fn refuse_silently(_: *const c_void, _: *const RawCheck) -> Status {
        status::INVALID_PARAM
    }

    unsafe extern "C" fn refuse_in_a_panic(_: *const c_void, check: *const RawCheck) -> Status {
        // SAFETY: the host's check, valid for the call.
        let check = unsafe { &*check };
        // SAFETY: as above; `connected` holds `n_inputs` flags.
        let connected = unsafe { std::slice::from_raw_parts(check.connected, check.n_inputs as usize) };
        let message = format!("{} params, connected {connected:?}", check.n_params);
        // SAFETY: the host's callback, with strings valid for the call.
        unsafe { (check.report)(check.ctx, RawStr::borrow("sigma"), RawStr::borrow(&message)) };
        status::PANIC
    }

    #[test]
    fn checks_report_why_or_name_the_operator() {
        let params = [("sigma".to_string(), Value::Float(1.0))];
        // SAFETY: the check functions ignore `user`.
        let silent = unsafe { check(refuse_silently, std::ptr::null(), "blur", &params, &[true]) };
        assert_eq!(
            silent,
            Err(Refusal {
                param: String::new(),
                message: "`blur` refused its parameters".into(),
                panicked: false,
            })
        );
        // SAFETY: as above.
        let loud = unsafe {
            check(
                refuse_in_a_panic,
                std::ptr::null(),
                "blur",
                &params,
                &[true, false],
            )
        };
        assert_eq!(
            loud,
            Err(Refusal {
                param: "sigma".into(),
                message: "1 params, connected [1, 0]".into(),
                panicked: true,
            })
        );
    }
}
