"""Dataclass configs read back from dicts: unknown keys are refused, naming the valid ones.

Example::

    >>> import dataclasses
    >>> @dataclasses.dataclass
    ... class Config:
    ...     lr: float = 1e-3
    >>> check_fields(Config, {"lr": 0.1})
    >>> check_fields(Config, {"learning_rate": 0.1}, ValueError)
    Traceback (most recent call last):
    ...
    ValueError: unknown Config field(s) ['learning_rate']; valid fields: ['lr']
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any


def check_fields(cls: type, d: Mapping[str, Any], error: type[Exception] = ValueError) -> None:
    """Raise ``error`` if ``d`` has keys that are not fields of the dataclass ``cls``."""
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise error(f"unknown {cls.__name__} field(s) {unknown}; valid fields: {sorted(names)}")
