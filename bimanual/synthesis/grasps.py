"""Unimanual grasps: close a hypothesis, then evaluate its contacts (seed 001 sections 3.4-3.5,
seed 003 III-B for the realizable forces and the actuation matrix)."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from bimanual.grasp.contacts import ContactSet
from bimanual.grasp.epsilon import epsilon_incremental
from bimanual.grasp.metrics import (STANDARD_GRAVITY, contact_set_metrics, grasp_polygon, polygon_area, q_b2, q_c3,
                                    q_d1, q_d2, unit_epsilon_s)
from bimanual.grasp.realizable import motor_normal_force, realizable_normal_forces
from bimanual.grasp.wrench_space import GraspWrenchSpace
from bimanual.synthesis.approach import Hypothesis
from bimanual.synthesis.closure import HandContact, close_hand

CONE_EDGES = 8


@dataclass
class Grasp:
    """A closed grasp: hypothesis, hand pose, joints, contacts (object frame), force limits (N,
    normal force; 0 for a passive contact), which contacts are passive, force closure, and the
    metrics (seed 001's Q_*, Q_C3 against the object's weight, and epsilon_F_N / epsilon_U_N
    with realizable forces in newtons)."""

    hypothesis: Hypothesis
    object_T_hand: np.ndarray
    joints: dict[str, float]
    contacts: list[HandContact]
    force_limits: np.ndarray
    actuators: np.ndarray
    force_closure: bool
    passive: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    metrics: dict[str, float] = field(default_factory=dict)


def contact_actuators(hand, contacts: list[HandContact]) -> np.ndarray:
    """Actuator label of each contact: the actuator of the joint moving its link; palm
    contacts (rigid, no joint of the hand) share one extra label."""
    owner = hand.spec.actuator_of_joint()
    names = {joint_id: name for name, joint_id in hand.joint_ids.items()}
    palm = len(hand.spec.actuators)
    return np.array([owner.get(names.get(c.joint_id, ""), palm) if c.finger is not None else palm
                     for c in contacts], dtype=int)


UNLOADED_TORQUE = 1e-6
"""A contact whose unit normal push loads no joint by more than this (N m per N, or N per N
on a prismatic joint: a lever under a micrometre) is passive."""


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


def contact_force_limits(hand, q: np.ndarray, object_T_hand: np.ndarray,
                         contacts: list[HandContact]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Realizable normal forces (N) per contact, which contacts are passive, and the hand
    Jacobian J_h (3k, nv) in the object frame.

    Fingers are scaled finger by finger (their loaded contacts share the joints, seed 003
    III-B); the contacts of a coupled motor (see bimanual.kinematics.hands) are scaled
    together, by the motor's torque. A contact that no joint pushes (a palm contact, or a pad
    pressed along its own surface: its push loads no joint, or no motor) is **passive**: it can
    only react to what the other contacts push, so it gets no actuated force (limit 0) and is
    left out of the grasp wrench spaces in newtons; the unit-force metrics (force closure,
    Group C) still count it.
    """
    jacobians, normals = contact_jacobians(hand, q, object_T_hand, contacts)
    unit_torques = np.einsum("kjq,kj->kq", jacobians, normals)                # J_i^T n_i
    actuators = contact_actuators(hand, contacts)
    couplings = {a: hand.coupling_vector(a) for a in set(actuators) if a < len(hand.spec.actuators)}
    # a group shares one budget: a motor's contacts, or else a finger's
    groups = np.array([f"motor {a}" if couplings.get(a) is not None else f"finger {c.finger}"
                       for a, c in zip(actuators, contacts)])
    loads = np.array([_load(t, couplings.get(a)) for a, t in zip(actuators, unit_torques)])
    passive = np.array([c.finger is None for c in contacts]) | (loads <= UNLOADED_TORQUE)
    limits = np.zeros(len(contacts))
    torque_limits = hand.torque_limit_vector()
    for group in set(groups[~passive]):
        members = (groups == group) & ~passive
        motor = couplings.get(int(actuators[members][0]))
        total = unit_torques[members].sum(axis=0)
        if _load(total, motor) <= UNLOADED_TORQUE:
            passive |= members       # the group's pushes cancel on every joint (or on the motor)
            continue
        limits[members] = motor_normal_force(normals[members], jacobians[members], *motor) if motor is not None \
            else realizable_normal_forces(normals[members], jacobians[members], torque_limits,
                                          fingers=np.zeros(int(members.sum())))
    return limits, passive, jacobians.reshape(-1, hand.model.nv)


def _load(torques: np.ndarray, motor) -> float:
    """How much joint torques (nv,) load their motor ((coupling, limit) or None): |c . tau|, or
    without a motor the most loaded joint's |tau_q|."""
    return abs(float(motor[0] @ torques)) if motor is not None else float(np.abs(torques).max())


def finger_points(hand, contacts: list[HandContact]) -> np.ndarray:
    """One point per touching finger for the grasp polygon (seed 001 eq. 8): the mean of the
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
    """Area_max of Q_B2 (seed 001, A.0.5): the polygon of the fingertips with the hand open in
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
    limits, passive, hand_jacobian = contact_force_limits(hand, q, hypothesis.object_T_hand, contacts)
    if passive.all():
        return None              # only the palm and unloaded pads touch: not a grasp the hand applies
    actuators = contact_actuators(hand, contacts)
    # every contact, for the geometric and unit-force metrics (a passive one's limit is a
    # placeholder: only ``actuated`` below, the wrench spaces in newtons, uses the limits)
    contact_set = ContactSet.create(np.array([c.position for c in contacts]), np.array([c.normal for c in contacts]),
                                    target.friction, force_limits=np.where(passive, 1.0, limits),
                                    actuators=actuators, center_of_mass=target.center_of_mass,
                                    torque_scale=target.radius, links=[c.link for c in contacts])
    epsilon_s = unit_epsilon_s(contact_set, CONE_EDGES)
    grasp = Grasp(hypothesis, hypothesis.object_T_hand, closure.joints, contacts, limits, actuators, epsilon_s > 0,
                  passive)
    if not grasp.force_closure:
        return grasp
    points = finger_points(hand, contacts)
    metrics = contact_set_metrics(contact_set, CONE_EDGES, volume_max=hand.spec.volume_max,
                                  distance_max=target.radius, epsilon_s=epsilon_s, finger_points=points,
                                  fingers=len(hand.spec.fingers))
    if area_max:
        metrics["Q_B2"] = q_b2(points, area_max)
    metrics["Q_C3"] = q_c3(contact_set, weight_wrench(target.mass), CONE_EDGES)
    reference = hand.preshape(hand.spec.reference_posture)
    names = list(hand.spec.joints)
    metrics["Q_D1"] = q_d1([closure.joints[n] for n in names], [reference[n] for n in names],
                           [hand.lower[n] for n in names], [hand.upper[n] for n in names])
    metrics["Q_D2"] = q_d2(contact_set, hand_jacobian)
    actuated = contact_set.subset(~passive)
    epsilon_u = epsilon_incremental(GraspWrenchSpace(actuated, "U", CONE_EDGES))
    # GWS_U lies in GWS_F. Under one actuator its vertices are single cone edges, and starting
    # GWS_F's hull with them halves its growth (a parallel jaw: 28 -> 15 ms; with several
    # actuators it costs more than it saves, bench_synthesis)
    start = epsilon_u.vertices if actuated.actuation_matrix.shape[0] == 1 else None
    metrics["epsilon_F_N"] = epsilon_incremental(GraspWrenchSpace(actuated, "F", CONE_EDGES), start=start).value
    metrics["epsilon_U_N"] = epsilon_u.value
    grasp.metrics = metrics
    return grasp


def synthesize(hand, target, target_body, hypothesis: Hypothesis, area_max: float | None = None) -> Grasp | None:
    """Close and evaluate one hypothesis."""
    closure = close_hand(hand, target, target_body, hypothesis.object_T_hand, hand.preshape(hypothesis.preshape))
    return evaluate_grasp(hand, target, hypothesis, closure, area_max)
