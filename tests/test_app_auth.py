"""The login means it: nothing of the data before it, throttled guessing, hashed passwords,
roles, the login as the author, scene keys that die with the session, no file outside the root."""

from __future__ import annotations

import logging
import shutil
import time

import httpx
import pytest
from conftest import CHROMIUM, chromium, serving

from app.accounts import Accounts, LoginThrottle, hash_password
from app.main import AppConfigError, parse_auth


def _wait(cond, what: str, timeout: float = 30.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = cond()
        if v:
            return v
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def test_accounts_hash_passwords_and_know_roles(tmp_path):
    f = tmp_path / "users.txt"
    f.write_text(
        "# who may log in\n"
        f"ana:{hash_password('ana-secret', n=2**10)}\n"
        f"vic:{hash_password('vic-secret', n=2**10)}:viewer\n"
        "bo:plain:with:colons\n"
    )
    accounts = parse_auth(None, f)
    assert accounts.check("ana", "ana-secret") and not accounts.check("ana", "vic-secret")
    assert accounts.role("ana") == "annotator" and accounts.role("vic") == "viewer"
    assert accounts.check("bo", "plain:with:colons") and not accounts.check("nobody", "x")
    assert "secret" not in repr(accounts._by_user["ana"])  # never printed
    (tmp_path / "bad.txt").write_text("ana:scrypt$1$2\n")
    with pytest.raises(AppConfigError, match=r"bad.txt:1: a scrypt hash has 6 fields"):
        parse_auth(None, tmp_path / "bad.txt")
    with pytest.raises(AppConfigError, match="--auth: expected USER:PASSWORD"):
        parse_auth("ana")


def test_the_throttle_backs_off_per_client_and_per_user():
    now = [0.0]
    t = LoginThrottle(free=5, clock=lambda: now[0])
    for _ in range(5):
        assert t.wait_s("10.0.0.1", "ana") == 0
        t.record("10.0.0.1", "ana", ok=False)
    assert t.wait_s("10.0.0.1", "ana") == pytest.approx(1.0)
    assert t.wait_s("10.0.0.2", "ana") == pytest.approx(1.0)  # the user is throttled anywhere
    assert t.wait_s("10.0.0.1", "bo") == pytest.approx(1.0)  # and the client for any user
    now[0] = 1.5
    t.record("10.0.0.1", "ana", ok=False)
    assert t.wait_s("10.0.0.9", "ana") == pytest.approx(2.0)  # twice as long each time
    t.record("10.0.0.9", "ana", ok=True)
    assert t.wait_s("10.0.0.9", "ana") == 0  # a right login clears the user's failures
    now[0] = 10_000.0
    assert t.wait_s("10.0.0.1", "bo") == 0  # failures older than the window are forgotten


def test_files_outside_the_data_root_are_never_opened(eval_root, tmp_path):
    from app.catalog import OUTSIDE, DataRoot, DataRootError

    root = tmp_path / "data"
    shutil.copytree(eval_root, root)
    secret = tmp_path / "secret.txt"
    secret.write_text("root:x:0:0:the first bytes of a private file")
    (root / "recordings" / "evil.mcap").symlink_to(secret)
    first = sorted((root / "recordings").glob("s*.mcap"))[0]
    side = first.with_name(first.name + ".labels.json")
    side.symlink_to(secret)
    data = DataRoot(root)
    entries = {e.path.name: e for e in data.recordings()}
    evil = entries["evil.mcap"]
    assert evil.problem == OUTSIDE and evil.duration_s is None
    assert OUTSIDE in entries[first.name].problem
    shown = data.table().to_string()
    assert "secret" not in shown and "root:x" not in shown and str(tmp_path) not in shown
    with pytest.raises(DataRootError, match="outside the data root"):
        data.read(evil.id)
    with pytest.raises(DataRootError, match="outside the data root"):
        data.read(entries[first.name].id)


@pytest.fixture(scope="module")
def server(eval_root, tmp_path_factory):

    from app.main import create_app

    root = tmp_path_factory.mktemp("auth") / "data"
    shutil.copytree(eval_root, root)
    users = root.parent / "users.txt"
    users.write_text(
        f"ana:{hash_password('ana-secret')}\nvic:{hash_password('vic-secret')}:viewer\n"
    )
    api = create_app(root, auth=Accounts.parse(file=users))
    with serving(api) as base:
        yield api, base, root


def test_nothing_of_the_data_reaches_a_client_before_the_login(server):
    from app.catalog import DataRoot

    api, base, root = server
    ids = DataRoot(root).ids()
    with httpx.Client(base_url=base) as c:
        for route in ("/", "/?view=api", "/config", "/gradio_api/info"):
            r = c.get(route)
            text = r.text
            assert not any(i in text for i in ids), route
            assert "noisy" not in text and "oracle" not in text, route


def test_guessing_passwords_is_throttled_and_logged(server, caplog):
    api, base, _ = server
    api.state.throttle._failures.clear()
    with caplog.at_level(logging.INFO, logger="app.main"), httpx.Client(base_url=base) as c:
        codes = [c.post("/login", data={"username": "ana", "password": f"guess{k}"}).status_code
                 for k in range(8)]  # fmt: skip
        refused = c.post("/login", data={"username": "ana", "password": "ana-secret"})
    assert codes[:5] == [400] * 5 and set(codes[5:]) == {429}
    assert refused.status_code == 429 and int(refused.headers["retry-after"]) >= 1
    assert "too many wrong logins" in refused.json()["detail"]
    assert any("refused: too many wrong logins" in r.message for r in caplog.records)
    api.state.throttle._failures.clear()


def _login(page, base: str, user: str, password: str) -> None:
    page.goto(base + "/")
    page.locator("input[type=text], input:not([type])").first.fill(user)
    page.locator("input[type=password]").first.fill(password)
    page.keyboard.press("Enter")
    page.wait_for_selector("#neme-scene iframe", timeout=60_000)
    _wait(lambda: page.evaluate("!!window.__nemeTimeline"), "the timeline", 60)
    page.wait_for_selector(".nt-lane-title[data-lane='head']", timeout=60_000)


@pytest.mark.browser
@pytest.mark.skipif(not CHROMIUM, reason="chromium is not installed")
def test_roles_the_login_as_author_and_scene_keys_that_die_at_logout(server):
    sync_api = pytest.importorskip("playwright.sync_api")
    from app.catalog import DataRoot

    api, base, root = server
    api.state.throttle._failures.clear()
    data = DataRoot(root)
    with sync_api.sync_playwright() as p, chromium(p, "neme-auth-", 1500, 1000) as ctx:
        page = ctx.new_page()
        _login(page, base, "vic", "vic-secret")
        field = page.locator("#neme-author input, #neme-author textarea").first
        assert field.input_value() == "vic" and not field.is_editable()
        rid = page.locator("#neme-recording input").input_value().split(" ")[0]
        before = data.label_store(rid).load().version
        box = page.locator(".nt-main").bounding_box()
        lane = page.locator(".nt-lane-title[data-lane='head']").bounding_box()
        page.mouse.move(box["x"] + 60, lane["y"] + 40)
        page.mouse.down()
        page.mouse.move(box["x"] + 200, lane["y"] + 40, steps=6)
        page.mouse.up()
        page.keyboard.press("1")
        _wait(lambda: "may look, not edit" in page.inner_text("#neme-status"), "the refusal")
        assert data.label_store(rid).load().version == before  # a viewer saves nothing
        src = page.locator("#neme-scene iframe").get_attribute("src")
        key = src.rstrip("/").rsplit("/", 1)[1]
        with httpx.Client(base_url=base) as c:
            assert c.get(f"/scene/{key}/").status_code == 200
        page.goto(base + "/logout")
        with httpx.Client(base_url=base) as c:
            assert c.get(f"/scene/{key}/").status_code == 404  # the key died with the login
        # an annotator's edits are saved under the login, whatever the name field says
        _login(page, base, "ana", "ana-secret")
        page.evaluate(
            "(() => { const f = document.querySelector('#neme-author input, #neme-author textarea');"
            " f.disabled = false; f.value = 'mallory'; f.dispatchEvent(new Event('input',"
            " {bubbles: true})); f.dispatchEvent(new Event('change', {bubbles: true})); })()"
        )
        time.sleep(1.0)
        rid = page.locator("#neme-recording input").input_value().split(" ")[0]
        before = data.label_store(rid).load().version
        page.mouse.move(box["x"] + 60, lane["y"] + 40)
        page.mouse.down()
        page.mouse.move(box["x"] + 200, lane["y"] + 40, steps=6)
        page.mouse.up()
        page.keyboard.press("2")
        _wait(lambda: data.label_store(rid).load().version == before + 1, "the save")
        saved = data.label_store(rid).load()
        assert saved.author == "ana" and {s.author for s in saved.segments} == {"ana"}
        page.close()
