"""The closed-loop bench: policies deployed in the simulated HRI world, the payload simulated by
MuJoCo, each trial refereed by the paper's success protocol.

Example:
    >>> from neme.bench import PayloadWorld
    >>> PayloadWorld(n_trials=3).n
    3
"""

from neme.bench.payload import HandPoses, PayloadConfig, PayloadWorld, hands_to_box_m

__all__ = ["HandPoses", "PayloadConfig", "PayloadWorld", "hands_to_box_m"]
