//! `mmpipe new-plugin NAME`: the crate of docs/plugin-guide.md, named NAME.
//!
//! The scaffold has no template of its own: it is the guide. Every code
//! block of the guide whose info string names a file (```` ```rust src/lib.rs ````)
//! is one file of the crate, and the scaffold writes those blocks with the
//! guide's names (`toggle-contrast`, `toggle_contrast`, `ToggleContrast`)
//! replaced by NAME's and the guide's `../mmpipe` paths by the checkout's.
//! So the guide and the scaffold cannot drift apart, and the test that
//! follows the guide word for word tests both.

use std::path::{Path, PathBuf};

/// The plugin guide, whose file blocks are the scaffold.
const GUIDE: &str = include_str!("../../../docs/plugin-guide.md");

/// The guide's crate name, operator name and type name.
const GUIDE_NAMES: [&str; 3] = ["toggle-contrast", "toggle_contrast", "ToggleContrast"];

/// The mmpipe checkout this binary was built from, which the new crate's
/// path dependencies point into (the crates are not published to a
/// registry).
pub fn default_checkout() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The files of a markdown text: `(path, contents)` of every fenced block
/// whose info string has a second word, the path (```` ```toml Cargo.toml ````).
pub fn file_blocks(markdown: &str) -> Vec<(String, String)> {
    let mut files = Vec::new();
    let mut open: Option<(String, String)> = None;
    for line in markdown.lines() {
        match &mut open {
            None => {
                if let Some(info) = line.strip_prefix("```") {
                    let mut words = info.split_whitespace();
                    if let (Some(_lang), Some(path)) = (words.next(), words.next()) {
                        if path.contains(['/', '.']) {
                            open = Some((path.to_string(), String::new()));
                        }
                    }
                }
            }
            Some((path, text)) => {
                if line == "```" {
                    files.push((std::mem::take(path), std::mem::take(text)));
                    open = None;
                } else {
                    text.push_str(line);
                    text.push('\n');
                }
            }
        }
    }
    files
}

fn check_name(name: &str) -> Result<(), String> {
    let ok = !name.is_empty()
        && name.chars().next().is_some_and(|c| c.is_ascii_lowercase())
        && name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_' || c == '-');
    if ok {
        Ok(())
    } else {
        Err(format!(
            "`{name}` is not a plugin name: use lowercase letters, digits, `_` and `-`, starting with a letter"
        ))
    }
}

/// NAME as a crate name, an operator name and a type name.
fn names(name: &str) -> [String; 3] {
    let op = name.replace('-', "_");
    let type_name: String = op
        .split('_')
        .map(|w| {
            let mut c = w.chars();
            c.next()
                .map(|f| f.to_ascii_uppercase().to_string() + c.as_str())
                .unwrap_or_default()
        })
        .collect();
    [name.to_string(), op, type_name]
}

/// The guide's crate for NAME, depending on the checkout at `mmpipe`:
/// `(path, contents)` of every file.
pub fn plugin_files(name: &str, mmpipe: &Path) -> Vec<(String, String)> {
    let names = names(name);
    let rename = |text: &str| {
        GUIDE_NAMES
            .iter()
            .zip(&names)
            .fold(text.to_string(), |t, (from, to)| t.replace(from, to))
    };
    let checkout = format!("\"{}/", mmpipe.display());
    file_blocks(GUIDE)
        .into_iter()
        .map(|(path, text)| (rename(&path), rename(&text).replace("\"../mmpipe/", &checkout)))
        .collect()
}

/// Writes the crate `dir/NAME` (refusing to overwrite anything).
pub fn new_plugin(name: &str, dir: &Path, mmpipe: &Path) -> Result<PathBuf, String> {
    check_name(name)?;
    let root = dir.join(name);
    if root.exists() {
        return Err(format!("{} already exists", root.display()));
    }
    let mmpipe = mmpipe.canonicalize().unwrap_or_else(|_| mmpipe.to_path_buf());
    for (path, text) in plugin_files(name, &mmpipe) {
        let file = root.join(&path);
        if let Some(parent) = file.parent() {
            std::fs::create_dir_all(parent)
                .map_err(|e| format!("cannot create {}: {e}", parent.display()))?;
        }
        std::fs::write(&file, text).map_err(|e| format!("cannot write {}: {e}", file.display()))?;
    }
    Ok(root)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_guide_holds_a_whole_crate() {
        let files: Vec<String> = file_blocks(GUIDE).into_iter().map(|(p, _)| p).collect();
        for expected in [
            "Cargo.toml",
            "src/lib.rs",
            "pipelines/toggle-contrast.toml",
            "tests/pipelines.rs",
        ] {
            assert!(files.iter().any(|f| f == expected), "{expected} in {files:?}");
        }
    }

    #[test]
    fn the_scaffold_is_the_guide_renamed() {
        let files = plugin_files("edge-boost", Path::new("/src/mmpipe"));
        let all: String = files.iter().map(|(p, t)| format!("{p}\n{t}")).collect();
        assert!(all.contains("pipelines/edge-boost.toml"));
        assert!(all.contains("pub struct EdgeBoost;"));
        assert!(all.contains("\"edge_boost\""));
        assert!(all.contains("path = \"/src/mmpipe/framework/plugin-api\""));
        for old in GUIDE_NAMES {
            assert!(!all.contains(old), "`{old}` left in the scaffold");
        }
        assert!(!all.contains("../mmpipe"));
    }

    #[test]
    fn names_follow_rust_conventions() {
        assert_eq!(names("my-op_2"), ["my-op_2", "my_op_2", "MyOp2"]);
        assert!(check_name("Bad").is_err());
        assert!(check_name("9lives").is_err());
    }
}
