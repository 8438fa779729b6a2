//! The land map (paper, Table 1 and Table 3 step 5).
//!
//! The paper builds the land map by dilating the obstacles again and again
//! with a structuring element B and painting the pixels each dilation newly
//! covers a little lighter: a free pixel first covered at iteration k gets
//! grey level `min(255, k·step)`, pixels never covered within the iteration
//! limit stay white (255), obstacles stay black (0). Done literally that is
//! one full-image dilation per iteration, O(N·|B|·K) for K iterations, and K
//! grows with the size of the free space (a 4096² map needs hundreds).
//!
//! The iteration count is a distance: k is the smallest number of moves by
//! vectors of B that reach the pixel from an obstacle, the distance in the
//! gauge of B. So this module computes it directly, in time independent of
//! K:
//!
//! * `square:n`, `rect:WxH` (chessboard distance, anisotropic for
//!   rectangles: `k = max(⌈|dx|/rx⌉, ⌈|dy|/ry⌉)` with `rx = W/2`,
//!   `ry = H/2`) and `cross:n` (city-block in steps of `r = n/2`:
//!   `k = ⌈|dx|/r⌉ + ⌈|dy|/r⌉`): separable. A row pass gives each pixel the
//!   distance to the nearest obstacle of its row (by doubling: jumps of 1,
//!   2, 4, ... pixels, a few vectorized passes, as only distances below the
//!   white level matter), then one forward and one backward pass over the
//!   rows apply `min(own, 1 + window-min of the previous ry rows)`, which
//!   vectorizes along the row. Exact because every shortest decomposition
//!   of a displacement into SE moves can be reordered as its horizontal
//!   moves first, then monotone moves up (or down), staying inside the
//!   bounding box of its endpoints; O(N·ry) for any iteration count, and
//!   the grey levels are painted during the last pass;
//! * `disk:r`: a two-pass raster propagation with the SE's own offsets,
//!   O(N·|B|). Exact because the lattice points of a disk are a lattice
//!   polygon and lattice polygons have the integer decomposition property,
//!   so every point of k·B is a sum of k offsets of B lying in one quadrant
//!   — a monotone path that the forward/backward raster order captures;
//! * any other matrix: a breadth-first search from the obstacles with the
//!   SE's offsets, O(N·|B|), exact for every SE (also asymmetric ones and
//!   ones without their origin).
//!
//! [`literal`] is the literal iterated dilation, kept as the reference the
//! tests compare every fast path with, pixel for pixel.
//!
//! Conventions. Dilation follows the morphology plugin:
//! `δ_B(X)(p) = max_b X(p − b)`, so an obstacle at `q` covers `q + b`.
//! Coverage is cumulative: C₀ = the obstacles, `C_k = C_{k−1} ∪ δ_B(C_{k−1})`
//! (this only matters for a matrix SE without its origin). Edge `free`:
//! pixels outside the image are ignored, as at any dilation border;
//! `obstacle`: everything outside the image is an obstacle (the border is a
//! wall). Levels are stored saturated at 255 in u8.

use mmpipe_plugin_api::parallel::{for_each_chunk, Parallel};
use mmpipe_plugin_api::{
    param_enum, params, AnyImage, Image, ImageView, OpError, OpSchema, Operator, PixelFormat, PortSpec,
    RunContext, SeShape, StructuringElement,
};

param_enum! {
    /// What lies outside the image.
    pub enum Edge {
        /// Outside is ignored (as at any dilation border).
        Free = "free",
        /// Outside is an obstacle: the image border counts as a wall.
        Obstacle = "obstacle",
    }
}

/// Land-map options besides the SE.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Options {
    /// Grey-level increment per iteration (≥ 1).
    pub step: u32,
    /// Iteration limit; 0 = until nothing changes.
    pub iterations: u32,
    /// What lies outside the image.
    pub edge: Edge,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            step: 8,
            iterations: 0,
            edge: Edge::Free,
        }
    }
}

/// The grey level of each iteration count: `lut[0] = 0` (obstacles),
/// `lut[k] = min(255, k·step)` for `k ≤ iterations` (or any k without a
/// limit), 255 beyond the limit. `lut[255]` is 255 in every case, so levels
/// saturated at 255 ("255 or more, or never") map to white.
pub fn level_lut(step: u32, iterations: u32) -> [u8; 256] {
    let mut lut = [255u8; 256];
    lut[0] = 0;
    for (k, v) in lut.iter_mut().enumerate().skip(1) {
        let k = k as u32;
        *v = if iterations > 0 && k > iterations {
            255
        } else {
            (k.saturating_mul(step.max(1))).min(255) as u8
        };
    }
    lut
}

/// The smallest iteration count whose grey level is white under `opts`:
/// every level from here on maps to 255, so kernels may stop there.
pub fn white_level(opts: &Options) -> u32 {
    let white = 255u32.div_ceil(opts.step.max(1));
    let limit = if opts.iterations > 0 {
        white.min(opts.iterations.saturating_add(1))
    } else {
        white
    };
    limit.clamp(1, 255)
}

/// The grey levels as arithmetic: equal to [`level_lut`] (see its test),
/// but vectorizable where a table lookup is not. Below the white level
/// `k·step < 255`, so the u8 product cannot wrap.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Paint {
    white: u8,
    step: u8,
}

impl Paint {
    fn new(opts: &Options) -> Self {
        Paint {
            white: white_level(opts) as u8,
            step: opts.step.clamp(1, 255) as u8,
        }
    }

    #[inline]
    fn apply(self, k: u8) -> u8 {
        if k >= self.white {
            255
        } else {
            k.wrapping_mul(self.step)
        }
    }

    fn row(self, row: &mut [u8]) {
        for v in row.iter_mut() {
            *v = self.apply(*v);
        }
    }
}

/// The land map of a binary map (0 = obstacle, non-zero = free), by the
/// fast exact kernels. Equals [`literal`] pixel for pixel.
pub fn landmap(
    map: &ImageView<'_, u8>,
    se: &StructuringElement,
    opts: &Options,
    par: &dyn Parallel,
) -> Result<Image<u8>, OpError> {
    let (w, h) = (map.width(), map.height());
    let paint = Paint::new(opts);
    let (mut d, mapped) = compute(map, se, opts, Some(paint), par)?;
    if !mapped {
        for_each_chunk(par, &mut d, w.max(1) * band_rows(w), |_, band| paint.row(band))?;
    }
    Ok(Image::from_vec(w, h, d))
}

/// Rows per parallel band: about 64 KiB of pixels, fixed by the width.
fn band_rows(width: usize) -> usize {
    (65536 / width.max(1)).clamp(1, 256)
}

/// Iteration counts, packed row-major: 0 on obstacles, the first
/// iteration covering each free pixel when that is below
/// [`white_level`]`(opts)`, and some value ≥ it (255 for "never") for the
/// rest — every such pixel is white in the land map.
pub fn levels(
    map: &ImageView<'_, u8>,
    se: &StructuringElement,
    opts: &Options,
    par: &dyn Parallel,
) -> Result<Vec<u8>, OpError> {
    Ok(compute(map, se, opts, None, par)?.0)
}

/// Levels, with `paint` applied when the kernel could fuse it into its last
/// pass (the flag says whether it did).
fn compute(
    map: &ImageView<'_, u8>,
    se: &StructuringElement,
    opts: &Options,
    paint: Option<Paint>,
    par: &dyn Parallel,
) -> Result<(Vec<u8>, bool), OpError> {
    let (w, h) = (map.width(), map.height());
    if w == 0 || h == 0 {
        return Ok((Vec::new(), true));
    }
    let wall = opts.edge == Edge::Obstacle;
    let cap = white_level(opts);
    let plain = |d| Ok((d, false));
    match *se.shape() {
        SeShape::Rect { width, height } => {
            separable(map, width / 2, height / 2, width / 2, wall, cap, paint, par)
        }
        SeShape::Cross { n } => separable(map, n / 2, n / 2, 0, wall, cap, paint, par),
        SeShape::Disk { .. } => plain(two_pass(map, se, wall)),
        SeShape::Matrix => plain(bfs(map, se, wall, cap)),
    }
}

/// Separable kernel for rectangles and crosses: a row pass giving
/// `⌈a/hreach⌉` (a = distance to the nearest obstacle in the row), then
/// forward and backward passes over rows, reaching `vreach` rows back with a
/// horizontal window of radius `window` (rx for rectangles, 0 for crosses).
/// Levels below `cap` are exact.
#[allow(clippy::too_many_arguments)]
fn separable(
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

/// Initial levels: 0 on obstacles, 1 on pixels an outside obstacle covers
/// (wall border), 255 elsewhere.
fn seeds(map: &ImageView<'_, u8>, se: &StructuringElement, wall: bool) -> Vec<u8> {
    let (w, h) = (map.width(), map.height());
    let mut d = Vec::with_capacity(w * h);
    for row in map.rows() {
        d.extend(row.iter().map(|&v| if v == 0 { 0u8 } else { u8::MAX }));
    }
    if wall {
        // p − b lies outside for some b ⟺ x < max dx, x ≥ W + min dx, or
        // the same in y.
        let offs = se.offsets();
        let max_dx = offs.iter().map(|o| o.0).max().unwrap_or(0);
        let min_dx = offs.iter().map(|o| o.0).min().unwrap_or(0);
        let max_dy = offs.iter().map(|o| o.1).max().unwrap_or(0);
        let min_dy = offs.iter().map(|o| o.1).min().unwrap_or(0);
        for y in 0..h {
            let yi = y as isize;
            let row_hit = yi < max_dy || yi - min_dy >= h as isize;
            for x in 0..w {
                let xi = x as isize;
                if row_hit || xi < max_dx || xi - min_dx >= w as isize {
                    let v = &mut d[y * w + x];
                    *v = (*v).min(1);
                }
            }
        }
    }
    d
}

/// Two raster passes with the SE's offsets (exact for disks, see the
/// module docs): forward with the offsets b whose source `p − b` precedes
/// `p` in raster order, backward with the others.
fn two_pass(map: &ImageView<'_, u8>, se: &StructuringElement, wall: bool) -> Vec<u8> {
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

/// Breadth-first search from the obstacles with the SE's offsets (an
/// obstacle at q covers q + b), level by level, up to `stop`.
fn bfs(map: &ImageView<'_, u8>, se: &StructuringElement, wall: bool, stop: u32) -> Vec<u8> {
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

params! {
    /// Parameters of `landmap`.
    #[derive(Debug, Clone)]
    pub struct LandmapParams {
        /// Structuring element the obstacles are dilated by: square:n, rect:WxH, cross:n (odd),
        /// disk:r or a 0/1 matrix with odd sides
        pub se: StructuringElement = "square:3",
        /// Grey-level increment per dilation: a pixel covered at iteration k gets min(255, k*step)
        #[param(at_least(1), unit("grey level"))]
        pub step: u8 = 8,
        /// Number of dilations; 0 = until nothing changes ("until white"). Pixels not covered
        /// within the limit get 255
        pub iterations: u64 = 0,
        /// Outside the image: "free" = ignored, as at any dilation border; "obstacle" = the image
        /// border is a wall
        pub edge: Edge = Edge::Free,
    }
}

/// `landmap`: the land map of a binary map (Table 1, Table 3 step 5).
#[derive(Debug, Clone, Copy, Default)]
pub struct Landmap;

impl Operator for Landmap {
    type Params = LandmapParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "landmap",
            "Land map (Table 1, Table 3 step 5): grey level rising with the number of dilations of the obstacles needed to reach each pixel",
        )
        .description(
            "Obstacles (0 in the binary map) are dilated again and again by the structuring element; a \
             free pixel first covered at iteration k gets grey level min(255, k*step), pixels never \
             covered within the iteration limit get 255 and obstacles stay 0 (Table 1; Table 3 step 5). \
             White means far from obstacles: the safest places for a robot. Computed exactly, in time \
             independent of the number of iterations, as a distance transform in the SE's own metric \
             (chessboard for squares, anisotropic chessboard for rect:WxH, city block in steps of n/2 for \
             cross:n, the disk's polygonal gauge for disk:r, breadth-first search for any matrix); equal \
             pixel for pixel to the literal iterated dilation. Dilation covers q + b from an obstacle at q \
             (the morphology plugin's convention) and coverage is cumulative.",
        )
        .input(
            PortSpec::image("map", &[PixelFormat::Gray8])
                .doc("Binary map, gray8: 0 = obstacle, any non-zero value = free"),
        )
        .output(
            PortSpec::image("image", &[PixelFormat::Gray8])
                .same_size_as("map")
                .doc("Land map, gray8: 0 on obstacles, min(255, k*step) where iteration k first covers the pixel, 255 if never"),
        )
    }

    fn run(&self, ctx: &RunContext<'_>, p: &LandmapParams) -> Result<(), OpError> {
        let map = match ctx.image("map")? {
            AnyImage::Gray8(v) => v,
            other => return Err(OpError::unsupported_format("map", other.format())),
        };
        let opts = Options {
            step: u32::from(p.step),
            // Beyond u32::MAX dilations every pixel is long settled.
            iterations: u32::try_from(p.iterations).unwrap_or(u32::MAX),
            edge: p.edge,
        };
        let result = landmap(&map, &p.se, &opts, ctx)?;
        let mut out = ctx.alloc_for_overwrite::<u8>("image", map.width(), map.height())?;
        let w = map.width();
        out.par_rows(ctx, |y, row| {
            row.copy_from_slice(&result.pixels()[y * w..(y + 1) * w])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmpipe_plugin_api::parallel::{Serial, Threads};
    use mmpipe_plugin_api::testing;
    use mmpipe_plugin_api::Value;
    use proptest::prelude::*;

    fn se(s: &str) -> StructuringElement {
        StructuringElement::parse(&Value::Str(s.into())).unwrap()
    }

    fn map_from(rows: &[&str]) -> Image<u8> {
        let w = rows[0].len();
        let data = rows
            .iter()
            .flat_map(|r| r.bytes().map(|c| if c == b'#' { 0 } else { 255 }))
            .collect();
        Image::from_vec(w, rows.len(), data)
    }

    #[test]
    fn paint_equals_the_table() {
        for step in 1..=255 {
            for iterations in [0, 1, 2, 3, 7, 31, 32, 33, 100, 254, 255, 256, 1000] {
                let opts = Options {
                    step,
                    iterations,
                    edge: Edge::Free,
                };
                let (lut, paint) = (level_lut(step, iterations), Paint::new(&opts));
                for k in 0..=255u8 {
                    assert_eq!(
                        paint.apply(k),
                        lut[k as usize],
                        "step {step}, iterations {iterations}, k {k}"
                    );
                }
            }
        }
    }

    #[test]
    fn single_obstacle_square() {
        let map = map_from(&[".....", ".....", "..#..", ".....", "....."]);
        let out = landmap(&map.view(), &se("square:3"), &Options::default(), &Serial).unwrap();
        #[rustfmt::skip]
        assert_eq!(out.pixels(), &[
            16, 16, 16, 16, 16,
            16, 8, 8, 8, 16,
            16, 8, 0, 8, 16,
            16, 8, 8, 8, 16,
            16, 16, 16, 16, 16,
        ]);
    }

    #[test]
    fn cross_is_city_block_and_walls_count() {
        let map = map_from(&["...", "...", "..."]);
        let opts = Options {
            step: 10,
            iterations: 0,
            edge: Edge::Obstacle,
        };
        let out = landmap(&map.view(), &se("cross:3"), &opts, &Serial).unwrap();
        assert_eq!(out.pixels(), &[10, 10, 10, 10, 20, 10, 10, 10, 10]);
        // No obstacle and a free border: nothing is ever covered.
        let free = Options {
            edge: Edge::Free,
            ..opts
        };
        let out = landmap(&map.view(), &se("cross:3"), &free, &Serial).unwrap();
        assert!(out.pixels().iter().all(|&v| v == 255));
    }

    #[test]
    fn iteration_limit_leaves_the_rest_white() {
        let map = map_from(&["#......"]);
        let opts = Options {
            step: 10,
            iterations: 2,
            edge: Edge::Free,
        };
        let out = landmap(&map.view(), &se("square:3"), &opts, &Serial).unwrap();
        assert_eq!(out.pixels(), &[0, 10, 20, 255, 255, 255, 255]);
        assert_eq!(out, literal(&map.view(), &se("square:3"), &opts));
    }

    #[test]
    fn rect_is_anisotropic() {
        // rect:5x3: two columns but only one row per dilation.
        let map = map_from(&["#....", ".....", ".....", "....."]);
        let opts = Options {
            step: 1,
            ..Options::default()
        };
        let out = landmap(&map.view(), &se("rect:5x3"), &opts, &Serial).unwrap();
        #[rustfmt::skip]
        assert_eq!(out.pixels(), &[
            0, 1, 1, 2, 2,
            1, 1, 1, 2, 2,
            2, 2, 2, 2, 2,
            3, 3, 3, 3, 3,
        ]);
    }

    #[test]
    fn operator_runs_through_the_harness() {
        let map = map_from(&["#...", "....", "...#"]);
        let out = testing::run(
            &Landmap,
            &[("map", map.clone().into())],
            &[("step", Value::Int(100)), ("edge", "obstacle".into())],
        )
        .unwrap();
        let img = out.image("image").as_gray8().unwrap();
        assert_eq!(
            img.pixels(),
            &[0, 100, 100, 100, 100, 100, 100, 100, 100, 100, 100, 0]
        );
        let e = testing::run(&Landmap, &[("map", map.into())], &[("edge", "lava".into())]).unwrap_err();
        assert!(e.message.contains("edge"));
    }

    #[test]
    fn thread_count_does_not_matter() {
        let map = Image::from_fn(300, 200, |x, y| if (x * 7 + y * 13) % 37 == 0 { 0 } else { 255 });
        let a = landmap(&map.view(), &se("square:3"), &Options::default(), &Serial).unwrap();
        let b = landmap(
            &map.view(),
            &se("square:3"),
            &Options::default(),
            &Threads::new(3),
        )
        .unwrap();
        assert_eq!(a, b);
    }

    /// A random symmetric 0/1 matrix with odd sides (origin not forced).
    fn symmetric_matrix() -> impl Strategy<Value = StructuringElement> {
        (0usize..3, 0usize..3, proptest::collection::vec(any::<bool>(), 25)).prop_filter_map(
            "needs a 1",
            |(hw, hh, bits)| {
                let (w, h) = (2 * hw + 1, 2 * hh + 1);
                let mut mask = vec![false; w * h];
                for i in 0..w * h {
                    let j = w * h - 1 - i;
                    let v = bits[i.min(j) % 25];
                    mask[i] = v;
                    mask[j] = v;
                }
                StructuringElement::from_mask(w, h, mask).ok()
            },
        )
    }

    /// Any 0/1 matrix, also asymmetric and without its origin.
    fn any_matrix() -> impl Strategy<Value = StructuringElement> {
        (0usize..2, 0usize..2, proptest::collection::vec(any::<bool>(), 25)).prop_filter_map(
            "needs a 1",
            |(hw, hh, bits)| {
                let (w, h) = (2 * hw + 1, 2 * hh + 1);
                StructuringElement::from_mask(w, h, bits[..w * h].to_vec()).ok()
            },
        )
    }

    fn named_se() -> impl Strategy<Value = StructuringElement> {
        prop_oneof![
            (0usize..4).prop_map(|r| se(&format!("square:{}", 2 * r + 1))),
            (0usize..4, 0usize..4).prop_map(|(a, b)| se(&format!("rect:{}x{}", 2 * a + 1, 2 * b + 1))),
            (0usize..4).prop_map(|r| se(&format!("cross:{}", 2 * r + 1))),
            (0usize..5).prop_map(|r| se(&format!("disk:{r}"))),
        ]
    }

    fn random_map() -> impl Strategy<Value = Image<u8>> {
        (1usize..24, 1usize..24, 0u32..40, any::<u64>())
            .prop_map(|(w, h, density, seed)| crate::testutil::random_map(w, h, density, seed))
    }

    fn options() -> impl Strategy<Value = Options> {
        (1u32..40, prop_oneof![Just(0u32), 1u32..8], any::<bool>()).prop_map(|(step, iterations, wall)| {
            Options {
                step,
                iterations,
                edge: if wall { Edge::Obstacle } else { Edge::Free },
            }
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]

        #[test]
        fn fast_equals_literal_named(map in random_map(), se in named_se(), opts in options()) {
            let fast = landmap(&map.view(), &se, &opts, &Serial).unwrap();
            prop_assert_eq!(fast, literal(&map.view(), &se, &opts));
        }

        #[test]
        fn fast_equals_literal_symmetric_matrix(map in random_map(), se in symmetric_matrix(), opts in options()) {
            let fast = landmap(&map.view(), &se, &opts, &Serial).unwrap();
            prop_assert_eq!(fast, literal(&map.view(), &se, &opts));
        }

        #[test]
        fn fast_equals_literal_any_matrix(map in random_map(), se in any_matrix(), opts in options()) {
            let fast = landmap(&map.view(), &se, &opts, &Serial).unwrap();
            prop_assert_eq!(fast, literal(&map.view(), &se, &opts));
        }

        #[test]
        fn long_rows_use_every_doubling_round(
            w in 1usize..400,
            h in 1usize..4,
            density in 0u32..3,
            seed in any::<u64>(),
            se in named_se(),
            step in 1u32..3,
            wall in any::<bool>(),
        ) {
            let map = crate::testutil::random_map(w, h, density, seed);
            let opts = Options { step, iterations: 0, edge: if wall { Edge::Obstacle } else { Edge::Free } };
            let fast = landmap(&map.view(), &se, &opts, &Serial).unwrap();
            prop_assert_eq!(fast, literal(&map.view(), &se, &opts));
        }

        #[test]
        fn step_one_keeps_large_counts(map in random_map(), se in named_se(), wall in any::<bool>()) {
            // step 1: every count up to 255 is visible.
            let opts = Options { step: 1, iterations: 0, edge: if wall { Edge::Obstacle } else { Edge::Free } };
            let fast = landmap(&map.view(), &se, &opts, &Serial).unwrap();
            prop_assert_eq!(fast, literal(&map.view(), &se, &opts));
        }
    }
}
