//! Benchmarks of the planning kernels:
//!
//! * `landmap/4096x4096`: land map of a 4096×4096 map with ~10 % random
//!   obstacles, `square:3`, step 8, until white (one thread and all cores);
//! * `frame/640x480`: one camera frame's worth of work, land map plus a
//!   weighted plan (Eq. 3, a = 0.1) across it; frames per second = 1 / time;
//! * `astar/<map>`: complete-planner queries on 512×512 Moving AI maps
//!   (problems spread over each scenario file), per query, with the planner
//!   reused and with a fresh planner per query (what the operator does),
//!   with λ = 0 (Jump Point Search, and plain A* for comparison) and with
//!   λ = 1 (A* weighted by a `square:3` land map).
//!
//! Inputs come from `shared/data/maps` when present; otherwise random maps
//! of the same size stand in (and the bench says so).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mmpipe_planning::astar::Planner;
use mmpipe_planning::landmap::{self, Options};
use mmpipe_planning::maps::{parse_map, parse_scen};
use mmpipe_planning::weighted;
use mmpipe_plugin_api::parallel::{Serial, Threads};
use mmpipe_plugin_api::random::mix;
use mmpipe_plugin_api::{Image, StructuringElement};
use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

const MAPS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data/maps");

fn random_map(w: usize, h: usize, percent: u64, seed: u64) -> Image<u8> {
    Image::from_fn(w, h, |x, y| {
        if mix(seed ^ mix((y * w + x) as u64)) % 100 < percent {
            0
        } else {
            255
        }
    })
}

fn bench_landmap(c: &mut Criterion) {
    let map = random_map(4096, 4096, 10, 1);
    let se = StructuringElement::rect(3, 3).unwrap();
    let opts = Options::default();
    let mut g = c.benchmark_group("landmap");
    g.sample_size(20).measurement_time(Duration::from_secs(8));
    g.throughput(Throughput::Elements((4096 * 4096) as u64));
    g.bench_function(BenchmarkId::new("4096x4096", "1 thread"), |b| {
        b.iter(|| landmap::landmap(&map.view(), &se, &opts, &Serial).unwrap())
    });
    let threads = Threads::available();
    g.bench_function(
        BenchmarkId::new("4096x4096", format!("{} threads", threads.count())),
        |b| b.iter(|| landmap::landmap(&map.view(), &se, &opts, &threads).unwrap()),
    );
    g.finish();
}

fn bench_frame(c: &mut Criterion) {
    // A frame-sized map: scattered blobs rather than salt noise, so the
    // land map has real corridors and the plan walks a long way.
    let (w, h) = (640, 480);
    let map = Image::from_fn(w, h, |x, y| {
        let cell = mix(((y / 40) * 16 + x / 40) as u64);
        let (cx, cy) = ((x % 40) as i64 - 20, (y % 40) as i64 - 20);
        if cell % 3 == 0 && cx * cx + cy * cy < 120 {
            0
        } else {
            255
        }
    });
    let se = StructuringElement::rect(3, 3).unwrap();
    let opts = Options::default();
    let land = landmap::landmap(&map.view(), &se, &opts, &Serial).unwrap();
    let free = |p: (usize, usize)| land.get(p.0, p.1) > 0;
    let (start, goal) = ((5, 5), (w - 6, h - 6));
    assert!(free(start) && free(goal));
    let path = weighted::plan(&land.view(), start, goal, 0.1, 100_000);
    eprintln!(
        "frame/640x480: the weighted plan takes {} steps ({})",
        path.points.len() - 1,
        path.status.as_str()
    );
    let mut g = c.benchmark_group("frame");
    g.sample_size(50);
    g.throughput(Throughput::Elements(1));
    g.bench_function("640x480 landmap+weighted_planner", |b| {
        b.iter(|| {
            let land = landmap::landmap(&map.view(), &se, &opts, &Serial).unwrap();
            black_box(weighted::plan(&land.view(), start, goal, 0.1, 100_000))
        })
    });
    g.finish();
}

fn bench_astar(c: &mut Criterion) {
    let mut g = c.benchmark_group("astar");
    g.sample_size(10).measurement_time(Duration::from_secs(6));
    for name in [
        "random/random512-10-0",
        "maze/maze512-8-0",
        "room/32room_000",
        "bg512/AR0011SR",
    ] {
        let map_path = Path::new(MAPS).join(format!("{name}.map"));
        let (map, problems) = match (
            std::fs::read_to_string(&map_path),
            std::fs::read_to_string(format!("{}.scen", map_path.display())),
        ) {
            (Ok(m), Ok(s)) => {
                let map = parse_map(&m).expect("valid map");
                let all = parse_scen(&s).expect("valid scen");
                // 50 problems spread over the file (so over all buckets).
                let n = all.len();
                let chosen: Vec<_> = (0..50).map(|k| all[k * n / 50].clone()).collect();
                (
                    map,
                    chosen.into_iter().map(|p| (p.start, p.goal)).collect::<Vec<_>>(),
                )
            }
            _ => {
                eprintln!(
                    "astar: {} not found, using a random 512x512 map",
                    map_path.display()
                );
                let map = random_map(512, 512, 10, 7);
                let free: Vec<(usize, usize)> = (0..512 * 512)
                    .filter(|&i| map.pixels()[i] != 0)
                    .map(|i| (i % 512, i / 512))
                    .collect();
                let pick = |k: u64| free[(mix(k) % free.len() as u64) as usize];
                (map, (0..50).map(|k| (pick(2 * k), pick(2 * k + 1))).collect())
            }
        };
        g.throughput(Throughput::Elements(problems.len() as u64));
        let mut planner = Planner::new(&map.view(), None, 0.0, 0);
        g.bench_function(BenchmarkId::new(name, "reused planner, 50 queries"), |b| {
            b.iter(|| {
                for &(s, t) in &problems {
                    black_box(planner.search(s, t));
                }
            })
        });
        g.bench_function(
            BenchmarkId::new(name, "reused planner, cell-by-cell A*, 50 queries"),
            |b| {
                b.iter(|| {
                    for &(s, t) in &problems {
                        black_box(planner.search_cell_by_cell(s, t));
                    }
                })
            },
        );
        let se = StructuringElement::rect(3, 3).unwrap();
        let land = landmap::landmap(&map.view(), &se, &Options::default(), &Serial).unwrap();
        let mut weighted = Planner::new(&map.view(), Some(&land.view()), 1.0, 0);
        g.bench_function(
            BenchmarkId::new(name, "reused planner, lambda 1, 50 queries"),
            |b| {
                b.iter(|| {
                    for &(s, t) in &problems {
                        black_box(weighted.search(s, t));
                    }
                })
            },
        );
        g.bench_function(BenchmarkId::new(name, "fresh planner, 50 queries"), |b| {
            b.iter(|| {
                for &(s, t) in &problems {
                    black_box(Planner::new(&map.view(), None, 0.0, 0).search(s, t));
                }
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench_landmap, bench_frame, bench_astar);
criterion_main!(benches);
