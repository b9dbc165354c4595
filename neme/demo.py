"""The embedded demo data: a synthetic dataset, a NeME checkpoint, two baseline policies, their
scores, their bench trials and the report.

Example:
    >>> from neme.demo import build_demo
    >>> build_demo("data/demo")          # doctest: +SKIP
    DemoData(root=PosixPath('data/demo'), ...)

Each step is skipped when its output exists, so calling :func:`build_demo` on every launch is
cheap once the data is built (about 4 minutes the first time on 2 CPU cores):

1. ``neme synth --camera``: 64 minutes, 8 subjects, seed 0 (``dataset.json``,
   ``recordings/``), each recording with what its head camera sees
   (:mod:`neme.synth.head_camera`, ``<recording>.camera/head_rgb``; a demo built before the
   camera existed gets it at the next launch, about a minute);
2. NeME: the paper's best model, an LSTM with L = 32 (hidden 64, 1 layer, lr 1e-3, noise
   sigma 0.01: the point the table-1 sweep selects), trained with early stopping on training
   windows every 2 frames and validation windows every 4 (``neme/lstm_L32``);
3. the baseline policies ``xbg`` and ``xbg_rgb`` (12 epochs each) and their rollouts on the
   test split (``policies/``);
4. their scores with that NeME (``policies/<name>/scores/``), so the app opens on them;
5. the bench (:func:`bench_demo`): every checkpoint of both policies deployed in the closed-loop
   bench with the paper's protocol (30 trials of each of wave, shake, pick, still per
   checkpoint, shared by the test subjects: 15 each for the demo's 2),
   refereed, in ``policies/<name>/bench/trials.csv``, its progress in
   ``policies/<name>/bench/status.json`` (:mod:`neme.bench.status`); about 4 minutes on 2
   cores, resumed where it stopped (benched checkpoints are not benched again);
6. the report (``neme report --data <root> --out <root>/report``), S and figure 1's SR from
   the bench's trials, named as simulated.

The synthetic world has no robot trials: the demo's success rates are the bench's, measured in
simulation, never invented. ``neme demo --no-bench`` stops before step 5 (the report then has
no S) so that the page comes up sooner; ``neme app --data <root> --bench`` (what
``scripts/demo.sh`` runs) serves the page at once and runs ``neme demo`` in a background
process, showing the bench's progress and the new success rates as checkpoints land.
"""

from __future__ import annotations

import dataclasses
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


def _add_head_cameras(ws, progress: bool) -> int:
    """Render the head camera of every synthetic recording without one; returns how many."""
    from tqdm.auto import tqdm

    from neme.camera.sidecar import list_streams
    from neme.io.mcap import read_recording
    from neme.synth.head_camera import STREAM, write_head_camera

    if ws.manifest.synthetic is None:
        return 0
    todo = [ws.path(e.id) for e in ws.recordings() if STREAM not in list_streams(ws.path(e.id))]
    for path in tqdm(todo, desc="head cameras", unit="rec", disable=not progress or not todo):
        write_head_camera(path, read_recording(path), overwrite=True)
    return len(todo)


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
    bench: bool = True,
    report: bool = True,
) -> DemoData:
    """Build whatever the demo data root lacks (see the module docstring); ``bench`` and
    ``report``: steps 5 and 6 (the report needs ``score``)."""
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
        generate_dataset(
            root, minutes=minutes, subjects=subjects, seed=seed, progress=progress, camera=True
        )
        built["dataset"] = time.perf_counter() - t0
    else:
        t = time.perf_counter()
        if _add_head_cameras(ws, progress):
            built["camera"] = time.perf_counter() - t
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
    if bench:
        t = time.perf_counter()
        bench_demo(root, list(policies), progress=progress)
        built["bench"] = time.perf_counter() - t
    if report and score:
        t = time.perf_counter()
        write_demo_report(root, neme_dir)
        built["report"] = time.perf_counter() - t
    return DemoData(root, neme_dir, policies, built)


def bench_demo(root: str | os.PathLike, policies, *, progress: bool = True, plan=None) -> None:
    """Bench every checkpoint of ``policies`` (in turn) with ``plan`` (default the paper's
    protocol, :class:`neme.bench.deploy.BenchPlan`), keeping each policy's
    ``bench/status.json`` up to date: ``waiting`` for all first, then ``running`` with the
    checkpoints done, then ``done`` (``failed`` on an error, ``stopped`` when interrupted; the exception is raised
    again)."""
    from neme.bench.deploy import BenchPlan, bench_policy
    from neme.bench.status import BenchStatus, write_status
    from neme.bench.world import dataset_subjects
    from neme.workspace import Workspace

    ws = Workspace(root)
    people = len(dataset_subjects(root, "test"))
    plan = plan or BenchPlan()
    pols = ws.policies(policies)
    n_trials = people * len(plan.behaviours) * plan.trials_per_subject(people)
    for pol in pols:
        total = len(pol.checkpoint_names)
        write_status(pol.root, BenchStatus(pol.name, "waiting", total=total, trials=n_trials))
    for pol in pols:
        total = len(pol.checkpoint_names)
        status = BenchStatus(pol.name, "running", total=total, trials=n_trials)
        write_status(pol.root, status)

        def landed(checkpoint: str, done: int, _total: int, pol=pol, base=status) -> None:
            write_status(pol.root, dataclasses.replace(base, done=done, checkpoint=checkpoint))

        try:
            bench_policy(ws, pol.name, plan=plan, progress=progress, on_checkpoint=landed)
        except (Exception, KeyboardInterrupt) as exc:
            from neme.bench.status import read_status

            last = read_status(pol.root) or status
            state = "stopped" if isinstance(exc, KeyboardInterrupt) else "failed"
            reason = str(exc) or type(exc).__name__
            write_status(pol.root, dataclasses.replace(last, state=state, error=reason))
            raise
        write_status(pol.root, dataclasses.replace(status, state="done", done=total))


def write_demo_report(root: str | os.PathLike, neme_dir: str | os.PathLike | None = None):
    """``neme report --data <root> --out <root>/report``: table 2, figure 1 per policy and the
    selection, with every trial log of the root (the bench's where no robot log exists)."""
    from neme.evaluation.report import write_report
    from neme.evaluation.scoring import score_policies
    from neme.workspace import Workspace

    ws = Workspace(root)
    policies = ws.policies()
    scores = score_policies(
        policies,
        ws.read_split("test"),
        Path(neme_dir) if neme_dir else ws.default_classifier().path,
        kinematics=ws.kinematics,
        progress=False,
    )
    return write_report(
        ws.report_dir, scores, ws.success_rates(policies), trials=ws.trials(policies)
    )
