"""Segment editing: every operation, its refusals, provenance, suggestions and undo/redo."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from neme import segments as sg
from neme.recording import Segment, first_overlap
from neme.segments import SegmentEditError

T0 = 1.7e9  # absolute clock, as real and synthetic recordings have
T = T0 + np.arange(100) / 10.0  # 10 s at 10 Hz


def spans(segs) -> list[tuple[float, float, str]]:
    return [(round(s.start_s - T0, 6), round(s.end_s - T0, 6), s.behaviour) for s in segs]


def base() -> tuple[Segment, ...]:
    s = sg.add((), T0 + 1.0, T0 + 3.0, "wave", author="ana", timestamps=T)
    s = sg.add(s, T0 + 5.0, T0 + 6.0, "pick", author="ana", timestamps=T)
    return sg.add(s, T0 + 6.0, T0 + 8.0, "walk", author="ana", timestamps=T)


# snapping -----------------------------------------------------------------------------------
def test_snap_goes_to_the_nearest_frame_and_the_end_of_the_last_frame() -> None:
    assert sg.snap(T0 + 1.26, T) == T[13]
    assert sg.snap(T0 + 1.24, T) == T[12]
    assert sg.snap(T0 - 5.0, T) == T[0]
    end = sg.snap(T0 + 99.0, T)
    assert end == pytest.approx(T0 + 10.0) and end > T[-1]
    with pytest.raises(SegmentEditError, match="timestamps"):
        sg.snap(1.0, np.array([]))
    with pytest.raises(SegmentEditError, match="finite"):
        sg.snap(float("nan"), T)


def test_add_snaps_orders_and_stamps_provenance() -> None:
    s = sg.add((), T0 + 3.04, T0 + 0.98, "wave", author="ana", timestamps=T)
    assert spans(s) == [(1.0, 3.0, "wave")]
    seg = s[0]
    assert seg.start_s == T[10] and seg.source == "human" and seg.author == "ana"
    assert seg.created.endswith("Z") and seg.confidence is None
    # the input is never changed; the result is sorted
    s2 = sg.add(s, T0 + 0.0, T0 + 0.5, "still", author="bob", timestamps=T)
    assert spans(s) == [(1.0, 3.0, "wave")]
    assert [x.behaviour for x in s2] == ["still", "wave"]


def test_add_refuses_empty_unknown_and_overlaps_naming_the_other_segment() -> None:
    s = base()
    with pytest.raises(SegmentEditError, match="empty after snapping"):
        sg.add(s, T0 + 4.01, T0 + 4.03, "shake", author="ana", timestamps=T)
    with pytest.raises(SegmentEditError, match="unknown behaviour 'dance'"):
        sg.add(s, T0 + 3.0, T0 + 4.0, "dance", author="ana")
    with pytest.raises(SegmentEditError, match="author"):
        sg.add(s, T0 + 3.0, T0 + 4.0, "shake", author="")
    with pytest.raises(SegmentEditError) as e:
        sg.add(s, T0 + 2.0, T0 + 4.0, "shake", author="ana", timestamps=T)
    assert "overlaps wave [1.0, 3.0) s (segment 0)" in str(e.value)
    # touching ends are fine
    assert len(sg.add(s, T0 + 3.0, T0 + 5.0, "shake", author="ana", timestamps=T)) == 4


def test_set_bounds_moves_with_exact_numbers_and_refuses_overlaps() -> None:
    s = base()
    moved = sg.set_bounds(s, 0, T0 + 0.55, T0 + 4.25, author="bob", origin=T0)
    assert spans(moved)[0] == (0.55, 4.25, "wave") and moved[0].author == "bob"
    snapped = sg.set_bounds(s, 0, T0 + 0.55, T0 + 4.26, author="bob", timestamps=T)
    assert spans(snapped)[0] == (0.5, 4.3, "wave")
    with pytest.raises(SegmentEditError) as e:
        sg.set_bounds(s, 0, T0 + 1.0, T0 + 5.5, author="bob", origin=T0)
    assert "overlap pick [5.0, 6.0) s (segment 1)" in str(e.value)
    with pytest.raises(SegmentEditError, match="no segment 7: there are 3"):
        sg.set_bounds(s, 7, T0, T0 + 1, author="bob")
    assert sg.set_bounds(s, 0, s[0].start_s, s[0].end_s, author="bob") == s  # unchanged


def test_human_edit_of_a_model_segment_makes_it_human() -> None:
    s = sg.add((), T0 + 1.0, T0 + 3.0, "wave", author="lstm_L32", source="model", confidence=0.7)
    assert s[0].source == "model" and s[0].confidence == 0.7
    r = sg.relabel(s, 0, "shake", author="ana")
    assert (r[0].behaviour, r[0].source, r[0].author, r[0].confidence) == (
        "shake",
        "human",
        "ana",
        None,
    )
    confirmed = sg.relabel(s, 0, "wave", author="ana")
    assert confirmed[0].source == "human"
    resized = sg.set_bounds(s, 0, T0 + 1.0, T0 + 2.0, author="ana")
    assert resized[0].source == "human"
    # relabelling a human segment to its own behaviour changes nothing
    h = sg.relabel(r, 0, "shake", author="bob")
    assert h == r


def test_split_and_merge_round_trip() -> None:
    s = base()
    cut = sg.split(s, 0, T0 + 2.04, author="bob", timestamps=T)
    assert spans(cut)[:2] == [(1.0, 2.0, "wave"), (2.0, 3.0, "wave")]
    assert all(x.author == "bob" for x in cut[:2])
    back = sg.merge(cut, 0, 1, author="bob")
    assert spans(back) == spans(s)
    with pytest.raises(SegmentEditError, match="not strictly inside wave"):
        sg.split(s, 0, T0 + 3.0, author="bob", timestamps=T)
    with pytest.raises(SegmentEditError, match="not strictly inside"):
        sg.split(s, 0, T0 + 1.02, author="bob", timestamps=T)  # snaps onto the start


def test_merge_across_a_gap_takes_the_first_behaviour_unless_told() -> None:
    s = base()
    m = sg.merge(s, 1, 0, author="bob")  # order of the indices does not matter
    assert spans(m)[0] == (1.0, 6.0, "wave")
    m2 = sg.merge(s, 0, 1, author="bob", behaviour="pick")
    assert spans(m2)[0] == (1.0, 6.0, "pick")
    with pytest.raises(SegmentEditError) as e:
        sg.merge(s, 0, 2, author="bob", origin=T0)
    assert "pick [5.0, 6.0) s (segment 1) lies between them" in str(e.value)
    with pytest.raises(SegmentEditError, match="itself"):
        sg.merge(s, 1, 1, author="bob")


def test_delete_and_segment_at() -> None:
    s = base()
    assert sg.segment_at(s, T0 + 5.5) == 1
    assert sg.segment_at(s, T0 + 6.0) == 2  # [start, end)
    assert sg.segment_at(s, T0 + 4.0) is None
    d = sg.delete(s, 1)
    assert [x.behaviour for x in d] == ["wave", "walk"]
    with pytest.raises(SegmentEditError, match="no segment 3"):
        sg.delete(s, 3)
    with pytest.raises(SegmentEditError, match="no segment -1"):
        sg.delete(s, -1)


# suggestions ----------------------------------------------------------------------------------
def test_suggestions_from_probabilities_are_runs_of_the_argmax() -> None:
    t = T0 + np.arange(6) / 10.0
    classes = ["shake", "wave"]  # a checkpoint's own class order
    p = np.array([[0.9, 0.1], [0.7, 0.3], [0.2, 0.8], [0.4, 0.6], [0.45, 0.55], [0.95, 0.05]])
    out = sg.suggestions_from_probabilities(t, p, classes, checkpoint="lstm_L32")
    assert spans(out) == [(0.0, 0.2, "shake"), (0.2, 0.5, "wave"), (0.5, 0.6, "shake")]
    assert [round(s.confidence, 4) for s in out] == [0.8, round((0.8 + 0.6 + 0.55) / 3, 4), 0.95]
    assert all(s.source == "model" and s.author == "lstm_L32" for s in out)
    kept = sg.suggestions_from_probabilities(t, p, classes, min_confidence=0.7)
    assert [s.behaviour for s in kept] == ["shake", "shake"]
    with pytest.raises(SegmentEditError, match="do not match"):
        sg.suggestions_from_probabilities(t, p[:3], classes)
    with pytest.raises(SegmentEditError, match="unknown behaviour"):
        sg.suggestions_from_probabilities(t, p, ["shake", "dance"])


def test_accept_fills_gaps_only_and_keeps_model_provenance() -> None:
    mine = sg.add((), T0 + 2.0, T0 + 3.0, "wave", author="ana", timestamps=T)
    sugg = (
        Segment(T0 + 0.0, T0 + 4.0, "still", "model", "lstm_L32", "", 0.9),
        Segment(T0 + 4.0, T0 + 10.0, "walk", "model", "lstm_L32", "", 0.6),
    )
    out = sg.accept(mine, sugg, T0 + 1.0, T0 + 5.0, author="bob", timestamps=T)
    assert spans(out) == [
        (1.0, 2.0, "still"),
        (2.0, 3.0, "wave"),
        (3.0, 4.0, "still"),
        (4.0, 5.0, "walk"),
    ]
    assert out[1] == mine[0]  # the human segment is untouched
    acc = out[0]
    assert acc.source == "model" and acc.confidence == 0.9
    assert acc.author == "lstm_L32 (accepted by bob)"
    everything = sg.accept(mine, sugg, author="bob")
    assert sg.coverage(everything, T) == 1.0
    assert sg.accept(everything, sugg, author="bob") == everything  # nothing left to fill
    with pytest.raises(SegmentEditError, match="not a model suggestion"):
        sg.accept((), mine, author="bob")
    with pytest.raises(SegmentEditError, match="empty"):
        sg.accept((), sugg, T0 + 1.0, T0 + 1.0, author="bob")


def test_disagreements_and_coverage() -> None:
    t = T0 + np.arange(10) / 10.0
    labels = [Segment(T0 + 0.0, T0 + 0.5, "wave")]
    sugg = [
        Segment(T0 + 0.0, T0 + 0.2, "wave", "model"),
        Segment(T0 + 0.2, T0 + 0.4, "shake", "model"),
        Segment(T0 + 0.6, T0 + 1.0, "still", "model"),
    ]
    got = [(round(a - T0, 6), round(b - T0, 6)) for a, b in sg.disagreements(t, labels, sugg)]
    # frames 0.2-0.3 labelled wave, suggested shake; 0.6-0.9 unlabelled, suggested still;
    # 0.4 labelled wave with no suggestion, 0.5 neither: no disagreement
    assert got == [(0.2, 0.4), (0.6, 1.0)]
    assert sg.coverage(labels, t) == 0.5
    assert sg.coverage((), t) == 0.0


# history --------------------------------------------------------------------------------------
def test_edit_history_undo_redo_and_a_new_edit_clears_redo() -> None:
    a = ()
    b = sg.add(a, T0, T0 + 1.0, "wave", author="ana")
    c = sg.add(b, T0 + 2.0, T0 + 3.0, "pick", author="ana")
    h = sg.EditHistory(a)
    assert not h.can_undo and h.undo() is None and h.redo() is None
    h.push(b)
    h.push(c)
    h.push(c)  # the same state again is not a step
    assert h.undo() == b and h.undo() == a and h.undo() is None
    assert h.redo() == b and h.can_redo
    d = sg.add(b, T0 + 5.0, T0 + 6.0, "walk", author="bob")
    h.push(d)
    assert not h.can_redo and h.redo() is None
    assert h.undo() == b


def test_edit_history_is_bounded() -> None:
    h = sg.EditHistory((), limit=3)
    states = [sg.add((), T0 + k, T0 + k + 0.5, "wave", author="a") for k in range(6)]
    for s in states:
        h.push(s)
    undone = [h.undo() for _ in range(5)]
    assert undone[:3] == [states[4], states[3], states[2]] and undone[3] is None


# no operation ever produces overlapping segments --------------------------------------------------
OPS = st.lists(
    st.tuples(
        st.sampled_from(["add", "set", "split", "merge", "relabel", "delete", "accept"]),
        st.floats(-1, 11),
        st.floats(-1, 11),
        st.integers(0, 6),
        st.integers(0, 6),
        st.sampled_from(["wave", "walk", "still"]),
        st.booleans(),
    ),
    max_size=25,
)
SUGG = sg.suggestions_from_probabilities(
    T, np.eye(3)[(np.arange(100) // 17) % 3], ["wave", "walk", "still"], checkpoint="m"
)


@settings(max_examples=120, deadline=None)
@given(OPS)
def test_no_sequence_of_operations_produces_overlaps(ops) -> None:
    segs: tuple[Segment, ...] = ()
    for op, x, y, i, j, name, snap in ops:
        ts = T if snap else None
        try:
            if op == "add":
                segs = sg.add(segs, T0 + x, T0 + y, name, author="h", timestamps=ts)
            elif op == "set":
                segs = sg.set_bounds(segs, i, T0 + x, T0 + y, author="h", timestamps=ts)
            elif op == "split":
                segs = sg.split(segs, i, T0 + x, author="h", timestamps=ts)
            elif op == "merge":
                segs = sg.merge(segs, i, j, author="h", behaviour=name if snap else None)
            elif op == "relabel":
                segs = sg.relabel(segs, i, name, author="h")
            elif op == "delete":
                segs = sg.delete(segs, i)
            else:
                segs = sg.accept(segs, SUGG, T0 + x, T0 + y, author="h", timestamps=ts)
        except SegmentEditError:
            pass
        assert isinstance(segs, tuple)
        assert first_overlap(segs) is None
        assert list(segs) == sorted(segs, key=lambda s: (s.start_s, s.end_s))
        assert all(s.end_s > s.start_s for s in segs)
