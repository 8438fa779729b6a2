//! The whole-row loops of the kernels, compiled once per instruction set.
//!
//! Every loop is written once, as plain safe Rust over slices (see
//! [`loops`]), in a form the compiler vectorizes (`pminub`, `pmaxub`,
//! `minps`, ...). [`RowOps`] runs them: [`Base`] as compiled for the target's
//! baseline (SSE2 on x86-64), [`Avx2`] as compiled with AVX2 enabled. Each
//! loop is its own function taking slices, so the compiler sees that its
//! inputs and output do not alias, whatever the (generic) code around it.
//!
//! An [`Avx2`] value exists only if the CPU supports AVX2: it has a private
//! field and is made only by [`Avx2::detect`]. That is the whole safety
//! argument for calling the AVX2 builds.

use super::{Extremum, MorphPixel};

/// Defines the loops once and the three things built from them: the
/// [`RowOps`] trait, its [`Base`] implementation and its [`Avx2`]
/// implementation.
macro_rules! row_ops {
    ($(
        $(#[$meta:meta])*
        fn $name:ident [$($gen:ident : $bound:path),*] ($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block
    )*) => {
        /// The loop bodies, inlined into each instruction set's build.
        pub(super) mod loops {
            use super::*;
            $(
                $(#[$meta])*
                #[inline(always)]
                pub(crate) fn $name<$($gen: $bound),*>($($arg: $ty),*) $(-> $ret)? $body
            )*
        }

        /// Whole-row loops for one instruction set.
        pub(crate) trait RowOps: Copy + Send + Sync + ByteWindow {
            $(
                $(#[$meta])*
                fn $name<$($gen: $bound),*>(self, $($arg: $ty),*) $(-> $ret)?;
            )*
        }

        impl RowOps for Base {
            $(
                // Out of line, so that each loop is compiled on its own.
                #[inline(never)]
                fn $name<$($gen: $bound),*>(self, $($arg: $ty),*) $(-> $ret)? {
                    loops::$name::<$($gen),*>($($arg),*)
                }
            )*
        }

        /// The loops compiled with AVX2.
        #[cfg(target_arch = "x86_64")]
        mod avx2 {
            use super::*;
            $(
                /// # Safety
                /// The CPU must support AVX2.
                #[target_feature(enable = "avx2")]
                pub(super) unsafe fn $name<$($gen: $bound),*>($($arg: $ty),*) $(-> $ret)? {
                    loops::$name::<$($gen),*>($($arg),*)
                }
            )*
        }

        #[cfg(target_arch = "x86_64")]
        impl RowOps for Avx2 {
            $(
                #[inline]
                fn $name<$($gen: $bound),*>(self, $($arg: $ty),*) $(-> $ret)? {
                    // SAFETY: `self` is an `Avx2`, which only `Avx2::detect`
                    // makes, after `is_x86_feature_detected!("avx2")`; AVX2
                    // is all the function requires.
                    unsafe { avx2::$name::<$($gen),*>($($arg),*) }
                }
            )*
        }
    };
}

/// The loops as compiled for the target's baseline.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Base;

/// Proof that the CPU supports AVX2, and the loops compiled with it.
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy)]
pub(crate) struct Avx2 {
    _detected: (),
}

#[cfg(target_arch = "x86_64")]
impl Avx2 {
    /// `Some` if and only if the CPU supports AVX2.
    pub(crate) fn detect() -> Option<Avx2> {
        std::arch::is_x86_feature_detected!("avx2").then_some(Avx2 { _detected: () })
    }
}

/// Read-ahead past the row that [`ByteWindow::byte_window`] needs in its
/// padded input.
#[cfg(target_arch = "x86_64")]
pub(crate) const BYTE_WINDOW_SLACK: usize = super::byte_windows::SLACK;
#[cfg(not(target_arch = "x86_64"))]
pub(crate) const BYTE_WINDOW_SLACK: usize = 0;

/// Register kernels for byte rows, where an instruction set has them
/// (`kernels/byte_windows.rs`).
pub(crate) trait ByteWindow: Copy {
    /// `dst[x] = O over padded[x .. x + k]` for every `x`, or `false`
    /// (nothing written) where there is no kernel for this row and `k`;
    /// `padded` holds at least `dst.len() + max(k − 1, BYTE_WINDOW_SLACK)`
    /// bytes. `ahead`, unless null, is where the next output row starts:
    /// it is prefetched while `dst` is written, never read.
    fn byte_window<O: Extremum>(self, padded: &[u8], k: usize, dst: &mut [u8], ahead: *const u8) -> bool;
}

impl ByteWindow for Base {
    fn byte_window<O: Extremum>(self, _padded: &[u8], _k: usize, _dst: &mut [u8], _ahead: *const u8) -> bool {
        false
    }
}

#[cfg(target_arch = "x86_64")]
impl ByteWindow for Avx2 {
    #[inline]
    fn byte_window<O: Extremum>(self, padded: &[u8], k: usize, dst: &mut [u8], ahead: *const u8) -> bool {
        // SAFETY: `self` is an `Avx2` (made only after AVX2 was detected),
        // and AVX2 is all `window` requires; it checks the lengths itself
        // and only prefetches `ahead`.
        unsafe { super::byte_windows::window(O::IS_MIN, padded, k, dst, ahead) }
    }
}

row_ops! {
    /// `out[i] = O(out[i], a[i])`.
    fn combine_assign[T: MorphPixel, O: Extremum](out: &mut [T], a: &[T]) {
        let n = out.len();
        let a = &a[..n];
        for i in 0..n {
            out[i] = O::combine(out[i], a[i]);
        }
    }

    /// `out[i] = O(a[i], b[i])`.
    fn combine2[T: MorphPixel, O: Extremum](out: &mut [T], a: &[T], b: &[T]) {
        let n = out.len();
        let (a, b) = (&a[..n], &b[..n]);
        for i in 0..n {
            out[i] = O::combine(a[i], b[i]);
        }
    }

    /// `out[i] = O(a[i], b[i], c[i])`.
    fn combine3[T: MorphPixel, O: Extremum](out: &mut [T], a: &[T], b: &[T], c: &[T]) {
        let n = out.len();
        let (a, b, c) = (&a[..n], &b[..n], &c[..n]);
        for i in 0..n {
            out[i] = O::combine(O::combine(a[i], b[i]), c[i]);
        }
    }

    /// `out[i] = O(a[i], b[i], c[i], d[i])`.
    fn combine4[T: MorphPixel, O: Extremum](out: &mut [T], a: &[T], b: &[T], c: &[T], d: &[T]) {
        let n = out.len();
        let (a, b, c, d) = (&a[..n], &b[..n], &c[..n], &d[..n]);
        for i in 0..n {
            out[i] = O::combine(O::combine(a[i], b[i]), O::combine(c[i], d[i]));
        }
    }

    /// `out[i] = O(a[i], ..., e[i])`, five rows.
    fn combine5[T: MorphPixel, O: Extremum](out: &mut [T], a: &[T], b: &[T], c: &[T], d: &[T], e: &[T]) {
        let n = out.len();
        let (a, b, c, d, e) = (&a[..n], &b[..n], &c[..n], &d[..n], &e[..n]);
        for i in 0..n {
            out[i] = O::combine(O::combine(O::combine(a[i], b[i]), O::combine(c[i], d[i])), e[i]);
        }
    }

    /// `out[i] = O(out[i], a[i], b[i])`.
    fn combine2_assign[T: MorphPixel, O: Extremum](out: &mut [T], a: &[T], b: &[T]) {
        let n = out.len();
        let (a, b) = (&a[..n], &b[..n]);
        for i in 0..n {
            out[i] = O::combine(out[i], O::combine(a[i], b[i]));
        }
    }

    /// `prefix[i] = O(prefix[i], row[i])`, then `out[i] = O(suffix[i], prefix[i])`.
    fn prefix_step[T: MorphPixel, O: Extremum](prefix: &mut [T], row: &[T], suffix: &[T], out: &mut [T]) {
        let n = out.len();
        let (prefix, row, suffix) = (&mut prefix[..n], &row[..n], &suffix[..n]);
        for i in 0..n {
            let p = O::combine(prefix[i], row[i]);
            prefix[i] = p;
            out[i] = O::combine(suffix[i], p);
        }
    }

    /// `out[i] = x[i] − out[i]` (white top-hat).
    fn diff_from[T: MorphPixel](x: &[T], out: &mut [T]) {
        let n = out.len();
        let x = &x[..n];
        for i in 0..n {
            out[i] = x[i].diff(out[i]);
        }
    }

    /// `out[i] = out[i] − x[i]` (black top-hat).
    fn diff_to[T: MorphPixel](x: &[T], out: &mut [T]) {
        let n = out.len();
        let x = &x[..n];
        for i in 0..n {
            out[i] = out[i].diff(x[i]);
        }
    }

    /// `out[i] = ½(d[i] − e[i])` in f32 (Eq. 4), inputs converted exactly.
    fn gradient[T: MorphPixel](d: &[T], e: &[T], out: &mut [f32]) {
        let n = out.len();
        let (d, e) = (&d[..n], &e[..n]);
        for i in 0..n {
            out[i] = 0.5 * (d[i].to_f32() - e[i].to_f32());
        }
    }

    /// `out[i] = ½(d[i] + e[i]) − x[i]` in f32 (Eq. 5), inputs converted
    /// exactly.
    fn laplacian[T: MorphPixel](x: &[T], d: &[T], e: &[T], out: &mut [f32]) {
        let n = out.len();
        let (x, d, e) = (&x[..n], &d[..n], &e[..n]);
        for i in 0..n {
            out[i] = 0.5 * (d[i].to_f32() + e[i].to_f32()) - x[i].to_f32();
        }
    }

    /// `out[i] = a[i]` as f32 (exact).
    fn widen[T: MorphPixel](a: &[T], out: &mut [f32]) {
        let n = out.len();
        let a = &a[..n];
        for i in 0..n {
            out[i] = a[i].to_f32();
        }
    }

    /// `out[i] = identity` where `out[i]` is NaN: a window that held only NaN
    /// gets the identity, as if it held no pixel at all.
    fn nan_to_identity[T: MorphPixel, O: Extremum](out: &mut [T]) {
        for v in out.iter_mut() {
            if v.is_nan() {
                *v = O::identity();
            }
        }
    }

    /// Whether any value is NaN (never for integers).
    fn any_nan[T: MorphPixel](a: &[T]) -> bool {
        let mut any = false;
        for &v in a {
            any |= v.is_nan();
        }
        any
    }
}

/// Copies `src` into `dst` (same length), with non-temporal stores for the
/// 16-byte-aligned part of `dst`: the row goes to memory without being read
/// into the cache first (no read-for-ownership), which saves a third of the
/// memory traffic of a pass whose output does not fit in the cache. Call
/// [`stream_fence`] before the rows are read by anyone.
pub(crate) fn stream_row<T: MorphPixel>(src: &[T], dst: &mut [T]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{__m128i, _mm_loadu_si128, _mm_stream_si128};
        let src = &src[..dst.len()];
        let size = std::mem::size_of::<T>();
        // Pixels up to the next 16-byte boundary (`align_offset` counts
        // elements; `dst` is aligned for `T`, of size 1, 2 or 4, so the
        // boundary falls on a pixel).
        let head = dst.as_ptr().align_offset(16).min(dst.len());
        let (dst_head, dst_rest) = dst.split_at_mut(head);
        dst_head.copy_from_slice(&src[..head]);
        let src_rest = &src[head..];
        let chunks = std::mem::size_of_val(dst_rest) / 16;
        let (d, s) = (dst_rest.as_mut_ptr() as *mut u8, src_rest.as_ptr() as *const u8);
        debug_assert!(chunks == 0 || d as usize % 16 == 0);
        for i in 0..chunks {
            // SAFETY: bytes `16 i .. 16 i + 16` lie inside both `src_rest`
            // and `dst_rest` (`chunks` whole 16-byte chunks fit in
            // `dst_rest`, and `src_rest` has the same length); `d` is
            // 16-byte aligned (`head` skipped to the boundary), as the
            // streaming store requires, and the load is unaligned. SSE2 is
            // part of every x86-64 CPU.
            unsafe {
                let v = _mm_loadu_si128(s.add(16 * i) as *const __m128i);
                _mm_stream_si128(d.add(16 * i) as *mut __m128i, v);
            }
        }
        let done = chunks * 16 / size;
        dst_rest[done..].copy_from_slice(&src_rest[done..]);
    }
    #[cfg(not(target_arch = "x86_64"))]
    dst.copy_from_slice(src);
}

/// Orders the non-temporal stores of [`stream_row`] before every later
/// store, so that rows streamed by a band are complete before the band is
/// reported done.
pub(crate) fn stream_fence() {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: `sfence` has no preconditions; SSE is part of every x86-64
    // CPU. (Newer compilers treat this intrinsic as safe to call.)
    #[allow(unused_unsafe)]
    unsafe {
        std::arch::x86_64::_mm_sfence()
    }
}
