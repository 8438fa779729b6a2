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
//! [`literal`](fn@literal) is the literal iterated dilation, kept as the
//! reference the tests compare every fast path with, pixel for pixel.
//!
//! Each algorithm is a module of its own (`landmap/separable.rs`,
//! `landmap/raster.rs`, `landmap/bfs.rs`, and the reference
//! `landmap/literal.rs`), so that each can be read against its exactness
//! argument above; this file keeps what they share (the options, the grey
//! levels, the seeds), the choice of kernel by SE shape, and the operator.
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

mod bfs;
mod literal;
mod raster;
mod separable;

use bfs::bfs;
pub use literal::literal;
use raster::two_pass;
use separable::separable;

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
/// fast exact kernels. Equals [`literal`](fn@literal) pixel for pixel.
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
