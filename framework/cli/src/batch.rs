//! Batches: `mmpipe run FILE --input GLOB_OR_INDEX_CSV --output DIR` runs
//! the pipeline once per input, in parallel on the one thread pool, with a
//! progress bar and a summary.
//!
//! Each input gets its own output folder `DIR/<name>/`. A failing input is
//! reported and the batch goes on; the outputs of inputs that succeeded are
//! complete (files are written atomically). `--shard K/N` takes every N-th
//! input starting at the K-th, in a fixed order, so array jobs (Slurm,
//! Kubernetes indexed jobs) split a batch over machines without overlap.
//! Ctrl-C stops starting new work, lets running operators finish, and
//! prints what finished.

use crate::report;
use mmpipe_host::{load_file, LoadOptions, Registry, Runtime};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::sync::Mutex;

/// One unit of a batch: a name and files for the pipeline's named inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Item {
    /// Output folder name.
    pub name: String,
    /// `NAME=FILE` inputs.
    pub inputs: Vec<String>,
}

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

fn glob_match(pattern: &[u8], name: &[u8]) -> bool {
    match (pattern.first(), name.first()) {
        (None, None) => true,
        (Some(b'*'), _) => {
            glob_match(&pattern[1..], name) || (!name.is_empty() && glob_match(pattern, &name[1..]))
        }
        (Some(b'?'), Some(_)) => glob_match(&pattern[1..], &name[1..]),
        (Some(p), Some(c)) if p == c => glob_match(&pattern[1..], &name[1..]),
        _ => false,
    }
}

/// Expands a source into items: an index CSV (columns named like the
/// pipeline's inputs; an `id` column names the items), or a file glob
/// (`photos/*.png`; `*` and `?` in the file name) feeding `default_input`.
pub fn expand(source: &str, declared: &[String], default_input: &str) -> Result<Vec<Item>, String> {
    let path = Path::new(source);
    let mut items = Vec::new();
    if source.ends_with(".csv") && !source.contains(['*', '?']) {
        let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {source}: {e}"))?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let header: Vec<String> = lines
            .next()
            .ok_or_else(|| format!("{source} is empty"))?
            .split(',')
            .map(|s| s.trim().to_string())
            .collect();
        let used: Vec<&String> = header.iter().filter(|h| declared.contains(h)).collect();
        if used.is_empty() {
            return Err(format!(
                "{source}: no column is named like an input of the pipeline ({})",
                declared.join(", ")
            ));
        }
        for (i, line) in lines.enumerate() {
            let row: BTreeMap<&str, &str> = header
                .iter()
                .map(String::as_str)
                .zip(line.split(',').map(str::trim))
                .collect();
            let name = row
                .get("id")
                .map(|s| s.to_string())
                .unwrap_or_else(|| format!("{:05}", i + 1));
            let inputs = used
                .iter()
                .filter_map(|c| {
                    row.get(c.as_str())
                        .map(|f| format!("{c}={}", base.join(f).display()))
                })
                .collect();
            items.push(Item { name, inputs });
        }
    } else {
        let dir = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let pattern = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if dir.to_string_lossy().contains(['*', '?']) {
            return Err(format!("{source}: wildcards are allowed in the file name only"));
        }
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| format!("cannot list {}: {e}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.is_file()
                    && p.file_name()
                        .is_some_and(|n| glob_match(pattern.as_bytes(), n.to_string_lossy().as_bytes()))
            })
            .collect();
        files.sort();
        for f in files {
            let name = f
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            items.push(Item {
                name,
                inputs: vec![format!("{default_input}={}", f.display())],
            });
        }
    }
    // Names must be unique: they are folder names.
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    for item in &mut items {
        let count = seen.entry(item.name.clone()).or_insert(0);
        *count += 1;
        if *count > 1 {
            item.name = format!("{}-{}", item.name, count);
        }
        item.name = item.name.replace(['/', '\\'], "_");
    }
    if items.is_empty() {
        return Err(format!("{source} matches no input"));
    }
    Ok(items)
}

/// What became of one item.
enum Outcome {
    Done(usize),
    Failed(String),
    Cancelled,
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
    let total = items.len();
    let bar = indicatif::ProgressBar::new(total as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} inputs, {elapsed} elapsed, ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let results: Mutex<Vec<(String, Outcome)>> = Mutex::new(Vec::with_capacity(total));
    rt.install(|| {
        items.par_iter().for_each(|item| {
            if rt.cancel.load(Ordering::Relaxed) {
                results
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push((item.name.clone(), Outcome::Cancelled));
                return;
            }
            let mut options = base.clone();
            options.inputs.extend(item.inputs.iter().cloned());
            let item_dir = output.join(&item.name);
            let fresh = !item_dir.exists();
            options.output_dir = Some(item_dir.clone());
            let checked = load_file(file, &options, registry);
            let outcome = match checked.graph {
                None => Outcome::Failed(
                    checked
                        .problems
                        .iter()
                        .filter(|p| !p.warning)
                        .map(|p| match p.labels.first() {
                            Some((span, _)) => format!("{}: {}", checked.sources.location(*span), p.message),
                            None => p.message.clone(),
                        })
                        .collect::<Vec<_>>()
                        .join("; "),
                ),
                Some(graph) => match rt.run(&graph) {
                    Ok(out) => Outcome::Done(out.files.len()),
                    Err(errors)
                        if errors
                            .iter()
                            .any(|e| matches!(e, mmpipe_host::RunError::Cancelled)) =>
                    {
                        Outcome::Cancelled
                    }
                    Err(errors) => Outcome::Failed(
                        errors
                            .iter()
                            .map(ToString::to_string)
                            .collect::<Vec<_>>()
                            .join("; "),
                    ),
                },
            };
            if let Outcome::Failed(reason) = &outcome {
                bar.suspend(|| eprintln!("error: {}: {reason}", item.name));
            }
            // An input that did not finish leaves nothing behind: the files
            // it did write are complete (atomic), but only part of its set.
            if fresh && !matches!(outcome, Outcome::Done(_)) {
                let _ = std::fs::remove_dir_all(&item_dir);
            }
            results
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push((item.name.clone(), outcome));
            bar.inc(1);
        })
    });
    bar.finish_and_clear();
    let mut results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    results.sort_by(|a, b| a.0.cmp(&b.0));
    let done = results
        .iter()
        .filter(|(_, o)| matches!(o, Outcome::Done(_)))
        .count();
    let failed: Vec<&String> = results
        .iter()
        .filter(|(_, o)| matches!(o, Outcome::Failed(_)))
        .map(|(n, _)| n)
        .collect();
    let cancelled = results
        .iter()
        .filter(|(_, o)| matches!(o, Outcome::Cancelled))
        .count();
    let files: usize = results
        .iter()
        .map(|(_, o)| if let Outcome::Done(f) = o { *f } else { 0 })
        .sum();
    println!(
        "batch: {done} of {total} inputs done ({files} files in {}), {} failed, {cancelled} not run",
        report::display_path(output),
        failed.len()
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
        println!(
            "failed: {}",
            failed.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", ")
        );
    }
    if failed.is_empty() && cancelled == 0 {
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

    #[test]
    fn globs_match_file_names() {
        assert!(glob_match(b"*.png", b"a.png"));
        assert!(glob_match(b"img_??.png", b"img_01.png"));
        assert!(!glob_match(b"*.png", b"a.pgm"));
        assert!(glob_match(b"*", b""));
    }
}
