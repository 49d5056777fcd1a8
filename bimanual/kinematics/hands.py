"""Hands as models of their own, for grasp synthesis.

A hand spec (``robots/hands/*.json``) names the example-robot-data model the hand comes from,
its root frame (the hand frame of ``object_T_hand``), its joints (all other joints of the
model are locked), its fingers (links and closing joints), the actuation (which joints each
actuator drives and with which coupling ratio: the actuation matrix M of Sundaram et al. follows
from it for every grasp), torque limits with their source (per joint, or per motor: see
below), closing directions, the closure
rule (the characterisation paper Table 3), the approach axis and palm point, preshapes, the three fingers whose
contacts span the grasp polygon's plane and the abduction joints (Q_B2, Q_B3: the characterisation paper A.0.5),
and the hand's own Volume_max of Q_C2 (the characterisation paper A.0.8) with how it was found,
and, for a parallel gripper, its opening (the widest gap between its jaws, m) with its source:
the planners refuse an object whose narrowest antipodal width exceeds it before building anything.

Motors. An actuator may be one motor behind a rigid kinematic coupling (a URDF's mimic joints,
or the Hey5's underactuated fingers, whose virtual joints follow their motor at q_j = q_m / s_j):
``"motor_joint"`` names it (the URDF joint that stands for the motor) and ``"motor_limit"`` is
its torque limit (N m, or N for a prismatic motor). Its ``joints`` then map each driven joint to
dq_j / dq_m (signed), and by virtual work the motor torque that contact forces need is
tau_m = sum_j (dq_j / dq_m) tau_j: only the motor's limit bounds them (the coupling carries the
rest), so the joints it drives need no limit of their own.

Closure rules:
  stop_finger    a contact anywhere on a finger stops all of that finger's closing joints
  stop_proximal  a contact on a link stops that link's joint and the joints before it in its
                 finger; joints after it keep closing (the OpenRAVE closure of the characterisation paper)
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from bimanual.errors import InvalidInputError
from bimanual.grasp.metrics import VOLUME_MAX_HUMAN_HAND
from bimanual.resources import data_folder

CLOSURE_RULES = ("stop_finger", "stop_proximal")


@dataclass(frozen=True)
class Finger:
    name: str
    links: tuple[str, ...]
    closing_joints: tuple[str, ...]


@dataclass(frozen=True)
class HandSpec:
    """A hand description (see the module doc); angles in rad, lengths in m, torques in N m
    (forces in N for prismatic joints)."""

    name: str
    description: str
    robot: str
    root_frame: str
    joints: tuple[str, ...]
    palm_links: tuple[str, ...]
    fingers: tuple[Finger, ...]
    actuators: tuple[tuple[str, dict[str, float]], ...]
    closing_direction: dict[str, float]
    closure_rule: str
    torque_limits: dict[str, float]
    torque_source: str
    approach_axis: np.ndarray
    palm_point: np.ndarray
    preshapes: dict[str, dict[str, float]]
    reference_posture: str
    motors: dict[str, tuple[str, float]] = field(default_factory=dict)  # {actuator: (motor joint, limit)}
    polygon_fingers: tuple[str, ...] = ()
    abduction_joints: tuple[str, ...] = ()
    volume_max: float = VOLUME_MAX_HUMAN_HAND
    volume_max_source: str = "León et al., Appendix 2 (0.7673: five contacts, human hand)"
    limits_source: str = "maker"      # "maker" (a datasheet, see torque_source), "urdf" or "user"
    opening: float | None = None      # a parallel gripper's widest jaw gap, m (None: not stated)
    opening_source: str = ""
    data: dict = field(default_factory=dict, repr=False, compare=False)   # the JSON it was made from

    @classmethod
    def from_dict(cls, data: dict) -> "HandSpec":
        try:
            fingers = tuple(Finger(name, tuple(f["links"]), tuple(f["closing_joints"]))
                            for name, f in data["fingers"].items())
            spec = cls(
                name=data["name"], description=data.get("description", ""), robot=data["robot"],
                root_frame=data["root_frame"], joints=tuple(data["joints"]), palm_links=tuple(data["palm_links"]),
                fingers=fingers, actuators=tuple((a["name"], dict(a["joints"])) for a in data["actuators"]),
                closing_direction=dict(data["closing_direction"]), closure_rule=data["closure_rule"],
                torque_limits=dict(data["torque_limits"]), torque_source=data["torque_source"],
                motors={a["name"]: (str(a["motor_joint"]), float(a["motor_limit"]))
                        for a in data["actuators"] if "motor_limit" in a},
                approach_axis=np.asarray(data["approach_axis"], dtype=float),
                palm_point=np.asarray(data["palm_point"], dtype=float), preshapes=dict(data["preshapes"]),
                reference_posture=data.get("reference_posture", next(iter(data["preshapes"]))),
                polygon_fingers=tuple(data.get("polygon_fingers", list(data["fingers"])[:3])),
                abduction_joints=tuple(data.get("abduction_joints", ())),
                limits_source=str(data.get("limits_source", "maker")), data=dict(data),
                **({"volume_max": float(data["volume_max"]["value"]),
                    "volume_max_source": str(data["volume_max"]["source"])} if "volume_max" in data else {}),
                **({"opening": float(data["opening"]["value"]),
                    "opening_source": str(data["opening"]["source"])} if "opening" in data else {}),
            )
        except KeyError as missing:
            raise InvalidInputError(f"hand spec {data.get('name', '?')!r} lacks {missing}") from None
        except (TypeError, ValueError, AttributeError) as wrong:
            raise InvalidInputError(f"hand spec {data.get('name', '?')!r}: a field has the wrong type "
                                    f"({wrong})") from None
        spec.check()
        return spec

    def check(self) -> None:
        if self.closure_rule not in CLOSURE_RULES:
            raise InvalidInputError(f"hand {self.name}: closure_rule must be one of {', '.join(CLOSURE_RULES)}")
        known = set(self.joints)
        for finger in self.fingers:
            for joint in finger.closing_joints:
                if joint not in known or joint not in self.closing_direction:
                    raise InvalidInputError(f"hand {self.name}: closing joint {joint} needs a joint entry and a direction")
        for name, joints in self.actuators:
            if not set(joints) <= known:
                raise InvalidInputError(f"hand {self.name}: actuator {name} drives unknown joints")
        motored = {joint for name, joints in self.actuators if name in self.motors for joint in joints}
        if not (known - motored <= set(self.torque_limits) <= known) \
                or not all(v > 0 for v in self.torque_limits.values()) \
                or not all(limit > 0 for _, limit in self.motors.values()):
            raise InvalidInputError(f"hand {self.name}: give a torque limit > 0 for every joint no motor drives, "
                                    "and for every motor")
        if self.reference_posture not in self.preshapes:
            raise InvalidInputError(f"hand {self.name}: the reference posture must be a preshape")
        names = {finger.name for finger in self.fingers}
        if not set(self.polygon_fingers) <= names or len(self.polygon_fingers) != min(3, len(names)):
            raise InvalidInputError(f"hand {self.name}: polygon_fingers must name three of its fingers (or all, if fewer)")
        if not set(self.abduction_joints) <= known:
            raise InvalidInputError(f"hand {self.name}: abduction_joints must be joints of the hand")
        if self.limits_source not in ("maker", "urdf", "user"):
            raise InvalidInputError(f"hand {self.name}: limits_source must be maker, urdf or user")
        if not (np.isfinite(self.volume_max) and self.volume_max > 0):
            raise InvalidInputError(f"hand {self.name}: volume_max must be a number > 0")
        if self.opening is not None and not (np.isfinite(self.opening) and self.opening > 0):
            raise InvalidInputError(f"hand {self.name}: opening must be a number > 0 (m)")

    @property
    def polygon_order(self) -> list[int]:
        """Finger indices in grasp-polygon order: the plane fingers first, then the others."""
        names = [finger.name for finger in self.fingers]
        return [names.index(n) for n in self.polygon_fingers] + \
            [i for i, n in enumerate(names) if n not in self.polygon_fingers]

    @property
    def closing_joints(self) -> tuple[str, ...]:
        return tuple(joint for finger in self.fingers for joint in finger.closing_joints)

    def motor_coupling(self, actuator: int) -> tuple[dict[str, float], float] | None:
        """({joint: dq_j / dq_m}, motor limit) of a motor actuator, None for the others."""
        name, joints = self.actuators[actuator]
        return (joints, self.motors[name][1]) if name in self.motors else None

    def actuator_of_joint(self) -> dict[str, int]:
        """Index of the actuator that drives each joint (the first, if several)."""
        owner = {}
        for index, (_, joints) in enumerate(self.actuators):
            for joint in joints:
                owner.setdefault(joint, index)
        return owner


def hand_spec_names() -> list[str]:
    folder = data_folder("robots").joinpath("hands")
    return sorted(entry.name[:-5] for entry in folder.iterdir() if entry.name.endswith(".json"))


@lru_cache(maxsize=None)
def hand_spec(name: str) -> HandSpec:
    """The spec of a bundled hand or a hand file (see :func:`hand_data`)."""
    return HandSpec.from_dict(hand_data(name))


@dataclass
class LinkGeometry:
    """A collision body of the hand: its link, finger (or None for the palm), joint and shape."""

    name: str
    link: str
    finger: int | None
    joint_id: int
    joint_T_geometry: np.ndarray
    body: object
    box_half: np.ndarray | None = None   # half sides (m) when the body is a box
    cylinder: tuple[float, float] | None = None   # (radius, half length) m when it is a cylinder (axis z)
    bound_centre: np.ndarray | None = None   # (3,) a sphere holding the body, geometry frame, m
    bound_radius: float = np.inf
    mesh: object = None                  # the body's trimesh (geometry frame) when it is a mesh
    surface: object = None               # its surface as a trimesh (geometry frame), primitives tessellated


class HandModel:
    """A hand spec made real: the pinocchio model with every other joint locked, the hand's
    collision bodies for FCL, forward kinematics in the hand (root) frame and contact Jacobians."""

    def __init__(self, spec: HandSpec):
        import pinocchio as pin

        from bimanual.geometry.collision import Body, mesh_geometry, pinocchio_geometry_fcl, pinocchio_geometry_mesh
        from bimanual.kinematics.models import load_robot

        self.spec = spec
        robot = load_robot(spec.robot)
        full = robot.model
        for joint in spec.joints:
            if not full.existJointName(joint):
                raise InvalidInputError(f"hand {spec.name}: the model {spec.robot} has no joint {joint}")
        reference = robot.q0 if robot.q0 is not None else pin.neutral(full)
        locked = [full.getJointId(full.names[i]) for i in range(1, full.njoints) if full.names[i] not in spec.joints]
        if locked:
            self.model, (collision,) = pin.buildReducedModel(full, [robot.collision_model], locked, reference)
        else:
            self.model, collision = full, robot.collision_model
        self.data = self.model.createData()
        self.urdf = robot.urdf
        if not self.model.existFrame(spec.root_frame):
            raise InvalidInputError(f"hand {spec.name}: no frame {spec.root_frame} in {spec.robot}")
        self.root_frame_id = self.model.getFrameId(spec.root_frame)
        self.joint_ids = {name: self.model.getJointId(name) for name in spec.joints}
        self.q_index = {name: self.model.joints[j].idx_q for name, j in self.joint_ids.items()}
        self.v_index = {name: self.model.joints[j].idx_v for name, j in self.joint_ids.items()}
        self.lower = {name: float(self.model.lowerPositionLimit[i]) for name, i in self.q_index.items()}
        self.upper = {name: float(self.model.upperPositionLimit[i]) for name, i in self.q_index.items()}
        finger_of_link = {link: index for index, finger in enumerate(spec.fingers) for link in finger.links}
        hand_links = set(finger_of_link) | set(spec.palm_links)
        self.geometries: list[LinkGeometry] = []
        self._moved_by: dict[frozenset, list[int]] = {}
        for item in collision.geometryObjects:
            link = self.model.frames[item.parentFrame].name
            if link not in hand_links:
                continue
            kind = type(item.geometry).__name__
            surface = pinocchio_geometry_mesh(item.geometry, item.meshPath, np.asarray(item.meshScale))
            mesh = surface if kind.startswith("BVH") else None
            shape = mesh_geometry(mesh.vertices, mesh.faces) if mesh is not None \
                else pinocchio_geometry_fcl(item.geometry, item.meshPath, np.asarray(item.meshScale))
            half = np.asarray(item.geometry.halfSide, dtype=float) if kind == "Box" else None
            cylinder = (float(item.geometry.radius), float(item.geometry.halfLength)) if kind == "Cylinder" else None
            item.geometry.computeLocalAABB()
            self.geometries.append(LinkGeometry(item.name, link, finger_of_link.get(link), item.parentJoint,
                                                item.placement.homogeneous.copy(), Body(shape, name=item.name), half,
                                                cylinder, np.array(item.geometry.aabb_center, dtype=float),
                                                float(item.geometry.aabb_radius), mesh, surface))
        if not self.geometries:
            raise InvalidInputError(f"hand {spec.name}: no collision geometry on its links")
        self._pin = pin

    # -- configurations ----------------------------------------------------------------
    def configuration(self, joints: dict[str, float]) -> np.ndarray:
        """The model's q with the hand joints set from {name: value} (others at the reference)."""
        q = self._pin.neutral(self.model)
        for name, value in joints.items():
            if name not in self.q_index:
                raise InvalidInputError(f"hand {self.spec.name} has no joint {name}")
            q[self.q_index[name]] = value
        return q

    def preshape(self, name: str) -> dict[str, float]:
        """Joint values of a preshape: the named values, the rest at 0 clipped into the limits."""
        if name not in self.spec.preshapes:
            raise InvalidInputError(f"hand {self.spec.name} has no preshape {name!r}; known: "
                                    f"{', '.join(self.spec.preshapes)}")
        values = {joint: float(np.clip(0.0, self.lower[joint], self.upper[joint])) for joint in self.spec.joints}
        values.update(self.spec.preshapes[name])
        return values

    def joint_values(self, q: np.ndarray) -> dict[str, float]:
        return {name: float(q[index]) for name, index in self.q_index.items()}

    # -- kinematics --------------------------------------------------------------------
    def _world_T_root(self) -> np.ndarray:
        return self.data.oMf[self.root_frame_id].homogeneous

    def geometry_poses(self, q: np.ndarray, indices=None) -> np.ndarray:
        """hand_T_geometry (G, 4, 4) of the collision bodies at q (those of ``indices``, or
        all), in the root (hand) frame."""
        self._pin.forwardKinematics(self.model, self.data, q)
        self._pin.updateFramePlacement(self.model, self.data, self.root_frame_id)
        root_T_world = np.linalg.inv(self._world_T_root())
        chosen = self.geometries if indices is None else [self.geometries[i] for i in indices]
        return np.array([root_T_world @ self.data.oMi[g.joint_id].homogeneous @ g.joint_T_geometry
                         for g in chosen]).reshape(-1, 4, 4)              # (0, 4, 4) for no bodies

    def place(self, object_T_hand: np.ndarray, q: np.ndarray) -> None:
        """Move the collision bodies to the hand at object_T_hand with joints q (the poses,
        object_T_geometry, stay in ``placed_poses``)."""
        self.placed_poses = object_T_hand @ self.geometry_poses(q)
        for geometry, pose in zip(self.geometries, self.placed_poses):
            geometry.body.move(pose)

    def bodies_moved_by(self, joints) -> list[int]:
        """Indices of the collision bodies that any of the named joints moves (the joint of the
        body's link or one before it in the chain)."""
        key = frozenset(joints)
        if key not in self._moved_by:
            moving = {self.joint_ids[joint] for joint in key}
            self._moved_by[key] = [index for index, g in enumerate(self.geometries)
                                   if moving & set(self.model.supports[g.joint_id])]
        return self._moved_by[key]

    def surface_vertices(self, object_T_hand: np.ndarray, q: np.ndarray) -> np.ndarray:
        """The vertices (K, 3) of all the hand's collision surfaces at joints q, in the frame
        of object_T_hand (m): the hand as a point cloud whose hull is the hand's."""
        poses = object_T_hand @ self.geometry_poses(q)
        return np.vstack([g.surface.vertices @ pose[:3, :3].T + pose[:3, 3] for g, pose in zip(self.geometries, poses)])

    def point_jacobian(self, q: np.ndarray, joint_id: int, point_in_hand: np.ndarray) -> np.ndarray:
        """Translational Jacobian (3, nv) in the hand frame of a point moving with joint_id."""
        pin = self._pin
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacement(self.model, self.data, self.root_frame_id)
        jacobian = pin.getJointJacobian(self.model, self.data, joint_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        world_T_root = self._world_T_root()
        point_world = world_T_root[:3, :3] @ point_in_hand + world_T_root[:3, 3]
        lever = point_world - self.data.oMi[joint_id].translation
        linear = jacobian[:3] - np.cross(lever[:, None].T, jacobian[3:].T).T   # v_p = v_o + w x r
        return world_T_root[:3, :3].T @ linear

    def torque_limit_vector(self) -> np.ndarray:
        """Torque limits (nv,) in the model's velocity order (N m, or N for prismatic joints);
        infinite for a joint that only a motor's coupling bounds."""
        limits = np.full(self.model.nv, np.inf)
        for name, index in self.v_index.items():
            limits[index] = self.spec.torque_limits.get(name, np.inf)
        return limits

    def torque_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """The hand's torque constraints |r^T tau| <= limit (see bimanual.grasp.realizable): rows
        (m, nv), a unit vector per joint with a limit of its own, then each motor's coupling c;
        and their limits (m,), N m (N for a prismatic joint or motor)."""
        joint_limits = self.torque_limit_vector()
        bounded = np.flatnonzero(np.isfinite(joint_limits))
        rows = [np.eye(self.model.nv)[bounded]]
        limits = [joint_limits[bounded]]
        for actuator in range(len(self.spec.actuators)):
            motor = self.coupling_vector(actuator)
            if motor is not None:
                rows.append(motor[0][None])
                limits.append([motor[1]])
        return np.vstack(rows), np.concatenate(limits).astype(float)

    def coupling_vector(self, actuator: int) -> tuple[np.ndarray, float] | None:
        """(c (nv,), motor limit): dq / dq_m of a motor actuator in velocity order, or None."""
        coupling = self.spec.motor_coupling(actuator)
        if coupling is None:
            return None
        ratios, limit = coupling
        vector = np.zeros(self.model.nv)
        for joint, ratio in ratios.items():
            vector[self.v_index[joint]] = ratio
        return vector, limit


def hand_data(source: str) -> dict:
    """The spec (as JSON data) of a bundled hand by name, or of a user's hand file (the same
    format as ``robots/hands/*.json``; its limits count as the user's unless it says
    otherwise)."""
    if source in hand_spec_names():
        return json.loads(data_folder("robots").joinpath("hands", f"{source}.json").read_text())
    path = Path(source)
    if path.suffix.lower() != ".json" or not path.exists():
        raise InvalidInputError(f"unknown hand {source!r}: give one of {', '.join(hand_spec_names())}, "
                                "or a hand file (.json, the format of robots/hands/*.json)")
    from bimanual.files import read_json_file

    data = read_json_file(path, "hand")
    if not isinstance(data, dict):
        raise InvalidInputError(f"{path}: a hand file holds one JSON object")
    data.setdefault("limits_source", "user")
    HandSpec.from_dict(data)            # refuse a malformed file here, with its message
    return data


def with_limits(data: dict, limits: dict) -> dict:
    """The hand's spec data with the user's torque limits for the joints and motors it has
    ({joint or motor joint: N m, or N for a prismatic one}); the hand gets a name of its own
    (its grasps differ), and its limits count as the user's."""
    import hashlib

    motor_of = {a["motor_joint"]: index for index, a in enumerate(data["actuators"]) if "motor_limit" in a}
    mine = {joint: value for joint, value in limits.items() if joint in data["joints"] or joint in motor_of}
    if not mine:
        return data
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) and v > 0
               for v in mine.values()):
        raise InvalidInputError("hand limits must be finite numbers > 0 (N m, or N for prismatic joints)")
    actuators = [dict(a) for a in data["actuators"]]
    for joint, index in motor_of.items():
        if joint in mine:
            actuators[index]["motor_limit"] = float(mine[joint])
    joint_limits = {k: float(v) for k, v in mine.items() if k in data["joints"]}
    digest = hashlib.sha256(json.dumps(mine, sort_keys=True).encode()).hexdigest()[:8]
    return {**data, "name": f"{data['name']}+limits-{digest}", "actuators": actuators,
            "torque_limits": {**data["torque_limits"], **joint_limits},
            "limits_source": "user", "torque_source": f"user limits {json.dumps(mine, sort_keys=True)}; "
                                                      f"the rest: {data.get('torque_source', '')}"}


_MODELS: dict[str, HandModel] = {}


def hand_model_of(data: dict) -> HandModel:
    """The (cached) model of a hand spec given as JSON data."""
    key = json.dumps(data, sort_keys=True)
    if key not in _MODELS:
        _MODELS[key] = HandModel(HandSpec.from_dict(data))
    return _MODELS[key]


def hand_model(name: str) -> HandModel:
    """The (cached) model of a bundled hand, or of a hand file."""
    return hand_model_of(hand_data(name))
