"""How a closed grasp is evaluated, against independent computations: the hand Jacobian in
the object frame (finite differences of pinocchio's kinematics), Q_D2 under a change of the
object frame, passive contacts, approach rays along the surface normal, Area_max, Q_C3."""

import numpy as np
import pinocchio as pin
import pytest

from bimanual.errors import InvalidInputError
from bimanual.geometry.objects import catalogue_object
from bimanual.grasp.contacts import ContactSet
from bimanual.grasp.metrics import polygon_area, grasp_polygon, q_d2
from bimanual.kinematics.hands import hand_model
from bimanual.synthesis.approach import ApproachParameters, HypothesisSet
from bimanual.synthesis.closure import ClosureResult, HandContact, close_hand
from bimanual.synthesis.grasps import contact_force_limits, evaluate_grasp, open_hand_area, weight_wrench
from conftest import panda_side_squeeze


@pytest.fixture(scope="module")
def allegro_grasp():
    """A force-closure Allegro grasp with three fingers or more on the 464 g cylinder."""
    hand, target = hand_model("allegro_right"), catalogue_object("cylinder_464g")
    body = target.collision_body()
    hypotheses = HypothesisSet(target.mesh, hand.spec, ApproachParameters(alphas=(0.0,)), seed=3)
    for index in range(len(hypotheses)):
        hypothesis = hypotheses[index]
        closure = close_hand(hand, target, body, hypothesis.object_T_hand, hand.preshape(hypothesis.preshape))
        if len({c.finger for c in closure.contacts if c.finger is not None}) >= 3:
            grasp = evaluate_grasp(hand, target, hypothesis, closure, open_hand_area(hand))
            if grasp is not None and grasp.force_closure:
                return hand, target, hypothesis, closure, grasp
    pytest.fail("no three-finger force-closure grasp found")


def contact_points_by_finite_differences(hand, q, object_T_hand, contacts, step=1e-6):
    """J (k, 3, nv) of the contact points, fixed to their links, in the object frame, by
    central differences of pinocchio's forward kinematics."""
    model, data = hand.model, hand.model.createData()

    def object_points(configuration, anchors=None):
        pin.forwardKinematics(model, data, configuration)
        pin.updateFramePlacements(model, data)
        object_T_world = object_T_hand @ np.linalg.inv(data.oMf[hand.root_frame_id].homogeneous)
        if anchors is None:       # each contact point in its joint's frame
            world = [np.linalg.inv(object_T_world) @ np.r_[c.position, 1.0] for c in contacts]
            return [np.linalg.inv(data.oMi[c.joint_id].homogeneous) @ w for c, w in zip(contacts, world)]
        return np.array([(object_T_world @ data.oMi[c.joint_id].homogeneous @ a)[:3]
                         for c, a in zip(contacts, anchors)])

    anchors = object_points(q)
    jacobian = np.zeros((len(contacts), 3, model.nv))
    for v in range(model.nv):
        tangent = np.zeros(model.nv)
        tangent[v] = step
        ahead = object_points(pin.integrate(model, q, tangent), anchors)
        behind = object_points(pin.integrate(model, q, -tangent), anchors)
        jacobian[:, :, v] = (ahead - behind) / (2 * step)
    palm = np.array([c.finger is None for c in contacts])
    jacobian[palm] = 0.0
    return jacobian


def test_q_d2_uses_the_hand_jacobian_in_the_object_frame(allegro_grasp):
    """Q_D2 (a point-contact metric: one contact per touching link) from the contacts'
    Jacobian by finite differences of pinocchio's kinematics."""
    hand, target, hypothesis, closure, grasp = allegro_grasp
    q = hand.configuration(closure.joints)
    points = grasp.point_contacts
    assert len(points) == len({c.link for c in closure.contacts})
    jacobian = contact_force_limits(hand, q, hypothesis.object_T_hand, points, target.friction).jacobian
    reference = contact_points_by_finite_differences(hand, q, hypothesis.object_T_hand, points)
    np.testing.assert_allclose(jacobian, reference.reshape(jacobian.shape), atol=1e-7)
    contact_set = ContactSet.create([c.position for c in points], [c.normal for c in points],
                                    target.friction, center_of_mass=target.center_of_mass, torque_scale=target.radius)
    assert grasp.metrics["Q_D2"] == pytest.approx(q_d2(contact_set, reference.reshape(jacobian.shape)), rel=1e-6)


def test_q_d2_does_not_change_with_the_object_frame(allegro_grasp):
    hand, target, hypothesis, closure, grasp = allegro_grasp
    q = hand.configuration(closure.joints)
    rotation = pin.exp3(np.array([0.7, -1.1, 0.4]))
    moved_T_object = np.eye(4)
    moved_T_object[:3, :3], moved_T_object[:3, 3] = rotation, [0.3, -0.2, 0.5]
    moved = [HandContact(rotation @ c.position + moved_T_object[:3, 3], rotation @ c.normal, c.link, c.finger,
                         c.joint_id) for c in grasp.point_contacts]
    jacobian = contact_force_limits(hand, q, moved_T_object @ hypothesis.object_T_hand, moved, target.friction).jacobian
    contact_set = ContactSet.create([c.position for c in moved], [c.normal for c in moved], target.friction,
                                    center_of_mass=rotation @ target.center_of_mass + moved_T_object[:3, 3],
                                    torque_scale=target.radius)
    assert q_d2(contact_set, jacobian) == pytest.approx(grasp.metrics["Q_D2"], rel=1e-9)
    # with the Jacobian left in the hand frame (the old mistake) the value would differ
    in_object = contact_force_limits(hand, q, hypothesis.object_T_hand, grasp.point_contacts, target.friction).jacobian
    hand_R_object = hypothesis.object_T_hand[:3, :3].T
    in_hand = np.einsum("ij,kjq->kiq", hand_R_object, in_object.reshape(len(grasp.point_contacts), 3, -1))
    assert q_d2(contact_set, in_hand.reshape(jacobian.shape)) != pytest.approx(grasp.metrics["Q_D2"], rel=1e-3)


def test_a_palm_contact_carries_no_actuated_force(allegro_grasp):
    hand, target, hypothesis, closure, grasp = allegro_grasp
    palm_point = hypothesis.object_T_hand[:3, 3]
    closest, _, triangle = target.mesh.nearest.on_surface(palm_point[None])
    palm = HandContact(closest[0], -target.mesh.face_normals[triangle[0]], "palm_link", None, 0)
    with_palm = evaluate_grasp(hand, target, hypothesis,
                               ClosureResult(closure.joints, [*closure.contacts, palm],
                                             link_contacts=[*closure.link_contacts, palm]),
                               open_hand_area(hand))
    assert with_palm.passive[-1] and with_palm.force_limits[-1] == 0.0
    assert not with_palm.passive[:-1].any()
    np.testing.assert_allclose(with_palm.force_limits[:-1], grasp.force_limits)
    for kind in "FU":          # the wrench spaces in newtons are those of the fingers alone
        assert with_palm.metrics[f"epsilon_{kind}_N"] == pytest.approx(grasp.metrics[f"epsilon_{kind}_N"], rel=1e-9)
    # the unit-force metrics still see the palm's contact (a geometric constraint)
    assert with_palm.metrics["Q_C1"] != pytest.approx(grasp.metrics["Q_C1"], rel=1e-6)


def test_a_jaw_pressed_along_its_own_surface_is_passive():
    """Panda jaws slide along their y axis: a contact whose normal is across it loads no joint."""
    hand, target, object_T_hand, grasp = panda_side_squeeze()
    jaw = next(i for i, c in enumerate(grasp.contacts) if c.finger is not None)
    sideways = grasp.contacts[jaw]
    across = HandContact(sideways.position, object_T_hand[:3, 2], sideways.link, sideways.finger, sideways.joint_id)
    q = hand.configuration(grasp.joints)
    allowed = contact_force_limits(hand, q, object_T_hand, [*grasp.contacts, across], target.friction)
    limits, passive = allowed.limits, allowed.passive
    assert passive[-1] and limits[-1] == 0.0 and not passive[:-1][[c.finger is not None for c in grasp.contacts]].any()


def test_approach_rays_at_alpha_zero_follow_the_surface_normal():
    hand, target = hand_model("allegro_right"), catalogue_object("cylinder_464g")
    hypotheses = HypothesisSet(target.mesh, hand.spec, ApproachParameters(alphas=(0.0,), rolls=(0.0,),
                                                                          standoffs=(0.01,)), seed=0)
    axes, points = [], []
    for index in range(len(hypotheses)):
        hypothesis = hypotheses[index]
        axes.append(hypothesis.object_T_hand[:3, :3] @ hand.spec.approach_axis)
        points.append(hypotheses.rays[hypothesis.ray].point)
    closest, _, triangles = target.mesh.nearest.on_surface(np.array(points))
    normals = -target.mesh.face_normals[triangles]
    angles = np.arccos(np.clip(np.einsum("ij,ij->i", np.array(axes), normals), -1, 1))
    facet = 2 * np.pi / 48                        # the cylinder's side: 48 facets
    assert np.all(angles <= facet + 1e-6)         # a ray on an edge may take either facet's normal
    assert np.mean(angles < 1e-6) > 0.9
    side = np.abs(np.array(points)[:, 2]) < 0.09  # on the side the normal is (nearly) radial, not a box axis
    radial = -np.array(points)[side] * [1, 1, 0]
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    assert np.all(np.einsum("ij,ij->i", np.array(axes)[side], radial) > np.cos(facet / 2 + 1e-3))


def test_uniform_alpha_sampling_tilts_each_ray_by_its_own_angle_over_the_range():
    """alpha_sampling="uniform" (the paper's variable angle, alpha in (0, pi/3]): each
    hypothesis' approach axis makes with its ray's direction the alpha it records, by arccos;
    the tilted ones spread over the whole range (every sixth of it holds some); the same seed
    draws the same angles; the grid's tilts stay 0, pi/6 and pi/3."""
    hand, target = hand_model("panda_gripper"), catalogue_object("cookie_box")
    drawn = ApproachParameters(alpha_sampling="uniform")
    hypotheses = HypothesisSet(target.mesh, hand.spec, drawn, seed=3)
    sample = [hypotheses[i] for i in range(0, len(hypotheses), 11)]
    axes = np.array([h.object_T_hand[:3, :3] @ hand.spec.approach_axis for h in sample])
    rays = np.array([hypotheses.rays[h.ray].direction for h in sample])
    angles = np.arccos(np.clip(np.einsum("ij,ij->i", axes, rays), -1, 1))
    alphas = np.array([h.alpha for h in sample])
    np.testing.assert_allclose(angles, alphas, atol=1e-7)
    tilted = alphas[alphas > 0]
    assert tilted.max() <= np.pi / 3 + 1e-12 and np.all(np.histogram(tilted, bins=6, range=(0, np.pi / 3))[0] > 0)
    again = HypothesisSet(target.mesh, hand.spec, drawn, seed=3)
    assert [again[i].alpha for i in range(0, len(again), 11)] == list(alphas)
    grid = HypothesisSet(target.mesh, hand.spec, ApproachParameters(), seed=3)
    assert {round(grid[i].alpha, 9) for i in range(0, len(grid), 11)} == {0.0, round(np.pi / 6, 9), round(np.pi / 3, 9)}
    with pytest.raises(InvalidInputError, match="alpha sampling"):
        ApproachParameters(alpha_sampling="gaussian")


def test_area_max_is_the_largest_open_hand_polygon():
    """Brute force: no other abduction posture of the flat hand spans a larger polygon, and the
    'wide' preshape's is no larger either."""
    hand = hand_model("allegro_right")
    area_max = open_hand_area(hand)
    rng = np.random.default_rng(0)
    order = [next(i for i, f in enumerate(hand.spec.fingers) if f.name == n) for n in hand.spec.polygon_fingers]
    order += [i for i in range(len(hand.spec.fingers)) if i not in order]
    flat = {j: float(np.clip(0.0, hand.lower[j], hand.upper[j])) for j in hand.spec.joints}
    areas = []
    for _ in range(60):
        posture = {**flat, **{j: rng.uniform(hand.lower[j], hand.upper[j]) for j in hand.spec.abduction_joints}}
        poses = hand.geometry_poses(hand.configuration(posture))
        tips = {g.finger: p[:3, 3] for g, p in zip(hand.geometries, poses) if g.finger is not None}
        areas.append(polygon_area(grasp_polygon(np.array([tips[i] for i in order]))))
    assert max(areas) <= area_max + 1e-12 and max(areas) > 0.3 * area_max
    assert open_hand_area(hand_model("panda_gripper")) is None


def test_q_c3_of_a_side_squeeze_is_friction_carrying_the_weight():
    """Panda jaws squeeze the 193 g cylinder's vertical side: the least total normal force that
    holds its weight is m g / mu with exact cones, at most 1 / cos(pi / 8) more with 8 edges."""
    hand, target, object_T_hand, grasp = panda_side_squeeze()
    normals = np.array([c.normal for c in grasp.contacts])
    assert np.abs(normals[:, 2]).max() < 1e-9                      # horizontal pushes only
    least = 9.80665 * target.mass / target.friction
    assert weight_wrench(target.mass)[2] == pytest.approx(-9.80665 * target.mass)
    assert least - 1e-9 <= 1.0 / grasp.metrics["Q_C3"] <= least / np.cos(np.pi / 8) + 1e-9
    assert "Q_B3" not in grasp.metrics and "Q_B2" not in grasp.metrics     # a two-finger gripper


def test_point_contact_metrics_see_one_contact_per_link_whatever_its_patch_samples(allegro_grasp):
    """The metrics defined on point contacts (Q_A1..Q_D2) take one contact per touching link,
    its patch's resultant. Refining every patch within itself (the object's surface samples
    plus, for each sample of a patch, the midpoint to its nearest neighbour in the patch, on
    the surface) leaves those metrics within 1 %; the patch's contacts change. Taken as
    contacts of their own, the patches' samples inflate Q_A2 with their count."""
    import copy

    from bimanual.grasp.metrics import contact_set_metrics
    from bimanual.grasp.normalization import TABLE_7
    from bimanual.synthesis.closure import _contacts, patch_samples

    hand, target, hypothesis, closure, grasp = allegro_grasp
    assert [c.link for c in grasp.point_contacts] == list(dict.fromkeys(c.link for c in closure.contacts))
    samples, inward = target.contact_samples()
    body = target.collision_body()
    hand.place(hypothesis.object_T_hand, hand.configuration(closure.joints))
    added = []
    for geometry, pose in zip(hand.geometries, hand.placed_poses):
        patch = samples[patch_samples(geometry, pose, target, 1e-3)]
        if len(patch) >= 2:
            gaps = np.linalg.norm(patch[:, None] - patch[None], axis=2) + np.eye(len(patch)) * 1e9
            added.append((patch + patch[gaps.argmin(axis=1)]) / 2)
    assert added, "no patch has two samples"
    middles, _, triangles = target.mesh.nearest.on_surface(np.concatenate(added))
    refined = copy.copy(target)
    refined._contact_samples = (np.concatenate([samples, middles]),
                                np.concatenate([inward, -target.mesh.face_normals[triangles]]))
    refined._contact_sample_tree = None
    contacts, links = _contacts(hand, refined, body, 1e-3)
    assert len(contacts) >= len(closure.contacts) and [c.link for c in links] == [c.link for c in grasp.point_contacts]
    again = evaluate_grasp(hand, refined, hypothesis, ClosureResult(closure.joints, contacts, link_contacts=links),
                           open_hand_area(hand))
    for name in TABLE_7:
        if name in grasp.metrics:
            assert again.metrics[name] == pytest.approx(grasp.metrics[name], rel=1e-2), name
    # the patches' samples as contacts of their own, as before: Q_A2 grows with their count
    patch_set = ContactSet.create([c.position for c in closure.contacts], [c.normal for c in closure.contacts],
                                  target.friction, center_of_mass=target.center_of_mass, torque_scale=target.radius)
    assert len(closure.contacts) > len(grasp.point_contacts)
    assert contact_set_metrics(patch_set)["Q_A2"] > 1.5 * grasp.metrics["Q_A2"]


def test_q_b1_and_q_c1_take_the_bounding_box_corner_distance(allegro_grasp):
    """The characterisation paper's distance_max (A.0.4), the largest distance from the
    centre of mass to a corner of the bounding box, normalises Q_B1 and is the rho of Q_C1: on
    the 50 mm x 200 mm cylinder it is sqrt(2 r^2 + (h / 2)^2), not the radius."""
    from bimanual.grasp.metrics import unit_epsilon_s

    hand, target, hypothesis, closure, grasp = allegro_grasp
    assert target.corner_distance == pytest.approx(np.sqrt(2 * 0.025**2 + 0.1**2), rel=1e-6)
    assert target.corner_distance > target.radius * 1.02          # the radius: sqrt(r^2 + (h / 2)^2)
    positions = np.array([c.position for c in grasp.point_contacts])
    centroid_gap = np.linalg.norm(positions.mean(axis=0) - target.center_of_mass)
    assert grasp.metrics["Q_B1"] == pytest.approx(1 - centroid_gap / target.corner_distance, rel=1e-9)
    points = ContactSet.create(positions, [c.normal for c in grasp.point_contacts], target.friction,
                               center_of_mass=target.center_of_mass, torque_scale=target.corner_distance)
    assert grasp.metrics["Q_C1"] == pytest.approx(unit_epsilon_s(points, 8) / np.sqrt(2), rel=1e-9)
