"""`bimanual hands|robots|objects list`: the bundled models and objects."""

from __future__ import annotations

from bimanual.cli.common import emit


def _hands_list(args) -> int:
    from bimanual.kinematics.hands import hand_model, hand_spec_names

    rows = []
    for name in hand_spec_names():
        model = hand_model(name)
        rows.append({"name": name, "robot": model.spec.robot, "urdf": model.urdf, "root_frame": model.spec.root_frame,
                     "joints": list(model.spec.joints),
                     "actuators": len(model.spec.actuators), "closure_rule": model.spec.closure_rule,
                     "torque_limits": model.spec.torque_limits,
                     "motor_limits": {motor: limit for motor, limit in model.spec.motors.values()},
                     "torque_source": model.spec.torque_source, "limits_source": model.spec.limits_source,
                     "opening": model.spec.opening, "opening_source": model.spec.opening_source or None})
    emit(rows, args.json, lambda rs: "\n".join((f"{r['name']:20} {r['robot']:20} {len(r['joints']):3} joints  "
                                                  f"{r['actuators']:3} actuators  {r['closure_rule']:13} "
                                                  f"limits: {r['limits_source']:5}"
                                                  + ("" if r["opening"] is None else
                                                     f"  opening {1000 * r['opening']:.1f} mm")).rstrip() for r in rs))
    return 0


def _robots_list(args) -> int:
    from bimanual.kinematics.robots import robot_setup, setup_names

    def line(row):
        arms = ", ".join(f"{name}: {len(arm['joints'])} joints -> {arm['tcp_frame']}" for name, arm in row["arms"].items())
        example = row["example"] or {}
        shown = f"  example: --object {example['object']}" if example else ""
        if "object_pose" in example:
            shown += f" --object-pose {example['object_pose']}"
        return f"{row['name']:12} {arms}  ({row['self_collision_pairs']} self-collision pairs){shown}"

    rows = [robot_setup(name).describe() for name in (args.setup or setup_names())]
    emit(rows, args.json, lambda rs: "\n".join(line(r) for r in rs))
    return 0


def _objects_list(args) -> int:
    from bimanual.geometry.objects import catalogue, catalogue_object

    rows = []
    for name in sorted(catalogue()):
        item = catalogue_object(name)
        rows.append({"name": name, "mesh": item.mesh_path(), "mass": item.mass,
                     "center_of_mass": [float(v) for v in item.center_of_mass], "friction": item.friction,
                     "size": [float(v) for v in item.size], "radius": item.radius, "source": item.source})
    emit(rows, args.json, lambda rs: "\n".join(
        f"{r['name']:18} {r['mass']:6.3f} kg  mu {r['friction']:.2f}  size {' x '.join(f'{v * 1000:.0f}' for v in r['size'])} mm"
        for r in rs))
    return 0


def add_commands(commands) -> None:
    hands = commands.add_parser("hands", help="the bundled hand models").add_subparsers(dest="action", metavar="ACTION")
    listing = hands.add_parser("list", help="name, URDF, root frame, joints, actuation and torque limits")
    listing.add_argument("--json", action="store_true")
    listing.set_defaults(run=_hands_list)

    robots = commands.add_parser("robots", help="the bundled dual-arm setups").add_subparsers(dest="action", metavar="ACTION")
    listing = robots.add_parser("list", help="name, URDF, world and TCP frames, arm joints, self-collision pairs")
    listing.add_argument("--setup", action="append", default=[], metavar="SETUP",
                         help="only this setup: a bundled one or a setup file F.json (repeatable; default: the bundled)")
    listing.add_argument("--json", action="store_true")
    listing.set_defaults(run=_robots_list)

    objects = commands.add_parser("objects", help="the bundled objects").add_subparsers(dest="action", metavar="ACTION")
    listing = objects.add_parser("list", help="name, mesh, mass, centre of mass, friction")
    listing.add_argument("--json", action="store_true")
    listing.set_defaults(run=_objects_list)

