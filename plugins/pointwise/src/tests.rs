//! Tests of `threshold` and `invert` through the in-process harness.
//!
//! Reference thresholds were computed with `skimage.filters.threshold_otsu`
//! (scikit-image 0.25) and `cv2.threshold(..., THRESH_OTSU)` (OpenCV 4) on
//! the same synthetic images, built in Python with the same formulas.

use super::*;
use mmpipe_plugin_api::testing::{self, TestInput};
use mmpipe_plugin_api::{schema_of, ErrorKind, Image, OwnedImage, ParamType, Value};
use proptest::prelude::*;

fn run_threshold(img: OwnedImage, params: &[(&str, Value)]) -> Result<(Image<u8>, f64), OpError> {
    let out = testing::run(&Threshold, &[("image", TestInput::Image(img))], params)?;
    let bin = out.image("image").as_gray8().expect("gray8 output").clone();
    Ok((bin, out.scalar("threshold")))
}

fn run_invert(img: OwnedImage) -> OwnedImage {
    testing::run(&Invert, &[("image", TestInput::Image(img))], &[])
        .unwrap()
        .image("image")
        .clone()
}

fn value(t: f64) -> Value {
    Value::Table(vec![("value".into(), Value::Float(t))])
}

/// The bimodal test image (64×48) of the reference computation.
fn synthetic() -> Image<u8> {
    Image::from_fn(64, 48, |x, y| {
        let a = (x * 31 + y * 17 + x * y * 7) % 61;
        if (x * x + y * 3) % 5 < 2 {
            (30 + a) as u8
        } else {
            (140 + (a * 3) % 90) as u8
        }
    })
}

#[test]
fn schemas_are_documented() {
    for s in [schema_of(&Threshold), schema_of(&Invert)] {
        assert!(!s.description.is_empty() && !s.summary.is_empty());
        assert!(s.inputs.iter().chain(&s.outputs).all(|p| !p.doc.is_empty()));
        assert!(s.params.iter().all(|p| !p.doc.is_empty()));
    }
    let t = schema_of(&Threshold);
    assert_eq!(
        t.find_param("threshold").unwrap().default,
        Some(Value::from("otsu"))
    );
    assert_eq!(t.find_param("invert").unwrap().default, Some(Value::Bool(false)));
    let ParamType::Choice(variants) = &t.find_param("threshold").unwrap().ty else {
        panic!("threshold is a choice")
    };
    let variants: Vec<_> = variants
        .iter()
        .map(|v| (v.name.as_str(), v.value, v.doc.as_str()))
        .collect();
    assert_eq!(
        variants,
        [
            (
                "value",
                Some((None, None)),
                "a fixed threshold t, in the image's grey levels"
            ),
            (
                "fraction_of_max",
                Some((None, None)),
                "t = this fraction of the image's largest value (NaN left out), as MGT = f * max rho"
            ),
            (
                "otsu",
                None,
                "Otsu's threshold, maximizing the between-class variance"
            ),
        ]
    );
    assert_eq!(
        Invert.schema().outputs[0].same_format_as.as_deref(),
        Some("image")
    );
}

#[test]
fn a_fraction_of_the_maximum_thresholds_relative_to_the_brightest_pixel() {
    let fraction = |f: f64| Value::Table(vec![("fraction_of_max".into(), Value::Float(f))]);
    let img = Image::from_vec(5, 1, vec![0.0f32, 10.0, 30.0, f32::NAN, 40.0]);
    let (bin, t) = run_threshold(img.into(), &[("threshold", fraction(0.5))]).unwrap();
    assert_eq!(t, 20.0);
    assert_eq!(bin.pixels(), &[0, 0, 255, 0, 255]);
    let img = Image::from_vec(3, 1, vec![50u8, 100, 200]);
    let (bin, t) = run_threshold(img.into(), &[("threshold", fraction(0.5))]).unwrap();
    assert_eq!((t, bin.pixels()), (100.0, &[0u8, 0, 255][..]));
}

#[test]
fn fixed_threshold_is_strictly_greater() {
    let img = Image::from_vec(5, 1, vec![0u8, 127, 128, 129, 255]);
    let (bin, t) = run_threshold(img.clone().into(), &[("threshold", value(128.0))]).unwrap();
    assert_eq!(t, 128.0);
    assert_eq!(bin.pixels(), &[0, 0, 0, 255, 255]);
    let (bin, _) = run_threshold(
        img.into(),
        &[("threshold", value(128.0)), ("invert", true.into())],
    )
    .unwrap();
    assert_eq!(bin.pixels(), &[255, 255, 255, 0, 0]);
    // Fractional and out-of-range thresholds are fine.
    let img = Image::from_vec(3, 1, vec![0u8, 1, 2]);
    let (bin, _) = run_threshold(img.clone().into(), &[("threshold", value(0.5))]).unwrap();
    assert_eq!(bin.pixels(), &[0, 255, 255]);
    let (bin, _) = run_threshold(img.into(), &[("threshold", value(-1.0))]).unwrap();
    assert_eq!(bin.pixels(), &[255, 255, 255]);
}

#[test]
fn fixed_threshold_on_gray16_and_float() {
    let img = Image::from_vec(4, 1, vec![0u16, 1000, 1001, 65535]);
    let (bin, _) = run_threshold(img.into(), &[("threshold", value(1000.0))]).unwrap();
    assert_eq!(bin.pixels(), &[0, 0, 255, 255]);
    let img = Image::from_vec(5, 1, vec![0.25f32, 0.5, 0.75, f32::NAN, f32::INFINITY]);
    let (bin, _) = run_threshold(img.clone().into(), &[("threshold", value(0.5))]).unwrap();
    assert_eq!(bin.pixels(), &[0, 0, 255, 0, 255]);
    let (bin, _) = run_threshold(img.into(), &[("threshold", value(0.5)), ("invert", true.into())]).unwrap();
    assert_eq!(bin.pixels(), &[255, 255, 0, 255, 0]);
}

#[test]
fn otsu_is_the_default_and_matches_skimage_and_opencv_on_gray8() {
    let img = synthetic();
    let (bin, t) = run_threshold(img.clone().into(), &[]).unwrap();
    // skimage.filters.threshold_otsu = 90, cv2 THRESH_OTSU = 90.0.
    assert_eq!(t, 90.0);
    assert_eq!(bin.pixels().iter().filter(|&&p| p == 255).count(), 1843);
    for (o, &p) in bin.pixels().iter().zip(img.pixels()) {
        assert_eq!(*o, if p > 90 { 255 } else { 0 });
    }
}

#[test]
fn otsu_on_tiny_histograms() {
    // skimage and OpenCV: 10 for [10, 10, 200, 200], 100 for [0, 0, 0, 100, 100, 255].
    let (_, t) = run_threshold(Image::from_vec(4, 1, vec![10u8, 10, 200, 200]).into(), &[]).unwrap();
    assert_eq!(t, 10.0);
    let (_, t) = run_threshold(Image::from_vec(6, 1, vec![0u8, 0, 0, 100, 100, 255]).into(), &[]).unwrap();
    assert_eq!(t, 100.0);
    // A constant image: t is its value, so nothing is foreground (as skimage).
    let (bin, t) = run_threshold(Image::from_vec(3, 1, vec![7u8; 3]).into(), &[]).unwrap();
    assert_eq!(t, 7.0);
    assert_eq!(bin.pixels(), &[0, 0, 0]);
    let (bin, t) = run_threshold(Image::from_vec(2, 1, vec![0.5f32; 2]).into(), &[]).unwrap();
    assert_eq!(t, 0.5);
    assert_eq!(bin.pixels(), &[0, 0]);
}

#[test]
fn otsu_on_float_and_gray16_uses_256_bins_over_the_range() {
    let img = synthetic();
    let f = Image::from_vec(
        64,
        48,
        img.pixels().iter().map(|&p| f32::from(p) / 255.0).collect(),
    );
    let (_, t) = run_threshold(f.into(), &[]).unwrap();
    // skimage.filters.threshold_otsu: 0.3515242034 (float64 data), 0.3515242040 (float32 data).
    assert!((t - 0.351_524_203_431_372_53).abs() < 1e-6, "{t}");
    let g16 = Image::from_vec(64, 48, img.pixels().iter().map(|&p| u16::from(p) * 257).collect());
    let (_, t) = run_threshold(g16.into(), &[]).unwrap();
    // skimage.filters.threshold_otsu(u16.astype(float64)) = 23037.138671875.
    assert!((t - 23_037.138_671_875).abs() < 1e-9, "{t}");
}

#[test]
fn otsu_skips_non_finite_floats() {
    let img = Image::from_vec(6, 1, vec![0.1f32, 0.1, f32::NAN, 0.9, 0.9, f32::NEG_INFINITY]);
    let (bin, t) = run_threshold(img.into(), &[]).unwrap();
    assert!(t > 0.1 && t < 0.9, "{t}");
    assert_eq!(bin.pixels(), &[0, 0, 0, 255, 255, 0]);
}

#[test]
fn bad_threshold_parameters_are_invalid_params() {
    let img: OwnedImage = Image::<u8>::new(2, 2).into();
    for bad in [
        Value::from("mean"),
        Value::Table(vec![("fraction".into(), Value::Float(0.5))]),
        Value::Table(vec![("value".into(), Value::from("x"))]),
        Value::Float(3.0),
    ] {
        let err = run_threshold(img.clone(), &[("threshold", bad)]).unwrap_err();
        assert_eq!(err.kind, ErrorKind::InvalidParam, "{err}");
        assert!(err.message.contains("threshold"), "{err}");
    }
    let err = run_threshold(img.clone(), &[("threshold", "value".into())]).unwrap_err();
    assert_eq!(err.message, "`value` needs a value: write { value = <number> }");
    let err = run_threshold(img, &[("threshold", value(f64::NAN))]).unwrap_err();
    assert_eq!(err.kind, ErrorKind::InvalidParam, "{err}");
}

#[test]
fn invert_in_each_format() {
    let out = run_invert(Image::from_vec(3, 1, vec![0u8, 100, 255]).into());
    assert_eq!(out.as_gray8().unwrap().pixels(), &[255, 155, 0]);
    let out = run_invert(Image::from_vec(2, 1, vec![0u16, 65535]).into());
    assert_eq!(out, OwnedImage::Gray16(Image::from_vec(2, 1, vec![65535, 0])));
    let out = run_invert(Image::from_vec(4, 1, vec![0.0f32, 0.25, 1.0, 2.0]).into());
    assert_eq!(out.as_grayf32().unwrap().pixels(), &[1.0, 0.75, 0.0, -1.0]);
    let out = run_invert(Image::from_vec(1, 1, vec![f32::NAN]).into());
    assert!(out.as_grayf32().unwrap().pixels()[0].is_nan());
}

fn gray8_image() -> impl Strategy<Value = Image<u8>> {
    (1usize..20, 1usize..20).prop_flat_map(|(w, h)| {
        proptest::collection::vec(any::<u8>(), w * h).prop_map(move |d| Image::from_vec(w, h, d))
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn gray8_threshold_equals_the_plain_comparison(
        img in gray8_image(),
        t in prop_oneof![-3.0f64..260.0, (0u8..=255).prop_map(f64::from)],
        invert in any::<bool>(),
    ) {
        let (out, used) = run_threshold(
            img.clone().into(),
            &[("threshold", Value::Table(vec![("value".into(), Value::Float(t))])), ("invert", Value::Bool(invert))],
        ).unwrap();
        prop_assert_eq!(used, t);
        for (&o, &p) in out.pixels().iter().zip(img.pixels()) {
            let above = f64::from(p) > t;
            prop_assert_eq!(o, if above != invert { 255 } else { 0 });
        }
    }

    #[test]
    fn invert_is_an_involution_on_integers(img in gray8_image(), scale in 0u16..=257) {
        let twice = run_invert(run_invert(img.clone().into()));
        prop_assert_eq!(&twice, &OwnedImage::Gray8(img.clone()));
        let g16 = Image::from_vec(img.width(), img.height(),
            img.pixels().iter().map(|&p| u16::from(p) * scale).collect());
        let twice = run_invert(run_invert(g16.clone().into()));
        prop_assert_eq!(twice, OwnedImage::Gray16(g16));
    }

    #[test]
    fn invert_is_an_involution_on_floats(
        levels in proptest::collection::vec(0u32..=(1 << 24), 1..50),
        noise in proptest::collection::vec(-4.0f32..4.0, 1..50),
    ) {
        // Exact for multiples of 2^-24 in [0, 1] ...
        let exact: Vec<f32> = levels.iter().map(|&k| k as f32 / (1u32 << 24) as f32).collect();
        let img = Image::from_vec(exact.len(), 1, exact.clone());
        let twice = run_invert(run_invert(img.into()));
        prop_assert_eq!(twice.as_grayf32().unwrap().pixels(), &exact[..]);
        // ... and within one rounding of 1 − x elsewhere.
        let img = Image::from_vec(noise.len(), 1, noise.clone());
        let twice = run_invert(run_invert(img.into()));
        for (&a, &x) in twice.as_grayf32().unwrap().pixels().iter().zip(&noise) {
            prop_assert!((a - x).abs() <= f32::EPSILON * 4.0, "{} -> {}", x, a);
        }
    }

    #[test]
    fn threshold_output_is_binary(img in gray8_image(), t in -10.0f64..300.0, invert in any::<bool>(),
                                  otsu in any::<bool>()) {
        let choice = if otsu { Value::from("otsu") } else { value(t) };
        let (bin, used) = run_threshold(img.clone().into(), &[("threshold", choice), ("invert", invert.into())])
            .unwrap();
        prop_assert_eq!((bin.width(), bin.height()), (img.width(), img.height()));
        for (&o, &p) in bin.pixels().iter().zip(img.pixels()) {
            prop_assert!(o == 0 || o == 255);
            prop_assert_eq!(o == 255, (f64::from(p) > used) != invert);
        }
    }

    #[test]
    fn otsu_lies_between_the_two_modes(
        low in 10u8..100, gap in 30u8..120, spread in 0u8..8,
        n_low in 20usize..200, ratio in 1usize..4, seed in any::<u64>(),
    ) {
        let high = low + gap;
        let n_high = n_low * ratio;
        let mut state = seed;
        let mut next = move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 33) as i32
        };
        let mut jitter = |m: u8| {
            let s = i32::from(spread);
            (i32::from(m) + next().rem_euclid(2 * s + 1) - s) as u8
        };
        let mut pixels: Vec<u8> = (0..n_low).map(|_| jitter(low)).collect();
        pixels.extend((0..n_high).map(|_| jitter(high)));
        let n = pixels.len();
        let img = Image::from_vec(n, 1, pixels);
        let (_, t) = run_threshold(img.clone().into(), &[]).unwrap();
        prop_assert!(f64::from(low) <= t && t < f64::from(high), "t = {} for modes {} and {}", t, low, high);
        // The same on the float version of the image.
        let f = Image::from_vec(n, 1, img.pixels().iter().map(|&p| f32::from(p) / 255.0).collect());
        let (_, tf) = run_threshold(f.into(), &[]).unwrap();
        prop_assert!(f64::from(low) / 255.0 <= tf && tf < f64::from(high) / 255.0, "tf = {}", tf);
    }
}

/// The f32 comparison of `binarize` agrees with the f64 one on every kind
/// of threshold, infinities and values beyond f32's range included.
#[test]
fn fixed_thresholds_compare_as_in_f64() {
    let values = [
        f32::NEG_INFINITY,
        f32::MIN,
        -1.0,
        0.0,
        0.1,
        1.0,
        f32::MAX,
        f32::INFINITY,
        f32::NAN,
    ];
    let img = Image::from_vec(values.len(), 1, values.to_vec());
    for t in [
        f64::NEG_INFINITY,
        -1e39,
        -1.0,
        0.1,
        0.100000001,
        1e39,
        f64::from(f32::MAX),
        f64::INFINITY,
    ] {
        let out = testing::run(
            &Threshold,
            &[("image", TestInput::Image(img.clone().into()))],
            &[("threshold", Value::Table(vec![("value".into(), Value::Float(t))]))],
        );
        let Ok(out) = out else {
            // Non-finite fixed thresholds are refused by the declaration.
            assert!(!t.is_finite(), "t = {t}");
            continue;
        };
        let got = out.image("image").as_gray8().unwrap().pixels().to_vec();
        let want: Vec<u8> = values
            .iter()
            .map(|&v| if f64::from(v) > t { 255 } else { 0 })
            .collect();
        assert_eq!(got, want, "t = {t}");
    }
}
