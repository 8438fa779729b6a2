#!/usr/bin/env python3
"""`sobel` and `canny` against scipy and scikit-image on the shared images.

    target/bench-venv/bin/python dev/bench/edges_skimage.py \
        --mmpipe target/release/mmpipe [--data ../shared/data/segmentation]

Every image of the segmentation index, decoded once here (Pillow, grey, u8)
and given to both sides as the same .npy file:

- `sobel` (magnitude) against `np.sqrt(ndi.sobel(x, 0)**2 + ndi.sobel(x, 1)**2)`
  of the image as float64, rounded to float32 (mmpipe writes grayf32):
  pixels whose f32 values differ;
- `canny` against `skimage.feature.canny(image, sigma, low, high)` for
  sigma 1 and 2 and thresholds (20, 50) and (40, 100) grey levels: edge
  pixels that differ.

The tolerance the test suite holds mmpipe to is the one this run shows.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image
from scipy import ndimage as ndi
from skimage import feature


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mmpipe", required=True)
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[3] / "shared/data/segmentation"))
    ap.add_argument("--limit", type=int, default=0)
    args = ap.parse_args()
    data = Path(args.data)
    with open(data / "index.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    if args.limit:
        rows = rows[: args.limit]
    import skimage

    cases = [("sobel magnitude", "sobel", {}, None)]
    for sigma in (1.0, 2.0):
        for low, high in ((20, 50), (40, 100)):
            cases.append((f"canny σ = {sigma:g}, {low} / {high}", "canny",
                          {"sigma": sigma, "low": low, "high": high}, (sigma, low, high)))
    totals = {name: [0, 0, 0, 0, 0] for name, *_ in cases}  # images, pixels, differing, images differing, edge px
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for row in rows:
            img = np.asarray(Image.open(data / row["image"]).convert("L"), dtype=np.uint8)
            np.save(work / "in.npy", img)
            for name, op, params, canny_args in cases:
                cmd = [args.mmpipe, "-q", "apply", op, "--in", f"image={work / 'in.npy'}",
                       "--out", f"image={work / 'out.npy'}"]
                for k, v in params.items():
                    cmd += ["--param", f"{k}={v}"]
                r = subprocess.run(cmd, capture_output=True, text=True)
                if r.returncode != 0:
                    raise RuntimeError(r.stderr)
                got = np.load(work / "out.npy")
                if canny_args is None:
                    x = img.astype(np.float64)
                    want = np.sqrt(ndi.sobel(x, 0) ** 2 + ndi.sobel(x, 1) ** 2).astype(np.float32)
                    bad = int(np.count_nonzero(got != want))
                    edge = 0
                else:
                    want = feature.canny(img, *canny_args)
                    bad = int(np.count_nonzero((got != 0) != want))
                    edge = int(want.sum())
                t = totals[name]
                t[0] += 1
                t[1] += img.size
                t[2] += bad
                t[3] += bad > 0
                t[4] += edge
            print(f"{row['id']}: done", file=sys.stderr)
    lines = [
        f"`sobel` and `canny` against scipy / scikit-image {skimage.__version__} on the {len(rows)} images of "
        "`shared/data/segmentation` (`dev/bench/edges_skimage.py`):",
        "",
        "| case | images | pixels | skimage's edge pixels | differing pixels | images with a difference |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for name, (n, px, bad, imgs, edge) in totals.items():
        lines.append(f"| {name} | {n} | {px} | {edge if edge else '—'} | {bad} | {imgs} |")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
