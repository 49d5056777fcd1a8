import math

import numpy as np
import pytest

from bimanual.errors import InvalidInputError
from bimanual.grasp.volume_max import (CUBE_CORNERS, VolumeMaxSetup, climb_volume_max, corners_setup,
                                       monte_carlo_volume_max, seed_normals)


def test_seed_normals_are_unit_and_uniform():
    normals = seed_normals(np.random.default_rng(0), 20000)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)
    np.testing.assert_allclose(normals.mean(axis=0), 0.0, atol=0.02)
    np.testing.assert_allclose(np.cov(normals.T), np.eye(3) / 3, atol=0.02)   # isotropic


def simplex_volume(positions, normals, rho):
    """Frictionless contacts: GWS_S is the simplex of the six unit wrenches and the origin,
    of volume |det W| / 6!."""
    wrenches = np.hstack([normals, np.cross(positions, normals) / rho])
    return abs(np.linalg.det(wrenches)) / math.factorial(6)


def test_monte_carlo_against_the_simplex_volume_and_hadamard():
    rho = 3.0 ** (1 / 3)
    setup = VolumeMaxSetup(CUBE_CORNERS[:6], rho, 0.0, 3, "six frictionless corners")
    rng = np.random.default_rng(7)
    volumes = []
    for _ in range(40):                              # the paper's draws, eqs. 16-19, written out
        nx = rng.uniform(-1.0, 1.0, 6)
        angle = rng.uniform(0.0, 2.0 * np.pi, 6)
        normals = np.stack([nx, np.sqrt(1 - nx**2) * np.cos(angle), np.sqrt(1 - nx**2) * np.sin(angle)], axis=1)
        volumes.append(simplex_volume(CUBE_CORNERS[:6], normals, rho))
    result = monte_carlo_volume_max(setup, 40, seed=7)
    assert result.maximum == pytest.approx(max(volumes), rel=1e-9)
    assert result.minimum == pytest.approx(min(volumes), rel=1e-9, abs=1e-15)
    assert result.checkpoints[-1] == (40, result.maximum)
    climbed = climb_volume_max(setup, 300, result, seed=1)
    bound = (1 + 3 / rho**2) ** 3 / math.factorial(6)  # Hadamard: |det W| <= prod |w_i|, |w_i|^2 <= 1 + |p|^2/rho^2
    assert result.maximum <= climbed <= bound


def test_friction_cones_and_a_smaller_rho_only_grow_the_volume():
    normals = seed_normals(np.random.default_rng(3), 5)
    narrow, wide = corners_setup(5, 3 ** 0.5, 0.2), corners_setup(5, 3 ** 0.5, 0.6)
    assert wide.volume(normals) > narrow.volume(normals) > 0
    # torques scale by 1/rho: the 6D volume by (rho_1 / rho_2)^3
    assert corners_setup(5, 3 ** (1 / 3), 0.6).volume(normals) == pytest.approx(
        wide.volume(normals) * (3 ** 0.5 / 3 ** (1 / 3)) ** 3, rel=1e-9)
    with pytest.raises(InvalidInputError):
        VolumeMaxSetup(np.zeros((5, 3)), 1.0, 0.4, 8, "inside the cube")
