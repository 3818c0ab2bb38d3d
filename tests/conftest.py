"""Test-session set-up shared by all test files."""

from __future__ import annotations

import signal


def pytest_configure(config) -> None:  # noqa: ARG001
    """Give SIGINT back its Python handler when the test run started with it ignored.

    A shell starts a background job (``cmd &`` without job control) with SIGINT ignored
    (POSIX), and an ignored signal stays ignored across exec: the ``flowfleet`` processes
    the interrupt tests spawn and send Ctrl-C (SIGINT) would ignore it too. With a
    handler installed here, each child starts with SIGINT at its default and Python's
    own handler, as from a terminal.
    """
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
