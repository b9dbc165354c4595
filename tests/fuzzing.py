"""Mutated files for the readers' fuzz tests and ``benchmarks/fuzz_readers.py``.

A mutation is one of :data:`KINDS` applied at a random place of a file's bytes; every mutation
changes at least one byte. :func:`outcome` classifies what a reader made of the result:
``clear`` (a NeME error naming the file), ``traceback`` (any other exception), ``wrong data``
(read as if good, with values that differ from the original) or ``same data`` (read, equal to
the original: the bytes changed were not data, e.g. a writer's library name).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

KINDS = ("flip_bit", "flip_byte", "truncate", "zero_run", "random_run", "delete_run", "insert")


def mutate(data: bytes, rng: np.random.Generator, kind: str) -> bytes:
    """``data`` with one mutation of ``kind`` (at least one byte differs, or the length)."""
    b = bytearray(data)
    n = len(b)
    at = int(rng.integers(0, n))
    run = int(rng.integers(1, 64))
    if kind == "flip_bit":
        b[at] ^= 1 << int(rng.integers(0, 8))
    elif kind == "flip_byte":
        b[at] ^= int(rng.integers(1, 256))
    elif kind == "truncate":
        return bytes(b[: max(at, 1) if at < n - 1 else n - 1])
    elif kind == "zero_run":
        end = min(at + run, n)
        if not any(b[at:end]):
            b[at] = 0xFF
        else:
            b[at:end] = bytes(end - at)
    elif kind == "random_run":
        end = min(at + run, n)
        new = rng.integers(0, 256, end - at, dtype=np.uint8).tobytes()
        b[at:end] = new if new != bytes(b[at:end]) else bytes(x ^ 0xFF for x in new)
    elif kind == "delete_run":
        del b[at : min(at + run, n - 1) or at + 1]
    elif kind == "insert":
        b[at:at] = rng.integers(0, 256, run, dtype=np.uint8).tobytes()
    else:
        raise ValueError(f"unknown mutation {kind!r}")
    out = bytes(b)
    assert out != data
    return out


def outcome(
    path: Path, read: Callable[[Path], object], same: Callable[[object], bool]
) -> tuple[str, str]:
    """(class, message) of ``read(path)``: see the module docstring."""
    from neme.errors import NemeError

    try:
        value = read(path)
    except NemeError as e:
        text = str(e)
        return ("clear" if path.name in text and "\n" not in text.strip() else "unclear"), text
    except Exception as e:
        return "traceback", f"{type(e).__name__}: {e}"
    return ("same data" if same(value) else "wrong data"), ""


def same_recording(a, b) -> bool:
    """Whether two recordings have the same times, channels, values, segments and metadata."""
    if len(a) != len(b) or not np.array_equal(a.timestamps, b.timestamps):
        return False
    if set(a.channels) != set(b.channels) or a.segments != b.segments:
        return False
    for k, ch in a.channels.items():
        other = b.channels[k]
        if ch.names != other.names or not np.array_equal(ch.data, other.data, equal_nan=True):
            return False
    return (a.meta.id, a.meta.subject, a.meta.robot) == (b.meta.id, b.meta.subject, b.meta.robot)
