"""Step 8 of the planner: both arms' inverse kinematics for a grasp pair, checked for
collision with python-fcl (the setup's self-collision pairs, arm against arm, arms against
the table), independently of the maps."""

from __future__ import annotations

from functools import lru_cache

import numpy as np


def verify_pair(setup, world_T_tcps: dict, obstacles: list, rng: np.random.Generator, restarts: int = 8,
                hand_joints: dict | None = None, held=None) -> tuple[str, dict | None]:
    """("ok", {arm: q_arm (rad)}) when IK reaches both TCP poses (within 1 mm and 0.01 rad,
    joint limits kept) and the scene as it will be is free of collision: the hands at their
    grasp joints ``hand_joints`` ({arm: {joint: value}}), the setup's self-collision pairs,
    every body of one arm against every body of the other (pairs an SRDF leaves out
    included), the ``obstacles`` (Bodies: the table and the user's), and ``held`` (the object
    as a Body in the world, and {arm: links that grasp it}: the only bodies allowed to touch
    it); ("no solution", None) or ("collision", None)."""
    from bimanual.reachability.ik_check import solve_ik

    joints = {}
    for arm, target in world_T_tcps.items():
        solution = solve_ik(setup, arm, target, rng, restarts=restarts, iterations=300,
                            position_tolerance=1e-3, rotation_tolerance=0.01)
        if solution is None:
            return "no solution", None
        joints[arm] = solution
    bodies = _exact_bodies(setup)
    if bodies.colliding_pairs(joints, hand_joints, arm_against_arm=True) \
            or any(bodies.touching(obstacle) for obstacle in obstacles):
        return "collision", None
    if held is not None:
        body, grasping = held
        if bodies.touching(body, fixed_to_base=True, allowed_links=frozenset().union(*grasping.values())):
            return "collision", None
    return "ok", joints


@lru_cache(maxsize=4)
def _exact_bodies(setup):
    """The setup's python-fcl bodies (built once per setup)."""
    from bimanual.reachability.exact_bodies import ExactBodies

    return ExactBodies(setup, next(iter(setup.arms)))
