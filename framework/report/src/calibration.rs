//! A calibration's tables: the mean metric of every swept value, overall
//! and per group, as CSV (full precision, for scripts) and Markdown (four
//! decimals, the best value in bold, for docs/mgt-calibration.md and the
//! terminal).

use crate::table::value_text;
use mmpipe_host::modes::calibrate::Calibration;
use std::fmt::Write as _;

/// The CSV: value, mean metric, pairs with a metric, then one mean per
/// group (empty cells where no pair has a metric).
pub fn csv(c: &Calibration) -> String {
    let group_column = c.group_by.clone().unwrap_or_default();
    let mut csv = format!("{},mean {},images", c.column, c.metric);
    for g in &c.groups {
        let _ = write!(csv, ",mean {} ({group_column}={})", c.metric, g.name);
    }
    csv.push('\n');
    let cell = |m: Option<f64>| m.map(|v| v.to_string()).unwrap_or_default();
    for (i, value) in c.values.iter().enumerate() {
        let _ = write!(
            csv,
            "{},{},{}",
            value_text(value),
            cell(c.overall[i].mean),
            c.overall[i].count
        );
        for g in &c.groups {
            let _ = write!(csv, ",{}", cell(g.means[i]));
        }
        csv.push('\n');
    }
    csv
}

/// The Markdown table (`—` where no pair has a metric).
pub fn markdown(c: &Calibration) -> String {
    let mut md = format!("| {} | mean {} (all, n = {}) |", c.column, c.metric, c.measured);
    for g in &c.groups {
        let _ = write!(md, " {} (n = {}) |", g.name, g.pairs);
    }
    md.push_str(&format!("\n|---|---|{}\n", "---|".repeat(c.groups.len())));
    let fmt = |m: Option<f64>| m.map(|v| format!("{v:.4}")).unwrap_or_else(|| "—".into());
    for (i, value) in c.values.iter().enumerate() {
        let bold = |s: String| if Some(i) == c.best { format!("**{s}**") } else { s };
        let _ = write!(
            md,
            "| {} | {} |",
            bold(value_text(value)),
            bold(fmt(c.overall[i].mean))
        );
        for g in &c.groups {
            let _ = write!(md, " {} |", fmt(g.means[i]));
        }
        md.push('\n');
    }
    if let Some(edge) = c.edge() {
        let _ = writeln!(md, "\n**Edge of the range:** {}.", edge.message());
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmpipe_host::graph::Goal;
    use mmpipe_host::modes::calibrate::{Group, Mean};
    use mmpipe_plugin_api::Value;

    #[test]
    fn tables_show_overall_and_group_means() {
        let c = Calibration {
            limits: Default::default(),
            column: "fraction_of_max".into(),
            metric: "score.delta_p".into(),
            goal: Goal::Minimize,
            node: "symbols".into(),
            param: "threshold".into(),
            values: vec![Value::Float(0.5), Value::Float(0.7)],
            pairs: Vec::new(),
            measured: 3,
            skipped: 0,
            overall: vec![
                Mean {
                    mean: Some(1.25),
                    count: 3,
                },
                Mean { mean: None, count: 0 },
            ],
            group_by: Some("dataset".into()),
            groups: vec![Group {
                name: "em".into(),
                pairs: 2,
                means: vec![Some(1.5), None],
            }],
            best: Some(0),
        };
        assert_eq!(
            csv(&c),
            "fraction_of_max,mean score.delta_p,images,mean score.delta_p (dataset=em)\n0.5,1.25,3,1.5\n0.7,,0,\n"
        );
        assert_eq!(
            markdown(&c),
            "| fraction_of_max | mean score.delta_p (all, n = 3) | em (n = 2) |\n|---|---|---|\n\
             | **0.5** | **1.2500** | 1.5000 |\n| 0.7 | — | — |\n\n\
             **Edge of the range:** fraction_of_max = 0.5 is the lowest value tried: \
             the best may lie below it; widen the range to 0.3 or further.\n"
        );
    }
}
