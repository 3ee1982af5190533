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
from scipy.optimize import linprog

from sns_pin import Controller, SNSOptions, SNSStatus, solve
from sns_pin.constraints.bounds import velocity_bounds
from sns_pin.solver.recovery import paced
from tests.conftest import FULL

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


# Paced recovery: rows beyond their limits asking for more than the joints give move back at the largest common
# fraction alpha of their demand for which every box meets (sns_pin.solver.recovery), against an LP.

PACE_SEEDS = range(1000 if FULL else 100)


def _pace_problem(seed: int):
    """Velocity boxes about 0, one to three rows (odd seeds: up to half) recovering with the box of
    :func:`velocity_bounds` beyond a limit: ``[V_min, d]``, ``V_min <= d < 0`` (mirrored below), the demand
    ``d`` up to the row's velocity limit. Even seeds: joint rows (identity) and random Cartesian rows; odd
    seeds: no joint rows, and rows of few directions (``A`` of rank below ``n``)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 9))
    if seed % 2 == 0:
        A = np.vstack([np.eye(n), rng.normal(size=(int(rng.integers(1, 2 * n)), n))])
    else:
        directions = rng.normal(size=(int(rng.integers(1, n)), n))
        A = rng.normal(size=(int(rng.integers(n, 3 * n)), directions.shape[0])) @ directions
    c = A.shape[0]
    limit = rng.uniform(0.2, 2.0, c)
    b_min, b_max = -limit, limit.copy()
    most = min(3, c) if seed % 2 == 0 else max(c // 2, 1)
    rows = rng.choice(c, size=int(rng.integers(1, most + 1)), replace=False)
    for h in rows:
        demand = rng.uniform(0.01, 1.0) * limit[h]
        if rng.random() < 0.5:
            b_max[h] = -demand
        else:
            b_min[h] = demand
    return A, b_min, b_max, np.sort(rows)


def _lp_pace(A, b_min, b_max, rows) -> float:
    """max alpha in [0, 1]: every box holds, the recovering rows' demands scaled by alpha (HiGHS)."""
    c, n = A.shape
    lifted = np.hstack([A, np.zeros((c, 1))])
    upper, lower = b_max.copy(), b_min.copy()
    extra, extra_upper = [], []
    for h in rows:
        if b_max[h] < 0.0:  # A dq <= alpha b_max, A dq >= b_min
            upper[h] = np.inf
            extra.append(np.r_[A[h], -b_max[h]])
        else:  # A dq >= alpha b_min, A dq <= b_max
            lower[h] = -np.inf
            extra.append(np.r_[-A[h], b_min[h]])
        extra_upper.append(0.0)
    A_ub = np.vstack([lifted, -lifted, *extra])
    b_ub = np.concatenate([upper, -lower, extra_upper])
    keep = np.isfinite(b_ub)
    cost = np.r_[np.zeros(n), -1.0]
    answer = linprog(cost, A_ub=A_ub[keep], b_ub=b_ub[keep], bounds=[(None, None)] * n + [(0.0, 1.0)], method="highs")
    assert answer.status == 0, answer.message
    return -answer.fun


def test_the_pace_is_the_largest_common_fraction_and_its_boxes_hold_a_velocity():
    rng = np.random.default_rng(0)
    paced_count = 0
    for seed in PACE_SEEDS:
        A, b_min, b_max, rows = _pace_problem(seed)
        pace = paced(A, b_min, b_max)
        best = _lp_pace(A, b_min, b_max, rows)
        assert pace.rows == tuple(rows.tolist())
        assert 0.0 <= pace.alpha <= 1.0
        assert pace.alpha <= best + 1e-9, (seed, pace.alpha, best)
        assert pace.alpha >= best - 2e-8, (seed, pace.alpha, best)  # PACE_ROOM (1e-8) and the LP's rounding
        if pace.alpha < 1.0:  # the solver had said INFEASIBLE in the boxes: step()'s path, the same pace
            again = paced(A, b_min, b_max, apart=True)
            assert again.alpha == pace.alpha and again.rows == pace.rows
            np.testing.assert_array_equal(again.b_min, pace.b_min)
            np.testing.assert_array_equal(again.b_max, pace.b_max)
        others = np.setdiff1d(np.arange(A.shape[0]), rows)
        np.testing.assert_array_equal(pace.b_min[others], b_min[others])
        np.testing.assert_array_equal(pace.b_max[others], b_max[others])
        above = b_max[rows] < 0.0
        np.testing.assert_array_equal(pace.b_max[rows[above]], pace.alpha * b_max[rows[above]])
        np.testing.assert_array_equal(pace.b_min[rows[~above]], pace.alpha * b_min[rows[~above]])
        if pace.alpha < 1.0:
            paced_count += 1
        else:
            assert best >= 1.0 - 1e-9  # the boxes met as they were: nothing paced
        # the paced boxes hold a velocity: the solver keeps every one of them, for any task
        J = rng.normal(size=(int(rng.integers(1, A.shape[1] + 1)), A.shape[1]))
        result = solve(J, rng.normal(size=J.shape[0]), A, pace.b_min, pace.b_max)
        assert result.feasible, (seed, result.status, result.max_violation)
        tol = SNSOptions().bound_tol * np.maximum(np.abs(pace.b_min), np.abs(pace.b_max))
        a_dot = A @ result.dq
        assert np.all(a_dot <= pace.b_max + tol) and np.all(a_dot >= pace.b_min - tol), seed
    assert paced_count >= len(PACE_SEEDS) // 5  # the family asks for more than the boxes give, often


def test_rows_of_few_directions_get_the_largest_pace():
    """``benchmarks/promise_audit.py``'s seed 1713: ``A`` of rank 2 in 3 coordinates, 6 of 8 rows recovering.
    The lifted problem's optimal solve stepped along a face of rounding and answered INFEASIBLE, read as
    ``alpha = 0``, where the boxes meet up to 0.0238 (``tests/data/noisy_faces.json``: its lifted problem)."""
    A = np.array(
        [
            [0.17765056591989484, -0.1002023048137717, 0.38964224640975853],
            [-0.016939198176755075, -0.037165234326999294, 0.03460913683432862],
            [0.9750969959218602, 0.4560589632202224, 0.5933744668754464],
            [1.9108775093728054, 1.126372695411401, 0.8054804616109731],
            [2.932005926078584, 1.7019157917265402, 1.276406257000969],
            [-3.5592698451942963, -2.0839731437095943, -1.5218974479858973],
            [-1.435690521535554, -0.9356091319696416, -0.4679551601905286],
            [-0.47441186966462207, -0.26997077256520896, -0.2148334421005506],
        ]
    )
    b_min = np.array(
        [
            -0.03363016561762007,
            -0.0007737804953011737,
            -0.004689473794105425,
            0.03252340737344947,
            -0.003293155950903787,
            -0.15342065253407855,
            -0.5436709784336798,
            -0.000712290283013186,
        ]
    )
    b_max = np.array(
        [
            -0.00479222848782577,
            -0.0005310193850720281,
            -0.0006201131090092273,
            0.05256842953529847,
            0.006861963252176823,
            -0.10116392380960393,
            -0.22622912066358017,
            0.00033406778793867244,
        ]
    )
    pace = paced(A, b_min, b_max)
    best = _lp_pace(A, b_min, b_max, np.array(pace.rows))
    assert len(pace.rows) == 6 and 0.02 < best < 0.03
    assert best - 2e-8 <= pace.alpha <= best + 1e-9


def test_boxes_that_meet_are_not_paced_and_an_empty_box_is_refused():
    A = np.vstack([np.eye(2), [[1.0, 1.0]]])
    b_min, b_max = np.array([-1.0, -1.0, -4.0]), np.array([1.0, 1.0, -0.5])  # row 2 moves back at 0.5: 2 give it
    pace = paced(A, b_min, b_max)
    assert pace.alpha == 1.0 and pace.rows == (2,)
    np.testing.assert_array_equal(pace.b_max, b_max)
    pace = paced(A, b_min, np.array([1.0, 1.0, -3.0]))  # 3 is more than the joints' 2: two thirds of it
    assert 2.0 / 3.0 - 2e-8 <= pace.alpha < 2.0 / 3.0  # PACE_ROOM below
    assert paced(A, -np.ones(3), np.ones(3)).rows == ()
    with pytest.raises(ValueError, match=r"rows \[2\] have b_min > b_max"):
        paced(A, np.array([-1.0, -1.0, 1.0]), np.array([1.0, 1.0, 0.5]))


def test_the_controller_paces_a_row_that_the_joints_cannot_bring_back_at_its_demand():
    """The guide's wall: it turns, the wrist is 15 mm beyond it and must come back at its 1 m/s, which the
    joints at 1 rad/s cannot give. Every joint keeps its velocity limit, and the wrist moves back at the pace."""
    controller = Controller.from_yaml(ROBOTS / "panda_wall.yaml")
    controller.set_bounds("wrist.wall", position_max=0.65)
    controller.set_bounds("joint", velocity_min=-1.0, velocity_max=1.0)
    controller.switch("elbow", False)
    controller.set_normal("wrist.wall", [1.0, 0.0, 2.0])
    q, xdot = controller.robot.q_reference, np.array([0.5, 0.0, 0.0])
    problem = controller.problem(q)
    wall = controller.row_names.index("wrist.wall")
    limits = controller.limits
    b_min, b_max = velocity_bounds(
        problem.row_position, limits.position_min, limits.position_max, limits.velocity_min, limits.velocity_max,
        controller.sampling_time, limits.acceleration_min, limits.acceleration_max, limits.margin,
    )  # fmt: skip
    assert b_max[wall] == -1.0  # its demand: back at its whole velocity limit
    assert solve(problem.J, xdot, problem.A, b_min, b_max).status is SNSStatus.INFEASIBLE  # unpaced, no velocity
    best = _lp_pace(problem.A, b_min, b_max, np.array([wall]))
    assert 0.5 < best < 0.9 and problem.recovery == pytest.approx(best, abs=2e-8)
    result = controller.solve(problem, xdot)
    stepped = controller.step(q, xdot)
    np.testing.assert_array_equal(stepped.dq, result.dq)
    assert result.feasible and result.max_violation == 0.0
    assert np.abs(result.dq).max() <= 1.0 * (1 + SNSOptions().bound_tol)  # the joints' limits hold
    assert problem.A[wall] @ result.dq <= -problem.recovery * (1 - 1e-9)  # back at the pace, at least


@pytest.mark.parametrize("name", ["panda_wall.yaml", "panda_stack.yaml"])
@pytest.mark.parametrize("warm", [False, True])
def test_random_starts_outside_are_paced_alike_by_step_and_by_problem(name, warm):
    """Random configurations put control points far beyond their boxes: wherever the recovery is paced,
    ``step`` (which paces only an infeasible answer) and ``solve(problem(q))`` (which paces first) give the same
    velocity, inside every paced box, the joints' velocity limits kept: a single level and a stack."""
    controller = Controller.from_yaml(ROBOTS / name)
    controller.warm_start = warm
    twin = Controller.from_yaml(ROBOTS / name)
    twin.warm_start = warm
    rng = np.random.default_rng(7)
    model, limits, paced_steps = controller.model, controller.limits, 0
    joints = np.flatnonzero(~np.array(controller.rows.cartesian))
    for _ in range(200):
        q = rng.uniform(-2.5, 2.5, model.nq)  # rad: joints and points beyond their limits
        xdot = rng.uniform(-0.3, 0.3, sum(controller.task_sizes))
        problem = controller.problem(q)
        solved, stepped = controller.solve(problem, xdot), twin.step(q, xdot)
        np.testing.assert_array_equal(stepped.dq, solved.dq)
        assert solved.feasible
        a_dot = problem.A @ solved.dq
        tol = SNSOptions().bound_tol * np.maximum(np.abs(problem.b_min), np.abs(problem.b_max)) + 1e-14
        assert np.all(a_dot <= problem.b_max + tol) and np.all(a_dot >= problem.b_min - tol)
        speed = np.maximum(-limits.velocity_min, limits.velocity_max)[joints]
        assert np.all(np.abs(a_dot[joints]) <= speed * (1 + SNSOptions().bound_tol))
        paced_steps += problem.recovery < 1.0
    assert paced_steps >= 3
