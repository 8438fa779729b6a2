//! `mmpipe-imageproc-peer JOBS.json`: times `imageproc` operations for
//! mmpipe's peer benchmarks and prints one JSON object per job on stdout.
//!
//! The harness (`dev/bench/peers.py`) writes the test images as
//! `.npy` files and a job list; each job names an operation, an input file,
//! its parameters, a repeat count and a time budget. Inputs are read once and
//! shared by the jobs; each job runs once to warm up and then `repeat`
//! times (fewer when one run takes so long that `repeat` runs would exceed
//! the budget), and reports the median and minimum wall time in
//! milliseconds, output allocation included, as mmpipe's timings are.
//!
//! Operations (imageproc has no float morphology and no fused gradient):
//! - `erode`, `dilate` (8-bit): `grayscale_erode` / `grayscale_dilate` with
//!   `Mask::square(size / 2)`, a flat `size × size` square.
//! - `gaussian` (8-bit or float): `separable_filter_equal` with the sampled
//!   Gaussian of radius `floor(truncate·σ + 0.5)` normalized to sum 1, the
//!   kernel mmpipe and OpenCV use here (`gaussian_blur_f32` would use radius
//!   `ceil(2σ)`, a smaller kernel that is not the same filter).
//! - `euclidean`: `euclidean_squared_distance_transform` (squared distances
//!   to the nearest non-zero pixel, as f64; no square root is taken, which
//!   favours imageproc slightly).
//! - `chessboard`: `distance_transform` with `Norm::LInf` (8-bit output,
//!   saturating at 255).

use image::{ImageBuffer, Luma};
use imageproc::distance_transform::{distance_transform, euclidean_squared_distance_transform, Norm};
use imageproc::filter::separable_filter_equal;
use imageproc::morphology::{grayscale_dilate, grayscale_erode, Mask};
use serde_json::{json, Value};
use std::collections::HashMap;
use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

// mmpipe's `.npy` reader, the `load` operator's own, compiled in from the
// io plugin's source: it needs only std, while depending on the plugin
// crate would build the plugin, its image codecs and the plugin API into
// this peer. The peer uses only `read_file`.
#[path = "../../../../plugins/io/src/npy.rs"]
#[allow(dead_code)]
mod npy;

type Gray8 = ImageBuffer<Luma<u8>, Vec<u8>>;
type GrayF32 = ImageBuffer<Luma<f32>, Vec<f32>>;

/// A decoded input image.
enum Input {
    U8(Gray8),
    F32(GrayF32),
}

/// Reads a 2-D C-order `.npy` file of `|u1` or `<f4` (the dtypes the
/// harness writes), with mmpipe's own reader.
fn read_npy(path: &Path) -> Result<Input, String> {
    let (header, data) = npy::read_file(path)?;
    let too_large = || {
        format!(
            "{}: {}x{} is too large",
            path.display(),
            header.width,
            header.height
        )
    };
    let (Ok(width), Ok(height)) = (u32::try_from(header.width), u32::try_from(header.height)) else {
        return Err(too_large());
    };
    match data {
        npy::Data::U8(v) => Ok(Input::U8(
            Gray8::from_raw(width, height, v).ok_or_else(too_large)?,
        )),
        npy::Data::F32(v) => Ok(Input::F32(
            GrayF32::from_raw(width, height, v).ok_or_else(too_large)?,
        )),
        _ => Err(format!(
            "{}: dtype {} is not one the peer times (|u1, <f4)",
            path.display(),
            header.dtype.descr()
        )),
    }
}

/// The sampled Gaussian of radius `floor(truncate·σ + 0.5)`, normalized.
fn gaussian_kernel(sigma: f64, truncate: f64) -> Vec<f32> {
    let r = (truncate * sigma + 0.5).floor() as i64;
    let phi: Vec<f64> = (-r..=r)
        .map(|x| (-0.5 * (x * x) as f64 / (sigma * sigma)).exp())
        .collect();
    let sum: f64 = phi.iter().sum();
    phi.iter().map(|p| (p / sum) as f32).collect()
}

/// Runs `f` once to warm up, then up to `repeat` times within `budget`;
/// returns the sorted wall times.
fn time(repeat: usize, budget: Duration, mut f: impl FnMut()) -> Vec<Duration> {
    let t = Instant::now();
    f();
    let first = t.elapsed();
    let fit = (budget.as_secs_f64() / first.as_secs_f64().max(1e-9)).floor() as usize;
    let runs = repeat.min(fit).max(1);
    let mut walls: Vec<Duration> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed()
        })
        .collect();
    walls.sort();
    walls
}

fn run_job(job: &Value, inputs: &mut HashMap<String, Input>) -> Result<Value, String> {
    let op = job["op"].as_str().ok_or("job without `op`")?;
    let path = job["input"].as_str().ok_or("job without `input`")?;
    let repeat = job["repeat"].as_u64().unwrap_or(7) as usize;
    let budget = Duration::from_secs_f64(job["budget_s"].as_f64().unwrap_or(30.0));
    if !inputs.contains_key(path) {
        inputs.insert(path.to_string(), read_npy(Path::new(path))?);
    }
    let input = &inputs[path];
    let size = job["size"].as_u64().unwrap_or(3);
    let walls = match (op, input) {
        ("erode" | "dilate", Input::U8(img)) => {
            let radius = u8::try_from(size / 2).map_err(|_| format!("size {size} is too large"))?;
            let mask = Mask::square(radius);
            if op == "erode" {
                time(repeat, budget, || {
                    black_box(grayscale_erode(img, &mask));
                })
            } else {
                time(repeat, budget, || {
                    black_box(grayscale_dilate(img, &mask));
                })
            }
        }
        ("gaussian", _) => {
            let sigma = job["sigma"].as_f64().ok_or("gaussian without `sigma`")?;
            let kernel = gaussian_kernel(sigma, job["truncate"].as_f64().unwrap_or(3.0));
            match input {
                Input::U8(img) => time(repeat, budget, || {
                    black_box(separable_filter_equal(img, &kernel));
                }),
                Input::F32(img) => time(repeat, budget, || {
                    black_box(separable_filter_equal(img, &kernel));
                }),
            }
        }
        ("euclidean", Input::U8(img)) => time(repeat, budget, || {
            black_box(euclidean_squared_distance_transform(img));
        }),
        ("chessboard", Input::U8(img)) => time(repeat, budget, || {
            black_box(distance_transform(img, Norm::LInf));
        }),
        _ => return Err(format!("unsupported job: {op} on this input")),
    };
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    Ok(json!({
        "id": job["id"],
        "median_ms": ms(walls[walls.len() / 2]),
        "min_ms": ms(walls[0]),
        "runs": walls.len(),
    }))
}

fn main() -> std::process::ExitCode {
    let Some(jobs_path) = std::env::args().nth(1) else {
        eprintln!("usage: mmpipe-imageproc-peer JOBS.json");
        return std::process::ExitCode::from(2);
    };
    let jobs: Vec<Value> = match std::fs::read_to_string(&jobs_path)
        .map_err(|e| e.to_string())
        .and_then(|t| serde_json::from_str(&t).map_err(|e| e.to_string()))
    {
        Ok(jobs) => jobs,
        Err(e) => {
            eprintln!("{jobs_path}: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    let mut inputs = HashMap::new();
    for job in &jobs {
        let line = match run_job(job, &mut inputs) {
            Ok(v) => v,
            Err(e) => json!({ "id": job["id"], "error": e }),
        };
        println!("{line}");
    }
    std::process::ExitCode::SUCCESS
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_is_normalized_and_has_the_scipy_radius() {
        let k = gaussian_kernel(1.0, 3.0);
        assert_eq!(k.len(), 7);
        assert!((k.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert_eq!(gaussian_kernel(5.0, 3.0).len(), 31);
    }

    #[test]
    fn reads_npy_files() {
        let dir = std::env::temp_dir().join(format!("imageproc-peer-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.npy");
        std::fs::write(&path, npy::encode(3, 2, [1u8, 2, 3, 4, 5, 6])).unwrap();
        let Input::U8(img) = read_npy(&path).unwrap() else {
            panic!("not u8")
        };
        assert_eq!(img.dimensions(), (3, 2));
        assert_eq!(img.get_pixel(2, 1).0, [6]);
        std::fs::remove_dir_all(dir).unwrap();
    }
}
