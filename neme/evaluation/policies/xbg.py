"""XBG-like behaviour-cloning policies: training, checkpoints, offline open-loop rollouts.

Example:
    >>> from neme.evaluation.policies import PolicyConfig, train_policy, rollout_policy, XBGPolicy
    >>> config = PolicyConfig(variant="full", epochs=12, seed=0)
    >>> entries = train_policy("data/demo", "data/demo/policies/xbg", config)   # doctest: +SKIP
    >>> [e["name"] for e in entries][:2]                                        # doctest: +SKIP
    ['epoch_01', 'epoch_02']
    >>> checkpoint = "data/demo/policies/xbg/checkpoints/epoch_08"
    >>> policy = XBGPolicy.from_checkpoint(checkpoint)                          # doctest: +SKIP
    >>> policy.predict_actions(recording).shape                                 # doctest: +SKIP
    (4800, 24)
    >>> _ = rollout_policy("data/demo/policies/xbg", "data/demo", split="test")  # doctest: +SKIP

The paper (section 4) evaluates two versions of eXteroceptive Behaviour Generation: ``XBG``
(RGB + depth + proprioception) and ``XBG-RGB`` (no depth). Here both are an LSTM over windows
of observations (:mod:`neme.evaluation.policies.observations`: the human's keypoints in 3-D, or on the
head camera's image plane, plus joints and motor currents); the action ``a_t`` is the 24-dim
vector of the 21 upper-body joint positions and the 3 walking commands.

Protocol (:class:`PolicyConfig`, the paper's defaults):

- input: the window of ``window`` = 16 frames ``[t - 15, t]`` at 10 Hz; target: the action at
  ``t + horizon`` (``horizon`` = 10 frames, 1 s ahead). Training windows lie inside one
  recording, are complete (no padding) and have their target inside the recording;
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

Rollouts (:meth:`XBGPolicy.predict_actions`) are open loop and offline: the recorded
observations are replayed, and the action for frame ``t`` is the prediction made from the
window ending at ``t - horizon``, i.e. from observations up to ``t - 10`` only. Windows that
would start before the first frame are left-padded by repeating the first frame; for the first
``horizon`` frames (no observation ``horizon`` frames back yet) the prediction from the window
of the first frame alone is used. A rollout is aligned to the recording's timestamps.

Layout of a policy folder (``<data root>/policies/<name>/``, see :mod:`neme.io.rollouts`)::

    policy.json                       name, description, observation, training, checkpoints
    checkpoints/epoch_NN/             model.safetensors + config.json (neme.classifier.models checkpoint)
    rollouts/epoch_NN/<recording>.npz one rollout per checkpoint and recording
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import shutil
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from neme.classifier.models import ModelConfig, build_model, load_checkpoint, save_checkpoint
from neme.classifier.windows import Normalizer
from neme.evaluation.policies.observations import VARIANTS, ObservationSpec, observe
from neme.fields import check_fields
from neme.io import rollouts as _rollouts
from neme.io.rollouts import (
    MANIFEST,
    POLICIES_DIR,
    ROLLOUTS_DIR,
    Rollout,
    load_policy,
    write_policy_manifest,
    write_rollout,
)
from neme.recording import ACTION_NAMES, CANONICAL_RATE_HZ, Recording

log = logging.getLogger(__name__)

#: What ``extra["kind"]`` of a policy checkpoint says.
POLICY_CHECKPOINT_KIND = "neme-policy"
#: Sub-folder of a policy folder holding one checkpoint folder per epoch.
CHECKPOINTS_DIR = _rollouts.WEIGHTS_DIR
OPTIMISERS: tuple[str, ...] = ("adam",)
#: The two baselines of the paper: policy name -> (observation variant, description).
BASELINES: dict[str, tuple[str, str]] = {
    "xbg": (
        "full",
        "XBG-like behaviour cloning: LSTM over the human's 3-D keypoints "
        "(RGB + depth), joints and motor currents",
    ),
    "xbg_rgb": (
        "image2d",
        "XBG-RGB-like behaviour cloning: LSTM over the human's keypoints on "
        "the head camera's image plane (no depth), joints and motor currents",
    ),
}
TARGET_RULE = "action at t + horizon from the window of frames [t - window + 1, t]"
ROLLOUT_RULE = (
    "open loop: the action at frame t is predicted from the window ending at "
    "t - horizon (frame 0 for t < horizon); windows starting before frame 0 repeat "
    "the first frame"
)


class PolicyError(_rollouts.PolicyError):
    """A policy that cannot be trained, loaded or rolled out as asked; the message says why.

    A subclass of :class:`neme.io.rollouts.PolicyError` (a malformed policy folder), so one
    ``except`` catches both."""


class PolicyExistsError(PolicyError, FileExistsError):
    """A policy folder already holds a policy and overwriting was not asked for."""


def checkpoint_name(epoch: int) -> str:
    """The checkpoint of an epoch: ``checkpoint_name(8) == "epoch_08"``."""
    return f"epoch_{epoch:02d}"


@dataclass(frozen=True)
class PolicyConfig:
    """One policy training run (stored in every checkpoint and in ``policy.json``).

    Attributes:
        variant: observation variant, ``"full"`` (XBG) or ``"image2d"`` (XBG-RGB).
        window: frames per input window (16 = 1.6 s at 10 Hz).
        horizon: the target is the action this many frames after the window's last frame.
        hidden, layers: LSTM width and depth.
        architecture: the :mod:`neme.classifier.models` sequence model used as a regressor (``"lstm"``).
        epochs: epochs, one checkpoint each.
        lr: Adam learning rate.
        batch_size: windows per optimisation step.
        optimiser: ``"adam"`` (default betas, no weight decay).
        seed: initial weights and shuffling.
        stride: frames between the ends of consecutive training windows.
        observation: the observation; ``None`` means ``ObservationSpec(variant)``.
    """

    variant: str = "full"
    window: int = 16
    horizon: int = 10
    hidden: int = 64
    layers: int = 1
    architecture: str = "lstm"
    epochs: int = 12
    lr: float = 5e-4
    batch_size: int = 64
    optimiser: str = "adam"
    seed: int = 0
    stride: int = 1
    observation: ObservationSpec | None = None

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise PolicyError(
                f"PolicyConfig.variant={self.variant!r}; valid: {', '.join(VARIANTS)}"
            )
        for name in ("window", "horizon", "hidden", "layers", "epochs", "batch_size", "stride"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise PolicyError(f"PolicyConfig.{name}={v!r} must be a positive int")
        if not self.lr > 0:
            raise PolicyError(f"PolicyConfig.lr={self.lr!r} must be > 0 (paper: 5e-4)")
        if self.optimiser not in OPTIMISERS:
            raise PolicyError(
                f"PolicyConfig.optimiser={self.optimiser!r}; valid: {', '.join(OPTIMISERS)}"
            )
        if self.observation is None:
            object.__setattr__(self, "observation", ObservationSpec(self.variant))
        elif self.observation.variant != self.variant:
            raise PolicyError(
                f"PolicyConfig.variant={self.variant!r} but its observation is "
                f"of variant {self.observation.variant!r}"
            )

    def model_config(self) -> ModelConfig:
        """The :class:`~neme.classifier.models.ModelConfig` of the network (24 outputs, regression)."""
        return ModelConfig(
            self.architecture,
            input_dim=self.observation.num_features,
            num_classes=len(ACTION_NAMES),
            hidden=self.hidden,
            layers=self.layers,
            window=self.window,
        )

    def optimiser_dict(self) -> dict[str, Any]:
        """The optimiser as recorded in checkpoints: name and every hyper-parameter."""
        return {
            "name": "Adam",
            "lr": self.lr,
            "betas": [0.9, 0.999],
            "eps": 1e-8,
            "weight_decay": 0.0,
            "batch_size": self.batch_size,
        }

    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["observation"] = self.observation.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> PolicyConfig:
        check_fields(cls, d, PolicyError)
        d = dict(d)
        if d.get("observation") is not None:
            d["observation"] = ObservationSpec.from_dict(d["observation"])
        return cls(**d)


# --- data -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Episode:
    id: str
    timestamps: np.ndarray
    observations: np.ndarray  # (T, F) raw
    actions: np.ndarray  # (T, 24)


def _split_entries(root: Path, manifest: dict, split: str) -> list[dict]:
    if split not in manifest["splits"]:
        raise PolicyError(
            f"dataset {root} has no split {split!r}; splits: {', '.join(manifest['splits'])}"
        )
    split_of = {sid: name for name, ids in manifest["splits"].items() for sid in ids}
    return [
        r
        for r in sorted(manifest["recordings"], key=lambda r: r["id"])
        if split_of.get(r["subject"], r.get("split")) == split
    ]


def _check_rate(rec: Recording, where: str) -> None:
    if len(rec) > 1 and abs(rec.rate_hz - CANONICAL_RATE_HZ) > 1e-3:
        raise PolicyError(
            f"{where}: recording {rec.meta.id!r} is at {rec.rate_hz} Hz; the "
            f"policies run at {CANONICAL_RATE_HZ:g} Hz (read_recording "
            "resamples to it unless resample=False)"
        )


def _read_episodes(
    root: Path, entries: Sequence[dict], spec: ObservationSpec, desc: str, progress: bool
) -> list[_Episode]:
    from tqdm.auto import tqdm

    from neme.io.mcap import read_recording

    out = []
    for r in tqdm(entries, desc=desc, unit="rec", disable=not progress, leave=False):
        rec = read_recording(root / r["path"])
        _check_rate(rec, str(root / r["path"]))
        out.append(_Episode(r["id"], rec.timestamps, observe(rec, spec), rec.action))
    return out


def _identity(root: Path, manifest: dict, ids: Mapping[str, list[str]]) -> dict[str, Any]:
    return {
        "name": root.name,
        "root": str(root.resolve()),
        "seed": manifest.get("seed"),
        "manifest_sha256": hashlib.sha256((root / "dataset.json").read_bytes()).hexdigest(),
        "subjects": {s: list(v) for s, v in manifest["splits"].items()},
        "recordings": {s: list(v) for s, v in ids.items()},
        "rate_hz": CANONICAL_RATE_HZ,
    }


@dataclass(frozen=True)
class _Windows:
    """Normalised frames of several episodes plus window ends and target rows into them."""

    obs: np.ndarray  # (N, F) float32
    act: np.ndarray  # (N, 24) float32
    ends: np.ndarray  # (W,)
    window: int
    horizon: int

    @classmethod
    def build(
        cls,
        episodes: Sequence[_Episode],
        config: PolicyConfig,
        obs_norm: Normalizer,
        act_norm: Normalizer,
        stride: int = 1,
    ) -> _Windows:
        offsets = np.cumsum([0] + [len(e.actions) for e in episodes])
        ends = [
            off + np.arange(config.window - 1, len(e.actions) - config.horizon, stride)
            for off, e in zip(offsets, episodes)
        ]
        return cls(
            obs_norm(np.concatenate([e.observations for e in episodes])),
            act_norm(np.concatenate([e.actions for e in episodes])),
            np.concatenate(ends).astype(np.int64),
            config.window,
            config.horizon,
        )

    def __len__(self) -> int:
        return len(self.ends)

    def batch(self, index: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        e = self.ends[index]
        x = self.obs[e[:, None] + np.arange(1 - self.window, 1)]
        return torch.from_numpy(x), torch.from_numpy(self.act[e + self.horizon])

    def baseline_loss(self) -> float:
        """MSE of always predicting the training mean (0 once normalised)."""
        return float(np.mean(self.act[self.ends + self.horizon].astype(np.float64) ** 2))


def _mse(model: nn.Module, windows: _Windows, batch_size: int = 4096) -> float:
    model.eval()
    total = 0.0
    with torch.no_grad():
        for a in range(0, len(windows), batch_size):
            x, y = windows.batch(np.arange(a, min(a + batch_size, len(windows))))
            total += float(((model(x) - y).double() ** 2).sum())
    return total / (len(windows) * len(ACTION_NAMES))


# --- training -------------------------------------------------------------------------------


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
    config: PolicyConfig = PolicyConfig(),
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
        config: the run (:class:`PolicyConfig`).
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
    from tqdm.auto import tqdm

    from neme.classifier.train import deterministic_torch
    from neme.synth import load_manifest

    root, out = Path(dataset_root), Path(out_dir)
    name = name or out.name
    spec = config.observation
    manifest = load_manifest(root)
    entries = {s: _split_entries(root, manifest, s) for s in ("train", "validation")}
    for s, e in entries.items():
        if not e:
            raise PolicyError(f"dataset {root} has no recording in its {s} split")
    _check_out_dir(out, overwrite)
    episodes = {
        s: _read_episodes(root, e, spec, f"reading {s}", progress) for s, e in entries.items()
    }
    train_obs = np.concatenate([e.observations for e in episodes["train"]])
    obs_norm = Normalizer.fit(train_obs)
    act_norm = Normalizer.fit(np.concatenate([e.actions for e in episodes["train"]]))
    windows = {
        "train": _Windows.build(episodes["train"], config, obs_norm, act_norm, config.stride),
        "validation": _Windows.build(episodes["validation"], config, obs_norm, act_norm),
    }
    for s, w in windows.items():
        if len(w) == 0:
            raise PolicyError(
                f"the {s} split of {root} has no window of {config.window} "
                f"frames with a target {config.horizon} frames later; use "
                "longer recordings or a shorter window/horizon"
            )
    identity = _identity(root, manifest, {s: [e.id for e in v] for s, v in episodes.items()})
    _clear_out_dir(out)  # only now that the data are known to be usable
    baseline = {s: w.baseline_loss() for s, w in windows.items()}
    model_config = config.model_config()
    common = {
        "kind": POLICY_CHECKPOINT_KIND,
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
        "torch": torch.__version__,
    }
    results: list[dict[str, Any]] = []
    tr = windows["train"]
    with deterministic_torch(threads):
        gen = torch.Generator().manual_seed(config.seed)
        model = build_model(model_config, seed=config.seed)
        opt = torch.optim.Adam(model.parameters(), lr=config.lr)
        loss_fn = nn.MSELoss()
        bar = tqdm(
            range(1, config.epochs + 1),
            desc=f"train {name}",
            unit="epoch",
            disable=not progress,
            leave=False,
        )
        for epoch in bar:
            t0 = time.perf_counter()
            model.train()
            perm = torch.randperm(len(tr), generator=gen).numpy()
            total = 0.0
            for a in range(0, len(perm), config.batch_size):
                idx = perm[a : a + config.batch_size]
                x, y = tr.batch(idx)
                loss = loss_fn(model(x), y)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                total += float(loss.detach()) * len(idx)
            row = {
                "name": checkpoint_name(epoch),
                "epoch": epoch,
                "train_loss": total / len(perm),
                "val_loss": _mse(model, windows["validation"]),
            }
            path = save_checkpoint(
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


# --- inference ------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class XBGPolicy:
    """A trained policy checkpoint, ready for offline rollouts (module docstring)."""

    model: nn.Module
    observation: ObservationSpec
    observation_norm: Normalizer
    action_norm: Normalizer
    window: int
    horizon: int
    name: str = ""
    checkpoint: str = ""
    extra: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_checkpoint(cls, directory: str | os.PathLike) -> XBGPolicy:
        """Load ``checkpoints/epoch_NN`` of a policy folder (weights, observation, normalisers).

        >>> # XBGPolicy.from_checkpoint("data/demo/policies/xbg/checkpoints/epoch_08").horizon
        >>> # 10

        Raises:
            CheckpointError: a missing, tampered or unreadable checkpoint.
            PolicyError: a checkpoint that is not a policy's (e.g. a NeME classifier).
        """
        directory = Path(directory)
        model, _, extra = load_checkpoint(directory)
        if extra.get("kind") != POLICY_CHECKPOINT_KIND:
            raise PolicyError(
                f"{directory} is a {extra.get('kind') or 'foreign'!r} checkpoint, "
                f"not a policy's ({POLICY_CHECKPOINT_KIND!r}, written by "
                "train_policy)"
            )
        try:
            norm = extra["normalisation"]
            return cls(
                model,
                ObservationSpec.from_dict(extra["observation"]),
                Normalizer.from_dict(norm["observation"]),
                Normalizer.from_dict(norm["action"]),
                int(extra["window"]),
                int(extra["horizon"]),
                str(extra.get("policy", "")),
                directory.name,
                extra,
            )
        except KeyError as exc:
            raise PolicyError(f"{directory}: policy checkpoint lacks {exc}") from None

    def predict_from_observations(
        self, observations: np.ndarray, batch_size: int = 4096
    ) -> np.ndarray:
        """(T, F) raw observations -> (T, 24) actions, open loop (module docstring).

        >>> # policy.predict_from_observations(observe(rec, policy.observation)).shape
        """
        obs = np.asarray(observations)
        if obs.ndim != 2 or obs.shape[1] != self.observation.num_features or len(obs) == 0:
            raise PolicyError(
                f"observations must be (T >= 1, {self.observation.num_features}), "
                f"got shape {obs.shape}"
            )
        x = self.observation_norm(obs)
        length = self.window
        padded = np.concatenate([np.repeat(x[:1], length - 1, axis=0), x])
        n = max(len(x) - self.horizon, 1)  # windows ending at frames 0 .. T - 1 - horizon
        offsets = np.arange(length)  # the window ending at frame e is padded[e : e + L]
        self.model.eval()
        out = []
        with torch.no_grad():
            for a in range(0, n, batch_size):
                rows = np.arange(a, min(a + batch_size, n))[:, None] + offsets
                out.append(self.model(torch.from_numpy(padded[rows])).numpy())
        pred = np.concatenate(out).astype(np.float64) * self.action_norm.std + self.action_norm.mean
        return pred[np.maximum(np.arange(len(x)) - self.horizon, 0)]

    def predict_actions(self, recording: Recording, batch_size: int = 4096) -> np.ndarray:
        """The (T, 24) open-loop actions for every frame of a 10 Hz recording.

        >>> # policy.predict_actions(read_recording("recordings/s07_session1.mcap")).shape

        The action at frame t only depends on observations up to ``max(t - horizon, 0)``.

        Raises:
            ObservationError: the recording lacks the human's skeleton.
            PolicyError: the recording is not at 10 Hz.
        """
        _check_rate(recording, f"policy {self.name!r}")
        return self.predict_from_observations(observe(recording, self.observation), batch_size)


# --- rollouts -------------------------------------------------------------------------------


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

    from neme.classifier.train import deterministic_torch
    from neme.synth import load_manifest

    pdir, root = Path(policy_dir), Path(dataset_root)
    checkpoints = list(load_policy(pdir).checkpoint_names)
    if not checkpoints:
        raise PolicyError(f"policy {pdir} lists no checkpoint in its {MANIFEST}")
    entries = _split_entries(root, load_manifest(root), split)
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
            for e in _read_episodes(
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


# --- the paper's two baselines --------------------------------------------------------------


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

    A policy folder with a ``policy.json`` is complete and is not retrained if it was trained
    with the same config on the same dataset; one holding checkpoints without ``policy.json``
    (an interrupted run) is retrained; one trained differently is an error unless
    ``overwrite``. Missing rollouts are written in every case. On the 64-minute demo dataset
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
    sha = (
        hashlib.sha256((root / "dataset.json").read_bytes()).hexdigest()
        if (root / "dataset.json").is_file()
        else None
    )
    for name in names:
        variant, description = BASELINES[name]
        config = PolicyConfig(
            variant=variant, epochs=epochs, hidden=hidden, layers=layers, seed=seed
        )
        pdir = Path(data_root) / POLICIES_DIR / name
        meta = load_policy(pdir).meta if (pdir / MANIFEST).is_file() else None
        retrain = meta is None
        if meta is not None:
            wanted = json.loads(json.dumps(config.to_dict()))
            had = {k: v for k, v in (meta.get("training") or {}).items() if k in wanted}
            diffs = [f"{k}: {had.get(k)!r} -> {v!r}" for k, v in wanted.items() if had.get(k) != v]
            if (meta.get("data") or {}).get("manifest_sha256") != sha:
                diffs.append(f"dataset: {root} differs from the one it was trained on")
            if diffs:
                if not overwrite:
                    raise PolicyExistsError(
                        f"policy {pdir} was trained differently ({'; '.join(diffs)}); pass "
                        "overwrite=True to retrain it, or remove the folder"
                    )
                retrain = True
        if retrain:
            log.info("training policy %s (%s)", name, variant)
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
        rollout_policy(pdir, root, split, progress, threads=threads)
        out[name] = pdir
    return out
