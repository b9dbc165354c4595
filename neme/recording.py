"""The core records: a :class:`Recording` of typed channels on a time base, and :class:`Segment`.

Example:
    >>> import numpy as np
    >>> from neme.recording import Recording, Segment, JOINT_NAMES
    >>> t = np.arange(50) / 10.0
    >>> rec = Recording.from_arrays(t, joints=np.zeros((50, 21)), walking=np.zeros((50, 3)),
    ...                            currents=np.zeros((50, 8)), subject="s01")
    >>> rec.action.shape, rec.rate_hz
    ((50, 24), 10.0)
    >>> rec.with_segments([Segment(0.0, 2.0, "wave")]).frame_labels()[:3]
    array([0, 0, 0])

Channels follow DESIGN section 4: ``joints`` (21 upper-body joints, rad, in XBG order),
``walking`` (forward, lateral, yaw rate), ``currents`` (8 arm motor currents, A). Anything else
(leg joints, velocities, the human's skeleton) is an optional channel. Timestamps are seconds
(since the epoch for real logs; the synthetic world starts at a fixed epoch).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from datetime import datetime, timezone

import numpy as np

from neme.behaviours import NAMES, behaviour, behaviour_id
from neme.errors import NemeError
from neme.fields import check_fields

CANONICAL_RATE_HZ = 10.0

#: The joint groups of the upper body: neck and head, torso, and the seven joints of each arm
#: (prefixed ``l_`` / ``r_``), shoulder to wrist.
NECK_JOINT_NAMES: tuple[str, ...] = ("neck_pitch", "neck_roll", "neck_yaw", "camera_tilt")
TORSO_JOINT_NAMES: tuple[str, ...] = ("torso_pitch", "torso_roll", "torso_yaw")
ARM_JOINTS: tuple[str, ...] = (
    "shoulder_pitch",
    "shoulder_roll",
    "shoulder_yaw",
    "elbow",
    "wrist_roll",
    "wrist_pitch",
    "wrist_yaw",
)
LEFT_ARM_JOINT_NAMES: tuple[str, ...] = tuple(f"l_{j}" for j in ARM_JOINTS)
RIGHT_ARM_JOINT_NAMES: tuple[str, ...] = tuple(f"r_{j}" for j in ARM_JOINTS)
JOINT_NAMES: tuple[str, ...] = (
    *NECK_JOINT_NAMES,
    *TORSO_JOINT_NAMES,
    *LEFT_ARM_JOINT_NAMES,
    *RIGHT_ARM_JOINT_NAMES,
)
LEG_JOINT_NAMES: tuple[str, ...] = tuple(
    f"{side}_{j}"
    for side in ("l", "r")
    for j in ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll")
)
WALKING_NAMES: tuple[str, ...] = ("forward", "lateral", "yaw_rate")
#: The arm motors whose currents are logged: shoulder and elbow, left then right.
CURRENT_NAMES: tuple[str, ...] = tuple(f"{side}_{j}" for side in ("l", "r") for j in ARM_JOINTS[:4])
ACTION_NAMES: tuple[str, ...] = JOINT_NAMES + tuple(f"walking_{n}" for n in WALKING_NAMES)

REQUIRED_CHANNELS = ("joints", "walking", "currents")
_UNITS = {"joints": "rad", "walking": "m/s, m/s, rad/s", "currents": "A", "legs": "rad"}


class RecordingError(NemeError, ValueError):
    """A recording whose contents are inconsistent (shapes, times, names)."""


@dataclass(frozen=True)
class Segment:
    """A behaviour on ``[start_s, end_s)``, seconds on the recording's clock.

    ``source`` is ``"human"`` or ``"model"``; ``author`` who made it (a user or a checkpoint);
    ``created`` an ISO-8601 UTC time; ``confidence`` for model suggestions.
    """

    start_s: float
    end_s: float
    behaviour: str
    source: str = "human"
    author: str = ""
    created: str = ""
    confidence: float | None = None

    def __post_init__(self) -> None:
        behaviour(self.behaviour)  # raises on an unknown name
        if not (np.isfinite(self.start_s) and np.isfinite(self.end_s)):
            raise RecordingError(f"segment {self.behaviour!r} has a non-finite bound")
        if self.end_s <= self.start_s:
            raise RecordingError(
                f"segment {self.behaviour!r} ends ({self.end_s:.3f} s) at or before it starts "
                f"({self.start_s:.3f} s)"
            )
        if self.source not in ("human", "model"):
            raise RecordingError(f"segment source must be 'human' or 'model', not {self.source!r}")

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping) -> Segment:
        """Inverse of :meth:`to_dict`; unknown keys are refused with the valid ones listed."""
        check_fields(cls, d, RecordingError)
        return cls(**d)


def now_iso() -> str:
    """The current UTC time as ISO-8601 with seconds, e.g. ``2026-12-12T07:44:00Z``."""
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


@dataclass(frozen=True)
class Channel:
    """A (T, D) array of samples with its column names and unit."""

    name: str
    names: tuple[str, ...]
    data: np.ndarray
    unit: str = ""

    def __post_init__(self) -> None:
        if self.data.ndim != 2 or self.data.shape[1] != len(self.names):
            raise RecordingError(
                f"channel {self.name!r}: data of shape {self.data.shape} does not match its "
                f"{len(self.names)} column names"
            )

    def column(self, name: str) -> np.ndarray:
        try:
            return self.data[:, self.names.index(name)]
        except ValueError:
            raise RecordingError(f"channel {self.name!r} has no column {name!r}") from None


@dataclass(frozen=True)
class RecordingMeta:
    """Who and what a recording is: its id, robot, subject, where it came from."""

    id: str = ""
    robot: str = "ergoCubSN001"
    subject: str = ""
    source: str = ""
    extra: Mapping[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class Recording:
    """Typed channels on a common time base, plus ground-truth segments if the source has them."""

    timestamps: np.ndarray
    channels: Mapping[str, Channel]
    meta: RecordingMeta = RecordingMeta()
    segments: tuple[Segment, ...] = ()

    def __post_init__(self) -> None:
        t = np.asarray(self.timestamps, dtype=np.float64)
        object.__setattr__(self, "timestamps", t)
        if t.ndim != 1 or len(t) == 0:
            raise RecordingError(
                f"recording {self.meta.id!r}: timestamps must be a non-empty 1-D array"
            )
        if len(t) > 1 and not np.all(np.diff(t) > 0):
            bad = int(np.argmax(np.diff(t) <= 0))
            raise RecordingError(
                f"recording {self.meta.id!r}: timestamps must increase strictly "
                f"(frame {bad + 1} at {t[bad + 1]:.6f} s follows {t[bad]:.6f} s)"
            )
        for name, ch in self.channels.items():
            if len(ch.data) != len(t):
                raise RecordingError(
                    f"recording {self.meta.id!r}: channel {name!r} has {len(ch.data)} samples "
                    f"for {len(t)} timestamps"
                )
        missing = [c for c in REQUIRED_CHANNELS if c not in self.channels]
        if missing:
            raise RecordingError(f"recording {self.meta.id!r} lacks channel(s) {missing}")

    # construction -------------------------------------------------------------------------
    @classmethod
    def from_arrays(
        cls,
        timestamps: np.ndarray,
        *,
        joints: np.ndarray,
        walking: np.ndarray,
        currents: np.ndarray,
        extra: Mapping[str, Channel] | None = None,
        segments: Iterable[Segment] = (),
        id: str = "",
        subject: str = "",
        robot: str = "ergoCubSN001",
        source: str = "",
    ) -> Recording:
        """Build a recording from the three required arrays (T x 21, T x 3, T x 8)."""
        chans = {
            "joints": Channel("joints", JOINT_NAMES, np.asarray(joints, float), "rad"),
            "walking": Channel(
                "walking", WALKING_NAMES, np.asarray(walking, float), _UNITS["walking"]
            ),
            "currents": Channel("currents", CURRENT_NAMES, np.asarray(currents, float), "A"),
        }
        chans.update(extra or {})
        return cls(
            np.asarray(timestamps, float),
            chans,
            RecordingMeta(id=id, robot=robot, subject=subject, source=source),
            tuple(segments),
        )

    def with_segments(self, segments: Iterable[Segment]) -> Recording:
        return dataclasses.replace(self, segments=tuple(sorted(segments, key=lambda s: s.start_s)))

    # views --------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.timestamps)

    @property
    def joints(self) -> np.ndarray:
        return self.channels["joints"].data

    @property
    def walking(self) -> np.ndarray:
        return self.channels["walking"].data

    @property
    def currents(self) -> np.ndarray:
        return self.channels["currents"].data

    @property
    def action(self) -> np.ndarray:
        """The 24-dim action a_t: 21 joints then the 3 walking commands (T x 24)."""
        return np.concatenate([self.joints, self.walking], axis=1)

    @property
    def time(self) -> np.ndarray:
        """Seconds since the first frame."""
        return self.timestamps - self.timestamps[0]

    @property
    def duration_s(self) -> float:
        return float(self.timestamps[-1] - self.timestamps[0]) if len(self) > 1 else 0.0

    @property
    def rate_hz(self) -> float:
        """The median frame rate, rounded to 1 mHz (absolute epoch times carry ~1e-7 s of float noise)."""
        if len(self) < 2:
            return float("nan")
        return float(np.round(1.0 / np.median(np.diff(self.timestamps)), 3))

    def features(self, names: Iterable[str]) -> np.ndarray:
        """Columns by qualified name ``channel.column`` or action name (e.g. ``walking_forward``).

        >>> # rec.features(["joints.neck_yaw", "walking.forward"])
        """
        cols = []
        for n in names:
            if n in ACTION_NAMES:
                cols.append(self.action[:, ACTION_NAMES.index(n)])
                continue
            ch, _, col = n.partition(".")
            if ch not in self.channels:
                raise RecordingError(
                    f"recording {self.meta.id!r} has no channel {ch!r} (feature {n!r})"
                )
            cols.append(self.channels[ch].column(col))
        return np.stack(cols, axis=1)

    def frame_labels(self, segments: Iterable[Segment] | None = None) -> np.ndarray:
        """Per-frame class ids from segments (ground truth by default); -1 where unlabelled.

        A frame at time t belongs to the segment with ``start_s <= t < end_s``.
        """
        return frame_labels(self.timestamps, self.segments if segments is None else segments)

    def slice(self, start: int, stop: int) -> Recording:
        """Frames ``[start, stop)`` with the segments clipped to them."""
        t = self.timestamps[start:stop]
        chans = {
            k: dataclasses.replace(c, data=c.data[start:stop]) for k, c in self.channels.items()
        }
        lo, hi = t[0], t[-1] + (1.0 / self.rate_hz if len(self) > 1 else 0.0)
        segs = [
            dataclasses.replace(s, start_s=max(s.start_s, lo), end_s=min(s.end_s, hi))
            for s in self.segments
            if s.end_s > lo and s.start_s < hi
        ]
        return Recording(t, chans, self.meta, tuple(segs))


def first_overlap(segments: Iterable[Segment]) -> tuple[Segment, Segment] | None:
    """The first two segments (by start) that overlap, or None; touching ends do not overlap.

    >>> first_overlap([Segment(0, 2, "wave"), Segment(1, 3, "shake")])[1].behaviour
    'shake'
    """
    segs = sorted(segments, key=lambda s: (s.start_s, s.end_s))
    for a, b in zip(segs, segs[1:]):
        if b.start_s < a.end_s - 1e-9:
            return a, b
    return None


def frame_labels(timestamps: np.ndarray, segments: Iterable[Segment]) -> np.ndarray:
    """Class id per timestamp (``start_s <= t < end_s``), -1 where no segment covers it."""
    t = np.asarray(timestamps, float)
    out = np.full(len(t), -1, dtype=np.int64)
    for s in segments:
        lo, hi = np.searchsorted(t, [s.start_s, s.end_s], side="left")
        out[lo:hi] = behaviour_id(s.behaviour)
    return out


def segments_from_labels(
    timestamps: np.ndarray,
    labels: np.ndarray,
    *,
    source: str = "human",
    author: str = "",
    created: str = "",
    confidence: np.ndarray | None = None,
) -> list[Segment]:
    """Run-length segments from per-frame class ids (-1 = unlabelled, no segment).

    A run of frames i..j becomes ``[t_i, t_{j+1})`` (the last run ends one median frame
    period after the last timestamp).
    """
    t = np.asarray(timestamps, float)
    lab = np.asarray(labels)
    if len(t) == 0:
        return []
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.1
    edges = np.flatnonzero(np.diff(lab) != 0) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [len(lab)]])
    out = []
    for a, b in zip(starts, stops):
        if lab[a] < 0:
            continue
        end = t[b] if b < len(t) else t[-1] + dt
        conf = float(np.mean(confidence[a:b])) if confidence is not None else None
        out.append(
            Segment(float(t[a]), float(end), NAMES[int(lab[a])], source, author, created, conf)
        )
    return out


class RecordingTooLargeError(RecordingError):
    """A recording whose resampling would need more memory than allowed (the numbers given)."""


#: Memory a resampled recording may take (MiB) unless ``max_mb`` or ``NEME_MAX_READ_MB`` says
#: otherwise: a 3-hour recording at 10 Hz takes about 100 MiB.
MAX_READ_MB = 2048


def _limit_mb(max_mb: float | None) -> float:
    if max_mb is not None:
        return float(max_mb)
    env = os.environ.get("NEME_MAX_READ_MB", "")
    try:
        return float(env) if env.strip() else float(MAX_READ_MB)
    except ValueError:
        raise RecordingError(f"NEME_MAX_READ_MB={env!r} is not a number of MiB") from None


def check_resample_size(rec: Recording, rate_hz: float, max_mb: float | None = None) -> int:
    """The number of frames resampling ``rec`` at ``rate_hz`` makes; raises
    :class:`RecordingTooLargeError` (with the span, the longest gap and the memory) when they
    would take more than ``max_mb`` MiB (default :data:`MAX_READ_MB` or ``NEME_MAX_READ_MB``)."""
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise RecordingError(f"resampling rate must be a positive number of Hz, got {rate_hz}")
    t = rec.timestamps
    span = float(t[-1] - t[0]) if len(t) else 0.0
    frames = int(np.floor(span * rate_hz + 1e-9)) + 1
    columns = sum(ch.data.shape[1] for ch in rec.channels.values()) + 1
    need = frames * columns * 8 / 2**20
    limit = _limit_mb(max_mb)
    if need > limit:
        gaps = np.diff(t)
        k = int(np.argmax(gaps)) if len(gaps) else 0
        gap = float(gaps[k]) if len(gaps) else 0.0
        raise RecordingTooLargeError(
            f"resampling at {rate_hz:g} Hz would make {frames:,} frames x {columns} values = "
            f"{need / 1024:.1f} GiB, more than the {limit:,.0f} MiB allowed: the recording spans "
            f"{_duration(span)} over {len(t):,} samples, its longest gap is {_duration(gap)} "
            f"(between samples {k} and {k + 1}, at {t[k] - t[0]:.3f} s from its start); "
            "cut the recording, or allow more with max_mb= or NEME_MAX_READ_MB"
        )
    return frames


def _duration(seconds: float) -> str:
    for unit, size in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= size:
            return f"{seconds / size:.1f} {unit}"
    return f"{seconds:.3f} s"


def resample(
    rec: Recording,
    rate_hz: float = CANONICAL_RATE_HZ,
    hold: Iterable[str] = ("walking",),
    max_mb: float | None = None,
) -> Recording:
    """Resample every channel onto a uniform grid ``t0 + k / rate_hz`` within the recording.

    Continuous channels (joints, currents, skeletons...) are linearly interpolated; channels in
    ``hold`` (commands: the walking command) take the last sample at or before each grid time
    (zero-order hold), since a command holds until the next one. Currents are expected to be
    low-passed below the new Nyquist rate already (the logger's 3 Hz filter), so no further
    anti-aliasing is applied. Segments are kept as they are (they are in seconds).

    Raises:
        RecordingTooLargeError: the grid would take more than ``max_mb`` MiB
            (:func:`check_resample_size`), e.g. a recording with a gap of a year in it.
    """
    t = rec.timestamps
    n = check_resample_size(rec, rate_hz, max_mb)
    grid = t[0] + np.arange(n) / rate_hz
    hold = set(hold)
    idx = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, len(t) - 1)
    chans = {}
    for name, ch in rec.channels.items():
        if name in hold:
            data = ch.data[idx]
        else:
            data = _interp_columns(t, ch.data, grid)
        chans[name] = dataclasses.replace(ch, data=data)
    return Recording(grid, chans, rec.meta, rec.segments)


def _interp_columns(t: np.ndarray, data: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Linear interpolation of each column of ``data`` (vectorised over columns)."""
    i = (
        np.clip(np.searchsorted(t, grid, side="right") - 1, 0, len(t) - 2)
        if len(t) > 1
        else np.zeros(len(grid), int)
    )
    if len(t) == 1:
        return np.repeat(data[:1], len(grid), axis=0)
    w = ((grid - t[i]) / (t[i + 1] - t[i]))[:, None]
    return data[i] * (1.0 - w) + data[i + 1] * w
