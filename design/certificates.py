"""Pole-region certificates (Chilali & Gahinet): one matrix, a batch, or a common ``P``.

Theory
------
An *LMI region* is ``D = {s ∈ ℂ : f_D(s) = L + M s + Mᵀ s̄ ≺ 0}`` with real symmetric
``L`` and real ``M`` (``m × m``). Chilali and Gahinet's theorem: every eigenvalue of a
real matrix ``A`` lies in ``D`` if and only if there is a symmetric ``P ≻ 0`` with

    ``M_D(A, P) = L ⊗ P + M ⊗ (A P) + Mᵀ ⊗ (A P)ᵀ ≺ 0``.

(Sufficiency: for a unit left eigenvector ``wᴴ A = λ wᴴ``, ``wᴴ A P w = λ wᴴ P w`` and
``wᴴ P Aᵀ w = λ̄ wᴴ P w``, so the compression of ``M_D`` by ``I_m ⊗ w`` is
``(wᴴ P w) f_D(λ)`` with ``wᴴ P w > 0``; it is negative definite, so ``λ ∈ D``.
Necessity is Chilali and Gahinet's (IEEE TAC 1996, Theorem 2.2), which generalises
Lyapunov's theorem, the case ``f_D(s) = s + s̄``.) An intersection of LMI regions is the
LMI region of the block-diagonal ``f_D``, so a region of several parts is certified by
one *common* ``P``. The parts of a :class:`~rwsteer.design.PoleRegion`:

* decay ``Re s < −σ``: ``L = 2σ``, ``M = 1``, so ``A P + P Aᵀ + 2σ P ≺ 0``;
* damping sector of half-angle ``θ = arccos ζ`` about the negative real axis,
  ``|Im s| cos θ < −Re s sin θ``: ``L = 0``, ``M = [[sin θ, cos θ], [−cos θ, sin θ]]``,
  so ``[[sin θ (AP + PAᵀ), cos θ (AP − PAᵀ)], [cos θ (PAᵀ − AP), sin θ (AP + PAᵀ)]] ≺ 0``;
* disk ``|s| < ω`` about 0: ``L = −ω I₂``, ``M = [[0, 1], [0, 0]]``, so
  ``[[−ω P, A P], [P Aᵀ, −ω P]] ≺ 0``.

For a pole ``λ = x + i y`` write its *slack* to each part, positive inside:
``s_decay = −x − σ``; ``s_sector = −(x sin θ + |y| cos θ)``, the signed distance to the
nearer boundary line of the sector; ``s_disk = ω − |λ|``. The largest eigenvalue of
``f_D(λ)`` is ``−2 s_decay``, ``−2 s_sector`` (the Hermitian ``2 [[x sin θ, i y cos θ],
[−i y cos θ, x sin θ]]`` has eigenvalues ``2 (x sin θ ± y cos θ)``) and ``−s_disk``
(``[[−ω, λ], [λ̄, −ω]]`` has eigenvalues ``−ω ± |λ|``).

The LMI regions are open, :class:`PoleRegion` is closed (except ``Re s < 0`` for
``σ = 0``): a certificate proves the poles strictly inside, which implies
:meth:`PoleRegion.contains`. Because ``M_D(A, P)`` is affine in ``A`` for fixed ``P``, a
common ``P`` for the vertices ``A_i`` of a polytope certifies every matrix of the
polytope (quadratic D-stability; sufficient, not necessary).

A certificate for one matrix without a solver
---------------------------------------------
*Eigenvector candidate.* Let ``A`` be real and diagonalisable, ``A V = V Λ`` with unit
columns, the eigenvector of ``λ̄`` the conjugate of that of ``λ`` (as LAPACK returns
them). Then ``V̄ = V Π`` for a permutation ``Π``, so ``V Vᴴ`` equals its conjugate and is
real; ``P = Re(V Vᴴ)`` only drops rounding, and ``P ≻ 0`` as ``V`` is invertible. Since
``A`` is real, ``A P = V Λ Vᴴ`` and ``P Aᵀ = (A P)ᴴ = V Λ̄ Vᴴ``, hence

    ``M_D(A, P) = (I_m ⊗ V) (L ⊗ I + M ⊗ Λ + Mᵀ ⊗ Λ̄) (I_m ⊗ V)ᴴ``.

The middle factor is, after the permutation that gathers the ``m`` rows and columns
of each eigenvalue, block diagonal with the blocks ``f_D(λ_i)``. Written out per part:
``A P + P Aᵀ + 2σ P = V diag(−2 s_decay(λ_i)) Vᴴ``; the sector matrix is ``I₂ ⊗ V``
times ``[[2 sin θ Re Λ, 2i cos θ Im Λ], [−2i cos θ Im Λ, 2 sin θ Re Λ]]`` times its
conjugate transpose, whose eigenvalues are ``2 (Re λ_i sin θ ± Im λ_i cos θ)``; the
disk matrix is ``I₂ ⊗ V`` times ``[[−ω I, Λ], [Λ̄, −ω I]]`` (eigenvalues
``−ω ± |λ_i|``) times its conjugate transpose. A congruence with an invertible matrix
keeps the signs of the eigenvalues (Sylvester), so ``M_D(A, P) ≺ 0`` for every part whose
region strictly contains all eigenvalues. Quantitatively (Ostrowski),
``λ_max(M_D) ≤ −c s_min σ_min(V)²`` (``c = 2, 2, 1``) while ``λ_max(P) = σ_max(V)²``:
the margin is the poles' distance to the boundary divided by ``cond(V)²``.

*Lyapunov candidate* (decay part). If every pole has ``Re λ < −σ``, the Lyapunov equation
``(A + σI) P + P (A + σI)ᵀ = −I`` has the unique solution
``P = ∫₀^∞ e^{(A+σI)t} e^{(A+σI)ᵀt} dt ≻ 0``, which satisfies the decay LMI with
the residual exactly ``−I``, diagonalisable ``A`` or not; the sector and disk LMIs hold
for it only sometimes, which the verification decides. For ``n ≤ 8`` it is solved in
batches as a linear system in the ``n(n+1)/2`` entries of the symmetric ``P`` (the
batched Lyapunov solver of :mod:`rwsteer.design.lqr`), else by
:func:`scipy.linalg.solve_continuous_lyapunov` matrix by matrix.

*Which one.* The Lyapunov candidate is tried first on every matrix that steps 1 and 2
of the status rule leave (poles inside with a margin, so the equation is regular); the
eigenvector candidate where the Lyapunov ``P`` fails the verification, and as the
diagnostic ``P`` of matrices with poles outside or on the boundary. The reasons: the
Lyapunov ``P`` exists for every such matrix, defective or not; its decay residual is
exactly ``−I`` and, since ``‖e^{(A+σI)t}‖ ≤ cond(V) e^{−s t}`` gives
``‖P‖ ≤ cond(V)² / (2 s)`` (``s`` the smallest decay slack), its relative decay margin
``1 / (2 R_decay ‖P‖)`` is at least the eigenvector candidate's guaranteed
``s / (R_decay cond(V)²)``; on the reference machine's LQR loops it verifies everywhere,
the sector included, with 3–10 times the eigenvector margin (it weights the slow modes,
the ones near the boundary). The eigenvector ``P`` is the one with a guarantee for the
sector and the disk, so it is the fallback.

*Status rule* (:func:`certify`, :func:`certify_batch`), per matrix, in this order:

1. ``"infeasible"`` when some pole is outside the region by more than the uncertainty
   of the computed eigenvalues, ``s_part < −u``. The LMIs are necessary conditions, so
   no ``P`` exists. ``u = min(cond(V) ε, (2‖Ã‖ + ε)^{1−1/n} ε^{1/n})`` with
   ``ε = 10 n eps ‖Ã‖`` the backward error of the eigenvalue solver (Bauer–Fike and
   Elsner bounds). The message names the pole, the part and the distance.
2. ``"not-certified"`` (*on the boundary*) when some pole has ``s_part ≤ tol_part``,
   ``tol_part = LMI_TOLERANCE · R_part`` with ``R_decay = ‖Ã‖ + σ``,
   ``R_sector = ‖Ã‖``, ``R_disk = ω + ‖Ã‖``. This is exact for the verification below,
   not a heuristic: the compression above gives, for *every* ``P ≻ 0``,
   ``λ_max(M_D) ≥ −c s_part λ_max(P)``, i.e. ``λ_max(M_D) / scale ≥ −s_part / R_part``,
   so no ``P`` can pass ``λ_max / scale ≤ −LMI_TOLERANCE``. The message says which part
   and how far; design for a slightly tighter region.
3. ``"certified"`` when a candidate (Lyapunov, else eigenvector) passes the
   verification (below).
4. ``"not-certified"`` otherwise: the poles are inside with a margin but neither
   candidate verifies (a defective or badly conditioned eigenvector matrix); the
   message gives ``cond(V)`` and the failed checks. The common-``P`` SDP of
   :func:`certify_common` may still find a certificate.

The SDP for a set of matrices
-----------------------------
:func:`certify_common` seeks one ``P`` for several matrices (the robust certificates of
:mod:`rwsteer.design.robust` use it for polytope vertices). It solves, with cvxpy and
Clarabel (imported on first use), the normalised feasibility problem without objective
``P̃ ⪰ I`` and, for each part and matrix, ``M_D(Ã_i, P̃) + μ (I ⊗ P̃) ⪯ 0`` with
``μ = SOLVER_MARGIN · ρ``, ``ρ = max_i ‖Ã_i‖₂ + σ`` (the disk in the form divided by
``ω``): the LMIs of a region shrunk by a small fixed margin. Minimising a bound on
``‖P̃‖`` drives the LMIs onto that margin and Clarabel then often stops at
"AlmostSolved"; the plain feasibility problem does not. Each problem is built once per
(state dimension, matrix count, active parts) with ``cp.Parameter`` data (DPP) and
re-solved, always with ``solver=cp.CLARABEL``. Its status must be ``optimal``
(``optimal_inaccurate`` is not). Clarabel's panics and cvxpy's ``SolverError`` become
``"not-certified"`` with the reason. ``"infeasible"`` needs poles outside the region
(a matrix of the set with :meth:`PoleRegion.contains` false).

Numerics and verification
-------------------------
* The matrices are balanced first by an exact power-of-two diagonal similarity
  ``Ã = T⁻¹ A T`` (:func:`rwsteer.design._linalg.balance`: LAPACK's ``gebal`` scaling,
  the one :func:`scipy.linalg.matrix_balance` calls, vectorised: same ``T``), per matrix
  for :func:`certify_batch`, one ``T`` for the whole set in :func:`certify_common`
  (:func:`rwsteer.design._linalg.common_balance`, balancing the entrywise envelope).
  Certificates are computed and checked for ``Ã``; ``P = T P̃ T`` certifies ``A``
  because ``M_D(A, T P̃ T) = (I ⊗ T) M_D(Ã, P̃) (I ⊗ T)`` is a congruence.
* Nothing is called certified on a candidate's construction or a solver's word:
  ``P̃`` finite and symmetric to ``SYMMETRY_TOLERANCE`` (``‖P̃ − P̃ᵀ‖_F / ‖P̃‖₂``, an
  upper bound of the 2-norm ratio), ``λ_min(P̃) >
  P_TOLERANCE · λ_max(P̃)``, every LMI evaluated in numpy with ``P̃`` must have
  ``λ_max ≤ −LMI_TOLERANCE · scale`` (``scale = 2(‖Ã‖ + σ)‖P̃‖`` for the decay,
  ``2‖Ã‖‖P̃‖`` for the sector, ``(ω + ‖Ã‖)‖P̃‖`` for the disk: the size of the terms, so
  the margin is far above rounding), and the eigenvalues must lie in the region
  (:meth:`PoleRegion.contains`).
"""

from __future__ import annotations

import math
import operator
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Final, Literal, cast, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..models.parameters import ParameterError
from ._linalg import balance, common_balance
from .regions import PoleRegion
from .riccati import lyapunov_batch as _lyapunov_stack

__all__ = [
    "LMI_TOLERANCE",
    "P_TOLERANCE",
    "REGION_PARTS",
    "SOLVER_MARGIN",
    "SYMMETRY_TOLERANCE",
    "Certificate",
    "CertificateBatch",
    "CertificateMethod",
    "CertificateStatus",
    "certify",
    "certify_batch",
    "certify_common",
    "region_lmi_matrices",
    "region_lmi_residuals",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
BoolArray = NDArray[np.bool_]

CertificateStatus = Literal["certified", "not-certified", "infeasible"]
"""Outcome of a certificate: proven, not proven (with the reason), or proven impossible."""

CertificateMethod = Literal["eigenvector", "lyapunov", "sdp"]
"""How ``P`` was found: ``Re(V Vᴴ)``, the Lyapunov equation, or the common-``P`` SDP."""

REGION_PARTS: Final[tuple[str, ...]] = ("decay", "sector", "disk")
"""Names of the LMI parts of a region, in the order they are reported."""

SOLVER_MARGIN: Final = 1e-6
"""``μ / ρ`` of the SDP: the solved LMIs are ``M_D + μ (I ⊗ P) ⪯ 0``, ``μ = SOLVER_MARGIN · ρ``."""

LMI_TOLERANCE: Final = 1e-9
"""Required relative margin: ``λ_max(M_D(A, P)) ≤ −LMI_TOLERANCE · scale`` (see module)."""

P_TOLERANCE: Final = 1e-9
"""Required ``λ_min(P) / λ_max(P)`` of the (balanced) certificate matrix."""

SYMMETRY_TOLERANCE: Final = 1e-9
"""Allowed ``‖P − Pᵀ‖ / ‖P‖₂`` of a candidate ``P`` before it is symmetrised."""

_EIG_BACKWARD: Final = 10.0 * float(np.finfo(float).eps)
"""Backward error of the eigenvalue solver per unit of ``n ‖Ã‖₂`` (LAPACK ``geev``)."""

_KRONECKER_MAX_N: Final = 8
"""Largest state dimension whose Lyapunov equations are solved as one batched linear system."""

_TINY: Final = float(np.finfo(float).tiny)

_VERIFIED: Final = (
    f"lambda_min(P) > {P_TOLERANCE:g} lambda_max(P), every LMI has "
    f"lambda_max <= -{LMI_TOLERANCE:g} scale, the poles are in the region"
)


# ====================================================================== input checks
def _active_parts(region: PoleRegion) -> tuple[str, ...]:
    parts = ["decay"]
    if region.damping_ratio > 0.0:
        parts.append("sector")
    if math.isfinite(region.frequency):
        parts.append("disk")
    return tuple(parts)


def _sym(M: FloatArray) -> FloatArray:
    out: FloatArray = 0.5 * (M + np.swapaxes(M, -1, -2))
    return out


def _check_region(region: object) -> PoleRegion:
    if not isinstance(region, PoleRegion):
        raise ParameterError(
            f"region = {region!r} is not allowed; allowed: a rwsteer PoleRegion instance"
        )
    return region


def _real_array(A: object, name: str) -> FloatArray:
    if np.iscomplexobj(cast(Any, A)):
        raise ParameterError(f"{name} is complex; allowed: a real matrix")
    try:
        arr = np.array(A, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {A!r} is not a real matrix") from None
    return arr


def _check_square(A: object, name: str = "A") -> FloatArray:
    arr = _real_array(A, name)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1] or arr.shape[0] == 0:
        raise ParameterError(
            f"{name} has shape {arr.shape}; allowed: a non-empty square matrix (n, n)"
        )
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} has non-finite entries; allowed: finite real numbers")
    return arr


def _check_stack(A: object, name: str, *, allow_empty: bool) -> FloatArray:
    arr = _real_array(A, name)
    if (
        arr.ndim != 3
        or arr.shape[1] != arr.shape[2]
        or arr.shape[1] == 0
        or (arr.shape[0] == 0 and not allow_empty)
    ):
        least = 0 if allow_empty else 1
        raise ParameterError(
            f"{name} has shape {arr.shape}; allowed: a stack of square matrices (N, n, n) "
            f"with N >= {least}, n >= 1"
        )
    if not np.all(np.isfinite(arr)):
        k = int(np.argmax(~np.isfinite(arr).reshape(arr.shape[0], -1).all(axis=1)))
        raise ParameterError(f"{name}[{k}] has non-finite entries; allowed: finite real numbers")
    return arr


# ====================================================================== LMI matrices
def _lmi_matrices_batch(A: FloatArray, P: FloatArray, region: PoleRegion) -> dict[str, FloatArray]:
    """``M_D(A_k, P_k)`` of each active part for stacks ``(N, n, n)`` (``P`` symmetric)."""
    AP = A @ P
    APt = np.swapaxes(AP, -1, -2)
    out = {"decay": _sym(AP + APt + 2.0 * region.decay * P)}
    if region.damping_ratio > 0.0:
        s, c = math.sin(region.sector_angle), math.cos(region.sector_angle)
        X, Y = AP + APt, AP - APt
        top = np.concatenate([s * X, c * Y], axis=-1)
        bottom = np.concatenate([-c * Y, s * X], axis=-1)
        out["sector"] = _sym(np.concatenate([top, bottom], axis=-2))
    if math.isfinite(region.frequency):
        w = region.frequency
        top = np.concatenate([-w * P, AP], axis=-1)
        bottom = np.concatenate([APt, -w * P], axis=-1)
        out["disk"] = _sym(np.concatenate([top, bottom], axis=-2))
    return out


def _lmi_max_eigs(A: FloatArray, P: FloatArray, region: PoleRegion) -> dict[str, FloatArray]:
    """``λ_max(M_D(A_k, P_k))`` of each active part, ``(N,)`` each, for stacks ``(N, n, n)``.

    The decay and disk matrices of :func:`_lmi_matrices_batch` are passed to
    ``eigvalsh`` as they are. The real ``2n × 2n`` sector matrix
    ``[[sin θ X, cos θ Y], [−cos θ Y, sin θ X]]`` (``X = AP + PAᵀ`` symmetric,
    ``Y = AP − PAᵀ`` skew) is the real form of the Hermitian ``H = sin θ X − i cos θ Y``:
    it is unitarily similar to ``diag(H, H̄)``, so it has the eigenvalues of ``H``, each
    twice, and the ``n × n`` complex problem gives the same ``λ_max`` for less work.
    """
    if A.shape[0] == 0:
        return {part: np.zeros(0) for part in _active_parts(region)}
    AP = A @ P
    APt = np.swapaxes(AP, -1, -2)
    X, Y = AP + APt, AP - APt  # exactly symmetric and exactly skew in floating point
    out = {"decay": np.linalg.eigvalsh(X + 2.0 * region.decay * P)[:, -1]}
    if region.damping_ratio > 0.0:
        s, c = math.sin(region.sector_angle), math.cos(region.sector_angle)
        out["sector"] = np.linalg.eigvalsh(s * X - 1j * c * Y)[:, -1]
    if math.isfinite(region.frequency):
        w = region.frequency
        top = np.concatenate([-w * P, AP], axis=-1)
        bottom = np.concatenate([APt, -w * P], axis=-1)
        out["disk"] = np.linalg.eigvalsh(_sym(np.concatenate([top, bottom], axis=-2)))[:, -1]
    return {part: np.asarray(top, dtype=float) for part, top in out.items()}


def _scale_factors(norm_A: FloatArray, region: PoleRegion) -> dict[str, FloatArray]:
    """``scale / ‖P‖₂`` of each active part (the size of the LMI terms per unit ``P``)."""
    out = {"decay": 2.0 * (norm_A + region.decay)}
    if region.damping_ratio > 0.0:
        out["sector"] = 2.0 * norm_A
    if math.isfinite(region.frequency):
        out["disk"] = region.frequency + norm_A
    return out


def region_lmi_matrices(A: ArrayLike, P: ArrayLike, region: PoleRegion) -> dict[str, FloatArray]:
    """The Chilali–Gahinet matrices ``M_D(A, P)`` of each active part of a region.

    Parameters
    ----------
    A
        State matrix [1/s], shape ``(n, n)``.
    P
        Symmetric candidate matrix, shape ``(n, n)`` (symmetrised here).
    region
        Pole region; the sector part is present for ``damping > 0``, the disk for a
        finite ``frequency``.

    Returns
    -------
    dict
        ``{"decay": (n, n), "sector": (2n, 2n), "disk": (2n, 2n)}`` (active parts only),
        symmetric matrices; all negative definite iff ``P`` certifies the region.

    Raises
    ------
    ParameterError
        ``A`` or ``P`` is not a finite real square matrix, their shapes differ, or
        ``region`` is not a PoleRegion.
    """
    region = _check_region(region)
    A_ = _check_square(A, "A")
    P_ = _sym(_check_square(P, "P"))
    if P_.shape != A_.shape:
        raise ParameterError(f"P has shape {P_.shape}; allowed: the shape of A, {A_.shape}")
    return {k: v[0] for k, v in _lmi_matrices_batch(A_[None], P_[None], region).items()}


def region_lmi_residuals(
    A: ArrayLike, P: ArrayLike, region: PoleRegion
) -> tuple[dict[str, float], dict[str, float]]:
    """Largest eigenvalue of each region LMI, absolute and relative to its scale.

    Parameters
    ----------
    A
        State matrix [1/s], shape ``(n, n)``.
    P
        Symmetric candidate matrix, shape ``(n, n)``.
    region
        Pole region.

    Returns
    -------
    tuple of dict
        ``(absolute, relative)``: ``λ_max(M_D)`` per part (units of ``A`` times those of
        ``P``) and ``λ_max(M_D) / scale`` (see the module docstring); a part certifies
        when ``relative ≤ −LMI_TOLERANCE``.
    """
    mats = region_lmi_matrices(A, P, region)
    A_ = np.asarray(A, dtype=float)
    P_ = _sym(np.asarray(P, dtype=float))
    norm_P = max(float(np.linalg.norm(P_, 2)), _TINY)
    factors = _scale_factors(np.array(float(np.linalg.norm(A_, 2))), region)
    absolute = {k: float(np.linalg.eigvalsh(M)[-1]) for k, M in mats.items()}
    relative = {k: absolute[k] / max(float(factors[k]) * norm_P, _TINY) for k in mats}
    return absolute, relative


# ====================================================================== balancing
def _unbalance(P_scaled: FloatArray, scale: FloatArray) -> FloatArray:
    """``T P̃ T`` for stacks: ``P̃ (..., n, n)``, ``t (..., n)``."""
    out: FloatArray = P_scaled * scale[..., :, None] * scale[..., None, :]
    return out


# ====================================================================== verification
@dataclass(frozen=True, kw_only=True)
class _BatchCheck:
    """Verification of candidates ``P̃_k`` for balanced matrices ``Ã_k`` (arrays ``(N,)``)."""

    ok: BoolArray
    finite: BoolArray
    asymmetry: FloatArray
    p_min: FloatArray
    p_max: FloatArray
    absolute: dict[str, FloatArray]
    relative: dict[str, FloatArray]
    inside: BoolArray
    P: FloatArray


def _poles_inside(poles: ComplexArray, region: PoleRegion) -> BoolArray:
    """:meth:`PoleRegion.contains` for each row of ``poles (N, n)``."""
    inside: BoolArray = region.distances(poles).min(axis=-1) >= 0.0
    if region.decay == 0.0:
        inside &= ~np.any(poles.real >= 0.0, axis=-1)
    return inside


def _norm2(A: FloatArray) -> FloatArray:
    """Spectral norms of a stack ``(N, n, n)``: ``sqrt(λ_max(AᵀA))``, shape ``(N,)``."""
    top = np.linalg.eigvalsh(np.swapaxes(A, -1, -2) @ A)[..., -1]
    out: FloatArray = np.sqrt(np.maximum(top, 0.0))
    return out


def _verify_batch(
    scaled: FloatArray,
    P: FloatArray,
    region: PoleRegion,
    inside: BoolArray,
    norm_A: FloatArray,
) -> _BatchCheck:
    """Independent numpy checks of ``P̃_k`` for ``Ã_k``, stacks ``(N, n, n)``.

    ``inside`` is :meth:`PoleRegion.contains` of each matrix's poles and ``norm_A`` the
    spectral norms ``‖Ã_k‖₂``. Non-finite candidates are checked as the identity and
    marked failed.
    """
    N, n, _ = scaled.shape
    finite = np.asarray(np.isfinite(P).reshape(N, n * n).all(axis=1), dtype=bool)
    P = np.where(finite[:, None, None], P, np.eye(n))
    Ps = _sym(P)
    ev = np.asarray(np.linalg.eigvalsh(Ps), dtype=float) if N else np.zeros((0, n))
    p_min, p_max = ev[:, 0], ev[:, -1]
    norm_P = np.maximum(np.maximum(np.abs(p_min), np.abs(p_max)), _TINY)
    # The Frobenius norm bounds the 2-norm: a pass here is a pass of the 2-norm test.
    asymmetry = np.linalg.norm(P - np.swapaxes(P, -1, -2), axis=(-2, -1)) / norm_P
    factors = _scale_factors(norm_A, region)
    absolute: dict[str, FloatArray] = {}
    relative: dict[str, FloatArray] = {}
    worst = np.full(N, -np.inf)
    for part, top in _lmi_max_eigs(scaled, Ps, region).items():
        absolute[part] = top
        relative[part] = top / np.maximum(factors[part] * norm_P, _TINY)
        worst = np.maximum(worst, relative[part])
    ok = (
        finite
        & (asymmetry <= SYMMETRY_TOLERANCE)
        & (p_min > P_TOLERANCE * p_max)
        & (worst <= -LMI_TOLERANCE)
        & inside
    )
    return _BatchCheck(
        ok=ok,
        finite=finite,
        asymmetry=asymmetry,
        p_min=p_min,
        p_max=p_max,
        absolute=absolute,
        relative=relative,
        inside=inside,
        P=Ps,
    )


def _reasons(check: _BatchCheck, k: int, *, outside: str) -> list[str]:
    """Why candidate ``k`` failed the verification (empty if it passed)."""
    if not check.finite[k]:
        return ["P has non-finite entries"]
    out: list[str] = []
    if not check.asymmetry[k] <= SYMMETRY_TOLERANCE:
        out.append(f"P is not symmetric (relative asymmetry {check.asymmetry[k]:.3g})")
    if not check.p_min[k] > P_TOLERANCE * check.p_max[k]:
        out.append(
            f"P is not positive definite to the relative tolerance {P_TOLERANCE:g} "
            f"(eigenvalues {check.p_min[k]:.3g} .. {check.p_max[k]:.3g})"
        )
    for part in (p for p in REGION_PARTS if p in check.relative):
        rel = float(check.relative[part][k])
        if not rel <= -LMI_TOLERANCE:
            out.append(
                f"{part} LMI not negative definite by the relative margin {LMI_TOLERANCE:g} "
                f"(lambda_max / scale = {rel:.3g})"
            )
    if not check.inside[k]:
        out.append(outside)
    return out


# ====================================================================== results
def _frozen(a: ArrayLike | None) -> Any:
    if a is None:
        return None
    arr = np.array(a, copy=True)
    arr.flags.writeable = False
    return arr


def _json_matrix(M: FloatArray | None) -> list[list[float]] | None:
    return None if M is None else [[float(x) for x in row] for row in M]


def _finite_or_none(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


@dataclass(frozen=True, kw_only=True, eq=False)
class Certificate:
    """Result of :func:`certify`, :func:`certify_common`, or one item of a batch.

    Attributes
    ----------
    status : str
        ``"certified"`` (a verified ``P``), ``"not-certified"`` (no proof either way;
        see ``message``) or ``"infeasible"`` (poles outside the region, so no ``P``
        exists).
    P : numpy.ndarray or None
        Certificate in the coordinates of the given matrix, shape ``(n, n)``, with
        ``M_D(A, P) ≺ 0`` for every part when the status is ``"certified"``; otherwise the
        unverified candidate (kept for diagnosis) or ``None``.
    P_min_eig : float or None
        Smallest eigenvalue of the balanced ``P̃`` (units of ``P̃``; ``≥ 1`` up to the
        solver tolerance for ``method == "sdp"``).
    lmi_max_eig : Mapping[str, float]
        Largest eigenvalue of each part's LMI evaluated with ``P̃`` and ``Ã`` (balanced
        coordinates; the units of ``A`` times those of ``P̃``); the worst matrix for
        :func:`certify_common`.
    solver_status : str
        ``"none"`` for :func:`certify` and :func:`certify_batch` (no solver runs);
        for :func:`certify_common` the cvxpy status, or ``"solver_error"`` /
        ``"solver_panic"``.
    message : str
        Why the status was given.
    region : PoleRegion
        The region.
    poles : numpy.ndarray
        Eigenvalues [1/s], shape ``(n,)``; ``(k, n)`` for :func:`certify_common`.
    pole_margin : float
        Signed distance of the poles to the region boundary [1/s] (> 0 inside),
        :meth:`PoleRegion.margin`.
    scaling : numpy.ndarray
        Diagonal of the balancing ``T``: ``Ã = T⁻¹ A T``, ``P = T P̃ T``, shape ``(n,)``.
    P_scaled : numpy.ndarray or None
        The balanced certificate ``P̃``, shape ``(n, n)``.
    lmi_relative : Mapping[str, float]
        ``λ_max / scale`` per part; certified parts are ``≤ −LMI_TOLERANCE``.
    solve_time : float
        Wall time of the computation and the checks [s]; for an item of a
        :class:`CertificateBatch` the batch's time divided by its length.
    method : str
        How ``P`` was obtained, :data:`CertificateMethod`: ``"eigenvector"``
        (``Re(V Vᴴ)``), ``"lyapunov"`` or ``"sdp"``.
    """

    status: CertificateStatus
    P: FloatArray | None
    P_min_eig: float | None
    lmi_max_eig: Mapping[str, float]
    solver_status: str
    message: str
    region: PoleRegion
    poles: ComplexArray
    pole_margin: float
    scaling: FloatArray
    P_scaled: FloatArray | None
    lmi_relative: Mapping[str, float]
    solve_time: float
    method: CertificateMethod

    @property
    def certified(self) -> bool:
        """True for a verified certificate."""
        return self.status == "certified"

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary (``P`` as nested lists, infinities as ``None``)."""
        return {
            "status": self.status,
            "solver_status": self.solver_status,
            "message": self.message,
            "region": self.region.as_dict(),
            "P": _json_matrix(self.P),
            "P_min_eig": _finite_or_none(self.P_min_eig),
            "lmi_max_eig": {k: float(v) for k, v in self.lmi_max_eig.items()},
            "lmi_relative": {k: float(v) for k, v in self.lmi_relative.items()},
            "pole_margin": _finite_or_none(self.pole_margin),
            "solve_time": self.solve_time,
            "method": self.method,
        }


@dataclass(frozen=True, kw_only=True, eq=False)
class CertificateBatch(Sequence[Certificate]):
    """Result of :func:`certify_batch`: ``N`` certificates held as read-only arrays.

    A sequence of :class:`Certificate` (``batch[k]``, ``len``, iteration), built on
    access, so that the batch itself costs no Python object per matrix.

    Attributes
    ----------
    region : PoleRegion
        The region.
    status : tuple of str
        Status of each matrix, length ``N``.
    method : tuple of str
        Candidate reported for each matrix (``"lyapunov"`` or ``"eigenvector"``).
    message : tuple of str
        Reason of each status.
    P, P_scaled : numpy.ndarray
        Candidates in the original and the balanced coordinates, shape ``(N, n, n)``
        (verified where the status is ``"certified"``).
    scaling : numpy.ndarray
        Balancing diagonals, shape ``(N, n)``.
    P_min_eig : numpy.ndarray
        Smallest eigenvalue of each ``P̃``, shape ``(N,)``.
    lmi_max_eig, lmi_relative : Mapping[str, numpy.ndarray]
        Per part, ``λ_max`` and ``λ_max / scale`` of each matrix, shape ``(N,)``.
    poles : numpy.ndarray
        Eigenvalues [1/s], shape ``(N, n)``.
    pole_margin : numpy.ndarray
        Region margin of each matrix's poles [1/s], shape ``(N,)``.
    solve_time : float
        Wall time of the whole batch [s].
    """

    region: PoleRegion
    status: tuple[CertificateStatus, ...]
    method: tuple[CertificateMethod, ...]
    message: tuple[str, ...]
    P: FloatArray
    P_scaled: FloatArray
    scaling: FloatArray
    P_min_eig: FloatArray
    lmi_max_eig: Mapping[str, FloatArray]
    lmi_relative: Mapping[str, FloatArray]
    poles: ComplexArray
    pole_margin: FloatArray
    solve_time: float

    @property
    def certified(self) -> BoolArray:
        """Boolean array ``(N,)``: which matrices are certified."""
        return np.array([s == "certified" for s in self.status], dtype=bool)

    def __len__(self) -> int:
        return len(self.status)

    def _item(self, k: int) -> Certificate:
        parts = tuple(self.lmi_max_eig)
        return Certificate(
            status=self.status[k],
            P=self.P[k],
            P_min_eig=float(self.P_min_eig[k]),
            lmi_max_eig=MappingProxyType({p: float(self.lmi_max_eig[p][k]) for p in parts}),
            solver_status="none",
            message=self.message[k],
            region=self.region,
            poles=self.poles[k],
            pole_margin=float(self.pole_margin[k]),
            scaling=self.scaling[k],
            P_scaled=self.P_scaled[k],
            lmi_relative=MappingProxyType({p: float(self.lmi_relative[p][k]) for p in parts}),
            solve_time=self.solve_time / max(len(self), 1),
            method=self.method[k],
        )

    @overload
    def __getitem__(self, index: int) -> Certificate: ...

    @overload
    def __getitem__(self, index: slice) -> tuple[Certificate, ...]: ...

    def __getitem__(self, index: int | slice) -> Certificate | tuple[Certificate, ...]:
        if isinstance(index, slice):
            return tuple(self._item(k) for k in range(*index.indices(len(self))))
        k = operator.index(index)
        if not -len(self) <= k < len(self):
            raise IndexError(f"index {k} is out of range for {len(self)} certificates")
        return self._item(k % len(self))

    def __iter__(self) -> Iterator[Certificate]:
        return (self._item(k) for k in range(len(self)))

    def as_dicts(self) -> list[dict[str, Any]]:
        """``[self[k].as_dict() for k in range(len(self))]``, built from the stacked arrays
        (one conversion per array instead of one certificate object per matrix)."""
        n = len(self)
        parts = tuple(self.lmi_max_eig)
        region = self.region.as_dict()
        P = self.P.tolist()
        p_min = [_finite_or_none(x) for x in self.P_min_eig.tolist()]
        margin = [_finite_or_none(x) for x in self.pole_margin.tolist()]
        lmi_max = {q: self.lmi_max_eig[q].tolist() for q in parts}
        lmi_rel = {q: self.lmi_relative[q].tolist() for q in parts}
        t = self.solve_time / max(n, 1)
        return [
            {
                "status": self.status[k],
                "solver_status": "none",
                "message": self.message[k],
                "region": dict(region),
                "P": P[k],
                "P_min_eig": p_min[k],
                "lmi_max_eig": {q: lmi_max[q][k] for q in parts},
                "lmi_relative": {q: lmi_rel[q][k] for q in parts},
                "pole_margin": margin[k],
                "solve_time": t,
                "method": self.method[k],
            }
            for k in range(n)
        ]


# ====================================================================== direct certificates
def _slacks(poles: ComplexArray, region: PoleRegion) -> dict[str, FloatArray]:
    """Signed slack of each pole to each active part [1/s] (> 0 inside), ``(N, n)`` each."""
    x, y = poles.real, np.abs(poles.imag)
    out = {"decay": -x - region.decay}
    if region.damping_ratio > 0.0:
        th = region.sector_angle
        out["sector"] = -(x * math.sin(th) + y * math.cos(th))
    if math.isfinite(region.frequency):
        out["disk"] = region.frequency - np.abs(poles)
    return out


def _eig_uncertainty(norm_A: FloatArray, cond_V: FloatArray, n: int) -> FloatArray:
    """Bound on the error of the computed poles [1/s], ``(N,)`` (Bauer–Fike, Elsner)."""
    err = _EIG_BACKWARD * n * norm_A
    elsner = (2.0 * norm_A + err) ** (1.0 - 1.0 / n) * err ** (1.0 / n)
    with np.errstate(invalid="ignore", over="ignore"):
        bauer_fike = np.where(np.isfinite(cond_V), cond_V * err, np.inf)
    out: FloatArray = np.minimum(bauer_fike, elsner)
    return out


def _fmt_pole(z: complex) -> str:
    if z.imag == 0.0:
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{abs(z.imag):+.6g}j (and its conjugate)"


def _part_text(part: str, region: PoleRegion) -> str:
    if part == "decay":
        if region.decay == 0.0:
            return "stability limit Re s = 0"
        return f"decay limit Re s = -{region.decay:g}"
    if part == "sector":
        return f"damping sector zeta = {region.damping_ratio:g}"
    return f"frequency disk |s| = {region.frequency:g} rad/s"


def _distance_beyond(pole: complex, part: str, region: PoleRegion) -> float:
    """Euclidean distance [1/s] of a pole outside one part's set to that set."""
    if part == "decay":
        return pole.real + region.decay
    if part == "disk":
        return abs(pole) - region.frequency
    gap = math.atan2(abs(pole.imag), -pole.real) - region.sector_angle
    return abs(pole) * math.sin(gap) if gap < 0.5 * math.pi else abs(pole)


def _worst(values: dict[str, FloatArray], k: int) -> tuple[str, int]:
    """Part and pole index of the smallest entry of row ``k``."""
    best = ("decay", 0, math.inf)
    for part in (p for p in REGION_PARTS if p in values):
        j = int(np.argmin(values[part][k]))
        v = float(values[part][k, j])
        if v < best[2]:
            best = (part, j, v)
    return best[0], best[1]


def _lyapunov_batch(scaled: FloatArray, sigma: float) -> FloatArray:
    """Solutions of ``(Ã + σI) P + P (Ã + σI)ᵀ = −I``, stack ``(N, n, n)`` (NaN if singular).

    For ``n ≤ _KRONECKER_MAX_N`` the batched solver of the LQR module on the
    ``n(n+1)/2`` independent entries (``rwsteer.design.lqr``), else
    :func:`scipy.linalg.solve_continuous_lyapunov` matrix by matrix.
    """
    N, n, _ = scaled.shape
    eye = np.eye(n)
    B = scaled + sigma * eye
    if n <= _KRONECKER_MAX_N:
        # Acᵀ X + X Ac = C with Ac = Bᵀ is B X + X Bᵀ = C.
        X, _ = _lyapunov_stack(np.swapaxes(B, -1, -2), np.broadcast_to(-eye, B.shape))
        return X
    import scipy.linalg as sla  # here: the per-matrix path only (scipy.linalg costs ~0.3 s)

    out = np.full(scaled.shape, np.nan)
    for k in range(N):
        try:
            out[k] = sla.solve_continuous_lyapunov(B[k], -eye)
        except (np.linalg.LinAlgError, ValueError):
            continue
    return out


def _eig_batch(scaled: FloatArray) -> tuple[ComplexArray, ComplexArray, BoolArray]:
    """Eigenvalues ``(N, n)``, unit eigenvectors ``(N, n, n)`` and a converged flag ``(N,)``."""
    N, n, _ = scaled.shape
    try:
        lam, V = np.linalg.eig(scaled)
        return lam.astype(complex), V.astype(complex), np.ones(N, dtype=bool)
    except np.linalg.LinAlgError:
        pass
    lam_out = np.zeros((N, n), dtype=complex)
    V_out = np.broadcast_to(np.eye(n, dtype=complex), (N, n, n)).copy()
    ok = np.zeros(N, dtype=bool)
    for k in range(N):
        try:
            lam_k, V_k = np.linalg.eig(scaled[k])
        except np.linalg.LinAlgError:
            continue
        lam_out[k], V_out[k], ok[k] = lam_k, V_k, True
    return lam_out, V_out, ok


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    a.flags.writeable = False
    return a


def _direct(A: FloatArray, region: PoleRegion) -> CertificateBatch:
    """Solver-free certificates of a validated stack ``(N, n, n)`` (see the module)."""
    t0 = time.perf_counter()
    N, n, _ = A.shape
    scaled, scale = balance(A)
    poles, V, converged = _eig_batch(scaled)
    norm_A = _norm2(scaled) if N else np.zeros(0)

    # Eigenvector candidate P = Re(V Vᴴ); its eigenvalues are σ(V)², which give cond(V).
    P_eig = _sym((V @ np.conj(np.swapaxes(V, -1, -2))).real)
    slack = _slacks(poles, region)
    # Step 1 needs the eigenvalue uncertainty only where some pole has a negative slack.
    negative = np.zeros(N, dtype=bool)
    for values in slack.values():
        negative |= values.min(axis=1, initial=np.inf) < 0.0
    cond_V = np.ones(N)
    neg_idx = np.flatnonzero(negative)
    if neg_idx.size:
        ev = np.linalg.eigvalsh(P_eig[neg_idx])
        with np.errstate(divide="ignore", invalid="ignore"):
            cond_V[neg_idx] = np.where(
                converged[neg_idx] & (ev[:, 0] > 0.0), np.sqrt(ev[:, -1] / ev[:, 0]), np.inf
            )
    uncertainty = _eig_uncertainty(norm_A, cond_V, n)

    # The status rule of the module docstring, steps 1 and 2, from the poles alone.
    factors = _scale_factors(norm_A, region)
    tol = {p: LMI_TOLERANCE * (f if p == "disk" else 0.5 * f) for p, f in factors.items()}
    beyond = {p: v + uncertainty[:, None] for p, v in slack.items()}  # < 0: proven outside
    within = {p: v - tol[p][:, None] for p, v in slack.items()}  # <= 0: on the boundary
    outside = np.zeros(N, dtype=bool)
    boundary = np.zeros(N, dtype=bool)
    for part in slack:
        outside |= beyond[part].min(axis=1, initial=np.inf) < 0.0
        boundary |= within[part].min(axis=1, initial=np.inf) <= 0.0
    outside &= converged
    boundary &= converged & ~outside
    interior = converged & ~outside & ~boundary
    inside = converged & _poles_inside(poles, region)

    # Step 3: the Lyapunov candidate where it is regular, the eigenvector one elsewhere.
    lyap_idx = np.flatnonzero(interior)
    lyap = _verify_batch(
        scaled[lyap_idx],
        _lyapunov_batch(scaled[lyap_idx], region.decay),
        region,
        inside[lyap_idx],
        norm_A[lyap_idx],
    )
    use_lyap = np.zeros(N, dtype=bool)
    use_lyap[lyap_idx] = lyap.ok
    eig_idx = np.flatnonzero(~use_lyap)
    eig = _verify_batch(scaled[eig_idx], P_eig[eig_idx], region, inside[eig_idx], norm_A[eig_idx])

    P_s = np.empty_like(scaled)
    p_min = np.empty(N)
    ok = np.zeros(N, dtype=bool)
    absolute = {p: np.empty(N) for p in factors}
    relative = {p: np.empty(N) for p in factors}
    lyap_rows = np.flatnonzero(lyap.ok)
    for idx, chk, rows in (
        (lyap_idx[lyap_rows], lyap, lyap_rows),
        (eig_idx, eig, np.arange(eig_idx.size)),
    ):
        P_s[idx] = chk.P[rows]
        p_min[idx] = chk.p_min[rows]
        ok[idx] = chk.ok[rows]
        for part in factors:
            absolute[part][idx] = chk.absolute[part][rows]
            relative[part][idx] = chk.relative[part][rows]
    P = _unbalance(P_s, scale)
    margins = region.distances(poles).min(axis=1, initial=np.inf)

    lyap_pos = np.full(N, -1)
    lyap_pos[lyap_idx] = np.arange(lyap_idx.size)
    eig_pos = np.full(N, -1)
    eig_pos[eig_idx] = np.arange(eig_idx.size)
    certified = converged & ~outside & ~boundary & ok
    statuses: list[CertificateStatus] = ["certified"] * N
    verified = {
        True: f"Lyapunov P verified: {_VERIFIED}",
        False: f"eigenvector P verified: {_VERIFIED}",
    }
    messages = [verified[u] for u in use_lyap.tolist()]
    for k in np.flatnonzero(~certified).tolist():
        if not converged[k]:
            statuses[k] = "not-certified"
            messages[k] = "the eigenvalue computation did not converge"
        elif outside[k]:
            part, j = _worst(beyond, k)
            statuses[k] = "infeasible"
            pole = complex(poles[k, j])
            messages[k] = (
                f"pole {_fmt_pole(pole)} is outside the region: "
                f"{_distance_beyond(pole, part, region):.3g} 1/s beyond the "
                f"{_part_text(part, region)}, so no P exists (the region LMIs need every "
                "pole strictly inside)"
            )
        elif boundary[k]:
            part, j = _worst(within, k)
            statuses[k] = "not-certified"
            messages[k] = (
                f"a pole lies on the region boundary (distance {float(slack[part][k, j]):.3g} "
                f"1/s to the {_part_text(part, region)}, pole "
                f"{_fmt_pole(complex(poles[k, j]))}; the verification needs more than "
                f"{float(tol[part][k]):.3g} 1/s): no strict certificate exists at this "
                "tolerance; design for a slightly tighter region"
            )
        else:
            statuses[k] = "not-certified"
            lo, hi = float(eig.p_min[eig_pos[k]]), float(eig.p_max[eig_pos[k]])
            cond = math.sqrt(hi / lo) if lo > 0.0 else math.inf
            why = _reasons(eig, int(eig_pos[k]), outside="poles outside the region")
            if lyap_pos[k] >= 0:
                why.append(
                    "the Lyapunov P fails too: "
                    + "; ".join(
                        _reasons(lyap, int(lyap_pos[k]), outside="poles outside the region")
                    )
                )
            messages[k] = (
                f"the poles are inside the region (margin {float(margins[k]):.3g} 1/s), but "
                "neither candidate P verifies (condition number of the eigenvectors "
                f"{cond:.3g}; the eigenvector margin shrinks like 1/cond^2: "
                "a pole close to the boundary, or a (nearly) defective matrix): "
                + "; ".join(why)
                + "; the common-P SDP (certify_common) may still find a certificate"
            )
    methods: tuple[CertificateMethod, ...] = tuple(
        "lyapunov" if u else "eigenvector" for u in use_lyap.tolist()
    )
    return CertificateBatch(
        region=region,
        status=tuple(statuses),
        method=methods,
        message=tuple(messages),
        P=_readonly(P),
        P_scaled=_readonly(P_s),
        scaling=_readonly(scale),
        P_min_eig=_readonly(p_min),
        lmi_max_eig=MappingProxyType({p: _readonly(v) for p, v in absolute.items()}),
        lmi_relative=MappingProxyType({p: _readonly(v) for p, v in relative.items()}),
        poles=_readonly(poles),
        pole_margin=_readonly(margins),
        solve_time=time.perf_counter() - t0,
    )


def certify_batch(A_cl: ArrayLike, region: PoleRegion) -> CertificateBatch:
    """Certify many closed-loop matrices at once, without a solver.

    Every matrix gets its own certificate (its own balancing and ``P``); the
    balancing, eigendecompositions, Lyapunov equations and checks run batched in numpy.
    The status rule is that of the module docstring; ``certify_batch(A_cl, region)[k]``
    equals ``certify(A_cl[k], region)`` except for ``solve_time``.

    Parameters
    ----------
    A_cl
        Closed-loop state matrices [1/s], shape ``(N, n, n)``, real and finite
        (``N = 0`` gives an empty batch).
    region
        Pole region (decay, damping sector, frequency disk).

    Returns
    -------
    CertificateBatch
        A sequence of ``N`` :class:`Certificate`, with the results also as arrays.

    Raises
    ------
    ParameterError
        ``A_cl`` is not a finite real stack of square matrices or ``region`` is not a
        PoleRegion.

    Examples
    --------
    >>> import numpy as np
    >>> from rwsteer.design import PoleRegion, certify_batch
    >>> mats = np.array([[[-1.0, 2.0], [0.0, -3.0]], [[-1.0, 0.0], [0.0, 0.5]]])
    >>> batch = certify_batch(mats, PoleRegion(decay=0.5))
    >>> batch.status
    ('certified', 'infeasible')
    >>> batch[1].message
    'pole 0.5 is outside the region: 1 1/s beyond the decay limit Re s = -0.5, ...'
    """
    region = _check_region(region)
    A = _check_stack(A_cl, "A_cl", allow_empty=True)
    return _direct(A, region)


def certify(A_cl: ArrayLike, region: PoleRegion) -> Certificate:
    """Certify that every eigenvalue of one closed-loop matrix lies in a pole region.

    No solver runs: the Lyapunov and the eigenvector candidates ``P`` are built and
    verified as described in the module docstring (:func:`certify_common` is the SDP).

    Parameters
    ----------
    A_cl
        Closed-loop state matrix [1/s], shape ``(n, n)``, real and finite.
    region
        Pole region (decay, damping sector, frequency disk).

    Returns
    -------
    Certificate
        ``"certified"`` only after the checks listed in the module docstring.

    Raises
    ------
    ParameterError
        ``A_cl`` is not a finite real square matrix or ``region`` is not a PoleRegion.

    Examples
    --------
    >>> import numpy as np
    >>> from rwsteer.design import PoleRegion, certify
    >>> cert = certify(np.array([[-1.0, 2.0], [0.0, -3.0]]), PoleRegion(decay=0.5))
    >>> cert.status, cert.method
    ('certified', 'lyapunov')
    >>> certify(np.diag([-1.0, -2.0]), PoleRegion(decay=1.0)).message
    'a pole lies on the region boundary (distance 0 1/s to the decay limit Re s = -1, ...'
    """
    region = _check_region(region)
    A = _check_square(A_cl, "A_cl")
    return _direct(A[None], region)[0]


# ====================================================================== common P (SDP)
@dataclass(frozen=True, kw_only=True)
class _CommonSolution:
    """SDP answer and its verification for a set of matrices (balanced coordinates)."""

    scaling: FloatArray
    scaled: FloatArray
    solver_status: str
    error: str
    P_scaled: FloatArray | None
    ok: bool
    reasons: tuple[str, ...]
    P_min_eig: float | None
    lmi_max_eig: dict[str, float]
    lmi_relative: dict[str, float]


def _solve_common(mats: FloatArray, region: PoleRegion) -> _CommonSolution:
    """Balance a stack ``(k, n, n)`` with one ``T``, solve the SDP, verify its ``P̃``."""
    from . import _sdp  # cvxpy is imported here, on first use

    k, n, _ = mats.shape
    scale = common_balance(mats)
    scaled = (mats / scale[None, :, None]) * scale[None, None, :]
    prob = _sdp.problem(n, k, _active_parts(region))
    solver_status, Pt, error = prob.solve(scaled, region, SOLVER_MARGIN)
    if error or Pt is None:
        return _CommonSolution(
            scaling=scale,
            scaled=scaled,
            solver_status=solver_status,
            error=error,
            P_scaled=None,
            ok=False,
            reasons=() if error else ("the solver returned no P",),
            P_min_eig=None,
            lmi_max_eig={},
            lmi_relative={},
        )
    poles = np.linalg.eigvals(scaled).astype(complex)
    inside = _poles_inside(poles, region)
    stacked = np.broadcast_to(Pt, scaled.shape).copy()
    check = _verify_batch(scaled, stacked, region, inside, _norm2(scaled))
    finite = bool(check.finite[0])
    # One P for every matrix: report the worst matrix per check.
    worst = _BatchCheck(
        ok=np.array([check.ok.all()]),
        finite=check.finite[:1],
        asymmetry=check.asymmetry[:1],
        p_min=check.p_min[:1],
        p_max=check.p_max[:1],
        absolute={p: v.max(keepdims=True) for p, v in check.absolute.items()},
        relative={p: v.max(keepdims=True) for p, v in check.relative.items()},
        inside=np.array([check.inside.all()]),
        P=check.P[:1],
    )
    margin = region.margin(poles)
    reasons = _reasons(
        worst, 0, outside=f"vertex poles outside the region (margin {margin:.3g} 1/s)"
    )
    return _CommonSolution(
        scaling=scale,
        scaled=scaled,
        solver_status=solver_status,
        error="",
        P_scaled=check.P[0] if finite else None,
        ok=bool(worst.ok[0]),
        reasons=tuple(reasons),
        P_min_eig=float(worst.p_min[0]) if finite else None,
        lmi_max_eig={p: float(v[0]) for p, v in worst.absolute.items()} if finite else {},
        lmi_relative={p: float(v[0]) for p, v in worst.relative.items()} if finite else {},
    )


def _decide(
    solution: _CommonSolution,
    outside: bool,
    margin: float,
    *,
    robust: bool,
) -> tuple[CertificateStatus, str]:
    """Status rule of the SDP certificates (a set of matrices, or a robust piece).

    ``outside`` tells whether a pole is outside the region (:meth:`PoleRegion.contains`;
    for a robust piece: a pole of a sampled true closed loop), which by itself rules out
    any certificate; ``margin`` is their region margin [1/s], for the messages.
    """
    solver_status, error = solution.solver_status, solution.error
    if robust:
        where_out = f"a sampled true closed loop has poles outside the region ({margin:.3g} 1/s)"
        inside_note = (
            f"every sampled true closed loop is in the region (margin {margin:.3g} 1/s): "
            "the common-P polytope relaxation is conservative here, or numerical trouble"
        )
    else:
        where_out = f"the poles are outside the region ({margin:.3g} 1/s)"
        inside_note = (
            f"the poles are in the closed region (margin {margin:.3g} 1/s): a pole on or "
            "next to the boundary cannot satisfy the strict LMI, or numerical trouble"
        )
    extra = f"; {where_out}" if outside else ""
    if outside and margin < 0.0:
        # Poles outside the region rule out every P (the LMI conditions are necessary),
        # so this is a proof of infeasibility whatever the solver said.
        said = f"solver error: {error}" if error else f"solver status {solver_status!r}"
        return "infeasible", f"{where_out}, so no P exists ({said})"
    if error:
        return "not-certified", f"{error}{extra}"
    if solver_status == "infeasible":
        if outside:
            return "infeasible", f"the solver proved the LMIs infeasible and {where_out}"
        return "not-certified", f"the solver reports the LMIs infeasible although {inside_note}"
    if solver_status != "optimal":
        return "not-certified", f"solver status {solver_status!r} is not a proof{extra}"
    if not solution.ok:
        return "not-certified", "verification failed: " + "; ".join(solution.reasons) + extra
    if outside:  # pragma: no cover - verified LMIs imply the poles are inside
        return "not-certified", f"verified LMIs but {where_out}: inconsistent"
    return "certified", f"P verified: {_VERIFIED}"


def certify_common(mats: ArrayLike, region: PoleRegion) -> Certificate:
    """Certify a set of matrices with one common ``P`` (an SDP with cvxpy and Clarabel).

    A common ``P`` certifies every matrix of the convex hull of the set (the region
    LMIs are affine in ``A``). cvxpy is imported on the first call.

    Parameters
    ----------
    mats
        State matrices [1/s], shape ``(k, n, n)`` with ``k ≥ 1``, real and finite.
    region
        Pole region.

    Returns
    -------
    Certificate
        With ``method == "sdp"``, ``poles`` of shape ``(k, n)`` and the residuals of the
        worst matrix per part. ``"infeasible"`` when some matrix has poles outside the
        region.

    Raises
    ------
    ParameterError
        ``mats`` is not a finite real stack of square matrices or ``region`` is not a
        PoleRegion.
    """
    region = _check_region(region)
    A = _check_stack(mats, "mats", allow_empty=False)
    t0 = time.perf_counter()
    poles = np.linalg.eigvals(A).astype(complex)
    outside = not region.contains(poles)
    margin = region.margin(poles)
    solution = _solve_common(A, region)
    status, message = _decide(solution, outside, margin, robust=False)
    P_s = solution.P_scaled
    P = None if P_s is None else _unbalance(P_s, solution.scaling)
    return Certificate(
        status=status,
        P=_frozen(P),
        P_min_eig=solution.P_min_eig,
        lmi_max_eig=MappingProxyType(dict(solution.lmi_max_eig)),
        solver_status=solution.solver_status,
        message=message,
        region=region,
        poles=_frozen(poles),
        pole_margin=margin,
        scaling=_frozen(solution.scaling),
        P_scaled=_frozen(P_s),
        lmi_relative=MappingProxyType(dict(solution.lmi_relative)),
        solve_time=time.perf_counter() - t0,
        method="sdp",
    )
