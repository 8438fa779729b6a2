#!/usr/bin/env python3
"""`thin` and `skeletonize` against scikit-image on the shared images.

    target/bench-venv/bin/python dev/bench/thinning_skimage.py \
        --mmpipe target/release/mmpipe [--data ../shared/data/segmentation]

For every image of the segmentation index (decoded once here with Pillow,
grey), three binary inputs, each given to both sides as the same .npy file:
the human mask, the image's Otsu mask, and its thick edges (morphological
gradient of a 3x3 square >= 0.3 of its maximum, what MGT produces). Each is
thinned by `mmpipe apply thin` / `skeletonize` and by
`skimage.morphology.thin` / `skeletonize`; the table counts differing pixels,
and the time of both sides summed over the images (mmpipe: the whole
`mmpipe apply` process, so it includes start-up and file I/O; skimage: the
call alone).
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image
from scipy import ndimage as ndi
from skimage import filters, morphology


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mmpipe", required=True)
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[3] / "shared/data/segmentation"))
    ap.add_argument("--limit", type=int, default=0)
    args = ap.parse_args()
    data = Path(args.data)
    index = data / "index.csv"
    if not index.exists():
        print(f"{index} is missing: nothing to compare", file=sys.stderr)
        return 1
    with open(index, newline="") as f:
        rows = list(csv.DictReader(f))
    if args.limit:
        rows = rows[: args.limit]
    import skimage

    totals: dict[tuple[str, str], list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for row in rows:
            img = np.asarray(Image.open(data / row["image"]).convert("L"), dtype=np.uint8)
            human = np.asarray(Image.open(data / row["mask"]).convert("L")) > 127
            otsu = img > filters.threshold_otsu(img)
            grad = ndi.grey_dilation(img, size=3).astype(np.int16) - ndi.grey_erosion(img, size=3)
            edges = grad >= 0.3 * grad.max()
            for source, mask in (("human mask", human), ("Otsu mask", otsu), ("thick edges", edges)):
                np.save(work / "in.npy", (mask * 255).astype(np.uint8))
                for op, reference in (("thin", morphology.thin), ("skeletonize", morphology.skeletonize)):
                    t0 = time.perf_counter()
                    r = subprocess.run([args.mmpipe, "-q", "apply", op, "--in", f"image={work / 'in.npy'}",
                                        "--out", f"image={work / 'out.npy'}"], capture_output=True, text=True)
                    t1 = time.perf_counter()
                    if r.returncode != 0:
                        raise RuntimeError(r.stderr)
                    got = np.load(work / "out.npy") != 0
                    t2 = time.perf_counter()
                    want = reference(mask)
                    t3 = time.perf_counter()
                    t = totals.setdefault((op, source), [0, 0, 0, 0, 0.0, 0.0])
                    bad = int(np.count_nonzero(got != want))
                    t[0] += 1
                    t[1] += mask.size
                    t[2] += bad
                    t[3] += bad > 0
                    t[4] += (t1 - t0) * 1000
                    t[5] += (t3 - t2) * 1000
            print(f"{row['id']}: done", file=sys.stderr)
    lines = [
        f"`thin` and `skeletonize` against scikit-image {skimage.__version__} on the {len(rows)} images of "
        "`shared/data/segmentation` (`dev/bench/thinning_skimage.py`):",
        "",
        "| operator | input | images | pixels | differing pixels | images with a difference | "
        "mmpipe process, ms total | skimage call, ms total |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for (op, source), (n, px, bad, imgs, tm, ts) in totals.items():
        lines.append(f"| {op} | {source} | {n} | {px} | {bad} | {imgs} | {tm:.0f} | {ts:.0f} |")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
