//! Sequences: a pipeline run on every image of one folder per named input,
//! in order, one frame after another, the way a robot's camera delivers
//! them, with the time of every frame.
//!
//! Unlike a batch, frames are never run side by side: frame `n + 1` starts
//! when frame `n` is done, so results come out in order and the time per
//! frame is the latency a consumer of the sequence sees (each frame's own
//! independent nodes still run in parallel on the one pool). The pipeline is
//! validated once, by the caller, on the first frame
//! ([`Sequence::first_inputs`]); every later frame runs a copy of the
//! validated graph with its input paths and output folder swapped, so a
//! frame costs its operators and nothing else, and the image buffers freed
//! by one frame are reused by the next (see [`crate::pool`]).
//!
//! Frames are the image files of each folder in natural name order
//! (`frame2` before `frame10`). Each frame writes into
//! `<output>/<NNNNN>-<name>/`, numbered so that a plain listing shows the
//! frames in order. A failed frame is reported and the sequence goes on.
//! Setting [`FramesOptions::stop`] stops after the current frame; setting
//! the runtime's `cancel` flag stops the current frame between operators
//! (files are written atomically either way).

use crate::exec::{RunError, Runtime};
use crate::graph::Graph;
use crate::modes::progress::{OnProgress, Progress};
use crate::outcome::NodeTiming;
use crate::pool::{BufferPool, PoolStats};
use crate::sweep::SweepSink;
use mmpipe_plugin_api::{ParamType, Value};
use std::cmp::Ordering as CmpOrdering;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Extensions `load` reads (the io plugin's list), lower case.
pub const IMAGE_EXTENSIONS: &[&str] = &[
    "png", "jpg", "jpeg", "pgm", "pnm", "ppm", "pbm", "pam", "tif", "tiff", "npy",
];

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

/// The folder name of frame `index` (0-based) of `count`, named after the
/// first input's file.
pub fn frame_name(index: usize, count: usize, file: &Path) -> String {
    let width = count.to_string().len().max(5);
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().replace(['/', '\\'], "_"))
        .unwrap_or_default();
    format!("{:0width$}-{stem}", index + 1)
}

/// Why a set of folders is not a sequence.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SequenceError {
    /// An input's folder cannot be listed or holds no image.
    #[error("{input}: {reason}")]
    Unlisted {
        /// The input.
        input: String,
        /// Why ([`list_frames`]'s message).
        reason: String,
    },
    /// An input's sequence is not as long as the first input's.
    #[error("{input}={} has {frames} frames, but {first}={} has {first_frames}", dir.display(), first_dir.display())]
    Lengths {
        /// The input.
        input: String,
        /// Its folder.
        dir: PathBuf,
        /// Its frames.
        frames: usize,
        /// The first input.
        first: String,
        /// The first input's folder.
        first_dir: PathBuf,
        /// The first input's frames.
        first_frames: usize,
    },
}

/// The frames of each bound input: absolute image paths, all sequences of
/// one length.
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    inputs: Vec<(String, Vec<PathBuf>)>,
}

fn absolute(p: &Path) -> PathBuf {
    crate::validate::clean(&std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf()))
}

impl Sequence {
    /// Lists the folder of each `(input, folder)`.
    pub fn list(bound: &[(String, PathBuf)]) -> Result<Sequence, SequenceError> {
        let mut inputs = Vec::with_capacity(bound.len());
        for (name, dir) in bound {
            let files = list_frames(dir).map_err(|reason| SequenceError::Unlisted {
                input: name.clone(),
                reason,
            })?;
            inputs.push((
                name.clone(),
                files.iter().map(|f| absolute(f)).collect::<Vec<_>>(),
            ));
        }
        let count = inputs.first().map_or(0, |(_, l)| l.len());
        if let Some(((name, dir), (_, list))) = bound.iter().zip(&inputs).find(|(_, (_, l))| l.len() != count)
        {
            return Err(SequenceError::Lengths {
                input: name.clone(),
                dir: dir.clone(),
                frames: list.len(),
                first: bound[0].0.clone(),
                first_dir: bound[0].1.clone(),
                first_frames: count,
            });
        }
        Ok(Sequence { inputs })
    }

    /// Frames in the sequence.
    pub fn len(&self) -> usize {
        self.inputs.first().map_or(0, |(_, l)| l.len())
    }

    /// Whether there is no frame.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The bound inputs' names.
    pub fn names(&self) -> Vec<String> {
        self.inputs.iter().map(|(n, _)| n.clone()).collect()
    }

    /// The files of frame `index`, one per bound input.
    pub fn files(&self, index: usize) -> Vec<PathBuf> {
        self.inputs.iter().map(|(_, l)| l[index].clone()).collect()
    }

    /// The first frame's files as `NAME=FILE` inputs
    /// ([`LoadOptions::inputs`](crate::validate::LoadOptions::inputs)), to
    /// validate the pipeline on.
    pub fn first_inputs(&self) -> Vec<String> {
        self.inputs
            .iter()
            .filter_map(|(n, l)| Some(format!("{n}={}", l.first()?.display())))
            .collect()
    }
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
    fn new(graph: Graph, names: &[String]) -> Result<Template, String> {
        let root = graph.output_dir.clone();
        let param = |node: usize, name: &str| graph.nodes[node].params.iter().position(|(n, _)| n == name);
        let mut inputs = Vec::new();
        for name in names {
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

/// How a sequence is run.
#[derive(Debug, Clone, Default)]
pub struct FramesOptions {
    /// Set to stop after the current frame; the frames left are not run.
    pub stop: Arc<AtomicBool>,
}

/// What became of one frame.
#[derive(Debug, Clone)]
pub enum FrameOutcome {
    /// The frame's run succeeded.
    Done {
        /// Files written, in the order written.
        files: Vec<PathBuf>,
        /// Its nodes' timings.
        timings: Vec<NodeTiming>,
        /// The run's own wall time ([`RunOutput::total`](crate::outcome::RunOutput::total)).
        run_time: Duration,
    },
    /// The run failed; why, as one line.
    Failed(String),
    /// Stopped or cancelled before it finished.
    NotRun,
}

/// One frame's result.
#[derive(Debug, Clone)]
pub struct FrameResult {
    /// Position in the sequence (0-based).
    pub index: usize,
    /// Its folder's name ([`frame_name`]).
    pub name: String,
    /// Its files, one per bound input.
    pub inputs: Vec<PathBuf>,
    /// What became of it.
    pub outcome: FrameOutcome,
    /// Wall time of the frame (zero when not run).
    pub wall: Duration,
    /// Buffer pool counters of the frame alone.
    pub buffers: PoolStats,
}

impl FrameResult {
    /// The files it wrote (none unless done).
    pub fn files(&self) -> &[PathBuf] {
        match &self.outcome {
            FrameOutcome::Done { files, .. } => files,
            _ => &[],
        }
    }
}

/// Everything a sequence did.
#[derive(Debug, Clone)]
pub struct FramesReport {
    /// The root of the frames' folders.
    pub output: PathBuf,
    /// The bound inputs' names, in the order of [`FrameResult::inputs`].
    pub inputs: Vec<String>,
    /// Every frame, in order.
    pub frames: Vec<FrameResult>,
    /// Wall time of the whole sequence.
    pub total: Duration,
    /// The runtime's worker threads.
    pub threads: usize,
    /// Buffer pool counters of the whole sequence.
    pub buffers: PoolStats,
}

/// Per-node wall times over the frames done, for `--profile`: a robot's
/// loop cares about the typical and the worst frame of each node, not
/// about one frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FramesProfile {
    /// Frames done.
    pub frames: usize,
    /// Sum of their runs' wall times.
    pub total: Duration,
    /// One row per node, slowest median first (ties by node id).
    pub nodes: Vec<NodeProfile>,
}

/// One node's times over the frames.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeProfile {
    /// Node id.
    pub node: String,
    /// Operator name.
    pub op: String,
    /// Median wall time (as [`FramesReport::median`] takes it).
    pub median: Duration,
    /// 95th percentile (nearest rank).
    pub p95: Duration,
    /// Largest wall time.
    pub max: Duration,
    /// Its share of all the frames' run time, in percent.
    pub share: f64,
}

/// The median of sorted durations (the mean of the middle two for an even
/// count; zero for none).
fn median(sorted: &[Duration]) -> Duration {
    let n = sorted.len();
    match n {
        0 => Duration::ZERO,
        _ if n % 2 == 1 => sorted[n / 2],
        _ => (sorted[n / 2 - 1] + sorted[n / 2]) / 2,
    }
}

impl FramesReport {
    fn done_frames(&self) -> impl Iterator<Item = &FrameResult> {
        self.frames
            .iter()
            .filter(|f| matches!(f.outcome, FrameOutcome::Done { .. }))
    }

    /// Frames done.
    pub fn done(&self) -> usize {
        self.done_frames().count()
    }

    /// The frames that failed.
    pub fn failed(&self) -> Vec<&FrameResult> {
        self.frames
            .iter()
            .filter(|f| matches!(f.outcome, FrameOutcome::Failed(_)))
            .collect()
    }

    /// Frames not run.
    pub fn not_run(&self) -> usize {
        self.frames
            .iter()
            .filter(|f| matches!(f.outcome, FrameOutcome::NotRun))
            .count()
    }

    /// Files written by the frames done.
    pub fn files(&self) -> usize {
        self.done_frames().map(|f| f.files().len()).sum()
    }

    /// Whether every frame was done.
    pub fn ok(&self) -> bool {
        self.done() == self.frames.len()
    }

    fn sorted_walls(&self) -> Vec<Duration> {
        let mut walls: Vec<Duration> = self.done_frames().map(|f| f.wall).collect();
        walls.sort();
        walls
    }

    /// Mean wall time of the frames done (zero for none).
    pub fn mean(&self) -> Duration {
        let walls = self.sorted_walls();
        if walls.is_empty() {
            Duration::ZERO
        } else {
            walls.iter().sum::<Duration>() / walls.len() as u32
        }
    }

    /// Median wall time of the frames done (the mean of the middle two for
    /// an even count; zero for none).
    pub fn median(&self) -> Duration {
        median(&self.sorted_walls())
    }

    /// Frames done per second of the whole sequence.
    pub fn fps(&self) -> f64 {
        self.done() as f64 / self.total.as_secs_f64().max(1e-9)
    }

    /// Per-node times over the frames done.
    pub fn profile(&self) -> FramesProfile {
        let mut frames = 0;
        let mut total = Duration::ZERO;
        // Per node, in first-seen order: its operator and its wall times.
        let mut nodes: Vec<(String, String, Vec<Duration>)> = Vec::new();
        for f in &self.frames {
            let FrameOutcome::Done {
                timings, run_time, ..
            } = &f.outcome
            else {
                continue;
            };
            frames += 1;
            total += *run_time;
            for t in timings {
                match nodes.iter_mut().find(|(node, _, _)| *node == t.node) {
                    Some((_, _, walls)) => walls.push(t.wall),
                    None => nodes.push((t.node.clone(), t.op.clone(), vec![t.wall])),
                }
            }
        }
        let mut rows: Vec<NodeProfile> = nodes
            .into_iter()
            .map(|(node, op, mut walls)| {
                walls.sort();
                let p95 = walls[((0.95 * walls.len() as f64).ceil() as usize).clamp(1, walls.len()) - 1];
                let sum: Duration = walls.iter().sum();
                NodeProfile {
                    share: 100.0 * sum.as_secs_f64() / total.as_secs_f64().max(1e-9),
                    median: median(&walls),
                    p95,
                    max: *walls.last().expect("one frame at least"),
                    node,
                    op,
                }
            })
            .collect();
        rows.sort_by(|a, b| b.median.cmp(&a.median).then_with(|| a.node.cmp(&b.node)));
        FramesProfile {
            frames,
            total,
            nodes: rows,
        }
    }
}

/// Runs `graph`, validated on the sequence's first frame (see the module
/// docs), on every frame; sweeps run with their writers through
/// `sweep_sink`. Fails before running anything when a bound input has no
/// reader node in the graph.
pub fn run(
    rt: &Runtime,
    graph: Graph,
    sequence: &Sequence,
    options: &FramesOptions,
    sweep_sink: &dyn SweepSink,
    progress: &mut OnProgress<'_, FrameResult>,
) -> Result<FramesReport, String> {
    let names = sequence.names();
    let template = Template::new(graph, &names)?;
    let count = sequence.len();
    let pool = BufferPool::global();
    let pool_start = pool.stats();
    progress(Progress::Start { total: count });
    let started = Instant::now();
    let mut frames: Vec<FrameResult> = Vec::with_capacity(count);
    for index in 0..count {
        let inputs = sequence.files(index);
        let name = frame_name(index, count, &inputs[0]);
        if options.stop.load(Ordering::SeqCst) || rt.cancel.load(Ordering::SeqCst) {
            frames.push(FrameResult {
                index,
                name,
                inputs,
                outcome: FrameOutcome::NotRun,
                wall: Duration::ZERO,
                buffers: PoolStats::default(),
            });
            continue;
        }
        progress(Progress::Item { index, name: &name });
        let graph = template.frame(&inputs, &name);
        let before = pool.stats();
        let t0 = Instant::now();
        let result = rt.run_with(&graph, sweep_sink);
        let wall = t0.elapsed();
        let outcome = match result {
            Ok(out) => FrameOutcome::Done {
                files: out.files,
                timings: out.timings,
                run_time: out.total,
            },
            Err(errors) if errors.iter().any(|e| matches!(e, RunError::Cancelled)) => FrameOutcome::NotRun,
            Err(errors) => FrameOutcome::Failed(
                errors
                    .iter()
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
                    .join("; "),
            ),
        };
        // The frame's images are back in the pool by now.
        let buffers = pool.stats().since(&before);
        let frame = FrameResult {
            index,
            name,
            inputs,
            outcome,
            wall,
            buffers,
        };
        progress(Progress::Done {
            index,
            result: &frame,
        });
        frames.push(frame);
    }
    let total = started.elapsed();
    Ok(FramesReport {
        output: template.root,
        inputs: names,
        frames,
        total,
        threads: rt.threads(),
        buffers: pool.stats().since(&pool_start),
    })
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
    fn frame_folders_keep_the_order() {
        assert_eq!(frame_name(0, 3, Path::new("/x/f2.png")), "00001-f2");
        assert_eq!(frame_name(99_998, 123_456, Path::new("f.png")), "099999-f");
    }

    #[test]
    fn the_profile_takes_median_p95_and_max_of_the_frames_done() {
        let ms = Duration::from_millis;
        let frame = |index: usize, walls: [u64; 2]| FrameResult {
            index,
            name: format!("{index}"),
            inputs: Vec::new(),
            outcome: FrameOutcome::Done {
                files: Vec::new(),
                timings: ["a", "b"]
                    .iter()
                    .zip(walls)
                    .map(|(node, w)| NodeTiming {
                        node: node.to_string(),
                        op: "op".into(),
                        wall: ms(w),
                        thread: None,
                        output_bytes: 0,
                    })
                    .collect(),
                run_time: ms(walls[0] + walls[1]),
            },
            wall: ms(walls[0] + walls[1]),
            buffers: PoolStats::default(),
        };
        let mut frames = vec![frame(0, [1, 10]), frame(1, [3, 20]), frame(2, [2, 30])];
        frames.push(FrameResult {
            outcome: FrameOutcome::NotRun,
            ..frame(3, [100, 100])
        });
        let report = FramesReport {
            output: PathBuf::new(),
            inputs: Vec::new(),
            frames,
            total: ms(70),
            threads: 1,
            buffers: PoolStats::default(),
        };
        assert_eq!((report.done(), report.not_run(), report.ok()), (3, 1, false));
        assert_eq!(report.median(), ms(23));
        let p = report.profile();
        assert_eq!((p.frames, p.total), (3, ms(66)));
        let names: Vec<&str> = p.nodes.iter().map(|n| n.node.as_str()).collect();
        assert_eq!(names, ["b", "a"]);
        assert_eq!(
            (p.nodes[1].median, p.nodes[1].p95, p.nodes[1].max),
            (ms(2), ms(3), ms(3))
        );
    }
}
