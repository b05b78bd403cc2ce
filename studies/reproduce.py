"""``rwsteer reproduce TARGET``: regenerate the paper's figures and checks.

Each target is a module of :mod:`rwsteer.studies` exposing
``add_arguments(parser)`` and ``run(args) -> int``. The modules are imported when
the parser is built (their options are part of ``--help``); none of them imports
matplotlib at module level, so that stays cheap.
"""

from __future__ import annotations

import argparse
import importlib
from typing import Any, Final

__all__ = ["TARGETS", "register"]

TARGETS: Final[dict[str, tuple[str, str]]] = {
    "fig2": ("rwsteer.studies.fig2", "free-control pole maps of the paper's Fig. 2a-e"),
    "fig4": (
        "rwsteer.studies.fig4",
        "emulation-loop poles with increasing synthetic damping (Fig. 4)",
    ),
    "fig5": (
        "rwsteer.studies.fig5",
        "unit hand-wheel torque step, reduced vs full haptic model (Fig. 5)",
    ),
    "validity": (
        "rwsteer.studies.validity",
        "where the linear single-track model stops being valid (nonlinear tyres)",
    ),
}
"""Reproduction targets: name -> (module, one-line description)."""


def register(sub: Any) -> None:
    """Add ``reproduce`` and its targets to the ``rwsteer`` subcommand parsers."""
    p = sub.add_parser("reproduce", help="reproduce the paper's figures and claims")
    targets = p.add_subparsers(dest="target", required=True, parser_class=type(p))
    for name, (module, description) in TARGETS.items():
        tp = targets.add_parser(name, help=description, description=description)
        mod = importlib.import_module(module)
        mod.add_arguments(tp)
        tp.set_defaults(_run=_runner(module))


def _runner(module: str) -> Any:
    def run(args: argparse.Namespace) -> int:
        result: int = importlib.import_module(module).run(args)
        return result

    return run
