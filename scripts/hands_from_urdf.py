#!/usr/bin/env python3
"""Write the hand files of the setups' own end effectors from their URDF kinematics.

PR2's parallel gripper and TALOS's gripper are one motor each whose other joints follow it
by the URDF's ``<mimic>`` tags (dq_j / dq_m = the multiplier); TIAGo++'s Hey5 hands have three
motors (thumb, index, middle-ring-little) whose virtual joints follow them by PAL's
underactuated-finger plugin in the same URDF (q_j = q_m / scale_factor). The coupling ratios,
joint limits and the motors' torque limits (the URDF ``effort`` of the motor joint: no maker
figure with a source is known, so ``"limits_source": "urdf"``) are read from the URDF; the
approach axis and palm point are measured on the model (the axis from the root towards the
open fingertips, or, for the Hey5, the way the fingers curl through PAL's grasping frame; the
palm point where a small sphere pushed into the open hand along it first touches; PR2's opening, the
upper limit of its gap joint). What the script cannot read is stated per hand below (which links form
which finger, the closure rule).

Usage: python scripts/hands_from_urdf.py [--write]   (prints the files; --write stores them in
robots/hands/, keeping the Volume_max that scripts/reproduce_volume_max.py --hand H --write
put there)
"""

from __future__ import annotations

import argparse
import json
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bimanual.kinematics.models import load_robot  # noqa: E402

FOLDER = Path(__file__).resolve().parents[1] / "robots" / "hands"
STOP_FINGER_TEXT = ("one motor drives the coupled joints; a finger that touches stops (all its joints), the "
                    "others keep closing (the arm is taken to comply along the closing direction), as the Panda "
                    "gripper")


def mimic_couplings(urdf: str, motor: str) -> dict[str, float]:
    """{joint: multiplier} of the joints that mimic ``motor`` (the motor itself: 1)."""
    couplings = {motor: 1.0}
    for joint in ElementTree.parse(urdf).getroot().iter("joint"):
        mimic = joint.find("mimic")
        if mimic is not None and mimic.get("joint") == motor:
            couplings[joint.get("name")] = float(mimic.get("multiplier", "1"))
    return couplings


def underactuated_couplings(urdf: str, motor: str) -> dict[str, float]:
    """{virtual joint: 1 / scale_factor} of PAL's underactuated-finger plugins driven by ``motor``."""
    couplings = {}
    for plugin in ElementTree.parse(urdf).getroot().iter("plugin"):
        actuated = plugin.find("actuatedJoint")
        if actuated is not None and actuated.text.strip() == motor:
            for virtual in plugin.findall("virtualJoint"):
                couplings[virtual.find("name").text.strip()] = 1.0 / float(virtual.find("scale_factor").text)
    return couplings


def urdf_efforts(urdf: str) -> dict[str, float]:
    efforts = {}
    for joint in ElementTree.parse(urdf).getroot().iter("joint"):
        limit = joint.find("limit")
        if limit is not None and limit.get("effort") is not None:
            efforts[joint.get("name")] = float(limit.get("effort"))
    return efforts


def urdf_upper_limit(urdf: str, joint: str) -> float:
    """The upper position limit of a URDF joint (m or rad)."""
    for element in ElementTree.parse(urdf).getroot().iter("joint"):
        if element.get("name") == joint:
            return float(element.find("limit").get("upper"))
    raise KeyError(joint)


def frame_positions(robot, root: str, frames: list[str], joints: dict[str, float]) -> np.ndarray:
    """Positions (k, 3) of ``frames`` in the ``root`` frame with ``joints`` set (others at q0)."""
    import pinocchio as pin

    model = robot.model
    q = robot.q0.copy() if robot.q0 is not None else pin.neutral(model)
    for name, value in joints.items():
        q[model.joints[model.getJointId(name)].idx_q] = value
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    root_T_world = data.oMf[model.getFrameId(root)].inverse()
    return np.array([(root_T_world * data.oMf[model.getFrameId(f)]).translation for f in frames])


def palm_point(data: dict, axis: np.ndarray, centre: np.ndarray, radius: float = 0.005) -> list[float]:
    """Where an object pushed into the open hand along ``axis`` (through ``centre``, root
    frame, m) first touches it: a sphere of ``radius`` swept from 0.25 m out, 1 mm at a time,
    against the hand's collision bodies at its open preshape; the point is the sphere's front."""
    from bimanual.geometry.collision import Body, collide
    from bimanual.kinematics.hands import HandModel, HandSpec

    import fcl

    hand = HandModel(HandSpec.from_dict(data))
    hand.place(np.eye(4), hand.configuration(hand.preshape("open")))
    probe = Body(fcl.Sphere(radius))
    for out in np.arange(0.25, -0.1, -0.001):
        pose = np.eye(4)
        pose[:3, 3] = centre + out * axis
        probe.move(pose)
        if any(collide(probe, g.body) for g in hand.geometries):
            return [round(float(v), 4) for v in centre + (out - radius) * axis]
    raise SystemExit(f"{data['name']}: the probe along {axis} never touches the hand")


def unit(vector) -> list[float]:
    vector = np.asarray(vector, dtype=float)
    vector = vector / np.linalg.norm(vector)
    return [round(float(v), 4) for v in np.where(np.abs(vector) < 1e-3, 0.0, vector)]


def hand_file(name, description, robot_name, root, fingers, palm_links, actuators, closing_sign, closure_text,
              preshape, polygon, abduction=(), axis_from=None, centre_frame=None) -> dict:
    """One hand's file. ``actuators``: [(name, motor joint, {joint: dq_j / dq_m})]."""
    robot = load_robot(robot_name)
    efforts = urdf_efforts(robot.urdf)
    model = robot.model
    joints = [j for _, _, coupling in actuators for j in coupling]
    limits = {j: (float(model.lowerPositionLimit[model.joints[model.getJointId(j)].idx_q]),
                  float(model.upperPositionLimit[model.joints[model.getJointId(j)].idx_q])) for j in joints}
    open_joints = dict(preshape)
    closed = {j: limits[j][1] if closing_sign * r > 0 else limits[j][0]
              for _, _, coupling in actuators for j, r in coupling.items()}
    tips = [link for f in fingers.values() for link in f["links"] if "tip" in link] \
        or [f["links"][-1] for f in fingers.values()]
    if axis_from == "curl":            # the way the fingertips move as the hand closes
        tip_open = frame_positions(robot, root, tips, open_joints).mean(axis=0)
        tip_closed = frame_positions(robot, root, tips, closed).mean(axis=0)
        finger_axis = tip_open - frame_positions(robot, root, [f["links"][0] for f in fingers.values()],
                                                 open_joints).mean(axis=0)
        finger_axis /= np.linalg.norm(finger_axis)
        motion = tip_closed - tip_open
        axis = np.asarray(unit(motion - (motion @ finger_axis) * finger_axis))
    else:                              # from the root towards the open fingertips
        axis = np.asarray(unit(frame_positions(robot, root, tips, open_joints).mean(axis=0)))
    centre = np.zeros(3) if centre_frame is None else frame_positions(robot, root, [centre_frame], open_joints)[0]
    motors = {motor for _, motor, _ in actuators}
    data = {
        "name": name, "description": description, "robot": robot_name, "root_frame": root,
        "joints": joints, "palm_links": palm_links, "fingers": fingers, "polygon_fingers": polygon,
        **({"abduction_joints": list(abduction)} if abduction else {}),
        "actuators": [{"name": a, "motor_joint": motor, "motor_limit": efforts[motor],
                       "joints": {j: round(r, 6) for j, r in coupling.items()}} for a, motor, coupling in actuators],
        "closing_direction": {j: closing_sign for j in joints},
        "closure_rule": "stop_finger", "closure_rule_text": closure_text,
        "torque_limits": {},
        "torque_source": "urdf: the motors' limits are the URDF effort of "
                         + ", ".join(f"{m} ({efforts[m]:g})" for m in sorted(motors))
                         + f" in example-robot-data's {Path(robot.urdf).name}; no maker figure with a source is known "
                           "(override with --hand-limits {motor joint: N m}); the coupled joints are bounded by "
                           "their motor alone",
        "limits_source": "urdf",
        "approach_axis": [float(v) for v in axis],
        "palm_point": [0.0, 0.0, 0.0],
        "preshapes": {"open": {j: round(v, 6) for j, v in preshape.items()}},
        "reference_posture": "open",
    }
    data["palm_point"] = palm_point(data, axis, centre)
    return data


def pr2_gripper(side: str) -> dict:
    p = side[0]
    robot = load_robot("pr2")
    coupling = mimic_couplings(robot.urdf, f"{p}_gripper_l_finger_joint")
    coupling = {j: r for j, r in coupling.items() if "parallel" not in j}    # the parallel links carry no geometry
    fingers = {f"{k}_finger": {"links": [f"{p}_gripper_{k}_finger_link", f"{p}_gripper_{k}_finger_tip_link"],
                               "closing_joints": [f"{p}_gripper_{k}_finger_joint", f"{p}_gripper_{k}_finger_tip_joint"]}
               for k in ("l", "r")}
    data = hand_file(f"pr2_gripper_{side}", f"Willow Garage PR2 parallel gripper ({side} arm): one motor, the finger "
                     "and tip joints coupled by the URDF's mimic joints so the pads stay parallel", "pr2",
                     f"{p}_gripper_palm_link", fingers, [f"{p}_gripper_palm_link"],
                     [("grip", f"{p}_gripper_l_finger_joint", coupling)], -1.0, STOP_FINGER_TEXT,
                     {j: 0.548 for j in coupling}, ["l_finger", "r_finger"])
    gap = urdf_upper_limit(robot.urdf, f"{p}_gripper_joint")      # the URDF's gap joint: the jaws' distance
    data["opening"] = {"value": gap, "source": f"urdf: the upper limit of the gap joint {p}_gripper_joint "
                                               f"({gap:g} m) in example-robot-data's pr2.urdf"}
    return data


def talos_gripper(side: str) -> dict:
    robot = load_robot("talos_full")
    motor = f"gripper_{side}_joint"
    coupling = mimic_couplings(robot.urdf, motor)
    g = f"gripper_{side}"
    fingers = {"double": {"links": [f"{g}_motor_double_link", f"{g}_inner_double_link", f"{g}_fingertip_1_link",
                                    f"{g}_fingertip_2_link"],
                          "closing_joints": [motor, f"{g}_inner_double_joint", f"{g}_fingertip_1_joint",
                                             f"{g}_fingertip_2_joint"]},
               "single": {"links": [f"{g}_motor_single_link", f"{g}_inner_single_link", f"{g}_fingertip_3_link"],
                          "closing_joints": [f"{g}_motor_single_joint", f"{g}_inner_single_joint",
                                             f"{g}_fingertip_3_joint"]}}
    return hand_file(f"talos_gripper_{side}", f"PAL Robotics TALOS gripper ({side} arm): one motor drives a "
                     "two-tip and a one-tip finger through four-bar linkages (the URDF's mimic joints)", "talos_full",
                     f"{g}_base_link", fingers, [f"{g}_base_link"], [("grip", motor, coupling)], -1.0,
                     STOP_FINGER_TEXT, {j: 0.0 for j in coupling}, ["double", "single"])


def hey5(side: str) -> dict:
    robot = load_robot("tiago_dual")
    h = f"hand_{side}"
    actuators = [(a, f"{h}_{a}_joint", underactuated_couplings(robot.urdf, f"{h}_{a}_joint"))
                 for a in ("thumb", "index", "mrl")]

    def finger(name, actuated):
        chain = ["abd", "virtual_1", "flex_1", "virtual_2", "flex_2", "virtual_3", "flex_3"]
        links = [f"{h}_{name}_{k}_link" for k in chain if robot.model.existFrame(f"{h}_{name}_{k}_link")]
        joints = [f"{h}_{name}_{k}_joint" for k in chain if f"{h}_{name}_{k}_joint" in actuated]
        return {"links": links, "closing_joints": joints}

    coupled = {j for _, _, c in actuators for j in c}
    fingers = {name: finger(name, coupled) for name in ("thumb", "index", "middle", "ring", "little")}
    return hand_file(f"hey5_{side}", f"PAL Robotics Hey5 hand of TIAGo++ ({side} arm): underactuated, three "
                     "motors (thumb, index, middle-ring-little) drive 27 coupled joints (PAL's underactuated-finger "
                     "plugin in the URDF: q_j = q_motor / scale_factor)", "tiago_dual", f"{h}_palm_link", fingers,
                     [f"{h}_palm_link"], actuators, 1.0,
                     "each motor closes its fingers with the URDF's coupling; a finger that touches stops (the "
                     "middle, ring and little fingers stop one by one: their shared tendon is taken to comply); "
                     "the URDF's coupling is rigid, so a stopped finger does not wrap further",
                     {j: 0.0 for j in coupled}, ["thumb", "index", "middle"],
                     abduction=[f"{h}_thumb_abd_joint", f"{h}_index_abd_joint"], axis_from="curl",
                     centre_frame=f"{h}_grasping_frame")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write", action="store_true", help="store the files in robots/hands/")
    args = parser.parse_args()
    for side in ("left", "right"):
        for data in (pr2_gripper(side), talos_gripper(side), hey5(side)):
            text = json.dumps(data, indent=2) + "\n"
            path = FOLDER / f"{data['name']}.json"
            if path.exists() and "volume_max" in json.loads(path.read_text()):    # scripts/reproduce_volume_max.py's
                data["volume_max"] = json.loads(path.read_text())["volume_max"]
                text = json.dumps(data, indent=2) + "\n"
            if args.write:
                path.write_text(text)
                print(f"wrote {FOLDER / (data['name'] + '.json')}: axis {data['approach_axis']}, "
                      f"palm point {data['palm_point']}")
            else:
                print(text)


if __name__ == "__main__":
    main()
