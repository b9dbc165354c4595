"""Offline open-loop rollouts of a trained policy: one file per checkpoint and recording.

Example:
    >>> from neme.evaluation.policies.rollout import rollout_policy
    >>> paths = rollout_policy("data/demo/policies/xbg", "data/demo", split="test")  # doctest: +SKIP
    >>> paths[0].parent.name, paths[0].name                                         # doctest: +SKIP
    ('epoch_01', 's07_session1.npz')

Every checkpoint of a policy folder replays the recorded observations of every recording of a
split (:meth:`~neme.evaluation.policies.modeling.XBGPolicy.predict_from_observations`: the
action of frame ``t`` is predicted from the window ending at ``t - horizon``); the rollout is
aligned to the recording's timestamps and written to
``<policy>/rollouts/<checkpoint>/<recording id>.npz`` (:func:`neme.io.rollouts.write_rollout`).

**Autoregressive** rollouts (``rollout_policy(..., autoregressive=True)``, written to
``<policy>/rollouts_ar/``, same format; :func:`autoregressive_rollout`) are still offline, but
the robot's side of the observation is the policy's own: the recorded human is replayed (no
referee, nobody reacts), while the joints and motor currents the policy observes come from
its previous actions, tracked by the bench's joint controller and turned into currents by the
synthetic world's motor model (:mod:`~neme.evaluation.policies.feedback`). Frame 0 is the
recording's; the action of frame ``t >= 1`` (predicted, as in open loop, from the window
ending at ``t - horizon``) is tracked for one frame from the state of frame ``t - 1``, which
gives the joints and currents of frame ``t``. Predictions are made ``horizon`` frames at a
time: each needs observations up to ``horizon`` frames back only.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from neme.classifier.train import deterministic_torch
from neme.evaluation.policies.episodes import Episode, _split_entries, read_episodes
from neme.evaluation.policies.errors import PolicyError
from neme.evaluation.policies.feedback import JointController, MotorCurrents
from neme.evaluation.policies.modeling import CHECKPOINTS_DIR, XBGPolicy
from neme.evaluation.policies.processing import unnormalise
from neme.io.rollouts import (
    AR_ROLLOUTS_DIR,
    MANIFEST,
    ROLLOUTS_DIR,
    Rollout,
    load_policy,
    write_rollout,
)

__all__ = ["FeedbackRollout", "autoregressive_rollout", "rollout_policy"]


@dataclass(frozen=True)
class FeedbackRollout:
    """An autoregressive rollout: the actions, and the joints and currents they led to.

    Attributes:
        actions: (T, 24) the policy's actions (what the rollout file holds).
        joints: (T, 21) the joints the controller reached, observed by the policy.
        currents: (T, 8) the modelled motor currents, observed by the policy.
    """

    actions: np.ndarray
    joints: np.ndarray
    currents: np.ndarray


def autoregressive_rollout(
    policy: XBGPolicy, episode: Episode, controller: JointController | None = None
) -> FeedbackRollout:
    """The autoregressive offline rollout of ``policy`` on one recording (module docstring).

    >>> # autoregressive_rollout(XBGPolicy.from_checkpoint(ck), episode).actions.shape

    ``controller`` defaults to :meth:`JointController.synthetic` at 10 Hz, 10 sub-steps.
    The first joints are the recording's (its action at frame 0).
    """
    ctl = controller or JointController.synthetic()
    names = policy.observation.feature_names()
    jcols = np.array([i for i, n in enumerate(names) if n.startswith("joints.")], dtype=np.int64)
    ccols = np.array([i for i, n in enumerate(names) if n.startswith("currents.")], dtype=np.int64)
    obs = np.array(episode.observations, dtype=np.float64)
    T, h, S = len(obs), max(policy.horizon, 1), ctl.substeps
    actions = np.empty((T, 24))
    joints, currents = np.empty((T, 21)), np.empty((T, 8))
    motor = MotorCurrents(ctl.rate_hz * S)
    q = np.clip(np.asarray(episode.actions[0, :21], np.float64), ctl.lower, ctl.upper)
    qd = np.zeros_like(q)
    joints[0] = q
    currents[0] = motor.extend(np.repeat(q[None], S, 0), np.zeros((S, 21)), S)[-1]
    jsel, csel = _obs_index(names, jcols, "joints."), _obs_index(names, ccols, "currents.")
    obs[0, jcols], obs[0, ccols] = joints[0, jsel], currents[0, csel]
    z = np.asarray(policy.observation_norm(obs), dtype=np.float32)  # rows settle block by block
    # the frames of the window ending at frame e, frame 0 repeated before it (OpenLoopWindows)
    span = np.arange(1 - policy.window, 1)
    policy.model.eval()
    for a in range(0, T, h):
        b = min(a + h, T)
        sources = np.maximum(np.arange(a, b) - policy.horizon, 0)  # all < max(a, 1): settled
        frames = np.maximum(sources[:, None] + span, 0)
        with torch.no_grad():
            out = policy.model(torch.from_numpy(z[frames])).numpy()
        actions[a:b] = unnormalise(policy.action_norm, out)
        poses, vels = [], []
        for t in range(max(a, 1), b):
            q, qd, qs, vs = ctl.step(q, qd, actions[t, :21])
            joints[t] = q
            poses.append(qs)
            vels.append(vs)
        if poses:
            first = max(a, 1)
            currents[first:b] = motor.extend(np.concatenate(poses), np.concatenate(vels), S)
        obs[a:b, jcols] = joints[a:b][:, jsel]
        obs[a:b, ccols] = currents[a:b][:, csel]
        z[a:b] = policy.observation_norm(obs[a:b])
    return FeedbackRollout(actions, joints, currents)


def _obs_index(names: list[str], cols: np.ndarray, prefix: str) -> np.ndarray:
    """Which joint (or current) each observation column ``cols`` holds."""
    from neme.recording import CURRENT_NAMES, JOINT_NAMES

    order = JOINT_NAMES if prefix == "joints." else CURRENT_NAMES
    return np.array([order.index(names[c][len(prefix) :]) for c in cols], dtype=np.int64)


def rollout_policy(
    policy_dir: str | os.PathLike,
    dataset_root: str | os.PathLike,
    split: str = "test",
    progress: bool = True,
    *,
    overwrite: bool = False,
    threads: int | None = 1,
    batch_size: int = 4096,
    autoregressive: bool = False,
) -> list[Path]:
    """Write ``rollouts/<checkpoint>/<recording id>.npz`` for every checkpoint of a policy
    and every recording of a split; existing rollouts are kept unless ``overwrite``.
    ``autoregressive``: the autoregressive rollouts instead, in ``rollouts_ar/``
    (:func:`autoregressive_rollout`).

    >>> # rollout_policy("data/demo/policies/xbg", "data/demo", split="test")[0].name
    >>> # 's07_session1.npz'

    Returns:
        The rollout files of every (checkpoint, recording) pair, written now or before.

    Raises:
        PolicyError: an unknown split or one without recordings, a checkpoint that is not a
            policy's.
        ObservationError: a recording without the human's skeleton.
    """
    from tqdm.auto import tqdm

    pdir, root = Path(policy_dir), Path(dataset_root)
    checkpoints = list(load_policy(pdir).checkpoint_names)
    if not checkpoints:
        raise PolicyError(f"policy {pdir} lists no checkpoint in its {MANIFEST}")
    entries = _split_entries(root, split)
    if not entries:
        raise PolicyError(f"dataset {root} has no recording in its {split} split")
    folder = AR_ROLLOUTS_DIR if autoregressive else ROLLOUTS_DIR
    target = {
        (c, r["id"]): pdir / folder / c / f"{r['id']}.npz" for c in checkpoints for r in entries
    }
    todo = [k for k, p in target.items() if overwrite or not p.exists()]
    if todo:
        needed = {rid for _, rid in todo}
        spec = XBGPolicy.from_checkpoint(pdir / CHECKPOINTS_DIR / todo[0][0]).observation
        episodes = {
            e.id: e
            for e in read_episodes(
                root, [r for r in entries if r["id"] in needed], spec, f"reading {split}", progress
            )
        }
        bar = tqdm(
            total=len(todo),
            desc=f"rollouts {pdir.name}",
            unit="rollout",
            disable=not progress,
            leave=False,
        )
        with deterministic_torch(threads):
            for c in checkpoints:
                mine = [rid for cc, rid in todo if cc == c]
                if not mine:
                    continue
                policy = XBGPolicy.from_checkpoint(pdir / CHECKPOINTS_DIR / c)
                if policy.observation != spec:
                    raise PolicyError(
                        f"{pdir}: checkpoint {c} observes {policy.observation}, "
                        f"unlike {todo[0][0]} ({spec}); retrain the policy"
                    )
                for rid in mine:
                    ep = episodes[rid]
                    if autoregressive:
                        actions = autoregressive_rollout(policy, ep).actions
                    else:
                        actions = policy.predict_from_observations(ep.observations, batch_size)
                    write_rollout(
                        target[(c, rid)],
                        Rollout(
                            ep.id,
                            ep.timestamps,
                            actions,
                            policy=policy.name or pdir.name,
                            checkpoint=c,
                        ),
                    )
                    bar.update()
        bar.close()
    return list(target.values())
