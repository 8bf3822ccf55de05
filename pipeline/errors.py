"""Errors that carry a message meant for the operator, not a traceback."""


class GcsError(Exception):
    """Base of every error the command line reports as one clear line (exit code 2)."""


class ConfigError(GcsError, ValueError):
    """A parameter, scenario or configuration value is out of range or unknown."""


class SourceError(GcsError):
    """A frame source (file, recording, sequence) cannot be read as asked."""


class VehicleError(GcsError):
    """The vehicle link failed or the vehicle refused a command."""
