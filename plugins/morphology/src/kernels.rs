//! Flat grey-level erosion and dilation kernels.
//!
//! Kept apart from the operator glue in `lib.rs` so that a later
//! performance pass can replace them without touching schemas or
//! parameter handling; the tests compare them with a brute-force
//! reference written straight from the definitions.
//!
//! With `X` the image, `B` the set of SE offsets `b = (dx, dy)` and `p` a
//! pixel:
//!
//! * erosion (the grey-level form of the paper's Eq. 1,
//!   `ε_B(X) = { y : ∀ b ∈ B, y + b ∈ X }`):
//!   `ε_B(X)(p) = min_{b ∈ B} X(p + b)`;
//! * dilation (Eq. 2, `δ_B(X) = { x + b : x ∈ X, b ∈ B }`):
//!   `δ_B(X)(p) = max_{b ∈ B} X(p − b)`, a window maximum over the
//!   *reflected* SE `B̌ = { −b }`.
//!
//! For a symmetric SE (every named shape) both are plain window minima and
//! maxima over `p + b`. Pixels outside the image are ignored: erosion treats
//! them as +∞, dilation as −∞. A pixel whose window holds no image pixel at
//! all (only possible with a matrix SE that does not cover its origin) gets
//! the identity: the largest value for erosion (`255`, `65535`, `+∞`), the
//! smallest for dilation.
//!
//! Strategy:
//!
//! * rectangles (`square:n`, `rect:WxH`, all-ones matrices) are separable: a
//!   row pass with a running window (van Herk / Gil-Werman, three
//!   comparisons per pixel whatever the width) and then a column pass that
//!   combines whole rows (auto-vectorized, `O(H)` per pixel);
//! * every other SE is decomposed, row by row, into horizontal runs of
//!   offsets; each run is one windowed pass over a source row (van Herk for
//!   long runs, shifted whole-row combines for short ones).
//!
//! Min and max are exact, so results never depend on how rows are spread
//! over threads. For `f32` the combine is [`f32::min`] / [`f32::max`], which
//! skip NaN: a NaN input pixel is ignored unless the whole window is NaN.

use mmpipe_plugin_api::{
    Image, ImageMut, ImageView, OpError, Pixel, RunContext, SeShape, StructuringElement,
};

/// A pixel type the kernels work on: a totally ordered lattice with a
/// bottom and a top element.
pub trait MorphPixel: Pixel {
    /// The smallest value (the identity of max, "−∞").
    const BOTTOM: Self;
    /// The largest value (the identity of min, "+∞").
    const TOP: Self;
    /// The smaller of two values.
    fn min_px(self, other: Self) -> Self;
    /// The larger of two values.
    fn max_px(self, other: Self) -> Self;
}

macro_rules! int_pixel {
    ($t:ty) => {
        impl MorphPixel for $t {
            const BOTTOM: Self = <$t>::MIN;
            const TOP: Self = <$t>::MAX;
            #[inline(always)]
            fn min_px(self, other: Self) -> Self {
                self.min(other)
            }
            #[inline(always)]
            fn max_px(self, other: Self) -> Self {
                self.max(other)
            }
        }
    };
}
int_pixel!(u8);
int_pixel!(u16);

impl MorphPixel for f32 {
    const BOTTOM: Self = f32::NEG_INFINITY;
    const TOP: Self = f32::INFINITY;
    #[inline(always)]
    fn min_px(self, other: Self) -> Self {
        self.min(other)
    }
    #[inline(always)]
    fn max_px(self, other: Self) -> Self {
        self.max(other)
    }
}

/// The lattice operation of a kernel: min (erosion) or max (dilation).
pub trait Extremum: Copy + Send + Sync + 'static {
    /// The neutral element (values outside the image).
    fn identity<T: MorphPixel>() -> T;
    /// Combines two values.
    fn combine<T: MorphPixel>(a: T, b: T) -> T;
}

/// Minimum: erosion.
#[derive(Debug, Clone, Copy)]
pub struct Min;

/// Maximum: dilation.
#[derive(Debug, Clone, Copy)]
pub struct Max;

impl Extremum for Min {
    #[inline(always)]
    fn identity<T: MorphPixel>() -> T {
        T::TOP
    }
    #[inline(always)]
    fn combine<T: MorphPixel>(a: T, b: T) -> T {
        a.min_px(b)
    }
}

impl Extremum for Max {
    #[inline(always)]
    fn identity<T: MorphPixel>() -> T {
        T::BOTTOM
    }
    #[inline(always)]
    fn combine<T: MorphPixel>(a: T, b: T) -> T {
        a.max_px(b)
    }
}

/// How output rows are produced: in parallel on the host's pool, or in a
/// plain loop (tests, benchmarks).
pub trait RowDriver {
    /// Calls `f(y, row)` once for every row of `img`.
    fn for_each_row<T, F>(&self, img: &mut ImageMut<'_, T>, f: F) -> Result<(), OpError>
    where
        T: Pixel,
        F: Fn(usize, &mut [T]) + Sync;
}

impl RowDriver for RunContext<'_> {
    fn for_each_row<T, F>(&self, img: &mut ImageMut<'_, T>, f: F) -> Result<(), OpError>
    where
        T: Pixel,
        F: Fn(usize, &mut [T]) + Sync,
    {
        img.par_rows(self, f)
    }
}

/// Runs every row in order on the calling thread.
#[derive(Debug, Clone, Copy, Default)]
pub struct Sequential;

impl RowDriver for Sequential {
    fn for_each_row<T, F>(&self, img: &mut ImageMut<'_, T>, f: F) -> Result<(), OpError>
    where
        T: Pixel,
        F: Fn(usize, &mut [T]) + Sync,
    {
        for y in 0..img.height() {
            f(y, img.row_mut(y));
        }
        Ok(())
    }
}

/// Runs of at least this many offsets use the van Herk window; shorter ones
/// combine shifted rows directly.
const VAN_HERK_MIN_RUN: usize = 4;

/// One row of an SE: its vertical offset and its horizontal runs of
/// consecutive offsets `dx ∈ a..=b`.
#[derive(Debug, Clone, PartialEq, Eq)]
struct SeRow {
    dy: isize,
    runs: Vec<(isize, isize)>,
}

/// An SE prepared for the kernels.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Plan {
    /// A full rectangle of half-sizes `rx`, `ry`: separable.
    Rect { rx: usize, ry: usize },
    /// Any other shape, as runs.
    Rows(Vec<SeRow>),
}

impl Plan {
    /// The plan for a window over `p + b`, `b ∈ se`.
    fn new(se: &StructuringElement) -> Plan {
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
}

/// Erosion `ε_B(X)(p) = min_{b ∈ B} X(p + b)` of `src` into `dst` (same
/// size), outside pixels ignored.
pub fn erode<T: MorphPixel, D: RowDriver>(
    driver: &D,
    src: ImageView<'_, T>,
    se: &StructuringElement,
    dst: &mut ImageMut<'_, T>,
) -> Result<(), OpError> {
    window::<T, Min, D>(driver, src, &Plan::new(se), dst)
}

/// Dilation `δ_B(X)(p) = max_{b ∈ B} X(p − b)` of `src` into `dst` (same
/// size), outside pixels ignored: a window maximum over the reflected SE.
pub fn dilate<T: MorphPixel, D: RowDriver>(
    driver: &D,
    src: ImageView<'_, T>,
    se: &StructuringElement,
    dst: &mut ImageMut<'_, T>,
) -> Result<(), OpError> {
    window::<T, Max, D>(driver, src, &Plan::new(&se.reflected()), dst)
}

/// `dst(p) = O over b in the plan of src(p + b)`.
fn window<T: MorphPixel, O: Extremum, D: RowDriver>(
    driver: &D,
    src: ImageView<'_, T>,
    plan: &Plan,
    dst: &mut ImageMut<'_, T>,
) -> Result<(), OpError> {
    assert_eq!(
        (src.width(), src.height()),
        (dst.width(), dst.height()),
        "source and destination sizes differ"
    );
    let (w, h) = (src.width(), src.height());
    if w == 0 || h == 0 {
        return Ok(());
    }
    match plan {
        Plan::Rect { rx, ry } => {
            // A window wider than the image covers all of it from every
            // pixel, so clamping changes nothing and bounds the work.
            let rx = (*rx).min(w - 1) as isize;
            let ry = (*ry).min(h - 1);
            if ry == 0 {
                return driver.for_each_row(dst, |y, out| {
                    out.fill(O::identity());
                    combine_window::<T, O>(src.row(y), -rx, rx, out, &mut Scratch::default());
                });
            }
            if rx == 0 {
                return column_pass::<T, O, D>(driver, src, ry, dst);
            }
            let mut tmp = Image::<T>::new(w, h);
            driver.for_each_row(&mut tmp.view_mut(), |y, out| {
                out.fill(O::identity());
                combine_window::<T, O>(src.row(y), -rx, rx, out, &mut Scratch::default());
            })?;
            column_pass::<T, O, D>(driver, tmp.view(), ry, dst)
        }
        Plan::Rows(rows) => driver.for_each_row(dst, |y, out| {
            out.fill(O::identity());
            let mut scratch = Scratch::default();
            for row in rows {
                let Some(sy) = y.checked_add_signed(row.dy).filter(|&sy| sy < h) else {
                    continue;
                };
                let line = src.row(sy);
                for &(a, b) in &row.runs {
                    combine_window::<T, O>(line, a, b, out, &mut scratch);
                }
            }
        }),
    }
}

/// `dst(x, y) = O over src(x, y - ry ..= y + ry)`, rows outside ignored.
fn column_pass<T: MorphPixel, O: Extremum, D: RowDriver>(
    driver: &D,
    src: ImageView<'_, T>,
    ry: usize,
    dst: &mut ImageMut<'_, T>,
) -> Result<(), OpError> {
    let h = src.height();
    driver.for_each_row(dst, |y, out| {
        let first = y.saturating_sub(ry);
        let last = (y + ry).min(h - 1);
        out.copy_from_slice(src.row(first));
        for sy in first + 1..=last {
            combine_into::<T, O>(out, src.row(sy));
        }
    })
}

/// Per-row buffers of the van Herk window.
#[derive(Default)]
struct Scratch<T> {
    padded: Vec<T>,
    prefix: Vec<T>,
    suffix: Vec<T>,
}

/// `out[i] = O(out[i], src[i])`.
#[inline]
fn combine_into<T: MorphPixel, O: Extremum>(out: &mut [T], src: &[T]) {
    for (o, &v) in out.iter_mut().zip(src) {
        *o = O::combine(*o, v);
    }
}

/// `out[x] = O(out[x], O over line[x + a ..= x + b])`, indices outside the
/// line ignored (`a <= b`, any signs).
fn combine_window<T: MorphPixel, O: Extremum>(
    line: &[T],
    a: isize,
    b: isize,
    out: &mut [T],
    scratch: &mut Scratch<T>,
) {
    debug_assert!(a <= b);
    debug_assert_eq!(line.len(), out.len());
    let n = line.len() as isize;
    // Clip the run to the offsets that can reach the line at all.
    let (a, b) = (a.max(-(n - 1)), b.min(n - 1));
    if a > b {
        return;
    }
    let k = (b - a + 1) as usize;
    if k < VAN_HERK_MIN_RUN {
        for dx in a..=b {
            combine_shifted::<T, O>(line, dx, out);
        }
    } else {
        van_herk::<T, O>(line, a, k, out, scratch);
    }
}

/// `out[x] = O(out[x], line[x + dx])` where `x + dx` is inside the line.
#[inline]
fn combine_shifted<T: MorphPixel, O: Extremum>(line: &[T], dx: isize, out: &mut [T]) {
    let n = line.len();
    let d = dx.unsigned_abs();
    if d >= n {
        return;
    }
    if dx >= 0 {
        combine_into::<T, O>(&mut out[..n - d], &line[d..]);
    } else {
        combine_into::<T, O>(&mut out[d..], &line[..n - d]);
    }
}

/// The van Herk / Gil-Werman running extremum: `out[x] = O(out[x], O over
/// line[x + a .. x + a + k])`, in three combines per pixel.
///
/// The line is copied into `padded[i] = line[i + a]` (identity outside),
/// which is cut into blocks of `k`; `prefix` holds the running extremum from
/// each block start and `suffix` the one to each block end, so every window
/// `padded[x .. x + k]` is `O(suffix[x], prefix[x + k - 1])`.
fn van_herk<T: MorphPixel, O: Extremum>(line: &[T], a: isize, k: usize, out: &mut [T], s: &mut Scratch<T>) {
    let n = line.len();
    let len = n + k - 1;
    s.padded.clear();
    s.padded.resize(len, O::identity());
    // padded[i] = line[i + a] for 0 <= i + a < n.
    let first = (-a).max(0) as usize; // first padded index inside the line
    let src_start = a.max(0) as usize; // line index it holds
    let count = n.saturating_sub(src_start).min(len.saturating_sub(first));
    if count > 0 {
        s.padded[first..first + count].copy_from_slice(&line[src_start..src_start + count]);
    }

    s.prefix.clear();
    s.prefix.extend_from_slice(&s.padded);
    for block in s.prefix.chunks_mut(k) {
        for i in 1..block.len() {
            block[i] = O::combine(block[i - 1], block[i]);
        }
    }
    s.suffix.clear();
    s.suffix.extend_from_slice(&s.padded);
    for block in s.suffix.chunks_mut(k) {
        for i in (0..block.len() - 1).rev() {
            block[i] = O::combine(block[i], block[i + 1]);
        }
    }
    let ends = &s.prefix[k - 1..];
    for ((o, &left), &right) in out.iter_mut().zip(&s.suffix[..n]).zip(ends) {
        *o = O::combine(*o, O::combine(left, right));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Brute force straight from the definitions: erosion min over
    /// `X(p + b)`, dilation max over `X(p − b)`, outside ignored.
    pub(crate) fn reference<T: MorphPixel>(
        src: &Image<T>,
        se: &StructuringElement,
        erosion: bool,
    ) -> Image<T> {
        let offsets = se.offsets();
        let (w, h) = (src.width() as isize, src.height() as isize);
        Image::from_fn(src.width(), src.height(), |x, y| {
            let mut acc = if erosion { T::TOP } else { T::BOTTOM };
            for &(dx, dy) in &offsets {
                let (sx, sy) = if erosion {
                    (x as isize + dx, y as isize + dy)
                } else {
                    (x as isize - dx, y as isize - dy)
                };
                if sx >= 0 && sy >= 0 && sx < w && sy < h {
                    let v = src.get(sx as usize, sy as usize);
                    acc = if erosion { acc.min_px(v) } else { acc.max_px(v) };
                }
            }
            acc
        })
    }

    /// Runs a kernel into a padded buffer (stride > width), so the kernels
    /// are checked against strided output too.
    fn run_kernel<T: MorphPixel>(src: &Image<T>, se: &StructuringElement, erosion: bool) -> Image<T> {
        let (w, h) = (src.width(), src.height());
        let stride = w + 3;
        let mut buf = vec![T::default(); stride * h];
        let mut dst = ImageMut::from_slice(&mut buf, w, h, stride);
        if erosion {
            erode(&Sequential, src.view(), se, &mut dst).unwrap();
        } else {
            dilate(&Sequential, src.view(), se, &mut dst).unwrap();
        }
        dst.as_view().to_image()
    }

    fn se(text: &str) -> StructuringElement {
        StructuringElement::parse(&text.into()).unwrap()
    }

    fn ramp(w: usize, h: usize) -> Image<u8> {
        Image::from_fn(w, h, |x, y| ((x * 37 + y * 101) % 251) as u8)
    }

    #[test]
    fn plan_decomposes_rows_into_runs() {
        assert_eq!(Plan::new(&se("rect:5x3")), Plan::Rect { rx: 2, ry: 1 });
        let Plan::Rows(rows) = Plan::new(&se("cross:3")) else {
            panic!("a cross is not a rectangle")
        };
        assert_eq!(
            rows,
            vec![
                SeRow {
                    dy: -1,
                    runs: vec![(0, 0)]
                },
                SeRow {
                    dy: 0,
                    runs: vec![(-1, 1)]
                },
                SeRow {
                    dy: 1,
                    runs: vec![(0, 0)]
                },
            ]
        );
        let m = StructuringElement::from_mask(5, 1, vec![true, true, false, true, true]).unwrap();
        let Plan::Rows(rows) = Plan::new(&m) else { panic!() };
        assert_eq!(rows[0].runs, vec![(-2, -1), (1, 2)]);
    }

    #[test]
    fn van_herk_matches_direct_windows() {
        let line: Vec<u8> = (0..23).map(|i| ((i * 53) % 97) as u8).collect();
        for a in -30..10isize {
            for k in 1..30usize {
                let mut out = vec![u8::MAX; line.len()];
                van_herk::<u8, Min>(&line, a, k, &mut out, &mut Scratch::default());
                for (x, &o) in out.iter().enumerate() {
                    let lo = (x as isize + a).max(0);
                    let hi = (x as isize + a + k as isize - 1).min(line.len() as isize - 1);
                    let expect = (lo..=hi).map(|i| line[i as usize]).min().unwrap_or(u8::MAX);
                    assert_eq!(o, expect, "a={a} k={k} x={x}");
                }
            }
        }
    }

    #[test]
    fn named_shapes_match_the_reference() {
        let img = ramp(17, 13);
        for text in [
            "square:1", "square:3", "square:5", "rect:7x3", "rect:1x9", "cross:5", "disk:3", "disk:6",
        ] {
            let s = se(text);
            for erosion in [true, false] {
                assert_eq!(
                    run_kernel(&img, &s, erosion),
                    reference(&img, &s, erosion),
                    "{text} {erosion}"
                );
            }
        }
    }

    #[test]
    fn se_larger_than_the_image() {
        let img = ramp(3, 2);
        let min = *img.pixels().iter().min().unwrap();
        let max = *img.pixels().iter().max().unwrap();
        let s = se("square:101");
        assert!(run_kernel(&img, &s, true).pixels().iter().all(|&p| p == min));
        assert!(run_kernel(&img, &s, false).pixels().iter().all(|&p| p == max));
        let d = se("disk:40");
        assert_eq!(run_kernel(&img, &d, true), reference(&img, &d, true));
    }

    #[test]
    fn asymmetric_matrix_dilation_uses_the_reflected_se() {
        // B = { (1, 0) }: erosion shifts left, dilation shifts right.
        let b = StructuringElement::from_mask(3, 1, vec![false, false, true]).unwrap();
        let img = Image::from_vec(4, 1, vec![10u8, 20, 30, 40]);
        assert_eq!(run_kernel(&img, &b, true).pixels(), &[20, 30, 40, 255]);
        assert_eq!(run_kernel(&img, &b, false).pixels(), &[0, 10, 20, 30]);
    }

    #[test]
    fn f32_nan_does_not_panic() {
        let img = Image::from_vec(3, 1, vec![1.0f32, f32::NAN, 3.0]);
        let out = run_kernel(&img, &se("square:3"), true);
        assert_eq!(out.pixels(), &[1.0, 1.0, 3.0]);
        let out = run_kernel(&img, &se("disk:2"), false);
        assert_eq!(out.pixels(), &[3.0, 3.0, 3.0]);
    }

    fn arb_se() -> impl Strategy<Value = StructuringElement> {
        prop_oneof![
            (0usize..5, 0usize..5).prop_map(|(a, b)| StructuringElement::rect(2 * a + 1, 2 * b + 1).unwrap()),
            (0usize..4).prop_map(|n| StructuringElement::cross(2 * n + 1).unwrap()),
            (0usize..6).prop_map(|r| StructuringElement::disk(r).unwrap()),
            (0usize..5, 0usize..5)
                .prop_flat_map(|(a, b)| {
                    let (w, h) = (2 * a + 1, 2 * b + 1);
                    (
                        Just(w),
                        Just(h),
                        proptest::collection::vec(proptest::bool::weighted(0.6), w * h),
                    )
                })
                .prop_filter_map("matrix needs a 1", |(w, h, mut m)| {
                    if !m.iter().any(|&b| b) {
                        m[0] = true;
                    }
                    StructuringElement::from_mask(w, h, m).ok()
                }),
        ]
    }

    fn arb_size() -> impl Strategy<Value = (usize, usize)> {
        prop_oneof![
            Just((1, 1)),
            (1usize..20).prop_map(|n| (1, n)),
            (1usize..20).prop_map(|n| (n, 1)),
            (1usize..24, 1usize..24)
        ]
    }

    fn arb_u8_image() -> impl Strategy<Value = Image<u8>> {
        arb_size().prop_flat_map(|(w, h)| {
            proptest::collection::vec(any::<u8>(), w * h).prop_map(move |d| Image::from_vec(w, h, d))
        })
    }

    fn invert(img: &Image<u8>) -> Image<u8> {
        Image::from_vec(
            img.width(),
            img.height(),
            img.pixels().iter().map(|&p| 255 - p).collect(),
        )
    }

    proptest! {
        #[test]
        fn u8_matches_reference(img in arb_u8_image(), s in arb_se()) {
            prop_assert_eq!(run_kernel(&img, &s, true), reference(&img, &s, true));
            prop_assert_eq!(run_kernel(&img, &s, false), reference(&img, &s, false));
        }

        #[test]
        fn u16_matches_reference(
            (w, h, data) in arb_size().prop_flat_map(|(w, h)| (Just(w), Just(h), proptest::collection::vec(any::<u16>(), w * h))),
            s in arb_se(),
        ) {
            let img = Image::from_vec(w, h, data);
            prop_assert_eq!(run_kernel(&img, &s, true), reference(&img, &s, true));
            prop_assert_eq!(run_kernel(&img, &s, false), reference(&img, &s, false));
        }

        #[test]
        fn f32_matches_reference(
            (w, h, data) in arb_size().prop_flat_map(|(w, h)| (Just(w), Just(h), proptest::collection::vec(-1e6f32..1e6, w * h))),
            s in arb_se(),
        ) {
            let img = Image::from_vec(w, h, data);
            prop_assert_eq!(run_kernel(&img, &s, true), reference(&img, &s, true));
            prop_assert_eq!(run_kernel(&img, &s, false), reference(&img, &s, false));
        }

        #[test]
        fn erosion_and_dilation_are_dual(img in arb_u8_image(), s in arb_se()) {
            let s = if s.is_symmetric() { s } else { StructuringElement::disk(1).unwrap() };
            let dual = invert(&run_kernel(&invert(&img), &s, false));
            prop_assert_eq!(run_kernel(&img, &s, true), dual);
        }

        #[test]
        fn opening_below_and_closing_above(img in arb_u8_image(), s in arb_se()) {
            let opening = run_kernel(&run_kernel(&img, &s, true), &s, false);
            let closing = run_kernel(&run_kernel(&img, &s, false), &s, true);
            for ((&o, &x), &c) in opening.pixels().iter().zip(img.pixels()).zip(closing.pixels()) {
                prop_assert!(o <= x && x <= c, "opening {} <= x {} <= closing {}", o, x, c);
            }
        }
    }
}
