"""Shared matplotlib helpers for the studies (headless, Agg backend).

Kept out of :mod:`rwsteer.models` and :mod:`rwsteer.design`: only studies plot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..design.regions import PoleRegion

__all__ = ["Margins", "draw_region", "figure", "mark_imaginary_axis", "pole_scatter"]


@dataclass(frozen=True)
class Margins:
    """A fixed figure layout: margins and gaps between panels, all in inches.

    Drawing with a fixed layout skips the layout engine, which measures every tick
    label before each rendering (often the largest cost of a figure with many panels).

    Attributes
    ----------
    left, right, bottom, top : float
        Space between the panels and the figure edges [in] (tick labels, axis labels,
        titles and a colour bar go there).
    wgap, hgap : float
        Horizontal and vertical space between neighbouring panels [in].
    """

    left: float
    right: float
    bottom: float
    top: float
    wgap: float = 0.0
    hgap: float = 0.0

    def gridspec(self, size: tuple[float, float], nrows: int, ncols: int) -> dict[str, float]:
        """The equivalent :class:`matplotlib.gridspec.GridSpec` keywords for a figure of
        ``size`` [in] with ``nrows`` x ``ncols`` panels."""
        width, height = size
        panel_w = (width - self.left - self.right - (ncols - 1) * self.wgap) / ncols
        panel_h = (height - self.bottom - self.top - (nrows - 1) * self.hgap) / nrows
        if panel_w <= 0 or panel_h <= 0:
            raise ValueError(f"margins {self} leave no room for the panels in {size} in")
        return {
            "left": self.left / width,
            "right": 1.0 - self.right / width,
            "bottom": self.bottom / height,
            "top": 1.0 - self.top / height,
            "wspace": self.wgap / panel_w,
            "hspace": self.hgap / panel_h,
        }


def figure(
    nrows: int = 1,
    ncols: int = 1,
    *,
    size: tuple[float, float] = (7.0, 5.0),
    margins: Margins | None = None,
) -> Any:
    """A new figure and axes on the non-interactive Agg canvas (no display needed).

    Parameters
    ----------
    nrows, ncols
        Panels; the axes are returned as an ``(nrows, ncols)`` array.
    size
        Figure size [in].
    margins
        A fixed layout; without it the layout is constrained (computed at each
        rendering, slower but fits any label).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if margins is None:
        fig = Figure(figsize=size, layout="constrained")
        grid = None
    else:
        fig = Figure(figsize=size)
        grid = margins.gridspec(size, nrows, ncols)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, gridspec_kw=grid)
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
    if region.damping_ratio > 0:
        th = region.sector_angle
        r = np.array([0.0, extent])
        ax.plot(
            -r * math.cos(th),
            r * math.sin(th),
            label=f"damping limit zeta = {region.damping_ratio:g}",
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
