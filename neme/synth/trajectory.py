"""Smooth trajectory primitives, vectorised over frames: key poses, oscillations, noise.

Example:
    >>> import numpy as np
    >>> from neme.synth.trajectory import Keyframes, min_jerk_duration
    >>> kf = Keyframes(np.zeros(2))
    >>> kf.move(1.0, 1.0, np.array([1.0, -1.0]))   # returns the arrival time
    2.0
    >>> t = np.arange(0, 3, 0.01)
    >>> q = kf.evaluate(t)
    >>> q[0].tolist(), q[-1].tolist()
    ([0.0, 0.0], [1.0, -1.0])

Between two consecutive key poses the motion is a minimum-jerk polynomial (zero velocity and
acceleration at both ends), so a sequence of holds and moves is C2-smooth. Its peak velocity
is ``1.875 * delta / T`` and peak acceleration ``5.774 * delta / T**2``: :func:`min_jerk_duration`
picks ``T`` so both stay below given bounds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

_PEAK_V = 1.875
_PEAK_A = 5.7735


def smoothstep(s: np.ndarray) -> np.ndarray:
    """The minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 on s clipped to [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def min_jerk_duration(
    delta: float | np.ndarray, v_max: float, a_max: float, at_least: float = 0.0
) -> float:
    """The shortest minimum-jerk duration moving by ``delta`` within ``v_max`` and ``a_max``."""
    d = float(np.max(np.abs(delta))) if np.size(delta) else 0.0
    return max(at_least, _PEAK_V * d / v_max, float(np.sqrt(_PEAK_A * d / a_max)), 1e-3)


def envelope(
    t: np.ndarray, t0: float, t1: float, ramp_in: float, ramp_out: float | None = None
) -> np.ndarray:
    """1 inside ``[t0 + ramp_in, t1 - ramp_out]``, 0 outside ``[t0, t1]``, minimum-jerk ramps."""
    ramp_out = ramp_in if ramp_out is None else ramp_out
    up = smoothstep((t - t0) / max(ramp_in, 1e-6))
    down = smoothstep((t1 - t) / max(ramp_out, 1e-6))
    return up * down


class Keyframes:
    """A piecewise minimum-jerk trajectory through key poses (D values each).

    Start at ``initial`` at time ``-inf``; :meth:`move` holds the current pose until ``t`` and
    then moves to ``pose`` in ``duration`` seconds; :meth:`hold_until` just holds.
    """

    def __init__(self, initial: np.ndarray, t0: float = 0.0) -> None:
        self.times: list[float] = [float(t0)]
        self.poses: list[np.ndarray] = [np.asarray(initial, float).copy()]

    @property
    def pose(self) -> np.ndarray:
        return self.poses[-1]

    @property
    def end(self) -> float:
        return self.times[-1]

    def hold_until(self, t: float) -> None:
        if t > self.times[-1] + 1e-9:
            self.times.append(float(t))
            self.poses.append(self.poses[-1].copy())

    def move(self, t: float, duration: float, pose: np.ndarray) -> float:
        """Hold until ``t`` (or now, if later), then move to ``pose``; returns the arrival time."""
        self.hold_until(t)
        start = self.times[-1]
        self.times.append(start + float(duration))
        self.poses.append(np.asarray(pose, float).copy())
        return self.times[-1]

    def shifted(self, offset: float) -> Keyframes:
        k = Keyframes(self.poses[0])
        k.times = [t + offset for t in self.times]
        k.poses = [p.copy() for p in self.poses]
        return k

    def extend(self, other: Keyframes) -> None:
        """Append ``other``'s key poses (which must start at or after this one's end)."""
        for t, p in zip(other.times, other.poses):
            if t > self.times[-1] + 1e-9:
                self.times.append(t)
                self.poses.append(p.copy())

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        """The trajectory at times ``t`` (N,), as (N, D)."""
        times = np.asarray(self.times)
        poses = np.stack(self.poses)
        if len(times) == 1:
            return np.repeat(poses[:1], len(t), axis=0)
        i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
        span = times[i + 1] - times[i]
        b = smoothstep((t - times[i]) / span)
        return poses[i] + (poses[i + 1] - poses[i]) * b[:, None]


@dataclass(frozen=True)
class Oscillation:
    """``amp * sin(2 pi freq (t - t0) + phase)`` under an :func:`envelope` on ``[t0, t1]``.

    ``amp`` and ``phase`` are per column (D,); ``columns`` the indices they add to.
    """

    t0: float
    t1: float
    ramp: float
    freq: float
    amp: np.ndarray
    phase: np.ndarray
    columns: tuple[int, ...]

    def add_to(self, out: np.ndarray, t: np.ndarray) -> None:
        lo, hi = np.searchsorted(t, [self.t0, self.t1])
        if hi <= lo:
            return
        tt = t[lo:hi]
        env = envelope(tt, self.t0, self.t1, self.ramp)
        arg = 2.0 * np.pi * self.freq * (tt - self.t0)
        out[lo:hi, list(self.columns)] += (
            env[:, None] * self.amp * np.sin(arg[:, None] + self.phase)
        )


def capped_amplitude(amp: float, freq: float, v_max: float, a_max: float) -> float:
    """The largest amplitude <= ``amp`` whose sinusoid at ``freq`` stays within both bounds."""
    w = 2.0 * np.pi * freq
    return float(min(amp, v_max / w, a_max / (w * w)))


def smooth_noise(
    rng: np.random.Generator,
    n: int,
    d: int,
    std: float | np.ndarray,
    timescale_s: float,
    rate_hz: float,
) -> np.ndarray:
    """Gaussian noise low-passed with a Gaussian kernel of ``timescale_s`` (unit variance * std).

    Generated at a coarse rate and smoothed, so its derivatives stay small: velocity std about
    ``std / timescale``, acceleration std about ``std / timescale**2``.
    """
    sub = max(1, int(rate_hz * timescale_s / 4))
    m = n // sub + 8
    w = rng.standard_normal((m, d))
    sigma = timescale_s * rate_hz / sub
    w = gaussian_filter1d(w, sigma, axis=0, mode="wrap")
    w /= max(float(np.sqrt(1.0 / (2.0 * np.sqrt(np.pi) * sigma))), 1e-9)
    coarse_t = np.arange(m) * sub
    fine_t = np.arange(n)
    # cubic-smooth resampling: interpolate, then smooth lightly to remove the kinks
    out = np.empty((n, d))
    for j in range(d):
        out[:, j] = np.interp(fine_t, coarse_t, w[:, j])
    if sub > 1:
        out = gaussian_filter1d(out, sub / 2.0, axis=0, mode="nearest")
    return out * np.asarray(std, float)


def soft_limit(
    q: np.ndarray, lower: np.ndarray, upper: np.ndarray, width: float = 0.1
) -> np.ndarray:
    """Saturate ``q`` smoothly into ``[lower, upper]``: unchanged more than ``width`` inside.

    C1 with slope <= 1, so it never increases a velocity; used as a last guard only.
    """
    q = np.asarray(q, float)
    hi = np.broadcast_to(np.asarray(upper, float) - width, q.shape)
    lo = np.broadcast_to(np.asarray(lower, float) + width, q.shape)
    out = np.where(q > hi, hi + width * np.tanh((q - hi) / width), q)
    return np.where(out < lo, lo - width * np.tanh((lo - out) / width), out)
