//! Kernel tests: every fast path against a brute-force reference written
//! straight from the definitions, on random sizes, SEs, band heights and
//! padded output rows.

use super::*;
use mmpipe_plugin_api::parallel::{Serial, Threads};
use proptest::prelude::*;
use std::ops::Range;

/// Brute force straight from the definitions: erosion min over `X(p + b)`,
/// dilation max over `X(p − b)`, outside ignored.
pub(crate) fn reference<T: MorphPixel>(src: &Image<T>, se: &StructuringElement, erosion: bool) -> Image<T> {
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

/// Runs chunks last to first: results must not depend on the order.
struct Reverse;

impl Parallel for Reverse {
    fn for_each(&self, n: usize, grain: usize, f: &(dyn Fn(Range<usize>) + Sync)) -> Result<(), OpError> {
        let grain = grain.max(1);
        let chunks: Vec<Range<usize>> = (0..n).step_by(grain).map(|b| b..n.min(b + grain)).collect();
        chunks.into_iter().rev().for_each(f);
        Ok(())
    }
}

/// A padded output buffer (stride > width, padding filled with a marker
/// that must survive), as the host allocates them.
struct Padded<T> {
    buf: Vec<T>,
    w: usize,
    h: usize,
    stride: usize,
}

impl<T: MorphPixel> Padded<T> {
    fn new(w: usize, h: usize, marker: T) -> Self {
        let stride = w + 3;
        Padded {
            buf: vec![marker; stride * h],
            w,
            h,
            stride,
        }
    }

    fn view_mut(&mut self) -> ImageMut<'_, T> {
        ImageMut::from_slice(&mut self.buf, self.w, self.h, self.stride)
    }

    /// The image, after checking that the padding still holds `marker`.
    fn finish(self, marker: T) -> Image<T> {
        for y in 0..self.h {
            for &p in &self.buf[y * self.stride + self.w..(y + 1) * self.stride] {
                assert!(p == marker, "padding overwritten in row {y}");
            }
        }
        ImageView::new(&self.buf, self.w, self.h, self.stride).to_image()
    }
}

/// Runs erosion or dilation into a padded buffer, tuned.
fn run_tuned<T: MorphPixel>(
    src: &Image<T>,
    se: &StructuringElement,
    erosion: bool,
    tuning: Tuning,
) -> Image<T> {
    let mut out = Padded::new(src.width(), src.height(), T::default());
    {
        let mut dst = out.view_mut();
        if erosion {
            window::<T, Min, _>(&Serial, src.view(), &Plan::new(se), &mut dst, tuning).unwrap();
        } else {
            window::<T, Max, _>(&Serial, src.view(), &Plan::new(&se.reflected()), &mut dst, tuning).unwrap();
        }
    }
    out.finish(T::default())
}

/// Every instruction set, with `band` rows per band: plain stores, streamed
/// stores, and NaN-skipping combines on every band.
fn tunings(band: Option<usize>) -> Vec<Tuning> {
    Isa::available()
        .into_iter()
        .flat_map(|isa| {
            [(false, true), (true, true), (false, false)].map(|(stream, plain)| Tuning {
                isa,
                band_rows: band,
                stream: Some(stream),
                plain,
            })
        })
        .collect()
}

/// Runs erosion or dilation with every instruction set (which must agree).
fn run_banded<T: MorphPixel>(
    src: &Image<T>,
    se: &StructuringElement,
    erosion: bool,
    band: Option<usize>,
) -> Image<T> {
    let mut outs = tunings(band).into_iter().map(|t| run_tuned(src, se, erosion, t));
    let first = outs.next().unwrap();
    for other in outs {
        assert_eq!(other, first, "instruction sets disagree");
    }
    first
}

fn run_kernel<T: MorphPixel>(src: &Image<T>, se: &StructuringElement, erosion: bool) -> Image<T> {
    run_banded(src, se, erosion, None)
}

/// A same-format kernel run sequentially.
type SameFormatKernel<T> =
    fn(&Serial, ImageView<'_, T>, &StructuringElement, &mut ImageMut<'_, T>) -> Result<(), OpError>;

/// Runs a same-format operation into a padded buffer.
fn run_op<T: MorphPixel>(src: &Image<T>, se: &StructuringElement, op: SameFormatKernel<T>) -> Image<T> {
    let mut out = Padded::new(src.width(), src.height(), T::default());
    op(&Serial, src.view(), se, &mut out.view_mut()).unwrap();
    out.finish(T::default())
}

/// Runs an f32-output operation into a padded buffer.
fn run_f32(f: impl FnOnce(&mut ImageMut<'_, f32>), w: usize, h: usize) -> Image<f32> {
    let mut out = Padded::new(w, h, -7.0f32);
    f(&mut out.view_mut());
    out.finish(-7.0)
}

fn se(text: &str) -> StructuringElement {
    StructuringElement::parse(&text.into()).unwrap()
}

fn ramp(w: usize, h: usize) -> Image<u8> {
    Image::from_fn(w, h, |x, y| ((x * 37 + y * 101) % 251) as u8)
}

fn to_f32<T: MorphPixel>(img: &Image<T>) -> Vec<f32> {
    img.pixels().iter().map(|p| p.to_f32()).collect()
}

/// ρ from reference erosion and dilation, as Eq. 4 writes it.
fn reference_gradient<T: MorphPixel>(img: &Image<T>, s: &StructuringElement) -> Vec<f32> {
    let (d, e) = (reference(img, s, false), reference(img, s, true));
    to_f32(&d)
        .iter()
        .zip(to_f32(&e))
        .map(|(d, e)| 0.5 * (d - e))
        .collect()
}

/// Λ from reference erosion and dilation, as Eq. 5 writes it.
fn reference_laplacian<T: MorphPixel>(img: &Image<T>, s: &StructuringElement) -> Vec<f32> {
    let (d, e) = (reference(img, s, false), reference(img, s, true));
    to_f32(&d)
        .iter()
        .zip(to_f32(&e))
        .zip(to_f32(img))
        .map(|((d, e), x)| 0.5 * (d + e) - x)
        .collect()
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|f| f.to_bits()).collect()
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
fn streamed_rows_equal_copies() {
    fn check<T: MorphPixel>(make: impl Fn(usize) -> T, marker: T) {
        let src: Vec<T> = (0..300).map(&make).collect();
        for offset in 0..17 {
            for len in [0usize, 1, 3, 15, 16, 17, 31, 64, 100, 283] {
                let mut buf = vec![marker; offset + len + 5];
                stream_row(&src[..len], &mut buf[offset..offset + len]);
                stream_fence();
                assert!(buf[..offset]
                    .iter()
                    .chain(&buf[offset + len..])
                    .all(|&p| p == marker));
                assert!(
                    buf[offset..offset + len] == src[..len],
                    "offset {offset} len {len}"
                );
            }
        }
    }
    check(|i| (i * 7 % 251) as u8, 255);
    check(|i| (i * 7919 % 65521) as u16, 7);
    check(|i| i as f32 * 0.25 - 3.0, -99.0);
}

#[test]
fn run_tables_match_direct_windows() {
    // One SE row with runs of every length 1..=40, shifted left and right.
    for w in [1usize, 2, 5, 16, 33] {
        let img = Image::from_fn(w, 1, |x, _| ((x * 53 + 7) % 97) as u8);
        for len in 1..=40isize {
            for a in [-len - 3, -len / 2, 0, 2] {
                let rows = vec![SeRow {
                    dy: 0,
                    runs: vec![(a, a + len - 1)],
                }];
                let plan = Plan::Rows(rows).clamped(w, 1);
                let Plan::Rows(rows) = &plan else { unreachable!() };
                for isa in Isa::available() {
                    let mut tables = Tables::<u8>::new(w, rows);
                    let mut out = vec![0u8; w];
                    on_isa!(isa, ops => tables.row::<_, Min>(ops, img.view(), rows, 0, &mut out));
                    for (x, &o) in out.iter().enumerate() {
                        let lo = (x as isize + a).max(0);
                        let hi = (x as isize + a + len - 1).min(w as isize - 1);
                        let expect = (lo..=hi).map(|i| img.get(i as usize, 0)).min().unwrap_or(u8::MAX);
                        assert_eq!(o, expect, "w={w} a={a} len={len} x={x} {isa:?}");
                    }
                }
            }
        }
    }
}

#[test]
fn horizontal_windows_match_direct_windows() {
    fn check<O: Extremum>(pick: fn(&[u8]) -> u8) {
        // Widths below, at and around the byte kernels' 32-pixel steps
        // (tails of 0, 1, 8, 15 and 31 pixels), half-widths past their
        // widest window (31) into the slice passes.
        for w in [1usize, 2, 3, 7, 16, 31, 32, 33, 47, 63, 64, 65, 95, 200, 257] {
            let line: Vec<u8> = (0..w)
                .map(|i| ((i * 53 + 7) % 97) as u8 + (i % 3) as u8 * 79)
                .collect();
            for rx in 1..90usize {
                for isa in Isa::available() {
                    let mut h = Horizontal::<u8>::new::<O>(w, rx);
                    h.middle().copy_from_slice(&line);
                    let mut out = vec![0xA5u8; w];
                    // A prefetch hint, or none: results are the same.
                    let ahead = if rx % 2 == 0 {
                        line.as_ptr()
                    } else {
                        std::ptr::null()
                    };
                    on_isa!(isa, ops => h.apply::<_, O>(ops, &mut out, ahead));
                    for (x, &o) in out.iter().enumerate() {
                        let lo = x.saturating_sub(rx);
                        let hi = (x + rx).min(w - 1);
                        assert_eq!(o, pick(&line[lo..=hi]), "w={w} rx={rx} x={x} {isa:?}");
                    }
                }
            }
        }
    }
    check::<Max>(|s| *s.iter().max().unwrap());
    check::<Min>(|s| *s.iter().min().unwrap());
}

#[cfg(target_arch = "x86_64")]
#[test]
fn the_byte_kernel_table_follows_its_rule() {
    use super::byte_windows::{params, table_entry, MAX_K};
    for k in 0..=MAX_K + 2 {
        let expected = (k % 2 == 1 && (5..=MAX_K).contains(&k)).then(|| params(k));
        assert_eq!(table_entry(k), expected, "k={k}");
    }
}

#[test]
fn vertical_van_herk_at_every_band_start() {
    // Tall windows (van Herk) with band starts at every offset of a block.
    let img = ramp(5, 41);
    for ry in [3usize, 4, 7, 20, 40] {
        let s = StructuringElement::rect(1, 2 * ry + 1).unwrap();
        let s2 = StructuringElement::rect(5, 2 * ry + 1).unwrap();
        for band in [1, 2, 3, 5, 8, 13, 41] {
            for s in [&s, &s2] {
                for erosion in [true, false] {
                    assert_eq!(
                        run_banded(&img, s, erosion, Some(band)),
                        reference(&img, s, erosion),
                        "ry={ry} band={band} erosion={erosion}"
                    );
                }
            }
        }
    }
}

#[test]
fn named_shapes_match_the_reference() {
    let img = ramp(17, 13);
    for text in [
        "square:1",
        "square:3",
        "square:5",
        "square:7",
        "square:15",
        "rect:7x3",
        "rect:1x9",
        "rect:9x1",
        "rect:31x5",
        "cross:5",
        "disk:3",
        "disk:6",
    ] {
        let s = se(text);
        assert_erosion_and_dilation_match_the_reference(&img, &s, text);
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
    let tall = Image::from_vec(
        1,
        9,
        vec![f32::NAN, 1.0, 2.0, f32::NAN, 0.5, 4.0, 3.0, f32::NAN, 9.0],
    );
    let out = run_kernel(&tall, &se("rect:1x7"), true);
    assert_eq!(out, reference(&tall, &se("rect:1x7"), true));
}

#[test]
fn the_nan_watch_checks_exactly_the_rows_a_band_reads() {
    // Band of output rows 8..16 of a 40-row image, reach 2 above and 3
    // below: rows 6..=18 are read, and only a NaN there may stop the band.
    let (w, h) = (5, 40);
    for nan_row in 0..h {
        let mut img = Image::from_fn(w, h, |x, y| (x + y) as f32);
        img.pixels_mut()[nan_row * w + 2] = f32::NAN;
        let mut watch = Some(NanWatch::new(8, 2, 3));
        let clean = (8..16).all(|y| NanWatch::clean_through(&mut watch, Base, img.view(), y));
        assert_eq!(clean, !(6..=18).contains(&nan_row), "NaN in row {nan_row}");
    }
    // At the image's edges the reach is clipped.
    let mut img = Image::from_fn(w, 10, |x, y| (x + y) as f32);
    img.pixels_mut()[9 * w] = f32::NAN;
    assert!(!NanWatch::clean_through(
        &mut Some(NanWatch::new(0, 4, 30)),
        Base,
        img.view(),
        0
    ));
    let u8_img = Image::from_fn(w, 10, |x, y| (x + y) as u8);
    assert!(NanWatch::clean_through(
        &mut Some(NanWatch::new(0, 4, 30)),
        Base,
        u8_img.view(),
        9
    ));
}

#[test]
fn a_nan_on_the_edge_of_a_bands_reach_sends_the_band_to_the_nan_path() {
    // Bands of 8 rows; a 5-row-tall window reads 2 rows above and below
    // each band. A NaN in the first or the last row one band reads (and,
    // for the last, the first rows of the next band) must be seen: the
    // band is checked row by row as it goes and computed again with the
    // NaN-skipping combines.
    let (w, h) = (9, 40);
    for nan_row in [6, 17, 18, 39] {
        let mut img = Image::from_fn(w, h, |x, y| ((x * 7 + y * 13) % 29) as f32);
        img.pixels_mut()[nan_row * w + 4] = f32::NAN;
        for text in ["rect:3x5", "rect:1x5", "disk:2", "square:3"] {
            let s = se(text);
            for t in tunings(Some(8)) {
                for erosion in [true, false] {
                    let out = run_tuned(&img, &s, erosion, t);
                    assert!(
                        same_bits(&out, &reference(&img, &s, erosion)),
                        "NaN in row {nan_row}, {text}, {t:?}, erosion {erosion}"
                    );
                }
            }
        }
    }
}

#[test]
fn nan_in_the_middle_of_a_tall_image_matches_the_reference() {
    // A NaN read by two neighbouring bands (default band heights), and
    // the bands around them NaN-free: every row must come out as the
    // reference says, for erosion, dilation, the gradient and the
    // Laplacian, alone and fused.
    let (w, h) = (23, 300);
    let mut img = Image::from_fn(w, h, |x, y| ((x * 31 + y * 17) % 97) as f32 - 40.0);
    img.pixels_mut()[170 * w + 5] = f32::NAN;
    img.pixels_mut()[171 * w + 6] = f32::NAN;
    for text in ["square:3", "square:15", "rect:5x31", "disk:3"] {
        let s = se(text);
        assert_erosion_and_dilation_match_the_reference(&img, &s, text);
        let g = run_f32(|d| gradient(&Serial, img.view(), &s, d).unwrap(), w, h);
        assert_eq!(
            bits(g.pixels()),
            bits(&reference_gradient(&img, &s)),
            "{text} gradient"
        );
        let l = run_f32(|d| laplacian(&Serial, img.view(), &s, d).unwrap(), w, h);
        assert_eq!(
            bits(l.pixels()),
            bits(&reference_laplacian(&img, &s)),
            "{text} laplacian"
        );
        let (mut rho, mut lap) = (Image::<f32>::new(w, h), Image::<f32>::new(w, h));
        gradient_laplacian(&Serial, img.view(), &s, &mut rho.view_mut(), &mut lap.view_mut()).unwrap();
        assert_eq!(bits(rho.pixels()), bits(g.pixels()), "{text} fused gradient");
        assert_eq!(bits(lap.pixels()), bits(l.pixels()), "{text} fused laplacian");
    }
}

#[test]
fn every_driver_gives_the_same_bits() {
    let img = Image::from_fn(67, 150, |x, y| {
        ((x * 7919 + y * 104729) % 1000) as f32 * 0.37 - 100.0
    });
    for text in ["square:3", "square:15", "rect:31x9", "disk:4", "cross:7"] {
        let s = se(text);
        let mut outs = Vec::new();
        let (mut g, mut gl) = (Vec::new(), Vec::new());
        for par in [&Serial as &dyn Parallel, &Reverse, &Threads::new(3)] {
            let mut out = Padded::new(67, 150, 0.0f32);
            erode(par, img.view(), &s, &mut out.view_mut()).unwrap();
            outs.push(bits(out.finish(0.0).pixels()));
            let out = run_f32(|dst| gradient(par, img.view(), &s, dst).unwrap(), 67, 150);
            g.push(bits(out.pixels()));
            let (mut rho, mut lap) = (Image::<f32>::new(67, 150), Image::<f32>::new(67, 150));
            gradient_laplacian(par, img.view(), &s, &mut rho.view_mut(), &mut lap.view_mut()).unwrap();
            assert_eq!(bits(rho.pixels()), g[0], "{text}: gradient_laplacian's gradient");
            gl.push(bits(lap.pixels()));
        }
        assert!(outs.windows(2).all(|p| p[0] == p[1]), "{text}");
        assert!(g.windows(2).all(|p| p[0] == p[1]), "{text}");
        assert!(gl.windows(2).all(|p| p[0] == p[1]), "{text}");
    }
}

#[test]
fn tophats_of_a_known_image() {
    // A bright 1-pixel spike and a dark 1-pixel pit on a flat 100.
    let mut img = Image::from_fn(7, 7, |_, _| 100u8);
    img.pixels_mut()[2 * 7 + 2] = 200;
    img.pixels_mut()[4 * 7 + 4] = 10;
    let s = se("square:3");
    let top = run_op(&img, &s, tophat);
    let black = run_op(&img, &s, blackhat);
    for (i, (&t, &b)) in top.pixels().iter().zip(black.pixels()).enumerate() {
        assert_eq!(t, if i == 2 * 7 + 2 { 100 } else { 0 }, "tophat at {i}");
        assert_eq!(b, if i == 4 * 7 + 4 { 90 } else { 0 }, "blackhat at {i}");
    }
}

#[test]
fn gradient_and_laplacian_of_a_step() {
    // A vertical step 0 | 10 (f32): ρ = 5 on both sides of it, Λ = ±5.
    let img = Image::from_fn(4, 1, |x, _| if x < 2 { 0.0f32 } else { 10.0 });
    let s = se("square:3");
    let g = run_f32(|d| gradient(&Serial, img.view(), &s, d).unwrap(), 4, 1);
    assert_eq!(g.pixels(), &[0.0, 5.0, 5.0, 0.0]);
    let l = run_f32(|d| laplacian(&Serial, img.view(), &s, d).unwrap(), 4, 1);
    assert_eq!(l.pixels(), &[0.0, 5.0, -5.0, 0.0]);
}

// ---------------------------------------------------------------------------
// Property tests
// ---------------------------------------------------------------------------

fn arb_se() -> impl Strategy<Value = StructuringElement> {
    prop_oneof![
        // Small rectangles: the direct paths.
        (0usize..3, 0usize..3).prop_map(|(a, b)| StructuringElement::rect(2 * a + 1, 2 * b + 1).unwrap()),
        // Large rectangles: doubling and van Herk, often larger than the image.
        (0usize..16, 0usize..16).prop_map(|(a, b)| StructuringElement::rect(2 * a + 1, 2 * b + 1).unwrap()),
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
        (1usize..40, 1usize..40)
    ]
}

/// Rows per band: the default, or small bands so band starts fall at every
/// offset of a van Herk block.
fn arb_band() -> impl Strategy<Value = Option<usize>> {
    prop_oneof![Just(None), (1usize..12).prop_map(Some)]
}

fn arb_u8_image() -> impl Strategy<Value = Image<u8>> {
    arb_size().prop_flat_map(|(w, h)| {
        proptest::collection::vec(any::<u8>(), w * h).prop_map(move |d| Image::from_vec(w, h, d))
    })
}

fn arb_u16_image() -> impl Strategy<Value = Image<u16>> {
    arb_size().prop_flat_map(|(w, h)| {
        proptest::collection::vec(any::<u16>(), w * h).prop_map(move |d| Image::from_vec(w, h, d))
    })
}

fn arb_f32_image() -> impl Strategy<Value = Image<f32>> {
    arb_size().prop_flat_map(|(w, h)| {
        proptest::collection::vec(-1e6f32..1e6, w * h).prop_map(move |d| Image::from_vec(w, h, d))
    })
}

/// Erosion and dilation of `img` by `s` (named `text` in messages) equal
/// the reference.
fn assert_erosion_and_dilation_match_the_reference<T: MorphPixel>(
    img: &Image<T>,
    s: &StructuringElement,
    text: &str,
) {
    for erosion in [true, false] {
        assert_eq!(
            run_kernel(img, s, erosion),
            reference(img, s, erosion),
            "{text} {erosion}"
        );
    }
}

/// f32 images with NaN in some rows only (so that some bands hold NaN and
/// others not) or scattered anywhere.
fn arb_f32_nan_image() -> impl Strategy<Value = Image<f32>> {
    (arb_size(), 0u32..3).prop_flat_map(|((w, h), mode)| {
        let px = prop_oneof![8 => -1e6f32..1e6, 1 => Just(f32::NAN)];
        proptest::collection::vec(px, w * h).prop_map(move |mut d| {
            if mode == 0 {
                // NaN only in the last third of the rows.
                for (i, v) in d.iter_mut().enumerate() {
                    if v.is_nan() && i / w < 2 * h / 3 {
                        *v = 0.5;
                    }
                }
            }
            Image::from_vec(w, h, d)
        })
    })
}

/// Equality that counts NaN as equal to NaN.
fn same_bits(a: &Image<f32>, b: &Image<f32>) -> bool {
    a.pixels()
        .iter()
        .zip(b.pixels())
        .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
}

fn invert(img: &Image<u8>) -> Image<u8> {
    Image::from_vec(
        img.width(),
        img.height(),
        img.pixels().iter().map(|&p| 255 - p).collect(),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn u8_matches_reference(img in arb_u8_image(), s in arb_se(), band in arb_band()) {
        prop_assert_eq!(run_banded(&img, &s, true, band), reference(&img, &s, true));
        prop_assert_eq!(run_banded(&img, &s, false, band), reference(&img, &s, false));
    }

    #[test]
    fn u16_matches_reference(img in arb_u16_image(), s in arb_se(), band in arb_band()) {
        prop_assert_eq!(run_banded(&img, &s, true, band), reference(&img, &s, true));
        prop_assert_eq!(run_banded(&img, &s, false, band), reference(&img, &s, false));
    }

    #[test]
    fn f32_matches_reference(img in arb_f32_image(), s in arb_se(), band in arb_band()) {
        prop_assert_eq!(run_banded(&img, &s, true, band), reference(&img, &s, true));
        prop_assert_eq!(run_banded(&img, &s, false, band), reference(&img, &s, false));
    }

    #[test]
    fn f32_with_nan_matches_reference(img in arb_f32_nan_image(), s in arb_se(), band in arb_band()) {
        for t in tunings(band) {
            for erosion in [true, false] {
                let out = run_tuned(&img, &s, erosion, t);
                prop_assert!(same_bits(&out, &reference(&img, &s, erosion)), "{:?} erosion={}", t, erosion);
            }
        }
        let (w, h) = (img.width(), img.height());
        let g = run_f32(|d| gradient(&Serial, img.view(), &s, d).unwrap(), w, h);
        let expect = Image::from_vec(w, h, reference_gradient(&img, &s));
        prop_assert!(same_bits(&g, &expect));
    }

    #[test]
    fn erosion_and_dilation_are_dual(img in arb_u8_image(), s in arb_se()) {
        // ε_B(X) = max − δ_B̌(max − X): with the reflected SE, for any SE.
        let dual = invert(&run_kernel(&invert(&img), &s.reflected(), false));
        prop_assert_eq!(run_kernel(&img, &s, true), dual);
        let dual = invert(&run_kernel(&invert(&img), &s.reflected(), true));
        prop_assert_eq!(run_kernel(&img, &s, false), dual);
    }

    #[test]
    fn opening_and_closing_bracket_and_are_idempotent(img in arb_u8_image(), s in arb_se()) {
        let open = run_op(&img, &s, opening);
        let close = run_op(&img, &s, closing);
        prop_assert_eq!(&open, &reference(&reference(&img, &s, true), &s, false));
        prop_assert_eq!(&close, &reference(&reference(&img, &s, false), &s, true));
        for ((&o, &x), &c) in open.pixels().iter().zip(img.pixels()).zip(close.pixels()) {
            prop_assert!(o <= x && x <= c, "opening {} <= x {} <= closing {}", o, x, c);
        }
        prop_assert_eq!(&run_op(&open, &s, opening), &open);
        prop_assert_eq!(&run_op(&close, &s, closing), &close);
    }

    #[test]
    fn tophat_is_x_minus_opening(img in arb_u8_image(), s in arb_se()) {
        let open = run_op(&img, &s, opening);
        let top = run_op(&img, &s, tophat);
        let close = run_op(&img, &s, closing);
        let black = run_op(&img, &s, blackhat);
        for (((&x, &o), &t), (&c, &b)) in img.pixels().iter().zip(open.pixels()).zip(top.pixels())
            .zip(close.pixels().iter().zip(black.pixels()))
        {
            // x − o never underflows: the opening lies below X.
            prop_assert!(o <= x);
            prop_assert_eq!(t, x - o);
            prop_assert!(c >= x);
            prop_assert_eq!(b, c - x);
        }
    }

    #[test]
    fn hat_pass_on_every_isa(img in arb_u16_image(), s in arb_se()) {
        let (open, close) = (run_op(&img, &s, opening), run_op(&img, &s, closing));
        for isa in Isa::available() {
            for (kind, start) in [(HatKind::White, &open), (HatKind::Black, &close)] {
                let mut out = Padded::new(img.width(), img.height(), 0u16);
                {
                    let mut dst = out.view_mut();
                    for y in 0..img.height() {
                        dst.row_mut(y).copy_from_slice(&start.pixels()[y * img.width()..(y + 1) * img.width()]);
                    }
                    hat(&Serial, img.view(), &mut dst, kind, isa).unwrap();
                }
                let out = out.finish(0);
                for ((&x, &v), &o) in img.pixels().iter().zip(start.pixels()).zip(out.pixels()) {
                    prop_assert_eq!(o, if kind == HatKind::White { x - v } else { v - x });
                }
            }
        }
    }

    #[test]
    fn f32_tophats(img in arb_f32_image(), s in arb_se()) {
        let open = run_op(&img, &s, opening);
        let top = run_op(&img, &s, tophat);
        let close = run_op(&img, &s, closing);
        let black = run_op(&img, &s, blackhat);
        for (((&x, &o), &t), (&c, &b)) in img.pixels().iter().zip(open.pixels()).zip(top.pixels())
            .zip(close.pixels().iter().zip(black.pixels()))
        {
            prop_assert_eq!(t.to_bits(), (x - o).to_bits());
            prop_assert!(t >= 0.0);
            prop_assert_eq!(b.to_bits(), (c - x).to_bits());
            prop_assert!(b >= 0.0);
        }
    }

    #[test]
    fn fused_gradient_and_laplacian_match_the_reference(
        img in arb_u8_image(),
        s in arb_se(),
        band in arb_band(),
    ) {
        let (w, h) = (img.width(), img.height());
        let (g_ref, l_ref) = (reference_gradient(&img, &s), reference_laplacian(&img, &s));
        for t in tunings(band) {
            let g = run_f32(|d| derive(&Serial, img.view(), &s, d, Derived::Gradient, t).unwrap(), w, h);
            prop_assert_eq!(bits(g.pixels()), bits(&g_ref));
            let l = run_f32(|d| derive(&Serial, img.view(), &s, d, Derived::Laplacian, t).unwrap(), w, h);
            prop_assert_eq!(bits(l.pixels()), bits(&l_ref));
            // Both at once.
            let mut rho = Padded::new(w, h, -7.0f32);
            let mut lap = Padded::new(w, h, -7.0f32);
            gradient_laplacian_tuned(&Serial, img.view(), &s, &mut rho.view_mut(), &mut lap.view_mut(), t)
                .unwrap();
            prop_assert_eq!(bits(rho.finish(-7.0).pixels()), bits(&g_ref));
            prop_assert_eq!(bits(lap.finish(-7.0).pixels()), bits(&l_ref));
        }
    }

    #[test]
    fn f32_gradient_and_laplacian_match_the_reference(img in arb_f32_image(), s in arb_se()) {
        let (w, h) = (img.width(), img.height());
        let g = run_f32(|d| gradient(&Serial, img.view(), &s, d).unwrap(), w, h);
        prop_assert_eq!(bits(g.pixels()), bits(&reference_gradient(&img, &s)));
        let l = run_f32(|d| laplacian(&Serial, img.view(), &s, d).unwrap(), w, h);
        prop_assert_eq!(bits(l.pixels()), bits(&reference_laplacian(&img, &s)));
    }

    #[test]
    fn gradient_from_shared_inputs_equals_gradient_from_image(img in arb_u16_image(), s in arb_se()) {
        let (w, h) = (img.width(), img.height());
        let d = run_kernel(&img, &s, false);
        let e = run_kernel(&img, &s, true);
        let direct = run_f32(|o| gradient(&Serial, img.view(), &s, o).unwrap(), w, h);
        let shared = run_f32(
            |o| gradient_from(&Serial, AnyImage::Gray16(d.view()), AnyImage::Gray16(e.view()), o).unwrap(),
            w,
            h,
        );
        prop_assert_eq!(bits(direct.pixels()), bits(shared.pixels()));
        for isa in Isa::available() {
            // Mixed formats: u16 dilation, f32 erosion.
            let ef = Image::from_vec(w, h, to_f32(&e));
            let mixed = run_f32(
                |o| {
                    let t = Tuning {
                        isa,
                        band_rows: Some(3),
                        stream: Some(true),
                        plain: true,
                    };
                    from_pair(&Serial, None, AnyImage::Gray16(d.view()), AnyImage::GrayF32(ef.view()), o, t)
                        .unwrap()
                },
                w,
                h,
            );
            prop_assert_eq!(bits(direct.pixels()), bits(mixed.pixels()));
        }
        let direct = run_f32(|o| laplacian(&Serial, img.view(), &s, o).unwrap(), w, h);
        let shared = run_f32(
            |o| {
                laplacian_from(
                    &Serial,
                    AnyImage::Gray16(img.view()),
                    AnyImage::Gray16(d.view()),
                    AnyImage::Gray16(e.view()),
                    o,
                )
                .unwrap()
            },
            w,
            h,
        );
        prop_assert_eq!(bits(direct.pixels()), bits(shared.pixels()));
    }
}
