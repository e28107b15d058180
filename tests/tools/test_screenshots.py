"""tools/screenshots.py, which took the screenshots in docs/telemetry.md: one tab of a small
recording through rerun's web viewer in headless chromium, and its one-line errors."""

from __future__ import annotations

import io
import shutil
from pathlib import Path

import ldlcm
import numpy as np
import pytest
from PIL import Image

from lddaemon.core import robot, transport
from lddaemon.telemetry.recorder import TelemetryRecorder

from .tool_module import load_tool

screenshots = load_tool("screenshots")

SIZE = (800, 600)  # [px] a small window: SwiftShader draws it faster
N = 20  # robot states in the recording


@pytest.fixture
def recording(tmp_path) -> Path:
    """A recording of N states, poses and truths of a standing robot, 0.1 m apart."""
    rrd = tmp_path / "small.rrd"
    tp = transport.Transport("memq://")
    recorder = TelemetryRecorder(tp, rrd, flush_s=0.05)
    q = np.tile([0.0, 0.6, -1.2], robot.NUM_LEGS) * np.repeat(np.where(robot.IS_FRONT, 1.0, -1.0), 3)
    for k in range(N):
        s = ldlcm.robot_state_t()
        s.utime, s.seq, s.imu_quat, s.q = 10_000 * k, k, (0.0, 0.0, 0.0, 1.0), list(q)
        t = ldlcm.sim_truth_t()
        t.utime, t.seq, t.qpos = 10_000 * k, k, [0.1, 0.0, 0.17, 1.0, 0.0, 0.0, 0.0, *q]
        tp.publish(transport.CH_STATE, s)
        tp.publish(transport.CH_SIM_TRUTH, t)
        recorder.poll(0.0)
    recorder.close()
    tp.close()
    return rrd


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("chromium") is None, reason="no chromium (apt-get install chromium)")
def test_takes_a_tab_as_a_png_of_the_window_size(recording, tmp_path, capsys):
    out = tmp_path / "shots"
    rc = screenshots.main([str(recording), "--out", str(out), "--tabs", "timing", "--size",
                           f"{SIZE[0]}x{SIZE[1]}", "--wait-s", "60"])
    assert rc == 0 and capsys.readouterr().out == f"screenshots: timing: {out / 'timing.png'}\n"
    png = (out / "timing.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    # The page's viewport: the window less chromium's own frame in headless mode (none in width).
    assert width == SIZE[0] and 0.7 * SIZE[1] < height <= SIZE[1]
    assert list(out.iterdir()) == [out / "timing.png"]


def test_without_chromium_it_says_so_in_one_line(recording, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))  # no chromium there
    assert screenshots.main([str(recording), "--out", str(tmp_path / "shots")]) == 1
    assert capsys.readouterr().err == "screenshots: no chromium: apt-get install chromium\n"
    assert not (tmp_path / "shots").exists()


def test_a_missing_recording_is_a_one_line_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(screenshots.shutil, "which", lambda name: f"/usr/bin/{name}")  # chromium or not
    assert screenshots.main([str(tmp_path / "none.rrd")]) == 1
    assert capsys.readouterr().err == f"screenshots: no recording at {tmp_path / 'none.rrd'}\n"


def test_a_page_without_the_recording_is_told_from_one_with_it():
    from lddaemon.telemetry.recorder import MEASURED

    def png(color, size=(800, 600)) -> bytes:
        image = Image.new("RGB", size, (255, 255, 255))
        (x0, x1), (b0, b1) = screenshots.PLAY_BUTTON_X_PX, screenshots.PLAY_BUTTON_FROM_BOTTOM_PX
        for x in range(x0 + 2, x1 - 2):
            for y in range(size[1] - b0 + 4, size[1] - b1 - 4):
                image.putpixel((x, y), color)
        buffer = io.BytesIO()
        image.save(buffer, format="PNG")
        return buffer.getvalue()

    assert screenshots.recording_shown(png((24, 106, 221)))  # rerun's play button
    assert screenshots.recording_shown(png((24, 106, 221), (1600, 857)))  # any window size
    assert not screenshots.recording_shown(png((255, 255, 255)))  # welcome screen, empty timeline
    assert not screenshots.recording_shown(png(MEASURED))  # a plot line's blue is not the button's
