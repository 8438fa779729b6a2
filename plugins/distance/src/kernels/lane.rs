//! The lane types ([`Lane`]) of the vectorized row loops: small unsigned or
//! non-negative integers with a saturating top value.
//!
//! The window path, the min-plus scans and the chamfer scans all run in the
//! narrowest lanes that can hold the values they accept (`u8` first, for 16
//! or 32 lanes per vector; `i16` or `u16` where values grow), and only
//! accept values safely below the top: the saturating arithmetic is what
//! keeps every accepted value exact. Shared by those three, so it lives on
//! its own.

/// A lane type of the window path: small non-negative integers with a
/// saturating top value.
pub trait Lane: Copy + Ord + Send + Sync + std::fmt::Debug + 'static {
    /// The saturated value ("at least this much").
    const TOP: Self;
    /// `n`, saturated.
    fn of(n: usize) -> Self;
    /// Saturating addition.
    fn sat_add(self, other: Self) -> Self;
    /// `0` for the byte mask `0`, [`Lane::TOP`] for `0xFF`.
    fn from_mask(mask: u8) -> Self;
}

impl Lane for u8 {
    const TOP: Self = u8::MAX;
    #[inline(always)]
    fn from_mask(mask: u8) -> Self {
        mask
    }
    #[inline(always)]
    fn of(n: usize) -> Self {
        n.min(255) as u8
    }
    #[inline(always)]
    fn sat_add(self, other: Self) -> Self {
        self.saturating_add(other)
    }
}

impl Lane for u16 {
    const TOP: Self = u16::MAX;
    #[inline(always)]
    fn from_mask(mask: u8) -> Self {
        u16::from(mask) * 0x101
    }
    #[inline(always)]
    fn of(n: usize) -> Self {
        n.min(usize::from(u16::MAX)) as u16
    }
    #[inline(always)]
    fn sat_add(self, other: Self) -> Self {
        self.saturating_add(other)
    }
}

impl Lane for i16 {
    const TOP: Self = i16::MAX;
    #[inline(always)]
    fn from_mask(mask: u8) -> Self {
        i16::from(mask as i8) & i16::MAX
    }
    #[inline(always)]
    fn of(n: usize) -> Self {
        n.min(i16::MAX as usize) as i16
    }
    #[inline(always)]
    fn sat_add(self, other: Self) -> Self {
        self.saturating_add(other)
    }
}
