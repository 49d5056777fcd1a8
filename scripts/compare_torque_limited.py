"""How far the planner's Q-alpha (ray shooting of GWS_U with realizable forces) is from the
torque-limited linear program over J^T f, hand by hand: the ratio ours / LP over the first
force-closure grasps of each hand (hypotheses in seed order) and wrench directions (the lift,
then random ones). Ours never exceeds the LP; 1.000 is exact.

    python scripts/compare_torque_limited.py [--grasps 20] [--directions 4]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from bimanual.db import StoredGrasp, grasp_row
from bimanual.geometry.objects import catalogue_object
from bimanual.grasp.ray_shooting import q_alpha
from bimanual.grasp.torque_limited import torque_limited_q_alpha
from bimanual.kinematics.hands import hand_model
from bimanual.planning.shared import actuated_contacts
from bimanual.planning.task import hand_space
from bimanual.progress import Progress
from bimanual.synthesis.approach import ApproachParameters, HypothesisSet
from bimanual.synthesis.closure import close_hand
from bimanual.synthesis.grasps import evaluate_grasp, joint_limited_contacts

CASES = [("panda_gripper", "cookie_box"), ("panda_gripper", "cylinder_193g"), ("baxter_gripper_left", "cylinder_193g"),
         ("pr2_gripper_left", "cylinder_193g"), ("talos_gripper_left", "cylinder_193g"),
         ("hey5_left", "cylinder_193g"), ("allegro_right", "cylinder_193g")]


def ratios(hand_name: str, object_name: str, count: int, directions: np.ndarray) -> np.ndarray:
    hand, target = hand_model(hand_name), catalogue_object(object_name)
    body = target.collision_body()
    hypotheses = HypothesisSet(target.mesh, hand.spec, ApproachParameters(), seed=0)
    found = []
    for index in range(len(hypotheses)):
        hypothesis = hypotheses[index]
        closure = close_hand(hand, target, body, hypothesis.object_T_hand, hand.preshape(hypothesis.preshape))
        grasp = evaluate_grasp(hand, target, hypothesis, closure)
        if grasp is None or not grasp.force_closure:
            continue
        record = StoredGrasp.from_row(grasp_row(grasp, hand_name, object_name))
        space = hand_space(actuated_contacts(record, target.friction, target.center_of_mass, target.radius))
        reference = joint_limited_contacts(hand, record, target)
        for direction in directions:
            joints = torque_limited_q_alpha([reference], direction)
            if joints > 1e-9:
                found.append(q_alpha(space, direction).value / joints)
        if len(found) >= count * len(directions):
            break
    return np.array(found)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grasps", type=int, default=20, help="force-closure grasps per hand (default 20)")
    parser.add_argument("--directions", type=int, default=4, help="wrench directions per grasp (default 4)")
    args = parser.parse_args()
    rng = np.random.default_rng(1)
    random = rng.normal(size=(args.directions - 1, 6))
    directions = np.vstack([[0, 0, 1.0, 0, 0, 0], random / np.linalg.norm(random, axis=1, keepdims=True)])
    print(f"{'hand':22s} {'object':15s} {'cases':>5s} {'exact':>6s} {'median':>7s} {'p10':>6s} {'min':>6s} {'max':>6s}")
    with Progress(len(CASES), "hands") as bar:
        for hand_name, object_name in CASES:
            found = ratios(hand_name, object_name, args.grasps, directions)
            bar.update(1)
            bar.write(f"{hand_name:22s} {object_name:15s} {len(found):5d} {np.mean(found > 1 - 1e-6):6.0%} "
                      f"{np.median(found):7.3f} {np.percentile(found, 10):6.3f} {found.min():6.3f} {found.max():6.3f}",
                      file=sys.stdout)


if __name__ == "__main__":
    main()
