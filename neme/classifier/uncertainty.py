"""Where to look next: recordings and regions ranked by NeME's doubt about them.

Example:
    >>> import numpy as np
    >>> from neme.recording import Segment
    >>> from neme.classifier.uncertainty import frame_scores, regions
    >>> t = np.arange(0, 30, 0.1)
    >>> p = np.full((300, 7), 0.01); p[:, 0] = 0.94         # sure it is a handwave...
    >>> p[150:200] = 1 / 7                                   # ...except from 15 s to 20 s
    >>> labels = [Segment(0.0, 10.0, "shake")]               # and the first 10 s say handshake
    >>> s = frame_scores(p, t, labels)
    >>> round(float(s.uncertainty[160]), 2), round(float(s.disagreement[5]), 2)
    (1.0, 0.99)
    >>> [(r.start_s, r.end_s, r.why) for r in regions(t, p, labels, window_s=5.0, top=3)]
    [(15.0, 20.0, 'unsure'), (0.0, 5.0, 'disagrees'), (5.0, 10.0, 'disagrees')]

**Scores per frame** (:func:`frame_scores`), each in [0, 1]:

- ``uncertainty``: the entropy of NeME's class probabilities over the log of the number of
  classes (0: one class certain; 1: all equally likely);
- ``disagreement``: where a label covers the frame, one minus the probability NeME gives the
  labelled class (0: NeME is sure of the label; 1: it excludes it); NaN where nothing is
  labelled;
- ``attention``: disagreement where labelled, uncertainty elsewhere: what an annotator's
  time is best spent on, whether to check a label or to make one.

**Regions** (:func:`regions`) are the recording cut into windows of ``window_s`` (the last one
shorter), scored by the mean of the chosen score over their frames, best first; ``why`` says
what dominates (``unsure``: NeME's own uncertainty, ``disagrees``: it disagrees with the
labels). **Recordings** (:func:`rank_recordings`) are ranked by the same mean over all their
frames, with their best region to jump to.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from neme.behaviours import BEHAVIOURS
from neme.errors import NemeError
from neme.recording import Segment, frame_labels

SCORES = ("attention", "uncertainty", "disagreement")
#: Default region length (s): a few behaviours' worth, one screen of the timeline.
WINDOW_S = 10.0


class UncertaintyError(NemeError, ValueError):
    """Scores asked of probabilities that do not fit the recording, or of an unknown score."""


@dataclass(frozen=True)
class FrameScores:
    """Per-frame scores of one recording (see the module docstring); arrays of shape (T,)."""

    uncertainty: np.ndarray
    disagreement: np.ndarray
    attention: np.ndarray
    labelled: np.ndarray

    def get(self, score: str) -> np.ndarray:
        if score not in SCORES:
            raise UncertaintyError(f"unknown score {score!r}; choose one of {', '.join(SCORES)}")
        return getattr(self, score)


def frame_scores(
    probabilities: np.ndarray, timestamps: np.ndarray, segments: Iterable[Segment] = ()
) -> FrameScores:
    """Uncertainty, disagreement with ``segments`` and attention for every frame."""
    p = np.asarray(probabilities, float)
    t = np.asarray(timestamps, float)
    if p.ndim != 2 or p.shape[0] != len(t) or p.shape[1] < 2:
        raise UncertaintyError(
            f"probabilities of shape {p.shape} do not fit {len(t)} frames of at least 2 classes"
        )
    p = np.clip(p, 0.0, None)
    p = p / np.maximum(p.sum(axis=1, keepdims=True), 1e-12)
    with np.errstate(divide="ignore", invalid="ignore"):
        entropy = -np.nansum(np.where(p > 0, p * np.log(p), 0.0), axis=1)
    uncertainty = np.clip(entropy / np.log(p.shape[1]), 0.0, 1.0)
    lab = frame_labels(t, segments)
    labelled = (lab >= 0) & (lab < p.shape[1])
    disagreement = np.full(len(t), np.nan)
    rows = np.flatnonzero(labelled)
    disagreement[rows] = 1.0 - p[rows, lab[rows]]
    attention = np.where(labelled, disagreement, uncertainty)
    return FrameScores(uncertainty, disagreement, attention, labelled)


@dataclass(frozen=True)
class Region:
    """A stretch of a recording worth a look: ``[start_s, end_s)`` on the recording's clock."""

    start_s: float
    end_s: float
    score: float
    uncertainty: float
    disagreement: float
    predicted: str
    why: str


def _nanmean(x: np.ndarray) -> float:
    return float(np.mean(x[~np.isnan(x)])) if np.any(~np.isnan(x)) else float("nan")


def regions(
    timestamps: np.ndarray,
    probabilities: np.ndarray,
    segments: Sequence[Segment] = (),
    *,
    score: str = "attention",
    window_s: float = WINDOW_S,
    top: int | None = 10,
) -> list[Region]:
    """The recording's windows of ``window_s``, best first by the mean ``score`` (module doc).

    Windows with no value of the score (``disagreement`` where nothing is labelled) are left
    out; ``top`` keeps the first ones (None: all).
    """
    if not window_s > 0:
        raise UncertaintyError(f"window_s must be > 0 s, got {window_s}")
    t = np.asarray(timestamps, float)
    sc = frame_scores(probabilities, t, segments)
    values = sc.get(score)
    if len(t) == 0:
        return []
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.1
    edges = np.arange(t[0], t[-1] + dt, window_s)
    which = np.clip(((t - t[0]) // window_s).astype(int), 0, len(edges) - 1)
    predicted = np.asarray(probabilities).argmax(axis=1)
    out = []
    for k in range(len(edges)):
        mask = which == k
        if not mask.any():
            continue
        mean = _nanmean(values[mask])
        if np.isnan(mean):
            continue
        unsure, dis = float(np.mean(sc.uncertainty[mask])), _nanmean(sc.disagreement[mask])
        counts = np.bincount(predicted[mask], minlength=len(BEHAVIOURS))
        labelled_share = float(np.mean(sc.labelled[mask]))
        why = "disagrees" if labelled_share >= 0.5 and not np.isnan(dis) else "unsure"
        if score in ("uncertainty", "disagreement"):
            why = "unsure" if score == "uncertainty" else "disagrees"
        end = min(edges[k] + window_s, t[-1] + dt)
        out.append(
            Region(
                round(float(edges[k]), 6),
                round(float(end), 6),
                mean,
                unsure,
                dis,
                BEHAVIOURS[int(counts.argmax())].name,
                why,
            )  # fmt: skip
        )
    out.sort(key=lambda r: (-r.score, r.start_s))
    return out if top is None else out[:top]


def rank_recordings(
    items: Iterable[tuple[str, np.ndarray, np.ndarray, Sequence[Segment]]],
    *,
    score: str = "attention",
    window_s: float = WINDOW_S,
) -> pd.DataFrame:
    """``(recording id, timestamps, probabilities, labels)`` ranked by their mean ``score``.

    Columns: ``recording``, ``score``, ``uncertainty``, ``disagreement`` (NaN with no labels),
    ``labelled`` (fraction of frames), ``region_start_s``, ``region_end_s`` (its best region,
    on the recording's clock); best first.
    """
    rows = []
    for rid, t, p, segs in items:
        sc = frame_scores(p, t, segs)
        best = regions(t, p, segs, score=score, window_s=window_s, top=1)
        rows.append(
            {
                "recording": rid,
                "score": _nanmean(sc.get(score)),
                "uncertainty": float(np.mean(sc.uncertainty)),
                "disagreement": _nanmean(sc.disagreement),
                "labelled": float(np.mean(sc.labelled)),
                "region_start_s": best[0].start_s if best else float("nan"),
                "region_end_s": best[0].end_s if best else float("nan"),
            }
        )
    frame = pd.DataFrame(rows, columns=["recording", "score", "uncertainty", "disagreement",
                                        "labelled", "region_start_s", "region_end_s"])  # fmt: skip
    return frame.sort_values(["score", "recording"], ascending=[False, True], na_position="last",
                             ignore_index=True)  # fmt: skip
