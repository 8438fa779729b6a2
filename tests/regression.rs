//! Regression tests, named after the issue that asked for the behaviour.

use crate::support::{mmpipe, run, temp_dir};

/// Issue 2: an invalid pipeline runs nothing and writes nothing.
#[test]
fn issue_2_invalid_pipeline_writes_nothing() {
    let dir = temp_dir("issue-2-invalid");
    let (code, _, _) = run(mmpipe()
        .args([
            "run",
            "pipelines/smooth-erode-dilate.toml",
            "--set",
            "eroded.se=square:2",
            "--output-dir",
        ])
        .arg(&dir));
    assert_eq!(code, 2);
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
}

/// Issue 2: relative input paths are relative to the pipeline file, not to
/// the current folder.
#[test]
fn issue_2_input_paths_are_relative_to_the_pipeline_file() {
    let dir = temp_dir("issue-2-relative");
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    std::fs::write(dir.join("sub/in.pgm"), b"P5\n1 1\n255\n\x05").unwrap();
    std::fs::write(
        dir.join("sub/p.toml"),
        "[nodes.a]\nop = \"load\"\npath = \"in.pgm\"\n[nodes.b]\nop = \"save\"\ninputs = { image = \"a\" }\npath = \"out.pgm\"\n",
    )
    .unwrap();
    let (code, _, err) = run(mmpipe().arg("run").arg(dir.join("sub/p.toml")));
    assert_eq!(code, 0, "{err}");
    assert!(dir.join("sub/out.pgm").is_file());
}

/// Issue 7: the same output bits with `--threads 1`, `2` and `8`, through
/// the whole MGT flow (sweep included).
#[test]
fn issue_7_mgt_flow_is_bit_identical_across_thread_counts() {
    let mut outputs = Vec::new();
    for threads in ["1", "2", "8"] {
        let dir = temp_dir(&format!("issue-7-threads-{threads}"));
        let (code, _, err) = run(mmpipe()
            .args(["--threads", threads, "run", "pipelines/mgt.toml", "--output-dir"])
            .arg(&dir)
            .args(["--set", "scene.width=200", "--set", "scene.height=150"]));
        assert_eq!(code, 0, "{err}");
        outputs.push(
            ["segmentation.png", "symbols.png", "mgt-trials.csv"]
                .map(|f| std::fs::read(dir.join(f)).unwrap())
                .to_vec(),
        );
    }
    assert_eq!(outputs[0], outputs[1]);
    assert_eq!(outputs[0], outputs[2]);
}
