#!/usr/bin/env python3
"""`bimanual plan` step by step: Baxter (its own grippers) and two Pandas, the tape reel and the
cookie box, 200 grasps per hand (up to 40,000 pairs), the default maps already built.

Per case: the pairs in and out of every step and its seconds, the whole plan's seconds (maps
loaded and prepared for fusion inside it, as a user's `bimanual plan` pays), and the pair
filter's pairs per second. Targets (the planner issue): the whole plan <= 10 s with
constrained fusion, the FCL pair filter >= 20,000 pairs/s; Sundaram et al. give no pipeline
time. The grasps are built once into --db (not timed); the stored pairs are dropped before
each plan so the pair filter is measured. Two object poses: resting on the table in front
(the default), and lifted 0.25 m above that (held for a manipulation).

Usage: python scripts/bench_plan.py [--db bench_plan.db] [--grasps 200] [--fusion constrained]

The quick start (the cold-start issue), ``--quick-start [--baseline REV]``: the README's
``bimanual plan --setup two_pandas --object cookie_box``, each run a fresh process, as a new
user meets it: on an empty cache folder and an empty numba cache (a fresh install compiles the
kernels), then the second run and a third (warm), then ``--fusion unconstrained`` twice on
that cache (the second's ranking step: seconds and pairs; the first compiles its kernels). Targets: first <= 120 s, later <= 5 s, the
unconstrained ranking <= 5 s for 2,500 pairs. With ``--baseline REV`` the same runs of the
code at git revision REV (a worktree of this repository, in this Python), side by side.
"""

from __future__ import annotations

import argparse
import json
import os
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bimanual.geometry.objects import catalogue_object  # noqa: E402
from bimanual.kinematics.robots import robot_setup  # noqa: E402
from bimanual.planning.hands import arm_hand  # noqa: E402
from bimanual.planning.pipeline import PlanRequest, plan  # noqa: E402
from bimanual.planning.shared import NoPlanError  # noqa: E402
from bimanual.planning.scene import Table, resting_pose  # noqa: E402
from bimanual.progress import Progress  # noqa: E402
from bimanual.reachability.defaults import default_map  # noqa: E402
from bimanual.synthesis.build import build_grasps  # noqa: E402

CASES = (("baxter", "tape_reel"), ("baxter", "cookie_box"), ("two_pandas", "tape_reel"), ("two_pandas", "cookie_box"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--db", default="bench_plan.db")
    parser.add_argument("--grasps", type=int, default=200)
    parser.add_argument("--fusion", choices=("constrained", "unconstrained"), default="constrained")
    parser.add_argument("--quick-start", action="store_true", help="the README's plan cold, second, warm and "
                        "with unconstrained fusion, each in a fresh process (see above)")
    parser.add_argument("--baseline", metavar="REV", help="with --quick-start: also the code at git revision REV")
    args = parser.parse_args()
    if args.quick_start:
        quick_start(args.baseline)
        return
    for setup_name, object_name in CASES:             # not timed: the maps and the grasps
        setup = robot_setup(setup_name)
        for arm in ("left", "right"):
            default_map(setup_name, arm)
            hand = arm_hand(setup, arm).hand.spec.name
            with Progress(args.grasps, f"{hand} on {object_name}") as bar:
                build_grasps(hand, object_name, args.db, args.grasps, progress=bar)
    for setup_name, object_name in CASES:
        setup = robot_setup(setup_name)
        resting = resting_pose(Table.of(setup), catalogue_object(object_name).mesh)
        lifted = resting.copy()
        lifted[2, 3] += 0.25
        for label, pose in (("on the table", resting), ("lifted 0.25 m", lifted)):
            with sqlite3.connect(args.db) as connection:
                connection.execute("DELETE FROM pairs")
            start = time.perf_counter()
            try:
                document, outcome = plan(PlanRequest(setup_name, object_name, pose, args.db, grasps=args.grasps,
                                                     fusion=args.fusion)).to_json(), "plan found"
            except NoPlanError as error:
                document, outcome = error.document.to_json(), f"no plan: {error}"
            seconds = time.perf_counter() - start
            print(f"\n{setup_name}, {object_name}, {label}: {seconds:.2f} s in all (target 10 s); {outcome}")
            for step in document["steps"]:
                print(f"   {step['step']:15}{step['in']:8} ->{step['out']:8}   {step['seconds']:7.3f} s")
            if not document["steps"]:                    # stopped before the pairs (a hand without grasps)
                continue
            pairs = document["steps"][0]
            print(f"   pair filter: {pairs['in'] / max(pairs['seconds'], 1e-9):,.0f} pairs/s (target 20,000)")
            if document["plan"]:
                chosen = document["plan"]
                print(f"   plan: grasps {chosen['left']['grasp']}/{chosen['right']['grasp']}, Q-alpha "
                      f"{chosen['q_alpha']:.1f} N (required {document['required']:.1f} N), R^v {chosen['r_v']:.3f} m^3")
            other = seconds - sum(step["seconds"] for step in document["steps"])
            print(f"   outside the steps (models, grasps read, hands placed): {other:.2f} s")


QUICK_START = ["plan", "--setup", "two_pandas", "--object", "cookie_box"]
# `bimanual` from the code on PYTHONPATH, its data (maps/defaults.json, ...) from beside it: an
# editable install's finder, which would serve this checkout's data folders, is left out
BOOTSTRAP = ("import sys; sys.meta_path[:] = [f for f in sys.meta_path if 'Editable' not in "
             "getattr(f, '__name__', type(f).__name__)]; from bimanual.cli import main; sys.exit(main())")
ROOT = Path(__file__).resolve().parents[1]


def quick_start(baseline: str | None) -> None:
    """The quick start's plan cold, second and warm, and its unconstrained ranking: this
    checkout's and (given) the baseline revision's, side by side."""
    rows = {"this checkout": quick_start_runs(ROOT)}
    if baseline:
        with tempfile.TemporaryDirectory(prefix="bench-baseline-") as folder:
            tree = Path(folder) / "tree"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), baseline], check=True,
                           capture_output=True)
            try:
                rows[baseline] = quick_start_runs(tree)
            finally:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], check=True)
    print("\nthe quick start's plan (s; each a fresh process; first: empty cache and numba cache)")
    print(f"{'code':16}{'first':>9}{'second':>9}{'warm':>9}   unconstrained ranking")
    for code, row in rows.items():
        print(f"{code:16}{row['first']:9.1f}{row['second']:9.1f}{row['warm']:9.1f}   {row['ranking']:.2f} s for "
              f"{row['pairs']:,} pairs ({1000 * row['ranking'] / max(row['pairs'], 1):.2f} ms a pair: "
              f"{2500 * row['ranking'] / max(row['pairs'], 1):.1f} s for 2,500)")
    print("targets: first <= 120 s, second and later <= 5 s, unconstrained ranking <= 5 s for 2,500 pairs")


def quick_start_runs(code: Path) -> dict:
    """Wall seconds of the quick start's plan with the package at ``code`` on its own empty
    caches: first, second, warm; and the ranking step of --fusion unconstrained after them."""
    with tempfile.TemporaryDirectory(prefix="bench-quick-start-") as folder:
        environment = {**os.environ, "XDG_CACHE_HOME": f"{folder}/cache", "NUMBA_CACHE_DIR": f"{folder}/numba",
                       "PYTHONPATH": str(code)}              # run in the cache folder: not this checkout's
        os.makedirs(environment["XDG_CACHE_HOME"])
        seconds = {}
        for run in ("first", "second", "warm"):
            seconds[run] = timed_plan(environment, QUICK_START, f"{code.name}: {run} run")[0]
        for run in ("compiling its kernels", "warm"):
            _, document = timed_plan(environment, [*QUICK_START, "--fusion", "unconstrained", "--json"],
                                     f"{code.name}: unconstrained, {run}")
        ranking = next(step for step in document["steps"] if step["step"] == "ranking")
    return {**seconds, "ranking": ranking["seconds"], "pairs": ranking["in"]}


def timed_plan(environment: dict, arguments: list, label: str) -> tuple[float, dict | None]:
    """(wall seconds, the JSON document when --json) of one `bimanual` command in a fresh process."""
    command = [sys.executable, "-c", BOOTSTRAP, *arguments]
    started = time.perf_counter()
    done = subprocess.run(command, env=environment, capture_output=True, text=True, cwd=environment["XDG_CACHE_HOME"])
    seconds = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"{label} failed ({done.returncode}): {done.stderr.strip()[-400:]}")
    print(f"{label}: {seconds:.1f} s", flush=True)
    return seconds, json.loads(done.stdout) if "--json" in arguments else None


if __name__ == "__main__":
    main()
