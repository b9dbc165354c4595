"""neme.evaluation.dtw: agreement with tslearn, known cases, per-class DTW on the robot, alignments."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from tslearn.metrics import dtw_path_from_metric

from neme.evaluation.dtw import (
    PAPER_BEHAVIOURS,
    DTWBackendError,
    DTWConventions,
    DTWError,
    alignment,
    chunk_dtw,
    class_dtw,
    combine,
    keypoint_dtw,
)
from neme.recording import JOINT_NAMES, Recording, Segment
from robot_model import Kinematics, load_ergocub

RAW_M = DTWConventions(
    unit="m", normalisation="none"
)  # plain sums in metres, as tslearn gives them
RATE = 10.0
T_REC = 300
SEGMENTS = (  # frames at 10 Hz: 50, 40, 50, 40, 60, 40 and a single frame (t = 28.0 s)
    Segment(0.0, 5.0, "wave"),
    Segment(5.0, 9.0, "shake"),
    Segment(9.0, 14.0, "wave"),
    Segment(14.0, 18.0, "still"),
    Segment(18.0, 24.0, "pick"),
    Segment(24.0, 28.0, "walk"),
    Segment(28.0, 28.05, "shake"),
)
LEFT_ARM = [JOINT_NAMES.index(n) for n in JOINT_NAMES if n.startswith("l_")]


def walk(rng: np.random.Generator, frames: int, keypoints: int, step: float = 0.01) -> np.ndarray:
    return rng.normal(scale=step, size=(frames, keypoints, 3)).cumsum(axis=0)


def tslearn(a: np.ndarray, b: np.ndarray, band: int | None = None) -> tuple[list, float]:
    return dtw_path_from_metric(a, b, metric="euclidean", sakoe_chiba_radius=band)


# ------------------------------------------------------------------------- agreement with tslearn


@pytest.mark.parametrize(
    "frames, ref_frames, band",
    [
        (30, 30, None),
        (25, 47, None),
        (47, 25, None),
        (40, 40, 0),
        (40, 40, 5),
        (33, 50, 4),
        (50, 33, 2),
        (1, 12, None),
        (12, 1, None),
        (1, 1, None),
    ],
)
def test_per_keypoint_cost_agrees_with_tslearn_on_random_walks(frames, ref_frames, band):
    rng = np.random.default_rng(frames * 100 + ref_frames)
    pred, ref = walk(rng, frames, 4), walk(rng, ref_frames, 4)
    got = keypoint_dtw(pred, ref, DTWConventions(band=band, unit="m", normalisation="none"))
    want = [tslearn(pred[:, k], ref[:, k], band)[1] for k in range(4)]
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=0)


@pytest.mark.parametrize("band", [None, 3])
def test_cost_agrees_with_tslearn_on_warped_noisy_copies(band):
    """Equal lengths, close trajectories: the case the C code prunes with the diagonal bound."""
    rng = np.random.default_rng(5)
    ref = walk(rng, 80, 21)
    warp = np.clip(np.arange(80) + np.round(3 * np.sin(np.arange(80) / 9)).astype(int), 0, 79)
    pred = ref[warp] + rng.normal(scale=0.002, size=ref.shape)
    got = keypoint_dtw(pred, ref, DTWConventions(band=band, unit="m", normalisation="none"))
    want = [tslearn(pred[:, k], ref[:, k], band)[1] for k in range(21)]
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=0)


def test_normalisations_divide_by_reference_frames_or_by_the_optimal_path_length():
    rng = np.random.default_rng(1)
    pred, ref = walk(rng, 31, 3), walk(rng, 44, 3)
    paths = [tslearn(pred[:, k], ref[:, k]) for k in range(3)]
    raw = np.array([c for _, c in paths])
    per_frame = keypoint_dtw(pred, ref, DTWConventions(unit="m"))
    per_cell = keypoint_dtw(pred, ref, DTWConventions(unit="m", normalisation="path_length"))
    np.testing.assert_allclose(per_frame, raw / 44, rtol=1e-9)
    np.testing.assert_allclose(per_cell, raw / np.array([len(p) for p, _ in paths]), rtol=1e-9)


def test_units_scale_metres():
    rng = np.random.default_rng(2)
    pred, ref = walk(rng, 20, 2), walk(rng, 20, 2)
    m = keypoint_dtw(pred, ref, DTWConventions(unit="m"))
    np.testing.assert_allclose(keypoint_dtw(pred, ref), 100 * m, rtol=1e-12)
    np.testing.assert_allclose(
        keypoint_dtw(pred, ref, DTWConventions(unit="mm")), 1000 * m, rtol=1e-12
    )


def test_chunk_dtw_is_the_mean_over_keypoints():
    rng = np.random.default_rng(3)
    pred, ref = walk(rng, 20, 5), walk(rng, 26, 5)
    assert chunk_dtw(pred, ref) == pytest.approx(float(np.mean(keypoint_dtw(pred, ref))), rel=1e-12)


# ------------------------------------------------------------------------- known cases


def test_identical_trajectories_cost_nothing():
    ref = walk(np.random.default_rng(4), 60, 21)
    np.testing.assert_array_equal(keypoint_dtw(ref.copy(), ref), np.zeros(21))


def test_a_constant_offset_orthogonal_to_the_motion_costs_exactly_the_offset_per_step():
    # The trajectory moves in the xy plane and the copy is shifted by d along z, so every cell
    # costs sqrt(|a_i - a_j|^2 + d^2) >= d; a path has at least T cells and the diagonal costs
    # exactly T d: the normalised DTW is d.
    rng = np.random.default_rng(6)
    T, d = 50, 0.037
    ref = walk(rng, T, 3)
    ref[..., 2] = 0.25
    pred = ref + np.array([0.0, 0.0, d])
    np.testing.assert_allclose(keypoint_dtw(pred, ref, DTWConventions(unit="m")), d, rtol=1e-12)
    np.testing.assert_allclose(keypoint_dtw(pred, ref), 100 * d, rtol=1e-12)  # centimetres


def test_warping_makes_a_time_shifted_copy_cheaper_than_the_pointwise_distance():
    t = np.arange(80) / 10.0
    traj = lambda s: np.stack([0.2 * np.sin(t - s), 0.1 * np.cos(2 * (t - s)), 0.05 * t], axis=1)[
        :, None
    ]
    ref, pred = traj(0.0), traj(0.4)  # pred lags by 4 frames
    pointwise = float(np.linalg.norm(pred - ref, axis=2).mean())
    warped = float(keypoint_dtw(pred, ref, DTWConventions(unit="m"))[0])
    assert warped < 0.5 * pointwise
    # a zero band on equal lengths leaves only the diagonal: the pointwise mean
    diagonal = float(keypoint_dtw(pred, ref, DTWConventions(unit="m", band=0))[0])
    assert diagonal == pytest.approx(pointwise, rel=1e-12)


def test_raw_cost_is_symmetric_and_a_wider_band_never_costs_more():
    rng = np.random.default_rng(7)
    pred, ref = walk(rng, 40, 3), walk(rng, 40, 3)
    np.testing.assert_allclose(
        keypoint_dtw(pred, ref, RAW_M), keypoint_dtw(ref, pred, RAW_M), rtol=1e-12
    )
    costs = [
        keypoint_dtw(pred, ref, DTWConventions(band=b, unit="m", normalisation="none"))
        for b in (0, 2, 8, None)
    ]
    for narrow, wide in zip(costs, costs[1:]):
        assert np.all(wide <= narrow * (1 + 1e-12))


# ------------------------------------------------------------------------- validation


def test_shape_errors_name_the_argument_and_its_shape():
    good = np.zeros((10, 21, 3))
    with pytest.raises(DTWError, match=r"pred has shape \(10, 63\)"):
        keypoint_dtw(np.zeros((10, 63)), good)
    with pytest.raises(DTWError, match=r"ref has shape \(10, 21, 2\)"):
        keypoint_dtw(good, np.zeros((10, 21, 2)))
    with pytest.raises(DTWError, match=r"pred has 20 keypoints .* ref has 21"):
        keypoint_dtw(np.zeros((10, 20, 3)), good)
    with pytest.raises(DTWError, match="ref has no frames"):
        keypoint_dtw(good, np.zeros((0, 21, 3)))
    bad = good.copy()
    bad[3, 5, 1] = np.nan
    with pytest.raises(DTWError, match="pred is not finite at frame 3, keypoint 5"):
        keypoint_dtw(bad, good)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"normalisation": "mean"}, "normalisation must be one of"),
        ({"band": -1}, "band must be None or an integer"),
        ({"band": True}, "band must be None or an integer"),
        ({"band": 2.5}, "band must be None or an integer"),
        ({"unit": "inch"}, "unit must be one of"),
        ({"step_pattern": "asymmetric"}, "step_pattern must be one of"),
        ({"keypoints": "head"}, "sequence of frame names"),
    ],
)
def test_bad_conventions_are_refused(kwargs, message):
    with pytest.raises(DTWError, match=message):
        DTWConventions(**kwargs)


def test_a_missing_c_extension_says_how_to_fix_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "dtaidistance.dtw_cc", None)
    with pytest.raises(DTWBackendError, match="pip install"):
        keypoint_dtw(np.zeros((5, 1, 3)), np.ones((5, 1, 3)))


# ------------------------------------------------------------------------- alignment


@pytest.mark.parametrize(
    "frames, ref_frames, band", [(35, 35, None), (28, 45, None), (40, 40, 4), (45, 30, 3)]
)
@pytest.mark.parametrize("normalisation", ["frames", "path_length"])
def test_alignment_path_is_a_monotone_warping_path_whose_cost_is_the_dtw(
    frames, ref_frames, band, normalisation
):
    rng = np.random.default_rng(frames + ref_frames)
    pred, ref = walk(rng, frames, 3), walk(rng, ref_frames, 3)
    conv = DTWConventions(band=band, normalisation=normalisation)
    al = alignment(pred, ref, conv, keypoint=1)
    path = al.path_array
    assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == (frames - 1, ref_frames - 1)
    steps = {tuple(s) for s in np.diff(path, axis=0)}
    assert steps <= {(1, 0), (0, 1), (1, 1)}
    assert al.local.shape == al.accumulated.shape == (frames, ref_frames)
    assert al.cost == pytest.approx(float(al.local[path[:, 0], path[:, 1]].sum()), rel=1e-12)
    assert al.cost == pytest.approx(float(al.accumulated[-1, -1]), rel=1e-12)
    assert al.cost == pytest.approx(100 * tslearn(pred[:, 1], ref[:, 1], band)[1], rel=1e-9)
    assert al.normalised == pytest.approx(float(keypoint_dtw(pred, ref, conv)[1]), rel=1e-12)
    if band is not None:  # the band of the module docstring, widened by the length difference
        offset = path[:, 1] - path[:, 0]
        assert offset.min() >= -band - max(0, frames - ref_frames)
        assert offset.max() <= band + max(0, ref_frames - frames)
        assert np.isinf(al.accumulated[0, -1])


def test_alignment_of_a_single_keypoint_and_its_errors():
    rng = np.random.default_rng(9)
    pred, ref = walk(rng, 12, 2), walk(rng, 15, 2)
    single = alignment(pred[:, 0], ref[:, 0])  # (T, 3) arrays
    assert single.cost == pytest.approx(alignment(pred, ref, keypoint=0).cost, rel=1e-12)
    with pytest.raises(DTWError, match="pass keypoint="):
        alignment(pred, ref)
    with pytest.raises(DTWError, match="out of range"):
        alignment(pred, ref, keypoint=2)
    with pytest.raises(ValueError, match="read-only"):
        single.accumulated[0, 0] = 1.0


# ------------------------------------------------------------------------- per class on the robot


@pytest.fixture(scope="module")
def kin() -> Kinematics:
    return Kinematics(load_ergocub(visuals=False))


@pytest.fixture(scope="module")
def teleop() -> np.ndarray:
    """Smooth joint trajectories near the middle of the joints' ranges (T_REC x 21 rad)."""
    t = np.arange(T_REC) / RATE
    phase = np.linspace(0.0, 3.0, 21)
    return 0.2 * np.sin(0.7 * t[:, None] + phase) + np.where(
        np.arange(21) == JOINT_NAMES.index("l_elbow"), 0.8, 0.0
    )


def recording(joints: np.ndarray, id: str = "rec", segments=SEGMENTS) -> Recording:
    t = np.arange(len(joints)) / RATE
    return Recording.from_arrays(
        t,
        joints=joints,
        walking=np.zeros((len(t), 3)),
        currents=np.zeros((len(t), 8)),
        segments=segments,
        id=id,
    )


def test_a_perfect_prediction_scores_zero_in_every_class(kin, teleop):
    rec = recording(teleop)
    result = class_dtw(teleop.copy(), rec, kin)
    assert list(result.per_class) == ["wave", "shake", "pick", "walk", "still"]  # vocabulary order
    assert all(v == pytest.approx(0.0, abs=1e-9) for v in result.per_class.values())
    assert result.counts == {"wave": 2, "shake": 1, "pick": 1, "walk": 1, "still": 1}
    assert [c.frames for c in result.chunks] == [50, 40, 50, 40, 60, 40]
    assert [(s.behaviour, s.frames) for s in result.skipped] == [("shake", 1)]
    table = result.table()
    assert list(table.columns) == ["recording", "behaviour", "start_s", "end_s", "frames", "dtw"]
    assert len(table) == 6 and set(table["recording"]) == {"rec"}
    assert result.fk_seconds > 0 and result.dtw_seconds > 0


def test_perturbing_the_left_arm_in_one_wave_chunk_raises_only_that_chunk(kin, teleop):
    rec = recording(teleop)
    pred = np.concatenate(
        [teleop, np.random.default_rng(0).normal(size=(T_REC, 3))], axis=1
    )  # (T, 24)
    pred[:50, LEFT_ARM] += 0.3  # the first wave segment only
    result = class_dtw(pred, rec, kin)
    first_wave, *others = result.chunks
    assert first_wave.behaviour == "wave" and first_wave.start_s == 0.0
    assert first_wave.dtw > 1.0  # centimetres: a 0.3 rad offset of every left-arm joint
    assert all(c.dtw == pytest.approx(0.0, abs=1e-9) for c in others)
    assert result.per_class["wave"] == pytest.approx(first_wave.dtw / 2, rel=1e-12)  # two chunks
    for name in ("shake", "pick", "walk", "still"):
        assert result.per_class[name] == pytest.approx(0.0, abs=1e-9)
    moved = {f for f, v in zip(kin.keypoint_frames, first_wave.per_keypoint) if v > 1e-9}
    assert "l_hand_palm" in moved
    assert all(f.startswith("l_") for f in moved)  # head, torso and right arm do not move


def test_actions_and_joints_give_the_same_result_and_fk_runs_once(kin, teleop):
    class CountingKinematics:
        def __init__(self, inner: Kinematics) -> None:
            self.inner, self.calls = inner, 0
            self.joint_names, self.keypoint_frames, self.base_frame = (
                inner.joint_names,
                inner.keypoint_frames,
                inner.base_frame,
            )

        def keypoints(self, q: np.ndarray) -> np.ndarray:
            self.calls += 1
            return self.inner.keypoints(q)

    rec = recording(teleop)
    pred = teleop + 0.05 * np.cos(np.arange(T_REC) / 7.0)[:, None]
    counting = CountingKinematics(kin)
    from_joints = class_dtw(pred, rec, counting)
    from_actions = class_dtw(np.concatenate([pred, np.ones((T_REC, 3))], axis=1), rec, kin)
    assert counting.calls == 1
    assert from_joints.per_class == pytest.approx(from_actions.per_class, rel=1e-12)
    assert all(v > 0 for v in from_joints.per_class.values())


def test_conventions_are_recorded_and_identical_across_calls(kin, teleop):
    rec = recording(teleop)
    pred = teleop + 0.02
    conv = DTWConventions(band=5)
    first, second = class_dtw(pred, rec, kin, conv), class_dtw(pred + 0.01, rec, kin, conv)
    assert first.conventions == second.conventions
    assert first.conventions["band"] == 5 and first.conventions["unit"] == "cm"
    assert first.conventions["base_frame"] == "root_link"
    assert first.conventions["keypoints"] == list(kin.keypoint_frames)
    assert first.conventions["implementation"].startswith("dtaidistance ")
    assert first.to_dict()["conventions"] == first.conventions


def test_behaviours_restricts_the_classes(kin, teleop):
    result = class_dtw(teleop + 0.01, recording(teleop), kin, behaviours=PAPER_BEHAVIOURS)
    assert set(result.per_class) == {"wave", "shake", "pick", "still"}
    assert {c.behaviour for c in result.chunks} <= set(PAPER_BEHAVIOURS)


def test_class_dtw_input_errors(kin, teleop):
    rec = recording(teleop)
    with pytest.raises(
        DTWError, match=r"predicted has 299 frames but the reference recording has 300"
    ):
        class_dtw(teleop[:-1], rec, kin)
    with pytest.raises(DTWError, match=r"predicted has shape \(300, 20\)"):
        class_dtw(teleop[:, :20], rec, kin)
    with pytest.raises(DTWError, match="dance"):
        class_dtw(teleop, rec, kin, behaviours=["dance"])
    with pytest.raises(DTWError, match="the conventions name keypoints"):
        class_dtw(teleop, rec, kin, DTWConventions(keypoints=("head",)))
    with pytest.raises(DTWError, match="relative to 'world'"):
        class_dtw(teleop, rec, kin, DTWConventions(base_frame="world"))


def test_combine_averages_every_chunk_of_a_class_across_recordings(kin, teleop):
    a = class_dtw(teleop + 0.02, recording(teleop, "a"), kin)
    short = (Segment(0.0, 3.0, "wave"), Segment(3.0, 8.0, "still"))
    b = class_dtw(teleop[:100] + 0.05, recording(teleop[:100], "b", short), kin)
    total = combine([a, b])
    assert total.counts["wave"] == a.counts["wave"] + b.counts["wave"] == 3
    assert total.counts["still"] == 2
    table = total.table()
    for name, mean in total.per_class.items():
        assert mean == pytest.approx(table.loc[table.behaviour == name, "dtw"].mean(), rel=1e-12)
    assert set(table.recording) == {"a", "b"}
    assert total.per_class["wave"] != pytest.approx((a.per_class["wave"] + b.per_class["wave"]) / 2)
    assert total.fk_seconds == pytest.approx(a.fk_seconds + b.fk_seconds)
    other = class_dtw(teleop + 0.02, recording(teleop, "a"), kin, DTWConventions(band=3))
    with pytest.raises(DTWError, match="other conventions .*band"):
        combine([a, other])
    with pytest.raises(DTWError, match="at least one"):
        combine([])
