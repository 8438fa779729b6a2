use super::*;
use mmpipe_plugin_api::testing::{self, TestInput};
use mmpipe_plugin_api::{schema_of, ErrorKind, Image, OwnedImage, ParamEnum, ParamType, Params, Value};
use proptest::prelude::*;
use std::path::{Path, PathBuf};

fn fixtures(test: &str) -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/fixtures");
    if dir.join("cases.json").is_file() {
        Some(dir)
    } else {
        testing::missing_data(test, &dir);
        None
    }
}

fn read_png(path: &Path) -> Image<u8> {
    let img = image::open(path).unwrap().to_luma8();
    Image::from_vec(img.width() as usize, img.height() as usize, img.into_raw())
}

fn read_npy_f32(path: &Path) -> Image<f32> {
    let bytes = std::fs::read(path).unwrap();
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
    assert!(header.contains("'<f4'"), "{header}");
    let dims: Vec<usize> = header
        .split("'shape': (")
        .nth(1)
        .unwrap()
        .split(')')
        .next()
        .unwrap()
        .split(',')
        .filter_map(|d| d.trim().parse().ok())
        .collect();
    let data = bytes[10 + header_len..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    Image::from_vec(dims[1], dims[0], data)
}

#[test]
fn symbol_map_fixture_cases() {
    let Some(dir) = fixtures("segmentation::tests::symbol_map_fixture_cases") else {
        return;
    };
    let cases: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("cases.json")).unwrap()).unwrap();
    let mut checked = 0;
    for case in cases["cases"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["op"] == "symbol_map")
    {
        let id = case["id"].as_str().unwrap();
        let gradient = read_npy_f32(&dir.join(case["inputs"]["gradient"].as_str().unwrap()));
        let laplacian = read_npy_f32(&dir.join(case["inputs"]["laplacian"].as_str().unwrap()));
        let threshold = match &case["params"]["threshold"] {
            serde_json::Value::String(s) => Value::Str(s.clone()),
            serde_json::Value::Object(m) => {
                let (k, v) = m.iter().next().unwrap();
                Value::Table(vec![(k.clone(), Value::Float(v.as_f64().unwrap()))])
            }
            other => panic!("{id}: {other}"),
        };
        let out = testing::run(
            &SymbolMap,
            &[("gradient", gradient.into()), ("laplacian", laplacian.into())],
            &[("threshold", threshold)],
        )
        .unwrap();
        let expected = read_png(&dir.join(case["expected"].as_str().unwrap()));
        let actual = out.image("image").as_gray8().unwrap().clone();
        let wrong = actual
            .pixels()
            .iter()
            .zip(expected.pixels())
            .filter(|(a, e)| a != e)
            .count();
        assert_eq!(wrong, 0, "{id}: {wrong} pixels differ");
        let mgt = case["mgt"].as_f64().unwrap();
        assert!(
            (out.scalar("mgt") - mgt).abs() <= 0.05 + 1e-6 * mgt,
            "{id}: mgt {} vs {mgt}",
            out.scalar("mgt")
        );
        checked += 1;
    }
    assert_eq!(checked, 9);
}

/// The fixtures' ideal edge maps are the inner boundaries of their masks.
#[test]
fn boundary_matches_the_fixture_boundaries() {
    let Some(dir) = fixtures("segmentation::tests::boundary_matches_the_fixture_boundaries") else {
        return;
    };
    let mut checked = 0;
    for entry in std::fs::read_dir(dir.join("inputs")).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let Some(stem) = name.strip_suffix("_mask.png") else {
            continue;
        };
        if stem.ends_with("_eroded") {
            continue;
        }
        let mask = read_png(&path);
        let expected = read_png(&dir.join(format!("inputs/{stem}_boundary.png")));
        let out = testing::run(&Boundary, &[("mask", mask.into())], &[]).unwrap();
        assert_eq!(out.image("image").as_gray8().unwrap(), &expected, "{stem}");
        checked += 1;
    }
    assert!(checked >= 4);
}

#[test]
fn eq6_levels() {
    let g = Image::from_vec(4, 1, vec![0.0f32, 5.0, 5.0, 10.0]);
    let l = Image::from_vec(4, 1, vec![1.0f32, 1.0, -1.0, 0.0]);
    let out = testing::run(
        &SymbolMap,
        &[
            ("gradient", TestInput::Image(OwnedImage::GrayF32(g))),
            ("laplacian", l.into()),
        ],
        &[(
            "threshold",
            Value::Table(vec![("absolute".into(), Value::Float(5.0))]),
        )],
    )
    .unwrap();
    assert_eq!(
        out.image("image").as_gray8().unwrap().pixels(),
        &[128, 255, 0, 255]
    );
    assert_eq!(out.scalar("mgt"), 5.0);
}

#[test]
fn rules() {
    let symbols = Image::from_vec(3, 1, vec![0u8, 128, 255]);
    let run = |rule: &str, mgt: Option<f64>| {
        let mut inputs: Vec<(&str, TestInput)> = vec![("symbols", symbols.clone().into())];
        if let Some(m) = mgt {
            inputs.push(("mgt", Value::Float(m).into()));
        }
        testing::run(&BinarizeSymbols, &inputs, &[("rule", Value::Str(rule.into()))])
            .map(|o| o.image("image").as_gray8().unwrap().pixels().to_vec())
    };
    assert_eq!(run("edges", None).unwrap(), [255, 0, 255]);
    assert_eq!(run("bright", None).unwrap(), [0, 0, 255]);
    assert_eq!(run("dark", None).unwrap(), [255, 0, 0]);
    assert_eq!(run("paper", Some(100.0)).unwrap(), [0, 255, 255]);
    assert_eq!(run("paper", Some(200.0)).unwrap(), [0, 0, 255]);
    let e = run("paper", None).unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidParam);
    assert_eq!(
        e.message,
        "rule \"paper\" compares with MGT: connect the `mgt` input"
    );
    assert_eq!(
        run("majority", None).unwrap_err().message,
        "parameter `rule` cannot be \"majority\""
    );
}

/// The rule `mmpipe validate` applies between `rule` and the `mgt` input
/// (`None` = accepted).
#[test]
fn rule_paper_needs_the_mgt_input_before_running() {
    let schema = schema_of(&BinarizeSymbols);
    let check = |rule: Rule, mgt_connected: bool| {
        BinarizeSymbolsParams { rule }
            .check(&CheckContext::new(&schema, &[true, mgt_connected]))
            .err()
    };
    for name in Rule::NAMES {
        let rule = Rule::from_name(name).unwrap();
        assert_eq!(check(rule, true), None, "{name}");
    }
    for rule in [Rule::Edges, Rule::Bright, Rule::Dark] {
        assert_eq!(check(rule, false), None, "{rule:?}");
    }
    let e = check(Rule::Paper, false).unwrap();
    assert_eq!(e.param, "rule");
    assert_eq!(
        e.to_string(),
        "rule \"paper\" compares with MGT: connect the `mgt` input"
    );
}

#[test]
fn connectivity_is_4_or_8() {
    let s = schema_of(&Boundary);
    let spec = s.find_param("connectivity").unwrap();
    assert_eq!(spec.default, Some(Value::Int(8)));
    assert_eq!(
        spec.ty.describe_constraint("connectivity").unwrap(),
        "one of 4, 8"
    );
    let mask = Image::from_vec(3, 3, vec![0u8, 255, 0, 255, 255, 255, 0, 255, 0]);
    let run = |c: i64| {
        testing::run(
            &Boundary,
            &[("mask", mask.clone().into())],
            &[("connectivity", Value::Int(c))],
        )
    };
    for bad in [6, 5, 3, 9] {
        let e = run(bad).unwrap_err();
        assert_eq!(e.kind, ErrorKind::InvalidParam);
        assert_eq!(e.message, format!("parameter `connectivity` cannot be {bad}"));
    }
    let four = run(4).unwrap();
    let eight = run(8).unwrap();
    // The centre has only true 4-neighbours, but false diagonal ones.
    assert_eq!(
        four.image("image").as_gray8().unwrap().pixels(),
        &[0, 255, 0, 255, 0, 255, 0, 255, 0]
    );
    assert_eq!(
        eight.image("image").as_gray8().unwrap().pixels(),
        &[0, 255, 0, 255, 255, 255, 0, 255, 0]
    );
}

#[test]
fn the_threshold_choice_keeps_its_variants() {
    let s = schema_of(&SymbolMap);
    let spec = s.find_param("threshold").unwrap();
    assert_eq!(spec.doc, "The morphological gradient threshold MGT.");
    assert_eq!(
        spec.default,
        Some(Value::Table(vec![("fraction_of_max".into(), Value::Float(0.9))]))
    );
    let ParamType::Choice(variants) = &spec.ty else {
        panic!("threshold is a choice")
    };
    let variants: Vec<_> = variants
        .iter()
        .map(|v| (v.name.as_str(), v.value, v.doc.as_str()))
        .collect();
    assert_eq!(
        variants,
        [
            (
                "fraction_of_max",
                Some((Some(0.0), Some(1.0))),
                "MGT = f * max rho"
            ),
            ("absolute", Some((Some(0.0), None)), "MGT = v"),
            ("mean", None, "MGT = mean of rho"),
        ]
    );
    let g = Image::from_vec(2, 1, vec![1.0f32, 3.0]);
    let run = |threshold: Value| {
        testing::run(
            &SymbolMap,
            &[("gradient", g.clone().into()), ("laplacian", g.clone().into())],
            &[("threshold", threshold)],
        )
    };
    assert_eq!(run(Value::from("mean")).unwrap().scalar("mgt"), 2.0);
    let e = run(Value::Table(vec![("fraction_of_max".into(), Value::Float(1.5))])).unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidParam);
    assert_eq!(e.message, "`fraction_of_max` = 1.5 is out of range");
    let e = run(Value::Table(vec![("absolute".into(), Value::Float(-1.0))])).unwrap_err();
    assert_eq!(e.message, "`absolute` = -1 is out of range");
    let e = run(Value::Table(vec![("median".into(), Value::Float(1.0))])).unwrap_err();
    assert_eq!(e.message, "parameter `threshold` has no variant `median`");
}

#[test]
fn issue_18_each_rules_row_kernel_agrees_with_the_rule_on_every_symbol() {
    let symbols: Vec<u8> = (0..=255u8).collect();
    let mut row = vec![0u8; 256];
    let thresholds = [
        f64::NAN,
        f64::NEG_INFINITY,
        -3.0,
        0.0,
        0.5,
        1.0,
        127.5,
        128.0,
        200.25,
        255.0,
        255.5,
        1e9,
    ];
    for rule in [Rule::Paper, Rule::Edges, Rule::Bright, Rule::Dark] {
        for &mgt in &thresholds {
            rule.apply_row(&symbols, mgt, &mut row);
            for m in 0..=255u8 {
                let want = if rule.apply(m, mgt) { 255 } else { 0 };
                assert_eq!(row[m as usize], want, "{rule:?} m {m} mgt {mgt}");
            }
        }
    }
}

proptest! {
    #[test]
    fn boundary_is_mask_minus_its_erosion(w in 1usize..12, h in 1usize..12, seed in any::<u64>()) {
        let mask = Image::from_fn(w, h, |x, y| {
            let s = (seed ^ (x as u64 * 0x9E37_79B9) ^ (y as u64 * 0x85EB_CA6B)).wrapping_mul(6364136223846793005);
            if (s >> 33) % 3 == 0 { 0 } else { 255 }
        });
        let mut out = vec![0u8; w * h];
        inner_boundary(&mask.view(), true, &mut out);
        for y in 0..h {
            for x in 0..w {
                let inside = mask.get(x, y) != 0;
                let mut eroded = inside;
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                        if nx >= 0 && ny >= 0 && nx < w as i64 && ny < h as i64 && mask.get(nx as usize, ny as usize) == 0 {
                            eroded = false;
                        }
                    }
                }
                prop_assert_eq!(out[y * w + x] == 255, inside && !eroded);
            }
        }
    }

    #[test]
    fn issue_18_the_row_kernel_gives_the_reference_boundary(
        w in 1usize..300,
        h in 1usize..12,
        eight in any::<bool>(),
        density in 1u64..6,
        seed in any::<u64>(),
    ) {
        let mask = Image::from_fn(w, h, |x, y| {
            let s = (seed ^ (x as u64 * 0x9E37_79B9) ^ (y as u64 * 0x85EB_CA6B)).wrapping_mul(6364136223846793005);
            // Any non-zero value is true, not only 255.
            if (s >> 33) % density == 0 { 0 } else { 1 + ((s >> 40) % 255) as u8 }
        });
        let mut reference = vec![0u8; w * h];
        inner_boundary(&mask.view(), eight, &mut reference);
        let mut scratch = vec![0u8; w];
        let mut row = vec![0u8; w];
        for y in 0..h {
            boundary_row(&mask.view(), y, eight, &mut scratch, &mut row);
            prop_assert_eq!(&row[..], &reference[y * w..(y + 1) * w], "row {}", y);
            // The baseline build too, on a CPU where the operator runs the
            // AVX2 one.
            row.fill(7);
            super::boundary_row_in(&mask.view(), y, eight, &mut scratch, &mut row);
            prop_assert_eq!(&row[..], &reference[y * w..(y + 1) * w], "row {} (baseline)", y);
        }
    }

    #[test]
    fn issue_18_the_f32_threshold_compares_as_f64_does(mgt in any::<f64>(), rho in any::<f32>(), near in -3i32..=3) {
        let c = f32_ceil(mgt);
        // Values near the threshold, where rounding could differ.
        let around = f32::from_bits((mgt as f32).to_bits().wrapping_add(near as u32));
        for r in [rho, around, mgt as f32, -(mgt as f32)] {
            prop_assert_eq!(r < c, f64::from(r) < mgt, "rho {} mgt {} c {}", r, mgt, c);
        }
    }

    #[test]
    fn issue_18_the_symbol_row_gives_the_reference_map(w in 1usize..40, h in 1usize..6, f in 0.0f64..1.0, seed in any::<u64>()) {
        let value = |x: usize, y: usize, k: u64| {
            let s = (seed ^ k ^ (x as u64 * 0x9E37_79B9) ^ (y as u64 * 0x85EB_CA6B)).wrapping_mul(6364136223846793005);
            ((s >> 40) % 512) as f32 / 7.0 - 20.0
        };
        let gradient = Image::from_fn(w, h, |x, y| value(x, y, 1).abs());
        let laplacian = Image::from_fn(w, h, |x, y| value(x, y, 2));
        let mgt = Threshold::FractionOfMax(f).resolve(&gradient.view());
        let mut reference = vec![0u8; w * h];
        symbol_map(&gradient.view(), &laplacian.view(), mgt, &mut reference);
        let mut row = vec![0u8; w];
        for y in 0..h {
            symbol_row(gradient.view().row(y), laplacian.view().row(y), f32_ceil(mgt), &mut row);
            prop_assert_eq!(&row[..], &reference[y * w..(y + 1) * w]);
        }
    }

    #[test]
    fn issue_18_the_lane_maximum_is_the_plain_fold(values in proptest::collection::vec(
        prop_oneof![any::<f32>(), Just(0.0f32), Just(-0.0f32), Just(f32::NAN), -5.0f32..5.0], 0..70)) {
        let plain = values.iter().fold(f32::NEG_INFINITY, |m, &v| if v > m { v } else { m });
        let fast = row_max(&values);
        prop_assert_eq!(fast.to_bits(), plain.to_bits(), "{:?}", values);
    }
}

#[test]
fn zero_crossings_mark_one_pixel_per_sign_change_where_the_gradient_is_strong() {
    let lap = |v: Vec<f32>| Image::from_vec(v.len(), 1, v);
    let run = |laplacian: Image<f32>, gradient: Image<f32>, f: f64| {
        let out = testing::run(
            &ZeroCrossings,
            &[("gradient", gradient.into()), ("laplacian", laplacian.into())],
            &[(
                "threshold",
                Value::Table(vec![("fraction_of_max".into(), Value::Float(f))]),
            )],
        )
        .unwrap();
        out.image("image").as_gray8().unwrap().pixels().to_vec()
    };
    let strong = Image::from_vec(6, 1, vec![1.0f32; 6]);
    // 2, 1 | -1, -2: the crossing is marked on the pixel nearer zero.
    assert_eq!(
        run(lap(vec![2.0, 1.0, -3.0, -2.0, -2.0, -2.0]), strong.clone(), 0.5),
        vec![0, 255, 0, 0, 0, 0]
    );
    assert_eq!(
        run(lap(vec![2.0, 3.0, -1.0, -2.0, -2.0, -2.0]), strong.clone(), 0.5),
        vec![0, 0, 255, 0, 0, 0]
    );
    // An exact zero between opposite signs is the crossing.
    assert_eq!(
        run(lap(vec![2.0, 0.0, -2.0, -2.0, -2.0, -2.0]), strong.clone(), 0.5),
        vec![0, 255, 0, 0, 0, 0]
    );
    // A weak gradient there removes it.
    let weak = Image::from_vec(6, 1, vec![1.0f32, 0.1, 1.0, 1.0, 1.0, 1.0]);
    assert_eq!(
        run(lap(vec![2.0, 1.0, -3.0, -2.0, -2.0, -2.0]), weak, 0.5),
        vec![0; 6]
    );
    // Vertical pairs count too.
    let col = Image::from_vec(1, 3, vec![-1.0f32, 4.0, 5.0]);
    let out = testing::run(
        &ZeroCrossings,
        &[
            ("gradient", Image::from_vec(1, 3, vec![1.0f32; 3]).into()),
            ("laplacian", col.into()),
        ],
        &[],
    )
    .unwrap();
    assert_eq!(out.image("image").as_gray8().unwrap().pixels(), &[255, 0, 0]);
}
