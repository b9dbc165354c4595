"""The root of NeME's own errors: a problem the user can fix, told in one line.

Every error that the library raises on purpose (a file that is not what it should be, a
configuration that cannot work, a name that is not there) derives from :class:`NemeError`,
keeping the built-in base that callers may catch (``ValueError``, ``LookupError``,
``FileExistsError``...). The ``neme`` command prints a ``NemeError`` as one line and exits with
code 2; anything else is a bug and shows its traceback (``neme --debug`` shows it for both).
``robot_model`` stands alone and has its own root, :class:`robot_model.RobotModelError`, which
the command treats the same way.

Example:
    >>> from neme.errors import NemeError
    >>> from neme.recording import RecordingError
    >>> issubclass(RecordingError, NemeError), issubclass(RecordingError, ValueError)
    (True, True)
"""

from __future__ import annotations

__all__ = ["ConfigError", "NemeError"]


class NemeError(Exception):
    """Base class of every error NeME raises on purpose; its message says what, where, and what to do."""


class ConfigError(NemeError, ValueError):
    """A setting or argument that cannot work (out of range, unknown name); the message names it."""
