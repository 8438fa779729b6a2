//! Jump Point Search: the `astar` planner's search when every move costs its
//! length (λ = 0), with the no-corner-cutting rule of [`crate::grid`].
//!
//! Why: on a grid of uniform cost most cells lie on many equally short
//! paths, and plain A* puts each of them on the open list. Jump Point Search
//! (Harabor and Grastien, 2011) keeps only the cells where an optimal path
//! may have to turn — the jump points — and walks the straight and diagonal
//! runs between them without touching the heap; it returns the same optimal
//! lengths with one heap entry per jump point instead of one per cell.
//!
//! The variant for maps where a diagonal needs both orthogonal neighbours
//! free (Harabor and Grastien's "no corner cutting" rules):
//!
//! * a **straight** run in direction `d` stops at a cell `c` when a side
//!   cell `c ± s` is free while the cell behind it, `c − d ± s`, is blocked:
//!   from behind, the side cell could only be reached by turning at `c`;
//! * a **diagonal** run stops at a cell from which one of its two straight
//!   components finds a jump point; it continues only while both
//!   orthogonal neighbours are free (no corner cutting), so a diagonal run
//!   never has forced neighbours of its own;
//! * a jump point reached by a straight move in `d` expands `d`, both sides
//!   `s` and the diagonals `d + s` (when `d` and `s` are free); one reached
//!   diagonally expands its two components and the diagonal itself.
//!
//! Each link of the resulting path is one straight or diagonal run, which
//! [`expand`] writes out cell by cell, so the path has the same form as A*'s.
//! The property tests hold the search to plain A* (equal costs) and to a
//! brute-force relaxation; `scen_tests` to the Moving AI optimal lengths.

use super::{Node, Planner};
use crate::grid::{octile, MOVES, SQRT_2};
use std::cmp::Reverse;

impl Planner {
    /// A straight run from `from` in direction `d` (±1 or ±padded width):
    /// the first jump point, or `None` when the run hits an obstacle.
    #[inline]
    fn jump_straight(&self, from: usize, d: isize, side: isize, goal: usize) -> Option<usize> {
        let open = &self.open;
        let mut i = from;
        loop {
            i = (i as isize + d) as usize;
            if open[i] == 0 {
                return None;
            }
            if i == goal {
                return Some(i);
            }
            let back = (i as isize - d) as usize;
            let (a, b) = ((i as isize - side) as usize, (i as isize + side) as usize);
            let (ba, bb) = ((back as isize - side) as usize, (back as isize + side) as usize);
            if (open[a] != 0 && open[ba] == 0) || (open[b] != 0 && open[bb] == 0) {
                return Some(i);
            }
        }
    }

    /// A diagonal run from `from` by `dx` (±1) and `dy` (± padded width),
    /// whose first step the caller has checked.
    #[inline]
    fn jump_diagonal(&self, from: usize, dx: isize, dy: isize, goal: usize) -> Option<usize> {
        let open = &self.open;
        let mut i = (from as isize + dx + dy) as usize;
        loop {
            if open[i] == 0 {
                return None;
            }
            if i == goal
                || self.jump_straight(i, dx, dy, goal).is_some()
                || self.jump_straight(i, dy, dx, goal).is_some()
            {
                return Some(i);
            }
            if open[(i as isize + dx) as usize] == 0 || open[(i as isize + dy) as usize] == 0 {
                return None;
            }
            i = (i as isize + dx + dy) as usize;
        }
    }

    /// The jump point reached by leaving `p` in direction `(dx, dy)` (each
    /// −1, 0 or 1; dy in rows), if the first move is legal.
    #[inline]
    fn jump(&self, p: usize, dx: isize, dy: isize, goal: usize) -> Option<usize> {
        let pw = self.pw as isize;
        let open = &self.open;
        let step = dx + dy * pw;
        if open[(p as isize + step) as usize] == 0 {
            return None;
        }
        match (dx, dy) {
            (0, _) => self.jump_straight(p, dy * pw, 1, goal),
            (_, 0) => self.jump_straight(p, dx, pw, goal),
            _ => {
                if open[(p as isize + dx) as usize] == 0 || open[(p as isize + dy * pw) as usize] == 0 {
                    return None;
                }
                self.jump_diagonal(p, dx, dy * pw, goal)
            }
        }
    }

    /// Jump Point Search from padded index `s` to `t`; the same contract as
    /// [`Planner::search`] for a map of uniform cost.
    pub(crate) fn search_jump_points(&mut self, s: usize, t: usize) -> Option<Vec<(usize, usize)>> {
        let pw = self.pw;
        let xy = |i: usize| (i % pw, i / pw);
        let goal_p = xy(t);
        self.reset();
        self.g[s] = 0.0;
        self.parent[s] = u32::MAX;
        self.heap
            .push(Reverse(Node::new(octile(xy(s), goal_p), 0.0, s as u32)));
        // The directions a node expands, by the direction it was reached
        // in; the start expands all eight, in row-major order.
        let mut dirs: Vec<(isize, isize)> = Vec::with_capacity(8);
        while let Some(Reverse(node)) = self.heap.pop() {
            let p = node.idx();
            if self.closed[p / 64] >> (p % 64) & 1 != 0 {
                continue;
            }
            self.closed[p / 64] |= 1 << (p % 64);
            if p == t {
                return Some(self.expand(s, t));
            }
            let gp = self.g[p];
            let (px, py) = xy(p);
            dirs.clear();
            if p == s {
                dirs.extend(MOVES.iter().map(|&(dx, dy)| (dx as isize, dy as isize)));
            } else {
                let (qx, qy) = xy(self.parent[p] as usize);
                let dx = (px as isize - qx as isize).signum();
                let dy = (py as isize - qy as isize).signum();
                if dx != 0 && dy != 0 {
                    dirs.extend_from_slice(&[(dx, 0), (0, dy), (dx, dy)]);
                } else if dx != 0 {
                    dirs.extend_from_slice(&[(dx, 0), (0, -1), (0, 1), (dx, -1), (dx, 1)]);
                } else {
                    dirs.extend_from_slice(&[(0, dy), (-1, 0), (1, 0), (-1, dy), (1, dy)]);
                }
            }
            for &(dx, dy) in &dirs {
                let Some(j) = self.jump(p, dx, dy, t) else {
                    continue;
                };
                if self.closed[j / 64] >> (j % 64) & 1 != 0 {
                    continue;
                }
                let (jx, jy) = xy(j);
                let run = jx.abs_diff(px).max(jy.abs_diff(py)) as f64;
                let ng = gp + if dx != 0 && dy != 0 { run * SQRT_2 } else { run };
                if ng < self.g[j] {
                    self.g[j] = ng;
                    self.parent[j] = p as u32;
                    self.heap
                        .push(Reverse(Node::new(ng + octile((jx, jy), goal_p), ng, j as u32)));
                }
            }
        }
        None
    }

    /// The path from `s` to `t` cell by cell (unpadded coordinates), each
    /// parent link being one straight or diagonal run.
    fn expand(&self, s: usize, t: usize) -> Vec<(usize, usize)> {
        let pw = self.pw;
        let mut points = Vec::new();
        let mut i = t;
        points.push((i % pw - 1, i / pw - 1));
        while i != s {
            let q = self.parent[i] as usize;
            let (x0, y0) = ((i % pw) as isize, (i / pw) as isize);
            let (x1, y1) = ((q % pw) as isize, (q / pw) as isize);
            let (sx, sy) = ((x1 - x0).signum(), (y1 - y0).signum());
            let (mut x, mut y) = (x0, y0);
            while (x, y) != (x1, y1) {
                x += sx;
                y += sy;
                points.push((x as usize - 1, y as usize - 1));
            }
            i = q;
        }
        points.reverse();
        points
    }
}
