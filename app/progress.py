"""The bench in the background of the app: its process, and the line the page shows about it.

Example:
    >>> from app.progress import BenchJob, bench_status
    >>> job = BenchJob("data/demo")                 # `neme demo --data data/demo --quiet`
    >>> job.command[-4:]
    ['demo', '--data', 'data/demo', '--quiet']
    >>> # job.start(); bench_status(workspace, job)  -> 'bench: xbg 5/12 checkpoints, xbg_rgb waiting'

``neme app --data DIR --bench`` serves the page first and then runs ``neme demo`` on the data
root in a child process at a lower priority: the demo's built steps are skipped, its bench
resumes where it stopped, and the report is rewritten when it is done. The child writes each
policy's ``bench/status.json`` (:mod:`neme.bench.status`) and its trial log after every
checkpoint; the page polls both (:func:`bench_status`, and
:meth:`app.evaluate.EvaluationData.success_version` for the success rates it draws). Stopping
the app interrupts the child (SIGINT, as Ctrl+C does), which records where it stopped.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

log = logging.getLogger(__name__)

__all__ = ["BenchJob", "bench_status"]


class BenchJob:
    """The background process that benches the demo policies (``neme demo`` by default).

    ``command``: another command to run instead (a list of arguments).
    """

    def __init__(self, data_root: str | os.PathLike, command: Sequence[str] | None = None):
        self.data_root = Path(data_root)
        self.command = list(command) if command is not None else [
            sys.executable, "-m", "neme.cli", "demo", "--data", str(data_root), "--quiet",
        ]  # fmt: skip
        self._proc: subprocess.Popen | None = None
        self.started = 0.0

    def start(self) -> None:
        """Start the process (once; the app's output shows its log lines)."""
        if self._proc is not None:
            return
        self.started = time.time()
        self._proc = subprocess.Popen(self.command)
        if hasattr(os, "setpriority"):  # below the page's, before the child starts its threads
            with contextlib.suppress(OSError):
                os.setpriority(os.PRIO_PROCESS, self._proc.pid, 10)
        log.info("bench started in the background (pid %d)", self._proc.pid)

    @property
    def pid(self) -> int | None:
        """The process id (None before :meth:`start`)."""
        return None if self._proc is None else self._proc.pid

    def running(self) -> bool:
        """Whether the process has started and not ended."""
        return self._proc is not None and self._proc.poll() is None

    @property
    def returncode(self) -> int | None:
        """The exit code once ended (None: not started or still running)."""
        return None if self._proc is None else self._proc.poll()

    def stop(self, timeout: float = 15.0) -> None:
        """Interrupt the process (SIGINT, so it records where it stopped), then kill it if it
        has not ended within ``timeout`` seconds."""
        if not self.running():
            return
        assert self._proc is not None
        self._proc.send_signal(signal.SIGINT)
        try:
            self._proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()


def bench_status(workspace, job: BenchJob | None = None) -> str:
    """The page's line about the bench: ``bench: xbg 5/12 checkpoints, xbg_rgb waiting``, from
    each policy's ``bench/status.json``; empty when no policy was ever benched this way.

    Without a running ``job`` a ``running`` status is shown as stopped (its process is gone);
    with one, statuses older than its start are an earlier run's (it is starting).
    """
    from neme.bench.status import describe, read_status

    running = job is not None and job.running()
    statuses = [read_status(p.root) for p in workspace.policies()]
    if running and all(s is None or s.updated < job.started for s in statuses):
        return "bench: starting (building what the demo lacks, then benching)…"
    line = describe(statuses, stale=not running)
    if not line:
        return ""
    finished = all(s is None or s.state == "done" for s in statuses)
    if running and finished:
        line += "; writing the report"
    elif job is not None and job.returncode not in (None, 0):
        line += f" (the bench process ended with exit code {job.returncode})"
    return line
