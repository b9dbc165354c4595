"""A config read back from a dict with a mistyped key is refused, naming the valid keys."""

from __future__ import annotations

import pytest

from neme.classifier.models.registry import ModelConfig, ModelConfigError
from neme.classifier.train import TrainConfig, TrainError
from neme.errors import ConfigError
from neme.evaluation.policies import PolicyConfig, PolicyError
from neme.evaluation.policies.observations import ObservationError, ObservationSpec
from neme.recording import RecordingError, Segment
from neme.synth import SynthConfig, draw_subject
from neme.synth.subjects import Subject


@pytest.mark.parametrize(
    "make, error",
    [
        (ModelConfig, ModelConfigError),
        (TrainConfig, TrainError),
        (PolicyConfig, PolicyError),
        (ObservationSpec, ObservationError),
        (SynthConfig, ConfigError),
        (lambda: draw_subject(2, seed=0), ConfigError),
        (lambda: Segment(1.0, 2.5, "wave", author="ana", confidence=0.5), RecordingError),
    ],
    ids=lambda v: getattr(v, "__name__", ""),
)
def test_a_mistyped_key_is_refused_with_the_valid_ones(make, error):
    config = make()
    cls = type(config)
    good = config.to_dict()
    assert cls.from_dict(good).to_dict() == good
    bad = dict(good, lerning_rate=0.1)
    with pytest.raises(
        error,
        match=rf"unknown {cls.__name__} field\(s\) \['lerning_rate'\]; "
        r"valid fields: \[.+\]",
    ) as refused:
        cls.from_dict(bad)
    assert all(repr(k) in str(refused.value) for k in good)


def test_every_config_read_from_a_dict_uses_check_fields():
    import inspect

    from neme.classifier.models.checkpoint import (
        ClassifierSection,
        Normalisation,
        TrainingRecord,
        WeightsRecord,
    )

    for cls in (
        ModelConfig,
        TrainConfig,
        SynthConfig,
        Subject,
        Segment,
        ClassifierSection,
        Normalisation,
        TrainingRecord,
        WeightsRecord,
    ):
        assert "check_fields(" in inspect.getsource(cls.from_dict), cls.__name__


def test_a_segment_of_a_label_file_with_a_mistyped_key_is_refused():
    with pytest.raises(RecordingError, match=r"unknown Segment field\(s\) \['behavior'\]"):
        Segment.from_dict({"start_s": 0.0, "end_s": 1.0, "behaviour": "wave", "behavior": "x"})
