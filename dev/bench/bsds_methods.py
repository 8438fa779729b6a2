#!/usr/bin/env python3
"""BSDS500 boundary figures (ODS, OIS, AP) of the edge methods mmpipe ships.

    target/bench-venv/bin/python dev/bench/bsds_methods.py --mmpipe target/release/mmpipe \
        [--data ../shared/data/segmentation/bsds500] [--work target/bench-bsds]

Each method writes one 8-bit boundary map per image (`<work>/<method>/<id>.png`),
computed with `mmpipe apply` on the image as mmpipe reads it (JPEG, Rec. 601
luma); NumPy only scales or stacks the operators' outputs into 8 bits. Then
`mmpipe evaluate-boundaries DIR --pb <work>/<method>` scores them (99
thresholds, maxDist 0.0075, maps thinned: the suite's defaults).

- `sobel`: the Sobel magnitude of the image, divided by its maximum.
- `mgt`: the morphological gradient (square:3) of the Gaussian-smoothed image
  (sigma 1), divided by its maximum: thresholding it at t is MGT with
  fraction t (rule `edges`), so the benchmark's threshold sweep is the MGT
  sweep.
- `canny`: `canny` (sigma 1, low = 0.4 high) for 40 values of high spread
  over the magnitude range; a pixel's strength is the largest high at which
  it is an edge (scaled to 8 bits), so thresholding the map sweeps Canny's
  high threshold.
- `mgt-zero-crossings`: the gradient kept only on the zero crossings of the
  morphological Laplacian (`zero_crossings`), divided by its maximum:
  thresholding it at t is `pipelines/mgt-zero-crossings.toml` at fraction t.
- `mgt+hysteresis`: `hysteresis` of the same gradient with low = 0.5 high,
  high = 40 fractions of its maximum, stacked the same way: MGT as the high
  threshold with half of it as the low one. (The benchmark thins every
  binarized map, so a `thin` step in the flow would change nothing here.)

Prints a Markdown table and writes it to `<work>/report.md`.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image


def apply(mmpipe, op, inputs, params, out):
    cmd = [mmpipe, "-q", "apply", op]
    for port, path in inputs.items():
        cmd += ["--in", f"{port}={path}"]
    for k, v in params.items():
        cmd += ["--param", f"{k}={v}"]
    cmd += ["--out", f"image={out}"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"mmpipe apply {op}: {r.stderr.strip()}")
    return np.load(out)


def to8(x: np.ndarray) -> np.ndarray:
    m = float(x.max())
    return np.zeros(x.shape, np.uint8) if m <= 0 else np.clip(np.rint(x / m * 255), 0, 255).astype(np.uint8)


def stacked(levels: np.ndarray, masks) -> np.ndarray:
    """A pixel's strength: the largest level whose mask holds it."""
    out = np.zeros(masks[0].shape, np.float64)
    for level, mask in zip(levels, masks):
        out[mask] = np.maximum(out[mask], level)
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mmpipe", required=True)
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[3] / "shared/data/segmentation/bsds500"))
    ap.add_argument("--work", default="target/bench-bsds")
    ap.add_argument("--steps", type=int, default=40, help="thresholds stacked for canny and hysteresis")
    args = ap.parse_args()
    data, work = Path(args.data), Path(args.work)
    tmp = work / "tmp"
    tmp.mkdir(parents=True, exist_ok=True)
    with open(data / "index.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    # The index's paths are relative to its parent folder (bsds500/images/...).
    base = data.parent
    ids = sorted({r["id"]: base / r["image"] for r in rows}.items())
    methods = ["sobel", "mgt", "canny", "mgt+hysteresis", "mgt-zero-crossings"]
    for m in methods:
        (work / m).mkdir(parents=True, exist_ok=True)
    fractions = (np.arange(args.steps) + 1) / (args.steps + 1)
    for n, (image_id, image) in enumerate(ids):
        sob = apply(args.mmpipe, "sobel", {"image": image}, {}, tmp / "sobel.npy")
        Image.fromarray(to8(sob)).save(work / "sobel" / f"{image_id}.png")
        smooth = tmp / "smooth.npy"
        apply(args.mmpipe, "gaussian", {"image": image}, {"sigma": 1.0, "output": "grayf32"}, smooth)
        grad = apply(args.mmpipe, "gradient", {"image": smooth}, {"se": "square:3"}, tmp / "grad.npy")
        Image.fromarray(to8(grad)).save(work / "mgt" / f"{image_id}.png")
        lap = tmp / "lap.npy"
        apply(args.mmpipe, "laplacian", {"image": smooth}, {"se": "square:3"}, lap)
        zc = apply(args.mmpipe, "zero_crossings", {"gradient": tmp / "grad.npy", "laplacian": lap},
                   {"threshold": "{fraction_of_max = 0.0}"}, tmp / "zc.npy")
        Image.fromarray(to8(np.where(zc != 0, grad, 0))).save(work / "mgt-zero-crossings" / f"{image_id}.png")
        # Canny's magnitude is 4x a step for 8-bit input; sweep high over it.
        top = float(sob.max())
        masks = []
        for fr in fractions:
            high = fr * top
            e = apply(args.mmpipe, "canny", {"image": image}, {"sigma": 1.0, "low": 0.4 * high, "high": high},
                      tmp / "canny.npy")
            masks.append(e != 0)
        Image.fromarray(to8(stacked(fractions, masks))).save(work / "canny" / f"{image_id}.png")
        gtop = float(grad.max())
        masks = []
        for fr in fractions:
            e = apply(args.mmpipe, "hysteresis", {"image": tmp / "grad.npy"},
                      {"low": 0.5 * fr * gtop, "high": fr * gtop, "connectivity": 8}, tmp / "hyst.npy")
            masks.append(e != 0)
        Image.fromarray(to8(stacked(fractions, masks))).save(work / "mgt+hysteresis" / f"{image_id}.png")
        print(f"{image_id}: maps written ({n + 1}/{len(ids)})", file=sys.stderr)
    lines = [
        f"BSDS500 boundary benchmark on the {len(ids)} images of `shared/data/segmentation/bsds500` "
        f"({len(rows)} human annotations), `mmpipe evaluate-boundaries` with the suite's defaults "
        "(`dev/bench/bsds_methods.py`):",
        "",
        "| method | ODS F | ODS R | ODS P | OIS F | AP |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    results = {}
    for m in methods:
        r = subprocess.run([args.mmpipe, "-q", "evaluate-boundaries", str(data), "--pb", str(work / m), "--json",
                            "--output-dir", str(work / f"{m}-eval")], capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(r.stderr)
        j = json.loads(r.stdout)
        results[m] = j
        lines.append(f"| {m} | {j['ods']['f']:.3f} | {j['ods']['recall']:.3f} | {j['ods']['precision']:.3f} | "
                     f"{j['ois']['f']:.3f} | {j['ap']:.3f} |")
    (work / "report.md").write_text("\n".join(lines) + "\n")
    (work / "report.json").write_text(json.dumps(results, indent=1))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
