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

/// Renders the land map as an isometric height field (see the module
/// docs) into an `out_w × out_h` image.
pub fn draw_3d(land: &ImageView<'_, u8>, scale: f64, out_w: usize, out_h: usize) -> Image<u8> {
    let mut out = Image::new(out_w, out_h);
    let (w, h) = (land.width(), land.height());
    if w == 0 || h == 0 || out_w == 0 || out_h == 0 {
        return out;
    }
    let (cos, sin) = (30f64.to_radians().cos(), 0.5);
    let top = 255.0 * scale;
    let (umin, umax) = (-((h - 1) as f64) * cos, (w - 1) as f64 * cos);
    let (vmin, vmax) = (-top, (w + h - 2) as f64 * sin);
    let margin = 4.0f64.min(out_w as f64 / 8.0).min(out_h as f64 / 8.0);
    let k = ((out_w as f64 - 2.0 * margin) / (umax - umin + 2.0 * cos))
        .min((out_h as f64 - 2.0 * margin) / (vmax - vmin + 1.0))
        .max(1e-6);
    let ox = margin - (umin - cos) * k;
    let oy = margin - vmin * k;
    let cell_w = (2.0 * cos * k).ceil().max(1.0) as i64;
    let cell_h = k.ceil().max(1.0) as i64;
    let at = |x: usize, y: usize| f64::from(land.get(x.min(w - 1), y.min(h - 1)));
    let px = out.pixels_mut();
    let mut fill = |x0: i64, x1: i64, y0: i64, y1: i64, v: u8| {
        for y in y0.max(0)..y1.min(out_h as i64) {
            for x in x0.max(0)..x1.min(out_w as i64) {
                px[y as usize * out_w + x as usize] = v;
            }
        }
    };
    for s in 0..(w + h - 1) {
        for x in s.saturating_sub(h - 1)..=s.min(w - 1) {
            let y = s - x;
            let l = at(x, y);
            // Light from the north-west: brighter where the surface rises
            // towards the viewer.
            let slope = (at(x.saturating_sub(1), y) - at(x + 1, y) + at(x, y.saturating_sub(1))
                - at(x, y + 1))
                * scale;
            let shade = if l == 0.0 {
                40.0
            } else {
                (70.0 + 185.0 * l / 255.0 - 6.0 * slope).clamp(50.0, 255.0)
            };
            let u = (x as f64 - y as f64) * cos;
            let v_ground = (x + y) as f64 * sin;
            let sx = (ox + u * k - cell_w as f64 / 2.0).round() as i64;
            let sy_top = (oy + (v_ground - l * scale) * k).round() as i64;
            let sy_ground = (oy + v_ground * k).round() as i64;
            fill(sx, sx + cell_w, sy_top, sy_top + cell_h, shade as u8);
            if sy_ground > sy_top {
                fill(
                    sx,
                    sx + cell_w,
                    sy_top + cell_h,
                    sy_ground + cell_h,
                    (shade * 0.55) as u8,
                );
            }
        }
    }
    out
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
        let img = draw_3d(&land, p.scale, w, h);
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
        let a = draw_3d(&flat.view(), 0.25, 200, 150);
        let b = draw_3d(&peak.view(), 0.25, 200, 150);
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
