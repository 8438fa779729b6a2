//! # mmpipe-filters
//!
//! The linear-filter plugin: `gaussian`, the smoothing step that opens both
//! of the paper's flows (Table 3 step 1, Table 4 step 1) before the
//! morphological gradient and Laplacian, and `variance`, the local variance
//! of the improved land map (Table 3 step 2b).
//!
//! Semantics follow SPEC.md so that results can be checked against
//! scipy.ndimage and OpenCV: a sampled Gaussian normalized to sum 1, radius
//! `floor(truncate·σ + 0.5)`, applied separably with `reflect101` borders by
//! default. This file is the operator glue; the kernels live in [`kernels`]
//! and [`variance`], and both are measured against OpenCV
//! (`framework/bench/run-peers.sh`), which is why their inner loops are
//! compiled for AVX2 as well ([`isa`], the crate's `unsafe`, with the
//! row-band splitting in [`bands`] and the float-to-integer conversion of
//! every output pixel in [`kernels`]).
#![deny(unsafe_code)]

#[allow(unsafe_code)]
pub mod bands;
#[allow(unsafe_code)]
pub mod isa;
pub mod kernels;
pub mod variance;

#[cfg(test)]
mod fixtures;

use kernels::{Border, Sample};
use mmpipe_plugin_api::{
    AnyImage, ImageView, OpError, OpSchema, Operator, ParamSpec, PixelFormat, PortSpec, RunContext,
};
use variance::VarSample;

/// Largest `sigma` accepted (pixels).
pub const MAX_SIGMA: f64 = 1000.0;
/// Largest `truncate` accepted (in units of sigma).
pub const MAX_TRUNCATE: f64 = 100.0;
/// Largest `variance` window side accepted (pixels).
pub const MAX_VARIANCE_SIZE: i64 = 65535;

/// `gaussian`: separable Gaussian smoothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Gaussian;

impl Operator for Gaussian {
    fn schema(&self) -> OpSchema {
        OpSchema::new("gaussian", "Gaussian smoothing (separable, sampled kernel)")
            .description(
                "Correlates the image with the sampled Gaussian g(x) = exp(-x^2 / (2 sigma^2)), \
                 x = -r..r, normalized to sum 1, with radius r = floor(truncate * sigma + 0.5); \
                 along columns and along rows, each pass extending its line by `border`. \
                 Weights are computed in f64 and the sums in f32, so grayf32 output agrees with \
                 scipy.ndimage.gaussian_filter (mode 'mirror' for reflect101, same truncate) \
                 within 5e-4 and integer output, rounded to nearest and saturated, within 1. \
                 One pass over the input and one over the output (no intermediate image); \
                 results do not depend on the thread count. \
                 Kernels wider than the image are fine: mirroring repeats as often as needed.",
            )
            .input(
                PortSpec::image("image", &PixelFormat::ALL).doc("Image to smooth (gray8, gray16 or grayf32)"),
            )
            .output(
                PortSpec::image("image", &PixelFormat::ALL)
                    .same_format_as("image")
                    .same_size_as("image")
                    .format_param("output")
                    .doc("Smoothed image, same size; its format is set by `output`"),
            )
            .param(
                ParamSpec::positive_float("sigma", 0.0, Some(MAX_SIGMA))
                    .default(1.0)
                    .unit("px")
                    .doc("Standard deviation of the Gaussian"),
            )
            .param(
                ParamSpec::positive_float("truncate", 0.0, Some(MAX_TRUNCATE))
                    .default(3.0)
                    .unit("sigma")
                    .doc("Kernel radius in standard deviations: r = floor(truncate * sigma + 0.5), as scipy"),
            )
            .param(
                ParamSpec::enumeration("border", &["reflect101", "reflect", "replicate", "constant"])
                    .default("reflect101")
                    .doc(
                        "Values outside the image: reflect101 = dcb|abcd|cba (OpenCV BORDER_REFLECT_101, \
                         scipy 'mirror'), reflect = dcba|abcd|dcba (scipy 'reflect'), replicate = \
                         aaa|abcd|ddd (scipy 'nearest'), constant = `cval`",
                    ),
            )
            .param(
                ParamSpec::float("cval", None, None)
                    .default(0.0)
                    .unit("grey level")
                    .doc("Value outside the image when border = \"constant\" (ignored otherwise)"),
            )
            .param(
                ParamSpec::enumeration("output", &["same", "gray8", "gray16", "grayf32"])
                    .default("same")
                    .doc(
                        "Output format: same = the input's; gray8 and gray16 round to nearest and \
                         saturate; grayf32 keeps the fraction (what gradient and laplacian want)",
                    ),
            )
    }

    fn run(&self, ctx: &RunContext<'_>) -> Result<(), OpError> {
        let sigma = ctx.f64("sigma")?;
        if !(sigma > 0.0 && sigma <= MAX_SIGMA) {
            return Err(OpError::invalid_param(format!(
                "parameter `sigma` must satisfy 0 < sigma <= {MAX_SIGMA}, got {sigma}"
            )));
        }
        let truncate = ctx.f64("truncate")?;
        if !(truncate > 0.0 && truncate <= MAX_TRUNCATE) {
            return Err(OpError::invalid_param(format!(
                "parameter `truncate` must satisfy 0 < truncate <= {MAX_TRUNCATE}, got {truncate}"
            )));
        }
        let border = match ctx.str("border")? {
            "reflect101" => Border::Reflect101,
            "reflect" => Border::Reflect,
            "replicate" => Border::Replicate,
            "constant" => {
                let cval = ctx.f64("cval")?;
                if !cval.is_finite() {
                    return Err(OpError::invalid_param(format!(
                        "parameter `cval` must be finite, got {cval}"
                    )));
                }
                Border::Constant(cval as f32)
            }
            other => {
                return Err(OpError::invalid_param(format!(
                    "parameter `border` must be one of \"reflect101\", \"reflect\", \"replicate\", \
                     \"constant\", got \"{other}\""
                )))
            }
        };
        let weights = kernels::gaussian_weights(sigma, truncate);
        let input = ctx.image("image")?;
        let output = match ctx.str("output")? {
            "same" => input.format(),
            name => PixelFormat::from_name(name).ok_or_else(|| {
                OpError::invalid_param(format!(
                    "parameter `output` must be one of \"same\", \"gray8\", \"gray16\", \"grayf32\", got \"{name}\""
                ))
            })?,
        };
        match input {
            AnyImage::Gray8(src) => smooth(ctx, src, &weights, border, output),
            AnyImage::Gray16(src) => smooth(ctx, src, &weights, border, output),
            AnyImage::GrayF32(src) => smooth(ctx, src, &weights, border, output),
        }
    }
}

/// Dispatches on the output format.
fn smooth<S: Sample>(
    ctx: &RunContext<'_>,
    src: ImageView<'_, S>,
    weights: &[f32],
    border: Border,
    output: PixelFormat,
) -> Result<(), OpError> {
    match output {
        PixelFormat::Gray8 => smooth_into::<S, u8>(ctx, src, weights, border),
        PixelFormat::Gray16 => smooth_into::<S, u16>(ctx, src, weights, border),
        PixelFormat::GrayF32 => smooth_into::<S, f32>(ctx, src, weights, border),
    }
}

fn smooth_into<S: Sample, T: Sample>(
    ctx: &RunContext<'_>,
    src: ImageView<'_, S>,
    weights: &[f32],
    border: Border,
) -> Result<(), OpError> {
    let mut out = ctx.alloc_for_overwrite::<T>("image", src.width(), src.height())?;
    kernels::separable(ctx, src, weights, border, &mut out)
}

/// `variance`: local variance over an `n × n` window, clipped at the border.
#[derive(Debug, Clone, Copy, Default)]
pub struct Variance;

impl Operator for Variance {
    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "variance",
            "Local variance over a size x size window (Table 3 step 2b)",
        )
        .description(
            "Population variance E[x^2] - E[x]^2 of the pixels of the size x size window centred \
                 on each pixel. The window is clipped at the image border: only pixels inside the \
                 image count (the rule erode and dilate use), so a corner pixel of a 3x3 window is \
                 the variance of 4 pixels. Running sums make the cost independent of size. gray8 \
                 with size <= 257 is exact (integer sums, one rounding to f32); other inputs use f64 \
                 sums of deviations from a local reference value, so data far from zero does not \
                 cancel; tiny negative results are clamped to 0. A window holding NaN or infinity \
                 gives NaN. Results do not depend on the thread count.",
        )
        .input(
            PortSpec::image("image", &PixelFormat::ALL)
                .doc("Image whose local spread is measured (gray8, gray16 or grayf32)"),
        )
        .output(
            PortSpec::image("image", &[PixelFormat::GrayF32])
                .same_size_as("image")
                .doc("Local variance, same size, grayf32, in squared grey levels"),
        )
        .param(
            ParamSpec::int("size", Some(1), Some(MAX_VARIANCE_SIZE))
                .default(3)
                .unit("px")
                .doc("Window side n (odd): the window is n x n, centred on the pixel"),
        )
    }

    fn run(&self, ctx: &RunContext<'_>) -> Result<(), OpError> {
        let size = ctx.i64("size")?;
        if !(1..=MAX_VARIANCE_SIZE).contains(&size) || size % 2 == 0 {
            return Err(OpError::invalid_param(format!(
                "parameter `size` must be an odd integer with 1 <= size <= {MAX_VARIANCE_SIZE} (the window \
                 is centred on the pixel), got {size}"
            )));
        }
        match ctx.image("image")? {
            AnyImage::Gray8(src) => local_variance(ctx, src, size as usize),
            AnyImage::Gray16(src) => local_variance(ctx, src, size as usize),
            AnyImage::GrayF32(src) => local_variance(ctx, src, size as usize),
        }
    }
}

fn local_variance<S: VarSample>(
    ctx: &RunContext<'_>,
    src: ImageView<'_, S>,
    size: usize,
) -> Result<(), OpError> {
    let mut out = ctx.alloc_for_overwrite::<f32>("image", src.width(), src.height())?;
    variance::local_variance(ctx, src, size, &mut out)
}

mmpipe_plugin_api::export_plugin! {
    name: "filters",
    version: env!("CARGO_PKG_VERSION"),
    operators: [Gaussian, Variance],
    unmangled_entry_unless: "linked",
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmpipe_plugin_api::testing::{self, TestInput};
    use mmpipe_plugin_api::{ErrorKind, Image, OwnedImage, Value};

    fn run(input: OwnedImage, params: &[(&str, Value)]) -> Result<OwnedImage, OpError> {
        let out = testing::run(&Gaussian, &[("image", TestInput::Image(input))], params)?;
        Ok(out.image("image").clone())
    }

    #[test]
    fn schema_is_documented() {
        let s = Gaussian.schema();
        assert!(!s.description.is_empty());
        assert!(s.inputs.iter().chain(&s.outputs).all(|p| !p.doc.is_empty()));
        assert!(s.params.iter().all(|p| !p.doc.is_empty()));
        assert_eq!(
            s.find_param("border").unwrap().default,
            Some(Value::from("reflect101"))
        );
        assert_eq!(s.outputs[0].same_format_as.as_deref(), Some("image"));
        assert_eq!(s.outputs[0].format_param.as_deref(), Some("output"));
    }

    #[test]
    fn same_format_by_default() {
        let img = Image::from_fn(9, 7, |x, y| ((x * 31 + y * 17) % 256) as u8);
        assert!(matches!(run(img.into(), &[]).unwrap(), OwnedImage::Gray8(_)));
        let img = Image::from_fn(9, 7, |x, y| (x * 3000 + y) as u16);
        assert!(matches!(run(img.into(), &[]).unwrap(), OwnedImage::Gray16(_)));
        let img = Image::from_fn(9, 7, |x, _| x as f32);
        assert!(matches!(run(img.into(), &[]).unwrap(), OwnedImage::GrayF32(_)));
    }

    #[test]
    fn impulse_response_is_the_kernel() {
        let img = Image::from_fn(15, 15, |x, y| if (x, y) == (7, 7) { 1.0f32 } else { 0.0 });
        let out = run(img.into(), &[("sigma", 1.5.into())]).unwrap();
        let out = out.as_grayf32().unwrap();
        let w = kernels::gaussian_weights(1.5, 3.0);
        let r = w.len() / 2;
        for dy in 0..w.len() {
            for dx in 0..w.len() {
                let v = out.get(7 + dx - r, 7 + dy - r);
                assert!((v - w[dx] * w[dy]).abs() < 1e-7);
            }
        }
        let total: f32 = out.pixels().iter().sum();
        assert!((total - 1.0).abs() < 1e-5);
    }

    #[test]
    fn output_conversion() {
        let img = Image::from_vec(3, 1, vec![0u8, 255, 0]);
        let out = run(img.clone().into(), &[("output", "grayf32".into())]).unwrap();
        let f = out.as_grayf32().unwrap().pixels().to_vec();
        let out = run(img.clone().into(), &[("output", "gray16".into())]).unwrap();
        let OwnedImage::Gray16(g16) = out else {
            panic!("not gray16")
        };
        let out = run(img.into(), &[]).unwrap();
        let g8 = out.as_gray8().unwrap().pixels().to_vec();
        for i in 0..3 {
            assert_eq!(g8[i], f[i].round() as u8);
            assert_eq!(g16.pixels()[i], f[i].round() as u16);
        }
    }

    #[test]
    fn huge_kernel_on_tiny_images() {
        for border in ["reflect101", "reflect", "replicate", "constant"] {
            let img = Image::from_vec(1, 1, vec![200u8]);
            let params = [
                ("sigma", Value::from(10.0)),
                ("border", border.into()),
                ("cval", 200.0.into()),
            ];
            let out = run(img.into(), &params).unwrap();
            assert_eq!(out.as_gray8().unwrap().pixels(), &[200], "{border}");
            let img = Image::from_vec(2, 3, vec![10.0f32, 20.0, 30.0, 40.0, 50.0, 60.0]);
            let out = run(img.into(), &[("sigma", 1000.0.into()), ("border", border.into())]).unwrap();
            assert!(out.as_grayf32().unwrap().pixels().iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn constant_border_uses_cval() {
        let img = Image::from_vec(1, 1, vec![0.0f32]);
        let params = [("border", Value::from("constant")), ("cval", 10.0.into())];
        let out = run(img.into(), &params).unwrap();
        let w = kernels::gaussian_weights(1.0, 3.0);
        let centre = w[3];
        // Only the centre tap of each pass sees the image: 10 * (1 - w0^2).
        let expect = 10.0 * (1.0 - centre * centre);
        assert!((out.as_grayf32().unwrap().pixels()[0] - expect).abs() < 1e-5);
    }

    fn run_variance(input: OwnedImage, size: i64) -> Result<Image<f32>, OpError> {
        let out = testing::run(
            &Variance,
            &[("image", TestInput::Image(input))],
            &[("size", Value::Int(size))],
        )?;
        Ok(out.image("image").as_grayf32().expect("grayf32 output").clone())
    }

    #[test]
    fn variance_schema_is_documented() {
        let s = Variance.schema();
        assert!(!s.description.is_empty());
        assert!(s.inputs.iter().chain(&s.outputs).all(|p| !p.doc.is_empty()));
        assert!(s.params.iter().all(|p| !p.doc.is_empty()));
        assert_eq!(s.find_param("size").unwrap().default, Some(Value::Int(3)));
    }

    #[test]
    fn variance_of_every_format() {
        // A checkerboard of 0 and 2: interior 3x3 windows hold five of one
        // value and four of the other, variance 1 - 1/81.
        let check = |out: Image<f32>| {
            assert_eq!((out.width(), out.height()), (6, 5));
            assert!((out.get(2, 2) - (1.0 - 1.0 / 81.0)).abs() < 1e-6);
            // Corner: {0, 2, 2, 0} -> variance 1.
            assert!((out.get(0, 0) - 1.0).abs() < 1e-6);
        };
        let f = |x: usize, y: usize| if (x + y) % 2 == 0 { 0u8 } else { 2 };
        check(run_variance(Image::from_fn(6, 5, f).into(), 3).unwrap());
        check(run_variance(Image::from_fn(6, 5, |x, y| u16::from(f(x, y))).into(), 3).unwrap());
        check(run_variance(Image::from_fn(6, 5, |x, y| f32::from(f(x, y))).into(), 3).unwrap());
    }

    #[test]
    fn variance_refuses_even_and_out_of_range_sizes() {
        for size in [0, 2, 4, -3, MAX_VARIANCE_SIZE + 2] {
            let err = run_variance(Image::<u8>::new(4, 4).into(), size).unwrap_err();
            assert_eq!(err.kind, ErrorKind::InvalidParam, "size {size}");
            assert!(err.message.contains("odd"), "{}", err.message);
        }
    }

    #[test]
    fn bad_parameters_are_refused() {
        let img = || OwnedImage::from(Image::<u8>::new(4, 4));
        for (name, v) in [
            ("sigma", 0.0),
            ("sigma", -1.0),
            ("sigma", f64::NAN),
            ("truncate", 0.0),
            ("sigma", 1e9),
        ] {
            let err = run(img(), &[(name, v.into())]).unwrap_err();
            assert_eq!(err.kind, ErrorKind::InvalidParam, "{name}={v}");
            assert!(err.message.contains(name));
        }
        let err = run(img(), &[("border", "wrap".into())]).unwrap_err();
        assert_eq!(err.kind, ErrorKind::InvalidParam);
    }
}
