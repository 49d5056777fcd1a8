"""`bimanual maps build|info|query|fuse|plot|export|check`: per-arm reachability maps."""

from __future__ import annotations

import json
from pathlib import Path

from bimanual.cli.common import (
    add_ray_option,
    emit,
    integer,
    number,
    pose_file,
    ray_cluster,
    ray_summary,
    read_json,
)
from bimanual.files import IMAGE_SUFFIXES, refuse_overwriting_inputs


def _maps_build(args) -> int:
    from bimanual.progress import Progress
    from bimanual.reachability.build import build_map, converged

    batches = -(-args.samples // args.batch)
    with ray_cluster(args) as cluster, Progress(batches, f"map of {args.robot} {args.arm}") as bar:
        reachability = build_map(args.robot, args.arm, args.output, voxel=args.voxel, directions=args.directions,
                                 rolls=args.rolls, samples=args.samples, batch_size=args.batch, seed=args.seed,
                                 workers=args.workers, self_collision=not args.no_self_collision,
                                 plain_batches=args.plain_batches, skip_after=args.skip_after, progress=bar,
                                 cluster=cluster)
    summary = ray_summary(reachability.summary(args.output), cluster)
    summary["converged"] = converged(reachability.coverage)
    emit(summary, args.json, lambda s: f"{s['output']}: {s['samples']} samples, {s['reachable_voxels']} reachable "
                                         f"voxels, {s['reached_cells']} cells reached"
                                         + ("" if s["converged"] else " (not converged: give more --samples)"))
    return 0


def _maps_info(args) -> int:
    from bimanual.reachability.maps import ReachabilityMap

    info = ReachabilityMap.load(args.file).summary(args.file)
    emit(info, args.json, lambda i: "\n".join(f"{k}: {v}" for k, v in i.items() if k not in ("world_T_base",)))
    return 0


def _maps_query(args) -> int:
    import numpy as np

    from bimanual.errors import InvalidInputError
    from bimanual.reachability.maps import ReachabilityMap

    refuse_overwriting_inputs(args.output, args.file, args.poses)
    source = Path(args.poses)
    if source.suffix == ".npy":
        try:
            poses = np.load(source, allow_pickle=False)
        except (OSError, ValueError) as error:
            raise InvalidInputError(f"{source}: not a readable .npy array ({error})") from None
    elif source.suffix == ".json":
        try:
            poses = np.asarray(read_json(source), dtype=float)
        except (TypeError, ValueError):
            raise InvalidInputError(f"{source}: the poses must be numbers, (N, 4, 4) world_T_tcp") from None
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


def _maps_fuse(args) -> int:
    import time

    from bimanual.reachability.fusion import FusionMaps
    from bimanual.reachability.maps import ReachabilityMap

    if args.output:
        refuse_overwriting_inputs(args.output, args.left, args.right, args.grasp_left, args.grasp_right)
    left, right = ReachabilityMap.load(args.left, lazy=True), ReachabilityMap.load(args.right, lazy=True)
    hand_1, hand_2 = (pose_file(Path(path), "world_T_tcp") for path in (args.grasp_left, args.grasp_right))
    maps = FusionMaps(left, right)

    def fuse():
        if args.mode == "constrained":
            return maps.constrained(hand_1, hand_2)
        return maps.unconstrained(hand_1, hand_2, keep_cells=args.output is not None)

    # the first run also loads the compiled kernels (the maps' columns were read above)
    runs = []
    for _ in range(2):
        fused = None                              # the first run's cells go before the second's come
        start = time.perf_counter()
        fused = fuse()
        runs.append(time.perf_counter() - start)
    if args.output:
        fused.to_map(left).save(args.output)
    summary = {"mode": args.mode, "voxels": fused.voxels, "volume_m3": fused.volume, "seconds": runs[1],
               "first_run_seconds": runs[0]}
    emit(summary, args.json, lambda s: f"{s['mode']} fusion: {s['voxels']} voxels, {s['volume_m3']:.4f} m^3, "
                                         f"{s['seconds'] * 1e3:.2f} ms ({s['first_run_seconds'] * 1e3:.0f} ms the "
                                         "first time, loading the compiled kernels)")
    return 0


def _maps_plot(args) -> int:
    from bimanual.reachability.maps import ReachabilityMap
    from bimanual.reachability.plot import plot_capability_slices

    output = args.output or str(Path(args.file).with_suffix(".png"))
    refuse_overwriting_inputs(output, args.file)
    plot_capability_slices(ReachabilityMap.load(args.file), output, slices=args.slices)
    print(f"capability slices written to {output}")
    return 0


def _maps_export(args) -> int:
    from bimanual.reachability.maps import ReachabilityMap
    from bimanual.reachability.reuleaux import export_reuleaux

    refuse_overwriting_inputs(args.reuleaux, args.file)
    spheres, poses = export_reuleaux(ReachabilityMap.load(args.file), args.reuleaux)
    print(f"{spheres} spheres and {poses} poses written to {args.reuleaux} (reuleaux layout)")
    return 0


def _maps_check(args) -> int:
    from bimanual.errors import InvalidInputError
    from bimanual.kinematics.robots import robot_setup, setup_names
    from bimanual.progress import Progress
    from bimanual.reachability.build import arm_identity
    from bimanual.reachability.ik_check import ik_check
    from bimanual.reachability.maps import ReachabilityMap

    raw = ReachabilityMap.load(args.file)
    if args.setup is None and raw.identity.robot not in setup_names():
        raise InvalidInputError(f"{args.file}: a map of the setup {raw.identity.robot!r}, not a bundled one; give its "
                                "setup file (--setup F.json)")
    setup = robot_setup(args.setup or raw.identity.robot)
    reachability = ReachabilityMap.load(args.file, arm_identity(setup, raw.identity.arm))
    with Progress(args.poses, "IK check") as bar:
        result = ik_check(reachability, setup, raw.identity.arm, count=args.poses, seed=args.seed, progress=bar)
    summary = {"poses": result.poses, "accuracy": result.accuracy, "false_positives": result.false_positives,
               "false_negatives": result.false_negatives, "ik_reachable": result.ik_reachable}
    emit(summary, args.json, lambda s: (f"{s['poses']} poses: accuracy {100 * s['accuracy']:.1f} %, false positives "
                                          f"{100 * s['false_positives']:.1f} %, false negatives "
                                          f"{100 * s['false_negatives']:.1f} %"))
    return 0


def add_commands(commands) -> None:
    from bimanual import defaults

    maps = commands.add_parser("maps", help="per-arm 6D reachability maps").add_subparsers(dest="action", metavar="ACTION")
    build_map = maps.add_parser("build", help="build (or resume) the reachability map of one arm",
                                description="Samples joint configurations (uniformly, and by exploring around the ones "
                                            "that found new cells) in batches on all local cores, and marks the "
                                            "(voxel, approach direction, roll) cells the TCP reaches, until converged "
                                            "(the samples after the first quarter added under 1 % of the cells) or "
                                            "--samples; checkpoints to --output, so an interrupted build resumes.")
    build_map.add_argument("--setup", "--robot", dest="robot", metavar="SETUP", required=True,
                           help="a bundled setup ('bimanual robots list') or your setup file F.json "
                                "(docs/own-robot.md); --robot: the same")
    build_map.add_argument("--arm", required=True, help="left or right")
    build_map.add_argument("--voxel", type=number(0.001, 1.0), default=defaults.MAP_VOXEL, help=f"voxel side, m (default {defaults.MAP_VOXEL})")
    build_map.add_argument("--directions", type=integer(1, 10_000), default=defaults.MAP_DIRECTIONS,
                           help=f"approach directions (default {defaults.MAP_DIRECTIONS})")
    build_map.add_argument("--rolls", type=integer(1, 360), default=defaults.MAP_ROLLS, help=f"roll bins per direction (default {defaults.MAP_ROLLS})")
    build_map.add_argument("--samples", type=integer(1), default=defaults.MAP_SAMPLES,
                           help="stop at the batch that reaches this many configurations (default 2 billion; "
                                "the build stops earlier when converged)")
    build_map.add_argument("--batch", type=integer(1, 10_000_000), default=defaults.MAP_BATCH_SIZE,
                           help=f"configurations per batch (default {defaults.MAP_BATCH_SIZE})")
    build_map.add_argument("--plain-batches", type=integer(0), default=defaults.MAP_PLAIN_BATCHES,
                           help="batches of plain samples before orbits of the first joint start "
                                f"(default {defaults.MAP_PLAIN_BATCHES})")
    build_map.add_argument("--seed", type=integer(0), default=0)
    build_map.add_argument("--workers", type=integer(1, 1024), default=None, help="threads (default: all local cores)")
    build_map.add_argument("--no-self-collision", action="store_true",
                           help="keep self-colliding samples (default: drop them, by a conservative sphere cover)")
    build_map.add_argument("--skip-after", type=integer(0), default=defaults.MAP_SKIP_AFTER,
                           help="stop testing a voxel and approach direction with no cell reached once this many "
                                f"samples there self-collided (default {defaults.MAP_SKIP_AFTER}; 0: never)")
    build_map.add_argument("--output", required=True, help="the map file (HDF5)")
    build_map.set_defaults(output_suffixes=(".h5", ".hdf5"))
    build_map.add_argument("--json", action="store_true")
    add_ray_option(build_map)
    build_map.set_defaults(run=_maps_build)
    info = maps.add_parser("info", help="what a map file holds")
    info.add_argument("file")
    info.add_argument("--json", action="store_true")
    info.set_defaults(run=_maps_info)
    query = maps.add_parser("query", help="reachable? and the reachability index, for TCP poses (N, 4, 4)")
    query.add_argument("file")
    query.add_argument("poses", help="POSES.npy or POSES.json, world_T_tcp (N, 4, 4)")
    query.add_argument("--output", required=True, help="OUT.npz (arrays reachable, index) or OUT.json")
    query.set_defaults(output_suffixes=(".npz", ".json"))
    query.set_defaults(run=_maps_query)
    fuse = maps.add_parser("fuse", help="bimanual volume of a two-hand grasp: fuse the two arms' maps",
                           description="Sundaram et al.'s Alg. 3 (constrained: the object only translates) and Alg. 4 "
                                       "(unconstrained: any rotation). G1/G2 hold the hands' 4x4 TCP poses in the "
                                       "setup's world frame. 'seconds' times the fusion alone, maps loaded and "
                                       "kernels ready; 'first_run_seconds' the first run, which also loads the "
                                       "compiled kernels and reads the maps' columns from disk.")
    fuse.add_argument("left")
    fuse.add_argument("right")
    fuse.add_argument("--grasp-left", required=True, help="G1.json: world_T_tcp of the left hand")
    fuse.add_argument("--grasp-right", required=True, help="G2.json: world_T_tcp of the right hand")
    fuse.add_argument("--mode", choices=("constrained", "unconstrained"), default="unconstrained")
    fuse.add_argument("--output", default=None, help="write the fused map (HDF5)")
    fuse.set_defaults(output_suffixes=(".h5", ".hdf5"))
    fuse.add_argument("--json", action="store_true")
    fuse.set_defaults(run=_maps_fuse)
    plot = maps.add_parser("plot", help="slices of the capability map (reachability index) to PNG")
    plot.add_argument("file")
    plot.add_argument("--output", default=None, help="PNG (default: the map's name with .png)")
    plot.set_defaults(output_suffixes=IMAGE_SUFFIXES)
    plot.add_argument("--slices", type=integer(1, 100), default=6, help="horizontal slices (default 6)")
    plot.set_defaults(run=_maps_plot)
    export = maps.add_parser("export", help="write a map in reuleaux's HDF5 layout")
    export.add_argument("file")
    export.add_argument("--reuleaux", required=True, help="output HDF5 file")
    export.set_defaults(run=_maps_export)
    check = maps.add_parser("check", help="compare a map with IK on sampled poses (accuracy, false +/-)")
    check.add_argument("file")
    check.add_argument("--setup", default=None, help="the map's setup file F.json, for a map of your own robot "
                       "(default: the bundled setup the map names)")
    check.add_argument("--poses", type=integer(1, 10_000_000), default=400, help="test poses, half from FK, half uniform (default 400)")
    check.add_argument("--seed", type=integer(0), default=0)
    check.add_argument("--json", action="store_true")
    check.set_defaults(run=_maps_check)
