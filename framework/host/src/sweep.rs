//! Running a parameter sweep.
//!
//! A sweep varies one parameter of one node over a list of values and keeps
//! the trial whose scalar metric is best (ties go to the earlier value; a
//! failed trial or a NaN metric is never best). The run has three parts:
//!
//! 1. everything that does not depend on the swept node runs once;
//! 2. for each value, the swept node and its descendants run again, reading
//!    the results of part 1 — except nodes that write files;
//! 3. the file-writing descendants run once, on the best trial's outputs.
//!
//! Only the best trial's outputs are kept between trials (a streaming
//! argmin), so memory does not grow with the number of trials. Every trial
//! is reported in a [`SweepReport`], with any extra `columns` the sweep asks
//! for (scalars, or fields of table and path outputs such as a planner's
//! `status` and `length`). The report is data: between parts 2 and 3 it
//! goes to the caller's [`SweepSink`], which may write it (as tables and
//! charts, in `mmpipe-report`) or not; the host itself writes only what
//! operators write.
//!
//! With `keep = "all"` part 3 disappears: every trial runs its writers too,
//! with `{value}` in their paths replaced by the trial's value, so that a
//! sweep can leave one picture per trial (the paper's Fig. 5).

use crate::data::Data;
use crate::exec::{Job, PartOutput, RunError, Runtime};
use crate::given::Given;
use crate::graph::{Goal, Graph, Sweep};
pub use crate::outcome::{EdgeSide, Limits, RangeEdge, SweepReport, Trial};
use crate::outcome::{NodeTiming, RunOutput};
use mmpipe_plugin_api::Value;
use std::path::PathBuf;
use std::time::Instant;

/// Receives a sweep's report once its trials are done, before the writers
/// run on the best trial, and returns the files it wrote, which the run
/// lists among its own.
///
/// This is how a sweep's tables and charts get onto disk without the host
/// knowing their formats: `mmpipe-report`'s `SweepFiles` writes them beside
/// the pipeline's outputs. It is called whatever the outcome of the trials
/// (even when none succeeded), so failures are documented too; an error
/// stops the run before the writers. `()` keeps the report in memory only.
pub trait SweepSink: Sync {
    /// Takes the finished trials of `graph`'s sweep.
    fn trials_done(&self, graph: &Graph, report: &SweepReport) -> Result<Vec<PathBuf>, RunError>;
}

impl SweepSink for () {
    fn trials_done(&self, _: &Graph, _: &SweepReport) -> Result<Vec<PathBuf>, RunError> {
        Ok(Vec::new())
    }
}

/// Outputs by node and port.
type Values = Vec<Vec<Option<Data>>>;

/// A trial's value as it goes into file names: `{value}` in a writer's path
/// becomes this (`0.05`, `square_5`), with characters that are awkward in
/// file names replaced.
pub fn trial_file_text(value: &Value) -> String {
    let text = match value {
        Value::Str(s) => s.clone(),
        other => other.to_string(),
    };
    text.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_') {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// A writer's parameters with `{value}` in its output paths replaced.
fn with_trial_paths(node: &crate::graph::Node, text: &str) -> Vec<(String, Value)> {
    node.params
        .iter()
        .map(|(name, v)| {
            let is_output = node
                .op
                .schema
                .find_param(name)
                .is_some_and(|p| p.ty == mmpipe_plugin_api::ParamType::OutputPath);
            match v {
                Value::Str(path) if is_output => (name.clone(), Value::Str(path.replace("{value}", text))),
                other => (name.clone(), other.clone()),
            }
        })
        .collect()
}

/// The value of an extra column in a trial's outputs.
fn column_value(values: &Values, column: &crate::graph::SweepColumn) -> Option<Value> {
    match values[column.node][column.port].as_ref()? {
        Data::Scalar(x) => Some(Value::Float(*x)),
        Data::Value(v) => {
            let field = column.field.as_deref()?;
            match v.as_ref() {
                Value::Table(entries) => entries.iter().find(|(k, _)| k == field).map(|(_, v)| v.clone()),
                _ => None,
            }
        }
        _ => None,
    }
}

fn better(goal: Goal, candidate: f64, best: f64) -> bool {
    match goal {
        Goal::Minimize => candidate < best,
        Goal::Maximize => candidate > best,
    }
}

fn ports_read_by(graph: &Graph, readers: &[bool]) -> Vec<Vec<bool>> {
    let mut keep: Vec<Vec<bool>> = graph
        .nodes
        .iter()
        .map(|n| vec![false; n.op.schema.outputs.len()])
        .collect();
    for (i, node) in graph.nodes.iter().enumerate() {
        if readers[i] {
            for e in node.inputs.iter().flatten() {
                keep[e.node][e.port] = true;
            }
        }
    }
    keep
}

fn merge(into: &mut [Vec<Option<Data>>], from: Vec<Vec<Option<Data>>>, only: &[bool]) {
    for (i, ports) in from.into_iter().enumerate() {
        if only[i] {
            for (p, v) in ports.into_iter().enumerate() {
                if v.is_some() {
                    into[i][p] = v;
                }
            }
        }
    }
}

/// Runs a graph with its sweep (see the module docs), handing the report
/// to `sink` between the trials and the writers.
pub(crate) fn run(
    rt: &Runtime,
    graph: &Graph,
    sweep: &Sweep,
    given: &Given,
    start: Instant,
    sink: &dyn SweepSink,
) -> Result<RunOutput, Vec<RunError>> {
    run_with(rt, graph, sweep, given, start, Some(sink))
}

/// Runs only the trials of a graph's sweep (parts 1 and 2): nothing is
/// written. This is what calibration over a data set needs.
pub fn measure(rt: &Runtime, graph: &Graph) -> Result<SweepReport, Vec<RunError>> {
    let sweep = graph.sweep.as_ref().ok_or_else(Vec::new)?;
    run_with(rt, graph, sweep, &Given::new(), Instant::now(), None)
        .map(|out| out.sweep.expect("a sweep report"))
}

/// Runs the sweep; without a sink (measuring), no writer runs.
fn run_with(
    rt: &Runtime,
    graph: &Graph,
    sweep: &Sweep,
    given: &Given,
    start: Instant,
    sink: Option<&dyn SweepSink>,
) -> Result<RunOutput, Vec<RunError>> {
    let write = sink.is_some();
    let n = graph.nodes.len();
    let downstream = graph.descendants(sweep.node);
    let writers = graph.writers();
    // Writers downstream of the swept node, and anything after them, run once
    // at the end on the best trial.
    let mut finals = vec![false; n];
    for i in 0..n {
        if !sweep.keep_all && downstream[i] && writers[i] {
            for (j, d) in graph.descendants(i).into_iter().enumerate() {
                finals[j] |= d;
            }
        }
    }
    let trial_nodes: Vec<bool> = (0..n).map(|i| downstream[i] && !finals[i]).collect();
    let upstream: Vec<bool> = downstream.iter().map(|d| !d).collect();

    let mut timings: Vec<NodeTiming> = Vec::new();
    let mut files: Vec<PathBuf> = Vec::new();
    let mut peak = 0;

    // Part 1: upstream, once (without its writers when only measuring).
    let mut job = Job::given(graph, given);
    job.active = (0..n)
        .map(|i| job.active[i] && upstream[i] && (write || !writers[i]))
        .collect();
    job.keep = ports_read_by(graph, &downstream);
    let part = rt.run_part(graph, &job)?;
    let mut upstream_values = job.prefilled.clone();
    merge(&mut upstream_values, part.values, &upstream);
    timings.extend(part.timings);
    files.extend(part.files);
    peak = peak.max(part.peak_bytes);

    // Part 2: the trials.
    let mut keep = ports_read_by(graph, &finals);
    keep[sweep.metric.0][sweep.metric.1] = true;
    for c in &sweep.columns {
        keep[c.node][c.port] = true;
    }
    // Measuring writes nothing, so trials skip the writers then.
    let trial_nodes: Vec<bool> = (0..n).map(|i| trial_nodes[i] && (write || !writers[i])).collect();
    let mut trials = Vec::with_capacity(sweep.values.len());
    // (trial, metric, the trial's outputs that the writers read)
    let mut best: Option<(usize, f64, Values)> = None;
    let mut first_errors: Option<Vec<RunError>> = None;
    for (index, (value, param_value)) in sweep.values.iter().zip(&sweep.param_values).enumerate() {
        let mut params = graph.nodes[sweep.node].params.clone();
        if let Some(slot) = params.iter_mut().find(|(name, _)| *name == sweep.param) {
            slot.1 = param_value.clone();
        }
        let mut job = Job {
            active: trial_nodes.clone(),
            prefilled: upstream_values.clone(),
            keep: keep.clone(),
            params: vec![None; n],
        };
        job.params[sweep.node] = Some(params);
        if sweep.keep_all {
            let text = trial_file_text(value);
            for (i, node) in graph.nodes.iter().enumerate() {
                if trial_nodes[i] && writers[i] {
                    job.params[i] = Some(with_trial_paths(node, &text));
                }
            }
        }
        let started = Instant::now();
        let outcome = rt.run_part(graph, &job);
        let wall = started.elapsed();
        match outcome {
            Ok(PartOutput {
                values,
                timings: t,
                files: f,
                peak_bytes,
            }) => {
                timings.extend(t);
                files.extend(f);
                peak = peak.max(peak_bytes);
                let metric = match &values[sweep.metric.0][sweep.metric.1] {
                    Some(Data::Scalar(m)) => *m,
                    _ => f64::NAN,
                };
                let error = metric
                    .is_nan()
                    .then(|| format!("metric {} is NaN", sweep.metric_name));
                let columns = sweep.columns.iter().map(|c| column_value(&values, c)).collect();
                trials.push(Trial {
                    value: value.clone(),
                    metric: (!metric.is_nan()).then_some(metric),
                    wall,
                    error,
                    columns,
                });
                if !metric.is_nan()
                    && best
                        .as_ref()
                        .is_none_or(|(_, b, _)| better(sweep.goal, metric, *b))
                {
                    best = Some((index, metric, values));
                }
            }
            Err(errors) => {
                let message = errors
                    .iter()
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
                    .join("; ");
                trials.push(Trial {
                    value: value.clone(),
                    metric: None,
                    wall,
                    error: Some(message),
                    columns: vec![None; sweep.columns.len()],
                });
                first_errors.get_or_insert(errors);
            }
        }
        if rt.cancel.load(std::sync::atomic::Ordering::Relaxed) {
            return Err(vec![RunError::Cancelled]);
        }
    }
    let report = SweepReport {
        column: sweep.column.clone(),
        metric: sweep.metric_name.clone(),
        goal: sweep.goal,
        columns: sweep.columns.iter().map(|c| c.name.clone()).collect(),
        trials,
        best: best.as_ref().map(|(i, _, _)| *i),
        limits: sweep.limits,
    };
    let Some(sink) = sink else {
        let mut out = PartOutput {
            values: job.prefilled,
            files,
            timings,
            peak_bytes: peak,
        }
        .into_output(graph, start);
        out.results.clear();
        out.sweep = Some(report);
        return Ok(out);
    };
    // The sink sees the trials whatever their outcome, so failures are
    // documented too.
    files.extend(sink.trials_done(graph, &report).map_err(|e| vec![e])?);
    let Some((_, _, best_values)) = best else {
        return Err(first_errors.unwrap_or_default());
    };

    // Part 3: the writers, on the best trial.
    let mut values = upstream_values;
    merge(&mut values, best_values, &trial_nodes);
    let mut job = Job::all(graph);
    job.active = finals.clone();
    job.prefilled = values.clone();
    let part = rt.run_part(graph, &job)?;
    timings.extend(part.timings);
    files.extend(part.files);
    peak = peak.max(part.peak_bytes);
    merge(&mut values, part.values, &finals);

    let mut out = PartOutput {
        values,
        files,
        timings,
        peak_bytes: peak,
    }
    .into_output(graph, start);
    out.sweep = Some(report);
    Ok(out)
}
