"""Bounds a program changes between steps: by row, control point or kind; switched off and on; turned planes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from sns_pin import Controller, InputError, RowNotFound
from sns_pin.simulation import simulate
from sns_pin.viewer import export_html

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
TOL = 1e-9


@pytest.fixture
def wall():
    return Controller.from_yaml(ROBOTS / "panda_wall.yaml")


def test_a_wall_moved_mid_run_holds_from_the_next_step_and_the_point_moves_back(wall, tmp_path):
    """At 0.8 s the wall moves 5 cm towards the robot: the wrist, then beyond it, comes back and never goes further."""
    row = wall.row_names.index("wrist.wall")

    def move_the_wall(k, q):
        if k == 800:
            wall.set_bounds("wrist.wall", position_max=0.65)

    trajectory = simulate(wall, progress=False, on_step=move_the_wall)
    bound = trajectory.position_max[:, row]
    assert np.all(bound[:801] == 0.70) and np.all(bound[801:] == 0.65)  # the log: the bound in force at each step
    n_p, speed = trajectory.a[:, row], trajectory.a_dot[:, row]
    assert n_p[801] > 0.65 + 0.04  # the wrist was at the old wall
    outside = n_p > 0.65 - 0.002
    assert np.all(speed[801:][outside[801:]] <= TOL)  # recovery: back towards the box, never further out
    assert n_p[-1] <= 0.65 - 0.002 + 1e-6
    assert np.all(trajectory.a_dot >= trajectory.b_min - TOL) and np.all(trajectory.a_dot <= trajectory.b_max + TOL)
    assert export_html(wall, trajectory, tmp_path / "moved.html").stat().st_size > 0  # the plate follows the bound


def test_rows_switched_off_have_no_bound_and_get_their_limits_back(wall):
    configured = wall.limits
    wall.switch("elbow", False)
    rows = [wall.row_names.index("elbow.wall")]
    assert not wall.switched_on[rows].any()
    off = wall.problem(wall.robot.q_reference)
    assert np.all(off.b_max[rows] == np.inf) and np.all(off.b_min[rows] == -np.inf)
    wall.switch("elbow", True)
    on = wall.problem(wall.robot.q_reference)
    assert np.all(np.isfinite(on.b_max[rows])) and wall.limits.position_max[rows[0]] == configured.position_max[rows[0]]


def test_bounds_are_set_by_kind_and_checked_before_anything_changes(wall):
    wall.set_bounds("joint", velocity_min=-0.5, velocity_max=0.5)
    joints = [r for r, kind in enumerate(wall.rows.kinds) if kind == "joint"]
    assert np.all(wall.limits.velocity_max[joints] == 0.5)
    result = wall.step(wall.robot.q_reference, np.array([0.5, 0.5, 0.0]))
    assert result.scale < 1.0 and np.all(np.abs(result.dq) <= 0.5 + TOL)
    before = wall.limits
    for limits, message in (
        ({"velocity_min": 0.1}, "excludes 0"),
        ({"position_max": -3.0, "position_min": -2.0}, "is empty"),
        ({"margin": 10.0}, "is empty"),
        ({"speed": 1.0}, "is not a limit"),
        ({"velocity_max": float("nan")}, "is NaN"),
    ):
        with pytest.raises(InputError, match=message):
            wall.set_bounds("panda_joint1", **limits)
    assert all(np.array_equal(getattr(wall.limits, f), getattr(before, f)) for f in ("position_min", "velocity_max"))
    with pytest.raises(RowNotFound, match=r"^no row named 'wrist.wal'.*closest: wrist.wall"):  # no file: a call
        wall.set_bounds("wrist.wal", position_max=0.6)


def test_a_half_space_turned_to_a_new_normal_reads_the_new_plane(wall):
    model, data = wall.model, wall.model.createData()
    wall.set_normal("wrist.wall", [0.0, 0.0, 2.0])  # a ceiling at z = 0.70 m
    row = wall.row_names.index("wrist.wall")
    np.testing.assert_array_equal(wall.rows.directions[row], [0.0, 0.0, 1.0])
    pin.seed(1)
    q = pin.randomConfiguration(model)
    problem = wall.problem(q)
    pin.framesForwardKinematics(model, data, q)
    frame = wall.control_points[0].frame_id
    assert problem.row_position[row] == data.oMf[frame].translation[2]
    pin.computeJointJacobians(model, data, q)
    np.testing.assert_array_equal(problem.A[row], pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[2])
    elbow = wall.row_names.index("elbow.wall")
    np.testing.assert_allclose(wall.rows.directions[elbow], np.array([1.0, 0.0, 1.0]) / math.sqrt(2))
    with pytest.raises(TypeError, match="fixed direction"):
        wall.set_normal("panda_joint1", [1.0, 0.0, 0.0])
    with pytest.raises(InputError, match="non-zero"):
        wall.set_normal("wrist.wall", [0.0, 0.0, 0.0])
