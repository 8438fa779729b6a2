//! Pass 2 of the separable transforms, per row: the distances of row `y`
//! from the column distances ([`row_values`]), by the window path where it
//! settles and by the exact linear scans elsewhere, and their conversion
//! to the `f32` output ([`write_row`]).
//!
//! This is where the row algorithms meet: it picks, row by row, the cheap
//! path that is exact for that row, and keeps the per-task scratch
//! ([`RowScratch`]) that all of them share, so that no row allocates.

use super::columns::{ColumnDistances, ColumnValue, Columns};
use super::envelope::{chessboard_envelope, cityblock_scan, parabola_envelope};
use super::window::{
    fill_pad, window_pass, window_run, Window, BLOCK, CLAMPED_BUDGET, EUCLIDEAN_BUDGET, LINEAR_BUDGET,
    WINDOW_MARGIN,
};
use super::{prefix_minplus, suffix_minplus, Metric};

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
    pub(super) pad8: Vec<u8>,
    pub(super) cur8: Vec<u8>,
    tmp8: Vec<u8>,
    /// The same in `i16` (Euclidean).
    pub(super) pad16: Vec<i16>,
    pub(super) cur16: Vec<i16>,
    /// Blocks of the row not settled yet.
    pub(super) active: Vec<u32>,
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

    pub(super) fn ensure(&mut self, width: usize) {
        if self.width != width {
            *self = RowScratch::new(width);
        }
    }

    pub(super) fn ensure_u8(&mut self) {
        if self.pad8.len() != self.width + 2 * WINDOW_MARGIN {
            self.pad8 = vec![u8::MAX; self.width + 2 * WINDOW_MARGIN];
            self.cur8 = vec![0; self.width];
            self.tmp8 = vec![0; self.width];
        }
    }

    pub(super) fn ensure_i16(&mut self) {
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
