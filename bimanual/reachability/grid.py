"""The 6D discretisation of a workspace: voxels x approach directions x rolls (Sundaram et al., IV).

* Voxels: a cubic grid of side ``voxel`` (m) over given bounds; index (ix, iy, iz) flattened.
* Directions: ``directions`` unit vectors spread evenly on the sphere (a Fibonacci lattice);
  a TCP's approach axis (its z axis) falls in the bin of the direction nearest to the centre
  of its cell in a fine cube-map table (the nearest direction, but within 0.2 degree of a bin
  border): a table lookup, no search.
* Rolls: ``rolls`` equal bins of the rotation about the bin's direction, measured from a fixed
  reference axis of that direction.
The orientation bin is direction * rolls + roll.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from bimanual.errors import InvalidInputError


def fibonacci_sphere(count: int) -> np.ndarray:
    """``count`` unit vectors evenly spread on the sphere, (count, 3)."""
    if count < 2:
        raise InvalidInputError("at least two approach directions are needed")
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    angle = np.pi * (1.0 + 5.0**0.5) * k
    radius = np.sqrt(1.0 - z**2)
    return np.stack([radius * np.cos(angle), radius * np.sin(angle), z], axis=1)


@lru_cache(maxsize=4)
def _direction_table(directions: int, side: int) -> np.ndarray:
    """The cube map of :meth:`OrientationBins.direction_of` (read-only, 6 side^2 entries)."""
    vectors = fibonacci_sphere(directions)
    centres = (np.arange(side) + 0.5) / side * 2.0 - 1.0
    u, v = np.meshgrid(centres, centres, indexing="ij")
    table = np.empty((6, side, side), dtype=np.int16 if directions < 32768 else np.int32)
    for face in range(6):
        axis, sign = face // 2, 1.0 if face % 2 == 0 else -1.0
        first, second = (1, 2) if axis == 0 else ((0, 2) if axis == 1 else (0, 1))
        points = np.zeros((side, side, 3))
        points[..., axis], points[..., first], points[..., second] = sign, u, v
        points = points.reshape(-1, 3)
        rows = max(1, 2**24 // directions)                  # a block's products: 128 MB at most
        for chunk in range(0, len(points), rows):
            block = points[chunk:chunk + rows]
            table[face].reshape(-1)[chunk:chunk + rows] = np.argmax(block @ vectors.T, axis=1)
    table = table.reshape(-1)
    table.flags.writeable = False
    return table


@dataclass
class OrientationBins:
    """Approach-direction and roll bins; ``count`` = directions x rolls."""

    directions: int = 200
    rolls: int = 50
    vectors: np.ndarray = field(init=False, repr=False)
    reference_x: np.ndarray = field(init=False, repr=False)
    reference_y: np.ndarray = field(init=False, repr=False)
    direction_table: np.ndarray = field(init=False, repr=False)   # (6 side^2,) the cube map of direction_of
    table_side: int = field(init=False, repr=False)

    def __post_init__(self):
        if self.rolls < 1:
            raise InvalidInputError("at least one roll bin is needed")
        self.vectors = fibonacci_sphere(self.directions)
        helper = np.where(np.abs(self.vectors[:, [2]]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
        x = np.cross(helper, self.vectors)
        self.reference_x = x / np.linalg.norm(x, axis=1, keepdims=True)
        self.reference_y = np.cross(self.vectors, self.reference_x)
        self._build_direction_table()

    @property
    def count(self) -> int:
        return self.directions * self.rolls

    def _build_direction_table(self, side: int = 256) -> None:
        """A cube map: each of the 6 x side x side cells of the unit cube's faces holds the
        direction nearest to the cell's centre (cells about 0.2 degree wide); computed once per
        number of directions in a process (every map of a plan shares it)."""
        self.direction_table = _direction_table(self.directions, side)
        self.table_side = side

    def direction_of(self, axes: np.ndarray) -> np.ndarray:
        """Direction bin (N,) of unit vectors (N, 3): the direction nearest to the centre of the
        vector's cube-map cell (the nearest direction, but within 0.2 degree of a bin border)."""
        from bimanual.reachability.kernels import direction_bins

        return direction_bins(self, axes)

    def bin_of(self, rotations: np.ndarray) -> np.ndarray:
        """Orientation bin (N,) of rotations (N, 3, 3): approach = z column, roll of the x column.
        The same compiled arithmetic bins the samples of a build and the poses of a query."""
        from bimanual.reachability.kernels import orientation_bins

        return orientation_bins(self, rotations)

    def rotation_of(self, bins: np.ndarray) -> np.ndarray:
        """A representative rotation (N, 3, 3) of each orientation bin (its centre)."""
        bins = np.asarray(bins, dtype=np.int64)
        direction, roll_bin = bins // self.rolls, bins % self.rolls
        roll = -np.pi + (roll_bin + 0.5) * 2 * np.pi / self.rolls
        z = self.vectors[direction]
        x = np.cos(roll)[:, None] * self.reference_x[direction] + np.sin(roll)[:, None] * self.reference_y[direction]
        return np.stack([x, np.cross(z, x), z], axis=2)


@dataclass(frozen=True)
class VoxelGrid:
    """A cubic voxel grid: lower corner (3,) m, voxel side m, shape (3,) voxels per axis."""

    lower: np.ndarray
    voxel: float
    shape: tuple[int, int, int]

    @classmethod
    def covering(cls, lower, upper, voxel: float) -> "VoxelGrid":
        if not voxel > 0:
            raise InvalidInputError("the voxel size must be > 0 (m)")
        lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        shape = tuple(int(v) for v in np.maximum(np.ceil((upper - lower) / voxel - 1e-9), 1))
        return cls(lower, float(voxel), shape)

    @property
    def count(self) -> int:
        return int(np.prod(self.shape))

    @property
    def upper(self) -> np.ndarray:
        return self.lower + self.voxel * np.asarray(self.shape)

    def index_of(self, points: np.ndarray) -> np.ndarray:
        """Flat voxel index (N,) of points (N, 3) m; -1 outside the grid."""
        cells = ((np.asarray(points, dtype=float) - self.lower) * (1.0 / self.voxel))
        np.floor(cells, out=cells)
        nx, ny, nz = self.shape
        inside = np.all((cells >= 0) & (cells < (nx, ny, nz)), axis=1)
        cells = cells.astype(np.int64)
        flat = (cells[:, 0] * ny + cells[:, 1]) * nz + cells[:, 2]
        return np.where(inside, flat, -1)

    def center_of(self, indices: np.ndarray) -> np.ndarray:
        """Centres (N, 3) m of flat voxel indices."""
        cells = np.stack(np.unravel_index(np.asarray(indices, dtype=np.int64), self.shape), axis=1)
        return self.lower + (cells + 0.5) * self.voxel
