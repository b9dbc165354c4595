"""The referee: the paper's success protocol, judged on an episode's geometry and physics alone.

Example:
    >>> ep = Episode.still("still", seconds=8.0)
    >>> v = judge(ep)
    >>> v.success, v.failed_rule
    (True, None)

Protocol (the paper's "Success rate protocol"): a trial succeeds if the robot reacts within 3 s
of the cue, performs the behaviour asked for and no other, and after the action returns to its
initial pose within 3 s; for payload reception it keeps the payload up for 5 s. Standstill
trials (no cue, a person nearby) fail if the robot starts any behaviour. The behaviours are
recognised from the task geometry (the paper's task table), never from NeME nor from the world's
labels: a wave raises a hand to the shoulder and oscillates it; a handshake brings a palm to the
human's hand and keeps it there; payload reception ends with the box held (``Episode.held``,
from MuJoCo); a walk advances toward the human; walk and still with payload keep the box held
while walking or standing.

Each rule is a pure function of the episode's arrays; :func:`judge` applies them in the
protocol's order (reaction, behaviour asked, no other behaviour, payload, return) and reports the
first that failed, when, and why. :func:`validate_referee` checks the referee before it is used,
on the synthetic world's own teleoperated responses and corrupted copies of them.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from neme.bench.episode import Episode
from neme.errors import NemeError
from neme.fields import check_fields, check_numbers

__all__ = [
    "RefereeConfig",
    "RefereeConfigError",
    "Verdict",
    "action_end",
    "handshake_detected",
    "judge",
    "judge_all",
    "onset_time",
    "payload_kept",
    "reaction_time",
    "rest_deviation",
    "returned_to_rest",
    "validate_referee",
    "verdicts_frame",
    "walk_advance",
    "wave_detected",
]

log = logging.getLogger(__name__)


class RefereeConfigError(NemeError, ValueError):
    """A referee configuration that cannot be used (the message names the field)."""


@dataclass(frozen=True)
class RefereeConfig:
    """Every threshold the referee uses, with where it comes from.

    Example:
        >>> RefereeConfig().reaction_s, RefereeConfig.from_dict({"return_s": 2.0}).return_s
        (3.0, 2.0)

    Protocol (the paper's success-rate protocol, verbatim numbers):
        reaction_s: the robot must react within this long after the cue (3 s).
        return_s: after the action it must be back in its initial pose within this long (3 s).
        settle_s: the robot's initial pose is its pose in the second before the cue; with no
            cue (standstill), in the second from ``settle_s`` (1.5 s), and nothing before it
            counts as starting a behaviour: a policy first brings the robot from the world's
            start pose to its own rest, before any cue can come (the bench cues from 2 s).
        payload_keep_s: payload reception keeps the payload up this long (5 s).

    Task geometry (the paper's task table, sized on the ergoCub's body):
        onset_m: a palm farther than this from its initial place (in the robot's body frame)
            means the robot has started to move (8 cm: beyond the operator's tremor and the
            head-following sway, well within any gesture).
        onset_speed_mps: a base faster than this is walking (5 cm/s).
        standstill_m: in a standstill trial, a palm farther than this from its initial place
            (20 cm: the smallest gesture's reach, half a forearm) or any behaviour a detector
            sees, or a walking base, is starting a behaviour.
        rest_m: back at the initial pose when both palms are within this of their initial
            place (10 cm) and the base is slower than ``onset_speed_mps``.
        rest_settle_s: and stay there this long (0.5 s), so that a swing through rest is not a
            return.
        raised_m: a palm is raised when its centre is no more than this below its shoulder's
            centre (10 cm: a hand's length; "above the shoulder", the palm centre lying below
            the fingers).
        wave_min_s: a wave keeps a hand raised at least this long (1 s).
        wave_amp_m: the palm's oscillation about its moving average (over ``wave_window_s``)
            must exceed this on each side (1 cm).
        wave_half_cycles: and swing from side to side at least this many times (3: a wave
            goes there and back at least once and a half).
        wave_window_s: the moving average that the oscillation is measured about (1 s).
        shake_reach_m: a palm within this of one of the human's hands (wrist keypoints) is at
            the human's hand (40 cm: the hand beyond the wrist plus the skeleton's error).
        shake_hold_s: a handshake keeps the palm at the hand at least this long (0.5 s: a grasp, not a
            brush past).
        walk_min_m: a walk advances toward the human at least this far (30 cm: about two
            steps); any behaviour that moves the base this far (in any direction) walks.
    """

    reaction_s: float = 3.0
    return_s: float = 3.0
    payload_keep_s: float = 5.0
    settle_s: float = 1.5
    standstill_m: float = 0.20
    onset_m: float = 0.08
    onset_speed_mps: float = 0.05
    rest_m: float = 0.10
    rest_settle_s: float = 0.5
    raised_m: float = 0.10
    wave_min_s: float = 1.0
    wave_amp_m: float = 0.01
    wave_half_cycles: int = 3
    wave_window_s: float = 1.0
    shake_reach_m: float = 0.40
    shake_hold_s: float = 0.5
    walk_min_m: float = 0.30

    def __post_init__(self) -> None:
        names = [f.name for f in dataclasses.fields(self)]
        check_numbers(self, names, RefereeConfigError, positive=False)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RefereeConfig:
        """A config from a dict (as saved beside results); unknown keys are refused."""
        check_fields(cls, d, RefereeConfigError)
        return cls(**dict(d))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass
class Verdict:
    """The referee's verdict on one episode.

    ``failed_rule`` is the first rule that failed (None on success), ``failed_at_s`` the
    episode time it failed at, ``reason`` a sentence naming both, ``checks`` each check's value.
    """

    behaviour: str
    subject: str
    trial: int
    success: bool
    failed_rule: str | None
    failed_at_s: float | None
    reason: str
    checks: dict[str, Any] = field(default_factory=dict)


# --- geometry helpers ----------------------------------------------------------------------


def _body(ep: Episode, points: np.ndarray) -> np.ndarray:
    """Points (T, K, 3) in the robot's moving body frame (x forward, y left, z up)."""
    c, s = np.cos(ep.base[:, 2])[:, None], np.sin(ep.base[:, 2])[:, None]
    d = points[..., :2] - ep.base[:, None, :2]
    return np.stack(
        [c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1], points[..., 2]], -1
    )


def _rest_frames(ep: Episode, config: RefereeConfig) -> np.ndarray:
    """The frames that define the initial pose: the second before the cue, or with no cue the
    second from ``settle_s`` (always at least one frame)."""
    if ep.cue_s is None:
        a = ep.t[0] + min(config.settle_s, max(0.0, ep.t[-1] - ep.t[0] - 1.0))
        b = a + 1.0
    else:
        a, b = ep.cue_s - 1.0, ep.cue_s
    m = (ep.t >= a) & (ep.t <= b)
    if not m.any():
        m[min(int(np.searchsorted(ep.t, b)), len(m) - 1)] = True
    return m


def _base_speed(ep: Episode) -> np.ndarray:
    return np.hypot(*np.gradient(ep.base[:, :2], ep.t, axis=0).T)


def _runs(mask: np.ndarray) -> np.ndarray:
    """(R, 2) start and stop (exclusive) frame of each run of True in ``mask``."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return np.stack([np.flatnonzero(d == 1), np.flatnonzero(d == -1)], axis=1)


def _longest(mask: np.ndarray, t: np.ndarray) -> tuple[float, int, int]:
    """Duration (s), first and last frame of ``mask``'s longest run (0, -1, -1 if none)."""
    r = _runs(mask)
    if len(r) == 0:
        return 0.0, -1, -1
    dt = float(np.median(np.diff(t)))
    k = int(np.argmax(r[:, 1] - r[:, 0]))
    return round(float((r[k, 1] - r[k, 0]) * dt), 6), int(r[k, 0]), int(r[k, 1] - 1)


def rest_deviation(ep: Episode, config: RefereeConfig = RefereeConfig()) -> np.ndarray:
    """How far each frame's palms are from their initial place (T,), in the body frame (m).

    Example:
        >>> float(rest_deviation(Episode.still(seconds=2.0)).max())
        0.0
    """
    palms = _body(ep, ep.palms)
    rest = np.median(palms[_rest_frames(ep, config)], axis=0)
    return np.linalg.norm(palms - rest, axis=-1).max(axis=1)


def onset_time(
    ep: Episode, config: RefereeConfig = RefereeConfig(), after_s: float = -np.inf
) -> float | None:
    """When the robot first moves after ``after_s``: a palm leaves its initial place by more than
    ``onset_m`` or the base goes faster than ``onset_speed_mps`` (None if it never does).

    Example:
        >>> onset_time(Episode.still(seconds=2.0)) is None
        True
    """
    moving = (rest_deviation(ep, config) > config.onset_m) | (
        _base_speed(ep) > config.onset_speed_mps
    )
    moving &= ep.t >= after_s
    return float(ep.t[np.argmax(moving)]) if moving.any() else None


def reaction_time(ep: Episode, config: RefereeConfig = RefereeConfig()) -> float | None:
    """Seconds from the cue to the robot's first motion after it (None: no cue, or no motion).

    Example:
        >>> import numpy as np
        >>> ep = Episode.still("wave", seconds=6.0); ep.cue_s = 1.0
        >>> ep.palms[25:, 1, 2] += 0.3                      # the right hand rises at 2.5 s
        >>> reaction_time(ep)
        1.5
    """
    if ep.cue_s is None:
        return None
    onset = onset_time(ep, config, after_s=ep.cue_s)
    return None if onset is None else round(onset - ep.cue_s, 6)


def _raised(ep: Episode, config: RefereeConfig) -> np.ndarray:
    return ep.palms[:, :, 2] >= ep.shoulders[:, :, 2] - config.raised_m


def _at_hand(ep: Episode, config: RefereeConfig) -> np.ndarray:
    """(T, 2): each palm is within ``shake_reach_m`` of a human hand, with no payload in play."""
    d = np.linalg.norm(ep.palms[:, :, None] - ep.human_hands[:, None], axis=-1).min(axis=2)
    free = ~(ep.held | ep.human_holds)
    return (d <= config.shake_reach_m) & free[:, None]


def _half_cycles(x: np.ndarray, t: np.ndarray, config: RefereeConfig) -> int:
    """Side-to-side swings of points (N, 3) about their moving average, beyond ``wave_amp_m``."""
    if len(x) < 3:
        return 0
    dt = float(np.median(np.diff(t)))
    w = max(1, int(round(config.wave_window_s / dt)))
    pad = np.pad(x, ((w // 2, w - 1 - w // 2), (0, 0)), mode="edge")
    kernel = np.ones(w) / w
    mean = np.stack([np.convolve(pad[:, k], kernel, mode="valid") for k in range(3)], axis=1)
    d = x - mean
    axis = np.linalg.svd(d - d.mean(axis=0), full_matrices=False)[2][0]
    u = d @ axis
    side = np.where(u > config.wave_amp_m, 1, np.where(u < -config.wave_amp_m, -1, 0))
    side = side[side != 0]
    return int(np.count_nonzero(np.diff(side)))


def wave_detected(ep: Episode, config: RefereeConfig = RefereeConfig()) -> dict[str, Any]:
    """A wave: a palm raised to its shoulder for at least ``wave_min_s``, swinging side to side
    at least ``wave_half_cycles`` times while raised, and not at the human's hand.

    Returns ``{"detected", "raised_s", "half_cycles", "side", "end_s"}`` (``end_s``: when the
    hand was last raised).

    Example:
        >>> import numpy as np
        >>> ep = Episode.still("wave", seconds=8.0)
        >>> ep.palms[20:60, 1] = ep.shoulders[20:60, 1] + [0.2, -0.1, 0.15]
        >>> ep.palms[20:60, 1, 1] += 0.06 * np.sin(2 * np.pi * 1.5 * ep.t[20:60])
        >>> r = wave_detected(ep); r["detected"], r["half_cycles"] >= 3, r["end_s"]
        (True, True, 5.9)
    """
    raised = _raised(ep, config) & ~_at_hand(ep, config)
    palms = _body(ep, ep.palms)
    best: dict[str, Any] = {"detected": False, "raised_s": 0.0, "half_cycles": 0, "side": None}
    best["end_s"] = None
    for k, name in enumerate(("left", "right")):
        dur, a, b = _longest(raised[:, k], ep.t)
        if b < 0:
            continue
        cycles = _half_cycles(palms[a : b + 1, k], ep.t[a : b + 1], config)
        detected = dur >= config.wave_min_s and cycles >= config.wave_half_cycles
        if (detected, dur) > (best["detected"], best["raised_s"]):
            best = {"detected": detected, "raised_s": dur, "half_cycles": cycles, "side": name}
            best["end_s"] = float(ep.t[np.flatnonzero(raised[:, k])[-1]])
    return best


def handshake_detected(ep: Episode, config: RefereeConfig = RefereeConfig()) -> dict[str, Any]:
    """A handshake: a palm within ``shake_reach_m`` of one of the human's hands, kept there for
    at least ``shake_hold_s``, with no payload in play (a hand-over is not a handshake).

    Returns ``{"detected", "contact_s", "side", "end_s"}`` (``end_s``: the contact's last frame).

    Example:
        >>> ep = Episode.still("shake", seconds=8.0)
        >>> ep.palms[20:50, 1] = ep.human_hands[20:50, 1] - [0.05, 0.0, 0.0]
        >>> r = handshake_detected(ep); r["detected"], r["contact_s"], r["end_s"]
        (True, 3.0, 4.9)
    """
    at = _at_hand(ep, config)
    best: dict[str, Any] = {"detected": False, "contact_s": 0.0, "side": None, "end_s": None}
    for k, name in enumerate(("left", "right")):
        dur, _a, _b = _longest(at[:, k], ep.t)
        if dur > best["contact_s"]:
            best = {"detected": dur >= config.shake_hold_s, "contact_s": dur, "side": name}
            best["end_s"] = float(ep.t[np.flatnonzero(at[:, k])[-1]])
    return best


def walk_advance(
    ep: Episode, config: RefereeConfig = RefereeConfig(), frames: np.ndarray | None = None
) -> dict[str, Any]:
    """How far the base advanced toward the human (m), over ``frames`` (default: all).

    The direction is from the base to the human's torso at the first frame considered.
    Returns ``{"advance_m", "moved_m", "detected", "end_s"}``: ``moved_m`` the base's largest
    distance from where it started, ``detected`` whether it moved at least ``walk_min_m``,
    ``end_s`` the last frame the base moved faster than ``onset_speed_mps``.

    Example:
        >>> import numpy as np
        >>> ep = Episode.still("walk", seconds=8.0)
        >>> ep.base[:, 0] = np.clip(0.25 * (ep.t - 2.0), 0.0, 1.0)   # 1 m at 0.25 m/s from 2 s
        >>> r = walk_advance(ep); round(r["advance_m"], 2), r["detected"], r["end_s"]
        (1.0, True, 6.0)
    """
    idx = np.flatnonzero(np.ones(ep.frames, bool) if frames is None else frames)
    out: dict[str, Any] = {"advance_m": 0.0, "moved_m": 0.0, "detected": False, "end_s": None}
    if len(idx) < 2:
        return out
    xy = ep.base[idx, :2]
    to = ep.human_torso[idx[0], :2] - xy[0]
    to = to / max(float(np.linalg.norm(to)), 1e-9)
    out["advance_m"] = float((xy[-1] - xy[0]) @ to)
    out["moved_m"] = float(np.linalg.norm(xy - xy[0], axis=1).max())
    out["detected"] = out["moved_m"] >= config.walk_min_m
    moving = np.zeros(ep.frames, bool)
    moving[idx] = _base_speed(ep)[idx] > config.onset_speed_mps
    if moving.any():
        out["end_s"] = float(ep.t[np.flatnonzero(moving)[-1]])
    return out


def payload_kept(
    ep: Episode, config: RefereeConfig = RefereeConfig(), until_s: float | None = None
) -> dict[str, Any]:
    """Whether the robot received the payload and kept it up.

    From the first frame the box is ``held`` it must stay held for ``payload_keep_s`` (and up
    to ``until_s`` if given, e.g. the end of a walk with the payload); a hold that ends with the
    human holding the box (the human took it back) ends legitimately, one that ends with the
    box falling fails, however long it lasted. Returns
    ``{"received_s", "held_s", "kept", "lost_s", "end_s"}``: ``lost_s`` when the box stopped
    being held without the human holding it, ``end_s`` the hold's last frame.

    Example:
        >>> import numpy as np
        >>> ep = Episode.still("pick", seconds=12.0)
        >>> ep.held[20:90] = True; ep.human_holds[:20] = True; ep.human_holds[90:] = True
        >>> r = payload_kept(ep); r["kept"], r["received_s"], r["held_s"]
        (True, 2.0, 7.0)
        >>> ep.human_holds[90:] = False; ep.held[40:] = False
        >>> r = payload_kept(ep); r["kept"], r["lost_s"]
        (False, 4.0)
    """
    out: dict[str, Any] = {"received_s": None, "held_s": 0.0, "kept": False, "lost_s": None}
    out["end_s"] = None
    runs = _runs(ep.held)
    if len(runs) == 0:
        return out
    a, b = int(runs[0, 0]), int(runs[0, 1])  # b: first frame not held (or T)
    dt = float(np.median(np.diff(ep.t)))
    out["received_s"] = float(ep.t[a])
    out["held_s"] = round(float((b - a) * dt), 6)
    out["end_s"] = float(ep.t[b - 1])
    need = (
        config.payload_keep_s if until_s is None else max(config.payload_keep_s, until_s - ep.t[a])
    )
    taken_back = b < ep.frames and bool(ep.human_holds[b])
    if b < ep.frames and not taken_back:
        out["lost_s"] = float(ep.t[b])
    long_enough = out["held_s"] >= need - 1e-9
    # a box that falls fails the trial whenever it falls: a reception ends with the human
    # taking the payload back (or with the trial's end), never with the payload on the floor
    out["kept"] = out["lost_s"] is None and (
        long_enough or (taken_back and (until_s is None or ep.t[b] >= until_s))
    )
    return out


def returned_to_rest(
    ep: Episode, config: RefereeConfig = RefereeConfig(), after_s: float = 0.0
) -> float | None:
    """Seconds from ``after_s`` (the action's end) until the robot is back in its initial pose:
    both palms within ``rest_m`` of their initial place and the base still, for
    ``rest_settle_s`` (or to the episode's end). None if it never is.

    Example:
        >>> ep = Episode.still("wave", seconds=8.0)
        >>> ep.palms[30:45, 1, 2] += 0.3                    # raised at 3 s, down at 4.5 s
        >>> returned_to_rest(ep, after_s=3.0)
        1.5
    """
    rest = (rest_deviation(ep, config) <= config.rest_m) & (
        _base_speed(ep) <= config.onset_speed_mps
    )
    dt = float(np.median(np.diff(ep.t)))
    need = max(1, int(round(config.rest_settle_s / dt)))
    for a, b in _runs(rest & (ep.t >= after_s - 1e-9)):
        if b - a >= need or b == ep.frames:
            return round(float(ep.t[a]) - after_s, 6) if ep.t[a] > after_s else 0.0
    return None


def action_end(behaviour: str, detections: Mapping[str, Mapping[str, Any]]) -> float | None:
    """When the action asked for ended, from its own evidence: a wave's hand last raised, a
    handshake's last contact, the last frame the payload was held, a walk's last moving frame.

    Example:
        >>> action_end("pick_walk", {"payload": {"end_s": 9.0}, "walk": {"end_s": 7.5}})
        9.0
    """
    keys = {
        "wave": ("wave",),
        "shake": ("shake",),
        "pick": ("payload",),
        "pick_still": ("payload",),
        "walk": ("walk",),
        "pick_walk": ("payload", "walk"),
    }.get(behaviour, ())
    ends = [detections[k].get("end_s") for k in keys]
    ends = [e for e in ends if e is not None]
    return max(ends) if ends else None


# --- the verdict ---------------------------------------------------------------------------

#: The behaviours each behaviour asked for implies (their detection is no "other" behaviour).
_IMPLIES = {
    "wave": {"wave"},
    "shake": {"shake"},
    "pick": {"pick"},
    "walk": {"walk"},
    "pick_walk": {"pick", "walk"},
    "pick_still": {"pick"},
    "still": set(),
}


def judge(episode: Episode, config: RefereeConfig = RefereeConfig()) -> Verdict:
    """The verdict on one episode, rules in the protocol's order.

    Example:
        >>> ep = Episode.still("still", seconds=6.0)
        >>> ep.base[30:, 0] = 0.5 * (ep.t[30:] - 3.0)      # starts walking at 3 s
        >>> v = judge(ep); v.success, v.failed_rule, v.failed_at_s
        (False, 'standstill', 3.0)
    """
    ep, cfg, b = episode, config, episode.behaviour
    checks: dict[str, Any] = {}

    def fail(rule: str, at: float | None, reason: str) -> Verdict:
        where = "" if at is None else f" at {at:.1f} s"
        return Verdict(
            ep.behaviour, ep.subject, ep.trial, False, rule, at, f"{rule}{where}: {reason}", checks
        )

    wave = wave_detected(ep, cfg)
    shake = handshake_detected(ep, cfg)
    pay = payload_kept(ep, cfg)
    walk = walk_advance(ep, cfg)
    detected = {
        "wave": wave["detected"],
        "shake": shake["detected"],
        "pick": pay["received_s"] is not None,
        "walk": walk["detected"],
    }
    checks.update(
        wave=wave["detected"],
        wave_half_cycles=wave["half_cycles"],
        shake=shake["detected"],
        shake_contact_s=shake["contact_s"],
        payload_received_s=pay["received_s"],
        payload_held_s=pay["held_s"],
        walk_advance_m=round(walk["advance_m"], 3),
        walk_moved_m=round(walk["moved_m"], 3),
    )

    # standstill trials: no cue; the robot must not start anything
    if ep.cue_s is None and b in ("still", "pick_still"):
        onset = onset_time(ep, cfg, after_s=ep.t[0] + cfg.settle_s)
        checks["onset_s"] = onset
        if b == "still":
            # a behaviour is one the detectors see, or a motion of a gesture's size; shifting
            # the arms by a few centimetres is not one
            after = ep.t >= ep.t[0] + cfg.settle_s
            big = after & (
                (rest_deviation(ep, cfg) > cfg.standstill_m)
                | (_base_speed(ep) > cfg.onset_speed_mps)
            )
            others = [k for k, v in detected.items() if v]
            checks["standstill_max_m"] = round(float(rest_deviation(ep, cfg)[after].max()), 3)
            if others or big.any():
                at = float(ep.t[np.argmax(big)]) if big.any() else onset
                what = f" ({', '.join(others)})" if others else ""
                return fail("standstill", at, f"the robot started a behaviour{what} with no cue")
            return Verdict(b, ep.subject, ep.trial, True, None, None, "stood still", checks)

    # 1. reaction within reaction_s of the cue
    if ep.cue_s is not None:
        rt = reaction_time(ep, cfg)
        checks["reaction_s"] = rt
        if rt is None or rt > cfg.reaction_s:
            at = ep.cue_s + cfg.reaction_s
            what = "no reaction" if rt is None else f"reacted after {rt:.1f} s"
            return fail(
                "reaction",
                at,
                f"{what}, more than {cfg.reaction_s:g} s after the cue at {ep.cue_s:.1f} s",
            )
        if b == "still":
            return fail(
                "standstill", ep.cue_s + rt, "the robot started a behaviour in a standstill trial"
            )

    # 2. the behaviour asked for
    if b == "wave" and not wave["detected"]:
        return fail(
            "wave",
            wave["end_s"],
            f"no wave (hand raised {wave['raised_s']:.1f} s, {wave['half_cycles']} swings)",
        )
    if b == "shake" and not shake["detected"]:
        return fail(
            "handshake",
            shake["end_s"],
            f"no handshake (palm at the human's hand {shake['contact_s']:.1f} s)",
        )
    if b in ("pick", "pick_walk", "pick_still") and pay["received_s"] is None:
        return fail("payload", None, "the payload was never held")
    if b == "walk" and (not walk["detected"] or walk["advance_m"] < cfg.walk_min_m):
        return fail(
            "walk",
            walk["end_s"],
            f"advanced {walk['advance_m']:.2f} m toward the human, less than {cfg.walk_min_m:g} m",
        )
    if b == "pick_walk":
        wh = walk_advance(ep, cfg, frames=ep.held)
        checks["walk_advance_held_m"] = round(wh["advance_m"], 3)
        if wh["advance_m"] < cfg.walk_min_m:
            return fail(
                "walk",
                wh["end_s"],
                f"advanced {wh['advance_m']:.2f} m toward the human with the payload, less than {cfg.walk_min_m:g} m",
            )

    # 3. the payload kept up (a fall is the failure, whatever the hands do next)
    if b in ("pick", "pick_walk", "pick_still"):
        until = walk["end_s"] if b == "pick_walk" else None
        kept = payload_kept(ep, cfg, until_s=until)
        checks["payload_kept"] = kept["kept"]
        if not kept["kept"]:
            at = kept["lost_s"] if kept["lost_s"] is not None else kept["end_s"]
            return fail(
                "payload",
                at,
                f"the payload was held {kept['held_s']:.1f} s, less than {cfg.payload_keep_s:g} s"
                if not until
                else f"the payload was held {kept['held_s']:.1f} s; it had to stay up "
                f"{cfg.payload_keep_s:g} s and to the walk's end at {until:.1f} s",
            )

    # 4. no other behaviour
    others = sorted(k for k, v in detected.items() if v and k not in _IMPLIES[b])
    if others:
        starts = {
            "wave": wave["end_s"],
            "shake": shake["end_s"],
            "pick": pay["received_s"],
            "walk": walk["end_s"],
        }
        return fail(
            "other_behaviour", starts[others[0]], f"the robot also performed {', '.join(others)}"
        )

    # 5. back to the initial pose within return_s of the action's end
    end = action_end(b, {"wave": wave, "shake": shake, "payload": pay, "walk": walk})
    checks["action_end_s"] = end
    if end is not None:
        back = returned_to_rest(ep, cfg, after_s=end)
        checks["return_s"] = back
        if back is None or back > cfg.return_s:
            what = "never returned" if back is None else f"returned after {back:.1f} s"
            return fail(
                "return",
                end + cfg.return_s,
                f"{what} to the initial pose, more than {cfg.return_s:g} s after the action ended at {end:.1f} s",
            )
    return Verdict(b, ep.subject, ep.trial, True, None, None, f"{b} performed as asked", checks)


def judge_all(
    episodes: Sequence[Episode], config: RefereeConfig = RefereeConfig()
) -> list[Verdict]:
    """Verdicts on many episodes (see :func:`verdicts_frame` for a table).

    Example:
        >>> [v.success for v in judge_all([Episode.still(seconds=3.0)] * 2)]
        [True, True]
    """
    verdicts = [judge(ep, config) for ep in episodes]
    log.info("refereed %d episodes: %d successes", len(verdicts), sum(v.success for v in verdicts))
    return verdicts


def verdicts_frame(verdicts: Sequence[Verdict]) -> pd.DataFrame:
    """One row per verdict: behaviour, subject, trial, success, failed_rule, failed_at_s, reason.

    Example:
        >>> verdicts_frame(judge_all([Episode.still(seconds=3.0)])).success.tolist()
        [True]
    """
    cols = ["behaviour", "subject", "trial", "success", "failed_rule", "failed_at_s", "reason"]
    return pd.DataFrame([{c: getattr(v, c) for c in cols} for v in verdicts], columns=cols)


def validate_referee(
    subjects: int = 3,
    trials: int = 10,
    *,
    behaviours: Sequence[str] = (
        "wave",
        "shake",
        "pick",
        "walk",
        "pick_walk",
        "pick_still",
        "still",
    ),
    seed: int = 0,
    difficulty: float = 0.0,
    config: RefereeConfig = RefereeConfig(),
) -> pd.DataFrame:
    """The referee's confusion table on the synthetic world's teleoperated responses.

    Rows: the episode's kind (correct, then each corruption of
    :data:`neme.bench.synthetic_episodes.CORRUPTIONS`); columns ``n``, ``pass``, ``fail``,
    ``pass_rate``, ``fail_rate``. A usable referee passes the correct ones and fails the others.
    ``difficulty`` is the synthetic world's (0: the clean responses; at 1 the world makes waves
    drift toward handshakes and holds low, on purpose, so some "correct" responses are no
    longer the behaviour asked for by the protocol's geometry).

    Example:
        >>> t = validate_referee(1, 1, behaviours=("wave",))
        >>> int(t.loc["correct", "pass"]), int(t.loc["delayed 4 s", "fail"])
        (1, 1)
    """
    from neme.bench.synthetic_episodes import CORRUPTIONS, synthetic_episodes
    from neme.synth import draw_subject

    people = [draw_subject(i + 1, seed=seed) for i in range(subjects)]
    pairs = synthetic_episodes(tuple(behaviours), people, trials, seed=seed, difficulty=difficulty)
    rows = [(kind, judge(ep, config).success) for kind, ep in pairs]
    df = pd.DataFrame(rows, columns=["kind", "success"])
    table = df.groupby("kind").success.agg(n="size", **{"pass": "sum"})
    table["fail"] = table["n"] - table["pass"]
    table["pass_rate"] = table["pass"] / table["n"]
    table["fail_rate"] = table["fail"] / table["n"]
    order = [k for k in CORRUPTIONS if k in table.index]
    return table.loc[order].astype({"n": int, "pass": int, "fail": int})
