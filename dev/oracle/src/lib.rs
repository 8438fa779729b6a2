//! # mmpipe-oracle
//!
//! What every plugin's oracle test needs, in one place: the fixtures of
//! `shared/fixtures` (expected outputs computed independently with numpy and
//! scipy, listed in `cases.json`), the readers for the files they name (PNG
//! through `image`, 2-D `.npy` arrays with the io plugin's reader, the one
//! the `load` operator uses: [`npy`]), a case's parameters as operator
//! [`Value`]s, and the `exact` / `abs` comparison rules for images.
//!
//! The fixtures are third-party data that lives beside the repository, not
//! in it; [`Fixtures::open`] says loudly when they are missing and returns
//! `None`, so that a plugin's test skips only its fixture cases and the rest
//! of the suite still runs. A dev-dependency of the plugin crates: plugin
//! authors' own crates never need it.

use mmpipe_plugin_api::{Image, OwnedImage, Value};
use serde_json::Value as Json;
use std::path::{Path, PathBuf};

/// Where the fixtures are: `shared/fixtures` beside the repository (this
/// crate, like every plugin crate, sits two folders below the root).
const FIXTURES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/fixtures");

/// The oracle fixtures: their folder and the cases of `cases.json`.
#[derive(Debug)]
pub struct Fixtures {
    dir: PathBuf,
    cases: Vec<Json>,
}

impl Fixtures {
    /// Reads `cases.json`. When the fixtures are missing, says that the
    /// test named `skipped` checks nothing
    /// ([`mmpipe_plugin_api::testing::missing_data`]) and returns `None`. Panics when `cases.json` is there but malformed: that is a
    /// broken checkout, not a missing one.
    pub fn open(skipped: &str) -> Option<Fixtures> {
        Self::open_in(Path::new(FIXTURES), skipped)
    }

    /// [`Fixtures::open`] for the fixtures in `dir`.
    pub fn open_in(dir: &Path, skipped: &str) -> Option<Fixtures> {
        let found = Self::read(dir);
        if found.is_none() {
            mmpipe_plugin_api::testing::missing_data(skipped, dir);
        }
        found
    }

    /// The fixtures in `dir`, or `None` when its `cases.json` is missing
    /// (without saying so: [`Fixtures::open_in`] does).
    fn read(dir: &Path) -> Option<Fixtures> {
        let text = std::fs::read_to_string(dir.join("cases.json")).ok()?;
        let mut doc: Json = serde_json::from_str(&text).expect("cases.json is valid JSON");
        let Json::Array(cases) = doc["cases"].take() else {
            panic!("cases.json has a `cases` list");
        };
        Some(Fixtures {
            dir: dir.to_path_buf(),
            cases,
        })
    }

    /// Every case, in file order.
    pub fn cases(&self) -> &[Json] {
        &self.cases
    }

    /// The path of a file a case names, relative to the fixtures.
    pub fn path(&self, file: &str) -> PathBuf {
        self.dir.join(file)
    }

    /// The file a case gives for input `port` (`case.inputs.<port>`).
    pub fn input_path(&self, case: &Json, port: &str) -> Result<PathBuf, String> {
        let file = case["inputs"][port]
            .as_str()
            .ok_or_else(|| format!("no input `{port}`"))?;
        Ok(self.path(file))
    }

    /// The file a case gives as its expected output (`case.expected`).
    pub fn expected_path(&self, case: &Json) -> Result<PathBuf, String> {
        Ok(self.path(case["expected"].as_str().ok_or("no expected file")?))
    }
}

/// A case's `id`, for messages.
pub fn case_id(case: &Json) -> &str {
    case["id"].as_str().unwrap_or("<no id>")
}

/// An image's size and its pixels as `f64`, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `width × height` values.
    pub data: Vec<f64>,
}

impl Grid {
    /// The pixels of an operator's output.
    pub fn of(img: &OwnedImage) -> Grid {
        fn grid<T: Copy + Into<f64>>(w: usize, h: usize, pixels: &[T]) -> Grid {
            Grid {
                width: w,
                height: h,
                data: pixels.iter().map(|&p| p.into()).collect(),
            }
        }
        match img {
            OwnedImage::Gray8(i) => grid(i.width(), i.height(), i.pixels()),
            OwnedImage::Gray16(i) => grid(i.width(), i.height(), i.pixels()),
            OwnedImage::GrayF32(i) => grid(i.width(), i.height(), i.pixels()),
        }
    }
}

/// A PNG (or any format `image` decodes) as 8-bit grey.
pub fn load_png(path: &Path) -> Result<Image<u8>, String> {
    let img = image::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let g = img.to_luma8();
    let (w, h) = g.dimensions();
    Ok(Image::from_vec(w as usize, h as usize, g.into_raw()))
}

// The `.npy` reader of the `load` operator, compiled in from the io
// plugin's source (it needs only std). Not a dependency on the plugin
// crate: every plugin exports the same unmangled entry symbol, so the io
// plugin linked into another plugin's test binary would clash with that
// plugin's own entry. Public so that a test reads arrays exactly as `load`
// does.
#[path = "../../../plugins/io/src/npy.rs"]
pub mod npy;

/// A fixture `.npy` array (2-D, C order; the fixtures hold `<f4` and `<f8`),
/// read by the `load` operator's own reader, values exact.
pub fn load_npy(path: &Path) -> Result<Grid, String> {
    let (header, data) = npy::read_file(path)?;
    Ok(Grid {
        width: header.width,
        height: header.height,
        data: data.to_f64(),
    })
}

/// An input image: a `.npy` array as grayf32, anything else as gray8.
pub fn load_input(path: &Path) -> Result<OwnedImage, String> {
    if path.extension().is_some_and(|e| e == "npy") {
        let g = load_npy(path)?;
        let pixels = g.data.iter().map(|&v| v as f32).collect();
        Ok(Image::from_vec(g.width, g.height, pixels).into())
    } else {
        Ok(load_png(path)?.into())
    }
}

/// An expected image: a `.npy` array, or a PNG's 8-bit grey levels.
pub fn load_expected(path: &Path) -> Result<Grid, String> {
    if path.extension().is_some_and(|e| e == "npy") {
        load_npy(path)
    } else {
        Ok(Grid::of(&load_png(path)?.into()))
    }
}

/// A case's `params`, as operator parameters (converted as the host
/// converts JSON parameter values: integers stay integers, objects keep
/// their order, `null` is refused).
pub fn params(case: &Json) -> Result<Vec<(String, Value)>, String> {
    case["params"]
        .as_object()
        .ok_or("no params")?
        .iter()
        .map(|(k, v)| {
            Ok((
                k.clone(),
                json_to_value(v).map_err(|e| format!("parameter `{k}`: {e}"))?,
            ))
        })
        .collect()
}

/// One JSON value as an operator [`Value`].
fn json_to_value(json: &Json) -> Result<Value, String> {
    Ok(match json {
        Json::Bool(b) => Value::Bool(*b),
        Json::Number(n) => match n.as_i64() {
            Some(i) => Value::Int(i),
            None => Value::Float(n.as_f64().ok_or("number out of range")?),
        },
        Json::String(s) => Value::Str(s.clone()),
        Json::Array(items) => Value::List(items.iter().map(json_to_value).collect::<Result<_, _>>()?),
        Json::Object(map) => Value::Table(
            map.iter()
                .map(|(k, v)| Ok((k.clone(), json_to_value(v)?)))
                .collect::<Result<_, String>>()?,
        ),
        Json::Null => return Err("null is not a value".to_string()),
    })
}

/// Compares an output image with the expected one by the case's rule
/// (`compare = "exact"`, or `"abs"` with `tolerance`): `Ok` is the largest
/// absolute difference, `Err` names the size mismatch or the worst pixel.
/// NaN against anything but NaN counts as an infinite difference.
pub fn compare_images(actual: &Grid, expected: &Grid, case: &Json) -> Result<f64, String> {
    if (actual.width, actual.height) != (expected.width, expected.height) {
        return Err(format!(
            "size {}x{} != expected {}x{}",
            actual.width, actual.height, expected.width, expected.height
        ));
    }
    let tolerance = match case["compare"].as_str() {
        Some("exact") => 0.0,
        Some("abs") => case["tolerance"].as_f64().ok_or("abs without tolerance")?,
        other => return Err(format!("unsupported compare rule {other:?}")),
    };
    let (mut worst, mut at) = (0.0f64, 0);
    for (i, (a, e)) in actual.data.iter().zip(&expected.data).enumerate() {
        let d = if a.is_nan() && e.is_nan() {
            0.0
        } else {
            (a - e).abs()
        };
        if d > worst || d.is_nan() {
            worst = if d.is_nan() { f64::INFINITY } else { d };
            at = i;
        }
    }
    if worst > tolerance {
        let (x, y) = (at % actual.width, at / actual.width);
        return Err(format!(
            "max |diff| {worst} > {tolerance} at ({x}, {y}): got {}, expected {}",
            actual.data[at], expected.data[at]
        ));
    }
    Ok(worst)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn grid(data: &[f64]) -> Grid {
        Grid {
            width: data.len(),
            height: 1,
            data: data.to_vec(),
        }
    }

    #[test]
    fn rules_accept_within_and_name_the_worst_pixel_beyond() {
        let exact = json!({"compare": "exact"});
        let abs = json!({"compare": "abs", "tolerance": 0.5});
        assert_eq!(
            compare_images(&grid(&[1.0, 2.0]), &grid(&[1.0, 2.0]), &exact),
            Ok(0.0)
        );
        assert_eq!(
            compare_images(&grid(&[1.0, 2.4]), &grid(&[1.0, 2.0]), &abs).map(|d| d > 0.39),
            Ok(true)
        );
        let err = compare_images(&grid(&[1.0, 3.0]), &grid(&[1.0, 2.0]), &abs).unwrap_err();
        assert!(err.contains("at (1, 0)"), "{err}");
        let err = compare_images(&grid(&[f64::NAN]), &grid(&[1.0]), &abs).unwrap_err();
        assert!(err.contains("inf"), "{err}");
        assert_eq!(
            compare_images(&grid(&[f64::NAN]), &grid(&[f64::NAN]), &exact),
            Ok(0.0)
        );
        assert!(compare_images(&grid(&[1.0]), &grid(&[1.0, 2.0]), &exact).is_err());
        assert!(compare_images(&grid(&[1.0]), &grid(&[1.0]), &json!({"compare": "rel"})).is_err());
    }

    #[test]
    fn npy_arrays_of_both_float_widths_are_read() {
        let dir = std::env::temp_dir().join(format!("mmpipe-oracle-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (descr, bytes) in [
            (
                "<f4",
                [1.5f32, -2.0, 3.25]
                    .iter()
                    .flat_map(|v| v.to_le_bytes())
                    .collect::<Vec<u8>>(),
            ),
            (
                "<f8",
                [1.5f64, -2.0, 3.25]
                    .iter()
                    .flat_map(|v| v.to_le_bytes())
                    .collect(),
            ),
        ] {
            let header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': (1, 3), }}\n");
            let mut file = b"\x93NUMPY\x01\x00".to_vec();
            file.extend_from_slice(&(header.len() as u16).to_le_bytes());
            file.extend_from_slice(header.as_bytes());
            file.extend_from_slice(&bytes);
            let path = dir.join(format!("a{}.npy", &descr[1..]));
            std::fs::write(&path, file).unwrap();
            assert_eq!(load_npy(&path), Ok(grid(&[1.5, -2.0, 3.25])));
        }
        std::fs::write(dir.join("bad.npy"), b"not numpy").unwrap();
        assert!(load_npy(&dir.join("bad.npy")).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn missing_fixtures_are_none() {
        // (That they are also reported is tested where it shows: tests/newcomer.rs.)
        assert!(Fixtures::read(Path::new("/nonexistent/fixtures")).is_none());
    }

    #[test]
    fn parameters_keep_their_json_types() {
        let case = json!({"params": {"se": "square:3", "n": 3, "x": 0.5, "on": true, "at": [1, 2]}});
        let p = params(&case).unwrap();
        let get = |k: &str| p.iter().find(|(n, _)| n == k).unwrap().1.clone();
        assert_eq!(get("se"), Value::Str("square:3".into()));
        assert_eq!(get("n"), Value::Int(3));
        assert_eq!(get("x"), Value::Float(0.5));
        assert_eq!(get("on"), Value::Bool(true));
        assert_eq!(get("at"), Value::List(vec![Value::Int(1), Value::Int(2)]));
    }
}
