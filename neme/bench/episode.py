"""One closed-loop trial as the bench recorded it: what the referee judges and what is replayed.

Example:
    >>> import numpy as np
    >>> ep = Episode.still(behaviour="still", seconds=2.0)
    >>> ep.frames, ep.rate_hz, ep.cue_s is None
    (20, 10.0, True)

Frames are at the policies' rate (10 Hz), ``t`` in seconds from the trial's start. Positions are
in the trial's world frame: x forward from the robot's initial root frame, y to its left, z up
(metres); the human stands ahead along +x. Everything the referee reads is here, so that it
judges from the task's geometry and physics alone, never from NeME or the world's labels.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from neme.errors import NemeError

__all__ = ["BENCH_BEHAVIOURS", "Episode", "EpisodeError"]

#: The behaviours a trial can ask for (the paper's protocol: wave, shake, pick, still, and the
#: payload-and-walk ones).
BENCH_BEHAVIOURS: tuple[str, ...] = (
    "wave",
    "shake",
    "pick",
    "walk",
    "still",
    "pick_walk",
    "pick_still",
)


class EpisodeError(NemeError, ValueError):
    """An episode whose arrays do not fit together (the message names the array and shape)."""


@dataclass
class Episode:
    """One trial, frame by frame (T frames at ``rate_hz``).

    Attributes:
        behaviour: the behaviour asked for (one of :data:`BENCH_BEHAVIOURS`).
        subject, trial, seed: who gave the cue, the trial's number, its seed.
        t: (T,) seconds from the trial's start.
        cue_s: when the human gave the cue (None: a standstill trial, no cue).
        joints: (T, 21) the robot's measured joint positions (rad), XBG order.
        actions: (T, 24) what the policy commanded (21 joint targets + 3 walking commands).
        base: (T, 3) the robot's root on the floor: x, y (m) and yaw (rad).
        palms: (T, 2, 3) the left and right palm centres (m), from the measured pose.
        shoulders: (T, 2, 3) the left and right shoulder centres (m).
        human_hands: (T, 2, 3) the human's left and right hands (m).
        human_torso: (T, 3) the human's torso centre (m).
        box: (T, 3) the payload's centre (m), NaN where no payload is in play.
        held: (T,) the payload rests on both robot hands (from the physics).
        human_holds: (T,) the human holds the payload.
        offered_s: when the human offered a hand or the payload (None if never).
        events: (time s, name, detail) of what happened (the human withdrew, let go, ...).
        human_keypoints: (T, K, 3) the human's whole skeleton (m; K = 15, the names of
            :data:`neme.synth.human_motion.KEYPOINTS`), for a replay; None if not recorded.
        box_quat: (T, 4) the payload's orientation (w, x, y, z), NaN where ``box`` is; None if
            not recorded.
        currents: (T, 8) the arm motor currents (A, :data:`neme.recording.CURRENT_NAMES`) the
            policy observed; None if not recorded.
    """

    behaviour: str
    subject: str
    trial: int
    seed: int
    t: np.ndarray
    cue_s: float | None
    joints: np.ndarray
    actions: np.ndarray
    base: np.ndarray
    palms: np.ndarray
    shoulders: np.ndarray
    human_hands: np.ndarray
    human_torso: np.ndarray
    box: np.ndarray
    held: np.ndarray
    human_holds: np.ndarray
    offered_s: float | None = None
    events: list[tuple[float, str, str]] = field(default_factory=list)
    human_keypoints: np.ndarray | None = None
    box_quat: np.ndarray | None = None
    currents: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.behaviour not in BENCH_BEHAVIOURS:
            raise EpisodeError(
                f"episode behaviour {self.behaviour!r} is not one of {', '.join(BENCH_BEHAVIOURS)}"
            )
        n = len(self.t)
        shapes = {
            "joints": (n, 21),
            "actions": (n, 24),
            "base": (n, 3),
            "palms": (n, 2, 3),
            "shoulders": (n, 2, 3),
            "human_hands": (n, 2, 3),
            "human_torso": (n, 3),
            "box": (n, 3),
            "held": (n,),
            "human_holds": (n,),
        }
        for name, shape in shapes.items():
            a = np.asarray(getattr(self, name))
            if a.shape != shape:
                raise EpisodeError(f"Episode.{name} must have shape {shape}, not {a.shape}")
            setattr(
                self, name, a.astype(bool) if name in ("held", "human_holds") else a.astype(float)
            )
        for name, shape in (("box_quat", (n, 4)), ("currents", (n, 8))):
            a = getattr(self, name)
            if a is not None:
                a = np.asarray(a, dtype=float)
                if a.shape != shape:
                    raise EpisodeError(f"Episode.{name} must have shape {shape}, not {a.shape}")
                setattr(self, name, a)
        if self.human_keypoints is not None:
            kp = np.asarray(self.human_keypoints, dtype=float)
            if kp.ndim != 3 or kp.shape[0] != n or kp.shape[2] != 3 or kp.shape[1] < 1:
                raise EpisodeError(
                    f"Episode.human_keypoints must have shape ({n}, K, 3), not {kp.shape}"
                )
            self.human_keypoints = kp
        self.t = np.asarray(self.t, dtype=float)
        if n < 2 or np.any(np.diff(self.t) <= 0):
            raise EpisodeError("Episode.t must hold at least 2 increasing times")

    @property
    def frames(self) -> int:
        return len(self.t)

    @property
    def rate_hz(self) -> float:
        return float(round(1.0 / np.median(np.diff(self.t)), 6))

    @classmethod
    def still(
        cls, behaviour: str = "still", seconds: float = 10.0, rate_hz: float = 10.0
    ) -> Episode:
        """A robot at rest in front of a person who does nothing (for examples and tests)."""
        n = int(round(seconds * rate_hz))
        t = np.arange(n) / rate_hz
        rep = lambda v: np.broadcast_to(np.asarray(v, dtype=float), (n, *np.shape(v))).copy()
        return cls(
            behaviour=behaviour,
            subject="s00",
            trial=0,
            seed=0,
            t=t,
            cue_s=None,
            joints=np.zeros((n, 21)),
            actions=np.zeros((n, 24)),
            base=np.zeros((n, 3)),
            palms=rep([[0.05, 0.25, 0.75], [0.05, -0.25, 0.75]]),
            shoulders=rep([[0.0, 0.18, 1.25], [0.0, -0.18, 1.25]]),
            human_hands=rep([[1.3, 0.25, 0.9], [1.3, -0.25, 0.9]]),
            human_torso=rep([1.5, 0.0, 1.2]),
            box=np.full((n, 3), np.nan),
            held=np.zeros(n, dtype=bool),
            human_holds=np.zeros(n, dtype=bool),
        )
