"""The synthetic dataset on disk: ``recordings/<id>.mcap`` plus ``dataset.json``.

Example::

    from neme.synth import generate_dataset
    from neme.workspace import Workspace
    root = generate_dataset("data/demo")                 # 64 min, 8 subjects, seed 0
    ws = Workspace(root)
    ws.splits()["test"]                                   # e.g. ['s02', 's07']
    ws.manifest.synthetic.seed                            # 0

The manifest is :class:`neme.workspace.DatasetManifest` (subjects by split, the recordings)
with the synthetic world's own section (seed, minutes, config, bounds, the subjects' styles).
Deterministic: the same arguments give the same bytes (no wall-clock time anywhere; recordings
start at a fixed epoch plus a per-session offset; each session has its own seed derived from
the dataset seed, so the worker count and order do not matter).
"""

from __future__ import annotations

import logging
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from neme.behaviours import NAMES
from neme.errors import ConfigError, NemeError
from neme.synth.config import EPOCH_ISO, MAX_JOINT_ACCELERATION, MAX_JOINT_VELOCITY, SynthConfig
from neme.synth.session import generate_session
from neme.synth.subjects import Subject, draw_subjects, split_subjects
from neme.workspace import MANIFEST, DatasetManifest, DatasetRecording, SyntheticSection

log = logging.getLogger(__name__)


class DatasetError(NemeError, ValueError):
    """A folder that already holds a dataset (recordings are never overwritten)."""


def _session_seed(seed: int, subject: Subject, session: int) -> int:
    ss = np.random.SeedSequence([int(seed), 31337, subject.index, session])
    return int(ss.generate_state(1, np.uint32)[0])


def _job(args: tuple) -> dict:
    subject_d, session, minutes, seed, config_d, split, out, camera = args
    subject = Subject.from_dict(subject_d)
    config = SynthConfig.from_dict(config_d)
    rec = generate_session(
        subject, minutes=minutes, seed=seed, config=config, session=session, split=split
    )
    path = Path(out) / "recordings" / f"{rec.meta.id}.mcap"
    from neme.io.mcap import write_recording

    write_recording(path, rec)  # atomic; refuses to replace an existing recording
    if camera:
        from neme.synth.head_camera import write_head_camera

        write_head_camera(path, rec)
    behaviours = {}
    for name in NAMES:
        mine = [s for s in rec.segments if s.behaviour == name]
        behaviours[name] = [len(mine), round(sum(s.duration_s for s in mine), 3)]
    return {
        "id": rec.meta.id,
        "path": f"recordings/{rec.meta.id}.mcap",
        "subject": subject.id,
        "session": session,
        "split": split,
        "seed": seed,
        "frames": len(rec),
        "rate_hz": config.rate_hz,
        "duration_s": round(len(rec) / config.rate_hz, 6),
        "start_s": float(rec.timestamps[0]),
        "behaviours": behaviours,
    }


def generate_dataset(
    out_dir: str | os.PathLike,
    *,
    minutes: float = 64,
    subjects: int = 8,
    seed: int = 0,
    config: SynthConfig = SynthConfig(),
    progress: bool = True,
    workers: int = 2,
    camera: bool = False,
) -> Path:
    """Write the synthetic dataset to ``out_dir``; returns ``out_dir``.

    ``camera``: also render each recording's head camera (:mod:`neme.synth.head_camera`,
    the stream ``head_rgb`` at 10 Hz, about 2 MB and 10 s of work per 10 minutes).

    ``minutes`` is the total over all subjects, split evenly over ``subjects`` x
    ``config.sessions_per_subject`` recordings; subjects are split by person into train /
    validation / test (5 / 1 / 2 for 8 subjects) and the splits go into ``dataset.json``.
    """
    out = Path(out_dir)
    if subjects < 3:
        raise ConfigError(
            f"generate_dataset needs at least 3 subjects (train/validation/test), got {subjects}"
        )
    if minutes <= 0:
        raise ConfigError(f"minutes must be positive, got {minutes}")
    if (out / MANIFEST).exists() or any((out / "recordings").glob("*.mcap")):
        raise DatasetError(
            f"{out} already holds a dataset: recordings are never overwritten; "
            f"choose another folder or remove this one first"
        )
    (out / "recordings").mkdir(parents=True, exist_ok=True)
    people = draw_subjects(subjects, seed=seed, config=config)
    splits = split_subjects(people, seed=seed, fractions=config.split)
    split_of = {sid: name for name, ids in splits.items() for sid in ids}
    per = minutes / (subjects * config.sessions_per_subject)
    jobs = [
        (
            s.to_dict(),
            k,
            per,
            _session_seed(seed, s, k),
            config.to_dict(),
            split_of[s.id],
            str(out),
            camera,
        )  # fmt: skip
        for s in people
        for k in range(1, config.sessions_per_subject + 1)
    ]
    from tqdm.auto import tqdm

    bar = tqdm(total=len(jobs), desc="synthesising", unit="rec", disable=not progress)
    results = []
    try:
        if workers <= 1 or len(jobs) == 1:
            for j in jobs:
                results.append(_job(j))
                bar.update()
        else:
            import multiprocessing as mp

            ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
                for r in pool.map(_job, jobs):
                    results.append(r)
                    bar.update()
    finally:
        bar.close()
    manifest = DatasetManifest(
        splits=splits,
        recordings=[DatasetRecording(**r) for r in results],
        synthetic=SyntheticSection(
            seed=int(seed),
            minutes=float(minutes),
            generator="neme.synth",
            epoch=EPOCH_ISO,
            config=config.to_dict(),
            bounds={
                "joint_velocity_rad_s": MAX_JOINT_VELOCITY,
                "joint_acceleration_rad_s2": MAX_JOINT_ACCELERATION,
            },
            subjects=[s.to_dict() | {"split": split_of[s.id]} for s in people],
        ),
    )
    manifest.write(out / MANIFEST)
    return out
