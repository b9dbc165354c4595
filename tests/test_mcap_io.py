"""MCAP recordings: round trips, ROS 2 interoperability, third-party files, clear errors."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer as Ros2Writer

from neme.io import (
    McapFormatError,
    MissingJointsError,
    MissingTopicError,
    NemeIOError,
    RecordingExistsError,
)
from neme.io.cdr import MSGDEFS
from neme.io.mcap import read_recording, recording_info, write_recording
from neme.recording import CURRENT_NAMES, JOINT_NAMES, LEG_JOINT_NAMES, Channel, Recording, Segment

T0 = 1_700_000_000.0
KEYPOINTS = ("head", "l_hand", "r_hand")


def make_recording(
    n: int = 400, rate: float = 100.0, seed: int = 0, full: bool = True
) -> Recording:
    rng = np.random.default_rng(seed)
    t = T0 + np.arange(n) / rate
    extra = {}
    if full:
        extra = {
            "legs": Channel("legs", LEG_JOINT_NAMES, rng.normal(size=(n, 12)), "rad"),
            "joint_velocities": Channel(
                "joint_velocities", JOINT_NAMES, rng.normal(size=(n, 21)), "rad/s"
            ),
            "human": Channel(
                "human",
                tuple(f"{k}.{a}" for k in KEYPOINTS for a in "xyz"),
                rng.normal(size=(n, 9)),
                "m",
            ),
            "gaze": Channel("gaze", ("yaw", "pitch"), rng.normal(size=(n, 2)), "rad"),
        }
    rec = Recording.from_arrays(
        t,
        joints=rng.normal(size=(n, 21)),
        walking=rng.normal(size=(n, 3)),
        currents=rng.normal(size=(n, 8)),
        extra=extra,
        id="s01_session1",
        subject="s01",
        source="synthetic",
        segments=[
            Segment(t[n // 20], t[n // 4], "wave"),
            Segment(t[n // 4], t[3 * n // 8], "shake"),
            Segment(t[n // 2], t[-1] + 1 / rate, "pick_walk"),
        ],
    )
    import dataclasses

    return dataclasses.replace(
        rec,
        meta=dataclasses.replace(
            rec.meta, extra={"scenario": "greet", "difficulty": 0.5, "seeds": [1, 2]}
        ),
    )


def assert_recordings_equal(a: Recording, b: Recording) -> None:
    np.testing.assert_allclose(b.timestamps, a.timestamps, rtol=0, atol=1e-6)
    assert set(b.channels) == set(a.channels)
    for k, ch in a.channels.items():
        assert b.channels[k].names == ch.names, k
        assert b.channels[k].unit == ch.unit, k
        np.testing.assert_allclose(b.channels[k].data, ch.data, rtol=0, atol=1e-12, err_msg=k)
    assert len(b.segments) == len(a.segments)
    for s, r in zip(a.segments, b.segments):
        assert r.behaviour == s.behaviour
        assert r.start_s == pytest.approx(s.start_s, abs=1e-6)
        assert r.end_s == pytest.approx(s.end_s, abs=1e-6)


def test_round_trip_all_channels_segments_metadata(tmp_path: Path) -> None:
    rec = make_recording()
    path = write_recording(tmp_path / "r.mcap", rec)
    back = read_recording(path, resample=False)
    assert_recordings_equal(rec, back)
    assert (back.meta.id, back.meta.robot, back.meta.subject, back.meta.source) == (
        "s01_session1",
        "ergoCubSN001",
        "s01",
        "synthetic",
    )
    assert back.meta.extra == {"scenario": "greet", "difficulty": 0.5, "seeds": [1, 2]}
    assert back.rate_hz == 100.0


@pytest.mark.parametrize("compression", ["lz4", "none"])
def test_round_trip_other_compressions(tmp_path: Path, compression: str) -> None:
    rec = make_recording(150, full=False)
    path = write_recording(tmp_path / "r.mcap", rec, compression=compression, chunk_size=4096)
    assert recording_info(path)["chunks"] > 1
    assert_recordings_equal(rec, read_recording(path, resample=False))


def test_every_message_decodes_with_mcap_ros2(tmp_path: Path) -> None:
    rec = make_recording(120)
    path = write_recording(tmp_path / "r.mcap", rec)
    ns = np.round((rec.timestamps - T0) * 1e9).astype(np.int64) + int(T0) * 10**9
    seen: dict[str, int] = {}
    gt: list[tuple[int, str]] = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for schema, channel, message, m in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            assert message.log_time == message.publish_time
            topic = channel.topic
            i = seen.get(topic, 0)
            seen[topic] = i + 1
            if topic == "/behaviour/ground_truth":
                gt.append((message.log_time, m.data))
                continue
            assert message.log_time == ns[i]
            if hasattr(m, "header"):
                assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == ns[i]
            if topic == "/joint_states":
                assert list(m.name) == list(JOINT_NAMES + LEG_JOINT_NAMES)
                np.testing.assert_array_equal(
                    m.position, np.r_[rec.joints[i], rec.channels["legs"].data[i]]
                )
                np.testing.assert_array_equal(
                    m.velocity[:21], rec.channels["joint_velocities"].data[i]
                )
                assert np.all(np.isnan(m.velocity[21:])) and list(m.effort) == []
            elif topic == "/motor_currents":
                assert list(m.name) == list(CURRENT_NAMES)
                assert list(m.position) == [] and list(m.velocity) == []
                np.testing.assert_array_equal(m.effort, rec.currents[i])
            elif topic == "/walking/command":
                assert (m.linear.x, m.linear.y, m.angular.z) == tuple(rec.walking[i])
                assert (m.linear.z, m.angular.x, m.angular.y) == (0.0, 0.0, 0.0)
            elif topic == "/human/skeleton":
                assert m.header.frame_id == "root_link" and len(m.poses) == 3
                hum = rec.channels["human"]
                for k, kp in enumerate(KEYPOINTS):
                    p = m.poses[k]
                    assert (p.position.x, p.position.y, p.position.z) == tuple(
                        hum.data[i, hum.names.index(f"{kp}.{a}")] for a in "xyz"
                    )
                    assert (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w) == (
                        0,
                        0,
                        0,
                        1,
                    )
            elif topic == "/neme/gaze":
                np.testing.assert_array_equal(m.data, rec.channels["gaze"].data[i])
                assert m.layout.dim[0].size == 2
            else:
                pytest.fail(f"unexpected topic {topic}")
    n = len(rec)
    assert seen == {
        "/joint_states": n,
        "/motor_currents": n,
        "/walking/command": n,
        "/human/skeleton": n,
        "/neme/gaze": n,
        "/behaviour/ground_truth": 5,
    }
    assert [b for _, b in gt] == ["wave", "shake", "", "pick_walk", ""]


# ---------------------------------------------------------------------------------------
# files written by others (mcap_ros2's own writer)
# ---------------------------------------------------------------------------------------
def _stamp(ns: int) -> dict:
    return {"sec": ns // 10**9, "nanosec": ns % 10**9}


def sine(name: str, t: np.ndarray) -> np.ndarray:
    k = (sum(map(ord, name)) % 7) + 1
    return 0.5 * np.sin(2 * np.pi * 0.1 * k * t + k)


def write_third_party(
    path: Path,
    *,
    seconds: float = 4.0,
    rate: float = 100.0,
    drop=(),
    topic: str = "/joint_states",
    currents: bool = True,
    walking: bool = True,
    split: bool = False,
    times_ns=None,
    names_twice: bool = False,
) -> None:
    """A bag as a ROS 2 system would record it: shuffled names, extra joints, 100 Hz
    (``names_twice``: l_elbow listed twice in every message, a damaged bag)."""
    rng = np.random.default_rng(3)
    names = [
        j for j in JOINT_NAMES + LEG_JOINT_NAMES + ("hand_thumb", "hand_index") if j not in drop
    ]
    rng.shuffle(names)
    if names_twice:
        names.append("l_elbow")
    n = int(seconds * rate)
    t_ns = (
        (np.arange(n) * int(1e9 / rate) + 1_000_000_000_000)
        if times_ns is None
        else np.asarray(times_ns)
    )
    with open(path, "wb") as f:
        w = Ros2Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState", MSGDEFS["sensor_msgs/msg/JointState"])
        tw = w.register_msgdef("geometry_msgs/msg/Twist", MSGDEFS["geometry_msgs/msg/Twist"])
        for i, ns in enumerate(t_ns.tolist()):
            ts = (ns - 1_000_000_000_000) / 1e9
            groups = [names[: len(names) // 2], names[len(names) // 2 :]] if split else [names]
            for g in groups:
                w.write_message(
                    topic,
                    js,
                    {
                        "header": {"stamp": _stamp(ns), "frame_id": ""},
                        "name": g,
                        "position": [float(sine(j, np.array(ts))) for j in g],
                        "velocity": [],
                        "effort": [],
                    },
                    log_time=ns,
                    publish_time=ns,
                )
            if currents and i % 2 == 0:  # 50 Hz, 3 ms after the joints
                cns = ns + 3_000_000
                cts = (cns - 1_000_000_000_000) / 1e9
                w.write_message(
                    "/motor_currents",
                    js,
                    {
                        "header": {"stamp": _stamp(cns), "frame_id": ""},
                        "name": list(CURRENT_NAMES),
                        "position": [],
                        "velocity": [],
                        "effort": [float(2.0 * cts + k) for k in range(8)],
                    },
                    log_time=cns,
                    publish_time=cns,
                )
            if walking and i % 50 == 0:  # 2 Hz commands: a step function
                w.write_message(
                    "/walking/command",
                    tw,
                    {
                        "linear": {"x": float(i // 50), "y": 0.5, "z": 0.0},
                        "angular": {"x": 0.0, "y": 0.0, "z": -0.25},
                    },
                    log_time=ns,
                    publish_time=ns,
                )
        w.finish()


def test_third_party_file_shuffled_extra_joints_100hz_resampled(tmp_path: Path) -> None:
    path = tmp_path / "bag.mcap"
    write_third_party(path)
    rec = read_recording(path)  # 10 Hz
    assert rec.rate_hz == 10.0 and len(rec) == 40
    t = rec.timestamps - rec.timestamps[0]
    for j, name in enumerate(JOINT_NAMES):
        np.testing.assert_allclose(rec.joints[:, j], sine(name, t), atol=1e-9, err_msg=name)
    assert rec.channels["legs"].names == LEG_JOINT_NAMES
    np.testing.assert_allclose(rec.channels["legs"].data[:, 3], sine("l_knee", t), atol=1e-9)
    assert "hand_thumb" not in str(rec.channels)  # extra joints ignored
    # currents at 50 Hz, 3 ms late: linearly interpolated onto the joint times
    np.testing.assert_allclose(rec.currents[1:-1, 5], 2.0 * t[1:-1] + 5, atol=1e-9)
    # walking: zero-order hold of the 2 Hz command
    np.testing.assert_array_equal(rec.walking[:, 0], np.floor(t / 0.5))
    np.testing.assert_array_equal(rec.walking[:, 1:], np.tile([0.5, -0.25], (40, 1)))
    assert rec.meta.id == "bag" and rec.segments == ()


def test_third_party_file_native_rate(tmp_path: Path) -> None:
    path = tmp_path / "bag.mcap"
    write_third_party(path, seconds=1.0)
    rec = read_recording(path, resample=False)
    assert rec.rate_hz == 100.0 and len(rec) == 100
    np.testing.assert_allclose(rec.joints[:, 2], sine("neck_yaw", rec.time), atol=1e-12)


def test_third_party_joint_states_split_over_messages(tmp_path: Path) -> None:
    """Names that vary between messages (two controllers) take the general decoder path."""
    path = tmp_path / "split.mcap"
    write_third_party(path, seconds=1.0, split=True)
    rec = read_recording(path, resample=False)
    assert len(rec) == 100
    for j, name in enumerate(JOINT_NAMES):
        np.testing.assert_allclose(rec.joints[:, j], sine(name, rec.time), atol=1e-9, err_msg=name)


def test_joint_topic_found_by_its_joints(tmp_path: Path) -> None:
    path = tmp_path / "ns.mcap"
    write_third_party(path, seconds=0.5, topic="/ergocub/joint_states")
    rec = read_recording(path, resample=False)
    np.testing.assert_allclose(rec.joints[:, 0], sine("neck_pitch", rec.time), atol=1e-12)
    assert recording_info(path)["joint_topic"] == "/ergocub/joint_states"
    with pytest.raises(McapFormatError, match="/nope"):
        read_recording(path, joint_topic="/nope")


# ---------------------------------------------------------------------------------------
# errors
# ---------------------------------------------------------------------------------------
def test_missing_joints_error_names_them_the_file_and_topic(tmp_path: Path) -> None:
    path = tmp_path / "partial.mcap"
    write_third_party(path, seconds=0.2, drop=("neck_yaw", "r_elbow"))
    with pytest.raises(MissingJointsError) as e:
        read_recording(path)
    msg = str(e.value)
    assert (
        "neck_yaw" in msg and "r_elbow" in msg and "partial.mcap" in msg and "/joint_states" in msg
    )
    assert "l_elbow" not in msg
    assert isinstance(e.value, NemeIOError)


def test_missing_currents_or_walking_raise_unless_filled(tmp_path: Path) -> None:
    path = tmp_path / "joints_only.mcap"
    write_third_party(path, seconds=0.5, currents=False, walking=False)
    with pytest.raises(MissingTopicError, match="/motor_currents"):
        read_recording(path)
    rec = read_recording(path, fill_missing=True)
    assert rec.meta.extra["filled"] == ["currents", "walking"]
    assert not rec.currents.any() and not rec.walking.any()


def test_non_increasing_timestamps_are_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "dup.mcap"
    t = np.arange(20) * 10_000_000 + 1_000_000_000_000
    t[7] = t[6]
    write_third_party(path, times_ns=t, currents=False, walking=False)
    with pytest.raises(McapFormatError, match=r"timestamps must increase strictly.*") as e:
        read_recording(path, fill_missing=True)
    assert "/joint_states" in str(e.value) and "dup.mcap" in str(e.value)


def test_empty_files_are_a_clear_error(tmp_path: Path) -> None:
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(McapFormatError, match="empty"):
        read_recording(empty)
    no_msgs = tmp_path / "no_messages.mcap"
    with open(no_msgs, "wb") as f:
        Ros2Writer(f).finish()
    with pytest.raises(McapFormatError, match="no messages"):
        read_recording(no_msgs)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(McapFormatError, match="junk.mcap"):
        read_recording(junk)


def test_write_refuses_to_overwrite(tmp_path: Path) -> None:
    path = tmp_path / "r.mcap"
    write_recording(path, make_recording(50, full=False))
    before = path.read_bytes()
    with pytest.raises(RecordingExistsError, match="never rewritten"):
        write_recording(path, make_recording(60, seed=1, full=False))
    assert path.read_bytes() == before
    write_recording(path, make_recording(60, seed=1, full=False), overwrite=True)
    assert len(read_recording(path, resample=False)) == 60
    assert sorted(os.listdir(tmp_path)) == ["r.mcap"]  # no temp file left behind


def test_failed_write_leaves_no_file(tmp_path: Path, monkeypatch) -> None:
    import neme.io.mcap as m

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(m.os, "fsync", boom)
    with pytest.raises(OSError, match="disk full"):
        write_recording(tmp_path / "r.mcap", make_recording(30, full=False))
    assert os.listdir(tmp_path) == []


def test_overlapping_ground_truth_refused(tmp_path: Path) -> None:
    rec = make_recording(100, full=False)
    bad = rec.with_segments([Segment(T0, T0 + 0.5, "wave"), Segment(T0 + 0.4, T0 + 0.8, "pick")])
    with pytest.raises(NemeIOError, match="overlap"):
        write_recording(tmp_path / "r.mcap", bad)
    assert not (tmp_path / "r.mcap").exists()


# ---------------------------------------------------------------------------------------
# resampling and the summary
# ---------------------------------------------------------------------------------------
def test_read_resamples_to_10hz(tmp_path: Path) -> None:
    n = 300
    t = T0 + np.arange(n) / 100.0
    tt = t - T0
    walking = np.zeros((n, 3))
    walking[:, 0] = np.floor(tt * 4) / 4  # changes every 0.25 s
    rec = Recording.from_arrays(
        t,
        joints=np.tile(tt[:, None], (1, 21)) * 0.1,
        walking=walking,
        currents=np.tile(np.sin(tt)[:, None], (1, 8)),
    )
    path = write_recording(tmp_path / "r.mcap", rec)
    r10 = read_recording(path)
    assert len(r10) == 30 and r10.rate_hz == 10.0
    g = r10.timestamps - T0
    np.testing.assert_allclose(g, np.arange(30) / 10, atol=1e-6)
    np.testing.assert_allclose(r10.joints[:, 4], 0.1 * g, atol=1e-6)
    np.testing.assert_allclose(r10.currents[:, 0], np.sin(g), atol=1e-4)
    np.testing.assert_allclose(r10.walking[:, 0], np.floor(g * 4 + 1e-6) / 4, atol=1e-9)
    assert r10.meta.extra["resampled"]["source_rate_hz"] == 100.0


def test_recording_info_from_the_summary(tmp_path: Path) -> None:
    rec = make_recording(200)
    path = write_recording(tmp_path / "r.mcap", rec)
    info = recording_info(path)
    assert info["topics"]["/joint_states"]["messages"] == 200
    assert info["topics"]["/joint_states"]["schema"] == "sensor_msgs/msg/JointState"
    assert (
        info["topics"]["/human/skeleton"]["metadata"]["keypoints"] == '["head", "l_hand", "r_hand"]'
    )
    assert info["duration_s"] == pytest.approx(rec.duration_s + 0.01, abs=1e-6)  # last GT event
    assert info["joints"] == list(JOINT_NAMES + LEG_JOINT_NAMES)
    assert info["metadata"]["id"] == "s01_session1" and info["metadata"]["seeds"] == [1, 2]


@pytest.mark.parametrize("layout", ["chunks_without_message_index", "unchunked"])
def test_files_without_message_indexes_or_chunks(tmp_path: Path, layout: str) -> None:
    """Other writers may omit message indexes or chunking: the reader scans records instead."""
    from mcap.writer import IndexType, Writer
    from mcap_ros2._dynamic import serialize_dynamic

    path = tmp_path / f"{layout}.mcap"
    enc = serialize_dynamic("sensor_msgs/msg/JointState", MSGDEFS["sensor_msgs/msg/JointState"])
    enc = enc["sensor_msgs/msg/JointState"]
    with open(path, "wb") as f:
        w = Writer(
            f,
            index_types=IndexType.CHUNK if layout.startswith("chunks") else IndexType.NONE,
            use_chunking=layout.startswith("chunks"),
            chunk_size=2000,
        )
        w.start("ros2", "test")
        sid = w.register_schema(
            "sensor_msgs/msg/JointState", "ros2msg", MSGDEFS["sensor_msgs/msg/JointState"].encode()
        )
        cid = w.register_channel("/joint_states", "cdr", sid)
        for i in range(50):
            ns = 5 * 10**9 + i * 10_000_000
            w.add_message(
                cid,
                ns,
                enc(
                    {
                        "header": {"stamp": _stamp(ns)},
                        "name": list(JOINT_NAMES),
                        "position": [i / 10 + k / 100 for k in range(21)],
                    }
                ),
                ns,
            )
        w.finish()
    rec = read_recording(path, resample=False, fill_missing=True)
    assert len(rec) == 50
    np.testing.assert_allclose(rec.joints[:, 3], np.arange(50) / 10 + 0.03)
    np.testing.assert_allclose(rec.timestamps, 5 + np.arange(50) / 100, atol=1e-9)
