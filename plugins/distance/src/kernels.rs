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
//! [`delta_p`](fn@delta_p) counts pixel pairs in integer histograms and sums
//! the rest per band in order, so it is deterministic too.
//!
//! No `unsafe`: the bands of rows go to their tasks through the plugin
//! API's [`for_each_chunk`] and
//! [`for_each_band`](mmpipe_plugin_api::parallel::for_each_band), which give
//! each task its own band; the two chessboard halves and Δp's per-task
//! histograms, which are merged after their tasks, are each behind a
//! `Mutex`.
//!
//! # Layout
//!
//! One module per pass or algorithm, so that each can be read and tested
//! on its own and a faster path for one metric touches one file; this file
//! keeps the metric, the task sizes and [`distance_transform`], which picks
//! between them:
//!
//! * `columns.rs`: pass 1, the column distances ([`vertical_pass`]);
//! * `rows.rs`: pass 2, row by row ([`row_values`], [`write_row`]), which
//!   runs one of
//!   * `window.rs`: the window path ([`window_pass`]),
//!   * `minplus.rs`: the in-row min-plus scans (city block, and the chamfer
//!     scans' sparse form),
//!   * `envelope.rs`: the exact linear scans (parabolas, cones, city block);
//! * `chessboard.rs`: the chamfer scans of chessboard images
//!   ([`chessboard_chamfer`]);
//! * `delta_p.rs`: Baddeley's Δp ([`delta_p`](fn@delta_p));
//! * `lane.rs`: the saturating lane types the vectorized loops share
//!   ([`Lane`]).

use mmpipe_plugin_api::parallel::{for_each_chunk, Parallel};
use mmpipe_plugin_api::{param_enum, ImageMut, ImageView, OpError};

mod chessboard;
mod columns;
mod delta_p;
mod envelope;
mod lane;
mod minplus;
mod rows;
mod window;

pub use chessboard::chessboard_chamfer;
pub use columns::{vertical_pass, ColumnDistances, ColumnValue, Columns, BAND, INF};
pub use delta_p::{delta_p, delta_p_with, IdealSide};
pub use lane::Lane;
pub(crate) use minplus::{prefix_minplus, prefix_minplus_sparse, suffix_minplus, suffix_minplus_sparse};
pub use rows::{row_values, row_values_exact, write_row, RowScratch, RowValues};
pub use window::{
    window_pass, Window, BLOCK, CLAMPED_BUDGET, EUCLIDEAN_BUDGET, LINEAR_BUDGET, WINDOW_MARGIN,
};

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
