//! Tests of the kernels against brute force, and of the operators through
//! the in-process harness.

use crate::kernels::{self, Metric, RowScratch, RowValues};
use crate::{DeltaP, DistanceTransform};
use mmpipe_plugin_api::parallel::{Parallel, Serial, Threads};
use mmpipe_plugin_api::testing::{self, TestInput};
use mmpipe_plugin_api::{schema_of, ErrorKind, Image, OpError, OpSchema, ParamType, PortKind, Value};
use proptest::prelude::*;

/// Brute force: for every pixel, the minimum over all target pixels of the
/// metric, as an exact integer (squared for Euclidean); `None` = no target.
fn brute_force(img: &Image<u8>, metric: Metric, to_true: bool) -> Vec<Option<u64>> {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let targets: Vec<(i64, i64)> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter(|&(x, y)| (img.get(x as usize, y as usize) != 0) == to_true)
        .collect();
    (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| {
            targets
                .iter()
                .map(|&(tx, ty)| {
                    let (dx, dy) = ((x - tx).abs(), (y - ty).abs());
                    (match metric {
                        Metric::Euclidean => dx * dx + dy * dy,
                        Metric::Chessboard => dx.max(dy),
                        Metric::Cityblock => dx + dy,
                    }) as u64
                })
                .min()
        })
        .collect()
}

/// What the transform must output for a brute-force value.
fn expected_f32(v: Option<u64>, metric: Metric) -> f32 {
    match (v, metric) {
        (None, _) => f32::INFINITY,
        (Some(d2), Metric::Euclidean) => (d2 as f64).sqrt() as f32,
        (Some(d), _) => d as f32,
    }
}

/// Brute-force Δp from brute-force distances.
fn brute_delta_p(a: &Image<u8>, b: &Image<u8>, p: f64, c: f64) -> f64 {
    let da = brute_force(a, Metric::Euclidean, true);
    let db = brute_force(b, Metric::Euclidean, true);
    let w = |d: Option<u64>| d.map_or(c, |d2| (d2 as f64).sqrt().min(c));
    let sum: f64 = da
        .iter()
        .zip(&db)
        .map(|(&x, &y)| (w(x) - w(y)).abs().powf(p))
        .sum();
    (sum / da.len() as f64).powf(1.0 / p)
}

fn transform(img: &Image<u8>, metric: Metric, to_true: bool, threads: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; img.width() * img.height()];
    if threads == 1 {
        kernels::distance_transform(&Serial, img.view(), metric, to_true, &mut out, img.width()).unwrap();
    } else {
        kernels::distance_transform(
            &Threads::new(threads),
            img.view(),
            metric,
            to_true,
            &mut out,
            img.width(),
        )
        .unwrap();
    }
    out
}

const METRICS: [Metric; 3] = [Metric::Euclidean, Metric::Chessboard, Metric::Cityblock];

fn check_against_brute_force(img: &Image<u8>) -> Result<(), TestCaseError> {
    for metric in METRICS {
        for to_true in [true, false] {
            let expected: Vec<f32> = brute_force(img, metric, to_true)
                .into_iter()
                .map(|v| expected_f32(v, metric))
                .collect();
            for threads in [1, 3] {
                let got = transform(img, metric, to_true, threads);
                prop_assert_eq!(
                    &got,
                    &expected,
                    "{:?}, to_true = {}, {} threads, {}x{}",
                    metric,
                    to_true,
                    threads,
                    img.width(),
                    img.height()
                );
            }
        }
    }
    Ok(())
}

/// A binary image of the given size where each pixel is true with
/// probability `density` (0 and 1 included: all false, all true).
fn binary_image(w: std::ops::Range<usize>, h: std::ops::Range<usize>) -> impl Strategy<Value = Image<u8>> {
    (w, h, prop_oneof![Just(0.0), Just(1.0), 0.0f64..1.0, 0.0f64..0.05]).prop_flat_map(|(w, h, density)| {
        proptest::collection::vec(proptest::bool::weighted(density.clamp(0.0, 1.0)), w * h).prop_map(
            move |bits| Image::from_vec(w, h, bits.into_iter().map(|b| if b { 255 } else { 0 }).collect()),
        )
    })
}

/// A sparse image with a few true pixels at arbitrary places: long
/// distances, so rows fall back from the window path to the envelope scans.
fn sparse_image(w: std::ops::Range<usize>, h: std::ops::Range<usize>) -> impl Strategy<Value = Image<u8>> {
    (w, h).prop_flat_map(|(w, h)| {
        proptest::collection::vec((0..w, 0..h), 0..4).prop_map(move |points| {
            let mut img = Image::<u8>::new(w, h);
            for (x, y) in points {
                img.pixels_mut()[y * w + x] = 255;
            }
            img
        })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn transforms_equal_brute_force_on_small_images(img in binary_image(1..14, 1..14)) {
        check_against_brute_force(&img)?;
    }

    #[test]
    fn transforms_equal_brute_force_on_lines(img in prop_oneof![binary_image(1..2, 1..90), binary_image(1..90, 1..2)]) {
        check_against_brute_force(&img)?;
    }

    #[test]
    fn transforms_equal_brute_force_on_sparse_images(img in sparse_image(1..70, 1..40)) {
        check_against_brute_force(&img)?;
    }

    #[test]
    fn transforms_equal_brute_force_across_bands(img in prop_oneof![sparse_image(1..6, 60..200), binary_image(1..5, 60..200)]) {
        // Several bands of BAND = 64 rows: the carries between bands are used.
        check_against_brute_force(&img)?;
    }

    #[test]
    fn sparse_minplus_scans_equal_plain_scans(values in proptest::collection::vec(0u16..400, 1..300), near in 0u8..3) {
        // The chunked scans of the chessboard chamfer against a plain
        // one-pixel-at-a-time scan, on rows that break the rule
        // `a[x] ≤ a[x ± 1] + 1` often (`near = 0`) or rarely, across chunk
        // boundaries, in both lane types.
        let row: Vec<u16> = if near == 0 {
            values
        } else {
            // Mostly a slope, with a few deep pits.
            values.iter().enumerate().map(|(i, &v)| if v % 37 == 0 { 0 } else { 200 + (i as u16 % 50) }).collect()
        };
        let plain = |mut a: Vec<u16>, suffix: bool| {
            if suffix { a.reverse(); }
            for i in 1..a.len() { a[i] = a[i].min(a[i - 1].saturating_add(1)); }
            if suffix { a.reverse(); }
            a
        };
        for suffix in [false, true] {
            let want = plain(row.clone(), suffix);
            let mut got = row.clone();
            let mut tmp = vec![0u16; got.len()];
            if suffix { kernels::suffix_minplus_sparse(&mut got) } else { kernels::prefix_minplus_sparse(&mut got) }
            prop_assert_eq!(&got, &want, "u16 suffix={}", suffix);
            let mut doubling = row.clone();
            if suffix { kernels::suffix_minplus(&mut doubling, &mut tmp) } else { kernels::prefix_minplus(&mut doubling, &mut tmp) }
            prop_assert_eq!(&doubling, &want, "doubling suffix={}", suffix);
            let narrow: Vec<u8> = row.iter().map(|&v| v.min(255) as u8).collect();
            let want8: Vec<u8> = plain(narrow.iter().map(|&v| u16::from(v)).collect(), suffix).iter().map(|&v| v.min(255) as u8).collect();
            let mut got8 = narrow.clone();
            if suffix { kernels::suffix_minplus_sparse(&mut got8) } else { kernels::prefix_minplus_sparse(&mut got8) }
            prop_assert_eq!(got8, want8, "u8 suffix={}", suffix);
        }
    }

    #[test]
    fn chessboard_chamfer_equals_brute_force_on_wide_images(img in prop_oneof![sparse_image(60..260, 1..24), binary_image(60..200, 1..6)]) {
        // Rows wider than one chunk of the sparse scans.
        let expected: Vec<f32> = brute_force(&img, Metric::Chessboard, true)
            .into_iter()
            .map(|v| expected_f32(v, Metric::Chessboard))
            .collect();
        prop_assert_eq!(transform(&img, Metric::Chessboard, true, 1), expected);
    }

    #[test]
    fn chessboard_chamfer_halves_equal_brute_force(img in prop_oneof![sparse_image(1..40, 128..300), binary_image(1..12, 128..200)], threads in 1usize..3) {
        // Tall enough to be cut in halves: each half takes the other's
        // distances (including halves with no target at all).
        let expected: Vec<f32> = brute_force(&img, Metric::Chessboard, true)
            .into_iter()
            .map(|v| expected_f32(v, Metric::Chessboard))
            .collect();
        prop_assert_eq!(transform(&img, Metric::Chessboard, true, threads), expected);
    }

    #[test]
    fn window_path_equals_envelope_scans(img in prop_oneof![binary_image(20..60, 1..8), sparse_image(20..60, 1..8)]) {
        for metric in METRICS {
            let cols = kernels::vertical_pass(&Serial, img.view(), true).unwrap();
            let mut sc = RowScratch::new(img.width());
            let mut reference = RowScratch::new(img.width());
            for y in 0..img.height() {
                let exact = kernels::row_values_exact(&cols, y, metric, &mut reference).to_vec();
                let got: Vec<u64> = match kernels::row_values(&cols, y, metric, &mut sc) {
                    RowValues::Window8(v) => v.iter().map(|&d| u64::from(d)).collect(),
                    RowValues::Window16(v) => v.iter().map(|&d| d as u64).collect(),
                    RowValues::Exact(v) => v.to_vec(),
                };
                prop_assert_eq!(got, exact, "{:?} row {}", metric, y);
            }
        }
    }

    #[test]
    fn separable_rows_equal_brute_force(img in prop_oneof![binary_image(1..50, 1..12), sparse_image(1..70, 1..12)]) {
        // The separable forms (the only ones for some metrics and images):
        // window path and linear scans, row by row, against brute force.
        for metric in METRICS {
            let cols = kernels::vertical_pass(&Serial, img.view(), true).unwrap();
            let expected = brute_force(&img, metric, true);
            let (mut sc, mut reference) = (RowScratch::new(img.width()), RowScratch::new(img.width()));
            for y in 0..img.height() {
                let want: Vec<u64> = expected[y * img.width()..(y + 1) * img.width()]
                    .iter()
                    .map(|v| v.unwrap_or(u64::MAX))
                    .collect();
                let exact = kernels::row_values_exact(&cols, y, metric, &mut reference).to_vec();
                prop_assert_eq!(&exact, &want, "{:?} linear scans, row {}", metric, y);
                let got: Vec<u64> = match kernels::row_values(&cols, y, metric, &mut sc) {
                    RowValues::Window8(v) => v.iter().map(|&d| u64::from(d)).collect(),
                    RowValues::Window16(v) => v.iter().map(|&d| d as u64).collect(),
                    RowValues::Exact(v) => v.to_vec(),
                };
                prop_assert_eq!(got, want, "{:?} row {}", metric, y);
            }
        }
    }

    #[test]
    fn operator_equals_kernel(img in prop_oneof![binary_image(1..40, 1..80), sparse_image(1..40, 1..80)]) {
        // The operator writes rows through `par_rows` with per-thread scratch,
        // the kernel through its own bands: the same values.
        for (name, metric) in [("euclidean", Metric::Euclidean), ("chessboard", Metric::Chessboard), ("cityblock", Metric::Cityblock)] {
            for to in ["true", "false"] {
                let out = testing::run(
                    &DistanceTransform,
                    &[("image", TestInput::from(img.clone()))],
                    &[("metric", name.into()), ("to", to.into())],
                )
                .unwrap();
                let got = out.image("image").as_grayf32().unwrap().pixels().to_vec();
                prop_assert_eq!(got, transform(&img, metric, to == "true", 2), "{} to {}", name, to);
            }
        }
    }

    #[test]
    fn delta_p_equals_brute_force(
        (a, b) in (1usize..12, 1usize..12).prop_flat_map(|(w, h)| (binary_image(w..w + 1, h..h + 1), binary_image(w..w + 1, h..h + 1))),
        p in prop_oneof![Just(1.0), Just(2.0), 1.0f64..4.0],
        c in prop_oneof![Just(5.0), Just(2.0), 0.1f64..20.0],
    ) {
        let fast = kernels::delta_p(&Serial, a.view(), b.view(), p, c).unwrap();
        let slow = brute_delta_p(&a, &b, p, c);
        prop_assert!((fast - slow).abs() <= 1e-12 * slow.max(1.0), "fast {} slow {}", fast, slow);
        // Properties of a metric, and the range.
        let swapped = kernels::delta_p(&Serial, b.view(), a.view(), p, c).unwrap();
        prop_assert!((fast - swapped).abs() <= 1e-12 * fast.max(1.0));
        prop_assert_eq!(kernels::delta_p(&Serial, a.view(), a.view(), p, c).unwrap(), 0.0);
        prop_assert!((0.0..=c * (1.0 + 1e-12)).contains(&fast), "{} not in [0, {}]", fast, c);
        // The same bits whatever the thread count.
        let threaded = kernels::delta_p(&Threads::new(3), a.view(), b.view(), p, c).unwrap();
        prop_assert_eq!(fast.to_bits(), threaded.to_bits());
    }

    #[test]
    fn issue_18_the_ideals_kept_side_gives_the_same_bits(
        (a, b) in (1usize..40, 1usize..30).prop_flat_map(|(w, h)| (
            // Dense and sparse ideals: for a large c the kind of each row
            // (window or linear scans) depends on the row.
            prop_oneof![sparse_image(w..w + 1, h..h + 1), binary_image(w..w + 1, h..h + 1)],
            binary_image(w..w + 1, h..h + 1),
        )),
        p in prop_oneof![Just(1.0), Just(2.0), 1.0f64..4.0],
        // The three row kinds: u8 windows, i16 windows, the linear scans.
        c in prop_oneof![Just(5.0), Just(9.0), Just(14.0), Just(40.0), 0.1f64..60.0],
    ) {
        let side = kernels::IdealSide::new(&Threads::new(2), a.view(), c).unwrap();
        prop_assert!(side.matches(&a.view(), c));
        prop_assert!(!side.matches(&a.view(), c + 1.0));
        let plain = kernels::delta_p(&Serial, a.view(), b.view(), p, c).unwrap();
        let kept = kernels::delta_p_with(&Threads::new(3), a.view(), b.view(), Some(&side), p, c).unwrap();
        prop_assert_eq!(plain.to_bits(), kept.to_bits());
    }

    #[test]
    fn delta_p_on_sparse_images_equals_brute_force(
        (a, b) in (20usize..50, 1usize..30).prop_flat_map(|(w, h)| (sparse_image(w..w + 1, h..h + 1), sparse_image(w..w + 1, h..h + 1))),
        c in prop_oneof![Just(5.0), 10.0f64..40.0],
    ) {
        let fast = kernels::delta_p(&Serial, a.view(), b.view(), 2.0, c).unwrap();
        let slow = brute_delta_p(&a, &b, 2.0, c);
        prop_assert!((fast - slow).abs() <= 1e-12 * slow.max(1.0), "fast {} slow {}", fast, slow);
    }
}

#[test]
fn window_square_roots_in_f32_equal_f64() {
    // Window values are squared distances below 2^15, whose square roots are
    // taken in f32: the same f32 as rounding the f64 root, for every one.
    for d2 in 0..=i16::MAX {
        assert_eq!(f32::from(d2).sqrt(), f64::from(d2).sqrt() as f32, "d2 = {d2}");
    }
}

#[test]
fn tall_images_use_wide_column_distances() {
    // Taller than 65 534 rows: the u32 variant of the column pass.
    let h = 70_000;
    let mut img = Image::<u8>::new(2, h);
    img.pixels_mut()[2 * 3] = 255; // (0, 3)
    img.pixels_mut()[2 * (h - 10) + 1] = 255; // (1, h − 10)
    let expected: Vec<f32> = brute_force(&img, Metric::Euclidean, true)
        .into_iter()
        .map(|v| expected_f32(v, Metric::Euclidean))
        .collect();
    assert_eq!(transform(&img, Metric::Euclidean, true, 2), expected);
    for metric in [Metric::Chessboard, Metric::Cityblock] {
        // Chessboard distances reach 65 535 here: the separable path.
        let expected: Vec<f32> = brute_force(&img, metric, true)
            .into_iter()
            .map(|v| expected_f32(v, metric))
            .collect();
        assert_eq!(transform(&img, metric, true, 2), expected, "{metric:?}");
    }
    let cols = kernels::vertical_pass(&Serial, img.view(), true).unwrap();
    assert_eq!(cols.get(0, h - 1), (h - 1 - 3) as u32);
    assert_eq!(cols.get(1, 0), (h - 10) as u32);
}

#[test]
fn distances_beyond_255_are_exact() {
    // The u8 scans saturate at 255: these images need the u16 chamfer and
    // the city-block fallback.
    for (w, h, points) in [
        (700, 1, vec![(0, 0)]),
        (300, 3, vec![(299, 2), (150, 0)]),
        (2, 400, vec![(1, 0)]),
    ] {
        let mut img = Image::<u8>::new(w, h);
        for (x, y) in points {
            img.pixels_mut()[y * w + x] = 255;
        }
        check_against_brute_force(&img).unwrap();
    }
}

#[test]
fn empty_set_is_infinite_everywhere() {
    let img = Image::<u8>::new(7, 5);
    for metric in METRICS {
        assert!(transform(&img, metric, true, 1)
            .iter()
            .all(|&d| d == f32::INFINITY));
        // Every pixel is false, so the distance to the nearest false one is 0.
        assert!(transform(&img, metric, false, 1).iter().all(|&d| d == 0.0));
    }
}

#[test]
fn padded_output_rows_are_respected() {
    let img = Image::from_fn(5, 3, |x, y| if (x, y) == (0, 0) { 255u8 } else { 0 });
    let stride = 8;
    let mut out = vec![-1.0f32; 2 * stride + 5];
    kernels::distance_transform(&Serial, img.view(), Metric::Cityblock, true, &mut out, stride).unwrap();
    assert_eq!(&out[..5], &[0.0, 1.0, 2.0, 3.0, 4.0]);
    assert_eq!(&out[5..8], &[-1.0, -1.0, -1.0]);
    assert_eq!(&out[2 * stride..], &[2.0, 3.0, 4.0, 5.0, 6.0]);
}

/// Runs chunks last to first: no kernel may depend on the order of its
/// tasks.
struct Reverse;

impl Parallel for Reverse {
    fn for_each(
        &self,
        n: usize,
        grain: usize,
        f: &(dyn Fn(std::ops::Range<usize>) + Sync),
    ) -> Result<(), OpError> {
        let grain = grain.max(1);
        let chunks: Vec<_> = (0..n).step_by(grain).map(|b| b..n.min(b + grain)).collect();
        chunks.into_iter().rev().for_each(f);
        Ok(())
    }
}

#[test]
fn results_do_not_depend_on_the_driver_or_the_task_order() {
    // Several bands of the column pass, several row-pass tasks, and the two
    // chessboard halves; padded output rows.
    let (w, h, stride) = (37, 203, 41);
    let dense = Image::from_fn(w, h, |x, y| if (x * 7 + y * 13) % 11 == 0 { 255u8 } else { 0 });
    let sparse = Image::from_fn(w, h, |x, y| {
        if (x, y) == (3, 190) || (x, y) == (30, 5) {
            255u8
        } else {
            0
        }
    });
    let drivers: [&dyn Parallel; 3] = [&Serial, &Threads::new(3), &Reverse];
    for img in [&dense, &sparse] {
        for metric in METRICS {
            for to_true in [true, false] {
                let packed = transform(img, metric, to_true, 1);
                for par in drivers {
                    let mut out = vec![-7.0f32; (h - 1) * stride + w];
                    kernels::distance_transform(par, img.view(), metric, to_true, &mut out, stride).unwrap();
                    for y in 0..h {
                        let row = &out[y * stride..y * stride + w];
                        assert!(
                            row.iter()
                                .zip(&packed[y * w..(y + 1) * w])
                                .all(|(a, b)| a.to_bits() == b.to_bits()),
                            "{metric:?} to {to_true}, row {y}"
                        );
                        if y + 1 < h {
                            assert!(out[y * stride + w..(y + 1) * stride].iter().all(|&v| v == -7.0));
                        }
                    }
                }
            }
        }
        // Counted pairs (c = 5) and summed rows (c = 40).
        for c in [5.0, 40.0] {
            let want = kernels::delta_p(&Serial, img.view(), sparse.view(), 2.0, c).unwrap();
            assert!(want > 0.0 || std::ptr::eq(img, &sparse));
            for par in drivers {
                let got = kernels::delta_p(par, img.view(), sparse.view(), 2.0, c).unwrap();
                assert_eq!(got.to_bits(), want.to_bits(), "c = {c}");
            }
        }
    }
}

fn documented(s: &OpSchema) {
    assert!(!s.summary.is_empty() && !s.description.is_empty());
    assert!(s.inputs.iter().chain(&s.outputs).all(|p| !p.doc.is_empty()));
    assert!(s.params.iter().all(|p| !p.doc.is_empty()));
}

#[test]
fn schemas_are_documented() {
    let dt = schema_of(&DistanceTransform);
    documented(&dt);
    assert_eq!(
        dt.find_param("metric").unwrap().default,
        Some(Value::from("euclidean"))
    );
    assert_eq!(dt.find_param("to").unwrap().default, Some(Value::from("true")));
    let dp = schema_of(&DeltaP);
    documented(&dp);
    assert_eq!(dp.outputs[0].kind, PortKind::Scalar);
    assert_eq!(dp.outputs[0].name, "delta_p");
    assert_eq!(dp.find_param("p").unwrap().default, Some(Value::Float(2.0)));
    assert_eq!(dp.find_param("c").unwrap().default, Some(Value::Float(5.0)));
    assert_eq!(
        dt.find_param("metric").unwrap().ty,
        ParamType::Enum(vec!["euclidean".into(), "chessboard".into(), "cityblock".into()])
    );
    assert_eq!(
        dt.find_param("to").unwrap().ty,
        ParamType::Enum(vec!["true".into(), "false".into()])
    );
    let constraint = |name: &str| dp.find_param(name).unwrap().ty.describe_constraint(name).unwrap();
    assert_eq!(constraint("p"), "p >= 1.0");
    assert_eq!(constraint("c"), "c > 0.0");
    assert_eq!(dp.find_param("c").unwrap().unit, "px");
}

#[test]
fn distance_transform_operator() {
    // A true pixel at (1, 1) in a 4×3 image.
    let img = Image::from_fn(4, 3, |x, y| if (x, y) == (1, 1) { 255u8 } else { 0 });
    let run = |params: &[(&str, Value)]| {
        let out = testing::run(
            &DistanceTransform,
            &[("image", TestInput::from(img.clone()))],
            params,
        )
        .unwrap();
        out.image("image").as_grayf32().unwrap().pixels().to_vec()
    };
    let s2 = 2f32.sqrt();
    let s5 = 5f32.sqrt();
    assert_eq!(
        run(&[]),
        vec![s2, 1.0, s2, s5, 1.0, 0.0, 1.0, 2.0, s2, 1.0, s2, s5]
    );
    assert_eq!(
        run(&[("metric", "chessboard".into())]),
        vec![1.0, 1.0, 1.0, 2.0, 1.0, 0.0, 1.0, 2.0, 1.0, 1.0, 1.0, 2.0]
    );
    assert_eq!(
        run(&[("metric", "cityblock".into())]),
        vec![2.0, 1.0, 2.0, 3.0, 1.0, 0.0, 1.0, 2.0, 2.0, 1.0, 2.0, 3.0]
    );
    // To the nearest false pixel: 0 except on the true one.
    let to_false = run(&[("to", "false".into())]);
    assert_eq!(to_false.iter().filter(|&&d| d != 0.0).count(), 1);
    assert_eq!(to_false[5], 1.0);
    // A bare TOML boolean names the enum value.
    assert_eq!(run(&[("to", Value::Bool(false))]), to_false);
}

#[test]
fn distance_transform_refuses_unknown_names() {
    let run = |params: &[(&str, Value)]| {
        testing::run(
            &DistanceTransform,
            &[("image", TestInput::from(Image::<u8>::new(2, 2)))],
            params,
        )
        .unwrap_err()
    };
    let err = run(&[("metric", "manhattan".into())]);
    assert_eq!(err.kind, ErrorKind::InvalidParam);
    assert_eq!(err.message, "parameter `metric` cannot be \"manhattan\"");
    let err = run(&[("to", "both".into())]);
    assert_eq!(err.message, "parameter `to` cannot be \"both\"");
}

#[test]
fn distance_transform_of_an_empty_image_is_infinite() {
    let out = testing::run(
        &DistanceTransform,
        &[("image", TestInput::from(Image::<u8>::new(3, 2)))],
        &[],
    )
    .unwrap();
    assert!(out
        .image("image")
        .as_grayf32()
        .unwrap()
        .pixels()
        .iter()
        .all(|d| d.is_infinite()));
}

#[test]
fn distance_transform_refuses_other_formats() {
    let err = testing::run(
        &DistanceTransform,
        &[("image", TestInput::from(Image::<f32>::new(2, 2)))],
        &[],
    )
    .unwrap_err();
    assert_eq!(err.kind, ErrorKind::UnsupportedFormat);
}

fn run_delta_p(
    a: &Image<u8>,
    b: &Image<u8>,
    params: &[(&str, Value)],
) -> Result<f64, mmpipe_plugin_api::OpError> {
    let out = testing::run(
        &DeltaP,
        &[
            ("ideal", TestInput::from(a.clone())),
            ("estimate", TestInput::from(b.clone())),
        ],
        params,
    )?;
    Ok(out.scalar("delta_p"))
}

#[test]
fn delta_p_operator() {
    let a = Image::from_fn(6, 4, |x, _| if x == 0 { 255u8 } else { 0 });
    let b = Image::from_fn(6, 4, |x, _| if x == 5 { 255u8 } else { 0 });
    assert_eq!(run_delta_p(&a, &a, &[]).unwrap(), 0.0);
    let d = run_delta_p(&a, &b, &[]).unwrap();
    assert!((d - brute_delta_p(&a, &b, 2.0, 5.0)).abs() < 1e-12);
    let d1 = run_delta_p(&a, &b, &[("p", Value::Float(1.0)), ("c", Value::Float(2.0))]).unwrap();
    assert!((d1 - brute_delta_p(&a, &b, 1.0, 2.0)).abs() < 1e-12);
    // An empty estimate: w = c everywhere on its side.
    let empty = Image::<u8>::new(6, 4);
    let d = run_delta_p(&a, &empty, &[]).unwrap();
    assert!((d - brute_delta_p(&a, &empty, 2.0, 5.0)).abs() < 1e-12);
    assert_eq!(run_delta_p(&empty, &empty, &[]).unwrap(), 0.0);
}

#[test]
fn delta_p_of_different_sizes_names_both() {
    let err = run_delta_p(&Image::new(4, 3), &Image::new(3, 4), &[]).unwrap_err();
    assert_eq!(err.kind, ErrorKind::InvalidInput);
    assert!(
        err.message.contains("4x3") && err.message.contains("3x4"),
        "{}",
        err.message
    );
}

#[test]
fn delta_p_checks_its_parameters() {
    let a = Image::<u8>::new(2, 2);
    for (p, c, message) in [
        (0.5, 5.0, "parameter `p` = 0.5 is out of range"),
        (2.0, 0.0, "parameter `c` = 0.0 is out of range"),
        (2.0, -1.0, "parameter `c` = -1.0 is out of range"),
        (f64::NAN, 5.0, "parameter `p` must be a finite number, found NaN"),
        (
            2.0,
            f64::INFINITY,
            "parameter `c` must be a finite number, found inf",
        ),
    ] {
        let err = run_delta_p(&a, &a, &[("p", Value::Float(p)), ("c", Value::Float(c))]).unwrap_err();
        assert_eq!(err.kind, ErrorKind::InvalidParam, "p = {p}, c = {c}");
        assert_eq!(err.message, message);
    }
    assert_eq!(
        run_delta_p(&a, &a, &[("p", Value::Float(1.0)), ("c", Value::Float(1e-9))]).unwrap(),
        0.0
    );
}

#[test]
fn reused_scratch_gives_the_same_results() {
    // The operator keeps its row scratch per thread from call to call: a
    // city-block call must not disturb a later chessboard or Euclidean one
    // (it once did, through a shared buffer).
    let dense = Image::from_fn(19, 6, |x, y| if (x * 7 + y * 13) % 11 == 0 { 255u8 } else { 0 });
    let full = Image::from_vec(19, 6, vec![255u8; 19 * 6]);
    let sparse = Image::from_fn(19, 6, |x, y| if (x, y) == (18, 5) { 255u8 } else { 0 });
    let cases = [
        (&dense, "true"),
        (&sparse, "true"),
        (&full, "false"),
        (&dense, "false"),
    ];
    let check = |img: &Image<u8>, to: &str, name: &str, metric: Metric| {
        let out = testing::run(
            &DistanceTransform,
            &[("image", TestInput::from(img.clone()))],
            &[("metric", name.into()), ("to", to.into())],
        )
        .unwrap();
        let got = out.image("image").as_grayf32().unwrap().pixels().to_vec();
        assert_eq!(got, transform(img, metric, to == "true", 1), "{name} to {to}");
    };
    for (first, to_first) in cases {
        for (img, to) in cases {
            check(first, to_first, "cityblock", Metric::Cityblock);
            check(img, to, "chessboard", Metric::Chessboard);
            check(img, to, "euclidean", Metric::Euclidean);
        }
    }
}

#[test]
fn issue_18_delta_p_reuses_the_ideal_only_while_it_is_the_same_image() {
    let blob = |cx: i64, cy: i64, r: i64| {
        Image::from_fn(64, 48, |x, y| {
            let (dx, dy) = (x as i64 - cx, y as i64 - cy);
            if dx * dx + dy * dy <= r * r {
                255u8
            } else {
                0
            }
        })
    };
    let score = |ideal: &Image<u8>, estimate: &Image<u8>| {
        let out = testing::run(
            &DeltaP,
            &[
                ("ideal", TestInput::from(ideal.clone())),
                ("estimate", TestInput::from(estimate.clone())),
            ],
            &[],
        )
        .unwrap();
        out.scalar("delta_p")
    };
    let plain = |ideal: &Image<u8>, estimate: &Image<u8>| {
        kernels::delta_p(&Serial, ideal.view(), estimate.view(), 2.0, 5.0).unwrap()
    };
    let (ideal, other_ideal) = (blob(30, 20, 10), blob(31, 20, 10));
    // A sweep: one ideal, several estimates; then the ideal changes by one
    // pixel column, and back.
    for (i, e) in [blob(28, 22, 9), blob(30, 20, 12), blob(10, 10, 5)]
        .iter()
        .enumerate()
    {
        assert_eq!(
            score(&ideal, e).to_bits(),
            plain(&ideal, e).to_bits(),
            "trial {i}"
        );
    }
    let e = blob(29, 21, 11);
    assert_eq!(
        score(&other_ideal, &e).to_bits(),
        plain(&other_ideal, &e).to_bits()
    );
    assert_eq!(score(&ideal, &e).to_bits(), plain(&ideal, &e).to_bits());
    assert_ne!(
        plain(&ideal, &e),
        plain(&other_ideal, &e),
        "the two ideals differ"
    );
}

#[test]
fn issue_18_a_kept_side_for_a_large_cut_off_keeps_each_rows_own_kind() {
    // For c beyond the window paths' budget each row picks the window path
    // or the linear scans by its own distances (the fuzz target found it
    // with a c near the parameter's upper range): a dense top half and an
    // empty bottom half get both kinds in one image.
    let a = Image::from_fn(37, 40, |x, y| if y < 20 && (x + y) % 3 != 0 { 255u8 } else { 0 });
    let b = Image::from_fn(37, 40, |x, y| if (x * 7 + y) % 5 == 0 { 255u8 } else { 0 });
    for c in [12.0, 40.0, 100.0, 1e6, 1e300] {
        let side = kernels::IdealSide::new(&Serial, a.view(), c).unwrap();
        let plain = kernels::delta_p(&Serial, a.view(), b.view(), 2.0, c).unwrap();
        let kept = kernels::delta_p_with(&Serial, a.view(), b.view(), Some(&side), 2.0, c).unwrap();
        assert_eq!(plain.to_bits(), kept.to_bits(), "c {c}");
    }
}
