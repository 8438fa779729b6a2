//! `combine`: a weighted sum of up to four images, each optionally
//! normalised, plus a bias.
//!
//! Step 3 of the improved land map (the paper's Table 3) merges the
//! smoothed image, its gradient and its local variance "by means of the
//! creation of a new image, where lower intensity pixels represent a higher
//! probability of being classified as an obstacle". The paper does not say
//! how; a weighted sum is the simplest merge whose weights can be read and
//! tuned, and it is what OpenCV users already write with `cv2.addWeighted`
//! (`alpha·a + beta·b + gamma`), here for up to four images.
//!
//! The three cues live on different scales (grey levels, half grey-level
//! differences, squared grey levels), so each input can first be brought to
//! a common one: `normalize = "max"` divides an image by its largest
//! absolute value (`a / max|a|`), `"range"` maps its `min..max` onto `0..1`
//! (`skimage.exposure.rescale_intensity(a, out_range=(0, 1))`). Each image
//! is normalised by its own extremes, over its finite pixels. The sum is
//! computed per pixel in f64 and stored as grayf32 (or, with `output`,
//! rounded and saturated to gray8 / gray16).

use mmpipe_plugin_api::{
    param_enum, params, AnyImage, ImageView, OpError, OpSchema, Operator, Pixel, PixelFormat, PortSpec,
    RunContext,
};

/// The input ports, in order; `a` is required.
pub const PORTS: [&str; 4] = ["a", "b", "c", "d"];

param_enum! {
    /// How each input is scaled before weighting.
    pub enum Normalize {
        /// As it is.
        None = "none",
        /// Divided by its largest absolute finite value (left as it is when
        /// that is 0 or there is no finite pixel).
        Max = "max",
        /// `(x − min) / (max − min)` over its finite pixels (0 everywhere when
        /// the image is constant or has no finite pixel).
        Range = "range",
    }
}

param_enum! {
    /// The format of the sum.
    pub enum Output {
        /// The sum as it is, in `f32`.
        GrayF32 = "grayf32",
        /// Rounded to nearest and saturated to `0..=255`.
        Gray8 = "gray8",
        /// Rounded to nearest and saturated to `0..=65535`.
        Gray16 = "gray16",
    }
}

params! {
    /// Parameters of `combine`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct CombineParams {
        /// Weight of input `a` (after normalisation)
        pub weight_a: f64 = 1.0,
        /// Weight of input `b` (after normalisation)
        pub weight_b: f64 = 1.0,
        /// Weight of input `c` (after normalisation)
        pub weight_c: f64 = 1.0,
        /// Weight of input `d` (after normalisation)
        pub weight_d: f64 = 1.0,
        /// Scaling of each input before weighting: none; max = x / max|x|; range = (x - min) / (max - min)
        pub normalize: Normalize = Normalize::None,
        /// Constant added to the sum
        pub bias: f64 = 0.0,
        /// Output format: grayf32 keeps the sum; gray8 and gray16 round to nearest and saturate
        pub output: Output = Output::GrayF32,
    }
}

impl CombineParams {
    /// The weights of the inputs, in the order of [`PORTS`].
    pub fn weights(&self) -> [f64; 4] {
        [self.weight_a, self.weight_b, self.weight_c, self.weight_d]
    }
}

impl Normalize {
    /// The affine map `x ↦ scale·x + offset` that normalises an image with
    /// finite extremes `min..max` (`None` when it has no finite pixel).
    pub fn affine(self, extremes: Option<(f64, f64)>) -> (f64, f64) {
        match (self, extremes) {
            (Normalize::None, _) | (_, None) => (1.0, 0.0),
            (Normalize::Max, Some((lo, hi))) => {
                let m = lo.abs().max(hi.abs());
                if m > 0.0 {
                    (1.0 / m, 0.0)
                } else {
                    (1.0, 0.0)
                }
            }
            (Normalize::Range, Some((lo, hi))) => {
                if hi > lo {
                    let s = 1.0 / (hi - lo);
                    (s, -lo * s)
                } else {
                    (0.0, 0.0)
                }
            }
        }
    }
}

/// One connected input, weighted through an affine map, added row by row.
trait Source: Sync {
    /// Adds this input's row `y` into `acc`.
    fn add_row(&self, y: usize, acc: &mut [f64]);
}

struct Term<'a, T> {
    view: ImageView<'a, T>,
    /// `weight · scale` and `weight · offset`.
    gain: f64,
    shift: f64,
}

impl<T: Pixel + Into<f64>> Source for Term<'_, T> {
    fn add_row(&self, y: usize, acc: &mut [f64]) {
        for (a, &p) in acc.iter_mut().zip(self.view.row(y)) {
            let v: f64 = p.into();
            *a += self.gain * v + self.shift;
        }
    }
}

/// The smallest and largest finite pixel values of an image.
pub fn finite_extremes<T: Pixel + Into<f64>>(view: ImageView<'_, T>) -> Option<(f64, f64)> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for row in view.rows() {
        for &p in row {
            let v: f64 = p.into();
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    (lo <= hi).then_some((lo, hi))
}

fn term<'a, T: Pixel + Into<f64>>(
    view: ImageView<'a, T>,
    weight: f64,
    normalize: Normalize,
) -> Box<dyn Source + 'a> {
    let extremes = if normalize == Normalize::None {
        None
    } else {
        finite_extremes(view)
    };
    let (scale, offset) = normalize.affine(extremes);
    Box::new(Term {
        view,
        gain: weight * scale,
        shift: weight * offset,
    })
}

/// Rounds to nearest (half away from zero) and saturates into `0..=max`;
/// NaN gives 0 (the `gaussian` operator's integer conversion).
fn saturate(v: f64, max: f64) -> f64 {
    if v.is_nan() {
        0.0
    } else {
        v.round().clamp(0.0, max)
    }
}

/// `combine`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Combine;

impl Operator for Combine {
    type Params = CombineParams;

    fn schema(&self) -> OpSchema {
        let mut s = OpSchema::new(
            "combine",
            "Weighted sum of up to four images, each optionally normalised, plus a bias (Table 3 step 3)",
        )
        .description(
            "out = weight_a * n(a) + weight_b * n(b) + weight_c * n(c) + weight_d * n(d) + bias, \
             per pixel, in f64, over the connected inputs (a generalised cv2.addWeighted). n is \
             `normalize`, applied to each image separately: none = the values as they are; max = \
             divided by the image's largest absolute value (its maximum, for a non-negative image \
             such as a gradient or a variance); range = (x - min) / (max - min), the image's own \
             min..max mapped onto 0..1 (skimage.exposure.rescale_intensity). Extremes are taken over \
             finite pixels; an image whose largest absolute value is 0 is left as it is by max, a constant image \
             becomes 0 by range; NaN and infinities propagate. Inputs may have any formats and must \
             all have the size of `a`; weights of unconnected ports are ignored. The improved land \
             map (Table 3 step 3) merges the smoothed image, its morphological gradient and its \
             local variance this way: a positive weight on the intensity and negative ones on the \
             edge and texture cues, so that low values mean likely obstacle. Output grayf32 by \
             default; gray8 and gray16 round to nearest and saturate (NaN gives 0).",
        );
        for (i, port) in PORTS.into_iter().enumerate() {
            let spec = PortSpec::image(port, &PixelFormat::ALL);
            s = s.input(if i == 0 {
                spec.doc("First image (any format); sets the output size")
            } else {
                spec.optional().doc(
                    "Another image (any format), the size of `a`; left out of the sum when not connected",
                )
            });
        }
        s.output(
            PortSpec::image("image", &PixelFormat::ALL)
                .same_size_as("a")
                .format_param("output")
                .doc("The weighted sum, the size of `a`, in the format set by `output`"),
        )
    }

    fn run(&self, ctx: &RunContext<'_>, params: &CombineParams) -> Result<(), OpError> {
        let (normalize, bias) = (params.normalize, params.bias);
        let a = ctx.image("a")?;
        let (w, h) = (a.width(), a.height());
        let mut terms: Vec<Box<dyn Source + '_>> = Vec::new();
        for (port, weight) in PORTS.into_iter().zip(params.weights()) {
            if port != "a" && !ctx.has_input(port) {
                continue;
            }
            let img = ctx.image(port)?;
            if (img.width(), img.height()) != (w, h) {
                return Err(OpError::invalid_input(format!(
                    "input `{port}` is {}x{} but input `a` is {w}x{h}: combine needs images of one size",
                    img.width(),
                    img.height()
                )));
            }
            terms.push(match img {
                AnyImage::Gray8(v) => term(v, weight, normalize),
                AnyImage::Gray16(v) => term(v, weight, normalize),
                AnyImage::GrayF32(v) => term(v, weight, normalize),
            });
        }
        // The sum of row y, in f64, in port order (so results do not depend
        // on the thread count).
        let sum_row = |y: usize| {
            let mut acc = vec![bias; w];
            for t in &terms {
                t.add_row(y, &mut acc);
            }
            acc
        };
        match params.output {
            Output::GrayF32 => {
                let mut out = ctx.alloc_for_overwrite::<f32>("image", w, h)?;
                out.par_rows(ctx, |y, row| {
                    for (o, v) in row.iter_mut().zip(sum_row(y)) {
                        *o = v as f32;
                    }
                })
            }
            Output::Gray8 => {
                let mut out = ctx.alloc_for_overwrite::<u8>("image", w, h)?;
                out.par_rows(ctx, |y, row| {
                    for (o, v) in row.iter_mut().zip(sum_row(y)) {
                        *o = saturate(v, 255.0) as u8;
                    }
                })
            }
            Output::Gray16 => {
                let mut out = ctx.alloc_for_overwrite::<u16>("image", w, h)?;
                out.par_rows(ctx, |y, row| {
                    for (o, v) in row.iter_mut().zip(sum_row(y)) {
                        *o = saturate(v, 65535.0) as u16;
                    }
                })
            }
        }
    }
}
