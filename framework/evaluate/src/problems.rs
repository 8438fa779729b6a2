//! The problems of a map: a sample of its scenario, read through the
//! planning plugin's `scenario` operator, or start/goal pairs drawn from its
//! free cells; either way checked against the map before anything runs on
//! them.
//!
//! The scenario is read by the plugin, not here, so that `mmpipe evaluate`
//! and a pipeline's `scenario` node accept the same files and report the
//! same faults, with the same words. The plugin's messages name the file it
//! was given and the line (`` `FILE`: line N: what ``); evaluate reports
//! them under the path the user gave, as `PATH:N: what`.

use crate::pipelines::{results, Land};
use crate::EvalError;
use mmpipe_host::builder::PipelineBuilder;
use mmpipe_host::{Code, Data, LoadOptions, Registry, RunError, Runtime};
use mmpipe_plugin_api::random::SplitMix64;
use mmpipe_plugin_api::Value;
use std::path::Path;

/// One start/goal problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Problem {
    /// Start `(x, y)`.
    pub start: (usize, usize),
    /// Goal `(x, y)`.
    pub goal: (usize, usize),
    /// The scenario's optimal length, or `None` for a generated pair (the
    /// reference run measures it).
    pub optimal: Option<f64>,
    /// How far from `optimal` a length still counts as optimal: half a unit
    /// of the last digit the scenario prints it with (0 for generated
    /// pairs).
    pub rounding: f64,
}

/// One problem of a scenario file.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ScenLine {
    /// Its line in the file.
    pub line: usize,
    pub bucket: u32,
    /// The map it names (as written).
    pub map: String,
    pub width: usize,
    pub height: usize,
    pub start: (usize, usize),
    pub goal: (usize, usize),
    pub optimal: f64,
    /// See [`Problem::rounding`].
    pub rounding: f64,
}

/// Reads every problem of the scenario `scen` with the `scenario` operator.
/// Errors name the file as given and the line.
pub(crate) fn read_scenario(
    scen: &Path,
    registry: &Registry,
    rt: &Runtime,
) -> Result<Vec<ScenLine>, EvalError> {
    let shown = scen.display().to_string();
    let path = scen.canonicalize().unwrap_or_else(|_| scen.to_path_buf());
    let path = path.to_string_lossy().into_owned();
    let mut p = PipelineBuilder::new(format!("evaluate: the problems of {shown}"));
    p.node("scen", "scenario").param("scen", "path", path.as_str());
    let checked = p.check(registry, &LoadOptions::default());
    let Some(graph) = checked.graph else {
        // The one rule `scenario` checks before it runs is that problem
        // `index` (0 here) exists: a refusal says the file lists none.
        if checked.problems.iter().any(|p| p.code == Code::InvalidParam) {
            return Err(EvalError::Input(format!("{shown} lists no problems")));
        }
        return Err(EvalError::Invalid(Box::new(checked)));
    };
    let out = rt.run(&graph).map_err(|errors| match errors.first() {
        Some(RunError::Node { message, .. }) => EvalError::Input(located(message, &path, &shown)),
        _ => EvalError::Run(errors),
    })?;
    let lines = results(&out)
        .find_map(|(node, port, data)| match (node, port, data) {
            ("scen", "problems", Data::Value(v)) => Some(lines_of(v)),
            _ => None,
        })
        .flatten()
        .ok_or_else(|| EvalError::Input(format!("{shown}: `scenario` returned no problems table")))?;
    if lines.is_empty() {
        return Err(EvalError::Input(format!("{shown} lists no problems")));
    }
    Ok(lines)
}

/// The plugin's message about the file it read at `path`, about the file
/// as the user named it: `` `path`: line N: what `` becomes `shown:N: what`.
fn located(message: &str, path: &str, shown: &str) -> String {
    let Some(rest) = message.strip_prefix(&format!("`{path}`: ")) else {
        return message.to_string();
    };
    let at_line = rest
        .strip_prefix("line ")
        .and_then(|r| r.split_once(": "))
        .and_then(|(n, what)| Some((n.parse::<usize>().ok()?, what)));
    match at_line {
        Some((line, what)) => format!("{shown}:{line}: {what}"),
        None => format!("{shown}: {rest}"),
    }
}

/// The rows of the `problems` table (one column per field).
fn lines_of(table: &Value) -> Option<Vec<ScenLine>> {
    let column = |name: &str| table.get(name).and_then(Value::as_list);
    let line = column("line")?;
    let [bucket, map, width, height, start, goal, optimal, decimals] = [
        "bucket",
        "map",
        "width",
        "height",
        "start",
        "goal",
        "optimal_length",
        "decimals",
    ]
    .map(column);
    let (bucket, map, width, height) = (bucket?, map?, width?, height?);
    let (start, goal, optimal, decimals) = (start?, goal?, optimal?, decimals?);
    let uint = |v: &Value| usize::try_from(v.as_i64()?).ok();
    let point = |v: &Value| match v.as_list()? {
        [x, y] => Some((uint(x)?, uint(y)?)),
        _ => None,
    };
    (0..line.len())
        .map(|i| {
            Some(ScenLine {
                line: uint(&line[i])?,
                bucket: u32::try_from(bucket.get(i)?.as_i64()?).ok()?,
                map: map.get(i)?.as_str()?.to_string(),
                width: uint(width.get(i)?)?,
                height: uint(height.get(i)?)?,
                start: point(start.get(i)?)?,
                goal: point(goal.get(i)?)?,
                optimal: optimal.get(i)?.as_f64()?,
                rounding: 0.5 * 10f64.powi(-i32::try_from(decimals.get(i)?.as_i64()?).ok()?),
            })
        })
        .collect()
}

/// `n` problems of `scen`, evenly strided over the problems sorted by bucket
/// (file order within a bucket): the first and the last are always in it.
pub(crate) fn sample(scen: &[ScenLine], n: usize) -> Vec<&ScenLine> {
    let mut order: Vec<usize> = (0..scen.len()).collect();
    order.sort_by_key(|&i| (scen[i].bucket, i));
    if n >= order.len() {
        return order.into_iter().map(|i| &scen[i]).collect();
    }
    if n == 1 {
        return vec![&scen[order[order.len() / 2]]];
    }
    (0..n)
        .map(|k| &scen[order[k * (order.len() - 1) / (n - 1)]])
        .collect()
}

/// The sampled problems of a scenario, checked against the map they are
/// for (`file` is the map's file name, for messages).
pub(crate) fn scenario_problems(
    scen: &Path,
    lines: &[ScenLine],
    n: usize,
    file: &str,
    land: &Land,
) -> Result<Vec<Problem>, String> {
    let mut out = Vec::new();
    for p in sample(lines, n) {
        let at = |what: String| format!("{}:{}: {what}", scen.display(), p.line);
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
        out.push(Problem {
            start: p.start,
            goal: p.goal,
            optimal: Some(p.optimal),
            rounding: p.rounding,
        });
    }
    Ok(out)
}

/// FNV-1a of a map's name: mixes the name into the seed, so that adding a
/// map changes no other map's pairs.
fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// `n` start/goal pairs of distinct free cells of the map called `name`,
/// drawn uniformly with the seed mixed with the name.
pub(crate) fn generated_problems(
    name: &str,
    n: usize,
    seed: u64,
    land: &Land,
) -> Result<Vec<Problem>, String> {
    let free: Vec<usize> = (0..land.pixels.len()).filter(|&i| land.pixels[i] > 0).collect();
    if free.len() < 2 {
        return Err(format!(
            "{name}: fewer than two free cells, no start/goal pair can be drawn"
        ));
    }
    let mut rng = SplitMix64::new(seed ^ fnv1a(name));
    let cell = |i: usize| (i % land.width, i / land.width);
    Ok((0..n)
        .map(|_| {
            let s = rng.below(free.len());
            let mut g = rng.below(free.len() - 1);
            if g >= s {
                g += 1;
            }
            Problem {
                start: cell(free[s]),
                goal: cell(free[g]),
                optimal: None,
                rounding: 0.0,
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(bucket: u32, line: usize) -> ScenLine {
        ScenLine {
            line,
            bucket,
            map: "a.map".into(),
            width: 4,
            height: 1,
            start: (0, 0),
            goal: (3, 0),
            optimal: 3.0,
            rounding: 0.5,
        }
    }

    #[test]
    fn the_sample_strides_over_the_buckets_and_keeps_both_ends() {
        let scen: Vec<ScenLine> = [3, 0, 2, 1, 0]
            .iter()
            .enumerate()
            .map(|(i, &b)| line(b, i + 2))
            .collect();
        let lines = |n: usize| sample(&scen, n).iter().map(|p| p.line).collect::<Vec<_>>();
        assert_eq!(lines(9), [3, 6, 5, 4, 2]);
        assert_eq!(lines(2), [3, 2]);
        assert_eq!(lines(3), [3, 5, 2]);
        assert_eq!(lines(1), [5]);
    }

    #[test]
    fn plugin_messages_are_placed_at_the_file_given() {
        let m = located(
            "`/abs/a.scen`: line 2: expected 9 fields, found 7",
            "/abs/a.scen",
            "a.scen",
        );
        assert_eq!(m, "a.scen:2: expected 9 fields, found 7");
        assert_eq!(
            located("`/abs/a.scen`: empty scenario file", "/abs/a.scen", "a.scen"),
            "a.scen: empty scenario file"
        );
        assert_eq!(
            located("cannot read `/x`: gone", "/abs/a.scen", "a.scen"),
            "cannot read `/x`: gone"
        );
    }

    #[test]
    fn the_problems_table_is_read_back() {
        let int = |i: i64| Value::Int(i);
        let list = |v: Vec<Value>| Value::List(v);
        let table = Value::Table(vec![
            ("line".into(), list(vec![int(2)])),
            ("bucket".into(), list(vec![int(1)])),
            ("map".into(), list(vec![Value::from("a.map")])),
            ("width".into(), list(vec![int(4)])),
            ("height".into(), list(vec![int(1)])),
            ("start".into(), list(vec![list(vec![int(0), int(0)])])),
            ("goal".into(), list(vec![list(vec![int(3), int(0)])])),
            ("optimal_length".into(), list(vec![Value::Float(3.0)])),
            ("decimals".into(), list(vec![int(0)])),
        ]);
        assert_eq!(lines_of(&table), Some(vec![line(1, 2)]));
        assert_eq!(lines_of(&Value::Table(vec![])), None);
    }

    #[test]
    fn generated_pairs_are_distinct_free_cells_fixed_by_the_seed() {
        let land = Land {
            width: 3,
            height: 2,
            pixels: vec![255, 0, 255, 255, 0, 255],
        };
        let a = generated_problems("m", 20, 1, &land).unwrap();
        assert_eq!(a, generated_problems("m", 20, 1, &land).unwrap());
        assert_ne!(a, generated_problems("m", 20, 2, &land).unwrap());
        assert_ne!(a, generated_problems("n", 20, 1, &land).unwrap());
        for p in &a {
            assert_ne!(p.start, p.goal);
            assert!(land.get(p.start) > 0 && land.get(p.goal) > 0);
        }
        let walled = Land {
            width: 2,
            height: 1,
            pixels: vec![255, 0],
        };
        assert!(generated_problems("w", 1, 1, &walled)
            .unwrap_err()
            .contains("fewer than two free cells"));
    }
}
