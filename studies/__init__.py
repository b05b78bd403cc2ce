"""Studies: the speed-sweep comparison of the designs and reproductions of the paper's figures.

The public API is flat::

    from rwsteer.studies import speed_sweep
    result = speed_sweep()            # reference machine, 1-40 m/s
    result.summary()                  # one row per design
    html = result.to_html()           # self-contained report

Each study is a documented function returning a result object, and a CLI
subcommand registered through :func:`cli_commands`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .fig2 import Fig2Result, fig2_study
from .fig4 import Fig4Result, fig4_study
from .fig5 import Fig5Result, fig5_study
from .report import (
    DEFAULT_FORMATS,
    FIGURE_FORMATS,
    check_formats,
    render_html,
    study_metadata,
    write_study,
)
from .sweep import (
    DEFAULT_SPEEDS,
    DESIGN_LABELS,
    DESIGNS,
    METRICS,
    DesignSweep,
    SweepResult,
    speed_sweep,
)
from .validity import ValidityResult, validity_study

__all__ = [
    "DEFAULT_FORMATS",
    "DEFAULT_SPEEDS",
    "DESIGNS",
    "DESIGN_LABELS",
    "FIGURE_FORMATS",
    "METRICS",
    "DesignSweep",
    "Fig2Result",
    "Fig4Result",
    "Fig5Result",
    "SweepResult",
    "ValidityResult",
    "check_formats",
    "cli_commands",
    "fig2_study",
    "fig4_study",
    "fig5_study",
    "render_html",
    "speed_sweep",
    "study_metadata",
    "validity_study",
    "write_study",
]


def cli_commands() -> list[Callable[[Any], None]]:
    """Functions that add this package's subcommands to the ``rwsteer`` parser."""
    from .reproduce import register
    from .study_cli import register as register_study

    return [register_study, register]
