"""``rwsteer reproduce TARGET``: regenerate the paper's figures and checks.

Targets: ``fig2`` (free-control pole maps), ``fig4`` (emulation-loop poles with
increasing damping), ``fig5`` (torque step, reduced vs full haptic model) and
``validity`` (where the linear single-track model stops being valid). Each refuses a
non-empty output folder before computing (unless ``--force``), writes its files, prints
its claims table and ends with ``N of M claims PASS; wrote K files to OUT``.

A FAILed claim is a finding about the paper's statement on this machine, not an error:
the exit status is 0. With ``--check`` the status is 1 when any claim fails (the files
are still written, and one line on standard error names the failed claims), so a
script or CI job can require that a machine reproduces the paper.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Final, TypeVar

from ._args import (
    add_convention_arg,
    add_output_args,
    add_region_arg,
    add_vehicle_args,
    params_from_args,
    region_from_args,
)

if TYPE_CHECKING:  # the studies are imported lazily, when a target runs
    from rwsteer.studies.claims import StudyResult

    R = TypeVar("R", bound=StudyResult)

NAME: Final = "reproduce"
HELP: Final = "reproduce the paper's figures and claims"

CHECK_FAILED: Final = 1
"""Exit status of ``--check`` when a claim fails."""


def _reproduce(
    args: argparse.Namespace,
    compute: Callable[[], R],
    details: Callable[[R], Sequence[str]] = lambda _: (),
) -> int:
    """Run one target: refuse, compute, write, print; the exit status.

    Parameters
    ----------
    args
        Parsed arguments with ``out``, ``force`` and ``check``.
    compute
        Runs the study (called after the output folder was accepted).
    details
        Lines printed between the claims table and the closing count line.

    Returns
    -------
    int
        0, or :data:`CHECK_FAILED` with ``--check`` when a claim fails.
    """
    from rwsteer._io import check_output_dir

    check_output_dir(args.out, force=args.force)  # refuse before computing
    result = compute()
    written = result.write(args.out, force=args.force)
    print(result.claims_table())
    for line in details(result):
        print(line)
    claims = result.claims()
    failed = [c.id for c in claims if not c.passed]
    print(
        f"{len(claims) - len(failed)} of {len(claims)} claims PASS; "
        f"wrote {len(written)} files to {args.out}"
    )
    if args.check and failed:
        print(
            f"rwsteer: check failed: {len(failed)} of {len(claims)} claims FAIL: "
            + ", ".join(failed),
            file=sys.stderr,
        )
        return CHECK_FAILED
    return 0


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
    from rwsteer.models import validate_speed
    from rwsteer.studies import Fig2Result, fig2_study

    params = params_from_args(args)
    validate_speed(args.speed, name="--speed")

    def notes(result: Fig2Result) -> list[str]:
        return [f"note: {note}" for note in result.notes]

    return _reproduce(
        args,
        lambda: fig2_study(params, panel_speed=args.speed, convention=args.convention),
        notes,
    )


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
    add_region_arg(p, help="target pole region (default decay=0.2,damping_ratio=0.2)")
    p.add_argument("--full", action="store_true", help="use the plant with inductance")


def _fig4(args: argparse.Namespace) -> int:
    from rwsteer.models import validate_speeds
    from rwsteer.studies import fig4_study

    params = params_from_args(args)
    region = None if args.region is None else region_from_args(args.region)
    speeds = validate_speeds(args.speed or [10.0, 20.0])
    return _reproduce(args, lambda: fig4_study(params, speeds, region, full=args.full))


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
    add_region_arg(p, help="region for the optimal damping (default decay=0.2,damping_ratio=0.2)")


def _fig5(args: argparse.Namespace) -> int:
    from rwsteer.models import validate_speeds
    from rwsteer.studies import fig5_study

    params = params_from_args(args)
    region = None if args.region is None else region_from_args(args.region)
    speeds = validate_speeds(args.speed or [10.0, 20.0])
    return _reproduce(args, lambda: fig5_study(params, speeds, damping=args.damping, region=region))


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
    from rwsteer.models import validate_speeds
    from rwsteer.studies import ValidityResult, validity_study
    from rwsteer.studies.validity import DEFAULT_SPEEDS, check_sweep_options

    params = params_from_args(args)
    speeds = validate_speeds(args.speed if args.speed else DEFAULT_SPEEDS)
    check_sweep_options(args.max_steer, args.steps)

    def text(result: ValidityResult) -> list[str]:
        return ["", result.summary_text()]

    return _reproduce(
        args,
        lambda: validity_study(params, speeds, max_steer_deg=args.max_steer, steps=args.steps),
        text,
    )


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
        tp.add_argument(
            "--check",
            action="store_true",
            help="exit with status 1 when any claim FAILs (default: a FAIL is a finding, status 0)",
        )
        tp.set_defaults(_target_run=run_target)


def run(args: argparse.Namespace) -> int:
    """Run the chosen target."""
    result: int = args._target_run(args)
    return result
