"""The sign-convention figure of the documentation, drawn from the model.

``docs/figures/conventions.png`` shows the single-track machine from above in both
rear-steering conventions, for the same left turn of the hand wheel (``θ > 0``). Every
angle, sign and force in it comes from the model, not from the drawing code:

* the rear-wheel angle ``δ_R = s_R θ / i_S`` with ``s_R`` from
  :func:`rwsteer.models.rear_steer_sign`;
* the sideslip ``β``, yaw rate ``r`` and lateral acceleration ``a_y`` from the steady
  state of the linear ``rws-column`` model with the hand wheel held at ``θ``
  (``0 = A x + B τ_D`` with ``τ_D`` such that the state ``theta`` equals ``θ``);
* the slip angles ``α_F``, ``α_R`` from the output equations of the single-track model
  (:func:`rwsteer.models.linearize_nonlinear` at straight running, whose ``alpha_F``,
  ``alpha_R`` rows are the linear slip angles), and the axle forces ``C α`` of the
  linear tyre;
* the motor angle ``φ = i_H θ`` of the haptic unit.

:func:`sign_states` computes these numbers (one :class:`SignState` per convention);
:func:`plot_sign_conventions` draws them and returns them with the figure, so a test can
compare what is drawn with the model and with ``docs/conventions.md``. Every drawn
element goes through a recorder whose records :func:`figure_fingerprint` hashes: the
committed PNG carries that hash in a text chunk (:data:`FINGERPRINT_KEY`), which is how
the test suite knows the PNG is up to date without comparing pixels (which differ
between matplotlib and FreeType versions).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np

from .. import _validate
from ..errors import ParameterError
from ..models.linear import linearize
from ..models.nonlinear import linearize_nonlinear
from ..models.parameters import Parameters, validate_speed
from ..models.symbolic import CONVENTIONS, rear_steer_sign

__all__ = [
    "FIGURE_DPI",
    "FIGURE_SIZE",
    "FINGERPRINT_KEY",
    "HAND_WHEEL_ANGLE",
    "SPEED",
    "SignState",
    "figure_fingerprint",
    "plot_sign_conventions",
    "sign_states",
    "write_conventions_figure",
]

HAND_WHEEL_ANGLE: Final = math.pi / 2
"""Hand-wheel angle drawn [rad]: a quarter turn to the left (90°)."""

SPEED: Final = 5.0
"""Forward speed of the drawn steady state [m/s]."""

FIGURE_SIZE: Final = (11.0, 9.0)
"""Figure size [in]."""

FIGURE_DPI: Final = 100
"""Resolution of the PNG before it is downscaled for the docs [dots per inch]."""

FINGERPRINT_KEY: Final = "rwsteer-fingerprint"
"""Name of the PNG text chunk holding :func:`figure_fingerprint` of the drawn figure."""

_DRAWN_REAR_ANGLE: Final = math.radians(25.0)
"""The rear-wheel angle is drawn this large; every angle is scaled by the same factor."""

_COLOURS: Final = {
    "body": "#d9d9d9",
    "wheel": "#303030",
    "velocity": "#1f77b4",
    "slip": "#9467bd",
    "force": "#d62728",
    "yaw": "#2ca02c",
    "accel": "#ff7f0e",
    "dim": "#555555",
}


@dataclass(frozen=True)
class SignState:
    """The numbers one panel of the figure draws (SI units, angles in rad).

    Attributes
    ----------
    convention : str
        Rear-steering convention, ``"iso"`` or ``"paper"``.
    speed : float
        Forward speed [m/s].
    theta : float
        Hand-wheel angle [rad] (positive: turned to the left).
    phi : float
        Motor shaft angle ``i_H θ`` [rad].
    s_R : float
        Rear-steer sign ``i_S dδ_R/dθ`` (−1 ``iso``, +1 ``paper``).
    delta_F, delta_R : float
        Road-wheel angles [rad] (the machine is rear-steered: ``delta_F = 0``).
    beta : float
        Sideslip angle at the centre of gravity [rad].
    r : float
        Yaw rate [rad/s].
    a_y : float
        Lateral acceleration of the centre of gravity [m/s²].
    alpha_F, alpha_R : float
        Front and rear slip angles [rad].
    F_F, F_R : float
        Front and rear axle lateral forces [N] (positive to the left).
    a, b : float
        Distances from the centre of gravity to the front and rear axle [m].
    """

    convention: str
    speed: float
    theta: float
    phi: float
    s_R: float
    delta_F: float
    delta_R: float
    beta: float
    r: float
    a_y: float
    alpha_F: float
    alpha_R: float
    F_F: float
    F_R: float
    a: float
    b: float

    @property
    def turns_left(self) -> bool:
        """Whether the machine turns to the left (``r > 0``)."""
        return self.r > 0.0


def sign_states(
    params: Parameters | None = None,
    *,
    theta: float = HAND_WHEEL_ANGLE,
    speed: float = SPEED,
) -> tuple[SignState, ...]:
    """Steady state of the rear-steered machine with the hand wheel held at ``theta``.

    Parameters
    ----------
    params
        Parameter set; default :meth:`Parameters.reference`.
    theta
        Hand-wheel angle [rad], nonzero, ``|theta| <= π``.
    speed
        Forward speed [m/s], finite and > 0.

    Returns
    -------
    tuple of SignState
        One per convention, in :data:`rwsteer.models.CONVENTIONS` order.

    Raises
    ------
    ParameterError
        For a bad ``params``, ``theta`` or ``speed``.
    """
    P = (
        Parameters.reference()
        if params is None
        else _validate.instance("params", params, Parameters)
    )
    th = _validate.bounded(
        "theta",
        theta,
        low=-math.pi,
        high=math.pi,
        low_inclusive=True,
        high_inclusive=True,
        unit="rad",
        meaning="hand-wheel angle, at most half a turn",
    )
    if th == 0.0:
        raise ParameterError(
            "theta = 0.0 rad is not allowed; allowed: a nonzero hand-wheel angle "
            "(the figure shows a turn)"
        )
    v = validate_speed(speed)
    # The slip-angle rows of the single-track output equations at straight running.
    chassis = linearize_nonlinear(P, v, (np.zeros(2), np.zeros(2)))
    rows = [chassis.outputs.index(name) for name in ("alpha_F", "alpha_R")]
    states = []
    for convention in CONVENTIONS:
        column = linearize("rws-column", v, P, convention=convention)
        # Hand wheel held: 0 = A x + B tau_D, with tau_D scaled so that theta is th.
        per_torque = -np.linalg.solve(column.A, column.B[:, 0])
        tau = th / per_torque[column.index("theta")]
        x = per_torque * tau
        y = column.C @ x + column.D[:, 0] * tau
        beta, r = float(x[column.index("beta")]), float(x[column.index("r")])
        s_R = rear_steer_sign(convention)
        delta = np.array([0.0, s_R * th / P.i_S])
        alpha_F, alpha_R = (
            chassis.C[rows] @ np.array([beta, r]) + chassis.D[rows] @ delta
        ).tolist()
        states.append(
            SignState(
                convention=convention,
                speed=v,
                theta=th,
                phi=P.i_H * th,
                s_R=s_R,
                delta_F=float(delta[0]),
                delta_R=float(delta[1]),
                beta=beta,
                r=r,
                a_y=float(y[column.outputs.index("a_y")]),
                alpha_F=float(alpha_F),
                alpha_R=float(alpha_R),
                F_F=P.C_F * float(alpha_F),
                F_R=P.C_R * float(alpha_R),
                a=P.a,
                b=P.b,
            )
        )
    return tuple(states)


# ---------------------------------------------------------------------- drawing
def _r(x: float) -> str:
    """A number as recorded in the fingerprint: 5 significant digits, no signed zero."""
    text = f"{float(x):.5g}"
    return "0" if text in ("-0", "0") else text


@dataclass
class _Canvas:
    """One axes and the record of everything drawn on it.

    Coordinates are vehicle coordinates [m]: ``x`` forward, ``y`` to the left, seen from
    above. The page shows ``x`` upwards and ``y`` to the left, so a point ``(x, y)`` is
    plotted at ``(-y, x)`` and counter-clockwise on the page is counter-clockwise seen
    from above.
    """

    ax: Any
    name: str
    records: list[list[str]] = field(default_factory=list)
    vehicle: bool = True

    def _xy(self, x: float, y: float) -> tuple[float, float]:
        return (-y, x) if self.vehicle else (x, y)

    def _rec(self, kind: str, *values: float | str) -> None:
        self.records.append(
            [self.name, kind, *(v if isinstance(v, str) else _r(v) for v in values)]
        )

    def polygon(self, points: Sequence[tuple[float, float]], colour: str, **kw: Any) -> None:
        from matplotlib.patches import Polygon

        xy = [self._xy(x, y) for x, y in points]
        self.ax.add_patch(Polygon(xy, closed=True, facecolor=colour, **kw))
        self._rec("polygon", colour, *(c for p in points for c in p))

    def circle(self, centre: tuple[float, float], radius: float, colour: str, **kw: Any) -> None:
        from matplotlib.patches import Circle

        self.ax.add_patch(Circle(self._xy(*centre), radius, edgecolor=colour, **kw))
        self._rec("circle", colour, *centre, radius)

    def line(self, points: Sequence[tuple[float, float]], colour: str, **kw: Any) -> None:
        xy = np.array([self._xy(x, y) for x, y in points])
        self.ax.plot(xy[:, 0], xy[:, 1], color=colour, **kw)
        self._rec("line", colour, kw.get("linestyle", "-"), *(c for p in points for c in p))

    def arrow(
        self, start: tuple[float, float], end: tuple[float, float], colour: str, **kw: Any
    ) -> None:
        from matplotlib.patches import FancyArrowPatch

        style = kw.pop("arrowstyle", "-|>")
        self.ax.add_patch(
            FancyArrowPatch(
                self._xy(*start),
                self._xy(*end),
                arrowstyle=style,
                mutation_scale=kw.pop("mutation_scale", 14),
                color=colour,
                shrinkA=0.0,
                shrinkB=0.0,
                **kw,
            )
        )
        self._rec("arrow", colour, style, *start, *end)

    def text(self, at: tuple[float, float], text: str, **kw: Any) -> None:
        self.ax.text(*self._xy(*at), text, **kw)
        self._rec("text", text, *at, kw.get("ha", "left"), kw.get("va", "baseline"))


def _heading(angle: float) -> np.ndarray:
    """Unit vector ``(x, y)`` of a heading ``angle`` [rad] counter-clockwise from ``x``."""
    return np.array([math.cos(angle), math.sin(angle)])


def _arc(
    cv: _Canvas,
    centre: tuple[float, float],
    radius: float,
    start: float,
    stop: float,
    colour: str,
    *,
    arrow: bool = True,
) -> None:
    """An arc from heading ``start`` to ``stop`` [rad], with an arrow head at ``stop``."""
    c = np.asarray(centre, dtype=float)
    n = max(int(abs(stop - start) / math.radians(3.0)), 2)
    pts = [tuple(c + radius * _heading(t)) for t in np.linspace(start, stop, n + 1)]
    cv.line(pts[:-1] if arrow else pts, colour, linewidth=1.4)
    if arrow:
        cv.arrow(pts[-2], pts[-1], colour, mutation_scale=11)


def _wheel(cv: _Canvas, centre: tuple[float, float], angle: float) -> None:
    """A wheel (0.9 m x 0.32 m) at ``centre`` with its heading at ``angle`` [rad]."""
    c = np.asarray(centre)
    h, n = _heading(angle), _heading(angle + math.pi / 2)
    corners = [c + sx * 0.45 * h + sy * 0.16 * n for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
    cv.polygon([tuple(p) for p in corners], _COLOURS["wheel"], zorder=4)


def _deg(x: float) -> str:
    return f"{math.degrees(x):+.2f}°"


def _side(value: float) -> str:
    return "left" if value > 0 else "right"


def _draw_machine(cv: _Canvas, s: SignState, scale: float) -> None:
    """The machine from above, every angle drawn ``scale`` times its value."""
    a, b = s.a, s.b
    half = 1.0
    fs = 11
    cv.polygon(
        [(a + 0.8, half), (-b - 0.7, half), (-b - 0.7, -half), (a + 0.8, -half)],
        _COLOURS["body"],
        edgecolor="0.4",
        zorder=1,
    )
    cv.line([(a + 1.0, 0.0), (-b - 2.0, 0.0)], "0.5", linestyle="--", linewidth=0.8)
    # Dimensions a and b along the right-hand side of the machine.
    yd = -3.0
    cv.arrow((0.0, yd), (a, yd), _COLOURS["dim"], arrowstyle="<|-|>", mutation_scale=9)
    cv.arrow((-b, yd), (0.0, yd), _COLOURS["dim"], arrowstyle="<|-|>", mutation_scale=9)
    cv.text((a / 2, yd - 0.12), "$a$", ha="left", va="center", fontsize=fs + 1)
    cv.text((-b / 2, yd - 0.12), "$b$", ha="left", va="center", fontsize=fs + 1)
    for x in (a, 0.0, -b):
        cv.line([(x, -half - 0.1), (x, yd - 0.1)], _COLOURS["dim"], linewidth=0.5)
    # Centre of gravity.
    cv.circle((0.0, 0.0), 0.13, "black", facecolor="white", zorder=6, linewidth=1.2)
    cg_side = 1.0 if s.beta < 0 else -1.0  # opposite the sideslip label
    cv.text(
        (0.15, 0.2 * cg_side),
        "CG",
        ha="right" if cg_side > 0 else "left",
        va="bottom",
        fontsize=fs - 1,
        zorder=7,
    )

    # Velocity of the CG and the sideslip angle beta.
    beta = scale * s.beta
    tip = 2.3 * _heading(beta)
    cv.arrow((0.0, 0.0), tuple(tip), _COLOURS["velocity"], linewidth=1.8, zorder=5)
    cv.text(tuple(tip + np.array([0.15, 0.0])), "$v$", ha="center", va="bottom", fontsize=fs + 1)
    _arc(cv, (0.0, 0.0), 0.75, 0.0, beta, _COLOURS["velocity"])
    cv.text(
        (0.55, 0.45 * np.sign(beta)),
        rf"$\beta$ {_deg(s.beta)}",
        ha="right" if beta > 0 else "left",
        va="center",
        fontsize=fs,
        color=_COLOURS["velocity"],
    )

    # Axles: wheel heading, direction of motion of the axle centre, slip angle, force.
    for x, motion, wheel, alpha, name, force in (
        (a, beta + scale * a * s.r / s.speed, scale * s.delta_F, s.alpha_F, "F", s.F_F),
        (-b, beta - scale * b * s.r / s.speed, scale * s.delta_R, s.alpha_R, "R", s.F_R),
    ):
        centre = np.array([x, 0.0])
        _wheel(cv, (x, 0.0), wheel)
        # Front: ahead of the axle. Rear: behind it (the same angles, lines extended
        # backwards), which keeps the space round the CG free.
        back = math.pi if name == "R" else 0.0
        cv.line(
            [tuple(centre), tuple(centre + 1.9 * _heading(wheel + back))],
            _COLOURS["wheel"],
            linewidth=0.9,
        )
        cv.line(
            [tuple(centre - 0.2 * _heading(motion)), tuple(centre + 1.9 * _heading(motion + back))],
            _COLOURS["velocity"],
            linestyle=":",
            linewidth=1.4,
        )
        # alpha = wheel heading - direction of motion: the arc runs from the motion to
        # the wheel.
        _arc(cv, tuple(centre), 1.6, motion + back, wheel + back, _COLOURS["slip"])
        if name == "F":
            at, ha = centre + 1.75 * _heading((motion + wheel) / 2) + np.array([0.0, -0.25]), "left"
        else:
            side = 1.0 if math.sin(wheel + back) > 0 else -1.0
            at, ha = centre + np.array([-1.55, 0.9 * side]), "right" if side > 0 else "left"
        cv.text(
            tuple(at),
            rf"$\alpha_{name}$ {_deg(alpha)}",
            ha=ha,
            va="bottom" if name == "F" else "top",
            fontsize=fs,
            color=_COLOURS["slip"],
        )
        # The lateral force, perpendicular to the wheel, in the direction of its sign.
        direction = _heading(wheel + math.pi / 2) * (1.0 if force > 0 else -1.0)
        tip = centre + 1.4 * direction
        cv.arrow(tuple(centre), tuple(tip), _COLOURS["force"], linewidth=2.4, mutation_scale=16)
        cv.text(
            tuple(tip + 0.1 * direction + (0.3 if name == "F" else -0.3, 0.0)),
            rf"$F_{name}$ {force / 1e3:+.2f} kN",
            ha="right" if force > 0 else "left",
            va="bottom" if name == "F" else "top",
            fontsize=fs,
            color=_COLOURS["force"],
        )
    # The rear steering angle, between the centre line and the rear wheel, behind it;
    # the lines behind the rear axle lie on the side ``lines`` (+1 left, -1 right).
    lines = -1.0 if s.delta_R > 0 else 1.0
    _arc(cv, (-b, 0.0), 1.05, math.pi, math.pi + scale * s.delta_R, _COLOURS["wheel"])
    cv.text(
        (-b - 1.1, -0.15 * lines),
        rf"$\delta_R$ {_deg(s.delta_R)}",
        ha="left" if lines > 0 else "right",
        va="top",
        fontsize=fs,
    )
    # Yaw rate: a circular arrow about the CG in its sense.
    sense = 1.0 if s.r > 0 else -1.0
    start = math.radians(180.0 - sense * 100.0)
    _arc(cv, (0.0, 0.0), 0.5, start, start + sense * math.radians(220.0), _COLOURS["yaw"])
    cv.text(
        (-0.65, 0.0),
        rf"$r$ {s.r:+.3f} rad/s",
        ha="center",
        va="top",
        fontsize=fs,
        color=_COLOURS["yaw"],
    )
    # Lateral acceleration of the CG.
    side = 1.0 if s.a_y > 0 else -1.0
    cv.arrow((-1.05, 0.0), (-1.05, side * 1.5), _COLOURS["accel"], linewidth=1.8)
    cv.text(
        (-1.2, side * 1.55),
        rf"$a_y$ {s.a_y:+.2f} m/s²",
        ha="right" if side > 0 else "left",
        va="top",
        fontsize=fs,
        color=_COLOURS["accel"],
    )
    # The path of the CG ahead, with the curvature r / v (scaled like the angles); its
    # label on the outside of the turn.
    curvature = scale * s.r / s.speed
    x0 = a + 1.2
    path = [
        (x0 + math.sin(curvature * sl) / curvature, (1 - math.cos(curvature * sl)) / curvature)
        for sl in np.linspace(0.0, 2.6, 27)
    ]
    cv.line(path, "0.3", linestyle="--", linewidth=1.2)
    cv.arrow(path[-2], path[-1], "0.3", mutation_scale=12)
    outside = -1.0 if s.r > 0 else 1.0
    mid = path[len(path) // 2]
    cv.text(
        (mid[0], mid[1] + 0.25 * outside),
        f"path: turns {_side(s.r)}",
        ha="left" if outside < 0 else "right",
        va="center",
        fontsize=fs,
    )
    # Vehicle axes X_V (forward) and Y_V (left); Z_V points out of the page.
    o = (a + 4.6, -3.0)
    cv.arrow(o, (o[0] + 0.9, o[1]), "black", mutation_scale=10, linewidth=1.0)
    cv.arrow(o, (o[0], o[1] + 0.9), "black", mutation_scale=10, linewidth=1.0)
    cv.circle(o, 0.13, "black", fill=False, linewidth=1.0)
    cv.circle(o, 0.035, "black", facecolor="black")
    cv.text((o[0] + 1.0, o[1]), "$X_V$", ha="center", va="bottom", fontsize=fs)
    cv.text((o[0], o[1] + 1.0), "$Y_V$", ha="right", va="center", fontsize=fs)
    cv.text((o[0] - 0.2, o[1] - 0.2), "$Z_V$", ha="left", va="top", fontsize=fs)


def _draw_hand_wheel(cv: _Canvas, s: SignState) -> None:
    """The haptic unit as the driver sees it: hand wheel, belt and motor."""
    fs = 11
    cv.circle((0.0, 0.0), 1.0, "black", fill=False, linewidth=3.0)
    for k in range(3):
        spoke = math.pi / 2 + s.theta + k * 2 * math.pi / 3
        cv.line([(0.0, 0.0), tuple(0.95 * _heading(spoke))], "black", linewidth=1.5)
    mark = 1.0 * _heading(math.pi / 2 + s.theta)
    cv.circle(tuple(mark), 0.1, "#d62728", facecolor="#d62728", zorder=5)
    cv.line([(0.0, 1.05), (0.0, 1.4)], _COLOURS["dim"], linewidth=0.8)
    _arc(cv, (0.0, 0.0), 1.3, math.pi / 2, math.pi / 2 + s.theta, "black")
    cv.text(
        (0.0, 1.55),
        rf"$\theta$ {_deg(s.theta)} ({_side(s.theta)})",
        ha="center",
        va="bottom",
        fontsize=fs,
    )
    # Motor pulley below the hand wheel; the belt does not reverse the sense.
    m = (0.0, -2.0)
    cv.circle(m, 0.3, "0.3", fill=False, linewidth=1.5)
    cv.line([(-0.3, 0.0), (-0.3, m[1])], "0.5", linewidth=1.0)
    cv.line([(0.3, 0.0), (0.3, m[1])], "0.5", linewidth=1.0)
    start = math.radians(-150.0)
    _arc(cv, m, 0.55, start, start + math.copysign(math.radians(240.0), s.phi), "0.3")
    cv.text(
        (0.75, m[1]),
        rf"$\varphi = i_H\theta$ {s.phi:+.2f} rad",
        ha="left",
        va="center",
        fontsize=fs,
    )
    cv.text(
        (0.75, m[1] - 0.55),
        "hand wheel and motor, seen by the driver",
        ha="left",
        va="center",
        fontsize=fs - 2,
    )


def plot_sign_conventions(
    params: Parameters | None = None,
    *,
    theta: float = HAND_WHEEL_ANGLE,
    speed: float = SPEED,
) -> tuple[Any, tuple[SignState, ...], list[list[str]]]:
    """Draw the sign-convention figure: one panel per rear-steering convention.

    Parameters
    ----------
    params, theta, speed
        As :func:`sign_states`.

    Returns
    -------
    fig : matplotlib.figure.Figure
        The figure (Agg canvas), :data:`FIGURE_SIZE` inches.
    states : tuple of SignState
        The numbers drawn, one per panel (left ``iso``, right ``paper``).
    records : list of list of str
        Every drawn element with its rounded coordinates and texts, the input of
        :func:`figure_fingerprint`.
    """
    from .plotting import Margins, figure

    states = sign_states(params, theta=theta, speed=speed)
    scale = _DRAWN_REAR_ANGLE / max(abs(s.delta_R) for s in states)
    fig, axes = figure(
        1, len(states), size=FIGURE_SIZE, margins=Margins(0.1, 0.1, 0.6, 0.5, wgap=0.3)
    )
    records: list[list[str]] = []
    for ax, s in zip(axes[0], states, strict=True):
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_xlim(-3.7, 3.7)
        ax.set_ylim(-s.b - 2.3, s.a + 7.0)
        cv = _Canvas(ax, s.convention, records)
        _draw_machine(cv, s, scale)
        rule = r"$\delta_R = -\theta/i_S$" if s.s_R < 0 else r"$\delta_R = +\theta/i_S$"
        ax.set_title(f"convention {s.convention}: {rule}", fontsize=12)
        records.append([s.convention, "title", ax.get_title()])
        inset = ax.inset_axes((0.0, 0.72, 0.5, 0.28))
        inset.set_aspect("equal")
        inset.set_axis_off()
        inset.set_xlim(-1.6, 5.4)
        inset.set_ylim(-2.9, 2.2)
        _draw_hand_wheel(_Canvas(inset, f"{s.convention}/hand wheel", records, vehicle=False), s)
    text = (
        f"Hand wheel turned {_side(states[0].theta)}, θ = {_deg(states[0].theta)}, steady state at "
        f"{states[0].speed:g} m/s (reference machine).\nRoad-wheel, slip and sideslip angles "
        f"and the curvature of the path are drawn {scale:.1f} times their size."
    )
    fig.text(0.5, 0.02, text, ha="center", va="bottom", fontsize=9)
    records.append(["figure", "text", text, _r(FIGURE_SIZE[0]), _r(FIGURE_SIZE[1])])
    return fig, states, records


def figure_fingerprint(records: Sequence[Sequence[str]]) -> str:
    """SHA-256 of the drawn elements (hex), independent of the rasteriser.

    Parameters
    ----------
    records
        The third return value of :func:`plot_sign_conventions`.
    """
    blob = json.dumps([list(r) for r in records], ensure_ascii=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode("ascii")).hexdigest()


def write_conventions_figure(path: str | Path, params: Parameters | None = None) -> Path:
    """Write the figure as a PNG with its fingerprint in the text chunk :data:`FINGERPRINT_KEY`.

    Parameters
    ----------
    path
        Destination ``.png`` file (its folder must exist).
    params
        Parameter set; default :meth:`Parameters.reference`.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    fig, _, records = plot_sign_conventions(params)
    dest = Path(path)
    meta = {FINGERPRINT_KEY: figure_fingerprint(records)}
    fig.savefig(dest, format="png", dpi=FIGURE_DPI, metadata=meta)
    return dest
