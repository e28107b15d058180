"""Screenshots of the dashboards, one PNG per tab, taken in a headless browser.

    .venv/bin/python tools/screenshots.py out/demo/latest/demo.rrd [--out docs/telemetry]
        [--size 1600x1000] [--tabs overview legs timing] [--wait-s S]

For each tab of lddaemon.telemetry.dashboards it opens the recording (compacted by ``rerun
rrd optimize``) in rerun's web
viewer (``rerun --serve-web --bind 127.0.0.1``, both ports on loopback), together with a
blueprint file (.rbl) whose active tab is that one, opens the page in Debian's chromium
(``chromium --headless=new``, WebGL on SwiftShader, driven over the DevTools protocol on a
loopback port) and saves ``<out>/<tab>.png`` once the page has stopped changing. The time
cursor is where the viewer puts it, at the end of the recording.

Needs chromium (``apt-get install chromium``); a missing one is a one-line error, exit 1.
docs/telemetry.md shows the screenshots this tool took. Now and then (3 of 9 times here)
the page does not show the recording (rerun's welcome screen, or the blueprint without the
data); the tool sees it (no play button in the time panel) and takes the tab again, up to
ATTEMPTS times.
"""

from __future__ import annotations

import argparse
import base64
import io
import json
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request
from pathlib import Path

from websockets.sync.client import connect

from lddaemon.core.robot import REPO_ROOT
from lddaemon.telemetry import dashboards
from lddaemon.telemetry.viewer import rerun_executable, viewer_url, wait_for_port

APPLICATION_ID = "lddaemon"  # the recorder's (TelemetryRecorder application_id)
START_S = 60.0  # [s] for the viewer and the browser to open their ports on a loaded machine
POLL_S = 3.0  # [s] between two looks at the page
ATTEMPTS = 3  # the page now and then does not show the recording (recording_shown)
# [px] the time panel's play button: columns, rows counted from the page's bottom (rerun's UI
# is laid out in fixed pixels), and the blue pixels it has (about 400).
PLAY_BUTTON_X_PX, PLAY_BUTTON_FROM_BOTTOM_PX, PLAY_BUTTON_MIN_PX = (18, 36), (28, 2), 100
MIN_WAIT_S = 30.0  # [s] at least: the web viewer's wasm loads, then the recording streams in


class ScreenshotError(RuntimeError):
    """One line saying what is missing."""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_port(port: int, proc: subprocess.Popen, what: str) -> None:
    why = wait_for_port(port, proc, START_S)
    if why is not None:
        raise ScreenshotError(f"{what} {why}")


class DevTools:
    """One chromium page over the DevTools protocol (JSON calls on the websocket ``ws``)."""

    def __init__(self, ws):
        self.ws, self.calls = ws, 0

    def call(self, method: str, **params) -> dict:
        self.calls += 1
        self.ws.send(json.dumps({"id": self.calls, "method": method, "params": params}))
        while True:
            reply = json.loads(self.ws.recv(timeout=START_S))
            if reply.get("id") == self.calls:
                if "error" in reply:
                    raise ScreenshotError(f"chromium: {method}: {reply['error'].get('message')}")
                return reply["result"]

    def screenshot(self) -> bytes:
        return base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])


def settled_screenshot(page: DevTools, wait_s: float) -> bytes:
    """The page once two looks POLL_S apart are the same image, after at least MIN_WAIT_S; at
    ``wait_s`` whatever it shows."""
    start, last = time.monotonic(), b""
    while True:
        time.sleep(POLL_S)
        shot = page.screenshot()
        elapsed = time.monotonic() - start
        if (shot == last and elapsed >= MIN_WAIT_S) or elapsed >= wait_s:
            return shot
        last = shot


def take(rrd: Path, tab: str, size: tuple[int, int], wait_s: float, chromium: str, rerun: str,
         workdir: Path) -> bytes:
    """Serve ``rrd`` with the blueprint of ``tab``; the page's screenshot (PNG)."""
    workdir.mkdir(parents=True)
    rbl = workdir / f"{tab}.rbl"
    dashboards.blueprint(tab, time_panel="collapsed").save(APPLICATION_ID, str(rbl))
    grpc_port, web_port, devtools_port = free_port(), free_port(), free_port()
    web = subprocess.Popen([rerun, "--serve-web", "--bind", "127.0.0.1", "--port", str(grpc_port),
                            "--web-viewer-port", str(web_port), str(rrd), str(rbl)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    browser = None
    try:
        wait_port(web_port, web, "the rerun web viewer")
        wait_port(grpc_port, web, "the rerun web viewer")
        url = f"http://127.0.0.1:{web_port}/?{urllib.parse.urlencode({'url': viewer_url(grpc_port)})}"
        # WebGL on SwiftShader (no GPU here); DevTools on loopback only; a profile of its own.
        browser = subprocess.Popen(
            [chromium, "--headless=new", "--no-sandbox", "--enable-unsafe-swiftshader",
             "--use-angle=swiftshader", f"--window-size={size[0]},{size[1]}",
             f"--remote-debugging-port={devtools_port}", "--remote-debugging-address=127.0.0.1",
             f"--user-data-dir={workdir / 'chromium'}", "--no-first-run", "--hide-scrollbars", url],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wait_port(devtools_port, browser, "chromium")
        with urllib.request.urlopen(f"http://127.0.0.1:{devtools_port}/json/list", timeout=10) as r:
            targets = [t for t in json.load(r) if t.get("type") == "page"]
        if not targets:
            raise ScreenshotError("chromium opened no page")
        with connect(targets[0]["webSocketDebuggerUrl"], max_size=None, open_timeout=START_S) as ws:
            png = settled_screenshot(DevTools(ws), wait_s)
    finally:
        for proc in (browser, web):
            if proc is not None and proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(10)
                except subprocess.TimeoutExpired:
                    proc.kill()
    return png


def recording_shown(png: bytes) -> bool:
    """Whether the page shows the recording: the time panel's play button, blue, at the bottom
    left. Missing on rerun's welcome screen (no recording loaded) and when only the blueprint
    arrived (an empty "log_time" timeline): both seen here, 3 of 9 times."""
    from PIL import Image  # pillow, with matplotlib in the test extra

    image = Image.open(io.BytesIO(png)).convert("RGB")
    x0, x1 = PLAY_BUTTON_X_PX
    y0, y1 = (image.height - PLAY_BUTTON_FROM_BOTTOM_PX[0], image.height - PLAY_BUTTON_FROM_BOTTOM_PX[1])
    blue = sum(1 for x in range(x0, x1) for y in range(y0, y1)
               if (lambda r, g, b: b > 200 and r < 60)(*image.getpixel((x, y))))
    return blue >= PLAY_BUTTON_MIN_PX


def take_tab(rrd: Path, tab: str, out: Path, size: tuple[int, int], wait_s: float, chromium: str,
             rerun: str, workdir: Path) -> Path:
    """:func:`take`, again while the page does not show the recording (up to ATTEMPTS);
    saves ``out/<tab>.png``."""
    for attempt in range(1, ATTEMPTS + 1):
        png = take(rrd, tab, size, wait_s, chromium, rerun, workdir / f"{tab}-{attempt}")
        if recording_shown(png):
            out.mkdir(parents=True, exist_ok=True)
            path = out / f"{tab}.png"
            path.write_bytes(png)
            return path
    raise ScreenshotError(f"{tab}: the viewer did not show the recording, {ATTEMPTS} times")


def _size(text: str) -> tuple[int, int]:
    w, h = text.lower().split("x")
    return int(w), int(h)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("rrd", type=Path, help="a recording (lddaemon-telemetry --save, make demo's demo.rrd)")
    p.add_argument("--out", type=Path, default=REPO_ROOT / "docs" / "telemetry", help="where the PNGs go")
    p.add_argument("--size", type=_size, default=(1600, 1000), metavar="WxH", help="browser window [px]")
    p.add_argument("--tabs", nargs="+", choices=dashboards.DASHBOARDS, default=list(dashboards.DASHBOARDS))
    p.add_argument("--wait-s", type=float, default=90.0, metavar="S",
                   help="longest wait for the page to settle per tab (default %(default)s)")
    args = p.parse_args(argv)
    chromium = shutil.which("chromium")
    rerun = rerun_executable()
    try:
        if chromium is None:
            raise ScreenshotError("no chromium: apt-get install chromium")
        if rerun is None:
            raise ScreenshotError("no rerun executable (the rerun-sdk package: pip install -e .)")
        if not args.rrd.is_file():
            raise ScreenshotError(f"no recording at {args.rrd}")
        with tempfile.TemporaryDirectory() as d:
            # Compacted (the recorder's many small chunks, one per entity per flush, load slowly
            # into a web viewer that draws on SwiftShader: 10x fewer chunks).
            rrd = Path(d) / "optimized.rrd"
            r = subprocess.run([rerun, "rrd", "optimize", str(args.rrd), "-o", str(rrd)], capture_output=True,
                               text=True)
            if r.returncode != 0:
                raise ScreenshotError(f"rerun rrd optimize {args.rrd}: {r.stderr.strip().splitlines()[-1:]}")
            for tab in args.tabs:
                path = take_tab(rrd, tab, args.out, args.size, args.wait_s, chromium, rerun, Path(d))
                print(f"screenshots: {tab}: {path}")
    except ScreenshotError as e:
        print(f"screenshots: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
