//! Oracle tests: every `landmap` and `weighted_planner` case of
//! `shared/fixtures/cases.json` (computed independently with numpy and
//! scipy), run through the in-process harness. Land maps must match pixel
//! for pixel; planner runs must match point for point, with the same status,
//! the same step count and the same length and clearance statistics (floats
//! within 1e-9 relative).

use crate::landmap::Landmap;
use crate::weighted::WeightedPlanner;
use mmpipe_plugin_api::testing;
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
    load_png(
        &dir.join(
            case["inputs"][port]
                .as_str()
                .ok_or_else(|| format!("no input `{port}`"))?,
        ),
    )
}

fn run_landmap(dir: &Path, case: &Json) -> Result<(), String> {
    let map = input(dir, case, "map")?;
    let params = params(case)?;
    let params: Vec<(&str, Value)> = params.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    let out = testing::run(&Landmap, &[("map", map.into())], &params).map_err(|e| e.to_string())?;
    let actual = out
        .image("image")
        .as_gray8()
        .ok_or("output is not gray8")?
        .clone();
    let expected = load_png(&dir.join(case["expected"].as_str().ok_or("no expected file")?))?;
    if (actual.width(), actual.height()) != (expected.width(), expected.height()) {
        return Err("size differs".into());
    }
    let bad: Vec<usize> = (0..actual.pixels().len())
        .filter(|&i| actual.pixels()[i] != expected.pixels()[i])
        .collect();
    if let Some(&i) = bad.first() {
        let (x, y) = (i % actual.width(), i / actual.width());
        return Err(format!(
            "{} pixels differ, first at ({x}, {y}): got {}, expected {}",
            bad.len(),
            actual.pixels()[i],
            expected.pixels()[i]
        ));
    }
    Ok(())
}

fn close(a: f64, e: f64) -> bool {
    (a - e).abs() <= 1e-9 * e.abs().max(1.0)
}

fn run_planner(dir: &Path, case: &Json) -> Result<(), String> {
    let land = input(dir, case, "landmap")?;
    let params = params(case)?;
    let params: Vec<(&str, Value)> = params.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    let out =
        testing::run(&WeightedPlanner, &[("landmap", land.into())], &params).map_err(|e| e.to_string())?;
    let path = out.data("path");
    let status = path.get("status").and_then(Value::as_str).ok_or("no status")?;
    let expected_status = case["expected_status"].as_str().ok_or("no expected_status")?;
    let points: Vec<(i64, i64)> = path
        .get("points")
        .and_then(Value::as_list)
        .ok_or("no points")?
        .iter()
        .map(|p| {
            let l = p.as_list().unwrap();
            (l[0].as_i64().unwrap(), l[1].as_i64().unwrap())
        })
        .collect();
    let expected: Vec<(i64, i64)> = case["expected_path"]
        .as_array()
        .ok_or("no expected_path")?
        .iter()
        .map(|p| (p[0].as_i64().unwrap(), p[1].as_i64().unwrap()))
        .collect();
    if points != expected {
        let at = points
            .iter()
            .zip(&expected)
            .position(|(a, b)| a != b)
            .unwrap_or(points.len().min(expected.len()));
        return Err(format!(
            "paths differ at point {at} ({} vs {} points): got {:?}, expected {:?}",
            points.len(),
            expected.len(),
            points.get(at),
            expected.get(at)
        ));
    }
    if status != expected_status {
        return Err(format!("status {status}, expected {expected_status}"));
    }
    let m = &case["expected_metrics"];
    let steps = path.get("steps").and_then(Value::as_i64).ok_or("no steps")?;
    if Some(steps) != m["steps"].as_i64() {
        return Err(format!("steps {steps}, expected {}", m["steps"]));
    }
    for key in ["length", "min_clearance", "mean_clearance"] {
        let a = path
            .get(key)
            .and_then(Value::as_f64)
            .ok_or_else(|| format!("no {key}"))?;
        let e = m[key].as_f64().ok_or_else(|| format!("no expected {key}"))?;
        if !close(a, e) {
            return Err(format!("{key} {a}, expected {e}"));
        }
    }
    let reached = out.scalar("reached");
    if reached != if expected_status == "reached" { 1.0 } else { 0.0 } {
        return Err(format!("scalar `reached` is {reached}"));
    }
    Ok(())
}

#[test]
fn oracle_cases() {
    let dir = PathBuf::from(FIXTURES);
    let Ok(text) = std::fs::read_to_string(dir.join("cases.json")) else {
        eprintln!(
            "WARNING: oracle fixtures not found at {}; skipping the landmap and weighted_planner fixture tests",
            dir.display()
        );
        return;
    };
    let doc: Json = serde_json::from_str(&text).expect("cases.json is valid JSON");
    let cases = doc["cases"].as_array().expect("cases.json has a `cases` list");
    let (mut landmaps, mut planners) = (0, 0);
    let mut failures = Vec::new();
    for case in cases {
        let id = case["id"].as_str().unwrap_or("<no id>");
        let outcome = match case["op"].as_str() {
            Some("landmap") => {
                landmaps += 1;
                run_landmap(&dir, case)
            }
            Some("weighted_planner") => {
                planners += 1;
                run_planner(&dir, case)
            }
            _ => continue,
        };
        if let Err(e) = outcome {
            failures.push(format!("{id}: {e}"));
        }
    }
    assert!(
        landmaps > 0 && planners > 0,
        "no landmap or weighted_planner cases in cases.json"
    );
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        landmaps + planners,
        failures.join("\n")
    );
    eprintln!("oracle cases passed: landmap {landmaps}/{landmaps}, weighted_planner {planners}/{planners}");
}
