//! `save_path`: a planned path as a file, for the tools robots and plotting
//! scripts read: JSON (the whole path table, `{"status", "points": [[x, y],
//! ...], "steps", "length", "min_clearance", "mean_clearance", ...}`) or CSV
//! (one `x,y` row per point, for a spreadsheet or `numpy.loadtxt`). The
//! file is written through the host, atomically.

use mmpipe_plugin_api::{OpError, OpSchema, Operator, ParamSpec, ParamType, PortSpec, RunContext, Value};
use std::fmt::Write as _;

/// Writes a path table as JSON or CSV.
#[derive(Debug, Clone, Copy, Default)]
pub struct SavePath;

impl Operator for SavePath {
    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "save_path",
            "Writes a planned path as JSON (the whole path table) or CSV (x,y per point)",
        )
        .description(
            "Writes the path table a planner produced. `.json`: one object with every entry of the \
                 table in order (status, points [[x, y], ...], steps, length, min_clearance, \
                 mean_clearance, and the planner's own entries such as goal or cost); non-finite \
                 numbers are written as null. `.csv`: a header `x,y` and one row per point, start \
                 first. `format` overrides the extension. The file is written atomically.",
        )
        .input(
            PortSpec::path("path")
                .doc("Path table from a planner (`weighted_planner`, `hill_climb`, `astar`)"),
        )
        .param(ParamSpec::new("path", ParamType::OutputPath).doc("File to write (.json or .csv)"))
        .param(
            ParamSpec::enumeration("format", &["auto", "json", "csv"])
                .default("auto")
                .doc("File format; auto = from the extension"),
        )
    }

    fn run(&self, ctx: &RunContext<'_>) -> Result<(), OpError> {
        let table = ctx.data("path")?;
        let file = ctx.str("path")?;
        let format = match ctx.str("format")? {
            "auto" => match file.rsplit_once('.').map(|(_, e)| e.to_ascii_lowercase()) {
                Some(e) if e == "json" => "json",
                Some(e) if e == "csv" => "csv",
                _ => {
                    return Err(OpError::invalid_param(format!(
                    "cannot tell the format of `{file}` from its extension; use .json or .csv, or set format"
                )))
                }
            },
            other => other,
        };
        let text = match format {
            "json" => {
                let mut s = table.to_json();
                s.push('\n');
                s
            }
            _ => points_csv(&table)?,
        };
        ctx.write_file(file, text.as_bytes())
    }
}

/// `x,y` rows of a path table's points.
fn points_csv(table: &Value) -> Result<String, OpError> {
    let points = match table {
        Value::Table(entries) => entries.iter().find(|(k, _)| k == "points").map(|(_, v)| v),
        _ => None,
    };
    let Some(Value::List(points)) = points else {
        return Err(OpError::invalid_input("the path has no `points` list"));
    };
    let mut s = String::from("x,y\n");
    for p in points {
        match p {
            Value::List(xy) if xy.len() == 2 => {
                let _ = writeln!(s, "{},{}", xy[0], xy[1]);
            }
            other => {
                return Err(OpError::invalid_input(format!(
                    "a path point is {other}, not [x, y]"
                )))
            }
        }
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path() -> Value {
        Value::Table(vec![
            ("status".into(), "reached".into()),
            (
                "points".into(),
                Value::List(vec![
                    Value::List(vec![Value::Int(0), Value::Int(0)]),
                    Value::List(vec![Value::Int(1), Value::Int(1)]),
                ]),
            ),
            ("steps".into(), Value::Int(1)),
            ("length".into(), Value::Float(std::f64::consts::SQRT_2)),
        ])
    }

    #[test]
    fn points_become_csv_rows() {
        assert_eq!(points_csv(&path()).unwrap(), "x,y\n0,0\n1,1\n");
        assert!(points_csv(&Value::Table(vec![])).is_err());
    }

    #[test]
    fn the_table_becomes_one_json_object() {
        let json = path().to_json();
        assert!(
            json.starts_with(r#"{"status":"reached","points":[[0,0],[1,1]],"steps":1,"length":1.41421"#),
            "{json}"
        );
    }
}
