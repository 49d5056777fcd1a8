"""Step 8 of the planner: both arms' inverse kinematics for a grasp pair, checked for
collision with python-fcl (the setup's self-collision pairs, arm against arm, arms against
the table), independently of the maps."""

from __future__ import annotations

from enum import StrEnum
from functools import lru_cache

import numpy as np


class IKVerdict(StrEnum):
    """The IK check's verdict on a grasp pair (its value is what the documents say)."""

    OK = "ok"                      # both arms reach their TCP poses, the scene free of collision
    NO_SOLUTION = "no solution"    # IK found no joint values within the tolerances and limits
    COLLISION = "collision"        # reached, but a body collides


def verify_pair(setup, world_T_tcps: dict, obstacles: list, rng: np.random.Generator, restarts: int = 8,
                grasps: dict | None = None, held_body=None) -> tuple[IKVerdict, dict | None]:
    """(OK, {arm: q_arm (rad)}) when IK reaches both TCP poses (within 1 mm and 0.01 rad,
    joint limits kept) and the scene as it will be is free of collision: the hands at the
    joints of their ``grasps`` ({arm: stored grasp}), the setup's self-collision pairs, every
    body of one arm against every body of the other (pairs an SRDF leaves out included), the
    ``obstacles`` (Bodies: the table and the user's), and ``held_body`` (the object as a Body
    in the world: only the links of the grasps' contacts may touch it); (NO_SOLUTION, None) or
    (COLLISION, None)."""
    from bimanual.reachability.ik_check import solve_ik

    joints = {}
    for arm, target in world_T_tcps.items():
        solution = solve_ik(setup, arm, target, rng, restarts=restarts, iterations=300,
                            position_tolerance=1e-3, rotation_tolerance=0.01)
        if solution is None:
            return IKVerdict.NO_SOLUTION, None
        joints[arm] = solution
    bodies = _exact_bodies(setup)
    hand_joints = None if grasps is None else {arm: grasp.joints for arm, grasp in grasps.items()}
    if bodies.colliding_pairs(joints, hand_joints, arm_against_arm=True) \
            or any(bodies.touching(obstacle) for obstacle in obstacles):
        return IKVerdict.COLLISION, None
    if held_body is not None:
        grasping = frozenset(c["link"] for grasp in (grasps or {}).values() for c in grasp.contacts)
        if bodies.touching(held_body, fixed_to_base=True, allowed_links=grasping):
            return IKVerdict.COLLISION, None
    return IKVerdict.OK, joints


@lru_cache(maxsize=4)
def _exact_bodies(setup):
    """The setup's python-fcl bodies (built once per setup)."""
    from bimanual.reachability.exact_bodies import ExactBodies

    return ExactBodies(setup, next(iter(setup.arms)))
