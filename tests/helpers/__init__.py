"""Helpers shared by the tests (``from tests.helpers.scenarios import short``) and the
repository's folders, wherever a test file sits under ``tests/``."""

from __future__ import annotations

from pathlib import Path

#: The repository's root (the folder holding ``src``, ``docs``, ``README.md``).
REPO = Path(__file__).resolve().parents[2]
#: The source tree, put on ``PYTHONPATH`` of the ``flowfleet`` processes the tests start.
SRC = REPO / "src"
