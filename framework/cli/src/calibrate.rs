//! `mmpipe calibrate`: the paper's "training process". A pipeline with a
//! `[sweep]` is run on every (image, ideal) pair of a data set; the mean
//! metric of each swept value picks the value to use on new images
//! (`mmpipe_host::modes::calibrate`).
//!
//! This file is the command's side: its arguments (`--map`, `--where`,
//! `--group-by`), the progress bar and warnings for skipped pairs, and the
//! tables (`mmpipe_report::calibration`), written as CSV and Markdown and
//! printed, with the `--set` that applies the best value.

use crate::report;
use crate::PipelineArgs;
use clap::Args;
use mmpipe_host::modes::calibrate::{self, CalibrateOptions, PairResult};
use mmpipe_host::modes::Progress;
use mmpipe_host::{load_file, Registry, Runtime};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `mmpipe calibrate`.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    #[command(flatten)]
    pipeline: PipelineArgs,
    /// The data set: an index CSV (paths relative to it), or a folder holding images/ and masks/.
    #[arg(long, value_name = "CSV_OR_DIR")]
    pairs: PathBuf,
    /// Take pipeline input INPUT from CSV column COLUMN (default: the column named like the input; `ideal` falls back to `mask`).
    #[arg(long = "map", value_name = "INPUT=COLUMN")]
    maps: Vec<String>,
    /// Also report the mean per value of this CSV column (e.g. dataset).
    #[arg(long = "group-by", value_name = "COLUMN")]
    group_by: Option<String>,
    /// Only rows whose COLUMN equals VALUE.
    #[arg(long = "where", value_name = "COLUMN=VALUE")]
    filters: Vec<String>,
    /// Write calibration.csv and calibration.md here (default: the pipeline's output folder).
    #[arg(long = "output-dir", value_name = "DIR")]
    output_dir: Option<PathBuf>,
    /// File stem of the tables.
    #[arg(long, default_value = "calibration")]
    table: String,
}

/// Runs `mmpipe calibrate`.
pub fn calibrate(args: &CalibrateArgs, registry: &Registry, rt: &Runtime, color: bool) -> ExitCode {
    // The pipeline itself must be valid and have a sweep and named inputs.
    let base = load_file(&args.pipeline.file, &args.pipeline.options(None), registry);
    eprint!(
        "{}",
        mmpipe_host::diagnostic::render(&base.problems, &base.sources, color)
    );
    let Some(graph) = base.graph else {
        return report::invalid(&base.problems);
    };
    if graph.sweep.is_none() {
        return report::usage_error("calibration needs a pipeline with a [sweep]");
    }
    let declared = crate::declared_inputs(&args.pipeline.file);
    if declared.is_empty() {
        return report::usage_error(
            "calibration needs named inputs ([pipeline] inputs = { image = ..., ideal = ... })",
        );
    }
    let rows = match calibrate::read_rows(&args.pairs) {
        Ok(rows) => rows,
        Err(e) => return report::usage_error(&e),
    };
    let mut maps: BTreeMap<String, String> = BTreeMap::new();
    for m in &args.maps {
        match m.split_once('=') {
            Some((input, column)) => {
                maps.insert(input.to_string(), column.to_string());
            }
            None => return report::usage_error(&format!("--map {m}: write INPUT=COLUMN")),
        }
    }
    let filters: Vec<(String, String)> = args
        .filters
        .iter()
        .filter_map(|f| f.split_once('=').map(|(a, b)| (a.to_string(), b.to_string())))
        .collect();
    let pairs = calibrate::pairs(rows, &args.pairs, &declared, &maps, &filters);
    if pairs.is_empty() {
        return report::usage_error(&format!("{} lists no pairs", args.pairs.display()));
    }

    let bar = indicatif::ProgressBar::new(pairs.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} pairs, {elapsed} elapsed, ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut progress = |event: Progress<'_, PairResult>| match event {
        Progress::Item { name, .. } => bar.set_message(name.to_string()),
        Progress::Done { result, .. } => {
            if let Err(reason) = &result.metrics {
                bar.suspend(|| eprintln!("warning: skipped {}: {reason}", result.id));
            }
            bar.inc(1);
        }
        Progress::Start { .. } => {}
    };
    let options = CalibrateOptions {
        base: args.pipeline.options(None),
        group_by: args.group_by.clone(),
    };
    let found = calibrate::run(
        rt,
        registry,
        &mmpipe_host::builder::PipelineSource::File(args.pipeline.file.clone()),
        &graph,
        &pairs,
        &options,
        &mut progress,
    );
    bar.finish_and_clear();
    let found = match found {
        Ok(found) => found,
        Err(e) => return report::usage_error(&e),
    };
    if found.measured == 0 {
        eprintln!("error: no pair could be measured");
        return ExitCode::from(crate::EXIT_RUN_FAILED);
    }

    let md = mmpipe_report::calibration::markdown(&found);
    let out_dir = args
        .output_dir
        .clone()
        .unwrap_or_else(|| graph.output_dir.clone());
    if let Err(e) = std::fs::create_dir_all(&out_dir) {
        return report::usage_error(&format!("cannot create {}: {e}", out_dir.display()));
    }
    for (ext, text) in [("csv", &mmpipe_report::calibration::csv(&found)), ("md", &md)] {
        let path = out_dir.join(format!("{}.{ext}", args.table));
        if let Err(code) = report::write_output(&path, text.as_bytes(), false) {
            return code;
        }
    }
    print!("{md}");
    println!(
        "\n{} measured, {} skipped.",
        mmpipe_host::diagnostic::counted(found.measured, "pair"),
        found.skipped
    );
    if let Some(edge) = found.edge() {
        eprintln!("warning: {}", edge.message());
    }
    if let (Some(value), Some(set)) = (found.best_value(), found.best_override()) {
        let value = match value {
            mmpipe_plugin_api::Value::Str(s) => s.clone(),
            other => other.to_string(),
        };
        println!(
            "Best: {} = {value}. Apply it to new images with --set '{set}'.",
            found.column
        );
    }
    ExitCode::SUCCESS
}
