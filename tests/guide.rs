//! docs/plugin-guide.md, followed word for word.
//!
//! The guide's file blocks (```` ```rust src/lib.rs ````) are written into a
//! fresh crate in a temporary folder outside the workspace, beside a link
//! called `mmpipe` to this checkout (where the guide's `../mmpipe` paths
//! point), with a target folder of its own — so a dependency the guide
//! forgets fails here, however much an earlier build left in `target/`.
//! Then every command of the guide's `sh` blocks runs in order in the crate
//! (blocks marked `sh ignore` are not run), each expected to succeed unless
//! its line ends in `# exit code N`, and each `text output` block is compared
//! with what the command before it printed (`...` stands for anything).
//! Finally `mmpipe new-plugin` must write the same files, and its crate for
//! another name must build, pass its tests and load.

use crate::support::{repo, run, temp_dir};
use std::path::Path;
use std::process::Command;

/// A fenced block: its info string and its lines.
struct Block {
    info: String,
    text: String,
}

fn blocks(markdown: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut open: Option<Block> = None;
    for line in markdown.lines() {
        match &mut open {
            None => {
                if let Some(info) = line.strip_prefix("```") {
                    open = Some(Block {
                        info: info.trim().to_string(),
                        text: String::new(),
                    });
                }
            }
            Some(block) => {
                if line == "```" {
                    out.push(open.take().expect("an open block"));
                } else {
                    block.text.push_str(line);
                    block.text.push('\n');
                }
            }
        }
    }
    assert!(open.is_none(), "the guide ends inside a code block");
    out
}

/// The path a block is a file of: the second word of its info string.
fn file_path(block: &Block) -> Option<&str> {
    let mut words = block.info.split_whitespace();
    words.next()?;
    words.next().filter(|p| p.contains(['/', '.']))
}

/// Runs one of the guide's commands in `dir`, as a shell would, with the
/// `mmpipe` under test first on the `PATH`.
fn shell(dir: &Path, line: &str) -> (i32, String, String) {
    let bin = Path::new(env!("CARGO_BIN_EXE_mmpipe"))
        .parent()
        .expect("a folder");
    let path = std::env::join_paths(std::iter::once(bin.to_path_buf()).chain(std::env::split_paths(
        &std::env::var_os("PATH").unwrap_or_default(),
    )))
    .expect("a PATH");
    let mut cmd = Command::new("sh");
    cmd.arg("-c")
        .arg(line)
        .current_dir(dir)
        .env("PATH", path)
        .env("NO_COLOR", "1");
    // The guide's own cargo environment: its crate's own target folder, the
    // dependency versions already downloaded (see `pin_versions`), no
    // snapshot settings inherited from whoever runs this test.
    cmd.env("CARGO_NET_OFFLINE", "true")
        .env_remove("CARGO_TARGET_DIR")
        .env_remove("RUSTFLAGS")
        .env_remove("MMPIPE_PLUGIN_PATH");
    for (key, _) in std::env::vars_os() {
        if key.to_string_lossy().starts_with("INSTA_") {
            cmd.env_remove(&key);
        }
    }
    run(&mut cmd)
}

/// A crate outside the workspace resolves its dependencies afresh; starting
/// from the workspace's lock file it takes the versions the workspace uses,
/// which are already downloaded, so the test needs no network.
fn pin_versions(crate_dir: &Path) {
    std::fs::copy(repo().join("Cargo.lock"), crate_dir.join("Cargo.lock")).expect("copy Cargo.lock");
}

/// Whether `actual` is what the guide shows, line by line (trailing spaces
/// ignored; `...` in a line of the guide matches any text).
fn matches_output(expected: &str, actual: &str) -> bool {
    let expected: Vec<&str> = expected.lines().map(str::trim_end).collect();
    let actual: Vec<&str> = actual.lines().map(str::trim_end).collect();
    expected.len() == actual.len() && expected.iter().zip(&actual).all(|(e, a)| line_matches(e, a))
}

fn line_matches(expected: &str, actual: &str) -> bool {
    let parts: Vec<&str> = expected.split("...").collect();
    let [first, middle @ .., last] = parts.as_slice() else {
        return expected == actual;
    };
    if parts.len() == 1 {
        return expected == actual;
    }
    if actual.len() < first.len() + last.len() || !actual.starts_with(first) || !actual.ends_with(last) {
        return false;
    }
    let mut rest = &actual[first.len()..actual.len() - last.len()];
    for part in middle {
        match rest.find(part) {
            Some(at) => rest = &rest[at + part.len()..],
            None => return false,
        }
    }
    true
}

fn write_files(root: &Path, files: &[(String, String)]) {
    for (path, text) in files {
        let file = root.join(path);
        std::fs::create_dir_all(file.parent().expect("a parent")).expect("create folder");
        std::fs::write(&file, text).expect("write file");
    }
}

/// Every file under `root` except the target folder and the lock file, by
/// path relative to `root`.
fn crate_files(root: &Path) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).expect("read folder") {
            let path = entry.expect("an entry").path();
            let rel = path
                .strip_prefix(root)
                .expect("below root")
                .to_string_lossy()
                .into_owned();
            if rel == "target" || rel == "Cargo.lock" || rel == "out" || rel.starts_with("tests/snapshots") {
                continue;
            }
            if path.is_dir() {
                stack.push(path);
            } else {
                out.push((rel, std::fs::read_to_string(&path).expect("a text file")));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn issue_14_the_plugin_guide_works_word_for_word() {
    let guide = std::fs::read_to_string(repo().join("docs/plugin-guide.md")).expect("the guide");
    let blocks = blocks(&guide);
    let files: Vec<(String, String)> = blocks
        .iter()
        .filter_map(|b| file_path(b).map(|p| (p.to_string(), b.text.clone())))
        .collect();
    assert!(
        files.iter().any(|(p, _)| p == "src/lib.rs"),
        "the guide shows the operator"
    );

    let top = temp_dir("guide");
    #[cfg(unix)]
    std::os::unix::fs::symlink(repo(), top.join("mmpipe")).expect("link the checkout");
    let root = top.join("toggle-contrast");
    write_files(&root, &files);
    pin_versions(&root);

    // The commands, in order; an output block checks the command before it.
    let mut last: Option<(String, String)> = None;
    let mut ran = 0;
    for block in &blocks {
        let mut words = block.info.split_whitespace();
        match (words.next(), words.next()) {
            (Some("sh"), None) => {
                for line in block
                    .text
                    .lines()
                    .map(str::trim)
                    .filter(|l| !l.is_empty() && !l.starts_with('#'))
                {
                    let (command, expected) = match line.split_once("# exit code ") {
                        Some((c, code)) => (c.trim(), code.trim().parse::<i32>().expect("an exit code")),
                        None => (line, 0),
                    };
                    let (code, out, err) = shell(&root, command);
                    assert_eq!(
                        code, expected,
                        "`{command}` in the guide exited with {code}:\n{out}\n{err}"
                    );
                    ran += 1;
                    last = Some((command.to_string(), if out.is_empty() { err } else { out }));
                }
            }
            (Some("text"), Some("output")) => {
                let (command, printed) = last.take().expect("an output block follows a command");
                assert!(
                    matches_output(&block.text, &printed),
                    "the guide shows for `{command}`:\n{}\nbut it printed:\n{printed}",
                    block.text
                );
            }
            _ => {}
        }
    }
    assert!(ran >= 8, "the guide's commands ran ({ran})");
    assert!(
        root.join("out/toggle-contrast/sharpened.png").is_file(),
        "the guide's run writes its output"
    );
    assert!(
        std::fs::read_dir(root.join("tests/snapshots"))
            .expect("snapshots were accepted")
            .count()
            >= 2,
        "one snapshot per test"
    );

    // `mmpipe new-plugin` writes the guide's crate ...
    let scaffolds = top.join("scaffolds");
    std::fs::create_dir_all(&scaffolds).expect("a folder");
    let new_plugin = |name: &str| {
        run(crate::support::mmpipe()
            .args(["new-plugin", name, "--dir"])
            .arg(&scaffolds)
            .arg("--mmpipe")
            .arg(top.join("mmpipe")))
    };
    let (code, out, err) = new_plugin("toggle-contrast");
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("created"), "{out}");
    let checkout = format!("\"{}/", repo().canonicalize().expect("the checkout").display());
    let scaffolded: Vec<(String, String)> = crate_files(&scaffolds.join("toggle-contrast"))
        .into_iter()
        .map(|(p, t)| (p, t.replace(&checkout, "\"../mmpipe/")))
        .collect();
    let mut expected = files.clone();
    expected.sort();
    assert_eq!(
        scaffolded, expected,
        "`mmpipe new-plugin` writes the guide's files"
    );

    // ... and, for another name, a crate that passes its tests and loads
    // (built in the guide crate's target folder, whose dependencies are
    // already compiled).
    let (code, _, err) = new_plugin("edge-boost");
    assert_eq!(code, 0, "{err}");
    let edge = scaffolds.join("edge-boost");
    pin_versions(&edge);
    let target = root.join("target");
    let in_target = |line: &str| shell(&edge, &format!("CARGO_TARGET_DIR={} {line}", target.display()));
    let (code, out, err) = in_target("INSTA_UPDATE=always cargo test");
    assert_eq!(code, 0, "the scaffold's tests:\n{out}\n{err}");
    // `cargo test` leaves the plugin's library in the target's `deps/`,
    // where the snapshot tests found it.
    let deps = target.join("debug/deps");
    let (code, out, err) = in_target(&format!(
        "mmpipe --plugin-dir {} inspect edge_boost",
        deps.display()
    ));
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("edge_boost — "), "{out}");
    let (code, _, err) = new_plugin("edge-boost");
    assert_eq!(code, 2, "refuses to overwrite");
    assert!(err.contains("already exists"), "{err}");
    let _ = std::fs::remove_dir_all(&top);
}
