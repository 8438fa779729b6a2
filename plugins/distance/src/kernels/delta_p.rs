//! Baddeley's Δp between two binary images ([`delta_p`], the paper's
//! Eq. 8), from the exact Euclidean distances to both.
//!
//! Δp only needs `w(d) = min(d, c)`, so rows are computed only as exactly
//! as `c` requires (the window path stops once every `d < c` is exact), and
//! where both rows come from the window path their pixels are counted in
//! integer pair histograms instead of summed: exact counts, the same
//! whatever the thread count or order, and no square root or power per
//! pixel. Other rows are summed in `f64` per band, in order, so the result
//! is deterministic too.

use super::columns::{vertical_pass, ColumnDistances, ColumnValue};
use super::rows::{row_values, RowScratch, RowValues};
use super::window::{fill_pad, window_pass, Window, CLAMPED_BUDGET, EUCLIDEAN_BUDGET};
use super::{Metric, CHUNKS_PER_TASK, ROWS_PER_CHUNK};
use mmpipe_plugin_api::parallel::Parallel;
use mmpipe_plugin_api::{ImageView, OpError};
use std::sync::Mutex;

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
    delta_p_with(par, a, b, None, p, c)
}

/// The clamped squared distances of every row of one image for a cut-off
/// `c` (what [`delta_p`] computes for each side), kept so that a sweep,
/// which compares many estimates with one ideal, computes the ideal's once
/// ([`IdealSide::matches`] says whether it is still the same image).
#[derive(Debug)]
pub struct IdealSide {
    width: usize,
    height: usize,
    c_bits: u64,
    /// The image the values are of, packed (compared byte for byte).
    mask: Vec<u8>,
    /// Each row's values, of the kind [`clamped_row`] chose for it (for a
    /// large `c` the kind depends on the row).
    rows: Vec<KeptRow>,
}

#[derive(Debug, Default)]
enum KeptRow {
    #[default]
    Empty,
    Window8(Vec<u8>),
    Window16(Vec<i16>),
    Exact(Vec<u64>),
}

impl IdealSide {
    /// The side of `a` for cut-off `c`: the same values [`delta_p`] would
    /// compute for it, row by row.
    pub fn new<P: Parallel + ?Sized>(par: &P, a: ImageView<'_, u8>, c: f64) -> Result<Self, OpError> {
        let (w, h) = (a.width(), a.height());
        let cols = vertical_pass(par, a, true)?;
        let mut rows: Vec<KeptRow> = Vec::with_capacity(h);
        rows.resize_with(h, KeptRow::default);
        mmpipe_plugin_api::parallel::for_each_chunk(par, &mut rows, ROWS_PER_CHUNK, |i, chunk| {
            let mut sc = RowScratch::new(w);
            for (k, kept) in chunk.iter_mut().enumerate() {
                *kept = match clamped_row(&cols, i * ROWS_PER_CHUNK + k, c, &mut sc) {
                    RowValues::Window8(r) => KeptRow::Window8(r.to_vec()),
                    RowValues::Window16(r) => KeptRow::Window16(r.to_vec()),
                    RowValues::Exact(r) => KeptRow::Exact(r.to_vec()),
                };
            }
        })?;
        let mut mask = Vec::with_capacity(w * h);
        for y in 0..h {
            mask.extend_from_slice(a.row(y));
        }
        Ok(IdealSide {
            width: w,
            height: h,
            c_bits: c.to_bits(),
            mask,
            rows,
        })
    }

    /// Whether these are the values of image `a` for cut-off `c`: the same
    /// size, the same `c`, the same bytes.
    pub fn matches(&self, a: &ImageView<'_, u8>, c: f64) -> bool {
        (a.width(), a.height()) == (self.width, self.height)
            && c.to_bits() == self.c_bits
            && (0..self.height).all(|y| a.row(y) == &self.mask[y * self.width..(y + 1) * self.width])
    }

    fn row(&self, y: usize) -> RowValues<'_> {
        match &self.rows[y] {
            KeptRow::Window8(v) => RowValues::Window8(v),
            KeptRow::Window16(v) => RowValues::Window16(v),
            KeptRow::Exact(v) => RowValues::Exact(v),
            KeptRow::Empty => unreachable!("every row is filled by `new`"),
        }
    }
}

/// [`delta_p`] with the side of `a` already computed (`Some`, which must
/// be [`IdealSide::new`] of `a` and `c`: the result is then the same to the
/// last bit, since the same values are summed in the same order).
pub fn delta_p_with<P: Parallel + ?Sized>(
    par: &P,
    a: ImageView<'_, u8>,
    b: ImageView<'_, u8>,
    a_side: Option<&IdealSide>,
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
    debug_assert!(a_side.is_none_or(|side| side.matches(&a, c)));
    let cols_a = match a_side {
        Some(_) => None,
        None => Some(vertical_pass(par, a, true)?),
    };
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
                let va = match (a_side, &cols_a) {
                    (Some(side), _) => side.row(y),
                    (None, Some(cols)) => clamped_row(cols, y, c, &mut sa),
                    (None, None) => unreachable!("no side without columns"),
                };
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
