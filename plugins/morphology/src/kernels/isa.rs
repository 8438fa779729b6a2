//! Run-time choice of the instruction set the row loops of `simd.rs` run
//! with, and [`on_isa!`], which compiles a band body once per instruction
//! set.
//!
//! The plugins are built for the baseline target (SSE2 on x86-64); the AVX2
//! builds of the loops can only be called through a value that CPU
//! detection returns, so the choice lives in one small enum that the band
//! code matches on once per band, outside the row loops.

#[cfg(target_arch = "x86_64")]
use super::simd::Avx2;

/// The instruction set the row loops run with.
#[derive(Debug, Clone, Copy)]
pub(super) enum Isa {
    /// The compilation target's baseline (SSE2 on x86-64).
    Baseline,
    /// AVX2 (256-bit integer and float vectors), detected on this CPU.
    #[cfg(target_arch = "x86_64")]
    Avx2(Avx2),
}

impl Isa {
    /// The best instruction set of this CPU.
    pub(super) fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        if let Some(avx2) = Avx2::detect() {
            return Isa::Avx2(avx2);
        }
        Isa::Baseline
    }

    /// Every instruction set this CPU can run (for tests).
    #[cfg(test)]
    pub(super) fn available() -> Vec<Isa> {
        let mut all = vec![Isa::Baseline];
        if !matches!(Isa::detect(), Isa::Baseline) {
            all.push(Isa::detect());
        }
        all
    }
}

/// Evaluates `$body` with `$ops` bound to the [`RowOps`](super::simd::RowOps)
/// of `$isa` (the body is compiled once per instruction set). The expansion
/// names `Isa` and `Base`, so both must be in scope where it is used.
macro_rules! on_isa {
    ($isa:expr, $ops:ident => $body:expr) => {
        match $isa {
            Isa::Baseline => {
                let $ops = Base;
                $body
            }
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2(avx2) => {
                let $ops = avx2;
                $body
            }
        }
    };
}
pub(super) use on_isa;
