//! `mmpipe apply OP --in PORT=FILE --param NAME=VALUE --out FILE`: one
//! operator on files, like `gegl -- op` or ImageMagick's `convert`.
//!
//! The command builds the pipeline it means (`load` nodes for the inputs,
//! the operator, `save` nodes for the outputs) with the host's
//! [`PipelineBuilder`] and runs it through exactly the validation and
//! execution a pipeline file gets; every value keeps its place in the
//! command line, so a bad `--param` is reported with a caret under the
//! argument that holds it.

use crate::inspect::is_image;
use crate::report;
use clap::Args;
use mmpipe_host::builder::PipelineBuilder;
use mmpipe_host::document::{SKey, SKind, SValue};
use mmpipe_host::schema_json::value_to_json;
use mmpipe_host::{Data, LoadOptions, Registry, Runtime};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `mmpipe apply`.
#[derive(Debug, Args)]
pub struct ApplyArgs {
    /// Operator name (see `mmpipe plugins`).
    op: String,
    /// An input: PORT=FILE (or just FILE for an operator with one input).
    #[arg(long = "in", value_name = "PORT=FILE")]
    inputs: Vec<String>,
    /// A parameter: NAME=VALUE, VALUE read as TOML when it parses (2.0, [3, 4], {fraction_of_max = 0.9}), else as a string.
    #[arg(long = "param", value_name = "NAME=VALUE")]
    params: Vec<String>,
    /// Write an image output: FILE (the single image output) or PORT=FILE; format from the extension.
    #[arg(long = "out", value_name = "[PORT=]FILE")]
    outs: Vec<String>,
    /// Print the non-image outputs as one JSON object keyed by port.
    #[arg(long)]
    json: bool,
    /// Run N times and report the operator's median wall time (for benchmarks; inputs are re-read each time, outside the timing).
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    repeat: u32,
    /// Run the whole graph N more times first, untimed (for benchmarks: the first run of a process pays for page faults and cold caches).
    #[arg(long, value_name = "N", default_value_t = 0)]
    warmup: u32,
}

fn absolute(path: &str) -> PathBuf {
    let p = Path::new(path);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir()
            .map(|d| d.join(p))
            .unwrap_or_else(|_| p.to_path_buf())
    }
}

/// A path value at `span`, made absolute (command-line paths are relative
/// to the current folder).
fn path_value(file: &str, span: mmpipe_host::diagnostic::Span) -> SValue {
    SValue {
        kind: SKind::Str(absolute(file).to_string_lossy().into_owned()),
        span,
    }
}

/// `--in PORT=FILE` named a port the operator does not have.
fn unknown_input_port(schema: &mmpipe_plugin_api::OpSchema, port: &str) -> String {
    let names: Vec<&str> = schema.inputs.iter().map(|p| p.name.as_str()).collect();
    if names.is_empty() {
        return format!("`{}` takes no inputs; drop --in {port}=...", schema.name);
    }
    let mut message = format!(
        "`{}` has no input port `{port}`; its ports: {}",
        schema.name,
        names.join(", ")
    );
    if let Some(close) = mmpipe_host::diagnostic::did_you_mean(port, names.iter().copied()) {
        message.push_str(&format!(" (did you mean `{close}`?)"));
    }
    message
}

/// Runs `mmpipe apply`.
pub fn apply(args: &ApplyArgs, registry: &Registry, rt: &Runtime, color: bool) -> ExitCode {
    let providers = registry.providers(&args.op);
    let Some(handle) = providers.first() else {
        return match crate::inspect::inspect_text(registry, &args.op) {
            Err(message) => report::usage_error(&message),
            Ok(_) => report::usage_error(&format!("unknown operator `{}`", args.op)),
        };
    };
    let schema = &handle.schema;
    let node = args.op.as_str();
    // The pipeline is built from the command line itself, so that every
    // problem points at the argument it comes from.
    let mut p = PipelineBuilder::new(format!("apply {node}"));
    let op_text = p.text("mmpipe apply", node);
    p.node_at(node, node, op_text.span(0..node.len()));
    for spec in &args.inputs {
        let text = p.text("--in", spec);
        // PORT=FILE; a bare FILE is the operator's only input.
        let (port, port_span, file, file_span) = match spec.split_once('=') {
            Some((port, file)) => (
                port.to_string(),
                text.span(0..port.len()),
                file,
                text.span(port.len() + 1..spec.len()),
            ),
            None if schema.inputs.len() == 1 => {
                let all = text.span(0..spec.len());
                (schema.inputs[0].name.clone(), all, spec.as_str(), all)
            }
            None => {
                let names: Vec<&str> = schema.inputs.iter().map(|p| p.name.as_str()).collect();
                return report::usage_error(&format!(
                    "--in {spec}: write PORT=FILE (`{node}` takes several inputs: {})",
                    names.join(", ")
                ));
            }
        };
        // A port that does not exist is the whole story: checking the rest
        // would add an unconnected port and a file `mask=m.npy` to it.
        let Some(port_spec) = schema.input_index(&port).map(|i| &schema.inputs[i]) else {
            return report::usage_error(&unknown_input_port(schema, &port));
        };
        if !is_image(port_spec) {
            return report::usage_error(&format!(
                "input `{port}` of `{node}` takes {}, which cannot be read from a file",
                port_spec.kind.describe()
            ));
        }
        let load = format!("input_{port}");
        p.node_at(&load, "load", port_span);
        let key = SKey {
            name: "path".into(),
            span: file_span,
        };
        p.param_at(&load, key, path_value(file, file_span));
        p.connect_at(node, &port, port_span, &load, file_span);
    }
    for spec in &args.params {
        let text = p.text("--param", spec);
        if p.param_text(node, text).is_err() {
            return report::usage_error(&format!("--param {spec}: write NAME=VALUE"));
        }
    }
    let image_outputs: Vec<&str> = schema
        .outputs
        .iter()
        .filter(|p| is_image(p))
        .map(|p| p.name.as_str())
        .collect();
    let mut saved = Vec::new();
    for spec in &args.outs {
        let text = p.text("--out", spec);
        let (port, file, file_span) = match spec.split_once('=') {
            Some((port, file)) if image_outputs.contains(&port) => {
                (port.to_string(), file, text.span(port.len() + 1..spec.len()))
            }
            _ if image_outputs.len() == 1 => (
                image_outputs[0].to_string(),
                spec.as_str(),
                text.span(0..spec.len()),
            ),
            _ if image_outputs.is_empty() => {
                return report::usage_error(&format!("`{node}` has no image output to write with --out"))
            }
            _ => {
                return report::usage_error(&format!(
                    "--out {spec}: `{node}` has several image outputs ({}); write PORT=FILE",
                    image_outputs.join(", ")
                ))
            }
        };
        let save = format!("output_{port}");
        let whole = text.span(0..spec.len());
        p.node_at(&save, "save", whole);
        p.connect_at(&save, "image", whole, &format!("{node}.{port}"), whole);
        let key = SKey {
            name: "path".into(),
            span: file_span,
        };
        p.param_at(&save, key, path_value(file, file_span));
        saved.push(port);
    }
    let checked = p.check(registry, &LoadOptions::default());
    eprint!(
        "{}",
        mmpipe_host::diagnostic::render(&checked.problems, &checked.sources, color)
    );
    let Some(graph) = checked.graph else {
        return report::invalid(&checked.problems);
    };
    let mut walls = Vec::with_capacity(args.repeat as usize);
    let mut last = None;
    for run in 0..args.warmup + args.repeat {
        match rt.run(&graph) {
            Ok(out) => {
                if run >= args.warmup {
                    walls.extend(out.timings.iter().filter(|t| t.node == node).map(|t| t.wall));
                }
                last = Some(out);
            }
            Err(errors) => return report::run_failed(&errors),
        }
    }
    let out = last.expect("at least one run");
    if args.repeat > 1 {
        walls.sort();
        let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
        eprintln!(
            "timing: {node} median {:.3} ms, min {:.3} ms over {} runs on {} threads",
            ms(walls[walls.len() / 2]),
            ms(walls[0]),
            walls.len(),
            rt.threads()
        );
    }
    let mut json = serde_json::Map::new();
    for (id, port, value) in &out.results {
        if id != node {
            continue;
        }
        match value {
            Data::Image(_) => {
                if !saved.contains(port) {
                    eprintln!("note: image output `{port}` was not written (add --out {port}=FILE)");
                }
            }
            Data::Scalar(v) => {
                json.insert(
                    port.clone(),
                    serde_json::Number::from_f64(*v)
                        .map(Into::into)
                        .unwrap_or_default(),
                );
            }
            Data::Value(v) => {
                json.insert(port.clone(), value_to_json(v));
            }
        }
    }
    if args.json {
        println!("{}", serde_json::Value::Object(json));
    } else {
        for (port, value) in &json {
            println!("{port} = {value}");
        }
        for f in &out.files {
            println!("wrote {}", report::display_path(f));
        }
    }
    ExitCode::SUCCESS
}
