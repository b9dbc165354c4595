"""The evaluator study: normalised regret, the pick within the best's interval, checkpoint
resampling, the zoo scope, the ``neme study`` files and the comparison tab's study view."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import NOISE, figures_in_html, write_bench_log
from scipy import stats

from neme.cli import main
from neme.evaluation.selection import STUDY_CRITERIA, agreement, replicate_agreement
from neme.evaluation.study import METRICS, ZOO, StudyError, _draws, run_study


def _trials(policy: str, successes: dict, n: int = 10, subjects=("s1", "s2")) -> pd.DataFrame:
    """A trial log of one behaviour: for each checkpoint, the successes of each subject (of n)."""
    rows = []
    for ck, ks in successes.items():
        ks = ks if isinstance(ks, (list, tuple)) else [ks] * len(subjects)
        for subject, k in zip(subjects, ks):
            rows += [(policy, ck, subject, t, "wave", int(t < k)) for t in range(n)]
    columns = ["policy", "checkpoint", "subject", "trial", "behaviour", "success"]
    return pd.DataFrame(rows, columns=columns)


# ----------------------------------------------------------------------------- statistics


def test_normalised_regret_is_the_regret_over_the_sr_range():
    sr = np.array([[10.0, 50.0, 30.0], [10.0, 30.0, 50.0], [20.0, 20.0, 20.0]])
    got = replicate_agreement([1.0, 2.0, 3.0], sr, "higher")  # picks the third checkpoint
    np.testing.assert_allclose(got["regret"], [20.0, 0.0, 0.0])
    np.testing.assert_allclose(got["nregret"][:2], [20.0 / 40.0, 0.0])
    assert np.isnan(got["nregret"][2])  # every SR equal: no range to normalise by
    a = agreement([1.0, 2.0, 3.0], sr[0], "higher")
    assert a["nregret"] == pytest.approx(0.5)
    worst = agreement([3.0, 2.0, 1.0], sr[0], "higher")  # picks the worst checkpoint
    assert worst["nregret"] == pytest.approx(1.0)


@pytest.mark.parametrize("direction", ["lower", "higher"])
def test_per_replicate_values_give_agreement_row_by_row(direction):
    rng = np.random.default_rng(7)
    values = np.round(rng.normal(size=(30, 9)), 1)  # ties in the criterion
    sr = np.round(rng.uniform(0, 100, size=(30, 9)) / 10) * 10  # ties in SR
    sr[4] = 40.0
    got = replicate_agreement(values, sr, direction)
    for r in range(len(sr)):
        want = agreement(values[r], sr[r], direction)
        for stat in ("regret", "nregret", "spearman", "kendall", "pearson", "mmrv"):
            np.testing.assert_allclose(got[stat][r], want[stat], rtol=1e-12, atol=1e-12,
                                       err_msg=f"{stat}, row {r}")  # fmt: skip
        if not np.isnan(got["spearman"][r]):
            oriented = values[r] if direction == "higher" else -values[r]
            assert got["spearman"][r] == pytest.approx(stats.spearmanr(oriented, sr[r]).statistic)


def test_a_pick_is_within_the_best_interval_when_its_sr_reaches_the_wilson_lower_bound():
    # the best checkpoint: 20 of 40; a pick with 15 of 40 is inside its interval, 13 of 40 not
    lo = stats.binomtest(20, 40).proportion_ci(method="wilson").low * 100
    assert 32.5 < lo < 37.5
    trials = _trials("p", {"a": [10, 10], "b": [8, 7], "c": [7, 6]}, n=20)
    table = pd.DataFrame(
        {"policy": "p", "checkpoint": ["a", "b", "c"], "mF1": [1.0, 3.0, 2.0], "dtw": [3, 2, 1.0]}
    )
    study = run_study(table, trials, n_boot=300, criteria={"mF1": "higher", "dtw": "lower"})
    rows = study.scope("p")
    assert rows.loc["mF1", "pick"] == "b" and rows.loc["dtw", "pick"] == "c"
    assert rows.loc["mF1", "best_wilson_lo"] == pytest.approx(lo)
    assert bool(rows.loc["mF1", "within"]) and not bool(rows.loc["dtw", "within"])


def test_the_within_share_counts_replicates_where_the_best_checkpoint_is_not_drawn():
    # SR 100, 0, 0 (no trial noise): a criterion picking a 0% checkpoint lands within the
    # best's interval only when the 100% one is not drawn: (2/3)^3 of the replicates
    trials = _trials("p", {"a": 10, "b": 0, "c": 0})
    table = pd.DataFrame({"policy": "p", "checkpoint": ["a", "b", "c"], "mF1": [3.0, 2.0, 1.0],
                          "dtw": [3.0, 1.0, 2.0]})  # fmt: skip
    criteria = {"mF1": "higher", "dtw": "lower"}
    rows = run_study(table, trials, n_boot=4000, criteria=criteria).scope("p")
    assert rows.loc["mF1", "within_share"] == 1.0 and bool(rows.loc["mF1", "within"])
    assert rows.loc["dtw", "within_share"] == pytest.approx((2 / 3) ** 3, abs=0.03)
    assert not bool(rows.loc["dtw", "within"])
    fixed = run_study(table, trials, n_boot=500, criteria=criteria, resample_checkpoints=False)
    assert fixed.scope("p").loc["dtw", "within_share"] == 0.0


def test_checkpoint_resampling_widens_intervals_when_one_checkpoint_drives_the_correlation():
    # flat SR but for one checkpoint, which the criterion also sets apart: Pearson near 1
    # comes from that checkpoint alone; many trials, so the trial noise is small
    sr = [40, 45, 38, 44, 41, 39, 43, 90]
    trials = _trials("p", {f"c{i}": [s, s] for i, s in enumerate(sr)}, n=100)
    mf1 = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 30.0]
    table = pd.DataFrame({"policy": "p", "checkpoint": [f"c{i}" for i in range(8)], "mF1": mf1})
    wide = run_study(table, trials, n_boot=1000).scope("p").loc["mF1"]
    narrow = run_study(table, trials, n_boot=1000, resample_checkpoints=False).scope("p").loc["mF1"]
    assert wide["pearson"] == pytest.approx(stats.pearsonr(mf1, sr).statistic)
    assert narrow["pearson"] == wide["pearson"]
    width = lambda r, s: r[f"{s}_hi"] - r[f"{s}_lo"]
    assert width(wide, "pearson") > 4 * width(narrow, "pearson")
    assert wide["pearson_lo"] < 0.5 < narrow["pearson_lo"]  # without c7 nothing is left


def test_the_zoo_pools_every_policy_checkpoint():
    trials = pd.concat(
        [
            _trials("a", {"e1": 2, "e2": 5, "e3": 4}),
            _trials("b", {"e1": 6, "e2": 9, "e3": 7, "e4": 3}),
        ]
    )
    mf1 = {"a": [10.0, 30.0, 20.0], "b": [40.0, 35.0, 45.0, 5.0]}
    table = pd.concat(
        [
            pd.DataFrame(
                {"policy": p, "checkpoint": [f"e{i + 1}" for i in range(len(v))], "mF1": v}
            )  # fmt: skip
            for p, v in mf1.items()
        ],
        ignore_index=True,
    )
    study = run_study(table, trials, n_boot=300, criteria={"mF1": "higher"})
    assert study.meta["scopes"] == ["a", "b", ZOO]
    zoo = study.scope(ZOO).loc["mF1"]
    sr = np.array([20, 50, 40, 60, 90, 70, 30.0])
    pooled = np.concatenate(list(mf1.values()))
    assert zoo["n_checkpoints"] == 7 and zoo["n_policies"] == 2
    assert zoo["spearman"] == pytest.approx(stats.spearmanr(pooled, sr).statistic)
    assert zoo["kendall"] == pytest.approx(stats.kendalltau(pooled, sr).statistic)
    # the zoo's pick is b e3 (mF1 45), its best b e2 (SR 90)
    assert (zoo["pick_policy"], zoo["pick"], zoo["best_policy"], zoo["best"]) == (
        "b", "e3", "b", "e2")  # fmt: skip
    assert zoo["regret"] == pytest.approx(90 - 70) and zoo["nregret"] == pytest.approx(20 / 70)
    assert study.scope("a").loc["mF1", "regret"] == pytest.approx(50 - 50)
    # within the zoo, each policy's checkpoints are redrawn among its own
    groups = np.array([0, 0, 0, 1, 1, 1, 1])
    idx = _draws(groups, 200, np.random.default_rng(0))
    assert (groups[idx] == groups).all()
    assert set(np.unique(idx[:, :3])) == {0, 1, 2} and set(np.unique(idx[:, 3:])) == {3, 4, 5, 6}


def test_winners_ordering_target_and_missing_criteria():
    trials = _trials("p", {"e1": 2, "e2": 5, "e3": 8, "e4": 9})
    table = pd.DataFrame({"policy": "p", "checkpoint": ["e1", "e2", "e3", "e4"],
                          "mF1": [1.0, 2.0, 3.0, 4.0], "dtw": [3.0, 4.0, 2.0, 1.0],
                          "val_loss": [1.0, 2.0, 3.0, 4.0]})  # fmt: skip
    study = run_study(table, trials, n_boot=200)
    assert study.present == ("val_loss", "dtw", "mF1")
    assert study.missing == tuple(c for c in STUDY_CRITERIA if c not in study.present)
    win = study.winners.set_index("metric")
    assert win.loc["spearman", "winner"] == "mF1"
    assert win.loc["regret", "winner"] == "dtw, mF1" and win.loc["regret", "value"] == 0.0
    order = study.ordering.set_index("metric")
    assert bool(order.loc["spearman", "holds"])  # mF1 1.0, dtw 0.8, val_loss -1.0
    assert not bool(order.loc["regret", "holds"])  # dtw's regret is 0 too: not strictly ahead
    target = study.target.set_index("criterion")
    assert bool(target.loc["mF1", "meets"]) and not bool(target.loc["val_loss", "meets"])
    with pytest.raises(StudyError, match="none of the criteria"):
        run_study(table.drop(columns=["mF1", "dtw", "val_loss"]), trials, n_boot=10)


# ----------------------------------------------------------------------------- CLI and app


#: Successful trials (of 10) of each subject per checkpoint in the bench logs of :func:`data`.
BENCHED = {
    "noisy": {"epoch_01": [9, 7, 8], "epoch_02": [6, 4, 8], "epoch_03": [1, 3, 2]},
    "oracle": {"replay": [10, 9, 10]},
}


@pytest.fixture(scope="module")
def data(eval_root, tmp_path_factory) -> Path:
    """The shared data root with bench logs for both policies (oracle has one checkpoint)."""
    root = tmp_path_factory.mktemp("study") / "data"
    shutil.copytree(eval_root, root, ignore=shutil.ignore_patterns("trials.csv"))
    for policy, per in BENCHED.items():
        write_bench_log(
            root / "policies" / policy / "bench" / "trials.csv",
            policy,
            {ck: dict(zip(("p1", "p2", "p3"), ks)) for ck, ks in per.items()},
        )
    return root


def _scores(root: Path):
    from neme.evaluation.scoring import score_policies
    from neme.workspace import Workspace

    ws = Workspace(root)
    return {
        s.policy: s
        for s in score_policies(
            ws.policies(),
            ws.read_split("test"),
            ws.default_classifier().path,
            kinematics=ws.kinematics,
            progress=False,
        )
    }


def test_cli_study_writes_every_file_and_lists_the_missing_criteria(data, tmp_path, capsys):
    out = tmp_path / "study"
    argv = ["study", "--data", str(data), "--out", str(out), "--quiet", "--n-boot", "300"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "winners" in printed and "target on zoo" in printed
    agree = pd.read_csv(out / "agreement.csv")
    assert set(agree["scope"]) == {"noisy", ZOO}  # oracle has a single checkpoint
    present = list(dict.fromkeys(agree["criterion"]))
    assert {"val_loss", "dtw", "mA", "mF1"} <= set(present)
    meta = json.loads((out / "study.json").read_text())
    assert meta["criteria_missing"] == [c for c in STUDY_CRITERIA if c not in present]
    assert meta["criteria_present"] == present
    assert meta["trials"]["noisy"] == dict.fromkeys(NOISE, 120)  # 3 subjects x 4 behaviours x 10
    assert meta["sources"] == {"noisy": "bench", "oracle": "bench"}
    assert meta["n_boot"] == 300 and meta["seed"] == 0 and meta["resample_checkpoints"]
    names = {p.name for p in out.iterdir()}
    want = {"agreement.md", "agreement.csv", "agreement.html", "study.json", "figure1_noisy.html"}
    want |= {f"scatter_{c}.html" for c in present} | {f"intervals_{m}.html" for m in METRICS}
    assert names == want
    if meta["criteria_missing"]:
        assert ", ".join(meta["criteria_missing"]) in (out / "agreement.md").read_text()

    scores = _scores(data)
    [fig] = figures_in_html(out / "scatter_mF1.html")
    assert [t.name for t in fig.data] == ["noisy", "oracle"]
    for trace in fig.data:
        per = scores[trace.name].per_checkpoint()
        sr = [10.0 * np.mean(BENCHED[trace.name][ck]) for ck in per["checkpoint"]]
        np.testing.assert_allclose(trace.x, per["mF1"].to_numpy(float))
        np.testing.assert_allclose(trace.y, sr)
        lo = [
            100 * stats.binomtest(int(round(1.2 * s)), 120).proportion_ci(method="wilson").low
            for s in sr
        ]
        np.testing.assert_allclose(np.asarray(trace.y) - trace.error_y.arrayminus, lo)
    [forest] = figures_in_html(out / "intervals_spearman.html")
    assert [t.name for t in forest.data] == ["noisy", "zoo (all policies)"]
    zoo = agree[agree["scope"] == ZOO].set_index("criterion")
    np.testing.assert_allclose(forest.data[1].x, zoo.loc[present, "spearman"].to_numpy())
    [fig1] = figures_in_html(out / "figure1_noisy.html")
    band = next(t for t in fig1.data if t.name == "SR 95% Wilson interval")
    assert len(band.y) == 2 * len(NOISE)


def test_cli_study_refuses_an_unknown_criterion(data, tmp_path, capsys):
    argv = ["study", "--data", str(data), "--out", str(tmp_path), "--criteria", "mF1", "bleu"]
    assert main(argv) == 2
    assert "unknown criteria bleu" in capsys.readouterr().err


def test_the_comparison_tab_draws_a_criterion_pick_and_the_agreement_table(data):
    from app.evaluate import EvaluationData, EvaluationDataError

    ev = EvaluationData(data)
    names = ev.study_criteria()
    assert {"val_loss", "dtw", "mA", "mF1"} <= set(names)
    assert names == [c for c in STUDY_CRITERIA if c in names]
    view = ev.study_view("dtw", "noisy")
    dtw = _scores(data)["noisy"].per_checkpoint()["dtw"].to_numpy(float)
    picked = list(NOISE)[int(np.argmin(dtw))]
    [line] = view["figure1"].layout.shapes
    assert line.x0 == float(list(NOISE).index(picked) + 1)  # epochs 1, 2, 3
    assert any(f"dtw picks {picked}" in a.text for a in view["figure1"].layout.annotations)
    html = view["table_html"]
    assert 'class="neme-study"' in html and "Within noisy" in html and "Across the zoo" in html
    other = ev.study_view("mF1", "oracle")  # one checkpoint: no figure 1, said so
    assert other["figure1"] is None and any("fewer than two" in n for n in other["notes"])
    with pytest.raises(EvaluationDataError, match="unknown study criterion"):
        ev.study_view("bleu", "noisy")
