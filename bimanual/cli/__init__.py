"""The `bimanual` command, one module per command group. Each command imports what it needs
when it runs, so that `bimanual --help` and `bimanual quality` start fast (no pinocchio, open3d
or fcl)."""

from __future__ import annotations

import argparse
import sys

from bimanual.cli import catalogue, grasps, human, maps, plan, quality, transfer, view

GROUPS = (quality, catalogue, grasps, maps, plan, transfer, human, view)


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (the usage is a --help away); its
    subcommands' parsers are of this class too."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _negative_values_joined(argv: list[str]) -> list[str]:
    """``--option -0.5,0,0.1`` as ``--option=-0.5,0,0.1``: argparse would take a value that
    starts with a minus and a digit, but is no plain number, for an option."""
    joined = []
    for token in argv:
        if joined and joined[-1].startswith("--") and "=" not in joined[-1] and len(token) > 1 \
                and token[0] == "-" and (token[1].isdigit() or token[1] == "."):
            joined[-1] = f"{joined[-1]}={token}"
        else:
            joined.append(token)
    return joined


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="bimanual",
        description="Dual-arm grasp planning with physically meaningful wrench-space analysis.",
    )
    from bimanual import __version__
    parser.add_argument("--version", action="version", version=f"bimanual {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    for group in GROUPS:
        group.add_commands(commands)
    return parser


# The command-line options of the library's parameters where their names differ
# (``InvalidInputError.parameters``); any other parameter p is the option --p with "-" for "_".
OPTIONS = {"target_count": "--grasps", "batch_size": "--batch", "giver": "--from", "address": "--ray",
           "count": "--points"}


def _options_of(error) -> str:
    """The options at fault in a library error, named as the commands have them ("--grasps: "),
    or nothing."""
    names = [OPTIONS.get(p, "--" + p.replace("_", "-")) for p in getattr(error, "parameters", ())]
    return f"{', '.join(dict.fromkeys(names))}: " if names else ""


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(_negative_values_joined(sys.argv[1:] if argv is None else list(argv)))
    if getattr(args, "run", None) is None:
        parser.print_help()
        return 0 if args.command is None else 2
    from bimanual.errors import BimanualError
    from bimanual.files import check_output_options

    try:
        check_output_options(args)
        return args.run(args)
    except BimanualError as error:
        print(f"bimanual: error: {_options_of(error)}{error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("bimanual: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:                      # the reader (e.g. `| head`) stopped reading
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as error:                     # the file system said no: a full disk, no permission, ...
        where = f"{error.filename}: " if error.filename else ""
        print(f"bimanual: error: {where}{error.strerror or error}", file=sys.stderr)
        return 2


