//! Finding and loading plugin libraries.
//!
//! Every operator, shipped or third-party, comes from a shared library that
//! exports [`abi::ENTRY_SYMBOL`]. The loader searches a list of directories
//! (the `--plugin-dir` options, then `MMPIPE_PLUGIN_PATH`, then the
//! executable's own `plugins/` folder and folder), checks each library's
//! header before reading anything else, snapshots its descriptors into owned
//! data, and keeps the library loaded for the life of the process: unloading
//! Rust libraries is unsound (thread-locals, statics), so they are never
//! unloaded.
//!
//! A library without the entry symbol is not a plugin and is skipped with a
//! note; a plugin built for another ABI major, or with a broken header, is
//! refused with an error naming the file and both versions. A failure is
//! never cached: every run looks again.

use crate::schema_json::parse_schema;
use mmpipe_plugin_api::abi::{self, OpDescriptor, PluginHeader, RunFn};
use mmpipe_plugin_api::host;
use mmpipe_plugin_api::{OpSchema, Value};
use std::collections::{BTreeMap, HashSet};
use std::ffi::c_void;
use std::path::{Path, PathBuf};

/// Why a library was refused.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum LoadError {
    /// The dynamic loader could not open the file.
    #[error("{path}: cannot be loaded: {reason}")]
    Open {
        /// The library.
        path: PathBuf,
        /// The dynamic loader's message.
        reason: String,
    },
    /// The entry symbol returned null (the plugin failed to describe itself).
    #[error("{path}: the plugin entry point returned no header (it failed while describing its operators)")]
    NullHeader {
        /// The library.
        path: PathBuf,
    },
    /// The header does not start with the magic number.
    #[error("{path}: exports `{symbol}` but its header has the wrong magic number (not an mmpipe plugin, or a corrupt one)", symbol = abi::ENTRY_SYMBOL)]
    BadMagic {
        /// The library.
        path: PathBuf,
    },
    /// Built for another ABI major version.
    #[error("{path}: built for plugin ABI {plugin_major}.{plugin_minor}, but this mmpipe speaks ABI {host_major}.{host_minor}; rebuild the plugin against mmpipe-plugin-api {host_major}.x")]
    AbiMismatch {
        /// The library.
        path: PathBuf,
        /// The plugin's ABI major.
        plugin_major: u32,
        /// The plugin's ABI minor.
        plugin_minor: u32,
        /// The host's ABI major.
        host_major: u32,
        /// The host's ABI minor.
        host_minor: u32,
    },
    /// A struct is smaller than this ABI major requires, or the plugin needs
    /// a newer host.
    #[error("{path}: {detail}")]
    Layout {
        /// The library.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// A descriptor could not be read (bad UTF-8, bad schema).
    #[error("{path}: operator #{index}: {detail}")]
    Descriptor {
        /// The library.
        path: PathBuf,
        /// Position of the descriptor.
        index: usize,
        /// What is wrong.
        detail: String,
    },
}

/// A loaded plugin library.
#[derive(Debug, Clone)]
pub struct PluginInfo {
    /// Plugin name from its header.
    pub name: String,
    /// Plugin version.
    pub version: String,
    /// Version of the plugin API crate it was built with.
    pub sdk_version: String,
    /// ABI major and minor it was built for.
    pub abi: (u32, u32),
    /// The library file.
    pub path: PathBuf,
    /// Names of its operators.
    pub ops: Vec<String>,
}

/// An operator ready to be called.
#[derive(Debug, Clone)]
pub struct OpHandle {
    /// Its declaration.
    pub schema: OpSchema,
    /// Position of its plugin in [`Registry::plugins`].
    pub plugin: usize,
    pub(crate) run: RunFn,
    /// The operator's parameter check (plugins built for ABI 1.2 and later).
    pub(crate) check: Option<abi::CheckFn>,
    pub(crate) user: *const c_void,
}

/// Why an operator refused a node's parameters in [`OpHandle::check_params`].
pub use mmpipe_plugin_api::host::Refusal;

impl OpHandle {
    /// Asks the operator whether it accepts `params` (every parameter of its
    /// schema, each already checked against its declaration) with the input
    /// ports marked in `connected` connected: the rules its schema cannot
    /// express. Operators of plugins older than ABI 1.2 have no such check
    /// and accept everything here.
    pub fn check_params(&self, params: &[(String, Value)], connected: &[bool]) -> Result<(), Refusal> {
        let Some(check) = self.check else {
            return Ok(());
        };
        // SAFETY: `check` and `user` come from a loaded descriptor of a
        // library that is never unloaded.
        unsafe { host::check(check, self.user, &self.schema.name, params, connected) }
    }
}

// SAFETY: the handle points into a library that is never unloaded, and the
// plugin API requires operators to be `Send + Sync`.
unsafe impl Send for OpHandle {}
// SAFETY: as above.
unsafe impl Sync for OpHandle {}

/// Something the loader wants the user to know that is not an error.
#[derive(Debug, Clone, PartialEq)]
pub enum LoadNote {
    /// A library in a plugin directory that is not a plugin.
    NotAPlugin(PathBuf),
    /// A plugin of the same name found earlier in the search order wins.
    Shadowed {
        /// The library that was not used.
        path: PathBuf,
        /// The one that was.
        by: PathBuf,
    },
}

impl std::fmt::Display for LoadNote {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LoadNote::NotAPlugin(p) => write!(
                f,
                "{}: skipped, not an mmpipe plugin (no `{}` symbol)",
                p.display(),
                abi::ENTRY_SYMBOL
            ),
            LoadNote::Shadowed { path, by } => {
                write!(
                    f,
                    "{}: skipped, same plugin already loaded from {}",
                    path.display(),
                    by.display()
                )
            }
        }
    }
}

/// All operators available to this process.
#[derive(Debug, Default)]
pub struct Registry {
    /// Loaded plugins, in search order.
    pub plugins: Vec<PluginInfo>,
    /// Operators by name; more than one entry when plugins collide.
    pub ops: BTreeMap<String, Vec<OpHandle>>,
    /// The directories searched, in order.
    pub searched: Vec<PathBuf>,
    /// Libraries that were refused.
    pub errors: Vec<LoadError>,
    /// Informational notes.
    pub notes: Vec<LoadNote>,
}

/// Where to look for plugins.
#[derive(Debug, Clone, Default)]
pub struct SearchPath {
    /// Directories in order; earlier ones win.
    pub dirs: Vec<PathBuf>,
}

impl SearchPath {
    /// The folders a user names: `extra` (the `--plugin-dir` options, or a
    /// program's own list), then `MMPIPE_PLUGIN_PATH`. A program that links
    /// the shipped plugins in (the Python package) searches only these.
    pub fn user(extra: &[PathBuf]) -> Self {
        let mut dirs: Vec<PathBuf> = extra.to_vec();
        if let Some(env) = std::env::var_os("MMPIPE_PLUGIN_PATH") {
            dirs.extend(std::env::split_paths(&env).filter(|p| !p.as_os_str().is_empty()));
        }
        SearchPath { dirs }
    }

    /// The standard order: [`SearchPath::user`]'s folders, then beside the
    /// executable (`plugins/`, in a cargo target folder `deps/`, and the
    /// executable's folder).
    pub fn standard(extra: &[PathBuf]) -> Self {
        let SearchPath { mut dirs } = Self::user(extra);
        if let Some(exe_dir) = std::env::current_exe()
            .ok()
            .and_then(|p| p.parent().map(Path::to_path_buf))
        {
            dirs.push(exe_dir.join("plugins"));
            // In a cargo target folder, `cargo build` / `cargo run` / `cargo
            // test` rebuild the plugin libraries the binary depends on into
            // `deps/`, while copies beside the binary may be left from an
            // earlier `cargo build --workspace`: the fresh ones come first.
            if exe_dir.join("deps").is_dir() && exe_dir.join(".cargo-lock").exists() {
                dirs.push(exe_dir.join("deps"));
            }
            // A cargo example (`cargo run --example`) lives in `examples/`,
            // beside `deps/`.
            if let Some(profile) = exe_dir.parent().filter(|_| exe_dir.ends_with("examples")) {
                if profile.join(".cargo-lock").exists() {
                    dirs.push(profile.join("deps"));
                }
            }
            dirs.push(exe_dir);
        }
        SearchPath { dirs }
    }
}

/// Whether a file name carries cargo's metadata hash (`libfoo-0123456789abcdef.so`):
/// such files are rlib/proc-macro artefacts, never plugins.
fn has_cargo_hash(stem: &str) -> bool {
    match stem.rsplit_once('-') {
        Some((_, hash)) => hash.len() == 16 && hash.bytes().all(|b| b.is_ascii_hexdigit()),
        None => false,
    }
}

fn candidates(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let suffix = std::env::consts::DLL_SUFFIX;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or_default();
            name.ends_with(suffix) && !has_cargo_hash(name.trim_end_matches(suffix)) && p.is_file()
        })
        .collect();
    files.sort();
    files
}

impl Registry {
    /// Loads every plugin on the search path.
    pub fn load(search: &SearchPath) -> Registry {
        let mut registry = Registry::default();
        registry.load_dirs(&search.dirs);
        registry
    }

    /// Loads every plugin library in `dirs` (in order; a plugin already
    /// registered, linked or loaded, shadows a later one of the same name).
    pub fn load_dirs(&mut self, dirs: &[PathBuf]) {
        let mut seen_files = HashSet::new();
        for dir in dirs {
            self.searched.push(dir.clone());
            if !dir.is_dir() {
                continue;
            }
            for path in candidates(dir) {
                if !seen_files.insert(file_identity(&path)) {
                    continue;
                }
                self.load_file(&path);
            }
        }
    }

    /// Loads one library (used by the search, and by tests).
    pub fn load_file(&mut self, path: &Path) {
        match load_library(path) {
            Ok(loaded) => self.add(path, loaded),
            Err(e) => self.errors.push(e),
        }
    }

    fn add(&mut self, path: &Path, loaded: Loaded) {
        match loaded {
            None => self.notes.push(LoadNote::NotAPlugin(path.to_path_buf())),
            Some((info, handles)) => {
                if let Some(earlier) = self.plugins.iter().find(|p| p.name == info.name) {
                    self.notes.push(LoadNote::Shadowed {
                        path: path.to_path_buf(),
                        by: earlier.path.clone(),
                    });
                    return;
                }
                let index = self.plugins.len();
                for mut handle in handles {
                    handle.plugin = index;
                    self.ops
                        .entry(handle.schema.name.clone())
                        .or_default()
                        .push(handle);
                }
                self.plugins.push(info);
            }
        }
    }

    /// Registers a plugin linked into this program as a Rust library, by
    /// its `mmpipe_linked_entry` function (see the plugin API's
    /// `export_plugin!`), with the same checks as a loaded library.
    /// `origin` stands in for the file name in messages.
    pub fn add_linked(&mut self, origin: &str, entry: abi::EntryFn) {
        let origin = PathBuf::from(format!("<linked {origin}>"));
        match describe(entry, &origin) {
            Ok(loaded) => self.add(&origin, loaded),
            Err(e) => self.errors.push(e),
        }
    }

    /// The providers of an operator.
    pub fn providers(&self, op: &str) -> &[OpHandle] {
        self.ops.get(op).map(Vec::as_slice).unwrap_or(&[])
    }

    /// Every operator name, sorted.
    pub fn op_names(&self) -> impl Iterator<Item = &str> {
        self.ops.keys().map(String::as_str)
    }
}

#[cfg(unix)]
fn file_identity(path: &Path) -> (u64, u64, PathBuf) {
    use std::os::unix::fs::MetadataExt;
    match std::fs::metadata(path) {
        Ok(m) => (m.dev(), m.ino(), PathBuf::new()),
        Err(_) => (0, 0, path.to_path_buf()),
    }
}

#[cfg(not(unix))]
fn file_identity(path: &Path) -> (u64, u64, PathBuf) {
    (0, 0, path.canonicalize().unwrap_or_else(|_| path.to_path_buf()))
}

fn open(path: &Path) -> Result<libloading::Library, String> {
    #[cfg(unix)]
    {
        use libloading::os::unix::{Library, RTLD_LOCAL, RTLD_NOW};
        // SAFETY: loading a library runs its initializers: installing a
        // plugin means trusting it (documented in docs/plugin-guide.md).
        // RTLD_NOW makes unresolved symbols fail here, not mid-run.
        unsafe { Library::open(Some(path), RTLD_NOW | RTLD_LOCAL) }
            .map(Into::into)
            .map_err(|e| e.to_string())
    }
    #[cfg(not(unix))]
    {
        // SAFETY: as above.
        unsafe { libloading::Library::new(path) }.map_err(|e| e.to_string())
    }
}

type Loaded = Option<(PluginInfo, Vec<OpHandle>)>;

fn load_library(path: &Path) -> Result<Loaded, LoadError> {
    let library = open(path).map_err(|reason| LoadError::Open {
        path: path.to_path_buf(),
        reason,
    })?;
    // Never unloaded (see the module docs).
    let library: &'static libloading::Library = Box::leak(Box::new(library));
    // SAFETY: the symbol's type is fixed by the ABI; a library exporting a
    // symbol of this name with another type is not an mmpipe plugin, which
    // the magic number check below catches for any sane header.
    let entry = match unsafe { library.get::<abi::EntryFn>(abi::ENTRY_SYMBOL.as_bytes()) } {
        Ok(sym) => *sym,
        Err(_) => return Ok(None),
    };
    describe(entry, path)
}

/// Reads and checks the header an entry function returns.
fn describe(entry: abi::EntryFn, path: &Path) -> Result<Loaded, LoadError> {
    // SAFETY: calling the plugin's entry point, per the ABI.
    let header = unsafe { entry() };
    if header.is_null() {
        return Err(LoadError::NullHeader {
            path: path.to_path_buf(),
        });
    }
    // SAFETY: the plugin returns a pointer to a static header whose fixed
    // prefix (magic, versions, size) is readable whatever its ABI version.
    let prefix = unsafe { read_prefix(header) };
    if prefix.0 != abi::MAGIC {
        return Err(LoadError::BadMagic {
            path: path.to_path_buf(),
        });
    }
    let (major, minor, header_size) = (prefix.1, prefix.2, prefix.3);
    if major != abi::ABI_MAJOR {
        return Err(LoadError::AbiMismatch {
            path: path.to_path_buf(),
            plugin_major: major,
            plugin_minor: minor,
            host_major: abi::ABI_MAJOR,
            host_minor: abi::ABI_MINOR,
        });
    }
    let layout = |detail: String| LoadError::Layout {
        path: path.to_path_buf(),
        detail,
    };
    if header_size < abi::HEADER_SIZE {
        return Err(layout(format!(
            "plugin header is {header_size} bytes, ABI {major}.x needs at least {}",
            abi::HEADER_SIZE
        )));
    }
    // SAFETY: the header is at least as large as this host's view of it.
    let header: &PluginHeader = unsafe { &*header };
    if header.op_descriptor_size < abi::OP_DESCRIPTOR_SIZE {
        return Err(layout(format!(
            "operator descriptors are {} bytes, need at least {}",
            header.op_descriptor_size,
            abi::OP_DESCRIPTOR_SIZE
        )));
    }
    if header.call_size > abi::CALL_SIZE || header.host_api_size > abi::HOST_API_SIZE {
        return Err(layout(format!(
            "built for a newer mmpipe (ABI {major}.{minor}, this host is {}.{}): upgrade mmpipe",
            abi::ABI_MAJOR,
            abi::ABI_MINOR
        )));
    }
    if header.op_count > 10_000 || (header.op_count > 0 && header.ops.is_null()) {
        return Err(layout(format!(
            "implausible operator table ({} entries)",
            header.op_count
        )));
    }
    let text = |raw: &abi::RawStr, what: &str| -> Result<String, LoadError> {
        if raw.len > (1 << 24) || (raw.len > 0 && raw.ptr.is_null()) {
            return Err(layout(format!("{what} is not a valid string")));
        }
        // SAFETY: the header's strings are static data of the stated length.
        String::from_utf8(unsafe { raw.as_bytes() }.to_vec())
            .map_err(|_| layout(format!("{what} is not UTF-8")))
    };
    let mut info = PluginInfo {
        name: text(&header.plugin_name, "plugin name")?,
        version: text(&header.plugin_version, "plugin version")?,
        sdk_version: text(&header.sdk_version, "plugin API version")?,
        abi: (major, minor),
        path: path.to_path_buf(),
        ops: Vec::new(),
    };
    let mut handles = Vec::new();
    for index in 0..header.op_count {
        let descriptor_error = |detail: String| LoadError::Descriptor {
            path: path.to_path_buf(),
            index,
            detail,
        };
        // SAFETY: `ops` holds `op_count` descriptors of `op_descriptor_size`
        // bytes each (checked above to be at least our size).
        let desc: &OpDescriptor = unsafe {
            &*((header.ops as *const u8).add(index * header.op_descriptor_size as usize)
                as *const OpDescriptor)
        };
        let name = text(&desc.name, "operator name").map_err(|e| descriptor_error(e.to_string()))?;
        let schema_text = text(&desc.schema_json, "schema").map_err(|e| descriptor_error(e.to_string()))?;
        let schema = parse_schema(&schema_text).map_err(|e| descriptor_error(format!("`{name}`: {e}")))?;
        if let Some(p) = schema
            .params
            .iter()
            .find(|p| crate::document::RESERVED_NODE_KEYS.contains(&p.name.as_str()))
        {
            return Err(descriptor_error(format!(
                "`{name}` declares a parameter named `{}`, a reserved node key",
                p.name
            )));
        }
        if schema.name != name {
            return Err(descriptor_error(format!(
                "descriptor name `{name}` differs from schema name `{}`",
                schema.name
            )));
        }
        info.ops.push(name);
        handles.push(OpHandle {
            schema,
            plugin: 0,
            run: desc.run,
            // The word was reserved (zero) before 1.2.
            check: if minor >= 2 { desc.check } else { None },
            user: desc.user,
        });
    }
    Ok(Some((info, handles)))
}

/// Reads the fields every ABI version shares.
///
/// # Safety
/// `header` must point to at least 20 readable bytes.
unsafe fn read_prefix(header: *const PluginHeader) -> (u64, u32, u32, u32) {
    let base = header as *const u8;
    // SAFETY: the fixed prefix layout is pinned by a test in the plugin API;
    // unaligned reads make no assumption about the plugin's alignment.
    unsafe {
        (
            std::ptr::read_unaligned(base as *const u64),
            std::ptr::read_unaligned(base.add(8) as *const u32),
            std::ptr::read_unaligned(base.add(12) as *const u32),
            std::ptr::read_unaligned(base.add(16) as *const u32),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cargo_hashes_are_recognised() {
        assert!(has_cargo_hash("libserde_derive-0123456789abcdef"));
        assert!(!has_cargo_hash("libmmpipe_morphology"));
        assert!(!has_cargo_hash("libmy-plugin"));
    }

    #[test]
    fn missing_directories_load_nothing() {
        let reg = Registry::load(&SearchPath {
            dirs: vec![PathBuf::from("/nonexistent/mmpipe-plugins")],
        });
        assert!(reg.plugins.is_empty());
        assert_eq!(reg.searched.len(), 1);
    }
}
