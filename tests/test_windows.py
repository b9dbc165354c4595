"""Windows: the last-frame label rule, boundary modes, counts, no window across recordings."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from neme.classifier.windows import (
    LABEL_RULE,
    Normalizer,
    Series,
    WindowError,
    WindowSet,
    add_noise,
    window_ends,
)

LABELS = np.array([0, 0, 0, -1, 0, 1, 1, 1])


def test_label_is_the_last_frame_and_unlabelled_ends_are_dropped():
    assert LABEL_RULE == "last_frame"
    ends = window_ends(LABELS, 3, 1, "keep")
    assert ends.tolist() == [2, 4, 5, 6, 7]  # end 3 is unlabelled
    ws = WindowSet.from_series([Series(np.zeros((8, 2)), LABELS)], 3)
    assert ws.labels.tolist() == [0, 0, 1, 1, 1]  # labels[end]


def test_boundary_modes():
    # end 4 = [0, -1, 0]: no other behaviour (kept by drop), not pure; ends 5, 6 cross 0 -> 1
    assert window_ends(LABELS, 3, 1, "drop").tolist() == [2, 4, 7]
    assert window_ends(LABELS, 3, 1, "pure").tolist() == [2, 7]
    with pytest.raises(WindowError, match="boundary"):
        window_ends(LABELS, 3, 1, "cross")


@pytest.mark.parametrize("length,stride", [(1, 1), (3, 2), (5, 3), (8, 1), (9, 1)])
def test_counts_with_stride(length, stride):
    labels = np.zeros(8, dtype=int)
    ends = window_ends(labels, length, stride)
    expected = 0 if length > 8 else (8 - length) // stride + 1
    assert len(ends) == expected
    if expected:
        assert ends[0] == length - 1 and np.all(np.diff(ends) == stride)


def test_no_window_spans_two_recordings_and_batches_are_the_frames():
    # feature 0 = recording index, feature 1 = frame index inside it
    series = [
        Series(
            np.stack([np.full(n, i), np.arange(n)], 1).astype(float), np.zeros(n, int), id=f"r{i}"
        )
        for i, n in enumerate((5, 2, 4))
    ]
    ws = WindowSet.from_series(series, 3, 1)
    assert len(ws) == 3 + 0 + 2  # the 2-frame recording has none
    x = ws.batch(np.arange(len(ws)))
    assert x.shape == (5, 3, 2)
    assert np.all(x[:, :, 0] == x[:, :1, 0])  # one recording per window
    assert np.all(np.diff(x[:, :, 1], axis=1) == 1)  # consecutive frames
    np.testing.assert_array_equal(ws.windows(), x)
    assert ws.series.tolist() == [0, 0, 0, 2, 2]


def test_covered_frames_counts_each_frame_once():
    ws = WindowSet.from_series([Series(np.arange(10.0)[:, None], np.r_[[-1] * 6, [0] * 4])], 3)
    # ends 6..9 cover frames 4..9
    assert ws.covered_frames()[:, 0].tolist() == [4, 5, 6, 7, 8, 9]


def test_normaliser_floors_constant_features():
    frames = np.stack([np.arange(10.0), np.full(10, 3.0)], 1)
    norm = Normalizer.fit(frames)
    z = norm(frames)
    assert norm.std[1] == pytest.approx(1e-3)
    assert np.allclose(z[:, 1], 0) and abs(z[:, 0].mean()) < 1e-6
    assert Normalizer.from_dict(norm.to_dict()).std.tolist() == norm.std.tolist()


def test_noise_is_fresh_and_zero_sigma_is_identity():
    x = torch.zeros(4, 3, 2)
    assert add_noise(x, 0.0) is x
    g = torch.Generator().manual_seed(0)
    a, b = add_noise(x, 0.1, g), add_noise(x, 0.1, g)
    assert not torch.equal(a, b) and 0.05 < float(a.std()) < 0.2
    assert torch.equal(x, torch.zeros(4, 3, 2))  # the input is untouched
