"""Versioned behaviour labels in a sidecar file beside the recording (never inside it).

Example:
    >>> import tempfile, os
    >>> from neme.recording import Segment
    >>> from neme.io.labels import LabelStore
    >>> rec = os.path.join(tempfile.mkdtemp(), "s01.mcap"); _ = open(rec, "wb").write(b"x")
    >>> store = LabelStore(rec)
    >>> store.load().version
    0
    >>> st = store.save([Segment(0.0, 2.0, "wave")], author="ana", expected_version=0)
    >>> st.version, os.path.basename(store.path)
    (1, 's01.mcap.labels.json')
    >>> st = store.save([], author="ana", expected_version=1, message="oops")
    >>> store.restore(1, author="ana", expected_version=2).segments[0].behaviour
    'wave'

The sidecar of ``<recording file>`` is ``<recording file>.labels.json`` (see ``data/README.md``).
It holds the current state (``version``, ``segments``) and every earlier state in ``history``,
so any state can be restored; a restore is itself a new version. Saves are atomic (temp file in
the same folder, fsync, rename, fsync of the folder) and optimistic: ``save`` takes the version
the editor started from and raises :class:`LabelConflictError` if someone saved in between.
A sidecar that does not parse is never overwritten: :class:`CorruptLabelsError` until the user
moves it aside.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import math
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from neme.io import NemeIOError
from neme.io.atomic import atomic_file
from neme.recording import Segment, first_overlap, now_iso

SUFFIX = ".labels.json"
PASSES_SUFFIX = ".passes"
FORMAT = "neme.labels"
FORMAT_VERSION = 1
_FINGERPRINT_BYTES = 1 << 20

try:  # POSIX advisory lock around read-check-write; other platforms rely on the version check
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None


class LabelError(NemeIOError):
    """Base class of label sidecar errors."""


class LabelConflictError(LabelError):
    """Someone saved the labels since you loaded them (``expected_version`` is stale)."""

    def __init__(self, message: str, *, current_version: int, expected_version: int) -> None:
        super().__init__(message)
        self.current_version = current_version
        self.expected_version = expected_version


class OverlapError(LabelError, ValueError):
    """Two segments of a state overlap in time."""


class CorruptLabelsError(LabelError):
    """A sidecar that is not valid labels JSON; it is kept untouched."""


class LabelMismatchError(LabelError):
    """The sidecar was made for another recording file (fingerprint differs)."""


def sidecar_path(recording_path: str | os.PathLike) -> Path:
    """``<recording file>.labels.json``, beside the recording."""
    p = Path(recording_path)
    return p.with_name(p.name + SUFFIX)


def _pass_file_name(annotator: str) -> str:
    """A file name for an annotator's pass: their name with anything but ``A-Za-z0-9._-``
    replaced, plus a short hash of the name when it had to change (so no two names collide)."""
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", annotator).strip("._") or "annotator"
    if safe != annotator:
        safe += "-" + hashlib.sha256(annotator.encode()).hexdigest()[:6]
    return safe + SUFFIX


def passes_folder(recording_path: str | os.PathLike) -> Path:
    """``<recording file>.passes/``: the blind passes of a recording, one sidecar each."""
    p = Path(recording_path)
    return p.with_name(p.name + PASSES_SUFFIX)


def pass_path(recording_path: str | os.PathLike, annotator: str) -> Path:
    """``<recording file>.passes/<annotator>.labels.json``: one annotator's blind pass."""
    if not isinstance(annotator, str) or not annotator.strip():
        raise LabelError("a blind pass belongs to an annotator; got an empty name")
    return passes_folder(recording_path) / _pass_file_name(annotator.strip())


def pass_annotators(recording_path: str | os.PathLike) -> list[str]:
    """The annotators with a blind pass of this recording (their names as saved), sorted.

    A pass sidecar that does not parse is skipped here (opening it says why)."""
    names = []
    for f in sorted(passes_folder(recording_path).glob("*" + SUFFIX)):
        try:
            doc = json.loads(f.read_text(encoding="utf-8"))
            name = doc.get("annotator") if isinstance(doc, dict) else None
        except (OSError, ValueError):
            continue
        if isinstance(name, str) and name:
            names.append(name)
    return sorted(names)


def fingerprint(recording_path: str | os.PathLike) -> dict:
    """Identity of a recording file: its size and a SHA-256 of its first and last MiB."""
    p = Path(recording_path)
    size = p.stat().st_size
    h = hashlib.sha256()
    with open(p, "rb") as f:
        h.update(f.read(_FINGERPRINT_BYTES))
        if size > _FINGERPRINT_BYTES:
            f.seek(max(size - _FINGERPRINT_BYTES, _FINGERPRINT_BYTES))
            h.update(f.read())
    return {"file": p.name, "size": size, "sha256_head_tail": h.hexdigest()}


@dataclass(frozen=True)
class LabelState:
    """One saved state of a recording's labels (version 0 = nothing saved yet)."""

    version: int = 0
    segments: tuple[Segment, ...] = ()
    saved_at: str = ""
    author: str = ""
    message: str = ""
    review: dict | None = None

    def to_dict(self) -> dict:
        d = {
            "version": self.version,
            "saved_at": self.saved_at,
            "author": self.author,
            "message": self.message,
            "segments": [s.to_dict() for s in self.segments],
        }
        if self.review is not None:
            d["review"] = self.review
        return d

    @classmethod
    def from_dict(cls, d: dict) -> LabelState:
        review = d.get("review")
        if review is not None and not isinstance(review, dict):
            raise ValueError(f"version {d.get('version')}: review must be an object")
        return cls(
            int(d["version"]),
            tuple(Segment.from_dict(s) for s in d.get("segments", [])),
            d.get("saved_at", ""),
            d.get("author", ""),
            d.get("message", ""),
            review,
        )


#: A sidecar larger than this is refused unread (a recording's labels are kilobytes).
MAX_SIDECAR_BYTES = 64 << 20
_SEGMENT_TEXT = ("behaviour", "source", "author", "created")


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _check_state(d, where: str) -> None:
    """One state (the current one or one of the history) of a sidecar; ValueError names the
    field (``history[3].segments[2].end_s``) and what is wrong with it."""
    if not isinstance(d, dict):
        raise ValueError(f"{where}: expected an object, got {type(d).__name__}")
    v = d.get("version")
    if not (isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 10**9):
        raise ValueError(f"{where}version: expected a whole number from 0 to 10^9, got {v!r}")
    for key in ("saved_at", "author", "message"):
        if not isinstance(d.get(key, ""), str):
            raise ValueError(f"{where}{key}: expected text, got {type(d[key]).__name__}")
    if d.get("review") is not None and not isinstance(d["review"], dict):
        raise ValueError(f"{where}review: expected an object, got {type(d['review']).__name__}")
    segs = d.get("segments", [])
    if not isinstance(segs, list):
        raise ValueError(f"{where}segments: expected a list, got {type(segs).__name__}")
    seen = []
    for k, seg in enumerate(segs):
        at = f"{where}segments[{k}]"
        if not isinstance(seg, dict):
            raise ValueError(f"{at}: expected an object, got {type(seg).__name__}")
        for key in ("start_s", "end_s"):
            if not _is_number(seg.get(key)):
                raise ValueError(f"{at}.{key}: expected a finite number, got {seg.get(key)!r}")
        if seg["start_s"] < 0:
            raise ValueError(f"{at}.start_s: {seg['start_s']} is before the clock's origin")
        if seg["end_s"] <= seg["start_s"]:
            raise ValueError(
                f"{at}: ends ({seg['end_s']}) at or before it starts ({seg['start_s']})"
            )
        for key in _SEGMENT_TEXT:
            if key in seg and not isinstance(seg[key], str):
                raise ValueError(f"{at}.{key}: expected text, got {type(seg[key]).__name__}")
        conf = seg.get("confidence")
        if conf is not None and not (_is_number(conf) and 0.0 <= conf <= 1.0):
            raise ValueError(f"{at}.confidence: expected null or a number in [0, 1], got {conf!r}")
        seen.append((seg["start_s"], seg["end_s"], k))
    seen.sort()
    for (a0, a1, i), (b0, b1, j) in zip(seen, seen[1:]):
        if b0 < a1 - 1e-9:
            what = "repeats" if (a0, a1) == (b0, b1) else "overlaps"
            raise ValueError(f"{where}segments[{max(i, j)}] {what} segments[{min(i, j)}]")


def check_document(doc) -> None:
    """Raise ValueError naming the field when ``doc`` is not a valid labels document (the
    format, its version, every state's version, texts and segments; see data/README.md)."""
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ValueError('not a neme.labels document (no "format": "neme.labels")')
    fv = doc.get("format_version", 0)
    if not (isinstance(fv, int) and not isinstance(fv, bool)):
        raise ValueError(f"format_version: expected a whole number, got {fv!r}")
    if fv > FORMAT_VERSION:
        raise ValueError(
            f"format_version {fv} is newer than this NeME understands ({FORMAT_VERSION})"
        )
    _check_state(doc, "")
    history = doc.get("history", [])
    if not isinstance(history, list):
        raise ValueError(f"history: expected a list, got {type(history).__name__}")
    for k, h in enumerate(history):
        _check_state(h, f"history[{k}].")


def check_overlaps(segments: Iterable[Segment]) -> list[Segment]:
    """The segments sorted by start; raises :class:`OverlapError` naming two that overlap."""
    segs = sorted(segments, key=lambda s: (s.start_s, s.end_s))
    pair = first_overlap(segs)
    if pair is not None:
        a, b = pair
        raise OverlapError(
            f"segments overlap: {a.behaviour} [{a.start_s:.3f}, {a.end_s:.3f}) s and "
            f"{b.behaviour} [{b.start_s:.3f}, {b.end_s:.3f}) s share "
            f"[{b.start_s:.3f}, {min(a.end_s, b.end_s):.3f}) s; shorten or remove one"
        )
    return segs


class LabelStore:
    """The labels of one recording file, kept in its sidecar.

    Args:
        recording_path: the recording (any format); it is only read, to fingerprint it.
        recording_id: stored in the sidecar (default: the recording file's stem).
        verify: raise :class:`LabelMismatchError` on load when the sidecar's fingerprint does
            not match the recording file (e.g. the recording was replaced).
        annotator: keep this annotator's **blind pass** instead of the recording's labels:
            ``<recording file>.passes/<annotator>.labels.json`` (:func:`pass_path`), same
            format and history, with ``"annotator"`` recorded in it. The passes are merged
            into the recording's labels by a review (:mod:`neme.review`).
    """

    def __init__(
        self,
        recording_path: str | os.PathLike,
        *,
        recording_id: str | None = None,
        verify: bool = True,
        annotator: str | None = None,
    ) -> None:
        self.recording_path = Path(recording_path)
        self.annotator = annotator.strip() if annotator is not None else None
        self.path = (
            sidecar_path(self.recording_path)
            if annotator is None
            else pass_path(self.recording_path, annotator)
        )
        self.recording_id = recording_id if recording_id is not None else self.recording_path.stem
        self.verify = verify

    # reading -------------------------------------------------------------------------------
    def _read(self) -> dict | None:
        try:
            raw = self.path.read_bytes()
        except FileNotFoundError:
            return None
        try:
            if len(raw) > MAX_SIDECAR_BYTES:
                raise ValueError(
                    f"{len(raw):,} bytes is more than a label sidecar holds "
                    f"({MAX_SIDECAR_BYTES:,} at most)"
                )
            try:
                text = raw.decode("utf-8")
            except UnicodeDecodeError as e:
                raise ValueError(
                    f"not UTF-8 text (byte 0x{raw[e.start]:02x} at position {e.start})"
                ) from None
            try:
                doc = json.loads(text)
            except RecursionError:
                raise ValueError("nested too deeply to be a labels document") from None
            check_document(doc)
            LabelState.from_dict(doc)
            for h in doc.get("history", []):
                LabelState.from_dict(h)
        except (ValueError, KeyError, TypeError) as e:
            raise CorruptLabelsError(
                f"label sidecar {self.path} is corrupted ({e}); it was left untouched and no "
                "label can be saved until you repair it or move it aside"
            ) from e
        return doc

    def _check_fingerprint(self, doc: dict) -> None:
        if not self.verify or not self.recording_path.exists():
            return
        want = doc.get("recording", {})
        if not want.get("sha256_head_tail"):
            return
        got = fingerprint(self.recording_path)
        if (want.get("size"), want.get("sha256_head_tail")) != (
            got["size"],
            got["sha256_head_tail"],
        ):
            raise LabelMismatchError(
                f"label sidecar {self.path} was made for a different file than "
                f"{self.recording_path} (size {want.get('size')} vs {got['size']}, or contents "
                "differ); move the sidecar aside, or use LabelStore(..., verify=False)"
            )

    def load(self) -> LabelState:
        """The current state (version 0 with no segments when there is no sidecar)."""
        doc = self._read()
        if doc is None:
            return LabelState()
        self._check_fingerprint(doc)
        return LabelState.from_dict(doc)

    def history(self) -> list[LabelState]:
        """Every saved state, oldest first, the current one last."""
        doc = self._read()
        if doc is None:
            return []
        return [LabelState.from_dict(h) for h in doc.get("history", [])] + [
            LabelState.from_dict(doc)
        ]

    # writing -------------------------------------------------------------------------------
    def save(
        self,
        segments: Iterable[Segment],
        *,
        author: str,
        expected_version: int,
        message: str = "",
        review: dict | None = None,
    ) -> LabelState:
        """Save ``segments`` as the next version, atomically.

        Args:
            segments: the complete new state (not a diff).
            author: who saves.
            expected_version: the version the edit started from (0 for a first save).
            message: a note kept in the history.
            review: a review decision this version records (:mod:`neme.review`).

        Raises:
            LabelConflictError: the sidecar's version is not ``expected_version``.
            OverlapError: two segments overlap.
            CorruptLabelsError: the existing sidecar does not parse (it is kept).
        """
        segs = tuple(check_overlaps(segments))
        with self._lock():
            self._remove_leftovers()
            doc = self._read()
            current = LabelState.from_dict(doc) if doc is not None else LabelState()
            if current.version != expected_version:
                raise LabelConflictError(
                    f"labels of {self.recording_path.name} were saved as version "
                    f"{current.version} by {current.author or 'someone'} at "
                    f"{current.saved_at or '?'} since you loaded version {expected_version}; "
                    "reload, merge your edits, and save again (nothing was written)",
                    current_version=current.version,
                    expected_version=expected_version,
                )
            hist = list(doc.get("history", [])) if doc is not None else []
            if doc is not None:
                hist.append(current.to_dict())
            new = LabelState(current.version + 1, segs, now_iso(), author, message, review)
            rec = (
                fingerprint(self.recording_path)
                if self.recording_path.exists()
                else {"file": self.recording_path.name}
            )
            out = {
                "format": FORMAT,
                "format_version": FORMAT_VERSION,
                "recording_id": self.recording_id,
                **({"annotator": self.annotator} if self.annotator is not None else {}),
                "recording": rec,
                **new.to_dict(),
                "history": hist,
            }
            _atomic_write(self.path, json.dumps(out, indent=1, ensure_ascii=False) + "\n")
        return new

    def restore(self, version: int, *, author: str, expected_version: int) -> LabelState:
        """Make the state of ``version`` current again, as a new version."""
        states = {s.version: s for s in self.history()}
        if version not in states:
            raise LabelError(f"{self.path}: no saved version {version}; versions: {sorted(states)}")
        return self.save(
            states[version].segments,
            author=author,
            expected_version=expected_version,
            message=f"restore version {version}",
        )

    def leftovers(self) -> list[Path]:
        """Temporary files of saves that were interrupted (a killed process leaves its
        ``.<sidecar>.<random>.tmp``; the sidecar itself is never half written)."""
        folder = self.path.parent
        if not folder.is_dir():
            return []
        return sorted(folder.glob(f".{self.path.name}.*.tmp"))

    def _remove_leftovers(self) -> int:
        """Remove :meth:`leftovers` (under the save lock, so no save of ours is writing one)."""
        gone = 0
        for p in self.leftovers():
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
                gone += 1
        return gone

    def clean(self) -> int:
        """Remove the temporary files of interrupted saves; returns how many. Called on every
        save; the app calls it when a recording is opened."""
        if not self.leftovers():
            return 0
        with self._lock():
            return self._remove_leftovers()

    @contextlib.contextmanager
    def _lock(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)  # a pass's folder, on first save
        if fcntl is None:
            yield
            return
        lock = self.path.with_name(self.path.name + ".lock")
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            yield
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)


def _atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temp file in the same folder, fsync, rename)."""
    with atomic_file(path, "w") as f:
        f.write(text)


# export ------------------------------------------------------------------------------------
_CSV_FIELDS = ("start_s", "end_s", "behaviour", "source", "author", "created", "confidence")


def _segments_of(labels: LabelState | Sequence[Segment]) -> list[Segment]:
    return list(labels.segments if isinstance(labels, LabelState) else labels)


def labels_to_json(
    labels: LabelState | Sequence[Segment], path: str | os.PathLike | None = None
) -> str:
    """The segments as a JSON list of segment dicts (written to ``path`` if given)."""
    text = json.dumps([s.to_dict() for s in _segments_of(labels)], indent=1) + "\n"
    if path is not None:
        _atomic_write(Path(path), text)
    return text


def labels_to_csv(
    labels: LabelState | Sequence[Segment],
    path: str | os.PathLike | None = None,
    t0: float | None = None,
) -> str:
    """The segments as CSV with columns start_s,end_s,behaviour,source,author,created,confidence
    (times on the recording's clock); with ``t0`` (its first frame) also ``start_rel_s`` and
    ``end_rel_s``, seconds since the first frame, as the app shows them."""
    fields = _CSV_FIELDS if t0 is None else (*_CSV_FIELDS, "start_rel_s", "end_rel_s")
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    w.writeheader()
    for s in _segments_of(labels):
        d = s.to_dict()
        d["start_s"], d["end_s"] = repr(float(s.start_s)), repr(float(s.end_s))
        d["confidence"] = "" if s.confidence is None else repr(float(s.confidence))
        if t0 is not None:
            d["start_rel_s"] = f"{s.start_s - t0:.3f}"
            d["end_rel_s"] = f"{s.end_s - t0:.3f}"
        w.writerow({k: d[k] for k in fields})
    text = buf.getvalue()
    if path is not None:
        _atomic_write(Path(path), text)
    return text
