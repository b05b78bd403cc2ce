"""One entry point for every design method: :func:`design` and its registry.

Every state-feedback design of the toolkit is reached through :func:`design`, which
returns one immutable :class:`DesignResult`: the speed grid, the gains ``K`` of shape
``(N, n)`` with **u = −K x** (motor voltage ``u`` [V], plant state order
``[beta, r, phi_dot, phi]``, ``+ [i]`` on the ``sbw-full`` plant), the plant and
closed-loop matrices, the closed-loop poles, the pole-region flags and the options
used. The study (:func:`rwsteer.studies.speed_sweep`), the C export
(:func:`rwsteer.design.export_c`), ``rwsteer design`` and :mod:`rwsteer.testing` all go
through it.

Adding a method touches this module only: its name in :data:`Method` and one
:class:`MethodSpec` entry in :data:`REGISTRY` (what it does, which options it takes,
and the function that computes its gains).

Options that a method does not use are refused (:class:`~rwsteer.errors.ParameterError`
naming the option and the methods that use it), so a misspelt design never runs
silently with defaults.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Final, Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..errors import NumericalError
from ..models.linear import LinearSweep, linearize_sweep, parameters_text, sorted_poles
from ..models.parameters import ParameterError, Parameters, validate_speeds
from ..models.symbolic import Convention, check_convention
from .damping import DampingSchedule, damping_schedule
from .emulation import EmulationLaw, back_emf_damping, emulation_gains
from .feel_optimal import feel_optimal_design
from .lqr import FEEL_Q_SCALE, bryson_weights, feel_lqr_design, feel_lqr_weights, lqr_design
from .regions import DEFAULT_REGION, PoleRegion

if TYPE_CHECKING:
    from .certificates import CertificateBatch

__all__ = [
    "METHODS",
    "OPTIONS",
    "REGISTRY",
    "DesignOptions",
    "DesignResult",
    "Method",
    "MethodSpec",
    "Option",
    "check_method",
    "clean_gains",
    "design",
    "users_of",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

Method = Literal[
    "emulation", "optimal-damping", "feel-emulation", "feel-optimal", "lqr", "feel-lqr"
]
"""Names of the design methods (``rwsteer design --method``, ``export-c --method``)."""

METHODS: Final[tuple[Method, ...]] = get_args(Method)
"""Every :data:`Method`, in report order."""

Option = Literal["damping", "rho", "back_emf_compensation"]
"""Method-specific options of :func:`design` (the others apply to every method)."""

OPTIONS: Final[tuple[Option, ...]] = get_args(Option)


@dataclass(frozen=True, kw_only=True)
class DesignOptions:
    """The options a design was computed with (defaults resolved).

    Attributes
    ----------
    region : PoleRegion
        Region the closed-loop poles are checked against (and that ``optimal-damping``
        designs for).
    full : bool
        Designed on ``sbw-full`` (with the motor inductance) instead of ``sbw``.
    convention : {"iso", "paper"}
        Rear-steering sign convention of the plant.
    damping : float or None
        Fixed synthetic damping at the hand wheel [N m s/rad] (``emulation``,
        ``feel-lqr``); None where the method does not use it.
    rho : float or None
        ``feel-lqr`` weight on the deviation from the emulation voltage [1/V²].
    back_emf_compensation : bool or None
        Emulation law with the ``K_B φ̇`` term; None for ``lqr``.
    """

    region: PoleRegion
    full: bool
    convention: Convention
    damping: float | None = None
    rho: float | None = None
    back_emf_compensation: bool | None = None

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready mapping (the region as :meth:`PoleRegion.as_dict`)."""
        return {
            "region": self.region.as_dict(),
            "full": self.full,
            "convention": self.convention,
            "damping": self.damping,
            "rho": self.rho,
            "back_emf_compensation": self.back_emf_compensation,
        }


@dataclass(frozen=True, kw_only=True)
class _Gains:
    """What a method's gain function returns (before the closed loop is formed)."""

    K: FloatArray
    damping: FloatArray | None = None
    schedule: DampingSchedule | None = None
    Q: FloatArray | None = None
    R: FloatArray | None = None
    N: FloatArray | None = None
    feasible: NDArray[np.bool_] | None = None
    settings: tuple[tuple[str, str], ...] = ()
    summary: str = ""


GainFunction = Callable[[Parameters, FloatArray, LinearSweep, DesignOptions], _Gains]


@dataclass(frozen=True, kw_only=True)
class MethodSpec:
    """One registered design method.

    Attributes
    ----------
    name : Method
        The method's name.
    description : str
        One line for tables and ``--help``.
    options : frozenset of Option
        Method-specific options it uses (the others are refused).
    designs_for_region : bool
        True if the region shapes the gains (not only checks them).
    closed_form : bool
        True if the gain is an explicit formula in the speed (exported as generated
        code rather than as an interpolated table).
    gains : callable
        ``(params, speeds, plant, options) -> gains`` (private contract).
    full_refused : str
        Why the method refuses ``full=True`` (the ``sbw-full`` plant); empty if it
        designs on it.
    """

    name: Method
    description: str
    options: frozenset[Option]
    designs_for_region: bool
    closed_form: bool
    gains: GainFunction = field(repr=False)
    full_refused: str = ""


# ------------------------------------------------------------------ the methods
def _emulation_settings(params: Parameters, o: DesignOptions, given: bool) -> list[tuple[str, str]]:
    source = "given" if given else "the motor's back-EMF damping K_M K_B i_H^2 / R"
    return [
        ("synthetic damping d at the hand wheel", f"{o.damping!r} N m s/rad ({source})"),
        ("back-EMF compensation (K_B phi_dot in u)", _on(o.back_emf_compensation)),
        ("controller's front cornering stiffness C_F_hat", f"{params.C_F!r} N/rad"),
    ]


def _on(flag: bool | None) -> str:
    return "on" if flag else "off"


def _emulation(params: Parameters, v: FloatArray, plant: LinearSweep, o: DesignOptions) -> _Gains:
    d = float(o.damping if o.damping is not None else back_emf_damping(params))
    dvec = np.full(v.shape, d)
    K = emulation_gains(
        params,
        v,
        dvec,
        back_emf_compensation=bool(o.back_emf_compensation),
        convention=o.convention,
        full=o.full,
    )
    return _Gains(
        K=K,
        damping=dvec,
        summary=(
            f"emulation law (Kis & Janosi 2011, 3.2), damping {d:.6g} N m s/rad, "
            f"back-EMF compensation {_on(o.back_emf_compensation)}, C_F_hat {params.C_F:.6g} N/rad"
        ),
    )


def _scheduled_emulation(
    params: Parameters,
    v: FloatArray,
    o: DesignOptions,
    law: EmulationLaw,
    law_settings: tuple[tuple[str, str], ...],
    law_summary: str,
) -> _Gains:
    """An emulation law with its optimal damping schedule (``optimal-damping`` and
    ``feel-emulation`` differ only in the law and how they describe it)."""
    sched = damping_schedule(
        params,
        v,
        o.region,
        full=o.full,
        back_emf_compensation=bool(o.back_emf_compensation),
        convention=o.convention,
        law=law,
    )
    return _Gains(
        K=sched.K,
        damping=sched.damping,
        schedule=sched,
        settings=(
            *law_settings,
            ("damping search range", f"{sched.d_range} N m s/rad"),
            ("back-EMF compensation (K_B phi_dot in u)", _on(o.back_emf_compensation)),
            ("controller's front cornering stiffness C_F_hat", f"{params.C_F!r} N/rad"),
        ),
        summary=(
            f"{law_summary} with the optimal damping schedule for {o.region.describe()}, "
            f"back-EMF compensation {_on(o.back_emf_compensation)}"
        ),
    )


def _optimal_damping(
    params: Parameters, v: FloatArray, plant: LinearSweep, o: DesignOptions
) -> _Gains:
    return _scheduled_emulation(params, v, o, "virtual-axle", (), "emulation law")


def _feel_emulation(
    params: Parameters, v: FloatArray, plant: LinearSweep, o: DesignOptions
) -> _Gains:
    return _scheduled_emulation(
        params,
        v,
        o,
        "front-axle",
        (("rendered slip angle", "the machine's own front axle, alpha_F = -beta - a r / v"),),
        "feel-matched emulation law (front-axle aligning torque)",
    )


def _feel_optimal(
    params: Parameters, v: FloatArray, plant: LinearSweep, o: DesignOptions
) -> _Gains:
    res = feel_optimal_design(params, v, region=o.region, convention=o.convention)
    opts, w, st = res.options, res.weights, res.stats
    return _Gains(
        K=res.K,
        feasible=res.region_feasible,
        settings=(
            (
                "weights (torque, torque per lateral acceleration, effort, smoothness)",
                f"{w.torque!r}, {w.acceleration!r}, {w.effort!r}, {w.smoothness!r}",
            ),
            ("torque-gradient tolerance", f"{opts.gradient_tolerance!r} (relative)"),
            ("nominal design region", res.design_region.describe()),
            (
                "robust region",
                f"{res.robust_region.describe()} for C_F, C_R within "
                f"+-{opts.stiffness_box:g} (corners and {len(opts.box_samples)} samples)",
            ),
            ("frequency grid", f"{len(opts.frequencies)} points, 0-{max(opts.frequencies):g} Hz"),
            (
                "IPOPT",
                f"{st.sweep_iterations} sweep + {st.iterations} joint iterations, "
                f"{st.return_status}",
            ),
        ),
        summary=(
            f"feel-optimal schedule (CasADi/IPOPT) for {o.region.describe()}, robust "
            f"{res.robust_region.describe()} over C_F, C_R +-{opts.stiffness_box:g}; "
            f"verified at {int(res.region_feasible.sum())} of {len(res)} speeds"
        ),
    )


def _lqr(params: Parameters, v: FloatArray, plant: LinearSweep, o: DesignOptions) -> _Gains:
    K, _, _ = lqr_design(params, v, full=o.full, convention=o.convention)
    Qb, Rb = bryson_weights(plant.states, params=params)
    n = len(plant.states)
    return _Gains(
        K=K,
        Q=np.broadcast_to(Qb, (v.size, n, n)),
        R=np.broadcast_to(Rb, (v.size, 1, 1)),
        settings=(
            ("Q (Bryson's rule, default maxima)", _diag(Qb)),
            ("R", f"[[{float(Rb[0, 0])!r}]] 1/V^2"),
        ),
        summary="LQR with Bryson weights (u = motor voltage)",
    )


def _feel_lqr(params: Parameters, v: FloatArray, plant: LinearSweep, o: DesignOptions) -> _Gains:
    d = float(o.damping if o.damping is not None else back_emf_damping(params))
    dvec = np.full(v.shape, d)
    kw: dict[str, Any] = {
        "damping": dvec,
        "rho": o.rho,
        "full": o.full,
        "back_emf_compensation": bool(o.back_emf_compensation),
        "convention": o.convention,
    }
    K, _, _ = feel_lqr_design(params, v, **kw)
    Q, R, N = feel_lqr_weights(params, v, **kw)
    Qb, _ = bryson_weights(plant.states, params=params)
    rho = 1.0 / params.U_max**2 if o.rho is None else o.rho
    return _Gains(
        K=K,
        damping=dvec,
        Q=Q,
        R=R,
        N=N,
        settings=(
            ("rho (weight on u - u_emul)", f"{rho!r} 1/V^2"),
            ("Q", f"{FEEL_Q_SCALE!r} × Bryson Q = {_diag(FEEL_Q_SCALE * Qb)}"),
        ),
        summary=f"feel-weighted LQR around the emulation law with damping {d:.6g} N m s/rad",
    )


def _diag(Q: FloatArray) -> str:
    return "diag(" + ", ".join(f"{x:.6g}" for x in np.diag(Q)) + ")"


REGISTRY: Final[Mapping[Method, MethodSpec]] = MappingProxyType(
    {
        "emulation": MethodSpec(
            name="emulation",
            description="emulation law (virtual front-axle aligning torque), fixed damping",
            options=frozenset({"damping", "back_emf_compensation"}),
            designs_for_region=False,
            closed_form=True,
            gains=_emulation,
        ),
        "optimal-damping": MethodSpec(
            name="optimal-damping",
            description="emulation law with the smallest damping d*(v) that reaches the region",
            options=frozenset({"back_emf_compensation"}),
            designs_for_region=True,
            closed_form=False,
            gains=_optimal_damping,
        ),
        "feel-emulation": MethodSpec(
            name="feel-emulation",
            description=(
                "feel-matched emulation law (own front-axle aligning torque) with the "
                "smallest damping d*(v) that reaches the region"
            ),
            options=frozenset({"back_emf_compensation"}),
            designs_for_region=True,
            closed_form=False,
            gains=_feel_emulation,
        ),
        "feel-optimal": MethodSpec(
            name="feel-optimal",
            description=(
                "feel-optimal schedule (IPOPT): front-steered feel, region with margin, "
                "robust over a cornering-stiffness box"
            ),
            options=frozenset(),
            designs_for_region=True,
            closed_form=False,
            gains=_feel_optimal,
            full_refused=(
                "its angle-imposed feel terms need the voltage and the driver torque to "
                "act on the same row, which the winding current of sbw-full breaks"
            ),
        ),
        "lqr": MethodSpec(
            name="lqr",
            description="LQR with Bryson weights",
            options=frozenset(),
            designs_for_region=False,
            closed_form=False,
            gains=_lqr,
        ),
        "feel-lqr": MethodSpec(
            name="feel-lqr",
            description="feel-weighted LQR around the emulation law, fixed damping",
            options=frozenset({"damping", "rho", "back_emf_compensation"}),
            designs_for_region=False,
            closed_form=False,
            gains=_feel_lqr,
        ),
    }
)
"""Every design method by name (read-only)."""


def check_method(method: object) -> Method:
    """Return ``method`` if it is a registered :data:`Method` (exact match), else raise."""
    for m in METHODS:
        if method == m and isinstance(method, str):
            return m
    raise ParameterError(f"method = {method!r} is unknown; allowed: {', '.join(METHODS)}")


def users_of(option: Option) -> tuple[Method, ...]:
    """Methods that take a method-specific option, in :data:`METHODS` order."""
    return tuple(m for m in METHODS if option in REGISTRY[m].options)


# ------------------------------------------------------------------ the result
def _frozen(a: ArrayLike | None) -> Any:
    if a is None:
        return None
    out = np.array(a)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, kw_only=True)
class DesignResult:
    """A design on a speed grid: gains, closed loops, poles and the options used.

    Every array is read-only.

    Attributes
    ----------
    method : Method
        The design method.
    params : Parameters
        The machine (plant and controller parameters).
    options : DesignOptions
        The options used, defaults resolved.
    states : tuple of str
        Plant state order of ``K``, ``A`` and ``A_cl``.
    speeds : numpy.ndarray
        ``(N,)`` [m/s].
    K : numpy.ndarray
        ``(N, n)`` gains, **u = −K x** [V per state unit].
    damping : numpy.ndarray or None
        ``(N,)`` synthetic damping at the hand wheel [N m s/rad] (emulation designs).
    A, B : numpy.ndarray
        Plant ``(N, n, n)`` and its inputs ``[u, tau_D]``, ``(N, n, 2)``.
    A_cl : numpy.ndarray
        ``(N, n, n)`` closed-loop matrices ``A − B_u K``.
    poles : numpy.ndarray
        ``(N, n)`` closed-loop poles [1/s], least stable first.
    in_region : numpy.ndarray
        ``(N,)`` bool: every pole in ``options.region``.
    region_feasible : numpy.ndarray or None
        ``(N,)`` bool for ``optimal-damping`` and ``feel-emulation`` (some damping
        reaches the region) and ``feel-optimal`` (every constraint verified by
        eigenvalues: nominal region, robust region over the stiffness box, torque
        gradient).
    schedule : DampingSchedule or None
        The damping schedule of ``optimal-damping``.
    Q, R, N : numpy.ndarray or None
        LQR weights per speed, ``(N, n, n)``, ``(N, 1, 1)``, ``(N, n, 1)``.
    settings : tuple of (str, str)
        Method settings as (name, value) rows (the export's README).
    description : str
        One line describing the design and its settings.
    """

    method: Method
    params: Parameters
    options: DesignOptions
    states: tuple[str, ...]
    speeds: FloatArray
    K: FloatArray
    damping: FloatArray | None
    A: FloatArray
    B: FloatArray
    A_cl: FloatArray
    poles: ComplexArray
    in_region: NDArray[np.bool_]
    region_feasible: NDArray[np.bool_] | None = None
    schedule: DampingSchedule | None = None
    Q: FloatArray | None = None
    R: FloatArray | None = None
    N: FloatArray | None = None
    settings: tuple[tuple[str, str], ...] = ()
    description: str = ""

    def __post_init__(self) -> None:
        for name in ("speeds", "K", "damping", "A", "B", "A_cl", "poles", "in_region"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        for name in ("region_feasible", "Q", "R", "N"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    def __len__(self) -> int:
        return int(self.speeds.shape[0])

    @property
    def region(self) -> PoleRegion:
        """The pole region of ``in_region`` (``options.region``)."""
        return self.options.region

    @property
    def spectral_abscissa(self) -> FloatArray:
        """Largest real part of the closed-loop poles at each speed [1/s], ``(N,)``."""
        out: FloatArray = self.poles.real.max(axis=1)
        return out

    def index(self, speed: float) -> int:
        """Grid index of ``speed`` [m/s] (it must be a grid speed, within 1e-9 m/s)."""
        k = int(np.argmin(np.abs(self.speeds - speed)))
        if not abs(float(self.speeds[k]) - float(speed)) <= 1e-9 * max(1.0, abs(speed)):
            raise ParameterError(
                f"speed = {speed!r} m/s is not on the design grid; allowed: one of the "
                f"{len(self)} grid speeds {float(self.speeds[0]):g}..{float(self.speeds[-1]):g}"
            )
        return k

    def to_control(self, speed: float) -> Any:
        """The closed loop at one grid speed as a :class:`control.StateSpace`.

        Input the driver's hand-wheel torque ``tau_D`` [N m]; outputs the plant states
        and the voltage ``u = −K x`` [V]; named states, inputs and outputs.
        """
        import control

        k = self.index(speed)
        n = len(self.states)
        C = np.vstack([np.eye(n), -self.K[k][None, :]])
        return control.ss(
            self.A_cl[k],
            self.B[k][:, 1:2],
            C,
            np.zeros((n + 1, 1)),
            states=list(self.states),
            inputs=["tau_D"],
            outputs=[*self.states, "u"],
            name=f"{self.method}@{float(self.speeds[k]):g}m/s",
        )

    def certificates(self) -> CertificateBatch:
        """A pole-region certificate of each closed loop, one batch (no SDP; see
        :func:`rwsteer.design.certify_batch`); ``[k]`` is the certificate at
        ``speeds[k]``."""
        from .certificates import certify_batch

        return certify_batch(self.A_cl, self.region)

    def summary(self) -> list[dict[str, Any]]:
        """One row per speed: speed, damping, in region, abscissa, least damping ratio."""
        mag = np.abs(self.poles)
        zeta = np.where(mag > 0, -self.poles.real / np.where(mag > 0, mag, 1.0), 1.0)
        rows = []
        for k, v in enumerate(self.speeds):
            rows.append(
                {
                    "speed": float(v),
                    "damping": None if self.damping is None else float(self.damping[k]),
                    "in_region": bool(self.in_region[k]),
                    "spectral_abscissa": float(self.poles[k].real.max()),
                    "min_damping_ratio": float(zeta[k].min()),
                }
            )
        return rows

    def to_json(self, *, certify: bool = True) -> dict[str, Any]:
        """The JSON document of ``rwsteer design --json`` (``certify=False`` skips the
        certificates and says so in each row)."""
        certs = self.certificates().as_dicts() if certify else None
        skipped = {"status": "not-certified", "message": "certification skipped (--no-certify)"}
        # whole stacks to nested lists in one call each (the per-row work is then cheap)
        K = clean_gains(self.K).tolist()
        poles = np.stack([self.poles.real, self.poles.imag], axis=-1).tolist()
        A_cl = self.A_cl.tolist()
        Q = None if self.Q is None else np.asarray(self.Q).tolist()
        R = None if self.R is None else np.asarray(self.R).tolist()
        N = None if self.N is None else np.asarray(self.N).tolist()
        damping = None if self.damping is None else self.damping.tolist()
        inside = self.in_region.tolist()
        feasible = None if self.region_feasible is None else self.region_feasible.tolist()
        rows = []
        for k, v in enumerate(self.speeds.tolist()):
            row: dict[str, Any] = {
                "speed": v,
                "K": K[k],
                "damping": None if damping is None else damping[k],
                "poles": poles[k],
                "A_cl": A_cl[k],
                "Q": None if Q is None else Q[k],
                "R": None if R is None else R[k],
                "N": None if N is None else N[k],
                "in_region": inside[k],
                "certificate": skipped if certs is None else certs[k],
            }
            if feasible is not None:
                row["region_feasible"] = feasible[k]
            rows.append(row)
        return {
            "method": self.method,
            "states": list(self.states),
            "input": "u",
            "parameters": self.params.as_dict(),
            "region": self.region.as_dict(),
            "options": self.options.as_dict(),
            "results": rows,
        }


def clean_gains(K: ArrayLike) -> FloatArray:
    """Gains ``(n,)`` or ``(N, n)`` with rounding-level entries set to exactly 0.

    An entry is rounding level when ``|K_j| <= 1e-12 · max_j |K_j|`` over its row (the
    gains are computed to about 1e-15 relative; 1e-12 leaves a wide margin), e.g. a gain
    that is exactly 0 in theory and ``-6.9e-18`` in floating point.
    """
    k = np.asarray(K, dtype=float)
    if k.size == 0:
        return k
    scale = np.max(np.abs(k), axis=-1, keepdims=True)
    out: FloatArray = np.where(np.abs(k) <= 1e-12 * scale, 0.0, k)
    return out


# ------------------------------------------------------------------ the entry point
def _resolve_options(
    spec: MethodSpec,
    params: Parameters,
    *,
    region: PoleRegion,
    full: bool,
    convention: Convention,
    given: Mapping[Option, object],
) -> DesignOptions:
    """The options of one design with defaults resolved; refuses options it does not use."""
    for name, value in given.items():
        if value is not None and name not in spec.options:
            users = ", ".join(users_of(name)) or "none"
            raise ParameterError(
                f"{name} = {value!r} does not apply to method {spec.name!r}; it is used by: {users}"
            )
    damping = rho = bec = None
    if "damping" in spec.options:
        d = given.get("damping")
        damping = back_emf_damping(params) if d is None else _validate.in_range("damping", d)
    if "rho" in spec.options and given.get("rho") is not None:
        rho = _validate.in_range("rho", given["rho"])
    if "back_emf_compensation" in spec.options:
        flag = given.get("back_emf_compensation")
        if flag is not None and not isinstance(flag, bool | np.bool_):
            raise ParameterError(
                f"back_emf_compensation = {flag!r} is not allowed; allowed: True or False"
            )
        bec = True if flag is None else bool(flag)
    return DesignOptions(
        region=region,
        full=full,
        convention=convention,
        damping=damping,
        rho=rho,
        back_emf_compensation=bec,
    )


def _speed_span(v: FloatArray) -> str:
    return f"{v[0]:.6g} m/s" if v.size == 1 else f"{v.min():.6g}..{v.max():.6g} m/s"


def _design_inputs(o: DesignOptions, params: Parameters) -> str:
    given = [f"{k}={x!r}" for k, x in (("damping", o.damping), ("rho", o.rho)) if x is not None]
    return "; ".join([*given, f"parameters {parameters_text(params)}"])


def _guard(
    what: str, values: NDArray[Any], m: Method, v: FloatArray, o: DesignOptions, params: Parameters
) -> None:
    """:class:`NumericalError` naming the first speed where ``values`` is not finite."""
    finite = np.isfinite(values).reshape(values.shape[0], -1).all(axis=1)
    if not finite.all():
        k = int(np.argmin(finite))
        _validate.finite_result(
            what,
            values[k],
            where=f"speed {v[k]:.6g} m/s (method {m})",
            cause=_design_inputs(o, params),
        )


def design(
    method: Method,
    params: Parameters,
    speeds: ArrayLike,
    *,
    region: PoleRegion = DEFAULT_REGION,
    damping: float | None = None,
    rho: float | None = None,
    back_emf_compensation: bool | None = None,
    full: bool = False,
    convention: Convention = "iso",
) -> DesignResult:
    """Compute one design method on a speed grid.

    Parameters
    ----------
    method
        One of :data:`METHODS`: ``"emulation"`` (the explicit emulation law with a fixed
        ``damping``), ``"optimal-damping"`` (the emulation law with the smallest damping
        putting the poles in ``region`` at each speed), ``"feel-emulation"`` (the
        feel-matched law with its smallest damping), ``"feel-optimal"`` (the CasADi/
        IPOPT schedule of :func:`rwsteer.design.feel_optimal_design` with its default
        options), ``"lqr"`` (Bryson weights) or ``"feel-lqr"`` (LQR staying close to
        the emulation law with ``damping``).
    params
        Machine parameters (plant and controller).
    speeds
        Speeds [m/s], ``(N,)``, each in [0.01, 100]; at most 20 000
        (:data:`rwsteer._validate.SPEED_GRID`, which keeps the peak memory of a design
        printed by ``rwsteer design`` well below 800 MB).
    region
        Pole region every closed loop is checked against; ``optimal-damping`` designs
        for it.
    damping
        Synthetic damping at the hand wheel [N m s/rad], in [0, 1e4], for
        ``emulation`` and ``feel-lqr``; :func:`rwsteer.design.back_emf_damping` when
        omitted.
    rho
        ``feel-lqr`` weight on the voltage deviation from the emulation law [1/V²],
        in [1e-9, 1e9]; ``1 / U_max²`` when omitted.
    back_emf_compensation
        Emulation law with the ``K_B φ̇`` term (default on) for the emulation-based
        methods.
    full
        Design on ``sbw-full`` (with the motor inductance; states ``+ [i]``);
        ``feel-optimal`` refuses it.
    convention
        Rear-steering sign convention, ``"iso"`` or ``"paper"``.

    Returns
    -------
    DesignResult
        Gains ``K`` of shape ``(N, n)`` with **u = −K x**.

    Raises
    ------
    ParameterError
        Unknown method, bad speeds (also more than 20 000 of them, refused before any
        work with the estimated memory), region or option value (outside its admissible
        range, see :data:`rwsteer.models.INPUT_RANGES`), an option the method does not
        use (e.g. ``damping`` for ``lqr``), or ``full=True`` for a method that refuses
        it.
    NumericalError
        A gain, closed-loop matrix or pole is not finite (the last guard; the message
        names the speed, the options and the parameters).

    Examples
    --------
    >>> from rwsteer.design import design
    >>> from rwsteer.models import Parameters
    >>> res = design("lqr", Parameters.reference(), [5.0, 10.0])
    >>> res.K.shape, bool(res.in_region.all())
    ((2, 4), True)
    """
    m = check_method(method)
    spec = REGISTRY[m]
    if not isinstance(params, Parameters):
        raise ParameterError(f"params must be a Parameters instance, got {type(params).__name__}")
    if not isinstance(region, PoleRegion):
        raise ParameterError(f"region = {region!r} is not allowed; allowed: a PoleRegion")
    if not isinstance(full, bool | np.bool_):
        raise ParameterError(f"full = {full!r} is not allowed; allowed: True or False")
    conv = check_convention(convention)
    if full and spec.full_refused:
        raise ParameterError(
            f"full = True is not allowed for method {m!r}: {spec.full_refused}; "
            "allowed: full = False"
        )
    v = validate_speeds(speeds)
    _validate.grid_points("speeds", v.size, _validate.SPEED_GRID, span=(v.min(), v.max()))
    opts = _resolve_options(
        spec,
        params,
        region=region,
        full=bool(full),
        convention=conv,
        given={"damping": damping, "rho": rho, "back_emf_compensation": back_emf_compensation},
    )
    plant = linearize_sweep("sbw-full" if full else "sbw", v, params, convention=conv)
    try:
        g = spec.gains(params, v, plant, opts)
        K = np.asarray(g.K, dtype=float)
        _guard("gain K", K, m, v, opts, params)
        Bu = plant.B[:, :, plant.inputs.index("u")]
        A_cl = plant.A - Bu[:, :, None] * K[:, None, :]
        _guard("closed-loop matrix A_cl", A_cl, m, v, opts, params)
        poles = sorted_poles(np.linalg.eigvals(A_cl))
        _guard("closed-loop poles", poles, m, v, opts, params)
    except np.linalg.LinAlgError as exc:
        # the last guard: numpy's own refusal (a non-finite intermediate) as one line
        raise NumericalError(
            f"design {m!r} at speeds {_speed_span(v)}: {exc} ({_design_inputs(opts, params)})"
        ) from None
    settings: tuple[tuple[str, str], ...] = (("convention", conv),)
    if "damping" in spec.options:
        settings += tuple(_emulation_settings(params, opts, damping is not None))
    settings += g.settings
    return DesignResult(
        method=m,
        params=params,
        options=opts,
        states=plant.states,
        speeds=v,
        K=K,
        damping=g.damping,
        A=plant.A,
        B=plant.B,
        A_cl=A_cl,
        poles=poles,
        in_region=region.contains_each(poles),
        region_feasible=(
            g.feasible
            if g.feasible is not None
            else None
            if g.schedule is None
            else g.schedule.feasible
        ),
        schedule=g.schedule,
        Q=g.Q,
        R=g.R,
        N=g.N,
        settings=settings,
        description=g.summary,
    )
