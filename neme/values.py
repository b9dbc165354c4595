"""Plausible values: NaN, infinities and impossible magnitudes in a recording, found per channel.

Example:
    >>> import numpy as np
    >>> from neme.recording import Recording
    >>> from neme.values import check_values, describe
    >>> q = np.zeros((50, 21)); q[10:13, 3] = np.nan; q[40, 0] = 1e308
    >>> rec = Recording.from_arrays(np.arange(50) / 10, joints=q, walking=np.zeros((50, 3)),
    ...                             currents=np.zeros((50, 8)))
    >>> print(describe(check_values(rec)))
    joints.neck_pitch: 1 frame beyond ±12.6 rad (frame 40: 1e+308); joints.camera_tilt: 3 frames NaN (frames 10-12)

Readers refuse such a recording by default (:func:`enforce` with ``on_bad="refuse"``:
:class:`BadValuesError` saying which channels, columns and frames); ``on_bad="report"`` keeps
it and lists the problems in ``meta.extra["bad_values"]`` (channel, column, kind, frame count,
first frames), for a user who wants to see the rest of a damaged recording.

**Limits** (:data:`LIMITS`, by channel; anything else: :data:`DEFAULT_LIMIT`) are far beyond
what a robot or a person can do, so that only damage trips them: joint angles within two
turns, joint velocities 100 rad/s, motor currents 100 A, walking commands 10 m/s or rad/s,
skeleton and pose coordinates 1 km.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from neme.recording import Recording, RecordingError

#: |value| limits per channel (units as the channel's).
LIMITS: dict[str, tuple[float, str]] = {
    "joints": (4 * math.pi, "rad"),
    "legs": (4 * math.pi, "rad"),
    "joint_velocities": (100.0, "rad/s"),
    "currents": (100.0, "A"),
    "walking": (10.0, "m/s or rad/s"),
    "human": (1000.0, "m"),
}
DEFAULT_LIMIT = (1e9, "")
ON_BAD = ("refuse", "report")
_SHOWN = 3  # runs of frames named per problem


class BadValuesError(RecordingError):
    """A recording with NaN, infinite or implausible values (each channel, column and frames)."""


@dataclass(frozen=True)
class ValueProblem:
    """Frames of one column with a value that cannot be right."""

    channel: str
    column: str
    kind: str  # "NaN", "infinite" or "beyond ±<limit> <unit>"
    frames: np.ndarray
    example: float

    def to_dict(self) -> dict:
        return {"channel": self.channel, "column": self.column, "kind": self.kind,
                "frames": int(len(self.frames)), "first": self.frames[:10].tolist()}  # fmt: skip


def check_values(rec: Recording) -> list[ValueProblem]:
    """Every (channel, column, kind) with bad values, channels in the recording's order."""
    out = []
    for name, ch in rec.channels.items():
        data = np.asarray(ch.data)
        if not np.issubdtype(data.dtype, np.number):
            continue
        data = data.astype(float, copy=False)
        limit, unit = LIMITS.get(name, DEFAULT_LIMIT)
        finite = np.isfinite(data)
        beyond = finite & (np.abs(np.where(finite, data, 0.0)) > limit)
        if finite.all() and not beyond.any():
            continue
        for j in np.flatnonzero(~finite.all(axis=0) | beyond.any(axis=0)):
            col = data[:, j]
            for kind, mask in (("NaN", np.isnan(col)), ("infinite", np.isinf(col)),
                               (f"beyond ±{limit:.3g} {unit}".rstrip(), beyond[:, j])):  # fmt: skip
                frames = np.flatnonzero(mask)
                if len(frames):
                    out.append(ValueProblem(name, ch.names[j], kind, frames, float(col[frames[0]])))
    return out


def _runs(frames: np.ndarray) -> str:
    cuts = np.flatnonzero(np.diff(frames) != 1) + 1
    runs = [(int(r[0]), int(r[-1])) for r in np.split(frames, cuts)]
    text = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in runs[:_SHOWN])
    return text + (f" and {len(runs) - _SHOWN} more runs" if len(runs) > _SHOWN else "")


def describe(problems: list[ValueProblem]) -> str:
    """One line for people: each problem with its frames."""
    parts = []
    for p in problems:
        n = len(p.frames)
        where = f"frame{'s' if n > 1 else ''} {_runs(p.frames)}"
        if p.kind.startswith("beyond") and n == 1:
            where += f": {p.example:.3g}"
        parts.append(f"{p.channel}.{p.column}: {n} frame{'s' if n > 1 else ''} {p.kind} ({where})")
    return "; ".join(parts)


def enforce(rec: Recording, on_bad: str = "refuse", source: str = "") -> Recording:
    """``rec`` if its values are plausible; else raise (``refuse``) or note them (``report``).

    ``source`` (a file) starts the error message."""
    if on_bad not in ON_BAD:
        raise RecordingError(f"on_bad must be one of {', '.join(ON_BAD)}, not {on_bad!r}")
    problems = check_values(rec)
    if not problems:
        return rec
    if on_bad == "refuse":
        head = f"{source}: " if source else ""
        raise BadValuesError(
            f"{head}values that cannot be right: {describe(problems)} (read it anyway with "
            "on_bad='report', or --on-bad report)"
        )
    extra = dict(rec.meta.extra)
    extra["bad_values"] = [p.to_dict() for p in problems]
    return dataclasses.replace(rec, meta=dataclasses.replace(rec.meta, extra=extra))
