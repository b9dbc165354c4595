"""The app in a real browser: opening a 3-hour recording, and scrubbing the robot, against direct viser updates.

Usage::

    python benchmarks/bench_app.py [--frames 108000] [--rounds 3] [--seconds 5] [--repeat 3]
                                   [--no-run-history] [--keep DIR]

Example output::

    data root (writing it is not part of a target):
      five_min.mcap    3,000 frames at 10 Hz,  10 ground-truth segments, written in 0.04 s (0.9 MB)
      long.mcap      108,000 frames at 10 Hz, 391 ground-truth segments, written in 1.62 s (32.2 MB)
    Chromium 156 (SwiftShader WebGL), 2 CPUs; Gradio 6.33.0, run history off
    page open on five_min: timeline drawn after 2.79 s, 3D view rendering after 3.88 s
      frame info: 'frame 0 / 2999 · t = 0.0 s · ergoCub (embedded description)'
      (the scene has 3,000 frames)

    open and draw long (108,000 frames): seconds from the click on the option
      round            handler  3D load  payload    props timeline  3D pose   slider     info   plotly
      1 (file read)       0.02     0.59     0.68     0.78     0.99     0.62     0.71     1.03   185 ms
      2 (cached)          0.02     0.08     0.29     0.44     0.59     0.11     0.25     0.25    99 ms
      3 (cached)          0.02     0.08     0.35     0.56     0.56     0.09     0.14     0.29    81 ms
      median              0.02     0.08     0.35     0.56     0.59     0.11     0.25     0.29
      (info: the frame line under the 3D view; plotly: Plotly.react of the timeline in the page;
       -: not seen within 10 s)
      timeline_payload took 214 ms in the server during the opens (median)
      frame info after switching back to five_min from frame 0 of long:
      'frame 0 / 2999 · t = 0.0 s · ergoCub (embedded description)' (the scene has 3,000 frames)

    scrubbing long: median of 3 runs of 5 s per driver (3D view 456 x 520 px)
      driver                          sent/s renders/s  poses/s  /direct /direct 20/s  last pose
      idle                                 -       1.0      0.0    0.00x        0.00x          -
      direct viser                     915.2      30.7     28.1    1.00x        1.44x     +20 ms
      direct viser 20/s                 20.0      41.3     19.5    0.69x        1.00x      +0 ms
      scene.set_frame                  920.8      13.7      8.0    0.28x        0.41x     +26 ms
      scene.set_frame 20/s              20.0      38.3     19.7    0.70x        1.01x      +0 ms
      timeline drag                     15.9      33.5     15.3    0.54x        0.78x      +0 ms
      timeline drag, 60 Hz pointer      30.0      27.8     23.5    0.84x        1.21x      +0 ms
      timeline drag: 15.9 mouse moves/s taken, 15.9 cursor requests/s sent,
        0.2 Gradio events/s, 15.9 frames/s shown
      timeline drag, 60 Hz pointer: 57.9 pointer events/s taken, 30.0 cursor requests/s sent,
        0.2 Gradio events/s, 30.0 frames/s shown
      timeline drag, 3D view hidden: 51.9 mouse moves/s taken, 31.8 cursor requests/s sent,
        0.2 Gradio events/s, 31.8 frames/s shown
      pixel check (direct viser, canvas read after each render): 74 distinct images
      for 74 distinct poses
      (sent/s: updates the driver made, for the drags the cursor requests the page sent;
       Gradio events: the timeline's events (its seq; during a drag only the last position);
       frames shown: cursor positions the scene showed (server side, scene.on_frame);
       renders/s, poses/s: in the 3D view while it ran; last pose: drawn after the stop)

    server side, in-process (median of 3; timeline 618 px wide)
      DataRoot.read, first (MCAP read, resample)      457.7 ms
      DataRoot.read, cached                             0.3 ms
      AnnotationSession.open (cached read)              0.2 ms
      timeline_payload                                 43.9 ms
      props to JSON (340 kB)                           11.2 ms
      RobotScene.load (returns)                        54.9 ms
      RobotScene.load + poses of every frame          642.9 ms
      handler work on a cached open: 110 ms of the 591 ms until the timeline is drawn
    target: open and draw < 2 s; scrubbing >= 20 poses/s

What it does:

1. **Data.** A data root in a temporary folder (``--keep DIR`` keeps it there) with two
   synthetic recordings at 10 Hz written by :func:`neme.io.mcap.write_recording`:
   ``recordings/long.mcap`` (``--frames``, default 108,000 = 3 hours) and
   ``recordings/five_min.mcap`` (3,000 frames), the one the page opens on (the first id).
   Joints move smoothly within the limits (three slow sines per joint), with a few hundred
   ground-truth segments. The time to write them is printed; it is not part of a target.
2. **Server.** ``app.main.create_app(root)`` served by uvicorn in a thread on a free
   loopback port; Chromium (Playwright, software WebGL) opens the page at
   ``http://127.0.0.1:<port>/``, which loads the 3D view from the server's other loopback
   name (``http://localhost:<port>/scene/<key>/``, :func:`app.proxy.scene_src`): another
   site, so Chromium draws it in a renderer process of its own, and the page cannot reach
   into it. The benchmark reaches the 3D view as a frame of its own (Playwright's Frame API,
   found by its URL; its probes are installed again if the frame is reloaded). Gradio's *run
   history* (every event's inputs and outputs kept in the browser's localStorage) is on by
   default; ``--no-run-history`` sets ``GRADIO_RUN_HISTORY=false`` before the app is built,
   which turns it off unless the app chooses itself (it does: off). The setting in effect is
   printed.
3. **Open and draw.** The page shows the 5-minute recording with its time cursor at 60 s;
   the 3-hour one is chosen in the *Recording* dropdown (click, then click the option).
   Times are seconds from the ``pointerdown`` on the option (taken in the page) until:

   - *handler*: the server's handler starts (``AnnotationSession.open`` is called);
   - *3D load*: ``RobotScene.load`` returned (the scene has the new recording);
   - *payload*: ``timeline_payload`` returned (the handler returns right after);
   - *props*: the timeline's ``overview`` prop of the new recording reached the page;
   - *timeline*: its plot holds the new recording (x range and last point at the end);
   - *3D pose*: the 3D view rendered the robot in the new recording's first pose;
   - *slider*: the viser panel's frame slider ends at the last frame (``-`` in the app, whose
     scenes have no viser controls: the page's transport row is the only one);
   - *info*: the frame line under the 3D view (``#neme-frame``) reads ``/ <last frame>``.

   The page's times are taken by a probe in the page; *3D pose* and *slider* by one in the
   3D view's frame, armed before the click with the frames to expect (it runs in the
   frame's process; both take ``performance.timeOrigin + performance.now()``, epoch ms, so
   their times compare). The server times come from wrappers put around those three
   functions for the run (the page's and the server's clocks are the same machine's; their
   offset is measured).
   ``--rounds`` times, switching back to the short one in between (not timed); the first
   round reads the file, later ones find it in the catalog's cache. The server-side parts
   are then timed in-process, ``--rounds`` times each (median): ``DataRoot.read`` (with a
   fresh catalog, then cached), ``AnnotationSession.open``, ``timeline_payload`` and its
   JSON encoding at the page's timeline width, and ``RobotScene.load`` (it returns at once;
   the poses of every frame are computed in a background thread).
4. **Scrubbing.** A pose probe in the 3D view's frame chains ``Scene.onAfterRender`` of
   viser's three.js scene (``window.__viserMutable`` of the frame): after every render it
   reads the poses (position, quaternion) of the robot's nodes and counts the renders whose
   poses differ from the previous render's.
   *Poses drawn per second* is what the user sees, whatever the server sends (viser applies
   its messages once per frame, so updates between two renders are never seen). A control
   run reads the canvas back after each render (``gl.readPixels``; viser's canvas keeps its
   drawing buffer) to check that each counted pose is a distinct image. The drivers, each
   for ``--seconds`` s, ``--repeat`` times in turn (medians are printed):

   - *idle*: nothing moves (control: no pose should be counted);
   - *direct viser*, the baseline: a Python loop assigning ``position``/``wxyz`` of the
     robot's viser nodes (the scene's own handles) inside one ``server.atomic()``, with
     poses of random frames computed beforehand; at full speed, and paced at 20 updates/s;
   - *scene.set_frame*: the app's scene (``RobotScene.set_frame``) on random frames, at
     full speed and at 20 calls/s;
   - *timeline drag*: the user's gesture: the mouse held down on the timeline's time axis
     and swept across the 3-hour view, back and forth in 2 s between 5 % and 95 % of it
     (Playwright mouse moves, each waits for the page to take it, at most 60/s); while
     dragging, the page posts the cursor to the scene's cursor endpoint
     (``/scene-cursor/<key>``, one request in flight, at most one every 30 ms, by design),
     which calls ``scene.set_time``; only the final position goes through Gradio (a cursor
     event, its handler). Also run with the 3D view hidden (``visibility: hidden`` on the
     iframe element, from the page), to see how fast the page alone takes it;
   - *timeline drag, 60 Hz pointer*: the same gesture from a mouse that delivers moves at
     60 Hz without waiting for each to be acknowledged: a real press (Playwright's, so the
     timeline's pointer capture holds), then ``pointermove`` events the page dispatches to
     the timeline's overlay every 1000/60 ms, then a real release. Playwright's moves each
     take a CDP round trip, which is slow while the browser is busy drawing; this one shows
     what the page itself makes of a steady mouse.

   Printed per driver: updates sent per second (for the drags: cursor requests the page
   sent to the endpoint, counted from Playwright's request events), renders and distinct
   poses per second in the 3D view while the driver ran, the ratio of poses per second to
   the direct loop's (full speed, and at 20/s), and how long after the driver stopped the
   last pose was drawn. For the drags also: the mouse moves (pointer events) per second the
   page took, the Gradio events per second the timeline emitted (its ``seq`` counts only
   those: during a drag, the final position), and the frames per second the scene showed
   (server side, the scene's frame callback ``scene.on_frame``).

The browser draws with software WebGL (SwiftShader) on the CPUs the server uses, so the
absolute rates are this machine's and vary from run to run by tens of percent; the ratios
to the direct loop, measured in the same run on the same page, carry over better. No
timing is asserted.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import socket
import statistics
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

CHROMIUM = "/usr/bin/chromium"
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
SHORT_ID, LONG_ID = "five_min", "long"
SHORT_FRAMES = 3000
RATE_HZ = 10.0

# ------------------------------------------------------------------------------------------
# data
# ------------------------------------------------------------------------------------------


def joint_limits() -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper limits of the 21 recorded joints (the embedded ergoCub description)."""
    from neme.recording import JOINT_NAMES
    from robot_model import load_ergocub

    model = load_ergocub(prefer_real=False).model
    idx = [model.joints[model.getJointId(n)].idx_q for n in JOINT_NAMES]
    return model.lowerPositionLimit[idx], model.upperPositionLimit[idx]


def synthetic_recording(frames: int, seed: int, rid: str, limits) -> Recording:  # noqa: F821
    """Smooth motion within the joint limits at 10 Hz, with ground-truth segments."""
    from neme.behaviours import NAMES
    from neme.recording import Recording, Segment

    lo, hi = limits
    rng = np.random.default_rng(seed)
    t = 1.7e9 + np.arange(frames) / RATE_HZ
    rel = t - t[0]
    u = np.zeros((frames, len(lo)))
    for k in range(3):  # three slow sines per joint, periods of 5 s to 5 min
        f = rng.uniform(0.0033, 0.2, len(lo)) / (k + 1)
        u += np.sin(2 * np.pi * f * rel[:, None] + rng.uniform(0, 2 * np.pi, len(lo))) / (k + 1)
    u /= 1 + 1 / 2 + 1 / 3
    joints = lo + (hi - lo) * (0.5 + 0.45 * u)
    walking = np.zeros((frames, 3))
    walk = (np.sin(2 * np.pi * rel / 600.0) > 0.8)[:, None]
    walking[:, :1] = 0.3 * walk
    currents = 0.5 * np.sin(rel[:, None] * rng.uniform(0.05, 0.3, 8)) + 0.05 * rng.normal(
        size=(frames, 8)
    )
    segments, s, k = [], 5.0, 0
    while s < rel[-1] - 40:
        d = rng.uniform(8, 30)
        segments.append(Segment(t[0] + s, t[0] + s + d, NAMES[k % len(NAMES)]))
        s, k = s + d + rng.uniform(2, 15), k + 1
    return Recording.from_arrays(
        t,
        joints=joints,
        walking=walking,
        currents=currents,
        segments=segments,
        id=rid,
        subject="s01",
    )


def build_root(root: Path, frames: int) -> dict:
    """Write the two recordings under ``root/recordings``; returns what was written."""
    from neme.io.mcap import write_recording

    limits = joint_limits()
    out = {}
    for rid, n, seed in ((SHORT_ID, SHORT_FRAMES, 2), (LONG_ID, frames, 1)):
        start = time.perf_counter()
        rec = synthetic_recording(n, seed, rid, limits)
        made = time.perf_counter() - start
        start = time.perf_counter()
        path = write_recording(root / "recordings" / f"{rid}.mcap", rec, overwrite=True)
        out[rid] = {
            "frames": n,
            "segments": len(rec.segments),
            "make_s": made,
            "write_s": time.perf_counter() - start,
            "mb": path.stat().st_size / 1e6,
        }
    return out


# ------------------------------------------------------------------------------------------
# server and page
# ------------------------------------------------------------------------------------------


def serve(app):
    """Run ``app`` with uvicorn in a thread on a free loopback port; (server, thread, port)."""
    import uvicorn

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    server = uvicorn.Server(
        uvicorn.Config(app, log_level="warning")
    )  # lifespan starts Gradio's queue
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.01)
    return server, thread, sock.getsockname()[1]


def run_history(api) -> bool | None:
    """Whether the mounted Gradio page keeps a run history in the browser (None: unknown)."""
    from starlette.routing import Mount

    for route in api.routes:
        if isinstance(route, Mount) and hasattr(route.app, "get_blocks"):
            return bool(getattr(route.app.get_blocks(), "run_history", True))
    return None


class Tracer:
    """Wall-clock times (ms) at which functions of the app start and return, while installed."""

    def __init__(self) -> None:
        self.events: list[tuple[str, float]] = []
        self._undo: list[tuple[object, str, object]] = []

    def wrap(self, owner, name: str, label: str, when=None) -> None:
        original = getattr(owner, name)
        events = self.events

        def traced(*args, **kwargs):
            keep = when is None or when(*args, **kwargs)
            if keep:
                events.append((label + ":start", time.time() * 1000))
            try:
                return original(*args, **kwargs)
            finally:
                if keep:
                    events.append((label + ":end", time.time() * 1000))

        setattr(owner, name, traced)
        self._undo.append((owner, name, original))

    def first(self, key: str, after_ms: float) -> float | None:
        times = [t for k, t in self.events if k == key and t >= after_ms]
        return min(times) if times else None

    def restore(self) -> None:
        for owner, name, original in reversed(self._undo):
            setattr(owner, name, original)
        self._undo.clear()


def clock_offset_ms(page) -> float:
    """The page's clock (timeOrigin + now) minus Python's ``time.time()``, in ms."""
    best = None
    for _ in range(5):
        a = time.time() * 1000
        js = page.evaluate("performance.timeOrigin + performance.now()")
        b = time.time() * 1000
        if best is None or b - a < best[0]:
            best = (b - a, js - (a + b) / 2)
    return best[1]


#: The pose probe, run inside the 3D view's frame (another origin: only the frame reaches it).
POSE_PROBE_JS = """() => {
  if (window.__pose) return false;
  const M = window.__viserMutable;
  const now = () => performance.timeOrigin + performance.now();
  const P = { renders: [], changes: [], images: 0, pixels: false, sig: '', pix: 0, buf: null };
  const gl = M.canvas.getContext('webgl2') || M.canvas.getContext('webgl');
  function signature() {
    let sig = '';
    for (const name in M.nodeRefFromName) {
      if (!/^\\/robots\\/r[0-9]+\\/[^/]+$/.test(name)) continue;
      const o = M.nodeRefFromName[name];
      if (!o) continue;
      const p = o.position, q = o.quaternion;
      sig += [p.x, p.y, p.z, q.w, q.x, q.y, q.z].map(v => v.toFixed(5)).join(',') + ';';
    }
    return sig;
  }
  const previous = M.scene.onAfterRender;
  M.scene.onAfterRender = function () {
    if (previous) previous.apply(this, arguments);
    const t = now();
    P.renders.push(t);
    const sig = signature();
    if (sig !== P.sig) { P.sig = sig; P.changes.push(t); }
    if (P.pixels) {
      const w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
      if (!P.buf || P.buf.length !== w * h * 4) P.buf = new Uint8Array(w * h * 4);
      gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, P.buf);
      const u = new Uint32Array(P.buf.buffer);
      let hash = 0;
      for (let i = 0; i < u.length; i++) hash = (Math.imul(hash, 31) + u[i]) | 0;
      if (hash !== P.pix) { P.pix = hash; P.images += 1; }
    }
  };
  window.__pose = {
    now: now,
    reset: (pixels) => { P.renders = []; P.changes = []; P.images = 0; P.pixels = !!pixels; return now(); },
    firstChangeAfter: (t) => { for (const c of P.changes) if (c > t) return c; return null; },
    // renders and distinct poses in [a, b]; the last pose change; counts since reset
    window: (a, b) => ({
      renders: P.renders.filter(t => t >= a && t <= b).length,
      poses: P.changes.filter(t => t >= a && t <= b).length,
      last: P.changes.length ? P.changes[P.changes.length - 1] : null,
      images: P.images, all_renders: P.renders.length, all_poses: P.changes.length }),
  };
  return true;
}"""

#: Armed in the page before a recording is chosen; fills window.__open with the times the
#: page's parts appear (the 3D view's parts: OPEN_SCENE_PROBE_JS, in its frame).
OPEN_PROBE_JS = """(opt) => {
  const now = () => performance.timeOrigin + performance.now();
  const R = { sel: null, props: null, timeline: null, info: null, plot_ms: null, done: false };
  window.__open = R;
  const keep = window.__nemeTimeline.state.timeline;
  const armed = now();
  function onDown(e) {
    if (e.target.closest && e.target.closest('[role=option]')) {
      R.sel = now();
      document.removeEventListener('pointerdown', onDown, true);
    }
  }
  document.addEventListener('pointerdown', onDown, true);
  const timer = setInterval(function () {
    const t = now();
    if (R.sel !== null) {
      if (R.props === null && keep.props.overview && keep.props.overview.id === opt.id) R.props = t;
      if (R.timeline === null) {
        const plot = document.querySelector('#timeline .nt-plot');
        const tr = plot && plot.data && plot.data[0];
        const last = tr && tr.x.length ? tr.x[tr.x.length - 1] : null;
        if (last !== null && Math.abs(last - opt.last_s) < 0.1 * opt.end_s) {
          const st = keep.api.stats();
          if (st.range && Math.abs(st.range[1] - opt.end_s) < 0.5) { R.timeline = t; R.plot_ms = st.ms.plot; }
        }
      }
      if (R.info === null) {
        const f = document.querySelector('#neme-frame');
        if (f && f.innerText.indexOf('/ ' + (opt.frames - 1) + ' ') >= 0) R.info = t;
      }
    }
    const all = [R.props, R.timeline, R.info].every(v => v !== null);
    if (all || t - (R.sel === null ? armed : R.sel) > opt.timeout_ms) { R.done = true; clearInterval(timer); }
  }, 4);
  return armed;
}"""

#: Armed in the 3D view's frame with the page's probe: fills window.__openScene with the time
#: the viser panel's frame slider first ends at the last frame (until stopped).
OPEN_SCENE_PROBE_JS = """(opt) => {
  const now = () => performance.timeOrigin + performance.now();
  if (window.__openScene) window.__openScene.stop();
  const R = { slider: null };
  const timer = setInterval(function () {
    const s = document.querySelector('[role=slider]');
    if (s && s.getAttribute('aria-valuemax') === String(opt.frames - 1)) { R.slider = now(); R.stop(); }
  }, 4);
  R.stop = () => clearInterval(timer);
  window.__openScene = R;
  return now();
}"""

#: Whether the 3D view's frame's pose and slider probes saw the new recording (or time is up).
OPEN_SCENE_DONE_JS = """(opt) => ((window.__openScene.slider !== null
      || !document.querySelector('[role=slider]'))  /* the app's scenes have no slider now */
    && window.__pose.firstChangeAfter(opt.sel) !== null)
  || performance.timeOrigin + performance.now() > opt.sel + opt.timeout_ms"""

TIMELINE_JS = """(opt) => {
  const T = window.__nemeTimeline && window.__nemeTimeline.state.timeline;
  if (!T || !T.api) return false;
  const plot = document.querySelector('#timeline .nt-plot');
  const tr = plot && plot.data && plot.data[0];
  const last = tr && tr.x.length ? tr.x[tr.x.length - 1] : null;
  const st = T.api.stats();
  return !!(st.range && Math.abs(st.range[1] - opt.end_s) < 0.5 && last !== null
            && Math.abs(last - opt.last_s) < 0.1 * opt.end_s);
}"""

#: In the 3D view's frame: viser's scene is up and the robot's nodes exist.
SCENE_READY_JS = """() => {
  const M = window.__viserMutable;
  return !!(M && M.scene && M.canvas
            && Object.keys(M.nodeRefFromName).some(k => /^\\/robots\\/r[0-9]+\\/[^/]+$/.test(k)));
}"""


def end_of(frames: int) -> tuple[float, float]:
    """The timeline's end (end of the last frame) and the last frame's time, in seconds."""
    return frames / RATE_HZ, (frames - 1) / RATE_HZ


def wait_timeline(page, frames: int, timeout_ms: float = 60_000) -> None:
    end_s, last_s = end_of(frames)
    page.wait_for_function(TIMELINE_JS, arg={"end_s": end_s, "last_s": last_s}, timeout=timeout_ms)


def choose(page, rid: str) -> None:
    """Pick ``rid`` in the Recording dropdown, as a user does (click, then click the option)."""
    page.click("#neme-recording input")
    option = page.locator(f"[role=option][aria-label^='{rid} (']")
    option.wait_for(timeout=10_000)
    option.click()


def axis_point(page, t_s: float) -> tuple[float, float]:
    """Page coordinates of time ``t_s`` on the timeline's time axis."""
    box = page.locator("#timeline .nt-main").bounding_box()
    x = box["x"] + page.evaluate(f"window.__nemeTimeline.state.timeline.api.x2px({t_s})")
    return x, box["y"] + box["height"] - 10


def frame_info(page) -> str:
    """The frame line under the 3D view (without Gradio's progress text)."""
    m = re.search(r"frame \d+ / \d+[^\n]*", page.inner_text("#neme-frame"))
    return m.group(0).strip() if m else ""


def scene_frame(page, timeout_s: float = 60.0):
    """The 3D view's frame, with the pose probe installed in it.

    The frame comes from another origin (the server's other loopback name), so the page cannot
    reach into it; Playwright runs scripts in it as a frame of its own. It is found by its URL
    (``/scene/<key>/``); Playwright's sync API updates ``page.frames`` only during its calls,
    hence ``page.wait_for_timeout`` while polling. The probe is installed when the frame's
    document has none (the first time, and after the frame was reloaded), once viser's scene
    has the robot.
    """
    from playwright.sync_api import Error

    end = time.monotonic() + timeout_s
    while True:
        frames = [f for f in page.frames if "/scene/" in f.url and not f.is_detached()]
        try:
            if frames:
                frame = frames[-1]
                if frame.evaluate("!!window.__pose"):
                    return frame
                left_ms = max(1.0, (end - time.monotonic()) * 1000)
                frame.wait_for_function(SCENE_READY_JS, timeout=left_ms, polling=50)
                frame.evaluate(POSE_PROBE_JS)
                return frame
        except Error:  # navigated or detached meanwhile: find it again
            if time.monotonic() > end:
                raise
        if time.monotonic() > end:
            raise TimeoutError("no 3D view frame with viser's scene in the page")
        page.wait_for_timeout(50)


class CursorRequests:
    """Counts the requests the page (any of its frames) sends to the cursor endpoint.

    Playwright delivers its request events during its own calls, so read :attr:`n` after one.
    """

    def __init__(self, page) -> None:
        self.n = 0
        page.on("request", self._seen)

    def _seen(self, request) -> None:
        if "/scene-cursor/" in request.url:
            self.n += 1


def wait_until(cond, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.02)
    return False


def open_round(
    page, scene, tracer: Tracer, offset_ms: float, frames: int, timeout_s: float
) -> dict:
    """One timed switch from the short recording (cursor at 60 s) to the long one."""
    x, y = axis_point(page, 60.0)
    page.mouse.click(x, y)
    wait_until(lambda: scene.frame > 0 and scene.recording_id == SHORT_ID, 10)
    wait_until(lambda: frame_info(page).startswith(f"frame {scene.frame} "), 5)
    time.sleep(0.5)  # let the 3D view and the page settle
    end_s, last_s = end_of(frames)
    frame = scene_frame(page)
    timeout_ms = timeout_s * 1000
    page.evaluate(
        OPEN_PROBE_JS,
        {
            "id": LONG_ID,
            "end_s": end_s,
            "last_s": last_s,
            "frames": frames,
            "timeout_ms": timeout_ms,
        },
    )
    frame.evaluate(OPEN_SCENE_PROBE_JS, {"frames": frames})
    choose(page, LONG_ID)
    page.wait_for_function("window.__open && window.__open.done", timeout=timeout_ms + 30_000)
    r = page.evaluate("window.__open")
    sel = r["sel"]
    r["pose"] = r["slider"] = None
    if sel is not None:  # the 3D view's parts, in its frame (the same clock: epoch ms)
        frame.wait_for_function(
            OPEN_SCENE_DONE_JS,
            arg={"sel": sel, "timeout_ms": timeout_ms},
            timeout=timeout_ms + 30_000,
            polling=10,
        )
        r["slider"] = frame.evaluate("window.__openScene.slider")
        r["pose"] = frame.evaluate("(t) => window.__pose.firstChangeAfter(t)", sel)
    frame.evaluate("window.__openScene.stop()")
    out = {"plot_ms": r["plot_ms"]}
    for k in ("props", "timeline", "pose", "slider", "info"):
        late = r[k] is None or sel is None or r[k] - sel > timeout_ms
        out[k] = None if late else (r[k] - sel) / 1000
    after = (sel or 0) - offset_ms  # the click on Python's clock
    for key, label in (("open:start", "handler"), ("load:end", "load"), ("payload:end", "payload")):
        t = tracer.first(key, after) if sel is not None else None
        out[label] = None if t is None else (t - after) / 1000
    began = tracer.first("payload:start", after) if sel is not None else None
    ended = None if began is None else tracer.first("payload:end", began)
    out["payload_ms"] = None if ended is None else ended - began
    return out


def back_to_short(page, scene) -> tuple[str, int]:
    """Switch back to the short recording (not timed); the frame info then shown, the frames."""
    choose(page, SHORT_ID)
    wait_timeline(page, SHORT_FRAMES)
    wait_until(lambda: scene.recording_id == SHORT_ID, 10)
    time.sleep(1.5)  # several ticks of the page's 0.25 s timer
    return frame_info(page), scene.n_frames


# ------------------------------------------------------------------------------------------
# scrubbing drivers
# ------------------------------------------------------------------------------------------


def measure(page, drive, *, pixels: bool = False, tail_s: float = 1.5) -> dict:
    """Run ``drive()`` (it returns the updates it sent, or None); what the 3D view drew."""
    frame = scene_frame(page)
    frame.evaluate("(p) => window.__pose.reset(p)", pixels)
    time.sleep(0.3)
    a = frame.evaluate("window.__pose.now()")
    start = time.perf_counter()
    sent = drive()
    seconds = time.perf_counter() - start
    b = frame.evaluate("window.__pose.now()")
    time.sleep(tail_s)
    w = frame.evaluate("([a, b]) => window.__pose.window(a, b)", [a, b])
    span = (b - a) / 1000
    lag = None if w["last"] is None or w["last"] < a else max(0.0, (w["last"] - b) / 1000)
    return {
        "sent_per_s": None if sent is None else sent / seconds,
        "renders_per_s": w["renders"] / span,
        "poses_per_s": w["poses"] / span,
        "lag_s": lag,
        "all_poses": w["all_poses"],
        "images": w["images"],
    }


def paced(step, seconds: float, rate_hz: float | None) -> int:
    """Call ``step(n)`` for ``seconds``, at full speed or ``rate_hz`` times a second."""
    n, start = 0, time.perf_counter()
    end = start + seconds
    while time.perf_counter() < end:
        step(n)
        n += 1
        if rate_hz:
            pause = start + n / rate_hz - time.perf_counter()
            if pause > 0:
                time.sleep(pause)
    return n


def direct_loop(scene, poses, seconds: float, rate_hz: float | None = None):
    """The baseline: assign precomputed poses to the robot's viser nodes."""
    handles = [scene.link_node(a) for a in scene.visual.anchors]
    positions, wxyz = poses

    def step(n: int) -> None:
        k = n % len(positions)
        with scene.server.atomic():
            for h, p, w in zip(handles, positions[k], wxyz[k]):
                h.position = p
                h.wxyz = w

    return lambda: paced(step, seconds, rate_hz)


def set_frame_loop(scene, frames: np.ndarray, seconds: float, rate_hz: float | None = None):
    """``scene.set_frame`` on random frames."""
    return lambda: paced(lambda n: scene.set_frame(int(frames[n % len(frames)])), seconds, rate_hz)


#: A mouse that delivers moves at 60 Hz, whatever the page does with them: pointer events at
#: 1000/60 ms on the timeline's overlay (the real press before holds its pointer capture),
#: along the same 2 s back-and-forth; resolves with the number of events dispatched.
POINTER_DRAG_JS = """(o) => new Promise((resolve) => {
  const el = document.querySelector('#timeline .nt-overlay');
  const t0 = performance.now();
  let n = 0;
  const timer = setInterval(() => {
    const s = (performance.now() - t0) / 1000;
    if (s >= o.seconds) { clearInterval(timer); resolve(n); return; }
    const phase = 0.5 - 0.5 * Math.cos(2 * Math.PI * s / 2.0);
    el.dispatchEvent(new PointerEvent('pointermove', {
      clientX: o.xa + (o.xb - o.xa) * phase, clientY: o.y, pointerId: 1, pointerType: 'mouse',
      isPrimary: true, buttons: 1, bubbles: true }));
    n += 1;
  }, 1000 / 60);
})"""


def timeline_drag(
    page,
    scene,
    frames: int,
    seconds: float,
    stats: list,
    requests: CursorRequests,
    *,
    pointer: bool = False,
):
    """Hold the mouse on the time axis and sweep it across the view (a 2 s back-and-forth).

    The press and release are Playwright's mouse; the moves are Playwright mouse moves (each
    waits until the page took it, at most 60/s), or with ``pointer`` pointer events the page
    dispatches to itself at 60 Hz (:data:`POINTER_DRAG_JS`).

    Appends to ``stats`` the moves the page took per second, the Gradio events the timeline
    emitted per second (its ``seq``: during a drag only the final position), where the count
    of cursor requests started (``requests``, read by the caller once Playwright delivered
    them), and the frames the scene showed (collected by a frame callback until the next
    driver starts).
    """
    end_s, _ = end_of(frames)
    seq = "window.__nemeTimeline.state.timeline.api.stats().seq"

    def drive() -> None:
        xa, y = axis_point(page, 0.05 * end_s)
        xb, _ = axis_point(page, 0.95 * end_s)
        shown: list[int] = []
        callback = scene.on_frame(shown.append)
        seq0 = page.evaluate(seq)
        sent0 = requests.n
        page.mouse.move(xa, y)
        page.mouse.down()
        start = time.perf_counter()
        if pointer:
            moves = page.evaluate(POINTER_DRAG_JS, {"xa": xa, "xb": xb, "y": y, "seconds": seconds})
        else:
            moves = 0
            while (now := time.perf_counter() - start) < seconds:
                phase = 0.5 - 0.5 * math.cos(2 * math.pi * now / 2.0)
                page.mouse.move(xa + (xb - xa) * phase, y)
                moves += 1
                time.sleep(max(0.0, start + moves / 60 - time.perf_counter()))
        page.mouse.up()
        elapsed = time.perf_counter() - start
        seq1 = page.evaluate(seq)
        stats.append(
            {
                "moves_per_s": moves / elapsed,
                "events_per_s": (seq1 - seq0) / elapsed,
                "requests0": sent0,
                "elapsed_s": elapsed,
                "shown": shown,
                "callback": callback,
            }
        )
        return None

    return drive


# ------------------------------------------------------------------------------------------
# in-process parts
# ------------------------------------------------------------------------------------------


def server_parts(root: Path, robot, width_px: int, rounds: int) -> dict:
    """Median times of what the server does when the long recording is opened."""
    from app.annotate import AnnotationSession
    from app.catalog import DataRoot
    from app.scene import RobotScene
    from app.timeline import encode_props, timeline_payload

    times: dict[str, list[float]] = {
        k: []
        for k in (
            "read_first",
            "read_cached",
            "session_open",
            "payload",
            "encode",
            "scene_load",
            "scene_poses",
        )
    }
    size = 0
    scene = RobotScene(robot)
    try:
        for _ in range(rounds):
            data = DataRoot(root)
            data.recordings()  # the listing is made when the page is built, not on open
            start = time.perf_counter()
            rec = data.read(LONG_ID)
            times["read_first"].append(time.perf_counter() - start)
            start = time.perf_counter()
            data.read(LONG_ID)
            times["read_cached"].append(time.perf_counter() - start)
            start = time.perf_counter()
            AnnotationSession().open(data, LONG_ID, "bench")
            times["session_open"].append(time.perf_counter() - start)
            start = time.perf_counter()
            payload = timeline_payload(rec, (), width_px=width_px)
            times["payload"].append(time.perf_counter() - start)
            start = time.perf_counter()
            props = encode_props(payload)
            times["encode"].append(time.perf_counter() - start)
            size = sum(len(v) for v in props.values() if v)
            start = time.perf_counter()
            scene.load(rec)
            times["scene_load"].append(time.perf_counter() - start)
            scene.wait_loaded()
            times["scene_poses"].append(time.perf_counter() - start)
    finally:
        scene.close()
    out = {k: statistics.median(v) for k, v in times.items()}
    out["payload_kb"] = size / 1e3
    return out


# ------------------------------------------------------------------------------------------
# main
# ------------------------------------------------------------------------------------------


def fmt_s(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"


def median_or_none(values):
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--frames", type=int, default=108_000, help="long recording's frames (10 Hz)"
    )
    parser.add_argument("--rounds", type=int, default=3, help="timed opens of the long recording")
    parser.add_argument("--seconds", type=float, default=5.0, help="duration of each scrubbing run")
    parser.add_argument(
        "--repeat", type=int, default=3, help="runs of each scrubbing driver (median)"
    )
    parser.add_argument(
        "--no-run-history",
        action="store_true",
        help="set GRADIO_RUN_HISTORY=false before the app is built",
    )
    parser.add_argument(
        "--keep", default=None, help="build the data root in this folder and keep it"
    )
    args = parser.parse_args()
    if args.no_run_history:
        os.environ["GRADIO_RUN_HISTORY"] = "false"

    import gradio
    from playwright.sync_api import sync_playwright

    from app import annotate, blocks
    from app import scene as scene_module
    from app.main import create_app

    tmp = None
    if args.keep:
        root = Path(args.keep)
    else:
        tmp = tempfile.TemporaryDirectory(prefix="neme-bench-app-")
        root = Path(tmp.name)
    written = build_root(root, args.frames)
    print("data root (writing it is not part of a target):")
    for rid, w in written.items():
        print(
            f"  {rid + '.mcap':<14}{w['frames']:>8,} frames at 10 Hz, {w['segments']:>3} ground-truth "
            f"segments, written in {w['write_s']:.2f} s ({w['mb']:.1f} MB)"
        )

    api = create_app(root)
    scenes, data = api.state.scenes, api.state.data
    history = run_history(api)
    tracer = Tracer()
    tracer.wrap(annotate.AnnotationSession, "open", "open")
    tracer.wrap(scene_module.RobotScene, "load", "load")
    tracer.wrap(blocks, "timeline_payload", "payload")
    server, thread, port = serve(api)
    try:
        with (
            sync_playwright() as p,
            tempfile.TemporaryDirectory(prefix="neme-chromium-") as profile,
        ):
            context = p.chromium.launch_persistent_context(
                profile,
                executable_path=CHROMIUM,
                args=CHROMIUM_ARGS,
                headless=True,
                viewport={"width": 1500, "height": 1000},
            )
            page = context.new_page()
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            requests = CursorRequests(page)
            agent = re.search(r"Chrome/(\d+)", page.evaluate("navigator.userAgent"))
            print(
                f"Chromium {agent.group(1) if agent else '?'} (SwiftShader WebGL), "
                f"{os.cpu_count()} CPUs; Gradio {gradio.__version__}, run history "
                f"{'?' if history is None else 'on' if history else 'off'}"
            )

            # --- the page opens on the short recording
            start = time.perf_counter()
            page.goto(f"http://127.0.0.1:{port}/")
            wait_timeline(page, SHORT_FRAMES)
            drawn = time.perf_counter() - start
            frame = scene_frame(page)
            frame.wait_for_function(
                "window.__pose.window(0, 1e300).all_renders > 0", timeout=20_000, polling=20
            )
            rendering = time.perf_counter() - start
            scene = scenes.find(scenes.sessions[0])
            time.sleep(1.5)
            width = int(page.evaluate("window.__nemeTimeline.state.timeline.api.stats().width"))
            offset = clock_offset_ms(page)
            print(
                f"page open on {SHORT_ID}: timeline drawn after {drawn:.2f} s, 3D view rendering "
                f"after {rendering:.2f} s"
            )
            print(
                f"  frame info: {frame_info(page)!r}\n  (the scene has {scene.n_frames:,} frames)"
            )

            # --- open and draw the long recording
            rounds, back = [], []
            for k in range(args.rounds):
                rounds.append(open_round(page, scene, tracer, offset, args.frames, timeout_s=10.0))
                if k < args.rounds - 1:
                    back.append(back_to_short(page, scene))
            tracer.restore()
            cols = ("handler", "load", "payload", "props", "timeline", "pose", "slider", "info")
            heads = (
                "handler",
                "3D load",
                "payload",
                "props",
                "timeline",
                "3D pose",
                "slider",
                "info",
            )
            print(
                f"\nopen and draw {LONG_ID} ({args.frames:,} frames): seconds from the click on "
                f"the option"
            )
            print(f"  {'round':<15}" + "".join(f"{h:>9}" for h in heads) + f"{'plotly':>9}")
            for k, r in enumerate(rounds):
                name = f"{k + 1} " + ("(file read)" if k == 0 else "(cached)")
                print(
                    f"  {name:<15}"
                    + "".join(f"{fmt_s(r[c]):>9}" for c in cols)
                    + f"{r['plot_ms'] or 0:>6.0f} ms"
                )
            med = {c: median_or_none([r[c] for r in rounds]) for c in cols}
            print(f"  {'median':<15}" + "".join(f"{fmt_s(med[c]):>9}" for c in cols))
            live = median_or_none([r["payload_ms"] for r in rounds])
            print(
                "  (info: the frame line under the 3D view; plotly: Plotly.react of the timeline "
                "in the page;\n   -: not seen within 10 s)"
            )
            if live is not None:
                print(
                    f"  timeline_payload took {live:.0f} ms in the server during the opens (median)"
                )
            if back:
                info, n = back[-1]
                print(
                    f"  frame info after switching back to {SHORT_ID} from frame 0 of {LONG_ID}:\n"
                    f"  {info!r} (the scene has {n:,} frames)"
                )

            # the page stays on the long recording for the scrubbing
            wait_timeline(page, args.frames)
            wait_until(lambda: scene.recording_id == LONG_ID, 10)
            scene.wait_loaded(60)
            time.sleep(1.0)

            # --- scrubbing
            rng = np.random.default_rng(1)
            random_frames = rng.integers(0, args.frames, 20_000)
            poses = scene.visual.anchor_poses(data.read(LONG_ID).joints[random_frames[:2000]])
            secs = args.seconds
            drags: list[dict] = []  # the drag drivers' own counts
            pointer_drags: list[dict] = []
            drivers = [
                ("idle", lambda: (time.sleep(min(2.0, secs)), None)[1]),
                ("direct viser", direct_loop(scene, poses, secs)),
                ("direct viser 20/s", direct_loop(scene, poses, secs, 20.0)),
                ("scene.set_frame", set_frame_loop(scene, random_frames, secs)),
                ("scene.set_frame 20/s", set_frame_loop(scene, random_frames, secs, 20.0)),
                ("timeline drag", timeline_drag(page, scene, args.frames, secs, drags, requests)),
                (
                    "timeline drag, 60 Hz pointer",
                    timeline_drag(
                        page, scene, args.frames, secs, pointer_drags, requests, pointer=True
                    ),
                ),
            ]
            runs: dict[str, list[dict]] = {name: [] for name, _ in drivers}
            hidden: list[dict] = []  # the drag with the 3D view hidden (visibility: hidden)
            show_3d = (
                "(v) => { document.querySelector('#neme-scene iframe').style.visibility = v; }"
            )

            def unhook() -> None:  # the drags' frame callbacks and requests, once all are in
                page.wait_for_timeout(10)  # Playwright delivers the request events
                for d in drags + pointer_drags + hidden:
                    if d.get("callback") is not None:
                        scene.remove_frame_callback(d["callback"])
                        d["callback"] = None
                        d["requests_per_s"] = (requests.n - d["requests0"]) / d["elapsed_s"]

            for _ in range(args.repeat):
                for name, drive in drivers:
                    runs[name].append(measure(page, drive))
                    unhook()
                page.evaluate(show_3d, "hidden")
                time.sleep(1.0)
                timeline_drag(page, scene, args.frames, secs, hidden, requests)()
                time.sleep(1.5)
                unhook()
                page.evaluate(show_3d, "")
                time.sleep(1.0)
            check = measure(page, direct_loop(scene, poses, min(3.0, secs)), pixels=True)
            size = page.evaluate(
                "(() => { const f = document.querySelector('#neme-scene iframe');"
                " return [f.clientWidth, f.clientHeight]; })()"
            )
            if errors:
                print(f"page errors: {errors[:3]}")
            context.close()
    finally:
        tracer.restore()
        server.should_exit = True
        thread.join(20)
        scenes.close_all()

    def med_of(name, key):
        return median_or_none([r[key] for r in runs[name]])

    base, base20 = med_of("direct viser", "poses_per_s"), med_of("direct viser 20/s", "poses_per_s")
    print(
        f"\nscrubbing {LONG_ID}: median of {args.repeat} runs of {secs:g} s per driver "
        f"(3D view {size[0]} x {size[1]} px)"
    )
    print(
        f"  {'driver':<30}{'sent/s':>8}{'renders/s':>10}{'poses/s':>9}{'/direct':>9}"
        f"{'/direct 20/s':>13}{'last pose':>11}"
    )
    own = {"timeline drag": drags, "timeline drag, 60 Hz pointer": pointer_drags}
    for name, _ in drivers:
        sent, poses_s = med_of(name, "sent_per_s"), med_of(name, "poses_per_s")
        if name in own:
            sent = median_or_none([d.get("requests_per_s") for d in own[name]])
        lag = med_of(name, "lag_s")
        print(
            f"  {name:<30}{'-' if sent is None else f'{sent:,.1f}':>8}"
            f"{med_of(name, 'renders_per_s'):>10.1f}{poses_s:>9.1f}"
            f"{f'{poses_s / base:.2f}x' if base else '-':>9}"
            f"{f'{poses_s / base20:.2f}x' if base20 else '-':>13}"
            f"{'-' if lag is None else f'+{lag * 1000:.0f} ms':>11}"
        )
    for label, ds, what in (
        ("timeline drag", drags, "mouse moves"),
        ("timeline drag, 60 Hz pointer", pointer_drags, "pointer events"),
        ("timeline drag, 3D view hidden", hidden, "mouse moves"),
    ):
        shown = median_or_none([len(d["shown"]) / d["elapsed_s"] for d in ds])
        print(
            f"  {label}: {median_or_none([d['moves_per_s'] for d in ds]):.1f} {what}/s taken, "
            f"{median_or_none([d.get('requests_per_s') for d in ds]):.1f} cursor requests/s "
            f"sent,\n    {median_or_none([d['events_per_s'] for d in ds]):.1f} Gradio events/s, "
            f"{shown:.1f} frames/s shown"
        )
    print(
        f"  pixel check (direct viser, canvas read after each render): {check['images']} "
        f"distinct images\n  for {check['all_poses']} distinct poses"
    )
    print(
        "  (sent/s: updates the driver made, for the drags the cursor requests the page sent;\n"
        "   Gradio events: the timeline's events (its seq; during a drag only the last position);\n"
        "   frames shown: cursor positions the scene showed (server side, scene.on_frame);\n"
        "   renders/s, poses/s: in the 3D view while it ran; last pose: drawn after the stop)"
    )

    parts = server_parts(root, scenes.robot, width, args.rounds)
    print(f"\nserver side, in-process (median of {args.rounds}; timeline {width} px wide)")
    rows = [
        ("DataRoot.read, first (MCAP read, resample)", parts["read_first"]),
        ("DataRoot.read, cached", parts["read_cached"]),
        ("AnnotationSession.open (cached read)", parts["session_open"]),
        ("timeline_payload", parts["payload"]),
        (f"props to JSON ({parts['payload_kb']:.0f} kB)", parts["encode"]),
        ("RobotScene.load (returns)", parts["scene_load"]),
        ("RobotScene.load + poses of every frame", parts["scene_poses"]),
    ]
    for name, v in rows:
        print(f"  {name:<44}{v * 1000:9.1f} ms")
    handler = parts["session_open"] + parts["payload"] + parts["encode"] + parts["scene_load"]
    if med["timeline"] is not None:
        print(
            f"  handler work on a cached open: {handler * 1000:.0f} ms of the "
            f"{med['timeline'] * 1000:.0f} ms until the timeline is drawn"
        )
    print("target: open and draw < 2 s; scrubbing >= 20 poses/s")
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
