"""Command-line interface: ``rwsteer <command> ...``.

One module per subcommand (:mod:`.linearize`, :mod:`.design`, :mod:`.certify`,
:mod:`.export`, :mod:`.study`, :mod:`.reproduce`), each with ``NAME``, ``HELP``,
``add_arguments(parser)`` and ``run(args) -> int``; the options they share come from
:mod:`rwsteer.cli._args`. This package is the top layer: it imports
:mod:`rwsteer.studies`, :mod:`rwsteer.design` and :mod:`rwsteer.models`, none of which
imports it.

Every command validates its input and, on bad input, exits with status 2 and a single
line on standard error (no traceback); an interrupt (Ctrl-C, SIGTERM during a study)
exits with status 130.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from types import ModuleType

from ._args import (
    MAX_SPEEDS,
    CliError,
    Parser,
    add_output_args,
    add_speed_args,
    add_vehicle_args,
    params_from_args,
    parse_set,
    parse_speeds,
    speeds_from_args,
)

__all__ = [
    "MAX_SPEEDS",
    "CliError",
    "add_output_args",
    "add_speed_args",
    "add_vehicle_args",
    "build_parser",
    "main",
    "params_from_args",
    "parse_set",
    "parse_speeds",
    "speeds_from_args",
]


def _commands() -> tuple[ModuleType, ...]:
    from . import certify, design, export, linearize, reproduce, study

    return (linearize, design, certify, export, study, reproduce)


def build_parser() -> Parser:
    """The argument parser of the ``rwsteer`` command (all subcommands)."""
    from rwsteer import __version__

    parser = Parser(
        prog="rwsteer",
        description="Haptic steer-by-wire design toolkit for rear-wheel-steered machines.",
    )
    parser.add_argument("--version", action="version", version=f"rwsteer {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for mod in _commands():
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``rwsteer`` console script; returns the exit status."""
    try:
        parser = build_parser()
        words = sys.argv[1:] if argv is None else list(argv)
        if not words:
            parser.print_help(sys.stderr)
            print("rwsteer: error: a command is required", file=sys.stderr)
            return 2
        args = parser.parse_args(words)
        status: int = args._run(args)
        return status
    except KeyboardInterrupt:
        print("rwsteer: interrupted; no partial output files were left", file=sys.stderr)
        return 130
    except (CliError, OSError) as exc:
        # OSError: the output folder (OutputExistsError, NotADirectoryError, permissions)
        print(f"rwsteer: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except ValueError as exc:
        from rwsteer.models.parameters import ParameterError

        if not isinstance(exc, ParameterError):
            raise
        print(f"rwsteer: error: {_one_line(exc)}", file=sys.stderr)
        return 2
