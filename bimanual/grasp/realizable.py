"""Realizable contact forces from the hand Jacobian and the joint and motor limits (Sundaram et al.,
III-B, made exact for contact patches and coupled motors).

A hand's forces are bounded by its **torque constraints**: each joint no motor drives,
``|tau_q| <= tau_max_q``, and each motor behind a rigid coupling (q = c q_m: mimic joints, an
underactuated finger's virtual joints), whose torque by virtual work is ``tau_m = c^T tau``,
``|tau_m| <= tau_max_m``. Both are rows ``r`` of one matrix: ``|r^T tau| <= limit``, with
``tau = sum_i J_i^T f_i`` the joint torques that contact forces f_i need (J_i the
translational Jacobian of contact i's point, in the frame of its inward normal n_i).

One contact's force f (normal component 1, inside the friction cone of coefficient mu) loads
row r by ``g . f`` with ``g = J_i r``, at most ``|g . n| + mu |g - (g . n) n|`` over the cone.
Its **realizable normal force** is the largest F at which every force of its cone stays
within every row's limit: ``F_i = min_r limit_r / (|g . n| + mu |g_t|)``. Each contact alone
can then apply any force of its cone up to F_i (the full budget of its joints, not a share).

Contacts that load a common row share that row's budget: they form one **group** (an actuator
in the seed's actuation matrix; groups share no row). Any convex combination of the
contacts' full forces stays within every limit, so ``GWS_U = (+)_groups conv(U W_i)``
(eqs. 2-3) holds only forces the joints can deliver. With the linearised cones each edge takes
its own largest force (:func:`edge_normal_force_limits`), and the set is then exactly the one
the joints allow when a group's contacts load one row, every edge in the same sense (a
parallel jaw's patch on its prismatic joint, a motor's contacts). Where edges load a row in
both senses (contacts that squeeze against each other within one finger) or a group loads
several rows (a multi-joint finger) it is an inner approximation, measured against the
torque-limited linear program (bimanual.grasp.torque_limited) by
``scripts/compare_torque_limited.py``.
"""

from __future__ import annotations

import numpy as np

from bimanual.errors import InvalidInputError

# Contacts are hard fingers for the joints: a soft finger's torsional moment would load them
# through the rotational Jacobian, which these limits leave out (the planner's contacts have none).
UNLOADED = 1e-6
"""A contact whose unit normal push loads no torque row by more than this (N m per N, or N per
N on a prismatic joint: a lever under a micrometre) is **passive**: it can only react."""


EDGE_CAP = 100.0
"""The largest multiple of a contact's whole-cone realizable force one cone edge is given."""


def cone_loads(normals, jacobians, friction, rows) -> tuple[np.ndarray, np.ndarray]:
    """Per contact and torque row, the load of a unit normal push (n, m) and the largest load
    of a force of the contact's friction cone with unit normal component (n, m), >= 0.

    Args:
        normals: (n, 3) unit inward normals; jacobians: (n, 3, q) translational Jacobians over
            the hand's q joints, in the normals' frame; friction: mu, scalar or (n,);
        rows: (m, q) torque rows r (a unit vector per joint, the coupling c per motor).
    """
    normals = np.asarray(normals, dtype=float).reshape(-1, 3)
    jacobians = np.asarray(jacobians, dtype=float)
    rows = np.asarray(rows, dtype=float)
    count = len(normals)
    if jacobians.shape[:2] != (count, 3) or rows.ndim != 2 or rows.shape[1] != jacobians.shape[2]:
        raise ValueError(f"jacobians must be ({count}, 3, q) and the torque rows (m, q), got "
                                f"{jacobians.shape} and {rows.shape}")
    if not (np.all(np.isfinite(normals)) and np.all(np.isfinite(jacobians)) and np.all(np.isfinite(rows))):
        raise InvalidInputError("normals, jacobians or torque rows contain NaN or infinity")
    friction = np.broadcast_to(np.asarray(friction, dtype=float), (count,))
    directions = np.einsum("nkq,mq->nmk", jacobians, rows)                  # g = J_i r, (n, m, 3)
    normal = np.einsum("nmk,nk->nm", directions, normals)
    tangential = np.linalg.norm(directions - normal[..., None] * normals[:, None, :], axis=2)
    return np.abs(normal), np.abs(normal) + friction[:, None] * tangential


def realizable_normal_forces(normals, jacobians, friction, rows, limits) -> np.ndarray:
    """Largest normal force (N) each contact can apply alone with every force of its friction
    cone within every torque row's limit: ``min_r limit_r / max-cone-load_r``.

    Args: as :func:`cone_loads`, with ``limits`` (m,) the rows' limits (N m, or N), > 0.

    A contact whose normal push loads no row (a singular posture, or a passive contact) is an
    error, since its force would be unbounded: leave passive contacts out first.
    """
    limits = np.asarray(limits, dtype=float)
    rows = np.asarray(rows, dtype=float)
    if limits.shape != (rows.shape[0],) or np.any(~np.isfinite(limits)) or np.any(limits <= 0):
        raise InvalidInputError(f"the torque limits must be {rows.shape[0]} finite numbers > 0 (N m, or N)")
    normal, cone = cone_loads(normals, jacobians, friction, rows)
    if np.any(normal.max(axis=1, initial=0.0) <= UNLOADED):
        raise InvalidInputError("a contact's normal push loads no joint or motor (a singular posture): "
                                "it is passive, leave it out")
    with np.errstate(divide="ignore"):
        return np.min(np.where(cone > 0.0, limits[None, :] / cone, np.inf), axis=1)


def edge_normal_force_limits(normals, jacobians, friction, rows, limits, edges: int) -> np.ndarray:
    """Per contact and edge of its ``edges``-edge linearised cone (bimanual.grasp.cones), the
    largest normal force (N) of that edge's force within every torque row's limit, (n, edges):
    ``min_r limit_r / |g_r . e_k|`` with e_k the edge of unit normal component. At least
    :func:`realizable_normal_forces`; with them a group that loads one row is exactly the
    set the row allows, whatever the edges' tilt against the joint."""
    from bimanual.grasp.cones import linearized_cone_edges

    normals = np.asarray(normals, dtype=float).reshape(-1, 3)
    friction = np.broadcast_to(np.asarray(friction, dtype=float), (len(normals),))
    whole_cone = realizable_normal_forces(normals, jacobians, friction, rows, limits)   # validates, refuses passive
    cone = linearized_cone_edges(normals, friction, edges) * np.sqrt(1.0 + friction ** 2)[:, None, None]
    loads = np.abs(np.einsum("nkq,mq,nek->nem", np.asarray(jacobians, dtype=float), np.asarray(rows, dtype=float),
                             cone))
    with np.errstate(divide="ignore"):
        bounds = np.where(loads > 0.0, np.asarray(limits, dtype=float)[None, None, :] / loads, np.inf)
    # an edge that loads no row at all is not bounded by the joints (the structure carries it):
    # held at EDGE_CAP times the contact's whole-cone force, finite and below what it could do
    return np.minimum(bounds.min(axis=2), EDGE_CAP * whole_cone[:, None])


def budget_groups(loaded: np.ndarray) -> np.ndarray:
    """Group labels (n,) 0, 1, ... of contacts that share torque rows, transitively, given
    which rows each contact loads (n, m) bool: contacts in different groups load no common row."""
    loaded = np.asarray(loaded, dtype=bool)
    labels = np.full(len(loaded), -1, dtype=int)
    group = 0
    for start in range(len(loaded)):
        if labels[start] >= 0:
            continue
        members = np.zeros(len(loaded), dtype=bool)
        members[start] = True
        while True:                                   # grow by the rows the members load
            grown = members | loaded[:, loaded[members].any(axis=0)].any(axis=1)
            if (grown == members).all():
                break
            members = grown
        labels[members] = group
        group += 1
    return labels
