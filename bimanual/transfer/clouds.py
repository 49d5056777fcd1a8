"""The point clouds and the box of the transfer-quality paper, section 4.1: the object P_g, the grasping hand P_h,
its oriented minimum-volume bounding box MBB-P_h, and the part of the object outside it.

- P_g: n points spread evenly over the object's surface by Poisson-disk sample elimination
  (open3d's ``sample_points_poisson_disk``: Yuksel's method, from 5 n uniform samples; exactly
  n points), with the surface's inward normals there.
- P_h: the vertices of the hand's collision surfaces at its grasp joints (primitives
  tessellated), in the object frame. The box of a point set is the box of its convex hull, and
  these vertices span exactly the hull of the hand's surfaces, so no sampled cloud can give a
  tighter box that still holds the hand.
- MBB-P_h: trimesh's ``oriented_bounds`` (the smallest box over orientations aligned with a
  face of the convex hull: O'Rourke's theorem puts a face of the minimal box on a hull face in
  most cases, so it is minimal there and close to minimal otherwise; ``scripts/bench_transfer.py``
  measures it against a random search over orientations).
- S_p: the area of the object's mesh outside the box, exactly (its triangles clipped by the
  box's six planes) where the paper triangulates P_p by greedy projection: both measure the surface
  area of the part of the object the box leaves free, ours without triangulation error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual.errors import InvalidInputError


def object_cloud(mesh, count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """P_g: ``count`` evenly spread surface points (n, 3) and inward normals (n, 3), object frame."""
    import open3d as o3d

    if count < 10:
        raise InvalidInputError("give at least 10 object points", ("count",))
    o3d.utility.random.seed(int(seed))
    surface = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(mesh.vertices, dtype=float)),
                                        o3d.utility.Vector3iVector(np.asarray(mesh.faces, dtype=np.int32)))
    points = np.asarray(surface.sample_points_poisson_disk(int(count)).points)
    _, _, triangles = mesh.nearest.on_surface(points)
    return points, -np.asarray(mesh.face_normals[triangles])


@dataclass(frozen=True)
class Box:
    """An oriented box: ``object_T_box`` (4, 4), its centre and axes; ``extents`` (3,) side
    lengths, m."""

    object_T_box: np.ndarray
    extents: np.ndarray

    @property
    def volume(self) -> float:
        return float(np.prod(self.extents))

    def local(self, points: np.ndarray) -> np.ndarray:
        """Points (..., 3) of the object frame in the box's frame (its centre the origin)."""
        return (np.asarray(points, dtype=float) - self.object_T_box[:3, 3]) @ self.object_T_box[:3, :3]

    def contains(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Which points (N, 3) (object frame) lie inside the box grown by ``margin`` (m)."""
        return np.all(np.abs(self.local(points)) <= self.extents / 2 + margin, axis=1)


def minimum_box(points: np.ndarray) -> Box:
    """MBB of a point set (N, 3): trimesh's minimum-volume oriented bounds (see the module doc)."""
    import trimesh

    points = np.asarray(points, dtype=float)
    if len(points) < 4 or not np.all(np.isfinite(points)):
        raise InvalidInputError("a bounding box needs at least 4 finite points")
    to_box, extents = trimesh.bounds.oriented_bounds(points)
    return Box(np.linalg.inv(to_box), np.asarray(extents, dtype=float))


def hand_box(hand, grasp) -> Box:
    """MBB-P_h of a stored grasp (a database row) of the HandModel ``hand``, object frame."""
    return minimum_box(hand.surface_vertices(np.asarray(grasp.object_T_hand, dtype=float),
                                             hand.configuration(grasp.joints)))


def area_outside(mesh, box: Box) -> float:
    """The area (m^2) of the mesh's surface outside the box: the whole area minus the area of
    the triangles clipped to the box (Sutherland-Hodgman against its six planes; triangles
    wholly inside count whole, wholly outside not at all)."""
    triangles = box.local(mesh.vertices)[np.asarray(mesh.faces)]                # (F, 3, 3) box frame
    half = box.extents / 2
    inside = np.all(np.abs(triangles) <= half, axis=(1, 2))
    apart = np.any(np.all(triangles > half, axis=1) | np.all(triangles < -half, axis=1), axis=1)
    clipped = sum(_clipped_area(triangle, half) for triangle in triangles[~inside & ~apart])
    return float(mesh.area - mesh.area_faces[inside].sum() - clipped)


def _clipped_area(triangle: np.ndarray, half: np.ndarray) -> float:
    polygon = list(triangle)
    for axis in range(3):
        for sign in (1.0, -1.0):
            kept = []
            for k, current in enumerate(polygon):
                previous = polygon[k - 1]
                current_in, previous_in = sign * current[axis] <= half[axis], sign * previous[axis] <= half[axis]
                if current_in != previous_in:
                    t = (sign * half[axis] - previous[axis]) / (current[axis] - previous[axis])
                    kept.append(previous + t * (current - previous))
                if current_in:
                    kept.append(current)
            polygon = kept
            if len(polygon) < 3:
                return 0.0
    points = np.array(polygon)
    return 0.5 * float(np.linalg.norm(np.cross(points[1:-1] - points[0], points[2:] - points[0]).sum(axis=0)))
