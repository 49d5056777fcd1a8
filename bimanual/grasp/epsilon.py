"""Q-epsilon: the radius of the largest origin-centred ball inside a wrench space.

For a convex K holding the origin, epsilon = min over unit u of h_K(u) when that is positive,
and 0 otherwise (no force closure). Two ways to get it:

* :func:`epsilon_incremental` grows an inner hull P of K with support queries along the normal
  of P's weakest facet until that facet also supports K (in the spirit of the incremental GWS
  algorithm, seed 003 ref. [16]). P is inside K, so its weakest facet offset b is a lower bound;
  when h_K(u) = b the bound is tight. For linearised cones K is a polytope and the loop ends
  exactly at a vertex set; for exact cones it converges to the tolerance.
* :func:`epsilon_qhull` takes every point explicitly (qhull), the reference for tests.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from bimanual.grasp.wrench_space import Support


@dataclass(frozen=True)
class EpsilonResult:
    """Q-epsilon of a wrench space.

    value: the ball radius (wrench units: N with unit-free torques scaled by rho), >= 0.
    direction: (6,) unit outward normal of the weakest facet (the worst wrench direction).
    iterations: support queries after the start set.
    """

    value: float
    direction: np.ndarray
    iterations: int
    vertices: np.ndarray | None = field(default=None, compare=False, repr=False)   # the inner hull's, at the end

    @property
    def force_closure(self) -> bool:
        return self.value > 0.0


def start_directions(dimension: int = 6) -> np.ndarray:
    """The +-axis directions, (2d, d): a small start set keeps the inner hull small."""
    return np.vstack([np.eye(dimension), -np.eye(dimension)])


def _full_dimensional(points: np.ndarray, scale: float) -> bool:
    centred = points - points.mean(axis=0)
    singular = np.linalg.svd(centred, compute_uv=False)
    return singular[-1] > 1e-9 * max(scale, 1e-300)


class _InnerHull:
    """conv of a growing point set: built by qhull, grown by beneath-beyond insertion.

    The hull is kept as simplicial facets (qhull's triangulated output, "Qt") with their
    outward unit normals and offsets. A new point removes the facets it sees and joins the
    horizon, the ridges those facets share with the rest, to itself: a few small array
    operations instead of a qhull rebuild of every vertex (seed 002's Q_p and the GWS in
    newtons grow by 1-5 vertices a step on hulls of thousands of facets). An insertion whose
    result is not a closed hull with every vertex beneath every new facet (rounding on a
    nearly flat horizon) falls back to a qhull rebuild, as does qhull's own refusal (then with
    joggled input, "QJ"). scipy's incremental qhull mode is not used: on nearly degenerate 6D
    input its add_points can end the whole process (qhull's exit code 5) instead of raising."""

    def __init__(self, points: np.ndarray):
        self.points = np.unique(points, axis=0)
        self._rebuild()

    def _rebuild(self):
        try:
            hull = ConvexHull(self.points, qhull_options="Qt")
        except QhullError:
            hull = ConvexHull(self.points, qhull_options="QJ")
        vertices = np.unique(hull.simplices)
        index_of = np.full(len(self.points), -1, dtype=np.int64)
        index_of[vertices] = np.arange(len(vertices))
        self.points = self.points[vertices]
        self.facets = index_of[hull.simplices]                   # (k, d) vertex indices
        self.equations = hull.equations                          # (k, d + 1): n . x + e <= 0 inside
        self.interior = self.points.mean(axis=0)                 # stays inside: the hull only grows
        self.scale = float(np.max(np.abs(self.points)))

    @property
    def vertices(self) -> np.ndarray:
        return self.points[np.unique(self.facets)]

    def add(self, points: np.ndarray):
        for k, point in enumerate(points):
            if not self._insert(point):
                self.points = np.vstack([self.points, points[k:]])
                self._rebuild()
                return

    def _insert(self, point: np.ndarray) -> bool:
        """Beneath-beyond: True when the point was inside or joined the hull, False when the
        new facets do not make a valid hull (the caller rebuilds)."""
        tolerance = 1e-12 * self.scale
        visible = self.equations[:, :-1] @ point + self.equations[:, -1] > tolerance
        if not visible.any():
            return True
        horizon = _horizon(self.facets[visible], len(self.points) + 1)
        if horizon is None:
            return False
        self.points = np.vstack([self.points, point])
        facets = np.hstack([horizon, np.full((len(horizon), 1), len(self.points) - 1)])
        equations = self._equations(self.points[facets])
        if equations is None:
            self.points = self.points[:-1]
            return False
        self.facets = np.vstack([self.facets[~visible], facets])
        self.equations = np.vstack([self.equations[~visible], equations])
        return True

    def _equations(self, corners: np.ndarray) -> np.ndarray | None:
        """(h, d + 1) outward hyperplanes of new simplices (h, d, d) with every vertex beneath,
        or None. A flat simplex (a flat horizon ridge of qhull's triangulation joined to the
        point) has no hyperplane of its own; it takes one of a proper new facet that holds
        its corners, as its parent facet would."""
        from bimanual.grasp.hull_kernels import orthogonal    # numba: loaded by the first insertion

        tolerance = 1e-12 * self.scale
        edges = corners[:, 1:] - corners[:, :1]                             # (h, d - 1, d)
        normals = orthogonal(edges)
        size = np.prod(np.linalg.norm(edges, axis=2), axis=1)
        flat = np.linalg.norm(normals, axis=1) <= 1e-10 * size
        proper = ~flat
        if not proper.any():
            return None
        normals[proper] /= np.linalg.norm(normals[proper], axis=1, keepdims=True)
        offsets = np.einsum("ij,ij->i", normals, corners[:, 0])
        flip = normals @ self.interior > offsets
        normals[flip], offsets[flip] = -normals[flip], -offsets[flip]
        if flat.any():
            flat_corners = corners[flat]
            heights = np.abs(flat_corners.reshape(-1, corners.shape[2]) @ normals[proper].T - offsets[proper])
            holding = heights.reshape(len(flat_corners), corners.shape[1], -1).max(axis=1) <= 1e3 * tolerance
            if not holding.any(axis=1).all():
                return None
            parent = np.flatnonzero(proper)[np.argmax(holding, axis=1)]
            normals[flat], offsets[flat] = normals[parent], offsets[parent]
        if (offsets - normals @ self.interior <= tolerance).any():
            return None
        return np.hstack([normals, -offsets[:, None]])


def _horizon(seen: np.ndarray, base: int) -> np.ndarray | None:
    """The ridges (r, d - 1) of the facets (v, d) that no other of them shares, or None when
    the facets do not form a patch of a closed hull (a ridge held by more than two)."""
    dimension = seen.shape[1]
    ridges = np.sort(seen[:, _leave_one_out(dimension)].reshape(-1, dimension - 1), axis=1)
    if base ** (dimension - 1) < 2 ** 62:
        keys = ridges @ (base ** np.arange(dimension - 1, dtype=np.int64))
        _, first, counts = np.unique(keys, return_index=True, return_counts=True)
    else:
        _, first, counts = np.unique(ridges, axis=0, return_index=True, return_counts=True)
    if np.any(counts > 2) or np.count_nonzero(counts == 1) < dimension:
        return None
    return ridges[first[counts == 1]]


@lru_cache(maxsize=8)
def _leave_one_out(dimension: int) -> np.ndarray:
    """(d, d - 1) column indices: row k is every index but k."""
    return np.array([[j for j in range(dimension) if j != k] for k in range(dimension)])


def epsilon_incremental(space: Support, tolerance: float = 1e-10, max_iterations: int = 2000,
                        batch: int = 10, start: np.ndarray | None = None) -> EpsilonResult:
    """Q-epsilon by incremental hull growth along the weakest facet (see the module doc).

    Args:
        space: a support object (a GraspWrenchSpace, a PointSet, ...).
        tolerance: stop when the upper bound min h_K(u) and the lower bound b (weakest facet
            offset of the inner hull) are within tolerance * size, size the largest support
            value found. Linearised cones end exactly; exact cones converge slowly in 6D, so
            ask them for about 1e-4.
        max_iterations: hull rebuilds before returning the lower bound reached.
        batch: facets grown per rebuild, the weakest first (1: the plain one-facet method).
        start: (k, d) points known to lie in K, added to the start set (e.g. the vertices of a
            larger set's hull that K keeps: the loop then only checks and mends that hull).
    """
    dimension = space.dimension
    directions = start_directions(dimension)
    values, points = space.support(directions)
    size = float(np.max(np.abs(values)))
    if size <= 0.0:
        return EpsilonResult(0.0, directions[0], 0)
    points = np.vstack([points, np.zeros((1, dimension)), *([] if start is None else [np.asarray(start, float)])])
    if np.min(values) <= tolerance * size:
        # Some direction u has h(u) <= 0: the origin is on the boundary of K.
        worst = int(np.argmin(values))
        return EpsilonResult(0.0, directions[worst], 0)
    if not _full_dimensional(points, size):
        # The axis support points may share a hyperplane: widen the start before deciding K is flat.
        more = np.random.default_rng(0).normal(size=(8 * dimension, dimension))
        more_values, more_points = space.support(more / np.linalg.norm(more, axis=1, keepdims=True))
        points = np.vstack([points, more_points])
        if np.min(more_values) <= tolerance * size or not _full_dimensional(points, size):
            return EpsilonResult(0.0, directions[0], 0)
    hull = _InnerHull(points)
    lower, upper, best_normal = -np.inf, np.inf, directions[0]
    iteration, previous = 0, None
    for iteration in range(1, max_iterations + 1):
        offsets = -hull.equations[:, -1]
        weakest = np.argsort(offsets)[:batch]             # the weakest facet first
        normal, bound = hull.equations[weakest[0], :-1].copy(), float(offsets[weakest[0]])
        if previous is not None and np.allclose(previous, normal, rtol=0, atol=1e-12):
            break  # the new points did not move the weakest facet: rounding has the last word
        previous = normal
        lower = max(lower, bound)  # the inner hull only grows: its bound never drops
        values, points = space.support(hull.equations[weakest, :-1])
        if values[0] < upper:
            upper, best_normal = float(values[0]), normal
        if upper - lower <= tolerance * size or upper <= tolerance * size:
            break
        # grow along the few weakest facets at once: fewer qhull rebuilds, the same end
        growing = values - offsets[weakest] > tolerance * size
        hull.add(np.unique(points[growing], axis=0))
    return EpsilonResult(max(lower, 0.0) if upper > tolerance * size else 0.0, best_normal, iteration, hull.vertices)


def epsilon_qhull(points: np.ndarray) -> float:
    """Q-epsilon of conv(points) by one qhull call: the smallest facet offset, or 0.

    Returns 0 when the origin is not strictly inside or the hull is flat (no force closure).
    """
    points = np.asarray(points, dtype=float)
    scale = float(np.max(np.abs(points))) if points.size else 0.0
    if scale == 0.0 or len(points) <= points.shape[1] or not _full_dimensional(points, scale):
        return 0.0
    try:
        hull = ConvexHull(points)
    except QhullError:
        return 0.0
    return max(float(np.min(-hull.equations[:, -1])), 0.0)


def hull_volume(points: np.ndarray) -> float:
    """Volume of conv(points) in its ambient dimension; 0 for a flat or too small set."""
    points = np.asarray(points, dtype=float)
    scale = float(np.max(np.abs(points))) if points.size else 0.0
    if scale == 0.0 or len(points) <= points.shape[1] or not _full_dimensional(points, scale):
        return 0.0
    try:
        return float(ConvexHull(points).volume)
    except QhullError:
        return 0.0
