//! Printing results and failures for people.

use crate::{EXIT_INVALID, EXIT_RUN_FAILED};
use mmpipe_host::{Problem, RunError};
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

/// Writes `bytes` to `path` atomically (never a half-written file), saying
/// so unless `quiet`; on failure, says why and gives the run-failed exit
/// code.
pub fn write_output(path: &Path, bytes: &[u8], quiet: bool) -> Result<(), ExitCode> {
    if let Err(e) = mmpipe_host::atomic::write_atomic(path, bytes) {
        eprintln!("error: cannot write {}: {e}", path.display());
        return Err(ExitCode::from(EXIT_RUN_FAILED));
    }
    if !quiet {
        eprintln!("wrote {}", display_path(path));
    }
    Ok(())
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
