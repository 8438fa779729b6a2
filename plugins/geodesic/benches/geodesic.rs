//! Benchmarks of the reconstruction kernel:
//!
//! * `reconstruct/<size>/<kind>`: reconstruction by dilation, 8-connected,
//!   of a sparse marker (one pixel in 500 at the mask's value) under a mask
//!   of smooth random hills (u8), the case that exercises the queue; and
//!   of the hysteresis of that mask (a binary reconstruction).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mmpipe_geodesic::hysteresis;
use mmpipe_geodesic::reconstruct::{reconstruct, Connectivity, Levels, Method};
use mmpipe_plugin_api::random::mix;
use std::hint::black_box;
use std::time::Duration;

/// Smooth random hills: a sum of a few sines of random phase, in 0..=255.
fn hills(w: usize, h: usize) -> Levels<u8> {
    let phase = |k: u64| (mix(k) % 1000) as f64 / 1000.0 * std::f64::consts::TAU;
    Levels::from_fn(w, h, |x, y| {
        let (fx, fy) = (x as f64 / 37.0, y as f64 / 29.0);
        let v = (fx + phase(1)).sin() + (fy + phase(2)).sin() + ((fx + fy) / 3.0 + phase(3)).sin();
        ((v + 3.0) / 6.0 * 255.0) as u8
    })
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("reconstruct");
    g.sample_size(10).measurement_time(Duration::from_secs(5));
    for size in [1024usize, 2048] {
        let mask = hills(size, size);
        let marker = Levels::from_fn(size, size, |x, y| {
            if mix((y * size + x) as u64) % 500 == 0 {
                mask.get(x, y)
            } else {
                0
            }
        });
        g.bench_function(
            BenchmarkId::new(format!("{size}x{size}"), "dilation u8, sparse marker"),
            |b| {
                b.iter(|| {
                    black_box(reconstruct(&marker, &mask, Method::Dilation, Connectivity::Eight).unwrap())
                })
            },
        );
        g.bench_function(
            BenchmarkId::new(format!("{size}x{size}"), "hysteresis 100/200"),
            |b| b.iter(|| black_box(hysteresis(&mask, 100.0, 200.0, Connectivity::Four))),
        );
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
