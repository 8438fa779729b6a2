//! # mmpipe-report
//!
//! What a run leaves for people to read, kept out of the engine: the host
//! runs pipelines, sweeps and run modes and returns reports as data
//! (`mmpipe_host::outcome`, `mmpipe_host::modes`); this crate turns them
//! into tables, charts and JSON, and writes a sweep's tables and charts
//! beside the pipeline's outputs. The host thus needs no chart or image
//! encoding library, and a program embedding the host picks the outputs it
//! wants.
//!
//! * [`table`]: a sweep's trials as CSV, Markdown and terminal text;
//! * [`chart`]: the metric against the swept value, as SVG and PNG;
//! * [`output`]: one run's `--profile` table and `--json` document;
//! * [`frames`]: a sequence's summary, JSON, profile and buffer counters;
//! * [`calibration`]: a calibration's tables.
//!
//! [`write_sweep_outputs`] writes a sweep's four files; [`SweepFiles`] is
//! the `SweepSink` that has a run write them at the point of the run where
//! the trials are done (before the writers run on the best trial, and even
//! when no trial succeeded), and [`run()`] runs a graph with it.
#![deny(missing_docs)]

pub mod calibration;
pub mod chart;
pub mod frames;
pub mod output;
pub mod table;

use mmpipe_host::atomic::write_atomic;
use mmpipe_host::graph::Graph;
use mmpipe_host::sweep::{SweepReport, SweepSink};
use mmpipe_host::{RunError, RunOutput, Runtime};
use std::path::PathBuf;

/// A file of a report that could not be written.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("cannot write {}: {reason}", path.display())]
pub struct WriteError {
    /// The file.
    pub path: PathBuf,
    /// Why: the system's reason, or why the chart could not be drawn.
    pub reason: String,
}

/// Writes the outputs of `graph`'s sweep into its output folder: the trials
/// table as `<table>.csv` and `<table>.md`, then its chart as
/// `<table>.svg` and `<table>.png`, each atomically, and returns their
/// paths in that order, creating the folder if needed. Stops at the first
/// file that cannot be written.
/// A graph without a sweep has no outputs.
pub fn write_sweep_outputs(graph: &Graph, report: &SweepReport) -> Result<Vec<PathBuf>, WriteError> {
    let Some(sweep) = &graph.sweep else {
        return Ok(Vec::new());
    };
    let path = |ext: &str| graph.output_dir.join(format!("{}.{ext}", sweep.table));
    std::fs::create_dir_all(&graph.output_dir).map_err(|e| WriteError {
        path: path("csv"),
        reason: format!("its folder {} cannot be created: {e}", graph.output_dir.display()),
    })?;
    let write = |path: PathBuf, bytes: Result<Vec<u8>, String>| {
        bytes
            .and_then(|b| write_atomic(&path, &b).map_err(|e| e.to_string()))
            .map(|()| path.clone())
            .map_err(|reason| WriteError { path, reason })
    };
    let labels = chart::Labels::for_sweep(graph, sweep);
    Ok(vec![
        write(path("csv"), Ok(table::csv(report).into_bytes()))?,
        write(path("md"), Ok(table::markdown(report).into_bytes()))?,
        write(path("svg"), chart::svg(report, &labels).map(String::into_bytes))?,
        write(path("png"), chart::png(report, &labels))?,
    ])
}

/// The [`SweepSink`] that writes a sweep's outputs with
/// [`write_sweep_outputs`]; a file that cannot be written fails the run.
#[derive(Debug, Clone, Copy, Default)]
pub struct SweepFiles;

impl SweepSink for SweepFiles {
    fn trials_done(&self, graph: &Graph, report: &SweepReport) -> Result<Vec<PathBuf>, RunError> {
        write_sweep_outputs(graph, report).map_err(|e| RunError::OutputFile {
            path: e.path,
            reason: e.reason,
        })
    }
}

/// Runs a validated graph as `mmpipe run` does: a sweep's tables and charts
/// are written beside its outputs and listed among the run's files.
pub fn run(rt: &Runtime, graph: &Graph) -> Result<RunOutput, Vec<RunError>> {
    rt.run_with(graph, &SweepFiles)
}
