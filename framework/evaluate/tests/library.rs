//! The evaluation as a library: what `evaluate` returns and reports on a
//! benchmark small enough to solve by hand, with the planning plugin this
//! crate's dev-dependency builds beside the test binary.
//!
//! `tests/evaluate.rs` at the root checks the command's output; these check
//! the data and the progress a program embedding the host gets.

use mmpipe_evaluate::{evaluate, Edge, EvalError, EvalProgress, Planner, PlannerKind, Settings};
use mmpipe_host::{Registry, Runtime, SearchPath};
use std::path::{Path, PathBuf};

/// A 7x5 room split by a wall with a one-cell door at (3, 2).
const ROOM: &str = "type octile\nheight 5\nwidth 7\nmap\n.......\n.......\n@@@.@@@\n.......\n.......\n";

/// Three problems of [`ROOM`] with their optimal lengths.
const ROOM_SCEN: &str = "version 1\n\
    1\troom.map\t7\t5\t0\t0\t6\t0\t6\n\
    2\troom.map\t7\t5\t0\t0\t0\t4\t8.82842712\n\
    0\troom.map\t7\t5\t5\t3\t6\t4\t1.41421356\n";

/// `DIR/rooms/room.map(.scen)` and `DIR/open/open.map` (no scenario).
fn benchmark(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mmpipe-evaluate-{name}-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("rooms")).unwrap();
    std::fs::create_dir_all(dir.join("open")).unwrap();
    std::fs::write(dir.join("rooms/room.map"), ROOM).unwrap();
    std::fs::write(dir.join("rooms/room.map.scen"), ROOM_SCEN).unwrap();
    std::fs::write(
        dir.join("open/open.map"),
        "type octile\nheight 2\nwidth 3\nmap\n...\n...\n",
    )
    .unwrap();
    dir
}

fn settings(dirs: &[&Path], planners: Vec<Planner>, per_map: usize) -> Settings {
    Settings {
        dirs: dirs.iter().map(|d| d.to_path_buf()).collect(),
        planners,
        per_map,
        se: "square:3".into(),
        step: 8,
        edge: Edge::Free,
        max_steps: None,
        seed: 1,
    }
}

fn registry() -> Registry {
    Registry::load(&SearchPath::standard(&[]))
}

#[derive(Debug, PartialEq)]
enum Event {
    Warning(String),
    Start(usize),
    Map(String),
    Done(usize),
}

fn run(s: &Settings) -> (Result<mmpipe_evaluate::Evaluation, EvalError>, Vec<Event>) {
    let rt = Runtime::new(Some(1)).unwrap();
    let mut events = Vec::new();
    let result = evaluate(s, &registry(), &rt, &mut |p| {
        events.push(match p {
            EvalProgress::Warning(w) => Event::Warning(w.to_string()),
            EvalProgress::Start { problems } => Event::Start(problems),
            EvalProgress::Map { name } => Event::Map(name.to_string()),
            EvalProgress::Done { problems } => Event::Done(problems),
        })
    });
    (result, events)
}

#[test]
fn outcomes_rows_and_progress_come_back_as_data() {
    let dir = benchmark("data");
    let planners = Planner::list(&[PlannerKind::Astar, PlannerKind::HillClimb], &[], &[]);
    let (result, events) = run(&settings(&[&dir], planners, 12));
    let e = result.unwrap();
    assert_eq!(
        events,
        [
            Event::Start(3 + 12),
            Event::Map("open/open.map".into()),
            Event::Done(10),
            Event::Done(2),
            Event::Map("rooms/room.map".into()),
            Event::Done(3),
        ]
    );
    assert_eq!(e.threads, 1);
    let [open, room] = &e.maps[..] else {
        panic!("two maps: {:?}", e.maps);
    };
    assert!(open.map.generated() && !room.map.generated());
    assert_eq!((open.outcomes.len(), open.outcomes[0].len()), (2, 12));
    for o in &room.outcomes[0] {
        assert_eq!(
            (o.status.as_str(), o.solved, o.ratio),
            ("reached", true, Some(1.0)),
            "{o:?}"
        );
    }
    // The generated pairs are distinct free cells, all reachable on an open map.
    for o in &open.outcomes[0] {
        assert_ne!(o.problem.start, o.problem.goal);
        assert!(o.reachable && o.solved, "{o:?}");
    }
    let [folder] = &e.folders[..] else {
        panic!("one folder");
    };
    let rows: Vec<(&str, &str, usize)> = folder
        .rows
        .iter()
        .map(|r| (r.family.as_str(), r.planner.as_str(), r.problems))
        .collect();
    assert_eq!(
        rows,
        [
            ("open", "astar λ=0", 12),
            ("open", "hill_climb", 12),
            ("rooms", "astar λ=0", 3),
            ("rooms", "hill_climb", 3),
            ("all", "astar λ=0", 15),
            ("all", "hill_climb", 15)
        ]
    );
    assert_eq!((folder.maps, folder.generated), (2, 1));
    assert_eq!(e.csv().lines().count(), 1 + 2 * 15);
    assert!(e
        .markdown()
        .contains("| rooms | astar λ=0 | 3 | 3/3 (100.0%) | reached 3 |"));
    assert_eq!(e.json()["folders"][0]["rows"][2]["success_rate"], 1.0);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn scenario_faults_are_inputs_and_bad_settings_are_diagnostics() {
    let dir = benchmark("faults");
    let astar = Planner::list(&[PlannerKind::Astar], &[], &[]);
    let rooms = dir.join("rooms");
    let scen = rooms.join("room.map.scen");
    let input = |text: &str| {
        std::fs::write(&scen, text).unwrap();
        match run(&settings(&[&rooms], astar.clone(), 3)) {
            (Err(EvalError::Input(message)), _) => message,
            other => panic!("{other:?}"),
        }
    };
    assert_eq!(
        input("version 1\n"),
        format!("{} lists no problems", scen.display())
    );
    assert_eq!(
        input("version 1\n1\troom.map\t7\t5\t0\t0\t6\n"),
        format!(
            "{}:2: expected 9 fields (bucket map width height start-x start-y goal-x goal-y optimal), found 7",
            scen.display()
        )
    );
    assert_eq!(
        input("version 1\n\n1\troom.map\t7\t5\t0\t2\t6\t0\t6\n"),
        format!("{}:3: start (0, 2) is on an obstacle of room.map", scen.display())
    );

    std::fs::write(&scen, "version 1\n1\tother.map\t7\t5\t0\t0\t6\t0\t6\n").unwrap();
    let (result, events) = run(&settings(&[&rooms], astar.clone(), 3));
    assert!(result.is_ok());
    assert_eq!(
        events[0],
        Event::Warning(format!(
            "{}:2: the problem names map `other.map`, not room.map; using room.map",
            scen.display()
        ))
    );

    let mut bad = settings(&[&rooms], astar, 3);
    bad.se = "bogus".into();
    match run(&bad).0 {
        Err(EvalError::Invalid(checked)) => {
            assert!(
                checked.problems[0].message.contains("\"bogus\" is not an SE"),
                "{checked:?}"
            )
        }
        other => panic!("{other:?}"),
    }
    std::fs::remove_dir_all(&dir).ok();
}
