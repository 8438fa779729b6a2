//! The bodies of mmpipe's fuzz targets.
//!
//! Each target drives the product through the same public interfaces a user
//! does — the pipeline reader and validator, the `load`/map readers run by
//! the executor, and every operator called through the plugin ABI with
//! parameters the validator accepted — and turns the two outcomes that are
//! always bugs into crashes: a panic (which the plugin trampolines would
//! otherwise turn into an error message) and an internal error (an operator
//! breaking its own schema's promises, or the host contradicting itself).
//! Refusals with a clear message are the expected outcome of most inputs.
//!
//! The bodies are plain functions of a plugin [`Registry`] and the input
//! bytes. The `cargo fuzz` crate in `dev/fuzz` calls them with the
//! plugins linked in as Rust libraries (so the fuzzer's coverage reaches
//! inside the operators); the test suite replays them on stable Rust, with
//! the shipped plugin libraries loaded the usual way, over seeds, random
//! mutations and every saved regression input (see docs/fuzzing.md).

use arbitrary::{Result as ArbResult, Unstructured};
use mmpipe_host::exec::RunOutput;
use mmpipe_host::{load_text, LoadOptions, Plan, Registry, RunError, Runtime};
use mmpipe_plugin_api::{ErrorKind, OpSchema, ParamType, PixelFormat, PortKind};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Largest image any fuzzed run may create, so that the fuzzer explores
/// logic rather than memory (the real limit is tested elsewhere).
pub const FUZZ_MAX_PIXELS: u64 = 1 << 20;

fn runtime() -> &'static Runtime {
    static RUNTIME: OnceLock<Runtime> = OnceLock::new();
    RUNTIME.get_or_init(|| {
        let mut runtime = Runtime::new(Some(2)).expect("thread pool");
        runtime.max_pixels = FUZZ_MAX_PIXELS;
        runtime
    })
}

/// A scratch folder of this process and thread (the test harness replays
/// targets on several threads at once).
fn scratch() -> PathBuf {
    thread_local! {
        static DIR: PathBuf = {
            let thread = format!("{:?}", std::thread::current().id());
            let name: String = thread.chars().filter(char::is_ascii_alphanumeric).collect();
            let dir = std::env::temp_dir().join(format!("mmpipe-fuzz-{}-{name}", std::process::id()));
            std::fs::create_dir_all(&dir).expect("scratch folder");
            dir
        };
    }
    DIR.with(Clone::clone)
}

/// Reads and validates arbitrary text as a pipeline; never runs it (a
/// fuzzed pipeline may name any path on the machine). Checks that every
/// refusal explains itself and that an accepted graph can be planned.
pub fn pipeline(registry: &Registry, data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    // An optional `--set` override after a NUL byte exercises that parser too.
    let (text, sets) = match text.split_once('\0') {
        Some((t, s)) => (t, s.lines().map(str::to_string).collect()),
        None => (text, Vec::new()),
    };
    let options = LoadOptions {
        sets,
        output_dir: Some(scratch()),
        inputs: Vec::new(),
        sequence: false,
        given: Vec::new(),
    };
    let checked = load_text("fuzz.toml", text, &scratch(), &options, registry);
    let rendered = mmpipe_host::diagnostic::render(&checked.problems, &checked.sources, false);
    for problem in &checked.problems {
        assert!(!problem.message.is_empty(), "a problem without a message");
    }
    match &checked.graph {
        Some(graph) => {
            assert!(!checked.has_errors(), "a graph despite errors:\n{rendered}");
            let plan = Plan::new(graph).expect("an accepted graph has no cycle");
            let _ = plan.live_after_each_step(graph);
        }
        None => assert!(checked.has_errors(), "refused without an error"),
    }
}

/// What a file reader gets: the operator and the file's extension.
pub const READERS: [(&str, &str); 9] = [
    ("load", "png"),
    ("load", "pgm"),
    ("load", "jpg"),
    ("load", "tif"),
    ("load", "npy"),
    ("load", "bin"),
    ("load_map", "map"),
    ("scenario", "scen"),
    ("load_occupancy", "yaml"),
];

/// Feeds arbitrary bytes to a file reader, run by the executor: the first
/// byte picks the reader, the rest is the file. For `load_occupancy` the
/// bytes up to the first NUL are the YAML and the rest the image it names.
pub fn readers(registry: &Registry, data: &[u8]) {
    let Some((&selector, body)) = data.split_first() else {
        return;
    };
    let (op, ext) = READERS[usize::from(selector) % READERS.len()];
    let dir = scratch();
    let file = format!("input.{ext}");
    let mut params = String::new();
    if op == "load_occupancy" {
        let (yaml, image) = match body.iter().position(|&b| b == 0) {
            Some(i) => (&body[..i], &body[i + 1..]),
            None => (body, &[][..]),
        };
        write(&dir.join(&file), yaml);
        write(&dir.join("map.pgm"), image);
    } else {
        write(&dir.join(&file), body);
    }
    if op == "scenario" {
        let _ = writeln!(params, "index = {}", selector / 16);
    }
    let text = format!("[nodes.read]\nop = \"{op}\"\npath = \"{file}\"\n{params}");
    let checked = load_text("readers.toml", &text, &dir, &LoadOptions::default(), registry);
    let Some(graph) = checked.graph else {
        // The file exists, so only a reader's own parameters can be refused:
        // `scenario` reads its file while validating, and refuses an index
        // past its problems.
        let index_refused = op == "scenario"
            && checked.problems.iter().all(|p| {
                p.code == mmpipe_host::Code::InvalidParam && p.message.starts_with("parameter `index`")
            });
        let rendered = mmpipe_host::diagnostic::render(&checked.problems, &checked.sources, false);
        assert!(index_refused, "the reader pipeline was refused:\n{rendered}");
        return;
    };
    expect_no_bug(runtime().run(&graph));
}

fn write(path: &Path, bytes: &[u8]) {
    std::fs::write(path, bytes).expect("write into the scratch folder");
}

/// Fails on the outcomes that are always bugs: a panic, an internal error,
/// and an operator refusing a parameter the validator accepted (validation
/// runs the operator's own parameter check, so that is a contradiction).
fn expect_no_bug(result: Result<RunOutput, Vec<RunError>>) {
    if let Err(errors) = result {
        for e in errors {
            if let RunError::Node { kind, .. } = &e {
                assert!(
                    !matches!(
                        kind,
                        ErrorKind::Panic | ErrorKind::Internal | ErrorKind::InvalidParam
                    ),
                    "{e}"
                );
            }
        }
    }
}

/// Operators the `operators` target can call: every image input it needs
/// can be fed from a file (scalar, path and table inputs come only from
/// other operators, and the readers target covers file-reading operators).
pub fn callable(schema: &OpSchema) -> bool {
    let reads_files = schema.params.iter().any(|p| p.ty == ParamType::InputPath);
    let fed = schema
        .inputs
        .iter()
        .all(|port| port.optional || matches!(port.kind, PortKind::Image(_)));
    fed && !reads_files
}

/// Calls one operator, chosen by the input, on images and parameters built
/// from the input, through the validator and the executor. Most parameter
/// sets are valid or nearly so (values near the bounds, the defaults left
/// out), so the run usually reaches the operator.
pub fn operators(registry: &Registry, data: &[u8]) {
    let _ = operators_inner(registry, &mut Unstructured::new(data));
}

fn operators_inner(registry: &Registry, u: &mut Unstructured<'_>) -> ArbResult<()> {
    let mut names: Vec<&str> = registry
        .op_names()
        .filter(|n| callable(&registry.providers(n)[0].schema))
        .collect();
    names.sort_unstable();
    let name = *u.choose(&names)?;
    call_operator(registry, name, u)
}

/// The `operators` target for one operator, chosen by the caller (see
/// [`callable`]): a property test runs it for every operator in turn.
pub fn operator(registry: &Registry, name: &str, data: &[u8]) {
    let _ = call_operator(registry, name, &mut Unstructured::new(data));
}

fn call_operator(registry: &Registry, name: &str, u: &mut Unstructured<'_>) -> ArbResult<()> {
    let schema = &registry.providers(name)[0].schema;
    let dir = scratch();
    let (w, h) = (u.int_in_range(1..=40usize)?, u.int_in_range(1..=40usize)?);
    let mut text = String::new();
    let mut inputs = Vec::new();
    for (k, port) in schema.inputs.iter().enumerate() {
        let PortKind::Image(formats) = &port.kind else {
            continue;
        };
        if port.optional && u.arbitrary()? {
            continue;
        }
        let format = *u.choose(formats)?;
        // Now and then a second input of another size.
        let (iw, ih) = if k > 0 && u.ratio(1, 8)? {
            (w + 1, h)
        } else {
            (w, h)
        };
        let file = format!("in{k}.npy");
        write(&dir.join(&file), &npy(u, format, iw, ih)?);
        let _ = write!(text, "[nodes.in{k}]\nop = \"load\"\npath = \"{file}\"\n\n");
        inputs.push(format!("{} = \"in{k}\"", port.name));
    }
    let _ = write!(
        text,
        "[nodes.op]\nop = \"{name}\"\ninputs = {{ {} }}\n",
        inputs.join(", ")
    );
    for param in &schema.params {
        if param.default.is_some() && u.ratio(1, 3)? {
            continue;
        }
        let _ = writeln!(text, "{} = {}", param.name, literal(u, &param.ty, w, h)?);
    }
    let options = LoadOptions {
        output_dir: Some(dir.clone()),
        ..LoadOptions::default()
    };
    if std::env::var_os("MMPIPE_FUZZ_SHOW").is_some() {
        // Reproducing a finding: the pipeline this input stands for.
        eprintln!("{text}");
    }
    let checked = load_text("operators.toml", &text, &dir, &options, registry);
    if let Some(graph) = checked.graph {
        expect_no_bug(runtime().run(&graph));
    } else {
        assert!(checked.has_errors(), "refused without an error:\n{text}");
    }
    Ok(())
}

/// A `.npy` file of `format` with pixels taken from the input (floats may
/// be NaN or infinite: operators must survive them).
fn npy(u: &mut Unstructured<'_>, format: PixelFormat, w: usize, h: usize) -> ArbResult<Vec<u8>> {
    let (descr, size) = match format {
        PixelFormat::Gray8 => ("|u1", 1),
        PixelFormat::Gray16 => ("<u2", 2),
        PixelFormat::GrayF32 => ("<f4", 4),
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': ({h}, {w}), }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    let n = w * h * size;
    // Pixels: a repeated pattern when the input runs short, so small
    // inputs still make structured images.
    let pattern = u.bytes(u.len().min(n))?;
    if pattern.is_empty() {
        out.resize(out.len() + n, 0);
    } else {
        out.extend(pattern.iter().cycle().take(n));
    }
    Ok(out)
}

/// A TOML literal for a parameter of type `ty`, mostly valid.
fn literal(u: &mut Unstructured<'_>, ty: &ParamType, w: usize, h: usize) -> ArbResult<String> {
    Ok(match ty {
        ParamType::Bool => u.arbitrary::<bool>()?.to_string(),
        ParamType::Int { allowed, .. } if !allowed.is_empty() && !u.ratio(1, 8)? => {
            u.choose(allowed)?.to_string()
        }
        ParamType::Int { min, max, odd, .. } => {
            let n = int_near(u, *min, *max)?;
            // Mostly odd where only odd values are allowed.
            if *odd && n % 2 == 0 && !u.ratio(1, 8)? {
                n.saturating_add(1).to_string()
            } else {
                n.to_string()
            }
        }
        ParamType::Float { min, max, .. } => float_literal(float_near(u, *min, *max)?),
        ParamType::Str => toml_string(&u.arbitrary::<String>()?),
        ParamType::Enum(values) => {
            if u.ratio(1, 16)? {
                toml_string(&u.arbitrary::<String>()?)
            } else {
                toml_string(u.choose(values)?)
            }
        }
        ParamType::StructuringElement => structuring_element(u)?,
        ParamType::Point => {
            let x = u.int_in_range(-2..=w as i64 + 1)?;
            let y = u.int_in_range(-2..=h as i64 + 1)?;
            format!("[{x}, {y}]")
        }
        ParamType::FloatList { min, max, len } => {
            let n = match len {
                Some(n) if !u.ratio(1, 8)? => *n,
                _ => u.int_in_range(0..=4)?,
            };
            let items: ArbResult<Vec<String>> = (0..n)
                .map(|_| float_near(u, *min, *max).map(float_literal))
                .collect();
            format!("[{}]", items?.join(", "))
        }
        ParamType::InputPath => toml_string("in0.npy"),
        ParamType::OutputPath => {
            let ext = *u.choose(&["png", "pgm", "npy", "tif", "csv", "json", "txt"])?;
            toml_string(&format!("out.{ext}"))
        }
        ParamType::Choice(variants) => {
            let v = u.choose(variants)?;
            match v.value {
                None => toml_string(&v.name),
                Some((min, max)) => {
                    format!("{{ {} = {} }}", v.name, float_literal(float_near(u, min, max)?))
                }
            }
        }
    })
}

fn int_near(u: &mut Unstructured<'_>, min: Option<i64>, max: Option<i64>) -> ArbResult<i64> {
    let lo = min.unwrap_or(-8);
    let hi = max.unwrap_or(lo.saturating_add(64)).max(lo);
    Ok(match u.int_in_range(0..=9)? {
        0 => lo,
        1 => hi,
        2 => lo.saturating_sub(1),
        3 => hi.saturating_add(1),
        4 => u.arbitrary()?,
        _ => u.int_in_range(lo..=hi.min(lo.saturating_add(64)))?,
    })
}

fn float_near(u: &mut Unstructured<'_>, min: Option<f64>, max: Option<f64>) -> ArbResult<f64> {
    let lo = min.unwrap_or(-4.0);
    let hi = max.unwrap_or(lo + 16.0).max(lo);
    Ok(match u.int_in_range(0..=11)? {
        0 => lo,
        1 => hi,
        2 => f64::NAN,
        3 => f64::INFINITY,
        4 => 1e-12,
        5 => 1e12,
        6 => u.arbitrary()?,
        _ => lo + (hi - lo) * f64::from(u.int_in_range(0..=1000u16)?) / 1000.0,
    })
}

fn float_literal(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{x:?}")
    }
}

fn structuring_element(u: &mut Unstructured<'_>) -> ArbResult<String> {
    // Mostly small sizes, sometimes even, zero, negative or large ones.
    let size = |u: &mut Unstructured<'_>| -> ArbResult<i64> {
        Ok(match u.int_in_range(0..=15)? {
            0 => 0,
            1 => -1,
            2 => u.int_in_range(2..=64)? * 2,
            3 => u.int_in_range(65..=301)?,
            _ => u.int_in_range(0..=7)? * 2 + 1,
        })
    };
    Ok(match u.int_in_range(0..=5)? {
        0 => toml_string(&format!("square:{}", size(u)?)),
        1 => toml_string(&format!("rect:{}x{}", size(u)?, size(u)?)),
        2 => toml_string(&format!("cross:{}", size(u)?)),
        3 => toml_string(&format!("disk:{}", size(u)? / 2)),
        4 => {
            let (rows, cols) = (u.int_in_range(0..=5)?, u.int_in_range(0..=5)?);
            let mut m = Vec::new();
            for _ in 0..rows {
                let row: ArbResult<Vec<String>> = (0..cols)
                    .map(|_| u.int_in_range(0..=1u8).map(|b| b.to_string()))
                    .collect();
                m.push(format!("[{}]", row?.join(", ")));
            }
            format!("[{}]", m.join(", "))
        }
        _ => toml_string(&u.arbitrary::<String>()?),
    })
}

/// A TOML basic string.
fn toml_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_control() => {
                let _ = write!(out, "\\u{:04X}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

#[cfg(test)]
mod tests;
