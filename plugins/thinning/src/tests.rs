use super::*;
use mmpipe_plugin_api::testing;
use mmpipe_plugin_api::{Image, Value};
use proptest::prelude::*;

fn bits(table: &[bool; 256]) -> [u64; 4] {
    let mut words = [0u64; 4];
    for (n, &on) in table.iter().enumerate() {
        words[n / 64] |= u64::from(on) << (n % 64);
    }
    words
}

#[test]
fn guo_hall_tables_are_scikit_images() {
    // scikit-image 0.26's G123_LUT and G123P_LUT (skimage/morphology/
    // _skeletonize.py), as bit masks: entry n is bit n % 64 of word n / 64.
    let (first, second) = guo_hall_tables();
    assert_eq!(
        bits(&first),
        [
            0x5150000050504000,
            0x5151000051510000,
            0x0000000000000000,
            0x1313000313130002
        ]
    );
    assert_eq!(
        bits(&second),
        [
            0x00000000f000e0a0,
            0x000000aa0000a0aa,
            0x00000000a000a0a8,
            0x000000ab0000a0aa
        ]
    );
}

#[test]
fn the_zhang_differences_replace_the_textbook_values_recorded_for_them() {
    let textbook = textbook_zhang_table();
    for (code, skimage, paper) in SKIMAGE_ZHANG_DIFFERENCES {
        assert_eq!(textbook[code], paper, "textbook value at {code}");
        assert_ne!(skimage, paper, "{code} is listed but not different");
        assert_eq!(zhang_table()[code], skimage);
    }
    // Elsewhere the two agree.
    let listed: Vec<usize> = SKIMAGE_ZHANG_DIFFERENCES.iter().map(|d| d.0).collect();
    let differing: Vec<usize> = (0..256).filter(|&n| textbook[n] != zhang_table()[n]).collect();
    assert_eq!(differing, listed);
}

fn picture(rows: &[&str]) -> Padded {
    Padded::from_fn(rows[0].len(), rows.len(), |x, y| rows[y].as_bytes()[x] == b'#')
}

fn render(img: &Padded) -> Vec<String> {
    (0..img.height)
        .map(|y| {
            (0..img.width)
                .map(|x| if img.get(x, y) { '#' } else { '.' })
                .collect()
        })
        .collect()
}

#[test]
fn a_thick_bar_thins_to_a_line() {
    let mut img = picture(&[
        "..........",
        ".########.",
        ".########.",
        ".########.",
        "..........",
    ]);
    thin(&mut img, 0);
    let rows = render(&img);
    // One pixel wide: no column holds more than one true pixel.
    for x in 0..img.width {
        assert!(
            (0..img.height).filter(|&y| img.get(x, y)).count() <= 1,
            "{rows:?}"
        );
    }
    assert!(img.count() >= 6, "{rows:?}");
    let mut once = picture(&[".....", ".###.", ".###.", ".###.", "....."]);
    thin(&mut once, 1);
    let mut full = picture(&[".....", ".###.", ".###.", ".###.", "....."]);
    thin(&mut full, 0);
    assert!(once.count() >= full.count());
}

#[test]
fn operators_run_through_the_abi() {
    let img = Image::from_fn(12, 7, |x, y| {
        if (1..11).contains(&x) && (1..6).contains(&y) {
            255u8
        } else {
            0
        }
    });
    for op in ["thin", "skeletonize"] {
        let out = match op {
            "thin" => testing::run(
                &Thin,
                &[("image", img.clone().into())],
                &[("max_iterations", Value::Int(0))],
            ),
            _ => testing::run(&Skeletonize, &[("image", img.clone().into())], &[]),
        }
        .unwrap();
        let got = out.image("image").as_gray8().unwrap();
        assert!(got.pixels().iter().all(|&v| v == 0 || v == 255));
        let on = got.pixels().iter().filter(|&&v| v == 255).count();
        assert!(on > 0 && on < 50, "{op}: {on}");
    }
    let nan = Image::from_vec(1, 1, vec![f32::NAN]);
    let out = testing::run(&Skeletonize, &[("image", nan.into())], &[]).unwrap();
    assert_eq!(out.image("image").as_gray8().unwrap().pixels(), &[255]);
}

/// The number of 8-connected components of the true pixels.
fn components(img: &Padded) -> usize {
    let (w, h) = (img.width, img.height);
    let mut seen = vec![false; w * h];
    let mut count = 0;
    for start in 0..w * h {
        if seen[start] || !img.get(start % w, start / w) {
            continue;
        }
        count += 1;
        seen[start] = true;
        let mut stack = vec![start];
        while let Some(p) = stack.pop() {
            let (x, y) = ((p % w) as isize, (p / w) as isize);
            for dy in -1..=1isize {
                for dx in -1..=1isize {
                    let (qx, qy) = (x + dx, y + dy);
                    if qx < 0 || qy < 0 || qx >= w as isize || qy >= h as isize {
                        continue;
                    }
                    let q = qy as usize * w + qx as usize;
                    if !seen[q] && img.get(qx as usize, qy as usize) {
                        seen[q] = true;
                        stack.push(q);
                    }
                }
            }
        }
    }
    count
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn thinning_removes_only_true_pixels_is_idempotent_and_keeps_components(
        (w, h) in (1usize..24, 1usize..24),
        seed in any::<u64>(),
        density in 30u64..90,
        zhang in any::<bool>(),
    ) {
        let mix = mmpipe_plugin_api::random::mix;
        let original = Padded::from_fn(w, h, |x, y| mix(seed ^ (y * w + x) as u64) % 100 < density);
        let mut once = original.clone();
        if zhang { skeletonize(&mut once) } else { thin(&mut once, 0) }
        for y in 0..h {
            for x in 0..w {
                prop_assert!(!once.get(x, y) || original.get(x, y));
            }
        }
        let mut twice = once.clone();
        if zhang { skeletonize(&mut twice) } else { thin(&mut twice, 0) }
        prop_assert_eq!(&twice, &once);
        if !zhang {
            // Guo-Hall preserves 8-connected components.
            prop_assert_eq!(components(&once), components(&original));
        }
    }
}
