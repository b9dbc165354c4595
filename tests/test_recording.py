"""The core records: segments, per-frame labels, resampling, validation."""

import numpy as np
import pytest

from neme.behaviours import BEHAVIOURS, NAMES, UnknownBehaviourError, behaviour, by_hotkey
from neme.recording import (
    JOINT_NAMES,
    Recording,
    RecordingError,
    Segment,
    frame_labels,
    resample,
    segments_from_labels,
)


def _rec(n=1000, rate=100.0):
    t = 1_700_000_000.0 + np.arange(n) / rate
    joints = np.sin(np.outer(t - t[0], np.linspace(0.5, 2.0, 21)))
    walking = np.zeros((n, 3))
    walking[n // 2 :, 0] = 0.2  # a step in the command
    currents = np.cos(np.outer(t - t[0], np.linspace(0.1, 0.8, 8)))
    return Recording.from_arrays(t, joints=joints, walking=walking, currents=currents, id="r1")


def test_vocabulary_has_seven_behaviours_with_unique_hotkeys_and_colours():
    assert NAMES == ("wave", "shake", "pick", "walk", "pick_walk", "still", "pick_still")
    assert sorted(b.hotkey for b in BEHAVIOURS) == [str(i) for i in range(1, 8)]
    assert len({b.colour for b in BEHAVIOURS}) == 7
    assert by_hotkey("5").name == "pick_walk" and by_hotkey("9") is None
    with pytest.raises(UnknownBehaviourError, match="known behaviours: wave"):
        behaviour("dance")


def test_action_is_joints_then_walking():
    rec = _rec()
    assert rec.action.shape == (1000, 24)
    np.testing.assert_array_equal(rec.action[:, :21], rec.joints)
    np.testing.assert_array_equal(rec.action[:, 21:], rec.walking)
    assert rec.rate_hz == 100.0
    assert rec.features(["joints.neck_yaw", "walking_forward"]).shape == (1000, 2)
    with pytest.raises(RecordingError, match="no channel 'legs'"):
        rec.features(["legs.l_knee"])


def test_resample_to_10hz_interpolates_joints_and_holds_commands():
    rec = _rec()
    low = resample(rec, 10.0)
    assert low.rate_hz == 10.0 and len(low) == 100
    # joints are sines of time: interpolation on an exact sub-grid reproduces them
    expected = np.sin(np.outer(low.time, np.linspace(0.5, 2.0, 21)))
    np.testing.assert_allclose(low.joints, expected, atol=1e-12)
    # the walking command is held, never interpolated to an intermediate value
    assert set(np.unique(low.walking[:, 0])) <= {0.0, 0.2}
    assert low.walking[50, 0] == 0.2 and low.walking[49, 0] == 0.0


def test_resample_of_irregular_timestamps_lands_on_a_uniform_grid():
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.005, 0.015, 3000))
    joints = np.repeat((3.0 * t)[:, None], 21, axis=1)  # linear in time: interpolation is exact
    rec = Recording.from_arrays(
        t, joints=joints, walking=np.zeros((3000, 3)), currents=np.zeros((3000, 8))
    )
    low = resample(rec, 10.0)
    np.testing.assert_allclose(np.diff(low.timestamps), 0.1, atol=1e-9)
    np.testing.assert_allclose(low.joints[:, 0], 3.0 * low.timestamps, atol=1e-9)


def test_frame_labels_and_segments_round_trip():
    t = np.arange(100) / 10.0
    segs = [Segment(0.0, 2.0, "wave"), Segment(2.0, 5.0, "still"), Segment(7.0, 10.0, "pick")]
    lab = frame_labels(t, segs)
    assert lab[0] == 0 and lab[19] == 0 and lab[20] == 5 and lab[49] == 5
    assert np.all(lab[50:70] == -1) and lab[70] == 2
    back = segments_from_labels(t, lab)
    assert [(s.start_s, s.end_s, s.behaviour) for s in back] == [
        (0.0, 2.0, "wave"),
        (2.0, 5.0, "still"),
        (7.0, 10.0, "pick"),
    ]


@pytest.mark.parametrize(
    "bad, message",
    [
        (dict(start_s=2.0, end_s=1.0, behaviour="wave"), "ends"),
        (dict(start_s=0.0, end_s=1.0, behaviour="dance"), "unknown behaviour"),
        (dict(start_s=0.0, end_s=np.inf, behaviour="wave"), "non-finite"),
        (dict(start_s=0.0, end_s=1.0, behaviour="wave", source="robot"), "source"),
    ],
)
def test_bad_segments_are_refused_with_a_reason(bad, message):
    with pytest.raises(ValueError, match=message):
        Segment(**bad)


def test_inconsistent_recordings_are_refused_naming_the_problem():
    t = np.arange(10) / 10.0
    with pytest.raises(RecordingError, match="channel 'joints' has 9 samples for 10 timestamps"):
        Recording.from_arrays(
            t, joints=np.zeros((9, 21)), walking=np.zeros((10, 3)), currents=np.zeros((10, 8))
        )
    t_bad = t.copy()
    t_bad[5] = t_bad[4]
    with pytest.raises(RecordingError, match="frame 5"):
        Recording.from_arrays(
            t_bad, joints=np.zeros((10, 21)), walking=np.zeros((10, 3)), currents=np.zeros((10, 8))
        )
    with pytest.raises(RecordingError, match="20 column names|does not match"):
        Recording.from_arrays(
            t, joints=np.zeros((10, 20)), walking=np.zeros((10, 3)), currents=np.zeros((10, 8))
        )


def test_slice_clips_segments():
    rec = _rec(n=100, rate=10.0).with_segments([Segment(1_700_000_000.0, 1_700_000_005.0, "wave")])
    part = rec.slice(20, 80)
    assert len(part) == 60
    assert part.segments[0].start_s == pytest.approx(part.timestamps[0])
    assert part.segments[0].end_s == pytest.approx(1_700_000_005.0)
    assert JOINT_NAMES == part.channels["joints"].names


def test_channel_names_agree_with_the_robot_model():
    from neme.recording import CURRENT_NAMES
    from robot_model import ARM_TORQUE_JOINTS, CONTROLLED_JOINTS

    assert JOINT_NAMES == CONTROLLED_JOINTS  # NeME's joints channel is what the kinematics take
    assert CURRENT_NAMES == ARM_TORQUE_JOINTS
