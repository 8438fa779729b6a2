//! `mmpipe evaluate DIR...`: every planner on folders of benchmark maps,
//! tabulated per map family and planner.
//!
//! The paper judges its planners (Table 2, Eq. 3) on a handful of pictures.
//! This command asks the questions a robot builder asks of a planner, over
//! public benchmarks: how often does it arrive, why does it stop when it does
//! not, how much longer than the shortest path is its path, how close does
//! it pass to obstacles, and how long does a query take.
//!
//! Where the problems come from:
//!
//! * A Moving AI `.map` with its `.map.scen` beside it: a deterministic
//!   sample of the scenario's problems, evenly strided over the problems
//!   sorted by bucket (bucket = ⌊optimal length / 4⌋), so that the shortest
//!   and the longest problems are both in it; the file's optimal lengths are
//!   the reference.
//! * A ROS map_server YAML (with its PGM), or a `.map` without scenario:
//!   start/goal pairs drawn uniformly from the free cells with a seeded
//!   generator (the seed mixed with the map's path, so adding a map changes
//!   no other map's problems). The reference is `astar` with λ = 0 run on
//!   the same map; a pair it proves unreachable counts apart: a complete
//!   planner must answer `no_path` there, and that is reported as a
//!   correct answer, not as a failure.
//!
//! Every operator runs in its plugin, through the same validation and
//! executor a pipeline file gets: for each map, the command writes a
//! pipeline (`load_map` or `load_occupancy`, `landmap`, then one planner
//! node per problem and planner) as TOML text and hands it to the host. A
//! first small run reads the map and its land map back, to check the
//! problems against the map and to draw the generated pairs; the problems
//! then run in chunks, so the progress bar moves within a large map. The
//! time per query is the wall time of the planner node, as the executor
//! measures it.
//!
//! `hill_climb` (Table 2) has no goal: it counts as a success when its walk
//! passes through the goal, and its length is measured up to there.

use crate::report;
use clap::Args;
use mmpipe_host::{load_text, Data, LoadOptions, Registry, RunOutput, Runtime};
use mmpipe_plugin_api::{AnyImage, Value};
use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// Problems per map unless `--per-map` says otherwise: the shared benchmark
/// folders (29 maps) then take a few minutes in release on two cores.
pub const DEFAULT_PER_MAP: u64 = 200;

/// Problems per pipeline run: small enough for a lively progress bar, large
/// enough that reloading the map and its land map costs little.
const CHUNK: usize = 10;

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
    #[arg(long = "per-map", value_name = "N", default_value_t = DEFAULT_PER_MAP, value_parser = clap::value_parser!(u64).range(1..))]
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

impl std::fmt::Display for Edge {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Edge::Free => "free",
            Edge::Obstacle => "obstacle",
        })
    }
}

/// One planner with its parameters: one row group of the table.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Variant {
    Astar { lambda: f64 },
    Weighted { a: f64 },
    Hill,
}

impl Variant {
    fn label(self) -> String {
        match self {
            Variant::Astar { lambda } => format!("astar λ={lambda}"),
            Variant::Weighted { a } => format!("weighted_planner a={a}"),
            Variant::Hill => "hill_climb".to_string(),
        }
    }

    fn op(self) -> &'static str {
        match self {
            Variant::Astar { .. } => "astar",
            Variant::Weighted { .. } => "weighted_planner",
            Variant::Hill => "hill_climb",
        }
    }
}

fn variants(args: &EvaluateArgs) -> Vec<Variant> {
    let kinds = if args.planners.is_empty() {
        vec![
            PlannerKind::Astar,
            PlannerKind::WeightedPlanner,
            PlannerKind::HillClimb,
        ]
    } else {
        let mut k = args.planners.clone();
        k.dedup();
        k
    };
    let lambdas = if args.lambda.is_empty() {
        vec![0.0]
    } else {
        args.lambda.clone()
    };
    let factors = if args.a.is_empty() {
        vec![0.1]
    } else {
        args.a.clone()
    };
    let mut out = Vec::new();
    for kind in kinds {
        match kind {
            PlannerKind::Astar => out.extend(lambdas.iter().map(|&lambda| Variant::Astar { lambda })),
            PlannerKind::WeightedPlanner => out.extend(factors.iter().map(|&a| Variant::Weighted { a })),
            PlannerKind::HillClimb => out.push(Variant::Hill),
        }
    }
    let mut unique: Vec<Variant> = Vec::new();
    for v in out {
        if !unique.contains(&v) {
            unique.push(v);
        }
    }
    unique
}

/// Where a map and its problems come from.
#[derive(Debug, Clone)]
enum Source {
    /// A Moving AI `.map`, with its `.scen` when there is one.
    MovingAi { map: PathBuf, scen: Option<PathBuf> },
    /// A ROS map_server YAML.
    Occupancy { yaml: PathBuf },
}

/// One map found under a folder.
#[derive(Debug, Clone)]
struct MapEntry {
    /// Which `DIR` argument it was found under.
    dir: usize,
    /// The first folder below `DIR` (or `DIR`'s own name).
    family: String,
    /// Path below `DIR`, with `/` separators: the map's name in messages
    /// and the seed of its generated pairs.
    name: String,
    source: Source,
}

/// Lists the maps under `dir` (recursively, in name order).
fn discover(dir: &Path, index: usize) -> Result<Vec<MapEntry>, String> {
    let meta = std::fs::metadata(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let own_name = |p: &Path| {
        p.canonicalize()
            .ok()
            .and_then(|c| c.file_name().map(|n| n.to_string_lossy().into_owned()))
            .unwrap_or_else(|| p.display().to_string())
    };
    let mut files = Vec::new();
    let root = if meta.is_file() {
        files.push(dir.to_path_buf());
        dir.parent().unwrap_or(Path::new(".")).to_path_buf()
    } else {
        let mut stack = vec![dir.to_path_buf()];
        while let Some(d) = stack.pop() {
            let mut entries: Vec<PathBuf> = std::fs::read_dir(&d)
                .map_err(|e| format!("cannot list {}: {e}", d.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .collect();
            entries.sort();
            for p in entries.into_iter().rev() {
                if p.is_dir() {
                    stack.push(p);
                } else {
                    files.push(p);
                }
            }
        }
        files.sort();
        dir.to_path_buf()
    };
    let mut maps = Vec::new();
    for file in files {
        let ext = file
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        let source = match ext.as_str() {
            "map" => {
                let scen = PathBuf::from(format!("{}.scen", file.display()));
                Source::MovingAi {
                    map: file.clone(),
                    scen: scen.is_file().then_some(scen),
                }
            }
            "yaml" | "yml" => Source::Occupancy { yaml: file.clone() },
            _ => continue,
        };
        let rel = file.strip_prefix(&root).unwrap_or(&file);
        let parts: Vec<String> = rel
            .components()
            .map(|c| c.as_os_str().to_string_lossy().into_owned())
            .collect();
        let family = if parts.len() > 1 {
            parts[0].clone()
        } else {
            own_name(&root)
        };
        maps.push(MapEntry {
            dir: index,
            family,
            name: parts.join("/"),
            source,
        });
    }
    if maps.is_empty() && meta.is_file() {
        return Err(format!(
            "{} is not a map: give a folder, a Moving AI .map or a ROS map_server .yaml",
            dir.display()
        ));
    }
    if maps.is_empty() {
        return Err(format!(
            "{} holds no maps (Moving AI .map files, or ROS map_server .yaml files with their .pgm)",
            dir.display()
        ));
    }
    Ok(maps)
}

/// One line of a `.scen` file.
#[derive(Debug, Clone)]
struct ScenLine {
    line: usize,
    bucket: u32,
    map: String,
    width: usize,
    height: usize,
    start: (usize, usize),
    goal: (usize, usize),
    optimal: f64,
    /// Half a unit of the last printed digit of `optimal`: the files print
    /// rounded lengths (2 to 8 decimals), so a path within this of the
    /// printed value is optimal.
    rounding: f64,
}

/// Reads a Moving AI scenario file; errors name the file and the line.
fn read_scen(path: &Path) -> Result<Vec<ScenLine>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let at = |line: usize, what: String| format!("{}:{line}: {what}", path.display());
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, l)) if l.split_whitespace().next() == Some("version") => {}
        Some((_, l)) => {
            return Err(at(
                1,
                format!(
                    "expected `version 1`, found \"{}\" (is this a .scen file?)",
                    l.trim_end()
                ),
            ))
        }
        None => {
            return Err(format!(
                "{} is empty (a .scen file starts with `version 1`)",
                path.display()
            ))
        }
    }
    let mut out = Vec::new();
    for (i, l) in lines {
        let line = i + 1;
        let f: Vec<&str> = l.split_whitespace().collect();
        if f.is_empty() {
            continue;
        }
        if f.len() != 9 {
            return Err(at(
                line,
                format!(
                    "expected 9 fields (bucket map width height start-x start-y goal-x goal-y optimal), found {}",
                    f.len()
                ),
            ));
        }
        let int = |k: usize, what: &str| -> Result<usize, String> {
            f[k].parse::<usize>().map_err(|_| {
                at(
                    line,
                    format!(
                        "{what} (column {}) is not a non-negative integer: \"{}\"",
                        k + 1,
                        f[k]
                    ),
                )
            })
        };
        let optimal: f64 = f[8]
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite() && *v >= 0.0)
            .ok_or_else(|| {
                at(
                    line,
                    format!("optimal length (column 9) is not a number: \"{}\"", f[8]),
                )
            })?;
        out.push(ScenLine {
            line,
            bucket: int(0, "bucket")? as u32,
            map: f[1].to_string(),
            width: int(2, "width")?,
            height: int(3, "height")?,
            start: (int(4, "start x")?, int(5, "start y")?),
            goal: (int(6, "goal x")?, int(7, "goal y")?),
            optimal,
            rounding: 0.5 * 10f64.powi(-(f[8].split_once('.').map_or(0, |(_, d)| d.len()) as i32)),
        });
    }
    if out.is_empty() {
        return Err(format!("{} lists no problems", path.display()));
    }
    Ok(out)
}

/// `n` problems of `scen`, evenly strided over the problems sorted by bucket
/// (file order within a bucket): the first and the last are always in it.
fn sample(scen: &[ScenLine], n: usize) -> Vec<ScenLine> {
    let mut order: Vec<usize> = (0..scen.len()).collect();
    order.sort_by_key(|&i| (scen[i].bucket, i));
    if n >= order.len() {
        return order.into_iter().map(|i| scen[i].clone()).collect();
    }
    if n == 1 {
        return vec![scen[order[order.len() / 2]].clone()];
    }
    (0..n)
        .map(|k| scen[order[k * (order.len() - 1) / (n - 1)]].clone())
        .collect()
}

/// A small, fixed pseudo-random generator (SplitMix64): the generated pairs
/// must not change with a dependency's version.
#[derive(Debug)]
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (n > 0).
    fn below(&mut self, n: usize) -> usize {
        ((u128::from(self.next()) * n as u128) >> 64) as usize
    }
}

/// FNV-1a of a map's name: mixes the name into the seed.
fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// One start/goal problem.
#[derive(Debug, Clone, Copy)]
struct Query {
    start: (usize, usize),
    goal: (usize, usize),
    /// The scenario's optimal length, or `None` for a generated pair (the
    /// reference run measures it).
    optimal: Option<f64>,
    /// How far from `optimal` a length still counts as optimal (the
    /// scenario's printing precision; 0 for generated pairs).
    rounding: f64,
}

/// A map's land map, read back from the first run.
#[derive(Debug)]
struct Land {
    width: usize,
    height: usize,
    pixels: Vec<u8>,
}

impl Land {
    fn get(&self, (x, y): (usize, usize)) -> u8 {
        self.pixels[y * self.width + x]
    }
}

/// What one planner did on one problem.
#[derive(Debug, Clone)]
struct Outcome {
    /// The problem.
    query: Query,
    /// Land-map values at the start and at the goal.
    ends: (u8, u8),
    /// The reference length (scenario, or λ = 0 A*), if a path exists.
    optimal: Option<f64>,
    status: String,
    /// Whether a path exists (always, for scenario problems).
    reachable: bool,
    /// Reached the goal (hill climbing: passed through it).
    solved: bool,
    ratio: Option<f64>,
    min_clearance: f64,
    mean_clearance: f64,
    wall: Duration,
}

/// Everything `evaluate` settles before running, shared by its steps.
struct Plan<'a> {
    args: &'a EvaluateArgs,
    registry: &'a Registry,
    rt: &'a Runtime,
    color: bool,
    variants: Vec<Variant>,
}

/// Why evaluation stopped early.
enum Stop {
    /// A bad input (exit 2 after the message).
    Invalid(String),
    /// Already reported (exit code given).
    Code(ExitCode),
}

fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

fn toml_float(v: f64) -> String {
    let s = format!("{v:?}");
    if s.contains(['.', 'e', 'E']) {
        s
    } else {
        format!("{s}.0")
    }
}

fn toml_point((x, y): (usize, usize)) -> String {
    format!("[{x}, {y}]")
}

impl Plan<'_> {
    /// The pipeline text up to the land map: `map` and `land` nodes.
    fn head(&self, entry: &MapEntry) -> String {
        let (op, path) = match &entry.source {
            Source::MovingAi { map, .. } => ("load_map", map),
            Source::Occupancy { yaml } => ("load_occupancy", yaml),
        };
        let path = path.canonicalize().unwrap_or_else(|_| path.clone());
        format!(
            "[pipeline]\nname = {}\n\n[nodes.map]\nop = \"{op}\"\npath = {}\n\n\
             [nodes.land]\nop = \"landmap\"\ninputs = {{ map = \"map.map\" }}\nse = {}\nstep = {}\nedge = \"{}\"\n",
            toml_string(&format!("evaluate {}", entry.name)),
            toml_string(&path.to_string_lossy()),
            toml_string(&self.args.se),
            self.args.step,
            self.args.edge,
        )
    }

    /// One planner node.
    fn node(&self, id: &str, variant: Variant, q: &Query, optimal: Option<f64>) -> String {
        let mut s = format!("\n[nodes.{id}]\nop = \"{}\"\n", variant.op());
        match variant {
            Variant::Astar { lambda } => {
                s.push_str("inputs = { map = \"map.map\", landmap = \"land.image\" }\n");
                let _ = writeln!(s, "lambda = {}", toml_float(lambda));
            }
            Variant::Weighted { a } => {
                s.push_str("inputs = { landmap = \"land.image\" }\n");
                let _ = writeln!(s, "a = {}", toml_float(a));
            }
            Variant::Hill => s.push_str("inputs = { landmap = \"land.image\" }\n"),
        }
        let _ = writeln!(s, "start = {}", toml_point(q.start));
        if variant != Variant::Hill {
            let _ = writeln!(s, "goal = {}", toml_point(q.goal));
            if let Some(o) = optimal.filter(|o| *o > 0.0) {
                let _ = writeln!(s, "optimal = {}", toml_float(o));
            }
        }
        if let (Some(m), Variant::Weighted { .. } | Variant::Hill) = (self.args.max_steps, variant) {
            let _ = writeln!(s, "max_steps = {m}");
        }
        s
    }

    /// Validates and runs a generated pipeline.
    fn run(&self, entry: &MapEntry, text: &str) -> Result<RunOutput, Stop> {
        let checked = load_text(
            &format!("mmpipe evaluate ({})", entry.name),
            text,
            &std::env::current_dir().unwrap_or_default(),
            &LoadOptions::default(),
            self.registry,
        );
        let Some(graph) = checked.graph else {
            eprint!(
                "{}",
                mmpipe_host::diagnostic::render(&checked.problems, &checked.sources, self.color)
            );
            return Err(Stop::Code(report::invalid(&checked.problems)));
        };
        self.rt
            .run(&graph)
            .map_err(|errors| Stop::Code(report::run_failed(&errors)))
    }

    /// Reads the map and returns its land map.
    fn land(&self, entry: &MapEntry) -> Result<Land, Stop> {
        let out = self.run(entry, &self.head(entry))?;
        for (node, _, data) in &out.results {
            if let (true, Data::Image(img)) = (node == "land", data) {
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
        Err(Stop::Invalid(format!(
            "{}: the land map did not come back from the run",
            entry.name
        )))
    }

    /// The map's problems, checked against the map.
    fn queries(
        &self,
        entry: &MapEntry,
        scen: Option<&(PathBuf, Vec<ScenLine>)>,
        land: &Land,
    ) -> Result<Vec<Query>, String> {
        let n = self.args.per_map as usize;
        if let Some((path, lines)) = scen {
            let file = match &entry.source {
                Source::MovingAi { map, .. } => map.file_name().map(|n| n.to_string_lossy().into_owned()),
                Source::Occupancy { .. } => None,
            }
            .unwrap_or_default();
            let mut out = Vec::new();
            for p in sample(lines, n) {
                let at = |what: String| format!("{}:{}: {what}", path.display(), p.line);
                if (p.width, p.height) != (land.width, land.height) {
                    return Err(at(format!(
                        "the problem is for a {}x{} map, but {file} is {}x{}",
                        p.width, p.height, land.width, land.height
                    )));
                }
                for (what, pt) in [("start", p.start), ("goal", p.goal)] {
                    if pt.0 >= land.width || pt.1 >= land.height {
                        return Err(at(format!(
                            "{what} ({}, {}) is outside the {}x{} map",
                            pt.0, pt.1, land.width, land.height
                        )));
                    }
                    if land.get(pt) == 0 {
                        return Err(at(format!(
                            "{what} ({}, {}) is on an obstacle of {file}",
                            pt.0, pt.1
                        )));
                    }
                }
                out.push(Query {
                    start: p.start,
                    goal: p.goal,
                    optimal: Some(p.optimal),
                    rounding: p.rounding,
                });
            }
            return Ok(out);
        }
        let free: Vec<usize> = (0..land.pixels.len()).filter(|&i| land.pixels[i] > 0).collect();
        if free.len() < 2 {
            return Err(format!(
                "{}: fewer than two free cells, no start/goal pair can be drawn",
                entry.name
            ));
        }
        let mut rng = SplitMix(self.args.seed ^ fnv1a(&entry.name));
        let cell = |i: usize| (i % land.width, i / land.width);
        Ok((0..n)
            .map(|_| {
                let s = rng.below(free.len());
                let mut g = rng.below(free.len() - 1);
                if g >= s {
                    g += 1;
                }
                Query {
                    start: cell(free[s]),
                    goal: cell(free[g]),
                    optimal: None,
                    rounding: 0.0,
                }
            })
            .collect())
    }

    /// Runs `queries` (one chunk) and returns, per variant, what each
    /// planner did on each query.
    fn chunk(&self, entry: &MapEntry, queries: &[Query], land: &Land) -> Result<Vec<Vec<Outcome>>, Stop> {
        let mut text = self.head(entry);
        for (i, q) in queries.iter().enumerate() {
            if q.optimal.is_none() {
                text.push_str(&self.node(&format!("ref{i}"), Variant::Astar { lambda: 0.0 }, q, None));
            }
            for (v, &variant) in self.variants.iter().enumerate() {
                text.push_str(&self.node(&format!("q{i}_v{v}"), variant, q, q.optimal));
            }
        }
        let out = self.run(entry, &text)?;
        let mut paths: HashMap<&str, &Value> = HashMap::new();
        for (node, port, data) in &out.results {
            if let (true, Data::Value(v)) = (port == "path", data) {
                paths.insert(node.as_str(), v);
            }
        }
        let walls: HashMap<&str, Duration> = out.timings.iter().map(|t| (t.node.as_str(), t.wall)).collect();
        let missing = |id: &str| Stop::Invalid(format!("{}: node `{id}` returned no path", entry.name));
        let mut table = vec![Vec::with_capacity(queries.len()); self.variants.len()];
        for (i, q) in queries.iter().enumerate() {
            // The reference length: the scenario's, or a λ = 0 A* run.
            let optimal = match q.optimal {
                Some(o) => Some(o),
                None => {
                    let id = format!("ref{i}");
                    let p = paths.get(id.as_str()).ok_or_else(|| missing(&id))?;
                    (status_of(p) == "reached").then(|| float(p, "length"))
                }
            };
            for (v, &variant) in self.variants.iter().enumerate() {
                let id = format!("q{i}_v{v}");
                let p = paths.get(id.as_str()).ok_or_else(|| missing(&id))?;
                let wall = walls.get(id.as_str()).copied().unwrap_or_default();
                table[v].push(outcome(p, variant, q, optimal, land, wall));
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
    variant: Variant,
    q: &Query,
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
        query: *q,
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
    if variant == Variant::Hill {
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

/// The summary of one planner over a group of problems.
#[derive(Debug, Clone)]
struct Row {
    family: String,
    planner: String,
    problems: usize,
    reachable: usize,
    solved: usize,
    stops: BTreeMap<String, usize>,
    unreachable: usize,
    no_path_unreachable: usize,
    ratio_mean: Option<f64>,
    ratio_median: Option<f64>,
    ratio_max: Option<f64>,
    min_clearance: Option<f64>,
    mean_clearance: Option<f64>,
    median_ms: Option<f64>,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    })
}

fn summarize(family: &str, planner: &str, outcomes: &[&Outcome]) -> Row {
    let mut stops = BTreeMap::new();
    for o in outcomes {
        *stops.entry(o.status.clone()).or_insert(0) += 1;
    }
    let solved: Vec<&&Outcome> = outcomes.iter().filter(|o| o.solved && o.reachable).collect();
    let ratios: Vec<f64> = solved.iter().filter_map(|o| o.ratio).collect();
    let unreachable: Vec<&&Outcome> = outcomes.iter().filter(|o| !o.reachable).collect();
    Row {
        family: family.to_string(),
        planner: planner.to_string(),
        problems: outcomes.len(),
        reachable: outcomes.len() - unreachable.len(),
        solved: solved.len(),
        stops,
        unreachable: unreachable.len(),
        no_path_unreachable: unreachable.iter().filter(|o| o.status == "no_path").count(),
        ratio_mean: (!ratios.is_empty()).then(|| ratios.iter().sum::<f64>() / ratios.len() as f64),
        ratio_max: ratios.iter().copied().reduce(f64::max),
        ratio_median: median(ratios),
        min_clearance: solved.iter().map(|o| o.min_clearance).reduce(f64::min),
        mean_clearance: (!solved.is_empty())
            .then(|| solved.iter().map(|o| o.mean_clearance).sum::<f64>() / solved.len() as f64),
        median_ms: median(outcomes.iter().map(|o| o.wall.as_secs_f64() * 1e3).collect()),
    }
}

impl Row {
    fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "family": self.family,
            "planner": self.planner,
            "problems": self.problems,
            "reachable": self.reachable,
            "solved": self.solved,
            "success_rate": (self.reachable > 0).then(|| self.solved as f64 / self.reachable as f64),
            "stops": self.stops,
            "unreachable": self.unreachable,
            "no_path_on_unreachable": self.no_path_unreachable,
            "ratio_mean": self.ratio_mean,
            "ratio_median": self.ratio_median,
            "ratio_max": self.ratio_max,
            "min_clearance": self.min_clearance,
            "mean_clearance": self.mean_clearance,
            "median_ms": self.median_ms,
        })
    }
}

/// The Markdown table of one folder's rows.
fn table(rows: &[Row]) -> String {
    let fmt = |v: Option<f64>, digits: usize| v.map_or_else(|| "—".to_string(), |v| format!("{v:.digits$}"));
    let mut s = String::from(
        "| family | planner | problems | success | stop reasons | unreachable → no_path | length/optimal mean | median | max | min clearance | mean clearance | median ms |\n\
         |---|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        let success = if r.reachable == 0 {
            "—".to_string()
        } else {
            format!(
                "{}/{} ({:.1}%)",
                r.solved,
                r.reachable,
                100.0 * r.solved as f64 / r.reachable as f64
            )
        };
        let stops: Vec<String> = r.stops.iter().map(|(k, n)| format!("{k} {n}")).collect();
        let unreachable = if r.unreachable == 0 {
            "—".to_string()
        } else {
            format!("{}/{}", r.no_path_unreachable, r.unreachable)
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {success} | {} | {unreachable} | {} | {} | {} | {} | {} | {} |",
            r.family,
            r.planner,
            r.problems,
            stops.join(", "),
            fmt(r.ratio_mean, 3),
            fmt(r.ratio_median, 3),
            fmt(r.ratio_max, 3),
            fmt(r.min_clearance, 0),
            fmt(r.mean_clearance, 1),
            fmt(r.median_ms, 3),
        );
    }
    s
}

/// One CSV line per problem and planner, for analyses the tables do not
/// make (success against problem length, say).
fn problems_csv(maps: &[MapEntry], variants: &[Variant], results: &[Vec<Vec<Outcome>>]) -> String {
    let mut s = String::from(
        "family,map,planner,start_x,start_y,goal_x,goal_y,start_land,goal_land,reference,status,solved,ratio,min_clearance,mean_clearance,ms\n",
    );
    let opt = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
    for (m, per_variant) in maps.iter().zip(results) {
        for (variant, outcomes) in variants.iter().zip(per_variant) {
            for o in outcomes {
                let _ = writeln!(
                    s,
                    "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.4}",
                    m.family,
                    m.name,
                    variant.label(),
                    o.query.start.0,
                    o.query.start.1,
                    o.query.goal.0,
                    o.query.goal.1,
                    o.ends.0,
                    o.ends.1,
                    opt(o.optimal),
                    o.status,
                    u8::from(o.solved),
                    opt(o.ratio),
                    if o.solved {
                        o.min_clearance.to_string()
                    } else {
                        String::new()
                    },
                    if o.solved {
                        o.mean_clearance.to_string()
                    } else {
                        String::new()
                    },
                    o.wall.as_secs_f64() * 1e3,
                );
            }
        }
    }
    s
}

/// Ends the command early: clears the bar, then reports.
fn stopped(stop: Stop, bar: &indicatif::ProgressBar) -> ExitCode {
    bar.finish_and_clear();
    match stop {
        Stop::Invalid(e) => report::usage_error(&e),
        Stop::Code(c) => c,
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
    for op in [
        "load_map",
        "load_occupancy",
        "landmap",
        "astar",
        "weighted_planner",
        "hill_climb",
    ] {
        if registry.providers(op).is_empty() {
            return report::usage_error(&format!(
                "operator `{op}` is not loaded: evaluate needs the planning plugin (see `mmpipe plugins`)"
            ));
        }
    }
    // Everything that can be checked before running is checked first.
    let mut maps = Vec::new();
    for (i, dir) in args.dirs.iter().enumerate() {
        match discover(dir, i) {
            Ok(m) => maps.extend(m),
            Err(e) => return report::usage_error(&e),
        }
    }
    let mut scens: Vec<Option<(PathBuf, Vec<ScenLine>)>> = Vec::with_capacity(maps.len());
    for m in &maps {
        scens.push(match &m.source {
            Source::MovingAi {
                map,
                scen: Some(scen),
            } => match read_scen(scen) {
                Ok(lines) => {
                    let stem = map
                        .file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .unwrap_or_default();
                    if let Some(l) = lines
                        .iter()
                        .find(|l| l.map.rsplit(['/', '\\']).next() != Some(stem.as_str()))
                    {
                        if !quiet {
                            eprintln!(
                                "warning: {}:{}: the problem names map `{}`, not {stem}; using {stem}",
                                scen.display(),
                                l.line,
                                l.map
                            );
                        }
                    }
                    Some((scen.clone(), lines))
                }
                Err(e) => return report::usage_error(&e),
            },
            _ => None,
        });
    }
    let plan = Plan {
        args,
        registry,
        rt,
        color,
        variants: variants(args),
    };
    let per_map = args.per_map as usize;
    let total: usize = scens
        .iter()
        .map(|s| s.as_ref().map_or(per_map, |(_, l)| l.len().min(per_map)))
        .sum();
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(total as u64)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} problems, {elapsed} elapsed, ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    // outcomes[map][variant][query]
    let mut results: Vec<Vec<Vec<Outcome>>> = Vec::with_capacity(maps.len());
    for (m, scen) in maps.iter().zip(&scens) {
        bar.set_message(m.name.clone());
        let land = match plan.land(m) {
            Ok(l) => l,
            Err(stop) => return stopped(stop, &bar),
        };
        let queries = match plan.queries(m, scen.as_ref(), &land) {
            Ok(q) => q,
            Err(e) => return stopped(Stop::Invalid(e), &bar),
        };
        let mut per_variant = vec![Vec::new(); plan.variants.len()];
        for chunk in queries.chunks(CHUNK) {
            match plan.chunk(m, chunk, &land) {
                Ok(table) => {
                    for (all, part) in per_variant.iter_mut().zip(table) {
                        all.extend(part);
                    }
                }
                Err(stop) => return stopped(stop, &bar),
            }
            bar.inc(chunk.len() as u64);
        }
        results.push(per_variant);
    }
    bar.finish_and_clear();

    // Rows per folder: each family, then all families together.
    let mut tables = Vec::new();
    for (d, dir) in args.dirs.iter().enumerate() {
        let in_dir: Vec<usize> = (0..maps.len()).filter(|&i| maps[i].dir == d).collect();
        let mut families: Vec<String> = Vec::new();
        for &i in &in_dir {
            if !families.contains(&maps[i].family) {
                families.push(maps[i].family.clone());
            }
        }
        let mut rows = Vec::new();
        let mut groups: Vec<(String, Vec<usize>)> = families
            .iter()
            .map(|f| {
                (
                    f.clone(),
                    in_dir.iter().copied().filter(|&i| &maps[i].family == f).collect(),
                )
            })
            .collect();
        if families.len() > 1 {
            groups.push(("all".to_string(), in_dir.clone()));
        }
        for (family, members) in &groups {
            for (v, variant) in plan.variants.iter().enumerate() {
                let outcomes: Vec<&Outcome> = members.iter().flat_map(|&i| results[i][v].iter()).collect();
                rows.push(summarize(family, &variant.label(), &outcomes));
            }
        }
        let generated = in_dir.iter().filter(|&&i| scens[i].is_none()).count();
        tables.push((dir.clone(), in_dir.len(), generated, rows));
    }

    let settings = format!(
        "planners: {}; land map: se={}, step={}, edge={}; {} problems per map (scenario sample, or seeded pairs with seed {}); threads: {}",
        plan.variants.iter().map(|v| v.label()).collect::<Vec<_>>().join(", "),
        args.se,
        args.step,
        args.edge,
        per_map,
        args.seed,
        rt.threads(),
    );
    let mut md = String::new();
    for (dir, n_maps, generated, rows) in &tables {
        let problems = if *generated == 0 {
            "scenario problems".to_string()
        } else if *generated == *n_maps {
            "generated pairs".to_string()
        } else {
            format!("{generated} with generated pairs")
        };
        let _ = writeln!(
            md,
            "### `{}`: {n_maps} maps, {problems}\n\n{}",
            report::display_path(dir),
            table(rows)
        );
    }
    md.push_str(&format!(
        "{settings}.\n\nsuccess = reached the goal, over the problems that have a path; hill_climb has no goal, \
         so it succeeds when its walk passes through the goal, and is measured up to there. \
         unreachable → no_path: pairs the λ = 0 reference proves unreachable, and how many of them the \
         planner answered `no_path` (only a complete planner can). length/optimal, clearances: over the \
         successes; clearance is the land-map value along the path (divided by the step: pixels to the \
         nearest obstacle). median ms: wall time of one planner call.\n"
    ));
    if let Some(path) = &args.csv {
        let text = problems_csv(&maps, &plan.variants, &results);
        if let Err(e) = mmpipe_host::atomic::write_atomic(path, text.as_bytes()) {
            eprintln!("error: cannot write {}: {e}", path.display());
            return ExitCode::from(crate::EXIT_RUN_FAILED);
        }
        if !quiet {
            eprintln!("wrote {}", report::display_path(path));
        }
    }
    if let Some(path) = &args.output {
        if let Err(e) = mmpipe_host::atomic::write_atomic(path, md.as_bytes()) {
            eprintln!("error: cannot write {}: {e}", path.display());
            return ExitCode::from(crate::EXIT_RUN_FAILED);
        }
        if !quiet {
            eprintln!("wrote {}", report::display_path(path));
        }
    }
    if args.json {
        let json = serde_json::json!({
            "settings": {
                "planners": plan.variants.iter().map(|v| v.label()).collect::<Vec<_>>(),
                "se": args.se,
                "step": args.step,
                "edge": args.edge.to_string(),
                "per_map": per_map,
                "seed": args.seed,
                "threads": rt.threads(),
            },
            "folders": tables.iter().map(|(dir, n_maps, generated, rows)| serde_json::json!({
                "dir": dir.display().to_string(),
                "maps": n_maps,
                "maps_with_generated_pairs": generated,
                "rows": rows.iter().map(Row::to_json).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
        });
        println!("{json}");
    } else {
        print!("{md}");
    }
    ExitCode::SUCCESS
}
