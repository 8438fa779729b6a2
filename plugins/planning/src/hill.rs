//! The paper's first planner (Section 3.2, Table 2): hill climbing on the
//! land map.
//!
//! From the origin the robot moves to the maximum of its 3×3 neighbourhood
//! while that maximum is at least the current value — uphill, or along a
//! plateau — until it reaches the image edge or no neighbour qualifies. On
//! a land map this walks away from obstacles towards the whitest, safest
//! region (Fig. 3); it has no goal.
//!
//! What Table 2 leaves open, fixed here:
//!
//! * neighbours are the 8 pixels around the current one, visited in
//!   row-major offset order; the first maximum in that order wins a tie;
//! * no pixel is visited twice (so plateaus cannot make it loop), and moves
//!   follow the rule of every planner here: no corner cutting (a diagonal
//!   needs both orthogonal neighbours free);
//! * the walk stops with status `edge` on a border pixel (the start
//!   included), `stuck` when no unvisited neighbour is at least as high, or
//!   `max_steps`. Table 2 also stops on a black (obstacle) pixel, but a
//!   climb never descends, and a start on an obstacle is an input error
//!   (SPEC.md), so it never stands on one.

use crate::grid::{self, MOVES};
use crate::path::{PlannedPath, Status};
use crate::weighted::{free_point, gray8};
use mmpipe_plugin_api::{
    params, ImageView, OpError, OpSchema, Operator, PixelFormat, Point, PortSpec, RunContext,
};

/// Climbs the land map from `start` (which must be free), taking at most
/// `max_steps` moves.
pub fn climb(land: &ImageView<'_, u8>, start: (usize, usize), max_steps: u64) -> PlannedPath {
    let (w, h) = (land.width(), land.height());
    let mut visited = vec![0u64; (w * h).div_ceil(64)];
    let mark = |v: &mut [u64], (x, y): (usize, usize)| v[(y * w + x) / 64] |= 1 << ((y * w + x) % 64);
    let seen = |v: &[u64], (x, y): (usize, usize)| v[(y * w + x) / 64] >> ((y * w + x) % 64) & 1 != 0;
    let free = |x: usize, y: usize| land.get(x, y) > 0;
    let mut p = start;
    mark(&mut visited, p);
    let mut points = vec![p];
    let status = loop {
        if p.0 == 0 || p.1 == 0 || p.0 + 1 == w || p.1 + 1 == h {
            break Status::Edge;
        }
        if points.len() as u64 > max_steps {
            break Status::MaxSteps;
        }
        let mut best: Option<((usize, usize), u8)> = None;
        for &mv in &MOVES {
            let Some(q) = grid::step(p.0, p.1, mv, w, h, free) else {
                continue;
            };
            if seen(&visited, q) {
                continue;
            }
            let v = land.get(q.0, q.1);
            if best.is_none_or(|(_, b)| v > b) {
                best = Some((q, v));
            }
        }
        match best {
            Some((q, v)) if v >= land.get(p.0, p.1) => {
                p = q;
                mark(&mut visited, q);
                points.push(q);
            }
            _ => break Status::Stuck,
        }
    };
    PlannedPath { status, points }
}

params! {
    /// Parameters of `hill_climb`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct HillClimbParams {
        /// Start pixel [x, y] (x = column, y = row, origin top-left); must be free
        pub start: Point,
        /// Largest number of moves before the climb gives up with status "max_steps"
        pub max_steps: u64 = 100_000,
    }
}

/// `hill_climb`: Table 2.
#[derive(Debug, Clone, Copy, Default)]
pub struct HillClimb;

impl Operator for HillClimb {
    type Params = HillClimbParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "hill_climb",
            "Hill-climbing planner (Table 2): from the origin, move to the 3x3 maximum while it is at least the current value",
        )
        .description(
            "From the start, repeatedly moves to the highest of the 8 neighbours while that value is at \
             least the current one (uphill or along a plateau); ties go to the first neighbour in \
             row-major offset order (dy, dx) = (-1,-1), (-1,0), ..., (1,1). No pixel is visited twice and \
             a diagonal move needs both orthogonal neighbours free. Stops with status \"edge\" on the \
             image border (also when starting there), \"stuck\" when no unvisited neighbour qualifies, or \
             \"max_steps\". On a land map the climb heads away from obstacles (Fig. 3); it has no goal.",
        )
        .input(
            PortSpec::image("landmap", &[PixelFormat::Gray8])
                .doc("Land map, gray8: 0 = obstacle, higher = farther from obstacles (output of `landmap`)"),
        )
        .output(PortSpec::path("path").doc(
            "Path table: status (edge, stuck or max_steps), points [[x, y], ...], steps, length, min_clearance, mean_clearance",
        ))
    }

    fn run(&self, ctx: &RunContext<'_>, p: &HillClimbParams) -> Result<(), OpError> {
        let land = gray8(ctx, "landmap")?;
        let start = free_point("start", p.start, &land, "land-map")?;
        let path = climb(&land, start, p.max_steps);
        let metrics = path.metrics(&land);
        ctx.set_data("path", &path.to_value(&metrics, Vec::new()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::random_map;
    use mmpipe_plugin_api::{testing, Image, Value};
    use proptest::prelude::*;

    #[test]
    fn climbs_to_the_peak_and_stops() {
        #[rustfmt::skip]
        let land = Image::from_vec(5, 5, vec![
            1, 1, 1, 1, 1,
            1, 10, 20, 30, 1,
            1, 10, 20, 90, 1,
            1, 10, 20, 30, 1,
            1, 1, 1, 1, 1,
        ]);
        let path = climb(&land.view(), (1, 2), 100);
        assert_eq!(path.points, vec![(1, 2), (2, 1), (3, 2)]);
        assert_eq!(path.status, Status::Stuck);
    }

    #[test]
    fn plateaus_lead_to_the_edge_without_revisits() {
        let land = Image::from_vec(5, 3, vec![50u8; 15]);
        let path = climb(&land.view(), (2, 1), 100);
        // First neighbour in row-major order is (1, 0), on the border.
        assert_eq!(path.points, vec![(2, 1), (1, 0)]);
        assert_eq!(path.status, Status::Edge);
        assert_eq!(climb(&land.view(), (0, 1), 100).status, Status::Edge);
        assert_eq!(climb(&land.view(), (2, 1), 0).status, Status::MaxSteps);
    }

    #[test]
    fn operator_runs() {
        let land = Image::from_vec(3, 3, vec![9u8, 9, 9, 9, 50, 9, 9, 9, 9]);
        let out = testing::run(
            &HillClimb,
            &[("landmap", land.clone().into())],
            &[("start", Value::List(vec![Value::Int(1), Value::Int(1)]))],
        )
        .unwrap();
        assert_eq!(out.data("path").get("status"), Some(&Value::Str("stuck".into())));
        let e = testing::run(
            &HillClimb,
            &[("landmap", land.into())],
            &[("start", Value::List(vec![Value::Int(3), Value::Int(1)]))],
        )
        .unwrap_err();
        assert!(e.message.contains("outside"), "{}", e.message);
    }

    proptest! {
        #[test]
        fn climbs_are_valid(
            (w, h) in (1usize..30, 1usize..30),
            seed in any::<u64>(),
            s in any::<(u16, u16)>(),
        ) {
            let map = random_map(w, h, 20, seed);
            let land = Image::from_fn(w, h, |x, y| {
                if map.get(x, y) == 0 { 0 } else { (crate::testutil::mix(seed ^ (y * w + x) as u64) % 4 * 60 + 15) as u8 }
            });
            let start = (s.0 as usize % w, s.1 as usize % h);
            prop_assume!(land.get(start.0, start.1) > 0);
            let path = climb(&land.view(), start, 10_000);
            let mut seen = std::collections::HashSet::new();
            for (i, &(x, y)) in path.points.iter().enumerate() {
                prop_assert!(seen.insert((x, y)));
                if i > 0 {
                    let (px, py) = path.points[i - 1];
                    prop_assert!(land.get(x, y) >= land.get(px, py), "step {} descends", i);
                    let mv = (x as i64 - px as i64, y as i64 - py as i64);
                    prop_assert_eq!(grid::step(px, py, mv, w, h, |x, y| land.get(x, y) > 0), Some((x, y)));
                }
            }
            prop_assert!(path.status != Status::MaxSteps);
        }
    }
}
