//! The complete planner against the Moving AI benchmarks in
//! `shared/data/maps`: with λ = 0, `astar` must reproduce the optimal length
//! (column 9) of the scenario problems. All of `dao/arena` runs, and a
//! sample of every other map: every 20th problem in an optimized build,
//! 16 problems spread evenly over the file (so over all buckets) in the
//! unoptimized test build, where the long 512×512 problems would dominate
//! the test time. `MMPIPE_SCEN_ALL=1` checks every problem.
//!
//! Column 9 is not exact: the generator summed the moves in single
//! precision and printed six significant digits (the bg512 files: two
//! decimals), so long paths carry errors up to about 1e-5 relative (e.g.
//! 255.7645019… is written 255.764). A length matches when it is within
//! 1e-5 relative of the printed value, or, for a value printed with
//! decimals, within half a unit of its last digit; the test also reports
//! how many problems agree within 1e-6 relative and the largest error.

use crate::astar::Planner;
use crate::maps::{parse_map, parse_scen, ScenProblem};
use std::path::{Path, PathBuf};

const MAPS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data/maps");

/// Which problems of a file of `n` are checked (all of them when
/// `MMPIPE_SCEN_ALL` is set).
fn sample(n: usize) -> Vec<usize> {
    if std::env::var_os("MMPIPE_SCEN_ALL").is_some() {
        (0..n).collect()
    } else if cfg!(debug_assertions) {
        const PER_MAP: usize = 16;
        let mut v: Vec<usize> = (0..PER_MAP.min(n)).map(|k| k * n / PER_MAP.min(n)).collect();
        v.dedup();
        v
    } else {
        (0..n).step_by(20).collect()
    }
}

fn matches(length: f64, p: &ScenProblem) -> bool {
    let err = (length - p.optimal).abs();
    err <= 1e-5 * p.optimal.max(1.0)
        || (p.decimals > 0 && err <= 0.5 * 10f64.powi(-(p.decimals as i32)) + 1e-9)
}

/// Checks one map's sampled problems; returns (checked, within 1e-6
/// relative, largest absolute error).
fn check_map(map_path: &Path, all: bool) -> Result<(usize, usize, f64), String> {
    let text = std::fs::read_to_string(map_path).map_err(|e| format!("{}: {e}", map_path.display()))?;
    let map = parse_map(&text).map_err(|e| format!("{}: {e}", map_path.display()))?;
    let scen_path = PathBuf::from(format!("{}.scen", map_path.display()));
    let scen = std::fs::read_to_string(&scen_path).map_err(|e| format!("{}: {e}", scen_path.display()))?;
    let problems = parse_scen(&scen).map_err(|e| format!("{}: {e}", scen_path.display()))?;
    let mut planner = Planner::new(&map.view(), None, 0.0, 0);
    let (mut checked, mut tight, mut worst) = (0, 0, 0.0f64);
    let mut failures = Vec::new();
    let chosen = if all {
        (0..problems.len()).collect()
    } else {
        sample(problems.len())
    };
    for i in chosen {
        let p = &problems[i];
        if (p.width, p.height) != (map.width(), map.height()) {
            return Err(format!(
                "{}: problem {i} is for a {}x{} map",
                scen_path.display(),
                p.width,
                p.height
            ));
        }
        checked += 1;
        match planner.search(p.start, p.goal) {
            None => failures.push(format!("problem {i}: no path, optimal {}", p.optimal)),
            Some((_, length)) => {
                if !matches(length, p) {
                    failures.push(format!("problem {i}: length {length}, optimal {}", p.optimal));
                }
                worst = worst.max((length - p.optimal).abs());
                if (length - p.optimal).abs() <= 1e-6 * p.optimal.max(1.0) {
                    tight += 1;
                }
            }
        }
    }
    if failures.is_empty() {
        Ok((checked, tight, worst))
    } else {
        Err(format!("{}: {}", map_path.display(), failures.join("; ")))
    }
}

fn check_family(family: &str) {
    let dir = Path::new(MAPS).join(family);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        let test = format!("planning::scen_tests::scen_{family}");
        mmpipe_plugin_api::testing::missing_data(&test, &dir);
        return;
    };
    let mut maps: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "map"))
        .collect();
    maps.sort();
    assert!(!maps.is_empty(), "no .map files in {}", dir.display());
    let mut failures = Vec::new();
    let (mut checked, mut tight, mut worst) = (0, 0, 0.0f64);
    for map in &maps {
        let all = family == "dao" && map.file_stem().is_some_and(|s| s == "arena");
        match check_map(map, all) {
            Ok((c, t, e)) => {
                checked += c;
                tight += t;
                worst = worst.max(e);
            }
            Err(e) => failures.push(e),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    eprintln!(
        "{family}: {checked} scenario problems on {} maps match their optimal lengths \
         ({tight} within 1e-6 relative, largest |error| {worst:.2e})",
        maps.len()
    );
}

#[test]
fn scen_dao() {
    check_family("dao");
}

#[test]
fn scen_bg512() {
    check_family("bg512");
}

#[test]
fn scen_street() {
    check_family("street");
}

#[test]
fn scen_maze() {
    check_family("maze");
}

#[test]
fn scen_room() {
    check_family("room");
}

#[test]
fn scen_random() {
    check_family("random");
}
