"""A hand's closing volume: where its moving bodies can be while it closes from a preshape,
bounded once per hand and preshape in the hand frame.

While the hand closes, each closing joint runs from its preshape value towards its limit in
the closing direction and may stop anywhere on the way (contact, its finger's rule), so every
posture of the closure lies in the box of those joint ranges. For each group of bodies moved
by the same closing joints (a finger), the box is sampled on a grid, and the bodies' bounding
spheres at the samples are bounded by one axis-aligned box of the hand frame, grown by the
largest distance a sphere's centre moves between two neighbouring samples (summed over the
joints) and by the contact tolerance. A hypothesis whose boxes all miss the object (python-fcl)
cannot make a finger contact: it is dropped before any closure step, and no grasp is lost (a
grasp needs a contact pushed by a joint).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np

from bimanual.geometry.collision import Body, box_geometry, collide

GRID_POSTURES = 300       # about this many sampled postures per group of bodies (5 to 17 per joint)


@dataclass
class ClosingVolume:
    """Boxes of the hand frame: ``poses`` (k, 4, 4) hand_T_box (translation only), ``bodies``
    their python-fcl boxes (sides ``sizes`` (k, 3), m)."""

    poses: np.ndarray
    sizes: np.ndarray
    bodies: list

    def misses(self, target_body, object_T_hand: np.ndarray) -> bool:
        """True when no box meets the object (its FCL body at the identity) with the hand at
        object_T_hand."""
        for body, pose in zip(self.bodies, self.poses):
            body.move(object_T_hand @ pose)
            if collide(body, target_body):
                return False
        return True


def closing_volume(hand, preshape: dict[str, float], tolerance: float = 1e-3) -> ClosingVolume:
    """The closing volume of ``hand`` (a HandModel) from the joint values ``preshape``, cached
    on the hand per preshape; ``tolerance`` (m) as the closure's contact tolerance."""
    cache = hand.__dict__.setdefault("_closing_volumes", {})
    key = (tuple(sorted(preshape.items())), float(tolerance))
    if key not in cache:
        cache[key] = _bound(hand, preshape, tolerance)
    return cache[key]


def _bound(hand, preshape: dict[str, float], tolerance: float) -> ClosingVolume:
    spec = hand.spec
    closing = list(spec.closing_joints)
    groups: dict[tuple[str, ...], list[int]] = {}
    for index in hand.bodies_moved_by(closing):
        supports = set(hand.model.supports[hand.geometries[index].joint_id])
        groups.setdefault(tuple(j for j in closing if hand.joint_ids[j] in supports), []).append(index)
    base = hand.configuration(preshape)
    poses, sizes = [], []
    for joints, bodies in groups.items():
        samples = int(np.clip(round(GRID_POSTURES ** (1.0 / len(joints))), 5, 17))
        ranges = []
        for joint in joints:
            limit = hand.upper[joint] if spec.closing_direction[joint] > 0 else hand.lower[joint]
            ranges.append(np.linspace(base[hand.q_index[joint]], limit, samples))
        centres = []
        columns = [hand.q_index[j] for j in joints]
        bound_centres = np.array([hand.geometries[i].bound_centre for i in bodies])
        for values in product(*ranges):
            q = base.copy()
            q[columns] = values
            hand_T_bodies = hand.geometry_poses(q, bodies)
            centres.append(np.einsum("bij,bj->bi", hand_T_bodies[:, :3, :3], bound_centres) + hand_T_bodies[:, :3, 3])
        grid = np.array(centres).reshape(*(samples,) * len(joints), len(bodies), 3)
        step = sum(float(np.linalg.norm(np.diff(grid, axis=axis), axis=-1).max()) for axis in range(len(joints)))
        radii = np.array([hand.geometries[i].bound_radius for i in bodies])
        flat = grid.reshape(-1, len(bodies), 3)
        lower = (flat - radii[:, None]).min(axis=(0, 1)) - step - tolerance
        upper = (flat + radii[:, None]).max(axis=(0, 1)) + step + tolerance
        pose = np.eye(4)
        pose[:3, 3] = 0.5 * (lower + upper)
        poses.append(pose)
        sizes.append(upper - lower)
    return ClosingVolume(np.array(poses).reshape(-1, 4, 4), np.array(sizes).reshape(-1, 3),
                         [Body(box_geometry(size), name="closing volume") for size in sizes])
