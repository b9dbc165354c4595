"""The Annotate tab's "Where to look next": recordings and regions NeME is least sure about.

Example:
    >>> from app.catalog import DataRoot
    >>> from app.look_next import recordings_table, regions_table
    >>> data = DataRoot("data/demo")                                       # doctest: +SKIP
    >>> recordings_table(data, "neme_lstm").head(3)                        # doctest: +SKIP
    >>> regions_table(data, session, "neme_lstm")                          # doctest: +SKIP

Both rank with :mod:`neme.classifier.uncertainty` on NeME's per-frame probabilities
(:meth:`app.catalog.DataRoot.predictions`, cached, or a predictions file beside the
recording), against the labels as saved (recordings) or as shown in the tab (regions, so a
blind pass is ranked against its own labels). Times are seconds from the recording's first
frame, as on the timeline.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd

from app.annotate import AnnotationSession
from app.catalog import DataRoot
from neme.behaviours import behaviour
from neme.classifier.uncertainty import WINDOW_S, Region, rank_recordings, regions

SCORE_CHOICES = (
    ("where NeME doubts (labels or its own)", "attention"),
    ("NeME unsure", "uncertainty"),
    ("NeME disagrees with the labels", "disagreement"),
)
_WHY = {"unsure": "NeME unsure", "disagrees": "disagrees with the labels"}
REGION_COLUMNS = ["#", "start (s)", "end (s)", "score", "why", "NeME says"]
RECORDING_COLUMNS = ["recording", "score", "NeME unsure", "disagrees", "labelled", "look at (s)"]


def _pct(v: float) -> str:
    return "—" if v is None or np.isnan(v) else f"{v:.0%}"


def recordings_table(
    data: DataRoot,
    checkpoint: str,
    score: str = "attention",
    progress: Callable[[float, str], None] | None = None,
) -> pd.DataFrame:
    """Every recording of ``data`` ranked by NeME's mean ``score`` on it, best first."""
    items = []
    ids = [e.id for e in data.recordings() if e.duration_s is not None]  # readable ones
    for k, rid in enumerate(ids):
        if progress is not None:
            progress(k / max(len(ids), 1), f"NeME on {rid}")
        preds = data.predictions(rid, checkpoint)
        items.append(
            (rid, preds.timestamps, preds.probabilities, data.label_store(rid).load().segments)
        )
    table = rank_recordings(items, score=score)
    t0 = {rid: float(t[0]) for rid, t, _, _ in items}
    return pd.DataFrame(
        [
            [r.recording, _pct(r.score), _pct(r.uncertainty), _pct(r.disagreement),
             _pct(r.labelled),
             "—" if np.isnan(r.region_start_s) else
             f"{r.region_start_s - t0[r.recording]:.0f}-{r.region_end_s - t0[r.recording]:.0f}"]
            for r in table.itertuples()
        ],
        columns=RECORDING_COLUMNS,
    )  # fmt: skip


def session_regions(
    data: DataRoot, session: AnnotationSession, checkpoint: str, score: str = "attention"
) -> list[Region]:
    """The open recording's regions, best first, against the labels the tab shows."""
    preds = data.predictions(session.recording_id, checkpoint)
    return regions(preds.timestamps, preds.probabilities, session.segments, score=score,
                   window_s=WINDOW_S, top=10)  # fmt: skip


def regions_table(found: list[Region], t0: float) -> pd.DataFrame:
    """The regions as the page lists them (numbered from 1, seconds from the first frame)."""
    return pd.DataFrame(
        [
            [k + 1, round(r.start_s - t0, 1), round(r.end_s - t0, 1), _pct(r.score),
             _WHY[r.why], behaviour(r.predicted).label]
            for k, r in enumerate(found)
        ],
        columns=REGION_COLUMNS,
    )  # fmt: skip
