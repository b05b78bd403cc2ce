"""Argument helpers shared by every ``rwsteer`` subcommand (one convention for all).

Each subcommand module of :mod:`rwsteer.cli` defines ``NAME``, ``HELP``,
``add_arguments(parser)`` and ``run(args) -> int``; the options common to several
commands are added here, so they are spelt, parsed and validated the same way
everywhere.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, NoReturn

if TYPE_CHECKING:
    import numpy as np

    from rwsteer._validate import GridLimit
    from rwsteer.design import PoleRegion
    from rwsteer.models import Parameters, Sensors

__all__ = [
    "CliError",
    "Parser",
    "add_convention_arg",
    "add_output_args",
    "add_region_arg",
    "add_speed_args",
    "add_vehicle_args",
    "nonnegative_float",
    "params_from_args",
    "parse_set",
    "parse_speeds",
    "positive_float",
    "ranged",
    "region_from_args",
    "sensor_overrides_given",
    "sensors_from_args",
    "speeds_from_args",
]

REGION_METAVAR = "decay=S,damping_ratio=Z,frequency=W"


class CliError(Exception):
    """Bad command-line input; reported as one line on stderr, exit status 2."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are :class:`CliError` (one line, status 2).

    Options are never abbreviated (``--speed`` is not read as ``--speeds``), and any
    word that starts like a negative number (``-5:5:1``, ``-1e-3``, ``-inf``) is a value,
    so that the command can say what is wrong with it instead of argparse's "expected
    one argument".
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)
        # argparse's own pattern only knows -5 and -.5; no option of ours looks like a number
        self._negative_number_matcher = re.compile(r"^-(\.?\d|inf|nan)", re.IGNORECASE)

    def error(self, message: str) -> NoReturn:
        raise CliError(f"{self.prog}: {message}")


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    x = _number(text)
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return x


def nonnegative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    x = _number(text)
    if not (math.isfinite(x) and x >= 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number >= 0")
    return x


def ranged(key: str) -> Callable[[str], float]:
    """argparse type: a number in the documented range :data:`rwsteer.models.INPUT_RANGES`
    ``[key]``; the message names the quantity, the value and the range."""
    from rwsteer.errors import ParameterError
    from rwsteer.models import INPUT_RANGES

    def convert(text: str) -> float:
        try:
            return INPUT_RANGES[key].check(key, _number(text))
        except ParameterError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    convert.__name__ = key  # argparse names the type in some messages
    return convert


def _grid_spec(spec: str) -> tuple[float, float, float, float]:
    """``START, STOP, STEP`` of ``--speeds START:STOP:STEP`` and the number of points
    (a float: infinite when the step vanishes next to the span), without building it."""
    parts = spec.split(":")
    if len(parts) != 3:
        raise CliError(f"--speeds {spec!r}: expected START:STOP:STEP, e.g. 1:40:0.5")
    try:
        start, stop, step = (float(x) for x in parts)
    except ValueError:
        raise CliError(f"--speeds {spec!r}: START, STOP and STEP must be numbers") from None
    if not all(math.isfinite(x) for x in (start, stop, step)):
        raise CliError(f"--speeds {spec!r}: START, STOP and STEP must be finite")
    from rwsteer.models import INPUT_RANGES

    span = INPUT_RANGES["speed"]
    for label, x in (("START", start), ("STOP", stop)):
        if not span.contains(x):
            raise CliError(
                f"--speeds {spec!r}: {label} = {x:g} m/s; allowed: {span.allowed()} m/s "
                f"({span.meaning})"
            )
    if stop < start:
        raise CliError(f"--speeds {spec!r}: STOP = {stop:g} < START = {start:g}")
    if step <= 0:
        raise CliError(f"--speeds {spec!r}: STEP = {step:g}; allowed: > 0")
    ratio = (stop - start) / step  # inf when a subnormal step overflows the division
    n = math.floor(ratio + 1e-9) + 1.0 if math.isfinite(ratio) else math.inf
    return start, stop, step, n


def parse_speeds(
    spec: str, *, limit: GridLimit | None = None, table_file: str | None = None
) -> np.ndarray:
    """Parse ``START:STOP:STEP`` [m/s] into an inclusive grid.

    ``STOP`` is included when it lies on the grid (within 1e-9 of a step). The number of
    points is checked against ``limit`` (:data:`rwsteer._validate.SPEED_GRID` unless the
    command has its own) before the grid is built.

    Parameters
    ----------
    spec
        ``START:STOP:STEP`` in m/s.
    limit
        Largest grid of the command and its memory model;
        :data:`rwsteer._validate.SPEED_GRID` when omitted.
    table_file
        For ``export-c``: the ``.c`` file that would hold the gain table (its size is
        part of the refusal).

    Raises
    ------
    CliError
        Not three finite numbers, ``START <= 0``, ``STOP < START`` or ``STEP <= 0``.
    ParameterError
        More points than ``limit`` allows (naming the count, the limit and the
        estimated memory).
    """
    import numpy as np

    from rwsteer._validate import SPEED_GRID, grid_points

    start, stop, step, n = _grid_spec(spec)
    grid_points(
        f"--speeds {spec!r}",
        n,
        SPEED_GRID if limit is None else limit,
        span=(start, stop),
        table_file=table_file,
    )
    return start + step * np.arange(int(n))


def parse_set(items: Sequence[str], *, sensors: bool = False) -> dict[str, float]:
    """Parse ``SYMBOL=VALUE`` overrides; symbols must be parameter names (or, with
    ``sensors``, :class:`~rwsteer.models.Sensors` field names)."""
    from rwsteer.models import Parameters, Sensors

    out: dict[str, float] = {}
    names = Parameters.symbols() + (Sensors.symbols() if sensors else ())
    seen: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise CliError(f"--set {item!r}: expected SYMBOL=VALUE, e.g. C_R=2e5")
        if key not in names:
            raise CliError(
                f"--set {item!r}: unknown parameter {key!r}; allowed: {', '.join(names)}"
            )
        if key in seen:
            raise CliError(f"--set {item!r}: {key} is already set by --set {seen[key]!r}")
        seen[key] = item
        try:
            out[key] = float(value)
        except ValueError:
            raise CliError(f"--set {item!r}: value {value!r} is not a number") from None
    return out


def add_vehicle_args(p: argparse.ArgumentParser, *, sensors: bool = False) -> None:
    """``--vehicle FILE|NAME`` and repeatable ``--set SYMBOL=VALUE`` (with ``sensors``,
    ``--set`` also takes the sensor fields of the vehicle's ``[sensors]`` table)."""
    from rwsteer.models.parameters import DEFAULT_VEHICLE

    p.set_defaults(_sensor_overrides=sensors)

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
        help="override one parameter in SI units (repeatable), e.g. --set C_R=2e5"
        + (" or a sensor field, e.g. --set encoder_counts=16384" if sensors else ""),
    )


def add_speed_args(p: argparse.ArgumentParser, *, default: str | None = None) -> None:
    """``--speed V`` (repeatable) and ``--speeds START:STOP:STEP``."""
    p.add_argument(
        "--speed",
        action="append",
        type=float,
        default=[],
        metavar="V",
        help="speed [m/s] (repeatable)",
    )
    extra = f" (default {default})" if default else ""
    p.add_argument("--speeds", metavar="START:STOP:STEP", help=f"inclusive speed grid [m/s]{extra}")
    p.set_defaults(_speeds_default=default)


def add_region_arg(p: argparse._ActionsContainer, *, help: str) -> None:
    """``--region decay=S,damping_ratio=Z,frequency=W``."""
    p.add_argument("--region", default=None, metavar=REGION_METAVAR, help=help)


def add_convention_arg(p: argparse.ArgumentParser) -> None:
    """``--convention iso|paper`` (choices from :data:`rwsteer.models.CONVENTIONS`)."""
    from rwsteer.models.symbolic import CONVENTIONS

    p.add_argument(
        "--convention",
        choices=CONVENTIONS,
        default="iso",
        help="rear-steering sign: iso (delta_R = -theta/i_S, default) or paper (+theta/i_S)",
    )


def add_output_args(
    p: argparse.ArgumentParser, *, default: str | None, required: bool = False
) -> None:
    """``--out DIR`` and ``--force`` (write into an existing non-empty folder)."""
    if required:
        p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    else:
        p.add_argument(
            "--out", default=default, metavar="DIR", help=f"output folder (default: {default})"
        )
    p.add_argument(
        "--force", action="store_true", help="write into an existing non-empty output folder"
    )


def params_from_args(args: argparse.Namespace) -> Parameters:
    """Vehicle from ``--vehicle`` with ``--set`` overrides applied (validated)."""
    from rwsteer.models import Parameters, load_vehicle

    params = load_vehicle(args.vehicle)
    sets = parse_set(args.set, sensors=getattr(args, "_sensor_overrides", False))
    overrides = {k: v for k, v in sets.items() if k in Parameters.symbols()}
    return params.replace(**overrides) if overrides else params


def sensors_from_args(args: argparse.Namespace) -> Sensors:
    """Sensors of ``--vehicle`` (its ``[sensors]`` table) with the ``--set`` overrides of
    sensor fields applied (validated)."""
    from rwsteer.models import Sensors, load_sensors

    sensors = load_sensors(args.vehicle)
    sets = parse_set(args.set, sensors=getattr(args, "_sensor_overrides", False))
    overrides = {k: v for k, v in sets.items() if k in Sensors.symbols()}
    return sensors.replace(**overrides) if overrides else sensors


def sensor_overrides_given(args: argparse.Namespace) -> list[str]:
    """The sensor fields ``--set`` names (empty when it sets parameters only)."""
    from rwsteer.models import Sensors

    sets = parse_set(args.set, sensors=getattr(args, "_sensor_overrides", False))
    return [k for k in sets if k in Sensors.symbols()]


def speeds_from_args(args: argparse.Namespace, *, limit: GridLimit | None = None) -> np.ndarray:
    """Speeds from ``--speed`` (repeatable) and/or ``--speeds``, else the command's default.

    The total number of speeds is checked against ``limit``
    (:data:`rwsteer._validate.SPEED_GRID` when omitted) before any grid is built.
    """
    import numpy as np

    from rwsteer._validate import SPEED_GRID, grid_points

    limit = SPEED_GRID if limit is None else limit
    speeds: list[float] = list(args.speed)
    if args.speeds:
        start, stop, _, n = _grid_spec(args.speeds)
        grid_points(
            f"--speeds {args.speeds!r}" + (" with --speed" if speeds else ""),
            n + len(speeds),
            limit,
            span=(start, stop),
        )
        speeds.extend(parse_speeds(args.speeds, limit=limit).tolist())
    if not speeds:
        default = getattr(args, "_speeds_default", None)
        if default:
            return parse_speeds(default, limit=limit)
        raise CliError("give at least one --speed V or --speeds START:STOP:STEP")
    grid_points("--speed", len(speeds), limit)
    return np.asarray(speeds, dtype=float)


def region_from_args(text: str | None, *, option: str = "--region") -> PoleRegion:
    """The region of ``--region``: the keys given override :data:`DEFAULT_REGION`, the
    others keep its values; the default region when the option is not given."""
    from rwsteer.design import DEFAULT_REGION, parse_region

    if text is None:
        return DEFAULT_REGION
    if not text.strip(" ,"):
        raise CliError(
            f"{option} {text!r} is empty; give KEY=VALUE items (decay, damping, frequency) "
            "or leave the option out for the default region"
        )
    try:
        return parse_region(text, base=DEFAULT_REGION)
    except ValueError as exc:
        raise CliError(f"{option} {text!r}: {exc}") from None


def method_users(option: str) -> str:
    """Comma-separated methods that take a method-specific option, or that design for
    the pole region (``option="region"``), for help texts that follow the registry."""
    from rwsteer.design.methods import METHODS, REGISTRY, users_of

    if option == "region":
        return ", ".join(m for m in METHODS if REGISTRY[m].designs_for_region)
    return ", ".join(users_of(option))  # type: ignore[arg-type]
