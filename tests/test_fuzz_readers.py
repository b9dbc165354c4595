"""Damaged and crafted files: every reader refuses them with one line naming the file, never a
traceback, never changed data read as if good, never unbounded memory."""

from __future__ import annotations

import dataclasses
import json
import struct
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from fuzzing import KINDS, mutate, outcome, same_recording
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_mcap_io import make_recording

from neme.cli import main
from neme.io import McapFormatError
from neme.io.labels import CorruptLabelsError, LabelError, LabelStore
from neme.io.mcap import read_recording, write_recording
from neme.recording import Recording, RecordingTooLargeError, Segment
from neme.values import BadValuesError


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> dict[str, tuple[bytes, Recording]]:
    """A NeME recording in each chunk compression: its bytes and what it reads as."""
    folder = tmp_path_factory.mktemp("clean")
    rec = make_recording(n=300, full=True)
    rec = dataclasses.replace(rec, channels={k: dataclasses.replace(
        c, data=np.clip(c.data, -3, 3)) for k, c in rec.channels.items()})  # fmt: skip
    out = {}
    for comp in ("zstd", "lz4", "none"):
        path = write_recording(folder / f"{comp}.mcap", rec, compression=comp, chunk_size=4096)
        out[comp] = (path.read_bytes(), read_recording(path, resample=False))
    return out


def _read(path: Path):
    return read_recording(path, resample=False)


@pytest.mark.parametrize("comp", ["zstd", "lz4", "none"])
def test_every_damaged_recording_is_refused_with_a_line_naming_it(clean, tmp_path, comp):
    data, original = clean[comp]
    rng = np.random.default_rng(hash(comp) % 2**32)
    seen = {}
    for kind in KINDS:
        for k in range(9):  # 63 files per compression
            path = tmp_path / f"{kind}_{k}.mcap"
            path.write_bytes(mutate(data, rng, kind))
            cls, text = outcome(path, _read, lambda r: same_recording(r, original))
            seen.setdefault(cls, (kind, text))
            assert cls == "clear", (kind, cls, text)
    assert set(seen) == {"clear"}


def _zero_data_crc(data: bytes) -> bytes:
    """The file as a writer that computes no data-section CRC leaves it."""
    b = bytearray(data)
    summary_start = struct.unpack_from("<Q", b, len(b) - 8 - 29 + 9)[0]
    end = summary_start - 13
    assert b[end] == 0x0F
    b[end + 9 : end + 13] = bytes(4)
    return bytes(b)


@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.integers(0, 10**9), st.integers(1, 255), st.sampled_from(["zstd", "lz4", "none"]))
def test_without_a_data_crc_a_changed_byte_is_refused_or_changes_nothing(
    clean, tmp_path_factory, at, xor, comp
):
    data, original = clean[comp]
    data = _zero_data_crc(data)
    b = bytearray(data)
    b[at % len(b)] ^= xor
    path = tmp_path_factory.mktemp("h") / "f.mcap"
    path.write_bytes(bytes(b))
    cls, text = outcome(path, _read, lambda r: same_recording(r, original))
    # the chunks' CRCs and the framing still catch what would change the data
    assert cls in ("clear", "same data"), (at % len(b), cls, text)


def test_neme_info_exits_2_with_one_line_for_damaged_files(clean, tmp_path, capsys):
    data, _ = clean["zstd"]
    rng = np.random.default_rng(7)
    for k, kind in enumerate(KINDS * 2):
        path = tmp_path / f"bad_{k}.mcap"
        path.write_bytes(mutate(data, rng, kind))
        assert main(["info", str(path)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and path.name in err and "Traceback" not in err, err


def _with(rec: Recording, name: str, data: np.ndarray) -> Recording:
    ch = dataclasses.replace(rec.channels[name], data=data)
    return dataclasses.replace(rec, channels={**rec.channels, name: ch})


@pytest.mark.parametrize(
    "what, change, expect",
    [
        ("NaN", lambda q: q.__setitem__((slice(20, 23), 4), np.nan), "joints.torso_pitch: 3 frames NaN (frames 20-22)"),
        ("inf", lambda q: q.__setitem__((7, 0), np.inf), "joints.neck_pitch: 1 frame infinite (frame 7)"),
        ("1e308", lambda q: q.__setitem__((9, 10), 1e308), "joints.l_elbow: 1 frame beyond ±12.6 rad (frame 9: 1e+308)"),
    ],
)  # fmt: skip
def test_impossible_values_are_refused_with_their_frames_or_reported(
    tmp_path, what, change, expect
):
    rec = make_recording(n=100, full=False)
    q = rec.joints.copy()
    change(q)
    path = write_recording(tmp_path / f"{what}.mcap", _with(rec, "joints", q))
    with pytest.raises(BadValuesError) as e:
        read_recording(path)
    assert str(path) in str(e.value) and expect in str(e.value)
    kept = read_recording(path, resample=False, on_bad="report")
    (bad,) = kept.meta.extra["bad_values"]
    assert (bad["channel"], bad["frames"]) == ("joints", int(np.sum(~np.isfinite(q)) or 1))


def test_joint_names_twice_in_a_message_are_refused(tmp_path):
    from test_mcap_io import write_third_party

    path = tmp_path / "twice.mcap"
    write_third_party(path, names_twice=True)
    with pytest.raises(McapFormatError, match="joint names appear twice in one message: l_elbow"):
        read_recording(path)


def test_a_year_long_gap_is_refused_before_any_memory_is_taken(tmp_path):
    n = 50
    t = np.concatenate([np.arange(n - 1) / 10.0, [365 * 86400.0]])
    rec = Recording.from_arrays(t, joints=np.zeros((n, 21)), walking=np.zeros((n, 3)),
                                currents=np.zeros((n, 8)), id="gap")  # fmt: skip
    path = write_recording(tmp_path / "gap.mcap", rec)
    tracemalloc.start()
    with pytest.raises(RecordingTooLargeError) as e:
        read_recording(path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    text = str(e.value)
    assert str(path) in text and "365.0 days" in text and "between samples 48 and 49" in text
    assert "GiB" in text and "NEME_MAX_READ_MB" in text
    assert peak < 50 * 2**20, f"{peak / 2**20:.0f} MiB taken to refuse it"
    assert main(["info", str(path)]) == 2


# --------------------------------------------------------------------------- label sidecars
def _sidecar(tmp_path) -> tuple[Path, LabelStore]:
    rec = tmp_path / "s01.mcap"
    rec.write_bytes(b"a recording")
    store = LabelStore(rec)
    store.save([Segment(10, 20, "wave"), Segment(30, 40, "walk")], author="ana",
               expected_version=0)  # fmt: skip
    store.save([Segment(10, 20, "wave")], author="bob", expected_version=1)
    return rec, store


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda d: d.__setitem__("segments", "wave"), "segments: expected a list, got str"),
        (lambda d: d.__setitem__("version", 1e400), "version: expected a whole number"),
        (lambda d: d["segments"].append(dict(d["segments"][0])), "segments[1] repeats segments[0]"),
        (lambda d: d["segments"].append({**d["segments"][0], "start_s": 15, "end_s": 25}), "segments[1] overlaps segments[0]"),
        (lambda d: d["history"][0]["segments"][0].__setitem__("start_s", -5), "history[0].segments[0].start_s: -5 is before"),
        (lambda d: d["history"][0]["segments"][1].__setitem__("end_s", "soon"), "history[0].segments[1].end_s: expected a finite number, got 'soon'"),
        (lambda d: d["segments"][0].__setitem__("confidence", 7), "segments[0].confidence: expected null or a number in [0, 1]"),
    ],
)  # fmt: skip
def test_a_sidecar_with_a_wrong_field_is_refused_naming_the_field(tmp_path, edit, field):
    _, store = _sidecar(tmp_path)
    doc = json.loads(store.path.read_text())
    edit(doc)
    store.path.write_text(json.dumps(doc).replace("Infinity", "1e400"))
    before = store.path.read_bytes()
    with pytest.raises(CorruptLabelsError) as e:
        store.load()
    assert str(store.path) in str(e.value) and field in str(e.value)
    with pytest.raises(CorruptLabelsError):  # and nothing is saved over it
        store.save([], author="eve", expected_version=2)
    assert store.path.read_bytes() == before


def test_undecodable_or_deeply_nested_sidecars_are_refused(tmp_path):
    _, store = _sidecar(tmp_path)
    raw = store.path.read_bytes()
    store.path.write_bytes(raw[:40] + b"\xa0" + raw[41:])
    with pytest.raises(CorruptLabelsError, match=r"not UTF-8 text \(byte 0xa0 at position 40\)"):
        store.load()
    store.path.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(CorruptLabelsError, match="nested too deeply"):
        store.load()


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.integers(0, 10**6), st.integers(1, 255))
def test_a_sidecar_with_any_changed_byte_loads_valid_or_is_refused(tmp_path_factory, at, xor):
    _, store = _sidecar(tmp_path_factory.mktemp("s"))
    b = bytearray(store.path.read_bytes())
    b[at % len(b)] ^= xor
    store.path.write_bytes(bytes(b))
    try:
        state = store.load()
    except LabelError as e:  # corrupted, or its fingerprint of the recording changed
        assert str(store.path) in str(e) and "\n" not in str(e)
        return
    # a change JSON cannot see (a digit, a name) loads as a valid state, never half of one
    assert all(s.end_s > s.start_s >= 0 for s in state.segments)


# --------------------------------------------------------------------------- labels to import
def test_label_files_that_cannot_be_read_say_so_and_empty_ones_keep_the_labels(tmp_path):
    from neme.io.interchange import LabelFormatError, import_labels

    rec = make_recording(n=2000, rate=100.0, full=False)
    path = write_recording(tmp_path / "s01.mcap", rec)
    t0 = float(rec.timestamps[0])
    LabelStore(path).save([Segment(t0 + 1, t0 + 2, "wave")], author="ana", expected_version=0)
    big = tmp_path / "big.csv"
    big.write_text("start_s,end_s,behaviour\n" + '"' + "x" * 200_000 + '",1,wave\n')
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    for f, why in ((big, "not a readable CSV file"), (deep, "nested too deeply")):
        with pytest.raises(LabelFormatError, match=why) as e:
            import_labels(path, f, author="eve")
        assert str(f) in str(e.value)
    for name, text in (("empty.csv", "start_s,end_s,behaviour\n"), ("empty.json", "[]")):
        empty = tmp_path / name
        empty.write_text(text)
        with pytest.raises(LabelFormatError, match="would delete all 1 labels .* --replace-all"):
            import_labels(path, empty, author="eve")
        assert len(LabelStore(path).load().segments) == 1
    assert main(["import-labels", str(path), str(tmp_path / "empty.csv"), "--author", "eve",
                 "--replace-all"]) == 0  # fmt: skip
    assert LabelStore(path).load().segments == ()


# --------------------------------------------------------------------------- robot logs
def test_damaged_robot_logs_are_refused_or_read_never_with_a_traceback(tmp_path):
    from test_robometry import make_log

    from neme.io.robometry import read_mat

    src = tmp_path / "log.mat"
    truth = make_log(src, seconds=5.0, camera=False)
    data = src.read_bytes()
    rng = np.random.default_rng(3)
    outcomes = []
    for k in range(30):
        path = tmp_path / f"bad_{k}.mat"
        path.write_bytes(mutate(data, rng, KINDS[k % len(KINDS)]))
        cls, text = outcome(path, read_mat, lambda r: True)
        outcomes.append(cls)
        assert cls in ("clear", "same data"), (k, cls, text)  # HDF5 has no checksums: see read_mat
    assert outcomes.count("clear") >= 10
    q = truth["q"].copy()
    q[100:104, 2] = np.nan
    from test_robometry import LogChannel, write_robot_log

    nan_log = tmp_path / "nan.mat"
    write_robot_log(nan_log, [
        LogChannel("joints_state::positions", truth["tj"], q, truth["names"]),
        LogChannel("motors_state::currents", truth["tj"], truth["cur"], truth["names"]),
        LogChannel("walking::command", truth["tw"], truth["walk"], ("vx", "vy", "wz")),
    ], description_list=truth["names"])  # fmt: skip
    with pytest.raises(BadValuesError) as e:
        read_mat(nan_log)
    assert f"{nan_log}: values that cannot be right: " in str(e.value)
    assert f".{truth['names'][2]}: 1 frame NaN (frame 10)" in str(e.value)  # 10 Hz frames


# --------------------------------------------------------------------------- the app
def test_the_app_lists_a_broken_recording_with_its_reason_and_serves_the_rest(
    eval_root, tmp_path, caplog
):
    import shutil

    from test_app_blocks import FakeRequest, _states

    from app.blocks import build_blocks
    from app.catalog import DataRoot
    from app.scene import SceneManager

    root = tmp_path / "data"
    shutil.copytree(eval_root, root)
    files = sorted((root / "recordings").glob("*.mcap"))
    raw = bytearray(files[0].read_bytes())
    raw[len(raw) // 2] ^= 0x40  # a byte flipped in the middle of the first recording
    files[0].write_bytes(bytes(raw))
    side = files[1].with_name(files[1].name + ".labels.json")
    side.write_bytes(b'{"format": "neme.labels", "author": "\xa0"}')  # not UTF-8
    data = DataRoot(root)
    entries = {e.path.name: e for e in data.recordings()}  # the app starts: all are listed
    assert "is corrupted" in entries[files[1].name].problem  # seen as soon as it is listed
    scenes = SceneManager(max_scenes=2)
    try:
        demo = build_blocks(data, scenes)
        handlers = {f.fn.__name__: f.fn for f in demo.fns.values() if f.fn is not None}
        session, tab = _states(demo)
        broken = entries[files[0].name].id
        out = handlers["on_load"](None, "ana", False, False, session, tab,
                                  FakeRequest("t1", query_params={"recording": broken}))  # fmt: skip
        s = out[5]
        status = out[8]
        assert s.is_open and s.recording_id != broken
        assert f"cannot open {broken}" in status and "fails its CRC check" in status
        assert f"showing {s.recording_id}" in status
        # from then on it is listed as broken, with the reason; the others are served
        entries = {e.path.name: e for e in data.recordings()}
        assert "cannot be read" in entries[files[0].name].problem
        assert "fails its CRC check" in entries[files[0].name].problem
        assert sum(1 for e in entries.values() if not e.problem) == len(files) - 2
        listing = out[2]["choices"]
        assert (f"{broken} (⚠ cannot be read)", broken) in listing
        other = handlers["on_open"](broken, "ana", False, False, s, out[6], FakeRequest("t1"))
        assert other[0].recording_id == s.recording_id  # nothing changed but the message
        assert other[3].startswith(f"✖ cannot open {broken}")
    finally:
        scenes.close_all()


# --------------------------------------------------------------------------- housekeeping
def test_leftovers_of_interrupted_saves_are_removed_and_duplicates_warned_once(
    eval_root, tmp_path, caplog
):
    import logging
    import shutil

    from app.catalog import DataRoot

    root = tmp_path / "data"
    shutil.copytree(eval_root, root)
    first = sorted((root / "recordings").glob("*.mcap"))[0]
    shutil.copy(first, first.with_name("copy_of_first.mcap"))  # the same id in two files
    data = DataRoot(root)
    with caplog.at_level(logging.WARNING, logger="app.catalog"):
        for _ in range(3):
            data.recordings()
    warned = [r for r in caplog.records if "is used by several recordings" in r.message]
    assert len(warned) == 1  # the copy is listed by its file name: said once, not per listing
    _, store = _sidecar(tmp_path)
    stale = store.path.with_name(f".{store.path.name}.abc123.tmp")
    stale.write_text("half a save")
    assert store.leftovers() == [stale]
    store.save([], author="eve", expected_version=2)
    assert not stale.exists()
    stale.write_text("again")
    assert store.clean() == 1 and not stale.exists()
