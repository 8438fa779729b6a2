//! Oracle tests: every `landmap` and `weighted_planner` case of
//! `shared/fixtures/cases.json` (computed independently with numpy and
//! scipy), run through the in-process harness. Land maps must match pixel
//! for pixel; planner runs must match point for point, with the same status,
//! the same step count and the same length and clearance statistics (floats
//! within 1e-9 relative).

use crate::landmap::Landmap;
use crate::weighted::WeightedPlanner;
use mmpipe_oracle::{case_id, compare_images, load_png, params, Fixtures, Grid};
use mmpipe_plugin_api::testing;
use mmpipe_plugin_api::Value;
use serde_json::Value as Json;

/// Runs one `landmap` case (its rule is `exact`: pixel for pixel).
fn run_landmap(fx: &Fixtures, case: &Json) -> Result<(), String> {
    let map = load_png(&fx.input_path(case, "map")?)?;
    let params = params(case)?;
    let params: Vec<(&str, Value)> = params.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    let out = testing::run(&Landmap, &[("map", map.into())], &params).map_err(|e| e.to_string())?;
    let actual = out.image("image");
    if actual.as_gray8().is_none() {
        return Err("output is not gray8".into());
    }
    let expected = Grid::of(&load_png(&fx.expected_path(case)?)?.into());
    compare_images(&Grid::of(actual), &expected, case).map(|_| ())
}

fn close(a: f64, e: f64) -> bool {
    (a - e).abs() <= 1e-9 * e.abs().max(1.0)
}

fn run_planner(fx: &Fixtures, case: &Json) -> Result<(), String> {
    let land = load_png(&fx.input_path(case, "landmap")?)?;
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
    let Some(fx) = Fixtures::open("planning::fixtures::oracle_cases") else {
        return;
    };
    let (mut landmaps, mut planners) = (0, 0);
    let mut failures = Vec::new();
    for case in fx.cases() {
        let id = case_id(case);
        let outcome = match case["op"].as_str() {
            Some("landmap") => {
                landmaps += 1;
                run_landmap(&fx, case)
            }
            Some("weighted_planner") => {
                planners += 1;
                run_planner(&fx, case)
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
