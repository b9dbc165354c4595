"""Recordings as MCAP files of standard ROS 2 messages (``ros2msg`` schemas, ``cdr`` messages).

Example:
    >>> import numpy as np, tempfile, os
    >>> from neme.recording import Recording
    >>> from neme.io.mcap import write_recording, read_recording, recording_info
    >>> t = 1.7e9 + np.arange(100) / 100.0
    >>> rec = Recording.from_arrays(t, joints=np.zeros((100, 21)), walking=np.zeros((100, 3)),
    ...                            currents=np.zeros((100, 8)), id="demo")
    >>> path = os.path.join(tempfile.mkdtemp(), "demo.mcap")
    >>> _ = write_recording(path, rec)
    >>> read_recording(path).rate_hz, read_recording(path, resample=False).rate_hz
    (10.0, 100.0)
    >>> recording_info(path)["topics"]["/joint_states"]["messages"]
    100

Topics (see ``data/README.md`` for the full description):

========================== ============================== ======================================
topic                      type                           content
========================== ============================== ======================================
``/joint_states``          sensor_msgs/msg/JointState     21 upper-body joints (+ legs), rad
``/motor_currents``        sensor_msgs/msg/JointState     ``effort`` = motor current, A
``/walking/command``       geometry_msgs/msg/Twist        linear.x fwd, linear.y lat, angular.z yaw
``/human/skeleton``        geometry_msgs/msg/PoseArray    keypoints, m, frame ``root_link``
``/behaviour/ground_truth`` std_msgs/msg/String           behaviour name at each boundary
``/neme/<channel>``        std_msgs/msg/Float64MultiArray any other channel
========================== ============================== ======================================

Writing encodes whole topics at once with :mod:`neme.io.cdr`; reading decodes whole topics from
the raw chunk bytes with numpy when every message of a topic has the same layout (always so for
files written here) and falls back to ``mcap_ros2``'s decoder otherwise.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import struct
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap.writer import CompressionType, Writer

from neme.errors import ConfigError
from neme.io import (
    McapFormatError,
    MissingJointsError,
    MissingTopicError,
    NemeIOError,
    RecordingExistsError,
    cdr,
)
from neme.io.atomic import TargetExistsError, atomic_file
from neme.io.labels import OverlapError, check_overlaps
from neme.io.mcap_integrity import check_chunk, check_file
from neme.recording import (
    CANONICAL_RATE_HZ,
    CURRENT_NAMES,
    JOINT_NAMES,
    LEG_JOINT_NAMES,
    WALKING_NAMES,
    Channel,
    Recording,
    RecordingMeta,
    RecordingTooLargeError,
    Segment,
)
from neme.recording import resample as _resample
from neme.values import enforce

log = logging.getLogger(__name__)

TOPIC_JOINTS = "/joint_states"
TOPIC_CURRENTS = "/motor_currents"
TOPIC_WALKING = "/walking/command"
TOPIC_HUMAN = "/human/skeleton"
TOPIC_GROUND_TRUTH = "/behaviour/ground_truth"
EXTRA_PREFIX = "/neme/"
METADATA_NAME = "neme.recording"
FORMAT_VERSION = "1"
SKELETON_FRAME = "root_link"

JOINT_STATE = "sensor_msgs/msg/JointState"
TWIST = "geometry_msgs/msg/Twist"
POSE_ARRAY = "geometry_msgs/msg/PoseArray"
STRING = "std_msgs/msg/String"
FLOAT64_MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"

#: Channel metadata the MCAP ``ros2`` profile requires on every channel. rosbag2 stores the
#: publishers' QoS offers there as YAML; an empty string means "no recorded offer", which every
#: rosbag2 version reads as "use the player's default QoS" (reliable, volatile, keep last 10)
#: and which, unlike a YAML profile, does not depend on the reader's metadata version.
ROS2_CHANNEL_METADATA: dict[str, str] = {"offered_qos_profiles": ""}

_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
    None: CompressionType.NONE,
}
_NS = 1_000_000_000


class McapWriteError(NemeIOError, ValueError):
    """A recording that cannot be written as asked (negative times, overlapping segments)."""


# ======================================================================================
# writing
# ======================================================================================
def _to_ns(t: np.ndarray) -> np.ndarray:
    """Seconds (float64) to integer nanoseconds, exact to the float's own precision."""
    t = np.asarray(t, dtype=np.float64)
    whole = np.floor(t)
    return whole.astype(np.int64) * _NS + np.round((t - whole) * _NS).astype(np.int64)


def _from_ns(ns: np.ndarray) -> np.ndarray:
    ns = np.asarray(ns, dtype=np.int64)
    return (ns // _NS).astype(np.float64) + (ns % _NS).astype(np.float64) / _NS


def _scalar_ns(t: float) -> int:
    return int(_to_ns(np.array([t]))[0])


def _split_rows(rows: np.ndarray) -> list[bytes]:
    b = rows.tobytes()
    n = rows.shape[1]
    return [b[i : i + n] for i in range(0, len(b), n)]


def _skeleton_keypoints(ch: Channel) -> list[str] | None:
    """Keypoint names if the columns are exactly ``<kp>.x, <kp>.y, <kp>.z`` triples."""
    kps: list[str] = []
    for c in ch.names:
        kp, _, ax = c.rpartition(".")
        if not kp or ax not in ("x", "y", "z"):
            return None
        if kp not in kps:
            kps.append(kp)
    if len(ch.names) != 3 * len(kps) or not all(f"{k}.{a}" in ch.names for k in kps for a in "xyz"):
        return None
    return kps


@dataclass
class EncodedTopic:
    """One topic's messages, encoded (CDR bytes of the schema ``schema``, one of
    :data:`neme.io.cdr.MSGDEFS`), at log times ``log_ns`` (integer ns): what
    :func:`write_recording` writes for each channel, and what a caller adds with ``topics=``.

    Example:
        >>> t = EncodedTopic("/note", STRING, {}, np.array([0]), [cdr.encode_string("hi")])
        >>> # write_recording(path, rec, topics=[t])
    """

    topic: str
    schema: str
    metadata: dict[str, str]
    log_ns: np.ndarray
    data: list[bytes]


def _topics_for(rec: Recording) -> list[EncodedTopic]:
    ns = _to_ns(rec.timestamps)
    n = len(ns)
    chans = dict(rec.channels)
    out: list[EncodedTopic] = []

    # joints (+ legs, + velocities)
    names = list(JOINT_NAMES)
    pos = [chans.pop("joints").data]
    jmeta = {"position_unit": "rad", "velocity_unit": "rad/s"}
    if "legs" in chans:
        legs = chans.pop("legs")
        names += list(legs.names)
        pos.append(legs.data)
        jmeta["neme.legs"] = json.dumps(list(legs.names))
    position = np.concatenate(pos, axis=1)
    velocity = None
    vel = chans.get("joint_velocities")
    if vel is not None and set(vel.names) <= set(names):
        chans.pop("joint_velocities")
        velocity = np.full((n, len(names)), np.nan)
        for j, c in enumerate(vel.names):
            velocity[:, names.index(c)] = vel.data[:, j]
        jmeta["neme.velocity_columns"] = json.dumps(list(vel.names))
        if vel.unit:
            jmeta["velocity_unit"] = vel.unit
    lay = cdr.joint_state_layout(names, n_velocity=len(names) if velocity is not None else 0)
    vals = {"position": position}
    if velocity is not None:
        vals["velocity"] = velocity
    out.append(
        EncodedTopic(
            TOPIC_JOINTS, JOINT_STATE, jmeta, ns, _split_rows(cdr.encode_batch(lay, ns, **vals))
        )
    )

    # motor currents in the effort field
    cur = chans.pop("currents")
    lay = cdr.joint_state_layout(list(cur.names), n_position=0, n_effort=len(cur.names))
    out.append(
        EncodedTopic(
            TOPIC_CURRENTS,
            JOINT_STATE,
            {"effort_unit": "A", "effort_meaning": "motor current (A), not torque"},
            ns,
            _split_rows(cdr.encode_batch(lay, ns, effort=cur.data)),
        )
    )

    # walking command
    wk = chans.pop("walking")
    tw = np.zeros((n, 6))
    tw[:, 0] = wk.column("forward")
    tw[:, 1] = wk.column("lateral")
    tw[:, 5] = wk.column("yaw_rate")
    out.append(
        EncodedTopic(
            TOPIC_WALKING,
            TWIST,
            {
                "mapping": "linear.x=forward (m/s), linear.y=lateral (m/s), "
                "angular.z=yaw_rate (rad/s)"
            },
            ns,
            _split_rows(cdr.encode_batch(cdr.twist_layout(), None, values=tw)),
        )
    )

    # the human's skeleton
    hum = chans.get("human")
    kps = _skeleton_keypoints(hum) if hum is not None else None
    if kps is not None:
        chans.pop("human")
        poses = np.zeros((n, len(kps), 7))
        for k, kp in enumerate(kps):
            for a, ax in enumerate("xyz"):
                poses[:, k, a] = hum.column(f"{kp}.{ax}")
        poses[:, :, 6] = 1.0
        lay = cdr.pose_array_layout(len(kps), frame_id=SKELETON_FRAME)
        out.append(
            EncodedTopic(
                TOPIC_HUMAN,
                POSE_ARRAY,
                {"keypoints": json.dumps(kps), "unit": hum.unit or "m", "neme.channel": "human"},
                ns,
                _split_rows(cdr.encode_batch(lay, ns, poses=poses.reshape(n, -1))),
            )
        )

    # everything else
    for name, ch in chans.items():
        lay = cdr.float64_multi_array_layout(len(ch.names), label=name)
        out.append(
            EncodedTopic(
                f"{EXTRA_PREFIX}{name}",
                FLOAT64_MULTI_ARRAY,
                {"neme.channel": name, "columns": json.dumps(list(ch.names)), "unit": ch.unit},
                ns,
                _split_rows(cdr.encode_batch(lay, None, data=ch.data)),
            )
        )

    # ground truth at each segment boundary
    try:
        segs = check_overlaps(rec.segments)
    except OverlapError as e:
        raise McapWriteError(f"recording {rec.meta.id!r}: ground truth: {e}") from None
    events = segment_boundaries(segs)
    if events:
        ens = np.array([_scalar_ns(t) for t, _ in events], dtype=np.int64)
        out.append(
            EncodedTopic(
                TOPIC_GROUND_TRUTH,
                STRING,
                {"meaning": "behaviour name from this time on; '' = no segment"},
                ens,
                [cdr.encode_string(b) for _, b in events],
            )
        )
    for t in out:
        if len(t.log_ns) and t.log_ns.min() < 0:
            raise McapWriteError(
                f"recording {rec.meta.id!r}: topic {t.topic} has times before "
                "the epoch (negative); MCAP log times are unsigned"
            )
    return out


def segment_boundaries(segments: Iterable[Segment]) -> list[tuple[float, str]]:
    """(time, behaviour) at each change of non-overlapping segments sorted by start: the name
    at each start, ``""`` where a gap (or the end) follows; what the String topics publish."""
    events: list[tuple[float, str]] = []
    prev_end = None
    for s in segments:
        if prev_end is not None and s.start_s - prev_end > 1e-9:
            events.append((prev_end, ""))
        events.append((s.start_s, s.behaviour))
        prev_end = s.end_s
    if prev_end is not None:
        events.append((prev_end, ""))
    return events


def _metadata(rec: Recording) -> dict[str, str]:
    m = rec.meta
    d = {
        "format_version": FORMAT_VERSION,
        "id": m.id,
        "robot": m.robot,
        "subject": m.subject,
        "source": m.source,
    }
    for k, v in (m.extra or {}).items():
        d[f"extra.{k}"] = json.dumps(v, default=_json_default)
    return d


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"meta.extra value of type {type(o).__name__} is not JSON serialisable")


def write_recording(
    path: str | os.PathLike,
    recording: Recording,
    *,
    chunk_size: int = 4 * 1024 * 1024,
    compression: str | None = "zstd",
    overwrite: bool = False,
    topics: Iterable[EncodedTopic] = (),
) -> Path:
    """Write ``recording`` as an MCAP file of ROS 2 messages, atomically.

    The file appears complete or not at all (written to a temp file in the same folder,
    fsynced, then renamed). An existing file is never overwritten unless ``overwrite=True``.

    Example:
        >>> # write_recording("data/demo/recordings/s01.mcap", rec)

    Args:
        path: destination ``.mcap`` file.
        recording: the recording; its ground-truth segments go to ``/behaviour/ground_truth``.
        chunk_size: uncompressed chunk size in bytes.
        compression: ``"zstd"`` (default), ``"lz4"`` or ``"none"``.
        overwrite: replace an existing file.
        topics: more topics to write beside the recording's own (e.g. the closed-loop bench's
            payload pose and referee events, :mod:`neme.bench.recording`).

    Raises:
        RecordingExistsError: ``path`` exists and ``overwrite`` is False.
        McapWriteError: overlapping segments, negative times, or an added topic that clashes
            with one of the recording's or has an unknown schema.
    """
    path = Path(path)
    if compression not in _COMPRESSION:
        raise ConfigError(f"compression must be one of 'zstd', 'lz4', 'none', not {compression!r}")
    if path.exists() and not overwrite:
        raise RecordingExistsError(
            f"{path} already exists; source recordings are never rewritten. Choose another "
            "name, or pass overwrite=True if this file is a derived copy you mean to replace"
        )
    topics_extra = list(topics)
    topics = _topics_for(recording)
    for t in topics_extra:
        if t.topic in {u.topic for u in topics}:
            raise McapWriteError(f"recording {recording.meta.id!r}: topic {t.topic} twice")
        if t.schema not in cdr.MSGDEFS:
            raise McapWriteError(
                f"recording {recording.meta.id!r}: topic {t.topic} has schema {t.schema!r}; "
                f"known: {', '.join(cdr.MSGDEFS)}"
            )
        log_ns = np.asarray(t.log_ns, dtype=np.int64)
        if len(log_ns) != len(t.data):
            raise McapWriteError(
                f"recording {recording.meta.id!r}: topic {t.topic} has {len(t.data)} messages "
                f"for {len(log_ns)} log times"
            )
        if len(log_ns) and log_ns.min() < 0:
            raise McapWriteError(
                f"recording {recording.meta.id!r}: topic {t.topic} has times before the epoch "
                "(negative); MCAP log times are unsigned"
            )
        topics.append(dataclasses.replace(t, log_ns=log_ns))

    # one log-time order across topics (ties in topic order), as a recorder would produce
    t_all = np.concatenate([t.log_ns for t in topics])
    prio = np.concatenate([np.full(len(t.log_ns), i) for i, t in enumerate(topics)])
    order = np.lexsort((prio, t_all)).tolist()
    datas = [d for t in topics for d in t.data]
    seq = np.concatenate([np.arange(len(t.log_ns)) for t in topics]).tolist()
    t_list = t_all.tolist()

    try:
        with atomic_file(path, "wb", overwrite=overwrite) as f:
            w = Writer(
                f,
                chunk_size=chunk_size,
                compression=_COMPRESSION[compression],
                enable_data_crcs=True,  # every byte of the file is covered by a CRC
            )
            w.start(profile="ros2", library="neme")
            schema_ids: dict[str, int] = {}
            ids = []
            for t in topics:
                if t.schema not in schema_ids:
                    schema_ids[t.schema] = w.register_schema(
                        t.schema, "ros2msg", cdr.MSGDEFS[t.schema].encode()
                    )
                ids.append(
                    w.register_channel(
                        t.topic,
                        "cdr",
                        schema_ids[t.schema],
                        {**ROS2_CHANNEL_METADATA, **t.metadata},
                    )
                )
            chan = np.concatenate(
                [np.full(len(t.log_ns), ids[i]) for i, t in enumerate(topics)]
            ).tolist()
            add = w.add_message
            for j in order:
                tj = t_list[j]
                add(chan[j], tj, datas[j], tj, seq[j])
            w.add_metadata(METADATA_NAME, _metadata(recording))
            w.finish()
    except TargetExistsError as e:
        raise RecordingExistsError(f"{e} (pass overwrite=True to replace it)") from None
    log.debug("wrote %s: %d frames, %d messages", path, len(recording), len(order))
    return path


# ======================================================================================
# reading: raw messages per channel
# ======================================================================================
# Byte layout of the records read here, from the MCAP specification (https://mcap.dev/spec).
# "Records": an opcode (uint8), the content's length (uint64), then the content.
_RECORD_HEADER = struct.Struct("<BQ")
_RECORD_LENGTH_AT = 1  # offset of the content length in a record
_RECORD_HEADER_SIZE = _RECORD_HEADER.size  # 9
# "Opcodes"
_OP_MESSAGE = 0x05
_OP_MESSAGE_INDEX = 0x07
# "Message": channel_id (uint16), sequence (uint32), log_time (uint64), publish_time (uint64),
# then the data to the end of the record.
_MESSAGE_FIELDS = struct.Struct("<HIQ")  # channel_id, sequence, log_time
_MESSAGE_PREFIX = 2 + 4 + 8 + 8  # content bytes before the data
_MESSAGE_LOG_TIME_AT = _RECORD_HEADER_SIZE + 2 + 4  # offset of log_time in the record
_MESSAGE_DATA_AT = _RECORD_HEADER_SIZE + _MESSAGE_PREFIX  # offset of the data in the record
# "Chunk" records are checked and uncompressed by neme.io.mcap_integrity.check_chunk.
# "Message Index": channel_id (uint16), records (uint32 byte length, then (log_time, offset)
# uint64 pairs, the offsets into the chunk's uncompressed records).
_MESSAGE_INDEX_FIELDS = struct.Struct("<HI")  # channel_id, byte length of the pairs
_MESSAGE_INDEX_PAIRS_AT = _RECORD_HEADER_SIZE + _MESSAGE_INDEX_FIELDS.size


@dataclass
class _Raw:
    """The raw messages of one channel: pieces of (buffer, data starts, data lengths, log ns)."""

    pieces: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = field(
        default_factory=list
    )

    @property
    def count(self) -> int:
        return sum(len(p[1]) for p in self.pieces)

    def log_ns(self) -> np.ndarray:
        return np.concatenate([p[3] for p in self.pieces]) if self.pieces else np.zeros(0, np.int64)

    def first(self) -> bytes:
        for buf, st, ln, _ in self.pieces:
            if len(st):
                return buf[st[0] : st[0] + ln[0]].tobytes()
        raise IndexError("no messages")

    def messages(self):
        for buf, st, ln, _ in self.pieces:
            for s, n in zip(st.tolist(), ln.tolist()):
                yield buf[s : s + n].tobytes()


def _u64_at(buf: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """The little-endian uint64 at each of ``offsets`` in the bytes ``buf``, as int64.

    >>> _u64_at(np.frombuffer(bytes([0, 1, 0, 0, 0, 0, 0, 0, 0]), np.uint8), np.array([0, 1]))
    array([256,   1])
    """
    rows = np.ascontiguousarray(buf[offsets[:, None] + np.arange(8)])
    return rows.view("<u8").ravel().astype(np.int64)


def _scan_chunk(
    data: bytes, mi_bytes: bytes | None, wanted: set[int], out: dict[int, _Raw], where: str
) -> None:
    """Add the messages of the ``wanted`` channels in one chunk's records (``data``,
    uncompressed and checked, with its Message Index records ``mi_bytes`` if any) to ``out``;
    ``where`` names the chunk in errors."""
    buf = np.frombuffer(data, dtype=np.uint8)
    n_buf = len(buf)
    # vectorised path: message indexes give each channel's record offsets
    if mi_bytes:
        q, n = 0, len(mi_bytes)
        while q < n:
            op, ln = _RECORD_HEADER.unpack_from(mi_bytes, q)
            if op == _OP_MESSAGE_INDEX:
                ch, alen = _MESSAGE_INDEX_FIELDS.unpack_from(mi_bytes, q + _RECORD_HEADER_SIZE)
                if ch in wanted and alen:
                    pairs = np.frombuffer(
                        mi_bytes, dtype="<u8", count=alen // 8, offset=q + _MESSAGE_INDEX_PAIRS_AT
                    )
                    off = pairs[1::2].astype(np.int64)
                    if len(off) and (off.min() < 0 or off.max() + _MESSAGE_DATA_AT > n_buf):
                        raise McapFormatError(f"{where}: its message index points outside it")
                    if np.any(buf[off] != _OP_MESSAGE):
                        raise McapFormatError(
                            f"{where}: its message index points at a non-message record"
                        )
                    rl = _u64_at(buf, off + _RECORD_LENGTH_AT)
                    lt = _u64_at(buf, off + _MESSAGE_LOG_TIME_AT)
                    if np.any(lt != pairs[0::2].astype(np.int64)) or len(np.unique(off)) != len(
                        off
                    ):
                        raise McapFormatError(
                            f"{where}: its message index disagrees with its messages' times"
                        )
                    owner = buf[off + _RECORD_HEADER_SIZE].astype(np.int64) | (
                        buf[off + _RECORD_HEADER_SIZE + 1].astype(np.int64) << 8
                    )
                    if np.any(owner != ch) or np.any(off + _RECORD_HEADER_SIZE + rl > n_buf):
                        raise McapFormatError(
                            f"{where}: its message index disagrees with its records"
                        )
                    if np.any(rl < _MESSAGE_PREFIX):
                        raise McapFormatError(f"{where}: a message record is too short")
                    out.setdefault(ch, _Raw()).pieces.append(
                        (buf, off + _MESSAGE_DATA_AT, rl - _MESSAGE_PREFIX, lt)
                    )
            q += _RECORD_HEADER_SIZE + ln
        return
    # walk the records
    per: dict[int, tuple[list, list, list]] = {}
    pos, n = 0, len(data)
    while pos < n:
        op, ln = _RECORD_HEADER.unpack_from(data, pos)
        if pos + _RECORD_HEADER_SIZE + ln > n or (op == _OP_MESSAGE and ln < _MESSAGE_PREFIX):
            raise McapFormatError(f"{where}: a record at byte {pos} runs past its end")
        if op == _OP_MESSAGE:
            ch, _, lt = _MESSAGE_FIELDS.unpack_from(data, pos + _RECORD_HEADER_SIZE)
            if ch in wanted:
                lst = per.get(ch)
                if lst is None:
                    lst = per[ch] = ([], [], [])
                lst[0].append(pos + _MESSAGE_DATA_AT)
                lst[1].append(ln - _MESSAGE_PREFIX)
                lst[2].append(lt)
        pos += _RECORD_HEADER_SIZE + ln
    for ch, (st, ln, lt) in per.items():
        out.setdefault(ch, _Raw()).pieces.append(
            (buf, np.array(st, np.int64), np.array(ln, np.int64), np.array(lt, np.int64))
        )


@dataclass
class _File:
    path: Path
    channels: dict  # id -> mcap Channel
    schemas: dict  # id -> mcap Schema
    raw: dict[int, _Raw]
    metadata: dict[str, dict[str, str]]

    def topic(self, name: str):
        for c in self.channels.values():
            if c.topic == name:
                return c
        return None

    def schema_name(self, ch) -> str:
        s = self.schemas.get(ch.schema_id)
        return s.name if s is not None else ""

    def with_messages(self, name: str, schema: str):
        """The channel of topic ``name`` if it has messages of ``schema``, else None."""
        ch = self.topic(name)
        if ch is None or self.schema_name(ch) != schema or not self.raw.get(ch.id, _Raw()).count:
            return None
        return ch


def _open_reader(path: Path, f):
    if path.stat().st_size == 0:
        raise McapFormatError(f"{path} is empty (0 bytes): not an MCAP file")
    try:
        return make_reader(f, validate_crcs=True)
    except (McapError, ValueError, struct.error, EOFError) as e:
        raise McapFormatError(f"{path} is not a readable MCAP file ({e})") from e


def _load(path: Path, wanted_types: Iterable[str]) -> _File:
    """The messages of ``wanted_types`` of a file whose integrity is checked first
    (:mod:`neme.io.mcap_integrity`); any damage raises :class:`McapFormatError` naming it."""
    check_file(path)
    try:
        return _load_checked(path, set(wanted_types))
    except McapFormatError:
        raise
    except _damage_errors() as e:
        raise McapFormatError(f"{path} is damaged or not a NeME-readable MCAP file ({e})") from e


def _damage_errors() -> tuple[type[BaseException], ...]:
    """What the mcap library and the decompressors raise on damaged bytes."""
    import zstandard

    return (
        McapError,
        ValueError,
        struct.error,
        EOFError,
        IndexError,
        KeyError,
        zstandard.ZstdError,
        RuntimeError,
    )  # fmt: skip  (RuntimeError: lz4.frame's)


def _load_checked(path: Path, wanted_types: set[str]) -> _File:
    with open(path, "rb") as f:
        reader = _open_reader(path, f)
        try:
            summary = reader.get_summary()
        except (McapError, ValueError, struct.error, EOFError) as e:
            summary = None
            log.warning("%s: unreadable summary (%s); scanning the whole file", path, e)
        if summary is not None and summary.chunk_indexes:
            chans, schemas = dict(summary.channels), dict(summary.schemas)
            wanted = {
                i
                for i, c in chans.items()
                if c.message_encoding == "cdr"
                and schemas.get(c.schema_id) is not None
                and schemas[c.schema_id].name in wanted_types
            }
            raw: dict[int, _Raw] = {}
            for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
                if ci.message_index_offsets and not (set(ci.message_index_offsets) & wanted):
                    continue
                f.seek(ci.chunk_start_offset)
                blob = f.read(ci.chunk_length + ci.message_index_length)
                if len(blob) < ci.chunk_length:
                    raise McapFormatError(
                        f"{path}: truncated chunk at byte {ci.chunk_start_offset}"
                    )
                mi = blob[ci.chunk_length :] if ci.message_index_offsets else None
                _, data = check_chunk(blob[: ci.chunk_length], path, ci.chunk_start_offset)
                where = f"{path}: chunk at byte {ci.chunk_start_offset}"
                _scan_chunk(data, mi, wanted, raw, where)
            counts = summary.statistics.channel_message_counts if summary.statistics else {}
            for ch in wanted:  # the summary (CRC-checked) says how many there are
                if ch in counts and raw.get(ch, _Raw()).count != counts[ch]:
                    raise McapFormatError(
                        f"{path}: topic {chans[ch].topic}: {raw.get(ch, _Raw()).count} messages "
                        f"found where the summary counts {counts[ch]}: the file is damaged"
                    )
            try:
                metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            except (McapError, ValueError, struct.error) as e:
                log.warning("%s: unreadable metadata (%s)", path, e)
                metadata = {}
        else:
            chans, schemas, raw, metadata = _scan_linear(path, f, wanted_types)
    return _File(path, chans, schemas, raw, metadata)


def _scan_linear(path: Path, f, wanted_types):
    """Fallback for files without a chunk index: read every record in order."""
    f.seek(0)
    chans, schemas, metadata = {}, {}, {}
    per: dict[int, list] = {}
    try:
        rd = NonSeekingReader(f, validate_crcs=True)
        for schema, channel, msg in rd.iter_messages(log_time_order=False):
            chans[channel.id] = channel
            if schema is not None:
                schemas[schema.id] = schema
            if (
                schema is not None
                and schema.name in wanted_types
                and channel.message_encoding == "cdr"
            ):
                per.setdefault(channel.id, []).append((msg.log_time, msg.data))
        f.seek(0)
        metadata = {m.name: dict(m.metadata) for m in NonSeekingReader(f).iter_metadata()}
    except (McapError, ValueError, struct.error, EOFError) as e:
        raise McapFormatError(f"{path} is not a readable MCAP file ({e})") from e
    raw: dict[int, _Raw] = {}
    for ch, msgs in per.items():
        lens = np.array([len(d) for _, d in msgs], np.int64)
        starts = np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.int64)
        buf = np.frombuffer(b"".join(d for _, d in msgs), np.uint8)
        raw[ch] = _Raw([(buf, starts, lens, np.array([t for t, _ in msgs], np.int64))])
    return chans, schemas, raw, metadata


# ======================================================================================
# reading: decoding topics
# ======================================================================================
def _decode_uniform(raw: _Raw, schema_name: str):
    """(layout, {slot: array}, log_ns) if every message has one layout, else None."""
    try:
        lay = cdr.parse_layout(schema_name, raw.first())
    except (cdr.CdrError, KeyError):
        return None
    parts: list[dict[str, np.ndarray]] = []
    for buf, st, ln, _lt in raw.pieces:
        if len(st) == 0:
            continue
        if np.any(ln != lay.size):
            return None
        # gather the equal-length messages into an (n, size) array: joining slices of one
        # memoryview is several times faster than fancy indexing with an (n, size) index
        view, size = memoryview(buf), lay.size
        rows = np.frombuffer(b"".join([view[a : a + size] for a in st.tolist()]), np.uint8).reshape(
            len(st), size
        )
        if not cdr.rows_match(lay, rows):
            return None
        parts.append(cdr.decode_batch(lay, rows))
    res = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    return lay, res, raw.log_ns()


def _decoder_for(file: _File, ch):
    from mcap_ros2.decoder import DecoderFactory

    dec = DecoderFactory().decoder_for(ch.message_encoding, file.schemas.get(ch.schema_id))
    if dec is None:
        raise McapFormatError(f"{file.path}: topic {ch.topic}: cannot decode its messages")
    return dec


def _order(log_ns: np.ndarray, path: Path, topic: str) -> np.ndarray:
    """A stable sort by log time; raises if two messages share a time (non-increasing)."""
    if len(log_ns) == 0:
        raise McapFormatError(f"{path}: topic {topic} has no messages")
    idx = np.argsort(log_ns, kind="stable")
    d = np.diff(log_ns[idx])
    if np.any(d <= 0):
        k = int(np.argmax(d <= 0))
        raise McapFormatError(
            f"{path}: topic {topic}: timestamps must increase strictly, but messages "
            f"{idx[k]} and {idx[k + 1]} share log time {log_ns[idx[k]] / 1e9:.9f} s; "
            "fix the recorder's clock or drop the duplicate messages"
        )
    return idx


@dataclass
class _JointSeries:
    """Per-joint samples of a JointState topic: name -> (log_ns, value) for one field."""

    names: list[str]
    series: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]  # field -> name -> (t, v)
    uniform_t: np.ndarray | None = None


def _check_unique(names, path: Path, topic: str) -> None:
    twice = sorted({n for n in names if list(names).count(n) > 1})
    if twice:
        raise McapFormatError(
            f"{path}: topic {topic}: joint names appear twice in one message: {', '.join(twice)}"
        )


def _joint_series(file: _File, ch) -> _JointSeries:
    raw = file.raw.get(ch.id, _Raw())
    if raw.count == 0:
        raise McapFormatError(f"{file.path}: topic {ch.topic} has no messages")
    got = _decode_uniform(raw, JOINT_STATE)
    fields = ("position", "velocity", "effort")
    if got is not None:
        lay, res, lt = got
        idx = _order(lt, file.path, ch.topic)
        t = lt[idx]
        names = lay.info["names"]
        _check_unique(names, file.path, ch.topic)
        series = {}
        for fld in fields:
            arr = res[fld][idx]
            if arr.shape[1] == len(names):
                series[fld] = {n: (t, arr[:, j]) for j, n in enumerate(names)}
            else:
                series[fld] = {}
        return _JointSeries(list(names), series, t)
    # general path: names vary between messages
    dec = _decoder_for(file, ch)
    acc: dict[str, dict[str, tuple[list, list]]] = {f: {} for f in fields}
    lt_all = raw.log_ns()
    order_names: list[str] = []
    for t, data in zip(lt_all.tolist(), raw.messages()):
        m = dec(data)
        if len(set(m.name)) != len(m.name):
            _check_unique(m.name, file.path, ch.topic)
        for fld in fields:
            vals = getattr(m, fld)
            if len(vals) != len(m.name):
                continue
            for n, v in zip(m.name, vals):
                a = acc[fld].setdefault(n, ([], []))
                a[0].append(t)
                a[1].append(v)
        for n in m.name:
            if n not in order_names:
                order_names.append(n)
    series = {}
    for fld in fields:
        series[fld] = {}
        for n, (ts, vs) in acc[fld].items():
            ts = np.array(ts, np.int64)
            idx = _order(ts, file.path, f"{ch.topic} (joint {n})")
            series[fld][n] = (ts[idx], np.array(vs, float)[idx])
    return _JointSeries(order_names, series, None)


def _topic_values(
    file: _File,
    ch,
    schema: str,
    fast: Callable[[dict[str, np.ndarray]], np.ndarray],
    slow: Callable[[list], np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """(log_ns, values) of the topic ``ch``, sorted by log time.

    When its messages share one layout they are decoded together by :mod:`neme.io.cdr` and
    ``fast`` picks the values from the decoded slots; otherwise ``mcap_ros2``'s decoder
    decodes them one by one and ``slow`` makes the values from the decoded messages.
    """
    raw = file.raw[ch.id]
    got = _decode_uniform(raw, schema)
    if got is not None:
        _, res, lt = got
        v = fast(res)
    else:
        dec = _decoder_for(file, ch)
        lt = raw.log_ns()
        v = slow([dec(d) for d in raw.messages()])
    idx = _order(lt, file.path, ch.topic)
    return lt[idx], v[idx]


def _stack(rows: list, file: _File, ch, what: str, *inner: int) -> np.ndarray:
    """The ``rows`` (one per message) as an (n, k, *inner) float array; raises if their
    length k varies between messages (``what`` names it)."""
    k = {len(r) for r in rows}
    if len(k) != 1:
        raise McapFormatError(
            f"{file.path}: topic {ch.topic}: {what} varies between messages ({sorted(k)})"
        )
    return np.array(rows, float).reshape(len(rows), k.pop(), *inner)


def _twist(file: _File, ch) -> tuple[np.ndarray, np.ndarray]:
    """(log_ns, (n, 3) forward, lateral, yaw rate)."""
    lt, v = _topic_values(
        file,
        ch,
        TWIST,
        lambda res: res["values"],
        lambda msgs: np.array(
            [
                [m.linear.x, m.linear.y, m.linear.z, m.angular.x, m.angular.y, m.angular.z]
                for m in msgs
            ],
            float,
        ).reshape(-1, 6),
    )
    return lt, v[:, [0, 1, 5]]


def _poses(file: _File, ch) -> tuple[np.ndarray, np.ndarray]:
    """(log_ns, (n, K, 3) positions)."""
    return _topic_values(
        file,
        ch,
        POSE_ARRAY,
        lambda res: res["poses"].reshape(len(res["poses"]), -1, 7)[:, :, :3],
        lambda msgs: _stack(
            [[[q.position.x, q.position.y, q.position.z] for q in m.poses] for m in msgs],
            file,
            ch,
            "the number of poses",
            3,
        ),
    )


def _multi_array(file: _File, ch) -> tuple[np.ndarray, np.ndarray]:
    """(log_ns, (n, k) values)."""
    return _topic_values(
        file,
        ch,
        FLOAT64_MULTI_ARRAY,
        lambda res: res["data"],
        lambda msgs: _stack([list(m.data) for m in msgs], file, ch, "the array length"),
    )


def _strings(file: _File, ch) -> tuple[np.ndarray, list[str]]:
    raw = file.raw[ch.id]
    lt = raw.log_ns()
    try:
        vals = [cdr.decode_string(d) for d in raw.messages()]
    except (cdr.CdrError, UnicodeDecodeError, struct.error):
        dec = _decoder_for(file, ch)
        vals = [dec(d).data for d in raw.messages()]
    idx = np.argsort(lt, kind="stable")
    return lt[idx], [vals[i] for i in idx]


# alignment onto the joint-state time base -----------------------------------------------
def _align_linear(t_src: np.ndarray, v: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Linear interpolation of each column (edge values held outside the source range)."""
    if len(t_src) == len(t_dst) and np.array_equal(t_src, t_dst):
        return np.asarray(v, float).reshape(len(t_dst), -1)
    ts = _from_ns(t_src) - _from_ns(t_dst[:1])[0]
    td = _from_ns(t_dst) - _from_ns(t_dst[:1])[0]
    v = np.asarray(v, float).reshape(len(ts), -1)
    return (
        np.stack([np.interp(td, ts, v[:, j]) for j in range(v.shape[1])], axis=1)
        if v.shape[1]
        else np.zeros((len(td), 0))
    )


def _align_hold(t_src: np.ndarray, v: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Zero-order hold: the last sample at or before each time (the first one before it)."""
    if len(t_src) == len(t_dst) and np.array_equal(t_src, t_dst):
        return np.asarray(v, float).reshape(len(t_dst), -1)
    idx = np.clip(np.searchsorted(t_src, t_dst, side="right") - 1, 0, len(t_src) - 1)
    return np.asarray(v, float)[idx]


def _pick_joint_topic(file: _File, joint_topic: str | None):
    js = [c for c in file.channels.values() if file.schema_name(c) == JOINT_STATE]
    if joint_topic is not None:
        ch = file.topic(joint_topic)
        if ch is None or file.schema_name(ch) != JOINT_STATE:
            raise McapFormatError(
                f"{file.path}: no {JOINT_STATE} topic {joint_topic!r}; JointState topics: "
                f"{[c.topic for c in js]}"
            )
        return ch, _joint_series(file, ch)
    cands = [c for c in js if c.topic != TOPIC_CURRENTS and file.raw.get(c.id, _Raw()).count]
    if not cands:
        topics = sorted(c.topic for c in file.channels.values())
        raise McapFormatError(
            f"{file.path}: no {JOINT_STATE} topic with messages "
            f"(topics: {topics}); a NeME recording needs the 21 joints"
        )
    cands.sort(key=lambda c: (c.topic != TOPIC_JOINTS, -file.raw[c.id].count))
    best = None
    for c in cands:
        s = _joint_series(file, c)
        missing = [j for j in JOINT_NAMES if j not in s.series["position"]]
        if not missing:
            return c, s
        if best is None or len(missing) < len(best[2]):
            best = (c, s, missing)
    c, _, missing = best
    raise MissingJointsError(
        f"{file.path}: topic {c.topic} lacks {len(missing)} of the 21 required joints: "
        f"{', '.join(missing)} (other JointState topics: {[x.topic for x in cands if x is not c]}); "
        "pass joint_topic=... if the joints are on another topic"
    )


def _absent(
    path: Path, problem: str, channel: str, n: int, d: int, fill_missing: bool, filled: list[str]
) -> np.ndarray:
    """(n, d) zeros for the absent ``channel`` if ``fill_missing`` (noted in ``filled``), else
    :class:`MissingTopicError` saying the ``problem``."""
    if not fill_missing:
        raise MissingTopicError(
            f"{path}: {problem}; pass fill_missing=True to fill the {channel} channel with zeros"
        )
    filled.append(channel)
    return np.zeros((n, d))


def _read_native(path: Path, joint_topic: str | None, fill_missing: bool) -> Recording:
    file = _load(path, {JOINT_STATE, TWIST, POSE_ARRAY, STRING, FLOAT64_MULTI_ARRAY})
    if not any(r.count for r in file.raw.values()):
        raise McapFormatError(
            f"{path}: the file has no messages NeME can read "
            f"(topics: {sorted(c.topic for c in file.channels.values())})"
        )
    jch, js = _pick_joint_topic(file, joint_topic)
    pos = js.series["position"]
    if js.uniform_t is not None:
        t = js.uniform_t
    else:  # the time base: the required joint with the most samples
        t = max((pos[j][0] for j in JOINT_NAMES), key=len)
    _check_increasing(t, path, jch.topic)

    def col(fld: str, name: str) -> np.ndarray:
        ts, v = js.series[fld][name]
        return v if ts is t else _align_linear(ts, v, t)[:, 0]

    chans: dict[str, Channel] = {}
    chans["joints"] = Channel(
        "joints", JOINT_NAMES, np.stack([col("position", j) for j in JOINT_NAMES], 1), "rad"
    )
    legs_meta = jch.metadata.get("neme.legs")
    legs = json.loads(legs_meta) if legs_meta else [j for j in LEG_JOINT_NAMES if j in pos]
    legs = [j for j in legs if j in pos]
    if legs:
        chans["legs"] = Channel(
            "legs", tuple(legs), np.stack([col("position", j) for j in legs], 1), "rad"
        )
    vel = js.series["velocity"]
    vcols_meta = jch.metadata.get("neme.velocity_columns")
    vcols = json.loads(vcols_meta) if vcols_meta else [j for j in (*JOINT_NAMES, *legs) if j in vel]
    vcols = [j for j in vcols if j in vel]
    if vcols:
        chans["joint_velocities"] = Channel(
            "joint_velocities",
            tuple(vcols),
            np.stack([col("velocity", j) for j in vcols], 1),
            jch.metadata.get("velocity_unit", "rad/s"),
        )

    filled: list[str] = []
    # currents
    cch = file.with_messages(TOPIC_CURRENTS, JOINT_STATE)
    if cch is not None:
        cs = _joint_series(file, cch)
        eff = cs.series["effort"]
        miss = [c for c in CURRENT_NAMES if c not in eff]
        if miss and not fill_missing:
            raise MissingTopicError(
                f"{path}: topic {TOPIC_CURRENTS} lacks the currents of "
                f"{', '.join(miss)} in its effort field; pass fill_missing=True "
                "to fill them with zeros"
            )
        cur = np.zeros((len(t), len(CURRENT_NAMES)))
        for j, c in enumerate(CURRENT_NAMES):
            if c in eff:
                cur[:, j] = _align_linear(eff[c][0], eff[c][1], t)[:, 0]
            else:
                filled.append(f"currents.{c}")
    else:
        problem = f"no {TOPIC_CURRENTS} topic ({JOINT_STATE}, effort = motor current in A)"
        cur = _absent(path, problem, "currents", len(t), len(CURRENT_NAMES), fill_missing, filled)
    chans["currents"] = Channel("currents", CURRENT_NAMES, cur, "A")
    # walking
    wch = file.with_messages(TOPIC_WALKING, TWIST)
    if wch is not None:
        wt, wv = _twist(file, wch)
        walk = _align_hold(wt, wv, t)
    else:
        problem = f"no {TOPIC_WALKING} topic ({TWIST})"
        walk = _absent(path, problem, "walking", len(t), len(WALKING_NAMES), fill_missing, filled)
    chans["walking"] = Channel("walking", WALKING_NAMES, walk, "m/s, m/s, rad/s")
    # skeleton
    hch = file.with_messages(TOPIC_HUMAN, POSE_ARRAY)
    if hch is not None:
        ht, hp = _poses(file, hch)
        kps = (
            json.loads(hch.metadata["keypoints"])
            if "keypoints" in hch.metadata
            else [f"kp{k}" for k in range(hp.shape[1])]
        )
        if len(kps) != hp.shape[1]:
            raise McapFormatError(
                f"{path}: topic {TOPIC_HUMAN}: {len(kps)} keypoint names in "
                f"the channel metadata for {hp.shape[1]} poses"
            )
        name = hch.metadata.get("neme.channel", "human")
        chans[name] = Channel(
            name,
            tuple(f"{k}.{a}" for k in kps for a in "xyz"),
            _align_linear(ht, hp.reshape(len(ht), -1), t),
            hch.metadata.get("unit", "m"),
        )
    # extra channels
    for c in file.channels.values():
        if not c.topic.startswith(EXTRA_PREFIX) or file.schema_name(c) != FLOAT64_MULTI_ARRAY:
            continue
        if not file.raw.get(c.id, _Raw()).count:
            continue
        et, ev = _multi_array(file, c)
        name = c.metadata.get("neme.channel", c.topic[len(EXTRA_PREFIX) :])
        cols = (
            tuple(json.loads(c.metadata["columns"]))
            if "columns" in c.metadata
            else tuple(f"c{k}" for k in range(ev.shape[1]))
        )
        if len(cols) != ev.shape[1]:
            raise McapFormatError(
                f"{path}: topic {c.topic}: {len(cols)} column names for "
                f"arrays of {ev.shape[1]} values"
            )
        chans[name] = Channel(name, cols, _align_linear(et, ev, t), c.metadata.get("unit", ""))

    ts = _from_ns(t)
    # ground truth
    segs: list[Segment] = []
    gch = file.with_messages(TOPIC_GROUND_TRUTH, STRING)
    if gch is not None:
        gt, gv = _strings(file, gch)
        period = float(np.median(np.diff(ts))) if len(ts) > 1 else 0.1
        end_of_rec = float(ts[-1]) + period
        g_s = _from_ns(gt)
        keep = [0] + [i for i in range(1, len(gv)) if gv[i] != gv[i - 1]]
        for a, i in enumerate(keep):
            if not gv[i]:
                continue
            end = float(g_s[keep[a + 1]]) if a + 1 < len(keep) else end_of_rec
            if end <= g_s[i]:
                continue
            try:
                segs.append(Segment(float(g_s[i]), end, gv[i], "human", "ground_truth"))
            except ValueError as e:
                raise McapFormatError(f"{path}: topic {TOPIC_GROUND_TRUTH}: {e}") from e

    md = file.metadata.get(METADATA_NAME, {})
    extra = {k[6:]: _loads(v) for k, v in md.items() if k.startswith("extra.")}
    if filled:
        extra["filled"] = filled
    meta = RecordingMeta(
        id=md.get("id", path.stem),
        robot=md.get("robot", "ergoCubSN001"),
        subject=md.get("subject", ""),
        source=md.get("source", f"mcap:{path.name}"),
        extra=extra,
    )
    return Recording(ts, chans, meta, tuple(segs))


def _loads(v: str):
    try:
        return json.loads(v)
    except ValueError:
        return v


def _check_increasing(t: np.ndarray, path: Path, topic: str) -> None:
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise McapFormatError(
            f"{path}: topic {topic}: timestamps must increase strictly "
            f"(message {k + 1} at {t[k + 1] / 1e9:.9f} s)"
        )


def read_recording(
    path: str | os.PathLike,
    *,
    rate_hz: float = CANONICAL_RATE_HZ,
    resample: bool = True,
    joint_topic: str | None = None,
    fill_missing: bool = False,
    max_mb: float | None = None,
    on_bad: str = "refuse",
) -> Recording:
    """Read an MCAP recording (ours or anyone's ROS 2 bag) as a :class:`Recording`.

    Every topic is first aligned to the joint-state timestamps (linear interpolation; the
    walking command by zero-order hold), then, with ``resample=True``, the whole recording is
    resampled onto ``t0 + k / rate_hz`` by :func:`neme.recording.resample`. Timestamps are the
    messages' log times, in seconds.

    Example:
        >>> # rec = read_recording("bag.mcap", joint_topic="/robot/joint_states")

    Args:
        path: the ``.mcap`` file.
        rate_hz: the resampling rate (the canonical 10 Hz).
        resample: False returns the joint-state rate of the file.
        joint_topic: the JointState topic with the joints (default ``/joint_states``, else the
            JointState topic that has all 21 joints).
        fill_missing: fill an absent currents or walking topic with zeros instead of raising;
            what was filled is listed in ``meta.extra["filled"]``.
        max_mb: the memory the resampled recording may take (MiB; default
            :data:`neme.recording.MAX_READ_MB` or ``NEME_MAX_READ_MB``).
        on_bad: NaN, infinite or implausible values (:mod:`neme.values`) are refused
            (``"refuse"``, the default) or listed in ``meta.extra["bad_values"]`` (``"report"``).

    Raises:
        McapFormatError: empty or unreadable file, no JointState topic, non-increasing times.
        MissingJointsError: the joint topic lacks required joints (they are named).
        MissingTopicError: no currents or walking topic and ``fill_missing`` is False.
        RecordingTooLargeError: resampling would take more than ``max_mb`` (a gap of days).
        McapValueError: NaN, infinite or implausible values (the channel and frames named).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no recording file {path}")
    rec = enforce(_read_native(path, joint_topic, fill_missing), on_bad, source=str(path))
    if resample:
        native = rec.rate_hz
        extra = dict(rec.meta.extra)
        try:
            rec = _resample(rec, rate_hz, max_mb=max_mb)
        except RecordingTooLargeError as e:
            raise RecordingTooLargeError(f"{path}: {e}") from None
        extra["resampled"] = {
            "rate_hz": rate_hz,
            "source_rate_hz": native,
            "method": "linear; walking zero-order hold",
        }
        rec = dataclasses.replace(rec, meta=dataclasses.replace(rec.meta, extra=extra))
    return rec


def recording_info(path: str | os.PathLike) -> dict:
    """A cheap summary of an MCAP file from its summary section (no full decode).

    Returns a dict with ``path``, ``size_bytes``, ``topics`` (topic -> schema, messages,
    metadata), ``message_count``, ``start_s``, ``end_s``, ``duration_s``, ``joints`` (names in
    the first message of the joint topic), ``joint_topic`` and ``metadata`` (the
    ``neme.recording`` record, extras JSON-decoded), ``joint_start_s`` and ``joint_end_s``
    (the first and last joint-state times in seconds, converted as :func:`read_recording` does:
    the frames' span, which the file's own span may exceed; None without joint states).

    Example:
        >>> # info = recording_info("data/demo/recordings/s01_session1.mcap")
        >>> # info["metadata"]["id"], info["joint_end_s"] - info["joint_start_s"]
    """
    path = Path(path)
    check_file(path, data=False)  # the framing and the summary's CRC: cheap
    try:
        return _info_checked(path)
    except McapFormatError:
        raise
    except _damage_errors() as e:
        raise McapFormatError(f"{path} is damaged or not a NeME-readable MCAP file ({e})") from e


def _info_checked(path: Path) -> dict:
    with open(path, "rb") as f:
        reader = _open_reader(path, f)
        try:
            summary = reader.get_summary()
        except (McapError, ValueError, struct.error, EOFError) as e:
            raise McapFormatError(f"{path}: unreadable summary section ({e})") from e
        if summary is None or summary.statistics is None:
            raise McapFormatError(
                f"{path} has no summary section with statistics; use read_recording() to scan it"
            )
        st = summary.statistics
        topics = {}
        for cid, c in summary.channels.items():
            s = summary.schemas.get(c.schema_id)
            topics[c.topic] = {
                "schema": s.name if s else "",
                "messages": int(st.channel_message_counts.get(cid, 0)),
                "metadata": dict(c.metadata),
            }
        jt = (
            TOPIC_JOINTS
            if TOPIC_JOINTS in topics
            else next(
                (
                    t
                    for t, v in topics.items()
                    if v["schema"] == JOINT_STATE and t != TOPIC_CURRENTS
                ),
                None,
            )
        )
        joints: list[str] = []
        joint_span: tuple[float, float] | None = None
        if jt is not None and topics[jt]["messages"]:
            _, _, msg = next(reader.iter_messages(topics=[jt]))
            try:
                joints = cdr.parse_layout(JOINT_STATE, msg.data).info["names"]
            except (cdr.CdrError, KeyError):
                joints = []
            try:
                _, _, last = next(reader.iter_messages(topics=[jt], reverse=True))
                first_s, last_s = _from_ns(np.array([msg.log_time, last.log_time], np.int64))
                joint_span = (float(first_s), float(last_s))
            except (StopIteration, McapError, ValueError, struct.error, EOFError) as e:
                log.debug("%s: no last joint-state message (%s)", path, e)
        metadata = {}
        for m in reader.iter_metadata():
            if m.name == METADATA_NAME:
                metadata = {
                    k[6:] if k.startswith("extra.") else k: _loads(v)
                    if k.startswith("extra.")
                    else v
                    for k, v in m.metadata.items()
                }
    start, end = st.message_start_time, st.message_end_time
    return {
        "path": str(path),
        "size_bytes": path.stat().st_size,
        "topics": topics,
        "message_count": int(st.message_count),
        "start_s": start / 1e9,
        "end_s": end / 1e9,
        "duration_s": (end - start) / 1e9 if st.message_count else 0.0,
        "joint_topic": jt,
        "joints": joints,
        "metadata": metadata,
        "chunks": int(st.chunk_count),
        "joint_start_s": joint_span[0] if joint_span else None,
        "joint_end_s": joint_span[1] if joint_span else None,
    }
