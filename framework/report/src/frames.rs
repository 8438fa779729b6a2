//! A sequence for people and scripts: the summary of `mmpipe run --frames`,
//! its `--json` document, the per-node profile over the frames, and the
//! buffer pool's counters.

use mmpipe_host::diagnostic::counted;
use mmpipe_host::modes::frames::{FrameOutcome, FramesProfile, FramesReport};
use mmpipe_host::PoolStats;
use std::fmt::Write as _;
use std::time::Duration;

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn mib(bytes: u64) -> f64 {
    bytes as f64 / (1024.0 * 1024.0)
}

/// The line about buffer reuse (`-v`).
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

/// The buffer pool's counters as JSON.
pub fn pool_json(s: &PoolStats) -> serde_json::Value {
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

/// The summary: frames done, failed and not run, files written (in
/// `output`, the output root as the reader should see it), the failed
/// frames' names, frames per second and the mean and median frame.
pub fn summary(report: &FramesReport, output: &str) -> String {
    let failed = report.failed();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "frames: {} of {} done ({} in {output}), {} failed, {} not run",
        report.done(),
        report.frames.len(),
        counted(report.files(), "file"),
        failed.len(),
        report.not_run()
    );
    if !failed.is_empty() {
        let names: Vec<&str> = failed.iter().map(|f| f.name.as_str()).collect();
        let _ = writeln!(s, "failed: {}", names.join(", "));
    }
    let _ = writeln!(
        s,
        "time: {:.3} s, {:.2} frames/s; per frame mean {:.3} ms, median {:.3} ms ({})",
        report.total.as_secs_f64(),
        report.fps(),
        ms(report.mean()),
        ms(report.median()),
        counted(report.threads, "thread")
    );
    s
}

/// The `--json` document: every frame (inputs, status, time, files, error,
/// buffers) and the summary.
pub fn json(report: &FramesReport) -> serde_json::Value {
    let list: Vec<serde_json::Value> = report
        .frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let (status, files, error) = match &f.outcome {
                FrameOutcome::Done { files, .. } => (
                    "done",
                    files.iter().map(|p| p.display().to_string()).collect(),
                    None,
                ),
                FrameOutcome::Failed(e) => ("failed", Vec::new(), Some(e.clone())),
                FrameOutcome::NotRun => ("not_run", Vec::new(), None),
            };
            let inputs: serde_json::Map<String, serde_json::Value> = report
                .inputs
                .iter()
                .zip(&f.inputs)
                .map(|(n, p)| (n.clone(), p.display().to_string().into()))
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
    serde_json::json!({
        "ok": report.ok(),
        "output": report.output.display().to_string(),
        "frames": list,
        "total": report.frames.len(),
        "done": report.done(),
        "failed": report.failed().len(),
        "not_run": report.not_run(),
        "files": report.files(),
        "total_ms": ms(report.total),
        "fps": report.fps(),
        "mean_ms": ms(report.mean()),
        "median_ms": ms(report.median()),
        "threads": report.threads,
        "buffers": pool_json(&report.buffers),
    })
}

/// The `--profile` table over the frames: per node the median, 95th
/// percentile and largest wall time and its share of all the frames'
/// time, slowest median first, then the total on `threads` threads.
pub fn profile_table(profile: &FramesProfile, threads: usize) -> String {
    let width = profile
        .nodes
        .iter()
        .map(|r| r.node.len())
        .max()
        .unwrap_or(4)
        .max(4);
    let op_width = profile.nodes.iter().map(|r| r.op.len()).max().unwrap_or(2).max(2);
    let mut s = String::new();
    let _ = writeln!(s, "profile over {}:", counted(profile.frames, "frame"));
    let _ = writeln!(
        s,
        "{:<width$}  {:<op_width$}  {:>10}  {:>10}  {:>10}  {:>6}",
        "node", "op", "median ms", "p95 ms", "max ms", "%"
    );
    for r in &profile.nodes {
        let _ = writeln!(
            s,
            "{:<width$}  {:<op_width$}  {:>10.3}  {:>10.3}  {:>10.3}  {:>5.1}%",
            r.node,
            r.op,
            ms(r.median),
            ms(r.p95),
            ms(r.max),
            r.share
        );
    }
    let _ = writeln!(
        s,
        "total {:.3} ms over the frames on {}",
        ms(profile.total),
        counted(threads, "thread")
    );
    s
}
