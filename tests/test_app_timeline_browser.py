"""The timeline in a real Chromium: gestures reach Python as events, Python's answers are drawn.

A minimal Blocks page holds only the timeline and handlers that record every event and apply
creates and resizes to a list of segments, as the app does.
"""

from __future__ import annotations

import dataclasses
import socket
import time

import numpy as np
import pytest
from conftest import CHROMIUM, chromium

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")
if not CHROMIUM:
    pytest.skip("chromium is not installed", allow_module_level=True)

gr = pytest.importorskip("gradio")

from app.timeline import (
    cursor_payload,
    make_timeline,
    parse_event,
    segments_payload,
    timeline_payload,
    timeline_update,
    view_payload,
)
from neme.behaviours import NAMES
from neme.recording import Recording, Segment

FRAMES, RATE = 6000, 10.0  # ten minutes
T0 = 1_765_000_000.0
INITIAL = (Segment(T0 + 100.0, T0 + 130.0, "shake"),)


def _recording() -> Recording:
    x = np.arange(FRAMES) / RATE
    joints = np.stack([np.sin(x / (3 + k)) * (0.2 + 0.05 * k) for k in range(21)], axis=1)
    return Recording.from_arrays(
        T0 + x,
        joints=joints,
        walking=np.stack([np.sin(x / 20)] * 3, 1),
        currents=np.stack([np.cos(x / 7)] * 8, 1),
        id="ten_minutes",
    )


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """The test page and what Python saw."""

    def __init__(self) -> None:
        self.rec = _recording()
        probs = np.full((FRAMES, len(NAMES)), 0.05)
        probs[:, 0], probs[3000:, 0], probs[3000:, 5] = 0.7, 0.05, 0.7
        self.probs = probs
        self.events: list = []
        self.segments: list[Segment] = list(INITIAL)
        self.demo = None
        self.url = ""

    def reset(self) -> None:
        self.events.clear()
        self.segments = list(INITIAL)

    def of(self, kind: str) -> list:
        return [e for e in self.events if e.type == kind]

    def load(self):
        return timeline_update(timeline_payload(self.rec, self.segments, probabilities=self.probs))

    def on_event(self, value):
        evt = parse_event(value)
        if evt is None:
            return gr.skip()
        self.events.append(evt)
        t0 = float(self.rec.timestamps[0])
        if evt.type == "create":
            self.segments = sorted(
                self.segments + [Segment(t0 + evt.start_s, t0 + evt.end_s, evt.behaviour)],
                key=lambda s: s.start_s,
            )
        elif evt.type == "resize":
            self.segments[evt.index] = dataclasses.replace(
                self.segments[evt.index], start_s=t0 + evt.start_s, end_s=t0 + evt.end_s
            )
        elif evt.type == "view":
            return timeline_update(
                {
                    "view": view_payload(
                        self.rec,
                        probabilities=self.probs,
                        view=evt.view,
                        width_px=evt.width_px,
                        visible_groups=evt.lanes,
                    )
                }
            )
        elif evt.type not in ("select",):
            return gr.skip()
        selected = evt.index if evt.type in ("select", "resize") else None
        return timeline_update(
            {"segments": segments_payload(self.segments, t0=t0, selected=selected, ack=evt.seq)}
        )

    def start(self) -> None:
        with gr.Blocks() as demo:
            timeline = make_timeline("timeline")
            play = gr.Button("play", elem_id="play")
            gr.Textbox(label="notes", elem_id="notes")
            timeline.change(
                self.on_event,
                inputs=timeline,
                outputs=timeline,
                trigger_mode="multiple",
                show_progress="hidden",
            )
            play.click(
                lambda: timeline_update({"cursor": cursor_payload(450.0)}),
                outputs=timeline,
                show_progress="hidden",
            )
            demo.load(self.load, outputs=timeline)
        port = _free_port()
        demo.launch(
            server_name="127.0.0.1",
            server_port=port,
            prevent_thread_lock=True,
            quiet=True,
            ssr_mode=False,
        )
        self.demo, self.url = demo, f"http://127.0.0.1:{port}/"


@pytest.fixture(scope="module")
def server():
    s = Server()
    s.start()
    yield s
    s.demo.close()


@pytest.fixture(scope="module")
def browser_context():
    with sync_api.sync_playwright() as p, chromium(p, "neme-timeline-", 1300, 1000) as ctx:
        yield ctx


@pytest.fixture()
def page(server, browser_context):
    server.reset()
    pg = browser_context.new_page()
    pg.outside = []  # type: ignore[attr-defined]
    pg.errors = []  # type: ignore[attr-defined]
    pg.on(
        "request",
        lambda r: (
            None
            if r.url.startswith("http://127.0.0.1") or r.url.startswith("data:")
            else pg.outside.append(r.url)
        ),
    )
    pg.on("pageerror", lambda e: pg.errors.append(str(e)))
    pg.goto(server.url)
    pg.wait_for_selector(".nt-track-seg .nt-seg[data-behaviour='shake']", timeout=30_000)
    _wait(lambda: _stats(pg)["points"] > 0, "the lanes to be drawn")
    yield pg
    assert not pg.errors, pg.errors
    pg.close()


def _wait(cond, what: str, timeout: float = 10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = cond()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def _stats(pg) -> dict:
    return pg.evaluate("window.__nemeTimeline.state.timeline.api.stats()")


def _x(pg, t: float) -> float:
    box = pg.locator(".nt-main").bounding_box()
    return box["x"] + pg.evaluate(f"window.__nemeTimeline.state.timeline.api.x2px({t})")


def _lane_y(pg, key: str) -> float:
    box = pg.locator(f".nt-lane-title[data-lane='{key}']").bounding_box()
    return box["y"] + 40


def _track_y(pg) -> float:
    box = pg.locator(".nt-track-seg").bounding_box()
    return box["y"] + box["height"] * 0.7


def _axis_y(pg) -> float:
    box = pg.locator(".nt-main").bounding_box()
    return box["y"] + box["height"] - 10


def _width(pg, behaviour: str) -> float:
    """The drawn width (px) of the first segment of ``behaviour`` on the segment track."""
    return pg.evaluate(
        "(b) => { const n = document.querySelector(`.nt-track-seg .nt-seg[data-behaviour='${b}']`);"
        " return n ? n.getBoundingClientRect().width : 0; }",
        behaviour,
    )


def _drag(pg, x0: float, x1: float, y: float, y1: float | None = None) -> None:
    pg.mouse.move(x0, y)
    pg.mouse.down()
    pg.mouse.move(x1, y if y1 is None else y1, steps=12)
    pg.mouse.up()


def test_plotly_and_scripts_load_from_the_app_only(page, server):
    assert page.evaluate("typeof window.Plotly.react") == "function"
    assert page.locator(".nt-plot .main-svg").count() > 0
    assert page.outside == []


def test_drag_then_hotkey_creates_a_wave_segment(page, server):
    y = _lane_y(page, "head")
    _drag(page, _x(page, 200.0), _x(page, 250.0), y)
    assert page.locator(".nt-brush").is_visible()
    page.click("#notes textarea")
    page.keyboard.type("12")  # typed into the text box, not taken as hotkeys
    time.sleep(0.5)
    assert server.of("create") == [] and page.input_value("#notes textarea") == "12"
    page.evaluate("document.activeElement.blur()")
    page.keyboard.press("1")
    create = _wait(lambda: server.of("create"), "a create event")[0]
    assert create.behaviour == "wave"
    assert 198.0 < create.start_s < create.end_s < 252.0
    page.wait_for_selector(".nt-track-seg .nt-seg[data-behaviour='wave']", timeout=10_000)
    assert not page.locator(".nt-brush").is_visible()


def test_dragging_a_segment_edge_resizes_it(page, server):
    y = _track_y(page)
    before = _width(page, "shake")
    _drag(page, _x(page, 130.0), _x(page, 160.0), y)
    resize = _wait(lambda: server.of("resize"), "a resize event")[0]
    assert resize.index == 0
    assert abs(resize.start_s - 100.0) < 0.01 and 158.0 < resize.end_s < 162.0
    _wait(lambda: _width(page, "shake") > before * 1.5, "the resized segment to be drawn")


def test_clicking_a_segment_selects_it_and_keys_edit_it(page, server):
    y = _track_y(page)
    page.mouse.click(_x(page, 115.0), y)
    select = _wait(lambda: server.of("select"), "a select event")[0]
    assert select.index == 0
    page.wait_for_selector(".nt-seg.nt-selected", timeout=5_000)
    page.mouse.click(_x(page, 120.0), _axis_y(page))  # cursor inside the segment
    _wait(lambda: server.of("cursor"), "a cursor event")
    for key in ("4", "s", "Delete", "Control+z", "Control+Shift+z", "Control+y"):
        page.keyboard.press(key)
    _wait(lambda: len(server.of("undo")) == 1 and len(server.of("redo")) == 2, "undo and redo")
    relabel, split, delete = server.of("relabel")[0], server.of("split")[0], server.of("delete")[0]
    assert relabel.index == 0 and relabel.behaviour == "walk"
    assert split.index == 0 and abs(split.t_s - 120.0) < 1.0
    assert delete.index == 0
    # the edits in the order pressed (a late cursor event of the click may arrive among them)
    assert [e.type for e in server.events if e.type != "cursor"][-6:] == [
        "relabel",
        "split",
        "delete",
        "undo",
        "redo",
        "redo",
    ]
    seqs = [e.seq for e in server.events]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)


def test_clicking_and_dragging_the_time_axis_moves_the_cursor(page, server):
    y = _axis_y(page)
    page.mouse.click(_x(page, 300.0), y)
    cursor = _wait(lambda: server.of("cursor"), "a cursor event")[0]
    assert abs(cursor.t_s - 300.0) < 1.0
    assert page.locator(".nt-cursor").is_visible()
    assert abs(page.locator(".nt-cursor").bounding_box()["x"] - _x(page, 300.0)) < 3
    server.events.clear()
    start = time.monotonic()
    _drag(page, _x(page, 300.0), _x(page, 400.0), y)
    _wait(
        lambda: server.of("cursor") and abs(server.of("cursor")[-1].t_s - 400.0) < 1.0,
        "the cursor to reach the end of the drag",
    )
    elapsed = time.monotonic() - start
    assert len(server.of("cursor")) <= 20 * elapsed + 2  # throttled


def test_zooming_sends_a_view_and_draws_at_screen_resolution(page, server):
    full = _stats(page)
    assert full["first_lane_visible_points"] > 1500  # decimated to about two points per pixel
    y = _lane_y(page, "torso")
    page.mouse.move(_x(page, 300.0), y)
    for _ in range(6):
        page.mouse.wheel(0, -400)
        time.sleep(0.03)
    view = _wait(
        lambda: [v for v in server.of("view") if v.end_s - v.start_s < 100], "a zoomed view event"
    )[-1]
    assert view.start_s < 300.0 < view.end_s and view.width_px == full["width"]
    frames = (view.end_s - view.start_s) * RATE
    zoomed = _wait(
        lambda: (s := _stats(page))["first_lane_visible_points"] <= frames + 3 and s,
        "the zoomed data",
    )
    assert zoomed["first_lane_visible_points"] < full["first_lane_visible_points"]
    page.click(".nt-btn[data-act='fit']")
    _wait(lambda: _stats(page)["first_lane_visible_points"] > 1500, "the whole recording again")


def test_hiding_a_group_removes_its_lane(page, server):
    assert page.locator(".nt-lane-title[data-lane='torso']").count() == 1
    page.uncheck("input[data-lane='torso']")
    _wait(
        lambda: page.locator(".nt-lane-title[data-lane='torso']").count() == 0,
        "the torso lane to go",
    )
    view = _wait(lambda: server.of("view"), "a view event")[-1]
    assert "torso" not in view.lanes and "head" in view.lanes
    sent = "window.__nemeTimeline.state.timeline.props.view.lanes.map(l => l.key)"
    _wait(
        lambda: page.evaluate(sent) == ["head", "left_arm", "right_arm", "walking", "currents"],
        "a payload without the torso",
    )
    assert "torso" not in _stats(page)["lanes"]
    page.check("input[data-lane='torso']")
    page.wait_for_selector(".nt-lane-title[data-lane='torso']", timeout=10_000)


def test_python_moves_the_cursor_and_the_view_follows(page, server):
    page.click(".nt-btn[data-act='zoom-in']")
    page.click(".nt-btn[data-act='zoom-in']")
    _wait(lambda: (r := _stats(page)["range"]) and r[1] - r[0] < 200, "the zoom")
    points = _stats(page)["points"]
    _wait(lambda: server.of("view"), "the view event")
    page.click("#play")
    _wait(
        lambda: (s := _stats(page))["cursor"] == 450.0 and s["range"][0] <= 450.0 <= s["range"][1],
        "the cursor from Python, inside the view",
    )
    assert page.locator(".nt-cursor").is_visible()
    assert points > 0


def test_dragging_the_overview_window_pans(page, server):
    page.click(".nt-btn[data-act='zoom-in']")
    page.click(".nt-btn[data-act='zoom-in']")
    _wait(lambda: server.of("view"), "the zoomed view")
    before = _stats(page)["range"]
    box = page.locator(".nt-ov-window").bounding_box()
    y = box["y"] + box["height"] / 2
    _drag(page, box["x"] + box["width"] / 2, box["x"] + box["width"] / 2 + 200, y)
    after = _stats(page)["range"]
    assert after[0] > before[0] + 60 and after[1] - after[0] == pytest.approx(before[1] - before[0])
    _wait(
        lambda: abs(server.of("view")[-1].start_s - after[0]) < 0.01,
        "a view event for the panned window",
    )
