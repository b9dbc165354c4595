"""The app's data catalog and annotation sessions, on real MCAP recordings in a data root."""

from __future__ import annotations

import copy
import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest

from app.annotate import AnnotationError, AnnotationSession
from app.catalog import DataRoot, DataRootError, UnknownCheckpointError, UnknownRecordingError
from neme.io.labels import LabelStore
from neme.io.mcap import write_recording
from neme.recording import Recording, Segment

N = 200  # 20 s at 10 Hz
T0 = 1.7e9


def _recording(rid: str, segments=()) -> Recording:
    t = T0 + np.arange(N) / 10.0
    rng = np.random.default_rng(0)
    return Recording.from_arrays(
        t,
        joints=rng.normal(0, 0.1, (N, 21)),
        walking=np.zeros((N, 3)),
        currents=np.zeros((N, 8)),
        id=rid,
        subject="s01",
        segments=segments,
    )


@pytest.fixture
def root(tmp_path: Path) -> Path:
    (tmp_path / "recordings").mkdir()
    gt = [
        Segment(T0 + 0.0, T0 + 8.0, "still", author="synthetic ground truth"),
        Segment(T0 + 8.0, T0 + 20.0, "wave", author="synthetic ground truth"),
    ]
    write_recording(tmp_path / "recordings" / "b.mcap", _recording("s02_session1", gt))
    write_recording(tmp_path / "recordings" / "a.mcap", _recording("s01_session1"))
    return tmp_path


@pytest.fixture
def data(root: Path) -> DataRoot:
    return DataRoot(root)


def open_session(
    data: DataRoot, author: str = "ana", rid: str = "s01_session1", **kw
) -> AnnotationSession:
    return AnnotationSession().open(data, rid, author, **kw)


# catalog --------------------------------------------------------------------------------------
def test_catalog_lists_recordings_by_id_with_duration_and_no_progress(data: DataRoot) -> None:
    entries = data.recordings()
    assert [e.id for e in entries] == ["s01_session1", "s02_session1"]
    e = entries[0]
    assert e.path.name == "a.mcap" and e.subject == "s01"
    assert e.duration_s == pytest.approx(19.9) and e.frames == N
    assert (e.progress, e.version, e.last_editor, e.last_saved) == (0.0, 0, "", "")
    table = data.table()
    assert list(table["id"]) == ["s01_session1", "s02_session1"]
    assert list(table["progress (%)"]) == [0.0, 0.0]
    assert data.read("s01_session1").meta.id == "s01_session1"
    assert data.read("s01_session1") is data.read("s01_session1")  # cached


def test_recordings_are_chosen_by_id_never_by_path(data: DataRoot, root: Path) -> None:
    for bad in [
        "../x",
        "/etc/passwd",
        str(root / "recordings" / "a.mcap"),
        "a.mcap",
        "a",
        "",
        "recordings/a.mcap",
    ]:
        with pytest.raises(UnknownRecordingError) as e:
            data.path_of(bad)
        assert "s01_session1, s02_session1" in str(e.value)
        with pytest.raises(UnknownRecordingError):
            AnnotationSession().open(data, bad, "ana")
    assert data.path_of("s01_session1") == root / "recordings" / "a.mcap"
    with pytest.raises(DataRootError, match="does not exist"):
        DataRoot(root / "nowhere")


def test_an_id_follows_its_file_when_files_are_added_renamed_or_rewritten(
    data: DataRoot, root: Path
) -> None:
    folder = root / "recordings"
    assert data.path_of("s01_session1") == folder / "a.mcap"
    (folder / "a.mcap").rename(folder / "c.mcap")  # renamed: the id follows
    assert data.path_of("s01_session1") == folder / "c.mcap"
    assert data.read("s01_session1").meta.id == "s01_session1"
    write_recording(folder / "d.mcap", _recording("s01_session1"))  # a second file, same id
    with pytest.raises(UnknownRecordingError):
        data.path_of("s01_session1")  # listed by file names now
    assert data.path_of("d") == folder / "d.mcap"
    (folder / "d.mcap").unlink()
    tmp = folder / ".c.tmp"  # rewritten in place (atomically) with another id
    write_recording(tmp, _recording("s09_session1"))
    tmp.replace(folder / "c.mcap")
    with pytest.raises(UnknownRecordingError):
        data.path_of("s01_session1")
    assert data.read("s09_session1").meta.id == "s09_session1"


def test_data_root_is_shared_when_state_is_copied(data: DataRoot) -> None:
    assert copy.deepcopy(data) is data
    fresh = copy.deepcopy(AnnotationSession())  # a Gradio state's initial value is deep-copied
    assert not fresh.is_open and fresh.as_payload()["segments"] == []


# editing and saving -----------------------------------------------------------------------------
def test_an_edit_is_saved_at_once_and_progress_follows(data: DataRoot, root: Path) -> None:
    s = open_session(data)
    assert s.version == 0 and s.segments == () and "no labels yet" in s.status
    assert s.add(2.04, 6.0, "wave") is True  # seconds from the first frame, snapped
    assert s.version == 1 and s.status.startswith("saved v1 ") and s.status.endswith(" by ana")
    disk = LabelStore(root / "recordings" / "a.mcap").load()
    assert disk.version == 1 and disk.author == "ana"
    (seg,) = disk.segments
    assert seg.start_s - T0 == pytest.approx(2.0) and seg.end_s - T0 == pytest.approx(6.0)
    assert (seg.behaviour, seg.source, seg.author) == ("wave", "human", "ana")
    e = data.recordings()[0]
    assert e.progress == pytest.approx(40 / N) and e.version == 1 and e.last_editor == "ana"
    assert e.last_saved == disk.saved_at
    assert s.add(10.0, 20.0, "walk")  # up to the end of the last frame
    assert data.recordings()[0].progress == pytest.approx(140 / N)
    assert s.coverage == pytest.approx(140 / N)


def test_refused_edits_keep_the_labels_and_say_why(data: DataRoot) -> None:
    s = open_session(data)
    s.add(2.0, 6.0, "wave")
    assert s.add(5.0, 8.0, "shake") is False
    assert s.status_kind == "refused"
    assert "overlaps wave [2.0, 6.0) s (segment 0)" in s.status
    assert s.version == 1 and len(s.segments) == 1
    assert s.add(3.0, 4.0, "dance") is False and "unknown behaviour 'dance'" in s.status
    assert s.add(1e9, 1e9 + 1, "walk") is False and "outside the recording" in s.status
    assert s.delete(5) is False and "no segment 5" in s.status


def test_every_edit_kind_is_saved_with_a_message(data: DataRoot, root: Path) -> None:
    s = open_session(data)
    assert s.add(1.0, 5.0, "wave")
    assert s.split(0, 3.0)
    assert s.relabel(1, "shake")
    assert s.set_bounds(1, 3.0, 7.25, snap=False)
    assert s.segments[1].end_s - T0 == pytest.approx(7.25)
    assert s.merge(0, 1)
    assert [x.behaviour for x in s.segments] == ["wave"]
    assert s.segment_at(4.0) == 0 and s.segment_at(9.0) is None
    assert s.delete(0)
    assert s.segments == () and s.version == 6
    history = LabelStore(root / "recordings" / "a.mcap").history()
    assert [h.version for h in history] == [1, 2, 3, 4, 5, 6]
    assert history[1].message.startswith("split wave")
    assert history[-1].message.startswith("delete wave")


def test_undo_and_redo_are_saved(data: DataRoot, root: Path) -> None:
    s = open_session(data)
    s.add(1.0, 2.0, "wave")
    s.add(3.0, 4.0, "pick")
    assert s.undo()
    store = LabelStore(root / "recordings" / "a.mcap")
    assert [x.behaviour for x in store.load().segments] == ["wave"]
    assert store.load().version == 3 and store.load().message == "undo"
    assert s.redo()
    assert [x.behaviour for x in store.load().segments] == ["wave", "pick"]
    assert s.undo() and s.undo()
    assert store.load().segments == () and s.undo() is False and "nothing to undo" in s.status
    s.add(5.0, 6.0, "walk")  # a new edit clears redo
    assert s.redo() is False and not s.as_payload()["can_redo"]
    assert [x.behaviour for x in store.load().segments] == ["walk"]


def test_concurrent_sessions_conflict_and_nothing_is_lost(data: DataRoot, root: Path) -> None:
    ana, bob = open_session(data, "ana"), open_session(data, "bob")
    assert ana.add(1.0, 3.0, "wave")  # v1
    assert bob.add(5.0, 7.0, "pick")  # applied in memory, but bob started from v0
    assert bob.status_kind == "conflict" and bob.status.startswith("conflict:")
    assert "version 1" in bob.status and "ana" in bob.status
    assert "reload" in bob.status and "overwrite" in bob.status
    assert bob.dirty and [x.behaviour for x in bob.segments] == ["pick"]  # kept in memory
    store = LabelStore(root / "recordings" / "a.mcap")
    assert [x.behaviour for x in store.load().segments] == ["wave"]  # nothing of ana's lost
    assert bob.as_payload()["conflict"] == {
        "their_version": 1,
        "their_author": "ana",
        "their_saved_at": store.load().saved_at,
    }
    assert bob.overwrite()
    assert bob.version == 2 and not bob.dirty and bob.conflict is None
    hist = store.history()
    assert [[x.behaviour for x in h.segments] for h in hist] == [["wave"], ["pick"]]
    assert hist[-1].author == "bob" and "overwrite version 1 by ana" in hist[-1].message
    # ana is now behind: her next edit conflicts; she reloads and takes bob's labels
    assert ana.add(10.0, 12.0, "walk") and ana.status_kind == "conflict" and ana.dirty
    assert ana.reload() and ana.version == 2 and not ana.dirty
    assert [x.behaviour for x in ana.segments] == ["pick"]
    assert "one undo away" in ana.status and ana.history.can_undo
    assert ana.add(10.0, 12.0, "walk") and ana.version == 3


def test_first_open_starts_empty_unless_asked_for_ground_truth(data: DataRoot, root: Path) -> None:
    s = open_session(data, rid="s02_session1")
    assert s.segments == () and s.version == 0
    g = open_session(data, rid="s02_session1", start_from_ground_truth=True)
    assert [x.behaviour for x in g.segments] == ["still", "wave"] and g.version == 1
    disk = LabelStore(root / "recordings" / "b.mcap").load()
    assert disk.version == 1 and "ground truth" in disk.message
    assert data.recordings()[1].progress == pytest.approx(1.0)
    # once labels exist, the option does not replace them
    again = open_session(data, rid="s02_session1", start_from_ground_truth=True)
    assert again.version == 1 and again.status.startswith("opened v1")


def test_export_json_and_csv(data: DataRoot) -> None:
    s = open_session(data)
    s.add(1.0, 2.0, "wave")
    s.add(4.0, 6.0, "pick_walk")
    j = s.export("json")
    assert j.name == f"s01_session1.v{s.version}.labels.json"
    items = json.loads(j.read_text())
    assert [(d["behaviour"], d["author"], d["source"]) for d in items] == [
        ("wave", "ana", "human"),
        ("pick_walk", "ana", "human"),
    ]
    assert items[0]["start_s"] == s.segments[0].start_s
    c = s.export("CSV")
    assert c.name == f"s01_session1.v{s.version}.labels.csv"
    rows = list(csv.DictReader(io.StringIO(c.read_text())))
    assert [r["behaviour"] for r in rows] == ["wave", "pick_walk"]
    assert float(rows[1]["end_s"]) == s.segments[1].end_s  # the recording's clock
    assert (rows[1]["start_rel_s"], rows[1]["end_rel_s"]) == ("4.000", "6.000")  # as shown
    with pytest.raises(AnnotationError, match="formats: json, csv"):
        s.export("xlsx")


def test_payload_is_json_ready_and_relative_to_the_first_frame(data: DataRoot) -> None:
    s = open_session(data)
    s.add(1.0, 2.0, "wave")
    p = s.as_payload()
    json.dumps(p)
    (seg,) = p["segments"]
    assert seg["start"] == pytest.approx(1.0) and seg["end"] == pytest.approx(2.0)
    assert seg["colour"] == "#1f77b4" and seg["source"] == "human" and seg["author"] == "ana"
    assert p["version"] == 1 and p["status"] == s.status and p["frames"] == N
    assert p["frame_period_s"] == pytest.approx(0.1) and p["can_undo"]
    assert [b["hotkey"] for b in p["behaviours"]] == list("1234567")
    with pytest.raises(AnnotationError, match="author"):
        AnnotationSession().open(data, "s01_session1", "  ")


# NeME suggestions -------------------------------------------------------------------------------
@pytest.fixture
def checkpoint(root: Path) -> Path:
    from neme.behaviours import NAMES
    from neme.classifier.models import ModelConfig, build_model, save_checkpoint
    from neme.classifier.train import CHECKPOINT_KIND
    from neme.recording import ACTION_NAMES

    config = ModelConfig("lstm", hidden=8, window=4)
    extra = {
        "kind": CHECKPOINT_KIND,
        "features": list(ACTION_NAMES),
        "behaviours": list(NAMES),
        "window": 4,
        "normalisation": {"mean": [0.0] * 24, "std": [1.0] * 24},
    }
    return save_checkpoint(root / "neme" / "tiny", build_model(config, seed=0), config, extra)


def test_accepted_suggestions_fill_gaps_only(data: DataRoot, checkpoint: Path) -> None:
    assert data.neme_checkpoints() == [("tiny", checkpoint)]
    s = open_session(data)
    assert s.accept_suggestions() is False and "no suggestions" in s.status
    s.add(4.0, 6.0, "wave")
    assert s.suggest("tiny"), s.status
    assert s.suggestions and all(x.source == "model" and x.author == "tiny" for x in s.suggestions)
    assert s.root.predictions("s01_session1", "tiny") is s.root.predictions("s01_session1", "tiny")
    p = s.as_payload()
    assert p["suggestion_source"] == "tiny" and p["suggestions"]
    assert s.accept_suggestions(2.0, 8.0)
    segs = [(round(x.start_s - T0, 6), round(x.end_s - T0, 6), x.source) for x in s.segments]
    assert [x[:2] for x in segs if x[2] == "human"] == [(4.0, 6.0)]
    model = [x for x in s.segments if x.source == "model"]
    assert model and min(x.start_s for x in model) - T0 == pytest.approx(2.0)
    assert max(x.end_s for x in model) - T0 == pytest.approx(8.0)
    assert s.coverage == pytest.approx(60 / N) and s.version == 2
    assert all(x.author == "tiny (accepted by ana)" for x in model)
    assert s.accept_suggestions(2.0, 8.0) is False and "nothing to accept" in s.status
    with pytest.raises(UnknownCheckpointError, match="known: tiny"):
        data.checkpoint_path("../neme/tiny")
    assert s.suggest("/tmp/elsewhere") is False and "no NeME checkpoint" in s.status
