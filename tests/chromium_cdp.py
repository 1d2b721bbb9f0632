"""A headless Chromium (Debian's ``chromium``) driven over the DevTools protocol, for page tests.

Starts ``chromium --headless --remote-debugging-port=0 URL``, reads the DevTools address it
prints, and talks to the page's target over a WebSocket (aiohttp's client): evaluate JavaScript,
capture a screenshot. No Selenium or driver binary needed."""

from __future__ import annotations

import asyncio
import base64
import itertools
import json
import re
import shutil
import subprocess
import tempfile
import time

import aiohttp


def chromium_path() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


class Chromium:
    def __init__(self, url: str, width: int = 1400, height: int = 900):
        self.profile = tempfile.mkdtemp(prefix="avsn-chromium-")
        self.proc = subprocess.Popen(
            [chromium_path(), "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
             "--no-first-run", "--remote-debugging-port=0", f"--user-data-dir={self.profile}",
             f"--window-size={width},{height}", url],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        self.port = self._devtools_port()
        self._ids = itertools.count(1)
        self.loop = asyncio.new_event_loop()
        self.session = None
        self.ws = None

    def _devtools_port(self, timeout_s: float = 30.0) -> int:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            line = self.proc.stderr.readline()
            m = re.search(r"DevTools listening on ws://[^:]+:(\d+)/", line or "")
            if m:
                return int(m.group(1))
            if self.proc.poll() is not None:
                raise RuntimeError(f"chromium exited with {self.proc.returncode}")
        raise RuntimeError("chromium printed no DevTools address")

    async def _connect(self):
        self.session = aiohttp.ClientSession()
        for _ in range(100):
            async with self.session.get(f"http://127.0.0.1:{self.port}/json") as r:
                pages = [t for t in await r.json() if t["type"] == "page"]
            if pages:
                break
            await asyncio.sleep(0.1)
        self.ws = await self.session.ws_connect(pages[0]["webSocketDebuggerUrl"], max_msg_size=1 << 26)

    async def _call(self, method: str, **params):
        if self.ws is None:
            await self._connect()
        cid = next(self._ids)
        await self.ws.send_str(json.dumps({"id": cid, "method": method, "params": params}))
        while True:
            msg = json.loads((await self.ws.receive()).data)
            if msg.get("id") == cid:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg["result"]

    def evaluate(self, expression: str):
        result = self.loop.run_until_complete(self._call("Runtime.evaluate", expression=expression,
                                                          returnByValue=True))  # fmt: skip
        return result["result"].get("value")

    def screenshot(self) -> bytes:
        result = self.loop.run_until_complete(self._call("Page.captureScreenshot", format="png"))
        return base64.b64decode(result["data"])

    def close(self) -> None:
        async def shut():
            if self.ws is not None:
                await self.ws.close()
            if self.session is not None:
                await self.session.close()

        self.loop.run_until_complete(shut())
        self.loop.close()
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        shutil.rmtree(self.profile, ignore_errors=True)
