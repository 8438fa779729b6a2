//! Oracle tests: every `erode`, `dilate`, `gradient` and `laplacian` case of
//! `shared/fixtures/cases.json` (computed independently with numpy and
//! scipy), run through the in-process harness and compared with the case's
//! rule. Gradient and Laplacian cases run twice: from the image, and from
//! erosion and dilation computed by this plugin and passed on the shared
//! `dilation` / `erosion` ports, as the MGT flow does.

use crate::tests::AnyOp;
use crate::{Dilate, Erode, Gradient, Laplacian};
use mmpipe_oracle::{case_id, compare_images, load_expected, load_input, params, Fixtures, Grid};
use mmpipe_plugin_api::testing::TestInput;
use mmpipe_plugin_api::Value;
use serde_json::Value as Json;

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
fn run_case(fx: &Fixtures, case: &Json, route: Route) -> Result<f64, String> {
    let op: &dyn AnyOp = match case["op"].as_str() {
        Some("erode") => &Erode,
        Some("dilate") => &Dilate,
        Some("gradient") => &Gradient,
        Some("laplacian") => &Laplacian,
        other => return Err(format!("unexpected op {other:?}")),
    };
    let input = load_input(&fx.input_path(case, "image")?)?;
    let params = params(case)?;
    let params: Vec<(&str, Value)> = params.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    let mut inputs = vec![("image", TestInput::Image(input.clone()))];
    if route == Route::Shared {
        for (port, producer) in [("dilation", &Dilate as &dyn AnyOp), ("erosion", &Erode)] {
            let out = producer
                .call(&[("image", TestInput::Image(input.clone()))], &params)
                .map_err(|e| format!("{port}: {e}"))?;
            inputs.push((port, TestInput::Image(out.image("image").clone())));
        }
        if case["op"] == "gradient" {
            // The gradient needs no image when both are shared.
            inputs.remove(0);
        }
    }
    let out = op.call(&inputs, &params).map_err(|e| e.to_string())?;
    let expected = load_expected(&fx.expected_path(case)?)?;
    compare_images(&Grid::of(out.image("image")), &expected, case)
}

#[test]
fn oracle_cases() {
    let Some(fx) = Fixtures::open("morphology::fixtures::oracle_cases") else {
        return;
    };
    let mut ran = 0;
    let mut failures = Vec::new();
    let mut worst = 0.0f64;
    let mut per_op = [0usize; OPS.len()];
    for case in fx.cases() {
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
            match run_case(&fx, case, route) {
                Ok(d) => worst = worst.max(d),
                Err(e) => failures.push(format!("{} ({route:?}): {e}", case_id(case))),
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
