"""`bimanual transfer quality`: the hand-to-hand transfer qualities of the transfer-quality paper."""

from __future__ import annotations

import sys

from bimanual.cli.common import emit, number_list, object_of, ray_cluster, run_planner


def _transfer_quality(args) -> int:
    from bimanual.progress import Progress
    from bimanual.transfer.build import transfer_qualities

    with ray_cluster(args) as cluster, Progress(1, f"transfer qualities of {args.hand} on {args.object}") as bar:
        values, parameters = transfer_qualities(args.db, args.hand, args.object, args.second_hand, args.points,
                                                args.seed, args.workers, progress=bar, cluster=cluster)
        if cluster is not None:                 # the JSON answer stays the list of grasps
            print(f"{len(cluster.workers_seen)} Ray workers of {cluster.cpus} CPUs", file=sys.stderr)

    def table(rows):
        lines = [f"{len(rows)} grasps; P_g {parameters['points']} points (seed {parameters['seed']}), "
                 f"second hand {parameters['second_hand']}",
                 f"{'id':>8} {'TQ_MQ':>7} {'TQ_GQ':>8} {'TQ_SA':>7} {'TQ_NP':>7}"]
        for r in rows:
            gq = "inf" if r["TQ_GQ"] is None else f"{r['TQ_GQ']:.3f}"
            lines.append(f"{r['id']:>8} {r['TQ_MQ']:7.3f} {gq:>8} {r['TQ_SA']:7.3f} {r['TQ_NP']:7.3f}")
        return "\n".join(lines)

    emit(values, args.json, table)
    return 0


TRANSFER_PLAN_HELP = """\
Pass the object from one hand to the other. The giver's grasps (from the database, built when
missing) that its arm reaches where the object is, clear of the table and strong enough alone
(Q-alpha along the weight at least --safety times it, as `plan` asks of a pair) are ranked by
U^Q (--weights) of that Q-alpha and a transfer quality of the transfer paper (--measure;
default SA: the share of the object's
surface the giver's hand leaves free for the receiver, in area; MQ and GQ are ratios to the
giver's own quality, and MQ barely varies, NP counts points where SA measures area). For such
a giver grasp, the receiver's grasps as strong whose hand does not meet the giver's each get
the hand-over pose at which both arms reach their grasps (the constrained fusion of the two
maps) with the highest smaller reachability index of the two, clear of the table, and are
ranked by U^Q of their Q-alpha and that index (--weights); both arms' IK there, free of
collision, makes the plan.

Exit status 0 with a plan, 3 when none is found (the message names the step), 2 on bad input.
"""


def _transfer_plan(args) -> int:
    from bimanual.cli.common import arm_maps, default_db, object_pose
    from bimanual.geometry.objects import resolve_object
    from bimanual.kinematics.robots import robot_setup
    from bimanual.transfer.plan import TransferRequest, plan_transfer

    setup = robot_setup(args.setup)
    target = resolve_object(object_of(args))
    request = TransferRequest(setup, target, object_pose(args.object_pose, setup, target), args.giver,
                              args.db or default_db(), grasps=args.grasps, measure=args.measure, points=args.points,
                              seed=args.seed, maps=arm_maps(setup, args), safety=args.safety,
                              weights=tuple(number_list(args.weights, "--weights")))
    def draw(document, path):
        from bimanual.viz import plot_transfer

        plot_transfer(document, target.mesh, path)

    return run_planner(lambda bar: plan_transfer(request, progress=bar), args.grasps,
                       f"grasps of the hands on {target.name}", args, draw, _transfer_summary, "no transfer")


def _transfer_summary(document: dict) -> str:
    lines = [f"{document['setup']}, {document['object']}: from the {document['from']} hand to the {document['to']}"]
    lines += [f"  {s['step']:17} {s['in']:7} -> {s['out']:7}  {s['seconds']:.3f} s" for s in document["steps"]]
    if document["giver"]:
        giver, receiver = document["giver"], document["receiver"]
        where = document["world_T_object_handover"]
        lines.append(f"giver grasp {giver['grasp']} ({document['measure']} "
                     f"{giver['transfer_quality'][document['measure']] or float('inf'):.3f}), receiver grasp "
                     f"{receiver['grasp']} (Q-alpha {receiver['q_alpha']:.2f} N, the best of "
                     f"{len(document['receivers'])} ranked); hand-over at "
                     f"({where[0][3]:.2f}, {where[1][3]:.2f}, {where[2][3]:.2f}) m, reachability "
                     f"{document['reachability_index']['giver']:.2f} / {document['reachability_index']['receiver']:.2f}")
    return "\n".join(lines)


def add_commands(commands) -> None:
    from bimanual.cli.common import add_map_options, add_object_options, add_ray_option, integer, number

    transfer = commands.add_parser("transfer", help="hand-to-hand transfer: transfer qualities of grasps, transfer plans")
    actions = transfer.add_subparsers(dest="action", metavar="ACTION")
    quality = actions.add_parser(
        "quality", help="TQ_MQ, TQ_GQ, TQ_SA, TQ_NP of every grasp of a hand on an object (the missing ones computed "
                        "on all cores and stored in the database)")
    quality.add_argument("--db", required=True, help="the grasp database (SQLite)")
    quality.add_argument("--hand", required=True, help="the first hand (its grasps): a bundled hand or a hand file")
    quality.add_argument("--object", required=True, help="the object (catalogue name or the mesh of its grasps)")
    quality.add_argument("--second-hand", default=None, help="the hand that takes the object over (default: the same)")
    quality.add_argument("--points", type=integer(10, 1_000_000), default=5000, help="object points P_g (default 5000)")
    quality.add_argument("--seed", type=integer(0), default=0, help="seed of the object's point sampling (default 0)")
    quality.add_argument("--workers", type=integer(1, 1024), default=None, help="processes (default: all local cores)")
    quality.add_argument("--json", action="store_true",
                         help='print [{"id", "TQ_MQ", "TQ_GQ", "TQ_SA", "TQ_NP"}] (TQ_GQ null: infinite)')
    add_ray_option(quality)
    quality.set_defaults(run=_transfer_quality)
    import argparse

    plan = actions.add_parser("plan", help="plan a hand-to-hand transfer: giver grasp, hand-over pose, receiver grasp",
                              description=TRANSFER_PLAN_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    plan.add_argument("--setup", required=True,
                      help="a bundled setup ('bimanual robots list') or your setup file F.json (docs/own-robot.md)")
    add_object_options(plan)
    add_map_options(plan)
    plan.add_argument("--from", dest="giver", required=True, choices=("left", "right"), help="the arm that gives")
    plan.add_argument("--object-pose", default=None,
                      help="x,y,z,roll,pitch,yaw (m, rad) or F.json with world_T_object (default: resting on the "
                           "setup's table, in front)")
    plan.add_argument("--db", default=None, help="grasp database (default: the user's cache folder)")
    plan.add_argument("--grasps", type=integer(1, 100_000), default=200, help="grasps per hand (default 200)")
    plan.add_argument("--measure", choices=("MQ", "GQ", "SA", "NP"), default="SA",
                      help="the transfer quality ranking the giver's grasps (default SA)")
    plan.add_argument("--safety", type=number(0, above=True), default=1.5,
                      help="each hand alone must hold the weight times this (default 1.5)")
    plan.add_argument("--weights", default="0.5,0.5", help="x1,x2 of the receivers' U^Q: Q-alpha, reachability")
    plan.add_argument("--points", type=integer(10, 1_000_000), default=5000, help="object points of the transfer qualities (default 5000)")
    plan.add_argument("--seed", type=integer(0), default=0)
    plan.add_argument("--json", action="store_true", help="print the plan document as JSON")
    plan.add_argument("--output", default=None, help="write the plan document to F.json")
    plan.set_defaults(output_suffixes=(".json",))
    plan.add_argument("--picture", default=None, help="write a PNG of the hand-over scene")
    plan.set_defaults(run=_transfer_plan)
