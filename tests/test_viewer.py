"""The meshcat viewer: listening address, self-contained animation, live mode, and a browser render."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import psutil
import pytest

from sns_pin import Controller, ViewerError
from sns_pin.simulation import simulate
from sns_pin.viewer import LiveViewer, ViewerServer, export_html

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
#: CI sets this so that a missing browser fails instead of skipping.
REQUIRE_BROWSER = os.environ.get("SNS_PIN_REQUIRE_BROWSER") == "1"


def listening_addresses(pid: int) -> set[str]:
    return {c.laddr.ip for c in psutil.Process(pid).net_connections(kind="inet") if c.status == psutil.CONN_LISTEN}


def test_server_listens_on_localhost_only_by_default():
    with ViewerServer() as server:
        assert listening_addresses(server.pid) == {"127.0.0.1"}
        assert server.web_url.startswith("http://127.0.0.1:")


def test_a_server_that_prints_nothing_in_time_is_an_error_not_a_hang():
    """1 ms is shorter than any Python start: the wait ends at the timeout, and the child is stopped."""
    with pytest.raises(ViewerError, match=r"did not start: no URLs within 0.001 s"):
        ViewerServer(timeout=0.001)
    assert not [p for p in server_processes() if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]


def test_exposing_the_server_takes_an_explicit_host():
    with ViewerServer(host="0.0.0.0") as server:
        assert listening_addresses(server.pid) == {"0.0.0.0"}


@pytest.fixture(scope="module")
def planar_run():
    controller = Controller.from_yaml(ROBOTS / "planar_6r.yaml")
    return controller, simulate(controller, progress=False)


@pytest.fixture(scope="module")
def animation_html(planar_run, tmp_path_factory):
    controller, trajectory = planar_run
    return export_html(controller, trajectory, tmp_path_factory.mktemp("html") / "animation.html")


def test_animation_html_is_self_contained(animation_html):
    html = animation_html.read_text()
    assert "new MeshCat.Viewer" in html
    assert not re.search(r"<script[^>]+src=", html) and not re.search(r"<link[^>]+href=", html)
    assert html.count("handle_command_bytearray") >= 1
    assert len(html) > 500_000  # the viewer's JavaScript is inlined


def test_live_viewer_update_returns_at_once_and_draws_decimated(planar_run):
    controller, trajectory = planar_run
    with LiveViewer(controller, rate=20.0) as live:
        assert live.url.startswith("http://127.0.0.1:")
        for q in trajectory.q[:2000]:  # 2 s of a 1 kHz loop, handed over at full rate
            live.update(q)
        time.sleep(0.3)
        drawn = live.frames_drawn
    assert 1 <= drawn <= 20


def screenshot(html: Path, out: Path, profile: Path) -> np.ndarray:
    from PIL import Image

    command = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--enable-unsafe-swiftshader",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={profile}",
        "--window-size=1000,700",
        "--virtual-time-budget=6000",
        f"--screenshot={out}",
        html.as_uri(),
    ]
    subprocess.run(command, check=True, capture_output=True, timeout=120)
    return np.asarray(Image.open(out).convert("RGB"), dtype=int)


def test_browser_renders_the_robot(animation_html, tmp_path):
    if CHROMIUM is None:
        if REQUIRE_BROWSER:
            pytest.fail("chromium is not installed (SNS_PIN_REQUIRE_BROWSER=1)")
        pytest.skip("chromium is not installed")
    pixels = screenshot(animation_html, tmp_path / "shot.png", tmp_path / "profile")
    assert pixels.std() > 10, "the screenshot is blank"
    r, g, b = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    # The links are blue (0.20, 0.35, 0.75) and the joints orange (0.90, 0.50, 0.10) in planar_6r.urdf.
    blue = (b > 120) & (b > r + 60) & (b > g + 40)
    orange = (r > 150) & (r > g + 40) & (g > b + 30)
    assert blue.sum() > 300, f"robot links not visible ({blue.sum()} blue pixels)"
    assert orange.sum() > 30, f"robot joints not visible ({orange.sum()} orange pixels)"


def server_processes() -> list[psutil.Process]:
    me = psutil.Process()
    return [p for p in me.children(recursive=True) if "sns_pin.viewer.server" in " ".join(p.cmdline())]


def test_no_server_is_left_behind_when_building_the_scene_fails(planar_run):
    import dataclasses

    from sns_pin.viewer import serve_trajectory

    controller, trajectory = planar_run
    broken = dataclasses.replace(trajectory, q=trajectory.q[:, :3])
    with pytest.raises(ValueError):
        serve_trajectory(controller, broken)
    with pytest.raises(ValueError):
        export_html(controller, broken, Path("/nonexistent/animation.html"))
    time.sleep(0.2)
    assert server_processes() == []


def test_a_failing_live_viewer_says_so(planar_run):
    from sns_pin import InputError

    controller, trajectory = planar_run
    live = LiveViewer(controller, rate=50.0)
    with pytest.raises(InputError, match="^q: expected shape"):
        live.update(np.zeros(3))
    live.scene.show = None  # the drawing thread will fail on the next frame
    live.update(trajectory.q[0])
    time.sleep(0.2)
    with pytest.raises(RuntimeError, match="stopped drawing"):
        live.update(trajectory.q[1])
    with pytest.raises(RuntimeError, match="stopped drawing"):
        live.close()
    assert server_processes() == []
