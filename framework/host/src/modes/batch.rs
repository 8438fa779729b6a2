//! Batches: one pipeline run once per input, in parallel on the runtime's
//! one thread pool.
//!
//! Each input ([`Item`]) gets its own output folder `<output>/<name>/` and
//! is validated on its own, since its files are part of the pipeline. A
//! failing input is reported and the batch goes on; the outputs of inputs
//! that succeeded are complete (files are written atomically), and an input
//! that did not finish leaves no folder behind when it created one. Once
//! the runtime's `cancel` flag is set, no new input starts, running
//! operators finish, and the report says what finished.
//!
//! Inputs come from an index CSV or a file glob ([`expand`]), and
//! [`shard`] takes every N-th of them in a fixed order, so that array jobs
//! (Slurm, Kubernetes indexed jobs) split a batch over machines without
//! overlap.

use crate::builder::PipelineSource;
use crate::exec::{RunError, Runtime};
use crate::loader::Registry;
use crate::modes::progress::{OnProgress, Progress};
use crate::sweep::{RangeEdge, SweepSink};
use crate::validate::LoadOptions;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// One unit of a batch: a name and files for the pipeline's named inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Item {
    /// Output folder name.
    pub name: String,
    /// `NAME=FILE` inputs.
    pub inputs: Vec<String>,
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

/// The `k`-th of `n` shares of `items` (1-based): every `n`-th item,
/// starting at the `k`-th.
pub fn shard(items: Vec<Item>, k: usize, n: usize) -> Vec<Item> {
    items
        .into_iter()
        .enumerate()
        .filter(|(i, _)| i % n == k - 1)
        .map(|(_, it)| it)
        .collect()
}

/// What a batch is asked to do besides its items.
#[derive(Debug, Clone, Default)]
pub struct BatchOptions {
    /// `--set` overrides and named inputs shared by every item (its
    /// `output_dir` is replaced by each item's folder).
    pub base: LoadOptions,
    /// The root of the items' folders.
    pub output: PathBuf,
}

/// What became of one item.
#[derive(Debug, Clone, PartialEq)]
pub enum ItemOutcome {
    /// The run succeeded and wrote these files.
    Done {
        /// Files written, in the order written.
        files: Vec<PathBuf>,
        /// When the pipeline has a sweep whose best value was an end of its
        /// range (see [`RangeEdge`]).
        edge: Option<RangeEdge>,
    },
    /// The item did not validate or its run failed; why, as one line.
    Failed(String),
    /// The batch was cancelled before the item finished.
    Cancelled,
}

/// One item's result.
#[derive(Debug, Clone, PartialEq)]
pub struct ItemResult {
    /// The item's name (its folder below the output root).
    pub name: String,
    /// What became of it.
    pub outcome: ItemOutcome,
    /// Wall time of its validation and run.
    pub wall: Duration,
}

/// Everything a batch did.
#[derive(Debug, Clone)]
pub struct BatchReport {
    /// The root of the items' folders.
    pub output: PathBuf,
    /// Every item, sorted by name.
    pub items: Vec<ItemResult>,
    /// Wall time of the whole batch.
    pub wall: Duration,
}

impl BatchReport {
    fn count(&self, f: impl Fn(&ItemOutcome) -> bool) -> usize {
        self.items.iter().filter(|i| f(&i.outcome)).count()
    }

    /// Items done.
    pub fn done(&self) -> usize {
        self.count(|o| matches!(o, ItemOutcome::Done { .. }))
    }

    /// Names of the items that failed, sorted.
    pub fn failed(&self) -> Vec<&str> {
        self.items
            .iter()
            .filter(|i| matches!(i.outcome, ItemOutcome::Failed(_)))
            .map(|i| i.name.as_str())
            .collect()
    }

    /// Items cancelled or never started.
    pub fn cancelled(&self) -> usize {
        self.count(|o| matches!(o, ItemOutcome::Cancelled))
    }

    /// Files written by the items done.
    pub fn files(&self) -> usize {
        self.items
            .iter()
            .map(|i| match &i.outcome {
                ItemOutcome::Done { files, .. } => files.len(),
                _ => 0,
            })
            .sum()
    }

    /// Names of the items whose sweep chose an end of its range, with the
    /// edge, sorted by name.
    pub fn at_edge(&self) -> Vec<(&str, &RangeEdge)> {
        self.items
            .iter()
            .filter_map(|i| match &i.outcome {
                ItemOutcome::Done { edge: Some(e), .. } => Some((i.name.as_str(), e)),
                _ => None,
            })
            .collect()
    }

    /// Whether every item was done.
    pub fn ok(&self) -> bool {
        self.done() == self.items.len()
    }
}

/// Runs the pipeline of `source` once per item (see the module docs), sweeps with their
/// writers through `sweep_sink`; `progress` is called from the worker
/// threads, one call at a time.
pub fn run(
    rt: &Runtime,
    registry: &Registry,
    source: &PipelineSource,
    items: &[Item],
    options: &BatchOptions,
    sweep_sink: &dyn SweepSink,
    progress: &mut OnProgress<'_, ItemResult>,
) -> BatchReport {
    let started = Instant::now();
    progress(Progress::Start { total: items.len() });
    let progress = Mutex::new(progress);
    let report = |event: Progress<'_, ItemResult>| {
        let mut progress = progress.lock().unwrap_or_else(|e| e.into_inner());
        (*progress)(event);
    };
    let results: Mutex<Vec<ItemResult>> = Mutex::new(Vec::with_capacity(items.len()));
    rt.install(|| {
        items.par_iter().enumerate().for_each(|(index, item)| {
            let t0 = Instant::now();
            if rt.cancel.load(Ordering::Relaxed) {
                results
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push(ItemResult {
                        name: item.name.clone(),
                        outcome: ItemOutcome::Cancelled,
                        wall: Duration::ZERO,
                    });
                return;
            }
            report(Progress::Item {
                index,
                name: &item.name,
            });
            let item_dir = options.output.join(&item.name);
            let fresh = !item_dir.exists();
            let outcome = run_item(rt, registry, source, item, &options.base, &item_dir, sweep_sink);
            // An input that did not finish leaves nothing behind: the files
            // it did write are complete (atomic), but only part of its set.
            if fresh && !matches!(outcome, ItemOutcome::Done { .. }) {
                let _ = std::fs::remove_dir_all(&item_dir);
            }
            let result = ItemResult {
                name: item.name.clone(),
                outcome,
                wall: t0.elapsed(),
            };
            report(Progress::Done {
                index,
                result: &result,
            });
            results.lock().unwrap_or_else(|e| e.into_inner()).push(result);
        })
    });
    let mut items = results.into_inner().unwrap_or_else(|e| e.into_inner());
    items.sort_by(|a, b| a.name.cmp(&b.name));
    BatchReport {
        output: options.output.clone(),
        items,
        wall: started.elapsed(),
    }
}

fn run_item(
    rt: &Runtime,
    registry: &Registry,
    source: &PipelineSource,
    item: &Item,
    base: &LoadOptions,
    item_dir: &Path,
    sweep_sink: &dyn SweepSink,
) -> ItemOutcome {
    let mut options = base.clone();
    options.inputs.extend(item.inputs.iter().cloned());
    options.output_dir = Some(item_dir.to_path_buf());
    let checked = source.check(registry, &options);
    let Some(graph) = checked.graph else {
        return ItemOutcome::Failed(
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
        );
    };
    match rt.run_with(&graph, sweep_sink) {
        Ok(out) => ItemOutcome::Done {
            edge: out.sweep.as_ref().and_then(|s| s.edge()),
            files: out.files,
        },
        Err(errors) if errors.iter().any(|e| matches!(e, RunError::Cancelled)) => ItemOutcome::Cancelled,
        Err(errors) => ItemOutcome::Failed(
            errors
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join("; "),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn globs_match_file_names() {
        assert!(glob_match(b"*.png", b"a.png"));
        assert!(glob_match(b"img_??.png", b"img_01.png"));
        assert!(!glob_match(b"*.png", b"a.pgm"));
        assert!(glob_match(b"*", b""));
    }

    #[test]
    fn shards_take_every_nth_item() {
        let items: Vec<Item> = (0..5)
            .map(|i| Item {
                name: i.to_string(),
                inputs: Vec::new(),
            })
            .collect();
        let names = |k| -> Vec<String> { shard(items.clone(), k, 2).into_iter().map(|i| i.name).collect() };
        assert_eq!(names(1), ["0", "2", "4"]);
        assert_eq!(names(2), ["1", "3"]);
    }
}
