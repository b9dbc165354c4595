"""A small, fast CDR codec for the few fixed ROS 2 message layouts NeME writes and reads.

Example:
    >>> import numpy as np
    >>> from neme.io.cdr import joint_state_layout, encode_batch, decode_batch
    >>> lay = joint_state_layout(["a", "b"], frame_id="", n_position=2)
    >>> rows = encode_batch(lay, np.array([1_000_000_000]), position=np.array([[0.5, -1.0]]))
    >>> decode_batch(lay, rows)["position"].tolist()
    [[0.5, -1.0]]

CDR (XCDR1, little endian) as ROS 2 writes it: a 4-byte encapsulation header ``00 01 00 00``,
then the fields, each aligned to its own size *relative to the end of the header*; a string is
a ``uint32`` length (including the NUL), the bytes and a NUL; a sequence is a ``uint32`` count
then its elements (a ``float64`` element aligned to 8; an empty sequence has no padding).

A :class:`Layout` is the byte image of one message whose variable parts (the time stamp and the
``float64`` arrays) sit at known offsets: once the names and the array lengths are fixed, every
message of a topic has the same length and the same constant bytes, so a whole topic is encoded
or decoded at once with numpy (:func:`encode_batch`, :func:`decode_batch`). :func:`parse_layout`
finds the layout of a message written by anyone, so the reader can check that a topic really is
uniform before taking the fast path.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np

from neme.errors import NemeError

SEPARATOR = "=" * 80

_TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
_HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
_VECTOR3 = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
_POSE = "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n"
_POINT = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
_QUAT = "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
_MA_LAYOUT = "MSG: std_msgs/MultiArrayLayout\nMultiArrayDimension[] dim\nuint32 data_offset\n"
_MA_DIM = "MSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride\n"


def _concat(main: str, *deps: str) -> str:
    return "".join([main] + [f"{SEPARATOR}\n{d}" for d in deps])


#: The standard ROS 2 message definitions (``ros2msg`` concatenated form, as rosbag2 stores them).
MSGDEFS: dict[str, str] = {
    "sensor_msgs/msg/JointState": _concat(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
        "float64[] effort\n",
        _HEADER,
        _TIME,
    ),
    "geometry_msgs/msg/Twist": _concat("Vector3 linear\nVector3 angular\n", _VECTOR3),
    "geometry_msgs/msg/PoseArray": _concat(
        "std_msgs/Header header\nPose[] poses\n", _HEADER, _TIME, _POSE, _POINT, _QUAT
    ),
    "geometry_msgs/msg/PoseStamped": _concat(
        "std_msgs/Header header\nPose pose\n", _HEADER, _TIME, _POSE, _POINT, _QUAT
    ),
    "tf2_msgs/msg/TFMessage": _concat(
        "geometry_msgs/TransformStamped[] transforms\n",
        "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\n"
        "Transform transform\n",
        _HEADER,
        _TIME,
        "MSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation\n",
        _VECTOR3,
        _QUAT,
    ),
    "std_msgs/msg/String": "string data\n",
    "sensor_msgs/msg/CompressedImage": _concat(
        "std_msgs/Header header\nstring format\nuint8[] data\n", _HEADER, _TIME
    ),
    "std_msgs/msg/Float64MultiArray": _concat(
        "MultiArrayLayout layout\nfloat64[] data\n", _MA_LAYOUT, _MA_DIM
    ),
}

_U32 = struct.Struct("<I")


class CdrError(NemeError, ValueError):
    """Bytes that are not the CDR message they claim to be."""


@dataclass
class Layout:
    """The byte image of a message with its variable slots.

    ``template`` holds the constant bytes; ``slots`` maps a field to ``(offset, count)`` of a
    run of ``count`` float64 values; ``stamp`` is the offset of ``sec, nanosec`` (or -1).
    ``names`` keeps what was parsed (joint names, frame id...).
    """

    template: bytes
    slots: dict[str, tuple[int, int]] = field(default_factory=dict)
    stamp: int = -1
    info: dict = field(default_factory=dict)

    @property
    def size(self) -> int:
        return len(self.template)

    def variable_ranges(self) -> list[tuple[int, int]]:
        r = [(o, o + 8 * n) for o, n in self.slots.values() if n]
        if self.stamp >= 0:
            r.append((self.stamp, self.stamp + 8))
        return sorted(r)

    def constant_ranges(self) -> list[tuple[int, int]]:
        """Byte ranges that must be identical in every message of the same layout."""
        out, pos = [], 0
        for a, b in self.variable_ranges():
            if a > pos:
                out.append((pos, a))
            pos = b
        if pos < self.size:
            out.append((pos, self.size))
        return out


class _Builder:
    def __init__(self) -> None:
        self.buf = bytearray(b"\x00\x01\x00\x00")
        self.slots: dict[str, tuple[int, int]] = {}
        self.stamp = -1

    def align(self, n: int) -> None:
        self.buf += b"\x00" * ((-(len(self.buf) - 4)) % n)

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += _U32.pack(v)

    def string(self, s: str) -> None:
        b = s.encode("utf-8") + b"\x00"
        self.u32(len(b))
        self.buf += b

    def header(self, frame_id: str) -> None:
        self.align(4)
        self.stamp = len(self.buf)
        self.buf += bytes(8)
        self.string(frame_id)

    def f64(self, name: str, count: int, sequence: bool = True) -> None:
        if sequence:
            self.u32(count)
        if count:
            self.align(8)
        self.slots[name] = (len(self.buf), count)
        self.buf += bytes(8 * count)

    def done(self, **info) -> Layout:
        return Layout(bytes(self.buf), dict(self.slots), self.stamp, info)


# layouts ----------------------------------------------------------------------------------
def joint_state_layout(
    names,
    *,
    frame_id: str = "",
    n_position: int | None = None,
    n_velocity: int = 0,
    n_effort: int = 0,
) -> Layout:
    """sensor_msgs/msg/JointState with fixed names and array lengths (0 = empty array)."""
    b = _Builder()
    b.header(frame_id)
    b.u32(len(names))
    for n in names:
        b.string(n)
    b.f64("position", len(names) if n_position is None else n_position)
    b.f64("velocity", n_velocity)
    b.f64("effort", n_effort)
    return b.done(type="sensor_msgs/msg/JointState", names=list(names), frame_id=frame_id)


def twist_layout() -> Layout:
    """geometry_msgs/msg/Twist: slot ``values`` = linear x, y, z, angular x, y, z."""
    b = _Builder()
    b.f64("values", 6, sequence=False)
    return b.done(type="geometry_msgs/msg/Twist")


def pose_array_layout(n_poses: int, *, frame_id: str = "root_link") -> Layout:
    """geometry_msgs/msg/PoseArray: slot ``poses`` = n x (px, py, pz, qx, qy, qz, qw)."""
    b = _Builder()
    b.header(frame_id)
    b.u32(n_poses)
    if n_poses:
        b.align(8)
    b.slots["poses"] = (len(b.buf), 7 * n_poses)
    b.buf += bytes(56 * n_poses)
    return b.done(type="geometry_msgs/msg/PoseArray", frame_id=frame_id, n_poses=n_poses)


def pose_stamped_layout(*, frame_id: str = "world") -> Layout:
    """geometry_msgs/msg/PoseStamped: slot ``pose`` = px, py, pz, qx, qy, qz, qw."""
    b = _Builder()
    b.header(frame_id)
    b.f64("pose", 7, sequence=False)
    return b.done(type="geometry_msgs/msg/PoseStamped", frame_id=frame_id)


def tf_message_layout(*, frame_id: str = "world", child_frame_id: str = "root_link") -> Layout:
    """tf2_msgs/msg/TFMessage with one transform ``frame_id`` -> ``child_frame_id``: slot
    ``transform`` = translation x, y, z, rotation x, y, z, w."""
    b = _Builder()
    b.u32(1)
    b.header(frame_id)
    b.string(child_frame_id)
    b.f64("transform", 7, sequence=False)
    return b.done(type="tf2_msgs/msg/TFMessage", frame_id=frame_id, child_frame_id=child_frame_id)


def float64_multi_array_layout(n: int, *, label: str = "") -> Layout:
    """std_msgs/msg/Float64MultiArray with one dimension (``label``, size n, stride n)."""
    b = _Builder()
    b.u32(1)
    b.string(label)
    b.u32(n)
    b.u32(n)
    b.u32(0)  # data_offset
    b.f64("data", n)
    return b.done(type="std_msgs/msg/Float64MultiArray", label=label)


def encode_string(s: str) -> bytes:
    """std_msgs/msg/String."""
    b = s.encode("utf-8") + b"\x00"
    return b"\x00\x01\x00\x00" + _U32.pack(len(b)) + b


def _cdr_string(s: str, at: int) -> bytes:
    """A CDR string starting at offset ``at`` (relative to the end of the header): padding to 4,
    the length with its NUL, the bytes, the NUL."""
    b = s.encode("utf-8") + b"\x00"
    return b"\x00" * (-at % 4) + _U32.pack(len(b)) + b


def encode_compressed_image(stamp_ns: int, frame_id: str, fmt: str, data: bytes) -> bytes:
    """sensor_msgs/msg/CompressedImage: the header (stamp, frame_id), ``format`` (``"jpeg"``,
    ``"png"``) and the image file's bytes.

    >>> msg = encode_compressed_image(1_500_000_001, "cam", "jpeg", b"JPEG")
    >>> len(msg), msg[-4:]
    (40, b'JPEG')
    """
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    body = struct.pack("<iI", sec, nsec)
    body += _cdr_string(frame_id, len(body))
    body += _cdr_string(fmt, len(body))
    body += b"\x00" * (-len(body) % 4) + _U32.pack(len(data))
    return b"\x00\x01\x00\x00" + body + bytes(data)


def decode_string(data: bytes) -> str:
    _check_header(data)
    (n,) = _U32.unpack_from(data, 4)
    return bytes(data[8 : 8 + max(n - 1, 0)]).decode("utf-8")


# batch codec -------------------------------------------------------------------------------
def encode_batch(
    layout: Layout, stamps_ns: np.ndarray | None = None, **values: np.ndarray
) -> np.ndarray:
    """Encode N messages at once: a (N, layout.size) uint8 array, one message per row.

    ``values[slot]`` is an (N, count) float array for each slot of the layout.
    """
    n = len(stamps_ns) if stamps_ns is not None else len(next(iter(values.values())))
    rows = np.empty((n, layout.size), dtype=np.uint8)
    rows[:] = np.frombuffer(layout.template, dtype=np.uint8)
    if layout.stamp >= 0 and stamps_ns is not None:
        ns = np.asarray(stamps_ns, dtype=np.int64)
        st = rows[:, layout.stamp : layout.stamp + 8].view("<u4")
        st[:, 0] = (ns // 1_000_000_000).astype(np.uint32)
        st[:, 1] = (ns % 1_000_000_000).astype(np.uint32)
    for name, arr in values.items():
        off, count = layout.slots[name]
        if count == 0:
            continue
        a = np.asarray(arr, dtype="<f8").reshape(n, count)
        rows[:, off : off + 8 * count].view("<f8")[:] = a
    return rows


def decode_batch(layout: Layout, rows: np.ndarray) -> dict[str, np.ndarray]:
    """The slots (and ``stamp_ns``) of (N, size) rows of one layout, as float64/int64 arrays."""
    out: dict[str, np.ndarray] = {}
    for name, (off, count) in layout.slots.items():
        out[name] = (
            np.ascontiguousarray(rows[:, off : off + 8 * count])
            .view("<f8")
            .reshape(len(rows), count)
        )
    if layout.stamp >= 0:
        st = np.ascontiguousarray(rows[:, layout.stamp : layout.stamp + 8]).view("<u4")
        out["stamp_ns"] = st[:, 0].astype(np.int64) * 1_000_000_000 + st[:, 1].astype(np.int64)
    return out


def rows_match(layout: Layout, rows: np.ndarray) -> bool:
    """True if every row has the layout's constant bytes (so :func:`decode_batch` is valid)."""
    if rows.ndim != 2 or rows.shape[1] != layout.size:
        return False
    tpl = np.frombuffer(layout.template, dtype=np.uint8)
    for a, b in layout.constant_ranges():
        if not np.array_equal(rows[:, a:b], np.broadcast_to(tpl[a:b], (len(rows), b - a))):
            return False
    return True


# parsing one message into its layout ----------------------------------------------------------
class _Cursor:
    def __init__(self, data: bytes) -> None:
        _check_header(data)
        self.d = bytes(data)
        self.p = 4

    def align(self, n: int) -> None:
        self.p += (-(self.p - 4)) % n

    def u32(self) -> int:
        self.align(4)
        if self.p + 4 > len(self.d):
            raise CdrError("message truncated")
        (v,) = _U32.unpack_from(self.d, self.p)
        self.p += 4
        return v

    def string(self) -> str:
        n = self.u32()
        if self.p + n > len(self.d):
            raise CdrError("string runs past the end of the message")
        s = self.d[self.p : self.p + max(n - 1, 0)].decode("utf-8")
        self.p += n
        return s

    def f64(self, count: int) -> int:
        if count:
            self.align(8)
        off = self.p
        self.p += 8 * count
        if self.p > len(self.d):
            raise CdrError("float64 array runs past the end of the message")
        return off

    def header(self) -> tuple[int, str]:
        self.align(4)
        off = self.p
        self.p += 8
        return off, self.string()


def _check_header(data: bytes) -> None:
    if len(data) < 4 or data[0] != 0 or data[1] != 1:
        raise CdrError("not little-endian plain CDR (encapsulation header 00 01)")


def parse_layout(schema_name: str, data: bytes) -> Layout:
    """The layout of one message of a known type, read from its bytes.

    Raises:
        CdrError: if the bytes do not parse, or have trailing bytes beyond padding.
        KeyError: for a type this module does not know.
    """
    c = _Cursor(data)
    info: dict = {"type": schema_name}
    slots: dict[str, tuple[int, int]] = {}
    stamp = -1
    if schema_name == "sensor_msgs/msg/JointState":
        stamp, info["frame_id"] = c.header()
        info["names"] = [c.string() for _ in range(c.u32())]
        for f in ("position", "velocity", "effort"):
            n = c.u32()
            slots[f] = (c.f64(n), n)
    elif schema_name == "geometry_msgs/msg/Twist":
        slots["values"] = (c.f64(6), 6)
    elif schema_name == "geometry_msgs/msg/PoseArray":
        stamp, info["frame_id"] = c.header()
        n = c.u32()
        info["n_poses"] = n
        slots["poses"] = (c.f64(7 * n), 7 * n)
    elif schema_name == "geometry_msgs/msg/PoseStamped":
        stamp, info["frame_id"] = c.header()
        slots["pose"] = (c.f64(7), 7)
    elif schema_name == "tf2_msgs/msg/TFMessage":
        if c.u32() != 1:
            raise CdrError("only TFMessages of one transform have a fixed layout")
        stamp, info["frame_id"] = c.header()
        info["child_frame_id"] = c.string()
        slots["transform"] = (c.f64(7), 7)
    elif schema_name == "std_msgs/msg/Float64MultiArray":
        dims = []
        for _ in range(c.u32()):
            dims.append((c.string(), c.u32(), c.u32()))
        info["dims"] = dims
        c.u32()  # data_offset
        n = c.u32()
        slots["data"] = (c.f64(n), n)
    else:
        raise KeyError(schema_name)
    if len(c.d) - c.p >= 8:
        raise CdrError(f"{len(c.d) - c.p} unexpected trailing bytes")
    return Layout(c.d, slots, stamp, info)
