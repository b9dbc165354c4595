"""`neme bench`: a policy's checkpoints in the closed loop, a trial log the reports read."""

from __future__ import annotations

import shutil

import pytest

pytest.importorskip("mujoco")

from conftest import with_tiny_policy

from neme.bench.deploy import BenchPlan, BenchRunError, bench_policy
from neme.cli import main
from neme.evaluation.success import read_trials, success_rates
from neme.workspace import Workspace


@pytest.fixture(scope="module")
def benched_root(small_dataset, tmp_path_factory):
    return with_tiny_policy(small_dataset, tmp_path_factory.mktemp("bench"))


def test_bench_writes_a_trial_log_per_checkpoint_that_success_rates_read(benched_root, capsys):
    argv = ["bench", "--data", str(benched_root), "--policy", "tiny", "--trials", "1",
            "--behaviours", "still,wave", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    path = benched_root / "policies" / "tiny" / "bench" / "trials.csv"
    assert f"trial log: {path}" in capsys.readouterr().out
    log = read_trials(path)
    subjects = Workspace(benched_root).manifest.splits["test"]
    assert len(log) == 2 * len(subjects) * 2  # checkpoints x subjects x behaviours
    assert set(log["checkpoint"]) == {"epoch_01", "epoch_02"}
    assert log["reason"].str.len().min() > 0  # every verdict says why
    rates = success_rates(log)
    assert set(rates["behaviour"]) == {"still", "wave", "overall"}
    before = path.read_bytes()
    assert main(argv) == 0  # resumed: nothing benched again
    assert path.read_bytes() == before


@pytest.mark.slow
def test_the_same_seed_gives_the_same_verdicts_and_bad_requests_are_refused(benched_root, tmp_path):
    ws = Workspace(benched_root)
    plan = BenchPlan(("pick",), trials=1, seed=3)
    a = read_trials(
        bench_policy(ws, "tiny", ["epoch_02"], plan, out=tmp_path / "a.csv", progress=False)
    )
    b = read_trials(
        bench_policy(ws, "tiny", ["epoch_02"], plan, out=tmp_path / "b.csv", progress=False)
    )
    assert a.drop(columns="wall_s").equals(b.drop(columns="wall_s"))
    with pytest.raises(BenchRunError, match="no checkpoint epoch_09"):
        bench_policy(ws, "tiny", ["epoch_09"], plan, progress=False)
    with pytest.raises(BenchRunError, match="not among"):
        BenchPlan(("dance",))


@pytest.mark.slow
def test_more_trials_bench_only_the_new_ones_and_workers_give_the_same_log(benched_root, tmp_path):
    ws = Workspace(benched_root)
    kw = dict(progress=False, episodes=False, subjects="test,validation")
    one = tmp_path / "one.csv"
    bench_policy(ws, "tiny", ["epoch_02"], BenchPlan(("wave",), trials=1), out=one, **kw)
    first = read_trials(one)
    assert set(first["subject"]) == set(
        ws.manifest.splits["test"] + ws.manifest.splits["validation"]
    )
    bench_policy(ws, "tiny", ["epoch_02"], BenchPlan(("wave",), trials=2), out=one, **kw)
    grown = read_trials(one)
    assert len(grown) == 2 * len(first)
    # the first trials were kept as they were (their bench time too: not run again)
    old = grown[grown.trial == 0].reset_index(drop=True)
    assert old.equals(first.reset_index(drop=True))
    two = tmp_path / "two.csv"
    plan = BenchPlan(("wave",), trials=2)
    bench_policy(ws, "tiny", None, plan, out=two, workers=2, **kw)
    both = read_trials(two)
    assert set(both["checkpoint"]) == {"epoch_01", "epoch_02"}
    cols = ["checkpoint", "subject", "trial", "behaviour", "success", "reason"]
    alone = both[both.checkpoint == "epoch_02"][cols].reset_index(drop=True)
    assert alone.equals(grown[cols].reset_index(drop=True))
    with pytest.raises(BenchRunError, match="holds the trials of seed 0, not 5"):
        bench_policy(ws, "tiny", None, BenchPlan(("wave",), 1, seed=5), out=two, **kw)
    with pytest.raises(BenchRunError, match="workers must be"):
        bench_policy(ws, "tiny", None, plan, out=two, workers=0, **kw)


def test_unknown_subjects_are_refused_with_the_ones_there_are(benched_root):
    from neme.bench import BenchError

    with pytest.raises(BenchError, match="no subject 'nobody': the dataset has the splits"):
        bench_policy(Workspace(benched_root), "tiny", plan=BenchPlan(("wave",), 1),
                     subjects="nobody", progress=False)  # fmt: skip


def test_the_demo_bench_writes_its_progress_after_each_checkpoint_and_resumes(
    benched_root, tmp_path, monkeypatch
):
    import neme.bench.status as status_module
    from neme.demo import bench_demo

    root = tmp_path / "data"
    shutil.copytree(benched_root, root, ignore=shutil.ignore_patterns("bench"))
    seen = []
    write = status_module.write_status

    def record(policy_dir, status):
        seen.append((status.state, status.done, status.total))
        write(policy_dir, status)

    monkeypatch.setattr(status_module, "write_status", record)
    plan = BenchPlan(("still",), trials=1)
    bench_demo(root, ["tiny"], plan=plan, progress=False)
    assert seen == [("waiting", 0, 2), ("running", 0, 2), ("running", 1, 2), ("running", 2, 2),
                    ("done", 2, 2)]  # fmt: skip
    ws = Workspace(root)
    pol = ws.policy("tiny")
    status = status_module.read_status(pol.root)
    assert status.state == "done" and status.trials == len(ws.splits()["test"])
    log = pol.root / "bench" / "trials.csv"
    assert set(read_trials(log)["checkpoint"]) == {"epoch_01", "epoch_02"}
    rates = ws.success_rates()
    assert set(rates["source"]) == {"bench"}  # the report and the app read it as it lands
    before = log.read_bytes()
    bench_demo(root, ["tiny"], plan=plan, progress=False)  # resumed: nothing benched again
    assert log.read_bytes() == before and status_module.read_status(pol.root).state == "done"
