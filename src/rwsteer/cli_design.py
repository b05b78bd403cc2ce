"""``rwsteer design`` and ``rwsteer certify``: state-feedback designs from the command line."""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from .design import (
    DEFAULT_REGION,
    PoleRegion,
    back_emf_damping,
    bryson_weights,
    damping_schedule,
    emulation_gains,
    feel_lqr_design,
    feel_lqr_weights,
    lqr_design,
    parse_region,
)
from .models import Parameters, linearize_sweep, sorted_poles

__all__ = ["METHODS", "DesignResult", "design", "register"]

METHODS: Final = ("emulation", "optimal-damping", "lqr", "feel-lqr")
"""Design methods of ``rwsteer design --method``."""

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class DesignResult:
    """A design evaluated on a speed grid (the content of ``rwsteer design --json``).

    Attributes
    ----------
    method : str
        One of :data:`METHODS`.
    states : tuple of str
        Plant state order of ``K``.
    speeds : numpy.ndarray
        ``(N,)`` [m/s].
    K : numpy.ndarray
        ``(N, n)``, ``u = −K x`` [V per state unit].
    damping : numpy.ndarray or None
        ``(N,)`` synthetic damping at the hand wheel [N m s/rad] (None for LQR).
    A_cl : numpy.ndarray
        ``(N, n, n)`` closed-loop matrices ``A − B_u K``.
    poles : numpy.ndarray
        ``(N, n)`` closed-loop poles, least stable first.
    Q, R, N : numpy.ndarray or None
        LQR weights per speed (``(N, n, n)``, ``(N, 1, 1)``, ``(N, n, 1)``), None if unused.
    region : PoleRegion
        Region the poles are checked against.
    """

    method: str
    states: tuple[str, ...]
    speeds: FloatArray
    K: FloatArray
    damping: FloatArray | None
    A_cl: FloatArray
    poles: NDArray[np.complex128]
    Q: FloatArray | None
    R: FloatArray | None
    N: FloatArray | None
    region: PoleRegion
    feasible: NDArray[np.bool_] | None = None

    def in_region(self) -> NDArray[np.bool_]:
        """Whether the closed-loop poles lie in the region at each speed, ``(N,)``."""
        return np.array([self.region.contains(p) for p in self.poles])


def design(
    method: str,
    params: Parameters,
    speeds: FloatArray,
    *,
    damping: float | None = None,
    region: PoleRegion = DEFAULT_REGION,
    full: bool = False,
    back_emf_compensation: bool = True,
    convention: str = "iso",
    rho: float | None = None,
) -> DesignResult:
    """Run one design method on a speed grid.

    Parameters
    ----------
    method
        ``"emulation"`` (fixed ``damping``), ``"optimal-damping"`` (smallest damping
        putting the poles in ``region``), ``"lqr"`` (Bryson weights) or ``"feel-lqr"``
        (LQR staying close to the emulation law with ``damping``).
    params
        Machine parameters.
    speeds
        ``(N,)`` [m/s].
    damping
        Synthetic damping at the hand wheel [N m s/rad];
        :func:`rwsteer.design.back_emf_damping` when omitted (ignored by
        ``optimal-damping`` and ``lqr``).
    region
        Pole region checked (and designed for by ``optimal-damping``).
    full
        Design on ``sbw-full`` (with the inductance).
    back_emf_compensation, convention
        As for :func:`rwsteer.design.emulation_gains`.
    rho
        Weight of ``feel-lqr`` on the deviation from the emulation voltage [1/V²].
    """
    if method not in METHODS:
        raise ValueError(f"method {method!r} is unknown; allowed: {', '.join(METHODS)}")
    plant = linearize_sweep("sbw-full" if full else "sbw", speeds, params, convention=convention)
    Bu = plant.B[:, :, plant.inputs.index("u")]
    d_fixed = back_emf_damping(params) if damping is None else float(damping)
    Q = R = N = None
    feasible = None
    d_out: FloatArray | None
    if method == "emulation":
        d_out = np.full(speeds.shape, d_fixed)
        K = emulation_gains(
            params,
            speeds,
            d_out,
            back_emf_compensation=back_emf_compensation,
            convention=convention,
            full=full,
        )
    elif method == "optimal-damping":
        sched = damping_schedule(
            params,
            speeds,
            region,
            full=full,
            back_emf_compensation=back_emf_compensation,
            convention=convention,
        )
        d_out, K, feasible = sched.damping, sched.K, sched.feasible
    elif method == "lqr":
        d_out = None
        K, _, _ = lqr_design(params, speeds, full=full, convention=convention)
        Qb, Rb = bryson_weights(plant.states, params=params)
        n = len(plant.states)
        Q = np.broadcast_to(Qb, (speeds.size, n, n))
        R = np.broadcast_to(Rb, (speeds.size, 1, 1))
    else:
        d_out = np.full(speeds.shape, d_fixed)
        K, _, _ = feel_lqr_design(
            params,
            speeds,
            damping=d_out,
            rho=rho,
            full=full,
            back_emf_compensation=back_emf_compensation,
            convention=convention,
        )
        Q, R, N = feel_lqr_weights(
            params,
            speeds,
            damping=d_out,
            rho=rho,
            full=full,
            back_emf_compensation=back_emf_compensation,
            convention=convention,
        )
    A_cl = plant.A - Bu[:, :, None] * K[:, None, :]
    return DesignResult(
        method=method,
        states=plant.states,
        speeds=speeds,
        K=K,
        damping=d_out,
        A_cl=A_cl,
        poles=sorted_poles(np.linalg.eigvals(A_cl)),
        Q=Q,
        R=R,
        N=N,
        region=region,
        feasible=feasible,
    )


def _matrix_or_none(M: FloatArray | None, k: int) -> Any:
    return None if M is None else np.asarray(M[k]).tolist()


def result_json(result: DesignResult, params: Parameters, *, certify: bool) -> dict[str, Any]:
    """The JSON document of ``rwsteer design --json``."""
    from .design import certify_batch

    inside = result.in_region()
    certs = certify_batch(result.A_cl, result.region) if certify else None
    rows = []
    for k, v in enumerate(result.speeds):
        if certs is not None:
            cert = certs[k].as_dict()
        else:
            cert = {"status": "not-certified", "message": "certification skipped (--no-certify)"}
        row: dict[str, Any] = {
            "speed": float(v),
            "K": result.K[k].tolist(),
            "damping": None if result.damping is None else float(result.damping[k]),
            "poles": [[float(z.real), float(z.imag)] for z in result.poles[k]],
            "A_cl": result.A_cl[k].tolist(),
            "Q": _matrix_or_none(result.Q, k),
            "R": _matrix_or_none(result.R, k),
            "N": _matrix_or_none(result.N, k),
            "in_region": bool(inside[k]),
            "certificate": cert,
        }
        if result.feasible is not None:
            row["region_feasible"] = bool(result.feasible[k])
        rows.append(row)
    return {
        "method": result.method,
        "states": list(result.states),
        "input": "u",
        "parameters": params.as_dict(),
        "region": result.region.as_dict(),
        "results": rows,
    }


def _cmd_design(args: argparse.Namespace) -> int:
    from .cli import params_from_args, speeds_from_args

    params = params_from_args(args)
    speeds = speeds_from_args(args)
    region = parse_region(args.region) if args.region else DEFAULT_REGION
    result = design(
        args.method,
        params,
        speeds,
        damping=args.damping,
        region=region,
        full=args.full,
        back_emf_compensation=not args.no_back_emf_compensation,
        convention=args.convention,
        rho=args.rho,
    )
    if args.json:
        print(json.dumps(result_json(result, params, certify=not args.no_certify), allow_nan=False))
        return 0
    inside = result.in_region()
    print(
        f"method {result.method}; region {region.describe()}; u = -K x, "
        f"states [{', '.join(result.states)}]"
    )
    head = f"{'speed':>7}  {'damping':>9}  {'in region':>9}  {'abscissa':>9}  K"
    print(head)
    for k, v in enumerate(result.speeds):
        d = "-" if result.damping is None else f"{result.damping[k]:.4g}"
        K = "  ".join(f"{x:+.5g}" for x in result.K[k])
        print(
            f"{v:7.3f}  {d:>9}  {('yes' if inside[k] else 'NO'):>9}  "
            f"{result.poles[k][0].real:9.4g}  {K}"
        )
    return 0


def _positive_float(text: str) -> float:
    x = float(text)
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return x


def _nonnegative_float(text: str) -> float:
    x = float(text)
    if not (math.isfinite(x) and x >= 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number >= 0")
    return x


def register(sub: Any) -> None:
    """Add ``design`` to the ``rwsteer`` subcommand parsers."""
    from .cli import add_speed_args, add_vehicle_args

    p = sub.add_parser("design", help="state-feedback gains u = -K x on the steer-by-wire plant")
    p.add_argument("--method", required=True, choices=METHODS, help="design method")
    add_speed_args(p, required=True)
    p.add_argument(
        "--damping",
        type=_nonnegative_float,
        default=None,
        metavar="D",
        help="synthetic damping at the hand wheel [N m s/rad] for emulation and "
        "feel-lqr (default: the motor's back-EMF damping K_M K_B i_H^2 / R)",
    )
    p.add_argument(
        "--region",
        default=None,
        metavar="decay=S,damping=Z,frequency=W",
        help="pole region (default decay=0.2,damping=0.2)",
    )
    p.add_argument(
        "--rho",
        type=_positive_float,
        default=None,
        help="feel-lqr weight on the voltage deviation [1/V^2] (default 1/U_max^2)",
    )
    p.add_argument("--full", action="store_true", help="design on the plant with inductance")
    p.add_argument(
        "--no-back-emf-compensation",
        action="store_true",
        help="emulation law without the K_B phi_dot term",
    )
    p.add_argument(
        "--convention",
        choices=("iso", "paper"),
        default="iso",
        help="rear-steering sign convention (default iso)",
    )
    add_vehicle_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--no-certify",
        action="store_true",
        help="skip the LMI certificate of each closed loop (faster)",
    )
    p.set_defaults(_run=_cmd_design)


def _cmd_certify(args: argparse.Namespace) -> int:
    from .cli import CliError, params_from_args, parse_speeds
    from .design import certify_robust

    params = params_from_args(args)
    grid = parse_speeds(args.speeds)
    if grid.size < 2:
        raise CliError(f"--speeds {args.speeds!r}: the interval needs at least two grid points")
    region = parse_region(args.region) if args.region else DEFAULT_REGION
    if (args.damping is None) == (args.schedule is None):
        raise CliError("give exactly one of --damping D or --schedule REGION")
    schedule = None
    if args.schedule is not None:
        design_region = parse_region(args.schedule)
        sched = damping_schedule(
            params,
            grid,
            design_region,
            back_emf_compensation=not args.no_back_emf_compensation,
            convention=args.convention,
        )
        if not np.all(sched.feasible):
            bad = ", ".join(f"{v:g}" for v in grid[~sched.feasible])
            raise CliError(
                f"--schedule {args.schedule!r}: no damping reaches that region at {bad} m/s"
            )
        schedule = (grid, sched.damping)
    cert = certify_robust(
        params,
        (float(grid[0]), float(grid[-1])),
        region=region,
        damping=args.damping,
        schedule=schedule,
        cf_mismatch=args.cf_mismatch,
        cr_mismatch=args.cr_mismatch,
        min_width=args.min_width,
        back_emf_compensation=not args.no_back_emf_compensation,
        convention=args.convention,
    )
    if args.json:
        doc = {
            "design": "emulation",
            "damping": args.damping,
            "schedule": None
            if schedule is None
            else {
                "region": parse_region(args.schedule).as_dict(),
                "speeds": grid.tolist(),
                "damping": schedule[1].tolist(),
            },
            "region": region.as_dict(),
            "cf_mismatch": args.cf_mismatch,
            "cr_mismatch": args.cr_mismatch,
            "parameters": params.as_dict(),
            "certificate": cert.as_dict(),
        }
        print(json.dumps(doc, allow_nan=False))
    else:
        what = (
            f"damping {args.damping:g} N m s/rad"
            if schedule is None
            else f"damping schedule for {parse_region(args.schedule).describe()}"
        )
        print(
            f"emulation with {what}; region {region.describe()}; "
            f"C_F ±{args.cf_mismatch:.0%}, C_R ±{args.cr_mismatch:.0%}"
        )
        print(f"{'from [m/s]':>10}  {'to [m/s]':>9}  status          message")
        for iv in cert.intervals:
            lo, hi = iv.speed_interval
            print(f"{lo:10.4g}  {hi:9.4g}  {iv.status:<14}  {iv.message}")
    return 0 if all(iv.status == "certified" for iv in cert.intervals) else 1


def register_certify(sub: Any) -> None:
    """Add ``certify`` (robust LMI certificate over a speed interval) to the parsers."""
    from .cli import add_vehicle_args

    p = sub.add_parser(
        "certify",
        help="robust LMI certificate of the emulation design over a speed interval and a "
        "box of cornering stiffnesses",
    )
    p.add_argument(
        "--speeds",
        required=True,
        metavar="START:STOP:STEP",
        help="speed interval [m/s]; the step is the grid of a --schedule",
    )
    p.add_argument(
        "--damping",
        type=_nonnegative_float,
        default=None,
        metavar="D",
        help="fixed synthetic damping at the hand wheel [N m s/rad]",
    )
    p.add_argument(
        "--schedule",
        default=None,
        metavar="decay=S,damping=Z,frequency=W",
        help="certify the optimal damping schedule designed for this region "
        "(design it for a slightly tighter region than --region: a schedule "
        "on the boundary of the certified region cannot be certified)",
    )
    p.add_argument(
        "--region",
        default=None,
        metavar="decay=S,damping=Z,frequency=W",
        help="region to certify (default decay=0.2,damping=0.2)",
    )
    p.add_argument(
        "--cf-mismatch",
        type=_nonnegative_float,
        default=0.1,
        help="relative half-width of the true front cornering stiffness box (default 0.1)",
    )
    p.add_argument(
        "--cr-mismatch",
        type=_nonnegative_float,
        default=0.1,
        help="relative half-width of the true rear cornering stiffness box (default 0.1)",
    )
    p.add_argument(
        "--min-width",
        type=_positive_float,
        default=0.5,
        help="smallest speed sub-interval [m/s] (default 0.5)",
    )
    p.add_argument(
        "--no-back-emf-compensation",
        action="store_true",
        help="emulation law without the K_B phi_dot term",
    )
    p.add_argument("--convention", choices=("iso", "paper"), default="iso")
    add_vehicle_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(_run=_cmd_certify)
