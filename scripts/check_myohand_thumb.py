#!/usr/bin/env python3
"""Where MyoHand's thumb can press with its pad: on a grid of thumb postures (5 values per
joint across each range: CMC flexion and abduction, MP and IP flexion), the largest force its
tip pushes along the way it moves when the IP flexes, from the muscles alone (a linear
program: J^T f = R(q) F over the thumb's and fingers' joints, 0 <= F <= F_max, no passive
torque); and the realizable normal force of the thumb's contact in the paper's grasps of the
193 g cylinder (bimanual.human.postures).

Usage: python scripts/check_myohand_thumb.py [--values 5]
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import linprog

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bimanual.geometry.objects import catalogue_object  # noqa: E402
from bimanual.human.equilibrium import GraspEquations, realizable_normal_force  # noqa: E402
from bimanual.human.measures import human_contacts  # noqa: E402
from bimanual.human.closure import DIGITS  # noqa: E402
from bimanual.human.muscles import FINGERTIPS, MusculoskeletalHand  # noqa: E402
from bimanual.human.kinds import GRASP_TYPES, POSITIONS  # noqa: E402
from bimanual.human.postures import paper_grasp  # noqa: E402

THUMB = DIGITS["thumb"]


def pad_push(hand, q: np.ndarray) -> float:
    """N: the largest push of the thumb's tip along its IP-flexing motion, muscles alone."""
    ip = hand.joint_names.index("ip_flexion_r")
    flexed = q.copy()
    flexed[ip] -= 0.05                                   # FPL flexes the IP towards its lower limit
    tip = hand.tip_point(q, "thumb")
    direction = hand.tip_point(flexed, "thumb") - tip
    direction /= np.linalg.norm(direction)
    free = hand.free_joints
    jacobian = hand.point_jacobian(q, FINGERTIPS["thumb"], tip)[0][:, free]
    arms = hand.moment_arms(q)[free]
    rows = np.hstack([(jacobian.T @ direction)[:, None], -arms])
    result = linprog(np.r_[-1.0, np.zeros(arms.shape[1])], A_eq=rows, b_eq=np.zeros(len(rows)),
                     bounds=[(0, None)] + [(0, f) for f in hand.f_max], method="highs")
    return -result.fun if result.status == 0 else float("inf")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--values", type=int, default=5, help="grid values per thumb joint (default 5)")
    args = parser.parse_args()
    hand = MusculoskeletalHand()
    limits = hand.joint_limits[hand.joint_indices(THUMB)]
    pushes = []
    for values in itertools.product(*(np.linspace(low, high, args.values) for low, high in limits)):
        pushes.append((pad_push(hand, hand.posture(dict(zip(THUMB, values)))), values))
    pressing = [(push, values) for push, values in pushes if push > 1.0]
    print(f"thumb postures whose pad presses more than 1 N: {len(pressing)} of {len(pushes)}")
    for push, values in sorted(pressing, key=lambda item: -item[0])[:5]:
        print(f"  {push:6.1f} N at " + ", ".join(f"{name} {v:+.2f}" for name, v in zip(THUMB, values)))
    target = catalogue_object("cylinder_193g")
    hand = MusculoskeletalHand(object_mesh=target.mesh)
    for grasp_type in GRASP_TYPES:
        for position in POSITIONS:
            grasp = paper_grasp(hand, target, grasp_type, position)
            contacts = human_contacts(hand, grasp)
            equations = GraspEquations(hand, grasp.q, contacts, grasp.world_T_object[:3, 3], np.zeros(6))
            forces = {c.body: realizable_normal_force(equations, k) for k, c in enumerate(contacts)}
            print(f"{grasp_type} {position}: realizable normal force (N) "
                  + ", ".join(f"{body} {force:.1f}" for body, force in forces.items()))


if __name__ == "__main__":
    main()
