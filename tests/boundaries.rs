//! `mmpipe evaluate-boundaries`: the BSDS500 boundary benchmark (issue 19).

use crate::support::{mmpipe, run, shared, temp_dir};

/// Every number of a file of whitespace-separated numbers.
fn numbers(text: &str) -> Vec<f64> {
    text.split_whitespace()
        .map(|v| v.parse().expect("a number"))
        .collect()
}

/// The suite's own example (five images, 26 annotations, 5 thresholds):
/// every figure of its expected `eval_bdry.txt`, `eval_bdry_thr.txt` and
/// `eval_bdry_img.txt` within ±0.002 (the suite's matching is randomized,
/// so its own reruns differ in the last digits).
#[test]
fn issue_19_evaluate_boundaries_reproduces_the_suites_example() {
    let Some(shared) = shared("boundaries::issue_19_evaluate_boundaries_reproduces_the_suites_example")
    else {
        return;
    };
    let example = shared.join("data/segmentation/bsds_bench_example");
    let out = temp_dir("bsds-example");
    let (code, stdout, stderr) = run(mmpipe()
        .arg("evaluate-boundaries")
        .arg(&example)
        .args(["--thresholds", "5", "--output-dir"])
        .arg(&out));
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.starts_with("5 images, 5 thresholds"), "{stdout}");
    for file in ["eval_bdry.txt", "eval_bdry_thr.txt", "eval_bdry_img.txt"] {
        let want = numbers(&std::fs::read_to_string(example.join("expected").join(file)).unwrap());
        let got = numbers(&std::fs::read_to_string(out.join(file)).unwrap());
        assert_eq!(got.len(), want.len(), "{file}");
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!(
                (g - w).abs() <= 0.002,
                "{file}, figure {i}: {g} against the suite's {w}"
            );
        }
    }
    let svg = std::fs::read_to_string(out.join("pr.svg")).unwrap();
    assert!(svg.contains("ODS F=0.70"), "the chart names the ODS");
}

#[test]
fn evaluate_boundaries_names_what_is_missing() {
    let dir = temp_dir("bsds-bad");
    std::fs::write(dir.join("index.csv"), "id,image,boundary\nx,x.jpg,x_1.png\n").unwrap();
    let (code, _, stderr) = run(mmpipe().arg("evaluate-boundaries").arg(&dir));
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("--pb DIR"), "{stderr}");
    let (code, _, stderr) = run(mmpipe()
        .arg("evaluate-boundaries")
        .arg(&dir)
        .arg("--pb")
        .arg(&dir));
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("x.png does not exist"), "{stderr}");
}

/// `--pipeline`: the maps are made by running a pipeline on each
/// photograph; a float output is scored divided by its maximum.
#[test]
fn evaluate_boundaries_scores_a_pipelines_output() {
    let Some(shared) = shared("boundaries::evaluate_boundaries_scores_a_pipelines_output") else {
        return;
    };
    let example = shared.join("data/segmentation/bsds_bench_example");
    let out = temp_dir("bsds-pipeline");
    let pipeline = crate::support::repo().join("tests/pipelines/edge-strength.toml");
    let (code, stdout, stderr) = run(mmpipe()
        .arg("evaluate-boundaries")
        .arg(&example)
        .args(["--thresholds", "5", "--node", "gradient", "--json", "--pipeline"])
        .arg(&pipeline)
        .arg("--output-dir")
        .arg(&out));
    assert_eq!(code, 0, "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let ods = json["ods"]["f"].as_f64().unwrap();
    // A thresholded gradient finds most of these boundaries.
    assert!(ods > 0.5 && ods < 0.9, "{ods}");
    assert!(out.join("maps/2018.npy").is_file());
    let (code, _, stderr) = run(mmpipe()
        .arg("evaluate-boundaries")
        .arg(&example)
        .args(["--node", "nope", "--pipeline"])
        .arg(&pipeline));
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("no output `nope.image`"), "{stderr}");
}
