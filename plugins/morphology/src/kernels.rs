//! Flat grey-level morphology kernels: erosion, dilation, and what is built
//! from them (opening, closing, top-hats, the morphological gradient and
//! Laplacian of the paper's Eq. 4 and 5).
//!
//! Kept apart from the operator glue in `lib.rs` so that schemas and
//! parameter handling never change when a kernel does; the tests compare
//! every path with a brute-force reference written straight from the
//! definitions.
//!
//! With `X` the image, `B` the set of SE offsets `b = (dx, dy)` and `p` a
//! pixel:
//!
//! * erosion (the grey-level form of the paper's Eq. 1,
//!   `ε_B(X) = { y : ∀ b ∈ B, y + b ∈ X }`):
//!   `ε_B(X)(p) = min_{b ∈ B} X(p + b)`;
//! * dilation (Eq. 2, `δ_B(X) = { x + b : x ∈ X, b ∈ B }`):
//!   `δ_B(X)(p) = max_{b ∈ B} X(p − b)`, a window maximum over the
//!   *reflected* SE `B̌ = { −b }`.
//!
//! For a symmetric SE (every named shape) both are plain window minima and
//! maxima over `p + b`. Pixels outside the image are ignored: erosion treats
//! them as +∞, dilation as −∞. A pixel whose window holds no image pixel at
//! all (only possible with a matrix SE that does not cover its origin) gets
//! the identity: the largest value for erosion (`255`, `65535`, `+∞`), the
//! smallest for dilation.
//!
//! # Strategy
//!
//! Output rows are cut into bands of consecutive rows (fixed by the image
//! height and the SE, never by the thread count); a [`Parallel`] driver runs
//! the bands ([`for_each_band`]), in parallel on the host's pool or in a plain
//! loop. Within a band, rows are produced top to bottom by a small state
//! machine, so a sliding window over rows costs O(1) per row. Band state (row
//! buffers) is pooled and reused across the bands of a call.
//!
//! * Rectangles (`square:n`, `rect:WxH`, all-ones matrices) are separable and
//!   fused: for every output row the vertical extremum goes into a row buffer
//!   (in L1), and the horizontal extremum of that buffer goes straight into
//!   the output row, so the image is read once and written once.
//!   - Vertical, height 3: the extremum of the 3 source rows, combined as
//!     whole row slices (chunked loops that compile to `pminub` / `pmaxub` /
//!     `minps` ...).
//!   - Vertical, taller: van Herk / Gil-Werman, vectorized across columns:
//!     the band is cut into blocks of `k` rows; each block's suffix extrema
//!     are computed bottom-up into a `k`-row buffer, the next block's prefix
//!     extremum is a running row, and every output row is one combine of the
//!     two: three row combines per row whatever `k`.
//!   - Horizontal, width 3 or 5: one 3- or 5-tap combine of the padded row
//!     buffer.
//!   - Horizontal, wider: quadrupling (windows of 4, 16, 64, ... pixels, each
//!     pass a 4-tap combine of the previous level, then one 2- to 4-tap
//!     combine of overlapping windows), `⌈log4 k⌉` whole-row vectorized
//!     passes over L1-resident buffers: 2 passes for k = 15, 3 for k = 31.
//!     A scalar van Herk row pass needs only 3 combines per pixel, but they
//!     form a serial dependency chain along the row; these passes are
//!     vectorized across it.
//!   - Horizontal, `u8`, widths 5 to 63 with AVX2: windows of 2, 4, 8 …
//!     pixels built by doubling in registers from one load per 16 bytes,
//!     the shifted copies coming from `vpalignr` (`kernels/byte_windows.rs`);
//!     the slice passes load each byte 4 times per pass, half the loads
//!     straddling a cache line, and are bound by loads. While a row is
//!     written, the lines of the next output row are prefetched, so its
//!     stores do not wait on memory.
//! * Every other SE (crosses, disks, matrices) is a list of horizontal runs
//!   per SE row. Each source row gets a doubling table (the extremum of every
//!   window of 1, 2, 4, ... pixels, built once per source row and cached in
//!   a ring while the rows that need it are produced), so each run of any
//!   length costs one vectorized combine of two table rows.
//! * The gradient and Laplacian from an image compute erosion and dilation
//!   rows side by side in one pass (two state machines over the same band)
//!   and write only the f32 result; [`gradient_laplacian`] writes both.
//!
//! * Outputs of 32 MiB and more (a 4096² f32 image) are written with
//!   non-temporal stores: each row is produced in an L1 buffer and streamed
//!   to memory, skipping the read-for-ownership of output lines that would
//!   not stay in the cache anyway. Smaller outputs are stored normally.
//!
//! The whole-row loops (`kernels/simd.rs`) are written once as safe slice
//! loops and compiled twice, for the baseline target (SSE2 on x86-64) and
//! with AVX2 enabled; the band code picks one at run time
//! (`is_x86_feature_detected!`). Each loop is a function of its own, so the
//! compiler sees its slices do not alias and vectorizes it cleanly (inlined
//! into one large AVX2 band function, the loops would reload pointers from
//! the stack inside them). The only `unsafe` code:
//! calling the AVX2 builds (allowed only through a value that CPU detection
//! returns), the streaming store loop, `sfence`, and the loads and stores
//! of the byte-row register kernels.
//!
//! Min and max are exact, so results never depend on how rows are spread
//! over threads or on the instruction set. For `f32`, NaN pixels are ignored
//! like pixels outside the image: a window holding only NaN gets the
//! identity (+∞ for erosion, −∞ for dilation). Every band is first computed
//! with a plain compare-and-select (one `minps`), checking each source row
//! for NaN right after the band has read it (from cache, so the check costs
//! no pass over memory; [`NanWatch`]); a band that read a NaN is computed
//! again with [`f32::min`] / [`f32::max`], which skip NaN, and all-NaN
//! windows are mapped to the identity.
//! `-0.0` and `+0.0` compare equal; which of them a window of both yields is
//! unspecified, but fixed for a given image and SE (never dependent on
//! threads).
//!
//! # Layout
//!
//! The pieces that never run per output row have modules of their own:
//! `pixel.rs` (the pixel formats and the extremum: [`MorphPixel`],
//! [`Extremum`], [`Min`], [`Max`], [`NoNan`]), `isa.rs` (the instruction-set
//! choice), `plan.rs` (the SE as the kernels see it), `tuning.rs` (how a
//! call is run, and the band heights), and `simd.rs` / `byte_windows.rs`
//! (the whole-row loops and the AVX2 byte kernels, all of the `unsafe`
//! code). `tests.rs` checks every path against a brute-force reference.
//!
//! This file keeps the per-row pipeline, in sections: the output row sink
//! and the band state pool, the vertical and horizontal passes of
//! rectangles, the doubling tables of other SEs, the per-band row producer,
//! the NaN watch, and, after the public erosion, dilation and top-hats, the
//! fused gradient/Laplacian. They stay in one module on purpose: each
//! module is compiled as a codegen unit of its own and the compiler inlines
//! only within one, so spreading these over modules would turn the calls
//! made for every output row into out-of-line calls (and calls into
//! functions the caller knows less about), which costs time on the
//! cheapest kernels.

use mmpipe_plugin_api::parallel::{for_each_band, for_each_band2, Parallel};
use mmpipe_plugin_api::{AnyImage, Image, ImageMut, ImageView, OpError, Pixel, StructuringElement};
use std::marker::PhantomData;
use std::sync::Mutex;

#[cfg(target_arch = "x86_64")]
mod byte_windows;
mod isa;
mod pixel;
mod plan;
mod simd;
mod tuning;

pub use pixel::{Extremum, Max, Min, MorphPixel, NoNan};

use isa::{on_isa, Isa};
use plan::{Plan, SeRow};
use simd::{stream_fence, stream_row, Base, RowOps, BYTE_WINDOW_SLACK};
use tuning::{default_band_rows, Tuning, MAP_BAND_ROWS};

/// Where a band's output rows go: straight into the image, or through an
/// L1-resident row that is then streamed to the image.
struct RowSink<T> {
    stream: bool,
    row: Vec<T>,
}

impl<T: MorphPixel> RowSink<T> {
    fn new(stream: bool, w: usize) -> Self {
        RowSink {
            stream,
            row: if stream { vec![T::default(); w] } else { Vec::new() },
        }
    }

    /// Calls `fill(row)` for row `i` of `band` and puts the row in place; a
    /// streaming sink needs [`stream_fence`] after the band's last row.
    fn put(&mut self, band: &mut ImageMut<'_, T>, i: usize, fill: impl FnOnce(&mut [T])) {
        if self.stream {
            fill(&mut self.row);
            stream_row(&self.row, band.row_mut(i));
        } else {
            fill(band.row_mut(i));
        }
    }

    /// Makes the streamed rows visible ([`stream_fence`]); a no-op for a
    /// plain sink.
    fn finish(&self) {
        if self.stream {
            stream_fence();
        }
    }

    /// Calls `fill(i, row)` for every row `i` of `band`, putting each row in
    /// place.
    fn rows(&mut self, band: &mut ImageMut<'_, T>, mut fill: impl FnMut(usize, &mut [T])) {
        for i in 0..band.height() {
            self.put(band, i, |row| fill(i, row));
        }
        self.finish();
    }
}

// ---------------------------------------------------------------------------
// Pooled band state
// ---------------------------------------------------------------------------

/// Band state reused across the bands of one call, so that row buffers
/// (a van Herk block is `k` rows) are allocated once per worker, not once
/// per band.
struct Pool<S>(Mutex<Vec<S>>);

impl<S> Pool<S> {
    fn new() -> Self {
        Pool(Mutex::new(Vec::new()))
    }

    /// Runs `f` on a pooled state, or a new one from `make`.
    fn with<R>(&self, make: impl FnOnce() -> S, f: impl FnOnce(&mut S) -> R) -> R {
        let taken = self.0.lock().unwrap_or_else(|e| e.into_inner()).pop();
        let mut state = taken.unwrap_or_else(make);
        let r = f(&mut state);
        self.0.lock().unwrap_or_else(|e| e.into_inner()).push(state);
        r
    }
}

// ---------------------------------------------------------------------------
// Separable rectangles: vertical and horizontal passes
// ---------------------------------------------------------------------------

/// Vertical windows up to this half-height combine their rows directly;
/// taller ones use van Herk (already for 5 rows, its three row combines per
/// output row beat combining the 5 rows directly).
const DIRECT_MAX_RY: usize = 1;

/// Horizontal windows up to this half-width are direct taps; wider ones use
/// the byte kernels or quadrupling.
const DIRECT_MAX_RX: usize = 2;

/// `out = O over src rows lo..=hi` (all inside the image, at most 3).
fn fold_rows<S: RowOps, T: MorphPixel, O: Extremum>(
    ops: S,
    src: ImageView<'_, T>,
    lo: usize,
    hi: usize,
    out: &mut [T],
) {
    match hi - lo {
        0 => out.copy_from_slice(src.row(lo)),
        1 => ops.combine2::<T, O>(out, src.row(lo), src.row(hi)),
        _ => {
            ops.combine3::<T, O>(out, src.row(lo), src.row(lo + 1), src.row(lo + 2));
            for y in lo + 3..=hi {
                ops.combine_assign::<T, O>(out, src.row(y));
            }
        }
    }
}

/// The vertical pass of a rectangle, for the rows of one band in order.
enum Vertical<T> {
    /// Combine the `2 ry + 1 ≤ 3` rows directly.
    Direct { ry: usize },
    /// van Herk / Gil-Werman over blocks of `k = 2 ry + 1` rows aligned at
    /// `y0 − ry` (`y0` the band's first row): `suffix` holds the current
    /// block's suffix extrema (`k` rows), `prefix` the running extremum of
    /// the next block.
    VanHerk {
        ry: usize,
        y0: usize,
        suffix: Vec<T>,
        prefix: Vec<T>,
    },
}

impl<T: MorphPixel> Vertical<T> {
    fn new(w: usize, ry: usize) -> Self {
        if ry <= DIRECT_MAX_RY {
            Vertical::Direct { ry }
        } else {
            let k = 2 * ry + 1;
            Vertical::VanHerk {
                ry,
                y0: 0,
                suffix: vec![T::default(); k * w],
                prefix: vec![T::default(); w],
            }
        }
    }

    /// Starts a band at row `y0`.
    fn restart(&mut self, band_y0: usize) {
        if let Vertical::VanHerk { y0, .. } = self {
            *y0 = band_y0;
        }
    }

    /// `out = O over src rows y − ry ..= y + ry` (rows outside ignored).
    /// With van Herk, `y` must run through the band's rows in order.
    fn row<S: RowOps, O: Extremum>(&mut self, ops: S, src: ImageView<'_, T>, y: usize, out: &mut [T]) {
        match self {
            Vertical::Direct { ry } => {
                let lo = y.saturating_sub(*ry);
                let hi = (y + *ry).min(src.height() - 1);
                fold_rows::<S, T, O>(ops, src, lo, hi, out);
            }
            Vertical::VanHerk {
                ry,
                y0,
                suffix,
                prefix,
            } => van_herk_rows::<S, T, O>(ops, src, *ry, *y0, y, suffix, prefix, out),
        }
    }
}

/// One output row of the vertical van Herk pass (see [`Vertical::VanHerk`]).
///
/// Output row `y` at `rel = y − y0 = m·k + j` has the window
/// `[b + j, b + j + k − 1]` where `b = y0 − ry + m·k` is the start of block
/// `m`: the suffix of block `m` from offset `j`, and (for `j > 0`) the first
/// `j` rows of block `m + 1`.
#[allow(clippy::too_many_arguments)]
fn van_herk_rows<S: RowOps, T: MorphPixel, O: Extremum>(
    ops: S,
    src: ImageView<'_, T>,
    ry: usize,
    y0: usize,
    y: usize,
    suffix: &mut [T],
    prefix: &mut [T],
    out: &mut [T],
) {
    let w = src.width();
    let h = src.height() as isize;
    let k = 2 * ry + 1;
    let rel = y - y0;
    let (m, j) = (rel / k, rel % k);
    let block = y0 as isize - ry as isize + (m * k) as isize;
    let row_at = |i: isize| (0..h).contains(&i).then(|| src.row(i as usize));
    if j == 0 {
        // Suffix extrema of block m, bottom up.
        let last = &mut suffix[(k - 1) * w..k * w];
        match row_at(block + k as isize - 1) {
            Some(r) => last.copy_from_slice(r),
            None => last.fill(O::identity()),
        }
        for i in (0..k - 1).rev() {
            let (lo, hi) = suffix.split_at_mut((i + 1) * w);
            let (cur, next) = (&mut lo[i * w..], &hi[..w]);
            match row_at(block + i as isize) {
                Some(r) => ops.combine2::<T, O>(cur, r, next),
                None => cur.copy_from_slice(next),
            }
        }
        out.copy_from_slice(&suffix[..w]);
    } else {
        let suffix = &suffix[j * w..(j + 1) * w];
        match (j, row_at(block + (k + j - 1) as isize)) {
            (1, Some(r)) => {
                prefix.copy_from_slice(r);
                ops.combine2::<T, O>(out, suffix, prefix);
            }
            (1, None) => {
                prefix.fill(O::identity());
                out.copy_from_slice(suffix);
            }
            // The prefix grows by one row and meets the suffix, in one loop.
            (_, Some(r)) => ops.prefix_step::<T, O>(prefix, r, suffix, out),
            (_, None) => ops.combine2::<T, O>(out, suffix, prefix),
        }
    }
}

/// The horizontal pass of a rectangle of half-width `rx ≥ 1`: the vertical
/// pass writes into the middle of `padded` (`rx` identity values on each
/// side, so borders need no special case), then [`Horizontal::apply`]
/// writes the windowed extremum.
struct Horizontal<T> {
    rx: usize,
    w: usize,
    padded: Vec<T>,
    a: Vec<T>,
    b: Vec<T>,
}

impl<T: MorphPixel> Horizontal<T> {
    fn new<O: Extremum>(w: usize, rx: usize) -> Self {
        let len = w + 2 * rx;
        let scratch = if rx > DIRECT_MAX_RX { len } else { 0 };
        Horizontal {
            rx,
            w,
            // Slack past the end for the byte kernels' read-ahead
            // ([`RowOps::byte_window`]); its values never reach an output.
            padded: vec![O::identity(); len + BYTE_WINDOW_SLACK],
            a: vec![O::identity(); scratch],
            b: vec![O::identity(); scratch],
        }
    }

    /// Where the row to window goes.
    fn middle(&mut self) -> &mut [T] {
        &mut self.padded[self.rx..self.rx + self.w]
    }

    /// `dst[x] = O over middle[x − rx ..= x + rx]`. `ahead` (null, or
    /// where the next output row starts) is a prefetch hint.
    fn apply<S: RowOps, O: Extremum>(&mut self, ops: S, dst: &mut [T], ahead: *const u8) {
        let (w, rx) = (self.w, self.rx);
        if rx >= 2 {
            if let (Some(p), Some(d)) = (T::bytes(&self.padded), T::bytes_mut(dst)) {
                if ops.byte_window::<O>(p, 2 * rx + 1, d, ahead) {
                    return;
                }
            }
        }
        let p = &self.padded;
        match rx {
            1 => return ops.combine3::<T, O>(dst, &p[..w], &p[1..w + 1], &p[2..w + 2]),
            2 => {
                let taps = (&p[..w], &p[1..w + 1], &p[2..w + 2], &p[3..w + 3], &p[4..w + 4]);
                return ops.combine5::<T, O>(dst, taps.0, taps.1, taps.2, taps.3, taps.4);
            }
            _ => {}
        }
        // Quadrupling: after the pass for span s, cur[i] = O over
        // padded[i .. i + s] for i < valid; each pass combines 4 windows of
        // s into one of 4s (4 loads, 1 store: these passes are bound by
        // loads and stores, so fewer, wider passes beat doubling).
        let k = 2 * rx + 1;
        let len = w + 2 * rx;
        let mut s = 1;
        let mut valid = len;
        let mut in_a: Option<bool> = None;
        while k.div_ceil(s) > 4 {
            let n = valid - 3 * s;
            let (from, to): (&[T], &mut [T]) = match in_a {
                None => (p, &mut self.a),
                Some(true) => (&self.a, &mut self.b),
                Some(false) => (&self.b, &mut self.a),
            };
            let taps = (
                &from[..n],
                &from[s..s + n],
                &from[2 * s..2 * s + n],
                &from[3 * s..3 * s + n],
            );
            ops.combine4::<T, O>(&mut to[..n], taps.0, taps.1, taps.2, taps.3);
            in_a = Some(!in_a.unwrap_or(false));
            valid = n;
            s *= 4;
        }
        // Two to four windows of s, the last ending at k, cover the k-window.
        let cur: &[T] = match in_a {
            None => p,
            Some(true) => &self.a,
            Some(false) => &self.b,
        };
        let last = k - s;
        let tap = |i: usize| &cur[i..i + w];
        match k.div_ceil(s) {
            2 => ops.combine2::<T, O>(dst, tap(0), tap(last)),
            3 => ops.combine3::<T, O>(dst, tap(0), tap(s), tap(last)),
            _ => ops.combine4::<T, O>(dst, tap(0), tap(s), tap(2 * s), tap(last)),
        }
    }
}

// ---------------------------------------------------------------------------
// Any SE: runs over doubling tables
// ---------------------------------------------------------------------------

/// Doubling tables of source rows, for SEs given as runs.
///
/// The table of a source row is `levels` rows of `w + 2·pad` values: level
/// `j` holds, at index `i`, the extremum of the padded row (`pad` identity
/// values on each side) over `i .. i + 2^j`. A run `a..=b` of length
/// `L`, with `2^m ≤ L < 2^(m+1)`, is then `O(level_m[x + pad + a],
/// level_m[x + pad + b + 1 − 2^m])` for every `x`. Tables are cached in a
/// ring with one slot per SE row offset, so each source row's table is
/// built once while the rows that need it are produced.
struct Tables<T> {
    w: usize,
    pad: usize,
    levels: usize,
    dy_min: isize,
    /// Per slot: the source row it holds, and its table.
    slots: Vec<(Option<usize>, Vec<T>)>,
}

impl<T: MorphPixel> Tables<T> {
    fn new(w: usize, rows: &[SeRow]) -> Self {
        let runs = || rows.iter().flat_map(|r| r.runs.iter());
        let pad = runs()
            .map(|&(a, b)| a.unsigned_abs().max(b.unsigned_abs()))
            .max()
            .unwrap_or(0);
        let longest = runs().map(|&(a, b)| (b - a + 1) as usize).max().unwrap_or(1);
        let levels = longest.ilog2() as usize + 1;
        let dy_min = rows.iter().map(|r| r.dy).min().unwrap_or(0);
        let dy_max = rows.iter().map(|r| r.dy).max().unwrap_or(0);
        let n_slots = (dy_max - dy_min + 1) as usize;
        Tables {
            w,
            pad,
            levels,
            dy_min,
            slots: (0..n_slots).map(|_| (None, Vec::new())).collect(),
        }
    }

    /// The table of source row `sy`, built if the ring does not hold it.
    fn table<S: RowOps, O: Extremum>(&mut self, ops: S, src: ImageView<'_, T>, sy: usize) -> &[T] {
        let (w, pad, levels) = (self.w, self.pad, self.levels);
        let len = w + 2 * pad;
        // Rows y + dy_min ..= y + dy_max map to distinct slots.
        let slot = (sy as isize - self.dy_min).rem_euclid(self.slots.len() as isize) as usize;
        let (tag, table) = &mut self.slots[slot];
        if *tag != Some(sy) {
            if table.is_empty() {
                *table = vec![O::identity(); levels * len];
            }
            table[pad..pad + w].copy_from_slice(src.row(sy));
            let mut valid = len;
            for j in 1..levels {
                let s = 1 << (j - 1);
                let (prev, cur) = table[(j - 1) * len..(j + 1) * len].split_at_mut(len);
                valid -= s;
                ops.combine2::<T, O>(&mut cur[..valid], &prev[..valid], &prev[s..s + valid]);
            }
            *tag = Some(sy);
        }
        table
    }

    /// `out = O over the runs of `rows` at output row `y`.
    fn row<S: RowOps, O: Extremum>(
        &mut self,
        ops: S,
        src: ImageView<'_, T>,
        rows: &[SeRow],
        y: usize,
        out: &mut [T],
    ) {
        let (w, pad) = (self.w, self.pad);
        let len = w + 2 * pad;
        out.fill(O::identity());
        for row in rows {
            let Some(sy) = y.checked_add_signed(row.dy).filter(|&sy| sy < src.height()) else {
                continue;
            };
            let table = self.table::<S, O>(ops, src, sy);
            for &(a, b) in &row.runs {
                let run = (b - a + 1) as usize;
                let m = run.ilog2() as usize;
                let span = 1usize << m;
                let level = &table[m * len..(m + 1) * len];
                let left = (pad as isize + a) as usize;
                if span == run {
                    ops.combine_assign::<T, O>(out, &level[left..left + w]);
                } else {
                    let right = left + run - span;
                    ops.combine2_assign::<T, O>(out, &level[left..left + w], &level[right..right + w]);
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------
// Per-band row producers
// ---------------------------------------------------------------------------

/// Produces the rows `O over b in the plan of src(p + b)` of one band, top
/// to bottom.
struct Rows<'a, T, O> {
    src: ImageView<'a, T>,
    kind: RowsKind<'a, T>,
    _op: PhantomData<O>,
}

enum RowsKind<'a, T> {
    /// Vertical only (`rx = 0`): straight into the output row.
    Column { vertical: Vertical<T> },
    /// Vertical into the padded buffer, then horizontal into the output.
    Rect {
        vertical: Vertical<T>,
        horizontal: Horizontal<T>,
    },
    /// Any other SE, run by run.
    Runs { rows: &'a [SeRow], tables: Tables<T> },
}

impl<'a, T: MorphPixel, O: Extremum> Rows<'a, T, O> {
    /// Rows of `plan` (clamped to the image) over `src`; call
    /// [`Rows::restart`] before each band.
    fn new(src: ImageView<'a, T>, plan: &'a Plan) -> Self {
        let w = src.width();
        let kind = match plan {
            Plan::Rect { rx: 0, ry } => RowsKind::Column {
                vertical: Vertical::new(w, *ry),
            },
            Plan::Rect { rx, ry } => RowsKind::Rect {
                vertical: Vertical::new(w, *ry),
                horizontal: Horizontal::new::<O>(w, *rx),
            },
            Plan::Rows(rows) => RowsKind::Runs {
                rows,
                tables: Tables::new(w, rows),
            },
        };
        Rows {
            src,
            kind,
            _op: PhantomData,
        }
    }

    /// Starts a band at row `y0`. (Cached run tables stay valid: they
    /// depend only on the source row.)
    fn restart(&mut self, y0: usize) {
        match &mut self.kind {
            RowsKind::Column { vertical } | RowsKind::Rect { vertical, .. } => vertical.restart(y0),
            RowsKind::Runs { .. } => {}
        }
    }

    /// Writes output row `y` (called for the band's rows in order);
    /// `ahead` (null, or where the next output row starts) is a prefetch
    /// hint.
    fn row<S: RowOps>(&mut self, ops: S, y: usize, out: &mut [T], ahead: *const u8) {
        let src = self.src;
        match &mut self.kind {
            RowsKind::Column { vertical } => vertical.row::<S, O>(ops, src, y, out),
            RowsKind::Rect { vertical, horizontal } => {
                vertical.row::<S, O>(ops, src, y, horizontal.middle());
                horizontal.apply::<S, O>(ops, out, ahead);
            }
            RowsKind::Runs { rows, tables } => tables.row::<S, O>(ops, src, rows, y, out),
        }
    }

    /// Writes the rows of the band starting at `y0` and returns `true`.
    /// With `watch` (plain combines), every source row the band reads is
    /// checked for NaN after the output row that read it, and at the first
    /// NaN the band stops and returns `false`: its rows must be written
    /// again with the NaN-skipping combines. Without it (NaN-skipping
    /// combines), windows that held only NaN get the identity.
    fn band<S: RowOps>(
        &mut self,
        ops: S,
        y0: usize,
        band: &mut ImageMut<'_, T>,
        sink: &mut RowSink<T>,
        watch: Option<NanWatch>,
    ) -> bool {
        self.restart(y0);
        let (src, has_nan) = (self.src, watch.is_none() && T::HAS_NAN);
        let n = band.height();
        let clean = NanWatch::rows(watch, ops, src, y0, n, |i| {
            // The next row of the band, to prefetch while this one is
            // written (not for streamed rows: their stores skip the cache).
            let ahead = match i + 1 < n && !sink.stream {
                true => band.row(i + 1).as_ptr() as *const u8,
                false => std::ptr::null(),
            };
            sink.put(band, i, |out| {
                self.row(ops, y0 + i, out, ahead);
                if has_nan {
                    ops.nan_to_identity::<T, O>(out);
                }
            });
        });
        sink.finish();
        clean
    }
}

/// Checks the source rows a band has read for NaN, so that a NaN-free band
/// (nearly all of them) is computed once, with plain compare-and-select
/// combines ([`NoNan`]), in a single pass over memory. The band runs its
/// rows through [`NanWatch::rows`], which checks after each output row the
/// source rows it read: they are still in cache, so the check costs no
/// memory traffic. At the first NaN the band stops, and it is computed
/// again with NaN-skipping combines (the rows written so far are
/// overwritten; the plain combines only ever give wrong values on NaN,
/// never fail). The check follows the reads rather than preceding them:
/// checking the band's rows before computing it would be a pass over memory
/// of its own, and checking each row just before its first use would make
/// the check, not the kernel, wait for memory.
///
/// An output row `y` reads source rows from `y0 − up` (the band's first
/// row `y0` minus the plan's reach above) up to `y + down` (its reach
/// below), and no more: every row producer reads a row no earlier than the
/// output row whose window first holds it.
struct NanWatch {
    /// The first source row not checked yet.
    next: usize,
    down: usize,
}

impl NanWatch {
    /// A watch for the band starting at output row `y0` of a plan reaching
    /// `up` rows above and `down` below.
    fn new(y0: usize, up: usize, down: usize) -> Self {
        NanWatch {
            next: y0.saturating_sub(up),
            down,
        }
    }

    /// Calls `row(i)` for the rows `i` in `0..n` of the band starting at
    /// output row `y0`, in order, checking after each row the source rows it
    /// read ([`NanWatch::clean_through`]); at the first NaN it stops and
    /// returns `false`.
    fn rows<S: RowOps, T: MorphPixel>(
        mut watch: Option<NanWatch>,
        ops: S,
        src: ImageView<'_, T>,
        y0: usize,
        n: usize,
        mut row: impl FnMut(usize),
    ) -> bool {
        (0..n).all(|i| {
            row(i);
            NanWatch::clean_through(&mut watch, ops, src, y0 + i)
        })
    }

    /// Checks the source rows that output row `y` read and no earlier row
    /// of the band did; `false` when one of them holds NaN (never for
    /// integers, nor without a watch).
    fn clean_through<S: RowOps, T: MorphPixel>(
        watch: &mut Option<NanWatch>,
        ops: S,
        src: ImageView<'_, T>,
        y: usize,
    ) -> bool {
        let Some(watch) = watch.as_mut().filter(|_| T::HAS_NAN) else {
            return true;
        };
        let end = (y + watch.down + 1).min(src.height());
        while watch.next < end {
            if ops.any_nan(src.row(watch.next)) {
                return false;
            }
            watch.next += 1;
        }
        true
    }
}

// ---------------------------------------------------------------------------
// Public kernels
// ---------------------------------------------------------------------------

fn check_same_size<A: Pixel, B: Pixel>(src: &ImageView<'_, A>, dst: &ImageMut<'_, B>) {
    assert_eq!(
        (src.width(), src.height()),
        (dst.width(), dst.height()),
        "source and destination sizes differ"
    );
}

/// `dst(p) = O over b in the plan of src(p + b)`.
fn window<T: MorphPixel, O: Extremum, P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, T>,
    plan: &Plan,
    dst: &mut ImageMut<'_, T>,
    tuning: Tuning,
) -> Result<(), OpError> {
    check_same_size(&src, dst);
    let (w, h) = (src.width(), src.height());
    if w == 0 || h == 0 {
        return Ok(());
    }
    let plan = plan.clamped(w, h);
    let band_rows = tuning
        .band_rows
        .unwrap_or_else(|| default_band_rows(plan.rows_spanned()));
    let stream = tuning.streams::<T>(w, h);
    let (up, down) = plan.reach();
    let pool = Pool::new();
    for_each_band(par, dst, band_rows, |y0, band| {
        pool.with(
            || (None, None, RowSink::new(stream, w)),
            |(with_nan, plain, sink)| {
                on_isa!(tuning.isa, ops => {
                    let done = tuning.plain && {
                        let rows = plain.get_or_insert_with(|| Rows::<T, NoNan<O>>::new(src, &plan));
                        rows.band(ops, y0, band, sink, Some(NanWatch::new(y0, up, down)))
                    };
                    if !done {
                        let rows = with_nan.get_or_insert_with(|| Rows::<T, O>::new(src, &plan));
                        rows.band(ops, y0, band, sink, None);
                    }
                })
            },
        )
    })
}

/// Erosion `ε_B(X)(p) = min_{b ∈ B} X(p + b)` of `src` into `dst` (same
/// size), outside pixels ignored.
pub fn erode<T: MorphPixel, P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, T>,
    se: &StructuringElement,
    dst: &mut ImageMut<'_, T>,
) -> Result<(), OpError> {
    window::<T, Min, P>(par, src, &Plan::new(se), dst, Tuning::default())
}

/// Dilation `δ_B(X)(p) = max_{b ∈ B} X(p − b)` of `src` into `dst` (same
/// size), outside pixels ignored: a window maximum over the reflected SE.
pub fn dilate<T: MorphPixel, P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, T>,
    se: &StructuringElement,
    dst: &mut ImageMut<'_, T>,
) -> Result<(), OpError> {
    window::<T, Max, P>(par, src, &Plan::new(&se.reflected()), dst, Tuning::default())
}

/// Opening `γ_B(X) = δ_B(ε_B(X))`: the largest image below `X` made of
/// translates of `B` (bright details smaller than `B` vanish).
pub fn opening<T: MorphPixel, P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, T>,
    se: &StructuringElement,
    dst: &mut ImageMut<'_, T>,
) -> Result<(), OpError> {
    check_same_size(&src, dst);
    let mut tmp = Image::<T>::new(src.width(), src.height());
    erode(par, src, se, &mut tmp.view_mut())?;
    dilate(par, tmp.view(), se, dst)
}

/// Closing `φ_B(X) = ε_B(δ_B(X))`: the smallest image above `X` whose
/// complement is made of translates of `B` (dark details smaller than `B`
/// vanish).
pub fn closing<T: MorphPixel, P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, T>,
    se: &StructuringElement,
    dst: &mut ImageMut<'_, T>,
) -> Result<(), OpError> {
    check_same_size(&src, dst);
    let mut tmp = Image::<T>::new(src.width(), src.height());
    dilate(par, src, se, &mut tmp.view_mut())?;
    erode(par, tmp.view(), se, dst)
}

/// Which difference a top-hat takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum HatKind {
    /// `x − opening`.
    White,
    /// `closing − x`.
    Black,
}

/// `dst = x − dst` (white) or `dst − x` (black).
fn hat<T: MorphPixel, P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, T>,
    dst: &mut ImageMut<'_, T>,
    kind: HatKind,
    isa: Isa,
) -> Result<(), OpError> {
    for_each_band(par, dst, MAP_BAND_ROWS, |y0, band| {
        on_isa!(isa, ops => {
            for i in 0..band.height() {
                let x = src.row(y0 + i);
                match kind {
                    HatKind::White => ops.diff_from(x, band.row_mut(i)),
                    HatKind::Black => ops.diff_to(x, band.row_mut(i)),
                }
            }
        })
    })
}

/// White top-hat `X − γ_B(X)` (bright details smaller than `B`). Never
/// negative, because the opening lies below `X`.
pub fn tophat<T: MorphPixel, P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, T>,
    se: &StructuringElement,
    dst: &mut ImageMut<'_, T>,
) -> Result<(), OpError> {
    opening(par, src, se, dst)?;
    hat(par, src, dst, HatKind::White, Isa::detect())
}

/// Black top-hat `φ_B(X) − X` (dark details smaller than `B`). Never
/// negative, because the closing lies above `X`.
pub fn blackhat<T: MorphPixel, P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, T>,
    se: &StructuringElement,
    dst: &mut ImageMut<'_, T>,
) -> Result<(), OpError> {
    closing(par, src, se, dst)?;
    hat(par, src, dst, HatKind::Black, Isa::detect())
}

/// Erosion (`A`: [`Min`] or [`NoNan<Min>`]) and dilation (`B`) rows of one
/// band, side by side.
struct Both<'a, T, A, B> {
    erosion: Rows<'a, T, A>,
    dilation: Rows<'a, T, B>,
    e: Vec<T>,
    d: Vec<T>,
}

impl<'a, T: MorphPixel, A: Extremum, B: Extremum> Both<'a, T, A, B> {
    fn new(src: ImageView<'a, T>, plans: &'a (Plan, Plan)) -> Self {
        Both {
            erosion: Rows::new(src, &plans.0),
            dilation: Rows::new(src, &plans.1),
            e: vec![T::default(); src.width()],
            d: vec![T::default(); src.width()],
        }
    }

    fn restart(&mut self, y0: usize) {
        self.erosion.restart(y0);
        self.dilation.restart(y0);
    }

    /// Computes row `y` of both; returns (erosion, dilation). With
    /// `has_nan`, windows that held only NaN get the identity.
    fn row<S: RowOps>(&mut self, ops: S, y: usize, has_nan: bool) -> (&[T], &[T]) {
        self.erosion.row(ops, y, &mut self.e, std::ptr::null());
        self.dilation.row(ops, y, &mut self.d, std::ptr::null());
        if has_nan {
            ops.nan_to_identity::<T, A>(&mut self.e);
            ops.nan_to_identity::<T, B>(&mut self.d);
        }
        (&self.e, &self.d)
    }
}

/// Rows above and below an output row that either plan reads.
fn both_reach(plans: &(Plan, Plan)) -> (usize, usize) {
    let (a, b) = (plans.0.reach(), plans.1.reach());
    (a.0.max(b.0), a.1.max(b.1))
}

/// The erosion and dilation plans of `se`, clamped to `w × h`, and the
/// default band height for both.
fn both_plans(se: &StructuringElement, w: usize, h: usize) -> ((Plan, Plan), usize) {
    let plans = (
        Plan::new(se).clamped(w, h),
        Plan::new(&se.reflected()).clamped(w, h),
    );
    let rows = default_band_rows(plans.0.rows_spanned().max(plans.1.rows_spanned()));
    (plans, rows)
}

/// What [`derive`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Derived {
    /// `½(d − e)` (Eq. 4).
    Gradient,
    /// `½(d + e) − x` (Eq. 5).
    Laplacian,
}

/// The NaN-skipping and the plain [`Both`] of a worker, made on first use.
type BothPair<'a, T> = (
    Option<Both<'a, T, Min, Max>>,
    Option<Both<'a, T, NoNan<Min>, NoNan<Max>>>,
);

/// Writes the gradient or Laplacian rows of one band; `watch` and the
/// result as for [`Rows::band`].
#[allow(clippy::too_many_arguments)]
fn derive_band<S: RowOps, T: MorphPixel, A: Extremum, B: Extremum>(
    ops: S,
    both: &mut Both<'_, T, A, B>,
    src: ImageView<'_, T>,
    kind: Derived,
    y0: usize,
    band: &mut ImageMut<'_, f32>,
    sink: &mut RowSink<f32>,
    watch: Option<NanWatch>,
) -> bool {
    both.restart(y0);
    let has_nan = watch.is_none() && T::HAS_NAN;
    let clean = NanWatch::rows(watch, ops, src, y0, band.height(), |i| {
        let y = y0 + i;
        let (e, d) = both.row(ops, y, has_nan);
        sink.put(band, i, |out| match kind {
            Derived::Gradient => ops.gradient(d, e, out),
            Derived::Laplacian => ops.laplacian(src.row(y), d, e, out),
        });
    });
    sink.finish();
    clean
}

/// The gradient or Laplacian of `src`, erosion and dilation computed in one
/// pass.
fn derive<T: MorphPixel, P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, T>,
    se: &StructuringElement,
    dst: &mut ImageMut<'_, f32>,
    kind: Derived,
    tuning: Tuning,
) -> Result<(), OpError> {
    check_same_size(&src, dst);
    let (w, h) = (src.width(), src.height());
    if w == 0 || h == 0 {
        return Ok(());
    }
    let (plans, rows) = both_plans(se, w, h);
    let (up, down) = both_reach(&plans);
    let stream = tuning.streams::<f32>(w, h);
    let pool = Pool::new();
    for_each_band(par, dst, tuning.band_rows.unwrap_or(rows), |y0, band| {
        pool.with(
            || ((None, None) as BothPair<'_, T>, RowSink::new(stream, w)),
            |((with_nan, plain), sink)| {
                on_isa!(tuning.isa, ops => {
                    let done = tuning.plain && {
                        let both = plain.get_or_insert_with(|| Both::new(src, &plans));
                        let watch = Some(NanWatch::new(y0, up, down));
                        derive_band(ops, both, src, kind, y0, band, sink, watch)
                    };
                    if !done {
                        let both = with_nan.get_or_insert_with(|| Both::new(src, &plans));
                        derive_band(ops, both, src, kind, y0, band, sink, None);
                    }
                })
            },
        )
    })
}

/// Morphological gradient (Eq. 4) `ρ_B(X) = ½(δ_B(X) − ε_B(X))`, in f32,
/// erosion and dilation computed together in one pass and never stored.
pub fn gradient<T: MorphPixel, P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, T>,
    se: &StructuringElement,
    dst: &mut ImageMut<'_, f32>,
) -> Result<(), OpError> {
    derive(par, src, se, dst, Derived::Gradient, Tuning::default())
}

/// Morphological Laplacian (Eq. 5) `Λ_B(X) = ½(δ_B(X) + ε_B(X)) − X`, in
/// f32, erosion and dilation computed together in one pass and never stored.
pub fn laplacian<T: MorphPixel, P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, T>,
    se: &StructuringElement,
    dst: &mut ImageMut<'_, f32>,
) -> Result<(), OpError> {
    derive(par, src, se, dst, Derived::Laplacian, Tuning::default())
}

/// Gradient and Laplacian together: one pass computes erosion and dilation
/// rows side by side and writes `ρ` and `Λ` (the MGT flow's steps 2 and 3).
pub fn gradient_laplacian<T: MorphPixel, P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, T>,
    se: &StructuringElement,
    rho: &mut ImageMut<'_, f32>,
    lap: &mut ImageMut<'_, f32>,
) -> Result<(), OpError> {
    gradient_laplacian_tuned(par, src, se, rho, lap, Tuning::default())
}

/// Writes the gradient and Laplacian rows of one band.
#[allow(clippy::too_many_arguments)]
fn gradient_laplacian_band<S: RowOps, T: MorphPixel, A: Extremum, B: Extremum>(
    ops: S,
    both: &mut Both<'_, T, A, B>,
    src: ImageView<'_, T>,
    y0: usize,
    rho: &mut ImageMut<'_, f32>,
    lap: &mut ImageMut<'_, f32>,
    rho_sink: &mut RowSink<f32>,
    lap_sink: &mut RowSink<f32>,
    watch: Option<NanWatch>,
) -> bool {
    both.restart(y0);
    let has_nan = watch.is_none() && T::HAS_NAN;
    let clean = NanWatch::rows(watch, ops, src, y0, rho.height(), |i| {
        let y = y0 + i;
        let (e, d) = both.row(ops, y, has_nan);
        rho_sink.put(rho, i, |out| ops.gradient(d, e, out));
        lap_sink.put(lap, i, |out| ops.laplacian(src.row(y), d, e, out));
    });
    rho_sink.finish();
    lap_sink.finish();
    clean
}

fn gradient_laplacian_tuned<T: MorphPixel, P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, T>,
    se: &StructuringElement,
    rho: &mut ImageMut<'_, f32>,
    lap: &mut ImageMut<'_, f32>,
    tuning: Tuning,
) -> Result<(), OpError> {
    check_same_size(&src, rho);
    check_same_size(&src, lap);
    let (w, h) = (src.width(), src.height());
    if w == 0 || h == 0 {
        return Ok(());
    }
    let (plans, rows) = both_plans(se, w, h);
    let (up, down) = both_reach(&plans);
    let stream = tuning.streams::<f32>(w, h);
    let pool = Pool::new();
    let band_rows = tuning.band_rows.unwrap_or(rows);
    for_each_band2(par, rho, lap, band_rows, |y0, rho, lap| {
        pool.with(
            || {
                (
                    (None, None) as BothPair<'_, T>,
                    RowSink::new(stream, w),
                    RowSink::new(stream, w),
                )
            },
            |((with_nan, plain), rho_sink, lap_sink)| {
                on_isa!(tuning.isa, ops => {
                    let done = tuning.plain && {
                        let both = plain.get_or_insert_with(|| Both::new(src, &plans));
                        let watch = Some(NanWatch::new(y0, up, down));
                        gradient_laplacian_band(ops, both, src, y0, rho, lap, rho_sink, lap_sink, watch)
                    };
                    if !done {
                        let both = with_nan.get_or_insert_with(|| Both::new(src, &plans));
                        gradient_laplacian_band(ops, both, src, y0, rho, lap, rho_sink, lap_sink, None);
                    }
                })
            },
        )
    })
}

/// Row `y` of an image of any format as f32 (exact): borrowed for grayf32,
/// converted into `buf` otherwise.
fn f32_row<'b, 'r: 'b, S: RowOps>(ops: S, img: AnyImage<'r>, y: usize, buf: &'b mut [f32]) -> &'b [f32] {
    match img {
        AnyImage::GrayF32(v) => v.row(y),
        AnyImage::Gray8(v) => {
            ops.widen(v.row(y), buf);
            buf
        }
        AnyImage::Gray16(v) => {
            ops.widen(v.row(y), buf);
            buf
        }
    }
}

fn check_any_size(img: &AnyImage<'_>, dst: &ImageMut<'_, f32>) {
    assert_eq!(
        (img.width(), img.height()),
        (dst.width(), dst.height()),
        "input and output sizes differ"
    );
}

/// `½(d − e)` (no `x`) or `½(d + e) − x` from precomputed images.
fn from_pair<P: Parallel + ?Sized>(
    par: &P,
    x: Option<AnyImage<'_>>,
    d: AnyImage<'_>,
    e: AnyImage<'_>,
    dst: &mut ImageMut<'_, f32>,
    tuning: Tuning,
) -> Result<(), OpError> {
    for img in x.iter().chain([&d, &e]) {
        check_any_size(img, dst);
    }
    let (w, h) = (dst.width(), dst.height());
    let stream = tuning.streams::<f32>(w, h);
    let band_rows = tuning.band_rows.unwrap_or(MAP_BAND_ROWS);
    for_each_band(par, dst, band_rows, |y0, band| {
        let (mut bx, mut bd, mut be) = (vec![0.0f32; w], vec![0.0f32; w], vec![0.0f32; w]);
        let mut sink = RowSink::new(stream, w);
        on_isa!(tuning.isa, ops => {
            sink.rows(band, |i, out| {
                let y = y0 + i;
                let dr = f32_row(ops, d, y, &mut bd);
                let er = f32_row(ops, e, y, &mut be);
                match x {
                    None => ops.gradient(dr, er, out),
                    Some(x) => ops.laplacian(f32_row(ops, x, y, &mut bx), dr, er, out),
                }
            })
        })
    })
}

/// Gradient (Eq. 4) `½(d − e)` in f32 from a precomputed dilation `d` and
/// erosion `e` of any formats (same size as `dst`).
pub fn gradient_from<P: Parallel + ?Sized>(
    par: &P,
    dilation: AnyImage<'_>,
    erosion: AnyImage<'_>,
    dst: &mut ImageMut<'_, f32>,
) -> Result<(), OpError> {
    from_pair(par, None, dilation, erosion, dst, Tuning::default())
}

/// Laplacian (Eq. 5) `½(d + e) − x` in f32 from the image `x` and a
/// precomputed dilation `d` and erosion `e`, of any formats (same size as
/// `dst`).
pub fn laplacian_from<P: Parallel + ?Sized>(
    par: &P,
    image: AnyImage<'_>,
    dilation: AnyImage<'_>,
    erosion: AnyImage<'_>,
    dst: &mut ImageMut<'_, f32>,
) -> Result<(), OpError> {
    from_pair(par, Some(image), dilation, erosion, dst, Tuning::default())
}

#[cfg(test)]
mod tests;
