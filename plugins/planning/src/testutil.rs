//! Helpers shared by the unit tests.

use mmpipe_plugin_api::Image;

/// SplitMix64 of `x`: a well-mixed hash for reproducible random maps.
pub fn mix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

/// A `w × h` binary map (255 free, 0 obstacle) with about `percent` %
/// obstacles, a pure function of `seed`.
pub fn random_map(w: usize, h: usize, percent: u32, seed: u64) -> Image<u8> {
    Image::from_fn(w, h, |x, y| {
        let r = mix(seed ^ mix((y * w + x) as u64));
        if r % 100 < u64::from(percent) {
            0
        } else {
            255
        }
    })
}
