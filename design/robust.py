"""Robust pole-region certificates of the emulation loop over speed and stiffness boxes.

The closed loop ``A_cl = A_sbw(v, C_F, C_R) − B_u K_emul(v, Ĉ_F, d)`` with the
controller's ``Ĉ_F`` fixed at the nominal ``params.C_F`` is exactly affine in the
combinations :data:`COMBINATIONS` ``z = (C_F/v, C_F/v², C_R/v, C_R/v², C_F, C_R, 1/v, d)``:
``A_cl = A0 + Σ_k z_k M_k``. This is derived symbolically in CasADi
(:func:`closed_loop_coefficient_function`): with ``w = 1/v`` the closed loop is a
polynomial whose structure (affine in ``C_F``, ``C_R``, ``d`` without cross terms,
degree ≤ 2 in ``w``, no ``w²`` term without a cornering stiffness) is checked
structurally with :func:`casadi.depends_on` and :meth:`casadi.SX.is_zero`, and the
``A0, M_k`` are its Taylor coefficients at zero.

In ``(C_F, C_R, q = (w, w²), d)`` the map is multi-affine, so its image over a product
of polytopes lies in the convex hull of the images of the product of their vertices.
For ``v ∈ [v₁, v₂]``, ``w ∈ [1/v₂, 1/v₁] = [w₁, w₂]`` and the convex arc ``(w, w²)`` lies
in the triangle of the chord and the two end tangents, with vertices ``(w₁, w₁²)``,
``(w₂, w₂²)`` and ``((w₁+w₂)/2, w₁ w₂)``. With the stiffness intervals and the damping
interval this gives ``2·2·3`` (``·2`` for a damping range) vertex matrices; a common
``P`` for them certifies every closed loop of the box. The speed interval is bisected
where this fails (the triangle shrinks quadratically with the width).

Each piece is certified with the common-``P`` SDP of
:func:`rwsteer.design.certify_common` (cvxpy and Clarabel, imported on the first
solve), with the same balancing, margins and independent verification (see
:mod:`rwsteer.design.certificates`). A piece is ``"infeasible"`` when a sampled true
closed loop of it (9 speeds × 3 ``C_F`` × 3 ``C_R``, damping at its scheduled value) has
poles outside the region: the region LMIs are necessary conditions, so no ``P`` exists,
whatever the solver says. Vertex matrices outside the region only rule out a common
``P`` (the relaxation is conservative), so they give ``"not-certified"``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from types import MappingProxyType
from typing import Any, Final

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..models.parameters import ParameterError, Parameters, validate_speed, validate_speeds
from ..models.symbolic import check_convention, parameter_symbols, symbolic_system
from .certificates import (
    CertificateStatus,
    _check_region,
    _decide,
    _finite_or_none,
    _frozen,
    _json_matrix,
    _solve_common,
    _unbalance,
)
from .emulation import emulation_gain_function
from .regions import PoleRegion

__all__ = [
    "COMBINATIONS",
    "MAX_PIECES",
    "AffineClosedLoop",
    "IntervalCertificate",
    "RobustCertificate",
    "certify_robust",
    "closed_loop_coefficient_function",
    "combination_vertices",
    "emulation_closed_loop_affine",
]

FloatArray = NDArray[np.float64]

COMBINATIONS: Final[tuple[str, ...]] = (
    "C_F/v",
    "C_F/v^2",
    "C_R/v",
    "C_R/v^2",
    "C_F",
    "C_R",
    "1/v",
    "d",
)
"""Parameter combinations in which the emulation closed loop is exactly affine."""

MAX_PIECES: Final = 1024
"""Largest number of speed pieces a robust certificate may need (``width / min_width``)."""

_SAMPLE_SPEEDS: Final = 9  # true closed loops sampled per piece: speeds × 3 C_F × 3 C_R


# ====================================================================== affine closed loop
def _structurally_zero(expr: ca.SX) -> bool:
    return bool(expr.nnz() == 0 or expr.is_zero())


@lru_cache(maxsize=8)
def closed_loop_coefficient_function(
    convention: str = "iso", *, back_emf_compensation: bool = True
) -> ca.Function:
    """Named CasADi function ``emulation_closed_loop_coefficients(p) -> (A0, M)``.

    The emulation closed loop ``A_sbw(v, C_F, C_R) − B_u K_emul(v, Ĉ_F = p.C_F, d)`` is
    ``A0 + Σ_k z_k M_k`` with ``z`` the :data:`COMBINATIONS`. ``M`` is ``(4, 32)``, the
    ``M_k`` side by side. ``p`` is the nominal parameter vector: the plant's ``C_F``,
    ``C_R`` are separate symbols during the derivation, the controller uses ``p``.

    The exactness is checked structurally when the function is built (see the module
    docstring); a failed check raises :class:`RuntimeError`.
    """
    check_convention(convention)
    lin = symbolic_system("sbw", convention).linearization()
    gain = emulation_gain_function(convention, back_emf_compensation=back_emf_compensation)
    p, _ = parameter_symbols()
    names = Parameters.symbols()
    iF, iR = names.index("C_F"), names.index("C_R")
    w, cF, cR, d = (ca.SX.sym(s) for s in ("w", "C_F_true", "C_R_true", "d"))
    plant = [p[k] for k in range(p.numel())]
    plant[iF], plant[iR] = cF, cR
    A, B, _, _ = lin(1 / w, ca.vertcat(*plant))
    K = gain(1 / w, p[iF], d, p)
    A_cl = A - ca.mtimes(B[:, 0], K)
    a = ca.vec(A_cl)
    base = ca.vertcat(w, cF, cR, d)
    J = ca.jacobian(a, base)
    Jw, JF, JR, Jd = (J[:, k] for k in range(4))
    others = ca.vertcat(cF, cR, d)
    problems = []
    if ca.depends_on(Jd, base):
        problems.append("d enters non-affinely or multiplies another parameter")
    if ca.depends_on(JF, others) or ca.depends_on(JR, others):
        problems.append("C_F or C_R enters non-affinely or in a product with C_R, C_F or d")
    Jww = ca.jacobian(Jw, w)
    if not _structurally_zero(ca.jacobian(Jww, w)):
        problems.append("the closed loop is not a polynomial of degree <= 2 in 1/v")
    if not _structurally_zero(ca.substitute(Jww, ca.vertcat(cF, cR), ca.DM.zeros(2))):
        problems.append("a 1/v^2 term without a cornering stiffness")
    if problems:
        raise RuntimeError(
            "emulation closed loop is not affine in the combinations "
            f"{', '.join(COMBINATIONS)}: " + "; ".join(problems)
        )
    zero = ca.DM.zeros(4)

    def at0(expr: ca.SX) -> ca.SX:
        return ca.substitute(expr, base, zero)

    JFw = ca.jacobian(JF, w)
    JRw = ca.jacobian(JR, w)
    coeffs = [
        at0(JFw),  # C_F / v
        0.5 * at0(ca.jacobian(JFw, w)),  # C_F / v^2
        at0(JRw),  # C_R / v
        0.5 * at0(ca.jacobian(JRw, w)),  # C_R / v^2
        at0(JF),  # C_F
        at0(JR),  # C_R
        at0(Jw),  # 1 / v
        at0(Jd),  # d
    ]
    A0 = at0(A_cl)
    if any(ca.depends_on(c, base) for c in [*coeffs, A0]):  # pragma: no cover
        raise RuntimeError("affine coefficients still depend on v, C_F, C_R or d")
    M = ca.horzcat(*[ca.reshape(c, 4, 4) for c in coeffs])
    # The combination form itself: H(z) = A0 + Σ z_k M_k has a constant Jacobian.
    z = ca.SX.sym("z", len(COMBINATIONS))
    H = A0 + sum((z[k] * M[:, 4 * k : 4 * k + 4] for k in range(len(COMBINATIONS))), ca.SX(4, 4))
    if ca.depends_on(ca.jacobian(ca.vec(H), z), z):  # pragma: no cover - affine by build
        raise RuntimeError("combination form is not affine")
    return ca.Function(
        "emulation_closed_loop_coefficients",
        [p],
        [ca.densify(A0), ca.densify(M)],
        ["p"],
        ["A0", "M"],
    )


@dataclass(frozen=True, kw_only=True, eq=False)
class AffineClosedLoop:
    """Emulation closed loop ``A_cl = A0 + Σ_k z_k M_k``, exact in the combinations.

    Attributes
    ----------
    A0 : numpy.ndarray
        Constant part, shape ``(4, 4)`` [1/s] (state order ``[beta, r, phi_dot, phi]``).
    M : numpy.ndarray
        Coefficient matrices, shape ``(8, 4, 4)``, in :data:`COMBINATIONS` order.
    params : Parameters
        Nominal parameters (the controller's ``Ĉ_F = params.C_F`` and geometry).
    convention : str
        Rear-steering sign convention.
    back_emf_compensation : bool
        Whether the emulation voltage compensates the back-EMF.
    """

    A0: FloatArray
    M: FloatArray
    params: Parameters
    convention: str
    back_emf_compensation: bool

    @property
    def names(self) -> tuple[str, ...]:
        """Combination names, :data:`COMBINATIONS`."""
        return COMBINATIONS

    @staticmethod
    def combinations(
        speeds: ArrayLike, C_F: ArrayLike, C_R: ArrayLike, damping: ArrayLike
    ) -> FloatArray:
        """Combination vectors ``z``, shape ``(N, 8)`` (inputs broadcast to ``(N,)``).

        Parameters
        ----------
        speeds
            Forward speeds [m/s], > 0.
        C_F, C_R
            True front and rear cornering stiffnesses [N/rad].
        damping
            Synthetic viscous friction at the hand wheel [N m s/rad].
        """
        v, cf, cr, d = np.broadcast_arrays(
            *(np.atleast_1d(np.asarray(x, dtype=float)) for x in (speeds, C_F, C_R, damping))
        )
        validate_speeds(v)
        w = 1.0 / v.ravel()
        cf, cr, d = cf.ravel(), cr.ravel(), d.ravel()
        out: FloatArray = np.stack([cf * w, cf * w**2, cr * w, cr * w**2, cf, cr, w, d], axis=1)
        return out

    def matrices(self, z: ArrayLike) -> FloatArray:
        """``A0 + Σ_k z_k M_k`` for combination vectors ``z``, ``(N, 8)`` → ``(N, 4, 4)``."""
        Z = np.atleast_2d(np.asarray(z, dtype=float))
        if Z.ndim != 2 or Z.shape[1] != len(COMBINATIONS):
            raise ParameterError(
                f"z has shape {Z.shape}; allowed: (N, {len(COMBINATIONS)}) combination vectors"
            )
        out: FloatArray = self.A0[None] + np.einsum("nk,kij->nij", Z, self.M)
        return out

    def evaluate(
        self, speeds: ArrayLike, C_F: ArrayLike, C_R: ArrayLike, damping: ArrayLike
    ) -> FloatArray:
        """Closed-loop matrices at (speed, true C_F, true C_R, damping), ``(N, 4, 4)``."""
        return self.matrices(self.combinations(speeds, C_F, C_R, damping))


def emulation_closed_loop_affine(
    params: Parameters,
    *,
    back_emf_compensation: bool = True,
    convention: str = "iso",
) -> AffineClosedLoop:
    """Exact affine decomposition of the emulation closed loop of a machine.

    The controller keeps the nominal ``Ĉ_F = params.C_F``; the plant's true ``C_F``,
    ``C_R``, the speed and the damping are the arguments of
    :meth:`AffineClosedLoop.evaluate`.

    Examples
    --------
    >>> from rwsteer.models import Parameters
    >>> from rwsteer.design import emulation_closed_loop_affine
    >>> aff = emulation_closed_loop_affine(Parameters.reference())
    >>> aff.evaluate(10.0, 4e5, 2.5e5, 2.0).shape
    (1, 4, 4)
    """
    if not isinstance(params, Parameters):
        raise ParameterError(
            f"params must be a rwsteer Parameters instance, got {type(params).__name__}"
        )
    fn = closed_loop_coefficient_function(convention, back_emf_compensation=back_emf_compensation)
    A0, M = fn(np.asarray(params.as_vector()))
    A0a = np.asarray(A0.full(), dtype=float)
    Ma = np.asarray(M.full(), dtype=float).reshape(4, len(COMBINATIONS), 4).transpose(1, 0, 2)
    return AffineClosedLoop(
        A0=_frozen(A0a),
        M=_frozen(Ma),
        params=params,
        convention=convention,
        back_emf_compensation=bool(back_emf_compensation),
    )


def _check_bounds(
    name: str, bounds: Sequence[float], unit: str, *, lower: float
) -> tuple[float, float]:
    lo, hi = (float(bounds[0]), float(bounds[1]))
    if not (math.isfinite(lo) and math.isfinite(hi) and lower <= lo <= hi):
        raise ParameterError(
            f"{name} = ({lo!r}, {hi!r}) {unit} is not allowed; "
            f"allowed: finite with {lower:g} <= low <= high"
        )
    return lo, hi


def combination_vertices(
    speed_interval: tuple[float, float],
    cf_bounds: tuple[float, float],
    cr_bounds: tuple[float, float],
    damping_bounds: tuple[float, float],
) -> FloatArray:
    """Vertices of a polytope containing every combination vector of a parameter box.

    Parameters
    ----------
    speed_interval
        ``(v₁, v₂)`` [m/s], ``0 < v₁ ≤ v₂``.
    cf_bounds, cr_bounds
        ``(low, high)`` true cornering stiffnesses [N/rad], ``0 < low ≤ high``.
    damping_bounds
        ``(low, high)`` synthetic damping [N m s/rad], ``0 ≤ low ≤ high``.

    Returns
    -------
    numpy.ndarray
        Distinct vertex combination vectors, shape ``(k, 8)`` with ``k ≤ 24``: the
        product of the stiffness and damping interval ends and the three vertices of the
        chord–tangent triangle around ``(1/v, 1/v²)``.
    """
    v1, v2 = (validate_speed(x, name="speed_interval") for x in speed_interval)
    if v1 > v2:
        raise ParameterError(f"speed_interval = ({v1!r}, {v2!r}) m/s must be increasing")
    cf = _check_bounds("cf_bounds", cf_bounds, "N/rad", lower=math.ulp(0.0))
    cr = _check_bounds("cr_bounds", cr_bounds, "N/rad", lower=math.ulp(0.0))
    dd = _check_bounds("damping_bounds", damping_bounds, "N m s/rad", lower=0.0)
    w1, w2 = 1.0 / v2, 1.0 / v1
    triangle = [(w1, w1 * w1), (w2, w2 * w2), (0.5 * (w1 + w2), w1 * w2)]
    rows = [
        (f * q1, f * q2, r * q1, r * q2, f, r, q1, d)
        for f in cf
        for r in cr
        for (q1, q2) in triangle
        for d in dd
    ]
    out: FloatArray = np.unique(np.array(rows, dtype=float), axis=0)
    return out


# ====================================================================== robust certificate
@dataclass(frozen=True, kw_only=True, eq=False)
class IntervalCertificate:
    """Robust certificate of one speed piece of :func:`certify_robust`.

    Attributes
    ----------
    speed_interval : tuple of float
        ``(v_lo, v_hi)`` [m/s].
    status : str
        ``"certified"``, ``"not-certified"`` or ``"infeasible"`` (a sampled true closed
        loop of the piece has poles outside the region).
    damping_bounds : tuple of float
        Range of the synthetic damping on the piece [N m s/rad].
    n_vertices : int
        Number of vertex matrices with the common ``P``.
    P, P_scaled, scaling, P_min_eig, lmi_max_eig, lmi_relative, solver_status, message
        As in :class:`Certificate` (worst vertex per part).
    sample_margin : float
        Smallest region margin [1/s] of the sampled true closed loops of the piece
        (9 speeds × 3 C_F × 3 C_R, damping at its scheduled value).
    solve_time : float
        Wall time of the piece [s].
    """

    speed_interval: tuple[float, float]
    status: CertificateStatus
    damping_bounds: tuple[float, float]
    n_vertices: int
    P: FloatArray | None
    P_scaled: FloatArray | None
    scaling: FloatArray
    P_min_eig: float | None
    lmi_max_eig: Mapping[str, float]
    lmi_relative: Mapping[str, float]
    solver_status: str
    message: str
    sample_margin: float
    solve_time: float

    @property
    def certified(self) -> bool:
        """True for a verified piece."""
        return self.status == "certified"

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary of the piece."""
        return {
            "speed_interval": list(self.speed_interval),
            "status": self.status,
            "damping_bounds": list(self.damping_bounds),
            "n_vertices": self.n_vertices,
            "solver_status": self.solver_status,
            "message": self.message,
            "P": _json_matrix(self.P),
            "P_min_eig": _finite_or_none(self.P_min_eig),
            "lmi_max_eig": {k: float(v) for k, v in self.lmi_max_eig.items()},
            "lmi_relative": {k: float(v) for k, v in self.lmi_relative.items()},
            "sample_margin": _finite_or_none(self.sample_margin),
            "solve_time": self.solve_time,
        }


@dataclass(frozen=True, kw_only=True, eq=False)
class RobustCertificate:
    """Result of :func:`certify_robust`: the speed pieces and their certificates.

    Attributes
    ----------
    status : str
        ``"certified"`` when every piece is; ``"infeasible"`` when some piece is
        infeasible (the design violates the region there); else ``"not-certified"``.
    speed_interval : tuple of float
        The whole interval [m/s].
    region : PoleRegion
        The region.
    intervals : tuple of IntervalCertificate
        The speed sub-intervals (leaves of the bisection), in increasing speed, covering
        the interval, each with its status, message and ``P``.
    cf_bounds, cr_bounds : tuple of float
        Boxes of the true cornering stiffnesses [N/rad].
    damping : float or None
        Fixed synthetic damping [N m s/rad], or ``None`` with a schedule.
    schedule : tuple or None
        ``(speeds, damping)`` of a linearly interpolated schedule, or ``None``.
    min_width : float
        Smallest piece width [m/s].
    n_solves : int
        Number of LMI problems solved.
    elapsed : float
        Wall time [s].
    convention : str
        Rear-steering sign convention.
    back_emf_compensation : bool
        Emulation with back-EMF compensation.
    """

    status: CertificateStatus
    speed_interval: tuple[float, float]
    region: PoleRegion
    intervals: tuple[IntervalCertificate, ...]
    cf_bounds: tuple[float, float]
    cr_bounds: tuple[float, float]
    damping: float | None
    schedule: tuple[tuple[float, ...], tuple[float, ...]] | None
    min_width: float
    n_solves: int
    elapsed: float
    convention: str
    back_emf_compensation: bool

    @property
    def certified(self) -> bool:
        """True when every piece is certified."""
        return self.status == "certified"

    def failed(self) -> tuple[IntervalCertificate, ...]:
        """Pieces that are not certified."""
        return tuple(p for p in self.intervals if not p.certified)

    def merged(self) -> list[tuple[float, float, str]]:
        """Adjacent sub-intervals of equal status merged: ``[(v_lo, v_hi, status), ...]``."""
        out: list[tuple[float, float, str]] = []
        for piece in self.intervals:
            lo, hi = piece.speed_interval
            if out and out[-1][2] == piece.status and out[-1][1] == lo:
                out[-1] = (out[-1][0], hi, piece.status)
            else:
                out.append((lo, hi, piece.status))
        return out

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary (every sub-interval included)."""
        return {
            "status": self.status,
            "speed_interval": list(self.speed_interval),
            "region": self.region.as_dict(),
            "cf_bounds": list(self.cf_bounds),
            "cr_bounds": list(self.cr_bounds),
            "damping": self.damping,
            "schedule": None
            if self.schedule is None
            else {"speeds": list(self.schedule[0]), "damping": list(self.schedule[1])},
            "min_width": self.min_width,
            "n_solves": self.n_solves,
            "elapsed": self.elapsed,
            "convention": self.convention,
            "back_emf_compensation": self.back_emf_compensation,
            "merged": [{"speed_interval": [lo, hi], "status": s} for lo, hi, s in self.merged()],
            "intervals": [p.as_dict() for p in self.intervals],
        }


def _check_mismatch(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(f"{name} = {value!r} is not a real number; allowed: in [0, 1)")
    x = float(value)
    if not (math.isfinite(x) and 0.0 <= x < 1.0):
        raise ParameterError(f"{name} = {x!r} is not allowed; allowed: relative mismatch in [0, 1)")
    return x


class _Damping:
    """Fixed damping or a linearly interpolated schedule ``d(v)`` with range bounds."""

    def __init__(
        self,
        damping: float | None,
        schedule: tuple[ArrayLike, ArrayLike] | None,
        interval: tuple[float, float],
    ) -> None:
        if (damping is None) == (schedule is None):
            raise ParameterError("give exactly one of damping=... or schedule=(speeds, d)")
        self.fixed: float | None = None
        self.knots: FloatArray = np.empty(0)
        self.values: FloatArray = np.empty(0)
        if damping is not None:
            self.fixed = _validate.in_range("damping", damping)
            return
        if schedule is None:  # excluded above; narrows the type for mypy
            raise ParameterError("give exactly one of damping=... or schedule=(speeds, d)")
        try:
            knots_in, values_in = schedule
        except (TypeError, ValueError):
            raise ParameterError(
                f"schedule = {schedule!r} is not allowed; allowed: (speeds, damping values)"
            ) from None
        knots = validate_speeds(knots_in)
        try:
            values = np.atleast_1d(np.asarray(values_in, dtype=float)).ravel()
        except (TypeError, ValueError):
            raise ParameterError("schedule damping values are not real numbers") from None
        if knots.size < 2 or values.shape != knots.shape:
            raise ParameterError(
                f"schedule has {knots.size} speeds and {values.size} damping values; "
                "allowed: at least 2 of each, the same number"
            )
        if np.any(np.diff(knots) <= 0):
            raise ParameterError("schedule speeds must be strictly increasing")
        _validate.in_range_entries("damping", values, name="schedule damping")
        lo, hi = interval
        if lo < knots[0] or hi > knots[-1]:
            raise ParameterError(
                f"speed_interval = ({lo!r}, {hi!r}) m/s is outside the schedule range "
                f"[{knots[0]!r}, {knots[-1]!r}] m/s; the schedule is not extrapolated"
            )
        self.knots, self.values = knots, values

    def at(self, speeds: FloatArray) -> FloatArray:
        if self.fixed is not None:
            return np.full(speeds.shape, self.fixed)
        out: FloatArray = np.interp(speeds, self.knots, self.values)
        return out

    def bounds(self, lo: float, hi: float) -> tuple[float, float]:
        if self.fixed is not None:
            return self.fixed, self.fixed
        inner = self.knots[(self.knots > lo) & (self.knots < hi)]
        vals = np.concatenate(
            [self.at(np.array([lo, hi])), np.interp(inner, self.knots, self.values)]
        )
        return float(vals.min()), float(vals.max())

    def schedule(self) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
        if self.fixed is not None:
            return None
        return tuple(float(x) for x in self.knots), tuple(float(x) for x in self.values)


def _certify_piece(
    affine: AffineClosedLoop,
    lo: float,
    hi: float,
    damping: _Damping,
    cf: tuple[float, float],
    cr: tuple[float, float],
    region: PoleRegion,
) -> IntervalCertificate:
    t0 = time.perf_counter()
    d_bounds = damping.bounds(lo, hi)
    # True closed loops sampled on the piece (damping at its scheduled value).
    sv = np.linspace(lo, hi, _SAMPLE_SPEEDS)
    cf_s = np.array([cf[0], 0.5 * (cf[0] + cf[1]), cf[1]])
    cr_s = np.array([cr[0], 0.5 * (cr[0] + cr[1]), cr[1]])
    V, F, R = (g.ravel() for g in np.meshgrid(sv, cf_s, cr_s, indexing="ij"))
    samples = affine.evaluate(V, F, R, damping.at(V))
    sample_poles = np.linalg.eigvals(samples)
    sample_margin = region.margin(sample_poles)
    outside = not region.contains(sample_poles)
    vertices = affine.matrices(combination_vertices((lo, hi), cf, cr, d_bounds))
    solution = _solve_common(vertices, region)
    status, message = _decide(solution, outside, sample_margin, robust=True)
    P_s = solution.P_scaled
    P = None if P_s is None else _unbalance(P_s, solution.scaling)
    return IntervalCertificate(
        speed_interval=(lo, hi),
        status=status,
        damping_bounds=d_bounds,
        n_vertices=int(vertices.shape[0]),
        P=_frozen(P),
        P_scaled=_frozen(P_s),
        scaling=_frozen(solution.scaling),
        P_min_eig=solution.P_min_eig,
        lmi_max_eig=MappingProxyType(dict(solution.lmi_max_eig)),
        lmi_relative=MappingProxyType(dict(solution.lmi_relative)),
        solver_status=solution.solver_status,
        message=message,
        sample_margin=sample_margin,
        solve_time=time.perf_counter() - t0,
    )


def certify_robust(
    params: Parameters,
    speed_interval: tuple[float, float],
    *,
    region: PoleRegion,
    damping: float | None = None,
    schedule: tuple[ArrayLike, ArrayLike] | None = None,
    cf_mismatch: float = 0.1,
    cr_mismatch: float = 0.1,
    min_width: float = 0.5,
    back_emf_compensation: bool = True,
    convention: str = "iso",
) -> RobustCertificate:
    """Certify the emulation loop over a speed interval and a cornering-stiffness box.

    The plant's true stiffnesses range over ``C_F (1 ± cf_mismatch)`` and
    ``C_R (1 ± cr_mismatch)`` while the controller keeps ``Ĉ_F = params.C_F``. A
    common ``P`` is sought for the vertex matrices of the polytope of
    :func:`combination_vertices`; pieces that fail are bisected down to ``min_width``.

    Parameters
    ----------
    params
        Nominal machine parameters.
    speed_interval
        ``(v₁, v₂)`` [m/s], ``0 < v₁ < v₂``.
    region
        Pole region required of every closed loop of the box.
    damping
        Fixed synthetic damping at the hand wheel [N m s/rad] ...
    schedule
        ... or a schedule ``(speeds, d)`` interpolated linearly (it must cover the
        interval; on a piece ``d`` is bounded by its values at the ends and knots).
    cf_mismatch, cr_mismatch
        Relative half-widths of the stiffness boxes, in ``[0, 1)``.
    min_width
        Smallest width of a piece [m/s]; pieces are not bisected below it. The
        interval may need at most :data:`MAX_PIECES` pieces of this width.
    back_emf_compensation, convention
        As in :func:`rwsteer.design.emulation_gains`.

    Returns
    -------
    RobustCertificate
        Pieces with status; ``certified`` only if every piece is verified.

    Raises
    ------
    ParameterError
        Bad interval, region, mismatch, damping, schedule or ``min_width``.
    """
    if not isinstance(params, Parameters):
        raise ParameterError(
            f"params must be a rwsteer Parameters instance, got {type(params).__name__}"
        )
    region = _check_region(region)
    check_convention(convention)
    try:
        v1_in, v2_in = speed_interval
    except (TypeError, ValueError):
        raise ParameterError(
            f"speed_interval = {speed_interval!r} is not allowed; allowed: (v1, v2) in m/s"
        ) from None
    v1 = validate_speed(v1_in, name="speed_interval[0]")
    v2 = validate_speed(v2_in, name="speed_interval[1]")
    if not v1 < v2:
        raise ParameterError(
            f"speed_interval = ({v1!r}, {v2!r}) m/s is not allowed; allowed: v1 < v2 "
            "(use certify() for one speed)"
        )
    dcf = _check_mismatch("cf_mismatch", cf_mismatch)
    dcr = _check_mismatch("cr_mismatch", cr_mismatch)
    if isinstance(min_width, bool) or not isinstance(min_width, int | float):
        raise ParameterError(f"min_width = {min_width!r} is not a real number")
    mw = float(min_width)
    if not (math.isfinite(mw) and mw > 0.0):
        raise ParameterError(f"min_width = {mw!r} m/s is not allowed; allowed: finite, > 0")
    if (v2 - v1) / mw > MAX_PIECES:
        raise ParameterError(
            f"min_width = {mw!r} m/s is not allowed for the interval ({v1!r}, {v2!r}); "
            f"allowed: >= (v2 - v1) / {MAX_PIECES} = {(v2 - v1) / MAX_PIECES!r} m/s"
        )
    damp = _Damping(damping, schedule, (v1, v2))
    t0 = time.perf_counter()
    affine = emulation_closed_loop_affine(
        params, back_emf_compensation=back_emf_compensation, convention=convention
    )
    cf = (params.C_F * (1.0 - dcf), params.C_F * (1.0 + dcf))
    cr = (params.C_R * (1.0 - dcr), params.C_R * (1.0 + dcr))
    pieces: list[IntervalCertificate] = []
    stack = [(v1, v2)]
    n_solves = 0
    while stack:
        lo, hi = stack.pop()
        piece = _certify_piece(affine, lo, hi, damp, cf, cr, region)
        n_solves += 1
        if not piece.certified and 0.5 * (hi - lo) >= mw:
            mid = 0.5 * (lo + hi)
            stack.extend([(mid, hi), (lo, mid)])  # lower half first
        else:
            pieces.append(piece)
    pieces.sort(key=lambda p: p.speed_interval[0])
    statuses = {p.status for p in pieces}
    overall: CertificateStatus
    if statuses == {"certified"}:
        overall = "certified"
    elif "infeasible" in statuses:
        overall = "infeasible"
    else:
        overall = "not-certified"
    return RobustCertificate(
        status=overall,
        speed_interval=(v1, v2),
        region=region,
        intervals=tuple(pieces),
        cf_bounds=cf,
        cr_bounds=cr,
        damping=damp.fixed,
        schedule=damp.schedule(),
        min_width=mw,
        n_solves=n_solves,
        elapsed=time.perf_counter() - t0,
        convention=convention,
        back_emf_compensation=bool(back_emf_compensation),
    )
