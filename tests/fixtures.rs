//! The oracle fixtures of `../shared/fixtures/cases.json`, reproduced
//! through `mmpipe apply` exactly as a user would run them.
//!
//! The cases were computed independently with numpy/scipy. Each case names
//! an operator, its inputs and parameters, the expected output and how close
//! the result must be (`exact`, or `abs` with a tolerance).

use crate::support::{mmpipe, read_image, run, shared, temp_dir};
use serde_json::Value as Json;

/// Operators whose image-output cases this suite checks.
const IMAGE_OPS: [&str; 3] = ["gaussian", "erode", "dilate"];

/// A JSON parameter value written as the TOML text `--param` takes.
fn toml_text(v: &Json) -> String {
    match v {
        Json::String(s) => s.clone(),
        Json::Object(map) => {
            let entries: Vec<String> = map
                .iter()
                .map(|(k, v)| format!("{k} = {}", toml_inline(v)))
                .collect();
            format!("{{ {} }}", entries.join(", "))
        }
        other => toml_inline(other),
    }
}

fn toml_inline(v: &Json) -> String {
    match v {
        Json::String(s) => format!("{s:?}"),
        Json::Array(items) => format!(
            "[{}]",
            items.iter().map(toml_inline).collect::<Vec<_>>().join(", ")
        ),
        Json::Object(_) => toml_text(v),
        other => other.to_string(),
    }
}

/// Runs one image case; returns a failure description, if any.
fn check_image_case(fixtures: &std::path::Path, case: &Json, out_dir: &std::path::Path) -> Option<String> {
    let id = case["id"].as_str().unwrap();
    let op = case["op"].as_str().unwrap();
    let expected_file = fixtures.join(case["expected"].as_str().unwrap());
    let ext = expected_file.extension().unwrap().to_string_lossy().into_owned();
    let out = out_dir.join(format!("{id}.{ext}"));
    let mut cmd = mmpipe();
    cmd.args(["apply", op]);
    for (port, file) in case["inputs"].as_object().unwrap() {
        cmd.arg("--in").arg(format!(
            "{port}={}",
            fixtures.join(file.as_str().unwrap()).display()
        ));
    }
    for (name, value) in case["params"].as_object().unwrap() {
        cmd.arg("--param").arg(format!("{name}={}", toml_text(value)));
    }
    cmd.arg("--out").arg(&out);
    let (code, _, err) = run(&mut cmd);
    if code != 0 {
        return Some(format!("{id}: mmpipe apply failed ({code}):\n{err}"));
    }
    let actual = read_image(&out);
    let expected = read_image(&expected_file);
    if (actual.width, actual.height) != (expected.width, expected.height) {
        return Some(format!(
            "{id}: size {}x{} != expected {}x{}",
            actual.width, actual.height, expected.width, expected.height
        ));
    }
    let tolerance = match case["compare"].as_str().unwrap() {
        "exact" => 0.0,
        "abs" => case["tolerance"].as_f64().unwrap(),
        other => return Some(format!("{id}: unknown comparison {other}")),
    };
    let (worst, at) = actual
        .data
        .iter()
        .zip(&expected.data)
        .map(|(a, e)| (a - e).abs())
        .enumerate()
        .fold(
            (0.0f64, 0usize),
            |(w, at), (i, d)| if d > w { (d, i) } else { (w, at) },
        );
    (worst > tolerance).then(|| {
        format!(
            "{id}: max |actual - expected| = {worst} > {tolerance} at (x={}, y={})",
            at % actual.width,
            at / actual.width
        )
    })
}

#[test]
fn oracle_cases_for_gaussian_erode_dilate_pass_through_apply() {
    let Some(shared) = shared("oracle_cases_for_gaussian_erode_dilate_pass_through_apply") else {
        return;
    };
    let fixtures = shared.join("fixtures");
    let cases: Json =
        serde_json::from_str(&std::fs::read_to_string(fixtures.join("cases.json")).unwrap()).unwrap();
    let out_dir = temp_dir("fixtures");
    let mut checked = 0;
    let mut failures = Vec::new();
    for case in cases["cases"].as_array().unwrap() {
        if !IMAGE_OPS.contains(&case["op"].as_str().unwrap()) {
            continue;
        }
        checked += 1;
        failures.extend(check_image_case(&fixtures, case, &out_dir));
    }
    assert!(
        checked >= 54,
        "expected every gaussian/erode/dilate case, found {checked}"
    );
    assert!(
        failures.is_empty(),
        "{} of {checked} cases failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
    eprintln!("{checked} oracle cases passed");
}
