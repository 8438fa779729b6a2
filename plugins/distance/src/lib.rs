//! # mmpipe-distance
//!
//! The distance plugin: `distance_transform` (exact Euclidean, chessboard and
//! city-block distance to the nearest true pixel) and `delta_p`, Baddeley's
//! Δp error between two binary images (paper, Eq. 7 and 8), which the MGT
//! threshold sweep minimises.
//!
//! Both are built on one exact, linear-time separable transform in
//! [`kernels`]: Δp needs the exact Euclidean distance of every pixel to two
//! sets, and doing that by brute force (or with a chamfer approximation)
//! would make every threshold sweep either slow or wrong. This file is only
//! the operator glue (schemas, parameters, formats).
//!
//! Conventions, chosen to match the SPEC and stated in every schema:
//!
//! * "true" is any non-zero pixel (binary images are 0/255);
//! * the distance of a pixel *in* the target set is 0;
//! * when the target set is empty every distance is `+∞`, which is what
//!   Eq. 7 gives (`inf ∅ = +∞`). Other libraries differ there: scipy's
//!   `distance_transform_edt` returns the distance to a point just above the
//!   top-left corner, `distance_transform_cdt` returns −1, OpenCV about
//!   1.8e19; none of them is a distance to the set;
//! * Δp of an empty set uses `d = +∞`, so `w(d) = c` at every pixel.
#![forbid(unsafe_code)]

pub mod kernels;

#[cfg(test)]
mod fixtures;
#[cfg(test)]
mod tests;

use kernels::{Metric, RowScratch};
use mmpipe_plugin_api::{
    param_enum, params, AnyImage, ImageView, OpError, OpSchema, Operator, PixelFormat, PortSpec, RunContext,
};
use std::cell::RefCell;

fn gray8_input<'a>(ctx: &RunContext<'a>, port: &str) -> Result<ImageView<'a, u8>, OpError> {
    match ctx.image(port)? {
        AnyImage::Gray8(v) => Ok(v),
        other => Err(OpError::unsupported_format(port, other.format())),
    }
}

param_enum! {
    /// Which pixels are the targets of `distance_transform`.
    pub enum Targets {
        /// The true (non-zero) pixels.
        True = "true",
        /// The false (zero) pixels: the transform of the inverted image.
        False = "false",
    }
}

params! {
    /// Parameters of `distance_transform`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct DistanceTransformParams {
        /// Distance between pixels: exact Euclidean sqrt(dx^2 + dy^2), chessboard
        /// max(|dx|, |dy|) (8-connected) or city block |dx| + |dy| (4-connected)
        pub metric: Metric = Metric::Euclidean,
        /// Which pixels are the targets: the true (non-zero) ones, or the false (zero)
        /// ones, i.e. the distance transform of the inverted image
        pub to: Targets = Targets::True,
    }
}

/// `distance_transform`: distance from every pixel to the nearest target
/// pixel, as `grayf32`.
#[derive(Debug, Clone, Copy, Default)]
pub struct DistanceTransform;

impl Operator for DistanceTransform {
    type Params = DistanceTransformParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "distance_transform",
            "Distance from every pixel to the nearest true (or false) pixel: exact Euclidean, chessboard or city block",
        )
        .description(
            "Reads a binary gray8 image (any non-zero pixel is true) and writes, for every pixel, its \
             distance to the nearest target pixel as grayf32: 0 on the target pixels themselves. The \
             target is the true pixels (`to = \"true\"`) or the false ones (`to = \"false\"`, the \
             transform of the inverted image). Metrics: `euclidean` = sqrt(dx^2 + dy^2), exact \
             (separable: column scans, then per row the lower envelope of parabolas, \
             Felzenszwalb-Huttenlocher, linear time; squared distances are exact integers, the square \
             root is taken in f64 and stored as f32); `chessboard` = max(|dx|, |dy|); `cityblock` = |dx| + |dy|. All three are exact \
             and the result does not depend on the thread count. Pixels outside the image are never \
             targets. When there is no target pixel at all every distance is +inf (scipy's \
             distance_transform_edt returns distances to a point above the top-left corner then, \
             distance_transform_cdt -1, OpenCV about 1.8e19). \
             Equals scipy.ndimage.distance_transform_edt(image == 0) (to = \"true\") and \
             distance_transform_cdt(..., metric=\"chessboard\" / \"taxicab\") whenever a target exists.",
        )
        .input(PortSpec::image("image", &[PixelFormat::Gray8]).doc("Binary image: non-zero pixels are true"))
        .output(
            PortSpec::image("image", &[PixelFormat::GrayF32])
                .same_size_as("image")
                .doc("Distance to the nearest target pixel, in pixels (0 on targets, +inf when there is none)"),
        )
    }

    fn run(&self, ctx: &RunContext<'_>, params: &DistanceTransformParams) -> Result<(), OpError> {
        let src = gray8_input(ctx, "image")?;
        let metric = params.metric;
        let to_true = params.to == Targets::True;
        let (w, h) = (src.width(), src.height());
        let mut out = ctx.alloc_for_overwrite::<f32>("image", w, h)?;
        if w == 0 || h == 0 {
            return Ok(());
        }
        if metric == Metric::Chessboard && kernels::chessboard_chamfer(ctx, src, to_true, &mut out)? {
            return Ok(());
        }
        let cols = kernels::vertical_pass(ctx, src, to_true)?;
        thread_local! {
            // Row scratch of this pool thread, reused from row to row.
            static SCRATCH: RefCell<RowScratch> = RefCell::new(RowScratch::default());
        }
        out.par_rows(ctx, |y, row| {
            SCRATCH.with(|sc| {
                let mut sc = sc.borrow_mut();
                let values = kernels::row_values(&cols, y, metric, &mut sc);
                kernels::write_row(values, metric, row);
            })
        })
    }
}

params! {
    /// Parameters of `delta_p`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct DeltaPParams {
        /// Order p >= 1 of the mean (2: root mean square of the clamped distance differences)
        #[param(at_least(1.0))]
        pub p: f64 = 2.0,
        /// Cut-off c > 0: distances are clamped to w(t) = min(t, c) before comparing
        #[param(above(0.0), unit("px"))]
        pub c: f64 = 5.0,
    }
}

/// `delta_p`: Baddeley's Δp between an ideal and an estimated segmentation
/// (paper, Eq. 7 and 8).
#[derive(Debug, Clone, Copy, Default)]
pub struct DeltaP;

impl Operator for DeltaP {
    type Params = DeltaPParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "delta_p",
            "Baddeley's delta_p error between two binary images (paper, Eq. 7 and 8)",
        )
        .description(
            "delta_p(A, G) = [ (1/N) sum over pixels x of |w(d(x, A)) - w(d(x, G))|^p ]^(1/p), with \
             w(t) = min(t, c), d(x, S) the exact Euclidean distance from x to the nearest true \
             (non-zero) pixel of S (0 on S; Eq. 7) and N the number of pixels (Eq. 8). An empty set \
             has d = +inf, so w = c everywhere. 0 <= delta_p <= c, delta_p(A, A) = 0 and it is \
             symmetric. Both images must have the same size. Distances come from an exact \
             linear-time Euclidean distance transform. For c below about 10.95 the pairs of clamped \
             squared distances are counted in integer histograms (no square root per pixel); for \
             larger c the sum is taken in f64 per row in a fixed order. Either way the result is the \
             same for every thread count.",
        )
        .input(
            PortSpec::image("ideal", &[PixelFormat::Gray8])
                .doc("Reference segmentation A (binary: non-zero pixels are true)"),
        )
        .input(
            PortSpec::image("estimate", &[PixelFormat::Gray8])
                .doc("Segmentation G to score against the reference (binary, same size)"),
        )
        .output(PortSpec::scalar("delta_p").doc("The delta_p error, between 0 (identical) and c"))
    }

    fn run(&self, ctx: &RunContext<'_>, params: &DeltaPParams) -> Result<(), OpError> {
        let ideal = gray8_input(ctx, "ideal")?;
        let estimate = gray8_input(ctx, "estimate")?;
        if (ideal.width(), ideal.height()) != (estimate.width(), estimate.height()) {
            return Err(OpError::invalid_input(format!(
                "`ideal` is {}x{} but `estimate` is {}x{}: delta_p compares images of the same size",
                ideal.width(),
                ideal.height(),
                estimate.width(),
                estimate.height()
            )));
        }
        if ideal.width() == 0 || ideal.height() == 0 {
            return Err(OpError::invalid_input(
                "the images have no pixels; delta_p is undefined",
            ));
        }
        let side = ideal_side(ctx, ideal, params.c)?;
        let value = kernels::delta_p_with(ctx, ideal, estimate, side.as_deref(), params.p, params.c)?;
        ctx.set_scalar("delta_p", value)
    }
}

/// The ideal's distances of the last `delta_p` call, kept for the next.
///
/// A sweep compares every trial's estimate with one ideal (the MGT flow's
/// boundary of the ground truth), and half of Δp's work is the ideal's
/// distance transform. So the operator keeps the last ideal's clamped
/// distances, with a copy of the ideal itself, and reuses them when the
/// next call's ideal is the same image (same size, same `c`, the same
/// bytes: a comparison costs one read of the image, against a distance
/// transform). The result is the same to the last bit either way
/// (`kernels::delta_p_with`). One entry, for images up to
/// [`CACHED_PIXELS`]; it holds about 2 bytes per pixel (9 for `c` above
/// the window paths' budget) until the next call replaces it.
static LAST_IDEAL: std::sync::Mutex<Option<std::sync::Arc<kernels::IdealSide>>> = std::sync::Mutex::new(None);

/// The largest ideal, in pixels, whose distances are kept between calls.
pub const CACHED_PIXELS: usize = 1 << 26;

fn ideal_side(
    ctx: &RunContext<'_>,
    ideal: ImageView<'_, u8>,
    c: f64,
) -> Result<Option<std::sync::Arc<kernels::IdealSide>>, OpError> {
    if ideal.width() * ideal.height() > CACHED_PIXELS {
        return Ok(None);
    }
    let last = LAST_IDEAL.lock().unwrap_or_else(|e| e.into_inner()).clone();
    if let Some(side) = last.filter(|side| side.matches(&ideal, c)) {
        return Ok(Some(side));
    }
    let side = std::sync::Arc::new(kernels::IdealSide::new(ctx, ideal, c)?);
    *LAST_IDEAL.lock().unwrap_or_else(|e| e.into_inner()) = Some(side.clone());
    Ok(Some(side))
}

mmpipe_plugin_api::export_plugin! {
    name: "distance",
    version: env!("CARGO_PKG_VERSION"),
    operators: [DistanceTransform, DeltaP],
    unmangled_entry_unless: "linked",
}
