"""Trial logs and success rates: Wilson against scipy, CSV errors by line, macro averages,
per-subject spread and the subject-clustered bootstrap."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from neme.behaviours import UnknownBehaviourError
from neme.evaluation.success import (
    COLUMNS,
    TrialLogError,
    canonical_behaviour,
    read_trials,
    sr_replicates,
    subject_bootstrap,
    success_rates,
    wilson_interval,
)

HEADER = ",".join(COLUMNS)


def _write(tmp_path: Path, text: str, name: str = "trials.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _log(outcomes: dict[tuple[str, str], list[int]], policy="xbg", checkpoint=8) -> pd.DataFrame:
    """A trials table from {(subject, behaviour): [1, 0, ...]}."""
    rows = [
        (policy, checkpoint, subject, t + 1, behaviour, bool(o))
        for (subject, behaviour), results in outcomes.items()
        for t, o in enumerate(results)
    ]
    return pd.DataFrame(rows, columns=list(COLUMNS))


def _overall(rates: pd.DataFrame) -> pd.Series:
    return rates[rates["behaviour"] == "overall"].iloc[0]


# --- Wilson ---------------------------------------------------------------------------------


@pytest.mark.parametrize("confidence", [0.95, 0.8])
def test_wilson_matches_scipy(confidence):
    ks, ns = [], []
    for n in (1, 2, 3, 5, 10, 30, 97, 250):
        for k in sorted({0, 1, n // 3, n // 2, n - 1, n}):
            if 0 <= k <= n:
                ks.append(k)
                ns.append(n)
    lo, hi = wilson_interval(np.array(ks), np.array(ns), confidence)
    for k, n, a, b in zip(ks, ns, lo, hi):
        ref = stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
        assert a == pytest.approx(ref.low, abs=1e-12), (k, n)
        assert b == pytest.approx(ref.high, abs=1e-12), (k, n)


def test_wilson_shapes_and_edges():
    lo, hi = wilson_interval(3, 10)
    assert isinstance(lo, float) and 0 < lo < 0.3 < hi < 1
    lo, hi = wilson_interval(np.array([[0, 5], [2, 0]]), np.array([[10, 5], [4, 0]]))
    assert lo.shape == (2, 2) and lo[0, 0] == 0.0 and hi[0, 1] == 1.0
    assert math.isnan(lo[1, 1]) and math.isnan(hi[1, 1])
    with pytest.raises(ValueError, match="successes=6, n=5"):
        wilson_interval([1, 6], [2, 5])
    with pytest.raises(ValueError, match="confidence"):
        wilson_interval(1, 2, confidence=1.0)


# --- reading logs ---------------------------------------------------------------------------


def test_read_trials_values_names_and_extras(tmp_path):
    path = _write(
        tmp_path,
        f"{HEADER},operator\n"
        "xbg,8,s1,1,wave,1,anna\n"
        "xbg,8,s1,2,Handwave,Yes,anna\n"
        "\n"
        "xbg, 8 ,s2,1,Payload reception,false,ben\n"
        "xbg,8,s2,1,Pick + walk,NO,ben\n"
        "xbg,8,s2,1,walk with payload,true,\n",
    )
    with pytest.raises(TrialLogError) as err:  # pick_walk given twice
        read_trials(path)
    assert err.value.lines == (6, 7) and "lines 6, 7" in str(err.value)
    lines = path.read_text().splitlines()
    _write(tmp_path, "\n".join(lines[:-1]) + "\n")
    trials = read_trials(path)
    assert trials.columns.tolist() == list(COLUMNS) + ["operator"]
    assert trials["behaviour"].tolist() == ["wave", "wave", "pick", "pick_walk"]
    assert trials["success"].tolist() == [True, True, False, False]
    assert trials["checkpoint"].dtype == np.int64 and trials["checkpoint"].tolist() == [8] * 4
    assert trials["subject"].tolist() == ["s1", "s1", "s2", "s2"]
    assert trials["operator"].tolist() == ["anna", "anna", "ben", "ben"]
    assert trials.attrs["source"] == str(path)


def test_canonical_behaviour_names():
    assert [
        canonical_behaviour(n)
        for n in (
            "wave",
            "Handshake",
            "PICK_STILL",
            "pick+walk",
            "Standstill",
            "still with payload",
        )
    ] == ["wave", "shake", "pick_still", "pick_walk", "still", "pick_still"]
    with pytest.raises(UnknownBehaviourError, match="jump"):
        canonical_behaviour("jump")


def test_csv_errors_name_file_line_and_value(tmp_path):
    path = _write(
        tmp_path,
        f"{HEADER}\n"
        "xbg,8,s1,1,wave,1\n"
        "\n"  # blank lines keep counting
        "xbg,8,s1,2,jump,1\n"
        "xbg,8,s1,3,wave,maybe\n"
        "xbg,,s1,4,wave,0\n",
    )
    with pytest.raises(TrialLogError) as err:
        read_trials(path)
    message = str(err.value)
    assert f"{path}:4: unknown behaviour 'jump'" in message
    assert f"{path}:5: success is 'maybe'" in message
    assert f"{path}:6: empty checkpoint" in message
    assert err.value.lines == (4, 5, 6) and err.value.path == str(path)


@pytest.mark.parametrize(
    "text, match, lines",
    [
        (
            "policy,checkpoint,subject,trial,success\nxbg,8,s1,1,1\n",
            "lacks column.*behaviour",
            (1,),
        ),
        (f"{HEADER},policy\nxbg,8,s1,1,wave,1,x\n", "repeated column.*policy", (1,)),
        (f"{HEADER}\nxbg,8,s1,1,wave,1\nxbg,8,s1\n", "3 fields, the header has 6", (3,)),
        ("", "empty trial log", ()),
    ],
)
def test_csv_structure_errors(tmp_path, text, match, lines):
    path = _write(tmp_path, text)
    with pytest.raises(TrialLogError, match=match) as err:
        read_trials(path)
    assert err.value.lines == lines and str(path) in str(err.value)


def test_missing_file_is_a_trial_log_error(tmp_path):
    with pytest.raises(TrialLogError, match="cannot open"):
        read_trials(tmp_path / "absent.csv")


# --- rates ----------------------------------------------------------------------------------


def _table2_xbg() -> pd.DataFrame:
    # 3 subjects x 10 trials per behaviour (the paper's protocol) with table 2's XBG successes:
    # handwave 22/30, handshake 14/30, payload reception 25/30, standstill 23/30.
    per_subject = {"wave": (8, 7, 7), "shake": (5, 4, 5), "pick": (9, 8, 8), "still": (8, 8, 7)}
    outcomes = {
        (f"s{i + 1}", b): [1] * k + [0] * (10 - k)
        for b, ks in per_subject.items()
        for i, k in enumerate(ks)
    }
    return _log(outcomes)


def test_paper_table2_average_is_the_macro_mean():
    rates = success_rates(_table2_xbg(), n_boot=200).set_index("behaviour")
    np.testing.assert_allclose(
        rates.loc[["wave", "shake", "pick", "still"], "sr"], [73.3, 46.7, 83.3, 76.7], atol=0.05
    )
    assert rates.loc["overall", "sr"] == pytest.approx(70.0)  # table 2: XBG average S
    assert rates.loc["overall", "trials"] == 120 and rates.loc["overall", "subjects"] == 3


def test_macro_and_pooled_differ_on_unbalanced_trials():
    trials = _log(
        {
            ("s1", "wave"): [1, 1, 1, 1, 1, 1, 1, 1, 1, 0],  # 9/10
            ("s1", "shake"): [1, 0],
        }
    )  # 1/2
    rates = success_rates(trials, n_boot=100)
    overall = _overall(rates)
    assert overall["sr"] == pytest.approx((90 + 50) / 2)
    assert overall["sr_pooled"] == pytest.approx(100 * 10 / 12)
    lo, hi = wilson_interval(10, 12)
    assert overall["wilson_lo"] == pytest.approx(100 * lo)
    assert overall["wilson_hi"] == pytest.approx(100 * hi)
    # one subject: every bootstrap replicate is that subject, so the interval is the macro SR
    assert overall["boot_lo"] == pytest.approx(70.0) and overall["boot_hi"] == pytest.approx(70.0)


def test_rates_against_an_independent_groupby():
    rng = np.random.default_rng(5)
    rows = []
    for policy in ("a", "b"):
        for checkpoint in (1, 2, 10):
            for subject in ("s1", "s2", "s3", "s4"):
                for behaviour in ("wave", "pick", "still"):
                    for trial in range(int(rng.integers(3, 9))):
                        rows.append(
                            (
                                policy,
                                checkpoint,
                                subject,
                                trial,
                                behaviour,
                                bool(rng.random() < 0.6),
                            )
                        )
    trials = pd.DataFrame(rows, columns=list(COLUMNS))
    rates = success_rates(trials, n_boot=200)
    classes = rates[rates["behaviour"] != "overall"].set_index(
        ["policy", "checkpoint", "behaviour"]
    )
    ref = trials.groupby(["policy", "checkpoint", "behaviour"])["success"].agg(["sum", "count"])
    ref = ref.loc[classes.index]
    np.testing.assert_array_equal(classes["successes"], ref["sum"])
    np.testing.assert_allclose(classes["sr"], 100 * ref["sum"] / ref["count"])
    # subject_std: population std (ddof=0) of each subject's own rate
    per_subject = trials.groupby(["policy", "checkpoint", "behaviour", "subject"])["success"].mean()
    std = (100 * per_subject).groupby(level=[0, 1, 2]).std(ddof=0).loc[classes.index]
    np.testing.assert_allclose(classes["subject_std"], std)
    overall = rates[rates["behaviour"] == "overall"].set_index(["policy", "checkpoint"])
    macro = classes["sr"].groupby(level=[0, 1]).mean().loc[overall.index]
    np.testing.assert_allclose(overall["sr"], macro)
    subject_macro = (100 * per_subject).groupby(level=[0, 1, 3]).mean()
    np.testing.assert_allclose(
        overall["subject_std"], subject_macro.groupby(level=[0, 1]).std(ddof=0).loc[overall.index]
    )
    # groups sorted, checkpoints numerically; behaviours in vocabulary order, then overall
    assert list(dict.fromkeys(zip(rates["policy"], rates["checkpoint"]))) == [
        ("a", 1),
        ("a", 2),
        ("a", 10),
        ("b", 1),
        ("b", 2),
        ("b", 10),
    ]
    assert rates["behaviour"].tolist()[:4] == ["wave", "pick", "still", "overall"]
    # every interval contains its point estimate (Wilson: of the pooled rate)
    pooled = rates["sr_pooled"]
    assert ((rates["wilson_lo"] <= pooled) & (pooled <= rates["wilson_hi"])).all()
    assert ((rates["boot_lo"] <= rates["sr"]) & (rates["sr"] <= rates["boot_hi"])).all()


def test_classes_fix_the_macro_average():
    trials = _log({("s1", "wave"): [1, 1], ("s1", "walk"): [0, 0], ("s2", "shake"): [1, 0]})
    rates = success_rates(trials, n_boot=50, classes=["Handwave", "shake"]).set_index("behaviour")
    assert rates.index.tolist() == ["wave", "shake", "overall"]
    assert rates.loc["overall", "sr"] == pytest.approx(75.0)
    missing = success_rates(trials, n_boot=50, classes=["wave", "still"]).set_index("behaviour")
    assert missing.loc["still", "trials"] == 0 and math.isnan(missing.loc["still", "sr"])
    assert math.isnan(missing.loc["overall", "sr"])
    assert missing.loc["overall", "sr_pooled"] == pytest.approx(100.0)
    with pytest.raises(UnknownBehaviourError):
        success_rates(trials, classes=["jump"])


# --- the subject-clustered bootstrap --------------------------------------------------------


def test_bootstrap_resamples_subjects_not_trials():
    # Same 18/27 successes either way: in the clustered log subject s1 always fails and the
    # others always succeed; in the spread log every subject succeeds 6 times out of 9.
    clustered = _log({("s1", "wave"): [0] * 9, ("s2", "wave"): [1] * 9, ("s3", "wave"): [1] * 9})
    spread = _log({(s, "wave"): [1] * 6 + [0] * 3 for s in ("s1", "s2", "s3")})
    a = _overall(success_rates(clustered, n_boot=4000, seed=1))
    b = _overall(success_rates(spread, n_boot=4000, seed=1))
    assert a["sr"] == b["sr"] == pytest.approx(200 / 3)
    assert (a["wilson_lo"], a["wilson_hi"]) == (b["wilson_lo"], b["wilson_hi"])
    # s1 drawn 3 times (prob 1/27) gives 0 %, never drawn (8/27) gives 100 %: both beyond 2.5 %
    assert a["boot_lo"] == 0.0 and a["boot_hi"] == 100.0
    # identical subjects: every replicate is 6/9
    assert b["boot_lo"] == pytest.approx(200 / 3) and b["boot_hi"] == pytest.approx(200 / 3)
    assert a["subject_std"] == pytest.approx(np.std([0, 100, 100]))
    assert b["subject_std"] == 0.0


def test_bootstrap_replicates_follow_the_binomial_law_of_subject_draws():
    # 3 subjects, s1 always fails: the replicate SR is 100 (3 - K) / 3 with K ~ Binomial(3, 1/3)
    reps = subject_bootstrap([[0], [9], [9]], [[9], [9], [9]], n_boot=30000, seed=4)[:, 0]
    k = np.rint(3 - 3 * reps / 100).astype(int)
    observed = np.bincount(k, minlength=4) / len(k)
    expected = stats.binom.pmf(np.arange(4), 3, 1 / 3)
    np.testing.assert_allclose(observed, expected, atol=4 * np.sqrt(0.25 / len(k)))


def test_bootstrap_narrows_with_more_subjects():
    base = {"s1": [1, 1, 1, 0, 0], "s2": [1, 1, 1, 1, 0], "s3": [1, 0, 0, 0, 0]}
    widths = []
    for copies in (1, 4, 16):
        outcomes = {(f"{s}_{c}", "pick"): r for c in range(copies) for s, r in base.items()}
        row = _overall(success_rates(_log(outcomes), n_boot=2000, seed=0))
        assert row["sr"] == pytest.approx(100 * 8 / 15)
        assert row["boot_lo"] <= row["sr"] <= row["boot_hi"]
        widths.append(row["boot_hi"] - row["boot_lo"])
    assert widths[0] > widths[1] > widths[2] > 0
    # a cluster bootstrap interval shrinks like 1/sqrt(subjects): 4x subjects ~ half the width
    assert widths[1] / widths[2] == pytest.approx(2.0, rel=0.25)


def test_bootstrap_is_deterministic_and_per_group():
    trials = _table2_xbg()
    one = success_rates(trials, n_boot=500, seed=3)
    pd.testing.assert_frame_equal(one, success_rates(trials, n_boot=500, seed=3))
    other = success_rates(trials, n_boot=500, seed=4)
    assert not np.allclose(one["boot_lo"], other["boot_lo"]) or not np.allclose(
        one["boot_hi"], other["boot_hi"]
    )
    # adding another policy does not move this one's intervals
    more = pd.concat([trials, trials.assign(policy="rgb")], ignore_index=True)
    both = success_rates(more, n_boot=500, seed=3)
    pd.testing.assert_frame_equal(both[both["policy"] == "xbg"].reset_index(drop=True), one)


def test_success_rates_input_errors():
    trials = _table2_xbg()
    with pytest.raises(TrialLogError, match="lacks column.*subject"):
        success_rates(trials.drop(columns="subject"))
    with pytest.raises(TrialLogError, match="'maybe'"):
        success_rates(trials.assign(success="maybe"))
    with pytest.raises(ValueError, match="n_boot"):
        success_rates(trials, n_boot=0)
    text = trials.assign(success=np.where(trials["success"], "yes", "no"))
    pd.testing.assert_frame_equal(
        success_rates(text, n_boot=100), success_rates(trials, n_boot=100)
    )


def _frame(rows) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=list(COLUMNS))


def test_sr_replicates_point_is_the_overall_sr_of_success_rates():
    rng = np.random.default_rng(2)
    rows = [
        ("p", c, s, k, b, int(rng.random() < 0.3 + 0.1 * c))
        for c in range(1, 5)
        for s in ("a", "b", "c")
        for b in ("wave", "shake", "pick")
        for k in range(6 if b == "pick" else 4)  # behaviours with different trial counts
    ]
    trials = _frame(rows)
    r = sr_replicates(trials, n_boot=50)
    rates = success_rates(trials, n_boot=10)
    overall = rates[rates.behaviour == "overall"].set_index("checkpoint")["sr"]
    np.testing.assert_allclose(r.sr, overall.loc[list(r.checkpoints)].to_numpy())
    assert r.paired and r.replicates.shape == (50, 4)


def test_sr_replicates_resample_trials_as_well_as_subjects():
    # one subject: a subject bootstrap alone has no spread; resampling trials does
    rows = [("p", 1, "a", k, "wave", int(k < 5)) for k in range(10)]
    r = sr_replicates(_frame(rows), n_boot=2000, seed=0)
    lo, hi = np.percentile(r.replicates[:, 0], [2.5, 97.5])
    assert lo <= 25 and hi >= 75  # binomial(10, 0.5): about 20..80
    assert abs(r.replicates.mean() - 50) < 2


def test_sr_replicates_pair_the_same_trials_of_every_checkpoint():
    # checkpoints 1 and 2 have the same outcomes trial by trial: paired draws keep them equal
    outcomes = [1, 0, 1, 1, 0, 0, 1, 0]
    rows = [
        ("p", c, s, k, "wave", outcomes[k] if c < 3 else 1 - outcomes[k])
        for c in (1, 2, 3)
        for s in ("a", "b")
        for k in range(8)
    ]
    r = sr_replicates(_frame(rows), n_boot=300)
    assert r.paired
    np.testing.assert_array_equal(r.replicates[:, 0], r.replicates[:, 1])
    assert r.replicates[:, 2].std() > 0
    # a checkpoint with other trials is drawn on its own
    rows = [row for row in rows if not (row[1] == 2 and row[3] == 7)]
    r = sr_replicates(_frame(rows), n_boot=300)
    assert not r.paired and np.any(r.replicates[:, 0] != r.replicates[:, 1])


def test_sr_replicates_refuse_two_policies():
    rows = [("p", 1, "a", 1, "wave", 1), ("q", 1, "a", 1, "wave", 0)]
    with pytest.raises(TrialLogError, match="one policy, got 2"):
        sr_replicates(_frame(rows))
