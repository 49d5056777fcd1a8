#!/usr/bin/env python3
"""Each bundled setup's example (`bimanual robots list`) planned as a user runs it: the first
run on an empty cache (a fresh XDG_CACHE_HOME: its maps and grasps are built), then a later
run on that cache. Prints each run's wall time and exit status; the cache is removed
afterwards. The first runs take minutes each (PR2, TALOS and TIAGo's maps about 20).

Usage: python scripts/bench_examples.py [--setups two_pandas,baxter]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bimanual.kinematics.robots import robot_setup, setup_names  # noqa: E402


def example_command(name: str) -> list[str]:
    """The `bimanual plan` command of a setup's example."""
    example = robot_setup(name).describe()["example"]
    command = [sys.executable, "-m", "bimanual.cli", "plan", "--setup", name, "--object", example["object"]]
    return command + (["--object-pose", example["object_pose"]] if "object_pose" in example else [])


def timed(command: list[str], cache: str) -> tuple[float, int, str]:
    """Wall seconds, exit status and the last line printed."""
    start = time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "XDG_CACHE_HOME": cache})
    lines = (result.stdout.strip() or result.stderr.strip()).splitlines()
    return time.perf_counter() - start, result.returncode, lines[-1] if lines else ""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--setups", default=",".join(setup_names()), help="comma-separated (default: all bundled)")
    args = parser.parse_args()
    for name in args.setups.split(","):
        command = example_command(name)
        cache = tempfile.mkdtemp(prefix="bench-examples-")
        try:
            first = timed(command, cache)
            later = timed(command, cache)
        finally:
            shutil.rmtree(cache, ignore_errors=True)
        print(f"{name}: {' '.join(command[4:])}")
        for label, (seconds, status, last) in (("first run, empty cache", first), ("later run", later)):
            print(f"  {label:23s} {seconds:8.1f} s  exit {status}  {last}")


if __name__ == "__main__":
    main()
