//! Oracle tests: every `distance_transform` and `delta_p` case of
//! `shared/fixtures/cases.json` (computed independently with scipy), run
//! through the in-process harness and compared with the case's rule.

use crate::{DeltaP, DistanceTransform};
use mmpipe_plugin_api::testing::{self, TestInput};
use mmpipe_plugin_api::{Image, Value};
use serde_json::Value as Json;
use std::path::{Path, PathBuf};

const FIXTURES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/fixtures");

fn load_png(path: &Path) -> Result<Image<u8>, String> {
    let img = image::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let g = img.to_luma8();
    let (w, h) = g.dimensions();
    Ok(Image::from_vec(w as usize, h as usize, g.into_raw()))
}

/// A minimal reader for the fixtures' `.npy` files (2-D, C order, `<f4` or
/// `<f8`): width, height and the values as f64.
fn load_npy(path: &Path) -> Result<(usize, usize, Vec<f64>), String> {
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
    Ok((width, height, data))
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

fn params(case: &Json) -> Result<Vec<(String, Value)>, String> {
    Ok(case["params"]
        .as_object()
        .ok_or("no params")?
        .iter()
        .map(|(k, v)| (k.clone(), json_to_value(v)))
        .collect())
}

fn input(dir: &Path, case: &Json, port: &str) -> Result<Image<u8>, String> {
    let file = case["inputs"][port]
        .as_str()
        .ok_or_else(|| format!("no input `{port}`"))?;
    load_png(&dir.join(file))
}

/// Runs one `distance_transform` case; `Ok` is the largest difference.
fn run_distance_case(dir: &Path, case: &Json) -> Result<f64, String> {
    let img = input(dir, case, "image")?;
    let params = params(case)?;
    let params: Vec<(&str, Value)> = params.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    let out = testing::run(&DistanceTransform, &[("image", TestInput::from(img))], &params)
        .map_err(|e| e.to_string())?;
    let actual = out
        .image("image")
        .as_grayf32()
        .ok_or("output is not grayf32")?
        .clone();
    let (ew, eh, expected) = load_npy(&dir.join(case["expected"].as_str().ok_or("no expected file")?))?;
    if (actual.width(), actual.height()) != (ew, eh) {
        return Err(format!(
            "size {}x{} != expected {ew}x{eh}",
            actual.width(),
            actual.height()
        ));
    }
    let tolerance = match case["compare"].as_str() {
        Some("abs") => case["tolerance"].as_f64().ok_or("abs without tolerance")?,
        Some("exact") => 0.0,
        other => return Err(format!("unsupported compare rule {other:?}")),
    };
    let (mut worst, mut at) = (0.0f64, 0);
    for (i, (&a, &e)) in actual.pixels().iter().zip(&expected).enumerate() {
        let d = (f64::from(a) - e).abs();
        if d > worst || d.is_nan() {
            worst = if d.is_nan() { f64::INFINITY } else { d };
            at = i;
        }
    }
    if worst > tolerance {
        return Err(format!(
            "max |diff| {worst} > {tolerance} at ({}, {}): got {}, expected {}",
            at % ew,
            at / ew,
            actual.pixels()[at],
            expected[at]
        ));
    }
    Ok(worst)
}

/// Runs one `delta_p` case; `Ok` is the relative difference.
fn run_delta_p_case(dir: &Path, case: &Json) -> Result<f64, String> {
    let ideal = input(dir, case, "ideal")?;
    let estimate = input(dir, case, "estimate")?;
    let params = params(case)?;
    let params: Vec<(&str, Value)> = params.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    let out = testing::run(
        &DeltaP,
        &[
            ("ideal", TestInput::from(ideal)),
            ("estimate", TestInput::from(estimate)),
        ],
        &params,
    )
    .map_err(|e| e.to_string())?;
    let actual = out.scalar("delta_p");
    let expected = case["expected_value"].as_f64().ok_or("no expected_value")?;
    let tolerance = case["tolerance"].as_f64().ok_or("no tolerance")?;
    let scale = expected.abs().max(1.0);
    let diff = (actual - expected).abs();
    match case["compare"].as_str() {
        Some("rel") => {}
        other => return Err(format!("unsupported compare rule {other:?}")),
    }
    if diff.is_nan() || diff > tolerance * scale {
        return Err(format!("got {actual}, expected {expected} (|diff| {diff})"));
    }
    Ok(diff / scale)
}

#[test]
fn oracle_cases() {
    let dir = PathBuf::from(FIXTURES);
    let Ok(text) = std::fs::read_to_string(dir.join("cases.json")) else {
        eprintln!(
            "WARNING: oracle fixtures not found at {}; skipping the distance_transform / delta_p \
             fixture tests",
            dir.display()
        );
        return;
    };
    let doc: Json = serde_json::from_str(&text).expect("cases.json is valid JSON");
    let cases = doc["cases"].as_array().expect("cases.json has a `cases` list");
    let mut failures = Vec::new();
    let (mut ran_dt, mut ran_dp) = (0, 0);
    let (mut worst_dt, mut worst_dp) = (0.0f64, 0.0f64);
    for case in cases {
        let id = case["id"].as_str().unwrap_or("<no id>");
        let outcome = match case["op"].as_str() {
            Some("distance_transform") => {
                ran_dt += 1;
                run_distance_case(&dir, case).map(|d| worst_dt = worst_dt.max(d))
            }
            Some("delta_p") => {
                ran_dp += 1;
                run_delta_p_case(&dir, case).map(|d| worst_dp = worst_dp.max(d))
            }
            _ => continue,
        };
        if let Err(e) = outcome {
            failures.push(format!("{id}: {e}"));
        }
    }
    assert!(
        ran_dt > 0 && ran_dp > 0,
        "no distance_transform / delta_p cases in cases.json"
    );
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        ran_dt + ran_dp,
        failures.join("\n")
    );
    eprintln!(
        "{ran_dt} distance_transform cases passed (largest |diff| {worst_dt:e}), \
         {ran_dp} delta_p cases passed (largest relative diff {worst_dp:e})"
    );
}
