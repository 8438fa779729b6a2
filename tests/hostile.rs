//! Hostile inputs: each gets a clear error, a non-zero exit, and nothing
//! half-written.

use crate::support::{mmpipe, run, temp_dir};

fn validate_text(name: &str, text: &[u8]) -> (i32, String) {
    let dir = temp_dir(&format!("hostile-{name}"));
    let file = dir.join("p.toml");
    std::fs::write(&file, text).unwrap();
    let (code, _, err) = run(mmpipe().arg("validate").arg(&file));
    (code, err)
}

#[test]
fn malformed_pipeline_files_are_refused_clearly() {
    let nested = format!(
        "[nodes.a]\nop = \"erode\"\nse = {}1{}\n",
        "[".repeat(200),
        "]".repeat(200)
    );
    let huge = format!("[nodes.a]\nop = \"scene\"\nwidth = {}\n", "9".repeat(40));
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty", b"".to_vec(), "the pipeline has no nodes"),
        ("garbage", vec![0xff, 0xfe, 0x00, 0x12, 0x80], "not a text file"),
        (
            "duplicate",
            b"[nodes.a]\nop = \"scene\"\nop = \"scene\"\n".to_vec(),
            "duplicate key",
        ),
        ("nested", nested.into_bytes(), "p.toml"),
        ("huge-int", huge.into_bytes(), "p.toml"),
        (
            "zero-sigma",
            b"[nodes.a]\nop = \"scene\"\n[nodes.b]\nop = \"gaussian\"\ninputs = \"a.image\"\nsigma = 0\n"
                .to_vec(),
            "out of range",
        ),
        (
            "negative-size",
            b"[nodes.a]\nop = \"scene\"\nwidth = -3\n".to_vec(),
            "out of range",
        ),
    ];
    for (name, text, expected) in cases {
        let (code, err) = validate_text(name, &text);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(err.contains(expected), "{name}: expected `{expected}` in:\n{err}");
    }
}

fn apply_load(
    name: &str,
    file_name: &str,
    bytes: &[u8],
    extra: &[&str],
) -> (i32, String, std::path::PathBuf) {
    let dir = temp_dir(&format!("hostile-img-{name}"));
    let input = dir.join(file_name);
    std::fs::write(&input, bytes).unwrap();
    let out = dir.join("out.png");
    let (code, _, err) = run(mmpipe()
        .args(extra)
        .args(["apply", "erode", "--in"])
        .arg(&input)
        .arg("--out")
        .arg(&out));
    (code, err, out)
}

#[test]
fn corrupt_and_hostile_images_are_refused() {
    // A PNG header claiming 100000 x 100000 pixels: refused before decoding.
    let mut chunk = b"IHDR".to_vec();
    chunk.extend(100_000u32.to_be_bytes());
    chunk.extend(100_000u32.to_be_bytes());
    chunk.extend([8, 0, 0, 0, 0]);
    let mut bomb = b"\x89PNG\r\n\x1a\n\x00\x00\x00\x0d".to_vec();
    bomb.extend(&chunk);
    bomb.extend(crc32(&chunk).to_be_bytes());
    bomb.extend(b"\x00\x00\x00\x00IDAT\x35\xaf\x06\x1e");
    let (code, err, out) = apply_load("bomb", "bomb.png", &bomb, &[]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("limit") && err.contains("--max-pixels"), "{err}");
    assert!(!out.exists());

    // The limit is a command-line option.
    let (code, err, _) = apply_load(
        "small-limit",
        "in.pgm",
        b"P5\n4 4\n255\n0123456789abcdef",
        &["--max-pixels", "10"],
    );
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("limit"), "{err}");

    for (name, file, bytes) in [
        ("truncated-png", "t.png", &b"\x89PNG\r\n\x1a\n\x00\x00"[..]),
        ("truncated-pgm", "t.pgm", &b"P5\n10 10\n255\n\x00\x01"[..]),
        ("truncated-jpeg", "t.jpg", &b"\xff\xd8\xff\xe0\x00\x10JFIF"[..]),
        ("truncated-tiff", "t.tif", &b"II*\x00\x08\x00\x00\x00"[..]),
        ("truncated-npy", "t.npy", &b"\x93NUMPY\x01\x00"[..]),
        ("empty", "e.png", &b""[..]),
    ] {
        let (code, err, out) = apply_load(name, file, bytes, &[]);
        assert_eq!(code, 1, "{name}: {err}");
        assert!(err.contains(file), "{name}: the error names the file:\n{err}");
        assert!(!out.exists(), "{name}");
    }

    let (code, err, _) = apply_load("bmp", "x.bmp", b"BM\x00\x00", &[]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains(".png") && err.contains(".npy"),
        "unsupported formats list the supported ones:\n{err}"
    );
}

#[test]
fn a_one_pixel_image_works_and_sizes_must_match() {
    let dir = temp_dir("hostile-sizes");
    std::fs::write(dir.join("one.pgm"), b"P5\n1 1\n255\n\x07").unwrap();
    let (code, _, err) = run(mmpipe()
        .args(["apply", "dilate", "--param", "se=disk:5", "--in"])
        .arg(dir.join("one.pgm"))
        .arg("--out")
        .arg(dir.join("o.pgm")));
    assert_eq!(code, 0, "{err}");
    std::fs::write(dir.join("two.pgm"), b"P5\n2 1\n255\n\x00\xff").unwrap();
    let (code, _, err) = run(mmpipe()
        .args(["apply", "delta_p", "--json", "--in"])
        .arg(format!("ideal={}", dir.join("one.pgm").display()))
        .arg("--in")
        .arg(format!("estimate={}", dir.join("two.pgm").display())));
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("1x1") && err.contains("2x1"),
        "names both sizes:\n{err}"
    );
}

#[test]
fn unwritable_outputs_are_reported_before_any_work() {
    let dir = temp_dir("hostile-out");
    std::fs::write(dir.join("in.pgm"), b"P5\n1 1\n255\n\x07").unwrap();
    let (code, _, err) = run(mmpipe()
        .args(["apply", "erode", "--in"])
        .arg(dir.join("in.pgm"))
        .args(["--out", "/nonexistent-folder/x.png"]));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("/nonexistent-folder") && err.contains("does not exist"),
        "{err}"
    );
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

#[test]
fn planning_inputs_are_refused_clearly_and_unreachable_goals_are_no_path() {
    let dir = temp_dir("hostile-planning");
    // A 5x3 map with a wall down column 2: the right half is unreachable.
    let mut pgm = b"P5\n5 3\n255\n".to_vec();
    for _ in 0..3 {
        pgm.extend_from_slice(&[255, 255, 0, 255, 255]);
    }
    std::fs::write(dir.join("wall.pgm"), &pgm).unwrap();
    let astar = |start: &str, goal: &str| {
        run(mmpipe()
            .args(["apply", "astar", "--in"])
            .arg(format!("map={}", dir.join("wall.pgm").display()))
            .args([
                "--param",
                &format!("start={start}"),
                "--param",
                &format!("goal={goal}"),
                "--json",
            ]))
    };
    let (code, out, err) = astar("[0,0]", "[4,0]");
    assert_eq!(code, 0, "an unreachable goal is an answer, not an error:\n{err}");
    let path: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(path["path"]["status"], "no_path");
    assert_eq!(path["path"]["points"], serde_json::json!([]));
    assert!(out.contains("\"length\":0.0"), "{out}");
    for (start, goal, message) in [
        ("[9,0]", "[4,0]", "start [9, 0] is outside the 5x3 map"),
        ("[0,0]", "[4,-1]", "goal [4, -1] is outside the 5x3 map"),
        ("[2,1]", "[4,0]", "start [2, 1] is on an obstacle of the map"),
        ("[0,0]", "[2,2]", "goal [2, 2] is on an obstacle of the map"),
    ] {
        let (code, _, err) = astar(start, goal);
        assert_eq!(code, 1, "{start} {goal}: {err}");
        assert!(
            err.contains("node `astar` (astar, plugin planning) failed") && err.contains(message),
            "{err}"
        );
    }
    // Malformed map files name the file and the line.
    for (file, text, op, message) in [
        (
            "bad.map",
            "type octile\nheight 3\nwidth 4\nmap\n....\n..\n",
            "load_map",
            "bad.map`: line 6: map row 1 has 2 characters",
        ),
        (
            "bad.scen",
            "version 1\n0\tm.map\t4\tx\t0\n",
            "scenario",
            "bad.scen`: line 2: expected 9 fields (bucket map width height start-x start-y goal-x goal-y optimal), found 5",
        ),
        (
            "bad.yaml",
            "image: map.pgm\nresolution: abc\n",
            "load_occupancy",
            "bad.yaml`: line 2: `resolution` must be a number",
        ),
    ] {
        std::fs::write(dir.join(file), text).unwrap();
        let mut cmd = mmpipe();
        cmd.args(["apply", op, "--param"])
            .arg(format!("path={}", dir.join(file).display()));
        if op != "scenario" {
            cmd.arg("--out")
                .arg(format!("map={}", dir.join("out.png").display()));
        }
        let (code, _, err) = run(&mut cmd);
        assert_eq!(code, 1, "{file}: {err}");
        assert!(err.contains(message), "{file}: {err}");
        assert!(!dir.join("out.png").exists(), "nothing written");
    }
}
