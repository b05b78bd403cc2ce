"""Cornering-stiffness identification: recursive least squares and the adaptive design.

Recursive least squares
-----------------------
:class:`RecursiveLeastSquares` is the textbook recursion with exponential forgetting
(Åström & Wittenmark, *Adaptive Control*, 2nd ed., 1995; Ljung, *System
Identification*, 2nd ed., 1999): for samples ``y_k = φ_kᵀ θ + e_k``,

``K = P φ / (λ + φᵀ P φ)``,  ``θ ← θ + K (y − φᵀ θ)``,  ``P ← (P − K φᵀ P) / λ``,

which after ``N`` accepted samples is the minimiser of
``Σ_k λ^{N−k} (y_k − φ_kᵀ θ)² + λ^N (θ − θ₀)ᵀ P₀⁻¹ (θ − θ₀)`` with
``P_N⁻¹ = λ^N P₀⁻¹ + Σ_k λ^{N−k} φ_k φ_kᵀ`` (``tests/test_identification.py`` checks
both against :func:`numpy.linalg.lstsq` on the same weighted rows). No maintained
library of the toolkit's stack (scipy, python-control, casadi) offers the recursion.
Three safeguards, each optional and documented on the class: an excitation guard (a
sample whose regressor norm is below ``min_excitation`` is skipped — no update and no
forgetting, so the covariance cannot wind up while nothing is learned), a covariance
limit (eigenvalues of ``P`` clipped at ``max_covariance``: a direction that is not
excited stops growing there) and a box projection of ``θ``.

The regression without the sideslip angle
-----------------------------------------
The lateral and yaw balances of the single-track chassis (ISO signs),
``m a_y = F_F cos δ_F + F_R cos δ_R`` and ``I_z ṙ = a F_F cos δ_F − b F_R cos δ_R``,
give the axle forces from measured signals:

``F_F cos δ_F = (b m a_y + I_z ṙ) / l``,  ``F_R cos δ_R = (a m a_y − I_z ṙ) / l``.

The kinematics of the axles, ``tan(δ_F − α_F) = tan β + a r/v`` and
``tan(δ_R − α_R) = tan β − b r/v``, differ by ``l r / v``: the unmeasured sideslip
cancels exactly. To first order in the tyre slip angles (not in the steer or sideslip
angles), ``tan(δ − α) ≈ tan δ − α / cos² δ``, and with ``F = C α`` per axle,

``tan δ_F − tan δ_R − l r / v = F_F / (C_F cos² δ_F) − F_R / (C_R cos² δ_R)``,

linear in the compliances. :class:`CorneringStiffnessEstimator` estimates the ratios
``θ = [C_F,0 / C_F, C_R,0 / C_R]`` to the nominal stiffnesses (``O(1)`` numbers) from
``y = tan δ_F − tan δ_R − l r / v`` and the regressor
``φ = [F_F / (C_F,0 cos² δ_F), −F_R / (C_R,0 cos² δ_R)]`` (nominal slip angles [rad]),
so ``Ĉ_F = C_F,0 / θ̂₁``, ``Ĉ_R = C_R,0 / θ̂₂``. Known: ``m``, ``I_z``, ``a``, ``b``
(the axle loads do not depend on the tyres); measured: ``a_y`` (an accelerometer at
the centre of gravity), ``r`` (the gyro), ``δ_R`` (the rear servo's position sensor),
``v``; ``δ_F = 0`` on the rear-steered machine. Keeping the tangents matters at low
speed: at 5 m/s and 0.1 g the reference machine's sideslip reaches 4.6° and the
small-angle form ``δ_F − δ_R − l r / v`` biases ``Ĉ_F`` by about +5 %.

``ṙ`` is not differentiated: every signal passes the same causal second-order
low-pass, the *state-variable filter* ``H(s) = ω_f² / (s² + 2ζ_f ω_f s + ω_f²)``
(``ζ_f = 1/√2``, ``ω_f = 2π`` × ``bandwidth``), whose second state is the derivative
of its first, so ``H[ṙ] = s H[r]`` comes out of the filter of ``r``. The regression is
linear with constant coefficients, so it holds for the filtered signals as well; the
factors ``1/cos³ δ`` (of ``F cos δ``) are filtered as signals of their own and
multiplied after filtering, exact to first order in the filter's delay. The filter is
discretised with the bilinear (Tustin) transform (:func:`scipy.signal.cont2discrete`):
its derivative output is then ``tan(ωT/2)/(ωT/2) ≈ 1 + (ωT)²/12`` times ``H[ṙ]`` at a
signal frequency ``ω`` and sample time ``T``.

Assumptions and identifiability
-------------------------------
* Linear tyres and small *tyre slip* angles (second-order terms ``α² tan δ`` are
  neglected). On magic-formula tyres the estimate is an *effective* stiffness at the
  manoeuvre's slip amplitude (below the small-slip stiffness).
* No roll, no load transfer, a known mass, yaw inertia and centre of gravity; a
  lateral acceleration measured at the centre of gravity; constant or slowly varying
  speed above ``min_speed``.
* **Not identifiable when driving straight** (``φ = 0``): the excitation guard skips
  such samples. **In a steady turn only one combination is**: ``ṙ = 0`` makes
  ``φ ∝ [b/C_F,0, −a/C_R,0]``, so only ``b/C_F − a/C_R`` (the understeer gradient
  ``K_us = m (b/C_F − a/C_R)/l``) is learned; separating the axles needs yaw
  transients (``I_z ṙ`` comparable with ``m a_y`` times the axle distances), as in a
  weave or a lane change. The covariance limit keeps the unexcited direction from
  winding up meanwhile.

The adaptive design
-------------------
:func:`identified_gain` recomputes a design on the machine with the identified
stiffnesses (certainty equivalence): for the emulation laws the rendered ``Ĉ_F`` is the
estimate (the closed form of :func:`rwsteer.design.emulation_gain`), and the designs
with a damping schedule (``optimal-damping``, ``feel-emulation``) also search their
damping on the identified plant; ``Ĉ_R`` enters only through that plant.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..models.parameters import ParameterError, Parameters, validate_speed
from ..models.symbolic import check_convention
from .methods import Method, check_method, design
from .regions import DEFAULT_REGION, PoleRegion

__all__ = [
    "FILTER_DAMPING",
    "CorneringStiffnessEstimator",
    "IdentificationSettings",
    "RecursiveLeastSquares",
    "StiffnessHistory",
    "convergence_time",
    "identified_gain",
    "identify_stiffness",
]

FloatArray = NDArray[np.float64]

FILTER_DAMPING: Final = 1.0 / math.sqrt(2.0)
"""Damping ratio ``ζ_f`` of the state-variable filter (Butterworth)."""


_SAMPLE_UNITS: Final = (
    ("a_y", "m/s^2"),
    ("r", "rad/s"),
    ("delta_R", "rad"),
    ("delta_F", "rad"),
    ("speed", "m/s"),
)


def _samples(*values: object) -> tuple[float, ...]:
    """The five measurements as floats (a fast path for finite Python/numpy floats)."""
    out = []
    for (name, unit), x in zip(_SAMPLE_UNITS, values, strict=True):
        if isinstance(x, float | np.floating) and math.isfinite(x):
            out.append(float(x))
        else:
            out.append(_validate.real(name, x, unit=unit))
    return tuple(out)


def _sec3(angle: float) -> float:
    return float(1.0 / math.cos(angle) ** 3)


class RecursiveLeastSquares:
    """Recursive least squares with exponential forgetting and three safeguards.

    Parameters
    ----------
    theta0
        Initial estimate ``θ₀``, shape ``(n,)``.
    covariance
        Initial covariance ``P₀``: a positive number ``p`` (``P₀ = p I``) or a symmetric
        positive-definite ``(n, n)`` matrix [units of ``θ²``].
    forgetting
        Forgetting factor ``λ`` in ``(0, 1]`` per accepted sample (default 0.999: an
        asymptotic memory of ``1/(1 − λ)`` = 1000 samples; 1 is ordinary RLS).
    min_excitation
        Excitation guard: a sample with ``‖φ‖₂ < min_excitation`` [units of ``φ``] is
        skipped entirely (no update, no forgetting). Default 0: every sample is used.
    max_covariance
        Covariance limit: after each update the eigenvalues of ``P`` above it are set
        to it (``P = V min(Λ, p_max) Vᵀ``). None (default): no limit.
    bounds
        Optional ``(low, high)``, each ``(n,)``: ``θ`` is clipped into the box after
        each update (the covariance is kept). ``θ₀`` must lie in it.

    Notes
    -----
    ``P`` is symmetrised after each update. Without the limit and the bounds the
    estimate after ``N`` accepted samples equals the weighted batch least-squares
    solution of the module docstring to rounding.
    """

    def __init__(
        self,
        theta0: ArrayLike,
        covariance: ArrayLike,
        *,
        forgetting: float = 0.999,
        min_excitation: float = 0.0,
        max_covariance: float | None = None,
        bounds: tuple[ArrayLike, ArrayLike] | None = None,
    ) -> None:
        theta = _validate.finite_array("theta0", theta0)
        if theta.ndim != 1 or theta.size == 0:
            raise ParameterError(
                f"theta0 has shape {theta.shape}; allowed: a non-empty vector (n,)"
            )
        n = theta.size
        self._lam = _validate.bounded(
            "forgetting", forgetting, low=0.0, high=1.0, high_inclusive=True
        )
        self._min_excitation = _validate.nonnegative("min_excitation", min_excitation)
        self._max_cov = (
            None if max_covariance is None else _validate.positive("max_covariance", max_covariance)
        )
        self._bounds: tuple[FloatArray, FloatArray] | None = None
        if bounds is not None:
            if not isinstance(bounds, tuple | list) or len(bounds) != 2:
                raise ParameterError(f"bounds = {bounds!r}; allowed: a pair (low, high)")
            low = _validate.finite_array("bounds low", bounds[0], shape=(n,))
            high = _validate.finite_array("bounds high", bounds[1], shape=(n,))
            if not np.all(low < high):
                raise ParameterError(f"bounds = {bounds!r}: every low must be below its high")
            if not np.all((low <= theta) & (theta <= high)):
                raise ParameterError(f"theta0 = {theta.tolist()} is outside bounds {bounds!r}")
            self._bounds = (low, high)
        self._P0 = self._covariance(covariance, n)
        self._theta = theta.copy()
        self._P = self._P0.copy()
        self._updates = 0
        self._skipped = 0

    @staticmethod
    def _covariance(value: ArrayLike, n: int) -> FloatArray:
        arr = _validate.finite_array("covariance", value)
        if arr.ndim == 0:
            p = _validate.positive("covariance", float(arr))
            return p * np.eye(n)
        if arr.shape != (n, n):
            raise ParameterError(
                f"covariance has shape {arr.shape}; allowed: a positive number or ({n}, {n})"
            )
        if not np.allclose(arr, arr.T, rtol=1e-12, atol=0.0):
            raise ParameterError("covariance is not symmetric; allowed: a symmetric matrix")
        if np.linalg.eigvalsh(arr).min() <= 0.0:
            raise ParameterError("covariance is not positive definite")
        return 0.5 * (arr + arr.T)

    @property
    def theta(self) -> FloatArray:
        """The current estimate ``θ̂``, ``(n,)`` (a copy)."""
        return self._theta.copy()

    @property
    def covariance(self) -> FloatArray:
        """The current covariance ``P``, ``(n, n)`` (a copy)."""
        return self._P.copy()

    @property
    def forgetting(self) -> float:
        """The forgetting factor ``λ``."""
        return self._lam

    @property
    def updates(self) -> int:
        """Samples used so far."""
        return self._updates

    @property
    def skipped(self) -> int:
        """Samples the excitation guard skipped so far."""
        return self._skipped

    def update(self, phi: ArrayLike, y: float) -> bool:
        """Process one sample ``y = φᵀ θ + e``; returns whether it was used.

        Parameters
        ----------
        phi
            Regressor ``φ``, ``(n,)``.
        y
            Measured output (scalar).
        """
        f = _validate.finite_array("phi", phi, shape=(self._theta.size,))
        return self._step(f, _validate.real("y", y))

    def _step(self, f: FloatArray, y: float) -> bool:
        """:meth:`update` on checked inputs (the estimator's inner loop)."""
        if math.sqrt(float(f @ f)) < self._min_excitation:
            self._skipped += 1
            return False
        Pf = self._P @ f
        gain = Pf / (self._lam + float(f @ Pf))
        self._theta = self._theta + gain * (y - float(f @ self._theta))
        P = (self._P - gain[:, None] * Pf[None, :]) / self._lam
        P = 0.5 * (P + P.T)
        # the largest eigenvalue is at most the trace (P ⪰ 0): eigh only when it may clip
        if self._max_cov is not None and float(np.trace(P)) > self._max_cov:
            w, V = np.linalg.eigh(P)
            if w[-1] > self._max_cov:
                P = (V * np.minimum(w, self._max_cov)) @ V.T
        self._P = P
        if self._bounds is not None:
            self._theta = np.minimum(np.maximum(self._theta, self._bounds[0]), self._bounds[1])
        self._updates += 1
        return True

    def reset_covariance(self, covariance: ArrayLike | None = None) -> None:
        """Set ``P`` back to the initial covariance (or to ``covariance``), keeping ``θ̂``:
        the usual restart after a known change (a tyre change), so that new data count
        as much as at the start."""
        n = self._theta.size
        self._P = self._P0.copy() if covariance is None else self._covariance(covariance, n)


@dataclass(frozen=True)
class IdentificationSettings:
    """Settings of the cornering-stiffness estimator and of the adaptive gain.

    Attributes
    ----------
    memory : float
        Forgetting time constant ``T_λ`` [s]: ``λ = exp(−T / T_λ)`` per sample of time
        ``T`` (default 10 s, two periods of a 0.2 Hz weave: a tyre change shows up
        within seconds, a single manoeuvre is not forgotten at once).
    bandwidth : float
        Cut-off frequency of the state-variable filter [Hz] (default 2 Hz: ten times
        the 0.2 Hz weave, so the manoeuvres pass; above it sensor noise and chassis
        vibration enter the filtered derivative ``H[ṙ]``, whose noise gain grows with
        the bandwidth).
    min_slip : float
        Excitation guard [rad]: samples whose regressor (the two nominal slip angles
        ``F / C_0``) has a norm below this are skipped (default 1e-3 rad, about
        0.004 g of lateral acceleration on the reference machine).
    min_speed : float
        Slowest speed at which samples are used [m/s] (default 2; ``l r / v`` has no
        meaning when creeping).
    initial_covariance : float
        ``P₀ = p₀ I`` on the stiffness ratios ``θ`` (default 1e6: the prior's weight
        ``1/p₀`` is that of one sample at the guard's threshold, ``min_slip² = 1e-6``,
        so the first second of a manoeuvre overrides the nominal stiffnesses).
    max_covariance : float
        Eigenvalue limit of ``P`` (default 1e6, the initial value: a direction that is
        not excited, e.g. the second axle in a steady turn, returns at most to the
        prior's uncertainty).
    ratio_limits : tuple of float
        ``(low, high)``: ``Ĉ / C_0`` is kept in this interval (projection of ``θ``;
        default (0.5, 2.0)).
    warmup : float
        Time after the filter's start during which no update is made [s] (default
        1 s, nine time constants ``1/(ζ_f ω_f)`` of the filter at 2 Hz: a start in a
        transient would otherwise bias the filtered regression).
    gain_period : float
        The adaptive gain is recomputed every ``gain_period`` [s] (default 0.1 s,
        10 Hz; rounded to a whole number of samples) ...
    gain_tolerance : float
        ... when an estimate has moved by more than this relative amount since the gain
        in use was computed (default 1e-3); otherwise the gain is kept.
    """

    memory: float = 10.0
    bandwidth: float = 2.0
    min_slip: float = 1e-3
    min_speed: float = 2.0
    initial_covariance: float = 1e6
    max_covariance: float = 1e6
    ratio_limits: tuple[float, float] = (0.5, 2.0)
    warmup: float = 1.0
    gain_period: float = 0.1
    gain_tolerance: float = 1e-3

    def __post_init__(self) -> None:
        _validate.positive("memory", self.memory, "s")
        _validate.positive("bandwidth", self.bandwidth, "Hz")
        _validate.nonnegative("min_slip", self.min_slip, "rad")
        _validate.positive("min_speed", self.min_speed, "m/s")
        _validate.positive("initial_covariance", self.initial_covariance)
        _validate.positive("max_covariance", self.max_covariance)
        lim = self.ratio_limits
        if not isinstance(lim, tuple) or len(lim) != 2:
            raise ParameterError(f"ratio_limits = {lim!r}; allowed: a pair (low, high)")
        low = _validate.positive("ratio_limits low", lim[0])
        high = _validate.positive("ratio_limits high", lim[1])
        if not low < 1.0 < high:
            raise ParameterError(
                f"ratio_limits = {lim!r}; allowed: low < 1 < high (the nominal inside)"
            )
        _validate.nonnegative("warmup", self.warmup, "s")
        _validate.positive("gain_period", self.gain_period, "s")
        _validate.nonnegative("gain_tolerance", self.gain_tolerance)

    def forgetting(self, sample_time: float) -> float:
        """The forgetting factor ``λ = exp(−T / T_λ)`` at sample time ``T`` [s]."""
        T = _validate.positive("sample_time", sample_time, "s")
        return math.exp(-T / self.memory)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready values (SI units, the bandwidth in Hz)."""
        return {
            "memory": self.memory,
            "bandwidth": self.bandwidth,
            "min_slip": self.min_slip,
            "min_speed": self.min_speed,
            "initial_covariance": self.initial_covariance,
            "max_covariance": self.max_covariance,
            "ratio_limits": list(self.ratio_limits),
            "warmup": self.warmup,
            "gain_period": self.gain_period,
            "gain_tolerance": self.gain_tolerance,
        }


def _svf_matrices(bandwidth: float, sample_time: float) -> tuple[FloatArray, FloatArray]:
    """Tustin discretisation of the state-variable filter with outputs ``[z_f, ż_f]``.

    Returns ``[Ad | Bd]`` and ``[Cd | Dd]``, each ``(2, 3)``: ``x⁺ = Ad x + Bd u``,
    ``[z_f, ż_f] = Cd x + Dd u`` for one channel ``u`` (applied to every channel).
    """
    from scipy.signal import cont2discrete

    w = 2.0 * math.pi * bandwidth
    A = np.array([[0.0, 1.0], [-w * w, -2.0 * FILTER_DAMPING * w]])
    B = np.array([[0.0], [w * w]])
    C = np.eye(2)
    D = np.zeros((2, 1))
    Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, D), sample_time, method="bilinear")
    return np.hstack([Ad, Bd]), np.hstack([Cd, Dd])


class CorneringStiffnessEstimator:
    """Front and rear cornering stiffness from ``a_y``, ``r``, the steer angles and ``v``.

    The regression, the filter and the assumptions are in the module docstring.

    Parameters
    ----------
    params
        The machine: ``m``, ``I_z``, ``a``, ``b`` are used, and ``C_F``, ``C_R`` as the
        nominal stiffnesses ``C_0`` the ratios refer to.
    sample_time
        Sample time ``T`` [s] of the measurements, > 0.
    settings
        :class:`IdentificationSettings` (defaults when None).
    initial
        Initial estimate ``(Ĉ_F, Ĉ_R)`` [N/rad]; the nominal when None.

    Examples
    --------
    >>> from rwsteer.models import Parameters
    >>> from rwsteer.design import CorneringStiffnessEstimator
    >>> est = CorneringStiffnessEstimator(Parameters.reference(), 0.01)
    >>> est.update(a_y=0.0, r=0.0, delta_R=0.0, speed=11.0)  # straight: skipped
    False
    >>> est.C_F_hat == Parameters.reference().C_F
    True
    """

    def __init__(
        self,
        params: Parameters,
        sample_time: float,
        *,
        settings: IdentificationSettings | None = None,
        initial: tuple[float, float] | None = None,
    ) -> None:
        P = _validate.instance("params", params, Parameters)
        self._T = _validate.positive("sample_time", sample_time, "s")
        s = (
            IdentificationSettings()
            if settings is None
            else _validate.instance("settings", settings, IdentificationSettings)
        )
        self.settings = s
        self._nominal = np.array([P.C_F, P.C_R])
        if initial is None:
            C0 = self._nominal.copy()
        else:
            C0 = _validate.finite_array("initial", initial, shape=(2,))
            for k, name in enumerate(("C_F", "C_R")):
                _validate.positive(f"initial {name}", C0[k], "N/rad")
        low, high = s.ratio_limits
        ratio = C0 / self._nominal
        if not np.all((ratio >= low) & (ratio <= high)):
            raise ParameterError(
                f"initial = {tuple(C0.tolist())} N/rad is outside ratio_limits {s.ratio_limits} "
                "of the nominal stiffnesses"
            )
        self._geometry = (P.m, P.I_z, P.a, P.b, P.l)
        # θ = C_0 / C: Ĉ / C_0 in [low, high] is θ in [1/high, 1/low]
        self._rls = RecursiveLeastSquares(
            self._nominal / C0,
            s.initial_covariance,
            forgetting=s.forgetting(self._T),
            min_excitation=s.min_slip,
            max_covariance=s.max_covariance,
            bounds=(np.full(2, 1.0 / high), np.full(2, 1.0 / low)),
        )
        self._AB, self._CD = _svf_matrices(s.bandwidth, self._T)
        self._x: FloatArray | None = None  # filter states (2, channels)
        self._warm = 0
        self._warmup = math.ceil(s.warmup / self._T - 1e-9)

    @property
    def sample_time(self) -> float:
        """Sample time [s]."""
        return self._T

    @property
    def rls(self) -> RecursiveLeastSquares:
        """The recursion on the ratios ``θ = C_0 / C`` (its covariance, counts)."""
        return self._rls

    @property
    def estimate(self) -> tuple[float, float]:
        """``(Ĉ_F, Ĉ_R)`` [N/rad]."""
        C = self._nominal / self._rls.theta
        return float(C[0]), float(C[1])

    @property
    def C_F_hat(self) -> float:
        """Front axle cornering stiffness estimate [N/rad]."""
        return self.estimate[0]

    @property
    def C_R_hat(self) -> float:
        """Rear axle cornering stiffness estimate [N/rad]."""
        return self.estimate[1]

    def restart_filter(self) -> None:
        """Forget the filter states: the next sample starts the filter (and the warm-up)
        again, e.g. after a gap in the measurements."""
        self._x = None

    def update(
        self, a_y: float, r: float, delta_R: float, speed: float, delta_F: float = 0.0
    ) -> bool:
        """Process one sample; returns whether the estimate was updated.

        Parameters
        ----------
        a_y
            Lateral acceleration at the centre of gravity [m/s²].
        r
            Yaw rate [rad/s].
        delta_R, delta_F
            Rear and front steer angles [rad] (``delta_F`` 0 on the rear-steered machine).
        speed
            Forward speed [m/s]; below ``settings.min_speed`` the sample is skipped and
            the filter restarts at the next one.
        """
        ay, rr, dR, dF, v = _samples(a_y, r, delta_R, delta_F, speed)
        if not v >= self.settings.min_speed:
            self._x = None
            return False
        m, I_z, a, b, wheelbase = self._geometry
        u = np.array(
            [ay, rr, math.tan(dF) - math.tan(dR) - wheelbase * rr / v, _sec3(dF), _sec3(dR)]
        )
        if self._x is None:
            # the steady state of the first sample: [u, 0] per channel
            Ad, Bd = self._AB[:, :2], self._AB[:, 2:]
            self._x = np.linalg.solve(np.eye(2) - Ad, Bd) @ u[None, :]
            self._warm = 0
        out = self._CD[:, :2] @ self._x + self._CD[:, 2:] @ u[None, :]
        self._x = self._AB[:, :2] @ self._x + self._AB[:, 2:] @ u[None, :]
        self._warm += 1
        if self._warm <= self._warmup:
            return False
        ay_f, r_dot_f, y, s_F, s_R = out[0, 0], out[1, 1], out[0, 2], out[0, 3], out[0, 4]
        G_F = (b * m * ay_f + I_z * r_dot_f) / wheelbase
        G_R = (a * m * ay_f - I_z * r_dot_f) / wheelbase
        phi = np.array([s_F * G_F / self._nominal[0], -s_R * G_R / self._nominal[1]])
        return self._rls._step(phi, float(y))


@dataclass(frozen=True)
class StiffnessHistory:
    """The estimates along a sampled record.

    Attributes
    ----------
    t : numpy.ndarray
        ``(T,)`` sample times [s].
    C_F_hat, C_R_hat : numpy.ndarray
        ``(T,)`` estimates after each sample [N/rad].
    used : numpy.ndarray
        ``(T,)`` bool: the sample updated the estimate.
    """

    t: FloatArray
    C_F_hat: FloatArray
    C_R_hat: FloatArray
    used: NDArray[np.bool_]


def identify_stiffness(
    params: Parameters,
    t: ArrayLike,
    a_y: ArrayLike,
    r: ArrayLike,
    delta_R: ArrayLike,
    speed: ArrayLike,
    *,
    delta_F: ArrayLike | None = None,
    settings: IdentificationSettings | None = None,
    initial: tuple[float, float] | None = None,
) -> StiffnessHistory:
    """Run a :class:`CorneringStiffnessEstimator` over a uniformly sampled record.

    Parameters
    ----------
    params, settings, initial
        As for :class:`CorneringStiffnessEstimator`.
    t
        ``(T,)`` uniformly spaced sample times [s] (``T >= 2``).
    a_y, r, delta_R, speed, delta_F
        ``(T,)`` signals (``speed`` may be a scalar; ``delta_F`` zero when None).
    """
    tt = _validate.finite_array("t", t)
    if tt.ndim != 1 or tt.size < 2:
        raise ParameterError(f"t has shape {tt.shape}; allowed: at least two sample times")
    dt = np.diff(tt)
    if not np.all(dt > 0) or not np.allclose(dt, dt[0], rtol=1e-9, atol=0.0):
        raise ParameterError("t must be uniformly spaced and increasing")
    n = tt.size
    sig: dict[str, FloatArray] = {}
    for name, x in (
        ("a_y", a_y),
        ("r", r),
        ("delta_R", delta_R),
        ("speed", speed),
        ("delta_F", 0.0 if delta_F is None else delta_F),
    ):
        arr = _validate.finite_array(name, x)
        sig[name] = (
            np.full(n, float(arr))
            if arr.ndim == 0
            else _validate.finite_array(name, arr, shape=(n,))
        )
    est = CorneringStiffnessEstimator(params, float(dt[0]), settings=settings, initial=initial)
    C = np.empty((n, 2))
    used = np.zeros(n, dtype=bool)
    for k in range(n):
        used[k] = est.update(
            float(sig["a_y"][k]),
            float(sig["r"][k]),
            float(sig["delta_R"][k]),
            float(sig["speed"][k]),
            float(sig["delta_F"][k]),
        )
        C[k] = est.estimate
    return StiffnessHistory(t=tt, C_F_hat=C[:, 0], C_R_hat=C[:, 1], used=used)


def convergence_time(
    t: ArrayLike, estimates: Sequence[ArrayLike], truths: Sequence[float], band: float
) -> float | None:
    """First time after which every estimate stays within ``band`` (relative) of its truth.

    Parameters
    ----------
    t
        ``(T,)`` times [s].
    estimates
        One ``(T,)`` series per quantity.
    truths
        The true value of each quantity (non-zero).
    band
        Relative band, > 0 (0.02: within 2 %).

    Returns
    -------
    float or None
        The time [s] of the first sample of the final stretch inside the band (``t[0]``
        when always inside); None when the last sample is outside.
    """
    tt = _validate.finite_array("t", t)
    tol = _validate.positive("band", band)
    if len(estimates) != len(truths):
        raise ParameterError(
            f"{len(estimates)} estimates for {len(truths)} truths; allowed: one truth each"
        )
    inside = np.ones(tt.size, dtype=bool)
    for est, truth in zip(estimates, truths, strict=True):
        e = _validate.finite_array("estimate", est, shape=(tt.size,))
        c = _validate.real("truth", truth)
        if c == 0.0:
            raise ParameterError("truth = 0.0; allowed: a non-zero value")
        inside &= np.abs(e / c - 1.0) <= tol
    if not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    return float(tt[0] if outside.size == 0 else tt[outside[-1] + 1])


def identified_gain(
    method: Method,
    params: Parameters,
    speed: float,
    C_F_hat: float,
    C_R_hat: float,
    *,
    region: PoleRegion = DEFAULT_REGION,
    convention: str = "iso",
) -> FloatArray:
    """The gain of a design recomputed with identified cornering stiffnesses.

    ``design(method, params with C_F = Ĉ_F and C_R = Ĉ_R, [speed])``: for
    ``emulation`` the closed-form emulation gain with ``Ĉ_F`` (``Ĉ_R`` unused); for
    ``optimal-damping`` and ``feel-emulation`` also the damping schedule searched on
    the identified plant; for the LQR designs the Riccati solution on it.

    Returns
    -------
    numpy.ndarray
        ``(4,)`` gain on ``[beta, r, phi_dot, phi]``, ``u = −K x`` [V per state unit].
    """
    m = check_method(method)
    P = _validate.instance("params", params, Parameters)
    v = validate_speed(speed)
    conv = check_convention(convention)
    P_hat = P.replace(C_F=C_F_hat, C_R=C_R_hat)
    K: FloatArray = np.array(design(m, P_hat, [v], region=region, convention=conv).K[0])
    return K
