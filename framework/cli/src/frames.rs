//! Sequences: `mmpipe run FILE --frames DIR` runs the pipeline on every
//! image of DIR in natural name order, one frame after another
//! (`mmpipe_host::modes::frames`), and reports frames per second.
//!
//! This file is the command's side: binding each `--frames [NAME=]DIR` to
//! a declared input, validating the pipeline on the first frame, the
//! progress bar and the per-frame lines, Ctrl-C, and printing the summary
//! (`mmpipe_report::frames`). The first Ctrl-C stops after the current
//! frame; a second one stops the current frame between operators (files
//! are written atomically either way); a third quits at once.

use crate::report;
use mmpipe_host::modes::frames::{self, FrameOutcome, FrameResult, FramesOptions, Sequence};
use mmpipe_host::modes::Progress;
use mmpipe_host::{load_file, LoadOptions, Registry, Runtime};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::Arc;

/// What `mmpipe run --frames` was asked to do.
#[derive(Debug)]
pub struct FramesRequest<'a> {
    /// The pipeline file.
    pub file: &'a Path,
    /// `--set` overrides and `--input NAME=FILE` inputs shared by every frame.
    pub base: LoadOptions,
    /// `--frames [NAME=]DIR`, as written.
    pub frames: &'a [String],
    /// The names in `[pipeline] inputs`.
    pub declared: &'a [String],
    /// `--output DIR`: the root of the per-frame folders (default: the
    /// pipeline's output folder).
    pub output: Option<&'a Path>,
    /// Print the summary as JSON.
    pub json: bool,
    /// Print the per-node profile over every frame done.
    pub profile: bool,
    /// Print errors only.
    pub quiet: bool,
    /// Print every frame and the buffer pool's counters.
    pub verbose: bool,
    /// Colour in diagnostics.
    pub color: bool,
}

/// Binds each `--frames [NAME=]DIR` to a declared input.
pub fn bind(
    specs: &[String],
    declared: &[String],
    fixed: &[String],
) -> Result<Vec<(String, PathBuf)>, String> {
    let mut out: Vec<(String, PathBuf)> = Vec::new();
    for spec in specs {
        let (name, dir) = match spec.split_once('=') {
            Some((n, d)) if declared.iter().any(|x| x == n) => (n.to_string(), d.to_string()),
            _ if declared.len() == 1 => (declared[0].clone(), spec.clone()),
            _ if declared.is_empty() => {
                return Err(
                    "--frames needs a named input: declare it in [pipeline] as inputs = { image = \"node.port\" }"
                        .to_string(),
                )
            }
            _ => {
                return Err(format!(
                    "--frames {spec}: the pipeline has several inputs ({}); write --frames NAME=DIR",
                    declared.join(", ")
                ))
            }
        };
        if out.iter().any(|(n, _)| *n == name) {
            return Err(format!("--frames binds input `{name}` twice"));
        }
        if fixed
            .iter()
            .any(|f| f.split_once('=').is_some_and(|(n, _)| n == name))
        {
            return Err(format!("input `{name}` is given both by --frames and by --input"));
        }
        out.push((name, PathBuf::from(dir)));
    }
    Ok(out)
}

/// Ctrl-C: first stop after the current frame, then stop the current frame
/// (between operators), then quit.
fn handle_interrupts(rt: &Runtime) -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    let presses = AtomicU8::new(0);
    let (flag, cancel) = (stop.clone(), rt.cancel.clone());
    let _ = ctrlc::set_handler(move || match presses.fetch_add(1, Ordering::SeqCst) {
        0 => {
            flag.store(true, Ordering::SeqCst);
            eprintln!("\ninterrupted: stopping after the current frame (Ctrl-C again to stop it now)");
        }
        1 => {
            cancel.store(true, Ordering::SeqCst);
            eprintln!("\ninterrupted: finishing running operators (Ctrl-C again to quit at once)");
        }
        _ => std::process::exit(130),
    });
    stop
}

/// Runs a sequence.
pub fn run(req: &FramesRequest<'_>, registry: &Registry, rt: &Runtime) -> ExitCode {
    let bound = match bind(req.frames, req.declared, &req.base.inputs) {
        Ok(b) => b,
        Err(e) => return report::usage_error(&e),
    };
    let sequence = match Sequence::list(&bound) {
        Ok(s) => s,
        Err(e) => return report::usage_error(&format!("--frames {e}")),
    };
    // Validate once, on the first frame.
    let mut options = req.base.clone();
    if let Some(out) = req.output {
        options.output_dir = Some(out.to_path_buf());
    }
    options.inputs.extend(sequence.first_inputs());
    let checked = load_file(req.file, &options, registry);
    eprint!(
        "{}",
        mmpipe_host::diagnostic::render(&checked.problems, &checked.sources, req.color)
    );
    if req.verbose {
        for note in &checked.notes {
            eprintln!("note: {note}");
        }
    }
    let Some(graph) = checked.graph else {
        return report::invalid(&checked.problems);
    };
    let bar = if req.quiet || req.json || req.verbose {
        indicatif::ProgressBar::hidden()
    } else {
        let bar = indicatif::ProgressBar::new(sequence.len() as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} frames, {per_sec}, {elapsed} {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    };
    let mut progress = |event: Progress<'_, FrameResult>| {
        let Progress::Done { result: f, .. } = event else {
            return;
        };
        match &f.outcome {
            FrameOutcome::Failed(reason) => {
                bar.suspend(|| eprintln!("error: frame {} ({}): {reason}", f.name, f.inputs[0].display()))
            }
            outcome if req.verbose && !req.json => {
                let what = match outcome {
                    FrameOutcome::Done { files, .. } => mmpipe_host::diagnostic::counted(files.len(), "file"),
                    _ => "not run".to_string(),
                };
                eprintln!(
                    "frame {}: {:.3} ms, {what}; buffers {} allocated, {} reused",
                    f.name,
                    f.wall.as_secs_f64() * 1e3,
                    f.buffers.allocated,
                    f.buffers.reused
                );
            }
            _ => {}
        }
        bar.inc(1);
    };
    let options = FramesOptions {
        stop: handle_interrupts(rt),
    };
    let done = match frames::run(
        rt,
        graph,
        &sequence,
        &options,
        &mmpipe_report::SweepFiles,
        &mut progress,
    ) {
        Ok(done) => done,
        Err(e) => return report::usage_error(&e),
    };
    bar.finish_and_clear();
    if req.json {
        println!("{}", mmpipe_report::frames::json(&done));
    } else {
        print!(
            "{}",
            mmpipe_report::frames::summary(&done, &report::display_path(&done.output))
        );
        if req.verbose {
            eprintln!("{}", mmpipe_report::frames::pool_line(&done.buffers));
        }
    }
    let profile = done.profile();
    if req.profile && profile.frames > 0 {
        eprint!("{}", mmpipe_report::frames::profile_table(&profile, done.threads));
    }
    if done.ok() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(crate::EXIT_RUN_FAILED)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_bind_to_declared_inputs() {
        let one = ["image".to_string()];
        let two = ["image".to_string(), "ideal".to_string()];
        assert_eq!(
            bind(&["d".into()], &one, &[]).unwrap(),
            [("image".into(), "d".into())]
        );
        assert_eq!(
            bind(&["ideal=m".into(), "image=d".into()], &two, &[]).unwrap(),
            [("ideal".into(), "m".into()), ("image".into(), "d".into())]
        );
        assert!(bind(&["d".into()], &two, &[]).unwrap_err().contains("NAME=DIR"));
        assert!(bind(&["d".into()], &[], &[]).is_err());
        assert!(bind(&["d".into()], &one, &["image=x.png".into()]).is_err());
        assert!(bind(&["image=a".into(), "image=b".into()], &two, &[]).is_err());
    }
}
