"""Assertion helpers for guarding designs in a user's pytest suite.

Each helper raises :class:`AssertionError` with a message that names the offending
pole, the speed and the distance to the region, so a failing CI run says what moved.

Examples
--------
>>> import numpy as np
>>> from rwsteer.design import PoleRegion, damping_schedule
>>> from rwsteer.models import Parameters
>>> from rwsteer.testing import assert_schedule_in_region
>>> region = PoleRegion(decay=0.2, damping_ratio=0.2)
>>> schedule = damping_schedule(Parameters.reference(), np.arange(2.0, 31.0), region)
>>> assert_schedule_in_region(schedule)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .design.methods import DesignResult
from .design.regions import PoleRegion

__all__ = [
    "assert_certified",
    "assert_closed_loops_in_region",
    "assert_design_in_region",
    "assert_poles_in_region",
    "assert_schedule_in_region",
]


def _fmt(z: complex) -> str:
    return f"{z.real + 0.0:.6g}{z.imag + 0.0:+.6g}j"  # + 0.0 turns -0 into 0


def assert_poles_in_region(
    poles: ArrayLike,
    region: PoleRegion,
    *,
    speed: float | None = None,
    tol: float = 0.0,
    label: str = "",
) -> None:
    """Assert that every pole lies in ``region`` (within ``tol`` [1/s]).

    Parameters
    ----------
    poles
        Complex poles [1/s], any shape.
    region
        Required region.
    speed
        Speed [m/s] quoted in the failure message.
    tol
        Allowed violation [1/s] (see :meth:`PoleRegion.contains`).
    label
        Name of the design, quoted in the failure message.

    Raises
    ------
    AssertionError
        Names every pole outside the region with its signed distance.
    """
    p = np.asarray(poles, dtype=complex).ravel()
    if region.contains(p, tol=tol):
        return
    dist = region.distances(p)
    bad = [
        (z, d)
        for z, d in zip(p, dist, strict=True)
        if d < -tol or (region.decay == 0.0 and z.real >= 0.0)
    ]
    where = f" at speed {speed:g} m/s" if speed is not None else ""
    who = f"{label}: " if label else ""
    lines = [f"pole {_fmt(z)} is outside the region by {-d:.3g} 1/s" for z, d in bad]
    raise AssertionError(
        f"{who}{len(bad)} pole(s){where} outside {region.describe()}: " + "; ".join(lines)
    )


def assert_closed_loops_in_region(
    speeds: ArrayLike,
    A_cl: ArrayLike,
    region: PoleRegion,
    *,
    tol: float = 0.0,
    label: str = "",
) -> None:
    """Assert that closed loops ``A_cl (N, n, n)`` at ``speeds (N,)`` have poles in ``region``.

    All failing speeds are reported, not only the first.
    """
    v = np.asarray(speeds, dtype=float).ravel()
    A = np.asarray(A_cl, dtype=float)
    if A.ndim != 3 or A.shape[0] != v.size:
        raise ValueError(f"A_cl has shape {A.shape}; expected ({v.size}, n, n)")
    failures = []
    for vk, pk in zip(v, np.linalg.eigvals(A), strict=True):
        try:
            assert_poles_in_region(pk, region, speed=float(vk), tol=tol)
        except AssertionError as exc:
            failures.append(str(exc))
    if failures:
        who = f"{label}: " if label else ""
        raise AssertionError(
            f"{who}{len(failures)} of {v.size} speeds fail:\n" + "\n".join(failures)
        )


def assert_design_in_region(
    result: DesignResult, region: PoleRegion | None = None, *, tol: float = 0.0
) -> None:
    """Assert that every closed loop of a :func:`rwsteer.design.design` result has its
    poles in ``region`` (the design's own region when omitted).

    All failing speeds are reported, each with its poles and distances; for
    ``optimal-damping`` the speeds where no damping reaches the region are named first.

    Examples
    --------
    >>> from rwsteer.design import design
    >>> from rwsteer.models import Parameters
    >>> from rwsteer.testing import assert_design_in_region
    >>> assert_design_in_region(design("lqr", Parameters.reference(), [5.0, 20.0, 40.0]))
    """
    if not isinstance(result, DesignResult):
        raise TypeError(f"result must be a DesignResult, got {type(result).__name__}")
    reg = result.region if region is None else region
    if result.region_feasible is not None and not result.region_feasible.all():
        bad = ", ".join(f"{v:g}" for v in result.speeds[~result.region_feasible])
        raise AssertionError(f"{result.method}: no damping reaches the region at {bad} m/s")
    assert_closed_loops_in_region(result.speeds, result.A_cl, reg, tol=tol, label=result.method)


def assert_schedule_in_region(schedule: Any, *, tol: float = 0.0) -> None:
    """Assert that a :class:`~rwsteer.design.DampingSchedule` is feasible and in its region.

    Fails on speeds where no damping reaches the region, naming the best margin found.
    """
    infeasible = [
        f"no damping in {schedule.d_range} N m s/rad reaches the region at speed {v:g} m/s "
        f"(best margin {m:.3g} 1/s at d = {d:.4g})"
        for v, f, m, d in zip(
            schedule.speeds, schedule.feasible, schedule.margin, schedule.damping, strict=True
        )
        if not f
    ]
    if infeasible:
        raise AssertionError("; ".join(infeasible))
    bad = []
    for v, p in zip(schedule.speeds, schedule.poles, strict=True):
        try:
            assert_poles_in_region(p, schedule.region, speed=float(v), tol=tol)
        except AssertionError as exc:
            bad.append(str(exc))
    if bad:
        raise AssertionError("\n".join(bad))


def assert_certified(certificate: Any, *, what: str = "design") -> None:
    """Assert that an LMI certificate (single or robust) has status ``"certified"``.

    For a robust certificate every sub-interval must be certified; the message lists
    the speed sub-intervals that are not, with their status and reason.
    """
    pieces: Sequence[Any] = getattr(certificate, "intervals", None) or []
    if pieces:
        bad = [
            f"[{iv.speed_interval[0]:g}, {iv.speed_interval[1]:g}] m/s: {iv.status}"
            + (f" ({iv.message})" if getattr(iv, "message", "") else "")
            for iv in pieces
            if iv.status != "certified"
        ]
        if bad:
            raise AssertionError(f"{what} is not certified on " + "; ".join(bad))
        return
    status = getattr(certificate, "status", None)
    if status != "certified":
        msg = getattr(certificate, "message", "")
        raise AssertionError(
            f"{what} is not certified: status {status!r}" + (f" ({msg})" if msg else "")
        )
