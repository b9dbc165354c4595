"""The evaluator study's offline criteria: soft NeME, CI-MSE, autoregressive rollouts, FD, ensemble."""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pytest
import torch
from scipy import linalg

from neme.behaviours import NAMES
from neme.classifier.evaluate import TABLE2_CLASSES
from neme.classifier.metrics import classification_report
from neme.classifier.predict import Predictor
from neme.classifier.windows import Normalizer, window_ends
from neme.evaluation.action_error import action_scale, ci_sums
from neme.evaluation.ensemble import EnsembleError, seed_name, train_seeds
from neme.evaluation.fidelity import class_fd, fit_gaussian, frechet_distance
from neme.evaluation.policies.episodes import Episode
from neme.evaluation.policies.feedback import JointController
from neme.evaluation.policies.modeling import XBGPolicy
from neme.evaluation.policies.observations import ObservationSpec
from neme.evaluation.policies.rollout import autoregressive_rollout
from neme.evaluation.scoring import ALL, AVERAGE, SCORES_DIR, score_policy
from neme.io.rollouts import AR_ROLLOUTS_DIR, ROLLOUTS_DIR, load_policy, write_rollout
from neme.workspace import Workspace


@pytest.fixture(scope="module")
def recs(eval_root):
    return Workspace(eval_root).read_split("test")


@pytest.fixture(scope="module")
def predictor(eval_root):
    return Predictor.from_checkpoint(eval_root / "neme" / "lstm_L32")


@pytest.fixture(scope="module")
def noisy(eval_root, recs, predictor):
    policy = load_policy(eval_root / "policies" / "noisy")
    return policy, score_policy(policy, recs, predictor, cache=False, progress=False)


def _table2_mean(at, column):
    values = [at.loc[c, column] for c in TABLE2_CLASSES if at.loc[c, column] is not None]
    values = [v for v in values if not np.isnan(v)]
    return np.mean(values)


# ------------------------------------------------------------------ soft NeME
def test_soft_neme_is_the_mean_probability_of_the_intended_behaviour(noisy, recs, predictor):
    policy, scores = noisy
    at = scores.at("epoch_02")
    intended, label = [], []
    for rec in recs:  # directly with the predictor, on the driven recordings
        driven = policy.load_rollout("epoch_02", rec.meta.id).to_recording(rec)
        labels = rec.frame_labels()
        ends = window_ends(labels, predictor.window, 1, predictor.boundary)
        probs = predictor.predict_proba(driven.features(list(predictor.features)))
        intended.append(probs[ends, labels[ends]])
        label.append(labels[ends])
    intended, label = np.concatenate(intended).astype(np.float64), np.concatenate(label)
    for i, name in enumerate(NAMES):
        mine = intended[label == i]
        if len(mine) == 0:
            assert at.loc[name, "p_intended"] is None or np.isnan(at.loc[name, "p_intended"])
            continue
        assert at.loc[name, "p_intended"] == pytest.approx(100 * mine.mean(), rel=1e-5)
        nll = -np.log(np.clip(mine, 1e-12, None)).mean()
        assert at.loc[name, "nll"] == pytest.approx(nll, rel=1e-5)
    for column in ("p_intended", "nll"):
        assert at.loc[AVERAGE, column] == pytest.approx(_table2_mean(at, column))


# ------------------------------------------------------------------ CI-MSE
def test_ci_mse_on_a_hand_made_case_counts_only_the_frames_of_cued_behaviours():
    classes = ("still", "wave", "shake")
    labels = np.array([0, 0, 1, 1, 1, -1, 2, 0])
    ref = np.zeros((8, 3))
    pred = np.arange(24, dtype=float).reshape(8, 3) / 10
    scale = np.array([1.0, 2.0, np.inf])  # the third dimension does not vary: left out
    sums, counts = ci_sums(pred, ref, labels, scale, classes)
    assert counts.tolist() == [0, 3, 1]
    for k, frames in ((1, [2, 3, 4]), (2, [6])):
        expected = np.mean([(pred[f, 0] ** 2 + (pred[f, 1] / 2) ** 2) / 2 for f in frames])
        assert sums[k] / counts[k] == pytest.approx(expected)
    assert action_scale([np.c_[np.arange(4.0), np.ones(4)]]).tolist() == [
        pytest.approx(np.std(np.arange(4.0))),
        np.inf,
    ]


def test_ci_mse_is_zero_for_the_replay_and_grows_with_the_policy_noise(eval_root, recs, noisy):
    _, scores = noisy
    oracle = score_policy(
        load_policy(eval_root / "policies" / "oracle"), recs, scores.neme["path"], cache=False,
        progress=False,
    )  # fmt: skip
    at = oracle.at("replay")
    assert at.loc["still", "ci_mse"] is None or np.isnan(at.loc["still", "ci_mse"])
    assert at.loc[AVERAGE, "ci_mse"] == pytest.approx(0.0, abs=1e-12)
    table = scores.per_checkpoint()
    assert np.all(np.diff(table["ci_mse"]) > 0), table["ci_mse"]
    # the embeddings of a replay are those of the teleoperation: FD ~ 0
    assert at.loc[AVERAGE, "fd"] == pytest.approx(0.0, abs=1e-6)


# ------------------------------------------------------------------ FD
def test_frechet_distance_matches_the_closed_form_of_diagonal_covariances():
    rng = np.random.default_rng(3)
    mu1, mu2 = rng.normal(size=5), rng.normal(size=5)
    d1, d2 = rng.uniform(0.1, 2, 5), rng.uniform(0.1, 2, 5)
    expected = np.sum((mu1 - mu2) ** 2) + np.sum(d1 + d2 - 2 * np.sqrt(d1 * d2))
    got = frechet_distance(mu1, np.diag(d1), mu2, np.diag(d2))
    assert got == pytest.approx(expected, rel=1e-9)
    # a full covariance against scipy's square root of the product
    a = rng.normal(size=(5, 5))
    s1, s2 = a @ a.T + np.eye(5), np.diag(d2)
    ref = np.sum((mu1 - mu2) ** 2) + np.trace(s1 + s2 - 2 * np.real(linalg.sqrtm(s1 @ s2)))
    assert frechet_distance(mu1, s1, mu2, s2) == pytest.approx(ref, rel=1e-9)


def test_fd_of_identical_sets_is_zero_and_needs_two_windows_per_class():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(40, 6))
    y = np.repeat([0, 1], 20)
    y[0] = 2  # class 2 has a single window
    fd = class_fd(x, y, x, y, ("a", "b", "c"))
    assert fd["a"] == pytest.approx(0.0, abs=1e-8) and fd["b"] == pytest.approx(0.0, abs=1e-8)
    assert fd["c"] is None
    shifted = class_fd(x + 1.0, y, x, y, ("a", "b", "c"))
    assert shifted["b"] == pytest.approx(6.0, rel=1e-6)  # |mu1 - mu2|^2 = 6 * 1^2
    mu, cov = fit_gaussian(x, ridge=0.0)
    np.testing.assert_allclose(cov, np.cov(x.T))


# ------------------------------------------------------------------ autoregressive rollouts
class _Stub(torch.nn.Module):
    """A policy network stub: a function of the last frame of each window."""

    def __init__(self, fn):
        super().__init__()
        self.fn = fn

    def forward(self, x):
        return self.fn(x[:, -1].double()).float()


def _stub_policy(fn, horizon=10, window=16):
    spec = ObservationSpec("full")
    return XBGPolicy(
        _Stub(fn),
        spec,
        Normalizer.identity(spec.num_features),
        Normalizer.identity(24),
        window,
        horizon,
    )


def _episode(horizon=10, frames=200):
    """A smooth teleoperation within the joint limits whose human 'announces' the action
    ``horizon`` frames ahead in its first 24 keypoint coordinates."""
    ctl = JointController.synthetic()
    t = np.arange(frames) / 10.0
    mid = (ctl.lower + ctl.upper) / 2
    joints = mid + 0.3 * np.sin(2 * np.pi * 0.4 * t[:, None] + np.arange(21))
    actions = np.c_[joints, np.zeros((frames, 3))]
    obs = np.zeros((frames, ObservationSpec("full").num_features))
    obs[:, :24] = actions[np.minimum(np.arange(frames) + horizon, frames - 1)]
    obs[:, 45:66] = joints
    return Episode("stub", 1.7e9 + t, obs, actions), ctl


def test_autoregressive_rollout_of_a_teleoperation_replay_lags_it_by_the_controller_only():
    ep, ctl = _episode()
    policy = _stub_policy(lambda last: last[:, :24])
    ar = autoregressive_rollout(policy, ep, ctl)
    open_loop = policy.predict_from_observations(ep.observations)
    np.testing.assert_allclose(ar.actions, open_loop, atol=1e-6)
    np.testing.assert_allclose(ar.actions[10:], ep.actions[10:], atol=1e-6)
    # the joints follow the targets within one frame's worth of controller lag
    lag = np.abs(ar.joints[20:] - ar.actions[20:, :21]).max()
    step = np.abs(np.diff(ep.actions[:, :21], axis=0)).max()
    assert lag < 0.25 * step, (lag, step)
    assert np.all(np.isfinite(ar.currents))


def test_autoregressive_rollout_of_a_constant_policy_holds_the_joints_there():
    ep, ctl = _episode()
    const = np.r_[(0.7 * ctl.lower + 0.3 * ctl.upper), np.zeros(3)]
    policy = _stub_policy(lambda last: torch.from_numpy(np.tile(const, (len(last), 1))))
    ar = autoregressive_rollout(policy, ep, ctl)
    np.testing.assert_allclose(ar.actions, np.tile(const, (len(ep.actions), 1)), atol=1e-6)
    # joints reach the constant and stay; the currents settle
    np.testing.assert_allclose(ar.joints[60:], np.tile(const[:21], (140, 1)), atol=1e-6)
    assert np.abs(np.diff(ar.currents[150:], axis=0)).max() < 1e-6


def test_autoregressive_rollout_feeds_the_policy_its_own_joints():
    ep, ctl = _episode()
    hold = lambda last: torch.cat([last[:, 45:66], torch.zeros(len(last), 3, dtype=last.dtype)], 1)
    policy = _stub_policy(hold)  # commands the joints it observes
    ar = autoregressive_rollout(policy, ep, ctl)
    open_loop = policy.predict_from_observations(ep.observations)
    np.testing.assert_allclose(ar.joints, np.tile(ep.actions[0, :21], (200, 1)), atol=1e-9)
    assert np.abs(open_loop[50:, :21] - ep.actions[40:-10, :21]).max() < 1e-6  # replays


def _copy_policy(eval_root, tmp_path, name="noisy"):
    dst = tmp_path / name
    # without the cache other tests may have written into the shared data root
    shutil.copytree(eval_root / "policies" / name, dst, ignore=shutil.ignore_patterns("scores"))
    return dst


def test_autoregressive_scores_come_from_rollouts_ar_and_the_cache_keeps_them_apart(
    eval_root, tmp_path, recs, predictor, noisy
):
    pdir = _copy_policy(eval_root, tmp_path)
    shutil.copytree(pdir / ROLLOUTS_DIR, pdir / AR_ROLLOUTS_DIR)  # AR rollouts = open-loop ones
    policy = load_policy(pdir)
    plain = score_policy(policy, recs, predictor, progress=False, autoregressive=False)
    assert plain.timing["scored"] == 3 and "mA_ar" not in plain.rows
    ar = score_policy(policy, recs, predictor, progress=False)  # rollouts_ar/ is there
    assert ar.timing["scored"] == 3  # another computation: not read from the cache
    rows = ar.rows.set_index(["checkpoint", "behaviour"])
    for a, b in (("mA", "mA_ar"), ("mF1", "mF1_ar"), ("dtw", "dtw_ar")):
        np.testing.assert_allclose(
            rows[a].astype(float).to_numpy(), rows[b].astype(float).to_numpy(), equal_nan=True
        )
    again = score_policy(policy, recs, predictor, progress=False, autoregressive=True)
    assert again.timing["cached"] == 3
    # a changed AR rollout is scored again
    rid = recs[0].meta.id
    ro = policy.load_rollout("epoch_01", rid, AR_ROLLOUTS_DIR)
    write_rollout(
        policy.rollout_paths("epoch_01", AR_ROLLOUTS_DIR)[rid],
        dataclasses.replace(ro, actions=ro.actions + 0.05),
    )
    changed = score_policy(policy, recs, predictor, progress=False, autoregressive=True)
    assert changed.timing["scored"] == 1 and changed.timing["cached"] == 2


def test_a_cache_of_the_previous_format_is_scored_again(eval_root, tmp_path, recs, predictor):
    pdir = _copy_policy(eval_root, tmp_path)
    policy = load_policy(pdir)
    first = score_policy(policy, recs, predictor, progress=False)
    data = json.loads(first.cache_path.read_text())
    data["version"] = 1  # the format before the study's columns
    for entry in data["checkpoints"].values():
        for row in entry["rows"]:
            for column in ("p_intended", "nll", "ci_mse", "fd"):
                row.pop(column, None)
    first.cache_path.write_text(json.dumps(data))
    again = score_policy(policy, recs, predictor, progress=False)
    assert again.timing["scored"] == 3
    assert again.per_checkpoint()["p_intended"].notna().all()
    assert (pdir / SCORES_DIR).is_dir()


# ------------------------------------------------------------------ ensemble
def test_ensemble_mf1_averages_the_probabilities_of_the_members(
    eval_root, tmp_path, recs, predictor, noisy
):
    from conftest import write_untrained_neme

    policy, scores = noisy
    same = score_policy(policy, recs, predictor, cache=False, progress=False, ensemble=[predictor])
    np.testing.assert_allclose(
        same.rows["mF1_ens"].astype(float), same.rows["mF1"].astype(float), equal_nan=True
    )
    other_dir = write_untrained_neme(tmp_path, recs, hidden=12)  # other weights, same windows
    other = Predictor.from_checkpoint(other_dir)
    ens = score_policy(policy, recs, predictor, cache=False, progress=False, ensemble=[other])
    y, pred = [], []
    for rec in recs:
        driven = policy.load_rollout("epoch_03", rec.meta.id).to_recording(rec)
        labels = rec.frame_labels()
        ends = window_ends(labels, predictor.window, 1, predictor.boundary)
        feats = driven.features(list(predictor.features))
        mean = (predictor.predict_proba(feats)[ends] + other.predict_proba(feats)[ends]) / 2
        y.append(labels[ends])
        pred.append(mean.argmax(1))
    report = classification_report(np.concatenate(y), np.concatenate(pred), predictor.classes)
    at = ens.at("epoch_03")
    f1 = [report["per_class_f1"][c] for c in TABLE2_CLASSES]
    f1 = [100 * v for v in f1 if v is not None]
    assert at.loc[AVERAGE, "mF1_ens"] == pytest.approx(np.mean(f1))
    assert at.loc[ALL, "mF1_ens"] == pytest.approx(100 * report["macro_f1"])


def test_ensemble_members_must_read_the_same_windows(eval_root, tmp_path, recs, noisy):
    from neme.classifier.models import ModelConfig, build_model, save_checkpoint

    policy, scores = noisy
    actions = np.concatenate([r.action for r in recs])
    config = ModelConfig("lstm", hidden=8, window=12)
    folder = save_checkpoint(
        tmp_path / "neme" / "other",
        build_model(config, seed=1),
        config,
        {
            "features": list(Predictor.from_checkpoint(scores.neme["path"]).features),
            "window": 12,
            "behaviours": list(NAMES),
            "normalisation": Normalizer(actions.mean(0), actions.std(0) + 1e-3).to_dict(),
            "boundary": "keep",
        },
    )
    with pytest.raises(EnsembleError, match="12 frames"):
        score_policy(policy, recs, scores.neme["path"], cache=False, progress=False,
                     ensemble=[folder])  # fmt: skip


def test_train_seeds_trains_the_same_run_with_other_seeds(small_dataset, tmp_path):
    from neme.classifier.models import ModelConfig
    from neme.classifier.models.checkpoint import read_checkpoint_config
    from neme.classifier.train import TrainConfig

    root = tmp_path / "data"
    shutil.copytree(small_dataset, root)
    config = TrainConfig(ModelConfig("lstm", hidden=8, window=8), epochs=1, stride=8, seed=0)
    folders = train_seeds(root, (1, 2), config=config, progress=False)
    assert [f.name for f in folders] == [seed_name("lstm_L32", 1), seed_name("lstm_L32", 2)]
    seeds = [read_checkpoint_config(f).classifier.training.config.seed for f in folders]
    assert seeds == [1, 2]
    weights = [read_checkpoint_config(f).weights.sha256 for f in folders]
    assert weights[0] != weights[1]
    assert train_seeds(root, (1,), config=dataclasses.replace(config, lr=1.0)) == folders[:1]
