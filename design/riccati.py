"""Continuous-time algebraic Riccati and Lyapunov equations, one system or many at once.

The generic numerics behind the LQR designs of :mod:`rwsteer.design.lqr` (kept apart
from them as python-control keeps its matrix equations apart from its state-feedback
designs). Nothing here knows about the steer-by-wire plant: the functions take any
``A``, ``B``, ``Q``, ``R``, ``N`` and follow python-control's convention **u = −K x**.

Problem
-------
For ``ẋ = A x + B u`` minimise ``J = ∫ (xᵀ Q x + uᵀ R u + 2 xᵀ N u) dt`` with
``R ≻ 0`` and ``Q − N R⁻¹ Nᵀ ⪰ 0``. The optimal law is ``u = −K x`` with
``K = R⁻¹ (Bᵀ S + Nᵀ)``, where ``S = Sᵀ ⪰ 0`` is the stabilising solution of the
continuous algebraic Riccati equation (ARE)

    ``Aᵀ S + S A − (S B + N) R⁻¹ (Bᵀ S + Nᵀ) + Q = 0``

and the closed-loop poles are the eigenvalues ``E`` of ``A − B K`` (all in the open
left half-plane).

Solvers
-------
* :func:`lqr` solves one ARE with :func:`scipy.linalg.solve_continuous_are` (generalised
  Schur method on the extended pencil, with the cross term ``s = N``) in balanced
  coordinates, after the PBH test and with the acceptance rules below.
* :func:`lqr_batch` solves ``M`` AREs without a Python loop over the points, in up to
  three stages, each on the points the previous one rejected:

  1. single input (``m = 1``): spectral factorisation. The closed-loop poles are the
     stable roots of the symmetric root locus ``p(s) p(−s) + n(−s)ᵀ Q̃ n(s) / r`` (an
     even polynomial, so a degree-``n`` polynomial in ``s²`` whose roots are batched
     ``n × n`` companion eigenvalues), the gain follows from the closed-loop
     polynomial by Ackermann's formula and ``S`` from one Lyapunov solve (the cost of
     that gain, which is a Newton–Kleinman step). A point is accepted only at
     rounding-level residual (after at most one extra Newton step); the derivation is
     in ``_single_input_solution``.
  2. the batched eigen-decomposition of the stacked Hamiltonian matrices
     ``H = [[Ã, −B R⁻¹ Bᵀ], [−Q̃, −Ãᵀ]]`` (``Ã = A − B R⁻¹ Nᵀ``, ``Q̃ = Q − N R⁻¹ Nᵀ``)
     gives the stable invariant subspace ``[U₁; U₂]`` and ``S = U₂ U₁⁻¹``;
     Newton–Kleinman steps then polish ``S`` to rounding level.
  3. point by point as :func:`lqr` does (scipy, then Newton polish), after the PBH
     test below.

  Above 12 states only stage 3 is used (size rule below). Lyapunov equations are
  solved as batched linear systems in the ``n(n+1)/2`` entries of the symmetric
  unknown. Every point is checked (scaled ARE residual, closed-loop stability margin;
  below), and :class:`LqrBatchInfo` reports which stage solved which point.

Size rule
---------
The batched stages build, per point, dense matrices whose size grows like a power of
``n``: the Lyapunov operator on the symmetric unknowns is ``(n(n+1)/2)²`` (100 entries
for ``n = 4``, 4.3·10⁶ for ``n = 64``; the full Kronecker pattern the operator used
to be assembled from was ``n²`` times that, 132 GiB at ``n = 64``). They are used for
``n <= 12`` (``_BATCH_MAX_N``), where they are faster than scipy point by point (the
steer-by-wire plants have ``n = 4`` or ``5``; the measurement is in the docstring of
``_BATCH_MAX_N``), and the Lyapunov operators are built in chunks of at most 64 MB
whatever ``M``. Above it every point is solved by
:func:`scipy.linalg.solve_continuous_are` and every Lyapunov equation by
:func:`scipy.linalg.solve_continuous_lyapunov` (Bartels–Stewart: ``O(n³)`` time and
``O(n²)`` memory per point; three points at ``n = 200`` take about 32 MB).

Scaling, acceptance and diagnosis
---------------------------------
Every problem is first brought to balanced coordinates ``x = T x̂`` with a diagonal
``T`` of powers of two (so the transformation is exact): the Hamiltonian
``H = [[Ã, −G], [−Q̃, −Ãᵀ]]`` (``G = B R⁻¹ Bᵀ``) is balanced under the symplectic
similarity ``diag(T, T⁻¹)`` by Osborne's iteration, the one behind LAPACK's
``dgebal``, in the paired form of Benner's symplectic balancing (``_symplectic_scaling``:
each state's row and column sums within a factor 64, enough to remove differences of
units of many orders of magnitude). All stages solve the transformed problem
``(T⁻¹ A T, T⁻¹ B, T Q T, R, T N)``, whose solution is ``Ŝ = T S T`` with the gain
``K̂ = K T``, and the results are transformed back exactly.

A solution is accepted only if

* its relative residual *in the balanced coordinates*,
  ``‖Res‖_F / (2 ‖Âᵀ Ŝ‖_F + ‖(Ŝ B̂ + N̂) R⁻¹ (B̂ᵀ Ŝ + N̂ᵀ)‖_F + ‖Q̂‖_F)`` (the residual
  divided by the sizes of the terms that make it up, so rounding in forming it is of
  order the machine epsilon), is at most ``rtol``. The same quantity in the original
  coordinates is dominated by the states with the largest entries: the entries of
  ``S`` that belong to a state measured in tiny units can be wrong by tens of per cent
  at a residual of ``1e-15``, while in balanced coordinates every state counts;
* every closed-loop pole has ``Re E < −2.2·10⁻¹³ ω`` with ``ω = ‖Ĥ‖_F``, the norm of
  the balanced Hamiltonian (``_STABILITY_MARGIN``, a thousand times the rounding level
  ``ε ω`` of its eigenvalues): a margin relative to the size of the problem rather than
  ``Re E < 0``, since a pole at ``−1e-15`` of a problem with ``ω = 40`` is a pole on
  the imaginary axis computed with rounding errors. (It is not wider because stiff
  problems have genuine slow poles many decades below ``ω``.)

Both rules apply to every stage, the scipy fallback included.

A point that no stage can solve is diagnosed by the Popov–Belevitch–Hautus (PBH) test
on the balanced blocks: for each eigenvalue ``λ`` of ``Ã`` with
``Re λ >= −2.2·10⁻¹³ ω`` the smallest singular value of ``[Ã − λI, G]`` (the input
moves the mode: ``(A, B)`` stabilisable), and for each with ``|Re λ| <= 2.2·10⁻¹³ ω``
that of ``[Ã − λI; Q̃]`` (the weight sees the mode, which would otherwise stay a
closed-loop pole on the axis). A value at most ``2.2·10⁻¹³ ω`` (``_PBH_TOL``) gives
the :class:`RiccatiError` that names the point, the mode, the states it lives in and
what to change; otherwise the error says why the solvers failed. ``G`` and ``Q̃`` have
the null spaces of ``Bᵀ`` and ``Q̃^{1/2}`` and, like ``Ã``, scale with one over the
time unit, so the test does not depend on it. The test explains failures but never
refuses a solution: a stabilising solution with the margin exists only for a
stabilisable problem without unobservable modes on the axis (for such a mode,
``Ã v = λ v``, ``Q̃ v = 0`` and ``Re λ = 0``, the ARE gives ``G S v = 0``, so ``λ``
stays a closed-loop pole), and relative to ``ω`` the PBH measure of a slow mode of a
stiff problem can be tiny although the mode is well controllable and the solution
fine (random machines with every parameter spread over three decades: ``1e-13 ω``
and less, at residuals of ``1e-16``). An unobservable mode off the axis is admissible:
the stabilising solution moves an unstable one to its mirror image ``−λ̄`` at least
cost (the minimum-energy regulator of ``Q = 0``) and leaves a stable one in place.

Package-internal entry points
-----------------------------
:func:`psd_weight` and :func:`solve_stacked` are not in ``__all__``: they let a design
that builds admissible weights itself (:func:`rwsteer.design.feel_lqr_design`) check a
state weight the same way and skip the second validation of the stacked problem.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass
from typing import Final, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import bounded, finite_array, integer
from ..errors import ParameterError, RiccatiError
from ..models.linear import sorted_poles
from ._linalg import poly_from_roots

__all__ = [
    "LqrBatchInfo",
    "RiccatiError",
    "lqr",
    "lqr_batch",
    "lyapunov_batch",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

_SYMMETRY_RTOL: Final = 1e-10
"""Largest accepted ``max|Q − Qᵀ| / max|Q|`` (and for ``R``): rounding, not asymmetry."""

_PSD_RTOL: Final = 1e-10
"""Accepted negative eigenvalue of ``Q − N R⁻¹ Nᵀ`` relative to ``‖Q‖₂ + ‖N R⁻¹ Nᵀ‖₂``."""

_R_COND_MAX: Final = 1e12
"""Largest accepted condition number of ``R`` (beyond it ``R⁻¹`` is not meaningful)."""

_MAX_NEWTON_STEPS: Final = 5


# --------------------------------------------------------------------- validation
def _stack_shared(
    name: str, value: object, tail: tuple[int, int], M: int
) -> tuple[FloatArray, bool]:
    """``value`` as ``(1, *tail)`` (shared, flag ``True``) or ``(M, *tail)`` (stacked).

    A scalar is accepted for a ``(1, 1)`` tail (a single-input ``R``).
    """
    arr = finite_array(name, value)
    if arr.ndim == 0 and tail == (1, 1):
        arr = arr.reshape(1, 1)
    if arr.shape == tail:
        return arr[None], True
    if arr.shape == (M, *tail):
        return arr, False
    raise ParameterError(
        f"{name} has shape {arr.shape}; allowed: {tail} (shared) or {(M, *tail)} (stacked)"
        + (" or a scalar" if tail == (1, 1) else "")
    )


def _point(k: int, M: int) -> str:
    return f"[{k}]" if M > 1 else ""


def _check_symmetric(name: str, X: FloatArray, M: int | None = None) -> FloatArray:
    """Symmetrised ``X``; raises if it is not symmetric. ``M`` labels the points in the
    message (default: ``X.shape[0]``; a shared matrix checked once is labelled with the
    stack size it stands for)."""
    scale = np.abs(X).max(axis=(-2, -1))
    asym = np.abs(X - np.swapaxes(X, -1, -2)).max(axis=(-2, -1))
    bad = asym > _SYMMETRY_RTOL * np.maximum(scale, np.finfo(float).tiny)
    if bad.any():
        k = int(np.argmax(bad))
        raise ParameterError(
            f"{name}{_point(k, X.shape[0] if M is None else M)} is not symmetric: "
            f"max|{name} − {name}ᵀ| = {asym[k]:.3g} with max|{name}| = {scale[k]:.3g}; "
            f"allowed: symmetric (relative asymmetry <= {_SYMMETRY_RTOL:g})"
        )
    out: FloatArray = 0.5 * (X + np.swapaxes(X, -1, -2))
    return out


def psd_weight(name: str, value: object, n: int, M: int) -> FloatArray:
    """A state weight checked like ``Q`` in :func:`lqr_batch`: symmetric and ``⪰ 0``.

    Package-internal (not in ``__all__``).

    Parameters
    ----------
    name
        Name of the weight in messages, e.g. ``"Q"``.
    value
        Shared ``(n, n)`` or stacked ``(M, n, n)`` finite real matrices.
    n, M
        State dimension and number of points.

    Returns
    -------
    numpy.ndarray
        Symmetrised weight, shape ``(1, n, n)`` when shared (checked once) or
        ``(M, n, n)``.

    Raises
    ------
    ParameterError
        Wrong shape, non-finite entries, not symmetric or not positive semidefinite
        (the message names the first bad point of a stack).
    """
    q, _ = _stack_shared(name, value, (n, n), M)
    q = _check_symmetric(name, q, M)
    lam = np.linalg.eigvalsh(q)
    bad = lam[:, 0] < -_PSD_RTOL * np.abs(lam).max(axis=-1)
    if bad.any():
        k = int(np.argmax(bad))
        raise ParameterError(
            f"{name}{_point(k, M)} has a negative eigenvalue {lam[k, 0]:.6g}; "
            f"allowed: positive semidefinite ({name} ⪰ 0)"
        )
    return q


def _validate(
    A: object, B: object, Q: object, R: object, N: object | None
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Check and stack one problem or many; returns ``A, B, Q, R, N`` as ``(M, ...)``.

    Shared weights are checked once; the checks run over the stack only where a weight
    is stacked.
    """
    a = finite_array("A", A)
    if a.ndim == 2:
        a = a[None]
    if a.ndim != 3 or a.shape[1] != a.shape[2] or a.shape[1] == 0 or a.shape[0] == 0:
        raise ParameterError(
            f"A has shape {a.shape}; allowed: (n, n) or stacked (M, n, n) with n, M >= 1"
        )
    M, n = a.shape[0], a.shape[1]
    b = finite_array("B", B)
    if b.ndim == 2:
        b = b[None]
    if b.ndim == 1 and b.shape == (n,):  # a single input given as a vector
        b = b.reshape(1, n, 1)
    if b.ndim != 3 or b.shape[1] != n or b.shape[2] == 0:
        raise ParameterError(
            f"B has shape {b.shape}; allowed: (n, m) or stacked (M, n, m) with n = {n}, m >= 1"
        )
    if b.shape[0] == 1 and M > 1:
        b = np.broadcast_to(b, (M, n, b.shape[2])).copy()
    if b.shape[0] != M:
        raise ParameterError(f"B has {b.shape[0]} stacked matrices for {M} matrices A")
    m = b.shape[2]
    q, q_shared = _stack_shared("Q", Q, (n, n), M)
    q = _check_symmetric("Q", q, M)
    r, r_shared = _stack_shared("R", R, (m, m), M)
    r = _check_symmetric("R", r, M)
    if N is None:
        nn, n_shared = np.zeros((1, n, m)), True
    else:
        nn, n_shared = _stack_shared("N", N, (n, m), M)
    if not (q_shared and r_shared and n_shared):  # check every point
        q = np.broadcast_to(q, (M, n, n))
        r = np.broadcast_to(r, (M, m, m))
        nn = np.broadcast_to(nn, (M, n, m))

    lam_r = r[:, 0, :] if m == 1 else np.linalg.eigvalsh(r)
    bad_r = ~(lam_r[:, 0] > 0) | (lam_r[:, 0] * _R_COND_MAX < lam_r[:, -1])
    if bad_r.any():
        k = int(np.argmax(bad_r))
        raise ParameterError(
            f"R{_point(k, M)} has eigenvalues from {lam_r[k, 0]:.6g} to {lam_r[k, -1]:.6g}; "
            f"allowed: positive definite (R ≻ 0) with condition number <= {_R_COND_MAX:g}"
        )
    if m == 1:  # N R⁻¹ Nᵀ = N Nᵀ / r, rank one with the eigenvalue |N|² / r
        NRN = (nn @ np.swapaxes(nn, -1, -2)) / r
        norm_NRN = (nn[:, :, 0] ** 2).sum(axis=-1) / r[:, 0, 0]
    else:
        NRN = nn @ np.linalg.solve(r, np.swapaxes(nn, -1, -2))
        norm_NRN = np.abs(np.linalg.eigvalsh(0.5 * (NRN + np.swapaxes(NRN, -1, -2)))).max(-1)
    lam_q = np.linalg.eigvalsh(0.5 * ((q - NRN) + np.swapaxes(q - NRN, -1, -2)))
    # ‖Q‖₂; without a cross term Q − N R⁻¹ Nᵀ is Q (symmetric already), so reuse.
    norm_q = np.abs(lam_q if N is None else np.linalg.eigvalsh(q)).max(axis=-1)
    bad_q = lam_q[:, 0] < -_PSD_RTOL * (norm_q + norm_NRN)
    if bad_q.any():
        k = int(np.argmax(bad_q))
        what = "Q − N R⁻¹ Nᵀ" if N is not None else "Q"
        raise ParameterError(
            f"{what}{_point(k, M)} has a negative eigenvalue {lam_q[k, 0]:.6g}; "
            f"allowed: positive semidefinite ({what} ⪰ 0)"
        )
    q = np.broadcast_to(q, (M, n, n)).copy()
    r = np.broadcast_to(r, (M, m, m)).copy()
    nn = np.broadcast_to(nn, (M, n, m)).copy()
    return a, b, q, r, nn


# --------------------------------------------------------------------- scaling
_STABILITY_MARGIN: Final = 1000.0 * float(np.finfo(float).eps)
"""Accepted closed-loop poles: ``Re E < −_STABILITY_MARGIN · ω``, ``ω = ‖Ĥ‖_F``.

``ω`` is the Frobenius norm of the balanced Hamiltonian, an upper bound of every
closed-loop pole's modulus. Rounding in computing the eigenvalues of a matrix of that
size is about ``ε ω`` times the condition number of the eigenvalue (``ε = 2.2e-16``),
so a pole at ``−1e-15`` of a problem with ``ω = 40`` (the issue's hand-wheel
integrator) is a pole on the imaginary axis; the margin, 1000 times that rounding
level (``2.2e-13 ω``), refuses it. It is not larger on purpose: stiff problems have
genuine slow poles far below ``ω`` (random machines with parameters spread over
three decades each have slow closed-loop poles down to ``4e-14 ω``, i.e. ``2·10⁴``
times the rounding level, at residuals of ``1e-16``), and those are solutions. For
the steer-by-wire reference plants ``ω`` is ``10²`` to ``10⁴`` 1/s and the slowest
decay rates above ``0.1`` 1/s.
"""

_SPLIT_GAP: Final = 1e-10
"""Gap the batched stages need between the closed-loop poles and the imaginary axis.

Relative to the largest pole (or Hamiltonian eigenvalue): invariant subspaces and
polynomial roots near the axis are computed less accurately, so a point with a pole in
the band between this gap and the acceptance margin is left to scipy's ordered Schur
method (which separates the subspaces without computing eigenvectors) and then
accepted by the margin rule like any other.
"""

_PBH_TOL: Final = _STABILITY_MARGIN
"""PBH test: a mode is uncontrollable (unobservable) when ``σ_min ≤ _PBH_TOL · ω``.

A thousand times the rounding level of the test, as for the margin: an exactly
uncontrollable or unobservable mode gives ``σ_min`` of order ``ε ω``. The test runs
only on a point that no stage could solve, so it decides the wording of the error and
never refuses a solution: relative to ``ω`` the measure of a slow mode of a stiff
problem can be ``1e-13`` although the mode is well controllable on its own time scale
and the LQR solution is fine.
"""

_SCALE_EXP_MAX: Final = 256
"""Largest ``|log₂ tᵢ|`` of the balancing (far inside the double range)."""

_TINY: Final = float(np.finfo(float).tiny)


@dataclass(frozen=True)
class _Scaled:
    """A stacked problem in balanced coordinates ``x = T x̂`` (see the module docstring).

    ``a, b, q, nn`` are ``T⁻¹ A T, T⁻¹ B, T Q T, T N`` (``R`` is unchanged), ``At, G,
    Qt`` the Hamiltonian blocks ``Ã, B R⁻¹ Bᵀ, Q − N R⁻¹ Nᵀ`` in the same coordinates,
    ``t`` the scalings ``(M, n)`` (powers of two), ``omega`` the norms ``‖Ĥ‖_F`` and
    ``floor`` the stability margins ``_STABILITY_MARGIN · ω``, both ``(M,)``.
    """

    a: FloatArray
    b: FloatArray
    q: FloatArray
    nn: FloatArray
    At: FloatArray
    G: FloatArray
    Qt: FloatArray
    t: FloatArray
    omega: FloatArray
    floor: FloatArray


def _blocks(
    a: FloatArray, b: FloatArray, q: FloatArray, r: FloatArray, nn: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``Ã = A − B R⁻¹ Nᵀ``, ``G = B R⁻¹ Bᵀ`` and ``Q̃ = Q − N R⁻¹ Nᵀ`` (symmetrised)."""
    with np.errstate(all="ignore"):  # overflow shows up as non-finite blocks
        if r.shape[-1] == 1:  # outer products by broadcasting: no per-matrix BLAS call
            bv, nv, rv = b[:, :, 0], nn[:, :, 0], r[:, 0, :]
            At = a - bv[:, :, None] * (nv / rv)[:, None, :]
            G = bv[:, :, None] * (bv / rv)[:, None, :]
            Qt = q - nv[:, :, None] * (nv / rv)[:, None, :]
        else:
            RinvNt = np.linalg.solve(r, np.swapaxes(nn, -1, -2))
            At = a - b @ RinvNt
            G = b @ np.linalg.solve(r, np.swapaxes(b, -1, -2))
            Qt = q - nn @ RinvNt
    G = 0.5 * (G + np.swapaxes(G, -1, -2))
    Qt = 0.5 * (Qt + np.swapaxes(Qt, -1, -2))
    return At, G, Qt


_BALANCE_STEP_TOL: Final = 3.0
"""The balancing stops at a point once no state has ``|½ log₂(rᵢ/cᵢ)|`` above this."""

_BALANCE_SWEEPS: Final = 60


def _balance_sweeps(Y: FloatArray, s: FloatArray, act: NDArray[np.intp]) -> None:
    """Damped Jacobi sweeps of :func:`_symplectic_scaling` on ``Y``, updating ``s`` in place.

    ``Y`` is ``(M, 2n, 2n)`` as built there, ``s`` the exponents ``(M, n)`` to start
    from and ``act`` the points to work on; a point drops out once every one of its
    states is within ``_BALANCE_STEP_TOL`` of balance.
    """
    n = s.shape[1]
    Ya = Y if act.size == Y.shape[0] else Y[act]
    w = np.empty((act.size, 2 * n))
    with np.errstate(all="ignore"):  # entries near the ends of the range: inf/inf → 0
        for _ in range(_BALANCE_SWEEPS):
            if act.size == 0:
                return
            sa = s[act]
            np.exp2(-sa, out=w[:, :n])
            np.exp2(sa, out=w[:, n:])
            y = np.einsum("mij,mj->mi", Ya, w)  # cᵢ/tᵢ and rᵢ·tᵢ
            step = 0.5 * np.log2(y[:, n:] / y[:, :n]) - sa  # ½ log₂(rᵢ/cᵢ)
            step[~np.isfinite(step)] = 0.0  # a state without off-diagonal entries
            keep = np.abs(step).max(axis=1) > _BALANCE_STEP_TOL
            if not keep.any():
                return
            s[act] = np.clip(sa + 0.5 * step, -_SCALE_EXP_MAX, _SCALE_EXP_MAX)
            if not keep.all():
                act, Ya, w = act[keep], Ya[keep], w[keep]


def _symplectic_scaling(At: FloatArray, G: FloatArray, Qt: FloatArray) -> FloatArray:
    """Exponents ``s`` (``(M, n)``, integers) of the scaling ``T = diag(2^s)``.

    Osborne's balancing (the iteration behind LAPACK's ``dgebal``) of the Hamiltonian
    under the symplectic similarity ``diag(T, T⁻¹)``, in the form of Benner's
    symplectic balancing: with ``Â = T⁻¹ Ã T``, ``Ĝ = T⁻¹ G T⁻¹`` and ``Q̂ = T Q̃ T``,
    state ``i`` owns the column sum ``cᵢ = Σⱼ |Âⱼᵢ| + |Q̂ᵢⱼ|`` (it grows with ``tᵢ``)
    and the row sum ``rᵢ = Σⱼ |Âᵢⱼ| + |Ĝᵢⱼ|`` (it shrinks), the diagonal of ``Â``
    excluded: half the 1-norms of the columns and rows ``i`` and ``n + i`` of ``Ĥ``.
    All states are updated at once by half the step that would balance them,
    ``log₂ tᵢ += ¼ log₂(rᵢ / cᵢ)`` (a damped Jacobi sweep: the full step oscillates
    between coupled states), until every state of a point has ``|½ log₂(rᵢ/cᵢ)| <= 3``
    (``_BALANCE_STEP_TOL``: row and column sums within a factor 64), and the result is
    rounded to powers of two. That is what the acceptance residual and the solvers
    need: the differences of units of many orders of magnitude are removed, the last
    factors of two do not matter. The sweeps start from the balancing of the
    entrywise envelope ``max_k |Ĥ_k|`` of the stack, which for a sweep over speeds is
    already within the tolerance at most points, so that typically one sweep over the
    stack checks it. (:func:`rwsteer.design._linalg.balance` on the ``2n × 2n``
    matrices gives scalings of the same quality at many times the cost, because it
    steps one index at a time by factors of two.) A state with no off-diagonal entry
    in its row or column keeps its starting exponent.
    """
    M, n = At.shape[0], At.shape[1]
    # One product per sweep: [[|Ãᵀ|, |Q̃|], [|G|, |Ã|]] @ [t⁻¹; t] gives c/t and r·t.
    Y = np.empty((M, 2 * n, 2 * n))
    Y[:, :n, :n] = np.abs(np.swapaxes(At, -1, -2))
    Y[:, :n, n:] = np.abs(Qt)
    Y[:, n:, :n] = np.abs(G)
    Y[:, n:, n:] = np.abs(At)
    diag = np.arange(n)
    Y[:, diag, diag] = 0.0
    Y[:, n + diag, n + diag] = 0.0
    s = np.zeros((M, n))
    finite = np.all(np.isfinite(Y), axis=(-2, -1))
    act = np.flatnonzero(finite)
    if act.size == 0:
        return s
    envelope = (Y if act.size == M else Y[act]).max(axis=0)[None]
    s_env = np.zeros((1, n))
    _balance_sweeps(envelope, s_env, np.zeros(1, dtype=np.intp))
    s[act] = s_env
    _balance_sweeps(Y, s, act)
    out: FloatArray = np.round(s)
    return out


def _scaled_problem(
    a: FloatArray, b: FloatArray, q: FloatArray, r: FloatArray, nn: FloatArray
) -> _Scaled:
    """The problem in symplectically balanced coordinates (see the module docstring)."""
    M = a.shape[0]
    cross = bool(nn.any())
    if cross:
        At, G, Qt = _blocks(a, b, q, r, nn)
    else:  # Ã = A and Q̃ = Q (symmetric already): only G to form
        _, G, _ = _blocks(a, b, q, r, nn)
        At, Qt = a, q
    s = _symplectic_scaling(At, G, Qt)
    originals = (a, b, q, nn, At, G, Qt) if cross else (a, b, q, G)

    def apply(s: FloatArray) -> tuple[FloatArray, ...]:
        t = np.exp2(s)
        ratio = t[:, None, :] / t[:, :, None]  # t_j / t_i, exact powers of two
        outer = t[:, :, None] * t[:, None, :]
        with np.errstate(all="ignore"):
            sa, sb, sq, sG = a * ratio, b / t[:, :, None], q * outer, G / outer
            if not cross:
                return sa, sb, sq, nn, sa, sG, sq
            return sa, sb, sq, nn * t[:, :, None], At * ratio, sG, Qt * outer

    scaled = apply(s)
    # The products are exact unless one under- or overflows: impossible when every
    # entry is within 2^±(1021 − 2 max|s|) of 1, which a cheap global test shows.
    spread = 2.0 * float(np.abs(s).max(initial=0.0))
    lo, hi = 2.0 ** (spread - 1021.0), 2.0 ** (1021.0 - spread)
    safe = spread == 0.0
    if not safe:
        with np.errstate(all="ignore"):
            safe = True
            for x in originals:
                ax = np.abs(x)
                # A NaN or inf fails the first test.
                if not (ax.max(initial=0.0) < hi and not np.any((ax < lo) & (ax > 0))):
                    safe = False
                    break
    if not safe:  # check point by point; unscaled where the scaling would lose digits
        ok = np.ones(M, dtype=bool)
        pairs = zip((a, b, q, nn, At, G, Qt), scaled, strict=True)
        with np.errstate(all="ignore"):
            for x, y in pairs:
                lost = ~np.isfinite(y) | ((x != 0) & (np.abs(y) < _TINY) & (np.abs(y) < np.abs(x)))
                ok &= ~lost.reshape(M, -1).any(axis=1)
        if not ok.all():
            s[~ok] = 0.0
            scaled = apply(s)
    sa, sb, sq, sn, sAt, sG, sQt = scaled
    with np.errstate(all="ignore"):
        omega = np.sqrt(
            2.0 * np.einsum("mij,mij->m", sAt, sAt)
            + np.einsum("mij,mij->m", sG, sG)
            + np.einsum("mij,mij->m", sQt, sQt)
        )
    return _Scaled(
        a=sa,
        b=sb,
        q=sq,
        nn=sn,
        At=sAt,
        G=sG,
        Qt=sQt,
        t=np.exp2(s),
        omega=omega,
        floor=_STABILITY_MARGIN * omega,
    )


def acceptance_residual(
    a: FloatArray, b: FloatArray, q: FloatArray, r: FloatArray, nn: FloatArray, S: FloatArray
) -> FloatArray:
    """Relative ARE residuals of candidate solutions ``S`` in balanced coordinates.

    Package-internal (not in ``__all__``): the measure every stage accepts a solution
    by (see the module docstring), for a stacked, validated problem as returned by
    ``_validate`` and ``S`` of shape ``(M, n, n)`` in the original coordinates.
    Returns the residuals, shape ``(M,)``.
    """
    sp = _scaled_problem(a, b, q, r, nn)
    S_hat = S * (sp.t[:, :, None] * sp.t[:, None, :])
    _, rel, _ = _residual(sp.a, sp.b, sp.q, r, sp.nn, S_hat)
    return rel


# --------------------------------------------------------------------- PBH diagnosis
def _mode_states(v: ComplexArray) -> tuple[str, int]:
    """Where a mode lives: ``"x[i], then x[j], …"`` for the entries of ``v`` within a
    factor 10 of the largest (at most three, largest first), and that largest ``i``."""
    mag = np.abs(v)
    order = np.argsort(-mag, kind="stable")
    big = [int(i) for i in order[:3] if mag[i] >= 0.1 * mag[order[0]]]
    text = f"mostly x[{big[0]}]" + (
        ", then " + ", ".join(f"x[{i}]" for i in big[1:]) if big[1:] else ""
    )
    return text, big[0]


def _structural_check(sp: _Scaled, points: NDArray[np.intp], M: int, *, labelled: bool) -> None:
    """PBH test at the given points (module docstring); raises on the first failure.

    The message names the point (``point [k] of M`` when ``labelled``), the mode, the
    states it lives in (largest entries of the PBH null vector, transformed back to the
    coordinates of the problem as given: the right one ``v = T v̂`` of an unobservable
    mode, the left one ``w = T⁻¹ ŵ`` of an uncontrollable one) and what to do.
    """
    if points.size == 0:
        return
    At, G, Qt = sp.At[points], sp.G[points], sp.Qt[points]
    omega, floor = sp.omega[points], sp.floor[points]
    P, n = At.shape[0], At.shape[1]
    finite = np.all(np.isfinite(At), axis=(-2, -1)) & np.isfinite(omega)
    lam = np.full((P, n), complex("nan"))
    try:
        lam[finite] = np.linalg.eigvals(At[finite])
    except np.linalg.LinAlgError:  # QR did not converge somewhere: one by one
        for jp in np.flatnonzero(finite):
            try:
                lam[jp] = np.linalg.eigvals(At[jp])
            except np.linalg.LinAlgError:
                continue
    # A conjugate pair gives conjugate PBH matrices: test the one with Im λ >= 0. Equal
    # eigenvalues (a multiple mode) need one test: they sit next to each other in the
    # order by real and imaginary part.
    lam = np.sort(np.where(lam.imag < 0, lam.conj(), lam), axis=-1)
    dup = np.zeros((P, n), dtype=bool)
    dup[:, 1:] = np.abs(np.diff(lam, axis=-1)) <= _PBH_TOL * omega[:, None]
    with np.errstate(invalid="ignore"):
        ctrl = ~dup & (lam.real >= -floor[:, None])
        obs = ~dup & (np.abs(lam.real) <= floor[:, None])
    eye = np.eye(n)
    failures: list[tuple[int, str, complex, float]] = []
    for kind, mask in (("ctrl", ctrl), ("obs", obs)):
        jj, ii = np.nonzero(mask)
        if jj.size == 0:
            continue
        shifted = At[jj].astype(complex) - lam[jj, ii][:, None, None] * eye
        if kind == "ctrl":
            X = np.concatenate([shifted, G[jj].astype(complex)], axis=2)  # (c, n, 2n)
        else:
            X = np.concatenate([shifted, Qt[jj].astype(complex)], axis=1)  # (c, 2n, n)
        sigma = np.linalg.svd(X, compute_uv=False)[:, -1] / omega[jj]
        failures += [
            (int(jj[c]), kind, complex(lam[jj[c], ii[c]]), float(sigma[c]))
            for c in np.flatnonzero(sigma <= _PBH_TOL)
        ]
    if not failures:
        return
    # The first point; there an uncontrollable mode before an unobservable one.
    j, kind, lam_k, mu = min(failures, key=lambda f: (f[0], f[1] != "ctrl"))
    k = int(points[j])
    U, _, Vh = np.linalg.svd(
        np.concatenate([At[j] - lam_k * eye, G[j]], axis=1)
        if kind == "ctrl"
        else np.concatenate([At[j] - lam_k * eye, Qt[j]], axis=0)
    )
    t = sp.t[k]
    where, i0 = _mode_states(U[:, -1] / t if kind == "ctrl" else Vh[-1].conj() * t)
    lam_txt = f"{lam_k.real:.6g}" if lam_k.imag == 0 else f"{lam_k:.6g}"
    prefix = f"point [{k}] of {M}: " if labelled else ""
    if kind == "ctrl":
        raise RiccatiError(
            f"{prefix}no stabilising Riccati solution: (A, B) is not stabilisable, the "
            f"mode λ = {lam_txt} ({where}) is not stable (Re λ >= −{floor[j]:.3g}, the "
            "margin) and the input cannot move it (PBH: smallest "
            f"singular value of [Ã − λI, B R⁻¹ Bᵀ] = {mu:.2g} ‖H‖ <= {_PBH_TOL:.2g} ‖H‖); "
            f"actuate x[{i0}] (change B) or remove the mode from the model"
        )
    raise RiccatiError(
        f"{prefix}no stabilising Riccati solution: the mode λ = {lam_txt} ({where}) lies "
        f"on the imaginary axis (|Re λ| <= {floor[j]:.3g}) and the weights do not see "
        f"it (PBH: smallest singular value of [Ã − λI; Q − N R⁻¹ Nᵀ] = {mu:.2g} ‖H‖ <= "
        f"{_PBH_TOL:.2g} ‖H‖), so it would stay a closed-loop pole on the axis; weight "
        f"the states it moves, e.g. Q[{i0}, {i0}] > 0"
    )


# --------------------------------------------------------------------- batched kernels
def _gain(B: FloatArray, R: FloatArray, N: FloatArray, S: FloatArray) -> FloatArray:
    """``K = R⁻¹ (Bᵀ S + Nᵀ)``, shape ``(M, m, n)``."""
    BtS_Nt = np.swapaxes(S @ B + N, -1, -2)
    if R.shape[-1] == 1:  # a division is what the 1 × 1 LU solve computes, without its overhead
        K1: FloatArray = BtS_Nt / R
        return K1
    K = np.linalg.solve(R, BtS_Nt)
    return np.asarray(K, dtype=np.float64)


def _residual(
    A: FloatArray, B: FloatArray, Q: FloatArray, R: FloatArray, N: FloatArray, S: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """ARE residual matrices, their relative sizes ``(M,)`` and the gains ``(M, m, n)``."""
    K = _gain(B, R, N, S)
    G = (S @ B + N) @ K  # (S B + N) R⁻¹ (Bᵀ S + Nᵀ)
    AtS = np.swapaxes(A, -1, -2) @ S
    res = AtS + np.swapaxes(AtS, -1, -2) - G + Q
    res = 0.5 * (res + np.swapaxes(res, -1, -2))
    with np.errstate(over="ignore", invalid="ignore"):
        num = np.sqrt(np.einsum("mij,mij->m", res, res))
        scale = (
            2.0 * np.sqrt(np.einsum("mij,mij->m", AtS, AtS))
            + np.sqrt(np.einsum("mij,mij->m", G, G))
            + np.sqrt(np.einsum("mij,mij->m", Q, Q))
        )
    rel = np.where(scale > 0, num / np.where(scale > 0, scale, 1.0), num)
    return res, rel, K


def _hamiltonian_solution(
    At: FloatArray, G: FloatArray, Qt: FloatArray
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Stabilising ``S`` from the stable invariant subspaces of the Hamiltonians.

    Takes the blocks ``Ã, G = B R⁻¹ Bᵀ, Q̃`` (:func:`_blocks`). Returns ``S``
    (``(M, n, n)``, symmetrised, zero where it failed) and a mask of the points where
    the eigenvalues did not split into ``n`` with real part below ``−10⁻¹⁰ max|λ|``
    and ``n`` above ``+10⁻¹⁰ max|λ|`` (``_SPLIT_GAP``) or ``U₁`` was singular.
    """
    M, n = At.shape[0], At.shape[1]
    H = np.empty((M, 2 * n, 2 * n))
    H[:, :n, :n] = At
    H[:, :n, n:] = -G
    H[:, n:, :n] = -Qt
    H[:, n:, n:] = -np.swapaxes(At, -1, -2)
    failed = ~np.all(np.isfinite(H), axis=(-2, -1))  # overflow in B R⁻¹ Bᵀ etc.
    H[failed] = 0.0
    w, V = np.linalg.eig(H)
    order = np.argsort(w.real, axis=-1, kind="stable")
    w_sorted = np.take_along_axis(w, order, axis=-1)
    # A clean split: n eigenvalues strictly left, n strictly right of the imaginary axis.
    gap = _SPLIT_GAP * np.abs(w).max(axis=-1)
    failed |= ~((w_sorted[:, n - 1].real < -gap) & (w_sorted[:, n].real > gap))
    U = np.take_along_axis(V, order[:, None, :n], axis=-1)
    U1, U2 = U[:, :n, :], U[:, n:, :]
    # S = U₂ U₁⁻¹  ⇔  U₁ᵀ Sᵀ = U₂ᵀ (plain transposes; the columns may be complex). A
    # nearly singular U₁ shows up as a large residual below; an exactly singular one
    # stops the batched solve, and then the singular points are found and set aside.
    try:
        S_c = np.linalg.solve(np.swapaxes(U1, -1, -2), np.swapaxes(U2, -1, -2))
    except np.linalg.LinAlgError:
        sv = np.linalg.svd(U1, compute_uv=False)
        singular = ~(sv[:, -1] > 1e-12 * sv[:, 0])
        failed |= singular
        U1 = np.where(singular[:, None, None], np.eye(n), U1)
        S_c = np.linalg.solve(np.swapaxes(U1, -1, -2), np.swapaxes(U2, -1, -2))
    S_c = np.swapaxes(S_c, -1, -2)
    S = S_c.real
    S = 0.5 * (S + np.swapaxes(S, -1, -2))
    failed |= ~np.all(np.isfinite(S), axis=(-2, -1))
    S = np.where(failed[:, None, None], 0.0, S)
    return S, failed


def _single_input_solution(
    A: FloatArray,
    B: FloatArray,
    Q: FloatArray,
    R: FloatArray,
    N: FloatArray,
    blocks: tuple[FloatArray, FloatArray] | None = None,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Stabilising ``S`` of single-input problems (``m = 1``) by spectral factorisation.

    With the cross term folded in (``Ã = A − b Nᵀ/r``, ``Q̃ = Q − N Nᵀ/r``, so that
    ``u = −(K̃ + Nᵀ/r) x``), write ``(sI − Ã)⁻¹ b = n(s) / p(s)`` with the open-loop
    characteristic polynomial ``p(s) = det(sI − Ã) = sⁿ + c₁ sⁿ⁻¹ + … + cₙ`` and the
    numerator ``n(s) = adj(sI − Ã) b = Σₖ vₖ sⁿ⁻¹⁻ᵏ``. The Faddeev–LeVerrier recursion
    ``B₀ = I``, ``cₖ = −tr(Ã Bₖ₋₁)/k``, ``Bₖ = Ã Bₖ₋₁ + cₖ I`` gives both, with
    ``vₖ = Bₖ b``. (The Hessenberg form of :func:`rwsteer.design._linalg.adjugate_charpoly`
    gives ``c`` and ``vₖ`` with smaller rounding errors, but it would need its own
    controllability test: for an input that misses a mode along a coordinate axis the
    recursion here leaves the Ackermann system (below) exactly singular, which is what
    hands such points to the Hamiltonian path, whereas after the orthogonal reduction
    the singularity is only at rounding level.) The return-difference identity of the
    optimal loop,
    ``1 + n(−s)ᵀ Q̃ n(s) / (r p(s) p(−s)) = p_c(s) p_c(−s) / (p(s) p(−s))``, makes the
    closed-loop polynomial ``p_c(s) = det(sI − Ã + b K̃)`` the stable spectral factor of
    the even polynomial

        ``D(s) = p(s) p(−s) + n(−s)ᵀ Q̃ n(s) / r``  (symmetric root locus),

    a polynomial of degree ``n`` in ``w = s²``. Its roots (batched companion-matrix
    eigenvalues) give the closed-loop poles ``E = −√w`` (principal root, so
    ``Re E <= 0``); ``p_c = Π (s − E)``. Since ``det(sI − Ã + b K̃) = p(s) + K̃ n(s)``,
    matching coefficients gives the gain from ``K̃ vₖ₋₁ = αₖ − cₖ`` (``k = 1 … n``, one
    ``n × n`` solve with ``[v₀ … vₙ₋₁]``, the controllability matrix times a unit
    triangular Toeplitz matrix: Ackermann's formula). Finally ``S`` is the cost matrix
    of that gain, the Lyapunov solution of
    ``(Ã − b K̃)ᵀ S + S (Ã − b K̃) = −(Q̃ + r K̃ᵀ K̃)``. That is one Newton–Kleinman
    step from the pole-placement gain: the cost is stationary at the optimum, so
    ``S − S_opt = O(‖K̃ − K̃_opt‖²)`` and the ARE residual of ``S`` is of the same
    second order.

    The coefficient representation is what limits the accuracy (roots of ``D`` far
    apart, as with an electrical pole three decades above the chassis poles, are
    found with a relative error up to about ``ε max|E|² / |E|²``, and the Ackermann
    solve is as ill conditioned as the controllability matrix). The caller therefore
    accepts a point only when the residual of ``S`` is at rounding level and solves
    the others on the Hamiltonian path.

    Returns ``S`` (``(M, n, n)``, symmetric, zero where it failed) and a mask of the
    points where a step broke down: non-finite numbers, a closed-loop pole with
    ``Re E >= −10⁻¹⁰ max|E|`` (near the imaginary axis, ``_SPLIT_GAP``), or a singular
    Ackermann or Lyapunov system.
    """
    M, n = A.shape[0], A.shape[1]
    r = R[:, 0, 0]
    b = B[:, :, 0]
    if blocks is not None:  # Ã and Q̃ computed already (as _blocks does)
        At, Qt = blocks
    elif (g := N[:, :, 0] / r[:, None]).any():  # Nᵀ/r as rows, (M, n)
        At = A - b[:, :, None] * g[:, None, :]
        Qt = Q - r[:, None, None] * (g[:, :, None] * g[:, None, :])
        Qt = 0.5 * (Qt + np.swapaxes(Qt, -1, -2))
    else:  # no cross term: Ã = A, Q̃ = Q (symmetric already)
        At, Qt = A, Q
    with np.errstate(all="ignore"):  # overflow or 0/0 shows up as non-finite numbers
        # Faddeev–LeVerrier: c (M, n + 1), V = [v₀ … vₙ₋₁] (M, n, n).
        c = np.empty((M, n + 1))
        c[:, 0] = 1.0
        V = np.empty((M, n, n))
        V[:, :, 0] = b
        Bk = np.broadcast_to(np.eye(n), (M, n, n))
        diag = np.arange(n)
        for k in range(1, n + 1):
            AB = At @ Bk
            c[:, k] = -np.trace(AB, axis1=1, axis2=2) / k
            if k < n:
                Bk = AB
                Bk[:, diag, diag] += c[:, k, None]
                V[:, :, k] = np.einsum("mij,mj->mi", Bk, b)
        # D(s) / (−1)ⁿ as a monic polynomial in w, coefficients d[:, t] of wⁿ⁻ᵗ:
        # p(s) p(−s) = Σ_{i,j} (−1)ⁿ⁻ʲ cᵢ cⱼ s²ⁿ⁻ⁱ⁻ʲ (even powers: i + j = 2t) and
        # n(−s)ᵀ Q̃ n(s) = Σ_{j,k} (−1)ⁿ⁻¹⁻ʲ Γⱼₖ s²ⁿ⁻²⁻ʲ⁻ᵏ with Γ = Vᵀ Q̃ V
        # (even powers: j + k = 2(t − 1)).
        sign = (-1.0) ** np.arange(n + 1)
        cs = c * sign
        d = np.zeros((M, n + 1))
        for i in range(n + 1):
            for j in range(i % 2, n + 1, 2):
                d[:, (i + j) // 2] += c[:, i] * cs[:, j]
        Gam = np.swapaxes(V, -1, -2) @ Qt @ V
        for j in range(n):
            for k in range(j % 2, n, 2):
                d[:, (j + k) // 2 + 1] -= sign[j] * Gam[:, j, k] / r
        failed = ~np.all(np.isfinite(d), axis=-1) | ~np.all(np.isfinite(V), axis=(-2, -1))
        d[failed] = 0.0
        C = np.zeros((M, n, n))
        C[:, 0, :] = -d[:, 1:]
        C[:, diag[1:], diag[:-1]] = 1.0
        try:
            w = np.linalg.eigvals(C).astype(complex)
        except np.linalg.LinAlgError:  # QR iteration did not converge: leave it all
            return np.zeros((M, n, n)), np.ones(M, dtype=bool)  # to the Hamiltonian path
        E = -np.sqrt(w)
        failed |= ~(E.real.max(axis=-1) < -_SPLIT_GAP * np.abs(E).max(axis=-1))
        alpha = poly_from_roots(E)[:, ::-1]  # highest power first, as c
        Kt, singular = _solve_stack(np.swapaxes(V, -1, -2), alpha[:, 1:] - c[:, 1:])
        failed |= singular
        Kt[failed] = 0.0
        Ac = At - b[:, :, None] * Kt[:, None, :]
        W = Qt + r[:, None, None] * (Kt[:, :, None] * Kt[:, None, :])
        S, singular = lyapunov_batch(Ac, -W)
        failed |= singular | ~np.all(np.isfinite(S), axis=(-2, -1))
    S[failed] = 0.0
    return S, failed


def _solve_stack(Mat: FloatArray, rhs: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Batched ``Mat x = rhs`` (``(M, k, k)``, ``(M, k)``) that survives singular members.

    :func:`numpy.linalg.solve` stops the whole stack at the first exactly singular matrix;
    then the numerically singular members (smallest singular value below ``k ε`` times
    the largest, or not finite) are replaced by the identity and the rest solved again,
    and as a last resort every member is solved on its own. Returns ``x`` (NaN where the
    member is singular) and the mask of singular members.
    """
    M, k = rhs.shape
    singular = ~np.all(np.isfinite(Mat), axis=(-2, -1)) | ~np.all(np.isfinite(rhs), axis=-1)
    if singular.any():
        Mat = np.where(singular[:, None, None], np.eye(k), Mat)
        rhs = np.where(singular[:, None], 0.0, rhs)
    x: FloatArray
    try:
        x = np.asarray(np.linalg.solve(Mat, rhs[:, :, None])[:, :, 0], dtype=np.float64)
    except np.linalg.LinAlgError:
        sv = np.linalg.svd(Mat, compute_uv=False)
        singular |= ~(sv[:, -1] > k * np.finfo(float).eps * sv[:, 0])
        Mat = np.where(singular[:, None, None], np.eye(k), Mat)
        try:
            x = np.asarray(np.linalg.solve(Mat, rhs[:, :, None])[:, :, 0], dtype=np.float64)
        except np.linalg.LinAlgError:
            x = np.zeros((M, k))
            for j in range(M):
                try:
                    x[j] = np.linalg.solve(Mat[j], rhs[j])
                except np.linalg.LinAlgError:
                    singular[j] = True
    x[singular] = np.nan
    return x, singular


_BATCH_MAX_N: Final = 12
"""Largest state dimension solved by the batched stages and the batched Lyapunov kernel.

Above it :func:`lqr_batch` solves point by point with scipy and
:func:`lyapunov_batch` calls :func:`scipy.linalg.solve_continuous_lyapunov` per
matrix. Measured here (stacks of 200 random single-input problems, one BLAS thread,
on a shared and loaded machine; milliseconds per point, batched against per point):
``lqr_batch`` 0.13 / 5.9 at ``n = 4``, 0.43 / 10.7 at 8, 1.1 / 10.8 at 12, 4.5 / 14
at 16; ``lyapunov_batch`` 0.003 / 0.87, 0.12 / 1.06, 0.40 / 0.77 and 1.2 / 1.3. The
batched Lyapunov kernel, which the Riccati stages need, stops paying off between 12
and 16 states (its operator has ``(n(n+1)/2)²`` entries, 48 kB per point at 12).
"""

_CHUNK_BYTES: Final = 64 * 2**20
"""Bound on the operator matrices built at once by :func:`lyapunov_batch` [bytes]."""


@functools.lru_cache(maxsize=16)
def _lyapunov_pattern(n: int) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]:
    """Index maps of the symmetric Lyapunov operator.

    A symmetric ``X`` has the ``n(n+1)/2`` unknowns ``x_p = X[i_p, j_p]`` (``i_p <= j_p``,
    :func:`numpy.triu_indices` order); ``pair[i, j]`` is the index ``p`` of ``X[i, j]``.
    Row ``p`` of the operator is the ``(i_p, j_p)`` entry of
    ``Acᵀ X + X Ac = Σ_a Ac[a, i] X[a, j] + Σ_a X[i, a] Ac[a, j]``. The first sum puts
    ``Ac[a, i]`` on the unknown ``pair[a, j]`` and the second ``Ac[a, j]`` on
    ``pair[i, a]``; each sum meets a given unknown at most once, so every operator
    entry ``L[p, q]`` is ``Ac[src₀] + Ac[src₁]`` for two flat indices of ``Ac`` (or
    the index ``n²`` of an appended zero where a sum does not meet ``q``; on the
    diagonal rows ``i_p = j_p`` both sums give the same entry). Returns ``pair``
    ``(n, n)``, the row indices ``(i_p, j_p)`` stacked as ``(2, n(n+1)/2)`` and
    ``src`` of shape ``(2, (n(n+1)/2)²)``.
    """
    iu, ju = np.triu_indices(n)
    ns = iu.size
    pair = np.empty((n, n), dtype=np.intp)
    pair[iu, ju] = np.arange(ns)
    pair[ju, iu] = np.arange(ns)
    src = np.full((2, ns, ns), n * n, dtype=np.intp)
    for p, (i, j) in enumerate(zip(iu, ju, strict=True)):
        for a in range(n):
            src[0, p, pair[a, j]] = a * n + i  # Ac[a, i] X[a, j]
            src[1, p, pair[i, a]] = a * n + j  # X[i, a] Ac[a, j]
    for x in (pair, src):
        x.setflags(write=False)
    return pair, np.stack([iu, ju]), src.reshape(2, ns * ns)


def _lyapunov_per_matrix(Ac: FloatArray, C: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    """:func:`lyapunov_batch` above ``_BATCH_MAX_N``: Bartels–Stewart per matrix.

    A numerically singular operator (LAPACK's ``trsyl`` then perturbs the equation and
    scipy warns), a solution that is not finite or one whose relative residual
    ``‖Acᵀ X + X Ac − C‖_F / (2 ‖Ac‖_F ‖X‖_F + ‖C‖_F)`` exceeds ``10⁻⁸`` counts as
    singular.
    """
    import scipy.linalg  # here: only above the batched size (~0.3 s to import)

    M = Ac.shape[0]
    X = np.full(Ac.shape, np.nan)
    singular = np.ones(M, dtype=bool)
    for k in range(M):
        if not (np.all(np.isfinite(Ac[k])) and np.all(np.isfinite(C[k]))):
            continue
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("error", RuntimeWarning)
            try:
                x = scipy.linalg.solve_continuous_lyapunov(Ac[k].T, C[k])
            except (np.linalg.LinAlgError, ValueError, RuntimeWarning):
                continue
            x = 0.5 * (x + x.T)
            AtX = Ac[k].T @ x
            res = np.linalg.norm(AtX + AtX.T - C[k])
            scale = 2.0 * np.linalg.norm(Ac[k]) * np.linalg.norm(x) + np.linalg.norm(C[k])
        if np.all(np.isfinite(x)) and res <= 1e-8 * scale:
            X[k], singular[k] = x, False
    return X, singular


def lyapunov_batch(Ac: FloatArray, C: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Symmetric solutions ``X`` of ``Acᵀ X + X Ac = C`` for symmetric ``C``, ``(M, n, n)``.

    The batched Lyapunov kernel of the Newton–Kleinman steps and of the pole-region
    certificates (:func:`rwsteer.design.certify_batch`); the per-matrix oracle is
    :func:`scipy.linalg.solve_continuous_lyapunov`.

    The operator maps symmetric matrices to symmetric ones and is invertible when no
    two eigenvalues of ``Ac`` add up to zero (in particular when ``Ac`` is stable). Up
    to ``n = 12`` states it is solved as a batch of dense linear systems in the
    ``n(n+1)/2`` independent entries (a ``10 × 10`` system for ``n = 4`` instead of the
    ``16 × 16`` Kronecker form), in chunks of at most 64 MB of operator matrices. Above
    it, where those systems (``n⁴/4`` entries each) cost more than they save, each
    equation is solved by :func:`scipy.linalg.solve_continuous_lyapunov`
    (Bartels–Stewart, ``O(n³)`` operations and ``O(n²)`` memory); an operator that
    LAPACK finds singular, or a solution with a relative residual above ``10⁻⁸``,
    counts as singular.

    Parameters
    ----------
    Ac
        Matrices, shape ``(M, n, n)``.
    C
        Symmetric right-hand sides, shape ``(M, n, n)``.

    Returns
    -------
    X : numpy.ndarray
        Solutions, shape ``(M, n, n)``, exactly symmetric; NaN at singular points.
    singular : numpy.ndarray
        Mask of the points where the operator is (numerically) singular, shape ``(M,)``.
    """
    M, n = Ac.shape[0], Ac.shape[1]
    if n > _BATCH_MAX_N:
        return _lyapunov_per_matrix(Ac, C)
    pair, rows, src = _lyapunov_pattern(n)
    ns = rows.shape[1]
    # The operator (ns² entries), its two gathered terms and LAPACK's copy for the LU.
    chunk = max(1, _CHUNK_BYTES // (4 * 8 * ns * ns))
    X = np.empty((M, n, n))
    singular = np.empty(M, dtype=bool)
    for start in range(0, M, chunk):
        sl = slice(start, min(start + chunk, M))
        flat = np.zeros((sl.stop - sl.start, n * n + 1))  # the last column is the zero
        flat[:, :-1] = Ac[sl].reshape(-1, n * n)
        L = (flat[:, src[0]] + flat[:, src[1]]).reshape(-1, ns, ns)
        x, singular[sl] = _solve_stack(L, C[sl][:, rows[0], rows[1]])
        X[sl] = x[:, pair]
    return X, singular


def _newton_step(
    A: FloatArray,
    B: FloatArray,
    Q: FloatArray,
    R: FloatArray,
    N: FloatArray,
    S: FloatArray,
    active: NDArray[np.bool_],
) -> FloatArray:
    """One Newton–Kleinman correction of ``S`` at the ``active`` points.

    Newton's method on the Riccati map ``Ric(S)``: its derivative at ``S`` is
    ``ΔS ↦ A_cᵀ ΔS + ΔS A_c`` with ``A_c = A − B K(S)``, so the step solves the
    Lyapunov equation ``A_cᵀ ΔS + ΔS A_c = −Ric(S)`` and sets ``S ← S + ΔS``. It needs
    ``A_c`` stable (then the Lyapunov operator is invertible): callers pass points whose
    ``S`` is already close to the stabilising solution. Where the operator is
    numerically singular anyway, ``S`` is left unchanged and the residual and
    stability checks of the caller decide.
    """
    if not active.any():
        return S
    idx = np.flatnonzero(active)
    a, b, q, r, nn, s = A[idx], B[idx], Q[idx], R[idx], N[idx], S[idx]
    res, _, K = _residual(a, b, q, r, nn, s)
    d, singular = lyapunov_batch(a - b @ K, -res)
    out = S.copy()
    out[idx] = np.where(singular[:, None, None], s, s + d)
    return out


def _stable(
    A: FloatArray, B: FloatArray, K: FloatArray, floor: FloatArray
) -> tuple[ComplexArray, NDArray[np.bool_]]:
    """Sorted closed-loop poles ``(M, n)`` and a mask of the points stable by the margin.

    A point passes when every pole has ``Re E < −floor`` (``floor`` of shape ``(M,)``,
    the ``_STABILITY_MARGIN · ω`` of the module docstring). Points with a non-finite
    gain (or closed-loop matrix) get NaN poles and do not pass.
    """
    finite = np.all(np.isfinite(K), axis=(-2, -1))
    with np.errstate(all="ignore"):
        K0 = K if finite.all() else np.where(finite[:, None, None], K, 0.0)
        # One input: B K is an outer product; broadcasting computes the same numbers.
        Ac = A - (B * K0 if B.shape[-1] == 1 else B @ K0)
    finite &= np.all(np.isfinite(Ac), axis=(-2, -1))
    if not finite.all():
        Ac = np.where(finite[:, None, None], Ac, 0.0)
    E = np.linalg.eigvals(Ac).astype(complex)
    E[~finite] = complex("nan")
    with np.errstate(invalid="ignore"):
        ok = finite & np.all(np.isfinite(E), axis=-1) & (E.real.max(axis=-1) < -floor)
    return sorted_poles(E), ok


# --------------------------------------------------------------------- one system
def _lqr_one(
    A: FloatArray,
    B: FloatArray,
    Q: FloatArray,
    R: FloatArray,
    N: FloatArray,
    rtol: float,
    floor: float,
) -> tuple[FloatArray, FloatArray, ComplexArray, float]:
    """One balanced, validated problem (2-D arrays): scipy, then up to two Newton polishes.

    Accepted as every stage: residual ``<= rtol`` and ``Re E < −floor``.
    """
    import scipy.linalg  # here: only the per-point path needs it (~0.3 s to import)

    try:
        with np.errstate(all="ignore"):
            S = scipy.linalg.solve_continuous_are(A, B, Q, R, s=N)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise RiccatiError(
            "no stabilising Riccati solution: (A, B) must be stabilisable and "
            "(Q − N R⁻¹ Nᵀ, A − B R⁻¹ Nᵀ) must have no unobservable mode on the "
            f"imaginary axis (scipy: {exc})"
        ) from None
    if not np.all(np.isfinite(S)):
        raise RiccatiError(
            "no finite Riccati solution (the problem is too badly conditioned or close "
            "to not stabilisable)"
        )
    S3 = (0.5 * (S + S.T))[None]
    A3, B3, Q3, R3, N3 = A[None], B[None], Q[None], R[None], N[None]
    floor3 = np.array([floor])
    _, rel, K = _residual(A3, B3, Q3, R3, N3, S3)
    E, ok = _stable(A3, B3, K, floor3)
    # Up to two Newton–Kleinman steps towards rounding level (scipy's Schur solution
    # has a residual of 1e-10 on stiff problems such as a discretised heat equation),
    # from a stabilising solution only, each kept only if it lowers the residual.
    for _ in range(2):
        if not ok[0] or rel[0] <= _SPECTRAL_RTOL:
            break
        S_new = _newton_step(A3, B3, Q3, R3, N3, S3, ok)
        _, rel_new, K_new = _residual(A3, B3, Q3, R3, N3, S_new)
        E_new, ok_new = _stable(A3, B3, K_new, floor3)
        if not (ok_new[0] and rel_new[0] < rel[0]):
            break
        S3, rel, K, E, ok = S_new, rel_new, K_new, E_new, ok_new
    if not ok[0]:
        raise RiccatiError(
            "the Riccati solution does not stabilise the plant with the required margin: "
            f"closed-loop pole {complex(E[0, 0]):.6g} has Re E >= −{floor:.3g} "
            f"(= {_STABILITY_MARGIN:.2g} ‖H‖; the problem is close to not stabilisable or to "
            "an unobservable mode on the imaginary axis)"
        )
    if not rel[0] <= rtol:
        raise RiccatiError(
            f"the Riccati solution is poor: relative residual {rel[0]:.3g} > rtol = {rtol:g} "
            "in balanced coordinates (the problem is badly conditioned: closed-loop poles "
            "many decades apart, or close to not stabilisable)"
        )
    return K[0], S3[0], E[0], float(rel[0])


def _per_point(
    sp: _Scaled,
    r: FloatArray,
    points: NDArray[np.intp],
    M: int,
    rtol: float,
    out: tuple[FloatArray, FloatArray, ComplexArray, FloatArray],
    *,
    labelled: bool,
) -> None:
    """:func:`_lqr_one` at ``points`` of a balanced stack, into ``out``.

    ``out = (K̂, Ŝ, E, residuals)`` (balanced coordinates) are filled at ``points``.
    A point without an acceptable solution raises :class:`RiccatiError` naming it
    (``point [k] of M`` when ``labelled``: for :func:`lqr_batch`, not for
    :func:`lqr`), with the PBH diagnosis when it finds the cause.
    """
    K, S, E, rel = out
    for k in points:
        try:
            K[k], S[k], E[k], rel[k] = _lqr_one(
                sp.a[k], sp.b[k], sp.q[k], r[k], sp.nn[k], rtol, float(sp.floor[k])
            )
        except RiccatiError as exc:
            _structural_check(sp, np.array([k]), M, labelled=labelled)  # names the cause
            if not labelled:
                raise
            raise RiccatiError(f"point [{int(k)}] of {M}: {exc}") from None


def _unscale(t: FloatArray, K: FloatArray, S: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``K = K̂ T⁻¹`` and ``S = T⁻¹ Ŝ T⁻¹`` (exact: ``T`` holds powers of two)."""
    K_out: FloatArray = K / t[:, None, :]
    S_out: FloatArray = S / (t[:, :, None] * t[:, None, :])
    return K_out, S_out


def lqr(
    A: ArrayLike,
    B: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    N: ArrayLike | None = None,
    *,
    rtol: float = 1e-9,
) -> tuple[FloatArray, FloatArray, ComplexArray]:
    """Continuous-time LQR for one system, ``u = −K x`` (python-control's convention).

    Minimises ``∫ (xᵀ Q x + uᵀ R u + 2 xᵀ N u) dt`` for ``ẋ = A x + B u``.

    Parameters
    ----------
    A
        State matrix, shape ``(n, n)``.
    B
        Input matrix, shape ``(n, m)`` (a vector ``(n,)`` is one input).
    Q
        State weight, shape ``(n, n)``, symmetric.
    R
        Input weight, shape ``(m, m)``, symmetric positive definite (a scalar for
        ``m = 1``).
    N
        Cross weight, shape ``(n, m)``; zero when omitted. ``Q − N R⁻¹ Nᵀ`` must be
        positive semidefinite.
    rtol
        Largest accepted relative ARE residual, measured in balanced coordinates (see
        the module docstring).

    Returns
    -------
    K : numpy.ndarray
        Gain, shape ``(m, n)``, ``K = R⁻¹ (Bᵀ S + Nᵀ)``, ``u = −K x``.
    S : numpy.ndarray
        Stabilising ARE solution, shape ``(n, n)``, symmetric.
    E : numpy.ndarray
        Closed-loop poles (eigenvalues of ``A − B K``) [1/s], shape ``(n,)``, sorted
        like :func:`rwsteer.models.sorted_poles` (least stable first).

    Raises
    ------
    ParameterError
        Wrong shapes, non-finite entries, non-symmetric ``Q`` or ``R``, ``R`` not
        positive definite, ``Q − N R⁻¹ Nᵀ`` not positive semidefinite.
    RiccatiError
        No acceptable solution: none from scipy, a residual above ``rtol`` after the
        Newton polish, or a closed-loop pole with ``Re E >= −2.2·10⁻¹³ ‖H‖`` (not stable
        by the margin). When the PBH test of the module docstring finds the cause,
        ``(A, B)`` not stabilisable or an unobservable mode of
        ``(Q − N R⁻¹ Nᵀ, A − B R⁻¹ Nᵀ)`` on the imaginary axis, the message names the
        mode, the states it lives in and what to change.

    Notes
    -----
    The problem is solved in balanced coordinates (module docstring) by
    :func:`scipy.linalg.solve_continuous_are`, polished by up to two Newton–Kleinman
    steps while its residual is above ``10⁻¹⁴`` (each kept only if it lowers the
    residual), and transformed back exactly.

    Examples
    --------
    >>> import numpy as np
    >>> K, S, E = lqr([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), 1.0)
    >>> np.round(K, 6)  # double integrator: K = [√(q₁/r), √(q₂/r + 2√(q₁/r))]
    array([[1.      , 1.732051]])
    """
    tol = bounded("rtol", rtol, low=0.0, high=1.0)
    a2 = finite_array("A", A)
    if a2.ndim != 2:
        raise ParameterError(
            f"A has shape {a2.shape}; allowed: (n, n) (use lqr_batch for stacked systems)"
        )
    a, b, q, r, nn = _validate(a2, B, Q, R, N)
    sp = _scaled_problem(a, b, q, r, nn)
    n, m = a.shape[1], b.shape[2]
    out = (np.zeros((1, m, n)), np.zeros((1, n, n)), np.zeros((1, n), complex), np.zeros(1))
    _per_point(sp, r, np.arange(1), 1, tol, out, labelled=False)
    K, S = _unscale(sp.t, out[0], out[1])
    return K[0], S[0], out[2][0]


# --------------------------------------------------------------------- many systems
@dataclass(frozen=True, kw_only=True)
class LqrBatchInfo:
    """How :func:`lqr_batch` solved each point.

    Attributes
    ----------
    fallbacks : int
        Number of points solved individually as :func:`lqr` solves them (scipy and
        Newton polish), because the batched solutions failed a check or because the
        state dimension is above the batched size (12; then every point).
    fallback_indices : tuple of int
        Their positions in the stack.
    residuals : numpy.ndarray
        Relative ARE residual of every returned solution in balanced coordinates (see
        :mod:`rwsteer.design.riccati`), shape ``(M,)``.
    newton_steps : int
        Newton–Kleinman polishing steps applied to the batched solutions.
    rtol : float
        Residual tolerance every returned solution meets.
    spectral_points : int
        Number of points solved on the single-input spectral-factorisation path
        (``m = 1`` and ``newton_steps >= 1`` only; see :func:`lqr_batch`).
    hamiltonian_indices : tuple of int
        Positions of the points solved on the batched Hamiltonian path: every point
        when the fast path does not apply, otherwise the points it rejected, none above
        the batched size. Those of them that fail again are the ``fallback_indices``.
    """

    fallbacks: int
    fallback_indices: tuple[int, ...]
    residuals: FloatArray
    newton_steps: int
    rtol: float
    spectral_points: int = 0
    hamiltonian_indices: tuple[int, ...] = ()


_SPECTRAL_RTOL: Final = 1e-14
"""Largest relative ARE residual accepted from the spectral-factorisation path.

Far below the default ``rtol`` on purpose: the batched Hamiltonian path with one Newton
step reaches rounding level (``~1e-16``), and a point the fast path solves less well is
handed to that path rather than returned less accurate than before. On the reference
machine (1–40 m/s, ``sbw`` and ``sbw-full``, Bryson and feel weights) the fast path
stays below ``1e-14``.
"""


def _hamiltonian_batch(
    sp: _Scaled, r: FloatArray, idx: NDArray[np.intp], steps: int
) -> tuple[FloatArray, FloatArray, ComplexArray, FloatArray, NDArray[np.bool_]]:
    """Hamiltonian solution and ``steps`` Newton steps at the points ``idx`` of a
    balanced stack: ``K̂, Ŝ, E``, residuals and failures.

    A failure is a point where the eigenvalues did not split, ``U₁`` was singular or the
    closed loop is not stable by the margin; the caller adds the residual test.
    """
    a, b, q, nn, r = sp.a[idx], sp.b[idx], sp.q[idx], sp.nn[idx], r[idx]
    S, failed = _hamiltonian_solution(sp.At[idx], sp.G[idx], sp.Qt[idx])
    # Where the split succeeded, A − B K(S) has (to the accuracy of S) the n stable
    # Hamiltonian eigenvalues, so the Newton–Kleinman Lyapunov operator is invertible;
    # a poor S is caught by the residual and stability checks after the steps.
    for _ in range(steps):
        S = _newton_step(a, b, q, r, nn, S, ~failed)
    _, rel, K = _residual(a, b, q, r, nn, S)
    E, ok = _stable(a, b, K, sp.floor[idx])
    return K, S, E, rel, failed | ~ok


def _lqr_batch_impl(
    A: object,
    B: object,
    Q: object,
    R: object,
    N: object | None,
    rtol: float,
    newton_steps: int,
    *,
    spectral: bool = True,
) -> tuple[FloatArray, FloatArray, ComplexArray, LqrBatchInfo]:
    """:func:`lqr_batch`; ``spectral=False`` skips the single-input path (for tests)."""
    tol = bounded("rtol", rtol, low=0.0, high=1.0)
    steps = integer("newton_steps", newton_steps, minimum=0, maximum=_MAX_NEWTON_STEPS)
    a, b, q, r, nn = _validate(A, B, Q, R, N)
    return solve_stacked(a, b, q, r, nn, rtol=tol, newton_steps=steps, spectral=spectral)


def solve_stacked(
    a: FloatArray,
    b: FloatArray,
    q: FloatArray,
    r: FloatArray,
    nn: FloatArray,
    *,
    rtol: float = 1e-9,
    newton_steps: int = 1,
    spectral: bool = True,
) -> tuple[FloatArray, FloatArray, ComplexArray, LqrBatchInfo]:
    """The solver stages of :func:`lqr_batch` on admissible, stacked problems.

    Package-internal (not in ``__all__``): for callers that built the weights
    themselves and know them to be admissible, so that the validation of
    :func:`lqr_batch` is not repeated.

    Parameters
    ----------
    a, b, q, r, nn
        ``A (M, n, n)``, ``B (M, n, m)``, ``Q (M, n, n)`` symmetric, ``R (M, m, m)``
        symmetric positive definite, ``N (M, n, m)`` with ``Q − N R⁻¹ Nᵀ ⪰ 0``, all
        finite (as :func:`lqr_batch` validates them).
    rtol
        Largest accepted relative ARE residual, in ``(0, 1)``.
    newton_steps
        Newton–Kleinman steps, ``0 .. 5`` (see :func:`lqr_batch`).
    spectral
        Try the single-input spectral-factorisation path first (``False`` only in
        tests that force the Hamiltonian path).

    Returns
    -------
    K : numpy.ndarray
        Gains, shape ``(M, m, n)``, ``u = −K x``.
    S : numpy.ndarray
        ARE solutions, shape ``(M, n, n)``.
    E : numpy.ndarray
        Closed-loop poles [1/s], shape ``(M, n)``, least stable first.
    info : LqrBatchInfo
        Which path solved which point.

    Raises
    ------
    RiccatiError
        A point that the per-point fallback cannot solve either.
    """
    tol, steps = rtol, newton_steps
    M, n, m = a.shape[0], a.shape[1], b.shape[2]
    sp = _scaled_problem(a, b, q, r, nn)
    sa, sb, sq, sn = sp.a, sp.b, sp.q, sp.nn
    K = np.zeros((M, m, n))
    S = np.zeros((M, n, n))
    E = np.full((M, n), complex("nan"))
    rel = np.full(M, np.inf)
    bad = np.ones(M, dtype=bool)
    n_spectral = 0
    ham = np.zeros(0, dtype=np.intp)
    if n <= _BATCH_MAX_N:
        ham = np.arange(M)
        if spectral and m == 1 and steps >= 1:
            # Spectral factorisation and one Lyapunov solve (a Newton–Kleinman step from
            # the pole-placement gain), then the remaining steps.
            S, failed = _single_input_solution(sa, sb, sq, r, sn, (sp.At, sp.Qt))
            for _ in range(steps - 1):
                S = _newton_step(sa, sb, sq, r, sn, S, ~failed)
            _, rel, K = _residual(sa, sb, sq, r, sn, S)
            E, ok = _stable(sa, sb, K, sp.floor)
            accept_tol = min(tol, _SPECTRAL_RTOL)
            # A stabilising S short of rounding level (poles decades apart) gets one more
            # Newton step, which is cheaper than the Hamiltonian path and, Newton being
            # quadratic, usually enough; what is still short goes to that path.
            polish = ~failed & ok & ~(rel <= accept_tol)
            if polish.any():
                idx = np.flatnonzero(polish)
                S[idx] = _newton_step(sa, sb, sq, r, sn, S, polish)[idx]
                _, rel[idx], K[idx] = _residual(sa[idx], sb[idx], sq[idx], r[idx], sn[idx], S[idx])
                E[idx], ok[idx] = _stable(sa[idx], sb[idx], K[idx], sp.floor[idx])
            accepted = ~failed & ok & (rel <= accept_tol)
            n_spectral = int(np.count_nonzero(accepted))
            bad = ~accepted
            ham = np.flatnonzero(bad)
        if ham.size:
            K_h, S_h, E_h, rel_h, bad_h = _hamiltonian_batch(sp, r, ham, steps)
            K[ham], S[ham], E[ham], rel[ham] = K_h, S_h, E_h, rel_h
            bad[ham] = bad_h | ~(rel_h <= tol)
    fallback = np.flatnonzero(bad)
    _per_point(sp, r, fallback, M, tol, (K, S, E, rel), labelled=True)
    K, S = _unscale(sp.t, K, S)
    info = LqrBatchInfo(
        fallbacks=len(fallback),
        fallback_indices=tuple(int(k) for k in fallback),
        residuals=rel,
        newton_steps=steps,
        rtol=tol,
        spectral_points=n_spectral,
        hamiltonian_indices=tuple(int(k) for k in ham),
    )
    return K, S, E, info


@overload
def lqr_batch(
    A: ArrayLike,
    B: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    N: ArrayLike | None = ...,
    *,
    rtol: float = ...,
    newton_steps: int = ...,
    return_info: Literal[False] = ...,
) -> tuple[FloatArray, FloatArray, ComplexArray]: ...


@overload
def lqr_batch(
    A: ArrayLike,
    B: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    N: ArrayLike | None = ...,
    *,
    rtol: float = ...,
    newton_steps: int = ...,
    return_info: Literal[True],
) -> tuple[FloatArray, FloatArray, ComplexArray, LqrBatchInfo]: ...


def lqr_batch(
    A: ArrayLike,
    B: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    N: ArrayLike | None = None,
    *,
    rtol: float = 1e-9,
    newton_steps: int = 1,
    return_info: bool = False,
) -> (
    tuple[FloatArray, FloatArray, ComplexArray]
    | tuple[FloatArray, FloatArray, ComplexArray, LqrBatchInfo]
):
    """LQR for ``M`` stacked systems at once, ``u = −K x`` (python-control's convention).

    The Riccati equations are solved together, in balanced coordinates (see the module
    docstring). Single-input problems (``m = 1``) with ``newton_steps >= 1`` first take
    the spectral-factorisation path (symmetric root locus, Ackermann's formula, one
    Lyapunov solve for ``S``, then ``newton_steps − 1`` Newton–Kleinman steps); a point
    is accepted from it only with a closed loop stable by the margin and a relative
    residual at rounding level (``<= min(rtol, 10⁻¹⁴)``, after one extra Newton step if
    needed), otherwise it goes on to the next stage. Multi-input problems,
    ``newton_steps = 0`` and the rejected points take the batched Hamiltonian path
    (eigen-decomposition, ``S = U₂ U₁⁻¹``, then ``newton_steps`` batched
    Newton–Kleinman corrections). A point is rejected from the Hamiltonian path when
    its eigenvalues do not split into ``n`` with real part below ``−10⁻¹⁰ max|λ|`` and
    ``n`` above ``+10⁻¹⁰ max|λ|`` (a closed-loop pole near the imaginary axis), when
    ``U₁`` is numerically singular, when its relative residual exceeds ``rtol`` or when
    its closed loop is not stable by the margin. Rejected points are solved one by one
    as :func:`lqr` does (scipy's generalised Schur method, which handles near-axis
    poles more robustly); a point that fails there too raises :class:`RiccatiError`,
    and when the PBH test finds the cause (an uncontrollable mode with
    ``Re λ >= −2.2·10⁻¹³ ‖H‖`` or an unobservable one within that margin of the
    imaginary axis) the message names the point, the mode and the remedy.
    Above 12 states (``n > 12``) the batched stages are skipped and every point is
    solved that way; time and memory then grow like ``n³`` and ``n²`` per point rather
    than with the ``n⁴``-sized batched systems. Whichever path produced them, the
    returned solutions all satisfy ``residual <= rtol`` in balanced coordinates, and
    every closed-loop pole has ``Re E < −2.2·10⁻¹³ ‖H‖`` (``‖H‖`` the Frobenius norm of
    the balanced Hamiltonian).

    Parameters
    ----------
    A
        State matrices, shape ``(M, n, n)`` (``(n, n)`` is one system).
    B
        Input matrices, shape ``(M, n, m)`` or shared ``(n, m)``.
    Q
        State weights, shared ``(n, n)`` or stacked ``(M, n, n)``, symmetric.
    R
        Input weights, shared ``(m, m)`` (a scalar for ``m = 1``) or stacked
        ``(M, m, m)``, symmetric positive definite.
    N
        Cross weights, shared ``(n, m)`` or stacked ``(M, n, m)``; zero when omitted.
    rtol
        Largest accepted relative ARE residual, in balanced coordinates.
    newton_steps
        Newton–Kleinman polishing steps on the batched solutions (0 .. 5; one is
        usually enough: Newton converges quadratically from the eigenvector solution).
        On the single-input path the Lyapunov solve that gives ``S`` from the
        pole-placement gain is the first of them; with ``0`` that path is skipped.
    return_info
        Also return an :class:`LqrBatchInfo` (which path solved which point, residuals).

    Returns
    -------
    K : numpy.ndarray
        Gains, shape ``(M, m, n)``.
    S : numpy.ndarray
        ARE solutions, shape ``(M, n, n)``.
    E : numpy.ndarray
        Closed-loop poles [1/s], shape ``(M, n)``, least stable first per row.
    info : LqrBatchInfo
        Only with ``return_info=True``.

    Raises
    ------
    ParameterError
        Invalid shapes or weights (as :func:`lqr`), naming the first bad point.
    RiccatiError
        A point with an uncontrollable or axis-unobservable mode (found by the PBH
        test; the message names the point as ``point [k] of M``, the mode, the states
        it lives in and what to change), or one that the per-point stage cannot solve
        either.

    Examples
    --------
    The hand-wheel angle of the steer-by-wire plant is an integrator; a weight that
    leaves it out cannot see it:

    >>> import numpy as np
    >>> from rwsteer.models import Parameters, linearize_sweep
    >>> sw = linearize_sweep("sbw", [10.0], Parameters.reference())
    >>> lqr_batch(sw.A, sw.B[:, :, :1], np.diag([0, 0, 1e-6, 0]), 1 / 144)
    Traceback (most recent call last):
        ...
    rwsteer.errors.RiccatiError: point [0] of 1: ... the mode λ = 0 (mostly x[3]) ... Q[3, 3] > 0
    >>> K, S, E = lqr_batch(sw.A, sw.B[:, :, :1], np.diag([0, 0, 1e-6, 1e-6]), 1 / 144)
    >>> bool(E.real.max() < -0.3)
    True
    """
    K, S, E, info = _lqr_batch_impl(A, B, Q, R, N, rtol, newton_steps)
    if return_info:
        return K, S, E, info
    return K, S, E
