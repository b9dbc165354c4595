"""The human: 15 skeleton keypoints in the robot's root_link frame, from the same scenario.

Example:
    >>> from neme.synth.human_motion import KEYPOINTS, column_names
    >>> len(KEYPOINTS), column_names()[:3]
    (15, ['head.x', 'head.y', 'head.z'])

Frame: x forward from the robot, y to its left, z up, metres, origin at the robot's root link
(the ground is at ``z = -ROOT_HEIGHT_M``). The human faces the robot, stands 0.9-1.8 m in front,
wanders left and right when nothing happens (``still``), comes close (about 0.9 m) to shake hands
or hand over the payload, steps back beckoning to make the robot walk. Every cue starts
``delay`` seconds before the robot responds (the robot's reaction delay), so the skeleton is an
informative observation of what the robot is about to do; keypoint noise (pose-estimation
jitter plus a slowly drifting bias) and distractor gestures grow with difficulty.

A body is a pelvis position and a facing direction; each arm is two directions (upper arm and
forearm), each given by an elevation from hanging down and an azimuth from forward towards the
arm's own side; legs swing in the direction the human walks in the world (their velocity in
the robot frame plus the robot's own forward speed).
"""

from __future__ import annotations

import numpy as np

from neme.synth.config import SynthConfig
from neme.synth.robot_motion import EventMotion
from neme.synth.subjects import Subject
from neme.synth.trajectory import Keyframes, Oscillation, smooth_noise

KEYPOINTS: tuple[str, ...] = (
    "head",
    "neck",
    "l_shoulder",
    "r_shoulder",
    "l_elbow",
    "r_elbow",
    "l_wrist",
    "r_wrist",
    "l_hip",
    "r_hip",
    "l_knee",
    "r_knee",
    "l_ankle",
    "r_ankle",
    "pelvis",
)
#: The skeleton's bones, as pairs of :data:`KEYPOINTS` (what a 3D view draws).
BONES: tuple[tuple[str, str], ...] = (
    ("head", "neck"),
    ("neck", "l_shoulder"),
    ("neck", "r_shoulder"),
    ("l_shoulder", "l_elbow"),
    ("l_elbow", "l_wrist"),
    ("r_shoulder", "r_elbow"),
    ("r_elbow", "r_wrist"),
    ("neck", "pelvis"),
    ("pelvis", "l_hip"),
    ("pelvis", "r_hip"),
    ("l_hip", "l_knee"),
    ("l_knee", "l_ankle"),
    ("r_hip", "r_knee"),
    ("r_knee", "r_ankle"),
)
ROOT_HEIGHT_M = 0.78
ROBOT_HEAD_Z_M = 0.55

# arm angles: [l_upper_el, l_upper_az, l_fore_el, l_fore_az, r_upper_el, ...]
_REST = np.array([0.12, 0.3, 0.25, 0.3] * 2)
_WAVE = np.array([2.0, 1.3, 2.9, 1.0] * 2)
_CARRY = np.array([0.35, 0.05, 1.5, -0.25] * 2)
_OFFER = np.array([0.9, 0.0, 1.6, -0.2] * 2)
_BECKON = np.array([0.6, 0.2, 1.9, 0.1] * 2)
_HAND = np.array([0.75, 0.05, 1.45, 0.0])
_SCRATCH = np.array([2.2, 0.6, 3.0, -0.6])
_POINT = np.array([1.4, 0.2, 1.5, 0.2])
_HIPS = np.array([0.35, 1.2, 1.4, -1.5] * 2)


def column_names() -> list[str]:
    """``<keypoint>.x/.y/.z`` for the 15 keypoints (45 columns)."""
    return [f"{k}.{a}" for k in KEYPOINTS for a in "xyz"]


def _arm(pose: np.ndarray, side: str, values: np.ndarray) -> np.ndarray:
    out = pose.copy()
    o = 0 if side == "l" else 4
    out[o : o + 4] = values
    return out


def _scaled(target: np.ndarray, s: Subject) -> np.ndarray:
    return _REST + (target - _REST) * s.gesture_scale


class _Plan:
    def __init__(self, s: Subject, rng: np.random.Generator, x0: float) -> None:
        self.pos = Keyframes(np.array([x0, 0.0]), -10.0)
        self.arms = Keyframes(_REST, -10.0)
        self.osc: list[Oscillation] = []
        self.s = s
        self.rng = rng

    def goto(self, t: float, xy: tuple[float, float], speed: float = 0.7) -> float:
        d = float(np.hypot(*(np.asarray(xy) - self.pos.pose)))
        dur = max(0.8, 1.875 * d / speed)
        return self.pos.move(t, dur, np.asarray(xy, float))

    def gesture(self, t: float, pose: np.ndarray, dur: float = 0.6) -> float:
        return self.arms.move(t, dur * self.s.timing, pose)


def _wander(p: _Plan, t_from: float, t_until: float, cfg: SynthConfig) -> None:
    s, rng = p.s, p.rng
    t = max(t_from, p.pos.end)
    while True:
        target = (
            float(np.clip(s.distance_m + rng.uniform(-0.3, 0.4), 0.95, 1.8)),
            float(rng.uniform(-1, 1) * s.lateral_range_m),
        )
        d = float(np.hypot(*(np.asarray(target) - p.pos.pose)))
        dur = max(1.2, 1.875 * d / rng.uniform(0.5, 0.9))
        if t + dur > t_until:
            break
        p.pos.move(t, dur, np.asarray(target))
        t = p.pos.end + rng.uniform(1.0, 5.0)
    # distractor gestures (confusable with cues), more with difficulty
    t = max(t_from, p.arms.end) + 0.5
    rate = 0.02 + 0.08 * cfg.difficulty  # per second of still
    while t < t_until - 3.0:
        t += rng.exponential(1.0 / rate)
        if t > t_until - 3.0:
            break
        side = "r" if rng.random() < 0.6 else "l"
        which = rng.integers(3)
        pose = {0: _arm(_REST, side, _SCRATCH), 1: _arm(_REST, side, _POINT), 2: _HIPS}[int(which)]
        pose = _REST + (pose - _REST) * rng.uniform(0.4, 1.0)
        t1 = p.gesture(t, pose, 0.8)
        t = p.gesture(t1 + rng.uniform(0.5, 2.0), _REST, 0.8) + 0.5


def _event(p: _Plan, ev: EventMotion, T0: float, cfg: SynthConfig) -> None:
    s, rng = p.s, p.rng
    ph = {k: v + T0 for k, v in ev.phases.items()}
    cue = ph["cue"]
    x_near = 0.82 + 0.1 * (s.height_m - 1.74) / 0.1 * 0.1 + rng.uniform(0.0, 0.12)
    kind = ev.kind
    if kind == "aborted":
        kind_as = str(ev.params["as"])
        frac = float(ev.params["fraction"]) + 0.25
        if kind_as == "shake":
            p.goto(cue - 2.5, (x_near + 0.1, 0.0))
            pose = _arm(_REST, s.handedness, _HAND)
        elif kind_as == "pick":
            p.goto(cue - 2.5, (x_near + 0.1, 0.0))
            pose = _OFFER
        else:
            pose = _WAVE
        t = p.gesture(cue, _REST + frac * (_scaled(pose, s) - _REST), 0.6)
        p.gesture(t + rng.uniform(0.2, 0.6), _REST, 0.7)
        return
    if kind == "wave":
        t_up = p.gesture(cue, _scaled(_WAVE, s), 0.6)
        t_end = ph["waved"] - rng.uniform(0.0, 0.6)
        f = s.human_wave_freq_hz * rng.uniform(0.9, 1.1)
        p.osc.append(
            Oscillation(
                t_up - 0.1,
                t_end,
                0.3,
                f,
                np.array([0.5, 0.15, 0.5, 0.15]) * s.gesture_scale,
                np.array([0.0, 0.8, np.pi, np.pi + 0.8]),
                (3, 2, 7, 6),
            )
        )
        p.gesture(t_end, _REST, 0.7)
        return
    if kind == "shake":
        y = (-0.18 if ev.side == "r" else 0.18) + rng.normal(0, 0.05)
        p.goto(cue - 2.5, (x_near, y))
        hand = _arm(_REST, s.handedness, _REST[:4] + (_HAND - _REST[:4]) * s.gesture_scale)
        p.gesture(cue, hand, 0.7)
        f = float(ev.params["freq"])
        cols = (2, 0) if s.handedness == "l" else (6, 4)
        p.osc.append(
            Oscillation(
                ph["contact"],
                ph["shaken"],
                0.3,
                f,
                np.array([0.15, 0.08]),
                np.array([0.0, np.pi]),
                cols,
            )
        )
        p.gesture(ph["shaken"] + 0.2, _REST, 0.8)
        return
    if kind in ("pick", "pick_chain"):
        p.goto(cue - 2.5, (x_near, rng.normal(0, 0.08)))
        p.gesture(cue - 2.0, _scaled(_CARRY, s), 0.6)
        p.gesture(cue, _scaled(_OFFER, s), 0.6)
        p.gesture(ph["handover"] + 0.3, _REST, 0.7)
        if kind == "pick_chain":
            _beckon(p, ph["walk"] - ev.cue.delay_s, ph["walk"] + 1.0, ph["walked"], cfg)
            p.goto(ph["still"] + rng.uniform(0.5, 1.5), (x_near, rng.normal(0, 0.08)), 0.5)
        p.gesture(ph["takeback"] - 0.7, _scaled(_OFFER, s), 0.6)
        p.gesture(ph["takeback"] + 0.2, _scaled(_CARRY, s), 0.5)
        p.gesture(ph["returned"] + rng.uniform(0.5, 2.0), _REST, 0.6)
        return
    if kind == "walk":
        _beckon(p, cue, ph["cruise"], ph["stopped"], cfg)
        return
    raise ValueError(f"unknown event kind {kind!r}")


def _beckon(p: _Plan, cue: float, cruise: float, stopped: float, cfg: SynthConfig) -> None:
    s, rng = p.s, p.rng
    x, y = p.pos.pose if p.pos.end <= cue else p.pos.poses[-1]
    back = float(np.clip(x + rng.uniform(0.35, 0.6), 1.0, 2.0))
    p.pos.move(cue, 1.6, np.array([back, y + rng.normal(0, 0.15)]))
    t_up = p.gesture(cue, _scaled(_BECKON, s), 0.5)
    t_end = max(cruise, t_up + 1.0) + rng.uniform(0.0, 1.0)
    f = rng.uniform(0.9, 1.4)
    p.osc.append(
        Oscillation(
            t_up,
            t_end,
            0.3,
            f,
            np.array([0.45, 0.45]) * s.gesture_scale,
            np.array([0.0, 0.3]),
            (2, 6),
        )
    )
    p.gesture(t_end, _REST, 0.6)
    # keeps walking backwards while the robot follows; the robot closes in as it stops
    p.pos.move(
        p.pos.end + 0.5,
        max(1.0, stopped - p.pos.end - 0.5),
        np.array([back + rng.normal(0, 0.05), float(np.clip(y + rng.normal(0, 0.3), -1, 1))]),
    )
    p.pos.move(stopped - 1.2, 1.6, np.array([max(0.95, back - 0.25), p.pos.pose[1]]))


def human_motion(
    t: np.ndarray,
    events: list[tuple[float, EventMotion]],
    subject: Subject,
    rng: np.random.Generator,
    config: SynthConfig,
    robot_forward: np.ndarray,
    rate_hz: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Skeleton keypoints (T, 45), with noise, and the true head position (T, 3).

    ``events`` are ``(onset_s, event)`` pairs in session time; ``robot_forward`` the robot's
    forward walking command (T,), which makes the human walk in the world while it follows.
    """
    s = subject
    p = _Plan(s, rng, s.distance_m)
    cursor = 0.0
    for T0, ev in events:
        lead_start = T0 + ev.phases["cue"] - 3.0
        _wander(p, cursor, lead_start, config)
        _event(p, ev, T0, config)
        cursor = T0 + ev.duration
    _wander(p, cursor, float(t[-1]) + 10.0, config)

    xy = p.pos.evaluate(t)
    arms = p.arms.evaluate(t)
    for o in p.osc:
        o.add_to(arms, t)
    n = len(t)
    sway = s.idle_sway
    xy = xy + smooth_noise(rng, n, 2, 0.03 * sway, 1.5, rate_hz)
    arms = arms + smooth_noise(rng, n, 8, 0.05 * sway, 0.6, rate_hz)

    H = s.height_m
    vel = np.gradient(xy, axis=0) * rate_hz
    world_v = vel + np.stack([robot_forward, np.zeros(n)], axis=1)
    speed = np.hypot(world_v[:, 0], world_v[:, 1])
    facing = np.arctan2(-xy[:, 1], -xy[:, 0]) + smooth_noise(rng, n, 1, 0.12, 1.0, rate_hz)[:, 0]
    f = np.stack([np.cos(facing), np.sin(facing), np.zeros(n)], axis=1)
    left = np.stack([-np.sin(facing), np.cos(facing), np.zeros(n)], axis=1)
    up = np.array([0.0, 0.0, 1.0])
    move_dir = np.where(
        speed[:, None] > 0.05,
        np.concatenate([world_v / np.maximum(speed, 1e-6)[:, None], np.zeros((n, 1))], 1),
        f,
    )
    gait_amp = np.clip(0.45 * speed, 0.0, 0.4)
    phase = 2 * np.pi * np.cumsum(0.5 + 0.6 * np.clip(speed, 0, 1.5)) / rate_hz
    bob = -0.015 * (gait_amp / 0.4) * (1 + np.cos(2 * phase)) / 2
    ground = -ROOT_HEIGHT_M
    pelvis = np.concatenate([xy, np.full((n, 1), ground + 0.53 * H)], axis=1)
    pelvis[:, 2] += bob
    lean = smooth_noise(rng, n, 1, 0.02 * sway, 2.0, rate_hz)[:, 0]
    chest = pelvis + up * 0.29 * H + f * lean[:, None]
    neck = pelvis + up * 0.31 * H + f * lean[:, None]
    head = pelvis + up * 0.40 * H + f * (1.3 * lean[:, None])

    def direction(el, az, out):
        return (
            np.sin(el)[:, None] * (np.cos(az)[:, None] * f + np.sin(az)[:, None] * out)
            - np.cos(el)[:, None] * up
        )

    pts = {"head": head, "neck": neck, "pelvis": pelvis}
    for side, o, sign in (("l", 0, 1.0), ("r", 4, -1.0)):
        out = left * sign
        sh = chest + out * 0.13 * H
        el = sh + 0.17 * H * direction(arms[:, o], arms[:, o + 1], out)
        wr = el + 0.155 * H * direction(arms[:, o + 2], arms[:, o + 3], out)
        hip = pelvis + out * 0.09 * H
        p_leg = phase + (0.0 if side == "l" else np.pi)
        thigh = gait_amp * np.sin(p_leg)
        shin = thigh - 1.5 * gait_amp * ((1 + np.sin(p_leg + 0.6)) / 2) ** 2
        knee = hip + 0.245 * H * (np.sin(thigh)[:, None] * move_dir - np.cos(thigh)[:, None] * up)
        ankle = knee + 0.25 * H * (np.sin(shin)[:, None] * move_dir - np.cos(shin)[:, None] * up)
        pts.update(
            {
                f"{side}_shoulder": sh,
                f"{side}_elbow": el,
                f"{side}_wrist": wr,
                f"{side}_hip": hip,
                f"{side}_knee": knee,
                f"{side}_ankle": ankle,
            }
        )
    skel = np.concatenate([pts[k] for k in KEYPOINTS], axis=1)
    true_head = head.copy()
    jitter = config.scaled(0.006, 0.035)
    bias = config.scaled(0.005, 0.03)
    skel = (
        skel
        + jitter * rng.standard_normal(skel.shape)
        + smooth_noise(rng, n, skel.shape[1], bias, 1.0, rate_hz)
    )
    return skel, true_head
