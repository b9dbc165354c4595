"""Serve every session's viser scene under the app's own port, at ``/scene/<key>/``.

Example::

    from fastapi import FastAPI
    from app.proxy import scene_router
    from app.scene import SceneManager

    api = FastAPI()
    scenes = SceneManager()
    api.include_router(scene_router(scenes))
    scene = scenes.get("tab-1")
    key = scenes.key("tab-1")            # then, in the page: <iframe src="/scene/<key>/">

Each :class:`~app.scene.RobotScene` runs its own viser server on a loopback port. Viser's
browser client is one self-contained ``index.html`` that opens its websocket on its own page
URL with the query and the trailing slash removed: the page ``/scene/<key>/`` connects to
``ws(s)://<host>/scene/<key>`` with the subprotocol ``viser-v<viser version>`` (the server
closes connections whose version differs with code 1002). So this router forwards:

- HTTP ``GET``/``HEAD`` ``/scene/<key>/<path>`` to ``http://127.0.0.1:<port>/<path>``
  (streamed; status, content type and encoding passed through; ``/scene/<key>`` redirects
  to ``/scene/<key>/``);
- websockets on ``/scene/<key>`` (and ``/scene/<key>/<path>``) to ``ws://127.0.0.1:<port>/``:
  the subprotocols the browser offers are offered upstream and the one viser selects is
  accepted, text and binary frames go both ways unchanged, and whichever side closes first
  closes the other with its close code.

A scene is reached only through its key (:meth:`~app.scene.SceneManager.key`, a random
128-bit token that only its own session's page learns); the key is the authorisation, so no
cookie is needed and the page may load the scene from another site name (:func:`scene_src`).
The port always comes from the manager's scene and the host is always 127.0.0.1: an unknown
key is a 404 (HTTP) or a rejected handshake (websocket), and never creates a scene. Answers
carry ``Referrer-Policy: no-referrer``, so the key does not leave in a referrer.
"""

from __future__ import annotations

import asyncio
import logging

import httpx
from fastapi import APIRouter, HTTPException, Request, WebSocket
from fastapi.responses import RedirectResponse, Response, StreamingResponse
from starlette.background import BackgroundTask
from starlette.websockets import WebSocketDisconnect, WebSocketState
from websockets.asyncio.client import connect as ws_connect
from websockets.exceptions import ConnectionClosed, InvalidHandshake
from websockets.typing import Subprotocol

from app.scene import RobotScene, SceneManager

log = logging.getLogger(__name__)

#: Request headers passed to the viser server (everything else, cookies included, stays here).
FORWARDED_REQUEST_HEADERS: tuple[str, ...] = (
    "accept",
    "accept-encoding",
    "accept-language",
    "cache-control",
    "if-modified-since",
    "if-none-match",
    "range",
    "user-agent",
)
_HOP_BY_HOP = frozenset(
    {
        "connection",
        "keep-alive",
        "proxy-authenticate",
        "proxy-authorization",
        "te",
        "trailer",
        "trailers",
        "transfer-encoding",
        "upgrade",
    }
)
#: Close codes that may not be sent in a close frame (RFC 6455 7.4.1) and what is sent instead.
_RESERVED_CLOSE = {1004: 1000, 1005: 1000, 1006: 1011, 1015: 1011}


#: The other name of each loopback host: the page on one loads the 3D view from the other.
LOOPBACK_TWINS: dict[str, str] = {
    "127.0.0.1": "localhost",
    "localhost": "127.0.0.1",
    "[::1]": "localhost",
}


def scene_src(
    key: str,
    page_host: str,
    *,
    scheme: str = "http",
    scene_host: str | None = None,
    prefix: str = "/scene",
) -> str:
    """The URL the page loads a scene from, for a page served at ``page_host`` (``host[:port]``).

    A browser runs a frame from another *site* in its own process, so the 3D view's rendering
    does not hold up the page (the timeline keeps taking the mouse while the robot is drawn;
    with software WebGL this more than doubles the poses shown while scrubbing). So the scene
    is loaded from another name of the same server: ``scene_host`` when given, else the other
    loopback name (``127.0.0.1`` and ``localhost``); otherwise (``scene_host="same"``, or a
    page under a name with no known twin) from the page's own origin.

    >>> scene_src("K", "127.0.0.1:7860")
    'http://localhost:7860/scene/K/'
    >>> scene_src("K", "lab-pc:7860"), scene_src("K", "lab-pc:7860", scene_host="10.0.0.5")
    ('/scene/K/', 'http://10.0.0.5:7860/scene/K/')
    """
    path = f"{prefix}/{key}/"
    host, _, port = (
        page_host.rpartition(":") if not page_host.endswith("]") else (page_host, "", "")
    )
    if not host or not port.isdigit():  # no port in the Host header
        host, port = page_host, ""
    other = scene_host if scene_host is not None else LOOPBACK_TWINS.get(host.lower())
    if not other or other == "same" or other.lower() == host.lower():
        return path
    return f"{scheme}://{other}{':' + port if port else ''}{path}"


def _sendable(code: int | None) -> int:
    """A close code that may go into a close frame."""
    if code is None:
        return 1000
    code = _RESERVED_CLOSE.get(code, code)
    return code if 1000 <= code <= 1014 or 3000 <= code <= 4999 else 1011


def _scene_of(manager: SceneManager, key: str) -> tuple[str, RobotScene] | None:
    """The session and scene with this key, or None."""
    session_id = manager.session_of(key)
    scene = manager.find(session_id) if session_id is not None else None
    if scene is None or not manager.owns_port(scene.port):
        return None
    return session_id, scene  # type: ignore[return-value]


def _scene_or_404(manager: SceneManager, key: str) -> tuple[str, RobotScene]:
    found = _scene_of(manager, key)
    if found is None:
        raise HTTPException(
            status_code=404, detail="no such 3D scene", headers={"referrer-policy": "no-referrer"}
        )
    return found


def scene_router(
    manager: SceneManager, *, prefix: str = "/scene", timeout_s: float = 30.0
) -> APIRouter:
    """The routes serving ``manager``'s scenes under ``prefix`` (see the module docstring).

    Example::

        api.include_router(scene_router(scenes))              # /scene/<key>/...

    Args:
        manager: the scenes, by key.
        prefix: the path the scenes are served under.
        timeout_s: how long to wait for a scene's server (connect and read).
    """
    router = APIRouter()
    timeout = httpx.Timeout(timeout_s)

    @router.api_route(prefix + "/{key}", methods=["GET", "HEAD"], include_in_schema=False)
    async def scene_root(key: str, request: Request) -> Response:
        _scene_or_404(manager, key)
        query = request.url.query
        # Relative, so it stays right behind a reverse proxy that adds a path prefix.
        return RedirectResponse(
            f"{key}/" + (f"?{query}" if query else ""),
            status_code=307,
            headers={"referrer-policy": "no-referrer"},
        )

    @router.api_route(
        prefix + "/{key}/{path:path}", methods=["GET", "HEAD"], include_in_schema=False
    )
    async def scene_http(key: str, path: str, request: Request) -> Response:
        session_id, scene = _scene_or_404(manager, key)
        url = httpx.URL(
            scheme="http",
            host="127.0.0.1",
            port=scene.port,
            path="/" + path,
            query=request.url.query.encode("latin-1"),
        )
        headers = {
            k: v for k, v in request.headers.items() if k.lower() in FORWARDED_REQUEST_HEADERS
        }
        client = httpx.AsyncClient(timeout=timeout, follow_redirects=False)
        try:
            upstream = await client.send(
                client.build_request("GET", url, headers=headers), stream=True
            )
        except httpx.HTTPError as exc:
            await client.aclose()
            log.warning("scene %s (port %d) did not answer: %s", session_id, scene.port, exc)
            raise HTTPException(status_code=502, detail="the 3D scene did not answer") from None
        out_headers = {k: v for k, v in upstream.headers.items() if k.lower() not in _HOP_BY_HOP}
        out_headers.setdefault("cache-control", "no-store")
        out_headers["referrer-policy"] = "no-referrer"

        async def close() -> None:
            await upstream.aclose()
            await client.aclose()

        if request.method == "HEAD":
            await close()
            return Response(status_code=upstream.status_code, headers=out_headers)
        return StreamingResponse(
            upstream.aiter_raw(),
            status_code=upstream.status_code,
            headers=out_headers,
            background=BackgroundTask(close),
        )

    async def scene_websocket(websocket: WebSocket, key: str) -> None:
        found = _scene_of(manager, key)
        if found is None:
            await websocket.close(code=4404, reason="no such 3D scene")
            return
        session_id, scene = found
        offered = [Subprotocol(p) for p in websocket.scope.get("subprotocols") or ()]
        try:
            upstream = await ws_connect(
                f"ws://127.0.0.1:{scene.port}/",
                subprotocols=offered or None,
                max_size=None,
                compression=None,
                open_timeout=timeout_s,
                user_agent_header=None,
            )
        except (OSError, InvalidHandshake, TimeoutError) as exc:
            log.warning("scene %s (port %d) refused the websocket: %s", session_id, scene.port, exc)
            await websocket.close(code=1011)
            return
        await websocket.accept(subprotocol=upstream.subprotocol)

        async def browser_to_scene() -> tuple[int, str]:
            while True:
                message = await websocket.receive()
                if message["type"] == "websocket.disconnect":
                    return int(message.get("code") or 1000), str(message.get("reason") or "")
                data = message.get("bytes")
                if data is not None:
                    await upstream.send(data)
                elif message.get("text") is not None:
                    await upstream.send(message["text"])

        async def scene_to_browser() -> tuple[int, str]:
            try:
                async for data in upstream:
                    if isinstance(data, bytes):
                        await websocket.send_bytes(data)
                    else:
                        await websocket.send_text(data)
            except ConnectionClosed:
                pass
            return int(upstream.close_code or 1000), str(upstream.close_reason or "")

        async def close_browser(code: int | None, reason: str) -> None:
            if websocket.client_state == WebSocketState.CONNECTED:
                try:
                    await websocket.close(code=_sendable(code), reason=reason[:120])
                except (RuntimeError, OSError):  # already gone
                    pass

        to_scene = asyncio.create_task(browser_to_scene())
        to_browser = asyncio.create_task(scene_to_browser())
        try:
            done, _ = await asyncio.wait(
                {to_scene, to_browser}, return_when=asyncio.FIRST_COMPLETED
            )
            finished = done.pop()
            try:
                code, reason = finished.result()
                browser_left = finished is to_scene
            except ConnectionClosed:  # forwarding to the scene failed: the scene went away
                code, reason, browser_left = upstream.close_code, upstream.close_reason or "", False
            except (WebSocketDisconnect, RuntimeError, OSError):  # the browser went away
                code, reason, browser_left = 1001, "", True
            if browser_left:
                await upstream.close(code=_sendable(code), reason=reason[:120])
            else:
                await close_browser(code, reason)
        finally:
            for task in (to_scene, to_browser):
                task.cancel()
            await asyncio.gather(to_scene, to_browser, return_exceptions=True)
            await upstream.close()
            manager.touch(session_id)

    router.add_api_websocket_route(prefix + "/{key}", scene_websocket)

    async def scene_websocket_path(websocket: WebSocket, key: str, path: str) -> None:
        await scene_websocket(websocket, key)

    router.add_api_websocket_route(prefix + "/{key}/{path:path}", scene_websocket_path)
    return router
