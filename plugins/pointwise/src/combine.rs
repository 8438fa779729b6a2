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
    AnyImage, ImageView, OpError, OpSchema, Operator, ParamSpec, Pixel, PixelFormat, PortSpec, RunContext,
};

/// The input ports, in order; `a` is required.
pub const PORTS: [&str; 4] = ["a", "b", "c", "d"];

/// How each input is scaled before weighting.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Normalize {
    /// As it is.
    None,
    /// Divided by its largest absolute finite value (left as it is when
    /// that is 0 or there is no finite pixel).
    Max,
    /// `(x − min) / (max − min)` over its finite pixels (0 everywhere when
    /// the image is constant or has no finite pixel).
    Range,
}

impl Normalize {
    /// Reads the parameter value.
    pub fn from_name(name: &str) -> Result<Self, OpError> {
        match name {
            "none" => Ok(Normalize::None),
            "max" => Ok(Normalize::Max),
            "range" => Ok(Normalize::Range),
            other => Err(OpError::invalid_param(format!(
                "parameter `normalize` must be one of \"none\", \"max\", \"range\", got \"{other}\""
            ))),
        }
    }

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
        s = s.output(
            PortSpec::image("image", &PixelFormat::ALL)
                .same_size_as("a")
                .format_param("output")
                .doc("The weighted sum, the size of `a`, in the format set by `output`"),
        );
        for port in PORTS {
            s = s.param(
                ParamSpec::float(&format!("weight_{port}"), None, None)
                    .default(1.0)
                    .doc(&format!("Weight of input `{port}` (after normalisation)")),
            );
        }
        s.param(
            ParamSpec::enumeration("normalize", &["none", "max", "range"])
                .default("none")
                .doc("Scaling of each input before weighting: none; max = x / max|x|; range = (x - min) / (max - min)"),
        )
        .param(
            ParamSpec::float("bias", None, None)
                .default(0.0)
                .doc("Constant added to the sum"),
        )
        .param(
            ParamSpec::enumeration("output", &["grayf32", "gray8", "gray16"])
                .default("grayf32")
                .doc("Output format: grayf32 keeps the sum; gray8 and gray16 round to nearest and saturate"),
        )
    }

    fn run(&self, ctx: &RunContext<'_>) -> Result<(), OpError> {
        let normalize = Normalize::from_name(ctx.str("normalize")?)?;
        let bias = ctx.f64("bias")?;
        let a = ctx.image("a")?;
        let (w, h) = (a.width(), a.height());
        let mut terms: Vec<Box<dyn Source + '_>> = Vec::new();
        for port in PORTS {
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
            let weight = ctx.f64(&format!("weight_{port}"))?;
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
        match ctx.str("output")? {
            "grayf32" => {
                let mut out = ctx.alloc_for_overwrite::<f32>("image", w, h)?;
                out.par_rows(ctx, |y, row| {
                    for (o, v) in row.iter_mut().zip(sum_row(y)) {
                        *o = v as f32;
                    }
                })
            }
            "gray8" => {
                let mut out = ctx.alloc_for_overwrite::<u8>("image", w, h)?;
                out.par_rows(ctx, |y, row| {
                    for (o, v) in row.iter_mut().zip(sum_row(y)) {
                        *o = saturate(v, 255.0) as u8;
                    }
                })
            }
            "gray16" => {
                let mut out = ctx.alloc_for_overwrite::<u16>("image", w, h)?;
                out.par_rows(ctx, |y, row| {
                    for (o, v) in row.iter_mut().zip(sum_row(y)) {
                        *o = saturate(v, 65535.0) as u16;
                    }
                })
            }
            other => Err(OpError::invalid_param(format!(
                "parameter `output` must be one of \"grayf32\", \"gray8\", \"gray16\", got \"{other}\""
            ))),
        }
    }
}
