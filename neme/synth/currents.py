"""Arm motor currents from the physics: gravity torque (+ payload) through a motor model.

Example:
    >>> import numpy as np
    >>> from neme.synth.currents import MotorModel, motor_currents
    >>> tau = np.tile([-6.9, 2.9, -0.7, 2.2, -6.9, 2.9, -0.7, 2.2], (300, 1))
    >>> i = motor_currents(tau, np.zeros((300, 8)), rng=np.random.default_rng(0), rate_hz=100.0)
    >>> bool(np.all(np.sign(i[-1]) == np.sign(tau[-1])))
    True

The current of each of the 8 arm motors (shoulder pitch, roll, yaw and elbow of each arm) is

    i = tau / (gear * k_t) + b * qdot + c * tanh(qdot / 0.02) + noise

with ``tau`` the joint's gravity torque for the pose and the payload held (Pinocchio RNEA,
through ``robot_model``), ``b`` and ``c`` viscous and Coulomb friction expressed as current, and
white Gaussian noise; then the logger's data preparation: a causal 2nd-order Butterworth
low-pass at 3 Hz (``scipy.signal.butter`` + ``lfilter``, initial state at the first sample).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

CUTOFF_HZ = 3.0


@dataclass(frozen=True)
class MotorModel:
    """Per-motor constants (order of :data:`neme.recording.CURRENT_NAMES` within one arm)."""

    gear_ratio: tuple[float, float, float, float] = (100.0, 100.0, 100.0, 100.0)
    torque_constant: tuple[float, float, float, float] = (0.111, 0.111, 0.111, 0.111)  # N m / A
    viscous: tuple[float, float, float, float] = (0.08, 0.07, 0.05, 0.05)  # A / (rad/s)
    coulomb: tuple[float, float, float, float] = (0.05, 0.04, 0.035, 0.035)  # A
    noise_a: float = 0.03  # A, before filtering

    def per_motor(self, name: str) -> np.ndarray:
        return np.tile(np.asarray(getattr(self, name), float), 2)


def lowpass(
    x: np.ndarray,
    rate_hz: float,
    cutoff_hz: float = CUTOFF_HZ,
    zi: np.ndarray | None = None,
    *,
    return_state: bool = False,
):
    """Causal 2nd-order Butterworth low-pass along axis 0, started in steady state.

    ``zi``: the filter's state after the samples before ``x`` (to filter a signal block by
    block); ``return_state``: return ``(y, state after x)``, the state for the next block.
    """
    b, a = signal.butter(2, cutoff_hz, btype="low", fs=rate_hz)
    if zi is None:
        zi = signal.lfilter_zi(b, a)[:, None] * x[:1]
    y, zf = signal.lfilter(b, a, x, axis=0, zi=zi)
    return (y, zf) if return_state else y


def motor_currents(
    torques: np.ndarray,
    velocities: np.ndarray,
    *,
    rng: np.random.Generator,
    rate_hz: float,
    motor: MotorModel = MotorModel(),
    noise_scale: float = 1.0,
    filtered: bool = True,
) -> np.ndarray:
    """Currents [A] (T, 8) from joint torques [N m] and joint velocities [rad/s] (T, 8)."""
    k = motor.per_motor("gear_ratio") * motor.per_motor("torque_constant")
    i = torques / k
    i = i + motor.per_motor("viscous") * velocities
    i = i + motor.per_motor("coulomb") * np.tanh(velocities / 0.02)
    i = i + motor.noise_a * noise_scale * rng.standard_normal(i.shape)
    return lowpass(i, rate_hz) if filtered else i
