"""Closing the human hand on an object: each digit flexes until it touches.

1. The object is put in front of the palm (``palm_pose``): its centre on the palm's normal,
   a chosen object axis across the palm, shifted along that axis by ``offset``, and backed
   off the palm until the open fingers, and the thumb in one of its preshapes, are clear.
2. The thumb takes the preshape of its CMC joint's range (flexion, abduction) that is clear
   of the object and nearest to it.
3. Every digit closes on its own: its joints move together from the preshape towards the
   limit on the side that brings the digit's tip nearer the object (flexion, for the
   fingers), a share t of the way, t stepped until one of the digit's contact geoms touches
   the object (MuJoCo's collision: the hand's contact geoms against the object's convex hull)
   and then bisected to the first touch within TOUCH_TOLERANCE. The joints that carry the
   touching body then stop and the ones beyond it close on (a finger wraps), until each has
   touched or reached its limit.

The contacts are those of the final posture: their points, inward normals and the hand
bodies touching.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual.errors import InvalidInputError
from bimanual.grasp.cones import tangent_basis
from bimanual.human.muscles import FINGERTIPS

DIGITS = {
    "thumb": ("cmc_flexion_r", "cmc_abduction_r", "mp_flexion_r", "ip_flexion_r"),
    "index": ("mcp2_flexion_r", "pm2_flexion_r", "md2_flexion_r"),
    "middle": ("mcp3_flexion_r", "pm3_flexion_r", "md3_flexion_r"),
    "ring": ("mcp4_flexion_r", "pm4_flexion_r", "md4_flexion_r"),
    "little": ("mcp5_flexion_r", "pm5_flexion_r", "md5_flexion_r"),
}
PRESHAPE: dict[str, float] = {}          # rad: the open hand (the thumb's is chosen per object)
THUMB_GRID = 9                           # candidate thumb preshapes per CMC joint
STEP = 0.02                              # share of a digit's range per closing step
TOUCH_TOLERANCE = 2e-4                   # m: the first touch is found to this penetration
GAP_STEP = 0.001                         # m: the object backs off the palm in these steps


@dataclass
class HumanGrasp:
    """A closed human grasp: the posture q (rad), the object's pose world_T_object, the
    contacts [(hand body, position, inward normal, distance)] (world frame), and per digit the
    share of its range it closed (1: it met nothing)."""

    q: np.ndarray
    world_T_object: np.ndarray
    contacts: list
    closed: dict[str, float]


def palm_frame(hand) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """At the preshape: the palm's centre (between the third metacarpal's base and the middle
    finger's MCP, m), the direction along the fingers, across the palm (index to little) and
    the palm's normal (the side the fingers flex to), world frame."""
    q = hand.posture(PRESHAPE)
    base, knuckle = (hand.body_pose(q, b)[:3, 3] for b in ("thirdmc_r", "3proxph_r"))
    along = (knuckle - base) / np.linalg.norm(knuckle - base)
    across = hand.body_pose(q, "5proxph_r")[:3, 3] - hand.body_pose(q, "2proxph_r")[:3, 3]
    across -= (across @ along) * along
    across /= np.linalg.norm(across)
    flexed = q.copy()
    flexed[hand.joint_names.index("mcp3_flexion_r")] += 0.1
    motion = hand.body_pose(flexed, "distph3_r")[:3, 3] - hand.body_pose(q, "distph3_r")[:3, 3]
    normal = np.cross(along, across)
    normal *= np.sign(normal @ motion)
    return (base + knuckle) / 2, along, across, normal


def palm_pose(hand, axis: np.ndarray, offset: float = 0.0, tilt: float = 0.0) -> np.ndarray:
    """world_T_object with the object's ``axis`` (object frame, through its origin) across
    the palm (turned by ``tilt`` rad about the palm's normal, towards the fingers), its origin
    on the palm's normal, moved by ``offset`` (m) along that axis, as near the palm as the
    open fingers (thumb aside) allow."""
    centre, along, across, normal = palm_frame(hand)
    across = np.cos(tilt) * across + np.sin(tilt) * along
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    second, third = (t[0] for t in tangent_basis(axis[None]))
    object_axes = np.column_stack([axis, second, third])
    world_axes = np.column_stack([across, normal, np.cross(across, normal)])
    pose = np.eye(4)
    pose[:3, :3] = world_axes @ object_axes.T
    thumb = hand.bodies_moved_by(hand.joint_indices(DIGITS["thumb"])) | {"firstmc_r"}
    q = hand.posture(PRESHAPE)
    for gap in np.arange(0.0, 0.2, GAP_STEP):
        pose[:3, 3] = centre + gap * normal - offset * across
        hand.place_object(pose)
        if not any(d < 0 and body not in thumb for body, _, _, d in hand.object_contacts(q)) \
                and _thumb_preshape(hand, q, required=False) is not None:
            return pose
    raise InvalidInputError("the object does not fit in front of the palm")


def close_hand(hand, world_T_object: np.ndarray) -> HumanGrasp:
    """Close every digit on the object at world_T_object (the hand built with that object)."""
    hand.place_object(world_T_object)
    q = _thumb_preshape(hand, hand.posture(PRESHAPE))
    closed = {}
    for digit, joints in DIGITS.items():
        indices = hand.joint_indices(joints)
        start = q[indices].copy()
        limit = _closing_limits(hand, q, indices, digit)
        travel = limit - start
        active = list(range(len(indices)))
        while active:
            # the joints still closing go on from where they are to their limit, never past it
            moving = [indices[k] for k in active]
            touched = close_until_touch(hand, q, moving, limit[active] - q[moving])
            if touched is None:
                break
            # the joints that carry the touching body stop; the ones beyond it close on
            carrying = hand.carrying_joints(touched)
            remaining = [k for k in active if indices[k] not in carrying]
            if len(remaining) == len(active):
                break
            active = remaining
        moved = np.divide(q[indices] - start, travel, out=np.ones(len(indices)), where=np.abs(travel) > 1e-12)
        closed[digit] = float(np.mean(moved))
    return HumanGrasp(q, np.asarray(world_T_object, dtype=float).copy(), hand.object_contacts(q), closed)


def close_until_touch(hand, q: np.ndarray, joints: list[int], travel: np.ndarray) -> str | None:
    """Move ``joints`` of q (in place) together by shares of ``travel`` (rad) until a body
    they move first touches the object (bisected to TOUCH_TOLERANCE); returns that body, or
    None when they reach the end of their travel untouched."""
    bodies = hand.bodies_moved_by(joints)
    start = q[joints].copy()

    def touching(share: float) -> str | None:
        trial = q.copy()
        trial[joints] = start + share * travel
        hits = [(d, body) for body, _, _, d in hand.object_contacts(trial) if body in bodies and d < 0]
        return min(hits)[1] if hits else None

    low, high = 0.0, None
    for share in np.arange(STEP, 1.0 + 1e-9, STEP):
        if touching(share):
            high = share
            break
        low = share
    if high is None:
        q[joints] = start + travel
        return None
    while (high - low) * np.abs(travel).max() * 0.05 > TOUCH_TOLERANCE:     # 5 cm lever: m per rad
        middle = (low + high) / 2
        low, high = (low, middle) if touching(middle) else (middle, high)
    q[joints] = start + high * travel
    return touching(high)


def _closing_limits(hand, q: np.ndarray, indices: list[int], digit: str) -> np.ndarray:
    """Per joint of a digit, the limit towards which its tip nears the object's origin (the
    tip: the distal phalanx's centre of mass, which every joint of the digit moves)."""
    tip = FINGERTIPS[digit]
    target = hand.data.mocap_pos[0].copy()
    limits = hand.joint_limits

    def distance(trial: np.ndarray) -> float:
        return float(np.linalg.norm(hand.body_centre(trial, tip) - target))

    chosen = []
    for j in indices:
        up = q.copy()
        up[j] = min(q[j] + 0.05, limits[j, 1])
        down = q.copy()
        down[j] = max(q[j] - 0.05, limits[j, 0])
        chosen.append(limits[j, 1] if distance(up) <= distance(down) else limits[j, 0])
    return np.array(chosen)


def _thumb_preshape(hand, q: np.ndarray, required: bool = True) -> np.ndarray | None:
    """q with the thumb's CMC flexion and abduction at the grid point clear of the object and
    nearest to it; when there is none, an InvalidInputError (None unless ``required``)."""
    limits = hand.joint_limits
    flexion, abduction = hand.joint_indices(("cmc_flexion_r", "cmc_abduction_r"))
    best, nearest = None, np.inf
    for f in np.linspace(*limits[flexion], THUMB_GRID):
        for a in np.linspace(*limits[abduction], THUMB_GRID):
            trial = q.copy()
            trial[[flexion, abduction]] = f, a
            contacts = hand.object_contacts(trial)
            if any(d < 0 for *_, d in contacts):
                continue
            tip = hand.body_pose(trial, FINGERTIPS["thumb"])[:3, 3]
            distance = np.linalg.norm(tip - hand.data.mocap_pos[0])
            if distance < nearest:
                best, nearest = trial, distance
    if best is None and required:
        raise InvalidInputError("the object is in the open hand: place it farther from the palm")
    return best
