"""Fusion of two arms' reachability maps for a bimanual grasp (seed 003, Alg. 3 and 4).

Hand poses G_1, G_2 (world_T_tcp of the two hands holding the object) fix the relative pose
1_T_2 = G_1^-1 G_2. Moving the object moves both hands rigidly:

* constrained (Alg. 3, the object only translates): hand 1 keeps r(G_1), hand 2 keeps r(G_2)
  and sits at t(hand 1) + t(G_2) - t(G_1);
* unconstrained (Alg. 4, any rotation): for hand 1 in orientation bin j (its representative
  rotation R_j), hand 2 has rotation R_j r(1_T_2) and sits at t(hand 1) + R_j t(1_T_2).

For one orientation bin the second hand's bin and its offset are the same for every voxel, so
a fusion is, per bin, an AND of map 1's voxel column with map 2's column shifted by a whole
number of voxels (offset / voxel, rounded), not a query per voxel. The result is itself a map
(the cells of hand 1 that both arms reach); its volume R^v is the occupied voxels' volume.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual.errors import InvalidInputError
from bimanual.reachability.maps import ReachabilityMap


@dataclass
class FusedMap:
    """The fused cells: ``occupied`` (voxels,) bool, and per orientation bin of hand 1 the
    voxels reached by both arms, ``cells`` (orientations, voxels) bool (None: only the
    constrained bin, ``orientation``)."""

    grid: object
    occupied: np.ndarray
    orientation: int | None
    cells: np.ndarray | None

    @property
    def voxels(self) -> int:
        return int(self.occupied.sum())

    @property
    def volume(self) -> float:
        """R^v, m^3."""
        return self.voxels * self.grid.voxel**3

    def to_map(self, first: ReachabilityMap) -> ReachabilityMap:
        """The fused cells as a map with the grid, bins and identity of hand 1's map ``first``."""
        cells = np.zeros((first.bins.count, first.grid.count), dtype=bool)
        if self.cells is None:
            cells[self.orientation] = self.occupied
        else:
            cells = self.cells
        reached = np.packbits(cells.T, axis=1, bitorder="little")
        return ReachabilityMap(first.identity, first.grid, first.bins, reached, first.samples)


class FusionMaps:
    """Two maps prepared for fusion: their bits unpacked once to (orientations, nx, ny, nz)."""

    def __init__(self, first: ReachabilityMap, second: ReachabilityMap):
        if (first.grid.voxel != second.grid.voxel or first.bins.directions != second.bins.directions
                or first.bins.rolls != second.bins.rolls):
            raise InvalidInputError("fusion needs two maps of the same voxel size and orientation bins")
        if first.identity.robot != second.identity.robot:
            raise InvalidInputError("fusion needs the two arms of one setup (one world frame)")
        self.first, self.second = first, second
        self.bins = first.bins
        self.columns = [self._columns(m) for m in (first, second)]
        self.any_first = self.columns[0].reshape(self.bins.count, -1).any(axis=1)

    def _columns(self, reachability: ReachabilityMap) -> np.ndarray:
        bits = np.unpackbits(reachability.reached, axis=1, count=self.bins.count, bitorder="little").astype(bool)
        return np.ascontiguousarray(bits.T).reshape(self.bins.count, *reachability.grid.shape)

    def _shifted_and(self, column_1: np.ndarray, column_2: np.ndarray, offset: np.ndarray, out: np.ndarray) -> None:
        """out = column_1 AND (map 2's column at the voxel of each map-1 voxel centre + offset)."""
        grid_1, grid_2 = self.first.grid, self.second.grid
        # map-2 cell of map-1 cell i: floor((lower_1 + (i + 0.5) v + offset - lower_2) / v) = i + shift
        shift = np.floor((grid_1.lower - grid_2.lower + offset) / grid_1.voxel + 0.5).astype(int)
        out[...] = False
        source, target = [], []
        for axis in range(3):
            start = max(0, -shift[axis])
            stop = min(grid_1.shape[axis], grid_2.shape[axis] - shift[axis])
            if stop <= start:
                return
            source.append(slice(start + shift[axis], stop + shift[axis]))
            target.append(slice(start, stop))
        np.logical_and(column_1[tuple(target)], column_2[tuple(source)], out=out[tuple(target)])

    def constrained(self, world_T_hand1: np.ndarray, world_T_hand2: np.ndarray) -> FusedMap:
        """R_nt (Alg. 3): the object only translates."""
        o1, o2 = self.bins.bin_of(np.stack([world_T_hand1[:3, :3], world_T_hand2[:3, :3]]))
        offset = world_T_hand2[:3, 3] - world_T_hand1[:3, 3]
        result = np.zeros(self.first.grid.shape, dtype=bool)
        self._shifted_and(self.columns[0][o1], self.columns[1][o2], offset, result)
        return FusedMap(self.first.grid, result.reshape(-1), int(o1), None)

    def unconstrained(self, world_T_hand1: np.ndarray, world_T_hand2: np.ndarray, keep_cells: bool = False) -> FusedMap:
        """R_n (Alg. 4): every orientation of the object."""
        relative = np.linalg.inv(world_T_hand1) @ world_T_hand2
        rotations = self.bins.rotation_of(np.arange(self.bins.count))           # R_j
        second_bins = self.bins.bin_of(rotations @ relative[:3, :3])
        offsets = rotations @ relative[:3, 3]
        occupied = np.zeros(self.first.grid.shape, dtype=bool)
        scratch = np.zeros_like(occupied)
        cells = np.zeros((self.bins.count, *self.first.grid.shape), dtype=bool) if keep_cells else None
        for j in np.flatnonzero(self.any_first):
            self._shifted_and(self.columns[0][j], self.columns[1][second_bins[j]], offsets[j], scratch)
            np.logical_or(occupied, scratch, out=occupied)
            if keep_cells:
                cells[j] = scratch
        return FusedMap(self.first.grid, occupied.reshape(-1), None,
                        None if cells is None else cells.reshape(self.bins.count, -1))


def fuse_per_voxel(first: ReachabilityMap, second: ReachabilityMap, world_T_hand1: np.ndarray,
                   world_T_hand2: np.ndarray, mode: str) -> np.ndarray:
    """The seeds' algorithms as written: a query per voxel (and per bin), for checking. Returns
    the occupied voxels (voxels,) bool of map 1's grid."""
    grid = first.grid
    centers = grid.center_of(np.arange(grid.count))
    if mode == "constrained":
        rotations = [(world_T_hand1[:3, :3], world_T_hand2[:3, :3], world_T_hand2[:3, 3] - world_T_hand1[:3, 3])]
    else:
        relative = np.linalg.inv(world_T_hand1) @ world_T_hand2
        rotations = [(r, r @ relative[:3, :3], r @ relative[:3, 3])
                     for r in first.bins.rotation_of(np.arange(first.bins.count))]
    occupied = np.zeros(grid.count, dtype=bool)
    for rotation_1, rotation_2, offset in rotations:
        pose_1 = np.repeat(np.eye(4)[None], grid.count, axis=0)
        pose_1[:, :3, :3], pose_1[:, :3, 3] = rotation_1, centers
        pose_2 = pose_1.copy()
        pose_2[:, :3, :3], pose_2[:, :3, 3] = rotation_2, centers + offset
        occupied |= first.query(pose_1)[0] & second.query(pose_2)[0]
    return occupied
