"""Error types of the drillstring core: each message names the bad value."""


class DrillstringError(Exception):
    """Base class: a user-facing error with a one-line message."""


class ParameterError(DrillstringError, ValueError):
    """A model, controller or run parameter has a bad name, type or value.

    Raised by :func:`drillstring_sim.core.validation.invalid` it also says which
    parameters are at fault (``names``, the one whose value is shown first)
    and what is wrong (``problem``, the message without "parameter NAME=VALUE:
    "), so a caller can name where the value came from (``--set J_r=-1:
    must be > 0 ...``) instead of the parameter.
    """

    def __init__(self, message: str, *, names: tuple[str, ...] = (), problem: str | None = None):
        super().__init__(message)
        self.names = names
        self.problem = problem


class ConfigError(DrillstringError):
    """A case or parameter file cannot be found, read or understood."""
