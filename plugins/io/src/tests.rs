//! Operator-level tests of `load` and `save` through the in-process harness.

use super::*;
use image::ImageEncoder;
use mmpipe_plugin_api::testing::{self, TestInput, TestOutputs};
use mmpipe_plugin_api::{schema_of, Image, OwnedImage, ParamType, Params, Value};
use std::path::PathBuf;

/// A fresh scratch directory for one test, removed when dropped.
struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = std::path::Path;
    fn deref(&self) -> &std::path::Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn scratch(name: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!("mmpipe-io-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    Scratch(dir)
}

fn load(path: &std::path::Path, params: &[(&str, Value)]) -> Result<OwnedImage, OpError> {
    let mut all = vec![("path", Value::from(path.to_str().unwrap()))];
    all.extend(params.iter().cloned());
    let out = testing::run(&Load, &[], &all)?;
    Ok(out.image("image").clone())
}

fn save(img: OwnedImage, path: &str, params: &[(&str, Value)]) -> Result<TestOutputs, OpError> {
    let mut all = vec![("path", Value::from(path))];
    all.extend(params.iter().cloned());
    testing::run(&Save, &[("image", TestInput::Image(img))], &all)
}

/// Saves through the harness, writes the bytes the host would write, and
/// loads them back.
fn round_trip(img: OwnedImage, dir: &std::path::Path, file: &str, params: &[(&str, Value)]) -> OwnedImage {
    let path = dir.join(file);
    let path_str = path.to_str().unwrap();
    let out = save(img, path_str, params).unwrap();
    let bytes = out
        .files
        .get(path_str)
        .expect("save wrote the file through the host");
    std::fs::write(&path, bytes).unwrap();
    load(&path, &[]).unwrap()
}

fn gray8() -> Image<u8> {
    Image::from_fn(7, 5, |x, y| (x * 40 + y * 3) as u8)
}

fn gray16() -> Image<u16> {
    Image::from_fn(7, 5, |x, y| (x * 9000 + y * 11) as u16)
}

fn grayf32() -> Image<f32> {
    Image::from_fn(7, 5, |x, y| x as f32 * 0.25 - y as f32 * 1e3)
}

#[test]
fn schemas_are_documented() {
    for s in [schema_of(&Load), schema_of(&Save)] {
        assert!(!s.description.is_empty());
        assert!(s.inputs.iter().chain(&s.outputs).all(|p| !p.doc.is_empty()));
        assert!(s.params.iter().all(|p| !p.doc.is_empty()));
        assert_eq!(s.find_param("path").unwrap().default, None, "path is required");
    }
}

#[test]
fn raster_round_trips() {
    let dir = scratch("raster");
    for file in ["a.png", "a.pgm", "a.pnm", "a.tif", "a.TIFF", "a.npy"] {
        assert_eq!(
            round_trip(gray8().into(), &dir, file, &[]),
            OwnedImage::Gray8(gray8()),
            "{file}"
        );
        assert_eq!(
            round_trip(gray16().into(), &dir, file, &[]),
            OwnedImage::Gray16(gray16()),
            "{file}"
        );
    }
    assert_eq!(
        round_trip(grayf32().into(), &dir, "f.npy", &[]),
        OwnedImage::GrayF32(grayf32())
    );
}

#[test]
fn pgm_is_binary_netpbm() {
    let out = save(gray16().into(), "x.pgm", &[]).unwrap();
    let bytes = &out.files["x.pgm"];
    assert!(bytes.starts_with(b"P5\n7 5\n65535\n"));
    // Big-endian samples: pixel (1, 0) = 9000 = 0x2328.
    assert_eq!(&bytes[13 + 2..13 + 4], &[0x23, 0x28]);
}

#[test]
fn npy_dtypes() {
    let dir = scratch("npy");
    let out = save(gray8().into(), "x.npy", &[("npy_dtype", "f8".into())]).unwrap();
    let (h, d) = npy::decode(&out.files["x.npy"]).unwrap();
    assert_eq!(h.dtype, npy::Dtype::F64);
    assert_eq!(
        d,
        npy::Data::F64(gray8().pixels().iter().map(|&p| f64::from(p)).collect())
    );
    let back = round_trip(gray16().into(), &dir, "y.npy", &[("npy_dtype", "f4".into())]);
    let expect: Vec<f32> = gray16().pixels().iter().map(|&p| f32::from(p)).collect();
    assert_eq!(back.as_grayf32().unwrap().pixels(), &expect[..]);
    let back = round_trip(grayf32().into(), &dir, "z.npy", &[("npy_dtype", "f8".into())]);
    assert_eq!(back, OwnedImage::GrayF32(grayf32()));
}

#[test]
fn explicit_format_overrides_the_extension() {
    let out = save(gray8().into(), "picture.dat", &[("format", "npy".into())]).unwrap();
    assert!(out.files["picture.dat"].starts_with(npy::MAGIC));
    let out = save(gray8().into(), "picture.npy", &[("format", "png".into())]).unwrap();
    assert!(out.files["picture.npy"].starts_with(b"\x89PNG"));
}

#[test]
fn save_refusals() {
    let e = save(grayf32().into(), "f.png", &[]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::UnsupportedFormat);
    assert!(e.message.contains(".npy"), "{}", e.message);
    let e = save(grayf32().into(), "f.tif", &[]).unwrap_err();
    assert!(
        e.message.contains("TIFF") && e.message.contains(".npy"),
        "{}",
        e.message
    );
    let e = save(grayf32().into(), "f.pgm", &[]).unwrap_err();
    assert!(e.message.contains(".npy"), "{}", e.message);
    let e = save(gray8().into(), "f.jpg", &[]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidParam);
    assert!(
        e.message.contains(".png") && e.message.contains(".npy"),
        "{}",
        e.message
    );
    let e = save(gray8().into(), "f.png", &[("npy_dtype", "f8".into())]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidParam);
    assert!(e.message.contains("npy_dtype"), "{}", e.message);
    let e = save(gray8().into(), "f.png", &[("format", "gif".into())]).unwrap_err();
    assert_eq!(e.message, "parameter `format` cannot be \"gif\"");
    let e = save(gray8().into(), "f.npy", &[("npy_dtype", "f2".into())]).unwrap_err();
    assert_eq!(e.message, "parameter `npy_dtype` cannot be \"f2\"");
}

fn save_params(path: &str, format: SaveFormat, npy_dtype: NpyDtype) -> SaveParams {
    SaveParams {
        path: OutputPath::new(path),
        format,
        npy_dtype,
    }
}

/// The rules between `path`, `format` and `npy_dtype`, as `mmpipe validate`
/// sees them (no image needed); `None` = accepted.
#[test]
fn save_checks_its_parameters_before_running() {
    let schema = schema_of(&Save);
    let ctx = CheckContext::new(&schema, &[true]);
    let check = |path: &str, format, dtype| save_params(path, format, dtype).check(&ctx).err();
    for (path, format, dtype) in [
        ("a.png", SaveFormat::Auto, NpyDtype::Same),
        ("a.TIF", SaveFormat::Auto, NpyDtype::Same),
        ("a.npy", SaveFormat::Auto, NpyDtype::F8),
        ("a.jpg", SaveFormat::Png, NpyDtype::Same),
        ("noext", SaveFormat::Npy, NpyDtype::F4),
    ] {
        assert_eq!(check(path, format, dtype), None, "{path}");
    }

    let e = check("out/a.jpg", SaveFormat::Auto, NpyDtype::Same).unwrap();
    assert_eq!(e.param, "path");
    assert_eq!(
        e.to_string(),
        format!(
            "cannot tell the format of `out/a.jpg` from its extension; use one of {} or set `format`",
            raster::SAVE_EXTENSIONS
        )
    );
    let e = check("noext", SaveFormat::Auto, NpyDtype::Same).unwrap();
    assert_eq!(e.param, "path");

    let e = check("a.png", SaveFormat::Auto, NpyDtype::F8).unwrap();
    assert_eq!(e.param, "npy_dtype");
    assert_eq!(
        e.to_string(),
        "npy_dtype = \"f8\" applies only to .npy files, but `a.png` is saved as PNG"
    );
    let e = check("a.npy", SaveFormat::Tiff, NpyDtype::F4).unwrap();
    assert_eq!(
        e.to_string(),
        "npy_dtype = \"f4\" applies only to .npy files, but `a.npy` is saved as TIFF"
    );
}

#[test]
fn enum_parameters_keep_their_names_and_defaults() {
    let load = schema_of(&Load);
    let gray = load.find_param("gray").unwrap();
    assert_eq!(gray.ty, ParamType::Enum(vec!["luma".into(), "error".into()]));
    assert_eq!(gray.default, Some(Value::from("luma")));
    assert_eq!(load.find_param("path").unwrap().ty, ParamType::InputPath);
    let save = schema_of(&Save);
    assert_eq!(save.find_param("path").unwrap().ty, ParamType::OutputPath);
    let format = save.find_param("format").unwrap();
    assert_eq!(
        format.ty,
        ParamType::Enum(["auto", "png", "pgm", "tiff", "npy"].map(String::from).to_vec())
    );
    assert_eq!(format.default, Some(Value::from("auto")));
    let dtype = save.find_param("npy_dtype").unwrap();
    assert_eq!(
        dtype.ty,
        ParamType::Enum(["same", "f4", "f8"].map(String::from).to_vec())
    );
    assert_eq!(dtype.default, Some(Value::from("same")));
    assert_eq!(
        format.doc,
        "File format; auto = from the extension (.png, .pgm/.pnm, .tif/.tiff, .npy), otherwise the named \
         format whatever the extension"
    );
}

#[test]
fn colour_files_become_luma() {
    let dir = scratch("colour");
    let rgb: Vec<u8> = vec![255, 0, 0, 0, 255, 0, 0, 0, 255, 10, 20, 30];
    let path = dir.join("c.png");
    image::save_buffer(&path, &rgb, 4, 1, image::ExtendedColorType::Rgb8).unwrap();
    let out = load(&path, &[]).unwrap();
    assert_eq!(out.as_gray8().unwrap().pixels(), &[76, 150, 29, 18]);
    let e = load(&path, &[("gray", "error".into())]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidInput);
    assert!(
        e.message.contains("colour") && e.message.contains("c.png"),
        "{}",
        e.message
    );

    // RGBA: alpha dropped.
    let rgba: Vec<u8> = vec![255, 0, 0, 0, 0, 0, 255, 255];
    let path = dir.join("a.png");
    image::save_buffer(&path, &rgba, 2, 1, image::ExtendedColorType::Rgba8).unwrap();
    assert_eq!(load(&path, &[]).unwrap().as_gray8().unwrap().pixels(), &[76, 29]);

    // 16-bit RGB gives gray16.
    let rgb16: Vec<u8> = [1000u16, 0, 0].iter().flat_map(|v| v.to_ne_bytes()).collect();
    let path = dir.join("c16.png");
    image::save_buffer(&path, &rgb16, 1, 1, image::ExtendedColorType::Rgb16).unwrap();
    let OwnedImage::Gray16(g) = load(&path, &[]).unwrap() else {
        panic!("not gray16")
    };
    assert_eq!(g.pixels(), &[299]);

    // Grey with alpha is not colour.
    let la: Vec<u8> = vec![42, 0];
    let path = dir.join("la.png");
    image::save_buffer(&path, &la, 1, 1, image::ExtendedColorType::La8).unwrap();
    assert_eq!(
        load(&path, &[("gray", "error".into())])
            .unwrap()
            .as_gray8()
            .unwrap()
            .pixels(),
        &[42]
    );
}

#[test]
fn jpeg_loads() {
    let dir = scratch("jpeg");
    let path = dir.join("g.jpg");
    let pixels = vec![128u8; 64];
    let mut bytes = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, 95)
        .write_image(&pixels, 8, 8, image::ExtendedColorType::L8)
        .unwrap();
    std::fs::write(&path, bytes).unwrap();
    let out = load(&path, &[]).unwrap();
    let g = out.as_gray8().unwrap();
    assert_eq!((g.width(), g.height()), (8, 8));
    assert!(g.pixels().iter().all(|&p| p.abs_diff(128) <= 2));
}

#[test]
fn content_wins_over_the_extension() {
    let dir = scratch("content");
    let path = dir.join("actually-png.dat");
    let out = save(gray8().into(), "x.png", &[]).unwrap();
    std::fs::write(&path, &out.files["x.png"]).unwrap();
    assert_eq!(load(&path, &[]).unwrap(), OwnedImage::Gray8(gray8()));
}

#[test]
fn unsupported_files_name_the_supported_ones() {
    let dir = scratch("unsupported");
    let path = dir.join("notes.txt");
    std::fs::write(&path, b"hello").unwrap();
    let e = load(&path, &[]).unwrap_err();
    assert!(
        e.message.contains(".txt") && e.message.contains(".png") && e.message.contains(".npy"),
        "{}",
        e.message
    );
    let path = dir.join("noext");
    std::fs::write(&path, b"hello").unwrap();
    assert!(load(&path, &[]).unwrap_err().message.contains("no extension"));
    let path = dir.join("pic.bmp");
    std::fs::write(&path, b"BM\x3a\0\0\0\0\0\0\0\x36\0\0\0\x28\0").unwrap();
    let e = load(&path, &[]).unwrap_err();
    assert!(
        e.message.contains("BMP") && e.message.contains(".tiff"),
        "{}",
        e.message
    );
    // Right extension, garbage content: the decoder's error, with the file name.
    let path = dir.join("broken.png");
    std::fs::write(&path, b"not a png at all").unwrap();
    let e = load(&path, &[]).unwrap_err();
    assert!(
        e.message.contains("broken.png") && e.message.contains("PNG"),
        "{}",
        e.message
    );
    // Missing file.
    let e = load(&dir.join("missing.png"), &[]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Io);
}

#[test]
fn malformed_npy_names_the_file() {
    let dir = scratch("badnpy");
    let path = dir.join("bad.npy");
    let mut bytes = npy::encode(4, 4, vec![0.0f32; 16]);
    bytes.truncate(bytes.len() - 5);
    std::fs::write(&path, &bytes).unwrap();
    let e = load(&path, &[]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidInput);
    assert!(
        e.message.contains("bad.npy") && e.message.contains("truncated"),
        "{}",
        e.message
    );

    let path = dir.join("fortran.npy");
    let mut bytes = npy::encode(2, 2, vec![0.0f32; 4]);
    let at = bytes.windows(5).position(|w| w == b"False").unwrap();
    bytes[at..at + 5].copy_from_slice(b"True ");
    std::fs::write(&path, &bytes).unwrap();
    let e = load(&path, &[]).unwrap_err();
    assert!(
        e.message.contains("fortran.npy") && e.message.contains("Fortran"),
        "{}",
        e.message
    );

    // .npy extension but not .npy content: refused by the decoder it falls back on.
    let path = dir.join("text.npy");
    std::fs::write(&path, b"hello").unwrap();
    let e = load(&path, &[]).unwrap_err();
    assert!(
        e.message.contains("text.npy") && e.message.contains("magic"),
        "{}",
        e.message
    );
}

/// CRC-32 (ISO-HDLC) for hand-made PNG chunks.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

fn png_chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    let mut body = kind.to_vec();
    body.extend_from_slice(data);
    out.extend_from_slice(&body);
    out.extend_from_slice(&crc32(&body).to_be_bytes());
}

#[test]
fn decompression_bombs_are_refused_before_decoding() {
    let dir = scratch("bomb");
    // A PNG that claims 100000 x 100000 grey pixels (10 GB) in a few bytes.
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&100_000u32.to_be_bytes());
    ihdr.extend_from_slice(&100_000u32.to_be_bytes());
    ihdr.extend_from_slice(&[8, 0, 0, 0, 0]);
    png_chunk(&mut png, b"IHDR", &ihdr);
    png_chunk(
        &mut png,
        b"IDAT",
        &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01],
    );
    png_chunk(&mut png, b"IEND", &[]);
    let path = dir.join("bomb.png");
    std::fs::write(&path, &png).unwrap();
    let e = load(&path, &[]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Limit, "{}", e.message);
    assert!(
        e.message.contains("100000x100000") && e.message.contains(&(1u64 << 30).to_string()),
        "{}",
        e.message
    );

    let path = dir.join("bomb.pgm");
    std::fs::write(&path, b"P5\n100000 100000\n255\n\0\0\0").unwrap();
    let e = load(&path, &[]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Limit, "{}", e.message);

    let path = dir.join("bomb.npy");
    let dict = "{'descr': '<f8', 'fortran_order': False, 'shape': (100000, 100000), }\n";
    let mut bytes = npy::MAGIC.to_vec();
    bytes.extend_from_slice(&[1, 0]);
    bytes.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    bytes.extend_from_slice(dict.as_bytes());
    std::fs::write(&path, &bytes).unwrap();
    let e = load(&path, &[]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Limit, "{}", e.message);
    assert!(e.message.contains("100000x100000"), "{}", e.message);
}

#[test]
fn loads_the_fixture_npy() {
    let path = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/fixtures/inputs/grabcut_106024_smooth.npy"
    ));
    if !path.exists() {
        mmpipe_plugin_api::testing::missing_data("io::loads_the_fixture_npy", &path);
        return;
    }
    let out = load(&path, &[]).unwrap();
    let f = out.as_grayf32().expect("a <f4 array loads as grayf32");
    assert_eq!((f.width(), f.height()), (192, 192));
    assert!(f.pixels().iter().all(|v| (0.0..=255.0).contains(v)));
}

#[test]
fn float_rgb_tiff_loads_as_grayf32() {
    let dir = scratch("ftiff");
    let rgb = [0.5f32, 0.25, 1.0, 100.0, 100.0, 100.0];
    let bytes: Vec<u8> = rgb.iter().flat_map(|v| v.to_ne_bytes()).collect();
    let mut file = std::io::Cursor::new(Vec::new());
    image::codecs::tiff::TiffEncoder::new(&mut file)
        .write_image(&bytes, 2, 1, image::ExtendedColorType::Rgb32F)
        .unwrap();
    let path = dir.join("f.tiff");
    std::fs::write(&path, file.into_inner()).unwrap();
    let out = load(&path, &[]).unwrap();
    let f = out.as_grayf32().expect("float TIFF gives grayf32");
    assert!((f.pixels()[0] - (0.299 * 0.5 + 0.587 * 0.25 + 0.114)).abs() < 1e-6);
    assert!((f.pixels()[1] - 100.0).abs() < 1e-4);
}
