"""``rwsteer export-c``: write a designed controller as C99 source for the ECU.

The lead registers :func:`register` in :data:`rwsteer.cli._REGISTRY` (through
``_load_subcommands``); every option maps one to one to
:func:`rwsteer.design.export_c`.
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from typing import Any

from .design.export_c import EXPORT_METHODS, EXPORT_REALS, UnstableExportWarning, export_c

__all__ = ["DEFAULT_SPEEDS_SPEC", "register"]

DEFAULT_SPEEDS_SPEC = "1:30:0.5"
"""``--speeds`` default: :data:`rwsteer.design.export_c.DEFAULT_EXPORT_SPEEDS` as text."""


def _nonnegative_float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(x) and x >= 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number >= 0")
    return x


def _cmd_export(args: argparse.Namespace) -> int:
    from .cli import params_from_args, parse_speeds

    params = params_from_args(args)
    speeds = parse_speeds(args.speeds)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UnstableExportWarning)
        files = export_c(
            args.method,
            params,
            args.out,
            speeds=speeds,
            damping=args.damping,
            region=args.region,
            real=args.real,
            prefix=args.prefix,
            convention=args.convention,
            back_emf_compensation=not args.no_back_emf_compensation,
            force=args.force,
        )
    for w in caught:
        if issubclass(w.category, UnstableExportWarning):
            print(f"rwsteer: warning: {w.message}", file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    print(
        f"exported {args.method} ({args.real}) for {speeds[0]:g} to {speeds[-1]:g} m/s "
        f"as {args.prefix}_gains / {args.prefix}_voltage:"
    )
    for f in files:
        print(f"  {f}")
    return 0


def register(sub: Any) -> None:
    """Add ``export-c`` to the ``rwsteer`` subcommand parsers."""
    from .cli import add_vehicle_args

    p = sub.add_parser(
        "export-c",
        help="write a designed controller (u = -K x, volts) as C99 source for the ECU",
        description="Write <prefix>.h, <prefix>.c (and for the emulation law the "
        "CasADi-generated gain), README.md and CMakeLists.txt into --out.",
    )
    p.add_argument("--method", required=True, choices=EXPORT_METHODS, help="design method")
    p.add_argument(
        "--speeds",
        default=DEFAULT_SPEEDS_SPEC,
        metavar="START:STOP:STEP",
        help=f"speed grid [m/s], at least 2 points (default {DEFAULT_SPEEDS_SPEC}); "
        "the C code clamps outside [START, STOP]",
    )
    group = p.add_mutually_exclusive_group()
    group.add_argument(
        "--damping",
        type=_nonnegative_float,
        default=None,
        metavar="D",
        help="synthetic damping at the hand wheel [N m s/rad] for emulation and feel-lqr "
        "(default: the motor's back-EMF damping K_M K_B i_H^2 / R)",
    )
    group.add_argument(
        "--region",
        default=None,
        metavar="decay=S,damping=Z,frequency=W",
        help="pole region of optimal-damping (default decay=0.2,damping=0.2)",
    )
    add_vehicle_args(p)
    p.add_argument(
        "--real",
        choices=EXPORT_REALS,
        default="double",
        help="C floating type of the interface and tables (default double)",
    )
    p.add_argument(
        "--prefix",
        default="rwsteer",
        help="C name and file prefix, a C identifier (default rwsteer)",
    )
    p.add_argument(
        "--convention",
        choices=("iso", "paper"),
        default="iso",
        help="rear-steering sign convention (default iso)",
    )
    p.add_argument(
        "--no-back-emf-compensation",
        action="store_true",
        help="emulation law without the K_B phi_dot term",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument(
        "--force", action="store_true", help="write into an existing non-empty output folder"
    )
    p.set_defaults(_run=_cmd_export)
