"""Nonlinear single-track model with magic-formula tyres and its steady states.

The linear single-track model of :mod:`rwsteer.models.symbolic` assumes small angles and
linear tyres. This module keeps the same rigid body at constant forward speed but drops
both assumptions, so that the range of validity of the linear model can be measured
(:mod:`rwsteer.studies.validity`).

Model (ISO axes and signs as in :mod:`rwsteer.models.symbolic`)
---------------------------------------------------------------
* Constant forward speed ``v`` along the body x axis, lateral speed ``v_y = v tan β``
  (``β = atan(v_y / v)``), yaw rate ``r``; both axles steerable, ``u = [δ_F, δ_R]``.
* Finite slip angles from the velocity of each axle centre:
  ``α_F = δ_F − atan(tan β + a r / v)`` and ``α_R = δ_R − atan(tan β − b r / v)``.
* Each axle's lateral force ``F`` acts perpendicular to its wheel plane, from the magic
  formula ``F = D sin(C atan(B α − E (B α − atan(B α))))`` with the peak
  ``D = μ F_z``, static axle loads ``F_zF = m g b / l`` and ``F_zR = m g a / l``, shape
  ``C = C_mf``, curvature ``E = E_mf`` and stiffness factor ``B = C_α / (C D)``, so that
  the slope at zero slip, ``B C D``, is the linear cornering stiffness ``C_F`` / ``C_R``.
* Body-lateral force and yaw moment: ``F_y = F_F cos δ_F + F_R cos δ_R`` and
  ``M_z = a F_F cos δ_F − b F_R cos δ_R`` (the longitudinal components of the steered
  forces are taken up by the drive, which keeps ``v`` constant).
* ``m (v̇_y + v r) = F_y`` with ``v̇_y = v β̇ / cos² β`` gives
  ``β̇ = cos² β (F_y / (m v) − r)``; ``I_z ṙ = M_z``; lateral acceleration
  ``a_y = F_y / m`` (body y axis; ``= v r`` in a steady state).

Linearised at straight running every term reduces to the linear model exactly; at a
cornering point the local slope ``dF/dα`` of the magic formula replaces the cornering
stiffness and the ``cos``/``atan`` terms add geometric corrections.

Steady states solve ``f(x, u) = 0`` with CasADi's Newton :func:`casadi.rootfinder`,
started from the linear steady state and followed from straight running by natural
continuation (tangent predictor, Newton corrector, step halving). The residual is
checked after every solve, since the Newton plugin can report success on a NaN. The
steady-state branch connected to straight running ends where the tyres saturate (a
fold); there :class:`SteadyStateError` is raised. Solutions with a slip angle beyond
90° (a wheel rolling backwards) are rejected as outside the tyre model.

:func:`steady_state_for_lateral_acceleration` follows the branch in ``a_y`` instead of
the steering angle, so it can pass a fold of the steering branch: an oversteering
machine then needs less, eventually opposite, steering for more ``a_y``. Such steady
states exist but are unstable (``det A`` has changed sign); :func:`linearize_nonlinear`
tells.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any, Final, Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..errors import SteadyStateError
from .linear import LinearModel, linearize
from .parameters import GRAVITY, ParameterError, Parameters, validate_speed
from .symbolic import SymbolicSystem, parameter_symbols

__all__ = [
    "INPUTS",
    "NAME",
    "OUTPUTS",
    "STATES",
    "TYRES",
    "Axle",
    "ChassisTerms",
    "SteadyState",
    "SteadyStateError",
    "Tyre",
    "axle_loads",
    "check_tyre",
    "dynamics_function",
    "friction_limit",
    "linear_steady_state",
    "linearization_function",
    "linearize_nonlinear",
    "magic_formula",
    "nonlinear_bicycle_linearization",
    "nonlinear_chassis",
    "nonlinear_system",
    "steady_state",
    "steady_state_for_lateral_acceleration",
    "steady_state_sweep",
    "tyre_force",
]

FloatArray = NDArray[np.float64]

NAME: Final = "bicycle-nonlinear"
"""Name of the nonlinear single-track model (and of its :class:`LinearModel`)."""

STATES: Final = ("beta", "r")
INPUTS: Final = ("delta_F", "delta_R")
OUTPUTS: Final = ("beta", "r", "a_y", "alpha_F", "alpha_R")

Axle = Literal["front", "rear"]
_AXLES: Final = ("front", "rear")

_RESIDUAL_TOL: Final = 1e-10
"""Largest admissible scaled steady-state residual (dimensionless, see ``_scaled_f``)."""

_HALF_PI: Final = 0.5 * math.pi


# ---------------------------------------------------------------- tyre
def magic_formula(
    alpha: ArrayLike, stiffness: float, load: float, mu: float, shape: float, curvature: float
) -> FloatArray:
    """Magic-formula lateral force [N] of one axle (numpy, elementwise).

    ``F = D sin(C atan(B α − E (B α − atan(B α))))`` with ``D = μ F_z`` and
    ``B = C_α / (C D)`` so that ``dF/dα = C_α`` at ``α = 0``.

    Parameters
    ----------
    alpha
        Slip angle(s) [rad], any shape.
    stiffness
        Cornering stiffness ``C_α`` [N/rad].
    load
        Vertical axle load ``F_z`` [N].
    mu, shape, curvature
        Peak friction ``μ``, shape factor ``C`` and curvature factor ``E`` [1].
    """
    D = mu * load
    B = stiffness / (shape * D)
    Ba = B * np.asarray(alpha, dtype=float)
    out: FloatArray = D * np.sin(shape * np.arctan(Ba - curvature * (Ba - np.arctan(Ba))))
    return out


def _magic_formula_sx(
    alpha: ca.SX, stiffness: ca.SX, load: ca.SX, mu: ca.SX, shape: ca.SX, curvature: ca.SX
) -> ca.SX:
    """Symbolic twin of :func:`magic_formula`."""
    D = mu * load
    Ba = stiffness / (shape * D) * alpha
    return D * ca.sin(shape * ca.atan(Ba - curvature * (Ba - ca.atan(Ba))))


def axle_loads(params: Parameters) -> tuple[float, float]:
    """Static axle loads ``(F_zF, F_zR) = (m g b / l, m g a / l)`` [N]."""
    P = _validate.instance("params", params, Parameters)
    return P.m * GRAVITY * P.b / P.l, P.m * GRAVITY * P.a / P.l


def tyre_force(params: Parameters, alpha: ArrayLike, axle: str) -> FloatArray:
    """Magic-formula lateral force [N] of the front or rear axle at slip ``alpha`` [rad]."""
    P = _validate.instance("params", params, Parameters)
    k = _axle_index(axle)
    load = axle_loads(P)[k]
    stiffness = P.C_F if k == 0 else P.C_R
    return magic_formula(alpha, stiffness, load, P.mu, P.C_mf, P.E_mf)


def friction_limit(params: Parameters) -> float:
    """Supremum of the steady-state lateral acceleration [m/s²] the tyres can give.

    In a steady state each axle carries the same share of its load, ``F cos δ / F_z =
    a_y / g``, so ``|a_y| < g μ ŝ`` with ``ŝ = sup |sin(C atan(φ))|`` over the range of
    the inner argument ``φ = B α − E (B α − atan(B α))``: unbounded for ``E < 1``, below
    ``π/2`` for ``E = 1`` (then ``φ = atan(B α)``). So ``ŝ = 1`` when ``C atan(sup φ)``
    reaches ``π/2`` and ``sin(C atan(sup φ))`` otherwise. The bound ignores that slip
    angles are physically below 90°: with ``E`` close to 1 the force peak lies beyond,
    and steady states end (:class:`SteadyStateError`) below this limit.
    """
    P = _validate.instance("params", params, Parameters)
    angle = P.C_mf * (_HALF_PI if P.E_mf < 1.0 else math.atan(_HALF_PI))
    peak = 1.0 if angle >= _HALF_PI else math.sin(angle)
    return GRAVITY * P.mu * peak


# ---------------------------------------------------------------- symbolic model
@cache
def nonlinear_system() -> SymbolicSystem:
    """Symbolic nonlinear single-track model ``ẋ = f(x, u; v, p)``, ``y = h(x, u; v, p)``.

    States ``[beta, r]`` [rad, rad/s], inputs ``[delta_F, delta_R]`` [rad], outputs
    ``[beta, r, a_y, alpha_F, alpha_R]`` [rad, rad/s, m/s², rad, rad]; ``p`` in
    :meth:`Parameters.symbols` order.

    Notes
    -----
    The returned :class:`SymbolicSystem` is named ``"bicycle-nonlinear"``. Its
    :meth:`~SymbolicSystem.dynamics` works; its ``linearization()`` (straight running,
    for the names in :data:`~rwsteer.models.SYSTEMS`) does not apply: use
    :func:`linearization_function` (any operating point) instead.
    """
    p, P = parameter_symbols()
    v = ca.SX.sym("v")
    beta, r = ca.SX.sym("beta"), ca.SX.sym("r")
    dF, dR = ca.SX.sym("delta_F"), ca.SX.sym("delta_R")
    ch = nonlinear_chassis(P, beta, r, v, dF, dR, tyre="magic")
    x, u = ca.vertcat(beta, r), ca.vertcat(dF, dR)
    return SymbolicSystem(
        name=NAME,
        convention="iso",
        states=STATES,
        inputs=INPUTS,
        outputs=OUTPUTS,
        x=x,
        u=u,
        v=v,
        p=p,
        f=ca.vertcat(ch.beta_dot, ch.r_dot),
        h=ca.vertcat(beta, r, ch.a_y, ch.alpha_F, ch.alpha_R),
    )


Tyre = Literal["magic", "linear"]
"""Lateral tyre law of the nonlinear chassis: the magic formula, or ``F = C α``."""

TYRES: Final[tuple[Tyre, ...]] = ("magic", "linear")


@dataclass(frozen=True)
class ChassisTerms:
    """Symbolic terms of the nonlinear single-track chassis (see the module docstring).

    Attributes
    ----------
    beta_dot, r_dot : casadi.SX
        ``β̇`` [rad/s] and ``ṙ`` [rad/s²].
    a_y : casadi.SX
        Lateral acceleration along the body y axis [m/s²].
    alpha_F, alpha_R : casadi.SX
        Finite slip angles [rad].
    F_F, F_R : casadi.SX
        Axle forces perpendicular to the wheel planes [N].
    """

    beta_dot: ca.SX
    r_dot: ca.SX
    a_y: ca.SX
    alpha_F: ca.SX
    alpha_R: ca.SX
    F_F: ca.SX
    F_R: ca.SX


def nonlinear_chassis(
    P: dict[str, ca.SX],
    beta: ca.SX,
    r: ca.SX,
    v: ca.SX,
    delta_F: ca.SX,
    delta_R: ca.SX,
    *,
    tyre: str = "magic",
) -> ChassisTerms:
    """The nonlinear chassis as a building block (finite angles, chosen tyre law).

    Parameters
    ----------
    P
        Parameter symbols by name (:func:`rwsteer.models.symbolic.parameter_symbols`).
    beta, r, v, delta_F, delta_R
        Sideslip [rad], yaw rate [rad/s], speed [m/s], steering angles [rad] (symbols
        or expressions).
    tyre
        ``"magic"`` (the magic formula, saturating) or ``"linear"`` (``F = C α`` with
        the finite slip angles: the geometry stays nonlinear).
    """
    law = check_tyre(tyre)
    wheelbase = P["a"] + P["b"]
    tan_beta = ca.tan(beta)
    alpha_F = delta_F - ca.atan(tan_beta + P["a"] * r / v)
    alpha_R = delta_R - ca.atan(tan_beta - P["b"] * r / v)
    if law == "magic":
        FzF = P["m"] * GRAVITY * P["b"] / wheelbase
        FzR = P["m"] * GRAVITY * P["a"] / wheelbase
        F_F = _magic_formula_sx(alpha_F, P["C_F"], FzF, P["mu"], P["C_mf"], P["E_mf"])
        F_R = _magic_formula_sx(alpha_R, P["C_R"], FzR, P["mu"], P["C_mf"], P["E_mf"])
    else:
        F_F, F_R = P["C_F"] * alpha_F, P["C_R"] * alpha_R
    Fy_F = F_F * ca.cos(delta_F)
    Fy_R = F_R * ca.cos(delta_R)
    a_y = (Fy_F + Fy_R) / P["m"]
    beta_dot = ca.cos(beta) ** 2 * (a_y / v - r)
    r_dot = (P["a"] * Fy_F - P["b"] * Fy_R) / P["I_z"]
    return ChassisTerms(beta_dot, r_dot, a_y, alpha_F, alpha_R, F_F, F_R)


def check_tyre(tyre: object) -> Tyre:
    """Return ``tyre`` if it is ``"magic"`` or ``"linear"`` (exact match), else raise."""
    for name in TYRES:
        if isinstance(tyre, str) and tyre == name:
            return name
    raise ParameterError(f"tyre = {tyre!r} is unknown; allowed: {', '.join(TYRES)}")


@cache
def dynamics_function() -> ca.Function:
    """Named function ``nonlinear_bicycle_dynamics(x, u, v, p) -> (xdot, y)``."""
    s = nonlinear_system()
    return ca.Function(
        "nonlinear_bicycle_dynamics",
        [s.x, s.u, s.v, s.p],
        [ca.densify(s.f), ca.densify(s.h)],
        ["x", "u", "v", "p"],
        ["xdot", "y"],
    )


@cache
def linearization_function() -> ca.Function:
    """Named function ``nonlinear_bicycle_linearization(x0, u0, v, p) -> (A, B, C, D)``.

    Symbolic Jacobians (:func:`casadi.jacobian`) of ``f`` and ``h`` with respect to
    ``x`` and ``u``, evaluated at the operating point ``(x0, u0)``, which need not be a
    steady state.
    """
    s = nonlinear_system()
    jac = [
        ca.jacobian(s.f, s.x),
        ca.jacobian(s.f, s.u),
        ca.jacobian(s.h, s.x),
        ca.jacobian(s.h, s.u),
    ]
    return ca.Function(
        "nonlinear_bicycle_linearization",
        [s.x, s.u, s.v, s.p],
        [ca.densify(J) for J in jac],
        ["x0", "u0", "v", "p"],
        ["A", "B", "C", "D"],
    )


# ---------------------------------------------------------------- validation helpers
def _axle_index(axle: object) -> int:
    if not isinstance(axle, str) or axle not in _AXLES:
        raise ParameterError(f"axle = {axle!r} is unknown; allowed: {', '.join(_AXLES)}")
    return _AXLES.index(axle)


def _angle(value: object, name: str) -> float:
    """A steering or sideslip angle [rad] with ``|angle| < π/2``."""
    x = _validate.real(name, value, unit="rad", allowed="|angle| < pi/2")
    if abs(x) >= _HALF_PI:
        raise ParameterError(
            f"{name} = {x!r} rad is out of range; allowed: |{name}| < pi/2 rad "
            "(the wheel or body would face sideways)"
        )
    return x


def _vector(value: ArrayLike, name: str, names: Sequence[str]) -> FloatArray:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(
            f"{name} = {value!r} is not a real vector; allowed: [{', '.join(names)}]"
        ) from None
    if arr.shape != (len(names),):
        raise ParameterError(
            f"{name} has {arr.size} entries; allowed: {len(names)} ([{', '.join(names)}])"
        )
    for k, n in enumerate(names):
        if not math.isfinite(float(arr[k])):
            raise ParameterError(f"{name}[{k}] ({n}) = {arr[k]!r} is not finite")
    return arr


def _check_operating_point(x0: ArrayLike, u0: ArrayLike) -> tuple[FloatArray, FloatArray]:
    x = _vector(x0, "x0", STATES)
    u = _vector(u0, "u0", INPUTS)
    _angle(float(x[0]), "beta")
    _angle(float(u[0]), "delta_F")
    _angle(float(u[1]), "delta_R")
    return x, u


# ---------------------------------------------------------------- linearisation
def nonlinear_bicycle_linearization(
    x0: ArrayLike, u0: ArrayLike, v: float, p: Parameters
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Jacobians ``A, B, C, D`` of the nonlinear model at an operating point.

    Parameters
    ----------
    x0
        ``[beta, r]`` [rad, rad/s], shape ``(2,)``; ``|beta| < π/2``.
    u0
        ``[delta_F, delta_R]`` [rad], shape ``(2,)``; each ``|δ| < π/2``.
    v
        Forward speed [m/s], finite and > 0.
    p
        Parameter set.

    Returns
    -------
    tuple of numpy.ndarray
        ``A (2, 2)``, ``B (2, 2)``, ``C (5, 2)``, ``D (5, 2)``; outputs in
        :data:`OUTPUTS` order.
    """
    P = _validate.instance("p", p, Parameters)
    speed = validate_speed(v)
    x, u = _check_operating_point(x0, u0)
    out = linearization_function()(x, u, speed, P.as_vector())
    A, B, C, D = (np.asarray(M.full(), dtype=float) for M in out)
    return A, B, C, D


def linearize_nonlinear(
    params: Parameters,
    v: float,
    operating_point: SteadyState | tuple[ArrayLike, ArrayLike],
) -> LinearModel:
    """Linear model of the nonlinear single-track model at an operating point.

    Parameters
    ----------
    params
        Parameter set.
    v
        Forward speed [m/s].
    operating_point
        A :class:`SteadyState` (its speed must equal ``v``) or a pair ``(x0, u0)``
        (``[beta, r]``, ``[delta_F, delta_R]``; any point, not necessarily a steady one).

    Returns
    -------
    LinearModel
        Named ``"bicycle-nonlinear"``, states ``[beta, r]``, inputs
        ``[delta_F, delta_R]``, outputs ``[beta, r, a_y, alpha_F, alpha_R]``.
    """
    P = _validate.instance("params", params, Parameters)
    speed = validate_speed(v)
    x0: ArrayLike
    u0: ArrayLike
    if isinstance(operating_point, SteadyState):
        if not math.isclose(operating_point.speed, speed, rel_tol=1e-12, abs_tol=0.0):
            raise ParameterError(
                f"operating_point was computed at {operating_point.speed!r} m/s but "
                f"v = {speed!r} m/s; allowed: the same speed"
            )
        x0, u0 = operating_point.x, operating_point.u
    else:
        try:
            x0, u0 = operating_point
        except (TypeError, ValueError):
            raise ParameterError(
                f"operating_point = {operating_point!r}; allowed: a SteadyState or a pair (x0, u0)"
            ) from None
    A, B, C, D = nonlinear_bicycle_linearization(x0, u0, speed, P)
    return LinearModel(
        name=NAME,
        A=A,
        B=B,
        C=C,
        D=D,
        states=STATES,
        inputs=INPUTS,
        outputs=OUTPUTS,
        speed=speed,
        parameters=P,
        convention="iso",
    )


# ---------------------------------------------------------------- steady states
@dataclass(frozen=True, eq=False)
class SteadyState:
    """A steady state (``β̇ = ṙ = 0``) of the single-track model.

    Attributes
    ----------
    model : str
        ``"nonlinear"`` (magic-formula tyres, finite angles) or ``"linear"``.
    speed : float
        Forward speed [m/s].
    beta, r : float
        Sideslip angle [rad] and yaw rate [rad/s].
    delta_F, delta_R : float
        Steering angles [rad].
    a_y : float
        Lateral acceleration [m/s²] (body y axis).
    alpha_F, alpha_R : float
        Axle slip angles [rad].
    F_F, F_R : float
        Axle lateral forces perpendicular to the wheels [N].
    residual : float
        Largest scaled residual of the steady-state equations (dimensionless: ``β̇ v / g``
        and ``ṙ I_z / (m g l)``); 0 for the linear model's closed solution.
    parameters : Parameters
        Parameter set used.
    """

    model: str
    speed: float
    beta: float
    r: float
    delta_F: float
    delta_R: float
    a_y: float
    alpha_F: float
    alpha_R: float
    F_F: float
    F_R: float
    residual: float
    parameters: Parameters

    @property
    def x(self) -> FloatArray:
        """State ``[beta, r]``, shape ``(2,)``."""
        return np.array([self.beta, self.r])

    @property
    def u(self) -> FloatArray:
        """Input ``[delta_F, delta_R]``, shape ``(2,)``."""
        return np.array([self.delta_F, self.delta_R])

    @property
    def a_y_g(self) -> float:
        """Lateral acceleration in units of standard gravity [g]."""
        return self.a_y / GRAVITY


def linear_steady_state(
    params: Parameters, v: float, *, delta_F: float = 0.0, delta_R: float = 0.0
) -> SteadyState:
    """Steady state of the *linear* single-track model, ``x = −A⁻¹ B u``.

    Uses :func:`rwsteer.models.linearize` (``"bicycle"``); slip angles are the linear
    ``α_F = δ_F − β − a r / v``, ``α_R = δ_R − β + b r / v``, forces ``C α``.

    Raises
    ------
    SteadyStateError
        At the critical speed of an oversteering machine (``A`` singular).
    """
    P = _validate.instance("params", params, Parameters)
    speed = validate_speed(v)
    u = np.array([_angle(delta_F, "delta_F"), _angle(delta_R, "delta_R")])
    lm = linearize("bicycle", speed, P)
    # det A = C_F C_R l (l + K v²) / (m I_z v²); compare with the scale of its terms.
    scale = abs(lm.A[0, 0] * lm.A[1, 1]) + abs(lm.A[0, 1] * lm.A[1, 0])
    if abs(np.linalg.det(lm.A)) <= 1e-12 * scale:
        raise SteadyStateError(
            f"the linear single-track model has no steady state at v = {speed!r} m/s: "
            "this is the critical speed of the oversteering machine (A is singular)"
        )
    x = -np.linalg.solve(lm.A, lm.B @ u)
    y = lm.C @ x + lm.D @ u
    beta, r = float(x[0]), float(x[1])
    alpha_F = float(u[0]) - beta - P.a * r / speed
    alpha_R = float(u[1]) - beta + P.b * r / speed
    return SteadyState(
        model="linear",
        speed=speed,
        beta=beta,
        r=r,
        delta_F=float(u[0]),
        delta_R=float(u[1]),
        a_y=float(y[2]),
        alpha_F=alpha_F,
        alpha_R=alpha_R,
        F_F=P.C_F * alpha_F,
        F_R=P.C_R * alpha_R,
        residual=0.0,
        parameters=P,
    )


def _scaled_f(s: SymbolicSystem, P: dict[str, ca.SX]) -> ca.SX:
    """Steady-state residual ``[β̇ v / g, ṙ I_z / (m g l)]``: same zeros as ``f``, O(1)."""
    wheelbase = P["a"] + P["b"]
    return ca.vertcat(s.f[0] * s.v / GRAVITY, s.f[1] * P["I_z"] / (P["m"] * GRAVITY * wheelbase))


@dataclass(frozen=True)
class _Problem:
    """``G(z, q; v, p) = 0`` with its Newton rootfinder and Jacobians for continuation."""

    solver: Any  # casadi rootfinder: (z_guess, [q; v; p]) -> z
    residual: Any  # casadi Function: (z, [q; v; p]) -> (G, dG/dz, dG/dq, [α_F; α_R])
    nz: int
    nq: int


def _rootfinder_options() -> dict[str, Any]:
    return {
        "abstol": 1e-13,
        "abstolStep": 1e-15,
        "max_iter": 25,
        "error_on_fail": False,
        "show_eval_warnings": False,
    }


@cache
def _problem(kind: str) -> _Problem:
    """``"steer"``: z = x, q = u. ``"ay-front"``/``"ay-rear"``: z = [x; δ], q = a_y."""
    s = nonlinear_system()
    P = {n: s.p[k] for k, n in enumerate(Parameters.symbols())}
    G = _scaled_f(s, P)
    slips = s.h[3:5]
    if kind == "steer":
        z, q = s.x, s.u
        Gz = G
    else:
        delta = ca.SX.sym("delta")
        target = ca.SX.sym("a_y_target")
        u_sub = ca.vertcat(delta, 0) if kind == "ay-front" else ca.vertcat(0, delta)
        a_y = s.h[2]
        Gz = ca.substitute(ca.vertcat(G, (a_y - target) / GRAVITY), s.u, u_sub)
        slips = ca.substitute(slips, s.u, u_sub)
        z, q = ca.vertcat(s.x, delta), target
    par = ca.vertcat(q, s.v, s.p)
    g_fun = ca.Function(f"nonlinear_bicycle_{kind.replace('-', '_')}_residual", [z, par], [Gz])
    solver = ca.rootfinder(
        f"nonlinear_bicycle_{kind.replace('-', '_')}_steady_state",
        "newton",
        g_fun,
        _rootfinder_options(),
    )
    residual = ca.Function(
        f"nonlinear_bicycle_{kind.replace('-', '_')}_residual_jacobians",
        [z, par],
        [
            ca.densify(Gz),
            ca.densify(ca.jacobian(Gz, z)),
            ca.densify(ca.jacobian(Gz, q)),
            ca.densify(slips),
        ],
    )
    return _Problem(solver=solver, residual=residual, nz=int(z.numel()), nq=int(q.numel()))


class _BranchEndError(Exception):
    """Continuation could not advance: the branch folds back (tyre saturation)."""

    def __init__(self, z: FloatArray, q: FloatArray) -> None:
        super().__init__("branch end")
        self.z = z
        self.q = q


def _z_ok(z: FloatArray, kind: str) -> bool:
    if not np.all(np.isfinite(z)) or abs(float(z[0])) >= _HALF_PI - 1e-9:
        return False
    return kind == "steer" or abs(float(z[2])) < _HALF_PI - 1e-9


def _newton(prob: _Problem, kind: str, z_guess: FloatArray, par: FloatArray) -> FloatArray | None:
    """One Newton solve; ``None`` unless it converged to a finite admissible point."""
    z = np.asarray(prob.solver(z_guess, par).full(), dtype=float).reshape(-1)
    if not _z_ok(z, kind):
        return None
    out = prob.residual(z, par)
    G = np.asarray(out[0].full(), dtype=float).reshape(-1)
    if not np.all(np.isfinite(G)) or float(np.max(np.abs(G))) > _RESIDUAL_TOL:
        return None
    # Slip beyond 90° would mean the wheel rolls backwards: outside the tyre model.
    slips = np.asarray(out[3].full(), dtype=float).reshape(-1)
    if float(np.max(np.abs(slips))) >= _HALF_PI:
        return None
    return z


def _follow(
    kind: str,
    z0: FloatArray,
    q0: FloatArray,
    q1: FloatArray,
    fixed: FloatArray,
    zscale: FloatArray,
    *,
    max_steps: int = 2000,
    min_step: float = 1e-7,
    max_change: float = 0.02,
) -> FloatArray:
    """Follow the solution of ``G(z, q) = 0`` from ``(z0, q0)`` to ``q1``.

    Natural-parameter continuation in ``q(s) = q0 + s (q1 − q0)``, ``s ∈ [0, 1]``: the
    tangent ``dz/ds = −G_z⁻¹ G_q (q1 − q0)`` predicts (at the origin it is exactly the
    linear steady state), Newton corrects. Steps change no scaled unknown by more than
    ``max_change`` (0.02 rad, about 1°), and a step is accepted when Newton converges and
    its correction is at most a quarter of the predicted change (so that it cannot jump
    to another branch); otherwise the step is halved. Raises :class:`_BranchEndError`
    with the last point reached when the step falls below ``min_step`` (a fold, where
    the tangent grows without bound).
    """
    prob = _problem(kind)
    dq = q1 - q0
    s, h = 0.0, 1.0
    z, q = z0.copy(), q0.copy()
    for _ in range(max_steps):
        if s >= 1.0:
            return z
        h = min(h, 1.0 - s)
        par_now = np.concatenate([q, fixed])
        _, Jz, Jq, _ = (np.asarray(M.full(), dtype=float) for M in prob.residual(z, par_now))
        try:
            tangent = -np.linalg.solve(Jz, Jq @ dq)
        except np.linalg.LinAlgError:
            tangent = np.full(z.shape, np.nan)
        accepted = False
        if np.all(np.isfinite(tangent)):
            speed = float(np.max(np.abs(tangent / zscale)))  # scaled change per unit s
            if speed * h > max_change:
                h = max_change / speed
            q_new = q0 + (s + h) * dq if s + h < 1.0 else q1
            predicted = z + h * tangent
            z_new = _newton(prob, kind, predicted, np.concatenate([q_new, fixed]))
            if z_new is not None:
                correction = float(np.max(np.abs((z_new - predicted) / zscale)))
                if correction <= 0.25 * speed * h + 1e-12:
                    accepted = True
                    s = s + h if s + h < 1.0 else 1.0
                    z, q = z_new, q_new
                    h *= 2.0
        if not accepted:
            h *= 0.5
            if h < min_step:
                raise _BranchEndError(z, q)
    if s >= 1.0:
        return z
    raise _BranchEndError(z, q)


def _zscale(P: Parameters, v: float, nz: int) -> FloatArray:
    """Scale of ``[β, r, δ]``: rad, the yaw rate of a 1 rad kinematic turn, rad."""
    return np.array([1.0, v / P.l, 1.0][:nz])


def _make_steady_state(P: Parameters, v: float, x: FloatArray, u: FloatArray) -> SteadyState:
    pv = P.as_vector()
    xdot, y = (
        np.asarray(M.full(), dtype=float).reshape(-1) for M in dynamics_function()(x, u, v, pv)
    )
    residual = max(
        abs(float(xdot[0])) * v / GRAVITY, abs(float(xdot[1])) * P.I_z / (P.m * GRAVITY * P.l)
    )
    alpha_F, alpha_R = float(y[3]), float(y[4])
    return SteadyState(
        model="nonlinear",
        speed=v,
        beta=float(x[0]),
        r=float(x[1]),
        delta_F=float(u[0]),
        delta_R=float(u[1]),
        a_y=float(y[2]),
        alpha_F=alpha_F,
        alpha_R=alpha_R,
        F_F=float(tyre_force(P, alpha_F, "front")),
        F_R=float(tyre_force(P, alpha_R, "rear")),
        residual=residual,
        parameters=P,
    )


def steady_state(
    params: Parameters,
    v: float,
    *,
    delta_F: float = 0.0,
    delta_R: float = 0.0,
) -> SteadyState:
    """Steady state of the nonlinear model for given steering angles.

    Solves ``f(x, u) = 0`` for ``x = [β, r]`` with CasADi's Newton rootfinder. The first
    guess is the linear steady state (the continuation's tangent at straight running);
    the branch is then followed from straight running in steps of at most about 1° (see
    the module docstring), and every solve is accepted only if its scaled residual is
    below 1e-10.

    Parameters
    ----------
    params
        Parameter set.
    v
        Forward speed [m/s], finite and > 0.
    delta_F, delta_R
        Steering angles [rad], ``|δ| < π/2``.

    Returns
    -------
    SteadyState
        ``model == "nonlinear"``.

    Raises
    ------
    SteadyStateError
        No steady state on the branch from straight running: the steering lies beyond
        the tyres' saturation (the branch folds back, the machine would spin out).
    ParameterError
        Invalid parameters, speed or angles.
    """
    P = _validate.instance("params", params, Parameters)
    speed = validate_speed(v)
    u = np.array([_angle(delta_F, "delta_F"), _angle(delta_R, "delta_R")])
    fixed = np.concatenate([[speed], P.as_vector()])
    try:
        x = _follow("steer", np.zeros(2), np.zeros(2), u, fixed, _zscale(P, speed, 2))
    except _BranchEndError as end:
        reached = _make_steady_state(P, speed, end.z, end.q)
        raise SteadyStateError(
            f"no steady state of the nonlinear single-track model for delta_F = {u[0]:.6g} rad, "
            f"delta_R = {u[1]:.6g} rad at v = {speed!r} m/s: the tyres saturate; the branch from "
            f"straight running ends near delta_F = {end.q[0]:.6g} rad, delta_R = "
            f"{end.q[1]:.6g} rad, a_y = {reached.a_y_g:.4g} g (friction limit "
            f"{friction_limit(P) / GRAVITY:.4g} g)"
        ) from None
    return _make_steady_state(P, speed, x, u)


def steady_state_sweep(
    params: Parameters, v: float, deltas: ArrayLike, axle: str = "front"
) -> tuple[list[SteadyState], SteadyStateError | None]:
    """Steady states along a steering-angle sweep of one axle (the other held at zero).

    The branch is followed point by point from straight running, so the sweep costs
    little more than one :func:`steady_state` call per point. ``deltas`` must be
    monotonic and start at or beyond zero in the swept direction.

    Parameters
    ----------
    params
        Parameter set.
    v
        Forward speed [m/s].
    deltas
        Steering angles of ``axle`` [rad], shape ``(N,)``, monotonic, ``|δ| < π/2``.
    axle
        ``"front"`` or ``"rear"``.

    Returns
    -------
    states : list of SteadyState
        The steady states reached, in the order of ``deltas`` (shorter than ``deltas``
        when the branch ends).
    end : SteadyStateError or None
        Why the sweep stopped early (the branch folded back), else ``None``.
    """
    P = _validate.instance("params", params, Parameters)
    speed = validate_speed(v)
    k = _axle_index(axle)
    name = INPUTS[k]
    d = np.asarray(deltas, dtype=float).reshape(-1)
    for j, dj in enumerate(d):
        _angle(float(dj), f"deltas[{j}]")
    steps = np.diff(np.concatenate([[0.0], d]))
    if d.size and not (np.all(steps >= 0.0) or np.all(steps <= 0.0)):
        raise ParameterError(
            f"deltas must be monotonic and start at or beyond 0 in the swept direction; "
            f"got {d[:5].tolist()}{'...' if d.size > 5 else ''} rad"
        )
    fixed = np.concatenate([[speed], P.as_vector()])
    zscale = _zscale(P, speed, 2)
    out: list[SteadyState] = []
    z, q = np.zeros(2), np.zeros(2)
    for dj in d:
        q1 = np.zeros(2)
        q1[k] = dj
        try:
            z = _follow("steer", z, q, q1, fixed, zscale)
        except _BranchEndError as end:
            reached = _make_steady_state(P, speed, end.z, end.q)
            return out, SteadyStateError(
                f"the steady-state branch of {name} at v = {speed!r} m/s ends near "
                f"{name} = {end.q[k]:.6g} rad (a_y = {reached.a_y_g:.4g} g): the tyres saturate"
            )
        q = q1
        out.append(_make_steady_state(P, speed, z, q))
    return out, None


def steady_state_for_lateral_acceleration(
    params: Parameters, v: float, a_y: float, axle: str = "front"
) -> SteadyState:
    """Steady state with a target lateral acceleration, steering one axle.

    Solves ``f(x, u) = 0`` and ``a_y(x, u) = a_y*`` for ``[β, r, δ]`` (the other axle at
    zero) with the Newton rootfinder, continued in ``a_y`` from straight running.

    Parameters
    ----------
    params
        Parameter set.
    v
        Forward speed [m/s].
    a_y
        Target lateral acceleration [m/s²] (> 0 turns left); ``|a_y|`` below the friction
        limit :func:`friction_limit`.
    axle
        The steered axle, ``"front"`` or ``"rear"``.

    Raises
    ------
    ParameterError
        ``|a_y|`` at or beyond the friction limit, or other invalid input.
    SteadyStateError
        The branch from straight running folds back before reaching ``a_y`` (tyre
        saturation at the front/rear axle limits the steady-state ``a_y`` below μ g).
    """
    P = _validate.instance("params", params, Parameters)
    speed = validate_speed(v)
    k = _axle_index(axle)
    limit = friction_limit(P)
    target = _validate.real(
        "a_y", a_y, unit="m/s^2", allowed=f"|a_y| < {limit:.6g} (friction limit)"
    )
    if abs(target) >= limit:
        raise ParameterError(
            f"a_y = {target!r} m/s^2 is beyond the friction limit; allowed: |a_y| < "
            f"{limit:.6g} m/s^2 ({limit / GRAVITY:.4g} g from mu = {P.mu:g}, C_mf = {P.C_mf:g})"
        )
    kind = "ay-front" if k == 0 else "ay-rear"
    fixed = np.concatenate([[speed], P.as_vector()])
    try:
        z = _follow(kind, np.zeros(3), np.zeros(1), np.array([target]), fixed, _zscale(P, speed, 3))
    except _BranchEndError as end:
        raise SteadyStateError(
            f"no steady state with a_y = {target!r} m/s^2 steering the {axle} axle at "
            f"v = {speed!r} m/s: the steady-state branch ends (tyre saturation) near "
            f"a_y = {end.q[0] / GRAVITY:.4g} g, {INPUTS[k]} = {end.z[2]:.6g} rad"
        ) from None
    u = np.zeros(2)
    u[k] = z[2]
    return _make_steady_state(P, speed, z[:2], u)
