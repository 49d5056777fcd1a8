"""Friction cones: linearised (m unit-length edges) and exact (closed-form support).

A contact with inward normal n and friction mu can apply the forces
``F = conv(0, {L * e : e on the cone's boundary circle, |e| = 1})``, the cone of half-angle
phi = atan(mu) cut by the plane f . n = L cos(phi), with L the force limit (N). The
linearised cone replaces the boundary circle by m unit edges; as m grows it tends to F,
whose support function has a closed form (no linearisation needed):

    h_F(v) = L * max(0, cos(phi) v.n + sin(phi) |v - (v.n) n|)
"""

from __future__ import annotations

import numpy as np

from bimanual.errors import InvalidInputError


def tangent_basis(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (n, 3) each, with (t1, t2, normal) right-handed and orthonormal."""
    normals = np.asarray(normals, dtype=float)
    helper = np.where(np.abs(normals[:, [0]]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t1 = np.cross(normals, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(normals, t1)
    return t1, t2


def linearized_cone_edges(normals: np.ndarray, friction: np.ndarray, edges: int) -> np.ndarray:
    """Unit-length edges of the linearised cones, (n, m, 3).

    Edge k of contact i is ``(n_i + mu_i (cos a_k t1 + sin a_k t2)) / sqrt(1 + mu_i^2)``
    with a_k = 2 pi k / m. A frictionless contact (mu = 0) has m copies of its normal.
    """
    if edges < 1:
        raise InvalidInputError("a linearised cone needs at least one edge")
    normals = np.asarray(normals, dtype=float)
    friction = np.asarray(friction, dtype=float)
    t1, t2 = tangent_basis(normals)
    angles = 2.0 * np.pi * np.arange(edges) / edges
    tangential = np.cos(angles)[None, :, None] * t1[:, None, :] + np.sin(angles)[None, :, None] * t2[:, None, :]
    raw = normals[:, None, :] + friction[:, None, None] * tangential
    return raw / np.sqrt(1.0 + friction**2)[:, None, None]


def exact_cone_support(directions: np.ndarray, normals: np.ndarray, friction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Support of each contact's unit force set F_i in force directions v.

    Args:
        directions: (k, n, 3) one force-space direction per query and contact.
        normals: (n, 3) unit inward normals.
        friction: (n,) friction coefficients.

    Returns:
        values (k, n) = max over f in F_i of v . f (>= 0), and the maximisers f, (k, n, 3).
    """
    cos_phi = 1.0 / np.sqrt(1.0 + friction**2)
    sin_phi = friction * cos_phi
    normal_part = np.einsum("knj,nj->kn", directions, normals)
    tangential = directions - normal_part[..., None] * normals[None]
    tangential_norm = np.linalg.norm(tangential, axis=-1)
    values = cos_phi * normal_part + sin_phi * tangential_norm
    safe = np.where(tangential_norm > 1e-300, tangential_norm, 1.0)
    unit_tangent = np.where((tangential_norm > 1e-300)[..., None], tangential / safe[..., None], 0.0)
    forces = cos_phi[None, :, None] * normals[None] + sin_phi[None, :, None] * unit_tangent
    positive = values > 0.0
    return np.where(positive, values, 0.0), np.where(positive[..., None], forces, 0.0)
