//! Separable linear filtering kernels: the sampled Gaussian and a 1-D
//! correlation with border extension, as a row pass then a column pass.
//!
//! Kept apart from the operator glue in `lib.rs` so that a later
//! performance pass can replace them; the tests compare them with a direct
//! brute-force sum.
//!
//! Arithmetic: the weights are computed and normalized in `f64`, then cast
//! to `f32`; both passes accumulate in `f32` into an `f32` intermediate
//! image, in a fixed order per pixel, so results never depend on the thread
//! count. This keeps `f32` output within about 1e-5 of scipy.ndimage on
//! 8-bit data, far inside SPEC.md's 5e-4.

use mmpipe_plugin_api::{Image, ImageMut, ImageView, OpError, Pixel, RunContext};

/// A pixel type the filters read and write.
pub trait Sample: Pixel {
    /// The grey level as `f32`.
    fn to_f32(self) -> f32;
    /// An `f32` result in this type: integers round to nearest (half away
    /// from zero) and saturate (NaN gives 0); `f32` is kept as is.
    fn from_f32(v: f32) -> Self;
}

impl Sample for u8 {
    #[inline(always)]
    fn to_f32(self) -> f32 {
        f32::from(self)
    }
    #[inline(always)]
    fn from_f32(v: f32) -> Self {
        // `as` saturates and maps NaN to 0.
        v.round() as u8
    }
}

impl Sample for u16 {
    #[inline(always)]
    fn to_f32(self) -> f32 {
        f32::from(self)
    }
    #[inline(always)]
    fn from_f32(v: f32) -> Self {
        v.round() as u16
    }
}

impl Sample for f32 {
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self
    }
    #[inline(always)]
    fn from_f32(v: f32) -> Self {
        v
    }
}

/// How values outside the image are made up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Border {
    /// `dcb|abcd|cba`: mirror about the edge pixels (OpenCV
    /// `BORDER_REFLECT_101`, scipy `mirror`).
    Reflect101,
    /// `dcba|abcd|dcba`: mirror about the edges, repeating the edge pixels
    /// (OpenCV `BORDER_REFLECT`, scipy `reflect`).
    Reflect,
    /// `aaaa|abcd|dddd` (OpenCV `BORDER_REPLICATE`, scipy `nearest`).
    Replicate,
    /// A constant value (OpenCV `BORDER_CONSTANT`, scipy `constant`).
    Constant(f32),
}

impl Border {
    /// The in-image index that stands for index `i` of a line of `n > 0`
    /// samples, or `None` for a constant border outside the line. Mirroring
    /// repeats as often as needed, so any `i` is valid (kernels wider than
    /// the image).
    #[inline]
    pub fn index(self, i: isize, n: usize) -> Option<usize> {
        debug_assert!(n > 0);
        let n = n as isize;
        if (0..n).contains(&i) {
            return Some(i as usize);
        }
        let j = match self {
            Border::Reflect101 => {
                if n == 1 {
                    0
                } else {
                    let period = 2 * (n - 1);
                    let m = i.rem_euclid(period);
                    if m >= n {
                        period - m
                    } else {
                        m
                    }
                }
            }
            Border::Reflect => {
                let period = 2 * n;
                let m = i.rem_euclid(period);
                if m >= n {
                    period - 1 - m
                } else {
                    m
                }
            }
            Border::Replicate => i.clamp(0, n - 1),
            Border::Constant(_) => return None,
        };
        Some(j as usize)
    }

    /// The value outside the image for a constant border (0 otherwise,
    /// never used).
    fn fill(self) -> f32 {
        match self {
            Border::Constant(c) => c,
            _ => 0.0,
        }
    }
}

/// Kernel radius for `sigma` and `truncate`: `floor(truncate·σ + 0.5)`, as
/// scipy.ndimage computes it.
pub fn gaussian_radius(sigma: f64, truncate: f64) -> usize {
    (truncate * sigma + 0.5).floor().max(0.0) as usize
}

/// The sampled Gaussian `exp(−x²/2σ²)` for `x = −r..=r`, normalized to sum
/// 1 in `f64` and then cast to `f32`.
pub fn gaussian_weights(sigma: f64, truncate: f64) -> Vec<f32> {
    let r = gaussian_radius(sigma, truncate) as isize;
    let k = -0.5 / (sigma * sigma);
    let phi: Vec<f64> = (-r..=r).map(|x| (k * (x * x) as f64).exp()).collect();
    let sum: f64 = phi.iter().sum();
    phi.iter().map(|&p| (p / sum) as f32).collect()
}

/// How output rows are produced: in parallel on the host's pool, or in a
/// plain loop (tests, benchmarks).
pub trait RowDriver {
    /// Calls `f(y, row)` once for every row of `img`.
    fn for_each_row<T, F>(&self, img: &mut ImageMut<'_, T>, f: F) -> Result<(), OpError>
    where
        T: Pixel,
        F: Fn(usize, &mut [T]) + Sync;
}

impl RowDriver for RunContext<'_> {
    fn for_each_row<T, F>(&self, img: &mut ImageMut<'_, T>, f: F) -> Result<(), OpError>
    where
        T: Pixel,
        F: Fn(usize, &mut [T]) + Sync,
    {
        img.par_rows(self, f)
    }
}

/// Runs every row in order on the calling thread.
#[derive(Debug, Clone, Copy, Default)]
pub struct Sequential;

impl RowDriver for Sequential {
    fn for_each_row<T, F>(&self, img: &mut ImageMut<'_, T>, f: F) -> Result<(), OpError>
    where
        T: Pixel,
        F: Fn(usize, &mut [T]) + Sync,
    {
        for y in 0..img.height() {
            f(y, img.row_mut(y));
        }
        Ok(())
    }
}

/// Separable correlation of `src` with `weights` (odd length, centred) along
/// rows and then along columns, into `dst` (same size, any sample type).
///
/// Each pass extends its line by `border` independently, as
/// scipy.ndimage's `correlate1d` does; with a constant border the column
/// pass therefore sees the constant outside the image, not a filtered
/// constant.
pub fn separable<S: Sample, T: Sample, D: RowDriver>(
    driver: &D,
    src: ImageView<'_, S>,
    weights: &[f32],
    border: Border,
    dst: &mut ImageMut<'_, T>,
) -> Result<(), OpError> {
    assert!(weights.len() % 2 == 1, "kernel length must be odd");
    assert_eq!(
        (src.width(), src.height()),
        (dst.width(), dst.height()),
        "source and destination sizes differ"
    );
    let (w, h) = (src.width(), src.height());
    if w == 0 || h == 0 {
        return Ok(());
    }
    let r = (weights.len() / 2) as isize;

    // Row pass into an f32 intermediate.
    let mut tmp = Image::<f32>::new(w, h);
    driver.for_each_row(&mut tmp.view_mut(), |y, out| {
        let line = src.row(y);
        // padded[j] stands for line index j - r.
        let padded: Vec<f32> = (0..w + 2 * r as usize)
            .map(|j| match border.index(j as isize - r, w) {
                Some(i) => line[i].to_f32(),
                None => border.fill(),
            })
            .collect();
        out.fill(0.0);
        for (k, &wk) in weights.iter().enumerate() {
            for (o, &v) in out.iter_mut().zip(&padded[k..k + w]) {
                *o += wk * v;
            }
        }
    })?;

    // Column pass: whole rows at a time.
    let tmp = tmp.view();
    driver.for_each_row(dst, |y, out| {
        let mut acc = vec![0.0f32; w];
        for (k, &wk) in weights.iter().enumerate() {
            match border.index(y as isize + k as isize - r, h) {
                Some(sy) => {
                    for (a, &v) in acc.iter_mut().zip(tmp.row(sy)) {
                        *a += wk * v;
                    }
                }
                None => {
                    let c = wk * border.fill();
                    acc.iter_mut().for_each(|a| *a += c);
                }
            }
        }
        for (o, &a) in out.iter_mut().zip(&acc) {
            *o = T::from_f32(a);
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Border extension written as literal repeated reflection.
    fn reference_index(border: Border, mut i: isize, n: usize) -> Option<usize> {
        let n = n as isize;
        match border {
            Border::Constant(_) => (0..n).contains(&i).then_some(i as usize),
            Border::Replicate => Some(i.clamp(0, n - 1) as usize),
            Border::Reflect101 => {
                if n == 1 {
                    return Some(0);
                }
                while !(0..n).contains(&i) {
                    i = if i < 0 { -i } else { 2 * (n - 1) - i };
                }
                Some(i as usize)
            }
            Border::Reflect => {
                while !(0..n).contains(&i) {
                    i = if i < 0 { -i - 1 } else { 2 * n - 1 - i };
                }
                Some(i as usize)
            }
        }
    }

    /// Brute force in f64: the row pass and the column pass written out as
    /// plain sums over the kernel.
    fn reference(src: &Image<f32>, weights: &[f32], border: Border) -> Vec<f64> {
        let (w, h) = (src.width(), src.height());
        let r = (weights.len() / 2) as isize;
        let fill = match border {
            Border::Constant(c) => f64::from(c),
            _ => 0.0,
        };
        let at = |x: usize, y: usize| f64::from(src.get(x, y));
        let tmp: Vec<f64> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                (0..weights.len())
                    .map(|k| {
                        let v = reference_index(border, x as isize + k as isize - r, w)
                            .map_or(fill, |sx| at(sx, y));
                        f64::from(weights[k]) * v
                    })
                    .sum()
            })
            .collect();
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                (0..weights.len())
                    .map(|k| {
                        let v = reference_index(border, y as isize + k as isize - r, h)
                            .map_or(fill, |sy| tmp[sy * w + x]);
                        f64::from(weights[k]) * v
                    })
                    .sum()
            })
            .collect()
    }

    fn filter<S: Sample, T: Sample>(src: &Image<S>, weights: &[f32], border: Border) -> Image<T> {
        let (w, h) = (src.width(), src.height());
        let stride = w + 5;
        let mut buf = vec![T::default(); stride * h];
        let mut dst = ImageMut::from_slice(&mut buf, w, h, stride);
        separable(&Sequential, src.view(), weights, border, &mut dst).unwrap();
        dst.as_view().to_image()
    }

    #[test]
    fn borders_match_opencv_pictures() {
        // Line "abcd" = 0 1 2 3, indices -4..8.
        let show = |b: Border| -> Vec<Option<usize>> { (-4..8).map(|i| b.index(i, 4)).collect() };
        let s = |v: &[usize]| v.iter().map(|&i| Some(i)).collect::<Vec<_>>();
        // reflect101 is dcb|abcd|cba, reflect dcba|abcd|dcba, both repeating.
        assert_eq!(show(Border::Reflect101), s(&[2, 3, 2, 1, 0, 1, 2, 3, 2, 1, 0, 1]));
        assert_eq!(show(Border::Reflect), s(&[3, 2, 1, 0, 0, 1, 2, 3, 3, 2, 1, 0]));
        assert_eq!(show(Border::Replicate), s(&[0, 0, 0, 0, 0, 1, 2, 3, 3, 3, 3, 3]));
        assert_eq!(
            show(Border::Constant(7.0))[..5],
            [None, None, None, None, Some(0)]
        );
        // A single pixel mirrors onto itself.
        assert!((-50..50).all(|i| Border::Reflect101.index(i, 1) == Some(0)));
        assert!((-50..50).all(|i| Border::Reflect.index(i, 1) == Some(0)));
    }

    #[test]
    fn border_index_matches_repeated_reflection() {
        for n in 1..9 {
            for i in -40..40 {
                for b in [
                    Border::Reflect101,
                    Border::Reflect,
                    Border::Replicate,
                    Border::Constant(0.0),
                ] {
                    assert_eq!(b.index(i, n), reference_index(b, i, n), "{b:?} i={i} n={n}");
                }
            }
        }
    }

    #[test]
    fn weights_follow_scipy() {
        assert_eq!(gaussian_radius(1.0, 3.0), 3);
        assert_eq!(gaussian_radius(3.5, 3.0), 11);
        assert_eq!(gaussian_radius(0.1, 3.0), 0);
        assert_eq!(gaussian_radius(1.5, 3.0), 5); // 4.5 + 0.5 = 5
        let w = gaussian_weights(1.0, 3.0);
        assert_eq!(w.len(), 7);
        let sum: f32 = w.iter().sum();
        assert!((sum - 1.0).abs() < 1e-6);
        // scipy.ndimage._gaussian_kernel1d(1.0, 0, 3)
        let expect = [0.00443305, 0.05400558, 0.24203623, 0.39905028];
        for (i, e) in expect.iter().enumerate() {
            assert!(
                (w[i] - e).abs() < 1e-7 && (w[6 - i] - e).abs() < 1e-7,
                "{i}: {}",
                w[i]
            );
        }
        assert_eq!(gaussian_weights(0.1, 3.0), vec![1.0]);
    }

    #[test]
    fn constant_images_stay_constant() {
        let img = Image::from_vec(5, 3, vec![100u8; 15]);
        for b in [Border::Reflect101, Border::Reflect, Border::Replicate] {
            let out: Image<f32> = filter(&img, &gaussian_weights(4.0, 3.0), b);
            assert!(out.pixels().iter().all(|&v| (v - 100.0).abs() < 1e-3), "{b:?}");
        }
        let out: Image<f32> = filter(&img, &gaussian_weights(50.0, 3.0), Border::Constant(100.0));
        assert!(out.pixels().iter().all(|&v| (v - 100.0).abs() < 1e-3));
    }

    #[test]
    fn integer_outputs_round_and_saturate() {
        let img = Image::from_vec(3, 1, vec![-3.0f32, 2.5, 300.0]);
        let out: Image<u8> = filter(&img, &[1.0], Border::Reflect101);
        assert_eq!(out.pixels(), &[0, 3, 255]);
        let img = Image::from_vec(2, 1, vec![70000.0f32, f32::NAN]);
        let out: Image<u16> = filter(&img, &[1.0], Border::Reflect101);
        assert_eq!(out.pixels(), &[65535, 0]);
    }

    fn arb_border() -> impl Strategy<Value = Border> {
        prop_oneof![
            Just(Border::Reflect101),
            Just(Border::Reflect),
            Just(Border::Replicate),
            (-50.0f32..300.0).prop_map(Border::Constant),
        ]
    }

    fn arb_image() -> impl Strategy<Value = Image<f32>> {
        prop_oneof![
            Just((1, 1)),
            (1usize..20).prop_map(|n| (1, n)),
            (1usize..20).prop_map(|n| (n, 1)),
            (1usize..24, 1usize..24)
        ]
        .prop_flat_map(|(w, h)| {
            proptest::collection::vec(0.0f32..255.0, w * h).prop_map(move |d| Image::from_vec(w, h, d))
        })
    }

    proptest! {
        #[test]
        fn f32_matches_brute_force(img in arb_image(), sigma in 0.1f64..8.0, truncate in 0.5f64..4.0, border in arb_border()) {
            let weights = gaussian_weights(sigma, truncate);
            let out: Image<f32> = filter(&img, &weights, border);
            let expect = reference(&img, &weights, border);
            for (i, (&a, &e)) in out.pixels().iter().zip(&expect).enumerate() {
                prop_assert!((f64::from(a) - e).abs() <= 1e-3, "pixel {}: {} vs {}", i, a, e);
            }
        }

        #[test]
        fn u8_is_rounded_brute_force(img in arb_image(), sigma in 0.1f64..8.0, border in arb_border()) {
            let img8 = Image::from_vec(img.width(), img.height(), img.pixels().iter().map(|&v| v as u8).collect());
            let weights = gaussian_weights(sigma, 3.0);
            let out: Image<u8> = filter(&img8, &weights, border);
            let as_f32 = Image::from_vec(img.width(), img.height(), img8.pixels().iter().map(|&v| f32::from(v)).collect());
            let expect = reference(&as_f32, &weights, border);
            for (&a, &e) in out.pixels().iter().zip(&expect) {
                prop_assert!((f64::from(a) - e.round().clamp(0.0, 255.0)).abs() <= 1.0, "{} vs {}", a, e);
            }
        }
    }
}
