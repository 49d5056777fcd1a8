"""The compiled inner loop of a map build: joint configurations -> cells not reached yet.

For each configuration one loop computes the forward kinematics of the arm's chain
(:class:`bimanual.reachability.chain.ArmChain`), the TCP pose's cell (the binning of
:mod:`bimanual.reachability.kernels`) and, only for cells not reached yet, the self-collision
test of the sphere cover (:mod:`bimanual.reachability.self_collision`, its compiled tests in
:mod:`bimanual.reachability.sphere_tests`), except where that test has failed often enough
with no cell reached (skipping, see :class:`CellSampler`).

Orbits. The first joint turns everything after it rigidly about a fixed world axis. A
configuration can stand for its orbit: the poses with the first joint at both limits and at
evenly spaced angles between (at most half a voxel apart at the farthest TCP), each pose the
one before turned about that axis, a few dozen flops instead of the forward kinematics. The
self-collision test of a pose with new cells runs on its own forward kinematics.

Roll sweep. When the arm's last joint turns the TCP about its own approach (z) axis (Baxter,
Panda), that joint only changes the roll: the voxel and the approach direction stay, and the
roll moves by the joint angle. One configuration of the other joints then reaches, exactly,
every roll bin the last joint's range sweeps; the loop marks that arc of bins at once (the
last joint's sampled value is ignored). Each bin of the arc is kept when a configuration in
it is free: the joints before the last are checked once, the hand's bodies once as the solids
they sweep (each body's bounding sphere turned about the axis), and only if those may touch
something, per sphere: if a sphere's core (what it covers at every roll) touches, every bin
collides; if no sphere's ring (what holds it at every roll) does, none does; else each bin at
the middle of its part of the arc, against the pairs whose rings touch. Other arms get one
cell per sample.

Answers per configuration and pose of its orbit: a key voxel * directions + direction (-1:
none) and a 64-bit mask of the roll bins newly reached (so at most 64 roll bins). Parallel over
blocks of configurations on all numba threads; the answer does not depend on the thread count.
"""

from __future__ import annotations

import copy
from collections import namedtuple
from dataclasses import dataclass, replace

import numpy as np
from numba import njit

from bimanual.errors import InvalidInputError
from bimanual.reachability.bits import bit_run, low_bits, set_cell
from bimanual.reachability.fk import (
    axis_rotation,
    forward_frames,
    rotate_into,
    turn_about,
)
from bimanual.reachability.kernels import (
    binning_of,
    cell_of,
    roll_of,
    voxel_and_direction,
)
from bimanual.reachability.self_collision import SphereCover
from bimanual.reachability.sphere_tests import (
    ALL_MOVED,
    EVERY_HIT,
    FIRST_ONLY,
    PairBuffers,
    cover_arrays,
    pair_buffers,
    pair_hits,
)
from bimanual.threads import in_ranges

MAX_ROLLS = 64
_BLOCK = 2048        # poses per range of configurations at the least (whole orbits), each on one thread


def sweeps_roll(chain) -> int:
    """+1 or -1 when the last joint turns the TCP about its +z or -z axis through its origin
    (a roll sweep applies), else 0."""
    tcp = chain.constants[-1]
    axis_in_tcp = tcp[:3, :3].T @ chain.axes[-1]
    origin_in_tcp = -tcp[:3, :3].T @ tcp[:3, 3]
    if np.linalg.norm(np.cross(origin_in_tcp, axis_in_tcp)) > 1e-9 or abs(abs(axis_in_tcp[2]) - 1.0) > 1e-9:
        return 0
    return int(np.sign(axis_in_tcp[2]))


CORE_MARGIN = 1e-9     # m: a core (ring) is this much inside (outside) what every roll of its sphere holds


@dataclass
class SweepCovers:
    """The sphere cover split for the roll sweep: pairs that the last joint does not move
    relative to each other (checked once), the pairs of a hand body and another with each hand
    body as its swept solid, those pairs as they are (the same order), and those pairs with each
    hand sphere turned about the joint axis, twice: its core (for a sphere that reaches over the
    axis, the sphere about the axis point nearest its centre that it holds at every roll) and its
    ring (the sphere about that point that holds it at every roll). A core that touches
    something means every roll bin collides; where no ring touches, none does, and the roll
    bins are tested against the pairs whose rings touch only."""

    proximal: SphereCover
    swept: SphereCover
    hand: SphereCover
    core: SphereCover
    ring: SphereCover

    @classmethod
    def of(cls, cover: SphereCover, chain) -> "SweepCovers":
        last = chain.dof - 1
        on_hand = cover.joint == last
        hand_pairs = on_hand[cover.pairs].sum(axis=1) == 1     # two hand bodies: fixed to each other
        centres, radii, offsets = [], [], [0]
        bound_centres, bound_radii = cover.bound_centres.copy(), cover.bound_radii.copy()
        axis = chain.axes[-1]
        for body in range(len(cover.joint)):
            if on_hand[body]:
                # the body's bounding sphere turned about the joint axis (through the joint frame's
                # origin): inside the sphere about the axis point nearest to it, in the body frame
                joint_T_body = cover.joint_T_body[body]
                centre = joint_T_body[:3, :3] @ cover.bound_centres[body] + joint_T_body[:3, 3]
                on_axis = axis * (axis @ centre)
                radius = np.linalg.norm(centre - on_axis) + cover.bound_radii[body]
                local = joint_T_body[:3, :3].T @ (on_axis - joint_T_body[:3, 3])
                centres.append(local[None])
                radii.append([radius])
                bound_centres[body], bound_radii[body] = local, radius
            else:
                centres.append(cover.centres[cover.offsets[body]:cover.offsets[body + 1]])
                radii.append(cover.radii[cover.offsets[body]:cover.offsets[body + 1]])
            offsets.append(offsets[-1] + len(radii[-1]))
        swept = replace(cover, centres=np.vstack(centres), radii=np.concatenate(radii),
                        offsets=np.array(offsets, dtype=np.int64), bound_centres=bound_centres,
                        bound_radii=bound_radii, pairs=cover.pairs[hand_pairs])
        pairs = cover.pairs[hand_pairs]
        return cls(replace(cover, pairs=cover.pairs[~hand_pairs]), swept, replace(cover, pairs=pairs),
                   cls._turned(cover, on_hand, axis, pairs, -1.0), cls._turned(cover, on_hand, axis, pairs, 1.0))

    @staticmethod
    def _turned(cover: SphereCover, on_hand: np.ndarray, axis: np.ndarray, pairs: np.ndarray,
                side: float) -> SphereCover:
        """The cover with each hand sphere (radius rho, its centre r from the joint axis) turned
        about the axis: centred on the axis point nearest it, of radius rho - r (side -1: the
        core, kept where positive) or rho + r (side +1: the ring), each CORE_MARGIN inside or
        outside."""
        centres, radii, offsets = [], [], [0]
        bound_centres, bound_radii = cover.bound_centres.copy(), cover.bound_radii.copy()
        for body in range(len(cover.joint)):
            body_centres = cover.centres[cover.offsets[body]:cover.offsets[body + 1]]
            body_radii = cover.radii[cover.offsets[body]:cover.offsets[body + 1]]
            if on_hand[body]:
                rotation, origin = cover.joint_T_body[body][:3, :3], cover.joint_T_body[body][:3, 3]
                in_joint = body_centres @ rotation.T + origin
                on_axis = np.outer(in_joint @ axis, axis)
                turned = body_radii + side * (np.linalg.norm(in_joint - on_axis, axis=1) + CORE_MARGIN)
                body_centres, body_radii = ((on_axis - origin) @ rotation)[turned > 0], turned[turned > 0]
                if side > 0 and len(body_radii):      # rings reach out of the body's bound: a bound of them
                    bound_centres[body] = body_centres.mean(axis=0)
                    bound_radii[body] = (np.linalg.norm(body_centres - bound_centres[body], axis=1)
                                         + body_radii).max() + CORE_MARGIN
            centres.append(body_centres.reshape(-1, 3))
            radii.append(body_radii)
            offsets.append(offsets[-1] + len(body_radii))
        return replace(cover, centres=np.vstack(centres), radii=np.concatenate(radii),
                       offsets=np.array(offsets, dtype=np.int64), bound_centres=bound_centres,
                       bound_radii=bound_radii, pairs=pairs)


def _no_cover() -> SphereCover:
    return SphereCover(np.zeros(0, np.int64), np.zeros((0, 4, 4)), np.zeros((0, 3)), np.zeros(0),
                       np.zeros(1, np.int64), np.zeros((0, 3)), np.zeros(0), np.zeros((0, 2), np.int64))


def orbit_angles(lower: float, upper: float, steps: int, first: np.ndarray) -> np.ndarray:
    """The first joint's angles (N, steps) rad of the orbits of configurations whose first
    joint is ``first`` (N,): both limits and, between them, steps - 2 angles a step
    (upper - lower) / (steps - 2) apart, offset by the sampled angle's place in the range."""
    share = np.clip((np.asarray(first, dtype=float) - lower) / (upper - lower), 0.0, 1.0 - 2.0 ** -53)
    step = (upper - lower) / (steps - 2)
    inner = lower + (np.arange(steps - 2) + share[:, None]) * step
    return np.hstack([np.full((len(share), 1), lower), inner, np.full((len(share), 1), upper)])


@njit(cache=True, nogil=True, inline="always")
def _reached_rolls(reached, voxel, direction, rolls):
    """The reached roll bins of (voxel, direction) as a bit mask."""
    return bit_run(reached, voxel, direction * rolls, rolls)


@njit(cache=True, nogil=True, inline="always")
def _arc(first, last, rolls):
    """The roll bins first..last (floor of the arc's ends, last >= first) modulo rolls, as a bit mask."""
    count = last - first + 1
    if count >= rolls:
        return low_bits(rolls)
    start = first % rolls
    mask = (low_bits(count) << np.uint64(start)) & low_bits(rolls)
    if start + count > rolls:                      # the arc wraps past the last bin
        mask |= low_bits(start + count - rolls)
    return mask


ChainArrays = namedtuple("ChainArrays", [
    "constants",        # (n + 1, 4, 4) float: the chain's fixed transforms (see bimanual.reachability.fk)
    "axes",             # (n, 3) float: joint axes
    "lower_first",      # float: the first joint's limits, rad
    "upper_first",
    "steps",            # int: poses per orbit of the first joint (1: no orbit)
    "axis_first",       # (3,) float: the first joint's axis, world frame
    "origin_first",     # (3,) float: a point on it, world frame, m
    "lower_last",       # float: the last joint's limits, rad
    "upper_last",
])

@njit(cache=True, nogil=True)
def _buffers_beside(buffers, cover, whole):
    """Work buffers for a cover that lays the whole cover's bodies' spheres out otherwise (the
    swept, core and ring covers): its own moved spheres, states and lists; the body poses and
    bounds shared with ``buffers``."""
    bodies, spheres = whole.joint.shape[0], max(whole.centres.shape[0], 1)
    return PairBuffers(buffers.world, np.empty((max(cover.centres.shape[0], 1), 3)), buffers.bound,
                       np.zeros(bodies, dtype=np.uint8), np.empty(spheres, dtype=np.int64),
                       np.empty(spheres, dtype=np.int64), np.zeros(bodies, dtype=np.int64))


@njit(cache=True, nogil=True)
def _new_cells(first, last, q, chain, binning, reached, sweep_sign, check, whole, proximal, swept, hand, core, ring,
               collided, skip_after, keys, masks, blocked):
    """The cells not reached yet of configurations q[first:last] (of q (N, n) rad; the ranges
    run on threads, see bimanual.threads) and their orbits, free of
    self-collision when ``check`` (covers: CoverArrays, the whole one and, for a roll sweep,
    its proximal, swept, hand, core and ring parts); keys (N, steps) int, masks (N, steps) uint64 and
    blocked (N, steps) int out, see :meth:`CellSampler.new_cells`. ``reached``: the map's bits
    (see bimanual.reachability.bits); ``collided`` (voxels * directions,) uint8: per key, the
    self-colliding samples counted so far (see :func:`_count_collided`); with ``skip_after``
    > 0 a key counted that often is not tested again."""
    constants, axes, steps = chain.constants, chain.axes, chain.steps
    lower_first, upper_first, axis_first, origin_first = chain.lower_first, chain.upper_first, chain.axis_first, \
        chain.origin_first
    lower, upper_last = chain.lower_last, chain.upper_last
    reference_x, reference_y, rolls = binning.reference_x, binning.reference_y, binning.rolls
    dof = q.shape[1]
    slots = keys.shape[1]
    roll_scale = rolls / (2.0 * np.pi)
    directions = reference_x.shape[0]
    span = (upper_last - lower) * roll_scale            # the last joint's range, in roll bins
    step = (upper_first - lower_first) / max(steps - 2, 1)    # between the orbit's inner angles
    last_angle = lower if sweep_sign != 0 else np.nan
    frames = np.zeros((dof, 4, 4))
    pose = np.zeros((4, 4))
    base = np.zeros((4, 4))
    fk_pose = np.zeros((4, 4))
    before_last = np.zeros((4, 4))
    turn, inner_turn = np.zeros((3, 3)), np.zeros((3, 3))
    axis_rotation(axis_first, step, inner_turn)
    buffers = pair_buffers(whole)
    swept_buffers = _buffers_beside(buffers, swept, whole)
    core_buffers = _buffers_beside(buffers, core, whole)
    ring_buffers = _buffers_beside(buffers, ring, whole)
    ringed = np.empty(max(whole.pairs.shape[0], 1), dtype=np.int64)
    every = np.arange(max(whole.pairs.shape[0], 1))
    flagged = np.empty(max(whole.pairs.shape[0], 1), dtype=np.int64)
    scratch = np.empty(max(whole.pairs.shape[0], 1), dtype=np.int64)
    for n in range(first, last):
        for k in range(slots):
            keys[n, k], masks[n, k], blocked[n, k] = -1, np.uint64(0), -1
        share = min(max((q[n, 0] - lower_first) / (upper_first - lower_first), 0.0), 1.0 - 2.0 ** -53)
        angle = q[n, 0] if steps == 1 else lower_first     # one step: no orbit, the sampled angle
        forward_frames(q, n, angle, last_angle, constants, axes, frames, pose, before_last, turn)
        for i in range(4):
            for j in range(4):
                base[i, j] = pose[i, j]
        filled = 0
        jammed = 0
        for orbit in range(steps):
            # the orbit: the first joint turns the whole arm about its world axis
            if orbit == 0:
                pass
            elif orbit == 1:
                axis_rotation(axis_first, share * step, turn)
                turn_about(pose, turn, origin_first)
                angle = lower_first + share * step
            elif orbit == steps - 1:
                axis_rotation(axis_first, upper_first - lower_first, turn)
                for i in range(3):
                    for j in range(4):
                        pose[i, j] = base[i, j]
                turn_about(pose, turn, origin_first)
                angle = upper_first
            elif orbit > 1:
                turn_about(pose, inner_turn, origin_first)
                angle = lower_first + (orbit - 1 + share) * step
            if sweep_sign == 0:
                voxel, orientation = cell_of(pose, binning)
                direction = orientation // rolls
            else:
                voxel, direction = voxel_and_direction(pose, binning)
                orientation = -1
            if voxel < 0:
                continue
            known = _reached_rolls(reached, voxel, direction, rolls)
            if sweep_sign == 0:
                mask = (np.uint64(1) << np.uint64(orientation % rolls)) & ~known
            else:
                # the continuous roll (in bins) at the lower limit, then the arc the joint sweeps
                start = (roll_of(pose, direction, reference_x, reference_y) + np.pi) * roll_scale
                low, high = (start, start + span) if sweep_sign > 0 else (start - span, start)
                mask = _arc(int(np.floor(low)), int(np.floor(high)), rolls) & ~known
            if filled > 0 and keys[n, filled - 1] == voxel * directions + direction:
                mask &= ~masks[n, filled - 1]          # the orbit's step before gave these
            if not mask:
                continue
            key = voxel * directions + direction
            if check and skip_after > 0 and collided[key] >= skip_after:
                continue
            if check:
                if orbit > 0:     # the joint frames of this angle, for the collision test
                    forward_frames(q, n, angle, last_angle, constants, axes, frames, fk_pose, before_last, turn)
                if sweep_sign == 0:
                    if pair_hits(frames, whole, every, whole.pairs.shape[0], FIRST_ONLY, ALL_MOVED, buffers, scratch):
                        mask = np.uint64(0)
                elif pair_hits(frames, proximal, every, proximal.pairs.shape[0], FIRST_ONLY, ALL_MOVED, buffers,
                               scratch):
                    mask = np.uint64(0)
                else:
                    # the pairs the hand's swept solids may touch; only those are tested per bin
                    touching = pair_hits(frames, swept, every, swept.pairs.shape[0], EVERY_HIT, ALL_MOVED,
                                         swept_buffers, flagged)
                    if touching and pair_hits(frames, core, flagged, touching, FIRST_ONLY, ALL_MOVED, core_buffers,
                                              scratch):
                        mask = np.uint64(0)          # a core touches: every roll collides
                    elif touching:
                        touching = pair_hits(frames, ring, flagged, touching, EVERY_HIT, ALL_MOVED, ring_buffers,
                                             ringed)
                        for m in range(int(np.floor(low)), int(np.floor(high)) + 1):
                            if not touching:
                                break                # no ring touches: no roll collides
                            bit = np.uint64(1) << np.uint64(m % rolls)
                            if not (mask & bit):
                                continue
                            middle = 0.5 * (max(low, m) + min(high, m + 1.0))
                            turned = lower + (middle - start) / (sweep_sign * roll_scale)
                            rotate_into(before_last, axes[dof - 1], turned, frames[dof - 1], turn)
                            if pair_hits(frames, hand, ringed, touching, FIRST_ONLY, np.int64(dof - 1), buffers,
                                         scratch):
                                mask &= ~bit
            if mask and filled < slots:
                keys[n, filled], masks[n, filled] = key, mask
                filled += 1
            elif check and not mask and known == 0 and jammed < slots:
                blocked[n, jammed] = key         # a key with no cell reached, every new cell colliding
                jammed += 1


@njit(cache=True, nogil=True)
def _mark(reached, keys, masks, directions, rolls):
    """OR the roll masks into the bits; returns how many bits were new."""
    new = 0
    for n in range(keys.shape[0]):
        if keys[n] < 0:
            continue
        voxel, direction = keys[n] // directions, keys[n] % directions
        for r in range(rolls):
            if (masks[n] >> np.uint64(r)) & np.uint64(1):
                if set_cell(reached, voxel, direction * rolls + r):
                    new += 1
    return new


@njit(cache=True, nogil=True)
def _drop_known(reached, collided, skip_after, keys, masks, directions, rolls):
    """Clear the roll bits already reached from the masks, and drop the keys counted
    ``skip_after`` times (when > 0); a key whose mask empties becomes -1."""
    for n in range(keys.shape[0]):
        if keys[n] < 0:
            continue
        mask = masks[n] & ~_reached_rolls(reached, keys[n] // directions, keys[n] % directions, rolls)
        if skip_after > 0 and collided[keys[n]] >= skip_after:
            mask = np.uint64(0)
        masks[n] = mask
        if not mask:
            keys[n] = -1


@njit(cache=True, nogil=True)
def _count_collided(collided, cap, blocked, reached, directions, rolls):
    """Count each blocked key whose voxel and direction still have no roll bin reached, up to cap."""
    for n in range(blocked.shape[0]):
        key = blocked[n]
        if key >= 0 and collided[key] < cap and _reached_rolls(reached, key // directions, key % directions,
                                                               rolls) == 0:
            collided[key] += np.uint8(1)


def orbit_steps(chain, voxel: float, probes: int = 100_000) -> int:
    """Poses per orbit of the first joint: both limits and inner angles at most half a voxel
    apart at the farthest TCP from its axis (over random configurations) and 0.1 rad apart."""
    positions = chain.tcp_poses(chain.sample(np.random.default_rng(5), probes))[:, :3, 3]
    axis = chain.constants[0][:3, :3] @ chain.axes[0]
    offsets = positions - chain.constants[0][:3, 3]
    farthest = np.linalg.norm(offsets - np.outer(offsets @ axis, axis), axis=1).max()
    extent = float(chain.upper[0] - chain.lower[0])
    return 2 + max(1, int(np.ceil(max(extent * farthest / (voxel / 2), extent / 0.1))))


class CellSampler:
    """The compiled build loop for one arm and map: ``new_cells(q)`` and ``mark``.

    Orbits: the first joint turns the whole arm rigidly about a fixed world axis, so each
    configuration stands for its orbit of ``steps`` poses (``orbit_angles``: both limits and
    evenly spaced angles between), each a rotation of the first pose, far cheaper than its
    forward kinematics. Every pose of an orbit is a configuration of its own: ``expand(q)``.

    Skipping. With a cover and ``skip_after`` > 0, a voxel and approach direction (a key) none
    of whose cells is reached yet is no longer tested once ``skip_after`` samples landing there
    self-collided (counted between batches in the map's ``collided``, see ``count_collided``):
    such keys are mostly inside or against the robot's body, where every sample collides."""

    def __init__(self, chain, reachability, cover: SphereCover | None = None, skip_after: int = 0):
        if reachability.bins.rolls > MAX_ROLLS:
            raise InvalidInputError(f"at most {MAX_ROLLS} roll bins are supported")
        if not 0 <= skip_after <= 255:
            raise InvalidInputError("skip_after must be in 0..255", ("skip_after",))
        self.chain, self.reachability = chain, reachability
        self.skip_after = skip_after if cover is not None else 0
        if self.skip_after and reachability.collided is None:      # a map file's counts are checked on load
            reachability.collided = np.zeros(reachability.grid.count * reachability.bins.directions, dtype=np.uint8)
        self.sweep_sign = sweeps_roll(chain)
        self.steps = orbit_steps(chain, reachability.grid.voxel)
        self.check = cover is not None
        cover = cover if cover is not None else _no_cover()
        covers = SweepCovers.of(cover, chain) if self.check and self.sweep_sign else \
            SweepCovers(cover, cover, cover, cover, cover)
        self._covers = tuple(cover_arrays(c) for c in (cover, covers.proximal, covers.swept, covers.hand, covers.core,
                                                       covers.ring))

    def plain(self) -> "CellSampler":
        """The same loop without orbits: one pose per configuration, as sampled."""
        plain = copy.copy(self)
        plain.steps = 1
        return plain

    def expand(self, q: np.ndarray) -> np.ndarray:
        """The configurations (N * steps, n) of the orbits of q (N, n), orbit by orbit."""
        if self.steps == 1:
            return q
        angles = orbit_angles(self.chain.lower[0], self.chain.upper[0], self.steps, q[:, 0])
        expanded = np.repeat(q, self.steps, axis=0)
        expanded[:, 0] = angles.reshape(-1)
        return expanded

    @property
    def _collided(self) -> np.ndarray:
        return self.reachability.collided if self.skip_after else np.zeros(1, dtype=np.uint8)

    def new_cells(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per configuration (N, n) rad, for the poses of its orbit: keys (N, steps) voxel *
        directions + direction (-1: nothing new) and masks (uint64) of the roll bins not reached
        yet and reached free of self-collision; and blocked (N, steps), the keys with no cell
        reached yet where the pose's new cells all self-collide (-1: none)."""
        chain, grid, bins = self.chain, self.reachability.grid, self.reachability.bins
        keys = np.empty((len(q), self.steps), dtype=np.int64)
        masks = np.empty((len(q), self.steps), dtype=np.uint64)
        blocked = np.empty((len(q), self.steps), dtype=np.int64)
        first = chain.constants[0]
        orbit = ChainArrays(chain.constants, chain.axes, float(chain.lower[0]), float(chain.upper[0]), self.steps,
                            first[:3, :3] @ chain.axes[0], first[:3, 3].copy(), float(chain.lower[-1]),
                            float(chain.upper[-1]))
        in_ranges(_new_cells, len(q), np.ascontiguousarray(q, dtype=np.float64), orbit, binning_of(grid, bins),
                  self.reachability.reached, self.sweep_sign, self.check, *self._covers, self._collided,
                  self.skip_after, keys, masks, blocked, block=max(1, _BLOCK // self.steps))
        return keys, masks, blocked

    def drop_known(self, keys: np.ndarray, masks: np.ndarray) -> None:
        """Turn answers of new_cells computed against an older copy of the map's bits and
        counts into the answers against the map as it is (in place): what new_cells would have
        said, since a cell's reach and its self-collision do not depend on the map, and a copy
        with fewer counts only skips fewer keys."""
        bins = self.reachability.bins
        _drop_known(self.reachability.reached, self._collided, self.skip_after, keys.reshape(-1), masks.reshape(-1),
                    bins.directions, bins.rolls)

    def count_collided(self, blocked: np.ndarray) -> None:
        """Count a batch's blocked keys (of new_cells) in the map, after its cells are marked:
        only keys that still have no cell reached, up to skip_after. Answers computed against
        an older copy give the same counts: a key they add has no cell reached now, so none
        then, and the keys they add beyond those of the map as it is are counted skip_after
        times already."""
        if self.skip_after:
            bins = self.reachability.bins
            _count_collided(self.reachability.collided, np.uint8(self.skip_after), blocked.reshape(-1),
                            self.reachability.reached, bins.directions, bins.rolls)

    def mark(self, keys: np.ndarray, masks: np.ndarray) -> int:
        """Mark the answers of new_cells in the map; returns how many cells were new."""
        reachability = self.reachability
        reachability.forget_index()
        return int(_mark(reachability.reached, keys.reshape(-1), masks.reshape(-1), reachability.bins.directions,
                         reachability.bins.rolls))
