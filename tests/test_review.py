"""Blind passes kept apart from the labels, and a review that records every decision."""

from __future__ import annotations

import json

import pytest

from app.annotate import AnnotationSession
from app.catalog import DataRoot
from app.review import ReviewTabError, ReviewView
from neme.io.labels import LabelConflictError, LabelStore, OverlapError, pass_annotators, pass_path
from neme.recording import Segment
from neme.review import ReviewError, candidates, decide, decisions, passes_of, pending


@pytest.fixture
def rec(tmp_path):
    path = tmp_path / "s01.mcap"
    path.write_bytes(b"a recording")
    return path


def _pass(rec, who, segments):
    store = LabelStore(rec, annotator=who)
    return store.save(segments, author=who, expected_version=store.load().version)


def test_blind_passes_are_kept_beside_the_labels_and_never_in_them(rec):
    _pass(rec, "ana", [Segment(10, 15, "wave")])
    _pass(rec, "bob smith", [Segment(10.5, 15, "wave")])
    _pass(rec, "bob_smith", [Segment(30, 35, "walk")])  # a name that sanitises alike
    assert LabelStore(rec).load().version == 0  # the recording's labels are untouched
    assert pass_annotators(rec) == ["ana", "bob smith", "bob_smith"]
    assert pass_path(rec, "bob smith") != pass_path(rec, "bob_smith")
    doc = json.loads(pass_path(rec, "bob smith").read_text())
    assert doc["annotator"] == "bob smith" and doc["format"] == "neme.labels"
    assert passes_of(rec)["bob_smith"][0].behaviour == "walk"


def test_candidates_group_what_annotators_drew_alike_and_keep_the_rest(rec):
    passes = {
        "ana": [Segment(10.0, 15.0, "wave"), Segment(20.0, 25.0, "walk")],
        "bob": [Segment(10.6, 15.4, "wave"), Segment(20.0, 25.0, "pick")],
        "cy": [Segment(9.8, 15.0, "wave")],
    }
    cands = candidates(passes, onset_tolerance_s=1.0)
    wave = [c for c in cands if c.behaviour == "wave"]
    assert len(wave) == 1 and wave[0].annotators == ("ana", "bob", "cy") and wave[0].agreed
    assert wave[0].start_s == pytest.approx(10.0) and wave[0].end_s == pytest.approx(15.0)
    others = sorted((c.behaviour, c.annotators, c.agreed) for c in cands if c is not wave[0])
    assert others == [("pick", ("bob",), False), ("walk", ("ana",), False)]
    # with a tighter tolerance bob's late wave is a candidate of its own
    assert len(candidates(passes, onset_tolerance_s=0.5)) == 4


def test_accept_fix_and_reject_are_saved_as_versions_with_their_review(rec):
    _pass(rec, "ana", [Segment(10, 15, "wave"), Segment(20, 25, "walk"), Segment(40, 45, "pick")])
    _pass(rec, "bob", [Segment(10.4, 15, "wave"), Segment(30, 33, "still")])
    labels = LabelStore(rec)
    cands = candidates(passes_of(rec))
    wave, walk, still, pick = (next(c for c in cands if c.behaviour == b)
                               for b in ("wave", "walk", "still", "pick"))  # fmt: skip
    st = decide(labels, wave, "accept", reviewer="eve", expected_version=0)
    assert st.version == 1 and st.author == "eve" and st.review["from"] == ["ana", "bob"]
    assert (st.segments[0].start_s, st.segments[0].author) == (10.2, "eve")
    st = decide(labels, walk, "fix", reviewer="eve", expected_version=1,
                segment=Segment(20.5, 24.0, "pick_walk"))  # fmt: skip
    assert [s.behaviour for s in st.segments] == ["wave", "pick_walk"]
    assert "as pick_walk 20.50-24.00 s" in st.message
    st = decide(labels, still, "reject", reviewer="eve", expected_version=2)
    assert len(st.segments) == 2 and st.review["action"] == "reject"
    assert pending(cands, decisions(labels)) == [pick]
    history = [(h.version, h.review and h.review["action"]) for h in labels.history()]
    assert history == [(1, "accept"), (2, "fix"), (3, "reject")]

    with pytest.raises(ReviewError, match="decided already .accept, version 1 by eve"):
        decide(labels, wave, "reject", reviewer="zed", expected_version=3)
    with pytest.raises(LabelConflictError):  # a reviewer who had not seen version 3
        decide(labels, pick, "accept", reviewer="zed", expected_version=2)
    clash = Segment(21.0, 23.0, "pick")
    with pytest.raises(OverlapError):  # over the fixed segment: refused, nothing saved
        decide(labels, pick, "fix", reviewer="eve", expected_version=3, segment=clash)
    assert labels.load().version == 3

    # an annotator who changes their pass makes the changed candidate pending again
    _pass(rec, "bob", [Segment(10.4, 15, "wave"), Segment(30, 34, "still")])
    again = pending(candidates(passes_of(rec)), decisions(labels))
    assert sorted(c.behaviour for c in again) == ["pick", "still"]  # the wave stays decided


def test_bad_decisions_are_refused_with_the_reason(rec):
    _pass(rec, "ana", [Segment(10, 15, "wave")])
    (c,) = candidates(passes_of(rec))
    labels = LabelStore(rec)
    with pytest.raises(ReviewError, match="unknown review action 'keep'"):
        decide(labels, c, "keep", reviewer="eve", expected_version=0)
    with pytest.raises(ReviewError, match="'fix' needs the segment"):
        decide(labels, c, "fix", reviewer="eve", expected_version=0)
    with pytest.raises(ReviewError, match="reviewer's name"):
        decide(labels, c, "accept", reviewer=" ", expected_version=0)
    with pytest.raises(ReviewError, match="not into ana's pass"):
        decide(LabelStore(rec, annotator="ana"), c, "accept", reviewer="eve", expected_version=1)
    assert labels.load().version == 0


def test_a_blind_session_edits_only_its_own_pass(eval_root):
    data = DataRoot(eval_root)
    rid = data.ids()[0]
    main = AnnotationSession().open(data, rid, "lead")
    assert main.add(1.0, 3.0, "wave")
    ana = AnnotationSession().open(data, rid, "ana", blind=True, start_from_ground_truth=True)
    assert ana.segments == () and "your blind pass (ana" in ana.status  # nothing of lead's
    assert ana.add(5.0, 8.0, "shake")
    assert [s.behaviour for s in data.label_store(rid).load().segments] == ["wave"]
    assert [s.behaviour for s in data.label_store(rid, annotator="ana").load().segments] == [
        "shake"
    ]
    assert ana.export("csv").name.startswith(f"{rid}.pass-ana.v1")

    bob = AnnotationSession().open(data, rid, "bob", blind=True)
    assert bob.add(5.2, 8.0, "shake")
    view = ReviewView(data, rid, tolerance_s=0.5)
    assert view.pairs == ["ana vs bob"]
    assert "**ana vs bob**: kappa 0.9" in view.summary() and "1 matched" in view.summary()
    table = view.agreement_table("ana vs bob").set_index("behaviour")
    assert table.loc["Handshake", "matched"] == 1 and list(table.index) == ["Handshake"]
    assert list(view.candidates_table()["status"]) == ["pending"]
    msg = view.decide(1, "accept", "eve")
    assert msg.startswith("✔ review: accept shake 5.10-8.00 s (ana, bob agree)"), msg
    assert "saved v2 by eve" in msg
    assert "accepted by eve (v2)" in ReviewView(data, rid).candidates_table()["status"][0]
    with pytest.raises(ReviewTabError, match="no candidate #4"):
        view.decide(4, "accept", "eve")
