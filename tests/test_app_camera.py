"""The camera panel's routes: the frame at a cursor as JPEG, frame numbers in the headers, and
nothing outside the data root (served by ``app.main.create_app``, without a browser)."""

from __future__ import annotations

import io
import os
import shutil

import numpy as np
import pytest
from camera_frames import read_index, write_index_stream


@pytest.fixture(scope="module")
def root(eval_root, tmp_path_factory):
    from app.catalog import DataRoot

    root = tmp_path_factory.mktemp("camera_routes") / "data"
    shutil.copytree(eval_root, root)
    data = DataRoot(root)
    rid = data.ids()[0]
    t0 = float(data.read(rid).timestamps[0])
    numbers = np.setdiff1d(np.arange(90), [30])  # the log lost the row of frame 30
    write_index_stream(data.path_of(rid), "cam", numbers, t0 + 1.0 + numbers / 30.0)
    return root, rid


@pytest.fixture(scope="module")
def client(root):
    from fastapi.testclient import TestClient

    from app.main import create_app

    with TestClient(create_app(root[0])) as c:
        yield c


def _number(r) -> int | None:
    from PIL import Image

    return read_index(np.asarray(Image.open(io.BytesIO(r.content)).convert("RGB")))


def test_the_streams_of_a_recording_are_listed_with_their_import_problems(client, root):
    _, rid = root
    (s,) = client.get(f"/camera/{rid}").json()["streams"]
    assert (s["name"], s["kind"], s["frames"]) == ("cam", "rgb", 89)
    assert s["first_s"] == pytest.approx(1.0) and s["last_s"] == pytest.approx(1.0 + 89 / 30)
    assert any("frame(s) 30; not shown" in p for p in s["problems"])


def test_the_frame_served_is_the_latest_at_or_before_the_cursor(client, root):
    _, rid = root
    for t, want in ((0.0, 0), (1.0 + 10 / 30, 10), (1.0 + 10 / 30 - 0.002, 9),
                    (1.0 + 30.5 / 30, 29), (1.0 + 31 / 30, 31), (99.0, 89)):  # fmt: skip
        r = client.get(f"/camera/{rid}/cam", params={"t": t})
        assert r.status_code == 200 and r.headers["content-type"] == "image/jpeg"
        assert int(r.headers["x-neme-source-index"]) == want == _number(r), t
    r = client.get(f"/camera/{rid}/cam", params={"frame": 40})  # row 40 = log frame 41
    assert (r.headers["x-neme-frame"], r.headers["x-neme-source-index"]) == ("40", "41")
    assert float(r.headers["x-neme-frame-time"]) == pytest.approx(1.0 + 41 / 30, abs=1e-6)
    # the page still shows that frame: no image again
    r = client.get(f"/camera/{rid}/cam", params={"t": 1.0 + 41 / 30 + 0.01, "have": 40})
    assert r.status_code == 204 and not r.content and r.headers["x-neme-frame"] == "40"


def test_bad_requests_are_refused_with_the_reason(client, root):
    _, rid = root
    r = client.get(f"/camera/{rid}/cam", params={"frame": 89})
    assert r.status_code == 404 and "frames 0-88, not 89" in r.json()["detail"]
    r = client.get(f"/camera/{rid}/nope", params={"t": 1})
    assert r.status_code == 404 and "no camera stream 'nope' (it has: cam)" in r.json()["detail"]
    r = client.get(f"/camera/{rid}/..%2F..%2Fetc", params={"t": 1})
    assert r.status_code == 404
    assert client.get("/camera/unknown/cam", params={"t": 1}).status_code == 404


def test_a_camera_folder_that_leads_outside_the_data_root_is_never_opened(root, tmp_path):
    from fastapi.testclient import TestClient

    from app.catalog import DataRoot
    from app.main import create_app

    base, rid = root
    copy = tmp_path / "data"
    shutil.copytree(base, copy, symlinks=True)
    folder = DataRoot(copy).path_of(rid).with_name(DataRoot(copy).path_of(rid).name + ".camera")
    outside = tmp_path / "outside"
    shutil.move(folder, outside)
    os.symlink(outside, folder)
    with TestClient(create_app(copy)) as c:
        r = c.get(f"/camera/{rid}")
        assert r.status_code == 403 and "outside the data root" in r.json()["detail"]
        assert c.get(f"/camera/{rid}/cam", params={"t": 1}).status_code == 403
