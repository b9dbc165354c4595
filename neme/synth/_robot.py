"""The robot model as the synthetic world needs it: joint limits and arm gravity torques.

Private: the synthetic world talks to ``robot_model`` only through :func:`robot`, which loads
the project's embedded ergoCub description (always that one, even where a real description is
installed, so that a seed gives the same bytes on every machine) and its batched
``Kinematics.gravity_torques`` (RNEA-equivalent closed form; the payload split over the two
palms).
"""

from __future__ import annotations

import functools

import numpy as np

from neme.recording import CURRENT_NAMES, JOINT_NAMES, LEG_JOINT_NAMES


class RobotAdapter:
    """Joint limits (for :data:`JOINT_NAMES` and :data:`LEG_JOINT_NAMES`) and gravity torques."""

    def __init__(self) -> None:
        from robot_model import Kinematics, load_ergocub

        robot = load_ergocub(prefer_real=False, visuals=False)
        self.source = f"{robot.name} ({robot.source})"
        self.model = robot.model
        self._kin = Kinematics(robot, joint_names=JOINT_NAMES)
        model = robot.model
        lo, hi = model.lowerPositionLimit, model.upperPositionLimit

        def idx(name: str) -> int:
            return model.joints[model.getJointId(name)].idx_q

        self.joint_lower = np.array([lo[idx(n)] for n in JOINT_NAMES])
        self.joint_upper = np.array([hi[idx(n)] for n in JOINT_NAMES])
        self.leg_lower = np.array([lo[idx(n)] for n in LEG_JOINT_NAMES])
        self.leg_upper = np.array([hi[idx(n)] for n in LEG_JOINT_NAMES])

    def gravity_torques(self, q: np.ndarray, payload_kg: np.ndarray) -> np.ndarray:
        """Torques [N m] holding the arms at ``q`` (T, 21) with ``payload_kg`` (T,): (T, 8)."""
        return np.asarray(
            self._kin.gravity_torques(
                np.asarray(q, float), np.asarray(payload_kg, float), joints=CURRENT_NAMES
            ),
            float,
        )


@functools.lru_cache(maxsize=1)
def robot() -> RobotAdapter:
    """The process-wide robot adapter (loaded once per process)."""
    return RobotAdapter()
