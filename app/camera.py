"""The camera panel's server side: a recording's streams and the frame shown at a cursor, as JPEG.

Example:
    >>> from app.camera import CameraFrames
    >>> # frames = CameraFrames(DataRoot("data/demo"))
    >>> # frames.streams("s01_session1")[0]["name"]
    >>> # 'head_rgb'
    >>> # shot = frames.frame("s01_session1", "head_rgb", t_s=12.25)
    >>> # shot.frame, shot.t_s, len(shot.jpeg)      # the latest frame at or before 12.25 s
    >>> # (122, 12.2, 9211)

The page asks ``/camera/<recording>`` for the streams (none: the panel stays hidden) and
``/camera/<recording>/<stream>?t=<seconds from the recording's first frame>`` (or ``&frame=k``)
for a frame: the JPEG of the frame whose time is the latest at or before ``t``
(:meth:`neme.camera.frames.FrameTable.frame_at`), its number, time and log frame number in
the response's headers. Recordings are named by id (:class:`app.catalog.DataRoot`), streams by
name; files outside the data root are never opened.

Decoding is the reader's (:class:`neme.camera.video.VideoReader`: a seek decodes at most half a
second of video, playing and scrubbing forwards continue the decoder); the readers of the
last few streams stay open, and the last JPEGs are kept, so scrubbing back and forth over the
same frames costs nothing.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.catalog import OUTSIDE, DataRoot, DataRootError
from neme.camera.sidecar import (
    CameraError,
    CameraStream,
    camera_folder,
    list_streams,
    read_stream,
)
from neme.camera.video import VideoError, VideoReader, encode_jpeg

OPEN_READERS = 6
JPEG_CACHE = 512


@dataclass(frozen=True)
class Shot:
    """One frame as the panel shows it."""

    jpeg: bytes
    frame: int  # row of the stream's table (the video's frame number)
    n_frames: int
    t_s: float  # its time, seconds from the recording's first frame
    source_index: int  # the log's frame number


class CameraFrames:
    """The camera streams of a data root's recordings, frame by frame (module docstring)."""

    def __init__(self, data: DataRoot, *, open_readers: int = OPEN_READERS) -> None:
        self.data = data
        self._lock = threading.Lock()
        self._streams: OrderedDict[tuple, tuple[CameraStream, VideoReader | None]] = OrderedDict()
        self._jpegs: OrderedDict[tuple, bytes] = OrderedDict()
        self._open_readers = open_readers

    def _path(self, recording_id: str) -> Path:
        path = self.data.path_of(recording_id)
        folder = camera_folder(path)
        if folder.exists() and not self.data._inside(folder):
            raise DataRootError(f"recording {recording_id}: its camera folder {OUTSIDE}")
        return path

    def _t0(self, recording_id: str) -> float:
        return float(self.data.read(recording_id).timestamps[0])

    def streams(self, recording_id: str) -> list[dict]:
        """The recording's streams for the page: name, kind, size, frames, rate, the first and
        last frame's time (seconds from the recording's first frame) and the import's problems;
        a stream that cannot be read is listed with its ``error``."""
        path = self._path(recording_id)
        out = []
        for name in list_streams(path):
            try:
                st = self._stream(recording_id, path, name)
            except (CameraError, OSError) as e:
                out.append({"name": name, "error": str(e)})
                continue
            t0 = self._t0(recording_id)
            out.append(
                {
                    "name": st.name,
                    "kind": st.kind,
                    "width": st.size[0],
                    "height": st.size[1],
                    "frames": len(st.table),
                    "rate_hz": st.rate_hz,
                    "first_s": round(float(st.table.t_s[0]) - t0, 6),
                    "last_s": round(float(st.table.t_s[-1]) - t0, 6),
                    "problems": st.report.problems() if st.report else [],
                }
            )
        return out

    def _stream(self, recording_id: str, path: Path, name: str) -> CameraStream:
        key_file = camera_folder(path) / f"{name}.json"
        try:
            stat = key_file.stat()
        except OSError:
            stat = None
        key = (str(path), name)
        with self._lock:
            hit = self._streams.get(key)
            if hit is not None and hit[2] == (stat and (stat.st_mtime_ns, stat.st_size)):
                self._streams.move_to_end(key)
                return hit[0]
        st = read_stream(path, name)
        if not self.data._inside(st.video_path):
            raise DataRootError(f"recording {recording_id}: its camera video {OUTSIDE}")
        with self._lock:
            old = self._streams.pop(key, None)
            if old is not None and old[1] is not None:
                old[1].close()
            self._streams[key] = (st, None, stat and (stat.st_mtime_ns, stat.st_size))
            while len(self._streams) > self._open_readers:
                _, (_, reader, _) = self._streams.popitem(last=False)
                if reader is not None:
                    reader.close()
        return st

    def _reader(self, path: Path, st: CameraStream) -> VideoReader:
        key = (str(path), st.name)
        with self._lock:
            entry = self._streams.get(key)
            if entry is not None and entry[1] is not None:
                return entry[1]
        reader = st.open()
        with self._lock:
            entry = self._streams.get(key)
            if entry is not None and entry[1] is None:
                self._streams[key] = (entry[0], reader, entry[2])
            elif entry is not None:  # another request opened it meanwhile
                reader.close()
                reader = entry[1]
        return reader

    def locate(
        self, recording_id: str, name: str, *, t_s: float | None = None, frame: int | None = None
    ) -> tuple[CameraStream, int, float]:
        """(the stream, the frame shown at ``t_s`` or the frame ``frame``, the recording's
        first time): which frame, without decoding it (see :meth:`frame`)."""
        path = self._path(recording_id)
        st = self._stream(recording_id, path, name)
        t0 = self._t0(recording_id)
        n = len(st.table)
        if frame is None:
            if t_s is None or not np.isfinite(t_s):
                raise ValueError(f"the cursor time must be a finite number, not {t_s!r}")
            k = max(0, int(st.table.frame_at(t0 + float(t_s))))
        else:
            k = int(frame)
            if not 0 <= k < n:
                raise IndexError(f"stream {name} has frames 0-{n - 1}, not {k}")
        return st, k, t0

    def frame(
        self,
        recording_id: str,
        name: str,
        *,
        t_s: float | None = None,
        frame: int | None = None,
        have: int | None = None,
    ) -> Shot:
        """The frame shown at ``t_s`` (seconds from the recording's first frame; before the
        stream's first frame, its first) or the stream's frame number ``frame``. With ``have``
        (the frame the page shows) and that same frame, the shot has no JPEG (``b""``).

        Raises:
            UnknownRecordingError, FileNotFoundError (no such stream), CameraError, VideoError,
            IndexError (``frame`` outside the stream), ValueError (a cursor that is no number).
        """
        st, k, t0 = self.locate(recording_id, name, t_s=t_s, frame=frame)
        jpeg = b"" if have is not None and int(have) == k else self._jpeg(st, k)
        return Shot(
            jpeg=jpeg,
            frame=k,
            n_frames=len(st.table),
            t_s=round(float(st.table.t_s[k]) - t0, 6),
            source_index=int(st.table.source_index[k]),
        )

    def _jpeg(self, st: CameraStream, k: int) -> bytes:
        key = (str(st.video_path), k, st.video_path.stat().st_mtime_ns)
        with self._lock:
            jpeg = self._jpegs.get(key)
            if jpeg is not None:
                self._jpegs.move_to_end(key)
                return jpeg
        jpeg = encode_jpeg(self._reader(st.recording, st).frame(k))
        with self._lock:
            self._jpegs[key] = jpeg
            while len(self._jpegs) > JPEG_CACHE:
                self._jpegs.popitem(last=False)
        return jpeg

    def close(self) -> None:
        with self._lock:
            for _, reader, _ in self._streams.values():
                if reader is not None:
                    reader.close()
            self._streams.clear()
            self._jpegs.clear()


ERRORS = (CameraError, VideoError, FileNotFoundError, IndexError, ValueError)
