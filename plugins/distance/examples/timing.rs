use mmpipe_distance::kernels::{self, Metric};
use mmpipe_distance::par::{Parallel, Serial, Threads};
use mmpipe_plugin_api::Image;
use std::time::Instant;
const SIZE: usize = 4096;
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
fn random_binary(seed: u64, fraction: f64) -> Image<u8> {
    let mut rng = SplitMix(seed);
    let cut = (fraction * (1u64 << 53) as f64) as u64;
    Image::from_vec(
        SIZE,
        SIZE,
        (0..SIZE * SIZE)
            .map(|_| if rng.next() >> 11 < cut { 255 } else { 0 })
            .collect(),
    )
}
fn t(name: &str, mut f: impl FnMut()) {
    if let Ok(only) = std::env::var("ONLY") {
        if !name.contains(&only) {
            return;
        }
    }
    let mut best = f64::MAX;
    for _ in 0..15 {
        let s = Instant::now();
        f();
        best = best.min(s.elapsed().as_secs_f64());
    }
    println!("{name:30} {:8.1} ms", best * 1e3);
}
fn main() {
    let dense = random_binary(1, 0.10);
    let other = random_binary(2, 0.10);
    let sparse = random_binary(3, 0.0001);
    let blobs = {
        let g = image::open("/tmp/dtout/blobs4096.png").unwrap().to_luma8();
        Image::from_vec(SIZE, SIZE, g.into_raw())
    };
    let mut out = vec![0.0f32; SIZE * SIZE];
    let which: Vec<String> = std::env::args().skip(1).collect();
    for (pn, par) in [("1t", &Serial as &dyn Parallel), ("2t", &Threads::new(2))] {
        if !which.is_empty() && !which.iter().any(|w| w == pn) {
            continue;
        }
        t(&format!("{pn} vertical"), || {
            std::hint::black_box(kernels::vertical_pass(par, dense.view(), true).unwrap());
        });
        for (n, m) in [
            ("edt", Metric::Euclidean),
            ("cb", Metric::Chessboard),
            ("city", Metric::Cityblock),
        ] {
            t(&format!("{pn} {n}"), || {
                kernels::distance_transform(par, dense.view(), m, true, &mut out, SIZE).unwrap()
            });
        }
        t(&format!("{pn} edt sparse"), || {
            kernels::distance_transform(par, sparse.view(), Metric::Euclidean, true, &mut out, SIZE).unwrap()
        });
        for (n, m) in [
            ("edt", Metric::Euclidean),
            ("cb", Metric::Chessboard),
            ("city", Metric::Cityblock),
        ] {
            t(&format!("{pn} blobs {n}"), || {
                kernels::distance_transform(par, blobs.view(), m, true, &mut out, SIZE).unwrap()
            });
        }
        t(&format!("{pn} delta_p"), || {
            std::hint::black_box(kernels::delta_p(par, dense.view(), other.view(), 2.0, 5.0).unwrap());
        });
    }
}
