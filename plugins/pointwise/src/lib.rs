//! # mmpipe-pointwise
//!
//! The pointwise plugin: `threshold` (a fixed value or Otsu's method),
//! `invert` and `combine`. Each looks at one pixel at a time; they exist as
//! operators so that pipelines can merge, binarize and complement images
//! between morphological steps (the improved land map of Table 3 merges its
//! cues into one image with `combine`, step 3, and binarizes it by Otsu or
//! a fixed threshold, step 4; obstacle maps are complements of free-space
//! maps).
//!
//! Conventions follow OpenCV and scikit-image, stated in each schema:
//!
//! * `threshold` writes 255 where the pixel is *strictly greater* than the
//!   threshold, else 0 (OpenCV `THRESH_BINARY`, skimage `image > t`);
//!   `invert = true` gives the complement (`THRESH_BINARY_INV`).
//! * Otsu on `gray8` is the classic 256-bin histogram maximizing the
//!   between-class variance; it returns the `t` with foreground `> t`, the
//!   same integer as `skimage.filters.threshold_otsu` and OpenCV's
//!   `THRESH_OTSU` (both pick the first maximum). On `gray16` and `grayf32`
//!   the histogram has 256 equal bins spanning `[min, max]` (as
//!   `numpy.histogram(bins=256)` and skimage for float images), and `t` is
//!   the centre of the chosen bin.
//! * `invert`: `255 − x`, `65535 − x`, and `1 − x` for floats (the
//!   `skimage.util.invert` convention for floats, which assumes `[0, 1]`).
//! * `combine`: `Σ wᵢ·n(xᵢ) + bias` over up to four images, a generalised
//!   `cv2.addWeighted`, each image optionally normalised by its maximum or
//!   its range first (see [`combine`]).
#![deny(unsafe_code)]

#[allow(unsafe_code)]
mod avx2;
pub mod combine;
pub mod otsu;

pub use combine::Combine;

use mmpipe_plugin_api::{
    param_choice, params, AnyImage, ImageView, OpError, OpSchema, Operator, PixelFormat, PortSpec, RunContext,
};

param_choice! {
    /// How the `threshold` parameter chooses the threshold: `{ value = 128 }`,
    /// `{ fraction_of_max = 0.6 }` or `"otsu"`.
    pub enum ThresholdChoice {
        /// a fixed threshold t, in the image's grey levels
        Value(f64) = "value",
        /// t = this fraction of the image's largest value (NaN left out), as MGT = f * max rho
        FractionOfMax(f64) = "fraction_of_max",
        /// Otsu's threshold, maximizing the between-class variance
        Otsu = "otsu",
    }
}

params! {
    /// Parameters of `threshold`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct ThresholdParams {
        /// How t is chosen: "otsu", { value = t } for a fixed threshold, or { fraction_of_max = f }
        /// for t = f * the image's maximum
        pub threshold: ThresholdChoice = ThresholdChoice::Otsu,
        /// Write 255 where the pixel is <= t instead (the complement)
        pub invert: bool = false,
    }
}

/// `threshold`: binarizes an image at a fixed or an Otsu threshold.
#[derive(Debug, Clone, Copy, Default)]
pub struct Threshold;

impl Operator for Threshold {
    type Params = ThresholdParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "threshold",
            "Binarizes an image: 255 where the pixel is above the threshold (fixed or Otsu), else 0",
        )
        .description(
            "Writes a binary gray8 image: 255 where the pixel is strictly greater than the threshold \
             t, 0 elsewhere (OpenCV THRESH_BINARY, skimage `image > t`); with `invert = true` the \
             complement, 255 where the pixel is <= t (THRESH_BINARY_INV). The threshold is a fixed \
             value (`threshold = { value = 128 }`, compared in f64 with the pixel value), a fraction of \
             the image's largest value (`threshold = { fraction_of_max = 0.6 }`: t = 0.6 * max, NaN \
             left out; an edge-strength map thresholded as MGT thresholds the gradient) or Otsu's \
             (`threshold = \"otsu\"`, the default): the t maximizing the between-class variance of \
             the histogram split into pixels <= t and pixels > t, the first one on ties. gray8: 256 \
             bins, one per level, so t is an integer and equals skimage.filters.threshold_otsu and \
             OpenCV THRESH_OTSU. gray16 and grayf32: 256 equal bins spanning [min, max] of the image \
             (numpy.histogram(bins=256), as skimage does for float images; skimage would use one bin \
             per level for uint16), and t is the centre of the chosen bin. A constant image gives \
             t = its value, so everything is background. grayf32: NaN and infinite pixels are left \
             out of the histogram; NaN is never above t, +inf always is. The threshold used is also \
             written to the scalar output `threshold`.",
        )
        .input(
            PortSpec::image("image", &PixelFormat::ALL).doc("Image to binarize (gray8, gray16 or grayf32)"),
        )
        .output(
            PortSpec::image("image", &[PixelFormat::Gray8])
                .same_size_as("image")
                .doc("Binary image: 255 above the threshold, 0 elsewhere (the reverse with `invert`)"),
        )
        .output(
            PortSpec::scalar("threshold").doc("The threshold t that was used (pixels > t are foreground)"),
        )
    }

    fn run(&self, ctx: &RunContext<'_>, params: &ThresholdParams) -> Result<(), OpError> {
        let (choice, invert) = (params.threshold, params.invert);
        let img = ctx.image("image")?;
        let t = match (choice, img) {
            (ThresholdChoice::Value(t), _) => t,
            (ThresholdChoice::FractionOfMax(f), img) => f * image_max(&img),
            (ThresholdChoice::Otsu, AnyImage::Gray8(v)) => f64::from(otsu::otsu_u8(&otsu::histogram_u8(v))),
            (ThresholdChoice::Otsu, AnyImage::Gray16(v)) => otsu::otsu_image(ctx, v)?,
            (ThresholdChoice::Otsu, AnyImage::GrayF32(v)) => otsu::otsu_image(ctx, v)?,
        };
        let (fg, bg) = if invert { (0u8, 255u8) } else { (255u8, 0u8) };
        let mut out = ctx.alloc_for_overwrite::<u8>("image", img.width(), img.height())?;
        match img {
            AnyImage::Gray8(src) => {
                // `p > t` for a u8 `p` is `p >= cut`, the first level above
                // t: a compare and a select per pixel, which vectorizes
                // (a 256-entry table lookup does not).
                match (0..=255u8).find(|&level| f64::from(level) > t) {
                    None => out.par_rows(ctx, |_, row| row.fill(bg))?,
                    Some(cut) => {
                        // 0xFF or 0x00 from the comparison, flipped for
                        // `invert`: plain arithmetic, so it vectorizes.
                        let flip = bg;
                        out.par_rows(ctx, |y, row| {
                            for (o, &p) in row.iter_mut().zip(src.row(y)) {
                                *o = u8::from(p >= cut).wrapping_neg() ^ flip;
                            }
                        })?
                    }
                }
            }
            AnyImage::Gray16(src) => binarize(ctx, &mut out, src, t, fg, bg)?,
            AnyImage::GrayF32(src) => binarize(ctx, &mut out, src, t, fg, bg)?,
        }
        ctx.set_scalar("threshold", t)
    }
}

/// The largest value of the image (NaN left out; −inf for an empty or
/// all-NaN image).
fn image_max(img: &AnyImage<'_>) -> f64 {
    fn go<T: mmpipe_plugin_api::Pixel + Into<f64>>(v: &ImageView<'_, T>) -> f64 {
        let mut m = f64::NEG_INFINITY;
        for y in 0..v.height() {
            for &p in v.row(y) {
                let p: f64 = p.into();
                if p > m {
                    m = p;
                }
            }
        }
        m
    }
    match img {
        AnyImage::Gray8(v) => go(v),
        AnyImage::Gray16(v) => go(v),
        AnyImage::GrayF32(v) => go(v),
    }
}

/// `fg` where the pixel is above `t`, else `bg`, compared in `f32`
/// against [`otsu::floor_f32`]`(t)` (the same comparison as in `f64`, see
/// there), so that the loop vectorizes.
fn binarize<T: otsu::ExactF32>(
    ctx: &RunContext<'_>,
    out: &mut mmpipe_plugin_api::ImageMut<'_, u8>,
    src: ImageView<'_, T>,
    t: f64,
    fg: u8,
    bg: u8,
) -> Result<(), OpError> {
    if t.is_nan() {
        return out.par_rows(ctx, |_, row| row.fill(bg));
    }
    // Beyond f32's range: only +inf is above a larger finite t, and every
    // value but -inf is above a smaller one.
    let t32 = if t == f64::INFINITY {
        f32::INFINITY
    } else if t >= f64::from(f32::MAX) {
        f32::MAX
    } else if t < f64::from(f32::MIN) {
        f32::NEG_INFINITY
    } else {
        otsu::floor_f32(t)
    };
    // 0xFF or 0x00 from the comparison, flipped to `bg` when not above
    // (`fg` and `bg` are 255 and 0, one way or the other): no branch, so
    // noisy images cost what smooth ones do, and the loop vectorizes.
    debug_assert_eq!(fg ^ bg, 255);
    out.par_rows(ctx, |y, row| {
        for (o, &p) in row.iter_mut().zip(src.row(y)) {
            *o = u8::from(p.to_f32() > t32).wrapping_neg() ^ bg;
        }
    })
}

/// `invert`: the complement of an image in its own range.
#[derive(Debug, Clone, Copy, Default)]
pub struct Invert;

impl Operator for Invert {
    type Params = ();

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "invert",
            "Complements an image: 255 - x, 65535 - x, or 1 - x for floats",
        )
        .description(
            "gray8: 255 - x (so a binary 0/255 image swaps true and false); gray16: 65535 - x; \
                 grayf32: 1 - x, the skimage.util.invert convention for floats, which assumes values \
                 in [0, 1] (values outside are mirrored about 0.5 all the same; NaN stays NaN). \
                 Applying it twice gives the input back: exactly for the integer formats, and for \
                 floats exactly when 1 - x is representable (every x in [0.5, 1], and every multiple \
                 of 2^-24 in [0, 1], such as k/256), otherwise within one rounding of 1 - x.",
        )
        .input(
            PortSpec::image("image", &PixelFormat::ALL).doc("Image to complement (gray8, gray16 or grayf32)"),
        )
        .output(
            PortSpec::image("image", &PixelFormat::ALL)
                .same_format_as("image")
                .same_size_as("image")
                .doc("The complement, in the input's format and size"),
        )
    }

    fn run(&self, ctx: &RunContext<'_>, _: &()) -> Result<(), OpError> {
        match ctx.image("image")? {
            AnyImage::Gray8(src) => invert_into(ctx, src, |p: u8| 255 - p),
            AnyImage::Gray16(src) => invert_into(ctx, src, |p: u16| 65535 - p),
            AnyImage::GrayF32(src) => invert_into(ctx, src, |p: f32| 1.0 - p),
        }
    }
}

fn invert_into<T: mmpipe_plugin_api::Pixel>(
    ctx: &RunContext<'_>,
    src: ImageView<'_, T>,
    f: impl Fn(T) -> T + Sync,
) -> Result<(), OpError> {
    let mut out = ctx.alloc_for_overwrite::<T>("image", src.width(), src.height())?;
    out.par_rows(ctx, |y, row| {
        for (o, &p) in row.iter_mut().zip(src.row(y)) {
            *o = f(p);
        }
    })
}

mmpipe_plugin_api::export_plugin! {
    name: "pointwise",
    version: env!("CARGO_PKG_VERSION"),
    operators: [Threshold, Invert, Combine],
    unmangled_entry_unless: "linked",
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod combine_tests;
