"""The label sidecar: versioned, atomic, conflict-safe, never touching the recording."""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from neme.io.labels import (
    CorruptLabelsError,
    LabelConflictError,
    LabelError,
    LabelMismatchError,
    LabelStore,
    OverlapError,
    labels_to_csv,
    labels_to_json,
    sidecar_path,
)
from neme.io.mcap import write_recording
from neme.recording import Recording, Segment


@pytest.fixture
def recording(tmp_path: Path) -> Path:
    n = 200
    rec = Recording.from_arrays(
        1.7e9 + np.arange(n) / 10,
        joints=np.zeros((n, 21)),
        walking=np.zeros((n, 3)),
        currents=np.zeros((n, 8)),
        id="s01",
    )
    return write_recording(tmp_path / "s01.mcap", rec)


def digest(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


SEGS = [
    Segment(1.0, 3.0, "wave", "human", "ana", "2026-01-01T00:00:00Z"),
    Segment(4.0, 6.5, "pick", "model", "nemeA@12", "2026-01-02T00:00:00Z", 0.8),
]


def test_no_sidecar_is_an_empty_state(recording: Path) -> None:
    st = LabelStore(recording).load()
    assert st.version == 0 and st.segments == ()
    assert not sidecar_path(recording).exists()


def test_save_load_round_trip_with_provenance(recording: Path) -> None:
    store = LabelStore(recording)
    st = store.save(SEGS, author="ana", expected_version=0, message="first pass")
    assert store.path == recording.with_name("s01.mcap.labels.json")
    back = LabelStore(recording).load()
    assert back == st
    assert back.segments == tuple(SEGS) and back.author == "ana" and back.message == "first pass"
    doc = json.loads(store.path.read_text())
    assert doc["format"] == "neme.labels" and doc["recording_id"] == "s01"
    assert doc["recording"]["size"] == recording.stat().st_size


def test_version_increments_and_history_keeps_every_state(recording: Path) -> None:
    store = LabelStore(recording)
    for v in range(1, 4):
        st = store.save(SEGS[: v % 2 + 1], author=f"u{v}", expected_version=v - 1, message=f"m{v}")
        assert st.version == v
    hist = store.history()
    assert [h.version for h in hist] == [1, 2, 3]
    assert [h.author for h in hist] == ["u1", "u2", "u3"]
    assert [len(h.segments) for h in hist] == [2, 1, 2]


def test_concurrent_edit_is_a_conflict_and_loses_nothing(recording: Path) -> None:
    a, b = LabelStore(recording), LabelStore(recording)
    a.save(SEGS[:1], author="ana", expected_version=0)
    va, vb = a.load().version, b.load().version  # both open version 1
    a.save(SEGS, author="ana", expected_version=va)
    with pytest.raises(LabelConflictError, match="version 2 by ana") as e:
        b.save([Segment(10.0, 11.0, "still")], author="bob", expected_version=vb)
    assert e.value.current_version == 2 and e.value.expected_version == 1
    now = b.load()
    assert now.version == 2 and now.segments == tuple(SEGS)  # ana's work is intact
    b.save([*now.segments, Segment(10.0, 11.0, "still")], author="bob", expected_version=2)
    assert len(a.load().segments) == 3


def test_overlapping_segments_are_refused_naming_both(recording: Path) -> None:
    store = LabelStore(recording)
    store.save(SEGS, author="ana", expected_version=0)
    before = store.path.read_bytes()
    with pytest.raises(OverlapError, match=r"wave \[1\.000, 3\.000\).*shake \[2\.500, 4\.000\)"):
        store.save([SEGS[0], Segment(2.5, 4.0, "shake")], author="ana", expected_version=1)
    assert store.path.read_bytes() == before
    store.save(
        [SEGS[0], Segment(3.0, 4.0, "shake")], author="ana", expected_version=1
    )  # touching is fine


def test_restore_an_earlier_version_as_a_new_version(recording: Path) -> None:
    store = LabelStore(recording)
    store.save(SEGS, author="ana", expected_version=0)
    store.save([], author="bob", expected_version=1, message="cleared by mistake")
    st = store.restore(1, author="ana", expected_version=2)
    assert st.version == 3 and st.segments == tuple(SEGS) and "restore version 1" in st.message
    assert [h.version for h in store.history()] == [1, 2, 3]
    assert store.history()[1].segments == ()
    with pytest.raises(LabelError, match="no saved version 9"):
        store.restore(9, author="ana", expected_version=3)
    with pytest.raises(LabelConflictError):
        store.restore(1, author="ana", expected_version=1)


def test_failed_write_leaves_the_old_sidecar_intact(recording: Path, monkeypatch) -> None:
    store = LabelStore(recording)
    store.save(SEGS, author="ana", expected_version=0)
    before = store.path.read_bytes()

    def boom(src, dst):
        raise OSError("power cut")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="power cut"):
        store.save([], author="ana", expected_version=1)
    monkeypatch.undo()
    assert store.path.read_bytes() == before
    assert store.load().version == 1
    leftovers = [p for p in os.listdir(recording.parent) if p.endswith(".tmp")]
    assert leftovers == []


def test_corrupted_sidecar_is_reported_and_never_overwritten(recording: Path) -> None:
    store = LabelStore(recording)
    store.save(SEGS, author="ana", expected_version=0)
    store.path.write_text('{"format": "neme.labels", "version": 1, "segm')
    broken = store.path.read_bytes()
    with pytest.raises(CorruptLabelsError, match="s01.mcap.labels.json"):
        store.load()
    with pytest.raises(CorruptLabelsError, match="move it aside"):
        store.save([], author="ana", expected_version=1)
    assert store.path.read_bytes() == broken
    store.path.rename(store.path.with_suffix(".broken"))
    assert store.load().version == 0


def test_sidecar_of_another_recording_is_detected(recording: Path, tmp_path: Path) -> None:
    store = LabelStore(recording)
    store.save(SEGS, author="ana", expected_version=0)
    recording.write_bytes(recording.read_bytes()[:-10] + b"0123456789")  # the file was replaced
    with pytest.raises(LabelMismatchError, match="different file"):
        store.load()
    assert LabelStore(recording, verify=False).load().version == 1


def test_source_recording_is_byte_identical_after_label_operations(recording: Path) -> None:
    before, mtime = digest(recording), recording.stat().st_mtime_ns
    store = LabelStore(recording)
    store.save(SEGS, author="ana", expected_version=0)
    store.save(SEGS[:1], author="ana", expected_version=1)
    store.restore(1, author="ana", expected_version=2)
    store.history()
    with pytest.raises(OverlapError):
        store.save(SEGS + [Segment(2.0, 5.0, "walk")], author="ana", expected_version=3)
    assert digest(recording) == before and recording.stat().st_mtime_ns == mtime


def test_exports(recording: Path, tmp_path: Path) -> None:
    st = LabelStore(recording).save(SEGS, author="ana", expected_version=0)
    df = pd.read_csv(io.StringIO(labels_to_csv(st)))
    assert list(df.columns) == [
        "start_s",
        "end_s",
        "behaviour",
        "source",
        "author",
        "created",
        "confidence",
    ]
    assert df["behaviour"].tolist() == ["wave", "pick"] and df["end_s"].tolist() == [3.0, 6.5]
    assert np.isnan(df["confidence"][0]) and df["confidence"][1] == 0.8
    out = tmp_path / "labels.json"
    labels_to_json(st, out)
    assert [Segment.from_dict(d) for d in json.loads(out.read_text())] == SEGS
