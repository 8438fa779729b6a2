//! Load and interruption: many inputs on more threads than cores, and a
//! Ctrl-C in the middle of a batch.

use crate::support::{mmpipe, read_image, run, temp_dir};
use std::path::Path;
use std::time::{Duration, Instant};

fn write_pgm(path: &Path, w: usize, h: usize, salt: usize) {
    let mut bytes = format!("P5\n{w} {h}\n255\n").into_bytes();
    bytes.extend((0..w * h).map(|i| (i * 7 + salt * 13) as u8));
    std::fs::write(path, bytes).unwrap();
}

/// The files `pipelines/smooth-erode-dilate.toml` writes for one input.
const OUTPUTS: [&str; 4] = ["scene.png", "smooth.png", "eroded.png", "dilated.png"];

#[test]
fn a_thousand_small_images_on_eight_threads_run_on_one_pool() {
    let dir = temp_dir("load-1000");
    let inputs = dir.join("in");
    std::fs::create_dir_all(&inputs).unwrap();
    for i in 0..1000 {
        write_pgm(&inputs.join(format!("img{i:04}.pgm")), 8, 6, i);
    }
    let out = dir.join("out");
    let (code, stdout, err) = run(mmpipe()
        .args([
            "--threads",
            "8",
            "-v",
            "run",
            "pipelines/smooth-erode-dilate.toml",
            "--input",
        ])
        .arg(inputs.join("*.pgm"))
        .arg("--output")
        .arg(&out));
    assert_eq!(code, 0, "{stdout}{err}");
    assert!(
        stdout.contains("batch: 1000 of 1000 inputs done (4000 files"),
        "{stdout}"
    );
    assert!(
        stdout.contains("pool: 8 workers; 1 thread pool(s) created"),
        "{stdout}"
    );
    // The 8 workers, the main thread, and at most a few helpers (the Ctrl-C
    // handler): no pool per input or per operator.
    let alive: usize = stdout
        .split("thread pool(s) created by this process; ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("thread count in:\n{stdout}"));
    assert!(alive <= 12, "{alive} threads alive:\n{stdout}");
    for i in [0, 499, 999] {
        let px = read_image(&out.join(format!("img{i:04}")).join("dilated.png"));
        assert_eq!((px.width, px.height), (8, 6));
    }
}

#[test]
fn ctrl_c_during_a_batch_keeps_only_complete_inputs_and_prints_a_summary() {
    let dir = temp_dir("interrupt");
    let inputs = dir.join("in");
    std::fs::create_dir_all(&inputs).unwrap();
    for i in 0..400 {
        write_pgm(&inputs.join(format!("img{i:03}.pgm")), 256, 256, i);
    }
    let out = dir.join("out");
    let child = mmpipe()
        .args([
            "--threads",
            "2",
            "run",
            "pipelines/smooth-erode-dilate.toml",
            "--set",
            "smooth.sigma=4",
        ])
        .arg("--input")
        .arg(inputs.join("*.pgm"))
        .arg("--output")
        .arg(&out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("mmpipe starts");
    // Interrupt once the first inputs are done.
    let start = Instant::now();
    while std::fs::read_dir(&out).map_or(0, |d| d.count()) < 3 {
        assert!(start.elapsed() < Duration::from_secs(120), "no output appeared");
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(status.success());
    let output = child.wait_with_output().expect("mmpipe ends");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(
        output.status.code(),
        Some(1),
        "an interrupted batch fails:\n{stdout}{stderr}"
    );
    assert!(stderr.contains("interrupted"), "{stderr}");
    let done: usize = stdout
        .strip_prefix("batch: ")
        .and_then(|s| s.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("summary in:\n{stdout}"));
    assert!(done > 0 && done < 400, "{stdout}");
    assert!(stdout.contains("not run"), "{stdout}");
    // Every folder left is one finished input with all its files, each
    // complete; nothing temporary is left.
    let folders: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(folders.len(), done, "one folder per finished input:\n{stdout}");
    for folder in folders {
        let mut names: Vec<String> = std::fs::read_dir(&folder)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        let mut expected: Vec<String> = OUTPUTS.iter().map(|s| s.to_string()).collect();
        expected.sort();
        assert_eq!(names, expected, "{}", folder.display());
        for name in OUTPUTS {
            let px = read_image(&folder.join(name));
            assert_eq!((px.width, px.height), (256, 256));
        }
    }
}
