"""A recording's camera streams on disk: ``<recording file>.camera/<stream>.mp4`` and ``.json``.

Example:
    >>> import numpy as np, os, tempfile
    >>> from neme.camera.frames import FrameTable
    >>> from neme.camera.sidecar import list_streams, read_stream, write_stream
    >>> rec = os.path.join(tempfile.mkdtemp(), "s01.mcap")
    >>> _ = open(rec, "wb").write(b"a recording")
    >>> table = FrameTable(100.0 + np.arange(6) / 30.0, np.arange(6))
    >>> frames = ((k, np.full((32, 48, 3), 40 * k, np.uint8)) for k in range(6))
    >>> _ = write_stream(rec, "head", frames, table)
    >>> list_streams(rec)
    ['head']
    >>> stream = read_stream(rec, "head")
    >>> stream.size, len(stream.table), int(stream.table.frame_at(100.07))
    ((48, 32), 6, 2)

A stream is one camera's images as a video (:mod:`neme.camera.video`: H.264, a key frame every
half second, frame ``k`` of the video is row ``k`` of the table) and a JSON document beside it:

```
{"format": "neme.camera", "format_version": 1, "stream": "realsense_rgb", "kind": "rgb",
 "video": "realsense_rgb.mp4", "width": 640, "height": 480, "rate_hz": 30.0,
 "t_s": [...], "source_index": [...],        # each frame's time (log clock) and log number
 "recording": {"file": ..., "size": ..., "sha256_head_tail": ...},
 "source": {...}, "report": {...}, "created": "2026-12-22T10:00:00Z"}
```

``t_s`` are the frames' times on the recording's clock, strictly increasing, written with
Python's shortest round-trip repr (exact); ``recording`` is the fingerprint of the recording
file the stream belongs to (:func:`neme.io.labels.fingerprint`): a stream of another file (a
re-imported recording) is refused. The video is written first, the JSON last (both atomic): a
stream exists once its JSON does, and a video without one is an interrupted write, replaced at
the next. The recording itself is never touched.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from neme.camera.frames import CameraFramesError, FrameReport, FrameTable
from neme.camera.video import VideoError, VideoReader, write_video
from neme.errors import NemeError
from neme.io.atomic import atomic_file

FORMAT = "neme.camera"
FORMAT_VERSION = 1
SUFFIX = ".camera"
KINDS = ("rgb", "depth")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


class CameraError(NemeError, ValueError):
    """A camera stream that cannot be read or written (names the file and the field)."""


class CameraMismatchError(CameraError):
    """A stream written for another recording file (its fingerprint differs)."""


class StreamExistsError(CameraError, FileExistsError):
    """The stream exists and overwriting was not asked for."""


def camera_folder(recording_path: str | os.PathLike) -> Path:
    """``<recording file>.camera/``, beside the recording.

    >>> camera_folder("data/recordings/s01.mcap").as_posix()
    'data/recordings/s01.mcap.camera'
    """
    p = Path(recording_path)
    return p.with_name(p.name + SUFFIX)


def check_name(name: str) -> str:
    """A stream name is a file name: letters, digits, ``_ . -``, at most 64 characters."""
    if not isinstance(name, str) or not _NAME.match(name):
        raise CameraError(
            f"camera stream name {name!r}: use letters, digits, '_', '.', '-' (at most 64 "
            "characters, not starting with a dot)"
        )
    return name


@dataclass(frozen=True)
class CameraStream:
    """One camera stream of a recording: the frame table, the video, what the import found."""

    recording: Path
    name: str
    kind: str
    video_path: Path
    size: tuple[int, int]  # (width, height)
    rate_hz: float | None
    table: FrameTable
    report: FrameReport | None
    source: dict

    def open(self, **kw) -> VideoReader:
        """The stream's video, checked to hold one frame per row of the table."""
        reader = VideoReader(self.video_path, **kw)
        if len(reader) != len(self.table):
            reader.close()
            raise CameraError(
                f"{self.video_path}: the video has {len(reader)} frames, its table "
                f"{self.video_path.with_suffix('.json').name} {len(self.table)}"
            )
        return reader


def list_streams(recording_path: str | os.PathLike) -> list[str]:
    """The names of the recording's camera streams (those whose JSON exists), sorted."""
    folder = camera_folder(recording_path)
    if not folder.is_dir():
        return []
    return sorted(
        p.stem for p in folder.glob("*.json") if not p.name.startswith(".") and _NAME.match(p.stem)
    )


def _fail(path: Path, what: str) -> CameraError:
    return CameraError(f"{path}: {what}")


def _check_doc(doc, path: Path) -> None:
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise _fail(path, f'not a {FORMAT} document (no "format": "{FORMAT}")')
    fv = doc.get("format_version")
    if not (isinstance(fv, int) and not isinstance(fv, bool)):
        raise _fail(path, f"format_version: expected a whole number, got {fv!r}")
    if fv > FORMAT_VERSION:
        raise _fail(path, f"format_version {fv} is newer than this NeME understands")
    for key, typ in (("stream", str), ("kind", str), ("video", str), ("width", int),
                     ("height", int), ("t_s", list), ("source_index", list),
                     ("recording", dict)):  # fmt: skip
        v = doc.get(key)
        if not isinstance(v, typ) or isinstance(v, bool):
            raise _fail(path, f"{key}: expected {typ.__name__}, got {type(v).__name__}")
    if doc["kind"] not in KINDS:
        raise _fail(path, f"kind: expected one of {', '.join(KINDS)}, got {doc['kind']!r}")
    if Path(doc["video"]).name != doc["video"] or not doc["video"].endswith(".mp4"):
        raise _fail(path, f"video: expected a .mp4 file name beside it, got {doc['video']!r}")
    if len(doc["t_s"]) != len(doc["source_index"]):
        raise _fail(
            path, f"t_s ({len(doc['t_s'])}) and source_index ({len(doc['source_index'])}) differ"
        )
    for k, v in enumerate(doc["t_s"]):
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            raise _fail(path, f"t_s[{k}]: expected a finite number, got {v!r}")
    for k, v in enumerate(doc["source_index"]):
        if not isinstance(v, int) or isinstance(v, bool):
            raise _fail(path, f"source_index[{k}]: expected a whole number, got {v!r}")
    rate = doc.get("rate_hz")
    if rate is not None and not (isinstance(rate, (int, float)) and rate > 0):
        raise _fail(path, f"rate_hz: expected a positive number or null, got {rate!r}")


def read_stream(
    recording_path: str | os.PathLike, name: str, *, check_recording: bool = True
) -> CameraStream:
    """The stream ``name`` of a recording (its table checked; the video opened on demand).

    Raises:
        FileNotFoundError: no such stream (the streams there are listed).
        CameraError: a malformed document (file and field named); CameraMismatchError: the
            stream belongs to another recording file.
    """
    from neme.io.labels import fingerprint

    rec = Path(recording_path)
    path = camera_folder(rec) / f"{check_name(name)}.json"
    if not path.is_file():
        have = list_streams(rec)
        raise FileNotFoundError(
            f"{rec.name} has no camera stream {name!r}"
            + (f" (it has: {', '.join(have)})" if have else " (it has none)")
        )
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise _fail(path, f"not valid JSON ({e})") from None
    _check_doc(doc, path)
    if check_recording and rec.is_file():
        want = fingerprint(rec)
        got = doc["recording"]
        if {k: got.get(k) for k in want} != want:
            raise CameraMismatchError(
                f"{path}: this stream was written for another {rec.name} (size "
                f"{got.get('size')}, now {want['size']}); import the camera again"
            )
    try:
        table = FrameTable(np.array(doc["t_s"], dtype=np.float64), np.array(doc["source_index"]))
    except CameraFramesError as e:
        raise _fail(path, f"t_s: {e}") from None
    report = None
    if isinstance(doc.get("report"), dict):
        try:
            report = FrameReport.from_dict(doc["report"])
        except TypeError as e:
            raise _fail(path, f"report: {e}") from None
    video = path.parent / doc["video"]
    if not video.is_file():
        raise _fail(path, f"its video {doc['video']} is missing")
    return CameraStream(
        recording=rec,
        name=doc["stream"],
        kind=doc["kind"],
        video_path=video,
        size=(doc["width"], doc["height"]),
        rate_hz=doc.get("rate_hz"),
        table=table,
        report=report,
        source=doc.get("source") or {},
    )


def write_stream(
    recording_path: str | os.PathLike,
    name: str,
    frames: Iterable[tuple[int, np.ndarray]],
    table: FrameTable,
    *,
    kind: str = "rgb",
    report: FrameReport | None = None,
    source: dict | None = None,
    overwrite: bool = False,
    progress=None,
    **video,
) -> CameraStream:
    """Write a camera stream: ``frames``, ``(row, image)`` pairs ((H, W, 3) uint8 RGB) for rows
    of ``table`` in increasing order, as the video, then the JSON; returns it as read back.

    A row with no image in ``frames`` (one that could not be read) is left out of the stored
    table: the video's frame ``k`` is always the stored table's row ``k``. ``video`` goes to
    :func:`neme.camera.video.write_video` (``gop``, ``crf``, ``preset``).

    Raises:
        StreamExistsError: the stream exists and ``overwrite`` is False.
        CameraError: no recording, rows out of order or outside the table, no image at all,
            or an encoding failure.
    """
    from neme.io.labels import fingerprint
    from neme.recording import now_iso

    rec = Path(recording_path)
    if not rec.is_file():
        raise CameraError(f"{rec}: no such recording to add a camera stream to")
    if kind not in KINDS:
        raise CameraError(f"kind must be one of {', '.join(KINDS)}, not {kind!r}")
    folder = camera_folder(rec)
    doc_path = folder / f"{check_name(name)}.json"
    if doc_path.exists() and not overwrite:
        raise StreamExistsError(f"{doc_path} exists; pass overwrite=True to replace the stream")
    for left in (*folder.glob(f".{name}.mp4.*.tmp.mp4"), *folder.glob(f".{name}.json.*.tmp")):
        left.unlink(missing_ok=True)  # what a write that was killed left behind
    rows: list[int] = []

    def images():
        for row, img in frames:
            if not (0 <= row < len(table)) or (rows and row <= rows[-1]):
                raise CameraError(
                    f"{name}: frame rows must increase within 0-{len(table) - 1}, got {row} "
                    f"after {rows[-1] if rows else None}"
                )
            rows.append(int(row))
            yield img

    video_path = folder / f"{name}.mp4"
    try:
        write_video(video_path, images(), rate_hz=table.rate_hz or 30.0, progress=progress, **video)
    except VideoError as e:
        raise CameraError(str(e)) from e
    kept = FrameTable(table.t_s[rows], table.source_index[rows])
    with VideoReader(video_path) as v:
        width, height = v.size
    doc = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "stream": name,
        "kind": kind,
        "video": video_path.name,
        "width": width,
        "height": height,
        "rate_hz": kept.rate_hz,
        "t_s": kept.t_s.tolist(),
        "source_index": kept.source_index.tolist(),
        "recording": fingerprint(rec),
        "source": source or {},
        "report": report.to_dict() if report is not None else None,
        "created": now_iso(),
    }
    with atomic_file(doc_path, "w") as f:
        json.dump(doc, f, separators=(",", ":"))
    return read_stream(rec, name)


def read_streams(recording_path: str | os.PathLike) -> tuple[list[CameraStream], list[str]]:
    """Every stream of a recording that reads, and one line per stream that does not."""
    good, bad = [], []
    for name in list_streams(recording_path):
        try:
            good.append(read_stream(recording_path, name))
        except (CameraError, OSError) as e:
            bad.append(str(e))
    return good, bad
