//! `mmpipe`: run mathematical-morphology pipelines from TOML files.
//!
//! The binary is thin: it parses the command line, loads the plugins, and
//! hands pipelines to the host library. Every operator, including the
//! shipped ones, comes from a plugin library found at run time.
//!
//! Exit codes: 0 success; 1 the pipeline ran and an operator failed;
//! 2 the command line or the pipeline is invalid (nothing ran).

mod apply;
mod calibrate;
mod inspect;
mod report;

use clap::{Args, Parser, Subcommand};
use mmpipe_host::{load_file, LoadOptions, Registry, Runtime, SearchPath};
use std::path::PathBuf;
use std::process::ExitCode;

/// Exit code: an operator failed while running.
pub const EXIT_RUN_FAILED: u8 = 1;
/// Exit code: invalid command line or pipeline; nothing ran.
pub const EXIT_INVALID: u8 = 2;

#[derive(Debug, Parser)]
#[command(
    name = "mmpipe",
    version,
    about = "Mathematical-morphology image pipelines, with operators as plugins"
)]
struct Cli {
    #[command(flatten)]
    global: Global,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Args)]
struct Global {
    /// Also load plugins from DIR (searched before MMPIPE_PLUGIN_PATH and the binary's folder).
    #[arg(long = "plugin-dir", value_name = "DIR", global = true)]
    plugin_dirs: Vec<PathBuf>,
    /// Worker threads (default: one per core).
    #[arg(long, value_name = "N", global = true, value_parser = clap::value_parser!(u16).range(1..))]
    threads: Option<u16>,
    /// Largest image, in pixels, an operator may decode or create.
    #[arg(long = "max-pixels", value_name = "N", global = true, default_value_t = mmpipe_host::exec::DEFAULT_MAX_PIXELS)]
    max_pixels: u64,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a pipeline.
    Run {
        #[command(flatten)]
        pipeline: PipelineArgs,
        /// Write relative output paths under DIR instead of the pipeline's output_dir.
        #[arg(long = "output-dir", value_name = "DIR")]
        output_dir: Option<PathBuf>,
        /// Print the wall time of every node and the total.
        #[arg(long)]
        profile: bool,
    },
    /// Check a pipeline without running any operator.
    Validate {
        #[command(flatten)]
        pipeline: PipelineArgs,
    },
    /// List the loaded plugins and their operators.
    Plugins,
    /// Show an operator's ports and parameters.
    Inspect {
        /// Operator name.
        op: String,
    },
    /// Run one operator on files, without writing a pipeline.
    Apply(apply::ApplyArgs),
    /// Pick a sweep's best value over a data set of (image, ideal) pairs.
    Calibrate(calibrate::CalibrateArgs),
}

/// The pipeline file and what changes it before validation.
#[derive(Debug, Args)]
pub struct PipelineArgs {
    /// The pipeline file.
    file: PathBuf,
    /// Override a parameter: NODE.PARAM=VALUE (VALUE is TOML, or a string).
    #[arg(long = "set", value_name = "NODE.PARAM=VALUE")]
    sets: Vec<String>,
    /// Replace a named input of the pipeline ([pipeline] inputs) by an image file: NAME=FILE.
    #[arg(long = "input", value_name = "NAME=FILE")]
    inputs: Vec<String>,
}

impl PipelineArgs {
    /// The load options these arguments describe.
    pub fn options(&self, output_dir: Option<PathBuf>) -> LoadOptions {
        LoadOptions {
            sets: self.sets.clone(),
            output_dir,
            inputs: self.inputs.clone(),
        }
    }
}

fn load_registry(global: &Global) -> Registry {
    let registry = Registry::load(&SearchPath::standard(&global.plugin_dirs));
    for e in &registry.errors {
        eprintln!("warning: plugin refused: {e}");
    }
    registry
}

fn runtime(global: &Global) -> Result<Runtime, ExitCode> {
    match Runtime::new(global.threads.map(usize::from)) {
        Ok(mut rt) => {
            rt.max_pixels = global.max_pixels;
            Ok(rt)
        }
        Err(e) => {
            eprintln!("error: {e}");
            Err(ExitCode::from(EXIT_RUN_FAILED))
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let color = report::use_color();
    match &cli.command {
        Command::Run {
            pipeline,
            output_dir,
            profile,
        } => {
            let registry = load_registry(&cli.global);
            let checked = load_file(&pipeline.file, &pipeline.options(output_dir.clone()), &registry);
            eprint!(
                "{}",
                mmpipe_host::diagnostic::render(&checked.problems, &checked.sources, color)
            );
            let Some(graph) = checked.graph else {
                return report::invalid(&checked.problems);
            };
            let rt = match runtime(&cli.global) {
                Ok(rt) => rt,
                Err(code) => return code,
            };
            match rt.run(&graph) {
                Ok(out) => {
                    if let Some(sweep) = &out.sweep {
                        print!("{}", sweep.to_text());
                    }
                    for f in &out.files {
                        println!("wrote {}", report::display_path(f));
                    }
                    if *profile {
                        eprint!("{}", report::profile_table(&out, rt.threads()));
                    }
                    ExitCode::SUCCESS
                }
                Err(errors) => report::run_failed(&errors),
            }
        }
        Command::Validate { pipeline } => {
            let registry = load_registry(&cli.global);
            let checked = load_file(&pipeline.file, &pipeline.options(None), &registry);
            let file = &pipeline.file;
            eprint!(
                "{}",
                mmpipe_host::diagnostic::render(&checked.problems, &checked.sources, color)
            );
            match &checked.graph {
                Some(graph) => {
                    println!("{}: ok ({} nodes)", file.display(), graph.nodes.len());
                    ExitCode::SUCCESS
                }
                None => report::invalid(&checked.problems),
            }
        }
        Command::Plugins => {
            let registry = load_registry(&cli.global);
            print!("{}", inspect::plugins_text(&registry));
            ExitCode::SUCCESS
        }
        Command::Inspect { op } => {
            let registry = load_registry(&cli.global);
            match inspect::inspect_text(&registry, op) {
                Ok(text) => {
                    print!("{text}");
                    ExitCode::SUCCESS
                }
                Err(message) => {
                    eprintln!("error: {message}");
                    ExitCode::from(EXIT_INVALID)
                }
            }
        }
        Command::Apply(args) => {
            let registry = load_registry(&cli.global);
            let rt = match runtime(&cli.global) {
                Ok(rt) => rt,
                Err(code) => return code,
            };
            apply::apply(args, &registry, &rt, color)
        }
        Command::Calibrate(args) => {
            let registry = load_registry(&cli.global);
            let rt = match runtime(&cli.global) {
                Ok(rt) => rt,
                Err(code) => return code,
            };
            calibrate::calibrate(args, &registry, &rt, color)
        }
    }
}
