#!/usr/bin/env python3
"""The geodesic operators against scikit-image (and scipy, DIPlib) on the
shared images: pixels and time.

    target/bench-venv/bin/python dev/bench/geodesic_skimage.py \
        --mmpipe target/release/mmpipe [--data ../shared/data/segmentation] \
        [--out target/bench-geodesic/report.md]

Part 1, exactness: every image of the segmentation index (Weizmann horses,
GrabCut, ISBI EM), decoded once here (Pillow, grey) and given to both sides
as the same .npy file, through these cases:

- reconstruct by dilation, 8- and 4-connected, of the image minus 40
  (clipped at 0) under the image (the h-dome marker), and by erosion of the
  image plus 40 (clipped at 255) above it; `skimage.morphology.reconstruction`
  with its default footprint (3x3) and with a cross;
- the same by dilation on f32 (image / 255 and the marker scaled alike);
- fill_holes of the image's Otsu mask against `scipy.ndimage.binary_fill_holes`
  (default structure: 4-connected background);
- hysteresis of the Sobel magnitude (`skimage.filters.sobel`, as f32) with
  thresholds 0.05 and 0.15 given as numpy float64 (so that skimage compares
  both in f64, as mmpipe does), and of the gray8 image at 100 / 180;
- h_maxima and h_minima of the gray8 image (h = 20, and a fractional
  h = 12.5 that sends skimage to float64) and of the f32 image (h = 0.05).

A binary result is compared as a mask (mmpipe writes 0/255, skimage 0/1 or
booleans); a reconstruction value by value. The report counts differing
pixels per case over all images.

Part 2, time: one generated 2048 x 2048 image of smooth hills with noise;
reconstruction by dilation of the h-dome marker (h = 40), 8-connected, u8:
`mmpipe apply reconstruct --repeat 7` (the operator's median wall time, input
already read), skimage's `reconstruction` (median of 3) and, when the
`diplib` package imports, `dip.MorphologicalReconstruction` (median of 3).
"""

from __future__ import annotations

import argparse
import csv
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image
from scipy import ndimage as ndi
from skimage import filters, morphology

CROSS = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


def apply(mmpipe: str, work: Path, op: str, inputs: dict, params: dict) -> np.ndarray:
    args = [mmpipe, "-q", "apply", op]
    for port, array in inputs.items():
        path = work / f"in-{port}.npy"
        np.save(path, array)
        args += ["--in", f"{port}={path}"]
    for k, v in params.items():
        args += ["--param", f"{k}={v}"]
    out = work / "out.npy"
    args += ["--out", f"image={out}"]
    r = subprocess.run(args, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"mmpipe apply {op} failed: {r.stderr.strip()}")
    return np.load(out)


def cases(img: np.ndarray):
    """(name, mmpipe op, inputs, params, skimage callable, kind)."""
    u8 = img
    dome_marker = np.clip(u8.astype(np.int16) - 40, 0, 255).astype(np.uint8)
    cap_marker = np.clip(u8.astype(np.int16) + 40, 0, 255).astype(np.uint8)
    f32 = (u8 / np.float32(255)).astype(np.float32)
    f32_marker = (dome_marker / np.float32(255)).astype(np.float32)
    otsu = u8 > filters.threshold_otsu(u8)
    sobel = filters.sobel(u8.astype(np.float64) / 255).astype(np.float32)
    yield ("reconstruct dilation, 8, u8", "reconstruct", {"marker": dome_marker, "mask": u8}, {},
           lambda: morphology.reconstruction(dome_marker, u8, method="dilation"), "values")
    yield ("reconstruct dilation, 4, u8", "reconstruct", {"marker": dome_marker, "mask": u8}, {"connectivity": 4},
           lambda: morphology.reconstruction(dome_marker, u8, method="dilation", footprint=CROSS), "values")
    yield ("reconstruct erosion, 8, u8", "reconstruct", {"marker": cap_marker, "mask": u8}, {"method": "erosion"},
           lambda: morphology.reconstruction(cap_marker, u8, method="erosion"), "values")
    yield ("reconstruct erosion, 4, u8", "reconstruct", {"marker": cap_marker, "mask": u8},
           {"method": "erosion", "connectivity": 4},
           lambda: morphology.reconstruction(cap_marker, u8, method="erosion", footprint=CROSS), "values")
    yield ("reconstruct dilation, 8, f32", "reconstruct", {"marker": f32_marker, "mask": f32}, {},
           lambda: morphology.reconstruction(f32_marker, f32, method="dilation"), "values")
    yield ("fill_holes of the Otsu mask", "fill_holes", {"image": (otsu * 255).astype(np.uint8)}, {},
           lambda: ndi.binary_fill_holes(otsu), "mask")
    yield ("hysteresis, Sobel f32, 0.05 / 0.15", "hysteresis", {"image": sobel}, {"low": 0.05, "high": 0.15},
           lambda: filters.apply_hysteresis_threshold(sobel, np.float64(0.05), np.float64(0.15)), "mask")
    yield ("hysteresis, u8, 100 / 180", "hysteresis", {"image": u8}, {"low": 100, "high": 180},
           lambda: filters.apply_hysteresis_threshold(u8, np.float64(100), np.float64(180)), "mask")
    yield ("h_maxima, u8, h = 20", "h_maxima", {"image": u8}, {"h": 20},
           lambda: morphology.h_maxima(u8, 20), "mask")
    yield ("h_maxima, u8, h = 12.5", "h_maxima", {"image": u8}, {"h": 12.5},
           lambda: morphology.h_maxima(u8, 12.5), "mask")
    yield ("h_minima, u8, h = 20", "h_minima", {"image": u8}, {"h": 20},
           lambda: morphology.h_minima(u8, 20), "mask")
    yield ("h_maxima, f32, h = 0.05", "h_maxima", {"image": f32}, {"h": 0.05},
           lambda: morphology.h_maxima(f32, 0.05), "mask")
    yield ("h_minima, f32, h = 0.05", "h_minima", {"image": f32}, {"h": 0.05},
           lambda: morphology.h_minima(f32, 0.05), "mask")


def hills(n: int, seed: int = 5) -> np.ndarray:
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:n, :n] / 40.0
    v = np.sin(xx + rng.random() * 6) + np.sin(yy + rng.random() * 6) + np.sin((xx + yy) / 3 + rng.random() * 6)
    v = (v + 3) / 6 * 220 + rng.integers(0, 30, (n, n))
    return np.clip(v, 0, 255).astype(np.uint8)


def median_time(f, runs: int = 3) -> float:
    ts = []
    for _ in range(runs):
        t = time.perf_counter()
        f()
        ts.append((time.perf_counter() - t) * 1000)
    return statistics.median(ts)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mmpipe", required=True)
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[3] / "shared/data/segmentation"))
    ap.add_argument("--out", default="target/bench-geodesic/report.md")
    ap.add_argument("--limit", type=int, default=0, help="at most this many images (0 = all)")
    args = ap.parse_args()
    data = Path(args.data)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    import skimage

    lines = []
    index = data / "index.csv"
    if not index.exists():
        print(f"{index} is missing: the exactness part is skipped", file=sys.stderr)
        rows = []
    else:
        with open(index, newline="") as f:
            rows = list(csv.DictReader(f))
        if args.limit:
            rows = rows[: args.limit]
    totals: dict[str, list[int]] = {}  # case -> [images, pixels, differing pixels, images differing]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for row in rows:
            img = np.asarray(Image.open(data / row["image"]).convert("L"), dtype=np.uint8)
            for name, op, inputs, params, reference, kind in cases(img):
                got = apply(args.mmpipe, work, op, inputs, params)
                want = reference()
                if kind == "mask":
                    bad = int(np.count_nonzero((got != 0) != (np.asarray(want) != 0)))
                else:
                    bad = int(np.count_nonzero(got.astype(np.float64) != np.asarray(want, dtype=np.float64)))
                t = totals.setdefault(name, [0, 0, 0, 0])
                t[0] += 1
                t[1] += img.size
                t[2] += bad
                t[3] += bad > 0
            print(f"{row['id']}: done", file=sys.stderr)

        lines += [
            f"Exactness against scikit-image {skimage.__version__} (scipy for hole filling), on the "
            f"{len(rows)} images of `shared/data/segmentation` "
            "(`dev/bench/geodesic_skimage.py`):",
            "",
            "| case | images | pixels | differing pixels | images with a difference |",
            "|---|---:|---:|---:|---:|",
        ]
        for name, (n, px, bad, imgs) in totals.items():
            lines.append(f"| {name} | {n} | {px} | {bad} | {imgs} |")
        lines.append("")

        # Part 2: time.
        n = 2048
        mask = hills(n)
        marker = np.clip(mask.astype(np.int16) - 40, 0, 255).astype(np.uint8)
        np.save(work / "mask.npy", mask)
        np.save(work / "marker.npy", marker)
        timing = {}
        for threads in (1,):
            r = subprocess.run([args.mmpipe, "--threads", str(threads), "-q", "apply", "reconstruct",
                                "--in", f"marker={work / 'marker.npy'}", "--in", f"mask={work / 'mask.npy'}",
                                "--repeat", "7", "--warmup", "1"], capture_output=True, text=True)
            found = re.search(r"timing: reconstruct median ([0-9.]+) ms", r.stderr + r.stdout)
            if r.returncode != 0 or not found:
                raise RuntimeError(r.stderr)
            timing["mmpipe"] = float(found.group(1))
        sk = morphology.reconstruction(marker, mask)
        got = apply(args.mmpipe, work, "reconstruct", {"marker": marker, "mask": mask}, {})
        same = bool(np.array_equal(got.astype(np.float64), sk))
        timing["skimage"] = median_time(lambda: morphology.reconstruction(marker, mask))
        dip_version = ""
        try:
            import diplib as dip

            dip_version = dip.__version__
            dm, dmark = dip.Image(mask), dip.Image(marker)
            timing["DIPlib"] = median_time(lambda: dip.MorphologicalReconstruction(dmark, dm, 2))
            dres = np.asarray(dip.MorphologicalReconstruction(dmark, dm, 2))
            dip_same = bool(np.array_equal(dres, got))
        except Exception as e:  # noqa: BLE001
            print(f"DIPlib not used: {e}", file=sys.stderr)
            dip_same = None
        lines += [
            f"Time, one {n}×{n} u8 image of smooth hills with noise, reconstruction by dilation of the "
            "image minus 40 under it, 8-connected, 1 thread (mmpipe: `mmpipe --threads 1 apply reconstruct "
            "--repeat 7 --warmup 1`, the operator's median; skimage and DIPlib: median of 3 calls):",
            "",
            "| side | ms | mmpipe / side | same pixels as mmpipe |",
            "|---|---:|---:|---|",
            f"| mmpipe | {timing['mmpipe']:.1f} | 1.00 | — |",
            f"| scikit-image {skimage.__version__} | {timing['skimage']:.1f} | "
            f"{timing['mmpipe'] / timing['skimage']:.2f} | {'yes' if same else '**no**'} |",
        ]
        if "DIPlib" in timing:
            lines.append(f"| DIPlib {dip_version} (connectivity 2) | {timing['DIPlib']:.1f} | "
                         f"{timing['mmpipe'] / timing['DIPlib']:.2f} | {'yes' if dip_same else '**no**'} |")
        lines.append("")
    out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
