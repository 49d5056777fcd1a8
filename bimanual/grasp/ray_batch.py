"""Q-alpha of many grasp pairs at once: the ray shooting of :mod:`bimanual.grasp.ray_shooting`
compiled, over GWS_U of two hands together (Sundaram et al., III-C, with the block actuation matrix).

A hand's GWS_U with linearised cones is a Minkowski sum over its actuators a of
conv({0} U G_a), G_a the primitive wrenches of the contacts a drives, so its support along u
is ``sum_a max(0, max_{g in G_a} u . g)``; a pair's is the sum of the two hands'. The grasps of
one hand are packed once (:class:`PackedSpaces`: all generators, the actuator of each, where
each grasp's start), and every pair (i, j) is shot along the same task direction in parallel.

The algorithm is the seed's, step for step as in :func:`bimanual.grasp.ray_shooting.q_alpha`:
a pivoting phase finds a simplex of support points around the origin, then the exit facet's
normal is swapped in until it supports the set. A pair for which that fails (the origin on the
boundary of its GWS, a flat start) is answered by the general :func:`q_alpha` instead (its
column generation), so every value is the same as the one-pair function's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from bimanual.grasp.ray_shooting import (
    aligned_simplex_directions,
    regular_simplex_directions,
    rotated_simplex_directions,
    unit_direction,
)
from bimanual.grasp.wrench_space import GraspWrenchSpace
from bimanual.threads import in_ranges

FAILED = -1.0          # a pair the compiled pass leaves to the general algorithm


@dataclass(frozen=True)
class PackedSpaces:
    """The GWS_U of k grasps of one hand, packed: ``generators`` (G, 6) of all grasps,
    ``groups`` (G,) the actuator of each (numbered within its grasp, in generator order),
    ``starts`` (k + 1,) grasp i's generators being starts[i]:starts[i + 1]."""

    generators: np.ndarray
    groups: np.ndarray
    starts: np.ndarray
    spaces: tuple

    @classmethod
    def of(cls, spaces: list[GraspWrenchSpace]) -> "PackedSpaces":
        generators, groups, starts = [], [], [0]
        for space in spaces:
            if space.kind != "U" or space.generators is None:
                raise ValueError("packing needs GWS_U with linearised cones")
            row_of_contact = np.argmax(space.actuation_matrix, axis=0)              # each contact's actuator
            count, per_contact = space.generators.shape[:2]
            generators.append(space.generators.reshape(-1, 6))
            groups.append(np.repeat(row_of_contact, per_contact))
            starts.append(starts[-1] + count * per_contact)
        return cls(np.ascontiguousarray(np.vstack(generators) if generators else np.zeros((0, 6))),
                   np.ascontiguousarray(np.concatenate(groups) if groups else np.zeros(0), dtype=np.int64),
                   np.array(starts, dtype=np.int64), tuple(spaces))


def pair_q_alphas(left: PackedSpaces, right: PackedSpaces, pairs: np.ndarray, direction,
                  tolerance: float = 1e-9, max_iterations: int = 500) -> np.ndarray:
    """Q-alpha (P,) of GWS_U(left[i]) (+) GWS_U(right[j]) along ``direction`` for pairs (P, 2)
    of grasp indices (j = -1: the left grasp alone); the same values as
    ``q_alpha(SupportSum(left_i, right_j), direction)``, in parallel over the pairs."""
    from bimanual.grasp.ray_shooting import q_alpha
    from bimanual.grasp.wrench_space import SupportSum

    direction = unit_direction(direction)
    pairs = np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1, 2)
    starts = np.stack([aligned_simplex_directions(direction), regular_simplex_directions(6),
                       *rotated_simplex_directions(6)])
    values = np.empty(len(pairs))
    in_ranges(_shoot_pairs, len(pairs), left.generators, left.groups, left.starts, right.generators, right.groups,
              right.starts, pairs, direction, np.ascontiguousarray(starts), tolerance, max_iterations, values)
    for p in np.flatnonzero(values == FAILED):
        i, j = pairs[p]
        space = left.spaces[i] if j < 0 else SupportSum(left.spaces[i], right.spaces[j])
        values[p] = q_alpha(space, direction, tolerance, max_iterations).value
    return values


def single_q_alphas(packed: PackedSpaces, grasps: np.ndarray, direction, tolerance: float = 1e-9,
                    max_iterations: int = 500) -> np.ndarray:
    """Q-alpha (K,) of GWS_U of the grasps (K,) of one hand alone, as :func:`pair_q_alphas`."""
    grasps = np.asarray(grasps, dtype=np.int64).reshape(-1)
    return pair_q_alphas(packed, packed, np.column_stack([grasps, np.full_like(grasps, -1)]), direction, tolerance,
                         max_iterations)


@njit(cache=True, nogil=True)
def _support(u, gens_a, groups_a, lo_a, hi_a, gens_b, groups_b, lo_b, hi_b, point, best_value, best_index):
    """Support value along u of the sum of two packed GWS_U (b may be empty); the maximiser in
    ``point`` (6,). best_value, best_index: scratch per actuator."""
    total = 0.0
    for k in range(6):
        point[k] = 0.0
    for part in range(2):
        gens, groups = (gens_a, groups_a) if part == 0 else (gens_b, groups_b)
        lo, hi = (lo_a, hi_a) if part == 0 else (lo_b, hi_b)
        if hi <= lo:
            continue
        groups_count = 0
        for g in range(lo, hi):
            groups_count = max(groups_count, groups[g] + 1)
        for a in range(groups_count):
            best_value[a] = 0.0
            best_index[a] = -1
        for g in range(lo, hi):
            value = 0.0
            for k in range(6):
                value += gens[g, k] * u[k]
            a = groups[g]
            if value > best_value[a]:
                best_value[a] = value
                best_index[a] = g
        for a in range(groups_count):
            if best_index[a] >= 0:
                total += best_value[a]
                for k in range(6):
                    point[k] += gens[best_index[a], k]
    return total


@njit(cache=True, nogil=True)
def _inverse(vertices):
    """inv([V^T; 1^T]) (7, 7), or an empty array when the simplex is flat: Gauss-Jordan with
    partial pivoting, as LAPACK's LU would pivot (written out: numpy.linalg's bindings take
    numba several seconds to compile, for a 7 x 7 system)."""
    system = np.ones((7, 7))
    for r in range(6):            # element by element: see simplex._pivot
        for c in range(7):
            system[r, c] = vertices[c, r]
    scale = max(np.max(np.abs(vertices)), 1e-300)
    inverse = np.eye(7)
    determinant = 1.0
    for c in range(7):
        pivot = c
        for r in range(c + 1, 7):
            if abs(system[r, c]) > abs(system[pivot, c]):
                pivot = r
        if system[pivot, c] == 0.0:
            return np.zeros((0, 0))
        if pivot != c:
            for k in range(7):
                system[c, k], system[pivot, k] = system[pivot, k], system[c, k]
                inverse[c, k], inverse[pivot, k] = inverse[pivot, k], inverse[c, k]
            determinant = -determinant
        value = system[c, c]
        determinant *= value
        for k in range(7):
            system[c, k] /= value
            inverse[c, k] /= value
        for r in range(7):
            if r != c and system[r, c] != 0.0:
                factor = system[r, c]
                for k in range(7):
                    system[r, k] -= factor * system[c, k]
                    inverse[r, k] -= factor * inverse[c, k]
    if abs(determinant) < 1e-300 or not np.all(np.isfinite(inverse)) or np.max(np.abs(inverse)) * scale > 1e12:
        return np.zeros((0, 0))
    return inverse


@njit(cache=True, nogil=True)
def _replace(vertices, inverse, j, point):
    """Swap vertex j for point, updating the inverse by Sherman-Morrison (or afresh)."""
    step = point - vertices[j]
    moved = np.zeros(7)
    for r in range(7):
        for k in range(6):
            moved[r] += inverse[r, k] * step[k]
    denominator = 1.0 + moved[j]
    for k in range(6):
        vertices[j, k] = point[k]
    if abs(denominator) < 1e-8:
        return _inverse(vertices)
    updated = np.empty((7, 7))
    for r in range(7):                 # inverse - outer(moved, inverse[j] / denominator), written out
        scale = moved[r] / denominator
        for c in range(7):
            updated[r, c] = inverse[r, c] - scale * inverse[j, c]
    return updated


@njit(cache=True, nogil=True)
def _shoot(gens_a, groups_a, lo_a, hi_a, gens_b, groups_b, lo_b, hi_b, direction, starts, tolerance,
           max_iterations):
    best_value = np.zeros(max(hi_a - lo_a, hi_b - lo_b) + 1)
    best_index = np.zeros(max(hi_a - lo_a, hi_b - lo_b) + 1, dtype=np.int64)
    point = np.zeros(6)
    vertices = np.zeros((7, 6))
    inverse = np.zeros((0, 0))
    size = 1e-300
    for s in range(starts.shape[0]):                 # a flat start is retried rotated
        for v in range(7):
            _support(starts[s, v], gens_a, groups_a, lo_a, hi_a, gens_b, groups_b, lo_b, hi_b, point,
                     best_value, best_index)
            for k in range(6):
                vertices[v, k] = point[k]
        size = max(np.max(np.abs(vertices)), 1e-300)
        inverse = _inverse(vertices)
        if inverse.shape[0] == 7:
            break
    if inverse.shape[0] != 7:
        return FAILED
    for _ in range(100):                             # pivot until the origin is inside
        j = np.argmin(inverse[:, 6])
        if inverse[j, 6] > 1e-12:
            break
        outward = -inverse[j, :6].copy()
        value = _support(outward, gens_a, groups_a, lo_a, hi_a, gens_b, groups_b, lo_b, hi_b, point,
                         best_value, best_index)
        if value <= tolerance * size * np.sqrt(np.sum(outward * outward)):
            return FAILED                            # the origin on the boundary: column generation decides
        inverse = _replace(vertices, inverse, j, point.copy())
        if inverse.shape[0] != 7:
            return FAILED
    else:
        return FAILED
    target = np.zeros(7)
    for k in range(6):
        target[k] = direction[k]
    value = 0.0
    for _ in range(max_iterations):
        x = np.zeros(7)
        for r in range(7):                           # inverse @ target, target = (direction, 0)
            for k in range(6):
                x[r] += inverse[r, k] * target[k]
        limit = -1e-15 * np.max(np.abs(x))
        j, value = np.int64(-1), np.inf        # np.int64: not a literal (one compiled _replace)
        for k in range(7):
            if x[k] < limit:
                crossing = -inverse[k, 6] / x[k]
                if crossing < value:
                    j, value = k, crossing
        if j < 0:
            return FAILED
        normal = -inverse[j, :6] / inverse[j, 6]
        projection = _support(normal, gens_a, groups_a, lo_a, hi_a, gens_b, groups_b, lo_b, hi_b, point,
                              best_value, best_index)
        if projection - 1.0 <= tolerance:
            return value if _certified(vertices, inverse, x, value, direction) else FAILED
        inverse = _replace(vertices, inverse, j, point.copy())
        if inverse.shape[0] != 7:
            return FAILED
    return FAILED                                    # no supporting facet in max_iterations (cycling)


@njit(cache=True, nogil=True)
def _certified(vertices, inverse, x, value, direction):
    """Whether s = value is exact. The support query bounded the set by the facet's plane (an
    upper bound); s d is a point of the set only where the simplex's vertices themselves hold
    it: barycentric weights inverse[:, 6] + s x >= 0, summing to 1, that rebuild s d from the
    vertices (a lower bound, checked on them, not on the drifting inverse). A simplex that
    fails goes to column generation."""
    weights = np.empty(7)
    total = 0.0
    for k in range(7):
        weights[k] = inverse[k, 6] + value * x[k]
        if weights[k] < -1e-9:
            return False
        total += weights[k]
    if value < 0.0 or abs(total - 1.0) > 1e-9:
        return False
    scale = max(np.max(np.abs(vertices)), abs(value), 1e-300)
    for c in range(6):
        rebuilt = 0.0
        for k in range(7):
            rebuilt += weights[k] * vertices[k, c]
        if abs(rebuilt - value * direction[c]) > 1e-9 * scale:
            return False
    return True


@njit(cache=True, nogil=True)
def _shoot_pairs(first, last, gens_a, groups_a, starts_a, gens_b, groups_b, starts_b, pairs, direction, starts,
                 tolerance, max_iterations, out):
    """out[p] for the pairs p in [first, last) (see pair_q_alphas; bimanual.threads runs the ranges)."""
    for p in range(first, last):
        i, j = pairs[p, 0], pairs[p, 1]
        lo_b, hi_b = (starts_b[j], starts_b[j + 1]) if j >= 0 else (0, 0)
        out[p] = _shoot(gens_a, groups_a, starts_a[i], starts_a[i + 1], gens_b, groups_b, lo_b, hi_b, direction,
                        starts, tolerance, max_iterations)
