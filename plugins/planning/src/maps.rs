//! Map readers: Moving AI grid benchmarks (`.map`, `.scen`) and ROS
//! map_server occupancy grids (YAML + PGM), as binary gray8 maps
//! (255 = free, 0 = obstacle) for `landmap` and the planners.
//!
//! Both formats are small and fixed, so they are parsed by hand here rather
//! than through general YAML or image libraries: the parsers accept exactly
//! what the benchmark and map_server files contain, and every malformed
//! input is reported with its line (or header field) so a user can fix the
//! file.
//!
//! * `.map` (Moving AI): `type octile`, `height H`, `width W`, `map`, then
//!   H rows of W characters. `.`, `G` and `S` are free, every other terrain
//!   (`@`, `O`, `T`, `W`, ...) is an obstacle (SPEC.md). CRLF line endings
//!   are accepted (the `street` maps use them).
//! * `.scen` (Moving AI): `version 1` (or `1.0`), then one problem per
//!   line: bucket, map, width, height, start x, start y, goal x, goal y,
//!   optimal length (8-connected, √2 diagonals, no corner cutting).
//! * map_server YAML: `image`, `negate`, `occupied_thresh`, `free_thresh`
//!   (required, as map_server requires them), `mode` (`trinary` default,
//!   `scale`, `raw`), `resolution` and `origin` (read and ignored). The
//!   occupancy probability of a pixel of value v (maxval M) is
//!   `p = (M − v)/M` (`negate: 0`) or `v/M` (`negate: 1`); in `raw` mode the
//!   value is the occupancy in percent (`p = v/100`, values above 100
//!   unknown). A cell is free where `p < free_thresh`; occupied and unknown
//!   cells are obstacles, as a grid planner must treat them.

use mmpipe_plugin_api::{
    params, CheckContext, Image, InputPath, OpError, OpSchema, Operator, ParamError, PixelFormat, PortSpec,
    RunContext, Value,
};
use std::path::{Path, PathBuf};

/// Parses a Moving AI `.map` file into a binary map (255 free, 0 obstacle).
/// Errors name the 1-based line.
pub fn parse_map(text: &str) -> Result<Image<u8>, String> {
    let mut lines = text.lines().enumerate();
    let mut header = |want: &str| -> Result<(usize, String), String> {
        match lines.next() {
            Some((i, l)) => {
                let mut parts = l.split_whitespace();
                if parts.next() != Some(want) {
                    return Err(format!("line {}: expected `{want} ...`, found \"{l}\"", i + 1));
                }
                Ok((i + 1, parts.collect::<Vec<_>>().join(" ")))
            }
            None => Err(format!("the file ends before the `{want}` line")),
        }
    };
    let (line, kind) = header("type")?;
    if kind.is_empty() {
        return Err(format!("line {line}: `type` needs a value (e.g. `type octile`)"));
    }
    let number = |(line, v): (usize, String), what: &str| -> Result<usize, String> {
        v.parse::<usize>()
            .ok()
            .filter(|&n| n > 0)
            .ok_or_else(|| format!("line {line}: {what} must be a positive integer, got \"{v}\""))
    };
    let height = number(header("height")?, "height")?;
    let width = number(header("width")?, "width")?;
    let (line, rest) = header("map")?;
    if !rest.is_empty() {
        return Err(format!("line {line}: expected `map` alone"));
    }
    let mut data = Vec::with_capacity(width.saturating_mul(height).min(1 << 28));
    for row in 0..height {
        let (i, l) = lines
            .next()
            .ok_or_else(|| format!("the file ends after {row} of {height} map rows"))?;
        if l.len() != width {
            return Err(format!(
                "line {}: map row {row} has {} characters, the header says width {width}",
                i + 1,
                l.len()
            ));
        }
        data.extend(
            l.bytes()
                .map(|c| if matches!(c, b'.' | b'G' | b'S') { 255u8 } else { 0 }),
        );
    }
    for (i, l) in lines {
        if !l.trim().is_empty() {
            return Err(format!("line {}: text after the {height} map rows", i + 1));
        }
    }
    Ok(Image::from_vec(width, height, data))
}

/// One problem of a `.scen` file.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenProblem {
    /// The 1-based line of the file it is on, for messages about it.
    pub line: usize,
    /// Column 1: bucket (⌊optimal/4⌋ for most problems).
    pub bucket: u32,
    /// Column 2: the map's file name (as written).
    pub map: String,
    /// Columns 3, 4: map width and height.
    pub width: usize,
    /// Map height.
    pub height: usize,
    /// Columns 5, 6: start `(x, y)`.
    pub start: (usize, usize),
    /// Columns 7, 8: goal `(x, y)`.
    pub goal: (usize, usize),
    /// Column 9: optimal length.
    pub optimal: f64,
    /// Decimals column 9 was printed with (its precision).
    pub decimals: u32,
}

/// Parses a Moving AI `.scen` file. Errors name the 1-based line.
pub fn parse_scen(text: &str) -> Result<Vec<ScenProblem>, String> {
    let mut out = Vec::new();
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, l)) if l.trim_start().starts_with("version") => {}
        Some((_, l)) => {
            return Err(format!(
                "line 1: expected `version 1`, found \"{}\" (is this a .scen file?)",
                l.trim_end()
            ))
        }
        None => return Err("empty scenario file".into()),
    }
    for (i, l) in lines {
        if l.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = l.split_whitespace().collect();
        if f.len() != 9 {
            return Err(format!(
                "line {}: expected 9 fields (bucket map width height start-x start-y goal-x goal-y optimal), found {}",
                i + 1,
                f.len()
            ));
        }
        let int = |k: usize, what: &str| -> Result<usize, String> {
            f[k].parse::<usize>().map_err(|_| {
                format!(
                    "line {}: {what} (column {}) is not a non-negative integer: \"{}\"",
                    i + 1,
                    k + 1,
                    f[k]
                )
            })
        };
        let optimal: f64 = f[8]
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite() && *v >= 0.0)
            .ok_or_else(|| {
                format!(
                    "line {}: optimal length (column 9) is not a number: \"{}\"",
                    i + 1,
                    f[8]
                )
            })?;
        let p = ScenProblem {
            line: i + 1,
            bucket: int(0, "bucket")? as u32,
            map: f[1].to_string(),
            width: int(2, "width")?,
            height: int(3, "height")?,
            start: (int(4, "start x")?, int(5, "start y")?),
            goal: (int(6, "goal x")?, int(7, "goal y")?),
            optimal,
            decimals: f[8].split_once('.').map_or(0, |(_, d)| d.len() as u32),
        };
        for (what, (x, y)) in [("start", p.start), ("goal", p.goal)] {
            if x >= p.width || y >= p.height {
                return Err(format!(
                    "line {}: {what} ({x}, {y}) is outside the {}x{} map",
                    i + 1,
                    p.width,
                    p.height
                ));
            }
        }
        out.push(p);
    }
    Ok(out)
}

/// The settings of a map_server YAML file.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyYaml {
    /// `image`, resolved against the YAML's folder.
    pub image: PathBuf,
    /// `negate`.
    pub negate: bool,
    /// `occupied_thresh`.
    pub occupied_thresh: f64,
    /// `free_thresh`.
    pub free_thresh: f64,
    /// `mode`.
    pub mode: OccupancyMode,
}

/// map_server's `mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OccupancyMode {
    /// Free / occupied / unknown by the two thresholds (the default).
    Trinary,
    /// Like trinary, with graded values in between (same free cells).
    Scale,
    /// The pixel value is the occupancy in percent.
    Raw,
}

fn unquote(v: &str) -> &str {
    let v = v.trim();
    for q in ['"', '\''] {
        if v.len() >= 2 && v.starts_with(q) && v.ends_with(q) {
            return &v[1..v.len() - 1];
        }
    }
    v
}

/// Parses the YAML subset map_server writes (`key: value` lines, `#`
/// comments, a flow list for `origin`). `dir` is the YAML's folder.
pub fn parse_occupancy_yaml(text: &str, dir: &Path) -> Result<OccupancyYaml, String> {
    let mut image = None;
    let mut negate = None;
    let mut occupied = None;
    let mut free = None;
    let mut mode = OccupancyMode::Trinary;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split_once(" #").map_or(raw, |(a, _)| a);
        let line = if line.trim_start().starts_with('#') {
            ""
        } else {
            line
        };
        if line.trim().is_empty() {
            continue;
        }
        let (key, value) = line
            .split_once(':')
            .ok_or_else(|| format!("line {}: expected `key: value`, found \"{raw}\"", i + 1))?;
        let value = unquote(value);
        let float = |what: &str| -> Result<f64, String> {
            value
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("line {}: `{what}` must be a number, got \"{value}\"", i + 1))
        };
        match key.trim() {
            "image" => {
                if value.is_empty() {
                    return Err(format!("line {}: `image` is empty", i + 1));
                }
                image = Some(dir.join(value));
            }
            "negate" => {
                negate = Some(match value {
                    "0" | "false" | "False" => false,
                    "1" | "true" | "True" => true,
                    other => {
                        return Err(format!(
                            "line {}: `negate` must be 0 or 1, got \"{other}\"",
                            i + 1
                        ))
                    }
                })
            }
            "occupied_thresh" => occupied = Some(float("occupied_thresh")?),
            "free_thresh" => free = Some(float("free_thresh")?),
            "mode" => {
                mode = match value {
                    "trinary" => OccupancyMode::Trinary,
                    "scale" => OccupancyMode::Scale,
                    "raw" => OccupancyMode::Raw,
                    other => {
                        return Err(format!(
                            "line {}: `mode` must be trinary, scale or raw, got \"{other}\"",
                            i + 1
                        ))
                    }
                }
            }
            "resolution" => {
                float("resolution")?;
            }
            // origin: [x, y, yaw] and any other key are not needed here.
            _ => {}
        }
    }
    let missing = |k: &str| format!("the YAML has no `{k}` (map_server requires it)");
    let occupied_thresh = occupied.ok_or_else(|| missing("occupied_thresh"))?;
    let free_thresh = free.ok_or_else(|| missing("free_thresh"))?;
    for (k, v) in [("occupied_thresh", occupied_thresh), ("free_thresh", free_thresh)] {
        if !(0.0..=1.0).contains(&v) {
            return Err(format!("`{k}` must be in [0, 1], got {v}"));
        }
    }
    Ok(OccupancyYaml {
        image: image.ok_or_else(|| missing("image"))?,
        negate: negate.ok_or_else(|| missing("negate"))?,
        occupied_thresh,
        free_thresh,
        mode,
    })
}

/// A decoded grey PGM: size, maxval and samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Pgm {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Largest sample value.
    pub maxval: u32,
    /// Samples, row-major, top row first.
    pub samples: Vec<u16>,
}

/// Parses a binary (`P5`) or plain (`P2`) PGM with `#` comments in the
/// header, 8- or 16-bit (big-endian) samples. `max_pixels` bounds the size
/// before anything is allocated.
pub fn parse_pgm(bytes: &[u8], max_pixels: u64) -> Result<Pgm, String> {
    let mut pos = 0;
    let token = |pos: &mut usize| -> Result<String, String> {
        loop {
            while *pos < bytes.len() && bytes[*pos].is_ascii_whitespace() {
                *pos += 1;
            }
            if *pos < bytes.len() && bytes[*pos] == b'#' {
                while *pos < bytes.len() && bytes[*pos] != b'\n' {
                    *pos += 1;
                }
                continue;
            }
            break;
        }
        let start = *pos;
        while *pos < bytes.len() && !bytes[*pos].is_ascii_whitespace() && bytes[*pos] != b'#' {
            *pos += 1;
        }
        if start == *pos {
            return Err("the PGM header ends early".into());
        }
        Ok(String::from_utf8_lossy(&bytes[start..*pos]).into_owned())
    };
    let magic = token(&mut pos)?;
    if magic != "P5" && magic != "P2" {
        return Err(format!("not a grey PGM: magic \"{magic}\" (expected P5 or P2)"));
    }
    let field = |what: &str, pos: &mut usize| -> Result<u64, String> {
        let t = token(pos)?;
        t.parse::<u64>()
            .map_err(|_| format!("PGM {what} is not a number: \"{t}\""))
    };
    let width = field("width", &mut pos)?;
    let height = field("height", &mut pos)?;
    let maxval = field("maxval", &mut pos)?;
    if width == 0 || height == 0 {
        return Err(format!("PGM size {width}x{height} is empty"));
    }
    if width.saturating_mul(height) > max_pixels {
        return Err(format!(
            "PGM of {width}x{height} pixels exceeds the limit of {max_pixels}"
        ));
    }
    if !(1..=65535).contains(&maxval) {
        return Err(format!("PGM maxval {maxval} is not in 1..=65535"));
    }
    let n = (width * height) as usize;
    let mut samples = Vec::with_capacity(n);
    if magic == "P5" {
        // Exactly one whitespace byte separates the header from the data.
        pos += 1;
        let bpp = if maxval > 255 { 2 } else { 1 };
        let data = bytes.get(pos..).unwrap_or(&[]);
        if data.len() < n * bpp {
            return Err(format!(
                "PGM data is truncated: {} bytes for {width}x{height} samples of {bpp} byte(s)",
                data.len()
            ));
        }
        if bpp == 1 {
            samples.extend(data[..n].iter().map(|&b| u16::from(b)));
        } else {
            samples.extend(
                data[..2 * n]
                    .chunks_exact(2)
                    .map(|c| u16::from_be_bytes([c[0], c[1]])),
            );
        }
    } else {
        for i in 0..n {
            let v = field("sample", &mut pos).map_err(|e| format!("{e} (sample {i})"))?;
            samples.push(v.min(65535) as u16);
        }
    }
    if let Some(i) = samples.iter().position(|&v| u32::from(v) > maxval as u32) {
        return Err(format!("PGM sample {i} is {} above maxval {maxval}", samples[i]));
    }
    Ok(Pgm {
        width: width as usize,
        height: height as usize,
        maxval: maxval as u32,
        samples,
    })
}

/// Binarizes an occupancy image: 255 where the cell is free
/// (`p < free_thresh`), 0 elsewhere (occupied or unknown).
pub fn occupancy_to_map(pgm: &Pgm, yaml: &OccupancyYaml) -> Image<u8> {
    let m = f64::from(pgm.maxval);
    let data = pgm
        .samples
        .iter()
        .map(|&v| {
            let v = f64::from(v);
            let p = match yaml.mode {
                OccupancyMode::Raw if v > 100.0 => f64::INFINITY,
                OccupancyMode::Raw => v / 100.0,
                _ if yaml.negate => v / m,
                _ => (m - v) / m,
            };
            if p < yaml.free_thresh {
                255
            } else {
                0
            }
        })
        .collect();
    Image::from_vec(pgm.width, pgm.height, data)
}

fn read_text(path: &str) -> Result<String, OpError> {
    std::fs::read_to_string(path).map_err(|e| OpError::io(format!("cannot read `{path}`: {e}")))
}

fn emit_map(ctx: &RunContext<'_>, map: &Image<u8>) -> Result<(), OpError> {
    if (map.width() as u64).saturating_mul(map.height() as u64) > ctx.max_pixels() {
        return Err(OpError::limit(format!(
            "the {}x{} map exceeds the pixel limit of {}",
            map.width(),
            map.height(),
            ctx.max_pixels()
        )));
    }
    let w = map.width();
    let mut out = ctx.alloc::<u8>("map", w, map.height())?;
    out.par_rows(ctx, |y, row| {
        row.copy_from_slice(&map.pixels()[y * w..(y + 1) * w])
    })
}

const MAP_OUT_DOC: &str = "Binary map, gray8: 255 = free, 0 = obstacle";

params! {
    /// Parameters of `load_map`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct LoadMapParams {
        /// The .map file
        pub path: InputPath,
    }
}

/// `load_map`: a Moving AI `.map` file as a binary map.
#[derive(Debug, Clone, Copy, Default)]
pub struct LoadMap;

impl Operator for LoadMap {
    type Params = LoadMapParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "load_map",
            "Reads a Moving AI grid benchmark map (.map) as a binary map",
        )
        .description(
            "Reads the Moving AI `.map` format: `type octile`, `height H`, `width W`, `map`, then H rows \
                 of W characters (CRLF accepted). `.`, `G` and `S` are free (255), every other terrain \
                 (`@`, `O`, `T`, `W`, ...) is an obstacle (0). Row 0 of the file is row 0 of the image. A \
                 malformed file is an input error naming the line.",
        )
        .output(PortSpec::image("map", &[PixelFormat::Gray8]).doc(MAP_OUT_DOC))
    }

    fn run(&self, ctx: &RunContext<'_>, p: &LoadMapParams) -> Result<(), OpError> {
        let path = p.path.as_str();
        let map =
            parse_map(&read_text(path)?).map_err(|e| OpError::invalid_input(format!("`{path}`: {e}")))?;
        emit_map(ctx, &map)
    }
}

params! {
    /// Parameters of `load_occupancy`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct LoadOccupancyParams {
        /// The map_server YAML file
        pub path: InputPath,
    }
}

/// `load_occupancy`: a ROS map_server occupancy grid as a binary map.
#[derive(Debug, Clone, Copy, Default)]
pub struct LoadOccupancy;

impl Operator for LoadOccupancy {
    type Params = LoadOccupancyParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "load_occupancy",
            "Reads a ROS map_server occupancy grid (YAML + PGM) as a binary map: free cells 255, occupied and unknown 0",
        )
        .description(
            "Reads the map_server YAML (`image`, `negate`, `occupied_thresh`, `free_thresh` required; `mode` \
             trinary (default), scale or raw; `resolution` and `origin` ignored) and the PGM it names \
             (P5 or P2, 8 or 16 bit, relative to the YAML's folder). Occupancy probability \
             p = (maxval - v)/maxval for negate 0, v/maxval for negate 1 (raw mode: p = v/100, values above \
             100 unknown). Free (255) where p < free_thresh; occupied and unknown cells are obstacles (0), \
             as a grid planner must treat them. Image row 0 is the top of the map (the PGM's first row).",
        )
        .output(PortSpec::image("map", &[PixelFormat::Gray8]).doc(MAP_OUT_DOC))
    }

    fn run(&self, ctx: &RunContext<'_>, p: &LoadOccupancyParams) -> Result<(), OpError> {
        let path = p.path.as_str();
        let dir = Path::new(path).parent().unwrap_or(Path::new("."));
        let yaml = parse_occupancy_yaml(&read_text(path)?, dir)
            .map_err(|e| OpError::invalid_input(format!("`{path}`: {e}")))?;
        let image = yaml.image.display().to_string();
        let bytes = std::fs::read(&yaml.image)
            .map_err(|e| OpError::io(format!("cannot read the image `{image}` named by `{path}`: {e}")))?;
        let pgm = parse_pgm(&bytes, ctx.max_pixels())
            .map_err(|e| OpError::invalid_input(format!("`{image}`: {e}")))?;
        emit_map(ctx, &occupancy_to_map(&pgm, &yaml))
    }
}

params! {
    /// Parameters of `scenario`.
    #[derive(Debug, Clone, PartialEq)]
    pub struct ScenarioParams {
        /// The .scen file
        pub path: InputPath,
        /// Problem number, 0-based, in file order
        pub index: usize = 0,
    }
    fn check(&self, _ctx: &CheckContext<'_>) -> Result<(), ParamError> {
        // The host has checked that the file exists. A file that cannot be
        // read or parsed is an input error, which `run` reports with its line.
        let Ok(text) = std::fs::read_to_string(&self.path) else {
            return Ok(());
        };
        let Ok(problems) = parse_scen(&text) else {
            return Ok(());
        };
        problem(&problems, self.index, self.path.as_str())
            .map(drop)
            .map_err(|e| ParamError::invalid("index", e))
    }
}

/// Problem `index` of the problems of the `.scen` file `path`, or the
/// message that says how many there are.
fn problem<'a>(problems: &'a [ScenProblem], index: usize, path: &str) -> Result<&'a ScenProblem, String> {
    problems.get(index).ok_or_else(|| {
        format!(
            "parameter `index` is {index}, but `{path}` has {} problems (0..{})",
            problems.len(),
            problems.len()
        )
    })
}

/// `scenario`: one problem of a Moving AI `.scen` file.
#[derive(Debug, Clone, Copy, Default)]
pub struct Scenario;

impl Operator for Scenario {
    type Params = ScenarioParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new("scenario", "Reads one problem of a Moving AI scenario file (.scen)")
            .description(
                "Reads line `index` (0-based, after the `version` line) of a Moving AI `.scen` file and outputs \
                 it as a table {bucket, map, width, height, start [x, y], goal [x, y], optimal_length}, plus \
                 the optimal length as a scalar (8-connected, sqrt 2 diagonals, no corner cutting: what \
                 `astar` with lambda = 0 reproduces). `problems` holds every problem of the file, one \
                 column per field, for programs that sample a benchmark (`mmpipe evaluate`). A malformed \
                 file (or a start or goal outside the width and height of its line) is an input error \
                 naming the line.",
            )
            .output(PortSpec::table("problem").doc(
                "The problem: bucket, map (file name as written), width, height, start [x, y], goal [x, y], optimal_length",
            ))
            .output(PortSpec::scalar("optimal_length").doc("The problem's optimal length, in pixels"))
            .output(PortSpec::table("problems").doc(
                "Every problem of the file in file order, as columns of equal length: line (1-based, in the file), \
                 bucket, map, width, height, start [x, y], goal [x, y], optimal_length, decimals (digits \
                 optimal_length is written with)",
            ))
    }

    fn run(&self, ctx: &RunContext<'_>, params: &ScenarioParams) -> Result<(), OpError> {
        let path = params.path.as_str();
        let problems =
            parse_scen(&read_text(path)?).map_err(|e| OpError::invalid_input(format!("`{path}`: {e}")))?;
        // `check` refused an index past the end; the file may have changed since.
        let p = problem(&problems, params.index, path).map_err(OpError::invalid_input)?;
        let table = Value::Table(vec![
            ("bucket".into(), Value::Int(i64::from(p.bucket))),
            ("map".into(), Value::Str(p.map.clone())),
            ("width".into(), Value::Int(p.width as i64)),
            ("height".into(), Value::Int(p.height as i64)),
            ("start".into(), point(p.start)),
            ("goal".into(), point(p.goal)),
            ("optimal_length".into(), Value::Float(p.optimal)),
        ]);
        ctx.set_data("problem", &table)?;
        ctx.set_scalar("optimal_length", p.optimal)?;
        ctx.set_data("problems", &columns(&problems))
    }
}

fn point((x, y): (usize, usize)) -> Value {
    Value::List(vec![Value::Int(x as i64), Value::Int(y as i64)])
}

/// The `problems` table: one list per field, in file order.
fn columns(problems: &[ScenProblem]) -> Value {
    let int = |n: usize| Value::Int(n as i64);
    let column = |f: &dyn Fn(&ScenProblem) -> Value| Value::List(problems.iter().map(f).collect());
    Value::Table(vec![
        ("line".into(), column(&|p| int(p.line))),
        ("bucket".into(), column(&|p| Value::Int(i64::from(p.bucket)))),
        ("map".into(), column(&|p| Value::Str(p.map.clone()))),
        ("width".into(), column(&|p| int(p.width))),
        ("height".into(), column(&|p| int(p.height))),
        ("start".into(), column(&|p| point(p.start))),
        ("goal".into(), column(&|p| point(p.goal))),
        ("optimal_length".into(), column(&|p| Value::Float(p.optimal))),
        ("decimals".into(), column(&|p| Value::Int(i64::from(p.decimals)))),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmpipe_plugin_api::{params, schema_of, testing, ErrorKind};

    #[test]
    fn map_terrain_and_crlf() {
        let m = parse_map("type octile\r\nheight 2\r\nwidth 3\r\nmap\r\n.GS\r\n@TW\r\n").unwrap();
        assert_eq!((m.width(), m.height()), (3, 2));
        assert_eq!(m.pixels(), &[255, 255, 255, 0, 0, 0]);
    }

    #[test]
    fn malformed_maps_name_the_line() {
        let e = parse_map("type octile\nheight 2\nwidth 3\nmap\n...\n..\n").unwrap_err();
        assert!(e.starts_with("line 6:"), "{e}");
        let e = parse_map("type octile\nwidth 3\nheight 2\nmap\n").unwrap_err();
        assert!(e.starts_with("line 2: expected `height"), "{e}");
        let e = parse_map("type octile\nheight x\nwidth 3\nmap\n").unwrap_err();
        assert!(e.contains("line 2: height must be a positive integer"), "{e}");
        let e = parse_map("type octile\nheight 1\nwidth 1\nmap\n.\nextra\n").unwrap_err();
        assert!(e.starts_with("line 6:"), "{e}");
        assert!(parse_map("type octile\nheight 2\nwidth 1\nmap\n.\n")
            .unwrap_err()
            .contains("ends after 1 of 2"));
    }

    #[test]
    fn scen_lines() {
        let s = "version 1\n0\tmaps/dao/arena.map\t49\t49\t1\t11\t1\t12\t1\n3 a.map 512 512 210 395 87 201 244.95\n";
        let p = parse_scen(s).unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!(
            (p[0].start, p[0].goal, p[0].optimal, p[0].decimals),
            ((1, 11), (1, 12), 1.0, 0)
        );
        assert_eq!((p[1].optimal, p[1].decimals), (244.95, 2));
        let e = parse_scen("version 1\n0 a.map 4 4 1 1 9 1 3\n").unwrap_err();
        assert!(e.contains("line 2: goal (9, 1) is outside"), "{e}");
        let e = parse_scen("version 1\n0 a.map 4 4 1 1 1\n").unwrap_err();
        assert!(e.contains("line 2: expected 9 fields"), "{e}");
        assert_eq!(
            parse_scen("hello\r\n").unwrap_err(),
            "line 1: expected `version 1`, found \"hello\" (is this a .scen file?)"
        );
    }

    #[test]
    fn yaml_subset() {
        let y = parse_occupancy_yaml(
            "image: map.pgm\nresolution: 0.050000\norigin: [-10.0, -10.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196 # comment\n\n",
            Path::new("/maps"),
        )
        .unwrap();
        assert_eq!(y.image, Path::new("/maps/map.pgm"));
        assert_eq!(
            (y.negate, y.free_thresh, y.mode),
            (false, 0.196, OccupancyMode::Trinary)
        );
        let e =
            parse_occupancy_yaml("image: a.pgm\nnegate: 0\nfree_thresh: 0.2\n", Path::new(".")).unwrap_err();
        assert!(e.contains("occupied_thresh"), "{e}");
        let e = parse_occupancy_yaml("image: a.pgm\nmode: fuzzy\n", Path::new(".")).unwrap_err();
        assert!(e.contains("line 2: `mode`"), "{e}");
    }

    #[test]
    fn pgm_and_thresholds() {
        let mut bytes = b"P5\n# a comment\n4 1\n255\n".to_vec();
        bytes.extend([254u8, 205, 0, 220]);
        let pgm = parse_pgm(&bytes, 1 << 20).unwrap();
        assert_eq!(pgm.samples, vec![254, 205, 0, 220]);
        let yaml = OccupancyYaml {
            image: PathBuf::new(),
            negate: false,
            occupied_thresh: 0.65,
            free_thresh: 0.196,
            mode: OccupancyMode::Trinary,
        };
        // p = (255 - v)/255: 254 → 0.004 free; 205 → 0.196 unknown; 0 → 1 occupied; 220 → 0.137 free.
        assert_eq!(occupancy_to_map(&pgm, &yaml).pixels(), &[255, 0, 0, 255]);
        let negated = OccupancyYaml {
            negate: true,
            ..yaml.clone()
        };
        assert_eq!(occupancy_to_map(&pgm, &negated).pixels(), &[0, 0, 255, 0]);
        let plain = parse_pgm(b"P2 2 1 15 0 15", 10).unwrap();
        assert_eq!((plain.maxval, plain.samples.clone()), (15, vec![0, 15]));
        assert!(parse_pgm(b"P5 2 2 255\n\x01", 10)
            .unwrap_err()
            .contains("truncated"));
        assert!(parse_pgm(b"P6 1 1 255\n\x01\x01\x01", 10)
            .unwrap_err()
            .contains("P5 or P2"));
        assert!(parse_pgm(b"P5 100 100 255\n", 10)
            .unwrap_err()
            .contains("exceeds"));
        let wide = parse_pgm(b"P5 1 1 1000\n\x03\xe8", 10).unwrap();
        assert_eq!(wide.samples, vec![1000]);
    }

    #[test]
    fn operators_read_files() {
        let dir = std::env::temp_dir().join(format!("mmpipe-planning-maps-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let map = dir.join("a.map");
        std::fs::write(&map, "type octile\nheight 1\nwidth 2\nmap\n.@\n").unwrap();
        let out = testing::run(&LoadMap, &[], &[("path", map.display().to_string().into())]).unwrap();
        assert_eq!(out.image("map").as_gray8().unwrap().pixels(), &[255, 0]);
        let yaml = dir.join("m.yaml");
        std::fs::write(
            &yaml,
            "image: m.pgm\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.25\n",
        )
        .unwrap();
        std::fs::write(dir.join("m.pgm"), b"P5 2 1 255\n\xfe\x00").unwrap();
        let out = testing::run(
            &LoadOccupancy,
            &[],
            &[("path", yaml.display().to_string().into())],
        )
        .unwrap();
        assert_eq!(out.image("map").as_gray8().unwrap().pixels(), &[255, 0]);
        let scen = dir.join("a.map.scen");
        std::fs::write(&scen, "version 1\n0\ta.map\t2\t1\t0\t0\t0\t0\t0\n").unwrap();
        let out = testing::run(&Scenario, &[], &[("path", scen.display().to_string().into())]).unwrap();
        assert_eq!(out.scalar("optimal_length"), 0.0);
        std::fs::write(
            &scen,
            "version 1\n0\ta.map\t2\t1\t0\t0\t0\t0\t0\n\n3 b.map 2 1 1 0 0 0 1.25\n",
        )
        .unwrap();
        let out = testing::run(&Scenario, &[], &[("path", scen.display().to_string().into())]).unwrap();
        let column = |name: &str| {
            out.data("problems")
                .get(name)
                .and_then(Value::as_list)
                .unwrap()
                .to_vec()
        };
        let ints = |v: &[i64]| v.iter().map(|&i| Value::Int(i)).collect::<Vec<_>>();
        assert_eq!(column("line"), ints(&[2, 4]), "blank lines keep the numbering");
        assert_eq!(column("bucket"), ints(&[0, 3]));
        assert_eq!(column("map"), vec![Value::from("a.map"), Value::from("b.map")]);
        assert_eq!(column("start")[1], Value::List(ints(&[1, 0])));
        assert_eq!(
            column("optimal_length"),
            vec![Value::Float(0.0), Value::Float(1.25)]
        );
        assert_eq!(column("decimals"), ints(&[0, 2]));
        std::fs::write(&scen, "version 1\n0\ta.map\t2\t1\t0\t0\t0\t0\t0\n").unwrap();
        let e = testing::run(
            &Scenario,
            &[],
            &[
                ("path", scen.display().to_string().into()),
                ("index", Value::Int(1)),
            ],
        )
        .unwrap_err();
        assert!(e.message.contains("has 1 problems"), "{}", e.message);
        assert_eq!(e.kind, ErrorKind::InvalidParam);
        let bad = dir.join("bad.map");
        std::fs::write(&bad, "type octile\nheight 1\n").unwrap();
        let e = testing::run(&LoadMap, &[], &[("path", bad.display().to_string().into())]).unwrap_err();
        assert!(
            e.message.contains("bad.map") && e.message.contains("width"),
            "{}",
            e.message
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn scenario_index_is_checked_at_validation() {
        let dir = std::env::temp_dir().join(format!("mmpipe-planning-scen-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let scen = dir.join("two.scen");
        std::fs::write(&scen, "version 1\n0 a.map 2 1 0 0 1 0 1\n0 a.map 2 1 1 0 0 0 1\n").unwrap();
        let path = scen.display().to_string();
        let validate = |path: &str, index: i64| {
            let values = vec![
                ("path".to_string(), Value::Str(path.to_string())),
                ("index".to_string(), Value::Int(index)),
            ];
            params::decode::<ScenarioParams>(&schema_of(&Scenario), &values, &[])
                .map_err(|e| (e.param.clone(), e.to_string()))
        };
        assert_eq!(validate(&path, 1).unwrap().index, 1);
        assert_eq!(
            validate(&path, 2).unwrap_err(),
            (
                "index".into(),
                format!("parameter `index` is 2, but `{path}` has 2 problems (0..2)")
            )
        );
        assert_eq!(
            validate(&path, -1).unwrap_err().1,
            "parameter `index` = -1 is out of range"
        );
        // A malformed file passes validation; running reports its line.
        let bad = dir.join("bad.scen");
        std::fs::write(&bad, "version 1\n0 a.map 2 1 0 0\n").unwrap();
        let bad = bad.display().to_string();
        assert!(validate(&bad, 5).is_ok());
        let e = testing::run(&Scenario, &[], &[("path", bad.into())]).unwrap_err();
        assert_eq!(e.kind, ErrorKind::InvalidInput);
        assert!(e.message.contains("line 2: expected 9 fields"), "{}", e.message);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn the_run_time_index_guard_says_how_many_problems_there_are() {
        let one = parse_scen("version 1\n0 a.map 2 1 0 0 1 0 1\n").unwrap();
        assert_eq!(problem(&one, 0, "a.scen").unwrap().goal, (1, 0));
        assert_eq!(
            problem(&one, 1, "a.scen").unwrap_err(),
            "parameter `index` is 1, but `a.scen` has 1 problems (0..1)"
        );
    }
}
