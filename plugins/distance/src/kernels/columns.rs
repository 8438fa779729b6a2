//! Pass 1 of the separable transforms: for every pixel, the distance along
//! its column to the nearest target pixel ([`vertical_pass`]).
//!
//! The column distances are never stored for the whole image. Each band of
//! [`BAND`] rows keeps its band-local distances in `u8` (a forward and a
//! backward scan along whole rows, 16 columns per SSE2 instruction, the
//! band staying in L2 between the two), and the carries between bands are
//! chained through the bands' first and last rows; any row of `g` is then
//! produced from those two parts right where the row pass needs it
//! ([`Columns`]). Every metric's row pass, and Δp, starts from here.

use mmpipe_plugin_api::parallel::{for_each_chunk, Parallel};
use mmpipe_plugin_api::{ImageView, OpError};

/// The column distance of a pixel whose column has no target pixel at all
/// (after widening to `u32`, see [`ColumnDistances::get`]).
pub const INF: u32 = u32::MAX;

/// An unsigned column distance with a saturating "no target" value.
pub trait ColumnValue: Copy + Send + Sync + std::fmt::Debug + 'static {
    /// No target in the column.
    const NONE: Self;
    /// `self + n`, saturating at [`ColumnValue::NONE`].
    fn add_sat(self, n: Self) -> Self;
    /// `n`, or [`ColumnValue::NONE`] when it does not fit.
    fn from_count(n: usize) -> Self;
    /// A band-local distance (`LOCAL_NONE` = none in the band).
    fn from_local(v: u8) -> Self;
    /// The smaller value.
    fn min_of(self, other: Self) -> Self;
    /// As `u32`, [`INF`] for [`ColumnValue::NONE`].
    fn widen(self) -> u32;
    /// As an `i16` window value for the Euclidean path: `g²`, or
    /// `i16::MAX` when `g > 181` (`181² = 32761` is the last square below).
    fn square_i16(self) -> i16;
    /// As a `u8` window value for Δp's clamped path: `g²`, or 255 when
    /// `g > 15` (`15² = 225` is the last square below 255).
    fn square_u8(self) -> u8;
    /// As a window value for the other paths: `g`, saturated to 255.
    fn linear_u8(self) -> u8;
}

macro_rules! column_value {
    ($t:ty) => {
        impl ColumnValue for $t {
            const NONE: Self = <$t>::MAX;
            #[inline(always)]
            fn add_sat(self, n: Self) -> Self {
                self.saturating_add(n)
            }
            #[inline(always)]
            fn from_count(n: usize) -> Self {
                <$t>::try_from(n).unwrap_or(<$t>::MAX)
            }
            #[inline(always)]
            fn from_local(v: u8) -> Self {
                if v == LOCAL_NONE {
                    <$t>::MAX
                } else {
                    <$t>::from(v)
                }
            }
            #[inline(always)]
            fn min_of(self, other: Self) -> Self {
                self.min(other)
            }
            #[inline(always)]
            fn widen(self) -> u32 {
                if self == <$t>::MAX {
                    INF
                } else {
                    u32::from(self)
                }
            }
            #[inline(always)]
            fn square_i16(self) -> i16 {
                let c = u32::from(self.min(182) as u16);
                (c * c).min(i16::MAX as u32) as i16
            }
            #[inline(always)]
            fn square_u8(self) -> u8 {
                let c = self.min(16);
                (c * c).min(255) as u8
            }
            #[inline(always)]
            fn linear_u8(self) -> u8 {
                self.min(255) as u8
            }
        }
    };
}
column_value!(u16);
column_value!(u32);

/// Rows per band of the column pass. At most 254, so that a distance inside
/// a band fits in a `u8` next to the "none" value 255.
pub const BAND: usize = 64;

/// "No target in this column of the band."
const LOCAL_NONE: u8 = u8::MAX;

// Band-local distances (< BAND) must stay below LOCAL_NONE.
const _: () = assert!(BAND < LOCAL_NONE as usize);

/// Per-column distances to the nearest target pixel, in two parts:
///
/// * `local`: for every pixel, the distance along its column to the nearest
///   target *inside its band* of [`BAND`] rows (`u8`, 255 when the
///   band has none in that column), row-major;
/// * `up[b]` / `down[b]`: for band `b` and every column, the distance from
///   the row just above the band to the nearest target at or above it, and
///   from the row just below the band to the nearest target at or below it.
///
/// The column distance of `(x, y)` in band `b = [y0, y1)` is then
/// `min(local, up[b] + (y − y0 + 1), down[b] + (y1 − y))`, so every row can
/// be produced on its own, right where the row pass needs it.
#[derive(Debug, Clone)]
pub struct Columns<T> {
    pub(super) width: usize,
    height: usize,
    local: Vec<u8>,
    up: Vec<T>,
    down: Vec<T>,
}

impl<T: ColumnValue> Columns<T> {
    /// Writes `f(g(x, y))` for every `x` of row `y` into `out`.
    #[inline]
    pub(super) fn row_map<U>(&self, y: usize, out: &mut [U], f: impl Fn(T) -> U) {
        let w = self.width;
        let b = y / BAND;
        let (y0, y1) = (b * BAND, self.height.min(b * BAND + BAND));
        let local = &self.local[y * w..(y + 1) * w];
        let up = &self.up[b * w..(b + 1) * w];
        let down = &self.down[b * w..(b + 1) * w];
        let (du, dd) = (T::from_count(y - y0 + 1), T::from_count(y1 - y));
        for (((o, &l), &u), &d) in out.iter_mut().zip(local).zip(up).zip(down) {
            *o = f(T::from_local(l).min_of(u.add_sat(du)).min_of(d.add_sat(dd)));
        }
    }

    fn get(&self, x: usize, y: usize) -> u32 {
        let mut row = vec![0u32; self.width];
        self.row_map(y, &mut row, T::widen);
        row[x]
    }
}

/// The result of [`vertical_pass`].
#[derive(Debug, Clone)]
pub enum ColumnDistances {
    /// Images up to 65 534 rows.
    Short(Columns<u16>),
    /// Taller images.
    Long(Columns<u32>),
}

impl ColumnDistances {
    /// Columns.
    pub fn width(&self) -> usize {
        match self {
            ColumnDistances::Short(c) => c.width,
            ColumnDistances::Long(c) => c.width,
        }
    }

    /// Rows.
    pub fn height(&self) -> usize {
        match self {
            ColumnDistances::Short(c) => c.height,
            ColumnDistances::Long(c) => c.height,
        }
    }

    /// The column distance at `(x, y)`: rows to the nearest target pixel in
    /// column `x`, or [`INF`]. (Slow: builds the whole row; for tests.)
    pub fn get(&self, x: usize, y: usize) -> u32 {
        match self {
            ColumnDistances::Short(c) => c.get(x, y),
            ColumnDistances::Long(c) => c.get(x, y),
        }
    }
}

/// Pass 1: for every pixel, the distance along its column to the nearest
/// pixel that is a target (`(p != 0) == to_true`).
pub fn vertical_pass<P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, u8>,
    to_true: bool,
) -> Result<ColumnDistances, OpError> {
    let local = if to_true {
        local_pass::<true, P>(par, src)?
    } else {
        local_pass::<false, P>(par, src)?
    };
    let (w, h) = (src.width(), src.height());
    Ok(if h < usize::from(u16::MAX) {
        ColumnDistances::Short(carries(w, h, local))
    } else {
        ColumnDistances::Long(carries(w, h, local))
    })
}

/// Whether pixel value `p` is a target.
#[inline(always)]
fn is_target<const TO_TRUE: bool>(p: u8) -> bool {
    (p != 0) == TO_TRUE
}

/// The band-local distances: in every band (one task each), a forward scan
/// (nearest target at or above, within the band) and a backward scan (or at
/// or below). Both run along whole rows, branch-free, 16 columns per SSE2
/// instruction; a band (64 rows) stays in L2 between the two scans.
fn local_pass<const TO_TRUE: bool, P: Parallel + ?Sized>(
    par: &P,
    src: ImageView<'_, u8>,
) -> Result<Vec<u8>, OpError> {
    let (w, h) = (src.width(), src.height());
    let mut local = vec![0u8; w * h];
    if w == 0 || h == 0 {
        return Ok(local);
    }
    for_each_chunk(par, &mut local, BAND * w, |b, band| {
        local_band::<TO_TRUE>(src, b * BAND, band)
    })?;
    Ok(local)
}

/// The band-local distances of one band, the rows of `src` from `y0` on.
///
/// A function of its own, which the task closure calls: compiled as the
/// closure's body, where the width and the band are reached through its
/// captures, the row loops are markedly slower (see the `edt` and
/// `cityblock` benchmarks).
fn local_band<const TO_TRUE: bool>(src: ImageView<'_, u8>, y0: usize, band: &mut [u8]) {
    let w = src.width();
    let rows = band.len() / w;
    for (o, &p) in band[..w].iter_mut().zip(src.row(y0)) {
        *o = if is_target::<TO_TRUE>(p) { 0 } else { LOCAL_NONE };
    }
    for i in 1..rows {
        let (done, rest) = band.split_at_mut(i * w);
        let prev = &done[(i - 1) * w..];
        for ((o, &p), &a) in rest[..w].iter_mut().zip(src.row(y0 + i)).zip(prev) {
            // 255 + 1 saturates to 255: "none" stays "none"; real
            // distances stay below BAND.
            let up = a.saturating_add(1);
            *o = if is_target::<TO_TRUE>(p) { 0 } else { up };
        }
    }
    for i in (0..rows - 1).rev() {
        let (head, tail) = band.split_at_mut((i + 1) * w);
        for (o, &b) in head[i * w..].iter_mut().zip(&tail[..w]) {
            *o = (*o).min(b.saturating_add(1));
        }
    }
}

/// The carries between bands: `up` top to bottom, `down` bottom to top, from
/// the first and last row of every band (where the band-local distance is
/// the distance below, respectively above, within the band). Sequential,
/// but only `2 · width` values per band.
fn carries<T: ColumnValue>(width: usize, height: usize, local: Vec<u8>) -> Columns<T> {
    let n_bands = height.div_ceil(BAND);
    let mut up = vec![T::NONE; n_bands * width];
    let mut down = vec![T::NONE; n_bands * width];
    let band_rows = |b: usize| height.min(b * BAND + BAND) - b * BAND;
    for b in 1..n_bands {
        // Nearest target at or above the last row of band b − 1.
        let last = (b * BAND - 1) * width;
        let rows = T::from_count(band_rows(b - 1));
        let (before, after) = up.split_at_mut(b * width);
        let prev = &before[(b - 1) * width..];
        for ((o, &l), &p) in after[..width]
            .iter_mut()
            .zip(&local[last..last + width])
            .zip(prev)
        {
            *o = if l == LOCAL_NONE {
                p.add_sat(rows)
            } else {
                T::from_local(l)
            };
        }
    }
    for b in (0..n_bands.saturating_sub(1)).rev() {
        // Nearest target at or below the first row of band b + 1.
        let first = (b + 1) * BAND * width;
        let rows = T::from_count(band_rows(b + 1));
        let (before, after) = down.split_at_mut((b + 1) * width);
        let next = &after[..width];
        for ((o, &l), &n) in before[b * width..]
            .iter_mut()
            .zip(&local[first..first + width])
            .zip(next)
        {
            *o = if l == LOCAL_NONE {
                n.add_sat(rows)
            } else {
                T::from_local(l)
            };
        }
    }
    Columns {
        width,
        height,
        local,
        up,
        down,
    }
}
