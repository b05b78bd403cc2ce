"""Explicit emulation gains, derived symbolically in CasADi.

Two laws (:data:`EmulationLaw`) share one structure; they differ only in the slip
angle whose aligning torque the motor renders.

``"virtual-axle"`` — the paper's law (Kis & Jánosi 2011, §3.2)
    The haptic motor reproduces at the hand wheel the aligning torque of a *virtual
    front-steered axle* in the machine's current state, plus a synthetic viscous
    friction ``d`` (given at the hand wheel):

    * virtual front wheel angle ``δ_F,virt = −s_R θ / i_S`` (it turns the machine the
      same way as the real rear wheels, ``δ_R = s_R θ / i_S``; ``s_R = −1`` for the
      ``iso`` convention, ``+1`` for the paper's);
    * virtual slip angle ``α_virt = δ_F,virt − β − a r / v`` with the controller's
      cornering-stiffness estimate ``Ĉ_F``;
    * felt torque ``τ_hw = (dδ_F,virt/dθ) · (−t Ĉ_F α_virt) / i_M − d θ̇`` (virtual work
      through the virtual linkage with the force-feedback ratio ``i_M``);
    * motor torque at the motor shaft ``τ_M = τ_hw / i_H``, and the voltage that makes
      the motor produce it with the inductance neglected,
      ``u = R τ_M / K_M + K_B φ̇`` (the back-EMF term only with compensation on).

``"front-axle"`` — the feel-matched law (``feel-emulation``)
    The same torque with the slip angle of the machine's *own* unsteered front axle,
    ``α_F = −β − a r / v``, in place of ``α_virt = α_F + δ_F,virt``. In any steady
    turn of a single-track vehicle the yaw and lateral balances give
    ``F_F = m b a_y / l`` whichever axle steers, so with ``Ĉ_F = C_F`` the driver holds
    ``τ_D = t F_F / i_M = t m b a_y / (l i_M)``: exactly the front-steered column's
    torque gradient :func:`rwsteer.models.front_torque_gradient` (``i_M = i_ST``) at
    every speed. The paper's extra term ``t Ĉ_F δ_F,virt / i_M`` is what breaks the
    match: in a steady turn of the rear-steered machine
    ``θ / i_S = (l + K v²) a_y / v²`` (``K`` the understeer gradient), which adds
    ``t Ĉ_F (l + K v²) a_y / (v² i_M)`` to the felt torque — +116 % of the torque
    gradient at 11 m/s on the reference machine, growing like ``1/v²`` at low speed.
    What the law leaves out: the hand-wheel angle is not fed back directly
    (``K_φ = 0``), so the on-centre stiffness comes only through the machine's
    response, and the felt inertia stays ``J_S + i_H² J_H`` (not emulated).

The gain is ``K = −∂u/∂x`` in the ``sbw`` state order ``[beta, r, phi_dot, phi]``
(python-control's convention ``u = −K x``), obtained with :func:`casadi.jacobian` in
the named function ``emulation_gain(v, C_F_hat, d, p) -> K``. For ``sbw-full`` the
current is not fed back (gain 0 on ``i``).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Final, Literal, get_args

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..models._casadi_call import evaluate_dense
from ..models.parameters import ParameterError, Parameters, parameter_specs, validate_speeds
from ..models.symbolic import check_convention, parameter_symbols, rear_steer_sign

__all__ = [
    "EMULATION_LAWS",
    "EmulationLaw",
    "back_emf_damping",
    "emulation_gain",
    "emulation_gain_function",
    "emulation_gains",
    "emulation_voltage_expression",
]

FloatArray = NDArray[np.float64]

_C_F_SPEC = next(s for s in parameter_specs() if s.symbol == "C_F")  # range of C_F_hat

EmulationLaw = Literal["virtual-axle", "front-axle"]
"""Slip angle whose aligning torque is rendered: the paper's virtual front axle steered
by the hand wheel (``"virtual-axle"``) or the machine's own front axle (``"front-axle"``,
the feel-matched law); see the module docstring."""

EMULATION_LAWS: Final[tuple[EmulationLaw, ...]] = get_args(EmulationLaw)


def check_law(law: object) -> EmulationLaw:
    """Return ``law`` if it is an :data:`EmulationLaw` (exact match), else raise."""
    for name in EMULATION_LAWS:
        if isinstance(law, str) and law == name:
            return name
    raise ParameterError(f"law = {law!r} is unknown; allowed: {', '.join(EMULATION_LAWS)}")


def back_emf_damping(params: Parameters) -> float:
    """The motor's own back-EMF damping felt at the hand wheel, ``K_M K_B i_H² / R``.

    This is the damping an uncompensated motor adds (2.18 N m s/rad on the reference
    machine) and the default synthetic damping of the emulation designs: with back-EMF
    compensation on, ``d = back_emf_damping(params)`` restores the feel of the bare
    motor while keeping the damping an explicit, tunable parameter.

    Returns
    -------
    float
        Damping at the hand wheel [N m s/rad].
    """
    return params.K_M * params.K_B * params.i_H**2 / params.R


def emulation_voltage_expression(
    convention: str = "iso",
    *,
    back_emf_compensation: bool = True,
    law: EmulationLaw = "virtual-axle",
) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """Symbolic emulation voltage law ``u(x; v, Ĉ_F, d, p)`` of an :data:`EmulationLaw`.

    Returns
    -------
    tuple
        ``(u, x, v, C_F_hat, d, p)``: the voltage [V] and its CasADi symbols, with
        ``x = [beta, r, phi_dot, phi]``.
    """
    check_convention(convention)
    law = check_law(law)
    p, P = parameter_symbols()
    beta, r, phi_dot, phi = (ca.SX.sym(n) for n in ("beta", "r", "phi_dot", "phi"))
    x = ca.vertcat(beta, r, phi_dot, phi)
    v, C_F_hat, d = ca.SX.sym("v"), ca.SX.sym("C_F_hat"), ca.SX.sym("d")
    s_R = rear_steer_sign(convention)
    theta, theta_dot = phi / P["i_H"], phi_dot / P["i_H"]
    ddelta_dtheta = -s_R / P["i_S"]  # virtual front wheel angle per hand-wheel angle
    alpha_front = -beta - P["a"] * r / v  # slip of the machine's own (unsteered) front axle
    alpha = ddelta_dtheta * theta + alpha_front if law == "virtual-axle" else alpha_front
    kingpin_moment = -P["t"] * C_F_hat * alpha
    tau_hw = (ddelta_dtheta * P["i_S"]) * kingpin_moment / P["i_M"] - d * theta_dot
    tau_M = tau_hw / P["i_H"]
    u = P["R"] * tau_M / P["K_M"]
    if back_emf_compensation:
        u = u + P["K_B"] * phi_dot
    return u, x, v, C_F_hat, d, p


@lru_cache(maxsize=8)
def emulation_gain_function(
    convention: str = "iso",
    *,
    back_emf_compensation: bool = True,
    law: EmulationLaw = "virtual-axle",
) -> ca.Function:
    """Named CasADi function ``emulation_gain(v, C_F_hat, d, p) -> K`` (1×4, u = −K x).

    Inputs: speed [m/s], the controller's front cornering stiffness [N/rad], the
    synthetic viscous friction at the hand wheel [N m s/rad] and the parameter vector
    in :meth:`Parameters.symbols` order. The function of the ``"front-axle"`` law is
    named ``front_axle_emulation_gain``.
    """
    u, x, v, C_F_hat, d, p = emulation_voltage_expression(
        convention, back_emf_compensation=back_emf_compensation, law=law
    )
    K = -ca.jacobian(u, x)
    return ca.Function(
        "emulation_gain" if law == "virtual-axle" else "front_axle_emulation_gain",
        [v, C_F_hat, d, p],
        [ca.densify(K)],
        ["v", "C_F_hat", "d", "p"],
        ["K"],
    )


@lru_cache(maxsize=32)
def _mapped_gain_function(
    convention: str, back_emf_compensation: bool, law: EmulationLaw, n: int
) -> ca.Function:
    fn = emulation_gain_function(convention, back_emf_compensation=back_emf_compensation, law=law)
    return fn.map(n, "serial")


def _damping_array(damping: ArrayLike, n: int) -> FloatArray:
    """``damping`` as ``(n,)`` floats: a scalar or one value per speed, never booleans."""
    raw = np.asarray(damping)
    if raw.dtype == bool or raw.dtype.kind not in "iuf":
        raise ParameterError(
            f"damping = {damping!r} is not allowed; allowed: real numbers [N m s/rad], "
            "a scalar or one per speed"
        )
    if raw.ndim > 1 or (raw.ndim == 1 and raw.shape[0] not in (1, n)):
        raise ParameterError(
            f"damping has shape {raw.shape} for {n} speeds; allowed: a scalar or shape ({n},)"
        )
    return np.broadcast_to(raw.astype(float).reshape(-1), (n,)).copy()


def emulation_gains(
    params: Parameters,
    speeds: ArrayLike,
    damping: ArrayLike,
    *,
    C_F_hat: float | None = None,
    back_emf_compensation: bool = True,
    convention: str = "iso",
    full: bool = False,
    law: EmulationLaw = "virtual-axle",
) -> FloatArray:
    """Emulation gains at many speeds in one batched evaluation.

    Parameters
    ----------
    params
        Machine parameters (the controller uses their geometry and motor constants).
    speeds
        Forward speeds [m/s], shape ``(N,)``.
    damping
        Synthetic viscous friction at the hand wheel [N m s/rad], scalar or ``(N,)``.
    C_F_hat
        Controller's front cornering stiffness [N/rad]; ``params.C_F`` when omitted.
    back_emf_compensation
        Add ``K_B φ̇`` to the voltage (default on).
    convention
        Rear-steering sign convention of the plant, ``"iso"`` or ``"paper"``.
    full
        Append a zero gain on the current for the ``sbw-full`` plant.
    law
        The paper's ``"virtual-axle"`` law or the feel-matched ``"front-axle"`` law
        (module docstring).

    Returns
    -------
    numpy.ndarray
        Gains, shape ``(N, 4)`` (``(N, 5)`` with ``full``), ``u = −K x`` [V per state unit].
    """
    v = validate_speeds(speeds)
    d = _damping_array(damping, v.shape[0])
    _validate.in_range_entries("damping", d, indexed=np.ndim(damping) > 0)
    c = _C_F_SPEC.check(params.C_F if C_F_hat is None else C_F_hat, name="C_F_hat")
    n = v.shape[0]
    fn = _mapped_gain_function(convention, back_emf_compensation, check_law(law), n)
    p = np.tile(np.asarray(params.as_vector()).reshape(-1, 1), (1, n))
    (out,) = evaluate_dense(fn, [v.reshape(1, n), np.full((1, n), float(c)), d.reshape(1, n), p])
    K: FloatArray = out.reshape(n, 4)  # (1, 4n) row of the mapped gains
    if full:
        K = np.hstack([K, np.zeros((n, 1))])
    return K


def emulation_gain(
    params: Parameters,
    speed: float,
    damping: float,
    *,
    C_F_hat: float | None = None,
    back_emf_compensation: bool = True,
    convention: str = "iso",
    full: bool = False,
    law: EmulationLaw = "virtual-axle",
) -> FloatArray:
    """Emulation gain at one speed, ``u = −K x`` with ``x = [beta, r, phi_dot, phi]``.

    See :func:`emulation_gains` for the parameters. Returns shape ``(4,)`` (``(5,)``
    with ``full``).

    Examples
    --------
    >>> from rwsteer.models import Parameters
    >>> from rwsteer.design import emulation_gain
    >>> K = emulation_gain(Parameters.reference(), 10.0, damping=0.5)
    >>> K.shape
    (4,)
    """
    K: FloatArray = emulation_gains(
        params,
        [speed],
        damping,
        C_F_hat=C_F_hat,
        back_emf_compensation=back_emf_compensation,
        convention=convention,
        full=full,
        law=law,
    )[0]
    return K
