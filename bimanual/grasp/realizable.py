"""Realizable contact forces from finger Jacobians and joint torque limits (seed 003, III-B).

For finger j, the unit normal forces of its contacts need the joint torques
``tau_j = sum_{i in j} J_i^T n_i`` (J_i the translational Jacobian of contact i's point,
n_i the unit inward normal, both in one frame). Scaling the forces by k scales tau_j by k,
so the largest k before a joint reaches its limit is ``min_q tau_max_q / |tau_j,q|``; each
contact of finger j can then apply a normal force of k newtons. With these limits, the GWS
and Q-alpha carry physical units (N, N m).

A motor behind a rigid coupling (q = c q_m: mimic joints, an underactuated finger's virtual
joints) is bounded by its own torque instead: by virtual work the unit normal forces of all
the contacts it drives need ``tau_m = c^T sum_i J_i^T n_i``, so each can apply
``tau_max / |tau_m|`` newtons (:func:`motor_normal_force`).
"""

from __future__ import annotations

import numpy as np

from bimanual.errors import InvalidInputError


def realizable_normal_forces(normals, jacobians, torque_limits, fingers=None) -> np.ndarray:
    """Largest normal force (N) each contact can apply.

    Args:
        normals: (n, 3) unit inward contact normals (the direction the finger pushes).
        jacobians: (n, 3, q) or (n, 6, q) Jacobians of the contact points over all q hand
            joints, in the frame of the normals (pinocchio LOCAL_WORLD_ALIGNED: the first
            three rows are the translational part, which is the one used).
        torque_limits: (q,) joint torque limits, N m, > 0.
        fingers: (n,) finger label per contact; contacts of one finger share its joints and
            are scaled together. Default: every contact its own finger.

    Returns:
        (n,) normal force limits, N. A contact whose push loads no joint (all its torques
        zero: a singular posture) is an error, since its force would be unbounded.
    """
    normals = np.asarray(normals, dtype=float)
    jacobians = np.asarray(jacobians, dtype=float)
    limits = np.asarray(torque_limits, dtype=float)
    count = len(normals)
    if jacobians.ndim != 3 or jacobians.shape[0] != count or jacobians.shape[1] not in (3, 6):
        raise InvalidInputError(f"jacobians must have shape ({count}, 3 or 6, q), got {jacobians.shape}")
    if limits.shape != (jacobians.shape[2],) or np.any(~np.isfinite(limits)) or np.any(limits <= 0):
        raise InvalidInputError(f"torque_limits must be {jacobians.shape[2]} finite numbers > 0 (N m)")
    if not (np.all(np.isfinite(normals)) and np.all(np.isfinite(jacobians))):
        raise InvalidInputError("normals or jacobians contain NaN or infinity")
    labels = np.arange(count) if fingers is None else np.asarray(fingers)
    if labels.shape != (count,):
        raise InvalidInputError(f"fingers must hold one label per contact ({count})")
    unit_torques = np.einsum("nkq,nk->nq", jacobians[:, :3, :], normals)      # J_i^T n_i
    forces = np.empty(count)
    for finger in np.unique(labels):
        members = labels == finger
        torque = np.abs(unit_torques[members].sum(axis=0))
        loaded = torque > 1e-12 * max(1.0, float(torque.max(initial=0.0)))
        if not loaded.any():
            raise InvalidInputError(f"finger {finger!r}: the contact normals load no joint (singular posture)")
        forces[members] = float(np.min(limits[loaded] / torque[loaded]))
    return forces


def motor_normal_force(normals, jacobians, coupling, motor_limit: float) -> float:
    """Largest normal force (N) that each of the contacts driven by one coupled motor can
    apply, all at once: ``motor_limit / |c^T sum_i J_i^T n_i|``.

    Args:
        normals: (n, 3) unit inward contact normals; jacobians: (n, 3, q) translational
            Jacobians of the contact points over the hand joints, in the normals' frame.
        coupling: (q,) c = dq / dq_m, the joints' motion per unit of motor motion (signed).
        motor_limit: the motor's torque limit, N m (N for a prismatic motor), > 0.

    A set of pushes that loads no motor torque (a singular posture) is an error.
    """
    normals = np.asarray(normals, dtype=float)
    jacobians = np.asarray(jacobians, dtype=float)
    coupling = np.asarray(coupling, dtype=float)
    if jacobians.ndim != 3 or jacobians.shape[0] != len(normals) or coupling.shape != (jacobians.shape[2],):
        raise InvalidInputError("jacobians must be (n, 3, q) with one coupling ratio per joint")
    if not (np.isfinite(motor_limit) and motor_limit > 0):
        raise InvalidInputError("the motor limit must be a finite number > 0 (N m)")
    motor_torque = abs(float(coupling @ np.einsum("nkq,nk->q", jacobians[:, :3, :], normals)))
    if motor_torque <= 1e-12:
        raise InvalidInputError("the contact normals load no motor torque (singular posture)")
    return float(motor_limit) / motor_torque
