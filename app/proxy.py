"""Serve every session's viser scene under the app's own port, at ``/scene/<session>/``.

Example::

    from fastapi import FastAPI
    from app.proxy import scene_router
    from app.scene import SceneManager

    api = FastAPI()
    scenes = SceneManager()
    api.include_router(scene_router(scenes, guard=require_login))
    scene = scenes.get("tab-1")          # then, in the page: <iframe src="/scene/tab-1/">

Each :class:`~app.scene.RobotScene` runs its own viser server on a loopback port. Viser's
browser client is one self-contained ``index.html`` that opens its websocket on its own page
URL with the query and the trailing slash removed: the page ``/scene/<session>/`` connects to
``ws(s)://<host>/scene/<session>`` with the subprotocol ``viser-v<viser version>`` (the server
closes connections whose version differs with code 1002). So this router forwards:

- HTTP ``GET``/``HEAD`` ``/scene/<session>/<path>`` to ``http://127.0.0.1:<port>/<path>``
  (streamed; status, content type and encoding passed through; ``/scene/<session>`` redirects
  to ``/scene/<session>/``);
- websockets on ``/scene/<session>`` (and ``/scene/<session>/<path>``) to
  ``ws://127.0.0.1:<port>/``: the subprotocols the browser offers are offered upstream and
  the one viser selects is accepted, text and binary frames go both ways unchanged, and
  whichever side closes first closes the other with its close code.

Only scenes the manager owns are reachable (the port comes from the manager's scene, the host
is always 127.0.0.1): an unknown session is a 404 (HTTP) or a rejected handshake (websocket),
and never creates a scene. ``guard`` (a FastAPI dependency, e.g. the app's login check taking
a ``starlette.requests.HTTPConnection``) runs before every route, websockets included: when
it raises ``HTTPException(401)``, HTTP answers 401 and the websocket handshake is refused.
"""

from __future__ import annotations

import asyncio
import logging
from typing import Callable

import httpx
from fastapi import APIRouter, Depends, HTTPException, Request, WebSocket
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
    "accept", "accept-encoding", "accept-language", "cache-control", "if-modified-since",
    "if-none-match", "range", "user-agent",
)
_HOP_BY_HOP = frozenset({
    "connection", "keep-alive", "proxy-authenticate", "proxy-authorization", "te", "trailer",
    "trailers", "transfer-encoding", "upgrade",
})
#: Close codes that may not be sent in a close frame (RFC 6455 7.4.1) and what is sent instead.
_RESERVED_CLOSE = {1004: 1000, 1005: 1000, 1006: 1011, 1015: 1011}


def _sendable(code: int | None) -> int:
    """A close code that may go into a close frame."""
    if code is None:
        return 1000
    code = _RESERVED_CLOSE.get(code, code)
    return code if 1000 <= code <= 1014 or 3000 <= code <= 4999 else 1011


def _scene_or_404(manager: SceneManager, session_id: str) -> RobotScene:
    scene = manager.find(session_id)
    if scene is None or not manager.owns_port(scene.port):
        raise HTTPException(status_code=404, detail="no 3D scene for this session")
    return scene


def scene_router(manager: SceneManager, guard: Callable | None = None, *, prefix: str = "/scene",
                 timeout_s: float = 30.0) -> APIRouter:
    """The routes serving ``manager``'s scenes under ``prefix`` (see the module docstring).

    Example::

        api.include_router(scene_router(scenes))              # /scene/<session>/...
        api.include_router(scene_router(scenes, guard=check)) # check(conn) before every route

    Args:
        manager: the scenes, by session id.
        guard: an optional FastAPI dependency applied to the HTTP and the websocket routes.
        prefix: the path the scenes are served under.
        timeout_s: how long to wait for a scene's server (connect and read).
    """
    deps = [Depends(guard)] if guard is not None else []
    router = APIRouter()
    timeout = httpx.Timeout(timeout_s)

    @router.api_route(prefix + "/{session_id}", methods=["GET", "HEAD"], dependencies=deps,
                      include_in_schema=False)
    async def scene_root(session_id: str, request: Request) -> Response:
        _scene_or_404(manager, session_id)
        query = request.url.query
        # Relative, so it stays right behind a reverse proxy that adds a path prefix.
        return RedirectResponse(f"{session_id}/" + (f"?{query}" if query else ""), status_code=307)

    @router.api_route(prefix + "/{session_id}/{path:path}", methods=["GET", "HEAD"],
                      dependencies=deps, include_in_schema=False)
    async def scene_http(session_id: str, path: str, request: Request) -> Response:
        scene = _scene_or_404(manager, session_id)
        url = httpx.URL(scheme="http", host="127.0.0.1", port=scene.port, path="/" + path,
                        query=request.url.query.encode("latin-1"))
        headers = {k: v for k, v in request.headers.items() if k.lower() in FORWARDED_REQUEST_HEADERS}
        client = httpx.AsyncClient(timeout=timeout, follow_redirects=False)
        try:
            upstream = await client.send(client.build_request("GET", url, headers=headers), stream=True)
        except httpx.HTTPError as exc:
            await client.aclose()
            log.warning("scene %s (port %d) did not answer: %s", session_id, scene.port, exc)
            raise HTTPException(status_code=502, detail="the 3D scene did not answer") from None
        out_headers = {k: v for k, v in upstream.headers.items() if k.lower() not in _HOP_BY_HOP}
        out_headers.setdefault("cache-control", "no-store")

        async def close() -> None:
            await upstream.aclose()
            await client.aclose()

        if request.method == "HEAD":
            await close()
            return Response(status_code=upstream.status_code, headers=out_headers)
        return StreamingResponse(upstream.aiter_raw(), status_code=upstream.status_code,
                                 headers=out_headers, background=BackgroundTask(close))

    async def scene_websocket(websocket: WebSocket, session_id: str) -> None:
        scene = manager.find(session_id)
        if scene is None or not manager.owns_port(scene.port):
            await websocket.close(code=4404, reason="no 3D scene for this session")
            return
        offered = [Subprotocol(p) for p in websocket.scope.get("subprotocols") or ()]
        try:
            upstream = await ws_connect(f"ws://127.0.0.1:{scene.port}/", subprotocols=offered or None,
                                        max_size=None, compression=None, open_timeout=timeout_s,
                                        user_agent_header=None)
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
            done, _ = await asyncio.wait({to_scene, to_browser}, return_when=asyncio.FIRST_COMPLETED)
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

    router.add_api_websocket_route(prefix + "/{session_id}", scene_websocket, dependencies=deps)

    async def scene_websocket_path(websocket: WebSocket, session_id: str, path: str) -> None:
        await scene_websocket(websocket, session_id)

    router.add_api_websocket_route(prefix + "/{session_id}/{path:path}", scene_websocket_path,
                                   dependencies=deps)
    return router

