//! The pipelines evaluation runs, built in code and checked and run exactly
//! as pipeline files are: per map, `map` (`load_map` or `load_occupancy`)
//! and `land` (`landmap`), then one planner node per problem and planner,
//! so that every operator runs in its plugin with the validation a file
//! gets, and a bad setting (`se`, say) is reported as a file's would be.
//!
//! A first run reads the map and its land map back, to check the problems
//! against the map and to draw the generated pairs; the problems then run
//! in chunks, each a pipeline of its own (the map and land map are computed
//! again, which is cheap next to the planners), so that progress can be
//! reported within a large map.

use crate::discover::{MapEntry, Source};
use crate::problems::Problem;
use crate::{EvalError, Planner, Settings};
use mmpipe_host::builder::PipelineBuilder;
use mmpipe_host::{Data, LoadOptions, Registry, RunOutput, Runtime};
use mmpipe_plugin_api::{AnyImage, Value};
use std::collections::HashMap;
use std::time::Duration;

/// A map's land map, read back from its first run.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Land {
    pub width: usize,
    pub height: usize,
    /// Row-major gray8 values (0 = obstacle).
    pub pixels: Vec<u8>,
}

impl Land {
    pub fn get(&self, (x, y): (usize, usize)) -> u8 {
        self.pixels[y * self.width + x]
    }
}

/// What one planner did on one problem.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The problem.
    pub problem: Problem,
    /// Land-map values at the start and at the goal.
    pub ends: (u8, u8),
    /// The reference length (the scenario's, or λ = 0 A*'s), if a path
    /// exists.
    pub optimal: Option<f64>,
    /// The planner's stop reason (`reached`, `stuck`, `no_path`, ...).
    pub status: String,
    /// Whether a path exists (always, for scenario problems).
    pub reachable: bool,
    /// Reached the goal (`hill_climb`: passed through it).
    pub solved: bool,
    /// Path length over the reference length, for a solved problem with a
    /// positive reference (1 when within the scenario's printing precision).
    pub ratio: Option<f64>,
    /// Smallest land-map value along the path.
    pub min_clearance: f64,
    /// Mean land-map value along the path.
    pub mean_clearance: f64,
    /// Wall time of the planner call, as the executor measured it.
    pub wall: Duration,
}

/// The outputs of a run as `(node, port, data)`.
pub(crate) fn results(out: &RunOutput) -> impl Iterator<Item = (&str, &str, &Data)> {
    out.results
        .iter()
        .map(|(node, port, data)| (node.as_str(), port.as_str(), data))
}

/// Runs the pipelines of one evaluation.
pub(crate) struct Runner<'a> {
    pub settings: &'a Settings,
    pub registry: &'a Registry,
    pub rt: &'a Runtime,
}

impl Runner<'_> {
    /// The pipeline up to the land map: nodes `map` and `land`.
    fn head(&self, entry: &MapEntry) -> PipelineBuilder {
        let (op, path) = match &entry.source {
            Source::MovingAi { map, .. } => ("load_map", map),
            Source::Occupancy { yaml } => ("load_occupancy", yaml),
        };
        let path = path.canonicalize().unwrap_or_else(|_| path.clone());
        let s = self.settings;
        let mut p = PipelineBuilder::new(format!("evaluate {}", entry.name));
        p.node("map", op)
            .param("map", "path", path.to_string_lossy().into_owned());
        p.node("land", "landmap")
            .connect("land", "map", "map.map")
            .param("land", "se", s.se.as_str())
            .param("land", "step", i64::from(s.step))
            .param("land", "edge", s.edge.as_str());
        p
    }

    /// Adds planner node `id` for problem `q`, with `optimal` as its
    /// reference length.
    fn planner(
        &self,
        p: &mut PipelineBuilder,
        id: &str,
        planner: Planner,
        q: &Problem,
        optimal: Option<f64>,
    ) {
        p.node(id, planner.op());
        match planner {
            Planner::Astar { lambda } => {
                p.connect(id, "map", "map.map")
                    .connect(id, "landmap", "land.image")
                    .param(id, "lambda", lambda);
            }
            Planner::Weighted { a } => {
                p.connect(id, "landmap", "land.image").param(id, "a", a);
            }
            Planner::HillClimb => {
                p.connect(id, "landmap", "land.image");
            }
        }
        let point = |(x, y): (usize, usize)| Value::List(vec![Value::Int(x as i64), Value::Int(y as i64)]);
        p.param(id, "start", point(q.start));
        if planner != Planner::HillClimb {
            p.param(id, "goal", point(q.goal));
            if let Some(o) = optimal.filter(|o| *o > 0.0) {
                p.param(id, "optimal", o);
            }
        }
        if let (Some(m), Planner::Weighted { .. } | Planner::HillClimb) = (self.settings.max_steps, planner) {
            p.param(id, "max_steps", i64::try_from(m).unwrap_or(i64::MAX));
        }
    }

    /// Validates and runs a pipeline.
    fn run(&self, pipeline: PipelineBuilder) -> Result<RunOutput, EvalError> {
        let checked = pipeline.check(self.registry, &LoadOptions::default());
        let Some(graph) = &checked.graph else {
            return Err(EvalError::Invalid(Box::new(checked)));
        };
        self.rt.run(graph).map_err(EvalError::Run)
    }

    /// Reads the map and returns its land map.
    pub fn land(&self, entry: &MapEntry) -> Result<Land, EvalError> {
        let out = self.run(self.head(entry))?;
        for (node, _, data) in results(&out) {
            if let ("land", Data::Image(img)) = (node, data) {
                if let AnyImage::Gray8(v) = img.view() {
                    let owned = v.to_image();
                    return Ok(Land {
                        width: owned.width(),
                        height: owned.height(),
                        pixels: owned.pixels().to_vec(),
                    });
                }
            }
        }
        Err(EvalError::Input(format!(
            "{}: the land map did not come back from the run",
            entry.name
        )))
    }

    /// Runs `problems` (one chunk) and returns, per planner, what it did on
    /// each problem.
    pub fn chunk(
        &self,
        entry: &MapEntry,
        problems: &[Problem],
        land: &Land,
    ) -> Result<Vec<Vec<Outcome>>, EvalError> {
        let planners = &self.settings.planners;
        let mut p = self.head(entry);
        for (i, q) in problems.iter().enumerate() {
            if q.optimal.is_none() {
                self.planner(
                    &mut p,
                    &format!("ref{i}"),
                    Planner::Astar { lambda: 0.0 },
                    q,
                    None,
                );
            }
            for (v, &planner) in planners.iter().enumerate() {
                self.planner(&mut p, &format!("q{i}_v{v}"), planner, q, q.optimal);
            }
        }
        let out = self.run(p)?;
        let mut paths: HashMap<&str, &Value> = HashMap::new();
        for (node, port, data) in results(&out) {
            if let ("path", Data::Value(v)) = (port, data) {
                paths.insert(node, v);
            }
        }
        let walls: HashMap<&str, Duration> = out.timings.iter().map(|t| (t.node.as_str(), t.wall)).collect();
        let missing = |id: &str| EvalError::Input(format!("{}: node `{id}` returned no path", entry.name));
        let mut table = vec![Vec::with_capacity(problems.len()); planners.len()];
        for (i, q) in problems.iter().enumerate() {
            // The reference length: the scenario's, or a λ = 0 A* run.
            let optimal = match q.optimal {
                Some(o) => Some(o),
                None => {
                    let id = format!("ref{i}");
                    let p = paths.get(id.as_str()).ok_or_else(|| missing(&id))?;
                    (status_of(p) == "reached").then(|| float(p, "length"))
                }
            };
            for (v, &planner) in planners.iter().enumerate() {
                let id = format!("q{i}_v{v}");
                let p = paths.get(id.as_str()).ok_or_else(|| missing(&id))?;
                let wall = walls.get(id.as_str()).copied().unwrap_or_default();
                table[v].push(outcome(p, planner, q, optimal, land, wall));
            }
        }
        Ok(table)
    }
}

fn status_of(path: &Value) -> String {
    path.get("status")
        .and_then(Value::as_str)
        .unwrap_or("?")
        .to_string()
}

fn float(path: &Value, key: &str) -> f64 {
    path.get(key).and_then(Value::as_f64).unwrap_or(f64::NAN)
}

fn points(path: &Value) -> Vec<(usize, usize)> {
    path.get("points")
        .and_then(Value::as_list)
        .unwrap_or(&[])
        .iter()
        .filter_map(|p| match p.as_list()? {
            [x, y] => Some((
                usize::try_from(x.as_i64()?).ok()?,
                usize::try_from(y.as_i64()?).ok()?,
            )),
            _ => None,
        })
        .collect()
}

/// Reads one planner's path table into an [`Outcome`].
fn outcome(
    path: &Value,
    planner: Planner,
    q: &Problem,
    optimal: Option<f64>,
    land: &Land,
    wall: Duration,
) -> Outcome {
    let status = status_of(path);
    // A length within the scenario's printing precision of its optimal
    // length is optimal: the printed value is the rounded one. The files
    // with 8 decimals carry errors of a few 1e-10 relative, hence the
    // relative slack, far below the smallest difference between two path
    // lengths a + b√2 on these maps (about 1e-4).
    let ratio_of = |length: f64| {
        optimal.filter(|o| *o > 0.0).map(|o| {
            if (length - o).abs() <= q.rounding.max(1e-8 * o) {
                1.0
            } else {
                length / o
            }
        })
    };
    let mut o = Outcome {
        problem: *q,
        ends: (land.get(q.start), land.get(q.goal)),
        optimal,
        reachable: optimal.is_some(),
        solved: status == "reached",
        ratio: None,
        min_clearance: float(path, "min_clearance"),
        mean_clearance: float(path, "mean_clearance"),
        wall,
        status,
    };
    if planner == Planner::HillClimb {
        // No goal: a success when the walk passes through it, measured up
        // to there with the path-table conventions (every point counts).
        let pts = points(path);
        o.solved = false;
        if let Some(end) = pts.iter().position(|&p| p == q.goal) {
            let walk = &pts[..=end];
            let length: f64 = walk
                .windows(2)
                .map(|w| {
                    if w[0].0 != w[1].0 && w[0].1 != w[1].1 {
                        std::f64::consts::SQRT_2
                    } else {
                        1.0
                    }
                })
                .sum();
            let values: Vec<f64> = walk.iter().map(|&p| f64::from(land.get(p))).collect();
            o.solved = true;
            o.ratio = ratio_of(length);
            o.min_clearance = values.iter().copied().fold(f64::INFINITY, f64::min);
            o.mean_clearance = values.iter().sum::<f64>() / values.len() as f64;
        }
    } else if o.solved {
        o.ratio = ratio_of(float(path, "length"));
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(status: &str, points: &[(i64, i64)]) -> Value {
        Value::Table(vec![
            ("status".into(), Value::from(status)),
            ("length".into(), Value::Float(2.0)),
            ("min_clearance".into(), Value::Float(8.0)),
            ("mean_clearance".into(), Value::Float(12.0)),
            (
                "points".into(),
                Value::List(
                    points
                        .iter()
                        .map(|&(x, y)| Value::List(vec![Value::Int(x), Value::Int(y)]))
                        .collect(),
                ),
            ),
        ])
    }

    #[test]
    fn outcomes_score_lengths_and_hill_climbing_by_passing_the_goal() {
        let land = Land {
            width: 3,
            height: 1,
            pixels: vec![8, 16, 24],
        };
        let q = Problem {
            start: (0, 0),
            goal: (2, 0),
            optimal: Some(2.0),
            rounding: 0.005,
        };
        let wall = Duration::from_millis(3);
        let astar = outcome(
            &path("reached", &[]),
            Planner::Astar { lambda: 0.0 },
            &q,
            q.optimal,
            &land,
            wall,
        );
        assert_eq!(
            (astar.solved, astar.ratio, astar.ends),
            (true, Some(1.0), (8, 24))
        );
        assert_eq!((astar.min_clearance, astar.mean_clearance), (8.0, 12.0));
        let stuck = outcome(
            &path("stuck", &[]),
            Planner::Weighted { a: 0.1 },
            &q,
            q.optimal,
            &land,
            wall,
        );
        assert_eq!((stuck.solved, stuck.ratio), (false, None));
        let through = path("stuck", &[(0, 0), (1, 0), (2, 0), (1, 0)]);
        let hill = outcome(&through, Planner::HillClimb, &q, q.optimal, &land, wall);
        assert_eq!((hill.solved, hill.ratio), (true, Some(1.0)));
        assert_eq!((hill.min_clearance, hill.mean_clearance), (8.0, 16.0));
        let unreachable = outcome(
            &path("no_path", &[]),
            Planner::Astar { lambda: 0.0 },
            &q,
            None,
            &land,
            wall,
        );
        assert!(!unreachable.reachable && !unreachable.solved);
    }
}
