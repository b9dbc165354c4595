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
    >>> check_fields(Config, {"learning_rate": 0.1}, ValueError, where="run.json")
    Traceback (most recent call last):
    ...
    ValueError: run.json: unknown Config field(s) ['learning_rate']; valid fields: ['lr']
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any


def check_fields(
    cls: type, d: Mapping[str, Any], error: type[Exception] = ValueError, where: str = ""
) -> None:
    """Raise ``error`` if ``d`` has keys that are not fields of the dataclass ``cls``.

    ``where`` (a file, or a file and a section) opens the message when given.
    """
    if not isinstance(d, Mapping):
        raise error(
            f"{where + ': ' if where else ''}{cls.__name__} must be a JSON object (a dict), "
            f"not {type(d).__name__}"
        )
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise error(
            f"{where + ': ' if where else ''}unknown {cls.__name__} field(s) {unknown}; "
            f"valid fields: {sorted(names)}"
        )
