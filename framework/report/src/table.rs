//! A sweep's trials as tables: CSV and Markdown for the files beside the
//! pipeline's outputs, plain text for the terminal.
//!
//! The three agree on what a cell shows (the swept value as written, the
//! metric, the extra columns) and differ in what their readers need: the
//! CSV keeps full precision and a 0/1 `best` column for scripts, the
//! Markdown bolds the chosen trial and says why it was chosen, the text
//! aligns columns and adds each trial's wall time and error.

use mmpipe_host::graph::Goal;
use mmpipe_host::sweep::{EdgeSide, SweepReport, Trial};
use mmpipe_plugin_api::Value;
use std::fmt::Write as _;

/// A value as a table cell: strings without their quotes.
pub(crate) fn value_text(v: &Value) -> String {
    match v {
        Value::Str(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The metric as printed in tables: enough digits to compare trials.
fn metric_text(m: Option<f64>) -> String {
    match m {
        Some(v) => format!("{v:.6}"),
        None => "failed".to_string(),
    }
}

/// The extra columns of one trial as text (empty when unknown).
fn column_texts(report: &SweepReport, t: &Trial) -> Vec<String> {
    (0..report.columns.len())
        .map(|c| match t.columns.get(c).cloned().flatten() {
            Some(Value::Float(x)) => format!("{x:.6}"),
            Some(v) => value_text(&v),
            None => String::new(),
        })
        .collect()
}

/// The trials as CSV: value, metric, best (1 for the chosen trial), then
/// the extra columns.
pub fn csv(report: &SweepReport) -> String {
    let quote = |value: String| {
        if value.contains([',', '"', '\n']) {
            format!("\"{}\"", value.replace('"', "\"\""))
        } else {
            value
        }
    };
    let mut s = format!("{},{},best", report.column, report.metric);
    for c in &report.columns {
        let _ = write!(s, ",{}", quote(c.clone()));
    }
    s.push('\n');
    for (i, t) in report.trials.iter().enumerate() {
        let value = quote(value_text(&t.value));
        let metric = t.metric.map(|m| format!("{m}")).unwrap_or_default();
        let _ = write!(s, "{value},{metric},{}", u8::from(Some(i) == report.best));
        for c in column_texts(report, t) {
            let _ = write!(s, ",{}", quote(c));
        }
        s.push('\n');
    }
    s
}

/// The trials as a Markdown table, the chosen one in bold, then which was
/// chosen and why.
pub fn markdown(report: &SweepReport) -> String {
    let goal = match report.goal {
        Goal::Minimize => "lowest",
        Goal::Maximize => "highest",
    };
    let mut s = format!("| {} | {} |", report.column, report.metric);
    for c in &report.columns {
        let _ = write!(s, " {c} |");
    }
    s.push_str("\n|---|---|");
    s.push_str(&"---|".repeat(report.columns.len()));
    s.push('\n');
    for (i, t) in report.trials.iter().enumerate() {
        let mut cells = vec![value_text(&t.value), metric_text(t.metric)];
        cells.extend(column_texts(report, t));
        let bold = Some(i) == report.best;
        s.push('|');
        for c in cells {
            let c = c.replace('|', "\\|");
            if bold {
                let _ = write!(s, " **{c}** |");
            } else {
                let _ = write!(s, " {c} |");
            }
        }
        s.push('\n');
    }
    match report.best {
        Some(b) => {
            let _ = write!(
                s,
                "\nChosen: {} = {} ({goal} {}).\n",
                report.column,
                value_text(&report.trials[b].value),
                report.metric
            );
        }
        None => s.push_str("\nNo trial succeeded.\n"),
    }
    if let Some(edge) = report.edge() {
        let _ = writeln!(s, "\n**Edge of the range:** {}.", edge.message());
    }
    s
}

/// The mark beside the chosen trial in the terminal table.
fn best_mark(report: &SweepReport) -> String {
    match report.edge().map(|e| e.side) {
        Some(EdgeSide::Lowest) => "  <- best (the lowest value tried)".into(),
        Some(EdgeSide::Highest) => "  <- best (the highest value tried)".into(),
        None => "  <- best".into(),
    }
}

/// A plain-text table for the terminal, with trial wall times.
pub fn text(report: &SweepReport) -> String {
    let width = report
        .trials
        .iter()
        .map(|t| value_text(&t.value).len())
        .max()
        .unwrap_or(0)
        .max(report.column.len());
    let widths: Vec<usize> = report
        .columns
        .iter()
        .enumerate()
        .map(|(c, name)| {
            report
                .trials
                .iter()
                .map(|t| column_texts(report, t)[c].len())
                .max()
                .unwrap_or(0)
                .max(name.len())
        })
        .collect();
    let mut s = format!(
        "{:<width$}  {:>12}  {:>9}",
        report.column, report.metric, "wall ms"
    );
    for (name, w) in report.columns.iter().zip(&widths) {
        let _ = write!(s, "  {name:>w$}");
    }
    s.push('\n');
    for (i, t) in report.trials.iter().enumerate() {
        let mark = if Some(i) == report.best {
            best_mark(report)
        } else {
            String::new()
        };
        let _ = write!(
            s,
            "{:<width$}  {:>12}  {:>9.1}",
            value_text(&t.value),
            metric_text(t.metric),
            t.wall.as_secs_f64() * 1e3
        );
        for (text, w) in column_texts(report, t).iter().zip(&widths) {
            let _ = write!(s, "  {text:>w$}");
        }
        let _ = writeln!(s, "{mark}");
        if let Some(e) = &t.error {
            let _ = writeln!(s, "{:<width$}  {e}", "");
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn report() -> SweepReport {
        let trial = |value: Value, metric: Option<f64>, column: Option<Value>| Trial {
            value,
            metric,
            wall: Duration::from_millis(2),
            error: metric.is_none().then(|| "metric s.m is NaN".to_string()),
            columns: vec![column],
        };
        SweepReport {
            limits: Default::default(),
            column: "se".into(),
            metric: "s.m".into(),
            goal: Goal::Minimize,
            columns: vec!["p.status".into()],
            trials: vec![
                trial(
                    Value::Str("square:3".into()),
                    Some(0.5),
                    Some(Value::Str("reached".into())),
                ),
                trial(Value::Str("a,b".into()), Some(0.25), Some(Value::Float(1.5))),
                trial(Value::Str("x|y".into()), None, None),
            ],
            best: Some(1),
        }
    }

    #[test]
    fn csv_quotes_and_marks_the_best() {
        assert_eq!(
            csv(&report()),
            "se,s.m,best,p.status\nsquare:3,0.5,0,reached\n\"a,b\",0.25,1,1.500000\nx|y,,0,\n"
        );
    }

    #[test]
    fn markdown_bolds_the_best_and_escapes_pipes() {
        let md = markdown(&report());
        assert!(md.starts_with("| se | s.m | p.status |\n|---|---|---|\n"), "{md}");
        assert!(md.contains("| **a,b** | **0.250000** | **1.500000** |\n"), "{md}");
        assert!(md.contains("| x\\|y | failed |  |\n"), "{md}");
        assert!(md.ends_with("\nChosen: se = a,b (lowest s.m).\n"), "{md}");
    }

    #[test]
    fn text_aligns_columns_and_shows_errors() {
        let text = text(&report());
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "se                 s.m    wall ms  p.status");
        assert!(lines[2].ends_with("  <- best"), "{text}");
        assert!(lines[4].trim_start().starts_with("metric s.m is NaN"), "{text}");
    }

    fn numeric(best: usize) -> SweepReport {
        let trial = |x: f64| Trial {
            value: Value::Float(x),
            metric: Some(x),
            wall: Duration::ZERO,
            error: None,
            columns: vec![],
        };
        SweepReport {
            limits: Default::default(),
            column: "fraction_of_max".into(),
            metric: "score.delta_p".into(),
            goal: Goal::Minimize,
            columns: vec![],
            trials: vec![trial(0.4), trial(0.45), trial(0.5)],
            best: Some(best),
        }
    }

    #[test]
    fn issue_16_tables_say_when_the_best_is_at_an_end_of_the_range() {
        let low = numeric(0);
        assert!(
            markdown(&low).ends_with(
                "\n**Edge of the range:** fraction_of_max = 0.4 is the lowest value tried: \
                 the best may lie below it; widen the range to 0.35 or further.\n"
            ),
            "{}",
            markdown(&low)
        );
        assert!(text(&low)
            .lines()
            .nth(1)
            .unwrap()
            .ends_with("<- best (the lowest value tried)"));
        let high = numeric(2);
        assert!(markdown(&high).contains("widen the range to 0.55 or further"));
        assert!(text(&high)
            .lines()
            .nth(3)
            .unwrap()
            .ends_with("<- best (the highest value tried)"));
        let inside = numeric(1);
        assert!(!markdown(&inside).contains("Edge"));
        assert!(text(&inside).lines().nth(2).unwrap().ends_with("  <- best"));
    }
}
