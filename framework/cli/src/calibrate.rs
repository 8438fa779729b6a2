//! `mmpipe calibrate`: the paper's "training process". A pipeline with a
//! `[sweep]` is run on every (image, ideal) pair of a data set; the mean
//! metric of each swept value picks the value to use on new images.
//!
//! Pairs come from an index CSV (columns named like the pipeline's inputs,
//! or mapped with `--map ideal=mask`) or from a folder with `images/` and
//! `masks/` of matching file stems. An unreadable pair is reported and
//! skipped, never fatal.

use crate::report;
use crate::PipelineArgs;
use clap::Args;
use mmpipe_host::graph::Goal;
use mmpipe_host::{load_file, Registry, Runtime};
use mmpipe_plugin_api::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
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

/// One pair: an id, the CSV row, and the files for each pipeline input.
struct Pair {
    id: String,
    row: BTreeMap<String, String>,
    files: Vec<(String, PathBuf)>,
}

fn split_csv_line(line: &str) -> Vec<String> {
    let mut fields = Vec::new();
    let mut field = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => fields.push(std::mem::take(&mut field)),
            (c, _) => field.push(c),
        }
    }
    fields.push(field);
    fields
}

fn read_rows(path: &Path) -> Result<Vec<BTreeMap<String, String>>, String> {
    if path.is_dir() {
        let images = path.join("images");
        let masks = path.join("masks");
        let mut rows = Vec::new();
        let mut entries: Vec<PathBuf> = std::fs::read_dir(&images)
            .map_err(|e| {
                format!(
                    "{}: {e} (a pairs folder holds images/ and masks/)",
                    images.display()
                )
            })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        entries.sort();
        for image in entries {
            let stem = image
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let mask = std::fs::read_dir(&masks)
                .ok()
                .and_then(|it| {
                    it.filter_map(|e| e.ok().map(|e| e.path()))
                        .find(|m| m.file_stem().is_some_and(|s| s.to_string_lossy() == stem))
                })
                .map(|m| m.to_string_lossy().into_owned())
                .unwrap_or_default();
            let mut row = BTreeMap::new();
            row.insert("id".to_string(), stem);
            row.insert("image".to_string(), image.to_string_lossy().into_owned());
            row.insert("mask".to_string(), mask);
            rows.push(row);
        }
        return Ok(rows);
    }
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header = split_csv_line(
        lines
            .next()
            .ok_or_else(|| format!("{} is empty", path.display()))?,
    );
    Ok(lines
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(split_csv_line(l))
                .collect::<BTreeMap<_, _>>()
        })
        .collect())
}

fn value_text(v: &Value) -> String {
    match v {
        Value::Str(s) => s.clone(),
        other => other.to_string(),
    }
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
    let Some(sweep) = graph.sweep.clone() else {
        return report::usage_error("calibration needs a pipeline with a [sweep]");
    };
    let declared = crate::declared_inputs(&args.pipeline.file);
    if declared.is_empty() {
        return report::usage_error(
            "calibration needs named inputs ([pipeline] inputs = { image = ..., ideal = ... })",
        );
    }
    let rows = match read_rows(&args.pairs) {
        Ok(rows) => rows,
        Err(e) => return report::usage_error(&e),
    };
    let base_dir = if args.pairs.is_dir() {
        PathBuf::new()
    } else {
        args.pairs.parent().map(Path::to_path_buf).unwrap_or_default()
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
    let mut pairs = Vec::new();
    for (i, row) in rows.into_iter().enumerate() {
        if !filters.iter().all(|(c, v)| row.get(c) == Some(v)) {
            continue;
        }
        let mut files = Vec::new();
        for input in &declared {
            let column = maps.get(input).cloned().unwrap_or_else(|| {
                if row.contains_key(input) || input != "ideal" {
                    input.clone()
                } else {
                    "mask".to_string()
                }
            });
            if let Some(file) = row.get(&column).filter(|f| !f.is_empty()) {
                files.push((input.clone(), base_dir.join(file)));
            }
        }
        let id = row
            .get("id")
            .map(|id| match row.get("dataset") {
                Some(d) => format!("{d}/{id}"),
                None => id.clone(),
            })
            .unwrap_or_else(|| format!("row {}", i + 1));
        pairs.push(Pair { id, row, files });
    }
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
    // metrics[value][pair]
    let mut metrics: Vec<Vec<Option<f64>>> = vec![Vec::new(); sweep.values.len()];
    let mut used: Vec<&Pair> = Vec::new();
    let mut skipped = 0;
    for pair in &pairs {
        bar.set_message(pair.id.clone());
        let mut options = args.pipeline.options(None);
        options.inputs.extend(
            pair.files
                .iter()
                .map(|(input, f)| format!("{input}={}", f.display())),
        );
        let checked = load_file(&args.pipeline.file, &options, registry);
        let outcome = match checked.graph {
            Some(g) => mmpipe_host::sweep::measure(rt, &g).map_err(|errors| {
                errors
                    .iter()
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
                    .join("; ")
            }),
            None => Err(checked
                .problems
                .iter()
                .find(|p| !p.warning)
                .map(|p| p.message.clone())
                .unwrap_or_else(|| "invalid".into())),
        };
        match outcome {
            Ok(report) if report.trials.len() == metrics.len() => {
                for (slot, trial) in metrics.iter_mut().zip(&report.trials) {
                    slot.push(trial.metric);
                }
                used.push(pair);
            }
            Ok(_) => unreachable!("the same pipeline gives the same trials"),
            Err(reason) => {
                skipped += 1;
                bar.suspend(|| eprintln!("warning: skipped {}: {reason}", pair.id));
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    if used.is_empty() {
        eprintln!("error: no pair could be measured");
        return ExitCode::from(crate::EXIT_RUN_FAILED);
    }

    let groups: Vec<String> = match &args.group_by {
        Some(column) => {
            let mut g: Vec<String> = used.iter().filter_map(|p| p.row.get(column).cloned()).collect();
            g.sort();
            g.dedup();
            g
        }
        None => Vec::new(),
    };
    let mean_of = |value: usize, filter: &dyn Fn(&Pair) -> bool| -> (Option<f64>, usize) {
        let vals: Vec<f64> = used
            .iter()
            .zip(&metrics[value])
            .filter(|(p, _)| filter(p))
            .filter_map(|(_, m)| *m)
            .collect();
        (
            (!vals.is_empty()).then(|| vals.iter().sum::<f64>() / vals.len() as f64),
            vals.len(),
        )
    };
    let overall: Vec<(Option<f64>, usize)> = (0..sweep.values.len()).map(|v| mean_of(v, &|_| true)).collect();
    let better = |a: f64, b: f64| match sweep.goal {
        Goal::Minimize => a < b,
        Goal::Maximize => a > b,
    };
    let mut best: Option<usize> = None;
    for (i, (m, _)) in overall.iter().enumerate() {
        if let Some(m) = m {
            if best.is_none_or(|b| better(*m, overall[b].0.unwrap_or(f64::NAN))) {
                best = Some(i);
            }
        }
    }

    // Tables.
    let group_column = args.group_by.clone().unwrap_or_default();
    let mut csv = format!("{},mean {},images", sweep.column, sweep.metric_name);
    let mut md = format!(
        "| {} | mean {} (all, n = {}) |",
        sweep.column,
        sweep.metric_name,
        used.len()
    );
    for g in &groups {
        let n = used
            .iter()
            .filter(|p| p.row.get(&group_column) == Some(g))
            .count();
        let _ = write!(csv, ",mean {} ({group_column}={g})", sweep.metric_name);
        let _ = write!(md, " {g} (n = {n}) |");
    }
    csv.push('\n');
    md.push_str(&format!("\n|---|---|{}\n", "---|".repeat(groups.len())));
    let fmt = |m: Option<f64>| m.map(|v| format!("{v:.4}")).unwrap_or_else(|| "—".into());
    for (i, value) in sweep.values.iter().enumerate() {
        let (m, n) = overall[i];
        let _ = write!(
            csv,
            "{},{},{n}",
            value_text(value),
            m.map(|v| v.to_string()).unwrap_or_default()
        );
        let cell = |s: String| if Some(i) == best { format!("**{s}**") } else { s };
        let _ = write!(md, "| {} | {} |", cell(value_text(value)), cell(fmt(m)));
        for g in &groups {
            let (gm, _) = mean_of(i, &|p: &Pair| p.row.get(&group_column) == Some(g));
            let _ = write!(csv, ",{}", gm.map(|v| v.to_string()).unwrap_or_default());
            let _ = write!(md, " {} |", fmt(gm));
        }
        csv.push('\n');
        md.push('\n');
    }
    let out_dir = args
        .output_dir
        .clone()
        .unwrap_or_else(|| graph.output_dir.clone());
    if let Err(e) = std::fs::create_dir_all(&out_dir) {
        return report::usage_error(&format!("cannot create {}: {e}", out_dir.display()));
    }
    for (ext, text) in [("csv", &csv), ("md", &md)] {
        let path = out_dir.join(format!("{}.{ext}", args.table));
        if let Err(e) = mmpipe_host::atomic::write_atomic(&path, text.as_bytes()) {
            eprintln!("error: cannot write {}: {e}", path.display());
            return ExitCode::from(crate::EXIT_RUN_FAILED);
        }
        eprintln!("wrote {}", report::display_path(&path));
    }
    print!("{md}");
    println!("\n{} pairs measured, {skipped} skipped.", used.len());
    if let Some(b) = best {
        let node = &graph.nodes[sweep.node].id;
        let value = value_text(&sweep.values[b]);
        let set = if sweep.column == sweep.param {
            format!("{node}.{}={value}", sweep.param)
        } else {
            format!("{node}.{}={{ {} = {value} }}", sweep.param, sweep.column)
        };
        println!(
            "Best: {} = {value}. Apply it to new images with --set '{set}'.",
            sweep.column
        );
    }
    ExitCode::SUCCESS
}
