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
from collections.abc import Iterable, Mapping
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


def check_numbers(
    config: Any,
    names: Iterable[str],
    error: type[Exception] = ValueError,
    *,
    positive: bool = True,
) -> None:
    """Raise ``error`` naming the first of the fields ``names`` of ``config`` that is not a
    finite number > 0 (``positive=False``: >= 0).

    Example::

        >>> import dataclasses
        >>> @dataclasses.dataclass
        ... class Limits:
        ...     speed: float = 1.0
        >>> check_numbers(Limits(), ["speed"])
        >>> check_numbers(Limits(speed=-1.0), ["speed"], positive=False)
        Traceback (most recent call last):
        ...
        ValueError: Limits.speed must be a number >= 0, not -1.0
    """
    import math

    for name in names:
        v = getattr(config, name)
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        if not ok or (v <= 0 if positive else v < 0):
            bound = "> 0" if positive else ">= 0"
            raise error(f"{type(config).__name__}.{name} must be a number {bound}, not {v!r}")
