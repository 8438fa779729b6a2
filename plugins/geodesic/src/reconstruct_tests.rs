//! Property tests of the reconstruction kernel (`mmpipe_plugin_api::
//! reconstruction`): the hybrid algorithm against the literal iterated
//! geodesic dilations and erosions, in every format.

use crate::reconstruct::*;
use proptest::prelude::*;

/// Random marker/mask pairs in the right order: a mask of a few levels
/// (so plateaus and winding paths occur), and a marker below it that is
/// mostly the lowest level.
fn pair(w: usize, h: usize, seed: u64, levels_in_mask: u64) -> (Levels<u8>, Levels<u8>) {
    let mix = mmpipe_plugin_api::random::mix;
    let mask = Levels::from_fn(w, h, |x, y| {
        ((mix(seed ^ (y * w + x) as u64) % levels_in_mask) * (255 / (levels_in_mask - 1).max(1))) as u8
    });
    let marker = Levels::from_fn(w, h, |x, y| {
        let r = mix(!seed ^ (y * w + x) as u64);
        if r % 7 == 0 {
            (r >> 8) as u8 % (mask.get(x, y).saturating_add(1)).max(1)
        } else {
            0
        }
    });
    (marker, mask)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn hybrid_equals_iterated_geodesic_dilations(
        (w, h) in (1usize..24, 1usize..24),
        seed in any::<u64>(),
        levels_in_mask in 2u64..6,
        eight in any::<bool>(),
    ) {
        let c = if eight { Connectivity::Eight } else { Connectivity::Four };
        let (marker, mask) = pair(w, h, seed, levels_in_mask);
        let fast = reconstruct(&marker, &mask, Method::Dilation, c).unwrap();
        let slow = reconstruct_by_iteration(&marker, &mask, Method::Dilation, c).unwrap();
        prop_assert_eq!(fast, slow);
    }

    #[test]
    fn erosion_equals_iterated_geodesic_erosions_in_every_format(
        (w, h) in (1usize..20, 1usize..20),
        seed in any::<u64>(),
        levels_in_mask in 2u64..6,
        eight in any::<bool>(),
    ) {
        let c = if eight { Connectivity::Eight } else { Connectivity::Four };
        // The dual pair: flipped, the marker lies above the mask.
        let (marker, mask) = pair(w, h, seed, levels_in_mask);
        let (marker, mask) = (
            Levels::from_fn(w, h, |x, y| 255 - marker.get(x, y)),
            Levels::from_fn(w, h, |x, y| 255 - mask.get(x, y)),
        );
        let slow = reconstruct_by_iteration(&marker, &mask, Method::Erosion, c).unwrap();
        prop_assert_eq!(&reconstruct(&marker, &mask, Method::Erosion, c).unwrap(), &slow);
        let wide = |l: &Levels<u8>| Levels::from_fn(w, h, |x, y| u16::from(l.get(x, y)) * 257);
        let fast16 = reconstruct(&wide(&marker), &wide(&mask), Method::Erosion, c).unwrap();
        prop_assert_eq!(fast16, wide(&slow));
        let float = |l: &Levels<u8>| Levels::from_fn(w, h, |x, y| f32::from(l.get(x, y)) / 8.0 - 3.0);
        let fast32 = reconstruct(&float(&marker), &float(&mask), Method::Erosion, c).unwrap();
        prop_assert_eq!(fast32, float(&slow));
    }
}
