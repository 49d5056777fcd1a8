#!/usr/bin/env python3
"""Whether MyoHand's muscles hold León et al.'s cylinder in a lateral pinch: the thumb's pad
against the radial side of the index finger's distal phalanx (the paper's third grasp type,
which bimanual does not synthesise).

The index is curled (MCP 0.9, PIP 1.2, DIP 0.5 rad), the other fingers fully flexed. The
cylinder's axis runs along the fingers, beside the index on the thumb's side. Its place is a
grid: 0-10 mm beyond touching the index's side, and 18-42 mm along the palm's normal. The
index closes towards it by its MCP abduction. The thumb takes each posture of a 5 x 5 x 5 grid
(CMC flexion, CMC abduction, IP flexion), and its MP closes the way FPL flexes it, to the
first touch. A grasp counts
when only the two distal phalanges touch. Then the muscles' equilibrium (soft fingers, no stop
torques) is solved under the weight, vertical and horizontal as bimanual.human.postures
loads it.

Usage: python scripts/check_myohand_lateral.py [--object cylinder_193g] [--mass KG (default: the object's)]
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bimanual.geometry.objects import catalogue_object  # noqa: E402
from bimanual.grasp.metrics import STANDARD_GRAVITY  # noqa: E402
from bimanual.human.closure import DIGITS, HumanGrasp, close_until_touch, palm_frame  # noqa: E402
from bimanual.human.equilibrium import GraspEquations, least_normal_forces  # noqa: E402
from bimanual.human.kinds import ORIENTATIONS  # noqa: E402
from bimanual.human.measures import human_contacts  # noqa: E402
from bimanual.human.muscles import FINGERTIPS, MusculoskeletalHand  # noqa: E402
from bimanual.human.postures import cylinder_axis, load_direction  # noqa: E402
from bimanual.spatial import rotation_between  # noqa: E402

CURL = {"mcp2_flexion_r": 0.9, "pm2_flexion_r": 1.2, "md2_flexion_r": 0.5,
        **{f"{joint}{finger}_flexion_r": 1.57 for finger in (3, 4, 5) for joint in ("mcp", "pm", "md")}}
PINCHING = {FINGERTIPS["thumb"], FINGERTIPS["index"]}


def lateral_pinches(hand, target):
    """Each lateral pinch of the grid (see the module): (place, grasp)."""
    _, along, across, normal = palm_frame(hand)
    curled = hand.posture(CURL)
    index_side = hand.body_centre(curled, FINGERTIPS["index"])
    radius = float(np.min(target.mesh.extents)) / 2
    rotation = rotation_between(cylinder_axis(target), along)
    thumb_bodies = hand.bodies_moved_by(hand.joint_indices(DIGITS["thumb"]))
    abduction = hand.joint_names.index("mcp2_abduction_r")
    flexion, thumb_abduction, mp, ip = hand.joint_indices(DIGITS["thumb"])
    limits = hand.joint_limits
    pull = np.sign(hand.moment_arms(curled)[mp, hand.muscle_names.index("FPL_r")])   # FPL flexes the MP this way
    mp_open, mp_closed = (limits[mp, 1], limits[mp, 0]) if pull < 0 else (limits[mp, 0], limits[mp, 1])
    for gap, height in itertools.product(np.arange(0.0, 0.012, 0.002), np.arange(0.018, 0.045, 0.003)):
        pose = np.eye(4)
        pose[:3, :3] = rotation
        pose[:3, 3] = index_side - (radius + gap) * across + height * normal - rotation @ target.center_of_mass
        hand.place_object(pose)
        q = curled.copy()
        q[abduction] = limits[abduction, 0]                     # the index away from the cylinder
        if any(d < 0 and body not in thumb_bodies for body, _, _, d in hand.object_contacts(q)):
            continue
        span = limits[abduction, 1] - limits[abduction, 0]
        if close_until_touch(hand, q, [abduction], np.array([span])) != FINGERTIPS["index"]:
            continue
        for values in itertools.product(*(np.linspace(*limits[j], 5) for j in (flexion, thumb_abduction, ip))):
            trial = q.copy()
            trial[[flexion, thumb_abduction, ip, mp]] = (*values, mp_open)
            if any(d < 0 and body in thumb_bodies for body, _, _, d in hand.object_contacts(trial)):
                continue
            if close_until_touch(hand, trial, [mp], np.array([mp_closed - mp_open])) != FINGERTIPS["thumb"]:
                continue
            grasp = HumanGrasp(trial, pose, hand.object_contacts(trial), {})
            if {c.body for c in human_contacts(hand, grasp)} == PINCHING:
                yield (round(gap, 3), round(height, 3)), grasp


def thumb_demand(hand, grasp) -> str:
    """What a push of 1 N on the thumb's pad, along the contact normal, asks of its MP and IP
    (N mm, the way FPL flexes them), and FPL's moment arms there (mm)."""
    contact = next(c for c in human_contacts(hand, grasp) if c.body == FINGERTIPS["thumb"])
    linear, _ = hand.point_jacobian(grasp.q, contact.body, contact.position)
    pushed = -(linear.T @ (contact.normal / np.linalg.norm(contact.normal)))        # the object pushes back
    arms = hand.moment_arms(grasp.q)[:, hand.muscle_names.index("FPL_r")]
    mp, ip = (hand.joint_names.index(j) for j in ("mp_flexion_r", "ip_flexion_r"))
    flexing = np.sign(arms[[mp, ip]])                      # FPL's way at each joint
    asked = -pushed[[mp, ip]] * flexing * 1000
    return (f"the first pinch: a 1 N push on the thumb's pad asks of the MP and IP {asked[0]:.1f} and "
            f"{asked[1]:.1f} N mm of flexing torque (ratio {asked[0] / asked[1]:.2f}); FPL's moment arms there are "
            f"{abs(arms[mp]) * 1000:.1f} and {abs(arms[ip]) * 1000:.1f} mm (ratio {arms[mp] / arms[ip]:.2f})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--object", default="cylinder_193g")
    parser.add_argument("--mass", type=float, help="the load's mass, kg (default: the object's)")
    args = parser.parse_args()
    target = catalogue_object(args.object)
    mass = target.mass if args.mass is None else args.mass
    hand = MusculoskeletalHand(object_mesh=target.mesh)
    places, pinches, held = set(), 0, {orientation: 0 for orientation in ORIENTATIONS}
    first = None
    for place, grasp in lateral_pinches(hand, target):
        first = first or grasp
        places.add(place)
        pinches += 1
        contacts = human_contacts(hand, grasp)
        centre = grasp.world_T_object[:3, :3] @ target.center_of_mass + grasp.world_T_object[:3, 3]
        for orientation in ORIENTATIONS:
            down = load_direction(grasp.world_T_object, target, orientation, hand)
            load = np.concatenate([STANDARD_GRAVITY * mass * down, np.zeros(3)])
            held[orientation] += least_normal_forces(GraspEquations(hand, grasp.q, contacts, centre, load)) is not None
    if first is not None:
        print(thumb_demand(hand, first))
    print(f"{args.object}, {mass * 1000:g} g: {pinches} lateral pinches (thumb and index distal phalanges only) at {len(places)} "
          f"places; held by the muscles: " + ", ".join(f"{n} {o}" for o, n in held.items()))


if __name__ == "__main__":
    main()
