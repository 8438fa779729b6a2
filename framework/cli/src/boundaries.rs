//! `mmpipe evaluate-boundaries DIR`: the BSDS500 boundary benchmark on a
//! folder of boundary maps and human annotations.
//!
//! The benchmark is the library `mmpipe_evaluate::boundaries`; this is its
//! command line: reading the folder's `index.csv` (one row per annotation:
//! `id`, `boundary`, and `pb` when the folder carries its maps), or the
//! maps of `--pb DIR` (`<id>.png`), or the output of a pipeline run on each
//! photograph (`--pipeline FILE --node NODE`), the suite's three result
//! files and a precision–recall chart in `--output-dir`, and a summary on
//! stdout.

use crate::report;
use clap::Args;
use mmpipe_evaluate::boundaries::{self, BoundaryImage, BoundaryReport, BoundarySettings};
use mmpipe_evaluate::EvalError;
use mmpipe_host::{Registry, Runtime};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `mmpipe evaluate-boundaries`.
#[derive(Debug, Args)]
pub struct BoundaryArgs {
    /// Folder with `index.csv` (columns id, boundary, and optionally pb; one row per human annotation, paths relative to the folder or to its parent).
    #[arg(value_name = "DIR")]
    dir: PathBuf,
    /// Folder of boundary maps to score, `<id>.png` (8-bit: strength = value / 255, or binary); default: the index's `pb` column.
    #[arg(long, value_name = "DIR")]
    pb: Option<PathBuf>,
    /// Number of thresholds K (k/(K+1), k = 1..K), as the suite's nthresh.
    #[arg(long, value_name = "K", default_value_t = 99, value_parser = clap::value_parser!(u64).range(1..=255))]
    thresholds: u64,
    /// Matching radius as a fraction of the image diagonal.
    #[arg(long = "max-dist", value_name = "F", default_value_t = 0.0075)]
    max_dist: f64,
    /// Do not thin the binarized maps (the suite thins them).
    #[arg(long = "no-thin")]
    no_thin: bool,
    /// Write eval_bdry.txt, eval_bdry_thr.txt, eval_bdry_img.txt (the suite's formats) and pr.svg here.
    #[arg(long = "output-dir", value_name = "DIR")]
    output_dir: Option<PathBuf>,
    /// Print the figures as JSON.
    #[arg(long)]
    json: bool,
    /// Make the boundary maps with this pipeline: it runs once per image (the index's `image` column given as its input `image`), and the image output named by --node is scored.
    #[arg(long, value_name = "FILE.toml", conflicts_with = "pb")]
    pipeline: Option<PathBuf>,
    /// The pipeline's output to score: NODE or NODE.PORT (gray8 as it is; gray16 and grayf32 divided by their maximum and rounded to 8 bits).
    #[arg(long, value_name = "NODE[.PORT]", requires = "pipeline")]
    node: Option<String>,
    /// Override a parameter of the pipeline: NODE.PARAM=VALUE (VALUE is TOML, or a string).
    #[arg(long = "set", value_name = "NODE.PARAM=VALUE", requires = "pipeline")]
    sets: Vec<String>,
}

/// A path of the index: relative to its folder, or, when nothing is there,
/// to the folder's parent (the convention of a data set index that covers
/// several folders, as `shared/data/segmentation`'s).
fn resolve(dir: &Path, path: &str) -> PathBuf {
    let here = dir.join(path);
    match dir.parent() {
        Some(parent) if !here.exists() && parent.join(path).exists() => parent.join(path),
        _ => here,
    }
}

/// The images of the folder: annotations grouped by id, in id order.
fn images(args: &BoundaryArgs) -> Result<Vec<BoundaryImage>, String> {
    let index = args.dir.join("index.csv");
    let text =
        std::fs::read_to_string(&index).map_err(|e| format!("cannot read {}: {e}", index.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| header.iter().position(|h| h.trim() == name);
    let (Some(id_col), Some(gt_col)) = (col("id"), col("boundary")) else {
        return Err(format!(
            "{}: the header needs the columns `id` and `boundary`",
            index.display()
        ));
    };
    let pb_col = col("pb");
    let image_col = col("image");
    if args.pipeline.is_some() && image_col.is_none() {
        return Err(format!("{}: --pipeline needs an `image` column", index.display()));
    }
    let mut by_id: BTreeMap<String, (Option<PathBuf>, Vec<PathBuf>)> = BTreeMap::new();
    for (n, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        // The `src` column may quote commas; the columns used come first.
        let fields: Vec<&str> = line.split(',').collect();
        let field = |c: usize| {
            fields
                .get(c)
                .map(|s| s.trim())
                .ok_or_else(|| format!("{}:{}: no column {}", index.display(), n + 2, c + 1))
        };
        let id = field(id_col)?.to_string();
        let gt = resolve(&args.dir, field(gt_col)?);
        let pb = match (&args.pb, pb_col) {
            // With --pipeline the map is made from the photograph.
            _ if args.pipeline.is_some() => Some(resolve(&args.dir, field(image_col.unwrap_or(0))?)),
            (Some(dir), _) => Some(dir.join(format!("{id}.png"))),
            (None, Some(c)) => Some(resolve(&args.dir, field(c)?)),
            (None, None) => None,
        };
        let entry = by_id.entry(id).or_insert_with(|| (pb.clone(), Vec::new()));
        entry.1.push(gt);
    }
    let mut out = Vec::new();
    for (id, (pb, truths)) in by_id {
        let Some(pb) = pb else {
            return Err(format!(
                "{} has no `pb` column: give the boundary maps with --pb DIR (<id>.png)",
                index.display()
            ));
        };
        for path in std::iter::once(&pb).chain(&truths) {
            if !path.is_file() {
                return Err(format!("{id}: {} does not exist", path.display()));
            }
        }
        out.push(BoundaryImage {
            id,
            pb: pb.canonicalize().unwrap_or(pb),
            truths: truths
                .into_iter()
                .map(|t| t.canonicalize().unwrap_or(t))
                .collect(),
        });
    }
    if out.is_empty() {
        return Err(format!("{} lists no annotation", index.display()));
    }
    Ok(out)
}

/// A 2-D gray8 array as a NumPy `.npy` file (version 1.0), which the `load`
/// operator reads.
fn npy_u8(width: usize, height: usize, pixels: &[u8]) -> Vec<u8> {
    let mut header = format!("{{'descr': '|u1', 'fortran_order': False, 'shape': ({height}, {width}), }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(pixels);
    out
}

/// Runs `pipeline` on each image (its `pb` path is the photograph) and
/// writes the output `node[.port]` as an 8-bit map into `dir`, returning the
/// images with their maps in place of the photographs.
fn pipeline_maps(
    args: &BoundaryArgs,
    pipeline: &Path,
    images: Vec<BoundaryImage>,
    dir: &Path,
    registry: &Registry,
    rt: &Runtime,
    color: bool,
) -> Result<Vec<BoundaryImage>, ExitCode> {
    let Some(target) = args.node.as_deref() else {
        return Err(report::usage_error(
            "--pipeline needs --node NODE[.PORT]: the output to score",
        ));
    };
    let (node, port) = target.split_once('.').unwrap_or((target, "image"));
    if let Err(e) = std::fs::create_dir_all(dir) {
        eprintln!("error: cannot create {}: {e}", dir.display());
        return Err(ExitCode::from(crate::EXIT_RUN_FAILED));
    }
    let mut out = Vec::with_capacity(images.len());
    for image in images {
        let options = mmpipe_host::LoadOptions {
            sets: args.sets.clone(),
            inputs: vec![format!("image={}", image.pb.display())],
            ..Default::default()
        };
        let checked = mmpipe_host::load_file(pipeline, &options, registry);
        let Some(graph) = &checked.graph else {
            eprint!(
                "{}",
                mmpipe_host::diagnostic::render(&checked.problems, &checked.sources, color)
            );
            return Err(report::invalid(&checked.problems));
        };
        let result = rt.run(graph).map_err(|errors| report::run_failed(&errors))?;
        let Some(data) = result
            .results
            .iter()
            .find(|(n, p, _)| n == node && p == port)
            .map(|(_, _, d)| d)
        else {
            return Err(report::usage_error(&format!(
                "{}: the run has no output `{node}.{port}` (name an image output of a node with --node)",
                pipeline.display()
            )));
        };
        let mmpipe_host::Data::Image(img) = data else {
            return Err(report::usage_error(&format!("`{node}.{port}` is not an image")));
        };
        let view = img.view();
        let (w, h) = (view.width(), view.height());
        let values: Vec<f64> = match &view {
            mmpipe_plugin_api::AnyImage::Gray8(v) => {
                v.rows().flat_map(|r| r.iter().map(|&p| f64::from(p))).collect()
            }
            mmpipe_plugin_api::AnyImage::Gray16(v) => {
                v.rows().flat_map(|r| r.iter().map(|&p| f64::from(p))).collect()
            }
            mmpipe_plugin_api::AnyImage::GrayF32(v) => {
                v.rows().flat_map(|r| r.iter().map(|&p| f64::from(p))).collect()
            }
        };
        let pixels: Vec<u8> = if matches!(view, mmpipe_plugin_api::AnyImage::Gray8(_)) {
            values.iter().map(|&v| v as u8).collect()
        } else {
            let max = values
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .fold(0.0f64, f64::max);
            values
                .iter()
                .map(|&v| {
                    if max > 0.0 && v.is_finite() {
                        (v / max * 255.0).round().clamp(0.0, 255.0) as u8
                    } else {
                        0
                    }
                })
                .collect()
        };
        let path = dir.join(format!("{}.npy", image.id));
        // Quiet: these are inputs of the evaluation, not its report.
        report::write_output(&path, &npy_u8(w, h, &pixels), true)?;
        out.push(BoundaryImage { pb: path, ..image });
    }
    Ok(out)
}

/// The precision–recall chart: the per-threshold curve, iso-F curves, the
/// ODS point.
pub fn pr_svg(report: &BoundaryReport) -> String {
    let (size, margin) = (400.0, 50.0);
    let px = |r: f64| margin + r * size;
    let py = |p: f64| margin + (1.0 - p) * size;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{w}\" font-family=\"sans-serif\" font-size=\"12\">\n\
         <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n\
         <rect x=\"{margin}\" y=\"{margin}\" width=\"{size}\" height=\"{size}\" fill=\"none\" stroke=\"black\"/>\n",
        w = size + 2.0 * margin
    );
    for f in [0.2, 0.4, 0.6, 0.8] {
        // Iso-F: P = F·R / (2R − F) for R > F/2.
        let pts: Vec<String> = (0..=100)
            .map(|k| f / 2.0 + (1.0 - f / 2.0) * k as f64 / 100.0)
            .map(|r| (r, f * r / (2.0 * r - f)))
            .filter(|&(_, p)| p <= 1.0)
            .map(|(r, p)| format!("{:.1},{:.1}", px(r), py(p)))
            .collect();
        s += &format!(
            "<polyline points=\"{}\" fill=\"none\" stroke=\"#bbb\" stroke-dasharray=\"3,3\"/>\n<text x=\"{:.1}\" y=\"{:.1}\" fill=\"#888\">F={f}</text>\n",
            pts.join(" "),
            px(1.0) - 40.0,
            py(f * 1.0 / (2.0 - f)) - 3.0
        );
    }
    let curve: Vec<String> = report
        .per_threshold
        .iter()
        .map(|p| format!("{:.1},{:.1}", px(p.recall), py(p.precision)))
        .collect();
    s += &format!(
        "<polyline points=\"{}\" fill=\"none\" stroke=\"#1f77b4\" stroke-width=\"2\"/>\n",
        curve.join(" ")
    );
    s += &format!(
        "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"4\" fill=\"#d62728\"/>\n<text x=\"{:.1}\" y=\"{:.1}\">ODS F={:.3} (OIS {:.3}, AP {:.3})</text>\n",
        px(report.ods.recall),
        py(report.ods.precision),
        margin + 8.0,
        margin + 18.0,
        report.ods.f,
        report.ois.f,
        report.ap
    );
    for k in 0..=5 {
        let v = k as f64 / 5.0;
        s += &format!(
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{v:.1}</text>\n<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{v:.1}</text>\n",
            px(v),
            margin + size + 16.0,
            margin - 6.0,
            py(v) + 4.0
        );
    }
    s += &format!(
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">recall</text>\n<text x=\"14\" y=\"{:.1}\" transform=\"rotate(-90 14 {:.1})\" text-anchor=\"middle\">precision</text>\n</svg>\n",
        margin + size / 2.0,
        margin + size + 36.0,
        margin + size / 2.0,
        margin + size / 2.0
    );
    s
}

/// Runs `mmpipe evaluate-boundaries`.
pub fn evaluate_boundaries(
    args: &BoundaryArgs,
    registry: &Registry,
    rt: &Runtime,
    quiet: bool,
    color: bool,
) -> ExitCode {
    if !(args.max_dist > 0.0 && args.max_dist < 1.0) {
        return report::usage_error(&format!("--max-dist must be in (0, 1), got {}", args.max_dist));
    }
    let images = match images(args) {
        Ok(i) => i,
        Err(e) => return report::usage_error(&e),
    };
    let images = match &args.pipeline {
        None => images,
        Some(pipeline) => {
            let dir = args
                .output_dir
                .clone()
                .unwrap_or_else(|| {
                    std::env::temp_dir().join(format!("mmpipe-boundaries-{}", std::process::id()))
                })
                .join("maps");
            match pipeline_maps(args, pipeline, images, &dir, registry, rt, color) {
                Ok(i) => i,
                Err(code) => return code,
            }
        }
    };
    let settings = BoundarySettings {
        thresholds: args.thresholds as usize,
        max_dist: args.max_dist,
        thin: !args.no_thin,
    };
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(images.len() as u64)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} images, {elapsed} elapsed, ETA {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let result = boundaries::evaluate_boundaries(registry, rt, &images, &settings, &|done, _| {
        bar.set_position(done as u64)
    });
    bar.finish_and_clear();
    let report = match result {
        Ok(r) => r,
        Err(EvalError::Input(e)) => return report::usage_error(&e),
        Err(EvalError::Invalid(checked)) => {
            eprint!(
                "{}",
                mmpipe_host::diagnostic::render(&checked.problems, &checked.sources, color)
            );
            return report::invalid(&checked.problems);
        }
        Err(EvalError::Run(errors)) => return report::run_failed(&errors),
    };
    if let Some(dir) = &args.output_dir {
        if let Err(e) = std::fs::create_dir_all(dir) {
            eprintln!("error: cannot create {}: {e}", dir.display());
            return ExitCode::from(crate::EXIT_RUN_FAILED);
        }
        for (name, text) in [
            ("eval_bdry.txt", report.eval_bdry()),
            ("eval_bdry_thr.txt", report.eval_bdry_thr()),
            ("eval_bdry_img.txt", report.eval_bdry_img()),
            ("pr.svg", pr_svg(&report)),
        ] {
            if let Err(code) = report::write_output(&dir.join(name), text.as_bytes(), quiet) {
                return code;
            }
        }
    }
    if args.json {
        let point = |p: &boundaries::Point| serde_json::json!({"threshold": p.threshold, "recall": p.recall, "precision": p.precision, "f": p.f});
        let json = serde_json::json!({
            "images": report.ids.len(),
            "thresholds": settings.thresholds,
            "ods": point(&report.ods),
            "ois": {"recall": report.ois.recall, "precision": report.ois.precision, "f": report.ois.f},
            "ap": report.ap,
            "per_threshold": report.per_threshold.iter().map(point).collect::<Vec<_>>(),
            "per_image": report.ids.iter().zip(&report.per_image)
                .map(|(id, p)| serde_json::json!({"id": id, "best": point(p)})).collect::<Vec<_>>(),
        });
        println!("{json}");
    } else {
        println!(
            "{} images, {} thresholds, maxDist {}: ODS F {:.4} (R {:.4}, P {:.4}, threshold {:.4}); OIS F {:.4} (R {:.4}, P {:.4}); AP {:.4}",
            report.ids.len(),
            settings.thresholds,
            settings.max_dist,
            report.ods.f,
            report.ods.recall,
            report.ods.precision,
            report.ods.threshold,
            report.ois.f,
            report.ois.recall,
            report.ois.precision,
            report.ap
        );
    }
    ExitCode::SUCCESS
}
