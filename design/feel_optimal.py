"""Feel-optimal gain schedules: one CasADi/IPOPT NLP over the whole speed grid.

The ``feel-optimal`` design chooses the state feedback ``u = −K(v) x`` of the ``sbw``
plant (states ``[beta, r, phi_dot, phi]``) at every speed of a grid so that the hand
wheel feels like the mechanical column of the front-steered machine (``fws-column``),
while the closed loop stays in a pole region at the nominal cornering stiffnesses and
in a looser one for every stiffness of a box around them. The derivation and the
tuning advice are in ``docs/designs.md`` ("Feel-optimal design"); in short:

**Angle-imposed responses.** Both plant inputs, the voltage ``u`` (column ``b``) and
the driver's torque ``τ_D`` (column ``e``), act only on the motor-shaft acceleration
row, so ``b = κ e``. With the hand-wheel angle imposed (a steering robot,
``θ = φ / i_H``) the states follow ``X(jω) θ``, the same for every gain (the
controller acts through the row whose balance gives the torque), and the torque the
robot needs is ``T(jω) = T₀(jω) + κ K X(jω)``, *affine* in ``K``. The lateral
acceleration ``G(jω) = C_a X(jω)`` does not depend on ``K`` at all, so the torque per
lateral acceleration ``T / G`` is affine too, and the steady-state torque gradient
``g T(0) / G(0)`` is affine in ``K``. The reference is the same angle-imposed test of
the ``fws-column``; its free-control flutter (a pole of the free loop, above about
24.6 m/s on the reference machine) is a zero of ``T_ref``, not a pole, so the
reference is finite and well defined at every speed.

**Objective** (each term dimensionless, averaged over the speed range):

* ``w_T``: ``Σ_ω |T − T_ref|² / Σ_ω |T_ref|²`` (angle → torque);
* ``w_A``: the same for ``T / G`` against ``T_ref / G_ref`` (torque per lateral
  acceleration, the inverse of the torque → lateral-acceleration response);
* ``w_U``: ``Σ_ω |u / θ|² / (U_max² Σ_ω |T_ref|²)`` (voltage per N m of reference
  torque, with ``u / θ = −K X`` linear in ``K``);
* ``w_S``: ``(v_max − v_min) ∫ |dK̃/dv|² dv`` with ``K̃ = K x_max / U_max`` scaled by
  Bryson's maxima (first differences over the grid).

The errors are normalised by the reference's mean square over the frequency grid
rather than point by point: near the flutter onset ``T_ref`` passes close to zero at
the flutter frequency, where a pointwise relative error would dominate everything.

**Constraints** at every speed: the torque gradient within ``gradient_tolerance`` of
the reference (linear); every pole of the nominal loop in the region tightened by
``region_margin``; with ``K`` fixed, every pole of the loop at each corner of the
box ``C_F (1 ± δ), C_R (1 ± δ)`` and at ``box_samples`` in the region scaled by
``robust_fraction``. "All roots of the quartic ``p(s; K) = det(sI − A + bK)`` (affine
in ``K``) lie in ``{Re s ≤ −α, ζ ≥ z}``" is written exactly and smoothly: ``p`` equals
``(s² + b₁ s + c₁)(s² + b₂ s + c₂)`` (four bilinear equalities; every real quartic
factors so, pairing conjugate roots or two real roots), and ``s² + b s + c`` has its
roots in the region iff ``b − 2α ≥ 0``, ``c − α b + α² ≥ 0`` (the shifted quadratic is
Hurwitz) and ``b² − 4 z² c ≥ 0``. The first two are the variables' bounds (the
quadratics are parametrised by their shifted coefficients), the last one is a
constraint; a frequency limit adds three more.

**Infeasibility.** Every plant polynomial is written for a region shifted right by
a per-speed slack ``t ≥ 0`` [1/s] with a large linear penalty, so the NLP always has
a solution; where the constraints cannot be met, ``t > 0`` is the smallest shift of
the region the gains can reach (the best margin). Nothing is reported on the
solver's word: :func:`feel_optimal_design` verifies every speed by eigenvalues (and
the torque gradient by the study's steady-state formula) and flags the speeds that
fail (``region_feasible``).

**Solution.** The per-speed pieces are CasADi ``Function`` s with the plant data as
parameters; the derivatives (gradient, sparse Jacobian, upper-triangular Hessian of
the Lagrangian) are built once per speed in SX and ``map``-ped over the speeds, and
the block-diagonal sparsity is restored with ``sparsity_cast``, so building the NLP
does not grow with the grid. The solve has two stages:

1. a *continuation sweep* on evenly spaced speeds from 1 m/s (at most 0.5 m/s apart):
   one small IPOPT NLP per speed in increasing speed, the smoothness term towards the
   previous speed's gains, each warm-started (primal and dual) from the previous
   speed's solution extrapolated linearly; the first from the ``feel-emulation`` law;
2. *one* NLP over the grid with the exact smoothness coupling, started from the
   sweep's gains and multipliers interpolated to the grid, with an active set of box
   points per speed (the nominal loop and the box points near their region; a point
   that comes near its region is added and the NLP solved again; the others are
   checked by eigenvalues), which keeps its KKT system about a third of the size.

Why: the problem is not convex and each interior-point line search is global (the
hardest speed sets the step for all), so from the ``feel-emulation`` law directly the
joint NLP on the default grid needs 594 iterations and ends in a worse local optimum;
one NLP per speed jumps between local optima from speed to speed.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from types import MappingProxyType
from typing import Any, Final

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..models.linear import linearize_sweep, sorted_poles
from ..models.parameters import GRAVITY, ParameterError, Parameters, validate_speeds
from ..models.symbolic import Convention, check_convention, rear_steer_sign
from ._linalg import adjugate_charpoly
from .damping import damping_schedule
from .lqr import bryson_weights
from .regions import DEFAULT_REGION, PoleRegion

__all__ = [
    "DEFAULT_BOX_SAMPLES",
    "DEFAULT_FREQUENCIES",
    "FeelOptimalOptions",
    "FeelOptimalResult",
    "FeelOptimalStats",
    "FeelOptimalWeights",
    "feel_optimal_design",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
BoolArray = NDArray[np.bool_]

DEFAULT_FREQUENCIES: Final[tuple[float, ...]] = (
    0.0,
    *(float(f) for f in np.round(np.geomspace(0.05, 2.0, 20), 12)),
)
"""Frequency grid of the feel terms [Hz]: 0 and 20 points spaced evenly in log from
0.05 to 2 Hz (the band of deliberate steering)."""

DEFAULT_BOX_SAMPLES: Final[tuple[tuple[float, float], ...]] = (
    (0.0, -1.0),
    (-1.0, 0.0),
    (1.0, 0.0),
    (0.0, 1.0),
)
"""Points of the cornering-stiffness box besides its corners, as ``(s_F, s_R)`` in
``[−1, 1]²`` (the stiffnesses ``C_F (1 + s_F δ)``, ``C_R (1 + s_R δ)``): the four edge
midpoints."""

_CORNERS: Final = ((1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0), (1.0, 1.0))
"""Corners of the box, the oversteering one (more front, less rear grip) first."""

_DENSE_GRID: Final = 5
"""Points per side of the grid over the box checked after the solve (5 × 5)."""

_NK: Final = 4
"""Gains of the ``sbw`` plant."""

_EPS: Final = 1e-6
"""Strict margin of the normalised region bounds and constraints (see ``_NlpData``)."""

CONTINUATION_START: Final = 1.0
"""Speed [m/s] the continuation sweep starts at (from the ``feel-emulation`` law), or
the lowest grid speed if that is lower."""

CONTINUATION_STEP: Final = 0.5
"""Largest speed step [m/s] of the continuation sweep."""

ACTIVE_ROUNDS: Final = 6
"""Rounds of the joint NLP's active set of box points (see ``_joint_active``)."""

_P_POLY: Final = 35
"""Parameters of one plant polynomial (see :meth:`_Layout.n_p`)."""

_N_SCALED: Final = 22
"""Leading parameters of a speed that carry its speed weight: ``H``, ``g``, ``c`` and
the shift penalty (see :meth:`_Layout.n_p`)."""

_GRADIENT_SLACK: Final = 1e-6
"""Relative slack on the torque-gradient tolerance in the verification (the solver
meets the band to its constraint tolerance, about 1e-8)."""


# ----------------------------------------------------------------------- options
def _weight(name: str, value: object) -> float:
    return _validate.nonnegative(f"FeelOptimalWeights.{name}", value)


@dataclass(frozen=True, kw_only=True)
class FeelOptimalWeights:
    """Weights of the feel-optimal objective (all dimensionless, finite, ``>= 0``).

    Attributes
    ----------
    torque : float
        ``w_T``, relative mean-square error of the angle → torque response
        ``T(jω)`` against the ``fws-column`` over the frequency grid.
    acceleration : float
        ``w_A``, the same for the torque per lateral acceleration ``T / G``.
    effort : float
        ``w_U``, mean-square voltage per N m of reference torque, per ``U_max``.
    smoothness : float
        ``w_S``, ``(v_max − v_min) ∫ |dK̃/dv|² dv`` of the Bryson-scaled gains.
    """

    torque: float = 1.0
    acceleration: float = 1.0
    effort: float = 1.0
    smoothness: float = 1.0

    def __post_init__(self) -> None:
        for name in ("torque", "acceleration", "effort", "smoothness"):
            object.__setattr__(self, name, _weight(name, getattr(self, name)))
        if self.torque + self.acceleration + self.effort == 0.0:
            raise ParameterError(
                "FeelOptimalWeights: torque, acceleration and effort are all 0; "
                "allowed: at least one of them > 0"
            )

    def as_dict(self) -> dict[str, float]:
        """``{"torque": w_T, "acceleration": w_A, "effort": w_U, "smoothness": w_S}``."""
        return {
            "torque": self.torque,
            "acceleration": self.acceleration,
            "effort": self.effort,
            "smoothness": self.smoothness,
        }


def _frequencies(value: object) -> tuple[float, ...]:
    arr = _validate.finite_array("FeelOptimalOptions.frequencies", value, shape=(None,))
    if arr.size == 0 or np.any(arr < 0) or np.any(np.diff(arr) <= 0):
        raise ParameterError(
            f"FeelOptimalOptions.frequencies = {value!r} is not allowed; allowed: at "
            "least one frequency [Hz], each >= 0, strictly increasing"
        )
    return tuple(float(f) for f in arr)


def _samples(value: object) -> tuple[tuple[float, float], ...]:
    arr = _validate.finite_array("FeelOptimalOptions.box_samples", value)
    if arr.size == 0:
        return ()
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] > 16 or np.any(np.abs(arr) > 1):
        raise ParameterError(
            f"FeelOptimalOptions.box_samples = {value!r} is not allowed; allowed: up to "
            "16 pairs (s_F, s_R), each in [-1, 1]"
        )
    return tuple((float(a), float(b)) for a, b in arr)


@dataclass(frozen=True, kw_only=True)
class FeelOptimalOptions:
    """Options of :func:`feel_optimal_design` (validated, defaults documented).

    Attributes
    ----------
    weights : FeelOptimalWeights
        Objective weights.
    gradient_tolerance : float
        Allowed relative error of the steady-state torque gradient, in ``(0, 1)``;
        default 0.01 (1 %).
    region_margin : float
        The nominal loop is designed for the region with decay and damping ratio
        times ``1 + region_margin`` (a frequency limit divided by it), ``>= 0``;
        default 0.1, so a design that meets it is inside the region itself with 10 %
        to spare.
    robust_fraction : float
        Region of the loops over the stiffness box: decay and damping ratio times
        this fraction (a frequency limit divided by it), in ``(0, 1]``; default 0.5.
    stiffness_box : float
        Half-width ``δ`` of the box of true stiffnesses ``C_F (1 ± δ)``,
        ``C_R (1 ± δ)`` (the gain fixed), in ``[0, 1)``; default 0.2.
    box_samples : tuple of (float, float)
        Points of the box besides its corners, ``(s_F, s_R)`` in ``[−1, 1]²``;
        default :data:`DEFAULT_BOX_SAMPLES` (the edge midpoints).
    frequencies : tuple of float
        Frequency grid of the feel terms [Hz]; default :data:`DEFAULT_FREQUENCIES`.
    joint : bool
        Finish with the NLP over all speeds (exact smoothness coupling); False keeps
        the continuation sweep's result (faster, the smoothness term one-sided).
    penalty : float
        Weight of the region-shift slack per 1/s, relative to the objective, ``> 0``;
        default 1e4 (large against the objective, so the slack is 0 wherever the
        region can be met).
    tolerance : float
        IPOPT's convergence tolerance, ``> 0``; default 1e-8.
    max_iterations : int
        IPOPT's iteration limit per solve; default 3000.
    """

    weights: FeelOptimalWeights = field(default_factory=FeelOptimalWeights)
    gradient_tolerance: float = 0.01
    region_margin: float = 0.1
    robust_fraction: float = 0.5
    stiffness_box: float = 0.2
    box_samples: tuple[tuple[float, float], ...] = DEFAULT_BOX_SAMPLES
    frequencies: tuple[float, ...] = DEFAULT_FREQUENCIES
    joint: bool = True
    penalty: float = 1e4
    tolerance: float = 1e-8
    max_iterations: int = 3000

    def __post_init__(self) -> None:
        p = "FeelOptimalOptions."
        _validate.instance(p + "weights", self.weights, FeelOptimalWeights)
        checks: dict[str, Any] = {
            "gradient_tolerance": _validate.bounded(
                p + "gradient_tolerance", self.gradient_tolerance, low=0.0, high=1.0
            ),
            "region_margin": _validate.nonnegative(p + "region_margin", self.region_margin),
            "robust_fraction": _validate.bounded(
                p + "robust_fraction", self.robust_fraction, low=0.0, high=1.0, high_inclusive=True
            ),
            "stiffness_box": _validate.bounded(
                p + "stiffness_box", self.stiffness_box, low=0.0, high=1.0, low_inclusive=True
            ),
            "box_samples": _samples(self.box_samples),
            "frequencies": _frequencies(self.frequencies),
            "joint": _validate.flag(p + "joint", self.joint),
            "penalty": _validate.positive(p + "penalty", self.penalty),
            "tolerance": _validate.positive(p + "tolerance", self.tolerance),
            "max_iterations": _validate.integer(
                p + "max_iterations", self.max_iterations, minimum=1
            ),
        }
        for name, value in checks.items():
            object.__setattr__(self, name, value)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready mapping of every option (the weights as a nested mapping)."""
        return {
            "weights": self.weights.as_dict(),
            "gradient_tolerance": self.gradient_tolerance,
            "region_margin": self.region_margin,
            "robust_fraction": self.robust_fraction,
            "stiffness_box": self.stiffness_box,
            "box_samples": [list(s) for s in self.box_samples],
            "frequencies": list(self.frequencies),
            "joint": self.joint,
            "penalty": self.penalty,
            "tolerance": self.tolerance,
            "max_iterations": self.max_iterations,
        }

    def regions(self, region: PoleRegion) -> tuple[PoleRegion, PoleRegion]:
        """The nominal design region and the robust region derived from ``region``.

        Raises
        ------
        ParameterError
            The tightened damping ratio reaches 1 (no region left).
        """
        m, f = 1.0 + self.region_margin, self.robust_fraction
        if region.damping_ratio * m >= 1.0:
            raise ParameterError(
                f"region damping_ratio = {region.damping_ratio!r} with region_margin = "
                f"{self.region_margin!r} gives {region.damping_ratio * m!r}; allowed: "
                "damping_ratio * (1 + region_margin) < 1"
            )
        nominal = PoleRegion(
            decay=region.decay * m,
            damping_ratio=region.damping_ratio * m,
            frequency=region.frequency / m,
        )
        robust = PoleRegion(
            decay=region.decay * f,
            damping_ratio=region.damping_ratio * f,
            frequency=region.frequency / f,
        )
        return nominal, robust


# ----------------------------------------------------------------------- results
@dataclass(frozen=True, kw_only=True)
class FeelOptimalStats:
    """What the solves did (IPOPT's own counts and status, our wall times).

    Attributes
    ----------
    sweep_iterations : int
        IPOPT iterations of the continuation sweep, summed over the speeds.
    sweep_failures : int
        Speeds at which IPOPT did not report success in the sweep.
    joint : bool
        Whether the NLP over all speeds was solved.
    iterations : int
        IPOPT iterations of the NLP over all speeds (0 without it).
    return_status : str
        IPOPT's return status of the final solve (the joint NLP, or the last speed of
        the sweep without it).
    success : bool
        IPOPT's success flag of the final solve(s) (every sweep solve without the
        joint NLP).
    setup_time, sweep_time, joint_time, verify_time : float
        Wall times [s]: plant data and warm start, sweep, joint NLP, verification.
    """

    sweep_iterations: int
    sweep_failures: int
    joint: bool
    iterations: int
    return_status: str
    success: bool
    setup_time: float
    sweep_time: float
    joint_time: float
    verify_time: float

    @property
    def total_time(self) -> float:
        """Sum of the wall times [s]."""
        return self.setup_time + self.sweep_time + self.joint_time + self.verify_time

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready mapping of the fields and ``total_time``."""
        return {
            "sweep_iterations": self.sweep_iterations,
            "sweep_failures": self.sweep_failures,
            "joint": self.joint,
            "iterations": self.iterations,
            "return_status": self.return_status,
            "success": self.success,
            "setup_time": self.setup_time,
            "sweep_time": self.sweep_time,
            "joint_time": self.joint_time,
            "verify_time": self.verify_time,
            "total_time": self.total_time,
        }


def _readonly(a: ArrayLike) -> Any:
    out = np.array(a)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, kw_only=True)
class FeelOptimalResult:
    """A feel-optimal schedule on a speed grid, verified by eigenvalues.

    Every array is read-only; ``(N,)`` arrays are per speed.

    Attributes
    ----------
    params : Parameters
        The machine.
    speeds : numpy.ndarray
        ``(N,)`` [m/s].
    states : tuple of str
        ``("beta", "r", "phi_dot", "phi")``, the order of ``K``.
    K : numpy.ndarray
        ``(N, 4)`` gains, **u = −K x** [V per state unit].
    region, design_region, robust_region : PoleRegion
        The region asked for, the tightened one the nominal loop is designed for and
        the one of the stiffness box.
    options : FeelOptimalOptions
        The options used (weights included).
    convention : {"iso", "paper"}
        Rear-steering sign convention of the plant.
    torque_gradient, reference_torque_gradient : numpy.ndarray
        Steady-state hand-wheel torque per g of the closed loop (the study's formula:
        free control under a constant driver torque; negative under the paper's
        convention, the mirror image ``θ → −θ``, ``τ_D → −τ_D``) and of the
        ``fws-column`` [N m/g].
    gradient_error : numpy.ndarray
        ``torque_gradient / (± reference_torque_gradient) − 1`` (relative; the sign
        of the convention).
    nominal_margin : numpy.ndarray
        Smallest signed distance of the nominal closed-loop poles to the boundary of
        ``region`` [1/s] (``>= 0``: inside).
    robust_margin : numpy.ndarray
        The same over the box corners and ``box_samples``, to ``robust_region``.
    dense_margin : numpy.ndarray
        The same over a 5 × 5 grid of the box (checked after the solve, not designed
        for).
    shift : numpy.ndarray
        Region shift the solver needed [1/s] (0 where the constraints are met).
    region_feasible : numpy.ndarray
        ``(N,)`` bool: nominal poles in ``region``, box poles in ``robust_region`` and
        the torque gradient within the tolerance, all verified.
    objective : Mapping of str to float
        The weighted terms at the solution (``torque``, ``acceleration``, ``effort``,
        ``smoothness``) and their ``total``.
    stats : FeelOptimalStats
        Iterations, status and times.
    warm_start : str
        Where the solve started: ``"feel-emulation"`` or ``"given"``.
    """

    params: Parameters
    speeds: FloatArray
    states: tuple[str, ...]
    K: FloatArray
    region: PoleRegion
    design_region: PoleRegion
    robust_region: PoleRegion
    options: FeelOptimalOptions
    convention: Convention
    torque_gradient: FloatArray
    reference_torque_gradient: FloatArray
    gradient_error: FloatArray
    nominal_margin: FloatArray
    robust_margin: FloatArray
    dense_margin: FloatArray
    shift: FloatArray
    region_feasible: BoolArray
    objective: Mapping[str, float]
    stats: FeelOptimalStats
    warm_start: str

    def __post_init__(self) -> None:
        for name in (
            "speeds",
            "K",
            "torque_gradient",
            "reference_torque_gradient",
            "gradient_error",
            "nominal_margin",
            "robust_margin",
            "dense_margin",
            "shift",
            "region_feasible",
        ):
            object.__setattr__(self, name, _readonly(getattr(self, name)))
        object.__setattr__(self, "objective", MappingProxyType(dict(self.objective)))

    def __len__(self) -> int:
        return int(self.speeds.shape[0])

    @property
    def feasible(self) -> bool:
        """True when every speed is ``region_feasible``."""
        return bool(np.all(self.region_feasible))

    @property
    def weights(self) -> FeelOptimalWeights:
        """The objective weights used (``options.weights``)."""
        return self.options.weights


# ----------------------------------------------------------------------- plant data
def _angle_imposed(
    A: FloatArray, e: FloatArray, c_theta: FloatArray, c_out: FloatArray, omega: FloatArray
) -> tuple[ComplexArray, ComplexArray, ComplexArray]:
    """Responses to an imposed hand-wheel angle ``θ(jω)`` (a steering robot).

    Solves ``(jωI − A) X = e T`` with ``c_θ X = 1`` for the states ``X`` and the input
    ``T`` that the angle needs, for every speed and frequency: the ``(n+1)``-square
    system ``[[jωI − A, −e], [c_θ, 0]] [X; T] = [0; 1]`` (Rosenbrock's system matrix),
    which is regular unless ``jω`` is an invariant zero (a pole of the machine with
    the steering held). ``A`` is the loop without feedback; with ``b = κ e`` a gain
    ``K`` changes ``T`` to ``T + κ K X`` and nothing else.

    Returns
    -------
    X : numpy.ndarray
        ``(N, F, n)`` states per unit angle.
    T : numpy.ndarray
        ``(N, F)`` input per unit angle.
    Y : numpy.ndarray
        ``(N, F)`` the output ``c_out X`` per unit angle.
    """
    N, n, _ = A.shape
    F = omega.size
    M = np.zeros((N, F, n + 1, n + 1), dtype=complex)
    M[:, :, :n, :n] = 1j * omega[None, :, None, None] * np.eye(n) - A[:, None]
    M[:, :, :n, n] = -e[:, None, :]
    M[:, :, n, :n] = c_theta[:, None, :]
    rhs = np.zeros((N, F, n + 1, 1), dtype=complex)
    rhs[:, :, n, 0] = 1.0
    try:
        sol: ComplexArray = np.asarray(np.linalg.solve(M, rhs)[..., 0], dtype=np.complex128)
    except np.linalg.LinAlgError:
        sol = np.full((N, F, n + 1), complex(np.nan, 0.0), dtype=np.complex128)
    if not np.all(np.isfinite(sol)):
        raise ParameterError(
            "the angle-imposed response is singular: the machine with the steering held "
            "has a pole on the imaginary axis at some grid speed and frequency; allowed: "
            "speeds and frequencies away from it"
        )
    X: ComplexArray = sol[..., :n]
    T: ComplexArray = sol[..., n]
    Y: ComplexArray = np.einsum("kj,kfj->kf", c_out, X)
    return X, T, Y


def _quadratic_factors(roots: ComplexArray) -> FloatArray:
    """``(b₁, c₁, b₂, c₂)`` with ``Π(s − λᵢ) = (s² + b₁s + c₁)(s² + b₂s + c₂)``.

    ``roots`` has shape ``(..., 4)`` and comes in conjugate pairs (eigenvalues of real
    matrices). Conjugate pairs form one quadratic each; real roots are paired in
    sorted order (the two slowest together), so that two neighbouring real roots can
    meet and become a complex pair inside one quadratic during the solve.
    """
    r = np.asarray(roots, dtype=complex)
    scale = np.max(np.abs(r), axis=-1, keepdims=True)
    tol = 1e-9 * np.where(scale > 0, scale, 1.0)
    upper = r.imag > tol
    n_pairs = upper.sum(axis=-1)
    # upper roots first (by real part), then the real roots in increasing order
    key = np.where(upper, 0.0, np.where(np.abs(r.imag) <= tol, 1.0, 2.0))
    order = np.lexsort((r.real, key), axis=-1)
    s = np.take_along_axis(r, order, axis=-1)
    out = np.empty((*r.shape[:-1], 4))
    for count in (0, 1, 2):
        m = n_pairs == count
        if not m.any():
            continue
        q = s[m]
        quads = []
        for i in range(count):  # a complex pair: its upper root
            quads += [-2.0 * q[:, i].real, np.abs(q[:, i]) ** 2]
        reals = q[:, count : count + 4 - 2 * count].real
        for i in range(0, reals.shape[1], 2):  # neighbouring real roots
            quads += [-(reals[:, i] + reals[:, i + 1]), reals[:, i] * reals[:, i + 1]]
        out[m] = np.stack(quads, axis=-1)
    return out


@dataclass(frozen=True)
class _Plants:
    """The ``sbw`` plant at every speed and stiffness point, and the reference."""

    A: FloatArray  # (N, n, n) nominal
    b: FloatArray  # (N, n) voltage column
    e: FloatArray  # (N, n) torque column
    kappa: FloatArray  # (N,) b = kappa e
    c_a: FloatArray  # (N, n) lateral-acceleration row
    sign: float  # +1 (iso), -1 (paper: the mirror image θ → −θ, τ_D → −τ_D)
    dF: FloatArray  # (N, n, n) C_F dA/dC_F
    dR: FloatArray  # (N, n, n) C_R dA/dC_R
    ref_A: FloatArray
    ref_e: FloatArray
    ref_c_a: FloatArray
    states: tuple[str, ...]


def _plants(params: Parameters, v: FloatArray, convention: str) -> _Plants:
    plant = linearize_sweep("sbw", v, params, convention=convention)
    A = np.array(plant.A)
    b = np.array(plant.B[:, :, plant.inputs.index("u")])
    e = np.array(plant.B[:, :, plant.inputs.index("tau_D")])
    j = plant.states.index("phi_dot")
    kappa = b[:, j] / e[:, j]
    if not np.allclose(b, kappa[:, None] * e, rtol=1e-12, atol=0.0):
        raise ParameterError(
            "feel-optimal needs the voltage and the driver torque to act on the same "
            "row (b parallel to e); this plant does not have that structure"
        )
    a_y = plant.outputs.index("a_y")
    if np.any(plant.D[:, a_y, :] != 0.0):
        raise RuntimeError("internal error: the sbw lateral acceleration has a feedthrough")
    # A is affine in C_F and C_R: A(C) − A(C/2) = (C/2) dA/dC
    dF = 2.0 * (
        A - linearize_sweep("sbw", v, params.replace(C_F=params.C_F / 2), convention=convention).A
    )
    dR = 2.0 * (
        A - linearize_sweep("sbw", v, params.replace(C_R=params.C_R / 2), convention=convention).A
    )
    ref = linearize_sweep("fws-column", v, params, convention=convention)
    return _Plants(
        A=A,
        b=b,
        e=e,
        kappa=kappa,
        c_a=np.array(plant.C[:, a_y, :]),
        sign=-rear_steer_sign(convention),
        dF=dF,
        dR=dR,
        ref_A=np.array(ref.A),
        ref_e=np.array(ref.B[:, :, ref.inputs.index("tau_D")]),
        ref_c_a=np.array(ref.C[:, ref.outputs.index("a_y"), :]),
        states=plant.states,
    )


def _box_points(options: FeelOptimalOptions) -> FloatArray:
    """``(M, 2)`` directions ``(s_F, s_R)``: nominal, corners, samples."""
    pts = [(0.0, 0.0), *_CORNERS, *options.box_samples]
    return np.array(pts, dtype=float)


def _box_matrices(pl: _Plants, points: FloatArray, delta: float) -> FloatArray:
    """``(N, M, n, n)`` plant matrices at the box points (the gain not applied)."""
    sF, sR = points[:, 0], points[:, 1]
    return (
        pl.A[:, None]
        + delta * sF[None, :, None, None] * pl.dF[:, None]
        + delta * sR[None, :, None, None] * pl.dR[:, None]
    )


# ----------------------------------------------------------------------- feel terms
@dataclass(frozen=True)
class _Feel:
    """Per-speed quadratic forms ``Kt' H Kt + 2 g' Kt + c`` of each feel term."""

    H: FloatArray  # (3, N, 4, 4) terms: torque, acceleration, effort
    g: FloatArray  # (3, N, 4)
    c: FloatArray  # (3, N)
    tg0: FloatArray  # (N,) relative gradient error at K = 0
    tgK: FloatArray  # (N, 4) its gradient in Kt
    ref_gradient: FloatArray  # (N,) [N m/g]
    gain_scale: FloatArray  # (4,) K = gain_scale * Kt


def _feel_terms(params: Parameters, pl: _Plants, options: FeelOptimalOptions) -> _Feel:
    N, n = pl.b.shape
    omega = 2.0 * np.pi * np.array([0.0, *options.frequencies])
    c_theta = np.zeros((N, n))
    c_theta[:, pl.states.index("phi")] = 1.0 / params.i_H
    # under the paper's convention the same machine is mirrored (θ → −θ, τ_D → −τ_D):
    # its a_y per angle has the opposite sign, and the torque per a_y with it
    X, T0, G = _angle_imposed(pl.A, pl.e, c_theta, pl.sign * pl.c_a, omega)
    c_ref = np.zeros((N, n))
    c_ref[:, 3] = 1.0  # fws-column state theta
    _, Tr, Gr = _angle_imposed(pl.ref_A, pl.ref_e, c_ref, pl.ref_c_a, omega)
    if np.any(np.abs(G[:, 0]) == 0.0) or np.any(np.abs(Gr[:, 0]) == 0.0):
        raise ParameterError("the steady-state lateral acceleration per angle is 0 at some speed")
    Qb, _ = bryson_weights(pl.states, params=params)
    x_max = 1.0 / np.sqrt(np.diag(Qb))
    scale = params.U_max / x_max  # K = scale * Kt
    ref_gradient = GRAVITY * (Tr[:, 0] / Gr[:, 0]).real
    tg0 = GRAVITY * (T0[:, 0] / G[:, 0]).real / ref_gradient - 1.0
    tgK = GRAVITY * (pl.kappa[:, None] * X[:, 0, :] * scale / G[:, 0, None]).real
    tgK = tgK / ref_gradient[:, None]
    Xs, T0s, Gs, Trs, Grs = X[:, 1:], T0[:, 1:], G[:, 1:], Tr[:, 1:], Gr[:, 1:]
    MX = pl.kappa[:, None, None] * Xs * scale  # T = T0 + MX Kt
    TA = Trs / Grs
    nT = np.sum(np.abs(Trs) ** 2, axis=1)
    nA = np.sum(np.abs(TA) ** 2, axis=1)
    residuals = (
        (T0s - Trs, MX, nT),
        (T0s / Gs - TA, MX / Gs[:, :, None], nA),
        (np.zeros_like(T0s), -Xs * scale, params.U_max**2 * nT),
    )
    Hs, gs, cs = [], [], []
    for a0, M0, norm in residuals:
        s = 1.0 / np.sqrt(norm)
        a = a0 * s[:, None]
        M = M0 * s[:, None, None]
        ar = np.concatenate([a.real, a.imag], axis=1)
        Mr = np.concatenate([M.real, M.imag], axis=1)
        Hs.append(np.einsum("kri,krj->kij", Mr, Mr))
        gs.append(np.einsum("kri,kr->ki", Mr, ar))
        cs.append(np.einsum("kr,kr->k", ar, ar))
    return _Feel(
        H=np.array(Hs),
        g=np.array(gs),
        c=np.array(cs),
        tg0=tg0,
        tgK=tgK,
        ref_gradient=ref_gradient,
        gain_scale=scale,
    )


def _speed_weights(v: FloatArray) -> FloatArray:
    """Trapezoidal weights of the speed average, summing to 1 (1 for one speed)."""
    if v.size == 1:
        return np.ones(1)
    w = np.empty(v.size)
    w[0] = (v[1] - v[0]) / 2
    w[-1] = (v[-1] - v[-2]) / 2
    w[1:-1] = (v[2:] - v[:-2]) / 2
    out: FloatArray = w / w.sum()
    return out


# ----------------------------------------------------------------------- the NLP
@dataclass(frozen=True)
class _Layout:
    """Sizes of one speed's variables and parameters (see :func:`_stage_functions`)."""

    n_poly: int
    disk: bool

    @property
    def n_z(self) -> int:
        return _NK + 1 + 4 * self.n_poly

    @property
    def n_p(self) -> int:
        # H, g, c, rho, tg ; per polynomial: p0 (4), N (16), row scale (4), alpha,
        # zeta, omega, sector scales (2), disk scales (6)
        return 16 + 4 + 1 + 1 + 5 + self.n_poly * (4 + 16 + 4 + 3 + 2 + 6)

    @property
    def n_eq(self) -> int:
        return 4 * self.n_poly

    @property
    def n_in(self) -> int:
        return 1 + self.n_poly * 2 * (1 + (3 if self.disk else 0))

    @property
    def n_g(self) -> int:
        return self.n_eq + self.n_in


@lru_cache(maxsize=4)
def _stage_functions(
    layout: _Layout,
) -> tuple[ca.Function, ca.Function, ca.Function, ca.Function, ca.Function]:
    """One speed's objective and constraints and their derivatives (SX).

    Variables ``z = [Kt (4), t, (β₁, γ₁, β₂, γ₂) per polynomial]``, all normalised:
    ``Kt`` Bryson-scaled gains, ``t`` the region shift and the shifted quadratic
    coefficients in units of the speed's frequency scale ``ω₀`` (``ŝ = s / ω₀``).
    Quadratic ``i`` of a polynomial is ``ŝ² + b ŝ + c`` in the shifted variable
    ``μ = ŝ − t``, with ``b = β + 2α``, ``c = γ + αβ + α²`` (so ``β, γ >= 0`` is the
    decay condition) and ``b² − 4ζ²c >= 0`` the sector. Constraints: the equalities
    ``(coef(Kt) − prod) / scale`` first, then the torque-gradient row, then the
    sector rows and (with a frequency limit) three disk rows per quadratic.
    """
    z = ca.SX.sym("z", layout.n_z)
    p = ca.SX.sym("p", layout.n_p)
    pos = [0]

    def take(n: int) -> ca.SX:
        out = p[pos[0] : pos[0] + n]
        pos[0] += n
        return out

    Kt = z[:_NK]
    t = z[_NK]
    H = ca.reshape(take(16), 4, 4)
    g = take(4)
    c = take(1)
    rho = take(1)
    tg = take(5)
    f = ca.dot(Kt, ca.mtimes(H, Kt)) + 2 * ca.dot(g, Kt) + c + rho * t
    eqs, ineqs = [], [tg[0] + ca.dot(tg[1:], Kt)]
    for j in range(layout.n_poly):
        p0 = take(4)
        Nj = ca.reshape(take(16), 4, 4)  # coefficient x gain
        row = take(4)
        alpha, zeta, omega = take(1), take(1), take(1)
        hs = take(2)
        ds = take(6)
        q = z[_NK + 1 + 4 * j : _NK + 5 + 4 * j]
        quads = []
        for i in range(2):
            beta, gamma = q[2 * i], q[2 * i + 1]
            bm = beta + 2 * alpha
            cm = gamma + alpha * beta + alpha**2
            quads.append((bm, cm, bm - 2 * t, cm - bm * t + t**2))
        (_, _, b1, c1), (_, _, b2, c2) = quads
        prod = ca.vertcat(c1 * c2, b1 * c2 + b2 * c1, c1 + c2 + b1 * b2, b1 + b2)
        eqs.append((p0 + ca.mtimes(Nj, Kt) - prod) / row)
        for i, (bm, cm, _, _) in enumerate(quads):
            ineqs.append((bm**2 - 4 * zeta**2 * cm) / hs[i])
            if layout.disk:
                ineqs.append((omega**2 - cm) / ds[3 * i])
                ineqs.append((2 * omega - bm) / ds[3 * i + 1])
                ineqs.append((omega**2 - bm * omega + cm) / ds[3 * i + 2])
    gg = ca.vertcat(*eqs, *ineqs)
    lam_f = ca.SX.sym("lam_f")
    lam_g = ca.SX.sym("lam_g", gg.numel())
    hess = ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, gg), z)[0])
    # the objective and the constraints apart: IPOPT evaluates them separately, and a
    # mapped call computes every output of its function
    return (
        ca.Function("feel_stage_f", [z, p], [f]),
        ca.Function("feel_stage_g", [z, p], [gg]),
        ca.Function("feel_stage_grad", [z, p], [f, ca.gradient(f, z)]),
        ca.Function("feel_stage_jac", [z, p], [gg, ca.jacobian(gg, z)]),
        ca.Function("feel_stage_hess", [z, p, lam_f, lam_g], [hess]),
    )


def _ipopt_options(tolerance: float, max_iterations: int, warm: bool) -> dict[str, Any]:
    """Quiet IPOPT; from a primal-dual warm start a small barrier and bound push."""
    opts: dict[str, Any] = {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.tol": tolerance,
        "ipopt.max_iter": max_iterations,
    }
    if warm:
        opts.update(
            {
                "ipopt.warm_start_init_point": "yes",
                "ipopt.mu_init": 1e-5,
                "ipopt.bound_push": 1e-8,
                "ipopt.bound_frac": 1e-8,
                "ipopt.warm_start_bound_push": 1e-8,
                "ipopt.warm_start_bound_frac": 1e-8,
                "ipopt.warm_start_mult_bound_push": 1e-8,
            }
        )
    return opts


@lru_cache(maxsize=16)
def _solver(
    counts: tuple[int, ...], disk: bool, warm: bool, tolerance: float, max_iterations: int
) -> ca.Function:
    """IPOPT over ``len(counts)`` speeds, speed ``k`` with ``counts[k]`` plant polynomials.

    The speeds with the same count form a group whose per-speed functions are mapped
    together; the variables, parameters and constraints are stored group after group
    (ascending count, speeds in increasing order within a group). The parameters end
    with the ``N − 1`` smoothness weights of the gaps in speed order. Cached: the plant
    data are parameters, only this structure is built.
    """
    N = len(counts)
    groups = _groups(counts)
    layouts = {m: _Layout(n_poly=m, disk=disk) for m, _ in groups}
    nx = sum(layouts[m].n_z * len(ks) for m, ks in groups)
    npar = sum(layouts[m].n_p * len(ks) for m, ks in groups)
    ngt = sum(layouts[m].n_g * len(ks) for m, ks in groups)
    x = ca.MX.sym("x", nx)
    pv = ca.MX.sym("p", npar + N - 1)
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", ngt)
    fs, gs, grs, Js, Hs, Ks = [], [], [], [], [], []
    ox = op = og = 0
    for m, ks in groups:
        lay, n = layouts[m], len(ks)
        f_fn, g_fn, grad, jac, hess = _stage_functions(lay)
        Z = ca.reshape(x[ox : ox + lay.n_z * n], lay.n_z, n)
        Pm = ca.reshape(pv[op : op + lay.n_p * n], lay.n_p, n)
        Lg = ca.reshape(lam_g[og : og + lay.n_g * n], lay.n_g, n)
        fs.append(ca.sum2(f_fn.map(n)(Z, Pm)))
        gs.append(ca.vec(g_fn.map(n)(Z, Pm)))
        grs.append(grad.map(n)(Z, Pm)[1])
        Js.append(ca.sparsity_cast(jac.map(n)(Z, Pm)[1], ca.diagcat(*([jac.sparsity_out(1)] * n))))
        Hm = hess.map(n, [False, False, True, False], [False])(Z, Pm, lam_f, Lg)
        Hs.append(ca.sparsity_cast(Hm, ca.diagcat(*([hess.sparsity_out(0)] * n))))
        Ks.append(Z[:_NK, :])
        ox += lay.n_z * n
        op += lay.n_p * n
        og += lay.n_g * n
    f = sum(fs[1:], fs[0])
    Hl = ca.diagcat(*Hs)
    if N > 1:
        # the smoothness, in speed order: where each speed's gains are in x
        pos = np.empty(N, dtype=int)  # column of speed k in horzcat(Ks)
        start = np.empty(N, dtype=int)  # index in x of speed k's first gain
        col = base = 0
        for m, ks in groups:
            nz = layouts[m].n_z
            for i, k in enumerate(ks):
                pos[k] = col + i
                start[k] = base + i * nz
            col += len(ks)
            base += nz * len(ks)
        Kall = ca.horzcat(*Ks)
        Kt = Kall[:, pos.tolist()]
        ws = pv[npar:]
        dK = Kt[:, 1:] - Kt[:, :-1]
        f = f + ca.sum2(ws.T * ca.sum1(dK**2))
        wd = ca.repmat(ws.T, _NK, 1) * dK
        zero = ca.MX.zeros(_NK, 1)
        gK = 2 * (ca.horzcat(zero, wd) - ca.horzcat(wd, zero))  # speed order
        inv = np.argsort(pos)  # speed of each column of Kall
        gK_all = gK[:, inv.tolist()]
        col = 0
        for gi, (m, ks) in enumerate(groups):
            nz = layouts[m].n_z
            grs[gi] = grs[gi] + ca.vertcat(
                gK_all[:, col : col + len(ks)], ca.MX.zeros(nz - _NK, len(ks))
            )
            col += len(ks)
        wpad = ca.vertcat(0, ws, 0)
        dvals = 2 * (wpad[:-1] + wpad[1:])  # (N,) speed order
        rows, cols, vals = [], [], []
        for k in range(N):
            for i in range(_NK):
                rows.append(int(start[k] + i))
                cols.append(int(start[k] + i))
                vals.append(dvals[k])
        for k in range(N - 1):
            for i in range(_NK):
                a, b = int(start[k] + i), int(start[k + 1] + i)
                rows.append(min(a, b))
                cols.append(max(a, b))
                vals.append(-2 * ws[k])
        order = np.lexsort((np.array(rows), np.array(cols)))  # column-major, as CasADi
        sp = ca.Sparsity.triplet(nx, nx, [rows[i] for i in order], [cols[i] for i in order])
        Hl = Hl + lam_f * ca.MX(sp, ca.vertcat(*[vals[i] for i in order]))
    g = ca.vertcat(*gs)
    gr = ca.vertcat(*[ca.vec(x_) for x_ in grs])
    J = ca.diagcat(*Js)
    opts = _ipopt_options(tolerance, max_iterations, warm)
    opts["grad_f"] = ca.Function("nlp_grad_f", [x, pv], [f, gr], ["x", "p"], ["f", "grad_f_x"])
    opts["jac_g"] = ca.Function("nlp_jac_g", [x, pv], [g, J], ["x", "p"], ["g", "jac_g_x"])
    opts["hess_lag"] = ca.Function(
        "nlp_hess_l",
        [x, pv, lam_f, lam_g],
        [Hl],
        ["x", "p", "lam_f", "lam_g"],
        ["triu_hess_gamma_x_x"],
    )
    return ca.nlpsol("feel_optimal", "ipopt", {"x": x, "p": pv, "f": f, "g": g}, opts)


def _groups(counts: tuple[int, ...]) -> list[tuple[int, list[int]]]:
    """``(count, speeds)`` per distinct count, ascending; speeds in increasing order."""
    return [(m, [k for k, c in enumerate(counts) if c == m]) for m in sorted(set(counts))]


class _Buffered:
    """Repeated evaluations of one nlpsol through :meth:`casadi.Function.buffer`.

    Numpy arrays are bound once (no ``DM`` conversion, which would swallow a
    ``KeyboardInterrupt``) and overwritten in place for each solve.
    """

    def __init__(self, fn: ca.Function) -> None:
        self.fn = fn
        buffer: Any = fn.buffer()  # the casadi stubs do not match the Python API
        self.buf, self._eval = buffer
        self.args = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self.res = [np.zeros(fn.nnz_out(j)) for j in range(fn.n_out())]
        for i, a in enumerate(self.args):
            self.buf.set_arg(i, memoryview(a))  # type: ignore[arg-type]  # ndarray is a buffer
        for j, r in enumerate(self.res):
            self.buf.set_res(j, memoryview(r))  # type: ignore[arg-type]  # ndarray is a buffer
        self.names = {name: i for i, name in enumerate(fn.name_in())}
        self.outs = {name: j for j, name in enumerate(fn.name_out())}

    def __call__(self, **kwargs: FloatArray) -> tuple[dict[str, FloatArray], dict[str, Any]]:
        for name, value in kwargs.items():
            self.args[self.names[name]][:] = value
        self._eval()
        out = {name: self.res[j].copy() for name, j in self.outs.items()}
        return out, dict(self.buf.stats())


# ----------------------------------------------------------------------- data
@dataclass
class _NlpData:
    """Numeric parameters, bounds and normalisation of every speed."""

    layout: _Layout
    speeds: FloatArray
    P: FloatArray  # (N, n_p)
    w0: FloatArray  # (N,) frequency scale [1/s]
    alpha: FloatArray  # (N, M) decay per polynomial [1/s]
    zeta: FloatArray  # (N, M)
    omega: FloatArray  # (N, M) [1/s], inf without a limit
    smooth: FloatArray  # (N-1,) smoothness weights of the gap k, k+1
    lbx: FloatArray
    ubx: FloatArray
    lbg: FloatArray
    ubg: FloatArray


def _regions_per_poly(
    design: PoleRegion, robust: PoleRegion, M: int, N: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    alpha = np.full((N, M), robust.decay)
    zeta = np.full((N, M), robust.damping_ratio)
    omega = np.full((N, M), robust.frequency)
    alpha[:, 0], zeta[:, 0], omega[:, 0] = design.decay, design.damping_ratio, design.frequency
    return alpha, zeta, omega


def _shift_needed(ev: ComplexArray, alpha: FloatArray, zeta: FloatArray) -> FloatArray:
    """Smallest shift ``t >= 0`` per speed with every ``λ − t`` in its decay and sector
    region (1 % inside), by bisection; ``ev`` ``(N, M, 4)``, the limits ``(N, M)``.

    A frequency limit is left out: shifting the region to the right does not relax it.
    """

    def inside(t: FloatArray) -> BoolArray:
        mu = ev - t[:, None, None]
        a, z = alpha[..., None] * 1.01, zeta[..., None] * 1.01
        ok = (mu.real <= -a) & (-mu.real >= z * np.abs(mu)) & (mu.real < 0)
        out: BoolArray = np.all(ok, axis=(1, 2))
        return out

    N = ev.shape[0]
    todo = ~inside(np.zeros(N))
    if not todo.any():
        return np.zeros(N)
    lo = np.zeros(N)
    hi = np.maximum(np.abs(ev).max(axis=(1, 2)), 1.0) * 4.0 + 4.0 * alpha.max(axis=1)
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        ok = inside(mid)
        hi = np.where(todo & ok, mid, hi)
        lo = np.where(todo & ~ok, mid, lo)
    return np.where(todo, hi, 0.0)


def _initial_point(
    mats: FloatArray, pl: _Plants, K: FloatArray, d: _NlpData, feel: _Feel
) -> FloatArray:
    """The NLP variables ``(N, n_z)`` of gains ``K`` ``(N, 4)``: poles of every box
    plant, the shift that puts them in their regions, the shifted factors."""
    ev = np.linalg.eigvals(mats - pl.b[:, None, :, None] * K[:, None, None, :])
    return _variables_from_poles(np.asarray(ev, dtype=complex), K, d, feel)


def _variables_from_poles(ev: ComplexArray, K: FloatArray, d: _NlpData, feel: _Feel) -> FloatArray:
    t = _shift_needed(ev, d.alpha, d.zeta)
    w0 = d.w0[:, None]
    F = _quadratic_factors(ev - t[:, None, None])  # (N, M, 4) in 1/s units
    b1, c1, b2, c2 = F[..., 0] / w0, F[..., 1] / w0**2, F[..., 2] / w0, F[..., 3] / w0**2
    a = d.alpha / w0
    q = np.stack([b1 - 2 * a, c1 - a * b1 + a**2, b2 - 2 * a, c2 - a * b2 + a**2], axis=-1)
    N = K.shape[0]
    return np.concatenate([K / feel.gain_scale, (t / d.w0)[:, None], q.reshape(N, -1)], axis=1)


def _nlp_data(
    mats: FloatArray,
    pl: _Plants,
    feel: _Feel,
    v: FloatArray,
    K_warm: FloatArray,
    design: PoleRegion,
    robust: PoleRegion,
    options: FeelOptimalOptions,
) -> _NlpData:
    N, M = mats.shape[:2]
    disk = math.isfinite(design.frequency)
    layout = _Layout(n_poly=M, disk=disk)
    # characteristic polynomials det(sI − A_j + b K) = p0 + Σ_i K_i X_i (exact: rank one)
    p0 = np.empty((N, M, 5))
    Ncoef = np.empty((N, M, 4, 4))  # [k, j, gain, coefficient]
    for j in range(M):
        pp, X = adjugate_charpoly(mats[:, j], pl.b)
        p0[:, j] = pp
        Ncoef[:, j] = X * feel.gain_scale[None, :, None]
    ev = np.linalg.eigvals(mats[:, 0] - pl.b[:, :, None] * K_warm[:, None, :])
    mag = np.abs(ev)
    mag = np.maximum(mag, 1e-3 * mag.max(axis=1, keepdims=True))
    w0 = np.exp(np.mean(np.log(np.maximum(mag, 1e-300)), axis=1))  # geometric mean
    alpha, zeta, omega = _regions_per_poly(design, robust, M, N)
    # normalised coefficients: coefficient of s^k divided by w0^(4 − k)
    powers = np.stack([w0**4, w0**3, w0**2, w0], axis=1)
    p0n = p0[:, :, :4] / powers[:, None, :]
    Nn = Ncoef / powers[:, None, None, :]
    # row scales from the warm start's factors (and the polynomial itself)
    ev_all = np.linalg.eigvals(mats - pl.b[:, None, :, None] * K_warm[:, None, None, :])
    F = _quadratic_factors(np.asarray(ev_all, dtype=complex))
    b1, c1, b2, c2 = (
        F[..., 0] / w0[:, None],
        F[..., 1] / w0[:, None] ** 2,
        F[..., 2] / w0[:, None],
        F[..., 3] / w0[:, None] ** 2,
    )
    terms = np.stack(
        [
            np.abs(c1 * c2),
            np.abs(b1 * c2) + np.abs(b2 * c1),
            np.abs(c1) + np.abs(c2) + np.abs(b1 * b2),
            np.abs(b1) + np.abs(b2),
        ],
        axis=-1,
    )
    row = np.maximum(np.maximum(terms, np.abs(p0n)), 1e-12)
    an, wn = alpha / w0[:, None], np.where(np.isfinite(omega), omega / w0[:, None], 1.0)
    hs = np.stack([b1**2 + 4 * zeta**2 * np.abs(c1), b2**2 + 4 * zeta**2 * np.abs(c2)], -1)
    hs = np.maximum(hs, 1e-12)
    ds = np.stack(
        [
            wn**2 + np.abs(c1),
            2 * wn + np.abs(b1),
            wn**2 + wn * np.abs(b1) + np.abs(c1),
            wn**2 + np.abs(c2),
            2 * wn + np.abs(b2),
            wn**2 + wn * np.abs(b2) + np.abs(c2),
        ],
        -1,
    )
    wts = options.weights
    sw = _speed_weights(v)
    wvec = np.array([wts.torque, wts.acceleration, wts.effort])
    H = np.einsum("t,tkij->kij", wvec, feel.H) * sw[:, None, None]
    g = np.einsum("t,tki->ki", wvec, feel.g) * sw[:, None]
    c = np.einsum("t,tk->k", wvec, feel.c) * sw
    rho = options.penalty * sw * w0  # per normalised shift (t / w0)
    parts: list[FloatArray] = [
        H.transpose(0, 2, 1).reshape(N, 16),
        g,
        c[:, None],
        rho[:, None],
        np.concatenate([feel.tg0[:, None], feel.tgK], axis=1),
    ]
    for j in range(M):
        parts += [
            p0n[:, j],
            Nn[:, j].reshape(N, 16),  # column-major (coefficient, gain) = [gain, coef] C order
            row[:, j],
            an[:, j : j + 1],
            zeta[:, j : j + 1],
            wn[:, j : j + 1],
            hs[:, j],
            ds[:, j],
        ]
    P = np.concatenate(parts, axis=1)
    if P.shape[1] != layout.n_p:
        raise RuntimeError(f"internal error: {P.shape[1]} parameters for {layout.n_p}")
    span = float(v[-1] - v[0])
    smooth = wts.smoothness * span / np.diff(v) if N > 1 else np.zeros(0)
    lbx = np.r_[np.full(_NK, -np.inf), 0.0, np.full(4 * M, _EPS)]
    ubx = np.full(layout.n_z, np.inf)
    tol = options.gradient_tolerance
    n_sec = layout.n_in - 1
    lbg = np.r_[np.zeros(layout.n_eq), -tol, np.full(n_sec, _EPS)]
    ubg = np.r_[np.zeros(layout.n_eq), tol, np.full(n_sec, np.inf)]
    return _NlpData(
        layout=layout,
        speeds=v,
        P=P,
        w0=w0,
        alpha=alpha,
        zeta=zeta,
        omega=omega,
        smooth=smooth,
        lbx=lbx,
        ubx=ubx,
        lbg=lbg,
        ubg=ubg,
    )


def _proximal(P: FloatArray, K_prev: FloatArray, weight: float) -> FloatArray:
    """One speed's parameters with ``weight |Kt − Kt_prev|²`` added to its quadratic."""
    out = P.copy()
    out[:16] += (weight * np.eye(4)).ravel()
    out[16:20] -= weight * K_prev
    out[20] += weight * float(K_prev @ K_prev)
    return out


# ----------------------------------------------------------------------- solves
@dataclass
class _Solution:
    Z: FloatArray  # (N, n_z)
    iterations: int
    failures: int
    status: str
    success: bool
    lam_g: FloatArray
    lam_x: FloatArray


def _sweep(
    d: _NlpData,
    Z0: FloatArray,
    options: FeelOptimalOptions,
    mats: FloatArray,
    pl: _Plants,
    feel: _Feel,
) -> _Solution:
    """Continuation in speed: one small NLP per speed, each from the previous one."""
    N = Z0.shape[0]
    one = ((d.layout.n_poly,), d.layout.disk)
    cold = _Buffered(_solver(*one, False, options.tolerance, options.max_iterations))
    warm = _Buffered(_solver(*one, True, options.tolerance, options.max_iterations))
    ng, nz = d.layout.n_g, d.layout.n_z
    Z = np.empty((N, nz))
    LG = np.empty((N, ng))
    LX = np.empty((N, nz))
    iters = failures = 0
    status, success = "", True
    common = {"lbx": d.lbx, "ubx": d.ubx, "lbg": d.lbg, "ubg": d.ubg}
    for k in range(N):
        if k == 0:
            out, st = cold(x0=Z0[0], p=d.P[0], lam_x0=np.zeros(nz), lam_g0=np.zeros(ng), **common)
        else:
            Kp = Z[k - 1, :_NK]
            # predictor: the gains extrapolated linearly from the last two speeds
            Kx = Kp
            if k >= 2:
                h = (d.speeds[k] - d.speeds[k - 1]) / (d.speeds[k - 1] - d.speeds[k - 2])
                Kx = Kp + h * (Kp - Z[k - 2, :_NK])
            x0 = _variables_from_poles(
                np.linalg.eigvals(
                    mats[k] - pl.b[k][None, :, None] * (Kx * feel.gain_scale)[None, None, :]
                )[None],
                (Kx * feel.gain_scale)[None],
                _row(d, k),
                feel,
            )[0]
            out, st = warm(
                x0=x0,
                p=_proximal(d.P[k], Kp, float(d.smooth[k - 1])),
                lam_x0=LX[k - 1],
                lam_g0=LG[k - 1],
                **common,
            )
        Z[k] = out["x"]
        LG[k] = out["lam_g"]
        LX[k] = out["lam_x"]
        iters += int(st["iter_count"])
        status, ok = str(st["return_status"]), bool(st["success"])
        failures += 0 if ok else 1
        success &= ok
    return _Solution(
        Z=Z, iterations=iters, failures=failures, status=status, success=success, lam_g=LG, lam_x=LX
    )


def _row(d: _NlpData, k: int) -> _NlpData:
    """The data of speed ``k`` alone (for the per-speed initial point)."""
    return _NlpData(
        layout=d.layout,
        speeds=d.speeds[k : k + 1],
        P=d.P[k : k + 1],
        w0=d.w0[k : k + 1],
        alpha=d.alpha[k : k + 1],
        zeta=d.zeta[k : k + 1],
        omega=d.omega[k : k + 1],
        smooth=np.zeros(0),
        lbx=d.lbx,
        ubx=d.ubx,
        lbg=d.lbg,
        ubg=d.ubg,
    )


def _subset(layout: _Layout, sel: list[int]) -> tuple[list[int], list[int], list[int]]:
    """Indices of the variables, parameters and constraints of the polynomials ``sel``
    (in order, the nominal ``0`` first) within one speed's full ``layout``."""
    M = layout.n_poly
    per = (layout.n_in - 1) // M  # inequalities per polynomial
    z = list(range(_NK + 1)) + [_NK + 1 + 4 * j + i for j in sel for i in range(4)]
    p = list(range(_N_SCALED + 5)) + [
        _N_SCALED + 5 + _P_POLY * j + i for j in sel for i in range(_P_POLY)
    ]
    g = [4 * j + i for j in sel for i in range(4)] + [4 * M]
    g += [4 * M + 1 + per * j + i for j in sel for i in range(per)]
    return z, p, g


def _joint(
    d: _NlpData,
    Z0: FloatArray,
    options: FeelOptimalOptions,
    lam: tuple[FloatArray, FloatArray] | None,
    sel: list[list[int]] | None = None,
) -> _Solution:
    """The NLP over all speeds with the polynomials ``sel[k]`` at speed ``k`` (all by
    default), from ``Z0`` (with multipliers when given).

    Returns the full per-speed variables: the polynomials left out keep their values
    from ``Z0`` (and zero multipliers).
    """
    N = Z0.shape[0]
    M = d.layout.n_poly
    sel = [list(range(M))] * N if sel is None else sel
    counts = tuple(len(s_) for s_ in sel)
    S = _Buffered(
        _solver(counts, d.layout.disk, lam is not None, options.tolerance, options.max_iterations)
    )
    idx = [_subset(d.layout, s_) for s_ in sel]
    order = [k for _, ks in _groups(counts) for k in ks]
    LG = np.zeros((N, d.layout.n_g)) if lam is None else lam[0]
    LX = np.zeros((N, d.layout.n_z)) if lam is None else lam[1]

    def gather(rows: FloatArray, which: int) -> FloatArray:
        return np.concatenate([rows[k][idx[k][which]] for k in order])

    def gather_one(row: FloatArray, which: int) -> FloatArray:
        return np.concatenate([row[idx[k][which]] for k in order])

    out, st = S(
        x0=gather(Z0, 0),
        p=np.r_[gather(d.P, 1), d.smooth],
        lbx=gather_one(d.lbx, 0),
        ubx=gather_one(d.ubx, 0),
        lbg=gather_one(d.lbg, 2),
        ubg=gather_one(d.ubg, 2),
        lam_x0=gather(LX, 0),
        lam_g0=gather(LG, 2),
    )
    Z = Z0.copy()
    lam_x = np.zeros((N, d.layout.n_z))
    lam_g = np.zeros((N, d.layout.n_g))
    ox = og = 0
    for k in order:
        zi, _, gi = idx[k]
        Z[k, zi] = out["x"][ox : ox + len(zi)]
        lam_x[k, zi] = out["lam_x"][ox : ox + len(zi)]
        lam_g[k, gi] = out["lam_g"][og : og + len(gi)]
        ox += len(zi)
        og += len(gi)
    ok = bool(st["success"])
    return _Solution(
        Z=Z,
        iterations=int(st["iter_count"]),
        failures=0 if ok else 1,
        status=str(st["return_status"]),
        success=ok,
        lam_g=lam_g,
        lam_x=lam_x,
    )


def _box_margins(
    mats: FloatArray, pl: _Plants, K: FloatArray, d: _NlpData
) -> tuple[FloatArray, ComplexArray]:
    """Signed distance [1/s] of every polynomial's poles to its own region, ``(N, M)``,
    and the poles ``(N, M, 4)``."""
    ev = np.asarray(
        np.linalg.eigvals(mats - pl.b[:, None, :, None] * K[:, None, None, :]), dtype=complex
    )
    margin = np.empty(d.alpha.shape)
    for j in range(d.alpha.shape[1]):
        a, z, w = d.alpha[0, j], d.zeta[0, j], d.omega[0, j]
        region = PoleRegion(decay=a, damping_ratio=z, frequency=w)
        margin[:, j] = region.distances(ev[:, j]).min(axis=1)
    return margin, ev


def _joint_active(
    d: _NlpData,
    Z0: FloatArray,
    options: FeelOptimalOptions,
    lam: tuple[FloatArray, FloatArray] | None,
    mats: FloatArray,
    pl: _Plants,
    feel: _Feel,
) -> _Solution:
    """The NLP over all speeds with an active set of box points per speed.

    Each speed starts with the nominal polynomial and the box points closer than
    :func:`_active_margin` to their region at ``Z0``; after each solve the box points
    that came within a quarter of it are added and the NLP is solved again from the
    last solution, until none is added (at most :data:`ACTIVE_ROUNDS` rounds; then every
    point of the speeds still adding one). The left-out points are far inside their
    region, so the result is the NLP's with every point, at a fraction of the cost:
    the joint KKT system factorises in blocks of about a third of the size.
    """
    N, M = Z0.shape[0], d.layout.n_poly
    tau = _active_margin(d)
    margin, _ = _box_margins(mats, pl, Z0[:, :_NK] * feel.gain_scale, d)
    sel = [[0] + [j for j in range(1, M) if margin[k, j] < tau] for k in range(N)]
    for k in range(N):
        if len(sel[k]) == 1 and M > 1:
            sel[k].append(1 + int(np.argmin(margin[k, 1:])))
    iterations, Z, lam_now = 0, Z0, lam
    sol: _Solution | None = None
    for rounds in range(ACTIVE_ROUNDS + 1):
        sol = _joint(d, Z, options, lam_now, sel)
        iterations += sol.iterations
        K = sol.Z[:, :_NK] * feel.gain_scale
        margin, ev = _box_margins(mats, pl, K, d)
        grown = []
        for k in range(N):
            new = [j for j in range(M) if j not in sel[k] and margin[k, j] < 0.25 * tau]
            if new:
                sel[k] = list(range(M)) if rounds >= ACTIVE_ROUNDS - 1 else sorted(sel[k] + new)
                grown.append(k)
        if not grown or rounds == ACTIVE_ROUNDS:
            break
        # restart the grown speeds from the poles at the current gains (consistent
        # factors and shift for every polynomial), the others where they are
        fresh = _variables_from_poles(ev, K, d, feel)
        Z = sol.Z.copy()
        Z[grown] = fresh[grown]
        lam_now = (sol.lam_g, sol.lam_x)
    if sol is None:  # pragma: no cover - the loop runs at least once
        raise RuntimeError("internal error: no joint solve")
    return _Solution(
        Z=sol.Z,
        iterations=iterations,
        failures=sol.failures,
        status=sol.status,
        success=sol.success,
        lam_g=sol.lam_g,
        lam_x=sol.lam_x,
    )


def _active_margin(d: _NlpData) -> float:
    """Box points closer than this to their region [1/s] are in the active set."""
    return max(0.5 * float(d.alpha[:, 1:].max(initial=0.0)), 0.02)


# ----------------------------------------------------------------------- verification
def _static_gradient(A_cl: FloatArray, e: FloatArray, c_a: FloatArray) -> FloatArray:
    """The study's torque gradient ``g / a_y,ss`` of the free loop under a unit torque."""
    ok = np.abs(np.linalg.det(A_cl)) > 1e-300
    x_ss = np.full(e.shape, np.nan)
    if ok.any():
        x_ss[ok] = -np.linalg.solve(A_cl[ok], e[ok][:, :, None])[:, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        out: FloatArray = GRAVITY / np.einsum("kj,kj->k", c_a, x_ss)
    return out


def _objective_terms(
    K: FloatArray, feel: _Feel, v: FloatArray, w: FeelOptimalWeights
) -> dict[str, float]:
    Kt = K / feel.gain_scale
    sw = _speed_weights(v)
    vals = []
    for t in range(3):
        per = (
            np.einsum("ki,kij,kj->k", Kt, feel.H[t], Kt)
            + 2 * np.einsum("ki,ki->k", feel.g[t], Kt)
            + feel.c[t]
        )
        vals.append(float(np.sum(sw * per)))
    smooth = 0.0
    if v.size > 1:
        smooth = float((v[-1] - v[0]) * np.sum(np.diff(Kt, axis=0) ** 2 / np.diff(v)[:, None]))
    out = {
        "torque": w.torque * vals[0],
        "acceleration": w.acceleration * vals[1],
        "effort": w.effort * vals[2],
        "smoothness": w.smoothness * smooth,
    }
    out["total"] = sum(out.values())
    return out


@dataclass(frozen=True)
class _Verification:
    nominal_margin: FloatArray
    robust_margin: FloatArray
    dense_margin: FloatArray
    gradient: FloatArray
    error: FloatArray
    feasible: BoolArray


def _verify(
    pl: _Plants,
    feel: _Feel,
    mats: FloatArray,
    K: FloatArray,
    region: PoleRegion,
    robust: PoleRegion,
    options: FeelOptimalOptions,
) -> _Verification:
    """Check gains ``K`` ``(N, 4)`` by eigenvalues, whatever the solver reported.

    The nominal loop against ``region`` itself, the loops at the designed box points
    ``mats[:, 1:]`` and on a 5 × 5 grid of the box against ``robust``, and the torque
    gradient by the study's steady-state formula against the tolerance.
    """
    ev = np.linalg.eigvals(mats - pl.b[:, None, :, None] * K[:, None, None, :])
    nominal = sorted_poles(ev[:, 0])
    nominal_margin = region.distances(nominal).min(axis=1)
    robust_margin = robust.distances(ev[:, 1:]).min(axis=(1, 2))
    grid = np.linspace(-1.0, 1.0, _DENSE_GRID)
    dense = _box_matrices(pl, np.array([(a, b) for a in grid for b in grid]), options.stiffness_box)
    ev_d = np.linalg.eigvals(dense - pl.b[:, None, :, None] * K[:, None, None, :])
    dense_margin = robust.distances(ev_d).min(axis=(1, 2))
    A_cl = pl.A - pl.b[:, :, None] * K[:, None, :]
    gradient = _static_gradient(A_cl, pl.e, pl.c_a)
    error = gradient / (pl.sign * feel.ref_gradient) - 1.0
    ok = (nominal_margin >= 0) & (robust_margin >= 0) & np.all(nominal.real < 0, axis=1)
    ok &= np.all(ev[:, 1:].real < 0, axis=(1, 2))
    ok &= np.abs(error) <= options.gradient_tolerance * (1 + _GRADIENT_SLACK) + _GRADIENT_SLACK
    return _Verification(
        nominal_margin=nominal_margin,
        robust_margin=robust_margin,
        dense_margin=dense_margin,
        gradient=gradient,
        error=error,
        feasible=ok,
    )


# ----------------------------------------------------------------------- grids
def _continuation_path(v: FloatArray) -> FloatArray:
    """Speeds of the continuation sweep before the joint NLP: evenly spaced from
    :data:`CONTINUATION_START` (or the lowest grid speed, if lower) to the highest grid
    speed, with steps of at most :data:`CONTINUATION_STEP`."""
    start, stop = min(float(v[0]), CONTINUATION_START), float(v[-1])
    n = max(math.ceil((stop - start) / CONTINUATION_STEP - 1e-9), 0) + 1
    return np.linspace(start, stop, n) if n > 1 else np.array([stop])


def _continuation_grid(v: FloatArray) -> tuple[FloatArray, NDArray[np.intp]]:
    """The sweep's speeds without the joint NLP, and the indices of the grid in them.

    The grid (sorted, distinct), preceded by :data:`CONTINUATION_START` when it starts
    above it, with equally spaced speeds inserted into every gap wider than
    :data:`CONTINUATION_STEP`.
    """
    nodes = np.unique(np.r_[min(float(v[0]), CONTINUATION_START), v])
    parts = [nodes[:1]]
    for a, b in itertools.pairwise(nodes):
        n = math.ceil((b - a) / CONTINUATION_STEP - 1e-9)
        parts.append(np.linspace(a, b, max(n, 1) + 1)[1:])
    path = np.concatenate(parts)
    path[np.searchsorted(path, v)] = v  # the grid speeds exactly
    return path, np.searchsorted(path, v)


def _interpolate(v: FloatArray, path: FloatArray, rows: FloatArray) -> FloatArray:
    """Rows ``(len(path), m)`` given on ``path``, linearly interpolated to ``v``."""
    if path.size == 1:
        return np.repeat(rows, v.size, axis=0)
    return np.stack([np.interp(v, path, rows[:, i]) for i in range(rows.shape[1])], axis=1)


def _take_plants(pl: _Plants, idx: NDArray[np.intp]) -> _Plants:
    return _Plants(
        A=pl.A[idx],
        b=pl.b[idx],
        e=pl.e[idx],
        kappa=pl.kappa[idx],
        c_a=pl.c_a[idx],
        sign=pl.sign,
        dF=pl.dF[idx],
        dR=pl.dR[idx],
        ref_A=pl.ref_A[idx],
        ref_e=pl.ref_e[idx],
        ref_c_a=pl.ref_c_a[idx],
        states=pl.states,
    )


def _take_feel(feel: _Feel, idx: NDArray[np.intp]) -> _Feel:
    return _Feel(
        H=feel.H[:, idx],
        g=feel.g[:, idx],
        c=feel.c[:, idx],
        tg0=feel.tg0[idx],
        tgK=feel.tgK[idx],
        ref_gradient=feel.ref_gradient[idx],
        gain_scale=feel.gain_scale,
    )


def _grid_data(
    d: _NlpData,
    idx: NDArray[np.intp],
    scale: FloatArray,
    v: FloatArray,
    options: FeelOptimalOptions,
) -> _NlpData:
    """The path's NLP data at the grid speeds ``idx``: the speed-averaged terms (the
    quadratic and the shift penalty) rescaled by the grid's speed weights, the
    smoothness weights of the grid."""
    P = d.P[idx].copy()
    P[:, :_N_SCALED] *= scale[:, None]
    smooth = (
        options.weights.smoothness * float(v[-1] - v[0]) / np.diff(v) if v.size > 1 else np.zeros(0)
    )
    return _NlpData(
        layout=d.layout,
        speeds=v,
        P=P,
        w0=d.w0[idx],
        alpha=d.alpha[idx],
        zeta=d.zeta[idx],
        omega=d.omega[idx],
        smooth=smooth,
        lbx=d.lbx,
        ubx=d.ubx,
        lbg=d.lbg,
        ubg=d.ubg,
    )


# ----------------------------------------------------------------------- entry point
def feel_optimal_design(
    params: Parameters,
    speeds: ArrayLike,
    *,
    region: PoleRegion = DEFAULT_REGION,
    options: FeelOptimalOptions | None = None,
    warm_start: ArrayLike | None = None,
    convention: Convention = "iso",
) -> FeelOptimalResult:
    """Feel-optimal gain schedule ``K(v)`` of the ``sbw`` plant (see the module docstring).

    Parameters
    ----------
    params
        The machine.
    speeds
        Speed grid [m/s], ``(N,)``, each > 0 (solved in increasing order; a repeated
        speed gets the same gains).
    region
        Pole region of the nominal loop (designed with ``options.region_margin`` to
        spare); the box loops get ``options.robust_fraction`` of it.
    options
        :class:`FeelOptimalOptions`; the documented defaults when omitted.
    warm_start
        Gains ``(N, 4)`` to start from (e.g. the ``K`` of an earlier result on the
        same grid): the continuation sweep is skipped and the NLP over all speeds
        starts there. By default the sweep starts from the ``feel-emulation`` law
        (its optimal damping for the tightened region) at the lowest speed.
    convention
        Rear-steering sign convention of the plant.

    Returns
    -------
    FeelOptimalResult
        Gains ``K`` ``(N, 4)`` with **u = −K x**, verified per speed.

    Raises
    ------
    ParameterError
        Bad speeds, region, options or warm start.

    Examples
    --------
    >>> from rwsteer.design import feel_optimal_design
    >>> from rwsteer.models import Parameters
    >>> res = feel_optimal_design(Parameters.reference(), [10.0, 10.5, 11.0])
    >>> res.K.shape, res.feasible
    ((3, 4), True)
    """
    t0 = time.perf_counter()
    P = _validate.instance("params", params, Parameters)
    v_in = validate_speeds(speeds)
    # solved on the sorted distinct speeds (the smoothness needs an ordered grid)
    v, first, inv = np.unique(v_in, return_index=True, return_inverse=True)
    _validate.instance("region", region, PoleRegion)
    opts = (
        FeelOptimalOptions()
        if options is None
        else _validate.instance("options", options, FeelOptimalOptions)
    )
    conv = check_convention(convention)
    design_region, robust_region = opts.regions(region)
    given = None
    if warm_start is not None:
        given = _validate.finite_array("warm_start", warm_start, shape=(v_in.size, _NK))[first]
    joint = opts.joint or given is not None

    def problem(grid: FloatArray, K0: FloatArray | None) -> tuple[Any, ...]:
        """Plant data, feel terms, box matrices and NLP data on ``grid``; the NLP is
        normalised at ``K0`` (the feel-emulation law when None)."""
        pl = _plants(P, grid, conv)
        feel = _feel_terms(P, pl, opts)
        mats = _box_matrices(pl, _box_points(opts), opts.stiffness_box)
        if K0 is None:
            K0 = damping_schedule(P, grid, design_region, law="front-axle", convention=conv).K
        K0 = np.array(K0)
        d = _nlp_data(mats, pl, feel, grid, K0, design_region, robust_region, opts)
        return pl, feel, mats, K0, d

    sweep_iters = sweep_fail = 0
    lam: tuple[FloatArray, FloatArray] | None = None
    final: _Solution | None = None
    if given is not None:  # straight to the joint NLP
        pl, feel, mats, K0, d = problem(v, given)
        Z0 = _initial_point(mats, pl, K0, d, feel)
        t1 = t2 = time.perf_counter()
    elif joint:
        # the sweep on a uniform path from CONTINUATION_START (every grid follows the
        # same branch), interpolated to the grid as the joint NLP's primal-dual start
        path = _continuation_path(v)
        pl_p, feel_p, mats_p, K0_p, d_p = problem(path, None)
        pl, feel, mats, _, d = problem(v, None)
        t1 = time.perf_counter()
        sw = _sweep(
            d_p, _initial_point(mats_p, pl_p, K0_p, d_p, feel_p), opts, mats_p, pl_p, feel_p
        )
        sweep_iters, sweep_fail = sw.iterations, sw.failures
        K_p = sw.Z[:, :_NK] * feel_p.gain_scale
        Z0 = _initial_point(mats, pl, _interpolate(v, path, K_p), d, feel)
        # the multipliers carry the speed weight of their speed's objective
        scale = _speed_weights(v) / np.interp(v, path, _speed_weights(path))
        lam = (
            _interpolate(v, path, sw.lam_g) * scale[:, None],
            _interpolate(v, path, sw.lam_x) * scale[:, None],
        )
        t2 = time.perf_counter()
    else:
        # the sweep alone, on the grid with the path's speeds inserted into wide gaps
        path, at = _continuation_grid(v)
        pl, feel, mats, K0, d = problem(path, None)
        t1 = time.perf_counter()
        sw = _sweep(d, _initial_point(mats, pl, K0, d, feel), opts, mats, pl, feel)
        sweep_iters, sweep_fail = sw.iterations, sw.failures
        final = _Solution(
            Z=sw.Z[at], iterations=sw.iterations, failures=sw.failures, status=sw.status,
            success=sw.success, lam_g=sw.lam_g[at], lam_x=sw.lam_x[at],
        )  # fmt: skip
        scale = _speed_weights(v) / _speed_weights(path)[at]
        d = _grid_data(d, at, scale, v, opts)
        pl, feel, mats = _take_plants(pl, at), _take_feel(feel, at), mats[at]
        t2 = time.perf_counter()
    iters = 0
    if joint:
        final = _joint_active(d, Z0, opts, lam, mats, pl, feel)
        iters = final.iterations
    if final is None:  # pragma: no cover - one of the branches above sets it
        raise RuntimeError("internal error: no solution")
    t3 = time.perf_counter()
    Z = final.Z
    K = Z[:, :_NK] * feel.gain_scale
    shift = Z[:, _NK] * d.w0
    ver = _verify(pl, feel, mats, K, region, robust_region, opts)
    t4 = time.perf_counter()
    stats = FeelOptimalStats(
        sweep_iterations=sweep_iters,
        sweep_failures=sweep_fail,
        joint=joint,
        iterations=iters,
        return_status=final.status,
        success=final.success,
        setup_time=t1 - t0,
        sweep_time=t2 - t1,
        joint_time=t3 - t2,
        verify_time=t4 - t3,
    )
    return FeelOptimalResult(
        params=P,
        speeds=v_in,
        states=pl.states,
        K=K[inv],
        region=region,
        design_region=design_region,
        robust_region=robust_region,
        options=opts,
        convention=conv,
        torque_gradient=ver.gradient[inv],
        reference_torque_gradient=feel.ref_gradient[inv],
        gradient_error=ver.error[inv],
        nominal_margin=ver.nominal_margin[inv],
        robust_margin=ver.robust_margin[inv],
        dense_margin=ver.dense_margin[inv],
        shift=np.maximum(shift, 0.0)[inv],
        region_feasible=ver.feasible[inv],
        objective=_objective_terms(K, feel, v, opts.weights),
        stats=stats,
        warm_start="feel-emulation" if given is None else "given",
    )
