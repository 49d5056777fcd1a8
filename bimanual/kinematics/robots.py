"""Dual-arm setups (``robots/setups/*.json``): one or more example-robot-data models placed in a
world frame, two named arms (joint chain and TCP frame), their hands and self-collision pairs.
A user's setup file has the same format; its robots may give ``"urdf"`` (a path), optionally
``"srdf"`` and ``"package_dirs"`` (folders of ``package://`` meshes), instead of ``"model"``
(relative paths are from the file's folder; see docs/own-robot.md).

All joints not in an arm stay at the model's reference posture (the SRDF's, else neutral).
Forward kinematics returns world_T_tcp, 4x4, metres.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path

import numpy as np

from bimanual.errors import InvalidInputError
from bimanual.resources import data_folder
from bimanual.spatial import rigid_pose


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

    def __init__(self, spec: dict, source: str | None = None):
        """``spec``: the setup's file, read; ``source``: how it is found again (a bundled
        setup's name, default spec["name"], or a setup file's absolute path)."""
        import pinocchio as pin

        self._pin = pin
        self.spec = spec
        self.name = spec["name"]
        self.source = source or self.name
        self.world_frame = spec["world_frame"]
        self.instances: dict[str, RobotInstance] = {}
        for entry in spec["robots"]:
            robot = _robot_of(entry)
            model = robot.model
            reference = robot.q0 if robot.q0 is not None else pin.neutral(model)
            collision = _without_links(robot.collision_model.copy(), model, entry.get("not_bodies", []),
                                       f"setup {self.name}, robot {entry['name']}")
            self.instances[entry["name"]] = RobotInstance(
                entry["name"], entry.get("model") or Path(entry["urdf"]).stem, model, model.createData(), collision,
                np.asarray(entry["world_T_base"], dtype=float), np.array(reference), robot.urdf, robot.srdf)
        self.arms: dict[str, Arm] = {}
        for arm_name, entry in spec["arms"].items():
            instance = self.instances[entry["robot"]]
            model = instance.model
            missing = [j for j in entry["joints"] if not model.existJointName(j)]
            if missing:
                raise InvalidInputError(f"setup {self.name}, arm {arm_name}: the robot {entry['robot']} has no joint "
                                        f"{', '.join(missing)}")
            if not model.existFrame(entry["tcp_frame"]):
                raise InvalidInputError(f"setup {self.name}, arm {arm_name}: the robot {entry['robot']} has no frame "
                                        f"{entry['tcp_frame']!r} (the TCP frame)")
            ids = [model.getJointId(j) for j in entry["joints"]]
            _check_chain(model, ids, model.getFrameId(entry["tcp_frame"]), f"setup {self.name}, arm {arm_name}")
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

    def map_collision_pairs(self, arm_name: str) -> list[tuple[str, int, str, int]]:
        """The setup's self-collision pairs that an arm's reachability map filters: those
        within the arm's own robot. Another robot of the setup moves (it holds the object too),
        so its bodies at their reference posture are no obstacle to the map; arm against arm
        is checked by the planners' IK step."""
        robot = self.arm(arm_name).robot
        return [pair for pair in self.collision_pairs if pair[0] == pair[2] == robot]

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
                "self_collision_pairs": len(self.collision_pairs),
                "example": self.spec.get("example")}


    @cached_property
    def cache_key(self) -> str:
        """The name its default maps are cached under: a bundled setup's name; for a setup file
        its name and a hash of what its maps depend on (the URDFs' content, the base
        placements, the arms), so that a changed file gets maps of its own."""
        if self.source == self.name:
            return self.name
        from bimanual.kinematics.models import file_sha256

        digest = hashlib.sha256()
        for instance in self.instances.values():
            digest.update(file_sha256(instance.urdf).encode())
            digest.update(np.ascontiguousarray(instance.world_T_base).tobytes())
            digest.update(np.ascontiguousarray(instance.reference).tobytes())
        digest.update(json.dumps(self.spec["arms"], sort_keys=True).encode())
        return f"{self.name}-{digest.hexdigest()[:12]}"


def _without_links(collision, model, links: list[str], where: str):
    """The collision model without the geometry of ``links``: links a URDF gives collision
    geometry that is no body (TIAGo's "safety boxes", a planner's padding around each hand
    that a held object is always inside)."""
    if not isinstance(links, list) or not all(isinstance(link, str) for link in links):
        raise InvalidInputError(f'{where}: "not_bodies" must be a list of link names')
    for link in links:
        if not model.existFrame(link):
            raise InvalidInputError(f'{where}: "not_bodies" names {link!r}, a link the model does not have')
        for name in [g.name for g in collision.geometryObjects if model.frames[g.parentFrame].name == link]:
            collision.removeGeometryObject(name)
    return collision


def _robot_of(entry: dict):
    """The pinocchio robot of a setup's robot entry: an example-robot-data model or a URDF."""
    from bimanual.kinematics.models import file_sha256, load_robot, load_urdf_robot

    if "model" in entry:
        return load_robot(entry["model"])
    stamp = "".join(file_sha256(path) for path in (entry["urdf"], entry.get("srdf")) if path and Path(path).is_file())
    return load_urdf_robot(entry["urdf"], entry.get("srdf"), tuple(entry.get("package_dirs", ())), stamp)


def _check_chain(model, joint_ids: list[int], tcp_frame_id: int, where: str) -> None:
    """Refuse arm joints that are not one chain from the first to the TCP frame (each joint
    moves the next, the last moves the TCP)."""
    names = [model.names[i] for i in joint_ids]
    for k in range(1, len(joint_ids)):
        if joint_ids[k - 1] not in model.supports[joint_ids[k]]:
            raise InvalidInputError(f"{where}: the joints are not one chain ({names[k - 1]} does not move {names[k]}); "
                                    "list them from the base to the TCP")
    if joint_ids and joint_ids[-1] not in model.supports[model.frames[tcp_frame_id].parentJoint]:
        raise InvalidInputError(f"{where}: the last joint {names[-1]} does not move the TCP frame "
                                f"{model.frames[tcp_frame_id].name}")


def robot_setup(source: str) -> RobotSetup:
    """A setup: a bundled one by name (see ``bimanual robots list``), or the user's setup file
    (F.json) by path; loaded once per process (a file again when its content changed)."""
    if source.endswith(".json") or "/" in source:
        from bimanual.kinematics.models import file_sha256

        path = Path(source)
        if not path.is_file():
            raise InvalidInputError(f"{source}: no such setup file")
        return _file_setup(str(path.resolve()), file_sha256(str(path)))
    return _bundled_setup(source)


@lru_cache(maxsize=8)
def _bundled_setup(name: str) -> RobotSetup:
    return RobotSetup(setup_spec(name))


@lru_cache(maxsize=8)
def _file_setup(path: str, digest: str) -> RobotSetup:
    from bimanual.files import read_json_file

    return RobotSetup(setup_file_spec(read_json_file(Path(path)), Path(path)), path)


def setup_file_spec(spec, path: Path) -> dict:
    """A user's setup file checked, with its paths made absolute (from the file's folder):
    what is missing or malformed is one InvalidInputError naming it."""
    def fail(what: str):
        raise InvalidInputError(f"{path}: {what}")

    def absolute(value, what: str) -> str:
        if not isinstance(value, str) or not value:
            fail(f"{what} must be a path")
        return str((path.parent / value).resolve())

    if not isinstance(spec, dict) or not isinstance(spec.get("name"), str) or not spec["name"]:
        fail('give the setup a "name"')
    robots = spec.get("robots")
    if not isinstance(robots, list) or not robots or not all(isinstance(r, dict) for r in robots):
        fail('"robots" must be a list of robots ({"name", "urdf" or "model", "world_T_base"})')
    checked = []
    for entry in robots:
        if not isinstance(entry.get("name"), str):
            fail('each robot needs a "name"')
        robot = dict(entry)
        if ("urdf" in entry) == ("model" in entry):
            fail(f"robot {entry['name']}: give either \"urdf\" (a path) or \"model\" (an example-robot-data name)")
        if "urdf" in entry:
            robot["urdf"] = absolute(entry["urdf"], f"robot {entry['name']}: \"urdf\"")
            if not Path(robot["urdf"]).is_file():
                fail(f"robot {entry['name']}: no such URDF file {robot['urdf']}")
            if "srdf" in entry:
                robot["srdf"] = absolute(entry["srdf"], f"robot {entry['name']}: \"srdf\"")
            dirs = entry.get("package_dirs", [])
            if not isinstance(dirs, list):
                fail(f"robot {entry['name']}: \"package_dirs\" must be a list of folders")
            robot["package_dirs"] = [absolute(d, f"robot {entry['name']}: a package dir") for d in dirs]
        robot["world_T_base"] = rigid_pose(entry.get("world_T_base", np.eye(4)),
                                           f"{path}: robot {entry['name']}: world_T_base").tolist()
        checked.append(robot)
    names = {r["name"] for r in checked}
    arms = spec.get("arms")
    if not isinstance(arms, dict) or not arms:
        fail('"arms" must map arm names to {"robot", "joints", "tcp_frame", "hand"}')
    resolved_arms = {}
    for arm_name, arm in arms.items():
        if not isinstance(arm, dict) or arm.get("robot") not in names:
            fail(f"arm {arm_name}: \"robot\" must name one of the robots ({', '.join(sorted(names))})")
        joints = arm.get("joints")
        if not isinstance(joints, list) or not joints or not all(isinstance(j, str) for j in joints):
            fail(f"arm {arm_name}: \"joints\" must be a list of joint names")
        if not isinstance(arm.get("tcp_frame"), str):
            fail(f"arm {arm_name}: \"tcp_frame\" must be a frame name")
        hand = arm.get("hand")
        if hand is not None and not isinstance(hand, str):
            fail(f"arm {arm_name}: \"hand\" must be a bundled hand's name or a hand file")
        if isinstance(hand, str) and hand.endswith(".json"):
            hand = absolute(hand, f"arm {arm_name}: \"hand\"")
        resolved_arms[arm_name] = {**arm, "hand": hand}
    example = spec.get("example")
    if example is not None and not (isinstance(example, dict) and isinstance(example.get("object"), str)
                                    and isinstance(example.get("object_pose", ""), str)):
        fail('"example" must be {"object": a name or mesh, "object_pose": "x,y,z,roll,pitch,yaw"} (the pose optional)')
    return {**spec, "world_frame": spec.get("world_frame", "world"), "robots": checked, "arms": resolved_arms}
