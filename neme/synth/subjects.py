"""Subjects: the people (and their operator's habits) that make one session differ from another.

Example:
    >>> from neme.synth import SynthConfig, draw_subject
    >>> s = draw_subject(3, seed=0, config=SynthConfig())
    >>> s.id, s.handedness in ("l", "r"), 0.3 <= s.reaction_delay_s <= 1.5
    ('s03', True, True)

A :class:`Subject` is a frozen dataclass drawn from ``(seed, index)`` only, so subject ``s03``
is the same person in every dataset with that seed whatever the number of subjects. Each style
field is the population mean plus a deviation scaled by the config's :attr:`SynthConfig.spread`
(subject variability grows with difficulty), clipped to a plausible range.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from neme.errors import ConfigError
from neme.fields import check_fields
from neme.synth.config import SynthConfig


@dataclass(frozen=True)
class Subject:
    """One subject's style. Times in s, speeds in m/s, angles in rad, frequencies in Hz.

    The robot's side of the style is the operator's habit in that session (the robot is
    teleoperated): how fast and how wide it moves, which arm greets, how high it holds.
    """

    id: str
    index: int
    height_m: float  # the human's height (skeleton scale)
    handedness: str  # "r" or "l": the hand the human offers, the robot shakes/waves with
    speed: float  # robot motion speed factor (1 = population mean)
    amplitude: float  # robot gesture amplitude factor
    reaction_delay_s: float  # mean delay from the human's cue to the robot's response
    delay_jitter_s: float  # std of that delay from event to event
    wave_both_arms: float  # probability that the robot waves with both arms
    wave_freq_hz: float  # robot wave frequency
    wave_height: float  # 0 low .. 1 high (shoulder roll / pitch of the wave pose)
    human_wave_freq_hz: float  # the human's own wave frequency
    shake_freq_hz: float  # handshake oscillation frequency
    shake_amp_rad: float  # handshake oscillation amplitude (shoulder pitch)
    hold_height: float  # 0 low .. 1 high: how the payload is held
    hold_time_s: float  # mean time the payload is held before it is taken back
    walk_speed: float  # mean forward walking command [m/s]
    walk_duration_s: float  # mean cruise time of a walk
    arm_swing_rad: float  # arm swing while walking
    idle_sway: float  # idle sway of the human and of the operator (1 = mean)
    distance_m: float  # preferred distance of the human in front of the robot
    lateral_range_m: float  # how far left/right the human wanders
    gesture_scale: float  # the human's gesture amplitude factor
    timing: float  # duration factor of gestures and holds (>1 slower)
    head_lag_s: float  # time constant of the head following the human
    ready_habit: float  # propensity to keep the arms half-raised when idle
    rest_arm: float  # 0 arms hanging .. 1 forearms forward: the operator's rest posture
    fidget: float  # how much the operator fidgets while idle (1 = mean)
    wave_axis: float  # 0 side-to-side (shoulder yaw) .. 1 fore-aft (pitch/elbow) wave
    hold_close: float  # 0 payload held out in front .. 1 held low, close to the body
    swing_habit: float  # probability that the arms swing while walking (else held)
    shake_height: float  # 0 low, straight arm .. 1 high, bent forearm (wave-like) handshake

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> Subject:
        """Inverse of :meth:`to_dict`; unknown keys are refused with the valid ones listed."""
        check_fields(cls, d, ConfigError)
        return cls(**d)


# field: (mean, deviation at spread 1, lower, upper)
_STYLE: dict[str, tuple[float, float, float, float]] = {
    "height_m": (1.74, 0.09, 1.52, 1.98),
    "speed": (1.0, 0.22, 0.6, 1.45),
    "amplitude": (1.0, 0.22, 0.55, 1.45),
    "reaction_delay_s": (0.8, 0.3, 0.3, 1.5),
    "delay_jitter_s": (0.12, 0.05, 0.03, 0.3),
    "wave_both_arms": (0.5, 0.35, 0.0, 1.0),
    "wave_freq_hz": (1.3, 0.22, 1.0, 1.9),
    "wave_height": (0.55, 0.35, 0.0, 1.0),
    "human_wave_freq_hz": (1.9, 0.3, 1.3, 2.6),
    "shake_freq_hz": (1.8, 0.3, 1.2, 2.5),
    "shake_amp_rad": (0.07, 0.025, 0.03, 0.13),
    "hold_height": (0.5, 0.35, 0.0, 1.0),
    "hold_time_s": (4.0, 1.0, 2.5, 6.0),
    "walk_speed": (0.22, 0.06, 0.1, 0.35),
    "walk_duration_s": (6.0, 2.0, 3.0, 10.0),
    "arm_swing_rad": (0.12, 0.05, 0.03, 0.22),
    "idle_sway": (1.0, 0.3, 0.4, 1.8),
    "distance_m": (1.35, 0.18, 1.0, 1.7),
    "lateral_range_m": (0.6, 0.25, 0.25, 1.0),
    "gesture_scale": (1.0, 0.15, 0.7, 1.3),
    "timing": (1.0, 0.18, 0.65, 1.45),
    "head_lag_s": (0.4, 0.12, 0.2, 0.7),
    "ready_habit": (0.5, 0.3, 0.0, 1.0),
    "rest_arm": (0.35, 0.35, 0.0, 1.0),
    "fidget": (1.0, 0.45, 0.2, 2.2),
    "wave_axis": (0.3, 0.3, 0.0, 1.0),
    "hold_close": (0.45, 0.3, 0.0, 1.0),
    "swing_habit": (0.6, 0.3, 0.0, 1.0),
    "shake_height": (0.3, 0.3, 0.0, 1.0),
}


def draw_subject(index: int, *, seed: int, config: SynthConfig = SynthConfig()) -> Subject:
    """Subject number ``index`` (``s01`` is index 1) of the population drawn from ``seed``."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7919, int(index)]))
    spread = config.spread
    values = {}
    for name, (mean, dev, lo, hi) in _STYLE.items():
        u = rng.standard_normal()
        values[name] = float(np.clip(mean + dev * spread * u, lo, hi))
    handed = "r" if rng.random() < 0.8 else "l"
    return Subject(
        id=f"s{index:02d}",
        index=int(index),
        handedness=handed,
        **{k: round(v, 4) for k, v in values.items()},
    )


def draw_subjects(n: int, *, seed: int, config: SynthConfig = SynthConfig()) -> list[Subject]:
    """Subjects ``s01 .. s<n>``."""
    return [draw_subject(i, seed=seed, config=config) for i in range(1, n + 1)]


def split_subjects(
    subjects: list[Subject],
    *,
    seed: int,
    fractions: tuple[float, float, float] = (0.625, 0.125, 0.25),
) -> dict[str, list[str]]:
    """Disjoint train / validation / test subject ids (at least one in validation and test).

    With 8 subjects and the default fractions: 5 / 1 / 2.
    """
    n = len(subjects)
    if n < 3:
        raise ConfigError(f"need at least 3 subjects for train/validation/test splits, got {n}")
    n_test = max(1, int(round(n * fractions[2])))
    n_val = max(1, int(round(n * fractions[1])))
    if n - n_test - n_val < 1:
        n_val, n_test = 1, 1
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 104729]))
    order = [subjects[i].id for i in rng.permutation(n)]
    test = sorted(order[:n_test])
    val = sorted(order[n_test : n_test + n_val])
    train = sorted(order[n_test + n_val :])
    return {"train": train, "validation": val, "test": test}
