"""Shared fixtures of the Python package's tests.

The tests compare the package with the `mmpipe` command on the same inputs,
and load the test plugins of `tests/plugins`; both are built by the Rust
test suite, which the README's test command (`python3 dev/test.py`) runs
first. MMPIPE_BIN and MMPIPE_TEST_PLUGINS point elsewhere.
"""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def mmpipe_bin() -> Path:
    path = Path(os.environ.get("MMPIPE_BIN", ROOT / "target" / "debug" / "mmpipe"))
    if not path.is_file():
        pytest.fail(f"{path} is missing: build the command first (cargo build), or set MMPIPE_BIN")
    return path


@pytest.fixture(scope="session")
def test_plugins() -> Path:
    path = Path(os.environ.get("MMPIPE_TEST_PLUGINS", ROOT / "target" / "test-plugins" / "debug"))
    if not (path / "libpanicky.so").is_file():
        pytest.fail(
            f"the test plugins are not built in {path}: run the Rust tests first "
            "(cargo test builds tests/plugins), or set MMPIPE_TEST_PLUGINS"
        )
    return path


@pytest.fixture
def cli(mmpipe_bin, tmp_path):
    """Runs `mmpipe ARGS`; returns the completed process (checked)."""

    def run(*args):
        done = subprocess.run(
            [str(mmpipe_bin), *map(str, args)],
            capture_output=True,
            text=True,
            cwd=ROOT,
            env=dict(os.environ, NO_COLOR="1"),
        )
        assert done.returncode == 0, done.stderr
        return done

    return run


def noise(shape, dtype, seed=7):
    """A reproducible image of `dtype` over its useful range."""
    rng = np.random.default_rng(seed)
    if np.dtype(dtype) == np.uint8:
        return rng.integers(0, 256, shape, dtype=np.uint8)
    if np.dtype(dtype) == np.uint16:
        return rng.integers(0, 65536, shape, dtype=np.uint16)
    return (rng.random(shape) * 255).astype(dtype)


def blobs(shape=(61, 53), seed=3):
    """A binary gray8 image of a few blobs (0 / 255)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    img = np.zeros(shape, np.uint8)
    for _ in range(6):
        cy, cx, r = rng.integers(0, shape[0]), rng.integers(0, shape[1]), rng.integers(3, 12)
        img[(yy - cy) ** 2 + (xx - cx) ** 2 <= r * r] = 255
    return img


def same_bits(a, b):
    """The same dtype, shape and bytes (NaN payloads included)."""
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a.view(np.uint8), b.view(np.uint8))


def cli_value(value):
    """A Python parameter value as `mmpipe apply --param` reads it (TOML)."""
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {cli_value(v)}" for k, v in value.items()) + " }"
    if isinstance(value, str):
        return value
    return json.dumps(value)


def cli_apply(cli, folder, op, inputs, params, out_port="image", json_out=False):
    """`mmpipe apply OP` on `inputs` (port -> array, saved as .npy files in
    `folder`) with `params`: the image output `out_port` as an array, or with
    `json_out` the non-image outputs as parsed JSON."""
    args = ["apply", op]
    for port, array in inputs.items():
        np.save(folder / f"in-{port}.npy", array)
        args += ["--in", f"{port}={folder / f'in-{port}.npy'}"]
    for name, value in params.items():
        args += ["--param", f"{name}={cli_value(value)}"]
    if json_out:
        return json.loads(cli(*args, "--json").stdout)
    cli(*args, "--out", f"{out_port}={folder / 'out.npy'}")
    return np.load(folder / "out.npy")
