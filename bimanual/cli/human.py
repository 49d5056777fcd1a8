"""`bimanual human grasp`: León et al.'s measures of a human grasp, on MyoSuite's MyoHand."""

from __future__ import annotations

from bimanual.cli.common import add_object_options, emit, number, object_of

HUMAN_HELP = """\
Close MyoSuite's musculoskeletal right hand (MyoHand, 23 joints, 39 muscles) on an object
and evaluate the grasp with León et al.'s twelve measures: Q_A1-3, Q_B1-3, Q_C1-3, Q_D1-2 and
the fatigue index Q_E1 (with Q_E1N). With --type wrap (the default) the object lies across
the palm, its longest axis (or --axis) across the fingers, moved by --offset along it, and
every digit closes until it touches (or takes --posture). With --type cylindrical or claw the
hand makes León et al.'s grasp with the distal phalanges, at --position, the weight as
--orientation says: the posture searched is one the muscles hold, when the search finds one.
Q_C3 and Q_E1 take the object's weight as the load, held by contact forces the hand's muscles
can produce; contacts are the bodies within 0.1 mm of the object.
"""


def _human_grasp(args) -> int:
    import numpy as np

    from bimanual.errors import InvalidInputError
    from bimanual.geometry.objects import resolve_object
    from bimanual.human.closure import close_hand, palm_pose
    from bimanual.human.measures import human_grasp_measures
    from bimanual.human.muscles import MusculoskeletalHand
    from bimanual.human.postures import load_direction, paper_grasp, posture_grasp

    if not (np.isfinite(args.specific_tension) and args.specific_tension > 0):
        raise InvalidInputError("--specific-tension must be a positive number of N/cm^2")
    if args.type == "wrap" and (args.orientation or args.position):
        raise InvalidInputError("--orientation and --position go with the paper's grasps (--type cylindrical|claw)")
    if args.type != "wrap" and (args.offset is not None or args.axis or args.posture):
        raise InvalidInputError("--offset, --axis and --posture go with --type wrap (the paper's grasps are "
                                "synthesised: give --position)")
    target = resolve_object(object_of(args))
    hand = MusculoskeletalHand(args.specific_tension * 1e4, object_mesh=target.mesh)
    if args.type == "wrap":
        extents = np.asarray(target.mesh.extents)
        axis = {"x": 0, "y": 1, "z": 2}.get(args.axis, int(np.argmax(extents)))
        offset = args.offset or 0.0
        if not np.isfinite(offset) or abs(offset) > extents[axis] / 2:
            raise InvalidInputError(f"--offset {offset} m leaves the object ({extents[axis]:.3f} m along its axis)")
        pose = palm_pose(hand, np.eye(3)[axis], offset)
        grasp = posture_grasp(hand, pose, args.posture) if args.posture else close_hand(hand, pose)
        down = np.array([0.0, 0.0, -1.0])
        where = {"offset_m": offset}
    else:
        orientation, position = args.orientation or "vertical", args.position or "centre"
        grasp = paper_grasp(hand, target, args.type, position, orientation, stop_torque=args.stop_torque)
        down = load_direction(grasp.world_T_object, target, orientation, hand)
        where = {"orientation": orientation, "position": position}
    result = {"object": target.name, "mass_kg": target.mass, "type": args.type, **where,
              "closed": {k: round(v, 4) for k, v in grasp.closed.items()},
              "hand_joints": dict(zip(hand.joint_names, np.round(grasp.q, 6).tolist())),
              **human_grasp_measures(hand, grasp, target, gravity=down, stop_torque=args.stop_torque)}
    result["metrics"] = {k: (None if v is None else float(v)) for k, v in result["metrics"].items()}

    def table(r: dict) -> str:
        where = f"offset {r['offset_m']:.3f} m" if r["type"] == "wrap" else \
            f"{r['type']}, {r['orientation']}, {r['position']}"
        lines = [(f"MyoHand on {r['object']} ({r['mass_kg'] * 1000:.0f} g), {where}: "
                  f"{len(r['contacts'])} bodies touch ({', '.join(c['body'] for c in r['contacts'])})"),
                 "held by the muscles" if r["held"] else "the muscles cannot hold it there (Q_C3 = 0, no Q_E1)"]
        lines += [f"  {name:6s} {'-' if value is None else f'{value:.4g}'}" for name, value in r["metrics"].items()]
        totals = r["total_normal_force_N"]
        if totals is not None:
            largest = "unbounded" if totals["largest"] is None else f"{totals['largest']:.2f} N"
            lines.append(f"  (Q_C3 = 1 / the largest total normal force the muscles apply holding it, {largest}; "
                         f"the least is {totals['least']:.2f} N)")
        lines.append(f"  (Q_E1 in (N/m^2)^2; S_max = specific tension {r['specific_tension_N_per_m2'] / 1e4:.0f} N/cm^2; "
                     f"Q_D1 reference: {r['q_d1_reference']}; passive stop torques: {r['stop_torque'].split(':')[0]}; "
                     f"contacts within {r['touch_tolerance_m'] * 1000:.1f} mm)")
        return "\n".join(lines)

    emit(result, args.json, table)
    return 0


def add_commands(commands) -> None:
    import argparse

    from bimanual.defaults import SPECIFIC_TENSION
    from bimanual.human.kinds import GRASP_TYPES, ORIENTATIONS, POSITIONS

    human = commands.add_parser("human", help="the human hand (MyoSuite's MyoHand): León et al.'s measures")
    sub = human.add_subparsers(dest="human_command", required=True)
    grasp = sub.add_parser("grasp", help="close the MyoHand on an object and evaluate the grasp",
                           description=HUMAN_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_object_options(grasp)
    grasp.add_argument("--type", choices=("wrap", *GRASP_TYPES), default="wrap",
                       help="wrap: the whole hand closes on the object laid across the palm (default); "
                            "cylindrical, claw: León et al.'s grasps with the distal phalanges "
                            "(see bimanual.human.postures)")
    grasp.add_argument("--orientation", choices=ORIENTATIONS, default=None,
                       help="the paper's grasps: the weight along the object's axis, the hand thumb up (vertical, "
                            "the default), or across it, away from the palm (horizontal)")
    grasp.add_argument("--position", choices=POSITIONS, default=None,
                       help="the paper's grasps: held at the centre (the default) or near an extreme")
    grasp.add_argument("--posture", default=None, metavar="F.json",
                       help="with --type wrap: your own posture, {joint: rad} of MyoHand's joints (the others 0), "
                            "instead of the closure")
    grasp.add_argument("--offset", type=number(), default=None,
                       help="with --type wrap: m along the object's axis from its centre (default 0)")
    grasp.add_argument("--axis", choices=("x", "y", "z"), default=None,
                       help="the object axis laid across the palm (default: its longest)")
    grasp.add_argument("--stop-torque", type=number(0), default=0.0,
                       help="N m: the largest passive torque a joint resting on a limit of its range takes from its "
                            "ligaments (default 0: no cited figure is known)")
    grasp.add_argument("--specific-tension", type=number(0, above=True), default=SPECIFIC_TENSION / 1e4,
                       help=f"N/cm^2: PCSA = F_max / this, and S_max of Q_E1N (default {SPECIFIC_TENSION / 1e4:.0f})")
    grasp.add_argument("--json", action="store_true")
    grasp.set_defaults(run=_human_grasp)
