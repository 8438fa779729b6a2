use super::*;
use mmpipe_plugin_api::testing;
use mmpipe_plugin_api::{ErrorKind, Image, Value};
use proptest::prelude::*;

/// The plain definition of a 1-D correlation, for the scipy-ordered one.
fn naive(src: &Plane, kernel: &[f64], axis: usize, extend: Extend) -> Plane {
    let r = kernel.len() as isize / 2;
    Plane::from_fn(src.width, src.height, |x, y| {
        let n = if axis == 0 { src.height } else { src.width };
        let i = if axis == 0 { y } else { x } as isize;
        (-r..=r)
            .map(|k| {
                let v = extended(i + k, n, extend).map_or(0.0, |j| {
                    if axis == 0 {
                        src.get(x, j)
                    } else {
                        src.get(j, y)
                    }
                });
                v * kernel[(k + r) as usize]
            })
            .sum()
    })
}

proptest! {
    #[test]
    fn correlation_equals_its_definition(
        (w, h) in (1usize..12, 1usize..12),
        seed in any::<u64>(),
        axis in 0usize..2,
        reflect in any::<bool>(),
        sigma in 0.3f64..3.0,
    ) {
        let mix = mmpipe_plugin_api::random::mix;
        let src = Plane::from_fn(w, h, |x, y| (mix(seed ^ (y * w + x) as u64) % 1000) as f64 / 7.0);
        let extend = if reflect { Extend::Reflect } else { Extend::Zero };
        let k = gaussian_kernel(sigma);
        let fast = correlate1d(&src, &k, axis, extend, false);
        let slow = naive(&src, &k, axis, extend);
        for (a, b) in fast.data.iter().zip(&slow.data) {
            prop_assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{a} vs {b}");
        }
        let d = correlate1d(&src, &[-1.0, 0.0, 1.0], axis, extend, true);
        let slow = naive(&src, &[-1.0, 0.0, 1.0], axis, extend);
        prop_assert_eq!(d.data, slow.data);
    }
}

#[test]
fn gaussian_kernels_are_normalized_and_symmetric() {
    for sigma in [0.5, 1.0, 2.0, 7.3, 20.0] {
        let k = gaussian_kernel(sigma);
        assert_eq!(k.len(), 2 * ((4.0 * sigma + 0.5) as usize) + 1);
        assert!((k.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        for j in 0..k.len() / 2 {
            assert_eq!(k[j], k[k.len() - 1 - j]);
        }
    }
    // NumPy's sum of more than 8 elements pairs them in eight lanes.
    let a: Vec<f64> = (0..20).map(|i| 1.0 / (i as f64 + 1.0)).collect();
    assert!((numpy_sum(&a) - a.iter().sum::<f64>()).abs() < 1e-12);
}

fn step(w: usize, h: usize, at: usize, level: u8) -> Image<u8> {
    Image::from_fn(w, h, |x, _| if x >= at { level } else { 0 })
}

#[test]
fn a_step_of_height_s_has_sobel_magnitude_4s() {
    let img = step(8, 5, 4, 50);
    let out = testing::run(&Sobel, &[("image", img.into())], &[]).unwrap();
    let mag = out.image("image").as_grayf32().unwrap();
    assert_eq!(mag.get(3, 2), 200.0);
    assert_eq!(mag.get(4, 2), 200.0);
    assert_eq!(mag.get(1, 2), 0.0);
    let img = step(8, 5, 4, 50);
    let out = testing::run(
        &Sobel,
        &[("image", img.into())],
        &[("output", Value::from("direction"))],
    )
    .unwrap();
    assert_eq!(
        out.image("image").as_grayf32().unwrap().get(3, 2),
        0.0,
        "the gradient points along +x"
    );
}

#[test]
fn canny_on_a_step_gives_scikit_images_pixels() {
    // skimage.feature.canny(img, 1.0, 10, 50) on this image (0.26): the two
    // columns beside the step tie in magnitude; rounding in the smoothing
    // breaks the tie towards column 9 except near the top and bottom rows.
    let img = step(20, 12, 10, 200);
    let params = [
        ("sigma", Value::Float(1.0)),
        ("low", Value::Float(10.0)),
        ("high", Value::Float(50.0)),
    ];
    let out = testing::run(&Canny, &[("image", img.into())], &params).unwrap();
    let edges = out.image("image").as_gray8().unwrap();
    for y in 1..11 {
        let row: Vec<usize> = (0..20).filter(|&x| edges.get(x, y) == 255).collect();
        let expected = if y == 1 || y == 10 { vec![9, 10] } else { vec![9] };
        assert_eq!(row, expected, "row {y}");
    }
    // The one-pixel frame is never an edge.
    assert!((0..20).all(|x| edges.get(x, 0) == 0 && edges.get(x, 11) == 0));
}

#[test]
fn canny_hysteresis_keeps_weak_edges_connected_to_strong_ones() {
    // A step that fades from 200 to 20 down the image: with high between
    // the two, the faint part survives only because it joins the strong.
    let img = Image::from_fn(20, 30, |x, y| {
        if x >= 10 {
            (200 - 6 * y as i32).max(20) as u8
        } else {
            0
        }
    });
    let run = |low: f64, high: f64| {
        let params = [
            ("sigma", Value::Float(1.0)),
            ("low", Value::Float(low)),
            ("high", Value::Float(high)),
        ];
        let out = testing::run(&Canny, &[("image", img.clone().into())], &params).unwrap();
        out.image("image")
            .as_gray8()
            .unwrap()
            .pixels()
            .iter()
            .filter(|&&v| v == 255)
            .count()
    };
    let both = run(40.0, 400.0);
    let strong_only = run(400.0, 400.0);
    assert!(both > strong_only && strong_only > 0, "{both} vs {strong_only}");
    let err = testing::run(
        &Canny,
        &[("image", img.clone().into())],
        &[("low", Value::Float(5.0)), ("high", Value::Float(1.0))],
    )
    .unwrap_err();
    assert_eq!(err.kind, ErrorKind::InvalidParam);
}

#[test]
fn canny_on_a_textured_image_gives_scikit_images_pixels() {
    // skimage.feature.canny(img, 1.5, 20, 60) (0.26) on
    // img = (7x² + 3y² + 5xy + 40·((x//6 + y//5) % 2)) % 256, 24×20, u8:
    // bit x of row y is edge (x, y).
    let (w, h) = (24usize, 20usize);
    let img = Image::from_fn(w, h, |x, y| {
        ((7 * x * x + 3 * y * y + 5 * x * y + 40 * ((x / 6 + y / 5) % 2)) % 256) as u8
    });
    let expected: [u32; 20] = [
        0, 2002700, 6592708, 4507718, 4481090, 4194368, 196736, 360580, 819334, 540800, 602240, 335750,
        198156, 99344, 65312, 66656, 66624, 1216, 8064, 0,
    ];
    let params = [
        ("sigma", Value::Float(1.5)),
        ("low", Value::Float(20.0)),
        ("high", Value::Float(60.0)),
    ];
    let out = testing::run(&Canny, &[("image", img.into())], &params).unwrap();
    let edges = out.image("image").as_gray8().unwrap();
    let rows: Vec<u32> = (0..h)
        .map(|y| (0..w).map(|x| u32::from(edges.get(x, y) == 255) << x).sum())
        .collect();
    assert_eq!(rows, expected);
}
