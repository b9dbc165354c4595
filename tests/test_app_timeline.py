"""The timeline's Python side: screen-sized payloads, validated events, props Gradio can send."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from app.timeline import (
    GROUP_KEYS,
    LANE_KEYS,
    PROPS,
    TimelineError,
    TimelineEventError,
    cursor_payload,
    encode_props,
    make_timeline,
    overview_payload,
    parse_event,
    segments_payload,
    static_files,
    timeline_payload,
    timeline_update,
    view_payload,
)
from neme.behaviours import NAMES
from neme.recording import Recording, Segment
from neme.segments import suggestions_from_probabilities

T0 = 1_765_000_000.0  # recordings are on the epoch clock; the timeline counts from the first frame


def _recording(frames: int, *, seed: int = 0) -> Recording:
    rng = np.random.default_rng(seed)
    t = T0 + np.arange(frames) / 10.0
    return Recording.from_arrays(
        t,
        joints=rng.normal(size=(frames, 21)).cumsum(axis=0) * 0.01,
        walking=rng.normal(size=(frames, 3)),
        currents=rng.normal(size=(frames, 8)),
        id=f"r{frames}",
    )


@pytest.fixture(scope="module")
def three_hours():
    rec = _recording(108_000)
    probs = np.random.default_rng(1).dirichlet(np.full(len(NAMES), 0.3), size=len(rec))
    suggestions = suggestions_from_probabilities(
        rec.timestamps, probs, NAMES
    )  # ~90k flickering runs
    labels = [Segment(T0 + 10.0 * i, T0 + 10.0 * i + 5.0, "wave") for i in range(1000)]
    return rec, probs, suggestions, labels


def _size(payload) -> int:
    return len(json.dumps(payload, allow_nan=False))


# payload size and speed ------------------------------------------------------------------------
def test_three_hour_payload_is_bounded_and_quick(three_hours):
    rec, probs, suggestions, labels = three_hours
    for view in (None, (3600.0, 3660.0), (0.0, 5400.0)):
        start = time.perf_counter()
        p = timeline_payload(
            rec, labels, suggestions=suggestions, probabilities=probs, view=view, width_px=1200
        )
        built = time.perf_counter() - start
        size = _size(p)
        print(
            f"\n108,000 frames x 32 channels, view {view}: built in {built * 1000:.0f} ms, "
            f"{size / 1e6:.2f} MB of JSON"
        )
        assert size < 2_000_000
        assert set(p) == set(PROPS)
        for lane in p["view"]["lanes"]:  # about two points per pixel, margins included
            assert lane["points"] <= 2 * 1200 * 2
        assert len(p["view"]["suggestions"]["runs"]) <= 1200 * 2


def test_view_size_does_not_grow_with_the_recording():
    short, long = _recording(36_000), _recording(108_000)
    a = _size(view_payload(short, width_px=1000))
    b = _size(view_payload(long, width_px=1000))
    assert 0.8 < b / a < 1.25
    one_minute = _size(view_payload(long, view=(600.0, 660.0), width_px=1000))
    assert one_minute < a


def test_cursor_and_segment_updates_are_small(three_hours):
    rec, _, _, labels = three_hours
    assert len(timeline_update({"cursor": cursor_payload(1234.5)})["cursor"]) < 64
    seg = segments_payload(labels[:10], t0=T0, selected=3, ack=17)
    assert seg["selected"] == 3 and seg["ack"] == 17 and _size(seg) < 2_000


# what the view shows ---------------------------------------------------------------------------
def test_decimation_keeps_the_peaks_of_the_view():
    rec = _recording(108_000)
    joints = rec.joints.copy()
    k = rec.channels["joints"].names.index("l_elbow")
    joints[50_000, k] = 40.0  # at 5000 s, inside the view
    joints[90_000, k] = -40.0  # at 9000 s, far outside
    rec = Recording.from_arrays(
        rec.timestamps, joints=joints, walking=rec.walking, currents=rec.currents
    )
    v = view_payload(rec, view=(4000.0, 6000.0), width_px=800)
    left = next(lane for lane in v["lanes"] if lane["key"] == "left_arm")
    elbow = next(s for s in left["series"] if s["name"] == "l_elbow")
    y, x = np.array(elbow["y"], dtype=float), np.array(elbow["x"])
    assert left["decimated"] and left["x"] is None and len(x) == len(y) <= 2 * 800 * 2
    for s in left["series"]:  # each joint's samples at its own frames' times
        col = rec.channels["joints"].column(s["name"])
        frames = np.rint(np.array(s["x"]) * 10.0).astype(int)
        np.testing.assert_allclose(s["y"], np.round(col[frames], 4))
    assert y.max() == 40.0 and y.min() > -40.0
    assert abs(x[np.argmax(y)] - 5000.0) < 2000.0 / 800  # within a pixel
    assert v["start_s"] == 4000.0 and v["end_s"] == 6000.0
    assert (
        v["data_start_s"] < 4000.0
        and v["data_end_s"] > 6000.0
        and x.min() >= v["data_start_s"] - 0.2
    )


def test_a_zoomed_in_view_sends_every_frame_in_seconds_from_the_first():
    rec = _recording(6000)
    v = view_payload(rec, view=(100.0, 130.0), width_px=1000)
    head = v["lanes"][0]
    assert not head["decimated"]
    assert head["x"][0] < 100.0 - 7.0 and head["x"][-1] > 130.0 + 7.0  # the margins
    np.testing.assert_allclose(np.diff(head["x"]), 0.1, atol=1e-3)
    assert head["series"][0]["name"] == "neck_pitch"
    np.testing.assert_allclose(
        head["series"][0]["y"],
        np.round(rec.joints[int(round(head["x"][0] * 10)) :][: len(head["x"]), 0], 4),
    )


def test_hidden_groups_are_absent_from_the_payload():
    rec = _recording(3000)
    probs = np.full((3000, len(NAMES)), 1.0 / len(NAMES))
    v = view_payload(rec, probabilities=probs, visible_groups=["head", "probabilities"])
    assert [lane["key"] for lane in v["lanes"]] == ["head"]
    assert v["hidden"] == ["torso", "left_arm", "right_arm", "walking", "currents"]
    text = json.dumps(v)
    assert "l_elbow" not in text and "r_shoulder_pitch" not in text
    assert [a["key"] for a in v["available"]] == list(LANE_KEYS)  # still offered as checkboxes
    assert v["probabilities"]["classes"] == list(NAMES)
    assert (
        view_payload(rec, probabilities=probs, visible_groups=GROUP_KEYS)["probabilities"] is None
    )
    with pytest.raises(TimelineError, match="unknown lane"):
        view_payload(rec, visible_groups=["legs"])


def test_views_are_clamped_to_the_recording():
    rec = _recording(600)  # 60 s
    v = view_payload(rec, view=(50.0, 90.0))
    assert v["end_s"] == pytest.approx(60.0) and v["start_s"] == pytest.approx(20.0)
    tiny = view_payload(rec, view=(30.0, 30.01))
    assert tiny["end_s"] - tiny["start_s"] == pytest.approx(2.0)  # at least 20 frames
    with pytest.raises(TimelineError, match="start < end"):
        view_payload(rec, view=(10.0, 5.0))
    with pytest.raises(TimelineError, match="width_px"):
        view_payload(rec, width_px="wide")


def test_suggestions_as_runs_and_sampled_at_pixels_when_too_many():
    rec = _recording(6000)
    few = [
        Segment(T0 + 10.0, T0 + 20.0, "walk", "model", confidence=0.8),
        Segment(T0 + 20.0, T0 + 25.0, "still", "model", confidence=0.6),
    ]
    runs = view_payload(rec, suggestions=few, width_px=500)["suggestions"]
    assert runs == {
        "runs": [[10.0, 20.0, NAMES.index("walk"), 0.8], [20.0, 25.0, NAMES.index("still"), 0.6]],
        "sampled": False,
    }
    flicker = np.zeros((6000, len(NAMES)))
    flicker[np.arange(6000), np.arange(6000) % 2] = 1.0  # wave / shake every other frame
    sugg = suggestions_from_probabilities(rec.timestamps, flicker, NAMES)
    many = view_payload(rec, suggestions=sugg, width_px=500)["suggestions"]
    assert many["sampled"] and 0 < len(many["runs"]) <= 500


def test_predictions_give_suggestions_and_stacked_probabilities():
    class Preds:  # the shape of neme.classifier.predict.Predictions
        def __init__(self, t, p):
            self.timestamps, self.probabilities, self.classes = t, p, NAMES

    rec = _recording(20_000)
    p = np.full((20_000, len(NAMES)), 0.1)
    p[:, 0] = 0.4
    p[10_000:, 0], p[10_000:, 3] = 0.1, 0.4
    preds = Preds(rec.timestamps, p)
    v = view_payload(rec, suggestions=preds, probabilities=preds, width_px=600)
    assert [r[2] for r in v["suggestions"]["runs"]] == [0, 3]
    assert v["suggestions"]["runs"][1][0] == pytest.approx(1000.0)
    stack = np.array(v["probabilities"]["p"])
    assert stack.shape[0] == len(NAMES) and stack.shape[1] <= 600 * 2
    np.testing.assert_allclose(stack.sum(axis=0), 1.0, atol=0.01)
    with pytest.raises(TimelineError, match="do not match"):
        view_payload(rec, probabilities=p[:100])


def test_overview_and_segments_are_on_the_first_frame_axis():
    rec = _recording(6000)
    o = overview_payload(rec, width_px=300)
    assert o["t0"] == T0 and o["duration_s"] == pytest.approx(600.0) and o["frames"] == 6000
    assert len(o["x"]) == len(o["activity"]) <= 300 and o["x"][0] == 0.0
    assert [g["key"] for g in o["groups"]] == list(GROUP_KEYS)
    seg = segments_payload(
        [Segment(T0 + 12.5, T0 + 20.0, "pick", "model", confidence=0.91234)], t0=T0, selected=5
    )
    assert seg["items"] == [
        {
            "start_s": 12.5,
            "end_s": 20.0,
            "behaviour": "pick",
            "source": "model",
            "confidence": 0.912,
        }
    ]
    assert seg["selected"] is None  # no such segment


def test_nan_samples_become_null():
    rec = _recording(500)
    joints = rec.joints.copy()
    joints[100:110, 0] = np.nan
    rec = Recording.from_arrays(
        rec.timestamps, joints=joints, walking=rec.walking, currents=rec.currents
    )
    v = view_payload(rec)
    assert None in v["lanes"][0]["series"][0]["y"]
    json.dumps(v, allow_nan=False)


# events ----------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "event",
    [
        {"type": "create", "seq": 1, "start_s": 1.0, "end_s": 2.0, "behaviour": "pick_walk"},
        {"type": "select", "seq": 2, "index": 3},
        {"type": "select", "seq": 3, "index": None},
        {"type": "resize", "seq": 4, "index": 0, "start_s": 0.5, "end_s": 9.25},
        {"type": "relabel", "seq": 5, "index": 2, "behaviour": "still"},
        {"type": "delete", "seq": 6, "index": 1},
        {"type": "split", "seq": 7, "index": 1, "t_s": 4.5},
        {"type": "undo", "seq": 8},
        {"type": "redo", "seq": 9},
        {"type": "cursor", "seq": 10, "t_s": 0.0},
        {
            "type": "view",
            "seq": 11,
            "start_s": 0.0,
            "end_s": 60.0,
            "width_px": 1100,
            "lanes": ["head", "probabilities"],
        },
    ],
)
def test_every_event_type_parses_and_round_trips(event):
    e = parse_event(event)
    assert e.type == event["type"] and e.seq == event["seq"]
    assert e.to_dict() == event
    assert parse_event(json.dumps(event)) == e


def test_identical_gestures_differ_by_seq():
    a = parse_event({"type": "undo", "seq": 1})
    b = parse_event({"type": "undo", "seq": 2})
    assert a != b and (a.type, b.type) == ("undo", "undo")


@pytest.mark.parametrize("value", [None, "", {}])
def test_no_event_yet(value):
    assert parse_event(value) is None


@pytest.mark.parametrize(
    "event, message",
    [
        ({"type": "teleport", "seq": 1}, "unknown timeline event type 'teleport'"),
        ({"type": "undo"}, "'seq' must be an integer"),
        ({"type": "undo", "seq": -1}, "'seq' must be an integer >= 0"),
        ({"type": "delete", "seq": 1, "index": True}, "'index' must be an integer"),
        ({"type": "delete", "seq": 1}, "'index' must be an integer"),
        ({"type": "cursor", "seq": 1, "t_s": float("nan")}, "'t_s' must be a finite number"),
        ({"type": "cursor", "seq": 1, "t_s": "12"}, "'t_s' must be a finite number"),
        (
            {"type": "create", "seq": 1, "start_s": 2, "end_s": 2, "behaviour": "wave"},
            "must be after",
        ),
        (
            {"type": "create", "seq": 1, "start_s": 1, "end_s": 2, "behaviour": "dance"},
            "unknown behaviour 'dance'",
        ),
        (
            {"type": "view", "seq": 1, "start_s": 0, "end_s": 9, "width_px": 0, "lanes": []},
            "'width_px' must be an integer >= 1",
        ),
        (
            {
                "type": "view",
                "seq": 1,
                "start_s": 0,
                "end_s": 9,
                "width_px": 500,
                "lanes": ["legs"],
            },
            r"unknown lane\(s\) \['legs'\]",
        ),
        (
            {"type": "view", "seq": 1, "start_s": 0, "end_s": 9, "width_px": 500, "lanes": "head"},
            "'lanes' must be a list",
        ),
        ("{not json", "not JSON"),
        ([1, 2], "must be an object"),
    ],
)
def test_bad_events_are_refused_clearly(event, message):
    with pytest.raises(TimelineEventError, match=message):
        parse_event(event)


# the component and its files -------------------------------------------------------------------
def test_updates_are_props_only_and_travel_as_json_text():
    from gradio.blocks import postprocess_update_dict

    timeline = make_timeline("tl_test")
    rec = _recording(600)
    update = timeline_update(
        timeline_payload(rec, [Segment(T0 + 1.0, T0 + 3.0, "wave")], cursor_s=2.0)
    )
    sent = postprocess_update_dict(timeline, dict(update))
    assert "value" not in sent  # the last event stays; no change event follows
    props = sent["props"]
    assert set(props) - {"__type__"} == set(PROPS)
    assert json.loads(props["cursor"]) == {"t_s": 2.0, "follow": True}
    assert json.loads(props["segments"])["items"][0]["behaviour"] == "wave"
    json.dumps(sent)  # what gradio sends must be JSON
    with pytest.raises(TimelineError, match="unknown timeline prop"):
        timeline_update({"colour": "red"})
    with pytest.raises(TimelineError, match="prop 'view' is not JSON-ready"):
        encode_props({"view": {"hidden": {"head"}}})
    # numbers as NumPy makes them; a missing value is a gap (null), as the page draws it
    line = encode_props({"view": {"y": np.array([0.5, np.nan]), "t": np.float64(2.0)}})
    assert json.loads(line["view"]) == {"y": [0.5, None], "t": 2.0}


def test_no_prop_name_is_taken_for_a_custom_event():
    # gr.HTML turns quoted names in js_on_load into event listeners; a prop update would then
    # carry a function instead of data.
    timeline = make_timeline("tl_names", static_base="/neme-static")
    for name in PROPS:
        assert f"'{name}'" not in timeline.js_on_load and f'"{name}"' not in timeline.js_on_load
        assert not hasattr(timeline, name)
    assert '"base":"/neme-static"' in timeline.js_on_load


def test_static_files_are_served_from_the_package_never_a_cdn():
    import gradio as gr
    from gradio.data_classes import _StaticFiles

    files = static_files()
    assert sorted(files) == ["camera.js", "plotly.min.js", "timeline.css", "timeline.js"]
    assert files["plotly.min.js"].read_bytes()[-4096:].find(b"window.Plotly = Plotly") >= 0
    for name in ("timeline.js", "timeline.css", "camera.js"):
        text = files[name].read_text()
        assert "http://" not in text and "https://" not in text
    timeline = make_timeline("tl_files")  # default: Gradio's own (logged-in) file route
    assert isinstance(timeline, gr.HTML)
    assert files["plotly.min.js"] in _StaticFiles.all_paths
    assert "gradio_api/file=" in timeline.js_on_load
