//! The pipeline file as written: TOML parsed with spans, then read into
//! node declarations.
//!
//! This first phase knows only the fixed shape of a pipeline file
//! (`[pipeline]` metadata, `[nodes.<id>]` tables with `op`, `inputs` and
//! parameters); it does not know any operator. The spanned tree is walked by
//! hand rather than through serde so that every value keeps its location
//! and no error becomes "data did not match any variant".
//!
//! ```toml
//! [pipeline]
//! name = "smooth"
//! output_dir = "../out"        # where relative output paths go
//!
//! [nodes.source]
//! op = "load"
//! path = "input.png"           # relative to this file
//!
//! [nodes.blur]
//! op = "gaussian"
//! inputs = { image = "source" } # or "source", or ["source"], or "source.image"
//! sigma = 2.0
//! ```

use crate::codes::Code;
use crate::diagnostic::{did_you_mean, Problem, SourceId, Sources, Span};
use toml::de::{DeTable, DeValue};

/// A TOML value with its span.
#[derive(Debug, Clone, PartialEq)]
pub struct SValue {
    /// The value.
    pub kind: SKind,
    /// Where it is written.
    pub span: Span,
}

/// The kinds of [`SValue`].
#[derive(Debug, Clone, PartialEq)]
pub enum SKind {
    /// A boolean.
    Bool(bool),
    /// An integer.
    Int(i64),
    /// A float (possibly `nan` or `inf`, which validation refuses).
    Float(f64),
    /// A string.
    Str(String),
    /// A date or time (never valid in a pipeline).
    Datetime(String),
    /// An array.
    Array(Vec<SValue>),
    /// A table, in written order.
    Table(Vec<(SKey, SValue)>),
}

/// A table key with its span.
#[derive(Debug, Clone, PartialEq)]
pub struct SKey {
    /// The key.
    pub name: String,
    /// Where it is written.
    pub span: Span,
}

impl SValue {
    /// The TOML type name, for messages.
    pub fn type_name(&self) -> &'static str {
        match &self.kind {
            SKind::Bool(_) => "boolean",
            SKind::Int(_) => "integer",
            SKind::Float(_) => "float",
            SKind::Str(_) => "string",
            SKind::Datetime(_) => "datetime",
            SKind::Array(_) => "array",
            SKind::Table(_) => "table",
        }
    }

    /// The TOML type name with its article (`an integer`, `a string`), for
    /// "found ..." in messages.
    pub fn described(&self) -> &'static str {
        match &self.kind {
            SKind::Bool(_) => "a boolean",
            SKind::Int(_) => "an integer",
            SKind::Float(_) => "a float",
            SKind::Str(_) => "a string",
            SKind::Datetime(_) => "a datetime",
            SKind::Array(_) => "an array",
            SKind::Table(_) => "a table",
        }
    }

    /// The string, if it is one.
    pub fn as_str(&self) -> Option<&str> {
        match &self.kind {
            SKind::Str(s) => Some(s),
            _ => None,
        }
    }

    /// The table entries, if it is one.
    pub fn as_table(&self) -> Option<&[(SKey, SValue)]> {
        match &self.kind {
            SKind::Table(t) => Some(t),
            _ => None,
        }
    }
}

/// Nesting limit for values in a pipeline file.
const MAX_DEPTH: usize = 32;

fn convert(value: &toml::Spanned<DeValue<'_>>, source: SourceId, depth: usize) -> Result<SValue, Problem> {
    let span = Span::new(source, value.span());
    if depth > MAX_DEPTH {
        return Err(Problem::error(
            Code::TooDeep,
            format!("value nested deeper than {MAX_DEPTH} levels"),
            span,
            "too deep",
        ));
    }
    let kind = match value.get_ref() {
        DeValue::String(s) => SKind::Str(s.to_string()),
        DeValue::Integer(i) => match i64::from_str_radix(i.as_str(), i.radix()) {
            Ok(v) => SKind::Int(v),
            Err(_) => {
                return Err(Problem::error(
                    Code::BadNumber,
                    "integer does not fit in 64 bits",
                    span,
                    "out of range",
                ))
            }
        },
        DeValue::Float(f) => {
            let text = f.as_str().replace('_', "");
            SKind::Float(text.parse::<f64>().unwrap_or(f64::NAN))
        }
        DeValue::Boolean(b) => SKind::Bool(*b),
        DeValue::Datetime(d) => SKind::Datetime(d.to_string()),
        DeValue::Array(items) => SKind::Array(
            items
                .iter()
                .map(|v| convert(v, source, depth + 1))
                .collect::<Result<_, _>>()?,
        ),
        DeValue::Table(table) => SKind::Table(convert_table(table, source, depth + 1)?),
    };
    Ok(SValue { kind, span })
}

fn convert_table(
    table: &DeTable<'_>,
    source: SourceId,
    depth: usize,
) -> Result<Vec<(SKey, SValue)>, Problem> {
    table
        .iter()
        .map(|(k, v)| {
            Ok((
                SKey {
                    name: k.get_ref().to_string(),
                    span: Span::new(source, k.span()),
                },
                convert(v, source, depth)?,
            ))
        })
        .collect()
}

/// Parses a TOML value written on the command line (`--set`, `--param`):
/// a valid TOML value is taken as such (`2.0`, `[3, 4]`,
/// `{ fraction_of_max = 0.9 }`), anything else as a string (`square:3`).
pub fn parse_cli_value(text: &str, source: SourceId, offset: usize) -> SValue {
    match DeValue::parse(text) {
        Ok(v) => {
            let mut sv = convert(&v, source, 0).unwrap_or_else(|_| SValue {
                kind: SKind::Str(text.to_string()),
                span: Span::new(source, 0..text.len()),
            });
            shift(&mut sv, offset);
            sv
        }
        Err(_) => SValue {
            kind: SKind::Str(text.to_string()),
            span: Span::new(source, offset..offset + text.len()),
        },
    }
}

fn shift(v: &mut SValue, offset: usize) {
    v.span.start += offset;
    v.span.end += offset;
    match &mut v.kind {
        SKind::Array(items) => items.iter_mut().for_each(|i| shift(i, offset)),
        SKind::Table(entries) => entries.iter_mut().for_each(|(k, v)| {
            k.span.start += offset;
            k.span.end += offset;
            shift(v, offset);
        }),
        _ => {}
    }
}

/// `[pipeline]` metadata.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Meta {
    /// Pipeline name.
    pub name: Option<String>,
    /// One-paragraph description.
    pub description: Option<String>,
    /// Where relative output paths go, relative to the pipeline file.
    pub output_dir: Option<(String, Span)>,
    /// Named inputs (`[pipeline.inputs]`): outputs that a file given on the
    /// command line (`--input NAME=FILE`) replaces.
    pub inputs: Vec<(SKey, OutputRef)>,
}

/// A reference to an output: `node` or `node.port`.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputRef {
    /// Producing node.
    pub node: String,
    /// Output port, when written.
    pub port: Option<String>,
    /// Where the reference is written.
    pub span: Span,
}

/// One connection into a node.
#[derive(Debug, Clone, PartialEq)]
pub struct InputDecl {
    /// The input port by name, or by position (`inputs = ["a", "b"]`).
    pub port: PortSel,
    /// Where the port name is written (the reference itself for positions).
    pub port_span: Span,
    /// What feeds it.
    pub from: OutputRef,
}

/// How an input port is selected.
#[derive(Debug, Clone, PartialEq)]
pub enum PortSel {
    /// By name.
    Named(String),
    /// By position among the operator's input ports.
    Position(usize),
}

/// A `[nodes.<id>]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeDecl {
    /// Node id.
    pub id: String,
    /// Where the id is written.
    pub id_span: Span,
    /// Operator name.
    pub op: Option<(String, Span)>,
    /// Plugin pin (when two plugins provide the operator).
    pub plugin: Option<(String, Span)>,
    /// Connections.
    pub inputs: Vec<InputDecl>,
    /// Parameters as written.
    pub params: Vec<(SKey, SValue)>,
    /// `frames = false`: the node is left out of runs over a sequence of
    /// frames (`--frames`), with the nodes that need it.
    pub frames: Option<(bool, Span)>,
}

/// A `[sweep]` table as written.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepDecl {
    /// Where `[sweep]` is written.
    pub span: Span,
    /// `node.param` or `node.param.variant`.
    pub param: Option<(String, Span)>,
    /// `values = [...]`.
    pub values: Option<SValue>,
    /// `range = { start, stop, step }`.
    pub range: Option<SValue>,
    /// `node.port` of a scalar output.
    pub metric: Option<(String, Span)>,
    /// `"minimize"` or `"maximize"`.
    pub goal: Option<(String, Span)>,
    /// File stem of the trials table.
    pub table: Option<(String, Span)>,
    /// `"best"` (the default: writers run once, on the best trial) or
    /// `"all"` (every trial runs its writers, whose paths hold `{value}`).
    pub keep: Option<(String, Span)>,
    /// `columns = ["node.port", "node.port.field", ...]`: more columns of the
    /// trials table, from scalar outputs or fields of table/path outputs.
    pub columns: Option<SValue>,
}

/// A pipeline file as written.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Document {
    /// `[pipeline]`.
    pub meta: Meta,
    /// Nodes in file order.
    pub nodes: Vec<NodeDecl>,
    /// `[sweep]`.
    pub sweep: Option<SweepDecl>,
}

/// Keys of a node table that are not parameters.
pub const RESERVED_NODE_KEYS: [&str; 4] = ["op", "plugin", "inputs", "frames"];

fn parse_output_ref(value: &SValue, problems: &mut Vec<Problem>) -> Option<OutputRef> {
    let Some(text) = value.as_str() else {
        problems.push(Problem::error(
            Code::BadInput,
            format!(
                "an input is written as \"node\" or \"node.port\", found {}",
                value.described()
            ),
            value.span,
            "expected a string",
        ));
        return None;
    };
    let (node, port) = match text.split_once('.') {
        Some((n, p)) => (n.to_string(), Some(p.to_string())),
        None => (text.to_string(), None),
    };
    if node.is_empty() || port.as_deref() == Some("") {
        problems.push(Problem::error(
            Code::BadInput,
            format!("\"{text}\" is not a node reference"),
            value.span,
            "expected \"node\" or \"node.port\"",
        ));
        return None;
    }
    Some(OutputRef {
        node,
        port,
        span: value.span,
    })
}

fn expect_string(value: &SValue, what: &str, problems: &mut Vec<Problem>) -> Option<(String, Span)> {
    match value.as_str() {
        Some(s) => Some((s.to_string(), value.span)),
        None => {
            problems.push(Problem::error(
                Code::WrongType,
                format!("{what} must be a string, found {}", value.described()),
                value.span,
                "expected a string",
            ));
            None
        }
    }
}

fn parse_node(id: &SKey, value: &SValue, problems: &mut Vec<Problem>) -> Option<NodeDecl> {
    let Some(entries) = value.as_table() else {
        problems.push(Problem::error(
            Code::WrongType,
            format!("node `{}` must be a table, found {}", id.name, value.described()),
            value.span,
            "expected a table",
        ));
        return None;
    };
    let mut node = NodeDecl {
        id: id.name.clone(),
        id_span: id.span,
        op: None,
        plugin: None,
        inputs: Vec::new(),
        params: Vec::new(),
        frames: None,
    };
    let mut op_written = false;
    for (key, v) in entries {
        match key.name.as_str() {
            "op" => {
                op_written = true;
                node.op = expect_string(v, "`op`", problems);
            }
            "plugin" => node.plugin = expect_string(v, "`plugin`", problems),
            "frames" => match v.kind {
                SKind::Bool(b) => node.frames = Some((b, v.span)),
                _ => problems.push(Problem::error(
                    Code::WrongType,
                    format!("`frames` must be true or false, found {}", v.described()),
                    v.span,
                    "expected a boolean",
                )),
            },
            "inputs" => match &v.kind {
                SKind::Str(_) => {
                    if let Some(from) = parse_output_ref(v, problems) {
                        node.inputs.push(InputDecl {
                            port: PortSel::Position(0),
                            port_span: v.span,
                            from,
                        });
                    }
                }
                SKind::Array(items) => {
                    for (i, item) in items.iter().enumerate() {
                        if let Some(from) = parse_output_ref(item, problems) {
                            node.inputs.push(InputDecl {
                                port: PortSel::Position(i),
                                port_span: item.span,
                                from,
                            });
                        }
                    }
                }
                SKind::Table(ports) => {
                    for (port, item) in ports {
                        if let Some(from) = parse_output_ref(item, problems) {
                            node.inputs.push(InputDecl {
                                port: PortSel::Named(port.name.clone()),
                                port_span: port.span,
                                from,
                            });
                        }
                    }
                }
                _ => problems.push(Problem::error(
                    Code::WrongType,
                    format!("`inputs` must be a table of ports, found {}", v.described()),
                    v.span,
                    "expected e.g. { image = \"blur\" }",
                )),
            },
            _ => node.params.push((key.clone(), v.clone())),
        }
    }
    if !op_written {
        problems.push(
            Problem::error(
                Code::MissingOp,
                format!("node `{}` has no `op`", id.name),
                id.span,
                "this node",
            )
            .with_help("every node names its operator, e.g. op = \"erode\""),
        );
    }
    Some(node)
}

/// The names of the inputs a pipeline text declares (`[pipeline] inputs`),
/// in file order: what `--input NAME=FILE`, calibration pairs and given
/// images bind to. As much as parses; validation reports the rest.
pub fn declared_inputs(text: &str) -> Vec<String> {
    let mut sources = Sources::default();
    let id = sources.add("", text);
    let (doc, _) = parse(&sources, id);
    doc.meta.inputs.into_iter().map(|(key, _)| key.name).collect()
}

/// Parses a pipeline file. Returns the document (as much of it as could be
/// read) and every problem found.
pub fn parse(sources: &Sources, source: SourceId) -> (Document, Vec<Problem>) {
    let text = sources.text(source).clone();
    let mut problems = Vec::new();
    let (table, errors) = DeTable::parse_recoverable(&text);
    for e in &errors {
        let range = e.span().unwrap_or(0..0);
        problems.push(Problem::error(
            Code::TomlSyntax,
            format!("invalid TOML: {}", e.message().trim_end()),
            Span::new(source, range),
            "here",
        ));
    }
    if !errors.is_empty() {
        return (Document::default(), problems);
    }
    let root = match convert_table(table.get_ref(), source, 0) {
        Ok(t) => t,
        Err(p) => return (Document::default(), vec![p]),
    };
    let mut doc = Document::default();
    let mut saw_nodes = false;
    for (key, value) in &root {
        match key.name.as_str() {
            "pipeline" => parse_meta(value, &mut doc.meta, &mut problems),
            "sweep" => doc.sweep = parse_sweep(value, &mut problems),
            "nodes" => {
                saw_nodes = true;
                match value.as_table() {
                    Some(nodes) => {
                        doc.nodes = nodes
                            .iter()
                            .filter_map(|(k, v)| parse_node(k, v, &mut problems))
                            .collect()
                    }
                    None => problems.push(Problem::error(
                        Code::WrongType,
                        "`nodes` must be a table of node tables",
                        value.span,
                        "expected [nodes.<id>] tables",
                    )),
                }
            }
            other => {
                let mut p = Problem::error(
                    Code::UnknownKey,
                    format!("unknown top-level key `{other}`"),
                    key.span,
                    "not part of a pipeline file",
                );
                p = match did_you_mean(other, ["pipeline", "nodes", "sweep"]) {
                    Some(s) => p.with_help(format!("did you mean `{s}`?")),
                    None => p.with_help("a pipeline file has [pipeline], [nodes.<id>] and [sweep] tables"),
                };
                problems.push(p);
            }
        }
    }
    if !saw_nodes || doc.nodes.is_empty() {
        let span = Span::new(source, 0..0);
        problems.push(
            Problem::error(Code::NoNodes, "the pipeline has no nodes", span, "")
                .with_help("add nodes as [nodes.<id>] tables, each with an `op`"),
        );
    }
    (doc, problems)
}

fn parse_sweep(value: &SValue, problems: &mut Vec<Problem>) -> Option<SweepDecl> {
    let Some(entries) = value.as_table() else {
        problems.push(Problem::error(
            Code::WrongType,
            "`sweep` must be a table",
            value.span,
            "expected a table",
        ));
        return None;
    };
    let mut decl = SweepDecl {
        span: value.span,
        param: None,
        values: None,
        range: None,
        metric: None,
        goal: None,
        table: None,
        keep: None,
        columns: None,
    };
    const KEYS: [&str; 8] = [
        "param", "values", "range", "metric", "goal", "table", "keep", "columns",
    ];
    for (key, v) in entries {
        match key.name.as_str() {
            "param" => decl.param = expect_string(v, "`param`", problems),
            "values" => decl.values = Some(v.clone()),
            "range" => decl.range = Some(v.clone()),
            "metric" => decl.metric = expect_string(v, "`metric`", problems),
            "goal" => decl.goal = expect_string(v, "`goal`", problems),
            "table" => decl.table = expect_string(v, "`table`", problems),
            "keep" => decl.keep = expect_string(v, "`keep`", problems),
            "columns" => decl.columns = Some(v.clone()),
            other => {
                let mut p = Problem::error(
                    Code::UnknownKey,
                    format!("unknown key `{other}` in [sweep]"),
                    key.span,
                    "unknown key",
                );
                p = p.with_help(match did_you_mean(other, KEYS) {
                    Some(s) => format!("did you mean `{s}`?"),
                    None => format!("[sweep] takes {}", KEYS.join(", ")),
                });
                problems.push(p);
            }
        }
    }
    Some(decl)
}

fn parse_meta(value: &SValue, meta: &mut Meta, problems: &mut Vec<Problem>) {
    let Some(entries) = value.as_table() else {
        problems.push(Problem::error(
            Code::WrongType,
            "`pipeline` must be a table",
            value.span,
            "expected a table",
        ));
        return;
    };
    for (key, v) in entries {
        match key.name.as_str() {
            "name" => meta.name = expect_string(v, "`name`", problems).map(|s| s.0),
            "description" => meta.description = expect_string(v, "`description`", problems).map(|s| s.0),
            "output_dir" => meta.output_dir = expect_string(v, "`output_dir`", problems),
            "inputs" => match v.as_table() {
                Some(entries) => {
                    for (name, r) in entries {
                        if let Some(r) = parse_output_ref(r, problems) {
                            meta.inputs.push((name.clone(), r));
                        }
                    }
                }
                None => problems.push(Problem::error(
                    Code::WrongType,
                    "`inputs` in [pipeline] maps input names to outputs",
                    v.span,
                    "expected e.g. { image = \"scene.image\" }",
                )),
            },
            other => {
                let mut p = Problem::error(
                    Code::UnknownKey,
                    format!("unknown key `{other}` in [pipeline]"),
                    key.span,
                    "unknown key",
                );
                p = p.with_help(
                    match did_you_mean(other, ["name", "description", "output_dir", "inputs"]) {
                        Some(s) => format!("did you mean `{s}`?"),
                        None => "[pipeline] takes name, description, output_dir and inputs".to_string(),
                    },
                );
                problems.push(p);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_text(text: &str) -> (Document, Vec<Problem>) {
        let mut s = Sources::default();
        let id = s.add("t.toml", text);
        parse(&s, id)
    }

    #[test]
    fn reads_nodes_in_order_with_inputs() {
        let (doc, problems) = parse_text(
            r#"
[pipeline]
name = "x"
[nodes.b]
op = "gaussian"
inputs = { image = "a.image" }
sigma = 2.0
[nodes.a]
op = "load"
path = "in.png"
"#,
        );
        assert!(problems.is_empty(), "{problems:?}");
        assert_eq!(
            doc.nodes.iter().map(|n| n.id.as_str()).collect::<Vec<_>>(),
            ["b", "a"]
        );
        assert_eq!(doc.nodes[0].inputs[0].from.port.as_deref(), Some("image"));
        assert_eq!(doc.nodes[0].params[0].0.name, "sigma");
    }

    #[test]
    fn syntax_errors_carry_spans() {
        let (_, problems) = parse_text("[nodes.a]\nop = \n");
        assert_eq!(problems[0].code, Code::TomlSyntax);
    }

    #[test]
    fn cli_values_fall_back_to_strings() {
        let mut s = Sources::default();
        let id = s.add("--set", "x");
        assert_eq!(parse_cli_value("2.0", id, 0).kind, SKind::Float(2.0));
        assert_eq!(
            parse_cli_value("square:3", id, 0).kind,
            SKind::Str("square:3".into())
        );
        assert!(matches!(
            parse_cli_value("{ fraction_of_max = 0.9 }", id, 0).kind,
            SKind::Table(_)
        ));
    }
}
