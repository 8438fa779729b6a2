//! Third-party and faulty plugins, built outside the workspace from
//! `tests/plugins` the way a plugin author builds one.

use crate::support::{mmpipe, plugin_dir_with, read_image, run, temp_dir, test_plugins};

fn write_gray(path: &std::path::Path, w: usize, h: usize, f: impl Fn(usize, usize) -> u8) {
    let mut bytes = format!("P5\n{w} {h}\n255\n").into_bytes();
    for y in 0..h {
        for x in 0..w {
            bytes.push(f(x, y));
        }
    }
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn a_custom_plugin_works_from_toml_and_apply() {
    let plugins = plugin_dir_with("custom", &["brighten"]);
    let dir = temp_dir("custom-run");
    write_gray(&dir.join("in.pgm"), 4, 2, |x, y| (x * 60 + y) as u8);
    std::fs::write(
        dir.join("p.toml"),
        r#"
[nodes.source]
op = "load"
path = "in.pgm"

[nodes.bright]
op = "brighten"
inputs = { image = "source" }
amount = 100

[nodes.out]
op = "save"
inputs = { image = "bright" }
path = "out.png"
"#,
    )
    .unwrap();
    let (code, _, err) = run(mmpipe()
        .arg("--plugin-dir")
        .arg(&plugins)
        .arg("run")
        .arg(dir.join("p.toml")));
    assert_eq!(code, 0, "{err}");
    let px = read_image(&dir.join("out.png"));
    assert_eq!(px.data, [100.0, 160.0, 220.0, 255.0, 101.0, 161.0, 221.0, 255.0]);

    // The same operator through `apply`, found through MMPIPE_PLUGIN_PATH.
    let (code, _, err) = run(mmpipe()
        .env("MMPIPE_PLUGIN_PATH", &plugins)
        .args(["apply", "brighten", "--param", "amount=1", "--in"])
        .arg(dir.join("in.pgm"))
        .arg("--out")
        .arg(dir.join("apply.pgm")));
    assert_eq!(code, 0, "{err}");
    assert_eq!(read_image(&dir.join("apply.pgm")).data[0], 1.0);
}

#[test]
fn a_plugin_for_another_abi_major_is_refused_by_name() {
    let plugins = plugin_dir_with("future-abi", &["future_abi", "not_a_plugin"]);
    let (code, out, err) = run(mmpipe().arg("--plugin-dir").arg(&plugins).arg("plugins"));
    assert_eq!(code, 0, "{err}");
    let lib = plugins.join(format!(
        "{}future_abi{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    ));
    let expected = format!(
        "{}: built for plugin ABI 2.0, but this mmpipe speaks ABI 1.{}",
        lib.display(),
        mmpipe_plugin_api::abi::ABI_MINOR
    );
    assert!(err.contains(&expected), "warning names file and versions:\n{err}");
    assert!(out.contains(&expected), "`plugins` lists the refusal:\n{out}");
    assert!(
        out.contains("not_a_plugin") && out.contains("skipped, not an mmpipe plugin"),
        "{out}"
    );
}

#[test]
fn a_panicking_operator_is_an_error_and_other_outputs_stay_intact() {
    let plugins = plugin_dir_with("panicky", &["panicky"]);
    let dir = temp_dir("panicky-run");
    write_gray(&dir.join("in.pgm"), 5, 6, |x, y| (x + y) as u8);
    // A file left by an earlier run must survive a failed run untouched.
    std::fs::write(dir.join("b.png"), b"earlier output").unwrap();
    for op in ["explode", "panic_now"] {
        let pipeline = format!(
            r#"
[nodes.source]
op = "load"
path = "in.pgm"

[nodes.save_a]
op = "save"
inputs = {{ image = "source" }}
path = "a.png"

[nodes.boom]
op = "{op}"
inputs = {{ image = "source" }}

[nodes.save_b]
op = "save"
inputs = {{ image = "boom" }}
path = "b.png"
"#
        );
        std::fs::write(dir.join("p.toml"), pipeline).unwrap();
        let _ = std::fs::remove_file(dir.join("a.png"));
        let (code, _, err) = run(mmpipe()
            .arg("--plugin-dir")
            .arg(&plugins)
            .arg("run")
            .arg(dir.join("p.toml")));
        assert_eq!(code, 1, "a failed run exits with 1:\n{err}");
        assert!(
            err.contains(&format!(
                "node `boom` ({op}, plugin panicky) failed: panicked: deliberate test panic"
            )),
            "{err}"
        );
        assert_eq!(std::fs::read(dir.join("b.png")).unwrap(), b"earlier output");
        // `save_a` does not depend on `boom`: it runs whatever the schedule.
        assert_eq!(read_image(&dir.join("a.png")).data.len(), 30);
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains("mmpipe-tmp"))
            .collect();
        assert!(leftovers.is_empty(), "no temporary files left: {leftovers:?}");
    }
}

#[test]
fn scalars_tables_and_paths_cross_the_abi_both_ways() {
    let plugins = plugin_dir_with("values", &["values"]);
    let dir = temp_dir("values-run");
    write_gray(&dir.join("in.pgm"), 3, 2, |x, y| (10 * (x + 3 * y)) as u8);
    let (code, out, err) = run(mmpipe()
        .arg("--plugin-dir")
        .arg(&plugins)
        .args(["apply", "stats", "--json", "--in"])
        .arg(dir.join("in.pgm")));
    assert_eq!(code, 0, "{err}");
    let json: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(json["mean"], 25.0);
    assert_eq!(json["summary"]["value"], serde_json::json!([0, 50]));
    assert_eq!(json["corners"]["points"], serde_json::json!([[0, 0], [2, 1]]));

    // A scalar output feeding a scalar input.
    std::fs::write(
        dir.join("p.toml"),
        r#"
[nodes.source]
op = "load"
path = "in.pgm"

[nodes.stats]
op = "stats"
inputs = { image = "source" }

[nodes.scaled]
op = "scale"
inputs = { image = "source", factor = "stats.mean" }

[nodes.out]
op = "save"
inputs = { image = "scaled" }
path = "out.pgm"
"#,
    )
    .unwrap();
    let (code, _, err) = run(mmpipe()
        .arg("--plugin-dir")
        .arg(&plugins)
        .arg("run")
        .arg(dir.join("p.toml")));
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        read_image(&dir.join("out.pgm")).data,
        [0.0, 250.0, 255.0, 255.0, 255.0, 255.0]
    );

    // Connecting a table to a scalar input is a type error naming both ends.
    let text = std::fs::read_to_string(dir.join("p.toml"))
        .unwrap()
        .replace("stats.mean", "stats.summary");
    std::fs::write(dir.join("p.toml"), text).unwrap();
    let (code, _, err) = run(mmpipe()
        .arg("--plugin-dir")
        .arg(&plugins)
        .arg("validate")
        .arg(dir.join("p.toml")));
    assert_eq!(code, 2);
    let flat = err
        .split_whitespace()
        .filter(|w| *w != "│")
        .collect::<Vec<_>>()
        .join(" ");
    assert!(
        flat.contains("`stats.summary` (stats) produces table, but input `factor` of node `scaled` (scale) takes scalar"),
        "{err}"
    );
}

/// A release layout: the binary with a `plugins/` folder beside it.
#[test]
fn plugins_beside_the_binary_are_found() {
    let dir = temp_dir("release-layout");
    std::fs::create_dir_all(dir.join("plugins")).unwrap();
    let exe = dir.join("mmpipe");
    std::fs::copy(env!("CARGO_BIN_EXE_mmpipe"), &exe).unwrap();
    let lib = format!(
        "{}brighten{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    std::fs::copy(test_plugins().join(&lib), dir.join("plugins").join(&lib)).unwrap();
    let mut cmd = std::process::Command::new(&exe);
    cmd.env_remove("MMPIPE_PLUGIN_PATH").arg("plugins");
    let (code, out, err) = run(&mut cmd);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("brighten 0.1.0\n"), "{out}");
}

/// Runs a two-node pipeline `load in.pgm -> <op> -> save out.png` with the
/// given extra plugin folder; returns (exit code, stderr).
fn run_one_op(plugins: &std::path::Path, dir: &std::path::Path, node: &str) -> (i32, String) {
    write_gray(&dir.join("in.pgm"), 5, 3, |x, y| (x * 40 + y) as u8);
    let pipeline = format!(
        r#"
[nodes.source]
op = "load"
path = "in.pgm"

[nodes.op]
{node}
inputs = {{ image = "source" }}

[nodes.save]
op = "save"
inputs = {{ image = "op" }}
path = "out.png"
"#
    );
    std::fs::write(dir.join("p.toml"), pipeline).unwrap();
    let (code, _, err) = run(mmpipe()
        .arg("--plugin-dir")
        .arg(plugins)
        .arg("run")
        .arg(dir.join("p.toml")));
    (code, err)
}

#[test]
fn an_output_of_the_wrong_size_or_format_is_caught_at_its_node() {
    let plugins = plugin_dir_with("liar", &["liar"]);
    let dir = temp_dir("liar-run");
    let (code, err) = run_one_op(&plugins, &dir, r#"op = "wrong_size""#);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("node `op` (wrong_size, plugin liar)")
            && err.contains("produced a 6x3 image on output `image`, but its schema promises the size of input `image` (5x3)"),
        "{err}"
    );
    assert!(!dir.join("out.png").exists(), "nothing downstream ran");

    let (code, err) = run_one_op(&plugins, &dir, r#"op = "wrong_format""#);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains(
            "produced a grayf32 image on output `image`, but its schema promises gray8 (from input `image`)"
        ),
        "{err}"
    );
    assert!(!dir.join("out.png").exists());
}

#[test]
fn two_plugins_with_one_operator_need_the_pipeline_to_name_one() {
    let plugins = plugin_dir_with("twin", &["twin"]);
    let dir = temp_dir("twin-run");
    let (code, err) = run_one_op(&plugins, &dir, r#"op = "invert""#);
    assert_eq!(code, 2, "an ambiguous operator is a validation error:\n{err}");
    assert!(
        err.contains("operator `invert` is provided by more than one plugin")
            && err.contains("pointwise")
            && err.contains("twin")
            && err.contains("p.toml:"),
        "names both plugins and the place:\n{err}"
    );
    assert!(!dir.join("out.png").exists());

    let (code, err) = run_one_op(&plugins, &dir, "op = \"invert\"\nplugin = \"twin\"");
    assert_eq!(code, 0, "{err}");
    assert!(read_image(&dir.join("out.png")).data.iter().all(|&v| v == 7.0));

    let (code, err) = run_one_op(&plugins, &dir, "op = \"invert\"\nplugin = \"pointwise\"");
    assert_eq!(code, 0, "{err}");
    let out = read_image(&dir.join("out.png"));
    assert_eq!(out.data[0], 255.0, "the real complement of 0");
}

/// Loads the `abi-skew` plugin with a claimed minor version and struct size
/// deltas; returns (exit code of a run through it, stdout of `plugins`, stderr).
fn run_skewed(minor: u32, call: i64, host_api: i64, descriptor: i64) -> (i32, String, String) {
    let plugins = plugin_dir_with(
        &format!("abi-skew-{minor}-{call}-{host_api}-{descriptor}"),
        &["abi_skew"],
    );
    let dir = temp_dir(&format!("abi-skew-run-{minor}-{call}-{host_api}-{descriptor}"));
    let env = |cmd: &mut std::process::Command| {
        cmd.env("ABI_SKEW_MINOR", minor.to_string())
            .env("ABI_SKEW_CALL", call.to_string())
            .env("ABI_SKEW_HOST_API", host_api.to_string())
            .env("ABI_SKEW_DESCRIPTOR", descriptor.to_string());
    };
    let mut list = mmpipe();
    env(&mut list);
    let (_, listing, _) = run(list.arg("--plugin-dir").arg(&plugins).args(["plugins"]));
    write_gray(&dir.join("in.pgm"), 3, 2, |x, y| (x + 10 * y) as u8);
    std::fs::write(
        dir.join("p.toml"),
        "[nodes.a]\nop = \"load\"\npath = \"in.pgm\"\n\n[nodes.b]\nop = \"skew_copy\"\ninputs = { image = \"a\" }\n\n\
         [nodes.c]\nop = \"save\"\ninputs = { image = \"b\" }\npath = \"out.png\"\n",
    )
    .unwrap();
    let mut cmd = mmpipe();
    env(&mut cmd);
    let (code, _, err) = run(cmd
        .arg("--plugin-dir")
        .arg(&plugins)
        .arg("run")
        .arg(dir.join("p.toml")));
    if code == 0 {
        assert_eq!(
            read_image(&dir.join("out.png")).data,
            [0.0, 1.0, 2.0, 10.0, 11.0, 12.0]
        );
    }
    (code, listing, err)
}

#[test]
fn the_abi_compatibility_matrix_holds() {
    let host_minor = mmpipe_plugin_api::abi::ABI_MINOR;
    // Same minor, same sizes: the ordinary case.
    let (code, listing, err) = run_skewed(host_minor, 0, 0, 0);
    assert_eq!(code, 0, "{err}");
    assert!(
        listing.contains(&format!("ABI:        1.{host_minor} ")),
        "{listing}"
    );
    // A newer minor that grew no struct the host reads: loads and runs.
    let (code, listing, err) = run_skewed(host_minor + 1, 0, 0, 0);
    assert_eq!(code, 0, "{err}");
    assert!(
        listing.contains(&format!("ABI:        1.{} ", host_minor + 1)),
        "{listing}"
    );
    // An older build whose call and host-API structs are shorter: it reads
    // only the prefix it knows, so it loads and runs.
    let (code, _, err) = run_skewed(host_minor, -8, -8, 0);
    assert_eq!(code, 0, "{err}");
    // Builds for ABI 1.0 and 1.1: descriptors without the 1.2 parameter
    // check (a zero word there), schemas without its fields: they load, are
    // validated by the schema alone, and run.
    for minor in [0, 1] {
        let (code, listing, err) = run_skewed(minor, 0, 0, 0);
        assert_eq!(code, 0, "ABI 1.{minor}: {err}");
        assert!(listing.contains(&format!("ABI:        1.{minor} ")), "{listing}");
    }
    // A newer minor that expects longer structs than this host hands out:
    // refused with the advice to upgrade, and the pipeline does not run.
    for (call, host_api) in [(8, 0), (0, 8)] {
        let (code, listing, err) = run_skewed(host_minor + 1, call, host_api, 0);
        assert_eq!(code, 2, "{err}");
        assert!(
            err.contains("built for a newer mmpipe") && err.contains("upgrade mmpipe"),
            "{err}"
        );
        assert!(listing.contains("built for a newer mmpipe"), "{listing}");
        assert!(err.contains("skew_copy"), "the unknown operator is named:\n{err}");
    }
    // Operator descriptors shorter than ABI 1.0's: a broken header, refused.
    let (code, _, err) = run_skewed(host_minor, 0, 0, -8);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("operator descriptors are"), "{err}");
}

#[test]
fn a_library_with_the_entry_symbol_but_not_the_magic_is_refused_by_name() {
    let plugins = plugin_dir_with("abi-skew-magic", &["abi_skew"]);
    let (code, out, err) = run(mmpipe()
        .env("ABI_SKEW_BAD_MAGIC", "1")
        .arg("--plugin-dir")
        .arg(&plugins)
        .arg("plugins"));
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("abi_skew") && !out.contains("skew_copy"), "{out}");
    assert!(err.to_lowercase().contains("magic"), "{err}");
}

/// Issue 14: an operator of a shipped plugin that is not loaded (here
/// `load`, which `--input` adds, without the io plugin) is named with the
/// plugin that provides it, the crate that builds it, and where plugins
/// were searched.
#[test]
fn issue_14_a_missing_shipped_plugin_is_named_with_where_plugins_were_searched() {
    let dir = temp_dir("missing-io");
    let exe = dir.join("mmpipe");
    std::fs::copy(env!("CARGO_BIN_EXE_mmpipe"), &exe).unwrap();
    let shipped = std::path::Path::new(env!("CARGO_BIN_EXE_mmpipe"))
        .parent()
        .unwrap()
        .join("deps");
    let plugins = dir.join("plugins");
    std::fs::create_dir_all(&plugins).unwrap();
    for name in ["mmpipe_synth", "mmpipe_filters", "mmpipe_morphology"] {
        let lib = format!(
            "{}{name}{}",
            std::env::consts::DLL_PREFIX,
            std::env::consts::DLL_SUFFIX
        );
        std::fs::copy(shipped.join(&lib), plugins.join(&lib)).unwrap();
    }
    write_gray(&dir.join("in.pgm"), 4, 4, |x, y| (x * y) as u8);
    let mut cmd = std::process::Command::new(&exe);
    cmd.env_remove("MMPIPE_PLUGIN_PATH")
        .env("NO_COLOR", "1")
        .current_dir(crate::support::repo())
        .args(["validate", "pipelines/smooth-erode-dilate.toml", "--input"])
        .arg(format!("image={}", dir.join("in.pgm").display()));
    let (code, _, err) = run(&mut cmd);
    assert_eq!(code, 2, "{err}");
    let flat = err
        .split_whitespace()
        .filter(|w| *w != "│")
        .collect::<Vec<_>>()
        .join(" ");
    assert!(flat.contains("unknown operator `load`"), "{err}");
    assert!(flat.contains("mmpipe's `io` plugin"), "names the plugin:\n{err}");
    assert!(flat.contains("mmpipe-io"), "names the crate:\n{err}");
    // The help is wrapped to the terminal's width, possibly inside a path.
    let squashed: String = err.chars().filter(|c| !c.is_whitespace() && *c != '│').collect();
    assert!(
        squashed.contains(&plugins.display().to_string()),
        "says where it looked:\n{err}"
    );
}
