"""Robot logs of the YARP robot logger (robometry, MATLAB v7.3 ``.mat``) as NeME recordings.

Example:
    >>> from neme.io.robometry import ImportConfig, read_mat, import_mat, list_channels
    >>> list_channels("robot_logger_device_2024_05_02_10_31_07.mat")[:2]  # doctest: +SKIP
    ['camera::realsense::rgb', 'joints_state::positions']
    >>> rec = read_mat("robot_logger_device_2024_05_02_10_31_07.mat")      # doctest: +SKIP
    >>> rec.rate_hz, rec.meta.robot, rec.meta.extra["import"]["time_base"]  # doctest: +SKIP
    (10.0, 'ergoCubSN001', 'camera')
    >>> import_mat("robot_logger_device_2024_05_02_10_31_07.mat", "data/mine/recordings")  # doctest: +SKIP
    PosixPath('data/mine/recordings/robot_logger_device_2024_05_02_10_31_07.mcap')

The logger writes one root struct (``robot_logger_device``) whose nested structs are its
channels, named ``a::b::c`` (``joints_state::positions``, ``motors_state::currents``,
``camera::<camera>::rgb``, ...). Each channel has its own ``timestamps``; ``data`` has time on
the last MATLAB axis (the first h5py axis). The recording is prepared the way XBG prepares
its data: the time base is the RGB camera's frames, every third one (30 Hz -> 10 Hz); the
joints are sampled at those times, the walking command held, the motor currents low-passed at
3 Hz (2nd-order Butterworth) at their native rate first. Without camera frame times the joint
time base is resampled to 10 Hz directly. ``data/README.md`` has the full mapping.

Datasets are read in blocks of rows (time), keeping only the columns needed, so a 30-minute
log is never loaded whole. The source file is opened read-only.
"""

from __future__ import annotations

import dataclasses
import fnmatch
import logging
import math
import os
import struct
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
from scipy import signal

from neme.errors import ConfigError
from neme.io import NemeIOError, RecordingExistsError
from neme.recording import (
    CANONICAL_RATE_HZ,
    CURRENT_NAMES,
    JOINT_NAMES,
    LEG_JOINT_NAMES,
    WALKING_NAMES,
    Channel,
    Recording,
    RecordingMeta,
)
from neme.values import enforce

log = logging.getLogger(__name__)

SEP = "::"
DEFAULT_ROBOT = "ergoCubSN001"
_SKIP_TOP = {"#refs#", "#subsystem#"}
_ALIGN = ("linear", "previous")


# ======================================================================================
# errors
# ======================================================================================
class RobometryError(NemeIOError):
    """Base class of the errors raised while importing a robot-logger ``.mat`` file."""


class RobometryFormatError(RobometryError, ValueError):
    """A file that is not a robot-logger MATLAB v7.3 log, or whose contents are inconsistent."""


class MissingChannelError(RobometryFormatError):
    """Required channels are absent; ``missing`` lists them, ``present`` what the file has."""

    def __init__(self, message: str, *, missing: Sequence[str], present: Sequence[str]) -> None:
        super().__init__(message)
        self.missing = list(missing)
        self.present = list(present)


class MissingElementsError(MissingChannelError):
    """A channel lacks required elements (joints, arm currents); they are named in ``missing``."""


# ======================================================================================
# configuration
# ======================================================================================
@dataclass(frozen=True)
class ImportConfig:
    """Which channels of the log become which NeME channels, and how they are resampled.

    Channel names use the logger's ``::`` separator (``/`` is accepted too). ``camera`` may be
    a pattern (``*`` matches anything): with a pattern an absent camera falls back to the joint
    time base; an exact name that is absent is an error.

    Example:
        >>> ImportConfig(walking="teleop::walking_command", camera="camera::realsense::rgb").rate_hz
        10.0
    """

    joints: str = "joints_state::positions"
    velocities: str | None = "joints_state::velocities"
    currents: str = "motors_state::currents"
    walking: str = "walking::command"
    #: names of the forward, lateral and yaw-rate elements; None = the channel's 3 elements in order
    walking_elements: tuple[str, str, str] | None = None
    camera: str | None = "camera::*::rgb"
    #: the root struct; None = the file's only struct (the one with ``yarp_robot_name``)
    root: str | None = None
    rate_hz: float = CANONICAL_RATE_HZ
    #: keep every ``camera_stride``-th camera frame; None = round(camera rate / rate_hz)
    camera_stride: int | None = 3
    #: joints (and velocities, currents) at the output times: "linear" interpolation or the
    #: "previous" sample (at or before the time)
    align: str = "linear"
    current_lowpass_hz: float | None = 3.0
    current_filter_order: int = 2
    #: False: causal filter (what a controller sees online); True: zero-phase (forward-backward)
    current_zero_phase: bool = False
    #: multiplies the logged currents (1.0: the control boards report amperes)
    current_scale: float = 1.0
    #: fill an absent currents or walking channel with zeros instead of raising
    fill_missing: bool = False
    chunk_rows: int = 65_536

    def __post_init__(self) -> None:
        if not (self.rate_hz > 0 and math.isfinite(self.rate_hz)):
            raise ConfigError(
                f"ImportConfig.rate_hz must be a positive number, not {self.rate_hz!r}"
            )
        if self.camera_stride is not None and (
            not isinstance(self.camera_stride, int) or self.camera_stride < 1
        ):
            raise ConfigError(
                f"ImportConfig.camera_stride must be an integer >= 1 or None, "
                f"not {self.camera_stride!r}"
            )
        if self.align not in _ALIGN:
            raise ConfigError(f"ImportConfig.align must be one of {_ALIGN}, not {self.align!r}")
        if self.current_lowpass_hz is not None and not self.current_lowpass_hz > 0:
            raise ConfigError(
                f"ImportConfig.current_lowpass_hz must be > 0 or None, "
                f"not {self.current_lowpass_hz!r}"
            )
        if self.current_filter_order < 1:
            raise ConfigError("ImportConfig.current_filter_order must be >= 1")
        if self.walking_elements is not None and len(self.walking_elements) != 3:
            raise ConfigError(
                "ImportConfig.walking_elements names 3 elements (forward, lateral, "
                f"yaw rate), not {self.walking_elements!r}"
            )
        if self.chunk_rows < 1:
            raise ConfigError("ImportConfig.chunk_rows must be >= 1")

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        if d["walking_elements"] is not None:
            d["walking_elements"] = list(d["walking_elements"])
        return d


def _key(name: str) -> str:
    return SEP.join(p for p in name.replace("/", SEP).split(SEP) if p)


# ======================================================================================
# reading MATLAB v7.3 values
# ======================================================================================
def _mclass(obj) -> str:
    v = obj.attrs.get("MATLAB_class")
    if v is None:
        return ""
    return v.decode("ascii", "replace") if isinstance(v, (bytes, np.bytes_)) else str(v)


def _is_empty(ds: h5py.Dataset) -> bool:
    return bool(ds.attrs.get("MATLAB_empty", 0))


def read_char(ds: h5py.Dataset) -> str:
    """A MATLAB char array (uint16 UTF-16 code units) as a string; ``""`` for an empty one.

    >>> # read_char(f["robot_logger_device/yarp_robot_name"])
    """
    if _is_empty(ds) or ds.size == 0:
        return ""
    units = np.asarray(ds[()]).astype("<u2", copy=False).ravel()
    return units.tobytes().decode("utf-16-le", errors="replace")


def read_cellstr(f: h5py.File, ds: h5py.Dataset) -> list[str]:
    """A MATLAB cell array of char arrays (object references into ``#refs#``) as strings.

    The cell's elements come in MATLAB's linear order, whatever its shape (``n x 1`` or ``1 x n``).
    """
    if _is_empty(ds) or ds.size == 0:
        return []
    if ds.dtype != h5py.ref_dtype:
        raise RobometryFormatError(
            f"{ds.name} is not a cell array of references "
            f"(dtype {ds.dtype}, MATLAB_class {_mclass(ds)!r})"
        )
    out = []
    for ref in np.asarray(ds[()]).ravel():
        if not ref:
            out.append("")
            continue
        out.append(read_char(f[ref]))
    return out


# ======================================================================================
# the channel tree
# ======================================================================================
@dataclass(frozen=True)
class _Leaf:
    key: str  # "joints_state::positions"
    group: h5py.Group
    samples: int  # 0 for a channel without samples (a struct without fields)

    @property
    def data(self) -> h5py.Dataset:
        return self.group["data"]


@dataclass
class _Log:
    path: Path
    f: h5py.File
    root: str
    leaves: dict[str, _Leaf]
    yarp_robot_name: str | None
    description_list: list[str]
    version: str | None

    @property
    def present(self) -> list[str]:
        return sorted(k for k, v in self.leaves.items() if v.samples)

    @property
    def without_samples(self) -> list[str]:
        return sorted(k for k, v in self.leaves.items() if not v.samples)


def _check_file(path: Path) -> None:
    if not path.is_file():
        raise FileNotFoundError(f"no robot log {path}")
    if h5py.is_hdf5(path):
        return
    with open(path, "rb") as fh:
        head = fh.read(128)
    if not head:
        raise RobometryFormatError(
            f"{path} is empty; a robot log is a MATLAB v7.3 (HDF5) .mat file"
        )
    if head.startswith(b"MATLAB 5.0") or (head.startswith(b"MATLAB") and b"7.3" not in head[:20]):
        raise RobometryFormatError(
            f"{path} is a MATLAB v5/v7 MAT-file, not v7.3 (HDF5); the robot logger writes v7.3. "
            "Re-save it from MATLAB with save(..., '-v7.3')"
        )
    raise RobometryFormatError(
        f"{path} is not an HDF5 file (a MATLAB v7.3 .mat); its first bytes are {head[:16]!r}"
    )


def _find_root(f: h5py.File, path: Path, root: str | None) -> str:
    top = [k for k in f.keys() if k not in _SKIP_TOP]
    structs = [k for k in top if isinstance(f[k], h5py.Group) and _mclass(f[k]) in ("struct", "")]
    if root is not None:
        if root not in f or not isinstance(f[root], h5py.Group):
            raise RobometryFormatError(
                f"{path}: no root struct {root!r}; the top-level variables are {top}"
            )
        return root
    if not structs:
        raise RobometryFormatError(
            f"{path}: no root struct; the top-level variables are {top}. A robot-logger file has "
            "one struct (robot_logger_device) holding the channels"
        )
    if len(structs) == 1:
        return structs[0]
    marked = [k for k in structs if "yarp_robot_name" in f[k] or "description_list" in f[k]]
    if len(marked) == 1:
        return marked[0]
    raise RobometryFormatError(
        f"{path}: several top-level structs {structs}; choose one with ImportConfig(root=...)"
    )


def _walk(group: h5py.Group, prefix: str, out: dict[str, _Leaf]) -> None:
    for name, obj in group.items():
        if not isinstance(obj, h5py.Group):
            continue
        key = f"{prefix}{SEP}{name}" if prefix else name
        if "data" in obj and "timestamps" in obj:
            ts = obj["timestamps"]
            n = 0 if (isinstance(ts, h5py.Dataset) and _is_empty(ts)) else int(ts.size)
            out[key] = _Leaf(key, obj, n)
        elif len(obj) == 0:
            out[key] = _Leaf(key, obj, 0)  # a channel that never received samples
        else:
            _walk(obj, key, out)


def _open_log(path: Path, root: str | None) -> _Log:
    _check_file(path)
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise RobometryFormatError(f"{path}: HDF5 cannot open it ({e})") from e
    try:
        r = _find_root(f, path, root)
        g = f[r]
        leaves: dict[str, _Leaf] = {}
        _walk(g, "", leaves)
        name = (
            read_char(g["yarp_robot_name"])
            if isinstance(g.get("yarp_robot_name"), h5py.Dataset)
            else None
        )
        desc = (
            read_cellstr(f, g["description_list"])
            if isinstance(g.get("description_list"), h5py.Dataset)
            else []
        )
        ver = read_char(f["version"]) if isinstance(f.get("version"), h5py.Dataset) else None
    except (KeyError, OSError, RuntimeError, TypeError, ValueError) as e:
        f.close()
        if isinstance(e, RobometryError):
            raise
        raise RobometryFormatError(f"{path}: the HDF5 structure is damaged ({e})") from e
    except BaseException:
        f.close()
        raise
    return _Log(path, f, r, leaves, name, desc, ver)


def list_channels(
    path: str | os.PathLike, *, root: str | None = None, with_samples: bool = True
) -> list[str]:
    """The channel names of a robot log (``joints_state::positions``, ...), sorted.

    ``with_samples=False`` also lists the channels created without samples.

    >>> # list_channels("robot_logger_device_2024_05_02_10_31_07.mat")
    """
    lg = _open_log(Path(path), root)
    try:
        return sorted(lg.leaves) if not with_samples else lg.present
    finally:
        lg.f.close()


# ======================================================================================
# channels: times, names, streamed columns
# ======================================================================================
def _timestamps(lg: _Log, leaf: _Leaf) -> np.ndarray:
    t = np.asarray(leaf.group["timestamps"][()], dtype=np.float64).ravel()
    if not np.all(np.isfinite(t)):
        k = int(np.flatnonzero(~np.isfinite(t))[0])
        raise RobometryFormatError(f"{lg.path}: channel {leaf.key}: timestamp {k} is not finite")
    d = np.diff(t)
    if len(t) > 1 and np.any(d <= 0):
        k = int(np.argmax(d <= 0))
        raise RobometryFormatError(
            f"{lg.path}: channel {leaf.key}: timestamps must increase strictly (sample {k + 1} at "
            f"{t[k + 1]:.6f} s follows {t[k]:.6f} s)"
        )
    return t


def _width(lg: _Log, leaf: _Leaf, n_t: int) -> int:
    ds = leaf.group.get("data")
    if not isinstance(ds, h5py.Dataset) or ds.dtype.kind not in "fiub":
        what = "missing" if ds is None else f"a {type(ds).__name__} of MATLAB class {_mclass(ds)!r}"
        raise RobometryFormatError(
            f"{lg.path}: channel {leaf.key} is not a numeric channel (its data is {what})"
        )
    if ds.ndim == 0 or ds.shape[0] != n_t:
        raise RobometryFormatError(
            f"{lg.path}: channel {leaf.key}: data of h5py shape {ds.shape} does not have its "
            f"{n_t} samples on the first axis (MATLAB's last dimension), as the logger writes them"
        )
    return int(np.prod(ds.shape[1:], dtype=np.int64)) if ds.ndim > 1 else 1


def _element_names(lg: _Log, leaf: _Leaf, width: int) -> list[str]:
    names: list[str] = []
    ds = leaf.group.get("elements_names")
    if isinstance(ds, h5py.Dataset):
        names = read_cellstr(lg.f, ds)
    generic = all(n == f"element_{i}" for i, n in enumerate(names))
    if (not names or generic) and len(lg.description_list) == width:
        return list(lg.description_list)  # logs migrated from before elements_names
    if not names:
        return [f"element_{i}" for i in range(width)]
    if len(names) != width:
        raise RobometryFormatError(
            f"{lg.path}: channel {leaf.key}: {len(names)} elements_names "
            f"for data of {width} elements"
        )
    return names


def _blocks(
    ds: h5py.Dataset,
    width: int,
    start: int,
    stop: int,
    chunk_rows: int,
    tick: Callable[[int], None],
) -> Iterator[tuple[int, np.ndarray]]:
    """Rows ``[start, stop)`` of ``ds`` as (first row, (rows, width) float64 view), block by block."""
    if ds.chunks:  # whole storage chunks per read
        c = ds.chunks[0]
        chunk_rows = max(c, (chunk_rows // c) * c)
    rows = min(chunk_rows, max(stop - start, 1))
    buf = np.empty((rows,) + ds.shape[1:], dtype=ds.dtype)
    a = start
    while a < stop:
        b = min(a + rows, stop)
        ds.read_direct(buf, np.s_[a:b], np.s_[0 : b - a])
        tick(b - a)
        yield a, buf[: b - a].reshape(b - a, width)
        a = b


def _gather(
    ds: h5py.Dataset,
    width: int,
    rows: np.ndarray,
    cols: np.ndarray,
    chunk_rows: int,
    tick: Callable[[int], None],
) -> np.ndarray:
    """``data[rows][:, cols]`` (rows sorted, unique), streamed by blocks of rows."""
    out = np.empty((len(rows), len(cols)), dtype=np.float64)
    if len(rows) == 0:
        return out
    for a, block in _blocks(ds, width, int(rows[0]), int(rows[-1]) + 1, chunk_rows, tick):
        lo, hi = np.searchsorted(rows, [a, a + len(block)])
        out[lo:hi] = block[rows[lo:hi] - a][:, cols]
    return out


@dataclass(frozen=True)
class _Plan:
    """How to get values at the output times from rows of a native series."""

    rows: np.ndarray  # sorted unique rows to read
    i0: np.ndarray  # positions in rows of the left sample
    i1: np.ndarray  # positions in rows of the right sample
    w: np.ndarray  # weight of the right sample
    before: np.ndarray  # output times before the first sample (bool)

    def apply(self, vals: np.ndarray) -> np.ndarray:
        w = self.w[:, None]
        return vals[self.i0] * (1.0 - w) + vals[self.i1] * w


def _plan(t: np.ndarray, t_out: np.ndarray, method: str) -> _Plan:
    n = len(t)
    k = np.searchsorted(t, t_out, side="right") - 1
    before = k < 0
    if method == "previous" or n == 1:
        left = np.clip(k, 0, n - 1)
        right, w = left, np.zeros(len(t_out))
    else:
        left = np.clip(k, 0, n - 2)
        right = left + 1
        w = np.clip((t_out - t[left]) / (t[right] - t[left]), 0.0, 1.0)
    rows = np.unique(np.concatenate([left, right]))
    return _Plan(rows, np.searchsorted(rows, left), np.searchsorted(rows, right), w, before)


# ======================================================================================
# the importer
# ======================================================================================
def _robot_name(raw: str | None) -> tuple[str, str]:
    """(robot, how it was found) from ``yarp_robot_name`` (a name before format 0.1.0, a model URI after)."""
    if not raw:
        return DEFAULT_ROBOT, "default (the log has no yarp_robot_name)"
    s = raw.strip()
    if "://" in s or s.endswith(".urdf") or "/" in s:
        parts = [p for p in s.split("://", 1)[-1].split("/") if p]
        if parts and parts[-1].endswith(".urdf"):
            parts = parts[:-1]
        if parts:
            return parts[-1], "yarp_robot_name (model URI: the folder of the model)"
        return DEFAULT_ROBOT, "default (yarp_robot_name is an URI without a robot folder)"
    return s, "yarp_robot_name"


def _rate(t: np.ndarray) -> float | None:
    return float(np.round(1.0 / np.median(np.diff(t)), 3)) if len(t) > 1 else None


def _index(names: Sequence[str], wanted: Sequence[str]) -> tuple[list[int], list[str]]:
    pos = {n: i for i, n in enumerate(names)}
    return [pos[w] for w in wanted if w in pos], [w for w in wanted if w not in pos]


def _pick_camera(lg: _Log, pattern: str | None) -> tuple[_Leaf | None, str]:
    if pattern is None:
        return None, "camera disabled in ImportConfig"
    key = _key(pattern)
    wild = any(c in key for c in "*?[")
    if not wild:
        leaf = lg.leaves.get(key)
        if leaf is None:
            raise MissingChannelError(
                f"{lg.path}: no camera channel {key}; the file has: {', '.join(lg.present)}",
                missing=[key],
                present=lg.present,
            )
        if not leaf.samples:
            return None, f"camera channel {key} has no samples (frame times not logged)"
        return leaf, ""
    matches = sorted(k for k in lg.leaves if fnmatch.fnmatchcase(k, key))
    full = [k for k in matches if lg.leaves[k].samples]
    if not full:
        why = (
            f"camera channel(s) {', '.join(matches)} without samples (frame times not logged)"
            if matches
            else f"no channel matches {key}"
        )
        return None, why
    if len(full) > 1:
        raise RobometryFormatError(
            f"{lg.path}: several camera channels match {key}: "
            f"{', '.join(full)}; choose one with ImportConfig(camera=...)"
        )
    return lg.leaves[full[0]], ""


@dataclass(frozen=True)
class LoggedFrames:
    """The rows of one ``camera::<camera>::<kind>`` channel: each frame's number and time."""

    camera: str
    kind: str  # "rgb" or "depth"
    channel: str
    frame_index: np.ndarray  # (N,) the frame's number in the logger's video
    t_s: np.ndarray  # (N,) seconds, the log's clock


def camera_frames(path: str | os.PathLike, root: str | None = None) -> list[LoggedFrames]:
    """Every camera stream a robot log times: ``camera::<camera>::rgb`` and ``::depth`` rows.

    The times are as logged (not checked for order: :func:`neme.camera.frames.match_frames`
    reports rows out of order); the frame number is the first element of each row.

    >>> # [(f.camera, f.kind, len(f.t_s)) for f in camera_frames("robot_logger_device.mat")]
    >>> # [('realsense', 'rgb', 54012)]

    Raises:
        RobometryFormatError: not a robot log, or a camera channel that is not numeric.
    """
    path = Path(path)
    lg = _open_log(path, root)
    try:
        out = []
        for key in sorted(lg.leaves):
            parts = key.split(SEP)
            if len(parts) != 3 or parts[0] != "camera" or parts[2] not in ("rgb", "depth"):
                continue
            leaf = lg.leaves[key]
            if not leaf.samples:
                continue
            t = np.asarray(leaf.group["timestamps"][()], dtype=np.float64).ravel()
            width = _width(lg, leaf, len(t))
            index = _gather(
                leaf.data, width, np.arange(len(t)), np.array([0]), 1 << 16, lambda n: None
            )
            out.append(LoggedFrames(parts[1], parts[2], key, index[:, 0], t))
        return out
    except (KeyError, OSError, RuntimeError, TypeError, IndexError, struct.error) as e:
        raise RobometryFormatError(f"{path}: the HDF5 data are damaged ({e})") from e
    finally:
        lg.f.close()


def _lowpass(cfg: ImportConfig, fs: float, path: Path, key: str):
    if cfg.current_lowpass_hz is None:
        return None
    if not cfg.current_lowpass_hz < fs / 2:
        raise RobometryFormatError(
            f"{path}: channel {key} is sampled at {fs:g} Hz, too slow for a "
            f"{cfg.current_lowpass_hz:g} Hz low-pass (it must be below {fs / 2:g} Hz)"
        )
    return signal.butter(
        cfg.current_filter_order, cfg.current_lowpass_hz, btype="low", fs=fs, output="sos"
    )


def read_mat(
    path: str | os.PathLike,
    config: ImportConfig = ImportConfig(),
    *,
    progress: bool = False,
    on_bad: str = "refuse",
) -> Recording:
    """Read a robot-logger ``.mat`` (MATLAB v7.3) file as a 10 Hz :class:`Recording`.

    Time base: with camera frame times (``config.camera``), the frames inside the joints' time
    range, every ``camera_stride``-th one from the first; otherwise ``t0 + k / rate_hz`` over
    the joints' range. Joints, legs, velocities and (low-passed) currents are interpolated
    linearly at those times (or take the previous sample, ``align="previous"``); the walking
    command is zero-order held (zeros before its first sample). ``meta.extra["import"]`` says
    where everything came from.

    Example:
        >>> # rec = read_mat("robot_logger_device_2024_05_02_10_31_07.mat",
        >>> #                ImportConfig(walking="teleop::walking_command"))

    Raises:
        FileNotFoundError: no such file.
        RobometryFormatError: not a MATLAB v7.3 file, no root struct, inconsistent channels.
        MissingChannelError: required channels absent (lists what the file has and what is missing).
        MissingElementsError: required joints or arm currents absent from their channel (named).
        BadValuesError: NaN, infinite or impossible values (``on_bad="report"`` keeps them,
            listed in ``meta.extra["bad_values"]``; :mod:`neme.values`).

    HDF5 keeps no checksums of the data, so a changed byte inside a number cannot be detected
    here unless it makes the value impossible; once imported, the MCAP's CRCs protect it.
    """
    path = Path(path)
    lg = _open_log(path, config.root)
    try:
        rec = _read(lg, config, progress)
    except (KeyError, OSError, RuntimeError, TypeError, IndexError, struct.error) as e:
        # what h5py raises on a damaged file ("Unable to open object by token", ...)
        raise RobometryFormatError(f"{path}: the HDF5 data are damaged ({e})") from e
    finally:
        lg.f.close()
    return enforce(rec, on_bad, source=str(path))


def _read(lg: _Log, cfg: ImportConfig, progress: bool) -> Recording:
    from tqdm.auto import tqdm

    path = lg.path
    keys = {
        "joints": _key(cfg.joints),
        "currents": _key(cfg.currents),
        "walking": _key(cfg.walking),
    }
    optional = {"currents", "walking"} if cfg.fill_missing else set()
    missing = [
        keys[k]
        for k in ("joints", "currents", "walking")
        if not (keys[k] in lg.leaves and lg.leaves[keys[k]].samples) and k not in optional
    ]
    if missing:
        empty = [m for m in missing if m in lg.leaves]
        raise MissingChannelError(
            f"{path}: missing channel(s) {', '.join(missing)}"
            + (f" ({', '.join(empty)} without samples)" if empty else "")
            + f"; the file has: {', '.join(lg.present) or 'no channel with samples'}. "
            "Set the channel names with ImportConfig(joints=..., currents=..., walking=...)"
            + ("" if cfg.fill_missing else ", or fill_missing=True for absent currents/walking"),
            missing=missing,
            present=lg.present,
        )

    # joints: names, required set, time base ------------------------------------------
    jleaf = lg.leaves[keys["joints"]]
    tj = _timestamps(lg, jleaf)
    jw = _width(lg, jleaf, len(tj))
    jnames = _element_names(lg, jleaf, jw)
    jcols, jmiss = _index(jnames, JOINT_NAMES)
    if jmiss:
        raise MissingElementsError(
            f"{path}: channel {jleaf.key} lacks joint(s) {', '.join(jmiss)}; it has "
            f"{', '.join(jnames)}",
            missing=jmiss,
            present=jnames,
        )
    lcols, _ = _index(jnames, LEG_JOINT_NAMES)
    legs = [jnames[c] for c in lcols]

    # time base ------------------------------------------------------------------------
    cam, why_not = _pick_camera(lg, cfg.camera)
    info: dict = {}
    frame_index = None
    if cam is not None:
        tc = _timestamps(lg, cam)
        inside = np.flatnonzero((tc >= tj[0]) & (tc <= tj[-1]))
        cam_rate = _rate(tc)
        stride = cfg.camera_stride or max(1, int(round((cam_rate or cfg.rate_hz) / cfg.rate_hz)))
        if len(inside):
            keep = inside[::stride]
            t_out = tc[keep]
            cw = _width(lg, cam, len(tc))
            frame_index = _gather(cam.data, cw, keep, np.array([0]), cfg.chunk_rows, lambda n: None)
            info.update(
                time_base="camera",
                camera=cam.key,
                camera_rate_hz=cam_rate,
                camera_stride=stride,
                camera_frames=int(len(tc)),
                camera_frames_outside_joints=int(len(tc) - len(inside)),
            )
            if cam_rate and abs(cam_rate / stride - cfg.rate_hz) > 0.1 * cfg.rate_hz:
                log.warning(
                    "%s: camera %s at %.3g Hz / stride %d gives %.3g Hz, not %.3g Hz",
                    path,
                    cam.key,
                    cam_rate,
                    stride,
                    cam_rate / stride,
                    cfg.rate_hz,
                )
        else:
            cam, why_not = (
                None,
                f"camera channel {cam.key} has no frame inside the joints' time range",
            )
    if cam is None:
        n = int(np.floor((tj[-1] - tj[0]) * cfg.rate_hz + 1e-9)) + 1
        t_out = tj[0] + np.arange(n) / cfg.rate_hz
        info.update(time_base="joints", camera=None, camera_note=why_not)

    # what will be read (rows per channel), for the progress bar ------------------------
    jplan = _plan(tj, t_out, cfg.align)
    vleaf = lg.leaves.get(_key(cfg.velocities)) if cfg.velocities else None
    if vleaf is not None and not vleaf.samples:
        vleaf = None
    cleaf = lg.leaves.get(keys["currents"])
    cleaf = cleaf if cleaf is not None and cleaf.samples else None
    wleaf = lg.leaves.get(keys["walking"])
    wleaf = wleaf if wleaf is not None and wleaf.samples else None
    total = len(jplan.rows) + sum(lf.samples for lf in (vleaf, cleaf, wleaf) if lf is not None)
    bar = tqdm(total=total, unit="rows", desc=f"import {path.name}", disable=not progress)
    tick = bar.update

    chans: dict[str, Channel] = {}
    filled: list[str] = []
    native: dict[str, float | None] = {"joints": _rate(tj)}
    used: dict[str, str | None] = {"joints": jleaf.key}
    try:
        cols = np.array(jcols + lcols)
        vals = _gather(jleaf.data, jw, jplan.rows, cols, cfg.chunk_rows, tick)
        q = jplan.apply(vals)
        chans["joints"] = Channel("joints", JOINT_NAMES, q[:, : len(JOINT_NAMES)], "rad")
        if legs:
            chans["legs"] = Channel("legs", tuple(legs), q[:, len(JOINT_NAMES) :], "rad")

        # velocities (optional) ----------------------------------------------------------
        used["velocities"] = None
        if vleaf is not None:
            tv = _timestamps(lg, vleaf)
            vw = _width(lg, vleaf, len(tv))
            vnames = _element_names(lg, vleaf, vw)
            vcols, _ = _index(vnames, (*JOINT_NAMES, *legs))
            if vcols:
                vplan = _plan(tv, t_out, cfg.align)
                vv = vplan.apply(
                    _gather(vleaf.data, vw, vplan.rows, np.array(vcols), cfg.chunk_rows, tick)
                )
                chans["joint_velocities"] = Channel(
                    "joint_velocities", tuple(vnames[c] for c in vcols), vv, "rad/s"
                )
                used["velocities"], native["velocities"] = vleaf.key, _rate(tv)

        # currents: low-pass at the native rate, then sample ------------------------------
        filt_info: dict | None = None
        if cleaf is not None:
            tcur = _timestamps(lg, cleaf)
            cwid = _width(lg, cleaf, len(tcur))
            cnames = _element_names(lg, cleaf, cwid)
            ccols, cmiss = _index(cnames, CURRENT_NAMES)
            if cmiss and not cfg.fill_missing:
                raise MissingElementsError(
                    f"{path}: channel {cleaf.key} lacks the current(s) of {', '.join(cmiss)}; it "
                    f"has {', '.join(cnames)} (fill_missing=True fills them with zeros)",
                    missing=cmiss,
                    present=cnames,
                )
            fs = _rate(tcur) or 0.0
            cur = np.zeros((len(t_out), len(CURRENT_NAMES)))
            have = [j for j, c in enumerate(CURRENT_NAMES) if c not in cmiss]
            filled += [f"currents.{c}" for c in cmiss]
            if have:
                cur[:, have] = cfg.current_scale * _currents(
                    lg, cleaf, cwid, tcur, np.array(ccols), t_out, cfg, fs, tick
                )
            chans["currents"] = Channel("currents", CURRENT_NAMES, cur, "A")
            used["currents"], native["currents"] = cleaf.key, (fs or None)
            if cfg.current_lowpass_hz is not None:
                filt_info = {
                    "type": "butterworth low-pass",
                    "order": cfg.current_filter_order,
                    "cutoff_hz": cfg.current_lowpass_hz,
                    "applied_at_hz": fs,
                    "zero_phase": cfg.current_zero_phase,
                    "initial_state": "steady state at the first sample",
                }
        else:
            chans["currents"] = Channel("currents", CURRENT_NAMES, np.zeros((len(t_out), 8)), "A")
            filled.append("currents")
            used["currents"] = None

        # walking command: zero-order hold, zeros before the first command ---------------
        if wleaf is not None:
            tw = _timestamps(lg, wleaf)
            ww = _width(lg, wleaf, len(tw))
            wnames = _element_names(lg, wleaf, ww)
            if cfg.walking_elements is not None:
                wcols, wmiss = _index(wnames, cfg.walking_elements)
                if wmiss:
                    raise MissingElementsError(
                        f"{path}: channel {wleaf.key} lacks element(s) {', '.join(wmiss)}; it has "
                        f"{', '.join(wnames)}",
                        missing=wmiss,
                        present=wnames,
                    )
            elif ww == 3:
                wcols = [0, 1, 2]
            else:
                raise RobometryFormatError(
                    f"{path}: channel {wleaf.key} has {ww} elements ({', '.join(wnames)}), not the "
                    "3 of a walking command; name the forward, lateral and yaw-rate elements with "
                    "ImportConfig(walking_elements=(...))"
                )
            wplan = _plan(tw, t_out, "previous")
            walk = wplan.apply(
                _gather(wleaf.data, ww, wplan.rows, np.array(wcols), cfg.chunk_rows, tick)
            )
            walk[wplan.before] = 0.0
            used["walking"], native["walking"] = wleaf.key, _rate(tw)
            info["walking_elements"] = [wnames[c] for c in wcols]
        else:
            walk = np.zeros((len(t_out), 3))
            filled.append("walking")
            used["walking"] = None
        chans["walking"] = Channel("walking", WALKING_NAMES, walk, "m/s, m/s, rad/s")
    finally:
        bar.close()

    if frame_index is not None:
        chans["camera_frame"] = Channel("camera_frame", ("frame_index",), frame_index, "")
        native["camera"] = info.get("camera_rate_hz")
        used["camera"] = info["camera"]

    from neme.io.labels import fingerprint

    fp = fingerprint(path)
    robot, robot_from = _robot_name(lg.yarp_robot_name)
    if info["time_base"] == "camera":
        method = (
            f"camera-aligned: one frame in {info['camera_stride']} of {info['camera']} "
            f"({info['camera_rate_hz']} Hz), from the first frame inside the joints' time "
            "range; "
        )
    else:
        method = (
            f"joint time base resampled to t0 + k/{cfg.rate_hz:g} Hz (no camera frame "
            f"times: {info['camera_note']}); "
        )
    method += (
        f"joints{', velocities' if 'joint_velocities' in chans else ''} and currents "
        f"{'linear interpolation' if cfg.align == 'linear' else 'previous sample'} at the "
        "output times; walking zero-order hold (0 before the first command)"
    )
    if filt_info:
        method += (
            f"; currents low-passed before sampling (Butterworth, order "
            f"{filt_info['order']}, {filt_info['cutoff_hz']:g} Hz, "
            f"{'zero-phase' if cfg.current_zero_phase else 'causal'}, at "
            f"{filt_info['applied_at_hz']:g} Hz)"
        )
    extra: dict = {
        "import": {
            "format": "robometry (YARP robot logger, MATLAB v7.3 .mat)",
            "format_version": lg.version or "0.0.1 (no version variable)",
            "file": fp["file"],
            "size": fp["size"],
            "sha256_head_tail": fp["sha256_head_tail"],
            "root": lg.root,
            "yarp_robot_name": lg.yarp_robot_name,
            "robot_from": robot_from,
            "channels": used,
            "native_rates_hz": native,
            "method": method,
            "currents_filter": filt_info,
            "current_scale": cfg.current_scale,
            "joint_samples": int(len(tj)),
            **info,
            "config": cfg.to_dict(),
        },
        "resampled": {"rate_hz": cfg.rate_hz, "source_rate_hz": native["joints"], "method": method},
    }
    if filled:
        extra["filled"] = filled
    meta = RecordingMeta(id=path.stem, robot=robot, subject="", source="robometry", extra=extra)
    return Recording(t_out, chans, meta)


def _currents(
    lg: _Log,
    leaf: _Leaf,
    width: int,
    t: np.ndarray,
    cols: np.ndarray,
    t_out: np.ndarray,
    cfg: ImportConfig,
    fs: float,
    tick,
) -> np.ndarray:
    """The currents at ``t_out``: low-passed at their native rate ``fs``, then sampled."""
    sos = _lowpass(cfg, fs, lg.path, leaf.key) if len(t) > 1 else None
    plan = _plan(t, t_out, cfg.align)
    if sos is None:
        return plan.apply(_gather(leaf.data, width, plan.rows, cols, cfg.chunk_rows, tick))
    last = int(plan.rows[-1]) + 1
    if cfg.current_zero_phase:
        x = np.empty((last, len(cols)))
        for a, block in _blocks(leaf.data, width, 0, last, cfg.chunk_rows, tick):
            x[a : a + len(block)] = block[:, cols]
        pad = min(3 * (2 * len(sos) + 1), last - 1)
        y = signal.sosfiltfilt(sos, x, axis=0, padlen=pad) if last > 1 else x
        return plan.apply(y[plan.rows])
    # causal, streamed: the filter state carries from block to block
    vals = np.empty((len(plan.rows), len(cols)))
    zi = None
    for a, block in _blocks(leaf.data, width, 0, last, cfg.chunk_rows, tick):
        x = block[:, cols]
        if zi is None:
            zi = signal.sosfilt_zi(sos)[:, :, None] * x[0][None, None, :]
        y, zi = signal.sosfilt(sos, x, axis=0, zi=zi)
        lo, hi = np.searchsorted(plan.rows, [a, a + len(block)])
        vals[lo:hi] = y[plan.rows[lo:hi] - a]
    return plan.apply(vals)


def _target(path: Path, out: Path) -> Path:
    if out.suffix.lower() == ".mcap":
        return out
    return out / f"{path.stem}.mcap"


def import_mat(
    path: str | os.PathLike,
    out: str | os.PathLike,
    config: ImportConfig = ImportConfig(),
    *,
    overwrite: bool = False,
    compression: str | None = "zstd",
    progress: bool = False,
) -> Path:
    """Import a robot-logger ``.mat`` as a NeME MCAP recording; returns the MCAP's path.

    ``out`` is the ``.mcap`` file, or a folder (created if needed) that gets
    ``<log name>.mcap``. Writing is atomic and never replaces an existing recording unless
    ``overwrite=True``; the ``.mat`` is only read.

    Example:
        >>> # import_mat("robot_logger_device_2024_05_02_10_31_07.mat", "data/mine/recordings")

    Raises:
        RecordingExistsError: the target exists and ``overwrite`` is False (checked first).
        RobometryFormatError, MissingChannelError: see :func:`read_mat`.
    """
    from neme.io.mcap import write_recording

    path, out = Path(path), Path(out)
    if out.suffix.lower() != ".mcap" and out.exists() and not out.is_dir():
        raise RobometryError(f"{out} is neither a folder nor a .mcap file to write")
    target = _target(path, out)
    if target.exists() and target.resolve() == path.resolve():
        raise RobometryError(f"{target} is the source log itself; choose another output")
    if target.exists() and not overwrite:
        raise RecordingExistsError(f"{target} already exists; pass overwrite=True to replace it")
    rec = read_mat(path, config, progress=progress)
    target.parent.mkdir(parents=True, exist_ok=True)
    return write_recording(target, rec, overwrite=overwrite, compression=compression)
