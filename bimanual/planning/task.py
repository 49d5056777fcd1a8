"""Step 5 of the planner: the direction-oriented quality of a bimanual grasp (Sundaram et al.,
III-C, eqs. 2-3 with both hands).

The two hands hold the object together: their contacts form one contact set in the object
frame, and the actuation matrix of the pair is block diagonal, M = diag(M_left, M_right) (an
actuator of one hand drives none of the other's contacts), so the pair's GWS_U is the
Minkowski sum of the two hands' GWS_U: its support is the sum of theirs, and each hand's
wrench space is built once for all its pairs. Each hand's contacts carry their
realizable normal forces (newtons), so Q-alpha of GWS_U along the task direction is the
largest wrench (N, with torques divided by rho) that the pair can resist.

The task is given as the wrench w (N, N m, world frame, torque about the object's centre of
mass) that the object is subjected to, e.g. its weight (0, 0, -m g, 0, 0, 0). The grasp must
apply -w to hold it, so Q-alpha is measured along the direction of -w in the object frame's
scaled coordinates (f, tau / rho).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual.defaults import CONE_EDGES
from bimanual.errors import InvalidInputError
from bimanual.grasp.contacts import ContactSet
from bimanual.grasp.ray_shooting import q_alpha
from bimanual.grasp.wrench_space import GraspWrenchSpace, SupportSum


def pair_contacts(left: ContactSet, right: ContactSet) -> ContactSet:
    """One contact set of both hands' contacts (object frame, same object): the right hand's
    actuator labels come after the left's, so the actuation matrix is block diagonal."""
    if not (np.allclose(left.center_of_mass, right.center_of_mass) and left.torque_scale == right.torque_scale):
        raise InvalidInputError("the two hands' contact sets must be on one object (same centre of mass and rho)")
    if left.limit_kind != right.limit_kind:
        raise InvalidInputError("the two hands' force limits must bound the same thing (normal or magnitude)")
    offset = int(left.actuators.max()) + 1
    return ContactSet.create(
        np.vstack([left.positions, right.positions]), np.vstack([left.normals, right.normals]),
        np.concatenate([left.friction, right.friction]),
        torsional_friction=np.concatenate([left.torsional_friction, right.torsional_friction]),
        force_limits=np.concatenate([left.force_limits, right.force_limits]),
        actuators=np.concatenate([left.actuators, right.actuators + offset]),
        center_of_mass=left.center_of_mass, torque_scale=left.torque_scale,
        links=[*left.links, *right.links], limit_kind=left.limit_kind,
        edge_limits=None if left.edge_limits is None or right.edge_limits is None
        or left.edge_limits.shape[1] != right.edge_limits.shape[1]
        else np.vstack([left.edge_limits, right.edge_limits]))


def task_direction(world_T_object: np.ndarray, task_wrench, torque_scale: float) -> tuple[np.ndarray, float]:
    """The unit direction (6,) in the object frame's scaled wrench coordinates along which the
    grasp must push to hold the object against ``task_wrench`` (6,) (N, N m, world frame), and
    the magnitude of that wrench in the same coordinates (N)."""
    wrench = np.asarray(task_wrench, dtype=float)
    if wrench.shape != (6,) or not np.all(np.isfinite(wrench)):
        raise InvalidInputError("the task wrench must be six finite numbers fx,fy,fz,tx,ty,tz (N, N m)")
    object_R_world = np.asarray(world_T_object, dtype=float)[:3, :3].T
    held = -np.concatenate([object_R_world @ wrench[:3], object_R_world @ wrench[3:] / torque_scale])
    magnitude = float(np.linalg.norm(held))
    if magnitude < 1e-12:
        raise InvalidInputError("the task wrench is zero: give the wrench the grasp must resist")
    return held / magnitude, magnitude


@dataclass(frozen=True)
class PairQuality:
    """Q-alpha (N) of GWS_U along the task direction: both hands together, and each alone."""

    both: float
    left: float
    right: float


def hand_space(contacts: ContactSet, edges: int | None = CONE_EDGES) -> GraspWrenchSpace:
    """GWS_U of one hand's contacts (built once per grasp, shared by all its pairs)."""
    return GraspWrenchSpace(contacts, "U", edges)


def pair_space(left: GraspWrenchSpace, right: GraspWrenchSpace) -> SupportSum:
    """GWS_U of the pair: with a block actuation matrix, the Minkowski sum of the two hands'."""
    return SupportSum(left, right)


def pair_q_alpha(left: ContactSet, right: ContactSet, direction: np.ndarray,
                 edges: int | None = CONE_EDGES) -> PairQuality:
    """Q-alpha of the pair's GWS_U (block actuation) and of each hand's, along ``direction``."""
    spaces = hand_space(left, edges), hand_space(right, edges)
    both = q_alpha(pair_space(*spaces), direction).value
    return PairQuality(both, q_alpha(spaces[0], direction).value, q_alpha(spaces[1], direction).value)
