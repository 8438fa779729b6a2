//! Horizontal window extrema of 8-bit rows in registers (AVX2): the
//! horizontal pass of `u8` rectangles from 5 to 63 pixels wide.
//!
//! The slice passes of the generic horizontal pass (quadrupling: windows
//! of 4, then 16 pixels, then 2 to 4 overlapping windows) load every input
//! byte 4 times per pass from unaligned addresses, half of which straddle a
//! cache line, and store each level; on a 4096-pixel row they are bound by
//! loads. Here the windows are built by doubling in registers from about
//! one load per 16 bytes and lane: level `j` (windows of `2^j`) is level `j − 1` combined
//! with itself shifted by `2^(j−1)` bytes, the shifted copy coming from
//! `vpalignr` with the next vector of the same level (a shift of 16 is the
//! next vector itself). A 256-bit register holds two independent 16-byte
//! segments, one from each half of the row, because `vpalignr` shifts
//! within 128-bit lanes: no cross-lane shuffle is needed. The k-window at
//! `x` is then the extremum of two windows of `s = 2^⌊log2 k⌋`, at `x` and
//! `x + k − s`. The levels double rather than quadruple as in the slice
//! passes: in registers, two doublings take two shifts and two combines
//! where one quadrupling takes three of each.
//!
//! The tests check every window width, on rows shorter than, equal to and
//! longer than the 32-pixel steps (with short and long tails), against a
//! direct window.

use std::arch::x86_64::{
    __m128i, __m256i, _mm256_alignr_epi8, _mm256_loadu2_m128i, _mm256_max_epu8, _mm256_min_epu8,
    _mm256_storeu2_m128i, _mm_prefetch, _MM_HINT_T0,
};

/// Bytes past `dst.len()` that [`window`] may read from the padded row
/// (their values never reach an output).
pub(crate) const SLACK: usize = 128;

// `lanes` reads up to `16 (M + Q + 1)` bytes past its outputs, and the
// table's deepest entry has `M = 5`, `Q = 1`.
const _: () = assert!(SLACK >= 16 * (5 + 1 + 1));

/// The widest window handled here.
#[cfg(test)]
pub(crate) const MAX_K: usize = 63;

/// `dst[x] = O over padded[x .. x + k]` for every `x < dst.len()`, `O` the
/// minimum if `is_min`, else the maximum; `false` (nothing written) unless
/// `k` is odd and in `5..=63` and the row has at least 32 pixels. Unless
/// null, `ahead` (the next output row) is prefetched while `dst` is
/// written; it is never read.
///
/// # Panics
/// If it has a kernel for `k` and the row, and `padded` is shorter than
/// `dst.len() + max(k − 1, SLACK)`.
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn window(is_min: bool, padded: &[u8], k: usize, dst: &mut [u8], ahead: *const u8) -> bool {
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
    // SAFETY: `lanes(p, d, n)` reads `p[0 .. 32 n + 112]` and writes
    // `d[0 .. 32 n]` (see `lanes`). First call: `32 n ≤ w`, and `padded`
    // holds `w + SLACK = w + 128` bytes. Second call (the last `w mod 32`
    // pixels, recomputing up to 31 before them): `p = padded + w − 32`,
    // `n = 1`, so it reads below `padded[w + 112]` and writes `dst[w − 32 ..
    // w]`. AVX2 is the caller's guarantee.
    unsafe {
        lanes(padded.as_ptr(), dst.as_mut_ptr(), n, ahead);
        if w % 32 != 0 {
            let tail_ahead = if ahead.is_null() {
                ahead
            } else {
                ahead.wrapping_add(w - 32)
            };
            lanes(
                padded.as_ptr().add(w - 32),
                dst.as_mut_ptr().add(w - 32),
                1,
                tail_ahead,
            );
        }
    }
    true
}

/// The kernel of one window width.
type Lanes = unsafe fn(*const u8, *mut u8, usize, *const u8);

/// The window widths with a kernel, each with `(M, Q, R)`: the two
/// windows per output span `s = 2^M` (the largest power of two ≤ k); the
/// second starts `d = k − s` bytes after the first, `Q = ⌊d / 16⌋` whole
/// vectors and a byte shift of `R = d mod 16`. [`params`] is the rule; a
/// test checks every entry against it. Passes the entries to `$then`.
macro_rules! kernel_table {
    ($then:ident) => {
        $then! {
            5 => (2, 0, 1), 7 => (2, 0, 3), 9 => (3, 0, 1), 11 => (3, 0, 3),
            13 => (3, 0, 5), 15 => (3, 0, 7),
            17 => (4, 0, 1), 19 => (4, 0, 3), 21 => (4, 0, 5), 23 => (4, 0, 7),
            25 => (4, 0, 9), 27 => (4, 0, 11), 29 => (4, 0, 13), 31 => (4, 0, 15),
            33 => (5, 0, 1), 35 => (5, 0, 3), 37 => (5, 0, 5), 39 => (5, 0, 7),
            41 => (5, 0, 9), 43 => (5, 0, 11), 45 => (5, 0, 13), 47 => (5, 0, 15),
            49 => (5, 1, 1), 51 => (5, 1, 3), 53 => (5, 1, 5), 55 => (5, 1, 7),
            57 => (5, 1, 9), 59 => (5, 1, 11), 61 => (5, 1, 13), 63 => (5, 1, 15),
        }
    };
}

/// The kernel for window width `k`, or `None`.
fn kernel<const MIN: bool>(k: usize) -> Option<Lanes> {
    macro_rules! pick {
        ($($k:literal => ($m:literal, $q:literal, $r:literal)),* $(,)?) => {
            match k {
                $($k => Some(lanes::<MIN, $m, $q, $r> as Lanes),)*
                _ => None,
            }
        };
    }
    kernel_table!(pick)
}

/// `(M, Q, R)` of the table entry for `k`, if any (tests).
#[cfg(test)]
pub(crate) fn table_entry(k: usize) -> Option<(usize, usize, usize)> {
    macro_rules! entry {
        ($($k:literal => ($m:literal, $q:literal, $r:literal)),* $(,)?) => {
            match k {
                $($k => Some(($m, $q, $r)),)*
                _ => None,
            }
        };
    }
    kernel_table!(entry)
}

/// `(M, Q, R)` for window width `k` by the rule (tests).
#[cfg(test)]
pub(crate) fn params(k: usize) -> (usize, usize, usize) {
    let m = k.ilog2() as usize;
    let d = k - (1 << m);
    (m, d / 16, d % 16)
}

// The helpers below carry `target_feature(enable = "avx2")`, so the
// compiler lets only AVX2 code (`lanes`) call them, and inlines them there.

/// The combine: minimum or maximum of 32 bytes.
#[target_feature(enable = "avx2")]
#[inline]
fn op<const MIN: bool>(a: __m256i, b: __m256i) -> __m256i {
    if MIN {
        _mm256_min_epu8(a, b)
    } else {
        _mm256_max_epu8(a, b)
    }
}

/// 16 bytes at `p` in the low lane, 16 bytes at `p + half` in the high.
///
/// # Safety
/// Both 16-byte ranges must be readable.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn load2(p: *const u8, half: usize) -> __m256i {
    // SAFETY: the caller keeps both 16-byte ranges readable.
    unsafe { _mm256_loadu2_m128i(p.add(half) as *const __m128i, p as *const __m128i) }
}

/// `v` combined with itself shifted by `S` bytes per lane (`S` < 16: the
/// shifted bytes continue into `next`, the following vector of the same
/// level; `S = 16`: `next` itself): windows of twice the span.
#[target_feature(enable = "avx2")]
#[inline]
fn double<const MIN: bool, const S: i32>(v: __m256i, next: __m256i) -> __m256i {
    if S == 16 {
        op::<MIN>(v, next)
    } else {
        op::<MIN>(v, _mm256_alignr_epi8::<S>(next, v))
    }
}

/// Writes `d[0 .. 32 n]`: the low lanes produce outputs `0 .. 16 n`, the
/// high lanes `16 n .. 32 n`, 16 per lane per step.
///
/// Level `j` lags the input by `j` steps (each doubling needs the next
/// vector of the level below); the top level `M` is kept for three
/// consecutive steps, so that output step `i` finds the window at `x` in
/// `top[1 − Q]` (step `i`) and the one at `x + d` from steps `i + Q` and
/// `i + Q + 1`.
///
/// Unless `ahead` is null, the cache lines of `ahead[0 .. 32 n]` (the next
/// output row) are prefetched while this row is written, one line per lane
/// every 4 steps: the stores of a row then find their lines in the cache
/// instead of waiting on memory for each. The prefetches are spread over
/// the row because prefetching the whole next row at once, before the row,
/// helps much less.
///
/// # Safety
/// AVX2; `p[0 .. 32 n + 16 (M + Q + 1)]` readable (at most `32 n + 112`:
/// `M ≤ 5`, `Q ≤ 1`) and `d[0 .. 32 n]` writable. `ahead` may be anything:
/// it is only prefetched, never read.
#[target_feature(enable = "avx2")]
unsafe fn lanes<const MIN: bool, const M: usize, const Q: usize, const R: i32>(
    p: *const u8,
    d: *mut u8,
    n: usize,
    ahead: *const u8,
) {
    let half = 16 * n;
    // The input step that the newest top vector needs at output step 0.
    let lead = M + Q + 1;
    // Step `j` of the input: 16 bytes per lane.
    let load = |j: usize| {
        // SAFETY: reads `p[16 j ..][..16]` and `p[half + 16 j ..][..16]`;
        // the callers below pass `j ≤ n − 1 + lead`, so the highest byte
        // read is `half + 16 (n + lead) − 1 < 32 n + 16 (M + Q + 1)`,
        // which the caller of `lanes` keeps readable.
        unsafe { load2(p.add(16 * j), half) }
    };
    let mut pipe = Pipeline::<MIN, M>::new(load(0));
    for j in 1..=lead {
        pipe.push(load(j));
    }
    for i in 0..n {
        if i % 4 == 0 && !ahead.is_null() {
            prefetch(ahead.wrapping_add(16 * i));
            prefetch(ahead.wrapping_add(half + 16 * i));
        }
        let [_, at_q, after_q] = pipe.top;
        let first = pipe.top[1 - Q];
        let out = op::<MIN>(first, _mm256_alignr_epi8::<R>(after_q, at_q));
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
            pipe.push(load(i + 1 + lead));
        }
    }
}

/// Asks for the cache line holding `at`.
#[inline(always)]
fn prefetch(at: *const u8) {
    // SAFETY: a prefetch is a hint that never faults and reads nothing the
    // program can observe, whatever the address; SSE is part of every
    // x86-64 CPU.
    unsafe { _mm_prefetch::<_MM_HINT_T0>(at as *const i8) }
}

/// The register pipeline of [`lanes`]: the last vector of each level below
/// the top (`last[j]`, windows of `2^j`), and the last three top vectors.
#[derive(Clone, Copy)]
struct Pipeline<const MIN: bool, const M: usize> {
    last: [__m256i; 5],
    top: [__m256i; 3],
}

impl<const MIN: bool, const M: usize> Pipeline<MIN, M> {
    #[target_feature(enable = "avx2")]
    #[inline]
    fn new(first: __m256i) -> Self {
        Pipeline {
            last: [first; 5],
            top: [first; 3],
        }
    }

    /// Takes the next input vector and makes one new vector per level. Before
    /// the pipeline is full the upper levels hold values no output reads.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn push(&mut self, input: __m256i) {
        let mut v = input;
        v = self.level::<1, 0>(v);
        if M >= 2 {
            v = self.level::<2, 1>(v);
        }
        if M >= 3 {
            v = self.level::<4, 2>(v);
        }
        if M >= 4 {
            v = self.level::<8, 3>(v);
        }
        if M >= 5 {
            v = self.level::<16, 4>(v);
        }
        self.top = [self.top[1], self.top[2], v];
    }

    /// The next vector of level `J + 1` from the next vector `v` of level
    /// `J` (windows of `S = 2^J`).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn level<const S: i32, const J: usize>(&mut self, v: __m256i) -> __m256i {
        let up = double::<MIN, S>(self.last[J], v);
        self.last[J] = v;
        up
    }
}
