"""One exception hierarchy for semvo; the CLI catches `SemvoError` and prints its message.

Every message names the file (and line, where there is one) and the problem, so a user can fix
the input without reading a traceback.
"""


class SemvoError(Exception):
    """Base class of every error semvo reports to a user."""


class CalibrationError(SemvoError):
    """A calibration file is missing, unreadable or describes no usable camera."""


class SequenceError(SemvoError):
    """A sequence folder (images, times, ground truth, labels, meta) is malformed."""


def describe_error(error: BaseException) -> str:
    """One line for a user: a SemvoError's message, an OSError as 'FILE: reason'."""
    if isinstance(error, OSError) and not isinstance(error, SemvoError):
        reason = error.strerror or str(error)
        return f"{error.filename}: {reason}" if error.filename else reason
    return str(error)
