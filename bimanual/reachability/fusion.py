"""Fusion of two arms' reachability maps for a bimanual grasp (Sundaram et al., Alg. 3 and 4).

Hand poses G_1, G_2 (world_T_tcp of the two hands holding the object) fix the relative pose
1_T_2 = G_1^-1 G_2. Moving the object moves both hands rigidly:

* constrained (Alg. 3, the object only translates): hand 1 keeps r(G_1), hand 2 keeps r(G_2)
  and sits at t(hand 1) + t(G_2) - t(G_1);
* unconstrained (Alg. 4, any rotation): for hand 1 in orientation bin j (its representative
  rotation R_j), hand 2 has rotation R_j r(1_T_2) and sits at t(hand 1) + R_j t(1_T_2).

For one orientation bin the second hand's bin and its offset are the same for every voxel, so
a fusion is, per bin, an AND of map 1's voxel columns with map 2's columns shifted by a whole
number of voxels (offset / voxel, rounded), not a query per voxel; on the packed bits of
:mod:`bimanual.reachability.columns`, 64 voxels a word. The result is itself a map
(the cells of hand 1 that both arms reach); its volume R^v is the occupied voxels' volume.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from bimanual.errors import InvalidInputError
from bimanual.reachability.bits import empty_bits, set_bin
from bimanual.reachability.columns import (
    PAIR_BLOCK,
    BinColumns,
    fuse_all_bins,
    fuse_many_bins,
    fuse_one_bin,
    fuse_pairs_of_bins,
    reached_of_dense,
)
from bimanual.reachability.dense import PAIR_BLOCK as DENSE_BLOCK
from bimanual.reachability.dense import DenseBins, fuse_dense_pairs
from bimanual.reachability.kernels import UnconstrainedPlans, same_rows, shifts_of_keys, unconstrained_plans
from bimanual.reachability.maps import ReachabilityMap
from bimanual.threads import in_ranges


@dataclass
class FusedMap:
    """The fused cells: ``occupied`` (voxels,) bool, the voxels of hand 1 from which both arms
    reach their grasps; with ``columns`` (bins, nx, ny, W) uint64, per orientation bin of hand 1
    the voxels reached by both arms (dense packed columns, see :mod:`bimanual.reachability.columns`;
    None when only the constrained bin ``orientation`` was fused)."""

    grid: object
    occupied: np.ndarray
    orientation: int | None
    columns: np.ndarray | None = None

    @property
    def voxels(self) -> int:
        return int(self.occupied.sum())

    @property
    def volume(self) -> float:
        """R^v, m^3."""
        return self.voxels * self.grid.voxel**3

    def to_map(self, first: ReachabilityMap) -> ReachabilityMap:
        """The fused cells as a map with the grid, bins and identity of hand 1's map ``first``."""
        if self.columns is None:
            reached = empty_bits(first.grid.count, first.bins.count)
            set_bin(reached, self.occupied, self.orientation)
        else:
            reached = reached_of_dense(self.columns, tuple(int(v) for v in first.grid.shape))
        return ReachabilityMap(first.identity, first.grid, first.bins, reached, first.samples)


@dataclass(frozen=True)
class PairVolumes:
    """R^v of N grasp pairs, m^3: ``above`` counts the voxels of hand 1 whose centre lies above
    a floor (the table top: the object cannot be carried through it), ``total`` all of them
    (the seed's volume)."""

    above: np.ndarray
    total: np.ndarray


class FusionMaps:
    """Two maps prepared for fusion: their bits transposed once into compact packed voxel
    columns per orientation bin (:class:`BinColumns`, one bit per cell: no byte per cell is
    unpacked), read from beside the map files after the first use. A fusion reads, per bin,
    only the columns that both maps fill."""

    def __init__(self, first: ReachabilityMap, second: ReachabilityMap):
        if (first.grid.voxel != second.grid.voxel or first.bins.directions != second.bins.directions
                or first.bins.rolls != second.bins.rolls):
            raise InvalidInputError("fusion needs two maps of the same voxel size and orientation bins")
        if first.identity.robot != second.identity.robot:
            raise InvalidInputError("fusion needs the two arms of one setup (one world frame)")
        if first.identity.arm == second.identity.arm:
            raise InvalidInputError(f"fusion needs the maps of two arms, not the {first.identity.arm} arm's twice")
        self.first, self.second = first, second
        self.bins = first.bins
        self.columns = (BinColumns.of(first), BinColumns.of(second))

    def _shift(self, offsets: np.ndarray) -> np.ndarray:
        """Whole-voxel shifts (..., 3) int64 of map-2 cells against map-1 cells for hand-2
        offsets (..., 3) m: map-2 cell of map-1 cell i is floor((lower_1 + (i + 0.5) v + offset
        - lower_2) / v) = i + shift."""
        grid_1, grid_2 = self.first.grid, self.second.grid
        return np.floor((grid_1.lower - grid_2.lower + offsets) / grid_1.voxel + 0.5).astype(np.int64)

    def constrained(self, world_T_hand1: np.ndarray, world_T_hand2: np.ndarray) -> FusedMap:
        """R_nt (Alg. 3): the object only translates."""
        o1, o2 = self.bins.bin_of(np.stack([world_T_hand1[:3, :3], world_T_hand2[:3, :3]]))
        shift = self._shift(world_T_hand2[:3, 3] - world_T_hand1[:3, 3])
        first, second = self.columns
        out = np.zeros(first.column_shape, dtype=np.uint64)
        fuse_one_bin(first.arrays, int(o1), second.arrays, int(o2), shift, out)
        return FusedMap(self.first.grid, first.voxels(out), int(o1))

    def constrained_volumes(self, world_T_hand1: np.ndarray, world_T_hand2: np.ndarray,
                            floor: float = -np.inf) -> PairVolumes:
        """R_nt (m^3) of N grasp pairs at once, hand poses (N, 4, 4) each, all of it and above
        ``floor`` (world z, m); in parallel over the pairs."""
        world_T_hand1, world_T_hand2 = _pose_stacks(world_T_hand1, world_T_hand2)
        first_bins = self.bins.bin_of(world_T_hand1[:, :3, :3]).astype(np.int64)
        second_bins = self.bins.bin_of(world_T_hand2[:, :3, :3]).astype(np.int64)
        shifts = self._shift(world_T_hand2[:, :3, 3] - world_T_hand1[:, :3, 3])
        counts = np.zeros((len(world_T_hand1), 2), dtype=np.int64)
        first, second = self.columns
        in_ranges(fuse_pairs_of_bins, len(counts), first.arrays, second.arrays, first_bins, second_bins, shifts,
                  first.column_shape, self._above(floor), counts)
        return self._volumes(counts)

    def _above(self, floor: float) -> np.ndarray:
        """The z mask (W,) uint64 of map 1's voxels whose centre lies above ``floor`` (m)."""
        grid = self.first.grid
        nz = int(grid.shape[2])
        centres = grid.lower[2] + (np.arange(nz) + 0.5) * grid.voxel
        words = self.columns[0].column_shape[2]
        bits = np.zeros(64 * words, dtype=np.uint8)
        bits[:nz] = centres > floor
        return np.packbits(bits, bitorder="little").view("<u8").astype(np.uint64)

    def _volumes(self, counts: np.ndarray) -> PairVolumes:
        cell = self.first.grid.voxel ** 3
        return PairVolumes(counts[:, 1] * cell, counts[:, 0] * cell)

    def _unconstrained_plan(self, world_T_hand1: np.ndarray, world_T_hand2: np.ndarray):
        """Per bin j of hand 1 (rotation R_j): hand 2's bin and whole-voxel shift, (bins,), (bins, 3):
        the plan of kernels.unconstrained_plans, as unconstrained_volumes makes it."""
        plans = self._plans((np.linalg.inv(world_T_hand1) @ world_T_hand2)[None])
        return plans.second_bins(0).astype(np.int64), shifts_of_keys(plans.keys[0])

    def _plans(self, relatives: np.ndarray) -> UnconstrainedPlans:
        return unconstrained_plans(self.bins, self.bin_rotations, relatives,
                                   self.first.grid.lower - self.second.grid.lower, self.first.grid.voxel)

    @functools.cached_property
    def dense(self) -> tuple[DenseBins, DenseBins] | None:
        """Both maps' DenseBins (one object for two arms whose columns are the same: a twin's),
        None where a map's columns are more than one word."""
        first_columns, second_columns = self.columns
        first = DenseBins.of(first_columns)
        if first is None:
            return None
        same = first_columns.shape == second_columns.shape and all(
            np.array_equal(a, b) for a, b in zip(first_columns.arrays, second_columns.arrays))
        return first, first if same else DenseBins.of(second_columns)

    @functools.cached_property
    def bin_rotations(self) -> np.ndarray:
        """(bins, 3, 3) the representative rotation R_j of each orientation bin."""
        return self.bins.rotation_of(np.arange(self.bins.count))

    def unconstrained(self, world_T_hand1: np.ndarray, world_T_hand2: np.ndarray, keep_cells: bool = False) -> FusedMap:
        """R_n (Alg. 4): every orientation of the object."""
        second_bins, shifts = self._unconstrained_plan(world_T_hand1, world_T_hand2)
        first, second = self.columns
        occupied = np.zeros(first.column_shape, dtype=np.uint64)
        cells = np.zeros((first.bins, *first.column_shape), dtype=np.uint64) if keep_cells else \
            np.zeros((1, 1, 1, 1), dtype=np.uint64)
        fuse_all_bins(first.arrays, second.arrays, second_bins, shifts, occupied, cells, keep_cells)
        return FusedMap(self.first.grid, first.voxels(occupied), None, cells if keep_cells else None)

    def unconstrained_volumes(self, world_T_hand1: np.ndarray, world_T_hand2: np.ndarray,
                              floor: float = -np.inf) -> PairVolumes:
        """R_n (m^3) of N grasp pairs at once, hand poses (N, 4, 4) each, all of it and above
        ``floor`` (world z, m); the pairs' plans (hand 2's bin and shift for each bin of hand 1)
        compiled, and the fusions, in parallel over the pairs. Pairs of the same plan share one
        fusion (exact: their voxels are the same); pairs whose relative rotations put hand 2 in
        the same bins (a box's grasps come in few orientations) are fused side by side, so that
        map 2's columns of a bin are read once for them. Maps of one-word columns fuse on
        their DenseBins, others on the compact columns."""
        world_T_hand1, world_T_hand2 = _pose_stacks(world_T_hand1, world_T_hand2)
        relatives = np.linalg.inv(world_T_hand1) @ world_T_hand2
        counts = np.zeros((len(relatives), 2), dtype=np.int64)
        above = self._above(floor)
        chunk_size = max(1, PLAN_CELLS // self.bins.count)
        for start in range(0, len(relatives), chunk_size):
            chunk = np.arange(start, min(start + chunk_size, len(relatives)))
            plans = self._plans(relatives[chunk])
            fused, of_pair = _distinct_plans(plans)
            fused = fused[np.argsort(plans.classes[fused], kind="stable")]    # pairs of one class side by side
            found, of_fused = np.zeros((len(fused), 2), dtype=np.int64), np.zeros((len(chunk), 2), dtype=np.int64)
            classes, keys = np.ascontiguousarray(plans.classes[fused]), np.ascontiguousarray(plans.keys[fused])
            if self.dense is not None:
                first, second = self.dense
                in_ranges(fuse_dense_pairs, len(fused), first.arrays, second.arrays, classes, plans.class_bins, keys,
                          above, found, block=DENSE_BLOCK)
            else:
                first, second = self.columns
                in_ranges(fuse_many_bins, len(fused), first.arrays, second.arrays, classes, plans.class_bins, keys,
                          first.column_shape, above, found, block=PAIR_BLOCK)
            of_fused[fused] = found
            counts[chunk] = of_fused[of_pair]
        return self._volumes(counts)


PLAN_CELLS = 8_000_000     # (pair, orientation bin) shifts made at once: 8 bytes each, and copies


def _distinct_plans(plans: UnconstrainedPlans) -> tuple[np.ndarray, np.ndarray]:
    """(fused (F,), of_pair (N,)): the pairs to fuse, one per distinct plan, and for each pair
    the one whose plan is its own. Plans are matched by class and the hash of their shifts,
    and then compared whole (a pair whose shifts differ from its hash's first is fused on its
    own)."""
    matched = np.stack([plans.classes.astype(np.uint64), plans.key_hashes], axis=1)
    _, first_of_hash, inverse = np.unique(matched, axis=0, return_index=True, return_inverse=True)
    of_pair = first_of_hash[inverse.ravel()]
    same = np.empty(len(of_pair), dtype=bool)
    in_ranges(same_rows, len(of_pair), plans.keys, of_pair, same)
    of_pair = np.where(same & (plans.classes == plans.classes[of_pair]), of_pair, np.arange(len(of_pair)))
    return np.unique(of_pair), of_pair


def _pose_stacks(world_T_hand1, world_T_hand2) -> tuple[np.ndarray, np.ndarray]:
    world_T_hand1, world_T_hand2 = np.asarray(world_T_hand1, float), np.asarray(world_T_hand2, float)
    if world_T_hand1.shape != world_T_hand2.shape or world_T_hand1.ndim != 3:
        raise ValueError("give the two hands' poses as two (N, 4, 4) arrays")
    return world_T_hand1, world_T_hand2


def fuse_per_voxel(first: ReachabilityMap, second: ReachabilityMap, world_T_hand1: np.ndarray,
                   world_T_hand2: np.ndarray, mode: str) -> np.ndarray:
    """The seeds' algorithms as written: a query per voxel (and per bin), for checking. Returns
    the occupied voxels (voxels,) bool of map 1's grid. The poses are rigid by construction, so
    the maps' query kernel answers them without ReachabilityMap.query's checks of each pose
    (two thirds of the time over the 2 x directions x rolls queries of every voxel)."""
    from bimanual.reachability.kernels import query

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
        occupied |= query(first, pose_1)[0] & query(second, pose_2)[0]
    return occupied
