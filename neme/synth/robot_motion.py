"""The robot's response to a cue, as a teleoperated ergoCub would perform it.

Example:
    >>> import numpy as np
    >>> from neme.synth import SynthConfig, draw_subject
    >>> from neme.synth.scenario import Cue
    >>> from neme.synth.robot_motion import realise_event, rest_pose
    >>> s = draw_subject(1, seed=0)
    >>> ev = realise_event(Cue("wave", 0.8, 1), s, rest_pose(s, np.random.default_rng(0)), SynthConfig())
    >>> ev.labels[0][0], 4.0 <= ev.duration <= 10.0
    ('wave', True)

Each event is realised in its own time (t = 0 when the robot starts to respond, i.e. the cue
plus the reaction delay) as key poses of the 21 upper-body joints (minimum-jerk moves),
oscillations with smooth envelopes (waving, shaking), walking plans (the command profile and
the gait) and payload plans (mass held over time). Every move is sized by
:func:`~neme.synth.trajectory.min_jerk_duration` and every oscillation capped by
:func:`~neme.synth.trajectory.capped_amplitude`, so the bounds of :mod:`neme.synth.config` hold.
The event starts and ends at the session's rest pose; its labels tile ``[0, duration)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from neme.recording import JOINT_NAMES, LEG_JOINT_NAMES
from neme.synth.config import SynthConfig
from neme.synth.scenario import Cue
from neme.synth.subjects import Subject
from neme.synth.trajectory import (
    Keyframes,
    Oscillation,
    capped_amplitude,
    envelope,
    min_jerk_duration,
)

J = {n: i for i, n in enumerate(JOINT_NAMES)}
LEG = {n: i for i, n in enumerate(LEG_JOINT_NAMES)}

# design budgets, leaving head-room under MAX_JOINT_VELOCITY / MAX_JOINT_ACCELERATION for the
# head tracking, tremor and overlapping ramps
_V_MOVE = 1.2
_A_MOVE = 9.0
_V_OSC = 1.3
_A_OSC = 11.0


def _col(side: str, joint: str) -> int:
    return J[f"{side}_{joint}"]


def set_arm(pose: np.ndarray, side: str, **values: float) -> np.ndarray:
    """A copy of ``pose`` with some joints of one arm set (``shoulder_pitch=-0.8, ...``)."""
    out = pose.copy()
    for k, v in values.items():
        out[_col(side, k)] = v
    return out


def rest_pose(subject: Subject, rng: np.random.Generator, difficulty: float = 1.0) -> np.ndarray:
    """The operator's rest pose for a session (21 joints; neck zero, it is added later).

    The operator's own posture in the suit (``subject.rest_arm``: arms hanging .. forearms
    forward) plus a per-session deviation that grows with ``difficulty`` (how the suit was
    calibrated that day).
    """
    ra = subject.rest_arm
    k = 0.6 + 1.2 * min(difficulty, 1.2)
    q = np.zeros(len(JOINT_NAMES))
    q[J["torso_pitch"]] = 0.04 + 0.02 * k * rng.standard_normal()
    for side in ("l", "r"):
        q = set_arm(
            q,
            side,
            shoulder_pitch=-0.08 - 0.2 * ra + 0.04 * k * rng.standard_normal(),
            shoulder_roll=0.14 + 0.03 * k * rng.standard_normal(),
            shoulder_yaw=0.02 * k * rng.standard_normal(),
            elbow=0.25 + 0.5 * ra + 0.06 * k * rng.standard_normal(),
            wrist_yaw=0.35 * ra + 0.05 * k * rng.standard_normal(),
            wrist_pitch=0.02 * k * rng.standard_normal(),
        )
    return q


def ready_pose(rest: np.ndarray, amount: float) -> np.ndarray:
    """Arms half-raised in front (the operator's "ready" habit), ``amount`` in [0, 1].

    At ``amount`` 1 it is a typical payload-holding pose (forearms forward, palms turned up),
    which is what makes still / pick_still and walk / pick_walk confusable.
    """
    q = rest.copy()
    for side in ("l", "r"):
        q[_col(side, "shoulder_pitch")] += (-0.62 - q[_col(side, "shoulder_pitch")]) * amount
        q[_col(side, "elbow")] += (1.12 - q[_col(side, "elbow")]) * amount
        q[_col(side, "wrist_yaw")] += (0.9 - q[_col(side, "wrist_yaw")]) * amount
    return q


@dataclass(frozen=True)
class WalkPlan:
    """A walking command: ramps ``[t0, t_up]`` and ``[t_down, t1]``, cruise in between."""

    t0: float
    t_up: float
    t_down: float
    t1: float
    forward: float
    lateral: float
    yaw_rate: float
    swing: float  # arm swing amplitude [rad] (0 when holding the payload)

    def shifted(self, dt: float) -> WalkPlan:
        return WalkPlan(
            self.t0 + dt,
            self.t_up + dt,
            self.t_down + dt,
            self.t1 + dt,
            self.forward,
            self.lateral,
            self.yaw_rate,
            self.swing,
        )

    def envelope(self, t: np.ndarray) -> np.ndarray:
        return envelope(t, self.t0, self.t1, self.t_up - self.t0, self.t1 - self.t_down)


@dataclass(frozen=True)
class PayloadPlan:
    """A payload of ``mass_kg`` put in the hands over ``[t_on, t_on + ramp]``, removed at ``t_off``."""

    t_on: float
    t_off: float
    mass_kg: float
    ramp: float = 0.4

    def shifted(self, dt: float) -> PayloadPlan:
        return PayloadPlan(self.t_on + dt, self.t_off + dt, self.mass_kg, self.ramp)


@dataclass
class EventMotion:
    """A realised event, in local time (0 = robot onset)."""

    kind: str
    cue: Cue
    labels: list[tuple[str, float, float]]
    keys: Keyframes
    oscillations: list[Oscillation] = field(default_factory=list)
    walks: list[WalkPlan] = field(default_factory=list)
    payloads: list[PayloadPlan] = field(default_factory=list)
    phases: dict[str, float] = field(default_factory=dict)
    side: str = "r"
    params: dict[str, float | str] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return self.labels[-1][2]


class _Builder:
    """Key poses of one event, with the subject's speed applied to every move."""

    def __init__(self, rest: np.ndarray, subject: Subject) -> None:
        self.rest = rest
        self.keys = Keyframes(rest, 0.0)
        self.speed = subject.speed
        self.timing = subject.timing

    def move(self, t: float, pose: np.ndarray, at_least: float = 0.8) -> float:
        d = min_jerk_duration(
            pose - self.keys.pose,
            _V_MOVE * self.speed,
            _A_MOVE,
            at_least=at_least * self.timing / self.speed,
        )
        return self.keys.move(t, d, pose)


def _osc(
    t0: float,
    t1: float,
    freq: float,
    amps: dict[int, float],
    phases: dict[int, float],
    ramp: float = 0.4,
) -> Oscillation:
    cols = tuple(amps)
    a = np.array([capped_amplitude(amps[c], freq, _V_OSC, _A_OSC) for c in cols])
    return Oscillation(t0, t1, ramp, freq, a, np.array([phases.get(c, 0.0) for c in cols]), cols)


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _wave(cue, s, rest, cfg, rng) -> EventMotion:
    both = rng.random() < s.wave_both_arms
    sides = ("l", "r") if both else (s.handedness,)
    # one-arm waves drift towards a handshake-like forward arm as difficulty grows
    conf = 0.0 if both else float(np.clip(cfg.difficulty * rng.uniform(0.0, 1.1), 0.0, 0.75))
    # the operator's own wave: side-to-side (shoulder yaw) or fore-aft (shoulder pitch and elbow,
    # like a handshake's), and partial, smaller waves, both growing with difficulty
    axis = (
        0.0
        if both
        else float(
            np.clip(
                s.wave_axis * min(1.0, 1.4 * cfg.difficulty) + 0.15 * rng.standard_normal(),
                0.0,
                1.0,
            )
        )
    )
    axis = axis if cfg.difficulty > 0 else 0.0
    partial = float(np.clip(1.0 - min(cfg.difficulty, 1.0) * rng.uniform(0.0, 0.7), 0.35, 1.0))
    h, a = s.wave_height, s.amplitude * partial
    b = _Builder(rest, s)
    pose = rest.copy()
    for side in sides:
        wave = dict(
            shoulder_pitch=-0.35 - 0.35 * h,
            shoulder_roll=0.85 + 0.4 * h * a,
            shoulder_yaw=0.25,
            elbow=1.5 + 0.1 * a,
            wrist_roll=0.0,
            wrist_pitch=0.0,
            wrist_yaw=0.0,
        )
        shakeish = dict(
            shoulder_pitch=-0.8,
            shoulder_roll=0.3,
            shoulder_yaw=0.1,
            elbow=1.0,
            wrist_roll=0.0,
            wrist_pitch=0.0,
            wrist_yaw=0.3,
        )
        pose = set_arm(pose, side, **{k: (1 - conf) * wave[k] + conf * shakeish[k] for k in wave})
    t_up = b.move(0.0, pose, at_least=0.9)
    freq = s.wave_freq_hz * _u(rng, 0.9, 1.1)
    cycles = _u(rng, 2.5 - 1.0 * min(cfg.difficulty, 1.0), 6.0)
    t_osc = t_up + cycles / freq * s.timing
    amps, phases = {}, {}
    for k, side in enumerate(sides):
        ph = np.pi * k * (rng.random() < 0.5)
        amps[_col(side, "shoulder_yaw")] = 0.32 * a * (1 - 0.5 * conf) * (1 - 0.75 * axis)
        amps[_col(side, "shoulder_pitch")] = 0.12 * a * axis
        amps[_col(side, "elbow")] = 0.18 * a
        amps[_col(side, "wrist_pitch")] = 0.15 * a
        phases[_col(side, "shoulder_yaw")] = ph
        phases[_col(side, "shoulder_pitch")] = ph
        phases[_col(side, "elbow")] = ph + 0.6 + (np.pi - 0.6) * axis
        phases[_col(side, "wrist_pitch")] = ph + 1.2
    osc = [_osc(t_up - 0.1, t_osc, freq, amps, phases)]
    t_down = b.move(t_osc + 0.05, rest, at_least=1.0)
    end = t_down + _u(rng, 0.1, 0.4)
    return EventMotion(
        "wave",
        cue,
        [("wave", 0.0, end)],
        b.keys,
        osc,
        phases={"cue": -cue.delay_s, "raised": t_up, "waved": t_osc, "lowered": t_down},
        side="both" if both else s.handedness,
        params={"freq": freq, "confusion": conf, "axis": axis, "partial": partial},
    )


def _shake(cue, s, rest, cfg, rng) -> EventMotion:
    side = s.handedness
    b = _Builder(rest, s)
    # the more confusable, the higher and more bent the offered arm (towards a one-arm wave)
    conf = float(np.clip(cfg.difficulty * rng.uniform(0.0, 1.1), 0.0, 0.75))
    up = float(
        np.clip(
            0.4 * conf
            + s.shake_height * min(1.0, 1.4 * cfg.difficulty)
            + 0.1 * rng.standard_normal(),
            0.0,
            1.0,
        )
    )
    pose = set_arm(
        rest,
        side,
        shoulder_pitch=-0.72 - 0.15 * s.amplitude - 0.1 * up,
        shoulder_roll=0.22 + 0.5 * up,
        shoulder_yaw=0.05 + 0.15 * up,
        elbow=0.75 + 0.1 * rng.standard_normal() + 0.6 * up,
        wrist_roll=0.0,
        wrist_pitch=0.0,
        wrist_yaw=0.3 * (1 - up),
    )
    pose[J["torso_pitch"]] += 0.06
    t_out = b.move(0.0, pose, at_least=0.9)
    t_contact = t_out + _u(rng, 0.3, 0.9) * s.timing
    freq = s.shake_freq_hz * _u(rng, 0.9, 1.1)
    t_shaken = t_contact + _u(rng, 1.5, 3.5) * s.timing
    partial = float(np.clip(1.0 - min(cfg.difficulty, 1.0) * rng.uniform(0.0, 0.6), 0.4, 1.0))
    amp = s.shake_amp_rad * (1 + 0.6 * conf) * partial
    amps = {
        _col(side, "shoulder_pitch"): amp,
        _col(side, "elbow"): 0.8 * amp,
        _col(side, "shoulder_yaw"): 0.1 * conf,
        _col(side, "wrist_pitch"): 0.08 * conf,
    }
    phases = {_col(side, "elbow"): np.pi, _col(side, "wrist_pitch"): 0.5}
    osc = [_osc(t_contact, t_shaken, freq, amps, phases, ramp=0.3)]
    t_back = b.move(t_shaken + _u(rng, 0.1, 0.4), rest, at_least=1.0)
    end = t_back + _u(rng, 0.1, 0.4)
    return EventMotion(
        "shake",
        cue,
        [("shake", 0.0, end)],
        b.keys,
        osc,
        phases={
            "cue": -cue.delay_s,
            "extended": t_out,
            "contact": t_contact,
            "shaken": t_shaken,
            "retracted": t_back,
        },
        side=side,
        params={"freq": freq, "confusion": conf},
    )


def _hold_pose(
    s: Subject, rest: np.ndarray, rng: np.random.Generator, difficulty: float = 0.0
) -> np.ndarray:
    """Both arms forward, palms up, holding the payload; held low and close to the body as
    ``subject.hold_close`` and ``difficulty`` grow (a light payload against the belly)."""
    hh = s.hold_height
    close = (
        float(
            np.clip(
                s.hold_close * min(1.0, 1.4 * difficulty) + 0.1 * rng.standard_normal(), 0.0, 1.0
            )
        )
        if difficulty > 0
        else 0.0 * rng.standard_normal()
    )
    pose = rest.copy()
    sp = (
        (-0.55 - 0.3 * hh) * (1 - close) + (-0.25 - 0.1 * hh) * close + 0.04 * rng.standard_normal()
    )
    el = (1.25 - 0.2 * hh) * (1 - close) + 1.2 * close + 0.05 * rng.standard_normal()
    for side in ("l", "r"):
        pose = set_arm(
            pose,
            side,
            shoulder_pitch=sp,
            shoulder_roll=0.2 - 0.04 * close,
            shoulder_yaw=0.05,
            elbow=el,
            wrist_roll=0.0,
            wrist_pitch=-0.1,
            wrist_yaw=1.0 - 0.3 * close,
        )
    pose[J["torso_pitch"]] += 0.05 * (1 - close)
    return pose


def _sagged(pose: np.ndarray, mass: float) -> np.ndarray:
    out = pose.copy()
    for side in ("l", "r"):
        out[_col(side, "shoulder_pitch")] += 0.03 * mass / 2.5
        out[_col(side, "elbow")] -= 0.04 * mass / 2.5
    return out


def _level_with(pose: np.ndarray, hold: np.ndarray) -> np.ndarray:
    """``pose`` with the forearms at the pitch they have in ``hold`` and the wrists as in
    ``hold``: arms lowered with a payload on the hands keep the palms up (the elbow closes by
    what the shoulder opens), or the payload slides off."""
    out = pose.copy()
    for side in ("l", "r"):
        sp, el = _col(side, "shoulder_pitch"), _col(side, "elbow")
        out[el] = min(hold[el] + (pose[sp] - hold[sp]), 2.0)
        for j in ("wrist_roll", "wrist_pitch", "wrist_yaw"):
            out[_col(side, j)] = hold[_col(side, j)]
    return out


def _walk_plan(
    t0: float, s: Subject, rng: np.random.Generator, swing: float, max_total: float = 14.0
) -> WalkPlan:
    up = _u(rng, 0.8, 1.4) / s.speed**0.5
    down = _u(rng, 0.7, 1.2)
    cruise = float(
        np.clip(s.walk_duration_s * _u(rng, 0.7, 1.3) * s.timing, 2.0, max_total - up - down)
    )
    fwd = float(np.clip(s.walk_speed * _u(rng, 0.8, 1.2), 0.1, 0.35))
    lat = float(np.clip(0.03 * rng.standard_normal(), -0.08, 0.08))
    yaw = float(np.clip(0.08 * rng.standard_normal(), -0.2, 0.2))
    return WalkPlan(t0, t0 + up, t0 + up + cruise, t0 + up + cruise + down, fwd, lat, yaw, swing)


def _pick(cue, s, rest, cfg, rng, chain: bool) -> EventMotion:
    b = _Builder(rest, s)
    hold = _hold_pose(s, rest, rng, cfg.difficulty)
    mass = _u(rng, 0.5, 2.5)
    t_out = b.move(0.0, hold, at_least=1.0)
    t_on = t_out + _u(rng, 0.4, 1.2) * s.timing
    b.keys.move(t_on + 0.1, 0.6, _sagged(hold, mass))
    phases = {"cue": -cue.delay_s, "extended": t_out, "handover": t_on}
    walks, labels = [], []
    if not chain:
        t_off = t_on + 0.5 + s.hold_time_s * _u(rng, 0.75, 1.25) * s.timing
    else:
        t_walk = t_on + 0.6 + _u(rng, 1.0, 2.5) * s.timing
        labels.append(("pick", 0.0, t_walk))
        w = _walk_plan(t_walk, s, rng, swing=0.0, max_total=13.0)
        walks.append(w)
        # a light payload is sometimes carried lower while walking (as in some plain walks the
        # operator keeps the arms half-raised)
        low_w = float(np.clip(cfg.difficulty * rng.uniform(-0.3, 1.0), 0.0, 0.6))
        if low_w > 0:
            carry = _sagged(hold, mass) * (1 - low_w) + ready_pose(rest, 0.7) * low_w
            carry = _level_with(carry, _sagged(hold, mass))
            b.move(w.t_up, carry, at_least=1.0)
        t_still = w.t1 + 0.3
        labels.append(("pick_walk", t_walk, t_still))
        # pick_still: held until the human takes it, lowered close to the body (rather like
        # the operator's idle "ready" arms) as difficulty grows
        low = float(np.clip(cfg.difficulty * rng.uniform(0.2, 1.8), 0.0, 0.95))
        lowered = _sagged(hold, mass) * (1 - low) + ready_pose(rest, _u(rng, 0.25, 0.6)) * low
        lowered = _level_with(lowered, _sagged(hold, mass))
        b.move(t_still + _u(rng, 0.3, 1.0), lowered, at_least=1.2)
        t_off = t_still + _u(rng, 2.5, 5.5) * s.timing
        phases.update({"walk": t_walk, "walked": w.t1, "still": t_still})
    t_back = b.move(t_off + _u(rng, 0.3, 0.7), rest, at_least=1.1)
    end = t_back + _u(rng, 0.1, 0.4)
    phases.update({"takeback": t_off, "returned": t_back})
    if chain:
        labels.append(("pick_still", labels[-1][2], end))
    else:
        labels = [("pick", 0.0, end)]
    return EventMotion(
        "pick_chain" if chain else "pick",
        cue,
        labels,
        b.keys,
        [],
        walks,
        [PayloadPlan(t_on, t_off, mass)],
        phases,
        side="both",
        params={"mass_kg": mass},
    )


def _walk(cue, s, rest, cfg, rng) -> EventMotion:
    b = _Builder(rest, s)
    # the operator sometimes keeps the arms half-raised while walking (confusable with pick_walk)
    ready = rng.random() < float(np.clip(cfg.difficulty * s.ready_habit * 1.6, 0.0, 0.9))
    amount = _u(rng, 0.35, min(1.0, 0.55 + 0.5 * cfg.difficulty)) if ready else 0.0
    # and sometimes does not swing the arms at all (they are the operator's, not a gait's)
    held = rng.random() < float(np.clip(cfg.difficulty * (1.0 - s.swing_habit) * 1.6, 0.0, 0.9))
    swing = 0.0 if held else s.arm_swing_rad * (1.0 - 0.8 * amount)
    w = _walk_plan(0.0, s, rng, swing=swing)
    if ready:
        b.keys.move(0.0, w.t_up - w.t0 + 0.2, ready_pose(rest, amount))
        b.keys.move(w.t_down, w.t1 - w.t_down + 0.3, rest)
    end = max(w.t1, b.keys.end) + 0.3
    return EventMotion(
        "walk",
        cue,
        [("walk", 0.0, end)],
        b.keys,
        [],
        [w],
        phases={"cue": -cue.delay_s, "cruise": w.t_up, "stop": w.t_down, "stopped": w.t1},
        side="both",
        params={"ready": amount, "held": float(held)},
    )


def _aborted(cue, s, rest, cfg, rng) -> EventMotion:
    kind = str(rng.choice(["wave", "shake", "pick"]))
    frac = _u(rng, 0.12, 0.35 + 0.3 * min(cfg.difficulty, 1.0))
    target = {
        "wave": lambda: _wave(cue, s, rest, cfg, rng).keys.poses[1],
        "shake": lambda: _shake(cue, s, rest, cfg, rng).keys.poses[1],
        "pick": lambda: _hold_pose(s, rest, rng, cfg.difficulty),
    }[kind]()
    b = _Builder(rest, s)
    t = b.move(0.0, rest + frac * (target - rest), at_least=0.6)
    t = b.move(t + _u(rng, 0.2, 0.6), rest, at_least=0.6)
    end = t + _u(rng, 0.2, 0.5)
    return EventMotion(
        "aborted",
        cue,
        [("still", 0.0, end)],
        b.keys,
        phases={"cue": -cue.delay_s, "given_up": t},
        side=s.handedness,
        params={"as": kind, "fraction": frac},
    )


def realise_event(cue: Cue, subject: Subject, rest: np.ndarray, config: SynthConfig) -> EventMotion:
    """The robot's motion for ``cue`` (deterministic given ``cue.seed``)."""
    rng = np.random.default_rng(cue.seed)
    if cue.kind == "wave":
        return _wave(cue, subject, rest, config, rng)
    if cue.kind == "shake":
        return _shake(cue, subject, rest, config, rng)
    if cue.kind in ("pick", "pick_chain"):
        return _pick(cue, subject, rest, config, rng, chain=cue.kind == "pick_chain")
    if cue.kind == "walk":
        return _walk(cue, subject, rest, config, rng)
    if cue.kind == "aborted":
        return _aborted(cue, subject, rest, config, rng)
    raise ValueError(f"unknown cue kind {cue.kind!r}")


# --- session-level signals ------------------------------------------------------------------


def walking_command(t: np.ndarray, walks: list[WalkPlan], bearing: np.ndarray) -> np.ndarray:
    """The walking command (T, 3): forward, lateral, yaw rate; exactly zero outside the walks.

    The yaw rate turns the robot towards the human (``bearing`` = the human's direction, rad),
    the lateral command drifts with it a little.
    """
    out = np.zeros((len(t), 3))
    for w in walks:
        lo, hi = np.searchsorted(t, [w.t0, w.t1])
        tt = t[lo:hi]
        env = w.envelope(tt)
        slow = np.sin(2 * np.pi * 0.15 * (tt - w.t0))
        b = bearing[lo:hi]
        out[lo:hi, 0] = env * w.forward * (1.0 + 0.08 * slow)
        out[lo:hi, 1] = env * np.clip(w.lateral + 0.05 * np.sin(b), -0.1, 0.1)
        out[lo:hi, 2] = env * np.clip(w.yaw_rate + 0.5 * b, -0.35, 0.35)
    return out


def gait(
    t: np.ndarray, walks: list[WalkPlan], command: np.ndarray, rate_hz: float, leg_rest: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Leg joints (T, 12), gait phase (T,) and gait intensity (T,) driven by the command.

    The stride frequency grows with the forward speed; hips, knees and ankles follow the phase
    with amplitudes that grow with speed, the two legs in anti-phase; hip roll shifts the
    weight, hip yaw turns with the yaw rate.
    """
    intensity = np.zeros(len(t))
    for w in walks:
        lo, hi = np.searchsorted(t, [w.t0, w.t1])
        intensity[lo:hi] = np.maximum(intensity[lo:hi], w.envelope(t[lo:hi]))
    speed = np.abs(command[:, 0]) + 0.5 * np.abs(command[:, 1])
    freq = 0.45 + 0.8 * speed + 0.25 * intensity
    phase = 2 * np.pi * np.cumsum(freq) / rate_hz
    legs = np.repeat(leg_rest[None, :], len(t), axis=0)
    amp_h = intensity * (0.1 + 0.5 * speed)
    amp_k = intensity * (0.15 + 0.6 * speed)
    yaw = command[:, 2]
    for side, ph in (("l", 0.0), ("r", np.pi)):
        p = phase + ph
        hip = amp_h * np.sin(p)
        knee = -amp_k * ((1 + np.sin(p + 0.6)) / 2) ** 2
        legs[:, LEG[f"{side}_hip_pitch"]] += hip
        legs[:, LEG[f"{side}_knee"]] += knee
        legs[:, LEG[f"{side}_ankle_pitch"]] += -0.8 * (hip + knee)
        legs[:, LEG[f"{side}_hip_roll"]] += intensity * 0.04 * np.sin(phase)
        legs[:, LEG[f"{side}_ankle_roll"]] += -intensity * 0.04 * np.sin(phase)
        legs[:, LEG[f"{side}_hip_yaw"]] += intensity * 0.4 * yaw * np.sin(p)
    return legs, phase, intensity


def leg_rest_pose(rng: np.random.Generator) -> np.ndarray:
    """Standing with slightly bent knees (as a walking controller keeps them)."""
    q = np.zeros(len(LEG_JOINT_NAMES))
    hip = 0.22 + 0.02 * rng.standard_normal()
    knee = -0.45 + 0.03 * rng.standard_normal()
    for side in ("l", "r"):
        q[LEG[f"{side}_hip_pitch"]] = hip
        q[LEG[f"{side}_knee"]] = knee
        q[LEG[f"{side}_ankle_pitch"]] = -(hip + knee)
        q[LEG[f"{side}_hip_roll"]] = 0.03
    return q


def arm_swing(t: np.ndarray, phase: np.ndarray, walks: list[WalkPlan]) -> np.ndarray:
    """Shoulder pitch / elbow swing while walking (T, 21), opposite to the legs."""
    out = np.zeros((len(t), len(JOINT_NAMES)))
    for w in walks:
        if w.swing <= 0:
            continue
        lo, hi = np.searchsorted(t, [w.t0, w.t1])
        env = w.envelope(t[lo:hi]) * w.swing
        p = phase[lo:hi]
        for side, sign in (("l", 1.0), ("r", -1.0)):
            out[lo:hi, _col(side, "shoulder_pitch")] += env * sign * np.sin(p)
            out[lo:hi, _col(side, "elbow")] += env * 0.3 * (1 + sign * np.sin(p)) / 2
    return out


def payload_profile(t: np.ndarray, payloads: list[PayloadPlan]) -> np.ndarray:
    """Mass in the hands over time [kg] (T,), with smooth hand-over ramps."""
    out = np.zeros(len(t))
    for p in payloads:
        out += p.mass_kg * envelope(t, p.t_on, p.t_off + p.ramp, p.ramp)
    return out
