//! Kernel timings on a deterministic 4096 × 4096 image, one thread (the
//! SDK's serial band driver; the host's pool adds threads on top): `gaussian`
//! at σ = 1, 2, 5 for 8-bit images (the `f32` kernel as `u8`, the
//! fixed-point one the operator uses for 8-bit output as `u8_fixed`) and
//! float images, `variance` with 3 × 3 and
//! 15 × 15 windows. The peer comparison (OpenCV and others, at every thread
//! count) lives in `dev/bench/run-peers.sh`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mmpipe_filters::fixed::{self, FixedKernel};
use mmpipe_filters::kernels::{self, Border};
use mmpipe_filters::variance;
use mmpipe_plugin_api::parallel::Serial;
use mmpipe_plugin_api::Image;
use std::hint::black_box;
use std::time::Duration;

const SIZE: usize = 4096;

/// A "natural-like" 8-bit image: smooth gradients, a few discs and bars,
/// and hash noise (SplitMix64 of the pixel index), the same on every run.
fn test_image() -> Image<u8> {
    Image::from_fn(SIZE, SIZE, |x, y| {
        let mut z = (y * SIZE + x) as u64 ^ 0x9e37_79b9_7f4a_7c15;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        let noise = ((z ^ (z >> 31)) % 41) as f64 - 20.0;
        let (fx, fy) = (x as f64 / SIZE as f64, y as f64 / SIZE as f64);
        let mut v = 60.0 + 80.0 * fx + 40.0 * (fy * 9.0).sin();
        let (dx, dy) = (fx - 0.4, fy - 0.6);
        if dx * dx + dy * dy < 0.04 {
            v += 70.0;
        }
        if (x / 256) % 3 == 0 && (0.1..0.3).contains(&fy) {
            v -= 50.0;
        }
        (v + noise).clamp(0.0, 255.0) as u8
    })
}

fn bench(c: &mut Criterion) {
    let img8 = test_image();
    let imgf = Image::from_vec(SIZE, SIZE, img8.pixels().iter().map(|&v| f32::from(v)).collect());
    let mut out8 = Image::<u8>::new(SIZE, SIZE);
    let mut outf = Image::<f32>::new(SIZE, SIZE);

    let mut g = c.benchmark_group("gaussian");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    for sigma in [1.0, 2.0, 5.0] {
        let weights = kernels::gaussian_weights(sigma, 3.0);
        g.bench_with_input(BenchmarkId::new("u8", sigma), &weights, |b, w| {
            b.iter(|| {
                kernels::separable(&Serial, img8.view(), w, Border::Reflect101, &mut out8.view_mut())
                    .unwrap();
                black_box(out8.pixels()[0])
            })
        });
        let kernel = FixedKernel::new(&weights).expect("a fixed-point kernel");
        g.bench_with_input(BenchmarkId::new("u8_fixed", sigma), &kernel, |b, k| {
            b.iter(|| {
                fixed::separable(&Serial, img8.view(), k, Border::Reflect101, &mut out8.view_mut()).unwrap();
                black_box(out8.pixels()[0])
            })
        });
        g.bench_with_input(BenchmarkId::new("f32", sigma), &weights, |b, w| {
            b.iter(|| {
                kernels::separable(&Serial, imgf.view(), w, Border::Reflect101, &mut outf.view_mut())
                    .unwrap();
                black_box(outf.pixels()[0])
            })
        });
    }
    g.finish();

    let mut g = c.benchmark_group("variance");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    for size in [3, 15] {
        g.bench_with_input(BenchmarkId::new("u8", size), &size, |b, &n| {
            b.iter(|| {
                variance::local_variance(&Serial, img8.view(), n, &mut outf.view_mut()).unwrap();
                black_box(outf.pixels()[0])
            })
        });
        g.bench_with_input(BenchmarkId::new("f32", size), &size, |b, &n| {
            b.iter(|| {
                variance::local_variance(&Serial, imgf.view(), n, &mut outf.view_mut()).unwrap();
                black_box(outf.pixels()[0])
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
