"""The progress of a bench run, written beside each policy's bench log for anyone to read.

Example:
    >>> import tempfile
    >>> from pathlib import Path
    >>> folder = Path(tempfile.mkdtemp())
    >>> write_status(folder / "xbg", BenchStatus("xbg", "running", done=5, total=12))
    >>> write_status(folder / "xbg_rgb", BenchStatus("xbg_rgb", "waiting", total=12))
    >>> describe([read_status(folder / "xbg"), read_status(folder / "xbg_rgb")])
    'bench: xbg 5/12 checkpoints, xbg_rgb waiting'

A policy's status is ``policies/<name>/bench/status.json`` (:data:`STATUS`), rewritten
atomically (a reader never sees half a file) whenever its state changes and after each
checkpoint whose trials are in the log. Its ``state`` is ``waiting`` (queued behind another
policy), ``running``, ``done``, ``failed`` (``error`` says why) or ``stopped`` (interrupted;
a new run resumes it). The trial log itself stays
the record of what was measured; the status only says how far a run has come.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass, fields
from pathlib import Path

__all__ = ["STATES", "STATUS", "BenchStatus", "describe", "read_status", "write_status"]

#: Where a policy's bench status goes, in its folder.
STATUS = Path("bench") / "status.json"
STATES = ("waiting", "running", "done", "failed", "stopped")


@dataclass(frozen=True)
class BenchStatus:
    """How far the bench of one policy has come: ``done`` of ``total`` checkpoints benched
    (``checkpoint``: the last one), ``trials`` per checkpoint, ``updated`` (Unix seconds)."""

    policy: str
    state: str
    done: int = 0
    total: int = 0
    checkpoint: str = ""
    trials: int = 0
    error: str = ""
    updated: float = 0.0

    def describe(self, stale: bool = False) -> str:
        """``xbg 5/12 checkpoints``, ``xbg_rgb waiting``, ``xbg done (12 checkpoints)`` ...;
        ``stale``: no run is going on, so ``running`` and ``waiting`` mean stopped."""
        if stale and self.state == "waiting":
            return f"{self.policy} not benched"
        if self.state == "stopped" or (self.state == "running" and stale):
            return f"{self.policy} stopped at {self.done}/{self.total} checkpoints"
        if self.state == "running":
            return f"{self.policy} {self.done}/{self.total} checkpoints"
        if self.state == "done":
            return f"{self.policy} done ({self.total} checkpoint{'s' * (self.total != 1)})"
        if self.state == "failed":
            return f"{self.policy} failed after {self.done}/{self.total} ({self.error})"
        return f"{self.policy} {self.state}"


def write_status(policy_dir: str | Path, status: BenchStatus) -> None:
    """Write ``status`` to ``<policy_dir>/bench/status.json`` atomically (``updated``: now)."""
    from neme.io.atomic import atomic_file

    path = Path(policy_dir) / STATUS
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {**asdict(status), "updated": time.time()}
    with atomic_file(path, "w") as f:
        f.write(json.dumps(doc, indent=1) + "\n")


def read_status(policy_dir: str | Path) -> BenchStatus | None:
    """The status in ``<policy_dir>/bench/status.json``; None when there is none or it cannot
    be read (a run that never started, or a file that is not a status)."""
    try:
        doc = json.loads((Path(policy_dir) / STATUS).read_text(encoding="utf-8"))
        known = {f.name for f in fields(BenchStatus)}
        status = BenchStatus(**{k: v for k, v in doc.items() if k in known})
    except (OSError, ValueError, TypeError):
        return None
    return status if status.state in STATES else None


def describe(statuses: Iterable[BenchStatus | None], stale: bool = False) -> str:
    """One line for a page or a log: ``bench: xbg 5/12 checkpoints, xbg_rgb waiting`` (empty
    when no policy has a status); ``stale``: see :meth:`BenchStatus.describe`."""
    parts = [s.describe(stale) for s in statuses if s is not None]
    return "bench: " + ", ".join(parts) if parts else ""
