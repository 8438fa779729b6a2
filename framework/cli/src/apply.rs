//! `mmpipe apply OP --in PORT=FILE --param NAME=VALUE --out FILE`: one
//! operator on files, like `gegl -- op` or ImageMagick's `convert`.
//!
//! The command writes the pipeline it means (`load` nodes for the inputs,
//! the operator, `save` nodes for the outputs) as TOML text and runs it
//! through exactly the validation and execution a pipeline file gets, so a
//! bad `--param` is reported with a caret under the offending value.

use crate::inspect::is_image;
use crate::report;
use clap::Args;
use mmpipe_host::schema_json::value_to_json;
use mmpipe_host::{load_text, Data, LoadOptions, Registry, Runtime};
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

fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

fn toml_value(text: &str) -> String {
    match toml::de::DeValue::parse(text) {
        Ok(_) => text.to_string(),
        Err(_) => toml_string(text),
    }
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
    let mut text = format!("[pipeline]\nname = {}\n", toml_string(&format!("apply {node}")));
    let mut op_inputs = Vec::new();
    for spec in &args.inputs {
        let (port, file) = match spec.split_once('=') {
            Some((p, f)) if schema.input_index(p).is_some() => (p.to_string(), f.to_string()),
            _ if schema.inputs.len() == 1 => (schema.inputs[0].name.clone(), spec.clone()),
            Some((p, _)) => {
                let names: Vec<&str> = schema.inputs.iter().map(|p| p.name.as_str()).collect();
                return report::usage_error(&format!(
                    "`{node}` has no input port `{p}`; its inputs are: {}",
                    names.join(", ")
                ));
            }
            None => {
                return report::usage_error(&format!(
                    "--in {spec}: write PORT=FILE (`{node}` has several inputs)"
                ))
            }
        };
        let port_spec = &schema.inputs[schema.input_index(&port).expect("checked above")];
        if !is_image(port_spec) {
            return report::usage_error(&format!(
                "input `{port}` of `{node}` takes {}, which cannot be read from a file",
                port_spec.kind.describe()
            ));
        }
        let load = format!("input_{port}");
        text.push_str(&format!(
            "\n[nodes.{load}]\nop = \"load\"\npath = {}\n",
            toml_string(&absolute(&file).to_string_lossy())
        ));
        op_inputs.push(format!("{port} = \"{load}\""));
    }
    text.push_str(&format!("\n[nodes.{node}]\nop = {}\n", toml_string(&args.op)));
    if !op_inputs.is_empty() {
        text.push_str(&format!("inputs = {{ {} }}\n", op_inputs.join(", ")));
    }
    for spec in &args.params {
        let Some((name, value)) = spec.split_once('=') else {
            return report::usage_error(&format!("--param {spec}: write NAME=VALUE"));
        };
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return report::usage_error(&format!("--param {spec}: `{name}` is not a parameter name"));
        }
        text.push_str(&format!("{name} = {}\n", toml_value(value)));
    }
    let image_outputs: Vec<&str> = schema
        .outputs
        .iter()
        .filter(|p| is_image(p))
        .map(|p| p.name.as_str())
        .collect();
    let mut saved = Vec::new();
    for spec in &args.outs {
        let (port, file) = match spec.split_once('=') {
            Some((p, f)) if image_outputs.contains(&p) => (p.to_string(), f.to_string()),
            _ if image_outputs.len() == 1 => (image_outputs[0].to_string(), spec.clone()),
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
        text.push_str(&format!(
            "\n[nodes.{save}]\nop = \"save\"\ninputs = {{ image = \"{node}.{port}\" }}\npath = {}\n",
            toml_string(&absolute(&file).to_string_lossy())
        ));
        saved.push(port);
    }
    let checked = load_text(
        &format!("mmpipe apply {node}"),
        &text,
        &std::env::current_dir().unwrap_or_default(),
        &LoadOptions::default(),
        registry,
    );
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
