"""Benchmark: nanoseconds per ``rwsteer_voltage`` call of the exported C, at ``-O2``.

For each design method (and each C type) it exports the controller for the reference
machine on the default grid (1 to 30 m/s by 0.5 m/s, 59 points) with
:func:`rwsteer.design.export_c.export_c`, compiles ``benchmarks/c_voltage_driver.c``
together with the exported ``rwsteer.c`` (two translation units, so the call is not
inlined) with ``gcc -std=c99 -Wall -Wextra -pedantic -Werror -O2``, and prints the
best of several timed runs of ``--calls`` calls. The time includes the loop and the
load of the inputs, which cycle through 1024 speeds (over and slightly beyond the
valid range, so the clamping branches are taken too) and random states.

Run: ``.venv/bin/python benchmarks/c_voltage.py [--calls 10000000] [--repeats 5]``.
"""

from __future__ import annotations

import argparse
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from rwsteer.design import Method
from rwsteer.design.export_c import EXPORT_METHODS, EXPORT_REALS, CReal, export_c
from rwsteer.models import Parameters

DRIVER = Path(__file__).resolve().parent / "c_voltage_driver.c"
FLAGS = ("-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-O2")


def time_method(
    method: Method, real: CReal, calls: int, repeats: int, work: Path, cc: str
) -> float:
    """Nanoseconds per call (best of ``repeats`` runs of ``calls`` calls)."""
    folder = work / f"{method}-{real}"
    export_c(method, Parameters.reference(), folder, real=real)
    exe = folder / "bench"
    srcs = sorted(p.name for p in folder.glob("*.c"))  # emulation: rwsteer_casadi.c too
    subprocess.run(
        [cc, *FLAGS, f"-DREAL={real}", "-I", str(folder), str(DRIVER), *srcs, "-o", str(exe)],
        cwd=folder,
        check=True,
        capture_output=True,
        text=True,
    )
    out = subprocess.run(
        [str(exe), str(calls), str(repeats)], check=True, capture_output=True, text=True
    ).stdout.split()
    return float(out[0])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=10_000_000, help="calls per timed run")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs (the best is kept)")
    parser.add_argument("--cc", default="gcc", help="C compiler (default gcc)")
    args = parser.parse_args(argv)
    cc = shutil.which(args.cc)
    if cc is None:
        print(f"c_voltage: compiler {args.cc!r} not found", file=sys.stderr)
        return 2
    version = subprocess.run([cc, "--version"], capture_output=True, text=True, check=True)
    print(f"{version.stdout.splitlines()[0]}; {platform.machine()}; flags {' '.join(FLAGS)}")
    print(f"{args.calls} calls per run, best of {args.repeats}; default grid 1:30:0.5 m/s")
    print(f"{'method':<16}" + "".join(f"{real + ' [ns/call]':>18}" for real in EXPORT_REALS))
    with tempfile.TemporaryDirectory(prefix="rwsteer-c-bench-") as tmp:
        for method in EXPORT_METHODS:
            times = [
                time_method(method, real, args.calls, args.repeats, Path(tmp), cc)
                for real in EXPORT_REALS
            ]
            print(f"{method:<16}" + "".join(f"{t:18.2f}" for t in times))
    return 0


if __name__ == "__main__":
    sys.exit(main())
