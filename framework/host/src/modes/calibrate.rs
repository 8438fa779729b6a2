//! Calibration: the paper's "training process". A pipeline with a sweep is
//! run on every (image, ideal) pair of a data set; the mean metric of each
//! swept value picks the value to use on new images.
//!
//! Pairs come from an index CSV (columns named like the pipeline's inputs,
//! or mapped to other columns) or from a folder with `images/` and `masks/`
//! of matching file stems ([`read_rows`], then [`pairs`]). Each pair is
//! validated with its files and only its trials run ([`crate::sweep::measure`]:
//! no writer runs, nothing is written); a pair that cannot be validated or
//! measured is reported and skipped, never fatal. Means are taken over the
//! pairs measured, overall and, optionally, per value of one CSV column
//! (say, the data set each pair comes from).

use crate::builder::PipelineSource;
use crate::exec::Runtime;
use crate::graph::{Goal, Graph};
use crate::loader::Registry;
use crate::modes::progress::{OnProgress, Progress};
use crate::validate::LoadOptions;
use mmpipe_plugin_api::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One row of a data set: column name to cell.
pub type Row = BTreeMap<String, String>;

/// One pair of the data set.
#[derive(Debug, Clone, PartialEq)]
pub struct Pair {
    /// `dataset/id` when the row has both, `id`, or `row N`.
    pub id: String,
    /// The row it comes from (for grouping).
    pub row: Row,
    /// The files for the pipeline's named inputs, as `(input, file)`.
    pub files: Vec<(String, PathBuf)>,
}

fn split_csv_line(line: &str) -> Vec<String> {
    let mut fields = Vec::new();
    let mut field = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => fields.push(std::mem::take(&mut field)),
            (c, _) => field.push(c),
        }
    }
    fields.push(field);
    fields
}

/// The rows of a data set: an index CSV (quoted fields allowed), or a
/// folder holding `images/` and `masks/`, whose rows have `id` (the file
/// stem), `image` and `mask` (empty when no mask has the image's stem).
pub fn read_rows(path: &Path) -> Result<Vec<Row>, String> {
    if path.is_dir() {
        let images = path.join("images");
        let masks = path.join("masks");
        let mut rows = Vec::new();
        let mut entries: Vec<PathBuf> = std::fs::read_dir(&images)
            .map_err(|e| {
                format!(
                    "{}: {e} (a pairs folder holds images/ and masks/)",
                    images.display()
                )
            })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        entries.sort();
        for image in entries {
            let stem = image
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let mask = std::fs::read_dir(&masks)
                .ok()
                .and_then(|it| {
                    it.filter_map(|e| e.ok().map(|e| e.path()))
                        .find(|m| m.file_stem().is_some_and(|s| s.to_string_lossy() == stem))
                })
                .map(|m| m.to_string_lossy().into_owned())
                .unwrap_or_default();
            let mut row = BTreeMap::new();
            row.insert("id".to_string(), stem);
            row.insert("image".to_string(), image.to_string_lossy().into_owned());
            row.insert("mask".to_string(), mask);
            rows.push(row);
        }
        return Ok(rows);
    }
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header = split_csv_line(
        lines
            .next()
            .ok_or_else(|| format!("{} is empty", path.display()))?,
    );
    Ok(lines
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(split_csv_line(l))
                .collect::<BTreeMap<_, _>>()
        })
        .collect())
}

/// The pairs of the rows read from `source` whose cells match every
/// `(column, value)` filter. Each declared input takes its file from the
/// column `maps` names for it, else the column named like it (`ideal`
/// falls back to `mask`); paths are relative to an index CSV's folder.
pub fn pairs(
    rows: Vec<Row>,
    source: &Path,
    declared: &[String],
    maps: &BTreeMap<String, String>,
    filters: &[(String, String)],
) -> Vec<Pair> {
    let base_dir = if source.is_dir() {
        PathBuf::new()
    } else {
        source.parent().map(Path::to_path_buf).unwrap_or_default()
    };
    let mut pairs = Vec::new();
    for (i, row) in rows.into_iter().enumerate() {
        if !filters.iter().all(|(c, v)| row.get(c) == Some(v)) {
            continue;
        }
        let mut files = Vec::new();
        for input in declared {
            let column = maps.get(input).cloned().unwrap_or_else(|| {
                if row.contains_key(input) || input != "ideal" {
                    input.clone()
                } else {
                    "mask".to_string()
                }
            });
            if let Some(file) = row.get(&column).filter(|f| !f.is_empty()) {
                files.push((input.clone(), base_dir.join(file)));
            }
        }
        let id = row
            .get("id")
            .map(|id| match row.get("dataset") {
                Some(d) => format!("{d}/{id}"),
                None => id.clone(),
            })
            .unwrap_or_else(|| format!("row {}", i + 1));
        pairs.push(Pair { id, row, files });
    }
    pairs
}

/// How a calibration is run.
#[derive(Debug, Clone, Default)]
pub struct CalibrateOptions {
    /// `--set` overrides and fixed inputs applied to every pair.
    pub base: LoadOptions,
    /// Also take the means per value of this column.
    pub group_by: Option<String>,
}

/// One pair's result.
#[derive(Debug, Clone, PartialEq)]
pub struct PairResult {
    /// The pair's id.
    pub id: String,
    /// The metric of every swept value (`None` for a failed trial), or why
    /// the pair was skipped.
    pub metrics: Result<Vec<Option<f64>>, String>,
}

/// A mean over pairs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mean {
    /// The mean, when a pair has a metric.
    pub mean: Option<f64>,
    /// Pairs with a metric.
    pub count: usize,
}

/// The means of one group of pairs.
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    /// The column's value.
    pub name: String,
    /// Pairs measured in the group.
    pub pairs: usize,
    /// Mean per swept value.
    pub means: Vec<Option<f64>>,
}

/// What a calibration found.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// Column name of the swept value.
    pub column: String,
    /// The metric (`node.port`).
    pub metric: String,
    /// Minimize or maximize.
    pub goal: Goal,
    /// The swept node's id.
    pub node: String,
    /// The swept parameter.
    pub param: String,
    /// The swept values.
    pub values: Vec<Value>,
    /// The swept column's declared bounds.
    pub limits: crate::outcome::Limits,
    /// Every pair, in order.
    pub pairs: Vec<PairResult>,
    /// Pairs measured.
    pub measured: usize,
    /// Pairs skipped.
    pub skipped: usize,
    /// Mean per swept value over every pair measured.
    pub overall: Vec<Mean>,
    /// The column groups are taken by.
    pub group_by: Option<String>,
    /// The groups, by name.
    pub groups: Vec<Group>,
    /// Index of the best value (ties go to the earlier one).
    pub best: Option<usize>,
}

fn value_text(v: &Value) -> String {
    match v {
        Value::Str(s) => s.clone(),
        other => other.to_string(),
    }
}

impl Calibration {
    /// The best value, when a pair was measured.
    pub fn best_value(&self) -> Option<&Value> {
        self.best.map(|b| &self.values[b])
    }

    /// Whether the best value is the lowest or highest one tried.
    pub fn edge(&self) -> Option<crate::outcome::RangeEdge> {
        let values: Vec<&Value> = self.values.iter().collect();
        crate::outcome::RangeEdge::find(&self.column, &values, self.best?, self.limits)
    }

    /// The override that applies the best value
    /// ([`LoadOptions::sets`] syntax: `node.param=value`).
    pub fn best_override(&self) -> Option<String> {
        let value = value_text(self.best_value()?);
        Some(if self.column == self.param {
            format!("{}.{}={value}", self.node, self.param)
        } else {
            format!("{}.{}={{ {} = {value} }}", self.node, self.param, self.column)
        })
    }
}

/// Measures the sweep of `source`'s pipeline on every pair (see the module docs). `graph` is
/// the pipeline validated without pairs, for its sweep; it fails when it
/// has none.
pub fn run(
    rt: &Runtime,
    registry: &Registry,
    source: &PipelineSource,
    graph: &Graph,
    pairs: &[Pair],
    options: &CalibrateOptions,
    progress: &mut OnProgress<'_, PairResult>,
) -> Result<Calibration, String> {
    let sweep = graph
        .sweep
        .as_ref()
        .ok_or("calibration needs a pipeline with a [sweep]")?;
    progress(Progress::Start { total: pairs.len() });
    let values = sweep.values.len();
    // metrics[value][measured pair]
    let mut metrics: Vec<Vec<Option<f64>>> = vec![Vec::new(); values];
    let mut used: Vec<&Pair> = Vec::new();
    let mut results = Vec::with_capacity(pairs.len());
    for (index, pair) in pairs.iter().enumerate() {
        progress(Progress::Item {
            index,
            name: &pair.id,
        });
        let mut load = options.base.clone();
        load.inputs.extend(
            pair.files
                .iter()
                .map(|(input, f)| format!("{input}={}", f.display())),
        );
        let checked = source.check(registry, &load);
        let outcome = match checked.graph {
            Some(g) => crate::sweep::measure(rt, &g).map_err(|errors| {
                errors
                    .iter()
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
                    .join("; ")
            }),
            None => Err(checked
                .problems
                .iter()
                .find(|p| !p.warning)
                .map(|p| p.message.clone())
                .unwrap_or_else(|| "invalid".into())),
        };
        let result = PairResult {
            id: pair.id.clone(),
            metrics: outcome.map(|report| {
                assert_eq!(
                    report.trials.len(),
                    values,
                    "the same pipeline gives the same trials"
                );
                report.trials.iter().map(|t| t.metric).collect()
            }),
        };
        if let Ok(m) = &result.metrics {
            for (slot, metric) in metrics.iter_mut().zip(m) {
                slot.push(*metric);
            }
            used.push(pair);
        }
        progress(Progress::Done {
            index,
            result: &result,
        });
        results.push(result);
    }

    let mean_of = |value: usize, filter: &dyn Fn(&Pair) -> bool| -> Mean {
        let vals: Vec<f64> = used
            .iter()
            .zip(&metrics[value])
            .filter(|(p, _)| filter(p))
            .filter_map(|(_, m)| *m)
            .collect();
        Mean {
            mean: (!vals.is_empty()).then(|| vals.iter().sum::<f64>() / vals.len() as f64),
            count: vals.len(),
        }
    };
    let overall: Vec<Mean> = (0..values).map(|v| mean_of(v, &|_| true)).collect();
    let groups = match &options.group_by {
        Some(column) => {
            let mut names: Vec<String> = used.iter().filter_map(|p| p.row.get(column).cloned()).collect();
            names.sort();
            names.dedup();
            names
                .into_iter()
                .map(|name| {
                    let member = |p: &Pair| p.row.get(column) == Some(&name);
                    Group {
                        pairs: used.iter().filter(|p| member(p)).count(),
                        means: (0..values).map(|v| mean_of(v, &member).mean).collect(),
                        name,
                    }
                })
                .collect()
        }
        None => Vec::new(),
    };
    let better = |a: f64, b: f64| match sweep.goal {
        Goal::Minimize => a < b,
        Goal::Maximize => a > b,
    };
    let mut best: Option<usize> = None;
    for (i, m) in overall.iter().enumerate() {
        if let Some(m) = m.mean {
            if best.is_none_or(|b| better(m, overall[b].mean.unwrap_or(f64::NAN))) {
                best = Some(i);
            }
        }
    }
    Ok(Calibration {
        column: sweep.column.clone(),
        metric: sweep.metric_name.clone(),
        goal: sweep.goal,
        node: graph.nodes[sweep.node].id.clone(),
        param: sweep.param.clone(),
        values: sweep.values.clone(),
        limits: sweep.limits,
        measured: used.len(),
        skipped: results.len() - used.len(),
        pairs: results,
        overall,
        group_by: options.group_by.clone(),
        groups,
        best,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_may_be_quoted() {
        assert_eq!(split_csv_line("a,\"b,c\",\"d\"\"e\""), ["a", "b,c", "d\"e"]);
    }

    #[test]
    fn pairs_map_inputs_to_columns_and_filter_rows() {
        let row = |id: &str, set: &str| -> Row {
            [
                ("id", id),
                ("dataset", set),
                ("image", "i.png"),
                ("mask", "m.png"),
            ]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
        };
        let declared = ["image".to_string(), "ideal".to_string()];
        let filters = [("dataset".to_string(), "a".to_string())];
        let found = pairs(
            vec![row("1", "a"), row("2", "b")],
            Path::new("data/index.csv"),
            &declared,
            &BTreeMap::new(),
            &filters,
        );
        assert_eq!(found.len(), 1);
        assert_eq!(found[0].id, "a/1");
        assert_eq!(
            found[0].files,
            [
                ("image".to_string(), PathBuf::from("data/i.png")),
                ("ideal".to_string(), PathBuf::from("data/m.png"))
            ]
        );
        let maps = BTreeMap::from([("ideal".to_string(), "image".to_string())]);
        let found = pairs(vec![row("1", "a")], Path::new("x.csv"), &declared, &maps, &[]);
        assert_eq!(found[0].files[1], ("ideal".to_string(), PathBuf::from("i.png")));
    }
}
