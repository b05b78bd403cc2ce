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
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from collections.abc import Sequence
    from types import ModuleType

    from ._args import Parser

__all__ = [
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

# Re-exported from ._args on first use: importing this package (the console script does
# it before main() runs) imports nothing else, so an interrupt that early is rare and
# everything after it happens inside main()'s handler.
_FROM_ARGS = frozenset(__all__) - {"build_parser", "main"}


def __getattr__(name: str) -> Any:
    if name in _FROM_ARGS:
        from . import _args

        return getattr(_args, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _commands() -> tuple[ModuleType, ...]:
    from . import certify, design, export, linearize, reproduce, study

    return (linearize, design, certify, export, study, reproduce)


def build_parser() -> Parser:
    """The argument parser of the ``rwsteer`` command (all subcommands)."""
    from rwsteer import __version__

    from ._args import Parser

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


INTERRUPTED = 130
"""Exit status of an interrupted command (Ctrl-C or SIGTERM), as shells report SIGINT."""


def _sigterm_as_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``rwsteer`` console script; returns the exit status.

    SIGTERM is handled like Ctrl-C while the command runs (the handler is restored on
    return): the output is staged, so an interrupted command leaves no partial files.
    Called as the console script (``argv`` None), interrupts are ignored once the command
    has returned, while the interpreter shuts down.
    """
    import signal
    import threading

    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _sigterm_as_interrupt) if main_thread else None
    previous_hook = sys.unraisablehook

    def unraisable(hook_args: Any) -> None:
        # An interrupt that lands in a finaliser or weakref callback (matplotlib and
        # numpy free memory while a figure is drawn) would be printed as "Exception
        # ignored in ..." and then lost: deliver it again to the main flow instead.
        if isinstance(hook_args.exc_value, KeyboardInterrupt) and main_thread:
            signal.raise_signal(signal.SIGINT)
            return
        previous_hook(hook_args)

    sys.unraisablehook = unraisable
    try:
        status = _main(argv)
    finally:
        sys.unraisablehook = previous_hook
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        if argv is None and main_thread:
            # the console script: the command has finished (its files are in place or
            # removed); an interrupt while the interpreter shuts down must not turn the
            # exit status into "killed by a signal"
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if argv is None and status == INTERRUPTED:
        # An interrupt that landed inside an extension module's own Python code while it
        # was being imported leaves CPython's "unhandled KeyboardInterrupt" flag set even
        # though it was handled here, and the interpreter would then end itself with
        # SIGINT at exit. The command is over (nothing partial is left): flush and exit
        # with the documented status instead.
        import os

        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(INTERRUPTED)
    return status


def _main(argv: Sequence[str] | None) -> int:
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
        import signal

        # a second Ctrl-C must not interrupt the message (restored: tests call main())
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            print("rwsteer: interrupted; no partial output files were left", file=sys.stderr)
        finally:
            signal.signal(signal.SIGINT, previous)
        return INTERRUPTED
    except OSError as exc:
        # OSError: the output folder (OutputExistsError, NotADirectoryError, permissions)
        from rwsteer.errors import OutputExistsError

        if isinstance(exc, OutputExistsError):
            msg = f"output folder {exc.path!r} is not empty; add --force to overwrite"
        else:
            msg = _one_line(exc)
        print(f"rwsteer: error: {msg}", file=sys.stderr)
        return 2
    except Exception as exc:
        from rwsteer.models.parameters import ParameterError

        from ._args import CliError

        if not isinstance(exc, CliError | ParameterError):
            raise
        print(f"rwsteer: error: {_one_line(exc)}", file=sys.stderr)
        return 2
