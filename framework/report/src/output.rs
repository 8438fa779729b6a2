//! One run's output for people and scripts: the `--profile` table of its nodes and
//! the `--json` document of its files, timings and sweep.

use mmpipe_host::schema_json::value_to_json;
use mmpipe_host::RunOutput;
use std::fmt::Write as _;
use std::time::Duration;

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// The `--profile` table: per node wall time, share and a bar, slowest
/// first, then the total on `threads` threads and the peak image memory.
pub fn profile_table(out: &RunOutput, threads: usize) -> String {
    let mut s = String::new();
    let total = out.total.as_secs_f64().max(1e-9);
    let width = out.timings.iter().map(|t| t.node.len()).max().unwrap_or(4).max(4);
    let op_width = out.timings.iter().map(|t| t.op.len()).max().unwrap_or(2).max(2);
    let _ = writeln!(
        s,
        "{:<width$}  {:<op_width$}  {:>10}  {:>6}  {:>6}",
        "node", "op", "wall ms", "%", "thread"
    );
    let mut rows: Vec<_> = out.timings.iter().collect();
    rows.sort_by_key(|t| std::cmp::Reverse(t.wall));
    for t in rows {
        let ms = t.wall.as_secs_f64() * 1e3;
        let share = 100.0 * t.wall.as_secs_f64() / total;
        let bar = "█".repeat(((share / 5.0).round() as usize).min(20));
        let thread = t.thread.map(|i| i.to_string()).unwrap_or_else(|| "-".into());
        let _ = writeln!(
            s,
            "{:<width$}  {:<op_width$}  {ms:>10.3}  {share:>5.1}%  {thread:>6}  {bar}",
            t.node, t.op
        );
    }
    let _ = writeln!(
        s,
        "total {:.3} ms on {threads} thread{}; peak image memory {:.1} MiB",
        total * 1e3,
        if threads == 1 { "" } else { "s" },
        out.peak_image_bytes as f64 / (1024.0 * 1024.0)
    );
    s
}

/// The `--json` document of a successful run: `ok`, the files written,
/// timings, peak image memory and the sweep's trials.
pub fn json(out: &RunOutput) -> serde_json::Value {
    let sweep = out.sweep.as_ref().map(|s| {
        serde_json::json!({
            "column": s.column,
            "metric": s.metric,
            "best": s.best,
            // `"lowest"`/`"highest"` when the best value is an end of the
            // values tried, else null.
            "edge": s.edge().map(|e| e.side.name()),
            "trials": s.trials.iter().map(|t| serde_json::json!({
                "value": value_to_json(&t.value),
                "metric": t.metric,
                "error": t.error,
                "wall_ms": ms(t.wall),
                "columns": s.columns.iter().zip(&t.columns).map(|(name, v)| (
                    name.clone(),
                    v.as_ref().map_or(serde_json::Value::Null, value_to_json),
                )).collect::<serde_json::Map<_, _>>(),
            })).collect::<Vec<_>>(),
        })
    });
    serde_json::json!({
        "ok": true,
        "files": out.files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
        "total_ms": ms(out.total),
        "peak_image_bytes": out.peak_image_bytes,
        "timings": out.timings.iter().map(|t| serde_json::json!({"node": t.node, "op": t.op, "wall_ms": ms(t.wall)})).collect::<Vec<_>>(),
        "sweep": sweep,
    })
}
