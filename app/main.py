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

from neme.errors import NemeError

log = logging.getLogger(__name__)

STATIC_PREFIX = "/neme-static"


class AppConfigError(NemeError, ValueError):
    """Bad launch options (auth spec, auth file, data root)."""


def parse_auth(
    spec: str | None = None, file: str | os.PathLike | None = None
) -> list[tuple[str, str]] | None:
    """Credentials from ``USER:PASS`` and/or a file of ``USER:PASS`` lines (``#`` comments).

    >>> parse_auth("ana:secret")
    [('ana', 'secret')]
    """
    pairs: list[tuple[str, str]] = []
    lines: list[tuple[str, str]] = []
    if spec:
        lines.append(("--auth", spec))
    if file:
        path = Path(file)
        if not path.is_file():
            raise AppConfigError(f"auth file {path} does not exist")
        for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if line.strip() and not line.lstrip().startswith("#"):
                lines.append((f"{path}:{k}", line.strip()))
    for where, text in lines:
        user, sep, password = text.partition(":")
        if not sep or not user or not password:
            raise AppConfigError(f"{where}: expected USER:PASSWORD, got {text[:40]!r}")
        pairs.append((user, password))
    return pairs or None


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


def create_app(
    data_root: str | os.PathLike,
    *,
    auth: Sequence[tuple[str, str]] | None = None,
    max_scenes: int = 16,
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
        if bench:
            bench.stop()

    api = FastAPI(
        title="NeME workbench", docs_url=None, redoc_url=None, openapi_url=None, lifespan=lifespan
    )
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

    blocks = build_blocks(
        data, scenes, static_prefix=STATIC_PREFIX, scene_host=scene_host, bench=bench or None
    )
    gr.mount_gradio_app(
        api,
        blocks,
        path="/",
        auth=list(auth) if auth else None,
        footer_links=[],
        ssr_mode=False,
        css=CSS,
        run_history=False,
    )  # the browser's event history slows every event
    api.state.scenes = scenes
    api.state.data = data
    api.state.bench = bench or None

    return api


def serve(
    data_root: str | os.PathLike,
    *,
    host: str = "127.0.0.1",
    port: int = 7860,
    auth: Sequence[tuple[str, str]] | None = None,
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
