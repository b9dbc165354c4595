"""A policy zoo: many checkpoints of visibly different quality, built, scored and benched in
one resumable call, so that the evaluation criteria have something worth ranking.

Example:
    >>> from neme.evaluation.zoo import ZooConfig, default_zoo
    >>> zoo = default_zoo()
    >>> [m.name for m in zoo.members]                      # doctest: +NORMALIZE_WHITESPACE
    ['xbg_s0', 'xbg_s1', 'xbg_s2', 'xbg_rgb_s0', 'xbg_rgb_s1', 'xbg_rgb_s2',
     'tf_s0', 'tf_s1', 'xbg_d25_s0', 'xbg_d25_s1']
    >>> zoo.checkpoints                                    # 10 members x 12 epochs
    120
    >>> ZooConfig.from_dict(zoo.to_dict()) == zoo
    True
    >>> ZooConfig.from_dict({"members": [], "trails": 3})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    neme.evaluation.zoo.ZooError: unknown ZooConfig field(s) ['trails']; valid fields: [...]
    >>> # build_zoo("data/demo")                           # train, roll out, score, bench

The default zoo (:func:`default_zoo`), 12 epochs each with the paper's protocol otherwise
(:class:`~neme.evaluation.policies.configuration.PolicyConfig`):

- ``xbg_s0..2``: XBG (LSTM, full observation), seeds 0, 1, 2;
- ``xbg_rgb_s0..2``: XBG-RGB (LSTM, keypoints on the image plane), seeds 0, 1, 2;
- ``tf_s0..1``: a small Transformer encoder (1 layer, width 64) on the full observation,
  seeds 0, 1 (about five times the LSTM's training time, hence two seeds);
- ``xbg_d25_s0..1``: XBG trained on a quarter of the training data (``data_fraction`` 0.25:
  the first quarter of every training recording), seeds 0, 1.

:func:`build_zoo` does, for each member in turn: train it into ``policies/<name>/``
(:func:`~neme.evaluation.policies.training.ensure_policy`), roll every checkpoint out on the
test split, score every checkpoint with the workspace's default NeME
(:func:`~neme.evaluation.scoring.score_policies`) and bench every checkpoint in the
closed loop with the demo's protocol (:data:`neme.bench.deploy.PROTOCOL_TRIALS` trials per behaviour
and checkpoint, shared by the test subjects). Everything is resumed: a member trained with
the same config is kept, rollouts and scores already there are kept (the score cache), and the
bench runs only the trials its log lacks, so a second call trains and benches nothing. A
folder trained with another config is refused before anything is built. Bench trials are not
kept as MCAP episodes by default (``episodes``: about 20 MB per checkpoint, the trial log is
what the evaluation reads).

A zoo file is the JSON form of :class:`ZooConfig` (:meth:`ZooConfig.read`); unknown fields are
refused, naming them and the file::

    {"members": [{"name": "xbg_s0", "config": {"variant": "full", "seed": 0}},
                 {"name": "tf_s0", "config": {"architecture": "transformer", "seed": 0}}],
     "behaviours": ["wave", "shake", "pick", "still"], "trials": null, "episodes": false}
"""

from __future__ import annotations

import contextlib
import functools
import json
import logging
import os
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from neme.cluster import RayOptions
from neme.errors import NemeError
from neme.evaluation.policies.configuration import BASELINES, PolicyConfig
from neme.evaluation.policies.errors import PolicyError
from neme.fields import check_fields

__all__ = [
    "STAGES",
    "ZooConfig",
    "ZooError",
    "ZooMember",
    "ZooMemberReport",
    "ZooResult",
    "build_zoo",
    "default_zoo",
]

log = logging.getLogger(__name__)

#: What :func:`build_zoo` does for each member, in order (the keys of its timings).
STAGES: tuple[str, ...] = ("train", "rollouts", "score", "bench")
#: The behaviours of the paper's protocol, benched by default.
_PROTOCOL_BEHAVIOURS: tuple[str, ...] = ("wave", "shake", "pick", "still")
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
_TRANSFORMER = (
    "Transformer behaviour cloning: a one-layer encoder over the human's 3-D keypoints "
    "(RGB + depth), joints and motor currents"
)


class ZooError(NemeError, ValueError):
    """A zoo that cannot be built as written; the message names the member or field."""


@dataclass(frozen=True)
class ZooMember:
    """One policy of a zoo, trained into ``policies/<name>/``.

    Attributes:
        name: the policy's folder and name (letters, digits, ``_``, ``-``, ``.``).
        config: how it is trained.
        description: a sentence for its ``policy.json``; ``None``: the variant's.
    """

    name: str
    config: PolicyConfig = field(default_factory=PolicyConfig)
    description: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME.fullmatch(self.name):
            raise ZooError(
                f"ZooMember.name={self.name!r} must be a folder name: letters, digits, "
                "'_', '-' or '.', starting with a letter or digit"
            )
        if not isinstance(self.config, PolicyConfig):
            raise ZooError(f"ZooMember {self.name!r}: config must be a PolicyConfig")

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: the config's observation only when it is not the variant's default."""
        config = self.config.to_dict()
        if PolicyConfig(self.config.variant).observation == self.config.observation:
            del config["observation"]
        d: dict[str, Any] = {"name": self.name, "config": config}
        if self.description is not None:
            d["description"] = self.description
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "") -> ZooMember:
        """Inverse of :meth:`to_dict`; unknown fields (of the member or its config) are
        refused with ``where`` and the member's name in the message."""
        check_fields(cls, d, ZooError, where)
        name = d.get("name")
        if name is None:
            raise ZooError(f"{where + ': ' if where else ''}a zoo member needs a name")
        try:
            config = PolicyConfig.from_dict(d.get("config") or {})
        except (PolicyError, TypeError, ValueError) as exc:
            raise ZooError(f"{where + ': ' if where else ''}member {name!r}: {exc}") from None
        return cls(name, config, d.get("description"))


@dataclass(frozen=True)
class ZooConfig:
    """The policies of a zoo and how their checkpoints are benched.

    Attributes:
        members: the policies, built in this order.
        behaviours: the bench's behaviours (the paper's protocol: wave, shake, pick, still).
        trials: bench trials per behaviour, checkpoint and test subject; ``None``: the demo
            protocol, ``ceil(PROTOCOL_TRIALS / test subjects)``.
        bench_seed: the seed of the bench's trials.
        episodes: also keep every bench trial as an MCAP episode (off: only the trial log).
    """

    members: tuple[ZooMember, ...]
    behaviours: tuple[str, ...] = _PROTOCOL_BEHAVIOURS
    trials: int | None = None
    bench_seed: int = 0
    episodes: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "members", tuple(self.members))
        object.__setattr__(self, "behaviours", tuple(self.behaviours))
        if not self.members:
            raise ZooError("ZooConfig.members is empty: a zoo needs at least one member")
        names = [m.name for m in self.members]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ZooError(f"ZooConfig.members: the name(s) {twice} are used more than once")
        t = self.trials
        if t is not None and (isinstance(t, bool) or not isinstance(t, int) or t < 1):
            raise ZooError(f"ZooConfig.trials={t!r} must be a positive int or None")
        from neme.bench.deploy import BenchPlan, BenchRunError

        try:
            BenchPlan(self.behaviours, self.trials or 1, self.bench_seed)
        except BenchRunError as exc:
            raise ZooError(f"ZooConfig.behaviours: {exc}") from None

    @property
    def checkpoints(self) -> int:
        """Checkpoints of the whole zoo (one per member and epoch)."""
        return sum(m.config.epochs for m in self.members)

    def member(self, name: str) -> ZooMember:
        """The member called ``name``."""
        for m in self.members:
            if m.name == name:
                return m
        raise ZooError(f"no zoo member {name!r}; members: {', '.join(self.names)}")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.members)

    def to_dict(self) -> dict[str, Any]:
        return {
            "members": [m.to_dict() for m in self.members],
            "behaviours": list(self.behaviours),
            "trials": self.trials,
            "bench_seed": self.bench_seed,
            "episodes": self.episodes,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "") -> ZooConfig:
        """Inverse of :meth:`to_dict`; unknown fields anywhere are refused, naming them."""
        check_fields(cls, d, ZooError, where)
        members = d.get("members")
        if not isinstance(members, Sequence) or isinstance(members, str):
            raise ZooError(f"{where + ': ' if where else ''}members must be a list of members")
        at = f"{where}: " if where else ""
        d = dict(d)
        d["members"] = tuple(
            ZooMember.from_dict(m, f"{at}members[{i}]".strip()) for i, m in enumerate(members)
        )
        if "behaviours" in d:
            d["behaviours"] = tuple(d["behaviours"])
        try:
            return cls(**d)
        except ZooError as exc:
            raise ZooError(f"{at}{exc}") from None

    @classmethod
    def read(cls, path: str | os.PathLike) -> ZooConfig:
        """Read a zoo file (the JSON of :meth:`to_dict`).

        Raises:
            ZooError: not JSON, or not a zoo (the message names the file and the field).
        """
        path = Path(path)
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ZooError(f"{path}: not a JSON zoo file ({exc})") from None
        return cls.from_dict(d, str(path))

    def write(self, path: str | os.PathLike) -> Path:
        """Write the zoo file atomically; returns its path."""
        from neme.io.atomic import atomic_file

        path = Path(path)
        with atomic_file(path, "w", encoding="utf-8") as f:
            f.write(json.dumps(self.to_dict(), indent=2) + "\n")
        return path


def default_zoo(epochs: int = 12) -> ZooConfig:
    """The default zoo (module docstring): 10 members, ``epochs`` checkpoints each."""
    xbg, rgb = BASELINES["xbg"][1], BASELINES["xbg_rgb"][1]
    members = [
        *(
            ZooMember(f"xbg_s{s}", PolicyConfig("full", epochs=epochs, seed=s), xbg)
            for s in range(3)
        ),
        *(
            ZooMember(f"xbg_rgb_s{s}", PolicyConfig("image2d", epochs=epochs, seed=s), rgb)
            for s in range(3)
        ),
        *(
            ZooMember(
                f"tf_s{s}",
                PolicyConfig("full", architecture="transformer", epochs=epochs, seed=s),
                _TRANSFORMER,
            )
            for s in range(2)
        ),
        *(
            ZooMember(
                f"xbg_d25_s{s}",
                PolicyConfig("full", epochs=epochs, seed=s, data_fraction=0.25),
                xbg + ", on the first quarter of every training recording",
            )
            for s in range(2)
        ),
    ]
    return ZooConfig(tuple(members))


@dataclass
class ZooMemberReport:
    """What :func:`build_zoo` did for one member.

    Attributes:
        name: the member.
        path: its policy folder.
        trained: whether it was trained now (``False``: kept from before).
        rollouts: rollout files written now.
        scored: checkpoints scored now (the others came from the score cache).
        trials: bench trials run now.
        seconds: wall time per stage (:data:`STAGES`; ``bench`` absent when not benched).
    """

    name: str
    path: Path
    trained: bool = False
    rollouts: int = 0
    scored: int = 0
    trials: int = 0
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def built(self) -> bool:
        """Whether anything was made for this member now."""
        return self.trained or bool(self.rollouts or self.scored or self.trials)


@dataclass
class ZooResult:
    """What :func:`build_zoo` built: a report per member, in the zoo's order."""

    root: Path
    members: list[ZooMemberReport]

    @property
    def seconds(self) -> dict[str, dict[str, float]]:
        """Member -> stage -> wall time (s)."""
        return {m.name: dict(m.seconds) for m in self.members}

    def stage_seconds(self) -> dict[str, float]:
        """Stage -> wall time summed over the members."""
        return {s: sum(m.seconds.get(s, 0.0) for m in self.members) for s in STAGES}

    @property
    def policies(self) -> dict[str, Path]:
        return {m.name: m.path for m in self.members}


def _trial_rows(path: Path) -> int:
    """Trials in a bench log (0 when there is none)."""
    import csv

    if not path.is_file():
        return 0
    with path.open(newline="", encoding="utf-8") as f:
        return sum(1 for _ in csv.DictReader(f))


@dataclass(frozen=True)
class _MemberJob:
    """One member's train, rollout and score stages: what a worker needs."""

    root: Path
    member: ZooMember
    folder: Path
    progress: bool
    threads: int | None


@functools.lru_cache(maxsize=1)
def _scoring_inputs(root: str, manifest_sha256: str, neme_files: tuple) -> tuple:
    """The test recordings, the default NeME and its seed members of a data root, read once per
    process for every member scored in it (again when the manifest or a NeME file changes)."""
    from neme.classifier.predict import Predictor
    from neme.evaluation.ensemble import seed_members
    from neme.workspace import Workspace

    ws = Workspace(root)
    neme_dir = ws.default_classifier().path
    members = [Predictor.from_checkpoint(p) for p in seed_members(neme_dir)]
    return ws.read_split("test"), Predictor.from_checkpoint(neme_dir), members


def _build_member(job: _MemberJob) -> ZooMemberReport:
    """Train, roll out and score one member (in this process or a worker's)."""
    from neme.cluster import check_visible
    from neme.evaluation.policies.rollout import rollout_policy
    from neme.evaluation.policies.training import ensure_policy
    from neme.evaluation.scoring import score_policies
    from neme.io.rollouts import ROLLOUTS_DIR, load_policy
    from neme.workspace import Workspace

    check_visible(job.root)
    member, pdir, progress = job.member, job.folder, job.progress
    report = ZooMemberReport(member.name, pdir)
    t = time.perf_counter()
    report.trained = ensure_policy(job.root, pdir, member.config, progress, name=member.name,
                                   description=member.description, threads=job.threads)  # fmt: skip
    report.seconds["train"] = time.perf_counter() - t
    t = time.perf_counter()
    before = sum(1 for _ in (pdir / ROLLOUTS_DIR).glob("*/*.npz"))
    paths = rollout_policy(pdir, job.root, "test", progress, threads=job.threads)
    report.rollouts = len(paths) - before
    report.seconds["rollouts"] = time.perf_counter() - t
    t = time.perf_counter()
    ws = Workspace(job.root)
    neme_dir = ws.default_classifier().path
    stamp = tuple(sorted((str(f), f.stat().st_mtime_ns) for f in neme_dir.parent.rglob("*")
                         if f.is_file()))  # fmt: skip
    recordings, predictor, ensemble = _scoring_inputs(str(job.root), ws.manifest_sha256(), stamp)
    (scores,) = score_policies(
        [load_policy(pdir)],
        recordings,
        predictor,
        kinematics=ws.kinematics,
        progress=progress,
        ensemble=ensemble,
    )
    report.scored = int(scores.timing.get("scored", 0))
    report.seconds["score"] = time.perf_counter() - t
    return report


def build_zoo(
    root: str | os.PathLike,
    config: ZooConfig | None = None,
    *,
    bench: bool = True,
    workers: int = 1,
    progress: bool = True,
    threads: int | None = 1,
    engine: str = "local",
    ray: RayOptions | None = None,
) -> ZooResult:
    """Train, roll out, score and bench every member of a zoo in the data root ``root`` (a
    synthetic dataset with a NeME under ``neme/``); what exists is kept (module docstring).

    >>> # result = build_zoo("data/demo", default_zoo())
    >>> # result.seconds["xbg_s0"]     # {'train': 61.2, 'rollouts': 3.1, 'score': 9.8, 'bench': 312.0}

    Args:
        root: the data root: dataset (``dataset.json``), NeME and ``policies/``.
        config: the zoo (default :func:`default_zoo`).
        bench: bench every checkpoint (``False``: train, roll out and score only).
        workers: with the local engine, checkpoints benched at once, one process each.
        progress: progress bars (the zoo's and each stage's).
        threads: torch threads while training and rolling out (the Ray engine: 1).
        engine: ``local`` (members one after another in this process) or ``ray``: each
            member's train, rollout and score stages as a Ray task of one CPU, then every
            checkpoint's bench as a task (:func:`neme.cluster.parallel_map`), on the cluster
            of ``ray`` (default: a private one, its files under ``<root>/policies/ray/``).

    Raises:
        PolicyExistsError: a member's folder holds a policy trained with another config or
            dataset (nothing is built then; the message says what differs).
        UnknownClassifierError: the data root has no NeME to score with.
        BenchError: the dataset was not made by the synthetic world (with ``bench``).
        EngineError: Ray missing, or a Ray task that failed for good.
    """
    from tqdm.auto import tqdm

    from neme.cluster import check_engine, parallel_map, ray_session
    from neme.evaluation.policies.errors import PolicyExistsError
    from neme.evaluation.policies.training import policy_differences
    from neme.io.rollouts import POLICIES_DIR
    from neme.workspace import Workspace

    check_engine(engine)
    config = default_zoo() if config is None else config
    root = Path(root)
    ws = Workspace(root)
    folders = {m.name: root / POLICIES_DIR / m.name for m in config.members}
    clashes = [
        f"{m.name} ({'; '.join(d)})"
        for m in config.members
        if (d := policy_differences(folders[m.name], m.config, root))
    ]
    if clashes:
        raise PolicyExistsError(
            f"{root / POLICIES_DIR}: these zoo members were trained differently: "
            f"{', '.join(clashes)}; remove their folders or rename the members"
        )
    ws.default_classifier()  # no NeME to score with: say so before anything is trained
    plan = None
    if bench:
        from neme.bench.deploy import BenchPlan
        from neme.bench.world import dataset_subjects

        people = len(dataset_subjects(root, "test"))
        trials = config.trials or BenchPlan().trials_per_subject(people)
        plan = BenchPlan(config.behaviours, trials, config.bench_seed)
    remote = engine == "ray"
    jobs = [
        _MemberJob(root, m, folders[m.name], progress and not remote, 1 if remote else threads)
        for m in config.members
    ]
    session = ray_session(root / POLICIES_DIR, ray) if remote else contextlib.nullcontext()
    bar = tqdm(total=len(jobs), desc="zoo", unit="policy", disable=not progress)
    reports: dict[str, ZooMemberReport] = {}
    with session:
        for report in parallel_map(_build_member, jobs, engine=engine, ray=ray,
                                   folder=root / POLICIES_DIR):  # fmt: skip
            if plan is not None:
                _bench_member(ws, report, plan, config, progress and not remote, workers,
                              engine, ray)  # fmt: skip
            log.info(
                "zoo member %s: %s in %s",
                report.name,
                "built" if report.built else "already built",
                ", ".join(f"{s} {v:.1f} s" for s, v in report.seconds.items()),
            )
            reports[report.name] = report
            bar.set_postfix_str(report.name)
            bar.update()
    bar.close()
    return ZooResult(root, [reports[m.name] for m in config.members])


def _bench_member(ws, report, plan, config, progress, workers, engine, ray) -> None:
    """Bench one built member's checkpoints (only the trials its log lacks)."""
    from neme.bench.deploy import BENCH_LOG, bench_policy

    t = time.perf_counter()
    before = _trial_rows(report.path / BENCH_LOG)
    bench_policy(ws, report.name, plan=plan, progress=progress, episodes=config.episodes,
                 workers=workers, engine=engine, ray=ray)  # fmt: skip
    report.trials = _trial_rows(report.path / BENCH_LOG) - before
    report.seconds["bench"] = time.perf_counter() - t
