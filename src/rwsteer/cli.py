"""Command-line interface: ``rwsteer <command> ...``.

Every command validates its input and, on bad input, exits with status 2 and a
single line on standard error (no traceback).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

import numpy as np

from rwsteer import __version__
from rwsteer._io import OutputExistsError
from rwsteer.models import (
    DEFAULT_VEHICLE,
    SYSTEMS,
    ParameterError,
    Parameters,
    linearize_sweep,
    load_vehicle,
)

__all__ = [
    "CliError",
    "add_output_args",
    "add_speed_args",
    "add_vehicle_args",
    "main",
    "params_from_args",
    "parse_set",
    "parse_speeds",
    "speeds_from_args",
]

MAX_SPEEDS = 1_000_000


class CliError(Exception):
    """Bad command-line input; reported as one line on stderr, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise CliError(f"{self.prog}: {message}")


def parse_speeds(spec: str) -> np.ndarray:
    """Parse ``START:STOP:STEP`` [m/s] into an inclusive grid.

    ``STOP`` is included when it lies on the grid (within 1e-9 of a step).
    """
    parts = spec.split(":")
    if len(parts) != 3:
        raise CliError(f"--speeds {spec!r}: expected START:STOP:STEP, e.g. 1:40:0.5")
    try:
        start, stop, step = (float(x) for x in parts)
    except ValueError:
        raise CliError(f"--speeds {spec!r}: START, STOP and STEP must be numbers") from None
    if not all(math.isfinite(x) for x in (start, stop, step)):
        raise CliError(f"--speeds {spec!r}: START, STOP and STEP must be finite")
    if start <= 0:
        raise CliError(f"--speeds {spec!r}: START = {start:g} m/s; allowed: > 0")
    if stop < start:
        raise CliError(f"--speeds {spec!r}: STOP = {stop:g} < START = {start:g}")
    if step <= 0:
        raise CliError(f"--speeds {spec!r}: STEP = {step:g}; allowed: > 0")
    n = math.floor((stop - start) / step + 1e-9) + 1
    if n > MAX_SPEEDS:
        raise CliError(f"--speeds {spec!r}: {n} points; allowed: at most {MAX_SPEEDS}")
    return start + step * np.arange(n)


def parse_set(items: Sequence[str]) -> dict[str, float]:
    """Parse ``SYMBOL=VALUE`` overrides; symbols must be parameter names."""
    out: dict[str, float] = {}
    names = Parameters.symbols()
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise CliError(f"--set {item!r}: expected SYMBOL=VALUE, e.g. C_R=2e5")
        if key not in names:
            raise CliError(
                f"--set {item!r}: unknown parameter {key!r}; allowed: {', '.join(names)}"
            )
        try:
            out[key] = float(value)
        except ValueError:
            raise CliError(f"--set {item!r}: value {value!r} is not a number") from None
    return out


def add_vehicle_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--vehicle",
        default=DEFAULT_VEHICLE,
        metavar="FILE|NAME",
        help=f"vehicle TOML file or built-in name (default: {DEFAULT_VEHICLE})",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SYMBOL=VALUE",
        help="override one parameter in SI units (repeatable), e.g. --set C_R=2e5",
    )


def add_speed_args(p: argparse.ArgumentParser, *, required: bool) -> None:
    p.add_argument(
        "--speed",
        action="append",
        type=float,
        default=[],
        metavar="V",
        help="speed [m/s] (repeatable)",
    )
    p.add_argument("--speeds", metavar="START:STOP:STEP", help="inclusive speed grid [m/s]")
    p.set_defaults(_speeds_required=required)


def add_output_args(p: argparse.ArgumentParser, *, default: str) -> None:
    """``--out DIR`` (default ``default``) and ``--force`` (overwrite a non-empty folder)."""
    p.add_argument(
        "--out", default=default, metavar="DIR", help=f"output folder (default: {default})"
    )
    p.add_argument(
        "--force", action="store_true", help="write into an existing non-empty output folder"
    )


def params_from_args(args: argparse.Namespace) -> Parameters:
    """Vehicle from ``--vehicle`` with ``--set`` overrides applied (validated)."""
    params = load_vehicle(args.vehicle)
    overrides = parse_set(args.set)
    return params.replace(**overrides) if overrides else params


def speeds_from_args(args: argparse.Namespace, default: np.ndarray | None = None) -> np.ndarray:
    """Speeds from ``--speed`` (repeatable) and/or ``--speeds`` START:STOP:STEP."""
    speeds: list[float] = list(args.speed)
    if args.speeds:
        speeds.extend(parse_speeds(args.speeds).tolist())
    if not speeds:
        if default is not None:
            return default
        raise CliError("give at least one --speed V or --speeds START:STOP:STEP")
    return np.asarray(speeds, dtype=float)


def _poles_json(poles: np.ndarray) -> list[list[float]]:
    return [[float(z.real), float(z.imag)] for z in poles]


def _cmd_linearize(args: argparse.Namespace) -> int:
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
                    "poles": _poles_json(poles[k]),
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


def _fmt_pole(z: complex) -> str:
    if abs(z.imag) < 1e-12 * max(1.0, abs(z.real)):
        return f"{z.real:.5g}"
    return f"{z.real:.5g}{z.imag:+.5g}j"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``rwsteer`` command (all subcommands)."""
    parser = _Parser(
        prog="rwsteer",
        description="Haptic steer-by-wire design toolkit for rear-wheel-steered machines.",
    )
    parser.add_argument("--version", action="version", version=f"rwsteer {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("linearize", help="linear models (A, B, poles) of a system at given speeds")
    p.add_argument("--system", required=True, choices=SYSTEMS, help="system to linearise")
    add_speed_args(p, required=True)
    add_vehicle_args(p)
    p.add_argument(
        "--convention",
        choices=("iso", "paper"),
        default="iso",
        help="rear-steering sign: iso (delta_R = -theta/i_S, default) or paper (+theta/i_S)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.set_defaults(_run=_cmd_linearize)

    for register in _REGISTRY:
        register(sub)
    return parser


_REGISTRY: list[Callable[[Any], None]] = []


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``rwsteer`` console script; returns the exit status."""
    _load_subcommands()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        run: Callable[[argparse.Namespace], int] = args._run
        return run(args)
    except (CliError, ParameterError, OutputExistsError, NotADirectoryError) as exc:
        print(f"rwsteer: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"rwsteer: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rwsteer: interrupted; no partial output files were left", file=sys.stderr)
        return 130


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def _load_subcommands() -> None:
    """Import the study/design modules that register extra subcommands."""
    if _REGISTRY:
        return
    from rwsteer import cli_design, cli_export
    from rwsteer.studies import cli_commands

    _REGISTRY.append(cli_design.register)
    _REGISTRY.append(cli_design.register_certify)
    _REGISTRY.append(cli_export.register)
    _REGISTRY.extend(cli_commands())


if __name__ == "__main__":  # pragma: no cover
    # Run through the imported module, not this __main__ copy, so that the exception
    # classes raised by the subcommands are the ones main() catches.
    from rwsteer.cli import main as _main  # noqa: PLW0406 - deliberate, see above

    sys.exit(_main())
