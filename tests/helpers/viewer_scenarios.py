"""Shortened copies of the bundled scenarios for the viewer tests (a few dozen samples); the
ground-station scenarios (ch. 7) fly the particle plant (``--plant particle``)."""

from __future__ import annotations

import functools
import math
import tomllib

import xarray as xr

from flowfleet.config import parse_scenario
from flowfleet.config.scenarios import list_scenarios, scenario_text
from flowfleet.runs.scenario import run

#: Samples kept of each scenario (its ``sample_dt`` is unchanged).
SAMPLES = 20


def short_table(name: str, samples: int = SAMPLES, **fleet) -> dict:
    """The scenario's table with ``t_final`` cut to about ``samples`` samples.

    A sparse estimator keeps its survey (``warmup``) and some samples after it.
    """
    table = tomllib.loads(scenario_text(name))
    sim = table.setdefault("simulation", {})
    dt = float(sim.get("dt", 0.5))
    sample_dt = float(sim.get("sample_dt", dt))
    t_final = samples * sample_dt
    warmup = table.get("estimation", {}).get("sparse", {}).get("warmup")
    if warmup is not None:
        t_final = max(t_final, float(warmup) + 10 * sample_dt)
    t_final = math.ceil(t_final / sample_dt) * sample_dt
    sim["t_final"] = min(float(sim.get("t_final", t_final)), t_final)
    table.setdefault("fleet", {}).update(fleet)
    return table


def short_config(name: str, samples: int = SAMPLES, **fleet):
    """The shortened scenario, validated; a ground-station one on the particle plant."""
    cfg = parse_scenario(short_table(name, samples, **fleet))
    if cfg.loop is not None and cfg.aircraft.plant != "particle":
        cfg = cfg.with_value("aircraft.plant", "particle")
    return cfg


@functools.cache
def short_result(name: str, samples: int = SAMPLES, runs: int = 1) -> xr.Dataset:
    """The in-memory result of the shortened scenario (cached per test session)."""
    extra = {"runs": runs} if runs != 1 else {}
    return run(short_config(name, samples, **extra)).dataset


SCENARIOS = tuple(list_scenarios())
#: The chapter 6 scenarios (a ``[target]`` table).
TARGET_SCENARIOS = tuple(n for n in SCENARIOS if "target" in tomllib.loads(scenario_text(n)))
#: The chapter 7 scenarios flown by the ground-station loop (a ``[loop]`` table), and the
#: bank sweep (hil7.6), which the loop does not fly.
_LOOPS = {n: tomllib.loads(scenario_text(n)).get("loop") for n in SCENARIOS}
GROUNDSTATION_SCENARIOS = tuple(n for n, loop in _LOOPS.items() if loop is not None
                                and loop.get("experiment", "formation") == "formation")
SWEEP_SCENARIOS = tuple(n for n, loop in _LOOPS.items() if loop is not None
                        and loop.get("experiment") == "bank_sweep")
