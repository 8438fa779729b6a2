"""Shared fixtures of the Python package's tests.

The tests compare the package with the `mmpipe` command on the same inputs,
and load the test plugins of `tests/plugins`; both are built by the Rust
test suite, which the README's test command (`python3 dev/test.py`) runs
first. MMPIPE_BIN and MMPIPE_TEST_PLUGINS point elsewhere.
"""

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
