//! The C interface between the host and a plugin library.
//!
//! Everything that crosses a shared-library boundary is defined here, and
//! only here: `#[repr(C)]` structs, plain integers, pointers and
//! `extern "C"` function pointers. No Rust type with an unspecified layout
//! (`String`, `Vec`, trait objects, enums with data) ever crosses, because two
//! builds of the same Rust type are not guaranteed to agree on layout.
//!
//! # Shape of the interface
//!
//! * A plugin library exports one symbol, [`ENTRY_SYMBOL`], of type
//!   [`EntryFn`]. It returns a pointer to a static [`PluginHeader`].
//! * The header starts with fields that never change: [`MAGIC`], the ABI
//!   major and minor version, and the size of every struct as the plugin was
//!   built. The host reads these first and refuses the library, without
//!   touching anything else, when the magic or the major version differ.
//! * Within one major version, structs only grow at their end (into the
//!   `reserved` words first), and readers check `*_size` before reading a
//!   newer field. A plugin built for an older minor keeps working.
//! * Each operator is an [`OpDescriptor`]: a name, a JSON schema (ports and
//!   typed parameters, see `schema.rs`), and one `run` function pointer.
//! * The host owns all image memory and the thread pool: the plugin asks for
//!   output buffers with [`HostApi::alloc_image`] and parallelizes with
//!   [`HostApi::parallel_for`], so one pool serves the whole process and no
//!   buffer is freed by the wrong allocator.
//! * Errors come back as a [`Status`] code plus a message handed to
//!   [`HostApi::set_error`]; strings never need freeing across the boundary.
//!   Plugin-side trampolines catch panics and report them as
//!   [`status::PANIC`] with the panic message.
//!
//! The ABI version is independent of the crate version: it changes only when
//! this file changes.

use std::ffi::c_void;

/// Name of the one symbol a plugin library exports.
pub const ENTRY_SYMBOL: &str = "mmpipe_plugin_entry";

/// First field of every [`PluginHeader`]: the bytes `MMPIPEAB`.
pub const MAGIC: u64 = u64::from_be_bytes(*b"MMPIPEAB");

/// Incompatible changes bump the major version; the host refuses plugins
/// built for another major.
pub const ABI_MAJOR: u32 = 1;

/// Compatible additions (fields appended to a struct, new host services)
/// bump the minor version.
///
/// * 1.1: [`HostApi::alloc_image_for_overwrite`], in a word that was
///   reserved (zero, so `None`, on a 1.0 host).
/// * 1.2: [`OpDescriptor::check`], in a word that was reserved (zero, so
///   `None`, in a 1.0 or 1.1 plugin): the host asks the operator, while it
///   validates a pipeline, whether it accepts a node's parameters, so that
///   rules the schema cannot express (between parameters, or between a
///   parameter and the connected inputs) refuse the pipeline before
///   anything runs. Schemas may also carry `allowed` and `odd` on integer
///   parameters and `len` on float lists; a 1.1 host ignores them (and the
///   operator still refuses such values when it runs).
pub const ABI_MINOR: u32 = 2;

/// The signature of [`HostApi::alloc_image`] and
/// [`HostApi::alloc_image_for_overwrite`].
pub type AllocImageFn = unsafe extern "C" fn(
    ctx: *mut c_void,
    port: u32,
    format: u32,
    width: u32,
    height: u32,
    out: *mut RawImage,
) -> Status;

/// Type of the exported entry symbol.
pub type EntryFn = unsafe extern "C" fn() -> *const PluginHeader;

/// Status codes returned by every call across the boundary.
pub type Status = u32;

/// The values of [`Status`].
pub mod status {
    use super::Status;
    /// Success.
    pub const OK: Status = 0;
    /// A parameter value the operator cannot use.
    pub const INVALID_PARAM: Status = 1;
    /// An input the operator cannot use (wrong size, empty, ...).
    pub const INVALID_INPUT: Status = 2;
    /// An input pixel format the operator does not support.
    pub const UNSUPPORTED_FORMAT: Status = 3;
    /// An allocation failed.
    pub const OUT_OF_MEMORY: Status = 4;
    /// The host asked the operator to stop.
    pub const CANCELLED: Status = 5;
    /// The operator panicked; the message is the panic message.
    pub const PANIC: Status = 6;
    /// A bug or broken invariant.
    pub const INTERNAL: Status = 7;
    /// Reading or writing a file failed.
    pub const IO: Status = 8;
    /// A limit (such as the maximum pixel count) was exceeded.
    pub const LIMIT: Status = 9;
}

/// A borrowed UTF-8 string: pointer and length, no terminator needed.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct RawStr {
    /// First byte, or dangling when `len` is 0.
    pub ptr: *const u8,
    /// Length in bytes.
    pub len: usize,
}

impl RawStr {
    /// Borrows a Rust string for the duration of a call.
    pub fn borrow(s: &str) -> Self {
        RawStr {
            ptr: s.as_ptr(),
            len: s.len(),
        }
    }

    /// An empty string.
    pub const fn empty() -> Self {
        RawStr {
            ptr: std::ptr::NonNull::<u8>::dangling().as_ptr(),
            len: 0,
        }
    }

    /// Reads the bytes back.
    ///
    /// # Safety
    /// `ptr` must point to `len` readable bytes that outlive `'a`.
    pub unsafe fn as_bytes<'a>(&self) -> &'a [u8] {
        if self.len == 0 || self.ptr.is_null() {
            return &[];
        }
        // SAFETY: the caller guarantees `ptr..ptr+len` is readable for 'a.
        unsafe { std::slice::from_raw_parts(self.ptr, self.len) }
    }

    /// Reads the string back, replacing invalid UTF-8.
    ///
    /// # Safety
    /// As for [`RawStr::as_bytes`].
    pub unsafe fn to_string_lossy(&self) -> String {
        // SAFETY: forwarded to the caller's guarantee.
        String::from_utf8_lossy(unsafe { self.as_bytes() }).into_owned()
    }
}

/// The static description of a plugin library, returned by the entry symbol.
#[repr(C)]
#[derive(Debug)]
pub struct PluginHeader {
    /// Always [`MAGIC`].
    pub magic: u64,
    /// [`ABI_MAJOR`] as the plugin was built.
    pub abi_major: u32,
    /// [`ABI_MINOR`] as the plugin was built.
    pub abi_minor: u32,
    /// `size_of::<PluginHeader>()` as the plugin was built.
    pub header_size: u32,
    /// `size_of::<OpDescriptor>()` as the plugin was built.
    pub op_descriptor_size: u32,
    /// `size_of::<RawCall>()` as the plugin was built (the smallest call it
    /// can read).
    pub call_size: u32,
    /// `size_of::<HostApi>()` as the plugin was built (the smallest host
    /// table it needs).
    pub host_api_size: u32,
    /// Plugin name (shown by `mmpipe plugins`, used to pin an operator to a
    /// plugin when two provide it).
    pub plugin_name: RawStr,
    /// Plugin version (informational).
    pub plugin_version: RawStr,
    /// Version of the plugin API crate the plugin was built with
    /// (informational, never enforced).
    pub sdk_version: RawStr,
    /// Number of entries in `ops`.
    pub op_count: usize,
    /// The operators, `op_count` descriptors of `op_descriptor_size` bytes.
    pub ops: *const OpDescriptor,
    /// Room to grow without breaking the major version.
    pub reserved: [usize; 8],
}

/// Signature of an operator's `run` entry point.
pub type RunFn = unsafe extern "C" fn(user: *const c_void, call: *const RawCall) -> Status;

/// Signature of an operator's `check` entry point (since 1.2): returns
/// [`status::OK`] when the operator would accept the parameters, otherwise
/// [`status::INVALID_PARAM`] after reporting through [`RawCheck::report`].
pub type CheckFn = unsafe extern "C" fn(user: *const c_void, check: *const RawCheck) -> Status;

/// One operator of a plugin.
#[repr(C)]
#[derive(Debug)]
pub struct OpDescriptor {
    /// Operator name as used in pipelines (`erode`).
    pub name: RawStr,
    /// The operator's ports and parameters as JSON (see the `schema` module).
    pub schema_json: RawStr,
    /// Opaque pointer passed back to `run`.
    pub user: *const c_void,
    /// Runs the operator once on whole images.
    pub run: RunFn,
    /// Since 1.2 (`None` in older plugins): checks a node's parameters
    /// without running anything.
    pub check: Option<CheckFn>,
    /// Room to grow.
    pub reserved: [usize; 3],
}

/// Kinds of [`RawValue`].
pub mod value_kind {
    /// No value (an unconnected optional input).
    pub const NONE: u32 = 0;
    /// `int` is 0 or 1.
    pub const BOOL: u32 = 1;
    /// `int`.
    pub const INT: u32 = 2;
    /// `float`.
    pub const FLOAT: u32 = 3;
    /// `text`.
    pub const STR: u32 = 4;
    /// `len` items at `items`.
    pub const LIST: u32 = 5;
    /// `len` items at `items`, named by `len` keys at `keys`.
    pub const TABLE: u32 = 6;
    /// `image`.
    pub const IMAGE: u32 = 7;
}

/// Pixel formats of [`RawImage`].
pub mod pixel_format {
    /// 8-bit grey (`u8`).
    pub const GRAY8: u32 = 1;
    /// 16-bit grey (`u16`, native endianness).
    pub const GRAY16: u32 = 2;
    /// 32-bit float grey (`f32`).
    pub const GRAYF32: u32 = 3;
}

/// A 2-D single-channel image: row-major, `stride` bytes between rows.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct RawImage {
    /// One of [`pixel_format`].
    pub format: u32,
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Zero.
    pub reserved: u32,
    /// Bytes from the start of one row to the next; at least
    /// `width * bytes_per_pixel` and a multiple of the pixel size.
    pub stride: usize,
    /// First pixel of the first row, aligned to the pixel size. Input images
    /// are read-only; output images are writable.
    pub data: *mut u8,
}

impl RawImage {
    /// An image with no pixels.
    pub const fn empty() -> Self {
        RawImage {
            format: 0,
            width: 0,
            height: 0,
            reserved: 0,
            stride: 0,
            data: std::ptr::null_mut(),
        }
    }
}

/// A value crossing the boundary: parameters, and inputs and outputs that are
/// not images (scalars, paths and tables are `FLOAT`, `TABLE` and `LIST`
/// trees). All pointers are borrowed for the duration of the call.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct RawValue {
    /// One of [`value_kind`].
    pub kind: u32,
    /// Zero.
    pub reserved: u32,
    /// `BOOL` and `INT` payload.
    pub int: i64,
    /// `FLOAT` payload.
    pub float: f64,
    /// `STR` payload.
    pub text: RawStr,
    /// Item count of `LIST` and `TABLE`.
    pub len: usize,
    /// Items of `LIST` and `TABLE`.
    pub items: *const RawValue,
    /// Keys of `TABLE`.
    pub keys: *const RawStr,
    /// `IMAGE` payload.
    pub image: RawImage,
}

impl RawValue {
    /// A value of kind `NONE`.
    pub const fn none() -> Self {
        RawValue {
            kind: value_kind::NONE,
            reserved: 0,
            int: 0,
            float: 0.0,
            text: RawStr::empty(),
            len: 0,
            items: std::ptr::null(),
            keys: std::ptr::null(),
            image: RawImage::empty(),
        }
    }
}

/// A named parameter value.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct RawParam {
    /// Parameter name as in the schema.
    pub name: RawStr,
    /// Its value, already validated against the schema by the host.
    pub value: RawValue,
}

/// One invocation of an operator.
#[repr(C)]
#[derive(Debug)]
pub struct RawCall {
    /// `size_of::<RawCall>()` as the host was built.
    pub struct_size: u32,
    /// Number of entries in `inputs`: one per input port of the schema, in
    /// schema order.
    pub n_inputs: u32,
    /// Number of entries in `params`: every parameter of the schema, with
    /// defaults filled in.
    pub n_params: u32,
    /// Zero.
    pub reserved0: u32,
    /// Input values by port position (`NONE` for an unconnected optional
    /// port).
    pub inputs: *const RawValue,
    /// Parameter values.
    pub params: *const RawParam,
    /// Largest image (in pixels) the operator may create or decode.
    pub max_pixels: u64,
    /// Host services.
    pub host: *const HostApi,
    /// Opaque host context for this call; pass it to every host service.
    pub ctx: *mut c_void,
    /// Room to grow.
    pub reserved: [usize; 4],
}

/// A parameter check (since 1.2): the parameters of one pipeline node, as
/// for [`RawCall`], and which of its input ports are connected.
#[repr(C)]
#[derive(Debug)]
pub struct RawCheck {
    /// `size_of::<RawCheck>()` as the host was built.
    pub struct_size: u32,
    /// Number of entries in `params`.
    pub n_params: u32,
    /// Number of entries in `connected`: one per input port of the schema.
    pub n_inputs: u32,
    /// Zero.
    pub reserved0: u32,
    /// Parameter values, defaults filled in, each already checked against
    /// its declaration.
    pub params: *const RawParam,
    /// Per input port, in schema order: 1 when connected, 0 when not.
    pub connected: *const u8,
    /// Opaque host context; pass it to `report`.
    pub ctx: *mut c_void,
    /// Reports why the parameters are refused: the parameter the problem
    /// is about (empty for none in particular) and the message.
    pub report: unsafe extern "C" fn(ctx: *mut c_void, param: RawStr, message: RawStr),
    /// Room to grow.
    pub reserved: [usize; 4],
}

/// A chunk of work for [`HostApi::parallel_for`]: items `begin..end`.
pub type TaskFn = unsafe extern "C" fn(user: *const c_void, begin: usize, end: usize);

/// Services the host offers to a running operator.
#[repr(C)]
#[derive(Debug)]
pub struct HostApi {
    /// `size_of::<HostApi>()` as the host was built.
    pub struct_size: u32,
    /// The host's [`ABI_MAJOR`].
    pub abi_major: u32,
    /// The host's [`ABI_MINOR`].
    pub abi_minor: u32,
    /// Zero.
    pub reserved0: u32,
    /// Records the message of the error the call is about to return.
    pub set_error: unsafe extern "C" fn(ctx: *mut c_void, message: RawStr),
    /// Logs a message (level 0 = error .. 4 = trace).
    pub log: unsafe extern "C" fn(ctx: *mut c_void, level: u32, message: RawStr),
    /// Allocates the image for output port `port` and describes it in `out`.
    /// The buffer is zeroed, owned by the host, and writable until `run`
    /// returns. A port can be allocated once per call.
    pub alloc_image: AllocImageFn,
    /// Sets a non-image output port (scalar, path, table); the host copies
    /// the value before returning.
    pub set_output: unsafe extern "C" fn(ctx: *mut c_void, port: u32, value: *const RawValue) -> Status,
    /// Runs `task` over `0..n` on the host's thread pool, in chunks of
    /// exactly `grain` items (the last may be shorter), and returns when all
    /// chunks are done. The chunking never depends on the thread count.
    pub parallel_for: unsafe extern "C" fn(
        ctx: *mut c_void,
        n: usize,
        grain: usize,
        task: TaskFn,
        user: *const c_void,
    ) -> Status,
    /// Writes a whole file atomically (temporary file, then rename).
    pub write_file:
        unsafe extern "C" fn(ctx: *mut c_void, path: RawStr, data: *const u8, len: usize) -> Status,
    /// Non-zero when the host asks the operator to stop early.
    pub is_cancelled: unsafe extern "C" fn(ctx: *mut c_void) -> u32,
    /// Since 1.1 (`None` on older hosts): as [`HostApi::alloc_image`], but
    /// the buffer's contents are unspecified — zeros, or the pixels of an
    /// image the host freed earlier; always initialized memory — so the
    /// host need not clear it. For operators that write every pixel.
    pub alloc_image_for_overwrite: Option<AllocImageFn>,
    /// Room to grow.
    pub reserved: [usize; 7],
}

/// Sizes the host checks at load time.
pub const HEADER_SIZE: u32 = std::mem::size_of::<PluginHeader>() as u32;
/// See [`PluginHeader::op_descriptor_size`].
pub const OP_DESCRIPTOR_SIZE: u32 = std::mem::size_of::<OpDescriptor>() as u32;
/// See [`PluginHeader::call_size`].
pub const CALL_SIZE: u32 = std::mem::size_of::<RawCall>() as u32;
/// See [`PluginHeader::host_api_size`].
pub const HOST_API_SIZE: u32 = std::mem::size_of::<HostApi>() as u32;
/// See [`RawCheck::struct_size`].
pub const CHECK_SIZE: u32 = std::mem::size_of::<RawCheck>() as u32;

#[cfg(test)]
mod tests {
    use super::*;

    /// The fixed prefix of the header must never move: the host reads it
    /// before it knows which ABI the plugin was built for.
    #[test]
    fn header_prefix_is_stable() {
        assert_eq!(std::mem::offset_of!(PluginHeader, magic), 0);
        assert_eq!(std::mem::offset_of!(PluginHeader, abi_major), 8);
        assert_eq!(std::mem::offset_of!(PluginHeader, abi_minor), 12);
        assert_eq!(std::mem::offset_of!(PluginHeader, header_size), 16);
    }

    /// 1.1 took a reserved word of [`HostApi`]; the struct did not grow, and
    /// a null function pointer reads as `None`.
    #[test]
    fn the_host_api_grew_into_its_reserved_words() {
        assert_eq!(HOST_API_SIZE as usize, 16 + 8 * 7 + 8 * 8);
        assert_eq!(
            std::mem::size_of::<Option<AllocImageFn>>(),
            std::mem::size_of::<usize>()
        );
        assert_eq!(
            std::mem::offset_of!(HostApi, alloc_image_for_overwrite),
            16 + 8 * 7
        );
    }

    /// 1.2 took a reserved word of [`OpDescriptor`]; the descriptor did not
    /// grow, so 1.0 and 1.1 plugins (zero there) read as having no check.
    #[test]
    fn the_descriptor_grew_into_its_reserved_words() {
        assert_eq!(OP_DESCRIPTOR_SIZE as usize, 16 + 16 + 8 + 8 + 8 * 4);
        assert_eq!(std::mem::offset_of!(OpDescriptor, check), 16 + 16 + 8 + 8);
        assert_eq!(
            std::mem::size_of::<Option<CheckFn>>(),
            std::mem::size_of::<usize>()
        );
    }

    #[test]
    fn magic_spells_its_name() {
        assert_eq!(&MAGIC.to_be_bytes(), b"MMPIPEAB");
    }
}
