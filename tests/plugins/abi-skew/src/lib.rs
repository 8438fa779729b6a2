//! A working plugin whose header claims another ABI minor version and other
//! struct sizes, taken from the environment when it is loaded, so one
//! library exercises the host's whole compatibility matrix:
//!
//! * `ABI_SKEW_MINOR`: the minor version it claims (below 2, its operator
//!   descriptors carry no `check` entry, as a build for 1.0 or 1.1 has a
//!   zero reserved word there);
//! * `ABI_SKEW_CALL`, `ABI_SKEW_HOST_API`, `ABI_SKEW_DESCRIPTOR`: signed byte
//!   deltas added to the call, host-API and operator-descriptor sizes it
//!   claims it was built with (positive: a newer build, negative: an older
//!   one);
//! * `ABI_SKEW_BAD_MAGIC`: when set, the header does not start with the magic.

use mmpipe_plugin_api::abi::{OpDescriptor, PluginHeader};
use mmpipe_plugin_api::operator::ExportedPlugin;
use mmpipe_plugin_api::{AnyImage, OpError, OpSchema, Operator, PixelFormat, PortSpec, RunContext};
use std::sync::OnceLock;

/// Copies its input, so a test can see the plugin ran.
struct Copy;

impl Operator for Copy {
    type Params = ();

    fn schema(&self) -> OpSchema {
        OpSchema::new("skew_copy", "Copies a gray8 image")
            .input(PortSpec::image("image", &[PixelFormat::Gray8]))
            .output(PortSpec::image("image", &[PixelFormat::Gray8]).same_size_as("image"))
    }

    fn run(&self, ctx: &RunContext<'_>, _: &()) -> Result<(), OpError> {
        let AnyImage::Gray8(img) = ctx.image("image")? else {
            return Err(OpError::invalid_input("gray8 only"));
        };
        let mut out = ctx.alloc::<u8>("image", img.width(), img.height())?;
        out.par_rows(ctx, |y, row| row.copy_from_slice(img.row(y)))
    }
}

/// The claimed header and the descriptors it points to.
struct Skewed {
    header: PluginHeader,
    _ops: Vec<OpDescriptor>,
}
// SAFETY: built once, never mutated; its pointers point into the plugin's
// own static data.
unsafe impl Sync for Skewed {}
// SAFETY: as above.
unsafe impl Send for Skewed {}

fn delta(var: &str, size: u32) -> u32 {
    let d: i64 = std::env::var(var).ok().and_then(|v| v.parse().ok()).unwrap_or(0);
    (i64::from(size) + d).max(0) as u32
}

/// The entry point: the real header, with the claimed versions and sizes.
#[unsafe(no_mangle)]
pub extern "C" fn mmpipe_plugin_entry() -> *const PluginHeader {
    static PLUGIN: OnceLock<ExportedPlugin> = OnceLock::new();
    static HEADER: OnceLock<Skewed> = OnceLock::new();
    let plugin = PLUGIN.get_or_init(|| ExportedPlugin::new("abi-skew", "0.1.0", vec![Box::new(Copy)]));
    let skewed = HEADER.get_or_init(|| {
        // SAFETY: the SDK's header is valid for as long as `PLUGIN` lives,
        // which is forever (a static).
        let mut header = unsafe { std::ptr::read(plugin.header()) };
        if let Some(minor) = std::env::var("ABI_SKEW_MINOR").ok().and_then(|v| v.parse().ok()) {
            header.abi_minor = minor;
        }
        if std::env::var_os("ABI_SKEW_BAD_MAGIC").is_some() {
            header.magic = u64::from_be_bytes(*b"NOTMMPIP");
        }
        header.call_size = delta("ABI_SKEW_CALL", header.call_size);
        header.host_api_size = delta("ABI_SKEW_HOST_API", header.host_api_size);
        header.op_descriptor_size = delta("ABI_SKEW_DESCRIPTOR", header.op_descriptor_size);
        let mut ops: Vec<OpDescriptor> = (0..header.op_count)
            // SAFETY: the SDK's header lists `op_count` descriptors, alive forever.
            .map(|i| unsafe { std::ptr::read(header.ops.add(i)) })
            .collect();
        if header.abi_minor < 2 {
            for op in &mut ops {
                op.check = None;
            }
        }
        header.ops = ops.as_ptr();
        Skewed { header, _ops: ops }
    });
    &skewed.header
}
