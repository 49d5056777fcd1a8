"""The setups' own end effectors as hand models from their URDFs: PR2's and TALOS's grippers
(mimic joints) and TIAGo++'s underactuated Hey5 (three motors, coupled virtual joints)."""

import json
import subprocess
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import fcl
import numpy as np
import pytest

from bimanual.geometry.collision import Body, distance
from bimanual.geometry.objects import resolve_object
from bimanual.kinematics.hands import hand_model, hand_spec
from bimanual.kinematics.robots import robot_setup
from bimanual.planning.hands import arm_hand
from bimanual.synthesis.approach import ApproachParameters, HypothesisSet
from bimanual.synthesis.closure import MESH_PATCH_TOLERANCE, close_hand
from bimanual.synthesis.grasps import evaluate_grasp

ROOT = Path(__file__).resolve().parents[1]
URDF_HANDS = ["pr2_gripper_left", "talos_gripper_left", "hey5_left", "hey5_right"]


def first_force_closure_grasp(name, object_name="cylinder_193g", tries=400):
    """The first force-closure grasp of the enumeration (seed 0) whose contacts load a motor."""
    hand = hand_model(name)
    target = resolve_object(object_name)
    body = target.collision_body()
    hypotheses = HypothesisSet(target.mesh, hand.spec, ApproachParameters(), seed=0)
    for index in range(tries):
        hypothesis = hypotheses[index]
        closure = close_hand(hand, target, body, hypothesis.object_T_hand, hand.preshape(hypothesis.preshape))
        grasp = evaluate_grasp(hand, target, hypothesis, closure)
        if grasp is not None and grasp.force_closure and (grasp.force_limits > 0).any():
            return hand, target, grasp
    raise AssertionError(f"{name}: no force-closure grasp in {tries} hypotheses")


def test_the_couplings_are_the_urdfs():
    """Each driven joint follows its motor as the URDF says: the mimic multiplier, or PAL's
    underactuated-finger rule q_j = q_m / scale_factor (read here from the URDF's XML)."""
    for name in URDF_HANDS:
        spec = hand_spec(name)
        root = ElementTree.parse(hand_model(name).urdf).getroot()
        for actuator, joints in spec.actuators:
            motor, limit = spec.motors[actuator]
            expected = {}
            for joint in root.findall("joint"):
                mimic = joint.find("mimic")
                if mimic is not None and mimic.get("joint") == motor:
                    expected[joint.get("name")] = float(mimic.get("multiplier"))
                if joint.get("name") == motor:
                    assert float(joint.find("limit").get("effort")) == limit       # the URDF's effort
            for plugin in root.iter("plugin"):
                if plugin.findtext("actuatedJoint", "").strip() == motor:
                    for virtual in plugin.findall("virtualJoint"):
                        expected[virtual.findtext("name").strip()] = 1.0 / float(virtual.findtext("scale_factor"))
            driven = {j: r for j, r in joints.items() if j != motor}
            assert driven and all(j in expected for j in driven), (name, actuator)
            assert all(abs(r - expected[j]) < 1e-6 for j, r in driven.items()), (name, actuator)
        assert spec.limits_source == "urdf" and "urdf" in spec.torque_source
    hey5 = hand_spec("hey5_left")
    assert [a for a, _ in hey5.actuators] == ["thumb", "index", "mrl"]
    assert sum(len(j) for _, j in hey5.actuators) == 26 and len(hey5.fingers) == 5


@pytest.mark.slow
def test_the_hand_files_are_what_the_script_writes():
    result = subprocess.run([sys.executable, str(ROOT / "scripts" / "hands_from_urdf.py")], capture_output=True,
                            text=True, check=True)
    decoder, text, written = json.JSONDecoder(), result.stdout.strip(), []
    while text:
        data, end = decoder.raw_decode(text)
        written.append(data)
        text = text[end:].strip()
    assert len(written) == 6
    for data in written:
        stored = json.loads((ROOT / "robots" / "hands" / f"{data['name']}.json").read_text())
        assert data == stored, data["name"]


@pytest.mark.parametrize("name", ["hey5_left", "pr2_gripper_left", "talos_gripper_left"])
def test_a_contact_alone_does_at_most_its_limits_of_virtual_work(name):
    """Moving a motor (or a joint) by dq (its joints by r dq; forward kinematics by finite
    differences) moves an actuated contact's point by D dq. The worst force of the contact's
    friction cone at its realizable normal force F does the work F (|n . D| + mu |D_t|) dq:
    at most each motor's and joint's limit, and exactly the limit of the one that binds."""
    hand, target, grasp = first_force_closure_grasp(name)
    q = hand.configuration(grasp.joints)
    rows, limits = hand.torque_rows()
    object_R_hand = grasp.object_T_hand[:3, :3]
    hand_T_object = np.linalg.inv(grasp.object_T_hand)
    poses = hand.geometry_poses(q)
    step = 1e-6
    actuated = np.flatnonzero(~grasp.passive)
    assert len(actuated) >= 1 and any(name in hand.spec.motors for name, _ in hand.spec.actuators)
    for i in actuated:
        contact = grasp.contacts[i]
        k = next(k for k, g in enumerate(hand.geometries) if g.link == contact.link)
        local = np.linalg.inv(poses[k]) @ np.append(hand_T_object[:3, :3] @ contact.position + hand_T_object[:3, 3], 1)
        ratios = []
        for row, limit in zip(rows, limits):
            moved = [(hand.geometry_poses(q + sign * step * row)[k] @ local)[:3] for sign in (1, -1)]
            displacement = object_R_hand @ (moved[0] - moved[1]) / (2 * step)
            normal = contact.normal
            tangential = displacement - (displacement @ normal) * normal
            worst = abs(displacement @ normal) + target.friction * np.linalg.norm(tangential)
            ratios.append(grasp.force_limits[i] * worst / limit)
        assert max(ratios) == pytest.approx(1.0, rel=1e-4)


@pytest.mark.parametrize("name", ["pr2_gripper_left", "hey5_left"])
def test_mesh_fingers_touch_over_a_patch(name):
    """Mesh-shaped links give patches: every contact lies on the object's surface and within
    the patch tolerance of its link's mesh (python-fcl distance, measured here), and some
    link gives more than its nearest point."""
    hand, target, grasp = first_force_closure_grasp(name)
    hand.place(grasp.object_T_hand, hand.configuration(grasp.joints))
    probe = Body(fcl.Sphere(1e-5))
    per_link = {}
    for contact in grasp.contacts:
        pose = np.eye(4)
        pose[:3, 3] = contact.position
        probe.move(pose)
        gap = min(distance(probe, g.body)[0] for g in hand.geometries if g.link == contact.link)
        assert gap <= MESH_PATCH_TOLERANCE + 1e-4, (contact.link, gap)
        per_link[contact.link] = per_link.get(contact.link, 0) + 1
    meshes = {g.link for g in hand.geometries if g.mesh is not None}
    assert any(count > 1 for link, count in per_link.items() if link in meshes)
    closest, gaps, _ = target.mesh.nearest.on_surface(np.array([c.position for c in grasp.contacts]))
    assert gaps.max() <= 1e-6


@pytest.mark.parametrize("setup_name", ["pr2", "talos", "tiago_dual", "baxter", "two_pandas"])
def test_every_setup_has_a_hand_on_each_arm_and_a_table(setup_name):
    """The mount puts the hand's root where the arm's model has it: FK of the arm's TCP
    composed with tcp_T_hand gives the root frame's pose in the arm's own model."""
    import pinocchio as pin

    setup = robot_setup(setup_name)
    table = setup.spec["table"]
    assert set(table) >= {"height", "size", "center", "front"} and len(table["size"]) == 3
    for arm_name in ("left", "right"):
        hand, hand_T_tcp = arm_hand(setup, arm_name)
        arm = setup.arm(arm_name)
        instance = setup.instances[arm.robot]
        if instance.model.existFrame(hand.spec.root_frame):
            data = instance.model.createData()
            pin.framesForwardKinematics(instance.model, data, instance.reference)
            world_T_root = data.oMf[instance.model.getFrameId(hand.spec.root_frame)].homogeneous
            world_T_tcp = data.oMf[arm.tcp_frame_id].homogeneous
            np.testing.assert_allclose(world_T_tcp @ np.linalg.inv(hand_T_tcp), world_T_root, atol=1e-9)
