"""Episodes made of the synthetic world's own teleoperated responses, to validate the referee.

Example:
    >>> from neme.synth import draw_subject
    >>> ep = synthetic_episode("wave", draw_subject(1, seed=0), trial=0, seed=3)
    >>> ep.behaviour, ep.rate_hz, ep.cue_s
    ('wave', 10.0, 2.0)

Each episode is one realised event of :mod:`neme.synth.robot_motion` (the response a
teleoperated ergoCub gives to the cue, correct by construction) and the human's motion around it
from :mod:`neme.synth.human_motion`, at the policies' 10 Hz: the joints from the event's key
poses and oscillations (plus the arm swing of a walk and a little tremor), the base from
integrating the walking command, the palms and shoulders from the forward kinematics of the
joints, the human's hands and torso from the skeleton's keypoints, all placed in the trial's
world frame (z from the floor).

``held`` is the payload plan's holding interval (``PayloadPlan.t_on .. t_off``), not physics:
a stand-in acceptable only for validating the referee's logic. The bench's own episodes take
``held`` from MuJoCo (:mod:`neme.bench.payload`).

The corruptions of :data:`CORRUPTIONS` are what the referee must fail: the reaction delayed by
4 s, another behaviour's response under this cue, the pose frozen after the action (a walk that
never stops), the payload released 1 s after the hand-over.
"""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np

from neme.bench.episode import Episode
from neme.errors import ConfigError
from neme.recording import JOINT_NAMES
from neme.synth import robot_motion as rm
from neme.synth.config import SynthConfig
from neme.synth.human_motion import KEYPOINTS, ROOT_HEIGHT_M, human_motion
from neme.synth.scenario import Cue
from neme.synth.subjects import Subject
from neme.synth.trajectory import smooth_noise

__all__ = ["CORRUPTIONS", "PAYLOAD_BEHAVIOURS", "synthetic_episode", "synthetic_episodes"]

RATE_HZ = 10.0
#: The kinds of episode :func:`synthetic_episodes` makes: correct, then each corruption.
CORRUPTIONS: tuple[str, ...] = (
    "correct",
    "delayed 4 s",
    "wrong behaviour",
    "no return",
    "payload released",
)
#: Behaviours with a payload in play (the only ones a "payload released" corruption applies to).
PAYLOAD_BEHAVIOURS: tuple[str, ...] = ("pick", "pick_walk", "pick_still")
#: The synthetic event realising each bench behaviour (pick_still: received, then held still).
_EVENT = {
    "wave": "wave",
    "shake": "shake",
    "pick": "pick",
    "walk": "walk",
    "pick_walk": "pick_chain",
    "pick_still": "pick",
}
#: The phase after which a "no return" episode freezes its pose (walk: the command never stops).
_FREEZE = {"wave": "waved", "shake": "shaken", "pick": "takeback", "walk": "stop"}
_FREEZE.update(pick_walk="takeback", pick_still="takeback")
_CUE_S = 2.0
_TAIL_S = 5.0
_PALM_FRAMES = ("l_hand_palm", "r_hand_palm")
#: The shoulders' centres: the link between the shoulder's pitch and roll joints.
_SHOULDER_FRAMES = ("l_shoulder_2", "r_shoulder_2")
_K = {k: i for i, k in enumerate(KEYPOINTS)}


@functools.lru_cache(maxsize=1)
def _kinematics():
    from robot_model import Kinematics, load_ergocub

    robot = load_ergocub(prefer_real=False, visuals=False)
    return Kinematics(
        robot, joint_names=JOINT_NAMES, keypoint_frames=_PALM_FRAMES + _SHOULDER_FRAMES
    )


def _to_world(local: np.ndarray, base: np.ndarray) -> np.ndarray:
    """Points (T, ..., 3) in the robot's root frame (z from the root) to the world (z from floor)."""
    c, s = np.cos(base[:, 2]), np.sin(base[:, 2])
    shape = (len(base),) + (1,) * (local.ndim - 2)
    c, s = c.reshape(shape), s.reshape(shape)
    x, y, z = local[..., 0], local[..., 1], local[..., 2]
    return np.stack(
        [
            base[:, 0].reshape(shape) + c * x - s * y,
            base[:, 1].reshape(shape) + s * x + c * y,
            z + ROOT_HEIGHT_M,
        ],
        axis=-1,
    )


def synthetic_episode(
    behaviour: str,
    subject: Subject,
    *,
    trial: int,
    seed: int,
    difficulty: float = 1.0,
    extra_delay_s: float = 0.0,
    freeze: bool = False,
    release_after_s: float | None = None,
) -> Episode:
    """One episode of ``behaviour``: the synthetic world's teleoperated response to its cue.

    ``extra_delay_s`` delays the robot's response (the cue stays at 2 s); ``freeze`` holds the
    pose from the end of the action on (a walk keeps its cruise command); ``release_after_s``
    lets the payload go that long after the hand-over.

    Example:
        >>> from neme.synth import draw_subject
        >>> ep = synthetic_episode("pick", draw_subject(2, seed=0), trial=1, seed=5)
        >>> bool(ep.held.any()), ep.offered_s
        (True, 2.0)
    """
    if behaviour not in _EVENT and behaviour != "still":
        raise ConfigError(f"no synthetic episode for behaviour {behaviour!r}")
    config = SynthConfig(difficulty=difficulty)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), subject.index, int(trial)]))
    rest = rm.rest_pose(subject, rng, difficulty)
    leg_rest = rm.leg_rest_pose(rng)
    delay = float(
        np.clip(subject.reaction_delay_s + subject.delay_jitter_s * rng.standard_normal(), 0.3, 1.5)
    )
    if behaviour == "still":
        ev, onset, seconds = None, 0.0, 12.0
    else:
        cue = Cue(_EVENT[behaviour], round(delay + extra_delay_s, 4), int(rng.integers(2**31)))
        ev = rm.realise_event(cue, subject, rest, config)
        onset = _CUE_S + cue.delay_s
        seconds = onset + ev.duration + _TAIL_S
    n = int(np.ceil(seconds * RATE_HZ))
    t = np.arange(n) / RATE_HZ

    q = np.repeat(rest[None], n, axis=0)
    walks, payloads = [], []
    if ev is not None:
        q = ev.keys.shifted(onset).evaluate(t)
        for o in ev.oscillations:
            type(o)(o.t0 + onset, o.t1 + onset, o.ramp, o.freq, o.amp, o.phase, o.columns).add_to(
                q, t
            )
        walks = [w.shifted(onset) for w in ev.walks]
        payloads = [p.shifted(onset) for p in ev.payloads]
    command = rm.walking_command(t, walks, np.zeros(n))
    _legs, phase, _ = rm.gait(t, walks, command, RATE_HZ, leg_rest)
    q = q + rm.arm_swing(t, phase, walks)
    q = q + smooth_noise(rng, n, q.shape[1], config.scaled(0.004, 0.015), 0.25, RATE_HZ)
    if freeze and ev is not None:
        frozen = t > onset + ev.phases[_FREEZE[behaviour]]
        if frozen.any():
            first = int(np.argmax(frozen))
            q[frozen] = q[first]
            command[frozen] = command[first]

    events = [] if ev is None else [(onset, ev)]
    skel, _head = human_motion(t, events, subject, rng, config, command[:, 0], RATE_HZ)
    skel = skel.reshape(n, len(KEYPOINTS), 3)

    base = np.zeros((n, 3))
    dt = 1.0 / RATE_HZ
    base[1:, 2] = np.cumsum(command[:-1, 2]) * dt
    c, s = np.cos(base[:, 2]), np.sin(base[:, 2])
    base[1:, 0] = np.cumsum((c * command[:, 0] - s * command[:, 1])[:-1]) * dt
    base[1:, 1] = np.cumsum((s * command[:, 0] + c * command[:, 1])[:-1]) * dt

    points = _kinematics().keypoints(q)
    world = _to_world(points, base)
    hands = _to_world(skel[:, [_K["l_wrist"], _K["r_wrist"]]], base)
    torso = _to_world(0.5 * (skel[:, _K["neck"]] + skel[:, _K["pelvis"]])[:, None], base)[:, 0]

    held = np.zeros(n, dtype=bool)
    human_holds = np.zeros(n, dtype=bool)
    box = np.full((n, 3), np.nan)
    for p in payloads:
        t_off = p.t_off if release_after_s is None else min(p.t_off, p.t_on + release_after_s)
        held |= (t >= p.t_on) & (t < t_off)
        human_holds |= (t < p.t_on) | (t >= p.t_off)
    if payloads:
        box = np.where(held[:, None], world[:, :2].mean(axis=1) + [0, 0, 0.083], np.nan)
        box = np.where(human_holds[:, None], hands.mean(axis=1), box)
        lost = ~held & ~human_holds
        box[lost] = np.c_[world[lost, :2].mean(axis=1)[:, :2], np.full(lost.sum(), 0.075)]
    offered = _CUE_S if behaviour in ("shake", "pick", "pick_walk", "pick_still") else None
    return Episode(
        behaviour=behaviour,
        subject=subject.id,
        trial=int(trial),
        seed=int(seed),
        t=t,
        cue_s=None if ev is None else _CUE_S,
        joints=q,
        actions=np.concatenate([q, command], axis=1),
        base=base,
        palms=world[:, :2],
        shoulders=world[:, 2:],
        human_hands=hands,
        human_torso=torso,
        box=box,
        held=held,
        human_holds=human_holds,
        offered_s=offered,
    )


_ROBOT = ("joints", "actions", "base", "palms", "shoulders", "box", "held")
_HUMAN = ("human_hands", "human_torso", "human_holds")


def _pad(a: np.ndarray, n: int) -> np.ndarray:
    return a[:n] if len(a) >= n else np.concatenate([a, np.repeat(a[-1:], n - len(a), axis=0)])


def wrong_behaviour(asked: Episode, performed: Episode) -> Episode:
    """``asked``'s cue and human with ``performed``'s robot (the other behaviour's response).

    Example:
        >>> from neme.synth import draw_subject
        >>> s = draw_subject(1, seed=0)
        >>> a = synthetic_episode("wave", s, trial=0, seed=1)
        >>> wrong_behaviour(a, synthetic_episode("shake", s, trial=0, seed=1)).behaviour
        'wave'
    """
    n = max(asked.frames, performed.frames)
    fields = {k: _pad(getattr(performed, k), n) for k in _ROBOT}
    fields.update({k: _pad(getattr(asked, k), n) for k in _HUMAN})
    t = np.arange(n) / RATE_HZ
    return replace(asked, t=t, cue_s=asked.cue_s, **fields)


def synthetic_episodes(
    behaviours: tuple[str, ...],
    subjects: list[Subject],
    trials: int,
    *,
    seed: int = 0,
    difficulty: float = 1.0,
) -> list[tuple[str, Episode]]:
    """``(kind, episode)`` for every behaviour, subject and trial and every applicable kind of
    :data:`CORRUPTIONS` ("no return" and "delayed" do not apply to ``still``, which has no cue
    and no action; "payload released" only to :data:`PAYLOAD_BEHAVIOURS`).

    Example:
        >>> from neme.synth import draw_subject
        >>> eps = synthetic_episodes(("wave", "pick"), [draw_subject(1, seed=0)], 1)
        >>> sorted({k for k, _ in eps})
        ['correct', 'delayed 4 s', 'no return', 'payload released', 'wrong behaviour']
    """
    out: list[tuple[str, Episode]] = []
    for b in behaviours:
        others = [o for o in _EVENT if _EVENT[o] != _EVENT.get(b)] + (
            ["still"] if b != "still" else []
        )
        for s in subjects:
            for k in range(trials):
                sd = seed * 100_003 + k
                kw = dict(trial=k, seed=sd, difficulty=difficulty)
                ok = synthetic_episode(b, s, **kw)
                out.append(("correct", ok))
                other = others[(k + s.index) % len(others)]
                out.append(
                    ("wrong behaviour", wrong_behaviour(ok, synthetic_episode(other, s, **kw)))
                )
                if b == "still":
                    continue
                out.append(("delayed 4 s", synthetic_episode(b, s, extra_delay_s=4.0, **kw)))
                out.append(("no return", synthetic_episode(b, s, freeze=True, **kw)))
                if b in PAYLOAD_BEHAVIOURS:
                    out.append(
                        ("payload released", synthetic_episode(b, s, release_after_s=1.0, **kw))
                    )
    return out
