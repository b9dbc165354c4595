"""What the synthetic robot's head camera sees: the human's skeleton through the policies' camera.

Example:
    >>> import numpy as np
    >>> from neme.synth.head_camera import HeadCamera, render_frames
    >>> cam = HeadCamera(size=(320, 240))
    >>> cam.pixels(np.array([[1.05, 0.0, 0.55], [2.05, 0.5, 0.55]]))   # ahead; 0.5 m left at 2 m
    array([[160., 120.],
           [120., 120.]])
    >>> # write_head_camera("data/demo/recordings/s01_session1.mcap", rec)   # the demo's streams

The camera is the one the image-based policies observe through
(:class:`neme.evaluation.policies.observations.ObservationSpec`): a pinhole at
``camera_position_m`` in ``root_link`` looking along +x, 90 x 65 degrees, fixed to the
robot's root (it does not follow the neck). A frame is drawn for every frame of the recording at
10 Hz (:func:`camera_rows`), at its time: a plain wall and floor split at the horizon, the bones of
:data:`neme.synth.human_motion.BONES` and the head, nearer bones drawn thicker, and a caption with
the time and the frame number. Drawing is a few line segments with Pillow per frame, so a
recording's camera costs about as much to encode as to draw.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from neme.evaluation.policies.observations import ObservationSpec, keypoints_3d
from neme.recording import Recording
from neme.synth.human_motion import BONES, KEYPOINTS

STREAM = "head_rgb"
CAMERA_RATE_HZ = 10.0
WALL = (214, 222, 232)
FLOOR = (176, 168, 154)
SKIN = (222, 120, 60)
TEXT = (40, 40, 40)


@dataclass(frozen=True)
class HeadCamera:
    """The head camera's pinhole model in pixels (``size`` = width, height)."""

    size: tuple[int, int] = (320, 240)
    spec: ObservationSpec = field(default_factory=lambda: ObservationSpec("image2d"))

    @property
    def focal_px(self) -> tuple[float, float]:
        u_max, v_max = self.spec.image_bounds
        return self.size[0] / 2 / u_max, self.size[1] / 2 / v_max

    def pixels(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) points in ``root_link`` -> (..., 2) pixel ``(x, y)``, NaN behind the camera.

        Not clipped to the image: a point outside the field of view lands outside it.
        """
        p = np.asarray(points, dtype=np.float64) - np.asarray(self.spec.camera_position_m)
        depth = p[..., 0]
        ok = depth >= self.spec.min_depth_m
        d = np.where(ok, depth, np.nan)
        fx, fy = self.focal_px
        x = self.size[0] / 2 - fx * p[..., 1] / d
        y = self.size[1] / 2 - fy * p[..., 2] / d
        return np.stack([x, y], axis=-1) + 0.0


def camera_rows(rec: Recording, rate_hz: float = CAMERA_RATE_HZ) -> np.ndarray:
    """The frames of ``rec`` the camera draws: every ``round(rec.rate_hz / rate_hz)``-th.

    >>> # camera_rows(rec_at_100_hz, 10.0)  ->  array([0, 10, 20, ...])
    """
    stride = max(1, int(round((rec.rate_hz or rate_hz) / rate_hz)))
    return np.arange(0, len(rec), stride)


def render_frames(
    rec: Recording, camera: HeadCamera = HeadCamera(), rows: np.ndarray | None = None
) -> Iterator[np.ndarray]:
    """One (H, W, 3) uint8 RGB image per frame of ``rec`` (or per frame of ``rows``; module
    docstring).

    Raises:
        ObservationError: the recording has no human skeleton channel.
    """
    from PIL import Image, ImageDraw, ImageFont

    rows = np.arange(len(rec)) if rows is None else np.asarray(rows)
    kp = keypoints_3d(rec, KEYPOINTS)[rows]  # (T, K, 3)
    px = camera.pixels(kp)
    depth = kp[..., 0] - camera.spec.camera_position_m[0]
    index = {k: i for i, k in enumerate(KEYPOINTS)}
    bones = [(index[a], index[b]) for a, b in BONES]
    w, h = camera.size
    horizon = h / 2  # the camera looks level: the floor's horizon is the image's middle row
    background = Image.new("RGB", (w, h), WALL)
    ImageDraw.Draw(background).rectangle([0, horizon, w, h], fill=FLOOR)
    font = ImageFont.load_default()
    t0 = float(rec.timestamps[0])
    scale = 0.012 * w  # line width at 1 m
    for k, row in enumerate(rows.tolist()):
        img = background.copy()
        draw = ImageDraw.Draw(img)
        p, z = px[k], depth[k]
        for a, b in bones:
            if np.isfinite(p[a]).all() and np.isfinite(p[b]).all():
                width = max(1, int(round(scale / max(0.5 * (z[a] + z[b]), 0.3))))
                draw.line([tuple(p[a]), tuple(p[b])], fill=SKIN, width=width)
        head = index["head"]
        if np.isfinite(p[head]).all():
            r = max(2.0, 0.1 * camera.focal_px[0] / max(z[head], 0.3))
            x, y = p[head]
            draw.ellipse([x - r, y - r, x + r, y + r], fill=SKIN)
        t = float(rec.timestamps[row]) - t0
        draw.text((4, h - 14), f"t = {t:7.1f} s  frame {k}", fill=TEXT, font=font)
        yield np.asarray(img)


def write_head_camera(
    recording_path: str | os.PathLike,
    rec: Recording,
    *,
    camera: HeadCamera = HeadCamera(),
    rate_hz: float = CAMERA_RATE_HZ,
    overwrite: bool = False,
):
    """Render ``rec``'s head camera at ``rate_hz`` (:func:`camera_rows`, at the frames' times)
    and store it as the recording's stream ``head_rgb`` (:mod:`neme.camera.sidecar`)."""
    from neme.camera.frames import FrameTable
    from neme.camera.sidecar import write_stream

    rows = camera_rows(rec, rate_hz)
    table = FrameTable(np.asarray(rec.timestamps, dtype=np.float64)[rows], np.arange(len(rows)))
    return write_stream(
        Path(recording_path),
        STREAM,
        enumerate(render_frames(rec, camera, rows)),
        table,
        source={
            "type": "synthetic",
            "renderer": "neme.synth.head_camera",
            "size": list(camera.size),
        },
        overwrite=overwrite,
    )
