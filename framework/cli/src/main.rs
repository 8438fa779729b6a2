//! `mmpipe`: run mathematical-morphology pipelines from TOML files.
//!
//! Each subcommand is a module of its own that parses its arguments, calls
//! the host library (`mmpipe-host`, with its run modes), the reports
//! (`mmpipe-report`) or the planner evaluation (`mmpipe-evaluate`), and
//! prints; this file holds the options every subcommand shares and the
//! dispatch. Every operator, the shipped ones included, comes from a plugin
//! library found at run time.
//!
//! Exit codes: 0 success; 1 the pipeline ran and an operator failed;
//! 2 the command line or the pipeline is invalid (nothing ran).

mod apply;
mod batch;
mod boundaries;
mod calibrate;
mod docs;
mod evaluate;
mod frames;
mod graph;
mod inspect;
mod report;
mod run;
mod scaffold;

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
pub(crate) struct Global {
    /// Also load plugins from DIR (searched before MMPIPE_PLUGIN_PATH and the binary's folder).
    #[arg(long = "plugin-dir", value_name = "DIR", global = true)]
    plugin_dirs: Vec<PathBuf>,
    /// Worker threads (default: one per core).
    #[arg(long, value_name = "N", global = true, value_parser = clap::value_parser!(u16).range(1..))]
    threads: Option<u16>,
    /// Print errors only.
    #[arg(long, short = 'q', global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// Also print where plugins were searched and what was skipped.
    #[arg(long, short = 'v', global = true)]
    verbose: bool,
    /// Largest image, in pixels, an operator may decode or create.
    #[arg(long = "max-pixels", value_name = "N", global = true, default_value_t = mmpipe_host::exec::DEFAULT_MAX_PIXELS)]
    max_pixels: u64,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a pipeline.
    Run(run::RunArgs),
    /// Check a pipeline without running any operator.
    Validate {
        #[command(flatten)]
        pipeline: PipelineArgs,
        /// Print the problems as JSON.
        #[arg(long)]
        json: bool,
    },
    /// List the loaded plugins and their operators.
    Plugins {
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Show an operator's ports and parameters.
    Inspect {
        /// Operator name.
        op: String,
        /// Print the schema as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell).
    Completions {
        /// The shell.
        shell: clap_complete::Shell,
    },
    /// Run one operator on files, without writing a pipeline.
    Apply(apply::ApplyArgs),
    /// Pick a sweep's best value over a data set of (image, ideal) pairs.
    Calibrate(calibrate::CalibrateArgs),
    /// Run every planner on folders of benchmark maps and tabulate how each does.
    Evaluate(evaluate::EvaluateArgs),
    /// Score boundary maps against human annotations: the BSDS500 boundary benchmark (ODS, OIS, AP).
    #[command(name = "evaluate-boundaries")]
    EvaluateBoundaries(boundaries::BoundaryArgs),
    /// Draw a pipeline as a graph (Graphviz DOT or Mermaid).
    Graph {
        #[command(flatten)]
        pipeline: PipelineArgs,
        /// Output format.
        #[arg(long, value_enum, default_value_t = GraphFormat::Dot)]
        format: GraphFormat,
    },
    /// Print the reference of every loaded operator as Markdown (docs/reference.md).
    Docs {
        /// Print the diagnostic codes instead (docs/diagnostics.md).
        #[arg(long)]
        diagnostics: bool,
    },
    /// Explain a diagnostic code (`mmpipe explain out_of_range`), like `rustc --explain`.
    Explain {
        /// The code, with or without `mmpipe::`.
        code: String,
    },
    /// Create a new plugin crate: the crate of docs/plugin-guide.md, named NAME.
    NewPlugin {
        /// Crate name (the operator is named after it, `-` becoming `_`).
        name: String,
        /// Folder to create it in.
        #[arg(long, default_value = ".")]
        dir: PathBuf,
        /// The mmpipe checkout whose crates it depends on (default: the one
        /// this binary was built from).
        #[arg(long, value_name = "PATH")]
        mmpipe: Option<PathBuf>,
    },
}

/// Formats of `mmpipe graph`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum GraphFormat {
    /// Graphviz DOT (`dot -Tpng`).
    Dot,
    /// A Mermaid flowchart (renders on GitHub).
    Mermaid,
}

/// The pipeline file and what changes it before validation.
#[derive(Debug, Args)]
pub struct PipelineArgs {
    /// The pipeline file.
    file: PathBuf,
    /// Override a parameter: NODE.PARAM=VALUE (VALUE is TOML, or a string).
    #[arg(long = "set", value_name = "NODE.PARAM=VALUE")]
    sets: Vec<String>,
    /// Replace a named input of the pipeline ([pipeline] inputs) by an image file: NAME=FILE; with --output, a GLOB or INDEX.csv runs a batch.
    #[arg(long = "input", value_name = "NAME=FILE")]
    inputs: Vec<String>,
}

/// The names in `[pipeline] inputs` of a pipeline file (empty when unreadable:
/// validation reports that).
pub(crate) fn declared_inputs(file: &std::path::Path) -> Vec<String> {
    mmpipe_host::document::declared_inputs(&std::fs::read_to_string(file).unwrap_or_default())
}

/// Whether an `--input` value is `NAME=FILE` for a declared input.
pub(crate) fn is_named_input(value: &str, declared: &[String]) -> bool {
    value
        .split_once('=')
        .is_some_and(|(name, _)| declared.iter().any(|d| d == name))
}

/// Stops gracefully on the first Ctrl-C (no new operator starts, running
/// ones finish, so no file is half-written) and at once on the second.
pub(crate) fn handle_interrupts(rt: &Runtime) {
    let cancel = rt.cancel.clone();
    let _ = ctrlc::set_handler(move || {
        if cancel.swap(true, std::sync::atomic::Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!("\ninterrupted: finishing running operators (Ctrl-C again to quit at once)");
    });
}

impl PipelineArgs {
    /// The load options these arguments describe.
    pub fn options(&self, output_dir: Option<PathBuf>) -> LoadOptions {
        LoadOptions {
            sets: self.sets.clone(),
            output_dir,
            inputs: self.inputs.clone(),
            sequence: false,
            given: Vec::new(),
        }
    }
}

pub(crate) fn load_registry(global: &Global) -> Registry {
    let registry = Registry::load(&SearchPath::standard(&global.plugin_dirs));
    if !global.quiet {
        for e in &registry.errors {
            eprintln!("warning: plugin refused: {e}");
        }
    }
    if global.verbose {
        for d in &registry.searched {
            eprintln!("plugins: searched {}", d.display());
        }
        for p in &registry.plugins {
            eprintln!(
                "plugins: loaded {} {} from {}",
                p.name,
                p.version,
                p.path.display()
            );
        }
        for n in &registry.notes {
            eprintln!("plugins: {n}");
        }
    }
    registry
}

pub(crate) fn runtime(global: &Global) -> Result<Runtime, ExitCode> {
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
        Command::Run(args) => run::run(args, &cli.global, color),
        Command::Validate { pipeline, json } => {
            let registry = load_registry(&cli.global);
            let checked = load_file(&pipeline.file, &pipeline.options(None), &registry);
            let file = &pipeline.file;
            if *json {
                println!("{}", report::problems_json(file, &checked));
                return if checked.graph.is_some() {
                    ExitCode::SUCCESS
                } else {
                    ExitCode::from(EXIT_INVALID)
                };
            }
            eprint!(
                "{}",
                mmpipe_host::diagnostic::render(&checked.problems, &checked.sources, color)
            );
            match &checked.graph {
                Some(graph) => {
                    println!(
                        "{}: ok ({})",
                        file.display(),
                        mmpipe_host::diagnostic::counted(graph.nodes.len(), "node")
                    );
                    ExitCode::SUCCESS
                }
                None => report::invalid(&checked.problems),
            }
        }
        Command::Plugins { json } => {
            let registry = load_registry(&cli.global);
            if *json {
                println!("{}", inspect::plugins_json(&registry));
            } else {
                print!("{}", inspect::plugins_text(&registry));
            }
            if registry.plugins.is_empty() {
                // Like `which`: nothing found is a failure scripts can test.
                eprintln!(
                    "error: no plugins found; put plugin libraries in one of the folders \
                     searched, or pass --plugin-dir / set MMPIPE_PLUGIN_PATH"
                );
                return ExitCode::from(EXIT_RUN_FAILED);
            }
            ExitCode::SUCCESS
        }
        Command::Completions { shell } => {
            use clap::CommandFactory;
            clap_complete::generate(*shell, &mut Cli::command(), "mmpipe", &mut std::io::stdout());
            ExitCode::SUCCESS
        }
        Command::Inspect { op, json } => {
            let registry = load_registry(&cli.global);
            let result = if *json {
                inspect::inspect_json(&registry, op)
            } else {
                inspect::inspect_text(&registry, op)
            };
            match result {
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
        Command::Graph { pipeline, format } => {
            let registry = load_registry(&cli.global);
            let checked = load_file(&pipeline.file, &pipeline.options(None), &registry);
            eprint!(
                "{}",
                mmpipe_host::diagnostic::render(&checked.problems, &checked.sources, color)
            );
            let Some(g) = checked.graph else {
                return report::invalid(&checked.problems);
            };
            print!(
                "{}",
                match format {
                    GraphFormat::Dot => graph::dot(&g),
                    GraphFormat::Mermaid => graph::mermaid(&g),
                }
            );
            ExitCode::SUCCESS
        }
        Command::NewPlugin { name, dir, mmpipe } => {
            let checkout = mmpipe.clone().unwrap_or_else(scaffold::default_checkout);
            match scaffold::new_plugin(name, dir, &checkout) {
                Ok(root) => {
                    println!("created {}", report::display_path(&root));
                    println!(
                        "next: cd {} && INSTA_UPDATE=always cargo test && cargo build --release \
                         (docs/plugin-guide.md walks through it)",
                        report::display_path(&root)
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => report::usage_error(&e),
            }
        }
        Command::Docs { diagnostics: true } => {
            print!("{}", mmpipe_host::codes::reference());
            ExitCode::SUCCESS
        }
        Command::Docs { diagnostics: false } => {
            let registry = load_registry(&cli.global);
            print!("{}", docs::reference(&registry));
            ExitCode::SUCCESS
        }
        Command::Explain { code } => match mmpipe_host::Code::parse(code) {
            Some(code) => {
                print!("{}", code.explanation());
                ExitCode::SUCCESS
            }
            None => report::usage_error(&format!(
                "`{code}` is not a diagnostic code (`mmpipe docs --diagnostics` lists them all)"
            )),
        },
        Command::Calibrate(args) => {
            let registry = load_registry(&cli.global);
            let rt = match runtime(&cli.global) {
                Ok(rt) => rt,
                Err(code) => return code,
            };
            calibrate::calibrate(args, &registry, &rt, color)
        }
        Command::Evaluate(args) => {
            let registry = load_registry(&cli.global);
            let rt = match runtime(&cli.global) {
                Ok(rt) => rt,
                Err(code) => return code,
            };
            handle_interrupts(&rt);
            evaluate::evaluate(args, &registry, &rt, cli.global.quiet, color)
        }
        Command::EvaluateBoundaries(args) => {
            let registry = load_registry(&cli.global);
            let rt = match runtime(&cli.global) {
                Ok(rt) => rt,
                Err(code) => return code,
            };
            handle_interrupts(&rt);
            boundaries::evaluate_boundaries(args, &registry, &rt, cli.global.quiet, color)
        }
    }
}
