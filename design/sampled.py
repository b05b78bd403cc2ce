"""Sampled-data analysis of the hand-wheel controllers at the ECU's sample time ``T``.

The designs of :func:`rwsteer.design.design` are continuous-time state feedbacks
``u = −K x``. The ECU samples every ``T`` seconds and holds the voltage until the next
sample (zero-order hold, ZOH). This module gives the pieces of the sampled-data
analysis; :mod:`rwsteer.design.observer` puts them together with the sideslip observer.

* :func:`zoh`: the exact ZOH discretisation ``x⁺ = Φ x + Γ u`` of stacked systems
  (``[[Φ, Γ], [0, I]] = exp([[A, B], [0, 0]] T)``), and :func:`process_noise` the
  exact discrete covariance of continuous white noise (Van Loan's exponential).
* :func:`z_region_contains`: membership of discrete poles ``z`` in the image
  ``{e^{sT}: s in the region}`` of a :class:`~rwsteer.design.PoleRegion`: the decay
  ``Re s ≤ −σ`` becomes the disc ``|z| ≤ e^{−σT}``, the damping sector
  ``Re s ≤ −ζ |s|`` the inside of the logarithmic spiral
  ``|z| ≤ exp(−ζ |arg z| / √(1 − ζ²))``, the frequency limit ``|s| ≤ ω`` the set
  ``(ln |z|)² + (arg z)² ≤ (ω T)²``.
* :func:`state_feedback_loop` and :func:`max_sample_time`: the closed loop
  ``Φ(T) − Γ(T) K`` (with the one-sample computation delay when asked for) and the
  largest sample time that keeps it stable or in the region, by bisection over ``T``.
* :func:`passivity`: the Colgate–Schenkel condition ``b > K T / 2 + |B|`` of the
  rendered on-centre stiffness and synthetic damping of each gain.

Computation delay. With ``delay=1`` the voltage computed from the samples at step
``k`` is applied at step ``k + 1``. The controllers then compute it from the
one-step prediction of the state at ``k + 1`` (the held voltage is a state of the
model), ``u_{k+1} = −K x̂_{k+1|k}``: the closed loop has the poles of ``Φ − Γ K``
and one more at ``z = 0`` (exactly, for the nominal model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..models.parameters import ParameterError, Parameters
from ._linalg import expm_batched
from .regions import PoleRegion

__all__ = [
    "DELAYS",
    "MAX_SAMPLE_TIME",
    "MIN_SAMPLE_TIME",
    "Passivity",
    "check_delay",
    "check_sample_time",
    "max_sample_time",
    "passivity",
    "physical_damping",
    "process_noise",
    "state_feedback_loop",
    "z_region_contains",
    "zoh",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
BoolArray = NDArray[np.bool_]

MAX_SAMPLE_TIME: Final = 0.1
"""Longest sample time accepted [s] (10 Hz): far beyond any hand-wheel ECU (1 kHz is
usual for haptic hand wheels); longer values are taken for a unit mistake."""

MIN_SAMPLE_TIME: Final = 1e-6
"""Shortest sample time accepted [s] (1 MHz): below it ``Φ = e^{AT}`` is the identity
to a few digits and the tables would carry no information."""

DELAYS: Final = (0, 1)
"""Computation delays in samples: 0 (the voltage is applied as soon as it is computed)
or 1 (it is applied at the next sample)."""


def check_sample_time(sample_time: object, *, name: str = "sample_time") -> float:
    """``sample_time`` [s] as a float if ``MIN_SAMPLE_TIME ≤ T ≤ MAX_SAMPLE_TIME``, else raise.

    Raises
    ------
    ParameterError
        Naming the value and the allowed range.
    """
    allowed = (
        f"a finite sample time {MIN_SAMPLE_TIME:g} s <= T <= {MAX_SAMPLE_TIME:g} s "
        "(1e-3 s is a 1 kHz ECU)"
    )
    T = _validate.real(name, sample_time, unit="s", allowed=allowed, finite=False)
    if not (math.isfinite(T) and MIN_SAMPLE_TIME <= T <= MAX_SAMPLE_TIME):
        raise ParameterError(f"{name} = {T!r} s is not allowed; allowed: {allowed}")
    return T


def check_delay(delay: object) -> int:
    """``delay`` (computation delay in samples) if it is 0 or 1, else raise."""
    if isinstance(delay, bool | np.bool_) or not isinstance(delay, int | np.integer):
        raise ParameterError(
            f"delay = {delay!r} is not allowed; allowed: 0 or 1 (samples of computation delay)"
        )
    if int(delay) not in DELAYS:
        raise ParameterError(
            f"delay = {int(delay)!r} samples is not allowed; allowed: 0 or 1 (samples of "
            "computation delay)"
        )
    return int(delay)


# ---------------------------------------------------------------- discretisation
def zoh(A: ArrayLike, B: ArrayLike, sample_time: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Exact zero-order-hold discretisation of stacked systems ``ẋ = A x + B u``.

    Parameters
    ----------
    A
        ``(S, n, n)`` [1/s].
    B
        ``(S, n, m)``.
    sample_time
        ``T`` [s], a scalar or one per system ``(S,)``.

    Returns
    -------
    Phi, Gamma : numpy.ndarray
        ``(S, n, n)`` and ``(S, n, m)``: ``x_{k+1} = Φ x_k + Γ u_k`` for ``u`` held over
        each sample, from ``[[Φ, Γ], [0, I]] = exp([[A, B], [0, 0]] T)``.
    """
    A_ = np.asarray(A, dtype=float)
    B_ = np.asarray(B, dtype=float)
    S, n, m = B_.shape
    T = np.broadcast_to(np.asarray(sample_time, dtype=float), (S,))
    aug = np.zeros((S, n + m, n + m))
    aug[:, :n, :n] = A_ * T[:, None, None]
    aug[:, :n, n:] = B_ * T[:, None, None]
    E = expm_batched(aug)
    return E[:, :n, :n].copy(), E[:, :n, n:].copy()


def process_noise(A: ArrayLike, W: ArrayLike, sample_time: float) -> FloatArray:
    """Covariance ``Q_d = ∫₀ᵀ e^{Aτ} W e^{Aᵀτ} dτ`` of sampled continuous white noise.

    Van Loan's method: with ``F = exp([[−A, W], [0, Aᵀ]] T)``, ``Q_d = F₂₂ᵀ F₁₂``
    (symmetrised against rounding).

    Parameters
    ----------
    A
        ``(S, n, n)`` [1/s].
    W
        ``(S, n, n)``: the intensity ``G Q_c Gᵀ`` of the noise entering ``ẋ``.
    sample_time
        ``T`` [s].
    """
    A_ = np.asarray(A, dtype=float)
    W_ = np.broadcast_to(np.asarray(W, dtype=float), A_.shape)
    S, n, _ = A_.shape
    aug = np.zeros((S, 2 * n, 2 * n))
    aug[:, :n, :n] = -A_ * sample_time
    aug[:, :n, n:] = W_ * sample_time
    aug[:, n:, n:] = np.swapaxes(A_, 1, 2) * sample_time
    F = expm_batched(aug)
    Q = np.swapaxes(F[:, n:, n:], 1, 2) @ F[:, :n, n:]
    out: FloatArray = 0.5 * (Q + np.swapaxes(Q, 1, 2))
    return out


# ---------------------------------------------------------------- the z-plane region
def z_region_contains(region: PoleRegion, z: ArrayLike, sample_time: float) -> BoolArray:
    """Whether each discrete pole ``z`` lies in the image ``e^{sT}`` of ``region``.

    With ``z = ρ e^{jφ}``, ``φ = arg z ∈ [−π, π]``, the image of

    * the decay ``Re s ≤ −σ`` is ``ln ρ ≤ −σ T`` (a disc of radius ``e^{−σT}``; strictly
      ``ρ < 1`` for ``σ = 0``, as :meth:`PoleRegion.contains` is strict there);
    * the damping sector ``Re s ≤ −ζ |s|`` is ``−ln ρ ≥ ζ |φ| / √(1 − ζ²)``, the inside of
      a logarithmic spiral (``ρ = 1`` at ``φ = 0``, shrinking as ``|φ|`` grows);
    * the frequency limit ``|s| ≤ ω`` is ``(ln ρ)² + φ² ≤ (ω T)²``.

    Each condition is the continuous one on the principal logarithm
    ``s = (ln ρ + jφ) / T``, ``|Im s| ≤ π/T``: of all ``s`` with ``e^{sT} = z`` this has
    the smallest ``|Im s|``, so it is in the region whenever any of them is. ``z = 0``
    (``s → −∞``, e.g. the computation-delay pole) satisfies the decay and damping
    conditions and fails a finite frequency limit; NaN poles are outside.

    Parameters
    ----------
    region
        The continuous-time pole region.
    z
        Discrete poles, any shape.
    sample_time
        ``T`` [s].

    Returns
    -------
    numpy.ndarray
        Boolean, the shape of ``z``.
    """
    return _z_inside(region, np.asarray(z, dtype=complex), check_sample_time(sample_time))


def _z_inside(region: PoleRegion, poles: ArrayLike, T: ArrayLike) -> BoolArray:
    """:func:`z_region_contains` with ``T`` broadcast against ``z`` (no validation)."""
    z = np.asarray(poles, dtype=complex)
    TT = np.asarray(T, dtype=float)
    rho = np.abs(z)
    phi = np.abs(np.angle(z))
    with np.errstate(divide="ignore", invalid="ignore"):
        log_rho = np.log(rho)  # −inf at z = 0
        # σ = 0 is strict, as PoleRegion.contains: a pole on the unit circle is not stable
        inside = rho < 1.0 if region.decay == 0.0 else log_rho <= -region.decay * TT
        if region.damping_ratio > 0.0:
            zeta = region.damping_ratio
            slope = zeta / math.sqrt(1.0 - zeta * zeta)
            inside = inside & (-log_rho >= slope * phi)
        if math.isfinite(region.frequency):
            inside = (
                inside
                & np.isfinite(log_rho)
                & (log_rho**2 + phi**2 <= (region.frequency * TT) ** 2)
            )
    inside = inside & np.isfinite(z.real) & np.isfinite(z.imag)
    out: BoolArray = np.asarray(inside, dtype=bool)
    return out


# ---------------------------------------------------------------- state feedback
def state_feedback_loop(Phi: ArrayLike, Gamma: ArrayLike, K: ArrayLike, delay: int) -> FloatArray:
    """The sampled state-feedback loop of stacked ZOH plants.

    Parameters
    ----------
    Phi, Gamma
        ``(S, n, n)``, ``(S, n)``: the ZOH plant with the voltage input.
    K
        ``(S, n)`` gains, ``u = −K x``.
    delay
        0: ``x⁺ = (Φ − Γ K) x``. 1: the voltage computed at step ``k`` from the
        prediction ``Φ x_k + Γ u_k`` is applied at ``k + 1``; the state is
        ``[x, u_held]`` and the loop ``[[Φ, Γ], [−K Φ, −K Γ]]`` (its poles: those of
        ``Φ − Γ K`` and ``0``).

    Returns
    -------
    numpy.ndarray
        ``(S, n, n)`` or ``(S, n + 1, n + 1)``.
    """
    P = np.asarray(Phi, dtype=float)
    G = np.asarray(Gamma, dtype=float)
    Kk = np.asarray(K, dtype=float)
    d = check_delay(delay)
    if d == 0:
        out: FloatArray = P - G[:, :, None] * Kk[:, None, :]
        return out
    S, n, _ = P.shape
    M = np.zeros((S, n + 1, n + 1))
    M[:, :n, :n] = P
    M[:, :n, n] = G
    M[:, n, :n] = -np.einsum("sj,sjk->sk", Kk, P)
    M[:, n, n] = -np.einsum("sj,sj->s", Kk, G)
    return M


MAX_T_OCTAVES: Final = 10
"""Octaves scanned by :func:`max_sample_time` below its upper limit (0.1 s down to
about 0.1 ms)."""

MAX_T_BISECTIONS: Final = 10
"""Bisection steps of :func:`max_sample_time` inside the octave found (resolution
``2^(1/1024) − 1 ≈ 0.07 %`` of ``T``)."""


def max_sample_time(
    A: ArrayLike,
    B: ArrayLike,
    K: ArrayLike,
    *,
    delay: int = 0,
    region: PoleRegion | None = None,
    upper: float = MAX_SAMPLE_TIME,
) -> FloatArray:
    """The largest sample time at which each sampled state feedback is stable (or in a region).

    The plant ``ẋ = A x + B u`` is discretised exactly (ZOH) at ``T`` and closed with
    ``u = −K x`` (:func:`state_feedback_loop`, with the computation ``delay``). Starting
    at ``upper`` the sample time is halved until the loop passes (at most
    :data:`MAX_T_OCTAVES` times), then the boundary is bisected in ``log T`` inside that
    octave (:data:`MAX_T_BISECTIONS` steps) and its passing end returned. "Passes" is
    every pole inside the unit circle (``region=None``) or in the z-image of ``region``
    (:func:`z_region_contains`). A loop that passes at ``upper`` gets ``upper`` (a lower
    bound), one that fails even at ``upper · 2^-MAX_T_OCTAVES`` gets NaN. If the
    criterion changes more than once inside the octave the bisection finds one of the
    crossings; the octave scan from above makes it the largest sample time of the scan
    that passes.

    With an observer in the loop the separation principle applies: the observer adds
    its own poles (those of a Kalman filter are inside the unit circle at any ``T``) and
    does not move these (``tests/test_observer.py`` checks it on the full loop).

    Parameters
    ----------
    A, B
        ``(S, n, n)`` and ``(S, n)``: the continuous plant and its voltage input.
    K
        ``(S, n)`` gains.
    delay
        Computation delay in samples, 0 or 1.
    region
        Pole region (continuous time); None for plain stability.
    upper
        Largest sample time tried [s].

    Returns
    -------
    numpy.ndarray
        ``(S,)`` [s].
    """
    A_ = np.asarray(A, dtype=float)
    B_ = np.asarray(B, dtype=float)
    K_ = np.asarray(K, dtype=float)
    d = check_delay(delay)
    top = check_sample_time(upper, name="upper")
    S = A_.shape[0]

    def passes(idx: NDArray[np.intp], T: FloatArray) -> BoolArray:
        Phi, Gam = zoh(A_[idx], B_[idx][:, :, None], T)
        z = np.linalg.eigvals(state_feedback_loop(Phi, Gam[:, :, 0], K_[idx], d))
        if region is None:
            ok: BoolArray = np.all(np.abs(z) < 1.0, axis=1)
            return ok
        inside: BoolArray = np.all(_z_inside(region, z, T[:, None]), axis=1)
        return inside

    result = np.full(S, np.nan)
    hi = np.full(S, top)  # fails (or == top)
    lo = np.full(S, np.nan)  # passes
    todo = np.arange(S)
    T = np.full(S, top)
    for _ in range(MAX_T_OCTAVES + 1):
        if todo.size == 0:
            break
        ok = passes(todo, T[todo])
        lo[todo[ok]] = T[todo[ok]]
        failed = todo[~ok]
        hi[failed] = T[failed]
        T[failed] = T[failed] / 2.0
        todo = failed
    top_pass = lo == top
    result[top_pass] = top
    rows = np.flatnonzero(np.isfinite(lo) & ~top_pass)
    if rows.size:
        a = np.log(lo[rows])
        b = np.log(2.0 * lo[rows])  # the failing end of the octave
        for _ in range(MAX_T_BISECTIONS):
            mid = 0.5 * (a + b)
            ok = passes(rows, np.exp(mid))
            a = np.where(ok, mid, a)
            b = np.where(ok, b, mid)
        result[rows] = np.exp(a)
    return result


# ---------------------------------------------------------------- passivity
def physical_damping(params: Parameters) -> float:
    """Physical (continuous-time) damping at the hand wheel [N m s/rad].

    ``b = d_S + i_H² K_F + i_H² K_M K_B / R``: the column, the unit's bearings and belt,
    and the motor's back-EMF. The back-EMF is physics of the voltage-driven motor and
    acts continuously whatever the software does; a controller that "compensates" it
    does so through the sampled voltage, so the compensation is part of the rendered
    (sampled) damping ``B``, not a change of ``b``.
    """
    return float(params.d_S + params.i_H**2 * (params.K_F + params.K_M * params.K_B / params.R))


@dataclass(frozen=True)
class Passivity:
    """The Colgate–Schenkel passivity condition of sampled gains (see :func:`passivity`).

    Attributes
    ----------
    stiffness : numpy.ndarray
        ``(N,)`` rendered on-centre stiffness ``K_r = i_H² K_M K_φ / R`` [N m/rad at the
        hand wheel].
    damping : numpy.ndarray
        ``(N,)`` rendered (sampled) damping ``B_r = i_H² K_M K_φ̇ / R`` [N m s/rad].
    physical : float
        Physical damping ``b`` [N m s/rad] (:func:`physical_damping`).
    margin : numpy.ndarray
        ``(N,)`` ``b`` minus the bound of the condition [N m s/rad]: ``K_r T / 2 + |B_r|``
        without the computation delay, and with it the largest of
        ``K_r T (1/2 + c) + B_r (1 − 2c²)`` over ``c = cos ωT ∈ [−1, 1]``
        (``3 K_r T / 2 + |B_r|`` for ``B_r ≤ 0``).
    passive : numpy.ndarray
        ``(N,)`` bool: ``margin > 0`` and ``K_r ≥ 0``.
    sample_time : float
        ``T`` [s].
    delay : int
        Computation delay [samples].
    """

    stiffness: FloatArray
    damping: FloatArray
    physical: float
    margin: FloatArray
    passive: BoolArray
    sample_time: float
    delay: int


def passivity(params: Parameters, K: ArrayLike, sample_time: float, delay: int = 0) -> Passivity:
    """Rendered stiffness and damping of gains ``K`` and the Colgate–Schenkel condition.

    A sampled virtual wall of stiffness ``K`` and damping ``B`` (velocity by backward
    difference, ZOH output, period ``T``) on a device with physical damping ``b`` is
    passive if and only if ``b > K T / 2 + |B|`` (Colgate & Schenkel 1997). For a
    state feedback ``u = −K x`` the wall is the ``φ`` and ``φ̇`` part: the motor torque
    ``K_M (u − K_B φ̇) / R`` holds ``−(K_M/R)(K_φ φ + K_φ̇ φ̇)``, which at the hand wheel
    (``τ = i_H τ_M``, ``θ = φ / i_H``) is the stiffness ``K_r = i_H² K_M K_φ / R`` and the
    damping ``B_r = i_H² K_M K_φ̇ / R``. The ``β`` and ``r`` gains act through the
    machine's yaw dynamics, at a few rad/s: near the Nyquist frequency ``π/T``, where
    sampling breaks passivity, they render nothing. ``b`` is :func:`physical_damping`.

    With one sample of computation delay the wall is ``z⁻¹ (K + B (1 − z⁻¹)/T)``, and
    Colgate–Schenkel's general condition
    ``b > T/(2(1 − cos ωT)) Re[(1 − e^{−jωT}) H(e^{jωT})]`` becomes
    ``b > max over c = cos ωT ∈ [−1, 1] of K T (1/2 + c) + B (1 − 2c²)``, which is
    ``3 K T / 2 + |B|`` for ``B ≤ 0`` (``docs/ecu.md`` has the derivation); the
    controllers' predictor makes the real impedance differ from a plain delay, so read
    that case as a guide and the sampled closed-loop poles as the check.

    Parameters
    ----------
    params
        The machine.
    K
        ``(N, 4)`` gains in the ``[beta, r, phi_dot, phi]`` order.
    sample_time
        ``T`` [s].
    delay
        Computation delay, 0 or 1.
    """
    T = check_sample_time(sample_time)
    d = check_delay(delay)
    Kk = np.atleast_2d(np.asarray(K, dtype=float))
    scale = params.i_H**2 * params.K_M / params.R
    stiffness = scale * Kk[:, 3]
    damping = scale * Kk[:, 2]
    b = physical_damping(params)
    if d == 0:
        bound = 0.5 * stiffness * T + np.abs(damping)
    else:
        # K T (1/2 + c) + B (1 − 2c²) over c ∈ [−1, 1]: the ends, and the vertex of the
        # concave parabola (B > 0) when it lies inside
        KT = stiffness * T

        def at(c: FloatArray) -> FloatArray:
            out: FloatArray = KT * (0.5 + c) + damping * (1.0 - 2.0 * c * c)
            return out

        with np.errstate(divide="ignore", invalid="ignore"):
            vertex = np.clip(np.where(damping > 0, KT / (4.0 * damping), 1.0), -1.0, 1.0)
        bound = np.maximum(np.maximum(at(np.ones_like(KT)), at(-np.ones_like(KT))), at(vertex))
    margin = b - bound
    return Passivity(
        stiffness=stiffness,
        damping=damping,
        physical=b,
        margin=margin,
        passive=(margin > 0) & (stiffness >= 0),
        sample_time=T,
        delay=d,
    )
