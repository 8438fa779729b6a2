//! Oracle tests: every `gaussian` case of
//! `shared/fixtures/cases.json` (computed independently with scipy), run
//! through the in-process harness and compared with the case's rule.

use crate::Gaussian;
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

/// Runs one case; `Ok` is the largest difference, `Err` describes the mismatch.
fn run_case(dir: &Path, case: &Json) -> Result<f64, String> {
    let op: &dyn Operator = match case["op"].as_str() {
        Some("gaussian") => &Gaussian,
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
    let out = testing::run(op, &[("image", TestInput::Image(input))], &params).map_err(|e| e.to_string())?;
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
    // Largest difference by output format.
    let mut worst = std::collections::BTreeMap::<String, f64>::new();
    for case in cases.iter().filter(|c| c["op"].as_str() == Some("gaussian")) {
        ran += 1;
        let format = case["params"]["output"].as_str().unwrap_or("same").to_string();
        match run_case(&dir, case) {
            Ok(d) => {
                let w = worst.entry(format).or_insert(0.0);
                *w = w.max(d);
            }
            Err(e) => failures.push(format!("{}: {e}", case["id"].as_str().unwrap_or("<no id>"))),
        }
    }
    assert!(ran > 0, "no gaussian cases in cases.json");
    assert!(
        failures.is_empty(),
        "{} of {ran} cases failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
    eprintln!("{ran} gaussian oracle cases passed (largest difference by output format: {worst:?})");
}
