//! The oracle fixtures of `../shared/fixtures/cases.json`, reproduced
//! through `mmpipe apply` exactly as a user would run them.
//!
//! The cases were computed independently with numpy/scipy. Each case names
//! an operator, its inputs and parameters, the expected output and how close
//! the result must be (`exact`, or `abs` with a tolerance).

use crate::support::{mmpipe, read_image, run, shared, temp_dir};
use serde_json::Value as Json;

/// Operators whose image-output cases this suite checks.
const IMAGE_OPS: [&str; 6] = [
    "gaussian",
    "erode",
    "dilate",
    "gradient",
    "laplacian",
    "distance_transform",
];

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
fn oracle_image_cases_pass_through_apply() {
    let Some(shared) = shared("oracle_image_cases_pass_through_apply") else {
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

/// `mgt_sweep` cases are the whole MGT flow (Table 4): `pipelines/mgt.toml`
/// run on the case's image and ideal, with the case's rule; its trials table
/// and chosen fraction must match.
#[test]
fn oracle_mgt_sweeps_through_the_shipped_pipeline() {
    let Some(shared) = shared("oracle_mgt_sweeps_through_the_shipped_pipeline") else {
        return;
    };
    let fixtures = shared.join("fixtures");
    let cases: Json =
        serde_json::from_str(&std::fs::read_to_string(fixtures.join("cases.json")).unwrap()).unwrap();
    let mut failures = Vec::new();
    let mut checked = 0;
    for case in cases["cases"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["op"] == "mgt_sweep")
    {
        let id = case["id"].as_str().unwrap();
        let p = &case["params"];
        let dir = temp_dir(&format!("mgt-{id}"));
        let fractions: Vec<String> = p["fractions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f.to_string())
            .collect();
        // The edge rule compares with the ideal's boundary (the case gives it
        // as the ideal; the boundary of a boundary is itself), region rules
        // with the filled ideal.
        let pipeline = if p["rule"] == "edges" {
            "pipelines/mgt.toml"
        } else {
            "pipelines/mgt-regions.toml"
        };
        let mut cmd = mmpipe();
        cmd.args(["run", pipeline, "--output-dir"]).arg(&dir);
        cmd.arg("--set")
            .arg(format!("sweep.values=[{}]", fractions.join(", ")));
        for (input, file) in case["inputs"].as_object().unwrap() {
            cmd.arg("--input").arg(format!(
                "{input}={}",
                fixtures.join(file.as_str().unwrap()).display()
            ));
        }
        cmd.arg("--set")
            .arg(format!("binary.rule={}", p["rule"].as_str().unwrap()));
        cmd.arg("--set")
            .arg(format!("smooth.sigma={}", p["gaussian_sigma"]));
        cmd.arg("--set").arg(format!("smooth.truncate={}", p["truncate"]));
        cmd.arg("--set")
            .arg(format!("dilation.se={}", p["se"].as_str().unwrap()));
        cmd.arg("--set")
            .arg(format!("erosion.se={}", p["se"].as_str().unwrap()));
        cmd.arg("--set").arg(format!("score.p={}", p["p"]));
        cmd.arg("--set").arg(format!("score.c={}", p["c"]));
        let (code, _, err) = run(&mut cmd);
        if code != 0 {
            failures.push(format!("{id}: run failed:\n{err}"));
            continue;
        }
        let csv = std::fs::read_to_string(dir.join("mgt-trials.csv")).unwrap();
        let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
        let values: Vec<String> = rows.iter().map(|r| r[0].to_string()).collect();
        assert_eq!(values.len(), fractions.len(), "{id}: {csv}");
        let tolerance = case["tolerance"].as_f64().unwrap();
        for (row, expected) in rows.iter().zip(case["expected_table"].as_array().unwrap()) {
            let actual: f64 = row[1].parse().unwrap();
            let want = expected["delta_p"].as_f64().unwrap();
            if (actual - want).abs() > tolerance * want.abs().max(1.0) {
                failures.push(format!("{id}: fraction {}: delta_p {actual} vs {want}", row[0]));
            }
        }
        let best: f64 = rows
            .iter()
            .find(|r| r[2] == "1")
            .map(|r| r[0].parse().unwrap())
            .unwrap();
        if best != case["expected_best"].as_f64().unwrap() {
            failures.push(format!("{id}: chose {best}, expected {}", case["expected_best"]));
        }
        checked += 1;
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert_eq!(checked, 24);
}

/// Scalar cases (`delta_p`): `mmpipe apply --json` prints the value.
#[test]
fn oracle_scalar_cases_pass_through_apply() {
    let Some(shared) = shared("oracle_scalar_cases_pass_through_apply") else {
        return;
    };
    let fixtures = shared.join("fixtures");
    let cases: Json =
        serde_json::from_str(&std::fs::read_to_string(fixtures.join("cases.json")).unwrap()).unwrap();
    let mut failures = Vec::new();
    let mut checked = 0;
    for case in cases["cases"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["op"] == "delta_p")
    {
        let id = case["id"].as_str().unwrap();
        let mut cmd = mmpipe();
        cmd.args(["apply", "delta_p", "--json"]);
        for (port, file) in case["inputs"].as_object().unwrap() {
            cmd.arg("--in").arg(format!(
                "{port}={}",
                fixtures.join(file.as_str().unwrap()).display()
            ));
        }
        for (name, value) in case["params"].as_object().unwrap() {
            cmd.arg("--param").arg(format!("{name}={}", toml_text(value)));
        }
        let (code, out, err) = run(&mut cmd);
        if code != 0 {
            failures.push(format!("{id}: {err}"));
            continue;
        }
        let json: Json = serde_json::from_str(out.trim()).unwrap();
        let actual = json["delta_p"].as_f64().unwrap();
        let want = case["expected_value"].as_f64().unwrap();
        let tolerance = case["tolerance"].as_f64().unwrap();
        if (actual - want).abs() > tolerance * want.abs().max(1.0) {
            failures.push(format!("{id}: {actual} vs {want}"));
        }
        checked += 1;
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert_eq!(checked, 72);
}
