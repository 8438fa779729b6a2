//! The fuzz smoke run of the test suite, on stable Rust: every target on its
//! seeds, on every saved regression input (`regressions/<target>/`, one file
//! per crash the fuzzer ever found), and on a fixed number of random
//! mutations of the seeds. Coverage-guided runs are `cargo fuzz` (see
//! docs/fuzzing.md); this keeps the targets compiling and their findings
//! fixed.

use super::*;
use mmpipe_host::SearchPath;
use mmpipe_plugin_api::random::SplitMix64;

/// The shipped plugins, loaded from the libraries this crate's
/// dev-dependencies build beside the test binary.
fn registry() -> &'static Registry {
    static REGISTRY: OnceLock<Registry> = OnceLock::new();
    REGISTRY.get_or_init(|| {
        let registry = Registry::load(&SearchPath::standard(&[]));
        for op in [
            "load",
            "gaussian",
            "erode",
            "symbol_map",
            "delta_p",
            "landmap",
            "scene",
        ] {
            assert_eq!(
                registry.providers(op).len(),
                1,
                "the plugin providing `{op}` is loaded"
            );
        }
        registry
    })
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `0..n` (0 for `n = 0`) by reducing one draw modulo `n`: the reduction
/// these tests' mutations are drawn with (not [`SplitMix64::below`]'s), so
/// that a salt always gives the same mutations.
fn below(rng: &mut SplitMix64, n: usize) -> usize {
    (rng.next_u64() % n.max(1) as u64) as usize
}

/// One to four byte-level edits: flip, overwrite, insert, delete, or
/// splice in a piece of another seed.
fn mutate(seed: &[u8], other: &[u8], rng: &mut SplitMix64) -> Vec<u8> {
    let mut out = seed.to_vec();
    for _ in 0..=below(rng, 4) {
        let at = below(rng, out.len() + 1);
        match below(rng, 5) {
            0 if at < out.len() => out[at] ^= 1 << below(rng, 8),
            1 if at < out.len() => out[at] = rng.next_u64() as u8,
            2 => out.insert(at, *b"=[]{}\"\n0.9-:x,".get(below(rng, 14)).unwrap_or(&b'0')),
            3 if at < out.len() => {
                out.remove(at);
            }
            _ if !other.is_empty() => {
                let from = below(rng, other.len());
                let len = below(rng, other.len() - from + 1).min(64);
                out.splice(at..at, other[from..from + len].iter().copied());
            }
            _ => {}
        }
    }
    out
}

/// A target body.
type Target = fn(&Registry, &[u8]);

fn smoke(target: Target, seeds: &[Vec<u8>], mutations: usize, salt: u64) {
    let registry = registry();
    for seed in seeds {
        target(registry, seed);
    }
    let mut rng = SplitMix64::new(salt);
    for _ in 0..mutations {
        let seed = &seeds[below(&mut rng, seeds.len())];
        let other = &seeds[below(&mut rng, seeds.len())];
        target(registry, &mutate(seed, other, &mut rng));
    }
}

/// The saved crash inputs of a target.
fn regressions(target: &str) -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("regressions")
        .join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.sort();
    files
        .iter()
        .map(|f| std::fs::read(f).expect("regression input"))
        .collect()
}

fn files_in(dir: &Path, ext: &str) -> Vec<Vec<u8>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("seed folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .collect();
    paths.sort();
    paths.iter().map(|p| std::fs::read(p).expect("seed")).collect()
}

/// Seeds of the pipeline target: the shipped pipelines and the corpus of
/// broken ones the diagnostics tests use.
pub(crate) fn pipeline_seeds() -> Vec<Vec<u8>> {
    let mut seeds = files_in(&repo().join("pipelines"), "toml");
    seeds.extend(files_in(&repo().join("tests/pipelines/broken"), "toml"));
    seeds.push(b"[nodes.a]\nop = \"gaussian\"\nsigma = 1.0\n\0a.sigma=2\n".to_vec());
    seeds
}

/// Seeds of the readers target: one small valid file per reader.
pub(crate) fn reader_seeds() -> Vec<Vec<u8>> {
    let with = |reader: usize, body: &[u8]| {
        let mut v = vec![reader as u8];
        v.extend_from_slice(body);
        v
    };
    let pgm = b"P5\n3 2\n255\n\x00\x10\x20\x30\x40\x50".to_vec();
    let npy = {
        let mut u = Unstructured::new(&[7, 8, 9, 10, 11, 12]);
        npy(&mut u, PixelFormat::Gray8, 3, 2).expect("npy")
    };
    let map = b"type octile\nheight 3\nwidth 4\nmap\n....\n.@T.\n....\n";
    let scen = b"version 1\n0\tm.map\t4\t3\t0\t0\t3\t2\t3.82842712\n";
    let mut yaml = b"image: map.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n\
                     occupied_thresh: 0.65\nfree_thresh: 0.196\n\0"
        .to_vec();
    yaml.extend_from_slice(b"P5\n3 2\n255\n\xfe\xfe\x00\xfe\xcd\xfe");
    let mut png = Vec::new();
    // A minimal valid PNG header, enough for the decoder to go deep.
    png.extend_from_slice(
        b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00\x00\x02\x00\x00\x00\x02\x08\x00\x00\x00\x00",
    );
    vec![
        with(0, &png),
        with(1, &pgm),
        with(2, b"\xff\xd8\xff\xe0\x00\x10JFIF\x00"),
        with(3, b"II*\x00\x08\x00\x00\x00"),
        with(4, &npy),
        with(5, &pgm),
        with(6, map),
        with(7, scen),
        with(8, &yaml),
    ]
}

/// Seeds of the operators target: a few structured byte strings.
pub(crate) fn operator_seeds() -> Vec<Vec<u8>> {
    let mut rng = SplitMix64::new(7);
    (0..24)
        .map(|i| (0..64 + 16 * i).map(|_| rng.next_u64() as u8).collect())
        .collect()
}

#[test]
fn the_pipeline_target_survives_its_seeds_regressions_and_mutations() {
    let mut seeds = pipeline_seeds();
    seeds.extend(regressions("pipeline"));
    smoke(pipeline, &seeds, 400, 1);
}

#[test]
fn the_readers_target_survives_its_seeds_regressions_and_mutations() {
    let mut seeds = reader_seeds();
    seeds.extend(regressions("readers"));
    smoke(readers, &seeds, 400, 2);
}

#[test]
fn the_operators_target_survives_its_seeds_regressions_and_mutations() {
    let mut seeds = operator_seeds();
    seeds.extend(regressions("operators"));
    smoke(operators, &seeds, 300, 3);
}

/// Issue 14: `mmpipe validate` refuses every parameter value that `run`
/// would refuse. For every operator the fuzzer can call, random parameter
/// sets (mostly near the declared bounds, some outside them) go through the
/// validator; whenever it accepts, the run must not fail with an
/// invalid-parameter error (the target turns that into a panic).
#[test]
fn issue_14_validate_refuses_every_parameter_value_run_would_refuse() {
    let registry = registry();
    let mut names: Vec<&str> = registry
        .op_names()
        .filter(|n| callable(&registry.providers(n)[0].schema))
        .collect();
    names.sort_unstable();
    assert!(names.len() >= 20, "most operators are callable: {names:?}");
    let mut rng = SplitMix64::new(14);
    for name in names {
        for _ in 0..48 {
            let data: Vec<u8> = (0..256).map(|_| rng.next_u64() as u8).collect();
            crate::operator(registry, name, &data);
        }
    }
}

/// Replays one input file (`MMPIPE_FUZZ_REPLAY=target:path`), for looking
/// into a finding with `MMPIPE_FUZZ_SHOW=1`; without the variable it checks
/// that the replay plumbing finds every target by name.
#[test]
fn replay_one_input_when_asked() {
    let targets: [(&str, Target); 3] = [
        ("pipeline", pipeline),
        ("readers", readers),
        ("operators", operators),
    ];
    let Ok(spec) = std::env::var("MMPIPE_FUZZ_REPLAY") else {
        for (name, _) in targets {
            assert!(repo()
                .join("dev/fuzz/fuzz_targets")
                .join(format!("{name}.rs"))
                .exists());
        }
        return;
    };
    let (name, path) = spec.split_once(':').expect("MMPIPE_FUZZ_REPLAY=target:path");
    let target = targets.iter().find(|(n, _)| *n == name).expect("a target name").1;
    target(registry(), &std::fs::read(path).expect("the input file"));
}

#[test]
fn every_shipped_plugin_links_and_every_operator_is_reachable_or_covered() {
    let registry = registry();
    let callable: Vec<&str> = registry
        .op_names()
        .filter(|n| callable(&registry.providers(n)[0].schema))
        .collect();
    for op in [
        "gaussian",
        "erode",
        "gradient",
        "symbol_map",
        "delta_p",
        "landmap",
        "astar",
    ] {
        assert!(callable.contains(&op), "{op} is fuzzed");
    }
    for (reader, _) in READERS {
        assert!(registry.providers(reader).len() == 1, "{reader} is linked");
    }
}
