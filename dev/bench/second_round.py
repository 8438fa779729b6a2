#!/usr/bin/env python3
"""The per-node figures of the second performance round, in one run.

Times, on one random 4096² 8-bit image and one 4096² mask of 300 squares
(both generated here, seeded), at 1 thread and at all threads:

- a NumPy copy of the image into an existing array (the memory limit);
- `erode` u8 3×3 of the image, `boundary` and `erode` 3×3 of the mask
  (target 2: `boundary` no slower than `erode` on the same image);
- `gaussian` u8 σ = 1, 2, 5 against `cv2.GaussianBlur` with the same
  kernel and border (target 3: at most 0.6× OpenCV).

Each mmpipe figure is the operator's median from `mmpipe --threads T apply
OP --repeat R --warmup 2`; each Python one the median of R calls. The whole
list is measured in ROUNDS rounds, mmpipe and its peer side by side, and
each cell is the median over the rounds (ratios are medians of per-round
ratios). Prints a Markdown table.

    target/bench-venv/bin/python dev/bench/second_round.py [--rounds N] [--repeat R]

Needs numpy and opencv-python-headless, and a release build
(`cargo build --release`).
"""

import argparse
import os
import re
import statistics
import subprocess
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
MMPIPE = ROOT / "target" / "release" / "mmpipe"
SIZE = 4096


def mmpipe_ms(threads, op, inputs, params, repeat):
    cmd = [str(MMPIPE), "--threads", str(threads), "apply", op]
    for port, path in inputs.items():
        cmd += ["--in", f"{port}={path}"]
    for k, v in params.items():
        cmd += ["--param", f"{k}={v}"]
    cmd += ["--repeat", str(repeat), "--warmup", "2"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    m = re.search(r"median ([0-9.]+) ms", out.stdout + out.stderr)
    if not m:
        raise SystemExit(f"no timing in the output of {' '.join(cmd)}:\n{out.stdout}{out.stderr}")
    return float(m.group(1))


def python_ms(f, repeat):
    f()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args()

    rng = np.random.default_rng(1)
    image = rng.integers(0, 256, (SIZE, SIZE), dtype=np.uint8)
    mask = np.zeros((SIZE, SIZE), np.uint8)
    for _ in range(300):
        x, y = rng.integers(0, SIZE - 200, 2)
        s = rng.integers(20, 190)
        mask[y : y + s, x : x + s] = 255
    work = Path(tempfile.mkdtemp(prefix="mmpipe-second-round-"))
    np.save(work / "image.npy", image)
    np.save(work / "mask.npy", mask)
    img_in = {"image": work / "image.npy"}
    mask_in = {"image": work / "mask.npy"}
    copy_dst = np.empty_like(image)

    cores = os.cpu_count() or 1
    threads = [1] if cores == 1 else [1, cores]
    rows = {}  # (label, threads) -> list of (mmpipe ms, peer ms or None)

    def record(label, t, mine, peer=None):
        rows.setdefault((label, t), []).append((mine, peer))

    for _ in range(args.rounds):
        for t in threads:
            cv2.setNumThreads(t)
            # The copy: by t threads, each copying a band of rows.
            if t == 1:
                copy = python_ms(lambda: np.copyto(copy_dst, image), args.repeat)
            else:
                bands = np.array_split(np.arange(SIZE), t)
                with ThreadPoolExecutor(t) as pool:

                    def par_copy():
                        list(pool.map(lambda b: np.copyto(copy_dst[b[0] : b[-1] + 1], image[b[0] : b[-1] + 1]), bands))

                    copy = python_ms(par_copy, args.repeat)
            record("NumPy copy of the 8-bit image", t, copy)
            erode = mmpipe_ms(t, "erode", img_in, {"se": "square:3"}, args.repeat)
            record("`erode` u8 3×3 (image)", t, erode, copy)
            boundary = mmpipe_ms(t, "boundary", {"mask": work / "mask.npy"}, {}, args.repeat)
            erode_mask = mmpipe_ms(t, "erode", mask_in, {"se": "square:3"}, args.repeat)
            record("`boundary` (mask)", t, boundary, erode_mask)
            for sigma in (1, 2, 5):
                r = int(3 * sigma + 0.5)
                k = 2 * r + 1
                mine = mmpipe_ms(t, "gaussian", img_in, {"sigma": f"{sigma}.0"}, args.repeat)
                peer = python_ms(
                    lambda: cv2.GaussianBlur(image, (k, k), sigma, borderType=cv2.BORDER_REFLECT_101), args.repeat
                )
                record(f"`gaussian` u8 σ = {sigma} ({k}×{k})", t, mine, peer)

    peer_of = {
        "NumPy copy of the 8-bit image": ("", ""),
        "`erode` u8 3×3 (image)": ("the copy", "≤ 1.2× the copy"),
        "`boundary` (mask)": ("`erode` 3×3 of the mask", "≤ 1× `erode`"),
    }
    print(f"Command: `target/bench-venv/bin/python dev/bench/second_round.py --rounds {args.rounds} --repeat {args.repeat}`")
    print(f"Date: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; load average before: {os.getloadavg()[0]:.2f}; OpenCV {cv2.__version__}")
    print()
    print("| kernel (4096²) | threads | mmpipe ms | compared with | its ms | ratio | target | met? |")
    print("|---|---:|---:|---|---:|---:|---|---|")
    for (label, t), samples in rows.items():
        mine = statistics.median(s[0] for s in samples)
        tlabel = f"{t}" if t == 1 else f"{t} (all)"
        if samples[0][1] is None:
            print(f"| {label} | {tlabel} | {mine:.2f} | | | | | |")
            continue
        peer = statistics.median(s[1] for s in samples)
        ratio = statistics.median(s[0] / s[1] for s in samples)
        what, target = peer_of.get(label, ("`cv2.GaussianBlur`", "≤ 0.6× OpenCV"))
        limit = float(re.search(r"([0-9.]+)×", target).group(1))
        met = "yes" if ratio <= limit else "no"
        print(f"| {label} | {tlabel} | {mine:.2f} | {what} | {peer:.2f} | {ratio:.2f}× | {target} | {met} |")


if __name__ == "__main__":
    main()
