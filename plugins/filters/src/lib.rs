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
//! (`f32` arithmetic), [`fixed`] (8-bit to 8-bit in 16-bit fixed point) and
//! [`variance`], and all are measured against OpenCV
//! (`dev/bench/run-peers.sh`), which is why their inner loops are
//! compiled for AVX2 as well ([`isa`], the float-to-integer conversion in
//! [`kernels`] and the intrinsics of [`fixed`], the
//! crate's `unsafe`). Rows
//! are cut into bands by the SDK's safe
//! [`for_each_band`](mmpipe_plugin_api::parallel::for_each_band).
#![deny(unsafe_code)]

#[allow(unsafe_code)]
pub mod fixed;
#[allow(unsafe_code)]
pub mod isa;
pub mod kernels;
pub mod variance;

#[cfg(test)]
mod fixtures;

use kernels::{Border, Sample};
use mmpipe_plugin_api::{
    param_enum, params, AnyImage, ImageView, OpError, OpSchema, Operator, PixelFormat, PortSpec, RunContext,
};
use variance::VarSample;

/// Largest `sigma` accepted (pixels).
pub const MAX_SIGMA: f64 = 1000.0;
/// Largest `truncate` accepted (in units of sigma).
pub const MAX_TRUNCATE: f64 = 100.0;
/// Largest `variance` window side accepted (pixels).
pub const MAX_VARIANCE_SIZE: i64 = 65535;

param_enum! {
    /// How `gaussian` extends the image beyond its border (the kernels'
    /// [`Border`], whose constant comes from `cval`).
    pub enum BorderMode {
        /// `dcb|abcd|cba`.
        Reflect101 = "reflect101",
        /// `dcba|abcd|dcba`.
        Reflect = "reflect",
        /// `aaa|abcd|ddd`.
        Replicate = "replicate",
        /// `cval` outside the image.
        Constant = "constant",
    }
}

impl BorderMode {
    /// The kernels' border, with `cval` for [`BorderMode::Constant`].
    pub fn with_cval(self, cval: f64) -> Border {
        match self {
            BorderMode::Reflect101 => Border::Reflect101,
            BorderMode::Reflect => Border::Reflect,
            BorderMode::Replicate => Border::Replicate,
            BorderMode::Constant => Border::Constant(cval as f32),
        }
    }
}

param_enum! {
    /// The format of `gaussian`'s output.
    pub enum OutputFormat {
        /// The input's format.
        Same = "same",
        /// 8-bit, rounded to nearest and saturated.
        Gray8 = "gray8",
        /// 16-bit, rounded to nearest and saturated.
        Gray16 = "gray16",
        /// 32-bit float.
        GrayF32 = "grayf32",
    }
}

impl OutputFormat {
    /// The pixel format of the output for an input of format `input`.
    pub fn resolve(self, input: PixelFormat) -> PixelFormat {
        match self {
            OutputFormat::Same => input,
            OutputFormat::Gray8 => PixelFormat::Gray8,
            OutputFormat::Gray16 => PixelFormat::Gray16,
            OutputFormat::GrayF32 => PixelFormat::GrayF32,
        }
    }
}

params! {
    /// The parameters of `gaussian`.
    #[derive(Debug, Clone)]
    pub struct GaussianParams {
        /// Standard deviation of the Gaussian
        #[param(above(0.0), at_most(MAX_SIGMA), unit("px"))]
        pub sigma: f64 = 1.0,
        /// Kernel radius in standard deviations: r = floor(truncate * sigma + 0.5), as scipy
        #[param(above(0.0), at_most(MAX_TRUNCATE), unit("sigma"))]
        pub truncate: f64 = 3.0,
        /// Values outside the image: reflect101 = dcb|abcd|cba (OpenCV BORDER_REFLECT_101,
        /// scipy 'mirror'), reflect = dcba|abcd|dcba (scipy 'reflect'), replicate =
        /// aaa|abcd|ddd (scipy 'nearest'), constant = `cval`
        pub border: BorderMode = BorderMode::Reflect101,
        /// Value outside the image when border = "constant" (ignored otherwise)
        #[param(unit("grey level"))]
        pub cval: f64 = 0.0,
        /// Output format: same = the input's; gray8 and gray16 round to nearest and
        /// saturate; grayf32 keeps the fraction (what gradient and laplacian want)
        pub output: OutputFormat = OutputFormat::Same,
    }
}

params! {
    /// The parameters of `variance`.
    #[derive(Debug, Clone)]
    pub struct VarianceParams {
        /// Window side n (odd): the window is n x n, centred on the pixel
        #[param(odd, range(1, MAX_VARIANCE_SIZE), unit("px"))]
        pub size: u16 = 3,
    }
}

/// `gaussian`: separable Gaussian smoothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Gaussian;

impl Operator for Gaussian {
    type Params = GaussianParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new("gaussian", "Gaussian smoothing (separable, sampled kernel)")
            .description(
                "Correlates the image with the sampled Gaussian g(x) = exp(-x^2 / (2 sigma^2)), \
                 x = -r..r, normalized to sum 1, with radius r = floor(truncate * sigma + 0.5); \
                 along columns and along rows, each pass extending its line by `border`. \
                 Weights are computed in f64 and the sums in f32, so grayf32 output agrees with \
                 scipy.ndimage.gaussian_filter (mode 'mirror' for reflect101, same truncate) \
                 within 5e-4 and integer output, rounded to nearest and saturated, within 1. \
                 gray8 to gray8 (with a border other than constant) runs in 16-bit fixed point \
                 instead, for every kernel whose worst-case error it can prove below one grey \
                 level before rounding (radius up to 48: sigma 16 at truncate 3), so it too is within 1. \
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
    }

    fn run(&self, ctx: &RunContext<'_>, params: &GaussianParams) -> Result<(), OpError> {
        let border = params.border.with_cval(params.cval);
        let weights = kernels::gaussian_weights(params.sigma, params.truncate);
        let input = ctx.image("image")?;
        let output = params.output.resolve(input.format());
        match input {
            AnyImage::Gray8(src) if output == PixelFormat::Gray8 && fixed::supports(border) => {
                match fixed::FixedKernel::new(&weights) {
                    Some(kernel) => {
                        let mut out = ctx.alloc_for_overwrite::<u8>("image", src.width(), src.height())?;
                        fixed::separable(ctx, src, &kernel, border, &mut out)
                    }
                    None => smooth(ctx, src, &weights, border, output),
                }
            }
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
    type Params = VarianceParams;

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
    }

    fn run(&self, ctx: &RunContext<'_>, params: &VarianceParams) -> Result<(), OpError> {
        let size = usize::from(params.size);
        match ctx.image("image")? {
            AnyImage::Gray8(src) => local_variance(ctx, src, size),
            AnyImage::Gray16(src) => local_variance(ctx, src, size),
            AnyImage::GrayF32(src) => local_variance(ctx, src, size),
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
    use mmpipe_plugin_api::{schema_of, ErrorKind, Image, OwnedImage, Value};

    fn run(input: OwnedImage, params: &[(&str, Value)]) -> Result<OwnedImage, OpError> {
        let out = testing::run(&Gaussian, &[("image", TestInput::Image(input))], params)?;
        Ok(out.image("image").clone())
    }

    #[test]
    fn schema_is_documented() {
        let s = schema_of(&Gaussian);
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
        let s = schema_of(&Variance);
        assert!(!s.description.is_empty());
        assert!(s.inputs.iter().chain(&s.outputs).all(|p| !p.doc.is_empty()));
        assert!(s.params.iter().all(|p| !p.doc.is_empty()));
        let size = s.find_param("size").unwrap();
        assert_eq!(size.default, Some(Value::Int(3)));
        assert_eq!(
            size.ty.describe_constraint("size").as_deref(),
            Some("1 <= size <= 65535, size odd")
        );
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
        for size in [0, 2, 4, -3, MAX_VARIANCE_SIZE + 1, MAX_VARIANCE_SIZE + 2] {
            let err = run_variance(Image::<u8>::new(4, 4).into(), size).unwrap_err();
            assert_eq!(err.kind, ErrorKind::InvalidParam, "size {size}");
            assert_eq!(err.message, format!("parameter `size` = {size} is out of range"));
        }
        let out = run_variance(Image::<u8>::new(4, 4).into(), MAX_VARIANCE_SIZE).unwrap();
        assert!(out.pixels().iter().all(|&v| v == 0.0));
    }

    #[test]
    fn bad_parameters_are_refused() {
        let img = || OwnedImage::from(Image::<u8>::new(4, 4));
        let refused = |params: &[(&str, Value)]| {
            let err = run(img(), params).unwrap_err();
            assert_eq!(err.kind, ErrorKind::InvalidParam, "{params:?}");
            err.message
        };
        for (name, v, text) in [
            ("sigma", 0.0, "0.0"),
            ("sigma", -1.0, "-1.0"),
            ("sigma", 1e9, "1000000000.0"),
            ("truncate", 0.0, "0.0"),
            ("truncate", 100.5, "100.5"),
        ] {
            assert_eq!(
                refused(&[(name, v.into())]),
                format!("parameter `{name}` = {text} is out of range")
            );
        }
        for (name, v) in [("sigma", f64::NAN), ("cval", f64::INFINITY)] {
            let message = refused(&[(name, v.into())]);
            assert!(
                message.starts_with(&format!("parameter `{name}` must be a finite number")),
                "{message}"
            );
        }
        assert_eq!(
            refused(&[("border", "wrap".into())]),
            "parameter `border` cannot be \"wrap\""
        );
        assert_eq!(
            refused(&[("output", "gray32".into())]),
            "parameter `output` cannot be \"gray32\""
        );
        // The largest values allowed run.
        let params = [
            ("sigma", Value::from(MAX_SIGMA)),
            ("truncate", Value::from(0.001)),
        ];
        assert!(run(img(), &params).is_ok());
    }
}
