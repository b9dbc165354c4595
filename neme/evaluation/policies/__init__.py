"""Behaviour-cloning policies for ergoCub whose rollouts NeME evaluates (XBG, XBG-RGB).

Example:
    >>> from neme.evaluation.policies import PolicyConfig, ObservationSpec
    >>> PolicyConfig().window, PolicyConfig().horizon, PolicyConfig().epochs
    (16, 10, 12)
    >>> ObservationSpec("image2d").num_features       # keypoints (u, v) + joints + currents
    59
    >>> # build_baselines("data/demo", "data/demo")   # trains xbg + xbg_rgb, writes rollouts

Modules: :mod:`neme.evaluation.policies.observations` (what a policy sees: the human's keypoints in 3-D or
on the head camera's image plane, plus proprioception) and :mod:`neme.evaluation.policies.xbg` (training
with a checkpoint per epoch, offline open-loop rollouts, the two baselines).
"""

from neme.evaluation.policies.observations import (
    VARIANTS,
    ObservationError,
    ObservationSpec,
    keypoints_3d,
    observe,
    project_keypoints,
)
from neme.evaluation.policies.xbg import (
    BASELINES,
    PolicyConfig,
    PolicyError,
    PolicyExistsError,
    XBGPolicy,
    build_baselines,
    checkpoint_name,
    rollout_policy,
    train_policy,
)

__all__ = [
    "BASELINES",
    "VARIANTS",
    "ObservationError",
    "ObservationSpec",
    "PolicyConfig",
    "PolicyError",
    "PolicyExistsError",
    "XBGPolicy",
    "build_baselines",
    "checkpoint_name",
    "keypoints_3d",
    "observe",
    "project_keypoints",
    "rollout_policy",
    "train_policy",
]
