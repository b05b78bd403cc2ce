"""Figures of the speed-sweep study (matplotlib, Agg canvas, no display needed)."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from .plotting import Margins, draw_region, figure, mark_imaginary_axis

if TYPE_CHECKING:
    from .sweep import SweepResult

__all__ = ["COLORS", "plot_metrics", "plot_poles", "plot_schedule", "plot_steps"]

COLORS: Final = {
    "fws-column": "tab:blue",
    "rws-column": "tab:gray",
    "emulation": "tab:orange",
    "optimal-damping": "tab:green",
    "feel-emulation": "tab:olive",
    "feel-optimal": "tab:cyan",
    "lqr": "tab:red",
    "feel-lqr": "tab:purple",
}
"""One colour per design, used in every figure."""


POLES_MARGINS: Final = Margins(left=0.75, right=1.05, bottom=0.55, top=0.65, wgap=0.8, hgap=0.85)
METRICS_MARGINS: Final = Margins(left=0.85, right=0.2, bottom=0.5, top=0.5, wgap=0.95, hgap=0.65)
STEPS_MARGINS: Final = Margins(left=0.8, right=0.15, bottom=0.5, top=0.9, wgap=0.8, hgap=0.55)
SCHEDULE_MARGINS: Final = Margins(left=0.8, right=0.2, bottom=0.55, top=0.4)
"""Fixed layouts of the study figures [in] (see :class:`~rwsteer.studies.plotting.Margins`)."""


def plot_poles(result: SweepResult) -> Any:
    """One pole map per design, poles coloured by speed, region and imaginary axis marked.

    Every panel uses the same colour scale (the speed range), shown by one colour bar.
    """
    names = list(result.designs)
    ncols = len(names) if len(names) <= 2 else (3 if len(names) <= 6 else 4)
    nrows = int(np.ceil(len(names) / ncols))
    size = (5.0 * ncols, 4.2 * nrows)
    # a single panel is too narrow for the title on one line
    m = POLES_MARGINS if ncols > 1 else replace(POLES_MARGINS, top=POLES_MARGINS.top + 0.25)
    fig, axes = figure(nrows, ncols, size=size, margins=m)
    v = result.speeds
    sc = None
    for ax in axes.ravel()[len(names) :]:  # a grid cell without a design
        ax.remove()
    for ax, name in zip(axes.ravel(), names, strict=False):
        poles = result.designs[name].poles
        slow = np.abs(poles) < SLOW_POLE_LIMIT
        V = np.broadcast_to(v[:, None], poles.shape)
        # rasterised points keep the SVG small; axes, labels and lines stay vector
        sc = ax.scatter(
            poles.real[slow],
            poles.imag[slow],
            c=V[slow],
            s=5,
            cmap="viridis",
            vmin=v.min(),
            vmax=v.max(),
            zorder=3,
            rasterized=True,
        )
        shown = poles[slow]
        extent = float(np.max(np.abs(shown))) if shown.size else 10.0
        draw_region(ax, result.region, extent=extent * 1.5)
        if shown.size:
            re_lo = float(shown.real.min())
            re_hi = max(float(shown.real.max()), 0.0)
            pad = 0.08 * max(re_hi - re_lo, 1.0)
            im = max(float(np.abs(shown.imag).max()), 1.0) * 1.15
            ax.set_xlim(re_lo - pad, re_hi + pad)
            ax.set_ylim(-im, im)
        mark_imaginary_axis(ax)
        ax.set_title(name)
        ax.set_xlabel("Re s [1/s]")
        ax.set_ylabel("Im s [rad/s]")
        ax.grid(True, linewidth=0.3)
        hidden = int((~slow).sum())
        if hidden:
            ax.text(
                0.02,
                0.02,
                f"{hidden} fast poles (|s| >= {SLOW_POLE_LIMIT:g} 1/s) not shown",
                transform=ax.transAxes,
                fontsize=7,
            )
    for ax in axes.ravel()[len(names) :]:
        ax.set_visible(False)
    if sc is not None:
        cax = fig.add_axes(
            (
                1.0 - (m.right - 0.2) / size[0],
                m.bottom / size[1],
                0.2 / size[0],
                1.0 - (m.bottom + m.top) / size[1],
            )
        )
        fig.colorbar(sc, cax=cax).set_label("speed v [m/s]")
    sep = "; " if ncols > 1 else "\n"
    fig.suptitle(f"Closed-loop poles against speed{sep}region: {result.region.describe()}")
    return fig


SLOW_POLE_LIMIT: Final = 12.0
"""Poles faster than this [1/s] (motor and hand-wheel lag) are left out of the pole maps."""

_PANELS: Final = (
    ("spectral_abscissa", "spectral abscissa [1/s]", False),
    ("min_damping_ratio", "minimum damping ratio [-]", False),
    ("settling_time", "yaw-rate settling time (2 %) [s]", True),
    ("overshoot", "yaw-rate overshoot [%]", False),
    ("torque_gradient", "torque gradient [N m/g]", True),
    ("feel_error", "|feel error| vs front-steered [%]", True),
    ("peak_voltage", "peak voltage per step [V]", False),
    ("robustness", "tolerated C mismatch [± %]", False),
)


def plot_metrics(result: SweepResult) -> Any:
    """Eight metrics against speed, one line per design."""
    fig, axes = figure(4, 2, size=(12.0, 13.0), margins=METRICS_MARGINS)
    v = result.speeds
    for ax, (metric, label, logy) in zip(axes.ravel(), _PANELS, strict=True):
        for name, d in result.designs.items():
            y = np.asarray(d.metrics[metric], dtype=float)
            if metric == "feel_error":
                if name == "fws-column":  # the reference itself: zero by definition
                    continue
                y = np.abs(y)
            if not np.any(np.isfinite(y)):
                continue
            if logy:
                y = np.where(y > 0, y, np.nan)
            ax.plot(v, y, color=COLORS[name], label=name, linewidth=1.4)
        if logy:
            ax.set_yscale("log")
        if metric == "spectral_abscissa":
            ax.axhline(0.0, color="black", linewidth=0.8)
            ax.axhline(
                -result.region.decay,
                color="tab:red",
                linestyle="--",
                linewidth=0.8,
                label="region decay limit",
            )
        if metric == "min_damping_ratio" and result.region.damping_ratio > 0:
            ax.axhline(
                result.region.damping_ratio,
                color="tab:red",
                linestyle="--",
                linewidth=0.8,
                label="region damping-ratio limit",
            )
        if metric == "peak_voltage":
            ax.set_title(
                f"per {result.step_torque:g} N m step; supply {result.params.U_max:g} V", fontsize=8
            )
        ax.set_xlabel("speed v [m/s]")
        ax.set_ylabel(label)
        ax.grid(True, linewidth=0.3)
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle("Design metrics against speed (missing points: undefined, e.g. unstable)")
    return fig


def plot_steps(result: SweepResult) -> Any:
    """Yaw rate, hand-wheel angle and motor voltage after a 1 N m hand-wheel torque step."""
    st = result.steps
    ns = st.speeds.size
    fig, axes = figure(3, ns, size=(4.2 * ns, 9.0), margins=STEPS_MARGINS)
    rows = ((1, "yaw rate r [rad/s]"), (2, "hand-wheel angle θ [rad]"), (4, "motor voltage u [V]"))
    for j in range(ns):
        unstable = []
        for name, y in st.y.items():
            d = result.designs[name]
            k = int(np.argmin(np.abs(result.speeds - st.speeds[j])))
            if d.poles[k].real.max() >= 0:
                unstable.append(name)
                continue
            for i, (col, _) in enumerate(rows):
                if col == 4 and d.K is None:
                    continue
                axes[i, j].plot(
                    st.t[j], y[j, :, col], color=COLORS[name], label=name, linewidth=1.3
                )
        for i, (_, label) in enumerate(rows):
            ax = axes[i, j]
            ax.set_ylabel(label)
            ax.grid(True, linewidth=0.3)
            ax.set_xlabel("time t [s]")
        title = f"v = {st.speeds[j]:g} m/s"
        if unstable:
            title += "\nunstable, not shown: " + ", ".join(unstable)
        axes[0, j].set_title(title, fontsize=9)
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle("Response to a 1 N m hand-wheel torque step")
    return fig


def plot_schedule(result: SweepResult) -> Any:
    """Optimal damping ``d*(v)`` of each scheduled design (feasible and infeasible speeds)
    and the fixed damping."""
    fig, axes = figure(1, 1, size=(8.0, 4.5), margins=SCHEDULE_MARGINS)
    ax = axes[0, 0]
    v = result.speeds
    for name, s in result.schedules.items():
        d = np.where(s.feasible, s.damping, np.nan)
        ax.plot(
            v,
            d,
            color=COLORS[name],
            linewidth=1.8,
            label=f"{name}: optimal d*(v) for {result.region.describe()}",
        )
        if not s.feasible.all():
            ax.plot(
                v[~s.feasible],
                s.damping[~s.feasible],
                "x",
                color=COLORS[name],
                markeredgecolor="tab:red",
                label=f"{name}: no feasible d, best-margin d",
            )
    ax.axhline(
        result.fixed_damping,
        color=COLORS["emulation"],
        linestyle="--",
        label=f"fixed damping {result.fixed_damping:.3g} N m s/rad",
    )
    ax.set_xlabel("speed v [m/s]")
    ax.set_ylabel("synthetic damping at the hand wheel [N m s/rad]")
    ax.grid(True, linewidth=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Synthetic damping of the emulation laws")
    return fig
