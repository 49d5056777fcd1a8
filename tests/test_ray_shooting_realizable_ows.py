import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import linprog

from bimanual.errors import InvalidInputError
from bimanual.grasp.contacts import ContactSet
from bimanual.grasp.epsilon import epsilon_incremental
from bimanual.grasp.ows import object_wrench_space, object_wrenches, q_alpha_ows, q_alpha_relative
from bimanual.grasp.ray_shooting import q_alpha
from bimanual.grasp.realizable import budget_groups, realizable_normal_forces
from bimanual.grasp.wrench_space import GraspWrenchSpace, SupportSum
from conftest import (force_closure_contacts, normal_force_limited_q_alpha, point_set_q_alpha_linear_program, q_alpha_linear_program,
                      random_contacts)


@pytest.mark.parametrize("kind", "SFU")
def test_q_alpha_matches_a_linear_program(kind, rng):
    contacts = force_closure_contacts(rng, 4, actuators=[0, 1, 1, 2], force_limits=[1.0, 2.0, 0.5, 1.5])
    space = GraspWrenchSpace(contacts, kind, 8)
    for direction in rng.normal(size=(8, 6)):
        result = q_alpha(space, direction)
        assert result.method == "simplex"
        assert result.value == pytest.approx(q_alpha_linear_program(space, direction), rel=1e-7, abs=1e-9)


def test_q_alpha_along_the_weakest_direction_is_epsilon(rng):
    contacts = force_closure_contacts(rng, 4)
    for kind in "SF":
        space = GraspWrenchSpace(contacts, kind, 8)
        epsilon = epsilon_incremental(space)
        assert q_alpha(space, epsilon.direction).value == pytest.approx(epsilon.value, rel=1e-7)
        for direction in rng.normal(size=(5, 6)):
            assert q_alpha(space, direction).value >= epsilon.value - 1e-9


def test_q_alpha_without_force_closure_one_contact_analytic():
    """One contact under the object pushing up: a pure upward force up to L when L bounds the
    normal force, L cos(atan mu) when it bounds the magnitude."""
    for edges, kind, expected in ((8, "normal", 4.0), (None, "normal", 4.0),
                                  (8, "magnitude", 4.0 / np.sqrt(1.25)), (None, "magnitude", 4.0 / np.sqrt(1.25))):
        contacts = ContactSet.create([[0, 0, -0.05]], [[0, 0, 1]], 0.5, force_limits=[4.0], limit_kind=kind)
        space = GraspWrenchSpace(contacts, "F", edges)
        up = q_alpha(space, [0, 0, 1, 0, 0, 0])
        assert up.method == "column-generation"
        assert up.value == pytest.approx(expected, rel=1e-7)
        assert q_alpha(space, [0, 0, -1, 0, 0, 0]).value == pytest.approx(0.0, abs=1e-9)
        assert q_alpha(space, [1, 0, 0, 0, 0, 0]).value == pytest.approx(0.0, abs=1e-9)


def test_q_alpha_without_force_closure_matches_the_linear_program(rng):
    pinch = ContactSet.create([[-0.05, 0, 0], [0.05, 0, 0]], [[1, 0, 0], [-1, 0, 0]], 0.4)
    space = GraspWrenchSpace(pinch, "F", 8)
    assert epsilon_incremental(space).value == 0.0
    for direction in [[0, 0, 1, 0, 0, 0], [0, 1, 0.2, 0, 0, 0.1], [0, 0, 0, 1, 0, 0], *rng.normal(size=(4, 6))]:
        assert q_alpha(space, direction).value == pytest.approx(q_alpha_linear_program(space, direction), abs=1e-8)


def test_exact_cone_q_alpha_is_the_limit_of_the_linearisations(rng):
    contacts = force_closure_contacts(rng, 3)
    direction = rng.normal(size=6)
    exact = q_alpha(GraspWrenchSpace(contacts, "F", None), direction).value
    fine = q_alpha_linear_program(GraspWrenchSpace(contacts, "F", 256), direction)
    assert fine <= exact + 1e-9
    assert exact * np.cos(np.pi / 256) <= fine + 1e-9


def test_q_alpha_is_frame_invariant_with_exact_cones(rng):
    contacts = force_closure_contacts(rng, 4)
    rotation = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    rotation *= np.sign(np.linalg.det(rotation))
    moved = contacts.transformed(rotation, np.array([1.0, 2.0, -0.5]))
    direction = rng.normal(size=6)
    moved_direction = np.concatenate([rotation @ direction[:3], rotation @ direction[3:]])
    base = q_alpha(GraspWrenchSpace(contacts, "U", None), direction).value
    assert q_alpha(GraspWrenchSpace(moved, "U", None), moved_direction).value == pytest.approx(base, rel=1e-7)


def test_bad_directions_are_refused(rng):
    space = GraspWrenchSpace(force_closure_contacts(rng, 4), "F", 8)
    for bad in ([0] * 6, [np.nan, 0, 0, 0, 0, 1], [1, 0, 0]):
        with pytest.raises(InvalidInputError):
            q_alpha(space, bad)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), count=st.integers(1, 4), kind=st.sampled_from("SFU"))
def test_property_q_alpha_equals_the_linear_program(seed, count, kind):
    rng = np.random.default_rng(seed)
    contacts = random_contacts(rng, count, rng.uniform(0.2, 0.9), actuators=rng.integers(0, 2, count))
    space = GraspWrenchSpace(contacts, kind, 6)
    direction = rng.normal(size=6)
    assert q_alpha(space, direction).value == pytest.approx(q_alpha_linear_program(space, direction),
                                                            rel=1e-6, abs=1e-8)


# -- realizable forces -----------------------------------------------------------------

def planar_finger_jacobian(lengths, angles, point_on_last):
    """Translational Jacobian (3, 2) of a point on link 2 of a planar 2R finger (z axes)."""
    l1 = lengths[0]
    q1, q2 = angles
    joint2 = np.array([l1 * np.cos(q1), l1 * np.sin(q1), 0.0])
    point = joint2 + point_on_last * np.array([np.cos(q1 + q2), np.sin(q1 + q2), 0.0])
    z = np.array([0.0, 0.0, 1.0])
    return np.stack([np.cross(z, point), np.cross(z, point - joint2)], axis=1), point


@pytest.mark.parametrize("friction", [0.0, 0.4])
def test_realizable_force_of_a_planar_finger_keeps_every_cone_force_within_the_limits(friction):
    jacobian, _ = planar_finger_jacobian([0.05, 0.04], [0.3, 0.9], 0.04)
    normal = np.array([0.2, -1.0, 0.0])
    normal /= np.linalg.norm(normal)
    limits = np.array([0.6, 0.25])
    force = realizable_normal_forces(normal[None], jacobian[None], friction, np.eye(2), limits)[0]
    # brute force over 3600 forces of the cone's boundary, normal component 1
    tangent1 = np.cross(normal, [0.0, 0.0, 1.0])
    tangent2 = np.cross(normal, tangent1)
    angles = np.linspace(0, 2 * np.pi, 3600, endpoint=False)
    forces = normal + friction * (np.cos(angles)[:, None] * tangent1 + np.sin(angles)[:, None] * tangent2)
    torques = np.abs(forces @ jacobian)                      # joint torques per newton of normal force
    assert force == pytest.approx(np.min(limits / torques.max(axis=0)), rel=1e-5)
    if friction == 0.0:                                      # the frictionless case as a linear program
        torque = jacobian.T @ normal
        result = linprog([-1.0], A_ub=np.concatenate([torque, -torque])[:, None],
                         b_ub=np.concatenate([limits, limits]), bounds=[(0, None)], method="highs")
        assert force == pytest.approx(result.x[0], rel=1e-9)


def test_realizable_force_single_joint_analytic_and_singular_posture():
    # one revolute joint about z at the origin, contact 0.1 m out along x, pushing along y:
    # friction along z or x loads no torque, so the force is 2 N m / 0.1 m whatever mu
    jacobian = np.array([[[0.0], [0.1], [0.0]]])
    for friction in (0.0, 0.8):
        assert realizable_normal_forces([[0, 1.0, 0]], jacobian, friction, [[1.0]], [2.0])[0] == pytest.approx(20.0)
    # pushing along x loads no joint (only its friction would): a passive contact
    with pytest.raises(InvalidInputError, match="passive"):
        realizable_normal_forces([[1.0, 0, 0]], jacobian, 0.5, [[1.0]], [2.0])


def test_each_contact_takes_its_joints_whole_budget_and_contacts_sharing_a_joint_share_it():
    jacobian = np.array([[[0.0], [0.1], [0.0]], [[0.0], [0.1], [0.0]]])
    np.testing.assert_allclose(realizable_normal_forces([[0, 1.0, 0], [0, 1.0, 0]], jacobian, 0.0, [[1.0]], [2.0]),
                               [20.0, 20.0])
    # contact 0 loads rows 0 and 1, contact 1 row 1, contact 2 row 2, contact 3 rows 2 and 3:
    loaded = np.array([[1, 1, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1], [0, 0, 0, 0]], dtype=bool)
    np.testing.assert_array_equal(budget_groups(loaded), [0, 0, 1, 1, 2])


def test_realizable_forces_give_q_alpha_in_newtons():
    contacts = ContactSet.create([[0, 0, -0.05]], [[0, 0, 1]], 0.5)
    jacobian = np.array([[[0.0], [0.0], [0.08]]])      # pushing up loads one joint, 0.08 m lever
    limits = realizable_normal_forces(contacts.normals, jacobian, 0.5, [[1.0]], [1.2])
    lifted = q_alpha(GraspWrenchSpace(contacts.with_force_limits(limits), "F", 8), [0, 0, 1, 0, 0, 0]).value
    assert lifted == pytest.approx(15.0, rel=1e-7)       # 1.2 N m / 0.08 m of normal force


# -- object wrench space ----------------------------------------------------------------

def sphere_samples(count, radius=0.05, seed=3):
    directions = np.random.default_rng(seed).normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return directions * radius, -directions


def unit_push_wrenches(points, normals, center, rho):
    """(N, 6) wrenches of unit inward pushes, written out component by component here."""
    n = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    r = points - np.asarray(center, float)
    torque = np.stack([r[:, 1] * n[:, 2] - r[:, 2] * n[:, 1], r[:, 2] * n[:, 0] - r[:, 0] * n[:, 2],
                       r[:, 0] * n[:, 1] - r[:, 1] * n[:, 0]], axis=1)
    return np.hstack([n, torque / rho])


def test_ows_q_alpha_matches_a_linear_program():
    points, normals = sphere_samples(300)
    points = points * [1.0, 0.6, 1.4]                 # an ellipsoid: torques do appear
    center = [0.004, -0.002, 0.01]
    wrenches = unit_push_wrenches(points, normals * 3.0, center, 0.07)     # normals not unit: rescaled
    np.testing.assert_allclose(object_wrenches(points, normals * 3.0, center, 0.07), wrenches, atol=1e-15)
    for direction in np.random.default_rng(0).normal(size=(5, 6)):
        value = q_alpha_ows(points, normals, direction, center, 0.07).value
        assert value == pytest.approx(point_set_q_alpha_linear_program(wrenches, direction), rel=1e-7)


def test_q_alpha_relative_to_the_ows():
    """Frictionless contacts: their wrench sets are segments, so both terms are plain LPs over
    wrenches written out here."""
    points, normals = sphere_samples(200)
    points = points * [1.0, 0.7, 1.3]
    limits = np.array([5.0, 3.0, 4.0, 6.0, 2.0, 5.0, 4.0, 3.0])
    contacts = ContactSet.create(points[:8], normals[:8], 0.0, torque_scale=0.05, force_limits=limits)
    grasp = GraspWrenchSpace(contacts, "F", 8)
    ows = object_wrench_space(points, normals, [0, 0, 0], 0.05)
    columns = unit_push_wrenches(points[:8], normals[:8], [0, 0, 0], 0.05)
    direction = columns[0] * limits[0] + columns[3] * limits[3] + 0.5 * columns[5] * limits[5]
    count = len(columns)
    result = linprog(np.r_[-1.0, np.zeros(count)], A_eq=np.hstack([direction[:, None] / np.linalg.norm(direction),
                                                                    -(columns * limits[:, None]).T]),
                     b_eq=np.zeros(6), bounds=[(0, None)] + [(0, 1)] * count, method="highs")
    expected = result.x[0] - point_set_q_alpha_linear_program(unit_push_wrenches(points, normals, [0, 0, 0], 0.05),
                                                              direction)
    assert expected > 0.5
    assert q_alpha_relative(grasp, ows, direction) == pytest.approx(expected, rel=1e-7)
    with pytest.raises(InvalidInputError):
        object_wrenches(points, np.zeros_like(points), [0, 0, 0], 0.05)


# -- normal-force limits (Sundaram et al. III-B) ------------------------------------------

@pytest.mark.parametrize("kind", "FU")
def test_force_limits_bound_the_normal_force(kind, rng):
    contacts = force_closure_contacts(rng, 4, friction=0.45, actuators=[0, 1, 1, 2], force_limits=[3.0, 5.0, 2.0, 4.0])
    assert contacts.limit_kind == "normal"
    space = GraspWrenchSpace(contacts, kind, None)
    for direction in rng.normal(size=(4, 6)):
        exact = q_alpha(space, direction).value
        reference = normal_force_limited_q_alpha(contacts, direction, kind)
        assert reference <= exact + 1e-7                             # 256 edges lie inside the exact cone
        assert exact * np.cos(np.pi / 256) <= reference + 1e-7
    # under a magnitude limit every value is smaller by cos(atan mu) = 1 / sqrt(1 + mu^2) on one contact
    one = ContactSet.create([[0, 0, 0.0]], [[0, 0, 1]], 0.45, force_limits=[3.0], limit_kind="magnitude")
    tilted = [0.45, 0, 1, 0, 0, 0]          # along a cone edge, through the centre of mass: no torque
    assert q_alpha(GraspWrenchSpace(one, kind, None), tilted).value == pytest.approx(3.0, rel=1e-7)
    normal = one.with_force_limits([3.0], limit_kind="normal")
    assert q_alpha(GraspWrenchSpace(normal, kind, None), tilted).value == pytest.approx(3.0 * np.sqrt(1 + 0.45**2))


def test_batch_pair_q_alpha_matches_the_one_pair_algorithm_and_a_linear_program(rng):
    """The compiled batch gives, per pair, Q-alpha of the two hands' GWS_U together (a primal
    LP over both hands' explicit wrenches, block actuation) and of a hand alone; grasps
    without force closure (the origin on their boundary) included."""
    from bimanual.grasp.ray_batch import PackedSpaces, pair_q_alphas
    from bimanual.grasp.wrench_space import SupportSum
    from bimanual.planning.task import pair_contacts

    same_object = {"center_of_mass": np.zeros(3), "torque_scale": 0.05}
    sets = [force_closure_contacts(rng, 3, actuators=[0, 1, 1], force_limits=[1.0, 2.0, 0.5], **same_object)
            for _ in range(3)]
    sets += [random_contacts(rng, 2, actuators=[0, 0], force_limits=[1.5, 1.0], **same_object)
             for _ in range(2)]                                                                     # no closure
    spaces = [GraspWrenchSpace(c, "U", 8) for c in sets]
    packed = PackedSpaces.of(spaces)
    pairs = np.array([(i, j) for i in range(len(sets)) for j in range(-1, len(sets))])
    for direction in rng.normal(size=(3, 6)):
        values = pair_q_alphas(packed, packed, pairs, direction)
        for (i, j), value in zip(pairs, values):
            joint = sets[i] if j < 0 else pair_contacts(sets[i], sets[j])
            reference = q_alpha_linear_program(GraspWrenchSpace(joint, "U", 8), direction)
            assert value == pytest.approx(reference, rel=1e-7, abs=1e-9)
            one_pair = q_alpha(spaces[i] if j < 0 else SupportSum(spaces[i], spaces[j]), direction).value
            assert value == pytest.approx(one_pair, rel=1e-9, abs=1e-12)


def test_ill_conditioned_pairs_of_real_grasps_get_the_linear_programs_value():
    """Two pairs of Panda grasps of the cookie box (stored as the planner packs them) on which
    the simplex once returned -18.7 N and -269 N: the compiled pass and the one-pair algorithm
    leave them to column generation and give the primal LP's value."""
    from bimanual.grasp.ray_batch import PackedSpaces, pair_q_alphas
    from bimanual.planning.task import hand_space, pair_contacts

    data = json.loads((Path(__file__).parent / "data" / "ill_conditioned_pairs.json").read_text())
    contacts = {key: ContactSet.create(g["positions"], g["normals"], data["friction"], force_limits=g["force_limits"],
                                       actuators=np.array(g["actuators"]), center_of_mass=data["center_of_mass"],
                                       torque_scale=data["torque_scale"], edge_limits=g["edge_limits"])
                for key, g in data["grasps"].items()}
    keys = sorted(contacts)
    packed = PackedSpaces.of([hand_space(contacts[key]) for key in keys])
    pairs = np.array([[keys.index(str(i)), keys.index(str(j))] for i, j in data["pairs"]])
    batch = pair_q_alphas(packed, packed, pairs, data["direction"])
    for (i, j), value in zip(data["pairs"], batch):
        space = hand_space(pair_contacts(contacts[str(i)], contacts[str(j)]))
        reference = q_alpha_linear_program(space, data["direction"])
        assert reference > 100.0
        assert value == pytest.approx(reference, rel=1e-7)
        assert q_alpha(SupportSum(hand_space(contacts[str(i)]), hand_space(contacts[str(j)])),
                       data["direction"]).value == pytest.approx(reference, rel=1e-7)
