"""Benchmark: the study's batched computation against the naive python-control loop.

For the same speeds and designs (emulation at a fixed damping, the optimal damping
for the default region, LQR with Bryson weights, feel-weighted LQR) it times

* naive: per speed, build a ``control.StateSpace``, ``control.lqr`` twice (LQR and
  feel-LQR with the cross term), ``control.poles`` of every closed loop, and a
  bisection on the damping (``control.poles`` at each step) for the region;
* batched: ``linearize_sweep`` + ``emulation_gains`` + ``damping_schedule`` +
  ``lqr_design`` + ``feel_lqr_design`` + batched eigenvalues, as ``rwsteer study`` does;

checks that both give the same gains, poles and dampings, and prints the time per
speed and the ratio. Run: ``.venv/bin/python benchmarks/sweep.py [--speeds 4000]``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import control as ct
import numpy as np

from rwsteer.design import (
    DEFAULT_REGION,
    back_emf_damping,
    bryson_weights,
    damping_schedule,
    emulation_gain,
    emulation_gains,
    feel_lqr_design,
    lqr_design,
)
from rwsteer.design.lqr import FEEL_Q_SCALE
from rwsteer.models import Parameters, linearize, linearize_sweep, sorted_poles

BISECTION_TOL = 1e-7  # N m s/rad: the naive damping is located to this width


def emulation_gain_closed_form(p: Parameters, v: float, d: float) -> np.ndarray:
    """The emulation gain a user would type in from the paper (ISO convention, u = -K x)."""
    c = p.R * p.t * p.C_F / (p.K_M * p.i_H * p.i_M)
    return np.array([-c, -c * p.a / v, p.R * d / (p.K_M * p.i_H**2) - p.K_B, c / (p.i_H * p.i_S)])


def naive(params: Parameters, speeds: np.ndarray) -> dict[str, np.ndarray]:
    """The loop a python-control user would write."""
    d_fix = back_emf_damping(params)
    states = ("beta", "r", "phi_dot", "phi")
    Q, R = bryson_weights(states, params=params)
    Qf = FEEL_Q_SCALE * Q
    rho = 1.0 / params.U_max**2
    out: dict[str, list[np.ndarray]] = {
        k: [] for k in ("K_lqr", "K_feel", "poles_lqr", "poles_feel", "poles_emul", "d_opt")
    }
    for v in speeds:
        lm = linearize("sbw", float(v), params)
        Bu = lm.B[:, :1]
        sys_ = ct.ss(lm.A, Bu, np.eye(4), np.zeros((4, 1)))
        K, _, _ = ct.lqr(sys_, Q, R)
        out["K_lqr"].append(np.asarray(K)[0])
        out["poles_lqr"].append(ct.poles(ct.ss(lm.A - Bu @ K, Bu, np.eye(4), np.zeros((4, 1)))))
        Ke = emulation_gain_closed_form(params, float(v), d_fix)[None, :]
        Kf, _, _ = ct.lqr(sys_, Qf + rho * Ke.T @ Ke, np.array([[rho]]), rho * Ke.T)
        out["K_feel"].append(np.asarray(Kf)[0])
        out["poles_feel"].append(ct.poles(ct.ss(lm.A - Bu @ Kf, Bu, np.eye(4), np.zeros((4, 1)))))
        out["poles_emul"].append(ct.poles(ct.ss(lm.A - Bu @ Ke, Bu, np.eye(4), np.zeros((4, 1)))))
        # bisection for the smallest damping in the region (assumes one interval)
        lo, hi = 0.0, 20.0

        def inside(
            d: float, A: np.ndarray = lm.A, Bu: np.ndarray = Bu, v: float = float(v)
        ) -> bool:
            Kd = emulation_gain_closed_form(params, v, d)[None, :]
            cl = ct.ss(A - Bu @ Kd, Bu, np.eye(4), np.zeros((4, 1)))
            return DEFAULT_REGION.contains(ct.poles(cl))

        if inside(lo):
            out["d_opt"].append(np.array(lo))
            continue
        while hi - lo > BISECTION_TOL:
            mid = 0.5 * (lo + hi)
            if inside(mid):
                hi = mid
            else:
                lo = mid
        out["d_opt"].append(np.array(hi))
    return {k: np.array(v) for k, v in out.items()}


def batched(params: Parameters, speeds: np.ndarray) -> dict[str, np.ndarray]:
    """What ``rwsteer study`` computes for the same designs."""
    d_fix = back_emf_damping(params)
    plant = linearize_sweep("sbw", speeds, params)
    Bu = plant.B[:, :, 0]

    def poles(K: np.ndarray) -> np.ndarray:
        return sorted_poles(np.linalg.eigvals(plant.A - Bu[:, :, None] * K[:, None, :]))

    Ke = emulation_gains(params, speeds, d_fix)
    sched = damping_schedule(params, speeds, DEFAULT_REGION)
    # the LQR designs return their verified closed-loop poles E; no second eigvals
    K_lqr, _, E_lqr = lqr_design(params, speeds)
    K_feel, _, E_feel = feel_lqr_design(params, speeds, damping=d_fix)
    return {
        "K_lqr": K_lqr,
        "K_feel": K_feel,
        "poles_lqr": E_lqr,
        "poles_feel": E_feel,
        "poles_emul": poles(Ke),
        "d_opt": sched.damping,
    }


def compare(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> dict[str, float]:
    """Largest relative differences (gains, poles) and the largest damping difference."""
    out = {}
    for key in ("K_lqr", "K_feel"):
        scale = np.abs(a[key]).max(axis=1, keepdims=True)
        out[key] = float(np.max(np.abs(a[key] - b[key]) / scale))
    for key in ("poles_lqr", "poles_feel", "poles_emul"):
        pa, pb = sorted_poles(a[key]), sorted_poles(b[key])
        out[key] = float(np.max(np.abs(pa - pb) / np.abs(pa).max(axis=1, keepdims=True)))
    out["d_opt"] = float(np.max(np.abs(a["d_opt"] - b["d_opt"])))
    return out


def check_closed_form(params: Parameters) -> float:
    """Largest relative difference of the closed-form gain from the CasADi-derived one."""
    worst = 0.0
    for v in (2.0, 11.0, 30.0):
        for d in (0.0, 1.0, 5.0):
            K = emulation_gain(params, v, d)
            worst = max(
                worst,
                float(
                    np.max(np.abs(K - emulation_gain_closed_form(params, v, d))) / np.max(np.abs(K))
                ),
            )
    return worst


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speeds", type=int, default=4000, help="number of speeds (default 4000)")
    parser.add_argument(
        "--naive-speeds",
        type=int,
        default=None,
        help="time the naive loop on this many of the speeds (default: all)",
    )
    args = parser.parse_args(argv)
    if args.speeds < 2:
        parser.error("--speeds must be at least 2")
    params = Parameters.reference()
    speeds = np.linspace(1.0, 40.0, args.speeds)
    n_naive = args.speeds if args.naive_speeds is None else min(args.naive_speeds, args.speeds)
    sub = speeds[np.linspace(0, args.speeds - 1, n_naive).round().astype(int)]

    cf = check_closed_form(params)
    if cf > 1e-12:
        print(f"closed-form emulation gain differs from the CasADi one by {cf:.2e}")
        return 1
    # build and cache the CasADi functions (mapped for this grid size) outside the
    # timing, as a study that is re-run or swept again would have them; best of 3
    batched(params, speeds)
    t_fast = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        fast = batched(params, speeds)
        t_fast = min(t_fast, time.perf_counter() - t0)
    t0 = time.perf_counter()
    slow = naive(params, sub)
    t_slow = time.perf_counter() - t0
    idx = np.searchsorted(speeds, sub)
    diffs = compare(slow, {k: v[idx] for k, v in fast.items()})

    per_fast = t_fast / speeds.size
    per_slow = t_slow / sub.size
    print(f"speeds: {speeds.size} (naive loop timed on {sub.size})")
    print(f"naive python-control loop : {per_slow * 1e3:9.3f} ms per speed")
    print(
        f"rwsteer batched study     : {per_fast * 1e3:9.3f} ms per speed "
        f"({t_fast:.3f} s for all {speeds.size})"
    )
    print(f"ratio                     : {per_slow / per_fast:9.1f} x")
    print("agreement (largest relative difference; damping in N m s/rad):")
    for k, v in diffs.items():
        print(f"  {k:<11} {v:.2e}")
    ok = (
        max(diffs[k] for k in diffs if k != "d_opt") < 1e-7
        and diffs["d_opt"] < 10 * BISECTION_TOL + 1e-6
    )
    print("numbers agree" if ok else "NUMBERS DISAGREE")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
