"""Shared matplotlib helpers for the studies (headless, Agg backend).

Kept out of :mod:`rwsteer.models` and :mod:`rwsteer.design`: only studies plot.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..design.regions import PoleRegion

__all__ = ["draw_region", "figure", "mark_imaginary_axis", "pole_scatter"]


def figure(nrows: int = 1, ncols: int = 1, *, size: tuple[float, float] = (7.0, 5.0)) -> Any:
    """A new figure and axes on the non-interactive Agg canvas (no display needed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def mark_imaginary_axis(ax: Any) -> None:
    """Draw the imaginary axis (Re s = 0) as a labelled vertical line."""
    ax.axvline(0.0, color="black", linewidth=1.0, linestyle="-", zorder=1, label="Re s = 0")
    ax.axhline(0.0, color="0.6", linewidth=0.6, zorder=0)


def pole_scatter(
    ax: Any,
    poles: ArrayLike,
    values: ArrayLike,
    *,
    label: str,
    cmap: str = "viridis",
    marker: str = "o",
    size: float = 9.0,
) -> Any:
    """Scatter poles coloured by a swept parameter and add a labelled colour bar.

    Parameters
    ----------
    poles
        Complex poles, shape ``(N, n)``: ``n`` poles at each of ``N`` parameter values.
    values
        The swept parameter, shape ``(N,)``.
    label
        Colour-bar label with unit, e.g. ``"speed v [m/s]"``.
    """
    P = np.asarray(poles, dtype=complex)
    V = np.broadcast_to(np.asarray(values, dtype=float)[:, None], P.shape)
    sc = ax.scatter(
        P.real.ravel(), P.imag.ravel(), c=V.ravel(), cmap=cmap, s=size, marker=marker, zorder=3
    )
    cb = ax.figure.colorbar(sc, ax=ax)
    cb.set_label(label)
    ax.set_xlabel("Re s [1/s]")
    ax.set_ylabel("Im s [rad/s]")
    ax.grid(True, linewidth=0.3)
    mark_imaginary_axis(ax)
    return sc


def draw_region(ax: Any, region: PoleRegion, *, extent: float) -> None:
    """Draw the boundary of a pole region (dashed red), rays drawn out to ``extent`` [1/s]."""
    kw = {"color": "tab:red", "linewidth": 1.2, "linestyle": "--", "zorder": 2}
    if region.decay > 0:
        ax.axvline(-region.decay, label=f"decay limit Re s = -{region.decay:g}", **kw)
    if region.damping > 0:
        th = region.sector_angle
        r = np.array([0.0, extent])
        ax.plot(
            -r * math.cos(th),
            r * math.sin(th),
            label=f"damping limit zeta = {region.damping:g}",
            **kw,
        )
        ax.plot(-r * math.cos(th), -r * math.sin(th), **kw)
    if math.isfinite(region.frequency):
        phi = np.linspace(0, 2 * math.pi, 361)
        ax.plot(
            region.frequency * np.cos(phi),
            region.frequency * np.sin(phi),
            label=f"frequency limit |s| = {region.frequency:g} rad/s",
            **kw,
        )
