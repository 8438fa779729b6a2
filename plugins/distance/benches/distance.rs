//! Kernel benchmarks at one thread and at every core, on deterministic
//! 4096×4096 binary images:
//!
//! * `*` (no suffix): independent random pixels, about 10% true (the
//!   comparison image of the performance targets);
//! * `*_blobs`: blobs covering 10% (smoothed noise above its 90% quantile,
//!   like the images of `dev/bench/peers.py`): distances up to ~75 px,
//!   where the Euclidean rows fall back to the envelope scan more often;
//! * `edt_sparse`: 0.01% true pixels, where the envelope scan does nearly
//!   all the work.
//!
//! `cargo bench -p mmpipe-distance`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mmpipe_distance::kernels::{self, Metric};
use mmpipe_plugin_api::parallel::{Parallel, Serial, Threads};
use mmpipe_plugin_api::Image;
use std::hint::black_box;
use std::time::Duration;

const SIZE: usize = 4096;

/// SplitMix64: a tiny deterministic generator, so every run and every
/// machine benchmarks the same image.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

/// A `SIZE`×`SIZE` binary image whose pixels are true (255) with
/// probability `fraction`.
fn random_binary(seed: u64, fraction: f64) -> Image<u8> {
    let mut rng = SplitMix(seed);
    let cut = (fraction * (1u64 << 53) as f64) as u64;
    let data = (0..SIZE * SIZE)
        .map(|_| if rng.next() >> 11 < cut { 255 } else { 0 })
        .collect();
    Image::from_vec(SIZE, SIZE, data)
}

/// Smoothed noise above its 90% quantile: blobs covering 10% of the image.
fn blobs(seed: u64) -> Image<u8> {
    let mut rng = SplitMix(seed);
    let mut a: Vec<f32> = (0..SIZE * SIZE)
        .map(|_| (rng.next() >> 40) as f32 / (1u64 << 24) as f32 - 0.5)
        .collect();
    let mut tmp = vec![0.0f32; SIZE * SIZE];
    for _ in 0..3 {
        box_blur(&a, &mut tmp, 6, true);
        box_blur(&tmp, &mut a, 6, false);
    }
    let mut sorted = a.clone();
    let k = SIZE * SIZE * 9 / 10;
    let (_, &mut cut, _) = sorted.select_nth_unstable_by(k, |x, y| x.total_cmp(y));
    Image::from_vec(
        SIZE,
        SIZE,
        a.iter().map(|&v| if v > cut { 255 } else { 0 }).collect(),
    )
}

/// Box mean of radius `r` along rows (`horizontal`) or columns, edges
/// replicated.
fn box_blur(src: &[f32], dst: &mut [f32], r: usize, horizontal: bool) {
    let (step, lines, line_step) = if horizontal {
        (1, SIZE, SIZE)
    } else {
        (SIZE, SIZE, 1)
    };
    for line in 0..lines {
        let at = |i: usize| src[line * line_step + i.min(SIZE - 1) * step];
        let mut sum: f64 = (0..=2 * r).map(|i| f64::from(at(i.saturating_sub(r)))).sum();
        for i in 0..SIZE {
            dst[line * line_step + i * step] = (sum / (2 * r + 1) as f64) as f32;
            sum += f64::from(at(i + r + 1)) - f64::from(at(i.saturating_sub(r)));
        }
    }
}

fn runners() -> Vec<(String, Box<dyn Parallel>)> {
    let all = Threads::available();
    vec![
        ("1-thread".to_string(), Box::new(Serial) as Box<dyn Parallel>),
        (format!("{}-threads", all.count()), Box::new(all)),
    ]
}

fn bench(c: &mut Criterion) {
    let dense = random_binary(1, 0.10);
    let other = random_binary(2, 0.10);
    let sparse = random_binary(3, 0.0001);
    let (blob_a, blob_b) = (blobs(4), blobs(5));
    let mut out = vec![0.0f32; SIZE * SIZE];

    let mut group = c.benchmark_group("distance_4096");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    for (name, par) in runners() {
        let par = par.as_ref();
        for (label, metric) in [
            ("edt", Metric::Euclidean),
            ("chessboard", Metric::Chessboard),
            ("cityblock", Metric::Cityblock),
        ] {
            group.bench_function(BenchmarkId::new(label, &name), |b| {
                b.iter(|| {
                    kernels::distance_transform(par, dense.view(), metric, true, &mut out, SIZE).unwrap();
                    black_box(&out);
                })
            });
        }
        for (label, metric) in [
            ("edt_blobs", Metric::Euclidean),
            ("chessboard_blobs", Metric::Chessboard),
            ("cityblock_blobs", Metric::Cityblock),
        ] {
            group.bench_function(BenchmarkId::new(label, &name), |b| {
                b.iter(|| {
                    kernels::distance_transform(par, blob_a.view(), metric, true, &mut out, SIZE).unwrap();
                    black_box(&out);
                })
            });
        }
        group.bench_function(BenchmarkId::new("delta_p_blobs", &name), |b| {
            b.iter(|| black_box(kernels::delta_p(par, blob_a.view(), blob_b.view(), 2.0, 5.0).unwrap()))
        });
        group.bench_function(BenchmarkId::new("edt_sparse", &name), |b| {
            b.iter(|| {
                kernels::distance_transform(par, sparse.view(), Metric::Euclidean, true, &mut out, SIZE)
                    .unwrap();
                black_box(&out);
            })
        });
        group.bench_function(BenchmarkId::new("delta_p", &name), |b| {
            b.iter(|| black_box(kernels::delta_p(par, dense.view(), other.view(), 2.0, 5.0).unwrap()))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
