#!/usr/bin/env python3
"""The whole test suite, as the README's test command runs it.

Runs `cargo test --workspace` (extra arguments are passed on to it), then
the Python package's tests (`python/tests`, pytest) in a virtual
environment it creates under `target/python-env` with only what they need
from the package registry (maturin, numpy, pytest, dask, distributed),
then sums up, once and at the end where it cannot be missed, which tests
checked nothing because data that lives beside the repository (`../shared`)
is missing. Each such test also says so as it runs (on standard error, which
the test harness does not capture); the summary collects those lines from
the file named by MMPIPE_MISSING_DATA_LOG, which this script sets.

MMPIPE_SKIP_PYTHON=1 leaves the Python part out (it says so at the end).

Exit status: that of the first step that failed, else 0.
"""

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET = ROOT / "target"
#: The test environment: created once, reused by later runs.
PYTHON_ENV = TARGET / "python-env"
#: What the Python tests need from the package registry, and nothing else.
PYTHON_NEEDS = ["maturin>=1.5,<2", "numpy>=1.21", "pytest>=7", "dask[array]>=2023.1", "distributed>=2023.1"]


def missing_data_summary(log: Path) -> str:
    """The end-of-run banner, or "" when every test had its data."""
    if not log.exists():
        return ""
    entries = sorted({tuple(line.split("\t", 1)) for line in log.read_text().splitlines() if "\t" in line})
    if not entries:
        return ""
    folders = sorted({path for _, path in entries})
    rule = "!" * 72
    lines = [
        "",
        rule,
        f"WARNING: {len(entries)} test(s) checked NOTHING: their data is missing.",
        "Missing: " + ", ".join(folders),
        "(the oracle fixtures and real data beside the repository, in ../shared;",
        " every other test ran and checked as usual)",
    ]
    lines += [f"  - {test}" for test, _ in entries]
    lines += [rule, ""]
    return "\n".join(lines)


def env_python() -> Path:
    return PYTHON_ENV / ("Scripts" if os.name == "nt" else "bin") / "python"


def python_steps(env: dict) -> list:
    """The Python part: create the environment (once), build the extension
    into it, run pytest. The extension builds in its own target folder
    (`target/python`), never beside the command's plugins in
    `target/debug`, where the command would take it for a plugin."""
    python = str(env_python())
    steps = []
    if not env_python().exists():
        steps.append(([sys.executable, "-m", "venv", str(PYTHON_ENV)], ROOT))
        steps.append(([python, "-m", "pip", "install", "--quiet", "--disable-pip-version-check", *PYTHON_NEEDS], ROOT))
    steps.append(([python, "-m", "maturin", "develop", "--quiet", "--skip-install"], ROOT / "python"))
    steps.append(([python, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests"], ROOT / "python"))
    env.update(
        VIRTUAL_ENV=str(PYTHON_ENV),
        CARGO_TARGET_DIR=str(TARGET / "python"),
        MMPIPE_BIN=str(TARGET / "debug" / "mmpipe"),
        MMPIPE_TEST_PLUGINS=str(TARGET / "test-plugins" / "debug"),
    )
    return steps


def run(steps, env) -> int:
    status = 0
    for step, cwd in steps:
        print("+ " + " ".join(step), file=sys.stderr, flush=True)
        code = subprocess.call(step, cwd=cwd, env=env)
        if code != 0:
            status = code
            break
    return status


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="mmpipe-test-") as tmp:
        log = Path(tmp) / "missing-data.log"
        env = dict(os.environ, MMPIPE_MISSING_DATA_LOG=str(log))
        status = run([(["cargo", "test", "--workspace", *sys.argv[1:]], ROOT)], env)
        python_note = ""
        if os.environ.get("MMPIPE_SKIP_PYTHON") == "1":
            python_note = "NOTE: the Python package's tests did not run (MMPIPE_SKIP_PYTHON=1)."
        elif status == 0:
            started = time.monotonic()
            py_env = dict(env)
            code = run(python_steps(py_env), py_env)
            python_note = f"The Python part took {time.monotonic() - started:.0f} s."
            status = status or code
        summary = missing_data_summary(log)
        if summary:
            print(summary, file=sys.stderr)
        if python_note:
            print(python_note, file=sys.stderr)
        return status


if __name__ == "__main__":
    sys.exit(main())
