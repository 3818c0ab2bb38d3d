"""flowfleet: cooperative control of autonomous vehicles in spatiotemporal flowfields.

The package follows the structure of the dissertation it implements:
vehicle kinematics (ch. 2), flowfields, decentralized steering laws and their
feasibility conditions (ch. 3), a vectorized simulator, metrics, scenarios and
plots. Equation numbers such as ``(3.25)`` in docstrings refer to that text.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("flowfleet")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
