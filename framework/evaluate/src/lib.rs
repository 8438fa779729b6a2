//! # mmpipe-evaluate
//!
//! Every planner of the planning plugin on folders of benchmark maps,
//! tabulated per map family and planner: the run mode behind
//! `mmpipe evaluate`, as a library any program embedding the host can call.
//!
//! The paper judges its planners (Table 2, Eq. 3) on a handful of pictures.
//! An evaluation asks the questions a robot builder asks of a planner, over
//! public benchmarks: how often does it arrive, why does it stop when it
//! does not, how much longer than the shortest path is its path, how close
//! does it pass to obstacles, and how long does a query take.
//!
//! Where the problems come from ([`discover`], [`problems`]):
//!
//! * A Moving AI `.map` with its `.map.scen` beside it: a deterministic
//!   sample of the scenario's problems, evenly strided over the problems
//!   sorted by bucket (bucket = ⌊optimal length / 4⌋), so that the shortest
//!   and the longest problems are both in it; the file's optimal lengths are
//!   the reference. The scenario is read by the plugin's `scenario`
//!   operator, the one `.scen` reader.
//! * A ROS map_server YAML (with its PGM), or a `.map` without scenario:
//!   start/goal pairs drawn uniformly from the free cells with the seeded
//!   generator of the plugin API (the seed mixed with the map's path, so
//!   adding a map changes no other map's problems). The reference is
//!   `astar` with λ = 0 run on the same map; a pair it proves unreachable
//!   counts apart: a complete planner must answer `no_path` there, and that
//!   is reported as a correct answer, not as a failure.
//!
//! Every operator runs in its plugin, in pipelines built in code with the
//! host's [`PipelineBuilder`](mmpipe_host::builder::PipelineBuilder) and
//! checked and run exactly as pipeline files are ([`pipelines`]). The time
//! per query is the wall time of the planner node, as the executor measures
//! it. `hill_climb` (Table 2) has no goal: it counts as a success when its
//! walk passes through the goal, and its length is measured up to there.
//!
//! [`evaluate`] returns the outcome of every problem and the summary rows
//! ([`Evaluation`], with its Markdown, JSON and CSV forms in [`summary`]);
//! it reports its progress through a callback, so the caller decides how to
//! show it, and stops at the first bad input with an [`EvalError`] saying
//! which.
#![deny(missing_docs)]

pub mod boundaries;
pub mod discover;
pub mod pipelines;
pub mod problems;
pub mod summary;

pub use discover::{MapEntry, Source};
pub use pipelines::Outcome;
pub use problems::Problem;
pub use summary::{Folder, Row};

use mmpipe_host::{Checked, Registry, RunError, Runtime};
use std::path::PathBuf;

/// Problems per map unless told otherwise: the shared benchmark folders
/// (29 maps) then take a few minutes in release on two cores.
pub const DEFAULT_PER_MAP: usize = 200;

/// Problems per pipeline run: small enough for lively progress, large
/// enough that reloading the map and its land map costs little.
const CHUNK: usize = 10;

/// The operators an evaluation runs.
const OPERATORS: [&str; 7] = [
    "load_map",
    "load_occupancy",
    "scenario",
    "landmap",
    "astar",
    "weighted_planner",
    "hill_climb",
];

/// The planners, as `--planners` names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlannerKind {
    /// The complete A* planner (`astar`).
    Astar,
    /// The weighted planner of Eq. 3 (`weighted_planner`).
    WeightedPlanner,
    /// Hill climbing, Table 2 (`hill_climb`).
    HillClimb,
}

/// One planner with its parameters: one row per folder and family.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Planner {
    /// `astar` with clearance weight λ.
    Astar {
        /// λ (0 = shortest paths).
        lambda: f64,
    },
    /// `weighted_planner` with factor a.
    Weighted {
        /// a, in [0, 1].
        a: f64,
    },
    /// `hill_climb`.
    HillClimb,
}

impl Planner {
    /// The row label: `astar λ=0`, `weighted_planner a=0.1`, `hill_climb`.
    pub fn label(self) -> String {
        match self {
            Planner::Astar { lambda } => format!("astar λ={lambda}"),
            Planner::Weighted { a } => format!("weighted_planner a={a}"),
            Planner::HillClimb => "hill_climb".to_string(),
        }
    }

    /// The operator.
    pub fn op(self) -> &'static str {
        match self {
            Planner::Astar { .. } => "astar",
            Planner::Weighted { .. } => "weighted_planner",
            Planner::HillClimb => "hill_climb",
        }
    }

    /// The planners to run, in row order: each kind (all three when none is
    /// given) with each λ (default 0) or factor a (default 0.1), each
    /// planner once.
    pub fn list(kinds: &[PlannerKind], lambdas: &[f64], factors: &[f64]) -> Vec<Planner> {
        let kinds = if kinds.is_empty() {
            vec![
                PlannerKind::Astar,
                PlannerKind::WeightedPlanner,
                PlannerKind::HillClimb,
            ]
        } else {
            kinds.to_vec()
        };
        let lambdas = if lambdas.is_empty() { &[0.0][..] } else { lambdas };
        let factors = if factors.is_empty() { &[0.1][..] } else { factors };
        let mut out: Vec<Planner> = Vec::new();
        for kind in kinds {
            let more: Vec<Planner> = match kind {
                PlannerKind::Astar => lambdas.iter().map(|&lambda| Planner::Astar { lambda }).collect(),
                PlannerKind::WeightedPlanner => factors.iter().map(|&a| Planner::Weighted { a }).collect(),
                PlannerKind::HillClimb => vec![Planner::HillClimb],
            };
            for p in more {
                if !out.contains(&p) {
                    out.push(p);
                }
            }
        }
        out
    }
}

/// The land map's border rule (`landmap`'s `edge`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Edge {
    /// Outside the image is ignored.
    Free,
    /// The image border is a wall.
    Obstacle,
}

impl Edge {
    /// The parameter value: `free` or `obstacle`.
    pub fn as_str(self) -> &'static str {
        match self {
            Edge::Free => "free",
            Edge::Obstacle => "obstacle",
        }
    }
}

/// What to evaluate, and how.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Folders of maps (or single map files); each gets its own table.
    pub dirs: Vec<PathBuf>,
    /// The planners, in row order ([`Planner::list`]).
    pub planners: Vec<Planner>,
    /// Problems per map: a sample of the scenario, or generated pairs.
    pub per_map: usize,
    /// Structuring element of the land map.
    pub se: String,
    /// Grey-level step of the land map per dilation.
    pub step: u8,
    /// The land map's border rule.
    pub edge: Edge,
    /// Step limit of `weighted_planner` and `hill_climb` (`None`: the
    /// operators' own).
    pub max_steps: Option<u64>,
    /// Seed of the generated pairs.
    pub seed: u64,
}

/// Progress of an [`evaluate`] call, in the order it happens.
#[derive(Debug, Clone, PartialEq)]
pub enum EvalProgress<'a> {
    /// Something doubtful but not wrong in the inputs (a scenario naming
    /// another map file), said before anything runs.
    Warning(&'a str),
    /// Every input is checked; `problems` problems are about to run.
    Start {
        /// Problems in all (each run by every planner).
        problems: usize,
    },
    /// The map called `name` is read and its problems run.
    Map {
        /// [`MapEntry::name`].
        name: &'a str,
    },
    /// `problems` more problems are done.
    Done {
        /// Problems finished since the last report.
        problems: usize,
    },
}

/// Why an evaluation stopped.
#[derive(Debug)]
pub enum EvalError {
    /// A bad input: a missing folder, a folder without maps, a malformed
    /// scenario or a problem that does not fit its map (file and line), an
    /// operator the registry lacks.
    Input(String),
    /// A pipeline the evaluation built did not validate (a bad setting,
    /// such as the structuring element): the diagnostics.
    Invalid(Box<Checked>),
    /// A run failed: a malformed map, YAML or PGM (its reader names the
    /// file), a limit, a cancellation.
    Run(Vec<RunError>),
}

impl std::fmt::Display for EvalError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EvalError::Input(message) => f.write_str(message),
            EvalError::Invalid(checked) => {
                let messages: Vec<&str> = checked.problems.iter().map(|p| p.message.as_str()).collect();
                write!(f, "the pipeline is invalid: {}", messages.join("; "))
            }
            EvalError::Run(errors) => {
                let messages: Vec<String> = errors.iter().map(ToString::to_string).collect();
                write!(f, "the run failed: {}", messages.join("; "))
            }
        }
    }
}

impl std::error::Error for EvalError {}

/// One map's results.
#[derive(Debug, Clone, PartialEq)]
pub struct MapResult {
    /// The map.
    pub map: MapEntry,
    /// `outcomes[planner][problem]`, planners in [`Settings::planners`]
    /// order.
    pub outcomes: Vec<Vec<Outcome>>,
}

/// The result of [`evaluate`].
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// What was evaluated.
    pub settings: Settings,
    /// The runtime's thread count (for the record: results do not depend
    /// on it, timings do).
    pub threads: usize,
    /// Every map, in folder and name order.
    pub maps: Vec<MapResult>,
    /// The summary rows of each folder.
    pub folders: Vec<Folder>,
}

/// Runs every planner of `settings` on every map under its folders, with
/// the operators of `registry` on `rt`, and reports progress to `progress`.
///
/// Everything that can be checked before running is checked first: the
/// operators, the folders, the scenario files. A problem that does not fit
/// its map is found when that map is read.
pub fn evaluate(
    settings: &Settings,
    registry: &Registry,
    rt: &Runtime,
    progress: &mut dyn FnMut(EvalProgress<'_>),
) -> Result<Evaluation, EvalError> {
    for op in OPERATORS {
        if registry.providers(op).is_empty() {
            return Err(EvalError::Input(format!(
                "operator `{op}` is not loaded: evaluate needs the planning plugin (see `mmpipe plugins`)"
            )));
        }
    }
    let mut maps = Vec::new();
    for (i, dir) in settings.dirs.iter().enumerate() {
        maps.extend(discover::discover(dir, i).map_err(EvalError::Input)?);
    }
    let mut scenarios = Vec::with_capacity(maps.len());
    for m in &maps {
        let Source::MovingAi {
            map,
            scen: Some(scen),
        } = &m.source
        else {
            scenarios.push(None);
            continue;
        };
        let lines = problems::read_scenario(scen, registry, rt)?;
        let stem = map
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if let Some(l) = lines
            .iter()
            .find(|l| l.map.rsplit(['/', '\\']).next() != Some(stem.as_str()))
        {
            progress(EvalProgress::Warning(&format!(
                "{}:{}: the problem names map `{}`, not {stem}; using {stem}",
                scen.display(),
                l.line,
                l.map
            )));
        }
        scenarios.push(Some(lines));
    }
    let per_map = settings.per_map;
    let total = scenarios
        .iter()
        .map(|s| s.as_ref().map_or(per_map, |l| l.len().min(per_map)))
        .sum();
    progress(EvalProgress::Start { problems: total });
    let runner = pipelines::Runner {
        settings,
        registry,
        rt,
    };
    let mut results = Vec::with_capacity(maps.len());
    for (m, scenario) in maps.into_iter().zip(&scenarios) {
        progress(EvalProgress::Map { name: &m.name });
        let land = runner.land(&m)?;
        let queries = match (&m.source, scenario) {
            (
                Source::MovingAi {
                    map,
                    scen: Some(scen),
                },
                Some(lines),
            ) => {
                let file = map
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                problems::scenario_problems(scen, lines, per_map, &file, &land)
            }
            _ => problems::generated_problems(&m.name, per_map, settings.seed, &land),
        }
        .map_err(EvalError::Input)?;
        let mut outcomes = vec![Vec::new(); settings.planners.len()];
        for chunk in queries.chunks(CHUNK) {
            for (all, part) in outcomes.iter_mut().zip(runner.chunk(&m, chunk, &land)?) {
                all.extend(part);
            }
            progress(EvalProgress::Done {
                problems: chunk.len(),
            });
        }
        results.push(MapResult { map: m, outcomes });
    }
    let labels: Vec<String> = settings.planners.iter().map(|p| p.label()).collect();
    Ok(Evaluation {
        folders: summary::folders(&settings.dirs, &results, &labels),
        settings: settings.clone(),
        threads: rt.threads(),
        maps: results,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn planners_are_listed_once_each_in_order() {
        use PlannerKind::*;
        let labels = |k: &[PlannerKind], l: &[f64], a: &[f64]| {
            Planner::list(k, l, a)
                .into_iter()
                .map(Planner::label)
                .collect::<Vec<_>>()
        };
        assert_eq!(
            labels(&[], &[], &[]),
            ["astar λ=0", "weighted_planner a=0.1", "hill_climb"]
        );
        assert_eq!(
            labels(&[HillClimb, Astar, HillClimb], &[0.0, 2.0, 0.0], &[1.0]),
            ["hill_climb", "astar λ=0", "astar λ=2"]
        );
        assert_eq!(
            labels(&[WeightedPlanner], &[], &[0.05, 1.0]),
            ["weighted_planner a=0.05", "weighted_planner a=1"]
        );
    }
}
