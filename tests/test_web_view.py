"""The live web view, against a real run (sim, frame_acquisition, fusion, rl and the web role):
the page in headless Chromium loads and its images update; a client that vanishes mid-stream, or
one that never reads, neither kills the web role nor holds up the pipeline. About 20 s."""

from __future__ import annotations

import asyncio
import json
import socket
import time

import aiohttp
import pytest
from chromium_cdp import Chromium, chromium_path
from runtime_helpers import Run, unique_run_id

CONFIG = """
clock: realtime
roles:
  - name: sim
    kind: sim
    heartbeat_s: 0.5
    startup_timeout_s: 60
    params: {{world: island, seed: 1}}
  - {{name: frame_acquisition, kind: frame_acquisition, heartbeat_s: 0.5, params: {{source: sim}}}}
  - name: fusion
    kind: fusion
    heartbeat_s: 0.5
    startup_timeout_s: 60
    params: {{detector: sim, depth: sim, lut_cache_dir: "{cache}"}}
  - name: rl
    kind: rl
    heartbeat_s: 0.5
    startup_timeout_s: 60
    params: {{policy: random, policy_params: {{seed: 3}}}}
  - {{name: web, kind: avsn.web.role:WebRole, rate_hz: 10, heartbeat_s: 0.5, params: {{port: {port}}}}}
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def web_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("web")
    port = _free_port()
    config = tmp / "run.yaml"
    config.write_text(CONFIG.format(cache=tmp / "lut", port=port))
    mp = pytest.MonkeyPatch()
    mp.setenv("AVSN_RUN_DIR", str(tmp / "runs"))
    run = Run(tmp, config, unique_run_id("web"), "--duration", "300")
    try:
        run.wait_manifest()
        run.wait_for(
            lambda: run.block("r1_action").publish_count > 3, timeout=90, what="the pipeline running"
        )
        run.wait_for(lambda: _page(port), timeout=30, what="the web server")
        yield run, port
    finally:
        run.cleanup()
        mp.undo()


def _page(port: int) -> str | None:
    try:
        return asyncio.run(_get(f"http://127.0.0.1:{port}/"))
    except aiohttp.ClientError:
        return None


async def _get(url: str) -> str:
    async with aiohttp.ClientSession() as s, s.get(url) as r:
        r.raise_for_status()
        return await r.text()


@pytest.mark.skipif(chromium_path() is None, reason="needs Debian's chromium (apt-get install chromium)")
def test_page_loads_and_images_update_in_chromium(web_run, tmp_path):
    _, port = web_run
    browser = Chromium(f"http://127.0.0.1:{port}/")
    try:
        deadline = time.monotonic() + 30
        while (browser.evaluate("window.avsnUpdates") or 0) < 3 and time.monotonic() < deadline:
            time.sleep(0.2)
        assert browser.evaluate("document.title") == "AVSN live view"
        assert browser.evaluate("document.getElementById('conn').textContent") == "live"
        srcs = (
            "['fisheye','map','window','fused0','fused1','fused2'].map(k => document.getElementById(k).src)"
        )
        first, n1 = browser.evaluate(srcs), browser.evaluate("window.avsnUpdates")
        # every image decoded by the browser (its natural size), not just a src string; the page
        # swaps a frame in only once decoded, so a shown image never goes back to 0 x 0
        sizes = "['fisheye','map','window','fused0'].map(k => document.getElementById(k).naturalWidth)"
        deadline = time.monotonic() + 20
        while (widths := browser.evaluate(sizes)) != [320, 360, 160, 192] and time.monotonic() < deadline:
            time.sleep(0.2)
        assert widths == [320, 360, 160, 192]
        # the images change as the run goes on (a few seconds; longer when the machine is loaded)
        deadline = time.monotonic() + 20
        while True:
            time.sleep(1.0)
            later, n2 = browser.evaluate(srcs), browser.evaluate("window.avsnUpdates")
            changed = later[0] != first[0] and later[1] != first[1]  # the fisheye and the map
            if (changed and n2 >= n1 + 5) or time.monotonic() > deadline:
                break
        assert n2 >= n1 + 5, (n1, n2)  # ~10 updates/s
        assert changed
        assert all(s.startswith("data:image/jpeg;base64,") for s in later)
        assert "ROLE" in browser.evaluate("document.getElementById('status').textContent")
        assert browser.evaluate("document.getElementById('reward').rows.length") == 10
        png = browser.screenshot()
        assert png[:8] == b"\x89PNG\r\n\x1a\n"
        (tmp_path / "web.png").write_bytes(png)
    finally:
        browser.close()


async def _vanishing_and_stuck_clients(port: int, actions) -> tuple[int, int, int]:
    """Returns the first and last update number the fresh client got, and how many r1_action the
    pipeline published while the stuck client was connected (waited for up to 20 s)."""
    url = f"http://127.0.0.1:{port}/ws"
    async with aiohttp.ClientSession() as s:
        # 1: receives part of the stream, then its TCP connection is cut without a close frame
        ws = await s.ws_connect(url)
        assert json.loads((await ws.receive(timeout=10)).data)["images"]
        ws._response.connection.transport.abort()
        # 2: a raw socket that completes the handshake and then never reads
        _, writer = await asyncio.open_connection("127.0.0.1", port)
        writer.write(
            f"GET /ws HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n".encode()
        )
        await writer.drain()
        await asyncio.sleep(3.0)
        # 3: a fresh client still gets a stream of updates
        ws3 = await s.ws_connect(url)
        updates = [json.loads((await ws3.receive(timeout=10)).data)["update"] for _ in range(5)]
        await ws3.close()
        # the pipeline goes on with the stuck client still connected
        before, deadline = actions(), time.monotonic() + 20
        while actions() - before < 10 and time.monotonic() < deadline:
            await asyncio.sleep(0.1)
        progressed = actions() - before
        writer.transport.abort()
        return updates[0], updates[-1], progressed


def test_web_role_survives_a_client_that_disconnects_mid_stream(web_run):
    run, port = web_run
    pid = run.role_pids()["web"]
    first, last, progressed = asyncio.run(
        _vanishing_and_stuck_clients(port, lambda: run.block("r1_action").publish_count)
    )
    assert last > first
    assert run.role_pids()["web"] == pid and run.restarts("web") == 0
    assert progressed >= 10  # rl answered 10 more frames while a client never read
    status = run.block("status_web").read()
    assert (time.monotonic_ns() - int(status.data["heartbeat_ns"])) * 1e-9 < 2.0
    assert int(status.data["errors"]) == 0
