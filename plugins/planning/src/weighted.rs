//! The weighted planner of the paper (Section 3.3, Eq. 3).
//!
//! At pixel p with goal g, every candidate q of the 3×3 neighbourhood, p
//! itself included, scores `L(q)·w_q` with
//! `w_q = exp(a·(‖p−g‖ − ‖q−g‖))` (Eq. 3, `0 ≤ a ≤ 1`, L the land map): the
//! land map pulls the robot away from obstacles, the weight pulls it
//! towards the goal, and `a` trades one for the other. The robot moves to
//! the best candidate and stops (`stuck`) when that is p itself.
//!
//! Moving to q requires `ln L(q) − a‖q−g‖ > ln L(p) − a‖p−g‖`, so the walk
//! is a steepest ascent of `Φ(q) = ln L(q) − a·‖q−g‖`: it cannot loop (no
//! pixel is visited twice) and it never enters an obstacle (`L = 0` scores
//! 0, below staying). That is why it may stop short of the goal, as the
//! paper's Fig. 5 (c) shows for small `a`; the complete planner is
//! [`crate::astar`].
//!
//! Exactly as SPEC.md fixes it, so that the oracle fixtures match point for
//! point: scores in f64 as written (`‖·‖ = sqrt(dx² + dy²)`, L the u8
//! value); staying wins a tie with moving; among moves a tie goes to the
//! smaller `‖q−g‖`, then to the first in row-major offset order; a diagonal
//! move needs both orthogonal neighbours free (no corner cutting); statuses
//! `reached`, `stuck` and `max_steps`.

use crate::grid::{self, MOVES};
use crate::path::{point_inside, point_value, ratio_entry, PlannedPath, Status};
use mmpipe_plugin_api::{
    params, AnyImage, ImageView, OpError, OpSchema, Operator, PixelFormat, Point, PortSpec, RunContext,
};

/// Runs the weighted planner on a land map from `start` to `goal`, taking
/// at most `max_steps` moves. `start` and `goal` must be inside the image
/// and free (checked by the operator).
pub fn plan(
    land: &ImageView<'_, u8>,
    start: (usize, usize),
    goal: (usize, usize),
    a: f64,
    max_steps: u64,
) -> PlannedPath {
    let (w, h) = (land.width(), land.height());
    let free = |x: usize, y: usize| land.get(x, y) > 0;
    let mut p = start;
    let mut points = vec![p];
    let status = loop {
        if p == goal {
            break Status::Reached;
        }
        if points.len() as u64 > max_steps {
            break Status::MaxSteps;
        }
        let dp = grid::euclid(p, goal);
        // The current best: staying, scored L(p)·exp(0) = L(p).
        let mut best_score = f64::from(land.get(p.0, p.1));
        let mut best: Option<((usize, usize), f64)> = None;
        for &mv in &MOVES {
            let Some(q) = grid::step(p.0, p.1, mv, w, h, free) else {
                continue;
            };
            let dq = grid::euclid(q, goal);
            let score = f64::from(land.get(q.0, q.1)) * (a * (dp - dq)).exp();
            let better = match best {
                // Staying keeps a tie.
                None => score > best_score,
                Some((_, best_dq)) => score > best_score || (score == best_score && dq < best_dq),
            };
            if better {
                best_score = score;
                best = Some((q, dq));
            }
        }
        match best {
            None => break Status::Stuck,
            Some((q, _)) => {
                p = q;
                points.push(q);
            }
        }
    };
    PlannedPath { status, points }
}

/// Reads a gray8 land-map input.
pub(crate) fn gray8<'a>(ctx: &RunContext<'a>, port: &str) -> Result<ImageView<'a, u8>, OpError> {
    match ctx.image(port)? {
        AnyImage::Gray8(v) => Ok(v),
        other => Err(OpError::unsupported_format(port, other.format())),
    }
}

/// Checks that point parameter `name` is inside the land map and not on an
/// obstacle (input errors: they depend on the image).
pub(crate) fn free_point(
    name: &str,
    point: Point,
    land: &ImageView<'_, u8>,
    what: &str,
) -> Result<(usize, usize), OpError> {
    let p = point_inside(name, point, land.width(), land.height())?;
    if land.get(p.0, p.1) == 0 {
        return Err(OpError::invalid_input(format!(
            "{name} [{}, {}] is on an obstacle ({what} value 0); choose a free pixel",
            p.0, p.1
        )));
    }
    Ok(p)
}

pub(crate) const PATH_DOC: &str =
    "Path table: status, points [[x, y], ...], steps, length (sqrt 2 diagonals), \
     min_clearance, mean_clearance (land-map values over every point, start and end included), goal";

params! {
    /// Parameters of `weighted_planner`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct WeightedParams {
        /// Start pixel [x, y] (x = column, y = row, origin top-left); must be free
        pub start: Point,
        /// Goal pixel [x, y] (x = column, y = row, origin top-left); must be free
        pub goal: Point,
        /// Goal attraction of Eq. 3 (0 <= a <= 1): higher reaches the goal more directly but
        /// closer to obstacles; the paper finds 0.1 a good compromise
        #[param(range(0.0, 1.0))]
        pub a: f64 = 0.1,
        /// Largest number of moves before the planner gives up with status "max_steps"
        pub max_steps: u64 = 100_000,
        /// Known optimal path length, if any (e.g. from a benchmark scenario); when > 0 the path
        /// table gets `ratio` = length / optimal
        #[param(at_least(0.0), unit("px"))]
        pub optimal: f64 = 0.0,
    }
}

/// `weighted_planner`: the planner of Eq. 3.
#[derive(Debug, Clone, Copy, Default)]
pub struct WeightedPlanner;

impl Operator for WeightedPlanner {
    type Params = WeightedParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "weighted_planner",
            "Weighted land-map planner (Eq. 3): steepest ascent of ln L(q) - a*|q - g| over the 3x3 neighbourhood",
        )
        .description(
            "At pixel p with goal g each candidate q of the 3x3 neighbourhood, p itself included, scores \
             L(q)*exp(a*(|p-g| - |q-g|)) (Eq. 3; L = land-map value, Euclidean distances, f64). The robot \
             moves to the best candidate; when that is p itself it stops (status \"stuck\"). Staying wins \
             a tie with moving; among moves a tie goes to the smaller |q-g|, then to the first in row-major \
             offset order (dy, dx) = (-1,-1), (-1,0), ..., (1,1). Moves are 8-connected without corner \
             cutting (a diagonal needs both orthogonal neighbours free) and never enter an obstacle (L = 0). \
             The walk cannot loop. Status \"reached\" at the goal, \"stuck\", or \"max_steps\". Large a \
             heads for the goal close to obstacles, small a keeps away from them and may stop early \
             (Fig. 5).",
        )
        .input(
            PortSpec::image("landmap", &[PixelFormat::Gray8])
                .doc("Land map, gray8: 0 = obstacle, higher = farther from obstacles (output of `landmap`)"),
        )
        .output(PortSpec::path("path").doc(PATH_DOC))
        .output(PortSpec::scalar("reached").doc("1.0 when the goal was reached, else 0.0 (a sweep metric)"))
    }

    fn run(&self, ctx: &RunContext<'_>, p: &WeightedParams) -> Result<(), OpError> {
        let land = gray8(ctx, "landmap")?;
        let start = free_point("start", p.start, &land, "land-map")?;
        let goal = free_point("goal", p.goal, &land, "land-map")?;
        let path = plan(&land, start, goal, p.a, p.max_steps);
        let metrics = path.metrics(&land);
        let mut extra = vec![("goal".to_string(), point_value(goal))];
        extra.extend(ratio_entry(&metrics, p.optimal));
        ctx.set_data("path", &path.to_value(&metrics, extra))?;
        ctx.set_scalar("reached", if path.status == Status::Reached { 1.0 } else { 0.0 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::landmap::{self, Options};
    use crate::testutil::random_map;
    use mmpipe_plugin_api::parallel::Serial;
    use mmpipe_plugin_api::{testing, ErrorKind, Image, StructuringElement, Value};
    use proptest::prelude::*;

    fn point(x: i64, y: i64) -> Value {
        Value::List(vec![Value::Int(x), Value::Int(y)])
    }

    #[test]
    fn open_field_goes_straight() {
        let land = Image::from_vec(9, 1, vec![255u8; 9]);
        let path = plan(&land.view(), (0, 0), (8, 0), 0.1, 100);
        assert_eq!(path.status, Status::Reached);
        assert_eq!(path.points.len(), 9);
    }

    #[test]
    fn staying_wins_ties_and_obstacles_stop() {
        // L drops towards the goal: with a = 0 the robot never moves.
        let land = Image::from_vec(3, 1, vec![200u8, 100, 255]);
        let path = plan(&land.view(), (0, 0), (2, 0), 0.0, 100);
        assert_eq!((path.status, path.points.len()), (Status::Stuck, 1));
        // Equal values and a = 0: staying wins the tie.
        let flat = Image::from_vec(3, 1, vec![50u8, 50, 50]);
        assert_eq!(plan(&flat.view(), (0, 0), (2, 0), 0.0, 100).status, Status::Stuck);
        // A wall between start and goal.
        let wall = Image::from_vec(3, 1, vec![50u8, 0, 50]);
        assert_eq!(plan(&wall.view(), (0, 0), (2, 0), 1.0, 100).status, Status::Stuck);
    }

    #[test]
    fn max_steps_is_a_status() {
        let land = Image::from_vec(9, 1, vec![255u8; 9]);
        let path = plan(&land.view(), (0, 0), (8, 0), 0.5, 3);
        assert_eq!((path.status, path.points.len()), (Status::MaxSteps, 4));
        assert_eq!(plan(&land.view(), (0, 0), (3, 0), 0.5, 3).status, Status::Reached);
    }

    #[test]
    fn move_ties_prefer_the_closer_then_row_major() {
        // From (1,1) towards (1,3) on a flat map with a = 1: (1,2) is closer
        // than (0,2) and (2,2), which tie with each other.
        let land = Image::from_vec(3, 4, vec![100u8; 12]);
        let path = plan(&land.view(), (1, 1), (1, 3), 1.0, 10);
        assert_eq!(path.points, vec![(1, 1), (1, 2), (1, 3)]);
        // (0, 1) and (2, 1) tie in score and distance: row-major order
        // picks (0, 1). Row 2 is a wall, so nothing else is better.
        #[rustfmt::skip]
        let land = Image::from_vec(3, 5, vec![
            10, 10, 10,
            100, 10, 100,
            0, 0, 0,
            50, 50, 50,
            50, 50, 50,
        ]);
        let path = plan(&land.view(), (1, 1), (1, 4), 0.5, 10);
        assert_eq!(path.status, Status::Stuck);
        assert_eq!(path.points, vec![(1, 1), (0, 1)]);
    }

    #[test]
    fn operator_checks_points_and_writes_the_table() {
        let land = Image::from_vec(4, 1, vec![10u8, 20, 0, 40]);
        let run = |start: Value, goal: Value| {
            testing::run(
                &WeightedPlanner,
                &[("landmap", land.clone().into())],
                &[("start", start), ("goal", goal), ("a", Value::Float(1.0))],
            )
        };
        let e = run(point(2, 0), point(0, 0)).unwrap_err();
        assert!(
            e.message.contains("start [2, 0] is on an obstacle"),
            "{}",
            e.message
        );
        assert_eq!(e.kind, ErrorKind::InvalidInput);
        let e = run(point(0, 0), point(9, 0)).unwrap_err();
        assert!(e.message.contains("goal [9, 0] is outside"), "{}", e.message);
        assert_eq!(e.kind, ErrorKind::InvalidInput);
        let e = testing::run(
            &WeightedPlanner,
            &[("landmap", land.clone().into())],
            &[
                ("start", point(0, 0)),
                ("goal", point(1, 0)),
                ("a", Value::Float(1.5)),
            ],
        )
        .unwrap_err();
        assert_eq!(
            (e.kind, e.message.as_str()),
            (ErrorKind::InvalidParam, "parameter `a` = 1.5 is out of range")
        );
        let out = run(point(0, 0), point(1, 0)).unwrap();
        let path = out.data("path");
        assert_eq!(path.get("status"), Some(&Value::Str("reached".into())));
        assert_eq!(path.get("steps"), Some(&Value::Int(1)));
        assert_eq!(path.get("mean_clearance"), Some(&Value::Float(15.0)));
        assert_eq!(out.scalar("reached"), 1.0);
    }

    fn check_path(land: &Image<u8>, path: &PlannedPath) -> Result<(), TestCaseError> {
        let mut seen = std::collections::HashSet::new();
        for (i, &(x, y)) in path.points.iter().enumerate() {
            prop_assert!(land.get(x, y) > 0, "point {i} ({x}, {y}) is an obstacle");
            prop_assert!(seen.insert((x, y)), "point {i} ({x}, {y}) visited twice");
            if i > 0 {
                let (px, py) = path.points[i - 1];
                let (dx, dy) = (x as i64 - px as i64, y as i64 - py as i64);
                prop_assert!(
                    dx.abs() <= 1 && dy.abs() <= 1 && (dx, dy) != (0, 0),
                    "move {i} is not 8-connected"
                );
                if dx != 0 && dy != 0 {
                    prop_assert!(
                        land.get(x, py) > 0 && land.get(px, y) > 0,
                        "move {i} cuts a corner"
                    );
                }
            }
        }
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        #[test]
        fn paths_are_valid(
            (w, h) in (2usize..40, 2usize..40),
            density in 0u32..45,
            seed in any::<u64>(),
            a in 0.0f64..=1.0,
            s in any::<(u16, u16, u16, u16)>(),
        ) {
            let map = random_map(w, h, density, seed);
            let se = StructuringElement::rect(3, 3).unwrap();
            let land = landmap::landmap(&map.view(), &se, &Options::default(), &Serial).unwrap();
            let start = (s.0 as usize % w, s.1 as usize % h);
            let goal = (s.2 as usize % w, s.3 as usize % h);
            prop_assume!(land.get(start.0, start.1) > 0 && land.get(goal.0, goal.1) > 0);
            let path = plan(&land.view(), start, goal, a, 10_000);
            prop_assert_eq!(path.points[0], start);
            prop_assert!(path.status != Status::MaxSteps);
            if path.status == Status::Reached {
                prop_assert_eq!(*path.points.last().unwrap(), goal);
            }
            check_path(&land, &path)?;
        }
    }
}
