"""Policy rollouts: the four file formats, clear errors, alignment to recordings, policy folders."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mcap_ros2.writer import Writer as Ros2Writer

from neme.io import NemeIOError
from neme.io.cdr import MSGDEFS
from neme.io.mcap import read_recording, write_recording
from neme.io.rollouts import (
    POLICIES_DIR,
    CheckpointInfo,
    PolicyError,
    Rollout,
    RolloutAlignmentError,
    RolloutError,
    align_rollout,
    list_policies,
    load_policy,
    natural_key,
    read_rollout,
    write_policy_manifest,
    write_rollout,
)
from neme.recording import ACTION_NAMES, JOINT_NAMES, Channel, Recording, Segment

T0 = 1.7e9
N = 200
RATE = 10.0
RID = "s02_session1"


def make_recording(n: int = N, rid: str = RID, seed: int = 0) -> Recording:
    rng = np.random.default_rng(seed)
    t = T0 + np.arange(n) / RATE
    return Recording.from_arrays(
        t,
        joints=rng.normal(size=(n, 21)),
        walking=rng.normal(size=(n, 3)),
        currents=rng.normal(size=(n, 8)),
        id=rid,
        subject="s02",
        extra={"gaze": Channel("gaze", ("yaw", "pitch"), rng.normal(size=(n, 2)), "rad")},
        segments=[Segment(t[10], t[60], "wave"), Segment(t[100], t[150], "shake")],
    )


def make_rollout(rec: Recording | None = None, seed: int = 1, **kw) -> Rollout:
    rec = rec if rec is not None else make_recording()
    actions = np.random.default_rng(seed).normal(size=(len(rec), 24))
    return Rollout(
        kw.pop("recording_id", rec.meta.id),
        rec.timestamps.copy(),
        actions,
        kw.pop("policy", "xbg"),
        kw.pop("checkpoint", "epoch_03"),
    )


def table(ro: Rollout) -> pd.DataFrame:
    return pd.DataFrame(
        np.column_stack([ro.timestamps, ro.actions]), columns=["t_s", *ACTION_NAMES]
    )


# ======================================================================================
# formats
# ======================================================================================
@pytest.mark.parametrize("suffix", [".npz", ".parquet", ".csv"])
def test_round_trip_is_exact(tmp_path: Path, suffix: str) -> None:
    ro = make_rollout()
    # awkward floats: shortest reprs of 17 digits, tiny and huge magnitudes
    a = ro.actions.copy()
    a[0, :3] = [0.1 + 0.2, 1e-300, -123456.789012345678]
    ro = Rollout(ro.recording_id, ro.timestamps + 1e-7, a, ro.policy, ro.checkpoint)
    path = write_rollout(tmp_path / f"{RID}{suffix}", ro)
    back = read_rollout(path)
    np.testing.assert_array_equal(back.timestamps, ro.timestamps)
    np.testing.assert_array_equal(back.actions, ro.actions)
    assert back.timestamps.dtype == np.float64 and back.actions.dtype == np.float64
    assert back.recording_id == RID
    if suffix != ".csv":  # npz and parquet also keep the policy and checkpoint names
        assert (back.policy, back.checkpoint) == ("xbg", "epoch_03")
    # explicit names win over what the file holds
    again = read_rollout(path, recording_id="other", policy="act", checkpoint="epoch_09")
    assert (again.recording_id, again.policy, again.checkpoint) == ("other", "act", "epoch_09")
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary file left


def test_mcap_round_trip_and_file_opens_as_recording(tmp_path: Path) -> None:
    ro = make_rollout()
    path = write_rollout(tmp_path / "copy.mcap", ro)
    back = read_rollout(path)
    # the id comes from the file's metadata, not its name
    assert (back.recording_id, back.policy, back.checkpoint) == (RID, "xbg", "epoch_03")
    np.testing.assert_allclose(back.timestamps, ro.timestamps, rtol=0, atol=1e-6)
    np.testing.assert_allclose(back.actions, ro.actions, rtol=0, atol=1e-12)
    rec = read_recording(path, resample=False)  # a valid recording for any NeME tool
    np.testing.assert_allclose(rec.action, ro.actions, rtol=0, atol=1e-12)
    # and it aligns to the recording despite the nanosecond rounding of the times
    aligned = align_rollout(back, make_recording())
    np.testing.assert_array_equal(aligned.timestamps, make_recording().timestamps)


def test_mcap_recording_used_as_rollout_ignores_currents(tmp_path: Path) -> None:
    rec = make_recording()
    path = tmp_path / f"{RID}.mcap"
    write_recording(path, rec)
    ro = read_rollout(path, policy="replay")
    np.testing.assert_allclose(ro.actions, rec.action, atol=1e-12)
    assert ro.recording_id == RID and ro.policy == "replay"


def _mcap_without_walking(path: Path, n: int = 20) -> None:
    with open(path, "wb") as f:
        w = Ros2Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState", MSGDEFS["sensor_msgs/msg/JointState"])
        for i in range(n):
            ns = int(T0 * 1e9) + i * 100_000_000
            w.write_message(
                "/joint_states",
                js,
                {
                    "header": {
                        "stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9},
                        "frame_id": "",
                    },
                    "name": list(JOINT_NAMES),
                    "position": [0.1] * 21,
                    "velocity": [],
                    "effort": [],
                },
                log_time=ns,
                publish_time=ns,
            )
        w.finish()


def test_mcap_without_walking_topic_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "no_walk.mcap"
    _mcap_without_walking(path)
    with pytest.raises(
        RolloutError, match=r"no /walking/command topic.*needs the walking command"
    ) as e:
        read_rollout(path)
    assert str(path) in str(e.value)


def test_mcap_that_is_not_mcap_is_a_rollout_error(tmp_path: Path) -> None:
    path = tmp_path / "junk.mcap"
    path.write_bytes(b"not an mcap file at all")
    with pytest.raises(RolloutError, match="junk.mcap"):
        read_rollout(path)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_table_columns_by_name_any_order_extras_ignored(tmp_path: Path, suffix: str) -> None:
    ro = make_rollout()
    df = table(ro)
    cols = list(df.columns)[::-1]
    df = df[cols]
    df.insert(3, "note", "x")
    df["latency_ms"] = 12.0
    path = tmp_path / f"{RID}{suffix}"
    df.to_csv(path, index=False) if suffix == ".csv" else df.to_parquet(path, index=False)
    back = read_rollout(path)
    np.testing.assert_array_equal(back.actions, ro.actions)
    np.testing.assert_array_equal(back.timestamps, ro.timestamps)


def test_npz_reorders_by_names_and_rejects_wrong_names(tmp_path: Path) -> None:
    ro = make_rollout()
    perm = np.random.default_rng(5).permutation(24)
    path = tmp_path / f"{RID}.npz"
    np.savez(
        path, t_s=ro.timestamps, action=ro.actions[:, perm], names=np.array(ACTION_NAMES)[perm]
    )
    np.testing.assert_array_equal(read_rollout(path).actions, ro.actions)
    np.savez(path, t_s=ro.timestamps, action=ro.actions)  # names are optional
    np.testing.assert_array_equal(read_rollout(path).actions, ro.actions)
    names = list(ACTION_NAMES)
    names[4] = "torso_pitch_typo"
    np.savez(path, t_s=ro.timestamps, action=ro.actions, names=np.array(names))
    with pytest.raises(RolloutError, match=r"missing: torso_pitch; unknown: torso_pitch_typo"):
        read_rollout(path)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_missing_columns_are_named(tmp_path: Path, suffix: str) -> None:
    df = table(make_rollout()).drop(columns=["l_elbow", "walking_yaw_rate"])
    path = tmp_path / f"{RID}{suffix}"
    df.to_csv(path, index=False) if suffix == ".csv" else df.to_parquet(path, index=False)
    with pytest.raises(RolloutError) as e:
        read_rollout(path)
    msg = str(e.value)
    assert str(path) in msg and "l_elbow, walking_yaw_rate" in msg
    assert "r_elbow" not in msg


def test_npz_missing_array_and_pickles_are_refused(tmp_path: Path) -> None:
    ro = make_rollout()
    path = tmp_path / f"{RID}.npz"
    np.savez(path, t_s=ro.timestamps, actions=ro.actions)
    with pytest.raises(
        RolloutError, match=r"no array\(s\) 'action' \(arrays in the file: t_s, actions\)"
    ):
        read_rollout(path)
    np.savez(path, t_s=ro.timestamps, action=np.array([{"evil": 1}] * len(ro), dtype=object))
    with pytest.raises(RolloutError, match=str(path)):
        read_rollout(path)


@pytest.mark.parametrize("suffix", [".csv", ".npz", ".parquet"])
def test_nan_actions_name_the_frames_and_file(tmp_path: Path, suffix: str) -> None:
    ro = make_rollout()
    df = table(ro)
    df.loc[[40, 41, 42, 43, 97], "r_wrist_yaw"] = np.nan
    df.loc[150, "walking_forward"] = np.inf
    path = tmp_path / f"{RID}{suffix}"
    if suffix == ".csv":
        df.to_csv(path, index=False)
    elif suffix == ".parquet":
        df.to_parquet(path, index=False)
    else:
        np.savez(path, t_s=df["t_s"].to_numpy(), action=df[list(ACTION_NAMES)].to_numpy())
    with pytest.raises(RolloutError) as e:
        read_rollout(path)
    msg = str(e.value)
    assert str(path) in msg
    assert "frames 40..43, 97, 150 (6 frames)" in msg
    assert "r_wrist_yaw" in msg and "walking_forward" in msg


def test_csv_non_numeric_cell_and_bad_times_are_named(tmp_path: Path) -> None:
    ro = make_rollout()
    df = table(ro).astype(object)
    df.loc[7, "neck_yaw"] = "oops"
    path = tmp_path / f"{RID}.csv"
    df.to_csv(path, index=False)
    with pytest.raises(
        RolloutError, match=r"column 'neck_yaw' is not numeric at frame 7 \(e.g. 'oops'\)"
    ):
        read_rollout(path)
    df = table(ro)
    df.loc[30, "t_s"] = df.loc[29, "t_s"]
    df.to_csv(path, index=False)
    with pytest.raises(RolloutError, match=r"frame 30 does not come after the frame before"):
        read_rollout(path)


def test_wrong_shapes_and_unknown_suffix(tmp_path: Path) -> None:
    t = T0 + np.arange(5) / RATE
    with pytest.raises(RolloutError, match=r"shape \(T, 24\).*not \(5, 21\)"):
        Rollout(RID, t, np.zeros((5, 21)))
    with pytest.raises(RolloutError, match="4 action rows for 5 timestamps"):
        Rollout(RID, t, np.zeros((4, 24)))
    with pytest.raises(RolloutError, match=r"unknown rollout format '\.json'"):
        write_rollout(tmp_path / "x.json", Rollout(RID, t, np.zeros((5, 24))))
    with pytest.raises(FileNotFoundError):
        read_rollout(tmp_path / "absent.csv")


# ======================================================================================
# alignment
# ======================================================================================
def test_align_accepts_jitter_and_returns_recording_times() -> None:
    rec = make_recording()
    jitter = np.random.default_rng(2).uniform(-0.04, 0.04, size=N)
    ro = Rollout(RID, rec.timestamps + jitter, np.zeros((N, 24)), "xbg", "epoch_03")
    out = align_rollout(ro, rec)
    np.testing.assert_array_equal(out.timestamps, rec.timestamps)
    assert (out.policy, out.checkpoint, out.recording_id) == ("xbg", "epoch_03", RID)
    with pytest.raises(RolloutAlignmentError, match=r"tolerance 0.01 s"):
        align_rollout(ro, rec, tolerance_s=0.01)


def test_align_missing_frames_named() -> None:
    rec = make_recording()
    ro = make_rollout(rec)
    short = Rollout(RID, ro.timestamps[:195], ro.actions[:195], "xbg", "epoch_03")
    with pytest.raises(RolloutAlignmentError) as e:
        align_rollout(short, rec)
    msg = str(e.value)
    assert (
        "rollout of 'xbg' epoch_03 for recording 's02_session1' has 195 frames, the recording 200"
        in msg
    )
    assert (
        "frames 195..199 (5 frames; t = 19.5..19.9 s from the recording's start) are missing" in msg
    )
    # a gap inside the recording
    keep = np.r_[0:50, 53:N]
    with pytest.raises(RolloutAlignmentError, match=r"frames 50\.\.52 \(3 frames; t = 5\.\.5\.2 s"):
        align_rollout(Rollout(RID, ro.timestamps[keep], ro.actions[keep]), rec)


def test_align_extra_frames_refused() -> None:
    rec = make_recording()
    ro = make_rollout(rec)
    t = np.r_[ro.timestamps, ro.timestamps[-1] + np.arange(1, 4) / RATE]
    longer = Rollout(RID, t, np.r_[ro.actions, ro.actions[:3]], "xbg")
    with pytest.raises(RolloutAlignmentError) as e:
        align_rollout(longer, rec)
    msg = str(e.value)
    assert "'s02_session1' has 203 frames, the recording 200" in msg
    assert (
        "rollout frames 200..202 (3 frames; t = 20..20.2 s" in msg
        and "3 after its last frame" in msg
    )


def test_align_shifted_timestamps_named() -> None:
    rec = make_recording()
    ro = make_rollout(rec)
    t = ro.timestamps.copy()
    t[10:15] += 0.07
    with pytest.raises(RolloutAlignmentError) as e:
        align_rollout(Rollout(RID, t, ro.actions, "xbg", "epoch_03"), rec)
    msg = str(e.value)
    assert RID in msg and "epoch_03" in msg
    assert (
        "timestamps of frames 10..14 (5 frames) differ from the recording's by up to 0.07 s" in msg
    )
    assert "(tolerance 0.05 s)" in msg


def test_align_other_clock_gets_a_hint() -> None:
    rec = make_recording()
    ro = make_rollout(rec)
    with pytest.raises(RolloutAlignmentError, match=r"offset by -1700000000\.000 s.*another clock"):
        align_rollout(Rollout(RID, ro.timestamps - T0, ro.actions), rec)
    with pytest.raises(
        RolloutAlignmentError, match=r"has 190 frames.*no rollout frame is near.*another clock"
    ):
        align_rollout(Rollout(RID, ro.timestamps[:190] - T0, ro.actions[:190]), rec)


def test_align_rollout_one_frame_late() -> None:
    rec = make_recording()
    ro = make_rollout(rec)
    late = Rollout(RID, ro.timestamps[1:] + 1 / RATE, ro.actions[1:], "xbg", "epoch_03")
    with pytest.raises(RolloutAlignmentError) as e:
        align_rollout(late, rec)
    msg = str(e.value)
    assert "frames 0..1 (2 frames; t = 0..0.1 s from the recording's start) are missing" in msg
    assert (
        "rollout frame 198 (t = 20 s from the recording's start) matches no recording frame" in msg
    )


def test_align_other_rate_asks_to_resample() -> None:
    rec = make_recording()
    t30 = T0 + np.arange(3 * N) / 30.0  # covers the recording, at 30 Hz
    ro = Rollout(RID, t30, np.zeros((3 * N, 24)), "xbg", "epoch_03")
    with pytest.raises(RolloutAlignmentError) as e:
        align_rollout(ro, rec)
    msg = str(e.value)
    assert RID in msg and "30 Hz (600 frames)" in msg and "10 Hz (200 frames)" in msg
    assert "resample the rollout onto the recording's timestamps first" in msg
    assert "does not cover" not in msg


def test_align_refuses_another_recordings_rollout() -> None:
    rec = make_recording()
    ro = make_rollout(rec, recording_id="s05_session2")
    with pytest.raises(
        RolloutAlignmentError, match=r"'s05_session2' cannot be aligned to recording 's02_session1'"
    ):
        align_rollout(ro, rec)


def test_to_recording_replaces_action_keeps_the_rest() -> None:
    rec = make_recording()
    ro = make_rollout(rec)
    out = ro.to_recording(rec)
    np.testing.assert_array_equal(out.action, ro.actions)
    np.testing.assert_array_equal(out.currents, rec.currents)
    np.testing.assert_array_equal(out.channels["gaze"].data, rec.channels["gaze"].data)
    np.testing.assert_array_equal(out.timestamps, rec.timestamps)
    assert out.segments == rec.segments and out.meta.id == RID
    assert out.meta.extra["rollout"] == {"policy": "xbg", "checkpoint": "epoch_03"}
    assert not np.array_equal(rec.action, out.action)  # the reference is untouched
    with pytest.raises(RolloutAlignmentError):
        Rollout(RID, rec.timestamps[:-1], ro.actions[:-1]).to_recording(rec)


# ======================================================================================
# the policy folder
# ======================================================================================
def _policy_folder(
    root: Path, name: str, checkpoints: list[str], recordings=(RID,), suffix: str = ".npz"
) -> Path:
    folder = root / POLICIES_DIR / name
    rec = make_recording()
    for k, ck in enumerate(checkpoints):
        for rid in recordings:
            write_rollout(
                folder / "rollouts" / ck / f"{rid}{suffix}",
                make_rollout(rec, seed=k, recording_id=rid, policy="", checkpoint=""),
            )
    return folder


def test_policy_with_manifest(tmp_path: Path) -> None:
    folder = _policy_folder(
        tmp_path,
        "xbg",
        ["epoch_01", "epoch_10", "epoch_02"],
        recordings=("s10_session1", "s02_session1", "s01_session1"),
    )
    write_policy_manifest(
        folder,
        "xbg",
        [
            {"name": "epoch_10", "epoch": 10, "val_loss": 0.5, "note": "best"},
            CheckpointInfo("epoch_01", {"val_loss": 0.87, "val_acc": 0.4}, epoch=1),
            {"name": "epoch_02", "epoch": 2},
        ],
        description="ergoCub XBG baseline",
        observation={"joints": 21},
    )
    (folder / "trials.csv").write_text("checkpoint,trial,success\n")
    pol = load_policy(folder)
    assert pol.name == "xbg" and pol.root == folder
    assert pol.checkpoint_names == ("epoch_10", "epoch_01", "epoch_02")  # the manifest's order
    assert pol.checkpoint("epoch_10").metrics == {"val_loss": 0.5}
    assert pol.checkpoint("epoch_01") == CheckpointInfo(
        "epoch_01", {"val_loss": 0.87, "val_acc": 0.4}, 1
    )
    assert pol.meta["description"] == "ergoCub XBG baseline" and pol.meta["observation"] == {
        "joints": 21
    }
    assert pol.trials_path() == folder / "trials.csv"
    assert list(pol.rollout_paths("epoch_02")) == ["s01_session1", "s02_session1", "s10_session1"]
    ro = pol.load_rollout("epoch_02", RID)
    assert (ro.policy, ro.checkpoint, ro.recording_id) == ("xbg", "epoch_02", RID)
    np.testing.assert_array_equal(ro.actions, make_rollout(seed=2).actions)
    with pytest.raises(
        PolicyError, match=r"no checkpoint 'epoch_99'; checkpoints: epoch_10, epoch_01, epoch_02"
    ):
        pol.checkpoint("epoch_99")
    with pytest.raises(PolicyError) as e:
        pol.load_rollout("epoch_02", "s07_session1")
    msg = str(e.value)
    assert "'xbg' checkpoint 'epoch_02' has no rollout for recording 's07_session1'" in msg
    assert "s01_session1, s02_session1, s10_session1" in msg


def test_policy_without_manifest_natural_sort(tmp_path: Path) -> None:
    folder = _policy_folder(tmp_path, "act", ["epoch_10", "epoch_2", "epoch_1", "final"])
    (folder / "rollouts" / ".cache").mkdir()
    pol = load_policy(folder)
    assert pol.name == "act" and pol.meta == {}
    assert pol.checkpoint_names == ("epoch_1", "epoch_2", "epoch_10", "final")
    assert all(c.epoch is None and c.metrics == {} for c in pol.checkpoints)
    assert pol.trials_path() is None and pol.weights_dir("epoch_1") is None
    assert pol.rollout_paths("epoch_10") == {RID: folder / "rollouts" / "epoch_10" / f"{RID}.npz"}
    assert sorted(["b10", "b9", "a", "B1"], key=natural_key) == ["a", "B1", "b9", "b10"]


def test_two_files_for_one_recording_name_both(tmp_path: Path) -> None:
    folder = _policy_folder(tmp_path, "xbg", ["epoch_01"])
    write_rollout(folder / "rollouts" / "epoch_01" / f"{RID}.csv", make_rollout())
    (folder / "rollouts" / "epoch_01" / f".{RID}.npz.123.tmp").write_bytes(b"")  # ignored
    pol = load_policy(folder)
    with pytest.raises(PolicyError) as e:
        pol.rollout_paths("epoch_01")
    assert f"{RID}.csv" in str(e.value) and f"{RID}.npz" in str(e.value)


def test_list_policies(tmp_path: Path) -> None:
    assert list_policies(tmp_path) == []
    _policy_folder(tmp_path, "xbg", ["epoch_01"])
    _policy_folder(tmp_path, "act", ["epoch_01"])
    write_policy_manifest(tmp_path / POLICIES_DIR / "diffusion", "diffusion", [])
    (tmp_path / POLICIES_DIR / "notes").mkdir()  # neither policy.json nor rollouts/: skipped
    assert [p.name for p in list_policies(tmp_path)] == ["act", "diffusion", "xbg"]


_F = {"format": "neme.policy"}


@pytest.mark.parametrize(
    "doc, match",
    [
        ({"format": "neme.labels", "checkpoints": []}, r"'format' must be 'neme.policy'"),
        ({**_F, "version": 9, "checkpoints": []}, r"version 9 is newer"),
        (_F, r"'checkpoints' must be a list"),
        ({**_F, "checkpoints": [{"epoch": 1}]}, r"checkpoint 0 needs a non-empty string 'name'"),
        (
            {**_F, "checkpoints": [{"name": "a"}, {"name": "a"}]},
            r"'a' appears twice \(entries 0 and 1\)",
        ),
        ({**_F, "checkpoints": [{"name": "a", "epoch": "one"}]}, r"'epoch' must be an integer"),
        ({**_F, "checkpoints": [{"name": "../a"}]}, r"usable as a folder name"),
    ],
)
def test_bad_manifest_names_the_file(tmp_path: Path, doc: dict, match: str) -> None:
    (tmp_path / "policy.json").write_text(json.dumps(doc))
    with pytest.raises(PolicyError, match=match) as e:
        load_policy(tmp_path)
    assert str(tmp_path / "policy.json") in str(e.value)


def test_manifest_errors_json_and_stray_rollouts(tmp_path: Path) -> None:
    (tmp_path / "policy.json").write_text('{"format": "neme.policy",\n "checkpoints": [}')
    with pytest.raises(PolicyError, match=r"policy.json: not valid JSON \(line 2"):
        load_policy(tmp_path)
    folder = _policy_folder(tmp_path, "xbg", ["epoch_01", "epoch_02"])
    write_policy_manifest(folder, "xbg", [{"name": "epoch_01"}])
    with pytest.raises(PolicyError, match=r"epoch_02 are not checkpoints of .*policy.json"):
        load_policy(folder)
    with pytest.raises(PolicyError, match=r"is not a policy folder"):
        load_policy(tmp_path / POLICIES_DIR)


def test_write_policy_manifest_refuses_invalid_and_keeps_old(tmp_path: Path) -> None:
    path = write_policy_manifest(
        tmp_path,
        "xbg",
        [{"name": "epoch_01", "epoch": np.int64(1), "val_loss": np.float32(0.5)}],
        training={"lr": 1e-3},
    )
    doc = json.loads(path.read_text())
    assert (
        doc["format"] == "neme.policy" and doc["version"] == 1 and doc["training"] == {"lr": 1e-3}
    )
    assert doc["checkpoints"] == [{"name": "epoch_01", "epoch": 1, "val_loss": 0.5}]
    before = path.read_text()
    with pytest.raises(PolicyError, match="appears twice"):
        write_policy_manifest(tmp_path, "xbg", [{"name": "a"}, {"name": "a"}])
    with pytest.raises(ValueError, match="format"):
        write_policy_manifest(tmp_path, "xbg", [], format="other")
    assert path.read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["policy.json"]


def test_errors_share_the_io_base_class() -> None:
    assert issubclass(RolloutAlignmentError, RolloutError)
    for cls in (RolloutError, PolicyError):
        assert issubclass(cls, NemeIOError) and issubclass(cls, ValueError)
