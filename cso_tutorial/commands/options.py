"""Command-line options generated from config dataclasses: each option is written once.

A command lists the fields of its config that it exposes (:class:`Option`: a dotted path such as
``"ppo.learning_rate"``, and the flag when it is not the field's own name). Everything else comes
from the dataclass: the type, the default shown in the help, the help itself (the attribute
docstring under the field, read by :func:`field_docs`), and the check (the dataclass's own
``__post_init__``; :func:`checked` names the flag of a field it refuses).

An option not given is absent from the parsed arguments (``argparse.SUPPRESS``), so a command can
tell "not given" from "given the default": ``train-cso --resume`` keeps a stored run's values for
every flag not given.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import re
import textwrap
import types
import typing
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any


@dataclass(frozen=True)
class Option:
    """One command-line option that sets a config field.

    Attributes:
        path: The field, dotted from the config (``"ppo.learning_rate"``).
        flag: The flag (default: ``--`` and the field's name with ``-`` for ``_``).
        choices: The values allowed (None: any value of the field's type).
        also: Further fields (dotted paths) set to the same value.
        none: The word ``"none"`` stands for None (an optional field).
        nargs: For a tuple field: ``"+"`` (one or more values after the flag), ``"*"`` (zero
            or more) or ``"append"`` (one value per flag, the flag repeatable).
        metavar: The value's name in the help (None: argparse's).
        const: The value the flag sets when given alone, without a value of ``choices`` after
            it (a field that is off by default, on, or one of ``choices``); None: the flag needs
            its value.
    """

    path: str
    flag: str = ""
    choices: tuple[str, ...] | None = None
    also: tuple[str, ...] = ()
    none: bool = False
    nargs: str = "+"
    metavar: str | None = None
    const: Any = None

    @property
    def name(self) -> str:
        """The flag, spelled out."""
        return self.flag or "--" + self.path.rsplit(".", 1)[-1].replace("_", "-")

    @property
    def dest(self) -> str:
        """The attribute of the parsed arguments."""
        return self.name[2:].replace("-", "_")


@cache
def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings of a dataclass: the string literal under each field."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body
    docs = {}
    for node, after in zip(body, body[1:], strict=False):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(after, ast.Expr)
            and isinstance(after.value, ast.Constant)
            and isinstance(after.value.value, str)
        ):
            docs[node.target.id] = " ".join(after.value.value.split())
    return docs


def resolve(config: Any, path: str) -> tuple[Any, str]:
    """``(the dataclass that holds the field, the field's name)`` of dotted ``path``."""
    *parents, name = path.split(".")
    owner = config
    for part in parents:
        owner = getattr(owner, part)
    if not dataclasses.is_dataclass(owner) or name not in {f.name for f in fields_of(owner)}:
        raise KeyError(f"{type(config).__name__} has no field {path!r}")
    return owner, name


def fields_of(obj: Any) -> tuple[dataclasses.Field, ...]:
    return dataclasses.fields(obj)


def _field_type(owner: Any, name: str) -> Any:
    hints = typing.get_type_hints(type(owner))
    kind = hints[name]
    args = [a for a in typing.get_args(kind) if a is not type(None)]
    if isinstance(kind, types.UnionType) or typing.get_origin(kind) is typing.Union:
        return args[0]
    return kind


#: A Sphinx role (``:func:`~.dagger.validate_steps```) and an inline literal (````x````).
ROLE = re.compile(r":[a-z]+:`~?\.?(?:[\w.]*\.)?([^`.]+)`")
LITERAL = re.compile(r"``([^`]+)``")


def plain(doc: str) -> str:
    """A docstring as plain help text: a role's last name, literals without their quotes."""
    return LITERAL.sub(r"\1", ROLE.sub(r"\1", doc))


def _rendered(value: Any) -> str:
    if isinstance(value, tuple):
        return " ".join(value) if value else "none"
    return "none" if value is None else str(value)


def add_options(
    parser: argparse.ArgumentParser,
    config: Any,
    options: Sequence[Option],
    record_defaults: bool = False,
) -> None:
    """Add each option to ``parser``: its type, help and default from ``config``'s dataclass
    (``config`` holds the defaults shown). With ``record_defaults`` a recorded command line
    (:func:`~.provenance.canonical_argv`) spells out the options not given with these defaults,
    for a command whose unset options always take them (not one that resumes a stored run)."""
    for option in options:
        owner, name = resolve(config, option.path)
        doc = field_docs(type(owner)).get(name)
        if not doc:
            raise KeyError(f"{type(owner).__name__}.{name} has no docstring to be its help")
        default = getattr(owner, name)
        kind = _field_type(owner, name)
        help_text = plain(doc) + (" ('none' for None)" if option.none else "")
        if kind is bool and default:
            help_text = "turn off: " + help_text
        help_text = f"{help_text} (default {_rendered(default)})".replace("%", "%%")
        common = {"dest": option.dest, "default": argparse.SUPPRESS, "help": help_text}
        if option.const is not None:  # the flag alone, or the flag and one of the choices
            action = parser.add_argument(
                option.name,
                nargs="?",
                const=option.const,
                choices=option.choices,
                metavar=_metavar(option),
                **common,
            )
            if record_defaults:
                action.recorded_default = default
            continue
        if kind is bool:  # a switch to the other value: --flag, or --no-flag for a True default
            flag = "--no-" + option.name[2:] if default else option.name
            action = "store_false" if default else "store_true"
            parser.add_argument(flag, action=action, **common)
            continue
        if typing.get_origin(kind) is tuple:  # values after the flag, or a repeated flag
            (kind, _) = typing.get_args(kind)
            if option.nargs == "append":
                common.update(action="append")
            else:
                common.update(nargs=option.nargs)
        parse = _parser(kind, option)
        action = parser.add_argument(
            option.name, type=parse, choices=option.choices, metavar=_metavar(option), **common
        )
        if record_defaults:
            action.recorded_default = list(default) if isinstance(default, tuple) else default


def _metavar(option: Option) -> str | None:
    if option.metavar is not None or option.choices is None:
        return option.metavar
    return "{" + ",".join(option.choices) + "}"


def _parser(kind: type, option: Option) -> Callable[[str], Any]:
    def parse(text: str) -> Any:
        if option.none and text == "none":
            return text  # recorded as written; set as None (:func:`apply_options`)
        if option.choices is not None:
            return text
        return kind(text)

    parse.__name__ = kind.__name__  # argparse names the type in its message
    return parse


def given(args: argparse.Namespace, options: Sequence[Option]) -> Iterator[tuple[Option, Any]]:
    """The options given on the command line and their values (as the fields take them)."""
    for option in options:
        if hasattr(args, option.dest):
            value = getattr(args, option.dest)
            if isinstance(value, list):  # a tuple field's values
                value = tuple(value)
            yield option, None if option.none and value == "none" else value


def apply_options(config: Any, args: argparse.Namespace, options: Sequence[Option]) -> None:
    """Set the fields of the options given in ``args`` on ``config`` (and their ``also``)."""
    for option, value in given(args, options):
        for path in (option.path, *option.also):
            owner, name = resolve(config, path)
            setattr(owner, name, value)


def checked(check: Callable[[], None], options: Sequence[Option], prefix: str) -> None:
    """Run ``check`` (a dataclass's validation); a ``ValueError`` whose message names a field
    (``<prefix>.<field> ...``) gets the field's flag in front."""
    try:
        check()
    except ValueError as err:
        text = str(err)
        for option in options:
            for path in (option.path, *option.also):
                if text.startswith(f"{prefix}.{path} "):
                    raise ValueError(f"{option.name}: {text}") from None
        raise
