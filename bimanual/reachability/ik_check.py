"""Checking a map against inverse kinematics: accuracy, false positives, false negatives.

Test poses are drawn half from the forward kinematics of random configurations (poses the
arm certainly reaches) and half uniformly in the map's bounds with uniform random
orientations (mostly unreachable). Each is solved by damped least-squares IK with pinocchio
from several random starts, within the joint limits; a pose counts as reachable when the
solution is within 5 mm and 0.05 rad. For a map built without self-colliding samples, the
poses from forward kinematics are of configurations python-fcl finds free of self-collision,
and an IK solution counts only when python-fcl finds it free (the exact bodies, not the
map's sphere cover). The map answers reachable when the pose's cell was reached. False
positives: map yes, IK no; false negatives: map no, IK yes (shares of all poses).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual.errors import InvalidInputError
from bimanual.reachability.chain import ArmChain


@dataclass
class IKCheck:
    """Shares of all poses, and per pose: the target (world_T_tcp), the map's answer, whether
    the arm reaches it (IK), and the IK solution (arm joints, rad; None where unsolved or
    where the pose came from forward kinematics)."""

    poses: int
    accuracy: float
    false_positives: float
    false_negatives: float
    ik_reachable: float
    targets: np.ndarray
    answers: np.ndarray
    truth: np.ndarray
    solutions: list


def solve_ik(setup, arm_name: str, target: np.ndarray, rng: np.random.Generator, restarts: int = 8,
             iterations: int = 150, position_tolerance: float = 5e-3, rotation_tolerance: float = 0.05,
             accept=None) -> np.ndarray | None:
    """Arm joints (rad) that bring the TCP to ``target`` (world_T_tcp) within tolerance (and,
    given ``accept(q_arm) -> bool``, that it accepts), from the first restart that does; None
    when no restart does."""
    import pinocchio as pin

    arm = setup.arm(arm_name)
    instance = setup.instances[arm.robot]
    model, data = instance.model, instance.model.createData()
    base_T_target = pin.SE3(np.linalg.inv(instance.world_T_base) @ target)
    columns = np.array([model.joints[model.getJointId(j)].idx_v for j in arm.joints])
    for _ in range(restarts):
        q_arm = rng.uniform(arm.lower, arm.upper)
        for _ in range(iterations):
            q = setup.configuration(arm_name, q_arm)
            pin.forwardKinematics(model, data, q)
            current = pin.updateFramePlacement(model, data, arm.tcp_frame_id)
            error = pin.log6(current.actInv(base_T_target)).vector
            if np.linalg.norm(error[:3]) < position_tolerance and np.linalg.norm(error[3:]) < rotation_tolerance:
                if accept is None or accept(q_arm):
                    return q_arm
                break
            jacobian = pin.computeFrameJacobian(model, data, q, arm.tcp_frame_id, pin.ReferenceFrame.LOCAL)[:, columns]
            step = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + 1e-4 * np.eye(6), error)
            q_arm = np.clip(q_arm + step, arm.lower, arm.upper)
    return None


def ik_check(reachability, setup, arm_name: str, count: int = 400, seed: int = 0, progress=None) -> IKCheck:
    """Compare the map's answers with IK on ``count`` poses (see the module doc)."""
    from bimanual.reachability.exact_bodies import ExactBodies

    rng = np.random.default_rng(seed)
    chain = ArmChain.from_setup(setup, arm_name)
    free = None
    if reachability.self_collision:
        exact = ExactBodies(setup, arm_name)
        free = lambda q_arm: not exact.collides(q_arm)  # noqa: E731
    configurations = []
    for _ in range(100 * count):
        if len(configurations) == count // 2:
            break
        q = chain.sample(rng, 1)[0]
        if free is None or free(q):
            configurations.append(q)
    if len(configurations) < count // 2:
        raise InvalidInputError(f"{setup.name} {arm_name}: python-fcl finds almost every configuration "
                                "self-colliding; check the setup's collision pairs")
    reached = chain.tcp_poses(np.array(configurations).reshape(-1, chain.dof))
    uniform = np.repeat(np.eye(4)[None], count - count // 2, axis=0)
    uniform[:, :3, 3] = rng.uniform(reachability.grid.lower, reachability.grid.upper, (len(uniform), 3))
    uniform[:, :3, :3] = reachability.bins.rotation_of(rng.integers(0, reachability.bins.count, len(uniform)))
    uniform[:, :3, :3] = uniform[:, :3, :3] @ _small_rotations(rng, len(uniform))
    poses = np.concatenate([reached, uniform])
    answers = reachability.query(poses)[0]
    truth = np.zeros(len(poses), dtype=bool)
    solutions = [None] * len(poses)
    for k, target in enumerate(poses):
        if k >= len(reached):
            solutions[k] = solve_ik(setup, arm_name, target, rng, accept=free)
        truth[k] = k < len(reached) or solutions[k] is not None
        if progress is not None:
            progress.update(1)
    return IKCheck(len(poses), float(np.mean(answers == truth)), float(np.mean(answers & ~truth)),
                   float(np.mean(~answers & truth)), float(truth.mean()), poses, answers, truth, solutions)


def _small_rotations(rng: np.random.Generator, count: int) -> np.ndarray:
    """Random rotations within a bin's width, so test orientations are not bin centres."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(rng.normal(0.0, 0.05, (count, 3))).as_matrix()
