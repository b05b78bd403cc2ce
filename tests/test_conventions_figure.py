"""The sign-convention figure (``docs/figures/conventions.png``) cannot drift.

* It builds, and everything on it goes through the recorder that
  :func:`figure_fingerprint` hashes.
* The numbers it draws are the linear steady state of the model, computed here on an
  independent path (the 2-state ``bicycle`` steady state of
  :func:`rwsteer.models.nonlinear.linear_steady_state` and the closed-form yaw-rate
  gain), and the drawn arrows point the way their signs say.
* They obey the sign rules written in ``docs/conventions.md`` (read from the page).
* The committed PNG is the one the code draws now. Pixels are not compared: they change
  with the matplotlib and FreeType versions and with the downscaling. Instead the PNG
  carries, in a text chunk, the SHA-256 of every drawn element (kind, colour, texts and
  coordinates rounded to 5 significant digits), and the test recomputes it. A change of
  the model, the parameters, a label or the geometry changes the hash; rounding noise
  of the linear algebra (about 1e-15 relative) does not.
"""

from __future__ import annotations

import io
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.text import Text
from PIL import Image, PngImagePlugin

from rwsteer.errors import ParameterError
from rwsteer.models import CONVENTIONS, Parameters, rear_steer_sign, yaw_rate_gain
from rwsteer.models.nonlinear import linear_steady_state
from rwsteer.studies import conventions_figure as cf

ROOT = Path(__file__).resolve().parent.parent
PNG = ROOT / "docs" / "figures" / "conventions.png"
PAGE = ROOT / "docs" / "conventions.md"
REF = Parameters.reference()

Drawn = tuple[Any, tuple[cf.SignState, ...], list[list[str]]]
"""What :func:`plot_sign_conventions` returns: figure, drawn numbers, records."""


@pytest.fixture(scope="module")
def drawn() -> Drawn:
    return cf.plot_sign_conventions()


def _state(states: tuple[cf.SignState, ...], convention: str) -> cf.SignState:
    return next(s for s in states if s.convention == convention)


# ------------------------------------------------------------------ the figure builds
def test_figure_builds_and_renders(drawn: Drawn) -> None:
    fig, states, _ = drawn
    assert [s.convention for s in states] == list(CONVENTIONS)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=cf.FIGURE_DPI)
    with Image.open(io.BytesIO(buf.getvalue())) as im:
        expected = tuple(round(x * cf.FIGURE_DPI) for x in cf.FIGURE_SIZE)
        assert im.size == expected


def test_everything_drawn_is_recorded(drawn: Drawn) -> None:
    """No artist bypasses the recorder, so the fingerprint covers the whole figure."""
    fig, _, records = drawn
    axes = [a for ax in fig.axes for a in (ax, *ax.child_axes)]  # panels and insets
    assert len(axes) == 2 * len(CONVENTIONS)
    assert not any(ax.axison for ax in axes)  # no ticks or tick labels are drawn
    drawn_texts = [*fig.texts, *(t for ax in axes for t in (*ax.texts, ax.title))]
    assert all(isinstance(t, Text) for t in drawn_texts)
    texts = {t.get_text() for t in drawn_texts if t.get_text()}
    recorded_texts = {r[2] for r in records if r[1] in ("text", "title")}
    assert texts == recorded_texts
    artists = sum(len(ax.patches) + len(ax.lines) + len(ax.collections) for ax in axes)
    shapes = sum(r[1] in ("polygon", "circle", "arrow", "line") for r in records)
    assert artists == shapes


# ------------------------------------------------------------------ the model's signs
@pytest.mark.parametrize("convention", CONVENTIONS)
def test_drawn_state_is_the_linear_steady_state(drawn: Drawn, convention: str) -> None:
    s = _state(drawn[1], convention)
    delta_R = rear_steer_sign(convention) * cf.HAND_WHEEL_ANGLE / REF.i_S
    ref = linear_steady_state(REF, cf.SPEED, delta_R=delta_R)
    # Both are linear solves of the same equations (4x4 column model with the hand
    # wheel held, 2x2 chassis); they agree to rounding, 1e-9 leaves a wide margin.
    for name in ("delta_F", "delta_R", "beta", "r", "a_y", "alpha_F", "alpha_R", "F_F", "F_R"):
        assert getattr(s, name) == pytest.approx(getattr(ref, name), rel=1e-9, abs=1e-15), name
    # Closed form r / delta_R = -v / (l + K_us v^2) (rwsteer.models.handling).
    assert s.r == pytest.approx(yaw_rate_gain(REF, cf.SPEED, "rear") * delta_R, rel=1e-9)
    # Steady balances: m a_y = F_F + F_R and a F_F = b F_R (rounding only: 1e-9).
    assert REF.m * s.a_y == pytest.approx(s.F_F + s.F_R, rel=1e-9)
    assert REF.a * s.F_F == pytest.approx(REF.b * s.F_R, rel=1e-9)
    assert s.phi == pytest.approx(REF.i_H * s.theta, rel=1e-15)


def test_signs_for_a_left_turn_of_the_hand_wheel(
    drawn: Drawn,
) -> None:
    """theta > 0: iso turns left, paper turns right, every chassis sign mirrored."""
    iso, paper = _state(drawn[1], "iso"), _state(drawn[1], "paper")
    assert iso.theta > 0 and paper.theta > 0
    assert (iso.delta_R < 0, iso.r > 0, iso.a_y > 0) == (True, True, True)
    assert (paper.delta_R > 0, paper.r < 0, paper.a_y < 0) == (True, True, True)
    assert iso.turns_left and not paper.turns_left
    for name in ("beta", "r", "a_y", "alpha_F", "alpha_R", "F_F", "F_R", "delta_R"):
        # theta -> -theta maps one convention onto the other: exact mirror (rounding).
        assert getattr(paper, name) == pytest.approx(-getattr(iso, name), rel=1e-12), name
    assert np.sign(iso.alpha_F) == np.sign(iso.F_F) and np.sign(iso.alpha_R) == np.sign(iso.F_R)


def _points(record: list[str]) -> list[tuple[float, float]]:
    """The ``(x, y)`` points of an ``arrow`` or ``line`` record (panel, kind, colour,
    style, then the coordinates)."""
    assert record[1] in ("arrow", "line"), record
    xy = [float(v) for v in record[4:]]
    return list(zip(xy[0::2], xy[1::2], strict=True))


@pytest.mark.parametrize("convention", CONVENTIONS)
def test_drawn_arrows_point_as_the_signs_say(drawn: Drawn, convention: str) -> None:
    """Recorded arrows are in vehicle coordinates (x forward, y left)."""
    s = _state(drawn[1], convention)
    mine = [r for r in drawn[2] if r[0] == convention]
    forces = [_points(r) for r in mine if r[1] == "arrow" and r[2] == cf._COLOURS["force"]]
    assert len(forces) == 2  # front, then rear
    for ((_, y0), (_, y1)), force in zip(forces, (s.F_F, s.F_R), strict=True):
        assert np.sign(y1 - y0) == np.sign(force)
    (((_, y0), (_, y1)),) = [
        _points(r) for r in mine if r[1] == "arrow" and r[2] == cf._COLOURS["accel"]
    ]
    assert np.sign(y1 - y0) == np.sign(s.a_y)
    path = next(_points(r) for r in mine if r[1] == "line" and r[2] == "0.3")
    assert np.sign(path[-1][1] - path[0][1]) == np.sign(s.r)  # the path bends into the turn
    assert path[-1][0] > path[0][0]  # ahead of the machine


# ------------------------------------------------------------------ the page's rules
def _page() -> str:
    return PAGE.read_text(encoding="utf-8")


@pytest.mark.parametrize("convention", CONVENTIONS)
def test_figure_follows_the_rear_steering_rule_of_the_page(drawn: Drawn, convention: str) -> None:
    rule = re.search(
        rf"rear steering, convention `{convention}`[^:\n]*: \$\\delta_R = ([+-])\\theta / i_S\$",
        _page(),
    )
    assert rule is not None, f"conventions.md states no rule for {convention!r}"
    s = _state(drawn[1], convention)
    assert np.sign(s.delta_R / s.theta) == (1.0 if rule.group(1) == "+" else -1.0)
    assert s.delta_R == pytest.approx(s.s_R * s.theta / REF.i_S, rel=1e-15)


def test_figure_follows_the_turn_rule_of_the_page(
    drawn: Drawn,
) -> None:
    """'A rear-steered machine turns left when its rear wheels point to the right.'"""
    assert re.search(r"turns left when its rear wheels point to the \*\*right\*\*", _page())
    assert r"$r/\delta_R < 0$" in _page()
    for s in drawn[1]:
        assert s.r / s.delta_R < 0
        assert s.turns_left == (s.delta_R < 0)


_LATEX = {
    r"\delta_F": "delta_F",
    r"\delta_R": "delta_R",
    r"\beta": "beta",
    r"\frac{a\,r}{v}": "(a*r/v)",
    r"\frac{b\,r}{v}": "(b*r/v)",
}


def _slip_formulas() -> dict[str, str]:
    """The page's slip-angle formulas as Python expressions (only known tokens)."""
    block = re.search(r"\$\$\s*(\\alpha_F = .*?)\$\$", _page(), flags=re.DOTALL)
    assert block is not None, "slip-angle formulas missing from conventions.md"
    out = {}
    for part in re.split(r",\s*\\qquad", block.group(1).strip().rstrip(".").strip()):
        lhs, rhs = (x.strip() for x in part.split("="))
        for tex, py in _LATEX.items():
            rhs = rhs.replace(tex, py)
        assert re.fullmatch(r"[a-zA-Z_()*/ +-]+", rhs), f"unknown token in {rhs!r}"
        out[lhs] = rhs
    return out


@pytest.mark.parametrize("convention", CONVENTIONS)
def test_drawn_slip_angles_obey_the_formulas_of_the_page(drawn: Drawn, convention: str) -> None:
    formulas = _slip_formulas()
    assert set(formulas) == {r"\alpha_F", r"\alpha_R"}
    s = _state(drawn[1], convention)
    names = {"delta_F": s.delta_F, "delta_R": s.delta_R, "beta": s.beta, "r": s.r}
    names |= {"a": REF.a, "b": REF.b, "v": s.speed}
    for lhs, attr in ((r"\alpha_F", "alpha_F"), (r"\alpha_R", "alpha_R")):
        value = eval(formulas[lhs], {"__builtins__": {}}, names)  # only the tokens checked above
        # Same terms summed in another order: rounding only.
        assert getattr(s, attr) == pytest.approx(value, rel=1e-12, abs=1e-16), attr


# ------------------------------------------------------------------ the committed PNG
def test_committed_png_is_up_to_date(drawn: Drawn) -> None:
    with Image.open(PNG) as im:
        assert isinstance(im, PngImagePlugin.PngImageFile)
        committed = im.text.get(cf.FINGERPRINT_KEY)
        size = im.size
    assert committed == cf.figure_fingerprint(drawn[2]), (
        "docs/figures/conventions.png is out of date: run "
        "`.venv/bin/python tools/docs_figures.py --only conventions` and commit it"
    )
    width = round(cf.FIGURE_SIZE[0] * cf.FIGURE_DPI)
    height = round(cf.FIGURE_SIZE[1] * cf.FIGURE_DPI)
    assert size == (800, round(height * 800 / width))  # downscaled like the other figures


def test_fingerprint_follows_the_model_not_the_rounding() -> None:
    base = cf.figure_fingerprint(cf.plot_sign_conventions()[2])
    # A relative change of 1e-13 is below the 5 recorded digits of every coordinate.
    noise = REF.replace(C_R=REF.C_R * (1 + 1e-13))
    assert cf.figure_fingerprint(cf.plot_sign_conventions(noise)[2]) == base
    softer = REF.replace(C_R=0.8 * REF.C_R)
    assert cf.figure_fingerprint(cf.plot_sign_conventions(softer)[2]) != base


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"theta": 0.0}, "theta = 0.0"),
        ({"theta": 4.0}, "theta = 4.0"),
        ({"theta": math.nan}, "theta = nan"),
        ({"speed": -1.0}, "-1.0"),
        ({"params": "forage-harvester"}, "params"),
    ],
)
def test_bad_input_is_a_parameter_error(kwargs: dict[str, object], needle: str) -> None:
    with pytest.raises(ParameterError, match=re.escape(needle)):
        cf.sign_states(**kwargs)  # type: ignore[arg-type]
