"""Shared fixtures: a small synthetic dataset built once per test session, real robot files."""

from __future__ import annotations

import contextlib
import shutil
import tempfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_ROBOTS = REPO.parent / "shared" / "robots"

#: Debian's Chromium (never a downloaded browser), None when absent, and the flags every
#: browser test starts it with (software WebGL for the 3D view).
CHROMIUM = "/usr/bin/chromium" if Path("/usr/bin/chromium").is_file() else shutil.which("chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]


def pytest_collection_modifyitems(config, items):
    """Browser tests start Chromium and take seconds each: they are ``slow`` too."""
    for item in items:
        if item.get_closest_marker("browser") and not item.get_closest_marker("slow"):
            item.add_marker(pytest.mark.slow)


@contextlib.contextmanager
def chromium(playwright, prefix: str, width: int, height: int):
    """A Chromium context with a fresh profile (removed afterwards), from Playwright's sync API."""
    with tempfile.TemporaryDirectory(prefix=prefix) as profile:
        ctx = playwright.chromium.launch_persistent_context(
            profile,
            executable_path=CHROMIUM,
            args=CHROMIUM_ARGS,
            headless=True,
            viewport={"width": width, "height": height},
        )
        try:
            yield ctx
        finally:
            ctx.close()


@contextlib.contextmanager
def serving(api, timeout_s: float = 60.0):
    """Serve the ASGI app ``api`` with uvicorn on a free loopback port, in a thread; yields its
    base URL (``http://127.0.0.1:<port>``) and stops the server afterwards."""
    import socket
    import threading
    import time

    import uvicorn

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    srv = uvicorn.Server(uvicorn.Config(api, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=srv.run, daemon=True)
    thread.start()
    end = time.monotonic() + timeout_s
    while not srv.started:
        if time.monotonic() > end or not thread.is_alive():
            raise AssertionError("timed out waiting for the app to start")
        time.sleep(0.1)
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        srv.should_exit = True
        thread.join(20)


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory) -> Path:
    """A 3-subject, 3-minute synthetic dataset (100 Hz MCAP recordings + dataset.json)."""
    from neme.synth import generate_dataset

    root = tmp_path_factory.mktemp("dataset")
    generate_dataset(root, minutes=3, subjects=3, seed=11, progress=False, workers=1)
    return root


def with_tiny_policy(dataset: Path, folder: Path, epochs: int = 2) -> Path:
    """A copy of ``dataset`` as ``folder/data`` with a policy ``tiny``: an XBG LSTM of width 8,
    one checkpoint per epoch (``epoch_01`` ...), trained here in a few seconds."""
    import shutil

    from neme.evaluation.policies import PolicyConfig, train_policy

    root = folder / "data"
    shutil.copytree(dataset, root)
    config = PolicyConfig("full", epochs=epochs, hidden=8, window=4, horizon=2, seed=0)
    train_policy(root, root / "policies" / "tiny", config, progress=False)
    return root


@pytest.fixture(scope="session")
def shared_robots() -> Path:
    """The real ergoCub descriptions beside the checkout; skips the test when absent."""
    if not (SHARED_ROBOTS / "ergoCub").is_dir():
        pytest.skip("the real ergoCub descriptions (../shared/robots) are not available")
    return SHARED_ROBOTS


#: The ``noisy`` policy of :func:`eval_root`: joint noise (rad) per checkpoint, and validation
#: losses that (wrongly) prefer the noisiest one.
NOISE = {"epoch_01": 0.02, "epoch_02": 0.06, "epoch_03": 0.15}
VAL_LOSS = {"epoch_01": 0.30, "epoch_02": 0.20, "epoch_03": 0.10}


def noisy(rec, sigma: float, seed: int):
    """The recording's actions with Gaussian noise of ``sigma`` rad on the 21 joints."""
    import numpy as np

    a = rec.action.copy()
    a[:, :21] += np.random.default_rng(seed).normal(scale=sigma, size=(len(a), 21))
    return a


def write_policy(root: Path, name: str, recs, noise: dict[str, float]) -> Path:
    """A policy folder whose checkpoints' rollouts are the recordings' actions plus noise."""
    from neme.io.rollouts import Rollout, write_policy_manifest, write_rollout

    pdir = root / "policies" / name
    for k, (ck, sigma) in enumerate(noise.items()):
        for rec in recs:
            write_rollout(
                pdir / "rollouts" / ck / f"{rec.meta.id}.npz",
                Rollout(rec.meta.id, rec.timestamps, noisy(rec, sigma, k) if sigma else rec.action),
            )
    write_policy_manifest(
        pdir,
        name,
        [
            {"name": ck, "epoch": i + 1, "val_loss": VAL_LOSS.get(ck, 0.5)}
            for i, ck in enumerate(noise)
        ],
    )
    return pdir


def write_untrained_neme(root: Path, recs, hidden: int) -> Path:
    """``neme/lstm_L32`` under ``root``: an untrained LSTM (L = 8) normalised on ``recs``."""
    import numpy as np

    from neme.behaviours import NAMES
    from neme.classifier.models import ModelConfig, build_model, save_checkpoint
    from neme.classifier.windows import Normalizer
    from neme.recording import ACTION_NAMES

    actions = np.concatenate([r.action for r in recs])
    config = ModelConfig("lstm", hidden=hidden, window=8)
    return save_checkpoint(
        root / "neme" / "lstm_L32",
        build_model(config, seed=0),
        config,
        {
            "features": list(ACTION_NAMES),
            "window": 8,
            "behaviours": list(NAMES),
            "normalisation": Normalizer(actions.mean(0), actions.std(0) + 1e-3).to_dict(),
            "boundary": "keep",
        },
    )


@pytest.fixture(scope="session")
def eval_root(tmp_path_factory) -> Path:
    """A data root: a dataset (2 test recordings), an untrained NeME at ``neme/lstm_L32``, and
    two policies: ``oracle`` (replays the teleoperation) and ``noisy`` (:data:`NOISE`)."""

    from neme.synth import SynthConfig, generate_dataset
    from neme.workspace import Workspace

    root = tmp_path_factory.mktemp("data_root")
    generate_dataset(
        root,
        minutes=4,
        subjects=3,
        seed=5,
        progress=False,
        workers=1,
        config=SynthConfig(sessions_per_subject=2),
    )
    recs = Workspace(root).read_split("test")
    assert len(recs) == 2
    write_untrained_neme(root, recs, hidden=16)
    write_policy(root, "oracle", recs, {"replay": 0.0})
    write_policy(root, "noisy", recs, NOISE)
    return root


@pytest.fixture(scope="session")
def benched_root(small_dataset, tmp_path_factory) -> Path:
    """A data root whose policy ``tiny`` (2 checkpoints, rolled out, scored by an untrained
    NeME) is benched on a hand-over and a standstill, 2 trials of each. Shared: tests that
    change it work on a copy."""
    from neme.bench.deploy import BenchPlan, bench_policy
    from neme.evaluation.policies import rollout_policy
    from neme.workspace import Workspace

    root = with_tiny_policy(small_dataset, tmp_path_factory.mktemp("benched"), epochs=2)
    rollout_policy(root / "policies" / "tiny", root, progress=False)
    ws = Workspace(root)
    write_untrained_neme(root, ws.read_split("test"), hidden=8)
    bench_policy(ws, "tiny", None, BenchPlan(("pick", "still"), 2), progress=False)
    return root


def figures_in_html(path) -> list:
    """The plotly figures an HTML file draws, decoded from its ``Plotly.newPlot`` calls.

    Tests assert on these objects (trace names, values, axis titles), never on the HTML text,
    whose escaping is plotly's to change (``±`` is written as ``\\u00b1`` by plotly 7).
    """
    import json

    import plotly.graph_objects as go

    text = Path(path).read_text(encoding="utf-8")
    decoder, figures, at = json.JSONDecoder(), [], 0
    while (at := text.find("Plotly.newPlot(", at)) >= 0:
        at += len("Plotly.newPlot(")
        args = []
        for _ in range(3):  # the div id, the data, the layout
            while text[at] in " \n\r\t,":
                at += 1
            value, at = decoder.raw_decode(text, at)
            args.append(value)
        figures.append(go.Figure(data=_typed_arrays(args[1]), layout=args[2]))
    return figures


def _typed_arrays(value):
    """``value`` with plotly's base64 typed arrays (``{"dtype", "bdata"}``) as numpy arrays."""
    import base64

    import numpy as np

    if isinstance(value, dict):
        if set(value) >= {"dtype", "bdata"}:
            a = np.frombuffer(base64.b64decode(value["bdata"]), dtype=value["dtype"])
            return a.reshape(value["shape"]) if "shape" in value else a
        return {k: _typed_arrays(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_typed_arrays(v) for v in value]
    return value


#: The columns of a bench trial log (``policies/<name>/bench/trials.csv``, data/README.md).
BENCH_COLUMNS = ("policy", "checkpoint", "subject", "trial", "behaviour", "success", "reason",
                 "failed_rule", "failed_at_s", "seed", "wall_s")  # fmt: skip


def write_bench_log(path: Path, policy: str, successes: dict[str, dict[str, int]]) -> Path:
    """A bench trial log in the documented format: for each checkpoint, each subject's number
    of successful trials (of 10) in each of the table-2 behaviours (the first ones succeed)."""
    import csv

    from neme.classifier.evaluate import TABLE2_CLASSES

    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(BENCH_COLUMNS)
        for ck, by_subject in successes.items():
            for subject, k in by_subject.items():
                for b in TABLE2_CLASSES:
                    for trial in range(10):
                        ok = trial < k
                        reason = f"{b} performed as asked" if ok else "no reaction"
                        rule, at = ("", "") if ok else ("reaction", "6.0")
                        w.writerow(
                            [policy, ck, subject, trial, b, int(ok), reason, rule, at, 0, 1.5]
                        )
    return path
