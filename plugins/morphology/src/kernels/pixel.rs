//! The pixel and lattice traits every kernel is generic over: which pixel
//! formats the kernels accept ([`MorphPixel`]: `u8`, `u16`, `f32`) and which
//! extremum they take ([`Min`] for erosion, [`Max`] for dilation, and
//! [`NoNan`] for bands known to hold no NaN).
//!
//! Kept apart so that each pass is written once, over any format and either
//! extremum, and monomorphized into a tight loop per combination; the only
//! place that knows how NaN, saturation and the identity values behave per
//! format is here.

use mmpipe_plugin_api::Pixel;
use std::marker::PhantomData;

/// A pixel type the kernels work on: a totally ordered lattice with a
/// bottom and a top element.
pub trait MorphPixel: Pixel {
    /// The smallest value (the identity of max, "−∞").
    const BOTTOM: Self;
    /// The largest value (the identity of min, "+∞").
    const TOP: Self;
    /// The smaller of two values.
    fn min_px(self, other: Self) -> Self;
    /// The larger of two values.
    fn max_px(self, other: Self) -> Self;
    /// `self − lower`, for `lower ≤ self` (top-hats: never negative by
    /// construction; integer formats saturate at 0 all the same).
    fn diff(self, lower: Self) -> Self;
    /// The value as `f32` (exact for `u8` and `u16`).
    fn to_f32(self) -> f32;
    /// Whether the type has NaN values.
    const HAS_NAN: bool;
    /// Whether the value is NaN.
    fn is_nan(self) -> bool;
    /// The smaller of two values that are not NaN (for `f32`, a plain
    /// compare-and-select: one `minps`, where [`MorphPixel::min_px`] needs
    /// three to skip NaN).
    fn min_plain(self, other: Self) -> Self;
    /// The larger of two values that are not NaN.
    fn max_plain(self, other: Self) -> Self;
    /// The row as bytes if the pixels are bytes (`u8`), for the kernels
    /// written for bytes only.
    fn bytes(_row: &[Self]) -> Option<&[u8]> {
        None
    }
    /// The row as mutable bytes if the pixels are bytes (`u8`).
    fn bytes_mut(_row: &mut [Self]) -> Option<&mut [u8]> {
        None
    }
}

macro_rules! int_pixel {
    ($t:ty $(, $extra:item)*) => {
        impl MorphPixel for $t {
            const BOTTOM: Self = <$t>::MIN;
            const TOP: Self = <$t>::MAX;
            #[inline(always)]
            fn min_px(self, other: Self) -> Self {
                self.min(other)
            }
            #[inline(always)]
            fn max_px(self, other: Self) -> Self {
                self.max(other)
            }
            #[inline(always)]
            fn diff(self, lower: Self) -> Self {
                self.saturating_sub(lower)
            }
            #[inline(always)]
            fn to_f32(self) -> f32 {
                f32::from(self)
            }
            const HAS_NAN: bool = false;
            #[inline(always)]
            fn is_nan(self) -> bool {
                false
            }
            #[inline(always)]
            fn min_plain(self, other: Self) -> Self {
                self.min(other)
            }
            #[inline(always)]
            fn max_plain(self, other: Self) -> Self {
                self.max(other)
            }
            $($extra)*
        }
    };
}
int_pixel!(
    u8,
    fn bytes(row: &[u8]) -> Option<&[u8]> {
        Some(row)
    },
    fn bytes_mut(row: &mut [u8]) -> Option<&mut [u8]> {
        Some(row)
    }
);
int_pixel!(u16);

impl MorphPixel for f32 {
    const BOTTOM: Self = f32::NEG_INFINITY;
    const TOP: Self = f32::INFINITY;
    #[inline(always)]
    fn min_px(self, other: Self) -> Self {
        self.min(other)
    }
    #[inline(always)]
    fn max_px(self, other: Self) -> Self {
        self.max(other)
    }
    #[inline(always)]
    fn diff(self, lower: Self) -> Self {
        self - lower
    }
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self
    }
    const HAS_NAN: bool = true;
    #[inline(always)]
    fn is_nan(self) -> bool {
        self.is_nan()
    }
    #[inline(always)]
    fn min_plain(self, other: Self) -> Self {
        if self < other {
            self
        } else {
            other
        }
    }
    #[inline(always)]
    fn max_plain(self, other: Self) -> Self {
        if self > other {
            self
        } else {
            other
        }
    }
}

/// The lattice operation of a kernel: min (erosion) or max (dilation).
pub trait Extremum: Copy + Send + Sync + 'static {
    /// Whether this is the minimum (the byte kernels pick their
    /// instruction by it).
    const IS_MIN: bool;
    /// The neutral element (values outside the image).
    fn identity<T: MorphPixel>() -> T;
    /// Combines two values.
    fn combine<T: MorphPixel>(a: T, b: T) -> T;
    /// Combines two values that are not NaN (the same result, cheaper).
    fn combine_plain<T: MorphPixel>(a: T, b: T) -> T;
}

/// `O` for inputs known to hold no NaN: the same results through
/// [`Extremum::combine_plain`] (for `f32`, one vector instruction per
/// combine instead of three). Integer formats never need the distinction.
#[derive(Debug, Clone, Copy)]
pub struct NoNan<O>(PhantomData<O>);

impl<O: Extremum> Extremum for NoNan<O> {
    const IS_MIN: bool = O::IS_MIN;
    #[inline(always)]
    fn identity<T: MorphPixel>() -> T {
        O::identity()
    }
    #[inline(always)]
    fn combine<T: MorphPixel>(a: T, b: T) -> T {
        O::combine_plain(a, b)
    }
    #[inline(always)]
    fn combine_plain<T: MorphPixel>(a: T, b: T) -> T {
        O::combine_plain(a, b)
    }
}

/// Minimum: erosion.
#[derive(Debug, Clone, Copy)]
pub struct Min;

/// Maximum: dilation.
#[derive(Debug, Clone, Copy)]
pub struct Max;

impl Extremum for Min {
    const IS_MIN: bool = true;
    #[inline(always)]
    fn identity<T: MorphPixel>() -> T {
        T::TOP
    }
    #[inline(always)]
    fn combine<T: MorphPixel>(a: T, b: T) -> T {
        a.min_px(b)
    }
    #[inline(always)]
    fn combine_plain<T: MorphPixel>(a: T, b: T) -> T {
        a.min_plain(b)
    }
}

impl Extremum for Max {
    const IS_MIN: bool = false;
    #[inline(always)]
    fn identity<T: MorphPixel>() -> T {
        T::BOTTOM
    }
    #[inline(always)]
    fn combine<T: MorphPixel>(a: T, b: T) -> T {
        a.max_px(b)
    }
    #[inline(always)]
    fn combine_plain<T: MorphPixel>(a: T, b: T) -> T {
        a.max_plain(b)
    }
}
