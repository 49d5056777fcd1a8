"""Batched forward kinematics of one arm in numpy, for building maps fast.

The arm's chain is read once from the pinocchio model: with every joint that is not the
arm's held at the reference posture, world_T_tcp = world_T_base C_0 R_1(q_1) C_1 ... R_n(q_n) C_n,
with constant transforms C_k and revolute motions R_k about each joint's axis. Millions of
configurations then cost a few batched 4x4 products; tests check it against pinocchio.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual.errors import InvalidInputError
from bimanual.spatial import rotations_about


@dataclass(frozen=True)
class ArmChain:
    """constants: (n + 1, 4, 4) C_0..C_n; axes: (n, 3) unit joint axes in their joint frames."""

    constants: np.ndarray
    axes: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def from_setup(cls, setup, arm_name: str) -> "ArmChain":
        import pinocchio as pin

        arm = setup.arm(arm_name)
        instance = setup.instances[arm.robot]
        model, data = instance.model, instance.model.createData()
        q = instance.reference.copy()
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        ids = [model.getJointId(name) for name in arm.joints]
        axes = []
        for joint_id in ids:
            joint = model.joints[joint_id]
            kind = joint.shortname()
            if kind in ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRUBX", "JointModelRUBY",
                        "JointModelRUBZ"):
                axes.append(np.eye(3)["XYZ".index(kind[-1])])
            elif kind == "JointModelRevoluteUnaligned":
                axes.append(np.asarray(joint.extract().axis, dtype=float))
            else:
                raise InvalidInputError(f"arm {arm_name}: joint {model.names[joint_id]} ({kind}) is not revolute")
        homogeneous = lambda placement: placement.homogeneous  # noqa: E731
        constants = [instance.world_T_base @ homogeneous(data.oMi[model.parents[ids[0]]])
                     @ homogeneous(model.jointPlacements[ids[0]])]
        for current, following in zip(ids[:-1], ids[1:]):
            constants.append(np.linalg.inv(homogeneous(data.oMi[current])) @ homogeneous(data.oMi[model.parents[following]])
                             @ homogeneous(model.jointPlacements[following]))
        constants.append(np.linalg.inv(homogeneous(data.oMi[ids[-1]])) @ homogeneous(data.oMf[arm.tcp_frame_id]))
        return cls(np.array(constants), np.array(axes), arm.lower.copy(), arm.upper.copy())

    @property
    def dof(self) -> int:
        return len(self.axes)

    def tcp_poses(self, q: np.ndarray) -> np.ndarray:
        """world_T_tcp (N, 4, 4) of configurations q (N, n), rad."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        poses = np.broadcast_to(self.constants[0], (len(q), 4, 4)).copy()
        for k, axis in enumerate(self.axes):
            poses = poses @ _revolute(axis, q[:, k]) @ self.constants[k + 1]
        return poses

    def joint_frames(self, q: np.ndarray) -> np.ndarray:
        """(frames, world_T_tcp): the world frames (N, n, 4, 4) of the arm's joints after their
        motion, and the TCP poses (N, 4, 4), for configurations q (N, n) rad."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        frames = np.empty((len(q), self.dof, 4, 4))
        pose = np.broadcast_to(self.constants[0], (len(q), 4, 4))
        for k, axis in enumerate(self.axes):
            frames[:, k] = pose @ _revolute(axis, q[:, k])
            pose = frames[:, k] @ self.constants[k + 1]
        return frames, pose

    def sample(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """Configurations drawn uniformly within the joint limits, (count, n)."""
        return rng.uniform(self.lower, self.upper, size=(count, self.dof))


def _revolute(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(N, 4, 4) rotations by ``angles`` (N,) rad about the unit ``axis`` (3,)."""
    result = np.zeros((len(angles), 4, 4))
    result[:, :3, :3] = rotations_about(axis, angles)
    result[:, 3, 3] = 1.0
    return result
