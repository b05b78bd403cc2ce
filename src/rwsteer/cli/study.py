"""``rwsteer study``: the speed-sweep comparison of the designs, written as a report folder."""

from __future__ import annotations

import argparse
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Final

from ._args import (
    CliError,
    add_region_arg,
    add_vehicle_args,
    params_from_args,
    parse_speeds,
    ranged,
    sensors_from_args,
)

NAME: Final = "study"
HELP: Final = "compare the designs across speed and write a report"

COMPUTE_SHARE: Final = 0.6
"""Share of the progress bar given to the computation; drawing and writing get the rest."""


class ProgressBar:
    """A one-line progress bar on a terminal; silent when the stream is not a TTY."""

    def __init__(self, stream: IO[str] | None = None, width: int = 30) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.width = width
        self.t0 = time.perf_counter()

    def __call__(self, stage: str, fraction: float) -> None:
        if not self.enabled:
            return
        n = round(max(0.0, min(1.0, fraction)) * self.width)
        bar = "#" * n + "-" * (self.width - n)
        dt = time.perf_counter() - self.t0
        self.stream.write(f"\r[{bar}] {100 * fraction:3.0f}% {dt:5.1f} s  {stage:<28}")
        if fraction >= 1.0:
            self.stream.write("\n")
        self.stream.flush()


def _default_out(vehicle: str) -> str:
    """``results/<vehicle>-<UTC timestamp>``, with ``-2``, ``-3``... if that exists."""
    stem = Path(vehicle).stem if vehicle.endswith(".toml") else vehicle
    base = f"results/{stem}-{datetime.now(UTC).strftime('%Y%m%d-%H%M%S')}"
    out, k = base, 1
    while Path(out).exists():
        k += 1
        out = f"{base}-{k}"
    return out


def _jobs(text: str) -> int:
    """argparse type of ``--jobs``: an integer in [1, 64]."""
    from rwsteer._parallel import check_jobs
    from rwsteer.errors import ParameterError

    try:
        return check_jobs(int(text))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"jobs = {text!r} is not allowed; allowed: an integer in [1, 64]"
        ) from None
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``rwsteer study``."""
    from rwsteer.studies import DESIGNS

    add_vehicle_args(p, sensors=True)
    p.add_argument(
        "--speeds",
        metavar="START:STOP:STEP",
        help="speed grid [m/s] (default 1:40:0.1; at most 10000 points)",
    )
    p.add_argument(
        "--sample-time",
        type=float,
        default=1e-3,
        metavar="T",
        help="ECU sample time of the sampled-data metrics [s] (default 0.001)",
    )
    p.add_argument(
        "--delay",
        type=int,
        choices=(0, 1),
        default=0,
        help="computation delay of the sampled-data metrics in samples (default 0)",
    )
    add_region_arg(p, help="pole region (default decay=0.2,damping_ratio=0.2)")
    p.add_argument(
        "--designs",
        default=",".join(DESIGNS),
        metavar="LIST",
        help=f"comma-separated subset of {','.join(DESIGNS)} (default: all)",
    )
    p.add_argument(
        "--damping",
        type=ranged("damping"),
        default=None,
        metavar="D",
        help="fixed synthetic damping [N m s/rad] of emulation and feel-lqr "
        "(default: the motor's back-EMF damping)",
    )
    p.add_argument(
        "--step-torque",
        type=ranged("step_torque"),
        default=1.0,
        metavar="T",
        help="hand-wheel torque step for the effort metrics [N m] (default 1)",
    )
    p.add_argument(
        "--formats",
        default="png",
        metavar="LIST",
        help="figure files to write beside report.html, a comma-separated subset of "
        "png,svg (default png; the report embeds the PNGs)",
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="output folder (default results/<vehicle>-<UTC timestamp>)",
    )
    p.add_argument("--force", action="store_true", help="replace an existing output folder")
    p.add_argument(
        "--jobs",
        type=_jobs,
        default=None,
        metavar="N",
        help="processes drawing the figures, 1 to 64 (default: the CPUs available; the "
        "files are the same for any N)",
    )
    p.add_argument(
        "--maneuvers",
        action="store_true",
        help="add the manoeuvre section: weave tests at 5, 11, 20 m/s and a double lane "
        "change at 11 m/s of every design on the nonlinear machine (about 10 s more)",
    )
    p.add_argument(
        "--identification",
        action="store_true",
        help="add the identification section: weaves of the emulation designs among "
        "--designs at 5, 11, 20 m/s after a +-30 %% tyre change with cornering-stiffness "
        "identification off and on, and adaptive lane changes at 11 m/s (about 35 s "
        "more with all three)",
    )
    p.add_argument(
        "--tradeoff",
        action="store_true",
        help="add the trade-off section: feel errors against robustness of every design, "
        "and feel-optimal designed again for stiffness boxes of +-0, 10, 20, 30 %% "
        "(needs fws-column in --designs; about 20 s more on the default grid)",
    )


def _design_names(designs: str) -> tuple[str, ...]:
    """The names in ``--designs`` (checked by the study itself)."""
    return tuple(d.strip() for d in designs.split(",") if d.strip())


def run(args: argparse.Namespace) -> int:
    """Run the study, write the report folder and print a summary; returns 0."""
    from rwsteer._io import check_output_dir
    from rwsteer._validate import STUDY_GRID
    from rwsteer.studies import (
        DEFAULT_SPEEDS,
        check_formats,
        speed_sweep,
        study_metadata,
        write_study,
    )

    from ._args import region_from_args

    started = datetime.now(UTC)
    params = params_from_args(args)
    speeds = parse_speeds(args.speeds, limit=STUDY_GRID) if args.speeds else DEFAULT_SPEEDS
    region = region_from_args(args.region)
    formats = check_formats(args.formats)
    out = args.out or _default_out(args.vehicle)
    check_output_dir(out, force=args.force)  # before any work
    adaptive: tuple[str, ...] = ()
    if args.identification:
        from rwsteer.studies.identification_report import IDENTIFICATION_DESIGNS

        adaptive = tuple(d for d in IDENTIFICATION_DESIGNS if d in _design_names(args.designs))
        if not adaptive:
            raise CliError(
                f"--identification needs an emulation design in --designs; allowed: "
                f"{', '.join(IDENTIFICATION_DESIGNS)}"
            )
    if args.tradeoff and "fws-column" not in _design_names(args.designs):
        raise CliError("--tradeoff needs fws-column (the feel reference) in --designs")
    bar = ProgressBar()
    result = speed_sweep(
        params,
        speeds,
        region=region,
        designs=args.designs,
        damping=args.damping,
        step_torque=args.step_torque,
        progress=lambda s, f: bar(s, COMPUTE_SHARE * f),
        sample_time=args.sample_time,
        delay=args.delay,
        sensors=sensors_from_args(args),
    )
    maneuvers = None
    if args.maneuvers:
        from rwsteer.studies import maneuver_study

        maneuvers = maneuver_study(
            params,
            tuple(result.designs),
            region=region,
            progress=lambda s, f: bar(s, COMPUTE_SHARE * (0.9 + 0.1 * f)),
        )
    identification = None
    if args.identification:
        from rwsteer.studies import identification_study

        identification = identification_study(
            params,
            adaptive,
            region=region,
            progress=lambda s, f: bar(s, COMPUTE_SHARE * (0.9 + 0.1 * f)),
        )
    tradeoff = None
    if args.tradeoff:
        from rwsteer.studies import tradeoff_study

        bar("trade-off sweep", COMPUTE_SHARE * 0.95)
        tradeoff = tradeoff_study(result)
    md = study_metadata(
        result, argv=["rwsteer", *sys.argv[1:]], started=started, vehicle=args.vehicle
    )
    names = write_study(
        result,
        out,
        force=args.force,
        metadata=md,
        formats=formats,
        progress=lambda s, f: bar(s, COMPUTE_SHARE + (1.0 - COMPUTE_SHARE) * f),
        maneuvers=maneuvers,
        jobs=args.jobs,
        identification=identification,
        tradeoff=tradeoff,
    )
    print(f"wrote {len(names)} files to {out}: {', '.join(names)}")
    for s in result.summary():
        print(
            f"  {s['design']:<16} in region at {100 * s['in_region_fraction']:5.1f} % of speeds "
            f"({s['in_region_speeds']})"
        )
    return 0
