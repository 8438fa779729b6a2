//! A library that claims to be built for a future plugin ABI major: the
//! host must refuse it, naming the file and both versions, and read nothing
//! beyond the header's fixed prefix.

use mmpipe_plugin_api::abi::{PluginHeader, RawStr, ABI_MAJOR, HEADER_SIZE, MAGIC};

struct Header(PluginHeader);
// SAFETY: immutable static data; the null pointers are never dereferenced.
unsafe impl Sync for Header {}

static HEADER: Header = Header(PluginHeader {
    magic: MAGIC,
    abi_major: ABI_MAJOR + 1,
    abi_minor: 0,
    header_size: HEADER_SIZE,
    op_descriptor_size: 0,
    call_size: 0,
    host_api_size: 0,
    plugin_name: RawStr::empty(),
    plugin_version: RawStr::empty(),
    sdk_version: RawStr::empty(),
    op_count: 0,
    ops: std::ptr::null(),
    reserved: [0; 8],
});

/// The entry point, returning the future-ABI header.
#[unsafe(no_mangle)]
pub extern "C" fn mmpipe_plugin_entry() -> *const PluginHeader {
    &HEADER.0
}
