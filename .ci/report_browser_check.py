#!/usr/bin/env python3
"""Opens an HTML report in headless Chromium as a reader would, over the DevTools protocol.

Checks that the page logs no console error and throws no exception, that every <img> loaded
(complete, with a natural size), that it fetched nothing but data: and file: URLs (it must open
offline), and writes a full-page screenshot at the given width.

usage: report_browser_check.py CHROMIUM REPORT.html SCREENSHOT.png [WIDTH_PX]

Only the standard library: the WebSocket client below is the minimum of RFC 6455 the DevTools
protocol needs (text frames, client masking, fragmented and large frames, ping and close).
"""

import base64
import json
import os
import pathlib
import shutil
import socket
import struct
import subprocess
import sys
import tempfile
import time

TIMEOUT_S = 60


class WebSocket:
    def __init__(self, url):
        assert url.startswith("ws://"), url
        hostport, _, path = url[len("ws://"):].partition("/")
        host, _, port = hostport.partition(":")
        self.sock = socket.create_connection((host, int(port)), timeout=TIMEOUT_S)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            (
                f"GET /{path} HTTP/1.1\r\nHost: {hostport}\r\nUpgrade: websocket\r\n"
                f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                "Sec-WebSocket-Version: 13\r\n\r\n"
            ).encode()
        )
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(4096)
            if not chunk:
                raise RuntimeError("DevTools closed the connection during the handshake")
            head += chunk
        status = head.split(b"\r\n", 1)[0]
        if b" 101 " not in status:
            raise RuntimeError(f"DevTools refused the WebSocket: {status!r}")
        self.buffer = head.split(b"\r\n\r\n", 1)[1]

    def _read(self, n):
        while len(self.buffer) < n:
            chunk = self.sock.recv(1 << 20)
            if not chunk:
                raise RuntimeError("DevTools closed the connection")
            self.buffer += chunk
        out, self.buffer = self.buffer[:n], self.buffer[n:]
        return out

    def _send_frame(self, opcode, payload):
        header = bytes([0x80 | opcode])
        n = len(payload)
        if n < 126:
            header += bytes([0x80 | n])
        elif n < 1 << 16:
            header += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            header += bytes([0x80 | 127]) + struct.pack(">Q", n)
        mask = os.urandom(4)
        masked = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
        self.sock.sendall(header + mask + masked)

    def send(self, text):
        self._send_frame(0x1, text.encode())

    def receive(self):
        message = b""
        while True:
            b0, b1 = self._read(2)
            opcode, n = b0 & 0x0F, b1 & 0x7F
            if n == 126:
                (n,) = struct.unpack(">H", self._read(2))
            elif n == 127:
                (n,) = struct.unpack(">Q", self._read(8))
            mask = self._read(4) if b1 & 0x80 else None
            payload = self._read(n)
            if mask:
                payload = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
            if opcode == 0x9:
                self._send_frame(0xA, payload)
                continue
            if opcode == 0x8:
                raise RuntimeError("DevTools closed the WebSocket")
            if opcode in (0x0, 0x1, 0x2):
                message += payload
                if b0 & 0x80:
                    return message.decode()


class DevTools:
    def __init__(self, ws):
        self.ws = ws
        self.next_id = 0
        self.events = []

    def call(self, method, session=None, **params):
        self.next_id += 1
        request = {"id": self.next_id, "method": method, "params": params}
        if session:
            request["sessionId"] = session
        self.ws.send(json.dumps(request))
        deadline = time.monotonic() + TIMEOUT_S
        while time.monotonic() < deadline:
            message = json.loads(self.ws.receive())
            if message.get("id") == self.next_id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message.get("result", {})
            self.events.append(message)
        raise RuntimeError(f"{method}: no answer in {TIMEOUT_S} s")

    def wait_for(self, method):
        deadline = time.monotonic() + TIMEOUT_S
        while time.monotonic() < deadline:
            if any(e.get("method") == method for e in self.events):
                return
            self.events.append(json.loads(self.ws.receive()))
        raise RuntimeError(f"no {method} in {TIMEOUT_S} s")


def main():
    if len(sys.argv) not in (4, 5):
        sys.exit(__doc__)
    chromium, report, screenshot = sys.argv[1:4]
    width = int(sys.argv[4]) if len(sys.argv) == 5 else 1280
    url = pathlib.Path(report).resolve().as_uri()
    profile = tempfile.mkdtemp(prefix="tscal-chromium-")
    browser = subprocess.Popen(
        [
            chromium,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            f"--user-data-dir={profile}",
            "--remote-debugging-port=0",
            "about:blank",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        port_file = pathlib.Path(profile) / "DevToolsActivePort"
        deadline = time.monotonic() + TIMEOUT_S
        while not (port_file.exists() and len(port_file.read_text().split("\n")) >= 2):
            if browser.poll() is not None or time.monotonic() > deadline:
                sys.exit(f"{chromium} did not start its DevTools endpoint")
            time.sleep(0.1)
        port, path = port_file.read_text().split("\n")[:2]
        tools = DevTools(WebSocket(f"ws://127.0.0.1:{port}{path}"))
        target = tools.call("Target.createTarget", url="about:blank")["targetId"]
        session = tools.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        for domain in ("Page", "Runtime", "Log", "Network"):
            tools.call(f"{domain}.enable", session)
        tools.call(
            "Emulation.setDeviceMetricsOverride",
            session,
            width=width,
            height=900,
            deviceScaleFactor=1,
            mobile=False,
        )
        tools.events.clear()
        tools.call("Page.navigate", session, url=url)
        tools.wait_for("Page.loadEventFired")
        images = tools.call(
            "Runtime.evaluate",
            session,
            returnByValue=True,
            expression="""(() => {
                const all = [...document.images];
                return {count: all.length,
                        broken: all.filter(i => !(i.complete && i.naturalWidth > 0))
                                   .map(i => i.closest('figure') ? i.closest('figure').id : i.alt),
                        tables: document.querySelectorAll('table').length,
                        sections: [...document.querySelectorAll('section')].map(s => s.id)};
            })()""",
        )["result"]["value"]
        height = tools.call("Page.getLayoutMetrics", session)["cssContentSize"]["height"]
        tools.call(
            "Emulation.setDeviceMetricsOverride",
            session,
            width=width,
            height=int(height),
            deviceScaleFactor=1,
            mobile=False,
        )
        shot = tools.call(
            "Page.captureScreenshot", session, format="png", captureBeyondViewport=True
        )
        pathlib.Path(screenshot).write_bytes(base64.b64decode(shot["data"]))

        problems = []
        for event in tools.events:
            method, params = event.get("method"), event.get("params", {})
            if method == "Runtime.exceptionThrown":
                problems.append(f"exception: {params['exceptionDetails'].get('text')}")
            elif method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
                problems.append(f"console {params['type']}: {params.get('args')}")
            elif method == "Log.entryAdded" and params["entry"].get("level") == "error":
                problems.append(f"log error: {params['entry'].get('text')}")
            elif method == "Network.requestWillBeSent":
                fetched = params["request"]["url"]
                if not fetched.startswith(("data:", "file:", "about:")):
                    problems.append(f"fetched {fetched} (the report must open offline)")
        if images["count"] == 0:
            problems.append("the page has no figure")
        problems.extend(f"figure {name} did not load" for name in images["broken"])
        print(
            f"{report}: {images['count'] - len(images['broken'])} of {images['count']} figures "
            f"loaded, {images['tables']} tables, "
            f"sections {', '.join(images['sections'])}; screenshot {screenshot} "
            f"({width} × {int(height)} px)"
        )
        for problem in problems:
            print(f"  FAIL: {problem}")
        sys.exit(1 if problems else 0)
    finally:
        browser.terminate()
        try:
            browser.wait(timeout=10)
        except subprocess.TimeoutExpired:
            browser.kill()
        shutil.rmtree(profile, ignore_errors=True)


if __name__ == "__main__":
    main()
