"""Dual-arm setups (``robots/setups/*.json``): one or more example-robot-data models placed in a
world frame, two named arms (joint chain and TCP frame), their hands and self-collision pairs.

All joints not in an arm stay at the model's reference posture (the SRDF's, else neutral).
Forward kinematics returns world_T_tcp, 4x4, metres.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from bimanual.errors import InvalidInputError
from bimanual.resources import data_folder


@dataclass
class RobotInstance:
    """One model in the world: pinocchio model/data, collision model, base placement, reference q."""

    name: str
    model_name: str
    model: object
    data: object
    collision_model: object
    world_T_base: np.ndarray
    reference: np.ndarray
    urdf: str
    srdf: str | None


@dataclass
class Arm:
    """An arm: its robot instance, joints (q indices), TCP frame and hand."""

    name: str
    robot: str
    joints: tuple[str, ...]
    tcp_frame: str
    tcp_frame_id: int
    q_indices: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    hand: str | None
    continuous: np.ndarray   # (n,) True for unbounded joints, stored as (cos, sin) in q

    def set(self, q: np.ndarray, q_arm: np.ndarray) -> None:
        """Write arm angles (rad) into a model configuration q (rows of a (N, nq) array too)."""
        q_arm = np.asarray(q_arm, dtype=float)
        for k, index in enumerate(self.q_indices):
            if self.continuous[k]:
                q[..., index], q[..., index + 1] = np.cos(q_arm[..., k]), np.sin(q_arm[..., k])
            else:
                q[..., index] = q_arm[..., k]


def setup_names() -> list[str]:
    folder = data_folder("robots").joinpath("setups")
    return sorted(entry.name[:-5] for entry in folder.iterdir() if entry.name.endswith(".json"))


def setup_spec(name: str) -> dict:
    if name not in setup_names():
        raise InvalidInputError(f"unknown robot {name!r}; known: {', '.join(setup_names())}")
    return json.loads(data_folder("robots").joinpath("setups", f"{name}.json").read_text())


class RobotSetup:
    """A loaded setup (see the module doc)."""

    def __init__(self, spec: dict):
        import pinocchio as pin

        from bimanual.kinematics.models import load_robot

        self._pin = pin
        self.spec = spec
        self.name = spec["name"]
        self.world_frame = spec["world_frame"]
        self.instances: dict[str, RobotInstance] = {}
        for entry in spec["robots"]:
            robot = load_robot(entry["model"])
            model = robot.model
            reference = robot.q0 if robot.q0 is not None else pin.neutral(model)
            collision = robot.collision_model.copy()
            self.instances[entry["name"]] = RobotInstance(
                entry["name"], entry["model"], model, model.createData(), collision,
                np.asarray(entry["world_T_base"], dtype=float), np.array(reference), robot.urdf, robot.srdf)
        self.arms: dict[str, Arm] = {}
        for arm_name, entry in spec["arms"].items():
            instance = self.instances[entry["robot"]]
            model = instance.model
            missing = [j for j in entry["joints"] if not model.existJointName(j)]
            if missing or not model.existFrame(entry["tcp_frame"]):
                raise InvalidInputError(f"setup {self.name}, arm {arm_name}: unknown joints {missing} or TCP frame")
            ids = [model.getJointId(j) for j in entry["joints"]]
            indices = np.array([model.joints[i].idx_q for i in ids])
            continuous = np.array([model.joints[i].nq == 2 for i in ids])
            lower = np.where(continuous, -np.pi, model.lowerPositionLimit[indices])
            upper = np.where(continuous, np.pi, model.upperPositionLimit[indices])
            self.arms[arm_name] = Arm(arm_name, entry["robot"], tuple(entry["joints"]), entry["tcp_frame"],
                                      model.getFrameId(entry["tcp_frame"]), indices, lower, upper,
                                      entry.get("hand"), continuous)
        self.collision_pairs = self._collision_pairs(spec.get("self_collision", {}))

    # -- kinematics --------------------------------------------------------------------
    def configuration(self, arm_name: str, q_arm: np.ndarray) -> np.ndarray:
        """The full q of the arm's robot with the arm joints at q_arm (rad)."""
        arm = self.arm(arm_name)
        q = self.instances[arm.robot].reference.copy()
        arm.set(q, q_arm)
        return q

    def robot_configurations(self, q_arms: dict[str, np.ndarray],
                             hand_joints: dict[str, dict[str, float]] | None = None) -> dict[str, np.ndarray]:
        """The full q of every robot instance with the given arms at their angles {arm: q_arm}
        (rad), the joints {arm: {joint: value}} of an arm's robot at theirs (a hand's grasp
        joints, rad or m; names the model lacks are left out: a hand that is not the model's
        own), and everything else at the reference posture."""
        q = {name: instance.reference.copy() for name, instance in self.instances.items()}
        for arm_name, q_arm in q_arms.items():
            arm = self.arm(arm_name)
            arm.set(q[arm.robot], q_arm)
        for arm_name, values in (hand_joints or {}).items():
            robot = self.arm(arm_name).robot
            model = self.instances[robot].model
            for joint, value in values.items():
                if model.existJointName(joint) and model.joints[model.getJointId(joint)].nq == 1:
                    q[robot][model.joints[model.getJointId(joint)].idx_q] = float(value)
        return q

    @cached_property
    def arm_against_arm_pairs(self) -> list[tuple[str, int, str, int]]:
        """Every pair of collision bodies, one moved by each of two arms (their links and
        hands), that the setup's pairs do not already hold: an SRDF leaves out pairs it never
        saw collide at its reference postures (Baxter's elbows), which crossed arms do."""
        moved = {}
        for arm_name, arm in self.arms.items():
            model = self.instances[arm.robot].model
            joints = {model.getJointId(j) for j in arm.joints}
            items = self.instances[arm.robot].collision_model.geometryObjects
            moved[arm_name] = [(arm.robot, i) for i, item in enumerate(items)
                               if joints & set(model.supports[item.parentJoint])]
        known = {frozenset([(a, i), (b, j)]) for a, i, b, j in self.collision_pairs}
        pairs = []
        names = list(self.arms)
        for index, first in enumerate(names):
            for second in names[index + 1:]:
                pairs += [(*x, *y) for x in moved[first] for y in moved[second] if frozenset([x, y]) not in known]
        return pairs

    def arm(self, name: str) -> Arm:
        if name not in self.arms:
            raise InvalidInputError(f"setup {self.name} has no arm {name!r}; arms: {', '.join(self.arms)}")
        return self.arms[name]

    def tcp_poses(self, arm_name: str, q_arms: np.ndarray) -> np.ndarray:
        """world_T_tcp (N, 4, 4) for arm configurations (N, n) (rad)."""
        pin = self._pin
        arm = self.arm(arm_name)
        instance = self.instances[arm.robot]
        q_arms = np.atleast_2d(np.asarray(q_arms, dtype=float))
        q = np.repeat(instance.reference[None], len(q_arms), axis=0)
        arm.set(q, q_arms)
        poses = np.empty((len(q_arms), 4, 4))
        for k, configuration in enumerate(q):
            pin.forwardKinematics(instance.model, instance.data, configuration)
            poses[k] = pin.updateFramePlacement(instance.model, instance.data, arm.tcp_frame_id).homogeneous
        return instance.world_T_base @ poses

    # -- self-collision pairs ----------------------------------------------------------
    def _link_of(self, instance: RobotInstance, geometry_index: int) -> str:
        return instance.model.frames[instance.collision_model.geometryObjects[geometry_index].parentFrame].name

    def _collision_pairs(self, rules: dict) -> list[tuple[str, int, str, int]]:
        """Pairs (robot, geometry index, robot, geometry index) to check for self-collision."""
        pairs = []
        if rules.get("srdf"):
            for name, instance in self.instances.items():
                pairs += [(name, p.first, name, p.second) for p in instance.collision_model.collisionPairs]
        for first_prefixes, second_prefixes in rules.get("between", []):
            for name, instance in self.instances.items():
                links = [self._link_of(instance, i) for i in range(len(instance.collision_model.geometryObjects))]
                first = [i for i, link in enumerate(links) if link.startswith(tuple(first_prefixes))]
                second = [i for i, link in enumerate(links) if link.startswith(tuple(second_prefixes))]
                pairs += [(name, a, name, b) for a in first for b in second if a != b]
        for first_robot, second_robot in rules.get("between_robots", []):
            count_a = len(self.instances[first_robot].collision_model.geometryObjects)
            count_b = len(self.instances[second_robot].collision_model.geometryObjects)
            pairs += [(first_robot, a, second_robot, b) for a in range(count_a) for b in range(count_b)]
        return pairs

    def describe(self) -> dict:
        """The `robots list` entry of this setup."""
        return {"name": self.name, "description": self.spec.get("description", ""), "world_frame": self.world_frame,
                "robots": [{"name": i.name, "model": i.model_name, "urdf": i.urdf, "srdf": i.srdf,
                            "world_T_base": i.world_T_base.tolist(),
                            "root_frame": i.model.frames[1].name if len(i.model.frames) > 1 else "universe"}
                           for i in self.instances.values()],
                "arms": {name: {"robot": arm.robot, "urdf": self.instances[arm.robot].urdf,
                                "root_frame": self.world_frame, "tcp_frame": arm.tcp_frame,
                                "joints": list(arm.joints), "hand": arm.hand}
                         for name, arm in self.arms.items()},
                "self_collision_pairs": len(self.collision_pairs)}


@lru_cache(maxsize=8)
def robot_setup(name: str) -> RobotSetup:
    """A bundled setup by name (cached)."""
    return RobotSetup(setup_spec(name))
