"""The C entry of ``sns_pin.solve`` (``sns_pin/solver/_entry.c``) against numba's dispatcher: the same kernel,
so the same answers to the bit, with the same types; whatever it does not take goes the general way."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

from sns_pin import InputError, SNSResult, SNSStatus, solve
from sns_pin.solver import kernel, sns
from sns_pin.solver.result import DEFAULT_OPTIONS
from tests.problems import FAMILIES, make_problem

needs_entry = pytest.mark.skipif(not sns.C_ENTRY, reason="the C entry was not built (no C compiler at install)")


def test_the_c_entry_was_built_where_it_is_required():
    # CI sets SNS_PIN_REQUIRE_EXTENSION=1: a build that failed quietly (optional=True) fails here.
    if os.environ.get("SNS_PIN_REQUIRE_EXTENSION") != "1":
        pytest.skip("SNS_PIN_REQUIRE_EXTENSION is not set")
    assert sns.C_ENTRY


def assert_identical(fast: SNSResult, slow: SNSResult):
    assert type(fast) is SNSResult and type(slow) is SNSResult
    np.testing.assert_array_equal(fast.dq, slow.dq)
    assert fast.dq.dtype == np.float64 and fast.dq.shape == slow.dq.shape
    assert not fast.dq.flags.writeable
    assert fast.status is slow.status
    for name in ("scale", "active", "iterations", "task_rank", "max_violation", "task_residual"):
        a, b = getattr(fast, name), getattr(slow, name)
        assert a == b and type(a) is type(b), name
    assert all(type(row) is int for row in fast.active)


@needs_entry
@pytest.mark.parametrize("family", FAMILIES)
def test_the_c_entry_gives_numbas_answers_to_the_bit(family):
    for seed in range(60):
        p = make_problem(seed, family)
        args = (p.J, p.xdot, p.A, p.b_min, p.b_max)
        result = sns._c_solve(*args, 1e-10, 1e-10, 1e-7)
        assert result is not None  # the problems are plain arrays: the C entry takes them
        assert result.dq.flags.owndata  # dq is the C entry's own array, not a view of numba's
        assert_identical(result, sns._through_numba(*args, DEFAULT_OPTIONS))


@needs_entry
def test_the_c_entry_takes_the_options():
    p = make_problem(4, FAMILIES[0])
    options = sns.SNSOptions(bound_tol=1e-3, rank_tol=1e-6, dependence_tol=1e-4)
    args = (p.J, p.xdot, p.A, p.b_min, p.b_max)
    assert_identical(solve(*args, options=options), sns._through_numba(*args, options))


@needs_entry
def test_more_rows_than_the_report_keeps_on_the_stack():
    # 240 rows: the report (HEADER + c entries) no longer fits the entry's 128 on the stack.
    rng = np.random.default_rng(0)
    J, xdot = rng.standard_normal((5, 6)), rng.standard_normal(5)
    A = np.vstack([np.eye(6)] * 20 + [rng.standard_normal((120, 6))])
    b = np.full(len(A), 0.01)
    result = sns._c_solve(J, xdot, A, -b, b, 1e-10, 1e-10, 1e-7)
    assert result is not None and result.status is SNSStatus.SCALED and result.active
    assert_identical(result, sns._through_numba(J, xdot, A, -b, b, DEFAULT_OPTIONS))


@needs_entry
def test_no_constraint_rows_go_through_the_c_entry():
    p = make_problem(5, FAMILIES[0])
    args = (p.J, p.xdot, np.zeros((0, p.J.shape[1])), np.zeros(0), np.zeros(0))
    result = sns._c_solve(*args, 1e-10, 1e-10, 1e-7)
    assert result is not None and result.status is SNSStatus.OK and result.active == ()
    assert_identical(result, sns._through_numba(*args, DEFAULT_OPTIONS))


def _variants():
    """Arguments the C entry does not take (it returns None), with what ``solve`` must make of them."""
    p = make_problem(7, FAMILIES[0])
    plain = [p.J, p.xdot, p.A, p.b_min, p.b_max]
    fortran = [np.asfortranarray(p.J), *plain[1:]]
    swapped = [p.J.astype(">f8"), *plain[1:]]
    as_list = [p.J.tolist(), *plain[1:]]
    unaligned_buffer = np.zeros(p.xdot.size * 8 + 1, dtype=np.uint8)[1:].view(np.float64)
    unaligned_buffer[:] = p.xdot
    unaligned = [p.J, unaligned_buffer, *plain[2:]]
    strided = [p.J, np.repeat(p.xdot, 2)[::2], *plain[2:]]
    return {"fortran": fortran, "byte-swapped": swapped, "list": as_list, "unaligned": unaligned, "strided": strided}


@needs_entry
@pytest.mark.parametrize("name", list(_variants()))
def test_arrays_the_c_entry_does_not_take_go_the_general_way(name):
    args = _variants()[name]
    assert sns._c_solve(*args, 1e-10, 1e-10, 1e-7) is None
    expected = sns._through_numba(*[np.ascontiguousarray(a, dtype=np.float64) for a in args], DEFAULT_OPTIONS)
    assert_identical(solve(*args), expected)


@needs_entry
@pytest.mark.parametrize(
    ("change", "argument"),
    [
        (lambda a: a.__setitem__(1, np.full(4, np.nan)), "xdot"),  # a value fault
        (lambda a: a.__setitem__(1, np.zeros(5)), "xdot"),  # a shape that does not match J
        (lambda a: a.__setitem__(4, a[4][:-1]), "b_max"),
        (lambda a: a.__setitem__(0, np.zeros((0, 3))), "J"),  # no task rows
    ],
)
def test_inputs_the_c_entry_refuses_are_named_by_the_general_path(change, argument):
    J = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0]])
    args = [J, np.ones(4), np.eye(3), -np.ones(3), np.ones(3)]
    change(args)
    assert sns._c_solve(*args, 1e-10, 1e-10, 1e-7) is None
    with pytest.raises(InputError, match=argument):
        solve(*args)


@needs_entry
def test_a_tolerance_that_is_not_a_number_is_a_type_error():
    p = make_problem(1, FAMILIES[0])
    with pytest.raises(TypeError):
        sns._c_solve(p.J, p.xdot, p.A, p.b_min, p.b_max, "1e-10", 1e-10, 1e-7)
    with pytest.raises(TypeError):
        sns._c_solve(p.J, p.xdot, p.A, p.b_min, p.b_max)


@needs_entry
def test_bind_refuses_a_report_layout_it_was_not_built_for():
    with pytest.raises(ValueError, match="layout"):
        sns._entry.bind(kernel.solve_entry.address, SNSResult, tuple(SNSStatus), kernel.HEADER + 1, kernel.FLOATS)
    with pytest.raises(TypeError, match="tuple subclass"):
        sns._entry.bind(kernel.solve_entry.address, dict, tuple(SNSStatus), kernel.HEADER, kernel.FLOATS)
    solve(*(lambda p: (p.J, p.xdot, p.A, p.b_min, p.b_max))(make_problem(2, FAMILIES[0])))  # still bound


@needs_entry
def test_the_c_entry_keeps_no_references():
    p = make_problem(3, "near_limit" if "near_limit" in FAMILIES else FAMILIES[0])
    args = (p.J, p.xdot, p.A, p.b_min, p.b_max)
    counts = [sys.getrefcount(x) for x in (*args, *SNSStatus)]
    for _ in range(2000):
        result = solve(*args)
    del result
    assert [sys.getrefcount(x) for x in (*args, *SNSStatus)] == counts
