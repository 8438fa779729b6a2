//! # mmpipe-thinning
//!
//! Binary thinning to curves one pixel wide, with the exact semantics of
//! scikit-image, so that a flow ported from Python gives the same pixels:
//!
//! | operator | algorithm | equal to |
//! |---|---|---|
//! | `thin` | Guo and Hall 1989, two parallel sub-iterations | `skimage.morphology.thin` (MATLAB's `bwmorph('thin')`) |
//! | `skeletonize` | Zhang and Suen 1984 as scikit-image tabulates it | `skimage.morphology.skeletonize` (2-D, `method="zhang"`) |
//!
//! Both decide each sub-iteration from the image as it was when the
//! sub-iteration began (parallel thinning) through a 256-entry table
//! indexed by the 8 neighbours, and both treat the outside of the image as
//! background. Why tables, and why these ones:
//!
//! * `thin`'s tables are built here from Guo and Hall's conditions G1, G2,
//!   G3 and G3′ ([`guo_hall_tables`]), in scikit-image's neighbour order;
//!   a test holds them to the conditions evaluated directly.
//! * scikit-image's `skeletonize` does not use the textbook Zhang–Suen
//!   conditions: its table differs from them at 25 neighbourhoods (its
//!   provenance is undocumented; scikit-image issue #6175). To give the
//!   same pixels, [`zhang_table`] is the textbook table with those 25
//!   entries set to scikit-image's values, and a test checks that each
//!   replaced entry's textbook value is the one recorded for it.
//!
//! `dev/bench/thinning_skimage.py` compares both operators with
//! scikit-image on the shared images. Results are gray8 0/255; an input
//! pixel is true when it is non-zero (NaN counts as true, as in NumPy's
//! conversion to bool).
#![forbid(unsafe_code)]

use mmpipe_plugin_api::{
    params, AnyImage, ImageView, OpError, OpSchema, Operator, Pixel, PixelFormat, PortSpec, RunContext,
};

/// Guo and Hall's deletion tables for the two sub-iterations, indexed by
/// the neighbour code `x1 + 2·x2 + … + 128·x8` with x1..x8 = E, NE, N, NW,
/// W, SW, S, SE (counter-clockwise from east, scikit-image's weights).
/// Entry `n` is true when a true pixel with neighbourhood `n` is deleted:
/// in the first sub-iteration when G1 ∧ G2 ∧ G3, in the second when
/// G1 ∧ G2 ∧ G3′, where (x9 = x1)
///
/// * G1: exactly one k ∈ 1..=4 has ¬x(2k−1) ∧ (x(2k) ∨ x(2k+1));
/// * G2: 2 ≤ min(N1, N2) ≤ 3, N1 = Σk x(2k−1) ∨ x(2k),
///   N2 = Σk x(2k) ∨ x(2k+1);
/// * G3: ¬((x2 ∨ x3 ∨ ¬x8) ∧ x1); G3′: ¬((x6 ∨ x7 ∨ ¬x4) ∧ x5).
pub fn guo_hall_tables() -> ([bool; 256], [bool; 256]) {
    let mut first = [false; 256];
    let mut second = [false; 256];
    for n in 0..256usize {
        let x = |i: usize| (n >> ((i - 1) % 8)) & 1 == 1;
        let g1 = (1..=4)
            .filter(|&k| !x(2 * k - 1) && (x(2 * k) || x(2 * k + 1)))
            .count()
            == 1;
        let n1 = (1..=4).filter(|&k| x(2 * k - 1) || x(2 * k)).count();
        let n2 = (1..=4).filter(|&k| x(2 * k) || x(2 * k + 1)).count();
        let g2 = (2..=3).contains(&n1.min(n2));
        let g3 = !((x(2) || x(3) || !x(8)) && x(1));
        let g3p = !((x(6) || x(7) || !x(4)) && x(5));
        first[n] = g1 && g2 && g3;
        second[n] = g1 && g2 && g3p;
    }
    (first, second)
}

/// The entries where scikit-image's Zhang–Suen table differs from the
/// textbook conditions: (code, scikit-image's value, textbook value).
/// Values: 0 keep, 1 delete in the first pass, 2 in the second, 3 in both.
pub const SKIMAGE_ZHANG_DIFFERENCES: [(usize, u8, u8); 25] = [
    (3, 1, 3),
    (6, 1, 3),
    (10, 3, 0),
    (11, 1, 0),
    (12, 1, 3),
    (14, 1, 3),
    (24, 2, 3),
    (26, 2, 0),
    (40, 3, 0),
    (48, 0, 3),
    (56, 2, 3),
    (96, 2, 3),
    (104, 2, 0),
    (108, 2, 0),
    (129, 0, 3),
    (130, 3, 0),
    (131, 1, 3),
    (134, 1, 0),
    (160, 3, 0),
    (161, 1, 0),
    (176, 2, 0),
    (192, 2, 3),
    (194, 1, 0),
    (198, 1, 0),
    (224, 2, 3),
];

/// The textbook Zhang–Suen table, indexed by the code `NW + 2·N + 4·NE +
/// 8·E + 16·SE + 32·S + 64·SW + 128·W` (clockwise from north-west,
/// scikit-image's weights). With P2..P9 = N, NE, E, SE, S, SW, W, NW, a
/// true pixel is deleted when 2 ≤ B ≤ 6 (B the true neighbours) and A = 1
/// (A the 0→1 transitions around P2..P9, P2), and in the first pass also
/// P2·P4·P6 = 0 and P4·P6·P8 = 0, in the second P2·P4·P8 = 0 and
/// P2·P6·P8 = 0.
pub fn textbook_zhang_table() -> [u8; 256] {
    let mut table = [0u8; 256];
    for (code, entry) in table.iter_mut().enumerate() {
        // Bit of each neighbour in the code.
        let (nw, n, ne, e, se, s, sw, w) = (0, 1, 2, 3, 4, 5, 6, 7);
        let p = |bit: usize| (code >> bit) & 1 == 1;
        let ring = [n, ne, e, se, s, sw, w, nw];
        let b = ring.iter().filter(|&&bit| p(bit)).count();
        let a = (0..8).filter(|&i| !p(ring[i]) && p(ring[(i + 1) % 8])).count();
        if !(2..=6).contains(&b) || a != 1 {
            continue;
        }
        let (p2, p4, p6, p8) = (p(n), p(e), p(s), p(w));
        // P2·P4·P6 = 0 and P4·P6·P8 = 0; P2·P4·P8 = 0 and P2·P6·P8 = 0.
        let first = !(p4 && p6 && (p2 || p8));
        let second = !(p2 && p8 && (p4 || p6));
        *entry = u8::from(first) | (u8::from(second) << 1);
    }
    table
}

/// scikit-image's Zhang–Suen table: the textbook one with
/// [`SKIMAGE_ZHANG_DIFFERENCES`] applied.
pub fn zhang_table() -> [u8; 256] {
    let mut table = textbook_zhang_table();
    for (code, skimage, _) in SKIMAGE_ZHANG_DIFFERENCES {
        table[code] = skimage;
    }
    table
}

/// A binary image padded by one false pixel on every side: row-major, row
/// length `width + 2`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Padded {
    width: usize,
    height: usize,
    cells: Vec<u8>,
}

impl Padded {
    /// From a predicate over the pixels.
    pub fn from_fn(width: usize, height: usize, on: impl Fn(usize, usize) -> bool) -> Self {
        let pw = width + 2;
        let mut cells = vec![0u8; pw * (height + 2)];
        for y in 0..height {
            for x in 0..width {
                cells[(y + 1) * pw + x + 1] = u8::from(on(x, y));
            }
        }
        Padded { width, height, cells }
    }

    /// Whether pixel (x, y) is true.
    pub fn get(&self, x: usize, y: usize) -> bool {
        self.cells[(y + 1) * (self.width + 2) + x + 1] != 0
    }

    /// Number of true pixels.
    pub fn count(&self) -> usize {
        self.cells.iter().filter(|&&c| c != 0).count()
    }

    /// Indices (in the padded grid) of the image's pixels, row by row.
    fn interior(&self) -> impl Iterator<Item = usize> + '_ {
        let pw = self.width + 2;
        (1..=self.height).flat_map(move |y| y * pw + 1..y * pw + 1 + self.width)
    }

    /// The neighbour code of padded index `i` with one weight per
    /// neighbour, given in the order NW, N, NE, W, E, SW, S, SE.
    #[inline]
    fn code(&self, i: usize, weights: [u8; 8]) -> usize {
        let pw = self.width + 2;
        let c = &self.cells;
        let at = [
            i - pw - 1,
            i - pw,
            i - pw + 1,
            i - 1,
            i + 1,
            i + pw - 1,
            i + pw,
            i + pw + 1,
        ];
        let mut code = 0usize;
        for (k, &j) in at.iter().enumerate() {
            code += usize::from(c[j]) * usize::from(weights[k]);
        }
        code
    }

    /// One parallel sub-iteration: every true pixel whose code (from the
    /// image as it is now) `delete` accepts becomes false. Returns how many.
    fn sub_iteration(&mut self, weights: [u8; 8], delete: impl Fn(usize) -> bool) -> usize {
        let doomed: Vec<usize> = self
            .interior()
            .filter(|&i| self.cells[i] != 0 && delete(self.code(i, weights)))
            .collect();
        for &i in &doomed {
            self.cells[i] = 0;
        }
        doomed.len()
    }
}

/// scikit-image's `thin` weights, in [`Padded::code`]'s order
/// (NW, N, NE, W, E, SW, S, SE): E=1, NE=2, N=4, NW=8, W=16, SW=32, S=64, SE=128.
const GUO_HALL_WEIGHTS: [u8; 8] = [8, 4, 2, 16, 1, 32, 64, 128];

/// scikit-image's `skeletonize` weights, in [`Padded::code`]'s order:
/// NW=1, N=2, NE=4, E=8, SE=16, S=32, SW=64, W=128.
const ZHANG_WEIGHTS: [u8; 8] = [1, 2, 4, 128, 8, 64, 32, 16];

/// Guo–Hall thinning until a full iteration (both sub-iterations) leaves
/// the number of true pixels unchanged, or `max_iterations` iterations
/// (0 = no limit), as `skimage.morphology.thin`.
pub fn thin(img: &mut Padded, max_iterations: u32) {
    let (first, second) = guo_hall_tables();
    let mut iterations = 0u32;
    loop {
        if max_iterations != 0 && iterations >= max_iterations {
            return;
        }
        let removed = img.sub_iteration(GUO_HALL_WEIGHTS, |n| first[n])
            + img.sub_iteration(GUO_HALL_WEIGHTS, |n| second[n]);
        iterations += 1;
        if removed == 0 {
            return;
        }
    }
}

/// Zhang–Suen skeletonization with scikit-image's table, repeated while
/// a pass removes anything, as `skimage.morphology.skeletonize`.
pub fn skeletonize(img: &mut Padded) {
    let table = zhang_table();
    loop {
        let removed = img.sub_iteration(ZHANG_WEIGHTS, |n| table[n] & 1 != 0)
            + img.sub_iteration(ZHANG_WEIGHTS, |n| table[n] & 2 != 0);
        if removed == 0 {
            return;
        }
    }
}

/// The true pixels of the input image (non-zero; NaN is true).
fn read(ctx: &RunContext<'_>) -> Result<Padded, OpError> {
    fn on<T: Pixel>(v: ImageView<'_, T>) -> Padded {
        let zero = T::default();
        // `!=` so that NaN (which equals nothing) counts as true.
        Padded::from_fn(v.width(), v.height(), |x, y| v.get(x, y) != zero)
    }
    Ok(match ctx.image("image")? {
        AnyImage::Gray8(v) => on(v),
        AnyImage::Gray16(v) => on(v),
        AnyImage::GrayF32(v) => on(v),
    })
}

fn write(ctx: &RunContext<'_>, img: &Padded) -> Result<(), OpError> {
    let mut out = ctx.alloc_for_overwrite::<u8>("image", img.width, img.height)?;
    for y in 0..img.height {
        for (x, o) in out.row_mut(y).iter_mut().enumerate() {
            *o = if img.get(x, y) { 255 } else { 0 };
        }
    }
    Ok(())
}

fn schema(name: &str, summary: &str, description: &str) -> OpSchema {
    OpSchema::new(name, summary)
        .description(&format!(
            "{description} Each sub-iteration decides from the image as it was when the \
             sub-iteration began; pixels outside the image are background."
        ))
        .input(
            PortSpec::image("image", &PixelFormat::ALL)
                .doc("Binary image: non-zero = true (gray8, gray16 or grayf32; NaN is true)"),
        )
        .output(
            PortSpec::image("image", &[PixelFormat::Gray8])
                .same_size_as("image")
                .doc("The thinned image: 255 on the curves, 0 elsewhere"),
        )
}

params! {
    /// Parameters of `thin`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct ThinParams {
        /// Iterations at most (each two sub-iterations); 0 = until nothing changes (skimage's
        /// max_num_iter = None)
        pub max_iterations: u32 = 0,
    }
}

/// `thin`: Guo–Hall thinning.
#[derive(Debug, Clone, Copy, Default)]
pub struct Thin;

impl Operator for Thin {
    type Params = ThinParams;

    fn schema(&self) -> OpSchema {
        schema(
            "thin",
            "Thin a binary image to curves one pixel wide (Guo-Hall, as skimage.morphology.thin)",
            "Guo and Hall's parallel thinning (1989), two sub-iterations per iteration, until an \
             iteration leaves the number of true pixels unchanged or `max_iterations` is reached: \
             the same pixels as skimage.morphology.thin and MATLAB's bwmorph('thin'). Curves stay \
             8-connected and objects keep their topology.",
        )
    }

    fn run(&self, ctx: &RunContext<'_>, p: &ThinParams) -> Result<(), OpError> {
        let mut img = read(ctx)?;
        thin(&mut img, p.max_iterations);
        write(ctx, &img)
    }
}

/// `skeletonize`: Zhang–Suen skeletonization as scikit-image computes it.
#[derive(Debug, Clone, Copy, Default)]
pub struct Skeletonize;

impl Operator for Skeletonize {
    type Params = ();

    fn schema(&self) -> OpSchema {
        schema(
            "skeletonize",
            "Skeleton of a binary image, one pixel wide (Zhang-Suen, as skimage.morphology.skeletonize)",
            "Zhang and Suen's two-pass parallel thinning (1984) with scikit-image's 256-entry \
             deletion table, repeated while a pass removes a pixel: the same pixels as \
             skimage.morphology.skeletonize on 2-D images (its default, method='zhang'). That table \
             differs from the paper's conditions at 25 neighbourhoods (scikit-image issue #6175); \
             scikit-image's behaviour is the one reproduced.",
        )
    }

    fn run(&self, ctx: &RunContext<'_>, _: &()) -> Result<(), OpError> {
        let mut img = read(ctx)?;
        skeletonize(&mut img);
        write(ctx, &img)
    }
}

mmpipe_plugin_api::export_plugin! {
    name: "thinning",
    version: env!("CARGO_PKG_VERSION"),
    operators: [Thin, Skeletonize],
    unmangled_entry_unless: "linked",
}

#[cfg(test)]
mod tests;
