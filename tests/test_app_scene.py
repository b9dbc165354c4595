"""The 3D scene (app.scene) and its reverse proxy (app.proxy): nodes, poses, time, HTTP, websockets, browser."""

from __future__ import annotations

import asyncio
import dataclasses
import io
import math
import socket
import threading
import time

import httpx
import numpy as np
import pinocchio as pin
import pytest
import uvicorn
import viser
from conftest import CHROMIUM, chromium
from fastapi import FastAPI
from websockets.asyncio.client import connect as ws_connect
from websockets.exceptions import ConnectionClosed, InvalidStatus

from app.proxy import scene_router, scene_src
from app.scene import RobotScene, SceneError, SceneManager
from neme.recording import Channel, Recording
from neme.synth.human_motion import column_names
from robot_model import Kinematics, load_ergocub, load_mesh

RATE_HZ = 10.0
T = 200
L_SHOULDER_PITCH, L_ELBOW = 7, 10  # columns of the joints channel


# ---------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def robot():
    return load_ergocub(prefer_real=False)


@pytest.fixture(scope="module")
def kin(robot):
    return Kinematics(robot)


def make_recording(n: int = T, seed: int = 0) -> Recording:
    """Smooth random joints, the left arm raised from frame n // 2, a human 1.2 m in front."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / RATE_HZ
    q = 0.3 * np.sin(t[:, None] * rng.uniform(0.2, 1.0, 21) + rng.uniform(0, 6, 21))
    q[n // 2 :, L_SHOULDER_PITCH] = -1.6
    q[n // 2 :, L_ELBOW] = 1.3
    human = np.tile(rng.normal(0.0, 0.2, 45), (n, 1))
    human[:, 0::3] += 1.2
    human += 0.01 * t[:, None]
    human[7, :3] = np.nan  # one undetected keypoint ("head")
    return Recording.from_arrays(
        1_700_000_000.0 + t,
        joints=q,
        walking=np.zeros((n, 3)),
        currents=np.zeros((n, 8)),
        extra={"human": Channel("human", tuple(column_names()), human, "m")},
    )


@pytest.fixture(scope="module")
def recording() -> Recording:
    return make_recording()


@pytest.fixture(scope="module")
def scene(robot, recording):
    s = RobotScene(robot)
    s.load(recording)
    yield s
    s.close()


def pose_of(handle) -> np.ndarray:
    """The 4x4 transform of a viser node relative to its parent."""
    M = np.eye(4)
    w, x, y, z = handle.wxyz
    M[:3, :3] = pin.Quaternion(w, x, y, z).toRotationMatrix()
    M[:3, 3] = handle.position
    return M


def same_rotation(wxyz: np.ndarray, R: np.ndarray) -> bool:
    """Whether the quaternion w, x, y, z is the rotation matrix R (by Pinocchio's conversion)."""
    x, y, z, w = pin.Quaternion(R).coeffs()
    return abs(abs(float(np.dot(wxyz, (w, x, y, z)))) - 1.0) < 1e-5


# ---------------------------------------------------------------------------- the scene
def test_scene_has_one_node_per_visual_geometry(scene, robot):
    nodes = scene.geometry_nodes()
    names = [g.name for g in robot.visual_model.geometryObjects]
    assert sorted(nodes) == sorted(names)
    assert all(scene.server.scene.get_handle_by_name(h.name) is h for h in nodes.values())
    np.testing.assert_allclose(
        scene.robot_root().position, (0, 0, 0.7793), atol=1e-4
    )  # root_link above the sole


def test_set_frame_moves_the_hand_to_its_forward_kinematics(scene, recording, kin):
    for i in (0, 57, T - 1):
        assert scene.set_frame(i) == i and scene.frame == i
        M = kin.poses(recording.joints[i], frames=["l_hand_palm"])[0]
        hand = scene.link_node("l_hand_palm")
        np.testing.assert_allclose(hand.position, M[:3, 3], atol=1e-6)
        assert same_rotation(hand.wxyz, M[:3, :3])


def test_every_geometry_is_where_pinocchio_places_it(scene, robot, recording, kin):
    i = 123
    scene.set_frame(i)
    model, geom = robot.model, robot.visual_model
    data, gdata = model.createData(), geom.createData()
    q = kin.full_configuration(recording.joints[i])
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    pin.updateGeometryPlacements(model, data, geom, gdata)
    base = data.oMf[model.getFrameId("root_link")].inverse()
    nodes = scene.geometry_nodes()
    for gid, g in enumerate(geom.geometryObjects):
        part = nodes[g.name]
        anchor = scene.server.scene.get_handle_by_name(part.name.rsplit("/", 1)[0])
        expected = (base * gdata.oMg[gid]).homogeneous
        np.testing.assert_allclose(
            pose_of(anchor) @ pose_of(part), expected, atol=1e-6, err_msg=g.name
        )


def test_loading_another_recording_keeps_the_nodes_and_drops_the_ghosts(robot, kin):
    with RobotScene(robot, gui=False) as s:
        first, second = make_recording(300, seed=1), make_recording(5000, seed=2)
        first = dataclasses.replace(first, meta=dataclasses.replace(first.meta, id="first"))
        second = dataclasses.replace(second, meta=dataclasses.replace(second.meta, id="second"))
        s.load(first)
        s.add_robot("ghost", first.joints)
        nodes = s.geometry_nodes()
        assert s.recording_id == "first"
        s.load(second, label="session 2")
        assert s.recording_id == "second"
        assert s.robots == ("session 2",) and s.n_frames == 5000 and s.frame == 0
        assert s.geometry_nodes() == nodes  # the same handles: meshes are not sent again
        s.set_frame(4321)  # maybe before the background thread got there
        M = kin.poses(second.joints[4321], frames=["l_hand_palm"])[0]
        np.testing.assert_allclose(s.link_node("l_hand_palm").position, M[:3, 3], atol=1e-6)
        assert s.wait_loaded(10.0)


def test_set_time_and_step_pick_the_nearest_frame(scene):
    assert scene.set_time(3.04, source="timeline") == 30 and abs(scene.time_s - 3.0) < 1e-9
    assert scene.frame_source == "timeline"  # who moved the cursor, until the next move
    scene.set_frame(12)
    assert scene.frame_source is None
    assert scene.set_time(3.06) == 31
    assert scene.set_time(-5.0) == 0 and scene.set_time(1e9) == T - 1
    assert scene.set_frame(10**9) == T - 1
    assert scene.step(-5) == T - 6


def test_ghosts_stand_beside_and_follow_the_same_clock(robot, recording, kin):
    with RobotScene(robot, gui=False) as s:
        s.load(recording)
        other = recording.joints[::-1].copy()
        s.add_robot("policy A", other)
        s.add_robot("policy B", recording.joints, colour=(10, 200, 10), offset=(0.5, -2.0, 0.0))
        s.add_robot("policy C", recording.joints)
        assert s.robots == ("teleoperated", "policy A", "policy B", "policy C")
        np.testing.assert_allclose(s.robot_root("policy A").position, (0, 0.9, 0.7793), atol=1e-4)
        np.testing.assert_allclose(
            s.robot_root("policy B").position, (0.5, -2.0, 0.7793), atol=1e-4
        )
        np.testing.assert_allclose(s.robot_root("policy C").position, (0, -0.9, 0.7793), atol=1e-4)
        s.set_frame(40)
        expected = kin.poses(other[40], frames=["l_hand_palm"])[0, :3, 3]
        np.testing.assert_allclose(
            s.link_node("l_hand_palm", "policy A").position, expected, atol=1e-6
        )
        own = kin.poses(recording.joints[40], frames=["l_hand_palm"])[0, :3, 3]
        np.testing.assert_allclose(s.link_node("l_hand_palm").position, own, atol=1e-6)
        with pytest.raises(SceneError, match="one row per frame"):
            s.add_robot("short", other[:10])
        with pytest.raises(SceneError, match=r"expected \(T, 21\)"):  # the visual's check
            s.add_robot("narrow", other[:, :20])
        s.remove_robot("policy B")
        assert "policy B" not in s.robots
        assert (
            s.server.scene.get_handle_by_name(s.geometry_nodes("policy A")["head_0"].name)
            is not None
        )
        with pytest.raises(SceneError):
            s.remove_robot("teleoperated")


def test_the_camera_steps_back_to_show_every_robot_and_returns(robot, recording):
    def distance(s) -> float:
        cam = s.server.initial_camera
        return float(np.linalg.norm(np.asarray(cam.position) - np.asarray(cam.look_at)))

    with RobotScene(robot, gui=False) as s:
        s.load(recording)
        alone, zoom_alone = distance(s), s.camera_zoom  # the robot and its human in view
        s.add_robot("policy A", recording.joints)
        s.add_robot("policy B", recording.joints)  # at y = +0.9 and -0.9
        wide = distance(s)
        assert s.camera_zoom >= 1.5 and wide > 1.1 * alone
        # the view's half-width at the ghosts' distance covers them (and half a robot more)
        half_fov = math.atan(math.tan(s.server.initial_camera.fov / 2) * 456 / 520)
        assert (wide - 0.9) * math.tan(half_fov) > 0.9 + 0.3
        s.remove_robot("policy B")
        assert alone < distance(s) <= wide
        s.load(recording)  # ghosts go with the recording
        assert distance(s) == pytest.approx(alone) and s.camera_zoom == zoom_alone


def test_the_camera_keeps_a_far_human_in_view(robot):
    rec = make_recording()
    far = rec.channels["human"].data.copy()
    far[:, 0::3] += 2.3  # 3.5 m in front of the robot: out of the default view
    rec = dataclasses.replace(
        rec,
        channels={**rec.channels, "human": dataclasses.replace(rec.channels["human"], data=far)},
    )

    def inside(s, points) -> bool:
        cam = s.server.initial_camera
        eye, target = np.asarray(cam.position), np.asarray(cam.look_at)
        axis = (target - eye) / np.linalg.norm(target - eye)
        half = math.atan(math.tan(cam.fov / 2) * 456 / 520)
        rays = points - eye
        return bool(np.all(rays @ axis / np.linalg.norm(rays, axis=1) > math.cos(half)))

    with RobotScene(robot, gui=False) as s:
        s.load(make_recording())
        near_zoom = s.camera_zoom
        s.load(rec)
        pts = far.reshape(len(far), -1, 3)[:, :, :].reshape(-1, 3)
        pts = pts[np.isfinite(pts).all(axis=1)] + (0.0, 0.0, s.visual.root_height)
        assert s.camera_zoom > near_zoom and inside(s, pts)


def test_trail_covers_the_last_seconds_of_the_hands(scene, recording, kin):
    scene.set_trail(2.0)
    try:
        assert scene.trail_segments() == 20  # 2 s at 10 Hz
        scene.set_frame(100)
        node = scene.trail_node()
        assert node.visible and node.points.shape == (2 * 20, 2, 3)  # two palms
        palms = kin.poses(recording.joints[80:101], frames=["l_hand_palm"])[:, 0, :3, 3]
        np.testing.assert_allclose(node.points[:20, 0], palms[:-1], atol=1e-5)
        np.testing.assert_allclose(node.points[19, 1], palms[-1], atol=1e-5)
        scene.set_frame(5)  # only 5 frames of history so far
        assert scene.trail_node().points.shape == (2 * 5, 2, 3)
        scene.set_trail(1.0, keypoints="all")
        scene.set_frame(50)
        assert scene.trail_node().points.shape == (21 * 10, 2, 3)
    finally:
        scene.set_trail(0)
    assert scene.trail_node() is None


def test_human_skeleton_follows_the_recording(scene, recording):
    scene.set_frame(60)
    joints = scene.server.scene.get_handle_by_name("/human/joints")
    bones = scene.server.scene.get_handle_by_name("/human/bones")
    expected = recording.channels["human"].data[60].reshape(15, 3)
    np.testing.assert_allclose(joints.points, expected, atol=1e-5)
    assert bones.points.shape == (14, 2, 3)
    scene.set_frame(7)  # the head is missing there: its point and bone are not drawn
    assert joints.points.shape == (14, 3) and bones.points.shape == (13, 2, 3)


def test_play_advances_at_the_recording_rate_and_pause_stops(robot):
    with RobotScene(robot, gui=True) as s:
        s.load(make_recording(400))
        seen: list[int] = []
        s.on_frame(seen.append)
        s.play(speed=4.0)  # 40 frames/s
        time.sleep(0.5)
        s.pause()
        assert not s.playing
        advanced = s.frame
        assert 8 <= advanced <= 30, advanced
        assert seen and seen == sorted(seen) and seen[-1] == advanced
        time.sleep(0.25)
        assert s.frame == advanced  # paused
        s.set_frame(390)
        s.play(speed=8.0)
        deadline = time.monotonic() + 5
        while s.playing and time.monotonic() < deadline:
            time.sleep(0.02)
        assert not s.playing and s.frame == 399  # stops at the end
        with pytest.raises(SceneError):
            s.play(speed=0)


def test_scene_manager_creates_evicts_and_closes(robot):
    made: list[RobotScene] = []

    def factory() -> RobotScene:
        made.append(RobotScene(robot, gui=False))
        return made[-1]

    scenes = SceneManager(robot, max_scenes=2, idle_minutes=10, factory=factory, janitor_s=None,
                          grace_s=0)  # fmt: skip
    try:
        a = scenes.get("tab-a")
        assert scenes.get("tab-a") is a and scenes.find("tab-a") is a
        assert scenes.find("tab-zz") is None and "tab-zz" not in scenes  # find never creates
        with pytest.raises(SceneError):
            scenes.get("../etc")
        b = scenes.get("tab-b")
        assert a.port != b.port and scenes.owns_port(a.port)
        scenes.get("tab-a")  # a is now the most recently used
        c = scenes.get("tab-c")  # over the limit: the least recently used (b) is closed
        assert b.closed and not a.closed and set(scenes.sessions) == {"tab-a", "tab-c"}
        assert scenes.evict_idle(now=time.monotonic() + 11 * 60) == ["tab-a", "tab-c"]
        assert a.closed and c.closed and len(scenes) == 0
        scenes.get("tab-d")
    finally:
        scenes.close_all()
    assert all(s.closed for s in made) and len(scenes) == 0


def test_a_young_view_is_never_taken_and_a_page_keeps_its_key(robot):
    from app.scene import NO_SCENE, SceneLimitError

    def factory() -> RobotScene:
        return RobotScene(robot, gui=False)

    young = SceneManager(robot, max_scenes=2, factory=factory, janitor_s=None, grace_s=60)
    try:
        young.get("tab-a"), young.get("tab-b")  # their pages have not connected yet
        with pytest.raises(SceneLimitError, match="this page works without one"):
            young.get("tab-c")
        assert young.view_of("tab-c") is NO_SCENE and NO_SCENE.set_time(3.0) == -1
        assert set(young.sessions) == {"tab-a", "tab-b"}  # nobody lost their view
    finally:
        young.close_all()
    scenes = SceneManager(robot, max_scenes=2, factory=factory, janitor_s=None, grace_s=0)
    try:
        scenes.get("tab-a"), scenes.get("tab-b")
        key_a = scenes.key("tab-a")
        scenes.get("tab-b")
        scenes.get("tab-c")  # takes tab a's view (the least recently used, no browser)
        assert "tab-a" not in scenes and scenes.session_of(key_a) == "tab-a"
        scenes.get("tab-a")  # made again: the page's iframe key still leads to it
        assert scenes.key("tab-a") == key_a
        scenes.close("tab-a")  # a plain close forgets it
        assert scenes.session_of(key_a) is None
    finally:
        scenes.close_all()


def test_real_meshes_load_for_sn002(shared_robots, recording):
    robot = load_ergocub("ergoCubSN002", path=shared_robots)
    assert robot.source == "real"
    with RobotScene(robot, gui=False) as s:
        s.load(recording.slice(0, 20))
        nodes = s.geometry_nodes()
        assert len(nodes) == robot.visual_model.ngeoms
        assert {p.shape for p in s.visual.parts} == {"mesh"}
        head = next(p for p in s.visual.parts if p.name == "head_0")
        size = np.ptp(load_mesh(head.mesh_path).vertices, axis=0) * np.array(head.scale)
        assert 0.1 < size.max() < 0.5  # millimetres scaled to metres
        s.set_frame(15)
        M = Kinematics(robot).poses(recording.joints[15], frames=["r_hand_palm"])[0]
        np.testing.assert_allclose(s.link_node("r_hand_palm").position, M[:3, 3], atol=1e-6)


def test_each_recording_is_drawn_with_the_description_of_its_robot(
    shared_robots, recording, monkeypatch
):
    from robot_model.discovery import MODEL_PATH_VARIABLES

    for variable in MODEL_PATH_VARIABLES:
        monkeypatch.delenv(variable, raising=False)
    monkeypatch.setenv("GAZEBO_MODEL_PATH", str(shared_robots))
    scenes = SceneManager(janitor_s=None)
    try:
        sn2, why = scenes.robot_for("ergoCubSN002")
        assert (
            sn2.source == "real" and "ergoCubSN002" in str(sn2.urdf) and "GAZEBO_MODEL_PATH" in why
        )
        assert scenes.robot_for("ergoCubSN002")[0] is sn2  # loaded once
        sn1, why = scenes.robot_for(None)  # a log naming no robot: SN001
        assert "ergoCubSN001" in why
        if load_ergocub("ergoCubSN001", path=shared_robots).visual_model is None:
            assert sn1.source == "embedded" and "meshes cannot be loaded" in why
        else:
            assert "ergoCubSN001" in str(sn1.urdf)
        near, why = scenes.robot_for("ergoCubSN003")
        assert near is sn2 and "closest" in why  # the nearest installed unit
        scene = scenes.get("tab-r")
        scene.load(recording.slice(0, 20), robot=sn2)
        assert scene.robot is sn2 and {p.shape for p in scene.visual.parts} == {"mesh"}
        assert len(scene.geometry_nodes()) == sn2.visual_model.ngeoms
        scene.set_frame(7)
        M = Kinematics(sn2).poses(recording.joints[7], frames=["r_hand_palm"])[0]
        np.testing.assert_allclose(scene.link_node("r_hand_palm").position, M[:3, 3], atol=1e-6)
        scene.load(recording.slice(0, 20), robot=sn1)  # another robot's log
        assert scene.robot is sn1 and len(scene.geometry_nodes()) == sn1.visual_model.ngeoms
        scene.set_frame(7)
        M = Kinematics(sn1).poses(recording.joints[7], frames=["r_hand_palm"])[0]
        np.testing.assert_allclose(scene.link_node("r_hand_palm").position, M[:3, 3], atol=1e-6)
    finally:
        scenes.close_all()


def test_without_installed_descriptions_every_robot_is_the_embedded_one(robot, monkeypatch):
    from robot_model.discovery import MODEL_PATH_VARIABLES

    for variable in MODEL_PATH_VARIABLES:
        monkeypatch.delenv(variable, raising=False)
    scenes = SceneManager(janitor_s=None)
    fixed = SceneManager(robot, janitor_s=None)
    try:
        drawn, why = scenes.robot_for("ergoCubSN002")
        assert drawn.source == "embedded" and "embedded" in why
        assert fixed.robot_for("ergoCubSN002")[0] is robot  # a manager given a robot keeps it
    finally:
        scenes.close_all()
        fixed.close_all()


# ---------------------------------------------------------------------------- the proxy
class Served:
    """A FastAPI app run by uvicorn in a thread on a free loopback port."""

    def __init__(self, app: FastAPI) -> None:
        sock = socket.socket()
        sock.bind(("127.0.0.1", 0))
        self.port = sock.getsockname()[1]
        self.server = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="off"))
        self.thread = threading.Thread(
            target=self.server.run, kwargs={"sockets": [sock]}, daemon=True
        )
        self.thread.start()
        deadline = time.monotonic() + 10
        while not self.server.started and time.monotonic() < deadline:
            time.sleep(0.01)
        assert self.server.started

    def url(self, path: str, scheme: str = "http") -> str:
        return f"{scheme}://127.0.0.1:{self.port}{path}"

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=10)


@pytest.fixture(scope="module")
def proxied(robot, recording):
    scenes = SceneManager(robot, janitor_s=None)
    scenes.get("tab-1").load(recording)
    api = FastAPI()
    api.include_router(scene_router(scenes))
    srv = Served(api)
    yield scenes, srv, scenes.key("tab-1")
    srv.stop()
    scenes.close_all()


VISER_PROTOCOL = f"viser-v{viser.__version__}"


async def first_message(url: str, protocol: str = VISER_PROTOCOL, headers=None):
    async with ws_connect(
        url, subprotocols=[protocol], additional_headers=headers, open_timeout=10
    ) as ws:
        return ws.subprotocol, await asyncio.wait_for(ws.recv(), 10)


def test_proxy_serves_the_viser_page(proxied):
    _, srv, key = proxied
    page = httpx.get(srv.url(f"/scene/{key}/"), headers={"accept-encoding": "gzip"})
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    assert page.headers["content-encoding"] == "gzip"  # passed through, decoded by the client
    assert page.headers["referrer-policy"] == "no-referrer"  # the key does not leave in a referrer
    assert page.text.lstrip().lower().startswith("<!doctype html") and "viser" in page.text.lower()
    head = httpx.head(srv.url(f"/scene/{key}/"))
    assert head.status_code == 200 and head.content == b""
    bare = httpx.get(srv.url(f"/scene/{key}?x=1"))
    assert bare.status_code == 307 and bare.headers["location"] == f"{key}/?x=1"
    assert httpx.get(srv.url(f"/scene/{key}/no-such-file.js")).status_code == 404
    assert httpx.get(srv.url("/scene/unknown/")).status_code == 404
    assert httpx.get(srv.url("/scene/unknown")).status_code == 404


def test_a_scene_is_reached_by_its_key_only(proxied):
    scenes, srv, key = proxied
    assert len(key) >= 22 and key != "tab-1"
    assert httpx.get(srv.url("/scene/tab-1/")).status_code == 404  # not by its session id
    with pytest.raises(InvalidStatus):
        asyncio.run(first_message(srv.url("/scene/tab-1", "ws")))
    assert scenes.session_of(key) == "tab-1" and scenes.session_of("tab-1") is None
    scenes.get("tab-k")
    other = scenes.key("tab-k")
    assert other != key and httpx.get(srv.url(f"/scene/{other}/")).status_code == 200
    scenes.close("tab-k")  # a closed scene's key opens nothing, not even
    assert httpx.get(srv.url(f"/scene/{other}/")).status_code == 404  # the session's next scene
    scenes.get("tab-k")
    assert scenes.key("tab-k") != other and scenes.session_of(other) is None
    assert httpx.get(srv.url(f"/scene/{other}/")).status_code == 404
    scenes.close("tab-k")
    with pytest.raises(SceneError, match="tab-k"):
        scenes.key("tab-k")


def test_scene_src_loads_the_view_from_the_other_loopback_name():
    assert scene_src("K", "127.0.0.1:7860") == "http://localhost:7860/scene/K/"
    assert scene_src("K", "localhost:7860") == "http://127.0.0.1:7860/scene/K/"
    assert scene_src("K", "[::1]:7860") == "http://localhost:7860/scene/K/"
    assert scene_src("K", "127.0.0.1:7860", scheme="https") == "https://localhost:7860/scene/K/"
    assert scene_src("K", "127.0.0.1:7860", scene_host="same") == "/scene/K/"
    assert scene_src("K", "lab-pc:7860") == "/scene/K/"  # no known twin
    assert scene_src("K", "lab-pc:7860", scene_host="10.0.0.5") == "http://10.0.0.5:7860/scene/K/"
    assert scene_src("K", "lab-pc") == "/scene/K/"
    assert scene_src("K", "127.0.0.1") == "http://localhost/scene/K/"


def test_proxy_websocket_carries_viser_messages_and_close_codes(proxied):
    scenes, srv, key = proxied
    protocol, message = asyncio.run(first_message(srv.url(f"/scene/{key}", "ws")))
    assert protocol == VISER_PROTOCOL and isinstance(message, bytes) and len(message) > 100

    async def wrong_version() -> int | None:
        async with ws_connect(srv.url(f"/scene/{key}", "ws"), subprotocols=["viser-v0.0.1"]) as ws:
            with pytest.raises(ConnectionClosed):
                await asyncio.wait_for(ws.recv(), 10)
            return ws.close_code

    assert asyncio.run(wrong_version()) == 1002  # viser's version-mismatch close, passed through

    scenes.get("tab-2")
    key2 = scenes.key("tab-2")

    async def scene_closes() -> int | None:
        async with ws_connect(srv.url(f"/scene/{key2}", "ws"), subprotocols=[VISER_PROTOCOL]) as ws:
            await asyncio.wait_for(ws.recv(), 10)
            await asyncio.get_running_loop().run_in_executor(None, scenes.close, "tab-2")
            with pytest.raises(ConnectionClosed):
                while True:
                    await asyncio.wait_for(ws.recv(), 10)
            return ws.close_code

    assert asyncio.run(scene_closes()) is not None
    with pytest.raises(InvalidStatus) as rejected:
        asyncio.run(first_message(srv.url("/scene/unknown", "ws")))
    assert rejected.value.response.status_code == 403


# ---------------------------------------------------------------------------- in a browser
def canvas_png(page) -> np.ndarray:
    from PIL import Image

    png = page.locator("canvas").first.screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def not_blank(img: np.ndarray) -> bool:
    colours = len(np.unique(img.reshape(-1, 3) // 8, axis=0))
    return float(img.std()) > 12.0 and colours > 50


@pytest.mark.browser
def test_scene_renders_through_the_proxy_in_chromium(proxied):
    playwright = pytest.importorskip("playwright.sync_api")
    if not CHROMIUM:
        pytest.skip("chromium is not installed")
    scenes, srv, key = proxied
    scene = scenes.get("tab-1")
    scene.set_frame(0)  # left arm down
    with playwright.sync_playwright() as p, chromium(p, "neme-scene-", 900, 640) as context:
        page = context.new_page()
        page.goto(srv.url(f"/scene/{key}/"))
        page.wait_for_selector("canvas", timeout=30_000)
        deadline = time.monotonic() + 30  # software WebGL: the first frames take seconds
        before = canvas_png(page)
        while not not_blank(before) and time.monotonic() < deadline:
            time.sleep(0.5)
            before = canvas_png(page)
        assert not_blank(before), (before.std(), len(np.unique(before.reshape(-1, 3), axis=0)))
        assert scene.n_clients == 1
        time.sleep(1.0)  # let the first render settle (lights, shadows)
        before = canvas_png(page)
        scene.set_frame(T - 1)  # left arm raised forward
        changed = 0.0
        while changed < 0.002 and time.monotonic() < deadline + 15:
            time.sleep(0.3)
            after = canvas_png(page)
            changed = (
                float((np.abs(after - before).max(axis=2) > 40).mean())
                if after.shape == before.shape
                else 1.0
            )
        assert changed >= 0.002, changed  # the arm moved on screen
        # the app's scenes have no controls of viser's own: the page's transport row is the one
        assert page.locator("input[type=number]").count() == 0
