import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial import ConvexHull

from bimanual.grasp.contacts import ContactSet
from bimanual.grasp.epsilon import epsilon_incremental, epsilon_qhull, hull_volume
from bimanual.grasp.wrench_space import GraspWrenchSpace, PointSet, contact_wrench_generators
from conftest import force_closure_contacts, random_contacts


def test_support_equals_max_over_the_explicit_points(rng):
    contacts = random_contacts(rng, 3, actuators=[0, 1, 1])
    directions = rng.normal(size=(50, 6))
    for kind in "SFU":
        space = GraspWrenchSpace(contacts, kind, 5)
        explicit = space.explicit_points()
        values, points = space.support(directions)
        np.testing.assert_allclose(values, (directions @ explicit.T).max(axis=1), atol=1e-12)
        np.testing.assert_allclose(np.einsum("kd,kd->k", directions, points), values, atol=1e-12)


def test_generators_are_the_primitive_wrenches(rng):
    contacts = random_contacts(rng, 2, center_of_mass=[0.01, -0.02, 0.03], torque_scale=0.07)
    generators = contact_wrench_generators(contacts, 4)
    for i in range(2):
        for force, wrench in zip(generators[i, :, :3], generators[i]):
            moment = np.cross(contacts.positions[i] - [0.01, -0.02, 0.03], force) / 0.07
            np.testing.assert_allclose(wrench[3:], moment, atol=1e-15)


def test_exact_support_with_soft_fingers_matches_a_dense_linearisation(rng):
    contacts = random_contacts(rng, 3, torsional_friction=0.01)
    exact = GraspWrenchSpace(contacts, "F", None)
    dense = GraspWrenchSpace(contacts, "F", 4000)
    directions = rng.normal(size=(30, 6))
    np.testing.assert_allclose(exact.support(directions)[0], dense.support(directions)[0], rtol=2e-6)
    values, points = exact.support(directions)
    np.testing.assert_allclose(np.einsum("kd,kd->k", directions, points), values, atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_epsilon_of_gws_s_matches_qhull(seed):
    contacts = force_closure_contacts(np.random.default_rng(seed), 4)
    space = GraspWrenchSpace(contacts, "S", 8)
    assert epsilon_incremental(space).value == pytest.approx(epsilon_qhull(space.explicit_points()), abs=1e-9)


@pytest.mark.parametrize("seed", [34, 59, 94, 113, 114])
def test_a_dominant_contact_does_not_make_gws_s_look_flat(seed):
    """Sets whose support points along the start directions share a hyperplane (one contact's
    limit, 0.5-20 N, dominates them) are in force closure by qhull, and so by the project."""
    rng = np.random.default_rng(seed)
    count = int(rng.integers(3, 7))
    limits = rng.uniform(0.5, 20, count)
    contacts = random_contacts(rng, count, float(rng.uniform(0.2, 1.0)), force_limits=limits)
    space = GraspWrenchSpace(contacts, "S", 6)
    reference = epsilon_qhull(space.explicit_points())
    assert reference > 0.1
    assert epsilon_incremental(space).value == pytest.approx(reference, rel=1e-9)


@pytest.mark.parametrize("kind, actuators", [("F", None), ("U", [0, 0, 1]), ("U", [0, 1, 2])])
def test_epsilon_of_gws_f_and_u_matches_the_explicit_minkowski_sum(kind, actuators):
    contacts = random_contacts(np.random.default_rng(20), 3, friction=0.6, actuators=actuators)
    space = GraspWrenchSpace(contacts, kind, 5)
    reference = epsilon_qhull(space.explicit_points())
    assert reference > 0
    assert epsilon_incremental(space).value == pytest.approx(reference, abs=1e-9)


def test_epsilon_bounds_and_special_actuations(rng):
    contacts = force_closure_contacts(rng, 4, actuators=[0, 0, 1, 2])
    eps = {kind: epsilon_incremental(GraspWrenchSpace(contacts, kind, 8)).value for kind in "SFU"}
    assert 0 < eps["S"] <= eps["U"] + 1e-12 <= eps["F"] + 2e-12
    identity = epsilon_incremental(GraspWrenchSpace(contacts, "U", 8, actuation_matrix=np.eye(4))).value
    single = epsilon_incremental(GraspWrenchSpace(contacts, "U", 8, actuation_matrix=np.ones((1, 4)))).value
    assert identity == pytest.approx(eps["F"], abs=1e-10)
    assert single == pytest.approx(eps["S"], abs=1e-10)


def test_epsilon_is_invariant_to_rigid_motion_and_scales_with_force(rng):
    """Exact cones: a linearised cone's edges depend on the frame, the circular cone does not."""
    contacts = force_closure_contacts(rng, 4, torque_scale=0.05)
    rotation = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    rotation *= np.sign(np.linalg.det(rotation))
    moved = contacts.transformed(rotation, np.array([0.3, -1.0, 2.0]))
    scaled = contacts.with_force_limits(contacts.force_limits * 3.5)
    for kind in "SF":
        base = epsilon_incremental(GraspWrenchSpace(contacts, kind, None), tolerance=1e-8).value
        assert epsilon_incremental(GraspWrenchSpace(moved, kind, None), tolerance=1e-8).value \
            == pytest.approx(base, abs=1e-6)
        assert epsilon_incremental(GraspWrenchSpace(scaled, kind, None), tolerance=1e-8).value \
            == pytest.approx(3.5 * base, abs=1e-6)
        linear = epsilon_incremental(GraspWrenchSpace(contacts, kind, 8)).value
        assert epsilon_incremental(GraspWrenchSpace(scaled, kind, 8)).value == pytest.approx(3.5 * linear, abs=1e-9)


def test_degenerate_grasps_have_no_force_closure():
    one = ContactSet.create([[0, 0, -0.05]], [[0, 0, 1]], 0.5)
    for kind in "SFU":
        assert epsilon_incremental(GraspWrenchSpace(one, kind, 8)).value == 0.0
        assert epsilon_incremental(GraspWrenchSpace(one, kind, None)).value == 0.0
    # Two opposed hard fingers cannot resist a torque about the line through them ...
    pinch = ContactSet.create([[-0.05, 0, 0], [0.05, 0, 0]], [[1, 0, 0], [-1, 0, 0]], 0.5)
    assert epsilon_incremental(GraspWrenchSpace(pinch, "F", 8)).value == 0.0
    # ... two soft fingers can (torsional friction about their normals).
    soft = ContactSet.create([[-0.05, 0, 0], [0.05, 0, 0]], [[1, 0, 0], [-1, 0, 0]], 0.5, torsional_friction=0.01)
    assert epsilon_incremental(GraspWrenchSpace(soft, "F", 8)).value > 0.0


def test_exact_cones_are_bracketed_by_fine_linearisations(rng):
    contacts = force_closure_contacts(rng, 4)
    exact = epsilon_incremental(GraspWrenchSpace(contacts, "S", None), tolerance=1e-7).value
    coarse = epsilon_incremental(GraspWrenchSpace(contacts, "S", 8)).value
    fine = epsilon_incremental(GraspWrenchSpace(contacts, "S", 64)).value
    assert coarse <= fine <= exact + 1e-6
    # the inscribed 64-gon reaches cos(pi / 64) of the circle: the gap is at most that share
    assert exact * np.cos(np.pi / 64) <= fine + 1e-6


def test_hull_volume_of_a_cube_and_point_set_epsilon():
    corners = np.array(np.meshgrid(*[[-1.0, 1.0]] * 6, indexing="ij")).reshape(6, -1).T
    assert hull_volume(corners) == pytest.approx(2.0**6)
    assert epsilon_incremental(PointSet(corners)).value == pytest.approx(1.0)
    assert epsilon_qhull(corners) == pytest.approx(1.0)


def test_hull_volume_with_coplanar_points_and_box_face_wrenches():
    """Q_C2's volume against an exact one, a 6D cross-polytope (volume 2^6 / 6!) with points
    on its facets, and against qhull called directly on the unit-force GWS of contacts on two
    parallel faces of a box (many coplanar wrenches)."""
    from itertools import combinations
    from math import factorial

    from scipy.spatial import ConvexHull

    from bimanual.grasp.contacts import ContactSet
    from bimanual.grasp.metrics import unit_force_contacts
    from bimanual.grasp.wrench_space import contact_wrench_generators

    axes = np.vstack([np.eye(6), -np.eye(6)])
    on_facets = np.array([(axes[i] + axes[j]) / 2 for i, j in combinations(range(12), 2) if abs(i - j) != 6])
    assert hull_volume(np.vstack([axes, on_facets, np.zeros((1, 6))])) == pytest.approx(2.0**6 / factorial(6),
                                                                                    rel=1e-12)
    rng = np.random.default_rng(4)
    for _ in range(10):
        positions = np.column_stack([np.repeat([0.03, -0.03], 3), rng.uniform(-0.05, 0.05, (6, 2))])
        normals = np.repeat([[-1.0, 0, 0], [1.0, 0, 0]], 3, axis=0)
        contacts = ContactSet.create(positions, normals, 0.5, torque_scale=0.1)
        points = np.vstack([contact_wrench_generators(unit_force_contacts(contacts), 8).reshape(-1, 6),
                            np.zeros((1, 6))])
        assert hull_volume(points) == pytest.approx(ConvexHull(points).volume, rel=1e-9)


contact_counts = st.integers(min_value=2, max_value=5)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), count=contact_counts, friction=st.floats(0.2, 1.0))
def test_property_incremental_epsilon_equals_qhull_and_respects_the_ordering(seed, count, friction):
    """Force limits of 0.5 to 20 N: one contact may dominate every support direction."""
    rng = np.random.default_rng(seed)
    contacts = random_contacts(rng, count, friction, actuators=rng.integers(0, 2, count),
                               force_limits=rng.uniform(0.5, 20.0, count))
    space_s = GraspWrenchSpace(contacts, "S", 6)
    eps_s = epsilon_incremental(space_s).value
    assert eps_s == pytest.approx(epsilon_qhull(space_s.explicit_points()), abs=1e-9)
    eps_u = epsilon_incremental(GraspWrenchSpace(contacts, "U", 6)).value
    eps_f = epsilon_incremental(GraspWrenchSpace(contacts, "F", 6)).value
    assert eps_s <= eps_u + 1e-9 and eps_u <= eps_f + 1e-9
    assert (eps_s > 0) == (eps_f > 0)


def test_qhull_facets_bound_the_explicit_points(rng):
    """A sanity check of the reference itself: every point lies inside its hull's facets."""
    contacts = random_contacts(rng, 3)
    points = GraspWrenchSpace(contacts, "F", 4).explicit_points()
    hull = ConvexHull(points)
    assert np.all(points @ hull.equations[:, :-1].T + hull.equations[:, -1] <= 1e-9)


def test_regression_nearly_degenerate_jaw_contacts_do_not_end_the_process():
    """These contacts once made scipy's incremental qhull call exit(5) inside the build workers."""
    import json
    from pathlib import Path

    data = json.loads((Path(__file__).parent / "data" / "qhull_exit_contacts.json").read_text())
    contacts = ContactSet.create(data["positions"], data["normals"], data["friction"],
                                 center_of_mass=data["center_of_mass"], torque_scale=data["torque_scale"])
    space = GraspWrenchSpace(contacts, "S", 8)
    assert epsilon_incremental(space).value == pytest.approx(epsilon_qhull(space.explicit_points()), abs=1e-9)


def _box_object_wrenches(rng, count: int) -> np.ndarray:
    """The OWS wrenches of points on a box's faces: many share a facet (flat ridges)."""
    import trimesh

    from bimanual.grasp.ows import object_wrenches

    box = trimesh.creation.box((0.2, 0.1, 0.05))
    points, faces = trimesh.sample.sample_surface(box, count, seed=int(rng.integers(1 << 31)))
    return object_wrenches(points, box.face_normals[faces], np.zeros(3), 0.12, friction=0.5, edges=8).reshape(-1, 6)


@pytest.mark.parametrize("seed,kind", [(0, "cones"), (1, "cones"), (2, "box"), (3, "box")])
def test_a_hull_grown_point_by_point_has_the_facets_of_qhull(seed, kind):
    """Beneath-beyond growth of the inner hull against one qhull call on the same points.

    The input is friction-cone wrenches (each contact's eight edges lie in one 2-flat), the
    degenerate structure of every OWS and GWS, random contacts or points on a box's faces
    (coplanar contacts: qhull's triangulation then holds flat ridges)."""
    from bimanual.grasp.epsilon import _InnerHull

    rng = np.random.default_rng(seed)
    points = GraspWrenchSpace(random_contacts(rng, 40), "S", 8).generators.reshape(-1, 6) if kind == "cones" \
        else _box_object_wrenches(rng, 60)
    order = rng.permutation(len(points))
    hull = _InnerHull(points[order[:30]])
    for index in order[30:]:
        hull.add(points[index][None])
    reference = ConvexHull(points)
    # every vertex of qhull's hull is one of ours or on one of our facets (a point within
    # rounding of a facet is not inserted; ours may keep points that later became coplanar)
    ours = {tuple(v) for v in np.round(hull.vertices, 12)}
    for vertex in points[reference.vertices]:
        heights = hull.equations[:, :-1] @ vertex + hull.equations[:, -1]
        assert tuple(np.round(vertex, 12)) in ours or np.max(heights) >= -1e-9
    # every point beneath every kept facet, and the weakest facet the same
    assert np.all(points @ hull.equations[:, :-1].T + hull.equations[:, -1] <= 1e-9)
    assert np.min(-hull.equations[:, -1]) == pytest.approx(np.min(-reference.equations[:, -1]), abs=1e-12)
    # the facets cover the boundary: each ridge is held by exactly two of them
    assert hull._alive_count == len(hull.facets)
    ridges = np.sort(np.vstack([np.delete(hull.facets, k, axis=1) for k in range(6)]), axis=1)
    assert set(np.unique(ridges, axis=0, return_counts=True)[1]) == {2}


@pytest.mark.parametrize("base", [50, 10**6])
def test_ridge_counting_of_the_hull_kernels_against_numpy(base):
    """The inner hull's ridge bookkeeping (exact keys when base^k fits in 62 bits, ranks from a
    sort per column otherwise): each row's count at its first occurrence, 0 at its repeats,
    and keys ordered as the rows with the last column first, against numpy's unique."""
    from bimanual.grasp.hull_kernels import _multiplicity

    rng = np.random.default_rng(base)
    rows = np.sort(rng.integers(0, base, (300, 5)), axis=1)
    rows = np.vstack([rows, rows[rng.integers(0, 300, 200)]])[rng.permutation(500)]
    keys, counts = _multiplicity(rows, base)
    unique, first, expected = np.unique(rows[:, ::-1], axis=0, return_index=True, return_counts=True)
    assert counts.sum() == len(rows) and np.count_nonzero(counts) == len(unique)
    np.testing.assert_array_equal(counts[first], expected)
    np.testing.assert_array_equal(np.argsort(keys[first]), np.arange(len(unique)))   # the lexicographic order
    for k in range(len(rows)):
        assert (keys == keys[k]).sum() == np.all(rows == rows[k], axis=1).sum()
