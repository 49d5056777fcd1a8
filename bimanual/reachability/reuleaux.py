"""Export of a map to the HDF5 layout of reuleaux (the ROS reachability-map tool), so that
its visualisation and base-placement tools can read maps built here.

Written: group /Spheres, dataset sphere_dataset (S, 4): voxel centre x, y, z (m) and the
reachability index in percent, with attribute Resolution (voxel side, m); group /Poses,
dataset poses_dataset (P, 10): voxel centre x, y, z, then a reached TCP pose x, y, z,
qx, qy, qz, qw (the bin's representative orientation at the voxel centre).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from bimanual.files import atomic_output
from bimanual.reachability.bits import unpacked
from bimanual.reachability.maps import ReachabilityMap


def export_reuleaux(reachability: ReachabilityMap, output: str | Path) -> tuple[int, int]:
    """Write the reuleaux file; returns (spheres, poses)."""
    import h5py

    index = reachability.reachability_index()
    voxels = np.flatnonzero(index > 0)
    centers = reachability.grid.center_of(voxels)
    bits = unpacked(reachability.reached[voxels], reachability.bins.count)
    rows, orientations = np.nonzero(bits)
    quaternions = Rotation.from_matrix(reachability.bins.rotation_of(orientations)).as_quat()     # x, y, z, w
    spheres = np.hstack([centers, 100.0 * index[voxels, None]])
    poses = np.hstack([centers[rows], centers[rows], quaternions])
    output = Path(output)
    with atomic_output(output) as partial, h5py.File(partial, "w") as f:
        sphere_set = f.create_group("Spheres").create_dataset("sphere_dataset", data=spheres)
        sphere_set.attrs["Resolution"] = reachability.grid.voxel
        f.create_group("Poses").create_dataset("poses_dataset", data=poses, compression="gzip")
    return len(spheres), len(poses)
