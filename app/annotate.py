"""One browser tab's annotation of one recording: edits saved at once, conflicts kept safe.

Example:
    >>> from app.catalog import DataRoot
    >>> from app.annotate import AnnotationSession
    >>> s = AnnotationSession().open(DataRoot("data/demo"), "s01_session1", "ana")  # doctest: +SKIP
    >>> s.add(12.0, 15.0, "wave")            # seconds from the first frame; saved  # doctest: +SKIP
    True
    >>> s.status                                                                    # doctest: +SKIP
    'saved v1 12:03:11 UTC by ana'
    >>> s.undo(); s.redo(); s.export("csv")                                         # doctest: +SKIP
    PosixPath('/tmp/neme-labels-.../s01_session1.labels.csv')

An :class:`AnnotationSession` is a plain object the Gradio state holds (one per tab). Every
edit applies a :mod:`neme.segments` operation, pushes the new state on the undo stack and
**saves it immediately** (``LabelStore.save(expected_version=...)``): there is no save button.

**Times.** The session's methods take and :meth:`AnnotationSession.as_payload` gives times
in **seconds from the recording's first frame** (the timeline's axis, ``Recording.time``);
the segments themselves (:attr:`AnnotationSession.segments`, the sidecar) are on the
recording's clock. Bounds given to :meth:`~AnnotationSession.add`,
:meth:`~AnnotationSession.split` and (unless ``snap=False``) :meth:`~AnnotationSession.set_bounds`
are snapped to frames.

**Refusals.** An edit the library refuses (an overlap, an empty segment, no such index) does
not raise: it returns False, leaves the labels as they were, and sets :attr:`status` to
``"refused: <why>"`` (``status_kind == "refused"``). Edits that were applied return True.

**Conflicts.** If someone saved the recording's labels since this session loaded them, the save
raises nothing either: the edit stays in memory (unsaved, :attr:`dirty`), :attr:`status` says
``"conflict: ..."`` with their version and author, and the user chooses :meth:`reload` (take
theirs; the unsaved state stays one undo away) or :meth:`overwrite` (save mine as a new version
on top of theirs; theirs stays in the sidecar's history, so nothing is lost). Further edits
before that choice stay unsaved too.

**First open.** A recording with no sidecar starts with no labels, not with its ground truth,
unless ``open(..., start_from_ground_truth=True)``: then the recording's ground-truth segments
(the synthetic recordings have them) are saved as version 1.
"""

from __future__ import annotations

import math
import re
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from app.catalog import DataRoot
from neme import segments as sg
from neme.behaviours import BEHAVIOURS, behaviour
from neme.errors import NemeError
from neme.io.labels import LabelConflictError, LabelError, LabelState, labels_to_csv, labels_to_json
from neme.recording import Recording, Segment

#: Times more than this far outside the recording (s) are refused rather than clamped.
SLACK_S = 1.0
EXPORT_FORMATS = ("json", "csv")


class AnnotationError(NemeError, ValueError):
    """A session used wrongly: no recording open, no author, an unknown export format."""


@dataclass(frozen=True)
class Conflict:
    """Someone else's save that this session's unsaved state conflicts with."""

    their_version: int
    their_author: str
    their_saved_at: str
    my_base_version: int


def _when(iso: str) -> str:
    """``12:03:11 UTC`` for a time today (UTC), else ``2026-01-02 12:03:11 UTC``."""
    try:
        t = datetime.strptime(iso, "%Y-%m-%dT%H:%M:%SZ").replace(tzinfo=timezone.utc)
    except (TypeError, ValueError):
        return iso or "?"
    today = datetime.now(timezone.utc).date()
    return t.strftime("%H:%M:%S UTC" if t.date() == today else "%Y-%m-%d %H:%M:%S UTC")


def _t(x: object) -> str:
    """A time for history messages (``12.30``), or the value as given if it is not a number."""
    try:
        return f"{float(x):.2f}"
    except (TypeError, ValueError):
        return repr(x)


def _safe_name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("._") or "recording"


class AnnotationSession:
    """The labels of one recording being edited in one tab (see the module docstring).

    Create it empty (``AnnotationSession()``, e.g. as a Gradio state's initial value) and
    :meth:`open` a recording; opening another recording later replaces everything.
    """

    def __init__(self) -> None:
        self._export_dir: Path | None = None
        self._reset()

    def _reset(self) -> None:
        """Back to "no recording open" (the export folder is kept)."""
        self.root: DataRoot | None = None
        self.recording_id: str = ""
        self.author: str = ""
        self._stored: tuple[Segment, ...] = ()
        self.recording: Recording | None = None
        self.store = None
        self.blind = False
        self.read_only = False
        self.history = sg.EditHistory()
        self.conflict: Conflict | None = None
        self.suggestions: tuple[Segment, ...] = ()
        self.suggestion_source: str = ""
        self._segments: tuple[Segment, ...] = ()
        self._version = 0
        self._saved_at = ""
        self._saved_by = ""
        self._dirty = False
        self._status = "no recording open"
        self._status_kind = "closed"

    # opening ----------------------------------------------------------------------------------
    def open(
        self,
        root: DataRoot,
        recording_id: str,
        author: str,
        *,
        start_from_ground_truth: bool = False,
        blind: bool = False,
        read_only: bool = False,
    ) -> AnnotationSession:
        """Open ``recording_id`` of ``root`` for ``author``; returns the session.

        Args:
            root: the data root (recordings are chosen by id only).
            recording_id: an id from ``root.recordings()``.
            author: who edits (recorded on every segment and saved version).
            start_from_ground_truth: with no sidecar yet, save the recording's ground-truth
                segments as version 1 instead of starting from nothing (not in a blind pass:
                it would be the same for every annotator).
            blind: edit ``author``'s own blind pass of the recording
                (``<recording file>.passes/<author>.labels.json``) rather than its labels;
                the recording's labels and the other passes are not shown. A review merges
                the passes (:mod:`neme.review`).
            read_only: a viewer's session: the labels are shown, every edit is refused
                (``status`` says why) and nothing is ever saved.

        Raises:
            AnnotationError: no author.
            UnknownRecordingError: ``recording_id`` is not in the listing.
            CorruptLabelsError, LabelMismatchError: the sidecar cannot be used (it is kept).
        """
        if not isinstance(author, str) or not author.strip():
            raise AnnotationError(
                "an author name is needed to annotate (it is saved with every "
                "edit); got an empty one"
            )
        store = root.label_store(recording_id, annotator=author.strip() if blind else None)
        rec = root.read(recording_id)
        store.clean()  # leftovers of saves a crash interrupted
        state = store.load()
        self._reset()
        self.root, self.recording_id, self.author = root, recording_id, author.strip()
        self.recording, self.store, self.blind = rec, store, bool(blind)
        self.read_only = bool(read_only)
        self._take(state)
        self.history.reset(state.segments)
        mine = f"your blind pass ({self.author}; no one else's labels shown): " if blind else ""
        if state.version:
            self._set(
                "opened",
                f"{mine}opened v{state.version}, saved {_when(state.saved_at)} by "
                f"{state.author or 'someone'}",
            )
        elif start_from_ground_truth and rec.segments and not blind and not read_only:
            self._segments = tuple(rec.segments)
            self.history.reset(self._segments)
            self._save("started from the recording's ground truth")
        else:
            self._set("opened", f"{mine}no labels yet: nothing saved for this recording")
        return self

    @property
    def is_open(self) -> bool:
        return self.recording is not None

    def _require_open(self) -> Recording:
        if self.recording is None:
            raise AnnotationError("no recording is open: call open(root, recording_id, author)")
        return self.recording

    # state --------------------------------------------------------------------------------------
    @property
    def segments(self) -> tuple[Segment, ...]:
        """The labels as shown (sorted; on the recording's clock), saved or not."""
        return self._segments

    @property
    def version(self) -> int:
        """The saved version the shown labels are based on (0: nothing saved yet)."""
        return self._version

    @property
    def status(self) -> str:
        """What happened last, for people: ``"saved v7 12:03:11 UTC by ana"``, a conflict..."""
        return self._status

    @property
    def status_kind(self) -> str:
        """One word for the UI: closed, opened, saved, unchanged, refused, conflict, error,
        reloaded, suggested."""
        return self._status_kind

    @property
    def dirty(self) -> bool:
        """True when the shown labels are not saved (after a conflict or a failed save)."""
        return self._dirty

    @property
    def t0(self) -> float:
        """The recording's first timestamp (session times are relative to it)."""
        return float(self._require_open().timestamps[0])

    @property
    def coverage(self) -> float:
        """The fraction of frames the shown labels cover."""
        return sg.coverage(self._segments, self._require_open().timestamps)

    def _set(self, kind: str, text: str) -> None:
        self._status_kind, self._status = kind, text

    def _take(self, state: LabelState) -> None:
        self._segments = tuple(state.segments)
        self._stored = self._segments  # what the sidecar holds, as far as this session knows
        self._version, self._saved_at, self._saved_by = state.version, state.saved_at, state.author
        self._dirty, self.conflict = False, None

    def _abs(self, t: float, what: str) -> float:
        rec = self._require_open()
        try:
            v = float(t)
        except (TypeError, ValueError):
            raise sg.SegmentEditError(f"{what} must be a number of seconds, not {t!r}") from None
        end = rec.duration_s + sg.frame_period(rec.timestamps)
        if not math.isfinite(v) or v < -SLACK_S or v > end + SLACK_S:
            raise sg.SegmentEditError(
                f"{what} {v} s is outside the recording (0 to {end:.1f} s); session times are "
                "seconds from the first frame"
            )
        return self.t0 + v

    # saving ----------------------------------------------------------------------------------
    def _save(self, message: str, expected: int | None = None) -> bool:
        base = self._version if expected is None else expected
        try:
            st = self.store.save(
                self._segments, author=self.author, expected_version=base, message=message
            )
        except LabelConflictError as e:
            try:
                theirs = self.store.load()
                who, when = theirs.author or "someone", theirs.saved_at
            except (LabelError, OSError):
                who, when = "someone", ""
            self.conflict = Conflict(e.current_version, who, when, base)
            self._dirty = True
            self._set(
                "conflict",
                f"conflict: your edit is not saved: version {e.current_version} was saved "
                f"by {who} at {_when(when)} since you loaded version {base}; reload (take "
                "theirs; yours stays one undo away) or overwrite (save yours as a new "
                "version; theirs stays in the history)",
            )
            return False
        except (LabelError, OSError) as e:
            self._dirty = True
            self._set("error", f"error: not saved: {e}")
            return False
        self._take(st)
        self._set("saved", f"saved v{st.version} {_when(st.saved_at)} by {st.author}")
        return True

    def _refused_read_only(self) -> bool:
        if self.read_only:
            self._set("refused", f"refused: {self.author or 'you'} may look, not edit (a viewer)")
        return self.read_only

    def _edit(self, message: str, op: Callable[[tuple[Segment, ...]], tuple[Segment, ...]]) -> bool:
        self._require_open()
        if self._refused_read_only():
            return False
        try:
            new = op(self._segments)
        except sg.SegmentEditError as e:
            self._set("refused", f"refused: {e}")
            return False
        if new == self._segments:
            self._set("unchanged", f"nothing changed ({message})")
            return False
        self._segments = new
        self.history.push(new)
        self._save(message)
        return True

    def _seg(self, index: int) -> Segment | None:
        try:
            return self._segments[int(index)] if 0 <= int(index) < len(self._segments) else None
        except (TypeError, ValueError):
            return None

    def _desc(self, index: int) -> str:
        s = self._seg(index)
        if s is None:
            return f"segment {index}"
        return f"{s.behaviour} [{s.start_s - self.t0:.1f}, {s.end_s - self.t0:.1f}) s"

    # edits -----------------------------------------------------------------------------------
    def add(self, start: float, end: float, behaviour: str) -> bool:
        """Add a segment (snapped to frames; the two times in either order)."""
        ts = self._require_open().timestamps
        return self._edit(
            f"add {behaviour} [{_t(start)}, {_t(end)}) s",
            lambda s: sg.add(
                s,
                self._abs(start, "start"),
                self._abs(end, "end"),
                behaviour,
                author=self.author,
                timestamps=ts,
            ),
        )

    def set_bounds(self, index: int, start: float, end: float, *, snap: bool = True) -> bool:
        """Move or resize segment ``index``; ``snap=False`` keeps the exact numbers."""
        ts = self._require_open().timestamps
        message = f"move {self._desc(index)} to [{_t(start)}, {_t(end)}) s"
        return self._edit(
            message,
            lambda s: sg.set_bounds(
                s,
                index,
                self._abs(start, "start"),
                self._abs(end, "end"),
                author=self.author,
                timestamps=ts if snap else None,
                origin=self.t0,
            ),
        )

    def split(self, index: int, t: float) -> bool:
        """Cut segment ``index`` in two at ``t`` (snapped to a frame)."""
        ts = self._require_open().timestamps
        return self._edit(
            f"split {self._desc(index)} at {_t(t)} s",
            lambda s: sg.split(
                s, index, self._abs(t, "split time"), author=self.author, timestamps=ts
            ),
        )

    def merge(self, i: int, j: int, behaviour: str | None = None) -> bool:
        """Join segments ``i`` and ``j`` (adjacent, or with only unlabelled time between)."""
        self._require_open()
        return self._edit(
            f"merge {self._desc(i)} and {self._desc(j)}",
            lambda s: sg.merge(s, i, j, author=self.author, behaviour=behaviour, origin=self.t0),
        )

    def relabel(self, index: int, behaviour: str) -> bool:
        """Give segment ``index`` the behaviour ``behaviour`` (e.g. from a hotkey)."""
        self._require_open()
        return self._edit(
            f"relabel {self._desc(index)} as {behaviour}",
            lambda s: sg.relabel(s, index, behaviour, author=self.author),
        )

    def delete(self, index: int) -> bool:
        """Remove segment ``index``."""
        self._require_open()
        return self._edit(f"delete {self._desc(index)}", lambda s: sg.delete(s, index))

    def segment_at(self, t: float) -> int | None:
        """The index of the segment at ``t`` (seconds from the first frame), or None."""
        try:
            return sg.segment_at(self._segments, self._abs(t, "time"))
        except sg.SegmentEditError:
            return None

    # history ---------------------------------------------------------------------------------
    def undo(self) -> bool:
        """Go back to the previous state, and save it (as a new version)."""
        return self._step("undo")

    def redo(self) -> bool:
        """Re-apply the last undone state, and save it."""
        return self._step("redo")

    def _step(self, direction: str) -> bool:
        """Move through the history (``"undo"`` or ``"redo"``) and save the state reached."""
        self._require_open()
        if self._refused_read_only():
            return False
        state = getattr(self.history, direction)()
        if state is None:
            self._set("unchanged", f"nothing to {direction}")
            return False
        self._segments = state
        self._save(direction)
        return True

    def reload(self) -> bool:
        """Take the saved labels as they are now, discarding unsaved edits from view (they
        stay on the undo stack). Returns True."""
        self._require_open()
        lost = self._dirty
        state = self.store.load()
        self._take(state)
        self.history.push(state.segments)
        note = "; your unsaved edits are one undo away" if lost else ""
        self._set(
            "reloaded",
            f"reloaded v{state.version}, saved {_when(state.saved_at)} by "
            f"{state.author or 'someone'}{note}"
            if state.version
            else f"reloaded: nothing saved for this recording{note}",
        )
        return True

    def overwrite(self) -> bool:
        """Save the shown labels as a new version on top of whatever is saved now (after a
        conflict). The overwritten version stays in the sidecar's history."""
        self._require_open()
        if self._refused_read_only():
            return False
        if not self._dirty:
            self._set("unchanged", f"nothing to overwrite: v{self._version} is saved")
            return False
        current = self.store.load()
        return self._save(
            f"overwrite version {current.version} by {current.author or 'someone'}",
            expected=current.version,
        )

    # model suggestions -----------------------------------------------------------------------
    def suggest(self, checkpoint: str | Path, *, min_confidence: float = 0.0) -> bool:
        """Run NeME (``checkpoint``: a name from ``root.neme_checkpoints()``, or a Path) on the
        recording and keep its suggestions (runs of the most likely behaviour; those below
        ``min_confidence`` left out). Predictions are cached per (recording, checkpoint)."""
        rec = self._require_open()
        name = checkpoint.name if isinstance(checkpoint, Path) else str(checkpoint)
        try:
            preds = self.root.predictions(self.recording_id, checkpoint)
            self.suggestions = sg.suggestions_from_probabilities(
                rec.timestamps,
                preds.probabilities,
                preds.classes,
                min_confidence=min_confidence,
                checkpoint=name,
            )
        except (ValueError, LookupError, OSError) as e:
            self._set("error", f"error: no suggestions from {name}: {e}")
            return False
        self.suggestion_source = name
        self._set("suggested", f"{len(self.suggestions)} suggestion(s) from {name}")
        return True

    def clear_suggestions(self) -> None:
        """Forget the suggestions (the labels are not touched)."""
        self.suggestions, self.suggestion_source = (), ""

    def accept_suggestions(self, start: float | None = None, end: float | None = None) -> bool:
        """Take the suggestions within ``[start, end)`` (default: all) into the labels where
        nothing is labelled yet (existing segments are never changed), and save."""
        rec = self._require_open()
        if not self.suggestions:
            self._set("refused", "refused: no suggestions to accept; run NeME first")
            return False
        where = (
            "everywhere"
            if start is None and end is None
            else f"in [{_t(start) if start is not None else 'start'}, "
            f"{_t(end) if end is not None else 'end'}) s"
        )
        message = f"accept suggestions of {self.suggestion_source} {where}"
        ok = self._edit(
            message,
            lambda s: sg.accept(
                s,
                self.suggestions,
                None if start is None else self._abs(start, "start"),
                None if end is None else self._abs(end, "end"),
                author=self.author,
                timestamps=rec.timestamps,
            ),
        )
        if not ok and self._status_kind == "unchanged":
            self._set("unchanged", f"nothing to accept {where}: it is labelled already")
        return ok

    # output ----------------------------------------------------------------------------------
    def export(self, fmt: str) -> Path:
        """The shown labels as ``<id>.v<version>.labels.json`` or ``.csv`` in a temporary
        folder of this session (for a download button); returns the file. The CSV has the
        recording's clock (``start_s``, ``end_s``) and seconds since its first frame, as the
        page shows them (``start_rel_s``, ``end_rel_s``)."""
        self._require_open()
        fmt = str(fmt).lower().lstrip(".")
        if fmt not in EXPORT_FORMATS:
            raise AnnotationError(
                f"cannot export labels as {fmt!r}; formats: {', '.join(EXPORT_FORMATS)}"
            )
        if self._export_dir is None or not self._export_dir.is_dir():
            self._export_dir = Path(tempfile.mkdtemp(prefix="neme-labels-"))
        stem = _safe_name(self.recording_id) + (f".pass-{_safe_name(self.author)}" * self.blind)
        path = self._export_dir / f"{stem}.v{self._version}.labels.{fmt}"
        if fmt == "json":
            labels_to_json(self._segments, path)
        else:
            labels_to_csv(self._segments, path, t0=self.t0)
        return path

    def _seg_dict(self, k: int, s: Segment) -> dict:
        b = behaviour(s.behaviour)
        return {
            "index": k,
            "start": s.start_s - self.t0,
            "end": s.end_s - self.t0,
            "start_s": s.start_s,
            "end_s": s.end_s,
            "behaviour": s.behaviour,
            "label": b.label,
            "colour": b.colour,
            "source": s.source,
            "author": s.author,
            "created": s.created,
            "confidence": s.confidence,
        }

    def unsaved(self) -> list[int]:
        """The indices of the shown segments that are not saved (none unless an edit could not
        be saved: a conflict or an error), so that the page draws them apart.

        >>> AnnotationSession().unsaved()
        []
        """
        if not self._dirty:
            return []
        stored = set(self._stored)
        return [k for k, s in enumerate(self._segments) if s not in stored]

    def as_payload(self) -> dict:
        """Everything the annotation UI draws, JSON-ready.

        Keys: ``recording_id``, ``author``, ``t0`` (clock time of the first frame),
        ``duration_s``, ``frame_period_s``, ``frames``, ``version``, ``status``,
        ``status_kind``, ``dirty``, ``conflict`` (None or their version/author/saved_at),
        ``can_undo``, ``can_redo``, ``coverage`` (0-1), ``segments`` and ``suggestions``
        (``index, start, end`` in seconds from the first frame, ``start_s, end_s`` on the
        clock, ``behaviour, label, colour, source, author, created, confidence``),
        ``suggestion_source``, ``disagreements`` (``[start, end]`` from the first frame) and
        ``behaviours`` (``name, label, colour, hotkey``).
        """
        behaviours = [
            {"name": b.name, "label": b.label, "colour": b.colour, "hotkey": b.hotkey}
            for b in BEHAVIOURS
        ]
        if self.recording is None:
            return {
                "recording_id": "",
                "status": self._status,
                "status_kind": self._status_kind,
                "segments": [],
                "suggestions": [],
                "disagreements": [],
                "behaviours": behaviours,
            }
        rec, t0 = self.recording, self.t0
        c = self.conflict
        dis = (
            sg.disagreements(rec.timestamps, self._segments, self.suggestions)
            if self.suggestions
            else []
        )
        return {
            "recording_id": self.recording_id,
            "author": self.author,
            "t0": t0,
            "duration_s": rec.duration_s,
            "frame_period_s": sg.frame_period(rec.timestamps),
            "frames": len(rec),
            "version": self._version,
            "status": self._status,
            "status_kind": self._status_kind,
            "dirty": self._dirty,
            "conflict": None
            if c is None
            else {
                "their_version": c.their_version,
                "their_author": c.their_author,
                "their_saved_at": c.their_saved_at,
            },
            "can_undo": self.history.can_undo,
            "can_redo": self.history.can_redo,
            "coverage": self.coverage,
            "segments": [self._seg_dict(k, s) for k, s in enumerate(self._segments)],
            "suggestions": [self._seg_dict(k, s) for k, s in enumerate(self.suggestions)],
            "suggestion_source": self.suggestion_source,
            "disagreements": [[a - t0, b - t0] for a, b in dis],
            "behaviours": behaviours,
        }
