"""Scoring policies end to end: meta-evaluation, DTW, cache, selection, table 2, figure 1, CLI."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import NOISE, figures_in_html, noisy

from neme.behaviours import NAMES
from neme.classifier.evaluate import TABLE2_CLASSES, evaluate_recordings, meta_evaluate
from neme.classifier.predict import Predictor
from neme.cli import main
from neme.evaluation.report import NO_TRIALS, ReportError, selection_table, table2, write_report
from neme.evaluation.scoring import AVERAGE, ScoringError, score_policy
from neme.evaluation.selection import select
from neme.evaluation.success import success_rates
from neme.io.rollouts import Rollout, RolloutAlignmentError, load_policy, write_rollout
from neme.workspace import Workspace

FIGURE1 = Path(__file__).parent / "fixtures" / "figure1.csv"


@pytest.fixture(scope="module")
def root(eval_root) -> Path:
    return eval_root


@pytest.fixture(scope="module")
def recs(root):
    return Workspace(root).read_split("test")


@pytest.fixture(scope="module")
def predictor(root):
    return Predictor.from_checkpoint(root / "neme" / "lstm_L32")


@pytest.fixture(scope="module")
def scores(root, recs, predictor):
    return {
        name: score_policy(
            load_policy(root / "policies" / name), recs, predictor, cache=False, progress=False
        )
        for name in ("oracle", "noisy")
    }


def test_replaying_the_teleoperation_gives_zero_dtw_and_neme_own_scores(scores, recs, predictor):
    at = scores["oracle"].at("replay")
    own = evaluate_recordings(predictor, recs).report  # NeME on the teleoperated actions
    for name in NAMES:
        if at.loc[name, "chunks"]:
            assert at.loc[name, "dtw"] == pytest.approx(0.0, abs=1e-9)
        if own["support"][name]:
            assert at.loc[name, "mA"] == pytest.approx(100 * own["per_class_recall"][name])
        if own["per_class_f1"][name] is not None:
            assert at.loc[name, "mF1"] == pytest.approx(100 * own["per_class_f1"][name])
        assert at.loc[name, "windows"] == own["support"][name]
    # the table-2 average is over the four classes of the paper, "all" is macro-F1 over all
    table_classes = [
        100 * own["per_class_f1"][c] for c in TABLE2_CLASSES if own["per_class_f1"][c] is not None
    ]
    assert at.loc[AVERAGE, "mF1"] == pytest.approx(np.mean(table_classes))
    assert at.loc["all", "mF1"] == pytest.approx(100 * own["macro_f1"])
    segments = [s for r in recs for s in r.segments]
    assert at.loc[list(NAMES), "chunks"].sum() == len(segments)


def test_dtw_grows_with_the_policy_error_and_picks_the_least_noisy_checkpoint(scores):
    table = selection_table(scores["noisy"])
    assert list(table["checkpoint"]) == list(NOISE)
    assert np.all(np.diff(table["dtw"]) > 0), table["dtw"]
    sel = select(table)
    assert sel["dtw"].checkpoint == "epoch_01" and sel["val_loss"].checkpoint == "epoch_03"
    assert not sel.has_sr and sel["dtw"].regret is None  # no trial log: no SR invented


def test_meta_evaluation_refuses_a_rollout_with_missing_frames(recs, predictor):
    rec = recs[0]
    short = Rollout(rec.meta.id, rec.timestamps[:-5], rec.action[:-5], "noisy", "epoch_01")
    with pytest.raises(RolloutAlignmentError, match=re.escape(rec.meta.id)) as info:
        meta_evaluate(predictor, [short], [rec])
    assert str(len(rec) - 5) in str(info.value)  # names the first missing frame


def trial_log(path: Path, sr_by_checkpoint: dict[str, float], policy: str = "noisy") -> Path:
    """10 trials per class and subject, the first round(sr * 10) successful."""
    rows = []
    for ck, sr in sr_by_checkpoint.items():
        for subject in ("p1", "p2", "p3"):
            for b in TABLE2_CLASSES:
                for trial in range(10):
                    rows.append((policy, ck, subject, trial, b, int(trial < round(sr * 10))))
    pd.DataFrame(
        rows, columns=["policy", "checkpoint", "subject", "trial", "behaviour", "success"]
    ).to_csv(path, index=False)
    return path


def test_trial_log_gives_sr_in_table2_and_dtw_agrees_with_it(scores, tmp_path):
    from neme.evaluation.success import read_trials

    success = success_rates(
        read_trials(
            trial_log(tmp_path / "trials.csv", {"epoch_01": 0.9, "epoch_02": 0.6, "epoch_03": 0.2})
        )
    )
    sel = select(selection_table(scores["noisy"], success))
    assert sel.has_sr
    dtw = sel["dtw"]
    assert dtw.checkpoint == "epoch_01" and dtw.regret == pytest.approx(0.0)
    assert dtw.spearman == pytest.approx(1.0) and dtw.mmrv == pytest.approx(0.0)
    assert sel["val_loss"].regret == pytest.approx(90.0 - 20.0)
    t2 = table2([scores["noisy"]], success, checkpoint="dtw")
    assert t2.index[0] == ("noisy", "epoch_01")
    row = t2.iloc[0]
    assert row[("Handwave", "S")] == pytest.approx(90.0)
    assert row[("Average", "S")] == pytest.approx(90.0)
    assert row[("Average", "D")] == pytest.approx(
        scores["noisy"].at("epoch_01").loc[list(TABLE2_CLASSES), "dtw"].mean()
    )


def test_report_without_trial_log_says_so_and_leaves_sr_empty(scores, tmp_path):
    out = write_report(tmp_path / "report", [scores["oracle"], scores["noisy"]])
    assert out.table2.xs("S", axis=1, level="measure").isna().all().all()
    for name in ("table2.md", "table2.html"):
        text = (tmp_path / "report" / name).read_text()
        assert NO_TRIALS in text and "noisy" in text
    flat = pd.read_csv(tmp_path / "report" / "table2.csv")
    assert list(flat["policy"]) == ["oracle", "noisy"]
    assert "Handwave_mF1" in flat.columns and flat["Handwave_S"].isna().all()
    [fig] = figures_in_html(tmp_path / "report" / "figure1_noisy.html")
    names = {t.name for t in fig.data}
    assert {"DTW (cm)", "mF1 (%)", "validation loss"} <= names
    assert not any("SR" in n or "success" in n for n in names if n)  # no SR without trials
    assert fig.layout.yaxis3.title.text == "DTW (cm)" and "no trial log" in fig.layout.title.text


def test_report_shows_the_sr_band_from_a_trial_log(scores, tmp_path):
    from neme.evaluation.report import figure1
    from neme.evaluation.success import read_trials

    log = read_trials(
        trial_log(tmp_path / "t.csv", {"epoch_01": 0.9, "epoch_02": 0.6, "epoch_03": 0.2})
    )
    fig = figure1(scores["noisy"], success_rates(log))
    names = [t.name for t in fig.data]
    assert "SR ± std over subjects" in names and "success rate (%)" in names
    sr = next(t for t in fig.data if t.name == "success rate (%)")
    np.testing.assert_allclose(sr.y, [90.0, 60.0, 20.0])


def test_reports_refuse_policies_scored_with_different_dtw_conventions(scores):
    other = dataclasses.replace(
        scores["noisy"], dtw_conventions={**scores["noisy"].dtw_conventions, "band": 5}
    )
    with pytest.raises(ReportError, match="DTW conventions"):
        write_report("/nonexistent/never-written", [scores["oracle"], other])


def test_the_cache_is_not_reused_with_another_robot_description(root, recs, predictor, tmp_path):
    import shutil

    import pinocchio as pin

    from robot_model import Kinematics, load_ergocub

    pdir = tmp_path / "policies" / "noisy"
    shutil.copytree(root / "policies" / "noisy", pdir, ignore=shutil.ignore_patterns("scores"))
    robot = load_ergocub(visuals=False)
    ours = Kinematics(robot)
    first = score_policy(load_policy(pdir), recs, predictor, kinematics=ours, progress=False)
    same = score_policy(
        load_policy(pdir), recs, predictor, kinematics=Kinematics(robot), progress=False
    )
    assert first.timing["scored"] == 3 and same.timing["cached"] == 3  # equal kinematics: reused
    longer = pin.Model(robot.model)  # another robot: a forearm 2 cm longer
    jid = longer.getJointId("l_wrist_roll")
    longer.jointPlacements[jid].translation = longer.jointPlacements[jid].translation + [0, 0, 0.02]
    other = score_policy(
        load_policy(pdir), recs, predictor, kinematics=Kinematics(longer), progress=False
    )
    assert other.timing["scored"] == 3 and other.timing["cached"] == 0


def test_cache_reuses_unchanged_checkpoints_and_rescores_a_changed_one(
    root, recs, predictor, tmp_path
):
    import shutil

    pdir = tmp_path / "policies" / "noisy"
    shutil.copytree(root / "policies" / "noisy", pdir, ignore=shutil.ignore_patterns("scores"))
    first = score_policy(load_policy(pdir), recs, predictor, progress=False)
    assert first.timing["scored"] == 3 and first.cache_path.is_file()
    again = score_policy(load_policy(pdir), recs, predictor, progress=False)
    assert again.timing == {**again.timing, "scored": 0, "cached": 3}
    pd.testing.assert_frame_equal(first.rows, again.rows)
    rec = recs[1]
    write_rollout(
        pdir / "rollouts" / "epoch_02" / f"{rec.meta.id}.npz",
        Rollout(rec.meta.id, rec.timestamps, noisy(rec, 0.3, 9)),
    )
    changed = score_policy(load_policy(pdir), recs, predictor, progress=False)
    assert changed.timing["scored"] == 1 and changed.timing["cached"] == 2
    before, after = first.per_checkpoint(), changed.per_checkpoint()
    assert after.loc[1, "dtw"] > before.loc[1, "dtw"]
    pd.testing.assert_frame_equal(before.drop(index=1), after.drop(index=1))


def test_a_checkpoint_without_a_recording_rollout_is_refused(root, recs, predictor, tmp_path):
    import shutil

    pdir = tmp_path / "policies" / "noisy"
    shutil.copytree(root / "policies" / "noisy", pdir, ignore=shutil.ignore_patterns("scores"))
    missing = recs[0].meta.id
    (pdir / "rollouts" / "epoch_02" / f"{missing}.npz").unlink()
    with pytest.raises(ScoringError, match=f"epoch_02.*{missing}"):
        score_policy(load_policy(pdir), recs, predictor, progress=False, cache=False)


def test_cli_score_report_and_select(root, tmp_path, capsys):
    assert main(["score", "--data", str(root), "--policy", "noisy", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert all(ck in out for ck in NOISE) and "DTW" in out
    assert (
        main(
            [
                "report",
                "--data",
                str(root),
                "--out",
                str(tmp_path / "r"),
                "--quiet",
                "--checkpoint",
                "dtw",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "| noisy | epoch_01 |" in out and NO_TRIALS in out
    assert (tmp_path / "r" / "figure1_oracle.html").is_file()


def test_cli_select_on_the_paper_figure1_table(capsys, tmp_path):
    assert main(["select", "--table", str(FIGURE1), "--plot", str(tmp_path / "f.html")]) == 0
    out = capsys.readouterr().out
    picks = {
        line.split()[0]: line.split()[2:6:3]
        for line in out.splitlines()
        if line.split() and line.split()[0] in ("val_loss", "dtw", "mF1")
    }
    assert picks == {
        "val_loss": ["epoch_01", "41.67"],
        "dtw": ["epoch_12", "8.40"],
        "mF1": ["epoch_08", "5.00"],
    }
    [fig] = figures_in_html(tmp_path / "f.html")
    band = next(t for t in fig.data if t.name == "SR band (sr_lower to sr_upper)")
    sr = next(t for t in fig.data if t.name == "success rate (%)")
    table = pd.read_csv(FIGURE1)
    np.testing.assert_allclose(sr.y, table["sr"])
    n = len(table)  # the band: upper bound forward, lower back
    np.testing.assert_allclose(band.y[:n], table["sr_upper"])
    np.testing.assert_allclose(band.y[n:], table["sr_lower"][::-1])
    stars = {
        t.hovertemplate.split(" picks ")[0]: t.hovertemplate.split(" picks ")[1].split("<")[0]
        for t in fig.data
        if t.hovertemplate and " picks " in t.hovertemplate
    }
    assert stars["DTW (cm)"] == "epoch_12" and stars["mF1 (%)"] == "epoch_08"


def test_cli_without_a_neme_checkpoint_says_how_to_make_one(root, tmp_path, capsys):
    assert main(["score", "--data", str(root), "--neme", str(tmp_path / "none"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no NeME checkpoint" in err and "neme train" in err


def test_trial_log_may_name_checkpoints_by_epoch_and_unknown_ones_are_reported(scores, tmp_path):
    from neme.evaluation.success import read_trials

    log = read_trials(trial_log(tmp_path / "t.csv", {"1": 0.9, "2": 0.6, "3": 0.2, "7": 0.5}))
    assert log["checkpoint"].dtype.kind == "i"  # read as epoch numbers
    table = selection_table(scores["noisy"], success_rates(log))
    np.testing.assert_allclose(table["sr"], [90.0, 60.0, 20.0])
    out = write_report(tmp_path / "r", [scores["noisy"]], success_rates(log), figures=False)
    assert any("7" in n and "does not have" in n for n in out.notes)


def test_report_fills_s_figure1s_band_and_agreement_from_a_bench_log(root, tmp_path, capsys):
    import shutil

    from conftest import write_bench_log
    from scipy import stats

    data = tmp_path / "data"
    shutil.copytree(root, data, ignore=shutil.ignore_patterns("trials.csv"))
    # fewer successes as the noise grows; subjects differ, so the band has a width
    per_subject = {"epoch_01": [9, 7, 8], "epoch_02": [6, 4, 8], "epoch_03": [1, 3, 2]}
    write_bench_log(
        data / "policies" / "noisy" / "bench" / "trials.csv",
        "noisy",
        {ck: dict(zip(("p1", "p2", "p3"), ks)) for ck, ks in per_subject.items()},
    )
    out = tmp_path / "report"
    argv = ["report", "--data", str(data), "--out", str(out), "--quiet", "--checkpoint", "dtw"]
    assert main(argv) == 0  # no --trials: the bench log is found
    capsys.readouterr()
    sr = {ck: 10.0 * np.mean(ks) for ck, ks in per_subject.items()}  # % (10 trials each)
    std = {ck: 10.0 * np.std(ks) for ck, ks in per_subject.items()}  # over subjects, ddof=0

    flat = pd.read_csv(out / "table2.csv").set_index("policy")
    shown = flat.loc["noisy", "checkpoint"]
    for cls in ("Handwave", "Handshake", "Payload reception", "Standstill", "Average"):
        assert flat.loc["noisy", f"{cls}_S"] == pytest.approx(sr[shown])
    assert flat.loc["noisy", "S_source"] == "bench"
    assert np.isnan(flat.loc["oracle", "Handwave_S"])  # no log for oracle: nothing invented
    md = (out / "table2.md").read_text()
    assert "S (bench, simulated)" in md and f"oracle: {NO_TRIALS}" in md

    [fig] = figures_in_html(out / "figure1_noisy.html")
    line = next(t for t in fig.data if t.name == "success rate (%, bench, simulated)")
    np.testing.assert_allclose(line.y, [sr[ck] for ck in NOISE])
    band = next(t for t in fig.data if t.name == "SR ± std over subjects")
    upper = [sr[ck] + std[ck] for ck in NOISE]
    lower = [sr[ck] - std[ck] for ck in NOISE]
    np.testing.assert_allclose(band.y, upper + lower[::-1])
    assert "bench, simulated" in fig.layout.title.text

    sel = pd.read_csv(out / "selection.csv").set_index(["policy", "name"])
    dtw = pd.read_csv(out / "scores.csv").query("policy == 'noisy' and behaviour == 'average'")
    dtw = dtw.set_index("checkpoint")["dtw"].reindex(list(NOISE)).to_numpy()
    rates = np.array([sr[ck] for ck in NOISE])
    picked = list(NOISE)[int(np.argmin(dtw))]
    row = sel.loc[("noisy", "dtw")]
    assert row["regret"] == pytest.approx(rates.max() - sr[picked])
    assert row["spearman"] == pytest.approx(stats.spearmanr(-dtw, rates).statistic)
    assert row["sr_source"] == "bench"

    # the agreement file: the same statistics as the selection, with intervals around them
    agree = pd.read_csv(out / "agreement.csv").set_index(["policy", "criterion"])
    for name in sel.loc["noisy"].index:
        a, s = agree.loc[("noisy", name)], sel.loc[("noisy", name)]
        for stat in ("regret", "spearman", "kendall", "pearson", "mmrv"):
            if np.isnan(s[stat]):
                continue
            assert a[stat] == pytest.approx(s[stat]), (name, stat)
            assert a[f"{stat}_lo"] <= a[stat] + 1e-9 <= a[f"{stat}_hi"] + 2e-9, (name, stat)
    assert agree["paired"].all()  # the bench's checkpoints share their trials
    text = (out / "agreement.md").read_text()
    assert "## noisy (SR: bench, simulated)" in text and "subject bootstrap 95%" in text
    assert "oracle" not in text  # no trial, no agreement
