"""The ``mof`` command line: one subcommand per module, each registering its own parser.

A subcommand module defines ``register(subparsers)``, which adds its parser and
sets ``handler`` (a callable taking the parsed arguments and returning the exit
status). Modules are imported when the parser is built, so they keep heavy
imports (torch, gymnasium, matplotlib) inside their handlers. A handler checks
its inputs before it creates anything, and reports a user's mistake with
:func:`fail`: one ``mof COMMAND: error: ...`` line and exit status 2, as
argparse does for a malformed command line.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path
from typing import Any, Sequence

USAGE_ERROR = 2
"""Exit status of a command given bad input (argparse's own, for a malformed command line)."""

SUBCOMMAND_MODULES = (
    "agents.cli.demo", "agents.cli.detect", "agents.cli.bench", "agents.cli.train",
    "agents.cli.sweep", "agents.cli.eval",
)
"""Modules that each add one ``mof`` subcommand, in the order ``mof --help`` lists them."""


def build_parser() -> argparse.ArgumentParser:
    """The ``mof`` parser with every subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="mof",
        description="Moving objects and flow fields: detect moving objects in recordings, and more.",
    )
    subparsers = parser.add_subparsers(title="commands", dest="command")
    subparsers.required = True
    for name in SUBCOMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def fail(command: str, error: Exception | str) -> int:
    """Report a user's mistake in ``mof COMMAND`` on standard error as one line; returns :data:`USAGE_ERROR`."""
    message = " ".join(str(error).split())
    print(f"mof {command}: error: {message}", file=sys.stderr)
    return USAGE_ERROR


def json_object_arg(text: str) -> dict[str, Any]:
    """An argparse ``type``: a JSON object."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"not valid JSON ({error}): {text!r}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object, got {text!r}")
    return value


def json_object_file(path: Path, option: str, kind: str) -> dict[str, Any]:
    """The JSON object in the file ``path`` given to ``option``; a ValueError says why it cannot be read, is not
    JSON or holds no object (of ``kind`` fields)."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        raise ValueError(f"{option} file {str(path)!r} cannot be read: {reason}") from None
    try:
        values = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"{option} file {str(path)!r} is not valid JSON: {err}") from None
    if not isinstance(values, dict):
        raise ValueError(
            f"{option} file {str(path)!r} must hold a JSON object of {kind} fields, got {type(values).__name__}"
        )
    return values


def scenario_arg(text: str) -> str:
    """An argparse ``type``: the scenario ``text`` names (aliases such as ``crowd`` resolved)."""
    from agents.catalogue import scenario_name

    try:
        return scenario_name(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``mof`` with ``argv`` (the process arguments when None); returns the exit status."""
    parser = build_parser()
    args, extra = parser.parse_known_args(sys.argv[1:] if argv is None else list(argv))
    if extra:  # named by the subcommand that was given them, not by ``mof``
        _subparser(parser, args).error(f"unrecognized arguments: {' '.join(extra)}")
    return int(args.handler(args))


def _subparser(parser: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.ArgumentParser:
    """The deepest subcommand parser that ``args`` went through (``mof bench detector`` -> its own parser)."""
    while True:
        actions = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not actions or getattr(args, actions[0].dest, None) is None:
            return parser
        parser = actions[0].choices[getattr(args, actions[0].dest)]


if __name__ == "__main__":
    sys.exit(main())
