//! What [`export_plugin!`](crate::export_plugin) emits: the plugin header
//! and operator descriptors a library hands the host, and the trampolines
//! through which the host (and the in-process test harness) call an
//! operator.
//!
//! Everything unsafe about the ABI on the plugin's side is here: the
//! trampolines check each call, catch panics (a panic must never unwind
//! into the host, which would abort the process) and turn results into
//! status codes.

use crate::abi::{self, status, RawCall, RawCheck, RawParam, RawStr, Status};
use crate::operator::{DynOperator, RunContext};
use crate::params::ParamError;
use crate::schema::OpSchema;
use crate::value::{self, Value};
use crate::{ErrorKind, OpError};
use std::ffi::c_void;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// The text of a panic payload.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "panic with a non-string payload".to_string()
    }
}

/// Reads the parameters of a call or a check.
///
/// # Safety
/// `raw` must hold `n` valid parameters (or `n` be 0).
pub(crate) unsafe fn decode_params(raw: *const RawParam, n: u32) -> Result<Vec<(String, Value)>, String> {
    let raw: &[RawParam] = if n == 0 || raw.is_null() {
        &[]
    } else {
        // SAFETY: the caller guarantees `raw` holds `n` entries.
        unsafe { std::slice::from_raw_parts(raw, n as usize) }
    };
    raw.iter()
        .map(|p| {
            // SAFETY: names and values are valid for the call.
            let name = unsafe { p.name.to_string_lossy() };
            // SAFETY: as above.
            let value = unsafe { value::decode(&p.value) }.map_err(|e| format!("parameter `{name}`: {e}"))?;
            Ok((name, value))
        })
        .collect()
}

/// What a descriptor's `user` pointer points to: an operator and its
/// schema. The trampolines are generic over it so that the in-process test
/// harness calls an operator through exactly the code the host calls.
pub(crate) trait Target {
    fn op(&self) -> &dyn DynOperator;
    fn schema(&self) -> &OpSchema;
}

/// One exported operator with the data its descriptor points into.
struct ExportedOp {
    op: Box<dyn DynOperator>,
    schema: OpSchema,
    name: String,
    schema_json: String,
}

impl Target for ExportedOp {
    fn op(&self) -> &dyn DynOperator {
        &*self.op
    }
    fn schema(&self) -> &OpSchema {
        &self.schema
    }
}

/// The data behind a plugin's [`abi::PluginHeader`]; built once by
/// [`export_plugin!`](crate::export_plugin) and never moved or freed.
#[doc(hidden)]
pub struct ExportedPlugin {
    _name: String,
    _version: String,
    // Descriptors point into this vector's buffer, which is never resized.
    ops: Vec<ExportedOp>,
    descriptors: Vec<abi::OpDescriptor>,
    header: Box<abi::PluginHeader>,
}

impl std::fmt::Debug for ExportedPlugin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ExportedPlugin")
            .field(
                "ops",
                &self.ops.iter().map(|o| o.name.as_str()).collect::<Vec<_>>(),
            )
            .finish()
    }
}

// SAFETY: immutable after construction; the raw pointers inside point into
// boxes owned by the same value, and operators are `Send + Sync`.
unsafe impl Sync for ExportedPlugin {}
// SAFETY: as above.
unsafe impl Send for ExportedPlugin {}

impl ExportedPlugin {
    /// Builds the header for a list of operators.
    pub fn new(name: &str, version: &str, ops: Vec<Box<dyn DynOperator>>) -> Self {
        let ops: Vec<ExportedOp> = ops
            .into_iter()
            .map(|op| {
                let schema = op.full_schema();
                ExportedOp {
                    name: schema.name.clone(),
                    schema_json: schema.to_json(),
                    schema,
                    op,
                }
            })
            .collect();
        let descriptors: Vec<abi::OpDescriptor> = ops
            .iter()
            .map(|e| abi::OpDescriptor {
                name: RawStr::borrow(&e.name),
                schema_json: RawStr::borrow(&e.schema_json),
                user: e as *const ExportedOp as *const c_void,
                run: run_trampoline::<ExportedOp>,
                check: Some(check_trampoline::<ExportedOp>),
                reserved: [0; 3],
            })
            .collect();
        let name = name.to_string();
        let version = version.to_string();
        let header = Box::new(abi::PluginHeader {
            magic: abi::MAGIC,
            abi_major: abi::ABI_MAJOR,
            abi_minor: abi::ABI_MINOR,
            header_size: abi::HEADER_SIZE,
            op_descriptor_size: abi::OP_DESCRIPTOR_SIZE,
            call_size: abi::CALL_SIZE,
            host_api_size: abi::HOST_API_SIZE,
            plugin_name: RawStr::borrow(&name),
            plugin_version: RawStr::borrow(&version),
            sdk_version: RawStr::borrow(env!("CARGO_PKG_VERSION")),
            op_count: descriptors.len(),
            ops: descriptors.as_ptr(),
            reserved: [0; 8],
        });
        ExportedPlugin {
            _name: name,
            _version: version,
            ops,
            descriptors,
            header,
        }
    }

    /// The header the entry symbol returns.
    pub fn header(&self) -> *const abi::PluginHeader {
        debug_assert_eq!(self.descriptors.len(), self.ops.len());
        &*self.header
    }
}

/// Entry body shared by every plugin: builds the plugin once, catching a
/// panic in schema construction (reported to the host as a null header).
#[doc(hidden)]
pub fn entry(
    cell: &'static std::sync::OnceLock<ExportedPlugin>,
    build: fn() -> ExportedPlugin,
) -> *const abi::PluginHeader {
    match catch_unwind(AssertUnwindSafe(|| cell.get_or_init(build).header())) {
        Ok(h) => h,
        Err(_) => std::ptr::null(),
    }
}

/// The `run` function of every exported operator.
///
/// # Safety
/// `user` must point to a live `T` and `call` be a valid call from the host.
pub(crate) unsafe extern "C" fn run_trampoline<T: Target>(
    user: *const c_void,
    call: *const RawCall,
) -> Status {
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        if user.is_null() || call.is_null() {
            return Err(OpError::internal("null call"));
        }
        // SAFETY: `user` is the `T` this descriptor was built from, alive
        // for as long as the descriptor.
        let target = unsafe { &*(user as *const T) };
        // SAFETY: the host passes a valid call for the duration of `run`.
        let ctx = unsafe { RunContext::from_raw(&*call, target.schema()) }?;
        target.op().run_erased(&ctx)
    }));
    let error = match outcome {
        Ok(Ok(())) => return status::OK,
        Ok(Err(e)) => e,
        Err(payload) => OpError::new(ErrorKind::Panic, panic_message(&*payload)),
    };
    if !call.is_null() {
        // SAFETY: checked non-null; host pointers are valid for the call.
        let call = unsafe { &*call };
        if !call.host.is_null() {
            // SAFETY: as above.
            let host = unsafe { &*call.host };
            let message = error.message.clone();
            // Reporting must not unwind either.
            let _ = catch_unwind(AssertUnwindSafe(|| {
                // SAFETY: host function for this call; the string outlives it.
                unsafe { (host.set_error)(call.ctx, RawStr::borrow(&message)) }
            }));
        }
    }
    error.kind.status()
}

/// The `check` function of every exported operator (ABI 1.2): decodes the
/// parameters exactly as `run` does, and runs the [`Params::check`] rules.
///
/// # Safety
/// `user` must point to a live `T` and `check` be a valid check from the host.
pub(crate) unsafe extern "C" fn check_trampoline<T: Target>(
    user: *const c_void,
    check: *const RawCheck,
) -> Status {
    if user.is_null() || check.is_null() {
        return status::INTERNAL;
    }
    // SAFETY: the host passes a valid check for the duration of the call.
    let check = unsafe { &*check };
    if (check.struct_size as usize) < std::mem::size_of::<RawCheck>() {
        return status::INTERNAL;
    }
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: `user` is the `T` this descriptor was built from.
        let target = unsafe { &*(user as *const T) };
        // SAFETY: the host passes `n_params` valid parameters.
        let values =
            unsafe { decode_params(check.params, check.n_params) }.map_err(|e| ParamError::invalid("", e))?;
        let connected: Vec<bool> = (0..target.schema().inputs.len())
            .map(|i| {
                // SAFETY: `connected` holds `n_inputs` flags; `i` is bounded by both.
                i < check.n_inputs as usize && unsafe { *check.connected.add(i) } != 0
            })
            .collect();
        target.op().check_erased(target.schema(), &values, &connected)
    }));
    let (code, param, message) = match outcome {
        Ok(Ok(())) => return status::OK,
        Ok(Err(e)) => (status::INVALID_PARAM, e.param.clone(), e.to_string()),
        Err(payload) => (status::PANIC, String::new(), panic_message(&*payload)),
    };
    // Reporting must not unwind either.
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: host function for this call; the strings outlive it.
        unsafe { (check.report)(check.ctx, RawStr::borrow(&param), RawStr::borrow(&message)) }
    }));
    code
}

/// Exports a plugin's operators through the one entry symbol.
///
/// ```ignore
/// mmpipe_plugin_api::export_plugin! {
///     name: "my-plugin",
///     version: env!("CARGO_PKG_VERSION"),
///     operators: [Brighten],
/// }
/// ```
///
/// Besides the unmangled `mmpipe_plugin_entry` the host looks up in a
/// shared library, the macro defines `mmpipe_linked_entry`, the same entry
/// under an ordinary (mangled, so per-crate) Rust name: a program that links
/// several plugin crates as Rust libraries (a fuzzer, an embedding
/// application) registers each through its own `mmpipe_linked_entry`. The
/// unmangled symbols of statically linked plugins would collide, so a plugin
/// crate that wants to be linkable declares a cargo feature (that such
/// programs turn on) and names it, to leave the symbol out under it:
///
/// ```ignore
/// mmpipe_plugin_api::export_plugin! {
///     name: "my-plugin",
///     version: env!("CARGO_PKG_VERSION"),
///     operators: [Brighten],
///     unmangled_entry_unless: "linked",
/// }
/// ```
#[macro_export]
macro_rules! export_plugin {
    (name: $name:expr, version: $version:expr, operators: [$($op:expr),* $(,)?] $(,)?) => {
        $crate::export_plugin!(@linked $name, $version, [$($op),*]);

        /// The plugin entry point (see `mmpipe_plugin_api::abi`).
        #[unsafe(no_mangle)]
        pub extern "C" fn mmpipe_plugin_entry() -> *const $crate::abi::PluginHeader {
            mmpipe_linked_entry()
        }
    };
    (
        name: $name:expr,
        version: $version:expr,
        operators: [$($op:expr),* $(,)?],
        unmangled_entry_unless: $feature:literal $(,)?
    ) => {
        $crate::export_plugin!(@linked $name, $version, [$($op),*]);

        /// The plugin entry point (see `mmpipe_plugin_api::abi`).
        #[cfg(not(feature = $feature))]
        #[unsafe(no_mangle)]
        pub extern "C" fn mmpipe_plugin_entry() -> *const $crate::abi::PluginHeader {
            mmpipe_linked_entry()
        }
    };
    (@linked $name:expr, $version:expr, [$($op:expr),*]) => {
        /// This plugin's entry point under a crate-local name (see
        /// `mmpipe_plugin_api::export_plugin!`).
        pub extern "C" fn mmpipe_linked_entry() -> *const $crate::abi::PluginHeader {
            static PLUGIN: ::std::sync::OnceLock<$crate::operator::ExportedPlugin> = ::std::sync::OnceLock::new();
            fn build() -> $crate::operator::ExportedPlugin {
                $crate::operator::ExportedPlugin::new(
                    $name,
                    $version,
                    ::std::vec![$(::std::boxed::Box::new($op) as ::std::boxed::Box<dyn $crate::operator::DynOperator>),*],
                )
            }
            $crate::operator::entry(&PLUGIN, build)
        }
    };
}
