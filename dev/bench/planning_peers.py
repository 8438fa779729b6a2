#!/usr/bin/env python3
"""Planning benchmarks of mmpipe beside its peers, in one run, written to
docs/benchmarks-planning.md.

Run through planning-peers.sh, which builds mmpipe, the imageproc peer and a
Python environment with numpy, tcod and nano-astar. Three parts:

1. `landmap` on a 4096 x 4096 random map (about 10 % obstacles, square:3,
   step 8, until white) through `mmpipe apply landmap --repeat`, against the
   chessboard distance transform of the Rust crate imageproc (through
   dev/bench/imageproc-peer), at 1 thread and at all threads.
2. Frames per second of land map + weighted plan on 640 x 480 frames: a
   sequence of generated rooms through dev/bench/pipelines/
   frame-plan.toml with `mmpipe run --frames DIR --json`, at 1 and at all
   threads; optionally the criterion bench `frame/640x480`.
3. `astar` per query on the 512 x 512 Moving AI maps: `mmpipe evaluate
   --planners astar --csv` (the executor's wall time of each astar node)
   and, on exactly the problems it ran, tcod's Pathfinder and nano-astar,
   each path checked against the scenario's optimal length.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Optional

import numpy as np

SIZE = 4096
FRAME_W, FRAME_H = 640, 480
FRAME_START, FRAME_GOAL = (20, 20), (620, 460)  # (x, y), as in frame-plan.toml
FRAME_THRESHOLD = 95  # as in frame-plan.toml
SQRT2 = math.sqrt(2.0)
# tcod's Pathfinder takes integer edge costs (int32 distances). 275807/195025
# is a convergent of sqrt(2): the cost of any path on these maps (at most
# ~5000 moves) is then ordered exactly as its true length, and the longest
# path (4787 px) costs ~9.3e8, well inside int32.
TCOD_CARDINAL, TCOD_DIAGONAL = 195025, 275807

TIMING = re.compile(r"timing: \S+ median ([0-9.]+) ms, min ([0-9.]+) ms over (\d+) runs on (\d+) threads")


def log(msg: str) -> None:
    print(f"[planning-peers] {msg}", file=sys.stderr, flush=True)


def loud(msg: str) -> None:
    bar = "!" * 78
    print(f"{bar}\n[planning-peers] {msg}\n{bar}", file=sys.stderr, flush=True)


def run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


# ----------------------------------------------------------------------------
# Small image helpers


def write_pgm(path: Path, img: np.ndarray) -> None:
    h, w = img.shape
    with open(path, "wb") as f:
        f.write(f"P5\n{w} {h}\n255\n".encode())
        f.write(np.ascontiguousarray(img, dtype=np.uint8).tobytes())


def read_pgm(path: Path) -> np.ndarray:
    data = path.read_bytes()
    # Header: magic, width, height, maxval, each separated by whitespace.
    fields, pos = [], 0
    while len(fields) < 4:
        while data[pos : pos + 1].isspace():
            pos += 1
        if data[pos : pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        end = pos
        while not data[end : end + 1].isspace():
            end += 1
        fields.append(data[pos:end])
        pos = end
    pos += 1
    if fields[0] != b"P5" or int(fields[3]) != 255:
        raise ValueError(f"{path}: not an 8-bit binary PGM")
    w, h = int(fields[1]), int(fields[2])
    return np.frombuffer(data, dtype=np.uint8, count=w * h, offset=pos).reshape(h, w)


def chessboard_distance(obstacle: np.ndarray) -> np.ndarray:
    """Chessboard distance of every pixel to the nearest obstacle pixel, by
    iterated 3x3 dilation (an independent reference, not timed)."""
    covered = obstacle.copy()
    dist = np.zeros(obstacle.shape, dtype=np.int32)
    k = 0
    while not covered.all():
        k += 1
        grown = covered.copy()
        grown[1:, :] |= covered[:-1, :]
        grown[:-1, :] |= covered[1:, :]
        g2 = grown.copy()
        g2[:, 1:] |= grown[:, :-1]
        g2[:, :-1] |= grown[:, 1:]
        dist[g2 & ~covered] = k
        covered = g2
        if k > 10000:
            break
    return dist


# ----------------------------------------------------------------------------
# Machine


def machine() -> tuple[str, int]:
    model = platform.processor() or "unknown"
    try:
        for line in run(["lscpu"]).stdout.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except OSError:
        pass
    return model, os.cpu_count() or 1


def fmt_ms(v: Optional[float], digits: int = 1) -> str:
    if v is None:
        return "—"
    if v >= 1000:
        return f"{v:.0f}"
    if v < 1:
        return f"{v:.3f}"
    return f"{v:.{digits}f}"


def fmt_ratio(r: Optional[float]) -> str:
    return "—" if r is None else f"{r:.2f}×"


# ----------------------------------------------------------------------------
# Part 1: landmap 4096^2 against imageproc's chessboard distance transform


@dataclass
class LandmapResult:
    mmpipe: dict[int, Optional[float]] = field(default_factory=dict)  # threads -> median ms
    runs: dict[int, int] = field(default_factory=dict)
    imageproc: Optional[float] = None
    imageproc_runs: int = 0
    obstacle_fraction: float = 0.0
    max_distance: int = 0
    exact: Optional[bool] = None  # mmpipe output == min(255, 8 * d_inf)
    imageproc_error: str = ""


def bench_landmap(args, data: Path, threads: list[int]) -> LandmapResult:
    res = LandmapResult()
    pgm, npy = data / "landmap-map-4096.pgm", data / "landmap-obstacles-4096.npy"
    stamp = data / "landmap-map.version"
    version = "1"
    if not (pgm.exists() and npy.exists() and stamp.exists() and stamp.read_text() == version):
        log("writing the 4096 x 4096 map (about 10 % obstacles)")
        rng = np.random.default_rng(20261217)
        obstacle = rng.random((SIZE, SIZE)) < 0.10
        write_pgm(pgm, np.where(obstacle, 0, 255).astype(np.uint8))  # mmpipe: 0 = obstacle
        np.save(npy, np.where(obstacle, 255, 0).astype(np.uint8))  # imageproc: distance to non-zero
        stamp.write_text(version)
    grid = read_pgm(pgm)
    obstacle = grid == 0
    res.obstacle_fraction = float(obstacle.mean())

    # Correctness, once, outside the timing: the land map against an
    # independent chessboard distance (iterated 3x3 dilation in numpy).
    out = data / "landmap-out-4096.npy"
    r = run([args.mmpipe, "-q", "apply", "landmap", "--in", f"map={pgm}", "--param", "se=square:3",
             "--param", "step=8", "--out", str(out)])
    if r.returncode == 0 and out.exists():
        d = chessboard_distance(obstacle)
        res.max_distance = int(d.max())
        res.exact = bool(np.array_equal(np.load(out), np.minimum(255, 8 * d).astype(np.uint8)))
        out.unlink()
        if not res.exact:
            log("landmap output differs from min(255, 8 * chessboard distance)")
    else:
        log(f"mmpipe apply landmap failed: {r.stderr.strip()[-500:]}")

    for t in threads:
        cmd = [args.mmpipe, "--threads", str(t), "apply", "landmap", "--in", f"map={pgm}",
               "--param", "se=square:3", "--param", "step=8", "--repeat", str(args.repeat)]
        log(f"landmap 4096²: mmpipe, {t} thread(s), {args.repeat} runs")
        r = run(cmd)
        m = TIMING.search(r.stderr)
        if r.returncode != 0 or not m:
            log(f"mmpipe landmap failed: {r.stderr.strip()[-500:]}")
            res.mmpipe[t] = None
        else:
            res.mmpipe[t] = float(m.group(1))
            res.runs[t] = int(m.group(3))

    if args.imageproc and Path(args.imageproc).exists():
        jobs = data / "planning-imageproc-jobs.json"
        jobs.write_text(json.dumps([{"id": "chessboard", "op": "chessboard", "input": str(npy),
                                     "repeat": args.repeat, "budget_s": 60.0}]))
        log(f"landmap 4096²: imageproc chessboard distance transform, {args.repeat} runs")
        r = run([args.imageproc, str(jobs)])
        for line in r.stdout.splitlines():
            try:
                obj = json.loads(line)
            except json.JSONDecodeError:
                continue
            if "median_ms" in obj:
                res.imageproc = obj["median_ms"]
                res.imageproc_runs = obj.get("runs", 0)
            else:
                res.imageproc_error = str(obj.get("error"))
        if res.imageproc is None:
            res.imageproc_error = res.imageproc_error or r.stderr.strip()[-300:]
            log(f"imageproc peer failed: {res.imageproc_error}")
    else:
        res.imageproc_error = "the imageproc peer was not built"
        loud("the imageproc peer is missing: the landmap rows have no peer")
    return res


# ----------------------------------------------------------------------------
# Part 2: frames per second


@dataclass
class FrameResult:
    frames: int = 0
    seeds_skipped: int = 0
    fps: dict[int, Optional[float]] = field(default_factory=dict)  # threads -> median fps over runs
    fps_all: dict[int, list[float]] = field(default_factory=dict)
    median_ms: dict[int, Optional[float]] = field(default_factory=dict)
    failed: dict[int, int] = field(default_factory=dict)
    profile: dict[str, float] = field(default_factory=dict)  # op -> median ms over the frames, 1 thread
    plan_status: dict[str, int] = field(default_factory=dict)
    plan_steps: list[int] = field(default_factory=list)
    criterion_ms: Optional[float] = None
    criterion_note: str = ""


def make_frames(args, data: Path) -> tuple[Path, int, int]:
    """N generated rooms as PGM frames whose start and goal are free after
    the pipeline's fixed binarization. Returns (dir, frames, seeds skipped)."""
    frames = data / "frames"
    stamp = data / "frames.version"
    version = f"2 {args.frames}"
    if frames.is_dir() and stamp.exists() and stamp.read_text().split("\n")[0] == version:
        skipped = int(stamp.read_text().split("\n")[1])
        return frames, len(list(frames.glob("*.pgm"))), skipped
    shutil.rmtree(frames, ignore_errors=True)
    frames.mkdir(parents=True)
    log(f"generating {args.frames} rooms with `mmpipe apply room`")
    n, seed, skipped = 0, 0, 0
    tmp = data / "room-tmp.pgm"
    while n < args.frames and seed < 10 * args.frames:
        seed += 1
        r = run([args.mmpipe, "-q", "apply", "room", "--param", f"seed={seed}", "--param", f"width={FRAME_W}",
                 "--param", f"height={FRAME_H}", "--out", f"image={tmp}"])
        if r.returncode != 0:
            raise SystemExit(f"mmpipe apply room failed: {r.stderr.strip()[-500:]}")
        img = read_pgm(tmp)
        if all(img[y, x] > FRAME_THRESHOLD for (x, y) in (FRAME_START, FRAME_GOAL)):
            n += 1
            tmp.rename(frames / f"frame{n}.pgm")
        else:
            skipped += 1
    tmp.unlink(missing_ok=True)
    stamp.write_text(f"{version}\n{skipped}")
    return frames, n, skipped


def bench_frames(args, root: Path, data: Path, threads: list[int]) -> FrameResult:
    res = FrameResult()
    frames, res.frames, res.seeds_skipped = make_frames(args, data)
    pipeline = root / "dev/bench/pipelines/frame-plan.toml"
    out = data / "frame-out"
    for t in threads:
        fps, med = [], []
        res.failed[t] = 0
        for k in range(args.fps_runs + 1):  # the first run warms the caches and is not counted
            r = run([args.mmpipe, "--threads", str(t), "-q", "run", str(pipeline), "--frames", str(frames),
                     "--output", str(out), "--json"])
            try:
                obj = json.loads(r.stdout)
            except json.JSONDecodeError:
                log(f"frame-plan.toml failed ({t} threads): {r.stderr.strip()[-500:]}")
                break
            if k == 0:
                continue
            fps.append(obj["fps"])
            med.append(obj["median_ms"])
            res.failed[t] = max(res.failed[t], obj.get("failed", 0) + obj.get("not_run", 0))
        res.fps_all[t] = fps
        res.fps[t] = statistics.median(fps) if fps else None
        res.median_ms[t] = statistics.median(med) if med else None
        log(f"frames: {t} thread(s): {res.fps[t]} frames/s over {len(fps)} runs")
    # Median node timings over the frames (1 thread; the first number after
    # the operator in the `--profile` table), to show where a frame goes.
    r = run([args.mmpipe, "--threads", "1", "run", str(pipeline), "--frames", str(frames), "--output", str(out),
             "--profile"])
    for line in r.stderr.splitlines() + r.stdout.splitlines():
        m = re.match(r"\s*\S+\s+(load|threshold|landmap|weighted_planner)\s+([0-9.]+)\s", line)
        if m:
            res.profile[m.group(1)] = float(m.group(2))
    shutil.rmtree(out, ignore_errors=True)
    # What the plans do (outside the timing), on up to 10 frames spread over the sequence.
    names = sorted(frames.glob("*.pgm"), key=lambda p: int(re.sub(r"\D", "", p.stem) or 0))
    for p in names[:: max(1, len(names) // 10)][:10]:
        b, l = data / "sample-binary.pgm", data / "sample-land.pgm"
        steps = [
            [args.mmpipe, "-q", "apply", "threshold", "--in", str(p), "--param", f"threshold={{value={FRAME_THRESHOLD}}}",
             "--out", str(b)],
            [args.mmpipe, "-q", "apply", "landmap", "--in", f"map={b}", "--param", "se=square:3", "--param", "step=8",
             "--out", str(l)],
            [args.mmpipe, "-q", "apply", "weighted_planner", "--in", f"landmap={l}", "--param",
             f"start=[{FRAME_START[0]}, {FRAME_START[1]}]", "--param", f"goal=[{FRAME_GOAL[0]}, {FRAME_GOAL[1]}]",
             "--param", "a=0.1", "--json"],
        ]
        r = None
        for cmd in steps:
            r = run(cmd)
            if r.returncode != 0:
                break
        try:
            path = json.loads(r.stdout)["path"]
            res.plan_status[path["status"]] = res.plan_status.get(path["status"], 0) + 1
            res.plan_steps.append(int(path["steps"]))
        except (json.JSONDecodeError, KeyError, TypeError):
            log(f"could not read the plan of {p.name}: {r.stderr.strip()[-300:] if r else ''}")
    for f in ("sample-binary.pgm", "sample-land.pgm"):
        (data / f).unlink(missing_ok=True)

    if args.criterion:
        log("criterion bench frame/640x480 (cargo bench -p mmpipe-planning --bench planning -- frame)")
        r = run(["cargo", "bench", "-p", "mmpipe-planning", "--bench", "planning", "--", "frame"], cwd=root)
        est = sorted((root / "target/criterion/frame").glob("*/new/estimates.json"))
        if r.returncode == 0 and est:
            res.criterion_ms = json.loads(est[0].read_text())["median"]["point_estimate"] / 1e6
            m = re.search(r"frame/640x480: the weighted plan takes (\d+) steps \((\w+)\)", r.stderr)
            if m:
                res.criterion_note = f"{m.group(1)} steps, {m.group(2)}"
        else:
            res.criterion_note = "the bench did not run"
            log(f"criterion bench failed: {r.stderr.strip()[-500:]}")
    return res


# ----------------------------------------------------------------------------
# Part 3: astar per query


def parse_map(path: Path) -> np.ndarray:
    """A Moving AI .map as a boolean free-cell array: '.', 'G', 'S' free."""
    lines = path.read_text().splitlines()
    h = w = None
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        i += 1
        if line.startswith("height"):
            h = int(line.split()[1])
        elif line.startswith("width"):
            w = int(line.split()[1])
        elif line == "map":
            break
    rows = [lines[i + k].rstrip("\r\n")[:w] for k in range(h)]
    free = np.array([[c in ".GS" for c in row] for row in rows], dtype=bool)
    assert free.shape == (h, w), (path, free.shape)
    return free


def path_length(free: np.ndarray, pts: list[tuple[int, int]], start, goal) -> tuple[Optional[float], str]:
    """Length of a path of (x, y) points, with sqrt 2 diagonals, after checking
    that it joins start to goal by 8-connected moves over free cells without
    cutting corners. Returns (length, '') or (None, what is wrong)."""
    if not pts:
        return None, "no path"
    if tuple(pts[0]) != tuple(start) or tuple(pts[-1]) != tuple(goal):
        return None, f"path runs from {tuple(pts[0])} to {tuple(pts[-1])}"
    a = np.asarray(pts, dtype=np.int64)
    if not free[a[:, 1], a[:, 0]].all():
        return None, "path enters an obstacle"
    d = np.diff(a, axis=0)
    if (np.abs(d) > 1).any() or ((d == 0).all(axis=1)).any():
        return None, "path has a jump or a repeated point"
    diag = (d != 0).all(axis=1)
    p, q = a[:-1][diag], d[diag]
    if not (free[p[:, 1] + q[:, 1], p[:, 0]] & free[p[:, 1], p[:, 0] + q[:, 0]]).all():
        return None, "path cuts a corner"
    n_diag = int(diag.sum())
    return (len(d) - n_diag) + n_diag * SQRT2, ""


def scen_optima(path: Path) -> dict[tuple[int, int, int, int], str]:
    """(sx, sy, gx, gy) -> the optimal length as written in the .scen file."""
    out = {}
    for line in path.read_text().splitlines()[1:]:
        f = line.split("\t") if "\t" in line else line.split()
        if len(f) < 9:
            continue
        key = (int(f[4]), int(f[5]), int(f[6]), int(f[7]))
        out.setdefault(key, f[8].strip())
    return out


def matches(length: float, optimal_text: str) -> bool:
    o = float(optimal_text)
    decimals = len(optimal_text.split(".", 1)[1]) if "." in optimal_text else 0
    return abs(length - o) <= max(0.5 * 10.0 ** (-decimals), 1e-8 * o)


@dataclass
class PeerStats:
    times: dict[str, list[float]] = field(default_factory=dict)  # family -> per-query ms
    by_map: dict[str, list[float]] = field(default_factory=dict)  # map -> per-query ms
    solved: int = 0
    optimal: int = 0
    problems: int = 0
    mismatches: list[str] = field(default_factory=list)
    error: str = ""
    setup: list[float] = field(default_factory=list)  # tcod: ms of `Pathfinder(graph)` alone


@dataclass
class AstarResult:
    reason: str = ""
    maps: list[tuple[str, str]] = field(default_factory=list)  # (family, map)
    per_map: int = 0
    peers: dict[str, PeerStats] = field(default_factory=dict)
    versions: dict[str, str] = field(default_factory=dict)
    # (map, start, goal) -> {"optimal": text, side: length or None}, for the problems some side got wrong
    lengths: dict[tuple, dict] = field(default_factory=dict)
    # mmpipe with lambda = 1 (weighted by the land map, A* cell by cell): family -> per-query ms
    weighted: dict[str, list[float]] = field(default_factory=dict)
    weighted_reached: int = 0


def tcod_graph(tcod, free: np.ndarray):
    """tcod's Pathfinder graph for 8-connected moves over `free` with the
    Moving AI rule: a diagonal needs both orthogonal neighbours free."""
    h, w = free.shape
    g = tcod.path.CustomGraph(free.shape)
    cost = free.astype(np.int8)
    pad = np.zeros((h + 2, w + 2), dtype=bool)
    pad[1:-1, 1:-1] = free
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy == 0 and dx == 0:
                continue
            if dy and dx:
                # The condition is read at the node the move leaves.
                vertical = pad[1 + dy : 1 + dy + h, 1 : 1 + w]
                horizontal = pad[1 : 1 + h, 1 + dx : 1 + dx + w]
                cond = (vertical & horizontal).astype(np.int8)
                g.add_edge((dy, dx), TCOD_DIAGONAL, cost=cost, condition=cond)
            else:
                g.add_edge((dy, dx), TCOD_CARDINAL, cost=cost)
    g.set_heuristic(cardinal=TCOD_CARDINAL, diagonal=TCOD_DIAGONAL)
    return g


def bench_astar(args, data: Path) -> AstarResult:
    res = AstarResult(per_map=args.per_map)
    maps_dir = Path(args.maps)
    index = maps_dir / "index.csv"
    if not index.exists():
        res.reason = f"{maps_dir} is missing (no index.csv): the astar comparison was skipped"
        loud(res.reason)
        return res
    # The 512 x 512 maps, as one folder of families (symbolic links) for `mmpipe evaluate`.
    sel = data / "maps512"
    shutil.rmtree(sel, ignore_errors=True)
    with open(index, newline="") as f:
        for row in csv.DictReader(f):
            if row["width"] == "512" and row["height"] == "512":
                m, s = maps_dir / row["map"], maps_dir / row["scen"]
                if not (m.exists() and s.exists()):
                    log(f"{row['map']} is listed but missing: left out")
                    continue
                (sel / row["family"]).mkdir(parents=True, exist_ok=True)
                (sel / row["family"] / m.name).symlink_to(m.resolve())
                (sel / row["family"] / s.name).symlink_to(s.resolve())
                res.maps.append((row["family"], row["map"]))
    if not res.maps:
        res.reason = f"{maps_dir} has no 512 x 512 maps: the astar comparison was skipped"
        loud(res.reason)
        return res

    # mmpipe: the executor's per-node wall time of each astar query, 1 thread.
    csv_path = data / "astar-mmpipe.csv"
    log(f"astar: mmpipe evaluate, {len(res.maps)} maps x {args.per_map} problems, 1 thread")
    r = run([args.mmpipe, "--threads", "1", "-q", "evaluate", str(sel), "--planners", "astar",
             "--per-map", str(args.per_map), "--csv", str(csv_path), "--json"])
    if r.returncode != 0 or not csv_path.exists():
        res.reason = f"mmpipe evaluate failed: {r.stderr.strip()[-500:]}"
        loud(res.reason)
        return res
    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))

    # The same problems with lambda = 1: costs weighted by the land map.
    wcsv = data / "astar-mmpipe-lambda1.csv"
    log("astar: mmpipe evaluate --lambda 1, 1 thread")
    r = run([args.mmpipe, "--threads", "1", "-q", "evaluate", str(sel), "--planners", "astar",
             "--per-map", str(args.per_map), "--lambda", "1", "--csv", str(wcsv), "--json"])
    if r.returncode == 0 and wcsv.exists():
        with open(wcsv, newline="") as f:
            for row in csv.DictReader(f):
                res.weighted.setdefault(row["family"], []).append(float(row["ms"]))
                res.weighted_reached += row["status"] == "reached"
    else:
        loud(f"mmpipe evaluate --lambda 1 failed: {r.stderr.strip()[-500:]}")

    # The same problems, grouped by map, in the order evaluate ran them.
    by_map: dict[str, list[dict]] = {}
    for row in rows:
        by_map.setdefault(row["map"], []).append(row)
    mm = res.peers["mmpipe"] = PeerStats()
    for row in rows:
        mm.problems += 1
        mm.times.setdefault(row["family"], []).append(float(row["ms"]))
        mm.by_map.setdefault(row["map"], []).append(float(row["ms"]))
        solved = row["status"] == "reached"
        mm.solved += solved
        key = (row["map"], (int(row["start_x"]), int(row["start_y"])), (int(row["goal_x"]), int(row["goal_y"])))
        length = float(row["reference"]) * float(row["ratio"]) if solved and row["ratio"] and row["reference"] else None
        res.lengths.setdefault(key, {})["mmpipe"] = length
        if solved and row["ratio"] and float(row["ratio"]) == 1.0:
            mm.optimal += 1
        else:
            res.lengths[key]["bad"] = True
            mm.mismatches.append(f"{row['map']} ({row['start_x']},{row['start_y']})→({row['goal_x']},{row['goal_y']}): "
                                 f"{row['status']}, ratio {row['ratio'] or '—'}")

    peers = {}
    try:
        import tcod  # noqa: F401
        import tcod.path

        peers["tcod"] = tcod
        res.versions["tcod"] = tcod.__version__
    except Exception as e:  # noqa: BLE001
        res.peers["tcod"] = PeerStats(error=f"not importable: {e}")
        loud(f"tcod is not importable ({e}): its column is empty")
    try:
        import nano_astar

        peers["nano-astar"] = nano_astar
        res.versions["nano-astar"] = nano_astar.__version__
    except Exception as e:  # noqa: BLE001
        res.peers["nano-astar"] = PeerStats(error=f"not importable: {e}")
        loud(f"nano-astar is not importable ({e}): its column is empty")
    for name in peers:
        res.peers[name] = PeerStats()

    for map_name, problems in by_map.items():
        family = problems[0]["family"]
        map_path = maps_dir / map_name
        free = parse_map(map_path)
        optima = scen_optima(Path(f"{map_path}.scen"))
        log(f"astar: peers on {map_name} ({len(problems)} problems)")
        occupancy = np.ascontiguousarray((~free).astype(np.uint8))  # nano-astar: non-zero = obstacle
        graph = tcod_graph(peers["tcod"], free) if "tcod" in peers else None
        for name, mod in peers.items():
            st = res.peers[name]
            times = st.times.setdefault(family, [])
            map_times = st.by_map.setdefault(map_name, [])
            for row in problems:
                s = (int(row["start_x"]), int(row["start_y"]))
                g = (int(row["goal_x"]), int(row["goal_y"]))
                if name == "nano-astar":
                    t0 = time.perf_counter()
                    out = mod.astar(occupancy, (s[1], s[0]), (g[1], g[0]), heuristic="octile", diagonal=True)
                    t1 = time.perf_counter()
                    pts = [] if out is None else [(int(c), int(rw)) for rw, c in out[0]]
                else:
                    t0 = time.perf_counter()
                    pf = mod.path.Pathfinder(graph)
                    tm = time.perf_counter()
                    pf.add_root((s[1], s[0]))
                    ij = pf.path_to((g[1], g[0]))
                    t1 = time.perf_counter()
                    pts = [(int(c), int(rw)) for rw, c in ij] if len(ij) > 1 or s == g else []
                    st.setup.append((tm - t0) * 1e3)
                times.append((t1 - t0) * 1e3)
                map_times.append((t1 - t0) * 1e3)
                st.problems += 1
                length, why = path_length(free, pts, s, g)
                opt = optima.get((s[0], s[1], g[0], g[1]))
                entry = res.lengths.setdefault((map_name, s, g), {})
                entry[name], entry["optimal"] = length, opt
                if length is not None:
                    st.solved += 1
                if length is not None and opt is not None and matches(length, opt):
                    st.optimal += 1
                else:
                    entry["bad"] = True
                if not (length is not None and opt is not None and matches(length, opt)) and len(st.mismatches) < 1000:
                    got = why or f"length {length:.6f}"
                    st.mismatches.append(f"{map_name} {s}→{g}: {got}, optimal {opt}")
    return res


# ----------------------------------------------------------------------------
# Report


def met(ratio: Optional[float], ok: bool) -> str:
    if ratio is None:
        return ""
    return "yes" if ok else "**no**"


def write_report(args, root: Path, lm: Optional[LandmapResult], fr: Optional[FrameResult],
                 asr: Optional[AstarResult], threads: list[int], load: tuple, started: str,
                 elapsed: float) -> None:
    model, cores = machine()
    all_t = threads[-1]
    tlabel = lambda t: f"{t} (all)" if t == all_t and t > 1 else str(t)  # noqa: E731
    mv = run([args.mmpipe, "--version"]).stdout.strip()
    vers = ([mv] if mv else []) + [f"numpy {np.__version__}"]
    if args.imageproc_version:
        vers.append(f"imageproc {args.imageproc_version}")
    if asr:
        vers += [f"{k} {v}" for k, v in asr.versions.items()]
    L = [
        "# Planning benchmarks: mmpipe and its peers",
        "",
        "Generated by `dev/bench/planning-peers.sh`; run it again to refresh this page "
        "(issue #5: land map, frame rate, A* per query).",
        "",
        f"- Command: `{args.command}`",
        f"- Date: {started} UTC; the timing took {elapsed:.0f} s (builds excluded)",
        f"- Machine: {model}, {cores} cores ({platform.system()} {platform.release()}), Python {platform.python_version()}",
        f"- Load average (1 min, 5 min): {load[0][0]:.2f}, {load[0][1]:.2f} before the run; {load[1][0]:.2f}, "
        f"{load[1][1]:.2f} after it, on {cores} cores",
        "- Versions: " + ", ".join(vers),
        "- Timings on a shared machine are noisy: compare rows of one run, not runs of different days.",
        "",
        "| benchmark | threads | mmpipe | imageproc | tcod | nano-astar | target | vs target | met? |",
        "|---|---:|---:|---:|---:|---:|---|---:|---|",
    ]
    if lm:
        for t in threads:
            m, p = lm.mmpipe.get(t), lm.imageproc
            ratio = m / p if (m is not None and p) else None
            foot = "¹" if t != 1 else ""
            L.append(
                f"| landmap 4096×4096, square:3, step 8 (ms) | {tlabel(t)} | {fmt_ms(m)} | "
                f"{fmt_ms(p)}{foot if p else ''} ({fmt_ratio(ratio)}) | | | ≤ 0.5× imageproc | {fmt_ratio(ratio)} | "
                f"{met(ratio, ratio is not None and ratio <= 0.5)} |"
            )
    if fr:
        for t in threads:
            f, ms = fr.fps.get(t), fr.median_ms.get(t)
            vs = f"{f / 1000:.2f}× of 1000" if f else "—"
            L.append(
                f"| frame 640×480: land map + weighted plan, `mmpipe run --frames` (frames/s) "
                f"| {tlabel(t)} | {f:.0f} fps (median {fmt_ms(ms, 2)} ms/frame) | | | | ≥ 1000 fps | {vs} | "
                f"{met(f, f is not None and f >= 1000)} |" if f else
                f"| frame 640×480 (frames/s) | {tlabel(t)} | — | | | | ≥ 1000 fps | — | |"
            )
        if fr.criterion_ms:
            cf = 1000 / fr.criterion_ms
            L.append(
                f"| frame 640×480, criterion `frame/640x480`, kernels only (1 / median) | 1 | "
                f"{cf:.0f} fps ({fmt_ms(fr.criterion_ms, 2)} ms) | | | | ≥ 1000 fps | {cf / 1000:.2f}× of 1000 | "
                f"{met(cf, cf >= 1000)} |"
            )
    if asr and asr.peers:
        fams: list[str] = []
        for fam, _ in asr.maps:
            if fam not in fams:
                fams.append(fam)
        mm = asr.peers["mmpipe"]

        def med(st: Optional[PeerStats], fam: Optional[str]) -> Optional[float]:
            if st is None or not st.times:
                return None
            v = [x for f, xs in st.times.items() if fam in (None, f) for x in xs]
            return statistics.median(v) if v else None

        for fam in [None] + fams:
            n_maps = sum(1 for f, _ in asr.maps if fam in (None, f))
            label = (f"astar per query, all {n_maps} maps 512×512 (median ms)" if fam is None
                     else f"astar per query, {fam} ({n_maps} map{'s' if n_maps > 1 else ''})")
            m = med(mm, fam)
            cells, ratios = [], []
            for peer in ("tcod", "nano-astar"):
                p = med(asr.peers.get(peer), fam)
                r = m / p if (m is not None and p) else None
                if r is not None:
                    ratios.append((r, peer))
                cells.append(f"{fmt_ms(p, 2)} ({fmt_ratio(r)})" if p is not None else "—")
            worst = max(ratios) if ratios else None
            vs = f"{worst[0]:.2f}× ({worst[1]})" if worst else "—"
            if fam is None:
                # Issue #18: at most 0.35x nano-astar over all the maps (and still at most 1x tcod).
                nano = next((r for r, peer in ratios if peer == "nano-astar"), None)
                ok = nano is not None and nano <= 0.35 and all(r <= 1.0 for r, _ in ratios)
                L.append(
                    f"| **{label}** | 1 | {fmt_ms(m, 2)} | | {cells[0]} | {cells[1]} | ≤ 0.35× nano-astar, ≤ 1× tcod | "
                    f"{fmt_ratio(nano)} (nano-astar) | {met(nano, ok)} |"
                )
                continue
            L.append(
                f"| {label} | 1 | {fmt_ms(m, 2)} | | "
                f"{cells[0]} | {cells[1]} | ≤ 1× tcod and nano-astar | {vs} | "
                f"{met(worst, worst is not None and worst[0] <= 1.0)} |"
            )
        if asr.weighted:
            w = statistics.median([x for xs in asr.weighted.values() for x in xs])
            p = med(asr.peers.get("nano-astar"), None)
            r = w / p if p else None
            L.append(
                f"| astar per query, λ = 1 (weighted by the land map), all maps (median ms) | 1 | {fmt_ms(w, 2)} | | | "
                f"{fmt_ms(p, 2) if p else '—'} λ = 0 ({fmt_ratio(r)}) | ≤ 1.10× nano-astar² | {fmt_ratio(r)} | "
                f"{met(r, r is not None and r <= 1.10)} |"
            )
    if asr and not asr.peers:
        L.append(f"| astar per query, 512×512 maps | 1 | skipped: {asr.reason} | | | | ≤ 1× tcod and nano-astar | — | |")
    L += ["", "In parentheses: mmpipe / peer (below 1 means mmpipe is faster). \"vs target\" is the ratio "
          "the target is about (for A*, the larger of the two).", ""]
    if lm:
        L.append("¹ imageproc's distance transform runs on one thread: its one time is repeated in the all-threads row.")
        L.append("")
    if asr and asr.weighted:
        L.append("² Issue #18: with λ > 0, at most 1.5× the λ = 0 time before Jump Point Search, which was 0.73× "
                 "nano-astar (this page, 2026-12-17); as a ratio in one run, at most 1.5 × 0.73 ≈ 1.10× nano-astar's "
                 "λ = 0 time (nano-astar has no weighted costs).")
        L.append("")

    # Notes
    L += ["## What each side measures", ""]
    if lm:
        L += [
            f"- **landmap 4096×4096**: one random map written by the script (`target/bench-planning`, seed 20261217; "
            f"{100 * lm.obstacle_fraction:.2f} % obstacles, independent per pixel; largest chessboard distance to an "
            f"obstacle {lm.max_distance}). mmpipe: `mmpipe --threads T apply landmap --in map=MAP.pgm --param "
            f"se=square:3 --param step=8 --repeat {args.repeat}`, the median of the operator's own wall time over "
            f"{', '.join(f'{lm.runs.get(t, 0)}' for t in threads)} runs (1 thread, all threads) after the input is "
            "read (outside the timing) and with the output allocated inside it. The land map is the exact "
            "iterated-dilation result, min(255, 8·k); "
            + ("it was checked pixel for pixel against an independent chessboard distance (iterated 3×3 "
               "dilation in numpy, outside the timing): **equal**. " if lm.exact else
               ("it **differs** from the independent chessboard distance computed in numpy. " if lm.exact is False
                else ""))
            + f"imageproc: `distance_transform(img, Norm::LInf)` (chessboard distance to the nearest non-zero "
            f"pixel, so it gets the obstacle mask, prepared outside the timing; 8-bit output) through "
            f"`dev/bench/imageproc-peer` (job `chessboard`), median of {lm.imageproc_runs} runs after a "
            "warm-up run, output allocation included. imageproc's transform is single-threaded, so its one "
            "time is the reference for both rows. The land map does a little more than the peer (the scaling "
            "by the step and the cap at 255).",
        ]
        if lm.imageproc_error:
            L.append(f"- imageproc: {lm.imageproc_error}.")
    if fr:
        status = ", ".join(f"{v} {k}" for k, v in sorted(fr.plan_status.items()))
        steps = f"median {statistics.median(fr.plan_steps):.0f} steps (from {min(fr.plan_steps)} to {max(fr.plan_steps)})" \
            if fr.plan_steps else ""
        prof = ", ".join(f"{k} {v:.3f} ms" for k, v in fr.profile.items())
        runs = "; ".join(f"{t} thread(s): " + ", ".join(f"{x:.0f}" for x in fr.fps_all.get(t, [])) for t in threads)
        L += [
            f"- **frame 640×480**: {fr.frames} rooms drawn by `mmpipe apply room --param seed=N` (640×480, walls, "
            f"10 obstacles, uneven lighting, noise; {fr.seeds_skipped} seeds skipped because the start or the goal "
            f"fell on an obstacle), written as PGM files, run as a sequence: `mmpipe --threads T run "
            f"dev/bench/pipelines/frame-plan.toml --frames DIR --json`, whose `fps` is frames done over the "
            "wall time of the whole sequence. Each frame: `load` (PGM), `threshold` at grey level 95 (fixed), "
            f"`landmap` (square:3, step 8, until white), `weighted_planner` (Eq. 3, a = 0.1) from {FRAME_START} to "
            f"{FRAME_GOAL}; no save node. The figure is the median of {args.fps_runs} sequences after one warm-up "
            f"sequence (frames/s of each: {runs}). Frames failed or not run: "
            + ", ".join(f"{fr.failed.get(t, 0)} at {t} thread(s)" for t in threads) + ".",
            f"- Where a frame's time goes (median node wall times over the frames, 1 thread, `--profile`): {prof}; "
            "the rest is the executor and the sequence loop.",
            f"- What the plans do (10 frames spread over the sequence, replayed with `mmpipe apply`, outside the "
            f"timing): {status}; {steps}. With a = 0.1 the Eq. 3 walk often stops before the goal "
            "(it keeps away from obstacles, Fig. 5); that is the operator's behaviour, not a failure of the run.",
        ]
        if fr.criterion_ms:
            L.append(
                f"- criterion `frame/640x480` (`cargo bench -p mmpipe-planning --bench planning -- frame`): the same "
                f"two kernels called directly on one fixed synthetic map of blobs (no file, no executor, 1 thread; "
                f"its plan: {fr.criterion_note}); median {fr.criterion_ms:.3f} ms."
            )
        elif args.criterion:
            L.append(f"- criterion `frame/640x480`: {fr.criterion_note}.")
    if asr:
        if not asr.peers:
            L.append(f"- **astar**: {asr.reason}.")
        else:
            n = sum(len(v) for v in asr.peers["mmpipe"].times.values())
            L += [
                f"- **astar per query**: the {len(asr.maps)} maps of 512×512 in `{args.maps_display}` "
                f"({', '.join(m for _, m in asr.maps)}); {asr.per_map} problems per map, {n} in all, chosen by "
                "`mmpipe evaluate` (evenly strided over each scenario file sorted by bucket, so short and long "
                "problems alike), and the very same problems given to each peer. Every side computes a "
                "shortest 8-connected path with diagonal cost √2 and no corner cutting (a diagonal needs both "
                "orthogonal neighbours free), the Moving AI rule, with the octile heuristic, and returns the "
                "path; each path is checked (joined moves, free cells, no corner cut) and its length compared "
                "with the scenario's optimal length to the file's printed precision.",
                "- mmpipe: `mmpipe --threads 1 evaluate DIR --planners astar --per-map "
                f"{asr.per_map} --csv FILE`, which runs each problem as an `astar` node (λ = 0) of a pipeline "
                "through the executor; the time is that node's wall time as the executor measures it (one "
                "call, map and land map already in memory, a fresh planner per query as the operator makes "
                "one, the path table built; the land map is an input only for the path's clearance "
                "statistics). One thread, so no two queries run at once. With λ = 0 the operator runs Jump "
                "Point Search (uniform costs); `cargo bench -p mmpipe-planning --bench planning -- astar` also "
                "times plain cell-by-cell A* on the same maps for comparison.",
                f"- λ = 1: the same problems with `--lambda 1`: a move into q costs its length times "
                "1 + (1 − L(q)/255), L the land map `evaluate` computes (square:3, step 8), so Jump Point Search "
                f"does not apply and the search is A* cell by cell; {asr.weighted_reached} of "
                f"{sum(len(v) for v in asr.weighted.values())} problems reached.",
                "- tcod: `tcod.path.Pathfinder` on a `CustomGraph` built once per map (outside the timing): "
                "cost 1 on free cells, 0 on obstacles; the 4 cardinal edges cost "
                f"{TCOD_CARDINAL} and the 4 diagonal edges {TCOD_DIAGONAL} ({TCOD_DIAGONAL}/{TCOD_CARDINAL} is a "
                "convergent of √2; the Pathfinder takes integer costs, and on these maps this ratio orders "
                "every path exactly as its true length); each diagonal edge has a condition array that is "
                "non-zero only where both orthogonal neighbours are free (tcod's older `tcod.path.AStar` cuts "
                "corners, which an edge-cost callback per move could only forbid from Python, so it is not used); "
                "`set_heuristic` with the same two costs (octile, A*). Timed per query: a new `Pathfinder`, "
                "`add_root(start)`, `path_to(goal)` (which runs A* up to the goal)"
                + (f"; creating the `Pathfinder` alone (numpy arrays of distances and back-links for the "
                   f"whole map) takes a median {statistics.median(asr.peers['tcod'].setup):.2f} ms of that"
                   if asr.peers.get("tcod") and asr.peers["tcod"].setup else "") + ".",
                "- nano-astar: `nano_astar.astar(grid, start, goal, heuristic=\"octile\", diagonal=True)` on a "
                "contiguous uint8 grid (0 free, 1 obstacle) made once per map; 8-connected, √2 diagonals, no "
                "corner cutting, 4-ary heap, C++ core. Timed per call.",
                "- Python peers are timed with `time.perf_counter` around the call, so their times include the "
                "Python call overhead (microseconds); each query runs once on each side, and the table gives the "
                "median over the problems. One thread on every side.",
                "",
                "### A* results checked against the optimal lengths",
                "",
                "| side | problems | paths found | optimal length | mismatches | mean ms per query |",
                "|---|---:|---:|---:|---:|---:|",
            ]
            for name in ("mmpipe", "tcod", "nano-astar"):
                st = asr.peers.get(name)
                if st is None:
                    continue
                if st.error:
                    L.append(f"| {name} | — | — | — | {st.error} | — |")
                    continue
                allt = [x for xs in st.times.values() for x in xs]
                mean = statistics.fmean(allt) if allt else None
                L.append(f"| {name} | {st.problems} | {st.solved} | {st.optimal} | {st.problems - st.optimal} | "
                         f"{fmt_ms(mean, 2)} |")
            bad = [(k, v) for k, v in asr.lengths.items() if v.get("bad")]
            if bad:
                L += ["", "Problems where some side's length differs from the scenario's optimal length "
                      f"({len(bad)}; lengths in px, — = no valid path):", "",
                      "| map | start → goal | scenario optimal | mmpipe | tcod | nano-astar |",
                      "|---|---|---:|---:|---:|---:|"]
                for (m, s_, g_), v in bad[:20]:
                    cell = lambda x: "—" if x is None else f"{x:.6f}"  # noqa: E731
                    L.append(f"| {m} | {s_} → {g_} | {v.get('optimal')} | {cell(v.get('mmpipe'))} | "
                             f"{cell(v.get('tcod'))} | {cell(v.get('nano-astar'))} |")
                agree = [v for _, v in bad if all(v.get(n) is not None for n in ("mmpipe", "tcod", "nano-astar"))
                         and max(v[n] for n in ("mmpipe", "tcod", "nano-astar"))
                         - min(v[n] for n in ("mmpipe", "tcod", "nano-astar")) < 1e-6]
                if agree:
                    L += ["", f"On {len(agree)} of these all three sides return the same length: the scenario "
                          "file's printed value is off by more than its own precision there, not the planners."]
            L += ["", "Median ms per query, per map:", "",
                  "| map | problems | mmpipe | tcod | nano-astar |", "|---|---:|---:|---:|---:|"]
            L += per_map_lines(asr)
    L.append("")
    out = Path(args.out) if args.out else root / "docs/benchmarks-planning.md"
    # Sections measured by hand (before/after figures of one change) follow
    # this marker and are kept as they are.
    if out.exists() and KEPT_MARKER in out.read_text():
        L.append(out.read_text()[out.read_text().index(KEPT_MARKER):].rstrip("\n") + "\n")
    out.write_text("\n".join(L))
    log(f"wrote {out}")


KEPT_MARKER = "<!-- kept by planning_peers.py: hand-measured sections below -->"


def per_map_lines(asr: AstarResult) -> list[str]:
    lines = []
    for fam, m in asr.maps:
        cells = []
        n = 0
        for name in ("mmpipe", "tcod", "nano-astar"):
            st = asr.peers.get(name)
            v = st.by_map.get(m) if st is not None else None
            if v:
                n = len(v)
            cells.append(fmt_ms(statistics.median(v), 2) if v else "—")
        lines.append(f"| {m} | {n} | " + " | ".join(cells) + " |")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--root", type=Path, required=True)
    ap.add_argument("--mmpipe", required=True, help="the mmpipe binary")
    ap.add_argument("--imageproc", default="", help="the imageproc peer binary")
    ap.add_argument("--imageproc-version", default="")
    ap.add_argument("--maps", default="", help="the Moving AI maps folder (with index.csv)")
    ap.add_argument("--repeat", type=int, default=15, help="runs of each landmap timing")
    ap.add_argument("--frames", type=int, default=200, help="frames in the sequence")
    ap.add_argument("--fps-runs", type=int, default=5, help="sequences timed per thread count")
    ap.add_argument("--per-map", type=int, default=200, help="A* problems per map")
    ap.add_argument("--criterion", action="store_true", help="also run the criterion bench frame/640x480")
    ap.add_argument("--only", default="landmap,frame,astar", help="comma-separated parts to run")
    ap.add_argument("--command", default="dev/bench/planning-peers.sh")
    ap.add_argument("--out", default="")
    args = ap.parse_args()
    root = args.root.resolve()
    args.maps = args.maps or str(root.parent / "shared/data/maps")
    try:
        args.maps_display = os.path.relpath(args.maps, root)
    except ValueError:
        args.maps_display = args.maps
    data = root / "target/bench-planning"
    data.mkdir(parents=True, exist_ok=True)
    parts = set(args.only.split(","))
    cores = os.cpu_count() or 1
    threads = sorted({1, cores})
    started = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M")
    t0 = time.time()
    load_before = os.getloadavg()
    log(f"load average {load_before[0]:.2f} on {cores} cores")
    if load_before[0] >= 1.0:
        log("the machine is busy (load average >= 1): these figures are not fit to publish")
    lm = bench_landmap(args, data, threads) if "landmap" in parts else None
    fr = bench_frames(args, root, data, threads) if "frame" in parts else None
    asr = bench_astar(args, data) if "astar" in parts else None
    load_after = os.getloadavg()
    write_report(args, root, lm, fr, asr, threads, (load_before, load_after), started, time.time() - t0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
