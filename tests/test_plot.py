"""Recording plots: decimation keeps the envelope, every group and segment drawn."""

import numpy as np

from neme.plot import decimate_for_display, recording_figure
from neme.recording import Recording, Segment


def test_decimation_bounds_points_and_keeps_extremes():
    rng = np.random.default_rng(1)
    t = np.arange(108_000) / 10.0  # three hours at 10 Hz
    y = rng.normal(size=(len(t), 3))
    y[54_321, 1] = 50.0  # a single spike must survive
    td, yd = decimate_for_display(t, y, 2000)
    assert len(td) <= 2000 and np.all(np.diff(td) >= 0)
    assert yd[:, 1].max() == 50.0
    np.testing.assert_allclose(yd.min(axis=0), y.min(axis=0))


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
