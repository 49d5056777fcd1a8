"""Self-collision of sampled arm configurations, fast enough for map building.

Every collision body of the arm's robot (pinocchio's collision model, the meshes and primitives
of the URDF; another robot of the setup moves, so it is no obstacle to the map: see
RobotSetup.map_collision_pairs) is covered by spheres: points sampled on its surface are grouped by cells of
``cell`` metres, and each group becomes a sphere around its points grown by ``margin``. The
cover is conservative (it holds the body's surface up to the sampling), so it may report a
collision FCL would not (a false positive, a sample dropped) but rarely misses one. Bodies
moved by the arm follow its joint frames; all others stay at the reference posture. A
configuration collides when any of the robot's self-collision pairs (SRDF, or the setup's own
rules) that involves a moving body has two overlapping spheres: a bounding-sphere test per
pair first, then the spheres, in one compiled loop (:mod:`bimanual.reachability.sphere_tests`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit

from bimanual.reachability.exact_bodies import ExactBodies
from bimanual.reachability.sphere_tests import FIELD_UNIT, colliding


@dataclass
class SphereCover:
    """Moving bodies: their arm joint (index in the arm), joint_T_body and local spheres;
    static bodies: world spheres. Spheres of body b are centres[offsets[b]:offsets[b + 1]]."""

    joint: np.ndarray            # (B,) arm joint index, -1 for a static body
    joint_T_body: np.ndarray     # (B, 4, 4) (world_T_body for static ones)
    centres: np.ndarray          # (S, 3) in the body frame
    radii: np.ndarray            # (S,)
    offsets: np.ndarray          # (B + 1,)
    bound_centres: np.ndarray    # (B, 3) bounding sphere of each body, body frame
    bound_radii: np.ndarray      # (B,)
    pairs: np.ndarray            # (P, 2) body indices, at least one moving
    # distance fields, an accelerator only: per moving body the group of the static bodies it
    # is paired with, and per group a lower bound of the distance to those spheres on a grid,
    # in whole millimetres (uint8: a quarter of the memory of float32)
    body_field: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))           # (B,) or -1
    fields: np.ndarray = field(default_factory=lambda: np.zeros((0, 1, 1, 1), np.uint8))    # (G, nx, ny, nz) mm
    field_lower: np.ndarray = field(default_factory=lambda: np.zeros(3))                    # (3,) m
    field_step: float = 1.0                                                                 # m
    # clusters of each static body's spheres (an accelerator too): body b's clusters are
    # cluster_offsets[b]:cluster_offsets[b + 1]; cluster g holds the body's spheres
    # offsets[b] + cluster_spheres[g, 0] .. offsets[b] + cluster_spheres[g, 1] (so the ranges
    # survive covers that lay out other bodies' spheres otherwise); world bounding spheres
    cluster_offsets: np.ndarray = field(default_factory=lambda: np.zeros(1, np.int64))      # (B + 1,)
    cluster_spheres: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))  # (C, 2)
    cluster_centres: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))            # (C, 3) m
    cluster_radii: np.ndarray = field(default_factory=lambda: np.zeros(0))                   # (C,) m


def _spheres_of(mesh, cell: float, margin: float) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    count = int(np.clip(mesh.area / (cell * cell) * 40, 60, 1500))
    quiet = logging.getLogger("trimesh")
    level = quiet.level
    quiet.setLevel(logging.ERROR)     # "only got n/m samples": the vertices below make up for it
    try:
        points = np.vstack([trimesh.sample.sample_surface_even(mesh, count, seed=0)[0], mesh.vertices])
    finally:
        quiet.setLevel(level)
    keys = np.floor(points / cell).astype(np.int64)
    _, group = np.unique(keys, axis=0, return_inverse=True)
    group = group.reshape(-1)
    centres, radii = [], []
    for g in range(group.max() + 1):
        members = points[group == g]
        centre = 0.5 * (members.min(axis=0) + members.max(axis=0))
        centres.append(centre)
        radii.append(np.linalg.norm(members - centre, axis=1).max() + margin)
    return np.array(centres), np.array(radii)


def sphere_cover(setup, arm_name: str, cell: float = 0.05, margin: float = 0.01, calibration: int = 200,
                 seed: int = 0) -> SphereCover:
    """Cover the setup's bodies with spheres for checking the arm's self-collisions.

    Pairs that the spheres find touching in most of ``calibration`` random configurations
    while python-fcl on the real bodies never does (neighbouring links, which the spheres'
    margin makes overlap) are left out. Where the spheres find a pair touching in nearly every
    configuration and python-fcl seldom (TALOS's shoulder beside its torso), the spheres are
    too coarse for it: its two bodies are covered again with cells and margin a fifth and a
    half of the others', and the pairs calibrated again.
    """
    cover, named = _cover(setup, arm_name, cell, margin, frozenset())
    if not calibration or not len(cover.pairs):
        return with_static_clusters(with_distance_fields(without_fixed_pairs(cover)))
    kept, coarse = _kept_pairs(setup, arm_name, cover, named, calibration, seed)
    if len(coarse):
        cover, named = _cover(setup, arm_name, cell, margin, frozenset(cover.pairs[coarse].ravel().tolist()))
        kept, _ = _kept_pairs(setup, arm_name, cover, named, calibration, seed)
    cover.pairs = cover.pairs[kept]
    return with_static_clusters(with_distance_fields(without_fixed_pairs(cover)))


def _cover(setup, arm_name: str, cell: float, margin: float, fine: frozenset):
    """The SphereCover of every pair of the arm's robot with a moving body (``fine`` bodies by
    index covered finer), and those pairs as the setup names them."""
    import pinocchio as pin

    from bimanual.geometry.collision import pinocchio_geometry_mesh

    arm = setup.arm(arm_name)
    bodies, index_of = [], {}
    name, instance = arm.robot, setup.instances[arm.robot]
    model, data = instance.model, instance.model.createData()
    pin.forwardKinematics(model, data, instance.reference)
    arm_ids = [model.getJointId(j) for j in arm.joints]
    for number, item in enumerate(instance.collision_model.geometryObjects):
        joint, ancestor = item.parentJoint, -1
        while joint > 0 and ancestor < 0:
            if joint in arm_ids:
                ancestor = arm_ids.index(joint)
            joint = model.parents[joint]
        parent_pose = data.oMi[item.parentJoint].homogeneous @ item.placement.homogeneous
        if ancestor >= 0:
            transform = np.linalg.inv(data.oMi[arm_ids[ancestor]].homogeneous) @ parent_pose
        else:
            transform = instance.world_T_base @ parent_pose
        mesh = pinocchio_geometry_mesh(item.geometry, item.meshPath, item.meshScale)
        centres, radii = _spheres_of(mesh, cell / 5, margin / 2) if len(bodies) in fine \
            else _spheres_of(mesh, cell, margin)
        index_of[(name, number)] = len(bodies)
        bodies.append((ancestor, transform, centres, radii))
    named = [pair for pair in setup.map_collision_pairs(arm_name)
             if bodies[index_of[pair[:2]]][0] >= 0 or bodies[index_of[pair[2:]]][0] >= 0]
    pairs = np.array([(index_of[pair[:2]], index_of[pair[2:]]) for pair in named], dtype=np.int64).reshape(-1, 2)
    offsets = np.cumsum([0] + [len(b[2]) for b in bodies])
    centres = np.vstack([b[2] for b in bodies])
    radii = np.concatenate([b[3] for b in bodies])
    bound_centres = np.array([0.5 * (b[2].min(axis=0) + b[2].max(axis=0)) for b in bodies])
    bound_radii = np.array([(np.linalg.norm(b[2] - c, axis=1) + b[3]).max() for b, c in zip(bodies, bound_centres)])
    return SphereCover(np.array([b[0] for b in bodies]), np.array([b[1] for b in bodies]), centres, radii,
                       offsets, bound_centres, bound_radii, pairs), named


def without_fixed_pairs(cover: SphereCover) -> SphereCover:
    """The cover without the pairs of two bodies on the same arm joint that do not overlap: they
    are fixed to each other, so they overlap in no configuration."""
    fixed = (cover.joint[cover.pairs[:, 0]] == cover.joint[cover.pairs[:, 1]]) & (cover.joint[cover.pairs[:, 0]] >= 0)
    frames = np.broadcast_to(np.eye(4), (1, int(cover.joint.max()) + 1, 4, 4))
    keep = np.ones(len(cover.pairs), dtype=bool)
    for p in np.flatnonzero(fixed):
        keep[p] = colliding(replace(cover, pairs=cover.pairs[p:p + 1]), frames)[0]
    return replace(cover, pairs=cover.pairs[keep])




def with_distance_fields(cover: SphereCover, step: float = 0.02, reach: float = 0.255) -> SphereCover:
    """The cover with distance fields of its static bodies: for every moving body, one grid
    (``step`` m) of lower bounds of the distance from a node to the nearest sphere of the
    static bodies it is paired with, capped at ``reach`` m. Collision tests use them to skip
    the sphere loops of bodies far from everything static; the answers do not change."""
    static = cover.joint < 0
    body_field = np.full(len(cover.joint), -1, dtype=np.int64)
    groups: dict[tuple, int] = {}
    for body in np.flatnonzero(~static):
        partners = tuple(sorted({int(c) for a, c in cover.pairs if a == body and static[c]}
                                | {int(a) for a, c in cover.pairs if c == body and static[a]}))
        if partners:
            body_field[body] = groups.setdefault(partners, len(groups))
    if not groups:
        return replace(cover, body_field=body_field)
    everything = np.vstack([_world_centres(cover, b) for b in np.flatnonzero(static)])
    lower = everything.min(axis=0) - reach - step
    shape = np.ceil((everything.max(axis=0) + reach + step - lower) / step).astype(np.int64) + 1
    distances = np.full((len(groups), *shape), reach, dtype=np.float32)
    for partners, group in groups.items():
        for b in partners:
            _lower_distances(distances[group], lower, step, _world_centres(cover, b),
                             cover.radii[cover.offsets[b]:cover.offsets[b + 1]], reach)
    levels = np.clip(np.floor(distances / FIELD_UNIT), 0, 255).astype(np.uint8)     # rounded down: still a lower bound
    return replace(cover, body_field=body_field, fields=levels, field_lower=lower, field_step=float(step))


def with_static_clusters(cover: SphereCover, cell: float = 0.1) -> SphereCover:
    """The cover with each static body's spheres grouped by cells of ``cell`` m (world frame)
    and ordered cluster by cluster, so that a moving sphere meets only the spheres of the
    clusters whose bounding spheres it reaches. The answers do not change."""
    centres, radii = cover.centres.copy(), cover.radii.copy()
    offsets, spheres, cluster_centres, cluster_radii = [0], [], [], []
    for body in range(len(cover.joint)):
        first, last = cover.offsets[body], cover.offsets[body + 1]
        if cover.joint[body] < 0 and last > first:
            world = _world_centres(cover, body)
            _, group = np.unique(np.floor(world / cell).astype(np.int64), axis=0, return_inverse=True)
            group = group.reshape(-1)
            order = np.argsort(group, kind="stable")
            centres[first:last], radii[first:last] = cover.centres[first:last][order], cover.radii[first:last][order]
            group, world = group[order], world[order]
            starts = np.flatnonzero(np.r_[True, group[1:] != group[:-1]])
            for start, stop in zip(starts, np.r_[starts[1:], len(group)]):
                points, grown = world[start:stop], radii[first + start:first + stop]
                centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
                spheres.append((start, stop))
                cluster_centres.append(centre)
                cluster_radii.append((np.linalg.norm(points - centre, axis=1) + grown).max())
        offsets.append(len(spheres))
    return replace(cover, centres=centres, radii=radii, cluster_offsets=np.array(offsets, dtype=np.int64),
                   cluster_spheres=np.array(spheres, dtype=np.int64).reshape(-1, 2),
                   cluster_centres=np.array(cluster_centres, dtype=float).reshape(-1, 3),
                   cluster_radii=np.array(cluster_radii, dtype=float))


def _world_centres(cover: SphereCover, body: int) -> np.ndarray:
    """The sphere centres (S_b, 3) of a static body in the world frame, m."""
    world_T_body = cover.joint_T_body[body]
    return cover.centres[cover.offsets[body]:cover.offsets[body + 1]] @ world_T_body[:3, :3].T + world_T_body[:3, 3]


@njit(cache=True, nogil=True)
def _lower_distances(grid, lower, step, centres, radii, reach):
    """grid = min(grid, distance from each node to each sphere's surface), near the spheres."""
    nx, ny, nz = grid.shape
    for s in range(centres.shape[0]):
        extent = radii[s] + reach
        first = np.floor((centres[s] - extent - lower) / step).astype(np.int64)
        last = np.ceil((centres[s] + extent - lower) / step).astype(np.int64)
        for i in range(max(first[0], 0), min(last[0] + 1, nx)):
            x = lower[0] + i * step - centres[s, 0]
            for j in range(max(first[1], 0), min(last[1] + 1, ny)):
                y = lower[1] + j * step - centres[s, 1]
                for k in range(max(first[2], 0), min(last[2] + 1, nz)):
                    z = lower[2] + k * step - centres[s, 2]
                    gap = np.sqrt(x * x + y * y + z * z) - radii[s]
                    if gap < grid[i, j, k]:
                        grid[i, j, k] = gap


def _kept_pairs(setup, arm_name, cover, named, count, seed) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the pairs kept, the ones the calibration samples hit most often first; and
    of the pairs the spheres find touching in over 90 % of the samples and python-fcl in at
    most 5 % (but some): too coarse a cover for them."""
    from bimanual.reachability.chain import ArmChain

    chain = ArmChain.from_setup(setup, arm_name)
    q = chain.sample(np.random.default_rng([seed, 17]), count)
    frames, _ = chain.joint_frames(q)
    sphere_hits = np.zeros((count, len(cover.pairs)), dtype=bool)
    for p in range(len(cover.pairs)):
        sphere_hits[:, p] = colliding(replace(cover, pairs=cover.pairs[p:p + 1]), frames)
    suspicious = np.flatnonzero(sphere_hits.mean(axis=0) > 0.5)
    exact = ExactBodies(setup, arm_name)
    exact_hits = np.zeros((count, len(suspicious)), dtype=bool)
    for n in range(count):
        exact.place(q[n])
        for k, p in enumerate(suspicious):
            exact_hits[n, k] = exact.pair_collides(named[p])
    keep = np.ones(len(cover.pairs), dtype=bool)
    keep[suspicious[~exact_hits.any(axis=0)]] = False
    exact_rate = exact_hits.mean(axis=0)
    coarse = suspicious[(sphere_hits.mean(axis=0)[suspicious] > 0.9) & (exact_rate > 0) & (exact_rate <= 0.05)]
    order = np.argsort(-sphere_hits.mean(axis=0), kind="stable")      # the likeliest first: tests stop early
    return order[keep[order]], coarse
