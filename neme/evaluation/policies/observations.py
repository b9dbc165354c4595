"""What a behaviour-cloning policy observes: the human's keypoints plus proprioception.

Example:
    >>> import numpy as np
    >>> from neme.evaluation.policies.observations import ObservationSpec, project_keypoints
    >>> spec = ObservationSpec("image2d")
    >>> spec.num_features, ObservationSpec("full").num_features    # 30 + 21 + 8, 45 + 21 + 8
    (59, 74)
    >>> spec.feature_names()[:2]
    ['image.head.u', 'image.head.v']
    >>> cam = np.array(spec.camera_position_m)
    >>> point = cam + [1.0, -0.2, 0.1]          # 1 m ahead, 0.2 m to the right, 0.1 m up
    >>> project_keypoints(point[None, None], spec).round(3).tolist()
    [[[0.2, 0.1]]]

Two variants, after the paper's two XBG policies (section 4):

``"full"`` (XBG, RGB + depth)
    the 15 keypoints of the human in 3-D (45 values, metres, ``root_link`` frame: x forward
    from the robot, y to its left, z up), then the 21 upper-body joints (rad) and the 8 arm
    motor currents (A): 74 features per frame.

``"image2d"`` (XBG-RGB, the impoverished observation: no depth)
    the keypoints projected onto the image plane of a pinhole camera in the robot's head, then
    the same joints and currents: 30 + 21 + 8 = 59 features. The camera sits at
    ``camera_position_m`` (default ``(0.05, 0, ROBOT_HEAD_Z_M)`` in ``root_link``) and looks
    along +x, so for a keypoint at ``(x, y, z)`` with depth ``d = x - x_cam``::

        u = -(y - y_cam) / d        (positive to the right in the image)
        v =  (z - z_cam) / d        (positive up)

    Only the direction of the ray from the camera to the keypoint survives: moving a keypoint
    along that ray leaves ``(u, v)`` unchanged, so the distance of the human is not observed.
    Keypoints behind the camera or closer than ``min_depth_m`` in front of it have no image
    position; their depth is clamped to ``min_depth_m`` before dividing, which sends them
    towards the image border in the direction they lie in. Then ``u`` and ``v`` are clipped to
    the camera's field of view, ``|u| <= tan(fov_h / 2)``, ``|v| <= tan(fov_v / 2)`` (default
    90 x 65 degrees, an RGB-D head camera's colour field): a keypoint outside the image sticks
    to its border, like the detection of a body part leaving the frame. Both rules act on
    ``(u, v)`` alone, so the observation stays free of depth.

The camera is fixed to ``root_link`` (it does not follow the neck): the policy still sees its
own neck and camera-tilt joints in the proprioception. Extraction is a pure function
(:func:`observe`) of a :class:`~neme.recording.Recording` at 10 Hz.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from neme.errors import NemeError
from neme.fields import check_fields
from neme.recording import CURRENT_NAMES, JOINT_NAMES, Recording
from neme.synth.human_motion import KEYPOINTS, ROBOT_HEAD_Z_M

#: The observation variants and the paper's policy each one stands for.
VARIANTS: dict[str, str] = {
    "full": "XBG: the human's 15 keypoints in 3-D (RGB + depth) + joints + motor currents",
    "image2d": "XBG-RGB: the keypoints on the head camera's image plane (RGB only, no depth) "
    "+ joints + motor currents",
}
#: The channel holding the human's skeleton (``<keypoint>.x/.y/.z`` columns, metres).
HUMAN_CHANNEL = "human"


class ObservationError(NemeError, ValueError):
    """A recording that does not hold what an observation needs (the message names both)."""


@dataclass(frozen=True)
class ObservationSpec:
    """What a policy observes; stored in every policy checkpoint (:meth:`to_dict`).

    Attributes:
        variant: ``"full"`` or ``"image2d"`` (see the module docstring).
        keypoints: the human's keypoints used, in this order.
        proprioception: robot channels appended after the keypoints (``"joints"``: 21 joint
            positions, ``"currents"``: 8 arm motor currents).
        camera_position_m: the head camera's optical centre in ``root_link`` (``image2d``).
        min_depth_m: depth below which a keypoint is clamped (``image2d``).
        fov_deg: horizontal and vertical field of view, degrees (``image2d``).
    """

    variant: str = "full"
    keypoints: tuple[str, ...] = KEYPOINTS
    proprioception: tuple[str, ...] = ("joints", "currents")
    camera_position_m: tuple[float, float, float] = (0.05, 0.0, ROBOT_HEAD_Z_M)
    min_depth_m: float = 0.1
    fov_deg: tuple[float, float] = (90.0, 65.0)

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ObservationError(
                f"unknown observation variant {self.variant!r}; valid: {', '.join(VARIANTS)}"
            )
        for name in ("keypoints", "proprioception", "camera_position_m", "fov_deg"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        unknown = [k for k in self.keypoints if k not in KEYPOINTS]
        if unknown or not self.keypoints or len(set(self.keypoints)) != len(self.keypoints):
            raise ObservationError(
                f"keypoints {list(self.keypoints)} must be distinct names "
                f"among {list(KEYPOINTS)} (unknown: {unknown})"
            )
        bad = [c for c in self.proprioception if c not in _PROPRIOCEPTION]
        if bad:
            raise ObservationError(
                f"unknown proprioception channel(s) {bad}; valid: {', '.join(_PROPRIOCEPTION)}"
            )
        if len(self.camera_position_m) != 3:
            raise ObservationError(
                f"camera_position_m must be (x, y, z), got {self.camera_position_m}"
            )
        if not self.min_depth_m > 0:
            raise ObservationError(f"min_depth_m={self.min_depth_m!r} must be > 0")
        if len(self.fov_deg) != 2 or not all(0 < f < 180 for f in self.fov_deg):
            raise ObservationError(f"fov_deg={self.fov_deg!r} must be two angles in (0, 180)")

    @property
    def image_bounds(self) -> tuple[float, float]:
        """``(u_max, v_max)``: the half-extent of the image plane at unit depth."""
        return (
            float(np.tan(np.radians(self.fov_deg[0]) / 2)),
            float(np.tan(np.radians(self.fov_deg[1]) / 2)),
        )

    def feature_names(self) -> list[str]:
        """One name per feature column, in order (``human.head.x``, ``image.head.u``, ...)."""
        if self.variant == "full":
            names = [f"human.{k}.{a}" for k in self.keypoints for a in "xyz"]
        else:
            names = [f"image.{k}.{a}" for k in self.keypoints for a in "uv"]
        for ch in self.proprioception:
            names += [f"{ch}.{c}" for c in _PROPRIOCEPTION[ch]]
        return names

    @property
    def num_features(self) -> int:
        return len(self.feature_names())

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ObservationSpec:
        check_fields(cls, d, ObservationError)
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


_PROPRIOCEPTION: dict[str, tuple[str, ...]] = {"joints": JOINT_NAMES, "currents": CURRENT_NAMES}


def keypoints_3d(recording: Recording, keypoints: tuple[str, ...] = KEYPOINTS) -> np.ndarray:
    """The human's keypoints of a recording as a (T, K, 3) array (metres, ``root_link``).

    >>> # keypoints_3d(rec)[:, 0]       # the head's trajectory, (T, 3)

    Raises:
        ObservationError: the recording has no ``human`` channel, or lacks some keypoint
            columns (both named in the message).
    """
    rid = recording.meta.id or "<unnamed>"
    ch = recording.channels.get(HUMAN_CHANNEL)
    if ch is None:
        raise ObservationError(
            f"recording {rid!r} has no {HUMAN_CHANNEL!r} channel (the /human/skeleton topic, "
            f"{len(keypoints)} keypoints x/y/z in root_link); the policies observe the human, "
            f"so they need it (channels present: {sorted(recording.channels)})"
        )
    index = {n: i for i, n in enumerate(ch.names)}
    wanted = [f"{k}.{a}" for k in keypoints for a in "xyz"]
    missing = [c for c in wanted if c not in index]
    if missing:
        raise ObservationError(
            f"recording {rid!r}: the {HUMAN_CHANNEL!r} channel lacks "
            f"column(s) {missing[:6]}{'...' if len(missing) > 6 else ''} "
            f"({len(missing)} of {len(wanted)} needed)"
        )
    cols = np.array([index[c] for c in wanted])
    return np.asarray(ch.data[:, cols], dtype=np.float64).reshape(len(ch.data), len(keypoints), 3)


def project_keypoints(
    points: np.ndarray, spec: ObservationSpec = ObservationSpec("image2d")
) -> np.ndarray:
    """Pinhole projection (..., 3) points in ``root_link`` -> (..., 2) image-plane ``(u, v)``.

    ``u = -(y - y_cam) / d``, ``v = (z - z_cam) / d`` with the depth ``d = x - x_cam`` clamped
    to ``spec.min_depth_m``, then clipped to the field of view (module docstring).

    >>> project_keypoints(np.array([1.05, 0.0, ROBOT_HEAD_Z_M]))   # straight ahead: centre
    array([0., 0.])
    """
    p = np.asarray(points, dtype=np.float64)
    if p.shape[-1] != 3:
        raise ObservationError(f"points must end with an (x, y, z) axis, got shape {p.shape}")
    rel = p - np.asarray(spec.camera_position_m, dtype=np.float64)
    depth = np.maximum(rel[..., 0], spec.min_depth_m)
    u_max, v_max = spec.image_bounds
    u = np.clip(-rel[..., 1] / depth, -u_max, u_max)
    v = np.clip(rel[..., 2] / depth, -v_max, v_max)
    return np.stack([u, v], axis=-1) + 0.0  # + 0.0: no negative zeros


def observe(recording: Recording, spec: ObservationSpec) -> np.ndarray:
    """The (T, ``spec.num_features``) float64 observation of every frame of ``recording``.

    >>> # observe(rec, ObservationSpec("full")).shape == (len(rec), 74)

    Raises:
        ObservationError: the recording lacks the human's skeleton or some keypoints.
    """
    kp = keypoints_3d(recording, spec.keypoints)
    n = len(recording)
    human = (
        kp.reshape(n, -1) if spec.variant == "full" else project_keypoints(kp, spec).reshape(n, -1)
    )
    parts = [human] + [
        np.asarray(recording.channels[c].data, dtype=np.float64) for c in spec.proprioception
    ]
    out = np.concatenate(parts, axis=1)
    if not np.all(np.isfinite(out)):
        rows = np.flatnonzero(~np.isfinite(out).all(axis=1))
        raise ObservationError(
            f"recording {recording.meta.id or '<unnamed>'!r}: non-finite "
            f"observation at {len(rows)} frame(s), first at frame {rows[0]}"
        )
    return out
