"""The stakeholder's page: the winner and the honest reasons, in one file that needs nothing else."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
from conftest import figures_in_html

from neme.cli import main
from neme.evaluation.stakeholder import decide_winner
from neme.evaluation.study import run_study


def _trials(successes: dict[int, list[int]]) -> pd.DataFrame:
    rows = []
    for ck, outcome in successes.items():
        for k, ok in enumerate(outcome):
            rows.append({"policy": "p", "checkpoint": ck, "subject": "ab"[k % 2], "trial": k,
                         "behaviour": "wave", "success": ok})  # fmt: skip
    return pd.DataFrame(rows)


def test_the_page_says_when_another_criterion_agrees_better_with_success():
    # SR rises over the checkpoints; the validation loss follows it, mF1 runs the other way
    sr = {1: [0] * 8 + [1] * 2, 2: [0] * 5 + [1] * 5, 3: [0] * 1 + [1] * 9}
    table = pd.DataFrame({"policy": "p", "checkpoint": [1, 2, 3], "mF1": [70.0, 60.0, 50.0],
                          "val_loss": [0.9, 0.5, 0.1]})  # fmt: skip
    study = run_study(table, _trials(sr), n_boot=200)
    study.meta.setdefault("sources", {"p": "bench"})
    d = decide_winner([object()], study=study, criterion="mF1")
    assert (d.policy, d.checkpoint, d.sr, d.trials) == ("p", "1", 20.0, 10)  # mF1's pick
    assert (d.best_checkpoint, d.best_sr) == ("3", 90.0)
    assert d.headline.startswith("p at 1 wins: picked by mF1 among 3 checkpoints")
    text = " ".join(d.reasons)
    assert "Spearman -1.00" in text and "regret@1 70.0 SR points" in text
    assert "the criterion with the lowest regret is val_loss" in text and "not mF1" in text
    assert "not the robot's" in text  # bench successes are said to be simulated
    honest = decide_winner([object()], study=study, criterion="val_loss")
    assert honest.checkpoint == "3" and "val_loss has the lowest regret" in " ".join(honest.reasons)


def test_neme_report_writes_a_self_contained_page_of_the_winner(benched_root, tmp_path, capsys):
    out = tmp_path / "report"
    argv = ["report", "--data", str(benched_root), "--out", str(out), "--quiet", "--n-boot", "200"]
    assert main(argv) == 0
    page = (out / "stakeholder.html").read_text(encoding="utf-8")
    # it needs nothing but itself: no script, style or image from elsewhere
    assert not re.search(r"<(script|link|img|iframe)[^>]+(src|href)=", page)
    assert "Plotly.newPlot" in page and "plotly.js" in page.lower()
    headline = re.search(r"<p class='headline' id='headline'>(.*?)</p>", page).group(1)
    assert headline in capsys.readouterr().out
    # the winner is mF1's pick and its SR is the bench log's
    scores = pd.read_csv(out / "scores.csv")
    avg = scores[scores["class"] == "average"] if "class" in scores else scores
    log = pd.read_csv(benched_root / "policies" / "tiny" / "bench" / "trials.csv")
    picked = re.match(r"tiny at (\w+) wins: picked by mF1", headline).group(1)
    per = avg.groupby("checkpoint")["mF1"].mean()
    assert picked == per.idxmax()
    sr = 100 * log[log["checkpoint"] == picked]["success"].astype(bool).mean()
    assert f"success rate (bench, simulated) is {sr:.0f}%" in headline
    # figure 1 of the policy and a replay per outcome the picked checkpoint had
    figures = figures_in_html(out / "stakeholder.html")
    replays = [f for f in figures if any(t.name == "robot" for t in f.data)]
    outcomes = set(log[log["checkpoint"] == picked]["success"].astype(bool))
    assert len(replays) == len(outcomes) and len(figures) == 1 + len(replays)
    for f in replays:
        assert {t.name for t in f.data} >= {"robot", "human", "payload"}
        steps = f.layout.sliders[0].steps  # one per animation frame (added by addFrames)
        assert len(steps) > 10 and np.isfinite(np.asarray(f.data[0].z, float)).any()
    assert page.count("Plotly.addFrames") == len(replays)
    marks = re.findall(r"<div><p>([✔✖])", page)
    assert sorted(marks) == sorted({True: "✔", False: "✖"}[o] for o in outcomes)


def test_without_trials_the_pick_is_said_to_be_the_criterions_alone(benched_root, tmp_path):
    import shutil

    root = tmp_path / "data"
    shutil.copytree(benched_root, root)
    (root / "policies" / "tiny" / "bench" / "trials.csv").unlink()
    out = tmp_path / "report"
    assert main(["report", "--data", str(root), "--out", str(out), "--quiet"]) == 0
    page = (out / "stakeholder.html").read_text(encoding="utf-8")
    assert "is the pick of mF1 among 2 checkpoints of 1 policy; no success rate backs it" in page
    assert "bench the policies (`neme bench`)" in page
