"""The closed-loop world: policies act on ergoCub at 10 Hz in front of a human who reacts.

Example:
    >>> from neme.bench.world import BenchConfig, BenchWorld, make_trials
    >>> from neme.bench.policy import RestPolicy
    >>> from neme.synth import draw_subject
    >>> trials = make_trials([draw_subject(1, seed=0)], ["still", "wave"], trials=1, seed=0)
    >>> world = BenchWorld(trials, BenchConfig(seconds={"still": 2.0, "wave": 3.0}))
    >>> episodes = world.run(RestPolicy())
    >>> [(e.behaviour, e.frames) for e in episodes]
    [('still', 20), ('wave', 30)]

All trials step together: the state is numpy arrays over trials, the payloads of all trials
live in one MuJoCo model (:class:`~neme.bench.payload.PayloadWorld`), and the kinematics,
gravity torques and motor currents are computed for all trials in one call per step.

**Frames.** The trial's world frame (that of :class:`~neme.bench.episode.Episode`): x forward
from the robot's initial root frame, y to its left, z up from the floor (m). The robot's root
link stands ``ROOT_HEIGHT_M`` above the floor at the base pose ``(x, y, yaw)``. The human
stands 1-1.7 m ahead along +x. Observations are in the robot's *current* root frame, as on the
robot (:mod:`neme.evaluation.policies.observations`).

**A trial** (:class:`TrialSpec`): a test subject asks for a behaviour; the world plans it
(:func:`plan_trial`) with the synthetic world: the cue at a drawn time, the subject's
reaction delay, the teleoperated response (:func:`neme.synth.robot_motion.realise_event`,
the operator walking straight at the human) and the human's motion for that event
(:func:`neme.synth.human_motion.human_motion`). Behaviours map to the synthetic cue kinds:
``wave``, ``shake``, ``pick`` (hand-over, hold, take back), ``walk`` (the human steps back and
beckons), ``pick_walk`` (hand-over, then the human beckons: the synthetic ``pick_chain``),
``pick_still`` (hand-over, then a longer hold standing still, 3 s more than ``pick``) and
``still`` (no cue). The human takes the payload back when the scenario's operator expects it
(the event's take-back), and never before it has been ``hold_s`` on the robot's hands, so the
protocol's 5 s are always asked for.

**Each step** (``1 / rate_hz``): the action's 21 joint targets are clamped to the joint limits
and tracked by a joint controller at ``control_substeps`` x the rate with velocity and
acceleration limits (default :data:`~neme.synth.config.MAX_JOINT_VELOCITY` = 2.5 rad/s and
:data:`~neme.synth.config.MAX_JOINT_ACCELERATION` = 25 rad/s^2, the design bounds of the
synthetic teleoperation: the URDFs carry no usable velocity limits); the 3 walking commands
(forward, lateral m/s, yaw rate rad/s) are clipped, rate-limited and integrated into the base
pose; the palms and forearms follow from the forward kinematics of the new pose and move the
payload's hands in MuJoCo; then the human reacts.

**The human reacts** (events in ``Episode.events``):

- handshake: the hand is offered (``offered``) and waits ``shake_wait_s`` for a robot palm to
  come within ``shake_reach_m`` (``contact``), else is withdrawn (``withdrew``);
- hand-over: the human carries the box and offers it (``offered``); when both robot palms are
  level under it within reach the human lowers it onto them and lets go (``released``: the
  physics takes over) once the palms are also still (``release_palm_speed_m_s``), else takes
  it back after ``handover_timeout_s`` (``kept``). At the scenario's take-back, and at least
  ``hold_s`` after the release, the human takes it back (``took_back``); a box that falls off
  is ``dropped``;
- walk: the human steps back and beckons (``beckoned``); if the robot's base has not advanced
  ``walk_follow_m`` within ``walk_follow_s`` the human gives up and comes back (``gave_up``),
  else ``followed``. The human never lets the robot come closer than ``min_distance_m``.

**Observations** (:meth:`BenchWorld.observe`): the feature layout of
:func:`~neme.evaluation.policies.observations.observe` for the policy's
:class:`~neme.evaluation.policies.observations.ObservationSpec`: the human's keypoints in the
root frame (with white noise ``keypoint_noise_m`` and a slowly drifting bias
``keypoint_bias_m``), in 3-D or projected on the head camera; the measured joints (encoder
noise ``joint_noise_rad``); the 8 arm motor currents from the gravity torques of the pose plus
the payload resting on the hands, through :class:`~neme.synth.currents.MotorModel` and the
causal 3 Hz Butterworth low-pass at the controller's rate, its state kept across steps.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from neme.bench.episode import BENCH_BEHAVIOURS, Episode
from neme.bench.payload import (
    HAND_LINKS,
    PALM_CENTRE_M,
    HandPoses,
    PayloadConfig,
    PayloadWorld,
)
from neme.errors import ConfigError
from neme.evaluation.policies.feedback import JointController
from neme.fields import check_fields, check_numbers
from neme.recording import CURRENT_NAMES, JOINT_NAMES
from neme.synth.config import MAX_JOINT_ACCELERATION, MAX_JOINT_VELOCITY, SynthConfig
from neme.synth.currents import CUTOFF_HZ, MotorModel
from neme.synth.human_motion import KEYPOINTS
from neme.synth.subjects import Subject

__all__ = [
    "BenchConfig",
    "BenchError",
    "BenchWorld",
    "TrialPlan",
    "TrialSpec",
    "make_trials",
    "plan_trial",
    "dataset_subjects",
]

log = logging.getLogger(__name__)

#: Height of the root link above the floor (m), as in the robot model's visual scene.
ROOT_HEIGHT_M = 0.78

#: Synthetic cue kind of each bench behaviour (None: no cue).
CUE_KIND: dict[str, str | None] = {
    "wave": "wave",
    "shake": "shake",
    "pick": "pick",
    "walk": "walk",
    "still": None,
    "pick_walk": "pick_chain",
    "pick_still": "pick",
}

#: Trial length per behaviour (s): the cue, the response, the 5 s hold, the return to rest.
DEFAULT_SECONDS: dict[str, float] = {
    "wave": 16.0,
    "shake": 16.0,
    "pick": 24.0,
    "walk": 24.0,
    "still": 12.0,
    "pick_walk": 32.0,
    "pick_still": 22.0,
}

#: The bench's parcel (half-sizes, m): 40 x 24 x 15 cm, wide enough to span both palms of
#: every subject's holding pose (their centres 0.25-0.40 m apart).
BOX_HALF_M = (0.20, 0.12, 0.075)

# frames of the robot model used for the hands and the episode (left, right)
_FRAMES = (
    "l_hand_palm",
    "r_hand_palm",
    "l_elbow",
    "r_elbow",
    "l_shoulder_2",
    "r_shoulder_2",
)
_KP = {k: i for i, k in enumerate(KEYPOINTS)}
_J = {n: i for i, n in enumerate(JOINT_NAMES)}
_CUR = np.array([_J[c] for c in CURRENT_NAMES])
# box modes
_NONE, _HUMAN, _ROBOT, _TAKEN, _FALLING, _FLOOR = range(6)


class BenchError(ConfigError):
    """A bench setting, trial or action that cannot work (the message names it)."""


@dataclass(frozen=True)
class BenchConfig:
    """How the closed-loop bench runs (saved beside its results; :meth:`to_dict`).

    Example:
        >>> BenchConfig().rate_hz, BenchConfig().seconds["pick"]
        (10.0, 24.0)
        >>> BenchConfig.from_dict({"hold_s": 6.0}).hold_s
        6.0

    Attributes:
        rate_hz: the policies' rate (10 Hz, the paper's).
        seconds: trial length per behaviour (s); missing behaviours take :data:`DEFAULT_SECONDS`.
        cue_window_s: the human's cue is drawn uniformly in this interval (s from the start).
        difficulty: the synthetic world's knob for the subjects' operator response
            (:class:`~neme.synth.SynthConfig`).
        keypoint_noise_m, keypoint_bias_m, bias_time_s: pose-estimation noise of the human's
            keypoints: white noise, and a bias drifting with that time constant (m, m, s).
        joint_noise_rad: encoder noise of the measured joints.
        current_noise_scale: scale of the motor model's current noise (as the synthetic
            world's ``0.5 + difficulty``).
        max_joint_velocity, max_joint_acceleration: the joint controller's limits (rad/s,
            rad/s^2).
        control_substeps: joint controller (and currents) steps per policy step.
        max_walking: bounds of the forward, lateral (m/s) and yaw-rate (rad/s) commands.
        max_walking_acceleration: how fast the base follows the command (m/s^2, rad/s^2).
        shake_wait_s, shake_reach_m: how long an offered hand waits, how close a palm reaching
            out (0.2 m ahead of its shoulder, at most 0.15 m below it) must come.
        handover_timeout_s: how long the human offers the payload before keeping it.
        handover_reach_m: how far (horizontally) the human reaches to put the box on the palms.
        palm_tilt_deg: the palms must face up within this angle for the human to let go.
        release_palm_speed_m_s: and move slower than this (a person does not let go onto
            hands still on their way).
        place_speed_m_s: how fast the human moves the box.
        hold_s: how long the payload stays on the robot's hands before the human takes it back
            (``pick``; at least the protocol's 5 s).
        walk_follow_s, walk_follow_m: the robot must advance this far this soon after the
            beckon, or the human gives up.
        min_distance_m: the human steps back to stay this far ahead of the robot's root.
        payload: the box, the hands' mass and the simulation step (the hands' collision
            geometry is the robot description's).
        seed: the bench's seed (trials derive theirs from it in :func:`make_trials`).
    """

    rate_hz: float = 10.0
    seconds: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_SECONDS))
    cue_window_s: tuple[float, float] = (2.0, 4.0)
    difficulty: float = 1.0
    keypoint_noise_m: float = 0.02
    keypoint_bias_m: float = 0.015
    bias_time_s: float = 1.0
    joint_noise_rad: float = 2.0**-12
    current_noise_scale: float = 1.5
    max_joint_velocity: float = MAX_JOINT_VELOCITY
    max_joint_acceleration: float = MAX_JOINT_ACCELERATION
    control_substeps: int = 10
    max_walking: tuple[float, float, float] = (0.4, 0.2, 0.6)
    max_walking_acceleration: tuple[float, float, float] = (1.0, 1.0, 2.0)
    shake_wait_s: float = 3.0
    shake_reach_m: float = 0.4
    handover_timeout_s: float = 6.0
    handover_reach_m: float = 0.45
    palm_tilt_deg: float = 30.0
    release_palm_speed_m_s: float = 0.08
    place_speed_m_s: float = 0.5
    hold_s: float = 7.0
    walk_follow_s: float = 4.0
    walk_follow_m: float = 0.2
    min_distance_m: float = 0.6
    payload: PayloadConfig = field(default_factory=lambda: PayloadConfig(box_half_m=BOX_HALF_M))
    seed: int = 0

    def __post_init__(self) -> None:
        seconds = {**DEFAULT_SECONDS, **dict(self.seconds)}
        unknown = sorted(set(seconds) - set(BENCH_BEHAVIOURS))
        if unknown:
            raise BenchError(
                f"BenchConfig.seconds: unknown behaviour(s) {unknown}; "
                f"known: {', '.join(BENCH_BEHAVIOURS)}"
            )
        object.__setattr__(self, "seconds", seconds)
        for name in ("cue_window_s", "max_walking", "max_walking_acceleration"):
            object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))
        if isinstance(self.payload, Mapping):
            check_fields(PayloadConfig, self.payload, BenchError, "BenchConfig.payload")
            object.__setattr__(self, "payload", PayloadConfig(**self.payload))
        positive = [
            "rate_hz",
            "bias_time_s",
            "max_joint_velocity",
            "max_joint_acceleration",
            "shake_wait_s",
            "shake_reach_m",
            "handover_timeout_s",
            "handover_reach_m",
            "palm_tilt_deg",
            "place_speed_m_s",
            "hold_s",
            "walk_follow_s",
            "walk_follow_m",
            "min_distance_m",
        ]
        check_numbers(self, positive, BenchError)
        noise = ("keypoint_noise_m", "keypoint_bias_m", "joint_noise_rad")
        check_numbers(self, noise, BenchError, positive=False)
        if not 0.0 <= self.difficulty <= 1.5:
            raise BenchError(f"BenchConfig.difficulty must be in [0, 1.5], not {self.difficulty}")
        if int(self.control_substeps) != self.control_substeps or self.control_substeps < 1:
            raise BenchError(
                f"BenchConfig.control_substeps must be an integer >= 1, not {self.control_substeps}"
            )
        lo, hi = self.cue_window_s
        if len(self.cue_window_s) != 2 or not 0 <= lo <= hi:
            raise BenchError(f"BenchConfig.cue_window_s must be (lo, hi), 0 <= lo <= hi: {lo, hi}")
        for name in ("max_walking", "max_walking_acceleration"):
            v = np.asarray(getattr(self, name))
            if v.shape != (3,) or not np.all(np.isfinite(v) & (v >= 0)):
                raise BenchError(f"BenchConfig.{name} must be 3 numbers >= 0, not {v.tolist()}")
        for b, s in seconds.items():
            if not s * self.rate_hz >= 2:
                raise BenchError(f"BenchConfig.seconds[{b!r}] = {s} gives fewer than 2 frames")

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz

    def frames(self, behaviour: str) -> int:
        """Frames of a trial of ``behaviour``."""
        return int(round(self.seconds[behaviour] * self.rate_hz))

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["seconds"] = dict(self.seconds)
        for k, v in d.items():
            if isinstance(v, tuple):
                d[k] = list(v)
        d["payload"] = {k: list(v) if isinstance(v, tuple) else v for k, v in d["payload"].items()}
        return d

    @classmethod
    def from_dict(cls, d: Mapping) -> BenchConfig:
        """Inverse of :meth:`to_dict`; unknown keys are refused with the valid ones listed."""
        check_fields(cls, d, BenchError, "BenchConfig")
        kw = dict(d)
        if isinstance(kw.get("payload"), Mapping):
            p = dict(kw["payload"])
            check_fields(PayloadConfig, p, BenchError, "BenchConfig.payload")
            kw["payload"] = PayloadConfig(
                **{k: tuple(v) if isinstance(v, list) else v for k, v in p.items()}
            )
        return cls(**kw)


@dataclass(frozen=True)
class TrialSpec:
    """One trial to run: who cues, which behaviour, the trial's number and seed."""

    subject: Subject
    behaviour: str
    trial: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.behaviour not in BENCH_BEHAVIOURS:
            raise BenchError(
                f"trial behaviour {self.behaviour!r} is not one of {', '.join(BENCH_BEHAVIOURS)}"
            )


def make_trials(
    subjects: Sequence[Subject], behaviours: Sequence[str], trials: int = 10, seed: int = 0
) -> list[TrialSpec]:
    """``trials`` trials of every behaviour with every subject, each with its own seed.

    Example:
        >>> from neme.synth import draw_subject
        >>> [t.behaviour for t in make_trials([draw_subject(1, seed=0)], ["wave", "pick"], 2)]
        ['wave', 'wave', 'pick', 'pick']
    """
    out = []
    for s in subjects:
        for b in behaviours:
            for k in range(trials):
                ss = np.random.SeedSequence([int(seed), s.index, BENCH_BEHAVIOURS.index(b), k])
                out.append(TrialSpec(s, b, k, int(ss.generate_state(1)[0])))
    return out


def dataset_subjects(root, which: str | Sequence[str] = "test") -> list[Subject]:
    """Subjects of a synthetic dataset folder (``dataset.json``): those of the splits or the
    subject ids in ``which`` (e.g. ``"test"``, ``"test,val"``, ``["s03", "s07"]``).

    >>> # [s.id for s in dataset_subjects("data/demo")]          # the test split's
    >>> # ['s07', 's08']

    Raises:
        BenchError: the dataset was not made by the synthetic world, or ``which`` names no
            subject of it (the message lists the splits and subjects it has).
    """
    from neme.workspace import Workspace

    manifest = Workspace(root).manifest
    if manifest.synthetic is None:
        raise BenchError(
            f"{root}: the dataset has no synthetic section; draw subjects with "
            "neme.synth.draw_subject instead"
        )
    names = [w.strip() for w in (which.split(",") if isinstance(which, str) else which)]
    people = {s.get("id"): s for s in manifest.synthetic.subjects}
    wanted: list[str] = []
    for name in names:
        split = manifest.splits.get({"val": "validation"}.get(name, name))
        found = list(split) if split is not None else [name] if name in people else None
        if not found:
            raise BenchError(
                f"{root}: no subject {name!r}: the dataset has the splits "
                f"{', '.join(manifest.splits)} and the subjects {', '.join(map(str, people))}"
            )
        wanted += [w for w in found if w not in wanted]
    fields = {f.name for f in dataclasses.fields(Subject)}
    out = [
        Subject.from_dict({k: v for k, v in people[w].items() if k in fields})
        for w in wanted
        if w in people
    ]
    if not out:
        raise BenchError(f"{root}: no subject of {which!r} in the synthetic section")
    return sorted(out, key=lambda s: s.index)


@dataclass
class TrialPlan:
    """What the world knows of a trial before it runs.

    Attributes:
        spec: the trial.
        frames: T, its frame count at the bench's rate.
        cue_s: when the human cues (None: ``still``).
        onset_s: when the teleoperator would start to respond (cue + reaction delay).
        actions: (T, 24) the synthetic teleoperator's own response (21 joints + walking):
            what :class:`~neme.bench.policy.ReplayPolicy` replays.
        human: (T, 15, 3) the human's scripted keypoints in the trial's world frame, as if the
            robot responded as planned (before the human's reactions).
        offer_s: when the hand or payload is offered (None: neither).
        beckon_s: when the human beckons the robot to walk (None: never).
        takeback_after_s: how long the payload stays on the robot at least before the human
            takes it back (inf: never).
        takeback_s: when the scenario has the human take the payload back (the take-back is
            then, or ``takeback_after_s`` after the release if that is later; inf: never).
        hand: the side of the human's offered hand ("l" or "r").
        mass_kg: the payload's mass.
    """

    spec: TrialSpec
    frames: int
    cue_s: float | None
    onset_s: float | None
    actions: np.ndarray
    human: np.ndarray
    offer_s: float | None = None
    beckon_s: float | None = None
    takeback_after_s: float = np.inf
    hand: str = "r"
    mass_kg: float = 0.0
    takeback_s: float = np.inf

    @property
    def payload(self) -> bool:
        return self.spec.behaviour in ("pick", "pick_walk", "pick_still")


def _retime_hold(ev, new_hold: float):
    """``ev`` (a pick) with its take-back moved so that the payload is held ``new_hold`` s."""
    from neme.synth.trajectory import Keyframes

    ph = ev.phases
    shift = ph["handover"] + new_hold - ph["takeback"]
    if shift <= 0:
        return ev
    keys = Keyframes(ev.keys.poses[0], ev.keys.times[0])
    keys.times = [t + shift if t > ph["takeback"] else t for t in ev.keys.times]
    keys.poses = [p.copy() for p in ev.keys.poses]
    phases = {k: v + shift if v >= ph["takeback"] else v for k, v in ph.items()}
    labels = [(n, a, b + shift if b >= ph["takeback"] else b) for n, a, b in ev.labels]
    return dataclasses.replace(ev, keys=keys, phases=phases, labels=labels)


def plan_trial(spec: TrialSpec, config: BenchConfig = BenchConfig()) -> TrialPlan:
    """Plan one trial: the cue, the teleoperated response and the human's scripted motion.

    Example:
        >>> from neme.synth import draw_subject
        >>> plan = plan_trial(TrialSpec(draw_subject(1, seed=0), "wave", 0, 3))
        >>> plan.actions.shape, plan.human.shape, 2.0 <= plan.cue_s <= 4.0
        ((160, 24), (160, 15, 3), True)
    """
    from neme.synth import robot_motion as rm
    from neme.synth._robot import robot
    from neme.synth.config import LIMIT_MARGIN
    from neme.synth.human_motion import ROBOT_HEAD_Z_M, human_motion
    from neme.synth.scenario import Cue
    from neme.synth.session import _lag
    from neme.synth.trajectory import Keyframes, soft_limit

    s, b = spec.subject, spec.behaviour
    rate = config.rate_hz
    n = config.frames(b)
    t = np.arange(n) / rate
    rng = np.random.default_rng(
        np.random.SeedSequence([int(spec.seed), s.index, spec.trial, BENCH_BEHAVIOURS.index(b)])
    )
    synth = SynthConfig(difficulty=config.difficulty)
    rest = rm.rest_pose(s, rng, config.difficulty)
    kind = CUE_KIND[b]
    keys = Keyframes(rest, -1.0)
    events, walks, osc = [], [], []
    cue_s = onset = offer = beckon = None
    takeback_after, takeback_at, mass = np.inf, np.inf, 0.0
    if kind is not None:
        cue_s = float(rng.uniform(*config.cue_window_s))
        delay = float(
            np.clip(s.reaction_delay_s + s.delay_jitter_s * rng.standard_normal(), 0.3, 1.5)
        )
        ev = rm.realise_event(Cue(kind, round(delay, 4), int(rng.integers(2**31))), s, rest, synth)
        if kind in ("pick", "pick_chain"):
            # the operator holds long enough for the protocol's 5 s after a late release; a
            # standstill with the payload stands 3 s longer
            hold = config.hold_s + 1.5 + (3.0 if b == "pick_still" else 0.0)
            ev = _retime_hold(ev, max(hold, ev.phases["takeback"] - ev.phases["handover"]))
        onset = cue_s + delay
        keys.extend(ev.keys.shifted(onset))
        osc = [
            type(o)(o.t0 + onset, o.t1 + onset, o.ramp, o.freq, o.amp, o.phase, o.columns)
            for o in ev.oscillations
        ]
        walks = [w.shifted(onset) for w in ev.walks]
        events = [(onset, ev)]
        if kind == "shake":
            offer = cue_s + 0.7 * s.timing
        elif kind in ("pick", "pick_chain"):
            offer = cue_s + 0.6 * s.timing
            mass = float(ev.params["mass_kg"])
            # the human takes the payload back when the scenario says (the operator expects it
            # then), but never before it has been on the robot's hands for hold_s
            takeback_at = onset + ev.phases["takeback"]
            takeback_after = config.hold_s
        if kind == "walk":
            beckon = cue_s
        elif kind == "pick_chain":
            beckon = onset + ev.phases["walk"] - delay
    q = keys.evaluate(t)
    for o in osc:
        o.add_to(q, t)
    walking = rm.walking_command(t, walks, np.zeros(n))
    walking[:, 1:] = 0.0  # the operator walks straight at the human
    # the human, scripted for a robot that responds as planned (no pose-estimation noise: the
    # world adds the sensor's)
    human, head = human_motion(t, events, s, rng, SynthConfig(difficulty=0.0), walking[:, 0], rate)
    human = human.reshape(n, len(KEYPOINTS), 3)
    look = _lag(
        np.stack(
            [
                np.arctan2(head[:, 1], head[:, 0]),
                np.arctan2(head[:, 2] - ROBOT_HEAD_Z_M, np.hypot(head[:, 0], head[:, 1])),
            ],
            1,
        ),
        s.head_lag_s,
        rate,
    )
    q[:, _J["torso_yaw"]] += 0.15 * look[:, 0]
    q[:, _J["neck_yaw"]] += 0.8 * look[:, 0]
    q[:, _J["neck_pitch"]] += 0.7 * look[:, 1] - 0.05
    q[:, _J["camera_tilt"]] += 0.15 * look[:, 1]
    r = robot()
    q = soft_limit(q, r.joint_lower + LIMIT_MARGIN, r.joint_upper - LIMIT_MARGIN)
    # into the world frame: the nominal base walks forward with the planned command
    base_x = np.concatenate([[0.0], np.cumsum(walking[:-1, 0]) / rate])
    human = human + np.stack([base_x, np.zeros(n), np.full(n, ROOT_HEIGHT_M)], 1)[:, None, :]
    return TrialPlan(
        spec,
        n,
        cue_s,
        onset,
        np.concatenate([q, walking], axis=1),
        human,
        offer,
        beckon,
        float(takeback_after),
        s.handedness,
        mass,
        float(takeback_at),
    )


def _rot_z(yaw: np.ndarray) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    z, o = np.zeros_like(yaw), np.ones_like(yaw)
    return np.stack(
        [np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2
    )


def _yaw_quat(yaw: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], -1)


def _smooth(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (10.0 + x * (-15.0 + 6.0 * x))


class BenchWorld:
    """The closed-loop world of ``trials`` (all stepped together; module docstring).

    ``robot`` (a :class:`robot_model.RobotModel`) is the description moved by the joints and
    whose collision geometry holds the payload; default the embedded ergoCub (the same bench on
    every machine). A real description, e.g. ``load_ergocub("ergoCubSN002")``, brings its
    collision meshes.

    Example:
        >>> import numpy as np
        >>> from neme.evaluation.policies import ObservationSpec
        >>> from neme.synth import draw_subject
        >>> world = BenchWorld(make_trials([draw_subject(1, seed=0)], ["still"], 2),
        ...                    BenchConfig(seconds={"still": 1.0}))
        >>> world.reset(ObservationSpec("image2d")).shape
        (2, 59)
        >>> world.step(world.plans_actions(0)); world.frame
        1
    """

    def __init__(
        self, trials: Sequence[TrialSpec], config: BenchConfig = BenchConfig(), robot=None
    ) -> None:
        from neme.synth._robot import robot as synth_robot
        from robot_model import Kinematics, load_ergocub

        if not trials:
            raise BenchError("BenchWorld needs at least one trial")
        self.config = config
        self.trials = list(trials)
        self.n = len(self.trials)
        self.plans = [plan_trial(s, config) for s in self.trials]
        self.horizon = max(p.frames for p in self.plans)
        self._robot = synth_robot()
        self.lower, self.upper = self._robot.joint_lower, self._robot.joint_upper
        self._controller = JointController(
            config.rate_hz,
            config.control_substeps,
            self.lower,
            self.upper,
            config.max_joint_velocity,
            config.max_joint_acceleration,
        )
        # the description moved and collided: the embedded one unless given (a real one brings
        # its collision meshes to the payload's hands)
        self.robot = robot or load_ergocub(prefer_real=False, visuals=False)
        self.kin = Kinematics(self.robot, joint_names=JOINT_NAMES)
        self.motor = MotorModel()
        # the human's script, padded to the longest trial (n, H, 15, 3)
        self._script = np.stack(
            [
                np.concatenate([p.human, np.repeat(p.human[-1:], self.horizon - p.frames, 0)])
                for p in self.plans
            ]
        )
        nan = lambda v: np.nan if v is None else float(v)
        self._cue = np.array([nan(p.cue_s) for p in self.plans])
        self._offer = np.array([nan(p.offer_s) for p in self.plans])
        self._beckon = np.array([nan(p.beckon_s) for p in self.plans])
        self._takeback_after = np.array([p.takeback_after_s for p in self.plans])
        self._takeback_at = np.array([p.takeback_s for p in self.plans])
        self._mass = np.array([p.mass_kg for p in self.plans])
        self._payload = np.array([p.payload for p in self.plans])
        self._shake = np.array([p.spec.behaviour == "shake" for p in self.plans])
        self._hand = np.array([0 if p.hand == "l" else 1 for p in self.plans])
        self._height = np.array([p.spec.subject.height_m for p in self.plans])
        self.payload = PayloadWorld(self.n, config.payload, self.robot, active=self._payload)
        self.spec = None
        self.frame = 0

    # ------------------------------------------------------------------ state
    def plans_actions(self, frame: int) -> np.ndarray:
        """(n, 24) the planned teleoperated actions at ``frame`` (held after a trial's end)."""
        return np.stack([p.actions[min(frame, p.frames - 1)] for p in self.plans])

    def reset(self, observation) -> np.ndarray:
        """Start every trial (robot at its planned initial pose, still); returns the first
        observation (n, F) for ``observation`` (an :class:`ObservationSpec`)."""
        c, n = self.config, self.n
        self.spec = observation
        # one noise stream per trial: a trial's episode does not depend on what it is batched with
        self._rngs = [
            np.random.default_rng(np.random.SeedSequence([int(c.seed), int(p.spec.seed) % 2**32]))
            for p in self.plans
        ]
        self.frame = 0
        self.q = np.clip(self.plans_actions(0)[:, :21], self.lower, self.upper)
        self.qd = np.zeros((n, 21))
        self.base = np.zeros((n, 3))
        self.base_v = np.zeros((n, 3))
        self.kp_bias = c.keypoint_bias_m * self._noise((n, len(KEYPOINTS), 3))
        self.offset = np.zeros((n, 3))  # the human's own displacement from the script (world)
        self.box_mode = np.where(self._payload, _HUMAN, _NONE)
        self.box_pos = np.full((n, 3), np.nan)
        self.box_yaw = np.full(n, np.pi / 2)
        self.release_s = np.full(n, np.nan)
        self.contact_s = np.full(n, np.nan)
        self.withdraw_s = np.full(n, np.nan)
        self.kept_s = np.full(n, np.nan)
        self.followed = np.zeros(n, bool)
        self.gave_up_s = np.full(n, np.nan)
        self.beckon_x = np.zeros(n)
        self.events: list[list[tuple[float, str, str]]] = [[] for _ in range(n)]
        for i, p in enumerate(self.plans):
            if p.cue_s is not None:
                self.events[i].append((round(p.cue_s, 3), "cue", p.spec.behaviour))
        self._offered = np.zeros(n, bool)
        self._beckoned = np.zeros(n, bool)
        self._fk()
        self._human_now()
        held_on = np.flatnonzero(self._payload)
        self.box_pos[held_on] = self._hold_point()[held_on]
        self.payload.set_hands(self._hands)
        self.payload.park_box()
        if len(held_on):
            self.payload.place_box(
                self.box_pos[held_on], _yaw_quat(self.box_yaw[held_on]), trials=held_on
            )
        self._human_now()
        # currents: the filter starts settled on the first pose
        self._ba = signal.butter(2, CUTOFF_HZ, btype="low", fs=c.rate_hz * c.control_substeps)
        raw = self._raw_currents(self.q[:, None], self.qd[:, None], np.zeros(n))[:, 0]
        self._zi = signal.lfilter_zi(*self._ba)[:, None, None] * raw[None]
        self.currents = raw.copy()
        self._log: dict[str, list[np.ndarray]] = {
            k: []
            for k in (
                "joints",
                "actions",
                "base",
                "palms",
                "shoulders",
                "hands",
                "torso",
                "box",
                "held",
                "holds",
                "human",
                "box_quat",
                "currents",
            )
        }
        self._record_state()
        return self.observe()

    def _fk(self) -> None:
        """Palms, shoulders and the hand links of the current pose, in the world frame."""
        P = self.kin.poses(self.q, _FRAMES + HAND_LINKS)  # (n, 14, 4, 4) in root_link
        R = _rot_z(self.base[:, 2])  # (n, 3, 3)
        origin = np.concatenate([self.base[:, :2], np.full((self.n, 1), ROOT_HEIGHT_M)], 1)
        pos = np.einsum("nij,nfj->nfi", R, P[..., :3, 3]) + origin[:, None]
        rot = np.einsum("nij,nfjk->nfik", R, P[..., :3, :3])
        wrist = pos[:, 0:2]
        zf = rot[:, 0:2, :, 2]  # the hand extends along -z of the palm frame
        normal = np.stack([rot[:, 0, :, 1], -rot[:, 1, :, 1]], 1)  # palm normals: +y left, -y right
        along = -zf
        self.palms = wrist + PALM_CENTRE_M * along
        self._normal = normal
        self.shoulders = pos[:, 4:6]
        k = len(_FRAMES)
        self._hands = HandPoses(pos[:, k:], rot[:, k:])

    # ------------------------------------------------------------------ the human
    def _human_now(self) -> None:
        """The human's true keypoints at this frame (world), with the reactions applied."""
        k = min(self.frame, self.horizon - 1)
        h = self._script[:, k] + self.offset[:, None, :]
        t = self.frame * self.config.dt
        # the withdrawn hand hangs from the shoulder
        w = _smooth((t - self.withdraw_s) / 0.8)
        w = np.where(np.isnan(w), 0.0, w)
        if np.any(w > 0):
            idx = np.flatnonzero(w > 0)
            for side, (sh, el, wr) in enumerate(((2, 4, 6), (3, 5, 7))):
                sel = idx[self._hand[idx] == side]
                if len(sel) == 0:
                    continue
                H = self._height[sel][:, None]
                elbow = h[sel, sh] + H * np.array([0.02, 0.0, -0.17])
                wrist = elbow + H * np.array([0.04, 0.0, -0.15])
                ww = w[sel][:, None]
                h[sel, el] = (1 - ww) * h[sel, el] + ww * elbow
                h[sel, wr] = (1 - ww) * h[sel, wr] + ww * wrist
        # a human holding the box holds it by its sides
        holds = np.isin(self.box_mode, (_HUMAN, _TAKEN)) & np.all(np.isfinite(self.box_pos), 1)
        if np.any(holds):
            idx = np.flatnonzero(holds)
            hx = self.config.payload.box_half_m[0] + 0.02
            axis = np.stack([np.cos(self.box_yaw[idx]), np.sin(self.box_yaw[idx]), 0 * idx], 1)
            for (sh, el, wr), sign in (((2, 4, 6), 1.0), ((3, 5, 7), -1.0)):
                left_of_box = self.box_pos[idx] + sign * hx * axis
                # the side of the box nearer each shoulder
                right_of_box = self.box_pos[idx] - sign * hx * axis
                near = np.where(
                    (
                        np.linalg.norm(left_of_box - h[idx, sh], axis=1)
                        <= np.linalg.norm(right_of_box - h[idx, sh], axis=1)
                    )[:, None],
                    left_of_box,
                    right_of_box,
                )
                h[idx, wr] = near
                h[idx, el] = 0.5 * (h[idx, sh] + near) + np.array([0.0, 0.0, -0.1])
        self.human = h

    def _hold_point(self) -> np.ndarray:
        """Where the human holds the box: between the scripted hands, frozen once offered
        (the human keeps offering) and carried along with the body."""
        k = min(self.frame, self.horizon - 1)
        t = self.frame * self.config.dt
        mid = 0.5 * (self._script[:, k, 6] + self._script[:, k, 7])
        ko = np.clip(
            np.round(np.nan_to_num(self._offer, nan=1e9) * self.config.rate_hz).astype(int),
            0,
            self.horizon - 1,
        )
        rows = np.arange(self.n)
        mid_o = 0.5 * (self._script[rows, ko, 6] + self._script[rows, ko, 7])
        pelvis = self._script[:, k, 14] - self._script[rows, ko, 14]
        after = t >= np.nan_to_num(self._offer, nan=np.inf)
        point = np.where(after[:, None], mid_o + pelvis, mid) + self.offset
        point[:, 2] += 0.05
        return point

    def _event(self, i: int, name: str, detail: str = "") -> None:
        self.events[i].append((round(self.frame * self.config.dt, 3), name, detail))

    def _react(self, palm_v: np.ndarray) -> None:
        """The human's reactions at the current frame (after the robot moved)."""
        c = self.config
        t = self.frame * c.dt
        # offers
        for i in np.flatnonzero(~self._offered & (t >= np.nan_to_num(self._offer, nan=np.inf))):
            self._offered[i] = True
            self._event(i, "offered", "payload" if self._payload[i] else "hand")
        # handshake: contact, or the hand is withdrawn
        h = self.human
        wr = np.where(self._hand[:, None] == 0, h[:, 6], h[:, 7])
        heading = np.stack([np.cos(self.base[:, 2]), np.sin(self.base[:, 2])], 1)
        ahead = np.einsum("nsi,ni->ns", (self.palms - self.shoulders)[..., :2], heading)
        gap = np.linalg.norm(self.palms - wr[:, None], axis=2)
        # a palm reaching out (0.2 m ahead of its shoulder, at most 0.15 m below it) near the hand
        raised = self.palms[..., 2] >= self.shoulders[..., 2] - 0.15
        dist = np.min(np.where((ahead >= 0.2) & raised, gap, np.inf), axis=1)
        waiting = self._shake & self._offered & np.isnan(self.contact_s) & np.isnan(self.withdraw_s)
        for i in np.flatnonzero(waiting & (dist <= c.shake_reach_m)):
            self.contact_s[i] = t
            self._event(i, "contact", f"palm {dist[i]:.3f} m from the hand")
        waiting &= np.isnan(self.contact_s)
        for i in np.flatnonzero(waiting & (t >= self._offer + c.shake_wait_s)):
            self.withdraw_s[i] = t
            self._event(i, "withdrew", f"no palm within {c.shake_reach_m} m")
        # walk: beckon, follow or give up; never let the robot walk into the human
        for i in np.flatnonzero(~self._beckoned & (t >= np.nan_to_num(self._beckon, nan=np.inf))):
            self._beckoned[i] = True
            self.beckon_x[i] = self.base[i, 0]
            self._event(i, "beckoned")
        judging = self._beckoned & ~self.followed & np.isnan(self.gave_up_s)
        adv = self.base[:, 0] - self.beckon_x
        for i in np.flatnonzero(judging & (adv >= c.walk_follow_m)):
            self.followed[i] = True
            self._event(i, "followed", f"the robot advanced {adv[i]:.2f} m")
        for i in np.flatnonzero(judging & ~self.followed & (t >= self._beckon + c.walk_follow_s)):
            self.gave_up_s[i] = t
            k = int(round(self._beckon[i] * c.rate_hz))
            self._gave_up_at = getattr(self, "_gave_up_at", {})
            self._gave_up_at[i] = self._script[i, min(k, self.horizon - 1), 14, 0]
            self._event(i, "gave_up", "the robot did not follow")
        k = min(self.frame, self.horizon - 1)
        for i in np.flatnonzero(np.isfinite(self.gave_up_s)):
            target = self._gave_up_at[i] - self._script[i, k, 14, 0]  # back where it beckoned
            step = np.clip(target - self.offset[i, 0], -0.5 * c.dt, 0.5 * c.dt)
            self.offset[i, 0] += step
        pelvis_x = self._script[:, k, 14, 0] + self.offset[:, 0]
        self.offset[:, 0] += np.maximum(self.base[:, 0] + c.min_distance_m - pelvis_x, 0.0)
        # the payload
        if np.any(self._payload):
            self._react_payload(t, palm_v)

    def _react_payload(self, t: float, palm_v: np.ndarray) -> None:
        c = self.config
        pc = c.payload
        hold = self._hold_point()
        mid = self.palms.mean(1)
        line = self.palms[:, 0] - self.palms[:, 1]
        sep = np.linalg.norm(line[:, :2], axis=1)
        up = np.min(self._normal[..., 2], axis=1)
        level = np.abs(self.palms[:, 0, 2] - self.palms[:, 1, 2]) < 0.05
        reach = np.linalg.norm((mid - hold)[:, :2], axis=1)
        ready = (
            (up >= np.cos(np.radians(c.palm_tilt_deg)))
            & level
            & (sep <= 2 * pc.box_half_m[0] + 0.04)  # palm centres at most 2 cm beyond its ends
            & (reach <= c.handover_reach_m)
            & (np.linalg.norm(palm_v, axis=-1).max(axis=1) <= c.release_palm_speed_m_s)
        )
        yaw_line = np.arctan2(line[:, 1], line[:, 0])
        target = mid.copy()
        target[:, 2] = self.palms[..., 2].max(1) + self.payload.box_on_palms_m + 0.003
        step = c.place_speed_m_s * c.dt
        human = np.flatnonzero(self.box_mode == _HUMAN)
        offering = human[self._offered[human] & np.isnan(self.kept_s[human])]
        placing = offering[ready[offering]]
        goal = hold.copy()
        goal[placing] = target[placing]
        yaw_goal = np.full(self.n, np.pi / 2)
        yaw_goal[placing] = yaw_line[placing]
        moving = np.flatnonzero(np.isin(self.box_mode, (_HUMAN, _TAKEN)))
        prev = self.box_pos.copy()
        d = goal[moving] - self.box_pos[moving]
        norm = np.linalg.norm(d, axis=1, keepdims=True)
        self.box_pos[moving] += d * np.minimum(1.0, step / np.maximum(norm, 1e-9))
        self.box_yaw[moving] += np.clip(
            yaw_goal[moving] - self.box_yaw[moving], -0.5 * c.dt * 3, 0.5 * c.dt * 3
        )
        release = placing[np.linalg.norm(self.box_pos[placing] - target[placing], axis=1) < 0.01]
        for i in offering:
            if i not in release and t >= self._offer[i] + c.handover_timeout_s:
                self.kept_s[i] = t
                self.box_mode[i] = _TAKEN
                self._event(i, "kept", "the robot's palms never came under the payload")
        # the box on the robot's hands: taken back after the hold, or fallen
        robot = np.flatnonzero(self.box_mode == _ROBOT)
        box = self.payload.box_position()
        held = self.payload.held()
        for i in robot:
            lowest = self.palms[i, :, 2].min()
            if box[i, 2] < lowest - pc.fallen_m:
                self.box_mode[i] = _FALLING
                self._event(i, "dropped", "the payload fell off the hands")
            elif held[i] and t >= max(
                self._takeback_at[i], self.release_s[i] + self._takeback_after[i]
            ):
                self.box_mode[i] = _TAKEN
                self.box_pos[i] = box[i]
                self._event(i, "took_back", "after the hold")
        for i in np.flatnonzero((self.box_mode == _FALLING) & (box[:, 2] <= pc.box_half_m[2])):
            self.box_mode[i] = _FLOOR
            self.box_pos[i] = [box[i, 0], box[i, 1], pc.box_half_m[2]]
            self.payload.park_box(np.array([i]))
        kin = np.flatnonzero(np.isin(self.box_mode, (_HUMAN, _TAKEN)))
        if len(kin):
            v = (
                self.box_pos[kin] - np.where(np.isfinite(prev[kin]), prev[kin], self.box_pos[kin])
            ) / c.dt
            self.payload.place_box(self.box_pos[kin], _yaw_quat(self.box_yaw[kin]), v, trials=kin)
        for i in release:
            self.box_mode[i] = _ROBOT
            self.release_s[i] = t
            self.payload.place_box(
                self.box_pos[i : i + 1],
                _yaw_quat(self.box_yaw[i : i + 1]),
                palm_v[i : i + 1].mean(1),
                trials=np.array([i]),
            )
            self._event(i, "released", "both palms under the payload")

    # ------------------------------------------------------------------ the robot
    def _raw_currents(self, q: np.ndarray, qd: np.ndarray, payload_kg: np.ndarray) -> np.ndarray:
        """Unfiltered motor currents (n, S, 8) of poses (n, S, 21) and velocities."""
        n, S = q.shape[:2]
        tau = self._robot.gravity_torques(q.reshape(-1, 21), np.repeat(payload_kg, S)).reshape(
            n, S, 8
        )
        v = qd[..., _CUR]
        m = self.motor
        i = tau / (m.per_motor("gear_ratio") * m.per_motor("torque_constant"))
        i = i + m.per_motor("viscous") * v + m.per_motor("coulomb") * np.tanh(v / 0.02)
        return i + m.noise_a * self.config.current_noise_scale * self._noise(i.shape)

    def _noise(self, shape: tuple[int, ...]) -> np.ndarray:
        """Standard normal noise of ``shape`` (n, ...), each trial's from its own stream."""
        return np.stack([g.standard_normal(shape[1:]) for g in self._rngs])

    def step(self, actions: np.ndarray) -> None:
        """Apply ``actions`` (n, 24) for one step: joints, base, payload physics, the human."""
        c = self.config
        a = np.asarray(actions, dtype=float)
        if a.shape != (self.n, 24):
            raise BenchError(f"actions must have shape ({self.n}, 24), not {a.shape}")
        if not np.all(np.isfinite(a)):
            raise BenchError("actions hold NaN or infinite values")
        self._log["actions"].append(a.copy())
        self.q, self.qd, qs, vs = self._controller.step(self.q, self.qd, a[:, :21])
        # walking: clip, rate-limit, integrate
        cmd = np.clip(a[:, 21:], -np.array(c.max_walking), np.array(c.max_walking))
        acc = np.array(c.max_walking_acceleration) * c.dt
        self.base_v = self.base_v + np.clip(cmd - self.base_v, -acc, acc)
        yaw = self.base[:, 2]
        f, lat, w = self.base_v.T
        self.base = self.base + c.dt * np.stack(
            [f * np.cos(yaw) - lat * np.sin(yaw), f * np.sin(yaw) + lat * np.cos(yaw), w], 1
        )
        # the hands, then the physics
        old_palms = self.palms.copy()
        self._fk()
        palm_v = (self.palms - old_palms) / c.dt
        self.payload.step(self._hands, c.dt, free=np.isin(self.box_mode, (_ROBOT, _FALLING)))
        # currents at the controller's rate, the payload that rests on the hands
        touch = self.payload.touching().sum(1) / 2.0
        on_robot = np.isin(self.box_mode, (_ROBOT,))
        payload_kg = np.where(on_robot, self._mass * touch, 0.0)
        raw = self._raw_currents(qs.transpose(1, 0, 2), vs.transpose(1, 0, 2), payload_kg)
        y, self._zi = signal.lfilter(*self._ba, raw.transpose(1, 0, 2), axis=0, zi=self._zi)
        self.currents = y[-1]
        self.frame += 1
        self._human_now()
        self._react(palm_v)
        self._human_now()
        self._record_state()

    def _record_state(self) -> None:
        log = self._log
        log["joints"].append(self.q.copy())
        log["base"].append(self.base.copy())
        log["palms"].append(self.palms.copy())
        log["shoulders"].append(self.shoulders.copy())
        log["hands"].append(self.human[:, 6:8].copy())
        log["torso"].append(0.5 * (self.human[:, 1] + self.human[:, 14]))
        box = np.full((self.n, 3), np.nan)
        phys = np.isin(self.box_mode, (_ROBOT, _FALLING))
        box[phys] = self.payload.box_position()[phys]
        kin = np.isin(self.box_mode, (_HUMAN, _TAKEN, _FLOOR))
        box[kin] = self.box_pos[kin]
        log["box"].append(box)
        quat = np.full((self.n, 4), np.nan)
        quat[phys] = self.payload.box_quat()[phys]
        quat[kin] = _yaw_quat(self.box_yaw[kin])  # carried level, or lying on the floor
        quat[~np.isfinite(box).all(axis=1)] = np.nan
        log["box_quat"].append(quat)
        log["human"].append(self.human.copy())
        log["currents"].append(self.currents.copy())
        log["held"].append(self.payload.held() & (self.box_mode == _ROBOT))
        log["holds"].append(np.isin(self.box_mode, (_HUMAN, _TAKEN)))

    # ------------------------------------------------------------------ observations
    def observe(self) -> np.ndarray:
        """The policies' observation (n, F) of the current frame (module docstring)."""
        from neme.evaluation.policies.observations import project_keypoints

        spec, c = self.spec, self.config
        if spec is None:
            raise BenchError("call BenchWorld.reset(observation) before observe()")
        decay = np.exp(-c.dt / c.bias_time_s)
        self.kp_bias = decay * self.kp_bias + np.sqrt(
            1 - decay**2
        ) * c.keypoint_bias_m * self._noise(self.kp_bias.shape)
        origin = np.concatenate([self.base[:, :2], np.full((self.n, 1), ROOT_HEIGHT_M)], 1)
        R = _rot_z(self.base[:, 2])
        local = np.einsum("nji,nkj->nki", R, self.human - origin[:, None])  # R^T (p - o)
        local = local + self.kp_bias + c.keypoint_noise_m * self._noise(local.shape)
        local = local[:, [_KP[k] for k in spec.keypoints]]
        human = local if spec.variant == "full" else project_keypoints(local, spec)
        parts = [human.reshape(self.n, -1)]
        for ch in spec.proprioception:
            if ch == "joints":
                parts.append(self.q + c.joint_noise_rad * self._noise(self.q.shape))
            else:
                parts.append(self.currents.copy())
        return np.concatenate(parts, axis=1)

    # ------------------------------------------------------------------ running
    def run(self, policy, progress: bool = False) -> list[Episode]:
        """Run every trial to its end with ``policy`` (:mod:`neme.bench.policy`); one
        :class:`Episode` per trial, in the order of the trials."""
        from tqdm.auto import tqdm

        window = int(policy.window)
        obs = self.reset(policy.observation)
        policy.reset(self.n, self.config.seed, trials=self.plans)
        buf = np.repeat(obs[:, None], window, axis=1)
        for k in tqdm(range(self.horizon), desc="bench", unit="step", disable=not progress):
            act = np.asarray(policy.act(buf), dtype=float)
            if k == self.horizon - 1:
                self._log["actions"].append(act.reshape(self.n, 24).copy())
                break
            self.step(act)
            buf = np.concatenate([buf[:, 1:], self.observe()[:, None]], axis=1)
        return self.episodes()

    def episodes(self) -> list[Episode]:
        """The episodes recorded so far (each cut to its trial's length)."""
        L = {k: np.stack(v, 1) for k, v in self._log.items() if v}
        out = []
        frames = min(len(self._log["joints"]), len(self._log["actions"]))
        for i, p in enumerate(self.plans):
            T = min(p.frames, frames)
            offered = [e[0] for e in self.events[i] if e[1] == "offered"]
            out.append(
                Episode(
                    behaviour=p.spec.behaviour,
                    subject=p.spec.subject.id,
                    trial=p.spec.trial,
                    seed=p.spec.seed,
                    t=np.arange(T) * self.config.dt,
                    cue_s=p.cue_s,
                    joints=L["joints"][i, :T],
                    actions=L["actions"][i, :T],
                    base=L["base"][i, :T],
                    palms=L["palms"][i, :T],
                    shoulders=L["shoulders"][i, :T],
                    human_hands=L["hands"][i, :T],
                    human_torso=L["torso"][i, :T],
                    box=L["box"][i, :T],
                    held=L["held"][i, :T],
                    human_holds=L["holds"][i, :T],
                    offered_s=offered[0] if offered else None,
                    events=[e for e in self.events[i] if e[0] < T * self.config.dt],
                    human_keypoints=L["human"][i, :T],
                    box_quat=L["box_quat"][i, :T],
                    currents=L["currents"][i, :T],
                )
            )
        return out
