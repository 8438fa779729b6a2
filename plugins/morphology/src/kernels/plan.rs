//! An SE prepared for the kernels ([`Plan`]): either a full rectangle, which
//! the separable passes handle, or a list of horizontal runs per SE row,
//! which the doubling tables handle.
//!
//! The SE is turned into a plan once per call, and clamped to the image
//! once, so that no band loop ever looks at the SE's offsets or at windows
//! larger than the image: which row producer runs, and how far each one
//! reaches, is fixed by the plan alone.

use mmpipe_plugin_api::{SeShape, StructuringElement};

/// One row of an SE: its vertical offset and its horizontal runs of
/// consecutive offsets `dx ∈ a..=b`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct SeRow {
    pub(super) dy: isize,
    pub(super) runs: Vec<(isize, isize)>,
}

/// An SE prepared for the kernels: the offsets `b` of a window over
/// `p + b`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) enum Plan {
    /// A full rectangle of half-sizes `rx`, `ry`: separable.
    Rect { rx: usize, ry: usize },
    /// Any other shape, as runs.
    Rows(Vec<SeRow>),
}

impl Plan {
    /// The plan for a window over `p + b`, `b ∈ se`.
    pub(super) fn new(se: &StructuringElement) -> Plan {
        if let SeShape::Rect { width, height } = *se.shape() {
            return Plan::Rect {
                rx: width / 2,
                ry: height / 2,
            };
        }
        let mut rows: Vec<SeRow> = Vec::new();
        // `offsets` is row-major, so runs come out in order.
        for (dx, dy) in se.offsets() {
            match rows.last_mut() {
                Some(row) if row.dy == dy => match row.runs.last_mut() {
                    Some(run) if run.1 + 1 == dx => run.1 = dx,
                    _ => row.runs.push((dx, dx)),
                },
                _ => rows.push(SeRow {
                    dy,
                    runs: vec![(dx, dx)],
                }),
            }
        }
        Plan::Rows(rows)
    }

    /// The same windows on a `w × h` image (both ≥ 1), with the work
    /// bounded: a rectangle wider or taller than the image covers all of it
    /// from every pixel, so its half-sizes are clamped; runs are clipped to
    /// the offsets that can reach a pixel of the row (`|dx| < w`), and SE
    /// rows that can reach no row (`|dy| ≥ h`) are dropped.
    pub(super) fn clamped(&self, w: usize, h: usize) -> Plan {
        match self {
            Plan::Rect { rx, ry } => Plan::Rect {
                rx: (*rx).min(w - 1),
                ry: (*ry).min(h - 1),
            },
            Plan::Rows(rows) => {
                let (w, h) = (w as isize, h as isize);
                Plan::Rows(
                    rows.iter()
                        .filter(|r| r.dy.abs() < h)
                        .map(|r| SeRow {
                            dy: r.dy,
                            runs: r
                                .runs
                                .iter()
                                .map(|&(a, b)| (a.max(-(w - 1)), b.min(w - 1)))
                                .filter(|&(a, b)| a <= b)
                                .collect(),
                        })
                        .filter(|r| !r.runs.is_empty())
                        .collect(),
                )
            }
        }
    }

    /// How many rows above and below an output row its window reads.
    pub(super) fn reach(&self) -> (usize, usize) {
        match self {
            Plan::Rect { ry, .. } => (*ry, *ry),
            Plan::Rows(rows) => {
                let dy = rows.iter().map(|r| r.dy);
                let up = dy.clone().min().unwrap_or(0).min(0).unsigned_abs();
                let down = dy.max().unwrap_or(0).max(0) as usize;
                (up, down)
            }
        }
    }

    /// Height of the vertical window (for band sizing).
    pub(super) fn rows_spanned(&self) -> usize {
        match self {
            Plan::Rect { ry, .. } => 2 * ry + 1,
            Plan::Rows(_) => 1,
        }
    }
}
