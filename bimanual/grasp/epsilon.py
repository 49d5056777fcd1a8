"""Q-epsilon: the radius of the largest origin-centred ball inside a wrench space.

For a convex K holding the origin, epsilon = min over unit u of h_K(u) when that is positive,
and 0 otherwise (no force closure). Two ways to get it:

* :func:`epsilon_incremental` grows an inner hull P of K with support queries along the normal
  of P's weakest facet until that facet also supports K (in the spirit of the incremental GWS
  algorithm, Sundaram et al. ref. [16]). P is inside K, so its weakest facet offset b is a lower bound;
  when h_K(u) = b the bound is tight. For linearised cones K is a polytope and the loop ends
  exactly at a vertex set; for exact cones it converges to the tolerance.
* :func:`epsilon_qhull` takes every point explicitly (qhull), the reference for tests.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import factorial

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
    horizon, the ridges those facets share with the rest, to itself (compiled:
    :func:`bimanual.grasp.hull_kernels.insert_point`, in arrays with room to grow), instead
    of a qhull rebuild of every vertex (the transfer-quality paper's Q_p and the GWS in newtons grow by 1-5
    vertices a step on hulls of thousands of facets). An insertion whose result is not a
    closed hull with every vertex beneath every new facet (rounding on a nearly flat horizon)
    falls back to a qhull rebuild, as does qhull's own refusal (then with joggled input,
    "QJ"). scipy's incremental qhull mode is not used: on nearly degenerate 6D input its
    add_points can end the whole process (qhull's exit code 5) instead of raising."""

    def __init__(self, points: np.ndarray):
        self._rebuild(np.unique(points, axis=0))

    def _rebuild(self, points: np.ndarray):
        try:
            hull = ConvexHull(points, qhull_options="Qt")
        except QhullError:
            hull = ConvexHull(points, qhull_options="QJ")
        vertices = np.unique(hull.simplices)
        index_of = np.full(len(points), -1, dtype=np.int64)
        index_of[vertices] = np.arange(len(vertices))
        self._points = np.zeros((2 * len(vertices) + 16, points.shape[1]))
        self._points[:len(vertices)] = points[vertices]
        self._point_count = len(vertices)
        facets = np.sort(index_of[hull.simplices], axis=1)      # (k, d) vertex indices, rows sorted
        self._facets, self._equations = _dead_rows(2 * len(facets) + 64, facets.shape[1])
        self._facets[:len(facets)], self._equations[:len(facets)] = facets, hull.equations
        self._facet_count = self._alive_count = len(facets)
        self.interior = self.points.mean(axis=0)                 # stays inside: the hull only grows
        self.scale = float(np.max(np.abs(self.points)))

    @property
    def points(self) -> np.ndarray:
        return self._points[:self._point_count]

    @property
    def _alive(self) -> np.ndarray:
        return np.isfinite(self._equations[:self._facet_count, -1])

    @property
    def facets(self) -> np.ndarray:
        """(k, d) vertex indices of the facets, into :attr:`points`."""
        return self._facets[:self._facet_count][self._alive]

    @property
    def equations(self) -> np.ndarray:
        """(k, d + 1) facet hyperplanes, n . x + e <= 0 inside, n a unit vector."""
        return self._equations[:self._facet_count][self._alive]

    @property
    def vertices(self) -> np.ndarray:
        return self.points[np.unique(self.facets)]

    def weakest(self) -> np.ndarray:
        """(d + 1,) the hyperplane of the facet nearest the origin (dead rows are at +inf)."""
        return self._equations[np.argmin(-self._equations[:self._facet_count, -1])]

    def add(self, points: np.ndarray):
        from bimanual.grasp import hull_kernels as kernels    # numba: loaded by the first insertion

        for k, point in enumerate(points):
            if self._point_count == len(self._points):
                self._points = np.vstack([self._points, np.zeros_like(self._points)])
            self._points[self._point_count] = point
            while True:
                outcome, facet_count, gained = kernels.insert_point(
                    self._points, self._point_count, self._facets, self._equations, self._facet_count,
                    self.interior, 1e-12 * self.scale)
                if outcome != kernels.NO_ROOM:
                    break
                self._grow()
            if outcome == kernels.INVALID:
                self._rebuild(np.vstack([self.points, points[k:]]))
                return
            if outcome == kernels.INSERTED:
                self._point_count += 1
                self._facet_count, self._alive_count = facet_count, self._alive_count + gained
                if facet_count > 2 * self._alive_count + 64:
                    self._compact()

    def _grow(self):
        facets, equations = _dead_rows(len(self._facets), self._facets.shape[1])
        self._facets, self._equations = np.vstack([self._facets, facets]), np.vstack([self._equations, equations])

    def _compact(self):
        alive = self._alive
        kept = int(alive.sum())
        self._facets[:kept] = self._facets[:self._facet_count][alive]
        self._equations[:kept] = self._equations[:self._facet_count][alive]
        self._facets[kept:self._facet_count], self._equations[kept:self._facet_count] = \
            _dead_rows(self._facet_count - kept, self._facets.shape[1])
        self._facet_count = self._alive_count = kept


def _spanning_points(space: Support, points: np.ndarray, size: float,
                     tolerance: float) -> tuple[np.ndarray, np.ndarray | None]:
    """``points`` (in K) grown until they span K's dimension: while their affine hull is flat,
    the support points along the directions u orthogonal to it are added. K itself is flat
    along u exactly when its width h(u) + h(-u) is 0, and the origin is not inside K when h(u)
    <= 0 for some u. (The support points along the axes may share a hyperplane although K
    does not, e.g. when one contact's force limit dominates.) Returns (the points, None), or
    (points, such a u) when the origin is not strictly inside K."""
    dimension = points.shape[1]
    for _ in range(dimension):
        _, singular, rows = np.linalg.svd(points - points.mean(axis=0))
        rank = int(np.sum(singular > 1e-9 * max(size, 1e-300)))
        if rank == dimension:
            return points, None
        across = rows[rank:]
        values, found = space.support(np.vstack([across, -across]))
        widths = values[:len(across)] + values[len(across):]
        if np.min(values) <= tolerance * size or np.max(widths) <= 1e-9 * size:
            return points, np.vstack([across, -across])[int(np.argmin(values))]
        points = np.vstack([points, found])
    return points, None


def _dead_rows(count: int, dimension: int) -> tuple[np.ndarray, np.ndarray]:
    """``count`` empty facet rows: vertex indices -1 and the hyperplane n = 0, e = -inf (see
    bimanual.grasp.hull_kernels: no point sees it, its offset is +inf)."""
    equations = np.zeros((count, dimension + 1))
    equations[:, -1] = -np.inf
    return np.full((count, dimension), -1, dtype=np.int64), equations


def epsilon_incremental(space: Support, tolerance: float = 1e-10, max_iterations: int = 2000,
                        start: np.ndarray | None = None) -> EpsilonResult:
    """Q-epsilon by incremental hull growth along the weakest facet (see the module doc).

    Args:
        space: a support object (a GraspWrenchSpace, a PointSet, ...).
        tolerance: stop when the upper bound min h_K(u) and the lower bound b (weakest facet
            offset of the inner hull) are within tolerance * size, size the largest support
            value found. Linearised cones end exactly; exact cones converge slowly in 6D, so
            ask them for about 1e-4.
        max_iterations: hull rebuilds before returning the lower bound reached.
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
    points, flat = _spanning_points(space, points, size, tolerance)
    if flat is not None:
        return EpsilonResult(0.0, flat, 0)
    hull = _InnerHull(points)
    lower, upper, best_normal = -np.inf, np.inf, directions[0]
    iteration, previous = 0, None
    for iteration in range(1, max_iterations + 1):
        weakest = hull.weakest()
        normal, bound = weakest[:-1].copy(), float(-weakest[-1])
        if previous is not None and np.max(np.abs(previous - normal)) <= 1e-12:
            break  # the new points did not move the weakest facet: rounding has the last word
        previous = normal
        lower = max(lower, bound)  # the inner hull only grows: its bound never drops
        values, points = space.support(normal[None])
        if values[0] < upper:
            upper, best_normal = float(values[0]), normal
        if upper - lower <= tolerance * size or upper <= tolerance * size:
            break
        # grow along the weakest facet (one facet a step inserts the fewest points)
        if values[0] - bound > tolerance * size:
            hull.add(points)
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
    """Volume of conv(points) in its ambient dimension; 0 for a flat or too small set.

    qhull triangulates the boundary of the input moved by a fixed random joggle of 1e-9 of the
    largest coordinate ("Qt"; its own joggle, "QJ", when that fails) instead of merging the
    facets that degenerate input makes coplanar (a GWS's cone edges lie in 2-flats, so merging
    is most of an exact hull's time in 6D). The volume is then summed over the simplices
    joining the *given* points of each boundary simplex to the centroid: a point the joggle
    made a vertex lies on the exact boundary, so the sum is the exact hull's volume (to about
    the joggle), in half the time."""
    points = np.asarray(points, dtype=float)
    scale = float(np.max(np.abs(points))) if points.size else 0.0
    if scale == 0.0 or len(points) <= points.shape[1] or not _full_dimensional(points, scale):
        return 0.0
    from bimanual.grasp.hull_kernels import simplex_volume_sum    # numba: loaded by the first volume

    joggle = np.random.default_rng(0).uniform(-1e-9 * scale, 1e-9 * scale, points.shape)
    try:
        simplices = ConvexHull(points + joggle, qhull_options="Qt").simplices
    except QhullError:
        try:
            simplices = ConvexHull(points, qhull_options="QJ").simplices
        except QhullError:
            return 0.0
    points = np.ascontiguousarray(points, dtype=np.float64)      # one compiled layout
    return simplex_volume_sum(points, simplices.astype(np.int64), points.mean(axis=0)) / factorial(points.shape[1])
