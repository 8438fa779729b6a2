//! The land map of disks: two raster passes with the SE's own offsets,
//! `O(N·|B|)`.
//!
//! A disk is not separable, but its lattice points form a lattice polygon,
//! and lattice polygons have the integer decomposition property: every
//! point of `k·B` is a sum of `k` offsets of `B` lying in one quadrant, a
//! monotone path that a forward and a backward raster pass capture, so two
//! passes are exact.

use super::seeds;
use mmpipe_plugin_api::{ImageView, StructuringElement};

/// Two raster passes with the SE's offsets (exact for disks, see the
/// module docs): forward with the offsets b whose source `p − b` precedes
/// `p` in raster order, backward with the others.
pub(super) fn two_pass(map: &ImageView<'_, u8>, se: &StructuringElement, wall: bool) -> Vec<u8> {
    let (w, h) = (map.width(), map.height());
    let mut d = seeds(map, se, wall);
    let offs: Vec<(isize, isize)> = se.offsets().into_iter().filter(|&o| o != (0, 0)).collect();
    let forward: Vec<(isize, isize)> = offs
        .iter()
        .copied()
        .filter(|&(dx, dy)| dy > 0 || (dy == 0 && dx > 0))
        .collect();
    let backward: Vec<(isize, isize)> = offs
        .iter()
        .copied()
        .filter(|&(dx, dy)| dy < 0 || (dy == 0 && dx < 0))
        .collect();
    // Forward pass: sources p − b above (rows y − dy) or to the left.
    for y in 0..h {
        let (before, rest) = d.split_at_mut(y * w);
        let row = &mut rest[..w];
        for &(dx, dy) in forward.iter().filter(|o| o.1 > 0) {
            let dy = dy as usize;
            if dy > y {
                continue;
            }
            let src = &before[(y - dy) * w..(y - dy + 1) * w];
            shifted_min(row, src, dx);
        }
        for x in 0..w {
            let mut v = row[x];
            for &(dx, _) in forward.iter().filter(|o| o.1 == 0) {
                let dx = dx as usize;
                if dx <= x {
                    v = v.min(row[x - dx].saturating_add(1));
                }
            }
            row[x] = v;
        }
    }
    // Backward pass: sources p + b below or to the right (b in the forward set).
    for y in (0..h).rev() {
        let (head, after) = d.split_at_mut((y + 1) * w);
        let row = &mut head[y * w..];
        for &(dx, dy) in backward.iter().filter(|o| o.1 < 0) {
            let dy = (-dy) as usize;
            if y + dy >= h {
                continue;
            }
            let src = &after[(dy - 1) * w..dy * w];
            shifted_min(row, src, dx);
        }
        for x in (0..w).rev() {
            let mut v = row[x];
            for &(dx, _) in backward.iter().filter(|o| o.1 == 0) {
                let dx = (-dx) as usize;
                if x + dx < w {
                    v = v.min(row[x + dx].saturating_add(1));
                }
            }
            row[x] = v;
        }
    }
    d
}

/// `row[x] = min(row[x], src[x − dx] + 1)` wherever `x − dx` is in the row.
fn shifted_min(row: &mut [u8], src: &[u8], dx: isize) {
    let w = row.len() as isize;
    if dx.abs() >= w {
        return;
    }
    let (dst, src) = if dx >= 0 {
        let dx = dx as usize;
        (&mut row[dx..], &src[..src.len() - dx])
    } else {
        let dx = (-dx) as usize;
        let n = row.len();
        (&mut row[..n - dx], &src[dx..])
    };
    for (o, &s) in dst.iter_mut().zip(src) {
        *o = (*o).min(s.saturating_add(1));
    }
}
