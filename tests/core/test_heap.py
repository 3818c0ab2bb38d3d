"""The allocator setting is made by the commands that simulate, not at import."""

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
