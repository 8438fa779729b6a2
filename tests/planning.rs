//! The planning flow (`pipelines/planning.toml`): the paper's Fig. 5 sweep of
//! the factor `a` with one picture and one path file per trial, and the
//! complete planner beside it.

use crate::support::{mmpipe, read_image, run, temp_dir};

fn json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn the_planning_pipeline_sweeps_a_with_one_overlay_per_trial() {
    let out = temp_dir("planning-flow");
    let (code, stdout, err) = run(mmpipe()
        .args(["run", "pipelines/planning.toml", "--output-dir"])
        .arg(&out));
    assert_eq!(code, 0, "{err}");
    assert!(
        stdout.contains("plan.path.status"),
        "the trials table shows the statuses:\n{stdout}"
    );
    let csv = std::fs::read_to_string(out.join("planning-trials.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(
        rows[0],
        [
            "a",
            "plan.reached",
            "best",
            "plan.path.status",
            "plan.path.steps",
            "plan.path.length",
            "plan.path.min_clearance",
            "plan.path.mean_clearance"
        ]
    );
    let landmap = read_image(&out.join("landmap.png"));
    let mut reached_lengths = Vec::new();
    for (row, a) in rows[1..].iter().zip(["1.0", "0.1", "0.05"]) {
        assert_eq!(row[0], a, "{csv}");
        // The overlay and the path file of this trial, consistent with the table.
        let overlay = read_image(&out.join(format!("path-a{a}.png")));
        assert_eq!((overlay.width, overlay.height), (landmap.width, landmap.height));
        let path = json(&out.join(format!("path-a{a}.json")));
        assert_eq!(path["status"], row[3], "{a}");
        assert_eq!(path["steps"].as_i64().unwrap().to_string(), row[4], "{a}");
        let points = path["points"].as_array().unwrap();
        assert_eq!(points.len() as i64, path["steps"].as_i64().unwrap() + 1);
        assert_eq!(points[0], serde_json::json!([60, 300]));
        // Never on an obstacle, always 8-connected.
        for w in points.windows(2) {
            let (x0, y0) = (w[0][0].as_i64().unwrap(), w[0][1].as_i64().unwrap());
            let (x1, y1) = (w[1][0].as_i64().unwrap(), w[1][1].as_i64().unwrap());
            assert!((x1 - x0).abs() <= 1 && (y1 - y0).abs() <= 1 && (x0, y0) != (x1, y1));
            assert!(landmap.data[y1 as usize * landmap.width + x1 as usize] > 0.0);
        }
        if row[3] == "reached" {
            assert_eq!(points.last().unwrap(), &serde_json::json!([580, 330]));
            reached_lengths.push(path["length"].as_f64().unwrap());
        }
    }
    // Fig. 5's trade-off on the default room: large a reaches the goal, the
    // smallest keeps so far from obstacles that it stops short.
    let statuses: Vec<&str> = rows[1..].iter().map(|r| r[3]).collect();
    assert_eq!(statuses, ["reached", "reached", "stuck"], "{csv}");
    assert_eq!(rows[1][2], "1", "ties go to the first value:\n{csv}");
    // The complete planner finds the shortest path, no longer than any the
    // greedy planner found, and a safer one with lambda = 1.
    let shortest = json(&out.join("path-astar.json"));
    let safest = json(&out.join("path-astar-clearance.json"));
    assert_eq!(shortest["status"], "reached");
    let best = shortest["length"].as_f64().unwrap();
    assert!(
        reached_lengths.iter().all(|&l| best <= l + 1e-9),
        "{best} vs {reached_lengths:?}"
    );
    assert!(safest["length"].as_f64().unwrap() >= best);
    assert!(safest["mean_clearance"].as_f64().unwrap() >= shortest["mean_clearance"].as_f64().unwrap());
    let csv = std::fs::read_to_string(out.join("path-astar.csv")).unwrap();
    assert_eq!(csv.lines().next(), Some("x,y"));
    assert_eq!(
        csv.lines().count() as i64,
        shortest["steps"].as_i64().unwrap() + 2
    );
    assert_eq!(
        json(&out.join("path-hill-climb.json"))["points"][0],
        serde_json::json!([60, 300])
    );
}
