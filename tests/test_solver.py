"""Regression tests of the SNS solver, one per item of docs/errata.md, and input checks."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from sns_pin import InputError, SNSResult, SNSStatus, solve
from sns_pin.solver import reference, scale_intervals, sns
from sns_pin.solver.result import DEFAULT_OPTIONS
from tests.problems import Problem, lp_scale, make_problem

TOL = 1e-9


def assert_inside(result: SNSResult, A, b_min, b_max):
    a_dot = np.asarray(A) @ result.dq
    assert np.all(a_dot >= np.asarray(b_min) - TOL) and np.all(a_dot <= np.asarray(b_max) + TOL), a_dot


# Three joints sharing one unit task: the minimum-norm answer is dq = (0.5, 0.5, 0.5).
CHAIN_J = np.array([[1.0, 1.0, 1.0]])
CHAIN_X = np.array([1.5])


def test_e1_loop_repeats_while_a_free_row_is_violated():
    # Joint 0 saturates first; the redistributed velocity then violates joint 1,
    # which must saturate too. The literal "until violated" stops after one pass.
    b = np.array([0.2, 0.6, 1.0])
    result = solve(CHAIN_J, CHAIN_X, np.eye(3), -b, b)
    assert result.status is SNSStatus.OK and result.scale == 1.0
    assert result.active == (0, 1)
    np.testing.assert_allclose(result.dq, [0.2, 0.6, 0.7], atol=TOL)


def test_e2_saturation_side_is_taken_from_the_critical_row():
    # Row 1 (critical, value -0.5 at s = 1) crosses its lower bound while row 0
    # crosses its upper one: row 1 must be held at b_min, not b_max.
    J = np.array([[1.0, -1.0, 1.0]])
    b_min, b_max = np.array([-1.0, -0.1, -1.0]), np.array([0.4, 1.0, 1.0])
    result = solve(J, [1.5], np.eye(3), b_min, b_max)
    assert result.active[0] == 1
    assert result.dq[1] == pytest.approx(-0.1, abs=TOL)
    assert_inside(result, np.eye(3), b_min, b_max)


def test_e3_only_rows_violated_at_the_current_scale_are_saturated():
    b = np.array([0.2, 1.0, 1.0])
    result = solve(CHAIN_J, CHAIN_X, np.eye(3), -b, b)
    assert result.active == (0,)
    np.testing.assert_allclose(result.dq, [0.2, 0.65, 0.65], atol=TOL)


def test_e4_saturated_rows_are_not_picked_again():
    # Every joint must saturate; with saturated rows in the search the loop
    # would pick row 0 (alpha = 0, s = 0) forever.
    b = np.array([0.2, 0.3, 0.4])
    J = np.array([[1.0, 1.0, 1.0, 1.0]])
    A = np.eye(4)[:3]
    result = solve(J, [2.0], A, -b, b)
    assert sorted(result.active) == [0, 1, 2] and len(set(result.active)) == 3
    assert result.iterations == 4
    np.testing.assert_allclose(result.dq, [0.2, 0.3, 0.4, 1.1], atol=TOL)


def test_e5_a_row_with_alpha_zero_inside_its_box_does_not_limit_the_scale():
    # Row [0, 1, 0] is orthogonal to the task: alpha = 0 and beta = 0 inside [-1, 1].
    J = np.array([[1.0, 0.0, 0.0]])
    result = solve(J, [1.0], [[0.0, 1.0, 0.0]], [-1.0], [1.0])
    assert result.status is SNSStatus.OK and result.scale == 1.0
    lo, hi = scale_intervals(np.array([0.0, 0.0]), np.array([0.5, 2.0]), np.array([-1.0, -1.0]), np.array([1.0, 1.0]))
    assert (lo[0], hi[0]) == (0.0, 1.0)  # holds for every s
    assert lo[1] > hi[1]  # outside the box at every s: infeasible


def test_e6_both_ends_of_each_rows_interval_are_computed():
    # s * (-1) + 1.5 in [-1, 1]  <=>  s in [0.5, 2.5]: feasible on [0.5, 1] only.
    lo, hi = scale_intervals(np.array([-1.0]), np.array([1.5]), np.array([-1.0]), np.array([1.0]))
    assert (lo[0], hi[0]) == (0.5, 1.0)
    # s * 2 + 0.5 in [-1, 1]  <=>  s <= 0.25.
    lo, hi = scale_intervals(np.array([2.0]), np.array([0.5]), np.array([-1.0]), np.array([1.0]))
    assert (lo[0], hi[0]) == (0.0, 0.25)


def test_e7_the_lower_end_uses_the_rows_own_l_h():
    # alpha < 0 and beta already below b_min: every s makes it worse (empty),
    # whatever another row's L_i says.
    lo, hi = scale_intervals(np.array([-1.0, 1.0]), np.array([-2.0, 0.0]), np.array([-1.0, -1.0]), np.array([1.0, 1.0]))
    assert lo[0] > hi[0]
    assert (lo[1], hi[1]) == (0.0, 1.0)


def test_e8_scale_is_the_smallest_upper_end_and_ties_are_deterministic():
    # Two identical rows tie exactly: the lower index enters first, every time.
    J = np.array([[1.0, 1.0]])
    A = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    b = np.array([0.25, 0.25, 0.6])
    results = [solve(J, [1.0], A, -b, b) for _ in range(3)]
    assert all(r.active == results[0].active for r in results)
    assert results[0].active[0] == 0
    assert_inside(results[0], A, -b, b)
    assert results[0].scale == pytest.approx(0.85, abs=1e-9)


def test_e9_a_box_that_excludes_every_direction_keeping_velocity_is_relaxed():
    # Row [0, 1] must be in [0.2, 0.5]; saturating it takes the only free direction of a square task, so
    # no scale keeps the direction. The box is not empty: the answer is the closest task velocity inside it.
    result = solve(np.eye(2), [1.0, 0.0], [[0.0, 1.0]], [0.2], [0.5])
    assert result.status is SNSStatus.RELAXED and result.feasible
    assert result.scale == 0.0 and result.max_violation == 0.0
    np.testing.assert_allclose(result.dq, [1.0, 0.2], atol=TOL)
    assert result.task_residual == pytest.approx(0.2)


def test_boxes_that_do_not_intersect_are_reported_infeasible():
    # Rows dq_0 >= 1 and dq_0 <= -1: the nearest velocity splits the distance, and says so.
    result = solve(np.eye(2), [1.0, 0.0], [[1.0, 0.0], [1.0, 0.0]], [1.0, -np.inf], [np.inf, -1.0])
    assert result.status is SNSStatus.INFEASIBLE and not result.feasible
    np.testing.assert_allclose(result.dq, [0.0, 0.0], atol=TOL)
    assert result.max_violation == pytest.approx(1.0)


def test_e9_zero_is_the_fallback_when_it_is_feasible():
    # Square task whose first candidate is s = 0: the answer is dq = 0 with scale 0.
    result = solve(np.eye(2), [1.0, 0.0], [[1.0, 0.0]], [0.0], [0.0])
    assert result.status is SNSStatus.SCALED and result.scale == 0.0
    np.testing.assert_allclose(result.dq, 0.0, atol=TOL)


def test_e10_an_infeasible_candidate_is_never_kept():
    # Found by search: the first pass offers s = 0.375, which breaks row 4
    # (its box excludes 0). The literal rule keeps it; the solver ends at 0.25.
    J = np.array([[-1.0, 2.0, 0.0]])
    A = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [-1.0, -1.0, 0], [-1.0, 0, -1.0]])
    b_min = np.array([-1.0, -0.5, -0.5, -0.75, 0.75])
    b_max = np.array([0.0, 0.0, 0.5, 0.25, 1.0])
    result = solve(J, [1.0], A, b_min, b_max)
    assert result.status is SNSStatus.SCALED and result.max_violation <= 1e-9
    assert_inside(result, A, b_min, b_max)
    assert result.scale == pytest.approx(0.25, abs=1e-9)
    assert result.scale <= lp_scale(Problem("e10", J, np.array([1.0]), A, b_min, b_max)) + 1e-9


def test_e11_a_row_dependent_on_the_saturated_rows_is_a_conflict():
    # Rows 0 and 1 are the same direction (a control point on the link of joint
    # 1). Row 0 is saturated at 0.2; row 1 = 2 * row 0 = 0.4 > 0.3 can then not
    # be fixed. Saturating it too would give the least-squares compromise
    # dq_1 = 0.16, breaking row 0; the solver reports the conflict instead.
    A = np.array([[0.0, 1.0, 0.0], [0.0, 2.0, 0.0]])
    result = solve(np.array([[1.0, 0.0, 0.0]]), [1.0], A, [0.2, -1.0], [1.0, 0.3])
    assert result.status is SNSStatus.INFEASIBLE
    assert result.max_violation > 0.0


def test_e11_a_multiple_of_a_joint_row_is_held_consistently():
    # A Cartesian row 2 * e_0 beside joint row e_0: both end inside their boxes.
    A = np.vstack([np.eye(3), [[2.0, 0.0, 0.0]]])
    b = np.array([0.5, 1.0, 1.0, 0.8])
    result = solve(CHAIN_J, [3.0], A, -b, b)
    assert_inside(result, A, -b, b)
    assert result.active[0] == 3 and result.dq[0] == pytest.approx(0.4, abs=TOL)


def test_e12_singular_task_is_reported_and_range_tasks_still_work():
    J = np.array([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])  # rank 1
    b = np.ones(3)
    out_of_range = solve(J, [1.0, 1.0], np.eye(3), -b, b)
    assert out_of_range.status is SNSStatus.SINGULAR and out_of_range.scale == 0.0
    assert out_of_range.task_rank == 1
    in_range = solve(J, [0.5, 1.0], np.eye(3), -b, b)
    assert in_range.status is SNSStatus.OK
    np.testing.assert_allclose(J @ in_range.dq, [0.5, 1.0], atol=TOL)
    # The rank threshold is relative: a uniformly tiny Jacobian is not singular.
    tiny = solve(1e-8 * CHAIN_J, [1.5e-8], np.eye(3), -b, b)
    assert tiny.status is SNSStatus.OK and tiny.task_rank == 1


def test_e13_every_row_enters_at_most_once_and_a_status_is_returned():
    for seed in range(200):
        problem = make_problem(seed, "near_limit")
        result = solve(problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max)
        assert len(set(result.active)) == len(result.active)
        assert result.iterations <= min(problem.A.shape[0], problem.J.shape[1]) + 2
        assert isinstance(result.status, SNSStatus)


def test_e14_a_row_violated_at_rest_is_held_at_the_bound_it_crosses():
    # Row [1, 1, 0] is 0 at s = 0 (below its box [0.2, 0.5]) and 1 at s = 1
    # (above it): it crosses b_max, and is held there.
    result = solve(np.array([[1.0, 0.0, 0.0]]), [1.0], [[1.0, 1.0, 0.0]], [0.2], [0.5])
    assert result.status is SNSStatus.OK and result.active == (0,)
    assert result.dq[0] + result.dq[1] == pytest.approx(0.5, abs=TOL)
    # alpha = 0 and below the box: the crossed bound is b_min.
    result = solve(np.array([[1.0, 0.0, 0.0]]), [1.0], [[0.0, 1.0, 0.0]], [0.2], [0.5])
    assert result.dq[1] == pytest.approx(0.2, abs=TOL)


def test_e15_the_greedy_scale_is_locally_maximal_not_the_lp_optimum():
    """Documents what the greedy solver returns on a 2x3 joint-only example.

    The minimum-norm answer (0.589, -0.671, 0.479) hits joint 0 (box +-0.25)
    first, at s = 0.42, so joint 0 is saturated at 0.25. The next pass keeps
    every row inside up to s = 0.75, where joint 2 reaches 0.25; saturating it
    too leaves one free direction for two task rows: the greedy answer is 0.75.
    Holding joint 1 at -1 and joint 2 at 0.25 instead, dq = (3/14, -1, 1/4),
    reaches s = 25/28, the LP optimum.
    """
    J = np.array([[-3.0, 1.0, 3.0], [2.0, -2.0, 1.0]])
    xdot = np.array([-1.0, 3.0])
    b = np.array([0.25, 1.0, 0.25])
    result = solve(J, xdot, np.eye(3), -b, b)
    assert result.status is SNSStatus.SCALED
    assert result.scale == pytest.approx(0.75, abs=1e-9)
    assert result.active == (0,)
    s_lp = lp_scale(Problem("e15", J, xdot, np.eye(3), -b, b))
    assert s_lp == pytest.approx(25 / 28, abs=1e-7)
    witness = np.array([3 / 14, -1.0, 0.25])
    np.testing.assert_allclose(J @ witness, 25 / 28 * xdot)
    assert np.all(np.abs(witness) <= b)


def test_e8_ties_are_broken_by_excess_then_index_not_by_rounding():
    """Joints 0 and 2 of the minimum-norm answer (1, 1, -1) reach their +-0.5
    limits at the same scale 0.5 with the same excess: the lowest index wins,
    here and in the reference, whatever the rounding of either."""
    J = np.array([[1.0, 1.0, -1.0], [2.0, 0.0, 1.0]])
    b = np.array([0.5, 1.0, 0.5])
    for solver in (solve, reference.solve):
        result = solver(J, [3.0, 1.0], np.eye(3), -b, b)
        assert result.active[0] == 0 and result.scale == pytest.approx(0.625, abs=1e-9)


def test_e17_tolerances_scale_with_the_problem():
    # Mixed units and magnitudes: scaling xdot and every bound by 1e-9 gives
    # the same scale and active set, and dq scaled by 1e-9.
    problem = make_problem(7, "plain")
    base = solve(problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max)
    small = solve(problem.J, 1e-9 * problem.xdot, problem.A, 1e-9 * problem.b_min, 1e-9 * problem.b_max)
    assert small.active == base.active
    assert small.scale == pytest.approx(base.scale, rel=1e-9)
    np.testing.assert_allclose(small.dq, 1e-9 * base.dq, rtol=1e-7, atol=1e-18)


@pytest.mark.parametrize("seed", range(300))
def test_with_identity_rows_it_is_the_joint_space_sns(seed):
    """With A = I the answer has the form of Flacco et al.'s joint-space SNS.

    Saturated joints sit at a bound; the free joints carry the minimum-norm
    solution of the remaining task: dq_free = J_free^# (s xdot - J_sat dq_sat).
    """
    problem = make_problem(seed, "plain")
    n = problem.J.shape[1]
    b_min, b_max = problem.b_min[:n], problem.b_max[:n]
    if problem.A.shape[0] < n:
        b_min = -np.full(n, 0.3)
        b_max = np.full(n, 0.3)
    result = solve(problem.J, problem.xdot, np.eye(n), b_min, b_max)
    saturated = np.array(result.active, dtype=int)
    free = np.setdiff1d(np.arange(n), saturated)
    held = result.dq[saturated]
    assert np.all(np.isclose(held, b_min[saturated]) | np.isclose(held, b_max[saturated]))
    rest = result.scale * problem.xdot - problem.J[:, saturated] @ held
    np.testing.assert_allclose(result.dq[free], np.linalg.pinv(problem.J[:, free]) @ rest, atol=1e-9)


@pytest.mark.parametrize(
    ("argument", "kwargs"),
    [
        ("J", {"J": [[np.nan, 1.0]]}),
        ("J", {"J": [[np.inf, 1.0]]}),
        ("J", {"J": [1.0, 1.0]}),
        ("xdot", {"xdot": [np.nan]}),
        ("xdot", {"xdot": [1.0, 2.0]}),
        ("A", {"A": [[1.0, np.inf]]}),
        ("A", {"A": [[1.0, 0.0, 0.0]]}),
        ("b_min", {"b_min": [np.nan]}),
        ("b_min", {"b_min": [np.inf]}),
        ("b_min", {"b_min": [2.0]}),
        ("b_max", {"b_max": [-np.inf]}),
        ("b_max", {"b_max": [1.0, 1.0]}),
        ("xdot", {"xdot": ["fast"]}),
    ],
)
def test_bad_input_raises_value_error_naming_the_argument(argument, kwargs):
    arguments = {"J": [[1.0, 1.0]], "xdot": [1.0], "A": [[1.0, 0.0]], "b_min": [-1.0], "b_max": [1.0]}
    arguments.update(kwargs)
    with pytest.raises(ValueError, match=f"^{argument}:") as error:
        solve(**arguments)
    assert isinstance(error.value, InputError) and error.value.argument == argument


def test_unbounded_rows_and_no_rows_are_accepted():
    result = solve(CHAIN_J, CHAIN_X, np.zeros((0, 3)), [], [])
    assert result.status is SNSStatus.OK
    result = solve(CHAIN_J, CHAIN_X, np.eye(3), [-np.inf, -0.2, -np.inf], [0.1, np.inf, np.inf])
    assert result.status is SNSStatus.OK and result.dq[0] == pytest.approx(0.1, abs=TOL)


def test_result_is_immutable():
    result = solve(CHAIN_J, CHAIN_X, np.eye(3), -np.ones(3), np.ones(3))
    with pytest.raises(ValueError):
        result.dq[0] = 1.0
    with pytest.raises(AttributeError):
        result.scale = 0.5
    saturated = solve(CHAIN_J, CHAIN_X, np.eye(3), [-0.01, -np.inf, -np.inf], [0.01, np.inf, np.inf])
    assert saturated.active  # a solve that saturated rows returns a read-only dq too
    with pytest.raises(ValueError):
        saturated.dq[0] = 1.0


def test_final_check_of_the_reference_never_returns_a_broken_bound(monkeypatch):
    """If the loop's answer broke a bound (here: a corrupted saturation update),
    the final check falls back to dq = 0 rather than return it."""
    original = reference._saturate

    def corrupted(*args):
        basis, dq_null = original(*args)
        return basis, 3.0 * dq_null

    monkeypatch.setattr(reference, "_saturate", corrupted)
    b = np.array([0.2, 0.6, 1.0])
    result = reference.solve(CHAIN_J, CHAIN_X, np.eye(3), -b, b)
    assert result.max_violation == 0.0
    assert result.scale == 0.0 and np.all(result.dq == 0.0)


def test_a_row_bounded_on_one_side_only_is_held_at_that_side():
    # Found by review: rounding put hi just below 1 while alpha + beta sat on the
    # upper bound; the literal side test then held the row at b_min = -inf (NaN).
    J = np.array([[0.43418114048221673, -0.8848818751587286, -0.009387661996193952]])
    A = np.array(
        [
            [0.26079549928020807, 0.6235994757813844, 0.1639548383598068],
            [0.28585315191874305, 0.5899431035596658, -0.6651008442169998],
        ]
    )
    b_min = np.array([-0.34479452519408393, -np.inf])
    b_max = np.array([0.34479452519408393, 0.4245970099030006])
    result = solve(J, [-1.5223550219450055], A, b_min, b_max)
    assert np.isfinite(result.dq).all() and result.max_violation <= 1e-9
    assert_inside(result, A, b_min, b_max)


def test_a_near_singular_task_does_not_loosen_the_other_rows():
    # |J^# xdot| = 1e9 must not widen the tolerance of a joint boxed at 0.01 rad/s.
    J = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 1e-9]])
    b = np.array([0.01, 1.0, 2e9])
    result = solve(J, [0.1, 1.0], np.eye(3), -b, b)
    assert result.status is SNSStatus.OK
    np.testing.assert_allclose(result.dq[:2], [0.01, 0.09], atol=1e-12)


def test_ill_conditioned_task_keeps_its_direction():
    # sigma = (1, 1.4e-10): the pseudo-inverse is applied factor by factor.
    J = np.array(
        [
            [0.4229363970218434, 0.28545544850807575, 0.29129498497674616],
            [0.5824809529297207, 0.3931379818398964, 0.4011803701922247],
        ]
    )
    xdot = np.array([0.2827761133295788, 0.38944791953785546])
    result = solve(J, xdot, np.zeros((0, 3)), [], [])
    size = max(np.linalg.norm(xdot), np.linalg.norm(J, 2) * np.linalg.norm(result.dq))
    assert np.linalg.norm(J @ result.dq - xdot) <= 1e-9 * size


@pytest.mark.parametrize(
    ("argument", "kwargs"),
    [
        ("A", {"A": np.zeros((0, 5)), "b_min": [], "b_max": []}),
        ("xdot", {"xdot": [1.0 + 1.0j]}),
        ("A", {"A": [[1e160, 0.0]]}),
        ("J", {"J": [[10**400, 1.0]]}),  # an int beyond float's range (found by review)
        ("J", {"J": np.array([["2020-01-01", "2020-01-02"]], dtype="datetime64[D]")}),  # dates are not numbers
        ("b_min", {"b_min": ["-1"]}),  # nor are strings, even of numbers
        ("A", {"A": np.zeros((0, 2, 1)), "b_min": [], "b_max": []}),  # no rows, but not 2-D
    ],
)
def test_more_bad_input(argument, kwargs):
    arguments = {"J": [[1.0, 1.0]], "xdot": [1.0], "A": [[1.0, 0.0]], "b_min": [-1.0], "b_max": [1.0]}
    arguments.update(kwargs)
    with pytest.raises(InputError, match=f"^{argument}:"):
        solve(**arguments)


@pytest.mark.parametrize(
    ("J", "message"),
    [
        ([[1.0, 2e101]], "^J: holds 2e\\+101 at index \\[0, 1\\]"),
        ([[1.0, np.inf]], "^J: holds an infinity at index \\[0, 1\\]"),
    ],
)
def test_a_value_out_of_range_is_named_with_its_index(J, message):
    for solver in (solve, reference.solve):
        with pytest.raises(InputError, match=message):
            solver(J, [1.0], [[1.0, 0.0]], [-1.0], [1.0])


@pytest.mark.parametrize("solver", [solve, reference.solve], ids=["kernel", "reference"])
def test_an_answer_too_long_to_square_still_keeps_its_bounds(solver):
    """Found by review: with J = 1e-100 and xdot = 1e60 the answer is 1e160 long, its
    square overflows, and the noise floor (E5), the tolerance of a locked row (E17)
    and the final check's rounding allowance all became inf: status OK, bound broken."""
    result = solver([[1e-100]], [1e60], [[1.0]], [-1.0], [1.0])
    assert result.status is SNSStatus.SCALED and result.scale == pytest.approx(1e-160, rel=1e-12)
    assert result.dq[0] == pytest.approx(1.0) and result.max_violation == 0.0
    locked = solver([[1e-100, 1e-100]], [1e60], [[1.0, 1.0]], [0.0], [0.0])  # dq_1 + dq_2 = 0: J dq = 0
    assert locked.scale == 0.0 and np.all(locked.dq == 0.0) and locked.max_violation == 0.0


# A dq far outside its box (1e150 against [-1, 1]) whose rounding allowance 16 eps |A_h| |dq|
# overflows (1e100 * 1e250), and rows whose A dq overflows (inf, and inf - inf = NaN).
FINAL_CHECK_CASES = {
    "allowance_overflows": ([[1e100, 1e-100]], [0.0, 1e250], [-1.0], [1.0]),
    "value_overflows_into_an_open_box": ([[1e100, 0.0]], [1e300, 0.0], [-np.inf], [np.inf]),
    "value_is_inf_minus_inf": ([[1e100, -1e100]], [1e300, 1e300], [-np.inf], [np.inf]),
}


@pytest.mark.parametrize("case", FINAL_CHECK_CASES)
def test_the_final_check_rejects_what_it_cannot_certify(case):
    A, dq, b_min, b_max = (np.array(x, dtype=float) for x in FINAL_CHECK_CASES[case])
    if sns.C_KERNEL:
        inside, _ = sns._entry.inside(A, dq, b_min, b_max, np.zeros(len(A)))
        assert not inside
    slow = reference._Solve(np.ones((1, 2)), np.ones(1), A, b_min, b_max, DEFAULT_OPTIONS)
    slow.final_lower, slow.final_upper = b_min, b_max
    assert not slow._inside(dq)


# Found by fuzzing entries from 1e-300 to 1e100 (every one an accepted input): J^# xdot up to
# 1e220 long, rows of A of 1e-160, and a locked row whose |A_h| |J^# xdot| exceeds 1e308.
EXTREME = {
    "tiny_J_zero_row": (([[1e-155]], [1.0], [[0.0]], [-np.inf], [np.inf]), SNSStatus.OK, 1.0),
    "tiny_J_free_row": (([[1e-164]], [1.0], [[1.0]], [-np.inf], [np.inf]), SNSStatus.OK, 1.0),
    "tiny_J_zero_locked_row": (([[1e-289]], [1.0], [[0.0]], [0.0], [0.0]), SNSStatus.OK, 1.0),
    "answer_1e220_long": (([[1e-120]], [1e100], [[0.0]], [-np.inf], [np.inf]), SNSStatus.OK, 1.0),
    "tiny_J_boxed": (([[1e-164]], [1.0], [[1.0]], [-1.0], [1.0]), SNSStatus.SCALED, 1e-164),
    "tiny_locked_row": (([[1.0, 0.0]], [1.0], [[1e-160, 0.0]], [0.0], [0.0]), SNSStatus.SCALED, 0.0),
    "locked_row_beyond_1e308": (([[1e-200, 0.0]], [1e97], [[1e10, 1e12]], [0.0], [0.0]), None, None),
}


@pytest.mark.parametrize("solver", [solve, reference.solve], ids=["kernel", "reference"])
@pytest.mark.parametrize("case", EXTREME)
def test_extreme_magnitudes_keep_every_bound_and_the_answer(solver, case):
    """Every row holds to 1e-9 of its size plus the rounding of A_h dq, checked in exact arithmetic."""
    arrays, status, scale = EXTREME[case]
    J, xdot, A, b_min, b_max = (np.array(x, dtype=float) for x in arrays)
    result = solver(J, xdot, A, b_min, b_max)
    assert result.status is not SNSStatus.INFEASIBLE and np.isfinite(result.dq).all()
    if status is not None:
        assert result.status is status and result.scale == pytest.approx(scale, rel=1e-9, abs=0.0)
    size = Fraction(math.hypot(*result.dq))  # hypot does not overflow
    for row, low, high in zip(A, b_min, b_max, strict=True):
        value = sum(Fraction(a) * Fraction(d) for a, d in zip(row, result.dq, strict=True))
        below = Fraction(low) - value if np.isfinite(low) else 0
        above = value - Fraction(high) if np.isfinite(high) else 0
        norm = Fraction(math.hypot(*row))
        ends = Fraction(max([abs(b) for b in (low, high) if np.isfinite(b)] + [0.0]))
        allowed = Fraction(1e-9) * max(ends, norm * size) + Fraction(16 * np.finfo(float).eps) * norm * size
        assert max(below, above) <= allowed
