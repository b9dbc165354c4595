"""The configuration of the synthetic world: :class:`SynthConfig` and the physical bounds.

Example:
    >>> from neme.synth import SynthConfig
    >>> SynthConfig().difficulty
    0.5
    >>> SynthConfig(difficulty=0.9).scaled(0.2, 0.4)   # a quantity that grows with difficulty
    0.38

The one knob is ``difficulty`` (0 = easy, 1 = hard; values up to 1.5 are accepted). It scales,
together and monotonically:

- **subject variability**: how far each subject's style is drawn from the population mean
  (spread ``0.4 + 1.2 * difficulty``);
- **confusable behaviours**: the probability that the operator keeps the arms half-raised in a
  "ready" pose while the robot is still or walks (still vs pick_still, walk vs pick_walk), how
  low the payload is held (pick_still closer to rest), how much a one-arm wave looks like a
  handshake (lower, more forward arm; a larger handshake oscillation);
- **ambiguous partial transitions**: aborted cues (the human starts a gesture, the robot starts
  to respond and gives up: labelled ``still``), ``aborted_per_hour * difficulty / 0.5`` of them;
- **noise**: skeleton keypoint noise, the operator's tremor in the joints, current noise.

The default (0.5) keeps every behaviour recognisable from the robot's trajectory while making
the pairs named in the paper (still/pick_still, walk/pick_walk) and shake/one-arm wave overlap
in part; raise it (0.8-1.2) to bring a classifier on unseen subjects down towards 65-85 %.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Mapping

#: Design bounds of the generated joint motion at 100 Hz (finite differences), in rad/s and
#: rad/s^2; every transition and oscillation is sized to stay below them.
MAX_JOINT_VELOCITY = 2.5
MAX_JOINT_ACCELERATION = 25.0
#: Margin kept from every joint limit [rad].
LIMIT_MARGIN = 0.03

#: Fixed epoch of the synthetic clock: 2026-01-01T00:00:00Z (no wall-clock time anywhere).
EPOCH_S = 1767225600.0
EPOCH_ISO = "2026-01-01T00:00:00Z"

#: Default events per hour of interaction, per scenario kind. ``pick`` is a pick whose payload
#: the human takes back; ``pick_chain`` is pick -> pick_walk -> pick_still (each chain is also
#: one pick event); ``aborted`` cues are labelled still and scale with difficulty.
DEFAULT_EVENTS_PER_HOUR: Mapping[str, float] = {
    "wave": 45.0, "shake": 45.0, "pick": 28.0, "pick_chain": 15.0, "walk": 30.0, "aborted": 20.0,
}


@dataclass(frozen=True)
class SynthConfig:
    """How the synthetic world is generated (saved in ``dataset.json``).

    ``difficulty`` is the knob (see the module docstring); ``rate_hz`` the logger's rate;
    ``events_per_hour`` the scenario mix; ``sessions_per_subject`` how many recordings each
    subject gets (the minutes are split evenly); ``split`` the subject counts per split as
    fractions (train, validation, test), at least one subject in validation and test.
    """

    difficulty: float = 0.5
    rate_hz: float = 100.0
    events_per_hour: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_EVENTS_PER_HOUR))
    sessions_per_subject: int = 1
    split: tuple[float, float, float] = (0.625, 0.125, 0.25)
    robot: str = "ergoCubSN001"
    gravity_rate_hz: float = 25.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.difficulty <= 1.5:
            raise ValueError(f"SynthConfig.difficulty must be in [0, 1.5], got {self.difficulty}")
        if self.rate_hz <= 0:
            raise ValueError(f"SynthConfig.rate_hz must be positive, got {self.rate_hz}")
        unknown = set(self.events_per_hour) - set(DEFAULT_EVENTS_PER_HOUR)
        if unknown:
            raise ValueError(f"SynthConfig.events_per_hour: unknown kinds {sorted(unknown)}; "
                             f"known: {sorted(DEFAULT_EVENTS_PER_HOUR)}")
        if self.sessions_per_subject < 1:
            raise ValueError("SynthConfig.sessions_per_subject must be >= 1")

    def scaled(self, at_zero: float, at_one: float) -> float:
        """A quantity interpolated linearly in difficulty (``at_zero`` at 0, ``at_one`` at 1)."""
        return round(at_zero + (at_one - at_zero) * self.difficulty, 12)

    @property
    def spread(self) -> float:
        """Subject variability: the scale of style deviations from the population mean."""
        return 0.4 + 1.2 * self.difficulty

    def rate(self, kind: str) -> float:
        """Events per hour of a scenario kind (aborted cues scale with difficulty)."""
        r = float({**DEFAULT_EVENTS_PER_HOUR, **self.events_per_hour}[kind])
        return r * self.difficulty / 0.5 if kind == "aborted" else r

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["events_per_hour"] = dict(self.events_per_hour)
        d["split"] = list(self.split)
        return d

    @classmethod
    def from_dict(cls, d: Mapping) -> "SynthConfig":
        known = {f.name for f in dataclasses.fields(cls)}
        kw = {k: v for k, v in d.items() if k in known}
        if "split" in kw:
            kw["split"] = tuple(kw["split"])
        return cls(**kw)
