"""The promises at the edges (issue 18): extreme rows with boxes that exclude 0, and a greedy answer
that misses the task's direction is never returned as OK or SCALED."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sns_pin import SNSOptions, SNSResult, SNSStatus, solve
from sns_pin.solver import exact, numerics
from tests.conftest import FULL
from tests.problems import TEST_TOL, bound_tolerance, make_problem

EDGES = settings(
    max_examples=1000 if FULL else 150,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    database=None,
)


@st.composite
def extreme_rows(draw):
    """A task of up to 60 m/s, joint boxes of 1, and rows of 1e-300 to 1e12 whose boxes may exclude 0."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = int(rng.integers(2, 8))
    m = int(rng.integers(1, n + 1))
    J = rng.normal(size=(m, n))
    xdot = rng.normal(size=m) * 10.0 ** rng.uniform(-1, np.log10(60.0))
    k = int(rng.integers(1, 4))
    sizes = rng.choice([1e-300, 1e-160, 1e-12, 1.0, 1e12], size=k)
    A = np.vstack([np.eye(n), rng.normal(size=(k, n)) * sizes[:, None]])
    b_max = np.concatenate([np.ones(n), sizes * rng.uniform(0.1, 2.0, k)])
    b_min = -np.concatenate([np.ones(n), sizes * rng.uniform(0.1, 2.0, k)])
    for h in range(n, n + k):
        if rng.random() < 0.5:  # shift the box off 0, by up to 10 times its width (in row units of 1)
            start = rng.uniform(0.01, 10.0) * rng.choice([1e-3, 1.0, 1e3])
            b_min[h], b_max[h] = (start, 2 * start) if rng.integers(2) else (-2 * start, -start)
    return J, xdot, A, b_min, b_max, draw(st.booleans())


@EDGES
@given(extreme_rows())
def test_no_result_claims_ok_beyond_its_promises(case):
    J, xdot, A, b_min, b_max, optimal = case
    result = solve(J, xdot, A, b_min, b_max, options=SNSOptions(optimal=optimal))
    assert np.isfinite(result.dq).all() and np.isfinite(result.scale)
    assert np.isfinite(result.max_violation) and np.isfinite(result.task_residual)
    with np.errstate(over="ignore", invalid="ignore"):
        a_dot = A @ result.dq
    excess = np.maximum(b_min - a_dot, a_dot - b_max)
    rounding = 1e-13 * (1.0 + np.abs(A).max() * np.abs(result.dq).sum())  # A dq summed in another order
    assert result.max_violation == pytest.approx(max(float(excess.max(initial=0.0)), 0.0), rel=1e-9, abs=rounding)
    if result.status is SNSStatus.INFEASIBLE:
        assert result.max_violation > 0.0
        return
    magnitude = np.maximum(
        np.where(np.isfinite(b_min), np.abs(b_min), 0), np.where(np.isfinite(b_max), np.abs(b_max), 0)
    )
    assert np.all(excess <= 2e-10 * magnitude + rounding)
    if result.status in (SNSStatus.OK, SNSStatus.SCALED):
        size = max(np.linalg.norm(result.scale * xdot), np.linalg.norm(J, 2) * np.linalg.norm(result.dq))
        assert np.linalg.norm(J @ result.dq - result.scale * xdot) <= TEST_TOL * size + 1e-300


def test_a_greedy_answer_off_the_direction_is_solved_again():
    """A greedy answer whose ``J dq`` leaves the task's direction (as near the rank threshold) is replaced."""
    problem = make_problem(4, "plain")
    arrays = (problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max)
    good = solve(*arrays)
    assert good.status is SNSStatus.SCALED
    off = good.dq + 1e-6 * np.linalg.norm(good.dq) * np.linalg.svd(problem.J)[2][0]  # along a task direction
    residual = float(np.linalg.norm(problem.J @ off - good.scale * problem.xdot))
    bad = good._replace(dq=off, task_residual=residual)
    assert numerics.misses_direction(problem.J, problem.xdot, bad.dq, bad.scale, bad.task_residual)
    fixed = exact.finished(bad, arrays, SNSOptions())
    assert fixed.status in (SNSStatus.OK, SNSStatus.SCALED)
    assert not numerics.misses_direction(problem.J, problem.xdot, fixed.dq, fixed.scale, fixed.task_residual)
    assert fixed.scale >= good.scale - 1e-9  # the exact scale: at least the greedy one
    tol = bound_tolerance(problem, dq=fixed.dq)
    assert np.all(problem.A @ fixed.dq <= problem.b_max + tol) and np.all(problem.A @ fixed.dq >= problem.b_min - tol)
    assert type(fixed) is SNSResult
