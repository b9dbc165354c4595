"""Labels out to Label Studio and ELAN and back from the command line, in the shapes those tools
produce (full JSON export, JSON_MIN, CSV, id-only predictions, regions saved by Label Studio's
editor, an .eaf edited in ELAN), with provenance that holds only while a segment is unchanged."""

from __future__ import annotations

import csv
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from neme.cli import main
from neme.io.labels import LabelStore
from neme.io.mcap import write_recording
from neme.recording import Recording, Segment

T0 = 1_700_000_000.0
N, RATE = 1200, 100.0  # a 12 s recording at the logger's 100 Hz

LABELS = [
    Segment(T0 + 1.0, T0 + 3.0, "wave", "human", "ana", "2026-01-01T00:00:00Z"),
    Segment(T0 + 3.0, T0 + 4.5, "pick", "model", "lstm_L32", "2026-01-02T00:00:00Z", 0.87),
    Segment(T0 + 6.5, T0 + 9.0, "still", "human", "bob", "2026-01-03T00:00:00Z"),
]
LS_SAVED = "2026-12-17T10:30:00.000000Z"  # when the Label Studio user saved the annotation


@pytest.fixture
def recording(tmp_path: Path) -> Path:
    t = T0 + np.arange(N) / RATE
    joints = np.sin(np.arange(N)[:, None] / 50.0 + np.arange(21)[None, :])
    rec = Recording.from_arrays(t, joints=joints, walking=np.zeros((N, 3)),
                                currents=np.zeros((N, 8)), id="s01")  # fmt: skip
    path = write_recording(tmp_path / "s01.mcap", rec)
    LabelStore(path).save(LABELS, author="ana", expected_version=0)
    return path


def export(recording: Path, out: Path, fmt: str, *extra: str) -> Path:
    argv = ["export", str(recording), "--out", str(out), "--labels-only", "--formats", fmt]
    assert main([*argv, *extra]) == 0
    return out


def import_labels(recording: Path, labels: Path, *extra: str) -> int:
    return main(["import-labels", str(recording), str(labels), "--author", "dan", *extra])


def current(recording: Path) -> list[tuple]:
    """The sidecar's segments: (behaviour, start and end since t0, source, author, created,
    confidence)."""
    return [
        (s.behaviour, round(s.start_s - T0, 3), round(s.end_s - T0, 3), s.source, s.author,
         s.created, s.confidence)
        for s in LabelStore(recording).load().segments
    ]  # fmt: skip


# Label Studio ------------------------------------------------------------------------------------
def test_the_export_has_what_label_studio_needs_to_show_the_task(recording, tmp_path):
    out = export(recording, tmp_path / "ls", "labelstudio")
    (task,) = json.loads((out / "s01.labelstudio.json").read_text())
    config = ET.fromstring((out / "s01.labelstudio.xml").read_text())
    series = config.find("TimeSeries")
    # the config's $csv is in every task, pointing at the CSV beside it
    key = series.get("value").lstrip("$")
    # Label Studio's local files storage, its document root the export folder's parent
    assert task["data"][key] == "/data/local-files/?d=ls/s01.labelstudio.csv"
    with (out / "s01.labelstudio.csv").open(newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    assert header[0] == series.get("timeColumn") == "time"
    assert {c.get("column") for c in series.iter("Channel")} <= set(header[1:])
    assert len(header) == 1 + 21 + 3  # every joint and the walking command
    # 10 Hz, seconds since the first frame: the time base of the task's regions
    assert body[0, 0] == 0.0 and np.allclose(np.diff(body[:, 0]), 0.1)
    j = header.index("l_shoulder_pitch")
    assert np.allclose(body[:, j], np.sin(np.arange(0, N, 10) / 50.0 + 7), atol=1e-5)
    # the labelling config knows every label the regions carry
    values = {lab.get("value") for lab in config.iter("Label")}
    regions = task["annotations"][0]["result"]
    assert {r["value"]["timeserieslabels"][0] for r in regions} <= values
    # another way to serve the CSV: any URL prefix
    other = export(recording, tmp_path / "ls2", "labelstudio",
                   "--labelstudio-url", "http://127.0.0.1:8081/")  # fmt: skip
    (task,) = json.loads((other / "s01.labelstudio.json").read_text())
    assert task["data"]["csv"] == "http://127.0.0.1:8081/s01.labelstudio.csv"


def _editor_save(task: dict) -> dict:
    """What Label Studio's editor leaves after a user's edit: its own keys only on the regions
    (ours dropped), the annotation now by user 1 with the times of the import and the save."""
    ann = task["annotations"][0]
    regions = [{k: r[k] for k in ("id", "from_name", "to_name", "type", "origin", "value")}
               for r in ann["result"]]  # fmt: skip
    return {
        "id": 4,
        "data": task["data"],
        "annotations": [
            {
                "id": 1,
                "completed_by": 1,
                "result": regions,
                "was_cancelled": False,
                "ground_truth": False,
                "created_at": "2026-12-17T10:00:00.000000Z",
                "updated_at": LS_SAVED,
                "lead_time": 30.5,
                "task": 4,
                "project": 1,
            }
        ],  # fmt: skip
        "predictions": [],
    }


def test_an_editor_save_keeps_provenance_only_for_the_segments_left_unchanged(
    recording, tmp_path, capsys
):
    out = export(recording, tmp_path / "ls", "labelstudio")
    (task,) = json.loads((out / "s01.labelstudio.json").read_text())
    saved = _editor_save(task)
    regions = saved["annotations"][0]["result"]
    regions[1]["value"]["timeserieslabels"] = ["Handshake"]  # the model's pick, relabelled
    regions[1]["origin"] = "prediction-changed"
    regions[2]["value"]["end"] = 8.25  # a human segment, its end dragged
    regions.append({"id": "Xn3kq", "from_name": "label", "to_name": "ts",
                    "type": "timeserieslabels", "origin": "manual",
                    "value": {"start": 10.0, "end": 11.5, "instant": False,
                              "timeserieslabels": ["Walk"]}})  # fmt: skip
    path = tmp_path / "project-1-at-2026-12-17-10-31-5f3a2b1c.json"
    path.write_text(json.dumps([saved]))
    assert import_labels(recording, path) == 0
    editor = ("human", "Label Studio user 1", LS_SAVED, None)
    assert current(recording) == [
        ("wave", 1.0, 3.0, "human", "ana", "2026-01-01T00:00:00Z", None),  # unchanged: kept
        ("shake", 3.0, 4.5, *editor),  # relabelled: the editor's, with no model confidence
        ("still", 6.5, 8.25, *editor),  # moved
        ("walk", 10.0, 11.5, *editor),  # new
    ]
    capsys.readouterr()


def test_a_patch_that_keeps_our_region_keys_is_trusted_only_where_unchanged(recording, tmp_path):
    out = export(recording, tmp_path / "ls", "labelstudio")
    (task,) = json.loads((out / "s01.labelstudio.json").read_text())
    ann = task["annotations"][0]
    ann.update(id=9, completed_by=2, updated_at=LS_SAVED)
    ann["result"][1]["value"]["timeserieslabels"] = ["Handshake"]  # a PATCH: neme keys stay
    path = tmp_path / "patched.labelstudio.json"
    path.write_text(json.dumps([task]))
    assert import_labels(recording, path) == 0
    segs = current(recording)
    assert segs[1] == ("shake", 3.0, 4.5, "human", "Label Studio user 2", LS_SAVED, None)
    assert segs[0][3:] == ("human", "ana", "2026-01-01T00:00:00Z", None)
    assert segs[2][3:5] == ("human", "bob")


def test_two_annotations_are_chosen_by_id_or_latest_from_the_command_line(
    recording, tmp_path, capsys
):
    out = export(recording, tmp_path / "ls", "labelstudio")
    (task,) = json.loads((out / "s01.labelstudio.json").read_text())
    saved = _editor_save(task)
    first = saved["annotations"][0]
    second = json.loads(json.dumps(first))
    second.update(id=2, updated_at="2026-12-17T11:00:00.000000Z")
    second["result"] = second["result"][:1]  # the later save kept one segment
    saved["annotations"].append(second)
    path = tmp_path / "project-1-at-2026-12-17-11-01-aa00bb11.json"
    path.write_text(json.dumps([saved]))
    assert import_labels(recording, path) == 2
    err = capsys.readouterr().err
    assert "has 2 annotations" in err and "--annotation ID" in err and "--annotation latest" in err
    assert "annotation=<id>" not in err
    assert LabelStore(recording).load().version == 1  # nothing saved
    assert import_labels(recording, path, "--annotation", "latest") == 0
    assert [s[0] for s in current(recording)] == ["wave"]
    assert import_labels(recording, path, "--annotation", "1") == 0
    assert [s[0] for s in current(recording)] == ["wave", "pick", "still"]
    assert import_labels(recording, path, "--annotation", "7") == 2
    assert "no annotation or prediction with id '7'" in capsys.readouterr().err


def test_predictions_exported_as_ids_are_ignored_beside_an_annotation(recording, tmp_path, capsys):
    out = export(recording, tmp_path / "ls", "labelstudio")
    (task,) = json.loads((out / "s01.labelstudio.json").read_text())
    saved = _editor_save(task)
    saved["predictions"] = [1]  # Label Studio's default JSON export
    path = tmp_path / "project-1-at-2026-12-17-12-00-0c0c0c0c.json"
    path.write_text(json.dumps([saved]))
    assert import_labels(recording, path) == 0
    assert [s[0] for s in current(recording)] == ["wave", "pick", "still"]
    # the prediction's id alone, no annotation: said so, nothing imported
    saved["annotations"] = []
    path.write_text(json.dumps([saved]))
    version = LabelStore(recording).load().version
    assert import_labels(recording, path) == 2
    err = capsys.readouterr().err
    assert "predictions are in the file as ids only (1)" in err and "task 0 (id 4)" in err
    assert LabelStore(recording).load().version == version


JSON_MIN = [
    {"csv": "/data/local-files/?d=s01.labelstudio.csv", "recording_id": "s01", "t0_s": T0,
     "id": 4, "label": [
         {"start": 1.0, "end": 3.0, "instant": False, "timeserieslabels": ["Handwave"]},
         {"start": 6.5, "end": 9.0, "instant": False, "timeserieslabels": ["Standstill"]}],
     "annotator": "ana@lab.example", "annotation_id": 1,
     "created_at": "2026-12-17T10:00:00.000000Z", "updated_at": LS_SAVED, "lead_time": 12.0},
]  # fmt: skip


def test_json_min_and_csv_exports_under_their_own_names_are_read(recording, tmp_path):
    path = tmp_path / "project-1-at-2026-12-17-10-31-0a1b2c3d.json"
    path.write_text(json.dumps(JSON_MIN))
    assert import_labels(recording, path) == 0
    assert current(recording) == [
        ("wave", 1.0, 3.0, "human", "ana@lab.example", LS_SAVED, None),
        ("still", 6.5, 9.0, "human", "ana@lab.example", LS_SAVED, None),
    ]
    # the CSV export: one row per annotation, lists and objects as JSON in their cells
    path = tmp_path / "project-1-at-2026-12-17-10-31-0a1b2c3d.csv"
    row = dict(JSON_MIN[0], label=json.dumps(JSON_MIN[0]["label"][:1]))
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(row))
        w.writeheader()
        w.writerow(row)
    assert import_labels(recording, path) == 0
    assert [s[:3] for s in current(recording)] == [("wave", 1.0, 3.0)]
    # two annotations of the task: two rows, chosen as in the JSON export
    second = dict(row, annotation_id=2, updated_at="2026-12-17T12:00:00.000000Z",
                  label=json.dumps(JSON_MIN[0]["label"]))  # fmt: skip
    with path.open("a", newline="") as f:
        csv.DictWriter(f, fieldnames=list(row)).writerow(second)
    assert import_labels(recording, path) == 2
    assert import_labels(recording, path, "--annotation", "latest") == 0
    assert [s[0] for s in current(recording)] == ["wave", "still"]


def test_a_full_round_trip_through_a_label_studio_export_changes_nothing(recording, tmp_path):
    before = current(recording)
    out = export(recording, tmp_path / "ls", "labelstudio")
    assert import_labels(recording, out / "s01.labelstudio.json") == 0
    assert current(recording) == before


# ELAN --------------------------------------------------------------------------------------------
def _slot(root: ET.Element, annotation: str, ref: str) -> ET.Element:
    ann = next(a for a in root.iter("ALIGNABLE_ANNOTATION") if a.get("ANNOTATION_ID") == annotation)
    sid = ann.get(ref)
    return next(s for s in root.iter("TIME_SLOT") if s.get("TIME_SLOT_ID") == sid)


def test_elan_edits_in_place_are_the_elan_users_and_unchanged_ones_keep_their_provenance(
    recording, tmp_path
):
    out = export(recording, tmp_path / "elan", "eaf")
    path = out / "s01.eaf"
    root = ET.parse(path).getroot()
    elan_saved = "2026-12-17T12:00:00+01:00"
    root.set("DATE", elan_saved)  # ELAN sets it when it saves
    tier = root.find("TIER")
    tier.set("ANNOTATOR", "carla")
    # a2 (the model's pick) relabelled in place: ELAN keeps its id and time slots
    a2 = next(a for a in root.iter("ALIGNABLE_ANNOTATION") if a.get("ANNOTATION_ID") == "a2")
    a2.find("ANNOTATION_VALUE").text = "Handshake"
    a2.set("CVE_REF", "cve_shake")
    # a3's end dragged from 9000 to 8500 ms; its slot is its own
    _slot(root, "a3", "TIME_SLOT_REF2").set("TIME_VALUE", "8500")
    ET.ElementTree(root).write(path, encoding="UTF-8", xml_declaration=True)
    assert import_labels(recording, path) == 0
    assert current(recording) == [
        ("wave", 1.0, 3.0, "human", "ana", "2026-01-01T00:00:00Z", None),  # unchanged: kept
        ("shake", 3.0, 4.5, "human", "carla", elan_saved, None),  # not "model, 0.87"
        ("still", 6.5, 8.5, "human", "carla", elan_saved, None),
    ]


def test_elan_without_annotator_names_the_importer_and_the_tier_is_chosen_by_flag(
    recording, tmp_path, capsys
):
    out = export(recording, tmp_path / "elan", "eaf")
    path = out / "s01.eaf"
    root = ET.parse(path).getroot()
    _slot(root, "a1", "TIME_SLOT_REF1").set("TIME_VALUE", "1500")  # a1's start dragged
    # a second tier, a copy under another name: which one to read is the user's choice
    copy = ET.fromstring(ET.tostring(root.find("TIER")))
    copy.set("TIER_ID", "review")
    for a in copy.iter("ALIGNABLE_ANNOTATION"):
        a.set("ANNOTATION_ID", "r" + a.get("ANNOTATION_ID"))
    root.find("TIER").set("TIER_ID", "first pass")
    root.insert(list(root).index(root.find("TIER")) + 1, copy)
    ET.ElementTree(root).write(path, encoding="UTF-8", xml_declaration=True)
    assert import_labels(recording, path) == 2
    err = capsys.readouterr().err
    assert "--tier NAME" in err and "tier= in Python" in err and "'review'" in err
    assert import_labels(recording, path, "--tier", "nope") == 2
    assert "no tier 'nope' (--tier)" in capsys.readouterr().err
    assert import_labels(recording, path, "--tier", "first pass") == 0
    segs = current(recording)
    assert segs[0][:5] == ("wave", 1.5, 3.0, "human", "dan (imported from s01.eaf)")
    assert segs[1][3:] == ("model", "lstm_L32", "2026-01-02T00:00:00Z", 0.87)  # unchanged
    # the review tier's ids have no provenance of ours: all of it is the ELAN user's
    assert import_labels(recording, path, "--tier", "review") == 0
    assert {s[3] for s in current(recording)} == {"human"}
