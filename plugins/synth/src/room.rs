//! `room`: a generated grey world seen from above, for the improved land map.
//!
//! The improved land map (the paper's Table 3) starts from a grey camera
//! frame of a room in which obstacles are dark (Section 3.2: "the obstacles
//! in the picture room are represented in dark tones"), and Section 3.4 runs
//! it on a world built for the purpose (Fig. 4a). The shipped pipeline must
//! run with nothing downloaded and must be checkable, so this module draws
//! such a world together with its exact obstacle map:
//!
//! * a bright floor (reflectance about 0.8);
//! * dark obstacles of several shapes and sizes: boxes (rectangles at any
//!   angle), round ones (discs), and walls (a frame round the room and one
//!   partition with a doorway);
//! * uneven lighting: a smooth illumination field, brighter under a lamp
//!   and darker towards the corners, multiplying the reflectance;
//! * sensor noise: additive Gaussian noise, then rounding to 8 bits.
//!
//! The ranges are chosen so that, before noise, every obstacle pixel is
//! darker than every floor pixel whatever the parameters (obstacle
//! reflectance at most 0.28, floor at least 0.78, illumination between
//! 1 − `lighting` and 1 with `lighting` ≤ 0.5): the ground truth is then
//! exactly the set of dark pixels of the clean image, and whatever a
//! segmentation gets wrong is due to the lighting, the noise and the
//! processing, not to an ambiguous scene. Everything derives from `seed`
//! through [`SplitMix64`], so a room is the same on every machine.

use crate::{in_row, Bounds};
use mmpipe_plugin_api::params::ParamValues;
use mmpipe_plugin_api::random::SplitMix64;
use mmpipe_plugin_api::{
    params, Image, OpError, OpSchema, Operator, Params, PixelFormat, PortSpec, RunContext,
};

/// Largest `lighting` accepted: the darkest corner keeps half the light, so
/// the floor (reflectance ≥ 0.78) stays brighter than any obstacle (≤ 0.28).
pub const MAX_LIGHTING: f64 = 0.5;

params! {
    /// Parameters of a room (of the `room` operator).
    #[derive(Debug, Clone, PartialEq)]
    pub struct RoomParams {
        /// Image width (a camera frame by default).
        #[param(range(1, 1 << 16), unit("px"))]
        pub width: usize = 640,
        /// Image height.
        #[param(range(1, 1 << 16), unit("px"))]
        pub height: usize = 480,
        /// Seed of the pseudo-random generator.
        pub seed: u64 = 1,
        /// Number of free-standing obstacles: two boxes for every disc, sizes 3-16 % of the shorter side.
        #[param(range(0, 1000))]
        pub obstacles: usize = 10,
        /// Draw walls: a frame round the room and a partition with a doorway.
        pub walls: bool = true,
        /// Unevenness of the lighting: the illumination ranges over [1 - lighting, 1] (0 = even).
        #[param(range(0.0, MAX_LIGHTING))]
        pub lighting: f64 = 0.4,
        /// Standard deviation of the additive Gaussian sensor noise.
        #[param(range(0.0, 64.0), unit("grey level"))]
        pub noise: f64 = 6.0,
    }
}

impl Default for RoomParams {
    /// The declared defaults: a 640 × 480 camera frame.
    fn default() -> Self {
        let specs = RoomParams::specs();
        RoomParams::from_values(&ParamValues::new(&specs, &[]))
            .expect("every parameter of `room` has a valid default")
    }
}

/// A drawn room.
#[derive(Debug, Clone, PartialEq)]
pub struct Room {
    /// The camera frame: clean image plus noise, rounded and clamped to 8 bits.
    pub image: Image<u8>,
    /// Ground truth: 0 on obstacles, 255 on free floor (the land map's
    /// convention).
    pub obstacles: Image<u8>,
    /// The noise-free image, in grey levels (reflectance × illumination × 255).
    pub clean: Image<f32>,
}

/// One obstacle, tested at pixel centres.
#[derive(Debug, Clone)]
enum Obstacle {
    /// A rectangle of half-sides `hw`, `hh` centred on (`cx`, `cy`) and
    /// turned by the angle whose cosine and sine are `cos`, `sin`.
    Box {
        cx: f64,
        cy: f64,
        hw: f64,
        hh: f64,
        cos: f64,
        sin: f64,
    },
    /// A disc.
    Disc { cx: f64, cy: f64, r: f64 },
    /// An axis-aligned rectangle `[x0, x1) × [y0, y1)` (walls).
    Wall { x0: f64, y0: f64, x1: f64, y1: f64 },
}

impl Obstacle {
    fn contains(&self, x: f64, y: f64) -> bool {
        match *self {
            Obstacle::Box {
                cx,
                cy,
                hw,
                hh,
                cos,
                sin,
            } => {
                let (dx, dy) = (x - cx, y - cy);
                (dx * cos + dy * sin).abs() <= hw && (-dx * sin + dy * cos).abs() <= hh
            }
            Obstacle::Disc { cx, cy, r } => (x - cx).powi(2) + (y - cy).powi(2) <= r * r,
            Obstacle::Wall { x0, y0, x1, y1 } => x >= x0 && x < x1 && y >= y0 && y < y1,
        }
    }

    /// A box holding every point the obstacle contains.
    fn bounds(&self) -> Bounds {
        match *self {
            Obstacle::Box { cx, cy, hw, hh, .. } => {
                let r = hw.hypot(hh);
                Bounds {
                    x0: cx - r,
                    x1: cx + r,
                    y0: cy - r,
                    y1: cy + r,
                }
            }
            Obstacle::Disc { cx, cy, r } => Bounds {
                x0: cx - r,
                x1: cx + r,
                y0: cy - r,
                y1: cy + r,
            },
            Obstacle::Wall { x0, y0, x1, y1 } => Bounds { x0, x1, y0, y1 },
        }
    }
}

/// The walls of a `w` × `h` room: a frame of thickness `t` round the border
/// and a partition from one side to 70 % of the way across, leaving a
/// doorway at its far end.
fn walls(rng: &mut SplitMix64, w: f64, h: f64, t: f64) -> Vec<Obstacle> {
    let mut v = vec![
        Obstacle::Wall {
            x0: 0.0,
            y0: 0.0,
            x1: w,
            y1: t,
        },
        Obstacle::Wall {
            x0: 0.0,
            y0: h - t,
            x1: w,
            y1: h,
        },
        Obstacle::Wall {
            x0: 0.0,
            y0: 0.0,
            x1: t,
            y1: h,
        },
        Obstacle::Wall {
            x0: w - t,
            y0: 0.0,
            x1: w,
            y1: h,
        },
    ];
    let vertical = rng.next_f64() < 0.5;
    let from_start = rng.next_f64() < 0.5;
    let at = rng.range(0.3, 0.7);
    if vertical {
        let x0 = (at * w - t / 2.0).floor();
        let (y0, y1) = if from_start { (0.0, 0.7 * h) } else { (0.3 * h, h) };
        v.push(Obstacle::Wall {
            x0,
            y0,
            x1: x0 + t,
            y1,
        });
    } else {
        let y0 = (at * h - t / 2.0).floor();
        let (x0, x1) = if from_start { (0.0, 0.7 * w) } else { (0.3 * w, w) };
        v.push(Obstacle::Wall {
            x0,
            y0,
            x1,
            y1: y0 + t,
        });
    }
    v
}

/// Draws a room (see the module documentation).
pub fn draw_room(p: &RoomParams) -> Room {
    let mut rng = SplitMix64::new(p.seed);
    let (w, h) = (p.width as f64, p.height as f64);
    let size = w.min(h);
    let wall = (0.015 * size).round().max(2.0);
    let mut shapes: Vec<(Obstacle, f64)> = Vec::new();
    if p.walls {
        let level = rng.range(0.08, 0.14);
        shapes.extend(walls(&mut rng, w, h, wall).into_iter().map(|s| (s, level)));
    }
    for i in 0..p.obstacles {
        let reflectance = rng.range(0.06, 0.28);
        let (cx, cy) = (rng.range(0.1 * w, 0.9 * w), rng.range(0.1 * h, 0.9 * h));
        // Two boxes for every disc, in several sizes: small bins to large
        // cabinets.
        let shape = if i % 3 == 2 {
            Obstacle::Disc {
                cx,
                cy,
                r: rng.range(0.02, 0.07) * size,
            }
        } else {
            let angle = if rng.next_f64() < 0.5 {
                0.0
            } else {
                rng.range(0.0, std::f64::consts::PI)
            };
            Obstacle::Box {
                cx,
                cy,
                hw: rng.range(0.015, 0.08) * size,
                hh: rng.range(0.015, 0.08) * size,
                cos: angle.cos(),
                sin: angle.sin(),
            }
        };
        shapes.push((shape, reflectance));
    }
    let floor = rng.range(0.78, 0.85);
    // The lamp: a broad bright spot somewhere in the middle of the room.
    let (lx, ly) = (rng.range(0.25 * w, 0.75 * w), rng.range(0.25 * h, 0.75 * h));
    let spread = 0.35 * (w * w + h * h).sqrt();
    let (mx, my) = (w / 2.0, h / 2.0);
    let corner2 = mx * mx + my * my;

    let mut image = Image::<u8>::new(p.width, p.height);
    let mut obstacles = Image::<u8>::new(p.width, p.height);
    let mut clean = Image::<f32>::new(p.width, p.height);
    let bounds: Vec<Bounds> = shapes.iter().map(|(shape, _)| shape.bounds()).collect();
    for y in 0..p.height {
        let fy = y as f64 + 0.5;
        let row_shapes = in_row(&shapes, &bounds, fy);
        for x in 0..p.width {
            let fx = x as f64 + 0.5;
            let mut reflectance = floor;
            let mut blocked = false;
            for &(shape, r, x0, x1) in &row_shapes {
                if fx >= x0 && fx <= x1 && shape.contains(fx, fy) {
                    reflectance = r;
                    blocked = true;
                }
            }
            // Illumination in [1 − lighting, 1]: half from the lamp (a
            // Gaussian spot), half from the fall-off towards the corners.
            let spot = (-((fx - lx).powi(2) + (fy - ly).powi(2)) / (2.0 * spread * spread)).exp();
            let vignette = 1.0 - ((fx - mx).powi(2) + (fy - my).powi(2)) / corner2;
            let shape = (0.5 * spot + 0.5 * vignette).clamp(0.0, 1.0);
            let light = 1.0 - p.lighting * (1.0 - shape);
            let level = 255.0 * reflectance * light;
            let i = y * p.width + x;
            clean.pixels_mut()[i] = level as f32;
            let noisy = level + p.noise * rng.normal();
            image.pixels_mut()[i] = noisy.round().clamp(0.0, 255.0) as u8;
            obstacles.pixels_mut()[i] = if blocked { 0 } else { 255 };
        }
    }
    Room {
        image,
        obstacles,
        clean,
    }
}

/// The `room` operator.
#[derive(Debug, Default)]
pub struct RoomOp;

impl Operator for RoomOp {
    type Params = RoomParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "room",
            "A generated room seen from above: bright floor, dark obstacles, uneven lighting, noise (Fig. 4a)",
        )
        .description(
            "Draws the kind of world the improved land map (Table 3) is run on in Section 3.4 (Fig. 4a): \
             a bright floor (reflectance 0.78-0.85) with dark obstacles (reflectance 0.06-0.28) of several \
             shapes and sizes - boxes at any angle, discs, and optionally walls (a frame round the room \
             and a partition with a doorway) - under uneven lighting (illumination between \
             1 - lighting and 1: brighter under a lamp, darker towards the corners), plus Gaussian \
             sensor noise, rounded to gray8. Before noise every obstacle pixel is darker than every \
             floor pixel, so `obstacles` (0 on obstacles, 255 free: the land map's convention) is the \
             exact answer a binarization should find. The same parameters always give the same pixels.",
        )
        .output(PortSpec::image("image", &[PixelFormat::Gray8]).doc("The camera frame, gray8."))
        .output(
            PortSpec::image("obstacles", &[PixelFormat::Gray8])
                .doc("Ground truth, gray8: 0 on obstacles, 255 on free floor."),
        )
    }

    fn run(&self, ctx: &RunContext<'_>, params: &RoomParams) -> Result<(), OpError> {
        let pixels = params.width as u64 * params.height as u64;
        if pixels > ctx.max_pixels() {
            return Err(OpError::limit(format!(
                "a {}x{} room has {pixels} pixels, above the limit of {}",
                params.width,
                params.height,
                ctx.max_pixels()
            )));
        }
        let room = draw_room(params);
        for (port, src) in [("image", &room.image), ("obstacles", &room.obstacles)] {
            let mut out = ctx.alloc::<u8>(port, params.width, params.height)?;
            for y in 0..params.height {
                out.row_mut(y)
                    .copy_from_slice(&src.pixels()[y * params.width..(y + 1) * params.width]);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmpipe_plugin_api::{schema_of, testing, ParamType, Value};
    use proptest::prelude::*;

    fn small(seed: u64) -> RoomParams {
        RoomParams {
            width: 160,
            height: 120,
            seed,
            ..RoomParams::default()
        }
    }

    fn obstacle_fraction(room: &Room) -> f64 {
        let n = room.obstacles.pixels().iter().filter(|&&v| v == 0).count();
        n as f64 / room.obstacles.pixels().len() as f64
    }

    #[test]
    fn the_operator_outputs_the_drawn_room() {
        let out = testing::run(
            &RoomOp,
            &[],
            &[
                ("width", Value::Int(96)),
                ("height", Value::Int(64)),
                ("seed", Value::Int(3)),
            ],
        )
        .unwrap();
        let room = draw_room(&RoomParams {
            width: 96,
            height: 64,
            seed: 3,
            ..RoomParams::default()
        });
        assert_eq!(out.image("image").as_gray8().unwrap(), &room.image);
        assert_eq!(out.image("obstacles").as_gray8().unwrap(), &room.obstacles);
    }

    #[test]
    fn the_defaults_are_a_camera_frame() {
        let s = schema_of(&RoomOp);
        let default = |name: &str| s.find_param(name).unwrap().default.clone();
        assert_eq!(default("width"), Some(Value::Int(640)));
        assert_eq!(default("height"), Some(Value::Int(480)));
        assert!(!s.description.is_empty());
        assert!(s.outputs.iter().all(|p| !p.doc.is_empty()));
        assert!(s.params.iter().all(|p| !p.doc.is_empty()));
        // The schema's defaults are `RoomParams::default()`.
        let d = RoomParams::default();
        assert_eq!(default("obstacles"), Some(Value::Int(d.obstacles as i64)));
        assert_eq!(default("walls"), Some(Value::Bool(d.walls)));
        assert_eq!(default("lighting"), Some(Value::Float(d.lighting)));
        assert_eq!(default("noise"), Some(Value::Float(d.noise)));
    }

    #[test]
    fn parameters_keep_their_ranges() {
        let s = schema_of(&RoomOp);
        let names: Vec<&str> = s.params.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "width",
                "height",
                "seed",
                "obstacles",
                "walls",
                "lighting",
                "noise"
            ]
        );
        let constraint = |n: &str| s.find_param(n).unwrap().ty.describe_constraint(n);
        assert_eq!(constraint("width").unwrap(), "1 <= width <= 65536");
        assert_eq!(constraint("height").unwrap(), "1 <= height <= 65536");
        assert_eq!(constraint("seed").unwrap(), "seed >= 0");
        assert_eq!(constraint("obstacles").unwrap(), "0 <= obstacles <= 1000");
        assert_eq!(constraint("lighting").unwrap(), "0.0 <= lighting <= 0.5");
        assert_eq!(constraint("noise").unwrap(), "0.0 <= noise <= 64.0");
        assert_eq!(s.find_param("walls").unwrap().ty, ParamType::Bool);
        assert_eq!(s.find_param("noise").unwrap().unit, "grey level");
        assert_eq!(
            s.find_param("lighting").unwrap().doc,
            "Unevenness of the lighting: the illumination ranges over [1 - lighting, 1] (0 = even)."
        );
        let e = testing::run(&RoomOp, &[], &[("lighting", Value::Float(0.6))]).unwrap_err();
        assert_eq!(e.message, "parameter `lighting` = 0.6 is out of range");
    }

    #[test]
    fn the_default_room_is_pinned() {
        // A change here changes the shipped land-map pipeline's outputs.
        let room = draw_room(&RoomParams::default());
        let fraction = obstacle_fraction(&room);
        assert!((0.08..0.3).contains(&fraction), "{fraction}");
        let sum: u64 = room.image.pixels().iter().map(|&v| u64::from(v)).sum();
        let checksum = room
            .image
            .pixels()
            .iter()
            .fold(0u64, |h, &v| (h ^ u64::from(v)).wrapping_mul(0x0100_0000_01B3));
        assert_eq!((sum, checksum), PINNED, "the default room changed");
    }

    const PINNED: (u64, u64) = (51_219_725, 11_134_392_153_846_900_349);

    #[test]
    fn lighting_is_uneven_and_walls_frame_the_room() {
        let room = draw_room(&RoomParams {
            noise: 0.0,
            obstacles: 0,
            ..RoomParams::default()
        });
        let floor: Vec<f32> = room
            .clean
            .pixels()
            .iter()
            .zip(room.obstacles.pixels())
            .filter(|(_, &o)| o == 255)
            .map(|(&c, _)| c)
            .collect();
        let lo = floor.iter().copied().fold(f32::INFINITY, f32::min);
        let hi = floor.iter().copied().fold(0.0, f32::max);
        assert!(hi - lo > 40.0, "floor from {lo} to {hi}");
        // The frame: every border pixel is a wall.
        let (w, h) = (room.obstacles.width(), room.obstacles.height());
        for x in 0..w {
            assert_eq!(room.obstacles.get(x, 0), 0);
            assert_eq!(room.obstacles.get(x, h - 1), 0);
        }
        for y in 0..h {
            assert_eq!(room.obstacles.get(0, y), 0);
            assert_eq!(room.obstacles.get(w - 1, y), 0);
        }
        let none = draw_room(&RoomParams {
            walls: false,
            obstacles: 0,
            ..small(1)
        });
        assert!(none.obstacles.pixels().iter().all(|&v| v == 255));
    }

    #[test]
    fn seeds_give_different_rooms() {
        assert_ne!(draw_room(&small(1)).obstacles, draw_room(&small(2)).obstacles);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        #[test]
        fn rooms_are_deterministic(seed in 0u64..1_000_000, obstacles in 0usize..20) {
            let p = RoomParams { obstacles, ..small(seed) };
            prop_assert_eq!(draw_room(&p), draw_room(&p));
        }

        /// The ground truth is exactly the dark part of the clean image, for
        /// every parameter in range.
        #[test]
        fn ground_truth_is_the_dark_pixels_before_noise(
            seed in 0u64..1_000_000,
            obstacles in 0usize..16,
            walls in any::<bool>(),
            lighting in 0.0..=MAX_LIGHTING,
            width in 8usize..120,
            height in 8usize..120,
        ) {
            let room = draw_room(&RoomParams { width, height, seed, obstacles, walls, lighting, noise: 0.0 });
            let mut darkest_free = f32::INFINITY;
            let mut brightest_obstacle = f32::NEG_INFINITY;
            for (&c, &o) in room.clean.pixels().iter().zip(room.obstacles.pixels()) {
                prop_assert!(o == 0 || o == 255);
                if o == 0 {
                    brightest_obstacle = brightest_obstacle.max(c);
                } else {
                    darkest_free = darkest_free.min(c);
                }
            }
            prop_assert!(brightest_obstacle < 0.3 * 255.0);
            prop_assert!(darkest_free > 0.38 * 255.0);
            // Without noise the frame is the clean image, rounded (`clean`
            // is stored in f32, so allow for its rounding).
            for (&v, &c) in room.image.pixels().iter().zip(room.clean.pixels()) {
                prop_assert!((f64::from(v) - f64::from(c)).abs() <= 0.5 + 1e-4, "{} {}", v, c);
            }
        }

        #[test]
        fn the_obstacle_fraction_is_bounded(
            seed in 0u64..1_000_000,
            obstacles in 1usize..13,
            width in 96usize..256,
            height in 96usize..256,
        ) {
            let room = draw_room(&RoomParams { width, height, seed, obstacles, ..RoomParams::default() });
            let f = obstacle_fraction(&room);
            // The walls alone cover a few per cent; twelve of the largest
            // obstacles could not cover half the room.
            prop_assert!(f > 0.02 && f < 0.5, "obstacle fraction {}", f);
            let none = draw_room(&RoomParams { walls: false, obstacles: 0, width, height, seed, ..RoomParams::default() });
            prop_assert_eq!(obstacle_fraction(&none), 0.0);
        }
    }
}
