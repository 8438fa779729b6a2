//! The move rules every planner of this plugin shares (SPEC.md, "Moves for
//! every planner"): 8-connected moves, a diagonal move only when both
//! orthogonal neighbours are free (no corner cutting, the rule of the
//! Moving AI benchmarks), and neighbours visited in row-major offset order
//! `(dy, dx) = (−1,−1), (−1,0), (−1,1), (0,−1), (0,1), (1,−1), (1,0), (1,1)`,
//! which is also the documented tie-break order.

/// √2, the length of a diagonal move.
pub const SQRT_2: f64 = std::f64::consts::SQRT_2;

/// The eight moves `(dx, dy)`, in row-major offset order.
pub const MOVES: [(i64, i64); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (-1, 0),
    (1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

/// Length of the move `(dx, dy)`: 1 or √2.
#[inline]
pub fn move_length(dx: i64, dy: i64) -> f64 {
    if dx != 0 && dy != 0 {
        SQRT_2
    } else {
        1.0
    }
}

/// Where the move `(dx, dy)` from `(x, y)` lands, if it stays in the
/// `width × height` grid, lands on a free cell and, when diagonal, does not
/// cut a corner (both orthogonal neighbours free). `free(x, y)` is asked
/// only for cells inside the grid.
#[inline]
pub fn step(
    x: usize,
    y: usize,
    (dx, dy): (i64, i64),
    width: usize,
    height: usize,
    free: impl Fn(usize, usize) -> bool,
) -> Option<(usize, usize)> {
    let nx = x as i64 + dx;
    let ny = y as i64 + dy;
    if nx < 0 || ny < 0 || nx >= width as i64 || ny >= height as i64 {
        return None;
    }
    let (nx, ny) = (nx as usize, ny as usize);
    if !free(nx, ny) {
        return None;
    }
    if dx != 0 && dy != 0 && !(free(nx, y) && free(x, ny)) {
        return None;
    }
    Some((nx, ny))
}

/// Euclidean distance between two pixels, in f64 (`sqrt(dx² + dy²)`).
#[inline]
pub fn euclid(a: (usize, usize), b: (usize, usize)) -> f64 {
    let dx = a.0 as f64 - b.0 as f64;
    let dy = a.1 as f64 - b.1 as f64;
    (dx * dx + dy * dy).sqrt()
}

/// The octile distance: the length of the shortest 8-connected path on an
/// empty grid, `(max − min) + √2·min` of `|dx|, |dy|`.
#[inline]
pub fn octile(a: (usize, usize), b: (usize, usize)) -> f64 {
    let dx = a.0.abs_diff(b.0) as f64;
    let dy = a.1.abs_diff(b.1) as f64;
    let (lo, hi) = if dx < dy { (dx, dy) } else { (dy, dx) };
    (hi - lo) + SQRT_2 * lo
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_are_row_major() {
        let order: Vec<(i64, i64)> = MOVES.iter().map(|&(dx, dy)| (dy, dx)).collect();
        let mut sorted = order.clone();
        sorted.sort();
        assert_eq!(order, sorted);
    }

    #[test]
    fn corners_are_not_cut() {
        // 2x2 grid with the top-right cell blocked: the diagonal from the
        // top-left to the bottom-right would cut that corner.
        let free = |x: usize, y: usize| !(x == 1 && y == 0);
        assert_eq!(step(0, 0, (1, 1), 2, 2, free), None);
        assert_eq!(step(0, 0, (0, 1), 2, 2, free), Some((0, 1)));
        assert_eq!(step(0, 1, (1, 0), 2, 2, free), Some((1, 1)));
        assert_eq!(step(0, 0, (-1, 0), 2, 2, free), None);
    }

    #[test]
    fn octile_distance() {
        assert_eq!(octile((0, 0), (3, 0)), 3.0);
        assert!((octile((0, 0), (3, 5)) - (2.0 + 3.0 * SQRT_2)).abs() < 1e-12);
    }
}
