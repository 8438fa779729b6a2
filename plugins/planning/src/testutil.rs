//! Helpers shared by the unit tests.

use mmpipe_plugin_api::Image;

/// The plugin API's stateless SplitMix64 hash, for reproducible random maps.
pub use mmpipe_plugin_api::random::mix;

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
