//! The land map of any other SE (a matrix): a breadth-first search from the
//! obstacles with the SE's offsets, `O(N·|B|)`.
//!
//! The fallback for SEs with no structure the other kernels rely on: it is
//! exact for every SE, also asymmetric ones and ones without their origin,
//! and it stops at the white level, past which every pixel is white anyway.

use super::seeds;
use mmpipe_plugin_api::{ImageView, StructuringElement};

/// Breadth-first search from the obstacles with the SE's offsets (an
/// obstacle at q covers q + b), level by level, up to `stop`.
pub(super) fn bfs(map: &ImageView<'_, u8>, se: &StructuringElement, wall: bool, stop: u32) -> Vec<u8> {
    let (w, h) = (map.width(), map.height());
    let mut d = seeds(map, se, wall);
    let offs: Vec<(isize, isize)> = se.offsets().into_iter().filter(|&o| o != (0, 0)).collect();
    let mut current: Vec<u32> = Vec::new();
    let mut next: Vec<u32> = Vec::new();
    for (i, &v) in d.iter().enumerate() {
        match v {
            0 => current.push(i as u32),
            1 => next.push(i as u32),
            _ => {}
        }
    }
    let mut level: u32 = 0;
    while level + 1 < stop.min(255) && !(current.is_empty() && next.is_empty()) {
        let new_level = (level + 1) as u8;
        for &q in &current {
            let (qx, qy) = ((q as usize % w) as isize, (q as usize / w) as isize);
            for &(dx, dy) in &offs {
                let (px, py) = (qx + dx, qy + dy);
                if px < 0 || py < 0 || px >= w as isize || py >= h as isize {
                    continue;
                }
                let p = py as usize * w + px as usize;
                if d[p] == u8::MAX {
                    d[p] = new_level;
                    next.push(p as u32);
                }
            }
        }
        std::mem::swap(&mut current, &mut next);
        next.clear();
        level += 1;
    }
    d
}
