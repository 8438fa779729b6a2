//! Fixed-point Gaussian for 8-bit images in and 8-bit images out.
//!
//! Why: the `f32` kernel of [`crate::kernels`] converts every 8-bit sample
//! to a float and multiplies in 8-lane vectors; OpenCV, the peer on this
//! row, works on 8-bit images in 16-bit fixed point. Here both passes
//! multiply 16-bit integers into 32-bit sums (`vpmaddwd`: sixteen
//! multiply-adds per instruction, two taps at a time), the intermediate line
//! is 16-bit, and no sample is ever converted to a float. SPEC.md asks 8-bit
//! results to be rounded to nearest and to agree within ±1; this module
//! proves that bound for each kernel before using it, and the operator falls
//! back to the `f32` kernel for the kernels it cannot prove it for (none
//! up to the radius this path takes, [`MAX_RADIUS`] = 48, σ = 16 at
//! `truncate = 3`: there the bound is below 0.5) and for constant borders.
//!
//! # Arithmetic
//!
//! Weights are quantized to [`WEIGHT_BITS`] fractional bits: `q_k =
//! round(g_k·2¹⁴)` for `k ≠ 0` and `q_0 = 2¹⁴ − Σ_{k≠0} q_k`, so that the
//! integer weights sum to exactly `2¹⁴` (a constant image stays constant).
//!
//! 1. Vertical pass: `A = Σ_i q_i·X_i`, an exact integer (at most
//!    `255·2¹⁴`), rounded to [`MID_BITS`] = 6 fractional bits: `t = (A +
//!    2⁷) >> 8`, at most `255·64 = 16320`, so that two of them add up
//!    inside an `i16` (the horizontal pass adds the samples at `±k` first).
//! 2. Horizontal pass: `B = Σ_j q_j·t_j`, at most `2¹⁴·16320 < 2³¹`, and
//!    the output is `(B + 2¹⁹) >> 20`, `B / 2²⁰` rounded half up, at most 255.
//!
//! # Error bound
//!
//! Let `g_i` be the `f32` weights the exact result is defined with, `d_i =
//! q_i/2¹⁴ − g_i`, `D = Σ|d_i|` and `S = |Σ d_i| = |1 − Σ g_i|`. For any
//! samples `X_i ∈ [0, 255]`, writing `X_i = 127.5 + (X_i − 127.5)`:
//!
//! - pass 1: `|A/2¹⁴ − Σ g_i X_i| = |Σ d_i X_i| ≤ 127.5·S + 127.5·D`, and
//!   the rounding to 6 bits adds at most `2⁻⁷`;
//! - pass 2: with `v_j = Σ g_i X_i ∈ [0, 255·(1 + S)]` the exact vertical
//!   sums and `T_j = t_j/64`, `B/2²⁰ − Σ g_j v_j = Σ (q_j/2¹⁴)(T_j − v_j) +
//!   Σ d_j v_j`. The weights `q_j/2¹⁴` are non-negative and sum to 1, so the
//!   first term is at most pass 1's bound, and the second at most `127.5·S
//!   + (127.5 + 255·S)·D`.
//!
//! [`FixedKernel::bound`] is the sum, `127.5·(D + 2S) + 2⁻⁷ + (127.5 +
//! 255·S)·D`. When it is below 1, `|B/2²⁰ − y| < 1` for the exact result
//! `y`, and since both roundings move by at most ½, the output differs from
//! `round(y)` by at most 1 (an integer below 2). [`FixedKernel::new`] returns
//! `None` otherwise. The tests check the bound against the brute-force
//! result on random images and on the images that maximize each pass's
//! error, and check the vector code against the scalar code bit for bit.
//!
//! Integer sums are exact, so results do not depend on the thread count,
//! the band or the instruction set, and a crop with its halo gives the
//! whole image's bits.

use crate::isa::Isa;
use crate::kernels::Border;
use mmpipe_plugin_api::parallel::{for_each_band, Parallel};
use mmpipe_plugin_api::{ImageMut, ImageView, OpError};
use std::cell::RefCell;

/// Fractional bits of the integer weights (they sum to `2^WEIGHT_BITS`).
pub const WEIGHT_BITS: u32 = 14;
/// Fractional bits of the intermediate (vertically filtered) line.
pub const MID_BITS: u32 = 6;
/// Shift from a vertical sum to the intermediate line.
const MID_SHIFT: u32 = WEIGHT_BITS - MID_BITS;
/// Shift from a horizontal sum to the output.
const OUT_SHIFT: u32 = WEIGHT_BITS + MID_BITS;
/// Largest radius the fixed-point path takes (the bound rules out wider
/// kernels long before this; it sizes the per-row table of source rows).
pub const MAX_RADIUS: usize = 48;

/// Output rows per band, as in the `f32` kernel.
const BAND_ROWS: usize = 16;

/// A Gaussian kernel in fixed point, with its proved error bound.
#[derive(Debug, Clone, PartialEq)]
pub struct FixedKernel {
    /// `half[k]`: the integer weight of offsets ±k (the weights sum to
    /// `2^WEIGHT_BITS`).
    half: Vec<i16>,
    /// Largest possible `|B/2²⁰ − y|` over every 8-bit input (see the
    /// module docs); below 1.
    bound: f64,
}

impl FixedKernel {
    /// The fixed-point form of `weights` (odd length, centred, symmetric,
    /// non-negative), or `None` when its error bound is not below 1 or it
    /// is wider than [`MAX_RADIUS`].
    pub fn new(weights: &[f32]) -> Option<Self> {
        if weights.len() % 2 == 0 || weights.iter().any(|w| w.is_nan() || *w < 0.0) {
            return None;
        }
        let r = weights.len() / 2;
        if r > MAX_RADIUS || (0..r).any(|k| weights[k] != weights[2 * r - k]) {
            return None;
        }
        let one = f64::from(1u32 << WEIGHT_BITS);
        let g = &weights[r..];
        let mut half: Vec<i64> = g.iter().map(|&w| (f64::from(w) * one).round() as i64).collect();
        half[0] = (1i64 << WEIGHT_BITS) - 2 * half[1..].iter().sum::<i64>();
        if half[0] < 0 || half[0] > i64::from(i16::MAX) {
            return None;
        }
        // D and S over the whole kernel (each k ≠ 0 twice).
        let d = |k: usize| half[k] as f64 / one - f64::from(g[k]);
        let abs_sum = d(0).abs() + 2.0 * (1..=r).map(|k| d(k).abs()).sum::<f64>();
        let sum = (d(0) + 2.0 * (1..=r).map(d).sum::<f64>()).abs();
        let bound = 127.5 * (abs_sum + 2.0 * sum)
            + 2f64.powi(-(MID_BITS as i32 + 1))
            + (127.5 + 255.0 * sum) * abs_sum;
        (bound < 1.0).then(|| FixedKernel {
            half: half.iter().map(|&q| q as i16).collect(),
            bound,
        })
    }

    /// The kernel's radius.
    pub fn radius(&self) -> usize {
        self.half.len() - 1
    }

    /// The proved bound on `|B/2²⁰ − y|` (module docs), below 1.
    pub fn bound(&self) -> f64 {
        self.bound
    }

    /// The integer weights of offsets `0..=r`.
    pub fn half(&self) -> &[i16] {
        &self.half
    }
}

/// Whether `border` can be used by the fixed-point path (every index maps
/// into the image: not a constant border).
pub fn supports(border: Border) -> bool {
    !matches!(border, Border::Constant(_))
}

/// The scratch of one thread, reused from band to band.
#[derive(Default)]
struct Scratch {
    /// The intermediate (vertically filtered, border-extended) line.
    line: Vec<i16>,
    /// The ring of source rows (see [`RING_MIN_ROWS`]).
    ring: Vec<u8>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// Kernels of more rows than this read their source rows from a ring of
/// copies instead of the image. The `2r + 1` rows of a vertical window are
/// one image row apart, and when the row length is a multiple of 4 KiB (a
/// 4096-wide image) they all fall into the same L1 set: with more rows than
/// the cache has ways (8 or 12), the lines the hardware prefetches for the
/// next block are evicted before they are used. In the ring, rows are
/// [`ring_stride`] apart, an odd number of cache lines, so they spread over
/// the sets. Each source row is copied once per band (and the
/// `2r` rows before a band's first row once more), so the copy costs about
/// one read of the image. Measured at 4096², one thread, best of six runs
/// each: σ = 5 took 37.5 ms reading the image and 26.7 ms with the ring;
/// σ = 2 (13 rows) 13.9 and 13.6 ms.
const RING_MIN_ROWS: usize = 8;

/// Output rows per band when the source rows come from the ring: longer
/// bands refill the ring's `2r` leading rows less often.
const RING_BAND_ROWS: usize = 64;

/// Bytes between the rows of the ring: `w` rounded up to an odd number of
/// cache lines, so that consecutive rows start in different L1 sets and
/// the rows of a window go round all of them.
fn ring_stride(w: usize) -> usize {
    (w.div_ceil(64) | 1) * 64
}

/// Separable Gaussian of an 8-bit image into an 8-bit image, in fixed
/// point (module docs): columns first, then rows, `border` extending each
/// pass's line. Panics for a constant border ([`supports`]).
pub fn separable<P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, u8>,
    kernel: &FixedKernel,
    border: Border,
    dst: &mut ImageMut<'_, u8>,
) -> Result<(), OpError> {
    separable_with(Isa::detect(), par, src, kernel, border, dst)
}

/// [`separable`] with the instruction set chosen by the caller (tests run
/// every available one).
pub fn separable_with<P: Parallel + ?Sized>(
    isa: Isa,
    par: &P,
    src: ImageView<'_, u8>,
    kernel: &FixedKernel,
    border: Border,
    dst: &mut ImageMut<'_, u8>,
) -> Result<(), OpError> {
    assert!(
        supports(border),
        "the fixed-point path needs a border that maps into the image"
    );
    assert_eq!(
        (src.width(), src.height()),
        (dst.width(), dst.height()),
        "source and destination sizes differ"
    );
    let (w, h) = (src.width(), src.height());
    if w == 0 || h == 0 {
        return Ok(());
    }
    let q = kernel.half();
    let r = kernel.radius();
    let taps = 2 * r + 1;
    let use_ring = taps > RING_MIN_ROWS;
    let band_rows = if use_ring { RING_BAND_ROWS } else { BAND_ROWS };
    let stride = ring_stride(w);
    let source = |v: isize| src.row(border.index(v, h).expect("a border that maps into the image"));
    for_each_band(par, dst, band_rows, |y0, out| {
        SCRATCH.with(|cell| {
            let Scratch { line, ring } = &mut *cell.borrow_mut();
            line.resize(w + 2 * r, 0);
            if use_ring {
                ring.resize(taps * stride, 0);
            }
            // Row `v` of the (unreflected) source lives in slot `v mod
            // taps` of the ring.
            let slot = |v: isize| v.rem_euclid(taps as isize) as usize * stride;
            let put = |ring: &mut [u8], v: isize| {
                let at = slot(v);
                ring[at..at + w].copy_from_slice(source(v));
            };
            if use_ring {
                for v in y0 as isize - r as isize..y0 as isize + r as isize {
                    put(ring, v);
                }
            }
            for i in 0..out.height() {
                let y = (y0 + i) as isize;
                if use_ring {
                    put(ring, y + r as isize);
                }
                let ring: &[u8] = ring;
                let at = |k: isize| {
                    if use_ring {
                        let from = slot(y + k);
                        &ring[from..from + w]
                    } else {
                        source(y + k)
                    }
                };
                // rows[0] is the centre, rows[2k − 1] and rows[2k] the
                // rows at −k and +k.
                let mut rows: [&[u8]; 2 * MAX_RADIUS + 1] = [&[]; 2 * MAX_RADIUS + 1];
                rows[0] = at(0);
                for k in 1..=r {
                    rows[2 * k - 1] = at(-(k as isize));
                    rows[2 * k] = at(k as isize);
                }
                let rows = &rows[..taps];
                vertical(isa, rows, q, &mut line[r..r + w]);
                extend(line, r, border);
                horizontal(isa, line, q, out.row_mut(i));
            }
        });
    })
}

/// Extends `line` (`w + 2r` values, the row in `line[r..r + w]`) by the
/// border in place: `line[j]` stands for index `j − r`.
fn extend(line: &mut [i16], r: usize, border: Border) {
    let w = line.len() - 2 * r;
    for j in (0..r).chain(r + w..w + 2 * r) {
        let i = border
            .index(j as isize - r as isize, w)
            .expect("a border that maps into the image");
        line[j] = line[r + i];
    }
}

/// The vertical pass of one output row into `out` (its `w` columns):
/// `t = (Σ q_k·(X(−k) + X(+k)) + 2⁷) >> 8`.
fn vertical(isa: Isa, rows: &[&[u8]], q: &[i16], out: &mut [i16]) {
    let w = out.len();
    assert!(rows.len() == 2 * q.len() - 1 && rows.iter().all(|row| row.len() == w));
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx2Fma {
        // SAFETY: `Isa::Avx2Fma` is only produced by `Isa::detect` after the
        // CPU reported AVX2.
        done = unsafe { avx2::vertical(rows, q, out) };
    }
    vertical_scalar(rows, q, out, done);
}

/// The horizontal pass of one border-extended line into `out`:
/// `(Σ q_k·(t(x − k) + t(x + k)) + 2¹⁹) >> 20`.
fn horizontal(isa: Isa, line: &[i16], q: &[i16], out: &mut [u8]) {
    assert_eq!(line.len(), out.len() + 2 * (q.len() - 1));
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx2Fma {
        // SAFETY: as in `vertical`.
        done = unsafe { avx2::horizontal(line, q, out) };
    }
    horizontal_scalar(line, q, out, done);
}

/// The simple form of [`vertical`], for columns `from..`: the reference the
/// vector code is tested against, and its tail.
fn vertical_scalar(rows: &[&[u8]], q: &[i16], out: &mut [i16], from: usize) {
    for (x, o) in out.iter_mut().enumerate().skip(from) {
        let mut a = i32::from(q[0]) * i32::from(rows[0][x]);
        for (k, &qk) in q.iter().enumerate().skip(1) {
            a += i32::from(qk) * (i32::from(rows[2 * k - 1][x]) + i32::from(rows[2 * k][x]));
        }
        *o = ((a + (1 << (MID_SHIFT - 1))) >> MID_SHIFT) as i16;
    }
}

/// The simple form of [`horizontal`], for outputs `from..`.
fn horizontal_scalar(line: &[i16], q: &[i16], out: &mut [u8], from: usize) {
    let r = q.len() - 1;
    for (x, o) in out.iter_mut().enumerate().skip(from) {
        let c = x + r;
        let mut b = i32::from(q[0]) * i32::from(line[c]);
        for (k, &qk) in q.iter().enumerate().skip(1) {
            b += i32::from(qk) * (i32::from(line[c - k]) + i32::from(line[c + k]));
        }
        *o = ((b + (1 << (OUT_SHIFT - 1))) >> OUT_SHIFT) as u8;
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    //! The two passes, sixteen pixels at a time: the samples of two taps
    //! are interleaved (`vpunpck{l,h}wd`) and multiplied by their two
    //! weights and summed in one `vpmaddwd`. The interleaving works within
    //! 128-bit halves, and `vpackssdw` undoes it in the same halves, so the
    //! results come out in column order.
    use super::{MAX_RADIUS, MID_SHIFT, OUT_SHIFT};
    use std::arch::x86_64::*;

    /// Calls `$f::<R>($args)` with the radius `$r` as the constant `R` for
    /// the radii of σ up to about 2.5 (whose tap loops are then unrolled:
    /// at σ = 1 the loop's own bookkeeping was a visible share of the
    /// horizontal pass), and `$f::<0>` (any radius) otherwise.
    macro_rules! specialized {
        ($r:expr, $f:ident, $($arg:expr),*) => {
            match $r {
                1 => $f::<1>($($arg),*),
                2 => $f::<2>($($arg),*),
                3 => $f::<3>($($arg),*),
                4 => $f::<4>($($arg),*),
                5 => $f::<5>($($arg),*),
                6 => $f::<6>($($arg),*),
                7 => $f::<7>($($arg),*),
                8 => $f::<8>($($arg),*),
                _ => $f::<0>($($arg),*),
            }
        };
    }

    /// The radius: `R` when it is set (a compile-time constant), else `r`.
    #[inline(always)]
    fn radius<const R: usize>(r: usize) -> usize {
        if R == 0 {
            r
        } else {
            assert_eq!(r, R, "specialized for another radius");
            R
        }
    }

    /// Two 16-bit weights in each 32-bit lane: `lo` for the even, `hi` for
    /// the odd 16-bit element.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn pair(lo: i16, hi: i16) -> __m256i {
        _mm256_set1_epi32(i32::from(lo as u16) | (i32::from(hi as u16) << 16))
    }

    /// `sum += a·wa + b·wb` for the sixteen 16-bit lanes of `a` and `b`,
    /// into two vectors of eight 32-bit sums (`lo`: the low four lanes of
    /// each 128-bit half, `hi`: the high four).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn madd2(a: __m256i, b: __m256i, weights: __m256i, sums: (__m256i, __m256i)) -> (__m256i, __m256i) {
        (
            _mm256_add_epi32(sums.0, _mm256_madd_epi16(_mm256_unpacklo_epi16(a, b), weights)),
            _mm256_add_epi32(sums.1, _mm256_madd_epi16(_mm256_unpackhi_epi16(a, b), weights)),
        )
    }

    /// Tap `m` of the vertical pass at `x`: the centre row widened to 16
    /// bits for `m = 0`, else the sum of the rows at ±m.
    ///
    /// # Safety
    ///
    /// `rows[0]`, `rows[2m − 1]` and `rows[2m]` must point to at least
    /// `x + 16` readable bytes.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn vertical_term(rows: &[*const u8], m: usize, x: usize) -> __m256i {
        // SAFETY: the caller's guarantee covers the 16 bytes read per row.
        let load = |p: *const u8| unsafe { _mm_loadu_si128(p.add(x) as *const __m128i) };
        if m == 0 {
            _mm256_cvtepu8_epi16(load(rows[0]))
        } else {
            _mm256_add_epi16(
                _mm256_cvtepu8_epi16(load(rows[2 * m - 1])),
                _mm256_cvtepu8_epi16(load(rows[2 * m])),
            )
        }
    }

    /// Tap `k` of the horizontal pass around `c`: `line[c..c + 16]` for `k =
    /// 0`, else `line[c − k..] + line[c + k..]`.
    ///
    /// # Safety
    ///
    /// `line[c − k .. c + k + 16]` must be readable.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn horizontal_term(line: *const i16, k: usize, c: usize) -> __m256i {
        // SAFETY: the caller's guarantee covers the 32 bytes read at each end.
        let load = |i: usize| unsafe { _mm256_loadu_si256(line.add(i) as *const __m256i) };
        if k == 0 {
            load(c)
        } else {
            _mm256_add_epi16(load(c - k), load(c + k))
        }
    }

    /// Columns per block of the vertical pass: four vectors, a whole cache
    /// line of each source row. The `2r + 1` rows are a multiple of 4 KiB
    /// apart, so they fall into the same L1 sets, and with more rows than
    /// the cache has ways a line is gone before the next block could reuse
    /// it: each line must be used up at once (with 16 columns a block, σ = 5
    /// ran six times slower).
    const GROUPS: usize = 4;

    /// The vertical pass for the `16·G` columns from `x`, as sixteen 16-bit
    /// results per vector.
    ///
    /// # Safety
    ///
    /// As [`vertical_term`] for `x + 16·G` and every tap `m <= r`.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn vertical_block<const G: usize, const R: usize>(
        rows: &[*const u8],
        weights: &[__m256i],
        r: usize,
        x: usize,
    ) -> [__m256i; G] {
        let r = radius::<R>(r);
        let round = _mm256_set1_epi32(1 << (MID_SHIFT - 1));
        let mut sums = [(round, round); G];
        // SAFETY: the terms' reads are the caller's guarantee.
        unsafe {
            let mut m = 0;
            while m < r {
                for (g, sum) in sums.iter_mut().enumerate() {
                    let at = x + 16 * g;
                    *sum = madd2(
                        vertical_term(rows, m, at),
                        vertical_term(rows, m + 1, at),
                        weights[m / 2],
                        *sum,
                    );
                }
                m += 2;
            }
            if m == r {
                for (g, sum) in sums.iter_mut().enumerate() {
                    *sum = madd2(
                        vertical_term(rows, m, x + 16 * g),
                        _mm256_setzero_si256(),
                        weights[m / 2],
                        *sum,
                    );
                }
            }
        }
        sums.map(|(lo, hi)| {
            _mm256_packs_epi32(
                _mm256_srai_epi32::<{ MID_SHIFT as i32 }>(lo),
                _mm256_srai_epi32::<{ MID_SHIFT as i32 }>(hi),
            )
        })
    }

    /// Vertical pass over the first `out.len() / 16 · 16` columns; returns
    /// how many it did. `rows[0]` is the centre, `rows[2k − 1]` and
    /// `rows[2k]` the rows at ±k. Panics unless every row is at least
    /// `out.len()` long and there are `2·q.len() − 1` of them.
    #[target_feature(enable = "avx2")]
    pub fn vertical(rows: &[&[u8]], q: &[i16], out: &mut [i16]) -> usize {
        specialized!(q.len() - 1, vertical_with, rows, q, out)
    }

    /// [`vertical`] for radius `R` known at compile time (all its loops
    /// unrolled), or for any radius when `R = 0`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn vertical_with<const R: usize>(rows: &[&[u8]], q: &[i16], out: &mut [i16]) -> usize {
        let w = out.len();
        let r = radius::<R>(q.len() - 1);
        assert!(r <= MAX_RADIUS && rows.len() == 2 * r + 1 && rows.iter().all(|row| row.len() >= w));
        let mut ptrs = [std::ptr::null::<u8>(); 2 * MAX_RADIUS + 1];
        for (p, row) in ptrs.iter_mut().zip(rows) {
            *p = row.as_ptr();
        }
        let weights: [__m256i; MAX_RADIUS / 2 + 1] = std::array::from_fn(|m| {
            pair(
                q.get(2 * m).copied().unwrap_or(0),
                q.get(2 * m + 1).copied().unwrap_or(0),
            )
        });
        let store = |dst: &mut [i16], v: __m256i| {
            assert_eq!(dst.len(), 16);
            // SAFETY: `dst` is 16 values, the 32 bytes written.
            unsafe { _mm256_storeu_si256(dst.as_mut_ptr() as *mut __m256i, v) }
        };
        let wide = w / (16 * GROUPS) * (16 * GROUPS);
        for (b, dst) in out[..wide].chunks_exact_mut(16 * GROUPS).enumerate() {
            // SAFETY: `16·GROUPS·(b + 1) <= w`, and every row holds `w`
            // bytes (asserted above).
            let v = unsafe { vertical_block::<GROUPS, R>(&ptrs, &weights, r, 16 * GROUPS * b) };
            for (d, v) in dst.chunks_exact_mut(16).zip(v) {
                store(d, v);
            }
        }
        let blocks = w / 16;
        for (b, dst) in out.chunks_exact_mut(16).enumerate().take(blocks).skip(wide / 16) {
            // SAFETY: as above, with `16·(b + 1) <= w`.
            let [v] = unsafe { vertical_block::<1, R>(&ptrs, &weights, r, 16 * b) };
            store(dst, v);
        }
        16 * blocks
    }

    /// Horizontal pass over the first `out.len() / 16 · 16` outputs of the
    /// border-extended `line`; returns how many it did. Panics unless
    /// `line.len() == out.len() + 2r`.
    #[target_feature(enable = "avx2")]
    pub fn horizontal(line: &[i16], q: &[i16], out: &mut [u8]) -> usize {
        specialized!(q.len() - 1, horizontal_with, line, q, out)
    }

    /// [`horizontal`] for radius `R` known at compile time, or for any
    /// radius when `R = 0`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn horizontal_with<const R: usize>(line: &[i16], q: &[i16], out: &mut [u8]) -> usize {
        let r = radius::<R>(q.len() - 1);
        assert!(r <= MAX_RADIUS && line.len() == out.len() + 2 * r);
        let weights: [__m256i; MAX_RADIUS / 2 + 1] = std::array::from_fn(|m| {
            pair(
                q.get(2 * m).copied().unwrap_or(0),
                q.get(2 * m + 1).copied().unwrap_or(0),
            )
        });
        let round = _mm256_set1_epi32(1 << (OUT_SHIFT - 1));
        let zero = _mm256_setzero_si256();
        let p = line.as_ptr();
        let blocks = out.len() / 16;
        for (b, dst) in out.chunks_exact_mut(16).enumerate().take(blocks) {
            let c = 16 * b + r;
            let mut sums = (round, round);
            // SAFETY: the terms read `line[c − k .. c + k + 16]` for `k <= r`:
            // `c − k >= 0` and `c + k + 16 <= 16b + 16 + 2r <= w + 2r`, the
            // line's length.
            unsafe {
                let mut k = 0;
                while k < r {
                    let (a, d) = (horizontal_term(p, k, c), horizontal_term(p, k + 1, c));
                    sums = madd2(a, d, weights[k / 2], sums);
                    k += 2;
                }
                if k == r {
                    sums = madd2(horizontal_term(p, k, c), zero, weights[k / 2], sums);
                }
            }
            let lo = _mm256_srai_epi32::<{ OUT_SHIFT as i32 }>(sums.0);
            let hi = _mm256_srai_epi32::<{ OUT_SHIFT as i32 }>(sums.1);
            let words = _mm256_packs_epi32(lo, hi);
            // Bytes 0–7 and 16–23 hold the sixteen outputs in order.
            let bytes = _mm256_packus_epi16(words, words);
            let bytes = _mm256_permute4x64_epi64::<0b1000>(bytes);
            // SAFETY: `dst` is 16 bytes, the bytes written.
            unsafe { _mm_storeu_si128(dst.as_mut_ptr() as *mut __m128i, _mm256_castsi256_si128(bytes)) };
        }
        16 * blocks
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::gaussian_weights;
    use mmpipe_plugin_api::parallel::{Serial, Threads};
    use mmpipe_plugin_api::Image;
    use proptest::prelude::*;

    /// The exact result `Σ g_i g_j X` in f64 with the f32 weights, written
    /// as literally as possible.
    fn exact(src: &Image<u8>, weights: &[f32], border: Border) -> Vec<f64> {
        let (w, h) = (src.width(), src.height());
        let r = (weights.len() / 2) as isize;
        let mut out = vec![0.0; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut s = 0.0f64;
                for j in -r..=r {
                    let yy = border.index(y as isize + j, h).unwrap();
                    let mut v = 0.0f64;
                    for i in -r..=r {
                        let xx = border.index(x as isize + i, w).unwrap();
                        v += f64::from(weights[(i + r) as usize]) * f64::from(src.get(xx, yy));
                    }
                    // Columns first: the vertical pass is on the outside
                    // here, which does not change the exact sum.
                    s += f64::from(weights[(j + r) as usize]) * v;
                }
                out[y * w + x] = s;
            }
        }
        out
    }

    fn smooth(isa: Isa, src: &Image<u8>, kernel: &FixedKernel, border: Border) -> Image<u8> {
        let mut out = Image::new(src.width(), src.height());
        separable_with(isa, &Serial, src.view(), kernel, border, &mut out.view_mut()).unwrap();
        out
    }

    /// Checks `out` against the exact result: within the proved bound of
    /// it before rounding, and so within 1 of it rounded.
    fn check(src: &Image<u8>, sigma: f64, border: Border) -> Result<(), String> {
        let weights = gaussian_weights(sigma, 3.0);
        let Some(kernel) = FixedKernel::new(&weights) else {
            return Ok(());
        };
        let want = exact(src, &weights, border);
        for isa in Isa::available() {
            let out = smooth(isa, src, &kernel, border);
            for (i, (&o, &y)) in out.pixels().iter().zip(&want).enumerate() {
                // The output is B/2²⁰ rounded half up: |o − y| < bound + ½.
                if (f64::from(o) - y).abs() > kernel.bound() + 0.5 {
                    return Err(format!("{isa:?} σ={sigma} pixel {i}: {o} against {y}"));
                }
                if (f64::from(o) - y.round().clamp(0.0, 255.0)).abs() > 1.0 {
                    return Err(format!("{isa:?} σ={sigma} pixel {i}: {o} against round({y})"));
                }
            }
        }
        Ok(())
    }

    #[test]
    fn the_operators_kernels_take_the_fixed_point_path() {
        for sigma in [0.3, 0.5, 1.0, 2.0, 3.5, 5.0, 8.0] {
            let kernel = FixedKernel::new(&gaussian_weights(sigma, 3.0))
                .unwrap_or_else(|| panic!("σ = {sigma} has no fixed-point kernel"));
            assert_eq!(
                kernel.half().iter().map(|&q| i32::from(q)).sum::<i32>() * 2 - i32::from(kernel.half()[0]),
                1 << WEIGHT_BITS
            );
            assert!(kernel.bound() < 1.0);
        }
        // Wide kernels are left to the f32 path.
        assert_eq!(FixedKernel::new(&gaussian_weights(40.0, 3.0)), None);
        assert_eq!(FixedKernel::new(&[0.5, 0.5]), None);
        assert_eq!(FixedKernel::new(&[0.2, 0.7, 0.1]), None);
    }

    #[test]
    fn sums_fit_their_integers() {
        // The largest intermediate and output: a white image.
        for sigma in [0.5, 1.0, 2.0, 5.0, 8.0] {
            let kernel = FixedKernel::new(&gaussian_weights(sigma, 3.0)).unwrap();
            let white = Image::from_vec(37, 21, vec![255u8; 37 * 21]);
            for isa in Isa::available() {
                assert_eq!(
                    smooth(isa, &white, &kernel, Border::Reflect101),
                    white,
                    "{isa:?} σ={sigma}"
                );
            }
        }
    }

    #[test]
    fn a_constant_image_stays_constant() {
        let kernel = FixedKernel::new(&gaussian_weights(2.0, 3.0)).unwrap();
        for v in [0u8, 1, 77, 128, 254] {
            let img = Image::from_vec(40, 9, vec![v; 360]);
            for isa in Isa::available() {
                assert_eq!(smooth(isa, &img, &kernel, Border::Reflect), img);
            }
        }
    }

    #[test]
    fn worst_case_images_stay_inside_the_bound() {
        // The input that maximizes the error of a pass is 255 where the
        // quantized weight is above the exact one and 0 elsewhere (and the
        // opposite); a separable pattern of that sign does both passes.
        for sigma in [0.7, 1.0, 1.5, 2.0, 3.0, 5.0, 8.0] {
            let weights = gaussian_weights(sigma, 3.0);
            let kernel = FixedKernel::new(&weights).unwrap();
            let r = kernel.radius();
            let one = f64::from(1u32 << WEIGHT_BITS);
            let sign = |i: usize| {
                let k = i.abs_diff(r);
                f64::from(kernel.half()[k]) / one > f64::from(weights[r + k])
            };
            let n = 2 * r + 1;
            for flip in [false, true] {
                let img = Image::from_fn(n + 20, n, |x, y| {
                    let on = (x < n && sign(x)) == (sign(y) ^ flip);
                    if on {
                        255u8
                    } else {
                        0
                    }
                });
                check(&img, sigma, Border::Replicate).unwrap();
            }
        }
    }

    #[test]
    fn every_thread_count_gives_the_same_bits() {
        let img = Image::from_fn(301, 97, |x, y| ((x * 7919 + y * 104_729) % 251) as u8);
        let kernel = FixedKernel::new(&gaussian_weights(2.0, 3.0)).unwrap();
        let serial = smooth(Isa::detect(), &img, &kernel, Border::Reflect101);
        let mut pooled = Image::new(301, 97);
        separable(
            &Threads::new(3),
            img.view(),
            &kernel,
            Border::Reflect101,
            &mut pooled.view_mut(),
        )
        .unwrap();
        assert_eq!(pooled, serial);
    }

    fn arb_image() -> impl Strategy<Value = Image<u8>> {
        (1usize..70, 1usize..24).prop_flat_map(|(w, h)| {
            prop::collection::vec(any::<u8>(), w * h).prop_map(move |v| Image::from_vec(w, h, v))
        })
    }

    fn arb_border() -> impl Strategy<Value = Border> {
        prop_oneof![
            Just(Border::Reflect101),
            Just(Border::Reflect),
            Just(Border::Replicate)
        ]
    }

    proptest! {
        #[test]
        fn issue_18_fixed_point_is_within_one_of_the_exact_rounded_result(img in arb_image(), sigma in 0.2f64..9.0, border in arb_border()) {
            check(&img, sigma, border).map_err(TestCaseError::fail)?;
        }

        #[test]
        fn vector_code_matches_scalar_code(img in arb_image(), sigma in 0.2f64..9.0, border in arb_border()) {
            if let Some(kernel) = FixedKernel::new(&gaussian_weights(sigma, 3.0)) {
                let base = smooth(Isa::Baseline, &img, &kernel, border);
                for isa in Isa::available() {
                    prop_assert_eq!(&smooth(isa, &img, &kernel, border), &base);
                }
            }
        }

        #[test]
        fn extreme_images_stay_within_one(bits in prop::collection::vec(any::<bool>(), 40 * 30), sigma in 0.2f64..9.0) {
            // Black and white only: the inputs that make the error largest.
            let img = Image::from_vec(40, 30, bits.iter().map(|&b| if b { 255 } else { 0 }).collect());
            check(&img, sigma, Border::Reflect101).map_err(TestCaseError::fail)?;
        }
    }
}
