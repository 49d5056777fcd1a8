"""The configurations a map build samples, batch by batch: uniform within the joint limits, and
Gaussian steps from the frontier (the configurations that last reached new cells). Every value
is fixed by the build's seed, the batch number and its index (a counter-based hash), whatever
the thread count, so a resumed or parallel build samples what a straight one does.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from bimanual.threads import in_ranges


@njit(cache=True, nogil=True, inline="always")
def _uniform(key, counter):
    """A uniform number in [0, 1) for (key, counter): the splitmix64 hash, so every value of a
    batch is fixed by its seed and index whatever the thread count."""
    z = key + counter * np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, nogil=True)
def _configurations(first, last, key, uniform_count, lower, upper, frontier, step, q):
    dof = q.shape[1]
    per_sample = np.uint64(2 + 3 * dof)
    for n in range(first, last):
        base = np.uint64(n) * per_sample
        if n < uniform_count or frontier.shape[0] == 0:
            for j in range(dof):
                q[n, j] = lower[j] + _uniform(key, base + np.uint64(j)) * (upper[j] - lower[j])
            continue
        parent = min(int(_uniform(key, base) * frontier.shape[0]), frontier.shape[0] - 1)
        scale = step * np.exp(np.log(0.1) * _uniform(key, base + np.uint64(1)))
        for j in range(dof):
            first = 1.0 - _uniform(key, base + np.uint64(2 + 2 * j))          # (0, 1]
            second = _uniform(key, base + np.uint64(3 + 2 * j))
            normal = np.sqrt(-2.0 * np.log(first)) * np.cos(2.0 * np.pi * second)
            q[n, j] = min(max(frontier[parent, j] + scale * normal, lower[j]), upper[j])


def configurations(chain, seed: int, batch: int, size: int, frontier: np.ndarray, explore: float,
                   step: float) -> np.ndarray:
    """The configurations (size, n) of batch number ``batch``: the first share ``1 - explore``
    uniform within the limits, the rest Gaussian steps from random ``frontier`` configurations
    with a log-uniform scale from step / 10 to step rad, clipped to the limits (all uniform
    without a frontier). Fixed by (seed, batch), whatever the thread count."""
    key = np.uint64((seed * 1_000_003 + batch) * 0xD1B54A32D192ED03 % 2**64)
    uniform_count = size - int(round(size * explore)) if len(frontier) else size
    q = np.empty((size, chain.dof))
    in_ranges(_configurations, size, key, uniform_count, chain.lower.astype(np.float64),
              chain.upper.astype(np.float64), np.ascontiguousarray(frontier, dtype=np.float64).reshape(-1, chain.dof),
              float(step), q, block=4096)
    return q
