#!/usr/bin/env python3
"""view_page.py: loads the viewer page in headless Chromium (software GL, SwiftShader) through
the DevTools protocol, waits until the page says it is done (document.title 'ready' or
'error'), and writes the page's #result (JSON) to OUT; with --screenshot FILE also the window
as a PNG. Used by tests/test_view_browser.sh and bench/bench_view.sh.

Usage: view_page.py URL OUT [--width W --height H] [--screenshot FILE] [--wait-seconds S]
       view_page.py --launch "prt-coordinator view ..." QUERY OUT [...]
With --drag DX,DY (a page without test=1): once it is drawn, a left-button drag of DX, DY
pixels from the canvas's centre, as a user's mouse would (the page's own handler turns the
map), then, drawn again, the result is {width, height, ypr, frames: [the canvas]}.
With --launch the browser starts first; then the command (a `view`) is started, the page
opened at its printed address plus ?QUERY as soon as it prints it, its start time added to
the result as launch_epoch_ms, and the command stopped with SIGTERM at the end.
Exit 0 when the page reached 'ready', 1 otherwise (its error printed)."""
import argparse
import base64
import json
import os
import shlex
import shutil
import socket
import struct
import subprocess
import sys
import tempfile
import time
import urllib.request


class DevTools:
    """A minimal WebSocket client for one DevTools target (RFC 6455, text frames)."""

    def __init__(self, ws_url, timeout_s):
        rest = ws_url.split("://", 1)[1]
        hostport, path = rest.split("/", 1)
        host, port = hostport.split(":")
        self.sock = socket.create_connection((host, int(port)), timeout=timeout_s)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(("GET /%s HTTP/1.1\r\nHost: %s\r\nUpgrade: websocket\r\n"
                           "Connection: Upgrade\r\nSec-WebSocket-Key: %s\r\n"
                           "Sec-WebSocket-Version: 13\r\n\r\n" % (path, hostport, key)).encode())
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(4096)
            if not chunk:
                raise RuntimeError("DevTools closed the handshake")
            head += chunk
        if b" 101 " not in head.split(b"\r\n", 1)[0]:
            raise RuntimeError("DevTools refused the WebSocket: %r" % head[:80])
        self.buf = head.split(b"\r\n\r\n", 1)[1]
        self.next_id = 0

    def _read(self, n):
        while len(self.buf) < n:
            chunk = self.sock.recv(1 << 20)
            if not chunk:
                raise RuntimeError("DevTools closed the connection")
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def _message(self):
        data = b""
        while True:
            b0, b1 = self._read(2)
            n = b1 & 0x7F
            if n == 126:
                n = struct.unpack(">H", self._read(2))[0]
            elif n == 127:
                n = struct.unpack(">Q", self._read(8))[0]
            data += self._read(n)
            if b0 & 0x80:
                return json.loads(data)

    def call(self, method, **params):
        self.next_id += 1
        payload = json.dumps({"id": self.next_id, "method": method, "params": params}).encode()
        mask = os.urandom(4)
        n = len(payload)
        head = bytes([0x81]) + (bytes([0x80 | n]) if n < 126 else
                                bytes([0x80 | 126]) + struct.pack(">H", n) if n < 65536 else
                                bytes([0x80 | 127]) + struct.pack(">Q", n))
        self.sock.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload)))
        while True:
            msg = self._message()
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise RuntimeError("%s: %s" % (method, msg["error"]))
                return msg.get("result", {})

    def evaluate(self, expr):
        r = self.call("Runtime.evaluate", expression=expr, returnByValue=True)
        return r.get("result", {}).get("value")


def browser():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def open_page(chrome, profile, width, height, timeout_s):
    """Starts Chromium on about:blank; returns (process, DevTools of its page)."""
    proc = subprocess.Popen(
        [chrome, "--headless=new", "--no-sandbox", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--remote-debugging-port=0", "--no-first-run",
         "--user-data-dir=" + profile, "--window-size=%d,%d" % (width, height), "about:blank"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    port_file = os.path.join(profile, "DevToolsActivePort")
    for _ in range(600):
        if os.path.exists(port_file) and open(port_file).read().count("\n") >= 1:
            break
        if proc.poll() is not None:
            raise RuntimeError("chromium exited with %d" % proc.returncode)
        time.sleep(0.1)
    port = int(open(port_file).read().split("\n")[0])
    for _ in range(100):
        with urllib.request.urlopen("http://127.0.0.1:%d/json/list" % port) as r:
            pages = [t for t in json.load(r) if t.get("type") == "page"]
        if pages:
            return proc, DevTools(pages[0]["webSocketDebuggerUrl"], timeout_s)
        time.sleep(0.1)
    raise RuntimeError("chromium shows no page target")


def drag(dt, delta, deadline):
    """Drags the canvas by delta through mouse events; the frame after it goes to #result."""
    box = json.loads(dt.evaluate("JSON.stringify(document.getElementById('canvas')"
                                 ".getBoundingClientRect())"))
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    dt.evaluate("document.title = 'dragging'")
    dt.call("Input.dispatchMouseEvent", type="mouseMoved", x=x, y=y)
    dt.call("Input.dispatchMouseEvent", type="mousePressed", x=x, y=y, button="left",
            buttons=1, clickCount=1)
    dt.call("Input.dispatchMouseEvent", type="mouseMoved", x=x + delta[0], y=y + delta[1],
            button="left", buttons=1)
    dt.call("Input.dispatchMouseEvent", type="mouseReleased", x=x + delta[0], y=y + delta[1],
            button="left", buttons=0, clickCount=1)
    title = ""
    while time.time() < deadline:
        title = dt.evaluate("document.title") or ""
        if title in ("ready", "error"):
            break
        time.sleep(0.2)
    dt.evaluate("document.getElementById('result').textContent = JSON.stringify({"
                "width: viewer.canvas.width, height: viewer.canvas.height, ypr: viewer.s.ypr, "
                "frames: [b64(viewer.pixels())]})")
    return title


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("url")
    ap.add_argument("out")
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--height", type=int, default=800)
    ap.add_argument("--screenshot")
    ap.add_argument("--wait-seconds", type=float, default=600)
    ap.add_argument("--launch")
    ap.add_argument("--drag")
    a = ap.parse_args()
    chrome = browser()
    if not chrome:
        print("view_page: no chromium on PATH", file=sys.stderr)
        return 1
    profile = tempfile.mkdtemp(prefix="view_page.")
    proc = view = None
    try:
        proc, dt = open_page(chrome, profile, a.width, a.height, a.wait_seconds)
        dt.call("Page.enable")
        dt.call("Emulation.setDeviceMetricsOverride", width=a.width, height=a.height,
                deviceScaleFactor=1, mobile=False)
        url = a.url
        if a.launch:
            launch_ms = time.time() * 1000
            view = subprocess.Popen(shlex.split(a.launch), stdout=subprocess.PIPE, text=True)
            for line in view.stdout:
                if line.startswith("view: url="):
                    base = line.strip()[len("view: url="):]
                    url = base + ("&" if "?" in base else "?") + a.url
                    break
            else:
                raise RuntimeError("the launched command printed no address")
        dt.call("Page.navigate", url=url)
        deadline, title = time.time() + a.wait_seconds, ""
        while time.time() < deadline:
            title = dt.evaluate("document.title") or ""
            if title in ("ready", "error"):
                break
            time.sleep(0.2)
        if a.drag and title == "ready":
            title = drag(dt, [float(x) for x in a.drag.split(",")], deadline)
        result = dt.evaluate("document.getElementById('result') ? "
                             "document.getElementById('result').textContent : ''") or ""
        if a.launch and title == "ready" and result:
            r = json.loads(result)
            r["launch_epoch_ms"] = launch_ms
            result = json.dumps(r)
        with open(a.out, "w") as f:
            f.write(result)
        if a.screenshot and title == "ready":
            shot = dt.call("Page.captureScreenshot", format="png")
            with open(a.screenshot, "wb") as f:
                f.write(base64.b64decode(shot["data"]))
        if title != "ready":
            print("view_page: the page did not finish (title %r): %s" % (title, result[:300]),
                  file=sys.stderr)
            return 1
        return 0
    finally:
        if view:
            view.terminate()
            view.wait(60)
        if proc:
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
        shutil.rmtree(profile, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
