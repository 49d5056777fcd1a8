"""Unimanual grasps: close a hypothesis, then evaluate its contacts (the characterisation paper sections 3.4-3.5,
Sundaram et al. III-B for the realizable forces and the actuation matrix)."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from bimanual.defaults import CONE_EDGES
from bimanual.grasp.contacts import ContactSet
from bimanual.grasp.epsilon import epsilon_incremental
from bimanual.grasp.metrics import (STANDARD_GRAVITY, contact_set_metrics, grasp_polygon, polygon_area, q_b2, q_c3,
                                    q_d1, q_d2, unit_epsilon_s)
from bimanual.grasp.realizable import (UNLOADED, budget_groups, cone_loads, edge_normal_force_limits,
                                       realizable_normal_forces)
from bimanual.grasp.wrench_space import GraspWrenchSpace
from bimanual.synthesis.approach import Hypothesis
from bimanual.synthesis.closure import HandContact, close_hand



@dataclass
class Grasp:
    """A closed grasp: hypothesis, hand pose, joints, contacts (object frame: a touching link's
    patch samples), force limits (N, normal force; 0 for a passive contact), which contacts
    are passive, force closure (of the patches), the metrics: the characterisation paper's
    Q_A1..Q_D2 on the ``point_contacts`` (one per touching link); on the patches León et al.'s
    Q_C3 against the object's weight (soft fingers: a patch resists torsion) and epsilon_F_N /
    epsilon_U_N with realizable forces in newtons."""

    hypothesis: Hypothesis
    object_T_hand: np.ndarray
    joints: dict[str, float]
    contacts: list[HandContact]
    force_limits: np.ndarray
    actuators: np.ndarray
    force_closure: bool
    passive: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    metrics: dict[str, float] = field(default_factory=dict)
    edge_limits: np.ndarray | None = None     # (k, CONE_EDGES) N per cone edge (1: passive)
    point_contacts: list[HandContact] = field(default_factory=list)   # one per touching link


UNLOADED_TORQUE = UNLOADED
"""A contact whose unit normal push loads no joint or motor by more than this is passive."""


def contact_jacobians(hand, q: np.ndarray, object_T_hand: np.ndarray,
                      contacts: list[HandContact]) -> tuple[np.ndarray, np.ndarray]:
    """Translational Jacobians (k, 3, nv) of the contact points and the inward normals (k, 3),
    both in the **object** frame (a palm contact, moved by no hand joint, has a zero Jacobian)."""
    hand_T_object = np.linalg.inv(object_T_hand)
    object_R_hand = object_T_hand[:3, :3]
    jacobians = []
    for contact in contacts:
        point = hand_T_object[:3, :3] @ contact.position + hand_T_object[:3, 3]
        in_hand = hand.point_jacobian(q, contact.joint_id, point) if contact.finger is not None \
            else np.zeros((3, hand.model.nv))
        jacobians.append(object_R_hand @ in_hand)
    return np.array(jacobians).reshape(len(contacts), 3, hand.model.nv), np.array([c.normal for c in contacts])


@dataclass(frozen=True)
class ContactLimits:
    """What a hand's joints allow its contacts (bimanual.grasp.realizable): ``limits`` (k,) the
    realizable normal force of each contact alone, N (0 for a passive one); ``passive`` (k,)
    the contacts whose push loads no joint or motor (palm contacts, pads pressed along their
    surface: they only react, so the wrench spaces in newtons leave them out; the unit-force
    metrics still count them); ``groups`` (k,) the actuator of each contact: contacts that
    share a joint or motor share its budget (a passive contact has a group of its own); and
    ``jacobian`` J_h (3k, nv), object frame; ``edge_limits`` (k, CONE_EDGES) the normal force
    each edge of the linearised cone may take, N (1 for a passive contact: unused)."""

    limits: np.ndarray
    passive: np.ndarray
    groups: np.ndarray
    jacobian: np.ndarray
    edge_limits: np.ndarray


def contact_force_limits(hand, q: np.ndarray, object_T_hand: np.ndarray, contacts: list[HandContact],
                         friction: float) -> ContactLimits:
    """The realizable forces, passive contacts and budget groups of a hand's contacts at joints
    q, the object's friction coefficient ``friction`` bounding the friction forces that load
    the joints too."""
    jacobians, normals = contact_jacobians(hand, q, object_T_hand, contacts)
    rows, row_limits = hand.torque_rows()
    normal_loads, cone_loads_ = cone_loads(normals, jacobians, friction, rows)
    passive = np.array([c.finger is None for c in contacts], dtype=bool) \
        | (normal_loads.max(axis=1, initial=0.0) <= UNLOADED_TORQUE)
    limits, edge_limits = np.zeros(len(contacts)), np.ones((len(contacts), CONE_EDGES))
    if (~passive).any():
        arguments = (normals[~passive], jacobians[~passive], friction, rows, row_limits)
        limits[~passive] = realizable_normal_forces(*arguments)
        edge_limits[~passive] = edge_normal_force_limits(*arguments, CONE_EDGES)
    groups = budget_groups((cone_loads_ > 0.0) & ~passive[:, None])    # any load shares the row's budget
    return ContactLimits(limits, passive, groups, jacobians.reshape(-1, hand.model.nv), edge_limits)


def finger_points(hand, contacts: list[HandContact]) -> np.ndarray:
    """One point per touching finger for the grasp polygon (the characterisation paper eq. 8): the mean of the
    contacts on the finger's most distal touching link, the hand's plane fingers first
    (``polygon_fingers`` of the spec), then the others in the spec's order; (k, 3), m."""
    points = []
    for index in hand.spec.polygon_order:
        links = hand.spec.fingers[index].links
        mine = [c for c in contacts if c.finger == index]
        if mine:
            distal = max(links.index(c.link) for c in mine)
            points.append(np.mean([c.position for c in mine if links.index(c.link) == distal], axis=0))
    return np.array(points).reshape(-1, 3)


def open_hand_area(hand) -> float | None:
    """Area_max of Q_B2 (the characterisation paper, A.0.5): the polygon of the fingertips with the hand open in
    a plane, its abduction joints at their limits (the combination of lower and upper limits
    with the largest polygon; the other joints at 0 within their limits), m^2; None for hands
    with fewer than three fingers, where the polygon has no area."""
    if len(hand.spec.fingers) < 3:
        return None
    flat = {joint: float(np.clip(0.0, hand.lower[joint], hand.upper[joint])) for joint in hand.spec.joints}
    best = 0.0
    abduction = hand.spec.abduction_joints
    for limits in itertools.product(*[(hand.lower[j], hand.upper[j]) for j in abduction]):
        poses = hand.geometry_poses(hand.configuration({**flat, **dict(zip(abduction, limits))}))
        tips = {}
        for geometry, pose in zip(hand.geometries, poses):
            if geometry.finger is not None:
                tips[geometry.finger] = pose[:3, 3]     # the last body listed is the distal one
        points = np.array([tips[i] for i in hand.spec.polygon_order if i in tips])
        best = max(best, polygon_area(grasp_polygon(points)))
    return best or None


def weight_wrench(mass: float) -> np.ndarray:
    """The object's weight as a wrench about its centre of mass, (6,) N and N m: gravity along
    -z of the object frame (the frame the database grasps are evaluated in)."""
    return np.array([0.0, 0.0, -STANDARD_GRAVITY * float(mass), 0.0, 0.0, 0.0])


def evaluate_grasp(hand, target, hypothesis: Hypothesis, closure, area_max: float | None = None) -> Grasp | None:
    """Evaluate a closed hypothesis; None when it touches the object in fewer than two places
    or no contact is pushed by a joint."""
    if closure.initial_collision or len(closure.contacts) < 2:
        return None
    contacts = closure.contacts
    q = hand.configuration(closure.joints)
    allowed = contact_force_limits(hand, q, hypothesis.object_T_hand, contacts, target.friction)
    if allowed.passive.all():
        return None              # only the palm and unloaded pads touch: not a grasp the hand applies
    limits, passive, actuators = allowed.limits, allowed.passive, allowed.groups
    # every contact, for the geometric and unit-force metrics (a passive one's limit is a
    # placeholder: only ``actuated`` below, the wrench spaces in newtons, uses the limits)
    contact_set = ContactSet.create(np.array([c.position for c in contacts]), np.array([c.normal for c in contacts]),
                                    target.friction, force_limits=np.where(passive, 1.0, limits),
                                    actuators=actuators, center_of_mass=target.center_of_mass,
                                    torque_scale=target.radius, links=[c.link for c in contacts],
                                    edge_limits=allowed.edge_limits)
    epsilon_s = unit_epsilon_s(contact_set, CONE_EDGES)
    grasp = Grasp(hypothesis, hypothesis.object_T_hand, closure.joints, contacts, limits, actuators, epsilon_s > 0,
                  passive, edge_limits=allowed.edge_limits)
    if not grasp.force_closure:
        return grasp
    # the metrics defined on point contacts (the characterisation paper's closure gives one
    # contact per touching link) see the links' patch resultants (closure.link_contact); the
    # wrench spaces in newtons below, and Q_C3, keep the patches
    points_of_links = closure.link_contacts
    if not points_of_links:
        raise ValueError("a closure's link_contacts (one per touching link) are needed for its metrics")
    jacobians, _ = contact_jacobians(hand, q, hypothesis.object_T_hand, points_of_links)
    point_set = ContactSet.create(np.array([c.position for c in points_of_links]),
                                  np.array([c.normal for c in points_of_links]), target.friction,
                                  center_of_mass=target.center_of_mass, torque_scale=target.radius,
                                  links=[c.link for c in points_of_links])
    points = finger_points(hand, points_of_links)
    # Q_B1, Q_C1 and Q_C2 take the bounding box's corner distance; G of Groups A and D the radius
    metrics = contact_set_metrics(point_set, CONE_EDGES, volume_max=hand.spec.volume_max,
                                  distance_max=target.corner_distance, finger_points=points,
                                  fingers=len(hand.spec.fingers))
    if area_max:
        metrics["Q_B2"] = q_b2(points, area_max)
    # León et al.'s Q_C3 takes soft fingers: the patches stand for a pad's torsional friction
    metrics["Q_C3"] = q_c3(contact_set, weight_wrench(target.mass), CONE_EDGES)
    # Q_D1 from the middle of each joint's range (the characterisation paper's a_i)
    names = list(hand.spec.joints)
    lower, upper = np.array([hand.lower[n] for n in names]), np.array([hand.upper[n] for n in names])
    metrics["Q_D1"] = q_d1([closure.joints[n] for n in names], (lower + upper) / 2, lower, upper)
    metrics["Q_D2"] = q_d2(point_set, jacobians.reshape(-1, hand.model.nv))
    grasp.point_contacts = points_of_links
    actuated = contact_set.subset(~passive)
    epsilon_u = epsilon_incremental(GraspWrenchSpace(actuated, "U", CONE_EDGES))
    # GWS_F in newtons with a patch as one contact: each touching link's force spreads over
    # its samples (conv of their cones), the links' sets summed. GWS_U lies in it (a group is
    # one or more links). Under one group GWS_U's vertices are single cone edges, and starting
    # GWS_F's hull with them halves its growth (with several groups it costs more than it saves)
    start = epsilon_u.vertices if actuated.actuation_matrix.shape[0] == 1 else None
    metrics["epsilon_F_N"] = epsilon_incremental(
        GraspWrenchSpace(actuated, "U", CONE_EDGES, actuation_matrix=actuated.patch_matrix), start=start).value
    metrics["epsilon_U_N"] = epsilon_u.value
    grasp.metrics = metrics
    return grasp


def synthesize(hand, target, target_body, hypothesis: Hypothesis, area_max: float | None = None) -> Grasp | None:
    """Close and evaluate one hypothesis."""
    closure = close_hand(hand, target, target_body, hypothesis.object_T_hand, hand.preshape(hypothesis.preshape))
    return evaluate_grasp(hand, target, hypothesis, closure, area_max)


def stored_contacts(hand, grasp) -> list[HandContact]:
    """The HandContacts of a stored grasp (its contacts' links give the joints that move them)."""
    joint_of_link = {geometry.link: geometry.joint_id for geometry in hand.geometries}
    return [HandContact(np.asarray(c["position"], dtype=float), np.asarray(c["normal"], dtype=float), c["link"],
                        c.get("finger"), joint_of_link.get(c["link"], 0)) for c in grasp.contacts]


def joint_limited_contacts(hand, grasp, target):
    """A stored grasp's actuated contacts with their Jacobians and the hand's torque rows, for
    the torque-limited linear program (bimanual.grasp.torque_limited)."""
    from bimanual.grasp.torque_limited import JointLimitedContacts

    contacts = stored_contacts(hand, grasp)
    active = np.array([not c.get("passive", False) for c in grasp.contacts], dtype=bool)
    object_T_hand = np.asarray(grasp.object_T_hand, dtype=float)
    jacobians, normals = contact_jacobians(hand, hand.configuration(grasp.joints), object_T_hand, contacts)
    contact_set = ContactSet.create(np.array([c.position for c in contacts])[active], normals[active],
                                    target.friction, center_of_mass=target.center_of_mass,
                                    torque_scale=target.radius)
    rows, limits = hand.torque_rows()
    return JointLimitedContacts(contact_set, jacobians[active], rows, limits)
