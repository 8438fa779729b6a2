//! Perspective correction (paper, Section 3.4: when the camera's optical
//! axis is not perpendicular to the floor the picture needs a homogeneous
//! transformation before it is a map).
//!
//! `warp_perspective` maps an image by the homography that takes four
//! source points to four destination points, like OpenCV's
//! `getPerspectiveTransform` + `warpPerspective`:
//!
//! * the homography is solved from the four pairs as the 8×8 linear system
//!   of the direct linear transform, in f64 with partial pivoting, after
//!   Hartley normalisation of both point sets (centroid at the origin, mean
//!   distance √2) so that pixel coordinates in the thousands stay well
//!   conditioned;
//! * the output is computed by inverse mapping: each output pixel centre
//!   `(x, y)` (integer coordinates, as OpenCV) is mapped back into the
//!   input by the homography from `dst` to `src` (solved directly, not
//!   inverted) and sampled bilinearly;
//! * a source point outside `[0, W−1] × [0, H−1]` (or behind the camera,
//!   `w ≤ 0`) gives `fill`; coordinates within 1e-9 of an integer are
//!   snapped to it, so an identity or integer translation copies pixels
//!   exactly;
//! * integer formats are rounded to nearest and saturated.

use mmpipe_plugin_api::{
    params, AnyImage, CheckContext, ImageView, OpError, OpSchema, Operator, ParamError, Pixel, PixelFormat,
    PortSpec, RunContext,
};

/// A 3×3 homography, row-major, with `h[8]` normalised to 1 when possible.
pub type Homography = [f64; 9];

/// Four points `(x, y)`.
pub type Quad = [(f64, f64); 4];

/// The four points of 8 numbers `x0, y0, ..., x3, y3`.
pub fn quad(v: &[f64; 8]) -> Quad {
    [(v[0], v[1]), (v[2], v[3]), (v[4], v[5]), (v[6], v[7])]
}

/// Checks that no three of the four points are collinear (and none
/// coincide), relative to the spread of the points.
pub fn check_quad(q: &Quad, name: &str) -> Result<(), String> {
    let scale = q
        .iter()
        .flat_map(|a| q.iter().map(move |b| (a.0 - b.0).hypot(a.1 - b.1)))
        .fold(0.0f64, f64::max);
    if scale == 0.0 {
        return Err(format!("the four points of `{name}` coincide"));
    }
    for (i, j, k) in [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)] {
        let (a, b, c) = (q[i], q[j], q[k]);
        let cross = (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
        if cross.abs() <= 1e-9 * scale * scale {
            return Err(format!(
                "points {i}, {j} and {k} of `{name}` are collinear (or coincide): the four points must form a quadrilateral"
            ));
        }
    }
    Ok(())
}

/// The similarity that moves the points' centroid to the origin and their
/// mean distance from it to √2, as a 3×3 matrix, and its inverse.
fn normaliser(q: &Quad) -> ([f64; 9], [f64; 9]) {
    let cx = q.iter().map(|p| p.0).sum::<f64>() / 4.0;
    let cy = q.iter().map(|p| p.1).sum::<f64>() / 4.0;
    let mean = q.iter().map(|p| (p.0 - cx).hypot(p.1 - cy)).sum::<f64>() / 4.0;
    let s = if mean > 0.0 {
        std::f64::consts::SQRT_2 / mean
    } else {
        1.0
    };
    (
        [s, 0.0, -s * cx, 0.0, s, -s * cy, 0.0, 0.0, 1.0],
        [1.0 / s, 0.0, cx, 0.0, 1.0 / s, cy, 0.0, 0.0, 1.0],
    )
}

fn mul(a: &[f64; 9], b: &[f64; 9]) -> [f64; 9] {
    let mut c = [0.0; 9];
    for r in 0..3 {
        for k in 0..3 {
            c[r * 3 + k] = (0..3).map(|j| a[r * 3 + j] * b[j * 3 + k]).sum();
        }
    }
    c
}

/// Maps `(x, y)` by `h`; `None` when the point maps to infinity or behind
/// the projection centre (`w ≤ 0`).
pub fn apply(h: &Homography, x: f64, y: f64) -> Option<(f64, f64)> {
    let w = h[6] * x + h[7] * y + h[8];
    // Also refuses NaN.
    if w.is_nan() || w <= 1e-12 {
        return None;
    }
    Some(((h[0] * x + h[1] * y + h[2]) / w, (h[3] * x + h[4] * y + h[5]) / w))
}

/// Solves `a·x = b` (8×8) by Gaussian elimination with partial pivoting;
/// `None` when a pivot vanishes.
fn solve8(mut a: [[f64; 8]; 8], mut b: [f64; 8]) -> Option<[f64; 8]> {
    for col in 0..8 {
        let pivot = (col..8).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].abs() < 1e-12 {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        let pivot_row = a[col];
        for row in col + 1..8 {
            let f = a[row][col] / pivot_row[col];
            if f != 0.0 {
                for (v, &p) in a[row][col..].iter_mut().zip(&pivot_row[col..]) {
                    *v -= f * p;
                }
                b[row] -= f * b[col];
            }
        }
    }
    let mut x = [0.0; 8];
    for row in (0..8).rev() {
        let s: f64 = (row + 1..8).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    Some(x)
}

/// The homography taking `src[i]` to `dst[i]` for the four pairs.
pub fn homography(src: &Quad, dst: &Quad) -> Result<Homography, String> {
    check_quad(src, "src")?;
    check_quad(dst, "dst")?;
    let (ts, _) = normaliser(src);
    let (td, td_inv) = normaliser(dst);
    let norm = |t: &[f64; 9], p: (f64, f64)| (t[0] * p.0 + t[2], t[4] * p.1 + t[5]);
    let mut a = [[0.0; 8]; 8];
    let mut b = [0.0; 8];
    for i in 0..4 {
        let (x, y) = norm(&ts, src[i]);
        let (u, v) = norm(&td, dst[i]);
        a[2 * i] = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y];
        b[2 * i] = u;
        a[2 * i + 1] = [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y];
        b[2 * i + 1] = v;
    }
    let x = solve8(a, b).ok_or("the point pairs do not determine a homography (degenerate configuration)")?;
    let hn = [x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], 1.0];
    let mut h = mul(&td_inv, &mul(&hn, &ts));
    if h[8].abs() > 1e-300 {
        let s = h[8];
        h.iter_mut().for_each(|v| *v /= s);
    }
    if h.iter().any(|v| !v.is_finite()) {
        return Err("the homography is not finite (degenerate configuration)".into());
    }
    Ok(h)
}

/// A pixel type the warp can interpolate.
pub trait Sample: Pixel {
    /// The value as f64.
    fn to_f64(self) -> f64;
    /// A value from f64 (rounded and saturated for integer formats).
    fn from_f64(v: f64) -> Self;
}

impl Sample for u8 {
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    fn from_f64(v: f64) -> Self {
        v.round().clamp(0.0, 255.0) as u8
    }
}
impl Sample for u16 {
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    fn from_f64(v: f64) -> Self {
        v.round().clamp(0.0, 65535.0) as u16
    }
}
impl Sample for f32 {
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    fn from_f64(v: f64) -> Self {
        v as f32
    }
}

fn snap(v: f64) -> f64 {
    let r = v.round();
    if (v - r).abs() < 1e-9 {
        r
    } else {
        v
    }
}

/// Bilinear sample of `src` at `(sx, sy)`, or `None` outside the image.
#[inline]
pub fn sample<T: Sample>(src: &ImageView<'_, T>, sx: f64, sy: f64) -> Option<f64> {
    let (w, h) = (src.width(), src.height());
    let (sx, sy) = (snap(sx), snap(sy));
    if !(sx >= 0.0 && sy >= 0.0 && sx <= (w - 1) as f64 && sy <= (h - 1) as f64) {
        return None;
    }
    let (x0, y0) = (sx.floor() as usize, sy.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (sx - x0 as f64, sy - y0 as f64);
    let (r0, r1) = (src.row(y0), src.row(y1));
    let top = if fx == 0.0 {
        r0[x0].to_f64()
    } else {
        r0[x0].to_f64() * (1.0 - fx) + r0[x1].to_f64() * fx
    };
    if fy == 0.0 {
        return Some(top);
    }
    let bottom = if fx == 0.0 {
        r1[x0].to_f64()
    } else {
        r1[x0].to_f64() * (1.0 - fx) + r1[x1].to_f64() * fx
    };
    Some(top * (1.0 - fy) + bottom * fy)
}

fn warp<T: Sample>(
    ctx: &RunContext<'_>,
    src: ImageView<'_, T>,
    inverse: &Homography,
    size: (usize, usize),
    fill: f64,
) -> Result<(), OpError> {
    let mut out = ctx.alloc::<T>("image", size.0, size.1)?;
    if src.width() == 0 || src.height() == 0 {
        return out.par_rows(ctx, |_, row| row.fill(T::from_f64(fill)));
    }
    out.par_rows(ctx, |y, row| {
        for (x, o) in row.iter_mut().enumerate() {
            let v = apply(inverse, x as f64, y as f64).and_then(|(sx, sy)| sample(&src, sx, sy));
            *o = T::from_f64(v.unwrap_or(fill));
        }
    })
}

params! {
    /// Parameters of `warp_perspective`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct WarpParams {
        /// Four source points as 8 numbers x0, y0, x1, y1, x2, y2, x3, y3 (e.g. the floor's
        /// corners in the camera image)
        #[param(len(8), unit("px"))]
        pub src: Vec<f64>,
        /// Where the four source points go in the output, 8 numbers in the same order (e.g. the
        /// corners of the map rectangle)
        #[param(len(8), unit("px"))]
        pub dst: Vec<f64>,
        /// Output width; 0 = the input's width
        #[param(at_most(1 << 20), unit("px"))]
        pub width: usize = 0,
        /// Output height; 0 = the input's height
        #[param(at_most(1 << 20), unit("px"))]
        pub height: usize = 0,
        /// Value of output pixels whose source lies outside the input (rounded and saturated for
        /// integer formats)
        pub fill: f64 = 0.0,
    }
    fn check(&self, _ctx: &CheckContext<'_>) -> Result<(), ParamError> {
        check_quad(&points(&self.src), "src").map_err(|e| ParamError::invalid("src", e))?;
        check_quad(&points(&self.dst), "dst").map_err(|e| ParamError::invalid("dst", e))?;
        self.inverse().map(drop).map_err(|e| ParamError::invalid("src", e))
    }
}

/// The four points of a list the declaration holds to 8 numbers.
fn points(list: &[f64]) -> Quad {
    quad(list.try_into().expect("the declaration takes 8 numbers"))
}

impl WarpParams {
    /// The homography from output to input pixels, solved directly from
    /// the swapped pairs; an error when either list is not a quadrilateral
    /// or the pairs determine no homography.
    fn inverse(&self) -> Result<Homography, String> {
        homography(&points(&self.dst), &points(&self.src))
    }
}

/// `warp_perspective`: perspective correction from four point pairs.
#[derive(Debug, Clone, Copy, Default)]
pub struct WarpPerspective;

impl Operator for WarpPerspective {
    type Params = WarpParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "warp_perspective",
            "Perspective correction: warps the image by the homography taking four source points to four destination points",
        )
        .description(
            "Solves the homography that maps the four `src` points onto the four `dst` points (8x8 direct \
             linear transform in f64 with partial pivoting, after Hartley normalisation; like OpenCV's \
             getPerspectiveTransform) and fills every output pixel (x, y) by inverse mapping with bilinear \
             interpolation (pixel centres at integer coordinates, as OpenCV's warpPerspective). Output \
             pixels whose source lies outside the input get `fill`. Integer formats are rounded to nearest \
             and saturated; the output has the input's format. No three of the four points of either list \
             may be collinear.",
        )
        .input(PortSpec::image("image", &PixelFormat::ALL).doc("Image to warp (gray8, gray16 or grayf32)"))
        .output(
            PortSpec::image("image", &PixelFormat::ALL)
                .same_format_as("image")
                .doc("Warped image, in the input's format, `width` x `height` pixels"),
        )
    }

    fn run(&self, ctx: &RunContext<'_>, p: &WarpParams) -> Result<(), OpError> {
        // `check` solved the same system, so this cannot fail.
        let inverse = p.inverse().map_err(OpError::internal)?;
        let image = ctx.image("image")?;
        let dim = |v: usize, default: usize| if v == 0 { default } else { v };
        let size = (dim(p.width, image.width()), dim(p.height, image.height()));
        if (size.0 as u64).saturating_mul(size.1 as u64) > ctx.max_pixels() {
            return Err(OpError::limit(format!(
                "a {}x{} output exceeds the pixel limit of {}",
                size.0,
                size.1,
                ctx.max_pixels()
            )));
        }
        match image {
            AnyImage::Gray8(v) => warp(ctx, v, &inverse, size, p.fill),
            AnyImage::Gray16(v) => warp(ctx, v, &inverse, size, p.fill),
            AnyImage::GrayF32(v) => warp(ctx, v, &inverse, size, p.fill),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmpipe_plugin_api::{params, schema_of, testing, ErrorKind, Image, Value};

    fn list(v: &[f64]) -> Value {
        Value::List(v.iter().map(|&x| Value::Float(x)).collect())
    }

    fn run(img: Image<u8>, src: &[f64], dst: &[f64], extra: &[(&str, Value)]) -> Result<Image<u8>, OpError> {
        let mut params = vec![("src", list(src)), ("dst", list(dst))];
        params.extend(extra.iter().cloned());
        let out = testing::run(&WarpPerspective, &[("image", img.into())], &params)?;
        Ok(out.image("image").as_gray8().unwrap().clone())
    }

    fn test_image(w: usize, h: usize) -> Image<u8> {
        Image::from_fn(w, h, |x, y| ((x * 37 + y * 11) % 251) as u8)
    }

    const SQUARE: [f64; 8] = [0.0, 0.0, 10.0, 0.0, 10.0, 10.0, 0.0, 10.0];

    #[test]
    fn identity_copies_pixels() {
        let img = test_image(23, 17);
        let out = run(img.clone(), &SQUARE, &SQUARE, &[]).unwrap();
        assert_eq!(out, img);
        // Any quadrilateral mapped onto itself is the identity too.
        let q = [3.5, 1.0, 20.0, 2.0, 18.0, 15.0, 1.0, 12.0];
        assert_eq!(run(img.clone(), &q, &q, &[]).unwrap(), img);
    }

    #[test]
    fn translation_and_scale() {
        let img = test_image(20, 12);
        let moved: Vec<f64> = SQUARE
            .iter()
            .enumerate()
            .map(|(i, v)| v + if i % 2 == 0 { 5.0 } else { 3.0 })
            .collect();
        let out = run(img.clone(), &SQUARE, &moved, &[("fill", Value::Float(7.0))]).unwrap();
        for y in 0..12 {
            for x in 0..20 {
                let expected = if x >= 5 && y >= 3 {
                    img.get(x - 5, y - 3)
                } else {
                    7
                };
                assert_eq!(out.get(x, y), expected, "({x}, {y})");
            }
        }
        // Scale by 2: even output pixels are input pixels, odd ones averages.
        let doubled: Vec<f64> = SQUARE.iter().map(|v| v * 2.0).collect();
        let out = run(
            img.clone(),
            &SQUARE,
            &doubled,
            &[("width", Value::Int(39)), ("height", Value::Int(23))],
        )
        .unwrap();
        assert_eq!(out.get(8, 6), img.get(4, 3));
        let mid = (f64::from(img.get(4, 3)) + f64::from(img.get(5, 3))) / 2.0;
        assert_eq!(out.get(9, 6), mid.round() as u8);
    }

    #[test]
    fn round_trip_restores_the_image() {
        let img = test_image(16, 9);
        let doubled: Vec<f64> = SQUARE.iter().map(|v| v * 2.0).collect();
        let up = run(
            img.clone(),
            &SQUARE,
            &doubled,
            &[("width", Value::Int(31)), ("height", Value::Int(17))],
        )
        .unwrap();
        let back = run(
            up,
            &doubled,
            &SQUARE,
            &[("width", Value::Int(16)), ("height", Value::Int(9))],
        )
        .unwrap();
        assert_eq!(back, img);
        // A true perspective map and its inverse: the homographies compose to
        // the identity.
        let src = [0.0, 0.0, 100.0, 0.0, 100.0, 80.0, 0.0, 80.0];
        let dst = [10.0, 5.0, 90.0, 12.0, 120.0, 95.0, -8.0, 70.0];
        let (s, d) = (quad(&src), quad(&dst));
        let fwd = homography(&s, &d).unwrap();
        let inv = homography(&d, &s).unwrap();
        for (i, p) in s.iter().enumerate() {
            let q = apply(&fwd, p.0, p.1).unwrap();
            assert!((q.0 - d[i].0).abs() < 1e-9 && (q.1 - d[i].1).abs() < 1e-9);
        }
        for &(x, y) in &[(13.0, 27.0), (50.5, 40.25), (99.0, 1.0)] {
            let (u, v) = apply(&fwd, x, y).unwrap();
            let (bx, by) = apply(&inv, u, v).unwrap();
            assert!((bx - x).abs() < 1e-9 && (by - y).abs() < 1e-9);
        }
    }

    #[test]
    fn float_images_keep_their_format() {
        let img = Image::from_fn(5, 4, |x, y| x as f32 + 0.5 * y as f32);
        let out = testing::run(
            &WarpPerspective,
            &[("image", img.clone().into())],
            &[
                ("src", list(&SQUARE)),
                ("dst", list(&SQUARE)),
                ("fill", Value::Float(-1.0)),
            ],
        )
        .unwrap();
        assert_eq!(out.image("image").as_grayf32().unwrap(), &img);
    }

    #[test]
    fn bad_points_are_refused() {
        let img = test_image(4, 4);
        let e = run(img.clone(), &SQUARE[..6], &SQUARE, &[]).unwrap_err();
        assert_eq!(e.message, "parameter `src` takes 8 values, found 6");
        let line = [0.0, 0.0, 1.0, 1.0, 2.0, 2.0, 0.0, 5.0];
        let e = run(img, &SQUARE, &line, &[]).unwrap_err();
        assert_eq!(e.kind, ErrorKind::InvalidParam);
        assert!(
            e.message.contains("collinear") && e.message.contains("`dst`"),
            "{}",
            e.message
        );
    }

    /// Decodes and checks `src` and `dst` as the host's validator does,
    /// with no input connected (the quadrilateral rules need no image); a
    /// refusal as (parameter, message).
    fn validate(src: &[f64], dst: &[f64]) -> Result<WarpParams, (String, String)> {
        let values = vec![("src".to_string(), list(src)), ("dst".to_string(), list(dst))];
        params::decode::<WarpParams>(&schema_of(&WarpPerspective), &values, &[false])
            .map_err(|e| (e.param.clone(), e.to_string()))
    }

    #[test]
    fn quadrilaterals_are_checked_at_validation() {
        let p = validate(&SQUARE, &[3.5, 1.0, 20.0, 2.0, 18.0, 15.0, 1.0, 12.0]).unwrap();
        assert_eq!((p.width, p.height, p.fill), (0, 0, 0.0));
        let (param, message) = validate(&[0.0, 0.0, 5.0, 5.0, 10.0, 10.0, 0.0, 10.0], &SQUARE).unwrap_err();
        assert_eq!(param, "src");
        assert!(
            message.contains("points 0, 1 and 2 of `src` are collinear"),
            "{message}"
        );
        assert_eq!(
            validate(&SQUARE, &[1.0; 8]).unwrap_err(),
            ("dst".into(), "the four points of `dst` coincide".into())
        );
        let (param, _) = validate(&SQUARE, &[0.0, 0.0, 1.0, 0.0, f64::NAN, 1.0, 0.0, 1.0]).unwrap_err();
        assert_eq!(param, "dst", "non-finite numbers are refused by the declaration");
    }
}
