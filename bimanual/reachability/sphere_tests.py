"""The compiled self-collision tests of a sphere cover (see :mod:`bimanual.reachability.self_collision`
for how a cover is made): per configuration, bodies placed on their joint frames, a bounding
sphere test per pair, then the spheres; distance fields and clusters skip what is surely
apart. The cover and the work buffers reach the kernels as named records (numba takes
namedtuples of arrays): :class:`CoverArrays` and :class:`PairBuffers`.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from bimanual.reachability.fk import place

FIELD_UNIT = 0.001    # m per level of the distance fields

# what is known of a body in one configuration (bits of PairBuffers.state)
PLACED = 1            # its pose and bounding sphere are in the world
SPHERES_PLACED = 2    # its spheres too
FIELD_TESTED = 4      # its bounding sphere was tested against its distance field
FIELD_CLEAR = 8       # ... and the field clears it of every static body
SPHERES_LISTED = 16   # the spheres the field cannot clear are listed

CoverArrays = namedtuple("CoverArrays", [
    "joint",            # (B,) int: the arm joint moving each body, -1 for a static body
    "joint_T_body",     # (B, 4, 4) float: its pose in that joint's frame (world_T_body when static)
    "centres",          # (S, 3) float: sphere centres, body frames, m
    "radii",            # (S,) float: sphere radii, m
    "offsets",          # (B + 1,) int: body b's spheres are offsets[b]:offsets[b + 1]
    "bound_centres",    # (B, 3) float: each body's bounding sphere, body frame, m
    "bound_radii",      # (B,) float
    "pairs",            # (P, 2) int: the body pairs to test
    "body_field",       # (B,) int: the distance field of each moving body, -1: none
    "fields",           # (G, nx, ny, nz) uint8: lower bounds of the distance to the static spheres, mm
    "field_lower",      # (3,) float: the fields' corner, m
    "field_step",       # float: their node spacing, m
    "cluster_offsets",  # (B + 1,) int: body b's clusters of spheres
    "cluster_spheres",  # (C, 2) int: each cluster's sphere range, relative to its body's offset
    "cluster_centres",  # (C, 3) float: their bounding spheres, world frame, m
    "cluster_radii",    # (C,) float
])

PairBuffers = namedtuple("PairBuffers", [
    "world",            # (B, 4, 4) float: body poses
    "moved",            # (S, 3) float: sphere centres in the world
    "bound",            # (B, 3) float: bounding-sphere centres in the world
    "state",            # (B,) uint8: what is known of each body (PLACED, ...)
    "candidates",       # (S,) int: work
    "open_spheres",     # (S,) int: per body, the spheres its field cannot clear
    "open_count",       # (B,) int: how many
])


@njit(cache=True, nogil=True)
def pair_buffers(cover):
    """Fresh work buffers for a cover's pair tests."""
    bodies, spheres = cover.joint.shape[0], max(cover.centres.shape[0], 1)
    return PairBuffers(np.zeros((bodies, 4, 4)), np.empty((spheres, 3)), np.empty((bodies, 3)),
                       np.zeros(bodies, dtype=np.uint8), np.empty(spheres, dtype=np.int64),
                       np.empty(spheres, dtype=np.int64), np.zeros(bodies, dtype=np.int64))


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
    return fields[group, i, j, k] * FIELD_UNIT - np.sqrt(dx * dx + dy * dy + dz * dz) > radius


@njit(cache=True, nogil=True, inline="always")
def _placed(b, frames, joint, joint_T_body, bound_centres, world, bound, state):
    """Pose body b in the world (once per configuration: PLACED)."""
    if not state[b] & PLACED:
        if joint[b] >= 0:
            place(frames[joint[b]], joint_T_body[b], world[b])
        else:
            for i in range(3):                     # element by element: see bimanual.grasp.simplex._pivot
                for j in range(4):
                    world[b, i, j] = joint_T_body[b, i, j]
        for i in range(3):
            bound[b, i] = world[b, i, 3] + world[b, i, 0] * bound_centres[b, 0] \
                + world[b, i, 1] * bound_centres[b, 1] + world[b, i, 2] * bound_centres[b, 2]
        state[b] |= PLACED


@njit(cache=True, nogil=True, inline="always")
def _spheres_placed(b, centres, offsets, world, moved, state):
    """Move body b's spheres into the world (once per configuration: SPHERES_PLACED)."""
    if not state[b] & SPHERES_PLACED:
        for s in range(offsets[b], offsets[b + 1]):
            for i in range(3):
                moved[s, i] = world[b, i, 3] + world[b, i, 0] * centres[s, 0] \
                    + world[b, i, 1] * centres[s, 1] + world[b, i, 2] * centres[s, 2]
        state[b] |= SPHERES_PLACED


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


# pair_hits' flags as numpy scalars: numba compiles a function once per literal value it is
# called with (True, False, 0), and pair_hits takes seconds to compile
FIRST_ONLY, EVERY_HIT, ALL_MOVED = np.bool_(True), np.bool_(False), np.int64(0)


@njit(cache=True, nogil=True)
def pair_hits(frames, cover, which, count, first_only, first_moved, buffers, hits) -> int:
    """The pairs ``cover.pairs[which[:count]]`` whose spheres overlap for one configuration.

    Parameters
    ----------
    frames : (n, 4, 4) float
        The arm's joint frames (world), rows 0..2 used.
    cover : CoverArrays
        The sphere cover (see :func:`cover_arrays`).
    which : (P,) int
        Pair indices to test, the first ``count`` of them.
    first_only : bool
        Stop at the first hit.
    first_moved : int
        Bodies on arm joints before this one keep their placement from the call before with
        the same buffers (their joints have not moved).
    buffers : PairBuffers
        Work arrays for covers of the same static bodies only (see :func:`pair_buffers`).
    hits : (P,) int
        The hit pairs are written here.

    Returns the number of hits. Per configuration and moving body with a distance field:
    first its bounding sphere against the field (FIELD_TESTED, FIELD_CLEAR), then, once, the
    list of its spheres the field cannot clear (SPHERES_LISTED); its pairs with static
    bodies test only those."""
    joint, joint_T_body, centres, radii = cover.joint, cover.joint_T_body, cover.centres, cover.radii
    offsets, bound_centres, bound_radii, pairs = cover.offsets, cover.bound_centres, cover.bound_radii, cover.pairs
    body_field, fields, field_lower, field_step = cover.body_field, cover.fields, cover.field_lower, cover.field_step
    cluster_offsets, cluster_spheres = cover.cluster_offsets, cover.cluster_spheres
    cluster_centres, cluster_radii = cover.cluster_centres, cover.cluster_radii
    world, moved, bound, state = buffers.world, buffers.moved, buffers.bound, buffers.state
    candidates, open_spheres, open_count = buffers.candidates, buffers.open_spheres, buffers.open_count
    for b in range(joint.shape[0]):
        if joint[b] >= first_moved:
            state[b] = 0      # static bodies (joint -1) never move: placed once per set of buffers
    found = 0
    for k in range(count):
        p = which[k]
        a, c = pairs[p, 0], pairs[p, 1]
        # every call guarded by its state bit: an inlined call costs ~60 ns even when it does nothing
        if not state[a] & PLACED:
            _placed(a, frames, joint, joint_T_body, bound_centres, world, bound, state)
        if not state[c] & PLACED:
            _placed(c, frames, joint, joint_T_body, bound_centres, world, bound, state)
        gap = bound_radii[a] + bound_radii[c]
        d0, d1, d2 = bound[a, 0] - bound[c, 0], bound[a, 1] - bound[c, 1], bound[a, 2] - bound[c, 2]
        if d0 * d0 + d1 * d1 + d2 * d2 > gap * gap:
            continue
        moving = c if joint[a] < 0 else (a if joint[c] < 0 else -1)
        if moving >= 0 and body_field[moving] >= 0:
            group = body_field[moving]
            if not state[moving] & FIELD_TESTED:     # once per configuration: is its bounding sphere clear?
                clear = _clear_of_static(fields, group, field_lower, field_step, bound[moving, 0], bound[moving, 1],
                                         bound[moving, 2], bound_radii[moving])
                state[moving] |= (FIELD_TESTED | FIELD_CLEAR) if clear else FIELD_TESTED
            if state[moving] & FIELD_CLEAR:
                continue
            if not state[moving] & SPHERES_LISTED:
                if not state[moving] & SPHERES_PLACED:
                    _spheres_placed(moving, centres, offsets, world, moved, state)
                open_count[moving] = _open_spheres(moving, radii, offsets, moved, fields, group, field_lower,
                                                   field_step, open_spheres)
                state[moving] |= SPHERES_LISTED
            if open_count[moving] == 0:
                continue
            other = a + c - moving
            if not state[other] & SPHERES_PLACED:
                _spheres_placed(other, centres, offsets, world, moved, state)
            hit = _static_pair_hit(moving, other, radii, offsets, bound, bound_radii, moved, open_spheres,
                                   open_count[moving], cluster_offsets, cluster_spheres, cluster_centres, cluster_radii)
        else:
            if not state[a] & SPHERES_PLACED:
                _spheres_placed(a, centres, offsets, world, moved, state)
            if not state[c] & SPHERES_PLACED:
                _spheres_placed(c, centres, offsets, world, moved, state)
            hit = _pair_hit(a, c, radii, offsets, bound, bound_radii, moved, candidates)
        if hit:
            hits[found] = p
            found += 1
            if first_only:
                return found
    return found


@njit(cache=True, nogil=True)
def _colliding(frames, cover, result):
    """result[n]: whether configuration n (its arm joint frames) self-collides."""
    pairs = cover.pairs.shape[0]
    buffers = pair_buffers(cover)
    which = np.arange(pairs)
    hits = np.empty(pairs, dtype=np.int64)
    for n in range(frames.shape[0]):
        result[n] = pair_hits(frames[n], cover, which, pairs, FIRST_ONLY, ALL_MOVED, buffers, hits) > 0


def colliding(cover, joint_frames: np.ndarray) -> np.ndarray:
    """(N,) True where the configuration (its arm joint frames (N, n, 4, 4)) self-collides,
    for a SphereCover of :mod:`bimanual.reachability.self_collision`."""
    result = np.empty(len(joint_frames), dtype=np.bool_)
    _colliding(np.ascontiguousarray(joint_frames), cover_arrays(cover), result)
    return result


def cover_arrays(cover) -> CoverArrays:
    """The arrays of a SphereCover as the compiled tests take them. A cover without distance
    fields or clusters gets stand-ins that change nothing (no field, one cluster per body)."""
    bodies = len(cover.joint)
    body_field = cover.body_field if len(cover.body_field) == bodies else np.full(bodies, -1)
    clusters = (cover.cluster_offsets, cover.cluster_spheres, cover.cluster_centres, cover.cluster_radii)
    if len(cover.cluster_offsets) != bodies + 1:
        clusters = (np.arange(bodies + 1, dtype=np.int64), np.stack([np.zeros(bodies, np.int64),
                                                                      np.diff(cover.offsets)], axis=1),
                    np.zeros((bodies, 3)), np.full(bodies, np.inf))
    return CoverArrays(cover.joint, cover.joint_T_body, cover.centres, cover.radii, cover.offsets,
                       cover.bound_centres, cover.bound_radii, cover.pairs, body_field.astype(np.int64), cover.fields,
                       cover.field_lower, float(cover.field_step), *clusters)
