//! Oracle tests: every `erode`, `dilate`, `gradient` and `laplacian` case of
//! `shared/fixtures/cases.json` (computed independently with numpy and
//! scipy), run through the in-process harness and compared with the case's
//! rule. Gradient and Laplacian cases run twice: from the image, and from
//! erosion and dilation computed by this plugin and passed on the shared
//! `dilation` / `erosion` ports, as the MGT flow does.

use crate::{Dilate, Erode, Gradient, Laplacian};
use mmpipe_plugin_api::testing::{self, TestInput};
use mmpipe_plugin_api::{Image, Operator, OwnedImage, Value};
use serde_json::Value as Json;
use std::path::{Path, PathBuf};

const FIXTURES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/fixtures");

/// A decoded fixture image: size and pixels as f64.
struct Grid {
    width: usize,
    height: usize,
    data: Vec<f64>,
}

fn load_png(path: &Path) -> Result<Image<u8>, String> {
    let img = image::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let g = img.to_luma8();
    let (w, h) = g.dimensions();
    Ok(Image::from_vec(w as usize, h as usize, g.into_raw()))
}

/// A minimal reader for the fixtures' `.npy` files (2-D, C order, `<f4` or
/// `<f8`).
fn load_npy(path: &Path) -> Result<Grid, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(format!("{}: not a .npy file", path.display()));
    }
    let (header_len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        _ => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
    };
    let header = std::str::from_utf8(&bytes[start..start + header_len]).map_err(|e| e.to_string())?;
    if header.contains("'fortran_order': True") {
        return Err(format!("{}: fortran order", path.display()));
    }
    let descr = ["<f4", "<f8"]
        .into_iter()
        .find(|d| header.contains(&format!("'descr': '{d}'")))
        .ok_or_else(|| format!("{}: unsupported dtype in {header}", path.display()))?;
    let shape = header
        .split("'shape': (")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .ok_or("no shape")?;
    let dims: Vec<usize> = shape
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().map_err(|e| format!("shape {shape}: {e}")))
        .collect::<Result<_, _>>()?;
    let [height, width] = dims[..] else {
        return Err(format!("{}: shape {shape} is not 2-D", path.display()));
    };
    let body = &bytes[start + header_len..];
    let data: Vec<f64> = if descr == "<f4" {
        body.chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64)
            .collect()
    } else {
        body.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect()
    };
    if data.len() != width * height {
        return Err(format!(
            "{}: {} values for {width}x{height}",
            path.display(),
            data.len()
        ));
    }
    Ok(Grid { width, height, data })
}

fn load_input(path: &Path) -> Result<OwnedImage, String> {
    if path.extension().is_some_and(|e| e == "npy") {
        let g = load_npy(path)?;
        Ok(Image::from_vec(g.width, g.height, g.data.iter().map(|&v| v as f32).collect()).into())
    } else {
        Ok(load_png(path)?.into())
    }
}

fn load_expected(path: &Path) -> Result<Grid, String> {
    if path.extension().is_some_and(|e| e == "npy") {
        load_npy(path)
    } else {
        let img = load_png(path)?;
        Ok(Grid {
            width: img.width(),
            height: img.height(),
            data: img.pixels().iter().map(|&p| f64::from(p)).collect(),
        })
    }
}

fn to_grid(img: &OwnedImage) -> Grid {
    let (width, height, data) = match img {
        OwnedImage::Gray8(i) => (
            i.width(),
            i.height(),
            i.pixels().iter().map(|&p| f64::from(p)).collect(),
        ),
        OwnedImage::Gray16(i) => (
            i.width(),
            i.height(),
            i.pixels().iter().map(|&p| f64::from(p)).collect(),
        ),
        OwnedImage::GrayF32(i) => (
            i.width(),
            i.height(),
            i.pixels().iter().map(|&p| f64::from(p)).collect(),
        ),
    };
    Grid { width, height, data }
}

fn json_to_value(v: &Json) -> Value {
    match v {
        Json::Bool(b) => Value::Bool(*b),
        Json::Number(n) => n
            .as_i64()
            .map(Value::Int)
            .unwrap_or_else(|| Value::Float(n.as_f64().unwrap())),
        Json::String(s) => Value::Str(s.clone()),
        Json::Array(items) => Value::List(items.iter().map(json_to_value).collect()),
        Json::Object(entries) => Value::Table(
            entries
                .iter()
                .map(|(k, v)| (k.clone(), json_to_value(v)))
                .collect(),
        ),
        Json::Null => Value::Str(String::new()),
    }
}

/// The operators with oracle cases.
const OPS: [&str; 4] = ["erode", "dilate", "gradient", "laplacian"];

/// How a case's operator gets its inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Route {
    /// From `image` (and `se`).
    Image,
    /// Gradient and Laplacian from `dilation` and `erosion` computed first
    /// by this plugin's `dilate` and `erode`.
    Shared,
}

/// Runs one case; `Ok` is the largest difference, `Err` describes the mismatch.
fn run_case(dir: &Path, case: &Json, route: Route) -> Result<f64, String> {
    let op: &dyn Operator = match case["op"].as_str() {
        Some("erode") => &Erode,
        Some("dilate") => &Dilate,
        Some("gradient") => &Gradient,
        Some("laplacian") => &Laplacian,
        other => return Err(format!("unexpected op {other:?}")),
    };
    let input = load_input(&dir.join(case["inputs"]["image"].as_str().ok_or("no input image")?))?;
    let params: Vec<(String, Value)> = case["params"]
        .as_object()
        .ok_or("no params")?
        .iter()
        .map(|(k, v)| (k.clone(), json_to_value(v)))
        .collect();
    let params: Vec<(&str, Value)> = params.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    let mut inputs = vec![("image", TestInput::Image(input.clone()))];
    if route == Route::Shared {
        for (port, producer) in [("dilation", &Dilate as &dyn Operator), ("erosion", &Erode)] {
            let out = testing::run(producer, &[("image", TestInput::Image(input.clone()))], &params)
                .map_err(|e| format!("{port}: {e}"))?;
            inputs.push((port, TestInput::Image(out.image("image").clone())));
        }
        if case["op"] == "gradient" {
            // The gradient needs no image when both are shared.
            inputs.remove(0);
        }
    }
    let out = testing::run(op, &inputs, &params).map_err(|e| e.to_string())?;
    let actual = to_grid(out.image("image"));
    let expected = load_expected(&dir.join(case["expected"].as_str().ok_or("no expected file")?))?;
    if (actual.width, actual.height) != (expected.width, expected.height) {
        return Err(format!(
            "size {}x{} != expected {}x{}",
            actual.width, actual.height, expected.width, expected.height
        ));
    }
    let tolerance = match case["compare"].as_str() {
        Some("exact") => 0.0,
        Some("abs") => case["tolerance"].as_f64().ok_or("abs without tolerance")?,
        other => return Err(format!("unsupported compare rule {other:?}")),
    };
    let (mut worst, mut at) = (0.0f64, 0);
    for (i, (a, e)) in actual.data.iter().zip(&expected.data).enumerate() {
        let d = (a - e).abs();
        if d > worst || d.is_nan() {
            worst = if d.is_nan() { f64::INFINITY } else { d };
            at = i;
        }
    }
    if worst > tolerance {
        let (x, y) = (at % actual.width, at / actual.width);
        return Err(format!(
            "max |diff| {worst} > {tolerance} at ({x}, {y}): got {}, expected {}",
            actual.data[at], expected.data[at]
        ));
    }
    Ok(worst)
}

#[test]
fn oracle_cases() {
    let dir = PathBuf::from(FIXTURES);
    let Ok(text) = std::fs::read_to_string(dir.join("cases.json")) else {
        eprintln!(
            "WARNING: oracle fixtures not found at {}; skipping the fixture tests",
            dir.display()
        );
        return;
    };
    let doc: Json = serde_json::from_str(&text).expect("cases.json is valid JSON");
    let cases = doc["cases"].as_array().expect("cases.json has a `cases` list");
    let mut ran = 0;
    let mut failures = Vec::new();
    let mut worst = 0.0f64;
    let mut per_op = [0usize; OPS.len()];
    for case in cases.iter() {
        let Some(i) = OPS.iter().position(|op| case["op"].as_str() == Some(op)) else {
            continue;
        };
        per_op[i] += 1;
        let routes: &[Route] = if i >= 2 {
            &[Route::Image, Route::Shared]
        } else {
            &[Route::Image]
        };
        for &route in routes {
            ran += 1;
            match run_case(&dir, case, route) {
                Ok(d) => worst = worst.max(d),
                Err(e) => failures.push(format!(
                    "{} ({route:?}): {e}",
                    case["id"].as_str().unwrap_or("<no id>")
                )),
            }
        }
    }
    for (op, n) in OPS.iter().zip(per_op) {
        assert!(n > 0, "no {op} cases in cases.json");
    }
    assert!(
        failures.is_empty(),
        "{} of {ran} cases failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
    eprintln!("{ran} oracle runs passed ({per_op:?} cases of {OPS:?}; largest difference {worst})");
}
