//! AVX2 versions of Otsu's two passes over `f32` rows: the finite
//! extremes and the 256-bin histogram (see [`crate::otsu::otsu_image`],
//! whose scalar loops they equal: tests compare both on values on and
//! around every bin edge).
//!
//! Eight pixels at a time, without table lookups (gathers are slow on many
//! CPUs): the bin position `t = (v − min) · scale` in vector arithmetic, and
//! its whole part is the bin whenever its fractional part is at least
//! [`NEAR`] away from 0 and 1. The caller guarantees that the position is
//! computed within far less than that (the `f32` rounding of `t` is below
//! `5·10⁻⁵` bins, and the caller only takes this path when the image's
//! `f32` spacing moves the bin edges by less than a quarter of [`NEAR`]);
//! the few pixels nearer a bin edge, and non-finite ones, are binned by the
//! scalar code against the exact edges. Each lane counts into a histogram
//! of its own, so that runs of equal pixels (a flat floor) do not wait on
//! one counter.

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// How close to a bin edge (in bins) a position must be for the scalar code
/// to bin the pixel.
pub const NEAR: f32 = 1e-3;

/// Whether this machine runs the AVX2 code.
pub fn available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Combines the finite extremes of `row` into `(lo, hi)`, when this machine
/// has AVX2; returns whether it did.
pub fn extremes(row: &[f32], lo: &mut f32, hi: &mut f32) -> bool {
    #[cfg(target_arch = "x86_64")]
    if available() {
        // SAFETY: the CPU supports AVX2 (checked just above).
        unsafe { extremes_avx2(row, lo, hi) };
        return true;
    }
    let _ = (row, lo, hi);
    false
}

/// Counts the finite pixels of `row` into `hists` (one histogram per
/// lane), with `scalar` binning the pixels near a bin edge; when this
/// machine has AVX2. Returns whether it did. `min` is the smallest finite
/// pixel and `scale` 256 over the range (see the module docs for when the
/// caller may use this).
pub fn histogram(
    row: &[f32],
    min: f32,
    scale: f32,
    hists: &mut [[u32; 256]; 8],
    scalar: &dyn Fn(f32) -> usize,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    if available() {
        // SAFETY: the CPU supports AVX2 (checked just above).
        unsafe { histogram_avx2(row, min, scale, hists, scalar) };
        return true;
    }
    let _ = (row, min, scale, hists, scalar);
    false
}

/// [`extremes`] with AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn extremes_avx2(row: &[f32], lo: &mut f32, hi: &mut f32) {
    let abs = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fff_ffff));
    let inf = _mm256_set1_ps(f32::INFINITY);
    let mut vlo = _mm256_set1_ps(*lo);
    let mut vhi = _mm256_set1_ps(*hi);
    let mut chunks = row.chunks_exact(8);
    for c in &mut chunks {
        // SAFETY: `c` holds 8 readable f32s; the load is unaligned.
        let v = unsafe { _mm256_loadu_ps(c.as_ptr()) };
        let finite = _mm256_cmp_ps::<_CMP_LT_OQ>(_mm256_and_ps(v, abs), inf);
        vlo = _mm256_blendv_ps(vlo, _mm256_min_ps(vlo, v), finite);
        vhi = _mm256_blendv_ps(vhi, _mm256_max_ps(vhi, v), finite);
    }
    let (mut l, mut h) = ([0f32; 8], [0f32; 8]);
    // SAFETY: both arrays hold 8 writable f32s.
    unsafe {
        _mm256_storeu_ps(l.as_mut_ptr(), vlo);
        _mm256_storeu_ps(h.as_mut_ptr(), vhi);
    }
    for i in 0..8 {
        *lo = lo.min(l[i]);
        *hi = hi.max(h[i]);
    }
    for &v in chunks.remainder() {
        if v.is_finite() {
            *lo = lo.min(v);
            *hi = hi.max(v);
        }
    }
}

/// [`histogram`] with AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn histogram_avx2(
    row: &[f32],
    min: f32,
    scale: f32,
    hists: &mut [[u32; 256]; 8],
    scalar: &dyn Fn(f32) -> usize,
) {
    let abs = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fff_ffff));
    let inf = _mm256_set1_ps(f32::INFINITY);
    let vmin = _mm256_set1_ps(min);
    let vscale = _mm256_set1_ps(scale);
    let near = _mm256_set1_ps(NEAR);
    let far = _mm256_set1_ps(1.0 - NEAR);
    let top = _mm256_set1_ps(256.0);
    let mut chunks = row.chunks_exact(8);
    for c in &mut chunks {
        // SAFETY: `c` holds 8 readable f32s; the load is unaligned.
        let v = unsafe { _mm256_loadu_ps(c.as_ptr()) };
        let finite = _mm256_cmp_ps::<_CMP_LT_OQ>(_mm256_and_ps(v, abs), inf);
        let t = _mm256_mul_ps(_mm256_sub_ps(v, vmin), vscale);
        let whole = _mm256_floor_ps(t);
        let frac = _mm256_sub_ps(t, whole);
        // Good lanes: finite, inside the 256 bins, not near an edge.
        let good = _mm256_and_ps(
            _mm256_and_ps(finite, _mm256_cmp_ps::<_CMP_LT_OQ>(t, top)),
            _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_GE_OQ>(frac, near),
                _mm256_cmp_ps::<_CMP_LE_OQ>(frac, far),
            ),
        );
        let good_bits = _mm256_movemask_ps(good);
        let mut bins = [0i32; 8];
        // SAFETY: `bins` holds 8 writable i32s; good lanes hold 0..=255
        // (non-negative: `v >= min`; below 256: checked).
        unsafe { _mm256_storeu_si256(bins.as_mut_ptr().cast(), _mm256_cvttps_epi32(whole)) };
        if good_bits == 0xff {
            for (hist, &b) in hists.iter_mut().zip(&bins) {
                hist[b as usize & 255] += 1;
            }
        } else {
            for (lane, (hist, &b)) in hists.iter_mut().zip(&bins).enumerate() {
                if good_bits & (1 << lane) != 0 {
                    hist[b as usize & 255] += 1;
                } else if c[lane].is_finite() {
                    hist[scalar(c[lane])] += 1;
                }
            }
        }
    }
    for &v in chunks.remainder() {
        if v.is_finite() {
            hists[0][scalar(v)] += 1;
        }
    }
}
