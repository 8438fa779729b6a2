//! The plugin author's side: a safe [`Operator`] trait, the [`RunContext`]
//! an operator works through, and the machinery behind
//! [`export_plugin!`](crate::export_plugin).
//!
//! Everything unsafe about the ABI is confined to this module's trampolines:
//! they check the call, catch panics (a panic must never unwind into the
//! host, which would abort the process) and turn results into status codes.

use crate::abi::{self, status, RawCall, RawImage, RawStr, RawValue, Status};
use crate::image::{AnyImage, ImageMut, ImageView, Pixel};
use crate::params::{self, ParamError, Params};
use crate::schema::{OpSchema, PixelFormat};
use crate::value::{self, Value};
use std::ffi::c_void;
use std::ops::Range;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Mutex;

pub use crate::error::{ErrorKind, OpError};
pub use crate::export::panic_message;
pub(crate) use crate::export::{check_trampoline, decode_params, run_trampoline, Target};
#[doc(hidden)]
pub use crate::export::{entry, ExportedPlugin};

/// An image operator.
///
/// Implementations are stateless values (configuration comes in through the
/// parameters of each call), shared by every thread of the host.
pub trait Operator: Send + Sync + 'static {
    /// The parameters, declared once with [`params!`](crate::params!) (or
    /// `()` for none): they make the schema's parameter list, are checked by
    /// the host before anything runs, and arrive decoded in [`Operator::run`].
    type Params: Params;

    /// Name, documentation and ports. The parameters are added from
    /// [`Operator::Params`]; [`schema_of`] gives the whole schema. Called
    /// once when the plugin is loaded.
    fn schema(&self) -> OpSchema;

    /// Runs the operator once on whole images, with parameters that passed
    /// every rule of their declaration.
    fn run(&self, ctx: &RunContext<'_>, params: &Self::Params) -> Result<(), OpError>;
}

/// The whole schema of an operator: [`Operator::schema`] with the parameters
/// of [`Operator::Params`]. Panics when `schema()` declares parameters
/// itself (they belong in `Params`, where they are declared once).
pub fn schema_of<O: Operator>(op: &O) -> OpSchema {
    let mut schema = op.schema();
    assert!(
        schema.params.is_empty(),
        "operator `{}` lists parameters in schema(): declare them in its Params type instead",
        schema.name
    );
    schema.params = O::Params::specs();
    schema
}

/// An operator with its parameter type erased, as [`export_plugin!`]
/// (crate::export_plugin) stores it. Implemented for every [`Operator`].
#[doc(hidden)]
pub trait DynOperator: Send + Sync + 'static {
    /// [`schema_of`].
    fn full_schema(&self) -> OpSchema;
    /// Decodes the parameters of `ctx` and runs.
    fn run_erased(&self, ctx: &RunContext<'_>) -> Result<(), OpError>;
    /// Decodes and checks parameters without running.
    fn check_erased(
        &self,
        schema: &OpSchema,
        values: &[(String, Value)],
        connected: &[bool],
    ) -> Result<(), ParamError>;
}

impl<O: Operator> DynOperator for O {
    fn full_schema(&self) -> OpSchema {
        schema_of(self)
    }

    fn run_erased(&self, ctx: &RunContext<'_>) -> Result<(), OpError> {
        let params = params::decode::<O::Params>(ctx.schema, &ctx.params, &ctx.connected)?;
        self.run(ctx, &params)
    }

    fn check_erased(
        &self,
        schema: &OpSchema,
        values: &[(String, Value)],
        connected: &[bool],
    ) -> Result<(), ParamError> {
        params::decode::<O::Params>(schema, values, connected).map(drop)
    }
}

/// What an operator sees of one call: its inputs, parameters, and the host's
/// services (output allocation, thread pool, atomic file writes).
pub struct RunContext<'a> {
    call: &'a RawCall,
    host: &'a abi::HostApi,
    schema: &'a OpSchema,
    params: Vec<(String, Value)>,
    connected: Vec<bool>,
}

impl std::fmt::Debug for RunContext<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunContext")
            .field("op", &self.schema.name)
            .field("params", &self.params)
            .finish()
    }
}

impl<'a> RunContext<'a> {
    /// Wraps a raw call.
    ///
    /// # Safety
    /// `call` must be a valid call from the host: its pointers valid for `'a`
    /// and its input and parameter arrays of the stated lengths.
    pub unsafe fn from_raw(call: &'a RawCall, schema: &'a OpSchema) -> Result<Self, OpError> {
        if (call.struct_size as usize) < std::mem::size_of::<RawCall>() {
            return Err(OpError::internal(format!(
                "host passed a {}-byte call, this plugin needs {}",
                call.struct_size,
                std::mem::size_of::<RawCall>()
            )));
        }
        if call.host.is_null() {
            return Err(OpError::internal("host passed no service table"));
        }
        // SAFETY: checked non-null; the host keeps it alive during the call.
        let host = unsafe { &*call.host };
        if (host.struct_size as usize) < std::mem::size_of::<abi::HostApi>() {
            return Err(OpError::internal("host service table is older than this plugin"));
        }
        if call.n_inputs as usize != schema.inputs.len() {
            return Err(OpError::internal(format!(
                "host passed {} inputs, the schema declares {}",
                call.n_inputs,
                schema.inputs.len()
            )));
        }
        // SAFETY: the caller guarantees `params` holds `n_params` entries.
        let params = unsafe { decode_params(call.params, call.n_params) }.map_err(OpError::internal)?;
        let connected = (0..schema.inputs.len())
            // SAFETY: `inputs` holds `n_inputs` values (checked above).
            .map(|i| unsafe { (*call.inputs.add(i)).kind } != abi::value_kind::NONE)
            .collect();
        Ok(RunContext {
            call,
            host,
            schema,
            params,
            connected,
        })
    }

    /// The operator's schema.
    pub fn schema(&self) -> &OpSchema {
        self.schema
    }

    /// The raw value of parameter `name`, as the host passed it (every
    /// parameter of the schema, defaults filled in).
    ///
    /// An escape hatch: operators receive their parameters decoded, as the
    /// struct of [`Operator::Params`]; this is for code that must see the
    /// values as they crossed the ABI.
    pub fn param(&self, name: &str) -> Result<&Value, OpError> {
        self.params
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v)
            .ok_or_else(|| OpError::invalid_param(format!("parameter `{name}` was not passed")))
    }

    fn raw_input(&self, port: &str) -> Result<&'a RawValue, OpError> {
        let index = self
            .schema
            .input_index(port)
            .ok_or_else(|| OpError::internal(format!("no input port `{port}` in the schema")))?;
        // SAFETY: `inputs` holds `n_inputs` values (checked against the schema
        // in `from_raw`), valid for the call.
        Ok(unsafe { &*self.call.inputs.add(index) })
    }

    /// Whether an (optional) input port is connected.
    pub fn has_input(&self, port: &str) -> bool {
        self.schema.input_index(port).is_some_and(|i| self.connected[i])
    }

    /// An image input.
    pub fn image(&self, port: &str) -> Result<AnyImage<'a>, OpError> {
        let raw = self.raw_input(port)?;
        if raw.kind != abi::value_kind::IMAGE {
            return Err(OpError::invalid_input(format!(
                "input `{port}` is not connected to an image"
            )));
        }
        let img = &raw.image;
        let format = PixelFormat::from_code(img.format).ok_or_else(|| {
            OpError::internal(format!("input `{port}` has unknown format code {}", img.format))
        })?;
        let bpp = format.bytes_per_pixel();
        if img.stride % bpp != 0 || img.stride < img.width as usize * bpp || (img.data as usize) % bpp != 0 {
            return Err(OpError::internal(format!(
                "input `{port}` has a misaligned buffer"
            )));
        }
        // SAFETY: the host passes live, aligned image buffers that stay
        // readable for the call (checked alignment and stride above).
        Ok(unsafe {
            match format {
                PixelFormat::Gray8 => AnyImage::Gray8(ImageView::from_raw(img)),
                PixelFormat::Gray16 => AnyImage::Gray16(ImageView::from_raw(img)),
                PixelFormat::GrayF32 => AnyImage::GrayF32(ImageView::from_raw(img)),
            }
        })
    }

    /// A scalar input.
    pub fn scalar(&self, port: &str) -> Result<f64, OpError> {
        match self.data(port)? {
            Value::Float(f) => Ok(f),
            Value::Int(i) => Ok(i as f64),
            other => Err(OpError::invalid_input(format!(
                "input `{port}` is not a scalar: {other}"
            ))),
        }
    }

    /// A data input (path or table) as a value tree.
    pub fn data(&self, port: &str) -> Result<Value, OpError> {
        let raw = self.raw_input(port)?;
        // SAFETY: the host passes a valid tree for the call.
        unsafe { value::decode(raw) }.map_err(|e| OpError::invalid_input(format!("input `{port}`: {e}")))
    }

    fn output_index(&self, port: &str) -> Result<u32, OpError> {
        self.schema
            .output_index(port)
            .map(|i| i as u32)
            .ok_or_else(|| OpError::internal(format!("no output port `{port}` in the schema")))
    }

    fn check(&self, code: Status, what: &str) -> Result<(), OpError> {
        if code == status::OK {
            Ok(())
        } else {
            Err(OpError::new(
                ErrorKind::from_status(code),
                format!("host refused to {what}"),
            ))
        }
    }

    /// Allocates the image of output port `port`, zero-filled.
    pub fn alloc<T: Pixel>(
        &self,
        port: &str,
        width: usize,
        height: usize,
    ) -> Result<ImageMut<'a, T>, OpError> {
        self.alloc_with(self.host.alloc_image, port, width, height)
    }

    fn alloc_with<T: Pixel>(
        &self,
        alloc: abi::AllocImageFn,
        port: &str,
        width: usize,
        height: usize,
    ) -> Result<ImageMut<'a, T>, OpError> {
        let index = self.output_index(port)?;
        let (w, h) = (u32::try_from(width), u32::try_from(height));
        let (Ok(w), Ok(h)) = (w, h) else {
            return Err(OpError::limit(format!("{width}x{height} is too large")));
        };
        let mut raw = RawImage::empty();
        // SAFETY: `ctx` and the function come from the host for this call.
        let code = unsafe { alloc(self.call.ctx, index, T::FORMAT.code(), w, h, &mut raw) };
        if code != status::OK {
            return Err(OpError::new(
                ErrorKind::from_status(code),
                format!("cannot allocate a {width}x{height} {} output `{port}`", T::FORMAT),
            ));
        }
        let bpp = std::mem::size_of::<T>();
        let fits = raw.width == w
            && raw.height == h
            && raw.format == T::FORMAT.code()
            && raw.stride % bpp == 0
            && raw.stride >= width * bpp
            && (raw.data as usize) % std::mem::align_of::<T>() == 0
            && (!raw.data.is_null() || width == 0 || height == 0);
        if !fits {
            return Err(OpError::internal("host allocated an image of the wrong shape"));
        }
        // SAFETY: the host allocated a fresh buffer of this shape (checked
        // above: `T` is one of the sealed pixel types, whose size is its
        // format's, and the stride holds a row of them) that only this view
        // writes until `run` returns, aligned for `T`.
        Ok(unsafe { ImageMut::from_raw(&raw) })
    }

    /// Allocates the image of output port `port` for an operator that
    /// writes every one of its pixels: the contents are unspecified (zeros,
    /// or the pixels of an image freed earlier), which spares the host
    /// clearing it — a full pass over memory for the fastest kernels. On a
    /// host older than ABI 1.1 this is [`RunContext::alloc`]. The in-process
    /// harness ([`crate::testing`]) fills such buffers with a 0xA5 pattern,
    /// so a test catches a pixel left unwritten.
    pub fn alloc_for_overwrite<T: Pixel>(
        &self,
        port: &str,
        width: usize,
        height: usize,
    ) -> Result<ImageMut<'a, T>, OpError> {
        // The host's table is as long as this build's only when its
        // `struct_size` says so; the word was reserved (zero) before 1.1.
        let offered = (self.host.struct_size as usize)
            >= std::mem::offset_of!(abi::HostApi, alloc_image_for_overwrite) + std::mem::size_of::<usize>();
        match self.host.alloc_image_for_overwrite.filter(|_| offered) {
            Some(alloc) => self.alloc_with(alloc, port, width, height),
            None => self.alloc(port, width, height),
        }
    }

    /// Sets a scalar output.
    pub fn set_scalar(&self, port: &str, v: f64) -> Result<(), OpError> {
        self.set_data(port, &Value::Float(v))
    }

    /// Sets a data output (path or table).
    pub fn set_data(&self, port: &str, v: &Value) -> Result<(), OpError> {
        let index = self.output_index(port)?;
        let enc = value::encode(v);
        // SAFETY: `enc` stays alive during the call; the host copies it.
        let code = unsafe { (self.host.set_output)(self.call.ctx, index, enc.raw()) };
        self.check(code, &format!("set output `{port}`"))
    }

    /// Largest image (in pixels) the operator may create or decode.
    pub fn max_pixels(&self) -> u64 {
        self.call.max_pixels
    }

    /// Whether the host asks the operator to stop early.
    pub fn is_cancelled(&self) -> bool {
        // SAFETY: host function for this call.
        unsafe { (self.host.is_cancelled)(self.call.ctx) != 0 }
    }

    /// Logs a message through the host (level 0 = error .. 4 = trace).
    pub fn log(&self, level: u32, message: &str) {
        // SAFETY: host function for this call; the string outlives the call.
        unsafe { (self.host.log)(self.call.ctx, level, RawStr::borrow(message)) }
    }

    /// Writes a whole file atomically through the host.
    pub fn write_file(&self, path: &str, bytes: &[u8]) -> Result<(), OpError> {
        // SAFETY: host function for this call; both buffers outlive the call.
        let code = unsafe {
            (self.host.write_file)(self.call.ctx, RawStr::borrow(path), bytes.as_ptr(), bytes.len())
        };
        if code == status::OK {
            Ok(())
        } else {
            Err(OpError::new(
                ErrorKind::from_status(code),
                format!("cannot write `{path}`"),
            ))
        }
    }

    /// Runs `f` over `0..n` on the host's thread pool in chunks of `grain`
    /// items. The chunk boundaries depend only on `n` and `grain`, never on the
    /// thread count, so per-chunk partial results combine deterministically.
    pub fn parallel_for<F>(&self, n: usize, grain: usize, f: F) -> Result<(), OpError>
    where
        F: Fn(Range<usize>) + Sync,
    {
        if n == 0 {
            return Ok(());
        }
        struct Job<'f, F> {
            f: &'f F,
            panic: Mutex<Option<String>>,
        }
        unsafe extern "C" fn task<F: Fn(Range<usize>) + Sync>(user: *const c_void, begin: usize, end: usize) {
            // SAFETY: `user` is the `Job` below, alive until `parallel_for` returns.
            let job = unsafe { &*(user as *const Job<'_, F>) };
            if let Err(payload) = catch_unwind(AssertUnwindSafe(|| (job.f)(begin..end))) {
                let mut slot = job.panic.lock().unwrap_or_else(|e| e.into_inner());
                slot.get_or_insert_with(|| panic_message(&*payload));
            }
        }
        let job = Job {
            f: &f,
            panic: Mutex::new(None),
        };
        // SAFETY: host function for this call; `job` outlives it, and `task`
        // only reads it through a shared reference.
        let code = unsafe {
            (self.host.parallel_for)(
                self.call.ctx,
                n,
                grain.max(1),
                task::<F>,
                &job as *const Job<'_, F> as *const c_void,
            )
        };
        if let Some(message) = job.panic.into_inner().unwrap_or_else(|e| e.into_inner()) {
            return Err(OpError::new(ErrorKind::Panic, message));
        }
        self.check(code, "run a parallel loop")
    }
}
