"""Fig. 5 of the paper: response to a unit hand-wheel torque step.

The emulation loop (with the optimal synthetic damping for a region, or a given
damping) is driven by a 1 N m step of the driver's torque ``τ_D``. Sideslip, yaw
rate, hand-wheel angle, motor voltage and current are compared between the reduced
plant (inductance neglected, ``sbw``) and the full plant (``sbw-full``) under the same
gain; their agreement justifies designing on the reduced model.

:class:`Fig5Result` has the API shared by the reproduction studies
(:class:`~rwsteer.studies.claims.StudyResult`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._io import save_figure, staged_output_dir, write_csv
from ..design.damping import damping_schedule
from ..design.emulation import emulation_gains
from ..design.regions import PoleRegion
from ..models.linear import linearize_sweep
from ..models.parameters import ParameterError, Parameters, validate_speeds
from .claims import Claim, format_claims, write_claims
from .fig4 import DEFAULT_FIG4_REGION
from .response import SIGNAL_ROWS, closed_loop, signal_rows, step_response

__all__ = ["SIGNALS", "Fig5Result", "closed_loop_outputs", "fig5_study"]

SIGNALS: Final = (
    ("beta", "sideslip β [rad]"),
    ("r", "yaw rate r [rad/s]"),
    ("theta", "hand-wheel angle θ [rad]"),
    ("u", "motor voltage u [V]"),
    ("i", "motor current i [A]"),
)
"""Signals of the step response: name and axis label with unit."""

AGREEMENT_TOL: Final = 0.01
"""Largest difference of the vehicle-motion signals (β, r, θ), relative to the reduced
model's peak, accepted as agreement. The voltage and current are reported but not
judged: the reduced model lets the current jump, the full one delays it by the
electrical time constant ``L / R`` (2.6 ms on the reference motor)."""

MOTION_SIGNALS: Final = 3
"""The first three of :data:`SIGNALS` describe the motion of the machine and hand wheel."""


def closed_loop_outputs(
    system: str, params: Parameters, speeds: NDArray[np.float64], K: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Closed loop ``u = −K x`` driven by ``τ_D``, with outputs ``[β, r, θ, u, i]``.

    Parameters
    ----------
    system
        ``"sbw"`` or ``"sbw-full"``.
    params
        Machine parameters.
    speeds
        Speeds [m/s], shape ``(S,)``.
    K
        Gains, shape ``(S, n)`` in the plant's state order.

    Returns
    -------
    tuple
        ``A_cl (S, n, n)``, ``B_tau (S, n)``, ``C (S, 5, n)``, ``D (S, 5)``.
    """
    plant = linearize_sweep(system, speeds, params)
    Acl, Btau = closed_loop(plant, K)
    rows = [SIGNAL_ROWS.index(name) for name, _ in SIGNALS]
    C = signal_rows(plant, params, K)[:, rows, :]
    D = np.zeros((speeds.shape[0], len(SIGNALS)))
    return Acl, Btau, C, D


@dataclass(frozen=True)
class Fig5Result:
    """Step responses of the reduced and full emulation loops.

    Attributes
    ----------
    speeds : numpy.ndarray
        Speeds [m/s], shape ``(S,)``.
    damping : numpy.ndarray
        Synthetic damping used at each speed [N m s/rad], shape ``(S,)``.
    t : numpy.ndarray
        Time [s], shape ``(T,)``.
    reduced, full : numpy.ndarray
        Signals :data:`SIGNALS`, shape ``(S, T, 5)``.
    """

    params: Parameters
    speeds: NDArray[np.float64]
    damping: NDArray[np.float64]
    t: NDArray[np.float64]
    reduced: NDArray[np.float64]
    full: NDArray[np.float64]

    def relative_difference(self) -> NDArray[np.float64]:
        """Max |full − reduced| over time, relative to the reduced peak; shape ``(S, 5)``."""
        peak = np.max(np.abs(self.reduced), axis=1)
        diff = np.max(np.abs(self.full - self.reduced), axis=1)
        return np.asarray(diff / np.where(peak > 0, peak, 1.0), dtype=float)

    def claims(self) -> tuple[Claim, ...]:
        """Agreement of the reduced and the full model (dropping the inductance), per speed."""
        rel = self.relative_difference()
        claims = []
        for k, v in enumerate(self.speeds):
            worst = int(np.argmax(rel[k, :MOTION_SIGNALS]))
            claims.append(
                Claim(
                    f"5{chr(ord('a') + k)}",
                    f"Neglecting the inductance does not change the step response (v = {v:g} m/s)",
                    "max relative difference: "
                    + ", ".join(f"{n} {r:.2e}" for (n, _), r in zip(SIGNALS, rel[k], strict=True))
                    + f" (worst motion signal: {SIGNALS[worst][0]})",
                    f"beta, r and theta below {AGREEMENT_TOL:.0%} of their peak",
                    bool(np.all(rel[k, :MOTION_SIGNALS] < AGREEMENT_TOL)),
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
        """One row per speed: the damping and the reduced/full differences, JSON-ready.

        Returns
        -------
        list of dict
            ``speed`` [m/s]; ``damping`` [N m s/rad]; ``rel_diff_<name>`` for each
            signal of :data:`SIGNALS` (``beta``, ``r``, ``theta``, ``u``, ``i``): the
            largest ``|full − reduced|`` over time relative to the reduced model's peak
            (:meth:`relative_difference`); ``motion_agrees``: whether β, r and θ are
            below :data:`AGREEMENT_TOL` (the criterion of the claims).
        """
        rel = self.relative_difference()
        rows: list[dict[str, Any]] = []
        for k, v in enumerate(self.speeds):
            row: dict[str, Any] = {"speed": float(v), "damping": float(self.damping[k])}
            row |= {
                f"rel_diff_{name}": float(r) for (name, _), r in zip(SIGNALS, rel[k], strict=True)
            }
            row["motion_agrees"] = bool(np.all(rel[k, :MOTION_SIGNALS] < AGREEMENT_TOL))
            rows.append(row)
        return rows

    def plot(self, k: int) -> Any:
        """Five panels (β, r, θ, u, i) at ``speeds[k]``, reduced vs full model."""
        from .plotting import figure

        fig, axes = figure(5, 1, size=(8.0, 11.0))
        for j, (_name, label) in enumerate(SIGNALS):
            ax = axes[j, 0]
            ax.plot(self.t, self.reduced[k, :, j], label="reduced model (L = 0)", linewidth=2.0)
            ax.plot(self.t, self.full[k, :, j], "--", label="full model (with L)", linewidth=1.2)
            ax.set_ylabel(label)
            ax.grid(True, linewidth=0.3)
            if j == 0:
                ax.set_title(
                    f"Unit hand-wheel torque step, v = {self.speeds[k]:g} m/s, "
                    f"d = {self.damping[k]:.3g} N m s/rad"
                )
                ax.legend(loc="best", fontsize=8)
        axes[-1, 0].set_xlabel("time t [s]")
        return fig

    def write(self, out_dir: str | Path, *, force: bool = False) -> list[Path]:
        """Write ``fig5_v<v>.png/.svg/.csv`` and the claims into ``out_dir``.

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
            header = (
                ["t_s"] + [f"{n}_reduced" for n, _ in SIGNALS] + [f"{n}_full" for n, _ in SIGNALS]
            )
            for k, v in enumerate(self.speeds):
                stem = out / f"fig5_v{v:g}"
                written += save_figure(self.plot(k), stem)
                rows = (
                    [f"{self.t[i]:.6g}"]
                    + [f"{x:.10g}" for x in self.reduced[k, i]]
                    + [f"{x:.10g}" for x in self.full[k, i]]
                    for i in range(self.t.shape[0])
                )
                written.append(write_csv(Path(f"{stem}.csv"), header, rows))
            written += write_claims(out, self.claims())
        # the files were written into the staging folder, now moved into place
        return [Path(out_dir) / p.name for p in written]


def fig5_study(
    params: Parameters | None = None,
    speeds: ArrayLike = (10.0, 20.0),
    *,
    damping: float | ArrayLike | None = None,
    region: PoleRegion | None = None,
    t_final: float = 10.0,
    n_steps: int = 4000,
) -> Fig5Result:
    """Compute Fig. 5: unit hand-wheel torque step of the emulation loop.

    Parameters
    ----------
    params
        Machine; the reference forage harvester when omitted.
    speeds
        Speeds [m/s].
    damping
        Synthetic damping [N m s/rad] (scalar or one per speed); when omitted the
        optimal damping for ``region`` (designed on the reduced plant).
    region
        Region for the optimal damping (:data:`~rwsteer.studies.fig4.DEFAULT_FIG4_REGION`).
    t_final, n_steps
        Time horizon [s] and number of steps (the step ``t_final / n_steps`` must resolve
        the electrical time constant ``L / R`` of the full model; it is checked).
    """
    P = Parameters.reference() if params is None else params
    v = validate_speeds(speeds)
    if t_final / n_steps > P.L / P.R:
        raise ParameterError(
            f"time step {t_final / n_steps:.3g} s is longer than the electrical time constant "
            f"L/R = {P.L / P.R:.3g} s; increase n_steps"
        )
    if damping is None:
        reg = DEFAULT_FIG4_REGION if region is None else region
        d = damping_schedule(P, v, reg).damping
    else:
        d = np.broadcast_to(np.asarray(damping, dtype=float), v.shape).copy()
    K = emulation_gains(P, v, d)
    out = {}
    for system, Kx in (("sbw", K), ("sbw-full", np.hstack([K, np.zeros((v.shape[0], 1))]))):
        Acl, Btau, C, D = closed_loop_outputs(system, P, v, Kx)
        resp = step_response(Acl, Btau, C, D, t_final, n_steps=n_steps)
        out[system] = resp
    return Fig5Result(
        params=P,
        speeds=v,
        damping=d,
        t=out["sbw"].t,
        reduced=out["sbw"].y,
        full=out["sbw-full"].y,
    )
