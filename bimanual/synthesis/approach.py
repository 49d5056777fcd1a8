"""Grasp hypotheses from approach rays (the characterisation paper, section 3.4, Table 6).

A square grid of spacing delta on each face of the object's bounding box is projected onto
the surface along the face's inward normal (ray casting). Each surface point gives approach
directions: the surface's inward normal there (alpha = 0) and, for each alpha > 0,
``azimuths`` directions tilted by alpha from it. The hand's palm point is placed at standoff
theta before the surface point along the approach direction, its approach axis along the
direction, rolled about it by each of N_r angles, in each preshape H_J.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual.errors import InvalidInputError
from bimanual.spatial import rotation_about, rotation_between, tilted_directions


ORDERS = ("shuffled", "tilts_in_turn")
ALPHA_SAMPLINGS = ("grid", "uniform")


@dataclass(frozen=True)
class ApproachParameters:
    """The characterisation paper Table 6 by default: delta 0.01 m, alpha in [0, pi/3], theta 0.01 and 0.02 m,
    rolls 0, pi/2, pi, 3pi/2 (the table's 2 pi repeats 0 and is left out). ``order``: the
    enumeration's order (see HypothesisSet), "shuffled" or "tilts_in_turn". ``alpha_sampling``:
    "grid" tilts by the ``alphas`` themselves; "uniform" draws, for each ray and each tilt of
    ``alphas`` above 0, its own alpha uniformly from (0, max(alphas)], as the paper's
    variable-angle generation does (its section 4.1, alpha in [0, pi/3]); the draws are fixed
    by the hypothesis set's seed."""

    delta: float = 0.01
    alphas: tuple[float, ...] = (0.0, np.pi / 6, np.pi / 3)
    azimuths: int = 4
    standoffs: tuple[float, ...] = (0.01, 0.02)
    rolls: tuple[float, ...] = (0.0, np.pi / 2, np.pi, 3 * np.pi / 2)
    preshapes: tuple[str, ...] | None = None   # None: every preshape of the hand
    order: str = "shuffled"
    alpha_sampling: str = "grid"

    def __post_init__(self):
        if self.order not in ORDERS:
            raise InvalidInputError(f"unknown enumeration order {self.order!r}; known: {', '.join(ORDERS)}")
        if self.alpha_sampling not in ALPHA_SAMPLINGS:
            raise InvalidInputError(f"unknown alpha sampling {self.alpha_sampling!r}; known: "
                                    f"{', '.join(ALPHA_SAMPLINGS)}")
        if not (self.delta > 0 and self.azimuths >= 1 and all(0 <= a <= np.pi / 2 for a in self.alphas)):
            raise InvalidInputError("the approach grid spacing delta must be > 0 m, azimuths >= 1, and the "
                                    "tilts alpha within [0, pi/2] rad")
        if not (self.standoffs and self.rolls and all(np.isfinite(v) for v in (*self.standoffs, *self.rolls))
                and all(0 <= v <= 1.0 for v in self.standoffs)):
            raise InvalidInputError("give at least one standoff from 0 to 1 m and one finite roll (rad)")


@dataclass(frozen=True)
class ApproachRay:
    """A surface point (m, object frame) and a unit approach direction (into the object)."""

    point: np.ndarray
    direction: np.ndarray


def surface_grid_rays(mesh, delta: float) -> list[ApproachRay]:
    """Approach rays of a delta-spaced grid on the bounding box faces projected onto the mesh
    surface: each ray starts at the surface point and points along the surface's inward
    normal there (the characterisation paper 3.4: alpha is measured from the surface normal), not along the
    projecting face's axis."""
    if not delta > 0:
        raise InvalidInputError("the grid spacing delta must be > 0 (m)")
    lower, upper = np.asarray(mesh.bounds[0]), np.asarray(mesh.bounds[1])
    origins, directions = [], []
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        grids = [np.arange(lower[a] + delta / 2, upper[a], delta) for a in others]
        if any(len(g) == 0 for g in grids):
            grids = [g if len(g) else np.array([(lower[a] + upper[a]) / 2]) for g, a in zip(grids, others)]
        u, v = np.meshgrid(*grids, indexing="ij")
        for side, start in ((1.0, upper[axis] + delta), (-1.0, lower[axis] - delta)):
            points = np.zeros((u.size, 3))
            points[:, others[0]], points[:, others[1]], points[:, axis] = u.ravel(), v.ravel(), start
            direction = np.zeros(3)
            direction[axis] = -side
            origins.append(points)
            directions.append(np.repeat(direction[None], len(points), axis=0))
    origins, directions = np.vstack(origins), np.vstack(directions)
    hits, _, triangles = mesh.ray.intersects_location(origins, directions, multiple_hits=False)
    inward = -np.asarray(mesh.face_normals)[triangles]
    return [ApproachRay(hit, normal) for hit, normal in zip(hits, inward)]


def hand_pose(point: np.ndarray, direction: np.ndarray, roll: float, standoff: float,
              approach_axis: np.ndarray, palm_point: np.ndarray) -> np.ndarray:
    """object_T_hand with the hand's approach axis along ``direction``, rolled by ``roll``
    about it, and its palm point ``standoff`` metres before ``point``."""
    rotation = rotation_about(direction, roll) @ rotation_between(approach_axis, direction)
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = point - standoff * direction - rotation @ palm_point
    return pose


@dataclass(frozen=True)
class Hypothesis:
    """One grasp hypothesis: its index in the enumeration, the hand pose and the preshape."""

    index: int
    object_T_hand: np.ndarray
    preshape: str
    ray: int
    alpha: float
    standoff: float
    roll: float


class HypothesisSet:
    """Every hypothesis of the parameters; hypothesis i is built on demand and is the same each
    time. The order is shuffled by ``seed``, so that the first N spread over the whole object.
    With ``order`` "tilts_in_turn" the tilts alpha then take turns: the first hypothesis of each
    tilt's shuffled list, then the second of each, and so on. The approach along the surface
    normal has the fewest hypotheses (one direction, against ``azimuths`` for each tilt) and
    closes in force closure most often (Panda gripper on the cookie box: 12 % against 4 % and
    0.3 %), so force-closure grasps come earlier (100 from 2,446 hypotheses against 3,399), but
    they spread less over the object (65 % of 26 directions from its centre against 81 %): the
    default stays one shuffled list."""

    def __init__(self, mesh, hand_spec, parameters: ApproachParameters, seed: int = 0):
        preshapes = parameters.preshapes or tuple(hand_spec.preshapes)
        unknown = set(preshapes) - set(hand_spec.preshapes)
        if unknown:
            raise InvalidInputError(f"hand {hand_spec.name} has no preshape {', '.join(sorted(unknown))}")
        self.rays = surface_grid_rays(mesh, parameters.delta)
        if not self.rays:
            raise InvalidInputError("no approach ray hits the object: is the grid spacing larger than the object?")
        self.hand_spec = hand_spec
        ray_directions = np.array([ray.direction for ray in self.rays])
        # per tilt, each ray's alpha (rad): the grid's, or drawn (ApproachParameters.alpha_sampling)
        draws, largest = np.random.default_rng([seed, 7]), max(parameters.alphas)
        self.ray_alphas = [largest - draws.uniform(0.0, largest, len(self.rays))            # (0, largest]
                           if parameters.alpha_sampling == "uniform" and alpha > 0 else np.full(len(self.rays), alpha)
                           for alpha in parameters.alphas]
        self.tilts = [tilted_directions(ray_directions, alphas, parameters.azimuths) for alphas in self.ray_alphas]
        # the hypotheses of one ray, in order; hypothesis e is entry e % len of ray e // len
        self.per_ray = [(a, d, standoff, roll, preshape)
                        for a, directions in enumerate(self.tilts)
                        for d in range(directions.shape[1])
                        for standoff in parameters.standoffs
                        for roll in parameters.rolls
                        for preshape in preshapes]
        order = np.random.default_rng(seed).permutation(len(self.rays) * len(self.per_ray))
        if parameters.order == "tilts_in_turn":
            tilts = np.array([entry[0] for entry in self.per_ray])[order % len(self.per_ray)]
            turn = np.zeros(len(order), dtype=np.int64)
            for tilt in range(len(self.tilts)):
                mine = np.flatnonzero(tilts == tilt)
                turn[mine] = np.arange(len(mine))
            order = order[np.lexsort((tilts, turn))]
        self.order = order

    def __len__(self) -> int:
        return len(self.order)

    def __getitem__(self, index: int) -> Hypothesis:
        ray_index, entry = divmod(int(self.order[index]), len(self.per_ray))
        a, d, standoff, roll, preshape = self.per_ray[entry]
        alpha, direction = self.ray_alphas[a][ray_index], self.tilts[a][ray_index, d]
        object_T_hand = hand_pose(self.rays[ray_index].point, direction, roll, standoff,
                                  self.hand_spec.approach_axis, self.hand_spec.palm_point)
        return Hypothesis(index, object_T_hand, preshape, ray_index, float(alpha), float(standoff), float(roll))
