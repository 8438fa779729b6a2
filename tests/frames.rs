//! Sequences: `mmpipe run FILE --frames DIR` processes frames in order,
//! reports frames per second and reuses image buffers between frames.

use crate::support::{mmpipe, run, temp_dir};
use std::path::{Path, PathBuf};

const PIPELINE: &str = "pipelines/smooth-erode-dilate.toml";
/// What one frame of `PIPELINE` writes.
const OUTPUTS: [&str; 4] = ["scene.png", "smooth.png", "eroded.png", "dilated.png"];

/// A `width` x `height` binary PGM whose pixels depend on `seed`.
fn write_pgm(path: &Path, width: usize, height: usize, seed: usize) {
    let mut bytes = format!("P5\n{width} {height}\n255\n").into_bytes();
    bytes.extend((0..width * height).map(|i| ((i % width) * 3 + (i / width) + seed * 37) as u8));
    std::fs::write(path, bytes).unwrap();
}

/// Frames named so that byte order and natural order differ.
fn frames(dir: &Path, names: &[&str]) {
    std::fs::create_dir_all(dir).unwrap();
    for (i, name) in names.iter().enumerate() {
        write_pgm(&dir.join(name), 256, 192, i);
    }
}

fn json(out: &str) -> serde_json::Value {
    serde_json::from_str(out).unwrap_or_else(|e| panic!("{e}: {out}"))
}

fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}

#[test]
fn frames_run_in_natural_order_into_numbered_folders_and_reuse_buffers() {
    let dir = temp_dir("frames-order");
    let input = dir.join("camera");
    frames(&input, &["frame10.pgm", "frame2.pgm", "frame1.pgm", "frame3.pgm"]);
    std::fs::write(input.join("notes.txt"), "not a frame").unwrap();
    let out = dir.join("out");
    let (code, stdout, err) = run(mmpipe()
        .args(["run", PIPELINE, "--json", "--frames"])
        .arg(&input)
        .arg("--output")
        .arg(&out));
    assert_eq!(code, 0, "{err}");
    let v = json(&stdout);
    let names: Vec<&str> = v["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    let order = ["00001-frame1", "00002-frame2", "00003-frame3", "00004-frame10"];
    assert_eq!(names, order);
    assert_eq!(listing(&out), order, "a plain listing keeps the frame order");
    for (frame, name) in v["frames"].as_array().unwrap().iter().zip(order) {
        assert_eq!(frame["status"], "done", "{frame}");
        assert!(frame["inputs"]["image"]
            .as_str()
            .unwrap()
            .ends_with(&format!("{}.pgm", name.split_once('-').unwrap().1)));
        assert_eq!(listing(&out.join(name)), {
            let mut o = OUTPUTS.map(String::from).to_vec();
            o.sort();
            o
        });
    }
    assert_eq!(
        (v["done"].as_u64(), v["failed"].as_u64(), v["not_run"].as_u64()),
        (Some(4), Some(0), Some(0))
    );
    assert_eq!(v["files"], 16);
    assert!(v["fps"].as_f64().unwrap() > 0.0);
    assert!(v["median_ms"].as_f64().unwrap() > 0.0);
    assert!(v["mean_ms"].as_f64().unwrap() > 0.0);
    // Every frame after the first finds the previous frame's buffers.
    assert!(v["buffers"]["reused"].as_u64().unwrap() > 0, "{}", v["buffers"]);
    for frame in &v["frames"].as_array().unwrap()[1..] {
        assert!(frame["buffers"]["reused"].as_u64().unwrap() > 0, "{frame}");
    }
    let idle = v["buffers"]["idle_bytes"].as_u64().unwrap();
    assert!(idle <= v["buffers"]["limit"].as_u64().unwrap());
}

#[test]
fn the_text_summary_gives_frames_per_second_and_verbose_gives_buffer_reuse() {
    let dir = temp_dir("frames-text");
    let input = dir.join("camera");
    frames(&input, &["b.pgm", "a.pgm", "c.pgm"]);
    let (code, stdout, err) = run(mmpipe()
        .args(["-v", "run", PIPELINE, "--frames"])
        .arg(format!("image={}", input.display()))
        .arg("--output")
        .arg(dir.join("out")));
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("frames: 3 of 3 done (12 files in "), "{stdout}");
    assert!(stdout.contains(", 0 failed, 0 not run"), "{stdout}");
    let time = stdout
        .lines()
        .find(|l| l.starts_with("time: "))
        .unwrap_or_else(|| panic!("{stdout}"));
    assert!(
        time.contains(" frames/s; per frame mean ") && time.contains(" ms, median "),
        "{time}"
    );
    // -v: one line per frame, in order, then the pool's counters.
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("frame 0")).collect();
    assert_eq!(lines.len(), 3, "{err}");
    for (line, name) in lines.iter().zip(["00001-a", "00002-b", "00003-c"]) {
        assert!(line.starts_with(&format!("frame {name}: ")), "{line}");
    }
    let pool = err
        .lines()
        .find(|l| l.starts_with("buffers: "))
        .unwrap_or_else(|| panic!("{err}"));
    let reused: u64 = pool
        .split(" reused")
        .next()
        .and_then(|s| s.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{pool}"));
    assert!(reused > 0, "{pool}");
}

#[test]
fn profile_over_frames_gives_each_nodes_median_p95_and_max() {
    let dir = temp_dir("frames-profile");
    let input = dir.join("camera");
    frames(&input, &["f1.pgm", "f2.pgm", "f3.pgm", "f4.pgm"]);
    let (code, _, err) = run(mmpipe()
        .args(["run", PIPELINE, "--profile", "--frames"])
        .arg(format!("image={}", input.display()))
        .arg("--output")
        .arg(dir.join("out")));
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("profile over 4 frames:"), "{err}");
    assert!(
        err.contains("median ms") && err.contains("p95 ms") && err.contains("max ms"),
        "{err}"
    );
    // One row per node that ran, with median <= p95 <= max.
    for (node, op) in [("smooth", "gaussian"), ("eroded", "erode"), ("dilated", "dilate")] {
        let row = err
            .lines()
            .find(|l| l.split_whitespace().next() == Some(node))
            .unwrap_or_else(|| panic!("no row for {node}: {err}"));
        let cells: Vec<&str> = row.split_whitespace().collect();
        assert_eq!(cells[1], op, "{row}");
        let v: Vec<f64> = cells[2..5].iter().map(|c| c.parse().unwrap()).collect();
        assert!(v[0] <= v[1] && v[1] <= v[2], "{row}");
    }
    assert!(
        err.contains("total ") && err.contains(" ms over the frames on "),
        "{err}"
    );
}

#[test]
fn a_corrupt_frame_is_reported_and_the_rest_are_processed() {
    let dir = temp_dir("frames-corrupt");
    let input = dir.join("camera");
    frames(&input, &["f1.pgm", "f2.pgm", "f4.pgm"]);
    std::fs::write(input.join("f3.pgm"), b"P5\n256 192\n255\ntruncated").unwrap();
    let out = dir.join("out");
    let (code, stdout, err) = run(mmpipe()
        .args(["run", PIPELINE, "--frames"])
        .arg(&input)
        .arg("--output")
        .arg(&out));
    assert_eq!(code, 1, "{stdout}\n{err}");
    assert!(err.contains("error: frame 00003-f3 ("), "{err}");
    assert!(stdout.contains("frames: 3 of 4 done (12 files in "), "{stdout}");
    assert!(stdout.contains("1 failed, 0 not run"), "{stdout}");
    assert!(stdout.contains("failed: 00003-f3\n"), "{stdout}");
    for name in ["00001-f1", "00002-f2", "00004-f4"] {
        assert_eq!(listing(&out.join(name)).len(), 4, "{name}");
    }
    assert!(
        listing(&out.join("00003-f3")).is_empty(),
        "nothing of the failed frame is written"
    );
}

#[test]
fn several_inputs_take_one_sequence_each_and_bad_bindings_are_refused() {
    let dir = temp_dir("frames-pair");
    let (left, right) = (dir.join("left"), dir.join("right"));
    frames(&left, &["l1.pgm", "l2.pgm"]);
    frames(&right, &["r1.pgm", "r2.pgm"]);
    let pipeline = dir.join("pair.toml");
    std::fs::write(
        &pipeline,
        r#"[pipeline]
name = "pair"
inputs = { left = "a.image", right = "b.image" }

[nodes.a]
op = "scene"
width = 8
height = 8

[nodes.b]
op = "scene"
width = 8
height = 8
seed = 2

[nodes.difference]
op = "gradient"
inputs = { dilation = "a.image", erosion = "b.image" }

[nodes.save]
op = "save"
inputs = { image = "difference" }
path = "difference.npy"
"#,
    )
    .unwrap();
    let out = dir.join("out");
    let with = |args: &[String]| {
        run(mmpipe()
            .arg("run")
            .arg(&pipeline)
            .args(args)
            .arg("--output")
            .arg(&out))
    };
    let l = format!("left={}", left.display());
    let r = format!("right={}", right.display());
    let (code, stdout, err) = with(&[
        "--frames".into(),
        l.clone(),
        "--frames".into(),
        r.clone(),
        "--json".into(),
    ]);
    assert_eq!(code, 0, "{err}");
    let v = json(&stdout);
    let second = &v["frames"][1];
    assert_eq!(second["name"], "00002-l2");
    assert!(
        second["inputs"]["right"].as_str().unwrap().ends_with("r2.pgm"),
        "{second}"
    );
    assert!(out.join("00002-l2/difference.npy").is_file());

    // Unnamed with several inputs, a sequence shorter than the other, a
    // folder without images: refused before anything runs.
    let (code, _, err) = with(&["--frames".into(), left.display().to_string()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("several inputs (left, right); write --frames NAME=DIR"),
        "{err}"
    );
    std::fs::remove_file(right.join("r2.pgm")).unwrap();
    let (code, _, err) = with(&["--frames".into(), l.clone(), "--frames".into(), r]);
    assert_eq!(code, 2);
    assert!(err.contains("has 1 frames, but left="), "{err}");
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let (code, _, err) = with(&["--frames".into(), format!("left={}", empty.display())]);
    assert_eq!(code, 2);
    assert!(err.contains("holds no image files"), "{err}");
}

#[cfg(unix)]
#[test]
fn ctrl_c_stops_after_the_current_frame_without_partial_files() {
    let dir = temp_dir("frames-interrupt");
    let input = dir.join("camera");
    let names: Vec<String> = (1..=60).map(|i| format!("f{i}.pgm")).collect();
    frames(&input, &names.iter().map(String::as_str).collect::<Vec<_>>());
    let out = dir.join("out");
    let mut child = mmpipe()
        .args(["run", PIPELINE, "--frames"])
        .arg(&input)
        .arg("--output")
        .arg(&out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Interrupt once the first frame has written something.
    let first: PathBuf = out.join("00001-f1/scene.png");
    while !first.exists() {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("exited before writing anything: {status}");
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let status = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let output = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stdout}\n{stderr}");
    assert!(stderr.contains("stopping after the current frame"), "{stderr}");
    let summary = stdout.lines().next().unwrap_or_default();
    let done: usize = summary
        .strip_prefix("frames: ")
        .and_then(|s| s.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{stdout}"));
    assert!((1..60).contains(&done), "{stdout}");
    assert!(
        summary.ends_with(&format!("0 failed, {} not run", 60 - done)),
        "{summary}"
    );
    // The frames that ran are complete; the others never started; no
    // temporary file is left anywhere.
    let folders = listing(&out);
    assert_eq!(folders.len(), done, "{folders:?}");
    for folder in &folders {
        assert_eq!(listing(&out.join(folder)).len(), OUTPUTS.len(), "{folder}");
    }
}
