//! `mmpipe evaluate`: every planner over folders of benchmark maps.
//!
//! The maps here are small enough to solve by hand: a Moving AI family whose
//! scenario lengths are written out below, and a ROS occupancy grid split
//! by a wall into two regions, so that some generated pairs have no path.

use crate::support::{mmpipe, run, shared, temp_dir};
use std::path::{Path, PathBuf};

/// A 7x5 room split by a wall with a one-cell door at (3, 2).
const ROOM: &str = "type octile\nheight 5\nwidth 7\nmap\n.......\n.......\n@@@.@@@\n.......\n.......\n";

/// Problems of [`ROOM`] with their optimal lengths: along the top row; to
/// the other side through the door, which no diagonal may enter (no corner
/// cutting), so 2(2 + √2) + 2; and a single diagonal step.
const ROOM_SCEN: &str = "version 1\n\
    1\troom.map\t7\t5\t0\t0\t6\t0\t6\n\
    2\troom.map\t7\t5\t0\t0\t0\t4\t8.82842712\n\
    0\troom.map\t7\t5\t5\t3\t6\t4\t1.41421356\n";

/// A 6x4 occupancy grid (free 254, occupied 0, unknown 205): column 2 is a
/// wall, so the left two columns and the rest are not connected.
fn occupancy_pgm() -> Vec<u8> {
    let mut bytes = b"P5\n# tiny\n6 4\n255\n".to_vec();
    for y in 0..4 {
        for x in 0..6 {
            bytes.push(match (x, y) {
                (2, _) => 0,
                (4, 2) => 205,
                _ => 254,
            });
        }
    }
    bytes
}

const OCCUPANCY_YAML: &str = "image: tiny.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";

/// `DIR/rooms/room.map(.scen)` and `DIR/grid/tiny.yaml(.pgm)`.
fn benchmark(name: &str) -> PathBuf {
    let dir = temp_dir(name);
    std::fs::create_dir_all(dir.join("rooms")).unwrap();
    std::fs::write(dir.join("rooms/room.map"), ROOM).unwrap();
    std::fs::write(dir.join("rooms/room.map.scen"), ROOM_SCEN).unwrap();
    std::fs::create_dir_all(dir.join("grid")).unwrap();
    std::fs::write(dir.join("grid/tiny.yaml"), OCCUPANCY_YAML).unwrap();
    std::fs::write(dir.join("grid/tiny.pgm"), occupancy_pgm()).unwrap();
    dir
}

/// The CSV of `--csv` as rows of named fields.
fn read_csv(path: &Path) -> Vec<std::collections::HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            header
                .iter()
                .map(|h| h.to_string())
                .zip(l.split(',').map(str::to_string))
                .collect()
        })
        .collect()
}

/// The Markdown output without the timing column and with the temporary
/// folder's name replaced, so that it snapshots.
fn without_timings(text: &str, dir: &Path) -> String {
    text.replace(&dir.display().to_string(), "[dir]")
        .lines()
        .map(|l| match l.strip_prefix('|') {
            Some(row) => {
                let cells: Vec<&str> = row.trim_end_matches('|').split('|').collect();
                format!("|{}|", cells[..cells.len() - 1].join("|"))
            }
            None => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn scenario_and_occupancy_problems_are_scored() {
    let dir = benchmark("evaluate-small");
    let csv = dir.join("problems.csv");
    let md = dir.join("table.md");
    let (code, out, err) = run(mmpipe()
        .arg("evaluate")
        .arg(&dir)
        .args(["--per-map", "12", "--threads", "1"])
        .arg("--csv")
        .arg(&csv)
        .arg("--output")
        .arg(&md));
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        std::fs::read_to_string(&md).unwrap(),
        out,
        "--output holds the printed tables"
    );
    let rows = read_csv(&csv);

    // The scenario: A* solves all three at exactly the written lengths.
    let room: Vec<_> = rows.iter().filter(|r| r["map"] == "rooms/room.map").collect();
    assert_eq!(room.len(), 3 * 3, "3 problems x 3 planners");
    for r in room.iter().filter(|r| r["planner"] == "astar λ=0") {
        assert_eq!(
            (r["status"].as_str(), r["solved"].as_str()),
            ("reached", "1"),
            "{r:?}"
        );
        assert_eq!(r["ratio"].parse::<f64>().unwrap(), 1.0, "{r:?}");
    }

    // The occupancy grid: 12 seeded pairs; a pair has a path exactly when
    // both cells are on the same side of the wall.
    let grid: Vec<_> = rows.iter().filter(|r| r["map"] == "grid/tiny.yaml").collect();
    assert_eq!(grid.len(), 12 * 3);
    let coord = |r: &std::collections::HashMap<String, String>, k: &str| r[k].parse::<usize>().unwrap();
    let mut unreachable = 0;
    for r in &grid {
        let (sx, sy, gx, gy) = (
            coord(r, "start_x"),
            coord(r, "start_y"),
            coord(r, "goal_x"),
            coord(r, "goal_y"),
        );
        assert!(
            sx != 2 && gx != 2 && (sx, sy) != (4, 2) && (gx, gy) != (4, 2),
            "pairs are on free cells: {r:?}"
        );
        assert_ne!((sx, sy), (gx, gy), "start and goal differ: {r:?}");
        let connected = (sx < 2) == (gx < 2);
        assert_eq!(r["reference"].is_empty(), !connected, "{r:?}");
        if r["planner"] == "astar λ=0" {
            if connected {
                assert_eq!(r["status"], "reached", "{r:?}");
                assert_eq!(r["ratio"].parse::<f64>().unwrap(), 1.0, "{r:?}");
            } else {
                unreachable += 1;
                assert_eq!(r["status"], "no_path", "a complete planner proves it: {r:?}");
            }
        } else if !connected {
            assert_eq!(r["solved"], "0", "{r:?}");
        }
    }
    assert!(unreachable > 0, "the seeded pairs cross the wall at least once");
    assert!(
        out.contains(&format!(
            "| grid | astar λ=0 | 12 | {0}/{0} (100.0%)",
            12 - unreachable
        )),
        "{out}"
    );
    assert!(out.contains(&format!("| {unreachable}/{unreachable} |")), "{out}");

    insta::assert_snapshot!(without_timings(&out, &dir));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_same_arguments_give_the_same_problems_and_the_seed_changes_them() {
    let dir = benchmark("evaluate-seed");
    let pairs = |seed: &str| {
        let csv = dir.join(format!("seed-{seed}.csv"));
        let (code, _, err) = run(mmpipe()
            .arg("evaluate")
            .arg(dir.join("grid"))
            .args(["--per-map", "6", "--planners", "astar", "--seed", seed, "--json"])
            .arg("--csv")
            .arg(&csv));
        assert_eq!(code, 0, "{err}");
        read_csv(&csv)
            .into_iter()
            .map(|r| {
                format!(
                    "{},{}-{},{}",
                    r["start_x"], r["start_y"], r["goal_x"], r["goal_y"]
                )
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(pairs("1"), pairs("1"));
    assert_ne!(pairs("1"), pairs("2"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn json_summarizes_each_family_and_planner() {
    let dir = benchmark("evaluate-json");
    let (code, out, err) = run(mmpipe().arg("evaluate").arg(&dir).args([
        "--planners",
        "astar,weighted_planner",
        "--a",
        "0.1,1",
        "--lambda",
        "0,2",
        "--json",
    ]));
    assert_eq!(code, 0, "{err}");
    let json: serde_json::Value = serde_json::from_str(&out).unwrap();
    let rows = json["folders"][0]["rows"].as_array().unwrap();
    let names: Vec<String> = rows
        .iter()
        .map(|r| {
            format!(
                "{} / {}",
                r["family"].as_str().unwrap(),
                r["planner"].as_str().unwrap()
            )
        })
        .collect();
    assert_eq!(
        names[..4],
        [
            "grid / astar λ=0",
            "grid / astar λ=2",
            "grid / weighted_planner a=0.1",
            "grid / weighted_planner a=1"
        ]
    );
    assert_eq!(names.len(), 3 * 4, "grid, rooms and all");
    let room = rows
        .iter()
        .find(|r| r["family"] == "rooms" && r["planner"] == "astar λ=0")
        .unwrap();
    assert_eq!(room["success_rate"], 1.0);
    assert_eq!(room["ratio_max"], 1.0);
    assert_eq!(room["stops"]["reached"], 3);
    // Weighting clearance never makes a path shorter than the shortest.
    let weighted = rows
        .iter()
        .find(|r| r["family"] == "rooms" && r["planner"] == "astar λ=2")
        .unwrap();
    assert!(weighted["ratio_mean"].as_f64().unwrap() >= 1.0);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_inputs_name_the_file() {
    let dir = temp_dir("evaluate-bad");
    let (code, _, err) = run(mmpipe().arg("evaluate").arg(dir.join("nowhere")));
    assert_eq!(code, 2);
    assert!(err.contains("nowhere"), "{err}");

    let (code, _, err) = run(mmpipe().arg("evaluate").arg(&dir));
    assert_eq!(code, 2);
    assert!(err.contains("holds no maps"), "{err}");

    // A malformed scenario: the file and the line.
    std::fs::write(dir.join("room.map"), ROOM).unwrap();
    std::fs::write(
        dir.join("room.map.scen"),
        "version 1\n1\troom.map\t7\t5\t0\t0\t6\n",
    )
    .unwrap();
    let (code, _, err) = run(mmpipe().arg("evaluate").arg(&dir));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("room.map.scen:2: expected 9 fields"), "{err}");

    // A problem that does not fit its map.
    std::fs::write(
        dir.join("room.map.scen"),
        "version 1\n1\troom.map\t7\t5\t0\t2\t6\t0\t6\n",
    )
    .unwrap();
    let (code, _, err) = run(mmpipe().arg("evaluate").arg(&dir));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("room.map.scen:2: start (0, 2) is on an obstacle of room.map"),
        "{err}"
    );

    // A malformed map.
    std::fs::remove_file(dir.join("room.map.scen")).unwrap();
    std::fs::write(dir.join("room.map"), "type octile\nheight 2\nwidth 3\nmap\n...\n").unwrap();
    let (code, _, err) = run(mmpipe().arg("evaluate").arg(&dir));
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("room.map") && err.contains("ends after 1 of 2 map rows"),
        "{err}"
    );

    // A map_server YAML without its thresholds.
    std::fs::remove_file(dir.join("room.map")).unwrap();
    std::fs::write(dir.join("tiny.yaml"), "image: tiny.pgm\nnegate: 0\n").unwrap();
    std::fs::write(dir.join("tiny.pgm"), occupancy_pgm()).unwrap();
    let (code, _, err) = run(mmpipe().arg("evaluate").arg(&dir));
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("tiny.yaml") && err.contains("occupied_thresh"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn shared_benchmarks_astar_reproduces_the_scenario_lengths() {
    let Some(shared) = shared("shared_benchmarks_astar_reproduces_the_scenario_lengths") else {
        return;
    };
    let (code, out, err) =
        run(mmpipe()
            .arg("evaluate")
            .arg(shared.join("data/maps"))
            .args(["--per-map", "2", "--json"]));
    assert_eq!(code, 0, "{err}");
    let json: serde_json::Value = serde_json::from_str(&out).unwrap();
    let folder = &json["folders"][0];
    assert_eq!(folder["maps"], 26);
    let rows = folder["rows"].as_array().unwrap();
    let families: Vec<&str> = rows
        .iter()
        .filter(|r| r["planner"] == "astar λ=0")
        .map(|r| r["family"].as_str().unwrap())
        .collect();
    assert_eq!(
        families,
        ["bg512", "dao", "maze", "random", "room", "street", "all"]
    );
    for r in rows {
        if r["planner"] == "astar λ=0" {
            assert_eq!(r["success_rate"], 1.0, "{r}");
            assert_eq!(r["ratio_max"], 1.0, "{r}");
        }
        // Every problem has a path; the local planners may only stop short.
        assert_eq!(r["unreachable"], 0, "{r}");
        assert!(r["stops"].get("no_path").is_none(), "{r}");
    }
}
