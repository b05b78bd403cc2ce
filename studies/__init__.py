"""Studies: the speed-sweep comparison of the designs and reproductions of the paper's figures.

The public API is flat::

    from rwsteer.studies import speed_sweep
    result = speed_sweep()            # reference machine, 1-40 m/s
    result.summary()                  # one row per design
    html = result.to_html()           # self-contained report

Each study is a documented function returning a result object with ``summary()`` (JSON-ready
rows) and ``write(out, *, force=False)``; the reproductions of the paper also satisfy
:class:`StudyResult` (``claims()``, ``passed``, ``claims_table()``). The command-line front
ends live in :mod:`rwsteer.cli`.
"""

from __future__ import annotations

from .claims import Claim, StudyResult
from .double_lane_change import (
    LANE_CHANGE_METRICS,
    LaneChangePath,
    LaneChangeResult,
    PreviewDriver,
    lane_change,
)
from .fig2 import Fig2Result, fig2_study
from .fig4 import Fig4Result, fig4_study
from .fig5 import Fig5Result, fig5_study
from .identification_report import IdentificationStudy, identification_study
from .maneuver_report import ManeuverStudy, maneuver_study
from .maneuvers import MANEUVER_DESIGNS, MachineSetup, machine_setup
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
from .tradeoff import TRADEOFF_BOXES, Tradeoff, TradeoffPoint, tradeoff_study
from .validity import ValidityResult, validity_study
from .weave import WEAVE_METRICS, WeaveResult, weave_test

__all__ = [
    "DEFAULT_FORMATS",
    "DEFAULT_SPEEDS",
    "DESIGNS",
    "DESIGN_LABELS",
    "FIGURE_FORMATS",
    "LANE_CHANGE_METRICS",
    "MANEUVER_DESIGNS",
    "METRICS",
    "TRADEOFF_BOXES",
    "WEAVE_METRICS",
    "Claim",
    "DesignSweep",
    "Fig2Result",
    "Fig4Result",
    "Fig5Result",
    "IdentificationStudy",
    "LaneChangePath",
    "LaneChangeResult",
    "MachineSetup",
    "ManeuverStudy",
    "PreviewDriver",
    "StudyResult",
    "SweepResult",
    "Tradeoff",
    "TradeoffPoint",
    "ValidityResult",
    "WeaveResult",
    "check_formats",
    "fig2_study",
    "fig4_study",
    "fig5_study",
    "identification_study",
    "lane_change",
    "machine_setup",
    "maneuver_study",
    "render_html",
    "speed_sweep",
    "study_metadata",
    "tradeoff_study",
    "validity_study",
    "weave_test",
    "write_study",
]
