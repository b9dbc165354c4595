"""The 3D scene on a long recording: load time (batched FK) and scrubbing rate against a per-frame FK loop.

Usage::

    python benchmarks/bench_scene.py [--frames 108000] [--calls 2000] [--robot PATH] [--no-browser]

On a synthetic trajectory of ``--frames`` frames at 10 Hz (default 3 hours), within the joint
limits, it times:

- building a :class:`RobotScene`, ``load`` (returns at once) and the background computation
  of the poses of every frame (blocks of batched forward kinematics);
- scrubbing: ``set_frame`` to random frames (assigning the precomputed poses inside one
  ``server.atomic()``), against the baseline that poses the same viser nodes directly, with
  ``Kinematics.poses`` for that one frame and the same assignments;

both without a browser and, when Chromium and Playwright are there, with one connected
through the app's proxy (``/scene/<key>/``). Prints calls/s and the ratio.
"""

from __future__ import annotations

import argparse
import socket
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from app.proxy import scene_router
from app.scene import RobotScene, SceneManager
from neme.recording import Recording
from robot_model import load_ergocub, rotation_to_wxyz

CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]


def synthetic_recording(robot, frames: int, seed: int = 0) -> Recording:
    """Smooth joint trajectories within the limits, at 10 Hz."""
    model = robot.model
    from robot_model import CONTROLLED_JOINTS

    idx = [model.joints[model.getJointId(n)].idx_q for n in CONTROLLED_JOINTS]
    lo, hi = model.lowerPositionLimit[idx], model.upperPositionLimit[idx]
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / 10.0
    phase = np.sin(t[:, None] * rng.uniform(0.05, 0.5, len(idx)) + rng.uniform(0, 6, len(idx)))
    q = lo + (hi - lo) * (0.5 + 0.45 * phase)
    return Recording.from_arrays(
        t, joints=q, walking=np.zeros((frames, 3)), currents=np.zeros((frames, 8))
    )


def scrub(scene: RobotScene, frames: np.ndarray) -> float:
    """set_frame calls per second over the given frames."""
    start = time.perf_counter()
    for i in frames:
        scene.set_frame(int(i))
    return len(frames) / (time.perf_counter() - start)


def baseline(scene: RobotScene, joints: np.ndarray, frames: np.ndarray) -> float:
    """The same node updates, with forward kinematics of each frame when it is shown."""
    kin = scene.visual.kinematics
    anchors = scene.visual.anchors
    handles = [scene.link_node(a) for a in anchors]
    start = time.perf_counter()
    for i in frames:
        M = kin.poses(joints[int(i)][None], frames=anchors)[0]
        wxyz = rotation_to_wxyz(M[:, :3, :3])
        with scene.server.atomic():
            for h, p, w in zip(handles, M[:, :3, 3], wxyz):
                h.position = p
                h.wxyz = w
    return len(frames) / (time.perf_counter() - start)


def serve(app):
    import uvicorn

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="off"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.01)
    return server, thread, sock.getsockname()[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=108_000, help="recording length (10 Hz)")
    parser.add_argument("--calls", type=int, default=2000, help="set_frame calls per measurement")
    parser.add_argument(
        "--robot",
        default=None,
        help="a real ergoCub (folder holding ergoCub/), e.g. "
        "../shared/robots; default the embedded description",
    )
    parser.add_argument("--no-browser", action="store_true", help="skip the connected-browser runs")
    args = parser.parse_args()

    robot = (
        load_ergocub("ergoCubSN002", path=args.robot)
        if args.robot
        else load_ergocub(prefer_real=False)
    )
    rec = synthetic_recording(robot, args.frames)
    rng = np.random.default_rng(1)
    frames = rng.integers(0, args.frames, args.calls)

    start = time.perf_counter()
    scenes = SceneManager(robot, janitor_s=None)
    scene = scenes.get("bench")
    built = time.perf_counter() - start
    start = time.perf_counter()
    scene.load(rec)
    returned = time.perf_counter() - start
    scene.wait_loaded()
    loaded = time.perf_counter() - start
    nodes = len(scene.visual.anchors)
    mb = args.frames * nodes * 7 * 4 / 1e6
    print(
        f"robot {robot.name} ({robot.source}): {len(scene.visual.parts)} visuals on {nodes} moving nodes"
    )
    print(
        f"scene build {built:.2f} s; load of {args.frames} frames returns in {returned:.3f} s, "
        f"all poses computed after {loaded:.2f} s ({args.frames / loaded:,.0f} frames/s, {mb:.0f} MB)"
    )
    fresh = synthetic_recording(robot, args.frames, seed=2)
    scene.load(fresh)
    start = time.perf_counter()
    cold = scrub(scene, frames[:200])  # right after load: some frames compute their block
    print(f"scrubbing right after load (poses still being computed): {cold:,.0f} set_frame/s")
    scene.wait_loaded()
    scene.load(rec)
    scene.wait_loaded()

    scrub(scene, frames[:100])  # warm up
    rows = [("no browser", scrub(scene, frames), baseline(scene, rec.joints, frames))]

    have_browser = not args.no_browser and Path("/usr/bin/chromium").is_file()
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        have_browser = False
    if have_browser:
        from fastapi import FastAPI

        app = FastAPI()
        app.include_router(scene_router(scenes))
        server, thread, port = serve(app)
        with sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
            context = p.chromium.launch_persistent_context(
                profile,
                executable_path="/usr/bin/chromium",
                args=CHROMIUM_ARGS,
                headless=True,
                viewport={"width": 900, "height": 640},
            )
            page = context.new_page()
            page.goto(f"http://127.0.0.1:{port}/scene/{scenes.key('bench')}/")
            page.wait_for_selector("canvas", timeout=30_000)
            deadline = time.monotonic() + 20
            while scene.n_clients == 0 and time.monotonic() < deadline:
                time.sleep(0.1)
            time.sleep(2.0)  # first render (software WebGL)
            rows.append(
                ("browser connected", scrub(scene, frames), baseline(scene, rec.joints, frames))
            )
            context.close()
        server.should_exit = True
        thread.join()
    elif not args.no_browser:
        print("(no Chromium/Playwright: connected-browser runs skipped)")
    scenes.close_all()

    print(f"{'scrubbing':<20} {'set_frame/s':>12} {'FK per frame/s':>15} {'ratio':>7}")
    for name, fast, slow in rows:
        print(f"{name:<20} {fast:>12,.0f} {slow:>15,.0f} {fast / slow:>6.1f}x")
    print("target: load < 2 s, set_frame >= 20 /s")


if __name__ == "__main__":
    main()
