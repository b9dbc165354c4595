"""The behaviour vocabulary: the seven ergoCub HRI behaviours of the paper.

Example:
    >>> from neme.behaviours import BEHAVIOURS, behaviour
    >>> [b.name for b in BEHAVIOURS]
    ['wave', 'shake', 'pick', 'walk', 'pick_walk', 'still', 'pick_still']
    >>> behaviour("shake").hotkey
    '2'

Ids are positions in :data:`BEHAVIOURS` and are the class indices NeME is trained on; colours
and hotkeys are what the app draws and listens to.
"""

from __future__ import annotations

from dataclasses import dataclass

from neme.errors import NemeError


@dataclass(frozen=True)
class Behaviour:
    """One behaviour: its class id, short name, display label, colour, hotkey and meaning."""

    id: int
    name: str
    label: str
    colour: str
    hotkey: str
    description: str


BEHAVIOURS: tuple[Behaviour, ...] = (
    Behaviour(
        0,
        "wave",
        "Handwave",
        "#1f77b4",
        "1",
        "The human greets waving; the robot greets back raising one or both arms.",
    ),
    Behaviour(
        1,
        "shake",
        "Handshake",
        "#ff7f0e",
        "2",
        "The human offers a hand; the robot moves one hand to shake it.",
    ),
    Behaviour(
        2,
        "pick",
        "Payload reception",
        "#2ca02c",
        "3",
        "The human offers a payload; the robot extends both arms, receives and holds it.",
    ),
    Behaviour(
        3,
        "walk",
        "Walk",
        "#d62728",
        "4",
        "The human draws back beckoning; the robot walks to follow.",
    ),
    Behaviour(
        4,
        "pick_walk",
        "Pick + walk",
        "#9467bd",
        "5",
        "The robot walks towards the human while balancing the payload.",
    ),
    Behaviour(
        5,
        "still",
        "Standstill",
        "#7f7f7f",
        "6",
        "No cue: the robot stands still and follows the human with its head.",
    ),
    Behaviour(
        6,
        "pick_still",
        "Pick + still",
        "#8c564b",
        "7",
        "After pick + walk, the robot stands still holding the payload.",
    ),
)

NAMES: tuple[str, ...] = tuple(b.name for b in BEHAVIOURS)
_BY_NAME = {b.name: b for b in BEHAVIOURS}
_BY_HOTKEY = {b.hotkey: b for b in BEHAVIOURS}


class UnknownBehaviourError(NemeError, ValueError):
    """A behaviour name that is not in the vocabulary."""


def behaviour(name: str) -> Behaviour:
    """The behaviour called ``name`` (e.g. ``"pick_walk"``).

    Raises:
        UnknownBehaviourError: naming the known behaviours.
    """
    try:
        return _BY_NAME[name]
    except KeyError:
        raise UnknownBehaviourError(
            f"unknown behaviour {name!r}; known behaviours: {', '.join(NAMES)}"
        ) from None


def behaviour_id(name: str) -> int:
    """The class id of the behaviour called ``name``."""
    return behaviour(name).id


def by_hotkey(key: str) -> Behaviour | None:
    """The behaviour bound to keyboard key ``key`` ("1".."7"), or None."""
    return _BY_HOTKEY.get(key)
