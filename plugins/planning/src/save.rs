//! `save_path`: a planned path as a file, for the tools robots and plotting
//! scripts read: JSON (the whole path table, `{"status", "points": [[x, y],
//! ...], "steps", "length", "min_clearance", "mean_clearance", ...}`) or CSV
//! (one `x,y` row per point, for a spreadsheet or `numpy.loadtxt`). The
//! file is written through the host, atomically.

use mmpipe_plugin_api::{
    param_enum, params, CheckContext, OpError, OpSchema, Operator, OutputPath, ParamError, PortSpec,
    RunContext, Value,
};
use std::fmt::Write as _;

param_enum! {
    /// The `format` parameter.
    pub enum Format {
        /// From the extension of `path`.
        Auto = "auto",
        /// The whole path table as one JSON object.
        Json = "json",
        /// A header `x,y` and one row per point.
        Csv = "csv",
    }
}

params! {
    /// Parameters of `save_path`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct SavePathParams {
        /// File to write (.json or .csv)
        pub path: OutputPath,
        /// File format; auto = from the extension
        pub format: Format = Format::Auto,
    }
    fn check(&self, _ctx: &CheckContext<'_>) -> Result<(), ParamError> {
        self.written_format().map(drop).map_err(|e| ParamError::invalid("path", e))
    }
}

/// What is written: JSON or CSV.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Written {
    Json,
    Csv,
}

impl SavePathParams {
    /// `format`, or for `auto` the format the extension of `path` names
    /// (case-insensitive); an error for `auto` with any other extension.
    fn written_format(&self) -> Result<Written, String> {
        match self.format {
            Format::Json => Ok(Written::Json),
            Format::Csv => Ok(Written::Csv),
            Format::Auto => {
                let file = self.path.as_str();
                match file.rsplit_once('.').map(|(_, e)| e.to_ascii_lowercase()) {
                    Some(e) if e == "json" => Ok(Written::Json),
                    Some(e) if e == "csv" => Ok(Written::Csv),
                    _ => Err(format!(
                        "cannot tell the format of `{file}` from its extension; use .json or .csv, or set format"
                    )),
                }
            }
        }
    }
}

/// Writes a path table as JSON or CSV.
#[derive(Debug, Clone, Copy, Default)]
pub struct SavePath;

impl Operator for SavePath {
    type Params = SavePathParams;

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
    }

    fn run(&self, ctx: &RunContext<'_>, p: &SavePathParams) -> Result<(), OpError> {
        let table = ctx.data("path")?;
        // `check` refused an unknown extension, so this cannot fail.
        let text = match p.written_format().map_err(OpError::internal)? {
            Written::Json => {
                let mut s = table.to_json();
                s.push('\n');
                s
            }
            Written::Csv => points_csv(&table)?,
        };
        ctx.write_file(p.path.as_str(), text.as_bytes())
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
    use mmpipe_plugin_api::{params, schema_of, testing, ErrorKind};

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

    fn save(file: &str, format: &str) -> Result<testing::TestOutputs, OpError> {
        testing::run(
            &SavePath,
            &[("path", path().into())],
            &[("path", file.into()), ("format", format.into())],
        )
    }

    #[test]
    fn the_format_comes_from_the_extension_or_the_parameter() {
        let out = save("/out/p.JSON", "auto").unwrap();
        assert!(out.files["/out/p.JSON"].starts_with(b"{\"status\":\"reached\""));
        let out = save("/out/p.csv", "auto").unwrap();
        assert_eq!(out.files["/out/p.csv"], b"x,y\n0,0\n1,1\n");
        let out = save("/out/p.txt", "csv").unwrap();
        assert_eq!(out.files["/out/p.txt"], b"x,y\n0,0\n1,1\n");
        let e = save("/out/p.txt", "auto").unwrap_err();
        assert_eq!(e.kind, ErrorKind::InvalidParam);
        assert_eq!(
            e.message,
            "cannot tell the format of `/out/p.txt` from its extension; use .json or .csv, or set format"
        );
        assert_eq!(
            save("/out/p.json", "yaml").unwrap_err().message,
            "parameter `format` cannot be \"yaml\""
        );
    }

    #[test]
    fn an_unknown_extension_is_refused_at_validation() {
        let validate = |file: &str, format: &str| {
            let values = vec![
                ("path".to_string(), Value::Str(file.into())),
                ("format".to_string(), Value::Str(format.into())),
            ];
            params::decode::<SavePathParams>(&schema_of(&SavePath), &values, &[false])
                .map_err(|e| (e.param.clone(), e.to_string()))
        };
        assert_eq!(validate("a.Csv", "auto").unwrap().format, Format::Auto);
        assert!(validate("a", "json").is_ok());
        let (param, message) = validate("out/a", "auto").unwrap_err();
        assert_eq!(param, "path");
        assert!(
            message.starts_with("cannot tell the format of `out/a`"),
            "{message}"
        );
    }
}
