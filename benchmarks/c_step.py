"""Benchmark: nanoseconds per ``rwsteer_step`` (the exported output feedback) at ``-O2``,
beside the per-step cost of the same controller in Python.

For each design method of :data:`rwsteer.design.METHODS` and each C type it exports
the output-feedback controller for the reference machine on the default grid (1 to
30 m/s by 0.5 m/s) at ``T = 1 ms`` with :func:`rwsteer.design.export_c.export_c`,
compiles ``benchmarks/c_step_driver.c`` together with the exported sources (separate
translation units, so the call is not inlined) with
``gcc -std=c99 -Wall -Wextra -pedantic -Werror -O2``, and prints the best of several
timed runs of ``--calls`` calls (loop and input loads included; the inputs cycle
through 1024 samples whose speed sweeps over and beyond the grid). The goal is
:data:`GOAL_NS` per call.

In the same run it times, per step, for the LQR design:

* the Python reference :class:`rwsteer.design.DiscreteController` (numpy; the table
  interpolation is redone only when the speed changes, as here every step);
* a naive python-control step: the controller at the sample's speed as a discrete
  :func:`control.ss` and one :func:`control.forced_response` step from the state.

Run: ``.venv/bin/python benchmarks/c_step.py [--calls 5000000] [--repeats 5]``.
"""

from __future__ import annotations

import argparse
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from rwsteer.design import (
    METHODS,
    DiscreteController,
    Method,
    controller_tables,
    design,
    kalman_observer,
)
from rwsteer.design.export_c import DEFAULT_EXPORT_SPEEDS, EXPORT_REALS, CReal, export_c
from rwsteer.models import Parameters

DRIVER = Path(__file__).resolve().parent / "c_step_driver.c"
FLAGS = ("-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-O2")
SAMPLE_TIME = 1e-3
GOAL_NS = 200.0
"""Target cost of one ``rwsteer_step`` call [ns] on the development machine."""


def time_c(
    method: Method, real: CReal, delay: int, calls: int, repeats: int, work: Path, cc: str
) -> float:
    """Nanoseconds per ``rwsteer_step`` call (best of ``repeats`` runs of ``calls``)."""
    folder = work / f"{method}-{real}-{delay}"
    export_c(
        method, Parameters.reference(), folder, real=real, sample_time=SAMPLE_TIME, delay=delay
    )
    exe = folder / "bench"
    srcs = sorted(p.name for p in folder.glob("*.c"))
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


def _samples(n: int) -> np.ndarray:
    rng = np.random.default_rng(1)
    grid = np.asarray(DEFAULT_EXPORT_SPEEDS)
    speed = np.linspace(grid[0] - 1.0, grid[-1] + 1.0, n)
    return np.column_stack(
        [
            speed,
            rng.uniform(-0.3, 0.3, n),
            rng.uniform(-3.0, 3.0, n),
            rng.uniform(-1.0, 1.0, n),
            rng.uniform(-3.0, 3.0, n),
        ]
    )


def time_python(steps: int) -> tuple[float, float]:
    """Nanoseconds per step of the numpy reference and of a naive python-control step."""
    import control

    P = Parameters.reference()
    grid = np.asarray(DEFAULT_EXPORT_SPEEDS)
    res = design("lqr", P, grid)
    tables = controller_tables(res, kalman_observer(P, grid, SAMPLE_TIME))
    samples = _samples(steps)
    ctrl = DiscreteController(tables)
    t0 = time.perf_counter()
    for m in samples:
        ctrl.step(m, 12.0)
    numpy_ns = (time.perf_counter() - t0) / steps * 1e9

    x: Any = np.zeros(tables.n)
    n_naive = max(20, steps // 20)
    t0 = time.perf_counter()
    for m in samples[:n_naive]:
        v = float(m[0])
        K = np.zeros(tables.n)
        K[:4] = tables.gain_at(v)
        Phi = tables.interpolate(tables.Phi, v)
        Gam = tables.interpolate(tables.Gamma, v)
        M = tables.interpolate(tables.M, v)
        C = tables.interpolate(tables.C, v)
        F = np.eye(tables.n) - M @ C
        A_k = Phi - np.outer(Gam, K)
        sys_k = control.ss(A_k @ F, A_k @ M, -K @ F, -K @ M, SAMPLE_TIME)
        y = np.column_stack([m[1:], m[1:]])
        r = control.forced_response(sys_k, T=[0.0, SAMPLE_TIME], U=y, X0=x, return_x=True)
        x = r.states[:, 1]
    naive_ns = (time.perf_counter() - t0) / n_naive * 1e9
    return numpy_ns, naive_ns


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=5_000_000, help="C calls per timed run")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs (the best is kept)")
    parser.add_argument("--python-steps", type=int, default=20_000, help="Python steps timed")
    parser.add_argument("--cc", default="gcc", help="C compiler (default gcc)")
    args = parser.parse_args(argv)
    cc = shutil.which(args.cc)
    if cc is None:
        print(f"c_step: compiler {args.cc!r} not found", file=sys.stderr)
        return 2
    version = subprocess.run([cc, "--version"], capture_output=True, text=True, check=True)
    print(f"{version.stdout.splitlines()[0]}; {platform.machine()}; flags {' '.join(FLAGS)}")
    print(
        f"rwsteer_step at T = {SAMPLE_TIME:g} s, default grid 1:30:0.5 m/s; "
        f"{args.calls} calls per run, best of {args.repeats}; goal {GOAL_NS:g} ns"
    )
    cols = [(real, delay) for real in EXPORT_REALS for delay in (0, 1)]
    print(f"{'method':<16}" + "".join(f"{f'{r} d{d} [ns]':>16}" for r, d in cols))
    worst = 0.0
    with tempfile.TemporaryDirectory(prefix="rwsteer-c-step-") as tmp:
        for method in METHODS:
            times = [
                time_c(method, real, delay, args.calls, args.repeats, Path(tmp), cc)
                for real, delay in cols
            ]
            worst = max(worst, *times)
            print(f"{method:<16}" + "".join(f"{t:16.1f}" for t in times))
    numpy_ns, naive_ns = time_python(args.python_steps)
    print("Python per step (lqr, double, delay 0):")
    print(f"  rwsteer.design.DiscreteController (numpy)      {numpy_ns:12.0f} ns")
    print(f"  naive python-control (ss + forced_response)   {naive_ns:12.0f} ns")
    verdict = "within" if worst <= GOAL_NS else "ABOVE"
    print(f"slowest C step {worst:.1f} ns ({verdict} the {GOAL_NS:g} ns goal)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
