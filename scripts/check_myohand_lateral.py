#!/usr/bin/env python3
"""Whether MyoHand's muscles hold León et al.'s cylinder in a lateral pinch: the thumb's pad
against the radial side of the index finger's distal phalanx. These are the pinches that
``bimanual human grasp --type lateral`` chooses from (bimanual.human.postures.lateral_pinches:
the index curled beside the cylinder and closed onto it by its MCP abduction; a 5 x 5 x 5 grid
of thumb postures, with the MP closing the way FPL flexes it; only the two distal phalanges
touching). For each pinch it solves the muscles' equilibrium (soft fingers, no stop torques)
under the weight, vertical and horizontal, as bimanual.human.postures loads it.

Usage: python scripts/check_myohand_lateral.py [--object cylinder_193g] [--mass KG]
(--mass: the load, kg; default the object's)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bimanual.geometry.objects import catalogue_object  # noqa: E402
from bimanual.human.equilibrium import least_normal_forces  # noqa: E402
from bimanual.human.kinds import ORIENTATIONS  # noqa: E402
from bimanual.human.measures import human_contacts  # noqa: E402
from bimanual.human.muscles import FINGERTIPS, MusculoskeletalHand  # noqa: E402
from bimanual.human.postures import lateral_pinches, loaded_equations  # noqa: E402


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
    for place, grasp, contacts in lateral_pinches(hand, target):
        first = first or grasp
        places.add(place)
        pinches += 1
        for orientation in ORIENTATIONS:
            equations = loaded_equations(hand, grasp, contacts, target, orientation, mass)
            held[orientation] += least_normal_forces(equations) is not None
    if first is not None:
        print(thumb_demand(hand, first))
    print(f"{args.object}, {mass * 1000:g} g: {pinches} lateral pinches (thumb and index distal phalanges only) "
          f"at {len(places)} places; held by the muscles: " + ", ".join(f"{n} {o}" for o, n in held.items()))


if __name__ == "__main__":
    main()
