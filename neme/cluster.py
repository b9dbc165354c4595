"""Where the heavy steps run: this machine's process pool, or a Ray cluster.

Example:
    >>> from neme.cluster import ENGINES, RayOptions, parallel_map
    >>> ENGINES
    ('local', 'ray')
    >>> sorted(parallel_map(abs, [-2, 1, -3]))   # one worker: in this process, in order
    [1, 2, 3]
    >>> RayOptions(address="10.0.0.7:6379").private
    False

Engines:

- ``local`` (the default): a pool of ``workers`` processes (``spawn``, one torch thread each)
  on this machine, or this process when ``workers`` is 1.
- ``ray``: Ray tasks of one CPU each (the sweep uses Ray Tune, :mod:`neme.classifier.ray_sweep`).
  With no ``address`` a private single-node cluster is started for the run and stopped after
  it; with ``address`` (``HOST:PORT`` of a head started by ``ray start --head``, ``auto``, or
  ``ray://HOST:10001`` for Ray Client) the work goes to that cluster. Every node must have this
  package installed at the same version, and the run folder must be on a filesystem every node
  mounts: the tasks write their results there (checked at the start of every task).

Small-machine hygiene, for the private cluster: no dashboard, an object store capped at
``object_store_mb``, Ray's session files under the run folder (``<folder>/ray/``, through a
short link in the system's temporary folder when the path is too long for Ray's sockets; older
sessions are removed, so one session's logs stay), log files rotated at 1 MB with one backup,
no usage statistics, and token authentication with a token kept under the run folder (unless
the environment already chooses, ``RAY_AUTH_MODE``/``RAY_AUTH_TOKEN``). A cluster given by
``address`` keeps its own settings: those are chosen by whoever started it (``ray start``).
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import secrets
import shutil
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from neme.errors import ConfigError, NemeError

log = logging.getLogger(__name__)

ENGINES = ("local", "ray")
INSTALL = "pip install -e '.[ray]' (or pip install 'ray[tune]')"
RAY_DIR = "ray"
#: Ray's environment for the runs: quiet, no statistics sent, small rotated logs.
RAY_ENV = {
    "RAY_USAGE_STATS_ENABLED": "0",
    "RAY_ROTATION_MAX_BYTES": str(1 << 20),
    "RAY_ROTATION_BACKUP_COUNT": "1",
    "RAY_DEDUP_LOGS": "1",
    "RAY_AIR_NEW_OUTPUT": "0",
    "TUNE_DISABLE_AUTO_CALLBACK_LOGGERS": "1",
    "TUNE_MAX_PENDING_TRIALS_PG": "1",
}
#: what each Ray worker process runs with: one thread for torch and its math libraries.
WORKER_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
# AF_UNIX paths are at most 107 bytes; Ray adds about 60 to its temporary folder.
_SOCKET_BUDGET = 45

T = TypeVar("T")
R = TypeVar("R")


class EngineError(NemeError, RuntimeError):
    """An engine that cannot run: Ray not installed, a cluster not reachable, a task failed."""


@dataclass(frozen=True)
class RayOptions:
    """How to reach Ray (:func:`ray_session`).

    Attributes:
        address: a running cluster (``HOST:PORT``, ``auto``, ``ray://HOST:PORT``); None starts a
            private single-node cluster for the run.
        cpus: CPUs of the private cluster (default: this machine's).
        object_store_mb: the private cluster's object store, in MiB.
        retries: times a task whose worker process died is run again.
    """

    address: str | None = None
    cpus: int | None = None
    object_store_mb: int = 256
    retries: int = 2

    def __post_init__(self) -> None:
        if self.address is not None and not str(self.address).strip():
            raise ConfigError("RayOptions.address is empty: give HOST:PORT, auto, or no address")
        if self.cpus is not None and (int(self.cpus) != self.cpus or self.cpus < 1):
            raise ConfigError(f"RayOptions.cpus={self.cpus!r} must be a positive integer")
        if self.object_store_mb < 75:  # Ray's own minimum
            raise ConfigError(
                f"RayOptions.object_store_mb={self.object_store_mb} is under Ray's minimum, 75 MiB"
            )
        if int(self.retries) != self.retries or self.retries < 0:
            raise ConfigError(f"RayOptions.retries={self.retries!r} must be an integer >= 0")

    @property
    def private(self) -> bool:
        """Whether a private cluster is started for the run (no ``address``)."""
        return self.address is None


def check_engine(engine: str) -> str:
    """``engine`` if it is one of :data:`ENGINES`; Ray must be importable for ``ray``."""
    if engine not in ENGINES:
        raise ConfigError(f"unknown engine {engine!r}; valid: {', '.join(ENGINES)}")
    if engine == "ray":
        require_ray()
    return engine


def require_ray():
    """The ``ray`` module, or an :class:`EngineError` that says how to install it."""
    try:
        import ray
    except ImportError as e:
        raise EngineError(f"--engine ray needs Ray, which is not installed: {INSTALL}") from e
    return ray


def _short_temp(folder: Path) -> Path:
    """``folder``, or a short link to it when Ray's socket paths under it would be too long."""
    if len(str(folder)) <= _SOCKET_BUDGET:
        return folder
    tag = hashlib.sha256(str(folder).encode()).hexdigest()[:10]
    link = Path(tempfile.gettempdir()) / f"neme-ray-{tag}"
    if link.is_symlink() and Path(os.readlink(link)) != folder:
        link.unlink()
    if not link.exists():
        link.symlink_to(folder, target_is_directory=True)
    return link


def _prune_sessions(folder: Path) -> None:
    """Remove the session folders of earlier runs (their logs), keep the newest (this run's)."""
    sessions = sorted(p for p in folder.glob("session_*") if p.is_dir() and not p.is_symlink())
    for old in sessions[:-1]:
        shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def _environment(values: dict[str, str]) -> Iterator[None]:
    """Set environment variables that are not set yet; restore them on exit."""
    added = {k: v for k, v in values.items() if k not in os.environ}
    os.environ.update(added)
    try:
        yield
    finally:
        for k in added:
            os.environ.pop(k, None)


def _private_auth(folder: Path) -> dict[str, str]:
    """Token authentication with a token of the run's own, unless the environment chooses."""
    if any(k in os.environ for k in ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")):
        return {}
    token = folder / "auth_token"
    if not token.is_file():
        fd = os.open(token, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(secrets.token_hex(32))
    return {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN_PATH": str(token)}


def _reload_auth() -> None:
    """Make Ray read the authentication settings again (it caches the first token it read,
    which is another cluster's after a session with one in this process)."""
    try:
        from ray._raylet import AuthenticationTokenLoader, Config

        Config.initialize("")
        AuthenticationTokenLoader.instance().reset_cache()
    except (ImportError, AttributeError):  # a Ray without token authentication
        pass


@contextlib.contextmanager
def ray_session(folder: str | os.PathLike, options: RayOptions | None = None) -> Iterator[Any]:
    """Ray, connected for the ``with`` block: a private cluster whose files are under
    ``folder/ray/`` (started now, stopped after), or the cluster at ``options.address``.

    Inside a session already open (``ray.is_initialized()``) it is reused and left open.

    Raises:
        EngineError: Ray not installed, or the cluster not reachable (the message has the
            address and Ray's reason).
    """
    ray = require_ray()
    options = options or RayOptions()
    if ray.is_initialized():
        yield ray
        return
    folder = Path(folder).resolve() / RAY_DIR
    folder.mkdir(parents=True, exist_ok=True)
    env = dict(RAY_ENV)
    kwargs: dict[str, Any] = dict(
        logging_level=logging.WARNING,
        log_to_driver=False,
        runtime_env={"env_vars": dict(WORKER_ENV)},
    )
    if options.private:
        env |= _private_auth(folder)
        kwargs |= dict(
            num_cpus=options.cpus or os.cpu_count() or 1,
            include_dashboard=False,
            object_store_memory=options.object_store_mb << 20,
        )
        temp = _short_temp(folder)
        kwargs["_temp_dir"] = str(temp)
    else:
        kwargs["address"] = options.address
    t0 = time.perf_counter()
    with _environment(env):
        _reload_auth()
        try:
            ray.init(**kwargs)
        except (ConnectionError, RuntimeError, ValueError, OSError) as e:
            if options.private and temp != folder:
                temp.unlink(missing_ok=True)
            where = "a private Ray cluster" if options.private else f"Ray at {options.address}"
            raise EngineError(f"could not start or reach {where}: {e}") from e
        log.info(
            "Ray %s: %s CPUs, started in %.1f s",
            "private cluster" if options.private else options.address,
            ray.cluster_resources().get("CPU", 0),
            time.perf_counter() - t0,
        )
        try:
            yield ray
        finally:
            ray.shutdown()
            if options.private:
                _prune_sessions(folder)
                if temp != folder:
                    temp.unlink(missing_ok=True)
    _reload_auth()


def _one_thread() -> None:
    import torch

    torch.set_num_threads(1)


def _call_one_thread(fn: Callable[[T], R], item: T) -> R:
    _one_thread()
    return fn(item)


def check_visible(folder: str | os.PathLike) -> None:
    """Raise :class:`EngineError` when a task's worker does not see the run ``folder``."""
    if not Path(folder).is_dir():
        import socket

        raise EngineError(
            f"{folder} is not visible on node {socket.gethostname()}: put the run folder on a "
            "filesystem that every node of the cluster mounts"
        )


def parallel_map(
    fn: Callable[[T], R],
    items: Iterable[T],
    *,
    engine: str = "local",
    workers: int = 1,
    folder: str | os.PathLike = ".",
    ray: RayOptions | None = None,
) -> Iterator[R]:
    """``fn`` over ``items``, results as they finish (not in order).

    ``local``: in this process when ``workers`` is 1 or there is one item, else in ``workers``
    spawned processes of one torch thread each. ``ray``: one Ray task of one CPU per item
    (at most ``workers`` running at once is the cluster's business: it runs as many as it has
    CPUs), retried ``ray.retries`` times when its worker process dies; Ray's files go under
    ``folder`` (:func:`ray_session`). ``fn`` must be importable (a module-level function).

    Raises:
        EngineError: a Ray task failed for good (its error is chained), or Ray is missing.
    """
    items: Sequence[T] = list(items)
    if int(workers) != workers or workers < 1:
        raise ConfigError(f"workers must be an integer >= 1, not {workers!r}")
    check_engine(engine)
    if not items:
        return
    if engine == "local":
        if workers == 1 or len(items) == 1:
            for item in items:
                yield fn(item)
            return
        from concurrent.futures import ProcessPoolExecutor, as_completed
        from multiprocessing import get_context

        ctx = get_context("spawn")
        with ProcessPoolExecutor(min(workers, len(items)), ctx, initializer=_one_thread) as ex:
            for fut in as_completed([ex.submit(fn, item) for item in items]):
                yield fut.result()
        return
    options = ray or RayOptions()
    with ray_session(folder, options) as r:
        from ray.exceptions import RayError

        task = r.remote(num_cpus=1, max_retries=options.retries)(_call_one_thread)
        fn_ref = r.put(fn)
        pending = [task.remote(fn_ref, item) for item in items]
        try:
            while pending:
                done, pending = r.wait(pending, num_returns=1)
                try:
                    yield r.get(done[0])
                except RayError as e:
                    cause = getattr(e, "cause", None)
                    if isinstance(cause, NemeError):
                        raise cause from None
                    raise EngineError(f"a Ray task of {fn.__name__} failed: {e}") from e
        finally:
            for ref in pending:
                r.cancel(ref, force=True)
