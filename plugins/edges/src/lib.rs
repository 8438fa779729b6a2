//! # mmpipe-edges
//!
//! Edge detection beside the paper's morphological gradient, so that MGT
//! can be compared with what a user would try instead:
//!
//! | operator | what | equal to |
//! |---|---|---|
//! | `sobel` | 3×3 Sobel derivatives, magnitude or direction | `scipy.ndimage.sobel` on both axes |
//! | `canny` | Gaussian, Sobel, non-maximum suppression, hysteresis | `skimage.feature.canny` |
//!
//! Why scikit-image's Canny and not OpenCV's: the two differ in every
//! step (OpenCV does not smooth, uses the L1 magnitude by default,
//! quantizes directions to four sectors, and compares strictly), and
//! scikit-image's is the one a Python user of morphology meets. Its
//! arithmetic is reproduced in f64, step by step and in the same order
//! (the Gaussian as scipy's `correlate1d` with its symmetric-kernel sum,
//! the normalized convolution of the constant border, Sobel with the
//! reflected border, the bilinear suppression with its four sectors), so
//! that the edges are the same pixels; `dev/bench/edges_skimage.py`
//! measures how many differ on the shared images. The hysteresis step is a
//! reconstruction ([`mmpipe_plugin_api::reconstruction`]), 8-connected.
#![forbid(unsafe_code)]

use mmpipe_plugin_api::reconstruction::{self, Connectivity, Levels, Method};
use mmpipe_plugin_api::{
    param_enum, params, AnyImage, ImageView, OpError, OpSchema, Operator, Pixel, PixelFormat, PortSpec,
    RunContext,
};

/// A row-major f64 image.
#[derive(Debug, Clone, PartialEq)]
pub struct Plane {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `height` rows of `width` values.
    pub data: Vec<f64>,
}

impl Plane {
    /// A plane of `value`.
    pub fn filled(width: usize, height: usize, value: f64) -> Self {
        Plane {
            width,
            height,
            data: vec![value; width * height],
        }
    }

    /// From a function of (x, y).
    pub fn from_fn(width: usize, height: usize, f: impl Fn(usize, usize) -> f64) -> Self {
        let data = (0..width * height).map(|i| f(i % width, i / width)).collect();
        Plane { width, height, data }
    }

    /// Value at (x, y).
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> f64 {
        self.data[y * self.width + x]
    }
}

/// How a 1-D correlation extends a line beyond its ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Extend {
    /// Zero outside (scipy's `constant` with cval 0).
    Zero,
    /// Mirrored about the edge, the edge pixel repeated (scipy's
    /// `reflect`: `d c b a | a b c d | d c b a`).
    Reflect,
}

/// Index `i` (which may be out of range) of a line of `n` under `extend`;
/// `None` for a zero.
#[inline]
fn extended(i: isize, n: usize, extend: Extend) -> Option<usize> {
    let n = n as isize;
    if (0..n).contains(&i) {
        return Some(i as usize);
    }
    match extend {
        Extend::Zero => None,
        Extend::Reflect => {
            // Period 2n: i, then mirrored.
            let period = 2 * n;
            let m = i.rem_euclid(period);
            Some(if m < n { m } else { period - 1 - m } as usize)
        }
    }
}

/// A symmetric (`antisymmetric = false`) or antisymmetric 1-D correlation
/// along `axis` (0 = down the columns, 1 = along the rows), in scipy's
/// order: `out = x₀·w₀ + Σ_{j = r..1} (x₋ⱼ ± xⱼ)·w₋ⱼ` with `w` the kernel
/// from `−r` to `r` (so `w₋ⱼ` its left half).
pub fn correlate1d(src: &Plane, kernel: &[f64], axis: usize, extend: Extend, antisymmetric: bool) -> Plane {
    let r = kernel.len() / 2;
    let (w, h) = (src.width, src.height);
    let mut out = Plane::filled(w, h, 0.0);
    let n = if axis == 0 { h } else { w };
    let mut line = vec![0.0f64; n + 2 * r];
    let lines = if axis == 0 { w } else { h };
    for l in 0..lines {
        let at = |i: usize| if axis == 0 { i * w + l } else { l * w + i };
        for (k, v) in line.iter_mut().enumerate() {
            *v = extended(k as isize - r as isize, n, extend).map_or(0.0, |i| src.data[at(i)]);
        }
        for i in 0..n {
            let c = i + r;
            let mut acc = line[c] * kernel[r];
            for j in (1..=r).rev() {
                let pair = if antisymmetric {
                    line[c - j] - line[c + j]
                } else {
                    line[c - j] + line[c + j]
                };
                acc += pair * kernel[r - j];
            }
            out.data[at(i)] = acc;
        }
    }
    out
}

/// NumPy's sum of a float64 array (`a.sum()`): the first element plus the
/// pairwise sum of the rest (eight partial sums for up to 128 elements).
fn numpy_sum(a: &[f64]) -> f64 {
    fn pairwise(a: &[f64]) -> f64 {
        let n = a.len();
        if n < 8 {
            let mut res = 0.0;
            for &v in a {
                res += v;
            }
            res
        } else if n <= 128 {
            let mut r = [0.0f64; 8];
            r.copy_from_slice(&a[..8]);
            let mut i = 8;
            while i < n - n % 8 {
                for (k, rk) in r.iter_mut().enumerate() {
                    *rk += a[i + k];
                }
                i += 8;
            }
            let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
            while i < n {
                res += a[i];
                i += 1;
            }
            res
        } else {
            let mut n2 = n / 2;
            n2 -= n2 % 8;
            pairwise(&a[..n2]) + pairwise(&a[n2..])
        }
    }
    match a.split_first() {
        None => 0.0,
        Some((first, rest)) => first + pairwise(rest),
    }
}

/// scipy's Gaussian kernel (`_gaussian_kernel1d`, order 0): radius
/// `⌊4σ + 0.5⌋`, `exp(−0.5/σ² · x²)` normalized by its NumPy sum.
pub fn gaussian_kernel(sigma: f64) -> Vec<f64> {
    let radius = (4.0 * sigma + 0.5) as i64;
    let scale = -0.5 / (sigma * sigma);
    let phi: Vec<f64> = (-radius..=radius)
        .map(|x| (scale * (x * x) as f64).exp())
        .collect();
    let total = numpy_sum(&phi);
    phi.iter().map(|v| v / total).collect()
}

/// `scipy.ndimage.gaussian_filter(src, sigma, mode, truncate=4)`: down
/// the columns, then along the rows (an axis is skipped for σ ≤ 1e-15).
pub fn gaussian(src: &Plane, sigma: f64, extend: Extend) -> Plane {
    if sigma <= 1e-15 {
        return src.clone();
    }
    let k = gaussian_kernel(sigma);
    let down = correlate1d(src, &k, 0, extend, false);
    correlate1d(&down, &k, 1, extend, false)
}

/// `scipy.ndimage.sobel(src, axis)` with the reflected border: the
/// derivative `[−1, 0, 1]` along `axis`, then `[1, 2, 1]` across it.
pub fn sobel_axis(src: &Plane, axis: usize) -> Plane {
    let d = correlate1d(src, &[-1.0, 0.0, 1.0], axis, Extend::Reflect, true);
    correlate1d(&d, &[1.0, 2.0, 1.0], 1 - axis, Extend::Reflect, false)
}

/// The gradient magnitude `sqrt(gy² + gx²)`, computed as scikit-image does
/// (`gy·gy`, then `+= gx·gx`, then the square root).
pub fn magnitude(gy: &Plane, gx: &Plane) -> Plane {
    let data = gy
        .data
        .iter()
        .zip(&gx.data)
        .map(|(&y, &x)| (y * y + x * x).sqrt())
        .collect();
    Plane {
        width: gy.width,
        height: gy.height,
        data,
    }
}

/// scikit-image's smoothing for Canny: the Gaussian with a zero border,
/// divided by the Gaussian of an image of ones plus f64's epsilon (a
/// normalized convolution, so the border is not darkened).
pub fn canny_smooth(image: &Plane, sigma: f64) -> Plane {
    let smoothed = gaussian(image, sigma, Extend::Zero);
    let ones = gaussian(
        &Plane::filled(image.width, image.height, 1.0),
        sigma,
        Extend::Zero,
    );
    let data = smoothed
        .data
        .iter()
        .zip(&ones.data)
        .map(|(&s, &b)| s / (b + f64::EPSILON))
        .collect();
    Plane {
        width: image.width,
        height: image.height,
        data,
    }
}

/// Bilinear non-maximum suppression (scikit-image's): for each pixel off
/// the one-pixel frame with magnitude `m ≥ low`, the magnitude is
/// interpolated at the two neighbours along the gradient direction, in the
/// sector (of four) that the signs and sizes of `gy` (rows) and `gx`
/// (columns) select; `m` survives when it is at least both. Returns the
/// surviving magnitudes (0 elsewhere).
pub fn suppress(gy: &Plane, gx: &Plane, mag: &Plane, low: f64) -> Plane {
    let (w, h) = (mag.width, mag.height);
    let mut out = Plane::filled(w, h, 0.0);
    if w < 3 || h < 3 {
        return out;
    }
    let m = |x: usize, y: usize| mag.get(x, y);
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let cm = m(x, y);
            // Magnitudes are finite (the input is checked), so this is
            // skimage's `m >= low` test.
            if cm < low {
                continue;
            }
            let (is, js) = (gy.get(x, y), gx.get(x, y));
            let (ai, aj) = (is.abs(), js.abs());
            let same_sign = (is >= 0.0 && js >= 0.0) || (is <= 0.0 && js <= 0.0);
            // (weight, plus side (c1, c2), minus side (c1, c2)), as (x, y).
            let (wgt, p1, p2, q1, q2) = if same_sign {
                if ai >= aj {
                    // 0–45°: mix the vertical and the main diagonal.
                    (aj / ai, (x, y + 1), (x + 1, y + 1), (x, y - 1), (x - 1, y - 1))
                } else {
                    // 45–90°: mix the horizontal and the main diagonal.
                    (ai / aj, (x + 1, y), (x + 1, y + 1), (x - 1, y), (x - 1, y - 1))
                }
            } else if ai <= aj {
                // 90–135°: the horizontal and the anti-diagonal.
                (ai / aj, (x + 1, y), (x + 1, y - 1), (x - 1, y), (x - 1, y + 1))
            } else {
                // 135–180°: the vertical and the anti-diagonal.
                (aj / ai, (x, y - 1), (x + 1, y - 1), (x, y + 1), (x - 1, y + 1))
            };
            let plus = m(p2.0, p2.1) * wgt + m(p1.0, p1.1) * (1.0 - wgt) <= cm;
            if plus && m(q2.0, q2.1) * wgt + m(q1.0, q1.1) * (1.0 - wgt) <= cm {
                out.data[y * w + x] = cm;
            }
        }
    }
    out
}

/// The Canny edges of `image` (already scaled as scikit-image scales it),
/// row-major: smoothing, Sobel, suppression with `low`, then the
/// 8-connected components of the survivors that hold a magnitude ≥ `high`.
pub fn canny(image: &Plane, sigma: f64, low: f64, high: f64) -> Vec<bool> {
    let smoothed = canny_smooth(image, sigma);
    let gx = sobel_axis(&smoothed, 1);
    let gy = sobel_axis(&smoothed, 0);
    let mag = magnitude(&gy, &gx);
    let kept = suppress(&gy, &gx, &mag, low);
    let (w, h) = (image.width, image.height);
    let weak = Levels::from_fn(w, h, |x, y| u8::from(kept.get(x, y) > 0.0));
    let strong = Levels::from_fn(w, h, |x, y| {
        u8::from(kept.get(x, y) > 0.0 && kept.get(x, y) >= high)
    });
    let edges = reconstruction::reconstruct(&strong, &weak, Method::Dilation, Connectivity::Eight)
        .expect("strong pixels are weak pixels too");
    edges.data.iter().map(|&v| v != 0).collect()
}

/// A format's full scale as scikit-image's `dtype_limits` gives it.
fn full_scale(format: PixelFormat) -> f64 {
    match format {
        PixelFormat::Gray8 => 255.0,
        PixelFormat::Gray16 => 65535.0,
        PixelFormat::GrayF32 => 1.0,
    }
}

/// The input as f64: integers times `1/MAX` (scikit-image's `img_as_float`)
/// when `scaled`, else as they are.
fn plane(img: &AnyImage<'_>, scaled: bool) -> Plane {
    fn go<T: Pixel + Into<f64>>(v: &ImageView<'_, T>, factor: f64) -> Plane {
        Plane::from_fn(v.width(), v.height(), |x, y| {
            let p: f64 = v.get(x, y).into();
            if factor == 1.0 {
                p
            } else {
                p * factor
            }
        })
    }
    let factor = if scaled {
        1.0 / full_scale(img.format())
    } else {
        1.0
    };
    match img {
        AnyImage::Gray8(v) => go(v, factor),
        AnyImage::Gray16(v) => go(v, factor),
        AnyImage::GrayF32(v) => go(v, 1.0),
    }
}

fn write_f32(ctx: &RunContext<'_>, p: &Plane) -> Result<(), OpError> {
    let mut out = ctx.alloc_for_overwrite::<f32>("image", p.width, p.height)?;
    for y in 0..p.height {
        for (o, &v) in out
            .row_mut(y)
            .iter_mut()
            .zip(&p.data[y * p.width..(y + 1) * p.width])
        {
            *o = v as f32;
        }
    }
    Ok(())
}

param_enum! {
    /// What `sobel` writes.
    pub enum SobelOutput {
        /// sqrt(gx^2 + gy^2)
        Magnitude = "magnitude",
        /// atan2(gy, gx) in radians, -pi..pi (gy down the rows, gx along them)
        Direction = "direction",
        /// gx, the derivative along the rows (increasing x)
        X = "x",
        /// gy, the derivative down the columns (increasing y)
        Y = "y",
    }
}

params! {
    /// Parameters of `sobel`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct SobelParams {
        /// magnitude (the default), direction, x or y
        pub output: SobelOutput = SobelOutput::Magnitude,
    }
}

/// `sobel`: the 3×3 Sobel gradient.
#[derive(Debug, Clone, Copy, Default)]
pub struct Sobel;

impl Operator for Sobel {
    type Params = SobelParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "sobel",
            "Sobel gradient: magnitude, direction or one derivative (grayf32)",
        )
        .description(
            "The unnormalized 3x3 Sobel derivatives of the image in its own grey levels: gx = \
                 [-1 0 1] along the rows smoothed by [1 2 1] down the columns, gy the transpose, the \
                 border reflected (d c b a | a b c d), computed in f64 and written as f32: equal to \
                 scipy.ndimage.sobel(image, axis) on both axes, and the magnitude to \
                 sqrt(sobel(image, 0)**2 + sobel(image, 1)**2). A step of height s gives a magnitude \
                 of 4s (as in OpenCV's Sobel and Canny). skimage.filters.sobel is this magnitude \
                 divided by 4*sqrt(2) (it normalizes the kernel and averages the two squares).",
        )
        .input(PortSpec::image("image", &PixelFormat::ALL).doc("Image (gray8, gray16 or grayf32)"))
        .output(
            PortSpec::image("image", &[PixelFormat::GrayF32])
                .same_size_as("image")
                .doc("The chosen output, grayf32"),
        )
    }

    fn run(&self, ctx: &RunContext<'_>, p: &SobelParams) -> Result<(), OpError> {
        let img = plane(&ctx.image("image")?, false);
        let result = match p.output {
            SobelOutput::X => sobel_axis(&img, 1),
            SobelOutput::Y => sobel_axis(&img, 0),
            SobelOutput::Magnitude => magnitude(&sobel_axis(&img, 0), &sobel_axis(&img, 1)),
            SobelOutput::Direction => {
                let (gy, gx) = (sobel_axis(&img, 0), sobel_axis(&img, 1));
                let data = gy.data.iter().zip(&gx.data).map(|(&y, &x)| y.atan2(x)).collect();
                Plane {
                    width: img.width,
                    height: img.height,
                    data,
                }
            }
        };
        write_f32(ctx, &result)
    }
}

params! {
    /// Parameters of `canny`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct CannyParams {
        /// Standard deviation of the Gaussian smoothing (0 = none)
        #[param(at_least(0.0), at_most(30.0), unit("px"))]
        pub sigma: f64 = 1.0,
        /// Low threshold on the Sobel magnitude, in the image's grey levels (as skimage: for gray8
        /// a step of height s has magnitude 4s)
        #[param(at_least(0.0), unit("grey level"))]
        pub low: f64,
        /// High threshold on the Sobel magnitude, in the image's grey levels; at least `low`
        #[param(at_least(0.0), unit("grey level"))]
        pub high: f64,
    }
    fn check(&self, _ctx: &mmpipe_plugin_api::CheckContext<'_>) -> Result<(), mmpipe_plugin_api::ParamError> {
        if self.high < self.low {
            return Err(mmpipe_plugin_api::ParamError::invalid(
                "high",
                format!("high ({}) is below low ({}); give high >= low", self.high, self.low),
            ));
        }
        Ok(())
    }
}

/// `canny`: the Canny edge detector with scikit-image's arithmetic.
#[derive(Debug, Clone, Copy, Default)]
pub struct Canny;

impl Operator for Canny {
    type Params = CannyParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new("canny", "Canny edges, as skimage.feature.canny (gray8 0/255)")
            .description(
                "skimage.feature.canny(image, sigma, low, high) step by step in f64: the image as \
                 float (integers times 1/MAX; thresholds divided by the same MAX, so they are in the \
                 image's grey levels), a Gaussian (truncate 4) with a zero border divided by the \
                 Gaussian of ones (normalized convolution), Sobel with the reflected border, the L2 \
                 magnitude, bilinear non-maximum suppression in four sectors (a pixel survives when \
                 its magnitude is at least low and at least both interpolated neighbours; the \
                 one-pixel frame never does), then hysteresis: the 8-connected components of the \
                 survivors that hold a magnitude of at least high. A symmetric step gives a two-pixel \
                 wide edge, as in skimage. grayf32 images are used as they are (skimage's float \
                 range is 0..1), computed in f64 where skimage computes float32 in f32.",
            )
            .input(PortSpec::image("image", &PixelFormat::ALL).doc("Image (gray8, gray16 or grayf32)"))
            .output(
                PortSpec::image("image", &[PixelFormat::Gray8])
                    .same_size_as("image")
                    .doc("Edges: 255 on them, 0 elsewhere"),
            )
    }

    fn run(&self, ctx: &RunContext<'_>, p: &CannyParams) -> Result<(), OpError> {
        let img = ctx.image("image")?;
        let scale = full_scale(img.format());
        let (w, h) = (img.width(), img.height());
        let input = plane(&img, true);
        if let Some(i) = input.data.iter().position(|v| !v.is_finite()) {
            return Err(OpError::invalid_input(format!(
                "the image is {} at [{}, {}]; Canny needs finite values",
                input.data[i],
                i % w,
                i / w
            )));
        }
        let edges = canny(&input, p.sigma, p.low / scale, p.high / scale);
        let mut out = ctx.alloc_for_overwrite::<u8>("image", w, h)?;
        for y in 0..h {
            for (o, &e) in out.row_mut(y).iter_mut().zip(&edges[y * w..(y + 1) * w]) {
                *o = if e { 255 } else { 0 };
            }
        }
        Ok(())
    }
}

mmpipe_plugin_api::export_plugin! {
    name: "edges",
    version: env!("CARGO_PKG_VERSION"),
    operators: [Sobel, Canny],
    unmangled_entry_unless: "linked",
}

#[cfg(test)]
mod tests;
