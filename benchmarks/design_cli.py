"""Benchmark: the whole ``rwsteer design --method lqr --json`` process against the naive
python-control loop on the same speeds, side by side in one run.

* naive: per speed, the linear model (``rwsteer.models.linearize``), ``control.ss``,
  ``control.lqr`` with the same Bryson weights and ``control.poles`` of the closed loop,
  timed in this process *without* its imports (so the comparison favours the loop);
* rwsteer: the whole ``rwsteer design --method lqr --speeds SPEC --json`` process,
  interpreter start-up, imports, certificates and JSON output included.

It checks that both give the same gains and poles, and prints the best and median wall
times of each and the ratio against the target (>= 5x). Run:
``.venv/bin/python benchmarks/design_cli.py [--speeds 1:41:0.01] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import control as ct
import numpy as np

from rwsteer.cli import parse_speeds
from rwsteer.design import bryson_weights
from rwsteer.models import Parameters, linearize, sorted_poles

TARGET = 5.0
"""Required ratio naive / rwsteer (issue: design --json at least 5x faster)."""


def naive(params: Parameters, speeds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The loop a python-control user would write: gains ``(N, 4)`` and poles ``(N, 4)``."""
    Q, R = bryson_weights(("beta", "r", "phi_dot", "phi"), params=params)
    gains, poles = [], []
    for v in speeds:
        lm = linearize("sbw", float(v), params)
        Bu = lm.B[:, :1]
        sys_ = ct.ss(lm.A, Bu, np.eye(4), np.zeros((4, 1)))
        K, _, _ = ct.lqr(sys_, Q, R)
        gains.append(np.asarray(K)[0])
        poles.append(ct.poles(ct.ss(lm.A - Bu @ K, Bu, np.eye(4), np.zeros((4, 1)))))
    return np.array(gains), sorted_poles(np.array(poles))


def rwsteer_command(spec: str) -> list[str]:
    exe = Path(sys.executable).with_name("rwsteer")
    head = [str(exe)] if exe.exists() else [sys.executable, "-m", "rwsteer"]
    return [*head, "design", "--method", "lqr", "--speeds", spec, "--json"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speeds", default="1:41:0.01", help="START:STOP:STEP [m/s]")
    parser.add_argument("--repeat", type=int, default=3, help="repetitions of each (best of)")
    args = parser.parse_args(argv)
    speeds = parse_speeds(args.speeds)
    params = Parameters.reference()
    cmd = rwsteer_command(args.speeds)

    t_naive: list[float] = []
    t_cli: list[float] = []
    doc = None
    for _ in range(max(1, args.repeat)):  # alternate, so both see the same machine load
        t0 = time.perf_counter()
        K_naive, E_naive = naive(params, speeds)
        t_naive.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        run = subprocess.run(cmd, check=True, capture_output=True, text=True)
        t_cli.append(time.perf_counter() - t0)
        doc = json.loads(run.stdout)
    assert doc is not None
    K_cli = np.array([row["K"] for row in doc["results"]])
    E_cli = sorted_poles(np.array([[complex(*z) for z in row["poles"]] for row in doc["results"]]))
    dK = float(np.max(np.abs(K_cli - K_naive) / np.abs(K_naive).max(axis=1, keepdims=True)))
    dE = float(np.max(np.abs(E_cli - E_naive) / np.abs(E_naive).max(axis=1, keepdims=True)))
    statuses = sorted({row["certificate"]["status"] for row in doc["results"]})

    best_n, best_c = min(t_naive), min(t_cli)
    print(f"speeds: {speeds.size} ({args.speeds}); best and median of {len(t_cli)} runs")
    print(
        f"naive python-control loop (no imports)   : {best_n:7.3f} s  "
        f"(median {statistics.median(t_naive):.3f} s)"
    )
    print(
        f"rwsteer design --json, whole process      : {best_c:7.3f} s  "
        f"(median {statistics.median(t_cli):.3f} s)"
    )
    ratio = best_n / best_c
    verdict = "met" if ratio >= TARGET else "NOT met"
    print(
        f"ratio naive / rwsteer                     : {ratio:7.1f} x "
        f"(target >= {TARGET:g}x: {verdict})"
    )
    print(f"certificate statuses in the output        : {', '.join(statuses)}")
    print(f"agreement: gains {dK:.1e}, poles {dE:.1e} (relative to the largest per speed)")
    ok = dK < 1e-7 and dE < 1e-7
    print("numbers agree" if ok else "NUMBERS DISAGREE")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
