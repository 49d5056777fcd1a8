"""Building a reachability map by sampling joint configurations, resumable.

Each batch of configurations comes from its own seeded generator: a share ``1 - explore``
uniformly within the joint limits, the rest by exploration, Gaussian steps (a spread of scales
up to ``step`` rad) from the configurations that reached new cells in the last batch that found
any (the frontier), so the samples gather where cells are still being found. The first
``plain_batches`` batches and one in sixteen after them take the configurations as they are; the
others turn each about the first joint's axis (its orbit of poses, each counted as a sample):
once the bulk is found they find about as many cells per sample as plain configurations, at a
third of the time (measured on Baxter's filtered map at 800 M samples). The compiled loop of
:mod:`bimanual.reachability.sampling` bins the poses (with the roll sweep of the last joint
where it applies) and tests self-collision only
for cells not reached yet; it runs on all numba threads. A voxel and approach direction with no
cell reached whose samples self-collided ``skip_after`` times is not tested again (its count is
part of the build's state): at the tail of a filtered build nearly every test is of such keys,
against the body, and this makes the tail about as fast as an unfiltered build's.
Every ``checkpoint`` batches, and at least every ``checkpoint_seconds``, the map and the frontier
are written to the output file; an interrupted build started again with the same command
resumes after the last checkpoint and
ends with the same map. The build ends at the batch that reaches ``samples``, or earlier once
converged: the samples after the first quarter added under 1 % of the cells reached (a run four
times longer than the first quarter added under 1 %).
"""

from __future__ import annotations

import hashlib
import os
import time
from pathlib import Path

import numpy as np

from bimanual.defaults import (
    MAP_BATCH_SIZE,
    MAP_DIRECTIONS,
    MAP_PLAIN_BATCHES,
    MAP_ROLLS,
    MAP_SAMPLES,
    MAP_SKIP_AFTER,
    MAP_VOXEL,
)
from bimanual.errors import InvalidInputError
from bimanual.files import refuse_what_memory_cannot_hold
from bimanual.reachability.chain import ArmChain
from bimanual.reachability.grid import OrientationBins, VoxelGrid
from bimanual.reachability.maps import MapFileError, MapIdentity, ReachabilityMap

PLAIN_EVERY = 16     # after the first batches, one batch in sixteen samples plain configurations


def arm_identity(setup, arm_name: str) -> MapIdentity:
    from bimanual.kinematics.models import file_sha256

    arm = setup.arm(arm_name)
    instance = setup.instances[arm.robot]
    model = instance.model
    fixed = {}
    for joint_id in range(1, model.njoints):
        name = model.names[joint_id]
        joint = model.joints[joint_id]
        if name not in arm.joints and joint.nq == 1:
            fixed[name] = float(instance.reference[joint.idx_q])
    pairs = setup.map_collision_pairs(arm_name)
    return MapIdentity(setup.name, arm_name, instance.urdf, file_sha256(instance.urdf), arm.tcp_frame,
                       list(arm.joints), fixed, instance.world_T_base.copy(),
                       hashlib.sha256(repr(pairs).encode()).hexdigest(), unmarked_alike=pairs == setup.collision_pairs)


def workspace_grid(chain: ArmChain, voxel: float, seed: int = 0, probes: int = 200_000) -> VoxelGrid:
    """A grid covering the TCP positions of many random configurations, one voxel of margin."""
    positions = chain.tcp_poses(chain.sample(np.random.default_rng(seed + 7919), probes))[:, :3, 3]
    return VoxelGrid.covering(positions.min(axis=0) - voxel, positions.max(axis=0) + voxel, voxel)


class BuildStopped(Exception):
    """A build asked to stop (its ``stop`` event set) before its end; its file holds the last
    checkpoint, from which the same build resumes."""


class MapPlanError(MapFileError):
    """An existing map file was built with another plan (resolution, filtering, batches)."""


def build_map(robot, arm: str, output: str | Path, voxel: float = MAP_VOXEL, directions: int = MAP_DIRECTIONS,
              rolls: int = MAP_ROLLS, samples: int = MAP_SAMPLES, batch_size: int = MAP_BATCH_SIZE, seed: int = 0,
              workers: int | None = None, checkpoint: int = 50, checkpoint_seconds: float = 60.0,
              self_collision: bool = True, explore: float = 0.9,
              step: float = 0.3, frontier_size: int = 200_000, plain_batches: int = MAP_PLAIN_BATCHES,
              skip_after: int = MAP_SKIP_AFTER, progress=None, on_batch=None, restart_other_plan: bool = False,
              cluster=None, stop=None) -> ReachabilityMap:
    """Build (or resume) the map of one arm of ``robot`` (a RobotSetup, or a bundled setup's
    name) into ``output`` (HDF5); returns the map.

    With ``self_collision`` the configurations in which the robot hits itself are dropped
    (a conservative sphere cover, see bimanual.reachability.self_collision), and a voxel and
    approach direction with no cell reached is no longer tested after ``skip_after`` samples
    there collided (0: never; see CellSampler). ``workers``: numba
    threads (default all cores). ``on_batch(q)``, if given, sees each batch's configurations
    (every pose of the orbits, see bimanual.reachability.sampling.CellSampler). A batch holds
    ``batch_size`` samples, rounded down to whole orbits in the batches of orbits. An
    existing ``output`` of another plan raises MapPlanError, or, with ``restart_other_plan``
    (for caches), is built again from nothing. With a ``cluster`` (bimanual.cluster.RayCluster)
    each batch's cells are found by its workers (see bimanual.reachability.distributed); the map
    is the same bit for bit. ``stop`` (a threading.Event), once set, ends the build before its next
    batch (BuildStopped)."""
    import numba

    from bimanual.kinematics.robots import RobotSetup, robot_setup
    from bimanual.reachability.configurations import configurations
    from bimanual.reachability.sampling import CellSampler
    from bimanual.reachability.self_collision import sphere_cover

    if samples < 1 or batch_size < 1:
        raise InvalidInputError("the samples and the batch size must be at least 1", ("samples", "batch_size"))
    if not 0.0 <= explore < 1.0:
        raise InvalidInputError("the exploration share must be in [0, 1)")
    batch_size = min(batch_size, samples)
    setup = robot if isinstance(robot, RobotSetup) else robot_setup(robot)
    chain = ArmChain.from_setup(setup, arm)
    identity = arm_identity(setup, arm)
    output = Path(output)

    def fresh() -> ReachabilityMap:
        grid = workspace_grid(chain, voxel, seed)
        refuse_what_memory_cannot_hold(grid.count * -(-directions * rolls // 8), f"a map of {grid.count:,} voxels "
                                       f"({voxel} m) and {directions * rolls:,} orientation bins")
        started = ReachabilityMap.empty(identity, grid, OrientationBins(directions, rolls))
        started.self_collision = self_collision
        started.skip_after = skip_after if self_collision else 0
        started.frontier = np.zeros((0, chain.dof))
        return started

    def other_plan(reason: str, parameters: tuple[str, ...]) -> ReachabilityMap:
        if not restart_other_plan:
            raise MapPlanError(f"{output} {reason}", ("output", *parameters))
        return fresh()

    reachability = ReachabilityMap.load(output, identity) if output.exists() else fresh()
    if (reachability.grid.voxel, reachability.bins.directions, reachability.bins.rolls) != (voxel, directions, rolls):
        reachability = other_plan("holds a map of another resolution; give another output file", ("voxel",))
    if reachability.self_collision != self_collision:
        reachability = other_plan(f"was built {'with' if reachability.self_collision else 'without'} "
                                  "self-collision filtering; resume it the same way or give another output file", ())
    if self_collision and reachability.skip_after != skip_after:
        reachability = other_plan(f"was built skipping after {reachability.skip_after} colliding samples; resume it "
                                  "with the same skip_after or give another output file", ("skip_after",))
    cover = sphere_cover(setup, arm, seed=seed) if self_collision else None
    orbit = CellSampler(chain, reachability, cover, reachability.skip_after)
    plain = orbit.plain()

    def batch_plan(batch: int):
        """The sampler of a batch and its configurations: plain samples for the first
        ``plain_batches`` batches (they find the bulk fastest) and every PLAIN_EVERY-th after
        them (diverse seeds for the frontier), the others orbits (more cells per second once
        the bulk is found)."""
        sampler = plain if batch < plain_batches or batch % PLAIN_EVERY == 0 else orbit
        return sampler, max(1, batch_size // sampler.steps)

    def planned_samples(batches: int) -> int:
        return sum(sampler.steps * size for sampler, size in map(batch_plan, range(batches)))

    if reachability.samples != planned_samples(len(reachability.coverage)):
        reachability = other_plan("was built with another batch size or plain batches; resume it with the same ones",
                                  ("batch_size", "plain_batches"))
        orbit = CellSampler(chain, reachability, cover, reachability.skip_after)
        plain = orbit.plain()
    done = len(reachability.coverage)
    bar_total = -(-samples // batch_size)
    if progress is not None:
        progress.update_to(min(bar_total, -(-reachability.samples // batch_size)))
    if reachability.samples >= samples or converged(reachability.coverage):
        return reachability
    on_cluster = None
    if cluster is not None:
        from bimanual.reachability.distributed import ClusterCells

        on_cluster = ClusterCells(cluster, setup.source, arm, reachability, cover)
    previous_threads = numba.get_num_threads()
    numba.set_num_threads(max(1, min(workers or os.cpu_count() or 1, numba.config.NUMBA_NUM_THREADS)))
    reached = reachability.coverage[-1][1] if reachability.coverage else 0
    frontier = reachability.frontier
    try:
        batch = done
        saved = time.monotonic()
        while True:
            if stop is not None and stop.is_set():
                raise BuildStopped(f"the build of {output} was stopped")
            sampler, size = batch_plan(batch)
            q = configurations(chain, seed, batch, size, frontier, explore, step)
            if on_batch is not None:
                on_batch(sampler.expand(q))
            keys, masks, blocked = sampler.new_cells(q) if on_cluster is None else \
                on_cluster.new_cells(sampler, sampler is plain, q)
            reached += sampler.mark(keys, masks)
            sampler.count_collided(blocked)
            found = q[(keys >= 0).any(axis=1)]
            frontier = found if len(found) else frontier
            if len(frontier) > frontier_size:
                frontier = frontier[np.random.default_rng([seed, batch, 1]).choice(len(frontier), frontier_size,
                                                                                  replace=False)]
            reachability.frontier = frontier
            reachability.samples += size * sampler.steps
            reachability.coverage.append((reachability.samples, reached))
            batch += 1
            if progress is not None:
                progress.update_to(min(bar_total, -(-reachability.samples // batch_size)))
            finished = reachability.samples >= samples or converged(reachability.coverage)
            if (batch - done) % checkpoint == 0 or finished or time.monotonic() - saved >= checkpoint_seconds:
                reachability.save(output)
                saved = time.monotonic()
            if finished:
                break
    finally:
        numba.set_num_threads(previous_threads)
    return reachability


def added_after_first_quarter(coverage: list[tuple[int, int]]) -> float:
    """The share of the reached cells that the samples after the first quarter added (1.0
    before any cell, or with no coverage entry within the first quarter)."""
    if not coverage or coverage[-1][1] == 0:
        return 1.0
    samples, reached = coverage[-1]
    quarter = [r for s, r in coverage if s <= samples / 4]
    return (reached - quarter[-1]) / reached if quarter else 1.0


def converged(coverage: list[tuple[int, int]], share: float = 0.01, minimum_samples: int = 4_000_000) -> bool:
    """True when the samples after the first quarter added under ``share`` of the reached cells."""
    return bool(coverage) and coverage[-1][0] >= minimum_samples and added_after_first_quarter(coverage) < share
