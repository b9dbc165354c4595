"""XBG-like policies: observations, training with a checkpoint per epoch, open-loop rollouts."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from neme.classifier.models import ModelConfig, build_model, save_checkpoint
from neme.evaluation.policies import (
    ObservationError,
    ObservationSpec,
    PolicyConfig,
    PolicyError,
    PolicyExistsError,
    XBGPolicy,
    build_baselines,
    keypoints_3d,
    observe,
    project_keypoints,
    rollout_policy,
    train_policy,
)
from neme.io.mcap import read_recording
from neme.io.rollouts import align_rollout, load_policy
from neme.recording import ACTION_NAMES, Channel, Recording
from neme.workspace import Workspace

EPOCHS = 3
TINY = dict(hidden=16, epochs=EPOCHS, lr=3e-3, batch_size=64, seed=0)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """5 subjects x 2 minutes: 3 for training, 1 for validation, 1 for testing."""
    from neme.synth import generate_dataset

    root = tmp_path_factory.mktemp("policy_dataset")
    generate_dataset(root, minutes=10, subjects=5, seed=11, progress=False, workers=1)
    return root


@pytest.fixture(scope="module")
def trained(dataset, tmp_path_factory) -> tuple[Path, list[dict]]:
    """A tiny ``full`` policy trained for 3 epochs and rolled out on the test split."""
    pdir = tmp_path_factory.mktemp("data") / "policies" / "xbg"
    entries = train_policy(dataset, pdir, PolicyConfig("full", **TINY), progress=False)
    rollout_policy(pdir, dataset, "test", progress=False)
    return pdir, entries


def split_recordings(root: Path, split: str) -> list[Recording]:
    return Workspace(root).read_split(split)


def replace_channel(rec: Recording, name: str, data: np.ndarray) -> Recording:
    chans = dict(rec.channels)
    chans[name] = dataclasses.replace(chans[name], data=data)
    return dataclasses.replace(rec, channels=chans)


# --- observations ---------------------------------------------------------------------------


def test_image2d_projects_a_known_point_and_clips_what_is_behind():
    spec = ObservationSpec("image2d")
    cam = np.array(spec.camera_position_m)
    uv = project_keypoints(np.array([cam + [2.0, 0.5, -0.4], cam + [1.0, 0.0, 0.0]]), spec)
    np.testing.assert_allclose(uv, [[-0.25, -0.2], [0.0, 0.0]])
    behind = project_keypoints(cam + np.array([-1.0, 0.3, 0.3]), spec)
    u_max, v_max = spec.image_bounds
    assert np.all(np.isfinite(behind)) and abs(behind[0]) <= u_max and abs(behind[1]) <= v_max


def test_image2d_observes_no_depth_but_full_does(dataset):
    rec = split_recordings(dataset, "test")[0]
    spec2d, spec3d = ObservationSpec("image2d"), ObservationSpec("full")
    cam = np.array(spec2d.camera_position_m)
    kp = keypoints_3d(rec)
    far = cam + 1.7 * (kp - cam)  # every keypoint moved along its camera ray
    moved = replace_channel(rec, "human", far.reshape(len(rec), -1))
    n_kp = 2 * len(spec2d.keypoints)
    # a point nearer than the camera's minimum depth is not on its ray any more: leave it out
    ahead = np.repeat((kp - cam)[..., 0] >= spec2d.min_depth_m, 2, axis=1)
    assert ahead.mean() > 0.99
    np.testing.assert_allclose(
        observe(moved, spec2d)[:, :n_kp][ahead], observe(rec, spec2d)[:, :n_kp][ahead], atol=1e-12
    )
    assert not np.allclose(observe(moved, spec3d)[:, :45], observe(rec, spec3d)[:, :45])
    assert observe(rec, spec2d).shape == (len(rec), 59)
    assert observe(rec, spec3d).shape == (len(rec), 74)


def test_a_recording_without_the_human_is_refused_by_name():
    t = np.arange(30) / 10.0
    rec = Recording.from_arrays(
        t,
        joints=np.zeros((30, 21)),
        walking=np.zeros((30, 3)),
        currents=np.zeros((30, 8)),
        id="no_skeleton",
    )
    with pytest.raises(ObservationError, match=r"'no_skeleton'.*'human'"):
        observe(rec, ObservationSpec("full"))
    partial = Recording.from_arrays(
        t,
        joints=np.zeros((30, 21)),
        walking=np.zeros((30, 3)),
        currents=np.zeros((30, 8)),
        id="half",
        extra={"human": Channel("human", ("head.x", "head.y", "head.z"), np.ones((30, 3)))},
    )
    with pytest.raises(ObservationError, match=r"'half'.*neck\.x"):
        observe(partial, ObservationSpec("image2d"))


def test_training_on_recordings_without_the_human_names_the_first_one(dataset, tmp_path):
    import shutil

    from neme.io.mcap import write_recording

    root = tmp_path / "blind"
    (root / "recordings").mkdir(parents=True)
    shutil.copy(dataset / "dataset.json", root / "dataset.json")
    ws = Workspace(dataset)
    for r in ws.recordings():
        rec = read_recording(dataset / r.path)
        chans = {k: v for k, v in rec.channels.items() if k != "human"}
        write_recording(root / r.path, dataclasses.replace(rec, channels=chans))
    first = ws.recordings("train")[0].id
    with pytest.raises(ObservationError, match=rf"{first!r} has no 'human' channel"):
        train_policy(root, tmp_path / "policy", PolicyConfig("full", **TINY), progress=False)
    assert not (tmp_path / "policy").exists()


# --- training -------------------------------------------------------------------------------


def test_a_checkpoint_per_epoch_with_its_validation_loss(trained):
    pdir, entries = trained
    assert [e["name"] for e in entries] == [f"epoch_{i:02d}" for i in range(1, EPOCHS + 1)]
    policy = load_policy(pdir)
    assert policy.name == "xbg" and policy.checkpoint_names == tuple(e["name"] for e in entries)
    for e, info in zip(entries, policy.checkpoints):
        extra = json.loads((pdir / "checkpoints" / e["name"] / "config.json").read_text())["extra"]
        assert extra["val_loss"] == pytest.approx(e["val_loss"]) == info.metrics["val_loss"]
        assert extra["epoch"] == info.epoch == e["epoch"]
        assert extra["window"] == 16 and extra["horizon"] == 10
        assert extra["observation"]["variant"] == "full" and len(extra["features"]) == 74
        assert len(extra["normalisation"]["observation"]["mean"]) == 74
        assert len(extra["normalisation"]["action"]["std"]) == 24
        assert len(extra["data"]["manifest_sha256"]) == 64
        assert extra["optimiser"]["name"] == "Adam"
    assert policy.meta["training"]["lr"] == TINY["lr"] and policy.meta["description"]


def test_training_learns_more_than_the_mean(trained):
    pdir, entries = trained
    baseline = load_policy(pdir).meta["baseline_loss"]
    assert entries[-1]["train_loss"] < 0.6 * baseline["train"]
    assert entries[-1]["val_loss"] < baseline["validation"]
    assert entries[-1]["train_loss"] < entries[0]["train_loss"]


def test_rollouts_beat_a_constant_mean_prediction(trained, dataset):
    pdir, _ = trained
    policy = XBGPolicy.from_checkpoint(pdir / "checkpoints" / f"epoch_{EPOCHS:02d}")
    mean = policy.action_norm.mean
    for rec in split_recordings(dataset, "test"):
        ro = load_policy(pdir).load_rollout(f"epoch_{EPOCHS:02d}", rec.meta.id)
        policy_err = np.mean((ro.actions - rec.action) ** 2)
        assert policy_err < 0.85 * np.mean((mean - rec.action) ** 2)


def test_rollouts_for_every_checkpoint_and_test_recording_aligned(trained, dataset):
    pdir, entries = trained
    policy = load_policy(pdir)
    recs = split_recordings(dataset, "test")
    for name in policy.checkpoint_names:
        assert sorted(policy.rollout_paths(name)) == sorted(r.meta.id for r in recs)
        for rec in recs:
            ro = policy.load_rollout(name, rec.meta.id)
            assert ro.checkpoint == name and ro.actions.shape == (len(rec), len(ACTION_NAMES))
            np.testing.assert_array_equal(align_rollout(ro, rec).timestamps, rec.timestamps)
    again = XBGPolicy.from_checkpoint(pdir / "checkpoints" / "epoch_02").predict_actions(recs[0])
    np.testing.assert_allclose(policy.load_rollout("epoch_02", recs[0].meta.id).actions, again)


def test_an_action_only_uses_observations_horizon_frames_old(trained, dataset):
    pdir, _ = trained
    policy = XBGPolicy.from_checkpoint(pdir / "checkpoints" / "epoch_01")
    rec = split_recordings(dataset, "test")[0]
    k, h = 200, policy.horizon
    rng = np.random.default_rng(0)
    changed = rec
    for ch in ("human", "joints", "currents"):
        data = rec.channels[ch].data.copy()
        data[k + 1 :] += rng.normal(0.0, 0.3, data[k + 1 :].shape)
        changed = replace_channel(changed, ch, data)
    a, b = policy.predict_actions(rec), policy.predict_actions(changed)
    assert a.shape == (len(rec), 24)
    np.testing.assert_array_equal(a[: k + h + 1], b[: k + h + 1])
    assert not np.allclose(a[k + h + 1 :], b[k + h + 1 :])
    # before any observation is horizon frames old, the first frame's prediction holds
    np.testing.assert_array_equal(a[: h + 1], np.repeat(a[:1], h + 1, axis=0))
    short = rec.slice(0, 5)
    np.testing.assert_allclose(policy.predict_actions(short), a[:5], atol=1e-6)


def test_same_seed_same_weights(dataset, tmp_path):
    config = PolicyConfig("image2d", **{**TINY, "epochs": 1})
    for d in ("a", "b"):
        train_policy(dataset, tmp_path / d, config, progress=False)
    weights = [
        (tmp_path / d / "checkpoints" / "epoch_01" / "model.safetensors").read_bytes()
        for d in ("a", "b")
    ]
    assert weights[0] == weights[1]
    other = dataclasses.replace(config, seed=1)
    train_policy(dataset, tmp_path / "c", other, progress=False)
    assert (
        tmp_path / "c" / "checkpoints" / "epoch_01" / "model.safetensors"
    ).read_bytes() != weights[0]


def test_an_existing_policy_is_not_overwritten(trained, dataset):
    pdir, _ = trained
    with pytest.raises(PolicyExistsError, match="overwrite=True"):
        train_policy(dataset, pdir, PolicyConfig("full", **TINY), progress=False)


def test_a_classifier_checkpoint_is_not_a_policy(tmp_path):
    config = ModelConfig("lstm", hidden=8)
    save_checkpoint(tmp_path, build_model(config, seed=0), config, {"kind": "neme-classifier"})
    with pytest.raises(PolicyError, match="neme-classifier"):
        XBGPolicy.from_checkpoint(tmp_path)


def test_build_baselines_trains_both_once(dataset, tmp_path):
    out = build_baselines(dataset, tmp_path, progress=False, epochs=1, hidden=8)
    assert sorted(out) == ["xbg", "xbg_rgb"]
    rgb = load_policy(out["xbg_rgb"])
    assert rgb.meta["observation"]["variant"] == "image2d"
    assert rgb.rollout_paths("epoch_01")
    files = sorted(p for p in (tmp_path / "policies").rglob("*") if p.is_file())
    stamps = [p.stat().st_mtime_ns for p in files]
    assert build_baselines(dataset, tmp_path, progress=False, epochs=1, hidden=8) == out
    assert sorted(p for p in (tmp_path / "policies").rglob("*") if p.is_file()) == files
    assert [p.stat().st_mtime_ns for p in files] == stamps
    with pytest.raises(PolicyExistsError, match="epochs"):
        build_baselines(dataset, tmp_path, progress=False, epochs=2, hidden=8)
