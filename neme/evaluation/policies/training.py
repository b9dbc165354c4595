"""Training a policy with a checkpoint per epoch, and the paper's two baselines.

Example:
    >>> from neme.evaluation.policies.configuration import PolicyConfig
    >>> from neme.evaluation.policies.training import build_baselines, train_policy
    >>> config = PolicyConfig(variant="full", epochs=12, seed=0)
    >>> entries = train_policy("data/demo", "data/demo/policies/xbg", config)   # doctest: +SKIP
    >>> [e["name"] for e in entries][:2]                                        # doctest: +SKIP
    ['epoch_01', 'epoch_02']
    >>> sorted(build_baselines("data/demo", "data/demo"))                       # doctest: +SKIP
    ['xbg', 'xbg_rgb']

Protocol (:class:`~neme.evaluation.policies.configuration.PolicyConfig`, the paper's defaults):

- input: the window of ``window`` = 16 frames ``[t - 15, t]`` at 10 Hz; target: the action at
  ``t + horizon`` (``horizon`` = 10 frames, 1 s ahead). Training windows lie inside one
  recording, are complete (no padding) and have their target inside the recording
  (:class:`~neme.evaluation.policies.processing.TrainingWindows`);
- observations and actions are normalised (per-feature mean/std) with statistics of the
  training split's frames; both normalisers are stored in every checkpoint;
- loss: mean squared error on normalised actions (a model that always predicts the training
  mean scores about 1; that score is stored as ``baseline_loss``);
- Adam with default betas and no weight decay, ``lr`` = 5e-4, batch 64, 12 epochs, a
  checkpoint after every epoch (``checkpoints/epoch_NN``) with the epoch's training loss (mean
  over its batches) and its validation loss (the same loss over every validation window);
- deterministic for a seed: initial weights, shuffling, deterministic algorithms and a fixed
  thread count (:func:`neme.classifier.train.deterministic_torch`); wall-clock times stay out of the
  files, so the same data and config give the same bytes.

Layout of a policy folder (``<data root>/policies/<name>/``, see :mod:`neme.io.rollouts`)::

    policy.json                       name, description, observation, training, checkpoints
    checkpoints/epoch_NN/             model.safetensors + config.json (neme.classifier.models checkpoint)
    rollouts/epoch_NN/<recording>.npz one rollout per checkpoint and recording
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import shutil
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from neme.classifier.models import build_model
from neme.classifier.train import deterministic_torch, epoch_bar, train_epoch
from neme.evaluation.policies.configuration import BASELINES, PolicyConfig
from neme.evaluation.policies.episodes import _split_entries, dataset_identity, read_episodes
from neme.evaluation.policies.errors import PolicyError, PolicyExistsError
from neme.evaluation.policies.modeling import (
    CHECKPOINTS_DIR,
    ROLLOUT_RULE,
    TARGET_RULE,
    checkpoint_name,
    save_policy_checkpoint,
)
from neme.evaluation.policies.observations import VARIANTS
from neme.evaluation.policies.processing import TrainingWindows, fit_normalisers
from neme.evaluation.policies.rollout import rollout_policy
from neme.io.rollouts import (
    MANIFEST,
    POLICIES_DIR,
    ROLLOUTS_DIR,
    load_policy,
    write_policy_manifest,
)
from neme.recording import ACTION_NAMES, CANONICAL_RATE_HZ

__all__ = [
    "build_baselines",
    "ensure_policy",
    "policy_differences",
    "train_policy",
    "validation_loss",
]

log = logging.getLogger(__name__)

#: The paper's run, the default of :func:`train_policy`.
_PAPER_CONFIG = PolicyConfig()


def validation_loss(model: nn.Module, windows: TrainingWindows, batch_size: int = 4096) -> float:
    """The mean squared error of ``model`` over every window and action, in eval mode."""
    model.eval()
    total = 0.0
    with torch.no_grad():
        for a in range(0, len(windows), batch_size):
            x, y = windows.batch(np.arange(a, min(a + batch_size, len(windows))))
            total += float(((model(x) - y).double() ** 2).sum())
    return total / (len(windows) * len(ACTION_NAMES))


def _prefix(frames: int, fraction: float) -> int:
    """The frames of a recording that ``data_fraction`` keeps: the first ``ceil(f * T)``."""
    return min(frames, math.ceil(round(fraction * frames, 6)))


def _holds_policy(out: Path) -> bool:
    ckpts = out / CHECKPOINTS_DIR
    return (out / MANIFEST).exists() or (ckpts.is_dir() and any(ckpts.iterdir()))


def _check_out_dir(out: Path, overwrite: bool) -> None:
    if _holds_policy(out) and not overwrite:
        what = MANIFEST if (out / MANIFEST).exists() else f"{CHECKPOINTS_DIR}/"
        raise PolicyExistsError(
            f"{out} already holds a policy ({what}); choose another folder "
            "or pass overwrite=True to retrain it (its checkpoints and "
            "rollouts are then replaced)"
        )


def _clear_out_dir(out: Path) -> None:
    """Remove a previous policy's manifest, checkpoints and rollouts (nothing else)."""
    if (out / MANIFEST).exists():
        (out / MANIFEST).unlink()
    for sub in (CHECKPOINTS_DIR, ROLLOUTS_DIR):
        if (out / sub).is_dir():
            shutil.rmtree(out / sub)
    out.mkdir(parents=True, exist_ok=True)


def train_policy(
    dataset_root: str | os.PathLike,
    out_dir: str | os.PathLike,
    config: PolicyConfig = _PAPER_CONFIG,
    progress: bool = True,
    *,
    name: str | None = None,
    description: str | None = None,
    threads: int | None = 1,
    overwrite: bool = False,
) -> list[dict[str, Any]]:
    """Train a policy on a dataset folder; write a checkpoint per epoch and ``policy.json``.

    >>> # train_policy("data/demo", "data/demo/policies/xbg", PolicyConfig("full"))[-1]
    >>> # {'name': 'epoch_12', 'epoch': 12, 'train_loss': 0.08, 'val_loss': 0.21, ...}

    Args:
        dataset_root: a dataset folder (``dataset.json`` + ``recordings/``); the train split
            is fitted, the validation split scored after every epoch.
        out_dir: the policy folder (``<data root>/policies/<name>``).
        config: the run (:class:`~neme.evaluation.policies.configuration.PolicyConfig`).
        progress: show progress bars (reading, epochs with their losses).
        name: the policy's name in ``policy.json`` (default: the folder's name).
        description: a sentence for ``policy.json`` (default: the variant's description).
        threads: torch threads while training (fixed, for reproducibility).
        overwrite: replace a policy already in ``out_dir`` (checkpoints and rollouts).

    Returns:
        One dict per checkpoint, by epoch: ``name``, ``epoch``, ``train_loss``, ``val_loss``,
        ``path`` (the checkpoint folder) and ``seconds`` (the epoch's wall time).

    Raises:
        PolicyExistsError: ``out_dir`` holds a policy and ``overwrite`` is false.
        PolicyError: a split without recordings or windows, a recording not at 10 Hz.
        ObservationError: a recording without the human's skeleton (named in the message).
    """
    from neme.workspace import Workspace

    root, out = Path(dataset_root), Path(out_dir)
    name = name or out.name
    spec = config.observation
    ws_manifest = Workspace(root).manifest
    manifest = {
        "seed": ws_manifest.synthetic.seed if ws_manifest.synthetic is not None else None,
        "splits": ws_manifest.splits,
    }
    entries = {s: _split_entries(root, s) for s in ("train", "validation")}
    for s, e in entries.items():
        if not e:
            raise PolicyError(f"dataset {root} has no recording in its {s} split")
    _check_out_dir(out, overwrite)
    episodes = {
        s: read_episodes(root, e, spec, f"reading {s}", progress) for s, e in entries.items()
    }
    # data_fraction: the first ceil(fraction * T) frames of each training recording
    kept = {
        s: [_prefix(len(e.actions), config.data_fraction if s == "train" else 1.0) for e in v]
        for s, v in episodes.items()
    }
    obs = {s: [e.observations[:k] for e, k in zip(v, kept[s])] for s, v in episodes.items()}
    act = {s: [e.actions[:k] for e, k in zip(v, kept[s])] for s, v in episodes.items()}
    obs_norm, act_norm = fit_normalisers(obs["train"], act["train"])
    windows = {
        s: TrainingWindows.build(
            obs[s],
            act[s],
            config.window,
            config.horizon,
            obs_norm,
            act_norm,
            config.stride if s == "train" else 1,
        )
        for s in ("train", "validation")
    }
    for s, w in windows.items():
        if len(w) == 0:
            part = (
                f"the first {config.data_fraction:g} of each recording of "
                if s == "train" and config.data_fraction < 1
                else ""
            )
            raise PolicyError(
                f"{part}the {s} split of {root} has no window of {config.window} "
                f"frames with a target {config.horizon} frames later; use "
                "longer recordings, a larger data_fraction or a shorter window/horizon"
            )
    identity = dataset_identity(root, manifest, {s: [e.id for e in v] for s, v in episodes.items()})
    _clear_out_dir(out)  # only now that the data are known to be usable
    baseline = {s: w.baseline_loss() for s, w in windows.items()}
    model_config = config.model_config()
    common = {
        "policy": name,
        "variant": config.variant,
        "observation": spec.to_dict(),
        "features": spec.feature_names(),
        "actions": list(ACTION_NAMES),
        "window": config.window,
        "horizon": config.horizon,
        "rate_hz": CANONICAL_RATE_HZ,
        "target": TARGET_RULE,
        "rollout": ROLLOUT_RULE,
        "normalisation": {
            "observation": {**obs_norm.to_dict(), "fitted_on": "train frames"},
            "action": {**act_norm.to_dict(), "fitted_on": "train frames"},
        },
        "loss": "mean squared error of normalised actions",
        "baseline_loss": baseline,
        "optimiser": config.optimiser_dict(),
        "train_config": config.to_dict(),
        "data": identity,
        "windows": {s: len(w) for s, w in windows.items()},
        "frames": {s: sum(k) for s, k in kept.items()},
        "torch": torch.__version__,
    }
    results: list[dict[str, Any]] = []
    tr = windows["train"]
    with deterministic_torch(threads):
        gen = torch.Generator().manual_seed(config.seed)
        model = build_model(model_config, seed=config.seed)
        opt = torch.optim.Adam(model.parameters(), lr=config.lr)
        loss_fn = nn.MSELoss()
        bar = epoch_bar(config.epochs, f"train {name}", progress)
        for epoch in bar:
            t0 = time.perf_counter()
            row = {
                "name": checkpoint_name(epoch),
                "epoch": epoch,
                "train_loss": train_epoch(
                    model, opt, loss_fn, tr.batch, len(tr), config.batch_size, gen
                ),
                "val_loss": validation_loss(model, windows["validation"]),
            }
            path = save_policy_checkpoint(
                out / CHECKPOINTS_DIR / row["name"], model, model_config, {**common, **row}
            )
            results.append({**row, "path": str(path), "seconds": time.perf_counter() - t0})
            bar.set_postfix(loss=f"{row['train_loss']:.3f}", val_loss=f"{row['val_loss']:.3f}")
            log.debug("%s epoch %d: %s", name, epoch, row)
        bar.close()
    write_policy_manifest(
        out,
        name,
        [{k: r[k] for k in ("name", "epoch", "train_loss", "val_loss")} for r in results],
        description=VARIANTS[config.variant] if description is None else description,
        variant=config.variant,
        observation={**spec.to_dict(), "features": spec.feature_names()},
        training={
            **config.to_dict(),
            "optimiser_settings": config.optimiser_dict(),
            "loss": common["loss"],
            "target": TARGET_RULE,
        },
        window=config.window,
        horizon=config.horizon,
        rate_hz=CANONICAL_RATE_HZ,
        actions=list(ACTION_NAMES),
        baseline_loss=baseline,
        data=identity,
    )
    return results


def build_baselines(
    dataset_root: str | os.PathLike,
    data_root: str | os.PathLike,
    progress: bool = True,
    epochs: int = 12,
    *,
    hidden: int = 64,
    layers: int = 1,
    seed: int = 0,
    split: str = "test",
    threads: int | None = 1,
    overwrite: bool = False,
    names: Sequence[str] = tuple(BASELINES),
) -> dict[str, Path]:
    """Train ``xbg`` and ``xbg_rgb`` under ``<data_root>/policies/`` and roll them out on a
    split; what already exists is kept, so calling it again is cheap.

    >>> # build_baselines("data/demo", "data/demo")
    >>> # {'xbg': PosixPath('data/demo/policies/xbg'), 'xbg_rgb': PosixPath(...)}

    Each policy is trained by :func:`ensure_policy`: one trained before with the same config
    on the same dataset is kept; one trained differently is an error unless ``overwrite``.
    Missing rollouts are written in every case. On the 64-minute demo dataset
    (about 24k training windows) each policy trains in well under a minute on one CPU thread.

    Returns:
        Policy name -> policy folder.

    Raises:
        PolicyExistsError: a policy was trained with another config or dataset (the message
            says what differs) and ``overwrite`` is false.
    """
    root = Path(dataset_root)
    out: dict[str, Path] = {}
    unknown = [n for n in names if n not in BASELINES]
    if unknown:
        raise PolicyError(f"unknown baseline(s) {unknown}; valid: {', '.join(BASELINES)}")
    for name in names:
        variant, description = BASELINES[name]
        config = PolicyConfig(
            variant=variant, epochs=epochs, hidden=hidden, layers=layers, seed=seed
        )
        pdir = Path(data_root) / POLICIES_DIR / name
        ensure_policy(
            root,
            pdir,
            config,
            progress,
            name=name,
            description=description,
            threads=threads,
            overwrite=overwrite,
        )
        rollout_policy(pdir, root, split, progress, threads=threads)
        out[name] = pdir
    return out


def ensure_policy(
    dataset_root: str | os.PathLike,
    policy_dir: str | os.PathLike,
    config: PolicyConfig = _PAPER_CONFIG,
    progress: bool = True,
    *,
    name: str | None = None,
    description: str | None = None,
    threads: int | None = 1,
    overwrite: bool = False,
) -> bool:
    """:func:`train_policy` unless ``policy_dir`` already holds this policy; returns whether
    it trained.

    >>> # ensure_policy("data/demo", "data/demo/policies/xbg", PolicyConfig("full"))
    >>> # False (trained before with this config on this dataset: kept)

    A folder with a ``policy.json`` trained with the same config (fields a policy was trained
    without take their defaults) on the same dataset, with a checkpoint for every epoch, is
    kept; one holding checkpoints without ``policy.json`` (an interrupted run) or missing
    some epoch is retrained; one trained differently is an error unless ``overwrite``.

    Raises:
        PolicyExistsError: the policy was trained with another config or dataset (the
            message says what differs) and ``overwrite`` is false.
    """
    root, pdir = Path(dataset_root), Path(policy_dir)
    if (pdir / MANIFEST).is_file():
        diffs = policy_differences(pdir, config, root)
        if diffs and not overwrite:
            raise PolicyExistsError(
                f"policy {pdir} was trained differently ({'; '.join(diffs)}); pass "
                "overwrite=True to retrain it, or remove the folder"
            )
        epochs = [checkpoint_name(e) for e in range(1, config.epochs + 1)]
        if not diffs and all(
            (pdir / CHECKPOINTS_DIR / c / "config.json").is_file() for c in epochs
        ):
            return False
    log.info("training policy %s (%s, %s)", name or pdir.name, config.variant, config.architecture)
    train_policy(
        root,
        pdir,
        config,
        progress,
        name=name,
        description=description,
        threads=threads,
        overwrite=True,
    )
    return True


def policy_differences(
    policy_dir: str | os.PathLike, config: PolicyConfig, dataset_root: str | os.PathLike
) -> list[str]:
    """How the policy in ``policy_dir`` was trained differently from ``config`` on
    ``dataset_root``: one ``"field: had -> wanted"`` per field, and the dataset if it changed;
    empty when the folder has no ``policy.json`` or was trained so.

    Fields added to :class:`PolicyConfig` since the policy was trained take their defaults.
    """
    pdir, root = Path(policy_dir), Path(dataset_root)
    if not (pdir / MANIFEST).is_file():
        return []
    meta = load_policy(pdir).meta
    wanted = json.loads(json.dumps(config.to_dict()))
    fields = {k: v for k, v in (meta.get("training") or {}).items() if k in wanted}
    try:  # fields added since the policy was trained take their defaults
        had = json.loads(json.dumps(PolicyConfig.from_dict(fields).to_dict()))
    except PolicyError:
        had = fields
    diffs = [f"{k}: {had.get(k)!r} -> {v!r}" for k, v in wanted.items() if had.get(k) != v]
    manifest = root / "dataset.json"
    sha = hashlib.sha256(manifest.read_bytes()).hexdigest() if manifest.is_file() else None
    if (meta.get("data") or {}).get("manifest_sha256") != sha:
        diffs.append(f"dataset: {root} differs from the one it was trained on")
    return diffs
