"""The sns-pin command line: check, simulate, view."""

from __future__ import annotations

import urllib.request
from pathlib import Path

import numpy as np
import psutil
import pytest

from sns_pin import Controller
from sns_pin.cli import REVERSALS, main
from sns_pin.simulation import Trajectory, simulate
from sns_pin.solver import sns
from sns_pin.viewer import serve_trajectory

ROBOTS = Path(__file__).resolve().parent.parent / "robots"


def test_check_prints_the_resolved_configuration(capsys):
    assert main(["check", str(ROBOTS / "planar_6r.yaml")]) == 0
    out = capsys.readouterr().out
    assert "valid" in out and "rows       11 = 6 joint + 5 point" in out
    assert "cp6.y" in out and "[-1.1, 1]" in out and "[-0.8, 0.8]" in out
    assert ("SNS kernel in C" in out) == sns.C_KERNEL and ("numpy reference" in out) != sns.C_KERNEL


def test_check_reports_a_broken_file_and_exits_2(tmp_path, capsys):
    broken = tmp_path / "broken.yaml"
    text = (ROBOTS / "planar_6r.yaml").read_text().replace("urdf: planar_6r.urdf", f"urdf: {ROBOTS / 'planar_6r.urdf'}")
    broken.write_text(text.replace("frame: joint4", "frame: joint44"))
    assert main(["check", str(broken)]) == 2
    err = capsys.readouterr().err
    assert "control_points[2].frame" in err and "closest: joint4" in err


def test_simulate_writes_log_and_figures(tmp_path, capsys):
    config = tmp_path / "short.yaml"
    text = (ROBOTS / "planar_6r.yaml").read_text().replace("urdf: planar_6r.urdf", f"urdf: {ROBOTS / 'planar_6r.urdf'}")
    config.write_text(text.replace("duration: 3.0", "duration: 0.2").replace("hold: 0.5", "hold: 0.05"))
    assert main(["simulate", str(config), "--out", str(tmp_path / "out"), "--no-animation"]) == 0
    out = capsys.readouterr().out
    assert "ran 251 steps" in out and "largest bound violation" in out
    assert (tmp_path / "out" / "trajectory.npz").is_file()
    assert len(list((tmp_path / "out" / "figures").glob("fig*.png"))) == 4
    trajectory = Trajectory.load(tmp_path / "out" / "trajectory.npz")
    assert trajectory.config == str(config.resolve())
    # the limits' summary is the log's: each kind of row and limit, and the Cartesian rows' prediction error
    excess, (predicted, velocity) = trajectory.excess(), trajectory.prediction_errors()
    assert velocity is None  # the velocity level predicts positions only
    for rows, what in ((trajectory.joint_rows, "joint"), (trajectory.cartesian_rows, "Cartesian")):
        line = out.split(f"largest {what} violation: ")[1].splitlines()[0]
        shown = dict(item.split() for item in line.split(", "))
        assert shown.keys() == {"position", "velocity"}
        for kind, value in shown.items():
            assert float(value) == pytest.approx(max(excess[kind][rows].max(), 0.0), rel=0.01, abs=1e-300)
    error = float(out.split("Cartesian prediction error in one period: ")[1].split(" m")[0])
    assert error == pytest.approx(predicted[trajectory.cartesian_rows].max(), rel=0.01) and 0.0 < error < 1e-5
    assert predicted[trajectory.joint_rows].max() < 1e-12  # q+ = q + T dq: a joint's prediction is exact
    shown = dict(item.split() for item in out.split("steps by status: ")[1].splitlines()[0].split(", "))
    statuses, counts = np.unique(trajectory.status, return_counts=True)
    assert {k: int(v) for k, v in shown.items()} == dict(zip(statuses, counts, strict=True))


def test_simulate_warns_of_infeasible_steps_and_says_why_the_task_lagged(tmp_path, capsys):
    """cp6 starts 0.63 m above its bound and must come back at its 50 m/s: joints of 1 rad/s cannot."""
    config = tmp_path / "far.yaml"
    text = (ROBOTS / "planar_6r.yaml").read_text().replace("urdf: planar_6r.urdf", f"urdf: {ROBOTS / 'planar_6r.urdf'}")
    start = text[text.index("q0: [") : text.index("]", text.index("q0: [")) + 1]
    six = (
        "{name: cp6, frame: joint6, components: [y], position: {min: -1.1, max: 1.0}, velocity: {min: -0.8, max: 0.8}}"
    )
    text = text.replace(start, "q0: [1.2, -0.5236, -0.5236, 1.0472, -0.5236, -0.5236]").replace(
        six, six.replace("velocity: {min: -0.8, max: 0.8}", "velocity: {min: -50, max: 50}")
    )
    config.write_text(text.replace("duration: 3.0", "duration: 0.2").replace("hold: 0.5", "hold: 0.05"))
    assert main(["simulate", str(config), "--out", str(tmp_path / "out"), "--no-animation"]) == 0
    out = " ".join(capsys.readouterr().out.split())  # rich wraps long lines
    trajectory = Trajectory.load(tmp_path / "out" / "trajectory.npz")
    infeasible = np.count_nonzero(trajectory.status == "infeasible")
    assert infeasible > 0 and f"on {infeasible} steps the limits held no velocity at all (infeasible)" in out
    assert "did not let it through (it was infeasible on some steps)" in out
    # its reversals are those of the infeasible steps (said above): no singularity to damp, no advice to
    assert trajectory.reversals() > REVERSALS * trajectory.t[-1] and "joints reversed at speed" not in out
    assert trajectory.reversals(steps=trajectory.status != "infeasible") <= REVERSALS * trajectory.t[-1]


def test_simulate_warns_of_joints_reversing_at_speed_and_names_the_damping(tmp_path, capsys):
    """The Panda table's shipped run (velocity level, undamped) reverses its joints hundreds of times a second
    once its scale is near 0."""
    config = tmp_path / "panda.yaml"
    text = (ROBOTS / "panda.yaml").read_text()
    config.write_text(text)
    assert main(["simulate", str(config), "--out", str(tmp_path / "out"), "--no-animation"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    trajectory = Trajectory.load(tmp_path / "out" / "trajectory.npz")
    reversals = trajectory.reversals(steps=trajectory.status != "infeasible")
    assert reversals > REVERSALS * trajectory.t[-1] and f"joints reversed at speed {reversals} times" in out
    assert "singularity_damping (docs/guide.md) stops that" in out


def test_view_serves_the_animation_on_localhost():
    controller = Controller.from_yaml(ROBOTS / "planar_6r.yaml")
    spec = controller.config.simulation
    trajectory = simulate(controller, type(spec)(q0=spec.q0, hold=0.1), progress=False)
    server = serve_trajectory(controller, trajectory)
    try:
        assert server.web_url.startswith("http://127.0.0.1:")
        listening = psutil.Process(server.pid).net_connections(kind="inet")
        assert {c.laddr.ip for c in listening if c.status == psutil.CONN_LISTEN} == {"127.0.0.1"}
        with urllib.request.urlopen(server.web_url, timeout=10) as response:
            assert response.status == 200 and b"meshcat" in response.read().lower()
    finally:
        server.close()


def test_unknown_command_is_a_usage_error():
    with pytest.raises(SystemExit):
        main(["fly"])


def test_main_leaves_the_signal_handlers_as_it_found_them(tmp_path):
    """A program that calls main() keeps its Ctrl-C (an ignored SIGINT would also pass to its children)."""
    import signal

    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    assert main(["check", str(ROBOTS / "planar_6r.yaml")]) == 0
    assert main(["simulate", str(ROBOTS / "planar_6r.yaml"), "--out", str(tmp_path), "--no-animation"]) == 0
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
