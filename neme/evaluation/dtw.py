"""Per-class DTW between predicted and teleoperated trajectories of the 21 body keypoints.

Example::

    from robot_model import Kinematics, load_ergocub
    from neme.evaluation.dtw import DTWConventions, class_dtw, combine

    kin = Kinematics(load_ergocub(visuals=False))
    result = class_dtw(predicted_actions, recording, kin)   # (T, 24) predicted vs recording.joints
    result.per_class          # {'wave': 2.41, 'shake': 1.87, ...}  centimetres per time step
    result.counts             # {'wave': 6, 'shake': 4, ...}        chunks behind each mean
    result.table()            # one row per chunk: recording, behaviour, start_s, end_s, frames, dtw
    result.conventions        # every choice that defines the number (DTWConventions.to_dict())
    total = combine([result, other_result])    # all chunks of all recordings, per class

This is the baseline the paper compares NeME with: "forward kinematics of the predicted and
teleoperated actions give 21 keypoints relative to root_link; DTW per keypoint, averaged across
keypoints and time steps", per action chunk (one ground-truth segment). The conventions, all
recorded in :class:`DTWConventions` and in every result, are:

- **local distance**: the 3-D Euclidean distance between a keypoint's predicted and
  teleoperated positions (not its square);
- **cost**: the sum of local distances along the optimal warping path;
- **step pattern** ``symmetric1``: steps (1, 0), (0, 1) and (1, 1), each of weight 1; the path
  runs from the first frames of both trajectories to their last frames;
- **band**: none by default; ``band=r`` is a Sakoe-Chiba band allowing ``-r <= j - i <= r`` on
  equal lengths, widened on one side by the length difference otherwise (dtaidistance
  ``window = r + 1``, tslearn ``sakoe_chiba_radius = r``; ``band=0`` on equal lengths is the
  pointwise, non-warped distance);
- **normalisation**: ``"frames"`` (default) divides the cost by the chunk's frame count (the
  reference's length), a mean distance per time step; ``"path_length"`` divides by the number
  of cells on the optimal path; ``"none"`` keeps the sum;
- **keypoints**: each keypoint is warped on its own (its own path, 3-D trajectories); the chunk's
  value is the mean over keypoints; a class's value is the mean over its chunks, each chunk
  counting once whatever its length;
- **unit**: centimetres (FK gives metres, scaled by 100), in ``base_frame`` ``root_link``;
- **implementation**: dtaidistance's C library (``dtw_cc``), recorded with its version.

Keep one :class:`DTWConventions` for every policy that is compared: the numbers depend on each
of these choices.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import math
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np

from neme.behaviours import NAMES, UnknownBehaviourError, behaviour
from neme.errors import NemeError
from neme.recording import JOINT_NAMES, Recording, Segment

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from robot_model import Kinematics

#: The classes the paper reports DTW for (the policies drive the upper body, not the legs).
PAPER_BEHAVIOURS: tuple[str, ...] = ("wave", "shake", "pick", "still")

NORMALISATIONS: tuple[str, ...] = ("frames", "path_length", "none")
UNITS: Mapping[str, float] = {"m": 1.0, "cm": 100.0, "mm": 1000.0}
MIN_CHUNK_FRAMES = 2  # shorter ground-truth segments are skipped (and reported) by class_dtw

_PRUNE_MARGIN = 1e-9  # relative slack on the diagonal upper bound given to the C code as max_dist
_REQUIREMENT = "dtaidistance>=2.5,<3"


class DTWError(NemeError, ValueError):
    """Inputs DTW cannot be computed on (shapes, keypoint counts, empty chunks, conventions)."""


class DTWBackendError(NemeError, RuntimeError):
    """dtaidistance or its C extension is not available."""


def _backend() -> tuple[ModuleType, str]:
    """dtaidistance's C module and the package version, or a DTWBackendError saying how to fix it."""
    try:
        dtaidistance = importlib.import_module("dtaidistance")
    except ImportError as exc:
        raise DTWBackendError(
            f"neme.evaluation.dtw needs dtaidistance and its C implementation: pip install '{_REQUIREMENT}'"
        ) from exc
    version = str(getattr(dtaidistance, "__version__", "unknown"))
    try:
        dtw_cc = importlib.import_module("dtaidistance.dtw_cc")
    except ImportError as exc:
        raise DTWBackendError(
            f"dtaidistance {version} is installed without its C extension (dtaidistance.dtw_cc: {exc}); "
            f"the pure-Python fallback is too slow for per-class DTW. Reinstall a binary wheel for this "
            f"platform: pip install --force-reinstall --no-cache-dir '{_REQUIREMENT}' (building it from "
            "source needs a C compiler)"
        ) from exc
    return dtw_cc, version


def implementation() -> str:
    """The DTW implementation in use, e.g. ``"dtaidistance 2.5.1 C (dtw_cc)"``.

    Example::

        implementation()        # recorded in DTWConventions.to_dict()["implementation"]
    """
    return f"dtaidistance {_backend()[1]} C (dtw_cc)"


# --------------------------------------------------------------------------------- conventions


@dataclass(frozen=True)
class DTWConventions:
    """Everything that defines a DTW number; recorded with every result (:meth:`to_dict`).

    Example::

        DTWConventions()                                   # the paper's reading, centimetres
        DTWConventions(band=10, normalisation="path_length", unit="m")
        DTWConventions().to_dict()["step_pattern"]         # 'symmetric1'

    Args:
        band: Sakoe-Chiba radius in frames (see the module docstring), or None for no band.
        normalisation: ``"frames"`` (cost / reference frames), ``"path_length"`` (cost / cells on
            the optimal path) or ``"none"``.
        unit: ``"cm"``, ``"m"`` or ``"mm"``; inputs are metres.
        keypoints: names of the keypoints (filled from the kinematics by :func:`class_dtw`;
            when given, the kinematics must compute exactly these).
        base_frame: the frame the keypoints are expressed in; :func:`class_dtw` checks it
            against the kinematics.
        local_distance, step_pattern, multivariate, keypoint_aggregation, class_aggregation:
            fixed to ``"euclidean"``, ``"symmetric1"``, ``"per_keypoint"``, ``"mean"`` and
            ``"chunk"``; they are fields so that they are recorded and checked.
    """

    band: int | None = None
    normalisation: str = "frames"
    unit: str = "cm"
    keypoints: tuple[str, ...] = ()
    base_frame: str = "root_link"
    local_distance: str = "euclidean"
    step_pattern: str = "symmetric1"
    multivariate: str = "per_keypoint"
    keypoint_aggregation: str = "mean"
    class_aggregation: str = "chunk"

    def __post_init__(self) -> None:
        if self.band is not None:
            if (
                isinstance(self.band, (bool, np.bool_))
                or not isinstance(self.band, (int, np.integer))
                or self.band < 0
            ):
                raise DTWError(f"band must be None or an integer >= 0 (frames), not {self.band!r}")
            object.__setattr__(self, "band", int(self.band))
        _one_of("normalisation", self.normalisation, NORMALISATIONS)
        _one_of("unit", self.unit, tuple(UNITS))
        _one_of("local_distance", self.local_distance, ("euclidean",))
        _one_of("step_pattern", self.step_pattern, ("symmetric1",))
        _one_of("multivariate", self.multivariate, ("per_keypoint",))
        _one_of("keypoint_aggregation", self.keypoint_aggregation, ("mean",))
        _one_of("class_aggregation", self.class_aggregation, ("chunk",))
        if isinstance(self.keypoints, str):
            raise DTWError("keypoints must be a sequence of frame names, not one string")
        object.__setattr__(self, "keypoints", tuple(str(k) for k in self.keypoints))

    @property
    def scale(self) -> float:
        """Factor from metres to :attr:`unit`."""
        return UNITS[self.unit]

    @property
    def window(self) -> int:
        """dtaidistance's ``window`` for :attr:`band` (0 = no band)."""
        return 0 if self.band is None else self.band + 1

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready description of every choice, with the implementation and its version.

        Example::

            json.dumps(DTWConventions().to_dict())
        """
        norm = {
            "frames": "cost divided by the chunk's frame count (the reference's length): per time step",
            "path_length": "cost divided by the number of cells on the optimal warping path",
            "none": "cost not normalised (sum along the path)",
        }[self.normalisation]
        band = (
            "none (no Sakoe-Chiba window)"
            if self.band is None
            else f"Sakoe-Chiba radius {self.band} frames: -{self.band} <= j - i <= {self.band}, widened on one "
            "side by the length difference"
        )
        return {
            "local_distance": self.local_distance,
            "local_distance_definition": "3-D Euclidean distance between a keypoint's predicted and reference positions",
            "cost": "sum of local distances along the optimal warping path",
            "step_pattern": self.step_pattern,
            "steps": "(1,0), (0,1), (1,1), each weight 1; path from the first to the last frames of both",
            "band": self.band,
            "band_definition": band,
            "dtaidistance_window": self.window,
            "normalisation": self.normalisation,
            "normalisation_definition": norm,
            "multivariate": self.multivariate,
            "multivariate_definition": "one DTW per keypoint (its own warping path, 3-D), not one path for all",
            "keypoint_aggregation": self.keypoint_aggregation,
            "class_aggregation": self.class_aggregation,
            "class_aggregation_definition": "mean over the chunks of a class, each chunk counting once",
            "chunk": "one ground-truth segment: frames with start_s <= t < end_s",
            "min_chunk_frames": MIN_CHUNK_FRAMES,
            "unit": self.unit,
            "base_frame": self.base_frame,
            "keypoints": list(self.keypoints),
            "implementation": implementation(),
        }


def _one_of(name: str, value: object, allowed: Sequence[str]) -> None:
    if value not in allowed:
        raise DTWError(f"{name} must be one of {', '.join(map(repr, allowed))}, not {value!r}")


# --------------------------------------------------------------------------------- core DTW


def _keypoint_array(name: str, value: np.ndarray, single: bool = False) -> np.ndarray:
    """``value`` as (T, K, 3) float64 (a (T, 3) input gives K = 1 when ``single``), checked."""
    arr = np.asarray(value, dtype=np.float64)
    if single and arr.ndim == 2:
        arr = arr[:, None, :]
    expected = "(T, 3) or (T, K, 3)" if single else "(T, K, 3)"
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise DTWError(f"{name} has shape {arr.shape}; expected {expected} keypoint positions [m]")
    if arr.shape[0] == 0:
        raise DTWError(
            f"{name} has no frames (shape {arr.shape}); a chunk needs at least one frame"
        )
    if arr.shape[1] == 0:
        raise DTWError(f"{name} has no keypoints (shape {arr.shape})")
    if not np.all(np.isfinite(arr)):
        t, k, _ = np.argwhere(~np.isfinite(arr))[0]
        raise DTWError(f"{name} is not finite at frame {t}, keypoint {k}")
    return arr


def _pair(pred: np.ndarray, ref: np.ndarray, single: bool = False) -> tuple[np.ndarray, np.ndarray]:
    p = _keypoint_array("pred", pred, single)
    r = _keypoint_array("ref", ref, single)
    if p.shape[1] != r.shape[1]:
        raise DTWError(
            f"pred has {p.shape[1]} keypoints (shape {p.shape}) but ref has {r.shape[1]} "
            f"(shape {r.shape}); both must list the same keypoints"
        )
    return p, r


@functools.cache
def _c_kwargs(window: int) -> Mapping[str, float | int]:
    """The arguments of ``dtw_cc.distance_ndim`` for a sum of Euclidean distances (do not mutate)."""
    from dtaidistance.dtw import DTWSettings

    return DTWSettings(window=window or None, inner_dist="euclidean", use_ndim=True).c_kwargs()


def _raw_costs(p: np.ndarray, r: np.ndarray, conventions: DTWConventions) -> np.ndarray:
    """Unnormalised DTW cost (K,) in metres of (T, K, 3) against (T', K, 3)."""
    dtw_cc, _ = _backend()
    kwargs = _c_kwargs(conventions.window)
    a = np.ascontiguousarray(p.transpose(1, 0, 2))  # (K, T, 3): each keypoint a C-contiguous series
    b = np.ascontiguousarray(r.transpose(1, 0, 2))
    # On equal lengths the diagonal is a valid path (inside any band), so its cost bounds the
    # optimum: the C code may prune every cell above it without changing the result.
    bound = (
        np.linalg.norm(p - r, axis=2).sum(axis=0) * (1.0 + _PRUNE_MARGIN)
        if p.shape[0] == r.shape[0]
        else None
    )
    out = np.empty(a.shape[0])
    for k in range(a.shape[0]):
        if bound is not None and bound[k] > 0.0:
            out[k] = dtw_cc.distance_ndim(a[k], b[k], **{**kwargs, "max_dist": float(bound[k])})
            if not math.isfinite(
                out[k]
            ):  # never expected; recompute unpruned rather than report inf
                out[k] = dtw_cc.distance_ndim(a[k], b[k], **kwargs)
        else:
            out[k] = dtw_cc.distance_ndim(a[k], b[k], **kwargs)
    return out


def _accumulated(a: np.ndarray, b: np.ndarray, conventions: DTWConventions) -> np.ndarray:
    """dtaidistance's accumulated cost matrix (T+1, T'+1) in metres for (T, 3) and (T', 3)."""
    _backend()
    from dtaidistance import dtw_ndim

    _, acc = dtw_ndim.warping_paths(
        np.ascontiguousarray(a),
        np.ascontiguousarray(b),
        window=conventions.window or None,
        inner_dist="euclidean",
        use_c=True,
    )
    return np.asarray(acc, dtype=np.float64)


def _backtrack(acc: np.ndarray) -> list[tuple[int, int]]:
    """The optimal path through a padded accumulated matrix (row and column 0 = start).

    Ties prefer the diagonal step, then (i - 1, j), then (i, j - 1).
    """
    i, j = acc.shape[0] - 1, acc.shape[1] - 1
    path = [(i - 1, j - 1)]
    while i > 1 or j > 1:
        diag, up, left = acc[i - 1, j - 1], acc[i - 1, j], acc[i, j - 1]
        if diag <= up and diag <= left:
            i, j = i - 1, j - 1
        elif up <= left:
            i -= 1
        else:
            j -= 1
        path.append((i - 1, j - 1))
    path.reverse()
    return path


def _path_normalised(p: np.ndarray, r: np.ndarray, conventions: DTWConventions) -> np.ndarray:
    """Cost / optimal path length (K,) in metres, from each keypoint's accumulated matrix."""
    out = np.empty(p.shape[1])
    for k in range(p.shape[1]):
        acc = _accumulated(p[:, k], r[:, k], conventions)
        out[k] = acc[-1, -1] / len(_backtrack(acc))
    return out


def keypoint_dtw(
    pred: np.ndarray, ref: np.ndarray, conventions: DTWConventions = DTWConventions()
) -> np.ndarray:
    """Normalised DTW of each keypoint (K,) [conventions.unit] between two chunks.

    Example::

        keypoint_dtw(pred_kp, ref_kp)            # (T, 21, 3) and (T', 21, 3) metres -> (21,) cm

    ``pred`` (T, K, 3) and ``ref`` (T', K, 3) are keypoint positions in metres; the lengths may
    differ, the keypoints must be the same. Each keypoint's 3-D trajectories are aligned on
    their own, with dtaidistance's C implementation.
    """
    p, r = _pair(pred, ref)
    if conventions.normalisation == "path_length":
        return _path_normalised(p, r, conventions) * conventions.scale
    raw = _raw_costs(p, r, conventions)
    if conventions.normalisation == "frames":
        raw = raw / r.shape[0]
    return raw * conventions.scale


def chunk_dtw(
    pred: np.ndarray, ref: np.ndarray, conventions: DTWConventions = DTWConventions()
) -> float:
    """The chunk's DTW: :func:`keypoint_dtw` averaged over the keypoints [conventions.unit].

    Example::

        chunk_dtw(pred_kp, ref_kp)               # e.g. 2.3 (centimetres per time step)
    """
    return float(np.mean(keypoint_dtw(pred, ref, conventions)))


# --------------------------------------------------------------------------------- alignment


@dataclass(frozen=True)
class Alignment:
    """The DTW alignment of one keypoint's trajectories, for drawing (arrays are read-only).

    ``local[i, j]`` is the distance between pred frame i and ref frame j; ``accumulated[i, j]``
    the cheapest cost of a path from (0, 0) to (i, j) (inf outside the band); ``path`` the
    optimal warping path from (0, 0) to (T - 1, T' - 1); ``cost`` the sum of ``local`` along it
    (= ``accumulated[-1, -1]``); ``normalised`` the cost under the conventions' normalisation
    (= :func:`keypoint_dtw` of that keypoint). All in ``conventions.unit``.
    """

    local: np.ndarray
    accumulated: np.ndarray
    path: tuple[tuple[int, int], ...]
    cost: float
    normalised: float
    conventions: DTWConventions

    @property
    def path_array(self) -> np.ndarray:
        """The path as an (L, 2) integer array of (pred frame, ref frame)."""
        return np.array(self.path, dtype=np.int64).reshape(-1, 2)


def alignment(
    pred: np.ndarray,
    ref: np.ndarray,
    conventions: DTWConventions = DTWConventions(),
    keypoint: int | None = None,
) -> Alignment:
    """The cost matrices and optimal warping path of one keypoint.

    Example::

        al = alignment(pred_kp, ref_kp, keypoint=kin.keypoint_frames.index("l_hand_palm"))
        al.path[0], al.path[-1]                 # (0, 0), (T - 1, T' - 1)
        al.cost, al.normalised                  # sum along the path; the keypoint's keypoint_dtw

    ``pred`` (T, 3) and ``ref`` (T', 3) are one keypoint's positions in metres; with (T, K, 3)
    arrays, ``keypoint`` picks which one.
    """
    p, r = _pair(pred, ref, single=True)
    K = p.shape[1]
    if keypoint is None:
        if K != 1:
            raise DTWError(
                f"pred and ref hold {K} keypoints (shape {p.shape}); pass keypoint= to pick one"
            )
        keypoint = 0
    if not isinstance(keypoint, (int, np.integer)) or not -K <= keypoint < K:
        raise DTWError(f"keypoint {keypoint!r} is out of range for {K} keypoints")
    a, b = p[:, keypoint], r[:, keypoint]
    scale = conventions.scale
    padded = _accumulated(a, b, conventions)
    path = _backtrack(padded)
    local = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2) * scale
    accumulated = padded[1:, 1:] * scale
    cost = float(accumulated[-1, -1])
    divisor = {"frames": len(b), "path_length": len(path), "none": 1}[conventions.normalisation]
    for arr in (local, accumulated):
        arr.flags.writeable = False
    return Alignment(local, accumulated, tuple(path), cost, cost / divisor, conventions)


# --------------------------------------------------------------------------------- per class


@dataclass(frozen=True)
class ChunkDTW:
    """The DTW of one chunk (one ground-truth segment) of one recording."""

    recording: str
    behaviour: str
    start_s: float
    end_s: float
    frames: int
    dtw: float
    per_keypoint: tuple[float, ...] = ()


@dataclass(frozen=True)
class SkippedChunk:
    """A ground-truth segment left out of the DTW, and why."""

    recording: str
    behaviour: str
    start_s: float
    end_s: float
    frames: int
    reason: str


_TABLE_COLUMNS = ("recording", "behaviour", "start_s", "end_s", "frames", "dtw")


@dataclass(frozen=True)
class DTWResult:
    """Per-class DTW of one or more recordings, with its chunks, conventions and timings.

    Example::

        r = class_dtw(actions, recording, kin)
        r.per_class["wave"], r.counts["wave"]    # mean over the wave chunks, and how many
        r.table()                                # pandas, one row per chunk
        r.fk_seconds, r.dtw_seconds              # where the time went

    ``per_class`` holds only classes with at least one chunk (no NaN), in vocabulary order.
    """

    per_class: Mapping[str, float]
    counts: Mapping[str, int]
    chunks: tuple[ChunkDTW, ...]
    skipped: tuple[SkippedChunk, ...]
    conventions: Mapping[str, object]
    fk_seconds: float = 0.0
    dtw_seconds: float = 0.0

    @classmethod
    def from_chunks(
        cls,
        chunks: Iterable[ChunkDTW],
        conventions: Mapping[str, object],
        skipped: Iterable[SkippedChunk] = (),
        fk_seconds: float = 0.0,
        dtw_seconds: float = 0.0,
    ) -> DTWResult:
        """Summarise chunks per class: the mean of each class's chunks, each counting once."""
        chunks = tuple(chunks)
        values: dict[str, list[float]] = {}
        for c in chunks:
            values.setdefault(c.behaviour, []).append(c.dtw)
        order = [n for n in NAMES if n in values] + sorted(set(values) - set(NAMES))
        return cls(
            per_class={n: float(np.mean(values[n])) for n in order},
            counts={n: len(values[n]) for n in order},
            chunks=chunks,
            skipped=tuple(skipped),
            conventions=dict(conventions),
            fk_seconds=float(fk_seconds),
            dtw_seconds=float(dtw_seconds),
        )

    def table(self) -> pd.DataFrame:
        """One row per chunk: recording, behaviour, start_s, end_s, frames, dtw."""
        import pandas as pd

        return pd.DataFrame(
            [{k: getattr(c, k) for k in _TABLE_COLUMNS} for c in self.chunks],
            columns=list(_TABLE_COLUMNS),
        )

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready summary: per class, counts, skipped chunks, conventions, timings."""
        return {
            "per_class": dict(self.per_class),
            "counts": dict(self.counts),
            "chunks": [{k: getattr(c, k) for k in _TABLE_COLUMNS} for c in self.chunks],
            "skipped": [dataclasses.asdict(s) for s in self.skipped],
            "conventions": dict(self.conventions),
            "fk_seconds": self.fk_seconds,
            "dtw_seconds": self.dtw_seconds,
        }


def combine(results: Iterable[DTWResult]) -> DTWResult:
    """One result for several recordings: each class's mean over all its chunks.

    Example::

        total = combine(class_dtw(pred[r.meta.id], r, kin) for r in test_recordings)

    Every result must have been computed with the same conventions; timings add up.
    """
    results = list(results)
    if not results:
        raise DTWError("combine() needs at least one DTWResult")
    first = results[0].conventions
    for i, r in enumerate(results[1:], start=1):
        if r.conventions != first:
            keys = sorted(
                k for k in set(first) | set(r.conventions) if first.get(k) != r.conventions.get(k)
            )
            raise DTWError(
                f"result {i} was computed with other conventions than result 0 (differing: "
                f"{', '.join(keys)}); DTW values are only comparable under one convention"
            )
    return DTWResult.from_chunks(
        [c for r in results for c in r.chunks],
        first,
        skipped=[s for r in results for s in r.skipped],
        fk_seconds=sum(r.fk_seconds for r in results),
        dtw_seconds=sum(r.dtw_seconds for r in results),
    )


def _predicted_joints(predicted: np.ndarray, frames: int) -> np.ndarray:
    arr = np.asarray(predicted, dtype=np.float64)
    n = len(JOINT_NAMES)
    if arr.ndim != 2 or arr.shape[1] not in (n, n + 3):
        raise DTWError(
            f"predicted has shape {arr.shape}; expected predicted actions (T, {n + 3}) "
            f"or predicted joints (T, {n})"
        )
    if arr.shape[0] != frames:
        raise DTWError(
            f"predicted has {arr.shape[0]} frames but the reference recording has {frames}; "
            "predict one action per reference frame"
        )
    return arr[:, :n]


def _recorded_conventions(kinematics: Kinematics, conventions: DTWConventions) -> DTWConventions:
    if tuple(kinematics.joint_names) != JOINT_NAMES:
        raise DTWError(
            "the kinematics must take the 21 joints in the order of neme.recording.JOINT_NAMES; "
            f"it takes {len(kinematics.joint_names)}: {', '.join(kinematics.joint_names)}"
        )
    frames = tuple(kinematics.keypoint_frames)
    if conventions.keypoints and conventions.keypoints != frames:
        raise DTWError(
            f"the conventions name keypoints {list(conventions.keypoints)} but the kinematics "
            f"computes {list(frames)}"
        )
    base = kinematics.base_frame or "world"
    if conventions.base_frame != base:
        raise DTWError(
            f"the conventions ask for keypoints relative to {conventions.base_frame!r} but the "
            f"kinematics expresses them in {base!r}"
        )
    return dataclasses.replace(conventions, keypoints=frames)


def class_dtw(
    predicted: np.ndarray,
    reference: Recording,
    kinematics: Kinematics,
    conventions: DTWConventions = DTWConventions(),
    behaviours: Iterable[str] | None = None,
) -> DTWResult:
    """Per-class DTW of a predicted trajectory against a teleoperated recording.

    Example::

        r = class_dtw(policy_actions, recording, Kinematics(load_ergocub(visuals=False)),
                      behaviours=PAPER_BEHAVIOURS)
        r.per_class            # {'wave': 2.4, 'shake': 2.1, 'pick': 2.8, 'still': 1.2}

    Args:
        predicted: the policy's actions (T, 24) (joints then walking; walking is ignored, it
            moves no keypoint relative to root_link) or its joints (T, 21), one per frame of
            ``reference``.
        reference: the teleoperated recording; its ``joints`` are the reference trajectory and
            its ground-truth ``segments`` the chunks (frames with ``start_s <= t < end_s``).
        kinematics: forward kinematics on the 21 joints; its keypoints and base frame are
            recorded in the conventions.
        behaviours: the classes to compute (e.g. :data:`PAPER_BEHAVIOURS`); default all.

    Segments shorter than two frames are skipped and listed in ``result.skipped``. Forward
    kinematics run once for the recording (both trajectories, only the frames in a chunk).
    """
    conv = _recorded_conventions(kinematics, conventions)
    q_pred = _predicted_joints(predicted, len(reference))
    try:
        wanted = None if behaviours is None else {behaviour(b).name for b in behaviours}
    except UnknownBehaviourError as exc:
        raise DTWError(str(exc)) from exc
    rec_id = reference.meta.id
    t = reference.timestamps
    spans: list[tuple[Segment, int, int]] = []
    skipped: list[SkippedChunk] = []
    for seg in reference.segments:
        if wanted is not None and seg.behaviour not in wanted:
            continue
        lo, hi = (int(x) for x in np.searchsorted(t, [seg.start_s, seg.end_s], side="left"))
        if hi - lo < MIN_CHUNK_FRAMES:
            skipped.append(
                SkippedChunk(
                    rec_id,
                    seg.behaviour,
                    seg.start_s,
                    seg.end_s,
                    hi - lo,
                    f"fewer than {MIN_CHUNK_FRAMES} frames",
                )
            )
            continue
        spans.append((seg, lo, hi))

    fk_seconds = dtw_seconds = 0.0
    chunks: list[ChunkDTW] = []
    if spans:
        mask = np.zeros(len(reference), dtype=bool)
        for _, lo, hi in spans:
            mask[lo:hi] = True
        where = np.flatnonzero(mask)
        row = np.full(len(reference), -1, dtype=np.int64)  # frame -> row of the FK output
        row[where] = np.arange(len(where))
        start = time.perf_counter()
        kp = kinematics.keypoints(np.concatenate([q_pred[where], reference.joints[where]]))
        fk_seconds = time.perf_counter() - start
        kp_pred, kp_ref = kp[: len(where)], kp[len(where) :]
        start = time.perf_counter()
        for seg, lo, hi in spans:
            rows = slice(row[lo], row[hi - 1] + 1)  # a chunk's frames are contiguous rows
            per_kp = keypoint_dtw(kp_pred[rows], kp_ref[rows], conv)
            chunks.append(
                ChunkDTW(
                    rec_id,
                    seg.behaviour,
                    float(seg.start_s),
                    float(seg.end_s),
                    hi - lo,
                    float(per_kp.mean()),
                    tuple(float(v) for v in per_kp),
                )
            )
        dtw_seconds = time.perf_counter() - start
    return DTWResult.from_chunks(chunks, conv.to_dict(), skipped, fk_seconds, dtw_seconds)


__all__ = [
    "PAPER_BEHAVIOURS",
    "NORMALISATIONS",
    "UNITS",
    "MIN_CHUNK_FRAMES",
    "DTWError",
    "DTWBackendError",
    "DTWConventions",
    "Alignment",
    "ChunkDTW",
    "SkippedChunk",
    "DTWResult",
    "implementation",
    "keypoint_dtw",
    "chunk_dtw",
    "alignment",
    "class_dtw",
    "combine",
]
