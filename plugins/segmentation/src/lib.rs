//! The Morphological Gradient Threshold (MGT) segmentation of the paper
//! (Section 4, Table 4), as operators.
//!
//! * `symbol_map` (Eq. 6) turns the morphological gradient ρ and Laplacian Λ
//!   into a three-level map: 128 where the gradient is below the threshold
//!   (flat regions), 255 on the bright side of an edge (Λ ≥ 0), 0 on the dark
//!   side (Λ < 0).
//! * `binarize_symbols` turns that map into the binary image compared with
//!   the ideal segmentation. The paper's wording is ambiguous, so the
//!   readings are offered as rules (see [`Rule`]).
//! * `boundary` gives the inner boundary of a binary mask, the ideal to
//!   compare an edge map with.
//!
//! The threshold is chosen by sweeping it and measuring Baddeley's Δp
//! against the ideal (the `delta_p` operator and the pipeline's `[sweep]`).

use mmpipe_plugin_api::compare::f32_ceil;
use mmpipe_plugin_api::{
    param_choice, param_enum, params, AnyImage, CheckContext, ImageView, OpError, OpSchema, Operator,
    ParamError, PixelFormat, PortSpec, RunContext,
};

param_choice! {
    /// How the symbol-map threshold MGT is given (`{ fraction_of_max = 0.9 }`,
    /// `{ absolute = v }` or `"mean"`).
    pub enum Threshold {
        /// MGT = f * max rho
        #[param(range(0.0, 1.0))]
        FractionOfMax(f64) = "fraction_of_max",
        /// MGT = v
        #[param(at_least(0.0))]
        Absolute(f64) = "absolute",
        /// MGT = mean of rho
        Mean = "mean",
    }
}

params! {
    /// Parameters of `symbol_map`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct SymbolMapParams {
        /// The morphological gradient threshold MGT.
        pub threshold: Threshold = Threshold::FractionOfMax(0.9),
    }
}

impl Threshold {
    /// The threshold value for a gradient image.
    ///
    /// The maximum and the mean are taken in `f64` over the `f32` gradient;
    /// the mean sums in a fixed order, so the result is reproducible.
    pub fn resolve(self, gradient: &ImageView<'_, f32>) -> f64 {
        match self {
            Threshold::Absolute(v) => v,
            Threshold::FractionOfMax(f) => {
                let max = gradient
                    .rows()
                    .map(row_max)
                    .fold(f32::NEG_INFINITY, |m, v| if v > m { v } else { m });
                f * f64::from(max)
            }
            Threshold::Mean => {
                let n = gradient.width() * gradient.height();
                let sum: f64 = gradient
                    .rows()
                    .map(|r| r.iter().map(|&v| f64::from(v)).sum::<f64>())
                    .sum();
                sum / n.max(1) as f64
            }
        }
    }
}

/// The largest value of a row, ignoring NaN (`-inf` for a row of NaN or
/// an empty one): what folding `if v > m { v } else { m }` from `-inf`
/// gives, in eight independent lanes so that it vectorizes. The maximum of
/// a set does not depend on the order it is taken in, except between `-0`
/// and `+0`, which compare equal: when the lanes' answer is a zero, the
/// row is folded again in order, so the sign is the plain fold's too.
pub fn row_max(row: &[f32]) -> f32 {
    const LANES: usize = 8;
    let mut lanes = [f32::NEG_INFINITY; LANES];
    let chunks = row.chunks_exact(LANES);
    let tail = chunks.remainder();
    for chunk in chunks {
        for (m, &v) in lanes.iter_mut().zip(chunk) {
            *m = if v > *m { v } else { *m };
        }
    }
    let mut max = f32::NEG_INFINITY;
    for &v in lanes.iter().chain(tail) {
        max = if v > max { v } else { max };
    }
    if max == 0.0 {
        return row
            .iter()
            .fold(f32::NEG_INFINITY, |m, &v| if v > m { v } else { m });
    }
    max
}

/// One row of Eq. 6 with the threshold as [`f32_ceil`] gives it (the
/// f32 bound that decides every f32 gradient as the f64 comparison with
/// MGT does): the fast path of [`symbol_map`], in f32 so that it vectorizes.
pub fn symbol_row(gradient: &[f32], laplacian: &[f32], threshold: f32, out: &mut [u8]) {
    // Branch-free (edges in noisy images make branches unpredictable):
    // 128 where flat, else 255 on the bright side and 0 on the dark one.
    for ((o, &rho), &lap) in out.iter_mut().zip(gradient).zip(laplacian) {
        let flat = rho < threshold;
        let bright = lap >= 0.0;
        *o = u8::from(flat) * 128 + u8::from(!flat & bright) * 255;
    }
}

/// Eq. 6: the pixel-symbol map for a threshold `mgt`, compared in f64: the
/// plain definition, the reference [`symbol_row`] is tested against.
pub fn symbol_map(gradient: &ImageView<'_, f32>, laplacian: &ImageView<'_, f32>, mgt: f64, out: &mut [u8]) {
    let w = gradient.width();
    for y in 0..gradient.height() {
        let (g, l) = (gradient.row(y), laplacian.row(y));
        for ((o, &rho), &lap) in out[y * w..(y + 1) * w].iter_mut().zip(g).zip(l) {
            *o = if f64::from(rho) < mgt {
                128
            } else if lap >= 0.0 {
                255
            } else {
                0
            };
        }
    }
}

fn gray_f32<'a>(ctx: &RunContext<'a>, port: &str) -> Result<ImageView<'a, f32>, OpError> {
    match ctx.image(port)? {
        AnyImage::GrayF32(v) => Ok(v),
        other => Err(OpError::unsupported_format(port, other.format())),
    }
}

/// The `gradient` and `laplacian` inputs (`grayf32`, the same size).
fn gradient_and_laplacian<'a>(
    ctx: &RunContext<'a>,
) -> Result<(ImageView<'a, f32>, ImageView<'a, f32>), OpError> {
    let gradient = gray_f32(ctx, "gradient")?;
    let laplacian = gray_f32(ctx, "laplacian")?;
    let (w, h) = (gradient.width(), gradient.height());
    if (laplacian.width(), laplacian.height()) != (w, h) {
        return Err(OpError::invalid_input(format!(
            "gradient is {w}x{h} but laplacian is {}x{}",
            laplacian.width(),
            laplacian.height()
        )));
    }
    Ok((gradient, laplacian))
}

fn gray8<'a>(ctx: &RunContext<'a>, port: &str) -> Result<ImageView<'a, u8>, OpError> {
    match ctx.image(port)? {
        AnyImage::Gray8(v) => Ok(v),
        other => Err(OpError::unsupported_format(port, other.format())),
    }
}

/// The `symbol_map` operator (Eq. 6).
#[derive(Debug, Default)]
pub struct SymbolMap;

impl Operator for SymbolMap {
    type Params = SymbolMapParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "symbol_map",
            "The pixel-symbol map of Eq. 6 from the morphological gradient and Laplacian",
        )
        .description(
            "m = 128 where rho < MGT (no edge); 255 where rho >= MGT and Lambda >= 0 (bright side of an \
                 edge); 0 where rho >= MGT and Lambda < 0 (dark side). The threshold MGT is given as an \
                 absolute value, a fraction of the largest gradient (MGT = f * max rho, the paper's choice), \
                 or the mean gradient (Fig. 7a); the value used is output as `mgt`. Comparisons are made in \
                 f64 on the f32 inputs.",
        )
        .input(
            PortSpec::image("gradient", &[PixelFormat::GrayF32]).doc("Morphological gradient rho (Eq. 4)."),
        )
        .input(
            PortSpec::image("laplacian", &[PixelFormat::GrayF32])
                .doc("Morphological Laplacian Lambda (Eq. 5)."),
        )
        .output(
            PortSpec::image("image", &[PixelFormat::Gray8])
                .same_size_as("gradient")
                .doc("The symbol map: 0, 128 or 255."),
        )
        .output(PortSpec::scalar("mgt").doc("The threshold MGT that was used."))
    }

    fn run(&self, ctx: &RunContext<'_>, params: &SymbolMapParams) -> Result<(), OpError> {
        let (gradient, laplacian) = gradient_and_laplacian(ctx)?;
        let (w, h) = (gradient.width(), gradient.height());
        let mgt = params.threshold.resolve(&gradient);
        let threshold = f32_ceil(mgt);
        let mut map = ctx.alloc_for_overwrite::<u8>("image", w, h)?;
        map.par_rows(ctx, |y, row| {
            symbol_row(gradient.row(y), laplacian.row(y), threshold, row)
        })?;
        ctx.set_scalar("mgt", mgt)
    }
}

param_enum! {
    /// How the three-level symbol map becomes a binary image (Section 4.2).
    pub enum Rule {
        /// The paper's literal reading: true where m ≥ MGT (the symbol value
        /// compared with the gradient threshold).
        Paper = "paper",
        /// True on edges: m ∈ {0, 255}, i.e. ρ ≥ MGT.
        Edges = "edges",
        /// True on the bright side of edges: m = 255.
        Bright = "bright",
        /// True on the dark side of edges: m = 0.
        Dark = "dark",
    }
}

params! {
    /// Parameters of `binarize_symbols`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct BinarizeSymbolsParams {
        /// Which symbols become true.
        pub rule: Rule = Rule::Edges,
    }
    fn check(&self, ctx: &CheckContext<'_>) -> Result<(), ParamError> {
        if self.rule == Rule::Paper && !ctx.is_connected("mgt") {
            return Err(ParamError::invalid(
                "rule",
                "rule \"paper\" compares with MGT: connect the `mgt` input",
            ));
        }
        Ok(())
    }
}

impl Rule {
    /// Binarizes one row of symbols: 255 where [`Rule::apply`] is true, 0
    /// elsewhere, one vectorizable comparison per rule (the paper's rule as
    /// `m >= k` with `k` the smallest symbol it accepts, found with
    /// `apply` itself, so the two agree by construction).
    pub fn apply_row(self, symbols: &[u8], mgt: f64, out: &mut [u8]) {
        let set = |o: &mut u8, t: bool| *o = u8::from(t).wrapping_neg();
        match self {
            Rule::Edges => out.iter_mut().zip(symbols).for_each(|(o, &m)| set(o, m != 128)),
            Rule::Bright => out.iter_mut().zip(symbols).for_each(|(o, &m)| set(o, m == 255)),
            Rule::Dark => out.iter_mut().zip(symbols).for_each(|(o, &m)| set(o, m == 0)),
            Rule::Paper => match (0..=255u8).find(|&m| self.apply(m, mgt)) {
                // f64::from(m) >= mgt is monotonic in m.
                Some(k) => out.iter_mut().zip(symbols).for_each(|(o, &m)| set(o, m >= k)),
                None => out.fill(0),
            },
        }
    }

    /// Whether symbol `m` is true under this rule.
    pub fn apply(self, m: u8, mgt: f64) -> bool {
        match self {
            Rule::Paper => f64::from(m) >= mgt,
            Rule::Edges => m != 128,
            Rule::Bright => m == 255,
            Rule::Dark => m == 0,
        }
    }
}

/// The `binarize_symbols` operator.
#[derive(Debug, Default)]
pub struct BinarizeSymbols;

impl Operator for BinarizeSymbols {
    type Params = BinarizeSymbolsParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new("binarize_symbols", "Binarizes a symbol map (Section 4.2) by one of several rules")
            .description(
                "The paper binarizes the symbol map \"with the same threshold MGT\", which can be read \
                 several ways. rule = \"paper\": true where m >= MGT (needs the `mgt` input); \"edges\": true \
                 where rho >= MGT (m is 0 or 255); \"bright\": m = 255; \"dark\": m = 0. Output: 255 true, 0 \
                 false. The default rule was chosen by measuring mean delta_p on real images with ground \
                 truth (docs/mgt-calibration.md).",
            )
            .input(PortSpec::image("symbols", &[PixelFormat::Gray8]).doc("A symbol map (0, 128, 255)."))
            .input(PortSpec::scalar("mgt").optional().doc("The threshold MGT; needed by rule \"paper\"."))
            .output(PortSpec::image("image", &[PixelFormat::Gray8]).same_size_as("symbols").doc("Binary image: 255 true, 0 false."))
    }

    fn run(&self, ctx: &RunContext<'_>, params: &BinarizeSymbolsParams) -> Result<(), OpError> {
        let symbols = gray8(ctx, "symbols")?;
        let rule = params.rule;
        // `BinarizeSymbolsParams::check` refuses rule "paper" without `mgt`.
        let mgt = if rule == Rule::Paper {
            ctx.scalar("mgt")?
        } else {
            0.0
        };
        let mut out = ctx.alloc_for_overwrite::<u8>("image", symbols.width(), symbols.height())?;
        out.par_rows(ctx, |y, row| rule.apply_row(symbols.row(y), mgt, row))
    }
}

/// Inner boundary of a binary mask: true pixels with at least one false
/// neighbour in the given connectivity (pixels outside the image are
/// ignored, so the image border is not a boundary). The plain definition,
/// pixel by pixel: the reference [`boundary_row`] is tested against.
pub fn inner_boundary(mask: &ImageView<'_, u8>, eight_connected: bool, out: &mut [u8]) {
    let (w, h) = (mask.width(), mask.height());
    for y in 0..h {
        for x in 0..w {
            let inside = mask.get(x, y) != 0;
            let mut edge = false;
            if inside {
                'n: for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        if (dx == 0 && dy == 0) || (!eight_connected && dx != 0 && dy != 0) {
                            continue;
                        }
                        let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                        if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                            continue;
                        }
                        if mask.get(nx as usize, ny as usize) == 0 {
                            edge = true;
                            break 'n;
                        }
                    }
                }
            }
            out[y * w + x] = if edge { 255 } else { 0 };
        }
    }
}

/// The `boundary` operator.
#[derive(Debug, Default)]
pub struct Boundary;

params! {
    /// Parameters of `boundary`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct BoundaryParams {
        /// Neighbours that count: 8 (square) or 4 (cross); 4 gives a thicker boundary.
        #[param(one_of(&[4, 8]))]
        pub connectivity: u8 = 8,
    }
}

impl Operator for Boundary {
    type Params = BoundaryParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new("boundary", "Inner boundary of a binary mask")
            .description(
                "True pixels of the mask (non-zero) that have a false neighbour: X minus its erosion by a \
                 3x3 square (connectivity 8, the default) or by a cross (connectivity 4). Pixels outside the \
                 image are ignored, as in erosion, so the image border is not a boundary. This is the ideal \
                 to compare an edge map with.",
            )
            .input(PortSpec::image("mask", &[PixelFormat::Gray8]).doc("Binary mask (non-zero = true)."))
            .output(
                PortSpec::image("image", &[PixelFormat::Gray8])
                    .same_size_as("mask")
                    .doc("Boundary: 255 on it, 0 elsewhere."),
            )
    }

    fn run(&self, ctx: &RunContext<'_>, params: &BoundaryParams) -> Result<(), OpError> {
        let mask = gray8(ctx, "mask")?;
        let eight = params.connectivity == 8;
        let mut out = ctx.alloc_for_overwrite::<u8>("image", mask.width(), mask.height())?;
        // Bands of rows, each with one scratch row for the vertical pass.
        let band_rows = (64 * 1024 / mask.width().max(1)).clamp(1, 256);
        mmpipe_plugin_api::parallel::for_each_band(ctx, &mut out, band_rows, |y0, band| {
            let mut column_min = vec![0u8; mask.width()];
            for y in 0..band.height() {
                boundary_row(&mask, y0 + y, eight, &mut column_min, band.row_mut(y));
            }
        })
    }
}

/// Row `y` of the inner boundary ([`inner_boundary`], the reference it is
/// tested against), written so that every loop vectorizes: a pixel is
/// interior when the minimum of its neighbourhood is non-zero, and rows or
/// columns outside the image are left out of the minimum. With
/// 8-connectivity the minimum of each window is taken in one pass from
/// the three rows; with 4-connectivity the vertical minimum goes to
/// `column_min` (scratch of the mask's width) first.
///
/// The loops are compiled twice, for the baseline target (16-byte vectors)
/// and for AVX2 (32-byte vectors, chosen at run time). With SSE2 alone and
/// two passes the operator cost 1.3–1.4 times a 3×3 erosion of the same
/// mask (4096², one thread); with both changes it costs about the same as
/// the erosion. Both builds compute the same integer expressions.
pub fn boundary_row(
    mask: &ImageView<'_, u8>,
    y: usize,
    eight_connected: bool,
    column_min: &mut [u8],
    out: &mut [u8],
) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        unsafe { boundary_row_avx2(mask, y, eight_connected, column_min, out) };
        return;
    }
    boundary_row_in(mask, y, eight_connected, column_min, out);
}

/// [`boundary_row`] compiled for AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn boundary_row_avx2(
    mask: &ImageView<'_, u8>,
    y: usize,
    eight_connected: bool,
    column_min: &mut [u8],
    out: &mut [u8],
) {
    boundary_row_in(mask, y, eight_connected, column_min, out);
}

/// The body of [`boundary_row`], inlined into each build.
#[inline(always)]
fn boundary_row_in(
    mask: &ImageView<'_, u8>,
    y: usize,
    eight_connected: bool,
    column_min: &mut [u8],
    out: &mut [u8],
) {
    let w = mask.width();
    let here = mask.row(y);
    let above = if y > 0 { mask.row(y - 1) } else { here };
    let below = if y + 1 < mask.height() {
        mask.row(y + 1)
    } else {
        here
    };
    let pick = |c: u8, least: u8| u8::from((c != 0) & (least == 0)).wrapping_neg();
    let column = |i: usize| above[i].min(here[i]).min(below[i]);
    if w == 1 {
        out[0] = pick(here[0], column(0));
        return;
    }
    if eight_connected {
        // One pass: each window's minimum from its three columns, read
        // straight from the three rows (unaligned loads from L1 cost less
        // than storing column minima and reading them back). Zipped slices
        // rather than indices, so that no bound is checked in the loop and
        // it vectorizes.
        let n = w - 2;
        let columns = |s: usize| {
            above[s..s + n]
                .iter()
                .zip(&here[s..s + n])
                .zip(&below[s..s + n])
                .map(|((&a, &c), &b)| a.min(c).min(b))
        };
        let inner = out[1..w - 1]
            .iter_mut()
            .zip(&here[1..w - 1])
            .zip(columns(0))
            .zip(columns(1).zip(columns(2)));
        for (((o, &c), left), (middle, right)) in inner {
            *o = pick(c, left.min(middle).min(right));
        }
        out[0] = pick(here[0], column(0).min(column(1)));
        out[w - 1] = pick(here[w - 1], column(w - 1).min(column(w - 2)));
        return;
    }
    // 4-connectivity: only the pixels straight above and below join the
    // row's own horizontal neighbours.
    for (((m, &a), &c), &b) in column_min.iter_mut().zip(above).zip(here).zip(below) {
        *m = a.min(c).min(b);
    }
    let horizontal: &[u8] = here;
    let vertical: &[u8] = column_min;
    out[0] = pick(here[0], vertical[0].min(horizontal[1]));
    // Zipped slices rather than indices, so that no bound is checked in
    // the loop and it vectorizes.
    let inner = out[1..w - 1]
        .iter_mut()
        .zip(&here[1..w - 1])
        .zip(&vertical[1..w - 1])
        .zip(horizontal[..w - 2].iter().zip(&horizontal[2..]));
    for (((o, &c), &v), (&left, &right)) in inner {
        *o = pick(c, v.min(left).min(right));
    }
    out[w - 1] = pick(here[w - 1], vertical[w - 1].min(horizontal[w - 2]));
}

params! {
    /// Parameters of `zero_crossings`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct ZeroCrossingsParams {
        /// The gradient a crossing must reach: as symbol_map's MGT.
        pub threshold: Threshold = Threshold::FractionOfMax(0.3),
    }
}

/// `zero_crossings`: the edges of the symbol map's own definition — where
/// the morphological Laplacian changes sign — kept where the gradient is
/// strong.
#[derive(Debug, Default)]
pub struct ZeroCrossings;

impl Operator for ZeroCrossings {
    type Params = ZeroCrossingsParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "zero_crossings",
            "Edges where the morphological Laplacian changes sign and the gradient is at least MGT",
        )
        .description(
            "The edge definition the symbol map was made for (Section 4.1): across an edge the \
             morphological Laplacian (Eq. 5) goes from positive on the dark side to negative on the \
             bright side. A pixel p is an edge when rho(p) >= MGT and, for its right or lower \
             neighbour q, Lambda(p) and Lambda(q) have strictly opposite signs (or Lambda(p) = 0 with \
             opposite non-zero signs on its two sides along that axis) and p is the one of the pair \
             closer to zero (|Lambda(p)| <= |Lambda(q)|; the other pixel of the pair is marked when it \
             is closer). Each crossing is thus marked on one pixel, so the edges are one to two pixels \
             wide, not the two to three of the thresholded gradient. MGT is given as in symbol_map.",
        )
        .input(PortSpec::image("gradient", &[PixelFormat::GrayF32]).doc("Morphological gradient rho (Eq. 4)"))
        .input(
            PortSpec::image("laplacian", &[PixelFormat::GrayF32])
                .doc("Morphological Laplacian Lambda (Eq. 5), same size"),
        )
        .output(
            PortSpec::image("image", &[PixelFormat::Gray8])
                .same_size_as("gradient")
                .doc("Edges: 255 on them, 0 elsewhere"),
        )
        .output(PortSpec::scalar("mgt").doc("The gradient threshold MGT used"))
    }

    fn run(&self, ctx: &RunContext<'_>, params: &ZeroCrossingsParams) -> Result<(), OpError> {
        let (gradient, laplacian) = gradient_and_laplacian(ctx)?;
        let (w, h) = (gradient.width(), gradient.height());
        let mgt = params.threshold.resolve(&gradient);
        let edges = zero_crossings(&gradient, &laplacian, mgt);
        let mut out = ctx.alloc_for_overwrite::<u8>("image", w, h)?;
        for y in 0..h {
            for (o, &e) in out.row_mut(y).iter_mut().zip(&edges[y * w..(y + 1) * w]) {
                *o = if e { 255 } else { 0 };
            }
        }
        ctx.set_scalar("mgt", mgt)
    }
}

/// The zero crossings of `laplacian` where `gradient >= mgt` (in f64),
/// row-major (see [`ZeroCrossings`]).
pub fn zero_crossings(gradient: &ImageView<'_, f32>, laplacian: &ImageView<'_, f32>, mgt: f64) -> Vec<bool> {
    let (w, h) = (gradient.width(), gradient.height());
    let mut edge = vec![false; w * h];
    let lap = |x: usize, y: usize| laplacian.get(x, y);
    let opposite = |a: f32, b: f32| (a > 0.0 && b < 0.0) || (a < 0.0 && b > 0.0);
    let mut mark = |x: usize, y: usize| edge[y * w + x] = true;
    for y in 0..h {
        for x in 0..w {
            let a = lap(x, y);
            for (nx, ny) in [(x + 1, y), (x, y + 1)] {
                if nx >= w || ny >= h {
                    continue;
                }
                let b = lap(nx, ny);
                if opposite(a, b) {
                    if a.abs() <= b.abs() {
                        mark(x, y);
                    } else {
                        mark(nx, ny);
                    }
                } else if a == 0.0 {
                    // An exact zero between opposite signs along this axis.
                    let before = if nx > x {
                        (x > 0).then(|| lap(x - 1, y))
                    } else {
                        (y > 0).then(|| lap(x, y - 1))
                    };
                    if before.is_some_and(|c| opposite(c, b)) {
                        mark(x, y);
                    }
                }
            }
        }
    }
    for (i, e) in edge.iter_mut().enumerate() {
        if *e && f64::from(gradient.get(i % w, i / w)) < mgt {
            *e = false;
        }
    }
    edge
}

mmpipe_plugin_api::export_plugin! {
    name: "segmentation",
    version: env!("CARGO_PKG_VERSION"),
    operators: [SymbolMap, BinarizeSymbols, Boundary, ZeroCrossings],
    unmangled_entry_unless: "linked",
}

#[cfg(test)]
mod tests;
