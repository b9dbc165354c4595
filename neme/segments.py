"""Segment editing: pure operations on a recording's behaviour segments (annotation's library side).

Example:
    >>> import numpy as np
    >>> from neme import segments as sg
    >>> t = np.arange(100) / 10.0                       # a 10 s recording at 10 Hz
    >>> segs = sg.add((), 1.02, 3.0, "wave", author="ana", timestamps=t)   # snapped to 1.0
    >>> segs = sg.add(segs, 7.0, 5.0, "pick", author="ana", timestamps=t)  # either order
    >>> [(s.start_s, s.end_s, s.behaviour) for s in segs]
    [(1.0, 3.0, 'wave'), (5.0, 7.0, 'pick')]
    >>> segs = sg.split(segs, 0, 2.0, author="bob")
    >>> len(segs), sg.coverage(segs, t)
    (3, 0.4)
    >>> segs = sg.merge(segs, 0, 1, author="bob")
    >>> [(s.start_s, s.end_s) for s in segs]
    [(1.0, 3.0), (5.0, 7.0)]
    >>> try:
    ...     sg.add(segs, 2.5, 4.0, "shake", author="ana")
    ... except sg.SegmentEditError as e:
    ...     print(str(e).split(" (")[0])
    new shake [2.5, 4.0) s overlaps wave [1.0, 3.0) s

Every operation takes a sequence of :class:`~neme.recording.Segment` and returns a **new
tuple sorted by start**; the input is never changed. Indices name segments by their position in
the sequence passed in (a sorted tuple, as every operation returns, is what an editor holds).
A refused edit raises :class:`SegmentEditError` saying which segment and which times; no
operation ever returns overlapping segments (touching ends do not overlap).

Times are seconds on the recording's clock (``Recording.timestamps``). The frames of a
recording are its timestamps; a segment ``[start_s, end_s)`` labels the frames it contains, and
its end may lie one frame period after the last timestamp (the end of the last frame). Where an
operation takes ``timestamps``, its times are snapped to those frame boundaries. Error messages
print times as ``t - origin`` (``origin`` defaults to the first timestamp when ``timestamps`` is
given, else 0), so they read as the timeline shows them.

Provenance: every segment an operation creates or changes gets the editor as ``author`` and
``created = now_iso()``. A human editing a model segment (resize, split, merge, relabel) makes it
``source="human"`` (its confidence is dropped): the human now vouches for it. Suggestions taken
with :func:`accept` stay ``source="model"`` with their confidence.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence

import numpy as np

from neme.behaviours import UnknownBehaviourError, behaviour, behaviour_id
from neme.errors import NemeError
from neme.recording import (
    CANONICAL_RATE_HZ,
    Segment,
    first_overlap,
    frame_labels,
    now_iso,
    segments_from_labels,
)

#: Tolerance (s) for comparing segment bounds (the same as :func:`neme.recording.first_overlap`).
EPS = 1e-9

State = tuple[Segment, ...]


class SegmentEditError(NemeError, ValueError):
    """A segment edit that cannot be made; the message says which segment and which times."""


# helpers ------------------------------------------------------------------------------------
def _num(x: float) -> str:
    """A time for messages: 3 decimals, trailing zeros dropped but one kept (12.3, 15.0)."""
    s = f"{x:.3f}".rstrip("0")
    return s + "0" if s.endswith(".") else s


def _origin(origin: float | None, timestamps: np.ndarray | None) -> float:
    if origin is not None:
        return float(origin)
    if timestamps is not None and len(timestamps):
        return float(np.asarray(timestamps, float)[0])
    return 0.0


def _span(a: float, b: float, origin: float) -> str:
    return f"[{_num(a - origin)}, {_num(b - origin)}) s"


def _describe(s: Segment, origin: float) -> str:
    return f"{s.behaviour} {_span(s.start_s, s.end_s, origin)}"


def _sorted(segments: Iterable[Segment]) -> State:
    return tuple(sorted(segments, key=lambda s: (s.start_s, s.end_s)))


def _time(t: float, what: str) -> float:
    try:
        v = float(t)
    except (TypeError, ValueError):
        raise SegmentEditError(f"{what} must be a number of seconds, not {t!r}") from None
    if not math.isfinite(v):
        raise SegmentEditError(f"{what} must be a finite number of seconds, not {v}")
    return v


def _author(author: str) -> str:
    if not isinstance(author, str) or not author.strip():
        raise SegmentEditError(f"an author is needed for every edit (who made it), got {author!r}")
    return author


def _behaviour(name: str) -> str:
    try:
        return behaviour(name).name
    except UnknownBehaviourError as e:
        raise SegmentEditError(str(e)) from None


def _at(segments: Sequence[Segment], index: int) -> Segment:
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
        raise SegmentEditError(f"a segment index must be an int, not {index!r}")
    n = len(segments)
    if not 0 <= index < n:
        have = f"there are {n} (0..{n - 1})" if n else "there are none"
        raise SegmentEditError(f"no segment {index}: {have}")
    return segments[int(index)]


def _overlapping(
    segments: Sequence[Segment], start: float, end: float, skip: Iterable[int] = ()
) -> int | None:
    """The index of the first segment (by start) overlapping ``[start, end)``, or None."""
    skip = set(skip)
    hits = [
        i
        for i, s in enumerate(segments)
        if i not in skip and s.start_s < end - EPS and start < s.end_s - EPS
    ]
    return min(hits, key=lambda i: segments[i].start_s) if hits else None


def _human(seg: Segment, author: str, **changes) -> Segment:
    """``seg`` changed by a human: source human, the editor as author, created now."""
    return dataclasses.replace(
        seg, **changes, source="human", author=author, created=now_iso(), confidence=None
    )


def _bounds(start_s: float, end_s: float, timestamps: np.ndarray | None) -> tuple[float, float]:
    a, b = sorted((_time(start_s, "start_s"), _time(end_s, "end_s")))
    if timestamps is not None:
        a, b = snap(a, timestamps), snap(b, timestamps)
    return a, b


def _refuse_empty(a: float, b: float, what: str, snapped: bool, origin: float) -> None:
    if b - a <= EPS:
        how = " after snapping to frames" if snapped else ""
        raise SegmentEditError(
            f"{what} {_span(a, b, origin)} is empty{how}; it must cover at least one frame"
        )


# frames -------------------------------------------------------------------------------------
def frame_period(timestamps: np.ndarray) -> float:
    """The median frame period of ``timestamps`` (the canonical 0.1 s for a single frame).

    >>> frame_period(np.arange(5) / 10.0)
    0.1
    """
    t = _timestamps(timestamps)
    return float(np.median(np.diff(t))) if len(t) > 1 else 1.0 / CANONICAL_RATE_HZ


def frame_edges(timestamps: np.ndarray) -> np.ndarray:
    """The times a segment bound may take: every timestamp, then the end of the last frame.

    >>> frame_edges(np.arange(3) / 10.0).tolist()
    [0.0, 0.1, 0.2, 0.30000000000000004]
    """
    t = _timestamps(timestamps)
    return np.append(t, t[-1] + frame_period(t))


def _timestamps(timestamps: np.ndarray) -> np.ndarray:
    t = np.asarray(timestamps, dtype=np.float64)
    if t.ndim != 1 or len(t) == 0:
        raise SegmentEditError(
            f"timestamps must be a non-empty 1-D array of frame times, got shape {t.shape}"
        )
    return t


def snap(t: float, timestamps: np.ndarray) -> float:
    """The frame boundary nearest to ``t`` (times before the first or after the last frame are
    clamped to the recording); ties go to the earlier boundary.

    >>> snap(1.26, np.arange(100) / 10.0)
    1.3
    >>> snap(42.0, np.arange(100) / 10.0)      # the end of the last frame
    10.0
    """
    v = _time(t, "time")
    edges = frame_edges(timestamps)
    return float(edges[int(np.argmin(np.abs(edges - v)))])


# edits --------------------------------------------------------------------------------------
def add(
    segments: Sequence[Segment],
    start_s: float,
    end_s: float,
    behaviour: str,
    *,
    author: str,
    source: str = "human",
    confidence: float | None = None,
    timestamps: np.ndarray | None = None,
    origin: float | None = None,
) -> State:
    """``segments`` plus a new segment ``[start_s, end_s)`` (the two times in either order).

    >>> add((), 3.0, 1.0, "wave", author="ana")[0].start_s
    1.0

    Args:
        segments: the current segments.
        start_s, end_s: the bounds, seconds on the recording's clock.
        behaviour: a behaviour name (:mod:`neme.behaviours`).
        author: who makes it (a person, or a checkpoint for ``source="model"``).
        source: ``"human"`` or ``"model"``.
        confidence: kept for model segments only.
        timestamps: the recording's frame times: snap both bounds to frames.
        origin: times in messages are printed relative to it.

    Raises:
        SegmentEditError: empty after snapping, unknown behaviour, or an overlap (naming the
            segment it overlaps).
    """
    o = _origin(origin, timestamps)
    author = _author(author)
    name = _behaviour(behaviour)
    if source not in ("human", "model"):
        raise SegmentEditError(f"segment source must be 'human' or 'model', not {source!r}")
    a, b = _bounds(start_s, end_s, timestamps)
    _refuse_empty(a, b, f"new {name}", timestamps is not None, o)
    j = _overlapping(segments, a, b)
    if j is not None:
        raise SegmentEditError(
            f"new {name} {_span(a, b, o)} overlaps {_describe(segments[j], o)} (segment {j}); "
            "shorten it or edit that segment first"
        )
    new = Segment(
        a,
        b,
        name,
        source,
        author,
        now_iso(),
        None if source == "human" or confidence is None else float(confidence),
    )
    return _sorted([*segments, new])


def set_bounds(
    segments: Sequence[Segment],
    index: int,
    start_s: float,
    end_s: float,
    *,
    author: str,
    timestamps: np.ndarray | None = None,
    origin: float | None = None,
) -> State:
    """Move or resize segment ``index`` to ``[start_s, end_s)`` (exact numbers unless
    ``timestamps`` is given, then snapped to frames).

    >>> s = add((), 1.0, 2.0, "wave", author="ana")
    >>> set_bounds(s, 0, 1.5, 4.0, author="bob")[0].end_s
    4.0

    Unchanged bounds return the segments as they are (no provenance change).

    Raises:
        SegmentEditError: no such index, an empty segment, or an overlap with another segment.
    """
    o = _origin(origin, timestamps)
    author = _author(author)
    seg = _at(segments, index)
    a, b = _bounds(start_s, end_s, timestamps)
    _refuse_empty(a, b, f"segment {index} ({seg.behaviour}) resized to", timestamps is not None, o)
    if a == seg.start_s and b == seg.end_s:
        return _sorted(segments)
    j = _overlapping(segments, a, b, skip=[index])
    if j is not None:
        raise SegmentEditError(
            f"segment {index} ({seg.behaviour}) moved to {_span(a, b, o)} would overlap "
            f"{_describe(segments[j], o)} (segment {j}); shorten it or edit that segment first"
        )
    out = list(segments)
    out[index] = _human(seg, author, start_s=a, end_s=b)
    return _sorted(out)


def split(
    segments: Sequence[Segment],
    index: int,
    t: float,
    *,
    author: str,
    timestamps: np.ndarray | None = None,
    origin: float | None = None,
) -> State:
    """Cut segment ``index`` at ``t`` into two of the same behaviour (``t`` snapped to frames
    when ``timestamps`` is given).

    >>> two = split(add((), 0.0, 4.0, "walk", author="a"), 0, 1.0, author="a")
    >>> [(s.start_s, s.end_s) for s in two]
    [(0.0, 1.0), (1.0, 4.0)]

    Raises:
        SegmentEditError: ``t`` not strictly inside the segment.
    """
    o = _origin(origin, timestamps)
    author = _author(author)
    seg = _at(segments, index)
    cut = _time(t, "split time")
    if timestamps is not None:
        cut = snap(cut, timestamps)
    if not seg.start_s + EPS < cut < seg.end_s - EPS:
        raise SegmentEditError(
            f"split at {_num(cut - o)} s is not strictly inside {_describe(seg, o)} "
            f"(segment {index}); split inside it, at least one frame from either end"
        )
    out = [s for i, s in enumerate(segments) if i != index]
    out += [_human(seg, author, end_s=cut), _human(seg, author, start_s=cut)]
    return _sorted(out)


def merge(
    segments: Sequence[Segment],
    i: int,
    j: int,
    *,
    author: str,
    behaviour: str | None = None,
    origin: float | None = None,
) -> State:
    """Join segments ``i`` and ``j`` into one from the earlier's start to the later's end.

    They must be adjacent or separated only by unlabelled time (which the merged segment then
    covers). The result takes the behaviour of the earlier one unless ``behaviour`` is given.

    >>> s = add(add((), 0.0, 1.0, "wave", author="a"), 2.0, 3.0, "shake", author="a")
    >>> m = merge(s, 0, 1, author="b")
    >>> (m[0].start_s, m[0].end_s, m[0].behaviour)
    (0.0, 3.0, 'wave')

    Raises:
        SegmentEditError: the same index twice, or another segment lies between the two.
    """
    o = _origin(origin, None)
    author = _author(author)
    if isinstance(i, (int, np.integer)) and isinstance(j, (int, np.integer)) and i == j:
        raise SegmentEditError(f"cannot merge segment {i} with itself; pick two segments")
    first, second = _at(segments, i), _at(segments, j)
    (fi, first), (si, second) = sorted(((i, first), (j, second)), key=lambda p: p[1].start_s)
    name = _behaviour(behaviour) if behaviour is not None else first.behaviour
    between = [
        k
        for k, s in enumerate(segments)
        if k not in (i, j) and s.start_s >= first.end_s - EPS and s.end_s <= second.start_s + EPS
    ]
    if between:
        k = between[0]
        raise SegmentEditError(
            f"cannot merge {_describe(first, o)} (segment {fi}) and {_describe(second, o)} "
            f"(segment {si}): {_describe(segments[k], o)} (segment {k}) lies between them"
        )
    out = [s for k, s in enumerate(segments) if k not in (i, j)]
    out.append(_human(first, author, end_s=second.end_s, behaviour=name))
    return _sorted(out)


def relabel(segments: Sequence[Segment], index: int, behaviour: str, *, author: str) -> State:
    """Give segment ``index`` another behaviour (a model segment relabelled by a human, even to
    the same behaviour, becomes a human one: the human confirmed it).

    >>> relabel(add((), 0.0, 1.0, "wave", author="a"), 0, "shake", author="b")[0].behaviour
    'shake'
    """
    author = _author(author)
    seg = _at(segments, index)
    name = _behaviour(behaviour)
    if name == seg.behaviour and seg.source == "human":
        return _sorted(segments)
    out = list(segments)
    out[index] = _human(seg, author, behaviour=name)
    return _sorted(out)


def delete(segments: Sequence[Segment], index: int) -> State:
    """``segments`` without segment ``index``.

    >>> delete(add((), 0.0, 1.0, "wave", author="a"), 0)
    ()
    """
    _at(segments, index)
    return _sorted(s for k, s in enumerate(segments) if k != index)


def segment_at(segments: Sequence[Segment], t: float) -> int | None:
    """The index of the segment holding time ``t`` (``start_s <= t < end_s``), or None.

    >>> segment_at(add((), 1.0, 2.0, "wave", author="a"), 1.5), segment_at((), 1.5)
    (0, None)
    """
    v = _time(t, "time")
    for k, s in enumerate(segments):
        if s.start_s <= v < s.end_s:
            return k
    return None


# model suggestions --------------------------------------------------------------------------
def _subtract(a: float, b: float, taken: Sequence[Segment]) -> list[tuple[float, float]]:
    """The parts of ``[a, b)`` not covered by ``taken`` (sorted, non-overlapping)."""
    pieces, cur = [], a
    for s in taken:
        if s.end_s <= cur + EPS or s.start_s >= b - EPS:
            continue
        if s.start_s > cur + EPS:
            pieces.append((cur, s.start_s))
        cur = max(cur, s.end_s)
        if cur >= b - EPS:
            break
    if cur < b - EPS:
        pieces.append((cur, b))
    return pieces


def accept(
    segments: Sequence[Segment],
    suggestions: Sequence[Segment],
    start_s: float | None = None,
    end_s: float | None = None,
    *,
    author: str,
    timestamps: np.ndarray | None = None,
    origin: float | None = None,
) -> State:
    """Take model suggestions within ``[start_s, end_s)`` (default: everywhere) into the labels,
    **filling unlabelled time only**.

    Each suggestion is clipped to the range, then to the gaps between existing segments:
    existing labels, human or model, are never changed (to replace earlier accepted
    suggestions, delete them first). Accepted pieces keep ``source="model"``, the behaviour and
    confidence; their author becomes ``"<checkpoint> (accepted by <author>)"``. With
    ``timestamps``, the range is snapped to frames and pieces holding no frame are dropped.

    >>> mine = add((), 2.0, 3.0, "wave", author="ana")
    >>> sugg = [Segment(0.0, 5.0, "still", "model", "lstm_L32", confidence=0.9)]
    >>> [(s.start_s, s.end_s, s.source) for s in accept(mine, sugg, 1.0, 4.0, author="ana")]
    [(1.0, 2.0, 'model'), (2.0, 3.0, 'human'), (3.0, 4.0, 'model')]

    Raises:
        SegmentEditError: an empty range, a suggestion that is not ``source="model"``, or
            suggestions that overlap each other.
    """
    o = _origin(origin, timestamps)
    author = _author(author)
    lo = -math.inf if start_s is None else _time(start_s, "start_s")
    hi = math.inf if end_s is None else _time(end_s, "end_s")
    if start_s is not None and end_s is not None:
        lo, hi = sorted((lo, hi))
    if timestamps is not None:
        lo = lo if start_s is None else snap(lo, timestamps)
        hi = hi if end_s is None else snap(hi, timestamps)
    if hi - lo <= EPS:
        raise SegmentEditError(f"the range {_span(lo, hi, o)} to accept suggestions in is empty")
    for s in suggestions:
        if s.source != "model":
            raise SegmentEditError(
                f"suggestion {_describe(s, o)} is not a model suggestion "
                f"(source {s.source!r}); only source='model' can be accepted"
            )
    pair = first_overlap(suggestions)
    if pair is not None:
        raise SegmentEditError(
            f"suggestions {_describe(pair[0], o)} and {_describe(pair[1], o)} "
            "overlap; suggestions must be one behaviour at a time"
        )
    taken = _sorted(segments)
    t = None if timestamps is None else _timestamps(timestamps)
    created = now_iso()
    new = []
    for s in _sorted(suggestions):
        a, b = max(s.start_s, lo), min(s.end_s, hi)
        if b - a <= EPS:
            continue
        for p, q in _subtract(a, b, taken):
            if t is not None and np.searchsorted(t, p) == np.searchsorted(t, q):
                continue  # holds no frame
            new.append(
                dataclasses.replace(
                    s,
                    start_s=float(p),
                    end_s=float(q),
                    created=created,
                    author=f"{s.author or 'model'} (accepted by {author})",
                )
            )
    return _sorted([*taken, *new])


def suggestions_from_probabilities(
    timestamps: np.ndarray,
    probabilities: np.ndarray,
    classes: Sequence[str],
    *,
    min_confidence: float = 0.0,
    checkpoint: str = "",
) -> State:
    """Model suggestions from per-frame probabilities: one segment per run of the argmax.

    A run of frames i..j becomes ``[t_i, t_{j+1})`` (the last run ends one frame period after
    the last timestamp); its confidence is the mean over the run of the frames' maximum
    probability; runs below ``min_confidence`` are left out. ``source="model"``,
    ``author=checkpoint``.

    >>> p = np.array([[.9, .1], [.8, .2], [.3, .7]])
    >>> [(s.behaviour, s.start_s, s.end_s, round(s.confidence, 2))
    ...  for s in suggestions_from_probabilities([0.0, 0.1, 0.2], p, ["wave", "shake"])]
    [('wave', 0.0, 0.2, 0.85), ('shake', 0.2, 0.30000000000000004, 0.7)]

    Raises:
        SegmentEditError: shapes that do not match, non-finite probabilities, unknown classes.
    """
    t = _timestamps(timestamps)
    p = np.asarray(probabilities, dtype=np.float64)
    if p.ndim != 2 or p.shape != (len(t), len(classes)):
        raise SegmentEditError(
            f"probabilities of shape {p.shape} do not match {len(t)} "
            f"timestamps x {len(classes)} classes"
        )
    if not np.all(np.isfinite(p)):
        bad = int(np.argmax(~np.isfinite(p).all(axis=1)))
        raise SegmentEditError(f"probabilities of frame {bad} are not finite")
    ids = np.array([behaviour_id(_behaviour(c)) for c in classes], dtype=np.int64)
    k = p.argmax(axis=1)
    segs = segments_from_labels(
        t, ids[k], source="model", author=checkpoint, created=now_iso(), confidence=p.max(axis=1)
    )
    return tuple(s for s in segs if s.confidence >= min_confidence)


def _runs(mask: np.ndarray, t: np.ndarray) -> list[tuple[float, float]]:
    edges = frame_edges(t)
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return [(float(edges[a]), float(edges[b])) for a, b in zip(starts, stops)]


def disagreements(
    timestamps: np.ndarray, labels: Sequence[Segment], suggestions: Sequence[Segment]
) -> list[tuple[float, float]]:
    """Runs of frames ``(start_s, end_s)`` where a suggestion says another behaviour than the
    labels (or the frame is unlabelled); frames without a suggestion never disagree.

    >>> t = np.arange(10) / 10.0
    >>> disagreements(t, [Segment(0.0, 0.5, "wave")], [Segment(0.3, 0.8, "wave", "model")])
    [(0.5, 0.8)]
    """
    t = _timestamps(timestamps)
    lab, sug = frame_labels(t, labels), frame_labels(t, suggestions)
    return _runs((sug >= 0) & (lab != sug), t)


def coverage(segments: Sequence[Segment], timestamps: np.ndarray) -> float:
    """The fraction of frames that a segment labels (0 to 1).

    >>> coverage([Segment(0.0, 0.5, "wave")], np.arange(10) / 10.0)
    0.5
    """
    t = _timestamps(timestamps)
    return float(np.mean(frame_labels(t, segments) >= 0))


# undo / redo --------------------------------------------------------------------------------
class EditHistory:
    """A bounded undo/redo stack of label states (tuples of segments).

    >>> h = EditHistory(())
    >>> h.push(add((), 0.0, 1.0, "wave", author="a"))
    >>> h.undo(), h.can_redo
    ((), True)
    >>> len(h.redo())
    1

    ``current`` is the state shown; :meth:`push` makes a new state current and clears the redo
    stack (a new edit after an undo forks history: the undone states are dropped from the stack,
    though a saved label history still holds them). Pushing the current state again is a no-op.
    At most ``limit`` states are kept for undo (the oldest are dropped).
    """

    def __init__(self, initial: Iterable[Segment] = (), *, limit: int = 200) -> None:
        if limit < 1:
            raise SegmentEditError(f"EditHistory limit must be at least 1, not {limit}")
        self.limit = int(limit)
        self._current: State = tuple(initial)
        self._past: list[State] = []
        self._future: list[State] = []

    @property
    def current(self) -> State:
        return self._current

    @property
    def can_undo(self) -> bool:
        return bool(self._past)

    @property
    def can_redo(self) -> bool:
        return bool(self._future)

    def push(self, state: Iterable[Segment]) -> None:
        """Make ``state`` current (after the current one) and clear the redo stack."""
        state = tuple(state)
        if state == self._current:
            return
        self._past.append(self._current)
        del self._past[: -self.limit]
        self._current = state
        self._future.clear()

    def undo(self) -> State | None:
        """Step back: the previous state (now current), or None if there is none."""
        if not self._past:
            return None
        self._future.append(self._current)
        self._current = self._past.pop()
        return self._current

    def redo(self) -> State | None:
        """Step forward again after :meth:`undo`: the next state, or None."""
        if not self._future:
            return None
        self._past.append(self._current)
        self._current = self._future.pop()
        return self._current

    def reset(self, state: Iterable[Segment] = ()) -> None:
        """Forget every state; ``state`` becomes current."""
        self._current, self._past, self._future = tuple(state), [], []
