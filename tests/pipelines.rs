//! Every shipped pipeline runs end to end; its outputs are snapshotted as
//! digests (format, size, pixel hash, min/max/mean).

use crate::support::{digest, mmpipe, repo, run, temp_dir};

#[test]
fn shipped_pipelines_run_and_their_outputs_match_the_snapshots() {
    insta::glob!("..", "pipelines/*.toml", |path| {
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let dir = temp_dir(&format!("pipeline-{name}"));
        let rel = path.strip_prefix(repo()).unwrap();
        let (code, out, err) = run(mmpipe().arg("run").arg(rel).arg("--output-dir").arg(&dir));
        assert_eq!(code, 0, "{}: {err}", rel.display());
        let mut files: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| !p.file_name().unwrap().to_string_lossy().starts_with('.'))
            .collect();
        files.sort();
        assert!(!files.is_empty(), "{}: wrote nothing\n{out}", rel.display());
        // Images as digests; tables (sweep trials) verbatim from their
        // Markdown form, whose metrics are rounded to 6 decimals.
        let report: Vec<String> = files
            .iter()
            .filter(|f| f.extension().is_none_or(|e| e != "csv"))
            .map(|f| {
                let name = f.file_name().unwrap().to_string_lossy().into_owned();
                if f.extension().is_some_and(|e| e == "md") {
                    format!("{name}:\n{}", std::fs::read_to_string(f).unwrap())
                } else {
                    format!("{name}: {}", digest(f))
                }
            })
            .collect();
        insta::assert_snapshot!(report.join("\n"));
    });
}
