//! Separable linear filtering: the sampled Gaussian and a 1-D correlation
//! with border extension, applied along columns and then along rows.
//!
//! Why this shape: a 4096 × 4096 image does not fit in cache, so the
//! kernel makes one pass over the input and one over the output and keeps
//! everything else in L1/L2; there is no intermediate image. The image is
//! cut into bands of rows spread over the host's pool (band boundaries
//! depend only on the image, so results never depend on the thread count).
//! Within a band, each output row's vertical pass sums its `2r + 1` source
//! rows into an `f32` line, blocks of 64 columns held in registers over all
//! taps; the line is extended by the border in place, and the horizontal
//! pass slides the kernel along it, again 64 outputs at a time in registers.
//! Two forms of the vertical pass, chosen per input type by measurement
//! ([`Sample::TILED`]): row by row with symmetric taps added first,
//! `w_k · (above + below)` (half the multiplications; best for 8- and 16-bit
//! input, whose rows are cheap to reload), or by tiles of 4 output rows
//! that load each source row once for all four (best for `f32` input, where
//! reloading `2r + 1` rows of 16 KiB per output row is bound by L2
//! bandwidth). No allocation per row: the line buffers live in a per-thread
//! scratch reused from band to band. The inner loops are compiled for
//! AVX2+FMA as well and chosen at run time ([`crate::isa`]).
//!
//! Arithmetic: the weights are computed and normalized in `f64`, then cast
//! to `f32`; both passes accumulate in `f32` in a fixed order per pixel, so
//! results never depend on the thread count. This keeps `f32` output within
//! about 1e-5 of scipy.ndimage on 8-bit data, far inside SPEC.md's 5e-4, and
//! integer outputs are the rounded `f32` result. One case leaves this
//! module: 8-bit images smoothed into 8-bit images go through the
//! fixed-point kernel of [`crate::fixed`], which proves its ±1 bound per
//! kernel and hands back here the kernels it cannot prove it for.

use crate::isa::{madd, multiversion, Isa};
use mmpipe_plugin_api::parallel::{for_each_band, Parallel};
use mmpipe_plugin_api::{ImageMut, ImageView, OpError, Pixel};
use std::cell::RefCell;

/// A pixel type the filters read and write.
pub trait Sample: Pixel {
    /// The grey level as `f32`.
    fn to_f32(self) -> f32;
    /// An `f32` result in this type: integers round to nearest (half away
    /// from zero) and saturate (NaN gives 0); `f32` is kept as is.
    fn from_f32(v: f32) -> Self;
    /// Whether the vertical pass works on tiles of rows (each source row
    /// loaded once for [`TILE`] output rows, all `2r + 1` taps multiplied)
    /// or row by row (symmetric taps added first, `r + 1` multiplications).
    /// Tiles win for `f32`, whose rows are 4 bytes a pixel and need no
    /// conversion; 8- and 16-bit rows are cheap to reload from cache
    /// and the tile's extra multiplications cost more than it saves, so row
    /// by row wins there.
    const TILED: bool;
}

/// `v` rounded to nearest (half away from zero) and saturated to
/// `0..=max` (NaN gives 0), as an integer: the same as `v.round() as u8`
/// (or `u16`), in four vector instructions (`maxps`, `minps`, `addps`,
/// `cvttps2dq`) instead of a rounding, two clamps and a conversion.
///
/// Clamping first leaves `c ∈ [0, max]`, where half-away rounding is
/// `trunc(c + 0.49999997)` (the largest float below ½): adding ½ itself
/// would round `0.49999997 + 0.5` up to 1, and for ties `k + ½` the sum
/// `k + 0.99999997` rounds to `k + 1` (`integer_conversion_matches_as`
/// checks every float near each integer and tie, and a sample of all of
/// them).
#[inline(always)]
fn round_saturating(v: f32, max: f32) -> i32 {
    debug_assert!((0.0..=65535.0).contains(&max));
    // Written as selects so that they compile to `maxps` / `minps`, whose
    // NaN rule (the second operand) maps NaN to 0.
    let c = if v > 0.0 { v } else { 0.0 };
    let c = if c < max { c } else { max };
    // `as i32` would saturate, which LLVM does one lane at a time, and this
    // conversion runs for every output pixel.
    #[allow(unsafe_code)]
    // SAFETY: `c + 0.49999997` lies in `[0, max + 1)` with `max` at most
    // 65535 (both callers), so it is finite and its truncation fits in an
    // `i32`, as `to_int_unchecked` requires.
    unsafe {
        (c + 0.499_999_97).to_int_unchecked::<i32>()
    }
}

impl Sample for u8 {
    const TILED: bool = false;
    #[inline(always)]
    fn to_f32(self) -> f32 {
        f32::from(self)
    }
    #[inline(always)]
    fn from_f32(v: f32) -> Self {
        // Clamped again as an integer (a no-op on these values) so that the
        // narrowing compiles to saturating packs, not a shuffle per lane.
        round_saturating(v, 255.0).clamp(0, 255) as u8
    }
}

impl Sample for u16 {
    const TILED: bool = false;
    #[inline(always)]
    fn to_f32(self) -> f32 {
        f32::from(self)
    }
    #[inline(always)]
    fn from_f32(v: f32) -> Self {
        round_saturating(v, 65535.0).clamp(0, 65535) as u16
    }
}

impl Sample for f32 {
    const TILED: bool = true;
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
    #[inline]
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

/// Separable correlation of `src` with `weights` (odd length, centred,
/// symmetric) along columns and then along rows, into `dst` (same size, any
/// sample type).
///
/// Each pass extends its line by `border` independently, as
/// scipy.ndimage's `correlate1d` does; with a constant border the second
/// pass therefore sees the constant outside the image, not a filtered
/// constant. (The order of the passes does not change the result beyond
/// `f32` rounding: both compute `Σ w_i w_j · X(x + i, y + j)` with the
/// separable border map.)
pub fn separable<S: Sample, T: Sample, P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, S>,
    weights: &[f32],
    border: Border,
    dst: &mut ImageMut<'_, T>,
) -> Result<(), OpError> {
    separable_with(Isa::detect(), par, src, weights, border, dst)
}

/// Output rows per band: a multiple of [`TILE`], small enough to spread
/// well over the pool, large enough that a band's start-up is negligible.
const BAND_ROWS: usize = 16;

/// Output rows whose vertical pass is computed together: each source row
/// is loaded (and converted to `f32`) once for all of them, instead of
/// once per output row.
const TILE: usize = 4;

/// Columns per block of the tiled vertical pass: `TILE` rows × two AVX2
/// registers of accumulators.
const TILE_BLOCK: usize = 16;

/// The per-thread scratch of [`separable_with`], reused from band to band:
/// one border-extended line per row of a tile and the source rows of the
/// taps.
#[derive(Default)]
struct Scratch {
    lines: Vec<f32>,
    rows: Vec<usize>,
    taps: Vec<(usize, usize)>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// [`separable`] with the instruction set chosen by the caller (tests run
/// every available one).
pub fn separable_with<S: Sample, T: Sample, P: Parallel + ?Sized>(
    isa: Isa,
    par: &P,
    src: ImageView<'_, S>,
    weights: &[f32],
    border: Border,
    dst: &mut ImageMut<'_, T>,
) -> Result<(), OpError> {
    assert!(weights.len() % 2 == 1, "kernel length must be odd");
    let r = weights.len() / 2;
    assert!(
        (0..r).all(|k| weights[k] == weights[2 * r - k]),
        "kernel must be symmetric"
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
    // half[k] is the weight of offsets ±k; tile[j][i] the weight of source
    // row y0 − r + j for output row y0 + i (0 outside its window).
    let half = &weights[r..];
    let tile: Vec<[f32; TILE]> = (0..2 * r + TILE)
        .map(|j| {
            std::array::from_fn(|i| {
                let d = (j as isize - r as isize - i as isize).unsigned_abs();
                if d <= r {
                    half[d]
                } else {
                    0.0
                }
            })
        })
        .collect();
    let line_len = w + 2 * r;
    for_each_band(par, dst, BAND_ROWS, |y0, out| {
        let range = y0..y0 + out.height();
        SCRATCH.with(|cell| {
            let sc = &mut *cell.borrow_mut();
            sc.lines.resize(TILE * line_len, 0.0);
            sc.rows.resize(2 * r + TILE, 0);
            sc.taps.resize(r, (0, 0));
            let mut y = range.start;
            while y < range.end {
                // Tiles need 2r + 1 >= TILE taps and every source row inside
                // the image or mapped into it.
                let tiled = S::TILED
                    && r >= 2
                    && y + TILE <= range.end
                    && (!matches!(border, Border::Constant(_)) || (y >= r && y + TILE - 1 + r < h));
                if tiled {
                    for (j, row) in sc.rows.iter_mut().enumerate() {
                        *row = border
                            .index((y + j) as isize - r as isize, h)
                            .expect("a border that maps into the image");
                    }
                    filter_tile(
                        isa,
                        src,
                        half,
                        &tile,
                        border,
                        &sc.rows,
                        &mut sc.lines,
                        out,
                        y - y0,
                    );
                    y += TILE;
                } else {
                    let line = &mut sc.lines[..line_len];
                    filter_row(isa, src, y, half, border, line, &mut sc.taps, out.row_mut(y - y0));
                    y += 1;
                }
            }
        });
    })
}

/// Outputs per register block: eight AVX2 registers of `f32`.
const BLOCK: usize = 64;

/// Vertical pass, register-blocked: `acc[x] = w0·X(y) + Σ_k w_k·(X(y − k) +
/// X(y + k))` for blocks of [`BLOCK`] columns held in registers over all
/// taps (the input rows come from L1/L2: consecutive output rows share
/// them). `taps[k - 1]` holds the rows standing for `y − k` and `y + k`.
#[inline(always)]
fn vertical_blocked<S: Sample, const FMA: bool>(
    src: ImageView<'_, S>,
    y: usize,
    half: &[f32],
    taps: &[(usize, usize)],
    acc: &mut [f32],
) {
    debug_assert_eq!(taps.len() + 1, half.len());
    let centre = src.row(y);
    let w0 = half[0];
    let done = acc.len() - acc.len() % BLOCK;
    let mut blocks = acc.chunks_exact_mut(BLOCK);
    for (b, a) in (&mut blocks).enumerate() {
        let x0 = b * BLOCK;
        let c: &[S; BLOCK] = centre[x0..x0 + BLOCK].try_into().expect("block");
        let mut s = [0.0f32; BLOCK];
        for l in 0..BLOCK {
            s[l] = w0 * c[l].to_f32();
        }
        for (&wk, &(up, down)) in half[1..].iter().zip(taps) {
            let p: &[S; BLOCK] = src.row(up)[x0..x0 + BLOCK].try_into().expect("block");
            let q: &[S; BLOCK] = src.row(down)[x0..x0 + BLOCK].try_into().expect("block");
            for l in 0..BLOCK {
                s[l] = madd::<FMA>(wk, p[l].to_f32() + q[l].to_f32(), s[l]);
            }
        }
        a.copy_from_slice(&s);
    }
    for (x, a) in (done..).zip(blocks.into_remainder()) {
        let mut s = w0 * centre[x].to_f32();
        for (&wk, &(up, down)) in half[1..].iter().zip(taps) {
            s = madd::<FMA>(wk, src.row(up)[x].to_f32() + src.row(down)[x].to_f32(), s);
        }
        *a = s;
    }
}

/// Vertical pass, one sweep over the line per tap (or pair of taps): the
/// general form, for rows whose window leaves the image under a constant
/// border. Same order of additions as [`vertical_blocked`].
#[inline(always)]
fn vertical_sweeps<S: Sample, const FMA: bool>(
    src: ImageView<'_, S>,
    y: usize,
    half: &[f32],
    border: Border,
    acc: &mut [f32],
) {
    let h = src.height();
    let fill = border.fill();
    for (a, &v) in acc.iter_mut().zip(src.row(y)) {
        *a = half[0] * v.to_f32();
    }
    let yi = y as isize;
    let rows = |k: usize| {
        let k = k as isize;
        (
            border.index(yi - k, h).map(|i| src.row(i)),
            border.index(yi + k, h).map(|i| src.row(i)),
        )
    };
    for (k, &wk) in half.iter().enumerate().skip(1) {
        match rows(k) {
            (Some(p), Some(q)) => {
                for ((a, &p), &q) in acc.iter_mut().zip(p).zip(q) {
                    *a = madd::<FMA>(wk, p.to_f32() + q.to_f32(), *a);
                }
            }
            (Some(p), None) | (None, Some(p)) => {
                for (a, &p) in acc.iter_mut().zip(p) {
                    *a = madd::<FMA>(wk, p.to_f32() + fill, *a);
                }
            }
            (None, None) => {
                let c = fill + fill;
                for a in acc.iter_mut() {
                    *a = madd::<FMA>(wk, c, *a);
                }
            }
        }
    }
}

/// Vertical pass in the order of [`vertical_tile`]: `acc[x] = Σ_{j=0}^{2r}
/// w_{|j−r|}·X(y − r + j)`, top to bottom, starting from 0, for a row with
/// every source row inside the image or mapped into it. A row of a tiled
/// sample type computed alone gets the same bits as in a tile.
#[inline(always)]
fn vertical_in_tile_order<S: Sample, const FMA: bool>(
    src: ImageView<'_, S>,
    y: usize,
    half: &[f32],
    border: Border,
    acc: &mut [f32],
) {
    let r = half.len() - 1;
    let h = src.height();
    let tap = |j: usize| {
        let row = border
            .index(y as isize - r as isize + j as isize, h)
            .expect("a border that maps into the image");
        (half[(j as isize - r as isize).unsigned_abs()], src.row(row))
    };
    let done = acc.len() - acc.len() % BLOCK;
    let mut blocks = acc.chunks_exact_mut(BLOCK);
    for (b, a) in (&mut blocks).enumerate() {
        let x0 = b * BLOCK;
        let mut s = [0.0f32; BLOCK];
        for j in 0..=2 * r {
            let (wt, row) = tap(j);
            let p: &[S; BLOCK] = row[x0..x0 + BLOCK].try_into().expect("block");
            for l in 0..BLOCK {
                s[l] = madd::<FMA>(wt, p[l].to_f32(), s[l]);
            }
        }
        a.copy_from_slice(&s);
    }
    for (x, a) in (done..).zip(blocks.into_remainder()) {
        let mut s = 0.0f32;
        for j in 0..=2 * r {
            let (wt, row) = tap(j);
            s = madd::<FMA>(wt, row[x].to_f32(), s);
        }
        *a = s;
    }
}

/// Horizontal pass over a border-extended line (`line[j]` stands for
/// column `j − r`), [`BLOCK`] outputs at a time in registers.
#[inline(always)]
fn horizontal<T: Sample, const FMA: bool>(line: &[f32], half: &[f32], out: &mut [T]) {
    let r = half.len() - 1;
    let w = out.len();
    let w0 = half[0];
    let mut blocks = out.chunks_exact_mut(BLOCK);
    for (b, o) in (&mut blocks).enumerate() {
        let x0 = b * BLOCK;
        // The block's inputs: line[x0 .. x0 + BLOCK + 2r], so each tap's
        // slices are bounds-checked once.
        let window = &line[x0..x0 + BLOCK + 2 * r];
        let c: &[f32; BLOCK] = window[r..r + BLOCK].try_into().expect("block");
        let mut s = [0.0f32; BLOCK];
        for l in 0..BLOCK {
            s[l] = w0 * c[l];
        }
        for (k, &wk) in half.iter().enumerate().skip(1) {
            let p: &[f32; BLOCK] = window[r - k..r - k + BLOCK].try_into().expect("block");
            let q: &[f32; BLOCK] = window[r + k..r + k + BLOCK].try_into().expect("block");
            for l in 0..BLOCK {
                s[l] = madd::<FMA>(wk, p[l] + q[l], s[l]);
            }
        }
        for (o, &v) in o.iter_mut().zip(&s) {
            *o = T::from_f32(v);
        }
    }
    let done = w - w % BLOCK;
    for (x, o) in (done..w).zip(blocks.into_remainder()) {
        let mut s = w0 * line[x + r];
        for (k, &wk) in half.iter().enumerate().skip(1) {
            s = madd::<FMA>(wk, line[x + r - k] + line[x + r + k], s);
        }
        *o = T::from_f32(s);
    }
}

/// Vertical pass for the `TILE` output rows `y0..y0 + TILE` into
/// `lines[i][r..r + w]`: `rows[j]` is the source row standing for
/// `y0 − r + j`, `tile[j][i]` its weight for output row `y0 + i`. Source
/// rows outside an output row's window are skipped, not multiplied by 0,
/// so a NaN or infinity there cannot leak in.
#[inline(always)]
fn vertical_tile<S: Sample, const FMA: bool>(
    src: ImageView<'_, S>,
    r: usize,
    tile: &[[f32; TILE]],
    rows: &[usize],
    lines: &mut [f32],
) {
    let w = src.width();
    let line_len = w + 2 * r;
    debug_assert!(r >= 2 && rows.len() == 2 * r + TILE && tile.len() == rows.len());
    let load = |j: usize, x0: usize| -> [f32; TILE_BLOCK] {
        let p: &[S; TILE_BLOCK] = src.row(rows[j])[x0..x0 + TILE_BLOCK].try_into().expect("block");
        std::array::from_fn(|l| p[l].to_f32())
    };
    let blocks = w / TILE_BLOCK;
    for b in 0..blocks {
        let x0 = b * TILE_BLOCK;
        let mut s = [[0.0f32; TILE_BLOCK]; TILE];
        // Ramp in: source row j reaches output rows 0..=j.
        for (j, wt) in tile.iter().enumerate().take(TILE - 1) {
            let v = load(j, x0);
            for (i, (s, &wt)) in s.iter_mut().zip(wt).enumerate() {
                if i <= j {
                    for l in 0..TILE_BLOCK {
                        s[l] = madd::<FMA>(wt, v[l], s[l]);
                    }
                }
            }
        }
        // Every output row of the tile.
        for (j, wt) in tile.iter().enumerate().take(2 * r + 1).skip(TILE - 1) {
            let v = load(j, x0);
            for (s, &wt) in s.iter_mut().zip(wt) {
                for l in 0..TILE_BLOCK {
                    s[l] = madd::<FMA>(wt, v[l], s[l]);
                }
            }
        }
        // Ramp out: source row 2r + jj reaches output rows jj..TILE.
        for jj in 1..TILE {
            let v = load(2 * r + jj, x0);
            for (i, s) in s.iter_mut().enumerate() {
                if i >= jj {
                    let wt = tile[2 * r + jj][i];
                    for l in 0..TILE_BLOCK {
                        s[l] = madd::<FMA>(wt, v[l], s[l]);
                    }
                }
            }
        }
        for (i, s) in s.iter().enumerate() {
            let start = i * line_len + r + x0;
            lines[start..start + TILE_BLOCK].copy_from_slice(s);
        }
    }
    // The last columns, one at a time, in the same order.
    for x in blocks * TILE_BLOCK..w {
        for i in 0..TILE {
            let mut s = 0.0f32;
            for j in i..=i + 2 * r {
                s = madd::<FMA>(tile[j][i], src.row(rows[j])[x].to_f32(), s);
            }
            lines[i * line_len + r + x] = s;
        }
    }
}

/// Extends `line` (`w + 2r` values, the row in `line[r..r + w]`) by the
/// border in place: `line[j]` stands for index `j − r`.
#[inline(always)]
fn extend_line(line: &mut [f32], r: usize, border: Border) {
    let w = line.len() - 2 * r;
    let fill = border.fill();
    for j in (0..r).chain(r + w..w + 2 * r) {
        line[j] = match border.index(j as isize - r as isize, w) {
            Some(i) => line[r + i],
            None => fill,
        };
    }
}

multiversion! {
    /// `TILE` output rows, from the source rows `rows` of their taps: the
    /// tiled vertical pass into `lines`, then, row by row, the border
    /// extension and the horizontal pass into rows `first..first + TILE` of
    /// the band `out`.
    fn filter_tile<S: Sample, T: Sample; const FMA: bool>(
        src: ImageView<'_, S>,
        half: &[f32],
        tile: &[[f32; TILE]],
        border: Border,
        rows: &[usize],
        lines: &mut [f32],
        out: &mut ImageMut<'_, T>,
        first: usize,
    ) {
        let r = half.len() - 1;
        let line_len = src.width() + 2 * r;
        vertical_tile::<S, FMA>(src, r, tile, rows, lines);
        for (i, line) in lines.chunks_exact_mut(line_len).take(TILE).enumerate() {
            extend_line(line, r, border);
            horizontal::<T, FMA>(line, half, out.row_mut(first + i));
        }
    }
}

multiversion! {
    /// One output row: the vertical pass into `line[r..r + w]`, the border
    /// extension of `line`, and the horizontal pass into `out`. `half[k]` is
    /// the weight of offsets ±k; `line` holds `w + 2r` values.
    fn filter_row<S: Sample, T: Sample; const FMA: bool>(
        src: ImageView<'_, S>,
        y: usize,
        half: &[f32],
        border: Border,
        line: &mut [f32],
        taps: &mut [(usize, usize)],
        out: &mut [T],
    ) {
        let (w, h) = (src.width(), src.height());
        let r = half.len() - 1;
        debug_assert_eq!(line.len(), w + 2 * r);
        debug_assert_eq!(taps.len(), r);
        let acc = &mut line[r..r + w];
        let maps_inside = !matches!(border, Border::Constant(_)) || (y >= r && y + r < h);
        if maps_inside && S::TILED && r >= 2 {
            // A row a tile could have computed: the tile's order of
            // additions, so that its bits do not depend on where it falls
            // in its band (a chunked image must equal the whole one).
            vertical_in_tile_order::<S, FMA>(src, y, half, border, acc);
        } else if maps_inside {
            let yi = y as isize;
            for (k, t) in (1..).zip(taps.iter_mut()) {
                let at = |i: isize| border.index(i, h).expect("a border that maps into the image");
                *t = (at(yi - k), at(yi + k));
            }
            vertical_blocked::<S, FMA>(src, y, half, taps, acc);
        } else {
            vertical_sweeps::<S, FMA>(src, y, half, border, acc);
        }
        extend_line(line, r, border);
        horizontal::<T, FMA>(line, half, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmpipe_plugin_api::parallel::{Serial, Threads};
    use mmpipe_plugin_api::Image;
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

    fn filter_with<S: Sample, T: Sample>(
        isa: Isa,
        src: &Image<S>,
        weights: &[f32],
        border: Border,
    ) -> Image<T> {
        let (w, h) = (src.width(), src.height());
        let stride = w + 5;
        let mut buf = vec![T::default(); stride * h];
        let mut dst = ImageMut::from_slice(&mut buf, w, h, stride);
        separable_with(isa, &Serial, src.view(), weights, border, &mut dst).unwrap();
        dst.as_view().to_image()
    }

    fn filter<S: Sample, T: Sample>(src: &Image<S>, weights: &[f32], border: Border) -> Image<T> {
        filter_with(Isa::detect(), src, weights, border)
    }

    /// A deterministic pseudo-random grey level (SplitMix64 of `i`).
    fn noise(i: usize) -> f32 {
        let mut z = (i as u64).wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) % 256) as f32
    }

    #[test]
    fn every_build_matches_brute_force_on_wide_images() {
        // Wider than the register blocks (64 and 16 columns) with ragged
        // ends, taller than a band, so every path runs: tiles, single rows
        // at band ends and at constant-border edges, block remainders.
        let img = Image::from_fn(150, 45, |x, y| noise(y * 150 + x));
        let img8 = Image::from_vec(150, 45, img.pixels().iter().map(|&v| v as u8).collect());
        for isa in Isa::available() {
            for sigma in [0.4, 0.7, 1.0, 2.5, 6.0] {
                let weights = gaussian_weights(sigma, 3.0);
                for border in [
                    Border::Reflect101,
                    Border::Reflect,
                    Border::Replicate,
                    Border::Constant(77.0),
                ] {
                    let expect = reference(&img, &weights, border);
                    let out: Image<f32> = filter_with(isa, &img, &weights, border);
                    for (i, (&a, &e)) in out.pixels().iter().zip(&expect).enumerate() {
                        assert!(
                            (f64::from(a) - e).abs() <= 1e-3,
                            "{isa:?} σ={sigma} {border:?} #{i}: {a} vs {e}"
                        );
                    }
                    let out: Image<u8> = filter_with(isa, &img8, &weights, border);
                    for (i, (&a, &e)) in out.pixels().iter().zip(&expect).enumerate() {
                        let d = (f64::from(a) - e.round()).abs();
                        assert!(d <= 1.0, "{isa:?} σ={sigma} {border:?} #{i}: {a} vs {e}");
                    }
                }
            }
        }
    }

    /// Issue 17 (dask chunks): an output pixel's bits depend only on the
    /// input pixels it reads, not on where its row falls in a band or tile,
    /// so filtering a crop with a halo of r rows and columns gives the
    /// whole image's bits inside.
    #[test]
    fn issue_17_a_crop_with_its_halo_gives_the_whole_images_bits() {
        let (w, h) = (61, 83);
        let img = Image::from_fn(w, h, |x, y| noise(y * w + x) * 3.0);
        let weights = gaussian_weights(2.0, 3.0);
        let r = weights.len() / 2;
        let mut whole = Image::<f32>::new(w, h);
        separable(
            &Serial,
            img.view(),
            &weights,
            Border::Reflect101,
            &mut whole.view_mut(),
        )
        .unwrap();
        for (y0, y1) in [(0usize, 29usize), (17, 52), (40, 83), (5, 14)] {
            let (top, bottom) = (y0.saturating_sub(r), (y1 + r).min(h));
            let crop = Image::from_fn(w, bottom - top, |x, y| img.pixels()[(top + y) * w + x]);
            let mut out = Image::<f32>::new(w, bottom - top);
            separable(
                &Serial,
                crop.view(),
                &weights,
                Border::Reflect101,
                &mut out.view_mut(),
            )
            .unwrap();
            for y in y0..y1 {
                // Rows whose window reaches a cut edge are not the whole's.
                if (y < top + r && top > 0) || (y + r >= bottom && bottom < h) {
                    continue;
                }
                for x in 0..w {
                    assert_eq!(
                        out.pixels()[(y - top) * w + x].to_bits(),
                        whole.pixels()[y * w + x].to_bits(),
                        "row {y} column {x} of the crop {y0}..{y1}"
                    );
                }
            }
        }
    }

    #[test]
    fn every_driver_gives_the_same_bits() {
        // Several bands, tiles and single rows at their ends.
        let img = Image::from_fn(70, 75, |x, y| noise(y * 70 + x));
        let weights = gaussian_weights(2.0, 3.0);
        for border in [Border::Reflect101, Border::Constant(9.0)] {
            let bits = |par: &dyn Parallel| {
                let mut out = Image::<f32>::new(70, 75);
                separable(par, img.view(), &weights, border, &mut out.view_mut()).unwrap();
                out.pixels().iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            };
            assert_eq!(bits(&Serial), bits(&Threads::new(3)), "{border:?}");
        }
    }

    #[test]
    fn non_finite_values_stay_inside_their_support() {
        // A NaN and an infinity each spoil exactly the outputs whose kernel
        // window covers them: tiles skip source rows outside a row's window
        // rather than multiplying them by 0.
        let (w, h) = (70, 40);
        let mut img = Image::from_fn(w, h, |x, y| noise(y * w + x));
        img.pixels_mut()[20 * w + 30] = f32::NAN;
        img.pixels_mut()[9 * w + 65] = f32::INFINITY;
        let weights = gaussian_weights(1.0, 3.0);
        let r = 3;
        for isa in Isa::available() {
            let out: Image<f32> = filter_with(isa, &img, &weights, Border::Reflect101);
            for y in 0..h {
                for x in 0..w {
                    let near = |cx: usize, cy: usize| x.abs_diff(cx) <= r && y.abs_diff(cy) <= r;
                    let v = out.get(x, y);
                    if near(30, 20) {
                        assert!(v.is_nan(), "{isa:?} ({x}, {y}) = {v}");
                    } else if !(near(65, 9) || x + r >= w && y.abs_diff(9) <= r) {
                        assert!(v.is_finite(), "{isa:?} ({x}, {y}) = {v}");
                    }
                }
            }
        }
    }

    #[test]
    fn integer_conversion_matches_as() {
        let check = |v: f32| {
            assert_eq!(u8::from_f32(v), v.round() as u8, "{v:e} ({:#x})", v.to_bits());
            assert_eq!(u16::from_f32(v), v.round() as u16, "{v:e} ({:#x})", v.to_bits());
        };
        // Every float within 64 ulps of each integer and each tie k + ½
        // where u8 or u16 rounding changes (and of 0, ½, the limits).
        let near = |x: f32| {
            let bits = x.to_bits() as i64;
            (-64..=64).filter_map(move |d| u32::try_from(bits + d).ok().map(f32::from_bits))
        };
        let u8_points = (0..=257).flat_map(|k| [k as f32, k as f32 + 0.5]);
        let u16_points = (65530..=65537).flat_map(|k| [k as f32, k as f32 + 0.5]);
        for x in u8_points.chain(u16_points) {
            near(x).chain(near(-x)).for_each(check);
        }
        // A sample of every bit pattern: finite, infinite, NaN, subnormal.
        (0..=u32::MAX).step_by(4099).map(f32::from_bits).for_each(check);
        for v in [
            f32::NAN,
            -f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            0.499_999_97,
            1e30,
            -1e30,
        ] {
            check(v);
        }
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
            let expect = reference(&img, &weights, border);
            for isa in Isa::available() {
                let out: Image<f32> = filter_with(isa, &img, &weights, border);
                for (i, (&a, &e)) in out.pixels().iter().zip(&expect).enumerate() {
                    prop_assert!((f64::from(a) - e).abs() <= 1e-3, "{:?} pixel {}: {} vs {}", isa, i, a, e);
                }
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
            let base: Image<u8> = filter_with(Isa::Baseline, &img8, &weights, border);
            for (&a, &e) in base.pixels().iter().zip(&expect) {
                prop_assert!((f64::from(a) - e.round().clamp(0.0, 255.0)).abs() <= 1.0, "baseline {} vs {}", a, e);
            }
        }
    }
}
