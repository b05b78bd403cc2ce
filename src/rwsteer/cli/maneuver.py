"""``rwsteer maneuver``: closed-loop manoeuvres of one design on the nonlinear machine.

Two manoeuvres, each a sub-subcommand: ``weave`` (the hand-wheel angle imposed as a sine,
the torque–a_y and angle–a_y loops and their metrics) and ``lane-change`` (a double lane
change sized for the machine, driven by a preview driver model). Without ``--out`` the
metrics are printed (``--json``: one JSON object with the parameters, the metrics and the
time series); with ``--out`` the JSON, a CSV of the time series and the figures are
written as well, staged and moved into place together.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import TYPE_CHECKING, Any, Final

from ._args import (
    CliError,
    add_convention_arg,
    add_output_args,
    add_region_arg,
    add_vehicle_args,
    params_from_args,
    positive_float,
    region_from_args,
)

if TYPE_CHECKING:
    from rwsteer.studies.catalog import Metric

NAME: Final = "maneuver"
HELP: Final = "closed-loop manoeuvres (weave, double lane change) on the nonlinear machine"

FIGURE_CHOICES: Final = ("png", "svg")


def _common(p: argparse.ArgumentParser) -> None:
    from rwsteer.models.closed_loop import ACTUATOR_MODELS
    from rwsteer.models.nonlinear import TYRES
    from rwsteer.studies.maneuvers import MANEUVER_DESIGNS

    p.add_argument(
        "--design",
        required=True,
        choices=MANEUVER_DESIGNS,
        metavar="NAME",
        help=f"design of the study: {', '.join(MANEUVER_DESIGNS)}",
    )
    p.add_argument("--speed", required=True, type=positive_float, metavar="V", help="speed [m/s]")
    p.add_argument(
        "--tyre", choices=TYRES, default="magic", help="tyre law: magic (default) or linear"
    )
    p.add_argument(
        "--actuator",
        choices=ACTUATOR_MODELS,
        default="servo",
        help="rear actuator of the steer-by-wire machine: servo (the [actuator] parameters, "
        "default) or ideal",
    )
    p.add_argument(
        "--tyre-scale",
        type=positive_float,
        default=1.0,
        metavar="S",
        help="multiply the simulated machine's C_F and C_R by S after the design: a tyre "
        "change the controller does not know of (default 1)",
    )
    p.add_argument(
        "--identify",
        action="store_true",
        help="adaptive design (steer-by-wire only): identify C_F and C_R by recursive "
        "least squares during the manoeuvre and recompute the gain with them",
    )
    add_region_arg(p, help="pole region of the designs that design for one (default region)")
    add_convention_arg(p)
    add_vehicle_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object (with the series)")
    add_output_args(p, default=None)
    p.add_argument(
        "--formats",
        default="png,svg",
        metavar="LIST",
        help="figure files written with --out, a comma-separated subset of png,svg "
        "(default png,svg)",
    )


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The two manoeuvres as sub-subcommands of ``rwsteer maneuver``."""
    from ._args import Parser

    sub = p.add_subparsers(dest="maneuver", required=True, parser_class=Parser)
    weave = sub.add_parser(
        "weave",
        help="weave test: hand-wheel angle imposed as a sine, torque and angle loops",
        description="Weave test: the hand-wheel angle is imposed as a sine (a steering "
        "robot) with the amplitude that makes a_y peak at --amplitude g; the metrics are "
        "measured after the transient, at the instant a_y crosses zero rising.",
    )
    _common(weave)
    weave.add_argument(
        "--frequency", type=positive_float, default=0.2, metavar="F", help="[Hz] (default 0.2)"
    )
    weave.add_argument(
        "--amplitude",
        type=positive_float,
        default=0.1,
        metavar="A",
        help="peak lateral acceleration [g] (default 0.1)",
    )
    weave.set_defaults(_maneuver=_run_weave)
    lane = sub.add_parser(
        "lane-change",
        help="double lane change sized for the machine, closed by a preview driver",
        description="Double lane change (ISO 3888-1 section structure, sized for the "
        "machine) driven by MacAdam's optimal preview driver model.",
    )
    _common(lane)
    lane.add_argument(
        "--preview",
        type=positive_float,
        default=None,
        metavar="T",
        help="driver preview time [s] (default 2)",
    )
    lane.set_defaults(_maneuver=_run_lane_change)


def _formats(text: str) -> tuple[Any, ...]:
    items = [f.strip() for f in text.split(",") if f.strip()]
    for f in items:
        if f not in FIGURE_CHOICES:
            raise CliError(
                f"--formats {text!r}: format {f!r} is unknown; allowed: {', '.join(FIGURE_CHOICES)}"
            )
    if len(set(items)) != len(items):
        raise CliError(f"--formats {text!r}: a format is given twice")
    return tuple(f for f in FIGURE_CHOICES if f in items)


def run(args: argparse.Namespace) -> int:
    """Run the chosen manoeuvre; returns 0."""
    from rwsteer._io import check_output_dir

    formats = _formats(args.formats)
    params = params_from_args(args)
    region = region_from_args(args.region)
    if args.out is not None:
        check_output_dir(args.out, force=args.force)  # before any work
    result = args._maneuver(args, params, region)
    if args.out is not None:
        files = result.write(args.out, force=args.force, formats=formats)
    if args.json:
        print(json.dumps(result.to_json(), allow_nan=False))
    else:
        _print_metrics(result)
        if args.out is not None:
            print(f"wrote {len(files)} files to {args.out}: {', '.join(p.name for p in files)}")
    return 0


def _identification(args: argparse.Namespace) -> Any:
    from rwsteer.design.identification import IdentificationSettings

    return IdentificationSettings() if args.identify else None


def _run_weave(args: argparse.Namespace, params: Any, region: Any) -> Any:
    from rwsteer.studies.weave import weave_test

    return weave_test(
        args.design,
        params,
        args.speed,
        frequency=args.frequency,
        amplitude=args.amplitude,
        tyre=args.tyre,
        actuator=args.actuator,
        convention=args.convention,
        region=region,
        tyre_scale=args.tyre_scale,
        identification=_identification(args),
    )


def _run_lane_change(args: argparse.Namespace, params: Any, region: Any) -> Any:
    from rwsteer.studies.double_lane_change import PreviewDriver, lane_change

    driver = PreviewDriver() if args.preview is None else PreviewDriver(preview_time=args.preview)
    return lane_change(
        args.design,
        params,
        args.speed,
        driver=driver,
        tyre=args.tyre,
        actuator=args.actuator,
        convention=args.convention,
        region=region,
        tyre_scale=args.tyre_scale,
        identification=_identification(args),
    )


def _print_metrics(result: Any) -> None:
    from rwsteer.studies.double_lane_change import LANE_CHANGE_METRICS, LaneChangeResult
    from rwsteer.studies.weave import WEAVE_METRICS

    s = result.setup
    where = f"{s.design} at {s.speed:g} m/s, {s.tyre} tyres"
    if s.tyre_scale != 1.0:
        where += f" (C_F, C_R x{s.tyre_scale:g})"
    if s.steering == "sbw":
        where += f", {s.actuator} rear actuator"
    if s.identification is not None:
        where += ", identification on"
    specs: tuple[Metric, ...]
    if isinstance(result, LaneChangeResult):
        specs = LANE_CHANGE_METRICS
        print(
            f"double lane change: {where}; path scaled x{result.path.scale(s.speed):.3g}, "
            f"preview {result.driver.preview_time:g} s"
        )
    else:
        specs = WEAVE_METRICS
        print(
            f"weave {result.frequency:g} Hz, {result.amplitude:g} g: {where}; hand-wheel "
            f"amplitude {math.degrees(result.theta_amplitude):.4g} deg"
        )
    width = max(len(m.name) for m in specs)
    for m in specs:
        value = result.metrics[m.name]
        text = "-" if value is None else f"{value:.5g}"
        print(f"  {m.name:<{width}}  {text:>10}  {m.unit}")
    if isinstance(result, LaneChangeResult) and result.saturation:
        parts = ", ".join(f"{k} {v:.3g} s" for k, v in result.saturation.items())
        print(f"  time beyond each limit's linear range: {parts}")
    ident = result.identification
    if ident is not None:
        from rwsteer.studies.maneuvers import CONVERGENCE_BAND

        conv = ident["convergence_time"]
        when = (
            f"within {100 * CONVERGENCE_BAND:g} % after {conv:.3g} s"
            if conv is not None
            else f"not within {100 * CONVERGENCE_BAND:g} % at the end"
        )
        print(
            f"  identified C_F {ident['C_F_hat']:.6g} N/rad ({ident['error_F']:+.2f} %), "
            f"C_R {ident['C_R_hat']:.6g} N/rad ({ident['error_R']:+.2f} %) against the "
            f"machine's {ident['C_F']:.6g} and {ident['C_R']:.6g}; {when}; gain recomputed "
            f"{ident['gain_updates']} times"
        )
