"""The ground station: command line, operator console, vehicle link and simulated vehicle."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("uavgcs")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"
