//! Finding the maps under the folders given: which files are maps, which
//! scenario goes with which map, and the family and name each map is
//! reported under.

use std::path::{Path, PathBuf};

/// Where a map and its problems come from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// A Moving AI `.map`, with the `.map.scen` beside it when there is one.
    MovingAi {
        /// The `.map` file.
        map: PathBuf,
        /// Its scenario, `MAP.scen`.
        scen: Option<PathBuf>,
    },
    /// A ROS map_server YAML (naming its PGM).
    Occupancy {
        /// The `.yaml` file.
        yaml: PathBuf,
    },
}

/// One map found under a folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MapEntry {
    /// Which of the folders given it was found under.
    pub dir: usize,
    /// The first folder below that folder (or the folder's own name for a
    /// map directly in it).
    pub family: String,
    /// The path below the folder, with `/` separators: the map's name in
    /// tables and messages, and what its generated pairs' seed is mixed with.
    pub name: String,
    /// Its files.
    pub source: Source,
}

impl MapEntry {
    /// Whether its problems are generated pairs (no scenario file).
    pub fn generated(&self) -> bool {
        !matches!(self.source, Source::MovingAi { scen: Some(_), .. })
    }
}

/// Lists the maps under `dir` (recursively, in name order); `index` is the
/// folder's position among those given. `dir` may also be one map file.
pub fn discover(dir: &Path, index: usize) -> Result<Vec<MapEntry>, String> {
    let meta = std::fs::metadata(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let own_name = |p: &Path| {
        p.canonicalize()
            .ok()
            .and_then(|c| c.file_name().map(|n| n.to_string_lossy().into_owned()))
            .unwrap_or_else(|| p.display().to_string())
    };
    let mut files = Vec::new();
    let root = if meta.is_file() {
        files.push(dir.to_path_buf());
        dir.parent().unwrap_or(Path::new(".")).to_path_buf()
    } else {
        let mut stack = vec![dir.to_path_buf()];
        while let Some(d) = stack.pop() {
            let mut entries: Vec<PathBuf> = std::fs::read_dir(&d)
                .map_err(|e| format!("cannot list {}: {e}", d.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .collect();
            entries.sort();
            for p in entries.into_iter().rev() {
                if p.is_dir() {
                    stack.push(p);
                } else {
                    files.push(p);
                }
            }
        }
        files.sort();
        dir.to_path_buf()
    };
    let mut maps = Vec::new();
    for file in files {
        let ext = file
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        let source = match ext.as_str() {
            "map" => {
                let scen = PathBuf::from(format!("{}.scen", file.display()));
                Source::MovingAi {
                    map: file.clone(),
                    scen: scen.is_file().then_some(scen),
                }
            }
            "yaml" | "yml" => Source::Occupancy { yaml: file.clone() },
            _ => continue,
        };
        let rel = file.strip_prefix(&root).unwrap_or(&file);
        let parts: Vec<String> = rel
            .components()
            .map(|c| c.as_os_str().to_string_lossy().into_owned())
            .collect();
        let family = if parts.len() > 1 {
            parts[0].clone()
        } else {
            own_name(&root)
        };
        maps.push(MapEntry {
            dir: index,
            family,
            name: parts.join("/"),
            source,
        });
    }
    if maps.is_empty() && meta.is_file() {
        return Err(format!(
            "{} is not a map: give a folder, a Moving AI .map or a ROS map_server .yaml",
            dir.display()
        ));
    }
    if maps.is_empty() {
        return Err(format!(
            "{} holds no maps (Moving AI .map files, or ROS map_server .yaml files with their .pgm)",
            dir.display()
        ));
    }
    Ok(maps)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn families_names_and_scenarios() {
        let dir = std::env::temp_dir().join(format!("mmpipe-evaluate-discover-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("rooms/deep")).unwrap();
        for f in [
            "rooms/b.map",
            "rooms/b.map.scen",
            "rooms/deep/a.map",
            "grid.yaml",
            "notes.txt",
        ] {
            std::fs::write(dir.join(f), "").unwrap();
        }
        let maps = discover(&dir, 3).unwrap();
        let names: Vec<(&str, &str, bool)> = maps
            .iter()
            .map(|m| (m.family.as_str(), m.name.as_str(), m.generated()))
            .collect();
        let own = dir.file_name().unwrap().to_str().unwrap();
        assert_eq!(
            names,
            [
                (own, "grid.yaml", true),
                ("rooms", "rooms/b.map", false),
                ("rooms", "rooms/deep/a.map", true)
            ]
        );
        assert!(maps.iter().all(|m| m.dir == 3));
        let e = discover(&dir.join("notes.txt"), 0).unwrap_err();
        assert!(e.ends_with("is not a map: give a folder, a Moving AI .map or a ROS map_server .yaml"));
        std::fs::create_dir_all(dir.join("empty")).unwrap();
        assert!(discover(&dir.join("empty"), 0)
            .unwrap_err()
            .contains("holds no maps"));
        assert!(discover(&dir.join("nowhere"), 0).unwrap_err().contains("nowhere"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
