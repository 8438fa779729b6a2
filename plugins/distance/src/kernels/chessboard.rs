//! The chessboard transform by the two raster scans of Rosenfeld & Pfaltz
//! ([`chessboard_chamfer`]), exact for the 8-neighbour distance.
//!
//! Chessboard images are not done separably: the raster scans are exact
//! for this metric, vectorize across the row (a three-way minimum of the
//! neighbour row, then a sparse in-row min-plus scan), and need no column
//! pass. The scans are sequential over rows, so the image is scanned as two
//! halves in parallel that then exchange distances across the cut. Only
//! images with distances of 65 535 or more, or without any target, are left
//! to the separable form.

use super::lane::Lane;
use super::{prefix_minplus_sparse, suffix_minplus_sparse, ROWS_PER_TASK};
use mmpipe_plugin_api::parallel::{for_each_band, Parallel};
use mmpipe_plugin_api::{ImageMut, ImageView, OpError};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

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
