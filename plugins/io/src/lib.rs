//! # mmpipe-io
//!
//! The I/O plugin: `load` reads an image file into a grey image and `save`
//! writes one. They are ordinary operators (not host built-ins) so that a
//! pipeline's sources and sinks are validated, documented and replaceable
//! like every other step.
//!
//! * Raster formats (PNG, JPEG, PNM, TIFF) go through the `image` crate, the
//!   only plugin allowed to depend on it; NumPy `.npy` (the float format the
//!   oracle fixtures and scipy users exchange) has a small strict reader and
//!   writer of its own in [`npy`].
//! * Reading is guarded against hostile files: the pixel count is checked
//!   against the host's `max_pixels` from the header alone, before any
//!   pixel memory exists.
//! * Writing never touches the file system directly: the file is encoded in
//!   memory and handed to the host, which writes it atomically
//!   ([`RunContext::write_file`]), so a failed run never leaves half a file.
#![forbid(unsafe_code)]

pub mod npy;
pub mod raster;

use image::DynamicImage;
use mmpipe_plugin_api::{
    param_enum, params, AnyImage, CheckContext, ErrorKind, InputPath, OpError, OpSchema, Operator,
    OutputPath, ParamEnum, ParamError, Pixel, PixelFormat, PortSpec, RunContext,
};
use raster::{FileFormat, Sniffed};
use std::io::{BufReader, Read};

param_enum! {
    /// What `load` does with colour files.
    pub enum Gray {
        /// Converts them with Rec. 601 luma.
        Luma = "luma",
        /// Refuses them.
        Error = "error",
    }
}

params! {
    /// Parameters of `load`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct LoadParams {
        /// File to read (relative to the pipeline file)
        pub path: InputPath,
        /// What to do with colour files: luma = convert with Rec. 601 luma; error = refuse them
        pub gray: Gray = Gray::Luma,
    }
}

/// `load`: reads an image file as a grey image.
#[derive(Debug, Clone, Copy, Default)]
pub struct Load;

impl Operator for Load {
    type Params = LoadParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "load",
            "Reads an image file (PNG, JPEG, PGM/PNM, TIFF, NPY) as a grey image",
        )
        .description(
            "The format is recognised from the file's first bytes, falling back on its extension \
                 (.png, .jpg/.jpeg, .pgm/.pnm/.ppm/.pbm/.pam, .tif/.tiff, .npy). 8-bit files give \
                 gray8, 16-bit files gray16, float RGB TIFF grayf32. Colour (RGB, RGBA) files are \
                 turned into grey with Rec. 601 luma, Y = 0.299 R + 0.587 G + 0.114 B rounded to \
                 nearest, unless gray = \"error\"; alpha channels are dropped, not composited. \
                 .npy files must hold a 2-D C-order array of |u1 (gray8), <u2 (gray16), <f4 or <f8 \
                 (grayf32; f8 is rounded to f32). The pixel count is checked against the host's \
                 pixel limit from the header alone, before anything is decoded.",
        )
        .output(
            PortSpec::image("image", &PixelFormat::ALL)
                .doc("The image: gray8, gray16 or grayf32 depending on the file"),
        )
    }

    fn run(&self, ctx: &RunContext<'_>, p: &LoadParams) -> Result<(), OpError> {
        let path = p.path.as_str();
        let allow_colour = p.gray == Gray::Luma;
        match detect(path)? {
            FileFormat::Npy => load_npy(ctx, path),
            format => {
                let img = raster::decode(path, format, ctx.max_pixels())?;
                emit_dynamic(ctx, path, img, allow_colour)
            }
        }
    }
}

/// Chooses the reader: by content, then by extension.
fn detect(path: &str) -> Result<FileFormat, OpError> {
    let file = std::fs::File::open(path).map_err(|e| OpError::io(format!("cannot read `{path}`: {e}")))?;
    let mut head = Vec::with_capacity(16);
    file.take(16)
        .read_to_end(&mut head)
        .map_err(|e| OpError::io(format!("cannot read `{path}`: {e}")))?;
    let ext = raster::extension(path);
    match raster::sniff(&head) {
        Sniffed::Known(f) => Ok(f),
        Sniffed::Unsupported(name) => Err(OpError::invalid_input(format!(
            "`{path}` is a {name} file, which `load` does not read; supported: {}",
            raster::LOAD_EXTENSIONS
        ))),
        Sniffed::Unknown => match ext.as_deref().map(raster::load_format_from_extension) {
            Some(Some(f)) => Ok(f),
            Some(None) => Err(OpError::invalid_input(format!(
                "`{path}` has the unsupported extension .{} and unrecognised content; supported: {}",
                ext.unwrap_or_default(),
                raster::LOAD_EXTENSIONS
            ))),
            None => Err(OpError::invalid_input(format!(
                "`{path}` has no extension and unrecognised content; supported: {}",
                raster::LOAD_EXTENSIONS
            ))),
        },
    }
}

/// Reads a `.npy` file: header, limit check, then data.
fn load_npy(ctx: &RunContext<'_>, path: &str) -> Result<(), OpError> {
    let file = std::fs::File::open(path).map_err(|e| OpError::io(format!("cannot read `{path}`: {e}")))?;
    let mut r = BufReader::new(file);
    let bad = |e: String| OpError::invalid_input(format!("`{path}` {e}"));
    let header = npy::read_header(&mut r).map_err(bad)?;
    raster::check_pixels(path, header.width as u64, header.height as u64, ctx.max_pixels())?;
    let (w, h) = (header.width, header.height);
    match npy::read_data(&mut r, &header).map_err(bad)? {
        npy::Data::U8(v) => emit(ctx, w, h, &v, 1, |p| p[0]),
        npy::Data::U16(v) => emit(ctx, w, h, &v, 1, |p| p[0]),
        npy::Data::F32(v) => emit(ctx, w, h, &v, 1, |p| p[0]),
        npy::Data::F64(v) => emit(ctx, w, h, &v, 1, |p| p[0] as f32),
    }
}

/// Writes packed `channels`-sample pixels to the output, one grey value per
/// pixel from `f`.
fn emit<S: Copy + Sync, T: Pixel>(
    ctx: &RunContext<'_>,
    width: usize,
    height: usize,
    samples: &[S],
    channels: usize,
    f: impl Fn(&[S]) -> T + Sync,
) -> Result<(), OpError> {
    let row_len = width * channels;
    if samples.len() < row_len * height {
        return Err(OpError::internal("decoder returned fewer samples than its size"));
    }
    let mut out = ctx.alloc_for_overwrite::<T>("image", width, height)?;
    out.par_rows(ctx, |y, row| {
        let src = &samples[y * row_len..(y + 1) * row_len];
        for (o, px) in row.iter_mut().zip(src.chunks_exact(channels)) {
            *o = f(px);
        }
    })
}

/// Converts a decoded raster image to the output.
fn emit_dynamic(
    ctx: &RunContext<'_>,
    path: &str,
    img: DynamicImage,
    allow_colour: bool,
) -> Result<(), OpError> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let colour = |name: &str| {
        if allow_colour {
            Ok(())
        } else {
            Err(OpError::invalid_input(format!(
                "`{path}` is a colour ({name}) image and gray = \"error\"; use gray = \"luma\" to convert it \
                 with Rec. 601 luma"
            )))
        }
    };
    match &img {
        DynamicImage::ImageLuma8(b) => emit(ctx, w, h, b.as_raw(), 1, |p| p[0]),
        DynamicImage::ImageLumaA8(b) => emit(ctx, w, h, b.as_raw(), 2, |p| p[0]),
        DynamicImage::ImageLuma16(b) => emit(ctx, w, h, b.as_raw(), 1, |p| p[0]),
        DynamicImage::ImageLumaA16(b) => emit(ctx, w, h, b.as_raw(), 2, |p| p[0]),
        DynamicImage::ImageRgb8(b) => {
            colour("rgb8").and_then(|_| emit(ctx, w, h, b.as_raw(), 3, raster::luma8))
        }
        DynamicImage::ImageRgba8(b) => {
            colour("rgba8").and_then(|_| emit(ctx, w, h, b.as_raw(), 4, raster::luma8))
        }
        DynamicImage::ImageRgb16(b) => {
            colour("rgb16").and_then(|_| emit(ctx, w, h, b.as_raw(), 3, raster::luma16))
        }
        DynamicImage::ImageRgba16(b) => {
            colour("rgba16").and_then(|_| emit(ctx, w, h, b.as_raw(), 4, raster::luma16))
        }
        DynamicImage::ImageRgb32F(b) => {
            colour("rgb32f").and_then(|_| emit(ctx, w, h, b.as_raw(), 3, raster::luma_f32))
        }
        DynamicImage::ImageRgba32F(b) => {
            colour("rgba32f").and_then(|_| emit(ctx, w, h, b.as_raw(), 4, raster::luma_f32))
        }
        other => Err(OpError::new(
            ErrorKind::InvalidInput,
            format!("`{path}` has the unsupported colour type {:?}", other.color()),
        )),
    }
}

param_enum! {
    /// The file format `save` writes.
    pub enum SaveFormat {
        /// From the path's extension.
        Auto = "auto",
        /// PNG.
        Png = "png",
        /// Binary PGM (`P5`).
        Pgm = "pgm",
        /// TIFF.
        Tiff = "tiff",
        /// NumPy `.npy`.
        Npy = "npy",
    }
}

param_enum! {
    /// The element type of a `.npy` file `save` writes.
    pub enum NpyDtype {
        /// `|u1`, `<u2` or `<f4` by image format.
        Same = "same",
        /// 32-bit float, `<f4`.
        F4 = "f4",
        /// 64-bit float, `<f8`.
        F8 = "f8",
    }
}

params! {
    /// Parameters of `save`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct SaveParams {
        /// File to write (relative to the output folder); replaced atomically if it exists
        pub path: OutputPath,
        /// File format; auto = from the extension (.png, .pgm/.pnm, .tif/.tiff, .npy),
        /// otherwise the named format whatever the extension
        pub format: SaveFormat = SaveFormat::Auto,
        /// Element type of a .npy file: same = |u1, <u2 or <f4 by image format; f4 / f8
        /// = convert to 32- / 64-bit float (only with the npy format)
        pub npy_dtype: NpyDtype = NpyDtype::Same,
    }
    fn check(&self, _ctx: &CheckContext<'_>) -> Result<(), ParamError> {
        let path = self.path.as_str();
        let Some(format) = self.file_format() else {
            return Err(ParamError::invalid(
                "path",
                format!(
                    "cannot tell the format of `{path}` from its extension; use one of {} or set `format`",
                    raster::SAVE_EXTENSIONS
                ),
            ));
        };
        if self.npy_dtype != NpyDtype::Same && format != FileFormat::Npy {
            return Err(ParamError::invalid(
                "npy_dtype",
                format!(
                    "npy_dtype = \"{}\" applies only to .npy files, but `{path}` is saved as {}",
                    self.npy_dtype.name(),
                    format.name()
                ),
            ));
        }
        Ok(())
    }
}

impl SaveParams {
    /// The format the file is written in: the named one, or for `auto` the
    /// one the path's extension names (`None` when it names none).
    pub fn file_format(&self) -> Option<FileFormat> {
        match self.format {
            SaveFormat::Auto => raster::extension(self.path.as_str())
                .as_deref()
                .and_then(raster::save_format_from_extension),
            SaveFormat::Png => Some(FileFormat::Png),
            SaveFormat::Pgm => Some(FileFormat::Pnm),
            SaveFormat::Tiff => Some(FileFormat::Tiff),
            SaveFormat::Npy => Some(FileFormat::Npy),
        }
    }
}

/// `save`: writes an image to a file, atomically through the host.
#[derive(Debug, Clone, Copy, Default)]
pub struct Save;

impl Operator for Save {
    type Params = SaveParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new("save", "Writes an image to a file (PNG, PGM, TIFF or NPY)")
            .description(
                "The file is encoded in memory and written atomically by the host, so a failed run \
                 never leaves a partial file. gray8 and gray16 can be saved as PNG, binary PGM (P5, \
                 maxval 255 or 65535) or TIFF; grayf32 only as .npy (the image codecs here have no \
                 32-bit float grey PNG, PGM or TIFF). .npy files are 2-D C-order arrays: gray8 as \
                 |u1, gray16 as <u2, grayf32 as <f4, or any of them widened with npy_dtype.",
            )
            .input(PortSpec::image("image", &PixelFormat::ALL).doc("Image to write"))
    }

    fn run(&self, ctx: &RunContext<'_>, p: &SaveParams) -> Result<(), OpError> {
        // `SaveParams::check` has refused every path whose format is unknown.
        let format = p
            .file_format()
            .ok_or_else(|| OpError::internal("the save format was not checked"))?;
        let img = ctx.image("image")?;
        let bytes = match format {
            FileFormat::Png => raster::encode_png(&img)?,
            FileFormat::Pnm => raster::encode_pgm(&img)?,
            FileFormat::Tiff => raster::encode_tiff(&img)?,
            FileFormat::Npy => encode_npy(&img, p.npy_dtype),
            FileFormat::Jpeg => return Err(OpError::internal("JPEG is not a save format")),
        };
        ctx.write_file(p.path.as_str(), &bytes)
    }
}

fn encode_npy(img: &AnyImage<'_>, dtype: NpyDtype) -> Vec<u8> {
    let (w, h) = (img.width(), img.height());
    match (dtype, img) {
        (NpyDtype::Same, AnyImage::Gray8(v)) => npy::encode(w, h, v.rows().flatten().copied()),
        (NpyDtype::Same, AnyImage::Gray16(v)) => npy::encode(w, h, v.rows().flatten().copied()),
        (NpyDtype::Same | NpyDtype::F4, AnyImage::GrayF32(v)) => {
            npy::encode(w, h, v.rows().flatten().copied())
        }
        (NpyDtype::F4, AnyImage::Gray8(v)) => npy::encode(w, h, v.rows().flatten().map(|&p| f32::from(p))),
        (NpyDtype::F4, AnyImage::Gray16(v)) => npy::encode(w, h, v.rows().flatten().map(|&p| f32::from(p))),
        (NpyDtype::F8, AnyImage::Gray8(v)) => npy::encode(w, h, v.rows().flatten().map(|&p| f64::from(p))),
        (NpyDtype::F8, AnyImage::Gray16(v)) => npy::encode(w, h, v.rows().flatten().map(|&p| f64::from(p))),
        (NpyDtype::F8, AnyImage::GrayF32(v)) => npy::encode(w, h, v.rows().flatten().map(|&p| f64::from(p))),
    }
}

mmpipe_plugin_api::export_plugin! {
    name: "io",
    version: env!("CARGO_PKG_VERSION"),
    operators: [Load, Save],
    unmangled_entry_unless: "linked",
}

#[cfg(test)]
mod tests;
