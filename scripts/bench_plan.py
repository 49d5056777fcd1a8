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
"""

from __future__ import annotations

import argparse
import sqlite3
import sys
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
    args = parser.parse_args()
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


if __name__ == "__main__":
    main()
