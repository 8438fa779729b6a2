//! What an evaluation says, per folder, family and planner: the summary
//! rows and their three forms (the Markdown tables people read, the JSON
//! programs read, the per-problem CSV for analyses the tables do not make).

use crate::pipelines::Outcome;
use crate::{Evaluation, MapResult};
use mmpipe_host::diagnostic::counted;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The summary of one planner over a group of problems.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The map family, or `all` for every family of a folder.
    pub family: String,
    /// The planner's label ([`Planner::label`](crate::Planner::label)).
    pub planner: String,
    /// Problems run.
    pub problems: usize,
    /// Problems with a path.
    pub reachable: usize,
    /// Problems with a path that the planner solved.
    pub solved: usize,
    /// How many problems ended with each stop reason.
    pub stops: BTreeMap<String, usize>,
    /// Problems the reference proved to have no path.
    pub unreachable: usize,
    /// Of those, how many the planner answered `no_path`.
    pub no_path_unreachable: usize,
    /// Length over reference length, over the solved problems: mean.
    pub ratio_mean: Option<f64>,
    /// Median of the ratios.
    pub ratio_median: Option<f64>,
    /// Largest ratio.
    pub ratio_max: Option<f64>,
    /// Smallest path minimum of the land map, over the solved problems.
    pub min_clearance: Option<f64>,
    /// Mean of the paths' mean land-map values, over the solved problems.
    pub mean_clearance: Option<f64>,
    /// Median wall time of one planner call, in milliseconds.
    pub median_ms: Option<f64>,
}

/// The rows of one of the folders evaluated: each family, then `all` when
/// there are several.
#[derive(Debug, Clone, PartialEq)]
pub struct Folder {
    /// The folder, as given.
    pub dir: PathBuf,
    /// Maps found in it.
    pub maps: usize,
    /// Of those, maps whose problems are generated pairs.
    pub generated: usize,
    /// Per family and planner.
    pub rows: Vec<Row>,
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

/// One row: `planner` over `outcomes`.
pub(crate) fn summarize(family: &str, planner: &str, outcomes: &[&Outcome]) -> Row {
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

/// The rows of every folder, in the order given.
pub(crate) fn folders(dirs: &[PathBuf], maps: &[MapResult], labels: &[String]) -> Vec<Folder> {
    let mut out = Vec::new();
    for (d, dir) in dirs.iter().enumerate() {
        let in_dir: Vec<usize> = (0..maps.len()).filter(|&i| maps[i].map.dir == d).collect();
        let mut families: Vec<&str> = Vec::new();
        for &i in &in_dir {
            if !families.contains(&maps[i].map.family.as_str()) {
                families.push(&maps[i].map.family);
            }
        }
        let mut groups: Vec<(&str, Vec<usize>)> = families
            .iter()
            .map(|&f| {
                (
                    f,
                    in_dir
                        .iter()
                        .copied()
                        .filter(|&i| maps[i].map.family == f)
                        .collect(),
                )
            })
            .collect();
        if families.len() > 1 {
            groups.push(("all", in_dir.clone()));
        }
        let mut rows = Vec::new();
        for (family, members) in &groups {
            for (v, label) in labels.iter().enumerate() {
                let outcomes: Vec<&Outcome> =
                    members.iter().flat_map(|&i| maps[i].outcomes[v].iter()).collect();
                rows.push(summarize(family, label, &outcomes));
            }
        }
        out.push(Folder {
            dir: dir.clone(),
            maps: in_dir.len(),
            generated: in_dir.iter().filter(|&&i| maps[i].map.generated()).count(),
            rows,
        });
    }
    out
}

impl Row {
    /// The row as JSON (the success rate added, over the problems with a
    /// path).
    pub fn to_json(&self) -> serde_json::Value {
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
pub fn table(rows: &[Row]) -> String {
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

/// A path relative to the current folder when it lies below it.
fn shown(path: &Path) -> String {
    std::env::current_dir()
        .ok()
        .and_then(|cwd| path.strip_prefix(cwd).ok().map(|p| p.display().to_string()))
        .unwrap_or_else(|| path.display().to_string())
}

impl Evaluation {
    /// The planners' labels, in row order.
    pub fn labels(&self) -> Vec<String> {
        self.settings.planners.iter().map(|p| p.label()).collect()
    }

    /// The tables, as Markdown: a heading and a table per folder (the
    /// folder shown relative to the current folder when below it), then the
    /// settings and what the columns mean.
    pub fn markdown(&self) -> String {
        let s = &self.settings;
        let mut md = String::new();
        for f in &self.folders {
            let problems = if f.generated == 0 {
                "scenario problems".to_string()
            } else if f.generated == f.maps {
                "generated pairs".to_string()
            } else {
                format!("{} with generated pairs", f.generated)
            };
            let _ = writeln!(
                md,
                "### `{}`: {}, {problems}\n\n{}",
                shown(&f.dir),
                counted(f.maps, "map"),
                table(&f.rows)
            );
        }
        let _ = write!(
            md,
            "planners: {}; land map: se={}, step={}, edge={}; {} per map (scenario sample, or seeded pairs with seed {}); threads: {}.\n\n\
             success = reached the goal, over the problems that have a path; hill_climb has no goal, \
             so it succeeds when its walk passes through the goal, and is measured up to there. \
             unreachable → no_path: pairs the λ = 0 reference proves unreachable, and how many of them the \
             planner answered `no_path` (only a complete planner can). length/optimal, clearances: over the \
             successes; clearance is the land-map value along the path (divided by the step: pixels to the \
             nearest obstacle). median ms: wall time of one planner call.\n",
            self.labels().join(", "),
            s.se,
            s.step,
            s.edge.as_str(),
            counted(s.per_map, "problem"),
            s.seed,
            self.threads,
        );
        md
    }

    /// The summary as JSON: the settings, then each folder's rows.
    pub fn json(&self) -> serde_json::Value {
        let s = &self.settings;
        serde_json::json!({
            "settings": {
                "planners": self.labels(),
                "se": s.se,
                "step": s.step,
                "edge": s.edge.as_str(),
                "per_map": s.per_map,
                "seed": s.seed,
                "threads": self.threads,
            },
            "folders": self.folders.iter().map(|f| serde_json::json!({
                "dir": f.dir.display().to_string(),
                "maps": f.maps,
                "maps_with_generated_pairs": f.generated,
                "rows": f.rows.iter().map(Row::to_json).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
        })
    }

    /// One CSV line per problem and planner (map, start, goal, their
    /// land-map values, reference length, status, ratio, clearances, time).
    pub fn csv(&self) -> String {
        let mut s = String::from(
            "family,map,planner,start_x,start_y,goal_x,goal_y,start_land,goal_land,reference,status,solved,ratio,min_clearance,mean_clearance,ms\n",
        );
        let opt = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
        let labels = self.labels();
        for m in &self.maps {
            for (label, outcomes) in labels.iter().zip(&m.outcomes) {
                for o in outcomes {
                    let solved = |v: f64| if o.solved { v.to_string() } else { String::new() };
                    let _ = writeln!(
                        s,
                        "{},{},{label},{},{},{},{},{},{},{},{},{},{},{},{},{:.4}",
                        m.map.family,
                        m.map.name,
                        o.problem.start.0,
                        o.problem.start.1,
                        o.problem.goal.0,
                        o.problem.goal.1,
                        o.ends.0,
                        o.ends.1,
                        opt(o.optimal),
                        o.status,
                        u8::from(o.solved),
                        opt(o.ratio),
                        solved(o.min_clearance),
                        solved(o.mean_clearance),
                        o.wall.as_secs_f64() * 1e3,
                    );
                }
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problems::Problem;
    use std::time::Duration;

    fn outcome(status: &str, reachable: bool, ratio: Option<f64>, ms: u64) -> Outcome {
        Outcome {
            problem: Problem {
                start: (0, 0),
                goal: (1, 0),
                optimal: None,
                rounding: 0.0,
            },
            ends: (8, 8),
            optimal: reachable.then_some(1.0),
            status: status.into(),
            reachable,
            solved: status == "reached",
            ratio,
            min_clearance: 8.0,
            mean_clearance: 10.0,
            wall: Duration::from_millis(ms),
        }
    }

    #[test]
    fn rows_count_over_the_problems_with_a_path() {
        let all = [
            outcome("reached", true, Some(1.0), 1),
            outcome("reached", true, Some(1.5), 2),
            outcome("stuck", true, None, 3),
            outcome("no_path", false, None, 4),
        ];
        let r = summarize("f", "p", &all.iter().collect::<Vec<_>>());
        assert_eq!((r.problems, r.reachable, r.solved), (4, 3, 2));
        assert_eq!((r.unreachable, r.no_path_unreachable), (1, 1));
        assert_eq!(
            (r.ratio_mean, r.ratio_median, r.ratio_max),
            (Some(1.25), Some(1.25), Some(1.5))
        );
        assert_eq!(r.median_ms, Some(2.5));
        assert_eq!(r.stops.get("reached"), Some(&2));
        let line = table(&[r]);
        assert!(
            line.ends_with("| f | p | 4 | 2/3 (66.7%) | no_path 1, reached 2, stuck 1 | 1/1 | 1.250 | 1.250 | 1.500 | 8 | 10.0 | 2.500 |\n"),
            "{line}"
        );
        let empty = summarize("f", "p", &[]);
        assert!(table(&[empty]).ends_with("| f | p | 0 | — |  | — | — | — | — | — | — | — |\n"));
    }
}
