"""Benchmark: the feel-optimal schedule on the default grid against naive IPOPT solves.

In one run, on the default study grid (391 speeds, 1-40 m/s by 0.1) and the reference
machine, it times

* ``feel_optimal_design`` twice: the first call also builds the CasADi functions and
  the IPOPT solvers (a fresh process), the second reuses them (cached); for each the
  wall and CPU time of the stages (setup, continuation sweep, joint NLP,
  verification), IPOPT's iteration counts and status, and how many speeds verify;
* naive: one IPOPT NLP per speed, each started from the ``feel-emulation`` law (the
  same per-speed NLP, no continuation, no smoothness, no joint NLP), with its time,
  iterations, verified speeds and objective;
* with ``--cold-joint``: the NLP over all speeds started directly from the
  ``feel-emulation`` law (no sweep; several minutes on a loaded machine);

and prints the ratios. It always exits 0 when everything ran (a measurement).

Run: ``.venv/bin/python benchmarks/feel_optimal.py [--cold-joint]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from rwsteer.design import DEFAULT_REGION, FeelOptimalOptions, damping_schedule
from rwsteer.design import feel_optimal as fo
from rwsteer.models import Parameters
from rwsteer.studies import DEFAULT_SPEEDS


def timed(fn: Callable[[], Any]) -> tuple[Any, float, float]:
    """``fn()``, its wall time and its CPU time [s]."""
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def naive_per_speed(params: Parameters, v: np.ndarray) -> dict[str, Any]:
    """One cold IPOPT NLP per speed from the feel-emulation law."""
    opts = FeelOptimalOptions()
    nominal, robust = opts.regions(DEFAULT_REGION)
    pl = fo._plants(params, v, "iso")
    feel = fo._feel_terms(params, pl, opts)
    mats = fo._box_matrices(pl, fo._box_points(opts), opts.stiffness_box)
    K0 = np.array(damping_schedule(params, v, nominal, law="front-axle").K)
    d = fo._nlp_data(mats, pl, feel, v, K0, nominal, robust, opts)
    Z0 = fo._initial_point(mats, pl, K0, d, feel)
    one = ((d.layout.n_poly,), d.layout.disk)
    solver = fo._Buffered(fo._solver(*one, False, opts.tolerance, opts.max_iterations))
    Z = np.empty_like(Z0)
    iters = fails = 0
    nz, ng = d.layout.n_z, d.layout.n_g
    for k in range(v.size):
        out, st = solver(
            x0=Z0[k], p=d.P[k], lbx=d.lbx, ubx=d.ubx, lbg=d.lbg, ubg=d.ubg,
            lam_x0=np.zeros(nz), lam_g0=np.zeros(ng),
        )  # fmt: skip
        Z[k] = out["x"]
        iters += int(st["iter_count"])
        fails += 0 if st["success"] else 1
    K = Z[:, :4] * feel.gain_scale
    ver = fo._verify(pl, feel, mats, K, DEFAULT_REGION, robust, opts)
    return {
        "iterations": iters,
        "failures": fails,
        "verified": int(ver.feasible.sum()),
        "objective": fo._objective_terms(K, feel, v, opts.weights)["total"],
    }


def cold_joint(params: Parameters, v: np.ndarray) -> dict[str, Any]:
    """The NLP over all speeds straight from the feel-emulation law."""
    opts = FeelOptimalOptions()
    nominal, _ = opts.regions(DEFAULT_REGION)
    K0 = np.array(damping_schedule(params, v, nominal, law="front-axle").K)
    res = fo.feel_optimal_design(params, v, warm_start=K0)
    return {
        "iterations": res.stats.iterations,
        "status": res.stats.return_status,
        "verified": int(res.region_feasible.sum()),
        "objective": res.objective["total"],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--cold-joint", action="store_true", help="also time the joint NLP without the sweep"
    )
    args = parser.parse_args(argv)
    params = Parameters.reference()
    v = DEFAULT_SPEEDS
    print(f"feel-optimal on {v.size} speeds ({v[0]:g}-{v[-1]:g} m/s), reference machine")
    runs = {}
    for label in ("first call (builds the solvers)", "second call (cached solvers)"):
        res, wall, cpu = timed(lambda: fo.feel_optimal_design(params, v))
        runs[label] = (wall, cpu)
        s = res.stats
        print(f"{label}: {wall:.2f} s wall, {cpu:.2f} s CPU")
        print(
            f"  setup {s.setup_time:.2f} s, sweep {s.sweep_time:.2f} s "
            f"({s.sweep_iterations} IPOPT iterations over the speeds, {s.sweep_failures} "
            f"failures), joint NLP {s.joint_time:.2f} s ({s.iterations} iterations, "
            f"{s.return_status}), verification {s.verify_time:.2f} s"
        )
        print(
            f"  verified at {int(res.region_feasible.sum())} of {len(res)} speeds; "
            f"objective {res.objective['total']:.4f}; max |gradient error| "
            f"{100 * float(np.max(np.abs(res.gradient_error))):.3f} %"
        )
    ours_wall, ours_cpu = runs["second call (cached solvers)"]
    out, wall, cpu = timed(lambda: naive_per_speed(params, v))
    print(
        f"naive, one IPOPT NLP per speed from feel-emulation: {wall:.2f} s wall, {cpu:.2f} s "
        f"CPU, {out['iterations']} iterations, {out['failures']} failures, verified at "
        f"{out['verified']} of {v.size}, objective {out['objective']:.4f}"
    )
    ratio = f"{wall / ours_wall:.2f} x wall, {cpu / ours_cpu:.2f} x CPU"
    print(f"ratio naive / feel-optimal (cached): {ratio}")
    if args.cold_joint:
        out, wall, cpu = timed(lambda: cold_joint(params, v))
        print(
            f"joint NLP straight from feel-emulation: {wall:.2f} s wall, {cpu:.2f} s CPU, "
            f"{out['iterations']} iterations ({out['status']}), verified at "
            f"{out['verified']} of {v.size}, objective {out['objective']:.4f}"
        )
        print(f"ratio cold joint / feel-optimal (cached): {wall / ours_wall:.2f} x wall")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
