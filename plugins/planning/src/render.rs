//! Pictures for people: a path over its land map (Figs. 3 and 5) and a 3-D
//! view of a land map (Fig. 2).
//!
//! Pipeline edges carry only grey images, so both renderings are gray8 and
//! use brightness and line style instead of colour:
//!
//! * `render_path` dims the land map (to `dim`·L, by default half
//!   brightness) so that the path, drawn in white, stands out; the origin is
//!   a hollow square, the goal an ×. A path that reached its goal is drawn
//!   solid; any other status (`stuck`, `max_steps`, `edge`, `no_path`) is
//!   drawn dashed (4 pixels on, 4 off), so a failed plan is recognisable
//!   at a glance. The goal is the path table's `goal` entry when the
//!   planner recorded one, else the last point (hill climbing's end).
//! * `render_3d` draws the land map as a height field (height = L·`scale`
//!   map pixels) in an isometric view from the south-east, with the
//!   painter's algorithm (cells back to front, each a top face and the
//!   front side of its column), shaded by height and by a light from the
//!   north-west, fitted into the requested size. White regions of the land
//!   map are the high, safe plateaus, as in the paper's Fig. 2.

use crate::path::parse_path;
use crate::weighted::gray8;
use mmpipe_plugin_api::{
    params, Image, ImageView, OpError, OpSchema, Operator, PixelFormat, PortSpec, RunContext,
};

/// Draws `path` over `land` (see the module docs).
pub fn draw_path(
    land: &ImageView<'_, u8>,
    points: &[(usize, usize)],
    goal: Option<(usize, usize)>,
    solid: bool,
    dim: f64,
    marker: usize,
) -> Image<u8> {
    let (w, h) = (land.width(), land.height());
    let mut out = Image::from_fn(w, h, |x, y| {
        (f64::from(land.get(x, y)) * dim).round().clamp(0.0, 255.0) as u8
    });
    let px = out.pixels_mut();
    let mut put = |x: i64, y: i64| {
        if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
            px[y as usize * w + x as usize] = 255;
        }
    };
    for (i, &(x, y)) in points.iter().enumerate() {
        if solid || (i / 4) % 2 == 0 {
            put(x as i64, y as i64);
        }
    }
    let m = marker as i64;
    if let Some(&(x, y)) = points.first() {
        let (x, y) = (x as i64, y as i64);
        for d in -m..=m {
            put(x + d, y - m);
            put(x + d, y + m);
            put(x - m, y + d);
            put(x + m, y + d);
        }
    }
    if let Some((x, y)) = goal.or(points.last().copied()) {
        let (x, y) = (x as i64, y as i64);
        for d in -m..=m {
            put(x + d, y + d);
            put(x + d, y - d);
        }
    }
    out
}

params! {
    /// Parameters of `render_path`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct RenderPathParams {
        /// Brightness of the land map under the path: each pixel becomes round(dim*L)
        #[param(range(0.0, 1.0))]
        pub dim: f64 = 0.5,
        /// Half-size of the origin square and the goal cross
        #[param(at_most(64), unit("px"))]
        pub marker: usize = 3,
    }
}

/// `render_path`: a path over its land map (Figs. 3, 5).
#[derive(Debug, Clone, Copy, Default)]
pub struct RenderPath;

impl Operator for RenderPath {
    type Params = RenderPathParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "render_path",
            "Draws a planned path over its land map: white path, square at the origin, cross at the goal (Figs. 3, 5)",
        )
        .description(
            "Writes the land map dimmed to dim*L with the path's pixels in white (255), a hollow square of \
             half-size `marker` around the origin and an x of the same size at the goal (the path's `goal` \
             entry, else its last point). Status \"reached\" is drawn solid; any other status (stuck, \
             max_steps, edge, no_path) dashed, 4 path pixels on and 4 off. gray8, the land map's size.",
        )
        .input(PortSpec::image("landmap", &[PixelFormat::Gray8]).doc("Land map the path was planned on (gray8)"))
        .input(PortSpec::path("path").doc("Path table from a planner (`weighted_planner`, `hill_climb`, `astar`)"))
        .output(
            PortSpec::image("image", &[PixelFormat::Gray8])
                .doc("Rendering, gray8: dimmed land map, white path (dashed unless reached), origin square, goal cross"),
        )
    }

    fn run(&self, ctx: &RunContext<'_>, p: &RenderPathParams) -> Result<(), OpError> {
        let land = gray8(ctx, "landmap")?;
        let path = parse_path(&ctx.data("path")?)
            .map_err(|e| OpError::invalid_input(format!("input `path`: {e}")))?;
        let (w, h) = (land.width(), land.height());
        let inside = |(x, y): (i64, i64), what: &str| -> Result<(usize, usize), OpError> {
            if x < 0 || y < 0 || x as u64 >= w as u64 || y as u64 >= h as u64 {
                return Err(OpError::invalid_input(format!(
                    "{what} [{x}, {y}] of the path is outside the {w}x{h} land map"
                )));
            }
            Ok((x as usize, y as usize))
        };
        let points = path
            .points
            .iter()
            .enumerate()
            .map(|(i, &p)| inside(p, &format!("point {i}")))
            .collect::<Result<Vec<_>, _>>()?;
        let goal = path.goal.map(|g| inside(g, "goal")).transpose()?;
        let img = draw_path(&land, &points, goal, path.status == "reached", p.dim, p.marker);
        let mut out = ctx.alloc::<u8>("image", w, h)?;
        out.par_rows(ctx, |y, row| {
            row.copy_from_slice(&img.pixels()[y * w..(y + 1) * w])
        })
    }
}

/// The isometric projection of a land map into an `out_w × out_h` image:
/// where each cell's top face and column front land on screen.
struct Projection<'a> {
    land: &'a ImageView<'a, u8>,
    scale: f64,
    cos: f64,
    sin: f64,
    k: f64,
    ox: f64,
    oy: f64,
    cell_w: i64,
    cell_h: i64,
}

/// What one cell paints in each of its `cell_w` screen columns: its top
/// face over rows `top.0..top.1` in grey `top.2`, and the front of its
/// column below that, when it has one.
struct Cell {
    top: (i64, i64, u8),
    side: Option<(i64, i64, u8)>,
}

impl<'a> Projection<'a> {
    fn new(land: &'a ImageView<'a, u8>, scale: f64, out_w: usize, out_h: usize) -> Self {
        let (w, h) = (land.width(), land.height());
        let (cos, sin) = (30f64.to_radians().cos(), 0.5);
        let top = 255.0 * scale;
        let (umin, umax) = (-((h - 1) as f64) * cos, (w - 1) as f64 * cos);
        let (vmin, vmax) = (-top, (w + h - 2) as f64 * sin);
        let margin = 4.0f64.min(out_w as f64 / 8.0).min(out_h as f64 / 8.0);
        let k = ((out_w as f64 - 2.0 * margin) / (umax - umin + 2.0 * cos))
            .min((out_h as f64 - 2.0 * margin) / (vmax - vmin + 1.0))
            .max(1e-6);
        Projection {
            land,
            scale,
            cos,
            sin,
            k,
            ox: margin - (umin - cos) * k,
            oy: margin - vmin * k,
            cell_w: (2.0 * cos * k).ceil().max(1.0) as i64,
            cell_h: k.ceil().max(1.0) as i64,
        }
    }

    #[cfg(test)]
    fn at(&self, x: usize, y: usize) -> f64 {
        let (w, h) = (self.land.width(), self.land.height());
        f64::from(self.land.get(x.min(w - 1), y.min(h - 1)))
    }

    /// One cell's left screen column and what it paints, computed on its
    /// own (the reference for [`Projection::table`]).
    #[cfg(test)]
    fn cell(&self, x: usize, y: usize) -> (i64, Cell) {
        let l = self.at(x, y);
        // Light from the north-west: brighter where the surface rises
        // towards the viewer.
        let slope = (self.at(x.saturating_sub(1), y) - self.at(x + 1, y) + self.at(x, y.saturating_sub(1))
            - self.at(x, y + 1))
            * self.scale;
        let shade = if l == 0.0 {
            40.0
        } else {
            (70.0 + 185.0 * l / 255.0 - 6.0 * slope).clamp(50.0, 255.0)
        };
        let u = (x as f64 - y as f64) * self.cos;
        let v_ground = (x + y) as f64 * self.sin;
        let sx = (self.ox + u * self.k - self.cell_w as f64 / 2.0).round() as i64;
        let sy_top = (self.oy + (v_ground - l * self.scale) * self.k).round() as i64;
        let sy_ground = (self.oy + v_ground * self.k).round() as i64;
        let cell = Cell {
            top: (sy_top, sy_top + self.cell_h, shade as u8),
            side: (sy_ground > sy_top).then(|| {
                (
                    sy_top + self.cell_h,
                    sy_ground + self.cell_h,
                    (shade * 0.55) as u8,
                )
            }),
        };
        (sx, cell)
    }

    /// Every cell's greys and top row (what [`Projection::cell`] computes
    /// for one cell, with the same arithmetic), stored diagonal by diagonal
    /// (`x − y` constant), the order [`draw_3d`] reads them in; with each
    /// diagonal's left column and each anti-diagonal's ground row, which
    /// depend on `x − y` and `x + y` alone.
    fn table(
        &self,
        par: &(impl mmpipe_plugin_api::parallel::Parallel + ?Sized),
    ) -> Result<CellTable, OpError> {
        let (w, h) = (self.land.width(), self.land.height());
        let diagonals = w + h - 1;
        // x − y = d − (h − 1): x from max(0, e) to min(w − 1, h − 1 + e).
        let e_of = |d: usize| d as i64 - (h as i64 - 1);
        let first: Vec<usize> = (0..diagonals).map(|d| e_of(d).max(0) as usize).collect();
        let mut start = Vec::with_capacity(diagonals + 1);
        let mut total = 0;
        for (d, &x0) in first.iter().enumerate() {
            start.push(total);
            let last = (h as i64 - 1 + e_of(d)).min(w as i64 - 1) as usize;
            total += last + 1 - x0;
        }
        start.push(total);
        let at = |x: usize, y: usize| f64::from(self.land.row(y)[x]);
        let mut cells = vec![
            Packed {
                top: 0,
                face: 0,
                side: 0
            };
            total
        ];
        mmpipe_plugin_api::parallel::for_each_chunk(par, &mut cells, TABLE_CHUNK, |chunk, out| {
            let mut d = start.partition_point(|&s| s <= chunk * TABLE_CHUNK) - 1;
            for (i, cell) in (chunk * TABLE_CHUNK..).zip(out.iter_mut()) {
                while i >= start[d + 1] {
                    d += 1;
                }
                let e = e_of(d);
                let x = first[d] + (i - start[d]);
                let y = (x as i64 - e) as usize;
                let l = at(x, y);
                let slope = (at(x.saturating_sub(1), y) - at((x + 1).min(w - 1), y)
                    + at(x, y.saturating_sub(1))
                    - at(x, (y + 1).min(h - 1)))
                    * self.scale;
                let shade = if l == 0.0 {
                    40.0
                } else {
                    (70.0 + 185.0 * l / 255.0 - 6.0 * slope).clamp(50.0, 255.0)
                };
                let v_ground = (x + y) as f64 * self.sin;
                *cell = Packed {
                    top: round_i64(self.oy + (v_ground - l * self.scale) * self.k),
                    face: shade as u8,
                    side: (shade * 0.55) as u8,
                };
            }
        })?;
        let sx = (0..diagonals)
            .map(|d| {
                let u = (d as f64 - (h - 1) as f64) * self.cos;
                (self.ox + u * self.k - self.cell_w as f64 / 2.0).round() as i64
            })
            .collect();
        let ground = (0..diagonals)
            .map(|s| (self.oy + s as f64 * self.sin * self.k).round() as i64)
            .collect();
        Ok(CellTable {
            first,
            start,
            cells,
            sx,
            ground,
        })
    }

    /// The cells in painting order, back to front: anti-diagonals
    /// `x + y = s` from the far corner, `x` ascending within each.
    #[cfg(test)]
    fn back_to_front(&self) -> impl Iterator<Item = (usize, usize)> {
        let (w, h) = (self.land.width(), self.land.height());
        (0..(w + h - 1)).flat_map(move |s| (s.saturating_sub(h - 1)..=s.min(w - 1)).map(move |x| (x, s - x)))
    }
}

/// `x.round() as i64` (half away from zero), without the library call
/// `f64::round` compiles to: exact for `|x| < 2^52` — truncate, then step
/// away from zero when the dropped fraction is at least a half (the
/// fraction `x − trunc(x)` is exact) — which every screen coordinate is.
#[inline]
fn round_i64(x: f64) -> i64 {
    let t = x as i64;
    let f = x - t as f64;
    if f >= 0.5 {
        t + 1
    } else if f <= -0.5 {
        t - 1
    } else {
        t
    }
}

/// One cell of [`CellTable`]: its top row and the greys of its face and
/// of its column's front.
#[derive(Clone, Copy)]
struct Packed {
    top: i64,
    face: u8,
    side: u8,
}

/// [`Projection::table`]: the cells of diagonal `d` (`x − y = d − h + 1`)
/// are `cells[start[d]..start[d + 1]]`, from `x = first[d]` on; `sx[d]` is
/// the diagonal's left column, `ground[s]` the ground row of anti-diagonal
/// `x + y = s`.
struct CellTable {
    first: Vec<usize>,
    start: Vec<usize>,
    cells: Vec<Packed>,
    sx: Vec<i64>,
    ground: Vec<i64>,
}

impl CellTable {
    /// The cell of diagonal `d` at column `x`, if the diagonal has one there.
    fn cell(&self, d: usize, x: i64, s: usize, cell_h: i64) -> Option<Cell> {
        let i = self.start[d] + usize::try_from(x).ok()?.checked_sub(self.first[d])?;
        if i >= self.start[d + 1] {
            return None;
        }
        let Packed { top, face, side } = self.cells[i];
        let ground = self.ground[s];
        Some(Cell {
            top: (top, top + cell_h, face),
            side: (ground > top).then_some((top + cell_h, ground + cell_h, side)),
        })
    }
}

/// Cells per task of [`Projection::table`].
const TABLE_CHUNK: usize = 8192;

/// Screen columns per task of [`draw_3d`].
const STRIPE: usize = 32;

/// Renders the land map as an isometric height field (see the module
/// docs) into an `out_w × out_h` image, on `par`.
///
/// The picture is the painter's algorithm's — every cell painted back to
/// front, nearer ones over farther ones (see `draw_3d_painter` in the
/// tests, which this equals pixel for pixel) — computed column by column,
/// front to back: a screen column is crossed only by the cells of the few
/// diagonals `x − y` whose faces are drawn there, taken nearest first; the
/// column remembers which rows a nearer cell has painted, and a cell fills
/// only the rows still free. So every output pixel is written once, instead
/// of once per column front that covers it (tens of times at the default
/// size, where most fronts are hidden), and columns are independent, so
/// bands of them run in parallel.
pub fn draw_3d(
    par: &(impl mmpipe_plugin_api::parallel::Parallel + ?Sized),
    land: &ImageView<'_, u8>,
    scale: f64,
    out_w: usize,
    out_h: usize,
) -> Result<Image<u8>, OpError> {
    if land.width() == 0 || land.height() == 0 || out_w == 0 || out_h == 0 {
        return Ok(Image::new(out_w, out_h));
    }
    let view = Projection::new(land, scale, out_w, out_h);
    let table = view.table(par)?;
    let (w, h) = (land.width() as i64, land.height() as i64);
    // Screen columns, each contiguous, later turned into rows.
    let mut columns = vec![0u8; out_w * out_h];
    mmpipe_plugin_api::parallel::for_each_chunk(par, &mut columns, STRIPE * out_h, |stripe, pixels| {
        let mut runs: Vec<(i64, i64)> = Vec::new();
        for (c, column) in pixels.chunks_mut(out_h).enumerate() {
            let x_screen = (stripe * STRIPE + c) as i64;
            // The diagonals whose cells are drawn in this column (their
            // left columns rise with the diagonal).
            let lo = table.sx.partition_point(|&sx| sx + view.cell_w <= x_screen);
            let hi = table.sx.partition_point(|&sx| sx <= x_screen);
            if lo >= hi {
                continue;
            }
            runs.clear();
            // Nearest first: anti-diagonals `s = x + y` from the front, and
            // within one the larger x (painted later) first. On
            // anti-diagonal `s` only the diagonals whose `x − y` has the
            // parity of `s` hold a cell, every other one.
            let e_of = |d: usize| d as i64 - (h - 1);
            for s in (0..(w + h - 1)).rev() {
                let top = (hi - 1) as i64;
                let first = top - (e_of(hi - 1) - s).rem_euclid(2);
                let mut d = first;
                while d >= lo as i64 {
                    let e = e_of(d as usize);
                    if let Some(cell) = table.cell(d as usize, (s + e) / 2, s as usize, view.cell_h) {
                        if let Some(side) = cell.side {
                            paint_free(column, &mut runs, side);
                        }
                        paint_free(column, &mut runs, cell.top);
                    }
                    d -= 2;
                }
            }
        }
    })?;
    let mut rows = vec![0u8; out_w * out_h];
    for (x, column) in columns.chunks_exact(out_h).enumerate() {
        for (y, &v) in column.iter().enumerate() {
            rows[y * out_w + x] = v;
        }
    }
    Ok(Image::from_vec(out_w, out_h, rows))
}

/// Paints the rows `y0..y1` of a screen column in grey `v` where no nearer
/// cell has painted yet; `runs` are the rows painted so far, as disjoint
/// sorted runs.
#[inline]
fn paint_free(column: &mut [u8], runs: &mut Vec<(i64, i64)>, (y0, y1, v): (i64, i64, u8)) {
    let (y0, y1) = (y0.max(0), y1.min(column.len() as i64));
    if y0 >= y1 {
        return;
    }
    // The common case: the painted rows are one run, which the new rows
    // fall inside (a hidden front) or touch (the run grows).
    if let [(a, b)] = runs[..] {
        if y0 >= a && y1 <= b {
            return;
        }
        if y1 >= a && y0 <= b {
            if y0 < a {
                column[y0 as usize..a.min(y1) as usize].fill(v);
            }
            if y1 > b {
                column[b.max(y0) as usize..y1 as usize].fill(v);
            }
            runs[0] = (a.min(y0), b.max(y1));
            return;
        }
    }
    paint_gaps(column, runs, y0, y1, v);
}

/// [`paint_free`] for any runs: fills the gaps of `y0..y1` between them and
/// merges `y0..y1` in.
#[inline(never)]
fn paint_gaps(column: &mut [u8], runs: &mut Vec<(i64, i64)>, y0: i64, y1: i64, v: u8) {
    let mut fill = |from: i64, to: i64| {
        if from < to {
            column[from as usize..to as usize].fill(v);
        }
    };
    let mut y = y0;
    for &(a, b) in runs.iter() {
        if b <= y {
            continue;
        }
        if a >= y1 {
            break;
        }
        fill(y, a.min(y1));
        y = y.max(b);
        if y >= y1 {
            break;
        }
    }
    fill(y, y1);
    let first = runs.partition_point(|&(_, b)| b < y0);
    let last = runs.partition_point(|&(a, _)| a <= y1);
    let merged = if first < last {
        (runs[first].0.min(y0), runs[last - 1].1.max(y1))
    } else {
        (y0, y1)
    };
    runs.splice(first..last, std::iter::once(merged));
}

params! {
    /// Parameters of `render_3d`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct Render3dParams {
        /// Height of one grey level in map pixels: white (255) stands 255*scale pixels tall
        #[param(above(0.0), at_most(100.0), unit("px per grey level"))]
        pub scale: f64 = 0.25,
        /// Output width
        #[param(range(16, 16384), unit("px"))]
        pub width: usize = 640,
        /// Output height
        #[param(range(16, 16384), unit("px"))]
        pub height: usize = 480,
    }
}

/// `render_3d`: the land map as a 3-D height field (Fig. 2).
#[derive(Debug, Clone, Copy, Default)]
pub struct Render3d;

impl Operator for Render3d {
    type Params = Render3dParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "render_3d",
            "3-D view of a land map as an isometric height field (Fig. 2)",
        )
        .description(
            "Draws the land map as a height field, height = L*scale map pixels, in an isometric view from \
                 the south-east with the painter's algorithm (back to front, each cell a top face and the \
                 front of its column), shaded by height and by a light from the north-west, fitted into \
                 `width` x `height` pixels on black. High (white) regions are the safe plateaus. gray8.",
        )
        .input(PortSpec::image("landmap", &[PixelFormat::Gray8]).doc("Land map to show (gray8)"))
        .output(
            PortSpec::image("image", &[PixelFormat::Gray8]).doc("The rendering, gray8, `width` x `height`"),
        )
    }

    fn run(&self, ctx: &RunContext<'_>, p: &Render3dParams) -> Result<(), OpError> {
        let land = gray8(ctx, "landmap")?;
        let (w, h) = (p.width, p.height);
        let img = draw_3d(ctx, &land, p.scale, w, h)?;
        let mut out = ctx.alloc::<u8>("image", w, h)?;
        out.par_rows(ctx, |y, row| {
            row.copy_from_slice(&img.pixels()[y * w..(y + 1) * w])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path::{PlannedPath, Status};
    use mmpipe_plugin_api::parallel::{Parallel, Serial, Threads};

    /// The painter's algorithm, literally: every cell back to front, its
    /// face and its column front filled over whatever is there.
    fn draw_3d_painter(land: &ImageView<'_, u8>, scale: f64, out_w: usize, out_h: usize) -> Image<u8> {
        let mut out = Image::new(out_w, out_h);
        if land.width() == 0 || land.height() == 0 {
            return out;
        }
        let view = Projection::new(land, scale, out_w, out_h);
        let px = out.pixels_mut();
        let mut fill = |x0: i64, x1: i64, (y0, y1, v): (i64, i64, u8)| {
            for y in y0.max(0)..y1.min(out_h as i64) {
                for x in x0.max(0)..x1.min(out_w as i64) {
                    px[y as usize * out_w + x as usize] = v;
                }
            }
        };
        for (x, y) in view.back_to_front() {
            let (sx, cell) = view.cell(x, y);
            fill(sx, sx + view.cell_w, cell.top);
            if let Some(side) = cell.side {
                fill(sx, sx + view.cell_w, side);
            }
        }
        out
    }

    #[test]
    fn screen_rounding_is_f64_round() {
        let mut x = -1.0e6f64;
        while x < 1.0e6 {
            for v in [x, x + 0.5, x - 0.5, x + 0.49999999999, x + 0.5000000001] {
                assert_eq!(round_i64(v), v.round() as i64, "{v}");
            }
            x += 977.25;
        }
        for v in [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.49999999999999994,
            -0.49999999999999994,
        ] {
            assert_eq!(round_i64(v), v.round() as i64, "{v}");
        }
    }

    #[test]
    fn the_front_to_back_view_is_the_painters() {
        let mut seed = 3u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for (w, h, out_w, out_h, scale) in [
            (64, 48, 640, 480, 0.25),
            (37, 23, 200, 150, 1.0),
            (5, 90, 64, 300, 0.05),
            (120, 7, 333, 77, 3.0),
            (1, 1, 16, 16, 0.25),
        ] {
            // Plateaus, walls and noise, like a land map.
            let cells: Vec<u8> = (0..w * h)
                .map(|i| match next() % 5 {
                    0 => 0,
                    1 => 255,
                    _ => ((i % w * 7 + i / w * 3) % 256) as u8,
                })
                .collect();
            let land = Image::from_vec(w, h, cells);
            let painted = draw_3d_painter(&land.view(), scale, out_w, out_h);
            for par in [&Serial as &dyn Parallel, &Threads::new(3)] {
                let fast = draw_3d(par, &land.view(), scale, out_w, out_h).unwrap();
                assert_eq!(fast, painted, "{w}x{h} -> {out_w}x{out_h}, scale {scale}");
            }
        }
    }
    use mmpipe_plugin_api::{testing, Value};

    #[test]
    fn path_markers_and_dashes() {
        let land = Image::from_vec(20, 9, vec![100u8; 180]);
        let points: Vec<(usize, usize)> = (2..18).map(|x| (x, 4)).collect();
        let solid = draw_path(&land.view(), &points, None, true, 0.5, 1);
        assert_eq!(solid.get(10, 0), 50);
        assert!((2..18).all(|x| solid.get(x, 4) == 255));
        // Origin square corners and the goal cross at the last point.
        assert_eq!(
            (solid.get(1, 3), solid.get(3, 5), solid.get(2, 3)),
            (255, 255, 255)
        );
        assert_eq!(
            (
                solid.get(16, 3),
                solid.get(18, 5),
                solid.get(18, 3),
                solid.get(17, 3)
            ),
            (255, 255, 255, 50)
        );
        let dashed = draw_path(&land.view(), &points, None, false, 0.5, 0);
        let lit: Vec<bool> = (2..18).map(|x| dashed.get(x, 4) == 255).collect();
        assert_eq!(
            &lit[..9],
            &[true, true, true, true, false, false, false, false, true]
        );
    }

    #[test]
    fn operator_reads_planner_tables() {
        let land = Image::from_vec(6, 6, vec![200u8; 36]);
        let path = PlannedPath {
            status: Status::Stuck,
            points: vec![(1, 1), (2, 2)],
        };
        let m = path.metrics(&land.view());
        let table = path.to_value(&m, vec![("goal".into(), crate::path::point_value((4, 4)))]);
        let out = testing::run(
            &RenderPath,
            &[("landmap", land.clone().into()), ("path", table.into())],
            &[],
        )
        .unwrap();
        let img = out.image("image").as_gray8().unwrap();
        assert_eq!((img.get(4, 4), img.get(1, 1), img.get(0, 5)), (255, 255, 100));
        let bad = Value::Table(vec![
            ("status".into(), Value::Str("reached".into())),
            (
                "points".into(),
                Value::List(vec![Value::List(vec![Value::Int(9), Value::Int(0)])]),
            ),
        ]);
        let e = testing::run(
            &RenderPath,
            &[("landmap", land.into()), ("path", bad.into())],
            &[],
        )
        .unwrap_err();
        assert!(e.message.contains("point 0 [9, 0]"), "{}", e.message);
    }

    #[test]
    fn height_field_rises_with_the_land_map() {
        let flat = Image::from_vec(32, 32, vec![0u8; 1024]);
        let mut peak = flat.clone();
        for y in 12..20 {
            for x in 12..20 {
                peak.pixels_mut()[y * 32 + x] = 255;
            }
        }
        let a = draw_3d(&Serial, &flat.view(), 0.25, 200, 150).unwrap();
        let b = draw_3d(&Serial, &peak.view(), 0.25, 200, 150).unwrap();
        let lit = |img: &Image<u8>| img.pixels().iter().filter(|&&v| v > 0).count();
        assert!(lit(&a) > 1000, "the ground is drawn");
        assert!(lit(&b) > lit(&a), "the block stands above the ground");
        assert!(b.pixels().iter().any(|&v| v > 200), "its top is bright");
        let out = testing::run(
            &Render3d,
            &[("landmap", peak.into())],
            &[("width", Value::Int(64)), ("height", Value::Int(48))],
        )
        .unwrap();
        let img = out.image("image").as_gray8().unwrap();
        assert_eq!((img.width(), img.height()), (64, 48));
    }
}
