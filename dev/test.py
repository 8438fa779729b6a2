#!/usr/bin/env python3
"""The whole test suite, as the README's test command runs it.

Runs `cargo test --workspace` (extra arguments are passed on to it), then
sums up, once and at the end where it cannot be missed, which tests checked
nothing because data that lives beside the repository (`../shared`) is
missing. Each such test also says so as it runs (on standard error, which
the test harness does not capture); the summary collects those lines from
the file named by MMPIPE_MISSING_DATA_LOG, which this script sets.

Exit status: that of the first step that failed, else 0.
"""

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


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


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="mmpipe-test-") as tmp:
        log = Path(tmp) / "missing-data.log"
        env = dict(os.environ, MMPIPE_MISSING_DATA_LOG=str(log))
        steps = [["cargo", "test", "--workspace", *sys.argv[1:]]]
        status = 0
        for step in steps:
            print("+ " + " ".join(step), file=sys.stderr, flush=True)
            code = subprocess.call(step, cwd=ROOT, env=env)
            if code != 0 and status == 0:
                status = code
        summary = missing_data_summary(log)
        if summary:
            print(summary, file=sys.stderr)
        return status


if __name__ == "__main__":
    sys.exit(main())
