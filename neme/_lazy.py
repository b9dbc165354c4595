"""Names a package exports but loads on first use, so that importing it stays cheap.

Example:
    >>> __getattr__ = lazy_exports("neme.io", {"recording_info": "neme.io.mcap"})
    >>> __getattr__("recording_info").__name__
    'recording_info'
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(package: str, names: Mapping[str, str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``package``: each of ``names`` is imported from its module
    (a full module name) when first asked for."""

    def __getattr__(name: str) -> Any:
        if name in names:
            return getattr(importlib.import_module(names[name]), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__
