"""The data root as the app sees it: recordings chosen by id, their labelling progress, checkpoints.

Example:
    >>> from app.catalog import DataRoot
    >>> data = DataRoot("data/demo")                                   # doctest: +SKIP
    >>> [(e.id, round(e.progress, 2)) for e in data.recordings()][:2]   # doctest: +SKIP
    [('s01_session1', 0.0), ('s01_session2', 0.35)]
    >>> rec = data.read("s01_session1")                                # doctest: +SKIP
    >>> data.neme_checkpoints()                                        # doctest: +SKIP
    [('lstm_L32', PosixPath('data/demo/neme/lstm_L32'))]

Security rule: a recording is chosen by its **id** from :meth:`DataRoot.recordings`, never by a
path typed in; :meth:`DataRoot.path_of` refuses anything else (``"../x"``, ``"/etc/passwd"``)
with :class:`UnknownRecordingError`. Checkpoints likewise are chosen by name from
:meth:`DataRoot.neme_checkpoints`.

The layout is :class:`neme.workspace.Workspace`'s (``data/README.md``): every
``recordings/*.mcap`` is listed (a recording's id is the id in its ``neme.recording``
metadata, else the file name without ``.mcap``), with label sidecars ``<file>.labels.json``
beside them; subjects and splits come from the manifest (``dataset.json``) by the workspace's
split rule, and NeME checkpoints are the workspace's classifiers (``neme/<name>/`` and
``runs/**``). Listings are cached by file identity (mtime, size, inode), so they are cheap to
call on every refresh; a saved sidecar shows up at once (saves replace the file). One
:class:`DataRoot` is shared by every browser tab (copying it returns the same object).
"""

from __future__ import annotations

import logging
import math
import os
import threading
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from neme.errors import NemeError
from neme.io import NemeIOError
from neme.io.labels import CorruptLabelsError, LabelError, LabelState, LabelStore, sidecar_path
from neme.recording import CANONICAL_RATE_HZ, Recording
from neme.segments import coverage
from neme.workspace import ManifestError, UnknownClassifierError, Workspace

log = logging.getLogger(__name__)

_StatKey = tuple[int, int, int]


#: What the listing says of a link that leads out of the data root.
OUTSIDE = "a link to a file outside the data root: not opened"


class DataRootError(NemeError, ValueError):
    """A data root that does not exist or is not a folder."""


class UnknownRecordingError(NemeError, LookupError):
    """A recording id that is not in the data root's listing (ids only, never paths)."""


class UnknownCheckpointError(NemeError, LookupError):
    """A checkpoint name that is not in the data root's listing."""


@dataclass(frozen=True)
class RecordingEntry:
    """One recording of the data root, as listed.

    ``duration_s`` and ``frames`` (at the canonical 10 Hz) come from the MCAP summary (None
    when it has none); ``progress`` is the fraction of those frames the saved labels cover (0
    without a sidecar); ``last_editor``, ``last_saved`` and ``version`` describe the sidecar's
    current state (``""``, ``""``, 0 without one); ``problem`` says what is wrong with the file
    or its sidecar, if anything.
    """

    id: str
    path: Path
    duration_s: float | None
    frames: int | None
    progress: float
    last_editor: str
    last_saved: str
    version: int
    subject: str = ""
    split: str = ""
    problem: str = ""


@dataclass(frozen=True)
class _Info:
    id: str
    start_s: float | None
    duration_s: float | None
    subject: str
    problem: str


def _stat_key(path: Path) -> _StatKey | None:
    try:
        st = path.stat()
    except OSError:
        return None
    return (st.st_mtime_ns, st.st_size, st.st_ino)


def _frames(duration_s: float | None) -> int | None:
    """Frames of a recording of ``duration_s`` once resampled to 10 Hz (as read_recording does)."""
    if duration_s is None or not math.isfinite(duration_s):
        return None
    return int(np.floor(duration_s * CANONICAL_RATE_HZ + 1e-9)) + 1


class DataRoot:
    """The recordings, labels and checkpoints under one data root folder.

    Args:
        root: the data root folder.
        max_recordings: how many read recordings to keep in memory (least recently used first
            out).
        max_predictions: how many (recording, checkpoint) predictions to keep in memory.

    Raises:
        DataRootError: ``root`` is not an existing folder.
    """

    def __init__(
        self,
        root: str | os.PathLike | Workspace,
        *,
        max_recordings: int = 4,
        max_predictions: int = 8,
    ) -> None:
        self.workspace = root if isinstance(root, Workspace) else Workspace(root)
        self.root = self.workspace.root
        if not self.root.is_dir():
            raise DataRootError(f"data root {self.root} does not exist or is not a folder")
        self.max_recordings = int(max_recordings)
        self.max_predictions = int(max_predictions)
        self._lock = threading.RLock()
        self._infos: dict[Path, tuple[_StatKey, _Info]] = {}
        self._labels: dict[Path, tuple[_StatKey | None, LabelState | None, str]] = {}
        self._warned: set[tuple[Path, str]] = set()
        self._real_root = self.root.resolve()
        self._broken: dict[Path, tuple[_StatKey | None, str]] = {}  # files that failed to read
        self._reads: OrderedDict[str, tuple[_StatKey, Recording]] = OrderedDict()
        self._preds: OrderedDict[tuple, object] = OrderedDict()
        self._places: tuple[_StatKey | None, dict] | None = None  # the manifest's, by its key
        # the last listing: the recordings folder's key, and id -> (file, its key)
        self._index: tuple[_StatKey | None, dict[str, tuple[Path, _StatKey]]] = (None, {})

    def __deepcopy__(self, memo: dict) -> DataRoot:
        return self  # one catalog shared by every tab (its caches are guarded by a lock)

    def __copy__(self) -> DataRoot:
        return self

    def __repr__(self) -> str:
        return f"DataRoot({str(self.root)!r})"

    # recordings ------------------------------------------------------------------------------
    def _info(self, path: Path, key: _StatKey) -> _Info:
        hit = self._infos.get(path)
        if hit is not None and hit[0] == key:
            return hit[1]
        from neme.io.mcap import recording_info

        try:
            info = recording_info(path)
            meta = info.get("metadata") or {}
            if info.get("joint_start_s") is not None:
                start = info["joint_start_s"]
                dur = info["joint_end_s"] - start
            else:
                start, dur = float(info["start_s"]), float(info["duration_s"])
            out = _Info(
                str(meta.get("id") or path.stem), start, dur, str(meta.get("subject") or ""), ""
            )
        except (NemeIOError, ValueError, OSError, KeyError) as e:
            out = _Info(path.stem, None, None, "", f"no summary: {e}")
        self._infos[path] = (key, out)
        return out

    def _real(self, path: Path) -> Path | None:
        """``path`` with its links followed (None for a loop of links)."""
        try:
            return path.resolve()
        except (OSError, RuntimeError):
            return None

    def _inside(self, path: Path) -> bool:
        """Whether ``path``, links followed, is a file under the data root."""
        real = self._real(path)
        return real is not None and real.is_relative_to(self._real_root)

    def _side_inside(self, path: Path) -> bool:
        """Whether the labels sidecar of ``path`` (a recording inside the root) is inside too:
        it shares the recording's folder, so only a link of its own can lead out."""
        side = sidecar_path(path)
        return not side.is_symlink() or self._inside(side)

    def _label_state(self, path: Path) -> tuple[LabelState | None, str]:
        """The labels of ``path``, a recording inside the data root."""
        side = sidecar_path(path)
        if not self._side_inside(path):
            return None, f"labels sidecar {side.name}: {OUTSIDE}"
        key = _stat_key(side)
        hit = self._labels.get(path)
        if hit is not None and hit[0] == key:
            return hit[1], hit[2]
        if key is None:
            state, problem = LabelState(), ""
        else:
            try:
                state, problem = LabelStore(path, verify=False).load(), ""
            except CorruptLabelsError:
                state, problem = None, f"labels sidecar {side.name} is corrupted"
            except (LabelError, OSError) as e:
                state, problem = None, str(e)
        self._labels[path] = (key, state, problem)
        return state, problem

    def _manifest_places(self) -> dict[Path, tuple[str, str]]:
        """File -> (subject, split) of the recordings the manifest lists (by the workspace's
        split rule); empty without a manifest, or with one that is not valid (logged once per
        version of the manifest). Read again only when the manifest changes."""
        ws = self.workspace
        key = _stat_key(ws.manifest_path) if ws.has_manifest() else None
        if self._places is not None and self._places[0] == key:
            return self._places[1]
        places: dict[Path, tuple[str, str]] = {}
        if key is not None:
            try:
                places = {
                    (self.root / e.path).resolve(): (e.subject, ws.split_of(e) or "")
                    for e in ws.recordings()
                }
            except (ManifestError, NemeIOError, OSError) as e:
                log.warning("%s: subjects and splits not shown (%s)", ws.manifest_path, e)
        self._places = (key, places)
        return places

    def recordings(self) -> list[RecordingEntry]:
        """Every ``recordings/*.mcap`` of the root, sorted by id (see :class:`RecordingEntry`).

        Two files claiming the same id are listed by their file names instead. Subject and
        split are the manifest's (the file's own subject when the manifest does not list it).
        """
        files = self.workspace.recording_files()
        places = self._manifest_places()
        with self._lock:
            infos = []
            for p in files:
                key = _stat_key(p)
                if key is None:
                    continue
                real = self._real(p)
                if real is None or not real.is_relative_to(self._real_root):
                    # a link out of the root: never opened, never named
                    infos.append((p, key, real, _Info(p.stem, None, None, "", OUTSIDE)))
                    continue
                infos.append((p, key, real, self._info(p, key)))
            counts: dict[str, int] = {}
            for *_, info in infos:
                counts[info.id] = counts.get(info.id, 0) + 1
            entries, used, index = [], set(), {}
            for p, key, real, info in infos:
                rid = info.id if counts[info.id] == 1 else p.stem
                while rid in used:
                    rid = f"{rid}~"
                used.add(rid)
                if rid != info.id and (p, rid) not in self._warned:  # once, not every listing
                    self._warned.add((p, rid))
                    log.warning(
                        "%s: id %r is used by several recordings; listed as %r", p, info.id, rid
                    )
                state, problem = self._label_state(p) if info.problem != OUTSIDE else (None, "")
                broken = self._broken.get(p)
                if broken is not None and broken[0] == key:
                    problem = "; ".join(x for x in (f"cannot be read: {broken[1]}", problem) if x)
                frames = _frames(info.duration_s)
                progress = 0.0
                if state is not None and state.segments and frames and info.start_s is not None:
                    grid = info.start_s + np.arange(frames) / CANONICAL_RATE_HZ
                    progress = coverage(state.segments, grid)
                state = state or LabelState()
                subject, split = places.get(real, (info.subject, ""))
                index[rid] = (p, key)
                entries.append(
                    RecordingEntry(
                        rid,
                        p,
                        info.duration_s,
                        frames,
                        progress,
                        state.author,
                        state.saved_at,
                        state.version,
                        subject,
                        split,
                        "; ".join(x for x in (info.problem, problem) if x),
                    )
                )
            self._index = (_stat_key(self.workspace.recordings_dir), index)
        return sorted(entries, key=lambda e: e.id)

    def ids(self) -> list[str]:
        """The recording ids, sorted."""
        return [e.id for e in self.recordings()]

    def entry(self, recording_id: str) -> RecordingEntry:
        """The listing entry of ``recording_id``.

        Raises:
            UnknownRecordingError: not an id of the listing (paths are never accepted).
        """
        entries = self.recordings()
        if isinstance(recording_id, str):
            for e in entries:
                if e.id == recording_id:
                    return e
        known = [e.id for e in entries]
        shown = ", ".join(known[:20]) + (f", ... ({len(known)} in all)" if len(known) > 20 else "")
        shown = shown or "none (recordings/ holds no .mcap file)"
        raise UnknownRecordingError(
            f"no recording {recording_id!r} in {self.root}: recordings are chosen by id from "
            f"the listing, never by path; known ids: {shown}"
        )

    def path_of(self, recording_id: str) -> Path:
        """The file of the recording ``recording_id`` (only ids from :meth:`recordings`).

        >>> DataRoot("data/demo").path_of("s01_session1")           # doctest: +SKIP
        PosixPath('data/demo/recordings/s01_session1.mcap')

        Raises:
            UnknownRecordingError: naming the known ids.

        The last listing answers as long as the recordings folder and the file are unchanged
        (no file added, removed, renamed or rewritten since); else the folder is listed again.
        """
        with self._lock:
            folder_key, index = self._index
            hit = index.get(recording_id) if isinstance(recording_id, str) else None
        if (
            hit is not None
            and folder_key is not None
            and folder_key == _stat_key(self.workspace.recordings_dir)
            and hit[1] == _stat_key(hit[0])
        ):
            return hit[0]
        return self.entry(recording_id).path

    def read(self, recording_id: str) -> Recording:
        """The recording at the canonical 10 Hz (cached: the last few read stay in memory).

        Raises:
            DataRootError: the file is a link to a file outside the data root (never opened).
        """
        path = self.path_of(recording_id)
        if not self._inside(path) or not self._side_inside(path):
            raise DataRootError(f"recording {recording_id}: {OUTSIDE}")
        from neme.io.mcap import read_recording

        key = _stat_key(path)
        with self._lock:
            hit = self._reads.get(recording_id)
            if hit is not None and hit[0] == key:
                self._reads.move_to_end(recording_id)
                return hit[1]
        try:
            rec = read_recording(path)
        except NemeError as e:  # listed as broken from now on (until the file changes)
            with self._lock:
                self._broken[path] = (key, str(e))
            raise
        if rec.meta.id != recording_id:
            import dataclasses

            rec = dataclasses.replace(rec, meta=dataclasses.replace(rec.meta, id=recording_id))
        with self._lock:
            self._reads[recording_id] = (key, rec)
            self._reads.move_to_end(recording_id)
            while len(self._reads) > self.max_recordings:
                self._reads.popitem(last=False)
        return rec

    def label_store(self, recording_id: str, annotator: str | None = None) -> LabelStore:
        """The label sidecar of ``recording_id`` (verifying it belongs to the file), or with
        ``annotator`` that annotator's blind pass of it."""
        return LabelStore(
            self.path_of(recording_id), recording_id=recording_id, annotator=annotator
        )

    # checkpoints -----------------------------------------------------------------------------
    def neme_checkpoints(self) -> list[tuple[str, Path]]:
        """NeME classifier checkpoints as ``(name, folder)``: the workspace's classifiers
        (:meth:`neme.workspace.Workspace.classifiers`: ``<root>/neme/<name>/`` named ``<name>``,
        then every checkpoint under ``<root>/runs/`` named ``runs/<slug>``)."""
        return [(c.name, c.path) for c in self.workspace.classifiers()]

    def checkpoint_path(self, name: str) -> Path:
        """The folder of the checkpoint called ``name`` in :meth:`neme_checkpoints`.

        Raises:
            UnknownCheckpointError: naming the known checkpoints.
        """
        try:
            return self.workspace.classifier(name).path
        except UnknownClassifierError as e:
            raise UnknownCheckpointError(str(e)) from None

    def predictions(self, recording_id: str, checkpoint: str | Path):
        """NeME's per-frame probabilities (:class:`neme.classifier.predict.Predictions`) for a recording.

        ``checkpoint`` is a name from :meth:`neme_checkpoints`, or a :class:`~pathlib.Path`
        to a checkpoint folder for scripted use (a string is never taken as a path). A
        predictions file beside the recording is used when it was made by the same weights for
        the same frames; otherwise NeME runs (nothing is written). Results are cached.
        """
        from neme.classifier.predict import Predictor, predictions_path, read_predictions

        folder = checkpoint if isinstance(checkpoint, Path) else self.checkpoint_path(checkpoint)
        rec = self.read(recording_id)
        from neme.classifier.models.checkpoint import CONFIG

        cfg_path = folder / CONFIG
        cfg = self.workspace.classifier_config(folder)
        sha = (cfg.get("weights") or {}).get("sha256")
        key = (
            recording_id,
            _stat_key(self.path_of(recording_id)),
            str(folder.resolve()),
            _stat_key(cfg_path),
        )
        with self._lock:
            if key in self._preds:
                self._preds.move_to_end(key)
                return self._preds[key]
        preds = None
        cached = predictions_path(self.path_of(recording_id), folder)
        if sha and cached.is_file():
            try:
                p = read_predictions(cached)
                if (
                    p.checkpoint.get("weights_sha256") == sha
                    and len(p.timestamps) == len(rec)
                    and np.allclose(p.timestamps, rec.timestamps, rtol=0, atol=1e-6)
                ):
                    preds = p
            except (ValueError, OSError) as e:
                log.warning("ignoring predictions file %s: %s", cached, e)
        if preds is None:
            preds = Predictor.from_checkpoint(folder).predict_recording(rec)
        with self._lock:
            self._preds[key] = preds
            while len(self._preds) > self.max_predictions:
                self._preds.popitem(last=False)
        return preds

    # display ---------------------------------------------------------------------------------
    def table(self):
        """The listing as a pandas DataFrame for display: id, subject, split, duration (s),
        progress (%), version, last editor, saved, problem."""
        import pandas as pd

        rows = [
            {
                "id": e.id,
                "subject": e.subject,
                "split": e.split,
                "duration (s)": None if e.duration_s is None else round(e.duration_s, 1),
                "progress (%)": round(100.0 * e.progress, 1),
                "version": e.version,
                "last editor": e.last_editor,
                "saved": e.last_saved,
                "problem": e.problem,
            }
            for e in self.recordings()
        ]
        cols = [
            "id",
            "subject",
            "split",
            "duration (s)",
            "progress (%)",
            "version",
            "last editor",
            "saved",
            "problem",
        ]
        return pd.DataFrame(rows, columns=cols)
