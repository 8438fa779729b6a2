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
