"""Bench episodes as MCAP recordings: exact round trip, readable by the mcap library and by
``read_recording``, refused when not an episode, written by ``neme bench`` one per trial."""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pytest

pytest.importorskip("mujoco")

from neme.bench import BenchConfig, BenchWorld, ReplayPolicy, judge, make_trials
from neme.bench.recording import (
    BENCH_COLUMNS,
    EpisodeFileError,
    episode_filename,
    read_episode,
    write_episode,
)
from neme.recording import JOINT_NAMES
from neme.synth import draw_subject

ARRAYS = ("t", "joints", "actions", "base", "palms", "shoulders", "human_hands", "human_torso",
          "box", "held", "human_holds", "box_quat", "currents")  # fmt: skip


@pytest.fixture(scope="module")
def episodes():
    """A hand-over (the payload in play) and a walk (the base moves and turns), teleoperated."""
    trials = make_trials([draw_subject(2, seed=4)], ["pick", "walk"], trials=1, seed=4)
    eps = BenchWorld(trials, BenchConfig(seed=4)).run(ReplayPolicy())
    # the base turns a little while walking, so the skeleton's root_link frame is rotated
    eps[1].base[:, 2] = np.linspace(0.0, 0.4, eps[1].frames)
    return eps


@pytest.fixture(scope="module")
def written(episodes, tmp_path_factory):
    folder = tmp_path_factory.mktemp("episodes")
    out = []
    for ep in episodes:
        v = judge(ep)
        path = folder / episode_filename(ep.subject, ep.behaviour, ep.trial)
        write_episode(
            path, ep, v, policy="teleop", checkpoint="replay", box_half_m=(0.2, 0.12, 0.075)
        )
        out.append((ep, v, path))
    return out


def test_an_episode_read_back_is_the_episode_that_was_written(written):
    for ep, verdict, path in written:
        back = read_episode(path)
        got = back.episode
        for name in ARRAYS:
            a, b = getattr(ep, name), getattr(got, name)
            assert a.shape == b.shape and a.dtype == b.dtype, name
            assert np.array_equal(a, b, equal_nan=True), name  # bit for bit
        # the skeleton goes through root_link and back: equal to float precision
        np.testing.assert_allclose(got.human_keypoints, ep.human_keypoints, rtol=0, atol=1e-12)
        assert got.events == ep.events and got.events
        assert (got.behaviour, got.subject, got.trial, got.seed) == (
            ep.behaviour, ep.subject, ep.trial, ep.seed)  # fmt: skip
        assert got.cue_s == ep.cue_s and got.offered_s == ep.offered_s
        assert back.verdict == verdict
        assert judge(got) == verdict  # the replay gets the same verdict
        assert (back.policy, back.checkpoint, back.box_half_m) == (
            "teleop",
            "replay",
            (0.2, 0.12, 0.075),
        )
    pick = written[0][0]
    assert np.isfinite(pick.box).all(axis=1).any()  # the payload was in play


def test_the_mcap_library_reads_the_robot_the_payload_and_the_referee(written):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    ep, verdict, path = written[0]  # the hand-over
    got: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            got.setdefault(channel.topic, []).append((message.log_time, schema.name, decoded))
    joints = np.array([list(m.position) for _, _, m in got["/joint_states"]])
    assert np.array_equal(joints, ep.joints)
    assert list(got["/joint_states"][0][2].name)[:2] == ["neck_pitch", "neck_roll"]
    walk = np.array([[m.linear.x, m.linear.y, m.angular.z] for _, _, m in got["/walking/command"]])
    assert np.array_equal(walk, ep.actions[:, 21:])
    # the payload: a pose per frame it is in play, in the world frame
    live = np.isfinite(ep.box).all(axis=1)
    poses = got["/bench/payload"]
    assert {s for _, s, _ in poses} == {"geometry_msgs/msg/PoseStamped"}
    assert len(poses) == live.sum() and {m.header.frame_id for _, _, m in poses} == {"world"}
    centre = np.array(
        [[m.pose.position.x, m.pose.position.y, m.pose.position.z] for *_, m in poses]
    )
    assert np.array_equal(centre, ep.box[live])
    w = np.array([m.pose.orientation.w for *_, m in poses])
    assert np.array_equal(w, ep.box_quat[live, 0])
    # the base pose as a transform world -> root_link, at the root's height
    tf = [m.transforms[0] for *_, m in got["/tf"]]
    assert (tf[0].header.frame_id, tf[0].child_frame_id) == ("world", "root_link")
    assert np.array_equal([t.transform.translation.x for t in tf], ep.base[:, 0])
    assert {round(t.transform.translation.z, 3) for t in tf} == {0.78}
    # the referee's events, at their times, and the verdict
    events = [json.loads(m.data) for _, _, m in got["/bench/events"]]
    assert sorted((e["t_s"], e["name"]) for e in events) == sorted((t, n) for t, n, _ in ep.events)
    assert [t for t, *_ in got["/bench/events"]] == sorted(round(t * 1e9) for t, *_ in ep.events)
    assert "released" in {e["name"] for e in events}  # the hand-over happened
    (only,) = got["/bench/verdict"]
    assert json.loads(only[2].data)["reason"] == verdict.reason
    # the human skeleton, as the synthetic recordings have it (15 keypoints, root_link)
    skel = got["/human/skeleton"]
    assert skel[0][2].header.frame_id == "root_link" and len(skel[0][2].poses) == 15


def test_read_recording_opens_an_episode_as_a_recording_of_the_project(written):
    from neme.bench.world import ROOT_HEIGHT_M
    from neme.io.mcap import read_recording
    from neme.synth.human_motion import KEYPOINTS

    ep, _, path = written[1]  # the walk, its base turning
    rec = read_recording(path)  # resampled at 10 Hz like any recording
    assert len(rec) == ep.frames and rec.rate_hz == 10.0
    assert np.allclose(rec.joints, ep.joints) and np.allclose(rec.walking, ep.actions[:, 21:])
    assert np.allclose(rec.currents, ep.currents)
    bench = rec.channels["bench"]
    assert bench.names == BENCH_COLUMNS
    assert np.allclose(bench.column("base.yaw"), ep.base[:, 2])
    elbows = [JOINT_NAMES.index(j) for j in ("l_elbow", "r_elbow")]
    assert np.allclose(rec.features([f"bench.target.{j}" for j in ("l_elbow", "r_elbow")]),
                       ep.actions[:, elbows])  # fmt: skip
    # the human in the robot's root frame: the torso straight ahead of a robot facing it
    human = rec.channels["human"]
    k = KEYPOINTS.index("pelvis")
    local = human.data.reshape(len(rec), -1, 3)[:, k]
    yaw = ep.base[:, 2]
    d = ep.human_keypoints[:, k] - np.c_[ep.base[:, :2], np.full(ep.frames, ROOT_HEIGHT_M)]
    expect_x = np.cos(yaw) * d[:, 0] + np.sin(yaw) * d[:, 1]
    assert np.allclose(local[:, 0], expect_x, atol=1e-9)
    assert rec.meta.extra["bench_episode"]["behaviour"] == "walk"


def test_a_file_that_is_not_an_episode_is_refused_with_what_it_is(written, small_dataset, tmp_path):
    from neme.io.mcap import write_recording
    from neme.workspace import Workspace

    ws = Workspace(small_dataset)
    rec_path = ws.recording_files()[0]
    with pytest.raises(EpisodeFileError, match="recording but not a bench episode"):
        read_episode(rec_path)
    text = tmp_path / "notes.mcap"
    text.write_text("not an mcap file")
    with pytest.raises(EpisodeFileError, match="notes.mcap is not a bench episode"):
        read_episode(text)
    with pytest.raises(FileNotFoundError, match="no episode file"):
        read_episode(tmp_path / "missing.mcap")
    # an episode whose bench channel was dropped is damaged, and says so
    ep, _, path = written[0]
    from neme.io.mcap import read_recording

    rec = read_recording(path, resample=False)
    chans = {k: v for k, v in rec.channels.items() if k != "bench"}
    broken = dataclasses.replace(rec, channels=chans)
    write_recording(tmp_path / "broken.mcap", broken)
    with pytest.raises(EpisodeFileError, match="lacks its 'bench' channel"):
        read_episode(tmp_path / "broken.mcap")


def test_an_episode_without_motor_currents_cannot_be_written(episodes, tmp_path):
    ep = dataclasses.replace(episodes[0], currents=None)
    with pytest.raises(EpisodeFileError, match="no motor currents"):
        write_episode(tmp_path / "x.mcap", ep)


@pytest.fixture(scope="module")
def benched(small_dataset, tmp_path_factory):
    from conftest import with_tiny_policy

    from neme.bench.deploy import BenchPlan, bench_policy
    from neme.workspace import Workspace

    root = with_tiny_policy(small_dataset, tmp_path_factory.mktemp("bench-episodes"), epochs=1)
    plan = BenchPlan(("still", "pick"), trials=1, seed=0)
    log = bench_policy(Workspace(root), "tiny", None, plan, progress=False)
    return root, log


def test_neme_bench_writes_one_episode_per_trial_that_replays_to_its_verdict(benched):
    from neme.evaluation.success import read_trials

    root, log = benched
    trials = read_trials(log)
    folder = log.parent / "episodes" / "epoch_01"
    files = sorted(folder.glob("*.mcap"))
    assert len(files) == len(trials) > 0
    for _, row in trials.iterrows():
        path = folder / episode_filename(row["subject"], row["behaviour"], int(row["trial"]))
        back = read_episode(path)
        assert (back.policy, back.checkpoint) == ("tiny", "epoch_01")
        v = judge(back.episode)
        assert (int(v.success), v.reason) == (int(row["success"]), row["reason"])
        assert back.verdict == v
        assert back.episode.human_keypoints is not None and back.episode.box_quat is not None


def test_neme_bench_no_episodes_writes_the_trial_log_alone(benched):
    from neme.cli import main

    root, _ = benched
    copy = root / "policies" / "tiny_copy"
    shutil.copytree(root / "policies" / "tiny", copy, ignore=shutil.ignore_patterns("bench"))
    meta = json.loads((copy / "policy.json").read_text())
    (copy / "policy.json").write_text(json.dumps({**meta, "name": "tiny_copy"}))
    argv = ["bench", "--data", str(root), "--policy", "tiny_copy", "--trials", "1",
            "--behaviours", "still", "--quiet", "--no-episodes"]  # fmt: skip
    assert main(argv) == 0
    bench = root / "policies" / "tiny_copy" / "bench"
    assert (bench / "trials.csv").is_file() and not (bench / "episodes").exists()
