//! Embedding mmpipe: what the `mmpipe` command does, from a program of
//! your own.
//!
//! ```sh
//! cargo run -p mmpipe-host --example embed
//! ```
//!
//! 1. Load the operator plugins, found as the command finds them.
//! 2. Build a pipeline in code (no TOML), check it and run it; read its
//!    results as data.
//! 3. Sweep a parameter and read the sweep's report: every trial, the best.
//! 4. Run a batch over files, with a progress callback, and read its report.
//! 5. See what a mistake looks like: the diagnostics point at the value
//!    given in code.
//! 6. Give an image held in memory (a camera frame, a numpy array) to a
//!    pipeline input, as GStreamer's `appsrc` does, instead of a file.
//!
//! The test suite runs this example (`tests/embed.rs`), so it stays true.

use mmpipe_host::builder::{PipelineBuilder, PipelineSource, SweepSpec};
use mmpipe_host::graph::Goal;
use mmpipe_host::modes::batch::{self, BatchOptions, Item, ItemOutcome};
use mmpipe_host::modes::Progress;
use mmpipe_host::{Data, Given, LoadOptions, Registry, RunOutput, Runtime, SearchPath};
use mmpipe_plugin_api::PixelFormat;
use std::path::Path;

/// What the example found, for its test to check.
#[derive(Debug)]
pub struct Summary {
    /// The mean grey level of the smoothed scene.
    pub smoothed_mean: f64,
    /// The sweep's trials: (sigma, delta_p).
    pub trials: Vec<(f64, Option<f64>)>,
    /// The sigma the sweep chose.
    pub best_sigma: Option<f64>,
    /// The batch items that succeeded, and the progress events seen.
    pub batch_done: usize,
    /// Progress events the batch reported.
    pub batch_events: usize,
    /// The rendered diagnostic of the deliberate mistake.
    pub mistake: String,
    /// The mean of the scene given in memory and smoothed as in step 2.
    pub given_mean: f64,
}

/// Adds a node `scene` drawing a `width` x `height` scene from `seed`.
fn add_scene(p: &mut PipelineBuilder, width: i64, height: i64, seed: i64) {
    p.node("scene", "scene")
        .param("scene", "width", width)
        .param("scene", "height", height)
        .param("scene", "seed", seed);
}

/// The mean grey level of node `node`'s gray8 image result, if it has one.
fn mean_of(out: &RunOutput, node: &str) -> Option<f64> {
    out.results
        .iter()
        .find_map(|(id, _, value)| match (value, id == node) {
            (Data::Image(img), true) => match img.to_owned_image() {
                mmpipe_plugin_api::OwnedImage::Gray8(pixels) => {
                    let sum: f64 = pixels.pixels().iter().map(|&v| f64::from(v)).sum();
                    Some(sum / pixels.pixels().len() as f64)
                }
                _ => None,
            },
            _ => None,
        })
}

/// A scene, smoothed with `sigma`, binarized by Otsu's method and scored
/// against the scene's exact object mask with Baddeley's delta_p.
fn segmentation(sigma: f64) -> PipelineBuilder {
    let mut p = PipelineBuilder::new("segment a generated scene");
    add_scene(&mut p, 96, 64, 3);
    p.node("smooth", "gaussian")
        .connect("smooth", "image", "scene.image")
        .param("smooth", "sigma", sigma);
    p.node("binary", "threshold").connect("binary", "image", "smooth");
    p.node("boundary", "boundary")
        .connect("boundary", "mask", "scene.ideal");
    p.node("edges", "boundary")
        .connect("edges", "mask", "binary.image");
    p.node("score", "delta_p")
        .connect("score", "ideal", "boundary")
        .connect("score", "estimate", "edges");
    p
}

/// Runs the example; `work` is a scratch folder for the batch's files.
pub fn run(work: &Path) -> Result<Summary, Box<dyn std::error::Error>> {
    // 1. Plugins, and one thread pool for everything that follows.
    let mut registry = Registry::load(&SearchPath::standard(&[]));
    // The host's own `given` operator, for step 6.
    registry.add_given_operator();
    let rt = Runtime::new(Some(2))?;

    // 2. One run: its results (the outputs no node reads) come back as
    //    data, and nothing is written.
    let mut smooth = PipelineBuilder::new("smooth a generated scene");
    add_scene(&mut smooth, 96, 64, 3);
    smooth
        .node("smooth", "gaussian")
        .connect("smooth", "image", "scene.image")
        .param("smooth", "sigma", 1.5);
    let checked = smooth.check(&registry, &LoadOptions::default());
    let graph = checked.graph.ok_or("the pipeline is valid")?;
    let out = rt.run(&graph).map_err(|e| format!("{e:?}"))?;
    let smoothed_mean = mean_of(&out, "smooth").ok_or("smooth.image is a gray8 image")?;
    println!("smooth.image: mean {smoothed_mean:.2}");

    // 3. A sweep of sigma, minimizing delta_p; the report is data too.
    let mut sweep = segmentation(1.0);
    sweep.sweep(&SweepSpec {
        param: "smooth.sigma".into(),
        values: [0.5, 1.0, 2.0, 4.0].into_iter().map(Into::into).collect(),
        metric: "score.delta_p".into(),
        goal: Goal::Minimize,
        table: None,
        keep_all: false,
        columns: Vec::new(),
    });
    let checked = sweep.check(&registry, &LoadOptions::default());
    let graph = checked.graph.ok_or("the sweep is valid")?;
    let out = rt.run(&graph).map_err(|e| format!("{e:?}"))?;
    let report = out.sweep.ok_or("a sweep report")?;
    let trials: Vec<(f64, Option<f64>)> = report
        .trials
        .iter()
        .map(|t| (t.value.as_f64().unwrap_or(f64::NAN), t.metric))
        .collect();
    for (sigma, metric) in &trials {
        println!("sigma {sigma}: delta_p {metric:?}");
    }
    let best_sigma = report.best_value().and_then(|v| v.as_f64());
    println!("best sigma: {best_sigma:?}");

    // 4. A batch: three generated images written to files, then the same
    //    smoothing run on each, in parallel, with progress.
    let inputs = work.join("inputs");
    std::fs::create_dir_all(&inputs)?;
    for seed in 1..=3 {
        let mut p = PipelineBuilder::new("write a test image");
        p.output_dir(&inputs);
        add_scene(&mut p, 48, 32, seed);
        p.node("save", "save")
            .connect("save", "image", "scene.image")
            .param("save", "path", format!("scene-{seed}.png"));
        let graph = p.check(&registry, &LoadOptions::default()).graph.ok_or("valid")?;
        rt.run(&graph).map_err(|e| format!("{e:?}"))?;
    }
    let mut smooth = PipelineBuilder::new("smooth each input");
    smooth
        .node("scene", "scene")
        .declare_input("image", "scene.image");
    smooth
        .node("smooth", "gaussian")
        .connect("smooth", "image", "scene.image")
        .param("smooth", "sigma", 2.0);
    smooth
        .node("save", "save")
        .connect("save", "image", "smooth")
        .param("save", "path", "smoothed.png");
    let items: Vec<Item> = (1..=3)
        .map(|seed| Item {
            name: format!("scene-{seed}"),
            inputs: vec![format!(
                "image={}",
                inputs.join(format!("scene-{seed}.png")).display()
            )],
        })
        .collect();
    let options = BatchOptions {
        base: LoadOptions::default(),
        output: work.join("smoothed"),
    };
    let mut events = 0;
    let report = batch::run(
        &rt,
        &registry,
        &PipelineSource::from(smooth),
        &items,
        &options,
        &(),
        &mut |event| {
            events += 1;
            if let Progress::Done { result, .. } = event {
                println!("batch: {} {:?}", result.name, result.outcome);
            }
        },
    );
    let batch_done = report
        .items
        .iter()
        .filter(|i| matches!(i.outcome, ItemOutcome::Done { .. }))
        .count();
    println!(
        "batch: {batch_done} of {} done in {:?}",
        report.items.len(),
        report.wall
    );

    // 5. A mistake: the diagnostic shows the value as the program gave it.
    let mut wrong = segmentation(1.0);
    wrong.param("smooth", "sigma", -1.0);
    let checked = wrong.check(&registry, &LoadOptions::default());
    let mistake = mmpipe_host::diagnostic::render(&checked.problems, &checked.sources, false);
    println!("{mistake}");

    // 6. The scene of step 2, made in memory, then given to the smoothing
    //    pipeline's input `image`: validation is told its format, and the
    //    run puts the image on the input's node (`input_image`).
    let mut scene = PipelineBuilder::new("make a scene");
    add_scene(&mut scene, 96, 64, 3);
    let graph = scene
        .check(&registry, &LoadOptions::default())
        .graph
        .ok_or("valid")?;
    let out = rt.run(&graph).map_err(|e| format!("{e:?}"))?;
    let frame = out
        .results
        .into_iter()
        .find(|(_, port, _)| port == "image")
        .map(|(_, _, value)| value)
        .ok_or("the scene's image")?;
    let mut smooth = PipelineBuilder::new("smooth a given image");
    smooth
        .node("scene", "scene")
        .declare_input("image", "scene.image");
    smooth
        .node("smooth", "gaussian")
        .connect("smooth", "image", "scene.image")
        .param("smooth", "sigma", 1.5);
    let options = LoadOptions {
        given: vec![("image".into(), PixelFormat::Gray8)],
        ..LoadOptions::default()
    };
    let graph = smooth.check(&registry, &options).graph.ok_or("valid")?;
    let mut given = Given::new();
    given.set_input(&graph, "image", frame)?;
    let out = rt.run_given(&graph, &given).map_err(|e| format!("{e:?}"))?;
    let given_mean = mean_of(&out, "smooth").unwrap_or(f64::NAN);
    println!("given and smoothed: mean {given_mean:.2}");

    Ok(Summary {
        smoothed_mean,
        trials,
        best_sigma,
        batch_done,
        batch_events: events,
        mistake,
        given_mean,
    })
}

#[allow(dead_code)]
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let work = std::env::temp_dir().join(format!("mmpipe-embed-{}", std::process::id()));
    let summary = run(&work)?;
    let _ = std::fs::remove_dir_all(&work);
    println!("{summary:#?}");
    Ok(())
}
