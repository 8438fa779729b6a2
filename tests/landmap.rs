//! The improved land map (Table 3, `pipelines/landmap.toml`) run as a user
//! runs it: the binary obstacle map agrees with the generated room's exact
//! obstacles, and the land map is 0 exactly on the binary map's obstacles,
//! rising by one `step` per dilation of a 3×3 square away from them.

use crate::support::{mmpipe, read_image, run, temp_dir, Pixels};

/// `step` of the pipeline's `landmap` node.
const STEP: f64 = 8.0;

fn run_pipeline(name: &str, extra: &[&str]) -> std::path::PathBuf {
    let dir = temp_dir(name);
    let (code, _, err) = run(mmpipe()
        .args(["run", "-q", "pipelines/landmap.toml", "--output-dir"])
        .arg(&dir)
        .args(extra));
    assert_eq!(code, 0, "{err}");
    dir
}

fn image(dir: &std::path::Path, file: &str) -> Pixels {
    let px = read_image(&dir.join(file));
    assert_eq!(px.format, "gray8", "{file}");
    assert_eq!((px.width, px.height), (640, 480), "{file}: a camera frame");
    px
}

#[test]
fn the_binary_map_finds_the_rooms_obstacles() {
    let dir = run_pipeline("landmap-agreement", &[]);
    let binary = image(&dir, "binary.png");
    let truth = image(&dir, "ground-truth.png");
    assert!(binary.data.iter().all(|&v| v == 0.0 || v == 255.0));
    let n = binary.data.len() as f64;
    let agree = binary
        .data
        .iter()
        .zip(&truth.data)
        .filter(|(b, t)| b == t)
        .count() as f64
        / n;
    let missed = binary
        .data
        .iter()
        .zip(&truth.data)
        .filter(|&(&b, &t)| b == 255.0 && t == 0.0)
        .count() as f64
        / n;
    // Measured 98.5 % with no obstacle pixel called free (the pipeline's
    // comment tabulates the weights).
    assert!(
        agree >= 0.95,
        "binary map agrees with the ground truth on {agree:.4} of the pixels"
    );
    assert!(
        missed <= 0.001,
        "{missed:.4} of the pixels are obstacles called free"
    );
    for file in ["room.png", "landmap-3d.png"] {
        image(&dir, file);
    }
}

#[test]
fn the_land_map_rises_away_from_the_obstacles() {
    let dir = run_pipeline("landmap-levels", &[]);
    let binary = image(&dir, "binary.png");
    let land = image(&dir, "landmap.png");
    let (w, h) = (land.width, land.height);
    let at = |img: &Pixels, x: usize, y: usize| img.data[y * w + x];
    let mut levels = std::collections::BTreeSet::new();
    for y in 0..h {
        for x in 0..w {
            let v = at(&land, x, y);
            // 0 exactly on the obstacles of the binary map.
            assert_eq!(v == 0.0, at(&binary, x, y) == 0.0, "({x}, {y}): land map {v}");
            levels.insert(v as u8);
            if v == 0.0 {
                continue;
            }
            assert!(
                v == 255.0 || v % STEP == 0.0,
                "({x}, {y}): {v} is no multiple of the step"
            );
            // One dilation of a 3x3 square moves one pixel in any of the 8
            // directions: neighbours differ by at most one step, and every
            // level below white has a neighbour one step lower (the
            // dilation that reached it).
            let mut lowest = v;
            for (dx, dy) in [
                (-1, -1),
                (0, -1),
                (1, -1),
                (-1, 0),
                (1, 0),
                (-1, 1),
                (0, 1),
                (1, 1),
            ] {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                    continue;
                }
                let n = at(&land, nx as usize, ny as usize);
                assert!((n - v).abs() <= STEP, "({x}, {y}) = {v} next to {n}");
                lowest = lowest.min(n);
            }
            if v < 255.0 {
                assert_eq!(lowest, v - STEP, "({x}, {y}) = {v}: no neighbour one step lower");
            }
        }
    }
    // Grey levels 8, 16, ... up to white all occur: the room has open floor
    // far from every obstacle.
    assert!(
        levels.contains(&8) && levels.contains(&128) && levels.contains(&255),
        "{levels:?}"
    );
}

#[test]
fn a_photo_replaces_the_generated_room() {
    // `--input image=FILE`: the chain runs on the file (here the room's own
    // frame, saved by a first run), with the same result.
    let first = run_pipeline("landmap-first", &[]);
    let photo = first.join("room.png");
    let second = run_pipeline(
        "landmap-photo",
        &["--input", &format!("image={}", photo.display())],
    );
    assert_eq!(
        image(&first, "landmap.png").data,
        image(&second, "landmap.png").data
    );
}
