use super::*;
use mmpipe_plugin_api::testing;
use mmpipe_plugin_api::{ErrorKind, Image, Value};
use proptest::prelude::*;

fn picture(rows: &[&str]) -> Image<u8> {
    Image::from_fn(rows[0].len(), rows.len(), |x, y| {
        if rows[y].as_bytes()[x] == b'#' {
            255
        } else {
            0
        }
    })
}

fn gray8(out: &testing::TestOutputs) -> Image<u8> {
    out.image("image").as_gray8().unwrap().clone()
}

#[test]
fn reconstruct_runs_through_the_abi_in_every_format() {
    let mask = Image::from_vec(3, 1, vec![5u8, 9, 9]);
    let marker = Image::from_vec(3, 1, vec![0u8, 0, 7]);
    let out = testing::run(
        &Reconstruct,
        &[("marker", marker.into()), ("mask", mask.into())],
        &[],
    )
    .unwrap();
    assert_eq!(gray8(&out).pixels(), &[5, 7, 7]);
    let mask = Image::from_vec(3, 1, vec![0.5f32, 9.0, 9.0]);
    let marker = Image::from_vec(3, 1, vec![9.0f32, 9.0, 9.5]);
    let out = testing::run(
        &Reconstruct,
        &[("marker", marker.into()), ("mask", mask.into())],
        &[("method", Value::from("erosion"))],
    )
    .unwrap();
    assert_eq!(
        out.image("image").as_grayf32().unwrap().pixels(),
        &[9.0, 9.0, 9.0]
    );
}

#[test]
fn reconstruct_refuses_a_marker_above_the_mask_naming_the_pixel() {
    let mask = Image::from_vec(2, 2, vec![5u8, 5, 5, 5]);
    let marker = Image::from_vec(2, 2, vec![0u8, 0, 6, 0]);
    let err = testing::run(
        &Reconstruct,
        &[("marker", marker.into()), ("mask", mask.into())],
        &[],
    )
    .unwrap_err();
    assert_eq!(err.kind, ErrorKind::InvalidInput);
    assert!(
        err.message.contains("[0, 1]") && err.message.contains("marker <= mask"),
        "{}",
        err.message
    );
    let f = Image::from_vec(2, 2, vec![0.0f32; 4]);
    let err = testing::run(
        &Reconstruct,
        &[
            ("marker", f.into()),
            ("mask", Image::from_vec(2, 2, vec![0u8; 4]).into()),
        ],
        &[],
    )
    .unwrap_err();
    assert!(
        err.message.contains("grayf32") && err.message.contains("gray8"),
        "{}",
        err.message
    );
}

#[test]
fn fill_holes_fills_enclosed_background_only() {
    let img = picture(&[
        "..........",
        ".####.....",
        ".#..#.###.",
        ".####.#.#.",
        "......#...",
    ]);
    let out = testing::run(&FillHoles, &[("image", img.into())], &[]).unwrap();
    let expected = picture(&[
        "..........",
        ".####.....",
        ".####.###.",
        ".####.#.#.",
        "......#...",
    ]);
    assert_eq!(gray8(&out), expected);
}

#[test]
fn fill_holes_connectivity_is_that_of_the_background() {
    // A hole whose only way out is a diagonal gap.
    let img = picture(&["#####", "#..##", "#.#.#", "##..#", "#####"]);
    let img_closed = picture(&["#####", "#####", "#####", "#####", "#####"]);
    let four = testing::run(&FillHoles, &[("image", img.clone().into())], &[]).unwrap();
    assert_eq!(gray8(&four), img_closed);
    let ring = picture(&[".....", ".###.", ".#.#.", "..##.", "....."]);
    let eight = testing::run(
        &FillHoles,
        &[("image", ring.clone().into())],
        &[("connectivity", Value::Int(8))],
    )
    .unwrap();
    // With 8-connectivity the background leaks in through the corner.
    assert_eq!(gray8(&eight), ring);
    let four = testing::run(&FillHoles, &[("image", ring.into())], &[]).unwrap();
    assert_eq!(
        gray8(&four),
        picture(&[".....", ".###.", ".###.", "..##.", "....."])
    );
}

#[test]
fn grey_fill_holes_raises_basins_to_their_rim() {
    // A basin walled by 9 except for a notch of 6 on the right border: each
    // pixel rises to the lowest pass by which it can drain out.
    let img = Image::from_vec(5, 3, vec![9u8, 9, 9, 9, 9, 9, 2, 7, 3, 6, 9, 9, 9, 9, 9]);
    let out = testing::run(&FillHoles, &[("image", img.into())], &[]).unwrap();
    assert_eq!(
        gray8(&out).pixels(),
        &[9, 9, 9, 9, 9, 9, 7, 7, 6, 6, 9, 9, 9, 9, 9]
    );
    let closed = Image::from_vec(5, 3, vec![9u8, 9, 9, 9, 9, 9, 2, 7, 3, 9, 9, 9, 9, 9, 9]);
    let out = testing::run(&FillHoles, &[("image", closed.into())], &[]).unwrap();
    assert!(gray8(&out).pixels().iter().all(|&v| v == 9));
}

#[test]
fn hysteresis_keeps_weak_pixels_connected_to_strong_ones() {
    // Strong 200, weak 100, background 0; thresholds 50 and 150.
    let img = Image::from_vec(6, 2, vec![200u8, 100, 100, 0, 100, 100, 0, 0, 0, 100, 0, 0]);
    let params = [("low", Value::Float(50.0)), ("high", Value::Float(150.0))];
    let out = testing::run(&Hysteresis, &[("image", img.clone().into())], &params).unwrap();
    assert_eq!(gray8(&out).pixels(), &[255, 255, 255, 0, 0, 0, 0, 0, 0, 0, 0, 0]);
    // Strictly above: a pixel equal to high is not strong.
    let at = [("low", Value::Float(50.0)), ("high", Value::Float(200.0))];
    let out = testing::run(&Hysteresis, &[("image", img.clone().into())], &at).unwrap();
    assert!(gray8(&out).pixels().iter().all(|&v| v == 0));
    // 8-connectivity joins the diagonal pixel at (3, 1) to (2, 0).
    let eight = [
        ("low", Value::Float(50.0)),
        ("high", Value::Float(150.0)),
        ("connectivity", Value::Int(8)),
    ];
    let out = testing::run(&Hysteresis, &[("image", img.clone().into())], &eight).unwrap();
    assert_eq!(
        gray8(&out).pixels(),
        &[255, 255, 255, 0, 255, 255, 0, 0, 0, 255, 0, 0]
    );
    // The same as fractions of the largest value (200): 0.25 and 0.75.
    let relative = [
        ("low", Value::Float(0.25)),
        ("high", Value::Float(0.75)),
        ("connectivity", Value::Int(8)),
        ("relative", Value::Bool(true)),
    ];
    let out = testing::run(&Hysteresis, &[("image", img.into())], &relative).unwrap();
    assert_eq!(
        gray8(&out).pixels(),
        &[255, 255, 255, 0, 255, 255, 0, 0, 0, 255, 0, 0]
    );
}

#[test]
fn h_maxima_keeps_maxima_of_height_h() {
    // Peaks of height 4 (at 1) and 2 (at 5) above a floor of 1; the global
    // maximum is always kept.
    let img = Image::from_vec(7, 1, vec![1u8, 5, 1, 1, 1, 3, 1]);
    let run = |h: f64| {
        let out = testing::run(
            &HMaxima,
            &[("image", img.clone().into())],
            &[("h", Value::Float(h))],
        )
        .unwrap();
        gray8(&out).pixels().to_vec()
    };
    assert_eq!(run(1.0), vec![0, 255, 0, 0, 0, 255, 0]);
    assert_eq!(run(2.0), vec![0, 255, 0, 0, 0, 255, 0]);
    assert_eq!(run(3.0), vec![0, 255, 0, 0, 0, 0, 0]);
    assert_eq!(run(2.5), vec![0, 255, 0, 0, 0, 0, 0]);
    assert_eq!(run(5.0), vec![0; 7], "h above the range");
    let out = testing::run(
        &HMinima,
        &[("image", img.clone().into())],
        &[("h", Value::Float(2.0))],
    )
    .unwrap();
    // The floor is the only minimum, and it is global.
    assert_eq!(gray8(&out).pixels(), &[255, 0, 255, 255, 255, 0, 255]);
    let err = testing::run(&HMaxima, &[("image", img.into())], &[("h", Value::Float(0.0))]).unwrap_err();
    assert_eq!(err.kind, ErrorKind::InvalidParam);
}

#[test]
fn h_extrema_refuse_non_finite_floats() {
    let img = Image::from_vec(2, 1, vec![1.0f32, f32::INFINITY]);
    let err = testing::run(&HMaxima, &[("image", img.into())], &[("h", Value::Float(1.0))]).unwrap_err();
    assert!(err.message.contains("[1, 0]"), "{}", err.message);
}

/// Reference: the h-maxima of an integer image with the literal iterated
/// reconstruction in place of the hybrid one.
fn h_maxima_by_iteration(img: &Levels<u8>, h: u8, c: Connectivity) -> Vec<bool> {
    let shifted = Levels::from_fn(img.width, img.height, |x, y| img.get(x, y).saturating_sub(h));
    let rec = reconstruct::reconstruct_by_iteration(&shifted, img, Method::Dilation, c).unwrap();
    img.data
        .iter()
        .zip(&rec.data)
        .map(|(&v, &r)| v - r >= h)
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn hysteresis_equals_flood_fill_of_components(
        (w, h) in (1usize..20, 1usize..20),
        seed in any::<u64>(),
        eight in any::<bool>(),
        (low, high) in (0u8..255, 0u8..255),
    ) {
        let mix = mmpipe_plugin_api::random::mix;
        let img = Levels::from_fn(w, h, |x, y| (mix(seed ^ (y * w + x) as u64) % 256) as u8);
        let c = if eight { Connectivity::Eight } else { Connectivity::Four };
        let (low, high) = (f64::from(low.min(high)), f64::from(high));
        let got = hysteresis(&img, low, high, c);
        // Label the components of `> low` by flood fill; keep those with a pixel `> high`.
        let weak: Vec<bool> = img.data.iter().map(|&v| f64::from(v) > low).collect();
        let mut label = vec![usize::MAX; w * h];
        let mut expected = vec![false; w * h];
        for start in 0..w * h {
            if !weak[start] || label[start] != usize::MAX {
                continue;
            }
            let mut members = vec![start];
            label[start] = start;
            let mut k = 0;
            while k < members.len() {
                let p = members[k];
                k += 1;
                let (x, y) = ((p % w) as isize, (p / w) as isize);
                for dy in -1..=1isize {
                    for dx in -1..=1isize {
                        if (dx, dy) == (0, 0) || (!eight && dx != 0 && dy != 0) {
                            continue;
                        }
                        let (qx, qy) = (x + dx, y + dy);
                        if qx < 0 || qy < 0 || qx >= w as isize || qy >= h as isize {
                            continue;
                        }
                        let q = qy as usize * w + qx as usize;
                        if weak[q] && label[q] == usize::MAX {
                            label[q] = start;
                            members.push(q);
                        }
                    }
                }
            }
            let strong = members.iter().any(|&p| f64::from(img.data[p]) > high);
            for p in members {
                expected[p] = strong;
            }
        }
        prop_assert_eq!(got, expected);
    }

    #[test]
    fn h_maxima_equal_their_definition_through_iterated_reconstruction(
        (w, h) in (1usize..16, 1usize..16),
        seed in any::<u64>(),
        hh in 1u8..40,
        eight in any::<bool>(),
    ) {
        let mix = mmpipe_plugin_api::random::mix;
        let img = Levels::from_fn(w, h, |x, y| (mix(seed ^ (y * w + x) as u64) % 64) as u8);
        let c = if eight { Connectivity::Eight } else { Connectivity::Four };
        let got = h_extrema_integer(&img, f64::from(hh), true, c);
        let expected = if f64::from(hh) > range(&img) { vec![false; w * h] } else { h_maxima_by_iteration(&img, hh, c) };
        prop_assert_eq!(got, expected);
    }

    #[test]
    fn fill_holes_of_a_binary_image_leaves_no_background_unreachable_from_the_border(
        (w, h) in (1usize..20, 1usize..20),
        seed in any::<u64>(),
        density in 20u64..80,
    ) {
        let mix = mmpipe_plugin_api::random::mix;
        let img = Image::from_fn(w, h, |x, y| if mix(seed ^ (y * w + x) as u64) % 100 < density { 255u8 } else { 0 });
        let out = testing::run(&FillHoles, &[("image", img.clone().into())], &[]).unwrap();
        let filled = gray8(&out);
        // Background that stays is exactly what a 4-connected flood from
        // the border's background reaches.
        let mut reached = vec![false; w * h];
        let mut stack: Vec<usize> = (0..w * h)
            .filter(|&p| {
                let (x, y) = (p % w, p / w);
                (x == 0 || y == 0 || x + 1 == w || y + 1 == h) && img.pixels()[p] == 0
            })
            .collect();
        for &p in &stack {
            reached[p] = true;
        }
        while let Some(p) = stack.pop() {
            let (x, y) = (p % w, p / w);
            let mut visit = |q: usize| {
                if img.pixels()[q] == 0 && !reached[q] {
                    reached[q] = true;
                    stack.push(q);
                }
            };
            if x > 0 { visit(p - 1); }
            if x + 1 < w { visit(p + 1); }
            if y > 0 { visit(p - w); }
            if y + 1 < h { visit(p + w); }
        }
        let expected: Vec<u8> = reached.iter().map(|&r| if r { 0 } else { 255 }).collect();
        prop_assert_eq!(filled.pixels(), &expected[..]);
    }
}
