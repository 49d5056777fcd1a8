"""Compiled (numba) kernels for the hot path of maps: binning TCP poses into cells.

One loop per pose computes the voxel, the cube-map direction (the table of
:class:`bimanual.reachability.grid.OrientationBins`), the roll bin and, for queries, the reached
bit. This is the only binning arithmetic: builds, queries, fusion and the grid's own bin_of all
use it. Compiled on first use and cached on disk.
"""

from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass

import numpy as np
from numba import njit

from bimanual.reachability.bits import has_cell
from bimanual.threads import in_ranges

_QUERY_BLOCK = 512

Binning = namedtuple("Binning", [
    "grid_lower",       # (3,) float: the voxel grid's corner, m
    "inv_voxel",        # float: 1 / voxel side, 1/m
    "shape",            # (3,) int: voxels along x, y, z
    "lookup",           # the direction table of grid.OrientationBins (cube-map cells -> direction bin)
    "side",             # int: its cells per cube face side
    "reference_x",      # (D, 3) float: per direction bin, the axes the roll is measured from
    "reference_y",
    "rolls",            # int: roll bins
])


def binning_of(grid, bins) -> Binning:
    """The binning of a VoxelGrid and OrientationBins as the kernels take it. The direction
    table read-only however the bins arrived (a copy from Ray's object store is writable): one
    compiled signature of each kernel, whose on-disk cache every process shares."""
    return Binning(np.asarray(grid.lower, dtype=np.float64), 1.0 / grid.voxel, np.asarray(grid.shape, dtype=np.int64),
                   _read_only(bins.direction_table), bins.table_side, bins.reference_x, bins.reference_y, bins.rolls)


def _read_only(table: np.ndarray) -> np.ndarray:
    """A read-only view of a direction table (the one signature the kernels compile for)."""
    view = table.view()
    view.flags.writeable = False
    return view


@njit(cache=True, nogil=True, inline="always")
def _direction(zx, zy, zz, lookup, side, half):
    """Direction bin of an approach axis: the cube-map cell's entry (grid.OrientationBins)."""
    ax, ay, az = abs(zx), abs(zy), abs(zz)
    if ax >= ay and ax >= az:
        axis, major, first, second = 0, zx, zy, zz
    elif ay >= az:
        axis, major, first, second = 1, zy, zx, zz
    else:
        axis, major, first, second = 2, zz, zx, zy
    scale = side / (2.0 * abs(major))
    u = min(max(int(first * scale + half), 0), side - 1)
    v = min(max(int(second * scale + half), 0), side - 1)
    face = 2 * axis + (1 if major < 0 else 0)
    return lookup[(face * side + u) * side + v]


@njit(cache=True, nogil=True, inline="always")
def roll_of(rotation, direction, reference_x, reference_y):
    """The roll (rad, -pi..pi) of a rotation's x axis about its direction bin's axis, from the
    bin's reference axis."""
    xx, xy, xz = rotation[0, 0], rotation[1, 0], rotation[2, 0]
    along_y = xx * reference_y[direction, 0] + xy * reference_y[direction, 1] + xz * reference_y[direction, 2]
    along_x = xx * reference_x[direction, 0] + xy * reference_x[direction, 1] + xz * reference_x[direction, 2]
    return np.arctan2(along_y, along_x)


@njit(cache=True, nogil=True, inline="always")
def _orientation(rotation, lookup, side, half, reference_x, reference_y, rolls, roll_scale):
    """Orientation bin of a rotation (3 x 3, or the upper left of a 4 x 4 pose)."""
    direction = _direction(rotation[0, 2], rotation[1, 2], rotation[2, 2], lookup, side, half)
    roll_bin = int((roll_of(rotation, direction, reference_x, reference_y) + np.pi) * roll_scale)
    if roll_bin > rolls - 1:
        roll_bin = rolls - 1
    return direction * rolls + roll_bin


@njit(cache=True, nogil=True, inline="always")
def _voxel_of(pose, binning):
    """The voxel of a pose's position (4 x 4), -1 outside the grid."""
    lower, inv_voxel, shape = binning.grid_lower, binning.inv_voxel, binning.shape
    nx, ny, nz = shape[0], shape[1], shape[2]
    ix = int(np.floor((pose[0, 3] - lower[0]) * inv_voxel))
    iy = int(np.floor((pose[1, 3] - lower[1]) * inv_voxel))
    iz = int(np.floor((pose[2, 3] - lower[2]) * inv_voxel))
    return (ix * ny + iy) * nz + iz if (0 <= ix < nx and 0 <= iy < ny and 0 <= iz < nz) else -1


@njit(cache=True, nogil=True, inline="always")
def voxel_and_direction(pose, binning):
    """(voxel or -1, direction bin) of one pose (4 x 4), by a Binning; the direction is not
    computed (-1) outside the grid."""
    voxel = _voxel_of(pose, binning)
    if voxel < 0:
        return -1, -1
    side = binning.side
    return voxel, _direction(pose[0, 2], pose[1, 2], pose[2, 2], binning.lookup, side, side / 2.0)


@njit(cache=True, nogil=True, inline="always")
def cell_of(pose, binning):
    """(voxel or -1, orientation bin) of one pose (4 x 4), by a Binning."""
    side, rolls = binning.side, binning.rolls
    return _voxel_of(pose, binning), _orientation(pose, binning.lookup, side, side / 2.0, binning.reference_x,
                                                  binning.reference_y, rolls, rolls / (2.0 * np.pi))


@njit(cache=True, nogil=True)
def _orientations(first, last, rotations, lookup, side, reference_x, reference_y, rolls, out):
    half, roll_scale = side / 2.0, rolls / (2.0 * np.pi)
    for n in range(first, last):
        out[n] = _orientation(rotations[n], lookup, side, half, reference_x, reference_y, rolls, roll_scale)


@njit(cache=True, nogil=True)
def _directions(first, last, axes, lookup, side, out):
    half = side / 2.0
    for n in range(first, last):
        out[n] = _direction(axes[n, 0], axes[n, 1], axes[n, 2], lookup, side, half)


def orientation_bins(bins, rotations: np.ndarray) -> np.ndarray:
    """Orientation bin (N,) of rotations (N, 3, 3)."""
    rotations = np.ascontiguousarray(rotations, dtype=np.float64)
    out = np.empty(len(rotations), dtype=np.int64)
    in_ranges(_orientations, len(rotations), rotations, bins.direction_table, bins.table_side, bins.reference_x,
              bins.reference_y, bins.rolls, out, block=4096)
    return out


def direction_bins(bins, axes: np.ndarray) -> np.ndarray:
    """Direction bin (N,) of unit vectors (N, 3)."""
    axes = np.ascontiguousarray(axes, dtype=np.float64)
    out = np.empty(len(axes), dtype=np.int64)
    in_ranges(_directions, len(axes), axes, bins.direction_table, bins.table_side, out, block=4096)
    return out


@njit(cache=True, nogil=True)
def _cells(first, last, poses, binning, voxels, orientations):
    for n in range(first, last):
        voxels[n], orientations[n] = cell_of(poses[n], binning)


@njit(cache=True, nogil=True)
def _query(first, last, poses, binning, reached, index, found, values):
    # in blocks: first the cells, then the reads of the bits, which are then independent of each
    # other, so the processor overlaps their cache misses
    for start in range(first, last, _QUERY_BLOCK):
        stop = min(last, start + _QUERY_BLOCK)
        voxels = np.empty(stop - start, dtype=np.int64)
        orientations = np.empty(stop - start, dtype=np.int64)
        for n in range(start, stop):
            voxels[n - start], orientations[n - start] = cell_of(poses[n], binning)
        for n in range(start, stop):
            voxel, orientation = voxels[n - start], orientations[n - start]
            if voxel < 0:
                found[n] = False
                values[n] = 0.0
            else:
                values[n] = index[voxel]     # a small array: an empty voxel needs no read of the bits
                found[n] = values[n] > 0.0 and has_cell(reached, voxel, orientation)


def cells(grid, bins, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Voxel (N,) (-1 outside) and orientation bin (N,) of TCP poses (N, 4, 4)."""
    poses = np.ascontiguousarray(poses, dtype=np.float64)
    voxels = np.empty(len(poses), dtype=np.int64)
    orientations = np.empty(len(poses), dtype=np.int64)
    in_ranges(_cells, len(poses), poses, binning_of(grid, bins), voxels, orientations, block=4096)
    return voxels, orientations


def query(reachability, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reached (N,) bool and the voxel's reachability index (N,) of TCP poses (N, 4, 4)."""
    poses = np.ascontiguousarray(poses, dtype=np.float64)
    grid, bins = reachability.grid, reachability.bins
    found = np.empty(len(poses), dtype=np.bool_)
    values = np.empty(len(poses), dtype=np.float64)
    in_ranges(_query, len(poses), poses, binning_of(grid, bins), reachability.reached, reachability.voxel_index(),
              found, values, block=_QUERY_BLOCK)
    return found, values


SHIFT_BITS = 21                  # a fusion plan's shift: 21 bits per axis in one int64 key
SHIFT_BIAS = 1 << (SHIFT_BITS - 1)


@njit(cache=True, nogil=True)
def _rotated_bins(first, last, bin_rotations, rotations, lookup, side, reference_x, reference_y, rolls, out):
    """out[n, j] (n in [first, last)): the orientation bin of R_j rotations[n], R_j the
    representative rotation of bin j (bin_rotations (bins, 3, 3))."""
    half, roll_scale = side / 2.0, rolls / (2.0 * np.pi)
    product = np.empty((3, 3))
    for n in range(first, last):
        r = rotations[n]
        for j in range(len(bin_rotations)):
            rotation = bin_rotations[j]
            for a in range(3):
                for b in range(3):
                    product[a, b] = rotation[a, 0] * r[0, b] + rotation[a, 1] * r[1, b] + rotation[a, 2] * r[2, b]
            out[n, j] = _orientation(product, lookup, side, half, reference_x, reference_y, rolls, roll_scale)


@njit(cache=True, nogil=True)
def _shift_keys(first, last, rotation_entries, translations, lower_difference, voxel, multipliers, keys, hashes):
    """keys[n, j] (n in [first, last)): the whole-voxel shift floor((lower_difference + R_j
    translations[n]) / voxel + 0.5) (3,) as one number (SHIFT_BITS per axis, biased), R_j's
    entry (a, b) at rotation_entries[3 a + b, j] ((9, bins): the loop over the bins runs in
    vector instructions); hashes[n] a hash of the row keys[n], the sum of its keys times
    ``multipliers`` (bins,) uint64."""
    low, high = 1 - SHIFT_BIAS, SHIFT_BIAS - 1          # beyond any grid: no overlap either way
    r = rotation_entries
    for n in range(first, last):
        t0, t1, t2 = translations[n, 0], translations[n, 1], translations[n, 2]
        row = keys[n]
        value = np.uint64(0)
        for j in range(r.shape[1]):
            sx = np.floor((lower_difference[0] + (r[0, j] * t0 + r[1, j] * t1 + r[2, j] * t2)) / voxel + 0.5)
            sy = np.floor((lower_difference[1] + (r[3, j] * t0 + r[4, j] * t1 + r[5, j] * t2)) / voxel + 0.5)
            sz = np.floor((lower_difference[2] + (r[6, j] * t0 + r[7, j] * t1 + r[8, j] * t2)) / voxel + 0.5)
            kx = np.int64(min(max(sx, low), high)) + SHIFT_BIAS
            ky = np.int64(min(max(sy, low), high)) + SHIFT_BIAS
            kz = np.int64(min(max(sz, low), high)) + SHIFT_BIAS
            row[j] = (((kx << SHIFT_BITS) | ky) << SHIFT_BITS) | kz
            value += np.uint64(row[j]) * multipliers[j]
        hashes[n] = value


@njit(cache=True, nogil=True)
def same_rows(first, last, rows, of_row, same):
    """same[n] (n in [first, last)): whether rows[n] (N, K) equals rows[of_row[n]]."""
    for n in range(first, last):
        other = of_row[n]
        equal = True
        if other != n:
            for k in range(rows.shape[1]):
                if rows[n, k] != rows[other, k]:
                    equal = False
                    break
        same[n] = equal


@dataclass(frozen=True)
class UnconstrainedPlans:
    """The plans of unconstrained fusion (fusion.FusionMaps) of N grasp pairs: per pair n and
    orientation bin j of hand 1 (rotation R_j), hand 2's bin, the bin of R_j r(1_T_2), and its
    whole-voxel shift, of (lower_1 - lower_2 + R_j t(1_T_2)) / voxel.

    The bins depend on the relative rotation alone, so they are computed once per distinct
    relative rotation (bit for bit: the same arithmetic, the same bins) and kept once per
    distinct row: ``class_bins`` (C, bins) int32, ``classes`` (N,) the row of each pair.
    ``keys`` (N, bins) int64 the shifts, SHIFT_BITS per axis (shifts_of_keys), and
    ``key_hashes`` (N,) uint64 a hash of each pair's row of keys."""

    classes: np.ndarray
    class_bins: np.ndarray
    keys: np.ndarray
    key_hashes: np.ndarray

    def second_bins(self, n: int) -> np.ndarray:
        """Hand 2's bin (bins,) for each bin of hand 1, of pair n."""
        return self.class_bins[self.classes[n]]


def unconstrained_plans(bins, bin_rotations: np.ndarray, relatives: np.ndarray, lower_difference: np.ndarray,
                        voxel: float) -> UnconstrainedPlans:
    """The plans of N relative poses hand1_T_hand2 (N, 4, 4), see UnconstrainedPlans;
    ``lower_difference`` (3,) m the lower corner of map 1's grid less map 2's, ``voxel`` m."""
    relatives = np.ascontiguousarray(relatives, dtype=np.float64)
    bin_rotations = np.ascontiguousarray(bin_rotations, dtype=np.float64)
    rotations = np.ascontiguousarray(relatives[:, :3, :3])
    _, first_of_rotation, rotation_of_pair = np.unique(rotations.reshape(len(relatives), 9).view(np.uint64), axis=0,
                                                       return_index=True, return_inverse=True)
    rotated = np.empty((len(first_of_rotation), len(bin_rotations)), dtype=np.int32)
    in_ranges(_rotated_bins, len(rotated), bin_rotations, np.ascontiguousarray(rotations[first_of_rotation]),
              _read_only(bins.direction_table), bins.table_side, bins.reference_x, bins.reference_y, bins.rolls,
              rotated)
    class_of_rotation, rows = np.empty(len(rotated), dtype=np.int64), {}
    for k, row in enumerate(rotated):
        class_of_rotation[k] = rows.setdefault(row.tobytes(), len(rows))
    class_bins = rotated[np.unique(class_of_rotation, return_index=True)[1]]
    keys = np.empty((len(relatives), len(bin_rotations)), dtype=np.int64)
    key_hashes = np.empty(len(relatives), dtype=np.uint64)
    in_ranges(_shift_keys, len(relatives), np.ascontiguousarray(bin_rotations.reshape(-1, 9).T),
              np.ascontiguousarray(relatives[:, :3, 3]),
              np.asarray(lower_difference, dtype=np.float64), float(voxel), _hash_multipliers(len(bin_rotations)),
              keys, key_hashes)
    return UnconstrainedPlans(class_of_rotation[rotation_of_pair.ravel()], np.ascontiguousarray(class_bins), keys,
                              key_hashes)


def _hash_multipliers(count: int) -> np.ndarray:
    """Odd 64-bit multipliers (count,) of a hash of plans' keys, the same in every run."""
    return np.random.default_rng(count).integers(0, 2**63, count, dtype=np.uint64) * np.uint64(2) + np.uint64(1)


def shifts_of_keys(keys: np.ndarray) -> np.ndarray:
    """The whole-voxel shifts (N, 3) int64 that plans' keys (N,) hold."""
    mask = (1 << SHIFT_BITS) - 1
    places = SHIFT_BITS * np.array([2, 1, 0], dtype=np.int64)
    return ((np.asarray(keys, dtype=np.int64)[:, None] >> places) & mask) - SHIFT_BIAS
