//! Sequences: `mmpipe run FILE --frames DIR` runs the pipeline on every
//! image of DIR in order, one frame after another, the way a robot's camera
//! delivers them, and reports frames per second.
//!
//! Unlike a batch, frames are never run side by side: frame `n + 1` starts
//! when frame `n` is done, so results come out in order and the time per
//! frame is the latency a consumer of the sequence sees (each frame's own
//! independent nodes still run in parallel on the one pool). The pipeline is
//! validated once, on the first frame; every later frame runs a copy of the
//! validated graph with its input paths and output folder swapped, so a
//! frame costs its operators and nothing else, and the image buffers freed
//! by one frame are reused by the next (see `mmpipe_host::pool`).
//!
//! Frames are the image files of DIR in natural name order (`frame2` before
//! `frame10`). Each frame writes into `<output>/<NNNNN>-<name>/`, numbered
//! so that a plain listing shows the frames in order. A failed frame is
//! reported and the sequence goes on. The first Ctrl-C stops after the
//! current frame; a second one stops the current frame between operators
//! (files are written atomically either way); a third quits at once.

use crate::report;
use mmpipe_host::graph::Graph;
use mmpipe_host::{load_file, BufferPool, LoadOptions, PoolStats, Registry, RunError, RunOutput, Runtime};
use mmpipe_plugin_api::{ParamType, Value};
use std::cmp::Ordering as CmpOrdering;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Extensions `load` reads (the io plugin's list), lower case.
const IMAGE_EXTENSIONS: &[&str] = &[
    "png", "jpg", "jpeg", "pgm", "pnm", "ppm", "pbm", "pam", "tif", "tiff", "npy",
];

/// What `mmpipe run --frames` was asked to do.
#[derive(Debug)]
pub struct FramesRequest<'a> {
    /// The pipeline file.
    pub file: &'a Path,
    /// `--set` overrides and `--input NAME=FILE` inputs shared by every frame.
    pub base: LoadOptions,
    /// `--frames [NAME=]DIR`, as written.
    pub frames: &'a [String],
    /// The names in `[pipeline] inputs`.
    pub declared: &'a [String],
    /// `--output DIR`: the root of the per-frame folders (default: the
    /// pipeline's output folder).
    pub output: Option<&'a Path>,
    /// Print the summary as JSON.
    pub json: bool,
    /// Print the per-node profile over every frame done.
    pub profile: bool,
    /// Print errors only.
    pub quiet: bool,
    /// Print every frame and the buffer pool's counters.
    pub verbose: bool,
    /// Colour in diagnostics.
    pub color: bool,
}

/// Compares names the way people count: runs of digits by their value, the
/// rest character by character (`frame2` < `frame10` < `frame10b`).
pub fn natural_cmp(a: &str, b: &str) -> CmpOrdering {
    let (mut x, mut y) = (a.as_bytes(), b.as_bytes());
    loop {
        match (x.first(), y.first()) {
            (None, None) => return a.cmp(b),
            (None, Some(_)) => return CmpOrdering::Less,
            (Some(_), None) => return CmpOrdering::Greater,
            (Some(c), Some(d)) if c.is_ascii_digit() && d.is_ascii_digit() => {
                let dx = x.iter().take_while(|c| c.is_ascii_digit()).count();
                let dy = y.iter().take_while(|c| c.is_ascii_digit()).count();
                let trim = |s: &[u8]| -> usize { s.iter().take_while(|&&c| c == b'0').count() };
                let (nx, ny) = (&x[trim(&x[..dx])..dx], &y[trim(&y[..dy])..dy]);
                let by_value = nx.len().cmp(&ny.len()).then_with(|| nx.cmp(ny));
                if by_value != CmpOrdering::Equal {
                    return by_value;
                }
                x = &x[dx..];
                y = &y[dy..];
            }
            (Some(c), Some(d)) => {
                if c != d {
                    return c.cmp(d);
                }
                x = &x[1..];
                y = &y[1..];
            }
        }
    }
}

/// The image files of `dir`, in natural name order (hidden files, such as
/// the temporary files of atomic writes, are skipped).
pub fn list_frames(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let entries = std::fs::read_dir(dir).map_err(|e| format!("cannot list {}: {e}", dir.display()))?;
    let mut files: Vec<(String, PathBuf)> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .filter_map(|p| {
            let name = p.file_name()?.to_str()?.to_string();
            let ext = p.extension()?.to_str()?.to_ascii_lowercase();
            (!name.starts_with('.') && IMAGE_EXTENSIONS.contains(&ext.as_str())).then_some((name, p))
        })
        .collect();
    files.sort_by(|a, b| natural_cmp(&a.0, &b.0));
    if files.is_empty() {
        return Err(format!(
            "{} holds no image files (.{})",
            dir.display(),
            IMAGE_EXTENSIONS.join(", .")
        ));
    }
    Ok(files.into_iter().map(|(_, p)| p).collect())
}

/// Binds each `--frames [NAME=]DIR` to a declared input.
pub fn bind(
    specs: &[String],
    declared: &[String],
    fixed: &[String],
) -> Result<Vec<(String, PathBuf)>, String> {
    let mut out: Vec<(String, PathBuf)> = Vec::new();
    for spec in specs {
        let (name, dir) = match spec.split_once('=') {
            Some((n, d)) if declared.iter().any(|x| x == n) => (n.to_string(), d.to_string()),
            _ if declared.len() == 1 => (declared[0].clone(), spec.clone()),
            _ if declared.is_empty() => {
                return Err(
                    "--frames needs a named input: declare it in [pipeline] as inputs = { image = \"node.port\" }"
                        .to_string(),
                )
            }
            _ => {
                return Err(format!(
                    "--frames {spec}: the pipeline has several inputs ({}); write --frames NAME=DIR",
                    declared.join(", ")
                ))
            }
        };
        if out.iter().any(|(n, _)| *n == name) {
            return Err(format!("--frames binds input `{name}` twice"));
        }
        if fixed
            .iter()
            .any(|f| f.split_once('=').is_some_and(|(n, _)| n == name))
        {
            return Err(format!("input `{name}` is given both by --frames and by --input"));
        }
        out.push((name, PathBuf::from(dir)));
    }
    Ok(out)
}

/// The folder name of frame `index` (0-based) of `count`.
fn frame_name(index: usize, count: usize, file: &Path) -> String {
    let width = count.to_string().len().max(5);
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().replace(['/', '\\'], "_"))
        .unwrap_or_default();
    format!("{:0width$}-{stem}", index + 1)
}

/// The validated graph with what changes from frame to frame located.
struct Template {
    graph: Graph,
    /// The node and parameter of each bound input's file.
    inputs: Vec<(usize, usize)>,
    /// Output-path parameters below the output root, relative to it.
    outputs: Vec<(usize, usize, PathBuf)>,
    root: PathBuf,
}

impl Template {
    fn new(graph: Graph, bound: &[(String, PathBuf)], root: PathBuf) -> Result<Template, String> {
        let param = |node: usize, name: &str| graph.nodes[node].params.iter().position(|(n, _)| n == name);
        let mut inputs = Vec::new();
        for (name, _) in bound {
            let id = format!("input_{name}");
            let node = graph
                .nodes
                .iter()
                .position(|n| n.id == id)
                .and_then(|i| Some((i, param(i, "path")?)))
                .ok_or_else(|| format!("input `{name}` has no reader node `{id}` after validation"))?;
            inputs.push(node);
        }
        let mut outputs = Vec::new();
        for (i, node) in graph.nodes.iter().enumerate() {
            for spec in &node.op.schema.params {
                if spec.ty != ParamType::OutputPath {
                    continue;
                }
                let Some(p) = param(i, &spec.name) else { continue };
                if let Some(rel) = node.params[p]
                    .1
                    .as_str()
                    .and_then(|s| Path::new(s).strip_prefix(&root).ok())
                {
                    outputs.push((i, p, rel.to_path_buf()));
                }
            }
        }
        Ok(Template {
            graph,
            inputs,
            outputs,
            root,
        })
    }

    /// The graph of one frame: its files in, its folder out.
    fn frame(&self, files: &[PathBuf], folder: &str) -> Graph {
        let mut g = self.graph.clone();
        for (&(node, param), file) in self.inputs.iter().zip(files) {
            g.nodes[node].params[param].1 = Value::Str(file.to_string_lossy().into_owned());
        }
        let dir = self.root.join(folder);
        for (node, param, rel) in &self.outputs {
            g.nodes[*node].params[*param].1 = Value::Str(dir.join(rel).to_string_lossy().into_owned());
        }
        g.output_dir = dir;
        g
    }
}

fn absolute(p: &Path) -> PathBuf {
    mmpipe_host::validate::clean(&std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf()))
}

/// What became of one frame.
#[derive(Debug)]
enum Outcome {
    Done { files: Vec<PathBuf> },
    Failed(String),
    NotRun,
}

#[derive(Debug)]
struct Frame {
    name: String,
    files: Vec<PathBuf>,
    outcome: Outcome,
    wall: Duration,
    buffers: PoolStats,
}

/// Ctrl-C: first stop after the current frame, then stop the current frame
/// (between operators), then quit.
fn handle_interrupts(rt: &Runtime) -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    let presses = AtomicU8::new(0);
    let (flag, cancel) = (stop.clone(), rt.cancel.clone());
    let _ = ctrlc::set_handler(move || match presses.fetch_add(1, Ordering::SeqCst) {
        0 => {
            flag.store(true, Ordering::SeqCst);
            eprintln!("\ninterrupted: stopping after the current frame (Ctrl-C again to stop it now)");
        }
        1 => {
            cancel.store(true, Ordering::SeqCst);
            eprintln!("\ninterrupted: finishing running operators (Ctrl-C again to quit at once)");
        }
        _ => std::process::exit(130),
    });
    stop
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn mib(bytes: u64) -> f64 {
    bytes as f64 / (1024.0 * 1024.0)
}

/// The `-v` line about buffer reuse.
pub fn pool_line(s: &PoolStats) -> String {
    format!(
        "buffers: {} allocated ({:.1} MiB), {} reused ({:.1} MiB, {:.0}%); pool holds {} idle ({:.1} MiB, peak {:.1} MiB, limit {:.0} MiB)",
        s.allocated,
        mib(s.allocated_bytes),
        s.reused,
        mib(s.reused_bytes),
        s.reuse_percent(),
        s.idle_buffers,
        mib(s.idle_bytes as u64),
        mib(s.peak_idle_bytes as u64),
        mib(s.limit as u64),
    )
}

fn pool_json(s: &PoolStats) -> serde_json::Value {
    serde_json::json!({
        "allocated": s.allocated,
        "reused": s.reused,
        "allocated_bytes": s.allocated_bytes,
        "reused_bytes": s.reused_bytes,
        "kept": s.kept,
        "released": s.released,
        "idle_buffers": s.idle_buffers,
        "idle_bytes": s.idle_bytes,
        "peak_idle_bytes": s.peak_idle_bytes,
        "limit": s.limit,
    })
}

/// Runs a sequence.
pub fn run(req: &FramesRequest<'_>, registry: &Registry, rt: &Runtime) -> ExitCode {
    let bound = match bind(req.frames, req.declared, &req.base.inputs) {
        Ok(b) => b,
        Err(e) => return report::usage_error(&e),
    };
    let mut lists = Vec::with_capacity(bound.len());
    for (name, dir) in &bound {
        match list_frames(dir) {
            Ok(files) => lists.push(files.into_iter().map(|f| absolute(&f)).collect::<Vec<_>>()),
            Err(e) => return report::usage_error(&format!("--frames {name}: {e}")),
        }
    }
    let count = lists[0].len();
    if let Some(((name, dir), list)) = bound.iter().zip(&lists).find(|(_, l)| l.len() != count) {
        return report::usage_error(&format!(
            "--frames {name}={} has {} frames, but {}={} has {count}",
            dir.display(),
            list.len(),
            bound[0].0,
            bound[0].1.display()
        ));
    }
    // Validate once, on the first frame.
    let mut options = req.base.clone();
    if let Some(out) = req.output {
        options.output_dir = Some(out.to_path_buf());
    }
    for ((name, _), list) in bound.iter().zip(&lists) {
        options.inputs.push(format!("{name}={}", list[0].display()));
    }
    let checked = load_file(req.file, &options, registry);
    eprint!(
        "{}",
        mmpipe_host::diagnostic::render(&checked.problems, &checked.sources, req.color)
    );
    let Some(graph) = checked.graph else {
        return report::invalid(&checked.problems);
    };
    let root = graph.output_dir.clone();
    let template = match Template::new(graph, &bound, root.clone()) {
        Ok(t) => t,
        Err(e) => return report::usage_error(&e),
    };
    let stop = handle_interrupts(rt);
    let pool = BufferPool::global();
    let pool_start = pool.stats();
    let bar = if req.quiet || req.json || req.verbose {
        indicatif::ProgressBar::hidden()
    } else {
        let bar = indicatif::ProgressBar::new(count as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} frames, {per_sec}, {elapsed} {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    };
    let started = Instant::now();
    let mut frames: Vec<Frame> = Vec::with_capacity(count);
    let mut profile = FramesProfile::default();
    for index in 0..count {
        let files: Vec<PathBuf> = lists.iter().map(|l| l[index].clone()).collect();
        let name = frame_name(index, count, &files[0]);
        if stop.load(Ordering::SeqCst) || rt.cancel.load(Ordering::SeqCst) {
            frames.push(Frame {
                name,
                files,
                outcome: Outcome::NotRun,
                wall: Duration::ZERO,
                buffers: PoolStats::default(),
            });
            continue;
        }
        let graph = template.frame(&files, &name);
        let before = pool.stats();
        let t0 = Instant::now();
        let result = rt.run(&graph);
        let wall = t0.elapsed();
        let outcome = match result {
            Ok(out) => {
                let files = out.files.clone();
                if req.profile {
                    profile.add(&out);
                }
                Outcome::Done { files }
            }
            Err(errors) if errors.iter().any(|e| matches!(e, RunError::Cancelled)) => Outcome::NotRun,
            Err(errors) => Outcome::Failed(
                errors
                    .iter()
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
                    .join("; "),
            ),
        };
        // The frame's images are back in the pool by now.
        let buffers = pool.stats().since(&before);
        if let Outcome::Failed(reason) = &outcome {
            bar.suspend(|| eprintln!("error: frame {name} ({}): {reason}", files[0].display()));
        } else if req.verbose && !req.json {
            let what = match &outcome {
                Outcome::Done { files } => format!("{} files", files.len()),
                _ => "not run".to_string(),
            };
            eprintln!(
                "frame {name}: {:.3} ms, {what}; buffers {} allocated, {} reused",
                ms(wall),
                buffers.allocated,
                buffers.reused
            );
        }
        bar.inc(1);
        frames.push(Frame {
            name,
            files,
            outcome,
            wall,
            buffers,
        });
    }
    let total = started.elapsed();
    bar.finish_and_clear();
    let buffers = pool.stats().since(&pool_start);
    let done: Vec<&Frame> = frames
        .iter()
        .filter(|f| matches!(f.outcome, Outcome::Done { .. }))
        .collect();
    let failed: Vec<&Frame> = frames
        .iter()
        .filter(|f| matches!(f.outcome, Outcome::Failed(_)))
        .collect();
    let not_run = frames
        .iter()
        .filter(|f| matches!(f.outcome, Outcome::NotRun))
        .count();
    let mut walls: Vec<Duration> = done.iter().map(|f| f.wall).collect();
    walls.sort();
    let mean = if walls.is_empty() {
        Duration::ZERO
    } else {
        walls.iter().sum::<Duration>() / walls.len() as u32
    };
    let median = median(&walls);
    let fps = done.len() as f64 / total.as_secs_f64().max(1e-9);
    let written: usize = done
        .iter()
        .map(|f| match &f.outcome {
            Outcome::Done { files } => files.len(),
            _ => 0,
        })
        .sum();
    if req.json {
        let list: Vec<serde_json::Value> = frames
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let (status, files, error) = match &f.outcome {
                    Outcome::Done { files } => (
                        "done",
                        files.iter().map(|p| p.display().to_string()).collect(),
                        None,
                    ),
                    Outcome::Failed(e) => ("failed", Vec::new(), Some(e.clone())),
                    Outcome::NotRun => ("not_run", Vec::new(), None),
                };
                let inputs: serde_json::Map<String, serde_json::Value> = bound
                    .iter()
                    .zip(&f.files)
                    .map(|((n, _), p)| (n.clone(), p.display().to_string().into()))
                    .collect();
                serde_json::json!({
                    "index": i + 1,
                    "name": f.name,
                    "inputs": inputs,
                    "status": status,
                    "wall_ms": ms(f.wall),
                    "files": files,
                    "error": error,
                    "buffers": { "allocated": f.buffers.allocated, "reused": f.buffers.reused },
                })
            })
            .collect();
        let summary = serde_json::json!({
            "ok": failed.is_empty() && not_run == 0,
            "output": root.display().to_string(),
            "frames": list,
            "total": frames.len(),
            "done": done.len(),
            "failed": failed.len(),
            "not_run": not_run,
            "files": written,
            "total_ms": ms(total),
            "fps": fps,
            "mean_ms": ms(mean),
            "median_ms": ms(median),
            "threads": rt.threads(),
            "buffers": pool_json(&buffers),
        });
        println!("{summary}");
    } else {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "frames: {} of {} done ({written} files in {}), {} failed, {not_run} not run",
            done.len(),
            frames.len(),
            report::display_path(&root),
            failed.len()
        );
        if !failed.is_empty() {
            let names: Vec<&str> = failed.iter().map(|f| f.name.as_str()).collect();
            let _ = writeln!(s, "failed: {}", names.join(", "));
        }
        let _ = writeln!(
            s,
            "time: {:.3} s, {fps:.2} frames/s; per frame mean {:.3} ms, median {:.3} ms ({} thread{})",
            total.as_secs_f64(),
            ms(mean),
            ms(median),
            rt.threads(),
            if rt.threads() == 1 { "" } else { "s" }
        );
        print!("{s}");
        if req.verbose {
            eprintln!("{}", pool_line(&buffers));
        }
    }
    if profile.frames > 0 {
        eprint!("{}", profile.table(rt.threads()));
    }
    if failed.is_empty() && not_run == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(crate::EXIT_RUN_FAILED)
    }
}

/// The median of sorted durations (the mean of the middle two for an even
/// count; zero for none): the sequence summary's and the profile's.
fn median(sorted: &[Duration]) -> Duration {
    let n = sorted.len();
    match n {
        0 => Duration::ZERO,
        _ if n % 2 == 1 => sorted[n / 2],
        _ => (sorted[n / 2 - 1] + sorted[n / 2]) / 2,
    }
}

/// Per-node wall times over the frames of a sequence, for `--profile`:
/// a robot's loop cares about the typical and the worst frame of each
/// node, not about one frame.
#[derive(Debug, Default)]
struct FramesProfile {
    /// Frames added.
    frames: usize,
    /// Sum of the frames' run times.
    total: Duration,
    /// Per node, in first-seen order: its operator and its wall time in
    /// every frame.
    nodes: Vec<(String, String, Vec<Duration>)>,
}

impl FramesProfile {
    fn add(&mut self, out: &RunOutput) {
        self.frames += 1;
        self.total += out.total;
        for t in &out.timings {
            match self.nodes.iter_mut().find(|(node, _, _)| *node == t.node) {
                Some((_, _, walls)) => walls.push(t.wall),
                None => self.nodes.push((t.node.clone(), t.op.clone(), vec![t.wall])),
            }
        }
    }

    /// The table: per node the median (as the sequence summary takes it),
    /// 95th percentile (nearest rank) and
    /// largest wall time, and its share of all the frames' time; slowest
    /// median first.
    fn table(&self, threads: usize) -> String {
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        let mut rows: Vec<(&str, &str, f64, f64, f64, f64)> = self
            .nodes
            .iter()
            .map(|(node, op, walls)| {
                let mut sorted = walls.clone();
                sorted.sort();
                // Nearest rank.
                let p95 = sorted[((0.95 * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1];
                let sum: Duration = sorted.iter().sum();
                let share = 100.0 * sum.as_secs_f64() / self.total.as_secs_f64().max(1e-9);
                (
                    node.as_str(),
                    op.as_str(),
                    ms(median(&sorted)),
                    ms(p95),
                    ms(*sorted.last().expect("one frame at least")),
                    share,
                )
            })
            .collect();
        rows.sort_by(|a, b| b.2.total_cmp(&a.2).then_with(|| a.0.cmp(b.0)));
        let width = rows.iter().map(|r| r.0.len()).max().unwrap_or(4).max(4);
        let op_width = rows.iter().map(|r| r.1.len()).max().unwrap_or(2).max(2);
        let mut s = String::new();
        let _ = writeln!(
            s,
            "profile over {} frame{}:",
            self.frames,
            if self.frames == 1 { "" } else { "s" }
        );
        let _ = writeln!(
            s,
            "{:<width$}  {:<op_width$}  {:>10}  {:>10}  {:>10}  {:>6}",
            "node", "op", "median ms", "p95 ms", "max ms", "%"
        );
        for (node, op, median, p95, max, share) in rows {
            let _ = writeln!(
                s,
                "{node:<width$}  {op:<op_width$}  {median:>10.3}  {p95:>10.3}  {max:>10.3}  {share:>5.1}%"
            );
        }
        let _ = writeln!(
            s,
            "total {:.3} ms over the frames on {threads} thread{}",
            ms(self.total),
            if threads == 1 { "" } else { "s" }
        );
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_sort_naturally() {
        let mut names = vec![
            "frame10.png",
            "frame2.png",
            "frame1.png",
            "frame02b.png",
            "a.png",
            "frame002.png",
        ];
        names.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(
            names,
            [
                "a.png",
                "frame1.png",
                "frame002.png",
                "frame2.png",
                "frame02b.png",
                "frame10.png"
            ]
        );
        assert_eq!(natural_cmp("x9", "x10"), CmpOrdering::Less);
        assert_eq!(natural_cmp("x10", "x10"), CmpOrdering::Equal);
    }

    #[test]
    fn frames_bind_to_declared_inputs() {
        let one = ["image".to_string()];
        let two = ["image".to_string(), "ideal".to_string()];
        assert_eq!(
            bind(&["d".into()], &one, &[]).unwrap(),
            [("image".into(), "d".into())]
        );
        assert_eq!(
            bind(&["ideal=m".into(), "image=d".into()], &two, &[]).unwrap(),
            [("ideal".into(), "m".into()), ("image".into(), "d".into())]
        );
        assert!(bind(&["d".into()], &two, &[]).unwrap_err().contains("NAME=DIR"));
        assert!(bind(&["d".into()], &[], &[]).is_err());
        assert!(bind(&["d".into()], &one, &["image=x.png".into()]).is_err());
        assert!(bind(&["image=a".into(), "image=b".into()], &two, &[]).is_err());
    }

    #[test]
    fn frame_folders_keep_the_order() {
        assert_eq!(frame_name(0, 3, Path::new("/x/f2.png")), "00001-f2");
        assert_eq!(frame_name(99_998, 123_456, Path::new("f.png")), "099999-f");
    }
}
