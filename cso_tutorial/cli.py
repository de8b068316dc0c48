"""``python -m cso_tutorial <command>``: one entry point for every job of the course.

Each command lives in :mod:`cso_tutorial.commands`, in a module that exposes
``register(subparsers)`` (adding its sub-parser with ``set_defaults(func=...)``);
:data:`~cso_tutorial.commands.COMMAND_MODULES` wires them together. A command's ``func(args)``
returns the process exit code.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .commands import COMMAND_MODULES


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m cso_tutorial",
        description="CSO active scene mapping and RL short-range path planning, on a laptop CPU.",
    )
    sub = parser.add_subparsers(dest="subcommand", metavar="<command>")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def subparsers_of(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    # The sub-parser, for the canonical command lines shipped artefacts record (provenance).
    args.subparser = subparsers_of(parser).get(getattr(args, "subcommand", None))
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as err:
        # A mistake the code can name: one clear line, no traceback.
        print(f"error: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        # The machine refused (disk full, a file vanished): every file is written atomically,
        # so nothing half-written is left behind.
        print(f"error: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
