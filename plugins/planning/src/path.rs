//! Planned paths and their metrics, shared by every planner.
//!
//! A path crosses a pipeline edge (port kind `path`) as a table with, in
//! this order: `status` (string), `points` (list of `[x, y]`), `steps`
//! (int, the number of moves), `length` (float, 1 per straight move and √2
//! per diagonal one), `min_clearance` and `mean_clearance` (floats: the
//! minimum and the mean land-map value over *every* point of the path, the
//! start and the last point included), then planner-specific entries
//! (`goal`, `cost`, `ratio`). The clearance convention is the one the
//! oracle fixtures use: a path of `n` points averages `n` values. An empty
//! path (`no_path`) has 0 steps, length 0 and clearances 0.

use crate::grid::move_length;
use mmpipe_plugin_api::{ImageView, OpError, Point, Value};

/// Why a planner stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// The goal was reached.
    Reached,
    /// No candidate move was better than staying (weighted planner) or
    /// qualified (hill climbing).
    Stuck,
    /// The step limit was hit first.
    MaxSteps,
    /// Hill climbing reached the image border.
    Edge,
    /// The complete planner proved that no path exists.
    NoPath,
}

impl Status {
    /// The name written in the path table.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Reached => "reached",
            Status::Stuck => "stuck",
            Status::MaxSteps => "max_steps",
            Status::Edge => "edge",
            Status::NoPath => "no_path",
        }
    }
}

/// A planner's result: why it stopped and the pixels it visited, in order
/// (start first).
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedPath {
    /// Why the planner stopped.
    pub status: Status,
    /// `(x, y)` pixels from the start to where the planner stopped.
    pub points: Vec<(usize, usize)>,
}

/// The metrics of SPEC.md ("Path metrics for every planner").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathMetrics {
    /// Number of moves (points − 1, 0 for an empty path).
    pub steps: usize,
    /// Sum of the move lengths (1 straight, √2 diagonal).
    pub length: f64,
    /// Minimum land-map value over every point of the path.
    pub min_clearance: f64,
    /// Mean land-map value over every point of the path.
    pub mean_clearance: f64,
}

impl PlannedPath {
    /// Steps, length and clearance statistics, with clearances read from
    /// `clearance` (the land map, or the binary map when there is none).
    pub fn metrics(&self, clearance: &ImageView<'_, u8>) -> PathMetrics {
        let steps = self.points.len().saturating_sub(1);
        let length = self
            .points
            .windows(2)
            .map(|w| move_length(w[1].0 as i64 - w[0].0 as i64, w[1].1 as i64 - w[0].1 as i64))
            // Not `sum()`: the float sum of nothing is -0.0, which would be
            // printed as the length of an empty path.
            .fold(0.0, |total, step| total + step);
        if self.points.is_empty() {
            return PathMetrics {
                steps,
                length,
                min_clearance: 0.0,
                mean_clearance: 0.0,
            };
        }
        let mut min = u8::MAX;
        let mut sum = 0u64;
        for &(x, y) in &self.points {
            let v = clearance.get(x, y);
            min = min.min(v);
            sum += u64::from(v);
        }
        PathMetrics {
            steps,
            length,
            min_clearance: f64::from(min),
            mean_clearance: sum as f64 / self.points.len() as f64,
        }
    }

    /// The path as the table that travels on `path` edges (see the module
    /// docs), followed by `extra` entries.
    pub fn to_value(&self, metrics: &PathMetrics, extra: Vec<(String, Value)>) -> Value {
        let points = self
            .points
            .iter()
            .map(|&(x, y)| Value::List(vec![Value::Int(x as i64), Value::Int(y as i64)]))
            .collect();
        let mut entries = vec![
            ("status".to_string(), Value::Str(self.status.as_str().to_string())),
            ("points".to_string(), Value::List(points)),
            ("steps".to_string(), Value::Int(metrics.steps as i64)),
            ("length".to_string(), Value::Float(metrics.length)),
            ("min_clearance".to_string(), Value::Float(metrics.min_clearance)),
            ("mean_clearance".to_string(), Value::Float(metrics.mean_clearance)),
        ];
        entries.extend(extra);
        Value::Table(entries)
    }
}

/// A point entry `[x, y]` for the extra table entries.
pub fn point_value((x, y): (usize, usize)) -> Value {
    Value::List(vec![Value::Int(x as i64), Value::Int(y as i64)])
}

/// The extra `ratio` entry (length / known optimal length) when `optimal`
/// is positive.
pub fn ratio_entry(metrics: &PathMetrics, optimal: f64) -> Option<(String, Value)> {
    (optimal > 0.0).then(|| ("ratio".to_string(), Value::Float(metrics.length / optimal)))
}

/// Checks that point parameter `name` lies inside a `width × height` image
/// (an input error otherwise, naming the point).
pub fn point_inside(name: &str, p: Point, width: usize, height: usize) -> Result<(usize, usize), OpError> {
    check_inside(name, (p.x, p.y), width, height)
}

/// Checks that `(x, y)` lies in a `width × height` image.
pub fn check_inside(
    name: &str,
    (x, y): (i64, i64),
    width: usize,
    height: usize,
) -> Result<(usize, usize), OpError> {
    if x < 0 || y < 0 || x as u64 >= width as u64 || y as u64 >= height as u64 {
        return Err(OpError::invalid_input(format!(
            "{name} [{x}, {y}] is outside the {width}x{height} map (x must be in 0..{width}, y in 0..{height})"
        )));
    }
    Ok((x as usize, y as usize))
}

/// A path read back from a `path` edge: status, points and (when the
/// planner recorded it) the goal.
#[derive(Debug, Clone, PartialEq)]
pub struct PathInput {
    /// The `status` entry.
    pub status: String,
    /// The `points` entry.
    pub points: Vec<(i64, i64)>,
    /// The `goal` entry, if any.
    pub goal: Option<(i64, i64)>,
}

fn as_point(v: &Value) -> Option<(i64, i64)> {
    match v.as_list()? {
        [x, y] => Some((x.as_i64()?, y.as_i64()?)),
        _ => None,
    }
}

/// Parses a path table (see the module docs).
pub fn parse_path(v: &Value) -> Result<PathInput, String> {
    let status = v
        .get("status")
        .and_then(Value::as_str)
        .ok_or("the path has no `status` string")?
        .to_string();
    let points = v
        .get("points")
        .and_then(Value::as_list)
        .ok_or("the path has no `points` list")?
        .iter()
        .enumerate()
        .map(|(i, p)| as_point(p).ok_or_else(|| format!("point {i} of the path is not [x, y]")))
        .collect::<Result<Vec<_>, _>>()?;
    let goal = match v.get("goal") {
        None => None,
        Some(g) => Some(as_point(g).ok_or("the path's `goal` is not [x, y]")?),
    };
    Ok(PathInput { status, points, goal })
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmpipe_plugin_api::Image;

    #[test]
    fn an_empty_or_one_point_path_has_length_plus_zero() {
        let map = Image::from_fn(3, 3, |_, _| 255u8);
        for points in [vec![], vec![(1, 1)]] {
            let path = PlannedPath {
                status: Status::NoPath,
                points,
            };
            let length = path.metrics(&map.view()).length;
            assert!(length == 0.0 && length.is_sign_positive(), "{length}");
        }
    }

    #[test]
    fn metrics_count_every_point() {
        let land = Image::from_vec(3, 2, vec![10u8, 20, 30, 40, 50, 60]);
        let path = PlannedPath {
            status: Status::Reached,
            points: vec![(0, 0), (1, 1), (2, 1)],
        };
        let m = path.metrics(&land.view());
        assert_eq!(m.steps, 2);
        assert!((m.length - (1.0 + std::f64::consts::SQRT_2)).abs() < 1e-15);
        assert_eq!(m.min_clearance, 10.0);
        assert_eq!(m.mean_clearance, 40.0);
        let v = path.to_value(&m, vec![("goal".into(), point_value((2, 1)))]);
        let back = parse_path(&v).unwrap();
        assert_eq!(back.points, vec![(0, 0), (1, 1), (2, 1)]);
        assert_eq!(back.goal, Some((2, 1)));
        let keys: Vec<&str> = v.as_table().unwrap().iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(
            keys,
            [
                "status",
                "points",
                "steps",
                "length",
                "min_clearance",
                "mean_clearance",
                "goal"
            ]
        );
    }

    #[test]
    fn empty_paths_have_zero_metrics() {
        let land = Image::from_vec(1, 1, vec![7u8]);
        let path = PlannedPath {
            status: Status::NoPath,
            points: vec![],
        };
        let m = path.metrics(&land.view());
        assert_eq!(
            (m.steps, m.length, m.min_clearance, m.mean_clearance),
            (0, 0.0, 0.0, 0.0)
        );
    }

    #[test]
    fn outside_points_are_named() {
        let e = check_inside("goal", (5, -1), 4, 4).unwrap_err();
        assert!(e.message.contains("goal [5, -1]"), "{}", e.message);
    }
}
