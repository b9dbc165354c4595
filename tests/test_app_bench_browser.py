"""A benched trial replayed in the app, in a real Chromium: its verdict and reason on the
timeline, the robot, the human and the payload in the 3D scene, the cursor scrubbing it."""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import CHROMIUM, chromium, serving

pytestmark = pytest.mark.browser

pytest.importorskip("mujoco")
sync_api = pytest.importorskip("playwright.sync_api")
if not CHROMIUM:
    pytest.skip("chromium is not installed", allow_module_level=True)


def _wait(cond, what: str, timeout: float = 30.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = cond()
        if v:
            return v
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture(scope="module")
def app_server(benched_root):

    from app.main import create_app

    api = create_app(benched_root)
    with serving(api) as base:
        yield api, base + "/"


def test_a_benched_trial_replays_in_3d_with_its_verdict_on_the_timeline(app_server, benched_root):
    from app.bench import BenchReplays

    api, url = app_server
    replays = BenchReplays(benched_root)
    last = replays.checkpoints("tiny")[-1]  # the tab shows the last checkpoint's trials
    row = replays.trials("tiny", last, behaviour="pick").iloc[0]
    expected = replays.replay("tiny", last, row["trial_id"])
    ep = expected.record.episode
    with sync_api.sync_playwright() as p, chromium(p, "neme-bench-", 1500, 1000) as ctx:
        page = ctx.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(url)
        page.frame_locator("#neme-scene iframe").locator("canvas").first.wait_for(timeout=60_000)
        page.get_by_role("tab", name="Bench replays").click()
        trials = page.locator("#neme-bench-trials")
        _wait(lambda: row["trial_id"] in trials.inner_text(), "the trial log in the table", 60)
        trials.get_by_text(row["trial_id"], exact=True).first.click()
        # the verdict and its reason, above the timeline and as the referee lane's title
        verdict = page.locator("#neme-bench-verdict")
        _wait(lambda: row["reason"] in verdict.inner_text(), "the verdict to be shown")
        lane = page.locator("#bench-timeline .nt-lane-title[data-lane='events']")
        lane.wait_for(timeout=30_000)
        assert row["reason"] in lane.inner_text()
        kind = "success" if row["success"] else "failure"
        assert page.locator(f"#bench-timeline .nt-ev[data-kind='{kind}']").count() == 1
        assert page.locator("#bench-timeline .nt-ev[data-kind='cue']").count() == 1
        # the tab's scene shows this trial: the robot at its base pose, the payload box
        scenes = api.state.scenes
        scene = _wait(
            lambda: next(
                (scenes.find(s) for s in scenes.sessions
                 if scenes.find(s) and scenes.find(s).recording_id == expected.id),
                None,
            ),
            "the scene to load the trial",
        )  # fmt: skip
        # scrub: click the timeline where the payload is in play, late in the trial
        live = np.flatnonzero(np.isfinite(ep.box).all(axis=1))
        k = int(live[len(live) * 3 // 4])
        page.evaluate("document.querySelector('#bench-timeline .nt-main').scrollIntoView()")
        time.sleep(0.5)
        main = page.locator("#bench-timeline .nt-main").bounding_box()
        title = page.locator("#bench-timeline .nt-lane-title[data-lane='events']").bounding_box()
        x = main["x"] + page.evaluate(
            f"window.__nemeTimeline.state['bench-timeline'].api.x2px({ep.t[k]})"
        )
        page.mouse.click(x, title["y"] + 25)  # on the referee's lane (a replay: click = cursor)
        _wait(lambda: abs(scene.frame - k) <= 1, f"the scene to move to frame {k}")
        f = scene.frame
        node = scene.box_node("payload")
        assert node.visible
        np.testing.assert_allclose(node.position, ep.box[f], atol=1e-6)
        root = scene.robot_root()
        np.testing.assert_allclose(root.position[:2], ep.base[f, :2], atol=1e-6)
        _wait(lambda: f"frame {f} " in page.inner_text("#neme-frame"), "the frame readout")
        # playing moves the cursor of the bench timeline
        page.click("#neme-play")
        _wait(
            lambda: (
                page.evaluate("window.__nemeTimeline.state['bench-timeline'].api.stats().cursor")
                > ep.t[f] + 0.5
            ),
            "the bench timeline's cursor to follow playback",
        )
        page.click("#neme-pause")
        assert not errors, errors
        page.close()


def test_the_summary_names_the_winner_replays_its_trials_and_exports_one_file(
    app_server, benched_root
):
    import re
    from pathlib import Path

    api, url = app_server
    log = __import__("pandas").read_csv(benched_root / "policies" / "tiny" / "bench" / "trials.csv")
    with sync_api.sync_playwright() as p, chromium(p, "neme-summary-", 1500, 1000) as ctx:
        page = ctx.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(url)
        page.frame_locator("#neme-scene iframe").locator("canvas").first.wait_for(timeout=60_000)
        page.get_by_role("tab", name="Summary").click()
        head = page.locator("#neme-stake-headline")
        _wait(lambda: "wins" in head.inner_text(), "the headline", 60)
        picked = re.search(r"tiny at (epoch_\d+) wins: picked by mF1", head.inner_text()).group(1)
        sr = 100 * log[log["checkpoint"] == picked]["success"].astype(bool).mean()
        assert f"success rate (bench, simulated) is {sr:.0f}%" in head.inner_text()
        assert "Spearman" in page.inner_text("#neme-stake-reasons")
        assert "mF1" in page.inner_text("#neme-stake-criteria")
        page.wait_for_selector("#neme-stake-fig1 .main-svg", timeout=30_000)
        # the failed trial in the 3D view: the scene loads a bench episode of the winner
        page.locator("#neme-stake-bad").click()
        _wait(lambda: "✖ failure" in page.inner_text("#neme-stake-replay"), "the replay line")
        _wait(lambda: page.inner_text("#neme-frame").startswith("bench"), "the bench trial in 3D")
        assert picked in page.inner_text("#neme-frame")
        # one click, one self-contained file with the same headline
        with page.expect_download(timeout=20_000) as d:
            page.locator("#neme-stake-export").click()
        html = Path(d.value.path()).read_text(encoding="utf-8")
        assert head.inner_text().lstrip("# ").strip() in html
        assert not re.search(r"<(script|link|img)[^>]+(src|href)=", html)
        assert html.count("Plotly.addFrames") == len(
            set(log[log["checkpoint"] == picked]["success"])
        )
        assert not errors, errors
        page.close()
