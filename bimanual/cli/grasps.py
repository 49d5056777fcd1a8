"""`bimanual grasps build|export|stats`: the force-closure grasp database."""

from __future__ import annotations

from pathlib import Path

from bimanual.cli.common import (
    add_object_options,
    add_ray_option,
    emit,
    integer,
    number,
    number_list,
    object_of,
    ray_cluster,
    ray_summary,
)


def _grasps_build(args) -> int:
    from bimanual.progress import Progress
    from bimanual.synthesis.approach import ApproachParameters
    from bimanual.synthesis.build import build_grasps

    obj = object_of(args)
    if args.hand == "myohand":
        return _human_build(args, obj)
    defaults = ApproachParameters()
    parameters = ApproachParameters(
        delta=args.delta,
        alphas=number_list(args.alphas, "--alphas") if args.alphas else defaults.alphas,
        azimuths=args.azimuths,
        standoffs=number_list(args.standoffs, "--standoffs") if args.standoffs else defaults.standoffs,
        rolls=number_list(args.rolls, "--rolls") if args.rolls else defaults.rolls,
        preshapes=tuple(args.preshapes.split(",")) if args.preshapes else None, order=args.order,
        alpha_sampling=args.alpha_sampling)
    label = obj if isinstance(obj, str) else obj.get("name", obj.get("catalogue"))
    with ray_cluster(args) as cluster, Progress(args.grasps, f"{args.hand} on {label}") as bar:
        summary = ray_summary(build_grasps(args.hand, obj, args.db, args.grasps, seed=args.seed, parameters=parameters,
                                           workers=args.workers, batch=args.batch, progress=bar, cluster=cluster),
                              cluster)
    emit(summary, args.json, lambda s: (f"{s['force_closure']} force-closure grasps from {s['grasps']} closed grasps "
                                        f"of {s['hypotheses']} hypotheses (of {s['hypotheses_total']}), "
                                        f"{s['seconds']:.1f} s of work"
                                        + (f", {s['ray_workers']} Ray workers" if "ray_workers" in s else "")))
    if summary["force_closure"] < args.grasps and summary["hypotheses"] >= summary["hypotheses_total"]:
        import sys

        print(f"bimanual: the hand has {summary['hypotheses_total']:,} approach hypotheses on this object, all "
              f"tried: {summary['force_closure']:,} force-closure grasps, fewer than the {args.grasps:,} asked "
              "(a finer --delta or more --alphas, --rolls or --standoffs make more)", file=sys.stderr)
    return 0


def _human_build(args, obj) -> int:
    """grasps build --hand myohand: MyoSuite's human hand (bimanual.human.build), one process."""
    from bimanual.errors import InvalidInputError
    from bimanual.human.build import build_human_grasps
    from bimanual.progress import Progress

    if args.ray is not None:
        raise InvalidInputError("--hand myohand builds in one process: leave out --ray")
    with Progress(args.grasps, f"myohand on {args.object}") as bar:
        summary = build_human_grasps(obj, args.db, args.grasps, seed=args.seed, progress=bar)
    emit(summary, args.json, lambda s: (f"{s['force_closure']} force-closure MyoHand grasps from {s['grasps']} closed "
                                        f"grasps of {s['hypotheses']} placements (of {s['hypotheses_total']}), "
                                        f"{s['seconds']:.1f} s of work"))
    return 0


def _grasps_export(args) -> int:
    from bimanual.db import GraspDatabase
    from bimanual.export import export_document, write_export
    from bimanual.files import refuse_overwriting_inputs

    refuse_overwriting_inputs(args.output, args.db)
    with GraspDatabase(args.db, create=False) as database:
        document = export_document(database, args.hand, args.object)
    kind = write_export(document, args.output)
    print(f"{len(document['grasps'])} grasps of {args.hand} on {args.object} written to {args.output} ({kind})")
    return 0


def _grasps_stats(args) -> int:
    from bimanual.db import GraspDatabase, writable
    from bimanual.stats import analyse, format_report
    from bimanual.viz import plot_metric_distributions

    with GraspDatabase(args.db, create=False) as database:
        report, table = analyse(database, args.hand, args.object)
    beside = Path(args.db).with_suffix(".metrics.png")          # else in the working folder
    plot = args.plot or str(beside if writable(beside.parent) else Path(beside.name))
    thresholds = {name: (row["p10"], row["p90"]) for name, row in report["variability"].items()
                  if row["p90"] > row["p10"]}
    plot_metric_distributions(table, thresholds, plot, title=f"{Path(args.db).name}: {report['grasps']} grasps")
    report["plot"] = plot
    emit(report, args.json, lambda r: format_report(r) + f"\n\nmetric distributions: {plot}")
    return 0


def add_commands(commands) -> None:
    from bimanual.defaults import GRASP_BATCH

    grasps = commands.add_parser("grasps", help="the force-closure grasp database").add_subparsers(
        dest="action", metavar="ACTION")
    build = grasps.add_parser("build", help="synthesise force-closure grasps of a hand on an object into a database",
                              description="Approach rays (the characterisation paper's Table 6 parameters), closure with FCL, evaluation "
                                          "with realizable forces; only force-closure grasps are stored. Rerunning the "
                                          "same command continues a killed build to the target count.")
    build.add_argument("--hand", required=True,
                       help="a hand of 'bimanual hands list', or myohand (MyoSuite's human hand)")
    add_object_options(build)
    build.add_argument("--delta", type=number(0.0005, 1.0), default=0.01, help="approach grid spacing, m (the characterisation paper's Table 6: 0.01)")
    build.add_argument("--alphas", default=None, help="approach tilts, rad, comma-separated (default 0,pi/6,pi/3)")
    build.add_argument("--alpha-sampling", choices=("grid", "uniform"), default="grid",
                       help="grid: tilt by the --alphas themselves (default); uniform: each ray's tilts drawn from "
                            "(0, the largest alpha], the characterisation paper's variable angle")
    build.add_argument("--azimuths", type=integer(1, 360), default=4, help="directions per tilt > 0 (default 4)")
    build.add_argument("--standoffs", default=None, help="standoffs theta, m (default 0.01,0.02)")
    build.add_argument("--rolls", default=None, help="rolls about the approach, rad (default 0,pi/2,pi,3pi/2)")
    build.add_argument("--preshapes", default=None, help="preshape names, comma-separated (default: all)")
    build.add_argument("--order", choices=("shuffled", "tilts_in_turn"), default="shuffled",
                       help="the enumeration's order: one list shuffled by the seed (default: the grasps spread "
                            "most over the object), or the tilts taking turns in it (force-closure grasps come "
                            "earlier, about 30 %% fewer hypotheses, but spread less)")
    build.add_argument("--db", required=True, help="SQLite file (created if missing)")
    build.add_argument("--grasps", type=integer(1), required=True, help="target number of force-closure grasps")
    build.add_argument("--seed", type=integer(0), default=0, help="order of the hypotheses (default 0)")
    build.add_argument("--workers", type=integer(1, 1024), default=None, help="processes (default: all local cores)")
    build.add_argument("--batch", type=integer(1), default=GRASP_BATCH, help=f"hypotheses per transaction (default {GRASP_BATCH})")
    build.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_ray_option(build)
    build.set_defaults(run=_grasps_build)
    export = grasps.add_parser("export", help="write the grasps of a hand on an object to JSON, HDF5 or CSV")
    export.add_argument("--db", required=True)
    export.add_argument("--hand", required=True)
    export.add_argument("--object", required=True)
    export.add_argument("--output", required=True, help="F.json, F.h5 or F.csv (format by suffix)")
    export.set_defaults(output_suffixes=(".json", ".h5", ".hdf5", ".csv"))
    export.set_defaults(run=_grasps_export)
    stats = grasps.add_parser("stats", help="variability table (the characterisation paper's Table 7), correlations (Table 8), a PNG")
    stats.add_argument("--db", required=True)
    stats.add_argument("--hand", default=None, help="only this hand (default: all)")
    stats.add_argument("--object", default=None, help="only this object (default: all)")
    stats.add_argument("--plot", default=None, help="PNG of the metric distributions (default: DB.metrics.png "
                       "beside the database, or in the working folder when the database's folder is read-only)")
    stats.add_argument("--json", action="store_true")
    stats.set_defaults(run=_grasps_stats)

