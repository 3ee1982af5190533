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


def _far_start(tmp_path, name: str, cp6: tuple[str, str]):
    """The planar arm started with q1 = 1.2 rad, cp6 0.63 m above its bound (cp6's YAML edited by ``cp6``), over
    0.2 s."""
    text = (ROBOTS / name).read_text().replace("urdf: planar_6r.urdf", f"urdf: {ROBOTS / 'planar_6r.urdf'}")
    start = text[text.index("q0: [") : text.index("]", text.index("q0: [")) + 1]
    assert cp6[0] in text
    text = text.replace(start, "q0: [1.2, -0.5236, -0.5236, 1.0472, -0.5236, -0.5236]").replace(*cp6)
    config = tmp_path / name
    config.write_text(text.replace("duration: 3.0", "duration: 0.2").replace("hold: 0.5", "hold: 0.05"))
    return config


SIX = "{name: cp6, frame: joint6, components: [y], position: {min: -1.1, max: 1.0}, velocity: {min: -0.8, max: 0.8}}"


def test_simulate_paces_a_recovery_the_joints_cannot_give_and_says_why_the_task_lagged(tmp_path, capsys):
    """cp6 must come back at its 50 m/s, which joints of 1 rad/s cannot give: it comes back at the pace they
    allow, every other limit holds, and the summary says so."""
    config = _far_start(tmp_path, "planar_6r.yaml", (SIX, SIX.replace("{min: -0.8, max: 0.8}", "{min: -50, max: 50}")))
    assert main(["simulate", str(config), "--out", str(tmp_path / "out"), "--no-animation"]) == 0
    out = " ".join(capsys.readouterr().out.split())  # rich wraps long lines
    trajectory = Trajectory.load(tmp_path / "out" / "trajectory.npz")
    paced = trajectory.recovery < 1.0
    assert paced.any() and not np.any(trajectory.status == "infeasible")
    slowest = f"{trajectory.recovery.min():.1%}"
    assert (
        f"recovery paced on {np.count_nonzero(paced)} steps" in out and f"at least at {slowest} of their demand" in out
    )
    excess = trajectory.excess()["velocity"]
    assert excess[trajectory.joint_rows].max() <= 1e-9  # the joints' velocity limits hold throughout
    six = trajectory.row_names.index("cp6.y")
    beyond = trajectory.a[:, six] > trajectory.position_max[:, six]
    assert beyond[0] and np.all(np.diff(trajectory.a[beyond, six]) < 0.0)  # it moves back at every step
    demand = np.maximum((trajectory.position_max[:, six] - trajectory.a[:, six]) / trajectory.sampling_time, -50.0)
    np.testing.assert_allclose(trajectory.b_max[beyond, six], trajectory.recovery[beyond] * demand[beyond], rtol=1e-15)
    assert np.all(trajectory.a_dot[beyond, six] <= trajectory.b_max[beyond, six] * (1 - 1e-10))  # back at the pace
    assert "did not let it through (no scale kept its direction on" in out


def test_simulate_warns_of_infeasible_steps_at_the_acceleration_level(tmp_path, capsys):
    """At the acceleration level cp6, 0.63 m beyond, must brake and turn back at its 1000 m/s^2, which joints
    of 10 rad/s^2 cannot give: no acceleration meets every box on some steps, and the summary says so."""
    six = SIX.replace("velocity: {min: -0.8, max: 0.8}", "velocity: 0.8, acceleration: 10.0")
    config = _far_start(tmp_path, "planar_6r_acceleration.yaml", (six, six.replace("10.0", "1000.0")))
    assert main(["simulate", str(config), "--out", str(tmp_path / "out"), "--no-animation"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    trajectory = Trajectory.load(tmp_path / "out" / "trajectory.npz")
    infeasible = np.count_nonzero(trajectory.status == "infeasible")
    assert infeasible > 0 and f"on {infeasible} steps the limits held no velocity at all (infeasible)" in out
    assert "did not let it through (it was infeasible on some steps)" in out
    assert np.all(trajectory.recovery == 1.0) and "recovery paced" not in out  # the velocity level's policy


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
