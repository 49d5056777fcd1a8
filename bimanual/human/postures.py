"""León et al.'s grasps of a cylinder with the distal phalanges: cylindrical, claw and
lateral, the cylinder vertical or horizontal, held at its centre or near an extreme.

The paper took its postures from a subject's motion capture; here each is synthesised on the
MyoHand, in the palm's frame (bimanual.human.closure.palm_frame: ``along`` the fingers,
``across`` the palm from the index to the little finger, ``normal`` out of the palm):

- the cylinder's axis lies ``across`` the palm, the thumb's tip opposing the fingertips: the
  fingers curl over it (cylindrical: MCP, PIP and DIP flex 1 : 1 : 0.7) or hook onto it
  (claw: 0.3 : 1 : 1, the MCP nearly straight);
- every finger closes its joints together, each the way the finger's long flexor (FDP2-5)
  pulls it, in the type's ratios, from the type's open posture to its first touch (bisected
  to 0.2 mm, as bimanual.human.closure closes);
- the thumb takes a posture of a grid over its CMC flexion, CMC abduction and IP flexion
  (THUMB_VALUES each, across their ranges), and its MP closes from open the way FPL pulls it
  to the first touch;
- the cylinder's centre is searched on a grid in front of the palm (``along`` and
  ``normal``, 5 mm steps, nearest the palm first) for the first placement where the open
  fingers are clear, every finger first touches with its distal phalanx, and a thumb posture
  touches with its distal phalanx too, only distal phalanges touching at the end, the
  contacts in force closure (unit forces, the skin's friction) and the muscles holding the
  object's weight (``mass``, the load as ``orientation`` puts it: a subject's grasp is one
  that holds). Of the thumb postures that hold, the one whose pad the muscles press hardest
  (realizable_normal_force) is taken. When PLACEMENTS_TRIED placements have given force
  closure but none holds, the best of those is returned (its measures say it is not held);
- lateral (a lateral pinch): the thumb's pad presses the cylinder against the radial side of
  the index's distal phalanx. The index is curled (LATERAL_CURL), the other fingers are
  fully flexed, and the cylinder's axis runs along the fingers beside the index. Its place
  is searched on a grid (LATERAL_GAPS beyond the index's side, LATERAL_HEIGHTS out of the
  palm). At each place the index closes onto it by its MCP abduction, the thumb takes each
  posture of the grid, and its MP closes the way FPL pulls it. A place counts where only the
  two distal phalanges touch. Two contacts are never in force closure as hard fingers; they
  hold by the soft fingers' torsional friction, so the muscles' equilibrium alone decides.
  Of the pinches that hold, the one whose thumb the muscles press hardest is taken. When none
  holds, the hardest-pressing pinch is taken (scripts/check_myohand_lateral.py: none holds on
  MyoHand);
- ``extreme`` moves the cylinder along its axis so that the hand holds it EXTREME_MARGIN from
  an end; ``vertical`` puts the weight along the cylinder's axis towards the little finger
  (the hand thumb up), ``horizontal`` across it, away from the palm (the hand above it).

The grasp of a posture file (``posture_grasp``) takes the given joint angles as they are.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bimanual.errors import InvalidInputError
from bimanual.files import read_json_file
from bimanual.grasp.metrics import STANDARD_GRAVITY, unit_epsilon_s
from bimanual.human.closure import DIGITS, HumanGrasp, close_until_touch, palm_frame
from bimanual.human.equilibrium import STOP_TORQUE, GraspEquations, least_normal_forces, realizable_normal_force
from bimanual.human.kinds import GRASP_TYPES, ORIENTATIONS, POSITIONS
from bimanual.human.measures import human_contacts, object_frame_contacts
from bimanual.human.muscles import FINGERTIPS
from bimanual.progress import Progress
from bimanual.spatial import rotation_between

LONG_FLEXORS = {"thumb": "FPL_r", "index": "FDP2_r", "middle": "FDP3_r", "ring": "FDP4_r", "little": "FDP5_r"}
EXTREME_MARGIN = 0.03          # m: an extreme grasp holds the cylinder this far from its end
GRID_STEP = 0.005              # m: the placement search's step
THUMB_VALUES = 5               # thumb postures per joint searched: CMC flexion, CMC abduction, IP flexion
PLACEMENTS_TRIED = 80          # placements in force closure tried for one the muscles hold
LATERAL_CURL = {"mcp2_flexion_r": 0.9, "pm2_flexion_r": 1.2, "md2_flexion_r": 0.5,       # rad
                **{f"{joint}{finger}_flexion_r": 1.57 for finger in (3, 4, 5) for joint in ("mcp", "pm", "md")}}
LATERAL_GAPS = np.arange(0.0, 0.012, 0.002)          # m: the cylinder beyond touching the index's side
LATERAL_HEIGHTS = np.arange(0.018, 0.045, 0.003)     # m: along the palm's normal, from the index's tip


@dataclass(frozen=True)
class GraspType:
    """A grasp type: the object axis in the palm's frame, the digits that close on the
    object and, per finger, each joint's share of its travel per unit of closing (its
    ratios, DIGITS' order), and the open posture ({joint: rad}) they close from (the
    thumb's posture is searched, see the module)."""

    axis: str
    digits: tuple[str, ...]
    ratios: dict
    open_posture: dict


FINGERS = ("index", "middle", "ring", "little")
TYPES = {
    "cylindrical": GraspType("across", ("thumb", *FINGERS),
                             {f: (1.0, 1.0, 0.7) for f in FINGERS},
                             {"cmc_abduction_r": 0.6, "cmc_flexion_r": -0.2}),
    "claw": GraspType("across", ("thumb", *FINGERS),
                      {f: (0.3, 1.0, 1.0) for f in FINGERS},
                      {"cmc_abduction_r": 0.6, "cmc_flexion_r": -0.2}),
}


def cylinder_axis(target) -> np.ndarray:
    """The cylinder's axis (3,), object frame: the longest side of its box."""
    return np.eye(3)[int(np.argmax(target.mesh.extents))]


def load_direction(world_T_object: np.ndarray, target, orientation: str, hand) -> np.ndarray:
    """The weight's unit direction (world frame) on ``target`` at world_T_object in the hand:
    along the cylinder's axis when ``vertical``, towards the little finger (the hand thumb up),
    else away from the palm across the axis (``horizontal``)."""
    if orientation not in ORIENTATIONS:
        raise InvalidInputError(f"the orientation is one of {', '.join(ORIENTATIONS)}", ("orientation",))
    world_axis = np.asarray(world_T_object)[:3, :3] @ cylinder_axis(target)
    _, _, across, normal = palm_frame(hand)
    if orientation == "vertical":                 # thumb up: the weight towards the little finger
        return world_axis * (1.0 if world_axis @ across >= 0 else -1.0)
    away = normal - (normal @ world_axis) * world_axis
    return away / np.linalg.norm(away)


def paper_grasp(hand, target, grasp_type: str, position: str, orientation: str = "vertical",
                mass: float | None = None, stop_torque: float = STOP_TORQUE) -> HumanGrasp:
    """The grasp of ``target`` (an ObjectModel, its longest box axis the cylinder's; the hand
    built with its mesh) of a type, position and orientation, synthesised as the module says
    to hold ``mass`` kg (default the target's; a grasp that holds a mass holds any lighter
    one, the equilibrium being linear) with joint stops of at most ``stop_torque`` N m;
    InvalidInputError when no placement of the grid gives force closure (lateral: a pinch)."""
    if grasp_type not in (*TYPES, "lateral"):
        raise InvalidInputError(f"the grasp type is one of {', '.join(GRASP_TYPES)}", ("grasp_type",))
    if position not in POSITIONS:
        raise InvalidInputError(f"the position is one of {', '.join(POSITIONS)}", ("position",))
    if orientation not in ORIENTATIONS:
        raise InvalidInputError(f"the orientation is one of {', '.join(ORIENTATIONS)}", ("orientation",))
    mass = target.mass if mass is None else float(mass)
    if not (np.isfinite(mass) and mass > 0):
        raise InvalidInputError(f"the mass to hold must be a positive number of kg, not {mass}")
    axis = cylinder_axis(target)
    shift = 0.0 if position == "centre" else float(np.max(target.mesh.extents)) / 2 - EXTREME_MARGIN
    if grasp_type == "lateral":
        return _lateral_grasp(hand, target, shift, orientation, mass, stop_torque)
    kind = TYPES[grasp_type]
    centre, along, across, normal = palm_frame(hand)
    world_axis = {"along": along, "across": across, "normal": normal}[kind.axis]
    rotation = rotation_between(axis, world_axis)
    open_q = hand.posture(kind.open_posture)
    fingers = [d for d in kind.digits if d != "thumb"]
    directions = {digit: _flexing_directions(hand, open_q, digit) for digit in kind.digits}
    thumb_bodies = hand.bodies_moved_by(hand.joint_indices(DIGITS["thumb"]))
    best_unheld, tried = None, 0
    placements = [(u, v) for v in np.arange(0.0, 0.14, GRID_STEP) for u in np.arange(-0.02, 0.1, GRID_STEP)]
    with Progress(len(placements), f"placing the {grasp_type} grasp (nearest the palm first)") as bar:
        for u, v in placements:
            bar.update(1)
            pose = np.eye(4)
            pose[:3, :3] = rotation
            pose[:3, 3] = centre + u * along + v * normal - shift * world_axis - rotation @ target.center_of_mass
            hand.place_object(pose)
            if any(d < 0 and body not in thumb_bodies for body, _, _, d in hand.object_contacts(open_q)):
                continue
            q = open_q.copy()
            if not all(_close_digit(hand, q, digit, directions[digit], np.asarray(kind.ratios[digit]))
                       == FINGERTIPS[digit] for digit in fingers):
                continue
            weight = STANDARD_GRAVITY * mass * load_direction(pose, target, orientation, hand)
            found = _with_thumb(hand, target, q, pose, directions["thumb"], thumb_bodies, weight, stop_torque)
            if found is None:
                continue
            held, candidate = found                          # candidate: (thumb press N, grasp)
            if held:
                return candidate[1]
            best_unheld = max(best_unheld or candidate, candidate, key=lambda pressed: pressed[0])
            tried += 1
            if tried >= PLACEMENTS_TRIED:
                return best_unheld[1]
    if best_unheld is not None:
        return best_unheld[1]
    raise InvalidInputError(f"no placement of {target.name} in front of the palm gives a {grasp_type} grasp "
                            f"({position}) with the distal phalanges in force closure")


def _with_thumb(hand, target, q: np.ndarray, pose: np.ndarray, directions: np.ndarray, thumb_bodies: set[str],
                weight: np.ndarray, stop_torque: float) -> tuple[bool, tuple[float, HumanGrasp]] | None:
    """The fingers closed at q, the object at ``pose``: the thumb postures of the grid (CMC
    flexion, CMC abduction, IP; the MP closing the way ``directions`` says FPL pulls it) whose
    first touch is with the distal phalanx, only distal phalanges touching, in force closure;
    of those the muscles hold against ``weight`` (N, world frame) the one whose pad they press
    hardest, else the one of them pressing hardest: (held, (press N, grasp)); None when no
    posture gives force closure."""
    centre = pose[:3, :3] @ target.center_of_mass + pose[:3, 3]
    load = np.concatenate([weight, np.zeros(3)])
    best = {True: None, False: None}
    for grasp, contacts in _thumb_closures(hand, q, pose, directions[2], thumb_bodies):
        if not (_only_distal(contacts) and _force_closure(grasp, contacts, target)):
            continue
        equations = GraspEquations(hand, grasp.q, contacts, centre, load, stop_torque=stop_torque)
        held = least_normal_forces(equations) is not None
        press = realizable_normal_force(equations, [c.body for c in contacts].index(FINGERTIPS["thumb"]))
        if best[held] is None or press > best[held][0]:
            best[held] = (press, grasp)
    if best[True] is not None:
        return True, best[True]
    return None if best[False] is None else (False, best[False])


def _thumb_closures(hand, q: np.ndarray, pose: np.ndarray, mp_direction: float, thumb_bodies: set[str]):
    """From q, the object at ``pose``: each thumb posture of the grid (CMC flexion, CMC
    abduction, IP; THUMB_VALUES each across its range) clear of the object whose MP, closing
    from open the way FPL pulls it (``mp_direction``, the sign of its pull), first touches with
    the thumb's distal phalanx: (grasp, its touching contacts)."""
    flexion, abduction, mp, ip = hand.joint_indices(DIGITS["thumb"])
    limits = hand.joint_limits
    mp_open, mp_closed = _opened_and_closed(limits[mp], mp_direction)
    for values in itertools.product(*(np.linspace(*limits[j], THUMB_VALUES) for j in (flexion, abduction, ip))):
        trial = q.copy()
        trial[[flexion, abduction, ip, mp]] = (*values, mp_open)
        if any(d < 0 and body in thumb_bodies for body, _, _, d in hand.object_contacts(trial)):
            continue
        if close_until_touch(hand, trial, [mp], np.array([mp_closed - mp_open])) != FINGERTIPS["thumb"]:
            continue
        grasp = HumanGrasp(trial, pose, hand.object_contacts(trial), {})
        yield grasp, human_contacts(hand, grasp)


def lateral_pinches(hand, target, shift: float = 0.0):
    """The lateral pinches of ``target`` (see the module), each (place, grasp, its touching
    contacts): the cylinder moved ``shift`` m along its axis, at the place-th (gap, height) of
    the grid (gaps outer), only the thumb's and the index's distal phalanges touching."""
    _, along, across, normal = palm_frame(hand)
    curled = hand.posture(LATERAL_CURL)
    index_side = hand.body_centre(curled, FINGERTIPS["index"])
    radius = float(np.min(target.mesh.extents)) / 2
    rotation = rotation_between(cylinder_axis(target), along)
    thumb_bodies = hand.bodies_moved_by(hand.joint_indices(DIGITS["thumb"]))
    abduction = hand.joint_names.index("mcp2_abduction_r")
    limits = hand.joint_limits
    mp_direction = _flexing_directions(hand, curled, "thumb")[2]
    pinching = {FINGERTIPS["thumb"], FINGERTIPS["index"]}
    for place, (gap, height) in enumerate(itertools.product(LATERAL_GAPS, LATERAL_HEIGHTS)):
        pose = np.eye(4)
        pose[:3, :3] = rotation
        pose[:3, 3] = index_side - (radius + gap) * across + height * normal - shift * along \
            - rotation @ target.center_of_mass
        hand.place_object(pose)
        q = curled.copy()
        q[abduction] = limits[abduction, 0]                     # the index away from the cylinder
        if any(d < 0 and body not in thumb_bodies for body, _, _, d in hand.object_contacts(q)):
            continue
        span = np.array([limits[abduction, 1] - limits[abduction, 0]])
        if close_until_touch(hand, q, [abduction], span) != FINGERTIPS["index"]:
            continue
        for grasp, contacts in _thumb_closures(hand, q, pose, mp_direction, thumb_bodies):
            if {c.body for c in contacts} == pinching:
                yield place, grasp, contacts


def loaded_equations(hand, grasp: HumanGrasp, contacts, target, orientation: str, mass: float,
                     stop_torque: float = STOP_TORQUE) -> GraspEquations:
    """The equilibrium equations of ``grasp`` (its touching ``contacts``) holding ``mass`` kg of
    ``target`` as ``orientation`` loads it (load_direction), at its centre of mass."""
    centre = grasp.world_T_object[:3, :3] @ target.center_of_mass + grasp.world_T_object[:3, 3]
    weight = STANDARD_GRAVITY * mass * load_direction(grasp.world_T_object, target, orientation, hand)
    return GraspEquations(hand, grasp.q, contacts, centre, np.concatenate([weight, np.zeros(3)]),
                          stop_torque=stop_torque)


def _lateral_grasp(hand, target, shift: float, orientation: str, mass: float, stop_torque: float) -> HumanGrasp:
    """The lateral pinch of the module: of the first place where the muscles hold ``mass`` kg,
    the pinch whose thumb they press hardest; else the hardest-pressing pinch of all."""
    best = {True: None, False: None}                                  # held: (place, press N, grasp)
    with Progress(len(LATERAL_GAPS) * len(LATERAL_HEIGHTS), "placing the lateral pinch") as bar:
        for place, grasp, contacts in lateral_pinches(hand, target, shift):
            bar.update_to(place)
            if best[True] is not None and place != best[True][0]:
                break                                                  # the first place that holds is done
            equations = loaded_equations(hand, grasp, contacts, target, orientation, mass, stop_torque)
            held = least_normal_forces(equations) is not None
            press = realizable_normal_force(equations, [c.body for c in contacts].index(FINGERTIPS["thumb"]))
            if best[held] is None or press > best[held][1]:
                best[held] = (place, press, grasp)
    chosen = best[True] or best[False]
    if chosen is None:
        raise InvalidInputError(f"no place of {target.name} beside the index gives a lateral pinch with the thumb's "
                                "and the index's distal phalanges")
    return chosen[2]


def _opened_and_closed(limits: np.ndarray, direction: float) -> tuple[float, float]:
    """A joint's (open, closed) limits, ``direction`` the sign its flexor moves it by."""
    return (float(limits[1]), float(limits[0])) if direction < 0 else (float(limits[0]), float(limits[1]))


def posture_grasp(hand, world_T_object: np.ndarray, path: str | Path) -> HumanGrasp:
    """The grasp of the joint angles of a posture file ({joint: rad}, MyoHand's names; the
    others 0), with the object at world_T_object; the angles are checked against the joints'
    ranges (InvalidInputError naming the ones outside)."""
    joints = read_json_file(path, "posture")
    if not isinstance(joints, dict) or not all(isinstance(v, int | float) and np.isfinite(v) for v in joints.values()):
        raise InvalidInputError(f"{path}: give the posture as {{joint: rad}}")
    q = hand.posture(joints)
    limits = hand.joint_limits
    outside = [name for name, value, (low, high) in zip(hand.joint_names, q, limits) if not low <= value <= high]
    if outside:
        raise InvalidInputError(f"{path}: joints outside MyoHand's ranges: {', '.join(outside)}")
    hand.place_object(world_T_object)
    return HumanGrasp(q, np.asarray(world_T_object, dtype=float), hand.object_contacts(q), {})


def _only_distal(contacts) -> bool:
    """Whether every touching body (of the grasp's human_contacts) is a distal phalanx."""
    return {c.body for c in contacts} <= set(FINGERTIPS.values())


def _force_closure(grasp: HumanGrasp, contacts, target) -> bool:
    """Whether the touching contacts (hard fingers, the skin's friction) hold the object in
    force closure: epsilon of GWS_S with unit forces > 0."""
    return len(contacts) >= 2 and unit_epsilon_s(object_frame_contacts(grasp, contacts, target)) > 0


def _flexing_directions(hand, q: np.ndarray, digit: str) -> np.ndarray:
    """Per joint of the digit (DIGITS' order), +1 or -1: the way its long flexor pulls it (the
    sign of the flexor's moment arm there), 0 where the flexor does not cross it."""
    arms = hand.moment_arms(q)[hand.joint_indices(DIGITS[digit]), hand.muscle_names.index(LONG_FLEXORS[digit])]
    return np.where(np.abs(arms) > 1e-6, np.sign(arms), 0.0)


def _close_digit(hand, q: np.ndarray, digit: str, directions: np.ndarray, ratios: np.ndarray) -> str | None:
    """Close a digit's joints of q (in place) together, each ``ratios`` of its travel to the
    limit its ``directions`` point at, to the first touch of a body the digit moves; returns
    that body, or None when the digit closes fully."""
    indices = hand.joint_indices(DIGITS[digit])
    limits = hand.joint_limits[indices]
    start = q[indices]
    ends = np.where(directions > 0, limits[:, 1], np.where(directions < 0, limits[:, 0], start))
    return close_until_touch(hand, q, indices, (ends - start) * ratios)
