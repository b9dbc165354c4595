"""The 3D view of a recording: ergoCub, policy ghosts and the human, in one viser server per tab.

Example::

    from app.scene import RobotScene
    scene = RobotScene()                       # the real ergoCub if installed, else the embedded one
    scene.load(recording)                      # forward kinematics of every frame, once
    scene.add_robot("xbg epoch 3", policy_rec.joints)   # a ghost beside it, posed by the same clock
    scene.set_trail(2.0)                       # the hands' last 2 s as fading lines
    scene.set_time(12.5)
    scene.play(speed=2.0)
    print(f"http://127.0.0.1:{scene.port}/")   # the viser page (the app proxies it, see app.proxy)
    scene.close()

The robot is drawn from its :func:`robot_model.robot_visual`: boxes, cylinders and spheres
become viser primitives, capsules and mesh files (:func:`robot_model.load_mesh`, read once per
process) become meshes, each under the moving node (anchor link) that carries it, so a robot
is a handful of moving nodes. Their poses for every frame of a recording are a
:class:`robot_model.PoseTrack` (float32 positions and quaternions, computed in blocks of
batched forward kinematics): :meth:`RobotScene.load` returns at once and a background thread
fills the track (about a second for 3 hours at 10 Hz), a frame shown before its block is ready
computes just that block. :meth:`RobotScene.set_frame` then only assigns ``position``/``wxyz``
inside one ``server.atomic()``. Loading another recording keeps the robot's nodes (the meshes
are sent to the browser once) and changes their poses.

World frame: z up, the floor at z = 0, the robot's ``root_link`` above it at the sole height
(0.78 m for ergoCub), x forward from the robot, y to its left; the human's skeleton (the
``human`` channel, 15 keypoints in ``root_link``) and the ghosts (offset along y) share it.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import re
import secrets
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from neme.errors import NemeError
from neme.evaluation.figures import POLICY_COLOURS
from neme.synth.human_motion import BONES
from robot_model import Kinematics, RobotModel, load_ergocub
from robot_model.visual import (
    PoseTrack,
    VisualError,
    VisualPart,
    capsule_mesh,
    load_mesh,
    robot_visual,
)

log = logging.getLogger(__name__)

#: Keypoints with a trail when :meth:`RobotScene.set_trail` is given none.
DEFAULT_TRAIL_KEYPOINTS: tuple[str, ...] = ("l_hand_palm", "r_hand_palm")
#: While the timeline drags the cursor, the viser panel's frame slider follows at most this often (s).
GUI_SLIDER_S = 0.25

#: The default camera: front-left of the robot, above its head, looking at its hips (m).
CAMERA_LOOK_AT = (0.35, 0.0, 0.75)
CAMERA_POSITION = (2.6, 2.0, 1.75)

#: The 3D view's width / height on the page (its narrower half-angle keeps things in view).
VIEW_ASPECT = 456 / 520

#: Ghost colours (RGB), in the order ghosts are added: the compared policies' colours of the
#: figures (:data:`neme.evaluation.figures.POLICY_COLOURS`), one colour per policy everywhere.
GHOST_COLOURS: tuple[tuple[int, int, int], ...] = tuple(
    tuple(int(c[i : i + 2], 16) for i in (1, 3, 5)) for c in POLICY_COLOURS
)  # type: ignore[assignment]
HUMAN_COLOUR = (40, 90, 200)

#: Lateral spacing of ghosts [m]: the k-th one stands at y = +-ceil(k / 2) * GHOST_SPACING_M.
GHOST_SPACING_M = 0.9

#: Bones of the human skeleton, by keypoint name (pairs whose keypoints are absent are skipped).
HUMAN_BONES = BONES  # the skeleton drawn for the human

_SESSION_RE = re.compile(r"^[A-Za-z0-9_-]{1,128}$")


class SceneError(NemeError, ValueError):
    """Bad input to a scene (recording shape, robot name, frame, session id...)."""


class SceneClosedError(NemeError, RuntimeError):
    """The scene (its viser server) was closed."""


class SceneLimitError(NemeError, RuntimeError):
    """Too many scenes are open and every one of them has a connected browser."""


# ======================================================================================
# a robot in the scene
# ======================================================================================
@contextlib.contextmanager
def _as_scene_error():
    """Tell a robot's visual errors (joints of the wrong shape, no visuals) as the scene's own."""
    try:
        yield
    except VisualError as exc:
        raise SceneError(str(exc)) from exc


def _rgb(rgba: Sequence[float]) -> tuple[int, int, int]:
    return tuple(int(round(255 * min(max(c, 0.0), 1.0))) for c in rgba[:3])  # type: ignore[return-value]


@dataclass
class _Robot:
    """The nodes and the pose track of one robot drawn in the scene."""

    name: str
    slug: str
    colour: tuple[int, int, int] | None  # None: the description's own colours
    offset: np.ndarray
    root: object = field(repr=False)  # viser FrameHandle at offset + root height
    anchors: list = field(repr=False)  # FrameHandles, in RobotVisual.anchors order
    parts: list = field(repr=False)
    label: object = field(repr=False)
    track: PoseTrack = field(repr=False)
    trail_points: np.ndarray | None = field(default=None, repr=False)  # (T, K, 3) in the base frame
    trail_node: object = field(default=None, repr=False)
    trail_shape: int = -1

    @property
    def joints(self) -> np.ndarray:
        return self.track.joints

    def set_track(self, track: PoseTrack) -> None:
        if track is not self.track:
            self.track.cancelled.set()
        self.track = track
        if not track.complete:
            threading.Thread(target=track.fill, name=f"scene-poses{self.slug}", daemon=True).start()

    def apply(self, i: int) -> None:
        positions, wxyz = self.track.frame(min(i, len(self.track.joints) - 1))
        for handle, p, w in zip(self.anchors, positions, wxyz):
            handle.position = p
            handle.wxyz = w


FrameCallback = Callable[[int], None]


def default_robot() -> RobotModel:
    """:func:`load_ergocub` with visuals; the embedded description if the real one has none.

    Example::

        scene = RobotScene(default_robot())
    """
    robot = load_ergocub()
    if robot.visual_model is None:
        log.info("%s has no loadable visuals: drawing the embedded ergoCub instead", robot.name)
        robot = load_ergocub(prefer_real=False)
    return robot


_QUIET_LOCK = threading.Lock()
_QUIET_DEPTH = 0


@contextlib.contextmanager
def _quiet_viser():
    """Silence viser's console banners ("HTTP ... Websocket ...", "Server stopped") meanwhile.

    Viser prints them through rich's global console whatever ``verbose`` says; the console is
    muted only while a server starts or stops.
    """
    global _QUIET_DEPTH
    try:
        import rich

        console = rich.get_console()
    except ImportError:  # pragma: no cover - rich comes with viser
        yield
        return
    with _QUIET_LOCK:
        if _QUIET_DEPTH == 0:
            _quiet_viser.previous = console.quiet  # type: ignore[attr-defined]
            console.quiet = True
        _QUIET_DEPTH += 1
    try:
        yield
    finally:
        with _QUIET_LOCK:
            _QUIET_DEPTH -= 1
            if _QUIET_DEPTH == 0:
                console.quiet = _quiet_viser.previous  # type: ignore[attr-defined]


class RobotScene:
    """One viser server on a free loopback port showing a recording's robot, ghosts and human.

    Example::

        scene = RobotScene()                         # or RobotScene(load_ergocub("ergoCubSN002"))
        scene.load(recording)
        scene.on_frame(lambda i: print(scene.time_s))
        scene.set_frame(100); scene.step(5); scene.frame      # 105
        scene.close()

    Every method is thread-safe. ``set_frame`` clamps to the recording; callbacks registered
    with :meth:`on_frame` run after each change of frame, in the thread that made it (the
    playback thread while playing), with the lock released.

    Args:
        robot: the description to draw (default :func:`default_robot`).
        port: loopback port; 0 picks a free one (see :attr:`port`).
        gui: add a small time slider, play button and speed choice to viser's own panel.
    """

    def __init__(self, robot: RobotModel | None = None, *, port: int = 0, gui: bool = True) -> None:
        import viser

        self.robot = robot if robot is not None else default_robot()
        with _as_scene_error():
            self.visual = robot_visual(self.robot)
        self._lock = threading.RLock()
        self._callbacks: list[FrameCallback] = []
        self._robots: dict[str, _Robot] = {}
        self._slugs = itertools.count(1)
        self._frame = 0
        self._frame_source: str | None = None
        self._gui_at = 0.0
        self._times = np.zeros(1)
        self._rate = float("nan")
        self._main: str | None = None
        self._recording_id: str | None = None
        self._human: tuple | None = None  # (points (T, K, 3), bones (B, 2), cloud, lines, root)
        self._base: np.ndarray | None = None  # (T, 3) the loaded robot's x, y, yaw on the floor
        self._base_shown: tuple | None = None
        self._boxes: dict[str, tuple] = {}  # name -> (handle, centres (T, 3), wxyz (T, 4))
        self._trail_s = 0.0
        self._trail_keypoints: tuple[str, ...] = DEFAULT_TRAIL_KEYPOINTS
        self._trail_robots: tuple[str, ...] | None = None
        self._player: threading.Thread | None = None
        self._stop_play = threading.Event()
        self._speed = 1.0
        self._closed = False
        self.last_active = time.monotonic()

        with _quiet_viser():
            self.server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
        self._port = int(self.server.get_port())
        scene = self.server.scene
        with self.server.atomic():
            scene.set_up_direction("+z")
            # No image-based lighting: the lights below light the robot, and without it
            # software WebGL draws a frame in about two thirds of the time.
            scene.configure_environment_map(hdri=None)
            scene.configure_default_lights(enabled=True, cast_shadow=False)
            scene.add_light_hemisphere(
                "/lights/sky",
                sky_color=(255, 255, 255),
                ground_color=(120, 120, 130),
                intensity=0.6,
            )
            scene.add_light_directional(
                "/lights/key", color=(255, 255, 255), intensity=1.2, wxyz=(0.88, 0.28, -0.36, 0.12)
            )
            scene.add_grid(
                "/floor",
                width=8.0,
                height=8.0,
                plane="xy",
                cell_size=0.25,
                section_size=1.0,
                cell_color=(205, 205, 205),
                section_color=(150, 150, 150),
            )
            camera = self.server.initial_camera
            camera.fov = math.radians(50.0)
            camera.look_at = CAMERA_LOOK_AT
            camera.position = CAMERA_POSITION
        self._camera_zoom = 1.0
        self._gui = self._build_gui() if gui else None
        if not gui:  # viser's panel holds the legend of the robots: no controls of its own
            self._legend = self._build_legend()
        # The robot stands in its neutral pose until a recording is loaded.
        self._main = self.robot.name
        self._add_robot_nodes(
            self._main, None, np.zeros(3), np.zeros((1, len(self.visual.kinematics.joint_names)))
        )
        self._show(0, notify=False)

    # ---------------------------------------------------------------- properties
    @property
    def port(self) -> int:
        """The loopback port of this scene's viser server (HTTP page and websocket)."""
        return self._port

    @property
    def url(self) -> str:
        """The scene's page on the loopback interface."""
        return f"http://127.0.0.1:{self._port}/"

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def n_frames(self) -> int:
        return len(self._times)

    @property
    def frame(self) -> int:
        """The frame shown."""
        return self._frame

    @property
    def time_s(self) -> float:
        """Seconds since the first frame of the loaded recording, at the frame shown."""
        return float(self._times[self._frame])

    @property
    def rate_hz(self) -> float:
        return self._rate

    @property
    def recording_id(self) -> str | None:
        """``meta.id`` of the loaded recording ("" if it has none), None before any :meth:`load`."""
        return self._recording_id

    @property
    def speed(self) -> float:
        """The playback speed of the last :meth:`play` (1.0 = the recording's rate)."""
        return self._speed

    @property
    def playing(self) -> bool:
        return self._player is not None and self._player.is_alive()

    @property
    def robots(self) -> tuple[str, ...]:
        """Names of the robots drawn: the loaded recording's first, then the ghosts."""
        return tuple(self._robots)

    @property
    def n_clients(self) -> int:
        """Browsers connected to this scene right now."""
        return 0 if self._closed else len(self.server.get_clients())

    # ---------------------------------------------------------------- building
    def _check_open(self) -> None:
        if self._closed:
            raise SceneClosedError("the scene is closed")

    def _panel(self):
        gui = self.server.gui
        gui.configure_theme(control_width="small", show_logo=False, show_share_button=False)
        gui.main_panel.float(x=-10, y=10)  # top right, over the canvas (which keeps the full width)
        return gui

    def _build_legend(self):
        return self._panel().add_markdown("**teleoperated** (the recording) · **human** (blue)")

    def set_legend(self, robots: Sequence[tuple[str, str]]) -> None:
        """The view's legend: the teleoperated robot, the human and ``robots`` (name, colour
        name) as drawn (no legend without the panel, ``gui=True``)."""
        legend = getattr(self, "_legend", None)
        if legend is None or self._closed:
            return
        parts = ["**teleoperated** (the recording)", "**human** (blue)"]
        parts += [f"**{name}** ({colour})" for name, colour in robots]
        legend.content = " · ".join(parts)

    def _build_gui(self):
        gui = self._panel()
        slider = gui.add_slider("Frame", min=0, max=1, step=1, initial_value=0, disabled=True)
        play = gui.add_button("Play", disabled=True)
        speed = gui.add_dropdown(
            "Speed", options=("0.25x", "0.5x", "1x", "2x", "4x", "8x"), initial_value="1x"
        )

        @slider.on_update
        def _(event) -> None:  # from the browser only; our own assignments have no client
            if event.client is not None and not self._closed:
                self.set_frame(int(slider.value))

        @play.on_click
        def _(event) -> None:
            if self.playing:
                self.pause()
            else:
                self.play(float(speed.value.rstrip("x")))

        @speed.on_update
        def _(event) -> None:
            if event.client is not None and self.playing:
                self.play(float(speed.value.rstrip("x")))

        return slider, play, speed

    def _add_robot_nodes(
        self, name: str, colour: tuple[int, int, int] | None, offset: np.ndarray, joints: np.ndarray
    ) -> _Robot:
        scene = self.server.scene
        slug = f"/robots/r{next(self._slugs)}"
        visual = self.visual
        with self.server.atomic():
            root = scene.add_frame(
                slug, show_axes=False, position=tuple(offset + (0.0, 0.0, visual.root_height))
            )
            anchors = {a: scene.add_frame(f"{slug}/{a}", show_axes=False) for a in visual.anchors}
            for a, (p, w) in visual.fixed.items():
                anchors[a] = scene.add_frame(f"{slug}/{a}", show_axes=False, position=p, wxyz=w)
            parts = [
                self._add_part(f"{slug}/{part.anchor}/{part.name}", part, colour)
                for part in visual.parts
            ]
            label = scene.add_label(
                f"{slug}/label", name, position=(0.0, 0.0, 0.78), font_screen_scale=0.8
            )
        robot = _Robot(
            name,
            slug,
            colour,
            offset,
            root,
            [anchors[a] for a in visual.anchors],
            parts,
            label,
            PoseTrack(visual, joints),
        )
        robot.set_track(robot.track)
        self._robots[name] = robot
        return robot

    def _add_part(self, node: str, part: VisualPart, colour: tuple[int, int, int] | None):
        scene = self.server.scene
        rgb = _rgb(part.rgba)
        opacity = part.rgba[3] if part.rgba[3] < 0.999 else None
        if colour is not None:  # a ghost: tinted towards its colour, translucent
            rgb = tuple(int(0.25 * c + 0.75 * g) for c, g in zip(rgb, colour))  # type: ignore[assignment]
            opacity = 0.5
        pose = {"position": part.position, "wxyz": part.wxyz}
        if part.shape == "box":
            return scene.add_box(node, color=rgb, dimensions=part.size, opacity=opacity, **pose)
        if part.shape == "cylinder":
            return scene.add_cylinder(
                node, radius=part.size[0], height=part.size[1], color=rgb, opacity=opacity, **pose
            )
        if part.shape == "sphere":
            return scene.add_icosphere(
                node, radius=part.size[0], color=rgb, subdivisions=2, opacity=opacity, **pose
            )
        mesh = capsule_mesh(*part.size) if part.shape == "capsule" else load_mesh(part.mesh_path)  # type: ignore[arg-type]
        return scene.add_mesh_simple(
            node,
            mesh.vertices,
            mesh.faces,
            color=rgb,
            opacity=opacity,
            flat_shading=part.shape == "mesh",
            scale=part.scale if part.shape == "mesh" else 1.0,
            **pose,
        )

    def _remove_robot_nodes(self, robot: _Robot) -> None:
        robot.track.cancelled.set()
        with self.server.atomic():
            robot.root.remove()  # type: ignore[attr-defined]

    # ---------------------------------------------------------------- recordings and robots
    def load(self, recording, label: str = "teleoperated", robot: RobotModel | None = None) -> None:
        """Show a recording (a :class:`neme.recording.Recording`): its robot, and its human if any.

        Example::

            scene.load(rec, label="teleoperated")     # back at frame 0, ghosts removed
            scene.load(rec, robot=other_description)  # drawn with another robot description

        ``robot``: the description to draw with from now on (None: the current one); see
        :meth:`SceneManager.robot_for`.

        The poses of every frame are computed in a background thread from here on (see
        :class:`PoseTrack` and :meth:`wait_loaded`); trails set with :meth:`set_trail` are
        rebuilt for the new recording.
        """
        self._check_open()
        switch = robot is not None and robot is not self.robot
        with _as_scene_error():
            visual = robot_visual(robot) if switch else self.visual  # type: ignore[arg-type]
        with _as_scene_error():
            joints = visual.check_joints(recording.joints)
        times = np.asarray(recording.time, dtype=np.float64)
        if len(joints) != len(times):
            raise SceneError(
                f"recording joints have {len(joints)} rows for {len(times)} timestamps"
            )
        self.pause()
        with self._lock:
            main = self._robots.pop(self._main)  # type: ignore[arg-type]
            for robot in list(self._robots.values()):  # ghosts belong to the previous recording
                self._remove_robot_nodes(robot)
            self._robots.clear()
            self._remove_human()
            self._remove_boxes()
            self._base = None
            self._times = times
            self._rate = float(recording.rate_hz) if len(times) > 1 else float("nan")
            self._frame = 0
            self._recording_id = str(getattr(getattr(recording, "meta", None), "id", "") or "")
            if switch:  # another description: new nodes and meshes
                self._remove_robot_nodes(main)
                self.robot, self.visual = robot, visual  # type: ignore[assignment]
                main = self._add_robot_nodes(label, None, np.zeros(3), joints)
            else:  # the robot's nodes (and meshes) stay: only its poses and its label change
                main.set_track(PoseTrack(self.visual, joints))
                main.name = label
                main.label.text = label  # type: ignore[attr-defined]
                self._robots[label] = main
            self._main = label
            if main.trail_node is not None:
                main.trail_node.remove()  # type: ignore[attr-defined]
                main.trail_node, main.trail_points, main.trail_shape = None, None, -1
            human = recording.channels.get("human") if hasattr(recording, "channels") else None
            if human is not None:
                self._add_human(human.names, np.asarray(human.data, dtype=np.float32))
            if self._trail_s > 0:
                self._trail_robots = None
                self._build_trails()
            if self._gui is not None:
                slider, play, _ = self._gui
                slider.max = max(1, len(times) - 1)
                slider.disabled = len(times) < 2
                play.disabled = len(times) < 2
        self._frame_robots()
        self._show(0, notify=True)

    def _frame_robots(self) -> None:
        """Move the camera back along its default direction until every robot and the human
        are in view.

        With ghosts beside the loaded robot the view widens (every connected browser's camera
        and the one new browsers start with); back with the loaded robot alone, it returns.
        The human's skeleton (where it is 98% of the time) is kept inside the view's cone.
        """
        span = max(
            (abs(float(r.offset[1])) + abs(float(r.offset[0])) for r in self._robots.values()),
            default=0.0,
        )
        zoom = 1.0 + 0.6 * span
        if self._human is not None:
            zoom = max(zoom, self._zoom_for(self._human_box()))
        if abs(zoom - self._camera_zoom) < 1e-6:
            return
        self._camera_zoom = zoom
        target = np.asarray(CAMERA_LOOK_AT)
        position = tuple(target + zoom * (np.asarray(CAMERA_POSITION) - target))
        self.server.initial_camera.position = position
        for client in self.server.get_clients().values():
            with client.atomic():
                client.camera.look_at = CAMERA_LOOK_AT
                client.camera.position = position

    def _human_box(self) -> np.ndarray:
        """The corners (8, 3) of the box the human's keypoints stay in 98% of the time, in the
        scene's frame (m)."""
        frames = self._human[0]
        step = max(1, len(frames) // 2048)  # a few thousand frames tell where the human stays
        pts = frames[::step].reshape(-1, 3).astype(np.float64)
        pts = pts[np.isfinite(pts).all(axis=1)]
        if not len(pts):
            return np.zeros((0, 3))
        lo, hi = np.percentile(pts, 1, axis=0), np.percentile(pts, 99, axis=0)
        lo[2] += self.visual.root_height
        hi[2] += self.visual.root_height
        return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                         for z in (lo[2], hi[2])])  # fmt: skip

    def _zoom_for(self, points: np.ndarray, most: float = 4.0) -> float:
        """The least zoom (from 1, in steps of 0.05) at which ``points`` are inside the view's
        cone (the narrower of its half-angles, with a 10% margin)."""
        if not len(points):
            return 1.0
        target = np.asarray(CAMERA_LOOK_AT, dtype=np.float64)
        back = np.asarray(CAMERA_POSITION, dtype=np.float64) - target
        half = math.atan(math.tan(self.server.initial_camera.fov / 2) * VIEW_ASPECT) * 0.9
        for zoom in np.arange(1.0, most + 1e-9, 0.05):
            eye = target + zoom * back
            axis = (target - eye) / np.linalg.norm(target - eye)
            rays = points - eye
            cos = rays @ axis / np.linalg.norm(rays, axis=1)
            if np.all(cos > math.cos(half)):
                return float(zoom)
        return most

    @property
    def camera_zoom(self) -> float:
        """How far back the camera is from its default distance (1: one robot in view)."""
        return self._camera_zoom

    def wait_loaded(self, timeout: float | None = None) -> bool:
        """Wait until the poses of every frame of every robot are computed; True when they are.

        Example::

            scene.load(rec); scene.wait_loaded(5.0)    # then scrubbing never computes poses
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            with self._lock:
                if all(r.track.complete for r in self._robots.values()):
                    return True
            if deadline is not None and time.monotonic() >= deadline:
                return False
            time.sleep(0.01)

    def add_robot(
        self,
        name: str,
        joints,
        colour: tuple[int, int, int] | None = None,
        offset: tuple[float, float, float] | None = None,
    ) -> None:
        """Draw a ghost robot (e.g. a policy's rollout) beside the loaded one, on the same clock.

        Example::

            scene.add_robot("xbg epoch 3", policy_rec.joints)                  # orange, at y = +0.9
            scene.add_robot("xbg_rgb", other.joints, colour=(0, 170, 190), offset=(0, -0.9, 0))

        ``joints`` is (T, 21) in the loaded recording's frames (or anything with ``.joints``);
        re-adding a name replaces that ghost. Colours and offsets default to the next free ones.
        """
        self._check_open()
        with _as_scene_error():
            q = self.visual.check_joints(getattr(joints, "joints", joints))
        if len(q) != self.n_frames:
            raise SceneError(
                f"robot {name!r}: joints have shape {q.shape}; expected ({self.n_frames}, "
                f"{len(self.visual.kinematics.joint_names)}), one row per frame of the "
                "loaded recording"
            )
        if not name or name == self._main:
            raise SceneError(f"robot name {name!r} is empty or the loaded recording's own")
        with self._lock:
            if name in self._robots:
                self.remove_robot(name)
            k = len(self._robots)  # ghosts already there + 1
            if colour is None:
                used = {r.colour for r in self._robots.values()}
                colour = next(
                    (c for c in GHOST_COLOURS if c not in used),
                    GHOST_COLOURS[k % len(GHOST_COLOURS)],
                )
            if offset is None:
                taken = {round(float(r.offset[1]), 3) for r in self._robots.values()}
                slots = (
                    s * math.ceil(j / 2) * GHOST_SPACING_M
                    for j, s in zip(itertools.count(1), itertools.cycle((1.0, -1.0)))
                )
                y = next(v for v in slots if round(v, 3) not in taken)
                offset = (0.0, y, 0.0)
            robot = self._add_robot_nodes(
                name,
                tuple(int(c) for c in colour),  # type: ignore[arg-type]
                np.asarray(offset, dtype=np.float64),
                q,
            )
            if self._trail_s > 0 and self._trail_robots is not None and name in self._trail_robots:
                self._build_trail(robot)
            with self.server.atomic():
                robot.apply(self._frame)
                self._update_trail(robot, self._frame)
            self._frame_robots()

    def remove_robot(self, name: str) -> None:
        """Remove a ghost added with :meth:`add_robot`."""
        self._check_open()
        with self._lock:
            if name == self._main:
                raise SceneError(
                    f"{name!r} is the loaded recording's robot; load another recording instead"
                )
            robot = self._robots.pop(name, None)
            if robot is None:
                raise SceneError(
                    f"no robot {name!r} in the scene; robots: {', '.join(self._robots)}"
                )
            self._remove_robot_nodes(robot)
        self._frame_robots()

    def link_node(self, link: str, robot: str | None = None):
        """The viser frame handle posing ``link`` (a moving link) of a robot (default the main one).

        Example::

            scene.link_node("l_hand_palm").position      # in the robot's root_link frame [m]
        """
        with self._lock:
            r = self._get_robot(robot)
            if link not in self.visual.anchors:
                raise SceneError(
                    f"{link!r} is not a moving node; moving links: {', '.join(self.visual.anchors)}"
                )
            return r.anchors[self.visual.anchors.index(link)]

    def geometry_nodes(self, robot: str | None = None) -> dict[str, object]:
        """The viser handles of a robot's visual geometries, by geometry name.

        Example::

            len(scene.geometry_nodes()) == scene.robot.visual_model.ngeoms    # primitives + meshes
        """
        with self._lock:
            r = self._get_robot(robot)
            return {part.name: handle for part, handle in zip(self.visual.parts, r.parts)}

    def robot_root(self, robot: str | None = None):
        """The viser frame handle of a robot's root_link (its offset, at the root height)."""
        return self._get_robot(robot).root

    def _get_robot(self, name: str | None) -> _Robot:
        key = self._main if name is None else name
        if key not in self._robots:
            raise SceneError(f"no robot {name!r} in the scene; robots: {', '.join(self._robots)}")
        return self._robots[key]  # type: ignore[index]

    # ---------------------------------------------------------------- human
    def _add_human(self, names: Sequence[str], data: np.ndarray) -> None:
        columns = {n: k for k, n in enumerate(names)}
        keypoints = [
            n[:-2]
            for n in names
            if n.endswith(".x") and n[:-2] + ".y" in columns and n[:-2] + ".z" in columns
        ]
        if not keypoints:
            log.warning("the human channel has no <keypoint>.x/.y/.z columns; skeleton not drawn")
            return
        cols = [columns[f"{k}.{a}"] for k in keypoints for a in "xyz"]
        points = np.ascontiguousarray(data[:, cols].reshape(len(data), len(keypoints), 3))
        bones = np.array(
            [
                (keypoints.index(a), keypoints.index(b))
                for a, b in HUMAN_BONES
                if a in keypoints and b in keypoints
            ],
            dtype=np.int64,
        ).reshape(-1, 2)
        scene = self.server.scene
        with self.server.atomic():
            root = scene.add_frame(
                "/human", show_axes=False, position=(0.0, 0.0, self.visual.root_height)
            )
            cloud = scene.add_point_cloud(
                "/human/joints",
                points=np.zeros((len(keypoints), 3), np.float32),
                colors=HUMAN_COLOUR,
                point_size=0.04,
                point_shape="circle",
                precision="float32",
            )
            lines = scene.add_line_segments(
                "/human/bones",
                points=np.zeros((max(len(bones), 1), 2, 3), np.float32),
                colors=(70, 120, 220),
                thickness=0.02,
            )
        self._human = (points, bones, cloud, lines, root)

    def _remove_human(self) -> None:
        if self._human is not None:
            handle = self.server.scene.get_handle_by_name("/human")
            if handle is not None:
                handle.remove()
            self._human = None

    def _update_human(self, i: int) -> None:
        if self._human is None:
            return
        points, bones, cloud, lines, _ = self._human
        p = points[i]
        ok = np.isfinite(p).all(axis=1)
        if not ok.any():
            cloud.visible = False
            lines.visible = False
            return
        cloud.visible = True
        cloud.points = p[ok] if not ok.all() else p
        good = bones[ok[bones].all(axis=1)] if len(bones) else bones
        lines.visible = len(good) > 0
        if len(good):
            lines.points = p[good]

    # ---------------------------------------------------------------- base and payloads
    def set_base(self, base) -> None:
        """Move the loaded robot (and the human, drawn in its root frame) over the floor.

        Example::

            scene.load(rec); scene.set_base(np.c_[x, y, yaw])   # (T, 3): m, m, rad per frame

        ``base`` is one ``(x, y, yaw)`` per frame of the loaded recording (its root link above
        that point of the floor, turned by ``yaw`` about z); None puts it back at the origin.
        Ghosts keep their own places. Loading another recording resets it.
        """
        self._check_open()
        if base is not None:
            b = np.asarray(base, dtype=np.float64)
            if b.shape != (self.n_frames, 3) or not np.all(np.isfinite(b)):
                raise SceneError(
                    f"base must be finite (x, y, yaw) per frame: shape ({self.n_frames}, 3), "
                    f"not {b.shape}"
                )
            base = b
        with self._lock:
            self._base = base
        self._show(self._frame, notify=False)

    def _update_base(self, i: int) -> None:
        robot = self._robots.get(self._main)  # type: ignore[arg-type]
        if robot is None:
            return
        x, y, yaw = (0.0, 0.0, 0.0) if self._base is None else self._base[i]
        pose = (float(x), float(y), float(yaw), robot.slug, id(self._human))
        if pose == self._base_shown:
            return
        self._base_shown = pose
        position = (float(x), float(y), self.visual.root_height)
        wxyz = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        robot.root.position = position  # type: ignore[attr-defined]
        robot.root.wxyz = wxyz  # type: ignore[attr-defined]
        if self._human is not None:
            self._human[4].position = position
            self._human[4].wxyz = wxyz

    def add_box(
        self,
        name: str,
        centres,
        wxyz=None,
        *,
        half_size: Sequence[float] = (0.2, 0.12, 0.075),
        colour: tuple[int, int, int] = (196, 140, 70),
    ) -> None:
        """Draw a box moving in the world frame (e.g. a payload), on the same clock.

        Example::

            scene.add_box("payload", centres, quats, half_size=(0.2, 0.12, 0.075))

        ``centres`` (T, 3) in metres and ``wxyz`` (T, 4; default level) per frame of the
        loaded recording; frames with NaN hide the box (not in play). Re-adding a name
        replaces it; loading another recording removes it.
        """
        self._check_open()
        c = np.asarray(centres, dtype=np.float64)
        q = np.tile([1.0, 0.0, 0.0, 0.0], (len(c), 1)) if wxyz is None else np.asarray(wxyz, float)
        if c.shape != (self.n_frames, 3) or q.shape != (self.n_frames, 4):
            raise SceneError(
                f"box {name!r}: centres ({c.shape}) and wxyz ({q.shape}) must have one row per "
                f"frame of the loaded recording ({self.n_frames}, 3) and ({self.n_frames}, 4)"
            )
        if not _SESSION_RE.match(name or ""):
            raise SceneError(f"box name {name!r}: letters, digits, '_' and '-' only")
        q = np.where(np.isfinite(q).all(axis=1, keepdims=True), q, [1.0, 0.0, 0.0, 0.0])
        with self._lock:
            self._remove_boxes(name)
            handle = self.server.scene.add_box(
                f"/props/{name}",
                color=colour,
                dimensions=tuple(2.0 * float(h) for h in half_size),
                visible=False,
            )
            self._boxes[name] = (handle, c, q)
        self._show(self._frame, notify=False)

    def box_node(self, name: str):
        """The viser handle of a box added with :meth:`add_box` (its pose is the frame's)."""
        if name not in self._boxes:
            raise SceneError(f"no box {name!r} in the scene; boxes: {', '.join(self._boxes)}")
        return self._boxes[name][0]

    def _remove_boxes(self, name: str | None = None) -> None:
        for key in [name] if name is not None else list(self._boxes):
            entry = self._boxes.pop(key, None)
            if entry is not None:
                entry[0].remove()

    def _update_boxes(self, i: int) -> None:
        for handle, centres, wxyz in self._boxes.values():
            p = centres[min(i, len(centres) - 1)]
            live = bool(np.all(np.isfinite(p)))
            if live:
                handle.position = tuple(float(v) for v in p)
                handle.wxyz = tuple(float(v) for v in wxyz[min(i, len(wxyz) - 1)])
            handle.visible = live

    # ---------------------------------------------------------------- trails
    def set_trail(
        self,
        seconds: float,
        keypoints: Sequence[str] | str | None = None,
        robots: Iterable[str] | None = None,
    ) -> None:
        """Draw the last ``seconds`` of some keypoints as fading lines; 0 removes the trails.

        Example::

            scene.set_trail(3.0)                                  # both palms, the main robot
            scene.set_trail(3.0, keypoints="all", robots=scene.robots)   # 21 keypoints, every robot

        ``keypoints`` are frames of the model (default :data:`DEFAULT_TRAIL_KEYPOINTS`; ``"all"``
        for the 21 keypoints of DTW); each trail has ``round(seconds * rate_hz)`` segments.
        """
        self._check_open()
        if not (seconds >= 0 and math.isfinite(seconds)):
            raise SceneError(f"trail length must be >= 0 seconds, not {seconds}")
        if keypoints == "all":
            chosen = tuple(self.visual.kinematics.keypoint_frames)
        elif keypoints is None:
            chosen = self._trail_keypoints
        else:
            chosen = (keypoints,) if isinstance(keypoints, str) else tuple(keypoints)
        for name in chosen:
            if not self.robot.model.existFrame(name):
                raise SceneError(f"trail keypoint {name!r} is not a frame of {self.robot.name}")
        names = None if robots is None else tuple(robots)
        with self._lock:
            if names is not None:
                for n in names:
                    self._get_robot(n)
            self._trail_s = float(seconds)
            self._trail_keypoints = chosen
            self._trail_robots = names
            self._build_trails()
            with self.server.atomic():
                for robot in self._robots.values():
                    self._update_trail(robot, self._frame)

    def trail_segments(self) -> int:
        """Segments per keypoint trail at full length (``round(seconds * rate_hz)``)."""
        if self._trail_s <= 0 or not math.isfinite(self._rate):
            return 0
        return int(round(self._trail_s * self._rate))

    def trail_node(self, robot: str | None = None):
        """The line-segments handle of a robot's trail, or None without one."""
        return self._get_robot(robot).trail_node

    def _build_trails(self) -> None:
        wanted = (self._main,) if self._trail_robots is None else self._trail_robots
        for robot in self._robots.values():
            if self._trail_s > 0 and robot.name in wanted:
                self._build_trail(robot)
            elif robot.trail_node is not None:
                robot.trail_node.remove()  # type: ignore[attr-defined]
                robot.trail_node, robot.trail_points, robot.trail_shape = None, None, -1

    def _build_trail(self, robot: _Robot) -> None:
        kin = Kinematics(self.robot, keypoint_frames=self._trail_keypoints)
        points = np.empty((len(robot.joints), len(self._trail_keypoints), 3), np.float32)
        for start in range(0, len(robot.joints), 8192):
            points[start : start + 8192] = kin.keypoints(robot.joints[start : start + 8192])
        if robot.trail_node is not None:
            robot.trail_node.remove()  # type: ignore[attr-defined]
        robot.trail_points = points
        robot.trail_node = self.server.scene.add_line_segments(
            f"{robot.slug}/trail",
            points=np.zeros((1, 2, 3), np.float32),
            colors=(0, 0, 0),
            thickness=0.008,
            visible=False,
        )
        robot.trail_shape = -1

    def _update_trail(self, robot: _Robot, i: int) -> None:
        if robot.trail_points is None or robot.trail_node is None:
            return
        n = min(self.trail_segments(), i)
        node = robot.trail_node
        if n <= 0:
            node.visible = False  # type: ignore[attr-defined]
            return
        window = robot.trail_points[i - n : i + 1]  # (n + 1, K, 3)
        segments = np.stack([window[:-1], window[1:]], axis=2)  # (n, K, 2, 3)
        node.points = np.ascontiguousarray(segments.transpose(1, 0, 2, 3).reshape(-1, 2, 3))  # type: ignore[attr-defined]
        if robot.trail_shape != n:  # colours fade from the floor's grey to the trail colour
            colour = np.array(robot.colour or (220, 40, 40), np.float32)
            fade = np.linspace(0.15, 1.0, n + 1, dtype=np.float32)[:, None]
            ramp = (235 * (1 - fade) + colour * fade).astype(np.uint8)  # (n + 1, 3)
            pair = np.stack([ramp[:-1], ramp[1:]], axis=1)  # (n, 2, 3)
            node.colors = np.ascontiguousarray(
                np.broadcast_to(pair, (len(self._trail_keypoints),) + pair.shape).reshape(-1, 2, 3)
            )  # type: ignore[attr-defined]
            robot.trail_shape = n
        node.visible = True  # type: ignore[attr-defined]

    # ---------------------------------------------------------------- time
    def on_frame(self, callback: FrameCallback) -> FrameCallback:
        """Call ``callback(frame)`` after every change of frame (usable as a decorator)."""
        with self._lock:
            self._callbacks.append(callback)
        return callback

    def remove_frame_callback(self, callback: FrameCallback) -> None:
        with self._lock:
            if callback in self._callbacks:
                self._callbacks.remove(callback)

    def set_frame(self, i: int, *, source: str | None = None) -> int:
        """Show frame ``i`` (clamped to the recording) and return it.

        ``source`` names who moved the cursor (e.g. ``"timeline"``), kept as
        :attr:`frame_source` until the next move, so that the page does not echo a position
        back to where it came from.

        Example::

            scene.set_frame(10**9) == scene.n_frames - 1      # True
        """
        return self._show(i, notify=None, source=source)

    @property
    def frame_source(self) -> str | None:
        """Who showed the current frame (``source`` of the last move; None: the scene itself)."""
        return self._frame_source

    def _show(self, i: int, notify: bool | None, source: str | None = None) -> int:
        """Pose everything at frame ``i``; callbacks run if the frame changed (or ``notify``)."""
        self._check_open()
        self.last_active = time.monotonic()
        with self._lock:
            i = int(min(max(int(i), 0), self.n_frames - 1))
            changed = i != self._frame if notify is None else notify
            self._frame = i
            self._frame_source = source
            with self.server.atomic():
                for robot in self._robots.values():
                    robot.apply(i)
                    self._update_trail(robot, i)
                self._update_base(i)
                self._update_human(i)
                self._update_boxes(i)
                now = time.monotonic()
                if self._gui is not None and (
                    source != "timeline" or now - self._gui_at >= GUI_SLIDER_S
                ):
                    self._gui[0].value = i  # the timeline shows the cursor while it is dragged
                    self._gui_at = now
            callbacks = tuple(self._callbacks) if changed else ()
        for cb in callbacks:
            try:
                cb(i)
            except Exception:  # a broken listener must not stop playback
                log.exception("scene frame callback %r failed", cb)
        return i

    def set_time(self, t_s: float, *, source: str | None = None) -> int:
        """Show the frame nearest to ``t_s`` seconds after the first one; returns the frame."""
        times = self._times
        j = int(np.searchsorted(times, t_s))
        if j >= len(times):
            j = len(times) - 1
        elif j > 0 and (t_s - times[j - 1]) <= (times[j] - t_s):
            j -= 1
        return self.set_frame(j, source=source)

    def step(self, n: int = 1) -> int:
        """Pause, then move ``n`` frames (negative: back); returns the frame."""
        self.pause()
        return self.set_frame(self._frame + int(n))

    def play(self, speed: float = 1.0) -> None:
        """Play from the frame shown at the recording's rate times ``speed``, in a thread.

        Frames are dropped when drawing falls behind; playback stops at the last frame (from the
        last frame, it restarts at the first). Calling it while playing changes the speed.
        """
        self._check_open()
        if not (speed > 0 and math.isfinite(speed)):
            raise SceneError(f"speed must be a positive number, not {speed}")
        if self.n_frames < 2:
            return
        self.pause()
        with self._lock:
            if self._frame >= self.n_frames - 1:
                self.set_frame(0)
            self._speed = float(speed)
            self._stop_play = threading.Event()
            self._player = threading.Thread(
                target=self._run,
                args=(self._stop_play, float(speed)),
                name=f"scene-{self._port}-play",
                daemon=True,
            )
            self._player.start()
            if self._gui is not None:
                self._gui[1].label = "Pause"

    def pause(self) -> None:
        """Stop playback (no-op when paused)."""
        with self._lock:
            player, self._player = self._player, None
            self._stop_play.set()
        if player is not None and player is not threading.current_thread():
            player.join(timeout=5.0)
        if self._gui is not None and not self._closed:
            self._gui[1].label = "Play"

    def _run(self, stop: threading.Event, speed: float) -> None:
        times = self._times
        last = self._frame
        t0_wall, t0_rec = time.perf_counter(), times[last]
        while not stop.is_set() and not self._closed:
            if self._frame != last:  # someone scrubbed: continue from there
                last = self._frame
                t0_wall, t0_rec = time.perf_counter(), times[last]
            target = t0_rec + (time.perf_counter() - t0_wall) * speed
            i = int(np.searchsorted(times, target, side="right")) - 1
            i = min(max(i, last), len(times) - 1)
            if i != last:
                try:
                    last = self.set_frame(i)
                except SceneClosedError:
                    return
            if last >= len(times) - 1:
                break
            wait = (times[last + 1] - t0_rec) / speed - (time.perf_counter() - t0_wall)
            stop.wait(min(max(wait, 0.0), 0.5))
        if not stop.is_set() and self._gui is not None and not self._closed:
            self._gui[1].label = "Play"

    # ---------------------------------------------------------------- lifetime
    def close(self) -> None:
        """Stop playback and the viser server (idempotent)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        self._stop_play.set()
        player = self._player
        if player is not None and player is not threading.current_thread():
            player.join(timeout=5.0)
        with _quiet_viser():
            self.server.stop()

    def __enter__(self) -> RobotScene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ======================================================================================
# one scene per browser session
# ======================================================================================
def check_session_id(session_id: str) -> str:
    """``session_id`` if it is 1-128 characters of ``[A-Za-z0-9_-]``, else :class:`SceneError`."""
    if not isinstance(session_id, str) or not _SESSION_RE.match(session_id):
        raise SceneError(f"bad session id {session_id!r}: use 1-128 letters, digits, '_' or '-'")
    return session_id


def scene_state(scene) -> dict:
    """What a page asks of its scene to follow it (``/scene-state/<key>``): the recording, the
    frame, the time from the first frame, whether it plays, who moved it last, and the line
    the page shows under the view.

    >>> # scene_state(scene)["line"]
    >>> # 's01_session1 · frame 120 / 399 · t = 12.0 s · ergoCub (embedded description)'
    """
    if scene.n_frames == 0:
        return {"recording_id": "", "frame": 0, "n_frames": 0, "t_s": 0.0, "playing": False,
                "source": None, "line": ""}  # fmt: skip
    frame, robots = scene.frame, scene.robots
    shown = (
        f"{scene.recording_id}" if len(robots) <= 1
        else f"{scene.recording_id}: {', '.join(robots)}"
    )  # fmt: skip
    line = (
        f"{shown} · frame {frame} / {scene.n_frames - 1} · t = {scene.time_s:.1f} s"
        + (" · playing" if scene.playing else "")
        + f" · {scene.robot.name} ({scene.robot.source} description)"
    )
    return {"recording_id": scene.recording_id, "frame": int(frame), "n_frames": int(scene.n_frames),
            "t_s": round(float(scene.time_s), 6), "playing": bool(scene.playing),
            "speed": float(getattr(scene, "speed", 1.0)),
            "source": scene.frame_source, "line": line}  # fmt: skip


class _NoScene:
    """What a page without a 3D view poses: nothing (every call does nothing; it has no
    frames). Handlers use it as they use a :class:`RobotScene`."""

    n_frames = 0
    frame = 0
    time_s = 0.0
    playing = False
    recording_id = ""
    robots: tuple[str, ...] = ()
    frame_source = None
    closed = False

    def set_time(self, t_s: float, source: str | None = None) -> int:
        return -1

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        return lambda *args, **kwargs: None


#: The stand-in scene of a page the server has no 3D view for (:class:`SceneLimitError`).
NO_SCENE = _NoScene()


class SceneManager:
    """One :class:`RobotScene` per browser session, closed when idle or when too many are open.

    Example::

        scenes = SceneManager(max_scenes=8, idle_minutes=30)
        scene = scenes.get(session_hash)          # created on first use
        scene.port                                # its loopback port (app.proxy serves it)
        key = scenes.key(session_hash)            # the page loads it from /scene/<key>/
        scenes.session_of(key) == session_hash    # True
        scenes.close(session_hash); scenes.close_all()

    Each scene has a *key*, a random 128-bit token made with it: the scene is reachable only
    through its key (:mod:`app.proxy`), which only the page of its own session learns. The key
    is what authorises a browser to see the scene, so that the page can load it from another
    site name, where the login cookie is not sent.

    A scene is idle when no browser is connected to it and nothing touched it (``get``,
    ``find``, ``touch``, a frame change) for ``idle_minutes``; idle scenes are closed on every
    ``get`` and by a janitor thread every ``janitor_s`` seconds. When ``max_scenes`` are open,
    the least recently used scene that has had no browser for ``grace_s`` makes room (a
    younger one belongs to a page whose view has not connected yet); if there is none,
    :class:`SceneLimitError` (the page then works without a 3D view). A session keeps its key
    when its scene is closed this way, so a page whose scene is made again gets its view back.
    The robot model is loaded once and shared.
    """

    def __init__(
        self,
        robot: RobotModel | None = None,
        *,
        max_scenes: int = 24,
        idle_minutes: float = 30.0,
        factory: Callable[[], RobotScene] | None = None,
        janitor_s: float | None = 60.0,
        grace_s: float = 60.0,
    ) -> None:
        if max_scenes < 1:
            raise SceneError(f"max_scenes must be >= 1, not {max_scenes}")
        self._robot = robot
        self._fixed_robot = robot is not None
        self._found = None  # installed descriptions (searched once)
        self._loaded: dict[str, RobotModel] = {}  # by URDF path
        self._robot_lock = threading.Lock()
        self._factory = factory
        self.max_scenes = int(max_scenes)
        self.idle_s = float(idle_minutes) * 60.0
        self.grace_s = float(grace_s)
        self._scenes: dict[str, RobotScene] = {}
        self._touched: dict[str, float] = {}
        self._keys: dict[str, str] = {}  # session id -> key
        self._sessions: dict[str, str] = {}  # key -> session id
        self._owners: dict[str, str] = {}  # session id -> logged-in user
        self._lock = threading.RLock()
        self._closing = threading.Event()
        self._janitor: threading.Thread | None = None
        if janitor_s is not None and janitor_s > 0:
            self._janitor = threading.Thread(
                target=self._sweep, args=(float(janitor_s),), name="scene-janitor", daemon=True
            )
            self._janitor.start()

    @property
    def robot(self) -> RobotModel:
        """The description new scenes start with (loaded on first use)."""
        with self._lock:
            if self._robot is None:
                self._robot = default_robot()
            return self._robot

    def robot_for(self, robot_name: str | None) -> tuple[RobotModel, str]:
        """The description to draw a recording of ``robot_name`` with, and why it was chosen.

        Example::

            robot, why = scenes.robot_for(rec.meta.robot)     # e.g. "ergoCubSN001"
            scene.load(rec, robot=robot)

        With a robot given to the manager, always that one. Otherwise
        :func:`robot_model.robot_for_log` picks among the installed descriptions (searched
        once per manager); each description is loaded once, and one whose meshes cannot be
        loaded is replaced by the embedded model (as :func:`default_robot` does).
        """
        from robot_model import discover_robots, robot_for_log

        if self._fixed_robot:
            robot = self.robot
            return robot, f"{robot.name} ({robot.source} description, fixed for this app)"
        with self._robot_lock:  # not the scenes' lock: loading meshes takes a while
            if self._found is None:
                self._found = discover_robots()
            choice = robot_for_log(robot_name, found=self._found)
            key = str(choice.urdf)
            robot = self._loaded.get(key)
            if robot is None:
                robot = choice.load()
                if robot.visual_model is None:
                    robot = load_ergocub(prefer_real=False)
                self._loaded[key] = robot
            why = choice.reason
            if robot.source == "embedded" and choice.source == "real":
                why += (
                    "; its meshes cannot be loaded, so the embedded model (SN001 kinematics, "
                    "primitive visuals) is drawn"
                )
            return robot, why

    def _new_scene(self) -> RobotScene:
        # no controls of viser's in the view: the page's transport row is the only one
        return self._factory() if self._factory is not None else RobotScene(self.robot, gui=False)

    def get(self, session_id: str) -> RobotScene:
        """The session's scene, created (and started) if it has none."""
        check_session_id(session_id)
        with self._lock:
            self.evict_idle()
            scene = self._scenes.get(session_id)
            if scene is not None and not scene.closed:
                self._touched[session_id] = time.monotonic()
                return scene
            now = time.monotonic()
            while len(self._scenes) >= self.max_scenes:
                # a scene without a browser for a while is a closed tab's; a young one is a
                # tab whose 3D view has not connected yet, and is never taken from it
                free = [s for s in self._scenes if self._scenes[s].n_clients == 0
                        and now - self._last_used(s) >= self.grace_s]  # fmt: skip
                if not free:
                    raise SceneLimitError(
                        f"all {len(self._scenes)} 3D views of this server are in use "
                        f"(max_scenes={self.max_scenes}); this page works without one"
                    )
                self.close(min(free, key=lambda s: self._last_used(s)), keep_key=True)
            scene = self._new_scene()
            self._scenes[session_id] = scene
            self._touched[session_id] = now
            # a session keeps its key: a page whose scene was closed gets its view back
            key = self._keys.get(session_id) or secrets.token_urlsafe(16)
            self._keys[session_id], self._sessions[key] = key, session_id
            while len(self._keys) > 4 * self.max_scenes + len(self._scenes):  # bounded memory
                old = next(s for s in self._keys if s not in self._scenes)
                self._sessions.pop(self._keys.pop(old), None)
            return scene

    def view_of(self, session_id: str):
        """:meth:`get`, or :data:`NO_SCENE` when every 3D view is in use (the page goes on
        without one)."""
        try:
            return self.get(session_id)
        except SceneLimitError as e:
            log.warning("session %s: no 3D view (%s)", session_id[:8], e)
            return NO_SCENE

    def key(self, session_id: str) -> str:
        """The key of the session's open scene (:class:`SceneError` if it has none)."""
        with self._lock:
            key = self._keys.get(session_id)
            if key is None or session_id not in self._scenes:
                raise SceneError(f"session {session_id!r} has no open 3D scene")
            return key

    def session_of(self, key: str) -> str | None:
        """The session whose scene has this key, or None."""
        if not isinstance(key, str):
            return None
        with self._lock:
            return self._sessions.get(key)

    def find(self, session_id: str) -> RobotScene | None:
        """The session's open scene, or None (never creates one); touches it."""
        if not isinstance(session_id, str) or not _SESSION_RE.match(session_id):
            return None
        with self._lock:
            scene = self._scenes.get(session_id)
            if scene is None or scene.closed:
                return None
            self._touched[session_id] = time.monotonic()
            return scene

    def touch(self, session_id: str) -> None:
        with self._lock:
            if session_id in self._scenes:
                self._touched[session_id] = time.monotonic()

    def owns_port(self, port: int) -> bool:
        """Whether ``port`` is the loopback port of one of the open scenes."""
        with self._lock:
            return any(s.port == port and not s.closed for s in self._scenes.values())

    def _last_used(self, session_id: str) -> float:
        scene = self._scenes[session_id]
        return max(self._touched.get(session_id, 0.0), scene.last_active)

    def evict_idle(self, now: float | None = None) -> list[str]:
        """Close the idle scenes (see the class docstring); returns their session ids."""
        now = time.monotonic() if now is None else now
        with self._lock:
            idle = [
                s
                for s, scene in self._scenes.items()
                if scene.closed
                or (now - self._last_used(s) >= self.idle_s and scene.n_clients == 0)
            ]
            for s in idle:
                self.close(s, keep_key=True)
            return idle

    def close(self, session_id: str, *, keep_key: bool = False) -> bool:
        """Close a session's scene; False if it had none. ``keep_key``: the session's next
        scene gets the same key (its page's 3D view reconnects to it)."""
        with self._lock:
            scene = self._scenes.pop(session_id, None)
            self._touched.pop(session_id, None)
            if not keep_key:
                self._sessions.pop(self._keys.pop(session_id, ""), None)
        if scene is None:
            return False
        scene.close()
        return True

    def set_owner(self, session_id: str, user: str | None) -> None:
        """Remember who is logged in on a session (its scene closes when they log out)."""
        if user:
            with self._lock:
                self._owners[session_id] = user

    def close_owner(self, user: str) -> int:
        """Close the scenes of every session of ``user`` (at logout: their keys die with the
        login); returns how many were open."""
        with self._lock:
            mine = [s for s, u in self._owners.items() if u == user]
            for s in mine:
                self._owners.pop(s, None)
        return sum(self.close(s) for s in mine)

    def close_all(self) -> None:
        """Close every scene and stop the janitor."""
        self._closing.set()
        with self._lock:
            sessions = list(self._scenes)
        for s in sessions:
            self.close(s)

    def _sweep(self, interval: float) -> None:
        while not self._closing.wait(interval):
            try:
                self.evict_idle()
            except Exception:  # pragma: no cover - keep the janitor alive
                log.exception("closing idle scenes failed")

    @property
    def sessions(self) -> tuple[str, ...]:
        with self._lock:
            return tuple(self._scenes)

    def __len__(self) -> int:
        return len(self._scenes)

    def __contains__(self, session_id: object) -> bool:
        return session_id in self._scenes
