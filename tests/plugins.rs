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
        "{}: built for plugin ABI 2.0, but this mmpipe speaks ABI 1.0",
        lib.display()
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
fn the_plugin_guide_shows_the_tested_plugin() {
    let guide = std::fs::read_to_string(crate::support::repo().join("docs/plugin-guide.md")).unwrap();
    let source =
        std::fs::read_to_string(crate::support::repo().join("tests/plugins/brighten/src/lib.rs")).unwrap();
    assert!(
        guide.contains(source.trim()),
        "docs/plugin-guide.md must quote tests/plugins/brighten/src/lib.rs verbatim"
    );
    let _ = test_plugins();
}
