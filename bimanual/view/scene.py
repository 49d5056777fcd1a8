"""What the viewer shows, as plain meshes and points in the world frame (metres): the robot
at a plan's joints (its URDF's visual meshes placed by pinocchio's forward kinematics), the
table, the object, the hands at their grasp joints, the contacts' friction cones scaled by
their realizable force and the task wrench's force as an arrow. Nothing here needs viser.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from bimanual.errors import InvalidInputError
from bimanual.spatial import rotation_between

CONE_METRES_PER_NEWTON = 0.002      # a friction cone's height per newton of realizable force
CONE_HEIGHT_RANGE = (0.02, 0.06)    # m: the cones stay visible and do not hide the object
ARROW_METRES_PER_NEWTON = 0.02      # the task force's arrow
Z_AXIS = np.array([0.0, 0.0, 1.0])  # cones and arrows are built along z, then turned


@dataclass
class Part:
    """One node: a mesh (vertices (V, 3), faces (F, 3)) in the world frame and its colour
    (r, g, b in 0..255) and opacity."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    colour: tuple[int, int, int]
    opacity: float = 1.0


def placed(mesh, world_T_mesh: np.ndarray, name: str, colour, opacity: float = 1.0) -> Part:
    """A trimesh mesh moved to world_T_mesh as a Part."""
    vertices = np.asarray(mesh.vertices, dtype=float) @ world_T_mesh[:3, :3].T + world_T_mesh[:3, 3]
    return Part(name, vertices, np.asarray(mesh.faces, dtype=np.int64), colour, opacity)


@lru_cache(maxsize=256)
def _mesh_file(path: str, scale: tuple[float, float, float]):
    import trimesh

    mesh = trimesh.load(path, force="mesh")
    mesh.apply_scale(np.asarray(scale))
    return mesh


def _visual_mesh(geometry):
    """A trimesh of a pinocchio GeometryObject: its mesh file, else its primitive shape (box,
    cylinder, sphere), else None."""
    import trimesh

    path = getattr(geometry, "meshPath", "") or ""
    if path and not path.startswith(("BOX", "CYLINDER", "SPHERE", "CAPSULE")):
        try:
            return _mesh_file(path, tuple(float(v) for v in geometry.meshScale))
        except (ValueError, OSError):
            return None
    shape = geometry.geometry
    kind = type(shape).__name__
    if kind == "Box":
        return trimesh.creation.box(2 * np.asarray(shape.halfSide))
    if kind == "Cylinder":
        return trimesh.creation.cylinder(shape.radius, 2 * shape.halfLength)
    if kind == "Sphere":
        return trimesh.creation.icosphere(2, shape.radius)
    if kind == "Capsule":
        return trimesh.creation.capsule(2 * shape.halfLength, shape.radius)
    return None


def robot_parts(setup, arm_joints: dict[str, dict[str, float]]) -> list[Part]:
    """The robot(s) of a setup (RobotSetup) with each arm at its joints {arm: {joint: rad}}
    and the rest at the reference posture: one part per visual geometry, named
    ``robot/<instance>/<geometry>``."""
    import pinocchio as pin

    from bimanual.kinematics.models import load_robot

    q_arms = {}
    for arm_name, joints in arm_joints.items():
        arm = setup.arm(arm_name)
        unknown = sorted(set(joints) - set(arm.joints))
        if unknown:
            raise InvalidInputError(f"setup {setup.name}, arm {arm_name} has no joints {unknown}: the plan is of another setup")
        q_arms[arm_name] = np.array([joints.get(name, 0.0) for name in arm.joints])
    configurations = setup.robot_configurations(q_arms)
    parts = []
    for name, instance in setup.instances.items():
        visual = load_robot(instance.model_name, visual=True).visual_model
        data, visual_data = instance.model.createData(), visual.createData()
        pin.forwardKinematics(instance.model, data, configurations[name])
        pin.updateGeometryPlacements(instance.model, data, visual, visual_data)
        for geometry, placement in zip(visual.geometryObjects, visual_data.oMg):
            mesh = _visual_mesh(geometry)
            if mesh is not None:
                parts.append(placed(mesh, instance.world_T_base @ placement.homogeneous,
                                     f"robot/{name}/{geometry.name}", (200, 200, 210)))
    return parts


def hand_parts(hand, world_T_hand: np.ndarray, joints: dict[str, float], name: str, colour) -> list[Part]:
    """A HandModel's collision surfaces at its joints {name: rad or m}, the hand at world_T_hand."""
    poses = np.asarray(world_T_hand, dtype=float) @ hand.geometry_poses(hand.configuration(joints))
    return [placed(g.surface, pose, f"{name}/{k}", colour) for k, (g, pose) in enumerate(zip(hand.geometries, poses))]


@lru_cache(maxsize=1)
def _human_hand():
    from bimanual.human.muscles import MusculoskeletalHand

    return MusculoskeletalHand()


def human_hand_parts(world_T_hand: np.ndarray, joints: dict[str, float], name: str, colour) -> list[Part]:
    """MyoSuite's MyoHand (a stored ``myohand`` grasp) at its joints: its bone meshes from the
    carpals on, the hand model's world at world_T_hand."""
    import mujoco

    hand = _human_hand()
    model, data = hand.model, hand.data
    hand.set_posture(hand.posture(joints))
    shown = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in hand.bodies_below({"lunate_r"})}
    parts = []
    for geom in range(model.ngeom):
        if int(model.geom_bodyid[geom]) not in shown or model.geom_type[geom] != mujoco.mjtGeom.mjGEOM_MESH:
            continue
        mesh = int(model.geom_dataid[geom])
        start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        faces = model.mesh_face[model.mesh_faceadr[mesh]:model.mesh_faceadr[mesh] + model.mesh_facenum[mesh]]
        world_T_geom = np.eye(4)
        world_T_geom[:3, :3] = np.asarray(data.geom_xmat[geom]).reshape(3, 3)
        world_T_geom[:3, 3] = data.geom_xpos[geom]
        pose = np.asarray(world_T_hand, dtype=float) @ world_T_geom
        vertices = np.asarray(model.mesh_vert[start:start + count], dtype=float) @ pose[:3, :3].T + pose[:3, 3]
        parts.append(Part(f"{name}/{len(parts)}", vertices, np.asarray(faces, dtype=np.int64), colour))
    return parts


def cone_parts(contacts: list[dict], world_T_object: np.ndarray, friction: float, name: str, colour) -> list[Part]:
    """One friction cone per contact ({position, normal (inward), force_limit N}, object
    frame): apex at the contact, opening outwards (half-angle atan(mu)), its height
    CONE_METRES_PER_NEWTON per newton of realizable force (clipped to CONE_HEIGHT_RANGE)."""
    import trimesh

    parts = []
    for k, contact in enumerate(contacts):
        force = contact.get("force_limit")
        height = float(np.clip(CONE_METRES_PER_NEWTON * (force if force is not None else 10.0), *CONE_HEIGHT_RANGE))
        cone = trimesh.creation.cone(height * max(friction, 0.05), height, sections=16)
        cone.apply_translation((0, 0, -height))                 # apex at the origin, base along -z
        outward = -np.asarray(contact["normal"], dtype=float)
        pose = np.eye(4)
        pose[:3, :3] = rotation_between(Z_AXIS, -outward)           # base towards the outside
        pose[:3, 3] = contact["position"]
        parts.append(placed(cone, np.asarray(world_T_object) @ pose, f"{name}/{k}", colour, 0.6))
    return parts


def arrow_part(start: np.ndarray, force: np.ndarray, name: str, colour=(220, 40, 40)) -> Part | None:
    """An arrow for a force (N) at a point (world frame): ARROW_METRES_PER_NEWTON per newton."""
    import trimesh

    magnitude = float(np.linalg.norm(force))
    if magnitude == 0.0:
        return None
    length = ARROW_METRES_PER_NEWTON * magnitude
    shaft = trimesh.creation.cylinder(0.004, 0.8 * length)
    shaft.apply_translation((0, 0, 0.4 * length))
    head = trimesh.creation.cone(0.012, 0.2 * length)
    head.apply_translation((0, 0, 0.8 * length))
    pose = np.eye(4)
    pose[:3, :3] = rotation_between(Z_AXIS, force)
    pose[:3, 3] = start
    return placed(trimesh.util.concatenate([shaft, head]), pose, name, colour)


def table_part(table) -> Part:
    import trimesh

    box = trimesh.creation.box(table.size)
    pose = np.eye(4)
    pose[:3, 3] = (*table.center, table.height - table.size[2] / 2)
    return placed(box, pose, "table", (150, 110, 70))


def plan_parts(document: dict) -> list[Part]:
    """Everything of a plan document (``bimanual plan`` or ``bimanual transfer plan``): robot,
    table, object, both hands, their contacts' cones and the task force. A document of an
    unknown setup, object or hand is an InvalidInputError."""
    from bimanual.geometry.objects import resolve_object
    from bimanual.kinematics.hands import hand_model
    from bimanual.kinematics.robots import robot_setup
    from bimanual.planning.scene import Table

    for key in ("setup", "object"):
        if key not in document:
            raise InvalidInputError(f"not a plan document: no {key!r} (give the output of bimanual plan or transfer plan)")
    setup = robot_setup(document["setup"])
    target = resolve_object(document.get("object_spec", document["object"]))
    roles = _roles(document)
    world_T_object = np.asarray(document.get("world_T_object_handover") or document["world_T_object"], dtype=float)
    parts = robot_parts(setup, {entry["arm"]: entry["arm_joints"] for entry in roles.values()})
    parts.append(table_part(Table.of(setup)))
    parts.append(placed(target.mesh, world_T_object, "object", (90, 140, 220)))
    for (role, entry), colour in zip(roles.items(), ((60, 180, 75), (245, 130, 48))):
        hand = hand_model(entry["hand"])
        parts += hand_parts(hand, world_T_object @ np.asarray(entry["object_T_hand"]), entry["hand_joints"],
                            f"hands/{role}", colour)
        parts += cone_parts(entry.get("contacts") or [], world_T_object, target.friction, f"contacts/{role}", colour)
    wrench = document.get("task_wrench")
    if wrench is not None:
        centre = world_T_object[:3, :3] @ target.center_of_mass + world_T_object[:3, 3]
        arrow = arrow_part(centre, world_T_object[:3, :3] @ np.asarray(wrench[:3], dtype=float), "task_wrench")
        if arrow is not None:
            parts.append(arrow)
    return parts


def _roles(document: dict) -> dict[str, dict]:
    """{role: {arm, hand, object_T_hand, hand_joints, arm_joints, contacts}} of a planner's
    document (roles left/right) or a transfer plan's (giver/receiver)."""
    if document.get("plan"):
        return {arm: {**document["plan"][arm], "arm": arm} for arm in ("left", "right")}
    if document.get("giver") and document.get("receiver"):
        return {role: document[role] for role in ("giver", "receiver")}
    raise InvalidInputError("the plan document holds no plan (its planner found none: exit 3)")
