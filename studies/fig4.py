"""Fig. 4 of the paper: emulation-loop poles with increasing synthetic damping.

At each requested speed the synthetic viscous friction ``d`` of the emulation law is
swept over a range; the closed-loop poles of the steer-by-wire plant are drawn
coloured by ``d``, with the pole region and the optimal damping ``d*`` (smallest
``d`` that puts every pole in the region) marked.

:class:`Fig4Result` has the API shared by the reproduction studies
(:class:`~rwsteer.studies.claims.StudyResult`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._io import save_figure, staged_output_dir, write_csv
from ..design.damping import (
    DEFAULT_DAMPING_RANGE,
    DampingSchedule,
    damping_schedule,
    emulation_closed_loop_family,
)
from ..design.regions import DEFAULT_REGION, PoleRegion
from ..models.linear import sorted_poles
from ..models.parameters import Parameters, validate_speeds
from .claims import Claim, format_claims, write_claims

__all__ = ["DEFAULT_FIG4_REGION", "Fig4Result", "fig4_study"]

DEFAULT_FIG4_REGION = DEFAULT_REGION
"""Region used by the Fig. 4 study unless another is given (the design default)."""


@dataclass(frozen=True)
class Fig4Result:
    """Poles of the emulation loop against synthetic damping at a few speeds.

    Attributes
    ----------
    speeds : numpy.ndarray
        Speeds [m/s], shape ``(S,)``.
    dampings : numpy.ndarray
        Swept synthetic viscous friction at the hand wheel [N m s/rad], shape ``(D,)``.
    poles : numpy.ndarray
        Closed-loop poles, shape ``(S, D, n)``.
    abscissa_undamped : numpy.ndarray
        Spectral abscissa at ``d = 0`` [1/s], shape ``(S,)``.
    stability : DampingSchedule
        Smallest stabilising damping at each speed (region ``Re s < 0``).
    optimal : DampingSchedule
        Optimal damping for ``region`` at each speed.
    region : PoleRegion
        The target region.
    """

    params: Parameters
    speeds: NDArray[np.float64]
    dampings: NDArray[np.float64]
    poles: NDArray[np.complex128]
    abscissa_undamped: NDArray[np.float64]
    stability: DampingSchedule
    optimal: DampingSchedule
    region: PoleRegion

    def claims(self) -> tuple[Claim, ...]:
        """The paper's §3 statements checked on this machine (4a–4c, and 4d with 2+ speeds)."""
        v = self.speeds
        txt = ", ".join(
            f"{s:g} m/s: {a:+.3g}" for s, a in zip(v, self.abscissa_undamped, strict=True)
        )
        d_st = self.stability.damping
        stab_txt = ", ".join(
            f"{s:g} m/s: {d:.4g}" if f else f"{s:g} m/s: none"
            for s, d, f in zip(v, d_st, self.stability.feasible, strict=True)
        )
        opt_txt = ", ".join(
            f"{s:g} m/s: {d:.4g}" if f else f"{s:g} m/s: none"
            for s, d, f in zip(v, self.optimal.damping, self.optimal.feasible, strict=True)
        )
        claims = [
            Claim(
                "4a",
                "Without synthetic damping the emulated rear-steered machine is unstable",
                f"spectral abscissa at d = 0 [1/s]: {txt}",
                "abscissa > 0 at every speed",
                bool(np.all(self.abscissa_undamped > 0)),
            ),
            Claim(
                "4b",
                "With appropriate synthetic viscous friction all closed-loop poles are in the "
                "left half-plane",
                f"smallest stabilising d [N m s/rad]: {stab_txt}",
                f"a stabilising d exists in {self.stability.d_range} at every speed",
                bool(np.all(self.stability.feasible)),
            ),
            Claim(
                "4c",
                f"The damping can also place the poles in the region {self.region.describe()}",
                f"optimal d* [N m s/rad]: {opt_txt}",
                "a feasible d exists at every speed",
                bool(np.all(self.optimal.feasible)),
            ),
        ]
        if v.size > 1:
            order = np.argsort(v)
            grows = bool(np.all(np.diff(d_st[order]) > 0)) and bool(np.all(self.stability.feasible))
            claims.append(
                Claim(
                    "4d",
                    "A higher speed needs more synthetic damping",
                    f"smallest stabilising d [N m s/rad]: {stab_txt}",
                    "strictly increasing with speed",
                    grows,
                )
            )
        return tuple(claims)

    @property
    def passed(self) -> bool:
        """Whether every claim passes."""
        return all(c.passed for c in self.claims())

    def claims_table(self) -> str:
        """The claims as an aligned plain-text table (:func:`format_claims`)."""
        return format_claims(self.claims())

    def summary(self) -> list[dict[str, Any]]:
        """One row per speed (the numbers of ``fig4_optimal.csv``), JSON-ready.

        Returns
        -------
        list of dict
            ``speed`` [m/s]; ``abscissa_undamped`` [1/s] (spectral abscissa at
            ``d = 0``); ``d_stable`` [N m s/rad] and ``stable_feasible`` (smallest
            stabilising damping and whether one exists); ``d_optimal`` [N m s/rad],
            ``region_feasible`` and ``region_margin`` [1/s] (optimal damping for
            :attr:`region`, or the best-margin damping when the region is infeasible).
        """
        return [
            {
                "speed": float(v),
                "abscissa_undamped": float(a),
                "d_stable": float(ds),
                "stable_feasible": bool(fs),
                "d_optimal": float(do),
                "region_feasible": bool(fo),
                "region_margin": float(m),
            }
            for v, a, ds, fs, do, fo, m in zip(
                self.speeds,
                self.abscissa_undamped,
                self.stability.damping,
                self.stability.feasible,
                self.optimal.damping,
                self.optimal.feasible,
                self.optimal.margin,
                strict=True,
            )
        ]

    def plot(self, k: int) -> Any:
        """Pole map at ``speeds[k]``: full view and a zoom on the slow poles."""
        from .plotting import draw_region, figure, pole_scatter

        fig, axes = figure(1, 2, size=(12.0, 5.0))
        d_opt, feasible = self.optimal.damping[k], self.optimal.feasible[k]
        p_opt = self.optimal.poles[k]
        for j, ax in enumerate(axes[0]):
            pole_scatter(ax, self.poles[k], self.dampings, label="synthetic damping d [N m s/rad]")
            extent = float(np.max(np.abs(self.poles[k]))) * 1.1
            draw_region(ax, self.region, extent=extent)
            ax.scatter(
                p_opt.real,
                p_opt.imag,
                marker="x",
                s=80,
                color="tab:red",
                zorder=4,
                label=(
                    f"optimal d* = {d_opt:.3g} N m s/rad"
                    if feasible
                    else f"best margin d = {d_opt:.3g} (region infeasible)"
                ),
            )
            if j == 1:
                slow = self.poles[k][np.abs(self.poles[k]) < 15.0]
                if slow.size:
                    re_lo = min(float(slow.real.min()), -2.0 * self.region.decay) * 1.1
                    im_hi = max(float(np.abs(slow.imag).max()), 1.0) * 1.15
                    ax.set_xlim(re_lo, max(0.5, 0.1 * abs(re_lo)))
                    ax.set_ylim(-im_hi, im_hi)
                ax.set_title(f"zoom on the slow poles, v = {self.speeds[k]:g} m/s")
            else:
                ax.set_title(
                    f"emulation loop poles with increasing damping, v = {self.speeds[k]:g} m/s"
                )
            ax.legend(loc="upper left", fontsize=7)
        return fig

    def write(self, out_dir: str | Path, *, force: bool = False) -> list[Path]:
        """Write ``fig4_v<v>.png/.svg/.csv``, ``fig4_optimal.csv`` and the claims.

        Parameters
        ----------
        out_dir
            Output folder; created if missing.
        force
            Write into a non-empty folder (files of the same name are replaced).

        Returns
        -------
        list of Path
            The written files.

        Raises
        ------
        OutputExistsError
            ``out_dir`` is not empty and ``force`` is false.
        """
        with staged_output_dir(out_dir, force=force) as out:
            written: list[Path] = []
            for k, v in enumerate(self.speeds):
                stem = out / f"fig4_v{v:g}"
                written += save_figure(self.plot(k), stem)
                rows = [
                    (f"{d:.12g}", str(j), f"{z.real:.12g}", f"{z.imag:.12g}")
                    for i, d in enumerate(self.dampings)
                    for j, z in enumerate(self.poles[k, i])
                ]
                written.append(
                    write_csv(
                        Path(f"{stem}.csv"), ("damping_Nms_per_rad", "pole", "re", "im"), rows
                    )
                )
            summary_rows = [
                (f"{v:g}", f"{ds:.12g}", str(bool(fs)), f"{do:.12g}", str(bool(fo)), f"{m:.6g}")
                for v, ds, fs, do, fo, m in zip(
                    self.speeds,
                    self.stability.damping,
                    self.stability.feasible,
                    self.optimal.damping,
                    self.optimal.feasible,
                    self.optimal.margin,
                    strict=True,
                )
            ]
            written.append(
                write_csv(
                    out / "fig4_optimal.csv",
                    (
                        "speed_m_per_s",
                        "d_stable_Nms_per_rad",
                        "stable_feasible",
                        "d_opt_Nms_per_rad",
                        "region_feasible",
                        "region_margin_per_s",
                    ),
                    summary_rows,
                )
            )
            written += write_claims(out, self.claims())
        # the files were written into the staging folder, now moved into place
        return [Path(out_dir) / p.name for p in written]


def fig4_study(
    params: Parameters | None = None,
    speeds: ArrayLike = (10.0, 20.0),
    region: PoleRegion | None = None,
    *,
    d_range: tuple[float, float] = (0.0, 5.0),
    n_damping: int = 251,
    full: bool = False,
) -> Fig4Result:
    """Compute Fig. 4: emulation-loop poles for synthetic damping swept over ``d_range``.

    Parameters
    ----------
    params
        Machine; the reference forage harvester when omitted.
    speeds
        Speeds [m/s] (the paper uses 10 and 20).
    region
        Target pole region for the optimal damping; :data:`DEFAULT_FIG4_REGION` if omitted.
    d_range
        Plotted damping range [N m s/rad]; the optimal damping is searched in
        ``DEFAULT_DAMPING_RANGE`` regardless.
    n_damping
        Number of damping values plotted.
    full
        Use the ``sbw-full`` plant (with inductance).
    """
    P = Parameters.reference() if params is None else params
    reg = DEFAULT_FIG4_REGION if region is None else region
    v = validate_speeds(speeds)
    d = np.linspace(float(d_range[0]), float(d_range[1]), int(n_damping))
    A0, M, *_ = emulation_closed_loop_family(P, v, full=full)
    Acl = A0[:, None] + d[None, :, None, None] * M[:, None]
    poles = sorted_poles(np.linalg.eigvals(Acl))
    abscissa0 = np.linalg.eigvals(A0).real.max(axis=-1)
    search = (0.0, max(DEFAULT_DAMPING_RANGE[1], float(d_range[1])))
    stability = damping_schedule(P, v, PoleRegion(), d_range=search, full=full)
    optimal = damping_schedule(P, v, reg, d_range=search, full=full)
    return Fig4Result(
        params=P,
        speeds=v,
        dampings=d,
        poles=poles,
        abscissa_undamped=abscissa0,
        stability=stability,
        optimal=optimal,
        region=reg,
    )
