"""``rwsteer linearize``: linear models (A, B, poles) of a system at given speeds."""

from __future__ import annotations

import argparse
import json
from typing import Any, Final

from ._args import (
    add_convention_arg,
    add_speed_args,
    add_vehicle_args,
    params_from_args,
    speeds_from_args,
)

NAME: Final = "linearize"
HELP: Final = "linear models (A, B, poles) of a system at given speeds"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``rwsteer linearize``."""
    from rwsteer.models import SYSTEMS

    p.add_argument("--system", required=True, choices=SYSTEMS, help="system to linearise")
    add_speed_args(p)
    add_vehicle_args(p)
    add_convention_arg(p)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")


def _fmt_pole(z: complex) -> str:
    if abs(z.imag) < 1e-12 * max(1.0, abs(z.real)):
        return f"{z.real:.5g}"
    return f"{z.real:.5g}{z.imag:+.5g}j"


def run(args: argparse.Namespace) -> int:
    """Print the models as a table or one JSON object; returns 0."""
    from rwsteer.models import linearize_sweep

    params = params_from_args(args)
    speeds = speeds_from_args(args)
    sweep = linearize_sweep(args.system, speeds, params, convention=args.convention)
    poles = sweep.poles()
    if args.json:
        doc: dict[str, Any] = {
            "system": args.system,
            "convention": args.convention,
            "states": list(sweep.states),
            "inputs": list(sweep.inputs),
            "parameters": params.as_dict(),
            "results": [
                {
                    "speed": float(sweep.speeds[k]),
                    "A": sweep.A[k].tolist(),
                    "B": sweep.B[k].tolist(),
                    "poles": [[float(z.real), float(z.imag)] for z in poles[k]],
                }
                for k in range(len(sweep))
            ],
        }
        print(json.dumps(doc, allow_nan=False))
        return 0
    print(
        f"system {args.system} (convention {args.convention}); states: {', '.join(sweep.states)}; "
        f"inputs: {', '.join(sweep.inputs)}"
    )
    print(f"{'speed [m/s]':>12}  {'abscissa [1/s]':>14}  poles [1/s]")
    for k in range(len(sweep)):
        pole_txt = "  ".join(_fmt_pole(z) for z in poles[k])
        print(f"{sweep.speeds[k]:12.3f}  {poles[k][0].real:14.5g}  {pole_txt}")
    return 0
