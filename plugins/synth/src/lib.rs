//! Synthetic images with exact ground truth.
//!
//! The shipped pipelines must run on a fresh clone with nothing downloaded,
//! and segmentation needs an ideal answer to measure against. The `scene`
//! operator draws one: objects (ellipses and rectangles) of several grey
//! levels on a shaded background, with Gaussian noise, and outputs both the
//! image and the exact object mask. Everything derives from a seed through a
//! fixed pseudo-random generator, so the same parameters give the same
//! pixels on every machine.
//!
//! The `room` operator ([`room`]) draws the other world the paper works on:
//! a room seen from above with dark obstacles, uneven lighting and noise,
//! with its exact obstacle map, for the improved land map (Table 3, Fig. 4a).

pub mod room;

use mmpipe_plugin_api::random::SplitMix64;
use mmpipe_plugin_api::{params, Image, OpError, OpSchema, Operator, PixelFormat, PortSpec, RunContext};

params! {
    /// Parameters of a scene (of the `scene` operator).
    #[derive(Debug, Clone, PartialEq)]
    pub struct SceneParams {
        /// Image width.
        #[param(range(1, 1 << 16), unit("px"))]
        pub width: usize = 512,
        /// Image height.
        #[param(range(1, 1 << 16), unit("px"))]
        pub height: usize = 512,
        /// Seed of the pseudo-random generator.
        pub seed: u64 = 1,
        /// Number of objects.
        #[param(range(0, 1000))]
        pub objects: usize = 12,
        /// Standard deviation of the additive Gaussian noise.
        #[param(range(0.0, 128.0), unit("grey level"))]
        pub noise: f64 = 8.0,
        /// Peak-to-peak amplitude of the linear background shading.
        #[param(range(0.0, 255.0), unit("grey level"))]
        pub shading: f64 = 40.0,
    }
}

enum Shape {
    Ellipse {
        cx: f64,
        cy: f64,
        rx: f64,
        ry: f64,
        cos: f64,
        sin: f64,
    },
    Rect {
        x0: f64,
        y0: f64,
        x1: f64,
        y1: f64,
    },
}

impl Shape {
    fn contains(&self, x: f64, y: f64) -> bool {
        match *self {
            Shape::Ellipse {
                cx,
                cy,
                rx,
                ry,
                cos,
                sin,
            } => {
                let (dx, dy) = (x - cx, y - cy);
                let (u, v) = (dx * cos + dy * sin, -dx * sin + dy * cos);
                (u / rx).powi(2) + (v / ry).powi(2) <= 1.0
            }
            Shape::Rect { x0, y0, x1, y1 } => x >= x0 && x < x1 && y >= y0 && y < y1,
        }
    }

    /// A box holding every point the shape contains.
    fn bounds(&self) -> Bounds {
        match *self {
            Shape::Ellipse { cx, cy, rx, ry, .. } => {
                let r = rx.max(ry);
                Bounds {
                    x0: cx - r,
                    x1: cx + r,
                    y0: cy - r,
                    y1: cy + r,
                }
            }
            Shape::Rect { x0, y0, x1, y1 } => Bounds { x0, x1, y0, y1 },
        }
    }
}

/// A box holding every point a drawn shape contains.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Bounds {
    pub(crate) x0: f64,
    pub(crate) x1: f64,
    pub(crate) y0: f64,
    pub(crate) y1: f64,
}

/// The shapes (with their values) whose bounds reach row `fy`, in drawing
/// order (the last one containing a pixel wins), each with its column
/// range: the generators test only these, so drawing costs about pixels
/// plus shapes per row rather than pixels × shapes.
pub(crate) fn in_row<'a, S>(
    shapes: &'a [(S, f64)],
    bounds: &[Bounds],
    fy: f64,
) -> Vec<(&'a S, f64, f64, f64)> {
    shapes
        .iter()
        .zip(bounds)
        .filter(|(_, b)| fy >= b.y0 && fy <= b.y1)
        .map(|((shape, value), b)| (shape, *value, b.x0, b.x1))
        .collect()
}

/// Draws a scene: returns the grey image and the object mask (255 inside an
/// object, 0 elsewhere).
pub fn draw_scene(p: &SceneParams) -> (Image<u8>, Image<u8>) {
    let mut rng = SplitMix64::new(p.seed);
    let (w, h) = (p.width as f64, p.height as f64);
    let size = w.min(h);
    // Objects are bright or dark against a mid-grey background, so both
    // polarities of the morphological Laplacian occur.
    let shapes: Vec<(Shape, f64)> = (0..p.objects)
        .map(|i| {
            let level = if i % 2 == 0 {
                rng.range(170.0, 230.0)
            } else {
                rng.range(20.0, 70.0)
            };
            let shape = if rng.next_f64() < 0.6 {
                let angle = rng.range(0.0, std::f64::consts::PI);
                Shape::Ellipse {
                    cx: rng.range(0.1 * w, 0.9 * w),
                    cy: rng.range(0.1 * h, 0.9 * h),
                    rx: rng.range(0.04, 0.14) * size,
                    ry: rng.range(0.04, 0.14) * size,
                    cos: angle.cos(),
                    sin: angle.sin(),
                }
            } else {
                let (x0, y0) = (rng.range(0.05 * w, 0.8 * w), rng.range(0.05 * h, 0.8 * h));
                Shape::Rect {
                    x0,
                    y0,
                    x1: x0 + rng.range(0.06, 0.18) * size,
                    y1: y0 + rng.range(0.06, 0.18) * size,
                }
            };
            (shape, level)
        })
        .collect();
    let mut image = Image::<u8>::new(p.width, p.height);
    let mut mask = Image::<u8>::new(p.width, p.height);
    let angle = rng.range(0.0, std::f64::consts::TAU);
    let (gx, gy) = (angle.cos(), angle.sin());
    let bounds: Vec<Bounds> = shapes.iter().map(|(shape, _)| shape.bounds()).collect();
    for y in 0..p.height {
        let fy = y as f64 + 0.5;
        let row_shapes = in_row(&shapes, &bounds, fy);
        for x in 0..p.width {
            let fx = x as f64 + 0.5;
            // Linear shading across the frame, centred on grey 120.
            let t = ((fx / w - 0.5) * gx + (fy / h - 0.5) * gy) * p.shading;
            let mut level = 120.0 + t;
            let mut inside = false;
            for &(shape, object_level, x0, x1) in &row_shapes {
                if fx >= x0 && fx <= x1 && shape.contains(fx, fy) {
                    level = object_level + 0.5 * t;
                    inside = true;
                }
            }
            let value = level + p.noise * rng.normal();
            image.pixels_mut()[y * p.width + x] = value.round().clamp(0.0, 255.0) as u8;
            mask.pixels_mut()[y * p.width + x] = if inside { 255 } else { 0 };
        }
    }
    (image, mask)
}

/// The `scene` operator.
#[derive(Debug, Default)]
pub struct Scene;

impl Operator for Scene {
    type Params = SceneParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "scene",
            "A synthetic scene of grey objects with its exact object mask",
        )
        .description(
            "Draws ellipses and rectangles, alternately brighter and darker than a linearly shaded \
                 background, adds Gaussian noise, and outputs the image together with the exact mask of the \
                 objects: test data with a known ideal segmentation. The same parameters always give the \
                 same pixels.",
        )
        .output(PortSpec::image("image", &[PixelFormat::Gray8]).doc("The noisy grey image."))
        .output(
            PortSpec::image("ideal", &[PixelFormat::Gray8])
                .doc("Object mask: 255 inside objects, 0 elsewhere."),
        )
    }

    fn run(&self, ctx: &RunContext<'_>, params: &SceneParams) -> Result<(), OpError> {
        let pixels = params.width as u64 * params.height as u64;
        if pixels > ctx.max_pixels() {
            return Err(OpError::limit(format!(
                "a {}x{} scene has {pixels} pixels, above the limit of {}",
                params.width,
                params.height,
                ctx.max_pixels()
            )));
        }
        let (image, mask) = draw_scene(params);
        for (port, src) in [("image", &image), ("ideal", &mask)] {
            let mut out = ctx.alloc::<u8>(port, params.width, params.height)?;
            for y in 0..params.height {
                out.row_mut(y)
                    .copy_from_slice(&src.pixels()[y * params.width..(y + 1) * params.width]);
            }
        }
        Ok(())
    }
}

mmpipe_plugin_api::export_plugin! {
    name: "synth",
    version: env!("CARGO_PKG_VERSION"),
    operators: [Scene, room::RoomOp],
    unmangled_entry_unless: "linked",
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmpipe_plugin_api::{schema_of, testing, ErrorKind, Value};

    #[test]
    fn scenes_are_reproducible_and_masks_binary() {
        let run = || {
            testing::run(
                &Scene,
                &[],
                &[
                    ("width", Value::Int(64)),
                    ("height", Value::Int(48)),
                    ("seed", Value::Int(7)),
                ],
            )
            .unwrap()
        };
        let (a, b) = (run(), run());
        assert_eq!(a.image("image"), b.image("image"));
        let mask = a.image("ideal").as_gray8().unwrap().clone();
        assert_eq!((mask.width(), mask.height()), (64, 48));
        assert!(mask.pixels().iter().all(|&m| m == 0 || m == 255));
        assert!(mask.pixels().contains(&255), "some object is visible");
    }

    #[test]
    fn parameters_keep_their_ranges_units_and_defaults() {
        let s = schema_of(&Scene);
        let names: Vec<&str> = s.params.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["width", "height", "seed", "objects", "noise", "shading"]);
        let constraint = |n: &str| s.find_param(n).unwrap().ty.describe_constraint(n).unwrap();
        assert_eq!(constraint("width"), "1 <= width <= 65536");
        assert_eq!(constraint("height"), "1 <= height <= 65536");
        assert_eq!(constraint("seed"), "seed >= 0");
        assert_eq!(constraint("objects"), "0 <= objects <= 1000");
        assert_eq!(constraint("noise"), "0.0 <= noise <= 128.0");
        assert_eq!(constraint("shading"), "0.0 <= shading <= 255.0");
        let param = |n: &str| s.find_param(n).unwrap();
        assert_eq!(param("width").default, Some(Value::Int(512)));
        assert_eq!(param("objects").default, Some(Value::Int(12)));
        assert_eq!(param("noise").default, Some(Value::Float(8.0)));
        assert_eq!(param("shading").default, Some(Value::Float(40.0)));
        assert_eq!(param("width").unit, "px");
        assert_eq!(param("noise").unit, "grey level");
        assert_eq!(param("seed").doc, "Seed of the pseudo-random generator.");
        assert!(s.params.iter().all(|p| !p.doc.is_empty()));

        let refused = |name: &str, v: Value| testing::run(&Scene, &[], &[(name, v)]).unwrap_err();
        let e = refused("width", Value::Int(0));
        assert_eq!(e.kind, ErrorKind::InvalidParam);
        assert_eq!(e.message, "parameter `width` = 0 is out of range");
        assert_eq!(
            refused("objects", Value::Int(1001)).message,
            "parameter `objects` = 1001 is out of range"
        );
        assert_eq!(
            refused("seed", Value::Int(-1)).message,
            "parameter `seed` = -1 is out of range"
        );
        assert_eq!(
            refused("noise", Value::Float(200.0)).message,
            "parameter `noise` = 200.0 is out of range"
        );
    }

    #[test]
    fn the_generator_is_pinned() {
        // Changing the generator would silently change every shipped digest.
        let mut rng = SplitMix64::new(0);
        assert_eq!(rng.next_u64(), 0xE220_A839_7B1D_CDAF);
    }
}
