#!/usr/bin/env python3
"""What a user waits for when a grasp database is built: milliseconds per force-closure grasp.

1. Through the build path (`build_grasps`, what `bimanual grasps build` runs), into a fresh
   database: wall milliseconds per force-closure grasp on one core and on all cores, the
   yield (force-closure grasps per hypothesis), for the Panda gripper on the cookie box and
   the Allegro hand on the coffee mug (targets of the grasp-database issue: <= 50 ms and
   <= 150 ms per force-closure grasp on one core).
2. Where the time goes, on one core over the first --hypotheses of the enumeration (profiled
   with cProfile, so the split is of the real functions): closure (FCL), the force-closure
   test (epsilon of GWS_S), the other metrics, and the two wrench-space epsilons in newtons
   (GWS_F, GWS_U); each as a share of the time and in ms per force-closure grasp.

Usage: python scripts/bench_synthesis.py [--grasps 20] [--hypotheses 300]
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bimanual.kinematics.hands import hand_model  # noqa: E402
from bimanual.synthesis.approach import ApproachParameters, HypothesisSet  # noqa: E402
from bimanual.synthesis.build import build_grasps, resolve_object  # noqa: E402
from bimanual.synthesis.grasps import open_hand_area, synthesize  # noqa: E402

CASES = (("panda_gripper", "cookie_box", 50.0), ("allegro_right", "coffee_mug", 150.0))
PARTS = (("closure", "close_hand"), ("force-closure test", "unit_epsilon_s"),
         ("metrics", "contact_set_metrics"), ("Q_C3", "q_c3"), ("Q_D2", "q_d2"),
         ("realizable forces", "contact_force_limits"))


def built(hand: str, object_name: str, count: int, workers: int) -> tuple[float, dict]:
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        summary = build_grasps(hand, object_name, str(Path(folder) / "g.db"), count, workers=workers)
        return time.perf_counter() - start, summary


def split(hand_name: str, object_name: str, hypotheses: int) -> tuple[dict, int, float]:
    """{part: seconds}, force-closure grasps and total seconds over the first hypotheses."""
    hand, target = hand_model(hand_name), resolve_object(object_name)
    body, area = target.collision_body(), open_hand_area(hand)
    enumeration = HypothesisSet(target.mesh, hand.spec, ApproachParameters(), 0)
    synthesize(hand, target, body, enumeration[0], area)              # warm caches (rtree, samples)
    profile = cProfile.Profile()
    start = time.perf_counter()
    profile.enable()
    grasps = [synthesize(hand, target, body, enumeration[k], area) for k in range(hypotheses)]
    profile.disable()
    total = time.perf_counter() - start
    stats = pstats.Stats(profile).stats
    seconds = {label: sum(entry[3] for (_, _, function), entry in stats.items() if function == name)
               for label, name in PARTS}
    # the two epsilons in newtons: epsilon_incremental called from evaluate_grasp directly
    seconds["epsilon_F_N, epsilon_U_N"] = sum(
        caller_entry[3] for (_, _, function), entry in stats.items() if function == "epsilon_incremental"
        for (_, _, caller), caller_entry in entry[4].items() if caller == "evaluate_grasp")
    return seconds, sum(bool(g is not None and g.force_closure) for g in grasps), total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grasps", type=int, default=20, help="force-closure grasps per build")
    parser.add_argument("--hypotheses", type=int, default=300, help="hypotheses profiled per hand")
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    print("1. Through build_grasps, a fresh database each")
    for hand, object_name, target in CASES:
        for workers in (1, cores):
            seconds, summary = built(hand, object_name, args.grasps, workers)
            per_grasp = seconds / max(summary["force_closure"], 1) * 1e3
            note = f" (target {target:.0f} ms: {per_grasp / target:.1f} x)" if workers == 1 else ""
            print(f"   {hand} on {object_name}, {workers} worker(s): {summary['force_closure']} force-closure grasps "
                  f"from {summary['hypotheses']} hypotheses (yield {summary['force_closure'] / summary['hypotheses']:.3f}) "
                  f"in {seconds:.1f} s: {per_grasp:.0f} ms per force-closure grasp{note}")
    print(f"\n2. Where the time goes, first {args.hypotheses} hypotheses, one core (cProfile)")
    for hand, object_name, _ in CASES:
        seconds, force_closure, total = split(hand, object_name, args.hypotheses)
        print(f"   {hand} on {object_name}: {force_closure} force-closure grasps in {total:.1f} s "
              f"({total / max(force_closure, 1) * 1e3:.0f} ms each)")
        for label, value in sorted(seconds.items(), key=lambda item: -item[1]):
            print(f"      {label:26}{100 * value / total:6.1f} %   {value / max(force_closure, 1) * 1e3:7.1f} ms per FC grasp")


if __name__ == "__main__":
    main()
