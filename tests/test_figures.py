"""Evaluation figures draw exactly what they are given: bar heights, warping paths, peaks."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from neme.behaviours import BEHAVIOURS, NAMES
from neme.classifier.predict import Predictions
from neme.evaluation.dtw import DTWConventions, alignment
from neme.evaluation.figures import (
    MF1_CLASSES,
    FigureError,
    dtw_alignment_figure,
    mf1_bars,
    minmax_indices,
    model_selection_figure,
    policy_comparison_table,
    probabilities_figure,
)
from neme.evaluation.scoring import AVERAGE, PolicyScores
from neme.recording import Segment

T0 = 1_767_225_600.0


def test_mf1_bars_heights_and_labels_are_the_scores():
    a = pd.Series(
        {"wave": 71.25, "shake": 64.5, "pick": 80.0, "still": 90.0, AVERAGE: 76.4375, "walk": 12.0}
    )
    b = {"wave": 60.0, "shake": None, "pick": 75.5, "still": 88.0, AVERAGE: 74.5}
    frame = pd.DataFrame(
        {"mF1": [50.0, 40.0, 30.0, 20.0, 35.0], "mA": [1.0] * 5},
        index=["wave", "shake", "pick", "still", AVERAGE],
    )
    fig = mf1_bars({"xbg epoch_08": a, "xbg_rgb epoch_05": b, "act last": frame})
    assert [t.name for t in fig.data] == ["xbg epoch_08", "xbg_rgb epoch_05", "act last"]
    assert fig.layout.barmode == "group"
    for trace in fig.data:
        assert list(trace.x) == [
            "Handwave",
            "Handshake",
            "Payload reception",
            "Standstill",
            "Average",
        ]
    assert list(fig.data[0].y) == [a[c] for c in MF1_CLASSES]
    assert list(fig.data[0].text) == ["71.2", "64.5", "80.0", "90.0", "76.4"]
    y1 = np.array(fig.data[1].y, dtype=float)
    assert np.isnan(y1[1]) and fig.data[1].text[1] == "–"  # no value: no bar, a dash
    assert list(y1[[0, 2, 3, 4]]) == [60.0, 75.5, 88.0, 74.5]
    assert list(fig.data[2].y) == [50.0, 40.0, 30.0, 20.0, 35.0]  # a frame: its mF1 column
    ma = mf1_bars({"act": frame}, ["wave", "shake"], measure="mA")
    assert list(ma.data[0].y) == [1.0, 1.0] and ma.layout.yaxis.title.text == "mA (%)"
    with pytest.raises(FigureError):
        mf1_bars({})


def _trajectory(n: int, phase: float) -> np.ndarray:
    s = np.arange(n) / 6.0 + phase
    return 0.1 * np.stack([np.sin(s), np.cos(s), np.sin(2 * s)], axis=1)


def test_alignment_figure_draws_the_cost_matrix_and_the_path():
    pred, ref = _trajectory(37, 0.3), _trajectory(29, 0.0)
    al = alignment(pred, ref)
    fig = dtw_alignment_figure(al, pred, ref, title="xbg epoch_08", keypoint_name="l_hand_palm")
    heat, path = fig.data[0], fig.data[1]
    assert heat.type == "heatmap" and np.asarray(heat.z).shape == (37, 29)
    np.testing.assert_allclose(np.asarray(heat.z, dtype=float), al.accumulated)
    assert list(zip(path.y, path.x)) == list(al.path)  # (pred frame, ref frame)
    assert f"DTW {al.normalised:.3g} cm" in fig.layout.title.text
    assert "l_hand_palm" in fig.layout.title.text and "xbg epoch_08" in fig.layout.title.text
    curves = {(t.name, t.yaxis): t for t in fig.data if t.name in ("predicted", "teleoperated")}
    for c, axis in enumerate(("y2", "y3", "y4")):
        np.testing.assert_allclose(curves[("predicted", axis)].y, pred[:, c] * 100)  # cm
        np.testing.assert_allclose(curves[("teleoperated", axis)].y, ref[:, c] * 100)
    with pytest.raises(FigureError, match="37, 3"):
        dtw_alignment_figure(al, pred[:-1], ref)


def test_alignment_figure_blanks_cells_outside_the_band_and_thins_large_matrices():
    pred, ref = _trajectory(40, 0.2), _trajectory(40, 0.0)
    al = alignment(pred, ref, DTWConventions(band=3))
    z = np.asarray(dtw_alignment_figure(al, pred, ref).data[0].z, dtype=float)
    assert np.isnan(z[0, 10]) and np.isfinite(z[5, 5])  # inf outside the band: blank
    big_pred, big_ref = _trajectory(600, 0.2), _trajectory(500, 0.0)
    big = alignment(big_pred, big_ref)
    fig = dtw_alignment_figure(big, big_pred, big_ref, max_cells=10_000)
    heat = fig.data[0]
    assert np.asarray(heat.z).size <= 4 * 10_000 and heat.x[-1] < 500 and heat.y[-1] < 600
    assert len(fig.data[1].x) == len(big.path)  # the path stays whole


def test_minmax_indices_keep_every_extreme_in_time_order():
    rng = np.random.default_rng(0)
    y = rng.random((10_001, 3))
    idx = minmax_indices(y, 500)
    assert idx.shape[0] <= 500 and idx.shape[1] == 3
    assert np.all(np.diff(idx, axis=0) >= 0)
    for k in range(3):
        assert y[idx[:, k], k].max() == y[:, k].max() and y[idx[:, k], k].min() == y[:, k].min()
    assert np.array_equal(minmax_indices(y[:50], 500)[:, 2], np.arange(50))


def test_probabilities_figure_decimates_long_recordings_and_keeps_the_peaks():
    n, classes = 108_000, len(NAMES)
    rng = np.random.default_rng(1)
    p = rng.dirichlet(np.ones(classes), size=n).astype(np.float32) * 0.5
    spikes = rng.choice(n, classes, replace=False)
    p[spikes, np.arange(classes)] = 0.999  # one narrow peak per class
    t = T0 + np.arange(n) / 10.0
    segs = [
        Segment(T0 + 10.0, T0 + 20.5, "wave"),
        Segment(T0 + 30.0, T0 + 31.0, "wave"),
        Segment(T0 + 20.5, T0 + 25.0, "still"),
    ]
    preds = Predictions(t, p, NAMES, {"name": "lstm_L32"}, "s01_session1")
    fig = probabilities_figure(preds, {"ground truth": segs, "NeME": segs[:1]}, max_points=4000)
    lines = [tr for tr in fig.data if tr.type == "scattergl"]
    assert [tr.name for tr in lines] == [b.label for b in BEHAVIOURS]
    assert [tr.line.color for tr in lines] == [b.colour for b in BEHAVIOURS]
    for k, tr in enumerate(lines):
        x, y = np.asarray(tr.x), np.asarray(tr.y)
        assert len(x) <= 4000
        assert y.max() == pytest.approx(0.999) and np.isclose(x[y.argmax()], spikes[k] / 10.0)
        assert np.all(np.diff(x) >= 0) and x[0] == 0.0 and x[-1] == pytest.approx((n - 1) / 10.0)
    lanes = [tr for tr in fig.data if tr.type == "scatter"]
    wave = next(tr for tr in lanes if tr.name == "ground truth: Handwave")
    xs = np.asarray(wave.x, dtype=float)
    np.testing.assert_allclose(xs[~np.isnan(xs)].reshape(2, 5)[:, :2], [[10.0, 20.5], [30.0, 31.0]])
    assert list(fig.layout.yaxis2.ticktext) == ["ground truth", "NeME"]
    short = probabilities_figure(Predictions(t[:100], p[:100], NAMES))  # no lanes
    assert len(short.data) == classes and list(short.data[0].y) == list(p[:100, 0])


def _scores() -> PolicyScores:
    rows = [
        {
            "checkpoint": f"epoch_{e:02d}",
            "epoch": e,
            "behaviour": AVERAGE,
            "mA": 50.0 + e,
            "mF1": 40.0 + e,
            "dtw": 3.0 - 0.1 * e,
            "windows": 10,
            "chunks": 4,
            "val_loss": 1.0 / e,
        }
        for e in (1, 2, 3)
    ]
    return PolicyScores("xbg", pd.DataFrame(rows))


def test_model_selection_figure_marks_the_compared_checkpoints():
    fig = model_selection_figure(_scores(), None, ["epoch_02", "epoch_03", "epoch_02"])
    assert [s.x0 for s in fig.layout.shapes] == [2.0, 3.0]
    assert [a.text for a in fig.layout.annotations] == ["epoch_02", "epoch_03"]
    mf1 = next(t for t in fig.data if t.name == "mF1 (%)")
    assert list(mf1.y) == [41.0, 42.0, 43.0]
    with pytest.raises(FigureError, match="epoch_01, epoch_02, epoch_03"):
        model_selection_figure(_scores(), None, ["epoch_09"])


def test_policy_comparison_table_is_a_scoped_fragment_with_the_values():
    cols = pd.MultiIndex.from_tuples(
        [("Handwave", "mA"), ("Handwave", "mF1"), ("Handwave", "D"), ("Handwave", "S")],
        names=["class", "measure"],
    )
    index = pd.MultiIndex.from_tuples([("xbg", "epoch_03"), ("xbg", "epoch_12")])
    t2 = pd.DataFrame(
        [[60.04, 70.15, 2.345, np.nan], [61.0, 72.0, 2.0, 55.0]], index=index, columns=cols
    )
    html = policy_comparison_table(t2, ["xbg: no trial log"])
    assert html.startswith('<div class="neme-table2">') and "<!doctype" not in html.lower()
    assert "<td>60.0</td><td>70.2</td><td>2.35</td><td>–</td>" in html
    assert "<td>epoch_12</td><td>61.0</td><td>72.0</td><td>2.00</td><td>55.0</td>" in html
    assert '<th colspan="4">Handwave</th>' in html and "<p>xbg: no trial log</p>" in html
    style = html[html.index("<style>") + 7 : html.index("</style>")]
    assert all(rule.startswith(".neme-table2") for rule in style.split("}") if rule)
