//! Helpers shared by the integration tests.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The `mmpipe` binary under test, with a clean environment: no colour, no
/// extra plugin path, run from the repository root.
pub fn mmpipe() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_mmpipe"));
    cmd.current_dir(repo())
        .env("NO_COLOR", "1")
        .env_remove("MMPIPE_PLUGIN_PATH");
    cmd
}

/// Runs a command and returns (exit code, stdout, stderr).
pub fn run(cmd: &mut Command) -> (i32, String, String) {
    let Output {
        status,
        stdout,
        stderr,
    } = cmd.output().expect("mmpipe runs");
    (
        status.code().unwrap_or(-1),
        String::from_utf8_lossy(&stdout).into_owned(),
        String::from_utf8_lossy(&stderr).into_owned(),
    )
}

/// The shared data folder beside the repository, or `None` after saying,
/// where the default test output shows it, that `test` checks nothing.
///
/// `MMPIPE_SHARED_DIR` names another folder (the test of that warning
/// points it at one that does not exist).
pub fn shared(test: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("MMPIPE_SHARED_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("../shared"));
    if dir.join("fixtures/cases.json").is_file() {
        Some(dir)
    } else {
        mmpipe_plugin_api::testing::missing_data(test, &dir);
        None
    }
}

/// A fresh, empty folder for one test.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mmpipe-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// The test plugins of `tests/plugins` (a separate workspace, the way a
/// third party builds a plugin), built once per test run. Returns the folder
/// holding their libraries.
pub fn test_plugins() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let target = repo().join("target/test-plugins");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        // Captured, so that cargo's progress does not land in the middle of
        // the test log; shown only when the build fails.
        let out = Command::new(cargo)
            .args(["build", "--offline", "--quiet", "--manifest-path"])
            .arg(repo().join("tests/plugins/Cargo.toml"))
            .arg("--target-dir")
            .arg(&target)
            .env_remove("RUSTFLAGS")
            .output()
            .expect("cargo runs");
        assert!(
            out.status.success(),
            "building tests/plugins failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        target.join("debug")
    })
}

/// A folder holding only some of the test plugins' libraries.
pub fn plugin_dir_with(name: &str, libs: &[&str]) -> PathBuf {
    let dir = temp_dir(name);
    for lib in libs {
        let file = format!(
            "{}{lib}{}",
            std::env::consts::DLL_PREFIX,
            std::env::consts::DLL_SUFFIX
        );
        std::fs::copy(test_plugins().join(&file), dir.join(&file)).expect("copy plugin");
    }
    dir
}

/// A decoded image: width, height and pixels as f64, plus its format name.
#[derive(Debug, Clone, PartialEq)]
pub struct Pixels {
    pub format: &'static str,
    pub width: usize,
    pub height: usize,
    pub data: Vec<f64>,
}

/// Reads a PNG (8 or 16-bit grey) or a 2-D `.npy` (`<f4`, `<f8`, `|u1`).
pub fn read_image(path: &Path) -> Pixels {
    if path.extension().is_some_and(|e| e == "npy") {
        return read_npy(path);
    }
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let (width, height) = (img.width() as usize, img.height() as usize);
    match img {
        image::DynamicImage::ImageLuma8(i) => Pixels {
            format: "gray8",
            width,
            height,
            data: i.into_raw().into_iter().map(f64::from).collect(),
        },
        image::DynamicImage::ImageLuma16(i) => Pixels {
            format: "gray16",
            width,
            height,
            data: i.into_raw().into_iter().map(f64::from).collect(),
        },
        other => Pixels {
            format: "gray8",
            width,
            height,
            data: other.to_luma8().into_raw().into_iter().map(f64::from).collect(),
        },
    }
}

fn read_npy(path: &Path) -> Pixels {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..6], b"\x93NUMPY", "{}: not an npy file", path.display());
    let (header_len, start) = if bytes[6] == 1 {
        (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10)
    } else {
        (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        )
    };
    let header = std::str::from_utf8(&bytes[start..start + header_len]).unwrap();
    let body = &bytes[start + header_len..];
    let shape_text = header.split("'shape':").nth(1).unwrap();
    let dims: Vec<usize> = shape_text
        .trim_start()
        .trim_start_matches('(')
        .split(')')
        .next()
        .unwrap()
        .split(',')
        .filter_map(|d| d.trim().parse().ok())
        .collect();
    let (height, width) = (dims[0], dims[1]);
    let (format, data): (&'static str, Vec<f64>) = if header.contains("<f4") {
        (
            "grayf32",
            body.chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64)
                .collect(),
        )
    } else if header.contains("<f8") {
        (
            "grayf64",
            body.chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                .collect(),
        )
    } else if header.contains("|u1") {
        ("gray8", body.iter().map(|&b| f64::from(b)).collect())
    } else {
        panic!("{}: unsupported dtype in {header}", path.display())
    };
    assert_eq!(data.len(), width * height, "{}: truncated", path.display());
    Pixels {
        format,
        width,
        height,
        data,
    }
}

/// A digest of an image file for snapshots: format, size, hash of the
/// pixels, and min/max/mean rounded so float noise cannot flip them.
pub fn digest(path: &Path) -> String {
    use sha2::Digest as _;
    let px = read_image(path);
    let mut hasher = sha2::Sha256::new();
    for v in &px.data {
        hasher.update(v.to_le_bytes());
    }
    let hash = hasher.finalize();
    let hex: String = hash.iter().take(12).map(|b| format!("{b:02x}")).collect();
    let min = px.data.iter().copied().fold(f64::INFINITY, f64::min);
    let max = px.data.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mean = px.data.iter().sum::<f64>() / px.data.len().max(1) as f64;
    format!(
        "{} {}x{} sha256:{hex} min={min:.3} max={max:.3} mean={mean:.3}",
        px.format, px.width, px.height
    )
}
