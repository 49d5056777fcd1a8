"""Step 4 of the planner and the collision checks of step 8: the setup's table and the user's
obstacles, and the hands and arms against them (python-fcl).

Each setup declares its table (``"table"`` in ``robots/setups/*.json``: the height of its top
in the world frame, its size and the centre of its top, metres). A hand at a grasp must not
touch it; at the plan's configuration no arm link may either (links fixed to a robot's base,
which stands on or by the table, are not checked).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual.errors import InvalidInputError


@dataclass(frozen=True)
class Table:
    """height: z of the top (m, world frame); size (x, y, thickness) m; center (x, y) of the top."""

    height: float
    size: tuple[float, float, float]
    center: tuple[float, float]
    _front: tuple[float, float] | None = None

    @classmethod
    def of(cls, setup) -> "Table":
        entry = setup.spec.get("table")
        if entry is None:
            raise InvalidInputError(f"setup {setup.name} declares no table (add \"table\" to its file)")
        front = entry.get("front")
        return cls(float(entry["height"]), tuple(float(v) for v in entry["size"]),
                   tuple(float(v) for v in entry["center"]), None if front is None else tuple(map(float, front)))

    @property
    def front(self) -> np.ndarray:
        """(x, y) where objects are put by default: the setup's ``"front"``, else the top's centre."""
        return np.asarray(self._front if self._front is not None else self.center, dtype=float)

    def body(self):
        from bimanual.geometry.collision import table_body

        return table_body(self.height, self.size, self.center)


def hands_touch(hand, world_T_bodies: np.ndarray, obstacles: list) -> np.ndarray:
    """(N,) bool: whether the hand (HandModel), its bodies at world_T_bodies (N, G, 4, 4),
    touches any of the Bodies ``obstacles`` (the table, obstacle meshes)."""
    from bimanual.geometry.collision import collide

    touching = np.zeros(len(world_T_bodies), dtype=bool)
    for n, poses in enumerate(world_T_bodies):
        for geometry, pose in zip(hand.geometries, poses):
            geometry.body.move(pose)
            if any(collide(geometry.body, obstacle) for obstacle in obstacles):
                touching[n] = True
                break
    return touching


def resting_pose(table: Table, mesh, clearance: float = 1e-3) -> np.ndarray:
    """world_T_object of the object resting on the table at its front point: on a face of its
    convex hull (trimesh's stable poses, those with at least a tenth of the likeliest one's
    probability), the one turned least from the object's own frame (the catalogue models its
    objects upright), ``clearance`` metres above the top, its centre of mass over the front."""
    import trimesh

    transforms, probabilities = trimesh.poses.compute_stable_poses(mesh)
    candidates = [t for t, p in zip(transforms, probabilities) if p >= 0.1 * max(probabilities)]
    turn = [np.arccos(np.clip((np.trace(np.asarray(t)[:3, :3]) - 1) / 2, -1, 1)) for t in candidates]
    pose = np.array(candidates[int(np.argmin(turn))], dtype=float)
    resting = mesh.copy()
    resting.apply_transform(pose)
    pose[:2, 3] += table.front - resting.center_mass[:2]
    pose[2, 3] += table.height + clearance - resting.bounds[0][2]
    return pose


def obstacle_body(path: str, world_T_obstacle: np.ndarray, scale: float = 1.0):
    """An obstacle (python-fcl Body) from a mesh file (metres after ``scale``) at world_T_obstacle."""
    from bimanual.geometry.collision import Body, mesh_geometry
    from bimanual.geometry.objects import load_mesh_object

    mesh = load_mesh_object(path, scale=scale, mass=1.0).mesh      # checked and repaired like objects
    return Body(mesh_geometry(mesh.vertices, mesh.faces), np.asarray(world_T_obstacle, dtype=float), str(path))
