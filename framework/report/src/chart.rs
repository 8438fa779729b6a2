//! Charts of a sweep: the metric against the swept value, written beside the
//! trials table as `<table>.svg` and `<table>.png` ([`crate::write_sweep_outputs`]).
//!
//! A table says which trial won; a chart shows how sharp the optimum is and
//! whether the range was wide enough, which is what a reader of a sweep
//! wants to see first. Successful trials are points joined by a line, the
//! best one is ringed and labelled, and failed trials (errors, NaN metrics)
//! are crosses on the bottom edge, so a gap in the curve is never silent.
//! Numeric values get a numeric axis; anything else (strings, structuring
//! elements) is placed at evenly spaced categories in sweep order.
//!
//! Both files must be byte-for-byte reproducible so that runs can be
//! snapshotted: tick positions and labels are computed here rather than
//! left to heuristics, and the PNG's text is rasterised from a font embedded
//! in the binary (Hack, shipped by `epaint_default_fonts`), never from the
//! fonts a machine happens to have. The SVG names the generic `sans-serif`
//! family and leaves text rendering to the viewer.

use crate::table::value_text;
use mmpipe_host::graph::{Goal, Graph, Sweep};
use mmpipe_host::sweep::{EdgeSide, SweepReport};
use mmpipe_plugin_api::Value;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::ops::Range;
use std::sync::Once;

/// Size of both charts, in pixels.
pub const SIZE: (u32, u32) = (800, 500);

/// The family the embedded font is registered under (and that the SVG asks
/// its viewer for).
const FAMILY: &str = "sans-serif";

const LINE: RGBColor = RGBColor(31, 119, 180);
const BEST: RGBColor = RGBColor(214, 39, 40);
const FAILED: RGBColor = RGBColor(120, 120, 120);
/// The note that the best value is an end of the range.
const EDGE: RGBColor = RGBColor(196, 94, 0);
const GRID: RGBColor = RGBColor(225, 225, 225);

/// The texts around a chart.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Labels {
    /// The chart's title.
    pub title: String,
    /// The swept parameter (x axis).
    pub x: String,
    /// The metric (y axis).
    pub y: String,
}

impl Labels {
    /// Labels for a pipeline's sweep: the title names the pipeline, the x
    /// axis the swept `node.param` (with the choice's variant), the y axis
    /// the metric `node.port` and which way is better.
    pub fn for_sweep(graph: &Graph, sweep: &Sweep) -> Labels {
        let mut x = format!("{}.{}", graph.nodes[sweep.node].id, sweep.param);
        if sweep.column != sweep.param {
            x = format!("{x}.{}", sweep.column);
        }
        let better = match sweep.goal {
            Goal::Minimize => "lower is better",
            Goal::Maximize => "higher is better",
        };
        Labels {
            title: format!("{}: {} over {x}", graph.name, sweep.metric_name),
            y: format!("{} ({better})", sweep.metric_name),
            x,
        }
    }
}

/// The chart as an SVG document.
pub fn svg(report: &SweepReport, labels: &Labels) -> Result<String, String> {
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, SIZE).into_drawing_area();
        draw(&root, report, labels)?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(text)
}

/// The chart as a PNG file (8-bit RGB).
pub fn png(report: &SweepReport, labels: &Labels) -> Result<Vec<u8>, String> {
    let (w, h) = SIZE;
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
        draw(&root, report, labels)?;
        root.present().map_err(|e| e.to_string())?;
    }
    let mut out = Vec::new();
    image::ImageEncoder::write_image(
        image::codecs::png::PngEncoder::new(&mut out),
        &rgb,
        w,
        h,
        image::ExtendedColorType::Rgb8,
    )
    .map_err(|e| e.to_string())?;
    Ok(out)
}

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is a valid TrueType file compiled into the binary.
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, epaint_default_fonts::HACK_REGULAR);
    });
}

/// The swept values as numbers, when every one is a finite number.
fn numeric(report: &SweepReport) -> Option<Vec<f64>> {
    report
        .trials
        .iter()
        .map(|t| match t.value {
            Value::Int(i) => Some(i as f64),
            Value::Float(x) if x.is_finite() => Some(x),
            _ => None,
        })
        .collect()
}

/// A range around `lo..=hi` with a margin on both sides, never empty.
fn padded(lo: f64, hi: f64, margin: f64) -> (f64, f64) {
    let span = hi - lo;
    if span > 0.0 {
        (lo - span * margin, hi + span * margin)
    } else {
        let half = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        (lo - half, hi + half)
    }
}

/// Round tick values (1, 2 or 5 times a power of ten apart) inside
/// `lo..=hi`, at most about `max` of them, and the decimals their labels
/// need.
fn ticks(lo: f64, hi: f64, max: usize) -> (Vec<f64>, usize) {
    let raw = (hi - lo) / max.max(1) as f64;
    let mut exponent = raw.log10().floor() as i32;
    let multiple = [1.0, 2.0, 5.0]
        .into_iter()
        .find(|m| m * 10f64.powi(exponent) >= raw)
        .unwrap_or_else(|| {
            exponent += 1;
            1.0
        });
    let step = multiple * 10f64.powi(exponent);
    let decimals = usize::try_from(-exponent).unwrap_or(0);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    // Multiplying an integer by the step (rather than adding steps) keeps
    // the values free of accumulated error.
    let values = (first..=last).map(|k| k as f64 * step).collect();
    (values, decimals)
}

/// A linear axis whose ticks are exactly the given values, so labels never
/// depend on plotters' own tick heuristics.
struct Axis {
    lo: f64,
    hi: f64,
    ticks: Vec<f64>,
}

impl Ranged for Axis {
    // Formatting is always given explicitly; this only satisfies the mesh's
    // bound.
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let t = (value - self.lo) / (self.hi - self.lo);
        limit.0 + (f64::from(limit.1 - limit.0) * t).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        // Grid lines at the ticks only, no finer ones.
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    report: &SweepReport,
    labels: &Labels,
) -> Result<(), String> {
    register_font();
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| format!("drawing the chart failed: {e}");
    root.fill(&WHITE).map_err(err)?;

    let numbers = numeric(report);
    let xs: Vec<f64> = match &numbers {
        Some(v) => v.clone(),
        None => (0..report.trials.len()).map(|i| i as f64).collect(),
    };
    let (x_lo, x_hi) = match &numbers {
        Some(v) => padded(
            v.iter().copied().fold(f64::INFINITY, f64::min),
            v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            0.05,
        ),
        None => (-0.5, report.trials.len().max(1) as f64 - 0.5),
    };
    let (x_ticks, x_decimals) = match &numbers {
        Some(_) => ticks(x_lo, x_hi, 10),
        None => (xs.clone(), 0),
    };
    let metrics: Vec<f64> = report.trials.iter().filter_map(|t| t.metric).collect();
    let (y_lo, y_hi) = if metrics.is_empty() {
        (0.0, 1.0)
    } else {
        padded(
            metrics.iter().copied().fold(f64::INFINITY, f64::min),
            metrics.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            0.08,
        )
    };
    let (y_ticks, y_decimals) = ticks(y_lo, y_hi, 8);
    let categories: Vec<String> = report.trials.iter().map(|t| value_text(&t.value)).collect();
    let x_label = |x: &f64| -> String {
        if numbers.is_some() {
            format!("{x:.x_decimals$}")
        } else {
            let i = x.round() as usize;
            let text = categories.get(i).cloned().unwrap_or_default();
            if text.chars().count() > 14 {
                format!("{}...", text.chars().take(12).collect::<String>())
            } else {
                text
            }
        }
    };
    let y_label = |y: &f64| format!("{y:.y_decimals$}");

    let mut chart = ChartBuilder::on(root)
        .caption(&labels.title, (FAMILY, 20))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(
            Axis {
                lo: x_lo,
                hi: x_hi,
                ticks: x_ticks,
            },
            Axis {
                lo: y_lo,
                hi: y_hi,
                ticks: y_ticks,
            },
        )
        .map_err(err)?;
    chart
        .configure_mesh()
        .bold_line_style(GRID)
        .x_desc(&labels.x)
        .y_desc(&labels.y)
        .x_label_formatter(&x_label)
        .y_label_formatter(&y_label)
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 15))
        .draw()
        .map_err(err)?;

    // The curve joins successful trials in x order (a sweep's values need
    // not be sorted); a failed trial breaks nothing but shows as a cross.
    let mut points: Vec<(f64, f64)> = report
        .trials
        .iter()
        .zip(&xs)
        .filter_map(|(t, &x)| t.metric.map(|m| (x, m)))
        .collect();
    points.sort_by(|a, b| a.0.total_cmp(&b.0));
    chart
        .draw_series(LineSeries::new(points.iter().copied(), LINE.stroke_width(2)))
        .map_err(err)?;
    chart
        .draw_series(points.iter().map(|&p| Circle::new(p, 4, LINE.filled())))
        .map_err(err)?
        .label("trial")
        .legend(|(x, y)| Circle::new((x, y), 3, LINE.filled()));
    let failed: Vec<f64> = report
        .trials
        .iter()
        .zip(&xs)
        .filter(|(t, _)| t.metric.is_none())
        .map(|(_, &x)| x)
        .collect();
    if !failed.is_empty() {
        chart
            .draw_series(
                failed
                    .iter()
                    .map(|&x| Cross::new((x, y_lo), 6, FAILED.stroke_width(2))),
            )
            .map_err(err)?
            .label("failed")
            .legend(|(x, y)| Cross::new((x, y), 3, FAILED.stroke_width(2)));
    }
    if let Some(best) = report.best {
        let (x, m) = (xs[best], report.trials[best].metric.unwrap_or(y_lo));
        let text = format!("best: {} ({m:.6})", value_text(&report.trials[best].value));
        // The note sits on the side of the point with more room.
        let (dx, anchor) = if x > (x_lo + x_hi) / 2.0 {
            (-12, Pos::new(HPos::Right, VPos::Bottom))
        } else {
            (12, Pos::new(HPos::Left, VPos::Bottom))
        };
        let style = (FAMILY, 14).into_font().color(&BEST).pos(anchor);
        // At an end of the range, say so under the note: the optimum may
        // lie outside what was tried.
        let edge = report.edge().map(|e| match e.side {
            EdgeSide::Lowest => format!("lowest value tried: widen below {}", e.value),
            EdgeSide::Highest => format!("highest value tried: widen above {}", e.value),
        });
        let edge_style = (FAMILY, 13)
            .into_font()
            .color(&EDGE)
            .pos(Pos::new(anchor.h_pos, VPos::Top));
        chart
            .draw_series(std::iter::once(
                EmptyElement::at((x, m))
                    + Circle::new((0, 0), 9, BEST.stroke_width(2))
                    + Text::new(text, (dx, -10), style)
                    + Text::new(edge.unwrap_or_default(), (dx, 10), edge_style),
            ))
            .map_err(err)?
            .label("best")
            .legend(|(x, y)| Circle::new((x, y), 5, BEST.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.9))
        .border_style(GRID)
        .label_font((FAMILY, 13))
        .draw()
        .map_err(err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmpipe_host::sweep::Trial;
    use std::time::Duration;

    fn trial(value: Value, metric: Option<f64>) -> Trial {
        Trial {
            value,
            metric,
            wall: Duration::from_millis(3),
            error: metric.is_none().then(|| "metric is NaN".to_string()),
            columns: Vec::new(),
        }
    }

    fn labels() -> Labels {
        Labels {
            title: "demo: score.delta_p over symbols.threshold.fraction_of_max".into(),
            x: "symbols.threshold.fraction_of_max".into(),
            y: "score.delta_p (lower is better)".into(),
        }
    }

    fn numeric_report() -> SweepReport {
        SweepReport {
            limits: Default::default(),
            column: "fraction_of_max".into(),
            metric: "score.delta_p".into(),
            goal: Goal::Minimize,
            columns: Vec::new(),
            trials: vec![
                trial(Value::Float(0.4), Some(3.5)),
                trial(Value::Float(0.5), Some(2.25)),
                trial(Value::Float(0.6), None),
                trial(Value::Float(0.7), Some(1.75)),
                trial(Value::Float(0.8), Some(2.5)),
            ],
            best: Some(3),
        }
    }

    fn count(haystack: &str, needle: &str) -> usize {
        haystack.matches(needle).count()
    }

    #[test]
    fn the_svg_names_the_axes_and_marks_every_trial() {
        let svg = svg(&numeric_report(), &labels()).unwrap();
        for text in [
            "demo: score.delta_p over symbols.threshold.fraction_of_max",
            "symbols.threshold.fraction_of_max",
            "score.delta_p (lower is better)",
            "best: 0.7 (1.750000)",
        ] {
            assert!(svg.contains(text), "{text} missing");
        }
        // A filled dot of radius 4 per successful trial (the legend's is
        // smaller), one ring for the best, a two-stroke cross per failure
        // (plus the legend's).
        let dot = format!("r=\"4\" opacity=\"1\" fill=\"{}\"", "#1F77B4");
        assert_eq!(count(&svg, &dot), 4, "{svg}");
        assert_eq!(count(&svg, "r=\"9\""), 1);
        assert_eq!(count(&svg, "stroke=\"#787878\""), 2 * 2);
        // Numeric ticks at round values, labelled without float noise.
        assert!(svg.contains("\n0.60\n"), "{svg}");
        assert!(!svg.contains("0000001"));
    }

    #[test]
    fn issue_16_the_chart_says_when_the_best_is_at_an_end_of_the_range() {
        let inside = svg(&numeric_report(), &labels()).unwrap();
        assert!(!inside.contains("value tried"));
        let mut low = numeric_report();
        low.best = Some(0);
        let svg_low = svg(&low, &labels()).unwrap();
        assert!(
            svg_low.contains("lowest value tried: widen below 0.4"),
            "{svg_low}"
        );
        let mut high = numeric_report();
        high.best = Some(4);
        let svg_high = svg(&high, &labels()).unwrap();
        assert!(svg_high.contains("highest value tried: widen above 0.8"));
    }

    #[test]
    fn non_numeric_values_are_categories() {
        let mut report = numeric_report();
        report.trials = vec![
            trial(Value::Str("square:3".into()), Some(1.0)),
            trial(Value::Str("disk:2".into()), Some(0.5)),
            trial(Value::Str("cross:5".into()), None),
        ];
        report.best = Some(1);
        let svg = svg(&report, &labels()).unwrap();
        for text in [
            "\nsquare:3\n",
            "\ndisk:2\n",
            "\ncross:5\n",
            "best: disk:2 (0.500000)",
        ] {
            assert!(svg.contains(text), "{text} missing in {svg}");
        }
    }

    #[test]
    fn the_png_is_a_nonblank_image_of_the_chart_size() {
        let bytes = png(&numeric_report(), &labels()).unwrap();
        let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
            .unwrap()
            .to_rgb8();
        assert_eq!(img.dimensions(), SIZE);
        let colours: std::collections::BTreeSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
        assert!(colours.len() > 10, "only {} colours", colours.len());
        // Text was rasterised: the title row holds dark pixels.
        let dark = (0..40)
            .flat_map(|y| (0..SIZE.0).map(move |x| (x, y)))
            .filter(|&(x, y)| img.get_pixel(x, y).0.iter().all(|&c| c < 100))
            .count();
        assert!(dark > 50, "no title text ({dark} dark pixels)");
    }

    #[test]
    fn charts_are_reproducible_and_survive_empty_sweeps() {
        let report = numeric_report();
        assert_eq!(svg(&report, &labels()), svg(&report, &labels()));
        assert_eq!(png(&report, &labels()), png(&report, &labels()));
        let mut failed = report.clone();
        failed.trials.iter_mut().for_each(|t| t.metric = None);
        failed.best = None;
        assert!(svg(&failed, &labels()).is_ok());
        assert!(png(&failed, &labels()).is_ok());
        let mut one = report;
        one.trials.truncate(1);
        one.best = Some(0);
        assert!(png(&one, &labels()).is_ok());
    }

    #[test]
    fn ticks_are_round() {
        let (values, decimals) = ticks(0.3725, 0.9775, 10);
        let labels: Vec<String> = values.iter().map(|v| format!("{v:.decimals$}")).collect();
        assert_eq!(labels, ["0.4", "0.5", "0.6", "0.7", "0.8", "0.9"]);
        let (values, decimals) = ticks(-5.0, 105.0, 10);
        assert_eq!((values.len(), decimals), (6, 0));
    }
}
