"""The whole app in a real Chromium: annotate and find it saved, the robot in 3D, comparison.

The app (``app.main.create_app``) is served by uvicorn on a free loopback port over the data
root of ``eval_root`` (a small synthetic dataset, a NeME checkpoint, two policies). Set
``NEME_SCREENSHOTS=DIR`` to keep the screenshots (the README's come from here).
"""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import CHROMIUM, chromium, serving

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")
if not CHROMIUM:
    pytest.skip("chromium is not installed", allow_module_level=True)

SHOTS = os.environ.get("NEME_SCREENSHOTS")


def _wait(cond, what: str, timeout: float = 20.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = cond()
        if (v is not None) if isinstance(v, np.ndarray) else v:
            return v
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture(scope="module")
def data_root(eval_root, tmp_path_factory) -> Path:
    """A copy of the evaluation data root, so the labels made here stay here."""
    root = tmp_path_factory.mktemp("app") / "data"
    shutil.copytree(eval_root, root)
    return root


@pytest.fixture(scope="module")
def server(data_root):

    from app.main import create_app

    with serving(create_app(data_root)) as base:
        yield base + "/"


@pytest.fixture(scope="module")
def context():
    with sync_api.sync_playwright() as p, chromium(p, "neme-app-", 1500, 1000) as ctx:
        yield ctx


def _open(context, url):
    page = context.new_page()
    page.errors = []  # type: ignore[attr-defined]
    page.on("pageerror", lambda e: page.errors.append(str(e)))
    page.goto(url)
    _wait(
        lambda: page.evaluate(
            "window.__nemeTimeline && window.__nemeTimeline.state.timeline"
            " ? window.__nemeTimeline.state.timeline.api.stats().points : 0"
        ),
        "the timeline to be drawn",
        60,
    )
    page.wait_for_selector(".nt-lane-title[data-lane='head']", timeout=30_000)
    return page


def _stable_box(page, selector: str) -> dict:
    """The element's box once the page has stopped redrawing it (same box twice in a row)."""
    last = [None]

    def settled():
        box = page.locator(selector).bounding_box()
        same = box is not None and box == last[0]
        last[0] = box
        return box if same else None

    time.sleep(0.5)
    return _wait(lambda: (time.sleep(0.3), settled())[1], f"{selector} to settle", 30)


def _x(page, t: float) -> float:
    box = page.locator(".nt-main").bounding_box()
    return box["x"] + page.evaluate(f"window.__nemeTimeline.state.timeline.api.x2px({t})")


def _drag(page, t0: float, t1: float, y: float) -> None:
    """Drag across the timeline from ``t0`` to ``t1`` (seconds) at height ``y``: a range."""
    page.mouse.move(_x(page, t0), y)
    page.mouse.down()
    page.mouse.move(_x(page, t1), y, steps=8)
    page.mouse.up()


def _compare(page) -> None:
    """Open the comparison tab, compare the default checkpoints, wait for the mF1 bars."""
    page.get_by_role("tab", name="Compare policies").click()
    page.wait_for_selector("#neme-compare", timeout=20_000)
    time.sleep(1.0)  # checkpoint lists filled on load
    page.click("#neme-compare")
    page.wait_for_selector("#neme-mf1 .main-svg", timeout=60_000)


def _image(locator) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(locator.screenshot())).convert("RGB"), dtype=np.int16)


def _shot(page, name: str) -> None:
    if SHOTS:
        Path(SHOTS).mkdir(parents=True, exist_ok=True)
        # viser's notice that WebGL runs in software (true here, not on a user's GPU) is closed
        notice = page.frame_locator("#neme-scene iframe").get_by_text(
            "Software WebGL rendering detected"
        )
        if notice.count():
            page.frame_locator("#neme-scene iframe").locator(
                ".mantine-Notification-closeButton, button[aria-label*='lose']"
            ).first.click(timeout=5_000)
            time.sleep(0.5)
        page.screenshot(path=str(Path(SHOTS) / name), full_page=False)


def _first_id(root: Path) -> str:
    from app.catalog import DataRoot

    return DataRoot(root).ids()[0]


def test_a_segment_made_in_the_ui_is_saved_and_still_there_after_a_reload(
    server, context, data_root
):
    from app.catalog import DataRoot

    page = _open(context, server + f"?recording={_first_id(data_root)}")
    lane = _stable_box(page, ".nt-lane-title[data-lane='head']")
    y = lane["y"] + 40
    _drag(page, 20.0, 40.0, y)
    page.keyboard.press("1")  # hotkey 1 = wave
    _wait(lambda: "saved v1" in page.inner_text("#neme-status"), "the save to be shown")
    store = DataRoot(data_root).label_store(_first_id(data_root))
    saved = store.load()
    assert saved.version == 1 and [s.behaviour for s in saved.segments] == ["wave"]
    seg = saved.segments[0]
    t0 = float(DataRoot(data_root).read(_first_id(data_root)).timestamps[0])
    assert 19.0 < seg.start_s - t0 < seg.end_s - t0 < 41.0 and seg.author == "annotator"
    _shot(page, "annotate.png")
    page.reload()
    page.wait_for_selector(".nt-track-seg .nt-seg[data-behaviour='wave']", timeout=60_000)
    assert "wave" in page.inner_text("#neme-segments")
    assert not page.errors, page.errors
    page.close()


def test_the_hotkeys_work_after_orbiting_the_3d_view(server, context, data_root):
    from app.catalog import DataRoot

    page = _open(context, server + f"?recording={_first_id(data_root)}")
    canvas = page.frame_locator("#neme-scene iframe").locator("canvas").first
    canvas.wait_for(timeout=60_000)
    box = canvas.bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(cx, cy)  # orbit the robot: the scene's frame takes the focus
    page.mouse.down()
    page.mouse.move(cx + 80, cy + 20, steps=8)
    page.mouse.up()
    assert page.evaluate("document.activeElement.tagName") == "IFRAME"
    store = DataRoot(data_root).label_store(_first_id(data_root))
    before = store.load().version
    lane = _stable_box(page, ".nt-lane-title[data-lane='head']")
    y = lane["y"] + 40
    _drag(page, 2.0, 12.0, y)
    _wait(lambda: "press 1" in page.inner_text(".nt-status"), "the hint")  # and it holds:
    page.keyboard.press("2")  # hotkey 2 = shake
    _wait(lambda: store.load().version == before + 1, "the segment to be saved")
    t0 = float(DataRoot(data_root).read(_first_id(data_root)).timestamps[0])
    new = [s for s in store.load().segments if 1.0 < s.start_s - t0 < s.end_s - t0 < 13.0]
    assert [s.behaviour for s in new] == ["shake"]
    # the keys stay with the timeline: a second range, another digit
    _drag(page, 13.0, 18.0, y)
    page.keyboard.press("1")
    _wait(lambda: store.load().version == before + 2, "the second segment to be saved")
    assert not page.errors, page.errors
    page.close()


def test_every_export_click_downloads_the_labels_shown(server, context, data_root):
    page = _open(context, server + f"?recording={_first_id(data_root)}")

    def download(button: str) -> str:
        with page.expect_download(timeout=12_000) as d:
            page.get_by_role("button", name=button).click()
        return Path(d.value.path()).read_text()

    first = json.loads(download("Export JSON"))
    assert json.loads(download("Export JSON")) == first  # every click, not every other one
    page.evaluate("window.scrollTo(0, 0)")
    lane = _stable_box(page, ".nt-lane-title[data-lane='head']")
    y = lane["y"] + 40
    _drag(page, 0.2, 1.8, y)
    page.keyboard.press("7")  # pick_still
    _wait(lambda: "saved v" in page.inner_text("#neme-status"), "the save")
    time.sleep(1.0)
    after = json.loads(download("Export JSON"))
    assert len(after) == len(first) + 1 and "pick_still" in {d["behaviour"] for d in after}
    rows = download("Export CSV").splitlines()
    header = rows[0].split(",")
    assert {"start_s", "end_s", "start_rel_s", "end_rel_s"} <= set(header)
    new = next(r.split(",") for r in rows[1:] if "pick_still" in r)
    start_rel = float(new[header.index("start_rel_s")])
    assert 0.0 <= start_rel < 1.0  # seconds from the start, as the page shows them
    assert not page.errors, page.errors
    page.close()


def test_a_fresh_page_shows_labels_saved_since_the_server_started(server, context, data_root):
    from app.catalog import DataRoot
    from neme.recording import Segment

    data = DataRoot(data_root)
    rid = data.ids()[1]  # another editor saves the second recording
    t0 = float(data.read(rid).timestamps[0])
    store = data.label_store(rid)
    version = store.load().version
    store.save([Segment(t0 + 0.0, t0 + 60.0, "still", author="erin")], author="erin",
               expected_version=version)  # fmt: skip
    page = _open(context, server)
    row = page.locator("#neme-recordings [role=row]", has_text=rid).first
    cells = [c.strip() for c in row.locator("[role=gridcell], td").all_inner_texts()]
    assert str(version + 1) in cells and "erin" in cells, cells
    page.locator("#neme-recording input").click()
    option = page.get_by_role("option", name=re.compile(re.escape(rid)))
    assert "100% labelled" in option.inner_text()  # all of its 0.7 min
    page.close()


def test_a_reload_reopens_the_recording_and_the_address_names_it(server, context, data_root):
    from app.catalog import DataRoot

    ids = DataRoot(data_root).ids()
    page = _open(context, server + f"?recording={ids[1]}")  # a shared link
    _wait(
        lambda: ids[1] in page.locator("#neme-recording input").input_value(),
        "the link's recording",
    )
    page.locator("#neme-recording input").click()
    page.get_by_role("option", name=re.compile(re.escape(ids[2]))).click()
    _wait(lambda: f"recording={ids[2]}" in page.url, "the address to name the recording")
    page.reload()
    _wait(
        lambda: ids[2] in page.locator("#neme-recording input").input_value(), "the same recording"
    )
    page.goto(server)  # no recording in the address: this user's last
    _wait(lambda: ids[2] in page.locator("#neme-recording input").input_value(), "the last one")
    assert not page.errors, page.errors
    page.close()


def test_a_selected_segment_is_named_alike_everywhere_and_its_fields_say_what_is_wrong(
    server, context, data_root
):
    from app.catalog import DataRoot
    from neme.recording import Segment

    data = DataRoot(data_root)
    rid = data.ids()[3]
    t0 = float(data.read(rid).timestamps[0])
    store = data.label_store(rid)
    store.save([Segment(t0 + 20.5, t0 + 31.0, "pick_still", author="ana")], author="ana",
               expected_version=store.load().version)  # fmt: skip
    page = _open(context, server + f"?recording={rid}")
    seg = _stable_box(page, ".nt-track-seg .nt-seg[data-behaviour='pick_still']")
    page.mouse.click(seg["x"] + seg["width"] / 2, seg["y"] + seg["height"] / 2)  # select it
    _wait(lambda: page.locator("#neme-sel-start input").input_value() == "20.5", "the fields")
    # one name, one count, one unit: the hint, the fields, the table
    hint = page.inner_text(".nt-status")
    assert hint.startswith("Segment 1: Pick + still 20.5 s \u2013 31 s"), hint
    assert page.locator("#neme-sel-end input").input_value() == "31"
    assert page.locator("#neme-sel-index input").first.input_value() == "1"
    table = page.inner_text("#neme-segments")
    assert "Pick + still" in table and "pick_still" not in table

    version = store.load().version
    error = page.locator("#neme-sel-error")

    def apply(start: str, end: str, expect: str) -> str:
        page.locator("#neme-sel-start input").fill(start)
        page.locator("#neme-sel-end input").fill(end)
        page.get_by_role("button", name="Apply", exact=True).click()
        _wait(lambda: expect in error.inner_text(), f"{expect!r} beside the fields")
        return error.inner_text()

    apply("40", "30", "start 40 s is not before end 30 s")
    assert store.load().version == version  # not swapped and saved
    field, msg = page.locator("#neme-sel-start").bounding_box(), error.bounding_box()
    assert 0 < msg["y"] - field["y"] < 250  # beside the field, not in the status line on top
    assert "not before" not in apply("", "30", "start is empty")  # the old error goes
    assert store.load().version == version
    page.locator("#neme-sel-start input").fill("21")
    page.locator("#neme-sel-end input").fill("30")
    page.get_by_role("button", name="Apply", exact=True).click()
    _wait(lambda: store.load().version == version + 1, "the valid bounds to be saved")
    _wait(lambda: not error.inner_text().strip(), "the error to go")
    (saved,) = store.load().segments
    assert (round(saved.start_s - t0, 3), round(saved.end_s - t0, 3)) == (21.0, 30.0)
    assert not page.errors, page.errors
    page.close()


def test_the_comparison_reads_as_finished_and_annotate_gets_its_view_back(
    server, context, data_root
):
    from app.catalog import DataRoot

    rid = DataRoot(data_root).ids()[2]
    page = _open(context, server + f"?recording={rid}")
    page.frame_locator("#neme-scene iframe").locator("canvas").first.wait_for(timeout=60_000)
    # the line under the view names the recording
    _wait(lambda: page.inner_text("#neme-frame").startswith(rid + " "), "the line to name it")
    page.get_by_role("tab", name="Compare policies").click()
    page.wait_for_selector("#neme-compare", timeout=20_000)
    head = page.locator("#neme-summary [role=columnheader]").all_inner_texts()
    assert "mF1 (%)" in " ".join(head) and "1" not in [h.strip() for h in head]  # named at once
    page.click("#neme-compare")
    page.wait_for_selector("#neme-table2 table", timeout=60_000)
    _wait(
        lambda: ":" in page.inner_text("#neme-frame").split("·")[0], "the comparison's robots", 60
    )

    # figure 1: the two right-hand axes apart, the stars explained
    page.wait_for_selector("#neme-fig1-a .y3tick", timeout=60_000)
    time.sleep(1.0)
    boxes = page.evaluate(
        """() => {
          const r = (sel) => [...document.querySelectorAll('#neme-fig1-a ' + sel)]
            .map((e) => e.getBoundingClientRect()).filter((b) => b.width > 0);
          return {y2: r('.y2tick text'), t2: r('.g-y2title text'), y3: r('.y3tick text'),
                  t3: r('.g-y3title text')};
        }"""
    )
    assert boxes["y2"] and boxes["y3"] and boxes["t2"], boxes
    right_of_y2 = max(b["right"] for b in boxes["y2"] + boxes["t2"])
    left_of_y3 = min(b["left"] for b in boxes["y3"] + boxes["t3"])
    assert right_of_y2 < left_of_y3, (right_of_y2, left_of_y3)  # no text over the other's
    legend = page.locator("#neme-fig1-a .legend").first.text_content()
    assert "checkpoint each criterion picks" in legend

    # one colour per policy: the bars and the legend of the 3D view (its robots' colours)
    bars = page.evaluate(
        "[...document.querySelectorAll('#neme-mf1 .trace.bars')].map((t) =>"
        " getComputedStyle(t.querySelector('.point path')).fill)"
    )
    keys = page.evaluate(
        "[...document.querySelectorAll('#neme-scene-legend .neme-key')].map((k) =>"
        " [k.textContent, getComputedStyle(k.firstElementChild).backgroundColor])"
    )
    colours = dict(keys)
    assert "human" in colours and len(keys) == 4, keys
    assert bars == [c for name, c in keys[2:]], (bars, keys)
    # the tables: rounded, in seconds from the start, with units; why four classes
    summary = page.inner_text("#neme-summary")
    assert not re.search(r"\d\.\d{5,}", summary), summary  # no raw floats
    page.get_by_text("DTW alignment of a chunk").click()  # open its accordion
    page.wait_for_selector("#neme-chunks [role=gridcell]", timeout=60_000)
    chunks = page.inner_text("#neme-chunks")
    assert "start (s)" in chunks and "DTW (cm)" in chunks
    assert not re.search(r"\b1[67]\d{8}", chunks), chunks  # no epoch timestamps
    assert "four behaviours of the paper's table 2" in page.inner_text("#neme-compare-notes")
    # a chunk's alignment: its title in two lines, inside the figure
    page.locator("#neme-chunks [role=gridcell]").first.click()
    page.wait_for_selector("#neme-alignment .gtitle", timeout=30_000)
    title = page.locator("#neme-alignment .gtitle").bounding_box()
    plot = page.locator("#neme-alignment .main-svg").first.bounding_box()
    assert plot["x"] <= title["x"] and title["x"] + title["width"] <= plot["x"] + plot["width"]

    # back on Annotate, the view shows the recording being labelled, not the comparison
    page.get_by_role("tab", name="Annotate").click()
    _wait(lambda: page.inner_text("#neme-frame").startswith(rid + " "), "the labelled recording")
    assert rid in page.locator("#neme-recording input").input_value()
    assert not page.errors, page.errors
    page.close()


def test_the_small_things_of_the_annotator_s_day(server, context, data_root):
    from app.catalog import DataRoot
    from neme.recording import Segment

    data = DataRoot(data_root)
    rid = data.ids()[5]  # a recording no other test labels
    store = data.label_store(rid)
    page = _open(context, server + f"?recording={rid}")
    # ? shows every key
    lane = _stable_box(page, ".nt-lane-title[data-lane='head']")
    page.mouse.click(_x(page, 35.0), lane["y"] + 40)
    page.keyboard.press("?")
    sheet = page.locator(".nt-help")
    _wait(lambda: sheet.is_visible(), "the shortcut sheet")
    assert "Handwave" in sheet.inner_text() and "undo" in sheet.inner_text()
    page.keyboard.press("Escape")
    _wait(lambda: not sheet.is_visible(), "the sheet to close")
    # a lane's title has its own strip: the curves start below it
    title = page.locator(".nt-lane-title[data-lane='head']").bounding_box()
    top = page.evaluate(
        "(() => { const d = document.querySelector('.nt-plot')._fullLayout; const ya = d.yaxis;"
        " return d.margin.t + (1 - ya.domain[1]) * d._size.h; })()"
    )
    plot_y = page.locator(".nt-plot").bounding_box()["y"]
    assert plot_y + top >= title["y"] + title["height"] - 1, (plot_y + top, title)
    # NeME's suggestions on a recording with no labels: nothing to disagree with, no red strip
    page.get_by_text("NeME suggestions").click()
    page.get_by_role("button", name="Suggest", exact=True).click()
    page.wait_for_selector(".nt-track-sugg .nt-sugg", timeout=60_000)
    assert page.locator(".nt-track-sugg .nt-dis").count() == 0
    # an empty name saves nothing under the last name
    page.locator("#neme-author input, #neme-author textarea").first.fill("")
    page.locator("#neme-author input, #neme-author textarea").first.press("Tab")
    time.sleep(1.0)
    before = store.load().version
    _drag(page, 2.0, 6.0, lane["y"] + 40)
    page.keyboard.press("1")
    _wait(lambda: "author" in page.inner_text("#neme-status"), "the refusal")
    assert store.load().version == before
    # a conflict: the segment that is not saved is drawn apart from the saved ones
    page.locator("#neme-author input, #neme-author textarea").first.fill("ana")
    page.locator("#neme-author input, #neme-author textarea").first.press("Tab")
    time.sleep(1.0)
    t0 = float(data.read(rid).timestamps[0])
    store.save([Segment(t0 + 30.0, t0 + 33.0, "still", author="bo")], author="bo",
               expected_version=before)  # fmt: skip  # someone else saves meanwhile
    _drag(page, 10.0, 14.0, lane["y"] + 40)
    page.keyboard.press("2")
    _wait(lambda: "conflict" in page.inner_text("#neme-status"), "the conflict")
    page.wait_for_selector(".nt-seg.nt-unsaved[data-behaviour='shake']", timeout=20_000)
    assert page.locator(".nt-seg.nt-unsaved").count() == 1
    assert not page.errors, page.errors
    page.close()


def _name(page, who: str) -> None:
    field = page.locator("#neme-author input, #neme-author textarea").first
    field.fill(who)
    field.press("Tab")


def _blind_pass(context, url: str, who: str, a: float, b: float) -> None:
    """``who`` labels a shake from ``a`` to ``b`` s in their blind pass of the page at ``url``."""
    page = _open(context, url)
    assert page.locator("#neme-blind input").is_checked()
    _name(page, who)
    _wait(lambda: f"your blind pass ({who}" in page.inner_text("#neme-status"), "the pass")
    assert page.locator(".nt-track-seg .nt-seg").count() == 0  # no one else's labels
    lane = _stable_box(page, ".nt-lane-title[data-lane='head']")
    _drag(page, a, b, lane["y"] + 40)
    page.keyboard.press("2")  # shake
    _wait(lambda: "saved v1" in page.inner_text("#neme-status"), "the pass to be saved")
    page.close()


def test_two_blind_passes_are_compared_and_reviewed_into_the_labels(server, context, data_root):
    from app.catalog import DataRoot

    data = DataRoot(data_root)
    rid = data.ids()[4]  # a recording no other test labels
    store = data.label_store(rid)
    before = store.load().version
    for who, (a, b) in (("ana", (5.0, 15.0)), ("bob", (5.4, 15.0))):
        _blind_pass(context, server + f"?recording={rid}&blind=1", who, a, b)
    assert store.load().version == before  # the recording's labels are untouched
    page = _open(context, server + f"?recording={rid}")
    _name(page, "eve")
    time.sleep(1.0)
    page.get_by_role("tab", name="Review").click()
    _wait(lambda: "ana vs bob" in page.inner_text("#neme-agreement-summary"), "the agreement")
    summary = page.inner_text("#neme-agreement-summary")
    assert re.search(r"kappa 0\.9\d \(almost perfect\)", summary), summary
    assert "1 matched within ±1 s" in summary and "0 of 1 candidates decided" in summary
    assert "Handshake" in page.inner_text("#neme-agreement")
    page.locator("#neme-candidates [role=gridcell]").first.click()
    _wait(lambda: page.locator("#neme-review-index input").input_value() == "1", "the choice")
    page.locator("#neme-review-end input").fill("14")
    page.locator("#neme-fix").click()
    _wait(lambda: "saved v" in page.inner_text("#neme-review-status"), "the decision")
    saved = store.load()
    assert saved.version == before + 1 and saved.author == "eve"
    assert saved.review["action"] == "fix" and saved.review["from"] == ["ana", "bob"]
    t0 = float(data.read(rid).timestamps[0])
    (seg,) = saved.segments
    assert seg.behaviour == "shake" and seg.end_s - t0 == pytest.approx(14.0)
    _wait(lambda: "fixed by eve" in page.inner_text("#neme-candidates"), "the decided row")
    _shot(page, "review.png")
    # back on Annotate, the reviewed labels are there without a reload
    page.get_by_role("tab", name="Annotate").click()
    page.wait_for_selector(".nt-track-seg .nt-seg[data-behaviour='shake']", timeout=20_000)
    assert not page.errors, page.errors
    page.close()


def test_where_to_look_next_ranks_what_neme_doubts_and_goes_there(server, context, data_root):
    from app.catalog import DataRoot
    from neme.classifier.uncertainty import rank_recordings, regions

    data = DataRoot(data_root)
    rid = data.ids()[2]
    (name, _), *_ = data.neme_checkpoints()
    preds = data.predictions(rid, name)
    expected = regions(preds.timestamps, preds.probabilities, score="uncertainty", top=3)
    t0 = float(preds.timestamps[0])
    page = _open(context, server + f"?recording={rid}")
    page.get_by_text("Where to look next").click()
    page.locator("#neme-next-score input").click()
    page.get_by_role("option", name="NeME unsure").click()
    page.locator("#neme-next-rank").click()
    page.wait_for_selector("#neme-next-regions [role=gridcell]", timeout=60_000)
    rows = page.locator("#neme-next-regions [role=row]")
    starts = [float(rows.nth(k).locator("[role=gridcell]").nth(1).inner_text()) for k in (1, 2, 3)]
    assert starts == pytest.approx([round(r.start_s - t0, 1) for r in expected], abs=0.05)
    # every recording ranked as the library ranks them
    items = [(r, (p := data.predictions(r, name)).timestamps, p.probabilities, ())
             for r in data.ids()]  # fmt: skip
    best = rank_recordings(items, score="uncertainty")["recording"].tolist()
    page.wait_for_selector("#neme-next-recordings [role=gridcell]", timeout=60_000)
    listed = page.locator("#neme-next-recordings [role=row]")
    shown = [listed.nth(k + 1).locator("[role=gridcell]").first.inner_text() for k in range(6)]
    assert shown == best
    # a region: the timeline shows it and the cursor (and the robot) go to its start
    rows.nth(2).locator("[role=gridcell]").first.click()
    stats = "window.__nemeTimeline.state.timeline.api.stats()"
    a, b = expected[1].start_s - t0, expected[1].end_s - t0
    _wait(lambda: abs((page.evaluate(stats)["cursor"] or -1) - a) < 0.06, "the cursor to go there")

    def framed():  # the view zooms to the region (after the cursor, on a loaded machine)
        lo, hi = page.evaluate(stats)["range"]
        return lo <= a < b <= hi + 0.11 and hi - lo < 3 * (b - a)

    _wait(framed, "the view to frame the region")
    _wait(lambda: f"t = {a:.1f} s" in page.inner_text("#neme-frame"), "the robot to follow")
    # a recording: it opens
    other = next(r for r in best if r != rid)
    listed.nth(best.index(other) + 1).locator("[role=gridcell]").first.click()
    _wait(lambda: other in page.locator("#neme-recording input").input_value(), "it to open")
    _wait(lambda: page.inner_text("#neme-frame").startswith(other), "its view")
    assert not page.errors, page.errors
    page.close()


def test_the_labels_lane_and_the_3d_view_stay_in_sight_at_1366_by_768(server, context, data_root):
    from app.catalog import DataRoot

    rid = DataRoot(data_root).ids()[5]
    page = _open(context, server + f"?recording={rid}")
    page.set_viewport_size({"width": 1366, "height": 768})
    page.get_by_text("NeME suggestions").click()
    page.get_by_role("button", name="Suggest", exact=True).click()  # the NeME lanes on
    page.wait_for_selector(".nt-track-sugg .nt-sugg", timeout=60_000)
    page.wait_for_selector(".nt-lane-title[data-lane='probabilities']", timeout=30_000)
    time.sleep(1.0)

    def in_sight(selector: str) -> bool:
        box = page.locator(selector).first.bounding_box()
        return box is not None and box["y"] >= -1 and box["y"] + box["height"] <= 768 + 1

    assert in_sight(".nt-track-seg") and in_sight(".nt-main"), "below the fold at 768 px"
    canvas = "#neme-scene iframe"
    assert in_sight(canvas)
    # using what is below the timeline: the fields, the suggestions, the probabilities
    for target in ("#neme-sel-start", "#neme-segments", "#neme-recordings"):
        page.locator(target).scroll_into_view_if_needed()
        time.sleep(0.5)
        assert in_sight(".nt-track-seg"), f"the labels lane scrolled away at {target}"
        assert in_sight(canvas), f"the 3D view scrolled away at {target}"
    _shot(page, "annotate-1366x768.png")
    assert not page.errors, page.errors
    page.close()


def test_the_3d_view_shows_the_robot_and_follows_the_timeline_cursor(server, context, data_root):
    from app.catalog import DataRoot

    page = _open(context, server + f"?recording={_first_id(data_root)}")
    frame = page.frame_locator("#neme-scene iframe")
    canvas = frame.locator("canvas").first
    canvas.wait_for(timeout=60_000)

    def rendered():
        img = _image(canvas)
        return img if img.std() > 8 and len(np.unique(img.reshape(-1, 3), axis=0)) > 200 else None

    before = _wait(rendered, "the robot to be drawn", 60)
    # move the cursor on the timeline to the middle of the first wave of the ground truth
    rec = DataRoot(data_root).read(_first_id(data_root))
    wave = next(s for s in rec.segments if s.behaviour in ("wave", "pick", "shake"))
    t = (wave.start_s + wave.end_s) / 2 - float(rec.timestamps[0])
    axis = _stable_box(page, ".nt-main")
    page.mouse.click(_x(page, t), axis["y"] + axis["height"] - 10)
    frame_no = round(t * 10)
    _wait(
        lambda: (
            f"frame {frame_no} " in page.inner_text("#neme-frame")
            or f"frame {frame_no - 1} " in page.inner_text("#neme-frame")
            or f"frame {frame_no + 1} " in page.inner_text("#neme-frame")
        ),
        "the scene to follow",
    )

    def changed():
        img = _image(canvas)
        return img if np.abs(img - before).mean() > 0.5 else None

    after = _wait(changed, "the pose on screen to change", 30)
    assert after.std() > 8
    # one set of playback controls: the page's (viser's own panel is not drawn)
    for name in ("Play", "Frame", "Speed"):
        assert frame.get_by_text(name, exact=True).count() == 0, f"viser's own {name!r} control"
    shown = page.inner_text("#neme-frame")
    page.locator("#neme-play").click()
    _wait(lambda: page.inner_text("#neme-frame").split("·")[1] != shown.split("·")[1], "Play")
    page.locator("#neme-pause").click()
    _shot(page, "scene.png")
    assert not page.errors, page.errors
    page.close()


def test_each_tab_has_its_own_scene_and_cursor(server, context):
    one, two = _open(context, server), _open(context, server)
    for page in (one, two):
        page.frame_locator("#neme-scene iframe").locator("canvas").first.wait_for(timeout=60_000)
        _wait(lambda p=page: "frame 0 " in p.inner_text("#neme-frame"), "the scene to start at 0")
    axis = _stable_box(one, ".nt-main")
    one.mouse.click(_x(one, 30.0), axis["y"] + axis["height"] - 10)
    _wait(lambda: "frame 0 " not in one.inner_text("#neme-frame"), "tab one's scene to move")
    time.sleep(1.0)  # several timer ticks of tab two
    assert "frame 0 " in two.inner_text("#neme-frame")
    assert one.locator("#neme-scene iframe").get_attribute("src") != two.locator(
        "#neme-scene iframe"
    ).get_attribute("src")
    one.close()
    two.close()


def test_comparing_two_policies_shows_their_mf1(server, context, data_root):
    from app.evaluate import EvaluationData

    page = _open(context, server)
    _compare(page)
    expected = EvaluationData(data_root).compare("noisy", "epoch_03", "oracle", "replay")
    text = page.inner_text("#neme-mf1")
    for side in ("scores_a", "scores_b"):
        value = expected[side].loc["average", "mF1"]
        assert f"{value:.1f}" in text, (value, text[:400])
    assert "noisy" in page.inner_text("#neme-table2") and "oracle" in page.inner_text(
        "#neme-table2"
    )
    table, scene = (
        page.locator("#neme-table2").bounding_box(),
        page.locator("#neme-scene").bounding_box(),
    )
    assert table["x"] + table["width"] <= scene["x"] + 1, (table, scene)
    assert page.evaluate("getComputedStyle(document.querySelector('#neme-table2')).overflowX") in (
        "auto",
        "scroll",
    )  # a wide table scrolls, never overlaps
    _shot(page, "compare.png")
    assert not page.errors, page.errors
    page.close()


def test_the_comparison_says_which_criterion_predicts_sr_and_marks_its_pick(
    server, context, data_root
):
    from conftest import write_bench_log

    from app.evaluate import EvaluationData
    from neme.evaluation.selection import STUDY_CRITERIA, pick

    # the bench's trials of noisy: fewer successes as the noise grows
    per_subject = {"epoch_01": [9, 7, 8], "epoch_02": [6, 4, 8], "epoch_03": [1, 3, 2]}
    write_bench_log(
        data_root / "policies" / "noisy" / "bench" / "trials.csv",
        "noisy",
        {ck: dict(zip(("p1", "p2", "p3"), ks)) for ck, ks in per_subject.items()},
    )
    study = EvaluationData(data_root).study()
    assert study is not None and {"mF1", "dtw"} <= set(study.present)
    page = _open(context, server)
    _compare(page)
    page.get_by_text("Which criterion predicts SR").click()
    page.wait_for_selector("#neme-study table", timeout=60_000)
    text = page.inner_text("#neme-study")
    assert all(c in text for c in study.present), text[:400]
    table = study.scope("noisy")

    def marked(criterion: str) -> str:
        values = study.table[study.table.policy == "noisy"][criterion].to_numpy(float)
        checkpoints = list(study.table[study.table.policy == "noisy"].checkpoint)
        return f"{criterion} picks {checkpoints[pick(values, STUDY_CRITERIA[criterion])]}"

    assert table.loc["mF1", "direction"] == "higher"
    page.wait_for_function(
        "t => document.querySelector('#neme-study-plot').innerText.includes(t)",
        arg=marked("mF1"),
        timeout=60_000,
    )
    box = page.locator("#neme-study-criterion input")
    box.click()
    box.fill("dtw")
    page.keyboard.press("Enter")
    page.wait_for_function(
        "t => document.querySelector('#neme-study-plot').innerText.includes(t)",
        arg=marked("dtw"),
        timeout=60_000,
    )
    assert not page.errors, page.errors
    page.close()


def test_every_route_is_behind_the_login_when_auth_is_set(eval_root, context):
    import httpx

    from app.main import create_app

    with serving(create_app(eval_root, auth=[("ana", "pw")])) as base:
        port = base.rsplit(":", 1)[1]
        with httpx.Client(base_url=base) as c:
            assert c.post("/scene-cursor/abc", params={"t": 1.0}).status_code == 401
            assert c.get("/neme-static/timeline.js").status_code == 401
            assert c.get("/config").status_code == 401
            assert c.get("/scene/abc/").status_code == 404  # a scene is reached by its key only
            rid = _first_id(eval_root)
            assert c.get(f"/camera/{rid}").status_code == 401
            assert c.get(f"/camera/{rid}/head_rgb", params={"t": 0}).status_code == 401
            r = c.post("/login", data={"username": "ana", "password": "wrong"})
            assert r.status_code >= 400
            r = c.post("/login", data={"username": "ana", "password": "pw"})
            assert r.status_code == 200, r.text
            assert c.get("/neme-static/timeline.js").status_code == 200
            assert c.get("/scene/abc/").status_code == 404
            assert c.post("/scene-cursor/abc", params={"t": 1.0}).status_code == 404
            assert c.get(f"/camera/{rid}").json()["streams"] == []  # no camera: no panel
            assert c.get("/camera/not-a-recording").status_code == 404
            assert json.loads(c.get("/config").text)

        # In the browser: log in, and the 3D view (from the other loopback name, where the
        # login cookie is not sent) draws the robot; its key is known to this page only.
        page = context.new_page()
        page.goto(base + "/")
        page.locator("input[type=text], input:not([type])").first.fill("ana")
        page.locator("input[type=password]").first.fill("pw")
        page.keyboard.press("Enter")
        page.wait_for_selector("#neme-scene iframe", timeout=60_000)
        src = page.locator("#neme-scene iframe").get_attribute("src")
        assert src.startswith(f"http://localhost:{port}/scene/"), src
        canvas = page.frame_locator("#neme-scene iframe").locator("canvas").first
        canvas.wait_for(timeout=60_000)
        _wait(lambda: _image(canvas).std() > 8, "the robot to be drawn after the login", 60)
        with httpx.Client(base_url=base) as c:
            key = src.rstrip("/").rsplit("/", 1)[1]
            assert c.get(f"/scene/{key}/").status_code == 200  # the key is the authorisation
            assert c.post(f"/scene-cursor/{key}", params={"t": 1.0}).status_code == 401
        page.close()
