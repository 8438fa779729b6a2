//! Distance-transform and Δp kernels.
//!
//! Why this shape: Δp (Eq. 8) needs, for two binary images, the *exact*
//! Euclidean distance of every pixel to the nearest true pixel, and the MGT
//! sweep computes it for every candidate threshold; chamfer masks are not
//! exact and brute force is quadratic. Every metric here is computed
//! separably, in two passes, exactly, in `O(N)`:
//!
//! 1. **Columns.** For every pixel, `g(x, y)` = the distance along its
//!    column to the nearest target pixel ([`vertical_pass`]). The image is cut
//!    into bands of [`BAND`] rows (one task each); inside a band a forward and
//!    a backward scan over the rows give the distance to the nearest target
//!    *within the band*, as `u8` (16 columns per SSE2 instruction, the input
//!    read row by row, contiguously, the band staying in L2 between the two
//!    scans). Then the carries between bands (the nearest target above and
//!    below each band, per column) are chained through the bands' first and
//!    last rows, which is cheap, and `g` of any row is
//!    `min(local, carry_up + .., carry_down + ..)`: it is produced row by row
//!    inside the row pass, never stored for the whole image.
//! 2. **Rows.** Each row combines the column distances:
//!    * Euclidean: `d²(x) = min_q (x − q)² + g(q)²`;
//!    * chessboard: `d(x) = min_q max(|x − q|, g(q))`;
//!    * city block: `d(x) = min_q |x − q| + g(q)`.
//!
//! Euclidean rows first take the *window* path ([`window_pass`]): the
//! minimum over `q = x ± k` for `k = 1, 2, ...`, one vectorized pass per `k`
//! over each block of [`BLOCK`] pixels, a block dropping out as soon as it
//! is settled (every value at most `(k + 1)²`, the least any farther column
//! can offer); 16 lanes of `u8` up to [`CLAMPED_BUDGET`] passes, then 8
//! lanes of `i16` for the blocks left. The cost grows with the distances,
//! so a row not settled within [`EUCLIDEAN_BUDGET`] passes (or a work limit
//! of about 48 full-row passes) is redone by the lower envelope of
//! parabolas (Felzenszwalb & Huttenlocher, exact integer arithmetic), which
//! is linear but branchy; the cost stays `O(N)` whatever the image. City-block rows are a prefix and a suffix
//! min-plus scan, computed by doubling in `u8` (`O(W log d)`, vectorized),
//! with plain scans when a value saturates. Chessboard images are not done
//! separably at all: the two raster scans of Rosenfeld & Pfaltz
//! ([`chessboard_chamfer`]), exact for that metric, vectorize across the
//! row, and their in-row min-plus scans only visit the chunks where a run
//! starts; the image is scanned as two halves in parallel, which then
//! exchange distances across the cut. Only images with distances of
//! 65 535 or more use the separable form (window path, then Meijster,
//! Roerdink & Hesselink's L∞ envelope).
//!
//! Every fast path only *accepts* values safely below its saturation (the
//! window path in `i16` accepts at most `129² = 16641`, Δp's clamped path in
//! `u8` at most 225, the doubling scans anything below 255 or 65 535), so
//! accepted values are exact; the tests check each path against brute
//! force and against the others. The linear scans work in `i64` (`i128` for
//! the envelope's cross-multiplications), exact for every image the host
//! accepts (at most 2^30 pixels, so `d² < 2^61`).
//!
//! Parallelism: bands of rows in both passes, with sizes fixed by the image
//! size only ([`BAND`], [`ROWS_PER_CHUNK`]); the chessboard scans run as
//! two tasks (one per half; each row needs the previous one) and the
//! conversion to `f32` on all threads. Every result is an exact integer (or its square root), so outputs
//! are bit-identical for any thread count.
//! [`delta_p`] counts pixel pairs in integer histograms and sums the rest
//! per band in order, so it is deterministic too.
//!
//! No `unsafe`: the bands of rows go to their tasks through the plugin
//! API's [`for_each_chunk`] and [`for_each_band`], which give each task its
//! own band; the two chessboard halves and Δp's per-task histograms, which
//! are merged after their tasks, are each behind a `Mutex`.

use mmpipe_plugin_api::parallel::{for_each_band, for_each_chunk, Parallel};
use mmpipe_plugin_api::{param_enum, ImageMut, ImageView, OpError};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

/// The column distance of a pixel whose column has no target pixel at all
/// (after widening to `u32`, see [`ColumnDistances::get`]).
pub const INF: u32 = u32::MAX;

/// Saturated values on each side of a window row: the most passes any
/// window path makes.
pub const WINDOW_MARGIN: usize = 128;

/// Passes of the Euclidean window path (in `i16`) before a row falls back
/// to the envelope scan. Accepted values are at most `129² = 16641`, below
/// the saturation at 32767.
pub const EUCLIDEAN_BUDGET: usize = 128;

/// Passes of the chessboard window path (in `u8`, used only by the
/// separable chessboard form) before a row falls back. Accepted values are
/// at most 129, below 255.
pub const LINEAR_BUDGET: usize = 128;

/// Passes of the Euclidean window path in `u8` (Δp's clamped path, and the
/// first stage of the distance transform's); accepted values are at most
/// `15² = 225`, below 255.
pub const CLAMPED_BUDGET: usize = 14;

/// Pixels per block of the window path: a block stops as soon as it is
/// settled.
pub const BLOCK: usize = 128;

/// Rows per chunk in the row passes (the unit of Δp's per-band sums).
pub const ROWS_PER_CHUNK: usize = 16;

/// Chunks per task in the row passes (the scratch is allocated per task).
const CHUNKS_PER_TASK: usize = 4;

/// Rows per task in the row passes: the band each task of the transform's
/// row pass and of the chessboard conversion to `f32` writes.
const ROWS_PER_TASK: usize = ROWS_PER_CHUNK * CHUNKS_PER_TASK;

param_enum! {
    /// Which distance to compute.
    pub enum Metric {
        /// `sqrt(dx² + dy²)`, exact.
        Euclidean = "euclidean",
        /// `max(|dx|, |dy|)` (8-connected, L∞).
        Chessboard = "chessboard",
        /// `|dx| + |dy|` (4-connected, L1, taxicab).
        Cityblock = "cityblock",
    }
}

/// An unsigned column distance with a saturating "no target" value.
pub trait ColumnValue: Copy + Send + Sync + std::fmt::Debug + 'static {
    /// No target in the column.
    const NONE: Self;
    /// `self + n`, saturating at [`ColumnValue::NONE`].
    fn add_sat(self, n: Self) -> Self;
    /// `n`, or [`ColumnValue::NONE`] when it does not fit.
    fn from_count(n: usize) -> Self;
    /// A band-local distance (`LOCAL_NONE` = none in the band).
    fn from_local(v: u8) -> Self;
    /// The smaller value.
    fn min_of(self, other: Self) -> Self;
    /// As `u32`, [`INF`] for [`ColumnValue::NONE`].
    fn widen(self) -> u32;
    /// As an `i16` window value for the Euclidean path: `g²`, or
    /// `i16::MAX` when `g > 181` (`181² = 32761` is the last square below).
    fn square_i16(self) -> i16;
    /// As a `u8` window value for Δp's clamped path: `g²`, or 255 when
    /// `g > 15` (`15² = 225` is the last square below 255).
    fn square_u8(self) -> u8;
    /// As a window value for the other paths: `g`, saturated to 255.
    fn linear_u8(self) -> u8;
}

macro_rules! column_value {
    ($t:ty) => {
        impl ColumnValue for $t {
            const NONE: Self = <$t>::MAX;
            #[inline(always)]
            fn add_sat(self, n: Self) -> Self {
                self.saturating_add(n)
            }
            #[inline(always)]
            fn from_count(n: usize) -> Self {
                <$t>::try_from(n).unwrap_or(<$t>::MAX)
            }
            #[inline(always)]
            fn from_local(v: u8) -> Self {
                if v == LOCAL_NONE {
                    <$t>::MAX
                } else {
                    <$t>::from(v)
                }
            }
            #[inline(always)]
            fn min_of(self, other: Self) -> Self {
                self.min(other)
            }
            #[inline(always)]
            fn widen(self) -> u32 {
                if self == <$t>::MAX {
                    INF
                } else {
                    u32::from(self)
                }
            }
            #[inline(always)]
            fn square_i16(self) -> i16 {
                let c = u32::from(self.min(182) as u16);
                (c * c).min(i16::MAX as u32) as i16
            }
            #[inline(always)]
            fn square_u8(self) -> u8 {
                let c = self.min(16);
                (c * c).min(255) as u8
            }
            #[inline(always)]
            fn linear_u8(self) -> u8 {
                self.min(255) as u8
            }
        }
    };
}
column_value!(u16);
column_value!(u32);

/// Rows per band of the column pass. At most 254, so that a distance inside
/// a band fits in a `u8` next to the "none" value 255.
pub const BAND: usize = 64;

/// "No target in this column of the band."
const LOCAL_NONE: u8 = u8::MAX;

// Band-local distances (< BAND) must stay below LOCAL_NONE, and accepted
// window values below the saturation of their lanes.
const _: () = assert!(
    BAND < LOCAL_NONE as usize
        && EUCLIDEAN_BUDGET <= WINDOW_MARGIN
        && LINEAR_BUDGET <= WINDOW_MARGIN
        && CLAMPED_BUDGET <= WINDOW_MARGIN
        && (EUCLIDEAN_BUDGET + 1) * (EUCLIDEAN_BUDGET + 1) < i16::MAX as usize
        && LINEAR_BUDGET + 1 < u8::MAX as usize
        && (CLAMPED_BUDGET + 1) * (CLAMPED_BUDGET + 1) < u8::MAX as usize
);

/// Per-column distances to the nearest target pixel, in two parts:
///
/// * `local`: for every pixel, the distance along its column to the nearest
///   target *inside its band* of [`BAND`] rows (`u8`, 255 when the
///   band has none in that column), row-major;
/// * `up[b]` / `down[b]`: for band `b` and every column, the distance from
///   the row just above the band to the nearest target at or above it, and
///   from the row just below the band to the nearest target at or below it.
///
/// The column distance of `(x, y)` in band `b = [y0, y1)` is then
/// `min(local, up[b] + (y − y0 + 1), down[b] + (y1 − y))`, so every row can
/// be produced on its own, right where the row pass needs it.
#[derive(Debug, Clone)]
pub struct Columns<T> {
    width: usize,
    height: usize,
    local: Vec<u8>,
    up: Vec<T>,
    down: Vec<T>,
}

impl<T: ColumnValue> Columns<T> {
    /// Writes `f(g(x, y))` for every `x` of row `y` into `out`.
    #[inline]
    fn row_map<U>(&self, y: usize, out: &mut [U], f: impl Fn(T) -> U) {
        let w = self.width;
        let b = y / BAND;
        let (y0, y1) = (b * BAND, self.height.min(b * BAND + BAND));
        let local = &self.local[y * w..(y + 1) * w];
        let up = &self.up[b * w..(b + 1) * w];
        let down = &self.down[b * w..(b + 1) * w];
        let (du, dd) = (T::from_count(y - y0 + 1), T::from_count(y1 - y));
        for (((o, &l), &u), &d) in out.iter_mut().zip(local).zip(up).zip(down) {
            *o = f(T::from_local(l).min_of(u.add_sat(du)).min_of(d.add_sat(dd)));
        }
    }

    fn get(&self, x: usize, y: usize) -> u32 {
        let mut row = vec![0u32; self.width];
        self.row_map(y, &mut row, T::widen);
        row[x]
    }
}

/// The result of [`vertical_pass`].
#[derive(Debug, Clone)]
pub enum ColumnDistances {
    /// Images up to 65 534 rows.
    Short(Columns<u16>),
    /// Taller images.
    Long(Columns<u32>),
}

impl ColumnDistances {
    /// Columns.
    pub fn width(&self) -> usize {
        match self {
            ColumnDistances::Short(c) => c.width,
            ColumnDistances::Long(c) => c.width,
        }
    }

    /// Rows.
    pub fn height(&self) -> usize {
        match self {
            ColumnDistances::Short(c) => c.height,
            ColumnDistances::Long(c) => c.height,
        }
    }

    /// The column distance at `(x, y)`: rows to the nearest target pixel in
    /// column `x`, or [`INF`]. (Slow: builds the whole row; for tests.)
    pub fn get(&self, x: usize, y: usize) -> u32 {
        match self {
            ColumnDistances::Short(c) => c.get(x, y),
            ColumnDistances::Long(c) => c.get(x, y),
        }
    }
}

/// Pass 1: for every pixel, the distance along its column to the nearest
/// pixel that is a target (`(p != 0) == to_true`).
pub fn vertical_pass<P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, u8>,
    to_true: bool,
) -> Result<ColumnDistances, OpError> {
    let local = if to_true {
        local_pass::<true, P>(par, src)?
    } else {
        local_pass::<false, P>(par, src)?
    };
    let (w, h) = (src.width(), src.height());
    Ok(if h < usize::from(u16::MAX) {
        ColumnDistances::Short(carries(w, h, local))
    } else {
        ColumnDistances::Long(carries(w, h, local))
    })
}

/// Whether pixel value `p` is a target.
#[inline(always)]
fn is_target<const TO_TRUE: bool>(p: u8) -> bool {
    (p != 0) == TO_TRUE
}

/// The band-local distances: in every band (one task each), a forward scan
/// (nearest target at or above, within the band) and a backward scan (or at
/// or below). Both run along whole rows, branch-free, 16 columns per SSE2
/// instruction; a band (64 rows) stays in L2 between the two scans.
fn local_pass<const TO_TRUE: bool, P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, u8>,
) -> Result<Vec<u8>, OpError> {
    let (w, h) = (src.width(), src.height());
    let mut local = vec![0u8; w * h];
    if w == 0 || h == 0 {
        return Ok(local);
    }
    for_each_chunk(par, &mut local, BAND * w, |b, band| {
        local_band::<TO_TRUE>(src, b * BAND, band)
    })?;
    Ok(local)
}

/// The band-local distances of one band, the rows of `src` from `y0` on.
///
/// A function of its own, which the task closure calls: compiled as the
/// closure's body, where the width and the band are reached through its
/// captures, the row loops are markedly slower (see the `edt` and
/// `cityblock` benchmarks).
fn local_band<const TO_TRUE: bool>(src: ImageView<'_, u8>, y0: usize, band: &mut [u8]) {
    let w = src.width();
    let rows = band.len() / w;
    for (o, &p) in band[..w].iter_mut().zip(src.row(y0)) {
        *o = if is_target::<TO_TRUE>(p) { 0 } else { LOCAL_NONE };
    }
    for i in 1..rows {
        let (done, rest) = band.split_at_mut(i * w);
        let prev = &done[(i - 1) * w..];
        for ((o, &p), &a) in rest[..w].iter_mut().zip(src.row(y0 + i)).zip(prev) {
            // 255 + 1 saturates to 255: "none" stays "none"; real
            // distances stay below BAND.
            let up = a.saturating_add(1);
            *o = if is_target::<TO_TRUE>(p) { 0 } else { up };
        }
    }
    for i in (0..rows - 1).rev() {
        let (head, tail) = band.split_at_mut((i + 1) * w);
        for (o, &b) in head[i * w..].iter_mut().zip(&tail[..w]) {
            *o = (*o).min(b.saturating_add(1));
        }
    }
}

/// The carries between bands: `up` top to bottom, `down` bottom to top, from
/// the first and last row of every band (where the band-local distance is
/// the distance below, respectively above, within the band). Sequential,
/// but only `2 · width` values per band.
fn carries<T: ColumnValue>(width: usize, height: usize, local: Vec<u8>) -> Columns<T> {
    let n_bands = height.div_ceil(BAND);
    let mut up = vec![T::NONE; n_bands * width];
    let mut down = vec![T::NONE; n_bands * width];
    let band_rows = |b: usize| height.min(b * BAND + BAND) - b * BAND;
    for b in 1..n_bands {
        // Nearest target at or above the last row of band b − 1.
        let last = (b * BAND - 1) * width;
        let rows = T::from_count(band_rows(b - 1));
        let (before, after) = up.split_at_mut(b * width);
        let prev = &before[(b - 1) * width..];
        for ((o, &l), &p) in after[..width]
            .iter_mut()
            .zip(&local[last..last + width])
            .zip(prev)
        {
            *o = if l == LOCAL_NONE {
                p.add_sat(rows)
            } else {
                T::from_local(l)
            };
        }
    }
    for b in (0..n_bands.saturating_sub(1)).rev() {
        // Nearest target at or below the first row of band b + 1.
        let first = (b + 1) * BAND * width;
        let rows = T::from_count(band_rows(b + 1));
        let (before, after) = down.split_at_mut((b + 1) * width);
        let next = &after[..width];
        for ((o, &l), &n) in before[b * width..]
            .iter_mut()
            .zip(&local[first..first + width])
            .zip(next)
        {
            *o = if l == LOCAL_NONE {
                n.add_sat(rows)
            } else {
                T::from_local(l)
            };
        }
    }
    Columns {
        width,
        height,
        local,
        up,
        down,
    }
}

/// Working memory of one row; allocated once per task and reused. The
/// buffers of the linear scans are allocated on the first row that needs
/// them.
#[derive(Debug, Default)]
pub struct RowScratch {
    width: usize,
    /// Window values (`u8`: chessboard, Euclidean and Δp) with
    /// [`WINDOW_MARGIN`] saturated values on each side (the margins are
    /// never written), and the result (also of the city-block scans, with
    /// `tmp8` as their second buffer).
    pad8: Vec<u8>,
    cur8: Vec<u8>,
    tmp8: Vec<u8>,
    /// The same in `i16` (Euclidean).
    pad16: Vec<i16>,
    cur16: Vec<i16>,
    /// Blocks of the row not settled yet.
    active: Vec<u32>,
    /// Whether the last Euclidean window row ended in `cur16`.
    wide: bool,
    /// Column distances of the row, widened (linear scans only).
    g: Vec<u32>,
    /// Envelope scans: candidate columns, where each starts to win
    /// (chessboard), and `g² + q²` of each (Euclidean).
    s: Vec<u32>,
    t: Vec<u32>,
    fv: Vec<i64>,
    /// Linear-scan result (`u64::MAX` = +∞).
    exact: Vec<u64>,
    /// The last row that fell back to the linear scans (a hint only: the
    /// next row then skips the window path).
    last_fallback: Option<usize>,
}

impl RowScratch {
    /// Scratch for rows of `width` pixels.
    pub fn new(width: usize) -> Self {
        RowScratch {
            width,
            ..RowScratch::default()
        }
    }

    fn ensure(&mut self, width: usize) {
        if self.width != width {
            *self = RowScratch::new(width);
        }
    }

    fn ensure_u8(&mut self) {
        if self.pad8.len() != self.width + 2 * WINDOW_MARGIN {
            self.pad8 = vec![u8::MAX; self.width + 2 * WINDOW_MARGIN];
            self.cur8 = vec![0; self.width];
            self.tmp8 = vec![0; self.width];
        }
    }

    fn ensure_i16(&mut self) {
        if self.pad16.len() != self.width + 2 * WINDOW_MARGIN {
            self.pad16 = vec![i16::MAX; self.width + 2 * WINDOW_MARGIN];
            self.cur16 = vec![0; self.width];
        }
    }

    fn ensure_exact(&mut self) {
        let w = self.width;
        if self.exact.len() != w {
            self.g = vec![0; w];
            self.s = vec![0; w];
            self.t = vec![0; w];
            self.fv = vec![0; w];
            self.exact = vec![0; w];
        }
    }
}

/// One row's result: window values (exact small integers, see the module
/// docs) or linear-scan values (`u64::MAX` = +∞). Euclidean values are
/// squared distances.
#[derive(Debug, Clone, Copy)]
pub enum RowValues<'a> {
    /// From the window path in `u8`.
    Window8(&'a [u8]),
    /// From the window path in `i16`.
    Window16(&'a [i16]),
    /// From the linear scans.
    Exact(&'a [u64]),
}

/// The window path's combine rule: the value a column `k` pixels away
/// offers, and the smallest value any column `k + 1` or more away can
/// offer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Window {
    /// `pad + k²`; farther costs at least `(k + 1)²`.
    Euclidean,
    /// `max(pad, k)`; farther costs at least `k + 1`.
    Chessboard,
}

/// A lane type of the window path: small non-negative integers with a
/// saturating top value.
pub trait Lane: Copy + Ord + Send + Sync + std::fmt::Debug + 'static {
    /// The saturated value ("at least this much").
    const TOP: Self;
    /// `n`, saturated.
    fn of(n: usize) -> Self;
    /// Saturating addition.
    fn sat_add(self, other: Self) -> Self;
    /// `0` for the byte mask `0`, [`Lane::TOP`] for `0xFF`.
    fn from_mask(mask: u8) -> Self;
}

impl Lane for u8 {
    const TOP: Self = u8::MAX;
    #[inline(always)]
    fn from_mask(mask: u8) -> Self {
        mask
    }
    #[inline(always)]
    fn of(n: usize) -> Self {
        n.min(255) as u8
    }
    #[inline(always)]
    fn sat_add(self, other: Self) -> Self {
        self.saturating_add(other)
    }
}

impl Lane for u16 {
    const TOP: Self = u16::MAX;
    #[inline(always)]
    fn from_mask(mask: u8) -> Self {
        u16::from(mask) * 0x101
    }
    #[inline(always)]
    fn of(n: usize) -> Self {
        n.min(usize::from(u16::MAX)) as u16
    }
    #[inline(always)]
    fn sat_add(self, other: Self) -> Self {
        self.saturating_add(other)
    }
}

impl Lane for i16 {
    const TOP: Self = i16::MAX;
    #[inline(always)]
    fn from_mask(mask: u8) -> Self {
        i16::from(mask as i8) & i16::MAX
    }
    #[inline(always)]
    fn of(n: usize) -> Self {
        n.min(i16::MAX as usize) as i16
    }
    #[inline(always)]
    fn sat_add(self, other: Self) -> Self {
        self.saturating_add(other)
    }
}

/// Copies row `y` of `cols` into `pad` (between the margins) as `f(g)`.
fn fill_pad<T: ColumnValue, L: Lane>(cols: &Columns<T>, y: usize, pad: &mut [L], f: impl Fn(T) -> L) {
    cols.row_map(y, &mut pad[WINDOW_MARGIN..WINDOW_MARGIN + cols.width], f);
}

/// One combine pass over a block: `cur(x) = min(cur(x), offer(min(left, right)))`.
/// Returns whether some pixel is still above `bound`.
#[inline(always)]
fn combine<L: Lane>(cur: &mut [L], left: &[L], right: &[L], bound: L, offer: impl Fn(L) -> L) -> bool {
    let mut over = false;
    for ((c, &l), &r) in cur.iter_mut().zip(left).zip(right) {
        let v = (*c).min(offer(l.min(r)));
        *c = v;
        over |= v > bound;
    }
    over
}

/// The window path over a padded row (`pad` has [`WINDOW_MARGIN`] values on
/// each side). After the pass at offset `k`,
/// `cur(x) = min_{|j| ≤ k} offer_j(pad(x + j))`; the row is processed in
/// blocks of [`BLOCK`] pixels, and a block drops out as soon as it is
/// settled (every value at most the smallest offer of any farther column).
/// Returns `true` when every block settles within `limit` passes, or when
/// `accept_at_limit` and `limit` passes are done: then `cur(x)` is exact
/// wherever some minimizing column lies within `limit`, and at least the
/// true value elsewhere.
///
/// The caller keeps every bound below `L::TOP`: `(limit + 1)²` for
/// Euclidean, `limit + 1` otherwise.
pub fn window_pass<L: Lane>(
    rule: Window,
    pad: &[L],
    cur: &mut [L],
    limit: usize,
    accept_at_limit: bool,
    active: &mut Vec<u32>,
) -> bool {
    const M: usize = WINDOW_MARGIN;
    let w = cur.len();
    cur.copy_from_slice(&pad[M..M + w]);
    active.clear();
    let one = L::of(1);
    for (b, block) in cur.chunks(BLOCK).enumerate() {
        if block.iter().fold(false, |over, &v| over | (v > one)) {
            active.push(b as u32);
        }
    }
    window_run(rule, pad, cur, limit, accept_at_limit, active, usize::MAX)
}

/// The passes of [`window_pass`] over the blocks listed in `active`, whose
/// values in `cur` are those after pass 0 (the centre of `pad`).
///
/// While most blocks of the span from the first to the last active block
/// are active, a pass runs over the whole span in one loop and the active
/// blocks are found again afterwards (cheaper than block by block); once
/// they thin out, passes run block by block. `work_limit` caps the block
/// passes: a row that would need more gives up (`false`) and is left to the
/// linear scans, which cost about as much as that many passes.
fn window_run<L: Lane>(
    rule: Window,
    pad: &[L],
    cur: &mut [L],
    limit: usize,
    accept_at_limit: bool,
    active: &mut Vec<u32>,
    work_limit: usize,
) -> bool {
    const M: usize = WINDOW_MARGIN;
    let w = cur.len();
    let limit = limit.min(M);
    let (mut k, mut work) = (0, 0usize);
    while !active.is_empty() {
        if k == limit {
            return accept_at_limit;
        }
        work += active.len();
        if work > work_limit {
            return false;
        }
        k += 1;
        let (offer, bound) = match rule {
            Window::Euclidean => (L::of(k * k), L::of((k + 1) * (k + 1))),
            Window::Chessboard => (L::of(k), L::of(k + 1)),
        };
        let pass = |c: &mut [L], x0: usize, x1: usize| {
            let left = &pad[M - k + x0..M - k + x1];
            let right = &pad[M + k + x0..M + k + x1];
            match rule {
                Window::Chessboard => combine(c, left, right, bound, |v| v.max(offer)),
                _ => combine(c, left, right, bound, |v| v.sat_add(offer)),
            }
        };
        let first = active[0] as usize;
        let last = active[active.len() - 1] as usize;
        let span = last - first + 1;
        if 2 * active.len() >= span {
            let (x0, x1) = (first * BLOCK, (last * BLOCK + BLOCK).min(w));
            if !pass(&mut cur[x0..x1], x0, x1) {
                active.clear();
                break;
            }
            active.clear();
            for (i, block) in cur[x0..x1].chunks(BLOCK).enumerate() {
                if block.iter().fold(false, |over, &v| over | (v > bound)) {
                    active.push((first + i) as u32);
                }
            }
        } else {
            let mut kept = 0;
            for i in 0..active.len() {
                let b = active[i] as usize;
                let (x0, x1) = (b * BLOCK, (b * BLOCK + BLOCK).min(w));
                if pass(&mut cur[x0..x1], x0, x1) {
                    active[kept] = b as u32;
                    kept += 1;
                }
            }
            active.truncate(kept);
        }
    }
    true
}

/// The largest value of a slice (vectorized).
#[inline]
fn max_of<L: Lane>(a: &[L]) -> L {
    a.iter().fold(L::of(0), |m, &v| m.max(v))
}

/// `a[x] = min_{q ≤ x} a[q] + (x − q)` (saturating), in place, by doubling
/// (Hillis–Steele): after the pass with stride `s` every `q` with
/// `x − q < 2s` is accounted for, and the passes stop as soon as no value
/// exceeds the cost of the nearest `q` not yet seen. `O(n log d)` for
/// distances up to `d`, every pass a vectorized whole-row loop. `tmp` holds
/// at least `a.len()` values.
pub(crate) fn prefix_minplus<L: Lane>(a: &mut [L], tmp: &mut [L]) {
    minplus::<L, false>(a, tmp)
}

/// `a[x] = min_{q ≥ x} a[q] + (q − x)`, as [`prefix_minplus`].
pub(crate) fn suffix_minplus<L: Lane>(a: &mut [L], tmp: &mut [L]) {
    minplus::<L, true>(a, tmp)
}

fn minplus<L: Lane, const SUFFIX: bool>(a: &mut [L], tmp: &mut [L]) {
    let n = a.len();
    let tmp = &mut tmp[..n];
    let mut max = max_of(a);
    let (mut s, mut in_tmp) = (1usize, false);
    // `covered`: every q within covered of x is accounted for.
    let mut covered = 0usize;
    while s < n && L::of(covered + 1) < max {
        let add = L::of(s);
        let (src, dst): (&[L], &mut [L]) = if in_tmp {
            (&*tmp, &mut *a)
        } else {
            (&*a, &mut *tmp)
        };
        let mut m = L::of(0);
        if SUFFIX {
            dst[n - s..].copy_from_slice(&src[n - s..]);
            for ((o, &v), &u) in dst[..n - s].iter_mut().zip(&src[..n - s]).zip(&src[s..]) {
                let r = v.min(u.sat_add(add));
                *o = r;
                m = m.max(r);
            }
            m = m.max(max_of(&src[n - s..]));
        } else {
            dst[..s].copy_from_slice(&src[..s]);
            for ((o, &v), &u) in dst[s..].iter_mut().zip(&src[s..]).zip(&src[..n - s]) {
                let r = v.min(u.sat_add(add));
                *o = r;
                m = m.max(r);
            }
            m = m.max(max_of(&src[..s]));
        }
        max = m;
        in_tmp = !in_tmp;
        covered = 2 * s - 1;
        s *= 2;
    }
    if in_tmp {
        a.copy_from_slice(tmp);
    }
}

/// `out[x] = min(prev[x − 1], prev[x], prev[x + 1])` (inside the row).
#[inline]
fn min3<L: Lane>(prev: &[L], out: &mut [L]) {
    let w = prev.len();
    if w == 1 {
        out[0] = prev[0];
        return;
    }
    out[0] = prev[0].min(prev[1]);
    out[w - 1] = prev[w - 2].min(prev[w - 1]);
    for (((o, &a), &b), &c) in out[1..w - 1]
        .iter_mut()
        .zip(&prev[..w - 2])
        .zip(&prev[1..w - 1])
        .zip(&prev[2..])
    {
        *o = a.min(b).min(c);
    }
}

/// `row[x] = min(row[x], min(other[x − 1], other[x], other[x + 1]) + 1)`:
/// what the neighbouring row offers in the chessboard scans.
#[inline]
fn lower_by_row<L: Lane>(other: &[L], row: &mut [L]) {
    let w = other.len();
    let one = L::of(1);
    if w == 1 {
        row[0] = row[0].min(other[0].sat_add(one));
        return;
    }
    row[0] = row[0].min(other[0].min(other[1]).sat_add(one));
    row[w - 1] = row[w - 1].min(other[w - 2].min(other[w - 1]).sat_add(one));
    for (((v, &a), &b), &c) in row[1..w - 1]
        .iter_mut()
        .zip(&other[..w - 2])
        .zip(&other[1..w - 1])
        .zip(&other[2..])
    {
        *v = (*v).min(a.min(b).min(c).sat_add(one));
    }
}

/// Rows below which the chessboard transform is not split in halves.
const CHAMFER_SPLIT_ROWS: usize = 64;

/// The chessboard transform by the two raster scans of Rosenfeld & Pfaltz
/// (1966), exact for the 8-neighbour distance: top to bottom,
/// `D(x, y) = min(D₀, D(x ± 1 | x, y − 1) + 1, D(x − 1, y) + 1)`, then bottom
/// to top with the mirrored neighbours. Each row is one vectorized
/// three-way minimum of its neighbour row plus an in-row min-plus scan that
/// only visits the few chunks where a run starts
/// ([`prefix_minplus_sparse`]).
///
/// The scans are sequential over rows, so the image is cut into a top and
/// a bottom half, scanned as two parallel tasks, each as if the other half
/// were empty. Then each half takes what the other offers: the shortest
/// 8-path from a target in the bottom half to a pixel in the top crosses
/// the bottom's first row at some pixel `b`, so the missing term is
/// `min_b D_bottom(b) + d∞(p, b)`, which is the upward propagation
/// `v(y) = min₃(v(y + 1)) + 1` from that row, merged with `min`, row by
/// row, stopping at the first row it does not lower (the half's own
/// distances grow by at most 1 per row, so nothing farther can change);
/// and the same downwards into the bottom half. The conversion to `f32`
/// runs over bands of rows on every thread.
///
/// The scans run in `u8` and are redone in `u16` when some distance
/// reaches 255. Returns `false`, having written nothing useful, when the
/// image has no target (every distance is then +∞) or distances of 65 535
/// or more: the caller then takes the separable path.
pub fn chessboard_chamfer<P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, u8>,
    to_true: bool,
    out: &mut ImageMut<'_, f32>,
) -> Result<bool, OpError> {
    let (w, h) = (src.width(), src.height());
    if w == 0 || h == 0 {
        return Ok(false);
    }
    Ok(match chamfer_in::<u8, P>(par, src, to_true, out)? {
        Chamfer::Done => true,
        Chamfer::NoTarget => false,
        Chamfer::Saturated => chamfer_in::<u16, P>(par, src, to_true, out)? == Chamfer::Done,
    })
}

/// How one attempt at the chamfer scans ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Chamfer {
    /// Every row is written.
    Done,
    /// The image has no target pixel.
    NoTarget,
    /// Some distance reached the lane's top value.
    Saturated,
}

fn chamfer_in<L: Lane + Into<f32>, P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, u8>,
    to_true: bool,
    out: &mut ImageMut<'_, f32>,
) -> Result<Chamfer, OpError> {
    let (w, h) = (src.width(), src.height());
    let split = if h >= 2 * CHAMFER_SPLIT_ROWS { h / 2 } else { h };
    let halves = [0..split, split..h];
    let scans: [Mutex<Vec<L>>; 2] = [Mutex::new(Vec::new()), Mutex::new(Vec::new())];
    let any_target = AtomicBool::new(false);
    par.for_each(2, 1, &|tasks| {
        for t in tasks {
            if !halves[t].is_empty() {
                let (d, any) = two_scans::<L>(src, halves[t].clone(), to_true);
                any_target.fetch_or(any, Ordering::Relaxed);
                *scans[t].lock().unwrap_or_else(|e| e.into_inner()) = d;
            }
        }
    })?;
    if !any_target.into_inner() {
        return Ok(Chamfer::NoTarget);
    }
    let [top, bottom] = scans.map(|m| m.into_inner().unwrap_or_else(|e| e.into_inner()));
    let (top, bottom) = if split < h {
        // What each half offers the other: its row next to the cut.
        let top_edge = top[(split - 1) * w..].to_vec();
        let bottom_edge = bottom[..w].to_vec();
        let (top, bottom) = (Mutex::new(top), Mutex::new(bottom));
        par.for_each(2, 1, &|tasks| {
            for t in tasks {
                if t == 0 {
                    let mut top = top.lock().unwrap_or_else(|e| e.into_inner());
                    settle_from(&bottom_edge, top.chunks_exact_mut(w).rev());
                } else {
                    let mut bottom = bottom.lock().unwrap_or_else(|e| e.into_inner());
                    settle_from(&top_edge, bottom.chunks_exact_mut(w));
                }
            }
        })?;
        (
            top.into_inner().unwrap_or_else(|e| e.into_inner()),
            bottom.into_inner().unwrap_or_else(|e| e.into_inner()),
        )
    } else {
        (top, bottom)
    };
    let saturated = AtomicBool::new(false);
    for_each_band(par, out, ROWS_PER_TASK, |y0, band| {
        for r in 0..band.height() {
            let y = y0 + r;
            let row = if y < split {
                &top[y * w..(y + 1) * w]
            } else {
                &bottom[(y - split) * w..(y - split + 1) * w]
            };
            if to_f32(row, band.row_mut(r)) {
                saturated.store(true, Ordering::Relaxed);
            }
        }
    })?;
    Ok(if saturated.into_inner() {
        Chamfer::Saturated
    } else {
        Chamfer::Done
    })
}

/// Both raster scans over the rows `rows` of `src` alone: their distances,
/// row after row, and whether they hold any target.
fn two_scans<L: Lane>(src: ImageView<'_, u8>, rows: std::ops::Range<usize>, to_true: bool) -> (Vec<L>, bool) {
    let w = src.width();
    let n = rows.len();
    let mut d: Vec<L> = Vec::with_capacity(w * n);
    let mut offer = vec![L::TOP; w];
    let (zero, one) = (L::of(0), L::of(1));
    let mut any_target = false;
    // Top to bottom; each row is appended, so the buffer is never cleared
    // beforehand.
    for (i, y) in rows.enumerate() {
        let start = d.len();
        // Written in place (the row is in L1 after the fill), which
        // vectorizes; `extend` from an iterator would not.
        d.resize(start + w, L::TOP);
        let (done, row) = d.split_at_mut(start);
        if i > 0 {
            min3(&done[(i - 1) * w..], &mut offer);
            for m in offer.iter_mut() {
                *m = m.sat_add(one);
            }
        }
        mark_targets(row, &offer, src.row(y), to_true);
        any_target |= row.iter().fold(false, |any, &v| any | (v == zero));
        // The neighbour-row minimum of a prefix-consistent row is
        // prefix-consistent (`m(x) ≤ m(x − 1) + 1`): only this row's
        // targets start runs, and those are short.
        prefix_minplus_sparse(row);
    }
    // Bottom to top.
    for i in (0..n).rev() {
        let (head, tail) = d.split_at_mut((i + 1) * w);
        let row = &mut head[i * w..];
        if i + 1 < n {
            lower_by_row(&tail[..w], row);
        }
        suffix_minplus_sparse(row);
    }
    (d, any_target)
}

/// Lowers `rows` (in the order given, starting next to `edge`) by what the
/// row `edge` beyond them offers: `v(0) = min₃(edge) + 1`,
/// `row = min(row, v)`, `v(i + 1) = min₃(row) + 1`, until a row is left as
/// it was. `rows` must hold exact (or saturated) chessboard distances to
/// their own targets, so that a row left as it was ends the propagation.
fn settle_from<'a, L: Lane>(edge: &[L], rows: impl Iterator<Item = &'a mut [L]>) {
    let mut prev = edge.to_vec();
    let mut offer = vec![L::TOP; edge.len()];
    let one = L::of(1);
    for row in rows {
        min3(&prev, &mut offer);
        let mut lowered = false;
        for (v, &o) in row.iter_mut().zip(&offer) {
            let o = o.sat_add(one);
            lowered |= o < *v;
            *v = (*v).min(o);
        }
        if !lowered {
            return;
        }
        prev.copy_from_slice(row);
    }
}

/// `out[x] = row[x]` as `f32`; whether any value is saturated.
#[inline]
fn to_f32<L: Lane + Into<f32>>(row: &[L], out: &mut [f32]) -> bool {
    let mut top = false;
    for (o, &v) in out.iter_mut().zip(row) {
        top |= v == L::TOP;
        *o = v.into();
    }
    top
}

/// `row[x] = 0` where `input[x]` is a target, `offer[x]` elsewhere; a
/// branch-free select on equal-length slices, so it vectorizes.
#[inline]
fn mark_targets<L: Lane>(row: &mut [L], offer: &[L], input: &[u8], to_true: bool) {
    let n = row.len();
    let (offer, input) = (&offer[..n], &input[..n]);
    // As `min(offer, 0 or TOP)` from a byte mask: a plain select here is
    // compiled as a branch per pixel.
    let flip = if to_true { 0 } else { u8::MAX };
    for x in 0..n {
        let keep = 0u8.wrapping_sub(u8::from(input[x] == 0)) ^ flip;
        row[x] = offer[x].min(L::from_mask(keep));
    }
}

/// Pixels per chunk of the sparse min-plus scans.
const SPARSE_CHUNK: usize = 64;

/// [`prefix_minplus`] for rows that already satisfy `a[x] ≤ a[x − 1] + 1`
/// almost everywhere: chunk by chunk, a vectorized test finds whether any
/// pixel breaks that rule against its (final) left neighbour; a chunk that
/// breaks nothing is final as it is, and only the others are scanned one
/// pixel at a time. Exact for every input; fast when the breaks are few.
pub(crate) fn prefix_minplus_sparse<L: Lane>(a: &mut [L]) {
    let n = a.len();
    let one = L::of(1);
    let mut x = 1;
    while x < n {
        let end = (x + SPARSE_CHUNK).min(n);
        let broken = a[x..end]
            .iter()
            .zip(&a[x - 1..end - 1])
            .fold(false, |any, (&v, &left)| any | (v > left.sat_add(one)));
        if broken {
            let mut run = a[x - 1];
            for v in &mut a[x..end] {
                run = (*v).min(run.sat_add(one));
                *v = run;
            }
        }
        x = end;
    }
}

/// [`suffix_minplus`] the way [`prefix_minplus_sparse`] does the prefix.
pub(crate) fn suffix_minplus_sparse<L: Lane>(a: &mut [L]) {
    let n = a.len();
    let one = L::of(1);
    let mut end = n.saturating_sub(1);
    while end > 0 {
        let x = end.saturating_sub(SPARSE_CHUNK);
        let broken = a[x..end]
            .iter()
            .zip(&a[x + 1..=end])
            .fold(false, |any, (&v, &right)| any | (v > right.sat_add(one)));
        if broken {
            let mut run = a[end];
            for v in a[x..end].iter_mut().rev() {
                run = (*v).min(run.sat_add(one));
                *v = run;
            }
        }
        end = x;
    }
}

/// Lower envelope of the parabolas `(x − q)² + g(q)²` over the columns `q`
/// with a finite `g`, sampled at every `x` (Felzenszwalb & Huttenlocher,
/// 2012): `out[x] = min_q (x − q)² + g(q)²`, or `u64::MAX` when no column is
/// finite. The scan is division-free: a parabola is dropped when the next
/// one crosses it no later than it crossed its predecessor, compared by
/// cross-multiplication in `i128`; the crossings of the parabolas that
/// remain are divided out afterwards, independently of each other. Linear
/// time: each column is pushed and popped at most once.
fn parabola_envelope(g: &[u32], v: &mut [u32], fv: &mut [i64], out: &mut [u64]) {
    let mut len = 0usize;
    for (u, &gu) in g.iter().enumerate() {
        if gu == INF {
            continue;
        }
        let ui = u as i64;
        // F(q) = g(q)² + q²: the parabola's value at x is F(q) − 2xq + x².
        let fu = i64::from(gu) * i64::from(gu) + ui * ui;
        while len >= 2 {
            let (a, b) = (i64::from(v[len - 2]), i64::from(v[len - 1]));
            let (fa, fb) = (fv[len - 2], fv[len - 1]);
            // Crossings: x(a, b) = (F(b) − F(a)) / 2(b − a), x(b, u) likewise.
            // Drop b when x(b, u) ≤ x(a, b): b is then never strictly lowest.
            let lhs = i128::from(fu - fb) * i128::from(b - a);
            let rhs = i128::from(fb - fa) * i128::from(ui - b);
            if lhs <= rhs {
                len -= 1;
            } else {
                break;
            }
        }
        v[len] = u as u32;
        fv[len] = fu;
        len += 1;
    }
    if len == 0 {
        out.fill(u64::MAX);
        return;
    }
    // Parabola k is the lowest from the first integer at or after its
    // crossing with parabola k − 1 (the crossings increase along the
    // envelope) up to the next one. The divisions are independent of each
    // other, unlike in the scan above, so they overlap.
    let m = out.len() as i64;
    let mut x = 0usize;
    for k in 0..len {
        let end = if k + 1 < len {
            let (a, b) = (i64::from(v[k]), i64::from(v[k + 1]));
            let num = fv[k + 1] - fv[k];
            let den = 2 * (b - a);
            // ceil(num / den), den > 0.
            (num.div_euclid(den) + i64::from(num.rem_euclid(den) != 0)).clamp(0, m) as usize
        } else {
            out.len()
        };
        if end > x {
            let q = i64::from(v[k]);
            let g2 = fv[k] - q * q;
            for (i, o) in out[x..end].iter_mut().enumerate() {
                let dx = (x + i) as i64 - q;
                *o = (g2 + dx * dx) as u64;
            }
            x = end;
        }
    }
}

/// `max(|x − i|, g)`, the chessboard cost at `x` of column `i`.
#[inline(always)]
fn chess_f(x: i64, i: i64, g: i64) -> i64 {
    (x - i).abs().max(g)
}

/// For `i < u`, the largest integer `x` with `chess_f(x, i) ≤ chess_f(x, u)`
/// (Meijster, Roerdink & Hesselink, 2000).
#[inline(always)]
fn chess_sep(i: i64, gi: i64, u: i64, gu: i64) -> i64 {
    if gi <= gu {
        (i + gu).max((i + u) / 2)
    } else {
        (u - gi).min((i + u) / 2)
    }
}

/// Lower envelope of the chessboard cones `max(|x − q|, g(q))` over the
/// columns with a finite `g` (Meijster et al., 2000): `out[x] = min_q ..`,
/// or `u64::MAX` when no column is finite. `s` holds the candidates and `t`
/// where each starts to be the minimum. Linear time.
fn chessboard_envelope(g: &[u32], s: &mut [u32], t: &mut [u32], out: &mut [u64]) {
    let m = g.len();
    let mut top: usize = 0; // stack size
    for (u, &gu) in g.iter().enumerate() {
        if gu == INF {
            continue;
        }
        let (ui, gui) = (u as i64, i64::from(gu));
        while top > 0 {
            let (tq, sq) = (i64::from(t[top - 1]), s[top - 1] as usize);
            if chess_f(tq, sq as i64, i64::from(g[sq])) > chess_f(tq, ui, gui) {
                top -= 1;
            } else {
                break;
            }
        }
        if top == 0 {
            s[0] = u as u32;
            t[0] = 0;
            top = 1;
        } else {
            let sq = s[top - 1] as usize;
            let w = 1 + chess_sep(sq as i64, i64::from(g[sq]), ui, gui);
            if w < m as i64 {
                s[top] = u as u32;
                t[top] = w as u32;
                top += 1;
            }
        }
    }
    if top == 0 {
        out.fill(u64::MAX);
        return;
    }
    for x in (0..m).rev() {
        let q = s[top - 1] as usize;
        out[x] = chess_f(x as i64, q as i64, i64::from(g[q])) as u64;
        if x as u32 == t[top - 1] {
            top -= 1;
        }
    }
}

/// City block along a row: `out[x] = min_q |x − q| + g(q)`, two scans.
fn cityblock_scan(g: &[u32], out: &mut [u64]) {
    let mut run = u64::MAX;
    for (o, &v) in out.iter_mut().zip(g) {
        let v = if v == INF { u64::MAX } else { u64::from(v) };
        run = v.min(run.saturating_add(1));
        *o = run;
    }
    run = u64::MAX;
    for o in out.iter_mut().rev() {
        run = (*o).min(run.saturating_add(1));
        *o = run;
    }
}

/// The linear scans of row `y`, into `sc.exact`.
fn exact_row<T: ColumnValue>(cols: &Columns<T>, y: usize, metric: Metric, sc: &mut RowScratch) {
    sc.ensure_exact();
    cols.row_map(y, &mut sc.g, T::widen);
    match metric {
        Metric::Euclidean => parabola_envelope(&sc.g, &mut sc.s, &mut sc.fv, &mut sc.exact),
        Metric::Chessboard => chessboard_envelope(&sc.g, &mut sc.s, &mut sc.t, &mut sc.exact),
        Metric::Cityblock => cityblock_scan(&sc.g, &mut sc.exact),
    }
}

/// Runs the window path on row `y`; `true` when it settled.
fn try_window<T: ColumnValue>(cols: &Columns<T>, y: usize, metric: Metric, sc: &mut RowScratch) -> bool {
    match metric {
        Metric::Euclidean => {
            // In u8 first (16 lanes), which settles dense rows; the blocks
            // left over start again in i16.
            sc.ensure_u8();
            fill_pad(cols, y, &mut sc.pad8, T::square_u8);
            sc.wide = false;
            if window_pass(
                Window::Euclidean,
                &sc.pad8,
                &mut sc.cur8,
                CLAMPED_BUDGET,
                false,
                &mut sc.active,
            ) {
                return true;
            }
            sc.ensure_i16();
            sc.wide = true;
            fill_pad(cols, y, &mut sc.pad16, T::square_i16);
            for (o, &v) in sc.cur16.iter_mut().zip(&sc.cur8) {
                *o = i16::from(v);
            }
            for &b in &sc.active {
                let x0 = b as usize * BLOCK;
                let x1 = (x0 + BLOCK).min(sc.width);
                sc.cur16[x0..x1].copy_from_slice(&sc.pad16[WINDOW_MARGIN + x0..WINDOW_MARGIN + x1]);
            }
            // About as many block passes as the envelope scan costs.
            let work_limit = 48 * sc.width.div_ceil(BLOCK);
            window_run(
                Window::Euclidean,
                &sc.pad16,
                &mut sc.cur16,
                EUCLIDEAN_BUDGET,
                false,
                &mut sc.active,
                work_limit,
            )
        }
        Metric::Chessboard => {
            sc.ensure_u8();
            fill_pad(cols, y, &mut sc.pad8, T::linear_u8);
            window_pass(
                Window::Chessboard,
                &sc.pad8,
                &mut sc.cur8,
                LINEAR_BUDGET,
                false,
                &mut sc.active,
            )
        }
        Metric::Cityblock => {
            // min_q g(q) + |x − q|: a prefix and a suffix min-plus scan, exact
            // unless some value saturates.
            sc.ensure_u8();
            cols.row_map(y, &mut sc.cur8, T::linear_u8);
            prefix_minplus(&mut sc.cur8, &mut sc.tmp8);
            suffix_minplus(&mut sc.cur8, &mut sc.tmp8);
            !sc.cur8.iter().fold(false, |any, &v| any | (v == u8::MAX))
        }
    }
}

fn row_values_of<'s, T: ColumnValue>(
    cols: &Columns<T>,
    y: usize,
    metric: Metric,
    sc: &'s mut RowScratch,
) -> RowValues<'s> {
    sc.ensure(cols.width);
    // A row right after a fallback row is likely sparse too: skip the window
    // path then, except every 8th row so that dense parts are found again.
    let hint_sparse = y > 0 && sc.last_fallback == Some(y - 1) && y % 8 != 0;
    if !hint_sparse && try_window(cols, y, metric, sc) {
        sc.last_fallback = None;
        return if metric == Metric::Euclidean && sc.wide {
            RowValues::Window16(&sc.cur16)
        } else {
            RowValues::Window8(&sc.cur8)
        };
    }
    sc.last_fallback = Some(y);
    exact_row(cols, y, metric, sc);
    RowValues::Exact(&sc.exact)
}

/// Pass 2 for one row: the distances of row `y` (squared for Euclidean).
pub fn row_values<'s>(
    cols: &ColumnDistances,
    y: usize,
    metric: Metric,
    sc: &'s mut RowScratch,
) -> RowValues<'s> {
    match cols {
        ColumnDistances::Short(c) => row_values_of(c, y, metric, sc),
        ColumnDistances::Long(c) => row_values_of(c, y, metric, sc),
    }
}

/// The linear scans only, for row `y` (the reference for the window path).
pub fn row_values_exact<'s>(
    cols: &ColumnDistances,
    y: usize,
    metric: Metric,
    sc: &'s mut RowScratch,
) -> &'s [u64] {
    sc.ensure(cols.width());
    match cols {
        ColumnDistances::Short(c) => exact_row(c, y, metric, sc),
        ColumnDistances::Long(c) => exact_row(c, y, metric, sc),
    }
    &sc.exact
}

/// Writes one row's distances: the square root of the squared Euclidean
/// values, the integers themselves for the other metrics; `+∞` where there
/// is no target.
///
/// Square roots: `f64` for linear-scan values; for window values (integers
/// below 2^15) `f32`, which gives the same `f32` for every such integer
/// (checked exhaustively by a test) and vectorizes.
pub fn write_row(values: RowValues<'_>, metric: Metric, out: &mut [f32]) {
    let euclidean = metric == Metric::Euclidean;
    match values {
        RowValues::Window8(v) if euclidean => {
            for (o, &d2) in out.iter_mut().zip(v) {
                *o = f32::from(d2).sqrt();
            }
        }
        RowValues::Window8(v) => {
            for (o, &d) in out.iter_mut().zip(v) {
                *o = f32::from(d);
            }
        }
        RowValues::Window16(v) if euclidean => {
            for (o, &d2) in out.iter_mut().zip(v) {
                *o = f32::from(d2).sqrt();
            }
        }
        RowValues::Window16(v) => {
            for (o, &d) in out.iter_mut().zip(v) {
                *o = f32::from(d);
            }
        }
        RowValues::Exact(v) if euclidean => {
            for (o, &d2) in out.iter_mut().zip(v) {
                *o = if d2 == u64::MAX {
                    f32::INFINITY
                } else {
                    (d2 as f64).sqrt() as f32
                };
            }
        }
        RowValues::Exact(v) => {
            for (o, &d) in out.iter_mut().zip(v) {
                *o = if d == u64::MAX { f32::INFINITY } else { d as f32 };
            }
        }
    }
}

/// The whole transform into a caller-owned buffer: row `y` of the result is
/// `out[y·stride .. y·stride + width]`. Distances are to the nearest pixel
/// with `(p != 0) == to_true`; `+∞` everywhere when there is none.
pub fn distance_transform<P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, u8>,
    metric: Metric,
    to_true: bool,
    out: &mut [f32],
    stride: usize,
) -> Result<(), OpError> {
    let (w, h) = (src.width(), src.height());
    assert!(stride >= w, "stride {stride} is smaller than width {w}");
    if w == 0 || h == 0 {
        return Ok(());
    }
    // The rows of the result; the last has no padding after it.
    let len = (h - 1) * stride + w;
    assert!(out.len() >= len, "output buffer too short");
    let out = &mut out[..len];
    if metric == Metric::Chessboard {
        let mut rows = ImageMut::from_slice(out, w, h, stride);
        if chessboard_chamfer(par, src, to_true, &mut rows)? {
            return Ok(());
        }
    }
    let cols = vertical_pass(par, src, to_true)?;
    // Bands of `ROWS_PER_TASK` rows, one task each.
    for_each_chunk(par, out, ROWS_PER_TASK * stride, |t, band| {
        let mut sc = RowScratch::new(w);
        let y0 = t * ROWS_PER_TASK;
        for y in y0..h.min(y0 + ROWS_PER_TASK) {
            let at = (y - y0) * stride;
            let values = row_values(&cols, y, metric, &mut sc);
            write_row(values, metric, &mut band[at..at + w]);
        }
    })
}

/// `w(d) = min(d, c)` from `d²`, with the square root only where the clamp
/// does not decide.
#[derive(Debug, Clone, Copy)]
struct Clamp {
    c: f64,
    /// Every `d² ≥ c2_hi` has `sqrt(d²) ≥ c` after rounding (the successor
    /// of the rounded `c²`), so `w = c` without a square root.
    c2_hi: f64,
}

impl Clamp {
    fn new(c: f64) -> Self {
        let c2 = c * c;
        Clamp {
            c,
            c2_hi: f64::from_bits(c2.to_bits() + 1),
        }
    }

    #[inline(always)]
    fn w(self, d2: f64) -> f64 {
        if d2 >= self.c2_hi {
            self.c
        } else {
            d2.sqrt().min(self.c)
        }
    }

    /// `w` of a linear-scan value (`u64::MAX` = +∞).
    #[inline(always)]
    fn w_exact(self, d2: u64) -> f64 {
        if d2 == u64::MAX {
            self.c
        } else {
            self.w(d2 as f64)
        }
    }
}

/// How `|a − b|^p` is raised.
#[derive(Debug, Clone, Copy)]
enum Power {
    One,
    Two,
    Real(f64),
}

impl Power {
    #[inline(always)]
    fn of(self, diff: f64) -> f64 {
        match self {
            Power::One => diff.abs(),
            Power::Two => diff * diff,
            Power::Real(p) => {
                if diff == 0.0 {
                    0.0
                } else {
                    diff.abs().powf(p)
                }
            }
        }
    }
}

/// Window rows of both images are counted, not summed: `w` depends only on
/// the integer `d²`, and every `d² ≥ cap` has `w = c`, so the pair
/// `(min(d²_A, cap), min(d²_B, cap))` decides a pixel's term. Δp is then
/// `Σ count · |w(a) − w(b)|^p` over the `(cap + 1)²` pairs: exact integer
/// counts (the same whatever the thread count or order), and no square
/// root or power per pixel at all.
#[derive(Debug, Clone)]
struct PairCounts {
    /// `ceil(c2_hi)`: the smallest integer `d²` with `w = c`.
    cap: u8,
    /// `(cap + 1)²` terms `|w(a) − w(b)|^p`, index `a · (cap + 1) + b`.
    terms: Vec<f64>,
}

/// Sub-histograms per thread: consecutive pixels go to different copies, so
/// that increments of the same pair do not wait for each other.
const COPIES: usize = 4;

impl PairCounts {
    /// `None` for a cap above 120 (`c > √120 ≈ 10.95`): the histograms
    /// would outgrow the cache, so terms are summed per pixel instead.
    fn new(clamp: Clamp, power: Power) -> Option<Self> {
        let cap = clamp.c2_hi.ceil();
        if cap > 120.0 {
            return None;
        }
        let cap = cap as u8;
        let n = usize::from(cap) + 1;
        let w: Vec<f64> = (0..n).map(|d2| clamp.w(d2 as f64)).collect();
        let terms = (0..n * n).map(|i| power.of(w[i / n] - w[i % n])).collect();
        Some(PairCounts { cap, terms })
    }

    fn bins(&self) -> usize {
        self.terms.len()
    }

    /// Counts the pairs of one row into `counts` (`COPIES` histograms).
    fn count(&self, a: &[u8], b: &[u8], counts: &mut [u64], idx: &mut [u16]) {
        let cap = self.cap;
        let n = u16::from(cap) + 1;
        for ((i, &a), &b) in idx.iter_mut().zip(a).zip(b) {
            *i = u16::from(a.min(cap)) * n + u16::from(b.min(cap));
        }
        let bins = self.bins();
        let mut quads = idx.chunks_exact(COPIES);
        for q in &mut quads {
            for (copy, &i) in q.iter().enumerate() {
                counts[copy * bins + usize::from(i)] += 1;
            }
        }
        for &i in quads.remainder() {
            counts[usize::from(i)] += 1;
        }
    }
}

/// `w` of every pixel of one row.
fn fill_w(values: RowValues<'_>, clamp: Clamp, out: &mut [f64]) {
    match values {
        RowValues::Window8(v) => {
            for (o, &d2) in out.iter_mut().zip(v) {
                *o = clamp.w(f64::from(d2));
            }
        }
        RowValues::Window16(v) => {
            for (o, &d2) in out.iter_mut().zip(v) {
                *o = clamp.w(f64::from(d2));
            }
        }
        RowValues::Exact(v) => {
            for (o, &d2) in out.iter_mut().zip(v) {
                *o = clamp.w_exact(d2);
            }
        }
    }
}

/// `Σ_x |w(a(x)) − w(b(x))|^p` over one row, in order, for rows that are
/// not counted.
fn row_sum(
    a: RowValues<'_>,
    b: RowValues<'_>,
    clamp: Clamp,
    power: Power,
    wa: &mut [f64],
    wb: &mut [f64],
) -> f64 {
    fill_w(a, clamp, wa);
    fill_w(b, clamp, wb);
    wa.iter()
        .zip(wb.iter())
        .map(|(&a, &b)| power.of(a - b))
        .fold(0.0, |s, t| s + t)
}

/// Squared Euclidean distances of row `y`, exact wherever `d < c` and at
/// least `c²` elsewhere (enough for `w(d) = min(d, c)`).
fn clamped_row<'s>(cols: &ColumnDistances, y: usize, c: f64, sc: &'s mut RowScratch) -> RowValues<'s> {
    // Passes needed for every d < c: a nearer column q has (x − q)² ≤ d² < c².
    let needed = (c.floor() as usize).saturating_add(1);
    if needed > EUCLIDEAN_BUDGET {
        return row_values(cols, y, Metric::Euclidean, sc);
    }
    sc.ensure(cols.width());
    if needed <= CLAMPED_BUDGET {
        sc.ensure_u8();
        match cols {
            ColumnDistances::Short(c) => fill_pad(c, y, &mut sc.pad8, u16::square_u8),
            ColumnDistances::Long(c) => fill_pad(c, y, &mut sc.pad8, u32::square_u8),
        }
        window_pass(
            Window::Euclidean,
            &sc.pad8,
            &mut sc.cur8,
            needed,
            true,
            &mut sc.active,
        );
        RowValues::Window8(&sc.cur8)
    } else {
        sc.ensure_i16();
        match cols {
            ColumnDistances::Short(c) => fill_pad(c, y, &mut sc.pad16, u16::square_i16),
            ColumnDistances::Long(c) => fill_pad(c, y, &mut sc.pad16, u32::square_i16),
        }
        window_pass(
            Window::Euclidean,
            &sc.pad16,
            &mut sc.cur16,
            needed,
            true,
            &mut sc.active,
        );
        RowValues::Window16(&sc.cur16)
    }
}

/// Baddeley's Δp between two binary images of the same size (non-zero =
/// true): `[ (1/N) Σ_x |w(d(x, A)) − w(d(x, B))|^p ]^(1/p)`, `w(t) = min(t, c)`,
/// `d` the exact Euclidean distance to the nearest true pixel (`+∞`, so
/// `w = c`, for an empty set). `p ≥ 1`, `c > 0`. Returns 0 for images
/// without pixels.
///
/// Deterministic: rows whose values both come from the window path are
/// counted into integer pair histograms; other rows are summed in `f64` per
/// band of [`ROWS_PER_CHUNK`] rows, in order, and the band sums are added in
/// order.
pub fn delta_p<P: Parallel + ?Sized>(
    par: &P,
    a: ImageView<'_, u8>,
    b: ImageView<'_, u8>,
    p: f64,
    c: f64,
) -> Result<f64, OpError> {
    if (a.width(), a.height()) != (b.width(), b.height()) {
        return Err(OpError::invalid_input(format!(
            "the images differ in size: {}x{} and {}x{}",
            a.width(),
            a.height(),
            b.width(),
            b.height()
        )));
    }
    let (w, h) = (a.width(), a.height());
    if w == 0 || h == 0 {
        return Ok(0.0);
    }
    let cols_a = vertical_pass(par, a, true)?;
    let cols_b = vertical_pass(par, b, true)?;
    let clamp = Clamp::new(c);
    let power = if p == 1.0 {
        Power::One
    } else if p == 2.0 {
        Power::Two
    } else {
        Power::Real(p)
    };
    let pairs = PairCounts::new(clamp, power);
    let bins = pairs.as_ref().map_or(0, PairCounts::bins);
    let n_bands = h.div_ceil(ROWS_PER_CHUNK);
    let sums = Mutex::new(vec![0.0f64; n_bands]);
    let counts = Mutex::new(vec![0u64; bins]);
    par.for_each(n_bands, CHUNKS_PER_TASK, &|range| {
        let (mut sa, mut sb) = (RowScratch::new(w), RowScratch::new(w));
        let (mut wa, mut wb) = (Vec::new(), Vec::new());
        let mut idx = vec![0u16; if pairs.is_some() { w } else { 0 }];
        let mut local = vec![0u64; COPIES * bins];
        for band in range {
            let y0 = band * ROWS_PER_CHUNK;
            let mut sum = 0.0;
            for y in y0..h.min(y0 + ROWS_PER_CHUNK) {
                let va = clamped_row(&cols_a, y, c, &mut sa);
                let vb = clamped_row(&cols_b, y, c, &mut sb);
                match (&pairs, va, vb) {
                    (Some(pairs), RowValues::Window8(x), RowValues::Window8(y)) => {
                        pairs.count(x, y, &mut local, &mut idx)
                    }
                    _ => {
                        wa.resize(w, 0.0);
                        wb.resize(w, 0.0);
                        sum += row_sum(va, vb, clamp, power, &mut wa, &mut wb);
                    }
                }
            }
            sums.lock().unwrap_or_else(|e| e.into_inner())[band] = sum;
        }
        if bins > 0 {
            let mut total = counts.lock().unwrap_or_else(|e| e.into_inner());
            for copy in local.chunks_exact(bins) {
                for (t, &n) in total.iter_mut().zip(copy) {
                    *t += n;
                }
            }
        }
    })?;
    let mut total = 0.0;
    if let Some(pairs) = &pairs {
        let counts = counts.into_inner().unwrap_or_else(|e| e.into_inner());
        for (&n, &term) in counts.iter().zip(&pairs.terms) {
            if n > 0 {
                total += n as f64 * term;
            }
        }
    }
    for s in sums.into_inner().unwrap_or_else(|e| e.into_inner()) {
        total += s;
    }
    let mean = total / (w * h) as f64;
    Ok(match power {
        Power::One => mean,
        Power::Two => mean.sqrt(),
        Power::Real(p) => mean.powf(1.0 / p),
    })
}
