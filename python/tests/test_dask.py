"""mmpipe.dask: chunk by chunk with the exact halo, bit-identical to the
whole image, for any chunking; global operators refused; a LocalCluster."""

import numpy as np
import pytest

da = pytest.importorskip("dask.array")

import mmpipe  # noqa: E402
import mmpipe.dask as mdask  # noqa: E402
from conftest import blobs, noise, same_bits  # noqa: E402

CASES = [
    ("erode", np.uint8, {"se": "disk:7"}),
    ("dilate", np.uint16, {"se": "rect:11x3"}),
    ("opening", np.float32, {"se": "square:5"}),
    ("closing", np.uint8, {"se": "cross:9"}),
    ("tophat", np.uint8, {"se": "disk:4"}),
    ("blackhat", np.float32, {"se": "disk:3"}),
    ("gradient", np.uint8, {"se": "square:3"}),
    ("laplacian", np.float32, {"se": "disk:2"}),
    ("gaussian", np.uint8, {"sigma": 2.5}),
    ("gaussian", np.float32, {"sigma": 1.7, "border": "reflect"}),
    ("gaussian", np.uint16, {"sigma": 3.0, "border": "constant", "cval": 7.0, "output": "grayf32"}),
    ("variance", np.float32, {"size": 7}),
    ("invert", np.uint8, {}),
    ("threshold", np.float32, {"threshold": {"value": 120.0}}),
    ("sobel", np.uint8, {}),
    ("sobel", np.float32, {"output": "direction"}),
]

# Odd sizes, chunks of one row, chunks smaller than the halo.
CHUNKINGS = [(37, 23), (5, 3), (1, 157), (203, 1), (64, 64), (100, 9)]


@pytest.mark.parametrize("op,dtype,params", CASES, ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
def test_chunked_results_are_bit_identical_to_the_whole_image(op, dtype, params):
    img = noise((203, 157), dtype, seed=11)
    whole = getattr(mmpipe.ops, op)(img, **params)
    if isinstance(whole, tuple):
        whole = whole[0]
    for chunks in CHUNKINGS:
        got = mdask.apply(op, da.from_array(img, chunks=chunks), **params).compute(scheduler="synchronous")
        assert same_bits(got, whole), f"{op} with chunks {chunks}"


def test_a_large_se_on_small_chunks():
    img = blobs((120, 90), seed=8)
    whole = mmpipe.ops.closing(img, se="disk:25")
    got = mdask.apply("closing", da.from_array(img, chunks=(7, 11)), se="disk:25").compute(scheduler="threads")
    assert same_bits(got, whole)


def test_a_chain_runs_per_chunk_with_the_sum_of_the_halos():
    img = noise((150, 130), np.uint8, seed=2)
    steps = [("gaussian", {"sigma": 1.5, "output": "grayf32"}), ("erode", {"se": "disk:4"}), ("gradient", {"se": "square:5"})]
    whole = img
    for op, params in steps:
        whole = getattr(mmpipe.ops, op)(whole, **params)
    got = mdask.apply_chain(steps, da.from_array(img, chunks=(31, 17))).compute(scheduler="synchronous")
    assert same_bits(got, whole)


def test_halos_come_from_the_se_and_kernel():
    assert mdask.halo("erode", {"se": "rect:7x3"}) == (1, 3)
    assert mdask.halo("opening", {"se": "disk:4"}) == (8, 8)
    assert mdask.halo("gaussian", {"sigma": 2.0}) == (6, 6)
    assert mdask.halo("gaussian", {"sigma": 1.0, "truncate": 4.0}) == (4, 4)
    assert mdask.halo("variance", {}) == (1, 1)
    assert mdask.halo("erode", {"se": [[0, 1, 0], [1, 1, 1], [0, 1, 0]]}) == (1, 1)


@pytest.mark.parametrize("op", ["distance_transform", "landmap", "delta_p", "weighted_planner", "fill_holes", "h_maxima", "canny", "thin"])
def test_global_operators_are_refused_with_what_to_do(op):
    with pytest.raises(ValueError, match=r"cannot run chunk by chunk: .*Rechunk to one block"):
        mdask.apply(op, da.zeros((10, 10), dtype=np.uint8, chunks=5))


def test_otsu_is_refused_and_a_fixed_threshold_is_not():
    with pytest.raises(ValueError, match="Otsu"):
        mdask.apply("threshold", da.zeros((10, 10), dtype=np.uint8, chunks=5))
    out = mdask.apply("threshold", da.zeros((10, 10), dtype=np.uint8, chunks=5), threshold={"value": 0})
    assert out.compute().sum() == 0


def test_on_a_local_cluster_of_two_worker_processes():
    distributed = pytest.importorskip("distributed")
    img = noise((300, 280), np.uint8, seed=5)
    whole = mmpipe.ops.opening(mmpipe.ops.gaussian(img, sigma=2.0), se="disk:5")
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            steps = [("gaussian", {"sigma": 2.0}), ("opening", {"se": "disk:5"})]
            got = mdask.apply_chain(steps, da.from_array(img, chunks=(71, 53))).compute()
            workers = client.run(lambda: __import__("os").getpid())
    assert len(set(workers.values())) == 2
    assert same_bits(got, whole)
