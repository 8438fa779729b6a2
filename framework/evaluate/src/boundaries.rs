//! The BSDS500 boundary benchmark (Arbeláez, Maire, Fowlkes and Malik,
//! TPAMI 2011): the run mode behind `mmpipe evaluate-boundaries`.
//!
//! A boundary map (an 8-bit strength image, read as value / 255, or a
//! binary map) is scored against several human annotations of the same
//! image with the suite's protocol (`evaluation_bdry_image.m`,
//! `collect_eval_bdry.m`):
//!
//! 1. thresholds `t_k = k/(K+1)`, k = 1..K; the map is binarized with
//!    `pb ≥ t` (in f64, so 0.2 is exactly level 51) and thinned to one pixel
//!    (Guo–Hall, MATLAB's `bwmorph(…, 'thin', Inf)`: the `thin` operator,
//!    run in its plugin);
//! 2. for each annotation, machine and human pixels are matched one to one
//!    within `maxDist · diagonal` pixels ([`correspond`]); recall counts
//!    the matched human pixels of every annotation (pooled), precision the
//!    machine pixels matched in *any* annotation;
//! 3. ODS: the counts summed over the images per threshold, the best F on
//!    the piecewise-linear PR curve (100 points between thresholds); OIS:
//!    each image's first best raw threshold, counts summed; AP: the
//!    precision interpolated at recall 0, 0.01, …, 1 over the unique
//!    recalls, zero outside, summed × 0.01.
//!
//! The suite matches with Goldberg's CSA on a graph with random outlier
//! edges: a min-cost perfect matching whose optimum is a maximum-cardinality
//! matching within the radius, ties broken by the least total distance.
//! [`correspond`] computes a maximum-cardinality matching too (so recall is
//! the same) and prefers short pairs (greedy by distance, then augmenting
//! paths), which decides *which* machine pixels match when several maximum
//! matchings exist; the suite's own reruns differ in the last digits for
//! the same reason. The test on the suite's example holds every figure of
//! its expected output to ±0.002.

use crate::EvalError;
use mmpipe_host::builder::PipelineBuilder;
use mmpipe_host::{Data, LoadOptions, Registry, Runtime};
use mmpipe_plugin_api::{AnyImage, Value};
use std::collections::VecDeque;
use std::path::PathBuf;

/// One image to score: its boundary map and its human annotations (PNG
/// files; an annotation pixel is a boundary when non-zero).
#[derive(Debug, Clone, PartialEq)]
pub struct BoundaryImage {
    /// Its name in the tables.
    pub id: String,
    /// The machine boundary map: 8-bit strength (value / 255) or binary.
    pub pb: PathBuf,
    /// The human boundary maps.
    pub truths: Vec<PathBuf>,
}

/// The benchmark's settings (the suite's defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundarySettings {
    /// Number of thresholds K (the suite: 99).
    pub thresholds: usize,
    /// Matching radius as a fraction of the image diagonal (0.0075).
    pub max_dist: f64,
    /// Thin the binarized map before matching (true).
    pub thin: bool,
}

impl Default for BoundarySettings {
    fn default() -> Self {
        BoundarySettings {
            thresholds: 99,
            max_dist: 0.0075,
            thin: true,
        }
    }
}

/// The counts of one image at one threshold (the suite's `_ev1.txt` row).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Counts {
    /// The threshold.
    pub threshold: f64,
    /// Matched human pixels, summed over the annotations.
    pub cnt_r: u64,
    /// Human pixels, summed over the annotations.
    pub sum_r: u64,
    /// Machine pixels matched in some annotation.
    pub cnt_p: u64,
    /// Machine pixels.
    pub sum_p: u64,
}

/// Recall, precision and F of counts (the suite's guards against 0/0).
pub fn rpf(cnt_r: u64, sum_r: u64, cnt_p: u64, sum_p: u64) -> (f64, f64, f64) {
    let r = cnt_r as f64 / (sum_r as f64 + f64::from(u8::from(sum_r == 0)));
    let p = cnt_p as f64 / (sum_p as f64 + f64::from(u8::from(sum_p == 0)));
    (r, p, f_measure(r, p))
}

/// `2PR / (P + R)`, 0 when both are 0.
pub fn f_measure(r: f64, p: f64) -> f64 {
    let s = p + r;
    2.0 * p * r / (s + f64::from(u8::from(s == 0.0)))
}

/// A point of a PR curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// Threshold.
    pub threshold: f64,
    /// Recall.
    pub recall: f64,
    /// Precision.
    pub precision: f64,
    /// F-measure.
    pub f: f64,
}

/// The best F on the piecewise-linear curve through the points (the
/// suite's `maxF`: 100 interpolated points per segment, the first best).
pub fn best_on_curve(points: &[Point]) -> Point {
    let mut best = points[0];
    best.f = f_measure(best.recall, best.precision);
    for pair in points.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        for k in 0..100 {
            let d = k as f64 / 99.0;
            let t = b.threshold * d + a.threshold * (1.0 - d);
            let r = b.recall * d + a.recall * (1.0 - d);
            let p = b.precision * d + a.precision * (1.0 - d);
            let f = f_measure(r, p);
            if f > best.f {
                best = Point {
                    threshold: t,
                    recall: r,
                    precision: p,
                    f,
                };
            }
        }
    }
    best
}

/// The benchmark's figures for a set of images.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundaryReport {
    /// Ids, in the order scored.
    pub ids: Vec<String>,
    /// Counts per image per threshold.
    pub counts: Vec<Vec<Counts>>,
    /// Per image: the best point of its own interpolated curve
    /// (`eval_bdry_img.txt`).
    pub per_image: Vec<Point>,
    /// Per threshold over all images (`eval_bdry_thr.txt`).
    pub per_threshold: Vec<Point>,
    /// Optimal dataset scale: the best F of the summed curve.
    pub ods: Point,
    /// Optimal image scale: recall, precision and F of the counts summed at
    /// each image's best raw threshold (threshold field unused: NaN).
    pub ois: Point,
    /// Average precision (the suite's `Area_PR`).
    pub ap: f64,
}

impl BoundaryReport {
    /// From the counts of every image (each with the same thresholds).
    pub fn from_counts(ids: Vec<String>, counts: Vec<Vec<Counts>>) -> Self {
        let k = counts.first().map_or(0, Vec::len);
        let curve = |c: &[Counts]| -> Vec<Point> {
            c.iter()
                .map(|c| {
                    let (recall, precision, f) = rpf(c.cnt_r, c.sum_r, c.cnt_p, c.sum_p);
                    Point {
                        threshold: c.threshold,
                        recall,
                        precision,
                        f,
                    }
                })
                .collect()
        };
        let per_image: Vec<Point> = counts.iter().map(|c| best_on_curve(&curve(c))).collect();
        let mut total = vec![Counts::default(); k];
        let (mut or, mut osr, mut op, mut osp) = (0u64, 0u64, 0u64, 0u64);
        for c in &counts {
            for (t, ci) in total.iter_mut().zip(c) {
                t.threshold = ci.threshold;
                t.cnt_r += ci.cnt_r;
                t.sum_r += ci.sum_r;
                t.cnt_p += ci.cnt_p;
                t.sum_p += ci.sum_p;
            }
            // OIS: the first raw threshold of the largest F.
            let points = curve(c);
            let mut best = 0;
            for (i, p) in points.iter().enumerate() {
                if p.f > points[best].f {
                    best = i;
                }
            }
            or += c[best].cnt_r;
            osr += c[best].sum_r;
            op += c[best].cnt_p;
            osp += c[best].sum_p;
        }
        let per_threshold = curve(&total);
        let ods = best_on_curve(&per_threshold);
        let (r, p, f) = rpf(or, osr, op, osp);
        let ois = Point {
            threshold: f64::NAN,
            recall: r,
            precision: p,
            f,
        };
        let ap = average_precision(&per_threshold);
        BoundaryReport {
            ids,
            counts,
            per_image,
            per_threshold,
            ods,
            ois,
            ap,
        }
    }

    /// `eval_bdry.txt`: ODS threshold, recall, precision, F; OIS recall,
    /// precision, F; AP — in the suite's `%10g` format.
    pub fn eval_bdry(&self) -> String {
        let v = [
            self.ods.threshold,
            self.ods.recall,
            self.ods.precision,
            self.ods.f,
            self.ois.recall,
            self.ois.precision,
            self.ois.f,
            self.ap,
        ];
        let mut s: String = v.iter().map(|&x| format!("{:>10} ", format_g(x))).collect();
        s.pop();
        s + "\n"
    }

    /// `eval_bdry_thr.txt`: threshold, recall, precision, F per threshold.
    pub fn eval_bdry_thr(&self) -> String {
        self.per_threshold
            .iter()
            .map(|p| {
                format!(
                    "{:>10} {:>10} {:>10} {:>10}\n",
                    format_g(p.threshold),
                    format_g(p.recall),
                    format_g(p.precision),
                    format_g(p.f)
                )
            })
            .collect()
    }

    /// `eval_bdry_img.txt`: index (from 1), best threshold, recall,
    /// precision, F per image.
    pub fn eval_bdry_img(&self) -> String {
        self.per_image
            .iter()
            .enumerate()
            .map(|(i, p)| {
                format!(
                    "{:>10} {:>10} {:>10} {:>10} {:>10}\n",
                    i + 1,
                    format_g(p.threshold),
                    format_g(p.recall),
                    format_g(p.precision),
                    format_g(p.f)
                )
            })
            .collect()
    }
}

/// The suite's `Area_PR`: over the unique recalls (the first of equal
/// ones, in increasing order) with their precisions, the precision linearly
/// interpolated at recall 0, 0.01, …, 1 (0 outside the recalls' range),
/// summed × 0.01; 0 with fewer than two unique recalls.
pub fn average_precision(curve: &[Point]) -> f64 {
    let mut pairs: Vec<(f64, f64)> = Vec::new();
    let mut order: Vec<usize> = (0..curve.len()).collect();
    // Stable: equal recalls keep the order of the thresholds, and the
    // first of them is kept.
    order.sort_by(|&a, &b| curve[a].recall.total_cmp(&curve[b].recall));
    for i in order {
        if pairs.last().is_none_or(|&(r, _)| r != curve[i].recall) {
            pairs.push((curve[i].recall, curve[i].precision));
        }
    }
    if pairs.len() < 2 {
        return 0.0;
    }
    let mut sum = 0.0;
    for k in 0..=100 {
        let r = k as f64 * 0.01;
        let (lo, hi) = (pairs[0].0, pairs[pairs.len() - 1].0);
        if r < lo || r > hi {
            continue;
        }
        let j = pairs.partition_point(|&(x, _)| x < r);
        let p = if j < pairs.len() && pairs[j].0 == r {
            pairs[j].1
        } else {
            let (a, b) = (pairs[j - 1], pairs[j]);
            a.1 + (b.1 - a.1) * (r - a.0) / (b.0 - a.0)
        };
        sum += p;
    }
    sum * 0.01
}

/// MATLAB's `%g`: six significant digits, trailing zeros removed, exponent
/// form below 1e-4 and from 1e6.
pub fn format_g(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    if !x.is_finite() {
        return if x.is_nan() {
            "NaN".into()
        } else if x > 0.0 {
            "Inf".into()
        } else {
            "-Inf".into()
        };
    }
    let e = format!("{x:.5e}");
    let (mantissa, exp) = e.split_once('e').expect("exponent form");
    let exp: i32 = exp.parse().expect("integer exponent");
    let strip = |s: String| -> String {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    };
    if !(-4..6).contains(&exp) {
        let m = strip(mantissa.to_string());
        format!("{m}e{}{:02}", if exp < 0 { '-' } else { '+' }, exp.abs())
    } else {
        strip(format!("{x:.*}", (5 - exp) as usize))
    }
}

/// A binary image, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Mask {
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
    /// True pixels.
    pub on: Vec<bool>,
}

impl Mask {
    fn count(&self) -> u64 {
        self.on.iter().filter(|&&b| b).count() as u64
    }
}

/// Matches the true pixels of `machine` and `human` one to one within
/// `radius` pixels (Euclidean, `d² ≤ r²`): a maximum-cardinality matching
/// that prefers short pairs. Returns which machine pixels matched and how
/// many pairs there are.
pub fn correspond(machine: &Mask, human: &Mask, radius: f64) -> (Vec<bool>, u64) {
    let (w, h) = (machine.width, machine.height);
    let window = radius.ceil() as isize;
    let r2 = radius * radius;
    // Number the human pixels; list each machine pixel's candidates.
    let mut human_id = vec![u32::MAX; w * h];
    let mut n_human = 0u32;
    for (i, &on) in human.on.iter().enumerate() {
        if on {
            human_id[i] = n_human;
            n_human += 1;
        }
    }
    let mut machine_px: Vec<usize> = Vec::new();
    let mut edges: Vec<(u32, u32, f64)> = Vec::new(); // (machine index, human id, d²)
    for (i, &on) in machine.on.iter().enumerate() {
        if !on {
            continue;
        }
        let (x, y) = ((i % w) as isize, (i / w) as isize);
        let m = machine_px.len() as u32;
        for dy in -window..=window {
            for dx in -window..=window {
                let d2 = (dx * dx + dy * dy) as f64;
                if d2 > r2 {
                    continue;
                }
                let (qx, qy) = (x + dx, y + dy);
                if qx < 0 || qy < 0 || qx >= w as isize || qy >= h as isize {
                    continue;
                }
                let q = human_id[qy as usize * w + qx as usize];
                if q != u32::MAX {
                    edges.push((m, q, d2));
                }
            }
        }
        machine_px.push(i);
    }
    let nm = machine_px.len();
    let nh = n_human as usize;
    // Adjacency by machine node, shortest first.
    let mut adj: Vec<Vec<(u32, f64)>> = vec![Vec::new(); nm];
    for &(m, q, d2) in &edges {
        adj[m as usize].push((q, d2));
    }
    for a in &mut adj {
        a.sort_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
    }
    const FREE: u32 = u32::MAX;
    let mut mate_m = vec![FREE; nm];
    let mut mate_h = vec![FREE; nh];
    // Greedy by distance.
    let mut order: Vec<(f64, u32, u32)> = edges.iter().map(|&(m, q, d2)| (d2, m, q)).collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    for (_, m, q) in order {
        if mate_m[m as usize] == FREE && mate_h[q as usize] == FREE {
            mate_m[m as usize] = q;
            mate_h[q as usize] = m;
        }
    }
    // Hopcroft–Karp phases until no augmenting path is left.
    let mut dist = vec![u32::MAX; nm];
    loop {
        // BFS from the free machine nodes.
        let mut queue = VecDeque::new();
        for m in 0..nm {
            if mate_m[m] == FREE && !adj[m].is_empty() {
                dist[m] = 0;
                queue.push_back(m);
            } else {
                dist[m] = u32::MAX;
            }
        }
        let mut found = false;
        while let Some(m) = queue.pop_front() {
            for &(q, _) in &adj[m] {
                let next = mate_h[q as usize];
                if next == FREE {
                    found = true;
                } else if dist[next as usize] == u32::MAX {
                    dist[next as usize] = dist[m] + 1;
                    queue.push_back(next as usize);
                }
            }
        }
        if !found {
            break;
        }
        // DFS along the layers (iteratively, with a per-node cursor).
        let mut cursor = vec![0usize; nm];
        for start in 0..nm {
            if mate_m[start] != FREE || dist[start] != 0 {
                continue;
            }
            let mut stack = vec![start];
            let mut path_found = false;
            while let Some(&m) = stack.last() {
                if cursor[m] >= adj[m].len() {
                    dist[m] = u32::MAX;
                    stack.pop();
                    continue;
                }
                let (q, _) = adj[m][cursor[m]];
                cursor[m] += 1;
                let next = mate_h[q as usize];
                if next == FREE {
                    // Augment along the stack.
                    let mut q = q;
                    for &mm in stack.iter().rev() {
                        let previous = mate_m[mm];
                        mate_m[mm] = q;
                        mate_h[q as usize] = mm as u32;
                        q = previous;
                    }
                    path_found = true;
                    break;
                } else if dist[next as usize] == dist[m] + 1 {
                    stack.push(next as usize);
                }
            }
            if path_found {
                for &m in &stack {
                    dist[m] = u32::MAX;
                }
            }
        }
    }
    let mut matched = vec![false; w * h];
    let mut pairs = 0;
    for (m, &q) in mate_m.iter().enumerate() {
        if q != FREE {
            matched[machine_px[m]] = true;
            pairs += 1;
        }
    }
    (matched, pairs)
}

/// The thresholds `k/(K+1)`, k = 1..K (MATLAB's `linspace(1/(K+1), 1 − 1/(K+1), K)`).
pub fn thresholds(k: usize) -> Vec<f64> {
    if k == 1 {
        return vec![0.5];
    }
    let (a, b) = (1.0 / (k as f64 + 1.0), 1.0 - 1.0 / (k as f64 + 1.0));
    // linspace: a + i·(b − a)/(K − 1), the last exactly b.
    (0..k)
        .map(|i| {
            if i + 1 == k {
                b
            } else {
                a + i as f64 * (b - a) / (k as f64 - 1.0)
            }
        })
        .collect()
}

/// The counts of one image at every threshold, given its binarized and
/// thinned maps (one per threshold) and its annotations.
pub fn image_counts(maps: &[Mask], truths: &[Mask], thresholds: &[f64], max_dist: f64) -> Vec<Counts> {
    maps.iter()
        .zip(thresholds)
        .map(|(map, &t)| {
            let radius = max_dist * ((map.width * map.width + map.height * map.height) as f64).sqrt();
            let mut acc = vec![false; map.on.len()];
            let mut c = Counts {
                threshold: t,
                ..Counts::default()
            };
            for truth in truths {
                let (matched, pairs) = correspond(map, truth, radius);
                for (a, m) in acc.iter_mut().zip(matched) {
                    *a |= m;
                }
                c.sum_r += truth.count();
                c.cnt_r += pairs;
            }
            c.sum_p = map.count();
            c.cnt_p = acc.iter().filter(|&&b| b).count() as u64;
            c
        })
        .collect()
}

/// The smallest 8-bit level `v` with `v / 255 ≥ t` in f64 (256 when none).
fn first_level_at_least(t: f64) -> u32 {
    (0..=255u32).find(|&v| f64::from(v) / 255.0 >= t).unwrap_or(256)
}

fn mask_of(data: &Data, what: &str) -> Result<Mask, EvalError> {
    let Data::Image(img) = data else {
        return Err(EvalError::Input(format!("{what} is not an image")));
    };
    match img.view() {
        AnyImage::Gray8(v) => Ok(Mask {
            width: v.width(),
            height: v.height(),
            on: (0..v.height())
                .flat_map(|y| v.row(y).iter().map(|&p| p != 0).collect::<Vec<_>>())
                .collect(),
        }),
        other => Err(EvalError::Input(format!(
            "{what} is {}; boundary maps and annotations must be 8-bit grey",
            other.format().name()
        ))),
    }
}

/// Scores one image: reads its map and annotations, binarizes and thins
/// the map at every threshold (through the `load`, `threshold` and `thin`
/// operators), and counts the matches.
pub fn score_image(
    registry: &Registry,
    rt: &Runtime,
    image: &BoundaryImage,
    settings: &BoundarySettings,
) -> Result<Vec<Counts>, EvalError> {
    let ts = thresholds(settings.thresholds);
    let mut p = PipelineBuilder::new(format!("evaluate-boundaries {}", image.id));
    p.node("pb", "load")
        .param("pb", "path", image.pb.to_string_lossy().into_owned());
    for (k, &t) in ts.iter().enumerate() {
        let level = first_level_at_least(t);
        let bin = format!("bin{k}");
        p.node(&bin, "threshold")
            .connect(&bin, "image", "pb.image")
            .param(
                &bin,
                "threshold",
                Value::Table(vec![("value".into(), Value::Float(f64::from(level) - 0.5))]),
            );
        if settings.thin {
            let thin = format!("thin{k}");
            p.node(&thin, "thin")
                .connect(&thin, "image", &format!("{bin}.image"));
        }
    }
    for (i, truth) in image.truths.iter().enumerate() {
        let id = format!("gt{i}");
        p.node(&id, "load")
            .param(&id, "path", truth.to_string_lossy().into_owned());
    }
    let checked = p.check(registry, &LoadOptions::default());
    let Some(graph) = &checked.graph else {
        return Err(EvalError::Invalid(Box::new(checked)));
    };
    let out = rt.run(graph).map_err(EvalError::Run)?;
    let mut maps: Vec<Option<Mask>> = vec![None; ts.len()];
    let mut truths: Vec<Option<Mask>> = vec![None; image.truths.len()];
    let prefix = if settings.thin { "thin" } else { "bin" };
    for (node, _, data) in crate::pipelines::results(&out) {
        if let Some(k) = node.strip_prefix(prefix).and_then(|k| k.parse::<usize>().ok()) {
            maps[k] = Some(mask_of(data, &format!("{}: the map at threshold {k}", image.id))?);
        } else if let Some(i) = node.strip_prefix("gt").and_then(|i| i.parse::<usize>().ok()) {
            truths[i] = Some(mask_of(data, &image.truths[i].display().to_string())?);
        }
    }
    let maps: Vec<Mask> = maps.into_iter().collect::<Option<_>>().ok_or_else(|| {
        EvalError::Input(format!(
            "{}: a thresholded map did not come back from the run",
            image.id
        ))
    })?;
    let truths: Vec<Mask> = truths.into_iter().collect::<Option<_>>().ok_or_else(|| {
        EvalError::Input(format!(
            "{}: an annotation did not come back from the run",
            image.id
        ))
    })?;
    for (t, path) in truths.iter().zip(&image.truths) {
        if (t.width, t.height) != (maps[0].width, maps[0].height) {
            return Err(EvalError::Input(format!(
                "{} is {}x{} but the boundary map {} is {}x{}",
                path.display(),
                t.width,
                t.height,
                image.pb.display(),
                maps[0].width,
                maps[0].height
            )));
        }
    }
    Ok(image_counts(&maps, &truths, &ts, settings.max_dist))
}

/// Scores every image and aggregates ([`BoundaryReport`]); `progress` is
/// called after each image with (done, total).
pub fn evaluate_boundaries(
    registry: &Registry,
    rt: &Runtime,
    images: &[BoundaryImage],
    settings: &BoundarySettings,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<BoundaryReport, EvalError> {
    if images.is_empty() {
        return Err(EvalError::Input("no images to score".into()));
    }
    if settings.thresholds == 0 {
        return Err(EvalError::Input("at least one threshold is needed".into()));
    }
    let mut counts = Vec::with_capacity(images.len());
    for (i, image) in images.iter().enumerate() {
        counts.push(score_image(registry, rt, image, settings)?);
        progress(i + 1, images.len());
    }
    Ok(BoundaryReport::from_counts(
        images.iter().map(|i| i.id.clone()).collect(),
        counts,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_g_formats_like_matlab() {
        assert_eq!(format_g(0.166667), "0.166667");
        assert_eq!(format_g(1.0 / 6.0), "0.166667");
        assert_eq!(format_g(0.5), "0.5");
        assert_eq!(format_g(1.0), "1");
        assert_eq!(format_g(0.6459), "0.6459");
        assert_eq!(format_g(0.00001234), "1.234e-05");
        assert_eq!(format_g(1234567.0), "1.23457e+06");
    }

    #[test]
    fn thresholds_are_matlabs_linspace() {
        let t = thresholds(5);
        assert_eq!(t.len(), 5);
        assert!((t[0] - 1.0 / 6.0).abs() < 1e-15 && (t[4] - 5.0 / 6.0).abs() < 1e-15);
        // 0.2 and 0.6 are exact 8-bit levels: >= keeps them.
        assert_eq!(first_level_at_least(0.2), 51);
        assert_eq!(first_level_at_least(thresholds(99)[19]), 51);
    }

    fn mask(w: usize, h: usize, on: &[(usize, usize)]) -> Mask {
        let mut m = Mask {
            width: w,
            height: h,
            on: vec![false; w * h],
        };
        for &(x, y) in on {
            m.on[y * w + x] = true;
        }
        m
    }

    #[test]
    fn matching_is_one_to_one_and_maximal() {
        // Two machine pixels near one human pixel: one pair only.
        let machine = mask(10, 10, &[(2, 2), (3, 2)]);
        let human = mask(10, 10, &[(2, 3)]);
        let (m, pairs) = correspond(&machine, &human, 1.5);
        assert_eq!(pairs, 1);
        assert!(m[2 * 10 + 2], "the closer machine pixel matches");
        // A chain where greedy alone would leave one unmatched.
        let machine = mask(10, 1, &[(1, 0), (2, 0)]);
        let human = mask(10, 1, &[(2, 0), (3, 0)]);
        let (_, pairs) = correspond(&machine, &human, 1.0);
        assert_eq!(pairs, 2);
        // Out of range: nothing.
        let (_, pairs) = correspond(&mask(10, 1, &[(0, 0)]), &mask(10, 1, &[(9, 0)]), 3.0);
        assert_eq!(pairs, 0);
    }

    #[test]
    fn aggregation_follows_the_suite() {
        let c = |t, cr, sr, cp, sp| Counts {
            threshold: t,
            cnt_r: cr,
            sum_r: sr,
            cnt_p: cp,
            sum_p: sp,
        };
        let report = BoundaryReport::from_counts(
            vec!["a".into()],
            vec![vec![
                c(0.25, 80, 100, 60, 100),
                c(0.5, 50, 100, 90, 100),
                c(0.75, 10, 100, 100, 100),
            ]],
        );
        // OIS picks the raw best (0.25: R 0.8, P 0.6, F 0.686; 0.5 gives 0.643).
        assert!((report.ois.f - 2.0 * 0.8 * 0.6 / 1.4).abs() < 1e-12);
        // ODS lies on the curve, at least the best raw point.
        assert!(report.ods.f >= report.ois.f);
        assert!(report.ap > 0.0 && report.ap <= 1.0);
    }
}
