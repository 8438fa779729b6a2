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
    /// The swept column's declared bounds.
    pub limits: Limits,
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

    /// Whether the chosen value is the lowest or highest one tried, so that
    /// the optimum may lie outside the range (see [`RangeEdge`]).
    pub fn edge(&self) -> Option<RangeEdge> {
        let values: Vec<&Value> = self.trials.iter().map(|t| &t.value).collect();
        RangeEdge::find(&self.column, &values, self.best?, self.limits)
    }
}

/// The bounds a swept parameter declares in its operator's schema
/// (`None`: unbounded on that side). A range cannot be widened past them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Limits {
    /// Smallest value the parameter allows.
    pub min: Option<f64>,
    /// Largest value the parameter allows.
    pub max: Option<f64>,
}

/// Which end of the values tried the chosen one sits at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EdgeSide {
    /// The smallest value tried: widen the range below it.
    Lowest,
    /// The largest value tried: widen the range above it.
    Highest,
}

impl EdgeSide {
    /// `"lowest"` or `"highest"`, as reports and JSON name it.
    pub fn name(self) -> &'static str {
        match self {
            EdgeSide::Lowest => "lowest",
            EdgeSide::Highest => "highest",
        }
    }
}

/// The chosen value of a sweep or calibration is at an end of the values
/// tried, so the best value may lie beyond them.
///
/// A search that stops at its boundary has found the best of what it was
/// given, not a minimum: the metric may keep improving outside. Only
/// numeric sweeps of at least two distinct values are judged; the values
/// of a list of names have no order to widen.
#[derive(Debug, Clone, PartialEq)]
pub struct RangeEdge {
    /// The swept column.
    pub column: String,
    /// The chosen value.
    pub value: f64,
    /// Which end it is.
    pub side: EdgeSide,
    /// The distance to the nearest other value tried: a step to widen by.
    pub step: f64,
    /// The parameter's own bound on that side, which the range cannot pass.
    pub limit: Option<f64>,
}

impl RangeEdge {
    /// Judges `values[best]` among `values` (in any order). A value on one
    /// of the parameter's `limits` is not an edge: there is nothing beyond.
    pub fn find(column: &str, values: &[&Value], best: usize, limits: Limits) -> Option<RangeEdge> {
        let numbers: Vec<f64> = values.iter().map(|v| v.as_f64()).collect::<Option<_>>()?;
        let value = *numbers.get(best)?;
        let others = || numbers.iter().copied().filter(move |&x| x != value);
        let step = others().map(|x| (x - value).abs()).min_by(f64::total_cmp)?;
        let side = if others().all(|x| x > value) {
            EdgeSide::Lowest
        } else if others().all(|x| x < value) {
            EdgeSide::Highest
        } else {
            return None;
        };
        let bound = match side {
            EdgeSide::Lowest => limits.min,
            EdgeSide::Highest => limits.max,
        };
        if bound.is_some_and(|b| (b - value).abs() <= 1e-9 * b.abs().max(1.0)) {
            return None;
        }
        Some(RangeEdge {
            column: column.to_string(),
            value,
            side,
            step,
            limit: bound,
        })
    }

    /// A value one step beyond the edge, to widen the range to.
    pub fn beyond(&self) -> f64 {
        let next = match self.side {
            EdgeSide::Lowest => self.value - self.step,
            EdgeSide::Highest => self.value + self.step,
        };
        let next = match (self.side, self.limit) {
            (EdgeSide::Lowest, Some(min)) => next.max(min),
            (EdgeSide::Highest, Some(max)) => next.min(max),
            _ => next,
        };
        // Steps like 0.05 leave binary noise (0.35000000000000003).
        (next * 1e9).round() / 1e9
    }

    /// One line for people: what was found and which way to widen.
    pub fn message(&self) -> String {
        let (end, way) = match self.side {
            EdgeSide::Lowest => ("lowest", "below"),
            EdgeSide::Highest => ("highest", "above"),
        };
        let beyond = self.beyond();
        let further = if self.limit == Some(beyond) {
            " (the parameter's bound)"
        } else {
            " or further"
        };
        format!(
            "{} = {} is the {end} value tried: the best may lie {way} it; \
             widen the range to {beyond}{further}",
            self.column, self.value
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn edge(values: &[Value], best: usize) -> Option<RangeEdge> {
        RangeEdge::find("x", &values.iter().collect::<Vec<_>>(), best, Limits::default())
    }

    #[test]
    fn the_ends_of_a_numeric_range_are_edges_and_the_inside_is_not() {
        let values: Vec<Value> = [0.4, 0.45, 0.5, 0.55].map(Value::Float).to_vec();
        let low = edge(&values, 0).unwrap();
        assert_eq!((low.side, low.value, low.beyond()), (EdgeSide::Lowest, 0.4, 0.35));
        assert_eq!(
            low.message(),
            "x = 0.4 is the lowest value tried: the best may lie below it; \
             widen the range to 0.35 or further"
        );
        let high = edge(&values, 3).unwrap();
        assert_eq!((high.side, high.beyond()), (EdgeSide::Highest, 0.6));
        assert_eq!(edge(&values, 1), None);
        assert_eq!(edge(&values, 2), None);
    }

    #[test]
    fn a_list_in_any_order_is_judged_by_value_not_position() {
        // The paper's five fractions, written from the highest down.
        let values: Vec<Value> = [0.95, 0.9, 0.85, 0.8, 0.75].map(Value::Float).to_vec();
        assert_eq!(edge(&values, 0).unwrap().side, EdgeSide::Highest);
        assert_eq!(edge(&values, 4).unwrap().side, EdgeSide::Lowest);
        assert_eq!(edge(&values, 2), None);
        let ints: Vec<Value> = [3, 1, 2].map(Value::Int).to_vec();
        assert_eq!(edge(&ints, 1).unwrap().beyond(), 0.0);
    }

    #[test]
    fn names_and_single_values_have_no_edge() {
        let names = [Value::Str("square:3".into()), Value::Str("disk:2".into())];
        assert_eq!(edge(&names, 0), None);
        assert_eq!(edge(&[Value::Float(1.0)], 0), None);
        assert_eq!(edge(&[Value::Float(1.0), Value::Float(1.0)], 0), None);
    }

    #[test]
    fn a_value_on_the_parameters_bound_is_no_edge_and_widening_stops_at_it() {
        // Eq. 3's attraction `a` is declared 0 <= a <= 1.
        let limits = Limits {
            min: Some(0.0),
            max: Some(1.0),
        };
        let values: Vec<Value> = [1.0, 0.1, 0.05].map(Value::Float).to_vec();
        let refs: Vec<&Value> = values.iter().collect();
        assert_eq!(RangeEdge::find("a", &refs, 0, limits), None);
        let low = RangeEdge::find("a", &refs, 2, limits).unwrap();
        assert_eq!(low.beyond(), 0.0);
        assert!(low
            .message()
            .ends_with("widen the range to 0 (the parameter's bound)"));
    }
}
