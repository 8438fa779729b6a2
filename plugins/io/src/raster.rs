//! Raster files through the `image` crate (PNG, JPEG, PNM, TIFF), plus a
//! hand-written binary PGM writer and the Rec. 601 luma conversion.
//!
//! Decoding is two-step so that a decompression bomb never allocates: the
//! decoder first reads only the header, the pixel count is checked against
//! the host's limit, and only then are pixels decoded (with the crate's own
//! allocation limits set as a second line of defence).

use image::{
    DynamicImage, ExtendedColorType, ImageDecoder, ImageEncoder, ImageError, ImageFormat, ImageReader, Limits,
};
use mmpipe_plugin_api::{AnyImage, ErrorKind, OpError};
use std::io::{BufReader, Cursor};
use std::path::Path;

/// A file format `load` or `save` handles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileFormat {
    /// PNG (8- and 16-bit).
    Png,
    /// JPEG (load only).
    Jpeg,
    /// PBM / PGM / PPM / PAM; `save` writes binary PGM (`P5`).
    Pnm,
    /// TIFF.
    Tiff,
    /// NumPy `.npy`.
    Npy,
}

impl FileFormat {
    /// The name used in messages and the `format` parameter.
    pub fn name(self) -> &'static str {
        match self {
            FileFormat::Png => "PNG",
            FileFormat::Jpeg => "JPEG",
            FileFormat::Pnm => "PGM/PNM",
            FileFormat::Tiff => "TIFF",
            FileFormat::Npy => "NPY",
        }
    }

    fn image_format(self) -> Option<ImageFormat> {
        match self {
            FileFormat::Png => Some(ImageFormat::Png),
            FileFormat::Jpeg => Some(ImageFormat::Jpeg),
            FileFormat::Pnm => Some(ImageFormat::Pnm),
            FileFormat::Tiff => Some(ImageFormat::Tiff),
            FileFormat::Npy => None,
        }
    }
}

/// Extensions `load` reads, for messages.
pub const LOAD_EXTENSIONS: &str = ".png, .jpg, .jpeg, .pgm, .pnm, .ppm, .pbm, .pam, .tif, .tiff, .npy";

/// Extensions `save` writes, for messages.
pub const SAVE_EXTENSIONS: &str = ".png, .pgm, .pnm, .tif, .tiff, .npy";

/// The lower-case extension of a path, if any.
pub fn extension(path: &str) -> Option<String> {
    Path::new(path)
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
}

/// The format `load` reads for an extension.
pub fn load_format_from_extension(ext: &str) -> Option<FileFormat> {
    Some(match ext {
        "png" => FileFormat::Png,
        "jpg" | "jpeg" => FileFormat::Jpeg,
        "pgm" | "pnm" | "ppm" | "pbm" | "pam" => FileFormat::Pnm,
        "tif" | "tiff" => FileFormat::Tiff,
        "npy" => FileFormat::Npy,
        _ => return None,
    })
}

/// The format `save` writes for an extension.
pub fn save_format_from_extension(ext: &str) -> Option<FileFormat> {
    Some(match ext {
        "png" => FileFormat::Png,
        "pgm" | "pnm" => FileFormat::Pnm,
        "tif" | "tiff" => FileFormat::Tiff,
        "npy" => FileFormat::Npy,
        _ => return None,
    })
}

/// What the first bytes of a file say.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Sniffed {
    /// A format we read.
    Known(FileFormat),
    /// An image format the `image` crate recognises but this plugin does
    /// not read (BMP, GIF, WebP, ...).
    Unsupported(String),
    /// Nothing recognisable.
    Unknown,
}

/// Identifies a file by its magic bytes.
pub fn sniff(head: &[u8]) -> Sniffed {
    if head.starts_with(crate::npy::MAGIC) {
        return Sniffed::Known(FileFormat::Npy);
    }
    match image::guess_format(head) {
        Ok(ImageFormat::Png) => Sniffed::Known(FileFormat::Png),
        Ok(ImageFormat::Jpeg) => Sniffed::Known(FileFormat::Jpeg),
        Ok(ImageFormat::Pnm) => Sniffed::Known(FileFormat::Pnm),
        Ok(ImageFormat::Tiff) => Sniffed::Known(FileFormat::Tiff),
        Ok(other) => Sniffed::Unsupported(format!("{other:?}").to_uppercase()),
        Err(_) => Sniffed::Unknown,
    }
}

/// The limit error for an image of `width × height` pixels.
pub fn check_pixels(path: &str, width: u64, height: u64, max_pixels: u64) -> Result<(), OpError> {
    let n = width.saturating_mul(height);
    if n > max_pixels {
        return Err(OpError::limit(format!(
            "`{path}` is {width}x{height} = {n} pixels, more than the limit of {max_pixels} pixels"
        )));
    }
    Ok(())
}

fn image_error(path: &str, format: FileFormat, e: ImageError, max_pixels: u64) -> OpError {
    match e {
        ImageError::Limits(e) => OpError::limit(format!(
            "decoding `{path}` would exceed the limits (at most {max_pixels} pixels): {e}"
        )),
        ImageError::IoError(e) => OpError::io(format!("cannot read `{path}`: {e}")),
        ImageError::Unsupported(e) => OpError::new(
            ErrorKind::InvalidInput,
            format!("cannot load `{path}` as {}: {e}", format.name()),
        ),
        e => OpError::invalid_input(format!("cannot decode `{path}` as {}: {e}", format.name())),
    }
}

/// Decodes a raster file, refusing more than `max_pixels` pixels before any
/// pixel memory is allocated.
pub fn decode(path: &str, format: FileFormat, max_pixels: u64) -> Result<DynamicImage, OpError> {
    let image_format = format
        .image_format()
        .ok_or_else(|| OpError::internal(format!("{} is not a raster format", format.name())))?;
    let file = std::fs::File::open(path).map_err(|e| OpError::io(format!("cannot read `{path}`: {e}")))?;
    let mut reader = ImageReader::with_format(BufReader::new(file), image_format);
    // No side can exceed the pixel limit; the allocation budget covers the
    // widest decoded buffer (RGBA f32) of an allowed image.
    let side = u32::try_from(max_pixels).unwrap_or(u32::MAX);
    let mut limits = Limits::default();
    limits.max_image_width = Some(side);
    limits.max_image_height = Some(side);
    limits.max_alloc = Some(max_pixels.saturating_mul(16).max(512 << 20));
    reader.limits(limits);
    let decoder = reader
        .into_decoder()
        .map_err(|e| image_error(path, format, e, max_pixels))?;
    let (w, h) = decoder.dimensions();
    check_pixels(path, u64::from(w), u64::from(h), max_pixels)?;
    DynamicImage::from_decoder(decoder).map_err(|e| image_error(path, format, e, max_pixels))
}

/// Rec. 601 luma of 8-bit RGB, rounded to nearest.
#[inline]
pub fn luma8(p: &[u8]) -> u8 {
    let [r, g, b] = [p[0], p[1], p[2]].map(u32::from);
    ((299 * r + 587 * g + 114 * b + 500) / 1000) as u8
}

/// Rec. 601 luma of 16-bit RGB, rounded to nearest.
#[inline]
pub fn luma16(p: &[u16]) -> u16 {
    let [r, g, b] = [p[0], p[1], p[2]].map(u32::from);
    ((299 * r + 587 * g + 114 * b + 500) / 1000) as u16
}

/// Rec. 601 luma of float RGB.
#[inline]
pub fn luma_f32(p: &[f32]) -> f32 {
    0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2]
}

/// The image as packed bytes for the `image` encoders (16-bit samples in
/// native byte order, as they expect), with its colour type.
fn packed(img: &AnyImage<'_>, what: &str) -> Result<(Vec<u8>, ExtendedColorType), OpError> {
    match img {
        AnyImage::Gray8(v) => Ok((v.rows().flatten().copied().collect(), ExtendedColorType::L8)),
        AnyImage::Gray16(v) => Ok((
            v.rows().flatten().flat_map(|p| p.to_ne_bytes()).collect(),
            ExtendedColorType::L16,
        )),
        AnyImage::GrayF32(_) => Err(OpError::new(
            ErrorKind::UnsupportedFormat,
            format!(
                "a grayf32 image cannot be saved as {what}; save it as .npy (format = \"npy\"), or \
                 convert it to gray8 or gray16 first"
            ),
        )),
    }
}

fn dims(img: &AnyImage<'_>) -> Result<(u32, u32), OpError> {
    match (u32::try_from(img.width()), u32::try_from(img.height())) {
        (Ok(w), Ok(h)) => Ok((w, h)),
        _ => Err(OpError::limit(format!(
            "{}x{} is too large to encode",
            img.width(),
            img.height()
        ))),
    }
}

fn encode_error(what: &str, e: ImageError) -> OpError {
    OpError::internal(format!("cannot encode {what}: {e}"))
}

/// Encodes a gray8 or gray16 image as PNG.
pub fn encode_png(img: &AnyImage<'_>) -> Result<Vec<u8>, OpError> {
    let (bytes, color) = packed(img, "PNG")?;
    let (w, h) = dims(img)?;
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(&bytes, w, h, color)
        .map_err(|e| encode_error("PNG", e))?;
    Ok(out)
}

/// Encodes a gray8 or gray16 image as TIFF. The `image` crate writes no
/// 32-bit float grey TIFF, so grayf32 is refused with a pointer to `.npy`.
pub fn encode_tiff(img: &AnyImage<'_>) -> Result<Vec<u8>, OpError> {
    let (bytes, color) = packed(img, "TIFF (the image codec writes no 32-bit float grey TIFF)")?;
    let (w, h) = dims(img)?;
    let mut out = Cursor::new(Vec::new());
    image::codecs::tiff::TiffEncoder::new(&mut out)
        .write_image(&bytes, w, h, color)
        .map_err(|e| encode_error("TIFF", e))?;
    Ok(out.into_inner())
}

/// Encodes a gray8 or gray16 image as binary PGM (`P5`; maxval 255 or
/// 65535, 16-bit samples big-endian as Netpbm specifies).
pub fn encode_pgm(img: &AnyImage<'_>) -> Result<Vec<u8>, OpError> {
    let (w, h) = (img.width(), img.height());
    let maxval = match img {
        AnyImage::Gray8(_) => 255,
        AnyImage::Gray16(_) => 65535,
        AnyImage::GrayF32(_) => return packed(img, "PGM").map(|_| Vec::new()),
    };
    let mut out = format!("P5\n{w} {h}\n{maxval}\n").into_bytes();
    match img {
        AnyImage::Gray8(v) => v.rows().for_each(|r| out.extend_from_slice(r)),
        AnyImage::Gray16(v) => v
            .rows()
            .flatten()
            .for_each(|p| out.extend_from_slice(&p.to_be_bytes())),
        AnyImage::GrayF32(_) => unreachable!("refused above"),
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn luma_is_rec601_rounded() {
        assert_eq!(luma8(&[255, 255, 255]), 255);
        assert_eq!(luma8(&[0, 0, 0]), 0);
        assert_eq!(luma8(&[255, 0, 0]), 76); // 76.245
        assert_eq!(luma8(&[0, 255, 0]), 150); // 149.685
        assert_eq!(luma8(&[0, 0, 255]), 29); // 29.07
        assert_eq!(luma8(&[10, 20, 30]), 18); // 18.15
        assert_eq!(luma16(&[65535, 65535, 65535]), 65535);
        assert_eq!(luma16(&[1000, 0, 0]), 299);
        assert!((luma_f32(&[1.0, 1.0, 1.0]) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn sniffing() {
        assert_eq!(sniff(b"\x93NUMPY\x01\x00"), Sniffed::Known(FileFormat::Npy));
        assert_eq!(sniff(b"\x89PNG\r\n\x1a\n"), Sniffed::Known(FileFormat::Png));
        assert_eq!(sniff(b"P5\n1 1\n255\n"), Sniffed::Known(FileFormat::Pnm));
        assert_eq!(sniff(b"II*\0"), Sniffed::Known(FileFormat::Tiff));
        assert_eq!(sniff(b"\xff\xd8\xff"), Sniffed::Known(FileFormat::Jpeg));
        assert!(matches!(
            sniff(b"BM\0\0\0\0\0\0\0\0\0\0\0\0"),
            Sniffed::Unsupported(_)
        ));
        assert_eq!(sniff(b"hello"), Sniffed::Unknown);
    }

    #[test]
    fn extensions() {
        assert_eq!(extension("a/b.TIF").as_deref(), Some("tif"));
        assert_eq!(extension("noext"), None);
        assert_eq!(load_format_from_extension("jpeg"), Some(FileFormat::Jpeg));
        assert_eq!(save_format_from_extension("jpg"), None);
    }
}
