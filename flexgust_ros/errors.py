"""Named exceptions of flexgust_ros.

Every failure that a user can cause or meet raises one of these, with the numbers that explain it
in the message.  The CLI turns any :class:`FlexgustError` into one line on stderr and exit status 2.
"""


class FlexgustError(Exception):
    """Base class of every error raised on purpose by flexgust_ros."""


class ConfigError(FlexgustError, ValueError):
    """A configuration file or value is wrong: names the key, the value and what was expected."""


class InputError(FlexgustError, ValueError):
    """A run-time argument is out of range or of the wrong kind (step size, gust model, ...)."""


class TrimError(FlexgustError, RuntimeError):
    """Trim did not converge or cannot exist; carries the residual history.

    Attributes
    ----------
    residual_history : tuple of float
        [-] scaled residual norm after each Newton iteration.
    """

    def __init__(self, message, residual_history=()):
        super().__init__(message)
        self.residual_history = tuple(float(r) for r in residual_history)


class UnstableTrimError(FlexgustError, RuntimeError):
    """A frequency-domain analysis was asked for at a trim with an eigenvalue in the right half-plane."""
