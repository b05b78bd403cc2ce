"""Benchmark: the feel-optimal schedule on the default grid, and naive IPOPT solves.

In one run, on the default study grid (391 speeds, 1-40 m/s by 0.1) and the reference
machine, it times

* ``feel_optimal_design`` twice: the first call also builds the CasADi functions and
  the IPOPT solvers (as in a fresh process, e.g. ``rwsteer study``), the second reuses
  them (cached per structure); for each the wall and CPU time, the stages (setup:
  plants, feel terms and the knots' objective; the continuation sweep; the joint NLP
  with its rounds; the verification by eigenvalues), IPOPT's iteration counts and
  status, the knots, constrained speeds and polynomials of the joint NLP, and how many
  speeds verify;
* with ``--naive``: one IPOPT NLP per grid speed, each started from the
  ``feel-emulation`` law (the per-speed NLP of the sweep: no continuation, no knots,
  no joint NLP), with its time, iterations, verified speeds and objective;

and prints the ratios. It always exits 0 when everything ran (a measurement).

Run: ``.venv/bin/python benchmarks/feel_optimal.py [--naive]``.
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
    """One cold IPOPT NLP per speed from the feel-emulation law (the sweep's per-speed
    NLP with the speed's own feel terms, no smoothness)."""
    opts = FeelOptimalOptions()
    nominal, robust_design, robust = opts.regions(DEFAULT_REGION)
    pl = fo._plants(params, v, "iso")
    feel = fo._feel_terms(params, pl, opts)
    mats = fo._box_matrices(pl, fo._box_points(opts), opts.stiffness_box)
    K0 = np.array(damping_schedule(params, v, nominal, law="front-axle").K)
    d = fo._nlp_data(mats, pl, feel, v, K0, nominal, robust_design)
    Z0 = fo._initial_point(mats, pl, K0, d, feel)
    st = fo._one_speed(d.n_polys, False)
    sw = fo._speed_weights(v)
    H, g = fo._grid_quadratics(feel, opts.weights, sw)
    Z = np.empty_like(Z0)
    iters = fails = 0
    for k in range(v.size):
        out = fo._solve(
            st,
            opts,
            H=H[k],
            g=g[k],
            G=feel.tgK[k][None, :],
            g0=feel.tg0[k : k + 1],
            rho=opts.penalty * sw[k] * d.w0[k : k + 1],
            polys=d.polys[k],
            x0=Z0[k],
            lam_x0=np.zeros(Z0.shape[1]),
            lam_g0=None,
        )
        Z[k] = out.x
        iters += out.iterations
        fails += 0 if out.success else 1
    K = Z[:, :4] * feel.gain_scale
    ver = fo._verify(pl, feel, mats, K, DEFAULT_REGION, robust, opts)
    return {
        "iterations": iters,
        "failures": fails,
        "verified": int(ver.feasible.sum()),
        "objective": fo._objective_terms(K, feel, v, opts.weights)["total"],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--naive", action="store_true", help="also time one cold IPOPT NLP per speed"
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
            f"({s.sweep_iterations} IPOPT iterations over its speeds, {s.sweep_failures} "
            f"failures), joint NLP {s.joint_time:.2f} s ({s.iterations} iterations in "
            f"{s.rounds} round(s), {s.return_status}; {s.knots} knots, "
            f"{s.constrained_speeds} constrained speeds, {s.polynomials} polynomials), "
            f"verification {s.verify_time:.2f} s"
        )
        print(
            f"  verified at {int(res.region_feasible.sum())} of {len(res)} speeds; "
            f"objective {res.objective['total']:.4f}; max |gradient error| "
            f"{100 * float(np.max(np.abs(res.gradient_error))):.3f} %"
        )
    if args.naive:
        ours_wall, ours_cpu = runs["second call (cached solvers)"]
        out, wall, cpu = timed(lambda: naive_per_speed(params, v))
        print(
            f"naive, one IPOPT NLP per speed from feel-emulation: {wall:.2f} s wall, "
            f"{cpu:.2f} s CPU, {out['iterations']} iterations, {out['failures']} failures, "
            f"verified at {out['verified']} of {v.size}, objective {out['objective']:.4f}"
        )
        print(
            f"ratio naive / feel-optimal (cached): {wall / ours_wall:.2f} x wall, "
            f"{cpu / ours_cpu:.2f} x CPU"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
