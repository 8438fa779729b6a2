//! # mmpipe-morphology
//!
//! The morphology plugin: flat grey-level `erode` and `dilate` by a
//! structuring element (SE), the two basic operations of the paper (Eq. 1
//! and Eq. 2) from which the gradient, the Laplacian, openings, closings and
//! the land map are built.
//!
//! This file is only the operator glue (schemas, parameters, formats); the
//! kernels live in [`kernels`] so that a performance pass can replace them
//! without touching what users see. Definitions, with `b = (dx, dy)`:
//!
//! * erosion, Eq. 1 (`ε_B(X) = { y : ∀ b ∈ B, y + b ∈ X } = ⋂_{b∈B} (X − b)`
//!   for sets; the paper writes `⋂ (X + b)`, the same set for its symmetric
//!   SEs): `ε_B(X)(p) = min_{b ∈ B} X(p + b)`;
//! * dilation, Eq. 2 (`δ_B(X) = { x + b : x ∈ X, b ∈ B } = ⋃_{b∈B} (X + b)`
//!   for sets): `δ_B(X)(p) = max_{b ∈ B} X(p − b)`, i.e. a window maximum
//!   over the reflected SE `B̌ = { −b : b ∈ B }`.
//!
//! The paper uses symmetric SEs, for which both reduce to the familiar
//! window minimum / maximum over `p + b`; the reflection matters only for
//! asymmetric matrix SEs, and makes erosion and dilation an adjunction (so
//! opening ≤ X ≤ closing holds for every SE). Pixels outside the image are
//! ignored (erosion treats them as +∞, dilation as −∞), as SPEC.md fixes;
//! for rectangles this equals OpenCV's default border and scipy.ndimage's
//! `reflect` mode bit for bit.
#![forbid(unsafe_code)]

pub mod kernels;

#[cfg(test)]
mod fixtures;

use kernels::MorphPixel;
use mmpipe_plugin_api::{
    AnyImage, ImageView, OpError, OpSchema, Operator, ParamSpec, PixelFormat, PortSpec, RunContext,
    StructuringElement,
};

const SE_DOC: &str = "Structuring element, origin at its centre: square:n, rect:WxH, cross:n (odd sizes), \
                      disk:r (Euclidean, dx^2 + dy^2 <= r^2) or a 0/1 matrix with odd sides";

const BORDER_TEXT: &str = "Pixels outside the image are ignored (as if +inf for erosion and -inf for \
     dilation), which for square and rectangular SEs equals OpenCV's default border and \
     scipy.ndimage's `reflect` mode exactly. A pixel whose window contains no image pixel (possible \
     only with a matrix SE that does not cover its origin) gets the identity value: the format's \
     maximum (+inf for grayf32) for erosion, its minimum (-inf) for dilation. The output has the \
     format and size of the input; results are exact and independent of the thread count. For \
     grayf32, NaN pixels are skipped (a window of only NaN gives NaN).";

/// The schema shared by both operators.
fn schema(name: &str, summary: &str, formula: &str) -> OpSchema {
    OpSchema::new(name, summary)
        .description(&format!("{formula}\n\n{BORDER_TEXT}"))
        .input(PortSpec::image("image", &PixelFormat::ALL).doc("Image to process (gray8, gray16 or grayf32)"))
        .output(
            PortSpec::image("image", &PixelFormat::ALL)
                .same_format_as("image")
                .doc("Result, in the input's format and size"),
        )
        .param(
            ParamSpec::structuring_element("se")
                .default("square:3")
                .doc(SE_DOC),
        )
}

/// Reads the input and the SE, allocates the output and runs the kernel.
fn run_morph(ctx: &RunContext<'_>, erosion: bool) -> Result<(), OpError> {
    let se = ctx.structuring_element("se")?;
    match ctx.image("image")? {
        AnyImage::Gray8(src) => apply(ctx, src, &se, erosion),
        AnyImage::Gray16(src) => apply(ctx, src, &se, erosion),
        AnyImage::GrayF32(src) => apply(ctx, src, &se, erosion),
    }
}

fn apply<T: MorphPixel>(
    ctx: &RunContext<'_>,
    src: ImageView<'_, T>,
    se: &StructuringElement,
    erosion: bool,
) -> Result<(), OpError> {
    let mut out = ctx.alloc::<T>("image", src.width(), src.height())?;
    if erosion {
        kernels::erode(ctx, src, se, &mut out)
    } else {
        kernels::dilate(ctx, src, se, &mut out)
    }
}

/// `erode`: `ε_B(X)(p) = min_{b ∈ B} X(p + b)` (paper, Eq. 1).
#[derive(Debug, Clone, Copy, Default)]
pub struct Erode;

impl Operator for Erode {
    fn schema(&self) -> OpSchema {
        schema(
            "erode",
            "Grey-level erosion by a flat structuring element (minimum filter)",
            "Erosion of X by the flat SE B (paper, Eq. 1: for sets, eps_B(X) = { y : y + b in X for \
             every b in B }). For grey levels: eps_B(X)(p) = min over b in B of X(p + b). Dark \
             regions grow and bright details thinner than B vanish; on binary images (0/255) it is \
             the set erosion.",
        )
    }

    fn run(&self, ctx: &RunContext<'_>) -> Result<(), OpError> {
        run_morph(ctx, true)
    }
}

/// `dilate`: `δ_B(X)(p) = max_{b ∈ B} X(p − b)` (paper, Eq. 2).
#[derive(Debug, Clone, Copy, Default)]
pub struct Dilate;

impl Operator for Dilate {
    fn schema(&self) -> OpSchema {
        schema(
            "dilate",
            "Grey-level dilation by a flat structuring element (maximum filter)",
            "Dilation of X by the flat SE B (paper, Eq. 2: for sets, delta_B(X) = { x + b : x in X, \
             b in B }). For grey levels: delta_B(X)(p) = max over b in B of X(p - b), a window \
             maximum over the reflected SE; for symmetric SEs (every named shape) that is the \
             maximum of X(p + b). Bright regions grow and dark details thinner than B vanish; on \
             binary images (0/255) it is the set dilation. Dual of erode: dilate(X) = \
             max - erode(max - X) with the reflected SE.",
        )
    }

    fn run(&self, ctx: &RunContext<'_>) -> Result<(), OpError> {
        run_morph(ctx, false)
    }
}

mmpipe_plugin_api::export_plugin! {
    name: "morphology",
    version: env!("CARGO_PKG_VERSION"),
    operators: [Erode, Dilate],
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmpipe_plugin_api::testing::{self, TestInput};
    use mmpipe_plugin_api::{ErrorKind, Image, OwnedImage, Value};

    fn run(op: &dyn Operator, input: OwnedImage, params: &[(&str, Value)]) -> Result<OwnedImage, OpError> {
        let out = testing::run(op, &[("image", TestInput::Image(input))], params)?;
        Ok(out.image("image").clone())
    }

    #[test]
    fn schemas_are_documented() {
        for s in [Erode.schema(), Dilate.schema()] {
            assert!(!s.description.is_empty());
            assert!(s.inputs.iter().chain(&s.outputs).all(|p| !p.doc.is_empty()));
            assert!(s.params.iter().all(|p| !p.doc.is_empty()));
            assert_eq!(s.find_param("se").unwrap().default, Some(Value::from("square:3")));
            assert_eq!(s.outputs[0].same_format_as.as_deref(), Some("image"));
        }
    }

    #[test]
    fn default_se_is_square_3() {
        let img = Image::from_fn(5, 5, |x, y| if (x, y) == (2, 2) { 255u8 } else { 0 });
        let out = run(&Dilate, img.clone().into(), &[]).unwrap();
        let expect = Image::from_fn(5, 5, |x, y| {
            if (1..=3).contains(&x) && (1..=3).contains(&y) {
                255u8
            } else {
                0
            }
        });
        assert_eq!(out, OwnedImage::Gray8(expect));
        let out = run(&Erode, img.into(), &[]).unwrap();
        assert_eq!(out, OwnedImage::Gray8(Image::new(5, 5)));
    }

    #[test]
    fn outside_pixels_are_ignored() {
        // With a +inf / -inf border the corners keep their own values.
        let img = Image::from_vec(2, 2, vec![10u8, 20, 30, 40]);
        let e = run(&Erode, img.clone().into(), &[]).unwrap();
        assert_eq!(e.as_gray8().unwrap().pixels(), &[10, 10, 10, 10]);
        let d = run(&Dilate, img.into(), &[]).unwrap();
        assert_eq!(d.as_gray8().unwrap().pixels(), &[40, 40, 40, 40]);
    }

    #[test]
    fn every_format_keeps_its_format() {
        let g16 = Image::from_fn(6, 4, |x, y| (x * 1000 + y * 7) as u16);
        let out = run(&Erode, g16.into(), &[("se", "cross:3".into())]).unwrap();
        let OwnedImage::Gray16(out) = out else {
            panic!("not gray16")
        };
        // Neighbours of (3, 2): 3007 above, 2014 left, 4014 right, 3021 below.
        assert_eq!(out.get(3, 2), 2014);

        let f = Image::from_fn(6, 4, |x, y| x as f32 * 0.5 - y as f32);
        let out = run(&Dilate, f.into(), &[("se", "rect:3x1".into())]).unwrap();
        let out = out.as_grayf32().unwrap();
        assert_eq!(out.get(0, 0), 0.5);
        assert_eq!(out.get(5, 3), -0.5);
    }

    #[test]
    fn matrix_se_parameter() {
        let m = Value::List(vec![Value::List(vec![0.into(), 0.into(), 1.into()])]);
        let img = Image::from_vec(4, 1, vec![10u8, 20, 30, 40]);
        let e = run(&Erode, img.clone().into(), &[("se", m.clone())]).unwrap();
        assert_eq!(e.as_gray8().unwrap().pixels(), &[20, 30, 40, 255]);
        let d = run(&Dilate, img.into(), &[("se", m)]).unwrap();
        assert_eq!(d.as_gray8().unwrap().pixels(), &[0, 10, 20, 30]);
    }

    #[test]
    fn bad_se_is_an_invalid_param() {
        let img = Image::<u8>::new(3, 3);
        let err = run(&Erode, img.into(), &[("se", "square:4".into())]).unwrap_err();
        assert_eq!(err.kind, ErrorKind::InvalidParam);
        assert!(err.message.contains("se"), "{}", err.message);
    }

    #[test]
    fn one_pixel_images() {
        for text in ["square:3", "disk:5", "cross:7", "rect:1x9"] {
            let img = Image::from_vec(1, 1, vec![0.25f32]);
            let e = run(&Erode, img.clone().into(), &[("se", text.into())]).unwrap();
            assert_eq!(e.as_grayf32().unwrap().pixels(), &[0.25]);
            let d = run(&Dilate, img.into(), &[("se", text.into())]).unwrap();
            assert_eq!(d.as_grayf32().unwrap().pixels(), &[0.25]);
        }
    }
}
