"""The ``flowfleet`` command line: one sub-command per job, each a thin wiring of the layers
below."""

from flowfleet.cli.main import main

__all__ = ["main"]
