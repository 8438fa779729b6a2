//! How a kernel call is run ([`Tuning`]: instruction set, band height,
//! streamed output, plain combines) and the default band heights.
//!
//! Every kernel cuts its output into bands of rows fixed by the image and
//! the SE only (never by the thread count, so results do not depend on
//! it). The sizing rules and the per-call choices live here so that
//! erosion, dilation, the top-hats and the fused gradient/Laplacian make
//! them the same way, and so that the tests can override them in one
//! place.

use super::isa::Isa;

/// Output images at least this large are written with non-temporal
/// stores ([`stream_row`](super::simd::stream_row)): they do not fit in a
/// cache anyway, so skipping the read-for-ownership of every output line
/// saves a third of the memory traffic. Smaller outputs (a 4096² gray8
/// image is 16 MiB) are written normally, so that they stay in the cache
/// for the next node.
const STREAM_MIN_BYTES: usize = 32 << 20;

/// How a kernel call is run: instruction set, and (tests only) band height
/// and whether outputs are streamed.
#[derive(Debug, Clone, Copy)]
pub(super) struct Tuning {
    pub(super) isa: Isa,
    /// Rows per band; `None` picks [`default_band_rows`].
    pub(super) band_rows: Option<usize>,
    /// Non-temporal output stores; `None` picks by size
    /// ([`STREAM_MIN_BYTES`]).
    pub(super) stream: Option<bool>,
    /// Bands whose source rows hold no NaN use [`NoNan`](super::NoNan)
    /// combines (tests turn this off to run the NaN-skipping combines on
    /// every band).
    pub(super) plain: bool,
}

impl Default for Tuning {
    fn default() -> Self {
        Tuning {
            isa: Isa::detect(),
            band_rows: None,
            stream: None,
            plain: true,
        }
    }
}

impl Tuning {
    /// Whether an output image of `w × h` pixels of `T` is streamed.
    pub(super) fn streams<T>(&self, w: usize, h: usize) -> bool {
        let bytes = w.saturating_mul(h).saturating_mul(std::mem::size_of::<T>());
        self.stream.unwrap_or(bytes >= STREAM_MIN_BYTES)
    }
}

/// Rows per band for a pass whose windows span `ky` rows: a multiple of the
/// van Herk block height `ky`, long enough that re-aligning blocks at each
/// band start costs little, short enough for a host pool to balance (a
/// 4096-row image gives 32 to 128 bands).
pub(super) fn default_band_rows(ky: usize) -> usize {
    if ky <= 8 {
        32
    } else {
        4 * ky
    }
}

/// Rows per band for per-pixel passes.
pub(super) const MAP_BAND_ROWS: usize = 32;
