"""``rwsteer design``: state-feedback gains u = −K x of one method on a speed grid."""

from __future__ import annotations

import argparse
import json
from typing import Final

from ._args import (
    add_convention_arg,
    add_region_arg,
    add_speed_args,
    add_vehicle_args,
    method_users,
    params_from_args,
    ranged,
    region_from_args,
    speeds_from_args,
)

NAME: Final = "design"
HELP: Final = "state-feedback gains u = -K x on the steer-by-wire plant"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``rwsteer design``."""
    from rwsteer.design import METHODS

    p.add_argument("--method", required=True, choices=METHODS, help="design method")
    add_speed_args(p)
    p.add_argument(
        "--damping",
        type=ranged("damping"),
        default=None,
        metavar="D",
        help=f"synthetic damping at the hand wheel [N m s/rad] for {method_users('damping')} "
        "(default: the motor's back-EMF damping K_M K_B i_H^2 / R)",
    )
    add_region_arg(
        p,
        help=f"pole region checked (and designed for by {method_users('region')}); "
        "default decay=0.2,damping_ratio=0.2",
    )
    p.add_argument(
        "--rho",
        type=ranged("rho"),
        default=None,
        help="feel-lqr weight on the voltage deviation [1/V^2] (default 1/U_max^2)",
    )
    p.add_argument("--full", action="store_true", help="design on the plant with inductance")
    p.add_argument(
        "--no-back-emf-compensation",
        action="store_true",
        help="emulation law without the K_B phi_dot term "
        f"({method_users('back_emf_compensation')})",
    )
    add_convention_arg(p)
    add_vehicle_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--no-certify",
        action="store_true",
        help="skip the pole-region certificate of each closed loop",
    )


def run(args: argparse.Namespace) -> int:
    """Print the design as a table or one JSON object; returns 0."""
    from rwsteer.design import clean_gains, design

    params = params_from_args(args)
    speeds = speeds_from_args(args)
    result = design(
        args.method,
        params,
        speeds,
        region=region_from_args(args.region),
        damping=args.damping,
        rho=args.rho,
        back_emf_compensation=False if args.no_back_emf_compensation else None,
        full=args.full,
        convention=args.convention,
    )
    if args.json:
        print(json.dumps(result.to_json(certify=not args.no_certify), allow_nan=False))
        return 0
    certs = None if args.no_certify else result.certificates()
    print(
        f"method {result.method}; region {result.region.describe()}; u = -K x [V], "
        f"states [{', '.join(result.states)}]"
    )
    gain_names = [f"K_{s}" for s in result.states]
    gain_units = [f"[V/({u})]" if "/" in u else f"[V/{u}]" for u in _units(result.states)]
    width = [max(12, len(n) + 1, len(u) + 1) for n, u in zip(gain_names, gain_units, strict=True)]
    fixed = ("speed", "damping", "in_region", "abscissa", "certificate")
    units = ("[m/s]", "[N m s/rad]", "", "[1/s]", "")
    fw = (7, 12, 10, 10, 14)
    print(
        "".join(f"{h:>{w}}" for h, w in zip(fixed, fw, strict=True))
        + "".join(f"{h:>{w}}" for h, w in zip(gain_names, width, strict=True))
    )
    print(
        "".join(f"{h:>{w}}" for h, w in zip(units, fw, strict=True))
        + "".join(f"{h:>{w}}" for h, w in zip(gain_units, width, strict=True))
    )
    rows = result.summary()
    gains = clean_gains(result.K)
    for k, row in enumerate(rows):
        d = "-" if row["damping"] is None else f"{row['damping']:.4g}"
        status = "skipped" if certs is None else certs[k].status
        cells = (
            f"{row['speed']:.3f}",
            d,
            "yes" if row["in_region"] else "NO",
            f"{row['spectral_abscissa']:.4g}",
            status,
        )
        print(
            "".join(f"{c:>{w}}" for c, w in zip(cells, fw, strict=True))
            + "".join(f"{x:>+{w}.5g}" for x, w in zip(gains[k], width, strict=True))
        )
    if certs is not None:
        for row, cert in zip(rows, certs, strict=True):
            if cert.status != "certified":
                print(f"note: {row['speed']:g} m/s: {cert.status}: {cert.message}")
    return 0


def _units(states: tuple[str, ...]) -> list[str]:
    from rwsteer.models.symbolic import STATE_UNITS

    return [STATE_UNITS.get(s, "?") for s in states]
