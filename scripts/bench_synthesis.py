#!/usr/bin/env python3
"""What a user waits for when a grasp database is built: milliseconds per force-closure grasp.

1. Through the build path (`build_grasps`, what `bimanual grasps build` runs), into a fresh
   database: wall milliseconds per force-closure grasp on one core and on all cores, the
   yield (force-closure grasps per hypothesis), for the Panda gripper on the cookie box and
   the Allegro hand on the coffee mug (targets of the grasp-database issue: <= 50 ms and
   <= 150 ms per force-closure grasp on one core).
   Also the database's write time, the spread of the grasps over the object (the share of 26
   directions from its centre of mass holding a grasp), the same with the enumeration's
   other order (--order tilts_in_turn, one build on one core), and a worker's start-up.
2. Where the time goes, on one core over the first --hypotheses of the enumeration (profiled
   with cProfile, so the split is of the real functions): the enumeration, the prefilters (the
   preshaped hand's collision test, which ends most hypotheses, and the closing volume),
   closure (FCL), the force-closure test (epsilon of GWS_S), the other metrics, and the two
   wrench-space epsilons in newtons (GWS_F, GWS_U); each as a share of the time and in ms per
   force-closure grasp.

Usage: python scripts/bench_synthesis.py [--grasps 100] [--hypotheses 300] [--repeats 3]
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from bimanual.db import GraspDatabase  # noqa: E402
from bimanual.geometry.objects import resolve_object  # noqa: E402
from bimanual.kinematics.hands import hand_model  # noqa: E402
from bimanual.synthesis.approach import ApproachParameters, HypothesisSet  # noqa: E402
from bimanual.synthesis.build import build_grasps  # noqa: E402
from bimanual.synthesis.grasps import open_hand_area, synthesize  # noqa: E402

CASES = (("panda_gripper", "cookie_box", 50.0), ("allegro_right", "coffee_mug", 150.0))
# (label, function, the caller it is counted under or None for all): cumulative seconds
PARTS = (("enumeration (hypothesis poses)", "__getitem__", "split"),
         ("prefilter: the preshaped hand's collision test", "_preshape_collides", None),
         ("prefilter: the closing volume", "misses", None),
         ("closure", "close_hand", None), ("force-closure test", "unit_epsilon_s", None),
         ("metrics", "contact_set_metrics", None), ("Q_C3", "q_c3", None), ("Q_D2", "q_d2", None),
         ("realizable forces", "contact_force_limits", None),
         ("epsilon_F_N, epsilon_U_N", "epsilon_incremental", "evaluate_grasp"))


def built(hand: str, object_name: str, count: int, workers: int, order: str = "shuffled") -> tuple[float, dict, float]:
    """Wall seconds, the build's summary and the spread of its grasps over the object."""
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        summary = build_grasps(hand, object_name, str(Path(folder) / "g.db"), count, workers=workers,
                               parameters=ApproachParameters(order=order))
        seconds = time.perf_counter() - start
        with GraspDatabase(str(Path(folder) / "g.db"), create=False) as database:
            grasps = database.grasps(hand, resolve_object(object_name).name)
        return seconds, summary, spread(grasps, resolve_object(object_name))


def spread(grasps: list, target) -> float:
    """How evenly the grasps cover the object: the share of 26 directions from its centre of
    mass (cube faces, edges and corners) in which some grasp's mean contact point lies
    (within 45 degrees)."""
    directions = np.array([(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if (x, y, z) != (0, 0, 0)],
                          dtype=float)
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    centres = np.array([np.mean([c["position"] for c in g.contacts], axis=0) for g in grasps]) - target.center_of_mass
    centres /= np.maximum(np.linalg.norm(centres, axis=1, keepdims=True), 1e-12)
    return float(np.mean((centres @ directions.T).max(axis=0) > np.cos(np.pi / 4)))


def start_up(hand: str, object_name: str) -> tuple[float, float]:
    """Seconds a fresh build worker spends preparing, once per worker and build: importing
    the libraries, then its setup (hand model, object mesh, FCL body, hypotheses); measured in
    a new Python process, as a spawned worker starts."""
    script = (
        "import time; start = time.perf_counter()\n"
        "from bimanual.kinematics.hands import hand_data\n"
        "from bimanual.synthesis.approach import ApproachParameters\n"
        "from bimanual.synthesis.build import _parameters_dict, _setup\n"
        "imported = time.perf_counter()\n"
        f"_setup(hand_data({hand!r}), {object_name!r}, _parameters_dict(ApproachParameters()), 0)\n"
        "print(imported - start, time.perf_counter() - imported)\n")
    output = subprocess.run([sys.executable, "-c", script], check=True, capture_output=True, text=True,
                            cwd=Path(__file__).resolve().parents[1]).stdout.split()
    return float(output[-2]), float(output[-1])


def split(hand_name: str, object_name: str, hypotheses: int) -> tuple[dict, int, float]:
    """{part: seconds}, force-closure grasps and total seconds over the first hypotheses."""
    hand, target = hand_model(hand_name), resolve_object(object_name)
    body, area = target.collision_body(), open_hand_area(hand)
    enumeration = HypothesisSet(target.mesh, hand.spec, ApproachParameters(), 0)
    synthesize(hand, target, body, enumeration[0], area)              # warm caches (rtree, samples)
    profile = cProfile.Profile()
    start = time.perf_counter()
    profile.enable()
    grasps = []
    for k in range(hypotheses):                   # a loop, not a comprehension: split() is the caller
        grasps.append(synthesize(hand, target, body, enumeration[k], area))
    profile.disable()
    total = time.perf_counter() - start
    stats = pstats.Stats(profile).stats
    seconds = {}
    for label, name, under in PARTS:
        seconds[label] = sum(
            (entry[3] if under is None else sum(c[3] for (_, _, caller), c in entry[4].items() if caller == under))
            for (_, _, function), entry in stats.items() if function == name)
    return seconds, sum(bool(g is not None and g.force_closure) for g in grasps), total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grasps", type=int, default=100, help="force-closure grasps per build (the issue measured 100)")
    parser.add_argument("--hypotheses", type=int, default=300, help="hypotheses profiled per hand")
    parser.add_argument("--repeats", type=int, default=3,
                        help="builds per case (the machines here vary by a third from one run to the next)")
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    print(f"1. Through build_grasps, a fresh database each; the median of {args.repeats} builds (their range)")
    for hand, object_name, target in CASES:
        for workers in (1, cores):
            runs = [built(hand, object_name, args.grasps, workers) for _ in range(max(1, args.repeats))]
            per_grasps = sorted(seconds / max(summary["force_closure"], 1) * 1e3 for seconds, summary, _ in runs)
            per_grasp = float(np.median(per_grasps))
            _, summary, covered = runs[-1]
            note = f" (target {target:.0f} ms: {per_grasp / target:.1f} x)" if workers == 1 else ""
            print(f"   {hand} on {object_name}, {workers} worker(s): {summary['force_closure']} force-closure grasps "
                  f"from {summary['hypotheses']} hypotheses (yield {summary['force_closure'] / summary['hypotheses']:.3f}): "
                  f"{per_grasp:.0f} ms per force-closure grasp ({per_grasps[0]:.0f}-{per_grasps[-1]:.0f}){note}; "
                  f"database writes {summary['write_seconds'] * 1e3:.0f} ms; grasps in {100 * covered:.0f} % of "
                  "26 directions")
        seconds, summary, covered = built(hand, object_name, args.grasps, 1, "tilts_in_turn")
        print(f"   with --order tilts_in_turn, 1 worker: {summary['force_closure']} force-closure grasps from "
              f"{summary['hypotheses']} hypotheses (yield {summary['force_closure'] / summary['hypotheses']:.3f}): "
              f"{seconds / max(summary['force_closure'], 1) * 1e3:.0f} ms per force-closure grasp (one build); "
              f"grasps in {100 * covered:.0f} % of 26 directions")
        imports, setup = start_up(hand, object_name)
        print(f"   a fresh worker's start-up, once per worker and build: {imports:.2f} s of imports, "
              f"{setup:.2f} s of setup (models, mesh, FCL body, hypotheses)")
    print(f"\n2. Where the time goes, first {args.hypotheses} hypotheses, one core (cProfile)")
    for hand, object_name, _ in CASES:
        seconds, force_closure, total = split(hand, object_name, args.hypotheses)
        print(f"   {hand} on {object_name}: {force_closure} force-closure grasps in {total:.1f} s "
              f"({total / max(force_closure, 1) * 1e3:.0f} ms each)")
        for label, value in sorted(seconds.items(), key=lambda item: -item[1]):
            per_grasp = value / max(force_closure, 1) * 1e3
            print(f"      {label:48}{100 * value / total:6.1f} %   {per_grasp:7.1f} ms per FC grasp")


if __name__ == "__main__":
    main()
