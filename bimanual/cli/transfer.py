"""`bimanual transfer quality`: the hand-to-hand transfer qualities of seed 002."""

from __future__ import annotations

from bimanual.cli.common import emit


def _transfer_quality(args) -> int:
    from bimanual.errors import InvalidInputError
    from bimanual.progress import Progress
    from bimanual.transfer.build import transfer_qualities

    if args.points < 10:
        raise InvalidInputError("--points must be at least 10")
    with Progress(1, f"transfer qualities of {args.hand} on {args.object}") as bar:
        values, parameters = transfer_qualities(args.db, args.hand, args.object, args.second_hand, args.points,
                                                args.seed, args.workers, progress=bar)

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


def add_commands(commands) -> None:
    transfer = commands.add_parser("transfer", help="hand-to-hand transfer: the transfer qualities of grasps")
    actions = transfer.add_subparsers(dest="action", metavar="ACTION")
    quality = actions.add_parser(
        "quality", help="TQ_MQ, TQ_GQ, TQ_SA, TQ_NP of every grasp of a hand on an object (the missing ones computed "
                        "on all cores and stored in the database)")
    quality.add_argument("--db", required=True, help="the grasp database (SQLite)")
    quality.add_argument("--hand", required=True, help="the first hand (its grasps): a bundled hand or a hand file")
    quality.add_argument("--object", required=True, help="the object (catalogue name or the mesh of its grasps)")
    quality.add_argument("--second-hand", default=None, help="the hand that takes the object over (default: the same)")
    quality.add_argument("--points", type=int, default=5000, help="object points P_g (default 5000)")
    quality.add_argument("--seed", type=int, default=0, help="seed of the object's point sampling (default 0)")
    quality.add_argument("--workers", type=int, default=None, help="processes (default: all local cores)")
    quality.add_argument("--json", action="store_true",
                         help='print [{"id", "TQ_MQ", "TQ_GQ", "TQ_SA", "TQ_NP"}] (TQ_GQ null: infinite)')
    quality.set_defaults(run=_transfer_quality)
