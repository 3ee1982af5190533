"""The optimal mode, ``SNSOptions(optimal=True)``, against independent oracles (scipy HiGHS, quadprog).

On every family of ``tests/problems.py`` (1000 seeds each in CI, 60 otherwise), wherever the LP
``max s : J dq = s xdot, b_min <= A dq <= b_max, 0 <= s <= 1`` is feasible:

- the scale is the LP optimum (HiGHS at tight tolerances) to 1e-9 relative, 1e-9 absolute for the scales
  below HiGHS's own resolution;
- ``dq`` is quadprog's minimum-norm velocity at that scale, to 1e-7 relative (``qp_min_norm``);
- every bound holds and the direction is kept, as in the greedy mode;
- the certificate holds, and the test checks the multipliers' algebra itself.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sns_pin import Multipliers, SNSOptions, SNSStatus, certificate, solve
from sns_pin.solver import reference
from tests.conftest import FULL
from tests.problems import (
    FAMILIES,
    TEST_TOL,
    USER_FAMILIES,
    Problem,
    bound_tolerance,
    lp_scale,
    make_problem,
    qp_min_norm,
)

OPTIMAL = SNSOptions(optimal=True)
SEEDS = range(1000 if FULL else 60)


def _dual_bound(problem, multipliers) -> tuple[float, float]:
    """The scale's dual bound ``D`` and the multipliers' stationarity residual, computed here from scratch."""
    y, v, t, _, _ = multipliers.parts()
    stationarity = np.linalg.norm(problem.J.T @ y + problem.A.T @ v)
    assert -problem.xdot @ y >= 1.0 - t - 1e-9, "the s-component of the scale's dual"
    upper, lower = v > 0.0, v < 0.0
    assert np.all(np.isfinite(problem.b_max[upper])) and np.all(np.isfinite(problem.b_min[lower]))
    return float(v[upper] @ problem.b_max[upper] + v[lower] @ problem.b_min[lower] + t), float(stationarity)


def _check_optimal(problem, counts: dict) -> None:
    result = solve(problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max, options=OPTIMAL)
    assert np.isfinite(result.dq).all() and 0.0 <= result.scale <= 1.0
    s_lp = lp_scale(problem, tight=True)
    if s_lp is None:  # no scale keeps the direction: tests/test_boxes.py
        assert result.status in (SNSStatus.RELAXED, SNSStatus.INFEASIBLE)
        return
    a_dot = problem.A @ result.dq
    tol = bound_tolerance(problem, dq=result.dq)
    assert np.all(a_dot >= problem.b_min - tol) and np.all(a_dot <= problem.b_max + tol)
    if result.status is SNSStatus.SINGULAR:  # xdot outside range(J): the scale is 0 by definition
        assert not problem.xdot_in_range and result.scale == 0.0
        return
    assert result.status in (SNSStatus.OK, SNSStatus.SCALED)
    assert abs(result.scale - s_lp) <= 1e-9 * s_lp + 1e-9, (result.scale, s_lp)
    size = max(np.linalg.norm(result.scale * problem.xdot), np.linalg.norm(problem.J, 2) * np.linalg.norm(result.dq))
    assert np.linalg.norm(problem.J @ result.dq - result.scale * problem.xdot) <= TEST_TOL * size + 1e-300
    # The certificate: the dual bound is the scale, dq is stationary.
    bound, stationarity = _dual_bound(problem, result.multipliers)
    # the answer's rows sit on their bounds to the solver's tolerance (a certified greedy answer: to 1e-10 of
    # their size), and each such slack moves the bound by its multiplier times it
    slack = np.abs(result.multipliers.scale_rows) @ bound_tolerance(problem, relative=1e-10, dq=result.dq)
    assert abs(bound - result.scale) <= 1e-9 * max(result.scale, 1e-3) + slack, (bound, result.scale, slack)
    assert stationarity * np.linalg.norm(result.dq) <= 1e-9 * max(result.scale, 1e-3)
    proof = certificate(result, problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max)
    assert proof.holds(1e-7), proof
    counts["gap"] = max(counts.get("gap", 0.0), proof.norm_gap, proof.scale_gap)
    # dq against quadprog's minimum-norm velocity at the same scale.
    oracle = qp_min_norm(problem, result.scale)
    if oracle is None:
        counts["no_oracle"] = counts.get("no_oracle", 0) + 1
        return
    counts["compared"] = counts.get("compared", 0) + 1
    error = np.linalg.norm(result.dq - oracle)
    unconstrained = np.linalg.norm(np.linalg.pinv(problem.J, rcond=1e-10) @ problem.xdot)  # quadprog's resolution
    assert error <= 1e-7 * np.linalg.norm(oracle) + 1e-12 * max(size, unconstrained), (error, np.linalg.norm(oracle))


@pytest.mark.parametrize("family", FAMILIES + USER_FAMILIES)
def test_the_optimal_mode_meets_the_lp_and_qp_oracles(family):
    counts: dict = {}
    for seed in SEEDS:
        _check_optimal(make_problem(seed, family), counts)
    # quadprog may give up on a face thinner than its tolerance (the certificate held there), but the
    # comparison must cover nearly every problem.
    assert counts.get("no_oracle", 0) <= 0.01 * len(SEEDS), counts


def test_e15_the_optimal_mode_reaches_25_28_where_the_greedy_loop_stops_at_3_4():
    """The E15 example of tests/test_solver.py: holding joints 1 and 2 reaches the LP optimum 25/28."""
    J = np.array([[-3.0, 1.0, 3.0], [2.0, -2.0, 1.0]])
    xdot = np.array([-1.0, 3.0])
    b = np.array([0.25, 1.0, 0.25])
    assert solve(J, xdot, np.eye(3), -b, b).scale == pytest.approx(0.75, abs=1e-9)
    result = solve(J, xdot, np.eye(3), -b, b, options=OPTIMAL)
    assert result.status is SNSStatus.SCALED
    assert result.scale == pytest.approx(25 / 28, rel=1e-12)
    np.testing.assert_allclose(result.dq, [3 / 14, -1.0, 0.25], atol=1e-12)  # the only velocity at 25/28
    assert set(result.limiting) == {1, 2}
    assert certificate(result, J, xdot, np.eye(3), -b, b).holds(1e-12)


def test_the_optimal_mode_returns_the_minimum_norm_velocity_when_the_task_is_free():
    J = np.array([[1.0, 1.0, 0.0]])
    result = solve(J, [1.0], np.eye(3), -np.ones(3), np.ones(3), options=OPTIMAL)
    assert result.status is SNSStatus.OK and result.scale == 1.0
    np.testing.assert_allclose(result.dq, [0.5, 0.5, 0.0], atol=1e-15)
    assert result.multipliers.scale_bound == 1.0


def test_the_greedy_mode_carries_no_multipliers_and_the_certificate_says_so():
    J = np.array([[1.0, 1.0, 0.0]])
    result = solve(J, [1.0], np.eye(3), -0.3 * np.ones(3), 0.3 * np.ones(3))
    assert result.multipliers is None
    with pytest.raises(ValueError, match="SNSOptions\\(optimal=True\\)"):
        certificate(result, J, [1.0], np.eye(3), -0.3 * np.ones(3), 0.3 * np.ones(3))


def test_a_wrong_multiplier_breaks_the_certificate():
    J = np.array([[1.0, 1.0, 0.0]])
    args = (J, [1.0], np.eye(3), -0.3 * np.ones(3), 0.3 * np.ones(3))
    result = solve(*args, options=OPTIMAL)
    assert certificate(result, *args).holds()
    y, v, t, lam, mu = result.multipliers.parts()
    bent = result._replace(multipliers=Multipliers.of(y, v * 1.01, t, lam, mu))
    assert not certificate(bent, *args).holds()
    shifted = result._replace(multipliers=Multipliers.of(y, v, t, lam + 0.01, mu))
    assert not result.multipliers.flat.flags.writeable
    assert not certificate(shifted, *args).holds()


@pytest.mark.parametrize("tiny", [1e-170, 1e-300])
@pytest.mark.parametrize("solver", [solve, reference.solve], ids=["C", "numpy"])
def test_a_task_of_tiny_entries_gets_the_answer_of_the_same_task_at_unit_size(solver, tiny):
    """J dq = s xdot is the same equation for J and xdot times 1e-300, whose squares underflow: the same scale
    and velocity, and a certificate in the tiny task's units (the numpy reference's SVD of NaN rows did not
    converge, or did not return)."""
    checked = 0
    for family in ("near_limit", "tight", "crowded"):
        for seed in range(5):
            problem = make_problem(seed, family)
            boxes = (problem.A, problem.b_min, problem.b_max)
            unit = solver(problem.J, problem.xdot, *boxes, options=OPTIMAL)
            if unit.status not in (SNSStatus.OK, SNSStatus.SCALED):
                continue
            J, xdot = problem.J * tiny, problem.xdot * tiny
            result = solver(J, xdot, *boxes, options=OPTIMAL)
            assert result.status is unit.status and result.scale == pytest.approx(unit.scale, rel=1e-9, abs=1e-12)
            np.testing.assert_allclose(result.dq, unit.dq, rtol=1e-7, atol=1e-9 * np.linalg.norm(unit.dq))
            assert certificate(result, J, xdot, *boxes).holds(1e-7)
            checked += 1
    assert checked >= 10


NOISY_FACES = json.loads((Path(__file__).parent / "data" / "noisy_faces.json").read_text())


@pytest.mark.parametrize("solver", [solve, reference.solve], ids=["C", "numpy"])
@pytest.mark.parametrize("name", NOISY_FACES)
def test_a_face_the_scale_barely_moves_on_is_no_direction(name, solver):
    """Every box holds ``dq = 0``; the scale problem's active-set method met faces whose projection of the
    scale was rounding (``active_set.FACE``), stepped along them by 1e11 and broke bounds: INFEASIBLE. The
    scale is HiGHS's and every bound holds."""
    case = NOISY_FACES[name]
    problem = Problem(name, *(np.array(case[key], dtype=float) for key in ("J", "xdot", "A", "b_min", "b_max")))
    assert np.all(problem.b_min <= 0.0) and np.all(problem.b_max >= 0.0), "0 in every box"
    result = solver(problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max, options=OPTIMAL)
    s_lp = lp_scale(problem, tight=True)
    assert result.status in (SNSStatus.OK, SNSStatus.SCALED), case["why"]
    assert abs(result.scale - s_lp) <= 1e-9 * s_lp + 1e-9, (result.scale, s_lp)
    a_dot = problem.A @ result.dq
    assert np.all(np.maximum(problem.b_min - a_dot, a_dot - problem.b_max) <= bound_tolerance(problem, dq=result.dq))
