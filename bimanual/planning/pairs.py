"""Step 2 of the planner: bimanual grasp pairs whose hands do not collide (python-fcl).

Every left grasp meets every right grasp on the same object: the two hands, each at its
object_T_hand with its grasp joints, must not overlap anywhere (all links). Most pairs sit on
different sides of the object, so the test goes from coarse to exact:

1. each hand of a grasp is bounded by one sphere (over its bodies' bounding spheres): pairs
   whose spheres are apart are free, decided for all pairs at once (numpy);
2. for the remaining pairs, body against body by bounding spheres;
3. python-fcl decides the body pairs whose spheres overlap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual.errors import InvalidInputError


@dataclass(frozen=True)
class PlacedHands:
    """One hand at each of N grasps, object frame: body poses (N, G, 4, 4), bounding-sphere
    centres (N, G, 3) and radii (G,), m; and one sphere per grasp holding them, (N, 3), (N,)."""

    poses: np.ndarray
    centres: np.ndarray
    radii: np.ndarray
    hand_centres: np.ndarray
    hand_radii: np.ndarray

    @classmethod
    def of(cls, hand, object_T_hands, joints: list[dict]) -> "PlacedHands":
        """The hand (HandModel) at object_T_hands (N, 4, 4) with joint values {name: value} each."""
        object_T_hands = np.asarray(object_T_hands, dtype=float).reshape(-1, 4, 4)
        if len(joints) != len(object_T_hands):
            raise InvalidInputError("one set of joint values per hand pose")
        poses = np.stack([pose @ hand.geometry_poses(hand.configuration(values))
                          for pose, values in zip(object_T_hands, joints)]) if len(joints) else \
            np.zeros((0, len(hand.geometries), 4, 4))
        local = np.array([g.bound_centre for g in hand.geometries])
        radii = np.array([g.bound_radius for g in hand.geometries])
        centres = np.einsum("ngij,gj->ngi", poses[..., :3, :3], local) + poses[..., :3, 3]
        hand_centres = centres.mean(axis=1) if len(poses) else np.zeros((0, 3))
        hand_radii = (np.linalg.norm(centres - hand_centres[:, None], axis=2) + radii).max(axis=1) \
            if len(poses) else np.zeros(0)
        return cls(poses, centres, radii, hand_centres, hand_radii)


def colliding_pairs(left_hand, left: PlacedHands, right_hand, right: PlacedHands) -> np.ndarray:
    """(N_left, N_right) bool: True where the two hands overlap.

    ``left_hand`` and ``right_hand`` are HandModels (two instances, even of one hand: their
    FCL bodies are moved independently)."""
    if left_hand is right_hand:
        raise InvalidInputError("give two hand model instances (HandModel(spec) makes another)")
    gaps = np.linalg.norm(left.hand_centres[:, None] - right.hand_centres[None], axis=2)
    candidates = gaps < left.hand_radii[:, None] + right.hand_radii[None]
    result = np.zeros(candidates.shape, dtype=bool)
    reach = left.radii[:, None] + right.radii[None]
    for i in np.flatnonzero(candidates.any(axis=1)):
        placed_left = False
        for j in np.flatnonzero(candidates[i]):
            near = np.linalg.norm(left.centres[i][:, None] - right.centres[j][None], axis=2) < reach
            if not near.any():
                continue
            if not placed_left:
                for geometry, pose in zip(left_hand.geometries, left.poses[i]):
                    geometry.body.move(pose)
                placed_left = True
            result[i, j] = _bodies_collide(left_hand, right_hand, right.poses[j], near)
    return result


def _bodies_collide(left_hand, right_hand, right_poses: np.ndarray, near: np.ndarray) -> bool:
    from bimanual.geometry.collision import collide

    moved = set()
    for a, b in zip(*np.nonzero(near)):
        if b not in moved:
            right_hand.geometries[b].body.move(right_poses[b])
            moved.add(b)
        if collide(left_hand.geometries[a].body, right_hand.geometries[b].body):
            return True
    return False
