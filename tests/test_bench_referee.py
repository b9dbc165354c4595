"""The referee: each rule on hand-built episodes, and its confusion table on synthetic ones."""

from __future__ import annotations

import numpy as np
import pytest

from neme.bench.episode import Episode
from neme.bench.referee import (
    RefereeConfig,
    RefereeConfigError,
    handshake_detected,
    judge,
    judge_all,
    payload_kept,
    reaction_time,
    returned_to_rest,
    validate_referee,
    verdicts_frame,
    walk_advance,
    wave_detected,
)
from neme.errors import NemeError


def _wave(cue_s: float = 1.0, start: int = 20, stop: int = 60, seconds: float = 10.0) -> Episode:
    ep = Episode.still("wave", seconds=seconds)
    ep.cue_s = cue_s
    ep.palms[start:stop, 1] = ep.shoulders[start:stop, 1] + [0.2, -0.1, 0.15]
    ep.palms[start:stop, 1, 1] += 0.06 * np.sin(2 * np.pi * 1.5 * ep.t[start:stop])
    return ep


def test_a_config_refuses_unknown_and_negative_fields():
    assert RefereeConfig.from_dict({"reaction_s": 2.0}).reaction_s == 2.0
    with pytest.raises(RefereeConfigError, match="valid fields"):
        RefereeConfig.from_dict({"reaction": 2.0})
    with pytest.raises(NemeError, match="return_s"):
        RefereeConfig(return_s=-1.0)


def test_a_wave_in_time_that_comes_back_succeeds():
    v = judge(_wave())
    assert v.success, v.reason
    assert v.checks["reaction_s"] == 1.0 and v.checks["wave"]


def test_a_reaction_later_than_3_s_fails_the_reaction_rule_at_its_deadline():
    ep = _wave(start=45, stop=85)
    assert reaction_time(ep) == 3.5
    v = judge(ep)
    assert (v.success, v.failed_rule, v.failed_at_s) == (False, "reaction", 4.0)
    assert "reaction at 4.0 s" in v.reason


def test_a_hand_raised_without_swinging_is_no_wave():
    ep = Episode.still("wave", seconds=10.0)
    ep.cue_s = 1.0
    ep.palms[20:60, 1] = ep.shoulders[20:60, 1] + [0.2, -0.1, 0.15]
    assert not wave_detected(ep)["detected"]
    v = judge(ep)
    assert v.failed_rule == "wave" and v.reason.startswith("wave at 5.9 s")


def test_a_hand_left_up_fails_the_return_rule():
    ep = _wave(stop=100)
    assert returned_to_rest(ep, after_s=9.9) is None
    v = judge(ep)
    assert v.failed_rule == "return" and "never returned" in v.reason


def test_a_handshake_needs_the_palm_at_the_humans_hand():
    ep = Episode.still("shake", seconds=10.0)
    ep.cue_s = 1.0
    assert not handshake_detected(ep)["detected"]
    assert judge(ep).failed_rule == "reaction"
    ep.palms[20:50, 1] = ep.human_hands[20:50, 1] - [0.05, 0.0, 0.0]
    assert handshake_detected(ep)["detected"]
    v = judge(ep)
    assert v.success, v.reason


def test_waving_under_a_handshake_cue_fails():
    ep = _wave()
    ep.behaviour = "shake"
    v = judge(ep)
    assert v.failed_rule == "handshake"


def test_a_walk_must_advance_toward_the_human():
    ep = Episode.still("walk", seconds=10.0)
    ep.cue_s = 1.0
    ep.base[:, 0] = np.clip(0.25 * (ep.t - 1.5), 0.0, 0.5)
    ep.palms[..., 0] += ep.base[:, None, 0]  # the hands go with the body
    assert walk_advance(ep)["advance_m"] == pytest.approx(0.5)
    assert judge(ep).success
    ep.palms[..., 0] -= 2 * ep.base[:, None, 0]
    ep.base[:, 0] *= -1  # away from the human
    v = judge(ep)
    assert v.failed_rule == "walk" and "toward the human" in v.reason


def _pick(seconds: float = 14.0) -> Episode:
    ep = Episode.still("pick", seconds=seconds)
    ep.cue_s = 1.0
    ep.palms[15:95] += [0.25, 0.0, 0.1]
    ep.held[20:90] = True
    ep.human_holds[:20] = True
    ep.human_holds[90:] = True
    return ep


def test_a_payload_held_until_the_human_takes_it_succeeds():
    v = judge(_pick())
    assert v.success, v.reason
    assert payload_kept(_pick())["held_s"] == 7.0


def test_a_payload_released_fails_the_payload_rule_when_it_falls():
    ep = _pick()
    ep.held[30:] = False
    ep.human_holds[30:] = False
    v = judge(ep)
    assert (v.failed_rule, v.failed_at_s) == ("payload", 3.0)
    assert "payload at 3.0 s" in v.reason


def test_a_pick_walk_must_walk_with_the_payload():
    ep = _pick(20.0)
    ep.behaviour = "pick_walk"
    assert judge(ep).failed_rule == "walk"
    ep.base[:, 0] = np.clip(0.25 * (ep.t - 3.0), 0.0, 1.0)
    ep.palms[..., 0] += ep.base[:, None, 0]
    v = judge(ep)
    assert v.success, v.reason


def test_standstill_passes_when_the_robot_stays_still():
    assert judge(Episode.still("still", seconds=10.0)).success


def test_standstill_allows_settling_and_a_small_shift_of_posture_but_not_a_gesture():
    ep = Episode.still("still", seconds=10.0)
    ep.palms[:15, :, 2] -= 0.3  # settling from the start pose (1.5 s)
    ep.palms[60:, 0, 0] += 0.10  # the arms shift by 10 cm later on
    v = judge(ep)
    assert v.success, v.reason
    assert v.checks["standstill_max_m"] == pytest.approx(0.10)


@pytest.mark.parametrize("what", ["wave", "walk", "arm"])
def test_standstill_fails_when_the_robot_starts_a_behaviour(what):
    ep = _wave(start=30, stop=60) if what == "wave" else Episode.still("still", seconds=10.0)
    ep.behaviour, ep.cue_s = "still", None
    if what == "walk":
        ep.base[30:, 0] = 0.3 * (ep.t[30:] - 3.0)
    if what == "arm":
        ep.palms[30:50, 0, 0] += 0.25  # a gesture's reach
    v = judge(ep)
    assert (v.success, v.failed_rule) == (False, "standstill")
    assert v.failed_at_s == pytest.approx(3.0, abs=0.15)
    assert "standstill at" in v.reason


def test_judge_all_gives_a_table():
    df = verdicts_frame(judge_all([_wave(), _pick()]))
    assert df.success.tolist() == [True, True] and list(df.columns)[:4] == [
        "behaviour",
        "subject",
        "trial",
        "success",
    ]


def test_the_referee_passes_correct_episodes_and_fails_every_corruption():
    table = validate_referee(subjects=3, trials=10)
    assert table.loc["correct", "pass_rate"] >= 0.95, table
    for kind in ("delayed 4 s", "wrong behaviour", "no return", "payload released"):
        assert table.loc[kind, "fail_rate"] >= 0.95, table


def test_a_payload_that_falls_fails_however_long_it_was_held():
    ep = _pick()
    ep.held[20:100] = True  # 8 s on the hands (past the 5 s), then on the floor
    ep.human_holds[90:] = False
    v = judge(ep)
    assert (v.success, v.failed_rule, v.failed_at_s) == (False, "payload", 10.0)
    kept = payload_kept(ep)
    assert not kept["kept"] and kept["lost_s"] == 10.0 and kept["held_s"] == 8.0
    ep.human_holds[100:] = True  # the human took it back instead
    assert payload_kept(ep)["kept"]


def test_in_the_closed_loop_replay_succeeds_and_rest_fails_except_standstill():
    from neme.bench import BenchWorld, ReplayPolicy, RestPolicy, judge_all, make_trials
    from neme.synth import draw_subject

    trials = make_trials([draw_subject(6, seed=0)], ["wave", "pick", "walk", "still"], 1, seed=1)
    replay = judge_all(BenchWorld(trials).run(ReplayPolicy()))
    rest = judge_all(BenchWorld(trials).run(RestPolicy()))
    assert [v.success for v in replay] == [True, True, True, True], [v.reason for v in replay]
    assert [v.success for v in rest] == [False, False, False, True]
    assert [v.failed_rule for v in rest[:3]] == ["reaction"] * 3
