"""How well two annotators agree: frame-level Cohen's kappa and segment matching.

Example:
    >>> import numpy as np
    >>> from neme.recording import Segment
    >>> from neme.agreement import agreement
    >>> t = np.arange(0, 30, 0.1)
    >>> ana = [Segment(1.0, 5.0, "wave"), Segment(10.0, 20.0, "walk")]
    >>> bob = [Segment(1.5, 5.0, "wave"), Segment(12.5, 20.0, "walk"), Segment(25, 28, "still")]
    >>> a = agreement(ana, bob, t, onset_tolerance_s=1.0)
    >>> round(a.kappa, 2), a.matched, a.only_a, a.only_b
    (0.68, 1, 1, 2)
    >>> a.per_behaviour.loc["wave", ["kappa", "matched", "onset_error_s"]].round(2).tolist()
    [0.92, 1.0, 0.5]

**Frames.** Both annotations are turned into one class per frame of the recording
(:func:`neme.recording.frame_labels`; a frame no segment covers is "none"). The overall
kappa is Cohen's on those classes, "none" included; a behaviour's kappa is Cohen's on
"this behaviour or not", so it says how well the two agree on *that* behaviour alone. A
behaviour neither annotator used has no kappa (NaN): there is nothing to agree on.

**Segments.** Two segments match when they name the same behaviour and their onsets are at
most ``onset_tolerance_s`` apart (and, with ``offset_tolerance_s``, their offsets too). Each
segment matches at most one other; among the admissible pairings the one with the most pairs,
then the smallest total onset error, is taken (an optimal assignment,
:func:`scipy.optimize.linear_sum_assignment`), so the count does not depend on the order the
segments were drawn in. Segment F1 is ``2 * matched / (segments of a + segments of b)``:
symmetric, 1 when every segment of each has its partner.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import linear_sum_assignment

from neme.behaviours import BEHAVIOURS
from neme.errors import NemeError
from neme.recording import Segment, frame_labels

#: Default onset tolerance (s) of segment matching: about one handwave's rise.
ONSET_TOLERANCE_S = 1.0


class AgreementError(NemeError, ValueError):
    """Agreement asked of inputs that cannot give one (no frames, a negative tolerance)."""


def cohen_kappa(a: np.ndarray, b: np.ndarray) -> float:
    """Cohen's kappa of two equally long label arrays (any hashable values; NaN if undefined).

    >>> cohen_kappa(np.array([0, 0, 1, 1]), np.array([0, 1, 1, 1]))
    0.5

    Undefined (NaN) when chance agreement is 1, i.e. both use one and the same label only.
    """
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.ndim != 1:
        raise AgreementError(f"kappa needs two 1-D arrays of one length, got {a.shape}, {b.shape}")
    if len(a) == 0:
        raise AgreementError("kappa of no frames is undefined")
    _, codes = np.unique(np.concatenate([a, b]), return_inverse=True)
    k = int(codes.max()) + 1
    ca, cb = codes[: len(a)], codes[len(a) :]
    observed = float(np.mean(ca == cb))
    chance = float(np.dot(np.bincount(ca, minlength=k), np.bincount(cb, minlength=k))) / len(a) ** 2
    if chance >= 1.0 - 1e-12:
        return float("nan")
    return (observed - chance) / (1.0 - chance)


#: Landis and Koch's (1977) words for ranges of kappa, by lower bound.
KAPPA_BANDS = ((0.81, "almost perfect"), (0.61, "substantial"), (0.41, "moderate"),
               (0.21, "fair"), (0.0, "slight"), (-1.0, "poor"))  # fmt: skip


def kappa_band(kappa: float) -> str:
    """Landis and Koch's word for a kappa: ``kappa_band(0.7) == 'substantial'``."""
    if kappa is None or not np.isfinite(kappa):
        return "undefined"
    return next(word for low, word in KAPPA_BANDS if kappa >= low - 1e-12)


@dataclass(frozen=True)
class Match:
    """Segment ``a`` of the first annotation matched with segment ``b`` of the second."""

    a: int
    b: int
    onset_error_s: float
    offset_error_s: float


def match_segments(
    a: Sequence[Segment],
    b: Sequence[Segment],
    *,
    onset_tolerance_s: float = ONSET_TOLERANCE_S,
    offset_tolerance_s: float | None = None,
) -> list[Match]:
    """The optimal one-to-one matching of ``a``'s segments with ``b``'s (see the module doc).

    >>> [m.b for m in match_segments([Segment(0, 2, "wave")], [Segment(5, 6, "wave"),
    ...                                                       Segment(0.4, 2, "wave")])]
    [1]
    """
    if onset_tolerance_s < 0 or (offset_tolerance_s is not None and offset_tolerance_s < 0):
        raise AgreementError(
            f"tolerances must be >= 0 s, got onset {onset_tolerance_s}, offset {offset_tolerance_s}"
        )
    if not a or not b:
        return []
    on = np.abs(np.array([s.start_s for s in a])[:, None] - [s.start_s for s in b])
    off = np.abs(np.array([s.end_s for s in a])[:, None] - [s.end_s for s in b])
    same = np.array([s.behaviour for s in a])[:, None] == np.array([s.behaviour for s in b])
    ok = same & (on <= onset_tolerance_s + 1e-9)
    if offset_tolerance_s is not None:
        ok &= off <= offset_tolerance_s + 1e-9
    if not ok.any():
        return []
    # a pair is worth more than any sum of onset errors, so the count is maximised first
    big = 1.0 + float(on[ok].sum())
    cost = np.where(ok, on - big, 0.0)
    rows, cols = linear_sum_assignment(cost)
    keep = ok[rows, cols]
    return [
        Match(int(i), int(j), float(on[i, j]), float(off[i, j]))
        for i, j in zip(rows[keep], cols[keep])
    ]


@dataclass(frozen=True)
class Agreement:
    """Two annotations of one recording compared (see :func:`agreement`).

    ``per_behaviour`` is indexed by behaviour name, in vocabulary order, with columns
    ``label``, ``frames_a``, ``frames_b``, ``kappa``, ``segments_a``, ``segments_b``,
    ``matched``, ``segment_f1``, ``onset_error_s`` (mean over the matched pairs).
    """

    kappa: float
    frame_agreement: float
    matches: tuple[Match, ...]
    only_a: int
    only_b: int
    segment_f1: float
    per_behaviour: pd.DataFrame
    onset_tolerance_s: float
    frames: int

    @property
    def matched(self) -> int:
        return len(self.matches)


def _f1(matched: int, n_a: int, n_b: int) -> float:
    return 2.0 * matched / (n_a + n_b) if n_a + n_b else float("nan")


def agreement(
    a: Sequence[Segment],
    b: Sequence[Segment],
    timestamps: np.ndarray,
    *,
    onset_tolerance_s: float = ONSET_TOLERANCE_S,
    offset_tolerance_s: float | None = None,
) -> Agreement:
    """Frame-level kappa (overall and per behaviour) and segment matching of ``a`` and ``b``.

    ``timestamps`` are the recording's frames, on the same clock as the segments.
    """
    t = np.asarray(timestamps, float)
    if t.ndim != 1 or len(t) == 0:
        raise AgreementError("agreement needs the recording's frame timestamps; got none")
    la, lb = frame_labels(t, a), frame_labels(t, b)
    matches = match_segments(
        a, b, onset_tolerance_s=onset_tolerance_s, offset_tolerance_s=offset_tolerance_s
    )
    rows = []
    for beh in BEHAVIOURS:
        ma, mb = la == beh.id, lb == beh.id
        used = bool(ma.any() or mb.any())
        na = sum(s.behaviour == beh.name for s in a)
        nb = sum(s.behaviour == beh.name for s in b)
        mine = [m for m in matches if a[m.a].behaviour == beh.name]
        rows.append(
            {
                "behaviour": beh.name,
                "label": beh.label,
                "frames_a": int(ma.sum()),
                "frames_b": int(mb.sum()),
                "kappa": cohen_kappa(ma, mb) if used else float("nan"),
                "segments_a": na,
                "segments_b": nb,
                "matched": len(mine),
                "segment_f1": _f1(len(mine), na, nb),
                "onset_error_s": float(np.mean([m.onset_error_s for m in mine]))
                if mine
                else float("nan"),
            }
        )
    return Agreement(
        kappa=cohen_kappa(la, lb),
        frame_agreement=float(np.mean(la == lb)),
        matches=tuple(matches),
        only_a=len(a) - len(matches),
        only_b=len(b) - len(matches),
        segment_f1=_f1(len(matches), len(a), len(b)),
        per_behaviour=pd.DataFrame(rows).set_index("behaviour"),
        onset_tolerance_s=float(onset_tolerance_s),
        frames=len(t),
    )
