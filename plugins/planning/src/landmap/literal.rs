//! The literal land-map algorithm of the paper's Table 1 ([`literal`]): one
//! full-image dilation per iteration.
//!
//! `O(N·|B|·K)` for `K` iterations, far too slow for real maps; it is kept
//! because it is the definition, written as the paper states it, so that
//! the tests can compare every fast kernel with it pixel for pixel.

use super::{Edge, Options};
use mmpipe_plugin_api::{Image, ImageView, StructuringElement};

/// The literal land-map algorithm of Table 1: dilate the covered set by B
/// (cumulatively, see the module docs) until nothing changes or the
/// iteration limit is hit, painting each newly covered pixel
/// `min(255, k·step)`. It stops early once `k·step ≥ 255`, when every later
/// pixel would be white anyway. O(N·|B|·K): the reference for tests.
pub fn literal(map: &ImageView<'_, u8>, se: &StructuringElement, opts: &Options) -> Image<u8> {
    let (w, h) = (map.width(), map.height());
    let mut covered: Vec<bool> = map.rows().flat_map(|r| r.iter().map(|&v| v == 0)).collect();
    let mut out: Vec<u8> = covered.iter().map(|&c| if c { 0 } else { 255 }).collect();
    let offs = se.offsets();
    let wall = opts.edge == Edge::Obstacle;
    let mut k: u32 = 0;
    loop {
        k += 1;
        if opts.iterations > 0 && k > opts.iterations {
            break;
        }
        let mut newly = Vec::new();
        for y in 0..h {
            for x in 0..w {
                if covered[y * w + x] {
                    continue;
                }
                let hit = offs.iter().any(|&(dx, dy)| {
                    let (qx, qy) = (x as isize - dx, y as isize - dy);
                    if qx < 0 || qy < 0 || qx >= w as isize || qy >= h as isize {
                        wall
                    } else {
                        covered[qy as usize * w + qx as usize]
                    }
                });
                if hit {
                    newly.push(y * w + x);
                }
            }
        }
        if newly.is_empty() {
            break;
        }
        let value = k.saturating_mul(opts.step).min(255) as u8;
        for &p in &newly {
            covered[p] = true;
            out[p] = value;
        }
        if value == 255 {
            break;
        }
    }
    Image::from_vec(w, h, out)
}
