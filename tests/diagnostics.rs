//! `mmpipe validate` on a corpus of broken pipelines: every problem is
//! reported with file, line, column and a caret, and nothing runs.

use crate::support::{mmpipe, plugin_dir_with, run};

/// Each file of `tests/pipelines/broken` is refused with exit code 2; its
/// diagnostics are snapshotted.
#[test]
fn broken_pipelines_are_reported_with_locations() {
    // The corpus uses the test plugin `brighten` for a format mismatch.
    let plugins = plugin_dir_with("diagnostics", &["brighten"]);
    insta::glob!("pipelines/broken/*.toml", |path| {
        let rel = path.strip_prefix(crate::support::repo()).unwrap();
        let (code, out, err) = run(mmpipe()
            .arg("--plugin-dir")
            .arg(&plugins)
            .arg("validate")
            .arg(rel));
        assert_eq!(
            code,
            2,
            "{}: expected refusal, got {code}\n{out}{err}",
            rel.display()
        );
        assert!(out.is_empty(), "nothing on stdout for an invalid pipeline: {out}");
        // Absolute paths differ between checkouts.
        insta::assert_snapshot!(err.replace(&crate::support::repo().display().to_string(), "[repo]"));
    });
}

#[test]
fn a_bad_override_points_into_the_command_line() {
    let (code, _, err) = run(mmpipe().args([
        "validate",
        "pipelines/smooth-erode-dilate.toml",
        "--set",
        "smooth.sigma=-3",
        "--set",
        "nosuch.se=square:3",
    ]));
    assert_eq!(code, 2, "{err}");
    insta::assert_snapshot!(err);
}

#[test]
fn valid_pipelines_validate() {
    let (code, out, err) = run(mmpipe().args(["validate", "pipelines/smooth-erode-dilate.toml"]));
    assert_eq!(code, 0, "{err}");
    assert_eq!(out, "pipelines/smooth-erode-dilate.toml: ok (8 nodes)\n");
}
