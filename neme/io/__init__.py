"""Reading and writing recordings and their labels.

Example:
    >>> from neme.io import read_recording, write_recording, LabelStore   # doctest: +SKIP
    >>> rec = read_recording("data/demo/recordings/s01_session1.mcap")     # doctest: +SKIP
    >>> LabelStore("data/demo/recordings/s01_session1.mcap").load().version  # doctest: +SKIP
    0

Modules: :mod:`neme.io.mcap` (ROS 2 MCAP files), :mod:`neme.io.labels` (the versioned label
sidecar), :mod:`neme.io.cdr` (the small CDR codec behind the MCAP fast paths). Every error these
modules raise on purpose is a :class:`NemeIOError`.
"""

from __future__ import annotations

from neme._lazy import lazy_exports
from neme.errors import NemeError
from neme.io.atomic import TargetExistsError


class NemeIOError(NemeError):
    """Base class of the errors raised when a file cannot be read or written as asked."""


class McapFormatError(NemeIOError, ValueError):
    """An MCAP file that is not what a NeME recording needs (empty, bad times, bad types)."""


class MissingJointsError(McapFormatError):
    """The JointState topic lacks some of the 21 upper-body joints (they are named)."""


class MissingTopicError(McapFormatError):
    """A required topic (currents, walking command) is absent; see ``fill_missing``."""


class RecordingExistsError(NemeIOError, TargetExistsError):
    """Refused to overwrite an existing recording (source recordings are never rewritten)."""


_LAZY = {
    "read_recording": "neme.io.mcap",
    "write_recording": "neme.io.mcap",
    "recording_info": "neme.io.mcap",
    "LabelStore": "neme.io.labels",
    "LabelState": "neme.io.labels",
    "LabelError": "neme.io.labels",
    "LabelConflictError": "neme.io.labels",
    "OverlapError": "neme.io.labels",
    "CorruptLabelsError": "neme.io.labels",
    "LabelMismatchError": "neme.io.labels",
    "labels_to_json": "neme.io.labels",
    "labels_to_csv": "neme.io.labels",
    "sidecar_path": "neme.io.labels",
}

__all__ = [
    "NemeIOError",
    "McapFormatError",
    "MissingJointsError",
    "MissingTopicError",
    "RecordingExistsError",
    *_LAZY,
]

__getattr__ = lazy_exports("neme.io", _LAZY)
