"""Q-alpha as the joints bound it: the torque-limited linear program (the reference for
Sundaram et al.'s GWS_U with realizable forces, see bimanual.grasp.realizable).

For one or more hands, the largest s >= 0 such that contact forces f_i inside linearised
friction cones (edges e_ik with unit normal component, f_i = sum_k lam_ik e_ik, lam >= 0)
apply the wrench s d to the object, ``sum_i (f_i, r_i x f_i / rho) = s d``, while every
torque row of every hand stays within its limit: ``|r^T sum_i J_i^T f_i| <= limit_r``. Each
hand's rows involve only its own contacts (a block actuation). Passive contacts (pushing no
joint) are left out, as in the wrench spaces in newtons. Exact but slow (one LP per grasp or
pair, about a millisecond each); the planner uses the ray shooting of GWS_U, which never
exceeds it. Contacts are hard fingers here: a soft finger's torsional moment, which needs
the rotational Jacobian to load the joints, is not counted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual.defaults import CONE_EDGES
from bimanual.errors import InvalidInputError
from bimanual.grasp.cones import linearized_cone_edges
from bimanual.grasp.contacts import ContactSet
from bimanual.grasp.ray_shooting import unit_direction


@dataclass(frozen=True)
class JointLimitedContacts:
    """One hand's actuated contacts (object frame, with friction, centre of mass and torque
    scale), their translational Jacobians (k, 3, nv) in the object frame, and the hand's torque
    rows (m, nv) with their limits (m,), N m or N."""

    contacts: ContactSet
    jacobians: np.ndarray
    rows: np.ndarray
    limits: np.ndarray


def torque_limited_q_alpha(hands: list[JointLimitedContacts], direction, edges: int = CONE_EDGES) -> float:
    """The largest wrench (N, torques scaled by rho) along ``direction`` (6,) that the hands'
    contact forces resist with every joint and motor within its limit; inf when the program
    is unbounded (a force no joint feels), 0 when only s = 0 is feasible."""
    from scipy.optimize import linprog

    direction = unit_direction(direction)
    wrench_columns, load_blocks, limits = [], [], []
    for hand in hands:
        contacts = hand.contacts
        if contacts.count == 0:
            continue
        cone = linearized_cone_edges(contacts.normals, contacts.friction, edges) \
            * np.sqrt(1.0 + contacts.friction ** 2)[:, None, None]                  # unit normal component
        torques = np.cross(contacts.lever_arms[:, None, :], cone) / contacts.torque_scale
        wrench_columns.append(np.concatenate([cone, torques], axis=2).reshape(-1, 6).T)
        loads = np.einsum("mq,nkq,nek->mne", hand.rows, hand.jacobians, cone)     # row m, contact n, edge e
        load_blocks.append(loads.reshape(len(hand.rows), -1))
        limits.append(np.asarray(hand.limits, dtype=float))
    if not wrench_columns:
        raise InvalidInputError("the torque-limited Q-alpha needs at least one actuated contact")
    wrenches = np.hstack(wrench_columns)
    variables = wrenches.shape[1]
    inequality = np.zeros((sum(2 * len(block) for block in load_blocks), variables + 1))
    row, column = 0, 0
    for block in load_blocks:
        width = block.shape[1]
        inequality[row:row + len(block), column:column + width] = block
        inequality[row + len(block):row + 2 * len(block), column:column + width] = -block
        row, column = row + 2 * len(block), column + width
    equality = np.hstack([wrenches, -direction[:, None]])
    cost = np.zeros(variables + 1)
    cost[-1] = -1.0
    result = linprog(cost, A_ub=inequality, b_ub=np.concatenate([np.concatenate([b, b]) for b in limits]),
                     A_eq=equality, b_eq=np.zeros(6), bounds=[(0.0, None)] * (variables + 1), method="highs")
    if result.status == 3:
        return float("inf")
    if result.status != 0:
        raise InvalidInputError(f"the torque-limited linear program failed: {result.message}")
    return float(result.x[-1])
