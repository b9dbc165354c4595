"""A labelled recording exported as a new MCAP file, and its labels in every standard format.

Example:
    >>> import numpy as np, os, tempfile
    >>> from neme.recording import Recording, Segment
    >>> from neme.io.mcap import write_recording
    >>> from neme.io.export import export_recording, read_exported_labels
    >>> folder = tempfile.mkdtemp()
    >>> t = 1.7e9 + np.arange(50) / 10.0
    >>> rec = Recording.from_arrays(t, joints=np.zeros((50, 21)), walking=np.zeros((50, 3)),
    ...                            currents=np.zeros((50, 8)), id="s01")
    >>> src = write_recording(os.path.join(folder, "s01.mcap"), rec)
    >>> out = export_recording(src, os.path.join(folder, "s01_labelled.mcap"),
    ...                        segments=[Segment(t[10], t[30], "wave", author="ana")])
    >>> [s.behaviour for s in read_exported_labels(out).segments]
    ['wave']

:func:`export_recording` copies every schema, channel, message, attachment and metadata
record of the source as they are (raw bytes, log and publish times, sequence numbers: nothing
is decoded), and adds the labels twice:

- the topic ``/behaviour/labels`` (``std_msgs/msg/String``): one message at each segment
  boundary, ``data`` = the behaviour name from that time on, ``""`` where no segment follows,
  like ``/behaviour/ground_truth`` (Foxglove's State Transitions panel draws it as is);
- the metadata record ``neme.labels``: the segments as JSON with their provenance, and the
  sidecar version, author, time and message they come from.

The source is only read: the export goes to a new file (temp file beside it, fsync, rename)
and is refused over the source itself. :func:`export_labels` writes the sidecar's current
labels as CSV, JSON, Label Studio and ELAN files (:mod:`neme.io.interchange`).
"""

from __future__ import annotations

import heapq
import json
import os
import struct
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader
from mcap.writer import CompressionType, Writer

from neme.errors import ConfigError
from neme.io import McapFormatError, NemeIOError, RecordingExistsError, cdr
from neme.io.atomic import TargetExistsError, atomic_file
from neme.io.interchange import FORMATS
from neme.io.labels import FORMAT, FORMAT_VERSION, LabelState, LabelStore, check_overlaps
from neme.io.mcap import (
    METADATA_NAME,
    STRING,
    TOPIC_GROUND_TRUTH,
    _open_reader,
    _to_ns,
    segment_boundaries,
)
from neme.recording import Segment

__all__ = [
    "TOPIC_LABELS",
    "METADATA_LABELS",
    "ExportError",
    "boundary_events",
    "export_recording",
    "export_labels",
    "read_exported_labels",
]

TOPIC_LABELS = "/behaviour/labels"
METADATA_LABELS = "neme.labels"
_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}


class ExportError(NemeIOError, ValueError):
    """An export that cannot be made as asked (over its source, labels before the epoch...)."""


def boundary_events(segments: Iterable[Segment]) -> list[tuple[float, str]]:
    """The (time, behaviour) changes of a segmentation: a name at each start, ``""`` at each gap.

    Example:
        >>> boundary_events([Segment(0.0, 1.0, "wave"), Segment(1.0, 2.0, "shake"),
        ...                  Segment(3.0, 4.0, "still")])
        [(0.0, 'wave'), (1.0, 'shake'), (2.0, ''), (3.0, 'still'), (4.0, '')]

    The same events ``write_recording`` publishes on ``/behaviour/ground_truth``.

    Raises:
        OverlapError: two segments overlap.
    """
    return segment_boundaries(check_overlaps(segments))


@dataclass(frozen=True)
class _Msg:
    """One message to write: the source's channel id (or -1 for the labels topic) and its fields."""

    log_time: int
    channel: int
    sequence: int
    publish_time: int
    data: bytes


def _labels_state(
    recording_path: Path, segments: LabelState | Sequence[Segment] | None
) -> tuple[LabelState, str]:
    if segments is None:
        return LabelStore(recording_path).load(), "sidecar"
    if isinstance(segments, LabelState):
        return segments, "given"
    return LabelState(segments=tuple(check_overlaps(segments))), "given"


def _labels_metadata(
    state: LabelState, origin: str, recording_path: Path, recording_id: str
) -> dict[str, str]:
    # a version only where the labels come from a saved state (segments passed in have none)
    version = str(state.version) if origin == "sidecar" or state.version else ""
    return {
        "format": FORMAT,
        "format_version": str(FORMAT_VERSION),
        "recording_id": recording_id,
        "recording_file": recording_path.name,
        "labels_from": origin,
        "version": version,
        "saved_at": state.saved_at,
        "author": state.author,
        "message": state.message,
        "topic": TOPIC_LABELS,
        "segments": json.dumps([s.to_dict() for s in state.segments], ensure_ascii=False),
    }


def export_recording(
    recording_path: str | os.PathLike,
    out_path: str | os.PathLike,
    *,
    segments: LabelState | Sequence[Segment] | None = None,
    include_ground_truth: bool = True,
    overwrite: bool = False,
    compression: str = "zstd",
    chunk_size: int = 4 * 1024 * 1024,
    camera: str | None = "native",
    progress: bool = False,
) -> Path:
    """Write a new MCAP file: the source recording's records as they are, plus its labels
    and its camera streams.

    Example:
        >>> # export_recording("s01.mcap", "export/s01_labelled.mcap")   # the sidecar's labels

    Args:
        recording_path: the source ``.mcap`` (only read).
        out_path: the new file.
        segments: the labels to add (default: the current state of the recording's sidecar);
            a :class:`LabelState` keeps its version and author in the metadata.
        include_ground_truth: keep the source's ``/behaviour/ground_truth`` topic.
        overwrite: replace an existing ``out_path`` (never the source).
        compression: ``"zstd"``, ``"lz4"`` or ``"none"`` for the new file's chunks.
        chunk_size: uncompressed chunk size in bytes.
        camera: the recording's camera streams (:mod:`neme.camera.sidecar`) as
            ``/camera/<stream>/image/compressed`` (``sensor_msgs/msg/CompressedImage``, JPEG,
            stamped with each frame's time: Foxglove's Image panel shows them): ``"native"``
            every frame, ``"10hz"`` the frame shown at each of the recording's 10 Hz frames
            (each once), None none.
        progress: a progress bar over the camera frames.

    A source that already has a ``/behaviour/labels`` topic or a ``neme.labels`` metadata
    record (an earlier export) has them replaced by the new labels.

    Raises:
        ExportError: ``out_path`` is the source, or a label time is before the epoch.
        RecordingExistsError: ``out_path`` exists and ``overwrite`` is False.
        McapFormatError: the source is not a readable MCAP file.
        LabelMismatchError: the sidecar belongs to another file.
    """
    src, out = Path(recording_path), Path(out_path)
    if not src.is_file():
        raise FileNotFoundError(f"no recording file {src}")
    if compression not in _COMPRESSION:
        raise ConfigError(
            f"compression must be one of {', '.join(_COMPRESSION)}, not {compression!r}"
        )
    if out.exists() and os.path.samefile(src, out) or out.resolve() == src.resolve():
        raise ExportError(
            f"refusing to export {src} over itself: source recordings are never "
            "rewritten; choose another out_path"
        )
    if out.exists() and not overwrite:
        raise RecordingExistsError(
            f"{out} already exists; --overwrite (overwrite=True in Python) replaces it"
        )
    state, origin = _labels_state(src, segments)
    events = boundary_events(state.segments)
    label_ns = [int(v) for v in _to_ns([t for t, _ in events])] if events else []
    if any(v < 0 for v in label_ns):
        raise ExportError(
            f"{src}: labels start before the epoch (t < 0 s); MCAP log times are "
            "unsigned: are the segments on the recording's clock?"
        )
    if camera not in CAMERA_RATES:
        raise ConfigError(
            f"camera must be one of {', '.join(map(str, CAMERA_RATES))}, not {camera!r}"
        )
    streams = camera_exports(src, camera) if camera else []
    drop = {TOPIC_LABELS} | (set() if include_ground_truth else {TOPIC_GROUND_TRUTH})
    drop |= {c.topic for c in streams}  # an earlier export's camera topics are replaced

    with open(src, "rb") as fin:
        seeking = _open_reader(src, fin)
        try:
            summary = seeking.get_summary()
        except (McapError, ValueError, struct.error, EOFError):
            summary = None

        def reader():  # without a summary section, every pass reads the file from the start
            if summary is not None:
                return seeking
            fin.seek(0)
            return NonSeekingReader(fin)

        try:
            profile = reader().get_header().profile
        except (McapError, ValueError, struct.error, EOFError):
            profile = ""
        metadata = _records(src, reader().iter_metadata)
        rec_id = (
            next(
                (
                    m.metadata.get("id")
                    for m in metadata
                    if m.name == METADATA_NAME and m.metadata.get("id")
                ),
                None,
            )
            or src.stem
        )
        try:
            with atomic_file(out, "wb", overwrite=overwrite) as fout:
                w = Writer(fout, chunk_size=chunk_size, compression=_COMPRESSION[compression])
                w.start(profile=profile, library="neme")
                schema_ids: dict[tuple[str, str, bytes], int] = {}
                chan_ids: dict[int, int | None] = {}

                def schema_id(name: str, encoding: str, data: bytes) -> int:
                    key = (name, encoding, bytes(data))
                    if key not in schema_ids:
                        schema_ids[key] = w.register_schema(*key)
                    return schema_ids[key]

                def channel_id(c, s) -> int | None:
                    if c.id not in chan_ids:
                        if c.topic in drop:
                            chan_ids[c.id] = None
                        else:
                            sid = 0 if s is None else schema_id(s.name, s.encoding, s.data)
                            chan_ids[c.id] = w.register_channel(
                                c.topic, c.message_encoding, sid, dict(c.metadata)
                            )
                    return chan_ids[c.id]

                if summary is not None:  # every channel, with or without messages, in id order
                    for cid in sorted(summary.channels):
                        c = summary.channels[cid]
                        channel_id(c, summary.schemas.get(c.schema_id))
                label_chan = w.register_channel(
                    TOPIC_LABELS,
                    "cdr",
                    schema_id(STRING, "ros2msg", cdr.MSGDEFS[STRING].encode()),
                    {
                        "meaning": "behaviour name from this time on; '' = no segment",
                        "neme.labels_from": origin,
                        "neme.labels_version": str(state.version),
                        "neme.labels_author": state.author,
                    },
                )
                image_schema = schema_id(
                    IMAGE, "ros2msg", cdr.MSGDEFS[IMAGE].encode()
                ) if streams else 0  # fmt: skip
                extra = {-1: label_chan}
                for k, c in enumerate(streams):
                    extra[-2 - k] = w.register_channel(
                        c.topic, "cdr", image_schema, {"neme.camera": c.name, "rate": camera}
                    )
                copied = _source_messages(src, reader(), channel_id)
                labels = (
                    _Msg(t, -1, i, t, cdr.encode_string(b))
                    for i, (t, (_, b)) in enumerate(zip(label_ns, events))
                )
                images = [c.messages(-2 - k) for k, c in enumerate(streams)]
                from tqdm.auto import tqdm

                bar = tqdm(total=sum(len(c) for c in streams), unit="frames",
                           desc=f"camera {src.name}", disable=not (progress and streams))  # fmt: skip
                try:
                    for m in heapq.merge(copied, labels, *images, key=lambda m: m.log_time):
                        if m.channel < -1:
                            bar.update()
                        w.add_message(
                            extra.get(m.channel, m.channel),
                            m.log_time,
                            m.data,
                            m.publish_time,
                            m.sequence,
                        )
                finally:
                    bar.close()
                for a in _records(src, reader().iter_attachments):
                    w.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
                for md in metadata:
                    if md.name != METADATA_LABELS:
                        w.add_metadata(md.name, dict(md.metadata))
                w.add_metadata(METADATA_LABELS, _labels_metadata(state, origin, src, rec_id))
                w.finish()
        except TargetExistsError as e:
            raise RecordingExistsError(
                f"{e} (--overwrite (overwrite=True in Python) replaces it)"
            ) from None
    return out


IMAGE = "sensor_msgs/msg/CompressedImage"
CAMERA_RATES = ("native", "10hz", None)


@dataclass(frozen=True)
class _CameraExport:
    """One camera stream to export: its topic and the rows of its table to write."""

    name: str
    topic: str
    stream: object  # neme.camera.sidecar.CameraStream
    rows: np.ndarray

    def __len__(self) -> int:
        return len(self.rows)

    def messages(self, channel: int) -> Iterator[_Msg]:
        from neme.camera.video import VideoError, encode_jpeg

        with self.stream.open() as video:
            for seq, row in enumerate(self.rows.tolist()):
                try:
                    jpeg = encode_jpeg(video.frame(row))
                except VideoError as e:
                    raise ExportError(f"cannot export the camera {self.name}: {e}") from e
                ns = int(_to_ns(np.array([self.stream.table.t_s[row]]))[0])
                data = cdr.encode_compressed_image(ns, self.name, "jpeg", jpeg)
                yield _Msg(ns, channel, seq, ns, data)


def camera_exports(recording_path: Path, camera: str) -> list[_CameraExport]:
    """The camera streams of a recording as they are exported (``camera``: ``"native"`` or
    ``"10hz"``, see :func:`export_recording`)."""
    from neme.camera.sidecar import CameraError, list_streams, read_stream

    out = []
    times = None
    for name in list_streams(recording_path):
        try:
            st = read_stream(recording_path, name)
        except CameraError as e:
            raise ExportError(f"cannot export the camera of {recording_path.name}: {e}") from e
        if camera == "10hz":
            if times is None:
                from neme.io.mcap import read_recording

                times = read_recording(recording_path).timestamps
            shown = st.table.frame_at(times)
            rows = np.unique(shown[shown >= 0])
        else:
            rows = np.arange(len(st.table))
        out.append(_CameraExport(name, f"/camera/{name}/image/compressed", st, rows))
    return out


def _source_messages(path: Path, reader, channel_id) -> Iterator[_Msg]:
    """The source's messages in file order, with the new channel ids (dropped topics skipped)."""
    try:
        for schema, channel, msg in reader.iter_messages(log_time_order=False):
            cid = channel_id(channel, schema)
            if cid is not None:
                yield _Msg(msg.log_time, cid, msg.sequence, msg.publish_time, bytes(msg.data))
    except (McapError, ValueError, struct.error, EOFError) as e:
        raise McapFormatError(f"{path}: unreadable message records ({e})") from e


def _records(path: Path, it) -> list:
    try:
        return list(it())
    except (McapError, ValueError, struct.error, EOFError) as e:
        raise McapFormatError(f"{path}: unreadable metadata or attachment records ({e})") from e


def read_exported_labels(path: str | os.PathLike) -> LabelState:
    """The labels an exported MCAP carries in its ``neme.labels`` metadata record.

    Example:
        >>> # read_exported_labels("export/s01_labelled.mcap").segments

    Raises:
        McapFormatError: not an MCAP file, or no (valid) ``neme.labels`` record.
    """
    path = Path(path)
    with open(path, "rb") as f:
        records = _records(path, _open_reader(path, f).iter_metadata)
    md = next((m.metadata for m in records if m.name == METADATA_LABELS), None)
    if md is None:
        raise McapFormatError(
            f"{path} has no {METADATA_LABELS!r} metadata record (records: "
            f"{[m.name for m in records]}); was it made by export_recording?"
        )
    try:
        segs = tuple(Segment.from_dict(d) for d in json.loads(md["segments"]))
        version = int(md["version"]) if md.get("version") else 0
    except (KeyError, TypeError, ValueError) as e:
        raise McapFormatError(f"{path}: metadata {METADATA_LABELS!r} does not parse ({e})") from e
    return LabelState(
        version, segs, md.get("saved_at", ""), md.get("author", ""), md.get("message", "")
    )


#: Where Label Studio finds the exported time-series CSV, by default: its local files storage,
#: with ``LABEL_STUDIO_LOCAL_FILES_DOCUMENT_ROOT`` the export folder's parent (Label Studio
#: wants a storage in a subfolder of its document root) and ``<folder>/`` after this prefix.
LABEL_STUDIO_URL = "/data/local-files/?d="
LABEL_STUDIO_CSV = ".labelstudio.csv"
LABEL_STUDIO_CONFIG = ".labelstudio.xml"


def export_labels(
    recording_path: str | os.PathLike,
    out_dir: str | os.PathLike,
    formats: Sequence[str] = FORMATS,
    *,
    overwrite: bool = False,
    labelstudio_url: str | None = None,
) -> dict[str, Path]:
    """Write the sidecar's current labels of a recording in each format; returns format -> file.

    Example:
        >>> # export_labels("s01.mcap", "export")
        >>> # {'csv': export/s01.labels.csv, 'json': export/s01.labels.json,
        >>> #  'labelstudio': export/s01.labelstudio.json, 'eaf': export/s01.eaf,
        >>> #  'labelstudio_csv': export/s01.labelstudio.csv,
        >>> #  'labelstudio_config': export/s01.labelstudio.xml}

    Label Studio and ELAN times are relative to the recording's first frame (read from the
    recording); see :mod:`neme.io.interchange`. For Label Studio, everything a project needs
    to show the task is written beside the tasks: the time-series CSV (``time`` and every
    joint and walking channel at 10 Hz, :func:`neme.io.interchange.labelstudio_series`), whose
    URL the task holds in ``data.csv`` (``labelstudio_url`` + its file name; default
    ``/data/local-files/?d=<out_dir's name>/``: Label Studio's local files storage with the
    export folder's parent as its document root), and the labelling config that plots it
    (``.labelstudio.xml``).

    Raises:
        LabelFormatError: an unknown format.
        TargetExistsError: a file exists and ``overwrite`` is False (none is written then).
    """
    from neme.io.interchange import (
        default_file_name,
        detect_format,
        labelstudio_config,
        labelstudio_series,
        write_labels,
    )
    from neme.io.mcap import read_recording

    src, out_dir = Path(recording_path), Path(out_dir)
    fmts = [detect_format(src, f) for f in formats]
    paths = {f: out_dir / default_file_name(src, f) for f in fmts}
    extra = {}
    if "labelstudio" in fmts:
        extra = {
            "labelstudio_csv": out_dir / f"{src.stem}{LABEL_STUDIO_CSV}",
            "labelstudio_config": out_dir / f"{src.stem}{LABEL_STUDIO_CONFIG}",
        }
    if not overwrite:
        exist = [str(p) for p in (*paths.values(), *extra.values()) if p.exists()]
        if exist:
            raise TargetExistsError(
                f"{', '.join(exist)} exist(s); --overwrite (overwrite=True in Python) would "
                "replace them (nothing was written)"
            )
    state = LabelStore(src).load()
    rec = (
        read_recording(src, resample=False, fill_missing=True)
        if {"labelstudio", "eaf"} & set(fmts)
        else None
    )
    prefix = labelstudio_url
    if prefix is None:
        prefix = f"{LABEL_STUDIO_URL}{out_dir.resolve().name}/"
    for f, p in paths.items():
        url = prefix + extra["labelstudio_csv"].name if f == "labelstudio" else None
        write_labels(p, state, fmt=f, recording=rec, overwrite=overwrite, csv_url=url)
    if extra:
        text, columns = labelstudio_series(read_recording(src))  # the canonical 10 Hz
        for p, body in ((extra["labelstudio_csv"], text),
                        (extra["labelstudio_config"], labelstudio_config(columns))):  # fmt: skip
            with atomic_file(p, "w", overwrite=overwrite) as f:
                f.write(body)
    return {**paths, **extra}
