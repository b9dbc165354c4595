"""The synthetic HRI world: subjects cue behaviours, a teleoperated ergoCub responds.

Example:
    >>> from neme.synth import SynthConfig, draw_subject, generate_session
    >>> rec = generate_session(draw_subject(2, seed=0), minutes=1, seed=7, config=SynthConfig())
    >>> rec.joints.shape, rec.meta.source
    ((6000, 21), 'synthetic')

``generate_dataset(out_dir)`` writes ``recordings/<id>.mcap`` and ``dataset.json`` (subject-wise
splits, recording ids and durations, and a ``synthetic`` section with the seed, config and the
subjects' styles), read back by :class:`neme.workspace.Workspace`: see ``data/README.md``. Everything is deterministic for a seed; difficulty is one knob
(:class:`SynthConfig`).
"""

from neme.synth.config import (
    EPOCH_ISO,
    EPOCH_S,
    MAX_JOINT_ACCELERATION,
    MAX_JOINT_VELOCITY,
    SynthConfig,
)
from neme.synth.dataset import generate_dataset
from neme.synth.human_motion import KEYPOINTS
from neme.synth.session import generate_session
from neme.synth.subjects import Subject, draw_subject, draw_subjects, split_subjects

__all__ = [
    "SynthConfig",
    "Subject",
    "draw_subject",
    "draw_subjects",
    "split_subjects",
    "generate_session",
    "generate_dataset",
    "KEYPOINTS",
    "MAX_JOINT_VELOCITY",
    "MAX_JOINT_ACCELERATION",
    "EPOCH_S",
    "EPOCH_ISO",
]
