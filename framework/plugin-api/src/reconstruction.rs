//! Morphological reconstruction: Vincent's fast hybrid algorithm.
//!
//! The reconstruction by dilation of a marker J under a mask I (J ≤ I) is
//! the limit of geodesic dilations `J ← min(δ(J), I)` by the elementary
//! neighbourhood (4- or 8-connected): every regional maximum of J spreads
//! over the part of I that it can reach without climbing. Iterating that
//! costs one image pass per grey level of the longest winding path; Vincent
//! (IEEE TIP 2(2), 1993) does it in two raster scans and a FIFO queue:
//!
//! 1. raster scan: `J(p) ← min(I(p), max(J(p), J(q) for q ∈ N⁺(p)))`, N⁺ the
//!    neighbours before p in raster order;
//! 2. anti-raster scan: the same with N⁻, the neighbours after p; then p goes
//!    on the queue if some `q ∈ N⁻(p)` has `J(q) < J(p)` and `J(q) < I(q)`
//!    (it could still raise q);
//! 3. while the queue is not empty: pop p; for each neighbour q with
//!    `J(q) < J(p)` and `J(q) ≠ I(q)`: `J(q) ← min(J(p), I(q))`, push q.
//!
//! The scans settle most of the image; the queue repairs what winds against
//! both scan orders. Reconstruction by erosion is the dual (`J ≥ I`, min and
//! max exchanged); it is computed here as the reconstruction by dilation of
//! the flipped images (`MAX − v` for integers, `−v` for floats), which is
//! exact in every format. The images are padded by one pixel whose marker
//! and mask are both the lowest level, so a border pixel never changes and
//! no neighbour needs a bounds check; outside the image is thus ignored,
//! as in `skimage.morphology.reconstruction` (which pads with the marker's
//! minimum, to the same effect).
//!
//! [`reconstruct_by_iteration`] is the literal definition (geodesic
//! dilations until nothing changes), kept as the reference the property
//! tests of the `geodesic` plugin hold the fast algorithm to.
//!
//! Why in the plugin API: reconstruction is the building block of every
//! operator that propagates values under a constraint (hole filling,
//! hysteresis, h-extrema, the hysteresis step of an edge detector), and
//! plugins cannot depend on one another's libraries (each exports its own
//! entry point), so the kernel lives here, beside the other shared pieces
//! (`parallel`, `se`, `compare`).

use std::collections::VecDeque;

/// A grey level the reconstruction works on: totally ordered on the values
/// it is given (NaN is refused before), with a lowest level and an
/// order-reversing flip for the dual.
pub trait Level: Copy + PartialOrd + Send + Sync + std::fmt::Debug + 'static {
    /// The lowest level (for floats −∞).
    const LOWEST: Self;
    /// The highest level (for floats +∞).
    const HIGHEST: Self;
    /// An order-reversing bijection (`MAX − v`, or `−v`).
    fn flip(self) -> Self;
    /// Whether the value is NaN (never for integers).
    fn is_nan(self) -> bool;
    /// The value as an `f64` (exact for every implementing type).
    fn to_f64(self) -> f64;
}

/// `Level` for unsigned integers: flipping is `MAX − v`, nothing is NaN.
macro_rules! unsigned_level {
    ($($t:ty),*) => {$(
        impl Level for $t {
            const LOWEST: Self = 0;
            const HIGHEST: Self = <$t>::MAX;
            #[inline]
            fn flip(self) -> Self {
                <$t>::MAX - self
            }
            fn is_nan(self) -> bool {
                false
            }
            fn to_f64(self) -> f64 {
                f64::from(self)
            }
        }
    )*};
}

/// `Level` for floats: ±∞ are the extremes and flipping is negation.
macro_rules! float_level {
    ($($t:ident),*) => {$(
        impl Level for $t {
            const LOWEST: Self = $t::NEG_INFINITY;
            const HIGHEST: Self = $t::INFINITY;
            #[inline]
            fn flip(self) -> Self {
                -self
            }
            fn is_nan(self) -> bool {
                $t::is_nan(self)
            }
            fn to_f64(self) -> f64 {
                f64::from(self)
            }
        }
    )*};
}

unsigned_level!(u8, u16);
float_level!(f32, f64);

/// Which reconstruction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// By dilation: marker ≤ mask; regional maxima of the marker spread
    /// under the mask.
    Dilation,
    /// By erosion: marker ≥ mask; regional minima spread above it.
    Erosion,
}

/// The elementary neighbourhood.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Connectivity {
    /// The four edge neighbours.
    Four,
    /// The eight edge and corner neighbours.
    Eight,
}

impl Connectivity {
    /// From the parameter value 4 or 8.
    pub fn from_count(n: u8) -> Option<Self> {
        match n {
            4 => Some(Connectivity::Four),
            8 => Some(Connectivity::Eight),
            _ => None,
        }
    }
}

/// Why the inputs cannot be reconstructed.
#[derive(Debug, Clone, PartialEq)]
pub enum InputError {
    /// Marker and mask differ in size.
    Size {
        /// The marker's (width, height).
        marker: (usize, usize),
        /// The mask's (width, height).
        mask: (usize, usize),
    },
    /// The marker is on the wrong side of the mask at a pixel: above it for
    /// a reconstruction by dilation, below it for one by erosion.
    Order {
        /// The first such pixel in raster order.
        at: (usize, usize),
        /// Marker and mask values there.
        marker: f64,
        /// See `marker`.
        mask: f64,
    },
    /// A NaN in the named input (`"marker"` or `"mask"`).
    NaN {
        /// Which input.
        input: &'static str,
        /// The first NaN in raster order.
        at: (usize, usize),
    },
}

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            InputError::Size { marker, mask } => write!(
                f,
                "the marker is {}x{} but the mask is {}x{}; they must have the same size",
                marker.0, marker.1, mask.0, mask.1
            ),
            InputError::Order { at, marker, mask } => write!(
                f,
                "the marker ({marker}) is on the wrong side of the mask ({mask}) at [{}, {}]",
                at.0, at.1
            ),
            InputError::NaN { input, at } => write!(
                f,
                "the {input} is NaN at [{}, {}]; reconstruction needs ordered values",
                at.0, at.1
            ),
        }
    }
}

/// A row-major image of levels, `width × height`, as the kernels take it.
#[derive(Debug, Clone, PartialEq)]
pub struct Levels<T> {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `height` rows of `width` values.
    pub data: Vec<T>,
}

impl<T: Level> Levels<T> {
    /// From rows (each at least `width` long).
    pub fn from_rows<'r>(width: usize, height: usize, rows: impl Iterator<Item = &'r [T]>) -> Self {
        let mut data = Vec::with_capacity(width * height);
        for row in rows.take(height) {
            data.extend_from_slice(&row[..width]);
        }
        Levels { width, height, data }
    }

    /// From a function of (x, y).
    pub fn from_fn(width: usize, height: usize, f: impl Fn(usize, usize) -> T) -> Self {
        let data = (0..width * height).map(|i| f(i % width, i / width)).collect();
        Levels { width, height, data }
    }

    /// Value at (x, y).
    pub fn get(&self, x: usize, y: usize) -> T {
        self.data[y * self.width + x]
    }
}

/// The first NaN of an image, in raster order.
fn first_nan<T: Level>(img: &Levels<T>) -> Option<(usize, usize)> {
    img.data
        .iter()
        .position(|v| v.is_nan())
        .map(|i| (i % img.width, i / img.width))
}

/// Checks sizes, NaNs and the order of marker and mask.
pub fn check_inputs<T: Level>(
    marker: &Levels<T>,
    mask: &Levels<T>,
    method: Method,
) -> Result<(), InputError> {
    if (marker.width, marker.height) != (mask.width, mask.height) {
        return Err(InputError::Size {
            marker: (marker.width, marker.height),
            mask: (mask.width, mask.height),
        });
    }
    if let Some(at) = first_nan(marker) {
        return Err(InputError::NaN { input: "marker", at });
    }
    if let Some(at) = first_nan(mask) {
        return Err(InputError::NaN { input: "mask", at });
    }
    let wrong = |j: T, i: T| match method {
        Method::Dilation => j > i,
        Method::Erosion => j < i,
    };
    if let Some(k) = marker
        .data
        .iter()
        .zip(&mask.data)
        .position(|(&j, &i)| wrong(j, i))
    {
        return Err(InputError::Order {
            at: (k % mask.width, k / mask.width),
            marker: marker.data[k].to_f64(),
            mask: mask.data[k].to_f64(),
        });
    }
    Ok(())
}

#[inline]
fn max<T: Level>(a: T, b: T) -> T {
    if b > a {
        b
    } else {
        a
    }
}

#[inline]
fn min<T: Level>(a: T, b: T) -> T {
    if b < a {
        b
    } else {
        a
    }
}

/// The reconstruction of `marker` under (by dilation) or above (by erosion)
/// `mask`, by Vincent's hybrid algorithm.
pub fn reconstruct<T: Level>(
    marker: &Levels<T>,
    mask: &Levels<T>,
    method: Method,
    connectivity: Connectivity,
) -> Result<Levels<T>, InputError> {
    check_inputs(marker, mask, method)?;
    let (w, h) = (mask.width, mask.height);
    let flip = method == Method::Erosion;
    let level = |v: T| if flip { v.flip() } else { v };
    let pw = w + 2;
    let n = pw * (h + 2);
    let mut j = vec![T::LOWEST; n];
    let mut m = vec![T::LOWEST; n];
    for y in 0..h {
        let base = (y + 1) * pw + 1;
        for x in 0..w {
            j[base + x] = level(marker.data[y * w + x]);
            m[base + x] = level(mask.data[y * w + x]);
        }
    }
    dilate_under(&mut j, &m, w, h, connectivity);
    let mut data = Vec::with_capacity(w * h);
    for y in 0..h {
        let base = (y + 1) * pw + 1;
        data.extend(j[base..base + w].iter().map(|&v| level(v)));
    }
    Ok(Levels {
        width: w,
        height: h,
        data,
    })
}

/// Offsets of the neighbours before p in raster order (N⁺) in a padded
/// image of row length `pw`; those after p (N⁻) are their negations.
fn before(pw: usize, connectivity: Connectivity) -> Vec<isize> {
    let pw = pw as isize;
    match connectivity {
        Connectivity::Four => vec![-1, -pw],
        Connectivity::Eight => vec![-1, -pw - 1, -pw, -pw + 1],
    }
}

/// Vincent's three phases on padded images (`j ≤ m`, border = LOWEST).
fn dilate_under<T: Level>(j: &mut [T], m: &[T], w: usize, h: usize, connectivity: Connectivity) {
    let pw = w + 2;
    let plus = before(pw, connectivity);
    let minus: Vec<isize> = plus.iter().map(|o| -o).collect();
    let all: Vec<isize> = plus.iter().chain(&minus).copied().collect();
    let at = |p: usize, o: isize| (p as isize + o) as usize;
    // 1. Raster scan.
    for y in 1..=h {
        for p in y * pw + 1..y * pw + 1 + w {
            let mut v = j[p];
            for &o in &plus {
                v = max(v, j[at(p, o)]);
            }
            j[p] = min(v, m[p]);
        }
    }
    // 2. Anti-raster scan, queueing the pixels that can still raise a
    // neighbour after them.
    let mut queue = VecDeque::new();
    for y in (1..=h).rev() {
        for p in (y * pw + 1..y * pw + 1 + w).rev() {
            let mut v = j[p];
            for &o in &minus {
                v = max(v, j[at(p, o)]);
            }
            let v = min(v, m[p]);
            j[p] = v;
            if minus.iter().any(|&o| {
                let q = at(p, o);
                j[q] < v && j[q] < m[q]
            }) {
                queue.push_back(p);
            }
        }
    }
    // 3. Propagation.
    while let Some(p) = queue.pop_front() {
        let v = j[p];
        for &o in &all {
            let q = at(p, o);
            if j[q] < v && m[q] != j[q] {
                j[q] = min(v, m[q]);
                queue.push_back(q);
            }
        }
    }
}

/// The literal definition: geodesic dilations (or erosions) by the
/// elementary neighbourhood until nothing changes. Quadratic; the
/// reference for tests.
pub fn reconstruct_by_iteration<T: Level>(
    marker: &Levels<T>,
    mask: &Levels<T>,
    method: Method,
    connectivity: Connectivity,
) -> Result<Levels<T>, InputError> {
    check_inputs(marker, mask, method)?;
    let (w, h) = (mask.width, mask.height);
    let mut j = marker.data.clone();
    let neighbours: &[(isize, isize)] = match connectivity {
        Connectivity::Four => &[(0, -1), (-1, 0), (1, 0), (0, 1)],
        Connectivity::Eight => &[
            (-1, -1),
            (0, -1),
            (1, -1),
            (-1, 0),
            (1, 0),
            (-1, 1),
            (0, 1),
            (1, 1),
        ],
    };
    loop {
        let mut next = j.clone();
        for y in 0..h {
            for x in 0..w {
                let mut v = j[y * w + x];
                for &(dx, dy) in neighbours {
                    let (qx, qy) = (x as isize + dx, y as isize + dy);
                    if qx < 0 || qy < 0 || qx >= w as isize || qy >= h as isize {
                        continue;
                    }
                    let q = j[qy as usize * w + qx as usize];
                    v = match method {
                        Method::Dilation => max(v, q),
                        Method::Erosion => min(v, q),
                    };
                }
                let i = mask.data[y * w + x];
                next[y * w + x] = match method {
                    Method::Dilation => min(v, i),
                    Method::Erosion => max(v, i),
                };
            }
        }
        if next == j {
            return Ok(Levels {
                width: w,
                height: h,
                data: j,
            });
        }
        j = next;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn levels<T: Level>(w: usize, h: usize, v: Vec<T>) -> Levels<T> {
        Levels {
            width: w,
            height: h,
            data: v,
        }
    }

    #[test]
    fn a_marker_spreads_over_its_connected_plateau_only() {
        // Two plateaus of 9 joined diagonally; the marker in the left one
        // crosses the corner with 8-connectivity and not with 4.
        let mask = levels(4, 2, vec![9u8, 0, 0, 0, 0, 9, 9, 0]);
        let marker = levels(4, 2, vec![9u8, 0, 0, 0, 0, 0, 0, 0]);
        let eight = reconstruct(&marker, &mask, Method::Dilation, Connectivity::Eight).unwrap();
        assert_eq!(eight.data, vec![9, 0, 0, 0, 0, 9, 9, 0]);
        let four = reconstruct(&marker, &mask, Method::Dilation, Connectivity::Four).unwrap();
        assert_eq!(four.data, vec![9, 0, 0, 0, 0, 0, 0, 0]);
    }

    #[test]
    fn a_winding_path_needs_the_queue() {
        // A spiral corridor that runs against both scan orders.
        let rows = [
            "#########",
            "#.......#",
            "#.#####.#",
            "#.#...#.#",
            "#.#.#.#.#",
            "#.#.#...#",
            "#.#.#####",
            "#...#....",
        ];
        let (w, h) = (rows[0].len(), rows.len());
        let mask = Levels::from_fn(
            w,
            h,
            |x, y| if rows[y].as_bytes()[x] == b'.' { 200u8 } else { 10 },
        );
        let marker = Levels::from_fn(w, h, |x, y| if (x, y) == (3, 4) { 200u8 } else { 0 });
        for c in [Connectivity::Four, Connectivity::Eight] {
            let fast = reconstruct(&marker, &mask, Method::Dilation, c).unwrap();
            let slow = reconstruct_by_iteration(&marker, &mask, Method::Dilation, c).unwrap();
            assert_eq!(fast, slow);
        }
    }

    #[test]
    fn inputs_are_checked() {
        let a = levels(2, 1, vec![1u8, 5]);
        let b = levels(2, 1, vec![2u8, 4]);
        assert_eq!(
            reconstruct(&a, &b, Method::Dilation, Connectivity::Eight),
            Err(InputError::Order {
                at: (1, 0),
                marker: 5.0,
                mask: 4.0
            })
        );
        assert_eq!(
            reconstruct(&a, &b, Method::Erosion, Connectivity::Eight),
            Err(InputError::Order {
                at: (0, 0),
                marker: 1.0,
                mask: 2.0
            })
        );
        let c = levels(1, 2, vec![1u8, 5]);
        assert!(matches!(
            reconstruct(&a, &c, Method::Dilation, Connectivity::Four),
            Err(InputError::Size { .. })
        ));
        let nan = levels(2, 1, vec![0.0f32, f32::NAN]);
        assert_eq!(
            reconstruct(
                &nan,
                &levels(2, 1, vec![1.0f32, 1.0]),
                Method::Dilation,
                Connectivity::Four
            ),
            Err(InputError::NaN {
                input: "marker",
                at: (1, 0)
            })
        );
    }
}
