//! Local variance over an `n × n` window (Table 3 step 2b: "the variance
//! considering each pixel's neighbourhood"), in time independent of `n`.
//!
//! The window is clipped at the image border: the statistics are those of
//! the pixels of the window that lie inside the image, the same "ignore
//! outside" rule as erosion and dilation, so there are no made-up values
//! and a corner pixel of a 3 × 3 window is the variance of 4 pixels. The
//! result is the population variance `E[x²] − E[x]²` of those pixels.
//!
//! Why running sums: the image is cut into bands of rows. Each band keeps,
//! per column, the sums of `x` and `x²` over the window's rows, updated by
//! one row in and one row out per output row; each output row then sums
//! those column sums over the window's columns, again by sliding. Every
//! pixel costs a few additions whatever `n` is. Bands start from fresh sums,
//! and their height depends only on the image and window size, so results
//! never depend on the thread count.
//!
//! Why it is exact (or close): 8-bit images with `n ≤ 257` use integer
//! sums, `x` and `x²` packed into one `u64` (low and high 32 bits) so that
//! one wrapping addition updates both; every window's true sums fit their
//! halves, so the wrapping arithmetic is exact. `cnt·Σx² − (Σx)²` is then an
//! exact integer in `f64` (below 2^53), so the variance is exact up to one
//! rounding of the final division, and never negative. Other
//! inputs (16-bit, float, or larger windows) use `f64` sums of `x − K`,
//! with `K` the rounded mean of the band's first window row: shifting by a
//! value near the local mean removes the cancellation that makes
//! `E[x²] − E[x]²` inaccurate for data far from zero (`K` is an integer, so
//! integer data stays exact in `f64`); for float data the sums carry
//! `f64` rounding, relative error about 1e-13 of the window's largest
//! squared deviation, and tiny negative results are clamped to 0. A window
//! holding a NaN or an infinity gives NaN (as `numpy.var` would), counted
//! per column so that later windows are unaffected.

use crate::isa::{multiversion, Isa};
use mmpipe_plugin_api::parallel::{for_each_band, Parallel};
use mmpipe_plugin_api::{ImageMut, ImageView, OpError, Pixel};

/// Largest window side for which 8-bit images take the exact integer path
/// (every window's `Σx²` fits `u32`: 257² · 255² < 2^32).
pub const MAX_INTEGER_SIZE: usize = 257;

/// Output rows per band (at least the window side, so that building a
/// band's column sums costs at most as much as sliding them).
const BAND_ROWS: usize = 64;

/// An input sample type of `variance`.
pub trait VarSample: Pixel {
    /// Whether values can be NaN or infinite.
    const MAY_BE_NONFINITE: bool;
    /// The value as `f64` (exact for every supported type).
    fn to_f64(self) -> f64;
    /// The view as 8-bit, when it is (selects the integer path).
    fn as_u8(view: ImageView<'_, Self>) -> Option<ImageView<'_, u8>> {
        let _ = view;
        None
    }
}

impl VarSample for u8 {
    const MAY_BE_NONFINITE: bool = false;
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    fn as_u8(view: ImageView<'_, Self>) -> Option<ImageView<'_, u8>> {
        Some(view)
    }
}

impl VarSample for u16 {
    const MAY_BE_NONFINITE: bool = false;
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
}

impl VarSample for f32 {
    const MAY_BE_NONFINITE: bool = true;
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
}

/// Local variance of `src` over `size × size` windows (odd `size`), clipped
/// at the border, into `dst` (same size).
pub fn local_variance<S: VarSample, P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, S>,
    size: usize,
    dst: &mut ImageMut<'_, f32>,
) -> Result<(), OpError> {
    local_variance_with(Isa::detect(), par, src, size, dst)
}

/// [`local_variance`] with the instruction set chosen by the caller.
pub fn local_variance_with<S: VarSample, P: Parallel + ?Sized>(
    isa: Isa,
    par: &P,
    src: ImageView<'_, S>,
    size: usize,
    dst: &mut ImageMut<'_, f32>,
) -> Result<(), OpError> {
    assert!(size % 2 == 1, "window side must be odd");
    assert_eq!(
        (src.width(), src.height()),
        (dst.width(), dst.height()),
        "source and destination sizes differ"
    );
    if src.width() == 0 || src.height() == 0 {
        return Ok(());
    }
    let band = BAND_ROWS.max(size);
    match S::as_u8(src) {
        Some(src8) if size <= MAX_INTEGER_SIZE => {
            for_each_band(par, dst, band, |y0, rows| band_u8(isa, src8, size / 2, y0, rows))
        }
        _ => for_each_band(par, dst, band, |y0, rows| band_f64(isa, src, size / 2, y0, rows)),
    }
}

/// The window `[x − h, x + h]` clipped to `0..n`, as a half-open range.
#[inline]
fn clipped(x: usize, h: usize, n: usize) -> (usize, usize) {
    (x.saturating_sub(h), (x + h + 1).min(n))
}

/// An 8-bit value packed for the integer path: `x` in the low 32 bits, `x²`
/// in the high 32 bits, so that one wrapping `u64` addition adds both sums.
/// No carry ever crosses from the low half to the high half: every partial
/// `Σx` of a window (plus one column) stays below 2^32, and `Σx²` is only
/// needed modulo 2^32, where it is exact because the true window sum fits.
#[inline(always)]
fn pack(v: u8) -> u64 {
    let v = u64::from(v);
    ((v * v) << 32) | v
}

multiversion! {
    /// Packed column sums of an 8-bit band: adds row `add` and subtracts
    /// row `sub` (either may be absent).
    fn update_u8<; const FMA: bool>(c: &mut [u64], add: Option<&[u8]>, sub: Option<&[u8]>) {
        match (add, sub) {
            (Some(a), Some(s)) => {
                for ((c, &a), &s) in c.iter_mut().zip(a).zip(s) {
                    *c = c.wrapping_add(pack(a)).wrapping_sub(pack(s));
                }
            }
            (Some(a), None) => {
                for (c, &a) in c.iter_mut().zip(a) {
                    *c = c.wrapping_add(pack(a));
                }
            }
            (None, Some(s)) => {
                for (c, &s) in c.iter_mut().zip(s) {
                    *c = c.wrapping_sub(pack(s));
                }
            }
            (None, None) => {}
        }
    }
}

/// `(cnt·Σx² − (Σx)²) / cnt²` from a packed window sum (`inv_cnt2 =
/// 1/cnt²`). Both products and their difference are exact in `f64`.
#[inline(always)]
fn var_from_packed(s: u64, cnt: f64, inv_cnt2: f64) -> f32 {
    let (s1, s2) = (f64::from(s as u32), f64::from((s >> 32) as u32));
    ((cnt * s2 - s1 * s1) * inv_cnt2) as f32
}

/// `(cnt·s2 − s1²) / cnt²`, clamped at 0; NaN when the window held a
/// non-finite value.
#[inline(always)]
fn var_from_f64(s1: f64, s2: f64, nonfinite: u32, cnt: f64, inv_cnt2: f64) -> f32 {
    let v = ((cnt * s2 - s1 * s1).max(0.0) * inv_cnt2) as f32;
    if nonfinite > 0 {
        f32::NAN
    } else {
        v
    }
}

/// Independent running sums per row: the row is cut into this many
/// segments that slide side by side, so that the additions of one do not
/// wait for those of another (a single running sum is bound by the latency
/// of one addition per pixel). Two keep every pointer in a register.
const LANES: usize = 2;

/// The layout of one band's per-column state: column `x` is stored at
/// `off + x` with zeros around it, so that a window reaching past the
/// border just adds zeros, and `LANES` segments of `seg` columns cover the
/// row.
#[derive(Debug, Clone, Copy)]
struct Layout {
    w: usize,
    h: usize,
    off: usize,
    seg: usize,
}

impl Layout {
    fn new(w: usize, h: usize) -> Self {
        Layout {
            w,
            h,
            off: h + 1,
            seg: w.div_ceil(LANES),
        }
    }

    /// Length of a padded column array.
    fn padded(&self) -> usize {
        LANES * self.seg + 2 * self.off
    }

    /// Length of a window-sum array (every lane's outputs).
    fn sums(&self) -> usize {
        LANES * self.seg
    }

    /// Where full windows (`x − h ≥ 0`, `x + h < w`) start and end.
    fn interior(&self) -> (usize, usize) {
        let start = self.h.min(self.w);
        (start, self.w.saturating_sub(self.h).max(start))
    }
}

/// A value with the additions a sliding window sum needs.
trait Acc: Copy + Default {
    fn plus(self, other: Self) -> Self;
    fn minus(self, other: Self) -> Self;
}

impl Acc for u32 {
    #[inline(always)]
    fn plus(self, other: Self) -> Self {
        self.wrapping_add(other)
    }
    #[inline(always)]
    fn minus(self, other: Self) -> Self {
        self.wrapping_sub(other)
    }
}

impl Acc for u64 {
    #[inline(always)]
    fn plus(self, other: Self) -> Self {
        self.wrapping_add(other)
    }
    #[inline(always)]
    fn minus(self, other: Self) -> Self {
        self.wrapping_sub(other)
    }
}

impl Acc for f64 {
    #[inline(always)]
    fn plus(self, other: Self) -> Self {
        self + other
    }
    #[inline(always)]
    fn minus(self, other: Self) -> Self {
        self - other
    }
}

/// Window sums along a row: `sums[x] = Σ_{|j − x| ≤ h} col[off + j]` for
/// every `x < LANES·seg`, sliding `LANES` segments side by side (each starts
/// from a direct sum at its first column). Only additions in a fixed order,
/// so the result depends on the layout alone.
#[inline(always)]
fn window_sums<A: Acc>(l: Layout, col: &[A], sums: &mut [A]) {
    const _: () = assert!(LANES == 2, "window_sums slides exactly two segments");
    let (h, off, seg) = (l.h, l.off, l.seg);
    let n = LANES * seg;
    // A segment's first window, read only where it overlaps the image (the
    // padding is zeros), so windows wider than the image cost nothing extra.
    let start = |x0: usize| {
        let (lo, hi) = clipped(x0, h, l.w);
        col[off + lo..off + hi.max(lo)]
            .iter()
            .fold(A::default(), |s, &v| s.plus(v))
    };
    let (mut a, mut b) = (start(0), start(seg));
    // Column x + h + 1 enters and column x − h leaves the window of x + 1.
    let (enter, leave) = (&col[off + h + 1..off + h + 1 + n], &col[1..1 + n]);
    let (ea, eb) = enter.split_at(seg);
    let (la, lb) = leave.split_at(seg);
    let (sa, sb) = sums[..n].split_at_mut(seg);
    for (((((sa, sb), &ea), &eb), &la), &lb) in sa.iter_mut().zip(sb).zip(ea).zip(eb).zip(la).zip(lb) {
        *sa = a;
        *sb = b;
        a = a.plus(ea).minus(la);
        b = b.plus(eb).minus(lb);
    }
}

/// Pixels of the window of column `x` inside the row.
#[inline(always)]
fn cols_in(x: usize, h: usize, w: usize) -> usize {
    (x + h + 1).min(w) - x.saturating_sub(h)
}

multiversion! {
    /// One output row of an 8-bit band from its packed column sums.
    fn row_u8<; const FMA: bool>(l: Layout, c: &[u64], sums: &mut [u64], rows_in: usize, out: &mut [f32]) {
        window_sums(l, c, sums);
        let (start, end) = l.interior();
        let edge = |x: usize| {
            let cnt = (rows_in * cols_in(x, l.h, l.w)) as f64;
            var_from_packed(sums[x], cnt, 1.0 / (cnt * cnt))
        };
        for (x, o) in out[..start].iter_mut().enumerate() {
            *o = edge(x);
        }
        let cnt = (rows_in * (2 * l.h + 1)) as f64;
        let inv = 1.0 / (cnt * cnt);
        for (o, &s) in out[start..end].iter_mut().zip(&sums[start..end]) {
            *o = var_from_packed(s, cnt, inv);
        }
        for (x, o) in out.iter_mut().enumerate().skip(end) {
            *o = edge(x);
        }
    }
}

/// The per-band state of the 8-bit path: packed column sums and the
/// window sums of one row.
struct BandU8 {
    c: Vec<u64>,
    sums: Vec<u64>,
}

/// One band of an 8-bit image (exact integer sums): the output rows from
/// `y0`, written into the band `rows`.
fn band_u8(isa: Isa, src: ImageView<'_, u8>, h: usize, y0: usize, rows: &mut ImageMut<'_, f32>) {
    let range = y0..y0 + rows.height();
    let (w, height) = (src.width(), src.height());
    let l = Layout::new(w, h);
    let mut st = BandU8 {
        c: vec![0; l.padded()],
        sums: vec![0; l.sums()],
    };
    let cols = l.off..l.off + w;
    let (lo, hi) = clipped(range.start, h, height);
    for y in lo..hi {
        update_u8(isa, &mut st.c[cols.clone()], Some(src.row(y)), None);
    }
    for y in range.clone() {
        if y > range.start {
            let add = (y + h < height).then(|| src.row(y + h));
            let sub = (y > h).then(|| src.row(y - h - 1));
            update_u8(isa, &mut st.c[cols.clone()], add, sub);
        }
        let (lo, hi) = clipped(y, h, height);
        row_u8(isa, l, &st.c, &mut st.sums, hi - lo, rows.row_mut(y - y0));
    }
}

multiversion! {
    /// Column sums of a float band: adds row `add` and subtracts row `sub`
    /// as deviations from `k`; non-finite values count in `nf` instead.
    pub fn update_f64<S: VarSample; const FMA: bool>(
        c1: &mut [f64],
        c2: &mut [f64],
        nf: &mut [u32],
        add: Option<&[S]>,
        sub: Option<&[S]>,
        k: f64,
    ) {
        // A sign of +1 adds the row, -1 removes it.
        let mut apply = |row: &[S], sign: f64| {
            if S::MAY_BE_NONFINITE {
                let step = sign as i32 as u32;
                for (((c1, c2), nf), &v) in c1.iter_mut().zip(c2.iter_mut()).zip(nf.iter_mut()).zip(row) {
                    let d = v.to_f64() - k;
                    let ok = d.is_finite();
                    let d = if ok { d } else { 0.0 };
                    *c1 += sign * d;
                    *c2 += sign * (d * d);
                    *nf = nf.wrapping_add(if ok { 0 } else { step });
                }
            } else {
                for ((c1, c2), &v) in c1.iter_mut().zip(c2.iter_mut()).zip(row) {
                    let d = v.to_f64() - k;
                    *c1 += sign * d;
                    *c2 += sign * (d * d);
                }
            }
        };
        if let Some(a) = add {
            apply(a, 1.0);
        }
        if let Some(s) = sub {
            apply(s, -1.0);
        }
    }
}

multiversion! {
    /// One output row of a float band from its column sums.
    fn row_f64<; const FMA: bool>(
        l: Layout,
        st: &mut BandF64,
        rows_in: usize,
        nonfinite: bool,
        out: &mut [f32],
    ) {
        window_sums(l, &st.c1, &mut st.s1);
        window_sums(l, &st.c2, &mut st.s2);
        if nonfinite {
            window_sums(l, &st.nf, &mut st.snf);
        }
        let (s1, s2, snf) = (&st.s1, &st.s2, &st.snf);
        let (start, end) = l.interior();
        let edge = |x: usize| {
            let cnt = (rows_in * cols_in(x, l.h, l.w)) as f64;
            var_from_f64(s1[x], s2[x], snf[x], cnt, 1.0 / (cnt * cnt))
        };
        for (x, o) in out[..start].iter_mut().enumerate() {
            *o = edge(x);
        }
        let cnt = (rows_in * (2 * l.h + 1)) as f64;
        let inv = 1.0 / (cnt * cnt);
        let interior = out[start..end].iter_mut().zip(&s1[start..end]).zip(&s2[start..end]).zip(&snf[start..end]);
        for (((o, &a), &b), &f) in interior {
            *o = var_from_f64(a, b, f, cnt, inv);
        }
        for (x, o) in out.iter_mut().enumerate().skip(end) {
            *o = edge(x);
        }
    }
}

/// The shift of a float band: the mean of the finite values of `row`,
/// rounded to an integer (0 when there are none).
fn shift_of<S: VarSample>(row: &[S]) -> f64 {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for &v in row {
        let v = v.to_f64();
        if v.is_finite() {
            sum += v;
            n += 1;
        }
    }
    let mean = if n == 0 { 0.0 } else { sum / n as f64 };
    if mean.is_finite() {
        mean.round()
    } else {
        0.0
    }
}

/// The per-band state of the float path: padded column sums of `x − K`,
/// `(x − K)²` and non-finite counts, and the window sums of one row.
#[derive(Debug)]
struct BandF64 {
    c1: Vec<f64>,
    c2: Vec<f64>,
    nf: Vec<u32>,
    s1: Vec<f64>,
    s2: Vec<f64>,
    snf: Vec<u32>,
}

/// One band of any image (`f64` sums of deviations from the band's shift):
/// the output rows from `y0`, written into the band `rows`.
fn band_f64<S: VarSample>(
    isa: Isa,
    src: ImageView<'_, S>,
    h: usize,
    y0: usize,
    rows: &mut ImageMut<'_, f32>,
) {
    let range = y0..y0 + rows.height();
    let (w, height) = (src.width(), src.height());
    let l = Layout::new(w, h);
    let mut st = BandF64 {
        c1: vec![0.0; l.padded()],
        c2: vec![0.0; l.padded()],
        nf: vec![0; l.padded()],
        s1: vec![0.0; l.sums()],
        s2: vec![0.0; l.sums()],
        snf: vec![0; l.sums()],
    };
    let cols = l.off..l.off + w;
    let (lo, hi) = clipped(range.start, h, height);
    let k = shift_of(src.row(lo));
    let update = |st: &mut BandF64, add: Option<&[S]>, sub: Option<&[S]>| {
        update_f64(
            isa,
            &mut st.c1[cols.clone()],
            &mut st.c2[cols.clone()],
            &mut st.nf[cols.clone()],
            add,
            sub,
            k,
        )
    };
    for y in lo..hi {
        update(&mut st, Some(src.row(y)), None);
    }
    for y in range.clone() {
        if y > range.start {
            let add = (y + h < height).then(|| src.row(y + h));
            let sub = (y > h).then(|| src.row(y - h - 1));
            update(&mut st, add, sub);
        }
        let (lo, hi) = clipped(y, h, height);
        row_f64(
            isa,
            l,
            &mut st,
            hi - lo,
            S::MAY_BE_NONFINITE,
            rows.row_mut(y - y0),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmpipe_plugin_api::parallel::{Serial, Threads};
    use mmpipe_plugin_api::Image;
    use proptest::prelude::*;

    /// Brute force: for every pixel, the two-pass variance (mean first,
    /// then mean squared deviation) of the window's pixels inside the
    /// image, in f64; NaN when a value is not finite.
    fn reference(src: &(usize, usize, Vec<f64>), size: usize) -> Vec<f64> {
        let (w, hgt) = (src.0, src.1);
        let h = size / 2;
        let mut out = Vec::with_capacity(w * hgt);
        for y in 0..hgt {
            for x in 0..w {
                let mut vals = Vec::new();
                for yy in y.saturating_sub(h)..(y + h + 1).min(hgt) {
                    for xx in x.saturating_sub(h)..(x + h + 1).min(w) {
                        vals.push(src.2[yy * w + xx]);
                    }
                }
                if vals.iter().any(|v| !v.is_finite()) {
                    out.push(f64::NAN);
                    continue;
                }
                let n = vals.len() as f64;
                let mean = vals.iter().sum::<f64>() / n;
                out.push(vals.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n);
            }
        }
        out
    }

    fn run<S: VarSample>(isa: Isa, src: &Image<S>, size: usize) -> Image<f32> {
        let (w, h) = (src.width(), src.height());
        let stride = w + 3;
        let mut buf = vec![-1.0f32; stride * h];
        let mut dst = ImageMut::from_slice(&mut buf, w, h, stride);
        local_variance_with(isa, &Serial, src.view(), size, &mut dst).unwrap();
        dst.as_view().to_image()
    }

    /// Width, height and the pixels as f64.
    fn as_f64<S: VarSample>(src: &Image<S>) -> (usize, usize, Vec<f64>) {
        (
            src.width(),
            src.height(),
            src.pixels().iter().map(|v| v.to_f64()).collect(),
        )
    }

    /// Every instruction set gives the same pixels, within `tol` of the
    /// reference (relative to the window's scale `1 + v`).
    fn check<S: VarSample>(src: &Image<S>, size: usize, tol: f64) -> Result<(), TestCaseError> {
        let expect = reference(&as_f64(src), size);
        let mut first: Option<Image<f32>> = None;
        for isa in Isa::available() {
            let out = run(isa, src, size);
            for (i, (&a, &e)) in out.pixels().iter().zip(&expect).enumerate() {
                if e.is_nan() {
                    prop_assert!(a.is_nan(), "{:?} pixel {}: {} vs NaN", isa, i, a);
                } else {
                    prop_assert!(a >= 0.0, "{:?} pixel {}: negative {}", isa, i, a);
                    prop_assert!(
                        (f64::from(a) - e).abs() <= tol * (1.0 + e),
                        "{:?} pixel {}: {} vs {}",
                        isa,
                        i,
                        a,
                        e
                    );
                }
            }
            if let Some(f) = &first {
                let same = f
                    .pixels()
                    .iter()
                    .zip(out.pixels())
                    .all(|(a, b)| a.to_bits() == b.to_bits());
                prop_assert!(same, "{:?} differs from the baseline build", isa);
            } else {
                first = Some(out);
            }
        }
        Ok(())
    }

    #[test]
    fn hand_computed_corner_and_centre() {
        // 3x3 image 0..9: the centre window is all nine values (variance
        // 60/9), the corner window is {0, 1, 3, 4} (variance 2.5).
        let img = Image::from_vec(3, 3, (0u8..9).collect());
        let out = run(Isa::detect(), &img, 3);
        assert!((out.get(1, 1) - 60.0 / 9.0).abs() < 1e-6);
        assert_eq!(out.get(0, 0), 2.5);
        // Size 1: a single pixel has no spread.
        assert!(run(Isa::detect(), &img, 1).pixels().iter().all(|&v| v == 0.0));
        // A window wider than the image is the whole image everywhere.
        let out = run(Isa::detect(), &img, 99);
        assert!(out.pixels().iter().all(|&v| (v - 60.0 / 9.0).abs() < 1e-6));
    }

    #[test]
    fn constant_images_have_no_variance() {
        let img = Image::from_vec(40, 30, vec![1.0e6f32 + 0.5; 1200]);
        assert!(run(Isa::detect(), &img, 7).pixels().iter().all(|&v| v == 0.0));
        let img = Image::from_vec(40, 30, vec![65535u16; 1200]);
        assert!(run(Isa::detect(), &img, 301).pixels().iter().all(|&v| v == 0.0));
    }

    #[test]
    fn large_offsets_do_not_cancel() {
        // Values 1e6 ± 1 in f32: the naive E[x²] − E[x]² in f32 (or even
        // f64 without a shift, in general) loses the variance entirely.
        let img = Image::from_fn(33, 20, |x, y| {
            1.0e6f32 + if (x + y) % 2 == 0 { 1.0 } else { -1.0 }
        });
        check(&img, 5, 1e-6).unwrap();
        let out = run(Isa::detect(), &img, 3);
        assert!((out.get(10, 10) - (1.0 - 1.0 / 81.0)).abs() < 1e-6);
    }

    #[test]
    fn nonfinite_values_only_poison_their_windows() {
        let mut img = Image::from_fn(20, 20, |x, y| (x * 3 + y) as f32);
        img.pixels_mut()[5 * 20 + 5] = f32::NAN;
        img.pixels_mut()[15 * 20 + 2] = f32::INFINITY;
        check(&img, 3, 1e-6).unwrap();
        let out = run(Isa::detect(), &img, 3);
        assert!(out.get(6, 6).is_nan() && out.get(4, 4).is_nan());
        assert!(!out.get(7, 7).is_nan() && !out.get(3, 5).is_nan());
    }

    #[test]
    fn integer_and_float_paths_agree() {
        // 8-bit with n > 257 goes through the f64 path; both are exact on
        // integer data.
        let img = Image::from_fn(300, 5, |x, y| ((x * 7 + y * 13) % 256) as u8);
        check(&img, 259, 1e-6).unwrap();
        let f = Image::from_vec(300, 5, img.pixels().iter().map(|&v| f32::from(v)).collect());
        for n in [1, 3, 41, 257] {
            let a = run(Isa::detect(), &img, n);
            let b = run(Isa::detect(), &f, n);
            for (&a, &b) in a.pixels().iter().zip(b.pixels()) {
                assert!((a - b).abs() <= 1e-6 * (1.0 + a), "n = {n}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn bands_join_seamlessly() {
        // Taller than several bands, with windows larger than a band.
        let img = Image::from_fn(9, 300, |x, y| ((x * 31 + y * y) % 256) as u8);
        for n in [3, 65, 129] {
            check(&img, n, 1e-6).unwrap();
        }
    }

    #[test]
    fn every_driver_gives_the_same_bits() {
        // Several bands of both paths, windows taller than a band included.
        let img = Image::from_fn(23, 200, |x, y| ((x * 31 + y * y) % 256) as u8);
        let f = Image::from_vec(
            23,
            200,
            img.pixels().iter().map(|&v| f32::from(v) * 0.5 - 9.0).collect(),
        );
        for n in [3, 65, 301] {
            let bits = |par: &dyn Parallel, u8_input: bool| {
                let mut out = Image::<f32>::new(23, 200);
                if u8_input {
                    local_variance(par, img.view(), n, &mut out.view_mut()).unwrap();
                } else {
                    local_variance(par, f.view(), n, &mut out.view_mut()).unwrap();
                }
                out.pixels().iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            };
            for u8_input in [true, false] {
                assert_eq!(
                    bits(&Serial, u8_input),
                    bits(&Threads::new(3), u8_input),
                    "n = {n}"
                );
            }
        }
    }

    fn arb_dims() -> impl Strategy<Value = (usize, usize)> {
        prop_oneof![
            Just((1, 1)),
            (1usize..30).prop_map(|n| (1, n)),
            (1usize..30).prop_map(|n| (n, 1)),
            (1usize..40, 1usize..40)
        ]
    }

    fn arb_size() -> impl Strategy<Value = usize> {
        (0usize..12).prop_map(|k| 2 * k + 1)
    }

    proptest! {
        #[test]
        fn u8_matches_brute_force(
            (w, h, data) in arb_dims().prop_flat_map(|(w, h)| (Just(w), Just(h), proptest::collection::vec(any::<u8>(), w * h))),
            size in arb_size(),
        ) {
            check(&Image::from_vec(w, h, data), size, 1e-6)?;
        }

        #[test]
        fn u16_matches_brute_force(
            (w, h, data) in arb_dims().prop_flat_map(|(w, h)| (Just(w), Just(h), proptest::collection::vec(any::<u16>(), w * h))),
            size in arb_size(),
        ) {
            check(&Image::from_vec(w, h, data), size, 1e-6)?;
        }

        #[test]
        fn f32_matches_brute_force(
            (w, h, data) in arb_dims().prop_flat_map(|(w, h)| (Just(w), Just(h), proptest::collection::vec(-1.0e4f32..1.0e4, w * h))),
            offset in prop_oneof![Just(0.0f32), Just(1.0e5), -1.0e3f32..1.0e3],
            size in arb_size(),
        ) {
            let img = Image::from_vec(w, h, data.iter().map(|&v| v + offset).collect());
            check(&img, size, 1e-5)?;
        }
    }
}
