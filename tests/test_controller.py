"""The controller in closed loop: every bound holds at every step, on the planar arm and the Panda."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from sns_pin import InputError, SNSStatus
from sns_pin.controller import Controller

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
Q0 = np.array([np.pi / 6, -np.pi / 6, -np.pi / 6, np.pi / 3, -np.pi / 6, -np.pi / 6])  # rad, the paper's


def run(controller: Controller, q, target, steps: int, gain: float = 50.0):
    """Track a fixed target with xdot = gain (target - x); yield (problem, result, next q)."""
    model, T = controller.model, controller.sampling_time
    rows = [("xyz".index(c)) for c in controller.task_components]
    for _ in range(steps):
        problem = controller.problem(q)
        xdot = gain * (target - problem.task_position[rows])
        result = controller.solve(problem, xdot)
        q = pin.integrate(model, q, result.dq * T)
        yield problem, result, q


def test_planar_arm_keeps_every_bound_while_pushed_out_of_its_box():
    controller = Controller.from_yaml(ROBOTS / "planar_6r.yaml")
    n, T = 6, controller.sampling_time
    limits = controller.limits
    worst_prediction = 0.0
    saturated = set()
    scaled = 0
    for problem, result, q_next in run(controller, Q0, np.array([1.2, -1.6]), steps=1500):
        a_dot = problem.A @ result.dq
        assert np.all(a_dot >= problem.b_min - 1e-9) and np.all(a_dot <= problem.b_max + 1e-9)
        assert np.all(np.abs(result.dq) <= 1.0 + 1e-9)  # rad/s
        assert np.all(np.abs(a_dot[n:]) <= 0.8 + 1e-9)  # m/s, control-point y velocities
        assert np.all(np.abs(q_next) <= np.pi / 2 + 1e-9)  # joint rows are linear: exact
        following = controller.problem(q_next).row_position[n:]
        predicted = problem.row_position[n:] + T * a_dot[n:]
        worst_prediction = max(worst_prediction, float(np.abs(following - predicted).max()))
        assert np.all(following >= limits.position_min[n:] - 1e-5)
        assert np.all(following <= limits.position_max[n:] + 1e-5)
        saturated.update(controller.row_names[k] for k in result.active)
        scaled += result.status is SNSStatus.SCALED
    assert any(name.startswith("cp") for name in saturated) and any(name.startswith("joint") for name in saturated)
    assert scaled > 0
    assert worst_prediction < 1e-5  # m: first-order prediction error of the Cartesian rows


def test_panda_elbow_and_wrist_stay_above_the_table():
    controller = Controller.from_yaml(ROBOTS / "panda.yaml")
    z_rows = [controller.row_names.index(name) for name in ("elbow.z", "wrist.z")]
    table = controller.limits.position_min[z_rows]
    active = set()
    lowest = np.inf
    # Drive the TCP to 5 cm above the floor, far below what the elbow and wrist allow.
    for _, result, q_next in run(controller, controller.robot.q_reference, np.array([0.55, 0.2, 0.05]), 1500):
        assert result.max_violation <= 1e-9 and result.status is not SNSStatus.INFEASIBLE
        following = controller.problem(q_next).row_position[z_rows]
        lowest = min(lowest, float((following - table).min()))
        assert np.all(following >= table - 1e-5)
        active.update(k for k in result.active if k in z_rows)
    assert active, "the table bound never became active: the test drives nothing"
    assert lowest < 0.01


def test_rows_and_names_line_up():
    controller = Controller.from_yaml(ROBOTS / "panda.yaml")
    problem = controller.problem(controller.robot.q_reference)
    assert problem.A.shape == (len(controller.row_names), controller.model.nv)
    assert len(controller.velocity_names) == controller.model.nv
    assert problem.J.shape == (3, 7)
    with pytest.raises(ValueError):
        problem.A[0, 0] = 1.0  # read-only


def test_bad_configuration_or_task_velocity_raise_named_errors():
    controller = Controller.from_yaml(ROBOTS / "planar_6r.yaml")
    with pytest.raises(InputError, match=r"^q: expected shape \(6,\)"):
        controller.step(np.zeros(5), [0.0, 0.0])
    with pytest.raises(InputError, match=r"^q: holds NaN"):
        controller.step(np.full(6, np.nan), [0.0, 0.0])
    with pytest.raises(InputError, match=r"^xdot: expected shape \(2,\)"):
        controller.step(Q0, [0.0, 0.0, 0.0])
