"""Build and launch the app: one process, one port, Gradio panels and the 3D scenes behind one login.

Example::

    $ neme app --data data/demo                      # http://127.0.0.1:7860
    $ neme app --data data/demo --auth ana:secret    # a login page; every route behind it
    $ neme app --data data/demo --bench              # the demo's bench in the background

    >>> from app.main import create_app
    >>> api = create_app("data/demo", auth=[("ana", "secret")])    # doctest: +SKIP
    >>> # uvicorn.run(api, host="127.0.0.1", port=7860)

The FastAPI application serves, on the same port:

- ``/``: the Gradio page (:mod:`app.blocks`), with Gradio's own login when ``auth`` is set;
- ``/scene/<key>/...``: each browser tab's viser scene (:mod:`app.scene`), reverse-proxied
  from its loopback port (HTTP and websocket, :mod:`app.proxy`);
- ``/scene-cursor/<key>?t=...`` (POST): the timeline's cursor while it is dragged, posed
  directly on the tab's scene (no Gradio event per mouse move);
- ``/scene-state/<key>`` (GET): where the tab's scene is (:func:`app.scene.scene_state`): the
  page polls it to follow playback and steps (no Gradio event per tick either);
- ``/camera/<recording>`` (GET): its camera streams; ``/camera/<recording>/<stream>?t=...``
  (or ``?frame=k``): the JPEG of the frame shown at ``t`` seconds from the recording's first
  frame, the latest at or before it (:mod:`app.camera`), for the camera panel;
- ``/neme-static/...``: the timeline's scripts and plotly.js, served from the package (nothing
  is fetched from the internet).

Routes added to the FastAPI app are not covered by Gradio's ``auth``, so the cursor and static
routes check the same login themselves (:func:`require_login`): without a valid Gradio session
cookie they answer 401. A scene is reached only through its key, a random token that only
its own tab's page receives (through a Gradio event, so after the login): the page loads the
3D view from the server's other loopback name (``localhost`` for ``127.0.0.1`` and back, or
``scene_host``), where the browser draws it in a process of its own, and the login cookie of
the page's name is not sent there (:func:`app.proxy.scene_src`).
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Sequence
from pathlib import Path

from starlette.requests import HTTPConnection

from app.accounts import Account, AccountError, Accounts, LoginThrottle
from neme.errors import NemeError

log = logging.getLogger(__name__)

STATIC_PREFIX = "/neme-static"


class AppConfigError(NemeError, ValueError):
    """Bad launch options (auth spec, auth file, data root)."""


def parse_auth(spec: str | None = None, file: str | os.PathLike | None = None) -> Accounts | None:
    """The accounts of ``--auth USER:PASS`` and ``--auth-file FILE`` (:class:`Accounts`).

    >>> parse_auth("ana:secret").check("ana", "secret")
    True
    """
    try:
        return Accounts.parse(spec, file)
    except AccountError as e:
        raise AppConfigError(str(e)) from None


def _gradio_app(api):
    """The Gradio sub-application mounted on ``api`` (to ask it who is logged in)."""
    from starlette.routing import Mount

    for route in api.routes:
        if isinstance(route, Mount) and hasattr(route.app, "is_authenticated"):
            return route.app
    return None


def require_login(api):
    """A FastAPI dependency: the request (HTTP or websocket) must carry a Gradio login."""
    from fastapi import HTTPException

    async def guard(conn: HTTPConnection) -> None:
        gradio_app = _gradio_app(api)
        if gradio_app is None or not await gradio_app.is_authenticated(conn):
            raise HTTPException(status_code=401, detail="log in first")

    return guard


class _LoginGuard:
    """ASGI middleware: throttles wrong logins (:class:`app.accounts.LoginThrottle`, 429 with
    ``Retry-After``), and closes a user's 3D scenes when they log out (their keys die)."""

    def __init__(self, app, api, throttle: LoginThrottle, scenes) -> None:
        self.app, self.api, self.throttle, self.scenes = app, api, throttle, scenes

    def _user_of(self, scope) -> str | None:
        from http.cookies import SimpleCookie

        gradio_app = _gradio_app(self.api)
        header = dict(scope.get("headers") or []).get(b"cookie", b"").decode("latin-1")
        if gradio_app is None or not header:
            return None
        jar = SimpleCookie()
        try:
            jar.load(header)
        except Exception:
            return None
        for name, morsel in jar.items():
            if name.startswith("access-token") and morsel.value in gradio_app.tokens:
                return gradio_app.tokens[morsel.value]
        return None

    async def __call__(self, scope, receive, send):
        path = scope.get("path", "") if scope["type"] == "http" else ""
        if path.endswith("/login") and scope.get("method") == "POST":
            return await self._login(scope, receive, send)
        if path.endswith("/logout"):
            user = self._user_of(scope)
            await self.app(scope, receive, send)
            if user:
                closed = self.scenes.close_owner(user)
                log.info("%s logged out: %d 3D scene(s) closed", user, closed)
            return None
        return await self.app(scope, receive, send)

    async def _login(self, scope, receive, send):
        import json
        from urllib.parse import parse_qs

        body, more = b"", True
        while more:
            msg = await receive()
            body += msg.get("body", b"")
            more = msg.get("more_body", False)
            if len(body) > 1 << 16:
                break
        form = parse_qs(body.decode("utf-8", "replace"))
        user = (form.get("username") or [""])[0].strip()
        client = (scope.get("client") or ("?", 0))[0]
        wait = self.throttle.wait_s(client, user)
        if wait > 0:
            log.warning("login for %r from %s refused: too many wrong logins, wait %.0f s",
                        user, client, wait)  # fmt: skip
            payload = json.dumps({"detail": f"too many wrong logins: try again in {wait:.0f} s"})
            await send({"type": "http.response.start", "status": 429, "headers": [
                (b"content-type", b"application/json"),
                (b"retry-after", str(max(int(wait + 0.999), 1)).encode())]})  # fmt: skip
            await send({"type": "http.response.body", "body": payload.encode()})
            return None
        status = {}

        async def send_and_see(msg):
            if msg["type"] == "http.response.start":
                status["code"] = msg["status"]
            await send(msg)

        replayed = False

        async def replay():
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send_and_see)
        ok = status.get("code") == 200
        self.throttle.record(client, user, ok)
        if not ok:
            log.info("wrong login for %r from %s", user, client)
        return None


def create_app(
    data_root: str | os.PathLike,
    *,
    auth: Sequence[tuple[str, str]] | Accounts | None = None,
    max_scenes: int = 24,
    scene_host: str | None = None,
    bench=None,
):
    """The FastAPI application serving everything (see the module docstring).

    ``scene_host``: the host name the page loads the 3D view from (``"same"``: the page's own;
    None: the other loopback name when the page is on one, else the page's own).
    ``bench``: an :class:`app.progress.BenchJob` started with the server and stopped with it
    (the page shows its progress), or True for the demo's (``neme demo`` on the data root).
    """
    import gradio as gr
    from fastapi import Depends, FastAPI, HTTPException
    from fastapi.responses import FileResponse

    from app.blocks import CSS, build_blocks
    from app.catalog import DataRoot
    from app.proxy import scene_router
    from app.scene import SceneManager
    from app.timeline import static_files

    root = Path(data_root)
    if not root.is_dir():
        raise AppConfigError(f"data root {root} does not exist")
    data = DataRoot(root)
    scenes = SceneManager(max_scenes=max_scenes)
    if bench is True:
        from app.progress import BenchJob

        bench = BenchJob(root)

    @contextlib.asynccontextmanager
    async def lifespan(_api):
        if bench:
            bench.start()
        yield
        scenes.close_all()  # the viser servers of the tabs still open
        camera.close()
        if bench:
            bench.stop()

    api = FastAPI(
        title="NeME workbench", docs_url=None, redoc_url=None, openapi_url=None, lifespan=lifespan
    )
    if auth is not None and not isinstance(auth, Accounts):
        auth = Accounts(Account(u, p) for u, p in auth) if auth else None
    guard = require_login(api) if auth else None
    api.include_router(scene_router(scenes))
    files = static_files()
    deps = [Depends(guard)] if guard else []

    @api.get(STATIC_PREFIX + "/{name}", dependencies=deps, include_in_schema=False)
    def static(name: str):
        if name not in files:
            raise HTTPException(status_code=404, detail=f"no static file {name!r}")
        return FileResponse(files[name])

    @api.post("/scene-cursor/{key}", dependencies=deps, include_in_schema=False)
    def scene_cursor(key: str, t: float):
        """Pose a tab's scene at ``t`` seconds from its first frame (the timeline's drag)."""
        from fastapi import Response

        session_id = scenes.session_of(key)
        scene = scenes.find(session_id) if session_id is not None else None
        if scene is None or scene.n_frames == 0:
            raise HTTPException(status_code=404, detail="no such scene")
        scene.set_time(t, source="timeline")
        return Response(status_code=204)

    @api.get("/scene-state/{key}", dependencies=deps, include_in_schema=False)
    def scene_state_route(key: str):
        """Where a tab's scene is (its page follows it: the cursor, the line under the view)."""
        from app.scene import scene_state

        session_id = scenes.session_of(key)
        scene = scenes.find(session_id) if session_id is not None else None
        if scene is None:
            raise HTTPException(status_code=404, detail="no such scene")
        return scene_state(scene)

    from app.camera import ERRORS as CAMERA_ERRORS
    from app.camera import CameraFrames
    from app.catalog import DataRootError, UnknownRecordingError

    camera = CameraFrames(data)

    def camera_call(fn, *args, **kw):
        try:
            return fn(*args, **kw)
        except UnknownRecordingError:
            raise HTTPException(status_code=404, detail="no such recording") from None
        except DataRootError as e:
            raise HTTPException(status_code=403, detail=str(e)) from None
        except CAMERA_ERRORS as e:
            raise HTTPException(status_code=404, detail=str(e)) from None

    @api.get("/camera/{recording_id}", dependencies=deps, include_in_schema=False)
    def camera_streams(recording_id: str):
        """A recording's camera streams (an empty list: the page hides its camera panel)."""
        return {"recording": recording_id, "streams": camera_call(camera.streams, recording_id)}

    @api.get("/camera/{recording_id}/{stream}", dependencies=deps, include_in_schema=False)
    def camera_frame(
        recording_id: str,
        stream: str,
        t: float | None = None,
        frame: int | None = None,
        have: int | None = None,
    ):
        """The JPEG of the frame shown at ``t`` (seconds from the recording's first frame), or
        of the stream's frame ``frame``; its number, frames, time and log number in headers.
        ``have``: the frame the page shows; when it is still the one, 204 and no image."""
        from fastapi import Response

        shot = camera_call(camera.frame, recording_id, stream, t_s=t, frame=frame, have=have)
        return Response(
            shot.jpeg or None,
            status_code=200 if shot.jpeg else 204,
            media_type="image/jpeg" if shot.jpeg else None,
            headers={
                "X-Neme-Frame": str(shot.frame),
                "X-Neme-Frames": str(shot.n_frames),
                "X-Neme-Frame-Time": repr(shot.t_s),
                "X-Neme-Source-Index": str(shot.source_index),
                "Cache-Control": "no-store",
            },
        )

    blocks = build_blocks(
        data,
        scenes,
        static_prefix=STATIC_PREFIX,
        scene_host=scene_host,
        bench=bench or None,
        role_of=auth.role if auth else None,
    )
    gr.mount_gradio_app(
        api,
        blocks,
        path="/",
        auth=auth.check if auth else None,
        footer_links=[],
        ssr_mode=False,
        css=CSS,
        run_history=False,
    )  # the browser's event history slows every event
    api.state.scenes = scenes
    api.state.data = data
    api.state.throttle = LoginThrottle()
    if auth:
        api.add_middleware(_LoginGuard, api=api, throttle=api.state.throttle, scenes=scenes)
    api.state.bench = bench or None

    return api


def serve(
    data_root: str | os.PathLike,
    *,
    host: str = "127.0.0.1",
    port: int = 7860,
    auth: Sequence[tuple[str, str]] | Accounts | None = None,
    build_demo_data: bool = True,
    progress: bool = True,
    scene_host: str | None = None,
    bench: bool = False,
) -> None:
    """Run the app until interrupted; with no data at ``data_root``, build the demo data first
    (without its bench when ``bench``: the page comes up, then ``neme demo`` benches in the
    background, :mod:`app.progress`)."""
    import uvicorn

    from neme.workspace import Workspace

    root = Path(data_root)
    workspace = Workspace(root)
    if build_demo_data and not workspace.has_manifest() and not workspace.recording_files():
        from neme.demo import build_demo

        print(f"no data in {root}: building the demo data (a few minutes, once)")
        build_demo(root, progress=progress, bench=not bench)
    if host not in ("127.0.0.1", "localhost", "::1") and not auth:
        log.warning(
            "serving on %s without --auth: anyone who can reach this port can edit labels", host
        )
    if host == "::1" and scene_host is None:
        scene_host = "[::1]"  # only IPv6 loopback listens: "127.0.0.1" is not another name of it
    api = create_app(root, auth=auth, scene_host=scene_host, bench=bench)
    print(f"NeME app on http://{host}:{port}/ (data {root})", flush=True)
    uvicorn.run(api, host=host, port=port, log_level="warning")
