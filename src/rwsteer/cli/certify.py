"""``rwsteer certify``: robust LMI certificate of the emulation law over a speed interval."""

from __future__ import annotations

import argparse
import json
from typing import Final

from ._args import (
    REGION_METAVAR,
    CliError,
    add_convention_arg,
    add_region_arg,
    add_vehicle_args,
    nonnegative_float,
    params_from_args,
    parse_speeds,
    positive_float,
    ranged,
    region_from_args,
)

NAME: Final = "certify"
HELP: Final = (
    "robust LMI certificate of the emulation design over a speed interval and a box of "
    "cornering stiffnesses"
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``rwsteer certify``."""
    p.add_argument(
        "--speeds",
        required=True,
        metavar="START:STOP:STEP",
        help="speed interval [m/s]; the step is the grid of a --schedule",
    )
    p.add_argument(
        "--damping",
        type=ranged("damping"),
        default=None,
        metavar="D",
        help="fixed synthetic damping at the hand wheel [N m s/rad]",
    )
    p.add_argument(
        "--schedule",
        default=None,
        metavar=REGION_METAVAR,
        help="certify the optimal damping schedule designed for this region "
        "(design it for a slightly tighter region than --region: a schedule "
        "on the boundary of the certified region cannot be certified)",
    )
    add_region_arg(p, help="region to certify (default decay=0.2,damping_ratio=0.2)")
    p.add_argument(
        "--cf-mismatch",
        type=nonnegative_float,
        default=0.1,
        help="relative half-width of the true front cornering stiffness box (default 0.1)",
    )
    p.add_argument(
        "--cr-mismatch",
        type=nonnegative_float,
        default=0.1,
        help="relative half-width of the true rear cornering stiffness box (default 0.1)",
    )
    p.add_argument(
        "--min-width",
        type=positive_float,
        default=0.5,
        help="smallest speed sub-interval [m/s] (default 0.5)",
    )
    p.add_argument(
        "--no-back-emf-compensation",
        action="store_true",
        help="emulation law without the K_B phi_dot term",
    )
    add_convention_arg(p)
    add_vehicle_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    """Print the certificate of each speed sub-interval; 0 if all are certified, else 1."""
    import numpy as np

    from rwsteer.design import certify_robust, design

    params = params_from_args(args)
    grid = parse_speeds(args.speeds)
    if grid.size < 2:
        raise CliError(f"--speeds {args.speeds!r}: the interval needs at least two grid points")
    region = region_from_args(args.region)
    if (args.damping is None) == (args.schedule is None):
        raise CliError("give exactly one of --damping D or --schedule REGION")
    bec = not args.no_back_emf_compensation
    schedule = None
    design_region = None
    if args.schedule is not None:
        design_region = region_from_args(args.schedule, option="--schedule")
        res = design(
            "optimal-damping",
            params,
            grid,
            region=design_region,
            back_emf_compensation=bec,
            convention=args.convention,
        )
        feasible = res.region_feasible
        if feasible is not None and not np.all(feasible):
            bad = ", ".join(f"{v:g}" for v in grid[~feasible])
            raise CliError(
                f"--schedule {args.schedule!r}: no damping reaches that region at {bad} m/s"
            )
        if res.damping is None:  # optimal-damping always has a damping schedule
            raise CliError("internal error: optimal-damping returned no damping")
        schedule = (grid, np.asarray(res.damping))
    cert = certify_robust(
        params,
        (float(grid[0]), float(grid[-1])),
        region=region,
        damping=args.damping,
        schedule=schedule,
        cf_mismatch=args.cf_mismatch,
        cr_mismatch=args.cr_mismatch,
        min_width=args.min_width,
        back_emf_compensation=bec,
        convention=args.convention,
    )
    if args.json:
        doc = {
            "design": "emulation",
            "damping": args.damping,
            "schedule": None
            if schedule is None or design_region is None
            else {
                "region": design_region.as_dict(),
                "speeds": grid.tolist(),
                "damping": schedule[1].tolist(),
            },
            "region": region.as_dict(),
            "cf_mismatch": args.cf_mismatch,
            "cr_mismatch": args.cr_mismatch,
            "parameters": params.as_dict(),
            "certificate": cert.as_dict(),
        }
        print(json.dumps(doc, allow_nan=False))
    else:
        what = (
            f"damping {args.damping:g} N m s/rad"
            if design_region is None
            else f"damping schedule for {design_region.describe()}"
        )
        print(
            f"emulation with {what}; region {region.describe()}; "
            f"C_F ±{args.cf_mismatch:.0%}, C_R ±{args.cr_mismatch:.0%}"
        )
        print(f"{'from [m/s]':>10}  {'to [m/s]':>9}  status          message")
        for iv in cert.intervals:
            lo, hi = iv.speed_interval
            print(f"{lo:10.4g}  {hi:9.4g}  {iv.status:<14}  {iv.message}")
    return 0 if all(iv.status == "certified" for iv in cert.intervals) else 1
