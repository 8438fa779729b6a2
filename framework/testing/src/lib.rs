//! # mmpipe-testing
//!
//! Snapshot tests for pipelines, one line each:
//!
//! ```ignore
//! #[test]
//! fn segmentation() {
//!     mmpipe_testing::assert_pipeline_snapshot!("pipelines/segmentation.toml");
//! }
//! ```
//!
//! A pipeline's behaviour is two things: what the file resolves to (every
//! node's operator and plugin, every parameter with the defaults the
//! operators supply, every edge) and what a run writes. Both change for
//! reasons a reviewer should see — an operator's default moved, a plugin
//! now provides the op, an output's pixels differ — so both go into one
//! readable text document that [`insta`] compares with the reviewed copy in
//! `snapshots/` beside the test. Images are digested by their decoded
//! pixels (an encoder's byte layout is not behaviour), other files by their
//! bytes, and Markdown tables are also shown verbatim.
//!
//! The pipeline is validated and run in-process through the host library,
//! as `mmpipe run` does but without needing a built `mmpipe` binary (a
//! sweep's tables and charts written by `mmpipe-report`, as the command
//! writes them), with every output redirected into a temporary folder. Invalid pipelines fail
//! the test with the same rendered diagnostics the command prints.
//!
//! ## Where the plugins come from
//!
//! Plugins are found the way the `mmpipe` command finds them
//! ([`SearchPath::standard`]): the folders of `MMPIPE_PLUGIN_PATH` first,
//! then beside the running test executable, which under `cargo test` is the
//! target folder's `deps/`, where cargo puts the shared libraries of the
//! plugin crates the test depends on. So either list your plugin crates
//! (and the shipped ones your pipelines use) as dev-dependencies of the
//! crate holding the test, or point `MMPIPE_PLUGIN_PATH` at the folders
//! holding their libraries. Without any plugin the test fails with the
//! folders searched.
#![deny(missing_docs)]

use mmpipe_host::diagnostic::render;
use mmpipe_host::graph::Graph;
use mmpipe_host::{load_file, Data, LoadOptions, Plan, Registry, Runtime, SearchPath};
use mmpipe_plugin_api::{OwnedImage, ParamType, Value};
use sha2::{Digest as _, Sha256};
use std::fmt::Write as _;
use std::path::{Component, Path, PathBuf};
use std::sync::OnceLock;

/// The snapshot library the macros expand to: a test needs no `insta`
/// dependency of its own.
pub use insta;

/// Snapshots a pipeline: the resolved graph and digests of the files a run
/// writes (see the crate docs).
///
/// The path is relative to the crate being tested. The snapshot is named
/// after the file (`pipelines/x.toml` → `x`); with overrides, they are
/// appended after an `@`.
///
/// ```ignore
/// assert_pipeline_snapshot!("pipelines/x.toml");
/// assert_pipeline_snapshot!("pipelines/x.toml", set = ["smooth.sigma=2"]);
/// assert_pipeline_snapshot!("pipelines/x.toml", inputs = ["image=tests/data/a.png"]);
/// assert_pipeline_snapshot!("pipelines/x.toml", set = ["smooth.sigma=2"], inputs = ["image=a.png"]);
/// ```
///
/// `set` takes `node.param=value` overrides as `mmpipe run --set` does
/// (including `sweep.values=[...]`), `inputs` replaces the pipeline's named
/// inputs with files as `--input name=file` does.
#[macro_export]
macro_rules! assert_pipeline_snapshot {
    ($path:expr $(,)?) => {
        $crate::assert_pipeline_snapshot!($path, set = [], inputs = [])
    };
    ($path:expr, set = [$($set:expr),* $(,)?] $(,)?) => {
        $crate::assert_pipeline_snapshot!($path, set = [$($set),*], inputs = [])
    };
    ($path:expr, inputs = [$($input:expr),* $(,)?] $(,)?) => {
        $crate::assert_pipeline_snapshot!($path, set = [], inputs = [$($input),*])
    };
    ($path:expr, set = [$($set:expr),* $(,)?], inputs = [$($input:expr),* $(,)?] $(,)?) => {{
        let snapshot = $crate::Pipeline::new(env!("CARGO_MANIFEST_DIR"), $path)
            $(.set($set))*
            $(.input($input))*
            .snapshot();
        snapshot.settings().bind(|| {
            $crate::insta::assert_snapshot!(snapshot.name.as_str(), snapshot.text.as_str());
        });
    }};
}

/// Snapshots every `*.toml` file of a folder (relative to the crate being
/// tested), in name order, then fails once naming every pipeline whose
/// snapshot did not match, so one broken pipeline does not hide another.
/// A folder without pipelines fails.
///
/// ```ignore
/// #[test]
/// fn pipelines() {
///     mmpipe_testing::assert_pipeline_snapshots!("pipelines");
/// }
/// ```
#[macro_export]
macro_rules! assert_pipeline_snapshots {
    ($dir:expr $(,)?) => {{
        let files = $crate::pipeline_files(env!("CARGO_MANIFEST_DIR"), $dir);
        let mut failed = Vec::new();
        for file in &files {
            let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                $crate::assert_pipeline_snapshot!(file.as_str());
            }));
            if outcome.is_err() {
                failed.push(file.clone());
            }
        }
        $crate::fail_if_any(&files, &failed);
    }};
}

/// A pipeline file to snapshot, with its overrides.
#[derive(Debug, Clone)]
pub struct Pipeline {
    root: PathBuf,
    path: String,
    sets: Vec<String>,
    inputs: Vec<String>,
}

/// A snapshot ready to compare: its name, text and insta settings.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// The snapshot's name (from the pipeline's file name).
    pub name: String,
    /// The document compared.
    pub text: String,
    /// The pipeline file as given, for the snapshot's description.
    pub source: String,
}

impl Snapshot {
    /// Settings for the comparison: the pipeline file as the description,
    /// no Rust expression (the macro's internals are no help to a reader).
    pub fn settings(&self) -> insta::Settings {
        let mut settings = insta::Settings::clone_current();
        settings.set_description(format!("mmpipe pipeline {}", self.source));
        settings.set_omit_expression(true);
        settings
    }
}

impl Pipeline {
    /// `path` relative to `root` (the tested crate's manifest folder).
    pub fn new(root: &str, path: &str) -> Pipeline {
        Pipeline {
            root: PathBuf::from(root),
            path: path.to_string(),
            sets: Vec::new(),
            inputs: Vec::new(),
        }
    }

    /// Adds a `node.param=value` override.
    pub fn set(mut self, set: impl Into<String>) -> Pipeline {
        self.sets.push(set.into());
        self
    }

    /// Replaces a named input with a file (`name=path`, the path relative
    /// to the tested crate).
    pub fn input(mut self, input: impl Into<String>) -> Pipeline {
        let input: String = input.into();
        let input = match input.split_once('=') {
            Some((name, file)) if Path::new(file).is_relative() => {
                format!("{name}={}", self.root.join(file).display())
            }
            _ => input,
        };
        self.inputs.push(input);
        self
    }

    /// The snapshot's name: the file's stem, then the overrides.
    pub fn name(&self) -> String {
        let mut name = Path::new(&self.path)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "pipeline".to_string());
        let extra: Vec<&str> = self
            .sets
            .iter()
            .map(String::as_str)
            .chain(
                self.inputs
                    .iter()
                    .map(|i| i.split_once('=').map_or(i.as_str(), |(n, _)| n)),
            )
            .collect();
        if !extra.is_empty() {
            let suffix: String = extra
                .join(",")
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || "._-=,".contains(c) {
                        c
                    } else {
                        '_'
                    }
                })
                .collect();
            name = format!("{name}@{suffix}");
        }
        name
    }

    /// Validates and runs the pipeline and writes its document. Panics
    /// with a readable message when the plugins, the pipeline or the run
    /// fail.
    pub fn snapshot(&self) -> Snapshot {
        let registry = registry();
        let file = self.root.join(&self.path);
        let out = TempDir::new(&self.name());
        let options = LoadOptions {
            sets: self.sets.clone(),
            output_dir: Some(out.path.clone()),
            inputs: self.inputs.clone(),
            sequence: false,
            given: Vec::new(),
        };
        let checked = load_file(&file, &options, registry);
        let rendered = render(&checked.problems, &checked.sources, false);
        let Some(graph) = checked.graph else {
            panic!("{} is not a valid pipeline:\n{rendered}", self.path);
        };
        if !rendered.is_empty() {
            eprint!("{rendered}");
        }
        let runtime = Runtime::new(None).unwrap_or_else(|e| panic!("{e}"));
        // As `mmpipe run` does: a sweep's tables and charts are among the
        // files the run writes.
        let run = mmpipe_report::run(&runtime, &graph).unwrap_or_else(|errors| {
            let list: Vec<String> = errors.iter().map(|e| format!("  {e}")).collect();
            panic!("{} failed:\n{}", self.path, list.join("\n"))
        });
        let mut text = describe_graph(&graph, &self.root, &out.path);
        if let Some(sweep) = &run.sweep {
            match sweep.best {
                Some(b) => {
                    let value = &sweep.trials[b].value;
                    let metric = sweep.trials[b].metric.unwrap_or(f64::NAN);
                    let _ = writeln!(
                        text,
                        "\nbest trial: {} = {} ({} = {metric:.6})",
                        sweep.column,
                        value_text(value),
                        sweep.metric
                    );
                }
                None => text.push_str("\nbest trial: none succeeded\n"),
            }
        }
        // The pipeline's results are the outputs nobody reads (a sweep also
        // hands back the intermediates it kept; those are not results).
        let readers = Plan::new(&graph).map(|p| p.readers).unwrap_or_default();
        let unread = |node: &str, port: &str| {
            graph.node_index(node).is_some_and(|i| {
                let outputs = &graph.nodes[i].op.schema.outputs;
                outputs
                    .iter()
                    .position(|o| o.name == port)
                    .is_some_and(|p| readers.get(i).and_then(|r| r.get(p)) == Some(&0))
            })
        };
        let results: Vec<_> = run.results.iter().filter(|(n, p, _)| unread(n, p)).collect();
        if !results.is_empty() {
            text.push_str("\nresults:\n");
            for (node, port, data) in results {
                let _ = writeln!(text, "  {node}.{port}: {}", describe_data(data));
            }
        }
        text.push_str("\nfiles:\n");
        for (name, path) in files_under(&out.path) {
            text.push_str(&describe_file(&name, &path));
        }
        Snapshot {
            name: self.name(),
            text,
            source: self.path.clone(),
        }
    }
}

/// The `*.toml` files of `dir` (relative to `root`), sorted, as paths
/// relative to `root`. Panics when there are none.
pub fn pipeline_files(root: &str, dir: &str) -> Vec<String> {
    let folder = Path::new(root).join(dir);
    let entries =
        std::fs::read_dir(&folder).unwrap_or_else(|e| panic!("cannot read {}: {e}", folder.display()));
    let mut files: Vec<String> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml") && !n.starts_with('.'))
        .map(|n| format!("{}/{n}", dir.trim_end_matches('/')))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no pipelines (*.toml) in {}", folder.display());
    files
}

/// Fails naming the pipelines in `failed`, if any.
pub fn fail_if_any(files: &[String], failed: &[String]) {
    if !failed.is_empty() {
        panic!(
            "{} of {} pipelines did not match their snapshots: {}",
            failed.len(),
            files.len(),
            failed.join(", ")
        );
    }
}

/// The plugins, loaded once per test process.
fn registry() -> &'static Registry {
    static REGISTRY: OnceLock<Registry> = OnceLock::new();
    let registry = REGISTRY.get_or_init(|| Registry::load(&SearchPath::standard(&[])));
    if registry.plugins.is_empty() {
        let searched: Vec<String> = registry
            .searched
            .iter()
            .map(|d| format!("  {}", d.display()))
            .collect();
        let refused: Vec<String> = registry.errors.iter().map(|e| format!("  {e}")).collect();
        panic!(
            "no mmpipe plugin found; searched:\n{}\n{}\
             add the plugin crates as dev-dependencies (cargo then builds their libraries into \
             the target folder's deps/), or set MMPIPE_PLUGIN_PATH to the folders holding them",
            searched.join("\n"),
            if refused.is_empty() {
                String::new()
            } else {
                format!("refused:\n{}\n", refused.join("\n"))
            }
        );
    }
    registry
}

fn value_text(v: &Value) -> String {
    match v {
        Value::Str(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The resolved graph: nodes in plan order with everything validation
/// filled in. Paths are shown relative to the tested crate (inputs) or to
/// the output folder (outputs), so the text is the same on every machine.
fn describe_graph(graph: &Graph, root: &Path, out: &Path) -> String {
    let mut s = format!("pipeline: {}\n", graph.name);
    if !graph.description.is_empty() {
        let _ = writeln!(s, "description: {}", graph.description);
    }
    let order = Plan::new(graph).map(|p| p.order).unwrap_or_default();
    s.push_str("\nnodes (in plan order):\n");
    for &i in &order {
        let node = &graph.nodes[i];
        let _ = writeln!(
            s,
            "  {}: {} (plugin {})",
            node.id, node.op.schema.name, node.plugin
        );
        for (port, edge) in node.op.schema.inputs.iter().zip(&node.inputs) {
            match edge {
                Some(e) => {
                    let producer = &graph.nodes[e.node];
                    let _ = writeln!(
                        s,
                        "    {} <- {}.{}",
                        port.name, producer.id, producer.op.schema.outputs[e.port].name
                    );
                }
                None => {
                    let _ = writeln!(s, "    {} <- (not connected)", port.name);
                }
            }
        }
        for (name, value) in &node.params {
            let ty = node
                .op
                .schema
                .params
                .iter()
                .find(|p| &p.name == name)
                .map(|p| &p.ty);
            let shown = match (ty, value) {
                (Some(ParamType::InputPath), Value::Str(p)) => {
                    format!("\"{}\"", relative(Path::new(p), root))
                }
                (Some(ParamType::OutputPath), Value::Str(p)) => {
                    format!("\"<out>/{}\"", relative(Path::new(p), out))
                }
                _ => value.to_string(),
            };
            let _ = writeln!(s, "    {name} = {shown}");
        }
    }
    if let Some(sweep) = &graph.sweep {
        let values: Vec<String> = sweep.values.iter().map(ToString::to_string).collect();
        let goal = sweep.goal.name();
        let _ = write!(
            s,
            "\nsweep:\n  param: {}.{} ({})\n  values: [{}]\n  metric: {} ({goal})\n  table: {}\n",
            graph.nodes[sweep.node].id,
            sweep.param,
            sweep.column,
            values.join(", "),
            sweep.metric_name,
            sweep.table
        );
        if sweep.keep_all {
            s.push_str("  keep: all\n");
        }
        if !sweep.columns.is_empty() {
            let names: Vec<&str> = sweep.columns.iter().map(|c| c.name.as_str()).collect();
            let _ = writeln!(s, "  columns: [{}]", names.join(", "));
        }
    }
    s
}

/// `path` relative to `base`, with `..` where it lies outside.
fn relative(path: &Path, base: &Path) -> String {
    let p: Vec<Component> = path.components().collect();
    let b: Vec<Component> = base.components().collect();
    let common = p.iter().zip(&b).take_while(|(x, y)| x == y).count();
    if common == 0 {
        return path.display().to_string();
    }
    let mut rel = PathBuf::new();
    for _ in common..b.len() {
        rel.push("..");
    }
    for c in &p[common..] {
        rel.push(c);
    }
    rel.to_string_lossy().replace('\\', "/")
}

/// The files of a folder tree, as (relative name with `/`, path), sorted;
/// hidden files (temporaries) are left out.
fn files_under(dir: &Path) -> Vec<(String, PathBuf)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.filter_map(|e| e.ok()) {
            let path = e.path();
            if e.file_name().to_string_lossy().starts_with('.') {
                continue;
            }
            if path.is_dir() {
                stack.push(path);
            } else {
                out.push((relative(&path, dir), path));
            }
        }
    }
    out.sort();
    out
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().take(16).map(|b| format!("{b:02x}")).collect()
}

/// Format, size, a hash of the samples (each as a little-endian `f64`) and
/// min/max/mean rounded so that float noise cannot flip them.
fn pixel_digest(kind: &str, width: usize, height: usize, samples: &[f64]) -> String {
    let mut hasher = Sha256::new();
    for v in samples {
        hasher.update(v.to_le_bytes());
    }
    let min = samples.iter().copied().fold(f64::INFINITY, f64::min);
    let max = samples.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mean = samples.iter().sum::<f64>() / samples.len().max(1) as f64;
    format!(
        "{kind} {width}x{height} pixels sha256:{} min={min:.3} max={max:.3} mean={mean:.3}",
        hex(&hasher.finalize())
    )
}

fn describe_data(data: &Data) -> String {
    match data {
        Data::Scalar(v) => format!("{v:.6}"),
        Data::Image(img) => {
            let (kind, samples): (&str, Vec<f64>) = match img.to_owned_image() {
                OwnedImage::Gray8(i) => ("gray8", i.pixels().iter().map(|&v| f64::from(v)).collect()),
                OwnedImage::Gray16(i) => ("gray16", i.pixels().iter().map(|&v| f64::from(v)).collect()),
                OwnedImage::GrayF32(i) => ("grayf32", i.pixels().iter().map(|&v| f64::from(v)).collect()),
            };
            pixel_digest(kind, img.width(), img.height(), &samples)
        }
        Data::Value(v) => {
            let text = v.to_string();
            format!("sha256:{}", hex(&Sha256::digest(text.as_bytes())))
        }
    }
}

/// Decoded pixels of a raster image file, when it is one.
fn decoded(path: &Path) -> Option<String> {
    let ext = path.extension()?.to_string_lossy().to_ascii_lowercase();
    if !["png", "pgm", "pnm", "ppm", "tif", "tiff", "jpg", "jpeg"].contains(&ext.as_str()) {
        return None;
    }
    let img = image::open(path).ok()?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let (kind, samples): (&str, Vec<f64>) = match img {
        image::DynamicImage::ImageLuma8(i) => ("gray8", i.into_raw().into_iter().map(f64::from).collect()),
        image::DynamicImage::ImageLuma16(i) => ("gray16", i.into_raw().into_iter().map(f64::from).collect()),
        image::DynamicImage::ImageRgb8(i) => ("rgb8", i.into_raw().into_iter().map(f64::from).collect()),
        image::DynamicImage::ImageRgba8(i) => ("rgba8", i.into_raw().into_iter().map(f64::from).collect()),
        other => (
            "rgba16",
            other
                .into_rgba16()
                .into_raw()
                .into_iter()
                .map(f64::from)
                .collect(),
        ),
    };
    Some(pixel_digest(kind, w, h, &samples))
}

fn describe_file(name: &str, path: &Path) -> String {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let digest = decoded(path).unwrap_or_else(|| format!("sha256:{}", hex(&Sha256::digest(&bytes))));
    let mut s = format!("  {name} ({} bytes): {digest}\n", bytes.len());
    if path.extension().is_some_and(|e| e == "md") {
        for line in String::from_utf8_lossy(&bytes).lines() {
            s.push_str(format!("    {line}").trim_end());
            s.push('\n');
        }
    }
    s
}

/// A folder removed when the snapshot is done.
struct TempDir {
    path: PathBuf,
}

impl TempDir {
    fn new(name: &str) -> TempDir {
        use std::sync::atomic::{AtomicU64, Ordering};
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let unique = COUNTER.fetch_add(1, Ordering::Relaxed);
        let safe: String = name
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .take(40)
            .collect();
        let path =
            std::env::temp_dir().join(format!("mmpipe-snapshot-{}-{unique}-{safe}", std::process::id()));
        let _ = std::fs::remove_dir_all(&path);
        std::fs::create_dir_all(&path).unwrap_or_else(|e| panic!("cannot create {}: {e}", path.display()));
        TempDir { path }
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_come_from_the_file_and_the_overrides() {
        assert_eq!(Pipeline::new("/r", "pipelines/mgt.toml").name(), "mgt");
        let p = Pipeline::new("/r", "pipelines/mgt.toml")
            .set("smooth.sigma=2")
            .input("image=data/a b.png");
        assert_eq!(p.name(), "mgt@smooth.sigma=2,image");
        assert_eq!(p.inputs, ["image=/r/data/a b.png"]);
    }

    #[test]
    fn paths_are_made_relative() {
        assert_eq!(relative(Path::new("/a/b/c.png"), Path::new("/a/b")), "c.png");
        assert_eq!(relative(Path::new("/a/x/c.png"), Path::new("/a/b")), "../x/c.png");
    }
}
