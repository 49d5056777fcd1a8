"""The compiled (numba) kernel of the inner hull's growth (:mod:`bimanual.grasp.epsilon`),
apart so that importing the epsilon code does not load numba."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def orthogonal(edges: np.ndarray) -> np.ndarray:
    """(h, d) vectors orthogonal to the d - 1 rows of each (h, d - 1, d) matrix, scaled as the
    generalised cross product (norm: the rows' parallelotope volume; zero when they are
    dependent): Gaussian elimination with full pivoting, then back substitution."""
    count, rows, columns = edges.shape
    result = np.zeros((count, columns))
    for h in range(count):
        a = edges[h].copy()
        order = np.arange(columns)
        volume = 1.0
        for k in range(rows):
            best, pivot_row, pivot_column = 0.0, k, k
            for i in range(k, rows):
                for j in range(k, columns):
                    if abs(a[i, j]) > best:
                        best, pivot_row, pivot_column = abs(a[i, j]), i, j
            if best == 0.0:
                volume = 0.0
                break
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
        if volume == 0.0:
            continue
        # the free unknown is the last column: U x = -u, then n = (x, 1) in the pivoted order
        x = np.zeros(columns)
        x[columns - 1] = 1.0
        for k in range(rows - 1, -1, -1):
            total = a[k, columns - 1]
            for j in range(k + 1, rows):
                total += a[k, j] * x[j]
            x[k] = -total / a[k, k]
        for j in range(columns):
            result[h, order[j]] = x[j] * abs(volume)          # the last cofactor is +-volume
    return result
