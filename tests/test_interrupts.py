"""Ctrl-C and SIGTERM, as a user gives them: a whole log, one line, no server left behind.

Each test runs the real command in a subprocess and signals it. The
interrupt times are spread over the run (the loop, the save, the figures,
the animation); CI (``SNS_PIN_FULL=1``) tries more of them.
"""

from __future__ import annotations

import os
import queue
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from sns_pin.simulation import Trajectory
from tests.conftest import FULL

ROOT = Path(__file__).resolve().parent.parent
SNS_PIN = [sys.executable, "-m", "sns_pin.cli"]
pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX signals")


def run_and_interrupt(args: list[str], delays: list[float], cwd: Path, timeout: float = 120.0):
    """Start ``sns-pin ARGS``, send SIGINT after each delay (s, from the start); (exit code, output)."""
    process = subprocess.Popen([*SNS_PIN, *args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    start = time.monotonic()
    for delay in delays:
        time.sleep(max(0.0, start + delay - time.monotonic()))
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
    output, _ = process.communicate(timeout=timeout)
    return process.returncode, output


def interrupt_times() -> list[list[float]]:
    """Single Ctrl-Cs spread over a planar run (about 2-5 s here), and pairs 0.3 s apart."""
    rng = np.random.default_rng(5)
    count = 12 if FULL else 4
    singles = [[float(t)] for t in rng.uniform(0.8, 6.0, count)]
    pairs = [[float(t), float(t) + 0.3] for t in rng.uniform(0.8, 5.0, count // 2)]
    return singles + pairs


@pytest.mark.parametrize("delays", interrupt_times(), ids=lambda d: "+".join(f"{t:.2f}s" for t in d))
def test_ctrl_c_during_simulate_leaves_a_whole_log_and_one_line(tmp_path, delays):
    code, output = run_and_interrupt(
        ["simulate", str(ROOT / "robots" / "planar_6r.yaml"), "--out", "out"], delays, tmp_path
    )
    assert "Traceback" not in output, output
    log = tmp_path / "out" / "trajectory.npz"
    if code == 0:  # the run ended before the first Ctrl-C
        assert "ran 3501 steps" in output
    else:
        assert code == 130, output
        lines = [line for line in output.splitlines() if line.strip() and "simulating" not in line]
        assert len(lines) == 1 and lines[0].startswith("interrupted (Ctrl-C)"), output
    if log.exists():
        trajectory = Trajectory.load(log)  # complete and loadable, whatever the moment
        assert 1 <= len(trajectory) <= 3501 and trajectory.q.shape == (len(trajectory), 6)
        assert not [p for p in log.parent.iterdir() if p.name.endswith(".partial")]


def test_a_users_own_loop_sees_keyboard_interrupt(tmp_path):
    """Ctrl-C inside Controller.problem or .step reaches the user's loop as KeyboardInterrupt, every time."""
    script = textwrap.dedent(
        f"""
        import numpy as np
        from sns_pin import Controller
        controller = Controller.from_yaml({str(ROOT / "robots" / "panda.yaml")!r})
        q, xdot = controller.robot.q_reference, np.array([0.1, 0.0, 0.0])
        while True:
            try:
                print("armed", flush=True)  # from inside the try: the next Ctrl-C lands in the loop below
                while True:
                    controller.problem(q)
                    controller.step(q, xdot)
            except BaseException as error:
                print(type(error).__name__, flush=True)
        """
    )
    process = subprocess.Popen(
        [sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path
    )
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line.strip()) for line in process.stdout], daemon=True).start()
    seen = []
    try:
        for _ in range(20 if FULL else 8):
            assert lines.get(timeout=60) == "armed"
            time.sleep(0.02)
            process.send_signal(signal.SIGINT)
            seen.append(lines.get(timeout=60))
    finally:
        process.kill()
        process.wait()
        process.stdout.close()
    assert seen == ["KeyboardInterrupt"] * len(seen), seen


def unused_port() -> int:
    """A port no one listens on now (the OS picks it), so that a busy machine cannot fail these tests."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def free(port: int) -> bool:
    with socket.socket() as probe:
        try:
            probe.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def wait_for(predicate, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


@pytest.fixture(scope="module")
def log_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("view")
    code = subprocess.run(
        [*SNS_PIN, "simulate", str(ROOT / "robots" / "planar_6r.yaml"), "--out", str(folder), "--no-animation"],
        capture_output=True,
        timeout=300,
    ).returncode
    assert code == 0
    return folder


def start_view(folder: Path, port: int) -> subprocess.Popen:
    process = subprocess.Popen(
        [*SNS_PIN, "view", str(folder), "--port", str(port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    line = process.stdout.readline()
    assert "viewer at http://127.0.0.1:" in line, line
    return process


@pytest.mark.parametrize("how", ["SIGTERM", "SIGINT", "SIGKILL"])
def test_the_viewer_server_ends_with_its_command(log_folder, how):
    port = unused_port()
    assert free(port)
    view = start_view(log_folder, port)
    try:
        assert not free(port)
        view.send_signal(getattr(signal, how))
        rest, _ = view.communicate(timeout=20)
    finally:
        view.kill()
        view.communicate()
    assert "Traceback" not in rest, rest
    assert wait_for(lambda: free(port)), f"port {port} still taken after {how}: the server outlived its command"


def test_a_taken_port_and_a_missing_or_truncated_log_are_one_line_errors(log_folder, tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = subprocess.run(
            [*SNS_PIN, "view", str(log_folder), "--port", str(port)], capture_output=True, text=True
        )
    assert result.returncode == 2 and f"port {port} on 127.0.0.1 is taken" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr + result.stdout
    missing = subprocess.run([*SNS_PIN, "view", str(tmp_path)], capture_output=True, text=True)
    assert missing.returncode == 2 and "no such file" in missing.stderr and "Traceback" not in missing.stderr
    (tmp_path / "trajectory.npz").write_bytes((log_folder / "trajectory.npz").read_bytes()[:5000])
    truncated = subprocess.run([*SNS_PIN, "view", str(tmp_path)], capture_output=True, text=True)
    assert truncated.returncode == 2 and "not a complete log" in truncated.stderr
    assert "Traceback" not in truncated.stderr


def test_a_ctrl_c_after_the_work_ends_exits_with_the_work_s_code(monkeypatch):
    """A Ctrl-C in the instant between ``main()``'s return and the change of the SIGINT handler (the CI saw it
    once, 5.0 s into a 5.0 s run) raises inside ``signal.signal``: ``script`` still exits with ``main``'s code,
    without a traceback."""
    import sns_pin.cli as cli

    real, calls = signal.signal, []

    def interrupted_once(number, handler):
        calls.append(number)
        if len(calls) == 1:
            raise KeyboardInterrupt
        return real(number, handler)

    previous = signal.getsignal(signal.SIGINT)
    monkeypatch.setattr(cli, "main", lambda: 0)
    monkeypatch.setattr(cli.signal, "signal", interrupted_once)
    try:
        with pytest.raises(SystemExit) as exited:
            cli.script()
    except KeyboardInterrupt:  # escaped script(): the traceback the user would have seen
        pytest.fail("a Ctrl-C after main() returned escaped script()")
    finally:
        real(signal.SIGINT, previous)
    assert exited.value.code == 0 and calls == [signal.SIGINT, signal.SIGINT]
