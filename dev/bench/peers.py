#!/usr/bin/env python3
"""Times mmpipe and its peers side by side on the same images and writes
docs/benchmarks.md.

Run through run-peers.sh, which builds mmpipe and the imageproc peer and
prepares the Python environment. Every operation is timed on the same
deterministic 4096 x 4096 images (written once to target/bench-data as
.npy files), at one thread and at all threads, as the median of R runs after
one warm-up run. The whole list is timed in N rounds (--rounds): the first
times every peer, the later ones only mmpipe and the target's peer (see
`round_peer`), so that each target ratio is the median of N ratios of times taken within
seconds of each other (a shared machine's slow spells then hit both sides
alike, instead of one side of a ratio taken minutes apart):

- mmpipe: `mmpipe --threads T apply OP --warmup 1 --repeat R`, which reports the
  operator's own wall time inside the host (input loading excluded, output
  allocation included).
- OpenCV (cv2.setNumThreads), DIPlib (dip.SetNumberOfThreads), scipy.ndimage
  and scikit-image (single-threaded: their one time is reported in both
  rows), in this process.
- imageproc (the Rust peer), through dev/bench/imageproc-peer, which
  reads the same .npy files; single-threaded like scipy.

Peers compute what a user of that library would write for the same
operation; differences in conventions are noted under the table. A peer
that is not installed, or that has no such operation, gets a dash; an mmpipe
operator that is not built yet (`mmpipe inspect OP` fails) makes its rows
"not available" instead of stopping the run.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

SIZE = 4096
PEERS = ["OpenCV", "scipy", "scikit-image", "DIPlib", "imageproc"]
# Peers whose functions are single-threaded: timed once, reported in both rows.
SINGLE_THREADED = {"scipy", "scikit-image", "imageproc"}
# A peer run that takes longer than this is repeated fewer times.
BUDGET_S = 8.0


def log(msg: str) -> None:
    print(f"[peers] {msg}", file=sys.stderr, flush=True)


# ----------------------------------------------------------------------------
# Test images


def box_blur(a: np.ndarray, r: int) -> np.ndarray:
    """Separable box mean of radius r (edge-replicated), numpy only."""
    out = a.astype(np.float64)
    for axis in (0, 1):
        pad = [(0, 0), (0, 0)]
        pad[axis] = (r + 1, r)
        p = np.pad(out, pad, mode="edge")
        c = np.cumsum(p, axis=axis)
        hi = np.take(c, np.arange(2 * r + 1, c.shape[axis]), axis=axis)
        lo = np.take(c, np.arange(0, c.shape[axis] - 2 * r - 1), axis=axis)
        out = (hi - lo) / (2 * r + 1)
    return out


def smooth_noise(rng: np.random.Generator, r: int) -> np.ndarray:
    """White noise blurred three times by a box (close to a Gaussian), scaled
    to unit standard deviation."""
    a = rng.standard_normal((SIZE, SIZE))
    for _ in range(3):
        a = box_blur(a, r)
    return (a - a.mean()) / a.std()


def make_images(data: Path) -> dict[str, Path]:
    """Writes the test images (once) and returns their paths by name."""
    data.mkdir(parents=True, exist_ok=True)
    paths = {
        "u8": data / "natural-u8.npy",
        "f32": data / "natural-f32.npy",
        "mask": data / "mask-u8.npy",
        "mask_inv": data / "mask-inverted-u8.npy",
    }
    stamp = data / "version"
    version = "3"
    if all(p.exists() for p in paths.values()) and stamp.exists() and stamp.read_text() == version:
        return paths
    log("generating the test images")
    rng = np.random.default_rng(20261214)
    # "Natural-like": shading, texture at several scales, a few bright and
    # dark shapes with sharp edges, and fine sensor noise.
    yy, xx = np.mgrid[0:SIZE, 0:SIZE] / SIZE
    img = 100 + 40 * xx + 20 * np.sin(6 * yy)
    img += 25 * smooth_noise(rng, 48) + 12 * smooth_noise(rng, 12) + 6 * smooth_noise(rng, 3)
    for _ in range(40):
        cx, cy, rad = rng.uniform(0, 1), rng.uniform(0, 1), rng.uniform(0.01, 0.08)
        if rng.uniform() < 0.5:
            img[(xx - cx) ** 2 + (yy - cy) ** 2 < rad**2] += rng.choice([-60, 60])
        else:
            w, h = rng.uniform(0.02, 0.15, 2)
            img[(abs(xx - cx) < w / 2) & (abs(yy - cy) < h / 2)] += rng.choice([-50, 50])
    img += rng.normal(0, 4, img.shape)
    u8 = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    np.save(paths["u8"], u8)
    np.save(paths["f32"], u8.astype(np.float32))
    # Binary: blobs covering about 10% of the image (true = 255).
    field_ = smooth_noise(rng, 6)
    mask = field_ > np.quantile(field_, 0.9)
    np.save(paths["mask"], np.where(mask, 255, 0).astype(np.uint8))
    np.save(paths["mask_inv"], np.where(mask, 0, 255).astype(np.uint8))
    stamp.write_text(version)
    return paths


# ----------------------------------------------------------------------------
# Timing


def copy_with_threads(img: np.ndarray, threads: int, fresh: bool) -> Callable[[], object]:
    """A memory copy of `img` by `threads` threads, each copying a band of
    rows (numpy releases the GIL while it copies). `fresh`: into a new
    array each time, so the first touch of its pages is paid, as by a numpy
    user; else into one array allocated once, the bandwidth alone: what a
    kernel that reads the image once and writes one of the same size into a
    buffer that is already mapped (the host's pool gives such buffers)
    cannot beat."""
    if threads <= 1 and fresh:
        return lambda: img.copy()
    kept = None if fresh else np.empty_like(img)
    if threads <= 1:
        return lambda: np.copyto(kept, img)

    from concurrent.futures import ThreadPoolExecutor

    pool = ThreadPoolExecutor(threads)
    bands = np.array_split(np.arange(img.shape[0]), threads)

    def run() -> np.ndarray:
        out = np.empty_like(img) if fresh else kept
        list(pool.map(lambda b: np.copyto(out[b[0] : b[-1] + 1], img[b[0] : b[-1] + 1]), bands))
        return out

    return run


def time_call(fn: Callable[[], object], repeat: int) -> tuple[float, int]:
    """Median wall time (ms) of `repeat` runs after one warm-up run; fewer
    runs when one takes long. Returns (median, runs)."""
    t = time.perf_counter()
    fn()
    first = time.perf_counter() - t
    runs = max(1, min(repeat, int(BUDGET_S / max(first, 1e-9))))
    walls = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        walls.append((time.perf_counter() - t) * 1e3)
    return statistics.median(walls), runs


TIMING = re.compile(r"timing: \S+ median ([0-9.]+) ms, min ([0-9.]+) ms over (\d+) runs on (\d+) threads")


class Mmpipe:
    def __init__(self, binary: Path, repeat: int):
        self.binary = binary
        self.repeat = repeat
        self._available: dict[str, bool] = {}

    def available(self, op: str) -> bool:
        if op not in self._available:
            r = subprocess.run([str(self.binary), "inspect", op], capture_output=True, text=True)
            self._available[op] = r.returncode == 0
            if r.returncode != 0:
                log(f"mmpipe has no operator `{op}` yet: its rows are marked not available")
        return self._available[op]

    def time(self, op: str, image: Path, params: dict[str, str], threads: int) -> Optional[float]:
        cmd = [str(self.binary), "--threads", str(threads), "apply", op, "--in", f"image={image}"]
        for k, v in params.items():
            cmd += ["--param", f"{k}={v}"]
        cmd += ["--warmup", "1", "--repeat", str(self.repeat)]
        r = subprocess.run(cmd, capture_output=True, text=True)
        m = TIMING.search(r.stderr)
        if r.returncode != 0 or not m:
            log(f"mmpipe {op} failed: {r.stderr.strip()[-500:]}")
            return None
        return float(m.group(1))


# ----------------------------------------------------------------------------
# Operations


@dataclass
class Target:
    """`ratio` = mmpipe / reference must be at most `limit`. The reference is
    one peer, the fastest of several, or (kind "self") another mmpipe row."""

    kind: str  # "peer", "fastest" or "self"
    limit: float
    peers: list[str] = field(default_factory=list)
    base: str = ""  # kind "self": the id of the denominator row

    def describe(self) -> str:
        if self.kind == "peer":
            return f"≤ {self.limit:g}× {self.peers[0]}"
        if self.kind == "fastest":
            return f"≤ {self.limit:g}× fastest peer"
        return f"≤ {self.limit:g}"


@dataclass
class Op:
    id: str
    label: str
    image: str  # key of make_images
    mmpipe: list[tuple[str, dict[str, str]]]  # one or more operators, times added
    peers: dict[str, Callable[[dict], Optional[Callable[[], object]]]] = field(default_factory=dict)
    imageproc: Optional[dict] = None  # job for the imageproc peer
    target: Optional[Target] = None
    report: bool = True  # False: timed only as the base of a "self" row


def ops() -> list[Op]:
    out: list[Op] = []

    def cv(fn):
        return lambda env: (lambda: fn(env["cv2"], env)) if env.get("cv2") else None

    def sp(fn):
        return lambda env: (lambda: fn(env["ndi"], env)) if env.get("ndi") else None

    def sk(fn):
        return lambda env: (lambda: fn(env["skimage"], env)) if env.get("skimage") else None

    def di(fn):
        return lambda env: (lambda: fn(env["dip"], env)) if env.get("dip") else None

    noun = {"erode": "erosion", "dilate": "dilation"}
    for kind in ("erode", "dilate"):
        for n in (3, 15, 31):
            target = Target("peer", 1.0 if n == 3 else 0.5, ["OpenCV"])
            out.append(
                Op(
                    id=f"{kind}_u8_{n}",
                    label=f"{kind} u8 {n}×{n}",
                    image="u8",
                    mmpipe=[(kind, {"se": f"square:{n}"})],
                    peers={
                        "OpenCV": cv(
                            lambda c, e, kind=kind, n=n: getattr(c, kind)(e["img"], np.ones((n, n), np.uint8))
                        ),
                        "scipy": sp(lambda m, e, kind=kind, n=n: getattr(m, f"grey_{noun[kind]}")(e["img"], size=(n, n))),
                        "scikit-image": sk(
                            lambda s, e, kind=kind, n=n: getattr(s.morphology, noun[kind])(
                                e["img"], footprint=np.ones((n, n), bool)
                            )
                        ),
                        "DIPlib": di(
                            lambda d, e, kind=kind, n=n: getattr(d, noun[kind].capitalize())(
                                e["img"], d.SE([n, n], "rectangular")
                            )
                        ),
                    },
                    imageproc={"op": kind, "size": n},
                    target=target,
                )
            )
    out.append(
        Op(
            id="erode_u8_31_over_3",
            label="erode u8 31×31 / 3×3 (mmpipe's own ratio)",
            image="u8",
            mmpipe=[],
            target=Target("self", 2.0, base="erode_u8_3"),
        )
    )
    for kind in ("erode", "dilate"):
        for n in (3, 15):
            out.append(
                Op(
                    id=f"{kind}_f32_{n}",
                    label=f"{kind} f32 {n}×{n}",
                    image="f32",
                    mmpipe=[(kind, {"se": f"square:{n}"})],
                    peers={
                        "OpenCV": cv(
                            lambda c, e, kind=kind, n=n: getattr(c, kind)(e["img"], np.ones((n, n), np.uint8))
                        ),
                        "scipy": sp(lambda m, e, kind=kind, n=n: getattr(m, f"grey_{noun[kind]}")(e["img"], size=(n, n))),
                        "scikit-image": sk(
                            lambda s, e, kind=kind, n=n: getattr(s.morphology, noun[kind])(
                                e["img"], footprint=np.ones((n, n), bool)
                            )
                        ),
                        "DIPlib": di(
                            lambda d, e, kind=kind, n=n: getattr(d, noun[kind].capitalize())(
                                e["img"], d.SE([n, n], "rectangular")
                            )
                        ),
                    },
                    target=Target("peer", 1.0, ["OpenCV"]),
                )
            )
    for fmt in ("u8", "f32"):
        for sigma in (1.0, 2.0, 5.0):
            r = int(3.0 * sigma + 0.5)
            k = 2 * r + 1
            out.append(
                Op(
                    id=f"gaussian_{fmt}_{sigma:g}",
                    label=f"gaussian {fmt} σ={sigma:g} ({k}×{k})",
                    image=fmt,
                    mmpipe=[("gaussian", {"sigma": f"{sigma:.1f}", "truncate": "3.0", "border": "reflect101"})],
                    peers={
                        "OpenCV": cv(
                            lambda c, e, k=k, s=sigma: c.GaussianBlur(
                                e["img"], (k, k), s, sigmaY=s, borderType=c.BORDER_REFLECT_101
                            )
                        ),
                        "scipy": sp(lambda m, e, s=sigma: m.gaussian_filter(e["img"], s, mode="mirror", truncate=3.0)),
                        "scikit-image": sk(
                            lambda s_, e, s=sigma: s_.filters.gaussian(
                                e["img"], sigma=s, mode="mirror", truncate=3.0, preserve_range=True
                            )
                        ),
                        "DIPlib": di(lambda d, e, s=sigma: d.Gauss(e["img"], [s], [0], "best", [], 3.0)),
                    },
                    imageproc={"op": "gaussian", "sigma": sigma, "truncate": 3.0},
                    target=Target("peer", 1.0, ["OpenCV"]),
                )
            )

    def cv_grad_lap(c, e):
        k = np.ones((3, 3), np.uint8)
        x = e["img"]
        c.morphologyEx(x, c.MORPH_GRADIENT, k)
        lap = c.addWeighted(c.dilate(x, k), 0.5, c.erode(x, k), 0.5, 0.0)
        return c.subtract(lap, x)

    out.append(
        Op(
            id="gradient_laplacian_f32",
            label="gradient + laplacian f32 3×3",
            image="f32",
            mmpipe=[("gradient", {"se": "square:3"}), ("laplacian", {"se": "square:3"})],
            peers={
                "OpenCV": cv(cv_grad_lap),
                "scipy": sp(
                    lambda m, e: (
                        m.morphological_gradient(e["img"], size=(3, 3)),
                        m.morphological_laplace(e["img"], size=(3, 3)),
                    )
                ),
                "DIPlib": di(
                    lambda d, e: (
                        d.MorphologicalGradientMagnitude(e["img"], d.SE([3, 3], "rectangular")),
                        d.MorphologicalLaplace(e["img"], d.SE([3, 3], "rectangular")),
                    )
                ),
            },
            target=Target("peer", 0.5, ["OpenCV"]),
        )
    )
    out.append(
        Op(
            id="edt",
            label="Euclidean distance transform (exact)",
            image="mask",
            mmpipe=[("distance_transform", {"metric": "euclidean"})],
            peers={
                "OpenCV": cv(lambda c, e: c.distanceTransform(e["inv"], c.DIST_L2, c.DIST_MASK_PRECISE)),
                "scipy": sp(lambda m, e: m.distance_transform_edt(e["not_mask"])),
                "DIPlib": di(lambda d, e: d.EuclideanDistanceTransform(e["dip_not_mask"])),
            },
            imageproc={"op": "euclidean"},
            target=Target("fastest", 0.5, ["OpenCV", "DIPlib", "scipy", "imageproc"]),
        )
    )
    out.append(
        Op(
            id="chessboard",
            label="chessboard distance transform",
            image="mask",
            mmpipe=[("distance_transform", {"metric": "chessboard"})],
            peers={
                "OpenCV": cv(lambda c, e: c.distanceTransform(e["inv"], c.DIST_C, 3)),
                "scipy": sp(lambda m, e: m.distance_transform_cdt(e["not_mask"], metric="chessboard")),
            },
            imageproc={"op": "chessboard"},
            target=Target("fastest", 0.5, ["OpenCV", "DIPlib", "scipy", "imageproc"]),
        )
    )

    def cv_var(c, e, n):
        m = c.boxFilter(e["img"], c.CV_32F, (n, n))
        m2 = c.sqrBoxFilter(e["img"], c.CV_32F, (n, n))
        return c.subtract(m2, c.multiply(m, m))

    def sp_var(m, e, n):
        x = e["img"].astype(np.float64)
        mean = m.uniform_filter(x, n)
        return m.uniform_filter(x * x, n) - mean * mean

    for n in (3, 15):
        out.append(
            Op(
                id=f"variance_u8_{n}",
                label=f"variance u8 {n}×{n}",
                image="u8",
                mmpipe=[("variance", {"size": str(n)})],
                peers={
                    "OpenCV": cv(lambda c, e, n=n: cv_var(c, e, n)),
                    "scipy": sp(lambda m, e, n=n: sp_var(m, e, n)),
                    "DIPlib": di(lambda d, e, n=n: d.VarianceFilter(e["img"], d.Kernel([n, n], "rectangular"))),
                },
            )
        )
    return out


# ----------------------------------------------------------------------------
# Peers


def import_peers(failed: set[str]) -> dict:
    env: dict = {}
    try:
        import cv2

        env["cv2"] = cv2
    except Exception as e:  # noqa: BLE001 - any import failure means "not installed"
        log(f"OpenCV unavailable: {e}")
    try:
        import scipy.ndimage as ndi

        env["ndi"] = ndi
    except Exception as e:  # noqa: BLE001
        log(f"scipy unavailable: {e}")
    try:
        import skimage
        import skimage.filters
        import skimage.morphology

        env["skimage"] = skimage
    except Exception as e:  # noqa: BLE001
        log(f"scikit-image unavailable: {e}")
    try:
        import diplib as dip

        env["dip"] = dip
    except Exception as e:  # noqa: BLE001
        log(f"DIPlib unavailable: {e}")
    env["missing"] = {
        name
        for name, key in [("OpenCV", "cv2"), ("scipy", "ndi"), ("scikit-image", "skimage"), ("DIPlib", "dip")]
        if key not in env
    } | failed
    return env


def set_threads(env: dict, threads: int) -> None:
    if "cv2" in env:
        env["cv2"].setNumThreads(threads)
    if "dip" in env:
        env["dip"].SetNumberOfThreads(threads)


def versions(env: dict, imageproc_version: str) -> dict[str, str]:
    v = {"numpy": np.__version__}
    if "cv2" in env:
        v["OpenCV"] = env["cv2"].__version__
    if "ndi" in env:
        import scipy

        v["scipy"] = scipy.__version__
    if "skimage" in env:
        v["scikit-image"] = env["skimage"].__version__
    if "dip" in env:
        v["DIPlib"] = env["dip"].__version__
    if imageproc_version:
        v["imageproc"] = imageproc_version
    return v


def run_imageproc(binary: Optional[Path], jobs: list[dict], data: Path) -> dict[str, float]:
    if not binary or not binary.exists() or not jobs:
        return {}
    path = data / "imageproc-jobs.json"
    path.write_text(json.dumps(jobs))
    log(f"imageproc: {len(jobs)} jobs")
    r = subprocess.run([str(binary), str(path)], capture_output=True, text=True)
    results = {}
    for line in r.stdout.splitlines():
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            continue
        if "median_ms" in obj:
            results[obj["id"]] = obj["median_ms"]
        else:
            log(f"imageproc {obj.get('id')}: {obj.get('error')}")
    if r.returncode != 0:
        log(f"imageproc peer failed: {r.stderr.strip()[-500:]}")
    return results


# ----------------------------------------------------------------------------
# Report


def machine() -> tuple[str, int]:
    model = platform.processor() or "unknown"
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except OSError:
        pass
    return model, os.cpu_count() or 1


def fmt_ms(v: Optional[float]) -> str:
    if v is None:
        return "—"
    return f"{v:.1f}" if v < 1000 else f"{v:.0f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--root", type=Path, required=True, help="repository root")
    ap.add_argument("--repeat", type=int, default=7, help="runs per measurement (median)")
    ap.add_argument("--rounds", type=int, default=5, help="rounds of mmpipe and target-peer timings (median)")
    ap.add_argument("--imageproc", type=Path, help="the imageproc peer binary")
    ap.add_argument("--imageproc-version", default="", help="imageproc crate version, for the report")
    ap.add_argument("--failed", default="", help="comma-separated peers whose packages failed to install")
    ap.add_argument("--only", default="", help="regular expression: time only the matching operation ids")
    ap.add_argument("--out", type=Path, help="Markdown file to write (default ROOT/docs/benchmarks.md)")
    ap.add_argument("--command", default="dev/bench/run-peers.sh", help="command line for the report")
    args = ap.parse_args()

    root = args.root.resolve()
    data = root / "target" / "bench-data"
    images = make_images(data)
    mm = Mmpipe(root / "target" / "release" / "mmpipe", args.repeat)
    failed = {p for p in args.failed.split(",") if p}
    env = import_peers(failed)
    model, cores = machine()
    load_before = os.getloadavg()[0]
    thread_counts = [1] if cores == 1 else [1, cores]
    selected = [o for o in ops() if not args.only or re.search(args.only, o.id)]

    # Inputs for the Python peers, prepared outside the timings.
    arrays = {k: np.load(p) for k, p in images.items()}
    mask = arrays["mask"] != 0
    base_env = dict(env)
    base_env["inv"] = arrays["mask_inv"]
    base_env["not_mask"] = ~mask
    if "dip" in env:
        base_env["dip_not_mask"] = env["dip"].Image(~mask)

    # imageproc first (one process, all jobs).
    jobs = []
    for o in selected:
        if o.imageproc:
            jobs.append({**o.imageproc, "id": o.id, "input": str(images[o.image]), "repeat": args.repeat, "budget_s": BUDGET_S})
    ip = run_imageproc(args.imageproc, jobs, data)

    # samples[(op id, threads)][name] = one time per round (None: failed or
    # not timed in that round); results = their medians.
    samples: dict[tuple[str, int], dict[str, list[Optional[float]]]] = {}
    single: dict[tuple[str, str], Optional[float]] = {}
    missing_ops: set[str] = set()
    rounds = max(1, args.rounds)
    # The memory copy of each image the selected rows read, per thread
    # count, timed in every round beside them.
    copied = sorted({o.image for o in selected if o.mmpipe})
    for threads in thread_counts:
        set_threads(env, threads)
        for r in range(rounds):
            for key in copied:
                for fresh, name in ((False, "copy"), (True, "fresh")):
                    ms, _ = time_call(copy_with_threads(arrays[key], threads, fresh), args.repeat)
                    samples.setdefault((f"copy_{key}", threads), {}).setdefault(name, []).append(ms)
            for o in selected:
                if not o.mmpipe:
                    continue
                row = samples.setdefault((o.id, threads), {})
                total: Optional[float] = None
                if all(mm.available(op) for op, _ in o.mmpipe):
                    total = 0.0
                    for op, params in o.mmpipe:
                        t = mm.time(op, images[o.image], params, threads)
                        if t is None:
                            total = None
                            break
                        total += t
                else:
                    missing_ops.add(o.id)
                row.setdefault("mmpipe", []).append(total)
                e = dict(base_env)
                e["img"] = arrays[o.image]
                for peer in PEERS:
                    if r > 0 and peer != round_peer(o, row):
                        continue
                    if peer == "imageproc":
                        row.setdefault(peer, []).append(ip.get(o.id))
                        continue
                    maker = o.peers.get(peer)
                    fn = maker(e) if maker else None
                    if fn is None:
                        row.setdefault(peer, []).append(None)
                        continue
                    if peer in SINGLE_THREADED and (o.id, peer) in single:
                        row.setdefault(peer, []).append(single[(o.id, peer)])
                        continue
                    try:
                        ms, runs = time_call(fn, args.repeat)
                    except Exception as ex:  # noqa: BLE001 - a peer failing must not stop the run
                        log(f"{peer} {o.id} failed: {ex}")
                        ms = None
                    row.setdefault(peer, []).append(ms)
                    if peer in SINGLE_THREADED:
                        single[(o.id, peer)] = ms
                log(
                    f"{o.id} T={threads} round {r + 1}/{rounds}: "
                    + ", ".join(f"{k} {fmt_ms(v[-1])}" for k, v in row.items() if len(v) == r + 1)
                )

    load = (load_before, os.getloadavg()[0])
    write_report(args, root, selected, samples, thread_counts, env, missing_ops, model, cores, load)
    return 0


def round_peer(o, row: dict[str, list[Optional[float]]]) -> Optional[str]:
    """The peer timed again in every round after the first: the one a
    "peer" target names, or for a "fastest peer" target the peer that was
    fastest in the first round (unless that is imageproc, which runs in one
    process before the rounds)."""
    if not o.target or o.target.kind == "self":
        return None
    if o.target.kind == "peer":
        return o.target.peers[0]
    first = {p: row[p][0] for p in o.target.peers if row.get(p) and row[p][0]}
    if not first:
        return None
    fastest = min(first, key=first.get)
    return None if fastest == "imageproc" else fastest


def median_of(values: list[Optional[float]]) -> Optional[float]:
    """Median of the values that are not None (None if there are none)."""
    known = [v for v in values if v is not None]
    return statistics.median(known) if known else None


def round_ratio(num: list[Optional[float]], den: list[Optional[float]]) -> Optional[float]:
    """Median over rounds of num / den, from the rounds where both exist."""
    ratios = [a / b for a, b in zip(num, den) if a and b]
    return statistics.median(ratios) if ratios else None


def write_report(args, root, selected, samples, thread_counts, env, missing_ops, model, cores, load) -> None:
    out = args.out or root / "docs" / "benchmarks.md"
    # The cells: medians over the rounds.
    results = {key: {name: median_of(v) for name, v in row.items()} for key, row in samples.items()}
    missing_peers = env["missing"] | ({"imageproc"} if not (args.imageproc and args.imageproc.exists()) else set())
    lines = [
        "# Benchmarks: mmpipe and its peers",
        "",
        "Generated by `dev/bench/run-peers.sh`; run it again to refresh this page.",
        "The planning operators against imageproc, tcod and nano-astar are in "
        "[benchmarks-planning.md](benchmarks-planning.md) (`dev/bench/planning-peers.sh`), "
        "the whole MGT flow against OpenCV + NumPy in [benchmarks-mgt.md](benchmarks-mgt.md) "
        "(`dev/bench/mgt-flow.sh`).",
        "",
        f"- Command: `{args.command}`",
        f"- Date: {datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}",
        f"- Machine: {model}, {cores} cores ({platform.system()} {platform.release()}), Python {platform.python_version()}",
        "- Versions: " + ", ".join(f"{k} {v}" for k, v in versions(env, args.imageproc_version).items()),
        f"- Images: {SIZE} × {SIZE}, generated deterministically (`target/bench-data`): a natural-like 8-bit "
        "image (shading, smoothed noise at three scales, bright and dark shapes, sensor noise), the same as "
        "f32, and a binary image with about 10% true pixels (blobs) for the distance transforms.",
        f"- Each measurement is the median of {args.repeat} runs after one warm-up run, in milliseconds "
        f"(peer runs longer than {BUDGET_S:g} s are repeated fewer times). mmpipe times are the operator's "
        "own wall time inside the host (`mmpipe apply --repeat`), input loading excluded and the allocation "
        "of the output included, as it is for the peers.",
        f"- The whole list was measured in {max(1, args.rounds)} rounds: the first timed every peer, the "
        "later ones only mmpipe and the target's peer (the one it names, or for a \"fastest peer\" target "
        "the peer fastest in the first round, unless that is imageproc, which runs once before the rounds). "
        "mmpipe cells and those peers' cells are medians over the rounds; other peer cells are from the "
        "first round.",
        "- In parentheses: mmpipe / peer (below 1 means mmpipe is faster); for the target's peer, the median "
        "of the per-round ratios, each of two times taken within seconds of each other. The target column "
        "says which ratio must hold; \"vs target\" is that ratio (mmpipe-to-mmpipe ratios are per round "
        "too).",
        "- Timings on a shared machine are noisy (other builds may run at the same time; load average "
        f"{load[0]:.1f} when this run started and {load[1]:.1f} when it ended, on {cores} cores): compare "
        "rows of one run, not runs of different days.",
        "",
    ]
    if missing_peers:
        lines.append("- Not installed (shown as n/a): " + ", ".join(sorted(missing_peers)) + ".")
    if missing_ops:
        lines.append(
            "- Not available: mmpipe has no such operator yet in this build (`mmpipe inspect` failed): "
            + ", ".join(sorted(missing_ops))
            + "."
        )
    copies = {
        (key[0][len("copy_") :], key[1]): median_of(row["copy"])
        for key, row in samples.items()
        if key[0].startswith("copy_")
    }
    fresh_copies = {
        (key[0][len("copy_") :], key[1]): median_of(row["fresh"])
        for key, row in samples.items()
        if key[0].startswith("copy_")
    }
    image_names = {
        "u8": "the 8-bit image",
        "f32": "the f32 image",
        "mask": "the binary mask (8-bit)",
        "mask_inv": "the inverted mask (8-bit)",
    }
    lines += [
        "",
        "## The memory limit: a copy of the same image",
        "",
        f"A numpy copy of each {SIZE} × {SIZE} input, by 1 thread or by all threads each copying a band "
        "of rows, timed in every round beside the kernels (median over the rounds). **copy**: into an "
        "array allocated once, whose pages are already mapped: the memory bandwidth alone, what a kernel "
        "that reads the image once and writes one image of the same size cannot beat (mmpipe writes its "
        "outputs into buffers of the host's pool, which are mapped too). **new array**: `img.copy()`, "
        "which also pays the first touch of a fresh allocation's pages, as a numpy user does. The "
        "`× copy` column of the table below is mmpipe's time over the **copy** of its input at the same "
        "thread count (for an 8-bit input with an f32 output, the output is four times the bytes the "
        "copy writes).",
        "",
        "| image | threads | copy ms | new array ms |",
        "|---|---:|---:|---:|",
    ]
    for (key, threads), ms in sorted(copies.items()):
        lines.append(
            f"| {image_names.get(key, key)} | {'1' if threads == 1 else f'{threads} (all)'} | {fmt_ms(ms)} "
            f"| {fmt_ms(fresh_copies.get((key, threads)))} |"
        )
    lines += [
        "",
        "| operation | threads | mmpipe | × copy | " + " | ".join(PEERS) + " | target | vs target | met? |",
        "|---|---:|---:|---:|" + "---:|" * len(PEERS) + "---|---:|---|",
    ]
    for o in selected:
        for threads in thread_counts:
            cells = [o.label, "1" if threads == 1 else f"{threads} (all)"]
            if o.target and o.target.kind == "self":
                base = samples.get((o.target.base, threads), {}).get("mmpipe", [])
                num = samples.get((o.id.replace("_over_3", ""), threads), {}).get("mmpipe", [])
                ratio = round_ratio(num, base)
                cells += [f"{ratio:.2f}" if ratio else "not available", ""] + [""] * len(PEERS)
                cells += [o.target.describe(), f"{ratio:.2f}" if ratio else "—", met(ratio, o.target.limit)]
                lines.append("| " + " | ".join(cells) + " |")
                continue
            row = results.get((o.id, threads))
            if row is None:
                continue
            mine = row.get("mmpipe")
            per_round = samples[(o.id, threads)]
            again = round_peer(o, per_round)
            cells.append(fmt_ms(mine) if mine is not None else ("not available" if o.id in missing_ops else "failed"))
            copy = copies.get((o.image, threads))
            cells.append(f"{mine / copy:.2f}×" if mine and copy else "—")
            for peer in PEERS:
                v = row.get(peer)
                has_op = peer in o.peers or (peer == "imageproc" and o.imageproc)
                if not has_op:
                    cells.append("—")
                elif peer in missing_peers:
                    cells.append("n/a")
                elif v is None:
                    cells.append("failed")
                else:
                    mark = "¹" if peer in SINGLE_THREADED and threads != 1 else ""
                    r = round_ratio(per_round["mmpipe"], per_round[peer]) if peer == again else None
                    if r is None and mine:
                        r = mine / v
                    ratio = f" ({r:.2f}×)" if r else ""
                    cells.append(f"{fmt_ms(v)}{mark}{ratio}")
            if o.target:
                if again:
                    ref, ratio = row.get(again), round_ratio(per_round["mmpipe"], per_round[again])
                else:
                    refs = [row.get(p) for p in o.target.peers if row.get(p)]
                    ref = min(refs) if refs else None
                    ratio = mine / ref if mine and ref else None
                which = ""
                if o.target.kind == "fastest" and ref:
                    which = " (" + (again or next(p for p in o.target.peers if row.get(p) == ref)) + ")"
                cells += [o.target.describe(), (f"{ratio:.2f}×{which}" if ratio else "—"), met(ratio, o.target.limit)]
            else:
                cells += ["—", "—", ""]
            lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "¹ Single-threaded library: its one time is repeated in the all-threads row.",
        "",
        "## What each peer runs",
        "",
        "- **erode / dilate**: OpenCV `cv2.erode`/`cv2.dilate` with an n×n kernel of ones (default border: "
        "outside pixels ignored, as in mmpipe); scipy `grey_erosion`/`grey_dilation(size=(n, n))`; "
        "scikit-image `morphology.erosion`/`dilation` with an n×n footprint; DIPlib `Erosion`/`Dilation` "
        "with a rectangular SE; imageproc `grayscale_erode`/`grayscale_dilate` with `Mask::square` "
        "(8-bit only).",
        "- **gaussian**: OpenCV `GaussianBlur` with ksize 2r+1, r = floor(3σ + 0.5), `BORDER_REFLECT_101`; "
        "scipy `gaussian_filter(mode='mirror', truncate=3)`; scikit-image `filters.gaussian` (same "
        "options; it computes in float64); DIPlib `Gauss` (truncation 3, its default mirror boundary; "
        "8-bit input gives a float result); imageproc `separable_filter_equal` with the same kernel "
        "(its `gaussian_blur_f32` would use a smaller radius, ceil(2σ)).",
        "- **gradient + laplacian** on the f32 image: mmpipe runs its `gradient` and `laplacian` "
        "operators from the image (each computes erosion and dilation itself) and the two times are "
        "added; OpenCV `morphologyEx(MORPH_GRADIENT)` plus the Laplacian as `addWeighted(dilate, 0.5, "
        "erode, 0.5) − image`; scipy `morphological_gradient` + `morphological_laplace`; DIPlib "
        "`MorphologicalGradientMagnitude` + `MorphologicalLaplace`.",
        "- **distance transforms**: mmpipe gives the distance to the nearest true pixel; peers that measure "
        "to the nearest zero pixel get the inverted mask, prepared outside the timing. OpenCV "
        "`distanceTransform(DIST_L2, DIST_MASK_PRECISE)` (exact) and `DIST_C` with a 3×3 mask; scipy "
        "`distance_transform_edt` and `distance_transform_cdt(metric='chessboard')`; DIPlib "
        "`EuclideanDistanceTransform` (separable, exact; DIPlib has no chessboard transform); imageproc "
        "`euclidean_squared_distance_transform` (no square root is taken) and `distance_transform` with "
        "`Norm::LInf` (8-bit output, saturating at 255).",
        "- **variance** (no target; for reference): mmpipe clips the window at the border; OpenCV "
        "`sqrBoxFilter − boxFilter²` and scipy `uniform_filter` moments reflect the image instead, DIPlib "
        "`VarianceFilter` uses its default boundary.",
        "",
    ]
    # Sections measured by other scripts or by hand live below the marker
    # and are kept across regenerations.
    marker = "<!-- kept by peers.py: sections measured separately below -->"
    if out.exists() and marker in out.read_text():
        lines += [out.read_text().split(marker, 1)[1].strip("\n").join([marker + "\n\n", ""])]
    out.write_text("\n".join(lines))
    log(f"wrote {out}")


def met(ratio: Optional[float], limit: float) -> str:
    if ratio is None:
        return "—"
    return "yes" if ratio <= limit else "**no**"


if __name__ == "__main__":
    sys.exit(main())
