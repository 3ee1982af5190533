"""``solve_stack``: every bound, no lower level disturbing a higher one, each scale against a lexicographic LP."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

import sns_pin
from sns_pin import InputError, SNSOptions, SNSStatus, solve_stack
from sns_pin.solver import stack
from tests.conftest import FULL
from tests.problems import (
    BOX_FAMILIES,
    FAMILIES,
    USER_FAMILIES,
    bound_tolerance,
    lp_scale,
    make_problem,
    needs_kernel,
)

STACK_FAMILIES = ("plain", "near_limit", "rank_deficient", "zero_outside", "locked", "crowded", "tight") + BOX_FAMILIES
#: How a level below the first is made.
LEVEL_KINDS = ("random", "dependent", "repeat", "rank_deficient", "posture")
EXAMPLES = 400 if FULL else 80
MET = (SNSStatus.OK, SNSStatus.SCALED)


def make_stack(seed: int, family: str):
    """A problem of ``family`` whose task is level 1, and 0-3 more levels of :data:`LEVEL_KINDS`."""
    problem = make_problem(seed, family)
    rng = np.random.default_rng(seed + 1)
    n = problem.J.shape[1]
    levels = [(problem.J, problem.xdot)]
    speed = max(np.linalg.norm(problem.xdot), 1e-3)
    for _ in range(int(rng.integers(0, 4))):
        kind = LEVEL_KINDS[int(rng.integers(len(LEVEL_KINDS)))]
        m = int(rng.integers(1, min(n, 4) + 1))
        if kind == "posture":
            J = np.eye(n)[np.sort(rng.choice(n, size=m, replace=False))]
        elif kind == "dependent":  # rows that mix the levels above, and a little of their own
            above = np.vstack([J for J, _ in levels])
            J = rng.normal(size=(m, above.shape[0])) @ above + rng.integers(0, 2) * rng.normal(size=(m, n))
        elif kind == "repeat":  # a level above again, its task rescaled (or another task on its rows)
            J, xdot = levels[int(rng.integers(len(levels)))]
            factor = rng.uniform(0.5, 2.0)
            levels.append((factor * J, factor * xdot if rng.integers(2) else rng.normal(size=xdot.size)))
            continue
        elif kind == "rank_deficient":
            m = max(m, 2)
            J = rng.normal(size=(m, 1)) @ rng.normal(size=(1, n))
        else:
            J = rng.normal(size=(m, n))
        levels.append((J, speed * rng.normal(size=J.shape[0])))
    return problem, levels


def lexicographic_scale(levels, k, dq, problem) -> float | None:
    """``max s_k : J_i dq' = J_i dq (i < k), J_k dq' = s_k xdot_k, the boxes, 0 <= s_k <= 1`` (HiGHS), or None
    when no ``s_k`` is feasible: the level's scale given what the returned ``dq`` keeps of the levels above."""
    A, n = problem.A, problem.A.shape[1]
    J_k, xdot_k = levels[k]
    norms = np.maximum(np.linalg.norm(A, axis=1), 1e-300)
    size = max(np.linalg.norm(xdot_k), np.linalg.norm(dq), 1e-300)
    rows = [np.hstack([J_k, -xdot_k[:, None] / size])] + [
        np.hstack([J, np.zeros((J.shape[0], 1))]) for J, _ in levels[:k]
    ]
    targets = [np.zeros(J_k.shape[0])] + [J @ dq / size for J, _ in levels[:k]]
    a_ub = np.vstack([np.hstack([A / norms[:, None], np.zeros((A.shape[0], 1))])] * 2)
    a_ub[A.shape[0] :, :n] *= -1
    b_ub = np.concatenate([problem.b_max / norms / size, -problem.b_min / norms / size])
    finite = np.isfinite(b_ub)
    result = linprog(
        np.r_[np.zeros(n), -1.0],
        A_ub=a_ub[finite] if finite.any() else None,
        b_ub=b_ub[finite] if finite.any() else None,
        A_eq=np.vstack(rows),
        b_eq=np.concatenate(targets),
        bounds=[(None, None)] * n + [(0.0, 1.0)],
        method="highs",
        options={"presolve": False},
    )
    return float(result.x[-1]) if result.status == 0 else None


def check_stack(problem, levels, result, optimal: bool, rest_on_level_one: bool = False) -> None:
    """``rest_on_level_one``: one level with a rest, whose greedy loop starts elsewhere than solve()'s."""
    dq = result.dq
    assert np.isfinite(dq).all()
    assert len(result.scales) == len(result.statuses) == len(result.residuals) == len(levels)
    assert all(0.0 <= s <= 1.0 for s in result.scales)
    first = sns_pin.solve(*levels[0], problem.A, problem.b_min, problem.b_max, options=SNSOptions(optimal=optimal))
    if rest_on_level_one and result.statuses[0] in MET:
        best = lp_scale(problem)
        assert best is not None and result.scales[0] <= best + 1e-6
        assert not optimal or result.scales[0] == pytest.approx(best, abs=1e-6)
    elif not rest_on_level_one:
        assert (result.statuses[0], result.scales[0]) == (first.status, first.scale)
    assert (result.statuses[0] is SNSStatus.INFEASIBLE) == (first.status is SNSStatus.INFEASIBLE)
    if result.statuses[0] is SNSStatus.INFEASIBLE:
        assert set(result.statuses) == {SNSStatus.INFEASIBLE}
        return
    row = problem.A @ dq
    speed = max(np.linalg.norm(np.linalg.pinv(J, rcond=1e-10) @ xdot) for J, xdot in levels)
    tol = bound_tolerance(problem, dq=dq) + 64 * np.finfo(float).eps * np.linalg.norm(problem.A, axis=1) * speed
    assert np.all(row <= problem.b_max + tol) and np.all(row >= problem.b_min - tol)
    for k, ((J, xdot), status, scale) in enumerate(zip(levels, result.statuses, result.scales, strict=True)):
        size = np.linalg.norm(xdot) + np.linalg.norm(J) * np.linalg.norm(dq)
        if status in MET:  # the direction of every met level, whatever the levels below asked
            assert np.linalg.norm(J @ dq - scale * xdot) <= 1e-9 * size, (k, status)
        if k == 0:
            continue
        best = lexicographic_scale(levels, k, dq, problem)
        if status in MET:
            assert best is not None, (k, status, scale)
            assert scale <= best + 1e-6, (k, scale, best)
            if optimal:
                assert scale == pytest.approx(best, abs=1e-6), (k, status)
        elif status is SNSStatus.SINGULAR:  # no scale but 0 keeps the direction: the reachable part instead
            assert best is None or best <= 1e-6, (k, best)
        else:  # RELAXED: the LP finds no scale either, or only one that barely differs
            assert best is None or np.linalg.norm(J @ dq - best * xdot) <= 1e-6 * size, (k, status, best)


def reference_stack(levels, A, b_min, b_max, *, options, rest=None):
    """The numpy reference of the stack (what runs without the C extension)."""
    return stack.reference(stack._levels(levels, A, b_min, b_max), options, rest)


@pytest.mark.parametrize("implementation", [solve_stack, reference_stack], ids=["solve_stack", "reference"])
@pytest.mark.parametrize("optimal", [False, True], ids=["greedy", "optimal"])
@settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None)
@given(seed=st.integers(0, 2**62), family=st.sampled_from(STACK_FAMILIES), with_rest=st.booleans())
def test_a_stack_holds_its_bounds_and_every_met_level_against_a_lexicographic_lp(
    seed, family, with_rest, optimal, implementation
):
    """With or without a rest for the motion every level leaves free (the acceleration level's damping)."""
    problem, levels = make_stack(seed, family)
    n = problem.A.shape[1]
    speed = max(np.linalg.norm(np.linalg.pinv(J, rcond=1e-10) @ xdot) for J, xdot in levels)
    rest = np.random.default_rng(seed + 2).normal(size=n) * speed if with_rest else None
    options = SNSOptions(optimal=optimal)
    result = implementation(levels, problem.A, problem.b_min, problem.b_max, options=options, rest=rest)
    check_stack(problem, levels, result, optimal, rest_on_level_one=with_rest and len(levels) == 1)


@settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None)
@given(seed=st.integers(0, 2**62), family=st.sampled_from(STACK_FAMILIES))
def test_a_lower_level_never_changes_what_the_levels_above_get(seed, family):
    problem, levels = make_stack(seed, family)
    whole = solve_stack(levels, problem.A, problem.b_min, problem.b_max)
    for k in range(1, len(levels)):
        prefix = solve_stack(levels[:k], problem.A, problem.b_min, problem.b_max)
        assert prefix.statuses == whole.statuses[:k] and prefix.scales == whole.scales[:k]
        for J, xdot in levels[:k]:
            size = np.linalg.norm(xdot) + np.linalg.norm(J) * np.linalg.norm(whole.dq)
            assert np.linalg.norm(J @ (whole.dq - prefix.dq)) <= 1e-9 * max(size, 1e-300)


@pytest.mark.parametrize("family", FAMILIES + USER_FAMILIES + BOX_FAMILIES)
def test_one_level_is_solve_bit_for_bit(family):
    for seed in range(40):
        problem = make_problem(seed, family)
        args = (problem.A, problem.b_min, problem.b_max)
        for options in (SNSOptions(), SNSOptions(optimal=True)):
            single = sns_pin.solve(problem.J, problem.xdot, *args, options=options)
            stacked = solve_stack([(problem.J, problem.xdot)], *args, options=options)
            assert stacked.dq.tobytes() == single.dq.tobytes()
            assert (stacked.scales, stacked.statuses, stacked.active) == (
                (single.scale,),
                (single.status,),
                (single.active,),
            )
            assert stacked.max_violation == pytest.approx(single.max_violation, abs=1e-15)


def test_a_level_that_repeats_a_higher_one_gets_its_scale():
    J = np.array([[1.0, 1.0, 1.0]])
    A, b = np.eye(3), np.full(3, 0.2)
    result = solve_stack([(J, np.array([1.0])), (2 * J, np.array([2.0]))], A, -b, b)
    assert result.scales == (pytest.approx(0.6), pytest.approx(0.6))
    assert result.statuses == (SNSStatus.SCALED, SNSStatus.SCALED)


@pytest.mark.parametrize("implementation", [solve_stack, reference_stack], ids=["solve_stack", "reference"])
def test_a_row_of_tiny_entries_binds_as_the_same_row_at_unit_size(implementation):
    """A row 1e-170 e_z with box 0.1e-170: its squares underflow, and the numpy reference once took its length
    as 0 (out of reach of every level), dropped its box and refused every answer (SINGULAR for SCALED 0.2)."""
    levels = [(np.array([[1.0, 0.0, 0.0]]), np.array([0.5])), (np.array([[0.0, 0.0, 1.0]]), np.array([0.5]))]
    for size in (1.0, 1e-170):
        A, b = np.array([[0.0, 0.0, size]]), np.array([0.1 * size])
        result = implementation(levels, A, -b, b, options=SNSOptions())
        assert result.statuses == (SNSStatus.OK, SNSStatus.SCALED), size
        assert result.scales[1] == pytest.approx(0.2) and result.dq[2] == pytest.approx(0.1)


def test_a_conflicting_level_is_singular_and_the_level_above_keeps_its_task():
    J = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    A, b = np.eye(3), np.full(3, 1.0)
    conflict = (np.array([[1.0, 1.0, 0.0]]), np.array([-0.5]))  # wants x + y = -0.5 where level 1 gives 0.5
    free = (np.array([[0.0, 0.0, 1.0]]), np.array([0.3]))
    result = solve_stack([(J, np.array([0.2, 0.3])), conflict, free], A, -b, b)
    assert result.statuses == (SNSStatus.OK, SNSStatus.SINGULAR, SNSStatus.OK)
    assert result.scales == (1.0, 0.0, 1.0)
    np.testing.assert_allclose(result.dq, [0.2, 0.3, 0.3], atol=1e-15)


def test_a_posture_below_a_task_moves_only_in_its_null_space():
    J = np.array([[1.0, 1.0, 1.0]])
    A, b = np.eye(3), np.full(3, 1.0)
    posture = (np.eye(3), np.array([0.3, -0.3, 0.6]))
    result = solve_stack([(J, np.array([0.0])), posture], A, -b, b)
    np.testing.assert_allclose(J @ result.dq, [0.0], atol=1e-15)
    np.testing.assert_allclose(result.dq, posture[1] - posture[1].sum() / 3, atol=1e-15)  # its projection
    assert result.statuses[1] is SNSStatus.SINGULAR and result.scales[1] == 0.0


def test_the_null_space_rest_is_reached_where_every_level_leaves_freedom():
    J = np.array([[1.0, 0.0, 0.0]])
    A, b = np.eye(3), np.full(3, 1.0)
    rest = np.array([5.0, -0.4, 0.5])  # the first joint is the task's; the last two are free
    result = solve_stack([(J, np.array([0.2]))], A, -b, b, rest=rest)
    np.testing.assert_allclose(result.dq, [0.2, -0.4, 0.5], atol=1e-15)


def test_bad_levels_are_named():
    A, b = np.eye(2), np.ones(2)
    with pytest.raises(InputError, match=r"levels\[1\]\.xdot"):
        solve_stack([(np.eye(2), np.zeros(2)), (np.eye(2), np.array([np.nan, 0.0]))], A, -b, b)
    with pytest.raises(InputError, match=r"levels\[1\]\.J"):
        solve_stack([(np.eye(2), np.zeros(2)), (np.ones((1, 3)), np.zeros(1))], A, -b, b)
    with pytest.raises(InputError, match=r"levels\[1\]\.xdot.*1e\+150"):  # beyond LARGEST, as solve() refuses
        solve_stack([(np.eye(2), np.zeros(2)), (np.eye(2), np.array([1e150, 0.0]))], A, -b, b)
    with pytest.raises(TypeError, match="non-empty sequence"):
        solve_stack([], A, -b, b)
    with pytest.raises(TypeError, match=r"levels\[0\] must be a pair"):
        solve_stack([np.eye(2)], A, -b, b)


@needs_kernel
def test_the_c_stack_takes_the_references_decisions():
    """The C stack (``_entry.c``, ``_stack.c``) and the numpy reference (``stack.reference``) work in different
    bases of the same null spaces (Jacobi against LAPACK's SVD): they agree on each level's status and scale
    but where rounding tips a greedy decision (ties, ranks at the threshold), and both meet the LP oracle."""
    total = agreed = 0
    for seed in range(40 if not FULL else 200):
        for family in STACK_FAMILIES:
            problem, levels = make_stack(seed, family)
            if len(levels) == 1:
                continue
            for options in (SNSOptions(), SNSOptions(optimal=True)):
                fast = solve_stack(levels, problem.A, problem.b_min, problem.b_max, options=options)
                slow = stack.reference(stack._levels(levels, problem.A, problem.b_min, problem.b_max), options, None)
                total += 1
                same = [a == b or {a, b} <= set(MET) for a, b in zip(fast.statuses, slow.statuses, strict=True)]
                agreed += all(same) and np.allclose(fast.scales, slow.scales, rtol=0.0, atol=1e-6)
    assert agreed >= 0.97 * total, (agreed, total)


@needs_kernel
@pytest.mark.parametrize("with_rest", [False, True], ids=["plain", "rest"])
def test_where_no_row_binds_the_c_stack_gives_the_references_answer(with_rest):
    """Boxes twice as wide as the unbounded answer after each level: every level's solve ends at its first pass, which
    the C stack takes without solving (``unsaturated`` in ``_entry.c``). Its answer is the reference's: the
    same statuses and scales, ``dq`` to rounding."""
    compared = 0
    for seed in range(200 if FULL else 60):
        for family in ("plain", "rank_deficient", "crowded"):
            problem, levels = make_stack(seed, family)
            if len(levels) == 1 and not with_rest:
                continue
            A, n = problem.A, problem.A.shape[1]
            rest = np.random.default_rng(seed + 2).normal(size=n) if with_rest else None
            none = np.full(len(A), np.inf)
            answers = []  # the unbounded answer after each level: every one inside the boxes below
            for k in range(1, len(levels) + 1):
                last_rest = rest if k == len(levels) else None
                answers.append(stack.reference(stack._levels(levels[:k], A, -none, none), SNSOptions(), last_rest).dq)
            wide = 2.0 * np.abs(A @ np.array(answers).T).max(axis=1) + 1e-3
            for options in (SNSOptions(), SNSOptions(optimal=True)):
                fast = solve_stack(levels, A, -wide, wide, options=options, rest=rest)
                slow = stack.reference(stack._levels(levels, A, -wide, wide), options, rest)
                assert fast.statuses == slow.statuses, (seed, family)
                assert np.allclose(fast.scales, slow.scales, rtol=0.0, atol=1e-12), (seed, family)
                size = np.linalg.norm(slow.dq) + 1e-300
                assert np.linalg.norm(fast.dq - slow.dq) <= 1e-9 * size, (seed, family)
                assert fast.active == tuple(() for _ in levels) and fast.iterations == slow.iterations
                compared += 1
    assert compared >= 100


def test_rest_and_level_one_are_checked_when_rest_is_given():
    J, xdot = np.array([[1.0, 1.0, 0.0, 0.0]]), np.array([0.3])
    A, b = np.eye(4), np.ones(4)
    with pytest.raises(InputError, match="rest"):
        solve_stack([(J, xdot), (np.eye(4)[:1], np.zeros(1))], A, -b, b, rest=[np.nan, 0.0, 0.0, 0.0])
    with pytest.raises(InputError, match="NaN"):
        solve_stack([(np.array([[np.nan, 1.0, 0.0, 0.0]]), xdot)], A, -b, b, rest=np.zeros(4))
    with pytest.raises(InputError, match="b_min > b_max"):
        solve_stack([(J, xdot)], A, b, -b, rest=np.zeros(4))
    strided = (np.arange(8.0) * 0.1)[::2]  # not contiguous: converted
    result = solve_stack([(J, xdot)], A, -b, b, rest=strided)
    np.testing.assert_allclose(J @ result.dq, xdot, atol=1e-15)
    np.testing.assert_allclose(result.dq[2:], strided[2:], atol=1e-15)  # the free joints go to rest


@pytest.mark.parametrize("implementation", [solve_stack, reference_stack], ids=["solve_stack", "reference"])
def test_one_level_with_rest_in_boxes_that_do_not_meet_is_solves_infeasible_answer(implementation):
    J, xdot = np.array([[1.0, 0.0, 0.0, 0.0]]), np.array([0.5])
    A = np.array([[1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
    b_min, b_max = np.array([1.0, -3.0]), np.array([2.0, -2.0])  # x0 in [1, 2] and in [-3, -2]
    alone = sns_pin.solve(J, xdot, A, b_min, b_max)
    if implementation is reference_stack:
        result = stack.reference(stack._levels([(J, xdot)], A, b_min, b_max), SNSOptions(), np.zeros(4))
    else:
        result = solve_stack([(J, xdot)], A, b_min, b_max, rest=np.zeros(4))
    assert result.statuses == (SNSStatus.INFEASIBLE,) and alone.status is SNSStatus.INFEASIBLE
    assert result.max_violation == pytest.approx(alone.max_violation)
    np.testing.assert_array_equal(result.dq, alone.dq)


@pytest.mark.parametrize(
    ("where", "value", "argument"),
    [("J", 1e150, "levels[0].J"), ("A", np.inf, "A"), ("b_min", -1e300, "b_min")],
)
def test_level_ones_values_are_checked_as_solve_checks_them(where, value, argument):
    """Level 1 where no row binds is answered without its solve: its values still meet solve()'s scan (an
    infinity in a row of ``A`` without bounds, entries beyond 1e100)."""
    arrays = {"J": np.ones((1, 2)), "A": np.eye(2), "b_min": -np.ones(2), "b_max": np.ones(2)}
    if where == "A":  # row 1 without bounds: A dq = inf there is inside them
        arrays["b_min"][1], arrays["b_max"][1] = -np.inf, np.inf
    arrays[where][(1, 1) if where == "A" else 0] = value
    levels = [(arrays["J"], np.array([0.1])), (np.array([[1.0, -1.0]]), np.array([0.1]))]
    with pytest.raises(InputError, match=re.escape(argument)):
        solve_stack(levels, arrays["A"], arrays["b_min"], arrays["b_max"])


@pytest.mark.parametrize("optimal", [False, True], ids=["greedy", "optimal"])
def test_a_relaxed_level_minimises_its_own_error(optimal):
    """A level whose shifted boxes leave no scale is RELAXED: ``|J_k dq - xdot_k|`` is the least the boxes allow,
    the reference's (the C stack hands full-rank levels to their solve as they are, in their own metric)."""
    relaxed = 0
    for seed in range(300 if FULL else 80):
        problem, levels = make_stack(seed, "shifted")
        args = (levels, problem.A, problem.b_min, problem.b_max)
        options = SNSOptions(optimal=optimal)
        fast = solve_stack(*args, options=options)
        slow = stack.reference(stack._levels(*args), options, None)
        for k, (J, xdot) in enumerate(levels):
            if k and fast.statuses[k] is SNSStatus.RELAXED and slow.statuses[k] is SNSStatus.RELAXED:
                relaxed += 1
                error = [np.linalg.norm(J @ dq - xdot) for dq in (fast.dq, slow.dq)]
                assert error[0] <= error[1] + 1e-9 * (np.linalg.norm(xdot) + 1e-300), (seed, k, error)
                break
    assert relaxed >= 5


def test_a_damped_lower_level_is_damped():
    """Damping reads the singular values of each level's task: a full-rank level below level 1 keeps them."""
    J1, x1 = np.eye(1, 5), np.array([0.1])
    J2, x2 = np.array([[0.0, 1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 1e-3, 0.0, 0.0]]), np.array([0.1, 0.2])
    A, b, options = np.eye(5), 1e3 * np.ones(5), SNSOptions(damping=0.05)
    fast = solve_stack([(J1, x1), (J2, x2)], A, -b, b, options=options)
    slow = reference_stack([(J1, x1), (J2, x2)], A, -b, b, options=options)
    assert np.abs(fast.dq).max() < 1.0  # undamped, (J2 Z)^# x2 reaches 100
    np.testing.assert_allclose(fast.dq, slow.dq, rtol=1e-9, atol=1e-12)


def test_an_ill_conditioned_level_keeps_its_direction_to_rounding():
    """A level of condition number 1e6 where no row binds: its residual is rounding, not 1e6 times it."""
    rng = np.random.default_rng(3)
    n = 7
    U, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    V, _ = np.linalg.qr(rng.normal(size=(n, 3)))
    J2 = (U * np.geomspace(1.0, 1e-6, 3)) @ V.T
    levels = [(rng.normal(size=(2, n)), 0.1 * rng.normal(size=2)), (J2, 0.1 * rng.normal(size=3))]
    b = 1e12 * np.ones(n)
    result = solve_stack(levels, np.eye(n), -b, b)
    assert result.statuses[1] is SNSStatus.OK
    J, xdot = levels[1]
    assert np.linalg.norm(J @ result.dq - xdot) <= 1e-10 * np.linalg.norm(xdot)


def test_a_damped_level_keeps_the_status_solve_gives_it():
    options = SNSOptions(damping=0.1)
    J1, x1 = np.array([[1.0, 0.0, 0.0, 0.0], [1.0, 1e-4, 0.0, 0.0]]), np.array([0.3, 0.2])
    J2, x2 = np.array([[0.0, 0.0, 1.0, 0.0]]), np.array([0.1])
    A, b = np.eye(4), np.ones(4)
    alone = sns_pin.solve(J1, x1, A, -b, b, options=options)
    for implementation in (solve_stack, reference_stack):
        result = implementation([(J1, x1), (J2, x2)], A, -b, b, options=options)
        assert (result.statuses[0], result.scales[0]) == (alone.status, alone.scale)
        assert result.statuses[1] is SNSStatus.OK


@needs_kernel
def test_levels_changed_by_another_thread_during_a_call_are_safe():
    """The C stack holds its levels' arrays: the solves release the GIL on large problems, and another thread
    may change the list meanwhile."""
    import threading

    rng = np.random.default_rng(3)
    n, c = 60, 100
    A, b = rng.normal(size=(c, n)), np.full(c, 0.5)
    levels = [(rng.normal(size=(3, n)), rng.normal(size=3)) for _ in range(7)]
    done = threading.Event()

    def meddle():
        while not done.is_set():
            levels[int(rng.integers(len(levels)))] = (rng.normal(size=(3, n)), rng.normal(size=3))
            levels.append((rng.normal(size=(2, n)), rng.normal(size=2)))
            del levels[-1]

    thread = threading.Thread(target=meddle)
    thread.start()
    try:
        for _ in range(30):
            result = solve_stack(levels, A, -b, b)
            assert np.isfinite(result.dq).all()
    finally:
        done.set()
        thread.join()


@pytest.mark.parametrize("implementation", [solve_stack, reference_stack], ids=["solve_stack", "reference"])
@pytest.mark.parametrize(
    ("seed", "family"),
    [
        (75, "plain"),  # a row in the span of the levels above: its rounding once stopped level 3 at 0.41 of 0.51
        (5276, "locked"),  # such rows, pinned at 0: they once left level 3's shifted boxes empty (0.39 reachable)
    ],
)
def test_the_optimal_mode_reaches_the_lexicographic_optimum_where_rounding_once_stopped_it(
    seed, family, implementation
):
    problem, levels = make_stack(seed, family)
    result = implementation(levels, problem.A, problem.b_min, problem.b_max, options=SNSOptions(optimal=True))
    assert result.statuses[2] in MET and result.scales[2] > 0.3
    check_stack(problem, levels, result, optimal=True)


@pytest.mark.parametrize("implementation", [solve_stack, reference_stack], ids=["solve_stack", "reference"])
@pytest.mark.parametrize("optimal", [False, True], ids=["greedy", "optimal"])
def test_a_pinned_row_that_rounding_leaves_empty_does_not_cost_a_level_its_motion(optimal, implementation):
    """Level 3 of this stack gets the closest motion the boxes allow (RELAXED); without the last try that widens
    the rows pinned to a value by their tolerance, its shifted boxes were empty and it kept no motion."""
    problem, levels = make_stack(1266, "locked")
    options = SNSOptions(optimal=optimal)
    result = implementation(levels, problem.A, problem.b_min, problem.b_max, options=options)
    assert result.statuses[2] is SNSStatus.RELAXED
    check_stack(problem, levels, result, optimal)
