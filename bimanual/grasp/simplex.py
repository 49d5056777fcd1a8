"""A dense two-phase simplex for the small linear programs of grasp quality (Q_C3: six
equality rows, a few hundred non-negative unknowns), compiled: scipy's linprog spends about
2 ms a call preparing such a program for HiGHS, the pivots here take microseconds.

    minimise c . x  subject to  A x = b,  x >= 0

Bland's rule (the lowest index enters, ties leave by the lowest index) makes every pivot
sequence finite, degenerate or not.
"""

from __future__ import annotations

import numpy as np
from numba import njit

OPTIMAL, INFEASIBLE, UNBOUNDED, PIVOT_LIMIT = 0, 1, 2, 3


@njit(cache=True, nogil=True)
def _pivot(tableau, basis, row, column):
    # element by element, as every row update in these kernels: assigning a row from an array
    # compiles numba's shape-mismatch message, seconds of compile for nothing
    width = tableau.shape[1]
    scale = tableau[row, column]
    for j in range(width):
        tableau[row, j] /= scale
    for r in range(tableau.shape[0]):
        factor = tableau[r, column]
        if r != row and factor != 0.0:
            for j in range(width):
                tableau[r, j] -= factor * tableau[row, j]
    basis[row] = column


@njit(cache=True, nogil=True)
def _optimise(tableau, basis, columns, cost_tolerance, tolerance):
    """Pivot until no reduced cost (the last row) among the first ``columns`` is below
    -cost_tolerance (pivots need an entry above ``tolerance``): OPTIMAL, UNBOUNDED when a
    column can grow without bound, PIVOT_LIMIT after 50 pivots per row and column (rounding
    that Bland's rule cannot settle)."""
    rows = tableau.shape[0] - 1
    for _ in range(50 * (rows + columns)):
        entering = np.int64(-1)                  # np.int64: not a literal (one compiled _pivot)
        for j in range(columns):
            if tableau[rows, j] < -cost_tolerance:
                entering = j
                break
        if entering < 0:
            return OPTIMAL
        leaving, best = np.int64(-1), np.inf
        for r in range(rows):
            if tableau[r, entering] > tolerance:
                ratio = tableau[r, -1] / tableau[r, entering]
                if ratio < best - tolerance or (ratio <= best + tolerance and leaving >= 0
                                                 and basis[r] < basis[leaving]):
                    leaving, best = r, ratio
        if leaving < 0:
            return UNBOUNDED
        _pivot(tableau, basis, leaving, entering)
    return PIVOT_LIMIT


@njit(cache=True, nogil=True)
def solve(cost, matrix, rhs, tolerance=1e-10):
    """(status, c . x, x) of the program above; status OPTIMAL, INFEASIBLE, UNBOUNDED or
    PIVOT_LIMIT (then the value is +inf). ``tolerance`` is relative: to the largest |A|, |b|
    entry for pivots and feasibility, to the largest |c| for reduced costs."""
    rows, columns = matrix.shape
    cost_tolerance = tolerance * max(np.max(np.abs(cost)), 1e-300)
    tolerance = tolerance * max(np.max(np.abs(matrix)), np.max(np.abs(rhs)), 1e-300)
    # phase 1: an artificial unknown per row (b >= 0 after flipping rows), their sum minimised
    tableau = np.zeros((rows + 1, columns + rows + 1))
    basis = np.empty(rows, dtype=np.int64)
    for r in range(rows):
        sign = -1.0 if rhs[r] < 0 else 1.0
        for j in range(columns):              # element by element: see _pivot
            tableau[r, j] = sign * matrix[r, j]
        tableau[r, columns + r] = 1.0
        tableau[r, -1] = sign * rhs[r]
        basis[r] = columns + r
        for j in range(columns):
            tableau[rows, j] -= tableau[r, j]
        tableau[rows, -1] -= tableau[r, -1]
    if _optimise(tableau, basis, columns, tolerance, tolerance) == PIVOT_LIMIT:
        return PIVOT_LIMIT, np.inf, np.zeros(columns)
    if -tableau[rows, -1] > tolerance * max(1.0, rows):
        return INFEASIBLE, np.inf, np.zeros(columns)
    for r in range(rows):                     # artificials left at zero: pivot them out where a row allows
        if basis[r] >= columns:
            for j in range(columns):
                if abs(tableau[r, j]) > tolerance:
                    _pivot(tableau, basis, r, j)
                    break
    # phase 2: the reduced costs of c over the basis found (rows still artificial are redundant)
    tableau[rows] = 0.0
    for j in range(columns):
        tableau[rows, j] = cost[j]
    for r in range(rows):
        if basis[r] < columns and cost[basis[r]] != 0.0:
            for j in range(tableau.shape[1]):
                tableau[rows, j] -= cost[basis[r]] * tableau[r, j]
    for r in range(rows):
        if basis[r] >= columns:
            tableau[r, :columns] = 0.0        # a redundant row: keep it out of the ratio tests
    outcome = _optimise(tableau, basis, columns, cost_tolerance, tolerance)
    if outcome != OPTIMAL:
        return outcome, np.inf, np.zeros(columns)
    solution = np.zeros(columns)
    for r in range(rows):
        if basis[r] < columns:
            solution[basis[r]] = tableau[r, -1]
    return OPTIMAL, float(np.dot(cost, solution)), solution
