//! Horizontal window extrema of 8-bit rows in registers (AVX2): the
//! horizontal pass of `u8` rectangles from 5 to 63 pixels wide.
//!
//! The slice passes of [`super::super::Horizontal`] (quadrupling: windows of
//! 4, then 16 pixels, then 2 to 4 overlapping windows) load every input
//! byte 4 times per pass from unaligned addresses, half of which straddle a
//! cache line, and store each level; on a 4096-pixel row they are bound by
//! loads. Here the same levels are built from one load per 16 bytes: the
//! shifted copies of a vector come from `vpalignr` with the next vector of
//! the same row, and every level stays in registers. A 256-bit register
//! holds two independent 16-byte segments, one from each half of the row,
//! because `vpalignr` shifts within 128-bit lanes: no cross-lane shuffle is
//! needed. Measured on a 4096-pixel row: k = 31 534 → 230 ns, k = 15
//! 280 → 193 ns (1 thread).
//!
//! With `s` the span of the top level (4 for k ≤ 16, else 16), the k-window
//! at `x` is the extremum of the top-level windows at `x, x + s, …,
//! x + (c − 2)·s` and `x + k − s`, `c = ⌈k / s⌉`: the same cover as the
//! slice passes use, so results are identical, which the tests check
//! against a direct window.

use std::arch::x86_64::{
    __m128i, __m256i, _mm256_alignr_epi8, _mm256_loadu2_m128i, _mm256_max_epu8, _mm256_min_epu8,
    _mm256_storeu2_m128i,
};

/// Bytes past `dst.len()` that [`window`] may read from the padded row
/// (their values never reach an output).
pub(crate) const SLACK: usize = 80;

/// The widest window handled here.
#[cfg(test)]
pub(crate) const MAX_K: usize = 63;

/// `dst[x] = O over padded[x .. x + k]` for every `x < dst.len()`, `O` the
/// minimum if `is_min`, else the maximum; `false` (nothing written) unless
/// `k` is odd and in `5..=63` and the row has at least 32 pixels.
///
/// # Panics
/// If `padded` is shorter than `dst.len() + max(k − 1, SLACK)`.
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn window(is_min: bool, padded: &[u8], k: usize, dst: &mut [u8]) -> bool {
    let w = dst.len();
    let Some(lanes) = (if is_min {
        kernel::<true>(k)
    } else {
        kernel::<false>(k)
    }) else {
        return false;
    };
    if w < 32 {
        return false;
    }
    assert!(padded.len() >= w + (k - 1).max(SLACK), "padded row too short");
    let n = w / 32;
    // SAFETY: `lanes(p, d, n)` reads `p[0 .. 32 n + 80]` and writes
    // `d[0 .. 32 n]` (see `lanes`). First call: `32 n ≤ w`, and `padded`
    // holds `w + SLACK = w + 80` bytes. Second call (the last `w mod 32`
    // pixels, recomputing up to 31 before them): `p = padded + w − 32`,
    // `n = 1`, so it reads up to `padded[w + 80]` and writes `dst[w − 32 ..
    // w]`. AVX2 is the caller's guarantee.
    unsafe {
        lanes(padded.as_ptr(), dst.as_mut_ptr(), n);
        if w % 32 != 0 {
            lanes(padded.as_ptr().add(w - 32), dst.as_mut_ptr().add(w - 32), 1);
        }
    }
    true
}

/// The kernel of one window width, or `None`.
type Lanes = unsafe fn(*const u8, *mut u8, usize);

/// The window widths with a kernel, each with `(LV, C, R)`: `LV` levels
/// (windows of 4, then of 16 for k > 16), so the top level spans
/// `s = 4` or 16; `C = ⌈k / s⌉` top-level windows per output; the last at
/// offset `d = k − s`, taken with a byte shift of `R = d mod 16` (and
/// `⌊d / 16⌋ = C − 2` whole vectors for two levels). [`params`] is the rule;
/// a test checks every entry against it. Passes each entry to `$then`.
macro_rules! kernel_table {
    ($then:ident) => {
        $then! {
            5 => (1, 2, 1), 7 => (1, 2, 3), 9 => (1, 3, 5), 11 => (1, 3, 7),
            13 => (1, 4, 9), 15 => (1, 4, 11),
            17 => (2, 2, 1), 19 => (2, 2, 3), 21 => (2, 2, 5), 23 => (2, 2, 7),
            25 => (2, 2, 9), 27 => (2, 2, 11), 29 => (2, 2, 13), 31 => (2, 2, 15),
            33 => (2, 3, 1), 35 => (2, 3, 3), 37 => (2, 3, 5), 39 => (2, 3, 7),
            41 => (2, 3, 9), 43 => (2, 3, 11), 45 => (2, 3, 13), 47 => (2, 3, 15),
            49 => (2, 4, 1), 51 => (2, 4, 3), 53 => (2, 4, 5), 55 => (2, 4, 7),
            57 => (2, 4, 9), 59 => (2, 4, 11), 61 => (2, 4, 13), 63 => (2, 4, 15),
        }
    };
}

/// The kernel for window width `k`, or `None`.
fn kernel<const MIN: bool>(k: usize) -> Option<Lanes> {
    macro_rules! pick {
        ($($k:literal => ($lv:literal, $c:literal, $r:literal)),* $(,)?) => {
            match k {
                $($k => Some(lanes::<MIN, $lv, $c, $r> as Lanes),)*
                _ => None,
            }
        };
    }
    kernel_table!(pick)
}

/// `(LV, C, R)` of the table entry for `k`, if any (tests).
#[cfg(test)]
pub(crate) fn table_entry(k: usize) -> Option<(usize, usize, usize)> {
    macro_rules! entry {
        ($($k:literal => ($lv:literal, $c:literal, $r:literal)),* $(,)?) => {
            match k {
                $($k => Some(($lv, $c, $r)),)*
                _ => None,
            }
        };
    }
    kernel_table!(entry)
}

/// `(LV, C, R)` for window width `k` by the rule (tests).
#[cfg(test)]
pub(crate) fn params(k: usize) -> (usize, usize, usize) {
    let (lv, s) = if k <= 16 { (1, 4) } else { (2, 16) };
    (lv, k.div_ceil(s), (k - s) % 16)
}

#[inline(always)]
fn op<const MIN: bool>(a: __m256i, b: __m256i) -> __m256i {
    // SAFETY: only inlined into `lanes`, which has AVX2 enabled.
    unsafe {
        if MIN {
            _mm256_min_epu8(a, b)
        } else {
            _mm256_max_epu8(a, b)
        }
    }
}

/// 16 bytes at `p` in the low lane, 16 bytes at `p + half` in the high.
#[inline(always)]
unsafe fn load2(p: *const u8, half: usize) -> __m256i {
    // SAFETY: the caller keeps both 16-byte ranges inside the padded row.
    unsafe { _mm256_loadu2_m128i(p.add(half) as *const __m128i, p as *const __m128i) }
}

/// Windows of 4 from windows of 1: `v[i], v[i+1], v[i+2], v[i+3]` per
/// lane, the shifted ones continuing into `next`.
#[inline(always)]
fn span4<const MIN: bool>(v: __m256i, next: __m256i) -> __m256i {
    // SAFETY: only inlined into `lanes` (AVX2); register-only.
    let (s1, s2, s3) = unsafe {
        (
            _mm256_alignr_epi8::<1>(next, v),
            _mm256_alignr_epi8::<2>(next, v),
            _mm256_alignr_epi8::<3>(next, v),
        )
    };
    op::<MIN>(op::<MIN>(v, s1), op::<MIN>(s2, s3))
}

/// Windows of 16 from windows of 4 (shifts 4, 8, 12).
#[inline(always)]
fn span16<const MIN: bool>(v: __m256i, next: __m256i) -> __m256i {
    // SAFETY: only inlined into `lanes` (AVX2); register-only.
    let (s4, s8, s12) = unsafe {
        (
            _mm256_alignr_epi8::<4>(next, v),
            _mm256_alignr_epi8::<8>(next, v),
            _mm256_alignr_epi8::<12>(next, v),
        )
    };
    op::<MIN>(op::<MIN>(v, s4), op::<MIN>(s8, s12))
}

/// Writes `d[0 .. 32 n]`: the low lanes produce outputs `0 .. 16 n`, the
/// high lanes `16 n .. 32 n`, 16 per lane per step.
///
/// The top level is kept for four consecutive steps in `t0 ..= t3`; step
/// `i` reads `q + 2` of them (`q = C − 2` whole vectors from the first
/// window to the last for two levels, else 0), so `t3` holds step
/// `i + q + 1` and the step itself is `t[2 − q]`. Each [`Pipeline::push`]
/// takes the next 16 input bytes per lane and makes one new top-level
/// vector; only the last input and level-1 vectors stay live besides `t`.
///
/// # Safety
/// AVX2; `p[0 .. 32 n + 16 (q + 2 + LV)]` readable (at most `32 n + 80`:
/// `q ≤ 2`, `LV ≤ 2`) and `d[0 .. 32 n]` writable.
#[target_feature(enable = "avx2")]
unsafe fn lanes<const MIN: bool, const LV: usize, const C: usize, const R: i32>(
    p: *const u8,
    d: *mut u8,
    n: usize,
) {
    let half = 16 * n;
    let q = if LV == 1 { 0 } else { C - 2 };
    // The input step that `t3` needs at output step 0.
    let ahead = q + 1 + LV;
    // Step `j` of the input: 16 bytes per lane.
    let load = |j: usize| {
        // SAFETY: reads `p[16 j ..][..16]` and `p[half + 16 j ..][..16]`;
        // the callers below pass `j ≤ n − 1 + ahead`, so the highest byte
        // read is `half + 16 (n + ahead) − 1 < 32 n + 16 (q + 1 + LV)`,
        // which the caller of `lanes` keeps readable.
        unsafe { load2(p.add(16 * j), half) }
    };
    let mut pipe = Pipeline::<MIN, LV>::new(load(0));
    for j in 1..=ahead {
        pipe.push(load(j));
    }
    for i in 0..n {
        let Pipeline { t0, t1, t2, t3, .. } = pipe;
        let mut out = op::<MIN>(t2, _mm256_alignr_epi8::<R>(t3, t2));
        if C >= 3 {
            out = op::<MIN>(
                out,
                if LV == 1 {
                    _mm256_alignr_epi8::<4>(t3, t2)
                } else {
                    t1
                },
            );
        }
        if C >= 4 {
            out = op::<MIN>(
                out,
                if LV == 1 {
                    _mm256_alignr_epi8::<8>(t3, t2)
                } else {
                    t0
                },
            );
        }
        // SAFETY: outputs `16 i ..` and `half + 16 i ..`, 16 bytes each,
        // lie in `d[0 .. 32 n]`.
        unsafe {
            _mm256_storeu2_m128i(
                d.add(half + 16 * i) as *mut __m128i,
                d.add(16 * i) as *mut __m128i,
                out,
            );
        }
        if i + 1 < n {
            pipe.push(load(i + 1 + ahead));
        }
    }
}

/// The register pipeline of [`lanes`]: the last input vector, the last
/// level-1 vector (windows of 4) and the last four top-level vectors.
#[derive(Clone, Copy)]
struct Pipeline<const MIN: bool, const LV: usize> {
    input: __m256i,
    level1: __m256i,
    t0: __m256i,
    t1: __m256i,
    t2: __m256i,
    t3: __m256i,
}

impl<const MIN: bool, const LV: usize> Pipeline<MIN, LV> {
    #[inline(always)]
    fn new(first: __m256i) -> Self {
        Pipeline {
            input: first,
            level1: first,
            t0: first,
            t1: first,
            t2: first,
            t3: first,
        }
    }

    /// Takes the next input vector: one new level-1 vector, and one new
    /// top-level vector (level 1 itself, or windows of 16 from the last two
    /// level-1 vectors). Before the pipeline is full the top vectors hold
    /// values no output reads.
    #[inline(always)]
    fn push(&mut self, next: __m256i) {
        let level1 = span4::<MIN>(self.input, next);
        let top = if LV == 1 {
            level1
        } else {
            span16::<MIN>(self.level1, level1)
        };
        self.input = next;
        self.level1 = level1;
        (self.t0, self.t1, self.t2, self.t3) = (self.t1, self.t2, self.t3, top);
    }
}
