"""Property tests of the SNS solver against an LP oracle (scipy HiGHS).

Each property runs, in the greedy and the optimal mode, on 1000 seeded random problems drawn from the families of
``tests/problems.py``: near-limit boxes, rows violated by the null-space term,
dependent and duplicated rows, alpha = 0 rows, square and rank-deficient J,
xdot = 0, twists from 1e-10 to 1e-4, locked rows.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from sns_pin import SNSOptions, SNSStatus, solve
from tests.conftest import FULL
from tests.problems import TEST_TOL, bound_tolerance, lp_scale, problems

PROPERTY = settings(
    max_examples=1000 if FULL else 200,  # full size in CI (SNS_PIN_FULL=1, tests/conftest.py)
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    database=None,
)


MODES = pytest.mark.parametrize("options", [SNSOptions(), SNSOptions(optimal=True)], ids=["greedy", "optimal"])


def _solve(problem, options):
    result = solve(problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max, options=options)
    assert np.isfinite(result.dq).all() and np.isfinite(result.scale)
    assert np.isfinite(result.max_violation) and np.isfinite(result.task_residual)
    return result


@MODES
@PROPERTY
@given(problem=problems())
def test_bounds_hold_whenever_zero_is_in_every_box(problem, options):
    result = _solve(problem, options)
    a_dot = problem.A @ result.dq
    if problem.zero_in_boxes:
        assert result.status is not SNSStatus.INFEASIBLE
        tol = bound_tolerance(problem, dq=result.dq)
        assert np.all(a_dot >= problem.b_min - tol), (a_dot - problem.b_min).min()
        assert np.all(a_dot <= problem.b_max + tol), (a_dot - problem.b_max).max()
    # The certificate tells the truth in every case.
    excess = np.maximum(problem.b_min - a_dot, a_dot - problem.b_max)
    # ... to rounding: A dq summed in another order differs by about eps |A_h| |dq|.
    rounding = 1e-13 * (1.0 + np.abs(problem.A).max(initial=0.0) * np.abs(result.dq).sum())
    assert np.isclose(result.max_violation, max(excess.max(initial=0.0), 0.0), rtol=1e-9, atol=rounding)
    if result.status is SNSStatus.INFEASIBLE:
        assert not problem.zero_in_boxes and result.max_violation > 0.0


@MODES
@PROPERTY
@given(problem=problems())
def test_task_direction_is_kept(problem, options):
    result = _solve(problem, options)
    if result.status in (SNSStatus.RELAXED, SNSStatus.INFEASIBLE):  # no scale keeps the direction
        assert lp_scale(problem) is None and result.scale == 0.0
        return
    if not problem.xdot_in_range:
        assert result.status is SNSStatus.SINGULAR and result.scale == 0.0
        return
    residual = np.linalg.norm(problem.J @ result.dq - result.scale * problem.xdot)
    size = max(
        np.linalg.norm(result.scale * problem.xdot),
        np.linalg.norm(problem.J, 2) * np.linalg.norm(result.dq),
    )
    assert residual <= TEST_TOL * size + 1e-300
    assert np.isclose(result.task_residual, residual, rtol=1e-6, atol=1e-13 * size + 1e-300)


@MODES
@PROPERTY
@given(problem=problems())
def test_scale_is_in_unit_interval_and_at_most_the_lp_optimum(problem, options):
    result = _solve(problem, options)
    assert 0.0 <= result.scale <= 1.0
    # The solver accepts rows within its tolerance, so the oracle gets the same.
    s_lp = lp_scale(problem, widen=bound_tolerance(problem))
    if result.status in (SNSStatus.RELAXED, SNSStatus.INFEASIBLE):
        assert result.scale == 0.0
        assert s_lp is None or lp_scale(problem) is None  # within the tolerance HiGHS may find a start
        return
    assert s_lp is not None
    assert result.scale <= s_lp + 1e-7


@MODES
@PROPERTY
@given(problem=problems())
def test_feasible_minimum_norm_answer_is_returned_with_scale_one(problem, options):
    dq_min_norm = np.linalg.pinv(problem.J, rcond=1e-10) @ problem.xdot
    a_dot = problem.A @ dq_min_norm
    feasible = np.all(a_dot >= problem.b_min) and np.all(a_dot <= problem.b_max)
    if not (feasible and problem.xdot_in_range):
        return
    result = _solve(problem, options)
    assert result.status is SNSStatus.OK and result.scale == 1.0 and result.active == ()
    np.testing.assert_allclose(result.dq, dq_min_norm, rtol=1e-9, atol=1e-9 * np.linalg.norm(dq_min_norm) + 1e-300)


@MODES
@PROPERTY
@given(problem=problems(families=("zero_task", "plain", "locked", "near_limit")))
def test_zero_task_gives_zero_velocity(problem, options):
    if not problem.zero_in_boxes:
        return
    result = solve(problem.J, np.zeros_like(problem.xdot), problem.A, problem.b_min, problem.b_max, options=options)
    assert result.status is SNSStatus.OK
    assert np.all(result.dq == 0.0)


@PROPERTY
@given(problem=problems())
def test_the_limiting_row_is_at_its_bound_and_free(problem):
    """``limiting`` names a row at one of its bounds at the returned dq, which the answer did not saturate."""
    result = _solve(problem, SNSOptions())
    if result.status is not SNSStatus.SCALED or not problem.zero_in_boxes:
        assert result.limiting == () or result.status is SNSStatus.SCALED
        return
    if result.limiting == ():
        assert result.scale == 0.0 and not result.dq.any()  # the dq = 0 fallback: no pass's answer
        return
    (k,) = result.limiting
    assert k not in result.active
    a_k = problem.A[k] @ result.dq
    tol = bound_tolerance(problem, dq=result.dq)[k]
    distance = min(abs(a_k - problem.b_max[k]), abs(a_k - problem.b_min[k]))
    assert distance <= 2 * tol, (distance, tol)
