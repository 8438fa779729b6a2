//! `mmpipe evaluate DIR...`: every planner on folders of benchmark maps,
//! tabulated per map family and planner.
//!
//! The evaluation itself is the library `mmpipe_evaluate` (problems,
//! pipelines, summaries), so that other programs embedding the host run
//! the same one; this is its command line: the arguments, a progress bar
//! on stderr, where the tables and the CSV go, and the exit codes (2 for a
//! bad input, 1 for a failed run, as every command).

use crate::report;
use clap::Args;
use mmpipe_evaluate::{EvalError, EvalProgress, Planner, Settings, DEFAULT_PER_MAP};
use mmpipe_host::{Registry, Runtime};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `mmpipe evaluate`.
#[derive(Debug, Args)]
pub struct EvaluateArgs {
    /// Folders of maps: Moving AI families (sub-folders of .map + .map.scen files) and/or ROS map_server maps (.yaml + .pgm).
    #[arg(value_name = "DIR", required = true)]
    dirs: Vec<PathBuf>,
    /// Planners to run, comma-separated [default: astar,weighted_planner,hill_climb].
    #[arg(long, value_enum, value_delimiter = ',', value_name = "LIST")]
    planners: Vec<PlannerKind>,
    /// Problems per map: a sample of the scenario file, or generated start/goal pairs.
    #[arg(long = "per-map", value_name = "N", default_value_t = DEFAULT_PER_MAP as u64, value_parser = clap::value_parser!(u64).range(1..))]
    per_map: u64,
    /// Factor a of the weighted planner (Eq. 3), 0 ≤ a ≤ 1; a comma-separated list runs one row per value [default: 0.1].
    #[arg(long = "a", value_delimiter = ',', value_name = "A", value_parser = parse_a)]
    a: Vec<f64>,
    /// Clearance weight λ of astar (0 = shortest paths); a comma-separated list runs one row per value [default: 0].
    #[arg(long, value_delimiter = ',', value_name = "LAMBDA", value_parser = parse_lambda)]
    lambda: Vec<f64>,
    /// Structuring element of the land map.
    #[arg(long, value_name = "SE", default_value = "square:3")]
    se: String,
    /// Grey-level step of the land map per dilation.
    #[arg(long, value_name = "N", default_value_t = 8, value_parser = clap::value_parser!(u8).range(1..))]
    step: u8,
    /// Outside the image, for the land map: ignored (`free`) or a wall (`obstacle`).
    #[arg(long, value_enum, default_value_t = Edge::Free)]
    edge: Edge,
    /// Step limit of weighted_planner and hill_climb (default: the operators' own).
    #[arg(long = "max-steps", value_name = "N")]
    max_steps: Option<u64>,
    /// Seed of the generated start/goal pairs (maps without a scenario file).
    #[arg(long, value_name = "N", default_value_t = 1)]
    seed: u64,
    /// Print the summary as JSON instead of tables.
    #[arg(long)]
    json: bool,
    /// Also write the tables, as Markdown, to FILE.
    #[arg(long, value_name = "FILE.md")]
    output: Option<PathBuf>,
    /// Also write one line per problem and planner (map, start, goal, their land-map values, reference length, status, ratio, clearances, time) to FILE.
    #[arg(long, value_name = "FILE.csv")]
    csv: Option<PathBuf>,
}

fn parse_a(s: &str) -> Result<f64, String> {
    let a: f64 = s.trim().parse().map_err(|_| format!("`{s}` is not a number"))?;
    if (0.0..=1.0).contains(&a) {
        Ok(a)
    } else {
        Err(format!("a must be in [0, 1] (Eq. 3), got {a}"))
    }
}

fn parse_lambda(s: &str) -> Result<f64, String> {
    let l: f64 = s.trim().parse().map_err(|_| format!("`{s}` is not a number"))?;
    if l >= 0.0 && l.is_finite() {
        Ok(l)
    } else {
        Err(format!("lambda must be a finite number >= 0, got {l}"))
    }
}

/// The planners `--planners` can name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum PlannerKind {
    /// The complete A* planner.
    #[value(name = "astar")]
    Astar,
    /// The weighted planner of Eq. 3.
    #[value(name = "weighted_planner")]
    WeightedPlanner,
    /// Hill climbing, Table 2.
    #[value(name = "hill_climb")]
    HillClimb,
}

/// The land map's border rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Edge {
    /// Outside the image is ignored.
    Free,
    /// The image border is a wall.
    Obstacle,
}

impl EvaluateArgs {
    fn settings(&self) -> Settings {
        let kinds: Vec<mmpipe_evaluate::PlannerKind> = self
            .planners
            .iter()
            .map(|k| match k {
                PlannerKind::Astar => mmpipe_evaluate::PlannerKind::Astar,
                PlannerKind::WeightedPlanner => mmpipe_evaluate::PlannerKind::WeightedPlanner,
                PlannerKind::HillClimb => mmpipe_evaluate::PlannerKind::HillClimb,
            })
            .collect();
        Settings {
            dirs: self.dirs.clone(),
            planners: Planner::list(&kinds, &self.lambda, &self.a),
            per_map: usize::try_from(self.per_map).unwrap_or(usize::MAX),
            se: self.se.clone(),
            step: self.step,
            edge: match self.edge {
                Edge::Free => mmpipe_evaluate::Edge::Free,
                Edge::Obstacle => mmpipe_evaluate::Edge::Obstacle,
            },
            max_steps: self.max_steps,
            seed: self.seed,
        }
    }
}

/// Runs `mmpipe evaluate`.
pub fn evaluate(
    args: &EvaluateArgs,
    registry: &Registry,
    rt: &Runtime,
    quiet: bool,
    color: bool,
) -> ExitCode {
    let mut bar: Option<indicatif::ProgressBar> = None;
    let result = mmpipe_evaluate::evaluate(&args.settings(), registry, rt, &mut |p| match p {
        EvalProgress::Warning(w) if !quiet => eprintln!("warning: {w}"),
        EvalProgress::Warning(_) => {}
        EvalProgress::Start { problems } => {
            let b = if quiet {
                indicatif::ProgressBar::hidden()
            } else {
                indicatif::ProgressBar::new(problems as u64)
            };
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} problems, {elapsed} elapsed, ETA {eta} {msg}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar = Some(b);
        }
        EvalProgress::Map { name } => bar.iter().for_each(|b| b.set_message(name.to_string())),
        EvalProgress::Done { problems } => bar.iter().for_each(|b| b.inc(problems as u64)),
    });
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let evaluation = match result {
        Ok(e) => e,
        Err(EvalError::Input(e)) => return report::usage_error(&e),
        Err(EvalError::Invalid(checked)) => {
            eprint!(
                "{}",
                mmpipe_host::diagnostic::render(&checked.problems, &checked.sources, color)
            );
            return report::invalid(&checked.problems);
        }
        Err(EvalError::Run(errors)) => return report::run_failed(&errors),
    };
    let md = evaluation.markdown();
    if let Some(path) = &args.csv {
        if let Err(code) = report::write_output(path, evaluation.csv().as_bytes(), quiet) {
            return code;
        }
    }
    if let Some(path) = &args.output {
        if let Err(code) = report::write_output(path, md.as_bytes(), quiet) {
            return code;
        }
    }
    if args.json {
        println!("{}", evaluation.json());
    } else {
        print!("{md}");
    }
    ExitCode::SUCCESS
}
