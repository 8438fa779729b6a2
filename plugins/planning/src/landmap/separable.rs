//! The land map of rectangles and crosses: a separable distance transform in
//! the SE's own metric (anisotropic chessboard for `square:n` / `rect:WxH`,
//! city block in steps of `n/2` for `cross:n`).
//!
//! These SEs are the common case and the separable form costs `O(N·ry)`
//! whatever the iteration count: a row pass gives each pixel its distance to
//! the nearest obstacle of its row by doubling (a few vectorized rounds, as
//! only levels below the white level matter), then one forward and one
//! backward pass over the rows add the vertical moves. The grey levels are
//! painted during the last pass, while its rows are still in cache.

use super::{band_rows, Paint};
use mmpipe_plugin_api::parallel::{for_each_chunk, Parallel};
use mmpipe_plugin_api::{ImageView, OpError};

/// Separable kernel for rectangles and crosses: a row pass giving
/// `⌈a/hreach⌉` (a = distance to the nearest obstacle in the row), then
/// forward and backward passes over rows, reaching `vreach` rows back with a
/// horizontal window of radius `window` (rx for rectangles, 0 for crosses).
/// Levels below `cap` are exact.
#[allow(clippy::too_many_arguments)]
pub(super) fn separable(
    map: &ImageView<'_, u8>,
    hreach: usize,
    vreach: usize,
    window: usize,
    wall: bool,
    cap: u32,
    paint: Option<Paint>,
    par: &dyn Parallel,
) -> Result<(Vec<u8>, bool), OpError> {
    let (w, h) = (map.width(), map.height());
    let mut d = vec![0u8; w * h];
    // Without vertical passes the row pass is the last one: map there.
    let row_paint = if vreach == 0 { paint } else { None };
    let rows = band_rows(w);
    for_each_chunk(par, &mut d, w * rows, |band_index, band| {
        let y0 = band_index * rows;
        let mut scratch = RowScratch::default();
        for (i, row) in band.chunks_mut(w).enumerate() {
            row_pass(map.row(y0 + i), row, hreach, wall, cap, &mut scratch);
            if let Some(paint) = row_paint {
                paint.row(row);
            }
        }
    })?;
    if vreach > 0 {
        vertical_passes(&mut d, w, h, vreach, window, wall, paint);
    }
    Ok((d, paint.is_some()))
}

/// Reusable buffers of the row pass.
#[derive(Debug, Default)]
struct RowScratch {
    a8: Vec<u8>,
    a32: Vec<u32>,
    b32: Vec<u32>,
}

/// One round of the doubling distance scan:
/// `dst[x] = min(src[x], src[x − k] + k, src[x + k] + k)` (saturating),
/// one pass over the row.
macro_rules! doubling_round {
    ($src:expr, $dst:expr, $k:expr, $kk:expr) => {{
        let (src, dst, k) = ($src, $dst, $k);
        let w = src.len();
        let kk = $kk;
        if 2 * k < w {
            // Equal-length slices, so the loop has no bounds checks and
            // vectorizes.
            let n = w - 2 * k;
            let (l, c, r) = (&src[..n], &src[k..k + n], &src[2 * k..2 * k + n]);
            let o = &mut dst[k..k + n];
            for i in 0..n {
                o[i] = c[i].min(l[i].saturating_add(kk)).min(r[i].saturating_add(kk));
            }
        }
        // The ends, where only one neighbour at distance k exists.
        for x in (0..k.min(w)).chain((w - k).max(k)..w) {
            let mut v = src[x];
            if x >= k {
                v = v.min(src[x - k].saturating_add(kk));
            }
            if x + k < w {
                v = v.min(src[x + k].saturating_add(kk));
            }
            dst[x] = v;
        }
    }};
}

/// One row: `out[x] = min(255, ⌈a(x)/reach⌉)` with `a(x)` the distance to
/// the nearest obstacle of the row (including the virtual ones at x = −1 and
/// x = W when the border is a wall), exact wherever the result is below
/// `cap` and ≥ `cap` elsewhere.
///
/// The distance comes from doubling rounds (jumps of 1, 2, 4, ... pixels
/// in both directions, each a vectorizable min over the row) rather than a
/// serial scan: after the round of jump k every distance below 2k is exact,
/// and only distances below `cap·reach` matter, so a handful of rounds
/// suffices (5 for the default step 8).
fn row_pass(m: &[u8], out: &mut [u8], reach: usize, wall: bool, cap: u32, s: &mut RowScratch) {
    let w = m.len();
    let wall_distance = |x: usize| (x + 1).min(w - x);
    if reach == 0 {
        for (o, &v) in out.iter_mut().zip(m) {
            *o = if v == 0 { 0 } else { 255 };
        }
        return;
    }
    if reach == 1 {
        for (o, &v) in out.iter_mut().zip(m) {
            *o = if v == 0 { 0 } else { 255 };
        }
        if wall {
            for (x, o) in out.iter_mut().enumerate() {
                *o = (*o).min(wall_distance(x).min(255) as u8);
            }
        }
        s.a8.resize(w, 0);
        let mut k = 1;
        let mut in_out = true;
        while k < cap as usize && k < w {
            if in_out {
                doubling_round!(&out[..], &mut s.a8[..], k, k as u8);
            } else {
                doubling_round!(&s.a8[..], &mut out[..], k, k as u8);
            }
            in_out = !in_out;
            k *= 2;
        }
        if !in_out {
            out.copy_from_slice(&s.a8);
        }
        return;
    }
    // Distances up to (cap − 1)·reach must be exact; u32 holds them all.
    let needed = (cap as usize - 1) * reach + 1;
    s.a32.clear();
    s.a32
        .extend(m.iter().map(|&v| if v == 0 { 0u32 } else { u32::MAX }));
    if wall {
        for (x, a) in s.a32.iter_mut().enumerate() {
            *a = (*a).min(wall_distance(x) as u32);
        }
    }
    s.b32.resize(w, 0);
    let mut k = 1;
    while k < needed && k < w {
        doubling_round!(&s.a32[..], &mut s.b32[..], k, k as u32);
        std::mem::swap(&mut s.a32, &mut s.b32);
        k *= 2;
    }
    let reach = reach as u32;
    for (o, &a) in out.iter_mut().zip(&s.a32) {
        *o = a.div_ceil(reach).min(255) as u8;
    }
}

/// `dst[x] = min(src[x − r ..= x + r])`, clipped to the row.
fn window_min(src: &[u8], dst: &mut [u8], r: usize, pad: &mut Vec<u8>) {
    let w = src.len();
    match r {
        0 => dst.copy_from_slice(src),
        _ if w == 1 => dst[0] = src[0],
        1 => {
            dst[0] = src[0].min(src[1]);
            dst[w - 1] = src[w - 2].min(src[w - 1]);
            for (((o, &a), &b), &c) in dst[1..w - 1]
                .iter_mut()
                .zip(&src[..w - 2])
                .zip(&src[1..w - 1])
                .zip(&src[2..])
            {
                *o = a.min(b).min(c);
            }
        }
        _ => {
            // Doubling: after the loop pad[i] = min(pad[i .. i + p]).
            let len = w + 2 * r;
            pad.clear();
            pad.resize(len, u8::MAX);
            pad[r..r + w].copy_from_slice(src);
            let span = 2 * r + 1;
            let mut p = 1;
            while 2 * p <= span {
                for i in 0..len - p {
                    pad[i] = pad[i].min(pad[i + p]);
                }
                p *= 2;
            }
            for (x, o) in dst.iter_mut().enumerate() {
                *o = pad[x].min(pad[x + span - p]);
            }
        }
    }
}

/// Forward then backward passes over the rows:
/// `d(y) = min(d(y), 1 + min_{1 ≤ j ≤ vreach} winmin_window(d(y ∓ j)))`,
/// with virtual rows of obstacles beyond the top and bottom when the border
/// is a wall; `paint` (if any) maps each row once it is final.
fn vertical_passes(
    d: &mut [u8],
    w: usize,
    h: usize,
    vreach: usize,
    window: usize,
    wall: bool,
    paint: Option<Paint>,
) {
    let mut ring = vec![0u8; w * vreach];
    let mut acc = vec![0u8; w];
    let mut pad = Vec::new();
    for backward in [false, true] {
        for i in 0..h {
            let y = if backward { h - 1 - i } else { i };
            let row = &mut d[y * w..(y + 1) * w];
            // Rows already processed in this pass: i − 1, i − 2, ... (in pass order).
            let have = i.min(vreach);
            let virtual_wall = wall && i < vreach;
            if have > 0 || virtual_wall {
                if vreach == 1 && !virtual_wall {
                    for (o, &a) in row.iter_mut().zip(&ring[..w]) {
                        *o = (*o).min(a.saturating_add(1));
                    }
                } else {
                    acc.fill(if virtual_wall { 0 } else { u8::MAX });
                    for j in 1..=have {
                        let slot = (i - j) % vreach;
                        for (a, &r) in acc.iter_mut().zip(&ring[slot * w..(slot + 1) * w]) {
                            *a = (*a).min(r);
                        }
                    }
                    for (o, &a) in row.iter_mut().zip(&acc) {
                        *o = (*o).min(a.saturating_add(1));
                    }
                }
            }
            let slot = i % vreach;
            window_min(row, &mut ring[slot * w..(slot + 1) * w], window, &mut pad);
            // The backward pass finalizes each row: map it while it is hot.
            if let (true, Some(paint)) = (backward, paint) {
                paint.row(row);
            }
        }
    }
}
