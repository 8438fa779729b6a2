//! The command line: plugin discovery, `plugins`, `inspect`, `apply`.

use crate::support::{mmpipe, run, temp_dir};

#[test]
fn plugins_lists_each_shipped_library_with_its_abi_and_operators() {
    let (code, out, err) = run(mmpipe().arg("plugins"));
    assert_eq!(code, 0, "{err}");
    for (plugin, ops) in [
        ("io", "load, save"),
        ("filters", "gaussian, variance"),
        ("morphology", "erode, dilate, opening, closing, tophat, blackhat, gradient, laplacian"),
        ("distance", "distance_transform, delta_p"),
        ("pointwise", "threshold, invert, combine"),
        ("segmentation", "symbol_map, binarize_symbols, boundary, zero_crossings"),
        ("geodesic", "reconstruct, fill_holes, hysteresis, h_maxima, h_minima"),
        ("thinning", "thin, skeletonize"),
        ("edges", "sobel, canny"),
        ("planning", "landmap, hill_climb, weighted_planner, astar, warp_perspective, load_map, load_occupancy, scenario, render_path, render_3d, save_path"),
        ("synth", "scene, room"),
    ] {
        let block = out
            .split("\n\n")
            .next()
            .unwrap()
            .split(&format!("{plugin} 0.1.0\n"))
            .nth(1)
            .unwrap_or_else(|| panic!("plugin {plugin} listed:\n{out}"));
        let lib = format!(
            "{}mmpipe_{plugin}{}",
            std::env::consts::DLL_PREFIX,
            std::env::consts::DLL_SUFFIX
        );
        let lines: Vec<&str> = block.lines().take(3).collect();
        assert!(
            lines[0].contains("file:") && lines[0].ends_with(&lib),
            "{plugin}: {lines:?}"
        );
        let abi = format!("ABI:        1.{}", mmpipe_plugin_api::abi::ABI_MINOR);
        assert!(lines[1].contains(&abi), "{plugin}: {lines:?}");
        assert!(lines[2].ends_with(ops), "{plugin}: {lines:?}");
    }
}

#[test]
fn inspect_prints_ports_and_parameter_schema() {
    for op in [
        "erode",
        "dilate",
        "gradient",
        "laplacian",
        "gaussian",
        "variance",
        "load",
        "save",
        "scene",
        "delta_p",
        "symbol_map",
    ] {
        let (code, out, err) = run(mmpipe().args(["inspect", op]));
        assert_eq!(code, 0, "{err}");
        let out: String = out
            .lines()
            .map(|l| {
                if l.starts_with("file: ") {
                    "file: [library path]"
                } else {
                    l
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        insta::assert_snapshot!(format!("inspect_{op}"), out);
    }
}

#[test]
fn inspect_suggests_a_near_operator_name() {
    let (code, _, err) = run(mmpipe().args(["inspect", "erod"]));
    assert_eq!(code, 2);
    assert!(err.contains("did you mean `erode`?"), "{err}");
}

/// The binary on its own, with no plugin folder beside it, must refuse an
/// operator and say where it looked.
#[test]
fn binary_without_plugins_lists_the_folders_it_searched() {
    let dir = temp_dir("lonely-binary");
    let exe = dir.join("mmpipe");
    std::fs::copy(env!("CARGO_BIN_EXE_mmpipe"), &exe).unwrap();
    let input = dir.join("in.pgm");
    std::fs::write(&input, b"P5\n2 2\n255\n\x00\x01\x02\x03").unwrap();
    let out = dir.join("out.png");
    let mut cmd = std::process::Command::new(&exe);
    cmd.env("NO_COLOR", "1")
        .env_remove("MMPIPE_PLUGIN_PATH")
        .current_dir(&dir);
    cmd.args(["apply", "erode", "--in"])
        .arg(&input)
        .arg("--out")
        .arg(&out);
    let (code, _, err) = run(&mut cmd);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("unknown operator `erode`"), "{err}");
    assert!(err.contains("no plugins were found; searched:"), "{err}");
    assert!(err.contains(&dir.join("plugins").display().to_string()), "{err}");
    assert!(!out.exists());
}

#[test]
fn apply_reads_params_as_toml_or_strings_and_writes_the_output() {
    let dir = temp_dir("apply-basic");
    let input = dir.join("in.pgm");
    // 3x3 with a single bright pixel in the middle.
    std::fs::write(&input, b"P5\n3 3\n255\n\x00\x00\x00\x00\xff\x00\x00\x00\x00").unwrap();
    let out = dir.join("out.pgm");
    let (code, _, err) = run(mmpipe()
        .args(["apply", "dilate", "--in"])
        .arg(format!("image={}", input.display()))
        .args(["--param", "se=cross:3", "--out"])
        .arg(&out));
    assert_eq!(code, 0, "{err}");
    let px = crate::support::read_image(&out);
    assert_eq!(px.data, [0.0, 255.0, 0.0, 255.0, 255.0, 255.0, 0.0, 255.0, 0.0]);
}

#[test]
fn apply_times_repeats_after_untimed_warmup_runs() {
    let dir = temp_dir("apply-warmup");
    let input = dir.join("in.pgm");
    std::fs::write(&input, b"P5\n2 2\n255\n\x01\x02\x03\x04").unwrap();
    let (code, _, err) = run(mmpipe()
        .args(["apply", "erode", "--in"])
        .arg(format!("image={}", input.display()))
        .args(["--param", "se=square:3", "--warmup", "2", "--repeat", "3"]));
    assert_eq!(code, 0, "{err}");
    // Three timed runs are reported; the two warm-up runs are not counted.
    assert!(
        err.contains("timing: erode median") && err.contains("over 3 runs"),
        "{err}"
    );
}

#[test]
fn apply_reports_a_bad_param_with_a_caret() {
    let dir = temp_dir("apply-bad-param");
    let input = dir.join("in.pgm");
    std::fs::write(&input, b"P5\n1 1\n255\n\x07").unwrap();
    let (code, _, err) = run(mmpipe()
        .args(["apply", "erode", "--in"])
        .arg(&input)
        .args(["--param", "se=square:4", "--out"])
        .arg(dir.join("o.png")));
    assert_eq!(code, 2);
    assert!(err.contains("must be odd"), "{err}");
    // Issue 15: the caret is under the argument as typed, not under a
    // pipeline the command generated.
    assert!(
        err.contains("╭─[--param:1:4]") && err.contains("se=square:4"),
        "{err}"
    );
    assert!(!err.contains("op = ") && !err.contains("[nodes."), "{err}");
    assert!(!dir.join("o.png").exists());
}

#[test]
fn results_are_bit_identical_whatever_the_thread_count() {
    let mut digests = Vec::new();
    for threads in ["1", "2", "7"] {
        let dir = temp_dir(&format!("threads-{threads}"));
        let (code, _, err) = run(mmpipe()
            .args([
                "run",
                "pipelines/smooth-erode-dilate.toml",
                "--threads",
                threads,
                "--output-dir",
            ])
            .arg(&dir)
            .args(["--set", "scene.width=301", "--set", "scene.height=203"]));
        assert_eq!(code, 0, "{err}");
        let files: Vec<Vec<u8>> = ["scene.png", "smooth.png", "eroded.png", "dilated.png"]
            .iter()
            .map(|f| std::fs::read(dir.join(f)).unwrap())
            .collect();
        digests.push(files);
    }
    assert_eq!(digests[0], digests[1]);
    assert_eq!(digests[0], digests[2]);
}

#[test]
fn profile_prints_every_node_and_the_total() {
    let dir = temp_dir("profile");
    let (code, _, err) = run(mmpipe()
        .args([
            "run",
            "pipelines/smooth-erode-dilate.toml",
            "--profile",
            "--output-dir",
        ])
        .arg(&dir));
    assert_eq!(code, 0, "{err}");
    for node in ["scene", "smooth", "eroded", "dilated", "save_dilated"] {
        assert!(
            err.lines().any(|l| l.starts_with(node)),
            "{node} missing in:\n{err}"
        );
    }
    assert!(err.contains("total "), "{err}");
}

#[test]
fn named_inputs_replace_the_generated_scene() {
    let dir = temp_dir("named-input");
    let input = dir.join("in.pgm");
    let mut bytes = b"P5\n7 5\n255\n".to_vec();
    bytes.extend((0..35u8).map(|i| i * 7));
    std::fs::write(&input, bytes).unwrap();
    let (code, _, err) = run(mmpipe()
        .args([
            "run",
            "pipelines/smooth-erode-dilate.toml",
            "--profile",
            "--input",
        ])
        .arg(format!("image={}", input.display()))
        .arg("--output-dir")
        .arg(&dir));
    assert_eq!(code, 0, "{err}");
    assert!(
        !err.lines().any(|l| l.starts_with("scene ")),
        "the scene is not drawn:\n{err}"
    );
    let px = crate::support::read_image(&dir.join("dilated.png"));
    assert_eq!((px.width, px.height), (7, 5));
    assert_eq!(crate::support::read_image(&dir.join("scene.png")).data[34], 238.0);

    let (code, _, err) = run(mmpipe().args([
        "validate",
        "pipelines/smooth-erode-dilate.toml",
        "--input",
        "picture=x.png",
    ]));
    assert_eq!(code, 2);
    assert!(
        err.contains("the pipeline has no input named `picture`") && err.contains("inputs: image"),
        "{err}"
    );
}

#[test]
fn graphs_render_as_dot_and_mermaid() {
    for format in ["dot", "mermaid"] {
        let (code, out, err) = run(mmpipe().args(["graph", "pipelines/mgt.toml", "--format", format]));
        assert_eq!(code, 0, "{err}");
        insta::assert_snapshot!(format!("graph_mgt_{format}"), out);
    }
}

/// `docs/reference.md` is generated by `mmpipe docs`; it must not drift.
#[test]
fn the_operator_reference_matches_the_schemas() {
    let (code, out, err) = run(mmpipe().arg("docs"));
    assert_eq!(code, 0, "{err}");
    let path = crate::support::repo().join("docs/reference.md");
    let on_disk = std::fs::read_to_string(&path).unwrap_or_default();
    if std::env::var_os("MMPIPE_UPDATE_DOCS").is_some() {
        std::fs::write(&path, &out).unwrap();
        return;
    }
    assert!(
        on_disk == out,
        "docs/reference.md is out of date: run `MMPIPE_UPDATE_DOCS=1 cargo test --test integration the_operator_reference`"
    );
}

/// `docs/diagnostics.md` is generated from the host's code registry by
/// `mmpipe docs --diagnostics`; it must not drift either.
#[test]
fn the_diagnostic_codes_page_matches_the_registry() {
    let (code, out, err) = run(mmpipe().args(["docs", "--diagnostics"]));
    assert_eq!(code, 0, "{err}");
    let path = crate::support::repo().join("docs/diagnostics.md");
    if std::env::var_os("MMPIPE_UPDATE_DOCS").is_some() {
        std::fs::write(&path, &out).unwrap();
        return;
    }
    let on_disk = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        on_disk == out,
        "docs/diagnostics.md is out of date: run `MMPIPE_UPDATE_DOCS=1 cargo test --test integration the_diagnostic_codes`"
    );
}

/// Issue 15: `mmpipe explain CODE` describes every code a diagnostic
/// prints, with or without the `mmpipe::` prefix.
#[test]
fn issue_15_explain_describes_every_diagnostic_code() {
    for code in mmpipe_host::Code::ALL {
        let (status, out, err) = run(mmpipe().args(["explain", code.as_str()]));
        assert_eq!(status, 0, "{err}");
        assert!(
            out.starts_with(code.as_str()) && out.contains("What to do:"),
            "{out}"
        );
    }
    let (status, out, _) = run(mmpipe().args(["explain", "out_of_range"]));
    assert_eq!(status, 0);
    assert!(out.contains("outside the parameter's declared range"), "{out}");
    let (status, _, err) = run(mmpipe().args(["explain", "no_such_code"]));
    assert_eq!(status, 2);
    assert!(err.contains("mmpipe docs --diagnostics"), "{err}");
}

#[test]
fn batches_go_on_past_a_bad_input_and_shards_split_the_work() {
    let dir = temp_dir("batch");
    let inputs = dir.join("in");
    std::fs::create_dir_all(&inputs).unwrap();
    for (name, w) in [("a", 5u8), ("b", 6), ("d", 7)] {
        let mut bytes = format!("P5\n{w} 4\n255\n").into_bytes();
        bytes.extend((0..4 * w).map(|i| i.wrapping_mul(11)));
        std::fs::write(inputs.join(format!("{name}.pgm")), bytes).unwrap();
    }
    std::fs::write(inputs.join("c.pgm"), b"P5\n100 100\n255\n\x00\x01").unwrap(); // truncated
    let out = dir.join("out");
    let (code, stdout, err) = run(mmpipe()
        .args(["run", "pipelines/smooth-erode-dilate.toml", "--input"])
        .arg(inputs.join("*.pgm"))
        .arg("--output")
        .arg(&out));
    assert_eq!(code, 1, "a failed input makes the batch fail:\n{stdout}{err}");
    assert!(err.contains("error: c:"), "{err}");
    assert!(stdout.contains("batch: 3 of 4 inputs done"), "{stdout}");
    for name in ["a", "b", "d"] {
        let px = crate::support::read_image(&out.join(name).join("dilated.png"));
        assert_eq!(px.height, 4);
    }
    assert!(!out.join("c").exists(), "a failed input leaves no folder behind");

    let mut seen = Vec::new();
    for shard in ["1/2", "2/2"] {
        let out = dir.join(format!("shard-{}", &shard[..1]));
        let (_, stdout, _) = run(mmpipe()
            .args([
                "run",
                "pipelines/smooth-erode-dilate.toml",
                "--shard",
                shard,
                "--input",
            ])
            .arg(inputs.join("*.pgm"))
            .arg("--output")
            .arg(&out));
        assert!(stdout.contains("of 2 inputs"), "{stdout}");
        if stdout.contains("failed: c") {
            seen.push("c".to_string());
        }
        let mut names: Vec<String> = std::fs::read_dir(&out)
            .map(|it| {
                it.filter_map(|e| e.ok())
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default();
        names.sort();
        seen.extend(names);
    }
    seen.sort();
    assert_eq!(seen, ["a", "b", "c", "d"], "the shards cover every input once");
}

#[test]
fn json_output_for_scripts() {
    let (code, out, _) = run(mmpipe().args(["validate", "--json", "tests/pipelines/broken/bad-enum.toml"]));
    assert_eq!(code, 2);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["problems"][0]["code"], "mmpipe::bad_enum");
    assert_eq!(
        v["problems"][0]["location"],
        "tests/pipelines/broken/bad-enum.toml:7:10"
    );

    let (code, out, _) = run(mmpipe().args(["plugins", "--json"]));
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(
        v["plugins"]
            .as_array()
            .unwrap()
            .iter()
            .any(|p| p["name"] == "morphology"
                && p["abi"] == format!("1.{}", mmpipe_plugin_api::abi::ABI_MINOR))
    );

    let (code, out, _) = run(mmpipe().args(["inspect", "erode", "--json"]));
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v[0]["schema"]["params"][0]["name"], "se");

    let dir = temp_dir("json-run");
    let (code, out, err) = run(mmpipe()
        .args([
            "-q",
            "run",
            "pipelines/smooth-erode-dilate.toml",
            "--json",
            "--output-dir",
        ])
        .arg(&dir));
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["files"].as_array().unwrap().len(), 4);

    let (code, out, _) = run(mmpipe().args(["completions", "bash"]));
    assert_eq!(code, 0);
    assert!(out.contains("_mmpipe()"));
}
