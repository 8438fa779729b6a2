//! A complete planner: A* over an 8-connected grid (SPEC.md, "Beyond the
//! paper").
//!
//! The paper's planners (Table 2, Eq. 3) are local: they follow the land
//! map uphill and may stop short of the goal. A robot also needs a planner
//! that finds a path whenever one exists, and that still prefers clearance.
//! This one searches the binary map with A*:
//!
//! * moves are 8-connected and a diagonal needs both orthogonal neighbours
//!   passable (no corner cutting, the Moving AI benchmark rule);
//! * a move into cell q costs its length (1 or √2) times
//!   `1 + λ·(1 − L(q)/255)`, L the land map (when connected): λ = 0 gives
//!   plain shortest paths, which reproduce the optimal lengths of the Moving
//!   AI `.scen` files; larger λ trades length for clearance;
//! * `clearance` forbids cells whose land-map value is below it: with a
//!   land map of step s by a square SE, `clearance = k·s` keeps the robot at
//!   least k pixels (chessboard) from every obstacle — a robot radius;
//! * the heuristic is the octile distance times the smallest cost factor on
//!   the map, admissible and consistent, so the first expansion of the goal
//!   is optimal.
//!
//! With λ = 0 every move costs its length and the search is Jump Point
//! Search ([`jump`]): the same optimal lengths with one heap entry per
//! turning point instead of one per cell (3–15× fewer operations on the
//! Moving AI maps, `docs/benchmarks-planning.md`). With λ > 0 the costs vary
//! per cell and the search is A* cell by cell.
//!
//! Deterministic: the open list is a binary heap ordered by f, then by
//! larger g (deeper nodes first), then by cell index, packed into one
//! 128-bit key; no hashing anywhere.
//! The search works on a copy of the map padded by one blocked cell on each
//! side, so neighbours need no bounds checks, with a flat g-score array, a
//! parent array and a bit vector for the closed set; nothing is allocated per
//! node, and a [`Planner`] reuses its buffers from one query to the next.

use crate::grid::{octile, SQRT_2};
use crate::path::{point_inside, point_value, ratio_entry, PlannedPath, Status};
use crate::weighted::{gray8, PATH_DOC};
use mmpipe_plugin_api::{
    params, CheckContext, ImageView, OpError, OpSchema, Operator, ParamError, PixelFormat, Point, PortSpec,
    RunContext,
};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

mod jump;

/// An open-list entry, packed into one integer so that the heap compares
/// a single key: f (as its f64 bits, which order like the values for
/// f ≥ 0), then larger g first (the complement of g's f32 bits), then the
/// smaller cell index. The heap (of `Reverse`) pops the smallest key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct Node(u128);

impl Node {
    #[inline]
    fn new(f: f64, g: f64, idx: u32) -> Self {
        Node((u128::from(f.to_bits()) << 64) | (u128::from(!(g as f32).to_bits()) << 32) | u128::from(idx))
    }

    #[inline]
    fn idx(self) -> usize {
        (self.0 & 0xffff_ffff) as usize
    }
}

/// A* over one map, reusable across queries.
#[derive(Debug, Clone)]
pub struct Planner {
    width: usize,
    height: usize,
    /// Padded width (`width + 2`).
    pw: usize,
    /// Padded passability: 1 = passable.
    open: Vec<u8>,
    /// Padded land-map values when the cost depends on them.
    land: Option<Vec<u8>>,
    /// Cost factor of each land-map value.
    factor: [f64; 256],
    /// Heuristic scale: the smallest cost factor of a passable cell.
    h_scale: f64,
    g: Vec<f64>,
    parent: Vec<u32>,
    closed: Vec<u64>,
    heap: BinaryHeap<Reverse<Node>>,
    /// Whether a search has written `g` and `closed` since they were made.
    used: bool,
}

impl Planner {
    /// Prepares a search over `map` (0 = obstacle), with step costs
    /// weighted by `lambda` and cells below `clearance` forbidden, both read
    /// from `land` (which must have the map's size when given).
    pub fn new(
        map: &ImageView<'_, u8>,
        land: Option<&ImageView<'_, u8>>,
        lambda: f64,
        clearance: u8,
    ) -> Self {
        let (w, h) = (map.width(), map.height());
        let pw = w + 2;
        let n = pw * (h + 2);
        let mut open = vec![0u8; n];
        let weighted = land.is_some() && lambda > 0.0;
        let mut padded_land = weighted.then(|| vec![0u8; n]);
        let mut factor = [1.0f64; 256];
        if weighted {
            for (v, f) in factor.iter_mut().enumerate() {
                *f = 1.0 + lambda * (1.0 - v as f64 / 255.0);
            }
        }
        let mut best_land = 0u8;
        for y in 0..h {
            let m = map.row(y);
            let l = land.map(|l| l.row(y));
            let base = (y + 1) * pw + 1;
            for x in 0..w {
                let lv = l.map_or(255, |l| l[x]);
                if m[x] != 0 && lv >= clearance {
                    open[base + x] = 1;
                    best_land = best_land.max(lv);
                }
                if let Some(pl) = padded_land.as_mut() {
                    pl[base + x] = lv;
                }
            }
        }
        let h_scale = if weighted { factor[best_land as usize] } else { 1.0 };
        Planner {
            width: w,
            height: h,
            pw,
            open,
            land: padded_land,
            factor,
            h_scale,
            g: vec![f64::INFINITY; n],
            parent: vec![u32::MAX; n],
            closed: vec![0u64; n.div_ceil(64)],
            heap: BinaryHeap::new(),
            used: false,
        }
    }

    /// Whether the search may enter `(x, y)` (inside, free, clear enough).
    pub fn is_passable(&self, x: usize, y: usize) -> bool {
        x < self.width && y < self.height && self.open[(y + 1) * self.pw + x + 1] != 0
    }

    /// The cheapest path from `start` to `goal` and its cost, or `None` when
    /// none exists. Both must be passable.
    ///
    /// On a map of uniform cost (no land-map weighting) this is Jump Point
    /// Search ([`jump`]), otherwise A* cell by cell; both return an optimal
    /// path, and the cost is the path's moves summed in order.
    pub fn search(
        &mut self,
        start: (usize, usize),
        goal: (usize, usize),
    ) -> Option<(Vec<(usize, usize)>, f64)> {
        if self.land.is_some() {
            return self.search_cell_by_cell(start, goal);
        }
        if !self.is_passable(start.0, start.1) || !self.is_passable(goal.0, goal.1) {
            return None;
        }
        let index = |(x, y): (usize, usize)| (y + 1) * self.pw + x + 1;
        let (s, t) = (index(start), index(goal));
        let points = self.search_jump_points(s, t)?;
        let mut cost = 0.0;
        for pair in points.windows(2) {
            let diagonal = pair[0].0 != pair[1].0 && pair[0].1 != pair[1].1;
            cost += if diagonal { SQRT_2 } else { 1.0 };
        }
        Some((points, cost))
    }

    /// Clears the search state of the previous query.
    fn reset(&mut self) {
        if self.used {
            self.g.fill(f64::INFINITY);
            self.closed.fill(0);
            self.heap.clear();
        }
        self.used = true;
    }

    /// Plain A*, one heap entry per improved cell: the search for weighted
    /// maps, and the reference Jump Point Search is tested against.
    pub fn search_cell_by_cell(
        &mut self,
        start: (usize, usize),
        goal: (usize, usize),
    ) -> Option<(Vec<(usize, usize)>, f64)> {
        if !self.is_passable(start.0, start.1) || !self.is_passable(goal.0, goal.1) {
            return None;
        }
        let pw = self.pw;
        let index = |(x, y): (usize, usize)| (y + 1) * pw + x + 1;
        let (s, t) = (index(start), index(goal));
        self.reset();
        let goal_p = (goal.0 + 1, goal.1 + 1);
        let h_scale = self.h_scale;
        let heuristic = |x: usize, y: usize| h_scale * octile((x, y), goal_p);
        self.g[s] = 0.0;
        self.parent[s] = u32::MAX;
        self.heap.push(Reverse(Node::new(
            heuristic(start.0 + 1, start.1 + 1),
            0.0,
            s as u32,
        )));
        let ipw = pw as isize;
        // Row-major move order; diagonals carry the indices of the two
        // orthogonal cells they pass.
        // (index offset, length, the two orthogonal cells for diagonals, dx, dy)
        let moves: [(isize, f64, isize, isize, isize, isize); 8] = [
            (-ipw - 1, SQRT_2, -ipw, -1, -1, -1),
            (-ipw, 1.0, 0, 0, 0, -1),
            (-ipw + 1, SQRT_2, -ipw, 1, 1, -1),
            (-1, 1.0, 0, 0, -1, 0),
            (1, 1.0, 0, 0, 1, 0),
            (ipw - 1, SQRT_2, ipw, -1, -1, 1),
            (ipw, 1.0, 0, 0, 0, 1),
            (ipw + 1, SQRT_2, ipw, 1, 1, 1),
        ];
        let open = &self.open;
        let land = self.land.as_deref();
        let factor = &self.factor;
        while let Some(Reverse(node)) = self.heap.pop() {
            let p = node.idx();
            if self.closed[p / 64] >> (p % 64) & 1 != 0 {
                continue;
            }
            self.closed[p / 64] |= 1 << (p % 64);
            if p == t {
                let mut points = Vec::new();
                let mut i = p;
                loop {
                    points.push((i % pw - 1, i / pw - 1));
                    if i == s {
                        break;
                    }
                    i = self.parent[i] as usize;
                }
                points.reverse();
                return Some((points, self.g[p]));
            }
            // The first pop of a cell carries its final (smallest) g.
            let gp = self.g[p];
            let (px, py) = ((p % pw) as isize, (p / pw) as isize);
            for &(off, len, a, b, dx, dy) in &moves {
                let q = (p as isize + off) as usize;
                if open[q] == 0 || self.closed[q / 64] >> (q % 64) & 1 != 0 {
                    continue;
                }
                if a != 0 && (open[(p as isize + a) as usize] == 0 || open[(p as isize + b) as usize] == 0) {
                    continue;
                }
                let cost = match land {
                    Some(l) => len * factor[l[q] as usize],
                    None => len,
                };
                let ng = gp + cost;
                if ng < self.g[q] {
                    self.g[q] = ng;
                    self.parent[q] = p as u32;
                    let f = ng + heuristic((px + dx) as usize, (py + dy) as usize);
                    self.heap.push(Reverse(Node::new(f, ng, q as u32)));
                }
            }
        }
        None
    }
}

params! {
    /// Parameters of `astar`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct AStarParams {
        /// Start pixel [x, y] (x = column, y = row, origin top-left); must be free
        pub start: Point,
        /// Goal pixel [x, y] (x = column, y = row, origin top-left); must be free
        pub goal: Point,
        /// Clearance weight: a move into q costs length*(1 + lambda*(1 - L(q)/255)); 0 = plain
        /// shortest paths
        #[param(at_least(0.0))]
        pub lambda: f64 = 0.0,
        /// Smallest land-map value a path may enter (cells below it are forbidden); 0 = no
        /// constraint
        #[param(unit("grey level"))]
        pub clearance: u8 = 0,
        /// Known optimal path length, if any (e.g. from a benchmark scenario); when > 0 the path
        /// table gets `ratio` = length / optimal
        #[param(at_least(0.0), unit("px"))]
        pub optimal: f64 = 0.0,
    }
    fn check(&self, ctx: &CheckContext<'_>) -> Result<(), ParamError> {
        // Both the clearance weight and the clearance bound read the land map.
        if ctx.is_connected("landmap") {
            return Ok(());
        }
        let needs_it = if self.lambda > 0.0 {
            "lambda"
        } else if self.clearance > 0 {
            "clearance"
        } else {
            return Ok(());
        };
        Err(ParamError::invalid(
            needs_it,
            "`lambda` > 0 and `clearance` > 0 need the `landmap` input: connect the output of `landmap`",
        ))
    }
}

/// `astar`: complete, clearance-aware shortest paths.
#[derive(Debug, Clone, Copy, Default)]
pub struct AStar;

impl Operator for AStar {
    type Params = AStarParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "astar",
            "Complete planner: A* over the 8-connected map, optionally trading length for land-map clearance",
        )
        .description(
            "Finds the cheapest 8-connected path from start to goal, or reports \"no_path\" when none \
             exists. A diagonal move needs both orthogonal neighbours passable (no corner cutting, as in \
             the Moving AI benchmarks). A move into cell q costs its length (1 or sqrt 2) times \
             1 + lambda*(1 - L(q)/255), L = land map: lambda = 0 gives shortest paths (the optimal lengths \
             of the Moving AI .scen files), larger lambda prefers clearance. Cells whose land-map value is \
             below `clearance` are forbidden (a robot radius: with a land map of step s, clearance k*s \
             keeps k dilations away from obstacles). Octile heuristic, deterministic tie-breaking (f, then \
             larger g, then row-major cell index); with lambda = 0, Jump Point Search (the same optimal \
             lengths, far fewer heap operations). Clearance statistics of the path come from the land \
             map when connected, else from the map.",
        )
        .input(
            PortSpec::image("map", &[PixelFormat::Gray8])
                .doc("Binary map, gray8: 0 = obstacle, non-zero = free"),
        )
        .input(
            PortSpec::image("landmap", &[PixelFormat::Gray8]).optional().doc(
                "Land map of the same size (output of `landmap`); needed for lambda > 0 or clearance > 0",
            ),
        )
        .output(PortSpec::path("path").doc(&format!(
            "{PATH_DOC}, cost (the weighted cost; the length when lambda = 0)"
        )))
        .output(PortSpec::scalar("reached").doc("1.0 when a path was found, else 0.0"))
    }

    fn run(&self, ctx: &RunContext<'_>, p: &AStarParams) -> Result<(), OpError> {
        let map = gray8(ctx, "map")?;
        let land = if ctx.has_input("landmap") {
            let l = gray8(ctx, "landmap")?;
            if (l.width(), l.height()) != (map.width(), map.height()) {
                return Err(OpError::invalid_input(format!(
                    "the land map is {}x{} but the map is {}x{}",
                    l.width(),
                    l.height(),
                    map.width(),
                    map.height()
                )));
            }
            Some(l)
        } else {
            None
        };
        let clearance = p.clearance;
        let planner_input = |name: &str, point: Point| -> Result<(usize, usize), OpError> {
            let p = point_inside(name, point, map.width(), map.height())?;
            if map.get(p.0, p.1) == 0 {
                return Err(OpError::invalid_input(format!(
                    "{name} [{}, {}] is on an obstacle of the map; choose a free pixel",
                    p.0, p.1
                )));
            }
            if let Some(l) = &land {
                let v = l.get(p.0, p.1);
                if v < clearance {
                    return Err(OpError::invalid_input(format!(
                        "{name} [{}, {}] has land-map value {v}, below the required clearance {clearance}",
                        p.0, p.1
                    )));
                }
            }
            Ok(p)
        };
        if (map.width() as u64 + 2) * (map.height() as u64 + 2) >= u64::from(u32::MAX) {
            return Err(OpError::limit(format!(
                "a {}x{} map is too large for the planner (at most 2^32 cells)",
                map.width(),
                map.height()
            )));
        }
        let start = planner_input("start", p.start)?;
        let goal = planner_input("goal", p.goal)?;
        let mut planner = Planner::new(&map, land.as_ref(), p.lambda, clearance);
        let (path, cost) = match planner.search(start, goal) {
            Some((points, cost)) => (
                PlannedPath {
                    status: Status::Reached,
                    points,
                },
                cost,
            ),
            None => (
                PlannedPath {
                    status: Status::NoPath,
                    points: Vec::new(),
                },
                0.0,
            ),
        };
        let metrics = path.metrics(land.as_ref().unwrap_or(&map));
        let mut extra = vec![
            ("goal".to_string(), point_value(goal)),
            ("cost".to_string(), mmpipe_plugin_api::Value::Float(cost)),
        ];
        extra.extend(ratio_entry(&metrics, p.optimal));
        ctx.set_data("path", &path.to_value(&metrics, extra))?;
        ctx.set_scalar("reached", if path.status == Status::Reached { 1.0 } else { 0.0 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{self, MOVES};
    use crate::testutil::random_map;
    use mmpipe_plugin_api::{params, schema_of, testing, ErrorKind, Image, Params, Value};
    use proptest::prelude::*;

    fn point(x: i64, y: i64) -> Value {
        Value::List(vec![Value::Int(x), Value::Int(y)])
    }

    /// Brute-force single-source costs: relax every cell until nothing
    /// changes (Bellman-Ford), with the same moves and costs.
    fn brute_force(
        map: &Image<u8>,
        land: Option<&Image<u8>>,
        lambda: f64,
        start: (usize, usize),
    ) -> Vec<f64> {
        let (w, h) = (map.width(), map.height());
        let free = |x: usize, y: usize| map.get(x, y) != 0;
        let mut d = vec![f64::INFINITY; w * h];
        d[start.1 * w + start.0] = 0.0;
        loop {
            let mut changed = false;
            for y in 0..h {
                for x in 0..w {
                    let dp = d[y * w + x];
                    if !free(x, y) || dp.is_infinite() {
                        continue;
                    }
                    for &mv in &MOVES {
                        if let Some((qx, qy)) = grid::step(x, y, mv, w, h, free) {
                            let f =
                                land.map_or(1.0, |l| 1.0 + lambda * (1.0 - f64::from(l.get(qx, qy)) / 255.0));
                            let c = dp + grid::move_length(mv.0, mv.1) * f;
                            if c < d[qy * w + qx] - 1e-12 {
                                d[qy * w + qx] = c;
                                changed = true;
                            }
                        }
                    }
                }
            }
            if !changed {
                return d;
            }
        }
    }

    #[test]
    fn open_grid_is_octile() {
        let map = Image::from_vec(10, 7, vec![255u8; 70]);
        let mut p = Planner::new(&map.view(), None, 0.0, 0);
        let (points, cost) = p.search((0, 0), (9, 6)).unwrap();
        assert!((cost - (3.0 + 6.0 * SQRT_2)).abs() < 1e-12);
        assert_eq!(points.first(), Some(&(0, 0)));
        assert_eq!(points.last(), Some(&(9, 6)));
        // Reuse of the buffers gives the same answer.
        assert_eq!(p.search((0, 0), (9, 6)).unwrap().0, points);
    }

    #[test]
    fn corners_are_not_cut() {
        #[rustfmt::skip]
        let map = Image::from_vec(2, 2, vec![
            255, 0,
            0, 255,
        ]);
        assert_eq!(
            Planner::new(&map.view(), None, 0.0, 0).search((0, 0), (1, 1)),
            None
        );
    }

    #[test]
    fn walled_off_goal_is_no_path() {
        #[rustfmt::skip]
        let map = Image::from_vec(5, 5, vec![
            255, 255, 255, 255, 255,
            255,   0,   0,   0, 255,
            255,   0, 255,   0, 255,
            255,   0,   0,   0, 255,
            255, 255, 255, 255, 255,
        ]);
        let out = testing::run(
            &AStar,
            &[("map", map.into())],
            &[("start", point(0, 0)), ("goal", point(2, 2))],
        )
        .unwrap();
        let path = out.data("path");
        assert_eq!(path.get("status"), Some(&Value::Str("no_path".into())));
        assert_eq!(path.get("points"), Some(&Value::List(vec![])));
        assert_eq!(out.scalar("reached"), 0.0);
    }

    #[test]
    fn clearance_forbids_cells_and_lambda_buys_clearance() {
        // A corridor 3 wide: with clearance the path keeps to the middle row.
        let map = Image::from_fn(9, 5, |_, y| if y == 0 || y == 4 { 0 } else { 255 });
        let land = Image::from_fn(9, 5, |_, y| match y {
            0 | 4 => 0,
            2 => 255,
            _ => 8,
        });
        let run = |params: &[(&str, Value)]| {
            testing::run(
                &AStar,
                &[("map", map.clone().into()), ("landmap", land.clone().into())],
                params,
            )
            .unwrap()
        };
        let out = run(&[
            ("start", point(0, 2)),
            ("goal", point(8, 2)),
            ("clearance", Value::Int(16)),
        ]);
        let path = out.data("path");
        assert_eq!(path.get("min_clearance"), Some(&Value::Float(255.0)));
        assert_eq!(path.get("length"), Some(&Value::Float(8.0)));
        let e = testing::run(
            &AStar,
            &[("map", map.clone().into()), ("landmap", land.clone().into())],
            &[
                ("start", point(0, 1)),
                ("goal", point(8, 2)),
                ("clearance", Value::Int(16)),
            ],
        )
        .unwrap_err();
        assert!(
            e.message.contains("below the required clearance"),
            "{}",
            e.message
        );
        // From row 1 to row 1: lambda > 0 makes the detour through row 2 pay.
        let plain = run(&[("start", point(0, 1)), ("goal", point(8, 1))]);
        assert_eq!(plain.data("path").get("min_clearance"), Some(&Value::Float(8.0)));
        let weighted = run(&[
            ("start", point(0, 1)),
            ("goal", point(8, 1)),
            ("lambda", Value::Float(10.0)),
        ]);
        let wp = weighted.data("path");
        assert!(wp.get("mean_clearance").unwrap().as_f64().unwrap() > 8.0);
        assert!(wp.get("length").unwrap().as_f64().unwrap() > 8.0);
    }

    #[test]
    fn inputs_are_checked() {
        let map = Image::from_vec(3, 1, vec![255u8, 0, 255]);
        let e = testing::run(
            &AStar,
            &[("map", map.clone().into())],
            &[("start", point(1, 0)), ("goal", point(0, 0))],
        )
        .unwrap_err();
        assert!(
            e.message.contains("start [1, 0] is on an obstacle"),
            "{}",
            e.message
        );
        assert_eq!(e.kind, ErrorKind::InvalidInput);
        let e = testing::run(
            &AStar,
            &[("map", map.clone().into())],
            &[("start", point(0, 0)), ("goal", point(3, 0))],
        )
        .unwrap_err();
        assert!(e.message.contains("goal [3, 0] is outside"), "{}", e.message);
        assert_eq!(e.kind, ErrorKind::InvalidInput);
        let e = testing::run(
            &AStar,
            &[("map", map.into())],
            &[
                ("start", point(0, 0)),
                ("goal", point(2, 0)),
                ("lambda", Value::Float(1.0)),
            ],
        )
        .unwrap_err();
        assert!(e.message.contains("need the `landmap` input"), "{}", e.message);
        assert_eq!(e.kind, ErrorKind::InvalidParam);
    }

    /// Decodes and checks parameters as the host's validator does, with
    /// the `map` input connected and `landmap` as given; a refusal as
    /// (parameter, message).
    fn validate(values: &[(&str, Value)], landmap: bool) -> Result<AStarParams, (String, String)> {
        let mut all = vec![
            ("start".to_string(), point(0, 0)),
            ("goal".to_string(), point(1, 0)),
        ];
        all.extend(values.iter().map(|(k, v)| (k.to_string(), v.clone())));
        params::decode::<AStarParams>(&schema_of(&AStar), &all, &[true, landmap])
            .map_err(|e| (e.param.clone(), e.to_string()))
    }

    #[test]
    fn lambda_and_clearance_need_the_landmap_at_validation() {
        assert!(validate(&[], false).is_ok());
        let weighted = [("lambda", Value::Float(0.5))];
        let bounded = [("clearance", Value::Int(16))];
        assert!(validate(&weighted, true).is_ok());
        assert!(validate(&bounded, true).is_ok());
        let needs =
            "`lambda` > 0 and `clearance` > 0 need the `landmap` input: connect the output of `landmap`";
        assert_eq!(
            validate(&weighted, false).unwrap_err(),
            ("lambda".into(), needs.into())
        );
        assert_eq!(
            validate(&bounded, false).unwrap_err(),
            ("clearance".into(), needs.into())
        );
        assert_eq!(
            validate(&[("clearance", Value::Int(256))], true).unwrap_err().1,
            "parameter `clearance` = 256 is out of range"
        );
    }

    #[test]
    fn the_planners_describe_their_shared_parameters_alike() {
        use crate::weighted::WeightedParams;
        let doc = |specs: &[mmpipe_plugin_api::ParamSpec], name: &str| {
            specs
                .iter()
                .find(|s| s.name == name)
                .map(|s| (s.doc.clone(), s.unit.clone()))
        };
        let (astar, weighted) = (AStarParams::specs(), WeightedParams::specs());
        let hill = crate::hill::HillClimbParams::specs();
        for name in ["start", "goal", "optimal"] {
            assert_eq!(doc(&astar, name), doc(&weighted, name), "{name}");
        }
        assert_eq!(doc(&hill, "start"), doc(&weighted, "start"));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        #[test]
        fn walled_off_goals_have_no_path(
            (w, h) in (3usize..20, 3usize..20),
            density in 0u32..30,
            seed in any::<u64>(),
            r in 1usize..3,
            s in any::<(u16, u16, u16, u16)>(),
        ) {
            // A ring of obstacles at chessboard radius r around the goal.
            let goal = (s.2 as usize % w, s.3 as usize % h);
            let mut map = random_map(w, h, density, seed);
            let ring = |x: usize, y: usize| x.abs_diff(goal.0).max(y.abs_diff(goal.1)) == r;
            for y in 0..h {
                for x in 0..w {
                    if ring(x, y) {
                        map.pixels_mut()[y * w + x] = 0;
                    }
                }
            }
            map.pixels_mut()[goal.1 * w + goal.0] = 255;
            let start = (s.0 as usize % w, s.1 as usize % h);
            let outside = start.0.abs_diff(goal.0).max(start.1.abs_diff(goal.1)) > r;
            prop_assume!(outside && map.get(start.0, start.1) != 0);
            prop_assert_eq!(Planner::new(&map.view(), None, 0.0, 0).search(start, goal), None);
        }

        #[test]
        fn jump_point_search_matches_cell_by_cell_a_star(
            (w, h) in (1usize..48, 1usize..48),
            density in 0u32..60,
            seed in any::<u64>(),
            clearance in prop_oneof![Just(0u8), 0u8..200],
            s in any::<(u16, u16, u16, u16)>(),
        ) {
            // Costs equal to plain A*'s, on maps from open to cluttered, with
            // a clearance bound (which only changes which cells are free).
            let start = (s.0 as usize % w, s.1 as usize % h);
            let goal = (s.2 as usize % w, s.3 as usize % h);
            let ends = |x: usize, y: usize| (x, y) == start || (x, y) == goal;
            let mut map = random_map(w, h, density, seed);
            for (x, y) in [start, goal] {
                map.pixels_mut()[y * w + x] = 255;
            }
            let land = Image::from_fn(w, h, |x, y| {
                if ends(x, y) { 255 } else { (crate::testutil::mix(seed ^ (y * w + x) as u64) % 256) as u8 }
            });
            let mut planner = Planner::new(&map.view(), Some(&land.view()), 0.0, clearance);
            let reference = planner.search_cell_by_cell(start, goal);
            let jumped = planner.search(start, goal);
            match (reference, jumped) {
                (None, None) => {}
                (Some((_, best)), Some((points, cost))) => {
                    prop_assert!((cost - best).abs() <= 1e-9 * best.max(1.0), "jump points {cost} vs A* {best}");
                    prop_assert_eq!(points[0], start);
                    prop_assert_eq!(*points.last().unwrap(), goal);
                    for pair in points.windows(2) {
                        let ((x0, y0), (x1, y1)) = (pair[0], pair[1]);
                        let mv = (x1 as i64 - x0 as i64, y1 as i64 - y0 as i64);
                        let free = |x: usize, y: usize| planner.is_passable(x, y);
                        prop_assert_eq!(grid::step(x0, y0, mv, w, h, free), Some((x1, y1)));
                    }
                }
                (r, j) => prop_assert!(false, "A* {:?} but jump points {:?}", r.map(|r| r.1), j.map(|j| j.1)),
            }
        }

        #[test]
        fn optimal_and_valid(
            (w, h) in (1usize..16, 1usize..16),
            density in 0u32..50,
            seed in any::<u64>(),
            lambda in prop_oneof![Just(0.0f64), 0.0f64..5.0],
            s in any::<(u16, u16, u16, u16)>(),
        ) {
            let map = random_map(w, h, density, seed);
            let land = Image::from_fn(w, h, |x, y| (crate::testutil::mix(seed ^ (y * w + x) as u64) % 256) as u8);
            let start = (s.0 as usize % w, s.1 as usize % h);
            let goal = (s.2 as usize % w, s.3 as usize % h);
            prop_assume!(map.get(start.0, start.1) != 0 && map.get(goal.0, goal.1) != 0);
            let use_land = lambda > 0.0;
            let mut planner = Planner::new(&map.view(), use_land.then(|| land.view()).as_ref(), lambda, 0);
            let best = brute_force(&map, use_land.then_some(&land), lambda, start)[goal.1 * w + goal.0];
            match planner.search(start, goal) {
                None => prop_assert!(best.is_infinite(), "no path found but one of cost {best} exists"),
                Some((points, cost)) => {
                    prop_assert!((cost - best).abs() <= 1e-9 * best.max(1.0), "cost {cost} vs optimal {best}");
                    prop_assert_eq!(points[0], start);
                    prop_assert_eq!(*points.last().unwrap(), goal);
                    let mut total = 0.0;
                    for pair in points.windows(2) {
                        let ((x0, y0), (x1, y1)) = (pair[0], pair[1]);
                        let mv = (x1 as i64 - x0 as i64, y1 as i64 - y0 as i64);
                        let free = |x: usize, y: usize| map.get(x, y) != 0;
                        prop_assert_eq!(grid::step(x0, y0, mv, w, h, free), Some((x1, y1)));
                        let f = if use_land { 1.0 + lambda * (1.0 - f64::from(land.get(x1, y1)) / 255.0) } else { 1.0 };
                        total += grid::move_length(mv.0, mv.1) * f;
                    }
                    prop_assert!((total - cost).abs() <= 1e-9 * cost.max(1.0));
                }
            }
        }
    }
}
