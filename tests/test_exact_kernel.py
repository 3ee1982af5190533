"""The C exact solve (``_exact.c``) against its numpy specification (``sns_pin.solver.exact``).

On every family, in both modes wherever the exact solve runs (``SNSOptions(optimal=True)``, or a greedy
answer that is INFEASIBLE or misses the direction), ``sns_pin.solve`` (the kernel, then the C exact solve)
and ``exact.solve`` started from the numpy loop's answer (``reference.greedy``) agree: same status, the
scale to 1e-10 relative, ``dq`` to 1e-9 relative, multipliers where the numpy ones exist, and the C
multipliers' certificate holds. The two need not agree to the bit, nor on the working rows where the
problem is degenerate (the multipliers, and so the limiting rows, are then not unique); one may certify
the greedy answer where the other finishes it with the active-set method (their rank tests differ at
the threshold), and the greedy answer sits within 1e-10 of its bounds, not on them.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sns_pin import SNSOptions, certificate, solve
from sns_pin.solver import exact, reference
from tests.problems import BOX_FAMILIES, FAMILIES, USER_FAMILIES, Problem, make_problem, needs_kernel

pytestmark = needs_kernel  # without the C kernel, solve is the numpy exact solve itself

SEEDS = range(150)
MODES = {"greedy": SNSOptions(), "optimal": SNSOptions(optimal=True)}
SCALE_TOL = 1e-10
DQ_TOL = 1e-9


def _compare(problem, options) -> tuple[float, float] | None:
    """The differences (scale, dq) as fractions of their tolerances; None where the exact solve does not run."""
    args = (problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max)
    greedy = reference.greedy(*args, options)
    expected = exact.finished(greedy, args, options)
    if expected is greedy:
        return None
    got = solve(*args, options=options)
    assert got.status is expected.status
    assert got.task_rank == expected.task_rank
    scale = abs(got.scale - expected.scale) / (SCALE_TOL * abs(expected.scale) + 1e-15)
    dq = np.linalg.norm(got.dq - expected.dq) / (DQ_TOL * np.linalg.norm(expected.dq) + 1e-15 * got.dq.size)
    assert scale <= 1.0 and dq <= 1.0, (got.scale, expected.scale, got.dq, expected.dq)
    assert not got.dq.flags.writeable
    assert (got.multipliers is None) == (expected.multipliers is None)
    if got.multipliers is not None:
        proof = certificate(got, *args)
        assert proof.holds(1e-7), proof
        assert got.multipliers.scale_bound == expected.multipliers.scale_bound
    return scale, dq


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("family", FAMILIES + USER_FAMILIES + BOX_FAMILIES)
def test_the_c_exact_solve_agrees_with_the_numpy_one(family, mode):
    ran = [d for d in (_compare(make_problem(seed, family), MODES[mode]) for seed in SEEDS) if d is not None]
    if mode == "optimal":
        assert len(ran) == len(SEEDS)


#: Problems on which a change to the C exact solve once left the numpy one (their "why"), from a review.
REVIEWED = json.loads((Path(__file__).parent / "data" / "exact_review_problems.json").read_text())


@pytest.mark.parametrize("name", REVIEWED)
def test_problems_a_review_found_are_solved_as_numpy_solves_them(name):
    case = REVIEWED[name]
    problem = Problem(name, *(np.array(case[key]) for key in ("J", "xdot", "A", "b_min", "b_max")))
    assert _compare(problem, MODES["optimal"]) is not None, case["why"]


def test_converted_arguments_are_finished_in_c_too():
    p = make_problem(3, "tight")
    options = SNSOptions(optimal=True)
    expected = solve(p.J, p.xdot, p.A, p.b_min, p.b_max, options=options)
    got = solve(p.J.tolist(), p.xdot.tolist(), p.A.tolist(), p.b_min.tolist(), p.b_max.tolist(), options=options)
    assert got.status is expected.status and got.scale == expected.scale
    np.testing.assert_array_equal(got.dq, expected.dq)
    np.testing.assert_array_equal(got.multipliers.flat, expected.multipliers.flat)
    assert got.multipliers.tasks == expected.multipliers.tasks
