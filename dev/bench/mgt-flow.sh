#!/usr/bin/env bash
# Times the whole MGT flow (pipelines/mgt.toml, 5-value sweep) against the
# same flow written with OpenCV + NumPy (mgt_flow.py), at 1024x1024 and
# 4096x4096, 1 thread and all threads, in one run; writes
# docs/benchmarks-mgt.md with the per-node profile of the largest run.
#
#   dev/bench/mgt-flow.sh [REPEATS]
set -euo pipefail
cd "$(dirname "$0")/../.."
repeats="${1:-5}"
cargo build --release --quiet
mmpipe="$PWD/target/release/mmpipe"
venv=target/bench-venv
if [ ! -x "$venv/bin/python" ]; then python3 -m venv "$venv"; fi
"$venv/bin/pip" install --quiet numpy opencv-python-headless >/dev/null
work=target/bench-mgt
mkdir -p "$work"
cores=$(nproc)
{
  echo "# Benchmark: the MGT flow against OpenCV + NumPy"
  echo
  echo "The whole flow of \`pipelines/mgt.toml\` with the paper's five fractions (reading the image and"
  echo "the ideal, Table 4 steps 1–7, writing the chosen segmentation), against the same flow written"
  echo "plainly with OpenCV + NumPy (\`dev/bench/mgt_flow.py\`), on a generated scene."
  echo "Median of $repeats runs; mmpipe's time is the run's total wall time (\`--profile\`), Python's the"
  echo "flow's wall time inside the interpreter. Ratio = mmpipe / OpenCV + NumPy (target ≤ 0.33)."
  echo
  echo "Machine: $(lscpu | sed -n 's/^Model name: *//p'), $cores cores. Date: $(date -u +%F)."
  echo "Command: \`dev/bench/mgt-flow.sh $repeats\`."
  echo
  echo "| size | threads | mmpipe ms | OpenCV + NumPy ms | ratio | met? |"
  echo "|---|---|---|---|---|---|"
} > "$work/report.md"
for size in 1024 4096; do
  "$mmpipe" apply scene --param width=$size --param height=$size --param seed=3 \
    --out image="$work/scene-$size.png" --out ideal="$work/ideal-$size.png" > /dev/null
  for threads in 1 $cores; do
    times=()
    for _ in $(seq "$repeats"); do
      t=$("$mmpipe" --threads $threads run pipelines/mgt.toml --output-dir "$work/out" --profile \
            --input image="$work/scene-$size.png" --input ideal="$work/ideal-$size.png" \
            --set 'sweep.values=[0.95, 0.9, 0.85, 0.8, 0.75]' 2>&1 >/dev/null | sed -n 's/^total \([0-9.]*\) ms.*/\1/p')
      times+=("$t")
    done
    mm=$(printf '%s\n' "${times[@]}" | sort -g | sed -n "$(( (repeats + 1) / 2 ))p")
    py=$("$venv/bin/python" dev/bench/mgt_flow.py "$work/scene-$size.png" "$work/ideal-$size.png" \
           "$work/py-$size.png" $threads "$repeats" | python3 -c 'import json,sys; print(json.load(sys.stdin)["median_ms"])')
    python3 - "$size" "$threads" "$mm" "$py" >> "$work/report.md" <<'PY'
import sys
size, threads, mm, py = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
r = mm / py
print(f"| {size}×{size} | {threads} | {mm:.1f} | {py:.1f} | {r:.2f} | {'yes' if r <= 1/3 else 'no'} |")
PY
  done
done
{
  echo
  echo "Per-node profile of the 4096×4096 run on $cores threads (one run):"
  echo
  echo '```text'
  "$mmpipe" run pipelines/mgt.toml --output-dir "$work/out" --profile \
    --input image="$work/scene-4096.png" --input ideal="$work/ideal-4096.png" \
    --set 'sweep.values=[0.95, 0.9, 0.85, 0.8, 0.75]' 2>&1 >/dev/null | grep -v '^wrote'
  echo '```'
} >> "$work/report.md"
# Sections measured by hand (before/after comparisons) live below the
# marker and are kept across regenerations.
marker='<!-- kept by mgt-flow.sh: hand-measured sections below -->'
{
  echo
  echo "$marker"
  if [ -f docs/benchmarks-mgt.md ] && grep -qF "$marker" docs/benchmarks-mgt.md; then
    sed -n "/$marker/,\$p" docs/benchmarks-mgt.md | tail -n +2
  fi
} >> "$work/report.md"
cp "$work/report.md" docs/benchmarks-mgt.md
echo "wrote docs/benchmarks-mgt.md"
