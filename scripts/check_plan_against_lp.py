"""A plan's Q-alpha against the torque-limited linear program over J^T f: the chosen pair, the
ranked pairs, and every grasp of each hand alone ("one hand enough" as the plan says it and as
the joints allow it).

    python scripts/check_plan_against_lp.py [--setup two_pandas] [--object cookie_box] [--db F]
        [--task-wrench fx,fy,fz,tx,ty,tz]

Runs ``bimanual plan``'s pipeline on the default maps and database (built on first use).
"""

from __future__ import annotations

import argparse

import numpy as np

from bimanual.cli.common import default_db
from bimanual.geometry.objects import resolve_object
from bimanual.grasp.ray_batch import PackedSpaces, single_q_alphas
from bimanual.grasp.torque_limited import torque_limited_q_alpha
from bimanual.kinematics.robots import robot_setup
from bimanual.planning.hands import arm_hand
from bimanual.planning.pipeline import PlanRequest, plan
from bimanual.planning.scene import Table, resting_pose
from bimanual.planning.shared import actuated_contacts, hand_grasps
from bimanual.planning.task import hand_space, task_direction
from bimanual.synthesis.grasps import joint_limited_contacts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--setup", default="two_pandas")
    parser.add_argument("--object", default="cookie_box")
    parser.add_argument("--db", default=None, help="grasp database (default: the planner's)")
    parser.add_argument("--task-wrench", default=None, help="fx,fy,fz,tx,ty,tz (N, N m; default the weight)")
    args = parser.parse_args()
    setup, target = robot_setup(args.setup), resolve_object(args.object)
    world_T_object = resting_pose(Table.of(setup), target.mesh)
    wrench = None if args.task_wrench is None else np.array([float(v) for v in args.task_wrench.split(",")])
    request = PlanRequest(setup, target, world_T_object, args.db or default_db(), task_wrench=wrench, top=20)
    document = plan(request).to_json()
    direction, _ = task_direction(world_T_object, document["task_wrench"], target.radius)
    required = document["required"]
    hands = {arm: arm_hand(setup, arm, None, {}).hand for arm in ("left", "right")}
    rows = hand_grasps(hands, target, request.db, request.grasps)
    by_id = {arm: {g.id: g for g in rows[arm]} for arm in rows}

    def pair_lp(left_id, right_id):
        return torque_limited_q_alpha([joint_limited_contacts(hands["left"], by_id["left"][left_id], target),
                                       joint_limited_contacts(hands["right"], by_id["right"][right_id], target)],
                                      direction)

    chosen = document["plan"]
    lp = pair_lp(chosen["left"]["grasp"], chosen["right"]["grasp"])
    print(f"required {required:.2f} N; chosen pair: Q-alpha {chosen['q_alpha']:.2f} N, LP {lp:.2f} N "
          f"({chosen['q_alpha'] / lp:.3f} of it)")
    ratios = [r["q_alpha"] / pair_lp(r["left"], r["right"]) for r in document["ranked"]]
    print(f"ranked pairs: Q-alpha / LP median {np.median(ratios):.3f}, min {min(ratios):.3f} over {len(ratios)}")
    for arm in ("left", "right"):
        packed = PackedSpaces.of([hand_space(actuated_contacts(g, target.friction, target.center_of_mass,
                                                               target.radius)) for g in rows[arm]])
        ours = single_q_alphas(packed, np.arange(len(rows[arm])), direction)
        joints = np.array([torque_limited_q_alpha([joint_limited_contacts(hands[arm], g, target)], direction)
                           for g in rows[arm]])
        said, true = ours >= required, joints >= required
        agree = (said & true).sum() / max(said.sum(), 1)
        print(f"{arm} hand alone: enough for {said.sum()} of {len(said)} grasps (LP: {true.sum()}); of those "
              f"said enough {agree:.0%} are by the LP, of the LP's {(said & true).sum() / max(true.sum(), 1):.0%} "
              f"are said; Q-alpha / LP median {np.median(ours / np.maximum(joints, 1e-12)):.3f}")


if __name__ == "__main__":
    main()
