//! # mmpipe-geodesic
//!
//! Geodesic morphology: operators that propagate values through an image
//! under a constraint, all built on one kernel, morphological
//! reconstruction ([`reconstruct`], Vincent's fast hybrid algorithm, which
//! lives in the plugin API so that other plugins can build on it too):
//!
//! | operator | what | built as |
//! |---|---|---|
//! | `reconstruct` | reconstruction by dilation or erosion | Vincent 1993 |
//! | `fill_holes` | fill the regions not connected to the border | reconstruction by erosion from the border |
//! | `hysteresis` | keep weak pixels connected to strong ones | reconstruction of `> high` under `> low` |
//! | `h_maxima`, `h_minima` | regional extrema of height ≥ h | reconstruction of the image shifted by h |
//!
//! Why a family of its own: the paper's operators are local windows
//! (erosion, dilation and what is built from them); these are global — a
//! pixel's result may depend on a pixel at the other end of the image — so
//! they cannot be split into tiles (the Python package's `mmpipe.dask`
//! refuses them for that reason) and their cost depends on the image's
//! content, not only its size.
//!
//! The semantics follow scikit-image where it has the operator
//! (`skimage.morphology.reconstruction`, `h_maxima`, `h_minima`,
//! `skimage.filters.apply_hysteresis_threshold`) and scipy's
//! `binary_fill_holes` for binary hole filling, with the same default
//! connectivities; `dev/bench/geodesic_skimage.py` compares them pixel for
//! pixel on the shared images. Binary results are gray8 0/255, as
//! everywhere in mmpipe (scikit-image returns 0/1 or booleans).
#![forbid(unsafe_code)]

pub use mmpipe_plugin_api::reconstruction as reconstruct;

#[cfg(test)]
mod reconstruct_tests;

use mmpipe_plugin_api::{
    param_enum, params, AnyImage, ImageView, OpError, OpSchema, Operator, Pixel, PixelFormat, PortSpec,
    RunContext,
};
use reconstruct::{Connectivity, InputError, Level, Levels, Method};

param_enum! {
    /// Which reconstruction `reconstruct` computes.
    pub enum MethodParam {
        /// By dilation: marker <= mask; the marker's maxima spread under the mask.
        Dilation = "dilation",
        /// By erosion: marker >= mask; the marker's minima spread above the mask.
        Erosion = "erosion",
    }
}

impl From<MethodParam> for Method {
    fn from(m: MethodParam) -> Self {
        match m {
            MethodParam::Dilation => Method::Dilation,
            MethodParam::Erosion => Method::Erosion,
        }
    }
}

fn connectivity(n: u8) -> Connectivity {
    Connectivity::from_count(n).expect("the parameter is checked to be 4 or 8")
}

/// An image's pixels as [`Levels`].
fn levels<T: Level + Pixel>(view: &ImageView<'_, T>) -> Levels<T> {
    Levels::from_rows(view.width(), view.height(), view.rows())
}

/// Writes `levels` to output port `port`.
fn write<T: Level + Pixel>(ctx: &RunContext<'_>, port: &str, levels: &Levels<T>) -> Result<(), OpError> {
    let mut out = ctx.alloc_for_overwrite::<T>(port, levels.width, levels.height)?;
    for y in 0..levels.height {
        out.row_mut(y)
            .copy_from_slice(&levels.data[y * levels.width..(y + 1) * levels.width]);
    }
    Ok(())
}

/// Writes a binary result (true = 255) to output port `image`.
fn write_binary(ctx: &RunContext<'_>, width: usize, height: usize, on: &[bool]) -> Result<(), OpError> {
    let mut out = ctx.alloc_for_overwrite::<u8>("image", width, height)?;
    for y in 0..height {
        for (o, &b) in out.row_mut(y).iter_mut().zip(&on[y * width..(y + 1) * width]) {
            *o = if b { 255 } else { 0 };
        }
    }
    Ok(())
}

fn input_error(e: InputError, method: Method) -> OpError {
    let hint = match (&e, method) {
        (InputError::Order { .. }, Method::Dilation) => {
            "; reconstruction by dilation needs marker <= mask everywhere (as skimage requires): \
             take the pixelwise minimum of the two first"
        }
        (InputError::Order { .. }, Method::Erosion) => {
            "; reconstruction by erosion needs marker >= mask everywhere: take the pixelwise \
             maximum of the two first"
        }
        _ => "",
    };
    OpError::invalid_input(format!("{e}{hint}"))
}

// ---------------------------------------------------------------------------
// reconstruct
// ---------------------------------------------------------------------------

params! {
    /// Parameters of `reconstruct`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct ReconstructParams {
        /// dilation (marker <= mask, the default, as skimage) or erosion (marker >= mask)
        pub method: MethodParam = MethodParam::Dilation,
        /// Neighbours a value propagates to: 8 (edges and corners; skimage's and MATLAB's default in
        /// 2-D) or 4 (edges only; ITK's default)
        #[param(one_of(&[4, 8]))]
        pub connectivity: u8 = 8,
    }
}

/// `reconstruct`: morphological reconstruction by dilation or erosion.
#[derive(Debug, Clone, Copy, Default)]
pub struct Reconstruct;

impl Operator for Reconstruct {
    type Params = ReconstructParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "reconstruct",
            "Morphological reconstruction of a marker under (by dilation) or above (by erosion) a mask",
        )
        .description(
            "Reconstruction by dilation: the limit of geodesic dilations J <- min(dilate(J), I) of the \
             marker J under the mask I, with the elementary 4- or 8-neighbourhood; every regional maximum \
             of the marker spreads over the part of the mask it reaches without climbing. By erosion: the \
             dual (J >= I, geodesic erosions max(erode(J), I)). Computed with Vincent's fast hybrid \
             algorithm (two raster scans and a FIFO queue, IEEE TIP 1993), exactly: equal pixel for pixel \
             to skimage.morphology.reconstruction with the same connectivity (its default footprint is \
             the 8-neighbourhood). Pixels outside the image are ignored. The marker must lie on the right \
             side of the mask everywhere (an error names the first pixel that does not, as skimage \
             refuses it); NaN is refused.",
        )
        .input(PortSpec::image("marker", &PixelFormat::ALL).doc("Marker (seed) J, in the mask's format"))
        .input(PortSpec::image("mask", &PixelFormat::ALL).doc("Mask I (gray8, gray16 or grayf32)"))
        .output(
            PortSpec::image("image", &PixelFormat::ALL)
                .same_format_as("mask")
                .same_size_as("mask")
                .doc("The reconstruction, in the mask's format and size"),
        )
    }

    fn run(&self, ctx: &RunContext<'_>, p: &ReconstructParams) -> Result<(), OpError> {
        let method = Method::from(p.method);
        let c = connectivity(p.connectivity);
        fn go<T: Level + Pixel>(
            ctx: &RunContext<'_>,
            marker: ImageView<'_, T>,
            mask: ImageView<'_, T>,
            method: Method,
            c: Connectivity,
        ) -> Result<(), OpError> {
            let rec = reconstruct::reconstruct(&levels(&marker), &levels(&mask), method, c)
                .map_err(|e| input_error(e, method))?;
            write(ctx, "image", &rec)
        }
        match (ctx.image("marker")?, ctx.image("mask")?) {
            (AnyImage::Gray8(j), AnyImage::Gray8(i)) => go(ctx, j, i, method, c),
            (AnyImage::Gray16(j), AnyImage::Gray16(i)) => go(ctx, j, i, method, c),
            (AnyImage::GrayF32(j), AnyImage::GrayF32(i)) => go(ctx, j, i, method, c),
            (j, i) => Err(OpError::invalid_input(format!(
                "the marker is {} but the mask is {}; give both in one format",
                j.format().name(),
                i.format().name()
            ))),
        }
    }
}

// ---------------------------------------------------------------------------
// fill_holes
// ---------------------------------------------------------------------------

params! {
    /// Parameters of `fill_holes`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct FillHolesParams {
        /// Connectivity of the background that reaches in from the border: 4 (the default, as
        /// scipy.ndimage.binary_fill_holes and MATLAB's imfill) or 8 (fewer holes: a diagonal gap
        /// lets the outside in)
        #[param(one_of(&[4, 8]))]
        pub connectivity: u8 = 4,
    }
}

/// `fill_holes`: fills the regions that the border cannot reach.
#[derive(Debug, Clone, Copy, Default)]
pub struct FillHoles;

impl Operator for FillHoles {
    type Params = FillHolesParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "fill_holes",
            "Fill the holes of an image: the dark regions not connected to its border",
        )
        .description(
            "Reconstruction by erosion of a marker that equals the image on its border and the \
                 format's maximum inside, above the image (Soille): every dark region that does not \
                 reach the border (a hole) is raised to the lowest level of its surroundings. On a \
                 binary image (0/255) this is binary hole filling, equal to \
                 scipy.ndimage.binary_fill_holes with the same connectivity; on grey levels it fills \
                 basins (regional minima not connected to the border).",
        )
        .input(PortSpec::image("image", &PixelFormat::ALL).doc("Image (binary 0/255, or grey levels)"))
        .output(
            PortSpec::image("image", &PixelFormat::ALL)
                .same_format_as("image")
                .same_size_as("image")
                .doc("The image with its holes filled, in its format and size"),
        )
    }

    fn run(&self, ctx: &RunContext<'_>, p: &FillHolesParams) -> Result<(), OpError> {
        let c = connectivity(p.connectivity);
        fn go<T: Level + Pixel>(
            ctx: &RunContext<'_>,
            img: ImageView<'_, T>,
            c: Connectivity,
        ) -> Result<(), OpError> {
            let mask = levels(&img);
            let (w, h) = (mask.width, mask.height);
            let border = |x: usize, y: usize| x == 0 || y == 0 || x + 1 == w || y + 1 == h;
            let marker = Levels::from_fn(
                w,
                h,
                |x, y| if border(x, y) { mask.get(x, y) } else { T::HIGHEST },
            );
            let filled = reconstruct::reconstruct(&marker, &mask, Method::Erosion, c)
                .map_err(|e| input_error(e, Method::Erosion))?;
            write(ctx, "image", &filled)
        }
        match ctx.image("image")? {
            AnyImage::Gray8(v) => go(ctx, v, c),
            AnyImage::Gray16(v) => go(ctx, v, c),
            AnyImage::GrayF32(v) => go(ctx, v, c),
        }
    }
}

// ---------------------------------------------------------------------------
// hysteresis
// ---------------------------------------------------------------------------

params! {
    /// Parameters of `hysteresis`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct HysteresisParams {
        /// Lower threshold: pixels above it may be kept (lowered to `high` when above it, as skimage
        /// does)
        #[param(unit("grey level"))]
        pub low: f64,
        /// Upper threshold: pixels above it are kept, with every pixel above `low` connected to them
        #[param(unit("grey level"))]
        pub high: f64,
        /// Neighbours that connect: 4 (the default, as skimage.filters.apply_hysteresis_threshold)
        /// or 8 (as the hysteresis inside Canny detectors)
        #[param(one_of(&[4, 8]))]
        pub connectivity: u8 = 4,
        /// Read `low` and `high` as fractions of the image's largest value (NaN left out), as MGT
        /// = f * max rho, instead of grey levels
        pub relative: bool = false,
    }
}

/// `hysteresis`: thresholding with two thresholds.
#[derive(Debug, Clone, Copy, Default)]
pub struct Hysteresis;

impl Operator for Hysteresis {
    type Params = HysteresisParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "hysteresis",
            "Hysteresis thresholding: pixels above `low` that are connected to a pixel above `high`",
        )
        .description(
            "Keeps every pixel whose value is above `low` (strictly) and whose connected component of \
             such pixels holds a pixel above `high` (strictly): the reconstruction by dilation of the \
             mask `> high` under the mask `> low`. A `low` above `high` is lowered to `high`. Equal to \
             skimage.filters.apply_hysteresis_threshold (4-connected by default; its `low` compares in \
             f64, and so do both thresholds here: a grayf32 pixel is widened exactly). With `relative = \
             true` both thresholds are fractions of the image's largest value (NaN left out), as MGT \
             is a fraction of the largest gradient. NaN pixels are never kept.",
        )
        .input(
            PortSpec::image("image", &PixelFormat::ALL)
                .doc("Image (gray8, gray16 or grayf32), e.g. an edge strength"),
        )
        .output(
            PortSpec::image("image", &[PixelFormat::Gray8])
                .same_size_as("image")
                .doc("Binary result: 255 on kept pixels, 0 elsewhere"),
        )
    }

    fn run(&self, ctx: &RunContext<'_>, p: &HysteresisParams) -> Result<(), OpError> {
        let c = connectivity(p.connectivity);
        let img = ctx.image("image")?;
        let scale = if p.relative { image_max(&img) } else { 1.0 };
        let (low, high) = (p.low.min(p.high) * scale, p.high * scale);
        fn go<T: Level + Pixel>(
            ctx: &RunContext<'_>,
            img: ImageView<'_, T>,
            low: f64,
            high: f64,
            c: Connectivity,
        ) -> Result<(), OpError> {
            let kept = hysteresis(&levels(&img), low, high, c);
            write_binary(ctx, img.width(), img.height(), &kept)
        }
        match img {
            AnyImage::Gray8(v) => go(ctx, v, low, high, c),
            AnyImage::Gray16(v) => go(ctx, v, low, high, c),
            AnyImage::GrayF32(v) => go(ctx, v, low, high, c),
        }
    }
}

/// The largest value of an image, NaN left out (−inf when there is none).
fn image_max(img: &AnyImage<'_>) -> f64 {
    fn go<T: Level + Pixel>(v: &ImageView<'_, T>) -> f64 {
        v.rows()
            .flat_map(|r| r.iter())
            .map(|p| p.to_f64())
            .filter(|p| !p.is_nan())
            .fold(f64::NEG_INFINITY, f64::max)
    }
    match img {
        AnyImage::Gray8(v) => go(v),
        AnyImage::Gray16(v) => go(v),
        AnyImage::GrayF32(v) => go(v),
    }
}

/// Hysteresis thresholding of `img` (`low <= high`): the pixels above `low`
/// connected to a pixel above `high`, row-major.
pub fn hysteresis<T: Level>(img: &Levels<T>, low: f64, high: f64, c: Connectivity) -> Vec<bool> {
    let (w, h) = (img.width, img.height);
    let above = |t: f64| Levels::from_fn(w, h, |x, y| if img.get(x, y).to_f64() > t { 1u8 } else { 0 });
    let (weak, strong) = (above(low), above(high));
    let kept = reconstruct::reconstruct(&strong, &weak, Method::Dilation, c)
        .expect("the strong pixels are weak pixels too");
    kept.data.iter().map(|&v| v != 0).collect()
}

// ---------------------------------------------------------------------------
// h_maxima, h_minima
// ---------------------------------------------------------------------------

params! {
    /// Parameters of `h_maxima` and `h_minima`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct HExtremaParams {
        /// Smallest height (depth for h_minima) of the extrema kept, in the image's grey levels
        #[param(above(0.0), unit("grey level"))]
        pub h: f64,
        /// Neighbours that connect: 8 (the default, skimage's 3x3 footprint) or 4
        #[param(one_of(&[4, 8]))]
        pub connectivity: u8 = 8,
    }
}

/// `h_maxima`: the regional maxima of height at least h.
#[derive(Debug, Clone, Copy, Default)]
pub struct HMaxima;

/// `h_minima`: the regional minima of depth at least h.
#[derive(Debug, Clone, Copy, Default)]
pub struct HMinima;

fn h_extrema_schema(name: &str, maxima: bool) -> OpSchema {
    let (summary, body) = if maxima {
        (
            "The regional maxima of height at least h (h-maxima), as a binary mask",
            "The reconstruction by dilation R of the image shifted down by h under the image; the \
             pixels where image - R >= h are the maxima whose height (the descent needed to reach a \
             higher maximum) is at least h, and the global maxima. Equal to skimage.morphology.h_maxima, \
             including its arithmetic: on gray8 and gray16 an integral h shifts with clipping at 0, a \
             fractional h works in f64 with skimage's rounding allowance; on grayf32 the shift is \
             image - h - 2e-6*|image| in f32. An h above the image's range gives no pixel.",
        )
    } else {
        (
            "The regional minima of depth at least h (h-minima), as a binary mask",
            "The reconstruction by erosion R of the image shifted up by h above the image; the pixels \
             where R - image >= h are the minima whose depth is at least h, and the global minima. \
             Equal to skimage.morphology.h_minima, including its arithmetic (the dual of h_maxima's). \
             An h above the image's range gives no pixel.",
        )
    };
    OpSchema::new(name, summary)
        .description(&format!("{body} NaN and infinite pixels are refused."))
        .input(PortSpec::image("image", &PixelFormat::ALL).doc("Image (gray8, gray16 or grayf32)"))
        .output(
            PortSpec::image("image", &[PixelFormat::Gray8])
                .same_size_as("image")
                .doc("Binary mask: 255 on the extrema, 0 elsewhere"),
        )
}

impl Operator for HMaxima {
    type Params = HExtremaParams;

    fn schema(&self) -> OpSchema {
        h_extrema_schema("h_maxima", true)
    }

    fn run(&self, ctx: &RunContext<'_>, p: &HExtremaParams) -> Result<(), OpError> {
        run_h_extrema(ctx, p, true)
    }
}

impl Operator for HMinima {
    type Params = HExtremaParams;

    fn schema(&self) -> OpSchema {
        h_extrema_schema("h_minima", false)
    }

    fn run(&self, ctx: &RunContext<'_>, p: &HExtremaParams) -> Result<(), OpError> {
        run_h_extrema(ctx, p, false)
    }
}

fn run_h_extrema(ctx: &RunContext<'_>, p: &HExtremaParams, maxima: bool) -> Result<(), OpError> {
    let c = connectivity(p.connectivity);
    let img = ctx.image("image")?;
    let (w, h) = (img.width(), img.height());
    let on = match img {
        AnyImage::Gray8(v) => h_extrema_integer(&levels(&v), p.h, maxima, c),
        AnyImage::Gray16(v) => h_extrema_integer(&levels(&v), p.h, maxima, c),
        AnyImage::GrayF32(v) => {
            let l = levels(&v);
            if let Some(i) = l.data.iter().position(|v| !v.is_finite()) {
                return Err(OpError::invalid_input(format!(
                    "the image is {} at [{}, {}]; h-extrema need finite values",
                    l.data[i],
                    i % w,
                    i / w
                )));
            }
            h_extrema_f32(&l, p.h, maxima, c)
        }
    };
    write_binary(ctx, w, h, &on)
}

/// An integer level (u8, u16) for the h-extrema's integer arithmetic.
pub trait IntegerLevel: Level {
    /// `v − h` clipped at 0 (`h` in range).
    fn sub_clip(self, h: u32) -> Self;
    /// `v + h` clipped at the maximum.
    fn add_clip(self, h: u32) -> Self;
}

impl IntegerLevel for u8 {
    fn sub_clip(self, h: u32) -> Self {
        (u32::from(self).saturating_sub(h)) as u8
    }
    fn add_clip(self, h: u32) -> Self {
        (u32::from(self) + h).min(u32::from(u8::MAX)) as u8
    }
}

impl IntegerLevel for u16 {
    fn sub_clip(self, h: u32) -> Self {
        (u32::from(self).saturating_sub(h)) as u16
    }
    fn add_clip(self, h: u32) -> Self {
        (u32::from(self) + h).min(u32::from(u16::MAX)) as u16
    }
}

/// The range `max − min` of the values, as f64 (0 for no pixel).
fn range<T: Level>(img: &Levels<T>) -> f64 {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in &img.data {
        lo = lo.min(v.to_f64());
        hi = hi.max(v.to_f64());
    }
    if img.data.is_empty() {
        0.0
    } else {
        hi - lo
    }
}

/// The pixels where the residue (image − reconstruction for maxima, the
/// reverse for minima, in f64 as skimage computes it) is at least h.
fn residue_at_least<T: Level, U: Level>(img: &Levels<T>, rec: &Levels<U>, h: f64, maxima: bool) -> Vec<bool> {
    img.data
        .iter()
        .zip(&rec.data)
        .map(|(&v, &r)| {
            let residue = if maxima {
                v.to_f64() - r.to_f64()
            } else {
                r.to_f64() - v.to_f64()
            };
            residue >= h
        })
        .collect()
}

/// h-extrema of a gray8 or gray16 image, with skimage's arithmetic: an
/// integral h shifts in the image's type with clipping; a fractional one
/// sends the image to f64 with a rounding allowance of 2e-15·|v|.
pub fn h_extrema_integer<T: IntegerLevel>(
    img: &Levels<T>,
    h: f64,
    maxima: bool,
    c: Connectivity,
) -> Vec<bool> {
    if h > range(img) {
        return vec![false; img.data.len()];
    }
    let (w, ht) = (img.width, img.height);
    if h.fract() == 0.0 {
        // In range, so at most the type's maximum.
        let k = h as u32;
        let shifted = Levels::from_fn(w, ht, |x, y| {
            let v = img.get(x, y);
            if maxima {
                v.sub_clip(k)
            } else {
                v.add_clip(k)
            }
        });
        let method = if maxima { Method::Dilation } else { Method::Erosion };
        let rec = reconstruct::reconstruct(&shifted, img, method, c).expect("the shift keeps the order");
        residue_at_least(img, &rec, h, maxima)
    } else {
        let wide = Levels::from_fn(w, ht, |x, y| img.get(x, y).to_f64());
        h_extrema_float(&wide, h, maxima, c, 2.0 * 1e-15, |v, h| v - h, |v, h| v + h)
    }
}

/// h-extrema of a grayf32 image, in f32 as skimage computes them
/// (`image ∓ h ∓ 2·1e-6·|image|`, h rounded to f32).
pub fn h_extrema_f32(img: &Levels<f32>, h: f64, maxima: bool, c: Connectivity) -> Vec<bool> {
    if f64::from(h as f32) > range(img) {
        return vec![false; img.data.len()];
    }
    h_extrema_float(
        img,
        h,
        maxima,
        c,
        2.0f32 * 1e-6f32,
        |v, h| v - h as f32,
        |v, h| v + h as f32,
    )
}

/// The float path shared by f32 and f64: shift by h and by `resolution·|v|`.
fn h_extrema_float<F>(
    img: &Levels<F>,
    h: f64,
    maxima: bool,
    c: Connectivity,
    resolution: F,
    sub: impl Fn(F, f64) -> F,
    add: impl Fn(F, f64) -> F,
) -> Vec<bool>
where
    F: Level + std::ops::Mul<Output = F> + std::ops::Sub<Output = F> + std::ops::Add<Output = F> + Abs,
{
    let (w, ht) = (img.width, img.height);
    let shifted = Levels::from_fn(w, ht, |x, y| {
        let v = img.get(x, y);
        let allowance = resolution * v.abs();
        if maxima {
            sub(v, h) - allowance
        } else {
            add(v, h) + allowance
        }
    });
    let method = if maxima { Method::Dilation } else { Method::Erosion };
    let rec = reconstruct::reconstruct(&shifted, img, method, c).expect("the shift keeps the order");
    residue_at_least(img, &rec, h, maxima)
}

/// Absolute value, for the float paths.
pub trait Abs {
    /// `|self|`.
    fn abs(self) -> Self;
}

impl Abs for f32 {
    fn abs(self) -> Self {
        f32::abs(self)
    }
}

impl Abs for f64 {
    fn abs(self) -> Self {
        f64::abs(self)
    }
}

mmpipe_plugin_api::export_plugin! {
    name: "geodesic",
    version: env!("CARGO_PKG_VERSION"),
    operators: [Reconstruct, FillHoles, Hysteresis, HMaxima, HMinima],
    unmangled_entry_unless: "linked",
}

#[cfg(test)]
mod tests;
