//! The window path of the row pass ([`window_pass`]): the minimum over the
//! columns `q = x ± k` for `k = 1, 2, ...`, one vectorized pass per `k`,
//! for Euclidean rows (and chessboard rows in the separable form).
//!
//! The cost grows with the distances: a row whose distances are small
//! settles after a few passes, each a whole-row vector loop over small
//! lanes, where the exact envelope scans (`envelope.rs`) are linear but
//! branchy. The row is processed in blocks of [`BLOCK`] pixels, a block
//! dropping out as soon as no farther column can lower it; a row that would
//! need too many passes gives up and is left to the envelope scans.

use super::columns::{ColumnValue, Columns};
use super::lane::Lane;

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

// Every pass stays inside the saturated margins, and accepted window
// values stay below the saturation of their lanes.
const _: () = assert!(
    EUCLIDEAN_BUDGET <= WINDOW_MARGIN
        && LINEAR_BUDGET <= WINDOW_MARGIN
        && CLAMPED_BUDGET <= WINDOW_MARGIN
        && (EUCLIDEAN_BUDGET + 1) * (EUCLIDEAN_BUDGET + 1) < i16::MAX as usize
        && LINEAR_BUDGET + 1 < u8::MAX as usize
        && (CLAMPED_BUDGET + 1) * (CLAMPED_BUDGET + 1) < u8::MAX as usize
);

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

/// Copies row `y` of `cols` into `pad` (between the margins) as `f(g)`.
pub(super) fn fill_pad<T: ColumnValue, L: Lane>(
    cols: &Columns<T>,
    y: usize,
    pad: &mut [L],
    f: impl Fn(T) -> L,
) {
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
pub(super) fn window_run<L: Lane>(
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
