"""Error types of the drillstring core: each message names the bad value."""


class DrillstringError(Exception):
    """Base class: a user-facing error with a one-line message."""


class ParameterError(DrillstringError, ValueError):
    """A model, controller or run parameter has a bad name, type or value."""


class ConfigError(DrillstringError):
    """A case or parameter file cannot be found, read or understood."""
