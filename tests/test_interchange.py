"""Labels in and out of CSV, JSON, Label Studio and ELAN: round trips, hand-made files, errors."""

from __future__ import annotations

import hashlib
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from neme.io.atomic import TargetExistsError
from neme.io.interchange import (
    FORMATS,
    LabelFormatError,
    detect_format,
    import_labels,
    labelstudio_config,
    read_labels,
    write_labels,
)
from neme.io.labels import LabelStore, OverlapError
from neme.io.mcap import write_recording
from neme.recording import Recording, Segment

T0 = 1_700_000_000.0
N, RATE = 1000, 100.0  # a 10 s recording

SEGS = [
    Segment(T0 + 1.0, T0 + 3.0, "wave", "human", "ana", "2026-01-01T00:00:00Z"),
    Segment(T0 + 3.0, T0 + 4.25, "pick_walk", "model", "nemeA@12", "2026-01-02T00:00:00Z", 0.8),
    Segment(T0 + 6.5, T0 + 9.125, "still", "human", "bob", ""),
]
# times that are not whole milliseconds (ELAN keeps them to 1 ms)
ODD = [
    Segment(T0 + 0.123456, T0 + 2.9876543, "shake", "human", "ana"),
    Segment(T0 + 2.9876543, T0 + 5.5000004, "pick_still", "model", "m@3", "", 0.25),
]
SUFFIX = {"csv": ".csv", "json": ".json", "labelstudio": ".labelstudio.json", "eaf": ".eaf"}


def make_recording(t0: float = T0, rid: str = "s01") -> Recording:
    t = t0 + np.arange(N) / RATE
    return Recording.from_arrays(
        t, joints=np.zeros((N, 21)), walking=np.zeros((N, 3)), currents=np.zeros((N, 8)), id=rid
    )


@pytest.fixture
def rec() -> Recording:
    return make_recording()


@pytest.fixture
def mcap(tmp_path: Path, rec: Recording) -> Path:
    return write_recording(tmp_path / "s01.mcap", rec)


# round trips ---------------------------------------------------------------------------------
@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip_keeps_times_behaviours_order_and_provenance(tmp_path, rec, fmt) -> None:
    path = write_labels(tmp_path / f"x{SUFFIX[fmt]}", SEGS, recording=rec)
    assert detect_format(path) == fmt
    back = read_labels(path, recording=rec)
    assert back == SEGS  # exact: every format keeps the provenance NeME writes


@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip_of_times_off_the_millisecond(tmp_path, rec, fmt) -> None:
    path = write_labels(tmp_path / f"x{SUFFIX[fmt]}", ODD, fmt=fmt, recording=rec)
    back = read_labels(path, fmt=fmt, recording=rec)
    assert [s.behaviour for s in back] == ["shake", "pick_still"]
    tol = 1e-3 if fmt == "eaf" else 0.0
    for a, b in zip(ODD, back):
        assert abs(b.start_s - a.start_s) <= tol and abs(b.end_s - a.end_s) <= tol
        assert (b.source, b.author, b.created, b.confidence) == (
            a.source,
            a.author,
            a.created,
            a.confidence,
        )
    assert back[0].end_s == back[1].start_s  # touching segments still touch (shared time slot)


def test_relative_formats_hold_seconds_and_ms_since_the_first_frame(tmp_path, rec) -> None:
    ls = write_labels(tmp_path / "x.labelstudio.json", SEGS, recording=rec)
    task = json.loads(ls.read_text())[0]
    first = task["annotations"][0]["result"][0]
    assert first["value"] == {
        "start": 1.0,
        "end": 3.0,
        "instant": False,
        "timeserieslabels": ["Handwave"],
    }
    assert (first["from_name"], first["to_name"], first["type"]) == (
        "label",
        "ts",
        "timeserieslabels",
    )
    assert task["data"]["recording_id"] == "s01" and task["data"]["t0_s"] == T0
    assert task["annotations"][0]["result"][1]["score"] == 0.8

    eaf = write_labels(tmp_path / "x.eaf", SEGS, recording=rec)
    root = ET.parse(eaf).getroot()
    assert root.tag == "ANNOTATION_DOCUMENT" and root.get("FORMAT") == "3.0"
    # the EAF schema's element order
    assert [c.tag for c in root][:3] == ["HEADER", "TIME_ORDER", "TIER"]
    assert [c.tag for c in root][-1] == "CONTROLLED_VOCABULARY"
    assert root.find("HEADER").get("TIME_UNITS") == "milliseconds"
    slots = {s.get("TIME_SLOT_ID"): int(s.get("TIME_VALUE")) for s in root.iter("TIME_SLOT")}
    anns = root.findall("TIER/ANNOTATION/ALIGNABLE_ANNOTATION")
    assert [
        (
            slots[a.get("TIME_SLOT_REF1")],
            slots[a.get("TIME_SLOT_REF2")],
            a.findtext("ANNOTATION_VALUE"),
        )
        for a in anns
    ] == [(1000, 3000, "Handwave"), (3000, 4250, "Pick + walk"), (6500, 9125, "Standstill")]
    cv = [e.findtext("CVE_VALUE") for e in root.iter("CV_ENTRY_ML")]
    assert cv == [
        "Handwave",
        "Handshake",
        "Payload reception",
        "Walk",
        "Pick + walk",
        "Standstill",
        "Pick + still",
    ]
    assert root.find("LINGUISTIC_TYPE").get("CONTROLLED_VOCABULARY_REF") == "behaviours"


def test_the_origin_stored_in_the_file_places_times_without_the_recording(tmp_path, rec) -> None:
    for name in ("x.eaf", "x.labelstudio.json"):
        path = write_labels(tmp_path / name, SEGS, recording=rec)
        assert read_labels(path) == SEGS
        shifted = read_labels(path, t0=0.0)  # an explicit origin wins: times since the start
        assert [s.start_s for s in shifted] == [1.0, 3.0, 6.5]


def test_labels_of_another_recording_are_refused(tmp_path, rec) -> None:
    path = write_labels(tmp_path / "x.eaf", SEGS, recording=rec)
    other = make_recording(T0 + 100.0, "s02")
    with pytest.raises(LabelFormatError, match=r"x\.eaf.*relative to t0 = 1700000000\.0.*s02"):
        read_labels(path, recording=other)
    moved = read_labels(path, recording=other, t0=T0 + 100.0)  # placed on purpose
    assert moved[0].start_s == T0 + 101.0


def test_relative_formats_need_the_origin_to_write(tmp_path) -> None:
    for name in ("x.eaf", "x.labelstudio.json"):
        with pytest.raises(LabelFormatError, match="relative to the recording's first frame"):
            write_labels(tmp_path / name, SEGS)
    with pytest.raises(LabelFormatError, match="before the recording's first frame"):
        write_labels(tmp_path / "y.eaf", SEGS, t0=T0 + 2.0)


def test_writing_refuses_to_overwrite_and_overlaps(tmp_path, rec) -> None:
    path = write_labels(tmp_path / "x.csv", SEGS)
    before = path.read_bytes()
    with pytest.raises(TargetExistsError, match="overwrite=True"):
        write_labels(path, SEGS[:1])
    assert path.read_bytes() == before
    write_labels(path, SEGS[:1], overwrite=True)
    assert len(read_labels(path)) == 1
    with pytest.raises(OverlapError):
        write_labels(tmp_path / "o.csv", [SEGS[0], Segment(T0 + 2.0, T0 + 5.0, "walk")])


def test_format_detection(tmp_path, rec) -> None:
    assert detect_format("a.CSV") == "csv" and detect_format("a.eaf") == "eaf"
    assert (
        detect_format("a.json", "ELAN") == "eaf"
        and detect_format("a", "label-studio") == "labelstudio"
    )
    ls = write_labels(tmp_path / "project.json", SEGS, fmt="labelstudio", recording=rec)
    assert detect_format(ls) == "labelstudio"  # sniffed from the content
    own = write_labels(tmp_path / "own.json", SEGS)
    assert detect_format(own) == "json"
    with pytest.raises(LabelFormatError, match="suffix '.txt'"):
        detect_format("a.txt")
    with pytest.raises(LabelFormatError, match="unknown label format 'praat'"):
        detect_format("a.csv", "praat")


def test_own_json_also_reads_a_sidecar(tmp_path, mcap) -> None:
    st = LabelStore(mcap).save(SEGS, author="ana", expected_version=0)
    assert read_labels(LabelStore(mcap).path, fmt="json") == list(st.segments)


# files typed by hand from the documented schemas ---------------------------------------------
LABEL_STUDIO_EXPORT = """[
  {
    "id": 7,
    "data": {"csv": "/data/upload/1/s01.csv"},
    "annotations": [
      {
        "id": 12,
        "completed_by": 3,
        "result": [
          {"value": {"start": 0.5, "end": 2.25, "instant": false, "timeserieslabels": ["Handwave"]},
           "id": "S1DkU7FSku", "from_name": "label", "to_name": "ts", "type": "timeserieslabels",
           "origin": "manual"},
          {"value": {"start": 2.25, "end": 4, "instant": false, "timeserieslabels": ["payload reception"]},
           "id": "XvagJo87mr", "from_name": "label", "to_name": "ts", "type": "timeserieslabels",
           "origin": "manual"},
          {"value": {"choices": ["good"]}, "id": "c1", "from_name": "quality", "to_name": "ts",
           "type": "choices", "origin": "manual"}
        ],
        "was_cancelled": false,
        "ground_truth": false,
        "created_at": "2024-03-01T10:00:00.123456Z",
        "updated_at": "2024-03-01T10:05:00.000000Z",
        "lead_time": 41.2
      }
    ],
    "predictions": [],
    "meta": {},
    "created_at": "2024-03-01T09:00:00.000000Z",
    "project": 1
  }
]
"""

# timeColumn with timeFormat: Label Studio stores the formatted (UTC) times
LABEL_STUDIO_DATES = """[{"id": 1, "data": {}, "annotations": [{"id": 1, "completed_by": {"id": 1, "email": "ana@lab"},
  "result": [{"value": {"start": "2023-11-14 22:13:21.000", "end": "2023-11-14 22:13:23.5",
  "instant": false, "timeserieslabels": ["pick_walk"]}, "id": "a", "from_name": "label",
  "to_name": "ts", "type": "timeserieslabels"}]}], "predictions": []}]"""

ELAN_DOCUMENT = """<?xml version="1.0" encoding="UTF-8"?>
<ANNOTATION_DOCUMENT AUTHOR="" DATE="2024-03-01T10:00:00+01:00" FORMAT="3.0" VERSION="3.0"
    xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
    xsi:noNamespaceSchemaLocation="http://www.mpi.nl/tools/elan/EAFv3.0.xsd">
    <HEADER MEDIA_FILE="" TIME_UNITS="milliseconds">
        <MEDIA_DESCRIPTOR MEDIA_URL="file:///videos/s01.mp4" MIME_TYPE="video/mp4"/>
        <PROPERTY NAME="lastUsedAnnotation">3</PROPERTY>
    </HEADER>
    <TIME_ORDER>
        <TIME_SLOT TIME_SLOT_ID="ts1" TIME_VALUE="500"/>
        <TIME_SLOT TIME_SLOT_ID="ts2" TIME_VALUE="2250"/>
        <TIME_SLOT TIME_SLOT_ID="ts3" TIME_VALUE="2250"/>
        <TIME_SLOT TIME_SLOT_ID="ts4" TIME_VALUE="7001"/>
    </TIME_ORDER>
    <TIER LINGUISTIC_TYPE_REF="default-lt" TIER_ID="default"/>
    <TIER LINGUISTIC_TYPE_REF="default-lt" TIER_ID="behaviour" ANNOTATOR="carla">
        <ANNOTATION>
            <ALIGNABLE_ANNOTATION ANNOTATION_ID="a1" TIME_SLOT_REF1="ts1" TIME_SLOT_REF2="ts2">
                <ANNOTATION_VALUE>Handshake</ANNOTATION_VALUE>
            </ALIGNABLE_ANNOTATION>
        </ANNOTATION>
        <ANNOTATION>
            <ALIGNABLE_ANNOTATION ANNOTATION_ID="a3" TIME_SLOT_REF1="ts3" TIME_SLOT_REF2="ts4">
                <ANNOTATION_VALUE>still</ANNOTATION_VALUE>
            </ALIGNABLE_ANNOTATION>
        </ANNOTATION>
    </TIER>
    <LINGUISTIC_TYPE GRAPHIC_REFERENCES="false" LINGUISTIC_TYPE_ID="default-lt" TIME_ALIGNABLE="true"/>
    <CONSTRAINT DESCRIPTION="1-1 association with a parent annotation" STEREOTYPE="Symbolic_Association"/>
</ANNOTATION_DOCUMENT>
"""


def test_reads_a_label_studio_json_export(tmp_path, mcap) -> None:
    path = tmp_path / "project-1-at-2024-03-01.json"
    path.write_text(LABEL_STUDIO_EXPORT)
    segs = read_labels(path, recording=mcap)  # detected from the content; t0 from the .mcap
    assert [(s.start_s - T0, s.end_s - T0, s.behaviour) for s in segs] == [
        (0.5, 2.25, "wave"),
        (2.25, 4.0, "pick"),
    ]
    # no provenance of NeME's: the annotator's segments, as of the annotation's last save
    assert {(s.source, s.author, s.created, s.confidence) for s in segs} == {
        ("human", "Label Studio user 3", "2024-03-01T10:05:00.000000Z", None)
    }
    # without a recording or an origin, the times stay seconds since the start
    assert [s.start_s for s in read_labels(path)] == [0.5, 2.25]


def test_label_studio_dates_are_absolute_utc_times(tmp_path) -> None:
    path = tmp_path / "dates.json"
    path.write_text(LABEL_STUDIO_DATES)
    (seg,) = read_labels(path, fmt="labelstudio", t0=123.0)  # dates ignore the origin
    assert (seg.start_s, seg.end_s, seg.behaviour, seg.author) == (
        1_700_000_001.0,
        1_700_000_003.5,
        "pick_walk",
        "ana@lab",
    )


def test_label_studio_predictions_are_model_segments(tmp_path) -> None:
    task = {
        "id": 2,
        "data": {},
        "annotations": [{"id": 5, "was_cancelled": True, "result": []}],
        "predictions": [
            {
                "id": 9,
                "model_version": "nemeA@12",
                "score": 0.7,
                "result": [
                    {
                        "value": {
                            "start": 1,
                            "end": 2,
                            "instant": False,
                            "timeserieslabels": ["Walk"],
                        },
                        "id": "p",
                        "from_name": "label",
                        "to_name": "ts",
                        "type": "timeserieslabels",
                    }
                ],
            }
        ],
    }
    path = tmp_path / "pred.json"
    path.write_text(json.dumps([task]))
    (seg,) = read_labels(path, t0=T0)  # the cancelled annotation is skipped
    assert (seg.behaviour, seg.source, seg.author, seg.confidence) == (
        "walk",
        "model",
        "nemeA@12",
        0.7,
    )


def test_label_studio_several_annotations_or_tasks_must_be_picked(tmp_path, rec) -> None:
    doc = json.loads(LABEL_STUDIO_EXPORT)
    second = json.loads(json.dumps(doc[0]["annotations"][0]))
    second.update(id=13, completed_by=4)
    second["result"] = second["result"][:1]
    doc[0]["annotations"].append(second)
    path = tmp_path / "two.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(
        LabelFormatError,
        match=r"two\.json: task 0 \(id 7\): has 2 annotations.*"
        r"id 12 by Label Studio user 3.*--annotation ID, or --annotation latest",
    ):
        read_labels(path, t0=T0)
    assert len(read_labels(path, t0=T0, annotation=13)) == 1
    assert len(read_labels(path, t0=T0, annotation="12")) == 2

    tasks = [
        dict(doc[0], id=7, data={"recording_id": "s00"}),
        dict(doc[0], id=8, data={"recording_id": "s01"}),
    ]
    for t in tasks:
        t["annotations"] = t["annotations"][:1]
    path.write_text(json.dumps(tasks))
    with pytest.raises(LabelFormatError, match="holds 2 tasks.*task 1 \\(id 8\\): s01"):
        read_labels(path, t0=T0)
    assert len(read_labels(path, recording=rec)) == 2  # picked by data.recording_id


def test_reads_a_hand_made_elan_document(tmp_path, mcap) -> None:
    path = tmp_path / "s01_carla.eaf"
    path.write_text(ELAN_DOCUMENT)
    segs = read_labels(path, recording=mcap)  # tier "behaviour" picked among two
    assert [(round(s.start_s - T0, 6), round(s.end_s - T0, 6), s.behaviour) for s in segs] == [
        (0.5, 2.25, "shake"),
        (2.25, 7.001, "still"),
    ]
    assert {(s.source, s.author) for s in segs} == {("human", "carla")}


def test_elan_tier_choice(tmp_path) -> None:
    doc = ELAN_DOCUMENT.replace('TIER_ID="behaviour"', 'TIER_ID="gestures"')
    path = tmp_path / "tiers.eaf"
    path.write_text(doc)
    # "default" is empty: the only tier with time-aligned annotations is read
    assert len(read_labels(path, t0=T0)) == 2
    path.write_text(
        doc.replace(
            '<TIER LINGUISTIC_TYPE_REF="default-lt" TIER_ID="default"/>',
            '<TIER LINGUISTIC_TYPE_REF="default-lt" TIER_ID="default">'
            '<ANNOTATION><ALIGNABLE_ANNOTATION ANNOTATION_ID="a9" '
            'TIME_SLOT_REF1="ts1" TIME_SLOT_REF2="ts2"><ANNOTATION_VALUE>x'
            "</ANNOTATION_VALUE></ALIGNABLE_ANNOTATION></ANNOTATION></TIER>",
        )
    )
    with pytest.raises(
        LabelFormatError,
        match=r"tiers\.eaf: has 2 tiers \('default' \(1 "
        r"annotations\), 'gestures' \(2 annotations\)\).*tier=",
    ):
        read_labels(path, t0=T0)
    assert [s.behaviour for s in read_labels(path, t0=T0, tier="gestures")] == ["shake", "still"]
    with pytest.raises(LabelFormatError, match="no tier 'nope'"):
        read_labels(path, t0=T0, tier="nope")


# errors name the file, the place and the value ----------------------------------------------
def test_unknown_behaviour_is_named_with_file_and_place(tmp_path) -> None:
    csv_path = tmp_path / "bad.csv"
    csv_path.write_text("start_s,end_s,behaviour\n1.0,2.0,wave\n\n3.0,4.0,jump\n")
    with pytest.raises(LabelFormatError, match=r"bad\.csv: line 4: unknown behaviour 'jump'") as e:
        read_labels(csv_path)
    assert e.value.path == str(csv_path) and e.value.where == "line 4"

    eaf = tmp_path / "bad.eaf"
    eaf.write_text(ELAN_DOCUMENT.replace(">still<", ">Jumping<"))
    with pytest.raises(
        LabelFormatError,
        match=r"bad\.eaf: line 2[0-9], tier 'behaviour', "
        r"annotation a3: unknown behaviour 'Jumping'",
    ):
        read_labels(eaf, t0=T0)

    ls = tmp_path / "bad.json"
    ls.write_text(LABEL_STUDIO_EXPORT.replace('"payload reception"', '"Run"'))
    with pytest.raises(
        LabelFormatError,
        match=r"bad\.json: task 0 \(id 7\), annotation 0 \(id 12\), "
        r"result 1 \(id XvagJo87mr\): unknown behaviour 'Run'",
    ):
        read_labels(ls, t0=T0)


def test_overlaps_and_reversed_segments_are_refused(tmp_path) -> None:
    path = tmp_path / "ov.csv"
    path.write_text("start_s,end_s,behaviour\n1.0,3.0,wave\n2.5,4.0,shake\n")
    with pytest.raises(
        LabelFormatError,
        match=r"ov\.csv: line 2 \(wave \[1\.000, 3\.000\) s\) "
        r"and line 3 \(shake \[2\.500, 4\.000\) s\) overlap",
    ):
        read_labels(path)
    path.write_text("start_s,end_s,behaviour\n3.0,3.0,wave\n")
    with pytest.raises(LabelFormatError, match=r"line 2: .*ends .* at or before it starts"):
        read_labels(path)
    eaf = tmp_path / "rev.eaf"
    eaf.write_text(
        ELAN_DOCUMENT.replace(
            'TIME_SLOT_REF1="ts3" TIME_SLOT_REF2="ts4"', 'TIME_SLOT_REF1="ts4" TIME_SLOT_REF2="ts3"'
        )
    )
    with pytest.raises(
        LabelFormatError,
        match=r"rev\.eaf: line \d+, tier 'behaviour', annotation a3:.*"
        r"at or before it starts",
    ):
        read_labels(eaf, t0=T0)
    inst = tmp_path / "inst.json"
    inst.write_text(
        LABEL_STUDIO_EXPORT.replace('"end": 4, "instant": false', '"end": 2.25, "instant": true')
    )
    with pytest.raises(LabelFormatError, match="result 1 .*is an instant"):
        read_labels(inst, t0=T0)


def test_malformed_files_name_what_is_wrong(tmp_path) -> None:
    cases = {
        "a.csv": ("start_s,behaviour\n1,wave\n", r"line 1: missing column\(s\) end_s"),
        "b.csv": (
            "start_s,end_s,behaviour\n1,two,wave\n",
            r"line 2: end_s must be a number of seconds, not 'two'",
        ),
        "c.json": ('[{"start_s": 1, "end_s": 2}]', r"segment 0: missing behaviour"),
        "d.json": ('[{"start_s": 1,', r"line 1, column \d+: invalid JSON"),
        "e.eaf": ("<ANNOTATION_DOCUMENT><HEADER>", r"not well-formed XML"),
        "f.eaf": ("<TextGrid/>", r"line 1: root element is <TextGrid>"),
        "g.eaf": (
            ELAN_DOCUMENT.replace('TIME_VALUE="7001"', ""),
            r"annotation a3: TIME_SLOT_REF2 'ts4' is an unaligned",
        ),
        "h.eaf": (
            ELAN_DOCUMENT.replace('TIME_UNITS="milliseconds"', 'TIME_UNITS="PAL-frames"'),
            "TIME_UNITS 'PAL-frames'",
        ),
        "i.labelstudio.json": (
            '[{"id": 1, "ts": [1, 2], "label": []}]',
            r"task 0 \(id 1\): has no 'annotations'.*JSON_MIN",
        ),
    }
    for name, (text, pattern) in cases.items():
        path = tmp_path / name
        path.write_text(text)
        with pytest.raises(LabelFormatError, match=rf"{name.replace('.', '[.]')}: .*{pattern}"):
            read_labels(path, t0=T0)


def test_segments_outside_the_recording_are_refused(tmp_path, rec) -> None:
    path = (
        tmp_path / "epoch.csv"
    )  # relative seconds in a file whose times are the recording's clock
    path.write_text("start_s,end_s,behaviour\n1.0,2.0,wave\n")
    with pytest.raises(
        LabelFormatError,
        match=r"line 2: wave \[1\.000, 2\.000\) s lies outside "
        r"recording s01 .*another time base",
    ):
        read_labels(path, recording=rec)
    ls = tmp_path / "ms.json"  # Label Studio numbers that are epoch milliseconds
    ls.write_text(
        LABEL_STUDIO_EXPORT.replace(
            '"start": 0.5, "end": 2.25', '"start": 1700000000500, "end": 1700000002250'
        )
    )
    with pytest.raises(LabelFormatError, match="result 0 .*lies outside recording s01"):
        read_labels(ls, recording=rec)


def test_labelstudio_config_lists_every_display_label() -> None:
    root = ET.fromstring(labelstudio_config())
    labels = root.find("TimeSeriesLabels")
    assert (labels.get("name"), labels.get("toName")) == ("label", "ts")
    assert [lab.get("value") for lab in labels] == [
        "Handwave",
        "Handshake",
        "Payload reception",
        "Walk",
        "Pick + walk",
        "Standstill",
        "Pick + still",
    ]
    assert root.find("TimeSeries").get("timeColumn") == "time"


# importing into the sidecar ------------------------------------------------------------------
def test_import_creates_a_new_version_and_keeps_the_old_one(tmp_path, mcap) -> None:
    store = LabelStore(mcap)
    old = store.save(
        [Segment(T0 + 0.5, T0 + 1.0, "walk", author="dan")], author="dan", expected_version=0
    )
    digest = hashlib.sha256(mcap.read_bytes()).hexdigest()
    eaf = tmp_path / "s01_carla.eaf"
    eaf.write_text(ELAN_DOCUMENT.replace(' ANNOTATOR="carla"', ""))
    new = import_labels(mcap, eaf, author="ana")
    assert new.version == 2 and new.author == "ana"
    assert new.message == "imported from s01_carla.eaf (eaf)"
    assert [s.behaviour for s in new.segments] == ["shake", "still"]
    assert {s.author for s in new.segments} == {"ana (imported from s01_carla.eaf)"}
    assert all(s.created for s in new.segments)
    hist = store.history()
    assert [h.version for h in hist] == [1, 2] and hist[0].segments == old.segments
    assert store.load() == new
    assert hashlib.sha256(mcap.read_bytes()).hexdigest() == digest  # the recording is untouched

    # authors present in the file are kept
    ls = write_labels(tmp_path / "s01.labelstudio.json", SEGS, recording=mcap)
    again = import_labels(mcap, ls, author="ana")
    assert again.version == 3 and [s.author for s in again.segments] == ["ana", "nemeA@12", "bob"]
    assert [s.created for s in again.segments][:2] == [s.created for s in SEGS[:2]]
    assert again.segments[2].created  # no creation time in the file: the import's
    assert [(s.start_s, s.end_s, s.behaviour, s.source, s.confidence) for s in again.segments] == [
        (s.start_s, s.end_s, s.behaviour, s.source, s.confidence) for s in SEGS
    ]


def test_a_failed_import_writes_nothing(tmp_path, mcap) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("start_s,end_s,behaviour\n1.0,2.0,jump\n")
    with pytest.raises(LabelFormatError, match="jump"):
        import_labels(mcap, bad, author="ana")
    assert LabelStore(mcap).load().version == 0 and not LabelStore(mcap).path.exists()
