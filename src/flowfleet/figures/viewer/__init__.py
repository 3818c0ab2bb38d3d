"""``flowfleet view``: an interactive, self-contained HTML page of any result.

The page shows the tracks with play/pause and a time slider; at the slider's time the
vehicles, their instantaneous circle centers (3.1), the formation circle and the flow
as arrows; for chapters 4-5 the estimated positions and the true and estimated flow
side by side; and, linked below, the formation metrics, Lyapunov functions and
estimator errors against time with a cursor at the slider's time; for chapter 6 the
target's frame B and the inertial frame with a toggle, the target's track and the
equivalent flow f' = f_I - v_O, and the target metrics; for chapter 7 the aircraft with
their bank, the true wind and each aircraft's wind estimate, and below the bank, turn
rates, center error, time-phase gaps, airspeed, altitude and the link's events (and for
the bank sweep, turn rate against bank beside (7.6)). Batches get a run selector.
It is drawn with Bokeh, whose JavaScript is inlined: the file works offline.

What the page shows is a registry of panels (:mod:`.registry`), each declaring the
Dataset variables and attributes it needs; a panel whose needs are unmet is left out
and the page says why. See ``docs/viewer.md`` for adding panels.

Importing this package imports Bokeh; :mod:`flowfleet.figures` does not import it.
"""

from __future__ import annotations

from flowfleet.figures.viewer import (  # noqa: F401 (the panels register themselves)
    panels_aircraft,
    panels_estimation,
    panels_formation,
    panels_targets,
)
from flowfleet.figures.viewer.context import (
    MAX_FRAMES,
    MAX_RUNS,
    MAX_SERIES,
    MAX_VEHICLES,
    ViewContext,
    ViewSelection,
    select_view,
)
from flowfleet.figures.viewer.page import ViewReport, build_view, check_result, write_view
from flowfleet.figures.viewer.registry import (
    PANELS,
    Panel,
    PanelUnavailable,
    missing_needs,
    panel_availability,
    register_panel,
)

__all__ = [
    "build_view",
    "write_view",
    "check_result",
    "ViewReport",
    "ViewContext",
    "ViewSelection",
    "select_view",
    "PANELS",
    "Panel",
    "PanelUnavailable",
    "register_panel",
    "panel_availability",
    "missing_needs",
    "MAX_VEHICLES",
    "MAX_FRAMES",
    "MAX_RUNS",
    "MAX_SERIES",
]
