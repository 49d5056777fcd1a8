"""Twin arms: two arms of one model placed side by side (the two Pandas) reach the same cells
in their own base frames, so one map serves both.

Arm B is a twin of arm A when both are the same chain of the same URDF (its content), with the
same TCP, the same values of every other joint, the same own-robot collision pairs (the only
bodies a map is filtered against: RobotSetup.map_collision_pairs) and the same base rotation in
the world. Then B at joints q is A at q moved by t_B - t_A (world_T_base_B = world_T_base_A
+ that translation), pose for pose: B's map is A's with its grid moved by that translation,
the same bits (a map of B built on its own differs only where a position's rounding at a voxel
border differs; on the two Pandas, 0.8 m apart at 5 cm voxels, in no cell). A mirror-image arm
(Baxter's) is no twin: its direction bins do not map onto themselves under a reflection.
"""

from __future__ import annotations

import numpy as np

from bimanual.reachability.grid import VoxelGrid
from bimanual.reachability.maps import ReachabilityMap


def twin_of(setup, arm_name: str) -> str | None:
    """The first arm of ``setup`` (a RobotSetup) before ``arm_name`` whose map is also this
    arm's, moved (see the module); None when there is none."""
    from bimanual.reachability.build import arm_identity

    identity = arm_identity(setup, arm_name)
    for other in setup.arms:
        if other == arm_name:
            return None
        if _same_arm(setup, arm_name, identity, other, arm_identity(setup, other)):
            return other
    return None


def _same_arm(setup, arm_name, identity, other, other_identity) -> bool:
    same_model = (identity.urdf_sha256, identity.tcp_frame, identity.joints, identity.fixed_joints) == \
        (other_identity.urdf_sha256, other_identity.tcp_frame, other_identity.joints, other_identity.fixed_joints)
    if not same_model or np.any(identity.world_T_base[:3, :3] != other_identity.world_T_base[:3, :3]):
        return False
    own = [(a, b) for _, a, _, b in setup.map_collision_pairs(arm_name)]
    others = [(a, b) for _, a, _, b in setup.map_collision_pairs(other)]
    robot, other_robot = (setup.instances[setup.arm(name).robot] for name in (arm_name, other))
    names = [item.name for item in robot.collision_model.geometryObjects]
    other_names = [item.name for item in other_robot.collision_model.geometryObjects]
    return own == others and names == other_names and np.array_equal(robot.reference, other_robot.reference)


def moved_map(source: ReachabilityMap, setup, arm_name: str) -> ReachabilityMap:
    """The map of ``arm_name`` from its twin's map ``source``: the same bits (not copied), the
    grid moved by the difference of the two bases' translations (m), the arm's identity."""
    from bimanual.reachability.build import arm_identity

    identity = arm_identity(setup, arm_name)
    offset = identity.world_T_base[:3, 3] - source.identity.world_T_base[:3, 3]
    grid = VoxelGrid(source.grid.lower + offset, source.grid.voxel, source.grid.shape)
    return ReachabilityMap(identity, grid, source.bins, source.read_bits(), source.samples, list(source.coverage),
                           source.self_collision, source.frontier, source.skip_after, source.collided)
