"""Process settings made by a call, never at import, and the fixed time grid of a run."""

from __future__ import annotations

import subprocess
import sys

import pytest


def _run(code: str, **env: str) -> str:
    import os

    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, env={**os.environ, **env}, timeout=120)
    return done.stdout.strip()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_heap_retention_is_set_by_a_call_and_can_be_refused():
    code = ("import flowfleet.engines.simulation, flowfleet.core.memory as m; "
            "print(m._heap_tuned, m.retain_heap_memory(), m.retain_heap_memory())")
    assert _run(code) == "False True True"  # importing the simulator sets nothing
    assert _run(code, FLOWFLEET_NO_MALLOPT="1") == "False False False"


def test_a_time_grid_holds_whole_steps_only():
    from flowfleet.core.errors import ConfigError
    from flowfleet.core.timegrid import step_count

    assert step_count(0.3, 0.1, "t_final") == 3  # decimal round-off absorbed
    assert step_count(2000.0, 0.5, "t_final") == 4000
    for bad in (0.25, 0.0, 0.04):
        with pytest.raises(ConfigError, match="positive integer multiple of simulation.dt"):
            step_count(bad, 0.1, "sample_dt")
