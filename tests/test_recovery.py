"""Recovery that pulls back (issue 18): a row beyond its position limit must move back, so that the
first-order prediction error of one step is undone at the next instead of held and summed.

The scenario of the issue: the paper's arm with links of 1 m, joints at +-0.4 rad/s, control points
held above y = -1.1 m, the tip on a quintic path over 8 s, then held to 10 s. The path goes to (1, -2),
below the points' limit, so that a point rides its limit for seconds while its curvature pushes it out
every step. With the old policy (a row beyond its limit may stand still) the point went 2.9e-5 m
beyond; now every step's overshoot is the last step's prediction error, which is undone at the next.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from sns_pin import Controller, SNSOptions

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
CONFIG = """
robot: {urdf: unit_6r.urdf}
sampling_time: 0.001
task: {frame: tip, components: [x, y]}
joint_limits:
  all:
    position: {min: -1.5707963267948966, max: 1.5707963267948966}
    velocity: {min: -0.4, max: 0.4}
control_points:
"""
POINT = (
    "  - {{name: cp{k}, frame: joint{k}, components: [y], position: {{min: -1.1, max: 10.0}}, "
    "velocity: {{min: -2.0, max: 2.0}}}}\n"
)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("unit_arm")
    urdf = (ROBOTS / "planar_6r.urdf").read_text()
    urdf = urdf.replace('xyz="0.5 0 0"', 'xyz="1.0 0 0"').replace('xyz="0.25 0 0"', 'xyz="0.5 0 0"')
    (folder / "unit_6r.urdf").write_text(urdf.replace('size="0.5 ', 'size="1.0 '))
    (folder / "unit.yaml").write_text(CONFIG + "".join(POINT.format(k=k) for k in range(2, 7)))
    controller = Controller.from_yaml(folder / "unit.yaml")
    model, T = controller.model, controller.sampling_time
    q = np.array([np.pi / 6, -np.pi / 6, -np.pi / 6, np.pi / 3, -np.pi / 6, -np.pi / 6])
    start = controller.problem(q).task_position[:2]
    end, duration, gain = np.array([1.0, -2.0]), 8.0, 50.0
    rows = np.flatnonzero(np.array(controller.rows.cartesian))
    limits = controller.limits
    positions, rates, tolerances = [], [], []
    for k in range(10_000):
        tau = min(k * T / duration, 1.0)
        shape = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        speed = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration if tau < 1.0 else 0.0
        target, target_speed = start + shape * (end - start), speed * (end - start)
        problem = controller.problem(q)
        result = controller.solve(problem, target_speed + gain * (target - problem.task_position[:2]))
        positions.append(problem.row_position[rows])
        rates.append(problem.A[rows] @ result.dq)
        box = np.maximum(np.abs(problem.b_min[rows]), np.abs(problem.b_max[rows]))
        tolerances.append(2 * SNSOptions().bound_tol * box)  # the solver's own, with its rounding
        q = pin.integrate(model, q, result.dq * T)
    return np.array(positions), np.array(rates), limits.position_min[rows], T, np.array(tolerances)


def test_the_scenario_drives_control_points_onto_their_limit(run):
    positions, _, lower, _, _ = run
    assert np.min(positions - lower) < 1e-6  # some point reaches y = -1.1 m


def test_every_overshoot_is_within_the_prediction_error_of_the_step_before(run):
    positions, rates, lower, T, tolerances = run
    predicted = positions[:-1] + T * rates[:-1]
    prediction_error = np.abs(positions[1:] - predicted)  # second order: the row's own curvature
    beyond = np.maximum(lower - positions[1:], 0.0)
    allowed = prediction_error + T * tolerances[:-1] + 1e-15  # the velocity box holds to its tolerance
    assert np.all(beyond <= allowed), np.max(beyond - allowed)
    assert beyond.max() <= prediction_error.max() * (1 + 1e-6), (beyond.max(), prediction_error.max())


def test_a_point_rides_its_limit_without_drifting_out(run):
    positions, _, lower, _, _ = run
    riding = np.max(np.sum(positions < lower, axis=0))
    assert riding > 500  # the scenario keeps a point at its limit for over half a second
    assert np.max(lower - positions) < 1e-6  # and its overshoot never adds up
