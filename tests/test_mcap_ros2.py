"""Files from ``write_recording`` are ROS 2 bags: what Foxglove, ``ros2 bag`` and mcap_ros2 need.

Every message is decoded with mcap_ros2 (an independent CDR decoder driven by the stored
``.msg`` schemas) and compared with what was written; the ``ros2`` profile's header, schema and
channel requirements are checked, and so are the summary, statistics, chunk and message indexes
that Foxglove and rosbag2 seek with.
"""

from __future__ import annotations

import re
import struct
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Chunk, MessageIndex
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from neme.io.cdr import MSGDEFS
from neme.io.mcap import write_recording
from neme.recording import CURRENT_NAMES, JOINT_NAMES, LEG_JOINT_NAMES, Channel, Recording, Segment

T0 = 1_700_000_000.0
RATE = 100.0
KEYPOINTS = ("head", "l_hand", "r_hand", "pelvis")
ARM_JOINTS = tuple(j for j in JOINT_NAMES if j.startswith(("l_", "r_")))
EXTRA = {"gaze": ("yaw", "pitch"), "wrench_l": ("fx", "fy", "fz", "tx", "ty", "tz")}

#: ROS 2 topic names: absolute, tokens of [A-Za-z0-9_] not starting with a digit, no "//".
ROS2_TOPIC = re.compile(r"^(/[A-Za-z_][A-Za-z0-9_]*)+$")


def expected_ns(t: np.ndarray) -> list[int]:
    """Seconds to integer nanoseconds, integer and fractional parts apart (the file's rule)."""
    whole = np.floor(t)
    return [int(w) * 10**9 + int(round((x - w) * 1e9)) for w, x in zip(whole, t)]


def recording(n: int, *, full: bool, seed: int = 3) -> Recording:
    """A recording with every topic type (``full``), or only the three required channels."""
    rng = np.random.default_rng(seed)
    t = T0 + np.arange(n) / RATE
    extra: dict[str, Channel] = {}
    if full:
        extra["legs"] = Channel("legs", LEG_JOINT_NAMES, rng.normal(size=(n, 12)), "rad")
        extra["joint_velocities"] = Channel(
            "joint_velocities", ARM_JOINTS, rng.normal(size=(n, len(ARM_JOINTS))), "rad/s"
        )
        extra["human"] = Channel(
            "human",
            tuple(f"{k}.{a}" for k in KEYPOINTS for a in "xyz"),
            rng.normal(size=(n, 3 * len(KEYPOINTS))),
            "m",
        )
        for name, cols in EXTRA.items():
            extra[name] = Channel(name, cols, rng.normal(size=(n, len(cols))), "")
    segments = [
        Segment(t[10], t[n // 3], "wave"),
        Segment(t[n // 3], t[n // 2], "pick_walk"),
        Segment(t[2 * n // 3], t[-1] + 1 / RATE, "still"),
    ]
    return Recording.from_arrays(
        t,
        joints=rng.normal(size=(n, 21)),
        walking=rng.normal(size=(n, 3)),
        currents=rng.normal(size=(n, 8)),
        extra=extra,
        segments=segments,
        id="ros2_check",
        subject="s01",
        source="test",
    )


@pytest.fixture(scope="module")
def full_file(tmp_path_factory) -> tuple[Path, Recording]:
    rec = recording(300, full=True)
    path = tmp_path_factory.mktemp("ros2") / "full.mcap"
    write_recording(path, rec, chunk_size=32 * 1024)  # several chunks, to check the indexes
    return path, rec


@pytest.fixture(scope="module")
def minimal_file(tmp_path_factory) -> tuple[Path, Recording]:
    rec = recording(120, full=False, seed=4)
    path = tmp_path_factory.mktemp("ros2") / "minimal.mcap"
    write_recording(path, rec, compression="lz4")
    return path, rec


def decoded(path: Path, **kwargs):
    """(channel, message, decoded ROS 2 message) of the file, decoded by mcap_ros2."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, ros_msg in reader.iter_decoded_messages(**kwargs):
            yield channel, message, ros_msg


def stamp_ns(header) -> int:
    return header.stamp.sec * 10**9 + header.stamp.nanosec


def ground_truth_events(rec: Recording) -> list[tuple[int, str]]:
    """(log time, data) of the boundary messages: a name at each start, "" after a gap/the end."""
    events: list[tuple[float, str]] = []
    end = None
    for s in sorted(rec.segments, key=lambda s: s.start_s):
        if end is not None and s.start_s - end > 1e-9:
            events.append((end, ""))
        events.append((s.start_s, s.behaviour))
        end = s.end_s
    events.append((end, ""))
    return list(zip(expected_ns(np.array([e[0] for e in events])), [e[1] for e in events]))


# ---------------------------------------------------------------------------------------
# every message decodes with mcap_ros2 to what was written
# ---------------------------------------------------------------------------------------
def test_every_message_of_every_topic_type_decodes_to_what_was_written(full_file) -> None:
    path, rec = full_file
    ns = expected_ns(rec.timestamps)
    n = len(rec)
    names = list(JOINT_NAMES + LEG_JOINT_NAMES)
    counts: dict[str, int] = {}
    gt: list[tuple[int, str]] = []
    for channel, message, m in decoded(path):
        topic = channel.topic
        i = counts.get(topic, 0)
        counts[topic] = i + 1
        assert message.publish_time == message.log_time, topic
        assert message.sequence == i, topic  # per-topic sequence numbers
        if topic == "/behaviour/ground_truth":
            gt.append((message.log_time, m.data))
            continue
        assert message.log_time == ns[i], (topic, i)
        if topic == "/joint_states":
            assert stamp_ns(m.header) == ns[i] and m.header.frame_id == ""
            assert list(m.name) == names
            np.testing.assert_array_equal(
                m.position, np.r_[rec.joints[i], rec.channels["legs"].data[i]]
            )
            vel = np.asarray(m.velocity)
            assert len(vel) == len(names)
            for j, joint in enumerate(names):  # velocities where recorded, NaN elsewhere
                if joint in ARM_JOINTS:
                    assert vel[j] == rec.channels["joint_velocities"].column(joint)[i], joint
                else:
                    assert np.isnan(vel[j]), joint
            assert list(m.effort) == []
        elif topic == "/motor_currents":
            assert stamp_ns(m.header) == ns[i] and m.header.frame_id == ""
            assert list(m.name) == list(CURRENT_NAMES)
            assert list(m.position) == [] and list(m.velocity) == []
            np.testing.assert_array_equal(m.effort, rec.currents[i])
        elif topic == "/walking/command":
            assert (m.linear.x, m.linear.y, m.angular.z) == tuple(rec.walking[i])
            assert (m.linear.z, m.angular.x, m.angular.y) == (0.0, 0.0, 0.0)
        elif topic == "/human/skeleton":
            assert stamp_ns(m.header) == ns[i] and m.header.frame_id == "root_link"
            hum = rec.channels["human"]
            assert len(m.poses) == len(KEYPOINTS)
            for k, kp in enumerate(KEYPOINTS):
                p = m.poses[k]
                assert (p.position.x, p.position.y, p.position.z) == tuple(
                    hum.column(f"{kp}.{a}")[i] for a in "xyz"
                ), kp
                assert (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w) == (
                    0,
                    0,
                    0,
                    1,
                )
        elif topic.startswith("/neme/"):
            name = topic[len("/neme/") :]
            np.testing.assert_array_equal(m.data, rec.channels[name].data[i])
            (dim,) = m.layout.dim
            assert (dim.label, dim.size, dim.stride) == (name, len(EXTRA[name]), len(EXTRA[name]))
            assert m.layout.data_offset == 0
        else:
            pytest.fail(f"unexpected topic {topic}")
    assert counts == {
        "/joint_states": n,
        "/motor_currents": n,
        "/walking/command": n,
        "/human/skeleton": n,
        "/neme/gaze": n,
        "/neme/wrench_l": n,
        "/behaviour/ground_truth": len(gt),
    }
    assert gt == ground_truth_events(rec)
    assert [b for _, b in gt] == ["wave", "pick_walk", "", "still", ""]


def test_joint_states_without_velocities_have_empty_velocity_arrays(minimal_file) -> None:
    path, rec = minimal_file
    ns = expected_ns(rec.timestamps)
    k = 0
    for _, message, m in decoded(path, topics=["/joint_states"]):
        assert list(m.name) == list(JOINT_NAMES)
        np.testing.assert_array_equal(m.position, rec.joints[k])
        assert list(m.velocity) == [] and list(m.effort) == []
        assert stamp_ns(m.header) == message.log_time == ns[k]
        k += 1
    assert k == len(rec)
    with open(path, "rb") as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert topics == {
        "/joint_states",
        "/motor_currents",
        "/walking/command",
        "/behaviour/ground_truth",
    }


def test_messages_are_in_log_time_order_in_the_file(full_file) -> None:
    """rosbag2 plays in file order by default: the file must already be in log-time order."""
    path, _ = full_file
    with open(path, "rb") as f:
        times = [m.log_time for _, _, m in make_reader(f).iter_messages(log_time_order=False)]
    assert times == sorted(times)


# ---------------------------------------------------------------------------------------
# the ros2 profile: header, schemas, channels
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("which", ["full_file", "minimal_file"])
def test_header_schemas_and_channels_follow_the_ros2_profile(which, request) -> None:
    path, _ = request.getfixturevalue(which)
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
    assert summary is not None
    for schema in summary.schemas.values():
        assert schema.encoding == "ros2msg"
        assert re.fullmatch(r"[a-z_]+/msg/[A-Z][A-Za-z0-9]*", schema.name), schema.name
        assert schema.data.decode() == MSGDEFS[schema.name]  # the concatenated .msg definitions
    assert len({s.name for s in summary.schemas.values()}) == len(summary.schemas)  # no duplicates
    for channel in summary.channels.values():
        assert channel.message_encoding == "cdr", channel.topic
        assert channel.schema_id in summary.schemas, channel.topic
        assert ROS2_TOPIC.match(channel.topic), channel.topic  # ros2 bag play can publish it
        # required by the ros2 profile; "" = no recorded QoS offer, players use their default
        assert channel.metadata["offered_qos_profiles"] == "", channel.topic
        assert all(isinstance(k, str) and isinstance(v, str) for k, v in channel.metadata.items())


# ---------------------------------------------------------------------------------------
# summary, statistics and indexes (what Foxglove and rosbag2 seek with)
# ---------------------------------------------------------------------------------------
def footer(path: Path) -> tuple[int, int]:
    """(summary_start, summary_offset_start) from the footer record before the closing magic."""
    data = path.read_bytes()
    assert data[-8:] == b"\x89MCAP0\r\n"
    opcode, length, summary_start, offset_start, _crc = struct.unpack("<BQQQI", data[-8 - 29 : -8])
    assert (opcode, length) == (0x02, 20)
    return summary_start, offset_start


def test_summary_statistics_and_message_indexes_are_complete(full_file) -> None:
    path, rec = full_file
    summary_start, offset_start = footer(path)
    assert summary_start > 0 and offset_start > summary_start  # a summary and its offsets
    per_topic: dict[str, list[int]] = {}
    for channel, message, _ in decoded(path, log_time_order=False):
        per_topic.setdefault(channel.topic, []).append(message.log_time)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    st = summary.statistics
    assert st is not None
    topic_of = {cid: c.topic for cid, c in summary.channels.items()}
    assert st.message_count == sum(len(v) for v in per_topic.values())
    assert {topic_of[c]: k for c, k in st.channel_message_counts.items()} == {
        t: len(v) for t, v in per_topic.items()
    }
    assert st.channel_count == len(summary.channels) and st.schema_count == len(summary.schemas)
    assert st.message_start_time == min(min(v) for v in per_topic.values())
    assert st.message_end_time == max(max(v) for v in per_topic.values())
    assert st.metadata_count == 1 and [m.name for m in summary.metadata_indexes] == [
        "neme.recording"
    ]
    assert st.chunk_count == len(summary.chunk_indexes) > 1
    # every chunk is indexed with a message index per channel it holds
    for ci in summary.chunk_indexes:
        assert ci.message_index_offsets and ci.message_index_length > 0
        assert ci.message_start_time <= ci.message_end_time
    # the message index records list every message of every chunk
    indexed = 0
    chunks = 0
    with open(path, "rb") as f:
        for record in StreamReader(f, emit_chunks=True).records:
            if isinstance(record, Chunk):
                chunks += 1
            elif isinstance(record, MessageIndex):
                indexed += len(record.records)
                assert [t for t, _ in record.records] == sorted(t for t, _ in record.records)
    assert chunks == st.chunk_count and indexed == st.message_count


def test_time_range_reads_seek_through_the_indexes(full_file) -> None:
    path, rec = full_file
    ns = expected_ns(rec.timestamps)
    start, end = ns[100], ns[180]
    got = [
        message.log_time
        for _, message, _ in decoded(
            path, topics=["/joint_states"], starting_at=start, ending_before=end
        )
    ]
    assert got == ns[100:180]
    backwards = [
        message.log_time
        for _, message, _ in decoded(path, topics=["/walking/command"], reverse=True)
    ]
    assert backwards == ns[::-1]
