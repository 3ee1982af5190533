"""Orientation as a task, end to end: YAML targets, the log map error, the log, Fig. 2 and robots/ur5_pose.yaml."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from sns_pin import ConfigError, Controller, load_config
from sns_pin.config.schema import SimulationSpec
from sns_pin.simulation import TaskPath, simulate
from sns_pin.simulation.figures import figure_error_scale

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
TOL = 1e-9


@pytest.fixture(scope="module")
def ur5():
    controller = Controller.from_yaml(ROBOTS / "ur5_pose.yaml")
    return controller, simulate(controller, progress=False)


def test_the_pose_converges_below_a_millimetre_and_a_tenth_of_a_degree(ur5):
    controller, trajectory = ur5
    assert trajectory.angular_components == ("wx", "wy", "wz") and trajectory.orientation_error.shape == (4001, 3)
    position = np.linalg.norm(trajectory.x_des - trajectory.x, axis=1)
    angle = np.degrees(np.linalg.norm(trajectory.orientation_error, axis=1))
    converged = trajectory.t >= trajectory.t[-1] - 0.5
    assert position[converged].max() < 1e-3 and angle[converged].max() < 0.1
    # The last target is the YAML's quaternion, reached: log3(R_d R^T) is the error that closed.
    x, y, z, w = 0.7071068, -0.7071068, 0.0, 0.0
    target = pin.Quaternion(w, x, y, z).normalized().matrix()
    np.testing.assert_allclose(trajectory.rotation_des[-1], target, atol=1e-12)
    model, data = controller.model, controller.model.createData()
    pin.framesForwardKinematics(model, data, trajectory.q[-1])
    reached = data.oMf[model.getFrameId("tool0")].rotation
    assert np.degrees(np.linalg.norm(pin.log3(target @ reached.T))) < 0.1


def test_the_elbow_holds_the_table_and_the_task_is_scaled_meanwhile(ur5):
    _, trajectory = ur5
    row = trajectory.row_names.index("elbow.z")
    assert np.all(trajectory.a_dot >= trajectory.b_min - TOL) and np.all(trajectory.a_dot <= trajectory.b_max + TOL)
    worst = trajectory.prediction_errors()[0][row]  # |a+ - (a + T a_dot)|
    assert worst < 1e-5 and trajectory.a[:, row].min() >= 0.47 - worst
    held = trajectory.limiting[:, row] | trajectory.active[:, row]
    assert held.sum() > 100 and np.all(trajectory.scale[held] < 1.0)
    angle = np.degrees(np.linalg.norm(trajectory.orientation_error, axis=1))
    assert angle[held].max() > 1.0  # the table holds the tool back, in orientation too, then it closes


def test_the_orientation_path_turns_at_a_constant_world_rate():
    spec = SimulationSpec(
        waypoints=load_config(ROBOTS / "ur5_pose.yaml").simulation.waypoints[:2],
        durations=(2.0,),
        orientations=(None, (0.0, 0.0, math.sin(0.5), math.cos(0.5))),  # 1 rad about z
    )
    start = pin.rpy.rpyToMatrix(0.3, -0.2, 0.1)
    path = TaskPath.from_spec(spec, np.zeros(3), start)
    R0, omega0 = path.sample_rotation(0.0)
    R1, omega1 = path.sample_rotation(1.0)
    R2, omega2 = path.sample_rotation(2.0)
    np.testing.assert_allclose(R0, start, atol=1e-15)
    np.testing.assert_allclose(R2, pin.exp3(np.array([0.0, 0.0, 1.0])), atol=1e-12)
    np.testing.assert_allclose(omega0, omega1, atol=1e-15)
    np.testing.assert_allclose(R1, pin.exp3(omega0 * 1.0) @ start, atol=1e-12)
    np.testing.assert_array_equal(omega2, np.zeros(3))  # held at the end
    # Halfway is the geodesic midpoint: the same angle from both ends.
    assert np.linalg.norm(pin.log3(R1 @ R0.T)) == pytest.approx(np.linalg.norm(pin.log3(R2 @ R1.T)), rel=1e-12)


def test_fig_2_has_an_orientation_panel(ur5):
    _, trajectory = ur5
    figure = figure_error_scale(trajectory)
    assert [ax.get_ylabel() for ax in figure.axes[:3]] == [
        "position error [mm]",
        "orientation error [deg]",
        "scale s [-]",
    ]


@pytest.mark.parametrize(
    ("orientations", "message"),
    [
        ("[start]", "got 1 orientations for 3 waypoints"),
        ("[start, {rpy: [0, 0, 1]}, {quaternion: [0, 0, 0, 0]}]", "a zero quaternion"),
        ("[start, {rpy: [0, 0, 1], quaternion: [0, 0, 0, 1]}, start]", "one form per orientation"),
        ("[start, up, start]", "expected 'start'"),
    ],
)
def test_bad_orientations_are_config_errors(tmp_path, orientations, message):
    text = (ROBOTS / "ur5_pose.yaml").read_text()
    start = text.index("    orientations:")
    end = text.index("    duration:")
    path = tmp_path / "ur5.yaml"
    path.write_text(text[:start] + f"    orientations: {orientations}\n" + text[end:])
    with pytest.raises(ConfigError, match=message) as caught:
        load_config(path)
    assert "simulation.path.orientations" in caught.value.key_path


def test_orientations_need_an_angular_task(tmp_path):
    text = (ROBOTS / "ur5_pose.yaml").read_text().replace("[x, y, z, wx, wy, wz]", "[x, y, z]")
    path = tmp_path / "ur5.yaml"
    path.write_text(text.replace("gain: 20", "gain: 20"))
    with pytest.raises(ConfigError, match="orientations need an angular task"):
        load_config(path)
