#!/usr/bin/env python3
"""mmpipe from Python against cv2, scikit-image and dask-image, in one run.

Writes docs/benchmarks-python.md (or the path given) with:

1. the per-call overhead from Python on a 64x64 image: the call's wall time
   minus the operator's own time inside the host (what `--profile` reports
   for its node, read back with `mmpipe.last_operator_seconds()`);
2. erode 3x3 on a 4096x4096 uint8 array: the call from Python against the
   operator's own time, and cv2 and skimage on the same array;
3. dask on a LocalCluster of 2 worker processes: mmpipe.dask against
   dask-image's ndfilters on the same chunked array, results compared;
4. a cold one-shot call: a fresh interpreter that imports mmpipe and calls
   one operator, as a script does.

Needs the package built in release (`pip install ./python`, or
`maturin develop --release` in python/) and, for the peers,
`pip install opencv-python-headless scikit-image dask-image distributed`.
Run from the repository root: `python3 dev/bench/python_bench.py`.
"""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def median_time(fn, repeats, warmup=3):
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def call_and_own(fn, repeats, warmup=3):
    """Median wall of `fn()` from Python and median operator-own time."""
    import mmpipe

    for _ in range(warmup):
        fn()
    wall, own = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        wall.append(time.perf_counter() - t)
        own.append(mmpipe.last_operator_seconds())
    return statistics.median(wall), statistics.median(own)


def ms(s):
    return f"{s * 1e3:.3f}"


def overhead_rows(threads):
    import mmpipe

    img = np.random.default_rng(1).integers(0, 256, (64, 64), dtype=np.uint8)
    rows = []
    for name, fn in [
        ("invert", lambda: mmpipe.ops.invert(img, threads=threads)),
        ("erode se=square:3", lambda: mmpipe.ops.erode(img, se="square:3", threads=threads)),
        ("gaussian sigma=1", lambda: mmpipe.ops.gaussian(img, sigma=1.0, threads=threads)),
    ]:
        wall, own = call_and_own(fn, 3000)
        rows.append(f"| {name} | {threads} | {ms(wall)} | {ms(own)} | {ms(wall - own)} |")
    return rows


def erode_rows(threads, big):
    import mmpipe

    rows = []
    wall, own = call_and_own(lambda: mmpipe.ops.erode(big, se="square:3", threads=threads), 30)
    peers = []
    try:
        import cv2

        cv2.setNumThreads(threads)
        kernel = np.ones((3, 3), np.uint8)
        ref = cv2.erode(big, kernel)
        assert np.array_equal(ref, mmpipe.ops.erode(big, se="square:3")), "cv2 and mmpipe differ"
        peers.append(("cv2.erode", median_time(lambda: cv2.erode(big, kernel), 30)))
    except ImportError:
        peers.append(("cv2.erode", None))
    try:
        from skimage.morphology import erosion, footprint_rectangle

        fp = footprint_rectangle((3, 3))
        if threads == 1:
            peers.append(("skimage.morphology.erosion", median_time(lambda: erosion(big, fp), 10)))
    except ImportError:
        peers.append(("skimage.morphology.erosion", None))
    rows.append(f"| mmpipe.ops.erode, the operator's own time | {threads} | {ms(own)} | 1.00 |")
    rows.append(f"| mmpipe.ops.erode, called from Python | {threads} | {ms(wall)} | {wall / own:.2f} |")
    for name, t in peers:
        if t is None:
            rows.append(f"| {name} | {threads} | not installed | |")
        else:
            rows.append(f"| {name} | {threads} | {ms(t)} | {t / own:.2f} |")
    return rows


def dask_rows(big):
    import dask.array as da
    import distributed
    import mmpipe.dask as mdask

    try:
        from dask_image import ndfilters
    except ImportError:
        ndfilters = None
    rows = []
    big_f = big.astype(np.float32)
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            for label, array, mine, theirs in [
                (
                    "erode 3x3, uint8",
                    big,
                    lambda a: mdask.apply("erode", a, se="square:3"),
                    (lambda a: ndfilters.minimum_filter(a, size=3)) if ndfilters else None,
                ),
                (
                    "gaussian sigma=2, float32",
                    big_f,
                    lambda a: mdask.apply("gaussian", a, sigma=2.0, border="reflect"),
                    # mmpipe's Gaussian truncates at 3 sigma (SciPy's default is 4).
                    (lambda a: ndfilters.gaussian_filter(a, sigma=2.0, mode="reflect", truncate=3.0))
                    if ndfilters
                    else None,
                ),
            ]:
                a = client.persist(da.from_array(array, chunks=(1024, 1024)))
                distributed.wait(a)
                t_mine = median_time(lambda: mine(a).compute(), 5, warmup=1)
                got = mine(a).compute()
                if theirs is None:
                    rows.append(f"| {label} | {ms(t_mine)} | dask-image not installed | | |")
                    continue
                t_theirs = median_time(lambda: theirs(a).compute(), 5, warmup=1)
                ref = theirs(a).compute()
                if np.array_equal(got, ref):
                    same = "identical"
                else:
                    same = f"max abs diff {float(np.max(np.abs(got.astype(np.float64) - ref))):.3g}"
                rows.append(f"| {label} | {ms(t_mine)} | {ms(t_theirs)} | {t_theirs / t_mine:.2f} | {same} |")
                del a
    return rows


def cold_call():
    code = (
        "import numpy as np, mmpipe;"
        "img = np.zeros((64, 64), np.uint8);"
        "mmpipe.ops.erode(img, se='square:3')"
    )
    times = []
    for _ in range(5):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True)
        times.append(time.perf_counter() - t)
    bare = []
    for _ in range(5):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import numpy"], check=True)
        bare.append(time.perf_counter() - t)
    return statistics.median(times), statistics.median(bare)


def versions():
    out = [f"Python {platform.python_version()}", f"numpy {np.__version__}"]
    from importlib import metadata

    for name in ["mmpipe", "opencv-python-headless", "scikit-image", "scipy", "dask", "distributed", "dask-image"]:
        try:
            out.append(f"{name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            pass
    return ", ".join(out)


def main():
    import mmpipe

    target = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "docs" / "benchmarks-python.md"
    big = np.random.default_rng(2).integers(0, 256, (4096, 4096), dtype=np.uint8)
    lines = [
        "# mmpipe from Python: overhead and peers",
        "",
        "Generated by `python3 dev/bench/python_bench.py` (the package built in release:",
        "`pip install ./python`); every figure of a table comes from one run on one machine.",
        f"Machine: {os.cpu_count()} cores, {platform.machine()}; {versions()}.",
        "Times are medians of repeated warm calls, in milliseconds.",
        "",
        "## Per-call overhead (64x64 uint8)",
        "",
        "The call's wall time from Python minus the operator's own time inside the host",
        "(its call through the plugin ABI, as `mmpipe run --profile` reports it). The",
        "overhead is binding the arguments, finding the cached, validated two-node graph",
        "of the call, showing the input array to the host in place (no copy: its rows",
        "are contiguous), running the graph on the host's pool, and wrapping the result's",
        "buffer as a numpy array (no copy either). Target: at most 0.1 ms.",
        "",
        "| operator | threads | call from Python (ms) | operator's own (ms) | overhead (ms) |",
        "|---|---|---|---|---|",
    ]
    for threads in (1, 2):
        lines += overhead_rows(threads)
    lines += [
        "",
        "## erode 3x3 on a 4096x4096 uint8 array",
        "",
        "Ratio: time / the operator's own time in the host, same threads (target for the",
        "call from Python: at most 1.15). cv2's result is checked equal to mmpipe's;",
        "scikit-image (SciPy's grey erosion underneath) runs on one thread only.",
        "",
        "| what | threads | ms | ratio |",
        "|---|---|---|---|",
    ]
    for threads in (1, 2):
        lines += erode_rows(threads, big)
    try:
        rows = dask_rows(big)
        lines += [
            "",
            "## dask on a LocalCluster (2 worker processes, 1 thread each)",
            "",
            "The 4096x4096 array in chunks of 1024x1024, persisted on the workers first;",
            "the time is `compute()` of the operator on it (results gathered back).",
            "Ratio: dask-image time / mmpipe.dask time (above 1: mmpipe is faster). Both",
            "use the same chunks and the same halo rule (boundary 'none', the operator's own",
            "border rule at the true edges); dask-image's Gaussian with truncate=3.0 as mmpipe's.",
            "",
            "| operation | mmpipe.dask (ms) | dask-image (ms) | ratio | results |",
            "|---|---|---|---|---|",
        ] + rows + [
            "",
            "At this size both are bound by dask, not by the operators: scheduling 16",
            "overlapped chunks on 2 processes, moving their halos and gathering the result",
            "back to the client take nearly all the time (the whole-image erosion above takes",
            "about 2 ms in one process). The ratio is what the per-chunk work adds on top of",
            "the same dask overhead. dask is for arrays larger than one machine's memory or",
            "stored in chunks (zarr, HDF5), not for speed on one 16 MB image.",
        ]
    except ImportError as e:
        lines += ["", f"dask part not run: {e}"]
    cold, bare = cold_call()
    lines += [
        "",
        "## A cold one-shot call",
        "",
        "A fresh interpreter that imports mmpipe and erodes one 64x64 image, as a script",
        "does, against one that only imports numpy:",
        "",
        "| what | ms |",
        "|---|---|",
        f"| `python -c 'import numpy'` | {ms(bare)} |",
        f"| `python -c 'import numpy, mmpipe; mmpipe.ops.erode(...)'` | {ms(cold)} |",
        "",
    ]
    target.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
