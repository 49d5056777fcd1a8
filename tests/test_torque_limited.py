"""Q-alpha in newtons the joints can deliver: seed 003's GWS_U with realizable forces against
an independent linear program over J^T f on real grasps (pinocchio Jacobians), and a patch's
value independent of how finely it is sampled."""


import numpy as np
import pytest

from bimanual.db import StoredGrasp, grasp_row
from bimanual.geometry.objects import catalogue_object
from bimanual.grasp.contacts import ContactSet
from bimanual.grasp.ray_shooting import q_alpha
from bimanual.grasp.torque_limited import torque_limited_q_alpha
from bimanual.kinematics.hands import hand_model
from bimanual.planning.shared import actuated_contacts
from bimanual.planning.task import hand_space
from bimanual.synthesis.approach import ApproachParameters, HypothesisSet
from bimanual.synthesis.closure import HandContact, close_hand
from bimanual.synthesis.grasps import evaluate_grasp, joint_limited_contacts


def stored(grasp, hand_name, object_name):
    """A Grasp as the database hands it back (its JSON fields parsed)."""
    return StoredGrasp.from_row(grasp_row(grasp, hand_name, object_name))


def force_closure_grasps(hand_name, object_name, count, seed=0):
    hand, target = hand_model(hand_name), catalogue_object(object_name)
    body = target.collision_body()
    hypotheses = HypothesisSet(target.mesh, hand.spec, ApproachParameters(), seed=seed)
    found = []
    for index in range(len(hypotheses)):
        closure = close_hand(hand, target, body, hypotheses[index].object_T_hand,
                             hand.preshape(hypotheses[index].preshape))
        grasp = evaluate_grasp(hand, target, hypotheses[index], closure)
        if grasp is not None and grasp.force_closure:
            found.append(stored(grasp, hand_name, object_name))
            if len(found) == count:
                break
    return hand, target, found


def directions(count=4, seed=1):
    """The lift (+z) and random unit wrench directions."""
    rng = np.random.default_rng(seed)
    random = rng.normal(size=(count - 1, 6))
    return np.vstack([[0, 0, 1.0, 0, 0, 0], random / np.linalg.norm(random, axis=1, keepdims=True)])


@pytest.mark.parametrize("hand_name, object_name, lowest", [("panda_gripper", "cookie_box", 1.0 - 1e-7),
                                                            ("baxter_gripper_left", "cylinder_193g", 0.9),
                                                            ("allegro_right", "cylinder_193g", 0.0)])
def test_gws_u_q_alpha_never_exceeds_the_torque_limited_program(hand_name, object_name, lowest):
    """The planner's Q-alpha (ray shooting of GWS_U) is at most the LP's on every grasp and
    direction. On a parallel jaw (one prismatic joint per patch) it is the LP's where every
    cone edge loads the joint in one sense (the Panda on the box); a tilted edge pulling the
    other way lets the LP squeeze within one finger, which conv(U W_i) cannot (Baxter's curved
    fingertip on the cylinder: within 10 % here); the Allegro's four-joint fingers make GWS_U an
    inner approximation (scripts/compare_torque_limited.py says how far)."""
    hand, target, grasps = force_closure_grasps(hand_name, object_name, 5)
    assert len(grasps) == 5
    ratios = []
    for grasp in grasps:
        space = hand_space(actuated_contacts(grasp, target.friction, target.center_of_mass, target.radius))
        reference = joint_limited_contacts(hand, grasp, target)
        for direction in directions():
            ours = q_alpha(space, direction).value
            joints = torque_limited_q_alpha([reference], direction)
            assert ours <= joints * (1 + 1e-7) + 1e-9
            if joints > 1e-6:
                ratios.append(ours / joints)
    assert len(ratios) >= 5 and min(ratios) >= lowest


def test_pairs_of_pandas_resist_what_both_hands_joints_allow():
    """Two Panda grasps of the box together, 8 x 8 pairs shot at once (the planner's compiled
    pass): GWS_U(left) (+) GWS_U(right) along each direction is the two-hand linear program's
    value (ill-conditioned simplices are left to column generation, never a negative value),
    at least either hand's alone."""
    from bimanual.grasp.ray_batch import PackedSpaces, pair_q_alphas, single_q_alphas

    hand, target, grasps = force_closure_grasps("panda_gripper", "cookie_box", 8)
    packed = PackedSpaces.of([hand_space(actuated_contacts(g, target.friction, target.center_of_mass, target.radius))
                              for g in grasps])
    references = [joint_limited_contacts(hand, g, target) for g in grasps]
    pairs = np.array([(i, j) for i in range(8) for j in range(8)])
    for direction in directions():
        both = pair_q_alphas(packed, packed, pairs, direction)
        alone = single_q_alphas(packed, np.arange(8), direction)
        expected = [torque_limited_q_alpha([references[i], references[j]], direction) for i, j in pairs]
        np.testing.assert_allclose(both, expected, rtol=1e-6, atol=1e-9)
        assert np.all(both >= np.maximum(alone[pairs[:, 0]], alone[pairs[:, 1]]) - 1e-9)


@pytest.mark.parametrize("extra", [0, 45])
def test_a_jaws_patch_gives_the_same_q_alpha_however_finely_sampled(extra):
    """A Panda grasp of the box: each jaw's contacts, and the same patches with 45 more samples
    inside them (convex combinations on the jaw's flat face), give one Q-alpha, the LP's: a
    patch is one contact's force spread over its samples, not each sample a share."""
    from bimanual.synthesis.grasps import contact_force_limits, stored_contacts

    hand, target, (grasp,) = force_closure_grasps("panda_gripper", "cookie_box", 1)
    rng = np.random.default_rng(2)
    original = [c for c, record in zip(stored_contacts(hand, grasp), grasp.contacts) if not record["passive"]]
    contacts = list(original)
    for finger in {c.finger for c in original}:
        members = [c for c in original if c.finger == finger]
        assert np.allclose([c.normal for c in members], members[0].normal)      # one flat face
        for _ in range(extra):
            point = rng.dirichlet(np.ones(len(members))) @ np.array([c.position for c in members])
            contacts.append(HandContact(point, members[0].normal, members[0].link, finger, members[0].joint_id))
    object_T_hand = np.array(grasp.object_T_hand)

    def space_of(these):
        allowed = contact_force_limits(hand, hand.configuration(grasp.joints), object_T_hand, these,
                                       target.friction)
        assert not allowed.passive.any()
        return hand_space(ContactSet.create([c.position for c in these], [c.normal for c in these], target.friction,
                                            force_limits=allowed.limits, actuators=allowed.groups,
                                            center_of_mass=target.center_of_mass, torque_scale=target.radius,
                                            edge_limits=allowed.edge_limits))

    record = StoredGrasp(contacts=[{"position": c.position.tolist(), "normal": c.normal.tolist(), "link": c.link,
                                    "finger": c.finger, "passive": False} for c in contacts],
                         joints=grasp.joints, object_T_hand=grasp.object_T_hand)
    reference = joint_limited_contacts(hand, record, target)
    sampled, five = space_of(contacts), space_of(original)
    for direction in directions():
        value = q_alpha(sampled, direction).value
        assert value == pytest.approx(q_alpha(five, direction).value, rel=0.01, abs=1e-9)
        assert value == pytest.approx(torque_limited_q_alpha([reference], direction), rel=1e-6, abs=1e-9)
