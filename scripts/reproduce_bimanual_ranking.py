#!/usr/bin/env python3
"""Sundaram et al.'s Fig. 12 experiment: the tape reel held by both hands, 10 random bimanual
grasps, Q-alpha along gravity, the bimanual volume R^v, and the best grasp under the
proportions x1:x2 = 1:0, 0.75:0.25, 0.5:0.5, 0.25:0.75, 0:1 of U^Q = x1 Q-alpha + x2 R^v (both
normalised over the 10). The paper's observation to compare: the best by Q-alpha and the best
by R^v are different grasps, and the proportion decides between them.

Ours: Baxter with its own grippers, the reel held 0.25 m above the table in front (the
pairs that survive the planner's steps 2-6 are the candidates; 10 of them are drawn).

Usage: python scripts/reproduce_bimanual_ranking.py [--db bench_plan.db] [--grasps 200] [--seed 0]
       [--fusion constrained|unconstrained] [--picture seed003_ranking.png]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bimanual.geometry.objects import catalogue_object  # noqa: E402
from bimanual.kinematics.robots import robot_setup  # noqa: E402
from bimanual.planning.pipeline import PlanRequest, plan  # noqa: E402
from bimanual.planning.shared import NoPlanError  # noqa: E402
from bimanual.planning.ranking import unified_quality  # noqa: E402
from bimanual.planning.scene import Table, resting_pose  # noqa: E402
from bimanual.viz import pyplot  # noqa: E402

PROPORTIONS = ((1.0, 0.0), (0.75, 0.25), (0.5, 0.5), (0.25, 0.75), (0.0, 1.0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--db", default="bench_plan.db")
    parser.add_argument("--grasps", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--fusion", choices=("constrained", "unconstrained"), default=PlanRequest.fusion,
                        help=f"the fusion of the two maps (default {PlanRequest.fusion}, as `bimanual plan`)")
    parser.add_argument("--picture", default="seed003_ranking.png")
    args = parser.parse_args()
    setup = robot_setup("baxter")
    pose = resting_pose(Table.of(setup), catalogue_object("tape_reel").mesh)
    pose[2, 3] += 0.25
    try:
        document = plan(PlanRequest("baxter", "tape_reel", pose, args.db, grasps=args.grasps, fusion=args.fusion,
                                    top=10**9, seed=args.seed)).to_json()
    except NoPlanError as error:          # the ranking is what this experiment needs
        document = error.document.to_json()
        if "ranked" not in document:
            raise
    candidates = document["ranked"]
    chosen = [candidates[k] for k in np.random.default_rng(args.seed).choice(len(candidates), 10, replace=False)]
    q_alpha = np.array([c["q_alpha"] for c in chosen])
    r_v = np.array([c["r_v"] for c in chosen])
    print(f"{len(candidates)} pairs survive steps 2-6; 10 drawn (seed {args.seed}), {args.fusion} fusion")
    print(f"{'grasp':>8}{'pair':>12}{'Q-alpha N':>11}{'R^v m^3':>10}")
    for k, c in enumerate(chosen):
        print(f"{k + 1:>8}{c['left']:>6}/{c['right']:<5}{c['q_alpha']:>11.2f}{c['r_v']:>10.4f}")
    best = {}
    for x1, x2 in PROPORTIONS:
        u = unified_quality(q_alpha, r_v, (x1, x2))
        best[(x1, x2)] = int(np.argmax(u))
        print(f"x1:x2 = {x1}:{x2}: best grasp {best[(x1, x2)] + 1} (U^Q {u.max():.3f})")
    by_q, by_r = int(np.argmax(q_alpha)), int(np.argmax(r_v))
    print(f"best by Q-alpha: grasp {by_q + 1}; best by R^v: grasp {by_r + 1}; "
          + ("different grasps, the proportion decides (as in the paper)" if by_q != by_r
             else "the same grasp (the paper found different ones)"))
    plt = pyplot()
    figure, axes = plt.subplots(1, 2 + len(PROPORTIONS), figsize=(16, 3.6))
    labels = [str(k + 1) for k in range(10)]
    for axis, values, title in ((axes[0], q_alpha, "Q-alpha along gravity (N)"), (axes[1], r_v, "R^v (m^3)")):
        axis.bar(labels, values, color="tab:blue")
        axis.set_title(title, fontsize=9)
    for axis, proportion in zip(axes[2:], PROPORTIONS):
        u = unified_quality(q_alpha, r_v, proportion)
        axis.bar(labels, u, color=["tab:red" if k == best[proportion] else "tab:grey" for k in range(10)])
        axis.set_title(f"U^Q, x1:x2 = {proportion[0]}:{proportion[1]}", fontsize=9)
    figure.tight_layout()
    figure.savefig(args.picture, dpi=110)
    print(f"picture: {args.picture}")


if __name__ == "__main__":
    main()
