//! Tests of `combine` through the in-process harness, against a plain
//! reference written from the definition.

use crate::combine::{Combine, Normalize, PORTS};
use mmpipe_plugin_api::testing::{self, TestInput};
use mmpipe_plugin_api::{schema_of, ErrorKind, Image, OpError, OwnedImage, ParamEnum, ParamType, Value};
use proptest::prelude::*;

fn run(inputs: &[(&str, OwnedImage)], params: &[(&str, Value)]) -> Result<OwnedImage, OpError> {
    let inputs: Vec<(&str, TestInput)> = inputs
        .iter()
        .map(|(p, i)| (*p, TestInput::Image(i.clone())))
        .collect();
    Ok(testing::run(&Combine, &inputs, params)?.image("image").clone())
}

fn f32s(img: &OwnedImage) -> Vec<f32> {
    img.as_grayf32().expect("grayf32 output").pixels().to_vec()
}

fn values(img: &OwnedImage) -> Vec<f64> {
    match img {
        OwnedImage::Gray8(i) => i.pixels().iter().map(|&v| f64::from(v)).collect(),
        OwnedImage::Gray16(i) => i.pixels().iter().map(|&v| f64::from(v)).collect(),
        OwnedImage::GrayF32(i) => i.pixels().iter().map(|&v| f64::from(v)).collect(),
    }
}

/// The definition, image by image: normalise, weight, add.
fn reference(inputs: &[Vec<f64>], weights: &[f64], normalize: &str, bias: f64) -> Vec<f64> {
    let mut out = vec![bias; inputs[0].len()];
    for (img, &w) in inputs.iter().zip(weights) {
        let finite: Vec<f64> = img.iter().copied().filter(|v| v.is_finite()).collect();
        let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        for (o, &v) in out.iter_mut().zip(img) {
            let n = match normalize {
                "max" if !finite.is_empty() && lo.abs().max(hi.abs()) > 0.0 => v / lo.abs().max(hi.abs()),
                "range" if finite.is_empty() => v,
                "range" if hi > lo => (v - lo) / (hi - lo),
                "range" => 0.0 * v,
                _ => v,
            };
            *o += w * n;
        }
    }
    out
}

#[test]
fn the_schema_is_documented_and_sized_by_a() {
    let s = schema_of(&Combine);
    assert!(!s.summary.is_empty() && !s.description.is_empty());
    assert!(s.inputs.iter().chain(&s.outputs).all(|p| !p.doc.is_empty()));
    assert!(s.params.iter().all(|p| !p.doc.is_empty()));
    let names: Vec<&str> = s.inputs.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, PORTS);
    assert!(!s.inputs[0].optional && s.inputs[1..].iter().all(|p| p.optional));
    assert_eq!(s.outputs[0].same_size_as.as_deref(), Some("a"));
    assert_eq!(s.outputs[0].format_param.as_deref(), Some("output"));
    assert_eq!(
        s.find_param("normalize").unwrap().default,
        Some(Value::from("none"))
    );
    assert_eq!(
        s.find_param("output").unwrap().default,
        Some(Value::from("grayf32"))
    );
}

#[test]
fn a_weighted_sum_like_add_weighted() {
    // cv2.addWeighted(a, 0.5, b, 2, 3) on the same pixels.
    let a = Image::from_vec(3, 1, vec![0u8, 100, 255]);
    let b = Image::from_vec(3, 1, vec![1.5f32, -2.0, 0.25]);
    let out = run(
        &[("a", a.into()), ("b", b.into())],
        &[
            ("weight_a", Value::Float(0.5)),
            ("weight_b", Value::Float(2.0)),
            ("bias", Value::Float(3.0)),
        ],
    )
    .unwrap();
    assert_eq!(f32s(&out), vec![6.0, 49.0, 131.0]);
}

#[test]
fn normalisation_by_max_and_by_range() {
    let a = Image::from_vec(4, 1, vec![10u8, 20, 30, 50]);
    let max = run(&[("a", a.clone().into())], &[("normalize", "max".into())]).unwrap();
    assert_eq!(f32s(&max), vec![0.2, 0.4, 0.6, 1.0]);
    let range = run(&[("a", a.into())], &[("normalize", "range".into())]).unwrap();
    assert_eq!(f32s(&range), vec![0.0, 0.25, 0.5, 1.0]);
    // Each input by its own extremes; `max` keeps the sign (largest |x|).
    let b = Image::from_vec(2, 1, vec![-4.0f32, 2.0]);
    let out = run(&[("a", b.into())], &[("normalize", "max".into())]).unwrap();
    assert_eq!(f32s(&out), vec![-1.0, 0.5]);
    // Degenerate images: all zero (max) and constant (range).
    let zero = Image::from_vec(2, 1, vec![0u8, 0]);
    let out = run(&[("a", zero.into())], &[("normalize", "max".into())]).unwrap();
    assert_eq!(f32s(&out), vec![0.0, 0.0]);
    let flat = Image::from_vec(2, 1, vec![7u16, 7]);
    let out = run(
        &[("a", flat.into())],
        &[("normalize", "range".into()), ("bias", Value::Float(0.5))],
    )
    .unwrap();
    assert_eq!(f32s(&out), vec![0.5, 0.5]);
}

#[test]
fn non_finite_pixels_do_not_set_the_extremes() {
    let a = Image::from_vec(4, 1, vec![f32::NAN, 1.0, 3.0, f32::INFINITY]);
    let out = f32s(&run(&[("a", a.into())], &[("normalize", "range".into())]).unwrap());
    assert!(out[0].is_nan());
    assert_eq!(&out[1..], &[0.0, 1.0, f32::INFINITY]);
}

#[test]
fn integer_outputs_round_and_saturate() {
    let a = Image::from_vec(5, 1, vec![-3.0f32, 0.5, 2.49, 300.0, f32::NAN]);
    let out = run(&[("a", a.clone().into())], &[("output", "gray8".into())]).unwrap();
    assert_eq!(out.as_gray8().unwrap().pixels(), &[0, 1, 2, 255, 0]);
    let out = run(
        &[("a", a.into())],
        &[("output", "gray16".into()), ("weight_a", Value::Float(1000.0))],
    )
    .unwrap();
    assert_eq!(values(&out), vec![0.0, 500.0, 2490.0, 65535.0, 0.0]);
}

#[test]
fn sizes_must_match_and_the_error_names_the_ports() {
    let a = Image::from_vec(3, 2, vec![0u8; 6]);
    let c = Image::from_vec(2, 3, vec![0u8; 6]);
    let err = run(&[("a", a.into()), ("c", c.into())], &[]).unwrap_err();
    assert_eq!(err.kind, ErrorKind::InvalidInput);
    assert!(
        err.message.contains("`c` is 2x3") && err.message.contains("`a` is 3x2"),
        "{}",
        err.message
    );
}

#[test]
fn unconnected_ports_and_their_weights_are_left_out() {
    let a = Image::from_vec(2, 1, vec![1u8, 2]);
    let d = Image::from_vec(2, 1, vec![10u8, 20]);
    let out = run(
        &[("a", a.into()), ("d", d.into())],
        &[
            ("weight_b", Value::Float(100.0)),
            ("weight_d", Value::Float(-1.0)),
        ],
    )
    .unwrap();
    assert_eq!(f32s(&out), vec![-9.0, -18.0]);
}

#[test]
fn normalize_names_are_checked() {
    assert_eq!(Normalize::from_name("minmax"), None);
    assert_eq!(Normalize::from_name("range"), Some(Normalize::Range));
    assert_eq!(Normalize::Range.affine(Some((2.0, 4.0))), (0.5, -1.0));
    let a: OwnedImage = Image::<u8>::new(1, 1).into();
    let e = run(&[("a", a.clone())], &[("normalize", "minmax".into())]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidParam);
    assert_eq!(e.message, "parameter `normalize` cannot be \"minmax\"");
    let e = run(&[("a", a)], &[("output", "gray32".into())]).unwrap_err();
    assert_eq!(e.message, "parameter `output` cannot be \"gray32\"");
}

#[test]
fn the_parameters_are_declared_as_before() {
    let s = schema_of(&Combine);
    let names: Vec<&str> = s.params.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "weight_a",
            "weight_b",
            "weight_c",
            "weight_d",
            "normalize",
            "bias",
            "output"
        ]
    );
    for port in PORTS {
        let w = s.find_param(&format!("weight_{port}")).unwrap();
        assert_eq!(w.doc, format!("Weight of input `{port}` (after normalisation)"));
        assert_eq!(w.default, Some(Value::Float(1.0)));
        assert_eq!(
            w.ty.describe_constraint(&w.name).unwrap(),
            format!("{} finite", w.name)
        );
    }
    assert_eq!(
        s.find_param("normalize").unwrap().ty,
        ParamType::Enum(vec!["none".into(), "max".into(), "range".into()])
    );
    assert_eq!(
        s.find_param("output").unwrap().ty,
        ParamType::Enum(vec!["grayf32".into(), "gray8".into(), "gray16".into()])
    );
    assert_eq!(s.find_param("bias").unwrap().default, Some(Value::Float(0.0)));
}

fn any_image(w: usize, h: usize) -> impl Strategy<Value = OwnedImage> {
    let n = w * h;
    prop_oneof![
        prop::collection::vec(any::<u8>(), n).prop_map(move |v| Image::from_vec(w, h, v).into()),
        prop::collection::vec(any::<u16>(), n).prop_map(move |v| Image::from_vec(w, h, v).into()),
        prop::collection::vec(-1e4f32..1e4, n).prop_map(move |v| Image::from_vec(w, h, v).into()),
    ]
}

fn case() -> impl Strategy<Value = (Vec<OwnedImage>, Vec<f64>, &'static str, f64)> {
    (1usize..9, 1usize..7, 1usize..=4).prop_flat_map(|(w, h, k)| {
        (
            prop::collection::vec(any_image(w, h), k),
            prop::collection::vec(-4.0f64..4.0, k),
            prop_oneof![Just("none"), Just("max"), Just("range")],
            -2.0f64..2.0,
        )
    })
}

proptest! {
    /// The operator agrees with the definition on every format mix, within
    /// the f32 rounding of the output.
    #[test]
    fn combine_matches_the_reference((images, weights, normalize, bias) in case()) {
        let mut inputs = Vec::new();
        let mut params = vec![("normalize", Value::from(normalize)), ("bias", Value::Float(bias))];
        let names = ["weight_a", "weight_b", "weight_c", "weight_d"];
        for (i, img) in images.iter().enumerate() {
            inputs.push((PORTS[i], img.clone()));
            params.push((names[i], Value::Float(weights[i])));
        }
        let got = f32s(&run(&inputs, &params).unwrap());
        let plain: Vec<Vec<f64>> = images.iter().map(values).collect();
        let want = reference(&plain, &weights, normalize, bias);
        // The output is the f64 sum rounded to f32; the operator folds the
        // normalisation into one affine map per input, which moves the f64
        // result by far less than 1e-9 on these values.
        for (g, w) in got.iter().zip(&want) {
            let tol = f64::from(f32::EPSILON) * w.abs() + 1e-9;
            prop_assert!((f64::from(*g) - w).abs() <= tol, "{} vs {}", g, w);
        }
    }
}
