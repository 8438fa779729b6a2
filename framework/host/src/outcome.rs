//! What a run hands back: results, files, timings and, for a sweep, the
//! report of its trials.
//!
//! These are plain data, kept apart from the scheduler (`exec`) and the
//! sweep (`sweep`) that fill them, so that both can name them
//! without depending on each other, and so that a caller can turn them into
//! tables, charts or JSON (the `mmpipe-report` crate does) without the host
//! knowing any output format.

use crate::data::Data;
use crate::graph::Goal;
use mmpipe_plugin_api::Value;
use std::path::PathBuf;
use std::time::Duration;

/// Per-node timing, for `--profile`.
#[derive(Debug, Clone)]
pub struct NodeTiming {
    /// Node id.
    pub node: String,
    /// Operator name.
    pub op: String,
    /// Wall time of the operator call.
    pub wall: Duration,
    /// Worker thread that ran it.
    pub thread: Option<usize>,
    /// Bytes of the images it produced.
    pub output_bytes: usize,
}

/// The outcome of a successful run.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// Outputs nobody reads (the pipeline's results), as
    /// `(node id, port name, value)`, in node order.
    pub results: Vec<(String, String, Data)>,
    /// Files written, in the order written: by operators, and by the
    /// caller's `SweepSink` (`Runtime::run_with`) when the run has a sweep.
    pub files: Vec<PathBuf>,
    /// One entry per node, in execution order.
    pub timings: Vec<NodeTiming>,
    /// Wall time of the whole run.
    pub total: Duration,
    /// Largest number of image bytes alive at once.
    pub peak_image_bytes: usize,
    /// The trials of the pipeline's sweep, if it has one.
    pub sweep: Option<SweepReport>,
}

/// One trial of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// The swept value.
    pub value: Value,
    /// The metric, when the trial succeeded.
    pub metric: Option<f64>,
    /// Wall time of the trial.
    pub wall: Duration,
    /// Why the trial failed.
    pub error: Option<String>,
    /// The extra columns' values ([`SweepReport::columns`]), when known.
    pub columns: Vec<Option<Value>>,
}

/// Every trial of a sweep and the one chosen.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepReport {
    /// Column name of the swept value.
    pub column: String,
    /// Name of the metric (`node.port`).
    pub metric: String,
    /// Minimize or maximize.
    pub goal: Goal,
    /// Names of the extra columns (`node.port` or `node.port.field`).
    pub columns: Vec<String>,
    /// Trials in sweep order.
    pub trials: Vec<Trial>,
    /// Index of the best trial.
    pub best: Option<usize>,
}

impl SweepReport {
    /// The chosen trial, when one succeeded.
    pub fn best_trial(&self) -> Option<&Trial> {
        self.best.and_then(|b| self.trials.get(b))
    }

    /// The chosen value, when a trial succeeded.
    pub fn best_value(&self) -> Option<&Value> {
        self.best_trial().map(|t| &t.value)
    }

    /// Wall time of all the trials together.
    pub fn trials_wall(&self) -> Duration {
        self.trials.iter().map(|t| t.wall).sum()
    }
}
