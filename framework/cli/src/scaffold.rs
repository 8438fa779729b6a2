//! `mmpipe new-plugin NAME`: a plugin crate that builds, has a test, and
//! loads — the starting point docs/plugin-guide.md walks through.

use std::path::{Path, PathBuf};

/// The plugin API crate this binary was built with, for the new crate's
/// path dependency (the API is not published to a registry).
pub fn default_api_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("framework/plugin-api")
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
        Err(format!("`{name}` is not a plugin name: use lowercase letters, digits, `_` and `-`, starting with a letter"))
    }
}

/// Writes the crate `dir/NAME` (refusing to overwrite anything).
pub fn new_plugin(name: &str, dir: &Path, api: &Path) -> Result<PathBuf, String> {
    check_name(name)?;
    let root = dir.join(name);
    if root.exists() {
        return Err(format!("{} already exists", root.display()));
    }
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
    let api = api.canonicalize().unwrap_or_else(|_| api.to_path_buf());
    let cargo = format!(
        r#"[package]
name = "{name}"
version = "0.1.0"
edition = "2021"
publish = false

# A standalone crate, not part of any workspace.
[workspace]

[lib]
# cdylib: the library mmpipe loads; rlib: for the unit tests.
crate-type = ["cdylib", "rlib"]

[dependencies]
mmpipe-plugin-api = {{ path = {api:?} }}
"#,
        api = api.display().to_string()
    );
    let lib = format!(
        r#"//! The `{op}` operator: an mmpipe plugin.
//!
//! Build with `cargo build --release`, then
//! `mmpipe --plugin-dir target/release inspect {op}`.

use mmpipe_plugin_api::{{AnyImage, OpError, OpSchema, Operator, ParamSpec, PixelFormat, PortSpec, RunContext}};

/// Inverts an 8-bit image and adds an offset, saturating: replace with your own kernel.
pub struct {type_name};

impl Operator for {type_name} {{
    fn schema(&self) -> OpSchema {{
        OpSchema::new("{op}", "Inverts an 8-bit image, plus an offset")
            .description("out = clamp(255 - in + offset, 0, 255), pixel by pixel.")
            .input(PortSpec::image("image", &[PixelFormat::Gray8]).doc("The input image."))
            .output(PortSpec::image("image", &[PixelFormat::Gray8]).doc("The result."))
            .param(ParamSpec::int("offset", Some(-255), Some(255)).default(0).unit("grey level").doc("Added after inverting."))
    }}

    fn run(&self, ctx: &RunContext<'_>) -> Result<(), OpError> {{
        let AnyImage::Gray8(src) = ctx.image("image")? else {{
            return Err(OpError::unsupported_format("image", ctx.image("image")?.format()));
        }};
        let offset = ctx.i64("offset")?;
        let mut out = ctx.alloc::<u8>("image", src.width(), src.height())?;
        out.par_rows(ctx, |y, row| {{
            for (o, &p) in row.iter_mut().zip(src.row(y)) {{
                *o = (255 - i64::from(p) + offset).clamp(0, 255) as u8;
            }}
        }})
    }}
}}

mmpipe_plugin_api::export_plugin! {{
    name: "{name}",
    version: env!("CARGO_PKG_VERSION"),
    operators: [{type_name}],
}}

#[cfg(test)]
mod tests {{
    use super::*;
    use mmpipe_plugin_api::{{testing, Image, Value}};

    #[test]
    fn inverts_and_offsets() {{
        let input = Image::<u8>::from_vec(3, 1, vec![0, 100, 255]);
        let out = testing::run(&{type_name}, &[("image", input.into())], &[("offset", Value::Int(10))]).unwrap();
        assert_eq!(out.image("image").as_gray8().unwrap().pixels(), &[255, 165, 10]);
    }}
}}
"#
    );
    let readme = format!(
        "# {name}\n\nAn mmpipe operator plugin (`{op}`).\n\n```sh\ncargo test\ncargo build --release\nmmpipe --plugin-dir target/release inspect {op}\nmmpipe --plugin-dir target/release apply {op} --in in.png --param offset=10 --out out.png\n```\n"
    );
    std::fs::create_dir_all(root.join("src"))
        .map_err(|e| format!("cannot create {}: {e}", root.display()))?;
    for (path, text) in [
        ("Cargo.toml", cargo),
        ("src/lib.rs", lib),
        ("README.md", readme),
        (".gitignore", "/target\n".to_string()),
    ] {
        std::fs::write(root.join(path), text).map_err(|e| format!("cannot write {path}: {e}"))?;
    }
    Ok(root)
}
