"""The `bimanual` command, one module per command group. Each command imports what it needs
when it runs, so that `bimanual --help` and `bimanual quality` start fast (no pinocchio, open3d
or fcl)."""

from __future__ import annotations

import argparse
import sys

from bimanual.cli import catalogue, grasps, human, maps, plan, quality, transfer, view

GROUPS = (quality, catalogue, grasps, maps, plan, transfer, human, view)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bimanual",
        description="Dual-arm grasp planning with physically meaningful wrench-space analysis.",
    )
    from bimanual import __version__
    parser.add_argument("--version", action="version", version=f"bimanual {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    for group in GROUPS:
        group.add_commands(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "run", None) is None:
        parser.print_help()
        return 0 if args.command is None else 2
    from bimanual.errors import BimanualError

    from bimanual.files import check_output_options

    try:
        check_output_options(args)
        return args.run(args)
    except BimanualError as error:
        print(f"bimanual: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("bimanual: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:                      # the reader (e.g. `| head`) stopped reading
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


