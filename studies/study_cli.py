"""``rwsteer study``: the speed-sweep comparison of the designs, written as a report folder."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from types import FrameType
from typing import IO, Any

__all__ = ["ProgressBar", "register"]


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


def _raise_interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def _default_out(vehicle: str) -> str:
    """``results/<vehicle>-<UTC timestamp>``, with ``-2``, ``-3``... if that exists."""
    stem = Path(vehicle).stem if vehicle.endswith(".toml") else vehicle
    base = f"results/{stem}-{datetime.now(UTC).strftime('%Y%m%d-%H%M%S')}"
    out, k = base, 1
    while Path(out).exists():
        k += 1
        out = f"{base}-{k}"
    return out


def _cmd_study(args: argparse.Namespace) -> int:
    from ..cli import params_from_args, parse_speeds
    from ..design.regions import DEFAULT_REGION, parse_region
    from .report import study_metadata, write_study
    from .sweep import DEFAULT_SPEEDS, speed_sweep

    started = datetime.now(UTC)
    params = params_from_args(args)
    speeds = parse_speeds(args.speeds) if args.speeds else DEFAULT_SPEEDS
    region = parse_region(args.region) if args.region else DEFAULT_REGION
    out = args.out or _default_out(args.vehicle)
    out_path = Path(out)
    if out_path.exists() and any(out_path.iterdir()) and not args.force:
        from .._io import OutputExistsError

        raise OutputExistsError(f"output folder {out!r} is not empty; pass --force to overwrite")
    # SIGTERM behaves like Ctrl-C: the staging folder is removed, nothing partial stays.
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        bar = ProgressBar()
        result = speed_sweep(
            params,
            speeds,
            region=region,
            designs=args.designs,
            damping=args.damping,
            step_torque=args.step_torque,
            progress=lambda s, f: bar(s, 0.8 * f),
        )
        bar("writing report", 0.85)
        md = study_metadata(
            result, argv=["rwsteer", *sys.argv[1:]], started=started, vehicle=args.vehicle
        )
        names = write_study(result, out, force=args.force, metadata=md)
        bar("done", 1.0)
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(f"wrote {len(names)} files to {out}: {', '.join(names)}")
    for s in result.summary():
        print(
            f"  {s['design']:<16} in region at {100 * s['in_region_fraction']:5.1f} % of speeds "
            f"({s['in_region_speeds']})"
        )
    return 0


def register(sub: Any) -> None:
    """Add ``study`` to the ``rwsteer`` subcommand parsers."""
    from ..cli import add_vehicle_args
    from .sweep import DESIGNS

    p = sub.add_parser("study", help="compare the designs across speed and write a report")
    add_vehicle_args(p)
    p.add_argument(
        "--speeds", metavar="START:STOP:STEP", help="speed grid [m/s] (default 1:40:0.1)"
    )
    p.add_argument(
        "--region",
        metavar="decay=S,damping=Z,frequency=W",
        help="pole region (default decay=0.2,damping=0.2)",
    )
    p.add_argument(
        "--designs",
        default=",".join(DESIGNS),
        metavar="LIST",
        help=f"comma-separated subset of {','.join(DESIGNS)} (default: all)",
    )
    p.add_argument(
        "--damping",
        type=float,
        default=None,
        metavar="D",
        help="fixed synthetic damping [N m s/rad] of emulation and feel-lqr "
        "(default: the motor's back-EMF damping)",
    )
    p.add_argument(
        "--step-torque",
        type=float,
        default=1.0,
        metavar="T",
        help="hand-wheel torque step for the effort metrics [N m] (default 1)",
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="output folder (default results/<vehicle>-<UTC timestamp>)",
    )
    p.add_argument("--force", action="store_true", help="replace an existing output folder")
    p.set_defaults(_run=_cmd_study)
