"""`--engine ray`: sweeps, benches and zoos on a real two-node Ray cluster on loopback give the
local engine's results, survive a killed worker, and keep Ray's files in the run folder."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

pytest.importorskip("ray")

from neme.cli import main
from neme.cluster import RAY_ENV, EngineError, RayOptions, parallel_map
from neme.errors import ConfigError

BIN = Path(sys.executable).parent
SWEEP = ["--grid", "reduced", "--arch", "lstm", "--windows", "16", "32", "--seeds", "0", "1"]
# what a run's row may differ in between engines: how long it took
TIMES = ("seconds", "cpu_seconds")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _processes() -> dict[int, tuple[int, int, str]]:
    """pid -> (parent pid, process group, command line) of every process we can read."""
    out = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        out[int(d.name)] = (int(fields[1]), int(fields[2]), cmd)
    return out


@dataclass
class Cluster:
    """A head and a worker node started by ``ray start --block``, each its own process group."""

    address: str
    env: dict[str, str]
    folder: Path
    nodes: list[subprocess.Popen]

    def trial_workers(self) -> list[int]:
        """The Ray worker processes running a Tune trial on this cluster's nodes."""
        procs = _processes()
        groups = {p.pid for p in self.nodes}
        raylets = {pid for pid, (_, g, cmd) in procs.items() if g in groups and "raylet" in cmd}
        return [
            pid
            for pid, (ppid, _, cmd) in procs.items()
            if ppid in raylets and cmd.startswith("ray::ImplicitFunc")
        ]

    def status(self) -> str:
        r = subprocess.run(
            [str(BIN / "ray"), "status", f"--address={self.address}"],
            env=self.env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        return r.stdout if r.returncode == 0 else ""


def _wait_for(predicate, what: str, node: subprocess.Popen, log: Path, timeout=90.0) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        if node.poll() is not None:
            raise AssertionError(f"`ray start` exited with {node.returncode}:\n{log.read_text()}")
        if time.monotonic() > end:
            raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")
        time.sleep(0.5)


@pytest.fixture(scope="module")
def ray_cluster():
    # a short folder: Ray's socket paths under it must fit in 107 bytes
    folder = Path(tempfile.mkdtemp(prefix="neme-rc-"))
    token = folder / "token"
    token.write_text(secrets.token_hex(32))
    env = {
        **os.environ,
        **RAY_ENV,
        "RAY_AUTH_MODE": "token",
        "RAY_AUTH_TOKEN_PATH": str(token),
        "RAY_GRACEFUL_SHUTDOWN_DRAIN_TIMEOUT_S": "0",
    }
    port = _free_port()
    common = ["--block", "--node-ip-address=127.0.0.1", "--num-cpus=1",
              "--object-store-memory=100000000", "--disable-usage-stats"]  # fmt: skip
    nodes: list[subprocess.Popen] = []

    def start(name: str, *args: str) -> None:
        log = (folder / f"{name}.log").open("w")
        nodes.append(subprocess.Popen([str(BIN / "ray"), "start", *args, *common], env=env,
                                      stdout=log, stderr=subprocess.STDOUT,
                                      start_new_session=True))  # fmt: skip

    cluster = Cluster(f"127.0.0.1:{port}", env, folder, nodes)
    try:
        start("head", "--head", f"--port={port}", "--include-dashboard=false",
              f"--dashboard-port={_free_port()}",
              f"--temp-dir={folder / 'head'}")  # fmt: skip
        _wait_for(lambda: "1.0 CPU" in cluster.status(), "the head node", nodes[-1],
                  folder / "head.log")  # fmt: skip
        start("worker", f"--address={cluster.address}", f"--temp-dir={folder / 'worker'}")
        _wait_for(lambda: "/2.0 CPU" in cluster.status(), "the second node to join", nodes[-1],
                  folder / "worker.log")  # fmt: skip
        yield cluster
    finally:
        for node in nodes:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(node.pid, signal.SIGTERM)
        for node in nodes:
            try:
                node.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(node.pid, signal.SIGKILL)
                node.wait(timeout=10)
        # the nodes' worker processes are their own sessions: end the ones this cluster started
        for pid, (_, _, cmd) in _processes().items():
            if str(folder) in cmd:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
        shutil.rmtree(folder, ignore_errors=True)


def _rows(path: Path) -> list[dict]:
    import csv

    with path.open(newline="") as f:
        return [{k: v for k, v in r.items() if k not in TIMES} for r in csv.DictReader(f)]


@pytest.mark.slow
def test_a_sweep_on_two_nodes_equals_the_local_one_and_survives_a_killed_worker(
    ray_cluster, small_dataset, tmp_path, capsys
):
    local = tmp_path / "local"
    base = ["sweep", "--dataset", str(small_dataset), *SWEEP, "--quiet"]
    assert main([*base, "--out", str(local), "--workers", "2"]) == 0
    capsys.readouterr()

    out = tmp_path / "ray"
    argv = [str(BIN / "neme"), *base, "--out", str(out), "--engine", "ray",
            "--address", ray_cluster.address]  # fmt: skip
    proc = subprocess.Popen(argv, env=ray_cluster.env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)  # fmt: skip
    killed = None
    deadline = time.monotonic() + 600
    total = len(list((local / "runs").glob("*/done.json")))
    while proc.poll() is None and time.monotonic() < deadline:
        # a trial's worker while runs are left: it prepares or trains one (a run's folder
        # appears only once it trains: on a loaded machine, too late to be seen in time)
        unfinished = len(list((out / "runs").glob("*/done.json"))) < total
        workers = ray_cluster.trial_workers() if killed is None else []
        if killed is None and unfinished and workers:
            os.kill(workers[0], signal.SIGKILL)  # a worker process dies mid-run
            killed = workers[0]
        time.sleep(0.02)
    output = proc.communicate(timeout=60)[0]
    assert proc.returncode == 0, output
    assert killed is not None, "no trial was caught running: nothing was killed\n" + output
    assert "4 finished runs (4 trained now)" in output  # Ray retried the killed run

    # same seeds, same metrics: the run folders, runs.csv and table 1 are the local engine's
    assert _rows(out / "runs.csv") == _rows(local / "runs.csv")
    assert (out / "table1.md").read_text() == (local / "table1.md").read_text()
    assert sorted(p.name for p in (out / "runs").iterdir()) == sorted(
        p.name for p in (local / "runs").iterdir()
    )
    assert (out / "ray_tune" / "selection").is_dir()  # Tune's state is in the sweep's folder

    # a rerun, on either engine, trains nothing
    assert main([*base, "--out", str(out)]) == 0
    assert "4 finished runs (0 trained now)" in capsys.readouterr().out


@pytest.fixture(scope="module")
def tiny_policy_root(small_dataset, tmp_path_factory):
    from conftest import with_tiny_policy

    return with_tiny_policy(small_dataset, tmp_path_factory.mktemp("cluster"))


@pytest.mark.slow
def test_a_bench_on_the_cluster_gives_the_local_trial_log(
    ray_cluster, tiny_policy_root, tmp_path, monkeypatch
):
    from neme.evaluation.success import read_trials

    base = ["bench", "--data", str(tiny_policy_root), "--policy", "tiny", "--trials", "1",
            "--behaviours", "still,pick", "--no-episodes", "--quiet"]  # fmt: skip
    assert main([*base, "--out", str(tmp_path / "local.csv"), "--workers", "2"]) == 0
    for k in ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN_PATH"):
        monkeypatch.setenv(k, ray_cluster.env[k])
    argv = [*base, "--out", str(tmp_path / "ray.csv"), "--engine", "ray",
            "--address", ray_cluster.address]  # fmt: skip
    assert main(argv) == 0
    local = read_trials(tmp_path / "local.csv").drop(columns="wall_s")
    ray = read_trials(tmp_path / "ray.csv").drop(columns="wall_s")
    assert len(ray) == len(local) > 0 and ray.equals(local)


def _tree(root: Path, names) -> dict[str, str]:
    """Every rollout and checkpoint weight file of the policies ``names``: its content hash
    (their JSON names the data root, which differs)."""
    files = {}
    for name in names:
        pdir = root / "policies" / name
        for p in sorted(
            [*pdir.glob("rollouts/*/*.npz"), *pdir.glob("checkpoints/*/*.safetensors")]
        ):
            files[str(p.relative_to(root))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return files


@pytest.mark.slow
def test_a_zoo_built_on_the_cluster_is_the_local_zoo(
    ray_cluster, small_dataset, tmp_path, monkeypatch
):
    from conftest import write_untrained_neme

    from neme.evaluation.policies import PolicyConfig
    from neme.evaluation.zoo import ZooConfig, ZooMember, build_zoo
    from neme.workspace import Workspace

    tiny = dict(epochs=2, hidden=8, window=4, horizon=2)
    zoo = ZooConfig(
        (ZooMember("a", PolicyConfig("full", seed=0, **tiny)),
         ZooMember("b", PolicyConfig("full", seed=1, data_fraction=0.5, **tiny))),
        behaviours=("still",),
        trials=1,
    )  # fmt: skip
    roots = {}
    for engine in ("local", "ray"):
        roots[engine] = root = tmp_path / engine
        shutil.copytree(small_dataset, root)
        write_untrained_neme(root, Workspace(root).read_split("test"), hidden=8)
    # the members' bench goes through bench_policy's Ray tasks, tested above: not again here
    build_zoo(roots["local"], zoo, progress=False, bench=False)
    for k in ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN_PATH"):
        monkeypatch.setenv(k, ray_cluster.env[k])
    result = build_zoo(roots["ray"], zoo, progress=False, engine="ray", bench=False,
                       ray=RayOptions(address=ray_cluster.address))  # fmt: skip
    assert [m.name for m in result.members] == ["a", "b"]
    assert all(m.trained and m.scored and m.rollouts for m in result.members)
    local, ray = (_tree(roots[e], ("a", "b")) for e in ("local", "ray"))
    assert local.keys() == ray.keys() and len(local) > 4
    assert local == ray  # same checkpoints and rollouts, byte for byte
    for name in ("a", "b"):  # and the same scores of every checkpoint
        rows = []
        for e in roots:
            (cache,) = (roots[e] / "policies" / name / "scores").glob("*.json")
            checkpoints = json.loads(cache.read_text())["checkpoints"]
            rows.append({ck: v["rows"] for ck, v in checkpoints.items()})
        assert rows[0] == rows[1] and len(rows[0]) == 2


@pytest.mark.slow
def test_a_private_cluster_keeps_its_files_in_the_run_folder_and_raises_the_tasks_errors(
    tmp_path, monkeypatch
):
    import math

    for k in ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH"):
        monkeypatch.delenv(k, raising=False)
    # deep enough that Ray's socket paths would not fit without the short link
    folder = tmp_path / ("a-rather-long-folder-name-" * 3) / "sweep"
    before = set(Path(tempfile.gettempdir()).glob("neme-ray-*"))
    options = RayOptions(cpus=2, object_store_mb=100)
    assert sorted(parallel_map(math.factorial, [3, 5, 4], engine="ray", folder=folder,
                               ray=options)) == [6, 24, 120]  # fmt: skip
    ray_dir = folder / "ray"
    sessions = sorted(ray_dir.glob("session_2*"))
    assert len(sessions) == 1
    assert (ray_dir / "auth_token").stat().st_mode & 0o777 == 0o600  # a token of its own
    assert set(Path(tempfile.gettempdir()).glob("neme-ray-*")) == before  # the link is gone
    size = sum(p.stat().st_size for p in ray_dir.rglob("*") if p.is_file())
    assert size < 20 * 2**20, f"Ray left {size / 2**20:.1f} MiB of files"

    # a task's own error reaches the caller as itself; the next session replaces the logs
    from neme.cluster import check_engine

    with pytest.raises(ConfigError, match="unknown engine 'warp'"):
        list(parallel_map(check_engine, ["local", "warp"], engine="ray", folder=folder,
                          ray=options))  # fmt: skip
    assert len(list(ray_dir.glob("session_2*"))) == 1 and not sessions[0].exists()


def test_a_private_cluster_that_fails_to_start_leaves_no_link(tmp_path, monkeypatch):
    import ray

    def refuse(**kwargs):
        raise RuntimeError("no room for the object store")

    monkeypatch.setattr(ray, "init", refuse)  # Ray's start is outside the project
    folder = tmp_path / ("a-rather-long-folder-name-" * 3) / "sweep"
    before = set(Path(tempfile.gettempdir()).glob("neme-ray-*"))
    with pytest.raises(EngineError, match="could not start or reach a private Ray cluster: no "):
        list(parallel_map(abs, [1], engine="ray", folder=folder, ray=RayOptions(cpus=1)))
    assert set(Path(tempfile.gettempdir()).glob("neme-ray-*")) == before


def test_without_ray_the_engine_says_how_to_install_it(
    small_dataset, tmp_path, monkeypatch, capsys
):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` fails as if not installed
    with pytest.raises(EngineError, match=r"pip install -e '\.\[ray\]'"):
        list(parallel_map(abs, [1], engine="ray"))
    argv = ["sweep", "--dataset", str(small_dataset), "--out", str(tmp_path / "s"), *SWEEP,
            "--engine", "ray", "--quiet"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--engine ray needs Ray" in err and "pip install -e '.[ray]'" in err
    assert not (tmp_path / "s" / "runs").exists()  # refused before anything was trained
    assert main(["bench", "--data", str(small_dataset), "--policy", "p", "--address", "x:1"]) == 2
    assert "--address and --ray-cpus go with --engine ray" in capsys.readouterr().err
