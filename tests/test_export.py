"""Exporting a labelled recording: a new MCAP with every source record plus the labels."""

from __future__ import annotations

import hashlib
import json
import os
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_ros2.decoder import DecoderFactory

from neme.io import RecordingExistsError
from neme.io.atomic import TargetExistsError
from neme.io.export import (
    METADATA_LABELS,
    TOPIC_LABELS,
    ExportError,
    boundary_events,
    export_labels,
    export_recording,
    read_exported_labels,
)
from neme.io.interchange import read_labels
from neme.io.labels import LabelStore
from neme.io.mcap import _to_ns, read_recording, write_recording
from neme.recording import JOINT_NAMES, LEG_JOINT_NAMES, Channel, Recording, Segment

T0 = 1_700_000_000.0
N, RATE = 600, 100.0

LABELS = [
    Segment(T0 + 0.5, T0 + 2.0, "wave", "human", "ana", "2026-01-01T00:00:00Z"),
    Segment(T0 + 2.0, T0 + 3.25, "pick", "model", "nemeA@12", "2026-01-02T00:00:00Z", 0.9),
    Segment(T0 + 4.0, T0 + 5.5, "still", "human", "bob"),
]


def make_recording() -> Recording:
    rng = np.random.default_rng(3)
    t = T0 + np.arange(N) / RATE
    extra = {
        "legs": Channel("legs", LEG_JOINT_NAMES, rng.normal(size=(N, 12)), "rad"),
        "joint_velocities": Channel(
            "joint_velocities", JOINT_NAMES, rng.normal(size=(N, 21)), "rad/s"
        ),
        "human": Channel(
            "human",
            tuple(f"{k}.{a}" for k in ("head", "l_hand") for a in "xyz"),
            rng.normal(size=(N, 6)),
            "m",
        ),
        "gaze": Channel("gaze", ("yaw", "pitch"), rng.normal(size=(N, 2)), "rad"),
    }
    return Recording.from_arrays(
        t,
        joints=rng.normal(size=(N, 21)),
        walking=rng.normal(size=(N, 3)),
        currents=rng.normal(size=(N, 8)),
        extra=extra,
        id="s01_session1",
        subject="s01",
        source="synthetic",
        segments=[Segment(t[50], t[200], "wave"), Segment(t[300], t[-1] + 0.01, "walk")],
    )


@pytest.fixture
def source(tmp_path: Path) -> Path:
    path = write_recording(tmp_path / "s01_session1.mcap", make_recording())
    LabelStore(path).save(LABELS, author="ana", expected_version=0, message="first pass")
    return path


def digest(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def messages_by_topic(path: Path) -> dict[str, list[tuple[int, int, int, bytes]]]:
    out: dict[str, list] = defaultdict(list)
    with open(path, "rb") as f:
        for _, ch, m in make_reader(f).iter_messages(log_time_order=False):
            out[ch.topic].append((m.log_time, m.publish_time, m.sequence, bytes(m.data)))
    return dict(out)


def channels(path: Path) -> dict[str, tuple]:
    with open(path, "rb") as f:
        s = make_reader(f).get_summary()
    out = {}
    for c in s.channels.values():
        sc = s.schemas.get(c.schema_id)  # schema id 0: a schemaless channel
        out[c.topic] = (
            c.message_encoding,
            dict(c.metadata),
            *((sc.name, sc.encoding, bytes(sc.data)) if sc is not None else ("", "", b"")),
        )
    return out


def metadata(path: Path) -> dict[str, dict[str, str]]:
    with open(path, "rb") as f:
        return {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}


def test_export_holds_every_source_message_as_it_was_plus_the_labels(source, tmp_path) -> None:
    before = digest(source)
    out = export_recording(source, tmp_path / "out" / "s01_labelled.mcap")
    assert digest(source) == before  # the source is only read
    src, exp = messages_by_topic(source), messages_by_topic(out)
    assert set(exp) == set(src) | {TOPIC_LABELS}
    for topic, msgs in src.items():  # same count, log/publish times, sequence numbers and bytes
        assert exp[topic] == msgs, topic
    src_ch, exp_ch = channels(source), channels(out)
    for topic, desc in src_ch.items():  # schemas and channel metadata copied as they are
        assert exp_ch[topic] == desc, topic
    assert [b for _, b in boundary_events(LABELS)] == ["wave", "pick", "", "still", ""]
    assert [t for t, *_ in exp[TOPIC_LABELS]] == [
        1_700_000_000_000_000_000 + ms * 1_000_000 for ms in (500, 2000, 3250, 4000, 5500)
    ]
    assert exp_ch[TOPIC_LABELS][2:4] == ("std_msgs/msg/String", "ros2msg")
    assert metadata(out)["neme.recording"] == metadata(source)["neme.recording"]
    with open(out, "rb") as f:  # log-time order across topics is kept
        times = [m.log_time for _, _, m in make_reader(f).iter_messages(log_time_order=False)]
    assert times == sorted(times)


def test_every_exported_message_decodes_with_the_ros2_decoder(source, tmp_path) -> None:
    out = export_recording(source, tmp_path / "x.mcap")
    total = sum(len(v) for v in messages_by_topic(out).values())
    with open(out, "rb") as f:
        decoded = list(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert len(decoded) == total
    labels = [msg.data for _, ch, _, msg in decoded if ch.topic == TOPIC_LABELS]
    assert labels == ["wave", "pick", "", "still", ""]
    names = next(msg.name for _, ch, _, msg in decoded if ch.topic == "/joint_states")
    assert list(names[:21]) == list(JOINT_NAMES)


def test_labels_metadata_round_trips_with_provenance(source, tmp_path) -> None:
    out = export_recording(source, tmp_path / "x.mcap")
    md = metadata(out)[METADATA_LABELS]
    assert [Segment.from_dict(d) for d in json.loads(md["segments"])] == LABELS
    assert (md["version"], md["author"], md["message"], md["labels_from"]) == (
        "1",
        "ana",
        "first pass",
        "sidecar",
    )
    assert md["recording_id"] == "s01_session1" and md["recording_file"] == source.name
    st = read_exported_labels(out)
    assert list(st.segments) == LABELS and (st.version, st.author) == (1, "ana")


def test_read_recording_of_the_export_equals_the_source(source, tmp_path) -> None:
    out = export_recording(source, tmp_path / "x.mcap")
    a, b = read_recording(source, resample=False), read_recording(out, resample=False)
    np.testing.assert_array_equal(a.timestamps, b.timestamps)
    assert a.channels.keys() == b.channels.keys()
    for k in a.channels:
        np.testing.assert_array_equal(a.channels[k].data, b.channels[k].data, err_msg=k)
        assert a.channels[k].names == b.channels[k].names
    assert a.segments == b.segments and a.meta == b.meta


def test_export_never_overwrites_the_source_or_an_existing_file(source, tmp_path) -> None:
    before = digest(source)
    for target in (source, source.parent / "." / source.name):
        with pytest.raises(ExportError, match="over itself"):
            export_recording(source, target, overwrite=True)
    link = tmp_path / "link.mcap"
    os.symlink(source, link)
    with pytest.raises(ExportError, match="over itself"):
        export_recording(source, link, overwrite=True)
    assert digest(source) == before
    out = export_recording(source, tmp_path / "x.mcap")
    first = digest(out)
    with pytest.raises(RecordingExistsError, match="overwrite=True"):
        export_recording(source, out, segments=LABELS[:1])
    assert digest(out) == first
    export_recording(source, out, segments=LABELS[:1], overwrite=True)
    assert len(read_exported_labels(out).segments) == 1
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]  # no temp file left


def test_given_segments_no_ground_truth_and_re_export(source, tmp_path) -> None:
    mine = [Segment(T0 + 1.0, T0 + 2.0, "shake", author="eve")]
    out = export_recording(source, tmp_path / "a.mcap", segments=mine, include_ground_truth=False)
    topics = messages_by_topic(out)
    assert "/behaviour/ground_truth" not in topics and "/behaviour/ground_truth" not in channels(
        out
    )
    assert [m[3] for m in topics[TOPIC_LABELS]] == [
        m[3]
        for m in messages_by_topic(export_recording(source, tmp_path / "b.mcap", segments=mine))[
            TOPIC_LABELS
        ]
    ]
    md = metadata(out)[METADATA_LABELS]
    assert (md["labels_from"], md["version"]) == ("given", "")
    assert read_recording(out, resample=False).segments == ()
    # exporting an export replaces its labels instead of adding a second labels topic
    again = export_recording(out, tmp_path / "c.mcap")  # c's sidecar is a's: none -> no labels
    with open(again, "rb") as f:
        summary = make_reader(f).get_summary()
    assert [c.topic for c in summary.channels.values()].count(TOPIC_LABELS) == 1
    assert TOPIC_LABELS not in messages_by_topic(again)
    assert list(metadata(again)).count(METADATA_LABELS) == 1
    assert read_exported_labels(again).segments == ()


def test_records_of_any_kind_are_copied(tmp_path) -> None:
    """A non-ROS file: JSON messages, a schemaless channel, an attachment, no chunk index."""
    src = tmp_path / "other.mcap"
    with open(src, "wb") as f:
        w = Writer(f, use_chunking=False)
        w.start(profile="", library="someone")
        sid = w.register_schema("pose", "jsonschema", b'{"type": "object"}')
        c1 = w.register_channel("/pose", "json", sid, {"frame": "map"})
        c2 = w.register_channel("/raw", "bytes", 0)
        for i in range(5):
            w.add_message(c1, 10 + i, json.dumps({"x": i}).encode(), 20 + i, i)
            w.add_message(c2, 12 + i, bytes([i]), 12 + i, 7)
        w.add_attachment(1, 2, "calib.yaml", "text/yaml", b"k: 1\n")
        w.add_metadata("site", {"lab": "hri"})
        w.finish()
    before = digest(src)
    out = export_recording(src, tmp_path / "x.mcap", segments=[Segment(1.0, 2.0, "walk")])
    assert digest(src) == before
    src_m, out_m = messages_by_topic(src), messages_by_topic(out)
    assert out_m["/pose"] == src_m["/pose"] and out_m["/raw"] == src_m["/raw"]
    assert [m[3] for m in out_m[TOPIC_LABELS]] == [
        b"\x00\x01\x00\x00\x05\x00\x00\x00walk\x00",
        b"\x00\x01\x00\x00\x01\x00\x00\x00\x00",
    ]
    with open(out, "rb") as f:
        r = make_reader(f)
        assert [(a.name, a.media_type, a.data, a.log_time) for a in r.iter_attachments()] == [
            ("calib.yaml", "text/yaml", b"k: 1\n", 2)
        ]
        assert r.get_header().profile == ""
    assert metadata(out)["site"] == {"lab": "hri"}
    assert channels(out)["/pose"][:2] == ("json", {"frame": "map"})


def test_labels_before_the_epoch_are_refused(tmp_path, source) -> None:
    with pytest.raises(ExportError, match="before the epoch"):
        export_recording(source, tmp_path / "x.mcap", segments=[Segment(-2.0, -1.0, "wave")])
    assert not (tmp_path / "x.mcap").exists()


def test_export_labels_writes_every_format(source, tmp_path) -> None:
    paths = export_labels(source, tmp_path / "labels")
    assert {k: p.name for k, p in paths.items()} == {
        "csv": "s01_session1.labels.csv",
        "json": "s01_session1.labels.json",
        "labelstudio": "s01_session1.labelstudio.json",
        "eaf": "s01_session1.eaf",
        "labelstudio_csv": "s01_session1.labelstudio.csv",  # what Label Studio shows
        "labelstudio_config": "s01_session1.labelstudio.xml",
    }
    for fmt in ("csv", "json", "labelstudio", "eaf"):
        p = paths[fmt]
        back = read_labels(p, recording=source)
        if fmt == "eaf":
            assert [(s.behaviour, s.author) for s in back] == [
                (s.behaviour, s.author) for s in LABELS
            ]
            assert all(abs(a.start_s - b.start_s) <= 1e-3 for a, b in zip(back, LABELS))
        else:
            assert back == LABELS, fmt
    with pytest.raises(TargetExistsError, match="nothing was written"):
        export_labels(source, tmp_path / "labels", formats=("csv",))
    assert export_labels(source, tmp_path / "labels", formats=("eaf",), overwrite=True) == {
        "eaf": paths["eaf"]
    }


def _with_camera(source: Path) -> tuple[np.ndarray, np.ndarray]:
    """Give ``source`` a 30 Hz camera stream whose frames show their log number; returns the
    stream's numbers and times."""
    from camera_frames import index_image

    from neme.camera.frames import FrameTable
    from neme.camera.sidecar import write_stream

    numbers = np.arange(170)
    times = T0 + 0.01 + numbers / 30.0 + np.random.default_rng(1).uniform(-3e-3, 3e-3, 170)
    frames = ((k, index_image(int(k))) for k in numbers)
    write_stream(source, "realsense_rgb", frames, FrameTable(times, numbers))
    return numbers, times


def _images(path: Path) -> list[tuple[int, int, str, int]]:
    """(log time, header stamp in ns, format, the number the JPEG shows) of every image."""
    from io import BytesIO

    from camera_frames import read_index
    from PIL import Image

    out = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, _ch, m, msg in reader.iter_decoded_messages(
            topics=["/camera/realsense_rgb/image/compressed"]
        ):
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            img = np.asarray(Image.open(BytesIO(bytes(msg.data))).convert("RGB"))
            out.append((m.log_time, stamp, msg.format, read_index(img)))
    return out


def test_the_export_holds_the_camera_for_foxglove_at_the_native_rate_or_10_hz(source, tmp_path):
    numbers, times = _with_camera(source)
    native = export_recording(source, tmp_path / "native.mcap")
    chans = channels(native)
    enc, meta, schema, schema_enc, _ = chans["/camera/realsense_rgb/image/compressed"]
    assert (enc, schema, schema_enc) == ("cdr", "sensor_msgs/msg/CompressedImage", "ros2msg")
    got = _images(native)
    ns = _to_ns(times).tolist()
    assert [g[3] for g in got] == numbers.tolist()  # every frame, in order, the right image
    assert all(g[0] == n and g[1] == g[0] and g[2] == "jpeg" for g, n in zip(got, ns))
    # 10 Hz: the frame shown at each of the recording's frames (100 Hz here), each once
    ten = export_recording(source, tmp_path / "ten.mcap", camera="10hz")
    rec_t = read_recording(source).timestamps
    want = sorted({int(numbers[times <= t + 1e-4][-1]) for t in rec_t if t >= times[0] - 1e-4})
    assert [g[3] for g in _images(ten)] == want
    # the recording reads as before, and an export without the camera has no image topic
    assert np.array_equal(read_recording(native).channels["joints"].data,
                          read_recording(source).channels["joints"].data)  # fmt: skip
    bare = export_recording(source, tmp_path / "bare.mcap", camera=None)
    assert "/camera/realsense_rgb/image/compressed" not in channels(bare)
    # an export of the export keeps its images as they are (copied like every message)
    again = export_recording(native, tmp_path / "again.mcap")
    assert [g[3] for g in _images(again)] == numbers.tolist()
