"""Video files: written for fast seeks, read frame-accurately by frame number (PyAV).

Example:
    >>> import numpy as np, os, tempfile
    >>> from neme.camera.video import VideoReader, write_video
    >>> path = os.path.join(tempfile.mkdtemp(), "cam.mp4")
    >>> frames = (np.full((48, 64, 3), 8 * k, np.uint8) for k in range(20))
    >>> write_video(path, frames, rate_hz=30.0)
    20
    >>> with VideoReader(path) as video:
    ...     len(video), video.size, int(video.frame(13).mean() / 8 + 0.5)
    (20, (64, 48), 13)

:func:`write_video` encodes H.264 (libx264, yuv420p) with a key frame every ``gop`` frames
(15 by default: half a second at 30 Hz) and no B-frames, so a seek decodes at most ``gop``
frames and the decoding order is the display order. Frame ``k`` has presentation time ``k``
in units of ``1 / rate_hz``; the file is written beside its target and renamed into place.

:class:`VideoReader` indexes a video's packets once (demuxing, no decoding: the presentation
times and the key frames), so frame ``k`` is the ``k``-th presentation time whatever the
container's time base. Reading frame ``k`` continues the decoder when ``k`` is a little ahead of
the last frame decoded (playing, scrubbing forwards) and seeks to the key frame at or before
``k`` otherwise; the last few frames decoded are kept (scrubbing back and forth). A reader is
safe to share between threads (one decode at a time).
"""

from __future__ import annotations

import os
import threading
from collections import OrderedDict
from collections.abc import Iterable, Iterator
from fractions import Fraction
from pathlib import Path

import numpy as np

from neme.errors import NemeError

GOP = 15
CACHE_FRAMES = 48


class VideoError(NemeError, ValueError):
    """A video that cannot be written or read (names the file and what is wrong)."""


def _av():
    try:
        import av
    except ImportError as e:  # pragma: no cover - a declared dependency
        raise VideoError("reading and writing videos needs PyAV (pip install av)") from e
    av.logging.set_level(av.logging.ERROR)
    return av


def _av_errors() -> tuple[type[BaseException], ...]:
    av = _av()
    return (av.error.FFmpegError, OSError, ValueError, IndexError)


def write_video(
    path: str | os.PathLike,
    frames: Iterable[np.ndarray],
    *,
    rate_hz: float,
    gop: int = GOP,
    crf: int = 23,
    preset: str = "veryfast",
    progress=None,
) -> int:
    """Encode ``frames`` ((H, W, 3) uint8 RGB, all one size) as an H.264 MP4; returns the count.

    ``progress``: called with 1 after each frame (a tqdm bar's ``update``). The file appears
    only when complete (written as a hidden temp file beside it, then renamed).

    Raises:
        VideoError: no frames, frames of different sizes or not uint8 RGB, a size below
            2 x 2, or an encoder failure.
    """
    av = _av()
    path = Path(path)
    if not rate_hz > 0:
        raise VideoError(f"{path}: the frame rate must be positive, not {rate_hz}")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp.mp4")
    n = 0
    container = None
    try:
        container = av.open(str(tmp), "w", format="mp4")
        stream = None
        for img in frames:
            img = np.asarray(img)
            if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
                raise VideoError(
                    f"{path}: frame {n} must be (H, W, 3) uint8 RGB, got {img.dtype} {img.shape}"
                )
            if stream is None:
                h, w = img.shape[:2]
                if h < 2 or w < 2:
                    raise VideoError(f"{path}: frames of {w} x {h} are too small to encode")
                stream = container.add_stream(
                    "libx264", rate=Fraction(rate_hz).limit_denominator(1001)
                )
                stream.width, stream.height = w - w % 2, h - h % 2
                stream.pix_fmt = "yuv420p"
                stream.codec_context.gop_size = int(gop)
                stream.options = {
                    "crf": str(crf),
                    "preset": preset,
                    "bf": "0",
                    "keyint_min": str(int(gop)),
                    "sc_threshold": "0",  # key frames every gop frames exactly, not at cuts
                }
                size = (h, w)
            elif img.shape[:2] != size:
                raise VideoError(
                    f"{path}: frame {n} is {img.shape[1]} x {img.shape[0]}, the first was "
                    f"{size[1]} x {size[0]}"
                )
            if img.shape[0] % 2 or img.shape[1] % 2:
                img = img[: stream.height, : stream.width]
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")
            frame.pts = n
            for packet in stream.encode(frame):
                container.mux(packet)
            n += 1
            if progress is not None:
                progress(1)
        if stream is None:
            raise VideoError(f"{path}: no frames to write")
        for packet in stream.encode():
            container.mux(packet)
        container.close()
        container = None
        os.replace(tmp, path)
    except _av_errors() as e:
        raise VideoError(f"{path}: cannot encode the video ({e})") from e
    finally:
        if container is not None:
            try:
                container.close()
            except _av_errors():
                pass
        tmp.unlink(missing_ok=True)
    return n


def count_frames(path: str | os.PathLike) -> int:
    """The number of frames of a video's first video stream, from its packets (no decoding).

    Raises:
        VideoError: not a readable video.
    """
    return len(_index(Path(path))[0])


def _index(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(presentation times sorted, which of them are key frames) of the first video stream."""
    av = _av()
    try:
        with av.open(str(path)) as c:
            if not c.streams.video:
                raise VideoError(f"{path}: no video stream")
            s = c.streams.video[0]
            pts, key = [], []
            for p in c.demux(s):
                if p.pts is None or p.size == 0:
                    continue
                pts.append(p.pts)
                key.append(p.is_keyframe)
    except VideoError:
        raise
    except _av_errors() as e:
        raise VideoError(f"{path}: not a readable video ({e})") from e
    pts_a = np.asarray(pts, dtype=np.int64)
    order = np.argsort(pts_a, kind="stable")
    return pts_a[order], np.asarray(key, dtype=bool)[order]


def iter_frames(path: str | os.PathLike) -> Iterator[np.ndarray]:
    """Every frame of a video in display order, as (H, W, 3) uint8 RGB arrays.

    Raises:
        VideoError: not a readable video, or damaged data (with the frame reached).
    """
    av = _av()
    path = Path(path)
    n = 0
    try:
        with av.open(str(path)) as c:
            if not c.streams.video:
                raise VideoError(f"{path}: no video stream")
            s = c.streams.video[0]
            s.thread_type = "AUTO"
            for frame in c.decode(s):
                yield frame.to_ndarray(format="rgb24")
                n += 1
    except VideoError:
        raise
    except _av_errors() as e:
        raise VideoError(f"{path}: cannot decode the video after frame {n} ({e})") from e


def encode_jpeg(img: np.ndarray, quality: int = 85) -> bytes:
    """An (H, W, 3) uint8 RGB image as JPEG bytes (Pillow): what the app serves and the
    exported MCAP holds."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


class VideoReader:
    """Frame-accurate random access to a video by frame number (module docstring).

    >>> # with VideoReader("s01.mcap.camera/realsense.mp4") as v: v.frame(1234).shape
    """

    def __init__(self, path: str | os.PathLike, *, cache_frames: int = CACHE_FRAMES) -> None:
        self.path = Path(path)
        self._pts, self._key = _index(self.path)
        if not len(self._pts):
            raise VideoError(f"{self.path}: the video has no frames")
        self._key_at = np.flatnonzero(self._key)
        if not len(self._key_at) or self._key_at[0] != 0:
            self._key_at = np.concatenate([[0], self._key_at])  # decode from the start
        self._lock = threading.Lock()
        self._container = None
        self._decoder = None
        self._next = -1  # the frame number the decoder yields next
        self._cache: OrderedDict[int, np.ndarray] = OrderedDict()
        self._cache_frames = cache_frames
        self.decoded = 0  # frames decoded so far (a measure of the work done)
        self.seeks = 0
        av = _av()
        try:
            with av.open(str(self.path)) as c:
                s = c.streams.video[0]
                self.size = (int(s.codec_context.width), int(s.codec_context.height))
                rate = s.average_rate or s.guessed_rate
                self.rate_hz = float(rate) if rate else None
        except _av_errors() as e:
            raise VideoError(f"{self.path}: not a readable video ({e})") from e

    def __len__(self) -> int:
        return len(self._pts)

    def __enter__(self) -> VideoReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        with self._lock:
            self._drop_decoder()
            self._cache.clear()

    def _drop_decoder(self) -> None:
        if self._container is not None:
            try:
                self._container.close()
            except _av_errors():
                pass
        self._container = self._decoder = None
        self._next = -1

    def frame(self, k: int) -> np.ndarray:
        """Frame ``k`` (0-based, display order) as an (H, W, 3) uint8 RGB array.

        Raises:
            IndexError: ``k`` outside ``0 .. len(self) - 1``.
            VideoError: the data cannot be decoded (names the file and the frame).
        """
        k = int(k)
        if not 0 <= k < len(self._pts):
            raise IndexError(f"{self.path}: frame {k} is outside 0-{len(self._pts) - 1}")
        with self._lock:
            hit = self._cache.get(k)
            if hit is not None:
                self._cache.move_to_end(k)
                return hit
            try:
                return self._decode_to(k)
            except _av_errors() as e:
                self._drop_decoder()
                raise VideoError(f"{self.path}: cannot decode frame {k} ({e})") from e

    def _decode_to(self, k: int) -> np.ndarray:
        key = int(self._key_at[np.searchsorted(self._key_at, k, "right") - 1])
        # continue when k is ahead of the decoder and no later key frame lies between them
        if not (self._decoder is not None and key <= self._next <= k):
            self._seek(key)
        target = int(self._pts[k])
        for frame in self._decoder:
            self.decoded += 1
            if frame.pts is None:
                continue
            n = int(np.searchsorted(self._pts, frame.pts))
            self._next = n + 1
            if frame.pts == target:
                img = frame.to_ndarray(format="rgb24")
                self._remember(n, img)
                return img
            if frame.pts > target:
                break
        self._drop_decoder()
        raise VideoError(f"{self.path}: frame {k} could not be decoded (the data end before it)")

    def _seek(self, key: int) -> None:
        av = _av()
        if self._container is None:
            self._container = av.open(str(self.path))
            self._stream = self._container.streams.video[0]
            self._stream.thread_type = "SLICE"
        self._container.seek(int(self._pts[key]), stream=self._stream, backward=True)
        self._decoder = self._container.decode(self._stream)
        self._next = key
        self.seeks += 1

    def _remember(self, n: int, img: np.ndarray) -> None:
        self._cache[n] = img
        self._cache.move_to_end(n)
        while len(self._cache) > self._cache_frames:
            self._cache.popitem(last=False)
