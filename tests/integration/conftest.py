"""Every test under tests/integration/ carries the ``integration`` marker."""

from __future__ import annotations

from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


def pytest_collection_modifyitems(config, items) -> None:  # noqa: ARG001
    """Mark the tests collected from this folder (the hook sees every item of the session)."""
    for item in items:
        if HERE in Path(item.path).resolve().parents:
            item.add_marker(pytest.mark.integration)
