"""Neighbourhood operators on chunked dask arrays, exact for any chunking.

``mmpipe.dask.apply("erode", array, se="disk:5")`` runs the operator on each
chunk with :func:`dask.array.map_overlap`, each chunk extended by the exact
halo the operator needs (from its structuring element or kernel radius), and
keeps only the chunk's own pixels. At the true edges of the image nothing is
padded (``boundary="none"``): the operator applies its own border rule
there, on the real edge pixels, as it does on the whole image. So every
output pixel is computed from the same input pixels, in the same order, as
when the whole image is processed at once: the result is bit-identical, for
any chunking. Chunks smaller than the halo are merged with their neighbours
first (dask cannot overlap by more than a chunk).

``apply_chain([("gaussian", {"sigma": 2}), ("erode", {"se": "disk:3"})], a)``
runs several local operators per chunk with the sum of their halos.

Operators whose output pixels depend on the whole image (distance
transform, delta_p, land map, the planners, Otsu's threshold, range
normalisation) are refused with the reason: rechunk to a single block
(``array.rechunk(-1)``) and call :mod:`mmpipe.ops` on it instead.
"""

from __future__ import annotations

import json
from typing import Any, Dict, Iterable, List, Sequence, Tuple

import numpy as np

from . import _native
from . import ops as _ops

#: Why each global operator cannot run per chunk.
GLOBAL = {
    "distance_transform": "the distance at a pixel depends on the nearest feature anywhere in the image",
    "delta_p": "it is one number over the whole image (its distances are global too)",
    "landmap": "the land map propagates from every obstacle across the whole image",
    "astar": "a path depends on the whole map",
    "weighted_planner": "a path depends on the whole map",
    "hill_climb": "a path depends on the whole map",
    "render_3d": "it draws the whole land map into one picture",
    "render_path": "it draws a whole path",
    "warp_perspective": "an output pixel may come from anywhere in the input",
    "symbol_map": "its threshold is a fraction of the largest gradient of the whole image",
    "binarize_symbols": "it reads the whole-image threshold of the symbol map",
    "reconstruct": "a value can propagate from the marker across the whole mask",
    "fill_holes": "whether a region is a hole depends on its connection to the image border",
    "hysteresis": "a weak pixel is kept through a chain of pixels that may cross the whole image",
    "h_maxima": "the height of a maximum depends on paths across the whole image",
    "h_minima": "the depth of a minimum depends on paths across the whole image",
    "thin": "a pixel survives or not after as many passes as the object is thick",
    "skeletonize": "a pixel survives or not after as many passes as the object is thick",
    "canny": "its hysteresis keeps a weak edge through a chain that may cross the whole image",
}


def _se_radius(se: Any) -> Tuple[int, int]:
    """(rows, columns) reached by a structuring element from its centre,
    read by the plugin API's own parser."""
    text = se if isinstance(se, str) else np.asarray(se).tolist()
    height, width = _native.se_extent(json.dumps(text))
    return height // 2, width // 2


def _default(op: str, name: str) -> Any:
    for p in _ops._schemas[op].params:
        if p.name == name:
            return p.default
    raise KeyError(name)


def halo(op: str, params: Dict[str, Any]) -> Tuple[int, int]:
    """The halo (rows, columns) one call of `op` with `params` needs: the
    farthest input pixel any output pixel reads, from its centre."""
    if op in GLOBAL:
        raise ValueError(
            f"`{op}` cannot run chunk by chunk: {GLOBAL[op]}. Rechunk to one block "
            f"(array.rechunk(-1)) and call mmpipe.ops.{op} on it"
        )
    get = lambda name: params.get(name, _default(op, name))  # noqa: E731
    if op in ("erode", "dilate", "gradient", "laplacian"):
        return _se_radius(get("se"))
    if op in ("opening", "closing", "tophat", "blackhat"):
        # An erosion then a dilation (or the reverse): twice the reach.
        ry, rx = _se_radius(get("se"))
        return 2 * ry, 2 * rx
    if op == "gaussian":
        r = int(np.floor(float(get("truncate")) * float(get("sigma")) + 0.5))
        return r, r
    if op == "variance":
        r = int(get("size")) // 2
        return r, r
    if op == "boundary":
        # A mask pixel with a background neighbour (4- or 8-connected).
        return 1, 1
    if op == "sobel":
        return 1, 1
    if op == "zero_crossings":
        t = get("threshold")
        if isinstance(t, dict) and "absolute" in t:
            return 1, 1
        raise ValueError(
            "`zero_crossings` with a threshold relative to the image cannot run chunk by chunk: MGT comes "
            "from the whole gradient. Give { absolute = v }, or rechunk to one block"
        )
    if op == "invert":
        return 0, 0
    if op == "threshold":
        t = get("threshold")
        if isinstance(t, dict) and "value" in t:
            return 0, 0
        raise ValueError(
            "`threshold` with Otsu's method cannot run chunk by chunk: the threshold comes from the "
            "histogram of the whole image. Give a fixed one (threshold={'value': t}), or rechunk to one block"
        )
    raise ValueError(
        f"mmpipe.dask does not know the halo of `{op}`: it runs only the shipped neighbourhood and "
        "pointwise operators (erode, dilate, opening, closing, tophat, blackhat, gradient, laplacian, "
        "gaussian, variance, boundary, sobel, invert, threshold with a fixed value)"
    )


def _merged_chunks(chunks: Sequence[int], minimum: int) -> Tuple[int, ...]:
    """Chunk sizes with every chunk at least `minimum` (neighbours merged)."""
    if minimum <= 0:
        return tuple(chunks)
    out: List[int] = []
    for c in chunks:
        if out and out[-1] < minimum:
            out[-1] += c
        else:
            out.append(c)
    if len(out) > 1 and out[-1] < minimum:
        last = out.pop()
        out[-1] += last
    return tuple(out)


def _check_single(op: str) -> None:
    schema = _ops._schemas.get(op)
    if schema is None:
        raise ValueError(f"unknown operator {op!r}")
    # The chunked array goes to the first port; every other must be optional.
    others_needed = [p for p in schema.inputs[1:] if not p.optional]
    if not schema.inputs or others_needed or not any(o.kind == "image" for o in schema.outputs):
        raise ValueError(f"mmpipe.dask runs operators of one image input and an image output; `{op}` is not one")


def apply_chain(steps: Iterable[Tuple[str, Dict[str, Any]]], array, threads: int = 1, dtype=None):
    """Runs `steps` ((operator, parameters) pairs, each reading the previous
    one's image) on every chunk of the 2-D dask `array`, with the sum of
    their halos; returns a lazy dask array, bit-identical to the steps run
    on the whole image. `threads` are the worker threads of each chunk's
    calls (1 by default: dask already runs chunks in parallel)."""
    import dask.array as da

    steps = [(op, dict(params)) for op, params in steps]
    if not steps:
        raise ValueError("apply_chain needs at least one step")
    if array.ndim != 2:
        raise ValueError(f"mmpipe.dask takes a 2-D array, got {array.ndim} dimensions")
    depth_y = depth_x = 0
    for op, params in steps:
        ry, rx = halo(op, params)  # refuses the global operators, saying why
        _check_single(op)
        depth_y += ry
        depth_x += rx
    functions = [(getattr(_ops, op), params) for op, params in steps]

    def run(block: np.ndarray) -> np.ndarray:
        out = block
        for function, params in functions:
            result = function(out, threads=threads, **params)
            out = result[0] if isinstance(result, tuple) else result
        return out

    if dtype is None:
        probe = run(np.zeros((1, 1), dtype=array.dtype))
        dtype = probe.dtype
    # Each chunk at least as wide as the halo on each axis, so that the
    # overlap can come from the neighbouring chunk alone.
    chunks = (
        _merged_chunks(array.chunks[0], depth_y),
        _merged_chunks(array.chunks[1], depth_x),
    )
    if chunks != array.chunks:
        array = array.rechunk(chunks)
    return da.map_overlap(
        run,
        array,
        depth={0: depth_y, 1: depth_x},
        boundary="none",
        trim=True,
        dtype=dtype,
        meta=np.empty((0, 0), dtype=dtype),
    )


def apply(op: str, array, threads: int = 1, **params):
    """Runs one operator on every chunk of the 2-D dask `array` with its
    exact halo (see the module docs); returns a lazy dask array."""
    return apply_chain([(op, params)], array, threads=threads)
