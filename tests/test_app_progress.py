"""The bench in the app's background: the progress line the page shows, and the success rates
of the comparison drawn again as checkpoints land."""

from __future__ import annotations

import shutil
import sys

import numpy as np
import pytest
from conftest import NOISE, write_bench_log

from app.evaluate import EvaluationData
from app.progress import BenchJob, bench_status
from neme.bench.status import BenchStatus, write_status
from neme.evaluation.report import NO_TRIALS
from neme.workspace import Workspace


@pytest.fixture()
def root(eval_root, tmp_path):
    data = tmp_path / "data"
    shutil.copytree(eval_root, data, ignore=shutil.ignore_patterns("trials.csv", "bench"))
    return data


def test_the_page_says_how_far_the_bench_has_come_and_when_its_process_is_gone(root):
    ws = Workspace(root)
    assert bench_status(ws) == ""  # never benched: nothing to say
    noisy, oracle = (ws.policy(p).root for p in ("noisy", "oracle"))
    job = BenchJob(root, [sys.executable, "-c", "import time; time.sleep(60)"])
    job.start()
    try:
        assert job.running() and bench_status(ws, job).startswith("bench: starting")
        write_status(noisy, BenchStatus("noisy", "running", done=2, total=3, trials=120))
        write_status(oracle, BenchStatus("oracle", "waiting", total=1, trials=120))
        assert bench_status(ws, job) == "bench: noisy 2/3 checkpoints, oracle waiting"
        write_status(noisy, BenchStatus("noisy", "done", done=3, total=3))
        write_status(oracle, BenchStatus("oracle", "done", done=1, total=1))
        assert bench_status(ws, job) == (
            "bench: noisy done (3 checkpoints), oracle done (1 checkpoint); writing the report"
        )
        write_status(oracle, BenchStatus("oracle", "running", done=0, total=1))
    finally:
        job.stop(timeout=5)
    assert not job.running() and job.returncode is not None
    # the process is gone: a run that said "running" stopped there
    assert "oracle stopped at 0/1 checkpoints" in bench_status(ws, job)
    assert f"exit code {job.returncode}" in bench_status(ws, job)


def test_the_comparison_shows_the_bench_sr_once_its_log_has_landed(root):
    data = EvaluationData(root)
    before = data.compare("noisy", "epoch_01", "oracle", "replay")
    assert before["table2"].xs("S", axis=1, level="measure").isna().all().all()
    assert f"noisy: {NO_TRIALS}" in before["notes"]
    version = data.success_version()

    per_subject = {"epoch_01": (9, 7), "epoch_02": (5, 5), "epoch_03": (1, 2)}
    write_bench_log(
        Workspace(root).policy("noisy").root / "bench" / "trials.csv",
        "noisy",
        {ck: {"p1": a, "p2": b} for ck, (a, b) in per_subject.items()},
    )
    assert data.success_version() != version  # what the page's timer compares
    after = data.success_views("noisy", "epoch_01", "oracle", "replay")
    sr = {ck: 10.0 * np.mean(ks) for ck, ks in per_subject.items()}
    row = after["table2"].loc[("noisy", "epoch_01")]
    assert row[("Handwave", "S")] == pytest.approx(sr["epoch_01"])
    assert np.isnan(after["table2"].loc[("oracle", "replay"), ("Handwave", "S")])
    assert "S (bench, simulated)" in after["table2_html"]
    assert any("bench" in n and n.startswith("noisy") for n in after["notes"])
    line = next(
        t for t in after["figure1_a"].data if t.name == "success rate (%, bench, simulated)"
    )
    np.testing.assert_allclose(line.y, [sr[ck] for ck in NOISE])
    assert after["success_version"] == data.success_version()


def test_the_pages_timer_draws_table2_and_figure1_again_when_a_checkpoint_lands(root):
    import gradio as gr

    from app.blocks import _Tab, build_blocks
    from app.catalog import DataRoot
    from app.scene import SceneManager

    scenes = SceneManager(max_scenes=1)
    try:
        demo = build_blocks(DataRoot(root), scenes)
    finally:
        scenes.close_all()
    [tick] = [f.fn for f in demo.fns.values() if f.fn and f.fn.__name__ == "on_bench_tick"]
    tab = _Tab()
    tab.compare = EvaluationData(root).compare("noisy", "epoch_02", "oracle", "replay")
    unchanged = tick(tab)
    assert unchanged[1] == "" and all(isinstance(v, type(gr.skip())) for v in unchanged[2:])

    write_bench_log(
        Workspace(root).policy("noisy").root / "bench" / "trials.csv",
        "noisy",
        {ck: {"p1": 6, "p2": 8} for ck in NOISE},
    )
    write_status(Workspace(root).policy("noisy").root, BenchStatus("noisy", "done", 3, 3))
    _, line, table2_html, fig_a, _, notes = tick(tab)
    assert line == "bench: noisy done (3 checkpoints)"
    assert "S (bench, simulated)" in table2_html and "<td>70.0</td>" in table2_html
    assert any(t.name == "success rate (%, bench, simulated)" for t in fig_a.data)
    assert "bench" in notes
    again = tick(tab)  # drawn once per change of the logs
    assert all(isinstance(v, type(gr.skip())) for v in again[2:])
