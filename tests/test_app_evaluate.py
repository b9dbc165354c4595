"""The evaluation panels' data: comparisons, DTW chunks and alignments on a tiny data root."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from conftest import NOISE

from app.evaluate import EvaluationData, EvaluationDataError
from neme.behaviours import NAMES
from neme.classifier.predict import Predictor
from neme.evaluation.figures import MF1_CLASSES
from neme.evaluation.scoring import score_policy
from neme.io.rollouts import load_policy
from neme.workspace import Workspace


@pytest.fixture(scope="module")
def root(eval_root) -> Path:
    """The shared data root: 2 test recordings, a NeME checkpoint, ``oracle`` and ``noisy``."""
    return eval_root


@pytest.fixture(scope="module")
def data(root) -> EvaluationData:
    return EvaluationData(root)


@pytest.fixture(scope="module")
def recs(root):
    return {r.meta.id: r for r in Workspace(root).read_split("test")}


@pytest.fixture(scope="module")
def busy(recs) -> str:
    """The test recording with the most ground-truth segments (five)."""
    rid = max(recs, key=lambda r: len(recs[r].segments))
    assert len(recs[rid].segments) >= 4
    return rid


def test_listings_name_what_is_under_the_root(data, recs):
    assert data.policies() == ["noisy", "oracle"]
    assert data.checkpoints("noisy") == list(NOISE)
    assert data.nemes() == ["lstm_L32"] and data.default_neme == "lstm_L32"
    assert data.recordings() == sorted(recs)
    assert len(data.keypoints()) == 21 and "l_hand_palm" in data.keypoints()


def _bars(fig) -> list[list[float]]:
    return [list(np.asarray(t.y, dtype=float)) for t in fig.data]


def _expected(scores, ck) -> list[float]:
    return [np.nan if v is None else float(v) for v in scores.at(ck)["mF1"].reindex(MF1_CLASSES)]


def test_compare_two_policies_shows_their_scores(root, data, recs):
    out = data.compare("noisy", "epoch_02", "oracle", "replay")
    predictor = Predictor.from_checkpoint(root / "neme" / "lstm_L32")
    fresh = {
        n: score_policy(
            load_policy(root / "policies" / n),
            list(recs.values()),
            predictor,
            cache=False,
            progress=False,
        )
        for n in ("noisy", "oracle")
    }
    np.testing.assert_allclose(
        _bars(out["mf1_figure"]),
        [_expected(fresh["noisy"], "epoch_02"), _expected(fresh["oracle"], "replay")],
    )
    assert [t.name for t in out["mf1_figure"].data] == ["noisy epoch_02", "oracle replay"]
    assert out["scores_a"]["mF1"].equals(data.scores("noisy").at("epoch_02")["mF1"])
    assert list(out["table2"].index) == [("noisy", "epoch_02"), ("oracle", "replay")]
    assert out["table2"][("Average", "mF1")].tolist() == pytest.approx(list(out["summary"]["mF1"]))
    assert 'class="neme-table2"' in out["table2_html"] and "no trial log" in out["table2_html"]
    rid = out["recording_id"]
    assert rid == data.recordings()[0]
    rec = recs[rid]
    assert out["joints_a"].shape == (len(rec), 21)
    np.testing.assert_array_equal(out["joints_b"], rec.joints)  # the replay
    np.testing.assert_array_equal(
        out["joints_a"],
        load_policy(root / "policies" / "noisy").load_rollout("epoch_02", rid).joints,
    )
    assert (root / "policies" / "noisy" / "scores").is_dir()  # the cache is kept


def test_compare_two_checkpoints_of_one_policy(data):
    out = data.compare("noisy", "epoch_01", "noisy", "epoch_03", data.recordings()[1])
    scores = data.scores("noisy")
    np.testing.assert_allclose(
        _bars(out["mf1_figure"]), [_expected(scores, "epoch_01"), _expected(scores, "epoch_03")]
    )
    assert list(out["summary"]["checkpoint"]) == ["epoch_01", "epoch_03"]
    assert out["summary"]["dtw"].iloc[0] < out["summary"]["dtw"].iloc[1]  # less noise, less DTW
    assert [s.x0 for s in out["figure1_a"].layout.shapes] == [1.0, 3.0]  # both marked
    assert not np.array_equal(out["joints_a"], out["joints_b"])
    same = data.compare("noisy", "epoch_01", "noisy", "epoch_01")
    assert [t.name for t in same["mf1_figure"].data] == ["noisy epoch_01 (a)", "noisy epoch_01 (b)"]


def test_chunks_are_the_ground_truth_segments(data, recs, busy):
    rid = busy
    rec = recs[rid]
    oracle = data.chunks("oracle", "replay", rid)
    assert [(c["behaviour"], c["start_s"], c["end_s"]) for c in oracle] == [
        (s.behaviour, s.start_s, s.end_s) for s in rec.segments
    ]
    assert [c["index"] for c in oracle] == list(range(len(rec.segments)))
    assert oracle[0]["start_rel_s"] == pytest.approx(rec.segments[0].start_s - rec.timestamps[0])
    assert all(c["dtw"] == pytest.approx(0.0, abs=1e-9) for c in oracle)
    noisy = data.chunks("noisy", "epoch_03", rid)
    assert len(noisy) == len(rec.segments) and min(c["dtw"] for c in noisy) > 0


def test_alignment_of_a_replay_is_free_and_diagonal(data, busy):
    rid = busy
    chunk = data.chunks("oracle", "replay", rid)[2]
    al = data.alignment("oracle", "replay", rid, 2, "r_hand_palm")
    assert al.alignment.cost == pytest.approx(0.0, abs=1e-9)
    assert al.alignment.path == tuple((i, i) for i in range(chunk["frames"]))
    fig = data.alignment_figure("oracle", "replay", rid, 2, "r_hand_palm")
    assert list(zip(fig.data[1].y, fig.data[1].x)) == list(al.alignment.path)
    assert np.asarray(fig.data[0].z).shape == (chunk["frames"], chunk["frames"])
    assert "r_hand_palm<br><sub>DTW 0 cm" in fig.layout.title.text


def test_alignment_is_the_keypoint_value_of_the_chunk_dtw(data, busy):
    rid = busy
    k = data.keypoints().index("l_hand_palm")
    result = data.dtw("noisy", "epoch_03", rid)
    for i in (0, 3):
        al = data.alignment("noisy", "epoch_03", rid, i, k)
        assert al.keypoint == "l_hand_palm"
        assert al.alignment.normalised == pytest.approx(result.chunks[i].per_keypoint[k])
        assert al.alignment.accumulated.shape == (result.chunks[i].frames,) * 2


def test_probabilities_figure_is_neme_on_the_recording_or_a_rollout(root, data, recs):
    rid = data.recordings()[1]
    predictor = Predictor.from_checkpoint(root / "neme" / "lstm_L32")
    own = predictor.predict_recording(recs[rid]).probabilities
    fig = data.probabilities(rid, "lstm_L32")
    lines = [t for t in fig.data if t.type == "scattergl"]
    assert len(lines) == len(NAMES) and len(lines[0].y) == len(recs[rid])  # short: not decimated
    np.testing.assert_allclose(np.asarray(lines[1].y), own[:, 1])
    lanes = [t for t in fig.data if t.type == "scatter"]
    assert {t.name.split(": ")[0] for t in lanes} == {"ground truth"}
    assert len(lanes) == len({s.behaviour for s in recs[rid].segments})  # one trace per class
    more = data.probabilities(rid, lanes={"NeME": recs[rid].segments[:1]})
    assert list(more.layout.yaxis2.ticktext) == ["ground truth", "NeME"]
    rollout = data.predictions(rid, policy="noisy", checkpoint="epoch_03").probabilities
    assert not np.allclose(rollout, own)
    on_rollout = data.probabilities(rid, policy="noisy", checkpoint="epoch_03")
    np.testing.assert_allclose(np.asarray(on_rollout.data[1].y), rollout[:, 1])


@pytest.mark.parametrize(
    "call, known",
    [
        (lambda d: d.compare("act", "epoch_01", "noisy", "epoch_01"), "noisy, oracle"),
        (
            lambda d: d.compare("noisy", "epoch_09", "noisy", "epoch_01"),
            "epoch_01, epoch_02, epoch_03",
        ),
        (lambda d: d.chunks("oracle", "epoch_01", d.recordings()[0]), "replay"),
        (lambda d: d.chunks("oracle", "replay", "s99_session9"), None),
        (lambda d: d.alignment("oracle", "replay", d.recordings()[0], 0, "nose"), "l_hand_palm"),
        (lambda d: d.probabilities(d.recordings()[0], "transformer_L8"), "lstm_L32"),
    ],
)
def test_unknown_names_are_refused_with_the_known_ones(data, call, known):
    with pytest.raises(EvaluationDataError, match="unknown") as info:
        call(data)
    expected = known if known is not None else ", ".join(data.recordings())
    assert expected in str(info.value)


def test_a_chunk_index_out_of_range_says_how_many_there_are(data):
    rid = data.recordings()[0]
    n = len(data.chunks("oracle", "replay", rid))
    with pytest.raises(EvaluationDataError, match=re.escape(f"has {n} chunks (0..{n - 1})")):
        data.alignment("oracle", "replay", rid, n, 0)
