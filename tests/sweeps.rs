//! Parameter sweeps: upstream nodes run once, every trial is tabulated, the
//! best trial's outputs are the pipeline's outputs.

use crate::support::{mmpipe, plugin_dir_with, read_image, run, temp_dir};

const PIPELINE: &str = r#"
[pipeline]
output_dir = "out"

[nodes.scene]
op = "scene"
width = 40
height = 30

[nodes.smooth]
op = "gaussian"
inputs = { image = "scene.image" }
sigma = 1.0

[nodes.bright]
op = "brighten"
inputs = { image = "smooth" }

[nodes.stats]
op = "stats"
inputs = { image = "bright" }

[nodes.save]
op = "save"
inputs = { image = "bright" }
path = "best.png"

[sweep]
param = "bright.amount"
values = [10, 40, 20, 40]
metric = "stats.mean"
goal = "maximize"
table = "trials"
"#;

fn setup(name: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let plugins = plugin_dir_with(name, &["brighten", "values"]);
    let dir = temp_dir(&format!("{name}-run"));
    std::fs::create_dir_all(dir.join("out")).unwrap();
    (plugins, dir)
}

#[test]
fn a_sweep_keeps_the_best_trial_and_tabulates_all() {
    let (plugins, dir) = setup("sweep");
    std::fs::write(dir.join("p.toml"), PIPELINE).unwrap();
    let (code, out, err) = run(mmpipe()
        .arg("--plugin-dir")
        .arg(&plugins)
        .args(["run", "--profile"])
        .arg(dir.join("p.toml")));
    assert_eq!(code, 0, "{err}");
    // Ties go to the earlier value: the first 40 wins.
    let csv = std::fs::read_to_string(dir.join("out/trials.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows[0], "amount,stats.mean,best");
    assert!(rows[2].starts_with("40,") && rows[2].ends_with(",1"), "{csv}");
    assert!(rows[4].ends_with(",0"), "{csv}");
    assert!(out.contains("<- best"), "{out}");
    // Upstream nodes ran once, the swept ones once per trial, the writer once.
    let count = |node: &str| {
        err.lines()
            .filter(|l| l.split_whitespace().next() == Some(node))
            .count()
    };
    assert_eq!(
        (
            count("scene"),
            count("smooth"),
            count("bright"),
            count("stats"),
            count("save")
        ),
        (1, 1, 4, 4, 1),
        "{err}"
    );
    // The saved image is the best trial's: 40 brighter than the smoothed one.
    let best = read_image(&dir.join("out/best.png"));
    std::fs::write(
        dir.join("p.toml"),
        PIPELINE.replace("values = [10, 40, 20, 40]", "values = [0]"),
    )
    .unwrap();
    let (code, _, err) = run(mmpipe()
        .arg("--plugin-dir")
        .arg(&plugins)
        .arg("run")
        .arg(dir.join("p.toml")));
    assert_eq!(code, 0, "{err}");
    let base = read_image(&dir.join("out/best.png"));
    assert!(best
        .data
        .iter()
        .zip(&base.data)
        .all(|(b, a)| *b == (a + 40.0).min(255.0)));
}

#[test]
fn sweeps_are_validated() {
    let (plugins, dir) = setup("sweep-invalid");
    let cases = [
        ("values = [10, 40, 20, 40]", "values = []", "nothing to try"),
        (
            "param = \"bright.amount\"",
            "param = \"bright.amout\"",
            "has no parameter `amout` to sweep",
        ),
        (
            "metric = \"stats.mean\"",
            "metric = \"stats.summary\"",
            "is table, not a scalar",
        ),
        (
            "metric = \"stats.mean\"",
            "metric = \"nope.mean\"",
            "names node `nope`",
        ),
        ("values = [10, 40, 20, 40]", "values = [10, 400]", "out of range"),
        (
            "param = \"bright.amount\"",
            "param = \"scene.seed\"\nrange = { start = 1, stop = 3, step = 1 }",
            "not both",
        ),
    ];
    for (from, to, expected) in cases {
        std::fs::write(dir.join("p.toml"), PIPELINE.replace(from, to)).unwrap();
        let (code, _, err) = run(mmpipe()
            .arg("--plugin-dir")
            .arg(&plugins)
            .arg("validate")
            .arg(dir.join("p.toml")));
        assert_eq!(code, 2, "{to}: {err}");
        assert!(err.contains(expected), "{to}: expected `{expected}` in:\n{err}");
    }
    // A metric upstream of the swept node measures nothing.
    let text = PIPELINE
        .replace("param = \"bright.amount\"", "param = \"save.format\"")
        .replace("values = [10, 40, 20, 40]", "values = [\"png\"]");
    std::fs::write(dir.join("p.toml"), text).unwrap();
    let (code, _, err) = run(mmpipe()
        .arg("--plugin-dir")
        .arg(&plugins)
        .arg("validate")
        .arg(dir.join("p.toml")));
    assert_eq!(code, 2);
    assert!(err.contains("does not depend on the swept node"), "{err}");
}

#[test]
fn ranges_expand_inclusively() {
    let (plugins, dir) = setup("sweep-range");
    let text = PIPELINE.replace(
        "values = [10, 40, 20, 40]",
        "range = { start = 0, stop = 30, step = 10 }",
    );
    std::fs::write(dir.join("p.toml"), text).unwrap();
    let (code, _, err) = run(mmpipe()
        .arg("--plugin-dir")
        .arg(&plugins)
        .arg("run")
        .arg(dir.join("p.toml")));
    assert_eq!(code, 0, "{err}");
    let csv = std::fs::read_to_string(dir.join("out/trials.csv")).unwrap();
    let values: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(values, ["0", "10", "20", "30"]);
}

#[test]
fn the_trials_are_charted_beside_the_table() {
    let dir = temp_dir("sweep-charts");
    let (code, _, err) = run(mmpipe()
        .args(["run", "pipelines/mgt.toml", "--output-dir"])
        .arg(&dir));
    assert_eq!(code, 0, "{err}");
    assert!(dir.join("mgt-trials.csv").is_file());
    let svg = std::fs::read_to_string(dir.join("mgt-trials.svg")).unwrap();
    for label in [
        "symbols.threshold.fraction_of_max",
        "score.delta_p",
        "mgt:",
        "best: 0.2",
    ] {
        assert!(svg.contains(label), "`{label}` missing from the chart");
    }
    // One dot per trial (the mgt sweep has 18), in the trials' colour.
    assert_eq!(svg.matches("r=\"4\" opacity=\"1\" fill=\"#1F77B4\"").count(), 18);
    let png = crate::support::digest(&dir.join("mgt-trials.png"));
    assert!(png.contains(" 800x500 "), "{png}");
}

#[test]
fn keep_all_writes_every_trial_and_columns_extend_the_table() {
    let (plugins, dir) = setup("sweep-keep-all");
    let pipeline = PIPELINE
        .replace("path = \"best.png\"", "path = \"bright-{value}.png\"")
        .replace(
            "table = \"trials\"",
            "table = \"trials\"\nkeep = \"all\"\ncolumns = [\"stats.corners.status\", \"stats.mean\"]",
        )
        .replace("values = [10, 40, 20, 40]", "values = [10, 40, 20]");
    std::fs::write(dir.join("p.toml"), &pipeline).unwrap();
    let (code, out, err) = run(mmpipe()
        .arg("--plugin-dir")
        .arg(&plugins)
        .args(["run", "--profile"])
        .arg(dir.join("p.toml")));
    assert_eq!(code, 0, "{err}");
    // One picture per trial, each the smoothed scene brightened by its value.
    let base = {
        let (code, _, err) = run(mmpipe()
            .arg("--plugin-dir")
            .arg(&plugins)
            .args(["run", "--set", "sweep.values=[0]", "--output-dir"])
            .arg(dir.join("base"))
            .arg(dir.join("p.toml")));
        assert_eq!(code, 0, "{err}");
        read_image(&dir.join("base/bright-0.png"))
    };
    for amount in [10.0, 40.0, 20.0] {
        let img = read_image(&dir.join(format!("out/bright-{amount}.png")));
        assert!(img
            .data
            .iter()
            .zip(&base.data)
            .all(|(b, a)| *b == (a + amount).min(255.0)));
    }
    let count = |node: &str| {
        err.lines()
            .filter(|l| l.split_whitespace().next() == Some(node))
            .count()
    };
    assert_eq!(
        (count("smooth"), count("bright"), count("save")),
        (1, 3, 3),
        "{err}"
    );
    let csv = std::fs::read_to_string(dir.join("out/trials.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows[0], "amount,stats.mean,best,stats.corners.status,stats.mean");
    assert!(
        rows[1].starts_with("10,") && rows[1].contains(",0,reached,"),
        "{csv}"
    );
    assert!(
        rows[2].contains(",1,reached,"),
        "the brightest trial is best:\n{csv}"
    );
    assert!(out.contains("stats.corners.status"), "{out}");
    let md = std::fs::read_to_string(dir.join("out/trials.md")).unwrap();
    assert!(
        md.starts_with("| amount | stats.mean | stats.corners.status | stats.mean |\n|---|---|---|---|\n"),
        "{md}"
    );

    // Every trial writes, so a path without {value} would be overwritten.
    std::fs::write(
        dir.join("p.toml"),
        pipeline.replace("bright-{value}.png", "bright.png"),
    )
    .unwrap();
    let (code, _, err) = run(mmpipe()
        .arg("--plugin-dir")
        .arg(&plugins)
        .arg("validate")
        .arg(dir.join("p.toml")));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("with keep = \"all\" every trial writes, but `save.path`") && err.contains("p.toml:"),
        "{err}"
    );
    for (from, to, message) in [
        (
            "keep = \"all\"",
            "keep = \"every\"",
            "keep \"every\" is neither \"best\" nor \"all\"",
        ),
        (
            "\"stats.corners.status\"",
            "\"stats.corners\"",
            "column `stats.corners` reads a path output",
        ),
        (
            "\"stats.corners.status\"",
            "\"stats.nothing\"",
            "column `stats.nothing` names no output",
        ),
    ] {
        std::fs::write(dir.join("p.toml"), pipeline.replace(from, to)).unwrap();
        let (code, _, err) = run(mmpipe()
            .arg("--plugin-dir")
            .arg(&plugins)
            .arg("validate")
            .arg(dir.join("p.toml")));
        assert_eq!(code, 2, "{to}: {err}");
        assert!(err.contains(message), "{to}: {err}");
    }
}
