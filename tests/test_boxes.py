"""Boxes that need not contain 0: the three cases of the box set, against LP and QP oracles.

On shifted boxes (0 outside 0-30% of them, by up to their width), near-empty boxes and boxes that
meet only on a face (``BOX_FAMILIES`` of ``tests/problems.py``), plus the families of the greedy mode
whose boxes exclude 0, in both modes:

- some ``s`` in [0, 1] keeps the direction (the LP is feasible): OK, SCALED or SINGULAR, every bound
  holds, ``J dq = s xdot``; ``s <= s*`` (greedy) or ``s = s*`` (optimal);
- the boxes intersect but no scale keeps the direction: RELAXED, every bound holds, and
  ``|J dq - xdot|`` is the smallest the boxes allow (quadprog);
- the boxes do not intersect: INFEASIBLE, and the largest violation is the smallest possible (HiGHS).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sns_pin import SNSOptions, SNSStatus, solve
from tests.conftest import FULL
from tests.problems import (
    BOX_FAMILIES,
    TEST_TOL,
    Problem,
    bound_tolerance,
    box_violation,
    lp_scale,
    make_problem,
    qp_closest,
)

SEEDS = range(1000 if FULL else 80)
MODES = {"greedy": SNSOptions(), "optimal": SNSOptions(optimal=True)}


def _check(problem, options, seen: dict) -> None:
    result = solve(problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max, options=options)
    assert np.isfinite(result.dq).all() and 0.0 <= result.scale <= 1.0
    assert np.isfinite(result.max_violation) and np.isfinite(result.task_residual)
    seen[result.status] = seen.get(result.status, 0) + 1
    a_dot = problem.A @ result.dq
    excess = np.maximum(problem.b_min - a_dot, a_dot - problem.b_max)
    rounding = 1e-13 * (1.0 + np.abs(problem.A).max(initial=0.0) * np.abs(result.dq).sum())
    assert result.max_violation == pytest.approx(max(excess.max(initial=0.0), 0.0), rel=1e-9, abs=rounding)
    tol = bound_tolerance(problem, dq=result.dq)
    s_lp = lp_scale(problem, tight=True)
    if result.status is SNSStatus.INFEASIBLE:
        best = box_violation(problem)
        assert best > 0.0, "the boxes intersect: INFEASIBLE is wrong"
        assert result.max_violation <= best * (1 + 1e-8) + 1e-12, (result.max_violation, best)
        return
    assert np.all(excess <= tol), "a bound is broken outside INFEASIBLE"
    if result.status is SNSStatus.RELAXED:
        assert s_lp is None or lp_scale(problem) is None, "a scale keeps the direction: RELAXED is wrong"
        oracle = qp_closest(problem)
        assert oracle is not None
        best = np.linalg.norm(problem.J @ oracle - problem.xdot)
        assert result.task_residual == pytest.approx(np.linalg.norm(problem.J @ result.dq - problem.xdot))
        assert result.task_residual <= best * (1 + 1e-7) + 1e-12, (result.task_residual, best)
        return
    assert s_lp is not None, "no scale keeps the direction, yet the status is " + result.status.value
    size = max(np.linalg.norm(result.scale * problem.xdot), np.linalg.norm(problem.J, 2) * np.linalg.norm(result.dq))
    if result.status is not SNSStatus.SINGULAR:
        assert np.linalg.norm(problem.J @ result.dq - result.scale * problem.xdot) <= TEST_TOL * size + 1e-300
    if options.optimal and result.status is not SNSStatus.SINGULAR:
        assert abs(result.scale - s_lp) <= 1e-9 * s_lp + 1e-9
    else:
        assert result.scale <= s_lp + 1e-9


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("family", BOX_FAMILIES + ("zero_outside",))
def test_every_box_case_against_the_oracles(family, mode):
    seen: dict = {}
    for seed in SEEDS:
        _check(make_problem(seed, family), MODES[mode], seen)
    if family != "zero_outside":
        assert len(seen) >= 2, seen  # the family reaches more than one case


def test_the_box_families_reach_all_three_cases():
    seen: dict = {}
    for family in BOX_FAMILIES:
        for seed in SEEDS:
            p = make_problem(seed, family)
            seen[solve(p.J, p.xdot, p.A, p.b_min, p.b_max).status] = True
    assert {SNSStatus.SCALED, SNSStatus.RELAXED, SNSStatus.INFEASIBLE} <= set(seen), seen


@pytest.mark.parametrize("solver", ["C", "numpy reference"])
@pytest.mark.parametrize("mode", MODES)
def test_boxes_apart_by_their_tolerance_are_not_empty(solver, mode):
    """Two copies of a row with boxes ``[0.5, 2]`` and ``[-1, 0.5 - gap]``: apart by the bound tolerance they
    still meet to it (RELAXED, every bound held to it); apart by 1e-3 they are empty (INFEASIBLE). The exact
    solve skips the widened phase 0 only where the distance is beyond what widening can close: doing so
    always turns the first into INFEASIBLE."""
    from sns_pin.solver import reference

    run = solve if solver == "C" else reference.solve
    rng = np.random.default_rng(0)
    J, xdot, a = rng.normal(size=(2, 4)), np.array([0.3, -0.2]), rng.normal(size=4)
    A = np.vstack([np.eye(4), a, a])
    tol = MODES[mode].bound_tol
    for gap, expected in ((tol, SNSStatus.RELAXED), (1e-3, SNSStatus.INFEASIBLE)):
        b_min, b_max = np.array([-1.0, -1, -1, -1, 0.5, -1]), np.array([1.0, 1, 1, 1, 2, 0.5 - gap])
        result = run(J, xdot, A, b_min, b_max, options=MODES[mode])
        assert result.status is expected, (gap, result.status)
        if expected is SNSStatus.RELAXED:
            assert result.max_violation <= tol


#: Boxes that meet, where phase 0 ends a rounding's distance above 0 (equality rows, rows dependent at a
#: vertex) or measures it in rows' units that span many orders: from an adversarial review's generator
#: (``benchmarks/promise_audit.py``), each once answered INFEASIBLE (their "why").
MEETING = json.loads((Path(__file__).parent / "data" / "meeting_boxes.json").read_text())


@pytest.mark.parametrize("solver", ["C", "numpy reference"])
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", MEETING)
def test_boxes_that_meet_are_not_called_empty(name, mode, solver):
    """Phase 0's distance is none below what its steps resolve (``exact.RESOLVED`` of ``|(z, t)|``) where that
    leaves every row within its slack, and rows whose lengths spread beyond ``exact.SPREAD`` are measured per
    unit row first: with neither, these were INFEASIBLE. Every bound holds (HiGHS: the boxes meet)."""
    from sns_pin.solver import reference

    case = MEETING[name]
    problem = Problem(name, *(np.array(case[key], dtype=float) for key in ("J", "xdot", "A", "b_min", "b_max")))
    assert box_violation(problem) <= 0.0, "HiGHS finds a point in every box"
    run = solve if solver == "C" else reference.solve
    result = run(problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max, options=MODES[mode])
    assert result.status is not SNSStatus.INFEASIBLE, case["why"]
    a_dot = problem.A @ result.dq
    assert np.all(np.maximum(problem.b_min - a_dot, a_dot - problem.b_max) <= bound_tolerance(problem, dq=result.dq))
