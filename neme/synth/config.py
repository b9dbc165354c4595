"""The configuration of the synthetic world: :class:`SynthConfig` and the physical bounds.

Example:
    >>> from neme.synth import SynthConfig
    >>> SynthConfig().difficulty
    1.0
    >>> SynthConfig(difficulty=0.9).scaled(0.2, 0.4)   # a quantity that grows with difficulty
    0.38

The one knob is ``difficulty`` (0 = easy, 1 = the paper's regime and the default; values up to
1.5 are accepted). It scales, together and monotonically:

- **subject / operator variability**: how far each subject's style is drawn from the population
  mean (spread ``0.4 + 1.2 * difficulty``): rest posture (arms hanging .. forearms forward),
  gesture heights and amplitudes, speeds, one vs two arms, the wave's axis, how the payload is
  held, arm swing or not while walking; plus a per-session deviation of the rest pose;
- **confusable behaviours**: still vs pick_still (the payload held low and close to the body,
  lowered towards the operator's idle "ready" arms in pick_still; arms half-raised while idle),
  walk vs pick_walk (arms held, not swinging, or half-raised in some walks; the payload carried
  lower in some pick_walks), shake vs one-arm wave (fore-aft waves with the shoulder pitch and
  elbow oscillating like a handshake, handshakes with a higher, bent, wave-like arm; partial,
  smaller waves and shakes);
- **idle motion**: the operator's fidgets while still (:meth:`fidgets_per_min`: adjusting an
  arm, half-started gestures, a hand moving while talking, forearms briefly forward) and
  aborted cues (the robot starts to respond and gives up: labelled ``still``),
  ``aborted_per_hour * difficulty / 0.5`` of them;
- **ambiguous transitions**: label boundaries as a human annotator puts them
  (:meth:`annotation_s`: onsets marked at the human's cue, before the robot moves, a bias per
  session and a jitter per boundary of a few hundred ms; walk labels only grow, so the walking
  command stays inside them);
- **noise**: skeleton keypoint noise, the operator's tremor in the joints, current noise.

The default (1.0) is calibrated with ``scripts/probe_difficulty.py``: a small LSTM at L = 32
on the 24-dim action, trained on the train subjects, scores about 70-80 % accuracy on the unseen
test subjects (the paper's LSTM: 72 %), with the confusions where the paper has them; 0.5 is
about 85-90 %, 0 close to separable. See ``data/README.md`` for the measured table.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field

from neme.errors import ConfigError
from neme.fields import check_fields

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
    "wave": 45.0,
    "shake": 45.0,
    "pick": 28.0,
    "pick_chain": 15.0,
    "walk": 30.0,
    "aborted": 20.0,
}


@dataclass(frozen=True)
class SynthConfig:
    """How the synthetic world is generated (saved in ``dataset.json``).

    ``difficulty`` is the knob (see the module docstring); ``rate_hz`` the logger's rate;
    ``events_per_hour`` the scenario mix; ``sessions_per_subject`` how many recordings each
    subject gets (the minutes are split evenly); ``split`` the subject counts per split as
    fractions (train, validation, test), at least one subject in validation and test.
    """

    difficulty: float = field(
        default=1.0, metadata={"help": "0 (easy) .. 1 (the paper's regime) .. 1.5 (harder)"}
    )
    rate_hz: float = 100.0
    events_per_hour: Mapping[str, float] = field(
        default_factory=lambda: dict(DEFAULT_EVENTS_PER_HOUR)
    )
    sessions_per_subject: int = 1
    split: tuple[float, float, float] = (0.625, 0.125, 0.25)
    robot: str = "ergoCubSN001"
    gravity_rate_hz: float = 25.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.difficulty <= 1.5:
            raise ConfigError(f"SynthConfig.difficulty must be in [0, 1.5], got {self.difficulty}")
        if self.rate_hz <= 0:
            raise ConfigError(f"SynthConfig.rate_hz must be positive, got {self.rate_hz}")
        unknown = set(self.events_per_hour) - set(DEFAULT_EVENTS_PER_HOUR)
        if unknown:
            raise ConfigError(
                f"SynthConfig.events_per_hour: unknown kinds {sorted(unknown)}; "
                f"known: {sorted(DEFAULT_EVENTS_PER_HOUR)}"
            )
        if self.sessions_per_subject < 1:
            raise ConfigError("SynthConfig.sessions_per_subject must be >= 1")

    def scaled(self, at_zero: float, at_one: float) -> float:
        """A quantity interpolated linearly in difficulty (``at_zero`` at 0, ``at_one`` at 1)."""
        return round(at_zero + (at_one - at_zero) * self.difficulty, 12)

    @property
    def spread(self) -> float:
        """Subject variability: the scale of style deviations from the population mean."""
        return 0.4 + 1.2 * self.difficulty

    def annotation_s(self) -> tuple[float, float, float]:
        """Label boundary noise [s]: the mean lead of the annotated onsets (annotators mark the
        human's cue, before the robot moves), the std of an annotator's per-session bias, and
        the std per boundary."""
        return self.scaled(0.0, 0.8), self.scaled(0.0, 0.6), self.scaled(0.05, 0.45)

    def fidgets_per_min(self) -> float:
        """The operator's idle fidgets per minute of still (times ``Subject.fidget``)."""
        return self.scaled(0.3, 5.0)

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
    def from_dict(cls, d: Mapping) -> SynthConfig:
        """Inverse of :meth:`to_dict`; unknown keys are refused with the valid ones listed."""
        check_fields(cls, d, ConfigError)
        kw = dict(d)
        if "split" in kw:
            kw["split"] = tuple(kw["split"])
        return cls(**kw)
