"""The robot's side of an autoregressive offline rollout: joint controller and motor currents.

Example:
    >>> import numpy as np
    >>> from neme.evaluation.policies.feedback import JointController
    >>> limits = dict(lower=np.full(2, -3.0), upper=np.full(2, 3.0))
    >>> ctl = JointController(rate_hz=10.0, substeps=10, **limits)
    >>> q, qd, _, _ = ctl.step(np.zeros(2), np.zeros(2), np.array([0.1, 2.0]))
    >>> q.round(3).tolist()   # from rest, 25 rad/s^2 allow about 0.13 rad in one 0.1 s step
    [0.099, 0.138]

When a policy's rollout is fed back (:func:`neme.evaluation.policies.rollout.autoregressive_rollout`),
the joints and currents the policy observes are those the robot would have under its own
commands, as on the closed-loop bench (:mod:`neme.bench.world`, whose joint law this is):

- the 21 joint targets of each action are clamped to the joint limits and tracked by a joint
  controller at ``substeps`` x the policy's rate with velocity and acceleration limits
  (:data:`~neme.synth.config.MAX_JOINT_VELOCITY`, :data:`~neme.synth.config.MAX_JOINT_ACCELERATION`):
  at each sub-step the velocity moves (by at most ``a_max h``) towards the fastest velocity
  from which the target can still be reached without overshoot,
  ``sign(e) min(v_max, sqrt(2 a_max |e|), |e| / h)``;
- the 8 arm motor currents come from those poses and velocities through the synthetic world's
  motor model (:func:`neme.synth.currents.motor_currents`: gravity torque of the arm pose,
  :class:`~neme.synth.currents.MotorModel` friction, then the 3 Hz 2nd-order Butterworth
  low-pass started in steady state) at the controller's rate, sampled at each frame's last
  sub-step. Offline there is no payload physics and no sensor noise: the payload is 0 kg and
  the motor model's noise is off, so a rollout is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from neme.recording import CURRENT_NAMES, JOINT_NAMES
from neme.synth.config import MAX_JOINT_ACCELERATION, MAX_JOINT_VELOCITY
from neme.synth.currents import MotorModel, lowpass, motor_currents

__all__ = ["JointController", "MotorCurrents"]

_CUR = np.array([JOINT_NAMES.index(c) for c in CURRENT_NAMES])


@dataclass(frozen=True)
class JointController:
    """Velocity- and acceleration-limited tracking of joint targets (module docstring).

    Attributes:
        rate_hz: the policy's rate (one :meth:`step` per frame).
        substeps: controller steps per frame (the bench's default, 10).
        lower, upper: joint limits (rad), one per joint.
        max_velocity, max_acceleration: rad/s, rad/s^2.
    """

    rate_hz: float
    substeps: int
    lower: np.ndarray
    upper: np.ndarray
    max_velocity: float = MAX_JOINT_VELOCITY
    max_acceleration: float = MAX_JOINT_ACCELERATION

    @classmethod
    def synthetic(cls, rate_hz: float = 10.0, substeps: int = 10) -> JointController:
        """The controller of the synthetic robot: its joint limits, the synthetic world's bounds."""
        from neme.synth._robot import robot

        r = robot()
        return cls(rate_hz, substeps, r.joint_lower, r.joint_upper)

    def step(
        self, q: np.ndarray, qd: np.ndarray, target: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One frame towards ``target`` from ``(q, qd)`` (``(..., n)`` joints: one robot or a
        batch): the new ``(q, qd)`` and the poses and velocities of every sub-step,
        ``(substeps, ..., n)`` each."""
        h = 1.0 / (self.rate_hz * self.substeps)
        vmax, amax = self.max_velocity, self.max_acceleration
        target = np.clip(target, self.lower, self.upper)
        qs, vs = np.empty((self.substeps, *np.shape(q))), np.empty((self.substeps, *np.shape(q)))
        for k in range(self.substeps):
            e = target - q
            v_des = np.sign(e) * np.minimum.reduce(
                [np.full_like(e, vmax), np.sqrt(2 * amax * np.abs(e)), np.abs(e) / h]
            )
            qd = qd + np.clip(v_des - qd, -amax * h, amax * h)
            q_new = q + qd * h
            at_limit = (q_new < self.lower) | (q_new > self.upper)
            q = np.clip(q_new, self.lower, self.upper)
            qd = np.where(at_limit, 0.0, qd)
            qs[k], vs[k] = q, qd
        return q, qd, qs, vs


@dataclass
class MotorCurrents:
    """The filtered arm currents of a joint trajectory that grows block by block.

    :meth:`extend` adds the sub-step poses and velocities of some frames and returns those
    frames' currents: the unfiltered model (:func:`~neme.synth.currents.motor_currents`,
    ``filtered=False``, noise off), then the low-pass (:func:`~neme.synth.currents.lowpass`)
    carrying its state from block to block, started in steady state on the first sample.
    ``rate_hz`` is the sub-steps' rate.
    """

    rate_hz: float
    motor: MotorModel = field(default_factory=MotorModel)
    _state: np.ndarray | None = field(default=None, init=False, repr=False)

    def extend(self, poses: np.ndarray, velocities: np.ndarray, per_frame: int) -> np.ndarray:
        """Currents (F, 8) of F frames given their (F * per_frame, 21) sub-step poses and
        velocities (each frame's current is its last sub-step's)."""
        from neme.synth._robot import robot

        raw = motor_currents(
            robot().gravity_torques(poses, np.zeros(len(poses))),
            velocities[:, _CUR],
            rng=np.random.default_rng(0),
            rate_hz=self.rate_hz,
            motor=self.motor,
            noise_scale=0.0,
            filtered=False,
        )
        y, self._state = lowpass(raw, self.rate_hz, zi=self._state, return_state=True)
        return y[per_frame - 1 :: per_frame]
