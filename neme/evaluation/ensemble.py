"""A NeME ensemble: probabilities averaged over several NeME checkpoints (seeds), and its seeds.

Example:
    >>> from neme.evaluation.ensemble import seed_name
    >>> seed_name("lstm_L32", 1)
    'lstm_L32_s1'
    >>> # train_seeds("data/demo")          # neme/lstm_L32_s1 and _s2 beside neme/lstm_L32
    >>> # score_policy(policy, recs, "data/demo/neme/lstm_L32",
    >>> #              ensemble=["data/demo/neme/lstm_L32_s1", "data/demo/neme/lstm_L32_s2"])

``mF1_ens`` (:func:`ensemble_report`) is mF1 when the prediction of each scored window is the
argmax of the mean of the members' probabilities (the scoring NeME and the others, equal
weights) on that window. The members must read the same windows: the same window length,
features, behaviours and boundary rule as the scoring NeME (:func:`check_members`).

The study's three seeds (:func:`train_seeds`) are the demo's NeME (``neme/lstm_L32``, seed 0)
and the same training run (:func:`neme.demo.demo_train_config`) with seeds 1 and 2, in
``neme/lstm_L32_s1`` and ``neme/lstm_L32_s2``.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from neme.classifier.evaluate import ScoredWindows
from neme.classifier.metrics import classification_report
from neme.classifier.predict import Predictor
from neme.errors import NemeError
from neme.recording import Recording

__all__ = [
    "EnsembleError",
    "check_members",
    "ensemble_report",
    "seed_members",
    "seed_name",
    "train_seeds",
]


class EnsembleError(NemeError, ValueError):
    """Ensemble members that do not read the same windows as the scoring NeME."""


def seed_name(base: str, seed: int) -> str:
    """The folder name of ``base``'s run with another seed: ``<base>_s<seed>``."""
    return f"{base}_s{seed}"


def seed_members(neme_dir: str | os.PathLike) -> list[Path]:
    """The other seeds of the NeME run in ``neme_dir``: its sibling folders
    ``<name>_s<seed>`` (:func:`seed_name`) that hold a checkpoint, in seed order.

    Example:
        >>> import tempfile
        >>> seed_members(Path(tempfile.mkdtemp()) / "lstm_L32")
        []
    """
    from neme.classifier.models.checkpoint import CONFIG

    base = Path(neme_dir)
    found = []
    for p in base.parent.glob(f"{base.name}_s*"):
        tail = p.name[len(base.name) + 2 :]
        if tail.isdigit() and (p / CONFIG).is_file():
            found.append((int(tail), p))
    return [p for _, p in sorted(found)]


def check_members(predictor: Predictor, members: Sequence[Predictor]) -> None:
    """Refuse members whose windows, features or classes differ from ``predictor``'s."""
    want = (predictor.window, predictor.features, predictor.classes, predictor.boundary)
    for m in members:
        got = (m.window, m.features, m.classes, m.boundary)
        if got != want:
            raise EnsembleError(
                f"ensemble member {m.identity.get('path', '?')} reads windows of {got[0]} "
                f"frames, {len(got[1])} features, classes {list(got[2])}, boundary "
                f"{got[3]!r}; the scoring NeME {predictor.identity.get('path', '?')}: "
                f"{want[0]}, {len(want[1])}, {list(want[2])}, {want[3]!r}; "
                "an ensemble needs the same (train the members with one config, other seeds)"
            )


def ensemble_report(
    members: Sequence[Predictor],
    driven: Sequence[Recording],
    windows: Sequence[ScoredWindows],
) -> dict:
    """The classification report (:func:`neme.classifier.metrics.classification_report`:
    ``per_class_f1``, ``macro_f1``, ... as fractions) of the ensemble on the scored
    ``windows`` of the ``driven`` recordings (the rollouts as recordings), ``windows[i]``
    holding the scoring NeME's probabilities; ``members``: the other NeMEs."""
    if not members:
        raise EnsembleError("an ensemble needs at least one NeME besides the scoring one")
    y_true, y_pred = [], []
    for rec, w in zip(driven, windows):
        total = np.asarray(w.probabilities, np.float64).copy()
        for m in members:
            total += m.predict_proba(rec.features(list(m.features)))[w.ends]
        y_true.append(w.y_true)
        y_pred.append(total.argmax(axis=1))
    return classification_report(np.concatenate(y_true), np.concatenate(y_pred), members[0].classes)


def train_seeds(
    root: str | os.PathLike,
    seeds: Sequence[int] = (1, 2),
    *,
    base: str = "lstm_L32",
    config=None,
    progress: bool = True,
    overwrite: bool = False,
) -> list[Path]:
    """Train ``<root>/neme/<base>_s<seed>`` for each seed: ``config`` (default the demo's,
    :func:`neme.demo.demo_train_config`) with its seed replaced, on the dataset at ``root``.
    A seed whose checkpoint exists is kept unless ``overwrite``. Returns the folders.
    """
    from neme.classifier.models.checkpoint import CONFIG
    from neme.classifier.train import load_dataset, train
    from neme.demo import demo_train_config
    from neme.workspace import Workspace

    ws = Workspace(root)
    config = config or demo_train_config()
    out, data = [], None
    for seed in seeds:
        folder = ws.classifier_dir(seed_name(base, seed))
        if overwrite or not (folder / CONFIG).is_file():
            data = data or load_dataset(ws.root, config.features, progress=progress)
            train(dataclasses.replace(config, seed=int(seed)), data, folder, progress=progress)
        out.append(folder)
    return out
