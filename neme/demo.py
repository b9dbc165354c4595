"""The embedded demo data: a synthetic dataset, a NeME checkpoint, two baseline policies, scores.

Example:
    >>> from neme.demo import build_demo
    >>> build_demo("data/demo")          # doctest: +SKIP
    DemoData(root=PosixPath('data/demo'), ...)

Each step is skipped when its output exists, so calling :func:`build_demo` on every launch is
cheap once the data is built (about 4 minutes the first time on 2 CPU cores):

1. ``neme synth``: 64 minutes, 8 subjects, seed 0 (``dataset.json``, ``recordings/``);
2. NeME: the paper's best model, an LSTM with L = 32 (hidden 64, 1 layer, lr 1e-3, noise
   sigma 0.01: the point the table-1 sweep selects), trained with early stopping on training
   windows every 2 frames and validation windows every 4 (``neme/lstm_L32``);
3. the baseline policies ``xbg`` and ``xbg_rgb`` (12 epochs each) and their rollouts on the
   test split (``policies/``);
4. their scores with that NeME (``policies/<name>/scores/``), so the app opens on them.

No trial log is made: the synthetic world has no robot trials, and success rates are never
invented.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

log = logging.getLogger(__name__)


@dataclass
class DemoData:
    """Where the demo data is and what building it did (step -> seconds; absent: existed)."""

    root: Path
    neme: Path
    policies: dict[str, Path]
    built: dict[str, float] = field(default_factory=dict)


def demo_train_config():
    """The NeME training run of the demo (see the module docstring)."""
    from neme.classifier.models import ModelConfig
    from neme.classifier.train import TrainConfig

    return TrainConfig(
        ModelConfig("lstm", hidden=64, layers=1, window=32),
        lr=1e-3,
        sigma=0.01,
        stride=2,
        eval_stride=4,
        seed=0,
    )


def build_demo(
    root: str | os.PathLike = "data/demo",
    *,
    progress: bool = True,
    minutes: float = 64,
    subjects: int = 8,
    seed: int = 0,
    policy_epochs: int = 12,
    score: bool = True,
) -> DemoData:
    """Build whatever the demo data root lacks (see the module docstring)."""
    from neme.classifier.models.checkpoint import CONFIG
    from neme.classifier.train import train
    from neme.evaluation.policies import build_baselines
    from neme.synth import generate_dataset
    from neme.workspace import DEFAULT_CLASSIFIER, Workspace

    root = Path(root)
    ws = Workspace(root)
    built: dict[str, float] = {}
    t0 = time.perf_counter()
    if not ws.has_manifest():
        log.info("building the demo dataset in %s", root)
        generate_dataset(root, minutes=minutes, subjects=subjects, seed=seed, progress=progress)
        built["dataset"] = time.perf_counter() - t0
    neme_dir = ws.classifier_dir(DEFAULT_CLASSIFIER)
    if not (neme_dir / CONFIG).is_file():
        t = time.perf_counter()
        log.info("training the demo NeME (LSTM, L=32) into %s", neme_dir)
        train(demo_train_config(), root, neme_dir, progress=progress)
        built["neme"] = time.perf_counter() - t
    t = time.perf_counter()
    policies = build_baselines(root, root, progress=progress, epochs=policy_epochs, seed=seed)
    built["policies"] = time.perf_counter() - t
    if score:
        from neme.evaluation.scoring import score_policies
        from neme.io.rollouts import load_policy

        t = time.perf_counter()
        score_policies(
            [load_policy(p) for p in policies.values()],
            ws.read_split("test"),
            neme_dir,
            kinematics=ws.kinematics,
            progress=progress,
        )
        built["scores"] = time.perf_counter() - t
    return DemoData(root, neme_dir, policies, built)
