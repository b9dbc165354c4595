"""The closed-loop bench: policies deployed in the simulated HRI world, the payload simulated by
MuJoCo, each trial refereed by the paper's success protocol.

Example:
    >>> from neme.bench import PayloadWorld
    >>> PayloadWorld(n_trials=3).n
    3
"""

from neme.bench.episode import Episode
from neme.bench.payload import HAND_LINKS, HandPoses, PayloadConfig, PayloadWorld
from neme.bench.policy import (
    BenchPolicy,
    BenchPolicyError,
    ReplayPolicy,
    RestPolicy,
    XBGAdapter,
    load_bench_policy,
)
from neme.bench.recording import EpisodeFileError, EpisodeRecord, read_episode, write_episode
from neme.bench.referee import (
    RefereeConfig,
    RefereeConfigError,
    Verdict,
    judge,
    judge_all,
    validate_referee,
    verdicts_frame,
)
from neme.bench.world import (
    BenchConfig,
    BenchError,
    BenchWorld,
    TrialPlan,
    TrialSpec,
    dataset_subjects,
    make_trials,
    plan_trial,
)

__all__ = [
    "HAND_LINKS",
    "Episode",
    "EpisodeFileError",
    "EpisodeRecord",
    "read_episode",
    "write_episode",
    "RefereeConfig",
    "RefereeConfigError",
    "Verdict",
    "judge",
    "judge_all",
    "validate_referee",
    "verdicts_frame",
    "BenchConfig",
    "BenchError",
    "BenchPolicy",
    "BenchPolicyError",
    "BenchWorld",
    "HandPoses",
    "PayloadConfig",
    "PayloadWorld",
    "ReplayPolicy",
    "RestPolicy",
    "TrialPlan",
    "TrialSpec",
    "XBGAdapter",
    "load_bench_policy",
    "make_trials",
    "plan_trial",
    "dataset_subjects",
]
