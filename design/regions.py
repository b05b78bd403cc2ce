"""Pole regions in the style of MATLAB's ``TuningGoal.Poles``.

A :class:`PoleRegion` is the intersection of up to three convex sets of the complex
plane, each switched off by its neutral value:

* minimum decay ``σ`` (``decay``): ``Re s ≤ −σ`` (``σ = 0`` asks for stability only);
* minimum damping ratio ``ζ`` (``damping_ratio``): ``Re s ≤ −ζ |s|``, a sector of half-angle
  ``arccos ζ`` about the negative real axis (``ζ = 0`` is off);
* maximum natural frequency ``ω`` (``frequency``): ``|s| ≤ ω`` (``ω = ∞`` is off).

With every limit off the region is the open left half-plane: ``σ = 0`` is checked
strictly (``Re s < 0``, see :meth:`PoleRegion.contains`), so a marginal pole on the
imaginary axis is never accepted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..models.parameters import ParameterError

__all__ = ["DEFAULT_REGION", "PoleRegion", "parse_region"]


@dataclass(frozen=True, kw_only=True, slots=True)
class PoleRegion:
    """Closed-loop pole region: decay, damping ratio and natural-frequency limits.

    Attributes
    ----------
    decay : float
        Minimum decay rate ``σ`` [1/s], in ``[0, 1e4]``; poles must satisfy ``Re s ≤ −σ``.
        With ``σ = 0`` the check is strict (``Re s < 0``): marginal poles are not stable.
    damping_ratio : float
        Minimum damping ratio ``ζ`` in ``[0, 1)``; ``0`` switches the limit off.
    frequency : float
        Maximum natural frequency ``ω`` [rad/s], in ``[1e-3, 1e9]``; ``math.inf``
        switches it off. The ranges are :data:`rwsteer.models.INPUT_RANGES`.
    """

    decay: float = 0.0
    damping_ratio: float = 0.0
    frequency: float = math.inf

    def __post_init__(self) -> None:
        decay = _validate.in_range("region decay", self.decay)
        damping_ratio = _validate.in_range("region damping_ratio", self.damping_ratio)
        span = _validate.INPUT_RANGES["region frequency"]
        frequency = _validate.real(
            "region frequency",
            self.frequency,
            unit="rad/s",
            allowed=f"{span.allowed()} (inf switches the limit off)",
            finite=False,
        )
        if frequency != math.inf and not span.contains(frequency):
            raise ParameterError(
                f"region frequency = {frequency!r} rad/s is not allowed; allowed: "
                f"finite, {span.allowed()}, or inf to switch the limit off ({span.meaning})"
            )
        for name, value in (
            ("decay", decay),
            ("damping_ratio", damping_ratio),
            ("frequency", frequency),
        ):
            object.__setattr__(self, name, value)
        if self.frequency <= self.decay:
            raise ParameterError(
                f"region frequency = {self.frequency!r} rad/s must exceed decay = "
                f"{self.decay!r} 1/s, otherwise the region is empty"
            )

    # ---------------------------------------------------------------- geometry
    @property
    def sector_angle(self) -> float:
        """Half-angle of the damping sector about the negative real axis [rad]."""
        return math.acos(self.damping_ratio)

    def distances(self, poles: ArrayLike) -> NDArray[np.float64]:
        """Signed distance of each pole to the region boundary [1/s].

        Positive inside, negative outside. Inside it is the exact Euclidean distance to
        the boundary; outside it is the largest distance to one of the violated
        constraint sets (exact when one constraint is violated, a lower bound on the
        distance to the region otherwise).

        Parameters
        ----------
        poles
            Complex poles, any shape.

        Returns
        -------
        numpy.ndarray
            Same shape as ``poles``.
        """
        s = np.asarray(poles, dtype=complex)
        d_half = -s.real - self.decay  # >0 inside
        slacks = [d_half]
        if self.damping_ratio > 0.0:
            theta = self.sector_angle
            rho = np.abs(s)
            phi = np.arctan2(np.abs(s.imag), -s.real)  # angle from the negative real axis
            inside = phi <= theta
            gap = np.where(inside, theta - phi, phi - theta)
            dist = np.where(gap < math.pi / 2, rho * np.sin(np.minimum(gap, math.pi / 2)), rho)
            slacks.append(np.where(inside, dist, -dist))
        if math.isfinite(self.frequency):
            slacks.append(self.frequency - np.abs(s))
        stacked = np.stack(slacks)
        inside_all = np.all(stacked >= 0.0, axis=0)
        inside_dist = stacked.min(axis=0)
        outside_dist = np.where(stacked < 0.0, stacked, 0.0).min(axis=0)
        out: NDArray[np.float64] = np.where(inside_all, inside_dist, outside_dist)
        return out

    def margin(self, poles: ArrayLike) -> float:
        """Smallest signed distance of the poles to the boundary (> 0: all inside) [1/s]."""
        d = self.distances(poles)
        return float(d.min()) if d.size else math.inf

    def contains(self, poles: ArrayLike, *, tol: float = 0.0) -> bool:
        """True when every pole lies in the region.

        Parameters
        ----------
        poles
            Complex poles, any shape.
        tol
            Allowed violation [1/s] (``≥ 0``), for poles computed in floating point.
            With ``decay == 0`` a pole on the imaginary axis is never contained.
        """
        tol = _validate.nonnegative("tol", tol, "1/s")
        s = np.asarray(poles, dtype=complex)
        if s.size == 0:
            return True
        if self.decay == 0.0 and bool(np.any(s.real >= 0.0)):
            return False
        return bool(self.distances(s).min() >= -tol)

    def contains_each(self, poles: ArrayLike, *, tol: float = 0.0) -> NDArray[np.bool_]:
        """Whether each row of poles lies in the region (batched :meth:`contains`).

        Parameters
        ----------
        poles
            Complex poles, shape ``(N, n)``: ``n`` poles of each of ``N`` systems.
        tol
            Allowed violation [1/s], as for :meth:`contains`.

        Returns
        -------
        numpy.ndarray
            Boolean, shape ``(N,)``.
        """
        if tol < 0 or not math.isfinite(tol):
            raise ParameterError(f"tol = {tol!r} is not allowed; allowed: finite, >= 0")
        s = np.asarray(poles, dtype=complex)
        if s.ndim != 2:
            raise ParameterError(f"poles has shape {s.shape}; allowed: (N, n)")
        if s.shape[1] == 0:
            return np.ones(s.shape[0], dtype=bool)
        ok: NDArray[np.bool_] = self.distances(s).min(axis=1) >= -tol
        if self.decay == 0.0:
            ok &= np.all(s.real < 0.0, axis=1)
        return ok

    def as_dict(self) -> dict[str, float | None]:
        """``{"decay": σ, "damping_ratio": ζ, "frequency": ω}``, ``None`` for ``ω = ∞`` (JSON)."""
        return {
            "decay": self.decay,
            "damping_ratio": self.damping_ratio,
            "frequency": None if math.isinf(self.frequency) else self.frequency,
        }

    def describe(self) -> str:
        """Short text form, e.g. ``'Re s <= -0.5, zeta >= 0.3, |s| <= 50'``."""
        parts = [f"Re s <= -{self.decay:g}" if self.decay > 0 else "Re s < 0"]
        if self.damping_ratio > 0:
            parts.append(f"zeta >= {self.damping_ratio:g}")
        if math.isfinite(self.frequency):
            parts.append(f"|s| <= {self.frequency:g} rad/s")
        return ", ".join(parts)


DEFAULT_REGION = PoleRegion(decay=0.2, damping_ratio=0.2)
"""Default design region: every mode decays with a time constant of at most 5 s and has
a damping ratio of at least 0.2 (a step overshoot of at most about 53 %). On the
reference machine the emulation law reaches it with synthetic damping from 0.14
N m s/rad at 2 m/s to 14 N m s/rad at 40 m/s."""

_REGION_KEYS = ("decay", "damping_ratio", "frequency")
_REGION_SYNONYMS = {"zeta": "damping_ratio"}
_REFUSED_KEYS = {
    "damping": (
        "region key 'damping' is ambiguous (damping is N m s/rad elsewhere); "
        "the damping-ratio limit is damping_ratio=Z (or zeta=Z)"
    ),
}


def parse_region(text: str, *, base: PoleRegion | None = None) -> PoleRegion:
    """Parse ``decay=S,damping_ratio=Z,frequency=W`` (any subset, any order) into a region.

    The keys given override those of ``base``; the others keep ``base``'s values
    (``PoleRegion()``, i.e. plain stability, when ``base`` is omitted; the command line
    passes :data:`DEFAULT_REGION`). ``frequency=inf`` switches the frequency limit off.
    ``zeta`` is a synonym of ``damping_ratio`` (giving both is giving the key twice).
    The key ``damping`` is refused with a hint: elsewhere in the toolkit damping is the
    synthetic viscous friction in N m s/rad, not a ratio.

    Raises
    ------
    ParameterError
        Unknown or refused keys, repeated keys, non-numbers or inadmissible values.
    """
    values: dict[str, float] = {}
    spelled: dict[str, str] = {}  # field -> the key that gave it (zeta or damping_ratio)
    for item in (x.strip() for x in text.split(",")):
        if not item:
            continue
        key, sep, val = item.partition("=")
        key = key.strip()
        if not sep:
            raise ParameterError(f"region item {item!r}: expected KEY=VALUE")
        if key in _REFUSED_KEYS:
            raise ParameterError(_REFUSED_KEYS[key])
        field = _REGION_SYNONYMS.get(key, key)
        if field not in _REGION_KEYS:
            allowed = ", ".join((*_REGION_KEYS, *_REGION_SYNONYMS))
            raise ParameterError(f"region key {key!r} is unknown; allowed: {allowed}")
        if field in values:
            first = spelled[field]
            both = "" if first == key else f" (as {first!r} and {key!r}, the same limit)"
            raise ParameterError(f"region key {field!r} is given twice{both}")
        spelled[field] = key
        try:
            values[field] = float(val)
        except ValueError:
            raise ParameterError(f"region {key} = {val.strip()!r} is not a number") from None
    start = PoleRegion() if base is None else base
    merged = {k: values.get(k, getattr(start, k)) for k in _REGION_KEYS}
    return PoleRegion(**merged)
