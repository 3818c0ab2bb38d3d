"""``flowfleet view``: an interactive, self-contained HTML page of any result.

The page (drawn with Bokeh, its JavaScript inlined: the file works offline) shows the
tracks with a time slider, the plane view of every chapter's layers and the linked time
series below. What it shows is a registry of panels (:mod:`.registry`), each declaring
the Dataset variables it needs; a panel whose needs are unmet is left out and the page
says why. ``docs/viewer.md`` lists the panels and tells how to add one.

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
