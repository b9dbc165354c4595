"""Which image is shown when: a camera's frames matched to the log's frame times, with a report.

Example:
    >>> import numpy as np
    >>> from neme.camera.frames import match_frames
    >>> index = np.array([0, 1, 2, 4, 5, 6])               # the log lost frame 3's row
    >>> t = 100.0 + index / 30.0
    >>> table, report = match_frames(index, t, n_images=6, camera="realsense")  # one short
    >>> table.source_index.tolist()
    [0, 1, 2, 4, 5]
    >>> for line in report.problems(): print(line)
    frame 6 logged at 0.200 s: the video has 6 frames (0-5), no image for it; not shown
    1 image(s) no log row times: frame(s) 3; not shown
    the log skips 1 frame number(s): 3 (dropped frames)
    >>> int(table.frame_at(100.0 + 3.5 / 30.0))              # between frames 2 and 4: frame 2
    2

The robot logger logs, for every camera frame it writes, a row of ``camera::<name>::rgb``: the
frame's number in its video (``frame_index``) and the time it was taken. A frame is shown from
its time on, until the next frame's time: at a cursor ``t`` the frame shown is the one whose
time is the latest at or before ``t`` (:meth:`FrameTable.frame_at`).

Images and log rows are matched by frame number, never by position, so a dropped frame never
shifts the ones after it. The image of frame number ``k`` is ``img_<k>.png`` in a frame folder;
in a video it is the video's ``k``-th frame (mapping ``"index"``, the default: the logger
numbers the frames it writes to its video from 0, so a gap in the log's numbers is a row the
log lost, not a frame the video lacks). A video that holds only the logged frames, in order,
is read with mapping ``"rank"`` (the video's ``p``-th frame is the ``p``-th logged number);
when the counts fit that reading better, the report says so.

What does not match is reported with the frame numbers and never shown:

- logged frames with no image (``missing``), images no log row times (``untimed``);
- numbers the log skipped (``dropped``: a gap in ``frame_index``);
- images that cannot be read or decoded (``unreadable``);
- rows that repeat a number (``duplicates``: the first row's time is kept), rows whose time is
  not finite or not after the previous frame's (``out_of_order``);
- the timing: median period, the jitter (95th percentile of ``|period - median|``) and the
  gaps longer than 1.5 periods.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from neme.errors import NemeError

#: Times within this of the cursor count as at it: the page sends the cursor rounded to 0.1 ms.
CURSOR_TOLERANCE_S = 1e-4
MAPPINGS = ("index", "rank")
_LISTED = 12  # frame numbers spelled out in a problem before "and N more"


class CameraFramesError(NemeError, ValueError):
    """Frame times that cannot be matched at all (shapes, no frame left, unknown mapping)."""


@dataclass(frozen=True)
class FrameTable:
    """The frames of one camera stream in time order: frame ``k`` is shown from ``t_s[k]`` on.

    ``t_s`` are the log's clock (seconds, strictly increasing), ``source_index`` the log's
    ``frame_index`` of each frame.

    >>> table = FrameTable(np.array([1.0, 2.0, 3.0]), np.array([0, 1, 2]))
    >>> table.frame_at(np.array([0.5, 1.0, 2.99, 9.0])).tolist()
    [-1, 0, 1, 2]
    """

    t_s: np.ndarray
    source_index: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=np.float64)
        idx = np.asarray(self.source_index, dtype=np.int64)
        if t.ndim != 1 or idx.shape != t.shape:
            raise CameraFramesError(
                f"frame times {t.shape} and frame numbers {idx.shape} must be two equal 1-D arrays"
            )
        if len(t) and not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
            raise CameraFramesError("frame times must be finite and strictly increasing")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "source_index", idx)

    def __len__(self) -> int:
        return len(self.t_s)

    def frame_at(self, t):
        """The frame shown at time(s) ``t``: the latest at or before it (-1 before the first).

        A frame less than :data:`CURSOR_TOLERANCE_S` after ``t`` counts as at it.
        """
        k = np.searchsorted(self.t_s, np.asarray(t, dtype=np.float64) + CURSOR_TOLERANCE_S, "right")
        return k - 1

    @property
    def rate_hz(self) -> float | None:
        """The median frame rate (None with fewer than two frames)."""
        if len(self.t_s) < 2:
            return None
        return float(1.0 / np.median(np.diff(self.t_s)))


@dataclass(frozen=True)
class Timing:
    """How regular the frame times are (seconds)."""

    median_period_s: float | None
    jitter_p95_s: float | None
    max_gap_s: float | None
    long_gaps: int  # intervals longer than 1.5 median periods


@dataclass(frozen=True)
class FrameReport:
    """What matching a camera's images to the log found (module docstring); frame numbers are
    the log's ``frame_index``, times are seconds from ``t0``."""

    camera: str
    mapping: str
    mapping_reason: str
    rows_logged: int
    images: int
    frames_kept: int
    t0: float
    missing: list[int] = field(default_factory=list)
    missing_t: list[float] = field(default_factory=list)
    untimed: list[int] = field(default_factory=list)
    dropped: list[int] = field(default_factory=list)
    duplicates: list[int] = field(default_factory=list)
    out_of_order: list[int] = field(default_factory=list)
    unreadable: list[int] = field(default_factory=list)
    image_range: tuple[int, int] | None = None
    timing: Timing | None = None

    def to_dict(self) -> dict:
        d = asdict(self)
        d["image_range"] = list(self.image_range) if self.image_range else None
        return d

    @classmethod
    def from_dict(cls, d: dict) -> FrameReport:
        d = dict(d)
        d["timing"] = Timing(**d["timing"]) if d.get("timing") else None
        d["image_range"] = tuple(d["image_range"]) if d.get("image_range") else None
        return cls(**d)

    def problems(self) -> list[str]:
        """One line per problem found (empty when every logged frame has its image)."""
        out = []
        if self.missing:
            where = (
                f"the video has {self.images} frames"
                + (f" ({self.image_range[0]}-{self.image_range[1]})" if self.image_range else "")
                if self.mapping != "folder"
                else f"the folder has {self.images} images"
            )
            if len(self.missing) == 1:
                out.append(
                    f"frame {self.missing[0]} logged at {self.missing_t[0]:.3f} s: {where}, "
                    "no image for it; not shown"
                )
            else:
                out.append(
                    f"{len(self.missing)} logged frames have no image ({where}): "
                    f"{_spell(self.missing)}; not shown"
                )
        if self.untimed:
            out.append(
                f"{len(self.untimed)} image(s) no log row times: frame(s) {_spell(self.untimed)}; "
                "not shown"
            )
        if self.dropped:
            out.append(
                f"the log skips {len(self.dropped)} frame number(s): {_spell(self.dropped)} "
                "(dropped frames)"
            )
        if self.duplicates:
            out.append(
                f"{len(self.duplicates)} log row(s) repeat a frame number: "
                f"{_spell(self.duplicates)}; the first time of each is kept"
            )
        if self.out_of_order:
            out.append(
                f"{len(self.out_of_order)} frame(s) with a time that is not finite or not after "
                f"the frame before: {_spell(self.out_of_order)}; not shown"
            )
        if self.unreadable:
            out.append(
                f"{len(self.unreadable)} image(s) could not be read: frame(s) "
                f"{_spell(self.unreadable)}; not shown"
            )
        return out

    def summary(self) -> str:
        """One line: what was kept, the mapping and the timing."""
        line = f"{self.camera}: {self.frames_kept} of {self.rows_logged} logged frames shown"
        if self.timing and self.timing.median_period_s:
            tm = self.timing
            line += (
                f" at {1.0 / tm.median_period_s:.3g} Hz (jitter p95 {1e3 * tm.jitter_p95_s:.1f} ms, "
                f"longest gap {1e3 * tm.max_gap_s:.0f} ms)"
            )
        if self.mapping in ("index", "rank"):
            line += f"; video frames by {self.mapping}: {self.mapping_reason}"
        return line


def _spell(numbers: Sequence[int]) -> str:
    """``[3, 4, 5, 9]`` -> ``"3-5, 9"`` (runs joined), at most a dozen items then the count."""
    runs: list[str] = []
    nums = sorted(int(n) for n in numbers)
    i = 0
    while i < len(nums):
        j = i
        while j + 1 < len(nums) and nums[j + 1] == nums[j] + 1:
            j += 1
        runs.append(str(nums[i]) if i == j else f"{nums[i]}-{nums[j]}")
        i = j + 1
    if len(runs) > _LISTED:
        rest = len(runs) - _LISTED
        return ", ".join(runs[:_LISTED]) + f" and {rest} more run(s)"
    return ", ".join(runs)


def timing_of(t: np.ndarray) -> Timing:
    """The regularity of increasing times ``t`` (:class:`Timing`).

    >>> timing_of(np.array([0.0, 0.1, 0.2, 0.5])).long_gaps
    1
    """
    d = np.diff(np.asarray(t, dtype=np.float64))
    if not len(d):
        return Timing(None, None, None, 0)
    med = float(np.median(d))
    return Timing(
        median_period_s=med,
        jitter_p95_s=float(np.percentile(np.abs(d - med), 95)),
        max_gap_s=float(d.max()),
        long_gaps=int(np.count_nonzero(d > 1.5 * med)),
    )


def match_frames(
    log_index: np.ndarray,
    log_t: np.ndarray,
    *,
    n_images: int | None = None,
    image_numbers: np.ndarray | None = None,
    camera: str = "",
    mapping: str = "index",
) -> tuple[FrameTable, FrameReport]:
    """Match the log's rows (frame number, time) to the images: the table of what is shown, and
    the report of what is not (module docstring).

    Give ``n_images`` for a video (its frames in order) or ``image_numbers`` for a frame
    folder (the ``k`` of each ``img_<k>``). The table's ``source_index`` are frame numbers;
    for a video, :func:`video_positions` turns them into the video's frame positions.

    Raises:
        CameraFramesError: mismatched arrays, an unknown mapping, or no frame left to show.
    """
    idx = np.asarray(log_index)
    t = np.asarray(log_t, dtype=np.float64)
    if idx.ndim != 1 or idx.shape != t.shape:
        raise CameraFramesError(
            f"{camera or 'camera'}: frame numbers {idx.shape} and times {t.shape} must be two "
            "equal 1-D arrays"
        )
    if mapping not in MAPPINGS:
        raise CameraFramesError(f"mapping must be one of {', '.join(MAPPINGS)}, not {mapping!r}")
    if (n_images is None) == (image_numbers is None):
        raise CameraFramesError("give either n_images (a video) or image_numbers (a frame folder)")
    if not np.all(np.isfinite(idx.astype(np.float64))) or np.any(idx != np.round(idx)):
        bad = np.flatnonzero(~np.isfinite(idx.astype(np.float64)) | (idx != np.round(idx)))
        raise CameraFramesError(
            f"{camera or 'camera'}: frame numbers must be whole numbers; rows {_spell(bad)} are not"
        )
    idx = idx.astype(np.int64)
    t0 = float(t[np.isfinite(t)][0]) if np.any(np.isfinite(t)) else 0.0

    # rows repeating a number: the first row's time is kept
    _, first = np.unique(idx, return_index=True)
    first = np.sort(first)
    dup_rows = np.setdiff1d(np.arange(len(idx)), first)
    duplicates = sorted(set(idx[dup_rows].tolist()))
    numbers, times = idx[first], t[first]
    order = np.argsort(numbers, kind="stable")
    numbers, times = numbers[order], times[order]
    # gaps in the numbering
    dropped: list[int] = []
    if len(numbers):
        span = np.arange(numbers[0], numbers[-1] + 1)
        dropped = np.setdiff1d(span, numbers).tolist()

    # which number each image has
    if image_numbers is not None:
        have = np.unique(np.asarray(image_numbers, dtype=np.int64))
        used, reason = "folder", "frame folder: img_<k> is frame k"
        image_range = (int(have[0]), int(have[-1])) if len(have) else None
        n_img = len(have)
    else:
        n_img = int(n_images)
        used, reason = _choose_mapping(mapping, numbers, n_img)
        have = np.arange(n_img) if used == "index" else numbers[:n_img]
        image_range = (0, n_img - 1) if n_img else None
    has_image = np.isin(numbers, have)
    missing = numbers[~has_image]
    missing_t = ((times[~has_image]) - t0).tolist()
    untimed = np.setdiff1d(have, numbers).tolist()
    numbers, times = numbers[has_image], times[has_image]

    # times must be finite and increase with the frame number
    keep = np.isfinite(times)
    last = -np.inf
    for i in np.flatnonzero(keep):  # a running maximum: a late frame does not drop the next ones
        if times[i] <= last:
            keep[i] = False
        else:
            last = times[i]
    out_of_order = numbers[~keep].tolist()
    numbers, times = numbers[keep], times[keep]
    if not len(numbers):
        raise CameraFramesError(
            f"{camera or 'camera'}: no logged frame has an image ({len(idx)} rows logged, "
            f"{n_img} images): nothing to show"
        )
    table = FrameTable(times, numbers)
    report = FrameReport(
        camera=camera,
        mapping=used,
        mapping_reason=reason,
        rows_logged=int(len(idx)),
        images=n_img,
        frames_kept=len(table),
        t0=t0,
        missing=missing.tolist(),
        missing_t=[round(x, 6) for x in missing_t],
        untimed=untimed,
        dropped=dropped,
        duplicates=duplicates,
        out_of_order=out_of_order,
        image_range=image_range,
        timing=timing_of(times),
    )
    return table, report


def _choose_mapping(mapping: str, numbers: np.ndarray, n_images: int) -> tuple[str, str]:
    if mapping == "rank":
        return "rank", "the video holds only the logged frames, in order"
    reason = "the video's k-th frame is frame k (the logger's numbering)"
    contiguous = len(numbers) and numbers[0] == 0 and numbers[-1] == len(numbers) - 1
    if not contiguous and n_images == len(numbers):
        reason += (
            f"; the video's {n_images} frames are as many as the logged numbers, which have gaps: "
            "if it holds only the logged frames, import with the mapping 'rank' "
            "(neme import --camera-frames rank)"
        )
    return "index", reason


def video_positions(table: FrameTable, report: FrameReport, logged: np.ndarray) -> np.ndarray:
    """The position in the source video of each frame of ``table`` (mapping of ``report``;
    ``logged`` are the distinct logged numbers, sorted, as ``match_frames`` saw them).

    >>> t, r = match_frames(np.array([3, 5, 6]), np.array([1.0, 2.0, 3.0]), n_images=3,
    ...                     mapping="rank")
    >>> r.mapping, video_positions(t, r, np.array([3, 5, 6])).tolist()
    ('rank', [0, 1, 2])
    """
    if report.mapping == "rank":
        return np.searchsorted(np.asarray(logged, dtype=np.int64), table.source_index)
    return table.source_index.copy()
