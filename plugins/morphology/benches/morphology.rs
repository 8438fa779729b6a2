//! Morphology kernels on a deterministic 4096 × 4096 image, single-threaded
//! and on every core (the SDK's scoped-thread driver standing in for the
//! host's pool; operators themselves never start threads).
//!
//! `cargo bench -p mmpipe-morphology`; medians are in
//! `target/criterion/<group>/<bench>/new/estimates.json`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mmpipe_morphology::kernels;
use mmpipe_plugin_api::parallel::{Serial, Threads};
use mmpipe_plugin_api::{Image, StructuringElement};
use std::hint::black_box;
use std::time::Duration;

const SIZE: usize = 4096;

/// SplitMix64: a reproducible noise image.
fn noise_u8() -> Image<u8> {
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let data = (0..SIZE * SIZE)
        .map(|_| {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            (z ^ (z >> 31)) as u8
        })
        .collect();
    Image::from_vec(SIZE, SIZE, data)
}

fn se(text: &str) -> StructuringElement {
    StructuringElement::parse(&text.into()).unwrap()
}

fn config() -> Criterion {
    Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
}

/// Benchmarks `run(parallel)` with one thread and with every core.
fn bench_pair(c: &mut Criterion, name: &str, mut run: impl FnMut(bool)) {
    let mut g = c.benchmark_group(name);
    for (label, parallel) in [("1t", false), ("all", true)] {
        g.bench_function(BenchmarkId::from_parameter(label), |b| b.iter(|| run(parallel)));
    }
    g.finish();
}

fn erode_dilate(c: &mut Criterion) {
    let img = noise_u8();
    let imgf = Image::from_vec(SIZE, SIZE, img.pixels().iter().map(|&p| f32::from(p)).collect());
    let all = Threads::available();
    let mut out = Image::<u8>::new(SIZE, SIZE);
    for (name, text, erosion) in [
        ("erode_u8_3x3", "square:3", true),
        ("erode_u8_15x15", "square:15", true),
        ("erode_u8_31x31", "square:31", true),
        ("dilate_u8_3x3", "square:3", false),
    ] {
        let s = se(text);
        bench_pair(c, name, |parallel| {
            let mut dst = out.view_mut();
            let src = black_box(img.view());
            match (erosion, parallel) {
                (true, false) => kernels::erode(&Serial, src, &s, &mut dst),
                (true, true) => kernels::erode(&all, src, &s, &mut dst),
                (false, false) => kernels::dilate(&Serial, src, &s, &mut dst),
                (false, true) => kernels::dilate(&all, src, &s, &mut dst),
            }
            .unwrap();
        });
    }
    let mut out = Image::<f32>::new(SIZE, SIZE);
    for (name, text) in [("erode_f32_3x3", "square:3"), ("erode_f32_15x15", "square:15")] {
        let s = se(text);
        bench_pair(c, name, |parallel| {
            let mut dst = out.view_mut();
            let src = black_box(imgf.view());
            if parallel {
                kernels::erode(&all, src, &s, &mut dst)
            } else {
                kernels::erode(&Serial, src, &s, &mut dst)
            }
            .unwrap();
        });
    }
}

fn gradient_laplacian(c: &mut Criterion) {
    let img = noise_u8();
    let imgf = Image::from_vec(SIZE, SIZE, img.pixels().iter().map(|&p| f32::from(p)).collect());
    let all = Threads::available();
    let s = se("square:3");
    let mut rho = Image::<f32>::new(SIZE, SIZE);
    let mut lap = Image::<f32>::new(SIZE, SIZE);
    bench_pair(c, "gradient_laplacian_u8_3x3", |parallel| {
        let (mut r, mut l) = (rho.view_mut(), lap.view_mut());
        let src = black_box(img.view());
        if parallel {
            kernels::gradient_laplacian(&all, src, &s, &mut r, &mut l)
        } else {
            kernels::gradient_laplacian(&Serial, src, &s, &mut r, &mut l)
        }
        .unwrap();
    });
    bench_pair(c, "gradient_laplacian_f32_3x3", |parallel| {
        let (mut r, mut l) = (rho.view_mut(), lap.view_mut());
        let src = black_box(imgf.view());
        if parallel {
            kernels::gradient_laplacian(&all, src, &s, &mut r, &mut l)
        } else {
            kernels::gradient_laplacian(&Serial, src, &s, &mut r, &mut l)
        }
        .unwrap();
    });
}

criterion_group! {
    name = benches;
    config = config();
    targets = erode_dilate, gradient_laplacian
}
criterion_main!(benches);
