//! `mmpipe run`: one pipeline, once (or over a batch of inputs, or over a
//! sequence of frames, which `batch` and `frames` handle).

use crate::{
    batch, declared_inputs, frames, handle_interrupts, is_named_input, load_registry, report, runtime,
};
use crate::{Global, PipelineArgs};
use clap::Args;
use mmpipe_host::load_file;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `mmpipe run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    pipeline: PipelineArgs,
    /// Write relative output paths under DIR instead of the pipeline's output_dir.
    #[arg(long = "output-dir", value_name = "DIR")]
    output_dir: Option<PathBuf>,
    /// Print the wall time of every node and the total (with --frames: each node's median, 95th percentile and largest time over the frames).
    #[arg(long)]
    profile: bool,
    /// Batch mode: write each input's outputs to DIR/<name>/ (inputs given as --input GLOB or --input INDEX.csv).
    #[arg(long, value_name = "DIR")]
    output: Option<PathBuf>,
    /// Batch mode: take the K-th of N shares of the inputs (1-based), e.g. for array jobs.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Print the result (files, timings, sweep trials) as JSON.
    #[arg(long)]
    json: bool,
    /// Sequence mode: run the pipeline on each image of DIR in natural name order, one frame after another, and report frames per second (NAME=DIR when the pipeline has several inputs; repeatable).
    #[arg(long, value_name = "[NAME=]DIR")]
    frames: Vec<String>,
    /// With --frames, also run the nodes marked `frames = false` (left out of frame runs by default).
    #[arg(long, requires = "frames")]
    frames_all: bool,
}

/// Runs `mmpipe run`.
pub fn run(args: &RunArgs, global: &Global, color: bool) -> ExitCode {
    let RunArgs {
        pipeline,
        output_dir,
        profile,
        output,
        shard,
        json,
        frames,
        frames_all,
    } = args;
    let registry = load_registry(global);
    let declared = declared_inputs(&pipeline.file);
    if !frames.is_empty() {
        if shard.is_some() {
            return report::usage_error("--shard splits batches; a sequence runs its frames in order");
        }
        if let Some(other) = pipeline.inputs.iter().find(|i| !is_named_input(i, &declared)) {
            return report::usage_error(&format!(
                "--input {other}: with --frames, --input gives a fixed file for another named input (NAME=FILE)"
            ));
        }
        let rt = match runtime(global) {
            Ok(rt) => rt,
            Err(code) => return code,
        };
        let mut base = pipeline.options(output_dir.clone());
        base.sequence = !*frames_all;
        let request = frames::FramesRequest {
            file: &pipeline.file,
            base,
            frames,
            declared: &declared,
            output: output.as_deref(),
            json: *json,
            profile: *profile,
            quiet: global.quiet,
            verbose: global.verbose,
            color,
        };
        return frames::run(&request, &registry, &rt);
    }
    let (named, sources): (Vec<String>, Vec<String>) = pipeline
        .inputs
        .iter()
        .cloned()
        .partition(|i| is_named_input(i, &declared) || output.is_none());
    if let Some(output) = output {
        if sources.is_empty() {
            return report::usage_error(
                "--output DIR runs a batch: give its inputs as --input GLOB or --input INDEX.csv \
             (for the outputs of this one run, use --output-dir DIR)",
            );
        }
        let default_input = declared
            .iter()
            .find(|d| *d == "image")
            .or(declared.first())
            .cloned()
            .unwrap_or_else(|| "image".to_string());
        let mut items = Vec::new();
        for source in &sources {
            match mmpipe_host::modes::batch::expand(source, &declared, &default_input) {
                Ok(more) => items.extend(more),
                Err(e) => return report::usage_error(&e),
            }
        }
        if let Some(shard) = shard {
            let (k, n) = match batch::parse_shard(shard) {
                Ok(s) => s,
                Err(e) => return report::usage_error(&e),
            };
            items = mmpipe_host::modes::batch::shard(items, k, n);
        }
        let rt = match runtime(global) {
            Ok(rt) => rt,
            Err(code) => return code,
        };
        handle_interrupts(&rt);
        let mut base = pipeline.options(None);
        base.inputs = named;
        return batch::run(
            &pipeline.file,
            &base,
            items,
            output,
            &registry,
            &rt,
            global.verbose,
        );
    }
    if shard.is_some() {
        return report::usage_error("--shard needs a batch (--input GLOB_OR_CSV --output DIR)");
    }
    let checked = load_file(&pipeline.file, &pipeline.options(output_dir.clone()), &registry);
    eprint!(
        "{}",
        mmpipe_host::diagnostic::render(&checked.problems, &checked.sources, color)
    );
    if global.verbose {
        for note in &checked.notes {
            eprintln!("note: {note}");
        }
    }
    let Some(graph) = checked.graph else {
        return report::invalid(&checked.problems);
    };
    let rt = match runtime(global) {
        Ok(rt) => rt,
        Err(code) => return code,
    };
    handle_interrupts(&rt);
    match mmpipe_report::run(&rt, &graph) {
        Ok(out) => {
            if *json {
                println!("{}", mmpipe_report::output::json(&out));
            } else if !global.quiet {
                if let Some(sweep) = &out.sweep {
                    print!("{}", mmpipe_report::table::text(sweep));
                }
                for f in &out.files {
                    println!("wrote {}", report::display_path(f));
                }
            }
            if let Some(edge) = out.sweep.as_ref().and_then(|s| s.edge()) {
                eprintln!("warning: {}", edge.message());
            }
            if *profile {
                eprint!("{}", mmpipe_report::output::profile_table(&out, rt.threads()));
            }
            if global.verbose {
                eprintln!(
                    "{}",
                    mmpipe_report::frames::pool_line(&mmpipe_host::BufferPool::global().stats())
                );
            }
            ExitCode::SUCCESS
        }
        Err(errors) => {
            if *json {
                let list: Vec<String> = errors.iter().map(ToString::to_string).collect();
                println!("{}", serde_json::json!({ "ok": false, "errors": list }));
            }
            report::run_failed(&errors)
        }
    }
}
