"""Policy rollouts (a checkpoint's predicted actions on a test recording) and the policy folder.

Example:
    >>> import numpy as np, tempfile, os
    >>> from neme.recording import Recording
    >>> from neme.io.rollouts import Rollout, align_rollout, read_rollout, write_rollout
    >>> t = 1.7e9 + np.arange(20) / 10.0
    >>> rec = Recording.from_arrays(t, joints=np.zeros((20, 21)), walking=np.zeros((20, 3)),
    ...                            currents=np.ones((20, 8)), id="s01_session1")
    >>> path = os.path.join(tempfile.mkdtemp(), "s01_session1.npz")
    >>> _ = write_rollout(path, Rollout("s01_session1", t, np.full((20, 24), 0.1), "xbg", "epoch_01"))
    >>> ro = read_rollout(path)
    >>> ro.recording_id, ro.policy, ro.actions.shape
    ('s01_session1', 'xbg', (20, 24))
    >>> float(ro.to_recording(rec).joints[0, 0]), float(ro.to_recording(rec).currents[0, 0])
    (0.1, 1.0)

A :class:`Rollout` is the 24-dim action (:data:`neme.recording.ACTION_NAMES` order: 21 joints in
rad, then the walking command forward, lateral, yaw rate) a policy checkpoint predicts for every
frame of one test recording, on that recording's timestamps. It is stored as ``.npz``,
``.parquet``, ``.csv`` or ``.mcap`` (the recording topics); see ``data/README.md``.
:func:`align_rollout` checks that a rollout covers its recording frame by frame and never
interpolates; :meth:`Rollout.to_recording` puts the actions in place of the recording's joints
and walking command, which is what NeME and forward kinematics read.

The policy folder ``<data root>/policies/<name>/`` holds ``policy.json`` (optional: the
checkpoints in order with their metrics), ``rollouts/<checkpoint>/<recording id>.<suffix>``,
optionally ``checkpoints/<checkpoint>/`` (weights) and ``trials.csv`` (real success-rate
trials). :func:`load_policy` and :func:`list_policies` read it.

Frames are counted from 0 in every message (the first data row of a CSV file is frame 0).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import re
import types
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from neme.io import NemeIOError
from neme.io.atomic import atomic_file
from neme.recording import ACTION_NAMES, CURRENT_NAMES, JOINT_NAMES, Recording, RecordingError

POLICIES_DIR = "policies"
ROLLOUTS_DIR = "rollouts"
#: Sub-folder of a policy folder with its autoregressive offline rollouts (same layout).
AR_ROLLOUTS_DIR = "rollouts_ar"
WEIGHTS_DIR = "checkpoints"
MANIFEST = "policy.json"
TRIALS = "trials.csv"
POLICY_FORMAT = "neme.policy"
POLICY_VERSION = 1
TIME_COLUMN = "t_s"
ACTION_KEY = "action"
NAMES_KEY = "names"
SUFFIXES = (".npz", ".parquet", ".csv", ".mcap")

_N_JOINTS = len(JOINT_NAMES)
_N_ACTION = len(ACTION_NAMES)
_RATE_RATIO = 1.1  # rollout and recording rates further apart than this: "resample first"
_FEW = 4  # runs of frame indices quoted in a message
_MCAP_META_KEY = "rollout"


class RolloutError(NemeIOError, ValueError):
    """A rollout file that cannot be read, or rollout contents that are malformed."""


class RolloutAlignmentError(RolloutError):
    """A rollout that does not cover its recording frame by frame (the frames are named)."""


class PolicyError(NemeIOError, ValueError):
    """A policy folder or ``policy.json`` that is malformed, or a checkpoint / rollout it lacks."""


# ======================================================================================
# messages
# ======================================================================================
def _frames(idx: np.ndarray, note: str = "") -> str:
    """``frame 7`` or ``frames 10..14 (5 frames)`` or ``frames 3, 10..14, ... (40 frames)``.

    ``note`` joins the parenthesis: ``frames 10..14 (5 frames; t = 1..1.4 s)``.
    """
    idx = np.asarray(idx, dtype=np.int64)
    if len(idx) == 0:
        return "no frames"
    breaks = np.flatnonzero(np.diff(idx) != 1) + 1
    starts = idx[np.concatenate([[0], breaks])]
    ends = idx[np.concatenate([breaks - 1, [len(idx) - 1]])]
    parts = [
        f"{a}" if a == b else f"{a}..{b}"
        for a, b in zip(starts[:_FEW].tolist(), ends[:_FEW].tolist())
    ]
    text = ", ".join(parts) + (", ..." if len(starts) > _FEW else "")
    inner = [f"{len(idx)} frames"] if len(idx) > 1 else []
    inner += [note] if note else []
    return f"{'frame' if len(idx) == 1 else 'frames'} {text}" + (
        f" ({'; '.join(inner)})" if inner else ""
    )


def _label(recording_id: str, policy: str = "", checkpoint: str = "") -> str:
    """``rollout of 'xbg' epoch_03 for recording 's02_session1'`` (parts left out when unknown)."""
    s = "rollout"
    if policy:
        s += f" of {policy!r}"
    if checkpoint:
        s += f" {checkpoint}"
    if recording_id:
        s += f" for recording {recording_id!r}"
    return s


def _seconds(x: float, sign: bool = False) -> str:
    fmt = ("+" if sign else "") + (".3g" if abs(x) < 1 else ".3f")
    return f"{x:{fmt}} s"


def _num(x: float) -> str:
    """Milliseconds at most, no trailing zeros: ``19.5``, ``-1700000000``, ``0.05``."""
    text = f"{x:.3f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _span(t: np.ndarray, t0: float) -> str:
    """``t = 19.5..19.9 s from the recording's start`` for sorted times ``t``."""
    a, b = float(t[0] - t0), float(t[-1] - t0)
    return (
        f"t = {_num(a)} s" if a == b else f"t = {_num(a)}..{_num(b)} s"
    ) + " from the recording's start"


# ======================================================================================
# the rollout
# ======================================================================================
def _check_arrays(t: np.ndarray, a: np.ndarray, where: str) -> tuple[np.ndarray, np.ndarray]:
    """Shapes, finiteness and strictly increasing times; ``where`` starts every message."""
    try:
        t = np.asarray(t, dtype=np.float64)
        a = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise RolloutError(f"{where}: timestamps and actions must be numeric ({e})") from None
    if t.ndim != 1:
        raise RolloutError(f"{where}: timestamps must be a 1-D array (T,), not of shape {t.shape}")
    if len(t) == 0:
        raise RolloutError(f"{where}: the rollout has no frames")
    if a.ndim != 2 or a.shape[1] != _N_ACTION:
        raise RolloutError(
            f"{where}: actions must have shape (T, {_N_ACTION}) (ACTION_NAMES order: "
            f"21 joints then 3 walking commands), not {a.shape}"
        )
    if len(a) != len(t):
        raise RolloutError(f"{where}: {len(a)} action rows for {len(t)} timestamps")
    bad_t = np.flatnonzero(~np.isfinite(t))
    if len(bad_t):
        raise RolloutError(f"{where}: timestamps are not finite (NaN or inf) at {_frames(bad_t)}")
    bad = ~np.isfinite(a)
    if bad.any():
        rows = np.flatnonzero(bad.any(axis=1))
        cols = [ACTION_NAMES[j] for j in np.flatnonzero(bad.any(axis=0))]
        col_text = ", ".join(cols[:6]) + (f" and {len(cols) - 6} more" if len(cols) > 6 else "")
        raise RolloutError(
            f"{where}: actions are not finite (NaN or inf) at {_frames(rows)}, "
            f"in column(s) {col_text}"
        )
    if len(t) > 1:
        steps = np.diff(t)
        back = np.flatnonzero(steps <= 0) + 1
        if len(back):
            k = int(back[0])
            verb = "does" if len(back) == 1 else "do"
            raise RolloutError(
                f"{where}: timestamps must increase strictly, but {_frames(back)} {verb} not "
                f"come after the frame before (frame {k} at {t[k]:.6f} s, frame {k - 1} at {t[k - 1]:.6f} s)"
            )
    return t, a


@dataclass(frozen=True, eq=False)
class Rollout:
    """One checkpoint's predicted actions for every frame of one test recording.

    Example:
        >>> import numpy as np
        >>> ro = Rollout("s01_session1", 1.7e9 + np.arange(5) / 10.0, np.zeros((5, 24)))
        >>> len(ro), ro.joints.shape, ro.walking.shape
        (5, (5, 21), (5, 3))

    Attributes:
        recording_id: the test recording the actions are for.
        timestamps: (T,) float64 seconds, strictly increasing, on the recording's clock.
        actions: (T, 24) float64 in :data:`~neme.recording.ACTION_NAMES` order (21 joints rad,
            then walking forward m/s, lateral m/s, yaw rate rad/s).
        policy: the policy's name, if known.
        checkpoint: the checkpoint's name, if known.

    Rollouts hold arrays, so two of them compare equal only if they are the same object.

    Raises:
        RolloutError: wrong shapes, NaN/inf values or non-increasing timestamps (frames named).
    """

    recording_id: str
    timestamps: np.ndarray
    actions: np.ndarray
    policy: str = ""
    checkpoint: str = ""

    def __post_init__(self) -> None:
        for name in ("recording_id", "policy", "checkpoint"):
            if not isinstance(getattr(self, name), str):
                raise TypeError(
                    f"Rollout.{name} must be a string, not {type(getattr(self, name)).__name__}"
                )
        t, a = _check_arrays(self.timestamps, self.actions, self.describe())
        object.__setattr__(self, "timestamps", t)
        object.__setattr__(self, "actions", a)

    def __len__(self) -> int:
        return len(self.timestamps)

    def describe(self) -> str:
        """How messages name it, e.g. ``rollout of 'xbg' epoch_03 for recording 's02_session1'``."""
        return _label(self.recording_id, self.policy, self.checkpoint)

    @property
    def joints(self) -> np.ndarray:
        """The 21 joint targets (T x 21, rad, JOINT_NAMES order)."""
        return self.actions[:, :_N_JOINTS]

    @property
    def walking(self) -> np.ndarray:
        """The walking command (T x 3: forward, lateral, yaw rate)."""
        return self.actions[:, _N_JOINTS:]

    @property
    def rate_hz(self) -> float:
        """The median frame rate (NaN for a single frame)."""
        if len(self) < 2:
            return float("nan")
        return float(np.round(1.0 / np.median(np.diff(self.timestamps)), 3))

    def to_recording(self, reference: Recording, *, tolerance_s: float | None = None) -> Recording:
        """The reference recording with its joints and walking command replaced by these actions.

        Example:
            >>> # policy_rec = policy.load_rollout("epoch_03", rec.meta.id).to_recording(rec)

        Every other channel (currents, legs, the human's skeleton...) and the ground-truth
        segments are kept, so NeME and forward kinematics read the policy's behaviour in the
        recording's context. The rollout is first checked with :func:`align_rollout`;
        ``meta.extra["rollout"]`` records the policy and checkpoint.

        Raises:
            RolloutAlignmentError: the rollout does not cover the recording frame by frame.
        """
        aligned = align_rollout(self, reference, tolerance_s=tolerance_s)
        chans = dict(reference.channels)
        chans["joints"] = dataclasses.replace(chans["joints"], data=aligned.joints.copy())
        chans["walking"] = dataclasses.replace(chans["walking"], data=aligned.walking.copy())
        extra = dict(reference.meta.extra or {})
        extra["rollout"] = {"policy": self.policy, "checkpoint": self.checkpoint}
        meta = dataclasses.replace(reference.meta, extra=extra)
        return Recording(reference.timestamps, chans, meta, reference.segments)


# ======================================================================================
# alignment
# ======================================================================================
def _nearest_gap(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """For each time of ``dst``, the distance to the nearest time of sorted ``src``."""
    j = np.searchsorted(src, dst)
    lo = np.clip(j - 1, 0, len(src) - 1)
    hi = np.clip(j, 0, len(src) - 1)
    return np.minimum(np.abs(dst - src[lo]), np.abs(dst - src[hi]))


def align_rollout(
    rollout: Rollout, recording: Recording, *, tolerance_s: float | None = None
) -> Rollout:
    """Check that ``rollout`` covers every frame of ``recording``; return it on the recording's times.

    Example:
        >>> import numpy as np
        >>> from neme.recording import Recording
        >>> t = 1.7e9 + np.arange(10) / 10.0
        >>> rec = Recording.from_arrays(t, joints=np.zeros((10, 21)), walking=np.zeros((10, 3)),
        ...                            currents=np.zeros((10, 8)), id="s01")
        >>> ro = Rollout("s01", t + 0.004, np.zeros((10, 24)))
        >>> bool(np.array_equal(align_rollout(ro, rec).timestamps, t))
        True

    The rollout must have one frame per recording frame, each within ``tolerance_s`` of it
    (default: half the recording's median frame period; 1 ms for a one-frame recording). Nothing
    is interpolated: a rollout at another rate is refused with a request to resample it first.
    The returned rollout has exactly the recording's timestamps (and its id if it had none).

    Raises:
        RolloutAlignmentError: another recording id, another rate, missing or extra frames, or
            timestamps further than the tolerance from the recording's; the message names the
            recording, the policy and checkpoint when known, and the frames.
        ValueError: a negative or non-finite ``tolerance_s``.
    """
    t_rec = recording.timestamps
    t_ro = rollout.timestamps
    rid = rollout.recording_id or recording.meta.id
    who = _label(rid, rollout.policy, rollout.checkpoint)
    if rollout.recording_id and recording.meta.id and rollout.recording_id != recording.meta.id:
        raise RolloutAlignmentError(
            f"{who} cannot be aligned to recording {recording.meta.id!r}: it was made for another "
            "recording (pass recording_id=... when reading it if the file name is not the id)"
        )
    period = float(np.median(np.diff(t_rec))) if len(t_rec) > 1 else float("nan")
    if tolerance_s is None:
        tol = 0.5 * period if len(t_rec) > 1 else 1e-3
    else:
        tol = float(tolerance_s)
        if not (math.isfinite(tol) and tol >= 0):
            raise RolloutError(f"tolerance_s must be a finite number >= 0, not {tolerance_s!r}")
    n_ro, n_rec = len(t_ro), len(t_rec)
    t0 = float(t_rec[0])

    # another rate: refuse (interpolating a policy's actions would change what is evaluated)
    if n_ro > 2 and n_rec > 2:
        p_ro = float(np.median(np.diff(t_ro)))
        ratio = p_ro / period
        if ratio > _RATE_RATIO or ratio < 1.0 / _RATE_RATIO:
            covers = t_ro[0] <= t_rec[0] + tol and t_ro[-1] >= t_rec[-1] - tol
            raise RolloutAlignmentError(
                f"{who} is at {1.0 / p_ro:.4g} Hz ({n_ro} frames), the recording at "
                f"{1.0 / period:.4g} Hz ({n_rec} frames)"
                + (
                    ""
                    if covers
                    else "; it does not cover the recording either "
                    f"(it spans {_num(t_ro[0] - t0)}..{_num(t_ro[-1] - t0)} s from the recording's "
                    f"start, the recording 0..{_num(t_rec[-1] - t0)} s)"
                )
                + ": resample the rollout onto the recording's timestamps first (NeME does not "
                "interpolate a policy's actions)"
            )

    if n_ro == n_rec:
        gap = np.abs(t_ro - t_rec)
        bad = np.flatnonzero(gap > tol)
        if len(bad):
            offset = t_ro[bad] - t_rec[bad]
            hint = ""
            if len(bad) == n_rec and np.ptp(t_ro - t_rec) <= tol:
                hint = (
                    f"; the whole rollout is offset by {_seconds(float(np.median(t_ro - t_rec)), True)}: "
                    "were its timestamps written on another clock (e.g. seconds since the "
                    "start rather than the recording's timestamps)?"
                )
            raise RolloutAlignmentError(
                f"{who}: timestamps of {_frames(bad)} differ from the recording's by up to "
                f"{_seconds(float(np.max(np.abs(offset))))} (tolerance {_seconds(tol)}){hint}"
            )
        return dataclasses.replace(rollout, recording_id=rid, timestamps=t_rec.copy())

    head = f"{who} has {n_ro} frames, the recording {n_rec}"
    missing = np.flatnonzero(_nearest_gap(t_ro, t_rec) > tol)
    extra = np.flatnonzero(_nearest_gap(t_rec, t_ro) > tol)
    parts = []
    if len(missing) == n_rec:
        parts.append(
            f"no rollout frame is near a recording frame: the rollout spans "
            f"{_num(t_ro[0] - t0)}..{_num(t_ro[-1] - t0)} s from the recording's start, "
            f"the recording 0..{_num(t_rec[-1] - t0)} s; were its timestamps written on "
            "another clock?"
        )
    elif len(missing):
        parts.append(
            f"{_frames(missing, _span(t_rec[missing], t0))} "
            + ("are missing" if len(missing) > 1 else "is missing")
        )
    if len(extra) and len(missing) < n_rec:
        before = int(np.sum(t_ro[extra] < t_rec[0]))
        after = int(np.sum(t_ro[extra] > t_rec[-1]))
        where = []
        if before:
            where.append(f"{before} before the recording's first frame")
        if after:
            where.append(f"{after} after its last frame")
        inside = len(extra) - before - after
        if inside:
            where.append(f"{inside} between its frames")
        verb = "matches" if len(extra) == 1 else "match"
        parts.append(
            f"rollout {_frames(extra, _span(t_ro[extra], t0))} {verb} no recording "
            f"frame ({', '.join(where)}); a rollout has exactly one frame per recording "
            "frame"
        )
    if not parts:
        parts.append(
            "some rollout frames fall within the tolerance of the same recording frame, "
            "so they cannot be paired one to one"
        )
    raise RolloutAlignmentError(f"{head}: {'; '.join(parts)} (tolerance {_seconds(tol)})")


# ======================================================================================
# reading
# ======================================================================================
def _format_of(path: Path) -> str:
    suf = path.suffix.lower()
    if suf not in SUFFIXES:
        raise RolloutError(
            f"{path}: unknown rollout format {path.suffix or '(no suffix)'!r}; "
            f"use one of {', '.join(SUFFIXES)}"
        )
    return suf


def _names_order(names: Sequence[str], where: str, what: str) -> np.ndarray:
    """Column indices that put ``names`` (exactly the 24 ACTION_NAMES, any order) in order."""
    names = [str(n) for n in names]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise RolloutError(f"{where}: {what} repeat(s) {', '.join(dup)}")
    missing = [n for n in ACTION_NAMES if n not in names]
    unknown = [n for n in names if n not in ACTION_NAMES]
    if missing or unknown:
        raise RolloutError(
            f"{where}: {what} must be the {_N_ACTION} ACTION_NAMES"
            + (f"; missing: {', '.join(missing)}" if missing else "")
            + (f"; unknown: {', '.join(unknown)}" if unknown else "")
        )
    return np.array([names.index(n) for n in ACTION_NAMES])


def _npz_string(z, key: str, where: str) -> str | None:
    if key not in z.files:
        return None
    v = z[key]
    if v.ndim != 0 or v.dtype.kind != "U":
        raise RolloutError(f"{where}: array {key!r} must be a single string")
    return str(v)


def _read_npz(path: Path) -> tuple[np.ndarray, np.ndarray, dict[str, str]]:
    where = str(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            if not isinstance(z, np.lib.npyio.NpzFile):
                raise RolloutError(f"{where}: a single .npy array, not an .npz archive")
            lack = [k for k in (TIME_COLUMN, ACTION_KEY) if k not in z.files]
            if lack:
                raise RolloutError(
                    f"{where}: no array(s) {', '.join(map(repr, lack))} "
                    f"(arrays in the file: {', '.join(z.files) or 'none'})"
                )
            t = z[TIME_COLUMN]
            a = z[ACTION_KEY]
            names = z[NAMES_KEY] if NAMES_KEY in z.files else None
            meta = {
                k: s
                for k in ("recording_id", "policy", "checkpoint")
                if (s := _npz_string(z, k, where)) is not None
            }
    except (zipfile.BadZipFile, OSError, EOFError) as e:
        raise RolloutError(f"{where}: not a readable .npz archive ({e})") from None
    except ValueError as e:  # object arrays (pickles) are refused, as are damaged headers
        raise RolloutError(f"{where}: unreadable array ({e})") from None
    for key, arr in ((TIME_COLUMN, t), (ACTION_KEY, a)):
        if arr.dtype.kind not in "fiu":
            raise RolloutError(f"{where}: array {key!r} must be numeric, not of dtype {arr.dtype}")
    if names is not None:
        if names.ndim != 1 or names.dtype.kind != "U":
            raise RolloutError(f"{where}: array 'names' must be a 1-D array of strings")
        if a.ndim != 2 or a.shape[1] != len(names):
            raise RolloutError(
                f"{where}: array 'action' of shape {a.shape} does not match its {len(names)} names"
            )
        order = _names_order(names.tolist(), where, "array 'names'")
        a = a[:, order]
    return t, a, meta


def _check_duplicate_columns(columns: Sequence[str], where: str) -> None:
    wanted = set(ACTION_NAMES) | {TIME_COLUMN}
    dup = sorted({c for c in columns if c in wanted and list(columns).count(c) > 1})
    if dup:
        raise RolloutError(f"{where}: column(s) {', '.join(dup)} appear more than once")


def _from_columns(columns: Mapping[str, np.ndarray], where: str) -> tuple[np.ndarray, np.ndarray]:
    """``t_s`` and the 24 action columns (any order, extra columns ignored) from a table."""
    missing = [c for c in (TIME_COLUMN, *ACTION_NAMES) if c not in columns]
    if missing:
        raise RolloutError(
            f"{where}: missing column(s) {', '.join(missing)} (a rollout table has "
            f"'{TIME_COLUMN}' and the {_N_ACTION} ACTION_NAMES columns)"
        )
    out = []
    for c in (TIME_COLUMN, *ACTION_NAMES):
        v = columns[c]
        if v.dtype.kind in "fiu":
            out.append(v.astype(np.float64))
            continue
        if v.dtype.kind == "b":
            raise RolloutError(f"{where}: column {c!r} holds booleans, not numbers")
        import pandas as pd

        num = pd.to_numeric(pd.Series(v), errors="coerce").to_numpy(dtype=np.float64)
        present = ~pd.isna(pd.Series(v)).to_numpy()
        bad = np.flatnonzero(present & np.isnan(num))
        if len(bad):
            raise RolloutError(
                f"{where}: column {c!r} is not numeric at {_frames(bad)} (e.g. {v[bad[0]]!r})"
            )
        out.append(num)
    return out[0], np.stack(out[1:], axis=1)


def _read_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    import pandas as pd

    where = str(path)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            header = next(csv.reader(f), [])
        _check_duplicate_columns([h.strip() for h in header], where)
        df = pd.read_csv(path, float_precision="round_trip", skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise RolloutError(
            f"{where}: the file is empty (a rollout CSV has a header row "
            f"'{TIME_COLUMN},{ACTION_NAMES[0]},...' and one row per frame)"
        ) from None
    except (pd.errors.ParserError, UnicodeDecodeError, csv.Error) as e:
        raise RolloutError(f"{where}: not a readable CSV table ({e})") from None
    df.columns = [str(c).strip() for c in df.columns]
    return _from_columns({c: df[c].to_numpy() for c in df.columns}, where)


def _parquet():
    try:
        import pyarrow.parquet as pq
    except ImportError:  # pragma: no cover (pyarrow is a dependency)
        raise ImportError("Parquet rollouts need pyarrow: pip install pyarrow") from None
    return pq


def _read_parquet(path: Path) -> tuple[np.ndarray, np.ndarray, dict[str, str]]:
    import pyarrow as pa

    pq = _parquet()
    where = str(path)
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as e:
        raise RolloutError(f"{where}: not a readable Parquet file ({e})") from None
    _check_duplicate_columns(table.column_names, where)
    cols = {}
    for c in table.column_names:
        if c == TIME_COLUMN or c in ACTION_NAMES:
            cols[c] = table.column(c).to_numpy(zero_copy_only=False)
    t, a = _from_columns(cols, where)
    meta: dict[str, str] = {}
    raw = (table.schema.metadata or {}).get(b"neme.rollout")
    if raw:
        try:
            d = json.loads(raw)
        except ValueError:
            raise RolloutError(f"{where}: the 'neme.rollout' schema metadata is not JSON") from None
        meta = {k: str(d[k]) for k in ("recording_id", "policy", "checkpoint") if k in d}
    return t, a, meta


def _read_mcap(path: Path) -> tuple[np.ndarray, np.ndarray, dict[str, str]]:
    from neme.io.mcap import TOPIC_WALKING, read_recording

    try:
        rec = read_recording(path, resample=False, fill_missing=True)
    except (NemeIOError, RecordingError) as e:
        msg = str(e)
        raise RolloutError(msg if str(path) in msg else f"{path}: {msg}") from e
    filled = rec.meta.extra.get("filled", [])
    if "walking" in filled:
        raise RolloutError(
            f"{path}: no {TOPIC_WALKING} topic (geometry_msgs/msg/Twist): a "
            "rollout is the whole 24-dim action, so it needs the walking command "
            "(write zeros if the policy does not walk)"
        )
    meta = {"recording_id": rec.meta.id}
    info = rec.meta.extra.get(_MCAP_META_KEY)
    if isinstance(info, Mapping):
        meta.update({k: str(info[k]) for k in ("policy", "checkpoint") if k in info})
    return rec.timestamps, rec.action, meta


def read_rollout(
    path: str | os.PathLike,
    *,
    recording_id: str | None = None,
    policy: str = "",
    checkpoint: str = "",
) -> Rollout:
    """Read a rollout file; the format follows the suffix (``.npz .parquet .csv .mcap``).

    Example:
        >>> # ro = read_rollout("data/policies/xbg/rollouts/epoch_03/s02_session1.parquet")

    Args:
        path: the file.
        recording_id: the recording the actions are for; default the id stored in the file
            (``.npz``/``.parquet`` written here, the ``neme.recording`` metadata of an
            ``.mcap``), else the file name without its suffix.
        policy, checkpoint: the names to give the rollout; default those stored in the file.

    Raises:
        FileNotFoundError: no such file.
        RolloutError: unknown suffix, unreadable file, missing arrays or columns (named),
            wrong shapes, NaN/inf actions or non-increasing timestamps (frames named), an
            ``.mcap`` without a walking-command topic.
    """
    path = Path(path)
    fmt = _format_of(path)
    if not path.is_file():
        raise FileNotFoundError(f"no rollout file {path}")
    meta: dict[str, str] = {}
    if fmt == ".npz":
        t, a, meta = _read_npz(path)
    elif fmt == ".csv":
        t, a = _read_csv(path)
    elif fmt == ".parquet":
        t, a, meta = _read_parquet(path)
    else:
        t, a, meta = _read_mcap(path)
    t, a = _check_arrays(t, a, str(path))
    return Rollout(
        recording_id if recording_id is not None else (meta.get("recording_id") or path.stem),
        t,
        a,
        policy or meta.get("policy", ""),
        checkpoint or meta.get("checkpoint", ""),
    )


# ======================================================================================
# writing
# ======================================================================================
def _csv_text(rollout: Rollout) -> str:
    table = np.column_stack([rollout.timestamps, rollout.actions]).tolist()
    lines = [",".join((TIME_COLUMN, *ACTION_NAMES))]
    lines += [",".join(map(repr, row)) for row in table]  # repr: shortest exact round trip
    return "\n".join(lines) + "\n"


def _write_parquet(path: Path, rollout: Rollout, overwrite: bool) -> None:
    import pandas as pd
    import pyarrow as pa

    pq = _parquet()
    df = pd.DataFrame(
        np.column_stack([rollout.timestamps, rollout.actions]), columns=[TIME_COLUMN, *ACTION_NAMES]
    )
    table = pa.Table.from_pandas(df, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[b"neme.rollout"] = json.dumps(
        {
            "recording_id": rollout.recording_id,
            "policy": rollout.policy,
            "checkpoint": rollout.checkpoint,
        }
    ).encode()
    table = table.replace_schema_metadata(meta)
    with atomic_file(path, "wb", overwrite=overwrite) as f:
        pq.write_table(table, f, compression="zstd")


def _rollout_recording(rollout: Rollout) -> Recording:
    """The rollout as a recording: its joints and walking command, currents written as zeros.

    Currents are not part of a rollout; they are zeros only because the recording format
    requires the ``/motor_currents`` topic, and reading a rollout ignores them.
    """
    n = len(rollout)
    rec = Recording.from_arrays(
        rollout.timestamps,
        joints=rollout.joints,
        walking=rollout.walking,
        currents=np.zeros((n, len(CURRENT_NAMES))),
        id=rollout.recording_id,
        source="rollout",
    )
    extra = {
        _MCAP_META_KEY: {
            "policy": rollout.policy,
            "checkpoint": rollout.checkpoint,
            "currents": "not part of a rollout; written as zeros",
        }
    }
    return dataclasses.replace(rec, meta=dataclasses.replace(rec.meta, extra=extra))


def write_rollout(path: str | os.PathLike, rollout: Rollout, *, overwrite: bool = True) -> Path:
    """Write ``rollout`` atomically; the format follows the suffix (``.npz .parquet .csv .mcap``).

    Example:
        >>> # write_rollout(policy.root / "rollouts" / "epoch_03" / "s02_session1.npz", ro)

    ``.npz`` holds ``t_s``, ``action``, ``names`` and the ids as string arrays; ``.parquet``
    and ``.csv`` the columns ``t_s`` + ACTION_NAMES (CSV numbers written exactly, as Python's
    ``repr``); ``.mcap`` the recording topics (see ``data/README.md``; the motor currents,
    which are not part of a rollout, as zeros). The file appears complete or not at all.

    Raises:
        RolloutError: an unknown suffix.
        TargetExistsError: ``overwrite=False`` and the file exists.
    """
    path = Path(path)
    fmt = _format_of(path)
    if not isinstance(rollout, Rollout):
        raise TypeError(f"write_rollout needs a Rollout, not {type(rollout).__name__}")
    if not overwrite and path.exists():
        from neme.io.atomic import TargetExistsError

        raise TargetExistsError(f"{path} exists; not overwritten (pass overwrite=True)")
    if fmt == ".npz":
        with atomic_file(path, "wb", overwrite=overwrite) as f:
            np.savez_compressed(
                f,
                t_s=rollout.timestamps,
                action=rollout.actions,
                names=np.array(ACTION_NAMES),
                recording_id=np.array(rollout.recording_id),
                policy=np.array(rollout.policy),
                checkpoint=np.array(rollout.checkpoint),
            )
    elif fmt == ".csv":
        with atomic_file(path, "w", overwrite=overwrite) as f:
            f.write(_csv_text(rollout))
    elif fmt == ".parquet":
        _write_parquet(path, rollout, overwrite)
    else:
        from neme.io.mcap import write_recording

        write_recording(path, _rollout_recording(rollout), overwrite=overwrite)
    return path


# ======================================================================================
# the policy folder
# ======================================================================================
def natural_key(name: str) -> tuple:
    """Sort key putting ``epoch_2`` before ``epoch_10`` (digit runs compare as numbers).

    Example:
        >>> sorted(["epoch_10", "epoch_2", "epoch_1"], key=natural_key)
        ['epoch_1', 'epoch_2', 'epoch_10']
    """
    parts = re.split(r"(\d+)", name)
    return tuple(int(p) if i % 2 else p.lower() for i, p in enumerate(parts)) + (name,)


@dataclass(frozen=True)
class CheckpointInfo:
    """One checkpoint of a policy: its name, epoch and numeric metrics from ``policy.json``.

    Example:
        >>> CheckpointInfo("epoch_01", {"val_loss": 0.87}, epoch=1).metrics["val_loss"]
        0.87
    """

    name: str
    metrics: Mapping[str, float] = field(default_factory=dict)
    epoch: int | None = None

    def to_dict(self) -> dict:
        d: dict = {"name": self.name}
        if self.epoch is not None:
            d["epoch"] = self.epoch
        d.update(self.metrics)
        return d


@dataclass(frozen=True)
class Policy:
    """A policy folder: its checkpoints in order and where their rollouts are.

    Example:
        >>> # pol = load_policy("data/policies/xbg"); pol.checkpoints[0].name
        >>> # 'epoch_01'

    Attributes:
        name: the policy's name (``policy.json`` ``name``, else the folder's name).
        root: the policy folder.
        checkpoints: in training order (``policy.json`` order, else natural sort of the
            ``rollouts/`` subfolders: ``epoch_2`` before ``epoch_10``).
        meta: the other keys of ``policy.json`` (``description``, ``observation``,
            ``training``, ...) as they are.
    """

    name: str
    root: Path
    checkpoints: tuple[CheckpointInfo, ...]
    meta: Mapping[str, object] = field(default_factory=dict)

    @property
    def checkpoint_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.checkpoints)

    def checkpoint(self, name: str) -> CheckpointInfo:
        """The checkpoint called ``name``.

        Example:
            >>> # load_policy("data/policies/xbg").checkpoint("epoch_03").epoch
            >>> # 3

        Raises:
            PolicyError: no such checkpoint (the known ones are listed).
        """
        for c in self.checkpoints:
            if c.name == name:
                return c
        raise PolicyError(
            f"policy {self.name!r} ({self.root}) has no checkpoint {name!r}; "
            f"checkpoints: {', '.join(self.checkpoint_names) or 'none'}"
        )

    def rollout_dir(self, checkpoint: str, folder: str = ROLLOUTS_DIR) -> Path:
        """``<root>/rollouts/<checkpoint>`` (which need not exist yet); ``folder``:
        another rollouts folder, e.g. :data:`AR_ROLLOUTS_DIR`."""
        self.checkpoint(checkpoint)
        return self.root / folder / checkpoint

    def rollout_paths(self, checkpoint: str, folder: str = ROLLOUTS_DIR) -> dict[str, Path]:
        """Recording id -> rollout file of ``checkpoint`` (natural order of the ids) in
        ``folder`` (``rollouts/`` by default).

        Example:
            >>> # sorted(load_policy("data/policies/xbg").rollout_paths("epoch_03"))
            >>> # ['s01_session1', 's02_session1']

        Files of other suffixes and hidden files are ignored; a checkpoint without a rollouts
        folder has none.

        Raises:
            PolicyError: unknown checkpoint, or two files for one recording (both named).
        """
        where = self.rollout_dir(checkpoint, folder)
        if not where.is_dir():
            return {}
        found: dict[str, Path] = {}
        for p in sorted(where.iterdir()):
            if p.name.startswith(".") or p.suffix.lower() not in SUFFIXES or not p.is_file():
                continue
            if p.stem in found:
                raise PolicyError(
                    f"policy {self.name!r} checkpoint {checkpoint!r}: two rollouts for recording "
                    f"{p.stem!r}: {found[p.stem]} and {p}; keep one"
                )
            found[p.stem] = p
        return {k: found[k] for k in sorted(found, key=natural_key)}

    def load_rollout(
        self, checkpoint: str, recording_id: str, folder: str = ROLLOUTS_DIR
    ) -> Rollout:
        """The rollout of ``checkpoint`` for ``recording_id`` (in ``folder``), named after this
        policy.

        Example:
            >>> # ro = load_policy("data/policies/xbg").load_rollout("epoch_03", "s02_session1")

        Raises:
            PolicyError: unknown checkpoint, or no rollout for that recording (the recordings
                that have one are listed).
            RolloutError: the file is malformed.
        """
        paths = self.rollout_paths(checkpoint, folder)
        if recording_id not in paths:
            have = list(paths)
            listed = ", ".join(have[:10]) + (
                f" and {len(have) - 10} more" if len(have) > 10 else ""
            )
            raise PolicyError(
                f"policy {self.name!r} checkpoint {checkpoint!r} has no rollout for recording "
                f"{recording_id!r} in {self.root / folder / checkpoint}; "
                + (f"it has rollouts for {listed}" if have else "it has no rollouts")
            )
        return read_rollout(
            paths[recording_id], recording_id=recording_id, policy=self.name, checkpoint=checkpoint
        )

    def weights_dir(self, checkpoint: str) -> Path | None:
        """``<root>/checkpoints/<checkpoint>`` (the weights of a baseline policy) if it exists."""
        self.checkpoint(checkpoint)
        p = self.root / WEIGHTS_DIR / checkpoint
        return p if p.is_dir() else None

    def trials_path(self) -> Path | None:
        """``<root>/trials.csv`` (the real success-rate trials) if it exists."""
        p = self.root / TRIALS
        return p if p.is_file() else None


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(
        v, (bool, np.bool_)
    )


def _check_checkpoint_name(name: object, where: str, k: int) -> str:
    if not isinstance(name, str) or not name.strip():
        raise PolicyError(f"{where}: checkpoint {k} needs a non-empty string 'name', not {name!r}")
    if name in (".", "..") or "/" in name or "\\" in name or name.startswith("."):
        raise PolicyError(
            f"{where}: checkpoint name {name!r} must be usable as a folder name "
            "(no slashes, not starting with '.')"
        )
    return name


def _parse_manifest(
    doc: object, where: str, folder: Path
) -> tuple[str, tuple[CheckpointInfo, ...], dict]:
    if not isinstance(doc, dict):
        raise PolicyError(f"{where}: must be a JSON object, not {type(doc).__name__}")
    fmt = doc.get("format")
    if fmt != POLICY_FORMAT:
        raise PolicyError(f"{where}: 'format' must be {POLICY_FORMAT!r}, not {fmt!r}")
    version = doc.get("version", POLICY_VERSION)
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise PolicyError(f"{where}: 'version' must be a positive integer, not {version!r}")
    if version > POLICY_VERSION:
        raise PolicyError(
            f"{where}: version {version} is newer than this NeME reads "
            f"(up to {POLICY_VERSION}); update NeME"
        )
    name = doc.get("name", folder.name)
    if not isinstance(name, str) or not name.strip():
        raise PolicyError(f"{where}: 'name' must be a non-empty string, not {name!r}")
    cks = doc.get("checkpoints")
    if not isinstance(cks, list):
        raise PolicyError(
            f"{where}: 'checkpoints' must be a list of objects with a 'name' "
            f'(e.g. [{{"name": "epoch_01", "epoch": 1}}]), not {cks!r}'
        )
    out = []
    seen: dict[str, int] = {}
    for k, c in enumerate(cks):
        if not isinstance(c, dict):
            raise PolicyError(f"{where}: checkpoint {k} must be an object, not {c!r}")
        cname = _check_checkpoint_name(c.get("name"), where, k)
        if cname in seen:
            raise PolicyError(
                f"{where}: checkpoint name {cname!r} appears twice (entries {seen[cname]} and {k})"
            )
        seen[cname] = k
        epoch = c.get("epoch")
        if epoch is not None and (isinstance(epoch, bool) or not isinstance(epoch, int)):
            raise PolicyError(
                f"{where}: checkpoint {cname!r}: 'epoch' must be an integer, not {epoch!r}"
            )
        metrics = {m: float(v) for m, v in c.items() if m != "epoch" and _is_number(v)}
        out.append(CheckpointInfo(cname, types.MappingProxyType(metrics), epoch))
    meta = {k: v for k, v in doc.items() if k not in ("format", "version", "name", "checkpoints")}
    return name, tuple(out), meta


def _subfolders(folder: Path) -> list[str]:
    if not folder.is_dir():
        return []
    return sorted(
        (p.name for p in folder.iterdir() if p.is_dir() and not p.name.startswith(".")),
        key=natural_key,
    )


def load_policy(directory: str | os.PathLike) -> Policy:
    """Read a policy folder (``policy.json`` optional).

    Example:
        >>> # pol = load_policy("data/policies/xbg")
        >>> # [c.name for c in pol.checkpoints], pol.rollout_paths("epoch_03")

    Without ``policy.json`` the policy is named after its folder and its checkpoints are the
    subfolders of ``rollouts/`` in natural order. With it, every subfolder of ``rollouts/``
    must be one of its checkpoints.

    Raises:
        PolicyError: not a folder, neither ``policy.json`` nor ``rollouts/``, malformed
            ``policy.json`` (the file and the field are named), or a rollouts subfolder that
            ``policy.json`` does not list.
    """
    root = Path(directory)
    if not root.is_dir():
        raise PolicyError(f"no policy folder {root}")
    manifest = root / MANIFEST
    rollouts = root / ROLLOUTS_DIR
    if manifest.is_file():
        try:
            doc = json.loads(manifest.read_text(encoding="utf-8"))
        except UnicodeDecodeError as e:
            raise PolicyError(f"{manifest}: not UTF-8 text ({e})") from None
        except json.JSONDecodeError as e:
            raise PolicyError(
                f"{manifest}: not valid JSON (line {e.lineno}, column {e.colno}: {e.msg})"
            ) from None
        name, checkpoints, meta = _parse_manifest(doc, str(manifest), root)
        known = {c.name for c in checkpoints}
        stray = [s for s in _subfolders(rollouts) if s not in known]
        if stray:
            raise PolicyError(
                f"{rollouts}: folder(s) {', '.join(stray)} are not checkpoints of {manifest} "
                f"(it lists {', '.join(sorted(known, key=natural_key)) or 'none'}); add them "
                "to its 'checkpoints' or move them away"
            )
    elif rollouts.is_dir():
        name, meta = root.name, {}
        checkpoints = tuple(
            CheckpointInfo(s, types.MappingProxyType({})) for s in _subfolders(rollouts)
        )
    else:
        raise PolicyError(
            f"{root} is not a policy folder: it has neither {MANIFEST} nor {ROLLOUTS_DIR}/"
        )
    return Policy(name, root, checkpoints, types.MappingProxyType(meta))


def list_policies(data_root: str | os.PathLike) -> list[Policy]:
    """Every policy under ``<data_root>/policies/`` (folders with ``policy.json`` or ``rollouts/``).

    Example:
        >>> # [p.name for p in list_policies("data/demo")]
        >>> # ['act', 'xbg']

    Other folders are skipped; the list is sorted by policy name (none if there is no
    ``policies/`` folder).

    Raises:
        PolicyError: a malformed policy folder, or two folders with the same policy name.
    """
    folder = Path(data_root) / POLICIES_DIR
    if not folder.is_dir():
        return []
    out: dict[str, Policy] = {}
    for p in sorted(folder.iterdir()):
        if not p.is_dir() or p.name.startswith("."):
            continue
        if not ((p / MANIFEST).is_file() or (p / ROLLOUTS_DIR).is_dir()):
            continue
        pol = load_policy(p)
        if pol.name in out:
            raise PolicyError(
                f"two policy folders are named {pol.name!r}: {out[pol.name].root} and "
                f"{p}; policy names must be unique"
            )
        out[pol.name] = pol
    return [out[k] for k in sorted(out, key=natural_key)]


def _json_default(o: object):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    if isinstance(o, types.MappingProxyType):
        return dict(o)
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


def write_policy_manifest(
    directory: str | os.PathLike,
    name: str,
    checkpoints: Sequence[Mapping | CheckpointInfo],
    **meta: object,
) -> Path:
    """Write ``<directory>/policy.json`` atomically (checked as :func:`load_policy` checks it).

    Example:
        >>> import tempfile
        >>> d = tempfile.mkdtemp()
        >>> p = write_policy_manifest(d, "xbg", [{"name": "epoch_01", "epoch": 1, "val_loss": 0.87}],
        ...                           description="ergoCub XBG baseline")
        >>> load_policy(d).checkpoint("epoch_01").metrics["val_loss"]
        0.87

    Args:
        directory: the policy folder (created if needed).
        name: the policy's name.
        checkpoints: in training order, each a mapping with ``name`` (and usually ``epoch``
            and metrics such as ``val_loss``) or a :class:`CheckpointInfo`.
        **meta: any other keys (``description``, ``observation``, ``training``, ...).

    Raises:
        PolicyError: a malformed entry (no name, duplicate names, non-integer epoch).
        ValueError: ``meta`` tries to set ``format``, ``version``, ``name`` or ``checkpoints``.
    """
    root = Path(directory)
    clash = sorted(set(meta) & {"format", "version", "name", "checkpoints"})
    if clash:
        raise PolicyError(
            f"write_policy_manifest: {', '.join(clash)} cannot be given as extra keys"
        )
    entries = [c.to_dict() if isinstance(c, CheckpointInfo) else dict(c) for c in checkpoints]
    doc = {
        "format": POLICY_FORMAT,
        "version": POLICY_VERSION,
        "name": name,
        **meta,
        "checkpoints": entries,
    }
    try:
        text = json.dumps(doc, indent=2, default=_json_default, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise PolicyError(f"{root / MANIFEST}: cannot be written as JSON ({e})") from None
    _parse_manifest(json.loads(text), str(root / MANIFEST), root)
    path = root / MANIFEST
    with atomic_file(path, "w") as f:
        f.write(text + "\n")
    return path


__all__ = [
    "Rollout",
    "RolloutError",
    "RolloutAlignmentError",
    "read_rollout",
    "write_rollout",
    "align_rollout",
    "PolicyError",
    "CheckpointInfo",
    "Policy",
    "load_policy",
    "list_policies",
    "write_policy_manifest",
    "natural_key",
    "POLICIES_DIR",
    "SUFFIXES",
]
