"""The common-``P`` region SDP in cvxpy with Clarabel (imported only when it is needed).

This private module holds everything that imports cvxpy, so that importing
:mod:`rwsteer.design` or :mod:`rwsteer.design.certificates` does not pay for it. The
feasibility problem, its margins and the checks of its answer are described in
:mod:`rwsteer.design.certificates` (section "The SDP for a set of matrices").
"""

from __future__ import annotations

import math
import warnings
from functools import lru_cache
from typing import Any, Final, cast

import cvxpy as cp
import numpy as np
from cvxpy.atoms.affine.bmat import bmat as _cvx_bmat
from numpy.typing import NDArray

from .regions import PoleRegion

FloatArray = NDArray[np.float64]

_PASS_THROUGH: Final = (KeyboardInterrupt, SystemExit, GeneratorExit)
_bmat: Any = _cvx_bmat  # cvxpy's block matrix (untyped)


class RegionProblem:
    """``P ⪰ I`` and the shrunk region LMIs at ``k`` vertices, built once (DPP).

    Parameters
    ----------
    n
        State dimension.
    k
        Number of matrices sharing the one ``P``.
    parts
        Active region parts, a subset of ``("decay", "sector", "disk")``.
    """

    def __init__(self, n: int, k: int, parts: tuple[str, ...]) -> None:
        self.n, self.k, self.parts = n, k, parts
        eye = np.eye(n)
        self.P = cp.Variable((n, n), symmetric=True, name="P")
        self.mu = cp.Parameter(nonneg=True, name="mu")  # decay and sector margin [1/s]
        self.mu_disk = cp.Parameter(nonneg=True, name="mu_disk")  # disk margin / ω
        self.shifted = [cp.Parameter((n, n), name=f"A_sigma_{i}") for i in range(k)]
        self.sin_a = [cp.Parameter((n, n), name=f"sinA_{i}") for i in range(k)]
        self.cos_a = [cp.Parameter((n, n), name=f"cosA_{i}") for i in range(k)]
        self.over_w = [cp.Parameter((n, n), name=f"A_over_w_{i}") for i in range(k)]
        P = self.P
        cons: list[Any] = [P >> eye]
        for i in range(k):
            X = self.shifted[i] @ P
            cons.append(X + X.T + self.mu * P << 0)
            if "sector" in parts:
                S = self.sin_a[i] @ P
                C = self.cos_a[i] @ P
                diag = S + S.T + self.mu * P
                cons.append(_bmat([[diag, C - C.T], [C.T - C, diag]]) << 0)
            if "disk" in parts:
                W = self.over_w[i] @ P
                d = (self.mu_disk - 1.0) * P
                cons.append(_bmat([[d, W], [W.T, d]]) << 0)
        self.problem = cp.Problem(cp.Minimize(0), cons)
        if not self.problem.is_dpp():  # pragma: no cover - structure fixed above
            raise RuntimeError("the LMI problem is not DPP; it would be recompiled per solve")

    def solve(
        self, scaled: FloatArray, region: PoleRegion, margin: float
    ) -> tuple[str, FloatArray | None, str]:
        """Solve for the balanced matrices.

        Parameters
        ----------
        scaled
            Balanced matrices [1/s], shape ``(k, n, n)``.
        region
            Pole region.
        margin
            ``μ / ρ``, the relative shrink of the region (``SOLVER_MARGIN``).

        Returns
        -------
        tuple
            ``(status, P, error)``: cvxpy status (or ``"solver_error"`` /
            ``"solver_panic"``), the solver's ``P`` (shape ``(n, n)``) or ``None``, and
            the error text (empty without an error).
        """
        n = self.n
        eye = np.eye(n)
        rho = max(float(np.linalg.norm(A, 2)) for A in scaled) + region.decay
        mu = margin * rho
        self.mu.value = mu
        s, c = math.sin(region.sector_angle), math.cos(region.sector_angle)
        w = region.frequency
        self.mu_disk.value = mu / w if math.isfinite(w) else 0.0
        for i, A in enumerate(scaled):
            self.shifted[i].value = A + region.decay * eye
            self.sin_a[i].value = s * A
            self.cos_a[i].value = c * A
            self.over_w[i].value = A / w if math.isfinite(w) else np.zeros((n, n))
        status, error = run_solver(self.problem)
        value = self.P.value
        P = None if value is None else np.asarray(value, dtype=float)
        return status, P, error


def run_solver(problem: cp.Problem) -> tuple[str, str]:
    """``problem.solve(solver=cp.CLARABEL)``; returns ``(status, error message)``.

    Clarabel's panics (``pyo3_runtime.PanicException``, a :class:`BaseException`) and
    cvxpy's :class:`cvxpy.SolverError` become statuses; ``KeyboardInterrupt``,
    ``SystemExit`` and ``GeneratorExit`` propagate.
    """
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "may be inaccurate": handled later
            cast(Any, problem).solve(solver=cp.CLARABEL)
    except _PASS_THROUGH:
        raise
    except cp.SolverError as exc:
        # cvxpy's own advice ("Try another solver, or solve with verbose=True ...") is for
        # someone calling cvxpy; keep only what happened
        what = str(exc).split(" Try another solver")[0].strip()
        return "solver_error", f"the SDP solver failed numerically (cvxpy: {what})"
    except BaseException as exc:  # Clarabel panics are BaseExceptions (pyo3 PanicException)
        return "solver_panic", f"Clarabel raised {type(exc).__name__}: {exc}"
    return str(problem.status), ""


@lru_cache(maxsize=32)
def problem(n: int, k: int, parts: tuple[str, ...]) -> RegionProblem:
    """The compiled problem for ``(n, k, parts)``, built once and re-solved."""
    return RegionProblem(n, k, parts)
