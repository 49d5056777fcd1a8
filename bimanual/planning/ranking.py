"""Step 7 of the planner: the unified quality U^Q (Sundaram et al., eq. 22).

Q-alpha (N) and the bimanual volume R^v (m^3) have other units and ranges, so each is
normalised "across the grasp database", (v - min) / (max - min) over the pairs given (all 1
when every pair has the same value; the planner gives every pair of its step 5, before the
quality filter, so that the filter does not move the weights), and U^Q = x1 Q-alpha_hat +
x2 R^v_hat with the user's weights.
"""

from __future__ import annotations

import numpy as np

from bimanual.errors import InvalidInputError


def normalised(values) -> np.ndarray:
    """(v - min) / (max - min) over the values (N,); ones when they are all equal."""
    values = np.asarray(values, dtype=float)
    if values.ndim != 1 or not np.all(np.isfinite(values)):
        raise InvalidInputError("values to normalise must be a finite vector")
    if len(values) == 0:
        return values
    span = float(values.max() - values.min())
    return np.ones_like(values) if span <= 0 else (values - values.min()) / span


def check_weights(weights) -> tuple[float, float]:
    """(x1, x2): two finite numbers >= 0 with a positive sum."""
    try:
        x1, x2 = (float(v) for v in weights)
    except (TypeError, ValueError):
        raise InvalidInputError("give the weights as two numbers x1,x2") from None
    if not (np.isfinite(x1) and np.isfinite(x2) and x1 >= 0 and x2 >= 0 and x1 + x2 > 0):
        raise InvalidInputError("the weights x1,x2 must be >= 0 with a positive sum")
    return x1, x2


def unified_quality(q_alpha, r_v, weights=(0.5, 0.5)) -> np.ndarray:
    """U^Q (N,) = x1 normalised(Q-alpha) + x2 normalised(R^v), eq. 22."""
    x1, x2 = check_weights(weights)
    q_alpha, r_v = np.asarray(q_alpha, dtype=float), np.asarray(r_v, dtype=float)
    if q_alpha.shape != r_v.shape:
        raise InvalidInputError("one Q-alpha and one R^v per pair")
    return x1 * normalised(q_alpha) + x2 * normalised(r_v)
