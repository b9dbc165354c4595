"""Behaviour-cloning policies for ergoCub whose rollouts NeME evaluates (XBG, XBG-RGB).

Example:
    >>> from neme.evaluation.policies import PolicyConfig, ObservationSpec
    >>> PolicyConfig().window, PolicyConfig().horizon, PolicyConfig().epochs
    (16, 10, 12)
    >>> ObservationSpec("image2d").num_features       # keypoints (u, v) + joints + currents
    59
    >>> # build_baselines("data/demo", "data/demo")   # trains xbg + xbg_rgb, writes rollouts

Modules:

- :mod:`~neme.evaluation.policies.observations`: what a policy sees, the human's keypoints in
  3-D or on the head camera's image plane, plus proprioception;
- :mod:`~neme.evaluation.policies.configuration`: :class:`PolicyConfig` (the paper's training
  protocol) and :data:`BASELINES`, the two policies of the paper;
- :mod:`~neme.evaluation.policies.modeling`: :class:`XBGPolicy`, the trained network with its
  observation and normalisers, and its checkpoints (one per epoch, :func:`checkpoint_name`);
- :mod:`~neme.evaluation.policies.processing`: normalisation, training windows with their
  horizon targets, the open-loop windows of a rollout;
- :mod:`~neme.evaluation.policies.episodes`: the recordings of a dataset split, observed;
- :mod:`~neme.evaluation.policies.training`: :func:`train_policy` (a checkpoint per epoch),
  :func:`ensure_policy` (train unless trained so before) and :func:`build_baselines`;
- :mod:`~neme.evaluation.policies.rollout`: :func:`rollout_policy`, offline open-loop rollouts;
- :mod:`~neme.evaluation.policies.errors`: :class:`PolicyError`, :class:`PolicyExistsError`.
"""

from neme.evaluation.policies.configuration import BASELINES, PolicyConfig
from neme.evaluation.policies.errors import PolicyError, PolicyExistsError
from neme.evaluation.policies.modeling import XBGPolicy, checkpoint_name
from neme.evaluation.policies.observations import (
    VARIANTS,
    ObservationError,
    ObservationSpec,
    keypoints_3d,
    observe,
    project_keypoints,
)
from neme.evaluation.policies.rollout import rollout_policy
from neme.evaluation.policies.training import (
    build_baselines,
    ensure_policy,
    policy_differences,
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
    "ensure_policy",
    "keypoints_3d",
    "observe",
    "policy_differences",
    "project_keypoints",
    "rollout_policy",
    "train_policy",
]
