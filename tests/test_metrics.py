import numpy as np
import pytest
from scipy.spatial import ConvexHull

from bimanual.grasp.contacts import ContactSet
from bimanual.grasp.epsilon import epsilon_qhull
from bimanual.grasp.metrics import (contact_set_metrics, grasp_matrix, grasp_polygon, least_normal_force, polygon_area,
                                    q_a_metrics, q_b1, q_b2, q_b3, q_c1, q_c2, q_c3, q_d1, q_d2)
from bimanual.grasp.wrench_space import GraspWrenchSpace
from conftest import force_closure_contacts


def test_grasp_matrix_maps_contact_forces_to_wrenches(rng):
    contacts = force_closure_contacts(rng, 3, center_of_mass=[0.01, 0.0, -0.02], torque_scale=0.06)
    forces = rng.normal(size=(3, 3))
    wrench = grasp_matrix(contacts) @ forces.reshape(-1)
    expected_force = forces.sum(axis=0)
    expected_torque = np.cross(contacts.positions - [0.01, 0.0, -0.02], forces).sum(axis=0) / 0.06
    np.testing.assert_allclose(wrench, np.concatenate([expected_force, expected_torque]), atol=1e-14)


def test_group_a_from_the_singular_values(rng):
    contacts = force_closure_contacts(rng, 4)
    matrix = grasp_matrix(contacts)
    eigen = np.sqrt(np.sort(np.linalg.eigvalsh(matrix @ matrix.T)))   # independent of the SVD
    metrics = q_a_metrics(contacts)
    assert metrics["Q_A1"] == pytest.approx(eigen[0])
    assert metrics["Q_A2"] == pytest.approx(np.prod(eigen))
    assert metrics["Q_A3"] == pytest.approx(eigen[0] / eigen[-1])
    single = q_a_metrics(ContactSet.create([[0, 0, 0.1]], [[0, 0, -1]]))
    assert single["Q_A1"] == 0.0 and single["Q_A3"] == 0.0 and single["Q_A2"] > 0


def test_group_b_analytic_polygons():
    triangle = np.array([[1.0, 0, 0], [np.cos(2 * np.pi / 3), np.sin(2 * np.pi / 3), 0],
                         [np.cos(4 * np.pi / 3), np.sin(4 * np.pi / 3), 0]]) * 0.05
    equilateral = ContactSet.create(triangle, -triangle, 0.5, torque_scale=0.05)
    assert q_b1(equilateral) == pytest.approx(1.0)
    assert q_b3(triangle) == pytest.approx(1.0)
    assert polygon_area(grasp_polygon(triangle)) == pytest.approx(3 * np.sqrt(3) / 4 * 0.05**2)
    right = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0.0]])
    right_set = ContactSet.create(right, [[0, 0, 1.0]] * 3, 0.5, center_of_mass=[0, 0, 0.5], torque_scale=1.0)
    assert q_b3(right) == pytest.approx(1 - 60 / 240)            # angles 90, 45, 45
    assert q_b2(right, area_max=0.01) == pytest.approx(0.5)
    assert q_b1(right_set) == pytest.approx(1 - np.linalg.norm(right.mean(axis=0) - [0, 0, 0.5]))
    assert q_b3(np.array([[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0]])) == 0.0
    # a fourth contact above the plane of the first three is projected onto it: a unit square
    square = np.array([[0, 0, 0], [1.0, 0, 0], [1.0, 1, 0], [0, 1.0, 0.3]])
    assert polygon_area(grasp_polygon(square)) == pytest.approx(1.0)
    # the plane is the first three fingers' (seed 000: thumb, index, middle), not the largest triangle
    tilted = np.array([[0, 0, 0], [1.0, 0, 0], [0, 1.0, 0], [3.0, 3.0, 3.0]])
    assert polygon_area(grasp_polygon(tilted)) == pytest.approx(polygon_area(np.array([[0, 0], [1, 0], [3, 3], [0, 1.0]])))


def test_the_volume_leaves_out_inner_pad_contacts_and_keeps_qhulls_value():
    """Two parallel pads with a 3 x 3 grid of contacts each (a parallel jaw on a box) and one
    tilted contact, and a corner twice: the grid's inner and edge-midpoint contacts (and one of
    the coincident two) are convex combinations of its corners with the same cone, so they are
    left out, and the volume still equals qhull's on every generator; a contact with its own
    normal is never left out."""
    from bimanual.grasp.metrics import gws_volume, inner_contacts

    grid = np.array([(y, z) for y in (-0.01, 0.0, 0.01) for z in (-0.01, 0.0, 0.01)])
    positions = np.vstack([np.column_stack([np.full(9, -0.03), grid]), np.column_stack([np.full(9, 0.03), grid]),
                           [[0.0, 0.02, 0.03], [-0.03, -0.01, -0.01]]])                  # the last: corner 0 again
    normals = np.vstack([np.tile([1.0, 0, 0], (9, 1)), np.tile([-1.0, 0, 0], (9, 1)), [[0, -0.6, -0.8], [1.0, 0, 0]]])
    contacts = ContactSet.create(positions, normals, 0.5, torque_scale=0.05)
    inner = inner_contacts(contacts)
    corners = [0, 2, 6, 8]
    assert inner.sum() == 11 and inner[[0, 19]].sum() == 1 and not inner[[2, 6, 8]].any()
    assert not inner[[9 + c for c in corners]].any() and not inner[18]
    explicit = GraspWrenchSpace(contacts.with_force_limits(np.ones(20), limit_kind="magnitude"), "S", 8).explicit_points()
    assert gws_volume(contacts) == pytest.approx(ConvexHull(explicit).volume, rel=1e-9)


def test_group_c_against_qhull_and_an_analytic_lift():
    contacts = force_closure_contacts(np.random.default_rng(5), 4, force_limits=7.0)
    unit_magnitudes = contacts.with_force_limits(np.ones(4), limit_kind="magnitude")
    explicit = GraspWrenchSpace(unit_magnitudes, "S", 8).explicit_points()
    assert q_c1(contacts) == pytest.approx(epsilon_qhull(explicit) / np.sqrt(2))
    assert q_c2(contacts, volume_max=2.0) == pytest.approx(ConvexHull(explicit).volume / 2.0)
    # two fingers squeeze a 193 g cylinder from the sides: friction must carry its weight
    weight = 0.193 * 9.81
    pinch = ContactSet.create([[-0.025, 0, 0], [0.025, 0, 0]], [[1.0, 0, 0], [-1.0, 0, 0]], 0.5)
    gravity = [0, 0, -weight, 0, 0, 0]
    assert least_normal_force(pinch, gravity) == pytest.approx(weight / 0.5, rel=1e-9)
    assert q_c3(pinch, gravity) == pytest.approx(0.5 / weight, rel=1e-9)
    frictionless = ContactSet.create([[-0.025, 0, 0], [0.025, 0, 0]], [[1.0, 0, 0], [-1.0, 0, 0]], 0.0)
    assert q_c3(frictionless, gravity) == 0.0


def test_group_d_postures_and_the_hand_object_jacobian(rng):
    lower, upper, reference = np.array([0.0, -1.0]), np.array([2.0, 1.0]), np.array([0.5, 0.0])
    assert q_d1(reference, reference, lower, upper) == pytest.approx(1.0)
    assert q_d1([2.0, -1.0], reference, lower, upper) == pytest.approx(0.0)
    assert q_d1([1.25, 0.5], reference, lower, upper) == pytest.approx(1 - (0.25 + 0.25) / 2)
    contacts = force_closure_contacts(rng, 3)
    matrix = grasp_matrix(contacts)
    # J_h = G^T makes H = (G G^+)^T, the identity on the wrench space: isotropic
    assert q_d2(contacts, matrix.T) == pytest.approx(1.0)
    scaled = matrix.T @ np.diag([1.0, 2.0, 1.0, 1.0, 1.0, 1.0])
    assert q_d2(contacts, scaled) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="rows"):
        q_d2(contacts, np.ones((4, 2)))


def test_contact_set_metrics_lists_the_table_1_measures(rng):
    contacts = force_closure_contacts(rng, 4)
    metrics = contact_set_metrics(contacts)
    assert set(metrics) == {"Q_A1", "Q_A2", "Q_A3", "Q_B1", "Q_B3", "Q_C1", "Q_C2"}
    # Q_B3 is not defined below three fingers (a parallel gripper): absent, not a number
    assert "Q_B3" not in contact_set_metrics(contacts, fingers=2)
    assert all(np.isfinite(v) for v in metrics.values())
    assert 0 < metrics["Q_A3"] <= 1 and 0 < metrics["Q_C1"] <= 1


def test_the_compiled_simplex_agrees_with_highs_on_random_programs():
    """Q_C3's linear program solver against scipy's HiGHS on 600 random programs of its shape
    (six equality rows, 6-170 unknowns): feasible ones with an optimum at a sparse point,
    integer (degenerate) columns, a redundant row, and infeasible right-hand sides."""
    from scipy.optimize import linprog

    from bimanual.grasp.simplex import OPTIMAL, solve

    rng = np.random.default_rng(0)
    outcomes = set()
    for k in range(600):
        unknowns = int(rng.integers(6, 170))
        matrix = rng.normal(size=(6, unknowns))
        if k % 3 == 0:
            matrix[:, : unknowns // 2] = np.round(matrix[:, : unknowns // 2])
        cost = rng.uniform(0.1, 2, unknowns) if k % 5 else np.round(rng.uniform(0, 2, unknowns))
        rhs = matrix @ (rng.uniform(0, 1, unknowns) * (rng.random(unknowns) < 0.1)) if k % 4 else rng.normal(size=6)
        if k % 7 == 0:
            matrix[5], rhs[5] = matrix[4] + matrix[3], rhs[4] + rhs[3]
        reference = linprog(cost, A_eq=matrix, b_eq=rhs, bounds=(0, None), method="highs")
        status, value, x = solve(cost, matrix, rhs)
        outcomes.add(reference.status)
        if reference.status == 0:
            assert status == OPTIMAL and value == pytest.approx(reference.fun, rel=1e-7, abs=1e-9)
            assert np.allclose(matrix @ x, rhs, atol=1e-8) and x.min() >= -1e-12
        else:
            assert status != OPTIMAL
    assert {0, 2} <= outcomes                 # both optimal and infeasible programs were met
