"""A config read back from a dict with a mistyped key is refused, naming the valid keys."""

from __future__ import annotations

import pytest

from neme.classifier.models.registry import ModelConfig, ModelConfigError
from neme.classifier.train import TrainConfig, TrainError
from neme.evaluation.policies.observations import ObservationError, ObservationSpec
from neme.evaluation.policies.xbg import PolicyConfig, PolicyError


@pytest.mark.parametrize(
    "cls, error",
    [
        (ModelConfig, ModelConfigError),
        (TrainConfig, TrainError),
        (PolicyConfig, PolicyError),
        (ObservationSpec, ObservationError),
    ],
)
def test_a_mistyped_key_is_refused_with_the_valid_ones(cls, error):
    good = cls().to_dict()
    assert cls.from_dict(good).to_dict() == good
    bad = dict(good, lerning_rate=0.1)
    with pytest.raises(
        error,
        match=rf"unknown {cls.__name__} field\(s\) \['lerning_rate'\]; "
        r"valid fields: \[.+\]",
    ) as refused:
        cls.from_dict(bad)
    assert all(repr(k) in str(refused.value) for k in good)
