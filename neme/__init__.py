"""NeME: the Neural Meta Evaluator and its workbench for humanoid behaviour (ergoCub).

Example:
    >>> from neme import read_recording          # doctest: +SKIP
    >>> rec = read_recording("data/demo/recordings/s01_session1.mcap")  # doctest: +SKIP
    >>> rec.action.shape                          # doctest: +SKIP
    (3000, 24)
"""

from neme.behaviours import BEHAVIOURS, Behaviour, behaviour
from neme.recording import Channel, Recording, RecordingMeta, Segment

__all__ = [
    "BEHAVIOURS",
    "Behaviour",
    "behaviour",
    "Channel",
    "Recording",
    "RecordingMeta",
    "Segment",
    "read_recording",
    "write_recording",
]
__version__ = "0.1.0"


def __getattr__(name: str):
    # The MCAP readers import optional heavy modules; load them on first use.
    if name in ("read_recording", "write_recording"):
        from neme.io import mcap as _mcap

        return getattr(_mcap, name)
    raise AttributeError(name)
