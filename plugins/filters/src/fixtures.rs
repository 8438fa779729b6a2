//! Oracle tests: every `gaussian` case of
//! `shared/fixtures/cases.json` (computed independently with scipy), run
//! through the in-process harness and compared with the case's rule.

use crate::Gaussian;
use mmpipe_oracle::{case_id, compare_images, load_expected, load_input, params, Fixtures, Grid};
use mmpipe_plugin_api::testing::{self, TestInput};
use mmpipe_plugin_api::Value;
use serde_json::Value as Json;

/// Runs one case; `Ok` is the largest difference, `Err` describes the mismatch.
fn run_case(fx: &Fixtures, case: &Json) -> Result<f64, String> {
    if case["op"].as_str() != Some("gaussian") {
        return Err(format!("unexpected op {:?}", case["op"]));
    }
    let input = load_input(&fx.input_path(case, "image")?)?;
    let params = params(case)?;
    let params: Vec<(&str, Value)> = params.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    let out =
        testing::run(&Gaussian, &[("image", TestInput::Image(input))], &params).map_err(|e| e.to_string())?;
    let expected = load_expected(&fx.expected_path(case)?)?;
    compare_images(&Grid::of(out.image("image")), &expected, case)
}

#[test]
fn oracle_cases() {
    let Some(fx) = Fixtures::open("filters::fixtures::oracle_cases") else {
        return;
    };
    let mut ran = 0;
    let mut failures = Vec::new();
    // Largest difference by output format.
    let mut worst = std::collections::BTreeMap::<String, f64>::new();
    for case in fx.cases().iter().filter(|c| c["op"].as_str() == Some("gaussian")) {
        ran += 1;
        let format = case["params"]["output"].as_str().unwrap_or("same").to_string();
        match run_case(&fx, case) {
            Ok(d) => {
                let w = worst.entry(format).or_insert(0.0);
                *w = w.max(d);
            }
            Err(e) => failures.push(format!("{}: {e}", case_id(case))),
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
