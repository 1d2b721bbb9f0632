"""The web view's HTTP + WebSocket server (aiohttp), in a thread of the web role's process.

Read-only: ``GET /`` (the page), ``GET /static/*``, ``GET /ws`` (a WebSocket on which the server
pushes one JSON update per rendered frame; it reads nothing from the client). The role hands each
new update to :meth:`WebServer.publish` from its own thread and never waits: every client has its
own sender that always sends the newest update, so a slow client skips updates and a vanished one
is dropped, and neither reaches the pipeline.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
from importlib import resources
from pathlib import Path

from aiohttp import WSMsgType, web

log = logging.getLogger(__name__)
STATIC = Path(str(resources.files("avsn.web") / "static"))


class WebServer:
    def __init__(self, host: str, port: int):
        self.host, self.port = host, port
        self._loop: asyncio.AbstractEventLoop | None = None
        self._latest: str | None = None
        self._wakes: set[asyncio.Event] = set()  # one per connected client, set on each new update
        self._clients = 0
        self.sent = 0
        self.disconnects = 0
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._runner: web.AppRunner | None = None
        self._thread = threading.Thread(target=self._serve, name="web-server", daemon=True)

    @property
    def clients(self) -> int:
        return self._clients

    def start(self, timeout_s: float = 10.0) -> None:
        self._thread.start()
        if not self._ready.wait(timeout_s):
            raise RuntimeError(f"web server did not start within {timeout_s:g} s")
        if self._error is not None:
            raise RuntimeError(
                f"web server cannot listen on {self.host}:{self.port}: {self._error}"
            ) from self._error

    def publish(self, payload: str) -> None:
        """Hand over the newest update (any thread; returns at once)."""
        if self._loop is not None:
            self._loop.call_soon_threadsafe(self._set_latest, payload)

    def stop(self) -> None:
        if self._loop is not None and self._runner is not None:
            fut = asyncio.run_coroutine_threadsafe(self._runner.cleanup(), self._loop)
            with contextlib.suppress(Exception):
                fut.result(timeout=3.0)
            self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=3.0)

    # ------------------------------------------------------------------ server thread
    def _set_latest(self, payload: str) -> None:
        self._latest = payload
        for wake in self._wakes:
            wake.set()

    def _serve(self) -> None:
        self._loop = asyncio.new_event_loop()
        asyncio.set_event_loop(self._loop)
        app = web.Application()
        app.router.add_get("/", self._index)
        app.router.add_get("/ws", self._ws)
        app.router.add_static("/static", STATIC)
        self._runner = web.AppRunner(app, access_log=None)
        try:
            self._loop.run_until_complete(self._runner.setup())
            site = web.TCPSite(self._runner, self.host, self.port)
            self._loop.run_until_complete(site.start())
        except OSError as e:
            self._error = e
            self._ready.set()
            return
        self._ready.set()
        log.info("web view on http://%s:%d/", self.host, self.port)
        self._loop.run_forever()
        self._loop.close()

    async def _index(self, request: web.Request) -> web.FileResponse:
        return web.FileResponse(STATIC / "index.html")

    async def _ws(self, request: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(heartbeat=5.0, max_msg_size=1 << 16)
        await ws.prepare(request)
        self._clients += 1
        wake = asyncio.Event()
        if self._latest is not None:
            wake.set()  # a new client gets the newest update at once
        self._wakes.add(wake)
        sender = asyncio.ensure_future(self._send_loop(ws, wake))
        try:
            async for msg in ws:  # read-only: client messages are ignored; this loop sees the close
                if msg.type == WSMsgType.ERROR:
                    break
        finally:
            self._wakes.discard(wake)
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await sender
            self._clients -= 1
            self.disconnects += 1
        return ws

    async def _send_loop(self, ws: web.WebSocketResponse, wake: asyncio.Event) -> None:
        try:
            while not ws.closed:
                await wake.wait()
                wake.clear()
                # awaits this client's socket only: a slow client falls behind and skips updates
                await ws.send_str(self._latest)
                self.sent += 1
        except (ConnectionResetError, RuntimeError) as e:  # the client went away mid-send
            log.info("web client dropped: %s", e)
            with contextlib.suppress(Exception):
                await ws.close()
