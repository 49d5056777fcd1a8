"""The compiled (numba) kernels of the inner hull's growth (:mod:`bimanual.grasp.epsilon`),
apart so that importing the epsilon code does not load numba.

The hull lives in fixed-capacity arrays: ``facets`` (capacity, d) vertex indices, each row
sorted, and ``equations`` (capacity, d + 1) outward unit normals n and offsets e with
n . x + e <= 0 inside. A dead row (a facet removed by an insertion, or spare room) has
n = 0 and e = -inf: no point ever sees it and its offset -e is +inf, so it is never the
weakest facet.
"""

from __future__ import annotations

import numpy as np
from numba import njit

INSIDE, INSERTED, INVALID, NO_ROOM = 0, 1, -1, -2
"""Outcomes of :func:`insert_point`: the point was beneath every facet; it joined the hull;
the new facets would not make a valid hull (the caller rebuilds with qhull); the facet
arrays are too small (the caller grows them and calls again). Nothing is changed unless
the outcome is INSERTED."""


@njit(cache=True, nogil=True)
def _orthogonal(a: np.ndarray, out: np.ndarray, order: np.ndarray, x: np.ndarray) -> None:
    """out (d,): a vector orthogonal to the d - 1 rows of ``a`` (overwritten), scaled as the
    generalised cross product (norm: the rows' parallelotope volume; zero when they are
    dependent): Gaussian elimination with full pivoting, then back substitution. ``order``
    (d,) int64 and ``x`` (d,) are work space (a caller's loop allocates them once)."""
    rows, columns = a.shape
    out[:] = 0.0
    for j in range(columns):
        order[j] = j
    volume = 1.0
    for k in range(rows):
        best, pivot_row, pivot_column = 0.0, k, k
        for i in range(k, rows):
            for j in range(k, columns):
                if abs(a[i, j]) > best:
                    best, pivot_row, pivot_column = abs(a[i, j]), i, j
        if best == 0.0:
            return
        for j in range(columns):
            a[k, j], a[pivot_row, j] = a[pivot_row, j], a[k, j]
        for i in range(rows):
            a[i, k], a[i, pivot_column] = a[i, pivot_column], a[i, k]
        order[k], order[pivot_column] = order[pivot_column], order[k]
        volume *= a[k, k]
        for i in range(k + 1, rows):
            factor = a[i, k] / a[k, k]
            for j in range(k, columns):
                a[i, j] -= factor * a[k, j]
    # the free unknown is the last column: U x = -u, then n = (x, 1) in the pivoted order
    x[:] = 0.0
    x[columns - 1] = 1.0
    for k in range(rows - 1, -1, -1):
        total = a[k, columns - 1]
        for j in range(k + 1, rows):
            total += a[k, j] * x[j]
        x[k] = -total / a[k, k]
    for j in range(columns):
        out[order[j]] = x[j] * abs(volume)          # the last cofactor is +-volume


@njit(cache=True, nogil=True)
def _faces(cells: np.ndarray) -> np.ndarray:
    """(c * k, k - 1): each row of ``cells`` (c, k) with one entry left out, in turn (sorted
    rows give sorted faces)."""
    count, width = cells.shape
    faces = np.empty((count * width, width - 1), dtype=np.int64)
    r = 0
    for f in range(count):
        for leave in range(width):
            c = 0
            for j in range(width):
                if j != leave:
                    faces[r, c] = cells[f, j]
                    c += 1
            r += 1
    return faces


@njit(cache=True, nogil=True)
def _key_counts(keys: np.ndarray) -> np.ndarray:
    """(r,) how often each key occurs: the count at its first place, 0 at its repeats (an
    open-addressing hash table, one pass: a sort costs several times more)."""
    count = len(keys)
    size = 1
    while size < 2 * count:
        size *= 2
    slots = np.full(size, -1, dtype=np.int64)             # the first row with the slot's key
    counts = np.zeros(count, dtype=np.int64)
    for r in range(count):
        slot = (keys[r] * np.int64(-7046029254386353131)) & (size - 1)    # multiplicative hash (wraps)
        while slots[slot] >= 0 and keys[slots[slot]] != keys[r]:
            slot = (slot + 1) & (size - 1)
        if slots[slot] < 0:
            slots[slot] = r
        counts[slots[slot]] += 1
    return counts


@njit(cache=True, nogil=True)
def _multiplicity(rows: np.ndarray, base: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows (r, k) of indices below ``base``: exact integer keys (r,), the last column most
    significant, so that their order is the rows' order, the last column first; and how
    often each row occurs (the count at its first place, 0 at its repeats). Rows too wide
    for 62-bit keys get their rank in that order as key (a stable sort per column)."""
    count, width = rows.shape
    keys = np.zeros(count, dtype=np.int64)
    if float(base) ** width < 2.0 ** 62:
        for r in range(count):
            for j in range(width - 1, -1, -1):
                keys[r] = keys[r] * base + rows[r, j]
        return keys, _key_counts(keys)
    order = np.arange(count)
    for j in range(width):                                # least significant column first, stable
        order = order[np.argsort(rows[order, j], kind="mergesort")]
    rank = 0
    for i in range(count):
        if i > 0:
            for j in range(width):
                if rows[order[i], j] != rows[order[i - 1], j]:
                    rank += 1
                    break
        keys[order[i]] = rank
    return keys, _key_counts(keys)


@njit(cache=True, nogil=True)
def _horizon(facets: np.ndarray, base: int) -> np.ndarray:
    """The ridges (r, d - 1) of the visible facets (v, d) that no other of them shares, rows
    sorted and in key order (see :func:`_multiplicity`); an empty array when the facets are
    not a patch of a closed hull bounded by a closed horizon: a ridge held by more than two
    of them, fewer than d ridges on the horizon, or a horizon pinched at a face (held by
    more than two horizon ridges), where the new facets would not close."""
    dimension = facets.shape[1]
    nothing = np.empty((0, dimension - 1), dtype=np.int64)
    ridges = _faces(facets)
    keys, counts = _multiplicity(ridges, base)
    if np.any(counts > 2):
        return nothing
    single = np.flatnonzero(counts == 1)
    if len(single) < dimension:
        return nothing
    horizon = ridges[single[np.argsort(keys[single])]]
    if np.any(_multiplicity(_faces(horizon), base)[1] > 2):
        return nothing
    return horizon


@njit(cache=True, nogil=True)
def insert_point(points: np.ndarray, point_count: int, facets: np.ndarray, equations: np.ndarray,
                 facet_count: int, interior: np.ndarray, tolerance: float) -> tuple[int, int, int]:
    """Beneath-beyond insertion of ``points[point_count]`` (already written by the caller).

    The facets it sees are removed and the horizon joined to it. A new simplex that is flat
    (a flat horizon ridge of qhull's triangulation joined to the point) has no hyperplane of
    its own; it takes one of a proper new facet that holds its corners, as its parent facet
    would. Returns (outcome, facet rows in use, facets gained: new minus removed); see INSIDE,
    INSERTED, INVALID, NO_ROOM."""
    dimension = points.shape[1]
    point = points[point_count]
    seen = np.empty(facet_count, dtype=np.int64)
    visible_count = 0
    for f in range(facet_count):
        height = equations[f, dimension]
        for j in range(dimension):
            height += equations[f, j] * point[j]
        if height > tolerance:
            seen[visible_count] = f
            visible_count += 1
    if visible_count == 0:
        return INSIDE, facet_count, 0
    visible = seen[:visible_count]
    horizon = _horizon(facets[visible], point_count + 1)
    new_count = len(horizon)
    if new_count == 0:
        return INVALID, facet_count, 0
    if facet_count + max(0, new_count - visible_count) > len(facets):
        return NO_ROOM, facet_count, 0
    normals = np.empty((new_count, dimension))
    offsets = np.empty(new_count)
    flat = np.zeros(new_count, dtype=np.bool_)
    edges = np.empty((dimension - 1, dimension))
    order, work = np.empty(dimension, dtype=np.int64), np.empty(dimension)
    for h in range(new_count):
        base = points[horizon[h, 0]]                      # the simplex's first corner
        size = 1.0
        for k in range(dimension - 1):                    # edges to its other corners, the point last
            corner = points[horizon[h, k + 1]] if k < dimension - 2 else point
            length = 0.0
            for j in range(dimension):
                edges[k, j] = corner[j] - base[j]
                length += edges[k, j] ** 2
            size *= np.sqrt(length)
        _orthogonal(edges, normals[h], order, work)
        norm = np.sqrt(np.sum(normals[h] ** 2))
        if norm <= 1e-10 * size:
            flat[h] = True
            continue
        for j in range(dimension):
            normals[h, j] /= norm
        offsets[h] = np.dot(normals[h], base)
        if np.dot(normals[h], interior) > offsets[h]:
            for j in range(dimension):
                normals[h, j] = -normals[h, j]
            offsets[h] = -offsets[h]
    proper = np.flatnonzero(~flat)
    if len(proper) == 0:
        return INVALID, facet_count, 0
    for h in np.flatnonzero(flat):
        parent = -1
        for k in proper:
            highest = abs(np.dot(normals[k], point) - offsets[k])
            for c in range(dimension - 1):
                highest = max(highest, abs(np.dot(normals[k], points[horizon[h, c]]) - offsets[k]))
            if highest <= 1e3 * tolerance:
                parent = k
                break
        if parent < 0:
            return INVALID, facet_count, 0
        for j in range(dimension):
            normals[h, j] = normals[parent, j]
        offsets[h] = offsets[parent]
    for h in range(new_count):
        if offsets[h] - np.dot(normals[h], interior) <= tolerance:
            return INVALID, facet_count, 0
    # write the new facets over the visible ones, then after the rows in use
    for h in range(new_count):
        row = visible[h] if h < visible_count else facet_count + h - visible_count
        for j in range(dimension - 1):                     # element by element: see simplex._pivot
            facets[row, j] = horizon[h, j]
        facets[row, dimension - 1] = point_count           # the largest index: the row stays sorted
        for j in range(dimension):
            equations[row, j] = normals[h, j]
        equations[row, dimension] = -offsets[h]
    for h in range(new_count, visible_count):
        facets[visible[h]] = -1
        equations[visible[h], :dimension] = 0.0
        equations[visible[h], dimension] = -np.inf
    return INSERTED, facet_count + max(0, new_count - visible_count), new_count - visible_count


@njit(cache=True, nogil=True)
def simplex_volume_sum(points: np.ndarray, simplices: np.ndarray, apex: np.ndarray) -> float:
    """Sum over the rows of ``simplices`` (k, d) of |det(points[row] - apex)|: d! times the
    volume of the simplices joining each to ``apex`` (Gaussian elimination, partial pivoting)."""
    dimension = points.shape[1]
    a = np.empty((dimension, dimension))
    total = 0.0
    for s in range(simplices.shape[0]):
        for i in range(dimension):
            for j in range(dimension):
                a[i, j] = points[simplices[s, i], j] - apex[j]
        determinant = 1.0
        for k in range(dimension):
            pivot = k
            for i in range(k + 1, dimension):
                if abs(a[i, k]) > abs(a[pivot, k]):
                    pivot = i
            if a[pivot, k] == 0.0:
                determinant = 0.0
                break
            if pivot != k:
                for j in range(dimension):
                    a[k, j], a[pivot, j] = a[pivot, j], a[k, j]
            determinant *= a[k, k]
            for i in range(k + 1, dimension):
                factor = a[i, k] / a[k, k]
                for j in range(k + 1, dimension):
                    a[i, j] -= factor * a[k, j]
        total += abs(determinant)
    return total
