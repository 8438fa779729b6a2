#!/usr/bin/env bash
# Measures the MGT binarization rules and threshold fractions on the real
# images with human ground truth in ../shared/data/segmentation, beside two
# baselines on the same metric (Otsu's threshold; the mean-gradient threshold
# of the paper's Fig. 7a), and writes docs/mgt-calibration.md.
#
#   dev/bench/mgt-calibration.sh [PAIRS_CSV]
set -euo pipefail
cd "$(dirname "$0")/../.."
pairs="${1:-../shared/data/segmentation/index.csv}"
[ -f "$pairs" ] || { echo "no data set at $pairs" >&2; exit 1; }
cargo build --release --quiet
mmpipe=target/release/mmpipe
work=target/mgt-calibration
rm -rf "$work"; mkdir -p "$work"
wide='sweep.range={ start = 0.05, stop = 0.95, step = 0.05 }'
cal() { # name pipeline args...
  local name=$1 pipeline=$2; shift 2
  "$mmpipe" calibrate "$pipeline" --pairs "$pairs" --group-by dataset --output-dir "$work" --table "$name" "$@" > "$work/$name.log"
}
cal edges pipelines/mgt.toml --set "$wide"
for rule in bright dark paper; do
  cal "$rule" pipelines/mgt-regions.toml --set "binary.rule=$rule" --set "$wide"
done
cal mean-edges pipelines/mgt.toml --set sweep.param=symbols.threshold --set 'sweep.values=["mean"]'
cal mean-bright pipelines/mgt-regions.toml --set sweep.param=symbols.threshold --set 'sweep.values=["mean"]'
cal otsu dev/bench/pipelines/otsu-baseline.toml
python3 - "$work" "$pairs" <<'PY'
import csv, sys, datetime, pathlib
work, pairs = pathlib.Path(sys.argv[1]), sys.argv[2]
def table(name):
    rows = list(csv.reader(open(work / f"{name}.csv")))
    header, data = rows[0], rows[1:]
    cols = [1] + list(range(3, len(header)))
    names = ["all"] + [h.split("=")[-1].rstrip(")") for h in header[3:]]
    return names, header, data, cols
def best(name):
    names, header, data, cols = table(name)
    out = {}
    for n, j in zip(names, cols):
        row = min(data, key=lambda r: float(r[j]))
        out[n] = (float(row[j]), row[0])
    return out
rows = [
    ("MGT, rule `edges` (vs ideal boundary)", "edges"),
    ("MGT, rule `bright` (vs ideal mask)", "bright"),
    ("MGT, rule `dark` (vs ideal mask)", "dark"),
    ("MGT, rule `paper` (vs ideal mask)", "paper"),
    ("Baseline: mean-gradient threshold (Fig. 7a), `edges` (vs boundary)", "mean-edges"),
    ("Baseline: mean-gradient threshold (Fig. 7a), `bright` (vs mask)", "mean-bright"),
    ("Baseline: Otsu threshold, better polarity (vs mask)", "otsu"),
]
names = table("edges")[0]
counts = {}
for r in csv.DictReader(open(pairs)):
    counts[r["dataset"]] = counts.get(r["dataset"], 0) + 1
counts["all"] = sum(counts.values())
out = ["# MGT calibration on real images", "",
       "Mean Baddeley Δp (p = 2, c = 5; lower is better) over the image/ground-truth pairs of "
       "`../shared/data/segmentation` (Weizmann horses, GrabCut, ISBI 2012 EM), each rule at its best "
       "threshold fraction `f` (MGT = f · max ρ, swept over 0.05 … 0.95 in steps of 0.05; the value is "
       "shown as Δp @ f). Flow: Table 4 as in `pipelines/mgt.toml` (Gaussian σ = 1, 3×3 square SE).", "",
       "Produced by `dev/bench/mgt-calibration.sh` on " + datetime.date.today().isoformat() + ".", "",
       "| method | " + " | ".join(f"{n} (n = {counts.get(n, '?')})" for n in names) + " |",
       "|---|" + "---|" * len(names)]
for label, name in rows:
    b = best(name)
    cells = [f"{b[n][0]:.3f} @ {b[n][1]}" if name not in ("mean-edges", "mean-bright", "otsu") else
             (f"{b[n][0]:.3f}" + ("" if name != "otsu" else (" (inverted)" if b[n][1] == "true" else " (bright objects)")))
             for n in names]
    out.append(f"| {label} | " + " | ".join(cells) + " |")
out += ["", "The paper's five fractions (0.95 … 0.75) for rule `edges`:", ""]
names_e, header, data, cols = table("edges")
out.append("| f | " + " | ".join(names_e) + " |")
out.append("|---|" + "---|" * len(names_e))
for row in data:
    if row[0] in ("0.75", "0.8", "0.85", "0.9", "0.95"):
        out.append(f"| {row[0]} | " + " | ".join(f"{float(row[j]):.3f}" for j in cols) + " |")
(pathlib.Path("docs") / "mgt-calibration-table.md").write_text("\n".join(out) + "\n")
PY
echo "wrote docs/mgt-calibration-table.md"
