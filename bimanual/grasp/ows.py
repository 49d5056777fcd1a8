"""The Object Wrench Space and the OWS-relative quality of Sundaram et al. (Alg. 1 and 2).

The OWS is the convex hull of the wrenches of unit normal forces at every potential contact
point on the object's surface, ``(n_i, (p_i - c) x n_i / rho)`` (Sundaram et al.); the transfer-quality paper's lets
each point push with a unit force anywhere in its friction cone. Ray shooting in it gives
Q-alpha_OWS, the largest wrench along a direction that some normal push on the object could
cause; the seed's grasp quality is Q-alpha - Q-alpha_OWS.
"""

from __future__ import annotations

import numpy as np

from bimanual.errors import InvalidInputError
from bimanual.grasp.ray_shooting import RayResult, q_alpha
from bimanual.grasp.wrench_space import PointSet, Support


def object_wrenches(points, normals, center_of_mass, torque_scale: float, friction: float | None = None,
                    edges: int = 8) -> np.ndarray:
    """Unit-force wrenches of surface points: (N, 6) of normal pushes, or, given a friction
    coefficient, (N, edges, 6) of unit forces along the edges of each point's linearised
    friction cone (the transfer-quality paper's OWS, as Simox builds it).

    Args:
        points: (N, 3) surface points, metres, object frame.
        normals: (N, 3) inward normals (rescaled to unit length).
        center_of_mass: (3,) torque reference, metres.
        torque_scale: rho, metres.
    """
    points = np.asarray(points, dtype=float)
    normals = np.asarray(normals, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or normals.shape != points.shape or len(points) == 0:
        raise InvalidInputError("surface points and normals must be two (N, 3) arrays with N > 0")
    if not (np.all(np.isfinite(points)) and np.all(np.isfinite(normals))):
        raise InvalidInputError("surface points or normals contain NaN or infinity")
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    if np.any(lengths < 1e-12):
        raise InvalidInputError("a surface normal is a zero vector")
    if friction is not None:
        from bimanual.grasp.contacts import ContactSet
        from bimanual.grasp.wrench_space import contact_wrench_generators

        contacts = ContactSet.create(points, normals, friction, center_of_mass=center_of_mass,
                                     torque_scale=torque_scale, limit_kind="magnitude")
        return contact_wrench_generators(contacts, edges)
    unit = normals / lengths
    torques = np.cross(points - np.asarray(center_of_mass, dtype=float), unit) / float(torque_scale)
    return np.hstack([unit, torques])


def object_wrench_space(points, normals, center_of_mass, torque_scale: float, friction: float | None = None,
                        edges: int = 8) -> PointSet:
    """The OWS as a support object (the zero push is included: the origin is in it); normal
    pushes (Sundaram et al.), or unit forces in friction cones given ``friction`` (the transfer-quality paper)."""
    wrenches = object_wrenches(points, normals, center_of_mass, torque_scale, friction, edges)
    return PointSet(wrenches.reshape(-1, 6), include_origin=True)


def q_alpha_ows(points, normals, direction, center_of_mass, torque_scale: float) -> RayResult:
    """Q-alpha_OWS along a direction (Alg. 1)."""
    return q_alpha(object_wrench_space(points, normals, center_of_mass, torque_scale), direction)


def q_alpha_relative(grasp_space: Support, object_space: Support, direction) -> float:
    """The seed's quality Q-alpha - Q-alpha_OWS along a direction (Alg. 2, line 26)."""
    return q_alpha(grasp_space, direction).value - q_alpha(object_space, direction).value
