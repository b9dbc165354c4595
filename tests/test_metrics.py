"""Metrics against scikit-learn (when installed) and hand-computed cases."""

from __future__ import annotations

import numpy as np
import pytest

from neme.classifier.metrics import (
    MetricsError,
    accuracy,
    classification_report,
    confusion_matrix,
    format_report,
    macro_f1,
    per_class_f1,
    per_class_recall,
)


def test_hand_computed_case():
    t, p = [0, 0, 1, 2], [0, 1, 1, 2]
    # class 0: TP1 FN1 -> 2/3; class 1: TP1 FP1 -> 2/3; class 2: 1; class 3 absent
    f1 = per_class_f1(t, p, 4)
    np.testing.assert_allclose(f1[:3], [2 / 3, 2 / 3, 1.0])
    assert np.isnan(f1[3])
    assert macro_f1(t, p, 4) == pytest.approx((2 / 3 + 2 / 3 + 1) / 3)
    assert accuracy(t, p) == 0.75
    assert confusion_matrix(t, p, 3).tolist() == [[1, 1, 0], [0, 1, 0], [0, 0, 1]]


def test_predicted_but_never_true_counts_as_zero():
    # class 2 only predicted: F1 0 and it is in the macro average (sklearn's labels=None)
    assert macro_f1([0, 0, 1], [0, 2, 1], 3) == pytest.approx((2 / 3 + 1 + 0) / 3)


@pytest.mark.parametrize("seed", range(5))
def test_against_sklearn(seed):
    sk = pytest.importorskip("sklearn.metrics")
    rng = np.random.default_rng(seed)
    t = rng.integers(0, 6, 300)
    p = np.where(rng.random(300) < 0.6, t, rng.integers(0, 7, 300))  # class 6 only predicted
    t[t == 4] = 5  # class 4 only predicted
    assert accuracy(t, p) == pytest.approx(sk.accuracy_score(t, p))
    assert macro_f1(t, p, 7) == pytest.approx(sk.f1_score(t, p, average="macro"))
    labels = np.unique(np.r_[t, p])
    np.testing.assert_allclose(
        per_class_f1(t, p, 7)[labels], sk.f1_score(t, p, average=None, labels=labels)
    )
    np.testing.assert_array_equal(
        confusion_matrix(t, p, 7), sk.confusion_matrix(t, p, labels=range(7))
    )
    true_labels = np.unique(t)
    np.testing.assert_allclose(
        per_class_recall(t, p, 7)[true_labels],
        sk.recall_score(t, p, average=None, labels=true_labels),
    )
    assert np.isnan(per_class_recall(t, p, 7)[4])  # class 4 has no true item


def test_report_is_json_ready_and_readable():
    import json

    r = classification_report([0, 1, 1], [0, 1, 0], ["a", "b", "c"])
    json.dumps(r, allow_nan=False)
    assert r["per_class_f1"]["c"] is None and r["support"] == {"a": 1, "b": 2, "c": 0}
    text = format_report(r)
    assert "accuracy 0.667" in text and "confusion" in text


def test_bad_inputs():
    with pytest.raises(MetricsError, match="unlabelled"):
        confusion_matrix([0, -1], [0, 0], 2)
    with pytest.raises(MetricsError, match="y_pred has"):
        accuracy([0, 1], [0])
