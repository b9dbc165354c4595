"""The camera panel in a real Chromium: the frame at the cursor, frame-accurate, and scrubbing it
moves the timeline's cursor and the robot.

One recording of a copy of ``eval_root`` gets a camera stream whose frames show their own log
frame number (:mod:`camera_frames`), timed like the robot's camera: 30 Hz with jitter, a few
log rows lost. The page's image is read back pixel by pixel (drawn on a canvas in the page).
"""

from __future__ import annotations

import base64
import io
import shutil
import time

import numpy as np
import pytest
from camera_frames import read_index, write_index_stream
from conftest import CHROMIUM, chromium, serving
from test_app_browser import _image, _open, _shot, _stable_box, _wait, _x

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")
if not CHROMIUM:
    pytest.skip("chromium is not installed", allow_module_level=True)


@pytest.fixture(scope="module")
def camera_root(eval_root, tmp_path_factory):
    """(data root, recording id, the camera's log numbers and times, seconds from the start)."""
    from app.catalog import DataRoot

    root = tmp_path_factory.mktemp("camera") / "data"
    shutil.copytree(eval_root, root)
    data = DataRoot(root)
    rid = data.ids()[0]
    rec = data.read(rid)
    t0 = float(rec.timestamps[0])
    rng = np.random.default_rng(7)
    n = int((rec.duration_s - 0.5) * 30)
    numbers = np.setdiff1d(np.arange(n), [100, 101, 250])  # rows the log lost
    times = t0 + 0.05 + numbers / 30.0 + rng.uniform(-4e-3, 4e-3, len(numbers))
    write_index_stream(data.path_of(rid), "realsense_rgb", numbers, times, n_images=n)
    return root, rid, numbers, times - t0


@pytest.fixture(scope="module")
def server(camera_root):

    from app.main import create_app

    with serving(create_app(camera_root[0])) as base:
        yield base + "/"


@pytest.fixture(scope="module")
def context():
    with sync_api.sync_playwright() as p, chromium(p, "neme-camera-", 1500, 1000) as ctx:
        yield ctx


_PIXELS = """() => {
  const img = document.querySelector('#neme-camera .nc-image');
  if (!img || !img.complete || !img.naturalWidth) return null;  // a new frame still loading
  const c = document.createElement('canvas');
  c.width = img.naturalWidth; c.height = img.naturalHeight;
  c.getContext('2d').drawImage(img, 0, 0);
  return c.toDataURL('image/png');
}"""


def _shown_number(page) -> int | None:
    """The frame number the panel's image shows, read from its pixels (None while the next
    frame is still loading)."""
    from PIL import Image

    url = page.evaluate(_PIXELS)
    if url is None:
        return None
    img = Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))).convert("RGB")
    return read_index(np.asarray(img))


def _expected(numbers: np.ndarray, rel: np.ndarray, t: float) -> int:
    """The reference: the log number of the latest frame at or before ``t`` (the first frame
    before the camera starts)."""
    ok = rel <= t + 1e-4
    return int(numbers[ok][-1]) if ok.any() else int(numbers[0])


def _settled(page, want: int) -> int | None:
    """The number shown once the panel has drawn frame ``want`` (or what it shows after 10 s)."""
    try:
        _wait(lambda: _shown_number(page) == want, f"frame {want} in the panel", 10)
    except AssertionError:
        pass
    return _shown_number(page)


def test_the_panel_shows_the_frame_at_or_before_the_cursor(server, context, camera_root):
    _, rid, numbers, rel = camera_root
    page = _open(context, server + f"?recording={rid}")
    page.wait_for_selector("#neme-camera:not([hidden]) .nc-image[src]", timeout=30_000)
    api = "window.__nemeTimeline.state.timeline.api"
    # the cursor moved by a click on the time axis, as a user does
    axis = _stable_box(page, ".nt-main")
    for t in (3.0, 17.4, 30.0):
        page.mouse.click(_x(page, t), axis["y"] + axis["height"] - 10)
        _wait(lambda t=t: abs((page.evaluate(f"{api}.cursor()") or -1) - t) < 0.2, "the cursor")
        at = page.evaluate(f"{api}.cursor()")
        assert _settled(page, _expected(numbers, rel, at)) == _expected(numbers, rel, at), at
    # exact times: on a frame, a millisecond before one, inside the lost rows, before the first
    k = 60
    lost = float(rel[np.searchsorted(numbers, 100) - 1]) + 0.04  # frame 99 shown until 102
    for t in (rel[k], rel[k] - 0.001, rel[k] + 0.001, lost, 0.0, float(rel[-1]) + 0.2):
        t = round(float(t), 4)
        page.evaluate(f"{api}.setCursor({t}, true)")
        want = _expected(numbers, rel, t)
        assert _settled(page, want) == want, t
        caption = page.inner_text("#neme-camera .nc-caption")
        assert f"log frame {want}" in caption
    # the import's report is under the panel: which frames are never shown
    assert "no log row times: frame(s) 100-101, 250" in page.inner_text("#neme-camera .nc-notes")
    assert not page.errors, page.errors
    page.close()


def test_scrubbing_the_camera_moves_the_cursor_and_the_robot(server, context, camera_root):
    _, rid, numbers, rel = camera_root
    page = _open(context, server + f"?recording={rid}")
    page.wait_for_selector("#neme-camera:not([hidden]) .nc-image[src]", timeout=30_000)
    canvas = page.frame_locator("#neme-scene iframe").locator("canvas").first
    canvas.wait_for(timeout=60_000)
    _wait(lambda: _image(canvas).std() > 8, "the robot to be drawn", 60)
    time.sleep(1.0)
    before = _image(canvas)
    api = "window.__nemeTimeline.state.timeline.api"
    # drag the scrubber's thumb two thirds of the way, as a user does
    scrub = page.locator("#neme-camera .nc-scrub")
    box = scrub.bounding_box()
    page.mouse.move(box["x"] + 4, box["y"] + box["height"] / 2)
    page.mouse.down()
    page.mouse.move(box["x"] + box["width"] * 0.66, box["y"] + box["height"] / 2, steps=12)
    page.mouse.up()
    row = int(scrub.input_value())
    assert row > 0.5 * len(numbers)
    want = int(numbers[row])  # the table's rows are the kept log frames in order
    assert _settled(page, want) == want
    t = float(rel[row])
    _wait(lambda: abs(page.evaluate(f"{api}.cursor()") - t) < 1e-3, "the cursor to follow")
    frame_no = int(np.floor(t * 10 + 1e-6))
    _wait(
        lambda: any(
            f"frame {f} " in page.inner_text("#neme-frame") for f in (frame_no, frame_no + 1)
        ),
        "the scene to follow",
    )
    _wait(lambda: np.abs(_image(canvas) - before).mean() > 0.5, "the pose on screen to change", 30)
    # a frame step with the arrow key on the image: the next camera frame, and the cursor
    page.locator("#neme-camera .nc-image").focus()
    page.keyboard.press("ArrowRight")
    want = int(numbers[row + 1])
    assert _settled(page, want) == want
    _wait(lambda: abs(page.evaluate(f"{api}.cursor()") - float(rel[row + 1])) < 1e-3, "a step")
    assert not page.errors, page.errors
    page.close()


def test_the_panel_plays_at_1x_with_the_scene_and_never_steps_back(server, context, camera_root):
    _, rid, _, _ = camera_root
    page = _open(context, server + f"?recording={rid}")
    page.wait_for_selector("#neme-camera:not([hidden]) .nc-image[src]", timeout=30_000)
    page.frame_locator("#neme-scene iframe").locator("canvas").first.wait_for(timeout=60_000)
    page.locator("#neme-play").click()
    _wait(lambda: page.evaluate("window.NemeCamera.stats().playing"), "the panel to play")
    seen = []
    start = time.monotonic()
    while time.monotonic() - start < 4.0:
        seen.append((time.monotonic(), float(page.evaluate("window.NemeCamera.stats().shown.t"))))
        time.sleep(0.05)
    page.locator("#neme-pause").click()
    times = np.array([t for _, t in seen])
    assert np.all(np.diff(times) >= 0), "the video stepped back while playing"
    rate = (times[-1] - times[0]) / (seen[-1][0] - seen[0][0])
    assert 0.6 < rate < 1.5, rate  # 1x, give or take a loaded machine
    # frames all along, not a few jumps (a 30 Hz video; a loaded machine shows fewer of them)
    shown = np.unique(times)
    assert len(shown) > 10 and np.diff(shown).max() < 1.0, shown
    page.close()


def test_a_recording_without_a_camera_hides_the_panel_and_one_with_its_head_camera_shows_it(
    server, context, camera_root
):
    from app.catalog import DataRoot
    from neme.synth.head_camera import write_head_camera

    root, rid, _, _ = camera_root
    data = DataRoot(root)
    bare, synthetic = [i for i in data.ids() if i != rid][:2]
    page = _open(context, server + f"?recording={bare}")
    time.sleep(2.0)  # the panel asks for the recording's streams
    assert page.locator("#neme-camera").get_attribute("hidden") is not None
    assert page.locator("#neme-camera").is_hidden()
    # the synthetic world's head camera (as the demo has it): the panel comes back
    write_head_camera(data.path_of(synthetic), data.read(synthetic))
    page.goto(server + f"?recording={synthetic}")
    page.wait_for_selector("#neme-camera:not([hidden]) .nc-image[src]", timeout=30_000)
    assert page.inner_text("#neme-camera .nc-caption").startswith("frame 0 / ")
    axis = _stable_box(page, ".nt-main")
    page.mouse.click(_x(page, 20.0), axis["y"] + axis["height"] - 10)
    _wait(lambda: page.get_attribute("#neme-camera", "data-frame") not in (None, "0"), "a frame")
    _shot(page, "camera.png")
    page.close()
