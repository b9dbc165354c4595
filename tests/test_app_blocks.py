"""The page's handlers called in-process: timeline events edit and save, two tabs conflict,
the cursor poses the tab's own scene, the comparison returns each side's mF1."""

from __future__ import annotations

import copy
import shutil
from dataclasses import dataclass, field
from types import SimpleNamespace

import pytest

from app.blocks import build_blocks
from app.catalog import DataRoot
from app.scene import SceneManager


@dataclass
class FakeRequest:
    """What the handlers read of ``gr.Request``."""

    session_hash: str
    username: str | None = None
    headers: dict = field(default_factory=lambda: {"host": "127.0.0.1:7860"})
    url: SimpleNamespace = field(default_factory=lambda: SimpleNamespace(scheme="http"))
    query_params: dict = field(default_factory=dict)  # the page's address: ?recording=...


@pytest.fixture(scope="module")
def page(eval_root, tmp_path_factory):
    root = tmp_path_factory.mktemp("blocks") / "data"
    shutil.copytree(eval_root, root)
    data, scenes = DataRoot(root), SceneManager(max_scenes=4, grace_s=0)  # evicts at once
    demo = build_blocks(data, scenes)
    handlers = {}
    for f in demo.fns.values():
        if f.fn is not None:  # not a browser-only (js) handler
            handlers.setdefault(f.fn.__name__, f.fn)
    yield handlers, data, scenes, demo
    scenes.close_all()


def _states(demo):
    """Fresh per-tab states, as Gradio makes them (deep copies of the initial values)."""
    import gradio as gr

    states = [b.value for b in demo.blocks.values() if isinstance(b, gr.State)]
    return copy.deepcopy(states[0]), copy.deepcopy(states[1])


def _open(handlers, data, demo, tab_id: str, author: str):
    session, tab = _states(demo)
    rid = data.ids()[0]
    out = handlers["on_load"](rid, author, False, False, session, tab, FakeRequest(tab_id))
    return out[5], out[6], rid  # after the view, name, listing, its table and the blind box


def _event(**kw) -> str:
    import json

    return json.dumps(kw)


def test_a_timeline_create_event_is_saved_with_its_author(page):
    handlers, data, scenes, demo = page
    s, t, rid = _open(handlers, data, demo, "tab-a", "ana")
    out = handlers["on_timeline"](
        _event(type="create", seq=1, start_s=10.0, end_s=20.0, behaviour="shake"),
        s,
        t,
        FakeRequest("tab-a"),
    )
    s = out[0]
    saved = data.label_store(rid).load()
    assert [x.behaviour for x in saved.segments] == ["shake"] and saved.segments[0].author == "ana"
    assert "saved" in out[3] and "v1" in out[3]  # the status shown
    rows = out[4]
    assert list(rows["behaviour"]) == ["Handshake"]  # as the rest of the page names it
    # an overlapping create is refused with a message, nothing saved
    out = handlers["on_timeline"](
        _event(type="create", seq=2, start_s=15.0, end_s=25.0, behaviour="wave"),
        s,
        t,
        FakeRequest("tab-a"),
    )
    assert "overlaps" in out[3] and data.label_store(rid).load().version == 1


def test_a_second_tab_saving_first_makes_the_other_see_a_conflict(page):
    handlers, data, scenes, demo = page
    s1, t1, rid = _open(handlers, data, demo, "tab-b", "ana")
    s2, t2, _ = _open(handlers, data, demo, "tab-c", "ben")
    base = data.label_store(rid).load().version
    handlers["on_timeline"](
        _event(type="create", seq=1, start_s=30.0, end_s=32.0, behaviour="pick"),
        s2,
        t2,
        FakeRequest("tab-c"),
    )
    out = handlers["on_timeline"](
        _event(type="create", seq=1, start_s=35.0, end_s=37.0, behaviour="wave"),
        s1,
        t1,
        FakeRequest("tab-b"),
    )
    assert "conflict" in out[3]
    assert out[5]["visible"] and out[6]["visible"]  # reload / overwrite offered
    state = data.label_store(rid).load()
    assert state.version == base + 1 and state.author == "ben"  # ben's save kept


def test_the_cursor_poses_only_this_tabs_scene(page):
    handlers, data, scenes, demo = page
    s1, t1, _ = _open(handlers, data, demo, "tab-d", "ana")
    s2, t2, _ = _open(handlers, data, demo, "tab-e", "ben")
    handlers["on_timeline"](_event(type="cursor", seq=3, t_s=12.0), s1, t1, FakeRequest("tab-d"))
    assert scenes.get("tab-d").frame == 120 and scenes.get("tab-e").frame == 0
    from app.scene import scene_state

    assert "frame 0 " in scene_state(scenes.get("tab-e"))["line"]  # what tab e's page shows


def test_compare_returns_both_sides_mf1_and_ghosts_in_the_scene(page):
    handlers, data, scenes, demo = page
    _, tab = _states(demo)
    out = handlers["on_compare"](
        "noisy", "epoch_01", "oracle", "replay", None, tab, FakeRequest("tab-f")
    )
    figure = out[1]
    names = [tr.name for tr in figure.data]
    assert names == ["noisy epoch_01", "oracle replay"]
    scene = scenes.get("tab-f")
    assert set(scene.robots) >= {"noisy epoch_01", "oracle replay"}


def test_each_tab_loads_its_scene_by_key_from_the_other_loopback_name(page):
    handlers, data, scenes, demo = page
    session, tab = _states(demo)
    out = handlers["on_load"](data.ids()[0], "ana", False, False, session, tab,
                              FakeRequest("tab-g"))  # fmt: skip
    key = scenes.key("tab-g")
    assert f'src="http://localhost:7860/scene/{key}/"' in out[0]
    assert f'data-neme-cursor-endpoint="/scene-cursor/{key}"' in out[0]
    assert "tab-g" not in out[0]  # the session id is not what opens it


def test_a_cursor_dragged_on_the_timeline_is_not_sent_back_to_it(page):
    from app.scene import scene_state

    handlers, data, scenes, demo = page
    _open(handlers, data, demo, "tab-h", "ana")
    scene = scenes.get("tab-h")
    scene.set_time(5.0, source="timeline")  # the drag, through the cursor endpoint
    state = scene_state(scene)  # what the page polls: it leaves its cursor where it is
    assert state["source"] == "timeline" and "frame 50 " in state["line"]
    scene.set_frame(70)  # the player, or a step
    state = scene_state(scene)
    assert state["source"] != "timeline" and state["frame"] == 70 and state["t_s"] == 7.0
    assert f"{scene.robot.name} ({scene.robot.source} description)" in state["line"]


def test_the_apps_shutdown_closes_every_tabs_scene(eval_root, tmp_path):
    from fastapi.testclient import TestClient

    from app.main import create_app

    root = tmp_path / "data"
    shutil.copytree(eval_root, root)
    api = create_app(root)
    scenes = api.state.scenes
    with TestClient(api):  # runs the application's lifespan: startup, then shutdown
        scenes.get("tab-a")
        scenes.get("tab-b")
        assert len(scenes) == 2
    assert len(scenes) == 0
