"""Recording plots: decimation keeps the envelope, every group and segment drawn."""

import numpy as np

from neme.plot import minmax_indices, recording_figure
from neme.recording import Recording, Segment


def test_decimation_bounds_points_and_keeps_extremes():
    rng = np.random.default_rng(1)
    y = rng.normal(size=(108_000, 3))  # three hours at 10 Hz
    y[54_321, 1] = 50.0  # a single spike must survive
    idx = minmax_indices(y, 2000)
    assert idx.shape[0] <= 2000 and np.all(np.diff(idx, axis=0) >= 0)
    assert idx[0].tolist() == [0, 0, 0] and idx[-1].tolist() == [len(y) - 1] * 3
    kept = np.take_along_axis(y, idx, axis=0)
    assert kept[:, 1].max() == 50.0
    np.testing.assert_allclose(kept.min(axis=0), y.min(axis=0))
    np.testing.assert_allclose(kept.max(axis=0), y.max(axis=0))


def test_decimated_columns_keep_each_value_at_its_own_time():
    # columns whose extremes fall at different times: each keeps its own samples, and where
    # each column peaks is where it is drawn
    t = np.arange(20_000) / 10.0
    y = np.stack([np.sin(t), np.sin(t + 1.0), np.cos(3.0 * t)], axis=1)
    idx = minmax_indices(y, 600)
    for k in range(3):
        assert y[idx[:, k], k].max() == y[:, k].max()
        assert t[idx[np.argmax(y[idx[:, k], k]), k]] == t[np.argmax(y[:, k])]
    assert not np.array_equal(idx[:, 0], idx[:, 2])  # not one column's times for all


def test_figure_lines_are_samples_of_their_own_joint():
    n = 30_000
    t = np.arange(n) / 10.0
    joints = np.stack([np.sin(t / (k + 1.0) + k) for k in range(21)], axis=1)
    rec = Recording.from_arrays(
        t, joints=joints, walking=np.zeros((n, 3)), currents=np.zeros((n, 8))
    )
    fig = recording_figure(rec, max_points=500)
    for trace in fig.data:
        if trace.legendgroup != "joints":
            continue
        rows = np.rint(np.asarray(trace.x) * 10.0).astype(int)
        column = rec.channels["joints"].column(trace.name)
        assert len(rows) <= 500
        np.testing.assert_array_equal(np.asarray(trace.y), column[rows])


def test_figure_has_a_row_per_group_and_a_band_per_segment():
    t = np.arange(600) / 10.0
    rec = Recording.from_arrays(
        t,
        joints=np.zeros((600, 21)),
        walking=np.zeros((600, 3)),
        currents=np.zeros((600, 8)),
        segments=[Segment(0, 10, "wave"), Segment(10, 30, "still"), Segment(30, 60, "wave")],
    )
    fig = recording_figure(rec)
    assert len(fig.layout.shapes) == 3
    titles = [a.text for a in fig.layout.annotations]
    assert titles[:6] == [
        "Neck / head (rad)",
        "Torso (rad)",
        "Left arm (rad)",
        "Right arm (rad)",
        "Walking command",
        "Motor currents (A)",
    ]
    legend = [tr.name for tr in fig.data if tr.legendgroup == "behaviours"]
    assert legend == ["Handwave", "Standstill"]  # one legend entry per behaviour
