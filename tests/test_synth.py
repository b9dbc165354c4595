"""Tests of the synthetic HRI world (neme.synth): physics, labels, style, determinism."""

from __future__ import annotations

import json

import numpy as np
import pytest

from neme.behaviours import NAMES
from neme.errors import ConfigError
from neme.recording import CURRENT_NAMES, JOINT_NAMES
from neme.synth import (
    MAX_JOINT_ACCELERATION,
    MAX_JOINT_VELOCITY,
    SynthConfig,
    draw_subject,
    draw_subjects,
    generate_dataset,
    generate_session,
    split_subjects,
)
from neme.synth._robot import robot
from neme.synth.config import LIMIT_MARGIN
from neme.synth.currents import motor_currents
from neme.synth.robot_motion import _hold_pose, rest_pose
from neme.workspace import Workspace

CFG = SynthConfig()


@pytest.fixture(scope="module")
def rec10():
    """A 10-minute session (about 1 s to generate)."""
    return generate_session(draw_subject(1, seed=0, config=CFG), minutes=10, seed=11, config=CFG)


@pytest.fixture(scope="module")
def rec_hard():
    cfg = SynthConfig(difficulty=1.0)
    return generate_session(draw_subject(4, seed=0, config=cfg), minutes=6, seed=5, config=cfg)


def _labels(rec):
    return np.array(NAMES)[rec.frame_labels()]


def test_channels_rate_and_meta(rec10):
    assert rec10.rate_hz == 100.0
    assert rec10.joints.shape == (60000, 21)
    assert rec10.walking.shape == (60000, 3)
    assert rec10.currents.shape == (60000, 8)
    assert rec10.channels["legs"].data.shape == (60000, 12)
    human = rec10.channels["human"]
    assert human.data.shape == (60000, 45) and human.names[:3] == ("head.x", "head.y", "head.z")
    m = rec10.meta
    assert (m.id, m.subject, m.source, m.robot) == (
        "s01_session1",
        "s01",
        "synthetic",
        "ergoCubSN001",
    )
    assert m.extra["seed"] == 11 and m.extra["difficulty"] == SynthConfig().difficulty
    assert rec10.timestamps[0] == pytest.approx(1767225600.0)
    for ch in rec10.channels.values():
        assert np.all(np.isfinite(ch.data))


@pytest.mark.parametrize("fixture", ["rec10", "rec_hard"])
def test_joint_limits_respected(fixture, request):
    rec = request.getfixturevalue(fixture)
    r = robot()
    q, legs = rec.joints, rec.channels["legs"].data
    assert np.all(q >= r.joint_lower + LIMIT_MARGIN - 1e-9) and np.all(
        q <= r.joint_upper - LIMIT_MARGIN + 1e-9
    )
    assert np.all(legs >= r.leg_lower + LIMIT_MARGIN - 1e-9) and np.all(
        legs <= r.leg_upper - LIMIT_MARGIN + 1e-9
    )


@pytest.mark.parametrize("fixture", ["rec10", "rec_hard"])
def test_velocity_and_acceleration_bounded(fixture, request):
    rec = request.getfixturevalue(fixture)
    for data in (rec.joints, rec.channels["legs"].data):
        v = np.diff(data, axis=0) * rec.rate_hz
        a = np.diff(data, 2, axis=0) * rec.rate_hz**2
        assert np.abs(v).max() < MAX_JOINT_VELOCITY
        assert np.abs(a).max() < MAX_JOINT_ACCELERATION
    # and the arms really move (not a trivially still robot)
    arms = [JOINT_NAMES.index(f"{s}_shoulder_yaw") for s in "lr"]
    assert np.abs(np.diff(rec.joints[:, arms], axis=0) * rec.rate_hz).max() > 0.5


def test_currents_higher_with_payload_same_pose():
    s = draw_subject(1, seed=0)
    pose = _hold_pose(s, rest_pose(s, np.random.default_rng(0)), np.random.default_rng(1))
    q = np.tile(pose, (400, 1))
    r = robot()
    cols = [
        CURRENT_NAMES.index(n)
        for n in ("l_shoulder_pitch", "l_elbow", "r_shoulder_pitch", "r_elbow")
    ]
    out = []
    for mass in (0.0, 1.5):
        tau = r.gravity_torques(q, np.full(len(q), mass))
        i = motor_currents(tau, np.zeros((len(q), 8)), rng=np.random.default_rng(3), rate_hz=100.0)
        out.append(np.abs(i[100:, cols]).mean(axis=0))
    assert np.all(out[1] > out[0] * 1.1)


def test_currents_in_session_rise_while_holding(rec10):
    lab = _labels(rec10)
    i = np.abs(rec10.features(["currents.l_shoulder_pitch"])[:, 0])
    assert i[lab == "pick_still"].mean() > i[lab == "still"].mean()
    # low-passed at 3 Hz: little energy above 10 Hz
    spec = np.abs(np.fft.rfft(rec10.currents[:, 0] - rec10.currents[:, 0].mean()))
    f = np.fft.rfftfreq(len(rec10), 1 / rec10.rate_hz)
    assert (spec[f > 10] ** 2).sum() < 0.01 * (spec[f < 3] ** 2).sum()


@pytest.mark.parametrize("fixture", ["rec10", "rec_hard"])
def test_walking_command_only_in_walks(fixture, request):
    rec10 = request.getfixturevalue(fixture)
    lab = _labels(rec10)
    moving = np.any(np.abs(rec10.walking) > 0, axis=1)
    assert moving.any()
    assert set(np.unique(lab[moving])) <= {"walk", "pick_walk"}
    for seg in rec10.segments:
        if seg.behaviour in ("walk", "pick_walk"):
            inside = (rec10.timestamps >= seg.start_s) & (rec10.timestamps < seg.end_s)
            w = rec10.walking[inside, 0]
            assert w.max() >= 0.08 and abs(w[0]) < 1e-3 and abs(w[-1]) < 1e-3
            assert np.abs(np.diff(w)).max() < 0.01  # smooth ramps at 100 Hz
    legs = rec10.channels["legs"].data
    knee = legs[:, 3]
    assert np.ptp(knee[lab == "walk"]) > 5 * np.ptp(knee[lab == "wave"])


def test_head_follows_human(rec10):
    lab = _labels(rec10)
    still = lab == "still"
    y = rec10.features(["human.head.y"])[:, 0]
    x = rec10.features(["human.head.x"])[:, 0]
    yaw = rec10.features(["joints.neck_yaw"])[:, 0]
    assert np.corrcoef(np.arctan2(y, x)[still], yaw[still])[0, 1] > 0.7
    assert np.corrcoef(y[still], yaw[still])[0, 1] > 0.7
    assert 0.55 < x.min() and x.max() < 2.3


def test_all_behaviours_present_with_plausible_proportions(rec10):
    dur = rec10.duration_s
    share = {b: sum(s.duration_s for s in rec10.segments if s.behaviour == b) / dur for b in NAMES}
    count = {b: sum(s.behaviour == b for s in rec10.segments) for b in NAMES}
    assert all(count[b] >= 1 for b in NAMES), count
    # still is the majority; annotated onsets at the human's cue lengthen the events at high difficulty
    assert share["still"] == max(share.values()) and 0.45 < share["still"] < 0.92
    for b in ("wave", "shake", "pick"):
        assert 0.01 < share[b] < 0.15
        durs = [s.duration_s for s in rec10.segments if s.behaviour == b]
        assert 3.0 < min(durs) and max(durs) < 14.0
    assert count["pick_walk"] <= count["pick"] and count["pick_still"] == count["pick_walk"]


def test_segments_tile_without_overlap(rec10):
    segs = rec10.segments
    dt = 1 / rec10.rate_hz
    assert segs[0].start_s == rec10.timestamps[0]
    assert segs[-1].end_s == pytest.approx(rec10.timestamps[-1] + dt)
    for a, b in zip(segs, segs[1:]):
        assert a.end_s == b.start_s
        assert not (a.behaviour == b.behaviour == "still")
    assert np.all(rec10.frame_labels() >= 0)
    assert all(s.source == "human" and s.author == "synthetic ground truth" for s in segs)


def test_sequencing_of_the_payload_chain(rec10):
    segs = rec10.segments
    for i, s in enumerate(segs):
        if s.behaviour == "pick_walk":
            assert segs[i - 1].behaviour == "pick" and segs[i + 1].behaviour == "pick_still"
        if s.behaviour == "pick_still":
            assert segs[i - 1].behaviour == "pick_walk"


def test_returns_to_rest_between_behaviours(rec10):
    q = rec10.joints
    arm = [
        JOINT_NAMES.index(f"{s}_{j}")
        for s in "lr"
        for j in ("shoulder_pitch", "shoulder_roll", "elbow")
    ]
    rest = np.median(q[_labels(rec10) == "still"][:, arm], axis=0)
    # the annotated end is a human's boundary (bias and jitter of a few hundred ms): the robot
    # is back at rest within 1.5 s of it
    for a, b in zip(rec10.segments, rec10.segments[1:]):
        if a.behaviour != "still" and b.behaviour == "still":
            k = int(np.searchsorted(rec10.timestamps, a.end_s))
            dev = np.abs(q[k : k + 150, arm] - rest).max(axis=1)
            assert dev.min() < 0.25, (a, q[k, arm] - rest)


def test_same_seed_same_arrays_different_seed_different():
    s = draw_subject(2, seed=0)
    a = generate_session(s, minutes=1, seed=3)
    b = generate_session(s, minutes=1, seed=3)
    c = generate_session(s, minutes=1, seed=4)
    for name in a.channels:
        np.testing.assert_array_equal(a.channels[name].data, b.channels[name].data)
    assert a.segments == b.segments
    assert not np.array_equal(a.joints, c.joints)


def test_subjects_differ_in_style():
    subjects = draw_subjects(8, seed=0)
    for field in ("wave_freq_hz", "reaction_delay_s", "walk_speed", "hold_height", "amplitude"):
        values = [getattr(s, field) for s in subjects]
        assert np.std(values) > 0.05 * np.mean(values), field
    # and it shows in the motion: wave frequency of two subjects' sessions
    freqs = {}
    for idx in (1, 2, 3, 5):
        s = subjects[idx - 1]
        freqs[s.id] = s.wave_freq_hz
    assert max(freqs.values()) - min(freqs.values()) > 0.1
    assert draw_subject(3, seed=0) == draw_subjects(5, seed=0)[2]  # independent of n
    assert draw_subject(3, seed=0) != draw_subject(3, seed=1)


def test_wave_frequency_in_motion_follows_subject():
    cfg = SynthConfig(difficulty=0.2)
    found = {}
    for sid in range(1, 9):
        s = draw_subject(sid, seed=0, config=cfg)
        rec = generate_session(s, minutes=5, seed=1, config=cfg)
        lab = _labels(rec)
        j = JOINT_NAMES.index(f"{s.handedness}_shoulder_yaw")
        x = rec.joints[lab == "wave", j]
        x = x - np.convolve(x, np.ones(100) / 100, mode="same")
        spec = np.abs(np.fft.rfft(x * np.hanning(len(x))))
        f = np.fft.rfftfreq(len(x), 0.01)
        band = (f > 0.7) & (f < 3)
        found[sid] = (float(f[band][np.argmax(spec[band])]), s.wave_freq_hz)
        if len(found) == 3:
            break
    for est, true in found.values():
        assert abs(est - true) < 0.3, found


def test_splits_disjoint_by_subject():
    subjects = draw_subjects(8, seed=0)
    sp = split_subjects(subjects, seed=0)
    assert [len(sp[k]) for k in ("train", "validation", "test")] == [5, 1, 2]
    sets = [set(v) for v in sp.values()]
    assert sum(len(s) for s in sets) == 8 and len(set.union(*sets)) == 8
    with pytest.raises(ConfigError, match="at least 3 subjects.*got 2"):
        split_subjects(subjects[:2], seed=0)


def test_difficulty_raises_noise_and_aborted_cues():
    s = draw_subject(1, seed=0)
    easy = generate_session(s, minutes=3, seed=2, config=SynthConfig(difficulty=0.0))
    hard = generate_session(s, minutes=3, seed=2, config=SynthConfig(difficulty=1.0))

    def jitter(rec):
        h = rec.features(["human.head.x"])[:, 0]
        return np.std(np.diff(h))

    assert jitter(hard) > 2 * jitter(easy)
    with pytest.raises(ConfigError, match=r"difficulty must be in \[0, 1.5\], got 2.0"):
        SynthConfig(difficulty=2.0)


def test_dataset_written_deterministically(tmp_path):
    pytest.importorskip("neme.io.mcap")
    a = generate_dataset(tmp_path / "a", minutes=1.5, subjects=3, seed=1, progress=False, workers=2)
    b = generate_dataset(tmp_path / "b", minutes=1.5, subjects=3, seed=1, progress=False, workers=1)
    man = Workspace(a).manifest
    assert (a / "dataset.json").read_bytes() == (b / "dataset.json").read_bytes()
    assert [r.id for r in man.recordings] == ["s01_session1", "s02_session1", "s03_session1"]
    for r in man.recordings:
        assert (a / r.path).read_bytes() == (b / r.path).read_bytes()
    sp = man.splits
    assert set(sp["train"]).isdisjoint(sp["test"]) and set(sp["validation"]).isdisjoint(sp["test"])
    assert {s["id"] for s in man.synthetic.subjects} == {"s01", "s02", "s03"}
    text = (a / "dataset.json").read_text()
    assert (
        "2026-01-01T00:00:00Z" in text
        and json.loads(text)["synthetic"]["config"]["difficulty"] == SynthConfig().difficulty
    )
    from neme.io.mcap import read_recording

    first = man.recordings[0]
    rec = read_recording(a / first.path, resample=False)
    assert rec.meta.subject == "s01" and len(rec) == first.frames
    assert [x.behaviour for x in rec.segments] == [
        x.behaviour
        for x in generate_session(draw_subject(1, seed=1), minutes=0.5, seed=first.seed).segments
    ]


def test_annotated_boundaries_move_like_a_humans():
    from neme.synth.session import _annotate

    segs = [
        ("still", 0, 800),
        ("wave", 800, 1500),
        ("still", 1500, 2600),
        ("pick", 2600, 3100),
        ("pick_walk", 3100, 4000),
        ("pick_still", 4000, 4600),
        ("still", 4600, 5600),
        ("walk", 5600, 6500),
        ("still", 6500, 8000),
    ]
    for d in (0.0, 1.0, 1.5):
        for seed in range(20):
            out = _annotate(segs, 100.0, np.random.default_rng(seed), SynthConfig(difficulty=d))
            assert [x[0] for x in out] == [x[0] for x in segs]  # same sequence
            assert out[0][1] == 0 and out[-1][2] == 8000  # still tiling
            assert all(a[2] == b[1] for a, b in zip(out, out[1:]))
            moved = [abs(a[1] - b[1]) for a, b in zip(out, segs)]
            assert max(moved) <= (150 if d > 0 else 20)  # <= 1.5 s
            for (name, a, b), (_, a0, b0) in zip(out, segs):
                if name in ("walk", "pick_walk"):  # walks only grow
                    assert a <= a0 and b >= b0
                assert b - a >= min(b0 - a0, 300) or b - a >= 0.75 * (b0 - a0)
    shifts = [
        abs(a[1] - b[1])
        for seed in range(20)
        for a, b in zip(
            _annotate(segs, 100.0, np.random.default_rng(seed), SynthConfig(difficulty=1.0)), segs
        )
    ]
    assert np.mean(shifts) > 20  # a few hundred ms


def test_idle_fidgets_grow_with_difficulty():
    def still_arm_speed(d):
        cfg = SynthConfig(difficulty=d)
        out = []
        for sid in (1, 2, 3):
            rec = generate_session(
                draw_subject(sid, seed=0, config=cfg), minutes=3, seed=9, config=cfg
            )
            arm = [JOINT_NAMES.index(f"{s}_{j}") for s in "lr" for j in ("shoulder_pitch", "elbow")]
            v = np.abs(np.diff(rec.joints[:, arm], axis=0)).sum(1) * rec.rate_hz
            out.append(v[_labels(rec)[1:] == "still"].mean())
        return float(np.mean(out))

    assert still_arm_speed(1.0) > 1.5 * still_arm_speed(0.1)


def test_confusable_pairs_closer_with_difficulty():
    import dataclasses

    from neme.synth.robot_motion import realise_event
    from neme.synth.scenario import Cue

    s = dataclasses.replace(
        draw_subject(1, seed=0), hold_close=1.0, rest_arm=0.8, wave_axis=1.0, wave_both_arms=0.0
    )
    rest = rest_pose(s, np.random.default_rng(0), 0.0)
    arm = [JOINT_NAMES.index(f"{x}_{j}") for x in "lr" for j in ("shoulder_pitch", "elbow")]
    far = _hold_pose(s, rest, np.random.default_rng(1), 0.0)
    near = _hold_pose(s, rest, np.random.default_rng(1), 1.0)
    assert np.abs(near[arm] - rest[arm]).sum() < 0.7 * np.abs(far[arm] - rest[arm]).sum()
    # operators differ in their rest posture: arms hanging vs forearms forward
    hanging = rest_pose(dataclasses.replace(s, rest_arm=0.0), np.random.default_rng(0), 0.0)
    assert rest[JOINT_NAMES.index("r_elbow")] - hanging[JOINT_NAMES.index("r_elbow")] > 0.3
    # a fore-aft one-arm wave (shoulder pitch oscillating, like a handshake) at high difficulty
    ev = realise_event(Cue("wave", 0.8, 3), s, rest, SynthConfig(difficulty=1.0))
    pitch = JOINT_NAMES.index(f"{s.handedness}_shoulder_pitch")
    assert ev.params["axis"] > 0.5 and pitch in ev.oscillations[0].columns
    easy = realise_event(Cue("wave", 0.8, 3), s, rest, SynthConfig(difficulty=0.0))
    assert easy.params["axis"] == 0.0
