"""The closed-loop world: stepping, actuation, observations, the human's reactions, policies."""

from __future__ import annotations

import numpy as np
import pytest

from neme.bench import BenchConfig, BenchWorld, ReplayPolicy, RestPolicy, make_trials
from neme.bench.policy import XBGAdapter, load_bench_policy
from neme.evaluation.policies import ObservationSpec
from neme.synth import MAX_JOINT_ACCELERATION, MAX_JOINT_VELOCITY, draw_subject

SUBJECT = draw_subject(1, seed=0)


def world(behaviours, seconds=None, trials=1, **kw):
    cfg = BenchConfig(seconds=seconds or {}, **kw)
    return BenchWorld(make_trials([SUBJECT], behaviours, trials, seed=3), cfg)


class ConstantPolicy:
    """Holds the initial pose, walks with a constant command."""

    def __init__(self, walking=(0.0, 0.0, 0.0), joints=None):
        self.window, self.observation = 1, ObservationSpec("full")
        self.walking, self.joints = np.asarray(walking, float), joints

    def reset(self, n_trials, seed, trials=None):
        self.pose = np.stack([p.actions[0, :21] for p in trials])

    def act(self, windows):
        q = self.pose if self.joints is None else np.broadcast_to(self.joints, self.pose.shape)
        return np.concatenate([q, np.tile(self.walking, (len(q), 1))], axis=1)


def test_the_world_is_deterministic_for_a_seed():
    a = world(["wave", "pick"], {"wave": 4.0, "pick": 4.0}).run(ReplayPolicy())
    b = world(["wave", "pick"], {"wave": 4.0, "pick": 4.0}).run(ReplayPolicy())
    for x, y in zip(a, b):
        assert np.array_equal(x.joints, y.joints) and np.array_equal(x.human_hands, y.human_hands)
        assert np.array_equal(x.box, y.box, equal_nan=True) and x.events == y.events


def test_the_rest_policy_never_moves_and_walking_zero_keeps_the_base_still():
    w = world(["still", "wave"], {"still": 3.0, "wave": 3.0})
    for ep in w.run(RestPolicy()):
        assert np.allclose(ep.joints, ep.joints[0], atol=1e-12)
        assert np.all(ep.base == 0.0)
        assert np.all(np.isnan(ep.box)) and not ep.held.any()


def test_the_joint_controller_respects_velocity_and_acceleration_limits_and_joint_limits():
    w = world(["still"], {"still": 3.0})
    far = np.full(21, 10.0)  # far beyond every upper limit
    eps = w.run(ConstantPolicy(joints=far))
    q = eps[0].joints
    v = np.diff(q, axis=0) * 10.0
    a = np.diff(v, axis=0) * 10.0
    assert np.abs(v).max() <= MAX_JOINT_VELOCITY + 1e-9
    assert np.abs(a).max() <= MAX_JOINT_ACCELERATION + 1e-9
    assert np.all(q <= w.upper + 1e-12) and np.allclose(q[-1], w.upper)
    assert not np.allclose(eps[0].actions[-1, :21], q[-1])  # measured is not commanded


def test_walking_forward_closes_the_distance_to_the_human():
    ep = world(["still"], {"still": 6.0}).run(ConstantPolicy(walking=(0.3, 0.0, 0.0)))[0]
    gap = ep.human_torso[:, 0] - ep.base[:, 0]
    assert ep.base[-1, 0] > 1.4 and abs(ep.base[-1, 1]) < 1e-9
    assert gap[-1] < gap[0] - 0.5


def test_a_replayed_handover_holds_the_box_and_a_rest_policy_never_does():
    w = world(["pick"], {"pick": 16.0}, trials=2)
    replay = w.run(ReplayPolicy())
    for ep in replay:
        assert ep.held.sum() / 10.0 >= 5.0
        assert "released" in [e[1] for e in ep.events]
        assert np.isfinite(ep.box).all() and ep.offered_s is not None
    rest = w.run(RestPolicy())
    for ep in rest:
        assert not ep.held.any()
        assert "kept" in [e[1] for e in ep.events] and ep.human_holds[-1]


def test_a_handshake_with_the_rest_policy_ends_with_the_human_withdrawing():
    ep = world(["shake"], {"shake": 10.0}).run(RestPolicy())[0]
    names = [e[1] for e in ep.events]
    assert "offered" in names and "withdrew" in names and "contact" not in names


def test_the_human_beckons_and_gives_up_when_the_robot_does_not_follow():
    w = world(["walk"], {"walk": 12.0})
    assert "gave_up" in [e[1] for e in w.run(RestPolicy())[0].events]
    assert "followed" in [e[1] for e in w.run(ReplayPolicy())[0].events]


@pytest.mark.parametrize("variant, features", [("full", 74), ("image2d", 59)])
def test_observations_have_the_policys_feature_count(variant, features):
    w = world(["wave", "still"], {"wave": 1.0, "still": 1.0})
    obs = w.reset(ObservationSpec(variant))
    assert obs.shape == (2, features) and np.all(np.isfinite(obs))
    w.step(w.plans_actions(0))
    assert w.observe().shape == (2, features)


def test_batched_trials_step_together():
    w = world(["still", "wave", "pick"], {"still": 2.0, "wave": 3.0, "pick": 3.0}, trials=2)
    assert w.n == 6
    eps = w.run(ReplayPolicy())
    assert [e.frames for e in eps] == [20, 20, 30, 30, 30, 30]
    assert w.payload.n == 6


def test_a_trial_is_the_same_alone_as_in_a_batch():
    # its own noise stream, and MuJoCo solving each trial's contacts on their own: splitting a
    # bench over workers or resuming part of it gives the same episodes
    trials = make_trials([SUBJECT, draw_subject(2, seed=0)], ["pick", "wave"], 2, seed=1)
    cfg = BenchConfig(seconds={"pick": 14.0, "wave": 5.0})
    together = BenchWorld(trials, cfg).run(ReplayPolicy())
    for k in (0, 3):  # a pick stepped with others, a wave
        alone = BenchWorld([trials[k]], cfg).run(ReplayPolicy())[0]
        assert np.array_equal(alone.joints, together[k].joints)
        assert np.array_equal(alone.held, together[k].held)
        np.testing.assert_allclose(alone.box, together[k].box, atol=1e-6)
    assert together[0].held.any()  # the pick was received


def test_user_policies_load_from_module_factory():
    assert isinstance(load_bench_policy("neme.bench.policy:RestPolicy"), RestPolicy)


@pytest.mark.slow
def test_the_baseline_adapter_runs_on_the_worlds_observations(small_dataset, tmp_path):
    from neme.evaluation.policies import PolicyConfig, train_policy

    config = PolicyConfig("image2d", epochs=1, hidden=8, window=4, horizon=2, seed=0)
    entries = train_policy(small_dataset, tmp_path / "xbg", config, progress=False)
    policy = XBGAdapter.from_checkpoint(entries[-1]["path"])
    assert policy.observation.num_features == 59
    eps = world(["wave"], {"wave": 2.0}).run(policy)
    assert eps[0].actions.shape == (20, 24) and np.all(np.isfinite(eps[0].actions))
    assert isinstance(load_bench_policy(tmp_path / "xbg"), XBGAdapter)
