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
  echo "Median of $repeats runs. mmpipe's time is the wall time of the whole one-shot \`mmpipe run\` process"
  echo "(start, plugin loading, reading, the flow, writing, exit; a cold run each time), with the run's own"
  echo "total (\`--profile\`) beside it; Python's is the flow's wall time inside the interpreter (imports"
  echo "excluded). Ratio = mmpipe process / OpenCV + NumPy. Targets (issue #18): ratio ≤ 0.10 at 1024²"
  echo "and ≤ 0.05 at 4096², on 1 and on all threads; all threads ≥ 1.6× faster than 1 at both sizes."
  echo
  echo "Machine: $(lscpu | sed -n 's/^Model name: *//p'), $cores cores. Date: $(date -u +%F)."
  echo "Load average before the run: $(cut -d' ' -f1-3 /proc/loadavg)."
  echo "Command: \`dev/bench/mgt-flow.sh $repeats\`."
  echo
  echo "| size | threads | mmpipe process ms | (run's own total ms) | OpenCV + NumPy ms | ratio | met? | speed-up over 1 thread | met? |"
  echo "|---|---|---|---|---|---|---|---|---|"
} > "$work/report.md"
for size in 1024 4096; do
  "$mmpipe" apply scene --param width=$size --param height=$size --param seed=3 \
    --out image="$work/scene-$size.png" --out ideal="$work/ideal-$size.png" > /dev/null
  one_thread=""
  for threads in 1 $cores; do
    times=()
    totals=()
    for _ in $(seq "$repeats"); do
      start=$(date +%s%N)
      t=$("$mmpipe" --threads $threads run pipelines/mgt.toml --output-dir "$work/out" --profile \
            --input image="$work/scene-$size.png" --input ideal="$work/ideal-$size.png" \
            --set 'sweep.values=[0.95, 0.9, 0.85, 0.8, 0.75]' 2>&1 >/dev/null | sed -n 's/^total \([0-9.]*\) ms.*/\1/p')
      end=$(date +%s%N)
      times+=("$(( (end - start) / 1000 ))")
      totals+=("$t")
    done
    mm=$(printf '%s\n' "${times[@]}" | sort -g | sed -n "$(( (repeats + 1) / 2 ))p")
    total=$(printf '%s\n' "${totals[@]}" | sort -g | sed -n "$(( (repeats + 1) / 2 ))p")
    py=$("$venv/bin/python" dev/bench/mgt_flow.py "$work/scene-$size.png" "$work/ideal-$size.png" \
           "$work/py-$size.png" $threads "$repeats" | python3 -c 'import json,sys; print(json.load(sys.stdin)["median_ms"])')
    python3 - "$size" "$threads" "$mm" "$total" "$py" "$one_thread" >> "$work/report.md" <<'PY'
import sys
size, threads = int(sys.argv[1]), sys.argv[2]
mm, total, py = float(sys.argv[3]) / 1000, float(sys.argv[4]), float(sys.argv[5])
one = float(sys.argv[6]) / 1000 if sys.argv[6] else None
r = mm / py
limit = 0.10 if size <= 1024 else 0.05
speed = f"{one / mm:.2f}×" if one else ""
speed_met = ("yes" if one / mm >= 1.6 else "**no**") if one else ""
print(f"| {size}×{size} | {threads} | {mm:.1f} | {total:.1f} | {py:.1f} | {r:.3f} | "
      f"{'yes' if r <= limit else '**no**'} (≤ {limit}) | {speed} | {speed_met} |")
PY
    [ -z "$one_thread" ] && one_thread="$mm"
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
