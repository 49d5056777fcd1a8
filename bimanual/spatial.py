"""SE(3) / SO(3) helpers (numpy). Poses are 4x4 homogeneous matrices, ``a_T_b`` the pose of
frame b in frame a; angles in radians."""

from __future__ import annotations

import numpy as np


def skew(vector: np.ndarray) -> np.ndarray:
    """[v]x (3, 3), the matrix with [v]x w = v x w, of ``vector`` (3,)."""
    x, y, z = vector
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b of (..., 3) arrays (np.cross costs more than the product on small ones)."""
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1], a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def turned(vectors: np.ndarray, unit_axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(R, N, 3): each of ``vectors`` (R, 3) turned about its ``unit_axes`` row (R, 3) by each
    of ``angles`` (N,) rad (Rodrigues' formula)."""
    return _rodrigues(vectors, unit_axes, np.asarray(angles, dtype=float)[None, :, None])


def _rodrigues(vectors: np.ndarray, unit_axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(R, N, 3): ``vectors`` (R, 3) turned about their ``unit_axes`` (R, 3) by ``angles``, an
    array that broadcasts to (R, N, 1) (one angle per row, per column, or both)."""
    cosines, sines = np.cos(angles), np.sin(angles)
    along = np.sum(unit_axes * vectors, axis=1)[:, None, None] * unit_axes[:, None, :]
    return vectors[:, None, :] * cosines + cross(unit_axes, vectors)[:, None, :] * sines + along * (1 - cosines)


def tilted_directions(directions: np.ndarray, alpha, azimuths: int) -> np.ndarray:
    """(R, k, 3): for each unit direction (R, 3), itself (k = 1) where alpha is 0, else its
    ``azimuths`` tilts by alpha (rad; one for all, or (R,) one per direction) (k = azimuths),
    turned about it from a side axis."""
    directions = np.asarray(directions, dtype=float).reshape(-1, 3)
    alpha = np.asarray(alpha, dtype=float)
    if not alpha.any():
        return directions[:, None, :]
    helpers = np.where((np.abs(directions[:, 0]) < 0.9)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    sides = cross(directions, helpers)
    sides /= np.linalg.norm(sides, axis=1, keepdims=True)
    tilted = _rodrigues(directions, sides, alpha.reshape(-1, 1, 1))[:, 0]
    return turned(tilted, directions, 2 * np.pi * np.arange(azimuths) / azimuths)


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` (rad) about ``axis`` (3,), normalised here (Rodrigues'
    formula: I cos + [k]x sin + k k^T (1 - cos))."""
    unit = np.asarray(axis, dtype=float)
    unit = unit / np.sqrt(unit @ unit)
    cosine, sine = np.cos(angle), np.sin(angle)
    return cosine * np.eye(3) + sine * skew(unit) + (1.0 - cosine) * np.outer(unit, unit)


def rotations_about(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations by ``angles`` (N,) rad about one ``axis`` (3,)."""
    from scipy.spatial.transform import Rotation

    axis = np.asarray(axis, dtype=float)
    unit = axis / np.linalg.norm(axis)
    return Rotation.from_rotvec(np.asarray(angles, dtype=float)[:, None] * unit).as_matrix()


def rotation_between(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(3, 3), the smallest rotation taking the direction ``source`` (3,) to ``target`` (3,):
    about source x target by the angle between them (scipy's align_vectors when they are
    within 1e-6 rad of parallel or opposite, where that axis is lost in rounding)."""
    source = np.asarray(source, dtype=float)
    target = np.asarray(target, dtype=float)
    source_unit, target_unit = source / np.sqrt(source @ source), target / np.sqrt(target @ target)
    axis = cross(source_unit, target_unit)
    sine = float(np.sqrt(axis @ axis))
    if sine < 1e-6:
        from scipy.spatial.transform import Rotation

        return Rotation.align_vectors([target], [source])[0].as_matrix()
    return rotation_about(axis, np.arctan2(sine, float(source_unit @ target_unit)))


def rigid_pose(value, what: str) -> np.ndarray:
    """``value`` as a 4x4 rigid transform (rotation orthonormal within 1e-6, last row 0 0 0 1);
    InvalidInputError naming ``what`` otherwise."""
    from bimanual.errors import InvalidInputError

    try:
        matrix = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        matrix = np.zeros(0)
    if matrix.shape != (4, 4) or not np.all(np.isfinite(matrix)) or not np.allclose(matrix[3], [0, 0, 0, 1]) \
            or not np.allclose(matrix[:3, :3] @ matrix[:3, :3].T, np.eye(3), atol=1e-6) \
            or np.linalg.det(matrix[:3, :3]) < 0:
        raise InvalidInputError(f"{what} must be a 4x4 rigid transform (a list of 4 rows, rotation orthonormal)")
    return matrix


def pose(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """The 4x4 pose of a rotation and a translation (m)."""
    result = np.eye(4)
    result[:3, :3] = rotation
    result[:3, 3] = translation
    return result


def random_small_rotation(rng: np.random.Generator, sigma: float) -> np.ndarray:
    """(3, 3) rotation of Gaussian angles (sigma rad) about the x, y and z axes, composed
    R_x R_y R_z (intrinsic x-y-z angles)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("XYZ", rng.normal(0.0, sigma, 3)).as_matrix()
