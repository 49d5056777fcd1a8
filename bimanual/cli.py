"""The `bimanual` command. Each subcommand imports what it needs when it runs, so that
`bimanual --help` and `bimanual quality` start fast (no pinocchio, open3d or fcl)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from importlib import resources
from pathlib import Path

EXAMPLE_GRASP = "example_grasp.json"

QUALITY_HELP = """\
Grasp quality of one contact set, or of a JSON list of them (then the output is a list in
the same order). A contact set:

  {"contacts": [{"position": [x, y, z], "normal": [nx, ny, nz], "actuator": 0}, ...],
   "friction": 0.5, "center_of_mass": [0, 0, 0], "torque_scale": 0.1,
   "cone_edges": 8, "force_limits": [1.0, ...], "direction": [fx, fy, fz, tx, ty, tz]}

Only "contacts" and "friction" are required. Positions in metres, normals point into the
object, force limits in newtons (default 1): they bound each contact's normal force
(Sundaram et al.'s realizable normal force), or its magnitude with "force_limit_kind":
"magnitude". Missing actuators mean one actuator per contact. Defaults: center_of_mass =
origin; torque_scale rho = the largest distance from the centre of mass to a contact (give
the object's radius when you know it); cone_edges = 8 (0 = exact circular cones). A contact
may override "friction", and give "torsional_friction" (soft finger, metres), "force_limit",
"link" and "finger" (contacts of one finger make one polygon vertex; the first three fingers
span the polygon's plane). "wrench" (an external wrench, N and N m) adds Q_C3; "object" (a
catalogue object) adds Q-alpha - Q-alpha_OWS along "direction".

Reported: force closure; Q-epsilon of GWS_S (sum of forces limited), GWS_F (each contact
limited) and GWS_U (each actuator limited); Q-alpha along "direction" when given; the
metrics Q_A1, Q_A2, Q_A3, Q_B1, Q_B3, Q_C1, Q_C2 (seed 001, Table 1; unit force magnitudes,
as the paper defines them) and their grades against the published thresholds (Table 7,
percentiles; grades of Table 5). Without FILE, the bundled example grasp is analysed.
"""


def _read_json(path: Path):
    from bimanual.errors import InvalidInputError

    try:
        text = path.read_text()
    except FileNotFoundError:
        raise InvalidInputError(f"{path}: no such file") from None
    except OSError as error:
        raise InvalidInputError(f"{path}: cannot be read ({error.strerror})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise InvalidInputError(f"{path}: not valid JSON ({error.msg} at line {error.lineno})") from None


def _format_table(report: dict) -> str:
    lines = []
    if "name" in report:
        lines.append(f"grasp: {report['name']}")
    lines.append(f"contacts: {report['contacts']}, actuators: {report['actuators']}, "
                 f"torque scale rho: {report['torque_scale']:.6g} m, cone edges: "
                 f"{report['cone_edges'] or 'exact'}, force limits bound the {report['force_limit_kind']} force")
    lines.append(f"force closure: {'yes' if report['force_closure'] else 'no'}")
    lines.append(f"{'':12}{'GWS_S':>12}{'GWS_F':>12}{'GWS_U':>12}")
    lines.append(f"{'epsilon':12}" + "".join(f"{report['epsilon'][k]:12.6g}" for k in "SFU"))
    if "q_alpha" in report:
        lines.append(f"{'Q-alpha':12}" + "".join(f"{report['q_alpha'][k]:12.6g}" for k in "SFU"))
    if "q_alpha_relative" in report:
        lines.append(f"{'- Q-a_OWS':12}" + "".join(f"{report['q_alpha_relative'][k]:12.6g}" for k in "SFU")
                     + f"   (Q-alpha_OWS of {report['object']}: {report['q_alpha_ows']:.6g})")
    lines.append(f"{'metric':12}{'value':>12}  grade")
    for name, value in report["metrics"].items():
        lines.append(f"{name:12}{value:12.6g}  {report['grades'].get(name, '')}")
    return "\n".join(lines)


def _quality(args) -> int:
    from bimanual.grasp.evaluate import evaluate_json

    if args.file is None:
        spec = json.loads(resources.files("bimanual.data").joinpath(EXAMPLE_GRASP).read_text())
    else:
        spec = _read_json(Path(args.file))
    if isinstance(spec, list):
        if not spec:
            from bimanual.errors import InvalidInputError
            raise InvalidInputError("the file holds an empty list of contact sets")
        reports = []
        for index, item in enumerate(spec):
            try:
                reports.append(evaluate_json(item))
            except Exception as error:
                error.args = (f"contact set {index}: {error}",)
                raise
        output = reports
    else:
        output = evaluate_json(spec)
    if args.json:
        print(json.dumps(output, indent=2))
    else:
        print("\n\n".join(_format_table(r) for r in (output if isinstance(output, list) else [output])))
    return 0


def _print(value, as_json: bool, table=None) -> None:
    if as_json or table is None:
        print(json.dumps(value, indent=2))
    else:
        print(table(value))


def _hands_list(args) -> int:
    from bimanual.kinematics.hands import hand_model, hand_spec_names

    rows = []
    for name in hand_spec_names():
        model = hand_model(name)
        rows.append({"name": name, "robot": model.spec.robot, "urdf": model.urdf, "root_frame": model.spec.root_frame,
                     "tcp_frame": model.spec.root_frame, "joints": list(model.spec.joints),
                     "actuators": len(model.spec.actuators), "closure_rule": model.spec.closure_rule,
                     "torque_limits": model.spec.torque_limits, "torque_source": model.spec.torque_source})
    _print(rows, args.json, lambda rs: "\n".join(f"{r['name']:16} {r['robot']:20} {len(r['joints']):3} joints  "
                                                  f"{r['actuators']:3} actuators  {r['closure_rule']}" for r in rs))
    return 0


def _robots_list(args) -> int:
    from bimanual.kinematics.robots import robot_setup, setup_names

    def line(row):
        arms = ", ".join(f"{name}: {len(arm['joints'])} joints -> {arm['tcp_frame']}" for name, arm in row["arms"].items())
        return f"{row['name']:12} {arms}  ({row['self_collision_pairs']} self-collision pairs)"

    rows = [robot_setup(name).describe() for name in setup_names()]
    _print(rows, args.json, lambda rs: "\n".join(line(r) for r in rs))
    return 0


def _objects_list(args) -> int:
    from bimanual.geometry.objects import catalogue, catalogue_object

    rows = []
    for name in sorted(catalogue()):
        item = catalogue_object(name)
        rows.append({"name": name, "mesh": item.mesh_path(), "mass": item.mass,
                     "center_of_mass": [float(v) for v in item.center_of_mass], "friction": item.friction,
                     "size": [float(v) for v in item.size], "radius": item.radius, "source": item.source})
    _print(rows, args.json, lambda rs: "\n".join(
        f"{r['name']:18} {r['mass']:6.3f} kg  mu {r['friction']:.2f}  size {' x '.join(f'{v * 1000:.0f}' for v in r['size'])} mm"
        for r in rs))
    return 0


def _number_list(text: str, what: str) -> tuple[float, ...]:
    from bimanual.errors import InvalidInputError

    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise InvalidInputError(f"{what} must be numbers separated by commas, got {text!r}") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise InvalidInputError(f"{what} must be finite numbers")
    return values


def _grasps_build(args) -> int:
    from bimanual.errors import InvalidInputError
    from bimanual.geometry.objects import MESH_SUFFIXES
    from bimanual.progress import Progress
    from bimanual.synthesis.approach import ApproachParameters
    from bimanual.synthesis.build import build_grasps

    obj = args.object
    if Path(obj).suffix.lower() in MESH_SUFFIXES:
        obj = {"mesh": obj, "scale": args.scale, "mass": args.mass, "density": args.density,
               "friction": args.friction, "name": Path(obj).stem}
    elif any(v is not None for v in (args.mass, args.density)):
        raise InvalidInputError("--mass and --density are for mesh files; catalogue objects have their own")
    defaults = ApproachParameters()
    parameters = ApproachParameters(
        delta=args.delta,
        alphas=_number_list(args.alphas, "--alphas") if args.alphas else defaults.alphas,
        azimuths=args.azimuths,
        standoffs=_number_list(args.standoffs, "--standoffs") if args.standoffs else defaults.standoffs,
        rolls=_number_list(args.rolls, "--rolls") if args.rolls else defaults.rolls,
        preshapes=tuple(args.preshapes.split(",")) if args.preshapes else None)
    if parameters.delta <= 0 or parameters.azimuths < 1 or any(a < 0 or a > math.pi / 2 for a in parameters.alphas):
        raise InvalidInputError("--delta must be > 0, --azimuths >= 1, and --alphas within [0, pi/2] rad")
    label = obj if isinstance(obj, str) else obj["name"]
    with Progress(args.grasps, f"{args.hand} on {label}") as bar:
        summary = build_grasps(args.hand, obj, args.db, args.grasps, seed=args.seed, parameters=parameters,
                               workers=args.workers, batch=args.batch, progress=bar)
    _print(summary, args.json, lambda s: (f"{s['force_closure']} force-closure grasps from {s['grasps']} closed grasps "
                                          f"of {s['hypotheses']} hypotheses (of {s['hypotheses_total']}), "
                                          f"{s['seconds']:.1f} s of work"))
    return 0


def _grasps_export(args) -> int:
    from bimanual.db import GraspDatabase
    from bimanual.export import export_document, write_export

    with GraspDatabase(args.db, create=False) as database:
        document = export_document(database, args.hand, args.object)
    kind = write_export(document, args.output)
    print(f"{len(document['grasps'])} grasps of {args.hand} on {args.object} written to {args.output} ({kind})")
    return 0


def _grasps_stats(args) -> int:
    from bimanual.db import GraspDatabase
    from bimanual.stats import analyse, format_report
    from bimanual.viz import plot_metric_distributions

    with GraspDatabase(args.db, create=False) as database:
        report, table = analyse(database, args.hand, args.object)
    plot = args.plot or str(Path(args.db).with_suffix(".metrics.png"))
    thresholds = {name: (row["p10"], row["p90"]) for name, row in report["variability"].items()
                  if row["p90"] > row["p10"]}
    plot_metric_distributions(table, thresholds, plot, title=f"{Path(args.db).name}: {report['grasps']} grasps")
    report["plot"] = plot
    _print(report, args.json, lambda r: format_report(r) + f"\n\nmetric distributions: {plot}")
    return 0


def _maps_build(args) -> int:
    from bimanual.progress import Progress
    from bimanual.reachability.build import build_map, converged

    batches = -(-args.samples // args.batch)
    with Progress(batches, f"map of {args.robot} {args.arm}") as bar:
        reachability = build_map(args.robot, args.arm, args.output, voxel=args.voxel, directions=args.directions,
                                 rolls=args.rolls, samples=args.samples, batch_size=args.batch, seed=args.seed,
                                 workers=args.workers, self_collision=not args.no_self_collision,
                                 plain_batches=args.plain_batches, progress=bar)
    summary = _map_info(reachability, args.output)
    summary["converged"] = converged(reachability.coverage)
    _print(summary, args.json, lambda s: f"{s['output']}: {s['samples']} samples, {s['reachable_voxels']} reachable "
                                         f"voxels, {s['reached_cells']} cells reached"
                                         + ("" if s["converged"] else " (not converged: give more --samples)"))
    return 0


def _map_info(reachability, path) -> dict:
    identity, grid = reachability.identity, reachability.grid
    index = reachability.reachability_index()
    return {"output": str(path), "robot": identity.robot, "arm": identity.arm, "urdf": identity.urdf,
            "tcp_frame": identity.tcp_frame, "joints": identity.joints, "fixed_joints": identity.fixed_joints,
            "world_T_base": identity.world_T_base.tolist(), "voxel": grid.voxel,
            "directions": reachability.bins.directions, "rolls": reachability.bins.rolls,
            "bounds": [grid.lower.tolist(), grid.upper.tolist()], "reachable_voxels": int((index > 0).sum()),
            "reached_cells": int(reachability.reached_cells()), "samples": reachability.samples,
            "self_collision": reachability.self_collision}


def _maps_info(args) -> int:
    from bimanual.reachability.maps import ReachabilityMap

    info = _map_info(ReachabilityMap.load(args.file), args.file)
    _print(info, args.json, lambda i: "\n".join(f"{k}: {v}" for k, v in i.items() if k not in ("world_T_base",)))
    return 0


def _maps_query(args) -> int:
    import numpy as np

    from bimanual.errors import InvalidInputError
    from bimanual.reachability.maps import ReachabilityMap

    source = Path(args.poses)
    if source.suffix == ".npy":
        try:
            poses = np.load(source, allow_pickle=False)
        except (OSError, ValueError) as error:
            raise InvalidInputError(f"{source}: not a readable .npy array ({error})") from None
    elif source.suffix == ".json":
        poses = np.asarray(_read_json(source), dtype=float)
    else:
        raise InvalidInputError(f"{source}: give poses as .npy or .json, (N, 4, 4)")
    reachable, index = ReachabilityMap.load(args.file).query(poses)
    output = Path(args.output)
    if output.suffix == ".npz":
        np.savez(output, reachable=reachable, index=index)
    elif output.suffix == ".json":
        output.write_text(json.dumps({"reachable": reachable.tolist(), "index": index.tolist()}))
    else:
        raise InvalidInputError(f"{output}: write the answer as .npz or .json")
    print(f"{int(reachable.sum())} of {len(reachable)} poses reachable; written to {output}")
    return 0


def _read_pose(path: str):
    import numpy as np

    from bimanual.errors import InvalidInputError

    data = _read_json(Path(path))
    if isinstance(data, dict):
        data = data.get("world_T_tcp", data.get("pose"))
    pose = np.asarray(data, dtype=float) if data is not None else np.zeros(0)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)) or not np.allclose(pose[3], [0, 0, 0, 1]) \
            or not np.allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-6):
        raise InvalidInputError(f"{path}: needs a 4x4 homogeneous TCP pose (a list of 4 rows, or {{\"world_T_tcp\": ...}})")
    return pose


def _maps_fuse(args) -> int:
    import time

    import numpy as np

    from bimanual.reachability.fusion import FusionMaps
    from bimanual.reachability.maps import ReachabilityMap

    left, right = ReachabilityMap.load(args.left), ReachabilityMap.load(args.right)
    hand_1, hand_2 = _read_pose(args.grasp_left), _read_pose(args.grasp_right)
    maps = FusionMaps(left, right)
    start = time.perf_counter()
    if args.mode == "constrained":
        fused = maps.constrained(hand_1, hand_2)
    else:
        fused = maps.unconstrained(hand_1, hand_2, keep_cells=args.output is not None)
    seconds = time.perf_counter() - start
    if args.output:
        cells = np.zeros((left.bins.count, left.grid.count), dtype=bool)
        if fused.cells is None:
            cells[fused.orientation] = fused.occupied
        else:
            cells = fused.cells
        identity = left.identity
        reached = np.packbits(cells.T, axis=1, bitorder="little")
        ReachabilityMap(identity, left.grid, left.bins, reached, left.samples).save(args.output)
    summary = {"mode": args.mode, "voxels": fused.voxels, "volume_m3": fused.volume, "seconds": seconds}
    _print(summary, args.json, lambda s: f"{s['mode']} fusion: {s['voxels']} voxels, {s['volume_m3']:.4f} m^3, "
                                         f"{s['seconds'] * 1e3:.2f} ms")
    return 0


def _maps_plot(args) -> int:
    from bimanual.reachability.maps import ReachabilityMap
    from bimanual.reachability.plot import plot_capability_slices

    output = args.output or str(Path(args.file).with_suffix(".png"))
    plot_capability_slices(ReachabilityMap.load(args.file), output, slices=args.slices)
    print(f"capability slices written to {output}")
    return 0


def _maps_export(args) -> int:
    from bimanual.reachability.export import export_reuleaux
    from bimanual.reachability.maps import ReachabilityMap

    spheres, poses = export_reuleaux(ReachabilityMap.load(args.file), args.reuleaux)
    print(f"{spheres} spheres and {poses} poses written to {args.reuleaux} (reuleaux layout)")
    return 0


def _maps_check(args) -> int:
    from bimanual.kinematics.robots import robot_setup
    from bimanual.progress import Progress
    from bimanual.reachability.build import arm_identity
    from bimanual.reachability.ik_check import ik_check
    from bimanual.reachability.maps import ReachabilityMap

    raw = ReachabilityMap.load(args.file)
    setup = robot_setup(raw.identity.robot)
    reachability = ReachabilityMap.load(args.file, arm_identity(setup, raw.identity.arm))
    with Progress(args.poses, "IK check") as bar:
        result = ik_check(reachability, setup, raw.identity.arm, count=args.poses, seed=args.seed, progress=bar)
    summary = {"poses": result.poses, "accuracy": result.accuracy, "false_positives": result.false_positives,
               "false_negatives": result.false_negatives, "ik_reachable": result.ik_reachable}
    _print(summary, args.json, lambda s: (f"{s['poses']} poses: accuracy {100 * s['accuracy']:.1f} %, false positives "
                                          f"{100 * s['false_positives']:.1f} %, false negatives "
                                          f"{100 * s['false_negatives']:.1f} %"))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bimanual",
        description="Dual-arm grasp planning with physically meaningful wrench-space analysis.",
    )
    from bimanual import __version__
    parser.add_argument("--version", action="version", version=f"bimanual {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    quality = commands.add_parser("quality", help="grasp quality of contact sets (no robot needed)",
                                  description=QUALITY_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    quality.add_argument("file", nargs="?", metavar="FILE.json", help="contact set(s); default: the bundled example")
    quality.add_argument("--json", action="store_true", help="print JSON instead of a table")
    quality.set_defaults(run=_quality)

    hands = commands.add_parser("hands", help="the bundled hand models").add_subparsers(dest="action", metavar="ACTION")
    listing = hands.add_parser("list", help="name, URDF, root frame, joints, actuation and torque limits")
    listing.add_argument("--json", action="store_true")
    listing.set_defaults(run=_hands_list)

    robots = commands.add_parser("robots", help="the bundled dual-arm setups").add_subparsers(dest="action", metavar="ACTION")
    listing = robots.add_parser("list", help="name, URDF, world and TCP frames, arm joints, self-collision pairs")
    listing.add_argument("--json", action="store_true")
    listing.set_defaults(run=_robots_list)

    objects = commands.add_parser("objects", help="the bundled objects").add_subparsers(dest="action", metavar="ACTION")
    listing = objects.add_parser("list", help="name, mesh, mass, centre of mass, friction")
    listing.add_argument("--json", action="store_true")
    listing.set_defaults(run=_objects_list)

    grasps = commands.add_parser("grasps", help="the force-closure grasp database").add_subparsers(
        dest="action", metavar="ACTION")
    build = grasps.add_parser("build", help="synthesise force-closure grasps of a hand on an object into a database",
                              description="Approach rays (seed 001 Table 6 parameters), closure with FCL, evaluation "
                                          "with realizable forces; only force-closure grasps are stored. Rerunning the "
                                          "same command continues a killed build to the target count.")
    build.add_argument("--hand", required=True, help="a hand of 'bimanual hands list'")
    build.add_argument("--object", required=True,
                       help="an object of 'bimanual objects list', or a mesh file (STL, OBJ, PLY, GLB, DAE)")
    build.add_argument("--scale", type=float, default=1.0, help="mesh file units to metres (e.g. 0.001 for mm)")
    build.add_argument("--mass", type=float, default=None, help="mesh file: the object's mass, kg")
    build.add_argument("--density", type=float, default=None, help="mesh file: density, kg/m^3 (instead of --mass)")
    build.add_argument("--friction", type=float, default=0.5, help="mesh file: friction coefficient (default 0.5)")
    build.add_argument("--delta", type=float, default=0.01, help="approach grid spacing, m (seed 001 Table 6: 0.01)")
    build.add_argument("--alphas", default=None, help="approach tilts, rad, comma-separated (default 0,pi/6,pi/3)")
    build.add_argument("--azimuths", type=int, default=4, help="directions per tilt > 0 (default 4)")
    build.add_argument("--standoffs", default=None, help="standoffs theta, m (default 0.01,0.02)")
    build.add_argument("--rolls", default=None, help="rolls about the approach, rad (default 0,pi/2,pi,3pi/2)")
    build.add_argument("--preshapes", default=None, help="preshape names, comma-separated (default: all)")
    build.add_argument("--db", required=True, help="SQLite file (created if missing)")
    build.add_argument("--grasps", type=int, required=True, help="target number of force-closure grasps")
    build.add_argument("--seed", type=int, default=0, help="order of the hypotheses (default 0)")
    build.add_argument("--workers", type=int, default=None, help="processes (default: all local cores)")
    build.add_argument("--batch", type=int, default=16, help="hypotheses per transaction (default 16)")
    build.add_argument("--json", action="store_true", help="print the summary as JSON")
    build.set_defaults(run=_grasps_build)
    export = grasps.add_parser("export", help="write the grasps of a hand on an object to JSON, HDF5 or CSV")
    export.add_argument("--db", required=True)
    export.add_argument("--hand", required=True)
    export.add_argument("--object", required=True)
    export.add_argument("--output", required=True, help="F.json, F.h5 or F.csv (format by suffix)")
    export.set_defaults(run=_grasps_export)
    stats = grasps.add_parser("stats", help="variability table (seed 001 Table 7), correlations (Table 8), a PNG")
    stats.add_argument("--db", required=True)
    stats.add_argument("--hand", default=None, help="only this hand (default: all)")
    stats.add_argument("--object", default=None, help="only this object (default: all)")
    stats.add_argument("--plot", default=None, help="PNG of the metric distributions (default: DB.metrics.png)")
    stats.add_argument("--json", action="store_true")
    stats.set_defaults(run=_grasps_stats)

    maps = commands.add_parser("maps", help="per-arm 6D reachability maps").add_subparsers(dest="action", metavar="ACTION")
    build_map = maps.add_parser("build", help="build (or resume) the reachability map of one arm",
                                description="Samples joint configurations (uniformly, and by exploring around the ones "
                                            "that found new cells) in batches on all local cores, and marks the "
                                            "(voxel, approach direction, roll) cells the TCP reaches, until converged "
                                            "(the samples after the first quarter added under 1 % of the cells) or "
                                            "--samples; checkpoints to --output, so an interrupted build resumes.")
    build_map.add_argument("--robot", required=True, help="a setup of 'bimanual robots list'")
    build_map.add_argument("--arm", required=True, help="left or right")
    build_map.add_argument("--voxel", type=float, default=0.05, help="voxel side, m (default 0.05)")
    build_map.add_argument("--directions", type=int, default=200, help="approach directions (default 200)")
    build_map.add_argument("--rolls", type=int, default=50, help="roll bins per direction (default 50)")
    build_map.add_argument("--samples", type=int, default=2_000_000_000,
                           help="stop at the batch that reaches this many configurations (default 2 billion; "
                                "the build stops earlier when converged)")
    build_map.add_argument("--batch", type=int, default=1_000_000, help="configurations per batch (default 1000000)")
    build_map.add_argument("--plain-batches", type=int, default=200,
                           help="batches of plain samples before orbits of the first joint start (default 200)")
    build_map.add_argument("--seed", type=int, default=0)
    build_map.add_argument("--workers", type=int, default=None, help="threads (default: all local cores)")
    build_map.add_argument("--no-self-collision", action="store_true",
                           help="keep self-colliding samples (default: drop them, by a conservative sphere cover)")
    build_map.add_argument("--output", required=True, help="the map file (HDF5)")
    build_map.add_argument("--json", action="store_true")
    build_map.set_defaults(run=_maps_build)
    info = maps.add_parser("info", help="what a map file holds")
    info.add_argument("file")
    info.add_argument("--json", action="store_true")
    info.set_defaults(run=_maps_info)
    query = maps.add_parser("query", help="reachable? and the reachability index, for TCP poses (N, 4, 4)")
    query.add_argument("file")
    query.add_argument("poses", help="POSES.npy or POSES.json, world_T_tcp (N, 4, 4)")
    query.add_argument("--output", required=True, help="OUT.npz (arrays reachable, index) or OUT.json")
    query.set_defaults(run=_maps_query)
    fuse = maps.add_parser("fuse", help="bimanual volume of a two-hand grasp: fuse the two arms' maps",
                           description="Seed 003 Alg. 3 (constrained: the object only translates) and Alg. 4 "
                                       "(unconstrained: any rotation). G1/G2 hold the hands' 4x4 TCP poses in the "
                                       "setup's world frame. 'seconds' times the fusion alone, maps loaded.")
    fuse.add_argument("left")
    fuse.add_argument("right")
    fuse.add_argument("--grasp-left", required=True, help="G1.json: world_T_tcp of the left hand")
    fuse.add_argument("--grasp-right", required=True, help="G2.json: world_T_tcp of the right hand")
    fuse.add_argument("--mode", choices=("constrained", "unconstrained"), default="unconstrained")
    fuse.add_argument("--output", default=None, help="write the fused map (HDF5)")
    fuse.add_argument("--json", action="store_true")
    fuse.set_defaults(run=_maps_fuse)
    plot = maps.add_parser("plot", help="slices of the capability map (reachability index) to PNG")
    plot.add_argument("file")
    plot.add_argument("--output", default=None, help="PNG (default: the map's name with .png)")
    plot.add_argument("--slices", type=int, default=6, help="horizontal slices (default 6)")
    plot.set_defaults(run=_maps_plot)
    export = maps.add_parser("export", help="write a map in reuleaux's HDF5 layout")
    export.add_argument("file")
    export.add_argument("--reuleaux", required=True, help="output HDF5 file")
    export.set_defaults(run=_maps_export)
    check = maps.add_parser("check", help="compare a map with IK on sampled poses (accuracy, false +/-)")
    check.add_argument("file")
    check.add_argument("--poses", type=int, default=400, help="test poses, half from FK, half uniform (default 400)")
    check.add_argument("--seed", type=int, default=0)
    check.add_argument("--json", action="store_true")
    check.set_defaults(run=_maps_check)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "run", None) is None:
        parser.print_help()
        return 0 if args.command is None else 2
    from bimanual.errors import BimanualError

    try:
        return args.run(args)
    except BimanualError as error:
        print(f"bimanual: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("bimanual: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
