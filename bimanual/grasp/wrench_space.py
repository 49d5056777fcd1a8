"""Grasp wrench spaces represented by their support functions (Sundaram et al., section III-A).

Each contact i gives a convex wrench set W_i containing the origin:
``W_i = {(f, (r_i x f + lam n_i) / rho) : f in s_i F_i, |lam| <= gamma_i f.n_i}``
(F_i the unit friction cone of :mod:`bimanual.grasp.cones`, r_i = p_i - c, s_i the cone
scale: L_i sqrt(1 + mu_i^2) when L_i bounds the normal force, the default, L_i when it bounds
the magnitude). Then

* GWS_S = conv(U_i W_i)          (sum of contact forces limited)    h_S = max_i h_i
* GWS_F = W_1 (+) ... (+) W_n    (each contact limited, eq. 1)      h_F = sum_i h_i
* GWS_U = (+)_a conv(U_{i in a} W_i)  (each actuator limited, eqs. 2-3)
                                                                   h_U = sum_a max_{i in a} h_i

Because every W_i holds the origin, the union over subsets in eqs. 1 and 3 adds nothing to
the full Minkowski sum, and the support of a Minkowski sum is the sum of supports: a query
costs O(contacts x edges) instead of the O(edges^contacts) vertices of the explicit sum.

A *support* object answers ``support(directions (k, 6)) -> (values (k,), points (k, 6))``
with points the maximisers; that is all the epsilon and ray-shooting algorithms need.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from bimanual.errors import InvalidInputError
from bimanual.grasp.cones import exact_cone_support, linearized_cone_edges
from bimanual.grasp.contacts import ContactSet

KINDS = ("S", "F", "U")


class Support(Protocol):
    """A compact convex set in wrench space, known by its support function."""

    dimension: int

    def support(self, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Values (k,) and maximisers (k, dimension) for directions (k, dimension)."""


class PointSet:
    """conv(points): the support is a max over the points (e.g. the OWS of Sundaram et al.)."""

    def __init__(self, points: np.ndarray, include_origin: bool = False):
        points = np.asarray(points, dtype=float)
        if include_origin:
            points = np.vstack([points, np.zeros((1, points.shape[1]))])
        self.points = points
        self.dimension = points.shape[1]

    def support(self, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        projections = np.asarray(directions, dtype=float) @ self.points.T
        best = np.argmax(projections, axis=1)
        return projections[np.arange(len(best)), best], self.points[best]


def contact_wrench_generators(contacts: ContactSet, edges: int) -> np.ndarray:
    """Primitive wrenches of the linearised cones, (n, g, 6), scaled by the force limits
    (``ContactSet.cone_scale``: each edge's normal component is L under a normal-force limit,
    its length is L under a magnitude limit; with ``edge_limits`` of as many edges, edge k's
    normal component is its own limit).

    A hard finger has g = m generators ``L (e_k, r x e_k / rho)``; a soft finger 2m, with the
    torsional moment ``+- gamma (e_k . n) n / rho`` added to each.
    """
    cone = linearized_cone_edges(contacts.normals, contacts.friction, edges)
    torques = np.cross(contacts.lever_arms[:, None, :], cone)
    scale = np.repeat(contacts.cone_scale[:, None], edges, axis=1)
    if contacts.edge_limits is not None and contacts.edge_limits.shape[1] == edges:
        scale = contacts.edge_limits * np.sqrt(1.0 + contacts.friction ** 2)[:, None]     # unit edges to N
    if np.any(contacts.torsional_friction > 0):
        torsion = (contacts.torsional_friction[:, None] * np.einsum("nkj,nj->nk", cone, contacts.normals))[..., None] \
            * contacts.normals[:, None, :]
        cone = np.concatenate([cone, cone], axis=1)
        torques = np.concatenate([torques + torsion, torques - torsion], axis=1)
        scale = np.concatenate([scale, scale], axis=1)
    wrenches = np.concatenate([cone, torques / contacts.torque_scale], axis=2)
    return wrenches * scale[:, :, None]


class GraspWrenchSpace:
    """GWS_S, GWS_F or GWS_U of a contact set, by support function.

    Args:
        contacts: the contact set.
        kind: "S", "F" or "U".
        edges: friction cone edges m; None for the exact circular cones.
        actuation_matrix: M (n_a, n_c) in {0, 1}; defaults to the contacts' actuators.
    """

    dimension = 6

    def __init__(self, contacts: ContactSet, kind: str = "F", edges: int | None = None,
                 actuation_matrix: np.ndarray | None = None):
        if kind not in KINDS:
            raise InvalidInputError(f"unknown wrench space kind {kind!r}; use one of {', '.join(KINDS)}")
        self.contacts = contacts
        self.kind = kind
        self.edges = edges
        matrix = contacts.actuation_matrix if actuation_matrix is None else np.asarray(actuation_matrix, dtype=float)
        if matrix.ndim != 2 or matrix.shape[1] != contacts.count:
            raise InvalidInputError(f"the actuation matrix needs {contacts.count} columns, got shape {matrix.shape}")
        self.actuation_matrix = matrix > 0.5
        self._generators = None if edges is None else contact_wrench_generators(contacts, edges)
        self._flat_generators = None if edges is None else self._generators.reshape(-1, 6)
        self._row_starts = None if edges is None else self._generators.shape[1] * np.arange(contacts.count)
        # per actuator row, the contacts it drives (for the one-direction hot path of GWS_U)
        self._driven = [np.flatnonzero(row) for row in self.actuation_matrix if row.any()]

    @property
    def generators(self) -> np.ndarray | None:
        """The primitive wrenches (n, g, 6) of the linearised cones (None for exact cones)."""
        return self._generators

    # -- per contact -------------------------------------------------------------------
    def contact_support(self, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Support of each W_i: values (k, n) and maximisers (k, n, 6)."""
        directions = np.atleast_2d(np.asarray(directions, dtype=float))
        if self._generators is not None:
            count, per_contact = self._generators.shape[:2]
            projections = (directions @ self._flat_generators.T).reshape(len(directions), count, per_contact)
            best = projections.argmax(axis=2)
            values = projections.max(axis=2)
            points = self._generators[np.arange(count)[None, :], best]
            positive = values > 0.0
            return np.where(positive, values, 0.0), np.where(positive[..., None], points, 0.0)
        return self._exact_contact_support(directions)

    def _exact_contact_support(self, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = self.contacts
        rho = c.torque_scale
        force_dir, torque_dir = directions[:, :3], directions[:, 3:]
        # u_tau . (r x f) = f . (u_tau x r): the torque part acts on f like a force direction.
        effective = force_dir[:, None, :] + np.cross(torque_dir[:, None, :], c.lever_arms[None]) / rho
        torsion_gain = c.torsional_friction[None, :] * np.einsum("kj,nj->kn", torque_dir, c.normals) / rho
        effective = effective + np.abs(torsion_gain)[..., None] * c.normals[None]
        values, forces = exact_cone_support(effective, c.normals, c.friction)
        normal_force = np.einsum("knj,nj->kn", forces, c.normals)
        moment = np.cross(c.lever_arms[None], forces) \
            + (c.torsional_friction[None, :] * normal_force * np.sign(torsion_gain))[..., None] * c.normals[None]
        scale = c.cone_scale
        points = np.concatenate([forces, moment / rho], axis=2) * scale[None, :, None]
        return values * scale[None, :], points

    # -- combined ----------------------------------------------------------------------
    def support(self, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Support values (k,) and maximising wrenches (k, 6) of the grasp wrench space."""
        if self._generators is not None and len(directions) == 1:
            if self.kind == "F":
                return self._single_support_f(directions[0])
            if self.kind == "U":
                return self._single_support_u(directions[0])
        values, points = self.contact_support(directions)
        if self.kind == "F":
            return values.sum(axis=1), points.sum(axis=1)
        if self.kind == "S":
            best = np.argmax(values, axis=1)
            rows = np.arange(len(best))
            return values[rows, best], points[rows, best]
        masked = np.where(self.actuation_matrix[None], values[:, None, :], -1.0)  # (k, n_a, n_c)
        best = np.argmax(masked, axis=2)                                          # (k, n_a)
        group_values = np.take_along_axis(masked, best[..., None], axis=2)[..., 0]
        group_points = points[np.arange(len(points))[:, None], best]              # (k, n_a, 6)
        driven = group_values > 0.0
        return np.where(driven, group_values, 0.0).sum(axis=1), \
            np.where(driven[..., None], group_points, 0.0).sum(axis=1)

    def _single_support_f(self, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The hot path of ray shooting: one direction, GWS_F, linearised cones."""
        count, per_contact = self._generators.shape[:2]
        projections = (self._flat_generators @ direction).reshape(count, per_contact)
        best = projections.argmax(axis=1) + self._row_starts
        chosen = projections.ravel()[best]
        pushing = chosen > 0.0
        return chosen[pushing].sum(keepdims=True), self._flat_generators[best[pushing]].sum(axis=0, keepdims=True)

    def _single_support_u(self, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The hot path of ray shooting for GWS_U: one direction, linearised cones."""
        count, per_contact = self._generators.shape[:2]
        projections = (self._flat_generators @ direction).reshape(count, per_contact)
        best = projections.argmax(axis=1)
        values = projections[np.arange(count), best]
        total, point = 0.0, np.zeros(6)
        for driven in self._driven:                  # each actuator: its best contact, if it pushes
            winner = driven[np.argmax(values[driven])]
            if values[winner] > 0.0:
                total += values[winner]
                point += self._generators[winner, best[winner]]
        return np.array([total]), point[None]

    # -- explicit reference ------------------------------------------------------------
    def explicit_points(self) -> np.ndarray:
        """All points whose hull is the linearised GWS, by the explicit construction.

        GWS_S: the primitive wrenches and the origin. GWS_F and GWS_U: the Minkowski sum
        (all combinations) of the contact or actuator sets, O(edges^contacts) points.
        For references and benchmarks; use :meth:`support` for real work.
        """
        if self._generators is None:
            raise InvalidInputError("the explicit construction needs linearised cones (give edges)")
        origin = np.zeros((1, 6))
        if self.kind == "S":
            return np.vstack([self._generators.reshape(-1, 6), origin])
        if self.kind == "F":
            groups = [np.vstack([g, origin]) for g in self._generators]
        else:
            groups = [np.vstack([self._generators[row].reshape(-1, 6), origin])
                      for row in self.actuation_matrix if row.any()]
        return minkowski_sum(groups)


class SupportSum:
    """The Minkowski sum of convex sets known by their supports: h = sum of the supports, the
    maximisers summed. Two hands on independent actuators (a block actuation matrix) have
    GWS_U(pair) = GWS_U(left) (+) GWS_U(right)."""

    def __init__(self, *parts: Support):
        if not parts or len({part.dimension for part in parts}) != 1:
            raise InvalidInputError("a support sum needs one or more sets of one dimension")
        self.parts = parts
        self.dimension = parts[0].dimension

    def support(self, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        directions = np.atleast_2d(np.asarray(directions, dtype=float))
        values, points = self.parts[0].support(directions)
        for part in self.parts[1:]:
            more_values, more_points = part.support(directions)
            values, points = values + more_values, points + more_points
        return values, points


def minkowski_sum(point_sets: list[np.ndarray]) -> np.ndarray:
    """All sums p_1 + ... + p_k with p_j from point_sets[j]: (prod of sizes, d)."""
    total = point_sets[0]
    for points in point_sets[1:]:
        total = (total[:, None, :] + points[None, :, :]).reshape(-1, total.shape[1])
    return total


__all__ = ["KINDS", "Support", "PointSet", "GraspWrenchSpace", "SupportSum", "contact_wrench_generators",
           "minkowski_sum"]
