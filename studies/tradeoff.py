"""What each design gives up: feel against robustness, with a sweep of ``feel-optimal``.

Every steer-by-wire design of a study is one point: its **feel errors** against the
front-steered column — the steady-state torque gradient (the study's ``feel_error``) and
the 0.2 Hz weave gradient (``weave_torque_gradient``) — against its **robustness** (the
study's ``robustness``: the largest ± cornering-stiffness mismatch keeping the poles in
the region). ``feel-optimal`` is then designed again for a series of robustness demands,
the half-width δ of the stiffness box over which its loops must keep the robust half
region (:attr:`~rwsteer.design.FeelOptimalOptions.stiffness_box`, the design's weight on
robustness), and each schedule is evaluated with the same metric functions as the study:
the curve shows what a robustness margin costs in feel.

Summaries over the study's speeds: the largest steady error, the median weave error,
the smallest robustness (NaN speeds — nominal loop outside the region — count as 0).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from ..design.feel_optimal import FeelOptimalOptions, feel_optimal_design
from ..models.linear import linearize_sweep, sorted_poles
from ..models.parameters import ParameterError
from ._html import fmt_cell, html_table
from .catalog import DESIGN_LABELS, STEER_BY_WIRE
from .response import closed_loop, signal_rows
from .sweep import (
    SweepResult,
    _feel_error,
    _loop_metrics,
    _robustness,
    _stiffness_directions,
)

__all__ = ["TRADEOFF_BOXES", "Tradeoff", "TradeoffPoint", "tradeoff_study"]

TRADEOFF_BOXES: Final = (0.0, 0.1, 0.2, 0.3)
"""Half-widths δ of the stiffness box of the ``feel-optimal`` sweep (0.2 is the design's
default)."""


@dataclass(frozen=True)
class TradeoffPoint:
    """One design's summary over the study's speeds.

    Attributes
    ----------
    label : str
        ``design`` name, or ``feel-optimal δ=…`` for a point of the sweep.
    design : str
        The design method.
    stiffness_box : float or None
        δ of a sweep point (None for the study's designs).
    feel_error : float
        Largest ``|feel_error|`` over the speeds [%].
    weave_error : float
        Median over the speeds of ``|weave_torque_gradient / column's − 1|`` [%].
    robustness : float
        Smallest ``robustness`` over the speeds [%] (0 where the loop is outside the
        region).
    feasible : bool
        A sweep point's design met every constraint at every speed (True for the study's
        designs, whose constraints are their own).
    """

    label: str
    design: str
    stiffness_box: float | None
    feel_error: float
    weave_error: float
    robustness: float
    feasible: bool

    def as_dict(self) -> dict[str, Any]:
        """The point as a JSON/CSV row (NaN as None)."""
        out: dict[str, Any] = {}
        for k, v in self.__dict__.items():
            out[k] = None if isinstance(v, float) and not math.isfinite(v) else v
        return out


def _summary(
    label: str,
    name: str,
    box: float | None,
    metrics: dict[str, Any],
    ref_weave: np.ndarray,
    feasible: bool,
) -> TradeoffPoint:
    feel = np.abs(np.asarray(metrics["feel_error"], dtype=float))
    with np.errstate(divide="ignore", invalid="ignore"):
        weave = np.abs(np.asarray(metrics["weave_torque_gradient"]) / ref_weave - 1.0) * 100.0
    rob = np.nan_to_num(np.asarray(metrics["robustness"], dtype=float), nan=0.0)
    return TradeoffPoint(
        label=label,
        design=name,
        stiffness_box=box,
        feel_error=float(np.nanmax(feel)) if np.isfinite(feel).any() else math.nan,
        weave_error=float(np.nanmedian(weave)) if np.isfinite(weave).any() else math.nan,
        robustness=float(rob.min()),
        feasible=feasible,
    )


@dataclass(frozen=True)
class Tradeoff:
    """The trade-off section: the study's designs and the ``feel-optimal`` sweep.

    Attributes
    ----------
    designs : tuple of TradeoffPoint
        One per steer-by-wire design of the study, in its order.
    sweep : tuple of TradeoffPoint
        One per δ of :data:`TRADEOFF_BOXES` (or the boxes asked for), increasing.
    speeds : numpy.ndarray
        The speeds the summaries run over [m/s].
    """

    designs: tuple[TradeoffPoint, ...]
    sweep: tuple[TradeoffPoint, ...]
    speeds: np.ndarray

    def rows(self) -> list[dict[str, Any]]:
        """Every point as a dict (the study's designs, then the sweep)."""
        return [p.as_dict() for p in (*self.designs, *self.sweep)]

    def plot(self) -> Any:
        """Feel errors against robustness: the study's designs as labelled points, the
        sweep as a line (δ at each point); steady error on a log scale."""
        from .plotting import Margins, figure

        fig, axes = figure(1, 2, size=(12.0, 4.6), margins=Margins(0.8, 0.2, 0.6, 0.45, wgap=0.9))
        panels = (
            (axes[0, 0], "feel_error", "largest steady torque-gradient error [%]"),
            (axes[0, 1], "weave_error", "median 0.2 Hz weave-gradient error [%]"),
        )
        for ax, key, ylabel in panels:
            xs = [p.robustness for p in self.sweep]
            ys = [getattr(p, key) for p in self.sweep]
            ax.plot(xs, ys, "-o", color="tab:red", label="feel-optimal, δ swept", zorder=3)
            for k, p in enumerate(self.sweep):
                ax.annotate(
                    f"δ={p.stiffness_box:g}" + ("" if p.feasible else " (not met)"),
                    (p.robustness, getattr(p, key)),
                    textcoords="offset points",
                    xytext=(4, 6 if k % 2 == 0 else -12),  # alternate: neighbours are close
                    fontsize="small",
                    color="tab:red",
                )
            # designs that would overlap (same robustness to 0.1 %, feel errors within
            # 15 % or both below 1 %) share one marker and one label
            groups: dict[tuple[float, float], list[str]] = {}
            for p in sorted(self.designs, key=lambda p: (p.robustness, getattr(p, key))):
                y = getattr(p, key)
                if not math.isfinite(y):
                    continue
                x = round(p.robustness, 1)
                for (gx, gy), labels in groups.items():
                    near = (abs(y) < 1.0 and abs(gy) < 1.0) or (
                        y > 0 and gy > 0 and abs(math.log10(y / gy)) < 0.06
                    )
                    if gx == x and near:
                        labels.append(p.label)
                        break
                else:
                    groups[x, y] = [p.label]
            for (x, y), names in groups.items():
                ax.plot([x], [y], "s", color="tab:blue", zorder=2)
                ax.annotate(
                    ", ".join(names),
                    (x, y),
                    textcoords="offset points",
                    xytext=(6, -3),
                    fontsize="small",
                )
            ax.set_xlabel("smallest robustness over the speeds [%]")
            ax.set_ylabel(ylabel)
            ax.set_yscale("symlog", linthresh=1.0)
            ax.grid(True, linewidth=0.3)
        axes[0, 0].legend(fontsize="small", loc="center right")
        fig.suptitle(f"feel against robustness, {self.speeds.min():g}–{self.speeds.max():g} m/s")
        return fig

    def html_section(self, png: bytes | None) -> str:
        """The report's section: the table and the embedded figure."""
        import base64

        head = ["design", "δ", "steady feel error [%]", "weave error [%]", "robustness [%]"]
        head.append("constraints met")
        rows = [
            [p.label]
            + [
                fmt_cell(v)
                for v in (p.stiffness_box, p.feel_error, p.weave_error, p.robustness, p.feasible)
            ]
            for p in (*self.designs, *self.sweep)
        ]
        parts = [
            "<h2>Trade-off: feel against robustness</h2>",
            "<p>Each steer-by-wire design over the study's speeds: the largest steady "
            "torque-gradient error and the median error of the 0.2 Hz weave gradient "
            "against the front-steered column, against the smallest robustness (the "
            "largest ± cornering-stiffness mismatch keeping the poles in the region; 0 "
            "where the loop is outside it). feel-optimal is designed again for stiffness "
            "boxes of half-width δ (its robust half region must hold over the box) and "
            "evaluated the same way.</p>",
            html_table(head, rows),
        ]
        if png is not None:
            data = base64.b64encode(png).decode("ascii")
            parts.append(f'<img alt="trade-off" src="data:image/png;base64,{data}">')
        return "\n".join(parts)


def tradeoff_study(result: SweepResult, *, boxes: Sequence[float] = TRADEOFF_BOXES) -> Tradeoff:
    """The trade-off of a study's designs and the ``feel-optimal`` sweep over ``boxes``.

    Parameters
    ----------
    result
        A study that includes ``fws-column`` (the feel reference, always part of it).
    boxes
        Half-widths δ of the stiffness box, each in ``[0, 1)``, at least two.

    Returns
    -------
    Tradeoff
    """
    deltas = sorted({float(b) for b in boxes})
    if len(deltas) < 2 or any(not (0.0 <= b < 1.0) for b in deltas):
        raise ParameterError(
            f"boxes = {list(boxes)!r} is not allowed; allowed: at least two distinct "
            "half-widths in [0, 1)"
        )
    if "fws-column" not in result.designs:
        raise ParameterError(
            "the trade-off needs fws-column (the feel reference) among the study's designs; "
            f"it has {', '.join(result.designs)}"
        )
    ref = result.designs["fws-column"].metrics
    ref_weave = np.asarray(ref["weave_torque_gradient"], dtype=float)
    points = tuple(
        _summary(name, name, None, d.metrics, ref_weave, True)
        for name, d in result.designs.items()
        if name in STEER_BY_WIRE and name in DESIGN_LABELS
    )
    P, v, region = result.params, result.speeds, result.region
    sbw = linearize_sweep("sbw", v, P)
    dF, dR = _stiffness_directions("sbw", P, v)
    ref_gradient = np.asarray(ref["torque_gradient"], dtype=float)
    sweep = []
    for delta in deltas:
        res = feel_optimal_design(
            P, v, region=region, options=FeelOptimalOptions(stiffness_box=delta)
        )
        A_cl, B_tau = closed_loop(sbw, res.K)
        C = signal_rows(sbw, P, res.K)
        metrics: dict[str, Any]
        metrics, _ = _loop_metrics(A_cl, B_tau, C, sorted_poles(np.linalg.eigvals(A_cl)), region)
        metrics["robustness"] = _robustness(
            A_cl, dF, dR, region, result.robustness_max, metrics["in_region"].astype(bool)
        )
        metrics["feel_error"] = _feel_error(metrics["torque_gradient"], ref_gradient)
        feasible = bool(np.all(res.region_feasible))
        sweep.append(
            _summary(
                f"feel-optimal δ={delta:g}", "feel-optimal", delta, metrics, ref_weave, feasible
            )
        )
    return Tradeoff(designs=points, sweep=tuple(sweep), speeds=np.asarray(v, dtype=float))
