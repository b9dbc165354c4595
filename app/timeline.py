"""The annotation timeline: a multichannel ``gr.HTML`` drawn with plotly.js, fed in screen-sized pieces.

Example:
    >>> import numpy as np
    >>> from neme.recording import Recording, Segment
    >>> t = np.arange(600) / 10.0
    >>> rec = Recording.from_arrays(t, joints=np.zeros((600, 21)), walking=np.zeros((600, 3)),
    ...                             currents=np.zeros((600, 8)))
    >>> p = timeline_payload(rec, [Segment(1.0, 4.0, "wave")], view=(0.0, 30.0), width_px=800)
    >>> sorted(p), p["segments"]["items"][0]["start_s"], p["view"]["end_s"]
    (['cursor', 'overview', 'segments', 'view'], 1.0, 30.0)
    >>> parse_event({"type": "create", "seq": 3, "start_s": 1.0, "end_s": 2.5,
    ...              "behaviour": "wave"}).behaviour
    'wave'

In a Gradio app (see :func:`make_timeline` for the wiring)::

    timeline = make_timeline("timeline", static_base="/neme-static")
    timeline.change(on_event, inputs=[timeline, state], outputs=[timeline, state],
                    trigger_mode="multiple", show_progress="hidden")
    # in on_event: evt = parse_event(value); ...; return timeline_update({"segments": ...})

**Times.** Every time in the payloads and in the events is in **seconds from the
recording's first frame** (``Recording.time``, the axis the timeline draws); segments stay on
the recording's clock in Python and are shifted by ``t0`` (the first timestamp) here.

**Props.** The component's JavaScript reads four props that Python handlers update one by one
(:func:`timeline_update`), so a cursor tick never resends channel data. They travel as JSON
text (:func:`encode_props`: Gradio's page deep-copies a component's props at every event that
reads it, which costs about a second for a megabyte of nested lists and nothing for a string):

- ``overview`` (:func:`overview_payload`): the whole recording (id, duration, an activity
  envelope for the overview strip). Sent when a recording is opened.
- ``view`` (:func:`view_payload`): the visible window plus a margin, min/max-decimated to
  about two points per pixel, for the shown joint groups; the NeME suggestion track and the
  probabilities lane when given. Size is bounded by the width, not by the recording's length.
- ``segments`` (:func:`segments_payload`): the labels, the selected one and ``ack`` (the
  ``seq`` of the event this answers, which ends the provisional drawing of an edit).
- ``cursor`` (:func:`cursor_payload`): ``{"t_s": ..., "follow": ...}``, a few bytes.

**Events.** The JavaScript writes each interaction into the component's value as a JSON
object (the ``change`` event then fires): ``type``, ``seq`` (increasing per page, so two
identical gestures are two events) and the fields of its type (:data:`EVENT_FIELDS`):

=========  ==================================================  ===============================
type       fields                                              gesture
=========  ==================================================  ===============================
create     start_s, end_s, behaviour                           drag a range, then 1-7 / button
select     index (int, or null: nothing selected)              click a segment (Esc: null)
resize     index, start_s, end_s (provisional; snap in Python) drag a segment's edge
relabel    index, behaviour                                    1-7 / button with a selection
delete     index                                               Delete / Backspace
split      index, t_s (the cursor)                             s
undo/redo  (none)                                              ctrl+z / ctrl+shift+z, ctrl+y
cursor     t_s (at most 20 per second while dragging)          click a lane; click / drag axis
view       start_s, end_s, width_px, lanes (visible lane keys) wheel, buttons, overview, lanes
=========  ==================================================  ===============================

:func:`parse_event` validates one into a :class:`TimelineEvent` and raises
:class:`TimelineEventError` naming what is wrong. ``index`` is a position in the ``items`` of
the last ``segments`` prop (the order the app passed to :func:`segments_payload`). Gestures
that stay in the page: the wheel zooms about the mouse, shift+wheel / shift+drag / arrow keys
/ the overview pan, +/- zoom, Esc drops the range and the selection. Hotkeys act while no text
field has the focus (and on the timeline last clicked, if a page has several).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from orjson import OPT_SERIALIZE_NUMPY
from orjson import dumps as _dumps

from neme.behaviours import BEHAVIOURS, NAMES, UnknownBehaviourError, behaviour, behaviour_id
from neme.errors import NemeError
from neme.plot import GROUPS, minmax_indices
from neme.recording import Recording, Segment

STATIC_DIR = Path(__file__).resolve().parent / "static"

#: Lane keys of the joint groups, in the order of :data:`neme.plot.GROUPS`.
GROUP_KEYS: tuple[str, ...] = ("head", "torso", "left_arm", "right_arm", "walking", "currents")
#: The key of the optional NeME probabilities lane.
PROBABILITIES_LANE = "probabilities"
LANE_KEYS: tuple[str, ...] = GROUP_KEYS + (PROBABILITIES_LANE,)
#: The props the JavaScript reads (each may be updated alone, see :func:`timeline_update`).
PROPS: tuple[str, ...] = ("overview", "view", "segments", "cursor")

#: Fields each event type carries besides ``type`` and ``seq``.
EVENT_FIELDS: dict[str, tuple[str, ...]] = {
    "create": ("start_s", "end_s", "behaviour"),
    "select": ("index",),
    "resize": ("index", "start_s", "end_s"),
    "relabel": ("index", "behaviour"),
    "delete": ("index",),
    "split": ("index", "t_s"),
    "undo": (),
    "redo": (),
    "cursor": ("t_s",),
    "view": ("start_s", "end_s", "width_px", "lanes"),
}
EVENT_TYPES: tuple[str, ...] = tuple(EVENT_FIELDS)

#: The visible window is extended by this fraction of its span on each side, so small pans
#: draw real data at once while the next view is fetched.
MARGIN_FRACTION = 0.25
MIN_WIDTH_PX, MAX_WIDTH_PX = 64, 4096

assert len(GROUP_KEYS) == len(GROUPS)


class TimelineError(NemeError, ValueError):
    """A payload that cannot be built (bad view, mismatched predictions...)."""


class TimelineEventError(TimelineError):
    """An event from the timeline's JavaScript that is not valid."""


# events -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TimelineEvent:
    """One user interaction (see the module docstring for the schema).

    Unused fields are None. Times are seconds from the recording's first frame.

    >>> e = parse_event({"type": "view", "seq": 1, "start_s": 0, "end_s": 60,
    ...                  "width_px": 900, "lanes": ["head"]})
    >>> e.view, e.lanes
    ((0.0, 60.0), ('head',))
    """

    type: str
    seq: int
    start_s: float | None = None
    end_s: float | None = None
    behaviour: str | None = None
    index: int | None = None
    t_s: float | None = None
    width_px: int | None = None
    lanes: tuple[str, ...] | None = None

    @property
    def view(self) -> tuple[float, float] | None:
        """``(start_s, end_s)`` of a ``view`` event, else None."""
        if self.type != "view":
            return None
        return (float(self.start_s), float(self.end_s))  # type: ignore[arg-type]

    def to_dict(self) -> dict:
        """The event as the JavaScript sends it (only its type's fields)."""
        d: dict[str, Any] = {"type": self.type, "seq": self.seq}
        for name in EVENT_FIELDS[self.type]:
            v = getattr(self, name)
            d[name] = list(v) if isinstance(v, tuple) else v
        return d


def _number(d: Mapping, name: str, kind: str) -> float:
    v = d.get(name)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise TimelineEventError(
            f"{kind} event: {name!r} must be a finite number of seconds, not {v!r}"
        )
    return float(v)


def _integer(
    d: Mapping, name: str, kind: str, *, optional: bool = False, minimum: int = 0
) -> int | None:
    v = d.get(name)
    if v is None and optional:
        return None
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        want = f"an integer >= {minimum}" + (" or null" if optional else "")
        raise TimelineEventError(f"{kind} event: {name!r} must be {want}, not {v!r}")
    return v


def parse_event(value: Any) -> TimelineEvent | None:
    """The event in the timeline's value, validated; None when the value holds no event.

    ``value`` is the dict the JavaScript wrote (a JSON string is accepted too); None, ``""``
    and ``{}`` (the component's initial value) give None.

    >>> parse_event({"type": "cursor", "seq": 7, "t_s": 12.5}).t_s
    12.5
    >>> parse_event({"type": "resize", "seq": 8, "index": 0, "start_s": 3, "end_s": 2})
    Traceback (most recent call last):
    ...
    app.timeline.TimelineEventError: resize event: end_s (2.0 s) must be after start_s (3.0 s)

    Raises:
        TimelineEventError: an unknown type, a missing or mistyped field, an unknown behaviour
            or lane, a range that ends before it starts.
    """
    if value is None or value == "" or (isinstance(value, Mapping) and not value):
        return None
    if isinstance(value, str):
        try:
            value = json.loads(value)
        except json.JSONDecodeError as e:
            raise TimelineEventError(f"timeline event is not JSON: {e}") from None
    if not isinstance(value, Mapping):
        raise TimelineEventError(f"timeline event must be an object, not {type(value).__name__}")
    kind = value.get("type")
    if kind not in EVENT_FIELDS:
        raise TimelineEventError(
            f"unknown timeline event type {kind!r}; known types: {', '.join(EVENT_TYPES)}"
        )
    seq = _integer(value, "seq", kind)
    fields: dict[str, Any] = {}
    for name in EVENT_FIELDS[kind]:
        if name in ("start_s", "end_s", "t_s"):
            fields[name] = _number(value, name, kind)
        elif name == "index":
            fields[name] = _integer(value, name, kind, optional=(kind == "select"))
        elif name == "width_px":
            fields[name] = _integer(value, name, kind, minimum=1)
        elif name == "behaviour":
            try:
                fields[name] = behaviour(str(value.get(name))).name
            except UnknownBehaviourError as e:
                raise TimelineEventError(f"{kind} event: {e}") from None
        elif name == "lanes":
            lanes = value.get(name)
            if not isinstance(lanes, (list, tuple)) or not all(isinstance(k, str) for k in lanes):
                raise TimelineEventError(
                    f"{kind} event: 'lanes' must be a list of lane keys, not {lanes!r}"
                )
            unknown = [k for k in lanes if k not in LANE_KEYS]
            if unknown:
                raise TimelineEventError(
                    f"{kind} event: unknown lane(s) {unknown}; lanes: {', '.join(LANE_KEYS)}"
                )
            fields[name] = tuple(dict.fromkeys(lanes))
    if "start_s" in fields and fields["end_s"] <= fields["start_s"]:
        raise TimelineEventError(
            f"{kind} event: end_s ({fields['end_s']} s) must be after "
            f"start_s ({fields['start_s']} s)"
        )
    return TimelineEvent(type=kind, seq=seq, **fields)  # type: ignore[arg-type]


# numbers ------------------------------------------------------------------------------------
def _floats(a: np.ndarray, decimals: int) -> list:
    """A JSON-ready list: rounded, NaN and infinities as None."""
    a = np.round(np.asarray(a, dtype=np.float64), decimals)
    finite = np.isfinite(a)
    if finite.all():
        return a.tolist()
    return [v if ok else None for v, ok in zip(a.tolist(), finite.tolist())]


def _frame_period(t: np.ndarray) -> float:
    return float(np.median(np.diff(t))) if len(t) > 1 else 0.1


def _end_s(rec: Recording) -> float:
    """The end of the last frame, seconds from the first."""
    return rec.duration_s + _frame_period(rec.timestamps)


def _width(width_px: int | float) -> int:
    try:
        w = int(width_px)
    except (TypeError, ValueError):
        raise TimelineError(f"width_px must be a number of pixels, not {width_px!r}") from None
    return min(max(w, MIN_WIDTH_PX), MAX_WIDTH_PX)


def _window(rec: Recording, view: tuple[float, float] | None) -> tuple[float, float]:
    """The visible window clamped to the recording (at least 20 frames or 1 s wide)."""
    end = _end_s(rec)
    if view is None:
        return 0.0, end
    try:
        a, b = float(view[0]), float(view[1])
    except (TypeError, ValueError, IndexError):
        raise TimelineError(f"view must be (start_s, end_s), not {view!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)) or b <= a:
        raise TimelineError(f"view ({a}, {b}) must be two finite times with start < end")
    min_span = min(end, max(1.0, 20 * _frame_period(rec.timestamps)))
    if b - a < min_span:
        mid = (a + b) / 2
        a, b = mid - min_span / 2, mid + min_span / 2
    span = min(b - a, end)
    a = min(max(a, 0.0), end - span)
    return a, a + span


# payload parts ------------------------------------------------------------------------------
def _groups(rec: Recording) -> list[tuple[str, str, str, tuple[str, ...]]]:
    """(key, title, channel, column names) of the joint groups this recording has."""
    out = []
    for key, (title, chan, cols) in zip(GROUP_KEYS, GROUPS):
        if chan in rec.channels:
            out.append((key, title, chan, tuple(cols or rec.channels[chan].names)))
    return out


def overview_payload(recording: Recording, *, width_px: int = 1200) -> dict:
    """The whole recording for the overview strip: identity, duration and an activity envelope.

    ``activity`` is the joints' speed (rad/s, norm over the 21 joints), its maximum per pixel.

    >>> import numpy as np
    >>> t = np.arange(100) / 10.0
    >>> rec = Recording.from_arrays(t, joints=np.zeros((100, 21)), walking=np.zeros((100, 3)),
    ...                             currents=np.zeros((100, 8)), id="r1")
    >>> o = overview_payload(rec, width_px=200)
    >>> o["id"], o["duration_s"], len(o["x"]) <= 200
    ('r1', 10.0, True)
    """
    rec = recording
    w = _width(width_px)
    t = rec.time
    q = rec.joints
    if len(t) > 1:
        speed = np.linalg.norm(np.diff(q, axis=0), axis=1) / np.maximum(np.diff(t), 1e-9)
        speed = np.concatenate([speed[:1], speed])
    else:
        speed = np.zeros(len(t))
    speed = np.where(np.isfinite(speed), speed, 0.0)
    if len(t) > w:
        edges = np.linspace(0, len(t), w + 1).astype(int)[:-1]
        act = np.maximum.reduceat(speed, edges)
        x = t[edges]
    else:
        act, x = speed, t
    groups = [
        {"key": k, "title": title, "columns": list(cols)} for k, title, _, cols in _groups(rec)
    ]
    return {
        "id": rec.meta.id,
        "subject": rec.meta.subject,
        "t0": float(rec.timestamps[0]),
        "duration_s": round(_end_s(rec), 6),
        "frames": len(rec),
        "frame_period_s": _frame_period(rec.timestamps),
        "rate_hz": rec.rate_hz if len(rec) > 1 else None,
        "x": _floats(x, 3),
        "activity": _floats(act, 3),
        "activity_unit": "rad/s",
        "groups": groups,
    }


def _suggestion_arrays(
    rec: Recording, suggestions: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Suggestions as runs: start, end (s from the first frame), class id, confidence."""
    t0 = float(rec.timestamps[0])
    if hasattr(suggestions, "probabilities") and hasattr(suggestions, "timestamps"):
        p = np.asarray(suggestions.probabilities, dtype=np.float64)
        ts = np.asarray(suggestions.timestamps, dtype=np.float64)
        classes = tuple(getattr(suggestions, "classes", NAMES))
        if p.ndim != 2 or p.shape != (len(ts), len(classes)) or len(ts) == 0:
            raise TimelineError(
                f"suggestions: probabilities of shape {p.shape} do not match "
                f"{len(ts)} timestamps x {len(classes)} classes"
            )
        ids = np.array([behaviour_id(c) for c in classes])[p.argmax(axis=1)]
        conf = p.max(axis=1)
        change = np.flatnonzero(np.diff(ids) != 0) + 1
        starts = np.concatenate([[0], change])
        stops = np.concatenate([change, [len(ids)]])
        edges = np.append(ts, ts[-1] + _frame_period(ts)) - t0
        csum = np.concatenate([[0.0], np.cumsum(conf)])
        mean = (csum[stops] - csum[starts]) / (stops - starts)
        return edges[starts], edges[stops], ids[starts], mean
    segs = list(suggestions)
    if segs and not all(isinstance(s, Segment) for s in segs):
        raise TimelineError(
            "suggestions must be predictions (timestamps, probabilities) or segments"
        )
    segs.sort(key=lambda s: s.start_s)
    a = np.array([s.start_s for s in segs], dtype=np.float64) - t0
    b = np.array([s.end_s for s in segs], dtype=np.float64) - t0
    ids = np.array([behaviour_id(s.behaviour) for s in segs], dtype=np.int64)
    conf = np.array([1.0 if s.confidence is None else s.confidence for s in segs], dtype=np.float64)
    return a, b, ids, conf


def _suggestion_runs(rec: Recording, suggestions: Any, lo: float, hi: float, buckets: int) -> dict:
    a, b, ids, conf = _suggestion_arrays(rec, suggestions)
    keep = (b > lo) & (a < hi)
    a, b, ids, conf = a[keep], b[keep], ids[keep], conf[keep]
    sampled = False
    if len(a) > buckets:
        # more runs than pixels: the run under each pixel's centre, neighbours merged
        sampled = True
        centres = lo + (np.arange(buckets) + 0.5) * (hi - lo) / buckets
        k = np.searchsorted(a, centres, side="right") - 1
        inside = (k >= 0) & (centres < b[np.clip(k, 0, None)])
        k, centres = k[inside], centres[inside]
        half = (hi - lo) / buckets / 2
        new = np.flatnonzero(np.diff(ids[k]) != 0) + 1 if len(k) else np.array([], int)
        gaps = np.flatnonzero(np.diff(centres) > 3 * half) + 1 if len(k) else np.array([], int)
        cut = np.union1d(new, gaps).astype(int)
        starts = np.concatenate([[0], cut]).astype(int) if len(k) else np.array([], int)
        stops = np.concatenate([cut, [len(k)]]).astype(int) if len(k) else np.array([], int)
        ra, rb = centres[starts] - half, centres[stops - 1] + half
        rid = ids[k][starts]
        csum = np.concatenate([[0.0], np.cumsum(conf[k])])
        rconf = (csum[stops] - csum[starts]) / np.maximum(stops - starts, 1)
        a, b, ids, conf = ra, rb, rid, rconf
    runs = [
        [x0, x1, int(c), cf]
        for x0, x1, c, cf in zip(_floats(a, 3), _floats(b, 3), ids.tolist(), _floats(conf, 3))
    ]
    return {"runs": runs, "sampled": sampled}


def _probabilities(rec: Recording, probabilities: Any, i0: int, i1: int, buckets: int) -> dict:
    if hasattr(probabilities, "probabilities"):
        p = np.asarray(probabilities.probabilities, dtype=np.float64)
        ts = np.asarray(probabilities.timestamps, dtype=np.float64) - float(rec.timestamps[0])
        classes = tuple(getattr(probabilities, "classes", NAMES))
    else:
        p = np.asarray(probabilities, dtype=np.float64)
        ts, classes = rec.time, NAMES
        if p.ndim != 2 or len(p) != len(rec):
            raise TimelineError(
                f"probabilities of shape {p.shape} do not match the recording's {len(rec)} frames"
            )
    if p.ndim != 2 or p.shape != (len(ts), len(classes)):
        raise TimelineError(
            f"probabilities of shape {p.shape} do not match {len(ts)} "
            f"timestamps x {len(classes)} classes"
        )
    for c in classes:
        behaviour_id(c)
    lo_t, hi_t = rec.time[i0], rec.time[i1 - 1]
    j0 = max(int(np.searchsorted(ts, lo_t, side="left")), 0)
    j1 = min(int(np.searchsorted(ts, hi_t, side="right")), len(ts))
    ts, p = ts[j0:j1], p[j0:j1]
    if len(ts) > buckets:  # mean per pixel keeps the stack summing to one
        edges = np.linspace(0, len(ts), buckets + 1).astype(int)
        counts = np.diff(edges)[:, None]
        p = np.add.reduceat(p, edges[:-1], axis=0) / counts
        ts = np.add.reduceat(ts, edges[:-1]) / counts[:, 0]
    return {
        "classes": list(classes),
        "x": _floats(ts, 3),
        "p": [_floats(p[:, k], 3) for k in range(len(classes))],
    }


def _lane_lines(t: np.ndarray, data: np.ndarray, names, max_points: int) -> dict:
    """A lane's lines: one shared ``x`` when every frame is drawn, else each series its own
    min/max-decimated samples at their own times (``series[k]["x"]``), at most ``max_points``
    each, so a peak of any joint is drawn where it happened."""
    if len(t) <= max_points:
        return {
            "x": _floats(t, 3),
            "series": [{"name": c, "y": _floats(data[:, k], 4)} for k, c in enumerate(names)],
            "points": int(len(t)),
            "decimated": False,
        }
    idx = minmax_indices(data, max_points)
    return {
        "x": None,
        "series": [
            {"name": c, "x": _floats(t[idx[:, k]], 3), "y": _floats(data[idx[:, k], k], 4)}
            for k, c in enumerate(names)
        ],
        "points": int(len(idx)),
        "decimated": True,
    }


def view_payload(
    recording: Recording,
    *,
    suggestions: Any = None,
    probabilities: Any = None,
    view: tuple[float, float] | None = None,
    width_px: int = 1200,
    visible_groups: Iterable[str] | None = None,
    events: Mapping[str, Any] | None = None,
) -> dict:
    """The data of the visible window (plus :data:`MARGIN_FRACTION` each side) at screen resolution.

    >>> import numpy as np
    >>> rec = Recording.from_arrays(np.arange(36_000) / 10.0, joints=np.zeros((36_000, 21)),
    ...                             walking=np.zeros((36_000, 3)), currents=np.zeros((36_000, 8)))
    >>> v = view_payload(rec, view=(600.0, 1200.0), width_px=1000, visible_groups=["head"])
    >>> [lane["key"] for lane in v["lanes"]], v["lanes"][0]["points"] <= 2 * 1500, v["hidden"][:2]
    (['head'], True, ['torso', 'left_arm'])

    Args:
        recording: the recording drawn.
        suggestions: NeME's suggestions: segments (``source="model"``, with ``confidence``) or
            predictions (an object with ``timestamps``, ``probabilities``, ``classes`` like
            :class:`neme.classifier.predict.Predictions`); None hides the suggestion track.
        probabilities: predictions (as above) or a (frames, 7) array aligned with the
            recording; None hides the probabilities lane.
        view: ``(start_s, end_s)`` in seconds from the first frame; None: the whole recording.
        width_px: the plot's width in pixels (about two points per pixel are sent).
        visible_groups: the lane keys to send (:data:`LANE_KEYS`); None: all. Hidden lanes are
            listed in ``hidden`` and carry no data.
        events: an events lane (:func:`events_payload`: e.g. the referee's cue, reaction and
            failure with the verdict as the lane's title); None: no such lane.

    Returns:
        ``start_s, end_s`` (visible), ``data_start_s, data_end_s``, ``width_px``, ``lanes``
        (per shown group: ``key, title, x, series: [{name, y}], points, decimated``),
        ``available`` (the lanes a user can show: ``key, title``), ``hidden``,
        ``suggestions`` (``runs: [[start, end, class id, confidence]...]``) or None,
        ``probabilities`` (``classes, x, p``) or None, ``events`` (as given) or None,
        ``behaviours`` (names by class id).

    Raises:
        TimelineError: a bad view or width, or predictions that do not fit the recording.
    """
    rec = recording
    w = _width(width_px)
    a, b = _window(rec, view)
    shown = set(LANE_KEYS if visible_groups is None else visible_groups)
    unknown = shown - set(LANE_KEYS)
    if unknown:
        raise TimelineError(f"unknown lane(s) {sorted(unknown)}; lanes: {', '.join(LANE_KEYS)}")
    span = b - a
    end = _end_s(rec)
    lo, hi = max(0.0, a - MARGIN_FRACTION * span), min(end, b + MARGIN_FRACTION * span)
    t = rec.time
    # one frame beyond each side, so lines reach the window's edges
    i0 = max(int(np.searchsorted(t, lo, side="left")) - 1, 0)
    i1 = min(int(np.searchsorted(t, hi, side="right")) + 1, len(t))
    buckets = max(1, int(round(w * (hi - lo) / span)))
    ts = t[i0:i1]
    lanes, hidden, available = [], [], []
    for key, title, chan, cols in _groups(rec):
        available.append({"key": key, "title": title})
        if key not in shown:
            hidden.append(key)
            continue
        ch = rec.channels[chan]
        data = ch.data[i0:i1][:, [ch.names.index(c) for c in cols]]
        lanes.append(
            {
                "key": key,
                "title": title,
                "unit": ch.unit,
                **_lane_lines(ts, data, cols, 2 * buckets),
            }
        )
    probs = None
    if probabilities is not None:
        available.append({"key": PROBABILITIES_LANE, "title": "NeME probabilities"})
        if PROBABILITIES_LANE in shown:
            probs = _probabilities(rec, probabilities, i0, i1, buckets)
        else:
            hidden.append(PROBABILITIES_LANE)
    sugg = None if suggestions is None else _suggestion_runs(rec, suggestions, lo, hi, buckets)
    return {
        "start_s": round(a, 6),
        "end_s": round(b, 6),
        "data_start_s": round(lo, 6),
        "data_end_s": round(hi, 6),
        "width_px": w,
        "t0": float(rec.timestamps[0]),
        "recording_id": rec.meta.id,
        "lanes": lanes,
        "available": available,
        "hidden": hidden,
        "suggestions": sugg,
        "probabilities": probs,
        "events": None if events is None else dict(events),
        "behaviours": list(NAMES),
    }


def events_payload(
    items: Iterable[Mapping[str, Any]], *, title: str = "Events", success: bool | None = None
) -> dict:
    """An events lane: a tick and a name per event, a band coloured by ``success`` (green,
    red; none when None) and ``title`` as the lane's title (e.g. a verdict and its reason).

    ``items`` are ``{"t_s", "name", "detail", "kind"}`` (seconds from the first frame; ``kind``
    colours the tick: ``cue``, ``reaction``, ``failure``, ``success`` or anything else).

    >>> events_payload([{"t_s": 2.5, "name": "cue"}], title="failed")["items"][0]["kind"]
    'event'

    Raises:
        TimelineError: an item without a finite time or a name.
    """
    out = []
    for k, e in enumerate(items):
        try:
            t = float(e["t_s"])
            name = str(e["name"])
        except (KeyError, TypeError, ValueError):
            raise TimelineError(f"event {k} needs a time t_s and a name, got {dict(e)!r}") from None
        if not math.isfinite(t):
            raise TimelineError(f"event {k} ({name!r}) has a non-finite time {t}")
        out.append(
            {
                "t_s": round(t, 6),
                "name": name,
                "detail": str(e.get("detail") or ""),
                "kind": str(e.get("kind") or "event"),
            }
        )
    out.sort(key=lambda e: e["t_s"])
    return {"title": str(title), "success": success, "items": out}


def segments_payload(
    segments: Iterable[Segment],
    *,
    t0: float,
    selected: int | None = None,
    ack: int | None = None,
    unsaved: Iterable[int] = (),
) -> dict:
    """The labels for the segment track, in seconds from the first frame (``t0``: its clock time).

    ``selected`` is the index (in ``segments``' order, the order events refer to) of the
    selected segment; ``ack`` the ``seq`` of the event this answers: the JavaScript then drops
    its provisional drawing of that edit (otherwise after a few seconds). ``unsaved``: the
    indices of segments that are not saved (a conflict), drawn so (``"unsaved": true``).

    >>> segments_payload([Segment(101.0, 103.5, "shake")], t0=100.0, selected=0, ack=4)["items"]
    [{'start_s': 1.0, 'end_s': 3.5, 'behaviour': 'shake', 'source': 'human', 'confidence': None}]
    """
    unsaved = set(unsaved)
    items = [
        {
            "start_s": round(s.start_s - t0, 6),
            "end_s": round(s.end_s - t0, 6),
            "behaviour": s.behaviour,
            "source": s.source,
            "confidence": None if s.confidence is None else round(float(s.confidence), 3),
            **({"unsaved": True} if k in unsaved else {}),
        }
        for k, s in enumerate(segments)
    ]
    if selected is not None and not 0 <= selected < len(items):
        selected = None
    return {"items": items, "selected": selected, "ack": ack}


def cursor_payload(t_s: float | None, *, follow: bool = True) -> dict:
    """The time cursor (seconds from the first frame; None hides it).

    With ``follow`` the view pages along when the cursor leaves it (playback).

    >>> cursor_payload(12.25)
    {'t_s': 12.25, 'follow': True}
    """
    if t_s is not None:
        t_s = float(t_s)
        if not math.isfinite(t_s):
            raise TimelineError(f"cursor time must be finite, not {t_s}")
        t_s = round(t_s, 6)
    return {"t_s": t_s, "follow": bool(follow)}


def timeline_payload(
    recording: Recording,
    segments: Iterable[Segment],
    *,
    suggestions: Any = None,
    probabilities: Any = None,
    view: tuple[float, float] | None = None,
    width_px: int = 1200,
    visible_groups: Iterable[str] | None = None,
    cursor_s: float | None = None,
    selected: int | None = None,
    ack: int | None = None,
    events: Mapping[str, Any] | None = None,
    unsaved: Iterable[int] = (),
) -> dict:
    """Everything the timeline draws for ``recording``: the four props (:data:`PROPS`).

    >>> # on opening a recording:
    >>> # return timeline_update(timeline_payload(rec, session.segments, suggestions=sugg))

    Send it when a recording is opened (``timeline_update(timeline_payload(...))``); later
    send only the part that changed. Arguments are those of :func:`view_payload`,
    :func:`segments_payload` and :func:`cursor_payload`.
    """
    t0 = float(recording.timestamps[0])
    return {
        "overview": overview_payload(recording, width_px=width_px),
        "view": view_payload(
            recording,
            suggestions=suggestions,
            probabilities=probabilities,
            view=view,
            width_px=width_px,
            visible_groups=visible_groups,
            events=events,
        ),
        "segments": segments_payload(segments, t0=t0, selected=selected, ack=ack, unsaved=unsaved),
        "cursor": cursor_payload(cursor_s),
    }


def timeline_update(payload: Mapping[str, Any]) -> dict:
    """A Gradio update of the timeline's props in ``payload`` (any of :data:`PROPS`).

    Return it from a handler whose outputs include the timeline; props left out keep what the
    page has. The value (the last event) is not touched, so no ``change`` event follows. The
    props travel as JSON text (:func:`encode_props`).

    >>> timeline_update({"cursor": cursor_payload(3.0)})["cursor"]
    '{"t_s":3.0,"follow":true}'
    """
    import gradio as gr

    return gr.update(**encode_props(payload))


def encode_props(payload: Mapping[str, Any]) -> dict[str, str | None]:
    """Each prop as JSON text, as the page receives it.

    Gradio's page deep-copies a component's props whenever an event reads the component; a
    megabyte of nested lists costs about a second there, one string almost nothing. The
    JavaScript parses the text once. Encoded with orjson (a recording's lanes, 155 kB, in
    2 ms instead of 15 ms): NumPy arrays and numbers go in as they are, and a NaN or an
    infinity becomes ``null``, a gap in a line (the payload builders refuse them where a
    value is required, as :func:`cursor_payload` does).

    >>> encode_props({"cursor": {"t_s": 1.5, "follow": True}})
    {'cursor': '{"t_s":1.5,"follow":true}'}

    Raises:
        TimelineError: an unknown prop, or a payload that is not JSON-ready.
    """
    unknown = set(payload) - set(PROPS)
    if unknown:
        raise TimelineError(
            f"unknown timeline prop(s) {sorted(unknown)}; props: {', '.join(PROPS)}"
        )
    out: dict[str, str | None] = {}
    for k, v in payload.items():
        try:
            out[k] = None if v is None else _dumps(v, option=OPT_SERIALIZE_NUMPY).decode()
        except TypeError as e:  # orjson's JSONEncodeError too
            raise TimelineError(f"timeline prop {k!r} is not JSON-ready: {e}") from None
    return out


# static files and the component -------------------------------------------------------------
def static_files() -> dict[str, Path]:
    """The files the timeline's page loads, by URL name (served offline, never from a CDN).

    >>> sorted(static_files())
    ['camera.js', 'plotly.min.js', 'timeline.css', 'timeline.js']
    """
    import plotly

    plotly_js = Path(plotly.__file__).resolve().parent / "package_data" / "plotly.min.js"
    files = {
        "plotly.min.js": plotly_js,
        "timeline.js": STATIC_DIR / "timeline.js",
        "timeline.css": STATIC_DIR / "timeline.css",
        "camera.js": STATIC_DIR / "camera.js",
    }
    missing = [str(p) for p in files.values() if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"timeline static file(s) missing: {', '.join(missing)}")
    return files


def allow_static_files() -> dict[str, Path]:
    """Let Gradio serve :func:`static_files` on its own (logged-in) file route; returns them.

    >>> sorted(allow_static_files())
    ['camera.js', 'plotly.min.js', 'timeline.css', 'timeline.js']

    This is what :func:`make_timeline` uses when no ``static_base`` is given: the files are
    then fetched from ``<gradio root>/gradio_api/file=<path>``, behind Gradio's ``auth``.
    """
    import gradio as gr

    files = static_files()
    gr.set_static_paths(list(files.values()))
    return files


def _js_on_load(config: dict) -> str:
    # No prop name may appear quoted here: gradio would take it for a custom event.
    cfg = json.dumps(config, separators=(",", ":"))
    return (
        "(function(element, props, watch){\n"
        f"var cfg = {cfg};\n"
        "var W = window.__nemeTimeline = window.__nemeTimeline || {scripts: {}, state: {}};\n"
        "var root = ((window.gradio_config && window.gradio_config.root) || '').replace(/\\/$/, '');\n"
        "function url(name){ return cfg.base === null ? root + '/gradio_api/file=' + cfg.paths[name]"
        " : cfg.base + '/' + name; }\n"
        "function load(name, tag){ var u = url(name); if (!W.scripts[u]) { W.scripts[u] = new Promise("
        "function(ok, fail){ var n = document.createElement(tag); if (tag === 'link') { n.rel = 'stylesheet';"
        " n.href = u; } else { n.src = u; } n.onload = function(){ ok(); }; n.onerror = function(){"
        " fail(new Error('cannot load ' + u)); }; document.head.appendChild(n); }); } return W.scripts[u]; }\n"
        "Promise.all([load('timeline.css', 'link'), window.Plotly ? null : load('plotly.min.js', 'script')])"
        ".then(function(){ return Promise.all([window.NemeTimeline ? null : load('timeline.js', "
        "'script'), !cfg.camera || window.NemeCamera ? null : load('camera.js', 'script')]); })"
        ".then(function(){ window.NemeTimeline.mount(element, props, watch, cfg); })"
        ".catch(function(e){ console.error(e); element.textContent = 'The timeline could not load: '"
        " + e.message; });\n"
        "})(element, props, watch);"
    )


def make_timeline(
    elem_id: str = "timeline",
    *,
    static_base: str | None = None,
    initial: Mapping[str, Any] | None = None,
    readonly: bool = False,
    camera: bool = False,
    **kwargs: Any,
):
    """The timeline component: a ``gr.HTML`` whose JavaScript draws the props with plotly.js.

    >>> timeline = make_timeline("timeline", static_base="/neme-static")  # inside gr.Blocks  # doctest: +SKIP

    Args:
        elem_id: the component's DOM id (also keys the page's state of the timeline).
        static_base: the URL prefix serving :func:`static_files` by name (e.g.
            ``"/neme-static"``, a route the app guards itself). None: Gradio's file route
            (:func:`allow_static_files` is called), which Gradio's ``auth`` covers.
        initial: props to start with (e.g. a :func:`timeline_payload`); usually they come
            from a load or selection handler instead.
        readonly: a replay: no label track or behaviour buttons; clicking or dragging on the
            lanes moves the cursor (only ``cursor`` and ``view`` events are sent).
        camera: attach the camera panel (``#neme-camera``, ``camera.js``) to this timeline:
            it shows the frame at the cursor, and scrubbing it moves the cursor.
        kwargs: passed to ``gr.HTML`` (``visible``, ``elem_classes``...).

    Wiring (a handler answering every event; ``timeline`` is also an output)::

        timeline.change(on_event, inputs=[timeline, state], outputs=[timeline, state],
                        trigger_mode="multiple", show_progress="hidden")

    ``trigger_mode="multiple"`` makes every event reach Python (the default ``always_last``
    of ``change`` would drop edits made while one is in flight) and ``show_progress="hidden"``
    keeps the timeline from dimming at each event. Return ``timeline_update({...})`` with only
    the props that changed, or ``gr.skip()``.
    """
    import gradio as gr

    if static_base is None:
        paths = {k: str(v) for k, v in allow_static_files().items()}
    else:
        static_files()
        paths = {}
        static_base = static_base.rstrip("/")
    config = {
        "elem_id": elem_id,
        "base": static_base,
        "paths": paths,
        "behaviours": [
            {"name": b.name, "label": b.label, "colour": b.colour, "hotkey": b.hotkey}
            for b in BEHAVIOURS
        ],
        "lane_keys": list(LANE_KEYS),
        "readonly": bool(readonly),
        "camera": bool(camera),
    }
    props: dict[str, str | None] = dict.fromkeys(PROPS)
    props.update(encode_props(initial or {}))
    return gr.HTML(
        value=None,
        html_template='<div class="nt-host"></div>',
        css_template="",
        js_on_load=_js_on_load(config),
        elem_id=elem_id,
        apply_default_css=False,
        container=False,
        padding=False,
        **props,
        **kwargs,
    )
