"""The app's bench replays without a browser: the trial table, the referee's lane, refusals."""

from __future__ import annotations

import pytest

from app.bench import BenchReplayError, BenchReplays, referee_lane
from neme.bench import Episode, judge


def test_a_data_root_without_bench_logs_says_how_to_make_them(tmp_path):
    (tmp_path / "policies" / "xbg").mkdir(parents=True)
    replays = BenchReplays(tmp_path)
    assert replays.policies() == []
    assert f"neme bench --data {tmp_path} --policy xbg" in replays.how_to()
    with pytest.raises(BenchReplayError, match="no bench trial log"):
        replays.trials("xbg")


def test_the_referee_lane_marks_the_failure_with_its_rule_time_and_reason():
    ep = Episode.still("still", seconds=6.0)
    ep.base[30:, 0] = 0.5 * (ep.t[30:] - 3.0)  # walks off at 3 s with no cue
    v = judge(ep)
    lane = referee_lane(ep, v)
    assert lane["success"] is False and v.reason in lane["title"]
    (fail,) = [e for e in lane["items"] if e["kind"] == "failure"]
    assert (fail["t_s"], fail["name"], fail["detail"]) == (3.0, "failed: standstill", v.reason)
