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
