//! Printing results and failures for people.

use crate::{EXIT_INVALID, EXIT_RUN_FAILED};
use mmpipe_host::{Problem, RunError, RunOutput};
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::Path;
use std::process::ExitCode;

/// Colour only on a terminal, and never when `NO_COLOR` is set.
pub fn use_color() -> bool {
    std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty()) && std::io::stderr().is_terminal()
}

/// A path relative to the current folder when it lies below it.
pub fn display_path(path: &Path) -> String {
    std::env::current_dir()
        .ok()
        .and_then(|cwd| path.strip_prefix(cwd).ok().map(|p| p.display().to_string()))
        .unwrap_or_else(|| path.display().to_string())
}

/// Ends a command whose pipeline did not validate.
pub fn invalid(problems: &[Problem]) -> ExitCode {
    let errors = problems.iter().filter(|p| !p.warning).count();
    eprintln!(
        "error: the pipeline is invalid ({errors} error{}); nothing was run",
        if errors == 1 { "" } else { "s" }
    );
    ExitCode::from(EXIT_INVALID)
}

/// Ends a command whose run failed.
pub fn run_failed(errors: &[RunError]) -> ExitCode {
    for e in errors {
        eprintln!("error: {e}");
    }
    if errors.iter().any(|e| {
        matches!(
            e,
            RunError::Node {
                kind: mmpipe_plugin_api::ErrorKind::Limit,
                ..
            }
        )
    }) {
        eprintln!("help: raise the pixel limit with --max-pixels N if the image is meant to be that large");
    }
    eprintln!(
        "error: the run failed; files written before the failure are complete, nothing was half-written"
    );
    ExitCode::from(EXIT_RUN_FAILED)
}

/// The `--profile` table: per node wall time, share and a bar, then the total.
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

/// The exit code for a failed command line.
pub fn usage_error(message: &str) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(EXIT_INVALID)
}

/// `mmpipe validate --json`.
pub fn problems_json(file: &Path, checked: &mmpipe_host::Checked) -> serde_json::Value {
    let problems: Vec<serde_json::Value> = checked
        .problems
        .iter()
        .map(|p| {
            serde_json::json!({
                "code": p.code.as_str(),
                "severity": if p.warning { "warning" } else { "error" },
                "message": p.message,
                "location": p.labels.first().map(|(s, _)| checked.sources.location(*s)),
                "help": p.help,
            })
        })
        .collect();
    serde_json::json!({
        "file": file.display().to_string(),
        "ok": checked.graph.is_some(),
        "nodes": checked.graph.as_ref().map(|g| g.nodes.len()),
        "problems": problems,
    })
}

/// `mmpipe run --json`.
pub fn run_json(out: &RunOutput) -> serde_json::Value {
    let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
    let sweep = out.sweep.as_ref().map(|s| {
        serde_json::json!({
            "column": s.column,
            "metric": s.metric,
            "best": s.best,
            "trials": s.trials.iter().map(|t| serde_json::json!({
                "value": mmpipe_host::schema_json::value_to_json(&t.value),
                "metric": t.metric,
                "error": t.error,
                "wall_ms": ms(t.wall),
                "columns": s.columns.iter().zip(&t.columns).map(|(name, v)| (
                    name.clone(),
                    v.as_ref().map_or(serde_json::Value::Null, mmpipe_host::schema_json::value_to_json),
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
