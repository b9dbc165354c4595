"""Inter-annotator agreement, checked against scikit-learn's kappa and a brute-force matching."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.metrics import cohen_kappa_score

from neme.agreement import AgreementError, agreement, cohen_kappa, match_segments
from neme.behaviours import NAMES
from neme.recording import Segment, frame_labels

T = np.arange(0.0, 60.0, 0.1)


def _segments(rng: np.random.Generator, n: int) -> list[Segment]:
    """``n`` non-overlapping random segments within T."""
    cuts = np.sort(rng.choice(np.arange(1, 590), size=2 * n, replace=False)) / 10.0
    return [
        Segment(float(cuts[2 * i]), float(cuts[2 * i + 1]), str(rng.choice(NAMES[:3])))
        for i in range(n)
    ]


@pytest.mark.parametrize("seed", range(20))
def test_kappa_equals_scikit_learns_overall_and_per_behaviour(seed):
    rng = np.random.default_rng(seed)
    a, b = _segments(rng, int(rng.integers(1, 8))), _segments(rng, int(rng.integers(1, 8)))
    got = agreement(a, b, T)
    la, lb = frame_labels(T, a), frame_labels(T, b)
    assert got.kappa == pytest.approx(cohen_kappa_score(la, lb), abs=1e-12)
    for name, row in got.per_behaviour.iterrows():
        ma, mb = la == NAMES.index(name), lb == NAMES.index(name)
        if not (ma.any() or mb.any()):
            assert np.isnan(row.kappa)  # neither used it: nothing to agree on
        else:
            assert row.kappa == pytest.approx(cohen_kappa_score(ma, mb), abs=1e-12)
    assert got.frame_agreement == pytest.approx(np.mean(la == lb))


def test_identical_annotations_agree_perfectly_and_disjoint_ones_do_not():
    a = [Segment(1, 5, "wave"), Segment(10, 20, "walk")]
    same = agreement(a, list(a), T)
    assert same.kappa == 1.0 and same.segment_f1 == 1.0 and same.only_a == same.only_b == 0
    assert same.per_behaviour.loc["wave", "kappa"] == 1.0
    other = agreement(a, [Segment(30, 40, "shake")], T)
    assert other.matched == 0 and other.segment_f1 == 0.0 and other.kappa < 0.1


def test_onsets_further_apart_than_the_tolerance_do_not_match():
    a, b = [Segment(10.0, 20.0, "walk")], [Segment(11.5, 20.0, "walk")]
    assert agreement(a, b, T, onset_tolerance_s=1.0).matched == 0
    m = agreement(a, b, T, onset_tolerance_s=2.0)
    assert m.matched == 1 and m.per_behaviour.loc["walk", "onset_error_s"] == pytest.approx(1.5)
    # a different behaviour at the same time never matches, an offset tolerance is honoured
    assert agreement(a, [Segment(10.0, 20.0, "pick")], T).matched == 0
    assert match_segments(a, [Segment(10.2, 25.0, "walk")], offset_tolerance_s=1.0) == []


def _brute_force(a, b, tol):
    """The largest number of admissible one-to-one pairs, by trying every assignment."""
    best = 0
    for k in range(min(len(a), len(b)), 0, -1):
        for rows in itertools.combinations(range(len(a)), k):
            for cols in itertools.permutations(range(len(b)), k):
                if all(
                    a[i].behaviour == b[j].behaviour and abs(a[i].start_s - b[j].start_s) <= tol
                    for i, j in zip(rows, cols)
                ):
                    return k
    return best


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(0, 5), st.integers(0, 5), st.floats(0.0, 8.0))
def test_matching_is_maximal_one_to_one_and_symmetric(seed, na, nb, tol):
    rng = np.random.default_rng(seed)
    a, b = (_segments(rng, na) if na else []), (_segments(rng, nb) if nb else [])
    m = match_segments(a, b, onset_tolerance_s=tol)
    assert len({x.a for x in m}) == len({x.b for x in m}) == len(m)  # one-to-one
    assert all(a[x.a].behaviour == b[x.b].behaviour and x.onset_error_s <= tol + 1e-9 for x in m)
    assert len(m) == _brute_force(a, b, tol)
    assert len(match_segments(b, a, onset_tolerance_s=tol)) == len(m)


def test_bad_input_is_refused_with_a_reason():
    with pytest.raises(AgreementError, match="frame timestamps"):
        agreement([], [], np.array([]))
    with pytest.raises(AgreementError, match=">= 0 s"):
        match_segments([Segment(0, 1, "wave")], [], onset_tolerance_s=-1)
    with pytest.raises(AgreementError, match="one length"):
        cohen_kappa(np.zeros(3), np.zeros(4))
    assert np.isnan(cohen_kappa(np.zeros(5), np.zeros(5)))  # one label only: undefined
