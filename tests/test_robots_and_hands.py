"""Real models from example-robot-data through pinocchio."""

import numpy as np
import pinocchio as pin
import pytest
from conftest import EXAMPLE_SETUP

from bimanual.errors import InvalidInputError
from bimanual.kinematics.hands import hand_model, hand_spec, hand_spec_names
from bimanual.kinematics.robots import robot_setup, setup_names


@pytest.mark.parametrize("name", ["baxter", "talos", "pr2", "tiago_dual", "two_pandas", EXAMPLE_SETUP])
def test_each_setup_loads_and_its_fk_matches_pinocchio(name):
    setup = robot_setup(name)
    assert set(setup.arms) == {"left", "right"}
    assert len(setup.collision_pairs) > 0
    rng = np.random.default_rng(0)
    for arm in setup.arms.values():
        instance = setup.instances[arm.robot]
        q_arm = rng.uniform(np.maximum(arm.lower, -3), np.minimum(arm.upper, 3), size=(3, len(arm.joints)))
        ours = setup.tcp_poses(arm.name, q_arm)
        for k in range(3):
            q = instance.reference.copy()
            for joint, value in zip(arm.joints, q_arm[k]):
                model_joint = instance.model.joints[instance.model.getJointId(joint)]
                if model_joint.nq == 2:       # an unbounded joint: (cos, sin)
                    q[model_joint.idx_q:model_joint.idx_q + 2] = np.cos(value), np.sin(value)
                else:
                    q[model_joint.idx_q] = value
            data = instance.model.createData()
            pin.framesForwardKinematics(instance.model, data, q)
            expected = instance.world_T_base @ data.oMf[instance.model.getFrameId(arm.tcp_frame)].homogeneous
            np.testing.assert_allclose(ours[k], expected, atol=1e-12)


def test_each_bundled_setup_names_an_example_object_and_pose():
    """`robots list --json` gives each bundled setup an example: a catalogue object and, where
    the default resting pose is not the one that plans, a pose above the setup's table."""
    from bimanual.cli.common import pose_from_text
    from bimanual.geometry.objects import catalogue
    from bimanual.planning.scene import Table

    for name in setup_names():
        setup = robot_setup(name)
        example = setup.describe()["example"]
        assert example["object"] in catalogue(), name
        if "object_pose" in example:
            pose = pose_from_text(example["object_pose"])
            np.testing.assert_allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-12)
            assert pose[2, 3] > Table.of(setup).height, name


def test_links_that_are_no_bodies_leave_the_collision_model():
    """TIAGo's hand safety boxes (its setup's "not_bodies") are in its URDF's collision model
    and in no pair of the setup's; every other body stays."""
    from bimanual.kinematics.models import load_robot

    setup = robot_setup("tiago_dual")
    instance = setup.instances["tiago_dual"]
    full = load_robot("tiago_dual").collision_model
    links = [instance.model.frames[g.parentFrame].name for g in full.geometryObjects]
    assert {"hand_left_safety_box", "hand_right_safety_box"} <= set(links)
    kept = [g.name for g in instance.collision_model.geometryObjects]
    assert kept == [g.name for g, link in zip(full.geometryObjects, links) if not link.endswith("_safety_box")]


def test_two_pandas_are_one_panda_shifted():
    setup = robot_setup("two_pandas")
    q = np.random.default_rng(1).uniform(-1, 1, size=(4, 7))
    left, right = setup.tcp_poses("left", q), setup.tcp_poses("right", q)
    np.testing.assert_allclose(left[:, :3, :3], right[:, :3, :3], atol=1e-12)
    np.testing.assert_allclose(left[:, :3, 3] - right[:, :3, 3], np.tile([0, 0.8, 0], (4, 1)), atol=1e-12)


def test_unknown_names_are_refused():
    with pytest.raises(InvalidInputError, match="known"):
        hand_spec("barrett")
    with pytest.raises(InvalidInputError, match="known"):
        robot_setup("r2d2")
    assert "tiago_dual" in setup_names() and "allegro_left" in hand_spec_names()


@pytest.mark.parametrize("name", ["allegro_right", "panda_gripper"])
def test_contact_jacobian_matches_finite_differences(name):
    hand = hand_model(name)
    q = hand.configuration(hand.preshape(hand.spec.reference_posture))
    for joint in hand.spec.closing_joints[:3]:
        q[hand.q_index[joint]] += 0.2 * hand.spec.closing_direction[joint] * (0.1 if "panda" in name else 1.0)
    geometry = next(g for g in hand.geometries if g.finger is not None and g.link.endswith(("3.0", "finger")))
    offset = np.array([0.004, -0.003, 0.005])

    def point(configuration):
        pose = hand.geometry_poses(configuration)[hand.geometries.index(geometry)]
        return pose[:3, :3] @ offset + pose[:3, 3]

    jacobian = hand.point_jacobian(q, geometry.joint_id, point(q))
    step = 1e-6
    numeric = np.zeros_like(jacobian)
    for k in range(hand.model.nv):
        dq = np.zeros(hand.model.nv)
        dq[k] = step
        numeric[:, k] = (point(pin.integrate(hand.model, q, dq)) - point(pin.integrate(hand.model, q, -dq))) / (2 * step)
    np.testing.assert_allclose(jacobian, numeric, atol=1e-6)


def test_hand_specs_state_their_actuation_and_torque_sources():
    allegro = hand_spec("allegro_right")
    assert len(allegro.actuators) == 16 and set(allegro.torque_limits.values()) == {0.7}
    assert "Allegro" in allegro.torque_source
    gripper = hand_spec("panda_gripper")
    assert len(gripper.actuators) == 1 and set(gripper.actuators[0][1]) == set(gripper.joints)
