"""``rwsteer study``: the speed-sweep comparison of the designs, written as a report folder."""

from __future__ import annotations

import argparse
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Final

from ._args import (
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
    )
    print(f"wrote {len(names)} files to {out}: {', '.join(names)}")
    for s in result.summary():
        print(
            f"  {s['design']:<16} in region at {100 * s['in_region_fraction']:5.1f} % of speeds "
            f"({s['in_region_speeds']})"
        )
    return 0
