"""A minimal Chrome DevTools Protocol client over `websockets`: headless chromium on loopback,
one page, `evaluate` and `screenshot`. The browser test of the viewer drives the page with it.

    async with Browser.launch() as browser:
        page = await browser.new_page("http://127.0.0.1:8765/")
        title = await page.evaluate("document.title")
        png = await page.screenshot()

Chromium runs with software GL (SwiftShader through ANGLE: no GPU here) and the autoplay policy
that lets WebAudio start without a click; its DevTools endpoint listens on 127.0.0.1 only, on a
port it picks itself (read back from its DevToolsActivePort file).
"""

from __future__ import annotations

import asyncio
import base64
import itertools
import json
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from websockets.asyncio.client import ClientConnection, connect

from ..errors import ToolError

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")
FLAGS = (
    "--headless=new",
    "--remote-debugging-address=127.0.0.1",
    "--remote-debugging-port=0",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
    "--autoplay-policy=no-user-gesture-required",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-extensions",
    "--disable-background-networking",
    "--disable-background-timer-throttling",
    "--disable-renderer-backgrounding",
    "--disable-backgrounding-occluded-windows",
    "--mute-audio",
    "--window-size=800,640",
)


def find_chromium() -> str | None:
    for name in CHROMIUM_NAMES:
        exe = shutil.which(name)
        if exe:
            return exe
    return None


class CDPError(RuntimeError):
    pass


class Page:
    def __init__(self, browser: Browser, session_id: str):
        self.browser, self.session_id = browser, session_id

    async def send(self, method: str, params: dict | None = None, timeout: float = 60.0) -> dict:
        return await self.browser.send(method, params, self.session_id, timeout)

    async def evaluate(self, expression: str, timeout: float = 60.0):
        """The value of a JavaScript expression (promises awaited), or CDPError with the exception."""
        res = await self.send(
            "Runtime.evaluate", {"expression": expression, "awaitPromise": True, "returnByValue": True}, timeout
        )
        if "exceptionDetails" in res:
            d = res["exceptionDetails"]
            raise CDPError(f"page: {d.get('exception', {}).get('description') or d.get('text')}")
        return res["result"].get("value")

    async def wait_for(self, expression: str, timeout: float = 30.0, interval: float = 0.05):
        """Poll until `expression` is truthy; its value."""
        deadline = time.monotonic() + timeout
        while True:
            v = await self.evaluate(expression)
            if v:
                return v
            if time.monotonic() > deadline:
                raise TimeoutError(f"page: {expression} still false after {timeout:g} s")
            await asyncio.sleep(interval)

    async def screenshot(self) -> bytes:
        res = await self.send("Page.captureScreenshot", {"format": "png"})
        return base64.b64decode(res["data"])


class Browser:
    def __init__(self, proc: subprocess.Popen, ws: ClientConnection, profile: tempfile.TemporaryDirectory):
        self.proc, self.ws, self._profile = proc, ws, profile
        self._ids = itertools.count(1)
        self._waiting: dict[int, asyncio.Future] = {}
        self.console: list[str] = []
        self._reader = asyncio.create_task(self._read())

    @classmethod
    async def launch(cls, executable: str | None = None, timeout: float = 30.0) -> Browser:
        exe = executable or find_chromium()
        if exe is None:
            raise ToolError("chromium not found on PATH (the browser test); install the Debian package chromium")
        profile = tempfile.TemporaryDirectory(prefix="thinkhead-chromium-")
        args = [exe, *FLAGS, f"--user-data-dir={profile.name}", "about:blank"]
        if os.geteuid() == 0:
            args.insert(1, "--no-sandbox")  # chromium refuses to run as root with its sandbox
        proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        port_file = Path(profile.name) / "DevToolsActivePort"
        deadline = time.monotonic() + timeout
        while True:
            if port_file.exists():
                lines = port_file.read_text().split("\n")
                if len(lines) >= 2 and lines[1]:
                    break
            if proc.poll() is not None or time.monotonic() > deadline:
                proc.kill()
                profile.cleanup()
                raise ToolError(f"{exe} did not open its DevTools port (exit {proc.poll()})")
            await asyncio.sleep(0.05)
        port, path = int(lines[0]), lines[1].strip()
        ws = await connect(f"ws://127.0.0.1:{port}{path}", max_size=None)
        return cls(proc, ws, profile)

    async def __aenter__(self):
        return self

    async def __aexit__(self, *exc):
        await self.close()

    async def _read(self) -> None:
        async for raw in self.ws:
            msg = json.loads(raw)
            if "id" in msg:
                fut = self._waiting.pop(msg["id"], None)
                if fut is not None and not fut.done():
                    fut.set_result(msg)
            elif msg.get("method") == "Runtime.consoleAPICalled":
                args = msg["params"].get("args", [])
                self.console.append(" ".join(str(a.get("value", a.get("description", ""))) for a in args))
            elif msg.get("method") == "Runtime.exceptionThrown":
                self.console.append("exception: " + json.dumps(msg["params"].get("exceptionDetails", {}))[:500])

    async def send(self, method: str, params: dict | None = None, session_id: str | None = None, timeout=60.0):
        i = next(self._ids)
        fut = asyncio.get_running_loop().create_future()
        self._waiting[i] = fut
        msg: dict = {"id": i, "method": method, "params": params or {}}
        if session_id:
            msg["sessionId"] = session_id
        await self.ws.send(json.dumps(msg))
        res = await asyncio.wait_for(fut, timeout)
        if "error" in res:
            raise CDPError(f"{method}: {res['error'].get('message')}")
        return res.get("result", {})

    async def new_page(self, url: str, width: int = 800, height: int = 640) -> Page:
        target = await self.send("Target.createTarget", {"url": "about:blank"})
        attached = await self.send("Target.attachToTarget", {"targetId": target["targetId"], "flatten": True})
        page = Page(self, attached["sessionId"])
        await page.send("Runtime.enable")
        await page.send("Page.enable")
        await page.send(
            "Emulation.setDeviceMetricsOverride",
            {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False},
        )
        await page.send("Page.navigate", {"url": url})
        return page

    async def close(self) -> None:
        try:
            await asyncio.wait_for(self.send("Browser.close"), 5)
        except Exception:
            pass
        self._reader.cancel()
        await self.ws.close()
        try:
            self.proc.wait(5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._profile.cleanup()
