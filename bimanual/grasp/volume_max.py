"""Volume_max of Q_C2 by the Monte Carlo method of León et al. (Appendix 2) and the characterisation paper (A.0.8).

Contacts sit at fixed points on the boundary of the cube [-1, 1]^3 (the seeds found the volume
largest there), and every iteration draws random unit normals by the seeds' parametrisation
n = (n_x, sqrt(1 - n_x^2) cos t, sqrt(1 - n_x^2) sin t), n_x ~ U[-1, 1], t ~ U[0, 2 pi)
(uniform on the sphere, eqs. 16-19). The GWS_S of those contacts (unit force magnitudes,
linearised friction cones) has a 6D volume; Volume_max is the largest seen.

The papers leave parts of the set-up open: León et al. writes rho = cbrt(3) "from the centre of
the cube to one of the corners" (which is sqrt(3), the value the characterisation paper writes), and neither
gives the contact points (a figure), the friction or the cone model. A
:class:`VolumeMaxSetup` names one reading; ``scripts/reproduce_volume_max.py`` compares them.
Besides the Monte Carlo estimate, :func:`climb_volume_max` climbs from the best random
normals by random perturbations: an estimate of the supremum the Monte Carlo approaches.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from bimanual.errors import InvalidInputError
from bimanual.grasp.contacts import ContactSet
from bimanual.grasp.metrics import gws_volume

CUBE_CORNERS = np.array([[1.0, 1, 1], [-1.0, -1, 1], [-1.0, 1, -1], [1.0, -1, -1],
                         [1.0, 1, -1], [-1.0, -1, -1], [1.0, -1, 1], [-1.0, 1, 1]])
"""The cube's corners, the first four a regular tetrahedron (the longest, most spread lever arms)."""

CUBE_FACE_CENTRES = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0], [0, 0, 1.0], [0, 0, -1.0]])


@dataclass(frozen=True)
class VolumeMaxSetup:
    """One reading of the Monte Carlo set-up.

    Attributes:
        positions: (n, 3) contact points on the cube's boundary (units of rho's length).
        torque_scale: rho.
        friction: mu of the linearised cones.
        edges: cone edges.
        label: a short description for reports.
    """

    positions: np.ndarray
    torque_scale: float
    friction: float
    edges: int
    label: str

    def __post_init__(self):
        positions = np.asarray(self.positions, dtype=float)
        if positions.ndim != 2 or positions.shape[1] != 3 or not 1 <= len(positions):
            raise InvalidInputError("Volume_max contact points must be an (n, 3) array with n >= 1")
        if not np.allclose(np.abs(positions).max(axis=1), 1.0):
            raise InvalidInputError("Volume_max contact points must lie on the boundary of the cube [-1, 1]^3")
        if not (self.torque_scale > 0 and self.friction >= 0 and self.edges >= 3):
            raise InvalidInputError("Volume_max needs rho > 0, mu >= 0 and at least 3 cone edges")

    def volume(self, normals: np.ndarray) -> float:
        """GWS_S volume (unit force magnitudes) of the contacts with these normals (n, 3)."""
        grasp = ContactSet.create(self.positions, normals, self.friction, torque_scale=self.torque_scale)
        return gws_volume(grasp, self.edges)


def corners_setup(contacts: int, torque_scale: float = np.sqrt(3.0), friction: float = 0.4,
                  edges: int = 8) -> VolumeMaxSetup:
    """``contacts`` contacts at cube corners (a tetrahedron first), the characterisation paper's rho and mu."""
    if not 1 <= contacts <= len(CUBE_CORNERS):
        raise InvalidInputError(f"contacts must be 1..{len(CUBE_CORNERS)} (one per cube corner)")
    return VolumeMaxSetup(CUBE_CORNERS[:contacts], float(torque_scale), float(friction), int(edges),
                          f"{contacts} corners, rho {torque_scale:.4g}, mu {friction}, {edges} edges")


def seed_normals(rng: np.random.Generator, count: int) -> np.ndarray:
    """Unit normals (count, 3) by the seed's eqs. 16-19."""
    nx = rng.uniform(-1.0, 1.0, count)
    angle = rng.uniform(0.0, 2.0 * np.pi, count)
    radius = np.sqrt(1.0 - nx**2)
    return np.stack([nx, radius * np.cos(angle), radius * np.sin(angle)], axis=1)


@dataclass(frozen=True)
class VolumeMaxResult:
    """maximum and minimum volume seen, the normals of the maximum, and the running maximum
    at each checkpoint (powers of two)."""

    maximum: float
    minimum: float
    iterations: int
    checkpoints: list[tuple[int, float]]
    normals: np.ndarray


def monte_carlo_volume_max(setup: VolumeMaxSetup, iterations: int, seed: int = 0,
                           progress: Callable[[int], None] | None = None) -> VolumeMaxResult:
    """Largest GWS_S volume over random normals at the set-up's contacts (reproducible by seed)."""
    if iterations < 1:
        raise InvalidInputError("the Monte Carlo needs at least one iteration")
    rng = np.random.default_rng(seed)
    best, worst, checkpoints, best_normals = 0.0, np.inf, [], None
    for iteration in range(1, iterations + 1):
        normals = seed_normals(rng, len(setup.positions))
        volume = setup.volume(normals)
        if volume > best or best_normals is None:
            best, best_normals = max(best, volume), normals
        worst = min(worst, volume)
        if iteration & (iteration - 1) == 0 or iteration == iterations:
            checkpoints.append((iteration, best))
        if progress is not None:
            progress(iteration)
    return VolumeMaxResult(best, worst, iterations, checkpoints, best_normals)


def climb_volume_max(setup: VolumeMaxSetup, steps: int, start: VolumeMaxResult, seed: int = 0,
                     progress: Callable[[int], None] | None = None) -> float:
    """The largest volume found by perturbing the best Monte Carlo normals (Gaussian steps on
    the sphere, kept when the volume grows, the step shrinking by 0.7 every 200 steps from
    0.3 rad): an estimate from below of the supremum that the Monte Carlo approaches."""
    rng = np.random.default_rng(seed)
    normals, best, sigma = start.normals, start.maximum, 0.3
    for step in range(1, steps + 1):
        trial = normals + sigma * rng.normal(size=normals.shape)
        trial /= np.linalg.norm(trial, axis=1, keepdims=True)
        volume = setup.volume(trial)
        if volume > best:
            normals, best = trial, volume
        if step % 200 == 0:
            sigma = max(0.7 * sigma, 0.01)
        if progress is not None:
            progress(step)
    return best
