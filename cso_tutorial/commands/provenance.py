"""Provenance: the one way every shipped artefact records the command line that made it.

:func:`command_line` writes a parsed CLI call out *canonically*: the sub-command, then every
option of its parser with the value it took, defaults included, in the parser's order and
shell-quoted. A default that changes in a later version therefore cannot change what a recorded
command means, and the line can be pasted back as it is. ``cli.main`` attaches the sub-parser to
the parsed arguments (``args.subparser``) so this works for every command. ``run.json`` and
``config.json`` files store the string under ``"command"``; :func:`append_command_log` and
:func:`write_command_log` keep a folder's ``commands.txt`` (one command per line, each followed
by a ``# wall time`` comment).
"""

from __future__ import annotations

import argparse
import shlex
from collections.abc import Iterable, Sequence
from pathlib import Path

from ..files import atomic_write_text

#: How every recorded command starts.
PROGRAM = "python -m cso_tutorial"
#: Options that change how a run looks, not what it computes: never recorded.
NOT_RECORDED = {"help", "progress", "no_progress"}


def _option_words(action: argparse.Action, value) -> list[str]:
    """The words that set ``action`` to ``value`` (empty when nothing needs saying)."""
    flag = max(action.option_strings, key=len)  # the long form
    if isinstance(action, argparse.BooleanOptionalAction):
        return [flag if value else "--no-" + flag[2:]]
    if isinstance(action, argparse._StoreTrueAction):
        return [flag] if value else []
    if isinstance(action, argparse._StoreFalseAction):  # None: not given (argparse.SUPPRESS)
        return [] if value or value is None else [flag]
    if action.nargs == argparse.OPTIONAL and action.const is not None:
        if value is False or value is None:  # the option was not given
            return []
        if value is action.const or value == action.const:  # given without a value
            return [flag]
    if value is None:
        return []
    if isinstance(value, list | tuple):
        return [flag, *map(str, value)] if value else []
    return [flag, str(value)]


def canonical_argv(args: argparse.Namespace) -> list[str]:
    """The argument list that reproduces ``args``, every option spelled out."""
    parser: argparse.ArgumentParser = args.subparser
    words = [args.subcommand]
    for action in parser._actions:
        if not action.option_strings or action.dest in NOT_RECORDED:
            continue
        if action.help == argparse.SUPPRESS:
            continue
        # An option not given (argparse.SUPPRESS) is spelled out with the default it takes
        # when its parser records one (commands/options.py's record_defaults).
        value = getattr(args, action.dest, getattr(action, "recorded_default", None))
        words += _option_words(action, value)
    return words


def command_line(args: argparse.Namespace | Sequence[str]) -> str:
    """The command line of a parsed CLI call (canonical, see the module docstring), or of an
    argument list given as it is."""
    if isinstance(args, argparse.Namespace):
        if getattr(args, "subparser", None) is not None:
            argv = canonical_argv(args)
        else:
            argv = getattr(args, "argv", None)
            if argv is None:
                raise TypeError("command_line needs args parsed by cso_tutorial.cli.main")
    elif isinstance(args, str):
        raise TypeError("command_line takes parsed args or a list of words, not a string")
    else:
        argv = args
    return " ".join([PROGRAM, shlex.join([str(a) for a in argv])]).rstrip()


def append_command_log(folder: str | Path, command: str, wall_s: float | None = None) -> Path:
    """Append ``command`` (and its wall time, s) to ``folder/commands.txt``; return the path."""
    path = Path(folder) / "commands.txt"
    old = path.read_text() if path.is_file() else ""
    return write_command_log(folder, [(command, wall_s)], keep=old)


def write_command_log(
    folder: str | Path, entries: Iterable[tuple[str, float | None]], keep: str = ""
) -> Path:
    """Write ``folder/commands.txt`` from ``(command, wall time s)`` entries, atomically."""
    lines = [keep] if keep else []
    for command, wall_s in entries:
        lines.append(command + "\n")
        if wall_s is not None:
            lines.append(f"    # wall time {wall_s:.0f} s\n")
    return atomic_write_text(Path(folder) / "commands.txt", "".join(lines))
