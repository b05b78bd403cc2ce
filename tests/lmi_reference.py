"""Independent references for the region-certificate tests (no rwsteer certificate code).

The Chilali–Gahinet matrices are rebuilt with ``numpy.kron`` from the characteristic
matrices ``(L, M)`` of each region part; test matrices with prescribed poles and a
bounded eigenvector condition number are built from real Jordan blocks.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rwsteer.design import PoleRegion

__all__ = ["characteristic", "kron_lmi", "real_block_matrix"]

FloatArray = NDArray[np.float64]


def characteristic(region: PoleRegion) -> dict[str, tuple[FloatArray, FloatArray]]:
    """``(L, M)`` of each active part, ``f(s) = L + M s + Mᵀ s̄`` (written from the theory)."""
    parts = {"decay": (np.array([[2.0 * region.decay]]), np.array([[1.0]]))}
    if region.damping_ratio > 0:
        th = math.acos(region.damping_ratio)
        s, c = math.sin(th), math.cos(th)
        parts["sector"] = (np.zeros((2, 2)), np.array([[s, c], [-c, s]]))
    if math.isfinite(region.frequency):
        parts["disk"] = (-region.frequency * np.eye(2), np.array([[0.0, 1.0], [0.0, 0.0]]))
    return parts


def kron_lmi(A: FloatArray, P: FloatArray, L: FloatArray, M: FloatArray) -> FloatArray:
    """``L ⊗ P + M ⊗ (A P) + Mᵀ ⊗ (A P)ᵀ``."""
    AP = A @ P
    out: FloatArray = np.kron(L, P) + np.kron(M, AP) + np.kron(M.T, AP.T)
    return out


def real_block_matrix(
    poles: list[complex], rng: np.random.Generator, *, gains: tuple[float, float] = (0.5, 2.0)
) -> FloatArray:
    """``A = V D V⁻¹`` with the given poles (one entry per conjugate pair, Im > 0).

    ``V = Q diag(g)`` with ``Q`` orthogonal and gains in ``gains`` (default [0.5, 2]):
    eigenvector condition number at most ``gains[1] / gains[0]`` (4 by default), so a
    certificate ``P`` with modest condition number exists.
    """
    blocks = []
    for s in poles:
        if s.imag != 0.0:
            blocks.append(np.array([[s.real, s.imag], [-s.imag, s.real]]))
        else:
            blocks.append(np.array([[s.real]]))
    n = sum(b.shape[0] for b in blocks)
    D = np.zeros((n, n))
    k = 0
    for b in blocks:
        D[k : k + b.shape[0], k : k + b.shape[0]] = b
        k += b.shape[0]
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    V = Q @ np.diag(rng.uniform(gains[0], gains[1], n))
    out: FloatArray = V @ D @ np.linalg.inv(V)
    return out
