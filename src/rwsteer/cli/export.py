"""``rwsteer export-c``: write a designed controller as C99 source for the ECU.

Every option maps one to one to :func:`rwsteer.design.export_c`.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from typing import Final

from ._args import (
    add_convention_arg,
    add_output_args,
    add_region_arg,
    add_vehicle_args,
    method_users,
    params_from_args,
    parse_speeds,
    ranged,
    region_from_args,
    sensor_overrides_given,
    sensors_from_args,
)

NAME: Final = "export-c"
HELP: Final = "write a designed controller (u = -K x, volts) as C99 source for the ECU"

DEFAULT_SPEEDS_SPEC: Final = "1:30:0.5"
"""``--speeds`` default: :data:`rwsteer.design.export_c.DEFAULT_EXPORT_SPEEDS` as text."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``rwsteer export-c``."""
    from rwsteer.design import METHODS
    from rwsteer.design.export_c import EXPORT_REALS

    p.description = (
        "Write <prefix>.h, <prefix>.c (and for the emulation law the CasADi-generated "
        "gain), README.md and CMakeLists.txt into --out."
    )
    p.add_argument("--method", required=True, choices=METHODS, help="design method")
    p.add_argument(
        "--speeds",
        default=DEFAULT_SPEEDS_SPEC,
        metavar="START:STOP:STEP",
        help=f"speed grid [m/s], 2 to 2000 points (default {DEFAULT_SPEEDS_SPEC}); "
        "the C code clamps outside [START, STOP]",
    )
    group = p.add_mutually_exclusive_group()
    group.add_argument(
        "--damping",
        type=ranged("damping"),
        default=None,
        metavar="D",
        help=f"synthetic damping at the hand wheel [N m s/rad] for {method_users('damping')} "
        "(default: the motor's back-EMF damping K_M K_B i_H^2 / R)",
    )
    add_region_arg(
        group,
        help=f"pole region of {method_users('region')} (default decay=0.2,damping_ratio=0.2)",
    )
    add_vehicle_args(p, sensors=True)
    p.add_argument(
        "--sample-time",
        type=float,
        default=None,
        metavar="T",
        help="ECU sample time [s], e.g. 0.001: adds the output-feedback controller "
        "(<prefix>_reset, <prefix>_step: a Kalman filter of the sideslip and the driver "
        "torque); without it only the state feedback is exported",
    )
    p.add_argument(
        "--delay",
        type=int,
        choices=(0, 1),
        default=0,
        help="computation delay of <prefix>_step in samples: 0 (the voltage is applied "
        "at once, default) or 1 (at the next sample); needs --sample-time",
    )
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
    add_convention_arg(p)
    p.add_argument(
        "--no-back-emf-compensation",
        action="store_true",
        help="emulation law without the K_B phi_dot term "
        f"({method_users('back_emf_compensation')})",
    )
    add_output_args(p, default=None, required=True)


def run(args: argparse.Namespace) -> int:
    """Export the design and list the files written; returns 0."""
    from rwsteer._validate import EXPORT_GRID
    from rwsteer.design import UnstableExportWarning, export_c
    from rwsteer.design.export_c import check_prefix

    from ._args import CliError

    params = params_from_args(args)
    table = None if args.method == "emulation" else f"{check_prefix(args.prefix)}.c"
    speeds = parse_speeds(args.speeds, limit=EXPORT_GRID, table_file=table)
    sensors = None
    if args.sample_time is None:
        if args.delay != 0:
            raise CliError("export-c: --delay needs --sample-time (the output feedback)")
        given = sensor_overrides_given(args)
        if given:
            raise CliError(
                f"export-c: --set {given[0]}: sensor fields are used by the output feedback "
                "only; give --sample-time"
            )
    else:
        sensors = sensors_from_args(args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UnstableExportWarning)
        files = export_c(
            args.method,
            params,
            args.out,
            speeds=speeds,
            damping=args.damping,
            region=None if args.region is None else region_from_args(args.region),
            real=args.real,
            prefix=args.prefix,
            convention=args.convention,
            back_emf_compensation=not args.no_back_emf_compensation,
            force=args.force,
            sample_time=args.sample_time,
            delay=args.delay,
            sensors=sensors,
        )
    for w in caught:
        if issubclass(w.category, UnstableExportWarning):
            print(f"rwsteer: warning: {w.message}", file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    names = f"{args.prefix}_gains / {args.prefix}_voltage"
    if args.sample_time is not None:
        names += f" / {args.prefix}_step (T = {args.sample_time:g} s, delay {args.delay})"
    print(
        f"exported {args.method} ({args.real}) for {speeds[0]:g} to {speeds[-1]:g} m/s as {names}:"
    )
    for f in files:
        print(f"  {f}")
    return 0
