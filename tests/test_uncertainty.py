"""Where to look next: scores checked against scipy's entropy, rankings that find planted doubt."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import entropy

from neme.classifier.uncertainty import (
    UncertaintyError,
    frame_scores,
    rank_recordings,
    regions,
)
from neme.recording import Segment

T = np.arange(0.0, 60.0, 0.1)


def _sure(cls: int, n: int = len(T)) -> np.ndarray:
    p = np.full((n, 7), 0.005)
    p[:, cls] = 1 - 6 * 0.005
    return p


def test_frame_scores_are_normalised_entropy_and_one_minus_the_labels_probability():
    rng = np.random.default_rng(0)
    p = rng.dirichlet(np.ones(7) * 0.5, size=len(T))
    labels = [Segment(10.0, 20.0, "walk"), Segment(30.0, 31.0, "wave")]
    s = frame_scores(p, T, labels)
    assert s.uncertainty == pytest.approx(entropy(p, axis=1) / np.log(7))
    walk = (T >= 10.0) & (T < 20.0)
    assert s.disagreement[walk] == pytest.approx(1 - p[walk, 3])
    assert np.isnan(s.disagreement[T < 10.0]).all()
    assert s.attention[walk] == pytest.approx(s.disagreement[walk])
    assert s.attention[T < 10.0] == pytest.approx(s.uncertainty[T < 10.0])


def test_regions_find_the_planted_doubt_and_the_contradicted_label():
    p = _sure(2)  # NeME is sure of "pick" throughout...
    p[(T >= 40.0) & (T < 50.0)] = 1 / 7  # ...but for 40-50 s, where it has no idea
    labels = [Segment(10.0, 20.0, "pick"), Segment(20.0, 30.0, "still")]  # the second is wrong
    first, second = regions(T, p, labels, top=2)
    assert (first.start_s, first.end_s, first.why) == (40.0, 50.0, "unsure")
    assert (second.start_s, second.end_s, second.why) == (20.0, 30.0, "disagrees")
    (only,) = regions(T, p, labels, score="disagreement", top=1)
    assert (only.start_s, only.predicted) == (20.0, "pick")
    assert len(regions(T, p, labels, score="disagreement", top=None)) == 2  # labelled only
    assert max(r.end_s for r in regions(T, p, labels, window_s=7.0, top=None)) == pytest.approx(
        60.0
    )


def test_recordings_are_ranked_by_their_mean_score():
    unsure = np.full((len(T), 7), 1 / 7)
    items = [
        ("confident", T, _sure(0), [Segment(0.0, 60.0, "wave")]),
        ("contradicted", T, _sure(0), [Segment(0.0, 30.0, "shake")]),
        ("unknown", T, unsure, []),
    ]
    table = rank_recordings(items)
    assert list(table["recording"]) == ["unknown", "contradicted", "confident"]
    assert table.loc[1, "labelled"] == pytest.approx(0.5)
    assert (table.loc[1, "region_start_s"], table.loc[1, "region_end_s"]) == (0.0, 10.0)
    by_dis = rank_recordings(items, score="disagreement")
    assert list(by_dis["recording"]) == ["contradicted", "confident", "unknown"]
    assert np.isnan(by_dis.loc[2, "score"])  # nothing labelled: nothing to disagree with


def test_bad_input_is_refused_with_a_reason():
    with pytest.raises(UncertaintyError, match="do not fit 600 frames"):
        frame_scores(np.ones((5, 7)), T)
    with pytest.raises(UncertaintyError, match="unknown score 'doubt'"):
        regions(T, _sure(0), score="doubt")
    with pytest.raises(UncertaintyError, match="window_s must be > 0"):
        regions(T, _sure(0), window_s=0)
