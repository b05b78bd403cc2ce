"""``rwsteer reproduce TARGET``: regenerate the paper's figures and checks.

Targets: ``fig2`` (free-control pole maps), ``fig4`` (emulation-loop poles with
increasing damping), ``fig5`` (torque step, reduced vs full haptic model) and
``validity`` (where the linear single-track model stops being valid). Each prints its
claims table and writes its files; a FAILed claim is a finding, not an error (exit 0).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Final

from ._args import (
    add_convention_arg,
    add_output_args,
    add_region_arg,
    add_vehicle_args,
    params_from_args,
)

NAME: Final = "reproduce"
HELP: Final = "reproduce the paper's figures and claims"


def _fig2_arguments(p: argparse.ArgumentParser) -> None:
    from rwsteer.studies.fig2 import DEFAULT_PANEL_SPEED

    add_vehicle_args(p)
    add_output_args(p, default="results/fig2")
    p.add_argument(
        "--speed",
        type=float,
        default=DEFAULT_PANEL_SPEED,
        metavar="V",
        help=f"fixed speed [m/s] of panels b and c (default: {DEFAULT_PANEL_SPEED:g})",
    )
    add_convention_arg(p)


def _fig2(args: argparse.Namespace) -> int:
    from rwsteer._io import prepare_output_dir
    from rwsteer.models import validate_speed
    from rwsteer.studies import fig2_study

    params = params_from_args(args)
    validate_speed(args.speed, name="--speed")
    prepare_output_dir(args.out, force=args.force)  # refuse before computing
    result = fig2_study(params, panel_speed=args.speed, convention=args.convention)
    written = result.write(args.out, force=args.force)
    print(result.claims_table())
    for note in result.notes:
        print(f"note: {note}")
    claims = result.claims()
    n_fail = sum(not c.passed for c in claims)
    print(
        f"{len(claims) - n_fail} of {len(claims)} claims PASS; "
        f"wrote {len(written)} files to {args.out}"
    )
    return 0


def _speeds_arg(p: argparse.ArgumentParser, default: str) -> None:
    p.add_argument(
        "--speed",
        action="append",
        type=float,
        default=[],
        metavar="V",
        help=f"speed [m/s] (repeatable; default {default})",
    )


def _fig4_arguments(p: argparse.ArgumentParser) -> None:
    add_vehicle_args(p)
    add_output_args(p, default="results/fig4")
    _speeds_arg(p, "10 and 20")
    add_region_arg(p, help="target pole region (default decay=0.2,damping=0.2)")
    p.add_argument("--full", action="store_true", help="use the plant with inductance")


def _fig4(args: argparse.Namespace) -> int:
    from rwsteer.design import parse_region
    from rwsteer.studies import fig4_study

    params = params_from_args(args)
    region = parse_region(args.region) if args.region else None
    result = fig4_study(params, args.speed or [10.0, 20.0], region, full=args.full)
    files = result.write(args.out, force=args.force)
    print(result.claims_table())
    print(f"wrote {len(files)} files to {args.out}")
    return 0


def _fig5_arguments(p: argparse.ArgumentParser) -> None:
    add_vehicle_args(p)
    add_output_args(p, default="results/fig5")
    _speeds_arg(p, "10 and 20")
    p.add_argument(
        "--damping",
        type=float,
        default=None,
        metavar="D",
        help="synthetic damping [N m s/rad] (default: optimal for --region)",
    )
    add_region_arg(p, help="region for the optimal damping (default decay=0.2,damping=0.2)")


def _fig5(args: argparse.Namespace) -> int:
    from rwsteer.design import parse_region
    from rwsteer.studies import fig5_study

    params = params_from_args(args)
    region = parse_region(args.region) if args.region else None
    result = fig5_study(params, args.speed or [10.0, 20.0], damping=args.damping, region=region)
    files = result.write(args.out, force=args.force)
    print(result.claims_table())
    print(f"wrote {len(files)} files to {args.out}")
    return 0


def _validity_arguments(p: argparse.ArgumentParser) -> None:
    from rwsteer.studies.validity import DEFAULT_MAX_STEER_DEG, DEFAULT_SPEEDS, DEFAULT_STEPS

    add_vehicle_args(p)
    add_output_args(p, default="results/validity")
    _speeds_arg(p, ", ".join(f"{s:g}" for s in DEFAULT_SPEEDS))
    p.add_argument(
        "--max-steer",
        type=float,
        default=DEFAULT_MAX_STEER_DEG,
        metavar="DEG",
        help=f"steering lock [deg] (default: {DEFAULT_MAX_STEER_DEG:g})",
    )
    p.add_argument(
        "--steps",
        type=int,
        default=DEFAULT_STEPS,
        metavar="N",
        help=f"steering angles per sweep (default: {DEFAULT_STEPS})",
    )


def _validity(args: argparse.Namespace) -> int:
    from rwsteer._io import prepare_output_dir
    from rwsteer.models import validate_speeds
    from rwsteer.studies import validity_study
    from rwsteer.studies.validity import DEFAULT_SPEEDS, check_sweep_options

    params = params_from_args(args)
    speeds = validate_speeds(args.speed if args.speed else DEFAULT_SPEEDS)
    check_sweep_options(args.max_steer, args.steps)
    prepare_output_dir(args.out, force=args.force)  # refuse before computing
    result = validity_study(params, speeds, max_steer_deg=args.max_steer, steps=args.steps)
    written = result.write(args.out, force=args.force)
    claims = result.claims()
    print(result.claims_table())
    print()
    print(result.summary_text())
    n_fail = sum(not c.passed for c in claims)
    print(
        f"{len(claims) - n_fail} of {len(claims)} claims PASS; "
        f"wrote {len(written)} files to {args.out}"
    )
    return 0


Target = tuple[str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]]

TARGETS: Final[dict[str, Target]] = {
    "fig2": ("free-control pole maps of the paper's Fig. 2a-e", _fig2_arguments, _fig2),
    "fig4": (
        "emulation-loop poles with increasing synthetic damping (Fig. 4)",
        _fig4_arguments,
        _fig4,
    ),
    "fig5": (
        "unit hand-wheel torque step, reduced vs full haptic model (Fig. 5)",
        _fig5_arguments,
        _fig5,
    ),
    "validity": (
        "where the linear single-track model stops being valid (nonlinear tyres)",
        _validity_arguments,
        _validity,
    ),
}
"""Reproduction targets: name -> (description, add_arguments, run)."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The targets of ``rwsteer reproduce`` as sub-subcommands."""
    targets = p.add_subparsers(dest="target", required=True, parser_class=type(p))
    for name, (description, add, run_target) in TARGETS.items():
        tp = targets.add_parser(name, help=description, description=description)
        add(tp)
        tp.set_defaults(_target_run=run_target)


def run(args: argparse.Namespace) -> int:
    """Run the chosen target."""
    result: int = args._target_run(args)
    return result
