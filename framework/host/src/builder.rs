//! Pipelines built in code, checked exactly as pipeline files are.
//!
//! Commands and embedding programs (`mmpipe apply`, `mmpipe evaluate`, the
//! Python package) build pipelines from what their caller gave them rather
//! than from a file. A [`PipelineBuilder`] produces the same [`Document`] a
//! file parses into, so the same validation runs and reports the same
//! diagnostics, and every value keeps a location in a text the caller can
//! recognize:
//!
//! - a value given in code (`builder.param("smooth", "sigma", 2.0)`) is shown
//!   as `sigma = 2.0` in a source named after its node (`smooth.sigma`);
//! - a value that came from the caller's own text (an `--param sigma=-1`
//!   argument) keeps that text: [`PipelineBuilder::text`] registers it and
//!   the `*_at` methods take spans into it, so the diagnostic points into
//!   the command line, as `--set` does.
//!
//! No TOML is generated and parsed back: nothing of the builder's own
//! making ever appears in a message.
//!
//! ```no_run
//! use mmpipe_host::builder::PipelineBuilder;
//! use mmpipe_host::{LoadOptions, Registry, Runtime, SearchPath};
//!
//! let registry = Registry::load(&SearchPath::standard(&[]));
//! let mut p = PipelineBuilder::new("smooth and erode");
//! p.node("scene", "scene").param("scene", "width", 128).param("scene", "height", 96);
//! p.node("smooth", "gaussian").connect("smooth", "image", "scene.image").param("smooth", "sigma", 2.0);
//! p.node("eroded", "erode").connect("eroded", "image", "smooth").param("eroded", "se", "square:5");
//! let checked = p.check(&registry, &LoadOptions::default());
//! let graph = checked.graph.expect("a valid pipeline");
//! let out = Runtime::new(Some(2)).unwrap().run(&graph).unwrap();
//! ```

use crate::diagnostic::{SourceId, Sources, Span};
use crate::document::{self, Document, InputDecl, NodeDecl, OutputRef, PortSel, SKey, SValue, SweepDecl};
use crate::graph::Goal;
use crate::loader::Registry;
use crate::validate::{self, Checked, LoadOptions};
use mmpipe_plugin_api::Value;
use std::path::{Path, PathBuf};

/// A text of the caller's (a command-line argument, say) that spans point
/// into; see [`PipelineBuilder::text`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Text {
    id: SourceId,
}

impl Text {
    /// The bytes `range` of the text.
    pub fn span(self, range: std::ops::Range<usize>) -> Span {
        Span::new(self.id, range)
    }
}

/// The trials of a sweep built in code.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSpec {
    /// `node.param` (or `node.param.variant` for a choice's value).
    pub param: String,
    /// The values tried, in order.
    pub values: Vec<Value>,
    /// `node.port` of the scalar output to optimize.
    pub metric: String,
    /// Minimize or maximize the metric.
    pub goal: Goal,
    /// File stem of the trials table (default `sweep`).
    pub table: Option<String>,
    /// Run every trial's writers (`keep = "all"`), not only the best's.
    pub keep_all: bool,
    /// More columns of the trials table (`node.port` or `node.port.field`).
    pub columns: Vec<String>,
}

/// A pipeline being built in code; see the module docs.
#[derive(Debug, Clone)]
pub struct PipelineBuilder {
    sources: Sources,
    doc: Document,
    base_dir: Option<PathBuf>,
}

impl PipelineBuilder {
    /// An empty pipeline called `name`.
    pub fn new(name: impl Into<String>) -> Self {
        let mut doc = Document::default();
        doc.meta.name = Some(name.into());
        PipelineBuilder {
            sources: Sources::default(),
            doc,
            base_dir: None,
        }
    }

    /// Sets the description.
    pub fn description(&mut self, text: impl Into<String>) -> &mut Self {
        self.doc.meta.description = Some(text.into());
        self
    }

    /// The folder relative input paths are resolved against (default: the
    /// current folder).
    pub fn base_dir(&mut self, dir: impl Into<PathBuf>) -> &mut Self {
        self.base_dir = Some(dir.into());
        self
    }

    /// The folder relative output paths are resolved against (default: the
    /// base folder).
    pub fn output_dir(&mut self, dir: impl AsRef<Path>) -> &mut Self {
        let text = dir.as_ref().to_string_lossy().into_owned();
        let span = self.written(
            "[pipeline].output_dir",
            &format!("output_dir = {}", quote(&text)),
            13,
        );
        self.doc.meta.output_dir = Some((text, span));
        self
    }

    /// Registers a text of the caller's (`name` is how messages call it,
    /// e.g. `--param`), for the `*_at` methods to point into.
    pub fn text(&mut self, name: &str, text: &str) -> Text {
        Text {
            id: self.sources.add(name, text),
        }
    }

    /// Adds node `id` running operator `op`.
    pub fn node(&mut self, id: &str, op: &str) -> &mut Self {
        let span = self.written(id, &format!("op = {}", quote(op)), 5);
        self.node_at(id, op, span)
    }

    /// [`PipelineBuilder::node`] with the operator name at `span`.
    pub fn node_at(&mut self, id: &str, op: &str, span: Span) -> &mut Self {
        self.doc.nodes.push(NodeDecl {
            id: id.to_string(),
            id_span: span,
            op: Some((op.to_string(), span)),
            plugin: None,
            inputs: Vec::new(),
            params: Vec::new(),
            frames: None,
        });
        self
    }

    /// Pins node `id`'s operator to plugin `plugin` (when two provide it).
    pub fn plugin(&mut self, id: &str, plugin: &str) -> &mut Self {
        let span = self.written(&format!("{id}.plugin"), &format!("plugin = {}", quote(plugin)), 9);
        if let Some(node) = self.node_mut(id) {
            node.plugin = Some((plugin.to_string(), span));
        }
        self
    }

    /// Sets parameter `name` of node `id`. The value is shown in messages
    /// as `name = value`, in a source called `id.name`.
    pub fn param(&mut self, id: &str, name: &str, value: impl Into<Value>) -> &mut Self {
        let value = value.into();
        let line = format!("{name} = ");
        let text = format!("{line}{}", toml_text(&value));
        let source = self.sources.add(format!("{id}.{name}"), text.clone());
        let parsed = document::parse_cli_value(&text[line.len()..], source, line.len());
        let key = SKey {
            name: name.to_string(),
            span: Span::new(source, 0..name.len()),
        };
        self.param_at(id, key, parsed)
    }

    /// Sets a parameter from the caller's text: `name=value` in `text`
    /// (read as `mmpipe run --set` reads its values: TOML when it parses,
    /// else a string), with messages pointing into that text.
    pub fn param_text(&mut self, id: &str, text: Text) -> Result<&mut Self, String> {
        let whole = self.sources.text(text.id).clone();
        let Some((name, value)) = whole.split_once('=') else {
            return Err(format!("`{whole}` is not NAME=VALUE"));
        };
        let parsed = document::parse_cli_value(value, text.id, name.len() + 1);
        let key = SKey {
            name: name.to_string(),
            span: text.span(0..name.len()),
        };
        Ok(self.param_at(id, key, parsed))
    }

    /// Sets a parameter whose name and value are already spanned.
    pub fn param_at(&mut self, id: &str, key: SKey, value: SValue) -> &mut Self {
        if let Some(node) = self.node_mut(id) {
            match node.params.iter_mut().find(|(k, _)| k.name == key.name) {
                Some(entry) => *entry = (key, value),
                None => node.params.push((key, value)),
            }
        }
        self
    }

    /// Connects input port `port` of node `id` to `from` (`"node"` or
    /// `"node.port"`).
    pub fn connect(&mut self, id: &str, port: &str, from: &str) -> &mut Self {
        let prefix = format!("{port} = ");
        let text = format!("{prefix}{}", quote(from));
        let source = self.sources.add(format!("{id}.inputs"), text.clone());
        self.connect_at(
            id,
            port,
            Span::new(source, 0..port.len()),
            from,
            Span::new(source, prefix.len()..text.len()),
        )
    }

    /// [`PipelineBuilder::connect`] with the port name and the reference at
    /// spans of the caller's choosing.
    pub fn connect_at(
        &mut self,
        id: &str,
        port: &str,
        port_span: Span,
        from: &str,
        from_span: Span,
    ) -> &mut Self {
        let (node, out_port) = match from.split_once('.') {
            Some((n, p)) => (n.to_string(), Some(p.to_string())),
            None => (from.to_string(), None),
        };
        if let Some(decl) = self.node_mut(id) {
            decl.inputs.push(InputDecl {
                port: PortSel::Named(port.to_string()),
                port_span,
                from: OutputRef {
                    node,
                    port: out_port,
                    span: from_span,
                },
            });
        }
        self
    }

    /// Declares a named input (`[pipeline] inputs`): the output `from`
    /// that `--input name=FILE` (or a batch, or a frame sequence) replaces.
    pub fn declare_input(&mut self, name: &str, from: &str) -> &mut Self {
        let prefix = format!("{name} = ");
        let text = format!("{prefix}{}", quote(from));
        let source = self.sources.add("[pipeline].inputs", text.clone());
        let (node, port) = match from.split_once('.') {
            Some((n, p)) => (n.to_string(), Some(p.to_string())),
            None => (from.to_string(), None),
        };
        self.doc.meta.inputs.push((
            SKey {
                name: name.to_string(),
                span: Span::new(source, 0..name.len()),
            },
            OutputRef {
                node,
                port,
                span: Span::new(source, prefix.len()..text.len()),
            },
        ));
        self
    }

    /// Sweeps a parameter (see [`SweepSpec`]).
    pub fn sweep(&mut self, spec: &SweepSpec) -> &mut Self {
        let mut lines = String::new();
        let mut spans = Vec::new();
        let mut line = |lines: &mut String, key: &str, value: String| {
            let start = lines.len() + key.len() + 3;
            lines.push_str(&format!("{key} = {value}\n"));
            spans.push((start, start + value.len()));
        };
        let values = Value::List(spec.values.clone());
        line(&mut lines, "param", quote(&spec.param));
        line(&mut lines, "values", toml_text(&values));
        line(&mut lines, "metric", quote(&spec.metric));
        let goal = spec.goal.name();
        line(&mut lines, "goal", quote(goal));
        line(
            &mut lines,
            "table",
            quote(spec.table.as_deref().unwrap_or("sweep")),
        );
        line(
            &mut lines,
            "keep",
            quote(if spec.keep_all { "all" } else { "best" }),
        );
        let columns = Value::List(spec.columns.iter().map(|c| Value::Str(c.clone())).collect());
        line(&mut lines, "columns", toml_text(&columns));
        let source = self.sources.add("[sweep]", lines.clone());
        let at = |i: usize| Span::new(source, spans[i].0..spans[i].1);
        let text = |i: usize, s: &str| Some((s.to_string(), at(i)));
        let parsed = |i: usize| {
            let (a, b) = spans[i];
            document::parse_cli_value(&lines[a..b], source, a)
        };
        self.doc.sweep = Some(SweepDecl {
            span: Span::new(source, 0..lines.len()),
            param: text(0, &spec.param),
            values: Some(parsed(1)),
            range: None,
            metric: text(2, &spec.metric),
            goal: text(3, goal),
            table: text(4, spec.table.as_deref().unwrap_or("sweep")),
            keep: text(5, if spec.keep_all { "all" } else { "best" }),
            columns: (!spec.columns.is_empty()).then(|| parsed(6)),
        });
        self
    }

    /// The document built so far, as a file would parse into.
    pub fn document(&self) -> &Document {
        &self.doc
    }

    /// Checks the pipeline against the loaded operators, exactly as a file
    /// is checked (the options' `--set` and `--input` overrides included).
    pub fn check(self, registry: &Registry, options: &LoadOptions) -> Checked {
        let base = match self.base_dir {
            Some(dir) => dir,
            None => std::env::current_dir().unwrap_or_default(),
        };
        validate::check_document(self.sources, self.doc, Vec::new(), &base, options, registry)
    }

    fn node_mut(&mut self, id: &str) -> Option<&mut NodeDecl> {
        self.doc.nodes.iter_mut().find(|n| n.id == id)
    }

    /// Registers `text` under `name` and returns the span of its tail
    /// from byte `from` on.
    fn written(&mut self, name: &str, text: &str, from: usize) -> Span {
        let source = self.sources.add(name, text);
        Span::new(source, from.min(text.len())..text.len())
    }
}

/// Where a pipeline comes from, for the run modes that check it again for
/// every input of a batch or every pair of a calibration (each with its own
/// `--input` files): a file, or a pipeline built in code.
#[derive(Debug, Clone)]
pub enum PipelineSource {
    /// A pipeline file.
    File(PathBuf),
    /// A pipeline built with a [`PipelineBuilder`].
    Built(Box<PipelineBuilder>),
    /// A pipeline file's text, held in memory (named `name` in
    /// diagnostics; relative paths resolved against `base_dir`).
    Text {
        /// The name diagnostics give it.
        name: String,
        /// The TOML text.
        text: String,
        /// The folder its relative paths are resolved against.
        base_dir: PathBuf,
    },
}

impl PipelineSource {
    /// Reads and checks the pipeline with `options`.
    pub fn check(&self, registry: &Registry, options: &LoadOptions) -> Checked {
        match self {
            PipelineSource::File(path) => validate::load_file(path, options, registry),
            PipelineSource::Built(builder) => builder.as_ref().clone().check(registry, options),
            PipelineSource::Text { name, text, base_dir } => {
                validate::load_text(name, text, base_dir, options, registry)
            }
        }
    }
}

impl From<PipelineBuilder> for PipelineSource {
    fn from(builder: PipelineBuilder) -> Self {
        PipelineSource::Built(Box::new(builder))
    }
}

/// A TOML basic string.
fn quote(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            c if c.is_control() => out.push_str(&format!("\\u{:04X}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// A value as a pipeline file writes it, so that the document parser reads
/// it back as the same value (non-finite floats as `nan` and `inf`).
pub fn toml_text(value: &Value) -> String {
    match value {
        Value::Bool(b) => b.to_string(),
        Value::Int(i) => i.to_string(),
        Value::Float(f) if f.is_nan() => "nan".to_string(),
        Value::Float(f) if f.is_infinite() => if *f > 0.0 { "inf" } else { "-inf" }.to_string(),
        // Integral floats from 1e15 up print without a point, which would
        // read back as an integer (or overflow one).
        Value::Float(f) => {
            let text = mmpipe_plugin_api::schema::format_float(*f);
            if text.contains(['.', 'e', 'E']) {
                text
            } else {
                format!("{text}.0")
            }
        }
        Value::Str(s) => quote(s),
        Value::List(items) => format!("[{}]", items.iter().map(toml_text).collect::<Vec<_>>().join(", ")),
        Value::Table(entries) => {
            let inner: Vec<String> = entries
                .iter()
                .map(|(k, v)| {
                    let key = if !k.is_empty()
                        && k.chars()
                            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
                    {
                        k.clone()
                    } else {
                        quote(k)
                    };
                    format!("{key} = {}", toml_text(v))
                })
                .collect();
            format!("{{ {} }}", inner.join(", "))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::document::SKind;

    #[test]
    fn values_read_back_as_themselves() {
        for v in [
            Value::Float(2.0),
            Value::Float(1e20),
            Value::Float(f64::NAN),
            Value::Int(-3),
            Value::Str("a \"b\"\n".into()),
            Value::List(vec![Value::Int(1), Value::Float(0.5)]),
            Value::Table(vec![("fraction_of_max".into(), Value::Float(0.9))]),
        ] {
            let mut b = PipelineBuilder::new("t");
            b.node("n", "op").param("n", "p", v.clone());
            let (_, value) = &b.document().nodes[0].params[0];
            match (&value.kind, &v) {
                (SKind::Float(x), Value::Float(y)) if y.is_nan() => assert!(x.is_nan()),
                (SKind::Float(x), Value::Float(y)) => assert_eq!(x, y),
                (SKind::Int(x), Value::Int(y)) => assert_eq!(x, y),
                (SKind::Str(x), Value::Str(y)) => assert_eq!(x, y),
                (SKind::Array(items), Value::List(_)) => assert_eq!(items.len(), 2),
                (SKind::Table(entries), Value::Table(_)) => assert_eq!(entries[0].0.name, "fraction_of_max"),
                other => panic!("{other:?}"),
            }
        }
    }

    #[test]
    fn spans_point_into_the_text_shown() {
        let mut b = PipelineBuilder::new("t");
        b.node("n", "op").param("n", "sigma", 2.5);
        let (key, value) = &b.document().nodes[0].params[0];
        let text = b.sources.text(value.span.source);
        assert_eq!(&text[key.span.start..key.span.end], "sigma");
        assert_eq!(&text[value.span.start..value.span.end], "2.5");
        assert_eq!(b.sources.name(value.span.source), "n.sigma");
        let arg = b.text("--param", "se=square:2");
        b.param_text("n", arg).unwrap();
        let (key, value) = &b.document().nodes[0].params[1];
        assert_eq!(key.name, "se");
        assert_eq!(value.span.start..value.span.end, 3..11);
    }
}
