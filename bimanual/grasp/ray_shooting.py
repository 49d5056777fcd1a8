"""Q-alpha: the largest wrench a grasp resists along a task direction (Sundaram et al., III-C).

Q-alpha is the largest s >= 0 with s d/|d| in the wrench space K. The enhanced ray-shooting
algorithm (Alg. 1 and 2, eqs. 4-16) keeps a simplex V of points of K crossed by the ray,
finds the facet where the ray leaves it (eqs. 10-12), asks the support function for the
farthest point of K along that facet's normal (eqs. 13, 16) and swaps it in (eq. 14) until
the facet supports K (eq. 15). No friction cone needs linearising: any support object works.

The seed starts from a simplex holding the origin inside, which exists only for a
force-closure grasp. Here a pivoting phase finds such a simplex from support points; when
the origin turns out to lie on the boundary of K (no force closure, Q-alpha may still be
positive along directions that point into K) the same question is answered exactly by
column generation over support points with a small linear program.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from bimanual.errors import InvalidInputError
from bimanual.grasp.wrench_space import Support


@dataclass(frozen=True)
class RayResult:
    """Q-alpha along one direction.

    value: s, the resisted wrench magnitude along the unit direction (N, or N with torques
        scaled by rho), >= 0.
    normal: (d,) normal of K's supporting facet at s d (the dual point u with u . x <= 1
        on K when found by the simplex, unit otherwise).
    iterations: support queries.
    method: "simplex" (seed's algorithm) or "column-generation" (origin on the boundary).
    """

    value: float
    normal: np.ndarray
    iterations: int
    method: str


class _OriginNotInside(Exception):
    pass


def unit_direction(direction, dimension: int = 6) -> np.ndarray:
    """The direction as a unit vector; InvalidInputError for a zero, NaN or wrong-size one."""
    direction = np.asarray(direction, dtype=float).reshape(-1)
    if direction.shape != (dimension,):
        raise InvalidInputError(f"a direction needs {dimension} components, got {direction.size}")
    if not np.all(np.isfinite(direction)):
        raise InvalidInputError("the direction contains NaN or infinity")
    length = np.linalg.norm(direction)
    if length < 1e-12:
        raise InvalidInputError("the direction is a zero vector")
    return direction / length


@lru_cache(maxsize=8)
def regular_simplex_directions(dimension: int) -> np.ndarray:
    """d + 1 unit vectors summing to zero (the vertices of a regular simplex), (d + 1, d)."""
    centred = np.eye(dimension + 1) - 1.0 / (dimension + 1)
    basis = np.linalg.svd(centred)[2][:dimension]       # orthonormal basis of the hyperplane
    vertices = centred @ basis.T
    vertices /= np.linalg.norm(vertices, axis=1, keepdims=True)
    vertices.flags.writeable = False
    return vertices


@lru_cache(maxsize=8)
def rotated_simplex_directions(dimension: int, count: int = 3) -> tuple[np.ndarray, ...]:
    """Fixed pseudo-random rotations of the regular simplex, to retry a flat start."""
    rotations = np.random.default_rng(0)
    regular = regular_simplex_directions(dimension)
    return tuple(regular @ np.linalg.qr(rotations.normal(size=(dimension, dimension)))[0] for _ in range(count))


def _barycentric_inverse(vertices: np.ndarray) -> np.ndarray:
    """inv([V^T; 1^T]) for a simplex V (d + 1, d); raises _OriginNotInside when it is flat.

    Row j of the inverse, w, is the affine function w[:d] . x + w[d] that is 1 at vertex j and
    0 on the opposite facet; column d holds the barycentric coordinates of the origin.
    """
    system = np.vstack([vertices.T, np.ones((1, len(vertices)))])
    try:
        inverse = np.linalg.inv(system)
    except np.linalg.LinAlgError:
        raise _OriginNotInside from None
    scale = max(float(np.max(np.abs(vertices))), 1e-300)
    if not np.all(np.isfinite(inverse)) or np.max(np.abs(inverse)) * scale > 1e12:
        raise _OriginNotInside   # a flat simplex: K may be flat, let the LP decide
    return inverse


def aligned_simplex_directions(direction: np.ndarray) -> np.ndarray:
    """Regular simplex directions reflected so that the first one is the ray's direction."""
    directions = regular_simplex_directions(len(direction))
    mirror = directions[0] - direction
    length = np.linalg.norm(mirror)
    if length < 1e-12:
        return directions
    mirror /= length
    return directions - 2.0 * np.outer(directions @ mirror, mirror)


def _simplex_around_origin(space: Support, direction: np.ndarray, tolerance: float,
                           max_pivots: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Points of K (d + 1, d) whose simplex holds the origin inside, by pivoting.

    While the origin lies beyond the facet opposite vertex j (barycentric coordinate
    lambda_j <= 0), vertex j is replaced by the support point along that facet's outward
    normal. If K itself does not reach past that facet, the origin is not inside K.
    Returns the vertices, their barycentric inverse and the pivots made.
    """
    dimension = space.dimension
    size = 1e-300
    starts = (aligned_simplex_directions(direction), regular_simplex_directions(dimension),
              *rotated_simplex_directions(dimension))
    for start in starts:   # a flat start (support points repeat) is retried rotated
        _, vertices = space.support(start)
        vertices = np.array(vertices)
        size = max(float(np.max(np.abs(vertices))), 1e-300)
        try:
            inverse = _barycentric_inverse(vertices)
            break
        except _OriginNotInside:
            continue
    else:
        raise _OriginNotInside
    for pivot in range(max_pivots):
        weights = inverse[:, dimension]
        j = int(np.argmin(weights))
        if weights[j] > 1e-12:
            return vertices, inverse, pivot
        outward = -inverse[j, :dimension]               # away from vertex j, past the origin
        value, point = space.support(outward[None])
        if value[0] <= tolerance * size * np.linalg.norm(outward):
            raise _OriginNotInside                      # K lies in u.x <= 0: origin on its boundary
        vertices, inverse = _replace_vertex(vertices, inverse, j, point[0])
    raise _OriginNotInside


def _replace_vertex(vertices: np.ndarray, inverse: np.ndarray, j: int, point: np.ndarray):
    """Swap vertex j for point (in place), updating inv([V^T; 1^T]) by Sherman-Morrison."""
    moved = inverse[:, :-1] @ (point - vertices[j])
    denominator = 1.0 + moved[j]
    vertices[j] = point
    if abs(denominator) < 1e-8:
        return vertices, _barycentric_inverse(vertices)
    return vertices, inverse - moved[:, None] * (inverse[j] / denominator)[None, :]


def in_simplex(vertices: np.ndarray, weights: np.ndarray, point: np.ndarray, tolerance: float = 1e-9) -> bool:
    """Whether ``point`` is the convex combination ``weights`` (>= 0, summing to 1) of the
    simplex's ``vertices`` (d + 1, d), checked on the vertices to ``tolerance`` (relative)."""
    scale = max(float(np.max(np.abs(vertices))), float(np.max(np.abs(point))), 1e-300)
    return bool(np.all(weights >= -tolerance) and abs(weights.sum() - 1.0) <= tolerance
                and np.max(np.abs(weights @ vertices - point)) <= tolerance * scale)


def _ray_shoot_simplex(space: Support, direction: np.ndarray, tolerance: float,
                       max_iterations: int) -> RayResult:
    vertices, inverse, pivots = _simplex_around_origin(space, direction, tolerance, max_pivots=100)
    dimension = space.dimension
    target = np.append(direction, 0.0)
    for iteration in range(1, max_iterations + 1):
        # With B = [V^T; 1^T], the ray's point s d has barycentric coordinates
        # lambda(s) = B^-1 (s d, 1) = s x + y. Facet j (all vertices but j, eq. 10) is where
        # lambda_j = 0; the ray leaves the simplex through the facet whose coordinate falls
        # to zero first: s_j = -y_j / x_j, smallest over x_j < 0 (eqs. 11-12, where
        # sum(c_j) = 1 / s_j). This is the ratio test of the simplex method.
        x = inverse @ target
        falling = x < -1e-15 * np.abs(x).max()
        if not falling.any():
            raise _OriginNotInside                                 # rounding: let the LP decide
        crossings = np.where(falling, -inverse[:, dimension] / np.where(falling, x, -1.0), np.inf)
        j = int(np.argmin(crossings))                              # the exit facet
        value = float(crossings[j])
        row = inverse[j]
        normal = -row[:dimension] / row[dimension]                 # eq. 13: u . a_k = 1 on facet j
        projection, point = space.support(normal[None])            # eq. 16
        if projection[0] - 1.0 <= tolerance:                       # eq. 15
            # the support query bounds K by u . w <= 1 + tol (an upper bound); s d is a point of
            # K only where the vertices themselves hold it (a lower bound): checked on them, not
            # on the inverse, which Sherman-Morrison updates may have let drift
            if not in_simplex(vertices, inverse[:, dimension] + value * x, value * direction):
                raise _OriginNotInside                             # let the LP decide
            return RayResult(value, normal, iteration + pivots, "simplex")
        vertices, inverse = _replace_vertex(vertices, inverse, j, point[0])   # eq. 14
    raise _OriginNotInside                  # no supporting facet in max_iterations (cycling): let the LP decide


def _ray_shoot_columns(space: Support, direction: np.ndarray, tolerance: float,
                       max_iterations: int) -> RayResult:
    """max s with s d in K (0 in K) as the dual LP min mu s.t. u.d = 1, u.w <= mu for the
    support points w found so far, mu >= 0; a new point enters while h(u) > mu."""
    from scipy.optimize import linprog

    dimension = space.dimension
    start = np.vstack([np.eye(dimension), -np.eye(dimension), direction[None]])
    values, columns = space.support(start)
    size = max(float(np.max(np.abs(values))), 1e-300)
    cost = np.zeros(dimension + 1)
    cost[-1] = 1.0
    equality = np.append(direction, 0.0)[None]
    bounds = [(None, None)] * dimension + [(0.0, None)]
    for iteration in range(1, max_iterations + 1):
        inequality = np.hstack([columns, -np.ones((len(columns), 1))])
        result = linprog(cost, A_ub=inequality, b_ub=np.zeros(len(columns)), A_eq=equality, b_eq=[1.0],
                         bounds=bounds, method="highs")
        if result.status != 0:
            raise InvalidInputError(f"the Q-alpha linear program failed: {result.message}")
        normal, bound = result.x[:dimension], float(result.x[-1])
        value, point = space.support(normal[None])
        if value[0] <= bound + tolerance * max(size, 1.0) * max(1.0, np.linalg.norm(normal)):
            return RayResult(bound, normal, iteration, "column-generation")
        columns = np.vstack([columns, point])
    return RayResult(bound, normal, max_iterations, "column-generation")


def q_alpha(space: Support, direction, tolerance: float = 1e-9, max_iterations: int = 500) -> RayResult:
    """Q-alpha of a wrench space K (holding the origin) along ``direction`` (any length).

    Args:
        space: GraspWrenchSpace, PointSet (OWS), or any support object.
        direction: (6,) task wrench direction; only its direction matters.
        tolerance: exit when the farthest projection p along the facet normal is <= 1 + tol.
        max_iterations: support queries of the simplex before column generation decides (a cycling
            simplex), and of column generation before it returns its bound.
    """
    direction = unit_direction(direction, space.dimension)
    try:
        return _ray_shoot_simplex(space, direction, tolerance, max_iterations)
    except (_OriginNotInside, np.linalg.LinAlgError):
        return _ray_shoot_columns(space, direction, tolerance, max_iterations)
