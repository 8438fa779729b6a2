//! Issue 16: what a new user hit on a fresh clone, one test per item, each
//! failing on the behaviour the issue reports.

use crate::support::{mmpipe, read_image, repo, run, temp_dir, Pixels};
use std::path::Path;

/// The range of the demo before the issue: its best was its lowest value.
const OLD_RANGE: &str = "sweep.range={ start = 0.4, stop = 0.95, step = 0.05 }";

fn run_mgt(dir: &Path, extra: &[&str]) -> String {
    let (code, _, err) = run(mmpipe()
        .args(["run", "pipelines/mgt.toml", "--output-dir"])
        .arg(dir)
        .args(extra));
    assert_eq!(code, 0, "{err}");
    err
}

#[test]
fn issue_16_a_sweep_whose_best_is_an_end_of_its_range_says_which_way_to_widen() {
    let dir = temp_dir("edge-old-range");
    let err = run_mgt(&dir, &["--set", OLD_RANGE]);
    let line = "fraction_of_max = 0.4 is the lowest value tried: the best may lie below it; \
                widen the range to 0.35 or further";
    assert!(err.contains(&format!("warning: {line}")), "{err}");
    let md = std::fs::read_to_string(dir.join("mgt-trials.md")).unwrap();
    assert!(md.contains(&format!("**Edge of the range:** {line}")), "{md}");
    let svg = std::fs::read_to_string(dir.join("mgt-trials.svg")).unwrap();
    assert!(svg.contains("lowest value tried: widen below 0.4"), "{svg}");

    // The shipped range holds its best inside: no warning anywhere.
    let dir = temp_dir("edge-shipped-range");
    let err = run_mgt(&dir, &[]);
    assert!(!err.contains("value tried"), "{err}");
    let md = std::fs::read_to_string(dir.join("mgt-trials.md")).unwrap();
    assert!(md.contains("Chosen: fraction_of_max = 0.2"), "{md}");
    assert!(!md.contains("Edge of the range"), "{md}");
}

/// Pixels of `mask` that are set, grouped into 4-connected objects.
fn objects(mask: &Pixels) -> Vec<Vec<(usize, usize)>> {
    let (w, h) = (mask.width, mask.height);
    let set = |x: usize, y: usize| mask.data[y * w + x] > 0.0;
    let mut label = vec![usize::MAX; w * h];
    let mut found = Vec::new();
    for start in 0..w * h {
        if label[start] != usize::MAX || !set(start % w, start / w) {
            continue;
        }
        let id = found.len();
        let mut pixels = Vec::new();
        let mut stack = vec![start];
        label[start] = id;
        while let Some(i) = stack.pop() {
            let (x, y) = (i % w, i / w);
            pixels.push((x, y));
            let mut visit = |nx: usize, ny: usize| {
                let j = ny * w + nx;
                if label[j] == usize::MAX && set(nx, ny) {
                    label[j] = id;
                    stack.push(j);
                }
            };
            if x > 0 {
                visit(x - 1, y);
            }
            if x + 1 < w {
                visit(x + 1, y);
            }
            if y > 0 {
                visit(x, y - 1);
            }
            if y + 1 < h {
                visit(x, y + 1);
            }
        }
        found.push(pixels);
    }
    found
}

/// For each object of `ideal`, the fraction of its outline (object pixels
/// with a 4-neighbour outside it) that has an edge pixel of `edges` within
/// 2 pixels (chessboard distance).
fn outline_recall(ideal: &Pixels, edges: &Pixels) -> Vec<f64> {
    let (w, h) = (ideal.width, ideal.height);
    let inside = |x: isize, y: isize| {
        x >= 0
            && y >= 0
            && (x as usize) < w
            && (y as usize) < h
            && ideal.data[y as usize * w + x as usize] > 0.0
    };
    let edge = |x: isize, y: isize| {
        x >= 0
            && y >= 0
            && (x as usize) < w
            && (y as usize) < h
            && edges.data[y as usize * w + x as usize] > 0.0
    };
    objects(ideal)
        .iter()
        .map(|pixels| {
            let outline: Vec<(isize, isize)> = pixels
                .iter()
                .map(|&(x, y)| (x as isize, y as isize))
                .filter(|&(x, y)| {
                    !inside(x - 1, y) || !inside(x + 1, y) || !inside(x, y - 1) || !inside(x, y + 1)
                })
                .collect();
            let near = outline
                .iter()
                .filter(|&&(x, y)| (-2..=2).any(|dy| (-2..=2).any(|dx| edge(x + dx, y + dy))))
                .count();
            near as f64 / outline.len() as f64
        })
        .collect()
}

fn recall_of(dir: &Path, ideal: &Pixels) -> Vec<f64> {
    let edges = read_image(&dir.join("segmentation.png"));
    assert_eq!((edges.width, edges.height), (ideal.width, ideal.height));
    outline_recall(ideal, &edges)
}

#[test]
fn issue_16_the_demo_finds_the_outline_of_every_object_of_its_scene() {
    let dir = temp_dir("demo-outlines");
    // The scene's exact object mask, drawn with the parameters mgt.toml uses.
    let ideal_file = dir.join("ideal.png");
    let (code, _, err) = run(mmpipe()
        .args(["apply", "scene", "--param", "width=512", "--param", "height=512"])
        .args(["--param", "seed=1", "--out"])
        .arg(format!("ideal={}", ideal_file.display())));
    assert_eq!(code, 0, "{err}");
    let ideal = read_image(&ideal_file);
    let shipped = dir.join("shipped");
    run_mgt(&shipped, &[]);
    let recall = recall_of(&shipped, &ideal);
    assert!(recall.len() >= 4, "the scene has {} objects", recall.len());
    for (i, r) in recall.iter().enumerate() {
        assert!(
            *r >= 0.9,
            "object {i}: {:.0}% of its outline found ({recall:?})",
            r * 100.0
        );
    }
    // The test can fail: the old range's choice misses outlines.
    let old = dir.join("old");
    run_mgt(&old, &["--set", OLD_RANGE]);
    let recall = recall_of(&old, &ideal);
    assert!(recall.iter().any(|r| *r < 0.9), "{recall:?}");

    // The README shows what the demo writes today.
    for (picture, output) in [
        ("mgt-segmentation.png", "segmentation.png"),
        ("mgt-trials.png", "mgt-trials.png"),
    ] {
        let shown = read_image(&repo().join("docs/images").join(picture));
        let written = read_image(&shipped.join(output));
        assert!(
            shown == written,
            "docs/images/{picture} is not the demo's {output}: redraw it"
        );
    }
}

#[test]
fn issue_16_frames_skip_the_default_inputs_generator_and_its_ground_truth() {
    let dir = temp_dir("frames-no-room");
    let frames = dir.join("frames");
    std::fs::create_dir(&frames).unwrap();
    for seed in [3, 4] {
        let (code, _, err) = run(mmpipe()
            .args(["apply", "room", "--param"])
            .arg(format!("seed={seed}"))
            .arg("--out")
            .arg(format!("image={}", frames.join(format!("f{seed}.png")).display())));
        assert_eq!(code, 0, "{err}");
    }
    let out = dir.join("out");
    let (code, stdout, err) = run(mmpipe()
        .args(["run", "pipelines/landmap.toml", "--profile", "-v", "--frames"])
        .arg(&frames)
        .arg("--output")
        .arg(&out));
    assert_eq!(code, 0, "{err}");
    let printed = format!("{stdout}{err}");
    let profile: Vec<&str> = printed
        .lines()
        .skip_while(|l| !l.starts_with("profile over"))
        .collect();
    assert!(!profile.is_empty(), "{printed}");
    for node in ["room ", "save_truth ", "view ", "save_view "] {
        assert!(
            !profile.iter().any(|l| l.starts_with(node)),
            "{node} ran:\n{printed}"
        );
    }
    assert!(
        err.contains("note: left out `room`, `save_truth`: they describe only the generated input"),
        "{err}"
    );
    assert!(err.contains("note: left out `view`, `save_view`"), "{err}");
    for frame in ["00001-f3", "00002-f4"] {
        let folder = out.join(frame);
        assert!(folder.join("landmap.png").is_file(), "{}", folder.display());
        assert!(!folder.join("ground-truth.png").exists());
        assert!(!folder.join("landmap-3d.png").exists());
    }
    // Asked for, the 3-D view is drawn per frame.
    let all = dir.join("all");
    let (code, _, err) = run(mmpipe()
        .args(["run", "pipelines/landmap.toml", "--frames-all", "--frames"])
        .arg(&frames)
        .arg("--output")
        .arg(&all));
    assert_eq!(code, 0, "{err}");
    assert!(all.join("00001-f3/landmap-3d.png").is_file());
    assert!(!all.join("00001-f3/ground-truth.png").exists());
}

#[test]
fn issue_16_a_missing_file_hint_names_the_folder_it_was_resolved_against() {
    // Wrapped help lines break inside paths: compare without whitespace.
    let squeezed = |s: &str| s.split_whitespace().collect::<String>();
    let elsewhere = temp_dir("hint-elsewhere");
    let pipeline = repo().join("pipelines/mgt.toml");
    let (code, _, err) = run(mmpipe()
        .current_dir(&elsewhere)
        .arg("run")
        .arg(&pipeline)
        .args(["--input", "image=nothere.png"]));
    assert_eq!(code, 2, "{err}");
    let expected = format!("resolved against the current folder, {}", elsewhere.display());
    assert!(squeezed(&err).contains(&squeezed(&expected)), "{err}");
    assert!(!err.contains("pipeline file's folder"), "{err}");
    // A path written in a pipeline file is resolved against that file's
    // folder, whatever the current one.
    let sub = elsewhere.join("sub");
    std::fs::create_dir(&sub).unwrap();
    std::fs::write(
        sub.join("p.toml"),
        "[nodes.input]\nop = \"load\"\npath = \"nothere.png\"\n",
    )
    .unwrap();
    let (code, _, err) = run(mmpipe().current_dir(&elsewhere).args(["validate", "sub/p.toml"]));
    assert_eq!(code, 2, "{err}");
    let expected = format!("resolved against its folder, {}", sub.display());
    assert!(squeezed(&err).contains(&squeezed(&expected)), "{err}");
}

#[test]
fn issue_16_output_on_a_single_run_suggests_output_dir() {
    let dir = temp_dir("output-single");
    let (code, _, err) = run(mmpipe().args(["run", "pipelines/mgt.toml", "--output"]).arg(&dir));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("use --output-dir DIR"), "{err}");
}

#[test]
fn issue_16_plugins_not_found_are_said_once_with_where_to_put_them() {
    // An unknown operator names the flags that add plugin folders.
    let (code, _, err) = run(mmpipe().args(["apply", "nosuchop"]));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("plugins were searched in:"), "{err}");
    assert!(err.contains("--plugin-dir or MMPIPE_PLUGIN_PATH"), "{err}");

    // A binary copied away from its plugins.
    let lonely = temp_dir("lonely-binary");
    let exe = lonely.join("mmpipe");
    std::fs::copy(env!("CARGO_BIN_EXE_mmpipe"), &exe).unwrap();
    let (code, _, err) = run(std::process::Command::new(&exe)
        .current_dir(repo())
        .env("NO_COLOR", "1")
        .env_remove("MMPIPE_PLUGIN_PATH")
        .args(["run", "pipelines/mgt.toml"]));
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.matches("no plugins were found").count(), 1, "{err}");
    assert!(err.contains("(1 error)"), "{err}");
    let (code, _, err) = run(std::process::Command::new(&exe)
        .env_remove("MMPIPE_PLUGIN_PATH")
        .arg("plugins"));
    assert_ne!(code, 0, "{err}");
    assert!(err.contains("no plugins found"), "{err}");
}

#[test]
fn issue_16_a_wrong_port_name_is_a_port_error_not_a_file_name() {
    for (written, expected) in [
        (
            "mask=m.npy",
            "`distance_transform` has no input port `mask`; its ports: image",
        ),
        ("imag=m.npy", "(did you mean `image`?)"),
    ] {
        let (code, _, err) = run(mmpipe().args(["apply", "distance_transform", "--in", written]));
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(expected), "{err}");
        assert!(!err.contains("does not exist"), "{err}");
        assert!(!err.contains("not connected"), "{err}");
    }
}

#[test]
fn issue_16_small_things_an_integer_one_map_and_errors_in_source_order() {
    let dir = temp_dir("small-things");
    // Two errors, the later one in the file first among the nodes.
    std::fs::write(
        dir.join("p.toml"),
        "[nodes.b]\nop = \"gaussian\"\ninputs = { image = \"a\" }\nsigma = \"wide\"\n\n\
         [nodes.a]\nop = \"room\"\nwidth = 1.5\n",
    )
    .unwrap();
    let (code, _, err) = run(mmpipe().arg("validate").arg(dir.join("p.toml")));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("found a string"), "{err}");
    assert!(
        err.contains("found a float") || err.contains("an integer"),
        "{err}"
    );
    let sigma = err.find("sigma").expect("the sigma error");
    let width = err.find("width").expect("the width error");
    assert!(sigma < width, "errors out of source order:\n{err}");
    let (_, _, err) = run(mmpipe()
        .arg("validate")
        .arg(dir.join("p.toml"))
        .args(["--set", "a.seed=1.5"]));
    assert!(err.contains("found a float"), "{err}");
    assert!(!err.contains("a int"), "{err}");
}

#[test]
fn issue_16_a_sweep_without_a_save_node_writes_its_table_into_a_new_folder() {
    let dir = temp_dir("sweep-no-save");
    std::fs::write(
        dir.join("p.toml"),
        "[nodes.room]\nop = \"room\"\nwidth = 32\nheight = 24\n\n\
         [nodes.count]\nop = \"threshold\"\ninputs = { image = \"room.image\" }\n\n\
         [sweep]\nparam = \"room.seed\"\nvalues = [1, 2]\nmetric = \"count.threshold\"\n",
    )
    .unwrap();
    let out = dir.join("deep/er");
    let (code, _, err) = run(mmpipe()
        .arg("run")
        .arg(dir.join("p.toml"))
        .arg("--output-dir")
        .arg(&out));
    assert_eq!(code, 0, "{err}");
    assert!(out.join("sweep.csv").is_file(), "{err}");
    // A file where the folder should be: the message names the file that
    // could not be written, not a folder `sweep.csv`.
    let blocked = dir.join("blocked");
    std::fs::write(&blocked, "a file").unwrap();
    let (code, _, err) = run(mmpipe()
        .arg("run")
        .arg(dir.join("p.toml"))
        .arg("--output-dir")
        .arg(&blocked));
    assert_ne!(code, 0, "{err}");
    assert!(
        err.contains(&format!("cannot create output folder {}:", blocked.display())),
        "{err}"
    );
}

#[test]
fn issue_16_counted_nouns_are_singular_for_one() {
    assert_eq!(mmpipe_host::diagnostic::counted(1, "map"), "1 map");
    assert_eq!(mmpipe_host::diagnostic::counted(3, "map"), "3 maps");
}

#[test]
fn issue_16_tests_without_their_data_say_so_in_the_default_output() {
    let dir = temp_dir("missing-data");
    let log = dir.join("missing.log");
    // This very test binary, asked for one test that needs ../shared, with
    // the shared folder pointed away: what `cargo test` shows by default.
    let test = "fixtures::oracle_scalar_cases_pass_through_apply";
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([test, "--exact", "--test-threads", "1"])
        .env("MMPIPE_SHARED_DIR", dir.join("no-shared-here"))
        .env(mmpipe_plugin_api::testing::MISSING_DATA_LOG, &log)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}{stderr}");
    assert!(stdout.contains("1 passed"), "{stdout}");
    assert!(
        stderr.contains("is missing: test oracle_scalar_cases_pass_through_apply checked nothing"),
        "not in the default output:\n{stdout}{stderr}"
    );
    let logged = std::fs::read_to_string(&log).unwrap();
    assert!(
        logged.starts_with("oracle_scalar_cases_pass_through_apply\t"),
        "{logged}"
    );

    // The README's test command sums the log up once, at the end.
    let python = std::process::Command::new("python3")
        .arg("-c")
        .arg(
            "import importlib.util, sys, pathlib\n\
             spec = importlib.util.spec_from_file_location('t', sys.argv[1])\n\
             m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m)\n\
             print(m.missing_data_summary(pathlib.Path(sys.argv[2])))\n\
             print('empty' if m.missing_data_summary(pathlib.Path(sys.argv[3])) == '' else 'not empty')",
        )
        .arg(repo().join("dev/test.py"))
        .arg(&log)
        .arg(dir.join("no-log"))
        .output();
    match python {
        Ok(out) => {
            let summary = String::from_utf8_lossy(&out.stdout);
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            assert!(
                summary.contains("WARNING: 1 test(s) checked NOTHING"),
                "{summary}"
            );
            assert!(
                summary.contains("  - oracle_scalar_cases_pass_through_apply"),
                "{summary}"
            );
            assert!(summary.trim_end().ends_with("empty") && !summary.contains("not empty"));
        }
        Err(e) => panic!("python3 runs the README's test command and must be present: {e}"),
    }
}

#[test]
fn issue_16_the_readme_says_what_the_first_build_costs_and_how_snapshots_are_accepted() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let top: String = readme.lines().take(30).collect::<Vec<_>>().join("\n");
    assert!(top.contains("python3 dev/test.py"), "{top}");
    assert!(top.contains("10 minutes") && top.contains("GB"), "{top}");
    assert!(readme.contains("cargo insta review") && readme.contains("INSTA_UPDATE"));
    // .ci/run runs the README's test command.
    let ci = std::fs::read_to_string(repo().join(".ci/run")).unwrap();
    assert!(ci.lines().any(|l| l.trim() == "python3 dev/test.py"), "{ci}");
}
