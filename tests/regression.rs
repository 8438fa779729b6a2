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

/// Issue 14: `validate` refuses what `run` would refuse. `boundary` takes a
/// connectivity of 4 or 8; 6 used to pass validation (the schema said 4 to
/// 8) and fail only when the pipeline ran.
#[test]
fn issue_14_validate_refuses_a_connectivity_of_6() {
    let (code, _, err) = run(mmpipe().args([
        "validate",
        "pipelines/mgt.toml",
        "--set",
        "ideal_edges.connectivity=6",
    ]));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("parameter `connectivity` cannot be 6"), "{err}");
    assert!(err.contains("one of 4, 8"), "{err}");
    assert!(err.contains("[--set:1:"), "points into the command line:\n{err}");
}

/// Issue 14: a rule an operator states between its parameters (here: a
/// clearance needs the land map, which the node does not connect) refuses
/// the pipeline at validation, pointing at the parameter.
#[test]
fn issue_14_a_rule_between_parameters_refuses_the_pipeline_before_it_runs() {
    let dir = temp_dir("issue-14-rule");
    std::fs::write(
        dir.join("m.pgm"),
        b"P5\n3 3\n255\n\xff\xff\xff\xff\xff\xff\xff\xff\xff",
    )
    .unwrap();
    std::fs::write(
        dir.join("p.toml"),
        "[nodes.map]\nop = \"load\"\npath = \"m.pgm\"\n\n[nodes.plan]\nop = \"astar\"\ninputs = { map = \"map\" }\n\
         start = [0, 0]\ngoal = [2, 2]\nclearance = 3\n",
    )
    .unwrap();
    let (code, _, err) = run(mmpipe().arg("validate").arg(dir.join("p.toml")));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("landmap"), "names the missing input:\n{err}");
    assert!(err.contains("p.toml:10:13"), "points at `clearance`:\n{err}");
}
