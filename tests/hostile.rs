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
