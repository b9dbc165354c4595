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
"""

from __future__ import annotations

import os
from pathlib import Path

from neme.classifier.train import deterministic_torch
from neme.evaluation.policies.episodes import _split_entries, read_episodes
from neme.evaluation.policies.errors import PolicyError
from neme.evaluation.policies.modeling import CHECKPOINTS_DIR, XBGPolicy
from neme.io.rollouts import MANIFEST, ROLLOUTS_DIR, Rollout, load_policy, write_rollout

__all__ = ["rollout_policy"]


def rollout_policy(
    policy_dir: str | os.PathLike,
    dataset_root: str | os.PathLike,
    split: str = "test",
    progress: bool = True,
    *,
    overwrite: bool = False,
    threads: int | None = 1,
    batch_size: int = 4096,
) -> list[Path]:
    """Write ``rollouts/<checkpoint>/<recording id>.npz`` for every checkpoint of a policy
    and every recording of a split; existing rollouts are kept unless ``overwrite``.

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
    target = {
        (c, r["id"]): pdir / ROLLOUTS_DIR / c / f"{r['id']}.npz"
        for c in checkpoints
        for r in entries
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
