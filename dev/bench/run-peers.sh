#!/usr/bin/env bash
# Times mmpipe against its peers (OpenCV, scipy.ndimage, scikit-image, DIPlib
# and the Rust crate imageproc) on the same 4096 x 4096 images, in one run,
# and writes docs/benchmarks.md. Run it again at any time to refresh the page.
#
#   dev/bench/run-peers.sh [--repeat R] [--rounds N] [--only REGEX] [--out FILE]
#
# Steps: build mmpipe and its plugins in release mode; create (or reuse) a
# Python environment in target/bench-venv with the Python peers from PyPI (a
# package that fails to install is left out and marked n/a in the table);
# build the imageproc peer (dev/bench/imageproc-peer, a workspace of
# its own, built into target/bench-imageproc); then peers.py generates the
# images, times everything at 1 thread and at all threads, and writes the
# report. A full run (5 rounds) takes about 10-15 minutes on 2 cores.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
COMMAND="dev/bench/run-peers.sh${*:+ $*}"

REPEAT=7
ROUNDS=5
ONLY=""
OUT=""
while [ $# -gt 0 ]; do
  case "$1" in
    --repeat) REPEAT="$2"; shift 2 ;;
    --rounds) ROUNDS="$2"; shift 2 ;;
    --only) ONLY="$2"; shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    -h|--help) sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "run-peers.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done

say() { echo "[run-peers] $*" >&2; }

say "building mmpipe (release)"
cargo build --release

VENV="$ROOT/target/bench-venv"
PY="${PYTHON:-python3}"
if [ ! -x "$VENV/bin/python" ]; then
  say "creating $VENV"
  "$PY" -m venv "$VENV"
  "$VENV/bin/python" -m pip install --quiet --upgrade pip || true
fi
FAILED=()
pip_peer() { # PEER-NAME PYPI-PACKAGE IMPORT-NAME
  if "$VENV/bin/python" -c "import $3" 2>/dev/null; then
    return
  fi
  say "installing $2"
  if ! "$VENV/bin/python" -m pip install --quiet "$2"; then
    say "could not install $2: $1 is left out"
    FAILED+=("$1")
  fi
}
"$VENV/bin/python" -c "import numpy" 2>/dev/null || "$VENV/bin/python" -m pip install --quiet numpy
pip_peer OpenCV opencv-python-headless cv2
pip_peer scipy scipy scipy.ndimage
pip_peer scikit-image scikit-image skimage
pip_peer DIPlib diplib diplib

PEER_DIR="$ROOT/dev/bench/imageproc-peer"
PEER_TARGET="$ROOT/target/bench-imageproc"
PEER_BIN="$PEER_TARGET/release/mmpipe-imageproc-peer"
say "building the imageproc peer"
if ! CARGO_TARGET_DIR="$PEER_TARGET" cargo build --release --manifest-path "$PEER_DIR/Cargo.toml"; then
  say "the imageproc peer did not build: imageproc is left out"
  rm -f "$PEER_BIN"
fi
IMAGEPROC_VERSION="$(sed -n '/^name = "imageproc"$/{n;s/^version = "\(.*\)"$/\1/p;}' "$PEER_DIR/Cargo.lock" 2>/dev/null || true)"

ARGS=(--root "$ROOT" --repeat "$REPEAT" --rounds "$ROUNDS" --imageproc "$PEER_BIN" --imageproc-version "$IMAGEPROC_VERSION"
      --command "$COMMAND")
[ ${#FAILED[@]} -gt 0 ] && ARGS+=(--failed "$(IFS=,; echo "${FAILED[*]}")")
[ -n "$ONLY" ] && ARGS+=(--only "$ONLY")
[ -n "$OUT" ] && ARGS+=(--out "$OUT")

say "timing (this takes a while)"
# OpenBLAS tuning variables slow numpy down on some processors; the peers
# here do not use BLAS, so they are cleared for the measurement only.
env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE "$VENV/bin/python" "$ROOT/dev/bench/peers.py" "${ARGS[@]}"
