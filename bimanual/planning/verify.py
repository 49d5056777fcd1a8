"""Step 8 of the planner: both arms' inverse kinematics for a grasp pair, checked for
collision with python-fcl (the setup's self-collision pairs, arm against arm, arms against
the table), independently of the maps."""

from __future__ import annotations

from functools import lru_cache

import numpy as np


def verify_pair(setup, world_T_tcps: dict, obstacles: list, rng: np.random.Generator,
                restarts: int = 8) -> tuple[str, dict | None]:
    """("ok", {arm: q_arm (rad)}) when IK reaches both TCP poses (within 1 mm and 0.01 rad,
    joint limits kept) free of self- and arm-arm collision and of the ``obstacles`` (Bodies:
    the table and the user's); ("no solution", None) or ("collision", None)."""
    from bimanual.reachability.ik_check import solve_ik

    joints = {}
    for arm, target in world_T_tcps.items():
        solution = solve_ik(setup, arm, target, rng, restarts=restarts, iterations=300,
                            position_tolerance=1e-3, rotation_tolerance=0.01)
        if solution is None:
            return "no solution", None
        joints[arm] = solution
    bodies = _exact_bodies(setup)
    if bodies.colliding_pairs(joints) or any(bodies.touching(obstacle) for obstacle in obstacles):
        return "collision", None
    return "ok", joints


@lru_cache(maxsize=4)
def _exact_bodies(setup):
    """The setup's python-fcl bodies (built once per setup)."""
    from bimanual.reachability.exact_bodies import ExactBodies

    return ExactBodies(setup, next(iter(setup.arms)))
