"""Half-spaces n . p: the YAML, the rows they give, and the Panda kept behind a tilted wall in closed loop."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from sns_pin import ConfigError, Controller, load_config
from sns_pin.simulation import simulate

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
TOL = 1e-9


@pytest.fixture(scope="module")
def wall():
    controller = Controller.from_yaml(ROBOTS / "panda_wall.yaml")
    return controller, simulate(controller, progress=False)


def wall_rows(trajectory):
    return [r for r in trajectory.cartesian_rows if trajectory.row_kinds[r] == "half_space"]


def test_the_wall_rows_are_the_normalised_planes(wall):
    controller, trajectory = wall
    rows = wall_rows(trajectory)
    assert [trajectory.row_names[r] for r in rows] == ["wrist.wall", "elbow.wall"]
    for r in rows:
        np.testing.assert_allclose(
            trajectory.row_directions[:, r], np.tile([1.0, 0.0, 1.0], (len(trajectory), 1)) / math.sqrt(2)
        )
        assert np.all(trajectory.position_max[:, r] == 0.70) and np.all(trajectory.position_min[:, r] == -np.inf)
    # The TCP path asks to go through the wall: its far point is beyond the plane.
    n = np.array([1.0, 0.0, 1.0]) / math.sqrt(2)
    assert (trajectory.x_des @ n).max() > 0.75


def test_every_wall_row_holds_at_every_step_up_to_the_first_order_prediction(wall):
    _, trajectory = wall
    rows = wall_rows(trajectory)
    assert np.all(trajectory.a_dot >= trajectory.b_min - TOL) and np.all(trajectory.a_dot <= trajectory.b_max + TOL)
    prediction_error = trajectory.prediction_errors()[0][rows].max()  # |a+ - (a + T a_dot)|
    print(f"largest first-order prediction error of n . p: {prediction_error:.2e} m")
    assert prediction_error < 1e-5
    assert np.all(trajectory.a[:, rows] <= trajectory.position_max[:, rows] + prediction_error)
    # The wrist reaches the wall (less its 2 mm margin) and is held there.
    assert trajectory.a[:, rows[0]].max() == pytest.approx(0.698, abs=1e-4)
    assert trajectory.active[:, rows].any()


def test_the_task_is_scaled_at_the_wall_and_the_error_closes_once_the_path_leaves_it(wall):
    _, trajectory = wall
    rows = wall_rows(trajectory)
    error = np.linalg.norm(trajectory.x_des - trajectory.x, axis=1)
    at_wall = trajectory.active[:, rows].any(axis=1)
    released = trajectory.t[at_wall].max()
    assert np.any(trajectory.scale[at_wall] < 1.0) and error[at_wall].max() > 5e-3  # m: the wall holds the TCP back
    after = (trajectory.t > released + 0.25) & (trajectory.t < released + 1.0)
    assert after.any() and error[after].max() < 1e-3  # m: tracking again
    assert error[-1] < 1e-6


def test_the_c_assembly_and_the_blocks_numpy_rows_agree_bit_for_bit(wall):
    controller, _ = wall
    model, data, plan = controller.model, controller.model.createData(), controller._plan
    for seed in range(20):
        pin.seed(seed)
        q = pin.randomConfiguration(model)
        pin.computeJointJacobians(model, data, q)
        jacobians = [pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED) for f in plan.jacobian_frames]
        translations = [pin.updateFramePlacement(model, data, f).translation for f in plan.position_frames]
        fast = plan.assemble(jacobians, translations, q, controller.sampling_time, controller._limits)
        slow = plan.assemble_numpy(jacobians, translations, q, controller.sampling_time, controller._limits)
        for a, b in zip(fast, slow, strict=True):
            np.testing.assert_array_equal(a, b)
        # The wall rows are n . p and n^T J_lin of the frame.
        wrist = controller.control_points[0].frame_id
        n = np.array([1.0, 0.0, 1.0]) / math.sqrt(2)
        r = controller.row_names.index("wrist.wall")
        np.testing.assert_allclose(fast[2][r], n @ data.oMf[wrist].translation, rtol=0, atol=1e-15)
        J = pin.getFrameJacobian(model, data, wrist, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(fast[1][r], n @ J[:3], rtol=0, atol=1e-14)


def test_an_axis_half_space_is_the_box_row_of_that_axis_to_the_bit():
    config = load_config(ROBOTS / "panda.yaml")
    elbow = config.control_points[0]
    from sns_pin.config.schema import HalfSpaceSpec

    plane = HalfSpaceSpec(
        "floor", (0.0, 0.0, 1.0), 0.25, 1.2, dataclasses.replace(elbow.velocity, min=(-1.0,), max=(1.0,))
    )
    controller = Controller(
        dataclasses.replace(config, control_points=(dataclasses.replace(elbow, half_spaces=(plane,)),))
    )
    problem = controller.problem(controller.robot.q_reference)
    box, half = controller.row_names.index("elbow.z"), controller.row_names.index("elbow.floor")
    np.testing.assert_array_equal(problem.A[box], problem.A[half])
    assert problem.row_position[box] == problem.row_position[half]
    assert (problem.b_min[box], problem.b_max[box]) == (problem.b_min[half], problem.b_max[half])


YAML = f"""\
robot: {{urdf: {ROBOTS / "planar_6r.urdf"}}}
sampling_time: 0.001
task: {{frame: tip, components: [x, y]}}
control_points:
  - frame: link3
"""


@pytest.fixture
def parse(tmp_path):
    def parsed(text: str):
        path = tmp_path / "robot.yaml"
        path.write_text(text)
        return load_config(path)

    return parsed


def test_half_space_yaml_defaults_and_errors(parse):
    config = parse(YAML + "    half_spaces: [{normal: [0, 3, 4], min: -1.0}]\n    velocity: 0.5\n    margin: 0.01\n")
    (plane,) = config.control_points[0].half_spaces
    assert plane.normal == (0.0, 0.6, 0.8) and plane.min == -1.0 and plane.max == math.inf
    assert plane.name == "plane0" and plane.velocity.max == (0.5,) and plane.margin == 0.01
    assert config.control_points[0].components == ()
    own = parse(YAML + "    half_spaces: [{normal: [1, 0, 0], max: 1.0, velocity: 0.2, margin: 0.0}]\n")
    assert own.control_points[0].half_spaces[0].velocity.min == (-0.2,)
    for text, key_path, message in (
        ("    half_spaces: [{normal: [0, 0, 0], min: 0}]\n", "control_points[0].half_spaces[0].normal", "non-zero"),
        ("    half_spaces: [{normal: [0, 1, 0]}]\n", "control_points[0].half_spaces[0]", "needs a bound"),
        ("    half_spaces: [{normal: [0, 1], min: 0}]\n", "control_points[0].half_spaces[0].normal", "list of 3"),
        ("    half_spaces: [{normal: [0, 1, 0], min: 1, max: 0}]\n", "control_points[0].half_spaces[0]", "min > max"),
        (
            "    components: [x, y]\n    velocity: {min: [-1, -2], max: [1, 2]}\n"
            "    half_spaces: [{normal: [0, 1, 0], min: 0}]\n",
            "control_points[0].half_spaces[0]",
            "differs between its components",
        ),
        (
            "    position: {min: 0}\n    half_spaces: [{normal: [0, 1, 0], min: 0}]\n",
            "control_points[0].position",
            "'components' beside 'position'",
        ),
        ("    margin: 0.1\n", "control_points[0]", "needs 'components' or 'half_spaces'"),
    ):
        with pytest.raises(ConfigError, match=message) as caught:
            parse(YAML + text)
        assert caught.value.key_path == key_path, caught.value


def test_tasks_is_a_list_of_levels_and_the_controller_stacks_them(parse):
    boxed = YAML + "    components: [y]\n"
    one = parse(boxed.replace("task: {frame: tip, components: [x, y]}", "tasks: [{frame: tip, components: [x, y]}]"))
    shorthand = parse(boxed)
    assert one.tasks == shorthand.tasks and one.task.frame == "tip"
    with pytest.raises(ConfigError, match="exactly one of 'task' and 'tasks'"):
        parse(boxed + "tasks: [{frame: tip, components: [x]}]\n")
    two = parse(
        boxed.replace(
            "task: {frame: tip, components: [x, y]}",
            "tasks:\n  - {frame: tip, components: [x, y]}\n  - {frame: link3, components: [x]}",
        )
    )
    assert len(two.tasks) == 2
    stacked = Controller(two)
    assert stacked.stacked and stacked.task_sizes == (2, 1)
    assert [level.frame for level in stacked.problem(np.zeros(6)).tasks] == ["tip", "link3"]
    problem = Controller(one).problem(np.zeros(6))
    assert len(problem.tasks) == 1 and problem.tasks[0].components == ("x", "y")
    np.testing.assert_array_equal(problem.tasks[0].J, problem.J)
