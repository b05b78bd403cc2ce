"""Feel-optimal gain schedules: one CasADi/IPOPT NLP over the whole speed grid.

The ``feel-optimal`` design chooses the state feedback ``u = −K(v) x`` of the ``sbw``
plant (states ``[beta, r, phi_dot, phi]``) at every speed of a grid so that the hand
wheel feels like the mechanical column of the front-steered machine (``fws-column``),
while the closed loop stays in a pole region at the nominal cornering stiffnesses and
in a looser one for every stiffness of a box around them. The derivation and the
tuning advice are in ``docs/designs.md`` ("Feel-optimal design"); in short:

**Angle-imposed responses.** Both plant inputs, the voltage ``u`` (column ``B_u``)
and the driver's torque ``τ_D`` (column ``B_τ``), act only on the motor-shaft
acceleration row, so ``B_u = k_τ B_τ``. With the hand-wheel angle imposed (a steering
robot, ``θ = φ / i_H``) the states follow ``X_θ(jω) θ``, the same for every gain (the
controller acts through the row whose balance gives the torque), and the torque the
robot needs is ``G_τ(jω; K) = G_τ(jω; 0) + k_τ K X_θ(jω)``, *affine* in ``K``. The
lateral acceleration ``G_a(jω) = C_{a_y} X_θ(jω)`` does not depend on ``K`` at all, so
the torque per lateral acceleration ``G_τ / G_a`` is affine too, and the steady-state
torque gradient ``g G_τ(0) / G_a(0)`` is affine in ``K``. The reference is the same
angle-imposed test of the ``fws-column``; its free-control flutter (a pole of the free
loop, above about 24.6 m/s on the reference machine) is a zero of its ``G_τ``, not a
pole, so the reference is finite and well defined at every speed.

**Objective** (each term dimensionless, averaged over the speed range):

* ``w_T``: ``Σ_ω |G_τ − G_τ^ref|² / Σ_ω |G_τ^ref|²`` (angle → torque);
* ``w_A``: the same for ``G_τ / G_a`` against ``G_τ^ref / G_a^ref`` (torque per
  lateral acceleration, the inverse of the torque → lateral-acceleration response);
* ``w_U``: ``Σ_ω |u / θ|² / (U_max² Σ_ω |G_τ^ref|²)`` (voltage per N m of reference
  torque, with ``u / θ = −K X_θ`` linear in ``K``);
* ``w_S``: ``(v_max − v_min) ∫ |dK_norm/dv|² dv`` with ``K_norm = K diag(x_max) /
  U_max`` scaled by Bryson's maxima (first differences over the grid).

The errors are normalised by the reference's mean square over the frequency grid
rather than point by point: near the flutter onset ``G_τ^ref`` passes close to zero at
the flutter frequency, where a pointwise relative error would dominate everything.

**Constraints**, verified at every grid speed: the torque gradient within
``gradient_tolerance`` of the reference (linear); every pole of the nominal loop in the
region; with ``K`` fixed, every pole of the loop at each corner of the box
``C_F (1 ± Δ_C), C_R (1 ± Δ_C)`` and at ``box_samples`` in the region scaled by
``robust_fraction``. Both regions are designed for tightened by ``region_margin``.
"All roots of the quartic ``χ(s; K) = det(sI − A + B_u K)`` (affine in ``K``) lie in
``{Re s ≤ −σ, damping ratio ≥ ζ}``" is written exactly and smoothly: ``χ`` equals
``(s² + b₁ s + c₁)(s² + b₂ s + c₂)`` (four bilinear equalities; every real quartic
factors so, pairing conjugate roots or two real roots), and ``s² + b s + c`` has its
roots in the region iff ``b − 2σ ≥ 0``, ``c − σ (b − σ) ≥ 0`` (the shifted quadratic
is Hurwitz) and ``b² − 4 ζ² c ≥ 0``. The first two are the variables' bounds (the
quadratics are parametrised by their shifted coefficients), the last one is a
constraint; a frequency limit adds three more.

**Infeasibility.** Every plant polynomial is written for a region shifted right by a
slack ``σ_Δ ≥ 0`` [1/s] of its speed with a large linear penalty, so the NLP always
has a solution; where the constraints cannot be met, ``σ_Δ > 0`` is the smallest shift
of the region the gains can reach (the best margin). Nothing is reported on the
solver's word: :func:`feel_optimal_design` verifies every speed by eigenvalues (and
the torque gradient by the study's steady-state formula) and flags the speeds that
fail (``region_feasible``).

**The schedule on knots.** The gains are those of knots, grid speeds at most
``1 + knot_spacing`` apart, with ``v K(v)`` linear between neighbouring knots (as the
exported tables interpolate). The objective over the grid is a quadratic and every
grid speed's torque-gradient band a linear row in the knots' gains. The poles are
constrained at the knots, with an active set of box points; after each solve, the
eigenvalues at every grid speed add the box points that come near their region and,
between constrained speeds, the grid speed that fails the verification worst, and the
NLP is solved again from where it stopped.

**Solution.** One per-polynomial SX function (rows, Jacobians, Hessian blocks) is
built once and ``map``-ped over the polynomials; the NLP's derivatives are assembled
from the mapped blocks with ``sparsity_cast`` and the constant quadratic and linear
parts, and the IPOPT solvers are cached per structure. The solve has two stages:

1. a *continuation sweep* on a geometric path from 1 m/s (neighbouring speeds at most
   :data:`CONTINUATION_RATIO` apart): one small NLP per speed in increasing speed (the
   same structure with one knot and every box point), the smoothness term towards the
   previous speed's gains, each warm-started (primal and dual) from the previous
   speed's solution extrapolated linearly; the first from the ``feel-emulation`` law;
2. the *joint* NLP over the knots with the exact objective and every torque-gradient
   row, started primal-dual from the sweep interpolated to the knots.

Why: the problem is not convex and each interior-point line search is global (the
hardest speed sets the step for all), so from the ``feel-emulation`` law directly the
joint NLP ends in a worse local optimum; one NLP per speed jumps between local optima
from speed to speed.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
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
"""Strict margin of the normalised region bounds and constraints (see
:func:`_poly_functions`)."""

CONTINUATION_START: Final = 1.0
"""Speed [m/s] the continuation sweep starts at (from the ``feel-emulation`` law), or
the lowest grid speed if that is lower."""

CONTINUATION_RATIO: Final = 1.25
"""Largest ratio of neighbouring speeds of the continuation sweep (a geometric path)."""

SWEEP_TOLERANCE: Final = 1e-4
"""IPOPT's tolerance in the continuation sweep: it only starts the joint NLP, which
converges to ``FeelOptimalOptions.tolerance`` (on the reference machine 161 instead of
238 sweep iterations for 1e-8, the joint NLP's iterations unchanged)."""

ACTIVE_ROUNDS: Final = 4
"""Re-solves of the joint NLP after its active sets grew (see ``_schedule``)."""

_SHIFT_ZERO: Final = 1e-6
"""A normalised region shift at most this counts as none (IPOPT ends about 1e-9 above
the bound)."""

_P_POLY: Final = 35
"""Parameters of one plant polynomial (see :func:`_poly_functions`)."""

_CHUNK: Final = 256
"""Speeds per block of the batched solves and eigenvalues (bounds their temporaries)."""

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
        Both regions are designed for with decay and damping ratio times
        ``1 + region_margin`` (a frequency limit divided by it) and verified without
        it, ``>= 0``; default 0.1, so a design that meets them is inside the regions
        themselves with 10 % to spare (also between the knots and between the box
        points).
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
    knot_spacing : float
        Relative spacing of the schedule's knots, in ``[0, 1]``: from each knot the
        next one is the highest grid speed at most ``1 + knot_spacing`` times it (at
        least the next grid speed; the lowest and the highest speed are knots).
        Between knots ``v K(v)`` is linear, as the exported tables interpolate it.
        Default 0.1 (45 knots on 1–40 m/s by 0.1 m/s); 0 makes every grid speed a knot.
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
    knot_spacing: float = 0.1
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
            "knot_spacing": _validate.bounded(
                p + "knot_spacing",
                self.knot_spacing,
                low=0.0,
                high=1.0,
                low_inclusive=True,
                high_inclusive=True,
            ),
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
            "knot_spacing": self.knot_spacing,
            "penalty": self.penalty,
            "tolerance": self.tolerance,
            "max_iterations": self.max_iterations,
        }

    def regions(self, region: PoleRegion) -> tuple[PoleRegion, PoleRegion, PoleRegion]:
        """The nominal design region, the robust design region and the robust region
        derived from ``region`` (the design regions tightened by ``region_margin``).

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
        robust_design = PoleRegion(
            decay=robust.decay * m,
            damping_ratio=robust.damping_ratio * m,
            frequency=robust.frequency / m,
        )
        return nominal, robust_design, robust


# ----------------------------------------------------------------------- results
@dataclass(frozen=True, kw_only=True)
class FeelOptimalStats:
    """What the solves did (IPOPT's own counts and status, our wall times).

    Attributes
    ----------
    sweep_iterations : int
        IPOPT iterations of the continuation sweep, summed over its speeds (0 with a
        given warm start).
    sweep_failures : int
        Speeds at which IPOPT did not report success in the sweep.
    iterations : int
        IPOPT iterations of the joint NLP, summed over its rounds.
    rounds : int
        Solves of the joint NLP (1, plus one per growth of its active sets).
    knots : int
        Knots of the schedule.
    constrained_speeds : int
        Grid speeds whose poles the joint NLP constrained (the knots and the speeds
        its active set added).
    polynomials : int
        Closed-loop polynomials (nominal and box points) in the last joint NLP.
    return_status : str
        IPOPT's return status of the last joint NLP.
    success : bool
        IPOPT's success flag of the last joint NLP.
    setup_time, sweep_time, joint_time, verify_time : float
        Wall times [s]: plant data, feel terms and the knots' objective; the
        continuation sweep; the joint NLP's rounds with their eigenvalues; the
        verification.
    """

    sweep_iterations: int
    sweep_failures: int
    iterations: int
    rounds: int
    knots: int
    constrained_speeds: int
    polynomials: int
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
            "iterations": self.iterations,
            "rounds": self.rounds,
            "knots": self.knots,
            "constrained_speeds": self.constrained_speeds,
            "polynomials": self.polynomials,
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
        ``(N, 4)`` gains, **u = −K x** [V per state unit]; ``v K(v)`` is linear in
        ``v`` between neighbouring knots.
    knots : numpy.ndarray
        ``(n_knots,)`` the speeds of the knots [m/s] (grid speeds, increasing).
    constrained : numpy.ndarray
        ``(N,)`` bool: the speed's poles were constraints of the joint NLP (the knots
        and the speeds its active set added); every speed is verified.
    region, design_region, robust_design_region, robust_region : PoleRegion
        The region asked for, the tightened one the nominal loop is designed for, the
        tightened robust one the box loops are designed for, and the robust one they
        are verified against.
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
        Region shift the solver needed [1/s] (0 where the constraints are met),
        interpolated linearly between the constrained speeds.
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
    knots: FloatArray
    constrained: BoolArray
    region: PoleRegion
    design_region: PoleRegion
    robust_design_region: PoleRegion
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
            "knots",
            "constrained",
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
    sol: ComplexArray = np.empty((N, F, n + 1), dtype=np.complex128)
    for lo in range(0, N, _CHUNK):  # in blocks of speeds: bounded temporaries
        hi = min(lo + _CHUNK, N)
        M = np.zeros((hi - lo, F, n + 1, n + 1), dtype=complex)
        M[:, :, :n, :n] = 1j * omega[None, :, None, None] * np.eye(n) - A[lo:hi, None]
        M[:, :, :n, n] = -e[lo:hi, None, :]
        M[:, :, n, :n] = c_theta[lo:hi, None, :]
        rhs = np.zeros((hi - lo, F, n + 1, 1), dtype=complex)
        rhs[:, :, n, 0] = 1.0
        try:
            sol[lo:hi] = np.linalg.solve(M, rhs)[..., 0]
        except np.linalg.LinAlgError:
            sol[lo:hi] = complex(np.nan, 0.0)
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
    """The feel terms of every speed (in blocks of speeds: bounded temporaries)."""
    N = pl.b.shape[0]
    if N <= _CHUNK:
        return _feel_block(params, pl, options)
    parts = [
        _feel_block(params, _take_plants(pl, np.arange(lo, min(lo + _CHUNK, N))), options)
        for lo in range(0, N, _CHUNK)
    ]
    return _Feel(
        H=np.concatenate([f.H for f in parts], axis=1),
        g=np.concatenate([f.g for f in parts], axis=1),
        c=np.concatenate([f.c for f in parts], axis=1),
        tg0=np.concatenate([f.tg0 for f in parts]),
        tgK=np.concatenate([f.tgK for f in parts]),
        ref_gradient=np.concatenate([f.ref_gradient for f in parts]),
        gain_scale=parts[0].gain_scale,
    )


def _feel_block(params: Parameters, pl: _Plants, options: FeelOptimalOptions) -> _Feel:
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
def _poly_rows(disk: bool) -> int:
    """Rows of one plant polynomial: 4 equalities, then per quadratic a sector row
    (and three disk rows with a frequency limit)."""
    return 4 + 2 * (1 + (3 if disk else 0))


@lru_cache(maxsize=2)
def _poly_functions(disk: bool) -> dict[str, ca.Function]:
    """One plant polynomial's rows and their derivatives (SX, built once).

    Inputs ``(Kt, t, q, p)``: the Bryson-scaled gains of its speed, the speed's region
    shift ``t`` and the shifted quadratic coefficients ``q = (β₁, γ₁, β₂, γ₂)``, both
    in units of the speed's frequency scale ``ω₀`` (``ŝ = s / ω₀``), and the
    polynomial's :data:`_P_POLY` parameters: ``p0`` (4), ``N`` (16, coefficient ×
    gain), the equality scales (4), ``α``, ``ζ``, ``ω``, the sector scales (2) and the
    disk scales (6). Quadratic ``i`` is ``ŝ² + b ŝ + c`` in the shifted variable
    ``μ = ŝ − t``, with ``b = β + 2α`` and ``c = γ + αβ + α²`` (so ``β, γ >= 0`` is
    the decay condition); the rows are ``(p0 + N Kt − coefficients of the product) /
    scale`` and ``(b² − 4ζ²c) / scale`` per quadratic (the sector), with a frequency
    limit also ``ω² − c``, ``2ω − b`` and ``ω² − bω + c``. They are affine in ``Kt``.

    Returns the functions ``rows``, ``jac_K``, ``jac_t``, ``jac_q`` and the parts
    ``hess_tt``, ``hess_tq`` and ``hess_qq`` (upper triangle) of the Hessian of
    ``λ' rows`` in ``(t, q)`` (extra input ``λ``).
    """
    Kt = ca.SX.sym("Kt", _NK)
    t = ca.SX.sym("t")
    q = ca.SX.sym("q", 4)
    p = ca.SX.sym("p", _P_POLY)
    p0 = p[0:4]
    Nj = ca.reshape(p[4:20], 4, 4)
    row = p[20:24]
    alpha, zeta, omega = p[24], p[25], p[26]
    hs = p[27:29]
    ds = p[29:35]
    quads = []
    for i in range(2):
        beta, gamma = q[2 * i], q[2 * i + 1]
        bm = beta + 2 * alpha
        cm = gamma + alpha * beta + alpha**2
        quads.append((bm, cm, bm - 2 * t, cm - bm * t + t**2))
    (_, _, b1, c1), (_, _, b2, c2) = quads
    prod = ca.vertcat(c1 * c2, b1 * c2 + b2 * c1, c1 + c2 + b1 * b2, b1 + b2)
    rows = [(p0 + ca.mtimes(Nj, Kt) - prod) / row]
    for i, (bm, cm, _, _) in enumerate(quads):
        rows.append((bm**2 - 4 * zeta**2 * cm) / hs[i])
        if disk:
            rows.append((omega**2 - cm) / ds[3 * i])
            rows.append((2 * omega - bm) / ds[3 * i + 1])
            rows.append((omega**2 - bm * omega + cm) / ds[3 * i + 2])
    g = ca.vertcat(*rows)
    lam = ca.SX.sym("lam", g.numel())
    tq = ca.vertcat(t, q)
    H = ca.hessian(ca.dot(lam, g), tq)[0]
    args = [Kt, t, q, p]
    return {
        "rows": ca.Function("feel_rows", args, [g]),
        "jac_K": ca.Function("feel_rows_jac_K", args, [ca.jacobian(g, Kt)]),
        "jac_t": ca.Function("feel_rows_jac_t", args, [ca.jacobian(g, t)]),
        "jac_q": ca.Function("feel_rows_jac_q", args, [ca.jacobian(g, q)]),
        "hess_tt": ca.Function("feel_rows_hess_tt", [*args, lam], [H[0, 0]]),
        "hess_tq": ca.Function("feel_rows_hess_tq", [*args, lam], [H[0, 1:]]),
        "hess_qq": ca.Function("feel_rows_hess_qq", [*args, lam], [ca.triu(H[1:, 1:])]),
    }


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


def _sorted_sparsity(
    nrow: int, ncol: int, rows: NDArray[np.intp], cols: NDArray[np.intp]
) -> tuple[ca.Sparsity, NDArray[np.intp]]:
    """Sparsity of distinct ``(row, col)`` pairs and the order that sorts the pairs
    column-major (CasADi's order of the nonzeros)."""
    order = np.lexsort((rows, cols))
    sp = ca.Sparsity.triplet(nrow, ncol, rows[order].tolist(), cols[order].tolist())
    return sp, order


def _cast(
    mapped: ca.MX,
    block: ca.Sparsity,
    shape: tuple[int, int],
    row_offset: NDArray[np.intp],
    col_offset: NDArray[np.intp],
    col_fixed: NDArray[np.intp] | None = None,
) -> ca.MX:
    """The output of a function with output sparsity ``block`` mapped over ``n``
    copies, placed as a sparse ``shape`` matrix: copy ``k``'s entries shifted by
    ``row_offset[k]`` rows and ``col_offset[k]`` columns (or all in column
    ``col_fixed[k]``). The copies must come in CasADi's column-major order, which the
    callers' layouts guarantee (checked)."""
    br, bc = (np.array(x, dtype=np.intp) for x in block.get_triplet())
    n = row_offset.size
    rows = (br[None, :] + row_offset[:, None]).ravel()
    if col_fixed is None:
        cols = (bc[None, :] + col_offset[:, None]).ravel()
    else:
        cols = np.repeat(col_fixed, br.size)
    sp, order = _sorted_sparsity(shape[0], shape[1], rows, cols)
    if not np.array_equal(order, np.arange(n * br.size)):
        raise RuntimeError("internal error: a mapped block is not in column-major order")
    return ca.sparsity_cast(mapped, sp)


@dataclass(frozen=True)
class _Structure:
    """Everything an NLP's structure depends on (the solver's cache key).

    Variables: the knots' Bryson-scaled gains (knot after knot), one region shift per
    constrained speed, four factor coefficients per polynomial. ``left``, ``right``,
    ``a``, ``b``: per constrained speed, its gains ``a K[left] + b K[right]`` from the
    knots' (``b = 0``, ``left = right`` at a knot); ``poly_speed``: the constrained
    speed of each polynomial (non-decreasing); ``grid_left``, ``grid_right``: the knots
    each torque-gradient row depends on. Rows: every polynomial's (see
    :func:`_poly_functions`), then one torque-gradient row per grid speed.
    """

    n_knots: int
    left: tuple[int, ...]
    right: tuple[int, ...]
    a: tuple[float, ...]
    b: tuple[float, ...]
    poly_speed: tuple[int, ...]
    grid_left: tuple[int, ...]
    grid_right: tuple[int, ...]
    disk: bool

    @property
    def n_speeds(self) -> int:
        return len(self.left)

    @property
    def n_polys(self) -> int:
        return len(self.poly_speed)

    @property
    def n_grid(self) -> int:
        return len(self.grid_left)

    @cached_property
    def hessian(self) -> tuple[ca.Sparsity, NDArray[np.intp], NDArray[np.intp]]:
        """The knots' quadratic: 4 × 4 blocks of knots at most two apart (symmetric),
        with the ``(row, col)`` of its nonzeros in order."""
        nk = self.n_knots
        i, j = np.meshgrid(np.arange(nk), np.arange(nk), indexing="ij")
        near = np.abs(i - j) <= 2
        bi, bj = i[near], j[near]
        r4, c4 = np.meshgrid(np.arange(_NK), np.arange(_NK), indexing="ij")
        rows = (_NK * bi[:, None] + r4.ravel()[None, :]).ravel()
        cols = (_NK * bj[:, None] + c4.ravel()[None, :]).ravel()
        sp, order = _sorted_sparsity(_NK * nk, _NK * nk, rows, cols)
        return sp, rows[order], cols[order]

    @cached_property
    def gradient(self) -> tuple[ca.Sparsity, NDArray[np.intp], NDArray[np.intp]]:
        """The torque-gradient rows in the knots' gains, with the ``(row, col)`` of
        their nonzeros in order."""
        lo, hi = np.array(self.grid_left), np.array(self.grid_right)
        k = np.arange(self.n_grid)
        knots = np.concatenate([lo, hi[hi != lo]])
        where = np.concatenate([k, k[hi != lo]])
        rows = np.repeat(where, _NK)
        cols = (_NK * knots[:, None] + np.arange(_NK)[None, :]).ravel()
        sp, order = _sorted_sparsity(self.n_grid, _NK * self.n_knots, rows, cols)
        return sp, rows[order], cols[order]

    def poly_gains(self) -> ca.DM:
        """``(4 P, 4 n_knots)``: the gains of every polynomial's speed from the knots'."""
        rows, cols, vals = [], [], []
        for k, s in enumerate(self.poly_speed):
            lo, hi = self.left[s], self.right[s]
            terms = (
                [(lo, self.a[s] + self.b[s])] if lo == hi else [(lo, self.a[s]), (hi, self.b[s])]
            )
            for knot, w in terms:
                for i in range(_NK):
                    rows.append(_NK * k + i)
                    cols.append(_NK * knot + i)
                    vals.append(w)
        sp, order = _sorted_sparsity(
            _NK * self.n_polys, _NK * self.n_knots, np.array(rows), np.array(cols)
        )
        return ca.DM(sp, np.array(vals)[order].tolist())


def _nlp_functions(st: _Structure) -> dict[str, ca.MX]:
    """The NLP of a structure and its derivatives (MX, from the mapped per-polynomial
    SX functions and the constant quadratic and linear parts).

    Objective ``x_K' H x_K + 2 g' x_K + ρ' t``. Parameters: the nonzeros of ``H``
    (see :attr:`_Structure.hessian`), ``g``, the nonzeros of the torque-gradient rows
    ``G`` (see :attr:`_Structure.gradient`) and their constants ``g0`` (rows
    ``g0 + G x_K``), the shift penalties ``ρ`` and every polynomial's parameters.

    Returns the symbols ``x``, ``p``, ``lam_f``, ``lam_g`` and the expressions ``f``,
    ``g``, ``grad_f``, ``jac_g`` and ``hess`` (upper triangle of the Hessian of
    ``lam_f f + lam_g' g``).
    """
    fn = _poly_functions(st.disk)
    nk, ns, P, ng = st.n_knots, st.n_speeds, st.n_polys, st.n_grid
    nK, r = _NK * nk, _poly_rows(st.disk)
    Hsp, _, _ = st.hessian
    Gsp, _, _ = st.gradient
    nx = nK + ns + 4 * P
    x = ca.MX.sym("x", nx)
    pv = ca.MX.sym("p", Hsp.nnz() + nK + Gsp.nnz() + ng + ns + _P_POLY * P)
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", r * P + ng)
    o = 0

    def take(n: int) -> ca.MX:
        nonlocal o
        out = pv[o : o + n]
        o += n
        return out

    H = ca.MX(Hsp, take(Hsp.nnz()))
    gq = take(nK)
    G = ca.MX(Gsp, take(Gsp.nnz()))
    g0 = take(ng)
    rho = take(ns)
    Pp = ca.reshape(take(_P_POLY * P), _P_POLY, P)
    xK, xt, xq = x[:nK], x[nK : nK + ns], x[nK + ns :]
    S = st.poly_gains()
    Kt = ca.reshape(ca.mtimes(S, xK), _NK, P)
    speed = list(st.poly_speed)
    tp = xt[speed].T
    Q = ca.reshape(xq, 4, P)
    Lg = ca.reshape(lam_g[: r * P], r, P)
    args = (Kt, tp, Q, Pp)
    k = np.arange(P, dtype=np.intp)
    rows = ca.vec(fn["rows"].map(P)(*args))
    JK = _cast(
        fn["jac_K"].map(P)(*args), fn["jac_K"].sparsity_out(0), (r * P, _NK * P), r * k, _NK * k
    )
    Jt = _cast(
        fn["jac_t"].map(P)(*args), fn["jac_t"].sparsity_out(0), (r * P, ns), r * k, k,
        col_fixed=np.array(speed, dtype=np.intp),
    )  # fmt: skip
    Jq = _cast(fn["jac_q"].map(P)(*args), fn["jac_q"].sparsity_out(0), (r * P, 4 * P), r * k, 4 * k)
    J = ca.vertcat(
        ca.horzcat(ca.mtimes(JK, S), Jt, Jq),
        ca.horzcat(G, ca.MX(ca.Sparsity(ng, ns + 4 * P))),
    )
    # the Hessian of the rows in (t, q): t-t summed per speed, t-q and q-q per polynomial
    htt = fn["hess_tt"].map(P)(*args, Lg)
    if fn["hess_tt"].sparsity_out(0).nnz() > 0:
        summed = ca.DM(
            ca.Sparsity.triplet(ns, P, speed, list(range(P))), np.ones(P).tolist()
        )  # rows sorted by speed, so already column-major
        Htt = ca.MX(ca.Sparsity.diag(ns), ca.mtimes(summed, htt.T))
    else:
        Htt = ca.MX(ca.Sparsity(ns, ns))
    Htq = _cast(
        fn["hess_tq"].map(P)(*args, Lg), fn["hess_tq"].sparsity_out(0), (ns, 4 * P),
        np.array(speed, dtype=np.intp), 4 * k,
    )  # fmt: skip
    Hqq = _cast(
        fn["hess_qq"].map(P)(*args, Lg), fn["hess_qq"].sparsity_out(0), (4 * P, 4 * P), 4 * k, 4 * k
    )
    Hl = ca.blockcat(
        [
            [lam_f * ca.triu(H + H.T), ca.MX(ca.Sparsity(nK, ns)), ca.MX(ca.Sparsity(nK, 4 * P))],
            [ca.MX(ca.Sparsity(ns, nK)), Htt, Htq],
            [ca.MX(ca.Sparsity(4 * P, nK)), ca.MX(ca.Sparsity(4 * P, ns)), Hqq],
        ]
    )
    f = ca.dot(xK, ca.mtimes(H, xK)) + 2 * ca.dot(gq, xK) + ca.dot(rho, xt)
    grad = ca.vertcat(ca.mtimes(H + H.T, xK) + 2 * gq, rho, ca.MX.zeros(4 * P, 1))
    return {
        "x": x,
        "p": pv,
        "lam_f": lam_f,
        "lam_g": lam_g,
        "f": f,
        "g": ca.vertcat(rows, g0 + ca.mtimes(G, xK)),
        # dense: IPOPT reads every entry of the gradient (a sparse output would leave
        # its structural zeros unwritten in the evaluation buffers)
        "grad_f": ca.densify(grad),
        "jac_g": J,
        "hess": Hl,
    }


@lru_cache(maxsize=8)
def _solver(st: _Structure, warm: bool, tolerance: float, max_iterations: int) -> ca.Function:
    """IPOPT on the NLP of :func:`_nlp_functions` (cached per structure: the plant data
    are parameters)."""
    e = _nlp_functions(st)
    x, pv, lam_f, lam_g = e["x"], e["p"], e["lam_f"], e["lam_g"]
    opts = _ipopt_options(tolerance, max_iterations, warm)
    opts["grad_f"] = ca.Function(
        "nlp_grad_f", [x, pv], [e["f"], e["grad_f"]], ["x", "p"], ["f", "grad_f_x"]
    )
    opts["jac_g"] = ca.Function(
        "nlp_jac_g", [x, pv], [e["g"], e["jac_g"]], ["x", "p"], ["g", "jac_g_x"]
    )
    opts["hess_lag"] = ca.Function(
        "nlp_hess_l",
        [x, pv, lam_f, lam_g],
        [e["hess"]],
        ["x", "p", "lam_f", "lam_g"],
        ["triu_hess_gamma_x_x"],
    )
    return ca.nlpsol("feel_optimal", "ipopt", {"x": x, "p": pv, "f": e["f"], "g": e["g"]}, opts)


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


_BUFFERS = threading.local()
"""Per thread: the evaluation buffers of the cached solvers (a buffer holds the inputs
and outputs of one solve, so threads do not share one)."""


def _buffered(st: _Structure, warm: bool, tolerance: float, max_iterations: int) -> _Buffered:
    """The cached solver of a structure with this thread's evaluation buffer."""
    cache: dict[tuple[Any, ...], _Buffered] = getattr(_BUFFERS, "cache", None) or {}
    _BUFFERS.cache = cache
    key = (st, warm, tolerance, max_iterations)
    if key not in cache:
        if len(cache) >= 8:
            cache.clear()
        cache[key] = _Buffered(_solver(st, warm, tolerance, max_iterations))
    return cache[key]


@dataclass
class _Outcome:
    """One solve: the variables and multipliers, IPOPT's iterations, status, success."""

    x: FloatArray
    lam_x: FloatArray
    lam_g: FloatArray
    iterations: int
    status: str
    success: bool


def _solve(
    st: _Structure,
    options: FeelOptimalOptions,
    *,
    H: FloatArray,
    g: FloatArray,
    G: FloatArray,
    g0: FloatArray,
    rho: FloatArray,
    polys: FloatArray,
    x0: FloatArray,
    lam_x0: FloatArray,
    lam_g0: FloatArray | None,
    tolerance: float | None = None,
) -> _Outcome:
    """Solve the NLP of ``st`` with dense ``H`` ``(4 n_knots,)²`` and ``G``
    ``(n_grid, 4 n_knots)`` (their nonzeros are taken), the polynomials' parameters
    ``polys`` ``(P, 35)``, from ``x0``; primal-dual (IPOPT's warm start) when
    ``lam_g0`` is given."""
    warm = lam_g0 is not None
    tol = options.tolerance if tolerance is None else tolerance
    S = _buffered(st, warm, tol, options.max_iterations)
    _, hr, hc = st.hessian
    _, gr, gc = st.gradient
    nK, ns, P = _NK * st.n_knots, st.n_speeds, st.n_polys
    n_in = _poly_rows(st.disk) - 4
    poly_lb = np.r_[np.zeros(4), np.full(n_in, _EPS)]
    poly_ub = np.r_[np.zeros(4), np.full(n_in, np.inf)]
    gtol = options.gradient_tolerance
    out, stats = S(
        x0=x0,
        p=np.concatenate([H[hr, hc], g, G[gr, gc], g0, rho, polys.ravel()]),
        lbx=np.r_[np.full(nK, -np.inf), np.zeros(ns), np.full(4 * P, _EPS)],
        ubx=np.full(nK + ns + 4 * P, np.inf),
        lbg=np.r_[np.tile(poly_lb, P), np.full(st.n_grid, -gtol)],
        ubg=np.r_[np.tile(poly_ub, P), np.full(st.n_grid, gtol)],
        lam_x0=lam_x0,
        lam_g0=np.zeros(_poly_rows(st.disk) * P + st.n_grid) if lam_g0 is None else lam_g0,
    )
    return _Outcome(
        x=out["x"],
        lam_x=out["lam_x"],
        lam_g=out["lam_g"],
        iterations=int(stats["iter_count"]),
        status=str(stats["return_status"]),
        success=bool(stats["success"]),
    )


# ----------------------------------------------------------------------- data
@dataclass(frozen=True)
class _Scales:
    """Normalisation of every speed's polynomials: the frequency scale ``w0`` [1/s]
    ``(N,)``, the scales of the equalities ``row`` ``(N, M, 4)``, of the sector rows
    ``hs`` ``(N, M, 2)`` and of the disk rows ``ds`` ``(N, M, 6)`` (all positive)."""

    w0: FloatArray
    row: FloatArray
    hs: FloatArray
    ds: FloatArray

    def at(self, v: FloatArray, speeds: FloatArray) -> _Scales:
        """The scales given at ``speeds`` interpolated to ``v`` (log-linearly)."""

        def interp(a: FloatArray) -> FloatArray:
            flat = np.log(a.reshape(a.shape[0], -1))
            out = _interpolate_rows(v, speeds, flat)
            return np.asarray(np.exp(out).reshape((v.size, *a.shape[1:])), dtype=float)

        return _Scales(
            w0=interp(self.w0), row=interp(self.row), hs=interp(self.hs), ds=interp(self.ds)
        )


@dataclass(frozen=True)
class _NlpData:
    """Every speed's polynomials: their parameters ``polys`` ``(N, M, 35)`` (see
    :func:`_poly_functions`), the normalisation and the regions per polynomial."""

    speeds: FloatArray
    polys: FloatArray
    scales: _Scales
    alpha: FloatArray  # (N, M) decay per polynomial [1/s]
    zeta: FloatArray  # (N, M)
    omega: FloatArray  # (N, M) [1/s], inf without a limit

    @property
    def w0(self) -> FloatArray:
        """``(N,)`` frequency scales [1/s]."""
        return self.scales.w0

    @property
    def n_polys(self) -> int:
        return int(self.polys.shape[1])

    def take(self, idx: NDArray[np.intp]) -> _NlpData:
        """The speeds ``idx``."""
        return _NlpData(
            speeds=self.speeds[idx],
            polys=self.polys[idx],
            scales=_take_scales(self.scales, idx),
            alpha=self.alpha[idx],
            zeta=self.zeta[idx],
            omega=self.omega[idx],
        )

    def join(self, other: _NlpData) -> _NlpData:
        """These speeds followed by ``other``'s."""
        return _NlpData(
            speeds=np.r_[self.speeds, other.speeds],
            polys=np.concatenate([self.polys, other.polys]),
            scales=_join_scales(self.scales, other.scales),
            alpha=np.concatenate([self.alpha, other.alpha]),
            zeta=np.concatenate([self.zeta, other.zeta]),
            omega=np.concatenate([self.omega, other.omega]),
        )


def _regions_per_poly(
    design: PoleRegion, robust: PoleRegion, M: int, N: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    alpha = np.full((N, M), robust.decay)
    zeta = np.full((N, M), robust.damping_ratio)
    omega = np.full((N, M), robust.frequency)
    alpha[:, 0], zeta[:, 0], omega[:, 0] = design.decay, design.damping_ratio, design.frequency
    return alpha, zeta, omega


def _shift_needed(
    ev: ComplexArray, alpha: FloatArray, zeta: FloatArray, inside_by: float = 1.0
) -> FloatArray:
    """Smallest shift ``t >= 0`` per speed with every ``λ − t`` in its decay and sector
    region with both limits times ``inside_by``; ``ev`` ``(N, M, 4)``, the limits
    ``(N, M)``. 0 where the poles are in their regions already.

    In closed form: ``λ − t`` with ``λ = x + jy`` has decay ``t − x`` and damping ratio
    ``(t − x) / |λ − t|``, so it needs ``t >= x + α`` and ``t >= x + ζ |y| / sqrt(1 − ζ²)``
    (from ``(t − x)² (1 − ζ²) >= ζ² y²`` with ``t > x``). A frequency limit is left
    out: shifting the region to the right does not relax it.
    """
    a = alpha[..., None] * inside_by
    z = np.minimum(zeta[..., None] * inside_by, 1.0 - 1e-12)
    x, y = ev.real, np.abs(ev.imag)
    need = np.maximum(x + a, x + z * y / np.sqrt(1.0 - z * z))
    out: FloatArray = np.maximum(need.max(axis=(1, 2)), 0.0)
    return out


def _initial_point(
    mats: FloatArray, pl: _Plants, K: FloatArray, d: _NlpData, feel: _Feel
) -> FloatArray:
    """The NLP variables ``(N, n_z)`` of gains ``K`` ``(N, 4)``: poles of every box
    plant, the shift that puts them 1 % inside their regions, the shifted factors."""
    ev = np.linalg.eigvals(mats - pl.b[:, None, :, None] * K[:, None, None, :])
    return _variables_from_poles(np.asarray(ev, dtype=complex), K, d, feel)


def _variables_from_poles(
    ev: ComplexArray, K: FloatArray, d: _NlpData, feel: _Feel, inside_by: float = 1.01
) -> FloatArray:
    """The full-layout variables of the poles ``ev`` ``(N, M, 4)`` of gains ``K``: the
    shift that puts them ``inside_by`` inside their regions (an interior start for
    IPOPT), the shifted factors."""
    t = _shift_needed(ev, d.alpha, d.zeta, inside_by)
    q = _factor_variables(ev - t[:, None, None], d)
    N = K.shape[0]
    return np.concatenate([K / feel.gain_scale, (t / d.w0)[:, None], q.reshape(N, -1)], axis=1)


def _factor_variables(mu: ComplexArray, d: _NlpData) -> FloatArray:
    """``(N, M, 4)`` shifted quadratic coefficients ``(β₁, γ₁, β₂, γ₂)`` of the shifted
    poles ``mu`` ``(N, M, 4)`` [1/s], normalised; clipped to their bounds (a pole on or
    outside its region's boundary)."""
    w0 = d.w0[:, None]
    F = _quadratic_factors(mu)  # (N, M, 4) in 1/s units
    b1, c1, b2, c2 = F[..., 0] / w0, F[..., 1] / w0**2, F[..., 2] / w0, F[..., 3] / w0**2
    a = d.alpha / w0
    q = np.stack([b1 - 2 * a, c1 - a * b1 + a**2, b2 - 2 * a, c2 - a * b2 + a**2], axis=-1)
    out: FloatArray = np.maximum(q, _EPS)
    return out


def _nlp_data(
    mats: FloatArray,
    pl: _Plants,
    feel: _Feel,
    v: FloatArray,
    K_warm: FloatArray,
    design: PoleRegion,
    robust: PoleRegion,
    scales: _Scales | None = None,
) -> _NlpData:
    """Every speed's parameters and bounds, normalised at the gains ``K_warm`` (the
    frequency scale from their nominal poles, the row scales from their factors) or
    with the given ``scales``."""
    N, M = mats.shape[:2]
    # characteristic polynomials det(sI − A_j + b K) = p0 + Σ_i K_i X_i (exact: rank one)
    p0 = np.empty((N, M, 5))
    Ncoef = np.empty((N, M, 4, 4))  # [k, j, gain, coefficient]
    for j in range(M):
        pp, X = adjugate_charpoly(mats[:, j], pl.b)
        p0[:, j] = pp
        Ncoef[:, j] = X * feel.gain_scale[None, :, None]
    alpha, zeta, omega = _regions_per_poly(design, robust, M, N)
    if scales is None:
        scales = _scales(mats, pl, K_warm, p0, zeta, omega)
    w0, row, hs, ds = scales.w0, scales.row, scales.hs, scales.ds
    # normalised coefficients: coefficient of s^k divided by w0^(4 − k)
    powers = np.stack([w0**4, w0**3, w0**2, w0], axis=1)
    p0n = p0[:, :, :4] / powers[:, None, :]
    Nn = Ncoef / powers[:, None, None, :]
    an, wn = alpha / w0[:, None], np.where(np.isfinite(omega), omega / w0[:, None], 1.0)
    parts = [
        p0n,
        Nn.reshape(N, M, 16),  # column-major (coefficient, gain) = [gain, coef] C order
        row,
        an[..., None],
        zeta[..., None],
        wn[..., None],
        hs,
        ds,
    ]
    polys = np.concatenate(parts, axis=2)
    if polys.shape[2] != _P_POLY:
        raise RuntimeError(f"internal error: {polys.shape[2]} parameters for {_P_POLY}")
    return _NlpData(speeds=v, polys=polys, scales=scales, alpha=alpha, zeta=zeta, omega=omega)


def _scales(
    mats: FloatArray,
    pl: _Plants,
    K: FloatArray,
    p0: FloatArray,
    zeta: FloatArray,
    omega: FloatArray,
) -> _Scales:
    """The normalisation at the gains ``K``: ``w0`` the geometric mean of the nominal
    poles' magnitudes, the row scales the sizes of the terms of each row at ``K``
    (the factors of its poles, and the polynomial itself)."""
    ev = np.linalg.eigvals(mats[:, 0] - pl.b[:, :, None] * K[:, None, :])
    mag = np.abs(ev)
    mag = np.maximum(mag, 1e-3 * mag.max(axis=1, keepdims=True))
    w0 = np.exp(np.mean(np.log(np.maximum(mag, 1e-300)), axis=1))  # geometric mean
    powers = np.stack([w0**4, w0**3, w0**2, w0], axis=1)
    p0n = p0[:, :, :4] / powers[:, None, :]
    ev_all = np.linalg.eigvals(mats - pl.b[:, None, :, None] * K[:, None, None, :])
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
    wn = np.where(np.isfinite(omega), omega / w0[:, None], 1.0)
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
    return _Scales(w0=w0, row=row, hs=hs, ds=ds)


def _take_scales(s: _Scales, idx: NDArray[np.intp]) -> _Scales:
    return _Scales(w0=s.w0[idx], row=s.row[idx], hs=s.hs[idx], ds=s.ds[idx])


def _join_scales(a: _Scales, b: _Scales) -> _Scales:
    return _Scales(
        w0=np.r_[a.w0, b.w0],
        row=np.concatenate([a.row, b.row]),
        hs=np.concatenate([a.hs, b.hs]),
        ds=np.concatenate([a.ds, b.ds]),
    )


# ----------------------------------------------------------------------- solves
# A speed's variables and multipliers in the "full layout" of all its polynomials:
# z = [Kt (4), t, q (4 per polynomial)], its rows = every polynomial's (see
# _poly_functions), in order.


@dataclass
class _Sweep:
    """The continuation sweep's solution on its path (full layout), the multipliers of
    its torque-gradient rows, IPOPT's iterations and failures."""

    Z: FloatArray
    LG: FloatArray
    LX: FloatArray
    lam_grad: FloatArray
    iterations: int
    failures: int


def _grid_quadratics(
    feel: _Feel, weights: FeelOptimalWeights, sw: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Every speed's weighted feel terms ``Kt' H Kt + 2 g' Kt`` (the constant left out)
    with the speed weights ``sw``: ``H`` ``(N, 4, 4)``, ``g`` ``(N, 4)``."""
    wvec = np.array([weights.torque, weights.acceleration, weights.effort])
    H = np.einsum("t,tkij->kij", wvec, feel.H) * sw[:, None, None]
    g = np.einsum("t,tki->ki", wvec, feel.g) * sw[:, None]
    return H, g


def _one_speed(M: int, disk: bool) -> _Structure:
    """The NLP of one speed with ``M`` polynomials (one knot, one torque-gradient row)."""
    return _Structure(
        n_knots=1,
        left=(0,),
        right=(0,),
        a=(1.0,),
        b=(0.0,),
        poly_speed=(0,) * M,
        grid_left=(0,),
        grid_right=(0,),
        disk=disk,
    )


def _sweep(
    d: _NlpData,
    Z0: FloatArray,
    feel: _Feel,
    mats: FloatArray,
    pl: _Plants,
    options: FeelOptimalOptions,
) -> _Sweep:
    """Continuation in speed: one small NLP per speed of the path, each started
    (primal-dual) from the previous one with the gains extrapolated linearly, its
    objective the speed's feel terms (weighted as in the speed average) and the
    smoothness towards the previous speed's gains."""
    N, M = Z0.shape[0], d.n_polys
    st = _one_speed(M, _poly_rows_disk(d))
    r = _poly_rows(st.disk)
    v = d.speeds
    w = options.weights
    sw = _speed_weights(v)
    H_all, g_all = _grid_quadratics(feel, w, sw)
    smooth = w.smoothness * float(v[-1] - v[0]) / np.diff(v) if N > 1 else np.zeros(0)
    tol = max(options.tolerance, SWEEP_TOLERANCE)
    Z = np.empty_like(Z0)
    LG = np.zeros((N, r * M))
    LX = np.zeros_like(Z0)
    lam_grad = np.zeros(N)
    iters = failures = 0
    for k in range(N):
        H, g = H_all[k].copy(), g_all[k].copy()
        if k == 0:
            x0, lam_g0 = Z0[0], None
        else:
            Kp = Z[k - 1, :_NK]
            H += smooth[k - 1] * np.eye(_NK)
            g -= smooth[k - 1] * Kp
            # predictor: the gains extrapolated linearly from the last two speeds
            Kx = Kp
            if k >= 2:
                h = (v[k] - v[k - 1]) / (v[k - 1] - v[k - 2])
                Kx = Kp + h * (Kp - Z[k - 2, :_NK])
            K = (Kx * feel.gain_scale)[None]
            ev = np.linalg.eigvals(mats[k] - pl.b[k][None, :, None] * K[:, None, :])
            x0 = _variables_from_poles(
                np.asarray(ev, dtype=complex)[None], K, d.take(np.array([k])), feel
            )[0]
            lam_g0 = np.r_[LG[k - 1], lam_grad[k - 1]]
        out = _solve(
            st,
            options,
            H=H,
            g=g,
            G=feel.tgK[k][None, :],
            g0=feel.tg0[k : k + 1],
            rho=options.penalty * sw[k] * d.w0[k : k + 1],
            polys=d.polys[k],
            x0=x0,
            lam_x0=np.zeros(Z0.shape[1]) if k == 0 else LX[k - 1],
            lam_g0=lam_g0,
            tolerance=tol,
        )
        Z[k], LX[k] = out.x, out.lam_x
        LG[k], lam_grad[k] = out.lam_g[:-1], out.lam_g[-1]
        iters += out.iterations
        failures += 0 if out.success else 1
    return _Sweep(Z=Z, LG=LG, LX=LX, lam_grad=lam_grad, iterations=iters, failures=failures)


def _poly_rows_disk(d: _NlpData) -> bool:
    """Whether the polynomials have a frequency limit (the same for all)."""
    return bool(np.isfinite(d.omega).any())


def _full_indices(sel: list[int], disk: bool) -> tuple[list[int], list[int]]:
    """Where the shift and the factor coefficients of the polynomials ``sel``, and their
    rows, sit in a speed's full layout."""
    r = _poly_rows(disk)
    z = [_NK] + [_NK + 1 + 4 * j + i for j in sel for i in range(4)]
    g = [r * j + i for j in sel for i in range(r)]
    return z, g


@dataclass
class _Constrained:
    """The constrained speeds of the joint NLP (grid indices, increasing), their
    polynomials, data, variables and multipliers in the full layout."""

    index: list[int]
    sel: list[list[int]]
    data: _NlpData
    Z: FloatArray  # (n, 5 + 4 M)
    LG: FloatArray  # (n, r M)
    LX: FloatArray  # (n, 5 + 4 M)

    def add(self, index: int, sel: list[int], data: _NlpData, z: FloatArray) -> None:
        """Insert a constrained speed (``data`` of that speed alone)."""
        at = int(np.searchsorted(self.index, index))
        self.index.insert(at, index)
        self.sel.insert(at, sel)
        n = len(self.index)
        order = np.r_[np.arange(at), n - 1, np.arange(at, n - 1)].astype(np.intp)
        self.data = self.data.join(data).take(order)
        self.Z = np.insert(self.Z, at, z, axis=0)
        self.LG = np.insert(self.LG, at, 0.0, axis=0)
        self.LX = np.insert(self.LX, at, 0.0, axis=0)


@dataclass
class _JointResult:
    Kt_knots: FloatArray  # (n_knots, 4) Bryson-scaled
    lam_grad: FloatArray  # (N,) multipliers of the torque-gradient rows
    iterations: int
    status: str
    success: bool


def _joint(
    c: _Constrained,
    it: _Interpolation,
    obj: _KnotObjective,
    Kt_knots: FloatArray,
    lam_grad: FloatArray | None,
    options: FeelOptimalOptions,
) -> _JointResult:
    """Solve the joint NLP over the knots' gains with the constrained speeds ``c``.

    Starts at ``Kt_knots`` and ``c``'s variables; primal-dual (IPOPT's warm start)
    when ``lam_grad`` is given, with ``c``'s multipliers. Writes the solution's
    variables and multipliers back into ``c`` (a constrained speed's gains
    interpolated from the knots').
    """
    disk = _poly_rows_disk(c.data)
    st = _Structure(
        n_knots=Kt_knots.shape[0],
        left=tuple(int(it.left[k]) for k in c.index),
        right=tuple(int(it.right[k]) for k in c.index),
        a=tuple(float(it.a[k]) for k in c.index),
        b=tuple(float(it.b[k]) for k in c.index),
        poly_speed=tuple(s for s, sel in enumerate(c.sel) for _ in sel),
        grid_left=tuple(int(x) for x in it.left),
        grid_right=tuple(int(x) for x in it.right),
        disk=disk,
    )
    idx = [_full_indices(sel, disk) for sel in c.sel]
    ns = len(c.index)
    t0 = np.array([c.Z[s, _NK] for s in range(ns)])
    lt0 = np.array([c.LX[s, _NK] for s in range(ns)])
    q0 = np.concatenate([c.Z[s, zi[1:]] for s, (zi, _) in enumerate(idx)])
    lq0 = np.concatenate([c.LX[s, zi[1:]] for s, (zi, _) in enumerate(idx)])
    lg0 = np.concatenate([c.LG[s, gi] for s, (_, gi) in enumerate(idx)])
    polys = np.concatenate([c.data.polys[s, sel] for s, sel in enumerate(c.sel)])
    nK = Kt_knots.size
    out = _solve(
        st,
        options,
        H=obj.H,
        g=obj.g,
        G=obj.G,
        g0=obj.g0,
        rho=options.penalty * c.data.w0 / Kt_knots.shape[0],  # per normalised shift
        polys=polys,
        x0=np.r_[Kt_knots.ravel(), t0, q0],
        lam_x0=np.r_[np.zeros(nK), lt0, lq0],
        lam_g0=None if lam_grad is None else np.r_[lg0, lam_grad],
    )
    K_new = out.x[:nK].reshape(Kt_knots.shape)
    K_grid = it.gains(K_new)
    oq, og = nK + ns, 0
    for s, (zi, gi) in enumerate(idx):
        c.Z[s, :_NK] = K_grid[c.index[s]]
        c.Z[s, _NK] = out.x[nK + s]
        c.LX[s, _NK] = out.lam_x[nK + s]
        nq = len(zi) - 1
        c.Z[s, zi[1:]] = out.x[oq : oq + nq]
        c.LX[s, zi[1:]] = out.lam_x[oq : oq + nq]
        c.LG[s, gi] = out.lam_g[og : og + len(gi)]
        oq += nq
        og += len(gi)
    return _JointResult(
        Kt_knots=K_new,
        lam_grad=out.lam_g[og:],
        iterations=out.iterations,
        status=out.status,
        success=out.success,
    )


def _box_margins(
    mats: FloatArray, pl: _Plants, K: FloatArray, d: _NlpData
) -> tuple[FloatArray, ComplexArray]:
    """Signed distance [1/s] of every polynomial's poles to its own region, ``(N, M)``,
    and the poles ``(N, M, 4)``."""
    ev = _poles(mats, pl, K)
    return _margins(ev, d.alpha[0], d.zeta[0], d.omega[0]), ev


def _poles(mats: FloatArray, pl: _Plants, K: FloatArray) -> ComplexArray:
    """``(N, M, 4)`` eigenvalues of the loops ``mats − b K`` (gains ``K`` ``(N, 4)``), in
    blocks of speeds."""
    N = mats.shape[0]
    ev: ComplexArray = np.empty(mats.shape[:3], dtype=np.complex128)
    for lo in range(0, N, _CHUNK):
        hi = min(lo + _CHUNK, N)
        A_cl = mats[lo:hi] - pl.b[lo:hi, None, :, None] * K[lo:hi, None, None, :]
        ev[lo:hi] = np.linalg.eigvals(A_cl)
    return ev


def _margins(
    ev: ComplexArray, alpha: FloatArray, zeta: FloatArray, omega: FloatArray
) -> FloatArray:
    """Signed distance [1/s] of the poles ``ev`` ``(N, M, 4)`` to the region of each
    polynomial (decay ``alpha[j]``, damping ratio ``zeta[j]``, frequency ``omega[j]``)."""
    margin = np.empty(ev.shape[:2])
    for j in range(ev.shape[1]):
        region = PoleRegion(decay=alpha[j], damping_ratio=zeta[j], frequency=omega[j])
        margin[:, j] = region.distances(ev[:, j]).min(axis=1)
    return margin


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
    ev: ComplexArray | None = None,
) -> _Verification:
    """Check gains ``K`` ``(N, 4)`` by eigenvalues, whatever the solver reported.

    The nominal loop against ``region`` itself, the loops at the designed box points
    ``mats[:, 1:]`` and on a 5 × 5 grid of the box against ``robust``, and the torque
    gradient by the study's steady-state formula against the tolerance. ``ev``: the
    eigenvalues of ``mats − b K`` if the caller computed them from these gains.
    """
    if ev is None:
        ev = _poles(mats, pl, K)
    nominal = sorted_poles(ev[:, 0])
    nominal_margin = region.distances(nominal).min(axis=1)
    robust_margin = robust.distances(ev[:, 1:]).min(axis=(1, 2))
    designed = {tuple(p): j for j, p in enumerate(_box_points(options).tolist())}
    grid = np.linspace(-1.0, 1.0, _DENSE_GRID)
    dense = [(float(a), float(b)) for a in grid for b in grid]
    missing = [p for p in dense if p not in designed]
    reuse = [designed[p] for p in dense if p in designed]
    N = K.shape[0]
    dense_margin = np.empty(N)
    for lo in range(0, N, _CHUNK):  # in blocks of speeds: bounded temporaries
        idx = np.arange(lo, min(lo + _CHUNK, N))
        parts = [ev[idx][:, reuse]]
        if missing:
            sub = _take_plants(pl, idx)
            extra = _box_matrices(sub, np.array(missing), options.stiffness_box)
            parts.append(_poles(extra, sub, K[idx]))
        dense_margin[idx] = robust.distances(np.concatenate(parts, axis=1)).min(axis=(1, 2))
    A_cl = pl.A - pl.b[:, :, None] * K[:, None, :]
    gradient = _static_gradient(A_cl, pl.e, pl.c_a)
    error = gradient / (pl.sign * feel.ref_gradient) - 1.0
    finite = np.all(np.isfinite(ev), axis=(1, 2))
    ok = finite & (nominal_margin >= 0) & (robust_margin >= 0) & np.all(nominal.real < 0, axis=1)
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


# ----------------------------------------------------------------------- grids and knots
def _continuation_path(v: FloatArray) -> FloatArray:
    """Speeds of the continuation sweep: geometric from :data:`CONTINUATION_START` (or
    the lowest grid speed, if lower) to the highest grid speed, each at most
    :data:`CONTINUATION_RATIO` times the previous one (the same path for every grid
    with the same ends, so that every grid follows the same branch of solutions)."""
    start, stop = min(float(v[0]), CONTINUATION_START), float(v[-1])
    n = max(math.ceil(math.log(stop / start) / math.log(CONTINUATION_RATIO) - 1e-9), 0) + 1
    return np.geomspace(start, stop, n) if n > 1 else np.array([stop])


def _interpolate(v: FloatArray, path: FloatArray, K: FloatArray) -> FloatArray:
    """Gains ``(len(path), 4)`` given on ``path`` at the speeds ``v``, with ``v K``
    linear in ``v`` between the path's speeds (as the exported tables), constant
    ``v K`` beyond its ends."""
    if path.size == 1:
        return np.repeat(K, v.size, axis=0)
    W = path[:, None] * K
    out = np.stack([np.interp(v, path, W[:, i]) for i in range(K.shape[1])], axis=1)
    result: FloatArray = out / v[:, None]
    return result


def _interpolate_rows(v: FloatArray, path: FloatArray, rows: FloatArray) -> FloatArray:
    """Rows ``(len(path), m)`` given on ``path``, linearly interpolated to ``v``."""
    if path.size == 1:
        return np.repeat(rows, v.size, axis=0)
    return np.stack([np.interp(v, path, rows[:, i]) for i in range(rows.shape[1])], axis=1)


def _knots(v: FloatArray, spacing: float) -> NDArray[np.intp]:
    """Grid indices of the knots of the schedule: the lowest speed, then from each knot
    the highest grid speed at most ``1 + spacing`` times it (at least the next grid
    speed), and the highest speed."""
    idx = [0]
    while idx[-1] < v.size - 1:
        i = idx[-1]
        j = int(np.searchsorted(v, v[i] * (1.0 + spacing) * (1.0 + 1e-12), side="right")) - 1
        idx.append(min(max(j, i + 1), v.size - 1))
    return np.array(idx, dtype=np.intp)


@dataclass(frozen=True)
class _Interpolation:
    """Every grid speed's gains from the knots': ``K_k = a_k K[left_k] + b_k K[right_k]``,
    which makes ``v K`` linear in ``v`` between neighbouring knots (``left = right``,
    ``a = 1``, ``b = 0`` at a knot)."""

    knots: NDArray[np.intp]
    left: NDArray[np.intp]
    right: NDArray[np.intp]
    a: FloatArray
    b: FloatArray

    @property
    def n_knots(self) -> int:
        return int(self.knots.size)

    def gains(self, K_knots: FloatArray) -> FloatArray:
        """``(N, 4)`` gains of the grid from ``(n_knots, 4)`` knot gains."""
        out: FloatArray = (
            self.a[:, None] * K_knots[self.left] + self.b[:, None] * K_knots[self.right]
        )
        return out

    def rows(self) -> tuple[NDArray[np.intp], FloatArray]:
        """``(N, 2)`` knot numbers and weights of every grid speed."""
        return np.stack([self.left, self.right], 1), np.stack([self.a, self.b], 1)


def _interpolation(v: FloatArray, knots: NDArray[np.intp]) -> _Interpolation:
    N, nk = v.size, knots.size
    if nk == 1:
        zero = np.zeros(N, dtype=np.intp)
        return _Interpolation(knots=knots, left=zero, right=zero, a=np.ones(N), b=np.zeros(N))
    k = np.arange(N)
    seg = np.clip(np.searchsorted(knots, k, side="right") - 1, 0, nk - 2)
    vk = v[knots]
    lam = (v - vk[seg]) / (vk[seg + 1] - vk[seg])
    a = (1.0 - lam) * vk[seg] / v
    b = lam * vk[seg + 1] / v
    left, right = seg.copy(), seg + 1
    at = np.isin(k, knots)  # a knot's gains are its own, exactly
    number = np.searchsorted(knots, k)
    left[at] = right[at] = number[at]
    a[at], b[at] = 1.0, 0.0
    return _Interpolation(knots=knots, left=left, right=right, a=a, b=b)


@dataclass(frozen=True)
class _KnotObjective:
    """The objective over the grid as a quadratic in the knots' Bryson-scaled gains
    ``x`` (knot after knot): ``x' H x + 2 g' x + c``, and the torque-gradient rows of
    every grid speed, ``g0 + G x`` (relative error)."""

    H: FloatArray  # (4 nk, 4 nk) symmetric
    g: FloatArray  # (4 nk,)
    G: FloatArray  # (N, 4 nk)
    g0: FloatArray  # (N,)


def _knot_objective(
    feel: _Feel, v: FloatArray, it: _Interpolation, w: FeelOptimalWeights
) -> _KnotObjective:
    """The speed-averaged feel terms and the smoothness over the grid (the gains of
    every grid speed interpolated from the knots'), in the knots' gains."""
    N, nk = v.size, it.n_knots
    Hk, gk = _grid_quadratics(feel, w, _speed_weights(v))
    idx, wt = it.rows()
    H = np.zeros((nk, nk, _NK, _NK))
    for p in range(2):
        for q in range(2):
            np.add.at(H, (idx[:, p], idx[:, q]), (wt[:, p] * wt[:, q])[:, None, None] * Hk)
    if N > 1 and w.smoothness > 0:
        # first differences of the grid gains: four knot terms per gap
        ws = w.smoothness * float(v[-1] - v[0]) / np.diff(v)
        di = np.concatenate([idx[1:], idx[:-1]], axis=1)  # (N-1, 4)
        dw = np.concatenate([wt[1:], -wt[:-1]], axis=1)
        S = np.zeros((nk, nk))
        for p in range(4):
            for q in range(4):
                np.add.at(S, (di[:, p], di[:, q]), ws * dw[:, p] * dw[:, q])
        H += S[:, :, None, None] * np.eye(_NK)
    g = np.zeros((nk, _NK))
    for p in range(2):
        np.add.at(g, idx[:, p], wt[:, p, None] * gk)
    G = np.zeros((N, nk, _NK))
    for p in range(2):
        np.add.at(G, (np.arange(N), idx[:, p]), wt[:, p, None] * feel.tgK)
    return _KnotObjective(
        H=H.transpose(0, 2, 1, 3).reshape(_NK * nk, _NK * nk),
        g=g.ravel(),
        G=G.reshape(N, _NK * nk),
        g0=feel.tg0.copy(),
    )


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


# ----------------------------------------------------------------------- the schedule
def _start_active(margin: FloatArray, tau: float) -> list[list[int]]:
    """The polynomials of each constrained speed at the start: the nominal loop and
    the box points within ``tau`` of their design region (at least the closest)."""
    M = margin.shape[1]
    sel = []
    for row in margin:
        s = [0] + [j for j in range(1, M) if row[j] < tau]
        if len(s) == 1 and M > 1:
            s.append(1 + int(np.argmin(row[1:])))
        sel.append(s)
    return sel


@dataclass(frozen=True)
class _Start:
    """Where the joint NLP starts: the knots' gains ``K`` ``(n_knots, 4)`` and, after
    the continuation sweep, the knots' variables, multipliers (full layout) and scales
    and the torque-gradient rows' multipliers ``(N,)``."""

    K: FloatArray
    Z: FloatArray | None = None
    LG: FloatArray | None = None
    LX: FloatArray | None = None
    scales: _Scales | None = None
    lam_grad: FloatArray | None = None


def _knot_shares(it: _Interpolation, v: FloatArray) -> FloatArray:
    """Each knot's share of the speed average (the weights of the grid speeds whose
    gains it makes), ``(n_knots,)``; they sum to 1."""
    idx, wt = it.rows()
    sw = _speed_weights(v)
    out = np.zeros(it.n_knots)
    for p in range(2):
        np.add.at(out, idx[:, p], wt[:, p] * sw)
    return out


def _start_from_sweep(
    sw: _Sweep,
    d_p: _NlpData,
    path: FloatArray,
    v: FloatArray,
    it: _Interpolation,
    gain_scale: FloatArray,
) -> _Start:
    """The joint NLP's primal-dual start from the sweep on ``path``: ``v K`` and the
    normalisation interpolated to the knots, the multipliers interpolated and rescaled
    from each path speed's objective weight to each knot's share (and to each grid
    speed's weight for the torque-gradient rows)."""
    vk = v[it.knots]
    sw_path = _speed_weights(path)
    scale = _knot_shares(it, v) / np.interp(vk, path, sw_path)
    lam_grad = np.interp(v, path, sw.lam_grad / sw_path) * _speed_weights(v)
    return _Start(
        K=_interpolate(vk, path, sw.Z[:, :_NK] * gain_scale),
        scales=d_p.scales.at(vk, path),
        LG=_interpolate_rows(vk, path, sw.LG) * scale[:, None],
        LX=_interpolate_rows(vk, path, sw.LX) * scale[:, None],
        lam_grad=lam_grad,
    )


@dataclass
class _Schedule:
    K: FloatArray  # (N, 4) gains of the grid
    ev: ComplexArray  # (N, M, 4) poles of the designed points at K
    K_knots: FloatArray  # (n_knots, 4)
    constrained: BoolArray  # (N,)
    shift: FloatArray  # (N,) [1/s]
    iterations: int
    rounds: int
    polynomials: int
    status: str
    success: bool


def _schedule(
    v: FloatArray,
    it: _Interpolation,
    obj: _KnotObjective,
    start: _Start,
    pl: _Plants,
    feel: _Feel,
    mats: FloatArray,
    regions: tuple[PoleRegion, PoleRegion, PoleRegion, PoleRegion],
    options: FeelOptimalOptions,
) -> _Schedule:
    """The joint NLP from ``start`` with its active sets.

    The knots are constrained speeds from the start, each with the nominal loop and
    the box points near their design regions. After each solve the eigenvalues at
    every grid speed decide: a left-out box point of a constrained speed that comes
    within a quarter of :func:`_active_margin` of its design region is added; between
    two neighbouring constrained speeds that meet their regions (no shift), the grid
    speed that fails the verification worst becomes a constrained speed. The NLP is then
    solved again from where it stopped (primal-dual), at most :data:`ACTIVE_ROUNDS`
    more times.
    """
    design, robust_design, region, robust = regions
    M = mats.shape[1]
    kn = it.knots
    sub_pl, sub_feel = _take_plants(pl, kn), _take_feel(feel, kn)
    K_start = start.K
    d = _nlp_data(mats[kn], sub_pl, sub_feel, v[kn], K_start, design, robust_design, start.scales)
    Z = _initial_point(mats[kn], sub_pl, K_start, d, sub_feel) if start.Z is None else start.Z
    r = _poly_rows(math.isfinite(design.frequency))
    tau = _active_margin(d)
    margin, _ = _box_margins(mats[kn], sub_pl, K_start, d)
    c = _Constrained(
        index=[int(k) for k in kn],
        sel=_start_active(margin, tau),
        data=d,
        Z=Z.copy(),
        LG=np.zeros((kn.size, r * M)) if start.LG is None else start.LG.copy(),
        LX=np.zeros((kn.size, _NK + 1 + 4 * M)) if start.LX is None else start.LX.copy(),
    )
    a_d, z_d, w_d = (x[0] for x in _regions_per_poly(design, robust_design, M, 1))
    a_v, z_v, w_v = (x[0] for x in _regions_per_poly(region, robust, M, 1))
    Kt = K_start / feel.gain_scale
    lam_grad = start.lam_grad
    iterations, rounds = 0, 0
    while True:
        rounds += 1
        res = _joint(c, it, obj, Kt, lam_grad, options)
        iterations += res.iterations
        Kt, lam_grad = res.Kt_knots, res.lam_grad
        K = it.gains(Kt) * feel.gain_scale
        ev = _poles(mats, pl, K)
        if rounds > ACTIVE_ROUNDS:
            break
        dm = _margins(ev, a_d, z_d, w_d)
        grown = False
        for s, k in enumerate(c.index):
            new = [j for j in range(M) if j not in c.sel[s] and dm[k, j] < 0.25 * tau]
            if new:
                # the new polynomials' factors of their poles at the current gains and
                # shift (clipped to their bounds if outside); the rest stays
                t = float(c.Z[s, _NK]) * float(c.data.w0[s])
                one = c.data.take(np.array([s]))
                z = _factor_variables(ev[k][None] - t, one)[0]
                for j in new:
                    c.Z[s, _NK + 1 + 4 * j : _NK + 5 + 4 * j] = z[j]
                c.sel[s] = sorted(c.sel[s] + new)
                grown = True
        vm = _margins(ev, a_v, z_v, w_v).min(axis=1)
        vm = np.where(np.all(np.isfinite(ev), axis=(1, 2)), vm, -np.inf)
        feasible_end = c.Z[:, _NK] <= _SHIFT_ZERO
        for i in range(len(c.index) - 1):
            lo, hi = c.index[i], c.index[i + 1]
            if hi - lo < 2 or not (feasible_end[i] and feasible_end[i + 1]):
                continue
            k = lo + 1 + int(np.argmin(vm[lo + 1 : hi]))
            if vm[k] >= 0:
                continue
            kk = np.array([k])
            one_pl, one_feel = _take_plants(pl, kk), _take_feel(feel, kk)
            one = _nlp_data(mats[kk], one_pl, one_feel, v[kk], K[kk], design, robust_design)
            sel = [0] + [j for j in range(1, M) if dm[k, j] < tau]
            c.add(k, sel, one, _initial_point(mats[kk], one_pl, K[kk], one, one_feel)[0])
            grown = True
        if not grown:
            break
    shifts = c.Z[:, _NK] * c.data.w0
    constrained = np.zeros(v.size, dtype=bool)
    constrained[c.index] = True
    return _Schedule(
        K=K,
        ev=ev,
        K_knots=Kt * feel.gain_scale,
        constrained=constrained,
        shift=np.interp(v, v[c.index], np.maximum(shifts, 0.0)),
        iterations=iterations,
        rounds=rounds,
        polynomials=sum(len(s) for s in c.sel),
        status=res.status,
        success=res.success,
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
        Pole region of the nominal loop; the box loops get ``options.robust_fraction``
        of it. Both are designed with ``options.region_margin`` to spare.
    options
        :class:`FeelOptimalOptions`; the documented defaults when omitted.
    warm_start
        Gains ``(N, 4)`` to start from (e.g. the ``K`` of an earlier result on the
        same grid): the continuation sweep is skipped and the joint NLP starts from
        their values at the knots. By default the sweep starts from the
        ``feel-emulation`` law (its optimal damping for the tightened region) at the
        lowest speed of its path.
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
    design_region, robust_design, robust_region = opts.regions(region)
    given = None
    if warm_start is not None:
        given = _validate.finite_array("warm_start", warm_start, shape=(v_in.size, _NK))[first]
    points = _box_points(opts)
    pl = _plants(P, v, conv)
    feel = _feel_terms(P, pl, opts)
    mats = _box_matrices(pl, points, opts.stiffness_box)
    knots = _knots(v, opts.knot_spacing)
    it = _interpolation(v, knots)
    obj = _knot_objective(feel, v, it, opts.weights)
    t1 = time.perf_counter()
    sweep_iters = sweep_fail = 0
    if given is None:
        path = _continuation_path(v)
        pl_p = _plants(P, path, conv)
        feel_p = _feel_terms(P, pl_p, opts)
        mats_p = _box_matrices(pl_p, points, opts.stiffness_box)
        K0 = np.array(damping_schedule(P, path, design_region, law="front-axle", convention=conv).K)
        d_p = _nlp_data(mats_p, pl_p, feel_p, path, K0, design_region, robust_design)
        Z0 = _initial_point(mats_p, pl_p, K0, d_p, feel_p)
        sw = _sweep(d_p, Z0, feel_p, mats_p, pl_p, opts)
        sweep_iters, sweep_fail = sw.iterations, sw.failures
        start = _start_from_sweep(sw, d_p, path, v, it, feel_p.gain_scale)
    else:
        start = _Start(K=given[knots])
    t2 = time.perf_counter()
    sched = _schedule(
        v,
        it,
        obj,
        start,
        pl,
        feel,
        mats,
        (design_region, robust_design, region, robust_region),
        opts,
    )
    t3 = time.perf_counter()
    ver = _verify(pl, feel, mats, sched.K, region, robust_region, opts, sched.ev)
    t4 = time.perf_counter()
    stats = FeelOptimalStats(
        sweep_iterations=sweep_iters,
        sweep_failures=sweep_fail,
        iterations=sched.iterations,
        rounds=sched.rounds,
        knots=int(knots.size),
        constrained_speeds=int(sched.constrained.sum()),
        polynomials=sched.polynomials,
        return_status=sched.status,
        success=sched.success,
        setup_time=t1 - t0,
        sweep_time=t2 - t1,
        joint_time=t3 - t2,
        verify_time=t4 - t3,
    )
    return FeelOptimalResult(
        params=P,
        speeds=v_in,
        states=pl.states,
        K=sched.K[inv],
        knots=v[knots],
        constrained=sched.constrained[inv],
        region=region,
        design_region=design_region,
        robust_design_region=robust_design,
        robust_region=robust_region,
        options=opts,
        convention=conv,
        torque_gradient=ver.gradient[inv],
        reference_torque_gradient=feel.ref_gradient[inv],
        gradient_error=ver.error[inv],
        nominal_margin=ver.nominal_margin[inv],
        robust_margin=ver.robust_margin[inv],
        dense_margin=ver.dense_margin[inv],
        shift=sched.shift[inv],
        region_feasible=ver.feasible[inv],
        objective=_objective_terms(sched.K, feel, v, opts.weights),
        stats=stats,
        warm_start="feel-emulation" if given is None else "given",
    )
