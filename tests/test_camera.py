"""Camera streams: frames matched to the log by number, reported, stored, and read frame-accurately."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest
from camera_frames import SIZE, index_image, read_index
from hypothesis import example, given, settings
from hypothesis import strategies as st
from test_robometry import T0, make_log

from neme.camera.frames import CURSOR_TOLERANCE_S, FrameTable, match_frames
from neme.camera.importer import CameraSource, import_log_cameras, import_source
from neme.camera.sidecar import (
    CameraError,
    CameraMismatchError,
    StreamExistsError,
    camera_folder,
    list_streams,
    read_stream,
    write_stream,
)
from neme.camera.video import VideoReader, write_video
from neme.cli import main


def _shown(numbers: np.ndarray, times: np.ndarray, t: float) -> int | None:
    """The reference: the frame number with the latest time at or before ``t`` (a frame less
    than the cursor's tolerance after it counts as at it, as documented)."""
    ok = times <= t + CURSOR_TOLERANCE_S
    return int(numbers[ok][np.argmax(times[ok])]) if ok.any() else None


def test_a_lost_log_row_never_shifts_the_frames_after_it():
    index = np.array([0, 1, 2, 4, 5, 6, 7])  # the row of frame 3 was lost
    t = 10.0 + index / 30.0
    table, report = match_frames(index, t, n_images=8, camera="cam")
    assert table.source_index.tolist() == [0, 1, 2, 4, 5, 6, 7]
    assert report.untimed == [3] and report.dropped == [3] and not report.missing
    # between frame 2's time and frame 4's, frame 2 is shown (never the video's 3rd frame)
    assert table.source_index[table.frame_at(10.0 + 3.5 / 30.0)] == 2
    assert table.source_index[table.frame_at(10.0 + 4 / 30.0)] == 4


def test_repeated_and_backward_rows_are_reported_and_never_shown_out_of_order():
    index = np.array([0, 1, 1, 2, 3, 4])
    t = np.array([0.0, 0.1, 0.15, 0.3, 0.25, 0.5])  # 1 logged twice, 3 before 2
    table, report = match_frames(index, t, n_images=5)
    assert report.duplicates == [1] and report.out_of_order == [3]
    assert table.source_index.tolist() == [0, 1, 2, 4]
    assert table.t_s.tolist() == [0.0, 0.1, 0.3, 0.5]  # the first time of frame 1 is kept
    lines = report.problems()
    assert any("repeat a frame number: 1" in x for x in lines)
    assert any("not after the frame before: 3" in x for x in lines)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(0.001, 0.2), min_size=1, max_size=60),
    st.lists(st.floats(-0.1, 7.0), min_size=1, max_size=20),
)
@example(periods=[0.16764509956473655, 0.00247], cursors=[0.17009600899502683])  # 19 us early
def test_the_frame_shown_is_the_latest_at_or_before_the_cursor(periods, cursors):
    t = 100.0 + np.cumsum(periods)
    table = FrameTable(t, np.arange(len(t)))
    got = table.frame_at(100.0 + np.array(cursors))
    for c, k in zip(cursors, got):
        want = _shown(np.arange(len(t)), t, 100.0 + c)
        assert (None if k < 0 else int(k)) == want


@pytest.fixture(scope="module")
def index_video(tmp_path_factory):
    path = tmp_path_factory.mktemp("video") / "index.mp4"
    write_video(path, (index_image(k) for k in range(120)), rate_hz=30.0)
    return path


def test_the_reader_returns_the_frame_asked_for_in_any_order(index_video):
    rng = np.random.default_rng(0)
    with VideoReader(index_video, cache_frames=4) as video:
        assert len(video) == 120 and video.size == SIZE
        order = [*rng.integers(0, 120, 40).tolist(), *range(30, 60), *range(90, 70, -1), 119, 0]
        for k in order:
            assert read_index(video.frame(k)) == k
        # a random access decodes at most one key-frame interval (15 frames), never from 0
        before = video.decoded
        video.frame(100)
        video.frame(7)
        assert video.decoded - before <= 2 * 15
        with pytest.raises(IndexError, match="frame 120 is outside 0-119"):
            video.frame(120)


def _short_video_log(tmp_path):
    """A log whose camera rows (jittered 30 Hz) lost three rows, and its video one frame short."""
    rng = np.random.default_rng(3)
    n = 300
    numbers = np.setdiff1d(np.arange(n), [57, 58, 140])
    times = T0 + 0.02 + numbers / 30.0 + rng.uniform(-4e-3, 4e-3, len(numbers))
    log = tmp_path / "robot_logger_device_2024_05_02_10_31_07.mat"
    make_log(log, seconds=12.0, camera_rows=(numbers, times))
    video = tmp_path / "robot_logger_device_2024_05_02_10_31_07_realsense_rgb.mp4"
    write_video(video, (index_image(k) for k in range(n - 1)), rate_hz=30.0)  # 0..298
    return log, numbers, times


def test_importing_a_jittered_camera_with_lost_rows_and_a_short_video_names_each_problem(
    tmp_path, capsys
):
    log, numbers, times = _short_video_log(tmp_path)
    out = tmp_path / "recordings"
    assert main(["import", str(log), "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert re.search(
        r"camera realsense_rgb: 296 of 297 logged frames shown at (29\.\d|30) Hz", text
    )
    assert "frame 299 logged at" in text and "the video has 299 frames (0-298)" in text
    assert "3 image(s) no log row times: frame(s) 57-58, 140; not shown" in text
    assert "the log skips 3 frame number(s): 57-58, 140 (dropped frames)" in text
    rec = out / f"{log.stem}.mcap"
    stream = read_stream(rec, "realsense_rgb")
    # the frames shown stay correct: at any time, the image of the latest logged frame before
    has_image = numbers < 299
    cursors = np.concatenate([times[::7], times[::11] - 1e-3, times[::13] + 0.01, [times[-1] + 1]])
    with stream.open() as video:
        for c in cursors:
            row = int(stream.table.frame_at(c))
            want = _shown(numbers[has_image], times[has_image], c)
            assert (None if row < 0 else read_index(video.frame(row))) == want, c
    # the source files are only read; the listing command tells the same story
    assert log.exists()
    assert main(["camera", str(rec)]) == 0
    listed = capsys.readouterr().out
    assert listed.startswith("realsense_rgb (rgb, 496 x 120): 296 frames")
    assert "57-58, 140" in listed


def test_a_video_of_only_the_logged_frames_is_read_by_rank_when_asked(tmp_path, capsys):
    log, numbers, times = _short_video_log(tmp_path)
    video = log.with_name(log.stem + "_realsense_rgb.mp4")
    write_video(video, (index_image(int(k)) for k in numbers), rate_hz=30.0)  # 297 frames
    out = tmp_path / "rec"
    assert main(["import", str(log), "--out", str(out), "--quiet"]) == 0
    hint = capsys.readouterr().out  # the counts fit a video of only the logged frames: said
    assert "if it holds only the logged frames, import with the mapping 'rank'" in hint
    assert "--camera-frames rank" in hint
    rec = out / f"{log.stem}.mcap"
    assert main(["camera", str(rec), "--import", str(log), "--camera-frames", "rank",
                 "--overwrite", "--quiet"]) == 0  # fmt: skip
    stream = read_stream(rec, "realsense_rgb")
    assert len(stream.table) == len(numbers) and not stream.report.problems()[1:]
    with stream.open() as v:
        for row in (0, 56, 57, 138, 139, len(numbers) - 1):
            assert read_index(v.frame(row)) == stream.table.source_index[row]


def test_a_frame_folder_with_a_damaged_image_and_a_depth_folder(tmp_path):
    from PIL import Image

    n = 40
    numbers = np.arange(n)
    times = T0 + 0.02 + numbers / 30.0
    log = tmp_path / "xbg_take1.mat"
    make_log(log, seconds=4.0, camera_rows=(numbers, times))
    rgb = tmp_path / "xbg_take1_realsense_rgb"
    depth = tmp_path / "xbg_take1_realsense_depth"
    rgb.mkdir()
    depth.mkdir()
    for k in range(n):
        if k != 12:  # the folder lacks frame 12
            Image.fromarray(index_image(k)).save(rgb / f"img_{k}.png")
        mm = np.full((48, 64), 1000 + 50 * k, np.uint16)
        mm[:, :8] = 0  # no reading
        Image.fromarray(mm).save(depth / f"img_{k}.png")
    (rgb / "img_20.png").write_bytes(b"\x89PNG broken")
    (rgb / "notes.txt").write_text("not an image")
    rec = tmp_path / "xbg_take1.mcap"
    rec.write_bytes(b"stands for the imported recording")
    reports = {r.camera: r for r in import_log_cameras(log, rec)}
    assert sorted(reports) == ["realsense_depth", "realsense_rgb"]
    r = reports["realsense_rgb"]
    assert r.missing == [12] and r.unreadable == [20] and r.frames_kept == n - 2
    assert "frame 12 logged at 0.400 s: the folder has 39 images" in r.problems()[0]
    stream = read_stream(rec, "realsense_rgb")
    with stream.open() as v:
        row = int(stream.table.frame_at(times[20] + 0.001))  # 20 unreadable: 19 is shown
        assert read_index(v.frame(row)) == 19
    d = read_stream(rec, "realsense_depth")
    assert d.kind == "depth" and len(d.table) == n and not reports["realsense_depth"].problems()
    with d.open() as v:
        near, far = v.frame(0), v.frame(n - 1)
        assert near[:, 20:].mean() > far[:, 20:].mean() + 20  # near is brighter
        assert near[:, :6].mean() < 12  # no reading is black


def test_a_stream_of_another_file_or_a_malformed_table_is_refused_naming_the_field(
    tmp_path, index_video
):
    rec = tmp_path / "s01.mcap"
    rec.write_bytes(b"one recording")
    table = FrameTable(5.0 + np.arange(20) / 30.0, np.arange(20))
    frames = ((k, index_image(k)) for k in range(20))
    write_stream(rec, "head_rgb", frames, table)
    assert list_streams(rec) == ["head_rgb"]
    with pytest.raises(StreamExistsError, match="pass overwrite=True"):
        write_stream(rec, "head_rgb", iter(()), table)
    # what a killed write leaves behind is gone at the next write of the stream
    leftovers = [camera_folder(rec) / ".head_rgb.mp4.123.456.tmp.mp4",
                 camera_folder(rec) / ".head_rgb.json.abc.tmp"]  # fmt: skip
    for p in leftovers:
        p.write_bytes(b"half")
    write_stream(rec, "head_rgb", ((k, index_image(k)) for k in range(20)), table, overwrite=True)
    assert not any(p.exists() for p in leftovers) and list_streams(rec) == ["head_rgb"]
    doc_path = camera_folder(rec) / "head_rgb.json"
    good = doc_path.read_text()
    for change, field in (
        (lambda d: d.update(t_s=d["t_s"][:-1]), "t_s (19) and source_index (20) differ"),
        (lambda d: d["t_s"].__setitem__(3, "x"), "t_s[3]: expected a finite number"),
        (lambda d: d.update(kind="thermal"), "kind: expected one of rgb, depth"),
        (lambda d: d.update(video="../../etc/passwd"), "video: expected a .mp4 file name"),
        (lambda d: d.update(format_version=9), "format_version 9 is newer"),
    ):
        doc = json.loads(good)
        change(doc)
        doc_path.write_text(json.dumps(doc))
        with pytest.raises(CameraError, match=re.escape(f"head_rgb.json: {field}")):
            read_stream(rec, "head_rgb")
    doc_path.write_text(good)
    rec.write_bytes(b"a re-imported recording, not the same file")
    with pytest.raises(CameraMismatchError, match="written for another s01.mcap"):
        read_stream(rec, "head_rgb")
    with pytest.raises(FileNotFoundError, match="no camera stream 'side' \\(it has: head_rgb\\)"):
        read_stream(rec, "side")


def test_a_truncated_video_is_refused_naming_the_file_and_nothing_is_written(tmp_path):
    n = 90
    src = tmp_path / "src.mp4"
    write_video(src, (index_image(k) for k in range(n)), rate_hz=30.0)
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(src.read_bytes()[: int(src.stat().st_size * 0.6)])  # the copy stopped early
    rec = tmp_path / "r.mcap"
    rec.write_bytes(b"r")
    with pytest.raises(CameraError, match=r"cut\.mp4: not a readable video"):
        import_source(rec, CameraSource("cam", "rgb", cut), np.arange(n), np.arange(n) / 30.0)
    assert list_streams(rec) == []


def test_the_synthetic_head_camera_shows_the_human_where_the_policies_camera_sees_it(tmp_path):
    from neme.evaluation.policies.observations import ObservationSpec, project_keypoints
    from neme.io.mcap import write_recording
    from neme.synth.head_camera import SKIN, HeadCamera, write_head_camera
    from neme.synth.human_motion import KEYPOINTS
    from neme.synth.session import generate_session
    from neme.synth.subjects import draw_subjects

    rec = generate_session(draw_subjects(3, seed=0)[0], minutes=0.5, seed=1)
    path = write_recording(tmp_path / "s.mcap", rec)
    stream = write_head_camera(path, rec)
    # 10 Hz at the recording's own times
    assert np.allclose(np.diff(stream.table.t_s), 0.1) and stream.table.t_s[0] == rec.timestamps[0]
    spec, cam = ObservationSpec("image2d"), HeadCamera()
    head = rec.channels["human"].data.reshape(len(rec), len(KEYPOINTS), 3)[
        :, KEYPOINTS.index("head")
    ]
    u_max, v_max = spec.image_bounds
    checked = 0
    with stream.open() as video:
        for row in range(0, len(stream.table), 25):
            k = int(np.searchsorted(rec.timestamps, stream.table.t_s[row]))
            u, v = project_keypoints(head[k], spec)  # the policy's image plane
            if abs(u) >= 0.9 * u_max or abs(v) >= 0.9 * v_max:
                continue  # clipped at the border by the policy's model: not comparable
            x = cam.size[0] / 2 * (1 + u / u_max)
            y = cam.size[1] / 2 * (1 - v / v_max)
            img = video.frame(row).astype(int)
            patch = img[int(y) - 2 : int(y) + 3, int(x) - 2 : int(x) + 3]
            assert np.abs(patch - np.array(SKIN)).sum(axis=2).min() < 60, (row, x, y)
            checked += 1
    assert checked >= 5


_JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4)
    ),
    max_leaves=12,
)


@pytest.fixture(scope="module")
def stream_doc(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz_stream")
    rec = folder / "f.mcap"
    rec.write_bytes(b"f")
    table = FrameTable(np.arange(4) / 30.0, np.arange(4))
    write_stream(rec, "cam", ((k, index_image(k)) for k in range(4)), table)
    path = camera_folder(rec) / "cam.json"
    return rec, path, json.loads(path.read_text())


@settings(max_examples=150, deadline=None)
@given(key=st.sampled_from(["format", "format_version", "stream", "kind", "video", "width",
                            "t_s", "source_index", "recording", "report", "rate_hz"]),
       value=_JSON)  # fmt: skip
def test_a_damaged_stream_document_is_refused_with_a_clear_error_never_a_traceback(
    stream_doc, key, value
):
    rec, path, good = stream_doc
    doc = dict(good)
    doc[key] = value
    path.write_text(json.dumps(doc))
    try:
        stream = read_stream(rec, "cam")
    except CameraError as e:
        assert str(e).startswith(str(path)) or "written for another" in str(e)
    else:  # accepted: then it is a stream that reads as one
        assert len(stream.table) == len(doc["t_s"])
    finally:
        path.write_text(json.dumps(good))


def test_a_synthetic_dataset_with_its_camera_and_a_demo_built_before_the_camera(tmp_path):
    from neme.demo import _add_head_cameras
    from neme.synth import generate_dataset
    from neme.workspace import Workspace

    root = generate_dataset(
        tmp_path / "d", minutes=1.0, subjects=3, seed=2, progress=False, workers=1, camera=True
    )
    ws = Workspace(root)
    paths = [ws.path(e.id) for e in ws.recordings()]
    assert all(list_streams(p) == ["head_rgb"] for p in paths)
    shutil.rmtree(camera_folder(paths[1]))  # as a demo built before the camera was
    assert _add_head_cameras(ws, progress=False) == 1
    assert list_streams(paths[1]) == ["head_rgb"] and _add_head_cameras(ws, False) == 0
