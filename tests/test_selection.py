"""Checkpoint selection: the paper's figure 1 claims, MMRV by hand and against SIMPLER's
definition, correlations against scipy, ties, NaN and selection without SR."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from neme.evaluation.selection import (
    CRITERIA,
    SelectionError,
    agreement,
    agreement_intervals,
    mmrv,
    pick,
    rank_policies,
    regret_at_1,
    replicate_agreement,
    select,
)
from neme.evaluation.success import sr_replicates

REPO = Path(__file__).resolve().parents[1]
FIGURE1 = Path(__file__).parent / "fixtures" / "figure1.csv"
PAPER_TEX = REPO.parent / "shared" / "paper" / "neme-paper.tex"


@pytest.fixture(scope="module")
def figure1() -> pd.DataFrame:
    return pd.read_csv(FIGURE1)


def test_figure1_picks_and_regrets_are_the_papers(figure1):
    # Paper, section 5: validation loss selects epoch 1, DTW is lowest at the last epoch, mF1
    # selects the 8th epoch, the one closest to the SR peak (75 at epochs 6 and 7).
    s = select(figure1, checkpoint="epoch")
    assert s.has_sr and s.missing == ("mA",)
    assert s.best_sr == 75.0 and s.best_sr_checkpoints == (6, 7)
    assert (s["val_loss"].checkpoint, s["dtw"].checkpoint, s["mF1"].checkpoint) == (1, 12, 8)
    assert s["mF1"].regret == pytest.approx(75 - 70)
    assert s["val_loss"].regret == pytest.approx(75 - 33.33)
    assert s["dtw"].regret == pytest.approx(75 - 66.6)
    assert s["mF1"].regret < s["dtw"].regret < s["val_loss"].regret
    assert s["mF1"].column == "mf1"  # matched ignoring case


def test_figure1_band_is_sr_plus_minus_a_std(figure1):
    # The shaded band of figure 1 is SR +/- the std over subjects: symmetric about SR.
    centre = (figure1["sr_upper"] + figure1["sr_lower"]) / 2
    np.testing.assert_allclose(centre, figure1["sr"], atol=0.006)
    assert (figure1["sr_upper"] >= figure1["sr"]).all()


def test_figure1_epoch8_is_table2_xbg(figure1):
    # Table 2 reports XBG at its selected (8th) epoch: average mF1 71.3, SR 70.0.
    row = figure1.set_index("epoch").loc[8]
    assert abs(row["mf1"] - 71.3) <= 0.05 and row["sr"] == 70.0


def _paper_coordinates(tex: str) -> list[list[tuple[float, float]]]:
    start = tex.index(r"\label{fig:main_figure}")
    figure = tex[tex.rindex(r"\begin{figure}", 0, start) : start]
    blocks = re.findall(r"coordinates\s*\{(.*?)\}", figure, flags=re.S)
    return [
        [(float(x), float(y)) for x, y in re.findall(r"\(\s*([-\d.]+)\s*,\s*([-\d.]+)\s*\)", b)]
        for b in blocks
    ]


def test_fixture_equals_the_papers_coordinates(figure1):
    if not PAPER_TEX.is_file():
        pytest.skip("the paper's LaTeX source is not beside the checkout")
    series = _paper_coordinates(PAPER_TEX.read_text(encoding="utf-8"))
    # Plot order in the figure: validation loss, DTW, SR, mF1, SR upper band, SR lower band.
    columns = ["val_loss", "dtw", "sr", "mf1", "sr_upper", "sr_lower"]
    assert len(series) == len(columns)
    for column, points in zip(columns, series):
        xs, ys = zip(*points)
        assert list(xs) == figure1["epoch"].tolist(), column
        np.testing.assert_array_equal(ys, figure1[column].to_numpy(), err_msg=column)


# --- MMRV -----------------------------------------------------------------------------------


def _simpler_mmrv(sim, real) -> float:
    """SIMPLER's published definition, transcribed loop for loop."""
    out = []
    for i in range(len(sim)):
        worst = 0.0
        for j in range(len(sim)):
            if (sim[i] > sim[j]) != (real[i] > real[j]):
                worst = max(worst, abs(real[i] - real[j]))
        out.append(worst)
    return float(np.mean(out))


def test_mmrv_hand_cases():
    sr = np.array([10.0, 20.0, 30.0, 40.0, 50.0])
    assert mmrv([1, 2, 3, 4, 5], sr, "higher") == 0.0
    assert mmrv([5, 4, 3, 2, 1], sr, "lower") == 0.0
    # one adjacent pair swapped (SR gap 10) among 5: both members violate by 10, others by 0
    assert mmrv([1, 2, 4, 3, 5], sr, "higher") == pytest.approx(2 * 10 / 5)
    # a non-adjacent swap of 1 and 3 (gap 20): items 1 and 3 violate by 20, item 2 by 10
    assert mmrv([3, 2, 1, 4, 5], sr, "higher") == pytest.approx((20 + 10 + 20) / 5)
    # fully reversed 3 items: the ends violate by 20, the middle by 10
    assert mmrv([3, 2, 1], [10.0, 20.0, 30.0], "higher") == pytest.approx(50 / 3)


def test_mmrv_matches_simpler_definition_with_ties():
    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(2, 15))
        p = rng.integers(0, 5, n).astype(float)  # many ties
        s = rng.integers(0, 4, n) * 25.0
        assert mmrv(p, s, "higher") == pytest.approx(_simpler_mmrv(p, s))
        assert mmrv(p, s, "lower") == pytest.approx(_simpler_mmrv(-p, s))


def test_mmrv_drops_nan_rows():
    assert mmrv([1, np.nan, 2, 3], [10.0, 99.0, 30.0, np.nan], "higher") == 0.0
    assert math.isnan(mmrv([np.nan], [1.0], "higher"))


# --- correlations, pick, regret -------------------------------------------------------------


@pytest.mark.parametrize("direction", ["lower", "higher"])
def test_agreement_correlations_equal_scipy(direction):
    rng = np.random.default_rng(7)
    values = rng.normal(size=40)
    sr = 50 + 20 * values + rng.normal(scale=15, size=40)
    values[[3, 11]] = np.nan
    sr[[5, 11, 20]] = np.nan
    a = agreement(values, sr, direction)
    keep = ~(np.isnan(values) | np.isnan(sr))
    x = values[keep] if direction == "higher" else -values[keep]
    y = sr[keep]
    assert (a["n"], a["dropped"]) == (36, 4)  # rows 3, 5, 11, 20
    rho = stats.spearmanr(x, y)
    tau = stats.kendalltau(x, y, variant="b")
    r = stats.pearsonr(x, y)
    assert a["spearman"] == pytest.approx(rho.statistic)
    assert a["spearman_p"] == pytest.approx(rho.pvalue)
    assert a["kendall"] == pytest.approx(tau.statistic)
    assert a["kendall_p"] == pytest.approx(tau.pvalue)
    assert a["pearson"] == pytest.approx(r.statistic)
    assert a["pearson_p"] == pytest.approx(r.pvalue)
    assert a["mmrv"] == pytest.approx(_simpler_mmrv(x, y))
    # the pick ignores NaN values and regret uses the known SRs
    best = int(np.nanargmax(values if direction == "higher" else -values))
    assert a["picked"] == best
    if not np.isnan(sr[best]):
        assert a["regret"] == pytest.approx(np.nanmax(sr) - sr[best])


def test_orientation_flips_the_sign():
    v, s = [0.9, 0.7, 0.8, 0.6], [40.0, 70.0, 50.0, 80.0]
    low, high = agreement(v, s, "lower"), agreement(v, s, "higher")
    assert low["spearman"] == pytest.approx(1.0) and high["spearman"] == pytest.approx(-1.0)
    assert low["mmrv"] == 0.0 and low["regret"] == 0.0 and low["picked"] == 3


def test_pick_ties_take_the_earliest_and_ignore_nan():
    assert pick([1.0, 3.0, 3.0, 2.0], "higher") == 1
    assert pick([2.0, 1.0, 1.0], "lower") == 1
    assert pick([np.nan, 5.0, np.nan, 5.0], "higher") == 1
    assert pick([np.inf, 1.0], "lower") == 1
    with pytest.raises(SelectionError, match="all 2 values are NaN"):
        pick([np.nan, np.nan], "lower")
    with pytest.raises(SelectionError, match="direction"):
        pick([1.0], "best")


def test_regret_is_nan_when_the_pick_has_no_sr():
    assert math.isnan(regret_at_1([1.0, 2.0, 3.0], [50.0, 60.0, np.nan], "higher"))
    assert regret_at_1([1.0, 2.0, 3.0], [50.0, 60.0, np.nan], "lower") == pytest.approx(10.0)
    with pytest.raises(SelectionError, match="differ in length"):
        regret_at_1([1.0, 2.0], [1.0], "lower")


def test_degenerate_correlations_are_nan():
    a = agreement([1.0, 1.0, 1.0], [10.0, 20.0, 30.0], "higher")
    assert math.isnan(a["spearman"]) and math.isnan(a["pearson"]) and a["picked"] == 0
    one = agreement([1.0, 2.0], [np.nan, 5.0], "higher")
    assert one["n"] == 1 and math.isnan(one["kendall"]) and one["mmrv"] == 0.0


# --- select ---------------------------------------------------------------------------------


def test_select_without_sr_still_picks(figure1):
    for table in (figure1.drop(columns="sr"), figure1.assign(sr=np.nan)):
        s = select(table, checkpoint="epoch")
        assert not s.has_sr and s.best_sr is None and s.best_sr_checkpoints == ()
        assert [r.checkpoint for r in s.criteria] == [1, 12, 8]
        for r in s.criteria:
            assert r.sr is None and r.regret is None and r.spearman is None and r.mmrv is None
        assert "no success rate" in s.format()
        assert s.to_frame()["sr"].isna().all()


def test_select_with_partial_sr():
    table = pd.DataFrame(
        {
            "checkpoint": ["a", "b", "c", "d"],
            "mF1": [50.0, 60.0, 70.0, 65.0],
            "val_loss": [0.5, 0.4, 0.45, 0.6],
            "sr": [40.0, 55.0, np.nan, 60.0],
        }
    )
    s = select(table)
    assert s["mF1"].checkpoint == "c" and s["mF1"].sr is None and s["mF1"].regret is None
    assert s["mF1"].n == 3 and s["mF1"].dropped == 1
    assert s["val_loss"].checkpoint == "b" and s["val_loss"].regret == pytest.approx(5.0)
    assert s.best_sr_checkpoints == ("d",)


def test_select_frame_and_text(figure1):
    s = select(figure1, checkpoint="epoch")
    frame = s.to_frame()
    assert frame["name"].tolist() == ["val_loss", "dtw", "mF1"]
    assert frame.set_index("name").loc["mF1", "checkpoint"] == 8
    assert frame.dtypes["regret"] == np.float64
    text = s.format()
    assert "best SR 75.00 at checkpoint 6, 7" in text and "mF1" in text


def test_select_custom_criteria_and_errors():
    table = pd.DataFrame(
        {"checkpoint": [1, 2, 3], "score": [3.0, 1.0, 2.0], "sr": [70.0, 20.0, 50.0]}
    )
    s = select(table, criteria={**CRITERIA, "score": "higher"})
    assert s["score"].checkpoint == 1 and s["score"].mmrv == 0.0
    with pytest.raises(SelectionError, match="none of the criteria"):
        select(table)
    with pytest.raises(SelectionError, match="appear more than once"):
        select(pd.DataFrame({"checkpoint": [1, 1], "mF1": [1.0, 2.0]}))
    with pytest.raises(SelectionError, match="non-numeric"):
        select(pd.DataFrame({"checkpoint": [1, 2], "mF1": ["1.0", "bad"]}))
    with pytest.raises(SelectionError, match="no 'checkpoint' column"):
        select(pd.DataFrame({"epoch": [1, 2], "mF1": [1.0, 2.0]}))
    with pytest.raises(SelectionError, match="direction"):
        select(table, criteria={"score": "up"})
    with pytest.raises(KeyError, match="no criterion"):
        s["dtw"]


# --- rank_policies --------------------------------------------------------------------------


def test_rank_policies_table2(figure1):
    # XBG over the 12 epochs of figure 1; XBG-RGB selected at its 4th epoch with mF1 69.9 and
    # SR 61.7 (table 2; its other epochs are not reported, so give them lower mF1).
    xbg = figure1.rename(columns={"epoch": "checkpoint", "mf1": "mF1"}).assign(policy="XBG")
    rgb = pd.DataFrame(
        {
            "policy": "XBG-RGB",
            "checkpoint": [2, 4, 6],
            "mF1": [60.0, 69.9, 65.0],
            "sr": [np.nan, 61.7, np.nan],
        }
    )
    ranked = rank_policies(pd.concat([xbg, rgb], ignore_index=True))
    assert ranked["policy"].tolist() == ["XBG", "XBG-RGB"]
    assert ranked["checkpoint"].tolist() == [8, 4]
    assert ranked["sr"].tolist() == [70.0, 61.7]
    assert ranked["rank"].tolist() == [1, 2] and ranked["sr_rank"].tolist() == [1, 2]
    assert ranked.attrs["spearman"] == pytest.approx(1.0)
    assert ranked.attrs["kendall"] == pytest.approx(1.0)


def test_rank_policies_correlation_and_missing_sr():
    rows = pd.DataFrame(
        {
            "policy": ["a", "a", "b", "c", "d"],
            "checkpoint": [1, 2, 1, 1, 1],
            "dtw": [2.0, 1.5, 1.0, 3.0, 2.5],
            "sr": [10.0, 40.0, 30.0, 20.0, 50.0],
        }
    )
    ranked = rank_policies(rows, by="dtw")
    assert ranked["policy"].tolist() == ["b", "a", "d", "c"]
    assert ranked.loc[ranked["policy"] == "a", "checkpoint"].item() == 2
    x = -np.array([1.0, 1.5, 2.5, 3.0])
    y = np.array([30.0, 40.0, 50.0, 20.0])
    assert ranked.attrs["spearman"] == pytest.approx(stats.spearmanr(x, y).statistic)
    assert ranked.attrs["kendall"] == pytest.approx(stats.kendalltau(x, y).statistic)
    partial = rank_policies(rows.assign(sr=[10.0, np.nan, 30.0, 20.0, 50.0]), by="dtw")
    assert "spearman" not in partial.attrs and "sr_rank" not in partial.columns
    assert math.isnan(partial.loc[partial["policy"] == "a", "sr"].item())
    no_sr = rank_policies(rows.drop(columns="sr"), by="dtw")
    assert "sr" not in no_sr.columns and no_sr["rank"].tolist() == [1, 2, 3, 4]
    with pytest.raises(SelectionError, match="unknown criterion"):
        rank_policies(rows, by="bleu")


@pytest.mark.parametrize("direction", ["lower", "higher"])
def test_replicate_agreement_equals_agreement_row_by_row(direction):
    rng = np.random.default_rng(3)
    values = rng.normal(size=12)
    values[4] = np.nan  # a checkpoint without the criterion
    values[7] = values[2]  # a tie in the criterion
    sr = np.round(rng.uniform(0, 100, size=(40, 12)) / 10) * 10  # many SR ties
    sr[5] = 50.0  # a constant row: correlations undefined
    got = replicate_agreement(values, sr, direction)
    for r in range(len(sr)):
        want = agreement(values, sr[r], direction)
        for stat in ("regret", "spearman", "kendall", "pearson", "mmrv"):
            np.testing.assert_allclose(got[stat][r], want[stat], rtol=1e-12, atol=1e-12,
                                       err_msg=f"{stat}, replicate {r}")  # fmt: skip


def _bench_like(success: np.ndarray, subjects=("s1", "s2", "s3")) -> pd.DataFrame:
    """A trial log of one policy: success (checkpoints, subjects, trials) of one behaviour."""
    rows = [
        ("p", c + 1, subjects[s], k, "wave", int(success[c, s, k]))
        for c in range(success.shape[0])
        for s in range(success.shape[1])
        for k in range(success.shape[2])
    ]
    return pd.DataFrame(rows, columns=["policy", "checkpoint", "subject", "trial", "behaviour",
                                       "success"])  # fmt: skip


def test_agreement_intervals_narrow_with_more_trials_and_cover_the_value():
    # SR rising with the checkpoint; the criterion orders the checkpoints as the true rates do
    rng = np.random.default_rng(0)
    true = np.linspace(0.2, 0.8, 6)
    widths = []
    for trials in (10, 200):
        success = rng.random((6, 3, trials)) < true[:, None, None]
        table = pd.DataFrame({"checkpoint": range(1, 7), "mF1": true * 100})
        a = agreement_intervals(table, sr_replicates(_bench_like(success), n_boot=400))
        row = a.loc["mF1"]
        for stat in ("spearman", "kendall", "pearson", "mmrv", "regret"):
            assert row[f"{stat}_lo"] <= row[stat] + 1e-9 and row[stat] <= row[f"{stat}_hi"] + 1e-9
        widths.append(row["spearman_hi"] - row["spearman_lo"])
    assert widths[1] < widths[0] / 2, widths
    assert a.loc["mF1", "spearman_lo"] > 0.8  # 200 trials a subject: the ranking is certain


def test_agreement_intervals_say_when_an_epochs_criterion_is_noise():
    # every checkpoint equally good: whatever the criterion picks, the interval spans zero
    rng = np.random.default_rng(1)
    success = rng.random((12, 3, 10)) < 0.5
    table = pd.DataFrame({"checkpoint": range(1, 13), "val_loss": rng.normal(size=12)})
    row = agreement_intervals(table, sr_replicates(_bench_like(success), n_boot=500)).loc[
        "val_loss"
    ]
    assert row["spearman_lo"] < 0 < row["spearman_hi"]
    assert row["regret_hi"] > 10  # 30 trials: the pick can be far from the best


def test_agreement_intervals_refuse_tables_without_common_checkpoints():
    success = np.ones((2, 1, 2), dtype=bool)
    reps = sr_replicates(_bench_like(success, subjects=("s1",)), n_boot=10)
    with pytest.raises(SelectionError, match="no checkpoint of the table"):
        agreement_intervals(pd.DataFrame({"checkpoint": [7, 8], "mF1": [1.0, 2.0]}), reps)
