"""Self-collision of sampled arm configurations, fast enough for map building.

Every collision body of the setup (pinocchio's collision model, the meshes and primitives of
the URDF) is covered by spheres: points sampled on its surface are grouped by cells of
``cell`` metres, and each group becomes a sphere around its points grown by ``margin``. The
cover is conservative (it holds the body's surface up to the sampling), so it may report a
collision FCL would not (a false positive, a sample dropped) but rarely misses one. Bodies
moved by the arm follow its joint frames; all others stay at the reference posture. A
configuration collides when any of the setup's self-collision pairs (SRDF, or the setup's own
rules) that involves a moving body has two overlapping spheres: a bounding-sphere test per
pair first, then the spheres, in one compiled loop.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit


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


class ExactBodies:
    """The setup's collision bodies in python-fcl, posed by pinocchio: the exact reference."""

    def __init__(self, setup, arm_name: str):
        import pinocchio as pin

        from bimanual.geometry.collision import Body, pinocchio_geometry_fcl

        self._pin, self.setup, self.arm_name = pin, setup, arm_name
        self.bodies = {}
        for name, instance in setup.instances.items():
            for number, item in enumerate(instance.collision_model.geometryObjects):
                shape = pinocchio_geometry_fcl(item.geometry, item.meshPath, item.meshScale)
                self.bodies[(name, number)] = Body(shape)

    def place(self, q_arm: np.ndarray) -> None:
        """This arm at q_arm (rad), every other joint at the reference posture."""
        self.place_arms({self.arm_name: q_arm})

    def place_arms(self, q_arms: dict[str, np.ndarray]) -> None:
        """The arms at their angles {arm: q_arm} (rad), every other joint at the reference."""
        pin = self._pin
        configurations = self.setup.robot_configurations(q_arms)
        for name, instance in self.setup.instances.items():
            data = instance.model.createData()
            geometry_data = pin.GeometryData(instance.collision_model)
            pin.updateGeometryPlacements(instance.model, data, instance.collision_model, geometry_data,
                                         configurations[name])
            for number, placement in enumerate(geometry_data.oMg):
                self.bodies[(name, number)].move(instance.world_T_base @ placement.homogeneous)

    def collides(self, q_arm: np.ndarray) -> bool:
        """Whether the arm at q_arm (rad) hits the robot: any of the setup's pairs, by FCL."""
        self.place(q_arm)
        return any(self.pair_collides(pair) for pair in self.setup.collision_pairs)

    def colliding_pairs(self, q_arms: dict[str, np.ndarray]) -> list[tuple[str, int, str, int]]:
        """The setup's pairs (self-collision and arm against arm) that overlap with the arms
        at {arm: q_arm} (rad)."""
        self.place_arms(q_arms)
        return [pair for pair in self.setup.collision_pairs if self.pair_collides(pair)]

    def touching(self, other, fixed_to_base: bool = False) -> list[tuple[str, int]]:
        """The bodies (robot, geometry index) that overlap the Body ``other`` (e.g. the table),
        as last placed; bodies fixed to a robot's base are skipped unless ``fixed_to_base``."""
        from bimanual.geometry.collision import collide

        found = []
        for (name, number), body in self.bodies.items():
            item = self.setup.instances[name].collision_model.geometryObjects[number]
            if (fixed_to_base or item.parentJoint != 0) and collide(body, other):
                found.append((name, number))
        return found

    def pair_collides(self, pair) -> bool:
        from bimanual.geometry.collision import collide

        first_robot, first, second_robot, second = pair
        return collide(self.bodies[(first_robot, first)], self.bodies[(second_robot, second)])


def sphere_cover(setup, arm_name: str, cell: float = 0.05, margin: float = 0.01, calibration: int = 200,
                 seed: int = 0) -> SphereCover:
    """Cover the setup's bodies with spheres for checking the arm's self-collisions.

    Pairs that the spheres find touching in most of ``calibration`` random configurations
    while python-fcl on the real bodies never does (neighbouring links, which the spheres'
    margin makes overlap) are left out.
    """
    import pinocchio as pin

    from bimanual.geometry.collision import pinocchio_geometry_mesh

    arm = setup.arm(arm_name)
    bodies, index_of = [], {}
    for name, instance in setup.instances.items():
        model, data = instance.model, instance.model.createData()
        pin.forwardKinematics(model, data, instance.reference)
        arm_ids = [model.getJointId(j) for j in arm.joints] if name == arm.robot else []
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
            centres, radii = _spheres_of(mesh, cell, margin)
            index_of[(name, number)] = len(bodies)
            bodies.append((ancestor, transform, centres, radii))
    named = [pair for pair in setup.collision_pairs
             if bodies[index_of[pair[:2]]][0] >= 0 or bodies[index_of[pair[2:]]][0] >= 0]
    pairs = np.array([(index_of[pair[:2]], index_of[pair[2:]]) for pair in named], dtype=np.int64).reshape(-1, 2)
    offsets = np.cumsum([0] + [len(b[2]) for b in bodies])
    centres = np.vstack([b[2] for b in bodies])
    radii = np.concatenate([b[3] for b in bodies])
    bound_centres = np.array([0.5 * (b[2].min(axis=0) + b[2].max(axis=0)) for b in bodies])
    bound_radii = np.array([(np.linalg.norm(b[2] - c, axis=1) + b[3]).max() for b, c in zip(bodies, bound_centres)])
    cover = SphereCover(np.array([b[0] for b in bodies]), np.array([b[1] for b in bodies]), centres, radii,
                        offsets, bound_centres, bound_radii, pairs)
    if calibration and len(pairs):
        cover.pairs = pairs[_kept_pairs(setup, arm_name, cover, named, calibration, seed)]
    return with_static_clusters(with_distance_fields(without_fixed_pairs(cover)))


def without_fixed_pairs(cover: SphereCover) -> SphereCover:
    """The cover without the pairs of two bodies on the same arm joint that do not overlap: they
    are fixed to each other, so they overlap in no configuration."""
    fixed = (cover.joint[cover.pairs[:, 0]] == cover.joint[cover.pairs[:, 1]]) & (cover.joint[cover.pairs[:, 0]] >= 0)
    frames = np.broadcast_to(np.eye(4), (1, int(cover.joint.max()) + 1, 4, 4))
    keep = np.ones(len(cover.pairs), dtype=bool)
    for p in np.flatnonzero(fixed):
        keep[p] = colliding(replace(cover, pairs=cover.pairs[p:p + 1]), frames)[0]
    return replace(cover, pairs=cover.pairs[keep])


_FIELD_UNIT = 0.001    # m per level of the distance fields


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
    levels = np.clip(np.floor(distances / _FIELD_UNIT), 0, 255).astype(np.uint8)     # rounded down: still a lower bound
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


@njit(cache=True, nogil=True, inline="always")
def _clear_of_static(fields, group, lower, step, x, y, z, radius) -> bool:
    """Whether a sphere (centre x, y, z; radius, m) surely misses the static spheres of the
    field group: the nearest node's lower bound minus the distance to that node exceeds radius."""
    i = int(np.floor((x - lower[0]) / step + 0.5))
    j = int(np.floor((y - lower[1]) / step + 0.5))
    k = int(np.floor((z - lower[2]) / step + 0.5))
    if i < 0 or j < 0 or k < 0 or i >= fields.shape[1] or j >= fields.shape[2] or k >= fields.shape[3]:
        return False     # outside the field: no bound, test the spheres
    dx, dy, dz = x - (lower[0] + i * step), y - (lower[1] + j * step), z - (lower[2] + k * step)
    return fields[group, i, j, k] * _FIELD_UNIT - np.sqrt(dx * dx + dy * dy + dz * dz) > radius


def _kept_pairs(setup, arm_name, cover, named, count, seed) -> np.ndarray:
    """Indices of the pairs kept, the ones the calibration samples hit most often first."""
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
    order = np.argsort(-sphere_hits.mean(axis=0), kind="stable")      # the likeliest first: tests stop early
    return order[keep[order]]


@njit(cache=True, nogil=True, inline="always")
def place(frame, transform, out):
    """out = frame @ transform for rigid 4 x 4 transforms (rows 0..2), no allocation."""
    for i in range(3):
        for j in range(4):
            value = frame[i, 0] * transform[0, j] + frame[i, 1] * transform[1, j] + frame[i, 2] * transform[2, j]
            out[i, j] = value + frame[i, 3] if j == 3 else value


@njit(cache=True, nogil=True, inline="always")
def _placed(b, frames, joint, joint_T_body, bound_centres, world, bound, state):
    """Pose body b in the world (once per configuration: state bit 1)."""
    if not state[b] & 1:
        if joint[b] >= 0:
            place(frames[joint[b]], joint_T_body[b], world[b])
        else:
            world[b, :3] = joint_T_body[b, :3]
        for i in range(3):
            bound[b, i] = world[b, i, 3] + world[b, i, 0] * bound_centres[b, 0] \
                + world[b, i, 1] * bound_centres[b, 1] + world[b, i, 2] * bound_centres[b, 2]
        state[b] |= 1


@njit(cache=True, nogil=True, inline="always")
def _spheres_placed(b, centres, offsets, world, moved, state):
    """Move body b's spheres into the world (once per configuration: state bit 2)."""
    if not state[b] & 2:
        for s in range(offsets[b], offsets[b + 1]):
            for i in range(3):
                moved[s, i] = world[b, i, 3] + world[b, i, 0] * centres[s, 0] \
                    + world[b, i, 1] * centres[s, 1] + world[b, i, 2] * centres[s, 2]
        state[b] |= 2


@njit(cache=True, nogil=True, inline="always")
def _touch(moved, radii, s, t) -> bool:
    reach = radii[s] + radii[t]
    e0, e1, e2 = moved[s, 0] - moved[t, 0], moved[s, 1] - moved[t, 1], moved[s, 2] - moved[t, 2]
    return e0 * e0 + e1 * e1 + e2 * e2 < reach * reach


@njit(cache=True, nogil=True, inline="always")
def _near_bound(moved, radii, s, bound, bound_radii, body) -> bool:
    f0, f1, f2 = moved[s, 0] - bound[body, 0], moved[s, 1] - bound[body, 1], moved[s, 2] - bound[body, 2]
    reach = radii[s] + bound_radii[body]
    return f0 * f0 + f1 * f1 + f2 * f2 <= reach * reach


@njit(cache=True, nogil=True)
def _pair_hit(a, c, radii, offsets, bound, bound_radii, moved, candidates) -> bool:
    """Two bodies' spheres (moved) overlap: c's spheres near a's bound, then a's near c's."""
    near = 0
    for t in range(offsets[c], offsets[c + 1]):
        if _near_bound(moved, radii, t, bound, bound_radii, a):
            candidates[near] = t
            near += 1
    if near:
        for s in range(offsets[a], offsets[a + 1]):
            if _near_bound(moved, radii, s, bound, bound_radii, c):
                for k in range(near):
                    if _touch(moved, radii, s, candidates[k]):
                        return True
    return False


@njit(cache=True, nogil=True)
def _open_spheres(moving, radii, offsets, moved, fields, group, field_lower, field_step, open_spheres) -> int:
    """Write the spheres of a moving body that its distance field cannot clear to
    open_spheres[offsets[moving]:]; returns how many."""
    count = 0
    for s in range(offsets[moving], offsets[moving + 1]):
        if not _clear_of_static(fields, group, field_lower, field_step, moved[s, 0], moved[s, 1], moved[s, 2],
                                radii[s]):
            open_spheres[offsets[moving] + count] = s
            count += 1
    return count


@njit(cache=True, nogil=True)
def _static_pair_hit(moving, other, radii, offsets, bound, bound_radii, moved, open_spheres, open_count,
                     cluster_offsets, cluster_spheres, cluster_centres, cluster_radii) -> bool:
    """A moving body's spheres against a static body's: only its open spheres (those the
    distance field cannot clear) near the static body's bound meet the spheres of the static
    body's clusters they reach."""
    base = offsets[other]
    for k in range(offsets[moving], offsets[moving] + open_count):
        s = open_spheres[k]
        if not _near_bound(moved, radii, s, bound, bound_radii, other):
            continue
        for g in range(cluster_offsets[other], cluster_offsets[other + 1]):
            reach = radii[s] + cluster_radii[g]
            e0, e1, e2 = moved[s, 0] - cluster_centres[g, 0], moved[s, 1] - cluster_centres[g, 1], \
                moved[s, 2] - cluster_centres[g, 2]
            if e0 * e0 + e1 * e1 + e2 * e2 > reach * reach:
                continue
            for t in range(base + cluster_spheres[g, 0], base + cluster_spheres[g, 1]):
                if _touch(moved, radii, s, t):
                    return True
    return False


@njit(cache=True, nogil=True)
def pair_hits(frames, joint, joint_T_body, centres, radii, offsets, bound_centres, bound_radii, pairs, body_field,
              fields, field_lower, field_step, cluster_offsets, cluster_spheres, cluster_centres, cluster_radii, which,
              count, first_only, first_moved, world, moved, bound, state, hits, candidates, open_spheres,
              open_count) -> int:
    """The pairs ``pairs[which[:count]]`` whose spheres overlap for one configuration (its arm
    joint frames (n, 4, 4)), written to ``hits``; returns how many (stops at the first one when
    ``first_only``). Bodies on arm joints before ``first_moved`` keep their placement from the
    call before with the same buffers (their joints have not moved). ``world`` (B, 4, 4),
    ``moved`` (S, 3), ``bound`` (B, 3), ``state`` (B, zeros when new), ``candidates`` (S,),
    ``open_spheres`` (S,) and ``open_count`` (B,) are work
    buffers, to be used with covers of the same static bodies only.

    Per configuration and moving body with a distance field: first its bounding sphere against
    the field (state bits 4, 8: clear), then, once, the list of its spheres the field cannot
    clear (bit 16); its pairs with static bodies test only those."""
    for b in range(joint.shape[0]):
        if joint[b] >= first_moved:
            state[b] = 0      # static bodies (joint -1) never move: placed once per set of buffers
    found = 0
    for k in range(count):
        p = which[k]
        a, c = pairs[p, 0], pairs[p, 1]
        # every call guarded by its state bit: an inlined call costs ~60 ns even when it does nothing
        if not state[a] & 1:
            _placed(a, frames, joint, joint_T_body, bound_centres, world, bound, state)
        if not state[c] & 1:
            _placed(c, frames, joint, joint_T_body, bound_centres, world, bound, state)
        gap = bound_radii[a] + bound_radii[c]
        d0, d1, d2 = bound[a, 0] - bound[c, 0], bound[a, 1] - bound[c, 1], bound[a, 2] - bound[c, 2]
        if d0 * d0 + d1 * d1 + d2 * d2 > gap * gap:
            continue
        moving = c if joint[a] < 0 else (a if joint[c] < 0 else -1)
        if moving >= 0 and body_field[moving] >= 0:
            group = body_field[moving]
            if not state[moving] & 4:     # once per configuration (bit 4): is its bounding sphere clear (bit 8)?
                clear = _clear_of_static(fields, group, field_lower, field_step, bound[moving, 0], bound[moving, 1],
                                         bound[moving, 2], bound_radii[moving])
                state[moving] |= 12 if clear else 4
            if state[moving] & 8:
                continue
            if not state[moving] & 16:
                if not state[moving] & 2:
                    _spheres_placed(moving, centres, offsets, world, moved, state)
                open_count[moving] = _open_spheres(moving, radii, offsets, moved, fields, group, field_lower,
                                                   field_step, open_spheres)
                state[moving] |= 16
            if open_count[moving] == 0:
                continue
            other = a + c - moving
            if not state[other] & 2:
                _spheres_placed(other, centres, offsets, world, moved, state)
            hit = _static_pair_hit(moving, other, radii, offsets, bound, bound_radii, moved, open_spheres,
                                   open_count[moving], cluster_offsets, cluster_spheres, cluster_centres, cluster_radii)
        else:
            if not state[a] & 2:
                _spheres_placed(a, centres, offsets, world, moved, state)
            if not state[c] & 2:
                _spheres_placed(c, centres, offsets, world, moved, state)
            hit = _pair_hit(a, c, radii, offsets, bound, bound_radii, moved, candidates)
        if hit:
            hits[found] = p
            found += 1
            if first_only:
                return found
    return found


@njit(cache=True, nogil=True)
def _colliding(frames, c, result):
    """result[n]: whether configuration n (its arm joint frames) self-collides; c: cover_arrays."""
    bodies, spheres, pairs = c[0].shape[0], c[2].shape[0], c[7].shape[0]
    world = np.zeros((bodies, 4, 4))
    moved = np.empty((spheres, 3))
    bound = np.empty((bodies, 3))
    state = np.zeros(bodies, dtype=np.uint8)
    which = np.arange(pairs)
    hits = np.empty(pairs, dtype=np.int64)
    candidates = np.empty(spheres, dtype=np.int64)
    open_spheres = np.empty(spheres, dtype=np.int64)
    open_count = np.zeros(bodies, dtype=np.int64)
    for n in range(frames.shape[0]):
        result[n] = pair_hits(frames[n], c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11],
                              c[12], c[13], c[14], c[15], which, pairs, True, 0, world, moved, bound, state, hits,
                              candidates, open_spheres, open_count) > 0


def colliding(cover: SphereCover, joint_frames: np.ndarray) -> np.ndarray:
    """(N,) True where the configuration (its arm joint frames (N, n, 4, 4)) self-collides."""
    result = np.empty(len(joint_frames), dtype=np.bool_)
    _colliding(np.ascontiguousarray(joint_frames), cover_arrays(cover), result)
    return result


def cover_arrays(cover: SphereCover) -> tuple:
    """The arrays of a cover in the order of the compiled tests. A cover without distance
    fields or clusters gets stand-ins that change nothing (no field, one cluster per body)."""
    bodies = len(cover.joint)
    body_field = cover.body_field if len(cover.body_field) == bodies else np.full(bodies, -1)
    clusters = (cover.cluster_offsets, cover.cluster_spheres, cover.cluster_centres, cover.cluster_radii)
    if len(cover.cluster_offsets) != bodies + 1:
        clusters = (np.arange(bodies + 1, dtype=np.int64), np.stack([np.zeros(bodies, np.int64),
                                                                      np.diff(cover.offsets)], axis=1),
                    np.zeros((bodies, 3)), np.full(bodies, np.inf))
    return (cover.joint, cover.joint_T_body, cover.centres, cover.radii, cover.offsets, cover.bound_centres,
            cover.bound_radii, cover.pairs, body_field.astype(np.int64), cover.fields, cover.field_lower,
            float(cover.field_step), *clusters)
