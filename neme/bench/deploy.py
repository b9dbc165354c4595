"""Deploying a policy's checkpoints on the bench: the protocol's trials in the closed loop, each
refereed, written as a trial log that the reports and the selection read.

Example:
    >>> BenchPlan().behaviours, BenchPlan().trials          # the paper's protocol per subject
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
from neme.errors import NemeError
from neme.fields import check_numbers

log = logging.getLogger(__name__)

__all__ = ["BENCH_LOG", "EPISODES_DIR", "BenchPlan", "BenchRunError", "bench_policy"]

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
    """Which trials a checkpoint is benched on: every behaviour with every test subject,
    ``trials`` times each (the paper: 3 people x 10 trials per behaviour), from ``seed``."""

    behaviours: tuple[str, ...] = ("wave", "shake", "pick", "still")
    trials: int = 10
    seed: int = 0

    def __post_init__(self) -> None:
        unknown = [b for b in self.behaviours if b not in BENCH_BEHAVIOURS]
        if unknown or not self.behaviours:
            raise BenchRunError(
                f"BenchPlan.behaviours: {unknown or 'none'} not among {', '.join(BENCH_BEHAVIOURS)}"
            )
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
) -> Path:
    """Bench the checkpoints of ``policy`` (default all) of a :class:`neme.workspace.Workspace`
    on ``plan``'s trials with the dataset's test subjects; returns the trial log's path
    (default ``policies/<policy>/bench/trials.csv``). ``on_checkpoint(checkpoint, done, total)``
    is called once a checkpoint's trials are in the log (benched now or before).

    With ``episodes`` every trial is also written as an MCAP recording (the human, the
    robot's measured joints, the payload, the referee's events and verdict;
    :mod:`neme.bench.recording`) to
    ``episodes/<checkpoint>/<subject>_<behaviour>_<trial:02d>.mcap`` beside the trial log, so
    that each trial can be replayed (``neme app``).

    Raises:
        PolicyError: an unknown policy. BenchRunError: an unknown checkpoint.
    """
    from tqdm.auto import tqdm

    from neme.bench.policy import XBGAdapter
    from neme.bench.referee import judge_all
    from neme.bench.world import BenchConfig, BenchWorld, dataset_test_subjects, make_trials
    from neme.evaluation.policies.modeling import CHECKPOINTS_DIR

    config = config or BenchConfig(seed=plan.seed)
    pol = workspace.policy(policy)  # a PolicyError names the known ones
    names = list(pol.checkpoint_names)
    wanted = list(checkpoints) if checkpoints else names
    missing = [c for c in wanted if c not in names]
    if missing:
        raise BenchRunError(
            f"policy {policy!r} has no checkpoint {', '.join(missing)} (has {', '.join(names)})"
        )
    subjects = dataset_test_subjects(workspace.root)
    trials = make_trials(subjects, plan.behaviours, plan.trials, plan.seed)
    path = Path(out) if out else pol.root / BENCH_LOG
    rows = _read_log(path)
    key = lambda r: (str(r["checkpoint"]), str(r["subject"]), int(r["trial"]), str(r["behaviour"]))
    have = {key(r) for r in rows if str(r.get("seed")) == str(plan.seed)}
    bar = tqdm(wanted, desc=f"bench {policy}", unit="ckpt", disable=not progress)
    for ck in bar:
        keys = {(ck, t.subject.id, t.trial, t.behaviour) for t in trials}
        if keys <= have:
            if on_checkpoint is not None:
                on_checkpoint(ck, wanted.index(ck) + 1, len(wanted))
            continue
        t0 = time.perf_counter()
        adapter = XBGAdapter.from_checkpoint(pol.root / CHECKPOINTS_DIR / ck)
        eps = BenchWorld(trials, config).run(adapter)
        verdicts = judge_all(eps)
        wall = time.perf_counter() - t0
        if episodes:
            _write_episodes(path.parent / EPISODES_DIR / ck, eps, verdicts, pol.name, ck, config)
        rows = [
            r for r in rows if not (r["checkpoint"] == ck and str(r.get("seed")) == str(plan.seed))
        ]
        for spec, v in zip(trials, verdicts):
            rows.append(
                {
                    "policy": pol.name,
                    "checkpoint": ck,
                    "subject": spec.subject.id,
                    "trial": spec.trial,
                    "behaviour": spec.behaviour,
                    "success": int(v.success),
                    "reason": v.reason,
                    "failed_rule": v.failed_rule or "",
                    "failed_at_s": "" if v.failed_at_s is None else f"{v.failed_at_s:.1f}",
                    "seed": plan.seed,
                    "wall_s": f"{wall:.2f}",
                }
            )
        _write_log(path, rows)
        if on_checkpoint is not None:
            on_checkpoint(ck, wanted.index(ck) + 1, len(wanted))
        rate = sum(v.success for v in verdicts) / len(verdicts)
        bar.set_postfix(sr=f"{100 * rate:.0f}%")
        log.info("benched %s %s: SR %.0f%% over %d trials in %.1f s", policy, ck, 100 * rate,
                 len(verdicts), wall)  # fmt: skip
    return path
