#!/usr/bin/env python3
"""Edge flows against each other on the shared images, calibrated on one
half and scored on the other.

    python3 dev/bench/edge_calibration.py --mmpipe target/release/mmpipe \
        [--pairs ../shared/data/segmentation/index.csv] [--work target/edge-calibration]

The pairs are split within each data set by their order in the index:
rows 0, 2, 4, ... calibrate, rows 1, 3, 5, ... are scored. For every flow,
`mmpipe calibrate FLOW --pairs HALF --group-by dataset` runs its sweep on
every pair of a half and averages Δp (p = 2, c = 5, against the ideal's
inner boundary) per value; the value with the lowest mean on the
calibration half is then read off the scoring half. Flows:

- MGT, rule `edges` (`pipelines/mgt.toml`, fraction 0.05 … 0.95);
- MGT, thinned (`pipelines/mgt-thin.toml`);
- MGT hysteresis (high = MGT, low 0.3 of the maximum), thinned (`pipelines/mgt-hysteresis.toml`);
- MGT zero crossings: where the Laplacian changes sign and ρ ≥ f · max (`pipelines/mgt-zero-crossings.toml`);
- Sobel magnitude ≥ f · max (`dev/bench/pipelines/sobel-baseline.toml`);
- Canny, scikit-image's (σ 1, low 40, high swept) (`dev/bench/pipelines/canny-baseline.toml`);
- Canny with low = 0.4 · high, high over the same grid: one `mmpipe calibrate` per
  high value (`--set edges.low=… --set sweep.values=[high]`), since a sweep
  moves one parameter.

Prints a Markdown table and writes it to WORK/report.md. Needs only the
Python standard library.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
from pathlib import Path

FLOWS = [
    ("MGT, rule `edges`", "pipelines/mgt.toml", ["--set", "sweep.range={ start = 0.05, stop = 0.95, step = 0.05 }"]),
    ("MGT, thinned", "pipelines/mgt-thin.toml", []),
    ("MGT hysteresis (low 0.3), thinned", "pipelines/mgt-hysteresis.toml", []),
    ("MGT zero crossings (Laplacian sign, gradient ≥ f · max)", "pipelines/mgt-zero-crossings.toml", []),
    ("Sobel ≥ f · max", "dev/bench/pipelines/sobel-baseline.toml", []),
    ("Canny (skimage's, σ 1, low 40)", "dev/bench/pipelines/canny-baseline.toml", []),
]


def split(pairs: Path, work: Path) -> dict[str, Path]:
    with open(pairs, newline="") as f:
        reader = csv.DictReader(f)
        fields = reader.fieldnames or []
        rows = list(reader)
    seen: dict[str, int] = {}
    halves = {"calibrate": [], "score": []}
    for r in rows:
        k = seen.get(r["dataset"], 0)
        seen[r["dataset"]] = k + 1
        for col in ("image", "mask", "ignore"):
            if r.get(col):
                r[col] = str((pairs.parent / r[col]).resolve())
        halves["calibrate" if k % 2 == 0 else "score"].append(r)
    out = {}
    for name, half in halves.items():
        path = work / f"{name}.csv"
        with open(path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields)
            w.writeheader()
            w.writerows(half)
        out[name] = path
    return out


def calibrate(mmpipe: str, pipeline: str, extra: list[str], pairs: Path, work: Path, table: str):
    r = subprocess.run([mmpipe, "-q", "calibrate", pipeline, "--pairs", str(pairs), "--group-by", "dataset",
                        "--output-dir", str(work), "--table", table] + extra, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"calibrate {pipeline}: {r.stderr}")
    rows = list(csv.reader(open(work / f"{table}.csv")))
    header, data = rows[0], rows[1:]
    groups = ["all"] + [h.split("=")[-1].rstrip(")") for h in header[3:]]
    cols = [1] + list(range(3, len(header)))
    return groups, {row[0]: {g: float(row[c]) for g, c in zip(groups, cols)} for row in data}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mmpipe", required=True)
    ap.add_argument("--pairs", default=str(Path(__file__).resolve().parents[3] / "shared/data/segmentation/index.csv"))
    ap.add_argument("--work", default="target/edge-calibration")
    args = ap.parse_args()
    pairs, work = Path(args.pairs), Path(args.work)
    if not pairs.exists():
        print(f"{pairs} is missing", file=sys.stderr)
        return 1
    work.mkdir(parents=True, exist_ok=True)
    halves = split(pairs, work)
    n = {h: sum(1 for _ in open(p)) - 1 for h, p in halves.items()}
    lines = [
        f"Mean Δp (p = 2, c = 5, against the ideal's inner boundary; lower is better) on the scoring half "
        f"({n['score']} pairs) of `shared/data/segmentation`, each flow's parameter chosen on the "
        f"calibration half ({n['calibrate']} pairs; the halves alternate within each data set in index "
        "order). `dev/bench/edge_calibration.py`.",
        "",
    ]
    table_rows = []
    groups = None
    for label, pipeline, extra in FLOWS:
        stem = Path(pipeline).stem
        groups, cal = calibrate(args.mmpipe, pipeline, extra, halves["calibrate"], work, f"{stem}-calibrate")
        _, score = calibrate(args.mmpipe, pipeline, extra, halves["score"], work, f"{stem}-score")
        best = min(cal, key=lambda v: cal[v]["all"])
        oracle = min(score, key=lambda v: score[v]["all"])
        table_rows.append((label, best, score[best], oracle, score[oracle]["all"]))
        print(f"{label}: chosen {best}", file=sys.stderr)
    # Canny with its two thresholds tied: low = 0.4 high.
    grid = [40.0 * k for k in range(1, 26)]
    cal, score = {}, {}
    for high in grid:
        extra = ["--set", f"edges.low={0.4 * high}", "--set", f"edges.high={high}", "--set", f"sweep.values=[{high}]"]
        for half, into in (("calibrate", cal), ("score", score)):
            groups, res = calibrate(args.mmpipe, "dev/bench/pipelines/canny-baseline.toml", extra, halves[half],
                                    work, f"canny-tied-{half}")
            into[str(high)] = next(iter(res.values()))
    best = min(cal, key=lambda v: cal[v]["all"])
    oracle = min(score, key=lambda v: score[v]["all"])
    table_rows.append(("Canny (skimage's, σ 1, low = 0.4 high)", best, score[best], oracle, score[oracle]["all"]))
    print(f"Canny, tied thresholds: chosen {best}", file=sys.stderr)
    lines.append("| flow | chosen value | " + " | ".join(f"{g}" for g in groups) + " | best on the scoring half |")
    lines.append("|---|---:|" + "---:|" * len(groups) + "---|")
    for label, best, s, oracle, o in table_rows:
        lines.append(f"| {label} | {best} | " + " | ".join(f"{s[g]:.3f}" for g in groups) + f" | {o:.3f} @ {oracle} |")
    (work / "report.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
