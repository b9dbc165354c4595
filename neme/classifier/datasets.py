"""Datasets as per-split labelled series: a NeME dataset folder, or UEA BasicMotions.

Example:
    >>> from neme.classifier.datasets import load_dataset
    >>> data = load_dataset("data/demo")                       # doctest: +SKIP
    >>> [len(data.splits[s]) for s in ("train", "validation", "test")]   # doctest: +SKIP
    [10, 2, 4]
    >>> data.identity["manifest_sha256"][:8]                   # doctest: +SKIP
    '3f1c9a2e'

A :class:`PreparedData` is what :func:`neme.classifier.train.train` consumes: for each split a list of
:class:`neme.classifier.windows.Series` (features (T, F) + per-frame class ids), the feature names, the
class names by id and the identity of the data (so a checkpoint says what it was trained on).
Splits are by subject, as the data root's ``dataset.json`` says (:mod:`neme.workspace`).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from neme.behaviours import NAMES
from neme.classifier.windows import Series
from neme.errors import NemeError
from neme.recording import ACTION_NAMES, Recording, Segment

SPLITS: tuple[str, ...] = ("train", "validation", "test")


class DatasetLoadError(NemeError, ValueError):
    """A dataset that cannot be loaded (missing split, unknown feature, no aeon...)."""


@dataclass(frozen=True)
class PreparedData:
    """Per-split series plus what they mean (``features``, ``classes``) and where they came
    from (``identity``: JSON-ready)."""

    splits: dict[str, list[Series]]
    features: tuple[str, ...]
    classes: tuple[str, ...]
    identity: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        missing = [s for s in SPLITS if not self.splits.get(s)]
        if missing:
            raise DatasetLoadError(
                f"dataset {self.identity.get('name', '')!r} has no series in "
                f"split(s) {missing}; train/validation/test are all needed"
            )
        for name, series in self.splits.items():
            for s in series:
                if s.features.shape[1] != len(self.features):
                    raise DatasetLoadError(
                        f"series {s.id!r} ({name}) has {s.features.shape[1]} "
                        f"features, expected {len(self.features)}"
                    )


def series_from_recording(
    rec: Recording,
    features: Sequence[str] = ACTION_NAMES,
    segments: Iterable[Segment] | None = None,
) -> Series:
    """A recording's feature columns and per-frame labels (ground truth unless ``segments``)."""
    return Series(
        rec.features(list(features)),
        rec.frame_labels(segments),
        id=rec.meta.id,
        subject=rec.meta.subject,
        timestamps=rec.timestamps,
    )


def load_dataset(
    root: str | os.PathLike, features: Sequence[str] = ACTION_NAMES, progress: bool = False
) -> PreparedData:
    """Read every recording of a data root's splits at 10 Hz into train/validation/test
    series (the splits by :class:`neme.workspace.Workspace`'s split rule)."""
    from tqdm.auto import tqdm

    from neme.workspace import SPLITS as WORKSPACE_SPLITS
    from neme.workspace import Workspace

    root = Path(root)
    ws = Workspace(root)
    splits: dict[str, list[Series]] = {s: [] for s in SPLITS}
    entries = [(s, e) for s in WORKSPACE_SPLITS for e in ws.recordings(s)]
    entries.sort(key=lambda se: se[1].id)
    for split, e in tqdm(entries, desc="reading recordings", unit="rec", disable=not progress):
        splits[split].append(series_from_recording(ws.read(e.id), features))
    synthetic = ws.manifest.synthetic
    identity = {
        "name": root.name,
        "root": str(root.resolve()),
        "seed": synthetic.seed if synthetic is not None else None,
        "manifest_sha256": ws.manifest_sha256(),
        "subjects": ws.splits(),
        "recordings": {s: [x.id for x in splits[s]] for s in SPLITS},
        "rate_hz": 10.0,
    }
    return PreparedData(splits, tuple(features), NAMES, identity)


# --- UEA BasicMotions (shipped inside aeon) ---------------------------------------------------


def _aeon_basic_motions(split: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        from aeon.datasets import load_basic_motions
    except ImportError as exc:
        raise DatasetLoadError(
            "BasicMotions needs the aeon package (it ships the UEA files): pip install aeon"
        ) from exc
    x, y = load_basic_motions(split=split)
    return np.asarray(x, dtype=np.float64), np.asarray(y).astype(str)


def load_basic_motions(validation_per_class: int = 2, seed: int = 0) -> PreparedData:
    """UEA BasicMotions (6 channels x 100 steps, 4 classes, 40 train / 40 test) as series.

    Each series is labelled on all its frames with its class; ``validation_per_class`` series
    per class of the *train* split are held out (seeded, stratified) for validation and early
    stopping; the UEA test split is the test split. With a window of 100 frames and
    ``boundary="pure"`` each series is exactly one window. Classes are sorted by name.
    """
    x_tr, y_tr = _aeon_basic_motions("train")
    x_te, y_te = _aeon_basic_motions("test")
    classes = tuple(sorted({str(c) for c in y_tr}))
    cid = {c: i for i, c in enumerate(classes)}
    rng = np.random.default_rng(seed)
    val_idx = set()
    for c in classes:
        idx = np.flatnonzero(y_tr == c)
        val_idx.update(rng.choice(idx, size=validation_per_class, replace=False).tolist())

    def series(x, y, prefix, idx):
        return [Series(x[i].T, np.full(x.shape[2], cid[y[i]]), id=f"{prefix}{i:02d}") for i in idx]

    train_idx = [i for i in range(len(y_tr)) if i not in val_idx]
    splits = {
        "train": series(x_tr, y_tr, "train", train_idx),
        "validation": series(x_tr, y_tr, "train", sorted(val_idx)),
        "test": series(x_te, y_te, "test", range(len(y_te))),
    }
    features = tuple(f"dim_{i}" for i in range(x_tr.shape[1]))
    identity = {
        "name": "BasicMotions",
        "source": "UEA archive via aeon.datasets",
        "validation_per_class": validation_per_class,
        "seed": seed,
        "series": {s: [x.id for x in v] for s, v in splits.items()},
    }
    return PreparedData(splits, features, classes, identity)
