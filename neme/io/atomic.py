"""Atomic file writes: nothing a user made is half-written or silently replaced.

Example:
    >>> from pathlib import Path
    >>> import tempfile
    >>> target = Path(tempfile.mkdtemp()) / "labels.json"
    >>> with atomic_file(target, "w") as f:
    ...     _ = f.write("{}")
    >>> target.read_text()
    '{}'

The data go to a temporary file in the target's folder, are flushed and fsynced, then renamed
over the target (or hard-linked to it when ``overwrite=False``, which fails if the name exists,
so a file that appeared meanwhile is never clobbered); the folder is fsynced last. On any error
the temporary file is removed and the target is untouched. New files get the usual permissions
(0666 less the umask), not the private 0600 of a bare temporary file.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from neme.errors import NemeError


class TargetExistsError(NemeError, FileExistsError):
    """The target exists (or appeared while writing) and overwriting was not allowed."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def fsync_dir(folder: Path) -> None:
    """Flush a folder's entries to disk (so a rename survives a crash); no-op where unsupported."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover (platforms without directory fds)
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_file(
    path: str | os.PathLike,
    mode: str = "wb",
    *,
    overwrite: bool = True,
    encoding: str | None = None,
) -> Iterator[IO]:
    """Open a temporary file that replaces ``path`` atomically when the block exits cleanly.

    Raises:
        TargetExistsError: ``overwrite=False`` and ``path`` exists (before or after writing).
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_file writes whole files: mode must be 'w' or 'wb', not {mode!r}")
    path = Path(path)
    if not overwrite and path.exists():
        raise TargetExistsError(f"{path} exists; not overwritten")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        if "b" in mode:
            f = os.fdopen(fd, mode)
        else:
            f = os.fdopen(fd, mode, encoding=encoding or "utf-8")
        with f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        if overwrite:
            os.replace(tmp, path)
        else:
            try:  # link() refuses an existing name: never clobber a file that appeared meanwhile
                os.link(tmp, path)
            except FileExistsError:
                raise TargetExistsError(f"{path} appeared while writing; not overwritten") from None
            os.unlink(tmp)
        fsync_dir(path.parent)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
