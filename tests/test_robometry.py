"""Robot-logger .mat import: the fixture's layout, camera-aligned 10 Hz resampling, filtering, errors."""

from __future__ import annotations

import dataclasses
import hashlib
import tracemalloc
from pathlib import Path

import h5py
import numpy as np
import pytest
from robometry_writer import LogChannel, write_robot_log
from scipy import signal

from neme.io import NemeIOError, RecordingExistsError
from neme.io.mcap import read_recording
from neme.io.robometry import (
    ImportConfig,
    MissingChannelError,
    MissingElementsError,
    RobometryFormatError,
    import_mat,
    list_channels,
    read_mat,
)
from neme.recording import CURRENT_NAMES, JOINT_NAMES, LEG_JOINT_NAMES

T0 = 1_715_000_000.0
EXTRA_JOINTS = ("l_thumb_add", "r_index_oc")  # joints the logger has that NeME ignores
ALL_JOINTS = (*JOINT_NAMES, *LEG_JOINT_NAMES, *EXTRA_JOINTS)


def _order(seed: int) -> list[str]:
    """All joint names in a shuffled order (the logger's order is the robot's, not XBG's)."""
    return [ALL_JOINTS[i] for i in np.random.default_rng(seed).permutation(len(ALL_JOINTS))]


def _omega(names) -> np.ndarray:
    return np.array([0.3 + 0.05 * ALL_JOINTS.index(n) for n in names])


def joint_signal(t: np.ndarray, names) -> np.ndarray:
    """Joint i = 0.4 sin(w_i (t - T0) + i / 3): a known, smooth signal per joint name."""
    k = np.array([ALL_JOINTS.index(n) for n in names])
    return 0.4 * np.sin(_omega(names)[None, :] * (t - T0)[:, None] + k[None, :] / 3.0)


def current_signal(t: np.ndarray, names, slow_hz: float = 0.5, fast_hz: float = 20.0):
    """Arm current = 1.0 sin(2 pi 0.5 t) + 0.5 sin(2 pi 20 t), other joints a constant."""
    tt = (t - T0)[:, None]
    arm = np.array([n in CURRENT_NAMES for n in names])[None, :]
    slow = np.sin(2 * np.pi * slow_hz * tt)
    fast = 0.5 * np.sin(2 * np.pi * fast_hz * tt)
    return np.where(arm, slow + fast, 0.2), slow


def make_log(
    path: Path,
    *,
    seconds: float = 30.0,
    seed: int = 0,
    camera: bool = True,
    jitter: bool = True,
    drop: tuple[str, ...] = (),
    joints_order: list[str] | None = None,
    walking_start: float = 2.0,
    camera_rows: tuple[np.ndarray, np.ndarray] | None = None,
    **kw,
) -> dict:
    """A robot log with joints, velocities, currents at 100 Hz, walking at 50 Hz, camera at 30 Hz."""
    rng = np.random.default_rng(seed)
    n = int(seconds * 100)
    tj = T0 + np.arange(n) / 100.0 + (rng.uniform(-5e-4, 5e-4, n) if jitter else 0.0)
    names = joints_order or _order(seed)
    q = joint_signal(tj, names)
    cur, _ = current_signal(tj, names)
    tw = T0 + walking_start + np.arange(int((seconds - walking_start) * 50)) / 50.0
    walk = np.stack(
        [0.1 * np.floor((tw - T0) / 3.0), 0.02 * np.ones_like(tw), np.sin(tw - T0)], axis=1
    )
    tc = T0 + 0.013 + np.arange(int(seconds * 30) - 2) / 30.0
    if jitter:
        tc = tc + rng.uniform(-3e-3, 3e-3, len(tc))
    chans = {
        "joints_state::positions": LogChannel("joints_state::positions", tj, q, names),
        "joints_state::velocities": LogChannel("joints_state::velocities", tj, 2.0 * q, names),
        "motors_state::currents": LogChannel("motors_state::currents", tj, cur, names),
        "walking::command": LogChannel("walking::command", tw, walk, ("vx", "vy", "wz")),
        "FTs::l_arm_ft": LogChannel(
            "FTs::l_arm_ft", tj, np.zeros((n, 6)), ("f_x", "f_y", "f_z", "mu_x", "mu_y", "mu_z")
        ),
    }
    if camera:
        index = np.arange(len(tc))
        if camera_rows is not None:  # (frame numbers, times) as a test wants them logged
            index, tc = camera_rows
        chans["camera::realsense::rgb"] = LogChannel(
            "camera::realsense::rgb", tc, index, ("frame_index",), mclass="uint32"
        )
    for d in drop:
        chans.pop(d)
    kw.setdefault("description_list", names)
    write_robot_log(path, list(chans.values()), **kw)
    return {"tj": tj, "tc": tc, "tw": tw, "walk": walk, "names": names, "q": q, "cur": cur}


@pytest.fixture(scope="module")
def log30(tmp_path_factory) -> tuple[Path, dict]:
    p = tmp_path_factory.mktemp("robometry") / "robot_logger_device_2024_05_02_10_31_07.mat"
    return p, make_log(p)


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# ======================================================================================
# the fixture writer reproduces the logger's layout (read with plain h5py, as its users do)
# ======================================================================================
def test_fixture_is_read_by_plain_h5py_as_the_logger_users_do(log30):
    path, src = log30
    raw = path.read_bytes()[:128]
    assert raw.startswith(b"MATLAB 7.3 MAT-file")
    assert raw[124:128] == b"\x00\x02IM"  # version 0x0200, little-endian marker
    with h5py.File(path, "r") as f:
        assert f.userblock_size == 512
        assert sorted(f.keys()) == ["#refs#", "robot_logger_device", "version"]
        root = f["robot_logger_device"]
        assert root.attrs["MATLAB_class"] == b"struct"
        fields = [b"".join(x).decode() for x in root.attrs["MATLAB_fields"]]
        assert fields[:2] == ["description_list", "yarp_robot_name"] and "joints_state" in fields
        # robot-log-visualizer's reading: chars are uint16 code units of shape (len, 1)
        name = root["yarp_robot_name"]
        assert name.dtype == np.uint16 and name.attrs["MATLAB_class"] == b"char"
        assert name.attrs["MATLAB_int_decode"] == 2
        assert (
            "".join(chr(c[0]) for c in name) == "package://ergoCub/robots/ergoCubSN001/model.urdf"
        )
        assert "".join(chr(c) for c in np.ravel(f["version"][()])) == "0.1.1"
        desc = root["description_list"]
        assert desc.attrs["MATLAB_class"] == b"cell" and desc.dtype == h5py.ref_dtype
        assert ["".join(chr(c[0]) for c in f[r]) for r in desc[0]] == src["names"]
        leaf = root["joints_state"]["positions"]
        assert (
            leaf.attrs["MATLAB_class"] == b"struct"
            and root["joints_state"].attrs["MATLAB_class"] == b"struct"
        )
        assert [b"".join(x).decode() for x in leaf.attrs["MATLAB_fields"]] == [
            "data",
            "dimensions",
            "elements_names",
            "name",
            "units_of_measure",
            "timestamps",
        ]
        names = ["".join(chr(c[0]) for c in leaf[r]) for r in leaf["elements_names"][0]]
        assert names == src["names"]
        assert all(leaf[r].parent.name == "/#refs#" for r in leaf["elements_names"][0])
        n, T = len(names), len(src["tj"])
        assert leaf["data"].shape == (T, 1, n) and leaf["data"].attrs["MATLAB_class"] == b"double"
        np.testing.assert_array_equal(np.squeeze(np.array(leaf["data"])), src["q"])
        assert leaf["timestamps"].shape == (1, T)
        np.testing.assert_array_equal(np.squeeze(np.array(leaf["timestamps"])), src["tj"])
        np.testing.assert_array_equal(leaf["dimensions"][()], [[n, 1, T]])
        assert "".join(chr(c[0]) for c in leaf["name"]) == "positions"
        units = {"".join(chr(c[0]) for c in leaf[r]) for r in leaf["units_of_measure"][0]}
        assert units == {"n.d."}
        cam = root["camera"]["realsense"]["rgb"]
        assert cam["data"].dtype == np.uint32 and cam["data"].shape == (len(src["tc"]), 1, 1)


def test_fixture_writes_empty_channels_and_empty_chars_as_matlab_does(tmp_path):
    t = T0 + np.arange(3) / 100.0
    p = write_robot_log(
        tmp_path / "x.mat",
        [LogChannel("a::b", t, np.ones((3, 2)))],
        yarp_robot_name="",
        version=None,
        empty_channels=["camera::jabra::rgb"],
    )
    with h5py.File(p, "r") as f:
        assert "version" not in f
        empty = f["robot_logger_device/camera/jabra/rgb"]
        assert (
            isinstance(empty, h5py.Group)
            and len(empty) == 0
            and empty.attrs["MATLAB_class"] == b"struct"
        )
        name = f["robot_logger_device/yarp_robot_name"]
        assert name.attrs["MATLAB_empty"] == 1 and name.attrs["MATLAB_class"] == b"char"
        leaf = f["robot_logger_device/a/b"]
        assert ["".join(chr(c[0]) for c in leaf[r]) for r in leaf["elements_names"][0]] == [
            "element_0",
            "element_1",
        ]


def test_fixture_compressed_layout_is_chunked_along_time(tmp_path):
    t = T0 + np.arange(10_000) / 100.0
    p = write_robot_log(
        tmp_path / "z.mat", [LogChannel("a::b", t, np.ones((10_000, 30)))], compression="gzip"
    )
    with h5py.File(p, "r") as f:
        ds = f["robot_logger_device/a/b/data"]
        assert ds.compression == "gzip" and ds.chunks == (4096, 1, 1)


# ======================================================================================
# the importer: time base, values, filtering
# ======================================================================================
def test_camera_aligned_every_third_frame_with_joints_by_name(log30):
    path, src = log30
    rec = read_mat(path)
    tc, tj = src["tc"], src["tj"]
    inside = tc[(tc >= tj[0]) & (tc <= tj[-1])]
    np.testing.assert_array_equal(rec.timestamps, inside[::3])
    assert rec.rate_hz == pytest.approx(10.0, abs=0.05)
    assert rec.joints.shape == (len(inside[::3]), 21)
    np.testing.assert_allclose(rec.joints, joint_signal(rec.timestamps, JOINT_NAMES), atol=2e-4)
    assert rec.channels["legs"].names == LEG_JOINT_NAMES
    np.testing.assert_allclose(
        rec.channels["legs"].data, joint_signal(rec.timestamps, LEG_JOINT_NAMES), atol=2e-4
    )
    vel = rec.channels["joint_velocities"]
    assert vel.names == (*JOINT_NAMES, *LEG_JOINT_NAMES) and vel.unit == "rad/s"
    np.testing.assert_allclose(vel.data[:, :21], 2.0 * rec.joints, atol=1e-12)
    frames = rec.channels["camera_frame"].data[:, 0]
    np.testing.assert_array_equal(frames, np.searchsorted(tc, rec.timestamps))
    imp = rec.meta.extra["import"]
    assert imp["time_base"] == "camera" and imp["camera"] == "camera::realsense::rgb"
    assert imp["camera_stride"] == 3 and imp["native_rates_hz"]["joints"] == pytest.approx(
        100.0, abs=0.5
    )
    assert imp["native_rates_hz"]["camera"] == pytest.approx(30.0, abs=0.3)
    assert rec.meta.source == "robometry" and rec.meta.id == path.stem


def test_previous_sample_alignment_takes_the_sample_at_or_before_each_frame(log30):
    path, src = log30
    rec = read_mat(path, ImportConfig(align="previous"))
    k = np.searchsorted(src["tj"], rec.timestamps, side="right") - 1
    cols = [src["names"].index(n) for n in JOINT_NAMES]
    np.testing.assert_array_equal(rec.joints, src["q"][k][:, cols])


def test_camera_frames_before_the_joints_are_dropped_then_strided(tmp_path):
    p = tmp_path / "late.mat"
    src = make_log(p, seconds=10)
    with h5py.File(p, "r+") as f:  # the joints start 1 s after the camera
        g = f["robot_logger_device/joints_state/positions"]
        start = int(np.searchsorted(src["tj"], T0 + 1.0))
        data = g["data"][start:]
        del g["data"], g["timestamps"]
        g.create_dataset("data", data=data).attrs["MATLAB_class"] = np.bytes_("double")
        g.create_dataset("timestamps", data=src["tj"][start:][None, :]).attrs["MATLAB_class"] = (
            np.bytes_("double")
        )
    rec = read_mat(p)
    tc, tj = src["tc"], src["tj"][start:]
    assert rec.timestamps[0] == tc[tc >= tj[0]][0]
    np.testing.assert_array_equal(rec.timestamps, tc[(tc >= tj[0]) & (tc <= tj[-1])][::3])
    assert rec.meta.extra["import"]["camera_frames_outside_joints"] == int(np.sum(tc < tj[0]))


def test_without_camera_the_joint_time_base_is_resampled_to_10_hz(tmp_path):
    p = tmp_path / "nocam.mat"
    src = make_log(p, seconds=12, camera=False)
    rec = read_mat(p)
    tj = src["tj"]
    n = int(np.floor((tj[-1] - tj[0]) * 10 + 1e-9)) + 1
    np.testing.assert_allclose(rec.timestamps, tj[0] + np.arange(n) / 10.0, rtol=0, atol=1e-6)
    np.testing.assert_allclose(rec.joints, joint_signal(rec.timestamps, JOINT_NAMES), atol=2e-4)
    imp = rec.meta.extra["import"]
    assert imp["time_base"] == "joints" and imp["camera"] is None
    assert "camera::*::rgb" in imp["camera_note"] and "no camera frame times" in imp["method"]
    assert "camera_frame" not in rec.channels


def test_a_camera_channel_without_samples_falls_back_and_says_why(tmp_path):
    p = tmp_path / "video_mode.mat"
    make_log(
        p,
        seconds=5,
        camera=False,
        version=None,
        yarp_robot_name="ergoCubSN002",
        empty_channels=["camera::jabra::rgb"],
    )
    rec = read_mat(p)
    imp = rec.meta.extra["import"]
    assert imp["time_base"] == "joints" and "camera::jabra::rgb" in imp["camera_note"]
    assert "without samples" in imp["camera_note"]
    assert imp["format_version"].startswith("0.0.1")
    assert rec.meta.robot == "ergoCubSN002"  # format 0.0.1: a robot name, not an URI


def test_currents_are_lowpassed_at_native_rate_before_resampling(log30):
    path, src = log30
    fs, fc = 100.0, 3.0
    sos = signal.butter(2, fc, fs=fs, output="sos")
    _, h = signal.sosfreqz(sos, worN=[0.5, 20.0], fs=fs)
    # causal (default): the 0.5 Hz component passes with the filter's own gain and phase
    rec = read_mat(path)
    t = rec.timestamps - T0
    late = t > 3.0  # past the filter's start-up
    expected = np.abs(h[0]) * np.sin(2 * np.pi * 0.5 * t + np.angle(h[0]))
    resid = rec.currents[late] - expected[late][:, None]
    assert np.max(np.abs(resid)) < 0.1 * 0.5  # the 20 Hz part (0.5 A) is cut > 90 %
    assert np.abs(h[0]) > 0.99 and np.abs(h[1]) < 0.05
    # zero-phase: no lag, the slow component itself
    rz = read_mat(path, ImportConfig(current_zero_phase=True))
    mid = (t > 1.0) & (t < t[-1] - 1.0)
    assert np.max(np.abs(rz.currents[mid] - np.sin(2 * np.pi * 0.5 * t[mid])[:, None])) < 0.05
    # control: without the filter the 20 Hz component survives the sampling
    raw = read_mat(path, ImportConfig(current_lowpass_hz=None))
    assert np.max(np.abs(raw.currents[late] - np.sin(2 * np.pi * 0.5 * t[late])[:, None])) > 0.25
    f = rec.meta.extra["import"]["currents_filter"]
    assert f["order"] == 2 and f["cutoff_hz"] == 3.0 and not f["zero_phase"]
    assert f["applied_at_hz"] == pytest.approx(100.0, abs=0.5)


def test_walking_command_is_held_and_zero_before_its_first_sample(log30):
    path, src = log30
    rec = read_mat(path)
    tw, walk = src["tw"], src["walk"]
    k = np.searchsorted(tw, rec.timestamps, side="right") - 1
    before = k < 0
    assert before.any() and (~before).any()
    np.testing.assert_array_equal(rec.walking[before], 0.0)
    np.testing.assert_array_equal(rec.walking[~before], walk[k[~before]])
    # by element name, in another order
    r2 = read_mat(path, ImportConfig(walking_elements=("wz", "vy", "vx")))
    np.testing.assert_array_equal(r2.walking[~before], walk[k[~before]][:, ::-1])
    assert r2.meta.extra["import"]["walking_elements"] == ["wz", "vy", "vx"]


def test_yarp_robot_name_gives_the_robot(tmp_path, log30):
    assert (
        read_mat(log30[0]).meta.robot == "ergoCubSN001"
    )  # package://ergoCub/robots/ergoCubSN001/model.urdf
    p = tmp_path / "noname.mat"
    make_log(p, seconds=3, yarp_robot_name="")
    rec = read_mat(p)
    assert rec.meta.robot == "ergoCubSN001" and rec.meta.extra["import"]["robot_from"].startswith(
        "default"
    )
    p2 = tmp_path / "sn000.mat"
    make_log(p2, seconds=3, yarp_robot_name="package://ergoCub/robots/ergoCubSN000/model.urdf")
    assert read_mat(p2).meta.robot == "ergoCubSN000"


def test_joint_names_come_from_description_list_when_elements_names_are_generic(tmp_path):
    p = tmp_path / "migrated.mat"
    names = _order(3)
    src = make_log(p, seconds=3, joints_order=names)
    with h5py.File(p, "r+") as f:  # logs migrated from v0.6: no element names
        del f["robot_logger_device/joints_state/positions/elements_names"]
    rec = read_mat(p)
    np.testing.assert_allclose(rec.joints, joint_signal(rec.timestamps, JOINT_NAMES), atol=2e-4)
    assert src["names"] == names


# ======================================================================================
# streaming
# ======================================================================================
def test_block_size_and_compression_do_not_change_the_result(tmp_path, log30):
    path, _ = log30
    ref = read_mat(path)
    small = read_mat(path, ImportConfig(chunk_rows=97))
    pz = tmp_path / "gz.mat"
    make_log(pz, compression="gzip")  # same seed: same signals
    gz = read_mat(pz, ImportConfig(chunk_rows=1000))
    for other in (small, gz):
        np.testing.assert_array_equal(other.timestamps, ref.timestamps)
        for k, ch in ref.channels.items():
            np.testing.assert_allclose(
                other.channels[k].data, ch.data, rtol=0, atol=1e-12, err_msg=k
            )


def test_import_memory_stays_below_the_data_it_reads(tmp_path):
    """A wide 10-minute log: the import never holds a whole joints or currents dataset."""
    p = tmp_path / "wide.mat"
    n, width = 60_000, 120
    t = T0 + np.arange(n) / 100.0
    names = list(ALL_JOINTS) + [f"spare_{i}" for i in range(width - len(ALL_JOINTS))]
    big = np.tile(np.linspace(0, 1, n)[:, None], (1, width))
    tc = T0 + 0.01 + np.arange(int(n * 0.3) - 3) / 30.0
    write_robot_log(
        p,
        [
            LogChannel("joints_state::positions", t, big, names),
            LogChannel("motors_state::currents", t, big, names),
            LogChannel("walking::command", t[::10], np.zeros((n // 10, 3))),
            LogChannel("camera::rs::rgb", tc, np.arange(len(tc)), mclass="uint32"),
        ],
    )
    dataset_bytes = n * width * 8
    tracemalloc.start()
    try:
        rec = read_mat(p, ImportConfig(chunk_rows=4096))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert len(rec) == len(tc[::3])
    assert peak < 0.35 * dataset_bytes, (
        f"peak {peak / 1e6:.1f} MB for {dataset_bytes / 1e6:.1f} MB datasets"
    )


# ======================================================================================
# errors
# ======================================================================================
def test_missing_channels_list_what_the_file_has_and_what_is_missing(tmp_path):
    p = tmp_path / "partial.mat"
    make_log(p, seconds=3, drop=("walking::command", "motors_state::currents"))
    with pytest.raises(MissingChannelError) as e:
        read_mat(p)
    assert e.value.missing == ["motors_state::currents", "walking::command"]
    assert "joints_state::positions" in e.value.present and "FTs::l_arm_ft" in e.value.present
    msg = str(e.value)
    assert "motors_state::currents" in msg and "walking::command" in msg and "FTs::l_arm_ft" in msg
    assert isinstance(e.value, NemeIOError)
    assert list_channels(p) == sorted(e.value.present)
    rec = read_mat(p, ImportConfig(fill_missing=True))
    assert rec.meta.extra["filled"] == ["currents", "walking"]
    np.testing.assert_array_equal(rec.currents, 0.0)
    # other names for the channels
    rec2 = read_mat(
        p,
        ImportConfig(
            currents="joints_state::velocities",
            walking="FTs::l_arm_ft",
            walking_elements=("f_x", "f_y", "mu_z"),
        ),
    )
    assert rec2.meta.extra["import"]["channels"]["walking"] == "FTs::l_arm_ft"


def test_missing_joints_are_named(tmp_path):
    p = tmp_path / "nojoint.mat"
    names = [n for n in _order(1) if n not in ("l_elbow", "neck_yaw")]
    make_log(p, seconds=3, joints_order=names, description_list=None)
    with pytest.raises(MissingElementsError) as e:
        read_mat(p)
    assert e.value.missing == ["neck_yaw", "l_elbow"]
    assert (
        "neck_yaw" in str(e.value)
        and "l_elbow" in str(e.value)
        and "joints_state::positions" in str(e.value)
    )


def test_walking_channel_of_the_wrong_width_asks_for_element_names(tmp_path, log30):
    with pytest.raises(RobometryFormatError, match="walking_elements"):
        read_mat(log30[0], ImportConfig(walking="FTs::l_arm_ft"))


def test_camera_choice_errors(tmp_path):
    p = tmp_path / "twocams.mat"
    t = T0 + np.arange(300) / 100.0
    tc = T0 + np.arange(80) / 30.0
    names = list(ALL_JOINTS)
    q = joint_signal(t, names)
    write_robot_log(
        p,
        [
            LogChannel("joints_state::positions", t, q, names),
            LogChannel("motors_state::currents", t, q, names),
            LogChannel("walking::command", t, np.zeros((300, 3))),
            LogChannel("camera::jabra::rgb", tc, np.arange(80), mclass="uint32"),
            LogChannel("camera::realsense::rgb", tc + 0.01, np.arange(80), mclass="uint32"),
        ],
    )
    with pytest.raises(RobometryFormatError, match="several camera channels"):
        read_mat(p)
    rec = read_mat(p, ImportConfig(camera="camera/realsense/rgb"))
    assert rec.timestamps[0] == tc[0] + 0.01
    with pytest.raises(MissingChannelError, match="camera::head::rgb"):
        read_mat(p, ImportConfig(camera="camera::head::rgb"))


def test_malformed_files_raise_clear_errors(tmp_path):
    txt = tmp_path / "notes.mat"
    txt.write_text("hello")
    with pytest.raises(RobometryFormatError, match="not an HDF5 file"):
        read_mat(txt)
    v5 = tmp_path / "old.mat"
    v5.write_bytes(b"MATLAB 5.0 MAT-file, Platform: GLNXA64".ljust(128, b" ") + b"\x00" * 64)
    with pytest.raises(RobometryFormatError, match="v7.3"):
        read_mat(v5)
    empty = tmp_path / "empty.mat"
    empty.write_bytes(b"")
    with pytest.raises(RobometryFormatError, match="empty"):
        read_mat(empty)
    nostruct = tmp_path / "nostruct.mat"
    with h5py.File(nostruct, "w") as f:
        f["x"] = np.zeros(3)
    with pytest.raises(RobometryFormatError, match="no root struct"):
        read_mat(nostruct)
    with pytest.raises(FileNotFoundError):
        read_mat(tmp_path / "absent.mat")


def test_inconsistent_channels_raise_with_channel_and_sample(tmp_path):
    p = tmp_path / "bad_times.mat"
    make_log(p, seconds=3)
    with h5py.File(p, "r+") as f:
        ts = f["robot_logger_device/joints_state/positions/timestamps"]
        v = ts[()]
        v[0, 100] = v[0, 99]
        ts[...] = v
    with pytest.raises(
        RobometryFormatError, match=r"joints_state::positions.*increase strictly.*sample 100"
    ):
        read_mat(p)
    p2 = tmp_path / "bad_shape.mat"
    make_log(p2, seconds=3)
    with h5py.File(p2, "r+") as f:
        g = f["robot_logger_device/joints_state/positions"]
        d = g["data"][()]
        del g["data"]
        g["data"] = d[:, 0, :].T  # time on the wrong axis
    with pytest.raises(RobometryFormatError, match="first axis"):
        read_mat(p2)


# ======================================================================================
# import_mat: MCAP round trip, the source is never written
# ======================================================================================
def test_import_writes_an_mcap_that_reads_back_equal_and_leaves_the_source_alone(tmp_path, log30):
    path, _ = log30
    before = sha256(path)
    mtime = path.stat().st_mtime_ns
    rec = read_mat(path)
    out = import_mat(path, tmp_path / "recordings")
    assert out == tmp_path / "recordings" / f"{path.stem}.mcap"
    assert sha256(path) == before and path.stat().st_mtime_ns == mtime
    back = read_recording(out, resample=False)
    np.testing.assert_allclose(back.timestamps, rec.timestamps, rtol=0, atol=1e-6)
    assert set(back.channels) == set(rec.channels)
    for k, ch in rec.channels.items():
        assert back.channels[k].names == ch.names, k
        np.testing.assert_allclose(back.channels[k].data, ch.data, rtol=0, atol=1e-12, err_msg=k)
    assert back.meta.robot == rec.meta.robot and back.meta.source == "robometry"
    assert back.meta.extra["import"] == rec.meta.extra["import"]
    # never overwritten unless asked
    with pytest.raises(RecordingExistsError):
        import_mat(path, out)
    assert import_mat(path, out, ImportConfig(current_lowpass_hz=None), overwrite=True) == out
    assert read_recording(out, resample=False).meta.extra["import"]["currents_filter"] is None
    assert sha256(path) == before
    with pytest.raises(NemeIOError, match="neither a folder"):
        import_mat(path, path)


def test_config_is_validated():
    with pytest.raises(ValueError, match="align"):
        ImportConfig(align="cubic")
    with pytest.raises(ValueError, match="camera_stride"):
        ImportConfig(camera_stride=0)
    with pytest.raises(ValueError, match="walking_elements"):
        ImportConfig(walking_elements=("a", "b"))
    assert dataclasses.replace(ImportConfig(), rate_hz=5.0).to_dict()["rate_hz"] == 5.0
