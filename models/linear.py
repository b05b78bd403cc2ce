"""Immutable linear models evaluated from the symbolic Jacobians.

:func:`linearize` gives one :class:`LinearModel` at one speed; :func:`linearize_sweep`
evaluates the same named CasADi function for many speeds (and optionally many
parameter sets) in one call through :meth:`casadi.Function.map` and returns a
:class:`LinearSweep` of stacked matrices.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ._casadi_call import evaluate_dense
from .parameters import (
    ParameterError,
    Parameters,
    parameters_or_reference,
    validate_speed,
    validate_speeds,
)
from .symbolic import STATE_UNITS, check_convention, check_system, symbolic_system

__all__ = ["LinearModel", "LinearSweep", "linearize", "linearize_sweep", "sorted_poles"]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def _frozen(a: ArrayLike) -> FloatArray:
    arr = np.array(a, dtype=float, copy=True)
    arr.flags.writeable = False
    return arr


def sorted_poles(eigenvalues: ArrayLike) -> ComplexArray:
    """Sort eigenvalues along the last axis by descending real part, then imaginary part.

    The first entry is then the least stable pole (its real part is the spectral
    abscissa). Works on stacked arrays of shape ``(..., n)``.
    """
    ev = np.asarray(eigenvalues, dtype=complex)
    order = np.lexsort((-ev.imag, -ev.real), axis=-1)
    return np.take_along_axis(ev, order, axis=-1)


@dataclass(frozen=True, eq=False)
class LinearModel:
    """Continuous-time linear model ``ẋ = A x + B u``, ``y = C x + D u`` at one speed.

    Attributes
    ----------
    name : str
        System name (see :data:`rwsteer.models.SYSTEMS`).
    A, B, C, D : numpy.ndarray
        Read-only matrices, shapes ``(n, n)``, ``(n, m)``, ``(p, n)``, ``(p, m)``.
    states, inputs, outputs : tuple of str
        Names in vector order; units in :attr:`units`.
    speed : float
        Forward speed [m/s].
    parameters : Parameters
        Parameter set the model was evaluated with.
    convention : str
        Rear-steering sign convention, ``"iso"`` or ``"paper"``.
    """

    name: str
    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    speed: float
    parameters: Parameters
    convention: str = "iso"
    units: dict[str, str] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        A, B, C, D = (_frozen(M) for M in (self.A, self.B, self.C, self.D))
        n, m, p = len(self.states), len(self.inputs), len(self.outputs)
        for label, M, shape in (
            ("A", A, (n, n)),
            ("B", B, (n, m)),
            ("C", C, (p, n)),
            ("D", D, (p, m)),
        ):
            if M.shape != shape:
                raise ValueError(f"{label} has shape {M.shape}, expected {shape}")
        for label, M in (("A", A), ("B", B), ("C", C), ("D", D)):
            object.__setattr__(self, label, M)
        object.__setattr__(self, "states", tuple(self.states))
        object.__setattr__(self, "inputs", tuple(self.inputs))
        object.__setattr__(self, "outputs", tuple(self.outputs))
        object.__setattr__(
            self, "units", {k: STATE_UNITS[k] for k in (*self.states, *self.inputs, *self.outputs)}
        )

    def poles(self) -> ComplexArray:
        """Eigenvalues of ``A`` [1/s], least stable first (see :func:`sorted_poles`)."""
        return sorted_poles(np.linalg.eigvals(self.A))

    def index(self, name: str) -> int:
        """Position of a state in the state vector."""
        try:
            return self.states.index(name)
        except ValueError:
            raise ValueError(
                f"state {name!r} is not in {self.name}; states: {', '.join(self.states)}"
            ) from None

    def input_index(self, name: str) -> int:
        """Position of an input in the input vector."""
        try:
            return self.inputs.index(name)
        except ValueError:
            raise ValueError(
                f"input {name!r} is not in {self.name}; inputs: {', '.join(self.inputs)}"
            ) from None

    def to_control(self) -> Any:
        """The model as a :class:`control.StateSpace` with named states, inputs, outputs."""
        import control

        return control.ss(
            self.A,
            self.B,
            self.C,
            self.D,
            # python-control refuses '.' in system names (it marks subsystem signals)
            name=f"{self.name}@{self.speed:g}m/s".replace(".", "p"),
            states=list(self.states),
            inputs=list(self.inputs),
            outputs=list(self.outputs),
        )


@dataclass(frozen=True, eq=False)
class LinearSweep(Sequence[LinearModel]):
    """Linear models of one system at many operating points, as stacked arrays.

    Attributes
    ----------
    speeds : numpy.ndarray
        Forward speeds [m/s], shape ``(N,)``.
    A, B, C, D : numpy.ndarray
        Stacked read-only matrices, shapes ``(N, n, n)``, ``(N, n, m)``, ``(N, p, n)``,
        ``(N, p, m)``.
    parameters : tuple of Parameters
        One parameter set per point (the same object repeated for a plain speed sweep).
    """

    name: str
    speeds: FloatArray
    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    parameters: tuple[Parameters, ...]
    convention: str = "iso"

    def __post_init__(self) -> None:
        for label in ("speeds", "A", "B", "C", "D"):
            object.__setattr__(self, label, _frozen(getattr(self, label)))

    def __len__(self) -> int:
        return int(self.speeds.shape[0])

    def __getitem__(self, k: int) -> LinearModel:  # type: ignore[override]
        if not isinstance(k, int | np.integer):
            raise TypeError("LinearSweep indices must be integers")
        return LinearModel(
            name=self.name,
            A=self.A[k],
            B=self.B[k],
            C=self.C[k],
            D=self.D[k],
            states=self.states,
            inputs=self.inputs,
            outputs=self.outputs,
            speed=float(self.speeds[k]),
            parameters=self.parameters[k],
            convention=self.convention,
        )

    def __iter__(self) -> Iterator[LinearModel]:
        return (self[k] for k in range(len(self)))

    def poles(self) -> ComplexArray:
        """Eigenvalues of every ``A``, shape ``(N, n)``, least stable first per row."""
        return sorted_poles(np.linalg.eigvals(self.A))

    def spectral_abscissa(self) -> FloatArray:
        """Largest real part of the poles at each point [1/s], shape ``(N,)``."""
        abscissa: FloatArray = np.linalg.eigvals(self.A).real.max(axis=-1)
        return abscissa


@lru_cache(maxsize=64)
def _mapped(name: str, convention: str, n: int) -> ca.Function:
    fn = symbolic_system(name, convention).linearization()
    return fn if n == 1 else fn.map(n, "serial")


def _evaluate(
    name: str, convention: str, speeds: FloatArray, pmat: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Evaluate the linearisation for N points; returns stacked (N, r, c) arrays."""
    n = speeds.shape[0]
    fn = _mapped(name, convention, n)
    out = evaluate_dense(fn, [speeds.reshape(1, n), pmat.T])
    result = []
    for arr in out:
        rows, cols = arr.shape[0], arr.shape[1] // n
        result.append(arr.reshape(rows, n, cols).transpose(1, 0, 2))
    A, B, C, D = result
    return A, B, C, D


def parameters_text(params: Parameters, symbols: Sequence[str] | None = None) -> str:
    """``'m=16000, I_z=60000, ...'``: parameter values for a one-line message.

    Package-internal. ``symbols`` selects and orders the parameters (all when omitted).
    """
    names = Parameters.symbols() if symbols is None else tuple(symbols)
    return ", ".join(f"{n}={getattr(params, n):.6g}" for n in names)


def _guard(
    system: str,
    convention: str,
    speeds: FloatArray,
    plist: Sequence[Parameters],
    matrices: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
) -> None:
    """Raise :class:`~rwsteer.errors.NumericalError` if a linear model is not finite."""
    for label, M in zip(("A", "B", "C", "D"), matrices, strict=True):
        finite = np.isfinite(M).all(axis=(1, 2))
        if not finite.all():
            k = int(np.argmin(finite))
            used = symbolic_system(system, convention).depends_on()
            _validate.finite_result(
                f"{system} linear model {label}",
                M[k],
                where=f"speed {speeds[k]:.6g} m/s",
                cause=f"parameters {parameters_text(plist[k], used)}",
            )


def linearize(
    system: str,
    speed: float,
    params: Parameters | None = None,
    *,
    convention: str = "iso",
) -> LinearModel:
    """Linear model of a system at straight running and one forward speed.

    Parameters
    ----------
    system
        One of :data:`rwsteer.models.SYSTEMS`.
    speed
        Forward speed [m/s], finite and > 0.
    params
        Parameter set; the built-in reference machine when omitted.
    convention
        ``"iso"`` (``δ_R = −θ/i_S``, default) or ``"paper"`` (``δ_R = +θ/i_S``).

    Returns
    -------
    LinearModel
        Matrices from the CasADi Jacobians of the symbolic equations.

    Raises
    ------
    ParameterError
        Unknown system or convention, or a speed outside its admissible range.
    NumericalError
        A matrix entry is not finite (the last guard; the admissible ranges of the
        parameters and the speed are chosen so that it does not happen).

    Examples
    --------
    >>> from rwsteer.models import linearize
    >>> lm = linearize("rws-column", 10.0)
    >>> lm.states
    ('beta', 'r', 'theta_dot', 'theta')
    >>> bool(lm.poles()[0].real > 0)  # free rear-steered hand wheel is unstable
    True
    """
    check_system(system)
    check_convention(convention)
    v = validate_speed(speed)
    P = parameters_or_reference(params)
    A, B, C, D = _evaluate(system, convention, np.array([v]), np.array([P.as_vector()]))
    _guard(system, convention, np.array([v]), (P,), (A, B, C, D))
    sym = symbolic_system(system, convention)
    return LinearModel(
        name=system,
        A=A[0],
        B=B[0],
        C=C[0],
        D=D[0],
        states=sym.states,
        inputs=sym.inputs,
        outputs=sym.outputs,
        speed=v,
        parameters=P,
        convention=convention,
    )


def linearize_sweep(
    system: str,
    speeds: ArrayLike,
    params: Parameters | Sequence[Parameters] | None = None,
    *,
    convention: str = "iso",
) -> LinearSweep:
    """Linear models at many speeds (and parameter sets) in one batched evaluation.

    Parameters
    ----------
    system
        One of :data:`rwsteer.models.SYSTEMS`.
    speeds
        Forward speeds [m/s], shape ``(N,)``; each finite and > 0.
    params
        One parameter set for all speeds, or a sequence of ``N`` sets (one per speed,
        for Monte-Carlo studies); the reference machine when omitted.
    convention
        ``"iso"`` (default) or ``"paper"``.

    Returns
    -------
    LinearSweep
        Stacked matrices, ``A.shape == (N, n, n)``.

    Raises
    ------
    ParameterError
        Unknown system or convention, a speed outside its admissible range, or a
        parameter list of the wrong length.
    NumericalError
        A matrix entry is not finite at some point (the message names the speed and
        the parameters the system uses).
    """
    check_system(system)
    check_convention(convention)
    v = validate_speeds(speeds)
    if params is None or isinstance(params, Parameters):
        P = parameters_or_reference(params)
        plist: tuple[Parameters, ...] = (P,) * v.shape[0]
        pmat = np.tile(np.asarray(P.as_vector()), (v.shape[0], 1))
    else:
        plist = tuple(parameters_or_reference(p) for p in params)
        if len(plist) != v.shape[0]:
            raise ParameterError(
                f"params has {len(plist)} parameter sets for {v.shape[0]} speeds; "
                "allowed: one set, or one per speed"
            )
        pmat = np.array([p.as_vector() for p in plist])
    A, B, C, D = _evaluate(system, convention, v, pmat)
    _guard(system, convention, v, plist, (A, B, C, D))
    sym = symbolic_system(system, convention)
    return LinearSweep(
        name=system,
        speeds=v,
        A=A,
        B=B,
        C=C,
        D=D,
        states=sym.states,
        inputs=sym.inputs,
        outputs=sym.outputs,
        parameters=plist,
        convention=convention,
    )
