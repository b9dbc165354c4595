"""Deploying a policy's checkpoints on the bench: the protocol's trials in the closed loop, each
refereed, written as a trial log that the reports and the selection read.

Example:
    >>> BenchPlan().behaviours, BenchPlan().trials_per_subject(3)   # the paper's protocol
    (('wave', 'shake', 'pick', 'still'), 10)
    >>> # bench_policy(Workspace("data/demo"), "xbg")        # policies/xbg/bench/trials.csv

The trial log has the columns of every trial log (``policy, checkpoint, subject, trial,
behaviour, success``: :mod:`neme.evaluation.success`) plus ``reason`` (the referee's),
``failed_rule``, ``failed_at_s``, ``seed`` and ``wall_s`` (the checkpoint's bench time over its
trials). It is rewritten atomically after each checkpoint; a checkpoint whose trials are all in
it is not benched again (resumable), and the same seed gives the same log. Each trial is also
kept as an MCAP recording beside the log,
``episodes/<checkpoint>/<subject>_<behaviour>_<trial:02d>.mcap`` (:mod:`neme.bench.recording`;
``episodes=False`` skips them).
"""

from __future__ import annotations

import csv
import io
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from neme.bench.episode import BENCH_BEHAVIOURS
from neme.cluster import RayOptions, check_engine, check_visible, parallel_map
from neme.errors import NemeError
from neme.fields import check_numbers

log = logging.getLogger(__name__)

__all__ = [
    "BENCH_LOG",
    "EPISODES_DIR",
    "PROTOCOL_TRIALS",
    "BenchPlan",
    "BenchRunError",
    "bench_policy",
]

#: Trials of each behaviour per checkpoint in the paper's protocol (3 subjects x 10), shared by
#: the subjects when a plan does not say how many each (2 subjects: 15 each).
PROTOCOL_TRIALS = 30

#: Where a policy's bench trial log goes, in its folder.
BENCH_LOG = Path("bench") / "trials.csv"
#: The episodes' folder, beside the trial log: ``episodes/<checkpoint>/<file>.mcap``.
EPISODES_DIR = "episodes"
_COLUMNS = (
    "policy",
    "checkpoint",
    "subject",
    "trial",
    "behaviour",
    "success",
    "reason",
    "failed_rule",
    "failed_at_s",
    "seed",
    "wall_s",
)


class BenchRunError(NemeError, ValueError):
    """A bench run that cannot be made (no such policy, checkpoint or behaviour)."""


@dataclass(frozen=True)
class BenchPlan:
    """Which trials a checkpoint is benched on: every behaviour with every subject, ``trials``
    times each, from ``seed``; ``trials=None``: the protocol's :data:`PROTOCOL_TRIALS` per
    behaviour shared by the subjects (the paper: 3 people x 10 trials per behaviour)."""

    behaviours: tuple[str, ...] = ("wave", "shake", "pick", "still")
    trials: int | None = None
    seed: int = 0

    def trials_per_subject(self, subjects: int) -> int:
        """Trials of each behaviour for each of ``subjects`` people."""
        return self.trials or -(-PROTOCOL_TRIALS // max(int(subjects), 1))

    def __post_init__(self) -> None:
        unknown = [b for b in self.behaviours if b not in BENCH_BEHAVIOURS]
        if unknown or not self.behaviours:
            raise BenchRunError(
                f"BenchPlan.behaviours: {unknown or 'none'} not among {', '.join(BENCH_BEHAVIOURS)}"
            )
        if self.trials is not None:
            check_numbers(self, ["trials"], BenchRunError)


def _read_log(path: Path) -> list[dict[str, str]]:
    if not path.is_file():
        return []
    with path.open(newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _write_log(path: Path, rows: Sequence[dict]) -> None:
    from neme.io.atomic import atomic_file

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=_COLUMNS, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(path, "w") as f:
        f.write(buf.getvalue())


def _write_episodes(folder: Path, episodes, verdicts, policy: str, checkpoint: str, config) -> None:
    """Each trial's episode as an MCAP recording in ``folder`` (rewritten when re-benched)."""
    from neme.bench.recording import episode_filename, write_episode

    t0 = time.perf_counter()
    folder.mkdir(parents=True, exist_ok=True)
    size = 0
    for ep, v in zip(episodes, verdicts):
        p = write_episode(
            folder / episode_filename(ep.subject, ep.behaviour, ep.trial),
            ep,
            v,
            policy=policy,
            checkpoint=checkpoint,
            box_half_m=config.payload.box_half_m,
            meta={"bench_seed": config.seed},
            overwrite=True,
        )
        size += p.stat().st_size
    log.info("wrote %d episodes of %s %s to %s: %.1f MB in %.1f s", len(episodes), policy,
             checkpoint, folder, size / 1e6, time.perf_counter() - t0)  # fmt: skip


def _row(policy: str, checkpoint: str, spec, verdict, seed: int, wall: float) -> dict:
    return {
        "policy": policy,
        "checkpoint": checkpoint,
        "subject": spec.subject.id,
        "trial": spec.trial,
        "behaviour": spec.behaviour,
        "success": int(verdict.success),
        "reason": verdict.reason,
        "failed_rule": verdict.failed_rule or "",
        "failed_at_s": "" if verdict.failed_at_s is None else f"{verdict.failed_at_s:.1f}",
        "seed": seed,
        "wall_s": f"{wall:.2f}",
    }


@dataclass(frozen=True)
class _Job:
    """One checkpoint's missing trials, everything a worker process needs."""

    policy: str
    policy_root: Path
    checkpoint: str
    trials: tuple
    config: object
    seed: int
    episodes: Path | None


def _bench_checkpoint(job: _Job) -> tuple[str, list[dict], float]:
    """Run and referee one checkpoint's trials (in this process or a worker): its log rows."""
    from neme.bench.policy import XBGAdapter
    from neme.bench.referee import judge_all
    from neme.bench.world import BenchWorld
    from neme.evaluation.policies.modeling import CHECKPOINTS_DIR

    check_visible(job.policy_root)
    t0 = time.perf_counter()
    adapter = XBGAdapter.from_checkpoint(job.policy_root / CHECKPOINTS_DIR / job.checkpoint)
    eps = BenchWorld(list(job.trials), job.config).run(adapter)
    verdicts = judge_all(eps)
    wall = time.perf_counter() - t0
    if job.episodes is not None:
        _write_episodes(job.episodes, eps, verdicts, job.policy, job.checkpoint, job.config)
    rows = [_row(job.policy, job.checkpoint, t, v, job.seed, wall) for t, v in zip(job.trials, verdicts)]  # fmt: skip
    return job.checkpoint, rows, wall


def bench_policy(
    workspace,
    policy: str,
    checkpoints: Sequence[str] | None = None,
    plan: BenchPlan = BenchPlan(),
    config=None,
    out: str | Path | None = None,
    progress: bool = True,
    on_checkpoint: Callable[[str, int, int], None] | None = None,
    episodes: bool = True,
    subjects: str | Sequence[str] = "test",
    workers: int = 1,
    engine: str = "local",
    ray: RayOptions | None = None,
) -> Path:
    """Bench the checkpoints of ``policy`` (default all) of a :class:`neme.workspace.Workspace`
    on ``plan``'s trials with the dataset's ``subjects`` (split names or subject ids,
    :func:`neme.bench.world.dataset_subjects`; default the test split); returns the trial log's
    path (default ``policies/<policy>/bench/trials.csv``). ``on_checkpoint(checkpoint, done,
    total)`` is called once a checkpoint's trials are in the log (benched now or before).

    Only the trials the log lacks are run (a trial's episode does not depend on the trials it
    is stepped with), so an interrupted bench resumes and ``trials=20`` after ``trials=10``
    adds 10 per subject and behaviour. ``workers`` > 1 benches that many checkpoints at once in
    worker processes of one torch thread each (same log); ``engine="ray"`` benches every
    checkpoint as a Ray task instead, on the cluster of ``ray`` (:func:`neme.cluster.parallel_map`;
    Ray's files under the log's folder). A log holds one seed: another seed needs another
    ``out``.

    With ``episodes`` every trial is also written as an MCAP recording (the human, the
    robot's measured joints, the payload, the referee's events and verdict;
    :mod:`neme.bench.recording`) to
    ``episodes/<checkpoint>/<subject>_<behaviour>_<trial:02d>.mcap`` beside the trial log, so
    that each trial can be replayed (``neme app``).

    Raises:
        PolicyError: an unknown policy. BenchRunError: an unknown checkpoint, a log of another
        seed, or ``workers`` < 1. BenchError: unknown subjects.
    """
    from tqdm.auto import tqdm

    from neme.bench.world import BenchConfig, dataset_subjects, make_trials

    if int(workers) != workers or workers < 1:
        raise BenchRunError(f"workers must be an integer >= 1, not {workers!r}")
    check_engine(engine)
    config = config or BenchConfig(seed=plan.seed)
    pol = workspace.policy(policy)  # a PolicyError names the known ones
    names = list(pol.checkpoint_names)
    wanted = list(checkpoints) if checkpoints else names
    missing = [c for c in wanted if c not in names]
    if missing:
        raise BenchRunError(
            f"policy {policy!r} has no checkpoint {', '.join(missing)} (has {', '.join(names)})"
        )
    people = dataset_subjects(workspace.root, subjects)
    trials = make_trials(people, plan.behaviours, plan.trials_per_subject(len(people)),
                         plan.seed)  # fmt: skip
    path = Path(out) if out else pol.root / BENCH_LOG
    rows = _read_log(path)
    seeds = sorted({str(r.get("seed")) for r in rows})
    if rows and seeds != [str(plan.seed)]:
        raise BenchRunError(
            f"{path} holds the trials of seed {', '.join(seeds)}, not {plan.seed}: bench another "
            "seed into another log (--out), or remove this one"
        )
    key = lambda r: (str(r["checkpoint"]), str(r["subject"]), int(r["trial"]), str(r["behaviour"]))
    have = {key(r) for r in rows}
    jobs = []
    for ck in wanted:
        todo = tuple(t for t in trials if (ck, t.subject.id, t.trial, t.behaviour) not in have)
        folder = path.parent / EPISODES_DIR / ck if episodes else None
        if todo:
            jobs.append(_Job(pol.name, pol.root, ck, todo, config, plan.seed, folder))
    queued = {j.checkpoint for j in jobs}
    done = len(wanted) - len(jobs)
    if on_checkpoint is not None:
        for k, ck in enumerate(c for c in wanted if c not in queued):
            on_checkpoint(ck, k + 1, len(wanted))
    bar = tqdm(total=len(wanted), initial=done, desc=f"bench {policy}", unit="ckpt",
               disable=not progress)  # fmt: skip
    order = {c: i for i, c in enumerate(names)}

    def landed(ck: str, new: list[dict], wall: float) -> None:
        nonlocal rows, done
        rows = sorted(rows + new, key=lambda r: (order.get(r["checkpoint"], -1), r["subject"],
                                                 r["behaviour"], int(r["trial"])))  # fmt: skip
        _write_log(path, rows)
        done += 1
        if on_checkpoint is not None:
            on_checkpoint(ck, done, len(wanted))
        rate = sum(r["success"] for r in new) / len(new)
        bar.update(1)
        bar.set_postfix(sr=f"{100 * rate:.0f}%")
        log.info("benched %s %s: SR %.0f%% over %d trials in %.1f s", policy, ck, 100 * rate,
                 len(new), wall)  # fmt: skip

    try:
        for result in parallel_map(_bench_checkpoint, jobs, engine=engine, workers=workers,
                                   folder=path.parent, ray=ray):  # fmt: skip
            landed(*result)
    finally:
        bar.close()
    return path
