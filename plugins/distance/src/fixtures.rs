//! Oracle tests: every `distance_transform` and `delta_p` case of
//! `shared/fixtures/cases.json` (computed independently with scipy), run
//! through the in-process harness and compared with the case's rule.

use crate::{DeltaP, DistanceTransform};
use mmpipe_oracle::{case_id, compare_images, load_npy, load_png, params, Fixtures, Grid};
use mmpipe_plugin_api::testing::{self, TestInput};
use mmpipe_plugin_api::Value;
use serde_json::Value as Json;

/// Runs one `distance_transform` case; `Ok` is the largest difference.
fn run_distance_case(fx: &Fixtures, case: &Json) -> Result<f64, String> {
    let img = load_png(&fx.input_path(case, "image")?)?;
    let params = params(case)?;
    let params: Vec<(&str, Value)> = params.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    let out = testing::run(&DistanceTransform, &[("image", TestInput::from(img))], &params)
        .map_err(|e| e.to_string())?;
    let actual = out.image("image");
    if actual.as_grayf32().is_none() {
        return Err("output is not grayf32".into());
    }
    let expected = load_npy(&fx.expected_path(case)?)?;
    compare_images(&Grid::of(actual), &expected, case)
}

/// Runs one `delta_p` case; `Ok` is the relative difference.
fn run_delta_p_case(fx: &Fixtures, case: &Json) -> Result<f64, String> {
    let ideal = load_png(&fx.input_path(case, "ideal")?)?;
    let estimate = load_png(&fx.input_path(case, "estimate")?)?;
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
    let Some(fx) = Fixtures::open("distance::fixtures::oracle_cases") else {
        return;
    };
    let mut failures = Vec::new();
    let (mut ran_dt, mut ran_dp) = (0, 0);
    let (mut worst_dt, mut worst_dp) = (0.0f64, 0.0f64);
    for case in fx.cases() {
        let id = case_id(case);
        let outcome = match case["op"].as_str() {
            Some("distance_transform") => {
                ran_dt += 1;
                run_distance_case(&fx, case).map(|d| worst_dt = worst_dt.max(d))
            }
            Some("delta_p") => {
                ran_dp += 1;
                run_delta_p_case(&fx, case).map(|d| worst_dp = worst_dp.max(d))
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
