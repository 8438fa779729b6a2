//! The second phase of reading a pipeline: checking it against the loaded
//! operators' schemas, before any operator runs.
//!
//! Every problem is collected, each pointing at the text it concerns:
//! unknown operators (with a did-you-mean), unknown, missing, ill-typed or
//! out-of-range parameters (quoting the allowed range), unknown nodes and
//! ports, unconnected inputs, port type mismatches naming both ends, cycles
//! (printed as their chain), missing input files and output directories.
//! The result is a resolved [`Graph`]: operators bound, defaults filled in,
//! paths made absolute.

//!
//! The checks are split by concern: [`overrides`] applies the command line
//! (`--set`, `--input`) to the document, [`params`] checks parameter values
//! (through the plugin API's own check) and the operators' own rules,
//! [`wiring`] binds operators and checks edges, cycles and pixel formats,
//! and [`sweep`] checks the `[sweep]` table. Each problem carries a code of
//! the registry in [`crate::codes`].

mod overrides;
mod params;
mod sweep;
mod wiring;

use overrides::{apply_given, apply_inputs, apply_sets};
use params::to_value;
use wiring::{check_cycles, check_formats};

use crate::codes::Code;
use crate::diagnostic::{Problem, SourceId, Sources, Span};
use crate::document::{self, Document};
use crate::graph::{Graph, Node};
use crate::loader::Registry;
use std::path::{Path, PathBuf};

/// Options that change how a pipeline is read.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// `node.param=value` overrides, applied before validation.
    pub sets: Vec<String>,
    /// Overrides `[pipeline] output_dir`.
    pub output_dir: Option<PathBuf>,
    /// `NAME=FILE`: files replacing the pipeline's named inputs.
    pub inputs: Vec<String>,
    /// The pipeline runs over a sequence of frames: nodes marked
    /// `frames = false` (and the nodes that need them) are left out.
    pub sequence: bool,
    /// Named inputs whose images the program gives in memory, with their
    /// formats: each becomes a node `input_NAME` of the host's `given`
    /// operator (the registry needs [`Registry::add_given_operator`]), fed
    /// by [`crate::Given`] at run time.
    ///
    /// [`Registry::add_given_operator`]: crate::Registry::add_given_operator
    pub given: Vec<(String, mmpipe_plugin_api::PixelFormat)>,
}

/// The outcome of reading a pipeline.
#[derive(Debug)]
pub struct Checked {
    /// Texts the problems point into.
    pub sources: Sources,
    /// The graph, when there were no errors.
    pub graph: Option<Graph>,
    /// Errors and warnings, in the order of the text they point at.
    pub problems: Vec<Problem>,
    /// What reading the pipeline changed that the user may want to know
    /// (for `-v`): nodes left out because they only served a default
    /// input that the command line replaced.
    pub notes: Vec<String>,
}

impl Checked {
    /// Whether any problem is an error.
    pub fn has_errors(&self) -> bool {
        self.problems.iter().any(|p| !p.warning)
    }
}

/// Reads, checks and resolves a pipeline file.
pub fn load_file(path: &Path, options: &LoadOptions, registry: &Registry) -> Checked {
    let mut sources = Sources::default();
    let display = path.display().to_string();
    match std::fs::read(path) {
        Ok(bytes) => match String::from_utf8(bytes) {
            Ok(text) => {
                let id = sources.add(display, text);
                let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
                check_source(sources, id, &base, options, registry)
            }
            Err(_) => {
                let id = sources.add(display.clone(), "");
                Checked {
                    notes: Vec::new(),
                    problems: vec![Problem::error(
                        Code::NotText,
                        format!("{display} is not a text file (not UTF-8)"),
                        Span::new(id, 0..0),
                        "",
                    )],
                    sources,
                    graph: None,
                }
            }
        },
        Err(e) => {
            let id = sources.add(display.clone(), "");
            Checked {
                notes: Vec::new(),
                problems: vec![Problem::error(
                    Code::ReadFailed,
                    format!("cannot read {display}: {e}"),
                    Span::new(id, 0..0),
                    "",
                )],
                sources,
                graph: None,
            }
        }
    }
}

/// Checks a pipeline given as text (`base_dir` resolves relative paths).
pub fn load_text(
    name: &str,
    text: &str,
    base_dir: &Path,
    options: &LoadOptions,
    registry: &Registry,
) -> Checked {
    let mut sources = Sources::default();
    let id = sources.add(name, text);
    check_source(sources, id, base_dir, options, registry)
}

fn check_source(
    sources: Sources,
    id: SourceId,
    base_dir: &Path,
    options: &LoadOptions,
    registry: &Registry,
) -> Checked {
    let (doc, problems) = document::parse(&sources, id);
    check_document(sources, doc, problems, base_dir, options, registry)
}

/// Checks a document (parsed from a file, or built in code by
/// [`crate::builder::PipelineBuilder`]) whose spans point into `sources`;
/// `problems` are those found while reading it.
pub fn check_document(
    mut sources: Sources,
    mut doc: Document,
    mut problems: Vec<Problem>,
    base_dir: &Path,
    options: &LoadOptions,
    registry: &Registry,
) -> Checked {
    apply_sets(&mut doc, &options.sets, &mut sources, &mut problems);
    let mut notes = Vec::new();
    apply_inputs(&mut doc, &options.inputs, &mut sources, &mut problems, &mut notes);
    apply_given(&mut doc, &options.given, &mut sources, &mut problems, &mut notes);
    if options.sequence {
        overrides::apply_sequence(&mut doc, &mut notes);
    }
    if problems.iter().any(|p| p.code == Code::TomlSyntax) {
        return Checked {
            sources,
            graph: None,
            problems,
            notes,
        };
    }
    let base_dir = absolute(base_dir);
    let output_dir = match (&options.output_dir, &doc.meta.output_dir) {
        (Some(dir), _) => absolute(dir),
        (None, Some((dir, _))) => clean(&base_dir.join(dir)),
        (None, None) => base_dir.clone(),
    };
    let mut checker = Checker {
        registry,
        doc: &doc,
        sources: &sources,
        base_dir: &base_dir,
        output_dir: &output_dir,
        problems: &mut problems,
        nodes: Vec::new(),
        no_plugins_reported: false,
    };
    checker.check_nodes();
    let sweep = doc.sweep.as_ref().and_then(|decl| checker.check_sweep(decl));
    let nodes = std::mem::take(&mut checker.nodes);
    let mut graph = Graph {
        name: doc.meta.name.clone().unwrap_or_else(|| "pipeline".to_string()),
        description: doc.meta.description.clone().unwrap_or_default(),
        nodes,
        base_dir,
        output_dir,
        sweep,
    };
    if !problems.iter().any(|p| !p.warning) {
        check_cycles(&graph, &mut problems);
    }
    if !problems.iter().any(|p| !p.warning) {
        sweep::check_metric_depends_on_sweep(&graph, &doc, &mut problems);
    }
    if !problems.iter().any(|p| !p.warning) {
        check_formats(&mut graph, &mut problems);
    }
    let ok = !problems.iter().any(|p| !p.warning);
    // In the order of the text they point at (the file first, then the
    // command line's overrides, each in the order written).
    problems.sort_by_key(|p| p.labels.first().map(|(span, _)| (span.source, span.start)));
    Checked {
        sources,
        graph: ok.then_some(graph),
        problems,
        notes,
    }
}

fn absolute(p: &Path) -> PathBuf {
    if p.is_absolute() {
        clean(p)
    } else {
        clean(
            &std::env::current_dir()
                .map(|d| d.join(p))
                .unwrap_or_else(|_| p.to_path_buf()),
        )
    }
}

/// Removes `.` and `name/..` pairs without touching the file system, so
/// messages show `out/x.png` rather than `pipelines/../out/x.png`.
pub fn clean(p: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => match out.components().next_back() {
                Some(Component::Normal(_)) => {
                    out.pop();
                }
                Some(Component::RootDir | Component::Prefix(_)) => {}
                _ => out.push(".."),
            },
            other => out.push(other.as_os_str()),
        }
    }
    out
}

pub(crate) struct Checker<'a> {
    registry: &'a Registry,
    doc: &'a Document,
    /// The texts spans point into, to tell a value of the command line
    /// from one of the file.
    sources: &'a Sources,
    base_dir: &'a Path,
    output_dir: &'a Path,
    problems: &'a mut Vec<Problem>,
    nodes: Vec<Node>,
    /// With no plugin loaded at all, every node's operator is unknown: that
    /// is said once, not once per node.
    no_plugins_reported: bool,
}

impl Checker<'_> {
    pub(super) fn check_nodes(&mut self) {
        // Bind operators first, so inputs can be checked against producers.
        let bound: Vec<Option<crate::loader::OpHandle>> =
            self.doc.nodes.iter().map(|n| self.bind_op(n)).collect();
        for (decl, op) in self.doc.nodes.iter().zip(&bound) {
            let Some(op) = op else { continue };
            let params = self.check_params(decl, op);
            let inputs = self.check_inputs(decl, op, &bound);
            if let (Some(params), Some(inputs)) = (params, inputs) {
                let connected: Vec<bool> = inputs.iter().map(Option::is_some).collect();
                if !self.check_operator_rules(decl, op, &params, &connected, None) {
                    continue;
                }
                self.nodes.push(Node {
                    id: decl.id.clone(),
                    span: decl.id_span,
                    plugin: self.registry.plugins[op.plugin].name.clone(),
                    op: op.clone(),
                    params,
                    inputs,
                    output_formats: Vec::new(),
                });
            }
        }
        // Node indices in edges refer to declaration order; when a node failed
        // to resolve, the graph is not used, so gaps do not matter.
    }
}

#[cfg(test)]
mod tests {
    use super::clean;
    use std::path::Path;

    #[test]
    fn paths_are_cleaned_lexically() {
        assert_eq!(clean(Path::new("/a/b/../c/./d")), Path::new("/a/c/d"));
        assert_eq!(clean(Path::new("/a/../../b")), Path::new("/b"));
        assert_eq!(clean(Path::new("x/../../y")), Path::new("../y"));
    }
}
