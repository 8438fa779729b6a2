//! # mmpipe-morphology
//!
//! The morphology plugin: flat grey-level `erode` and `dilate` by a
//! structuring element (SE), the two basic operations of the paper (Eq. 1
//! and Eq. 2), and what the paper builds from them: `opening`, `closing`,
//! the top-hats `tophat` and `blackhat`, the morphological `gradient`
//! (Eq. 4) and `laplacian` (Eq. 5).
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
//!   over the reflected SE `B̌ = { −b : b ∈ B }`;
//! * opening `δ_B(ε_B(X))`, closing `ε_B(δ_B(X))`, white top-hat
//!   `X − opening`, black top-hat `closing − X`;
//! * gradient `ρ_B(X) = ½(δ_B(X) − ε_B(X))`, Laplacian
//!   `Λ_B(X) = ½(δ_B(X) + ε_B(X)) − X`, both in f32.
//!
//! The paper uses symmetric SEs, for which both reduce to the familiar
//! window minimum / maximum over `p + b`; the reflection matters only for
//! asymmetric matrix SEs, and makes erosion and dilation an adjunction (so
//! opening ≤ X ≤ closing holds for every SE). Pixels outside the image are
//! ignored (erosion treats them as +∞, dilation as −∞), as SPEC.md fixes;
//! for rectangles this equals OpenCV's default border and scipy.ndimage's
//! `reflect` mode bit for bit.
#![deny(unsafe_code)]

// The only `unsafe` (in `kernels::simd` and `kernels::byte_windows`):
// calling the AVX2 builds of the row loops after detecting AVX2,
// non-temporal stores of large outputs, and the loads and stores of the
// byte-row register kernels.
#[allow(unsafe_code)]
pub mod kernels;

#[cfg(test)]
mod fixtures;

use kernels::MorphPixel;
use mmpipe_plugin_api::{
    params, AnyImage, CheckContext, ImageView, OpError, OpSchema, Operator, ParamError, PixelFormat,
    PortSpec, RunContext, StructuringElement,
};

const BORDER_TEXT: &str = "Pixels outside the image are ignored (as if +inf for erosion and -inf for \
     dilation), which for square and rectangular SEs equals OpenCV's default border and \
     scipy.ndimage's `reflect` mode exactly. A pixel whose window contains no image pixel (possible \
     only with a matrix SE that does not cover its origin) gets the identity value: the format's \
     maximum (+inf for grayf32) for erosion, its minimum (-inf) for dilation. Results are exact and \
     independent of the thread count. For grayf32, NaN pixels are ignored like pixels outside the \
     image, so a window holding only NaN also gets the identity value.";

params! {
    /// The parameters of `erode`, `dilate`, `opening`, `closing`, `tophat`
    /// and `blackhat`.
    #[derive(Debug, Clone)]
    pub struct SeParams {
        /// Structuring element, origin at its centre: square:n, rect:WxH, cross:n (odd sizes),
        /// disk:r (Euclidean, dx^2 + dy^2 <= r^2) or a 0/1 matrix with odd sides
        pub se: StructuringElement = "square:3",
    }
}

params! {
    /// The parameters of `gradient` and `laplacian`.
    #[derive(Debug, Clone)]
    pub struct GradientLaplacianParams {
        /// Structuring element, origin at its centre: square:n, rect:WxH, cross:n (odd sizes),
        /// disk:r (Euclidean, dx^2 + dy^2 <= r^2) or a 0/1 matrix with odd sides; used only when
        /// erosion and dilation are computed from `image`
        pub se: StructuringElement = "square:3",
    }
    /// The wiring rules of the shared pair, checked while the pipeline is
    /// validated: the precomputed dilation and erosion come together, and
    /// without them the operator needs `image`.
    fn check(&self, ctx: &CheckContext<'_>) -> Result<(), ParamError> {
        match (ctx.is_connected("dilation"), ctx.is_connected("erosion")) {
            (true, false) | (false, true) => {
                let connected = if ctx.is_connected("dilation") { "dilation" } else { "erosion" };
                Err(ParamError::invalid(connected, PAIR_RULE))
            }
            (false, false) if !ctx.is_connected("image") => Err(ParamError::invalid("image", IMAGE_RULE)),
            _ => Ok(()),
        }
    }
}

/// Why a lone `dilation` or `erosion` input is refused.
const PAIR_RULE: &str =
    "connect both `dilation` and `erosion` (computed once and shared), or neither (they are \
                         then computed from `image` with `se`)";

/// Why a gradient with no input is refused.
const IMAGE_RULE: &str =
    "connect `image` (the gradient is computed from it with `se`), or both `dilation` and `erosion`";

/// The schema of the operators whose output has the input's format.
fn schema(name: &str, summary: &str, formula: &str) -> OpSchema {
    OpSchema::new(name, summary)
        .description(&format!(
            "{formula}\n\n{BORDER_TEXT} The output has the format and size of the input."
        ))
        .input(PortSpec::image("image", &PixelFormat::ALL).doc("Image to process (gray8, gray16 or grayf32)"))
        .output(
            PortSpec::image("image", &PixelFormat::ALL)
                .same_format_as("image")
                .same_size_as("image")
                .doc("Result, in the input's format and size"),
        )
}

/// The operators whose output has the input's format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SameFormatOp {
    Erode,
    Dilate,
    Opening,
    Closing,
    TopHat,
    BlackHat,
}

/// Reads the input, allocates the output and runs the kernel.
fn run_same_format(ctx: &RunContext<'_>, se: &StructuringElement, op: SameFormatOp) -> Result<(), OpError> {
    match ctx.image("image")? {
        AnyImage::Gray8(src) => apply(ctx, src, se, op),
        AnyImage::Gray16(src) => apply(ctx, src, se, op),
        AnyImage::GrayF32(src) => apply(ctx, src, se, op),
    }
}

fn apply<T: MorphPixel>(
    ctx: &RunContext<'_>,
    src: ImageView<'_, T>,
    se: &StructuringElement,
    op: SameFormatOp,
) -> Result<(), OpError> {
    let mut out = ctx.alloc_for_overwrite::<T>("image", src.width(), src.height())?;
    let kernel = match op {
        SameFormatOp::Erode => kernels::erode,
        SameFormatOp::Dilate => kernels::dilate,
        SameFormatOp::Opening => kernels::opening,
        SameFormatOp::Closing => kernels::closing,
        SameFormatOp::TopHat => kernels::tophat,
        SameFormatOp::BlackHat => kernels::blackhat,
    };
    kernel(ctx, src, se, &mut out)
}

/// `erode`: `ε_B(X)(p) = min_{b ∈ B} X(p + b)` (paper, Eq. 1).
#[derive(Debug, Clone, Copy, Default)]
pub struct Erode;

impl Operator for Erode {
    type Params = SeParams;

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

    fn run(&self, ctx: &RunContext<'_>, params: &SeParams) -> Result<(), OpError> {
        run_same_format(ctx, &params.se, SameFormatOp::Erode)
    }
}

/// `dilate`: `δ_B(X)(p) = max_{b ∈ B} X(p − b)` (paper, Eq. 2).
#[derive(Debug, Clone, Copy, Default)]
pub struct Dilate;

impl Operator for Dilate {
    type Params = SeParams;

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

    fn run(&self, ctx: &RunContext<'_>, params: &SeParams) -> Result<(), OpError> {
        run_same_format(ctx, &params.se, SameFormatOp::Dilate)
    }
}

/// `opening`: `δ_B(ε_B(X))`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Opening;

impl Operator for Opening {
    type Params = SeParams;

    fn schema(&self) -> OpSchema {
        schema(
            "opening",
            "Morphological opening: dilation of the erosion by the same SE",
            "Opening of X by B: gamma_B(X) = delta_B(eps_B(X)), the dilation of the erosion (paper, \
             Section 2). Removes bright details into which B does not fit and keeps the rest; \
             opening <= X, and opening twice changes nothing (idempotent).",
        )
    }

    fn run(&self, ctx: &RunContext<'_>, params: &SeParams) -> Result<(), OpError> {
        run_same_format(ctx, &params.se, SameFormatOp::Opening)
    }
}

/// `closing`: `ε_B(δ_B(X))`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Closing;

impl Operator for Closing {
    type Params = SeParams;

    fn schema(&self) -> OpSchema {
        schema(
            "closing",
            "Morphological closing: erosion of the dilation by the same SE",
            "Closing of X by B: phi_B(X) = eps_B(delta_B(X)), the erosion of the dilation (paper, \
             Section 2; the dual of opening). Fills dark details into which B does not fit; \
             closing >= X, and closing twice changes nothing (idempotent).",
        )
    }

    fn run(&self, ctx: &RunContext<'_>, params: &SeParams) -> Result<(), OpError> {
        run_same_format(ctx, &params.se, SameFormatOp::Closing)
    }
}

/// `tophat`: `X − opening` (white top-hat).
#[derive(Debug, Clone, Copy, Default)]
pub struct TopHat;

impl Operator for TopHat {
    type Params = SeParams;

    fn schema(&self) -> OpSchema {
        schema(
            "tophat",
            "White top-hat: the image minus its opening (bright details smaller than the SE)",
            "White top-hat of X by B: X - gamma_B(X), with gamma_B the opening. Keeps the bright \
             details into which B does not fit, on a zero background. The opening lies below X, so \
             the difference is never negative: on gray8 and gray16 it is exact, with no saturation \
             or wrap-around.",
        )
    }

    fn run(&self, ctx: &RunContext<'_>, params: &SeParams) -> Result<(), OpError> {
        run_same_format(ctx, &params.se, SameFormatOp::TopHat)
    }
}

/// `blackhat`: `closing − X` (black top-hat).
#[derive(Debug, Clone, Copy, Default)]
pub struct BlackHat;

impl Operator for BlackHat {
    type Params = SeParams;

    fn schema(&self) -> OpSchema {
        schema(
            "blackhat",
            "Black top-hat: the closing minus the image (dark details smaller than the SE)",
            "Black top-hat of X by B: phi_B(X) - X, with phi_B the closing. Keeps the dark details \
             into which B does not fit, as positive values on a zero background. The closing lies \
             above X, so the difference is never negative: on gray8 and gray16 it is exact, with \
             no saturation or wrap-around.",
        )
    }

    fn run(&self, ctx: &RunContext<'_>, params: &SeParams) -> Result<(), OpError> {
        run_same_format(ctx, &params.se, SameFormatOp::BlackHat)
    }
}

const SHARED_TEXT: &str = "When both `dilation` and `erosion` are connected (the MGT flow computes \
     them once and shares them with `gradient` and `laplacian`, as the paper does), the result is \
     computed from them and `se` is not used; they may have any formats, are converted to f32 \
     exactly, and must have the same size (and that of `image`, when connected). Connecting only \
     one of the two is an error. Otherwise the erosion and dilation of `image` by `se` are \
     computed here, together in one pass, and never stored. Output grayf32, computed in f32 as \
     written; on gray8 and gray16 inputs every step is exact.";

fn gradient_laplacian_ports(schema: OpSchema, image_optional: bool) -> OpSchema {
    let image = PortSpec::image("image", &PixelFormat::ALL);
    let image = if image_optional {
        image.optional().doc(
            "Image X (gray8, gray16 or grayf32); used, with `se`, when `dilation` and `erosion` \
             are not connected",
        )
    } else {
        image.doc("Image X (gray8, gray16 or grayf32)")
    };
    schema
        .input(image)
        .input(
            PortSpec::image("dilation", &PixelFormat::ALL)
                .optional()
                .doc("Precomputed dilation delta_B(X), any format; connect together with `erosion`"),
        )
        .input(
            PortSpec::image("erosion", &PixelFormat::ALL)
                .optional()
                .doc("Precomputed erosion eps_B(X), any format; connect together with `dilation`"),
        )
}

/// The precomputed `(dilation, erosion)` pair, if both are connected.
fn shared_pair<'a>(ctx: &RunContext<'a>) -> Result<Option<(AnyImage<'a>, AnyImage<'a>)>, OpError> {
    match (ctx.has_input("dilation"), ctx.has_input("erosion")) {
        (true, true) => {
            let (d, e) = (ctx.image("dilation")?, ctx.image("erosion")?);
            same_size(&[("dilation", &d), ("erosion", &e)])?;
            Ok(Some((d, e)))
        }
        (false, false) => Ok(None),
        (true, false) | (false, true) => Err(OpError::invalid_input(PAIR_RULE)),
    }
}

/// An error unless every image has the size of the first.
fn same_size(images: &[(&str, &AnyImage<'_>)]) -> Result<(), OpError> {
    let Some(((first, img), rest)) = images.split_first() else {
        return Ok(());
    };
    let size = (img.width(), img.height());
    for (name, other) in rest {
        if (other.width(), other.height()) != size {
            return Err(OpError::invalid_input(format!(
                "`{name}` is {}x{} but `{first}` is {}x{}: all inputs must have the same size",
                other.width(),
                other.height(),
                size.0,
                size.1
            )));
        }
    }
    Ok(())
}

/// `gradient`: `ρ_B(X) = ½(δ_B(X) − ε_B(X))` (paper, Eq. 4), f32.
#[derive(Debug, Clone, Copy, Default)]
pub struct Gradient;

impl Operator for Gradient {
    type Params = GradientLaplacianParams;

    fn schema(&self) -> OpSchema {
        let schema = OpSchema::new(
            "gradient",
            "Morphological gradient rho = (dilation - erosion) / 2, as grayf32 (paper, Eq. 4)",
        )
        .description(&format!(
            "Morphological gradient of X by B (paper, Eq. 4): rho_B(X) = 0.5 * (delta_B(X) - \
             eps_B(X)), computed in f32 as 0.5 * (d - e). Large on edges, 0 on flat regions; never \
             negative for an SE that covers its origin (every named shape).\n\n{SHARED_TEXT}\n\n\
             {BORDER_TEXT}"
        ))
        .output(
            PortSpec::image("image", &[PixelFormat::GrayF32])
                .doc("The gradient rho (grayf32), the size of the inputs"),
        );
        gradient_laplacian_ports(schema, true)
    }

    fn run(&self, ctx: &RunContext<'_>, params: &GradientLaplacianParams) -> Result<(), OpError> {
        let image = if ctx.has_input("image") {
            Some(ctx.image("image")?)
        } else {
            None
        };
        if let Some((d, e)) = shared_pair(ctx)? {
            if let Some(x) = &image {
                same_size(&[("dilation", &d), ("image", x)])?;
            }
            let mut out = ctx.alloc_for_overwrite::<f32>("image", d.width(), d.height())?;
            return kernels::gradient_from(ctx, d, e, &mut out);
        }
        let Some(image) = image else {
            return Err(OpError::invalid_input(IMAGE_RULE));
        };
        let se = &params.se;
        let mut out = ctx.alloc_for_overwrite::<f32>("image", image.width(), image.height())?;
        match image {
            AnyImage::Gray8(src) => kernels::gradient(ctx, src, se, &mut out),
            AnyImage::Gray16(src) => kernels::gradient(ctx, src, se, &mut out),
            AnyImage::GrayF32(src) => kernels::gradient(ctx, src, se, &mut out),
        }
    }
}

/// `laplacian`: `Λ_B(X) = ½(δ_B(X) + ε_B(X)) − X` (paper, Eq. 5), f32.
#[derive(Debug, Clone, Copy, Default)]
pub struct Laplacian;

impl Operator for Laplacian {
    type Params = GradientLaplacianParams;

    fn schema(&self) -> OpSchema {
        let schema = OpSchema::new(
            "laplacian",
            "Morphological Laplacian (dilation + erosion) / 2 - image, as grayf32 (paper, Eq. 5)",
        )
        .description(&format!(
            "Morphological Laplacian of X by B (paper, Eq. 5): Lambda_B(X) = 0.5 * (delta_B(X) + \
             eps_B(X)) - X, computed in f32 as 0.5 * (d + e) - x. Its sign tells the two sides of \
             an edge apart: >= 0 on the dark side, < 0 on the bright side (the symbol map, Eq. 6). \
             `image` is always required.\n\n{SHARED_TEXT}\n\n{BORDER_TEXT}"
        ))
        .output(
            PortSpec::image("image", &[PixelFormat::GrayF32])
                .same_size_as("image")
                .doc("The Laplacian Lambda (grayf32), the size of `image`"),
        );
        gradient_laplacian_ports(schema, false)
    }

    fn run(&self, ctx: &RunContext<'_>, params: &GradientLaplacianParams) -> Result<(), OpError> {
        let image = ctx.image("image")?;
        if let Some((d, e)) = shared_pair(ctx)? {
            same_size(&[("image", &image), ("dilation", &d)])?;
            let mut out = ctx.alloc_for_overwrite::<f32>("image", image.width(), image.height())?;
            return kernels::laplacian_from(ctx, image, d, e, &mut out);
        }
        let se = &params.se;
        let mut out = ctx.alloc_for_overwrite::<f32>("image", image.width(), image.height())?;
        match image {
            AnyImage::Gray8(src) => kernels::laplacian(ctx, src, se, &mut out),
            AnyImage::Gray16(src) => kernels::laplacian(ctx, src, se, &mut out),
            AnyImage::GrayF32(src) => kernels::laplacian(ctx, src, se, &mut out),
        }
    }
}

mmpipe_plugin_api::export_plugin! {
    name: "morphology",
    version: env!("CARGO_PKG_VERSION"),
    operators: [Erode, Dilate, Opening, Closing, TopHat, BlackHat, Gradient, Laplacian],
    unmangled_entry_unless: "linked",
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmpipe_plugin_api::testing::{self, TestInput, TestOutputs};
    use mmpipe_plugin_api::{schema_of, ErrorKind, Image, OwnedImage, PortKind, Value};

    /// An operator of this plugin behind a pointer, whatever its parameter
    /// type, so that tests can loop over several.
    pub(crate) trait AnyOp {
        /// [`schema_of`] the operator.
        fn full_schema(&self) -> OpSchema;
        /// [`testing::run`] on the operator.
        fn call(
            &self,
            inputs: &[(&str, TestInput)],
            params: &[(&str, Value)],
        ) -> Result<TestOutputs, OpError>;
    }

    impl<O: Operator> AnyOp for O {
        fn full_schema(&self) -> OpSchema {
            schema_of(self)
        }

        fn call(
            &self,
            inputs: &[(&str, TestInput)],
            params: &[(&str, Value)],
        ) -> Result<TestOutputs, OpError> {
            testing::run(self, inputs, params)
        }
    }

    fn run(op: &dyn AnyOp, input: OwnedImage, params: &[(&str, Value)]) -> Result<OwnedImage, OpError> {
        let out = op.call(&[("image", TestInput::Image(input))], params)?;
        Ok(out.image("image").clone())
    }

    fn all_ops() -> Vec<Box<dyn AnyOp>> {
        vec![
            Box::new(Erode),
            Box::new(Dilate),
            Box::new(Opening),
            Box::new(Closing),
            Box::new(TopHat),
            Box::new(BlackHat),
            Box::new(Gradient),
            Box::new(Laplacian),
        ]
    }

    #[test]
    fn schemas_are_documented() {
        let mut names = Vec::new();
        for op in all_ops() {
            let s = op.full_schema();
            names.push(s.name.clone());
            assert!(!s.summary.is_empty() && !s.description.is_empty(), "{}", s.name);
            assert!(
                s.inputs.iter().chain(&s.outputs).all(|p| !p.doc.is_empty()),
                "{}",
                s.name
            );
            assert!(s.params.iter().all(|p| !p.doc.is_empty()), "{}", s.name);
            assert_eq!(s.find_param("se").unwrap().default, Some(Value::from("square:3")));
            if matches!(s.name.as_str(), "gradient" | "laplacian") {
                let PortKind::Image(formats) = &s.outputs[0].kind else {
                    panic!()
                };
                assert_eq!(formats, &[PixelFormat::GrayF32]);
                assert_eq!(s.outputs[0].same_format_as, None);
                let optional: Vec<bool> = s.inputs.iter().map(|p| p.optional).collect();
                let image_optional = s.name == "gradient";
                assert_eq!(optional, [image_optional, true, true], "{}", s.name);
            } else {
                assert_eq!(s.outputs[0].same_format_as.as_deref(), Some("image"));
            }
        }
        assert_eq!(
            names,
            [
                "erode",
                "dilate",
                "opening",
                "closing",
                "tophat",
                "blackhat",
                "gradient",
                "laplacian"
            ]
        );
        let se_doc = |op: &dyn AnyOp| op.full_schema().find_param("se").unwrap().doc.clone();
        let doc = "Structuring element, origin at its centre: square:n, rect:WxH, cross:n (odd sizes), \
                   disk:r (Euclidean, dx^2 + dy^2 <= r^2) or a 0/1 matrix with odd sides";
        assert_eq!(se_doc(&Erode), doc);
        assert_eq!(
            se_doc(&Laplacian),
            format!("{doc}; used only when erosion and dilation are computed from `image`")
        );
        for op in all_ops() {
            let s = op.full_schema();
            let names: Vec<&str> = s.params.iter().map(|p| p.name.as_str()).collect();
            assert_eq!(names, ["se"], "{}", s.name);
        }
    }

    fn run_ports(op: &dyn AnyOp, inputs: Vec<(&str, OwnedImage)>) -> Result<OwnedImage, OpError> {
        let inputs: Vec<(&str, TestInput)> = inputs
            .into_iter()
            .map(|(p, i)| (p, TestInput::Image(i)))
            .collect();
        let out = op.call(&inputs, &[])?;
        Ok(out.image("image").clone())
    }

    fn f32_pixels(img: &OwnedImage) -> Vec<u32> {
        img.as_grayf32()
            .unwrap()
            .pixels()
            .iter()
            .map(|p| p.to_bits())
            .collect()
    }

    #[test]
    fn gradient_and_laplacian_from_shared_inputs() {
        let x = Image::from_fn(9, 7, |x, y| ((x * 31 + y * 57) % 200) as u8);
        let d = run(&Dilate, x.clone().into(), &[]).unwrap();
        let e = run(&Erode, x.clone().into(), &[]).unwrap();
        for op in [&Gradient as &dyn AnyOp, &Laplacian] {
            let direct = run_ports(op, vec![("image", x.clone().into())]).unwrap();
            let shared = run_ports(
                op,
                vec![
                    ("image", x.clone().into()),
                    ("dilation", d.clone()),
                    ("erosion", e.clone()),
                ],
            )
            .unwrap();
            assert_eq!(f32_pixels(&direct), f32_pixels(&shared));
        }
        // The gradient needs no image when both are connected, and takes
        // mixed formats.
        let d16 = OwnedImage::Gray16(Image::from_vec(
            9,
            7,
            d.as_gray8()
                .unwrap()
                .pixels()
                .iter()
                .map(|&p| u16::from(p))
                .collect(),
        ));
        let only = run_ports(&Gradient, vec![("dilation", d16), ("erosion", e.clone())]).unwrap();
        let direct = run_ports(&Gradient, vec![("image", x.clone().into())]).unwrap();
        assert_eq!(f32_pixels(&only), f32_pixels(&direct));
        let rho = direct.as_grayf32().unwrap();
        let (dv, ev) = (d.as_gray8().unwrap(), e.as_gray8().unwrap());
        assert_eq!(
            rho.get(4, 3),
            0.5 * (f32::from(dv.get(4, 3)) - f32::from(ev.get(4, 3)))
        );
    }

    mod shared_ports {
        use super::*;
        use proptest::prelude::*;

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(48))]

            /// Through the ABI: gradient and Laplacian from the shared
            /// `dilation` / `erosion` ports (made by this plugin's
            /// operators) equal those computed from `image`.
            #[test]
            fn equal_computing_from_the_image(
                (w, h, data) in (1usize..24, 1usize..24)
                    .prop_flat_map(|(w, h)| (Just(w), Just(h), proptest::collection::vec(any::<u8>(), w * h))),
                se in prop_oneof![
                    Just("square:3"), Just("square:7"), Just("rect:5x1"), Just("cross:5"), Just("disk:2")
                ],
                as_f32 in any::<bool>(),
            ) {
                let img = Image::from_vec(w, h, data);
                let x: OwnedImage = if as_f32 {
                    let f = img.pixels().iter().map(|&p| f32::from(p) * 0.75 - 3.0).collect();
                    Image::from_vec(w, h, f).into()
                } else {
                    img.into()
                };
                let params = [("se", Value::from(se))];
                let d = run(&Dilate, x.clone(), &params).unwrap();
                let e = run(&Erode, x.clone(), &params).unwrap();
                for op in [&Gradient as &dyn AnyOp, &Laplacian] {
                    let inputs = |shared: bool| {
                        let mut v = vec![("image", TestInput::Image(x.clone()))];
                        if shared {
                            v.push(("dilation", TestInput::Image(d.clone())));
                            v.push(("erosion", TestInput::Image(e.clone())));
                        }
                        v
                    };
                    let direct = op.call(&inputs(false), &params).unwrap();
                    let shared = op.call(&inputs(true), &params).unwrap();
                    prop_assert_eq!(f32_pixels(direct.image("image")), f32_pixels(shared.image("image")));
                }
            }
        }
    }

    #[test]
    fn gradient_and_laplacian_input_errors() {
        let x: OwnedImage = Image::from_fn(4, 3, |x, _| x as u8).into();
        let small: OwnedImage = Image::<u8>::new(3, 3).into();
        // Wiring the operator cannot use is refused by its parameter check,
        // before anything runs (the host calls the same check while it
        // validates a pipeline, so such a pipeline never starts).
        // Nothing to compute from.
        let err = run_ports(&Gradient, vec![]).unwrap_err();
        assert_eq!(err.kind, ErrorKind::InvalidParam);
        assert_eq!(err.message, IMAGE_RULE);
        // Only one of the pair.
        for op in [&Gradient as &dyn AnyOp, &Laplacian] {
            let err = run_ports(op, vec![("image", x.clone()), ("dilation", x.clone())]).unwrap_err();
            assert_eq!(err.kind, ErrorKind::InvalidParam);
            assert_eq!(err.message, PAIR_RULE);
            let err = run_ports(op, vec![("image", x.clone()), ("erosion", x.clone())]).unwrap_err();
            assert_eq!(err.message, PAIR_RULE);
        }
        // Sizes that differ.
        let err = run_ports(
            &Gradient,
            vec![("dilation", x.clone()), ("erosion", small.clone())],
        )
        .unwrap_err();
        assert_eq!(err.kind, ErrorKind::InvalidInput);
        assert!(err.message.contains("3x3"), "{}", err.message);
        let err = run_ports(
            &Gradient,
            vec![
                ("image", small.clone()),
                ("dilation", x.clone()),
                ("erosion", x.clone()),
            ],
        )
        .unwrap_err();
        assert_eq!(err.kind, ErrorKind::InvalidInput);
        let err = run_ports(
            &Laplacian,
            vec![("image", small), ("dilation", x.clone()), ("erosion", x.clone())],
        )
        .unwrap_err();
        assert_eq!(err.kind, ErrorKind::InvalidInput);
        // The Laplacian always needs the image.
        let err = run_ports(&Laplacian, vec![("dilation", x.clone()), ("erosion", x)]).unwrap_err();
        assert_eq!(err.kind, ErrorKind::InvalidInput);
    }

    #[test]
    fn opening_family_keeps_the_format() {
        let g16 = Image::from_fn(8, 6, |x, y| ((x * 4099 + y * 977) % 65536) as u16);
        for op in [&Opening as &dyn AnyOp, &Closing, &TopHat, &BlackHat] {
            let out = run(op, g16.clone().into(), &[("se", "rect:3x5".into())]).unwrap();
            assert_eq!(out.format(), PixelFormat::Gray16, "{}", op.full_schema().name);
        }
        let f = Image::from_fn(8, 6, |x, y| (x as f32 - 3.5) * (y as f32 + 0.25));
        let open = run(&Opening, f.clone().into(), &[]).unwrap();
        let top = run(&TopHat, f.clone().into(), &[]).unwrap();
        let (open, top) = (open.as_grayf32().unwrap(), top.as_grayf32().unwrap());
        for ((&x, &o), &t) in f.pixels().iter().zip(open.pixels()).zip(top.pixels()) {
            assert!(o <= x);
            assert_eq!(t, x - o);
        }
    }

    #[test]
    fn tophat_removes_the_background() {
        // A 1-pixel bright line on a staircase with 3-row steps (which a 3x3
        // opening keeps): the white top-hat keeps only the line.
        let img = Image::from_fn(9, 9, |x, y| if x == 4 { 250u8 } else { (10 * (y / 3)) as u8 });
        let top = run(&TopHat, img.clone().into(), &[]).unwrap();
        let top = top.as_gray8().unwrap();
        for y in 0..9 {
            for x in 0..9 {
                let expect = if x == 4 { 250 - (10 * (y / 3)) as u8 } else { 0 };
                assert_eq!(top.get(x, y), expect, "({x}, {y})");
            }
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
        for op in all_ops() {
            let img: OwnedImage = Image::<u8>::new(3, 3).into();
            let err = run(&*op, img, &[("se", "square:4".into())]).unwrap_err();
            assert_eq!(err.kind, ErrorKind::InvalidParam);
            assert!(err.message.starts_with("parameter `se`: "), "{}", err.message);
            assert!(err.message.contains("odd"), "{}", err.message);
        }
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
