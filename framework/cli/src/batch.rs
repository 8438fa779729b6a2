//! Batches: `mmpipe run FILE --input GLOB_OR_INDEX_CSV --output DIR` runs
//! the pipeline once per input (`mmpipe_host::modes::batch`), with a
//! progress bar and a summary.
//!
//! Each input gets its own output folder `DIR/<name>/`. A failing input is
//! reported and the batch goes on. `--shard K/N` takes every N-th input
//! starting at the K-th, so array jobs split a batch over machines without
//! overlap. Ctrl-C (`handle_interrupts` in main) stops starting new work,
//! lets running operators finish, and the summary says what finished.

use crate::report;
use mmpipe_host::diagnostic::counted;
use mmpipe_host::modes::batch::{self, BatchOptions, Item, ItemOutcome, ItemResult};
use mmpipe_host::modes::Progress;
use mmpipe_host::{LoadOptions, Registry, Runtime};
use std::path::Path;
use std::process::ExitCode;

/// `K/N`.
pub fn parse_shard(text: &str) -> Result<(usize, usize), String> {
    let (k, n) = text
        .split_once('/')
        .ok_or_else(|| format!("--shard {text}: write K/N, e.g. 2/8"))?;
    let (k, n): (usize, usize) = (
        k.trim()
            .parse()
            .map_err(|_| format!("--shard {text}: K is not a number"))?,
        n.trim()
            .parse()
            .map_err(|_| format!("--shard {text}: N is not a number"))?,
    );
    if n == 0 || k == 0 || k > n {
        return Err(format!("--shard {text}: need 1 <= K <= N"));
    }
    Ok((k, n))
}

/// Runs a batch; `base` holds the `--set` overrides and named inputs shared
/// by every item.
pub fn run(
    file: &Path,
    base: &LoadOptions,
    items: Vec<Item>,
    output: &Path,
    registry: &Registry,
    rt: &Runtime,
    verbose: bool,
) -> ExitCode {
    let bar = indicatif::ProgressBar::new(items.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} inputs, {elapsed} elapsed, ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let options = BatchOptions {
        base: base.clone(),
        output: output.to_path_buf(),
    };
    let mut progress = |event: Progress<'_, ItemResult>| {
        if let Progress::Done { result, .. } = event {
            if let ItemOutcome::Failed(reason) = &result.outcome {
                bar.suspend(|| eprintln!("error: {}: {reason}", result.name));
            }
            bar.inc(1);
        }
    };
    let done = batch::run(
        rt,
        registry,
        &mmpipe_host::builder::PipelineSource::File(file.to_path_buf()),
        &items,
        &options,
        &mmpipe_report::SweepFiles,
        &mut progress,
    );
    bar.finish_and_clear();
    let failed = done.failed();
    println!(
        "batch: {} of {} done ({} in {}), {} failed, {} not run",
        done.done(),
        counted(done.items.len(), "input"),
        counted(done.files(), "file"),
        report::display_path(output),
        failed.len(),
        done.cancelled()
    );
    if verbose {
        // Every item and every operator inside it ran on the one pool.
        let threads = process_threads().map_or_else(|| "?".to_string(), |n| n.to_string());
        println!(
            "pool: {} workers; {} thread pool(s) created by this process; {threads} threads alive",
            rt.threads(),
            mmpipe_host::exec::pools_created()
        );
    }
    if !failed.is_empty() {
        println!("failed: {}", failed.join(", "));
    }
    let at_edge = done.at_edge();
    if let Some((_, first)) = at_edge.first() {
        let names: Vec<&str> = at_edge.iter().map(|(n, _)| *n).collect();
        eprintln!(
            "warning: in {} of {} the sweep chose an end of its range ({}); \
             for {}: {}",
            at_edge.len(),
            counted(done.done(), "input"),
            names.join(", "),
            names[0],
            first.message()
        );
    }
    if done.ok() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(crate::EXIT_RUN_FAILED)
    }
}

/// Threads of this process (Linux), to show that a batch runs on one pool.
fn process_threads() -> Option<usize> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("Threads:"))
        .and_then(|n| n.trim().parse().ok())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_are_checked() {
        assert_eq!(parse_shard("2/8"), Ok((2, 8)));
        assert!(parse_shard("0/8").is_err());
        assert!(parse_shard("9/8").is_err());
        assert!(parse_shard("x").is_err());
    }
}
