"""Scenario files: TOML -> validated :class:`ScenarioConfig`.

The schema lives in :mod:`flowfleet.config.schema` (one typed model per table); this module
keeps the names the rest of the package and its users import.
"""

from __future__ import annotations

from flowfleet.config.schema import (
    ESTIMATORS,
    LAWS,
    TARGETS,
    ScenarioConfig,
    ScenarioError,
    load_scenario_file,
    parse_scenario,
    scenario_json_schema,
)

__all__ = ["ScenarioConfig", "ScenarioError", "parse_scenario", "load_scenario_file",
           "scenario_json_schema", "LAWS", "ESTIMATORS", "TARGETS"]
