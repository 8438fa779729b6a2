//! Otsu's threshold (Otsu, 1979), written to give the same numbers as
//! `skimage.filters.threshold_otsu`.
//!
//! For a histogram `h` with bin centres `c`, and a split after bin `i`
//! (class 0 = bins `0..=i`, class 1 = the rest), the between-class variance
//! is, up to the constant factor `1/N²`,
//! `σ²(i) = w₀(i) · w₁(i) · (μ₀(i) − μ₁(i))²` with `w` the class counts and
//! `μ` the class means. The threshold is the centre of the first bin `i`
//! that maximizes `σ²`; pixels `> t` are the foreground. The arithmetic is
//! skimage's, operation for operation (cumulative sums, then one division
//! per mean), so ties resolve the same way; OpenCV's `THRESH_OTSU` on 8-bit
//! images picks the same level.
//!
//! Why skimage's convention: it is the reference most users check against,
//! and for 8-bit images it agrees with OpenCV, so one choice serves both.

use mmpipe_plugin_api::compare::{f32_ceil, next_up};
use mmpipe_plugin_api::ImageView;

/// The 256-bin histogram of an 8-bit image.
pub fn histogram_u8(img: ImageView<'_, u8>) -> [u64; 256] {
    let mut hist = [0u64; 256];
    for row in img.rows() {
        for &p in row {
            hist[usize::from(p)] += 1;
        }
    }
    hist
}

/// The index of the first bin maximizing the between-class variance over
/// bins `lo..=hi` (both non-empty), with bin centres `centre(i)`.
fn best_split(hist: &[u64], lo: usize, hi: usize, centre: impl Fn(usize) -> f64) -> usize {
    let n = hi - lo + 1;
    // Class 0 running from the left, class 1 from the right, as skimage's
    // `cumsum` and reversed `cumsum`.
    let mut w1 = vec![0.0f64; n];
    let mut m1 = vec![0.0f64; n];
    let (mut count, mut sum) = (0.0f64, 0.0f64);
    for k in 0..n {
        let h = hist[lo + k] as f64;
        count += h;
        sum += h * centre(lo + k);
        w1[k] = count;
        m1[k] = sum / count;
    }
    let mut w2 = vec![0.0f64; n];
    let mut m2 = vec![0.0f64; n];
    let (mut count, mut sum) = (0.0f64, 0.0f64);
    for k in (0..n).rev() {
        let h = hist[lo + k] as f64;
        count += h;
        sum += h * centre(lo + k);
        w2[k] = count;
        m2[k] = sum / count;
    }
    let mut best = 0;
    let mut best_var = f64::NEG_INFINITY;
    for k in 0..n - 1 {
        let d = m1[k] - m2[k + 1];
        let var = w1[k] * w2[k + 1] * (d * d);
        if var > best_var {
            best_var = var;
            best = k;
        }
    }
    lo + best
}

/// Otsu's threshold of an 8-bit histogram: the level `t` with foreground
/// `> t`. A histogram with a single occupied level gives that level (so
/// nothing is foreground); an empty one gives 0.
pub fn otsu_u8(hist: &[u64; 256]) -> u8 {
    let Some(lo) = hist.iter().position(|&h| h > 0) else {
        return 0;
    };
    let hi = hist.iter().rposition(|&h| h > 0).unwrap_or(lo);
    if lo == hi {
        return lo as u8;
    }
    best_split(hist, lo, hi, |i| i as f64) as u8
}

/// Bins of [`otsu_binned`].
pub const BINS: usize = 256;

/// Otsu's threshold over 256 equal bins spanning `[min, max]` of the finite
/// values (`numpy.histogram(values, bins=256)`: edge `i` is
/// `min + i·(max − min)/256`, the last one `max`, the last bin closed), as
/// the centre of the chosen bin. Non-finite values are skipped. A constant
/// input gives its value; no finite value at all gives 0.
pub fn otsu_binned<I: Iterator<Item = f64>>(values: impl Fn() -> I) -> f64 {
    let (mut min, mut max) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values().filter(|v| v.is_finite()) {
        min = min.min(v);
        max = max.max(v);
    }
    if min > max {
        return 0.0;
    }
    if min == max {
        return min;
    }
    let step = (max - min) / BINS as f64;
    let edge = |i: usize| if i == BINS { max } else { i as f64 * step + min };
    let mut hist = [0u64; BINS];
    for v in values().filter(|v| v.is_finite()) {
        let mut i = (((v - min) / (max - min)) * BINS as f64) as usize;
        i = i.min(BINS - 1);
        // numpy's correction of the estimate against the exact edges.
        if i > 0 && v < edge(i) {
            i -= 1;
        }
        if i + 1 < BINS && v >= edge(i + 1) {
            i += 1;
        }
        hist[i] += 1;
    }
    let centre = |i: usize| (edge(i) + edge(i + 1)) / 2.0;
    // The extreme bins hold min and max, so both are occupied.
    centre(best_split(&hist, 0, BINS - 1, centre))
}

/// A pixel type whose every value is exactly an `f32` (`u16` and `f32`),
/// so that [`otsu_image`] can bin it with `f32` arithmetic.
pub trait ExactF32: mmpipe_plugin_api::Pixel {
    /// The value, exactly.
    fn to_f32(self) -> f32;

    /// The row as `f32`s, when it is one (for the vector code).
    fn as_f32s(row: &[Self]) -> Option<&[f32]> {
        let _ = row;
        None
    }
}

impl ExactF32 for u16 {
    fn to_f32(self) -> f32 {
        f32::from(self)
    }
}

impl ExactF32 for f32 {
    fn to_f32(self) -> f32 {
        self
    }

    fn as_f32s(row: &[f32]) -> Option<&[f32]> {
        Some(row)
    }
}

/// Rows per task of [`otsu_image`]'s passes: bands whose partial results
/// (extremes, histograms) combine the same way whatever the thread count.
const BAND_ROWS: usize = 32;

/// The finite extremes of the rows `y0..y1`, `(+inf, -inf)` when there
/// are none. Eight lanes, so that the loop compiles to vector min and max.
fn extremes<T: ExactF32>(img: &ImageView<'_, T>, rows: std::ops::Range<usize>) -> (f32, f32) {
    let mut lo = [f32::INFINITY; 8];
    let mut hi = [f32::NEG_INFINITY; 8];
    for y in rows {
        let row = img.row(y);
        let mut chunks = row.chunks_exact(8);
        for c in &mut chunks {
            for i in 0..8 {
                let v = c[i].to_f32();
                let finite = v.abs() < f32::INFINITY;
                lo[i] = if finite && v < lo[i] { v } else { lo[i] };
                hi[i] = if finite && v > hi[i] { v } else { hi[i] };
            }
        }
        for &p in chunks.remainder() {
            let v = p.to_f32();
            if v.is_finite() {
                lo[0] = lo[0].min(v);
                hi[0] = hi[0].max(v);
            }
        }
    }
    (
        lo.iter().copied().fold(f32::INFINITY, f32::min),
        hi.iter().copied().fold(f32::NEG_INFINITY, f32::max),
    )
}

/// [`otsu_binned`] of an image whose values are exactly `f32`s, with the
/// same result, computed in two passes over bands of rows on `par`.
///
/// Exactness: [`otsu_binned`] puts a finite value `v` in the bin `i` with
/// `edge(i) <= v < edge(i + 1)` (the last bin closed at `max`): numpy's
/// estimate is at most one bin off and its two corrections against the
/// exact `f64` edges then land there. Here the estimate is made in `f32`
/// and corrected as often as needed, against `f32_ceil(edge(i))`, which an
/// `f32` value reaches exactly when it reaches `edge(i)` (see [`f32_ceil`]);
/// so every value lands in the same bin, the histograms are equal, and so
/// is the threshold (the same `best_split` on the same `f64` centres).
/// A test compares the two on values placed on and around every edge.
pub fn otsu_image<T: ExactF32>(
    par: &(impl mmpipe_plugin_api::parallel::Parallel + ?Sized),
    img: ImageView<'_, T>,
) -> Result<f64, mmpipe_plugin_api::OpError> {
    // The vector code takes f32 rows, on machines with AVX2.
    let vector = crate::avx2::available() && T::as_f32s(img.row(0)).is_some();
    otsu_image_with(par, img, vector)
}

/// [`otsu_image`], with the vector code or without (tests run both).
fn otsu_image_with<T: ExactF32>(
    par: &(impl mmpipe_plugin_api::parallel::Parallel + ?Sized),
    img: ImageView<'_, T>,
    vector: bool,
) -> Result<f64, mmpipe_plugin_api::OpError> {
    use std::sync::Mutex;
    let h = img.height();
    let bands = h.div_ceil(BAND_ROWS);
    let rows = |b: usize| b * BAND_ROWS..h.min((b + 1) * BAND_ROWS);
    let ext: Vec<Mutex<(f32, f32)>> = (0..bands)
        .map(|_| Mutex::new((f32::INFINITY, f32::NEG_INFINITY)))
        .collect();
    par.for_each(bands, 1, &|range| {
        for b in range {
            let e = if vector {
                let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
                for y in rows(b) {
                    let row = T::as_f32s(img.row(y)).unwrap_or_default();
                    crate::avx2::extremes(row, &mut lo, &mut hi);
                }
                (lo, hi)
            } else {
                extremes(&img, rows(b))
            };
            *ext[b].lock().unwrap_or_else(|e| e.into_inner()) = e;
        }
    })?;
    let (mut min, mut max) = (f32::INFINITY, f32::NEG_INFINITY);
    for e in &ext {
        let (lo, hi) = *e.lock().unwrap_or_else(|e| e.into_inner());
        min = min.min(lo);
        max = max.max(hi);
    }
    if min > max {
        return Ok(0.0);
    }
    if min == max {
        return Ok(f64::from(min));
    }
    let (min64, max64) = (f64::from(min), f64::from(max));
    let step = (max64 - min64) / BINS as f64;
    let edge = |i: usize| if i == BINS { max64 } else { i as f64 * step + min64 };
    // Each bin's `f32` edges, +inf above the last (closed at `max`).
    let mut lower = [0f32; BINS];
    let mut upper = [f32::INFINITY; BINS];
    for i in 0..BINS {
        lower[i] = f32_ceil(edge(i));
        if i + 1 < BINS {
            upper[i] = f32_ceil(edge(i + 1));
        }
    }
    let scale = BINS as f32 / (max - min);
    let bin = |v: f32| -> usize {
        let mut i = (((v - min) * scale) as usize).min(BINS - 1);
        while i > 0 && v < lower[i] {
            i -= 1;
        }
        while i + 1 < BINS && v >= upper[i] {
            i += 1;
        }
        i
    };
    // The vector code trusts a bin position unless it lies near an edge;
    // that holds while the image's f32 spacing moves an edge by less than a
    // quarter of that margin (it does not for a range of a few ulps).
    let spacing = f64::from(min.abs().max(max.abs())) * f64::from(f32::EPSILON);
    let vector = vector && spacing <= step * f64::from(crate::avx2::NEAR) / 4.0;
    let hists: Vec<Mutex<[u32; BINS]>> = (0..bands).map(|_| Mutex::new([0; BINS])).collect();
    par.for_each(bands, 1, &|range| {
        for b in range {
            let mut hist = [0u32; BINS];
            if vector {
                let mut lanes = [[0u32; BINS]; 8];
                for y in rows(b) {
                    let row = T::as_f32s(img.row(y)).unwrap_or_default();
                    crate::avx2::histogram(row, min, scale, &mut lanes, &bin);
                }
                for (i, total) in hist.iter_mut().enumerate() {
                    *total = lanes.iter().map(|l| l[i]).sum();
                }
            } else {
                for y in rows(b) {
                    for &p in img.row(y) {
                        let v = p.to_f32();
                        if v.is_finite() {
                            hist[bin(v)] += 1;
                        }
                    }
                }
            }
            *hists[b].lock().unwrap_or_else(|e| e.into_inner()) = hist;
        }
    })?;
    let mut hist = [0u64; BINS];
    for band in &hists {
        for (total, &n) in hist
            .iter_mut()
            .zip(band.lock().unwrap_or_else(|e| e.into_inner()).iter())
        {
            *total += u64::from(n);
        }
    }
    let centre = |i: usize| (edge(i) + edge(i + 1)) / 2.0;
    Ok(centre(best_split(&hist, 0, BINS - 1, centre)))
}

/// The largest `f32` that is `<= t` (for finite `t` within `f32`'s
/// range): for an `f32` value `v`, `f64::from(v) > t` exactly when
/// `v > floor_f32(t)`, so a threshold can be applied in `f32`.
pub fn floor_f32(t: f64) -> f32 {
    let f = t as f32;
    if f64::from(f) > t {
        -next_up(-f)
    } else {
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmpipe_plugin_api::parallel::{Serial, Threads};
    use mmpipe_plugin_api::Image;

    fn reference<T: ExactF32>(img: &Image<T>) -> f64 {
        otsu_binned(|| img.pixels().iter().map(|&p| f64::from(p.to_f32())))
    }

    /// Values on, just below and just above every bin edge, plus noise,
    /// NaN and infinities: the fast path bins each exactly as the
    /// reference does.
    #[test]
    fn the_f32_path_equals_the_reference_on_every_edge() {
        let mut seed = 7u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for (lo, hi) in [(0.0f32, 1.0f32), (-3.5, 7.25), (1000.0, 1000.5), (0.1, 0.1000305)] {
            let (l, h) = (f64::from(lo), f64::from(hi));
            let step = (h - l) / BINS as f64;
            let mut values = vec![lo, hi, f32::NAN, f32::INFINITY, f32::NEG_INFINITY];
            for i in 0..=BINS {
                let e = (i as f64 * step + l) as f32;
                for v in [e, -next_up(-e), next_up(e)] {
                    if v >= lo && v <= hi {
                        values.push(v);
                    }
                }
            }
            for _ in 0..3000 {
                let u = (next() >> 40) as f32 / (1u64 << 24) as f32;
                values.push(lo + (hi - lo) * u);
            }
            let w = 61;
            values.resize(values.len().div_ceil(w) * w, lo);
            let img = Image::from_vec(w, values.len() / w, values);
            let want = reference(&img);
            assert_eq!(
                otsu_image(&Serial, img.view()).unwrap().to_bits(),
                want.to_bits(),
                "[{lo}, {hi}]"
            );
            assert_eq!(
                otsu_image(&Threads::new(3), img.view()).unwrap().to_bits(),
                want.to_bits()
            );
        }
    }

    #[test]
    fn gray16_constant_and_empty_images() {
        let img = Image::from_fn(37, 29, |x, y| ((x * 977 + y * 131) % 65536) as u16);
        assert_eq!(otsu_image(&Serial, img.view()).unwrap(), reference(&img));
        let flat = Image::from_vec(3, 2, vec![5.5f32; 6]);
        assert_eq!(otsu_image(&Serial, flat.view()).unwrap(), 5.5);
        let none = Image::from_vec(2, 1, vec![f32::NAN, f32::INFINITY]);
        assert_eq!(otsu_image(&Serial, none.view()).unwrap(), 0.0);
    }

    #[test]
    fn thresholds_compare_the_same_in_f32() {
        for t in [0.35152420340_f64, 128.0, -1e-9, 1e30, 0.1] {
            let f = floor_f32(t);
            for v in [f, next_up(f), -next_up(-f)] {
                assert_eq!(f64::from(v) > t, v > f, "t = {t}, v = {v}");
            }
        }
    }
}
