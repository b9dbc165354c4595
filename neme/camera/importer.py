"""Import a robot log's camera: the logger's video or an XBG frame folder, timed by the log.

Example:
    >>> from neme.camera.importer import find_sources
    >>> # find_sources("logs/robot_logger_device_2024_05_02_10_31_07.mat", ["realsense"])
    >>> # [CameraSource(camera='realsense', kind='rgb', path=.../..._realsense_rgb.mp4)]
    >>> # import_sources("logs/...mat", "data/mine/recordings/....mcap")  # the reports

Beside a log ``<prefix>.mat`` the robot logger writes one video per camera stream,
``<prefix>_<camera>_rgb.mp4`` (and ``_depth.mp4``); the XBG datasets keep frame folders instead,
``<prefix>_<camera>_rgb/img_<k>.png`` (``.jpg`` too; depth ``<prefix>_<camera>_depth/``), where
``k`` is the frame number. The log times every frame in ``camera::<camera>::rgb`` (its
``frame_index`` and timestamp, 30 Hz with jitter on the robot); a depth stream is timed by
``camera::<camera>::depth`` when the log has it, else by the RGB rows (the RealSense delivers
them together). Images and rows are matched by frame number (:mod:`neme.camera.frames`): what
does not match is reported by number and never shown, nothing is shifted.

The import writes each stream as ``<recording file>.camera/<camera>_<kind>.mp4`` with its frame
table (:mod:`neme.camera.sidecar`), re-encoded for seeking: only the frames that have both an
image and a time, in time order. Depth images (16-bit, millimetres) are kept for viewing only:
0-5 m as grey levels (near is bright, no reading is black); the metric depth stays in the
source files. The sources are only read.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from neme.camera.frames import FrameReport, match_frames, video_positions
from neme.camera.sidecar import CameraError, CameraStream, write_stream
from neme.camera.video import VideoError, count_frames, iter_frames

IMAGE = re.compile(r"^img_(\d+)\.(png|jpg|jpeg)$", re.IGNORECASE)
DEPTH_RANGE_MM = 5000.0


@dataclass(frozen=True)
class CameraSource:
    """Where one camera stream's images are: a video file or a frame folder."""

    camera: str
    kind: str  # "rgb" or "depth"
    path: Path

    @property
    def stream(self) -> str:
        return f"{self.camera}_{self.kind}"

    @property
    def is_folder(self) -> bool:
        return self.path.is_dir()


def find_sources(log_path: str | os.PathLike, cameras: Sequence[str]) -> list[CameraSource]:
    """The video files and frame folders beside ``log_path`` for the given camera names
    (module docstring); a video wins over a folder of the same stream."""
    log_path = Path(log_path)
    prefix = log_path.with_suffix("")
    out = []
    for cam in cameras:
        for kind in ("rgb", "depth"):
            base = Path(f"{prefix}_{cam}_{kind}")
            video = base.with_name(base.name + ".mp4")
            if video.is_file():
                out.append(CameraSource(cam, kind, video))
            elif base.is_dir():
                out.append(CameraSource(cam, kind, base))
    return out


def folder_images(folder: Path) -> dict[int, Path]:
    """``{k: path}`` of the ``img_<k>.png|jpg`` files of a frame folder.

    Raises:
        CameraError: two files with the same number (``img_7.png`` and ``img_007.png``).
    """
    out: dict[int, Path] = {}
    for p in folder.iterdir():
        m = IMAGE.match(p.name)
        if not m:
            continue
        k = int(m.group(1))
        if k in out:
            raise CameraError(f"{folder}: frame {k} twice ({out[k].name} and {p.name})")
        out[k] = p
    return out


def _rgb(img, kind: str) -> np.ndarray:
    """An image file's pixels as (H, W, 3) uint8 RGB (depth: grey levels, module docstring)."""
    a = np.asarray(img)
    if kind == "depth" or a.dtype in (np.uint16, np.int32):
        mm = a.astype(np.float64)
        if mm.ndim == 3:
            mm = mm[..., 0]
        grey = np.where(mm > 0, 255.0 * (1.0 - np.clip(mm / DEPTH_RANGE_MM, 0, 1)), 0.0)
        return np.repeat(grey.astype(np.uint8)[..., None], 3, axis=2)
    return np.asarray(img.convert("RGB"), dtype=np.uint8)


def _folder_frames(
    images: dict[int, Path], numbers: np.ndarray, kind: str
) -> Iterator[tuple[int, np.ndarray]]:
    from PIL import Image, UnidentifiedImageError

    for row, k in enumerate(numbers.tolist()):
        try:
            with Image.open(images[k]) as img:
                img.load()
                yield row, _rgb(img, kind)
        except (OSError, UnidentifiedImageError, ValueError, SyntaxError):
            continue  # reported as unreadable (the row is left out of the table)


def _video_frames(path: Path, positions: np.ndarray) -> Iterator[tuple[int, np.ndarray]]:
    """(row, image) for the video's frames at ``positions`` (increasing), until the data end
    or cannot be decoded (the rows not reached are reported as unreadable)."""
    row, n = 0, len(positions)
    try:
        for p, img in enumerate(iter_frames(path)):
            if row >= n:
                break
            if p == positions[row]:
                yield row, img
                row += 1
    except VideoError:
        return


def import_source(
    recording_path: str | os.PathLike,
    source: CameraSource,
    frame_index: np.ndarray,
    t_s: np.ndarray,
    *,
    mapping: str = "index",
    overwrite: bool = False,
    progress: bool = False,
) -> tuple[CameraStream, FrameReport]:
    """Import one stream (its images, timed by the log's rows ``frame_index``, ``t_s``) into the
    recording's camera folder; returns the stream and the report of what did not match.

    Raises:
        CameraError: the images cannot be read at all, or none could be decoded.
        CameraFramesError: the log's rows cannot be matched (shapes, no frame left).
    """
    from tqdm.auto import tqdm

    if source.is_folder:
        images = folder_images(source.path)
        table, report = match_frames(
            frame_index, t_s, image_numbers=np.array(sorted(images), dtype=np.int64),
            camera=source.stream,
        )  # fmt: skip
        frames = _folder_frames(images, table.source_index, source.kind)
    else:
        try:
            n = count_frames(source.path)
        except VideoError as e:
            raise CameraError(str(e)) from e
        table, report = match_frames(
            frame_index, t_s, n_images=n, camera=source.stream, mapping=mapping
        )
        logged = np.unique(np.asarray(frame_index).astype(np.int64))
        frames = _video_frames(source.path, video_positions(table, report, logged))
    bar = tqdm(
        total=len(table), unit="frames", desc=f"camera {source.stream}", disable=not progress
    )
    kind = "frame folder" if source.is_folder else "video"
    try:
        stream = write_stream(
            recording_path, source.stream, frames, table, kind=source.kind,
            source={"path": source.path.name, "type": kind}, overwrite=overwrite,
            progress=bar.update,
        )  # fmt: skip
    finally:
        bar.close()
    unreadable = np.setdiff1d(table.source_index, stream.table.source_index).tolist()
    report = replace(report, frames_kept=len(stream.table), unreadable=unreadable)
    return _with_report(stream, report), report


def _with_report(stream: CameraStream, report: FrameReport) -> CameraStream:
    """Store the final report in the stream's JSON (the frames are written already)."""
    import json

    from neme.camera.sidecar import camera_folder
    from neme.io.atomic import atomic_file

    path = camera_folder(stream.recording) / f"{stream.name}.json"
    doc = json.loads(path.read_text(encoding="utf-8"))
    doc["report"] = report.to_dict()
    with atomic_file(path, "w") as f:
        json.dump(doc, f, separators=(",", ":"))
    return replace(stream, report=report)


def import_log_cameras(
    log_path: str | os.PathLike,
    recording_path: str | os.PathLike,
    *,
    sources: Sequence[CameraSource] | None = None,
    mapping: str = "index",
    overwrite: bool = False,
    progress: bool = False,
) -> list[FrameReport]:
    """Import every camera stream found beside a robot log (:func:`find_sources`, or the
    ``sources`` given) into the recording imported from it; returns one report per stream.

    Raises:
        CameraError: a source without frame times in the log (its channels are named).
    """
    from neme.io.robometry import camera_frames

    logged = camera_frames(log_path)
    by_stream = {(f.camera, f.kind): f for f in logged}
    if sources is None:
        sources = find_sources(log_path, sorted({f.camera for f in logged}))
    reports = []
    for src in sources:
        rows = by_stream.get((src.camera, src.kind)) or by_stream.get((src.camera, "rgb"))
        if rows is None:
            have = ", ".join(f.channel for f in logged) or "none"
            raise CameraError(
                f"{src.path}: the log {Path(log_path).name} has no frame times for it (no "
                f"camera::{src.camera}::{src.kind} or ::rgb channel; camera channels: {have})"
            )
        _, report = import_source(
            recording_path, src, rows.frame_index, rows.t_s, mapping=mapping,
            overwrite=overwrite, progress=progress,
        )  # fmt: skip
        reports.append(report)
    return reports
