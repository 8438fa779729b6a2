//! Run-time choice of the instruction set the inner loops are compiled for.
//!
//! Plugins are built for the baseline x86-64 target (SSE2), which leaves
//! most of a modern core idle: OpenCV, the peer these filters are measured
//! against, dispatches to AVX2 at run time. The kernels here are written as
//! plain loops over row slices that LLVM vectorizes; [`multiversion!`]
//! compiles each entry point twice, once as is and once inside a
//! `#[target_feature(enable = "avx2,fma")]` wrapper, and [`Isa::detect`]
//! picks one per call. No intrinsics are used, so both versions compute the
//! same expression tree; the only difference is that the AVX2 build fuses
//! `a * b + c` into one rounding where a kernel asks for it through
//! [`madd`]. The choice depends only on the CPU, never on the thread count,
//! so a run is reproducible on a given machine.
//!
//! This is the only module with `unsafe`: calling a `target_feature`
//! function is unsafe because it must not run on a CPU without the
//! features, and [`Isa::Avx2Fma`] exists only after the check.

/// An instruction set the kernels can run with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// Whatever the build target guarantees (SSE2 on x86-64).
    Baseline,
    /// AVX2 and FMA, checked at run time.
    Avx2Fma,
}

impl Isa {
    /// The best instruction set of this CPU.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                return Isa::Avx2Fma;
            }
        }
        Isa::Baseline
    }

    /// Every instruction set this CPU can run, baseline first (for tests that
    /// compare the versions).
    pub fn available() -> Vec<Self> {
        let mut all = vec![Isa::Baseline];
        if Self::detect() == Isa::Avx2Fma {
            all.push(Isa::Avx2Fma);
        }
        all
    }
}

/// `w * v + acc`, fused into one rounding when `FMA` (only ever set inside
/// an AVX2+FMA build, where it is one instruction; elsewhere `mul_add` would
/// be a slow library call).
#[inline(always)]
pub fn madd<const FMA: bool>(w: f32, v: f32, acc: f32) -> f32 {
    if FMA {
        v.mul_add(w, acc)
    } else {
        w * v + acc
    }
}

/// Defines `fn $name(isa: Isa, args...)` (with the given visibility) that runs `$body` as a
/// function generic over `const FMA: bool`: compiled as is for
/// [`Isa::Baseline`] (`FMA = false`), and inside an AVX2+FMA
/// `target_feature` wrapper for [`Isa::Avx2Fma`] (`FMA = true`). The body
/// and everything it calls must be `#[inline]`/generic so that it is
/// compiled in the wrapper's context.
macro_rules! multiversion {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident<$($g:ident: $bound:path),* ; const FMA: bool>($($arg:ident: $ty:ty),* $(,)?) $body:block
    ) => {
        $(#[$meta])*
        #[allow(clippy::too_many_arguments, unsafe_code)]
        $vis fn $name<$($g: $bound),*>(isa: $crate::isa::Isa, $($arg: $ty),*) {
            #[inline(always)]
            #[allow(clippy::too_many_arguments)]
            fn imp<$($g: $bound,)* const FMA: bool>($($arg: $ty),*) $body

            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,fma")]
            #[allow(clippy::too_many_arguments)]
            unsafe fn avx2<$($g: $bound),*>($($arg: $ty),*) {
                imp::<$($g,)* true>($($arg),*)
            }

            match isa {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: `Isa::Avx2Fma` is only produced by `Isa::detect`
                // after the CPU reported both AVX2 and FMA.
                $crate::isa::Isa::Avx2Fma => unsafe { avx2::<$($g),*>($($arg),*) },
                _ => imp::<$($g,)* false>($($arg),*),
            }
        }
    };
}

pub(crate) use multiversion;

#[cfg(test)]
mod tests {
    use super::*;

    multiversion! {
        /// Sum of products, to check that both builds run and agree.
        pub fn dot<; const FMA: bool>(a: &[f32], b: &[f32], out: &mut f32) {
            let mut s = 0.0f32;
            for (&x, &y) in a.iter().zip(b) {
                s = madd::<FMA>(x, y, s);
            }
            *out = s;
        }
    }

    #[test]
    fn every_build_runs_and_agrees_on_exact_sums() {
        let a: Vec<f32> = (0..100).map(|i| i as f32).collect();
        let b = vec![2.0f32; 100];
        for isa in Isa::available() {
            let mut s = 0.0;
            dot(isa, &a, &b, &mut s);
            assert_eq!(s, 9900.0, "{isa:?}");
        }
        assert_eq!(Isa::available()[0], Isa::Baseline);
    }
}
