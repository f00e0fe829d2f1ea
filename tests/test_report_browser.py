"""report.html in a real headless Chromium: it renders, shows the tables and the images, and the
console has no error.

Chromium is driven over the DevTools protocol (``--remote-debugging-port``) with the small
standard-library WebSocket client below: console messages, uncaught exceptions and network
requests are events there, which ``--dump-dom`` or a screenshot cannot show.  ``make test``
installs Chromium (Debian's package); elsewhere the test is skipped, except under CI where a
missing browser is a failure.
"""

from __future__ import annotations

import base64
import io
import json
import os
import shutil
import socket
import struct
import subprocess
import time
import urllib.request
from pathlib import Path

import pytest

from eval.cli import main

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--remote-allow-origins=*", "--window-size=1280,2000")
TIMEOUT_S = 60.0


def _chromium() -> str:
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed: make test installs it (make chromium)")
        pytest.skip("chromium is not installed: run `make chromium` (apt-get install chromium)")
    return path


class DevTools:
    """A minimal DevTools-protocol client over one WebSocket (RFC 6455, client side)."""

    def __init__(self, url: str) -> None:
        rest = url.split("://", 1)[1]
        hostport, path = rest.split("/", 1)
        host, port = hostport.rsplit(":", 1)
        self.sock = socket.create_connection((host, int(port)), timeout=TIMEOUT_S)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET /{path} HTTP/1.1\r\nHost: {hostport}\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                           "Sec-WebSocket-Version: 13\r\n\r\n").encode())
        response = b""
        while b"\r\n\r\n" not in response:
            chunk = self.sock.recv(4096)
            if not chunk:
                raise ConnectionError("DevTools closed the connection during the handshake")
            response += chunk
        head, self.buffer = response.split(b"\r\n\r\n", 1)
        if b" 101 " not in head.split(b"\r\n", 1)[0]:
            raise ConnectionError(f"WebSocket handshake refused: {head[:200]!r}")
        self.next_id = 0
        self.events: list[dict] = []

    def _read(self, n: int) -> bytes:
        while len(self.buffer) < n:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError("DevTools connection closed")
            self.buffer += chunk
        data, self.buffer = self.buffer[:n], self.buffer[n:]
        return data

    def _message(self) -> dict:
        payload = b""
        while True:
            b0, b1 = self._read(2)
            length = b1 & 0x7F
            if length == 126:
                length = struct.unpack(">H", self._read(2))[0]
            elif length == 127:
                length = struct.unpack(">Q", self._read(8))[0]
            mask = self._read(4) if b1 & 0x80 else None
            data = self._read(length)
            if mask:
                data = bytes(c ^ mask[i % 4] for i, c in enumerate(data))
            opcode = b0 & 0x0F
            if opcode == 8:
                raise ConnectionError("DevTools closed the WebSocket")
            if opcode in (0, 1, 2):
                payload += data
                if b0 & 0x80:
                    return json.loads(payload)

    def send(self, method: str, **params) -> dict:
        self.next_id += 1
        data = json.dumps({"id": self.next_id, "method": method, "params": params}).encode()
        header = bytes([0x81])
        n = len(data)
        if n < 126:
            header += bytes([0x80 | n])
        elif n < 65536:
            header += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            header += bytes([0x80 | 127]) + struct.pack(">Q", n)
        mask = os.urandom(4)
        self.sock.sendall(header + mask + bytes(c ^ mask[i % 4] for i, c in enumerate(data)))
        while True:
            message = self._message()
            if message.get("id") == self.next_id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message.get("result", {})
            self.events.append(message)

    def wait_for(self, method: str, timeout_s: float = TIMEOUT_S) -> dict:
        deadline = time.monotonic() + timeout_s
        for event in self.events:
            if event.get("method") == method:
                return event
        while time.monotonic() < deadline:
            event = self._message()
            self.events.append(event)
            if event.get("method") == method:
                return event
        raise TimeoutError(f"no {method} within {timeout_s} s")

    def close(self) -> None:
        self.sock.close()


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("browser") / "report"
    main(["--policies", "pd,zero", "--suite", "paper", "--workers", "1", "--trajectories", "1",
          "--out", str(out), "--no-progress"])
    return out


def test_report_renders_in_headless_chromium(report, tmp_path):
    browser = _chromium()
    profile = tmp_path / "profile"
    process = subprocess.Popen([browser, *FLAGS, f"--user-data-dir={profile}",
                                "--remote-debugging-port=0", "about:blank"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    devtools = None
    try:
        port_file = profile / "DevToolsActivePort"
        deadline = time.monotonic() + TIMEOUT_S
        while not (port_file.exists() and port_file.read_text().strip()):
            if process.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("chromium did not start: "
                                   + process.stderr.read().decode(errors="replace")[-2000:])
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as r:
            targets = json.load(r)
        page = next(t for t in targets if t["type"] == "page")
        devtools = DevTools(page["webSocketDebuggerUrl"])
        for domain in ("Page", "Runtime", "Log", "Network"):
            devtools.send(f"{domain}.enable")
        url = (report / "report.html").resolve().as_uri()
        devtools.send("Page.navigate", url=url)
        devtools.wait_for("Page.loadEventFired")
        probe = devtools.send("Runtime.evaluate", returnByValue=True, expression="""
            JSON.stringify({
              title: document.title,
              h2: [...document.querySelectorAll('h2')].map(h => h.textContent),
              tables: [...document.querySelectorAll('table')].map(t => ({
                rows: t.rows.length, width: t.getBoundingClientRect().width,
                first: t.rows[0].cells[0].textContent})),
              summary: [...document.querySelectorAll('table')][0].innerText,
              images: [...document.images].map(i => ({
                ok: i.complete && i.naturalWidth > 0, w: i.naturalWidth,
                shown: i.getBoundingClientRect().width, data: i.src.startsWith('data:image/png')})),
              resources: performance.getEntriesByType('resource').map(e => e.name),
            })""")
        page_state = json.loads(probe["result"]["value"])
        shot = devtools.send("Page.captureScreenshot", format="png")
        png = base64.b64decode(shot["data"])
        (tmp_path / "report.png").write_bytes(png)
        devtools.send("Browser.close")
    finally:
        if devtools is not None:
            devtools.close()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=10)

    assert page_state["title"].startswith("Evaluation on the paper suite")
    assert "Summary" in page_state["h2"] and "Trajectories" in page_state["h2"]
    summary = page_state["tables"][0]
    assert summary["first"] == "policy" and summary["rows"] == 3 and summary["width"] > 300
    assert "pd" in page_state["summary"] and "zero" in page_state["summary"]
    images = page_state["images"]
    assert len(images) >= 5  # dispersion, CDF, fuel, attitude, trajectories
    assert all(i["ok"] and i["data"] and i["w"] > 300 and i["shown"] > 100 for i in images)
    assert page_state["resources"] == []  # self-contained: nothing fetched

    errors = []
    for event in devtools.events:
        method, params = event.get("method"), event.get("params", {})
        if method == "Runtime.exceptionThrown":
            errors.append(params["exceptionDetails"].get("text"))
        elif method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
            errors.append(params.get("args"))
        elif method == "Log.entryAdded" and params["entry"]["level"] == "error":
            errors.append(params["entry"].get("text"))
        elif method == "Network.requestWillBeSent":
            request_url = params["request"]["url"]
            if not request_url.startswith(("file:", "data:", "about:")):
                errors.append(f"network request to {request_url}")
    assert errors == []

    from PIL import Image, ImageStat

    image = Image.open(io.BytesIO(png)).convert("L")
    assert image.size[0] >= 1000 and max(ImageStat.Stat(image).stddev) > 10  # not blank
