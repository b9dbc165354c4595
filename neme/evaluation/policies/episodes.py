"""The recordings of a dataset split as a policy sees them: one :class:`Episode` each.

Example:
    >>> from pathlib import Path
    >>> from neme.evaluation.policies.episodes import _split_entries, read_episodes
    >>> from neme.evaluation.policies.observations import ObservationSpec
    >>> [r["id"] for r in _split_entries(Path("data/demo"), "test")]   # doctest: +SKIP
    ['s02_session1', 's07_session1']
    >>> episodes = read_episodes(Path("data/demo"), _split_entries(Path("data/demo"), "test"),
    ...                          ObservationSpec("full"), "reading test", False)  # doctest: +SKIP
    >>> episodes[0].observations.shape, episodes[0].actions.shape                       # doctest: +SKIP
    ((1200, 74), (1200, 24))

A dataset folder holds ``dataset.json`` (its subjects per split and its recordings) and the
recordings; a recording belongs to the split of its subject. Policies run at 10 Hz
(:data:`~neme.recording.CANONICAL_RATE_HZ`): a recording at another rate is refused
(:func:`check_rate`). :func:`dataset_identity` is what a checkpoint records of the data it was
trained on (with the SHA-256 of ``dataset.json``).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from neme.evaluation.policies.errors import PolicyError
from neme.evaluation.policies.observations import ObservationSpec, observe
from neme.recording import CANONICAL_RATE_HZ, Recording

__all__ = ["Episode", "check_rate", "dataset_identity", "read_episodes"]


@dataclass(frozen=True)
class Episode:
    """One recording's raw observations and actions, frame by frame.

    Attributes:
        id: the recording's id.
        timestamps: (T,) seconds.
        observations: (T, F) raw observations (:func:`~neme.evaluation.policies.observations.observe`).
        actions: (T, 24) the recorded actions.
    """

    id: str
    timestamps: np.ndarray
    observations: np.ndarray
    actions: np.ndarray


def _split_entries(root: Path, split: str) -> list[dict]:
    """The manifest entries of ``split`` (:class:`neme.workspace.Workspace`'s split rule), by id."""
    from neme.workspace import SPLITS, Workspace

    if split not in SPLITS:
        raise PolicyError(f"dataset {root} has no split {split!r}; splits: {', '.join(SPLITS)}")
    return [r.to_dict() for r in Workspace(root).recordings(split)]


def check_rate(rec: Recording, where: str) -> None:
    """Refuse a recording that is not at 10 Hz; ``where`` names it in the message.

    Raises:
        PolicyError: the recording's rate differs from :data:`~neme.recording.CANONICAL_RATE_HZ`.
    """
    if len(rec) > 1 and abs(rec.rate_hz - CANONICAL_RATE_HZ) > 1e-3:
        raise PolicyError(
            f"{where}: recording {rec.meta.id!r} is at {rec.rate_hz} Hz; the "
            f"policies run at {CANONICAL_RATE_HZ:g} Hz (read_recording "
            "resamples to it unless resample=False)"
        )


def read_episodes(
    root: Path, entries: Sequence[dict], spec: ObservationSpec, desc: str, progress: bool
) -> list[Episode]:
    """Read the recordings ``entries`` of ``dataset.json`` under ``root`` and observe them.

    Raises:
        PolicyError: a recording not at 10 Hz.
        ObservationError: a recording without the human's skeleton.
    """
    from tqdm.auto import tqdm

    from neme.io.mcap import read_recording

    out = []
    for r in tqdm(entries, desc=desc, unit="rec", disable=not progress, leave=False):
        rec = read_recording(root / r["path"])
        check_rate(rec, str(root / r["path"]))
        out.append(Episode(r["id"], rec.timestamps, observe(rec, spec), rec.action))
    return out


def dataset_identity(root: Path, manifest: dict, ids: Mapping[str, list[str]]) -> dict[str, Any]:
    """What a policy records of its dataset: name, folder, seed, the SHA-256 of
    ``dataset.json``, the subjects per split and the recordings ``ids`` it read per split."""
    return {
        "name": root.name,
        "root": str(root.resolve()),
        "seed": manifest.get("seed"),
        "manifest_sha256": hashlib.sha256((root / "dataset.json").read_bytes()).hexdigest(),
        "subjects": {s: list(v) for s, v in manifest["splits"].items()},
        "recordings": {s: list(v) for s, v in ids.items()},
        "rate_hz": CANONICAL_RATE_HZ,
    }
