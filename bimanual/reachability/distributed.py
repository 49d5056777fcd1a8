"""A map build's batches on a Ray cluster (``maps build --ray``).

A map batch depends on the one before it (its configurations grow from the frontier the
last batch found), so the cluster shares each batch, not the sequence: the batch's
configurations are cut into chunks, the workers find the cells of each chunk, and the driver
marks them, in order. A worker needs the map's bits to skip the cells reached already (and the
collided counts, to skip the keys counted enough); it gets a copy through the object store
every SNAPSHOT_BATCHES batches, not every batch (the copy is the map's whole bit array: 141 MB
for Baxter at 5 cm / 200 / 50, and 23 MB of counts). Answers computed against an older copy
only hold more cells; the driver drops those it has reached or would skip since
(CellSampler.drop_known), which makes them what this process would have found itself: the map
is the same bit for bit as a local build with the same seed and samples.
"""

from __future__ import annotations

from copy import deepcopy

import numpy as np

SNAPSHOT_BATCHES = 4          # batches between two copies of the map's bits sent to the workers
CHUNKS_PER_CPU = 2
_WORKER: dict = {}


def _setup(robot: str, arm: str, identity, grid, bins, cover, skip_after: int) -> None:
    import numba

    from bimanual.kinematics.robots import robot_setup
    from bimanual.reachability.chain import ArmChain
    from bimanual.reachability.maps import ReachabilityMap
    from bimanual.reachability.sampling import CellSampler

    numba.set_num_threads(1)                   # one Ray CPU per task
    # writable arrays (Ray's are read-only), as in a local build: the same compiled kernels
    identity, grid, bins, cover = deepcopy((identity, grid, bins, cover))
    copy = ReachabilityMap.empty(identity, grid, bins)
    orbit = CellSampler(ArmChain.from_setup(robot_setup(robot), arm), copy, cover, skip_after)
    _WORKER.update(map=copy, orbit=orbit, plain=orbit.plain(), snapshot=None)


def _run(chunk: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(plain or orbit, configurations, [the object references of the bits and the collided
    counts]): new_cells of the chunk against the worker's copy of them."""
    import ray

    kind, q, box = chunk
    q = np.array(q)                            # writable (Ray's arrays are read-only, another kernel signature)
    if _WORKER["snapshot"] != box[0].hex():
        copy = _WORKER["map"]
        np.copyto(copy.reached, ray.get(box[0]))
        if copy.collided is not None:
            np.copyto(copy.collided, ray.get(box[1]))
        _WORKER["snapshot"] = box[0].hex()
    return _WORKER[kind].new_cells(q)


class ClusterCells:
    """new_cells of a map build's batches on a RayCluster; the driver's samplers drop and mark."""

    def __init__(self, cluster, robot: str, arm: str, reachability, cover):
        self.cluster = cluster
        self.session = cluster.session(_setup, (robot, arm, reachability.identity, reachability.grid,
                                                reachability.bins, cover, reachability.skip_after))
        self.box, self.age = None, SNAPSHOT_BATCHES

    def new_cells(self, sampler, plain: bool, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What ``sampler.new_cells(q)`` answers (``plain``: the sampler without orbits)."""
        import ray

        if self.age >= SNAPSHOT_BATCHES:
            reachability = sampler.reachability
            self.box, self.age = [ray.put(reachability.reached), ray.put(reachability.collided)], 0
        self.age += 1
        chunks = [c for c in np.array_split(q, CHUNKS_PER_CPU * self.cluster.cpus) if len(c)]
        answers = list(self.session.results(_run, [("plain" if plain else "orbit", c, self.box) for c in chunks]))
        keys = np.concatenate([a[0] for a in answers])
        masks = np.concatenate([a[1] for a in answers])
        blocked = np.concatenate([a[2] for a in answers])
        sampler.drop_known(keys, masks)
        return keys, masks, blocked
