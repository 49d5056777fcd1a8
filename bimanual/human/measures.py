"""León et al.'s twelve measures of a human grasp (Q_A1-3, Q_B1-3, Q_C1-3, Q_D1-2, Q_E1),
normalised as the seed does, from a closed MyoHand grasp (bimanual.human.closure).

- Groups A, B, C1, C2 and D2 take the contacts as hard fingers with unit forces (the seed's
  convention for them), torques about the object's centre of mass scaled by its radius; D2's
  hand Jacobian is over the thumb's and fingers' joints (the wrist held, as for the forces).
- Q_B2 divides the grasp polygon's area by Area_max: the largest polygon of the digits' tips
  (their pads' farthest points) with the hand open flat and each abduction joint (the
  fingers' MCP and the thumb's CMC) at one of its limits, over every combination of them.
- Q_C3 and Q_E1 take the soft-finger contacts and the muscles (bimanual.human.equilibrium;
  Q_C3: 1 / the largest total normal force they apply while holding the load),
  the object's weight as the load (by default along -z of the hand model's world, the
  forearm as MyoHand stands); Q_E1N with S_max the specific tension.
- Q_D1's reference posture is the relaxed hand; the MyoHand files give none, so the middle of
  each joint's range stands in for it (labelled in the output; ``reference`` overrides it).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from bimanual.defaults import CONE_EDGES
from bimanual.errors import InvalidInputError
from bimanual.grasp.contacts import ContactSet
from bimanual.grasp.metrics import (STANDARD_GRAVITY, contact_set_metrics, grasp_polygon, polygon_area, q_b2, q_d1,
                                    q_d2)
from bimanual.human.closure import DIGITS, HumanGrasp
from bimanual.human.equilibrium import (SKIN_FRICTION, STOP_TORQUE, GraspEquations, HumanContact, fatigue_index,
                                        largest_normal_forces, least_fatigue, least_normal_forces, normalised_fatigue,
                                        stop_torque_label)
from bimanual.human.muscles import FINGERTIPS

TOUCH = 1e-4          # m: a body of the closed hand touches the object when it penetrates or is this near


def human_contacts(hand, grasp: HumanGrasp) -> list[HumanContact]:
    """The touching contacts of a grasp, one per hand body (the deepest), world frame: what is
    farther than TOUCH from the object carries nothing."""
    deepest: dict[str, tuple] = {}
    for body, position, normal, distance in grasp.contacts:
        if distance <= TOUCH and (body not in deepest or distance < deepest[body][2]):
            deepest[body] = (position, normal, distance)
    return [HumanContact(body, position, normal, float(gap)) for body, (position, normal, gap) in deepest.items()]


def object_frame_contacts(grasp: HumanGrasp, contacts: list[HumanContact], target) -> ContactSet:
    """The contacts in the object frame as hard fingers with the skin's friction, torques about
    the object's centre of mass scaled by its radius (m)."""
    object_T_world = np.linalg.inv(grasp.world_T_object)
    positions = np.array([c.position for c in contacts]) @ object_T_world[:3, :3].T + object_T_world[:3, 3]
    normals = np.array([c.normal for c in contacts]) @ object_T_world[:3, :3].T
    return ContactSet.create(positions, normals, SKIN_FRICTION, limit_kind="magnitude",
                             center_of_mass=target.center_of_mass, torque_scale=target.radius,
                             links=[c.body for c in contacts])


def equilibrium_record(hand, q: np.ndarray, contacts: list[HumanContact], forces, object_T_world: np.ndarray,
                       solution: str) -> dict:
    """What an equilibrium is made of, so that anyone can check it: each contact's force on
    the object (N, object frame), its normal part and torsional moment (N m), and gap (m);
    each muscle's tension (N) and activation (tension / F_max); each of the free joints'
    torque from the muscles (N m, R(q) F) and passive stop torque (N m)."""
    free = hand.free_joints
    torques = (hand.moment_arms(q) @ forces.tensions)[free]
    return {"solution": solution,
            "contacts": [{"body": c.body, "force_N": (object_T_world[:3, :3] @ f).tolist(),
                          "normal_force_N": float(fn), "torsion_Nm": float(t), "gap_m": c.gap}
                         for c, f, fn, t in zip(contacts, forces.forces, forces.normal_forces, forces.torsion)],
            "muscles": [{"name": name, "tension_N": float(f), "activation": float(f / f_max)}
                        for name, f, f_max in zip(hand.muscle_names, forces.tensions, hand.f_max)],
            "joints": [{"name": hand.joint_names[j], "muscle_torque_Nm": float(t), "passive_Nm": float(s)}
                       for j, t, s in zip(free, torques, forces.stop_torques)]}


ABDUCTION_JOINTS = ("cmc_abduction_r", "mcp2_abduction_r", "mcp3_abduction_r", "mcp4_abduction_r", "mcp5_abduction_r")


@lru_cache(maxsize=4)
def spread_hand_area(hand) -> float:
    """Area_max (m^2): the largest grasp polygon of the five tips (thumb, index, middle, ring
    and little projected, as Q_B2 takes them) of the hand open flat, over every combination of
    its abduction joints at their limits (once per hand)."""
    import itertools

    limits = hand.joint_limits[hand.joint_indices(ABDUCTION_JOINTS)]
    largest = 0.0
    for sides in itertools.product((0, 1), repeat=len(ABDUCTION_JOINTS)):
        q = hand.posture({name: float(limits[k, side]) for k, (name, side) in enumerate(zip(ABDUCTION_JOINTS, sides))})
        tips = np.array([hand.tip_point(q, digit) for digit in FINGERTIPS])
        largest = max(largest, polygon_area(grasp_polygon(tips)))
    return largest


def human_grasp_measures(hand, grasp: HumanGrasp, target, reference: np.ndarray | None = None,
                         gravity: np.ndarray = (0.0, 0.0, -1.0), stop_torque: float = STOP_TORQUE) -> dict:
    """The measures of a grasp of ``target`` (ObjectModel, its weight the load, along the unit
    ``gravity`` of the hand model's world), with the forces behind Q_C3 and Q_E1 (joints on a
    limit of their range take at most ``stop_torque`` N m from it); InvalidInputError when
    fewer than two bodies touch."""
    contacts = human_contacts(hand, grasp)
    if len(contacts) < 2:
        raise InvalidInputError(f"the closed hand touches the object in {len(contacts)} place(s): not a grasp")
    object_T_world = np.linalg.inv(grasp.world_T_object)
    contact_set = object_frame_contacts(grasp, contacts, target)
    positions, normals = contact_set.positions, contact_set.normals
    points = _finger_points(hand, contacts, positions)
    metrics = contact_set_metrics(contact_set, CONE_EDGES, distance_max=target.radius, finger_points=points,
                                  fingers=len(points))
    metrics["Q_B2"] = q_b2(points, spread_hand_area(hand)) if len(points) >= 3 else 0.0
    limits = hand.joint_limits
    middle = limits.mean(axis=1) if reference is None else np.asarray(reference, dtype=float)
    metrics["Q_D1"] = q_d1(grasp.q, middle, limits[:, 0], limits[:, 1])
    free = hand.free_joints                                    # the thumb's and fingers' joints
    jacobian = np.vstack([object_T_world[:3, :3] @ hand.point_jacobian(grasp.q, c.body, c.position)[0][:, free]
                          for c in contacts])
    metrics["Q_D2"] = q_d2(contact_set, jacobian)
    centre = grasp.world_T_object[:3, :3] @ target.center_of_mass + grasp.world_T_object[:3, 3]
    down = np.asarray(gravity, dtype=float) / np.linalg.norm(gravity)
    load = np.concatenate([STANDARD_GRAVITY * target.mass * down, np.zeros(3)])
    equations = GraspEquations(hand, grasp.q, contacts, centre, load, stop_torque=stop_torque)
    least = least_normal_forces(equations)
    largest = None if least is None else largest_normal_forces(equations)
    fatigue = least_fatigue(equations)
    metrics["Q_C3"] = 0.0 if largest is None or largest.total_normal_force <= 0 else 1.0 / largest.total_normal_force
    solved = [(least, "least total normal force"),
              (largest, "largest total normal force (Q_C3, eq. 9)"),
              (fatigue and fatigue[0], "least fatigue (Q_E1, eq. 13)")]
    equilibria = [equilibrium_record(hand, grasp.q, contacts, forces, object_T_world, solution)
                  for forces, solution in solved if forces is not None]
    if fatigue is None:
        metrics["Q_E1"], metrics["Q_E1N"] = None, None
    else:
        metrics["Q_E1"] = fatigue_index(fatigue[0].tensions, hand.pcsa)
        metrics["Q_E1N"] = normalised_fatigue(metrics["Q_E1"], len(hand.pcsa), hand.specific_tension)
    return {"metrics": metrics, "contacts": [{"body": c.body, "position": p.tolist(), "normal": n.tolist(),
                                              "gap_m": c.gap} for c, p, n in zip(contacts, positions, normals)],
            "held": least is not None,
            "total_normal_force_N": None if least is None else
            {"least": least.total_normal_force, "largest": None if largest is None else largest.total_normal_force},
            "equilibria": equilibria,
            "touch_tolerance_m": TOUCH, "stop_torque": stop_torque_label(stop_torque),
            "q_d1_reference": "mid-range of each joint (MyoHand gives no relaxed posture)" if reference is None
            else "given", "specific_tension_N_per_m2": hand.specific_tension}


def _finger_points(hand, contacts: list[HumanContact], positions: np.ndarray) -> np.ndarray:
    """One point per touching digit (its most distal contact), thumb first, object frame."""
    points = []
    for digit, joints in DIGITS.items():
        bodies = hand.bodies_moved_by(hand.joint_indices(joints))
        touching = [k for k, c in enumerate(contacts) if c.body in bodies]
        if touching:
            points.append(positions[max(touching, key=lambda k: hand.depth(contacts[k].body))])
    return np.array(points).reshape(-1, 3)
