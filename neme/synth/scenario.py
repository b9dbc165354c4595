"""The scenario of a session: which cues the human gives, in which order, and when.

Example:
    >>> import numpy as np
    >>> from neme.synth import SynthConfig, draw_subject
    >>> from neme.synth.scenario import plan_cues
    >>> cues = plan_cues(draw_subject(1, seed=0), minutes=10, rng=np.random.default_rng(0),
    ...                  config=SynthConfig())
    >>> sorted({c.kind for c in cues}) == ['aborted', 'pick', 'pick_chain', 'shake', 'walk', 'wave']
    True

A cue kind is one of ``wave``, ``shake``, ``pick`` (hand-over, hold, take back), ``pick_chain``
(hand-over, then the human signals walk: pick -> pick_walk -> pick_still, then takes the
payload back), ``walk`` and ``aborted`` (a cue started and given up: labelled still). The
number of each kind is ``events_per_hour * minutes / 60`` rounded stochastically, at least one
of each kind in sessions of 5 minutes or more (so every behaviour appears), in a random order.
The still periods between events are placed by :func:`place_events` once the events' own
durations are known.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from neme.synth.config import SynthConfig
from neme.synth.subjects import Subject

KINDS = ("wave", "shake", "pick", "pick_chain", "walk", "aborted")

#: Shortest still period between two events (the human walks into position during it) [s].
MIN_GAP_S = 4.0


@dataclass(frozen=True)
class Cue:
    """One cue: its kind, the robot's reaction delay to it, and a seed for its details."""

    kind: str
    delay_s: float
    seed: int


def plan_cues(
    subject: Subject, *, minutes: float, rng: np.random.Generator, config: SynthConfig
) -> list[Cue]:
    """The ordered cues of a session of ``minutes`` with ``subject``."""
    hours = minutes / 60.0
    kinds: list[str] = []
    for kind in KINDS:
        expected = config.rate(kind) * hours
        n = int(np.floor(expected + rng.random()))
        if minutes >= 5.0 and (kind != "aborted" or config.difficulty > 0):
            n = max(n, 1)
        kinds += [kind] * n
    order = rng.permutation(len(kinds))
    cues = []
    for i in order:
        delay = float(
            np.clip(
                subject.reaction_delay_s + subject.delay_jitter_s * rng.standard_normal(), 0.3, 1.5
            )
        )
        cues.append(Cue(kinds[i], round(delay, 4), int(rng.integers(2**31))))
    return cues


def place_events(
    durations: list[float],
    leads: list[float],
    total_s: float,
    rng: np.random.Generator,
    rate_hz: float,
) -> tuple[list[int], list[int]]:
    """Onset frames of events of the given ``durations`` in a session of ``total_s``.

    Every gap before an event is at least ``max(MIN_GAP_S, lead + 1)``; the remaining still
    time is shared at random (Dirichlet). Events that do not fit are dropped (the last ones
    first). Returns ``(kept indices, onset frames)``.
    """
    keep = list(range(len(durations)))

    def need(ix: list[int]) -> float:
        return sum(durations[i] + max(MIN_GAP_S, leads[i] + 1.0) for i in ix) + MIN_GAP_S

    while keep and need(keep) > total_s:
        keep.pop()
    spare = total_s - need(keep)
    shares = rng.dirichlet(np.full(len(keep) + 1, 1.5)) * spare if keep else np.array([spare])
    onsets = []
    t = 0.0
    for j, i in enumerate(keep):
        t += max(MIN_GAP_S, leads[i] + 1.0) + shares[j]
        frame = int(round(t * rate_hz))
        onsets.append(frame)
        t = frame / rate_hz + durations[i]
    return keep, onsets
