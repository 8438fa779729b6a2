#!/usr/bin/env bash
# Times mmpipe's planning operators beside their peers, in one run on one
# machine, and writes docs/benchmarks-planning.md (issue #5):
#
#   dev/bench/planning-peers.sh [--repeat R] [--frames N] [--fps-runs K]
#       [--per-map P] [--maps DIR] [--only PARTS] [--no-criterion] [--out FILE]
#
# - landmap on a 4096 x 4096 random map (about 10 % obstacles, square:3,
#   step 8) through `mmpipe apply landmap --repeat R`, against the chessboard
#   distance transform of the Rust crate imageproc (dev/bench/
#   imageproc-peer), at 1 thread and at all threads;
# - frames per second of land map + weighted plan on N generated 640 x 480
#   rooms (dev/bench/pipelines/frame-plan.toml, `mmpipe run --frames`),
#   K sequences at 1 and at all threads, and the criterion bench
#   frame/640x480 unless --no-criterion;
# - astar per query on the 512 x 512 Moving AI maps of DIR (default
#   ../shared/data/maps), P problems per map, against tcod and nano-astar
#   (Python packages from PyPI, in target/bench-venv), every path checked
#   against the scenario's optimal length. Skipped, loudly, without the maps.
#
# PARTS is a comma-separated subset of landmap,frame,astar. Defaults: R = 15,
# N = 200, K = 5, P = 200: about 5 minutes on 2 cores once built. Run it on a
# quiet machine (load average below 1) for figures worth publishing.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
COMMAND="dev/bench/planning-peers.sh${*:+ $*}"

REPEAT=15
FRAMES=200
FPS_RUNS=5
PER_MAP=200
MAPS="$(cd "$ROOT/.." && pwd)/shared/data/maps"
ONLY="landmap,frame,astar"
CRITERION=1
OUT=""
while [ $# -gt 0 ]; do
  case "$1" in
    --repeat) REPEAT="$2"; shift 2 ;;
    --frames) FRAMES="$2"; shift 2 ;;
    --fps-runs) FPS_RUNS="$2"; shift 2 ;;
    --per-map) PER_MAP="$2"; shift 2 ;;
    --maps) MAPS="$2"; shift 2 ;;
    --only) ONLY="$2"; shift 2 ;;
    --no-criterion) CRITERION=0; shift ;;
    --out) OUT="$2"; shift 2 ;;
    -h|--help) sed -n '2,25p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "planning-peers.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done

say() { echo "[planning-peers] $*" >&2; }

say "building mmpipe (release)"
cargo build --release
MMPIPE="$ROOT/target/release/mmpipe"

if [ ! -f "$MAPS/index.csv" ]; then
  bar="$(printf '!%.0s' $(seq 78))"
  echo "$bar" >&2
  say "$MAPS is missing: the astar comparison (mmpipe vs tcod and nano-astar) is SKIPPED"
  echo "$bar" >&2
fi

# Python environment with the peers (shared with run-peers.sh).
VENV="$ROOT/target/bench-venv"
PY="${PYTHON:-python3}"
if [ ! -x "$VENV/bin/python" ]; then
  say "creating $VENV"
  "$PY" -m venv "$VENV"
  "$VENV/bin/python" -m pip install --quiet --upgrade pip || true
fi
pip_peer() { # PYPI-PACKAGE IMPORT-NAME
  if "$VENV/bin/python" -c "import $2" 2>/dev/null; then
    return
  fi
  say "installing $1"
  "$VENV/bin/python" -m pip install --quiet "$1" || say "could not install $1: it is left out"
}
pip_peer numpy numpy
pip_peer tcod tcod.path
pip_peer nano-astar nano_astar

# The imageproc peer (a workspace of its own, as in run-peers.sh).
PEER_DIR="$ROOT/dev/bench/imageproc-peer"
PEER_TARGET="$ROOT/target/bench-imageproc"
PEER_BIN="$PEER_TARGET/release/mmpipe-imageproc-peer"
if [[ ",$ONLY," == *",landmap,"* ]]; then
  say "building the imageproc peer"
  if ! CARGO_TARGET_DIR="$PEER_TARGET" cargo build --release --manifest-path "$PEER_DIR/Cargo.toml"; then
    say "the imageproc peer did not build: imageproc is left out"
    rm -f "$PEER_BIN"
  fi
fi
IMAGEPROC_VERSION="$(sed -n '/^name = "imageproc"$/{n;s/^version = "\(.*\)"$/\1/p;}' "$PEER_DIR/Cargo.lock" 2>/dev/null || true)"

if [ "$CRITERION" = 1 ] && [[ ",$ONLY," == *",frame,"* ]]; then
  say "building the criterion benches of mmpipe-planning"
  cargo bench -p mmpipe-planning --bench planning --no-run || CRITERION=0
fi

ARGS=(--root "$ROOT" --mmpipe "$MMPIPE" --imageproc "$PEER_BIN" --imageproc-version "$IMAGEPROC_VERSION"
      --maps "$MAPS" --repeat "$REPEAT" --frames "$FRAMES" --fps-runs "$FPS_RUNS" --per-map "$PER_MAP"
      --only "$ONLY" --command "$COMMAND")
[ "$CRITERION" = 1 ] && ARGS+=(--criterion)
[ -n "$OUT" ] && ARGS+=(--out "$OUT")

say "timing"
# OpenBLAS tuning variables slow numpy down on some processors; nothing here
# uses BLAS, so they are cleared for the measurement only.
env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE "$VENV/bin/python" "$ROOT/dev/bench/planning_peers.py" "${ARGS[@]}"
