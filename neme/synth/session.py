"""One session: a subject cueing behaviours in front of the robot, as a :class:`Recording`.

Example:
    >>> from neme.synth import SynthConfig, draw_subject, generate_session
    >>> rec = generate_session(draw_subject(1, seed=0), minutes=1, seed=1)
    >>> rec.rate_hz, sorted(rec.channels)
    (100.0, ['currents', 'human', 'joints', 'legs', 'walking'])

The session is assembled in this order: the cues (:mod:`~neme.synth.scenario`), the robot's
response to each (:mod:`~neme.synth.robot_motion`, in event time), the still periods between
them, the human's motion (:mod:`~neme.synth.human_motion`), the head following the human, the
walking command and the gait, the operator's tremor, the payload and the currents
(:mod:`~neme.synth.currents`). Segments tile the session: each event's own labels, ``still``
in between.
"""

from __future__ import annotations

from datetime import datetime, timezone

import numpy as np
from scipy import signal

from neme.errors import ConfigError
from neme.recording import (
    CURRENT_NAMES,
    JOINT_NAMES,
    LEG_JOINT_NAMES,
    WALKING_NAMES,
    Channel,
    Recording,
    RecordingMeta,
    Segment,
)
from neme.synth import robot_motion as rm
from neme.synth._robot import robot
from neme.synth.config import EPOCH_S, LIMIT_MARGIN, SynthConfig
from neme.synth.currents import motor_currents
from neme.synth.human_motion import ROBOT_HEAD_Z_M, column_names, human_motion
from neme.synth.scenario import place_events, plan_cues
from neme.synth.subjects import Subject
from neme.synth.trajectory import Keyframes, smooth_noise, soft_limit

AUTHOR = "synthetic ground truth"


#: Sensor resolutions the samples are rounded to, as a real logger's would be: joint encoders
#: (2^-17 rad, about 7.6 urad), current sensing (2^-10 A, about 1 mA), the skeleton from the
#: depth camera (2^-10 m, about 1 mm). Powers of two keep the rounded values exact in float64,
#: which also lets the MCAP chunks compress about twice as well as unrounded noise.
ENCODER_RESOLUTION_RAD = 2.0**-17
CURRENT_RESOLUTION_A = 2.0**-10
DEPTH_RESOLUTION_M = 2.0**-10


def quantise(x: np.ndarray, step: float) -> np.ndarray:
    """``x`` rounded to a multiple of ``step`` (a sensor's resolution).

    >>> quantise(np.array([0.1, -0.26]), 0.25)
    array([ 0.  , -0.25])
    """
    return np.round(x / step) * step


def session_id(subject: Subject, session: int) -> str:
    return f"{subject.id}_session{session}"


def session_epoch(subject: Subject, session: int) -> float:
    """The first timestamp of a session: the fixed epoch plus a per-session offset."""
    return EPOCH_S + 86400.0 * (subject.index - 1) + 3600.0 * (session - 1)


def _lag(x: np.ndarray, tau_s: float, rate_hz: float) -> np.ndarray:
    """Critically damped 2nd-order lag (two first-order stages), causal, starting settled."""
    a = float(np.exp(-1.0 / (tau_s * rate_hz)))
    b, den = [1.0 - a], [1.0, -a]
    y = x
    for _ in range(2):
        zi = signal.lfilter_zi(b, den)[:, None] * y[:1]
        y, _zf = signal.lfilter(b, den, y, axis=0, zi=zi)
    return y


def generate_session(
    subject: Subject,
    *,
    minutes: float,
    seed: int,
    config: SynthConfig = SynthConfig(),
    session: int = 1,
    split: str | None = None,
) -> Recording:
    """A session of ``minutes`` with ``subject`` (pure; deterministic for ``seed``).

    Channels: ``joints`` (21, rad), ``walking`` (3), ``currents`` (8, A), ``legs`` (12, rad),
    ``human`` (45: 15 keypoints x/y/z, m, root_link frame), at ``config.rate_hz``.
    """
    if minutes <= 0:
        raise ConfigError(f"minutes must be positive, got {minutes}")
    rate = config.rate_hz
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), subject.index, session]))
    n = int(round(minutes * 60.0 * rate))
    t = np.arange(n) / rate
    total = n / rate
    r = robot()

    rest = rm.rest_pose(subject, rng, config.difficulty)
    leg_rest = rm.leg_rest_pose(rng)
    cues = plan_cues(subject, minutes=minutes, rng=rng, config=config)
    events = [rm.realise_event(c, subject, rest, config) for c in cues]
    durations = [np.ceil(e.duration * rate) / rate for e in events]
    leads = [e.cue.delay_s + 3.0 for e in events]
    keep, onsets = place_events(durations, leads, total, rng, rate)
    placed = [(onsets[j] / rate, events[i]) for j, i in enumerate(keep)]

    # --- robot upper body: key poses of all events + idle habits in the gaps ----------------
    keys = Keyframes(rest, -1.0)
    osc, walks, payloads = [], [], []
    segments: list[tuple[str, int, int]] = []
    cursor = 0
    p_ready = float(np.clip(config.difficulty * subject.ready_habit * 1.4, 0.0, 0.85))
    for (T0, ev), f0 in zip(placed, onsets):
        _idle(keys, osc, rest, cursor / rate, T0 - 0.5, p_ready, subject, rng, config)
        if f0 > cursor:
            segments.append(("still", cursor, f0))
        keys.extend(ev.keys.shifted(T0))
        osc += [
            type(o)(o.t0 + T0, o.t1 + T0, o.ramp, o.freq, o.amp, o.phase, o.columns)
            for o in ev.oscillations
        ]
        walks += [w.shifted(T0) for w in ev.walks]
        payloads += [p.shifted(T0) for p in ev.payloads]
        end = f0
        for name, a, b in ev.labels:
            fa, fb = f0 + int(round(a * rate)), f0 + int(round(b * rate))
            if (
                name == "still"
                and segments
                and segments[-1][0] == "still"
                and segments[-1][2] == fa
            ):
                segments[-1] = ("still", segments[-1][1], fb)
            else:
                segments.append((name, fa, fb))
            end = fb
        cursor = end
    _idle(keys, osc, rest, cursor / rate, total, p_ready, subject, rng, config)
    if cursor < n:
        if segments and segments[-1][0] == "still":
            segments[-1] = ("still", segments[-1][1], n)
        else:
            segments.append(("still", cursor, n))
    segments = _annotate(_merge_still(segments), rate, rng, config)

    q = keys.evaluate(t)
    for o in osc:
        o.add_to(q, t)

    # --- walking command, legs, human, head ---------------------------------------------------
    # the human is planned first with the robot's nominal forward speed (the bearing feedback
    # on the yaw rate only changes the turn, not the forward speed)
    nominal = rm.walking_command(t, walks, np.zeros(n))
    human, head = human_motion(t, placed, subject, rng, config, nominal[:, 0], rate)
    bearing = np.arctan2(head[:, 1], head[:, 0])
    walking = rm.walking_command(t, walks, bearing)
    walking_frames = np.zeros(n, bool)
    for name, a, b in segments:
        if name in ("walk", "pick_walk"):
            walking_frames[a:b] = True
    walking[~walking_frames] = 0.0  # frame rounding of the label bounds: exactly zero
    legs, phase, _intensity = rm.gait(t, walks, walking, rate, leg_rest)
    q += rm.arm_swing(t, phase, walks)

    look = _lag(
        np.stack(
            [bearing, np.arctan2(head[:, 2] - ROBOT_HEAD_Z_M, np.hypot(head[:, 0], head[:, 1]))], 1
        ),
        subject.head_lag_s,
        rate,
    )
    q[:, JOINT_NAMES.index("torso_yaw")] += 0.15 * look[:, 0]
    q[:, JOINT_NAMES.index("neck_yaw")] += 0.8 * look[:, 0]
    q[:, JOINT_NAMES.index("neck_pitch")] += 0.7 * look[:, 1] - 0.05
    q[:, JOINT_NAMES.index("camera_tilt")] += 0.15 * look[:, 1]

    # --- the operator's tremor and sway --------------------------------------------------------
    tremor = config.scaled(0.004, 0.015) * subject.idle_sway
    q += smooth_noise(rng, n, len(JOINT_NAMES), tremor, 0.25, rate)
    q += smooth_noise(rng, n, len(JOINT_NAMES), 2.5 * tremor, 2.0, rate)
    q = soft_limit(q, r.joint_lower + LIMIT_MARGIN, r.joint_upper - LIMIT_MARGIN)
    legs = legs + smooth_noise(rng, n, len(LEG_JOINT_NAMES), 0.003, 0.3, rate)
    legs = soft_limit(legs, r.leg_lower + LIMIT_MARGIN, r.leg_upper - LIMIT_MARGIN)

    # --- payload and currents -----------------------------------------------------------------
    payload = rm.payload_profile(t, payloads)
    sub = max(1, int(round(rate / config.gravity_rate_hz)))
    idx = np.arange(0, n, sub)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    tau_s = r.gravity_torques(q[idx], payload[idx])
    tau = np.stack(
        [np.interp(np.arange(n), idx, tau_s[:, j]) for j in range(tau_s.shape[1])], axis=1
    )
    cols = [JOINT_NAMES.index(c) for c in CURRENT_NAMES]
    qdot = np.gradient(q[:, cols], axis=0) * rate
    currents = motor_currents(tau, qdot, rng=rng, rate_hz=rate, noise_scale=0.5 + config.difficulty)

    t0 = session_epoch(subject, session)
    ts = t0 + np.arange(n) / rate
    created = datetime.fromtimestamp(t0, timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")

    def at(frame: int) -> float:
        return float(t0 + frame / rate)

    segs = tuple(Segment(at(a), at(b), name, "human", AUTHOR, created) for name, a, b in segments)
    chans = {
        "joints": Channel("joints", JOINT_NAMES, quantise(q, ENCODER_RESOLUTION_RAD), "rad"),
        "walking": Channel("walking", WALKING_NAMES, walking, "m/s, m/s, rad/s"),
        "currents": Channel(
            "currents", CURRENT_NAMES, quantise(currents, CURRENT_RESOLUTION_A), "A"
        ),
        "legs": Channel("legs", LEG_JOINT_NAMES, quantise(legs, ENCODER_RESOLUTION_RAD), "rad"),
        "human": Channel("human", tuple(column_names()), quantise(human, DEPTH_RESOLUTION_M), "m"),
    }
    extra = {
        "seed": int(seed),
        "difficulty": float(config.difficulty),
        "session": int(session),
        "rate_hz": float(rate),
        "generator": "neme.synth",
    }
    if split is not None:
        extra["split"] = split
    meta = RecordingMeta(
        id=session_id(subject, session),
        robot=config.robot,
        subject=subject.id,
        source="synthetic",
        extra=extra,
    )
    return Recording(ts, chans, meta, segs)


def _merge_still(segments: list[tuple[str, int, int]]) -> list[tuple[str, int, int]]:
    out: list[tuple[str, int, int]] = []
    for name, a, b in segments:
        if b <= a:
            continue
        if out and out[-1][0] == name == "still" and out[-1][2] == a:
            out[-1] = (name, out[-1][1], b)
        else:
            out.append((name, a, b))
    return out


#: Shortest still period in which the operator holds the arms half-raised for a while [s].
READY_MIN_GAP_S = 8.0
_WALKING = ("walk", "pick_walk")


def _annotate(
    segments: list[tuple[str, int, int]], rate: float, rng: np.random.Generator, config: SynthConfig
) -> list[tuple[str, int, int]]:
    """Move the label boundaries as a human annotator would put them.

    Each session has its annotator's convention (onsets marked late or early, offsets marked
    when the arm starts to come down or once it has settled: a bias per session) plus a jitter
    per boundary, both with a std growing with difficulty (:meth:`SynthConfig.annotation_s`).
    A walk (or pick_walk) label only ever grows, so that the walking command stays inside it;
    a boundary shift that would leave a segment shorter than 75 % of itself (or 3 s) is
    dropped. The segments still tile the session.
    """
    lead, bias_sd, jitter_sd = config.annotation_s()
    if lead <= 0 and bias_sd <= 0 and jitter_sd <= 0 or len(segments) < 2:
        return segments
    bias_on, bias_off = bias_sd * rng.standard_normal(2)
    bias_on -= lead * rng.uniform(0.0, 2.0)
    bounds = [a for _, a, _ in segments] + [segments[-1][2]]
    shifts = np.zeros(len(bounds))
    for i in range(1, len(segments)):
        left, right = segments[i - 1][0], segments[i][0]
        d = jitter_sd * rng.standard_normal()
        if left == "still":
            d += bias_on
        elif right == "still":
            d += bias_off
        d = float(np.clip(d, -1.5, 1.5))
        if right in _WALKING:
            d = -abs(d)
        elif left in _WALKING:
            d = abs(d)
        shifts[i] = d
    new = [b + int(round(sh * rate)) for b, sh in zip(bounds, shifts)]
    for i, (_name, a, b) in enumerate(segments):
        floor = min(b - a, max(int(0.75 * (b - a)), int(3.0 * rate)))
        if new[i + 1] - new[i] < floor:
            for k in (i, i + 1):
                if 0 < k < len(segments):
                    new[k] = bounds[k]
    out = []
    for i, (name, _a, _b) in enumerate(segments):
        if new[i + 1] > new[i]:
            out.append((name, new[i], new[i + 1]))
    return _merge_still(out)


def _idle(
    keys: Keyframes,
    osc: list,
    rest: np.ndarray,
    t_from: float,
    t_until: float,
    p_ready: float,
    subject: Subject,
    rng: np.random.Generator,
    config: SynthConfig,
) -> None:
    """The operator's arms while nothing is cued: fidgets, and sometimes arms half-raised.

    Fidgets (:meth:`SynthConfig.fidgets_per_min` times ``subject.fidget`` per minute) are what a
    person in a teleoperation suit does while waiting: adjusting an arm, a half-started gesture,
    a hand moving while talking (a small oscillation of the forearm), both forearms briefly
    forward. In a still period of at least :data:`READY_MIN_GAP_S`, with probability
    ``p_ready``, the arms are also held half-raised for a while (the "ready" habit). Every move
    is sized within the velocity and acceleration budgets and ends back at rest before
    ``t_until``.
    """
    d = config.difficulty
    s = subject
    if t_until - t_from >= READY_MIN_GAP_S and rng.random() < p_ready:
        ready = rm.ready_pose(rest, float(rng.uniform(0.3, min(1.0, 0.5 + 0.5 * d))))
        dur = rm.min_jerk_duration(ready - rest, 1.0 * s.speed, 8.0, at_least=1.4)
        room = t_until - t_from - 1.5 - 2 * dur
        if room >= 2.0:
            hold = float(rng.uniform(2.0, min(10.0, room)))
            start = float(rng.uniform(t_from + 0.5, t_from + 0.5 + room - hold))
            keys.move(start, dur, ready)
            keys.move(start + dur + hold, dur, rest)
    rate = config.fidgets_per_min() * s.fidget / 60.0
    if rate <= 0:
        return
    t = max(t_from, keys.end) + float(rng.exponential(1.0 / rate))
    while True:
        kind = int(rng.choice(4, p=[0.35, 0.25, 0.25, 0.15]))
        side = s.handedness if rng.random() < 0.7 else ("l" if s.handedness == "r" else "r")
        if kind == 0:  # adjust one arm
            pose = rm.set_arm(
                rest,
                side,
                shoulder_pitch=rest[rm._col(side, "shoulder_pitch")] - rng.uniform(0.1, 0.45),
                shoulder_roll=rest[rm._col(side, "shoulder_roll")] + rng.uniform(0.0, 0.3),
                elbow=rest[rm._col(side, "elbow")] + rng.uniform(0.1, 0.7),
            )
            hold, wiggle = rng.uniform(0.3, 1.5), 0.0
        elif kind == 1:  # a half-started gesture: forearm up (wave-like) or forward (shake-like)
            frac = rng.uniform(0.2, 0.35 + 0.45 * min(d, 1.0))
            target = rm.set_arm(
                rest,
                side,
                shoulder_pitch=-0.75,
                shoulder_roll=0.3 + 0.6 * rng.random(),
                shoulder_yaw=0.15,
                elbow=1.0 + 0.5 * rng.random(),
                wrist_yaw=0.3,
            )
            pose = rest + frac * (target - rest)
            hold, wiggle = rng.uniform(0.2, 1.0), 0.0
        elif kind == 2:  # talking with one hand: forearm forward, small oscillation
            pose = rm.set_arm(
                rest,
                side,
                shoulder_pitch=rest[rm._col(side, "shoulder_pitch")] - rng.uniform(0.1, 0.4),
                elbow=max(rest[rm._col(side, "elbow")], 0.6) + rng.uniform(0.1, 0.5),
                wrist_yaw=rng.uniform(0.0, 0.6),
            )
            hold, wiggle = rng.uniform(1.0, 3.0), rng.uniform(0.03, 0.04 + 0.08 * min(d, 1.0))
        else:  # both forearms briefly forward
            pose = rm.ready_pose(rest, float(rng.uniform(0.2, 0.6)))
            hold, wiggle = rng.uniform(0.5, 2.5), 0.0
        dur_in = rm.min_jerk_duration(pose - rest, 1.0 * s.speed, 8.0, at_least=0.6 * s.timing)
        if t + 2 * dur_in + hold > t_until - 0.6:
            break
        t1 = keys.move(t, dur_in, pose)
        if wiggle > 0:
            f = float(rng.uniform(1.0, 2.2))
            cols = {
                rm._col(side, "elbow"): wiggle,
                rm._col(side, "wrist_pitch"): 0.8 * wiggle,
                rm._col(side, "shoulder_pitch"): 0.5 * wiggle,
            }
            osc.append(rm._osc(t1, t1 + hold, f, cols, {rm._col(side, "elbow"): np.pi}, ramp=0.3))
        t = keys.move(t1 + hold, dur_in, rest) + float(rng.exponential(1.0 / rate))
