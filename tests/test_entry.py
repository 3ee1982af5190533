"""The C entry of ``sns_pin.solve`` (``sns_pin/solver/_entry.c``): the result it builds, what it refuses
(converted or named by the general path), the kernel's value scan against numpy's, and its final check."""

from __future__ import annotations

import os
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from sns_pin import InputError, SNSOptions, SNSResult, SNSStatus, solve
from sns_pin.solver import numerics, reference, sns
from sns_pin.solver.result import DEFAULT_OPTIONS, Multipliers
from tests.problems import FAMILIES, make_problem, needs_kernel

#: The settings solve_arrays takes: the three tolerances and the damping.
TOLERANCES = (
    DEFAULT_OPTIONS.bound_tol,
    DEFAULT_OPTIONS.rank_tol,
    DEFAULT_OPTIONS.dependence_tol,
    DEFAULT_OPTIONS.damping,
)


def test_the_c_kernel_was_built_where_it_is_required():
    # CI sets SNS_PIN_REQUIRE_EXTENSION=1: a build that failed quietly (optional=True) fails here.
    if os.environ.get("SNS_PIN_REQUIRE_EXTENSION") != "1":
        pytest.skip("SNS_PIN_REQUIRE_EXTENSION is not set")
    from sns_pin.constraints.assembly import C_ASSEMBLY

    assert sns.C_KERNEL and C_ASSEMBLY


def assert_identical(fast: SNSResult, slow: SNSResult):
    assert type(fast) is SNSResult and type(slow) is SNSResult
    np.testing.assert_array_equal(fast.dq, slow.dq)
    assert fast.dq.dtype == np.float64 and fast.dq.shape == slow.dq.shape
    assert not fast.dq.flags.writeable
    assert fast.status is slow.status
    for name in ("scale", "active", "iterations", "task_rank", "max_violation", "task_residual", "limiting"):
        a, b = getattr(fast, name), getattr(slow, name)
        assert a == b and type(a) is type(b), name


def assert_close(fast: SNSResult, slow: SNSResult):
    """Same decisions as the reference, values to 1e-9 (the kernel's promise, tests/test_kernel.py)."""
    assert (fast.status, fast.active, fast.iterations, fast.task_rank) == (
        slow.status,
        slow.active,
        slow.iterations,
        slow.task_rank,
    )
    np.testing.assert_allclose(fast.dq, slow.dq, rtol=0.0, atol=1e-9)
    assert fast.scale == pytest.approx(slow.scale, abs=1e-9)


@needs_kernel
@pytest.mark.parametrize("family", FAMILIES)
def test_the_c_entry_builds_the_result_of_the_reference_types(family):
    for seed in range(60):
        p = make_problem(seed, family)
        result = sns._c_solve(p.J, p.xdot, p.A, p.b_min, p.b_max, *TOLERANCES)
        assert type(result) is SNSResult  # the problems are plain arrays: the C entry takes them
        slow = reference.solve(p.J, p.xdot, p.A, p.b_min, p.b_max)
        assert result.dq.flags.owndata and not result.dq.flags.writeable
        assert result.dq.dtype == np.float64 and result.dq.shape == slow.dq.shape
        assert result.status in SNSStatus
        for name in ("scale", "active", "iterations", "task_rank", "max_violation", "task_residual", "limiting"):
            assert type(getattr(result, name)) is type(getattr(slow, name)), name
        assert all(type(row) is int for row in result.active)


# For each tolerance, a problem whose answer it decides: (options, arguments, (status, active) by default,
# (status, active) with the options).
DECIDED_BY = {
    "bound_tol": (  # joint 0 asked for 1e-4 beyond its box
        SNSOptions(bound_tol=1e-3),
        ([[1.0, 0.0]], [1.0001], np.eye(2), [-1.0, -1.0], [1.0, 1.0]),
        (SNSStatus.SCALED, ()),
        (SNSStatus.OK, ()),
    ),
    "rank_tol": (  # singular values 1 and 1e-11: rank 1 by default, 2 with rank_tol 1e-12
        SNSOptions(rank_tol=1e-12),
        ([[1.0, 0.0], [0.0, 1e-11]], [0.1, 1.0], np.eye(2), [-1.0, -1.0], [1.0, 1.0]),
        (SNSStatus.SINGULAR, ()),
        (SNSStatus.SCALED, ()),
    ),
    "dependence_tol": (  # row 1 is row 0 to 1e-6: saturated by default, a conflict (E11) at 1e-4
        SNSOptions(dependence_tol=1e-4),
        ([[1.0, 1.0, 1.0]], [3.0], [[1.0, -1e-6, 0.0], [1.0, 0.0, 0.0]], [-0.5, -0.5000006], [0.5, 0.5000006]),
        (SNSStatus.OK, (0, 1)),
        (SNSStatus.SCALED, (0,)),
    ),
}


@needs_kernel
@pytest.mark.parametrize("name", DECIDED_BY)
def test_the_c_entry_takes_each_option(name):
    options, args, by_default, with_options = DECIDED_BY[name]
    default, chosen = solve(*args), solve(*args, options=options)
    assert (default.status, default.active) == by_default
    assert (chosen.status, chosen.active) == with_options
    assert_close(chosen, reference.solve(*args, options=options))


@needs_kernel
def test_more_rows_than_the_entry_keeps_on_the_stack():
    # 240 rows: the active rows no longer fit the entry's 128 on the stack.
    rng = np.random.default_rng(0)
    J, xdot = rng.standard_normal((5, 6)), rng.standard_normal(5)
    A = np.vstack([np.eye(6)] * 20 + [rng.standard_normal((120, 6))])
    b = np.full(len(A), 0.01)
    result = sns._c_solve(J, xdot, A, -b, b, *TOLERANCES)
    assert type(result) is SNSResult and result.status is SNSStatus.SCALED and result.active
    assert_close(result, reference.solve(J, xdot, A, -b, b))


@needs_kernel
def test_work_arrays_beyond_the_stack_come_from_the_heap():
    # n = 60: Zt alone (3600 floats) exceeds the kernel's 4096 on the stack with the rest.
    p = make_problem(0, "plain")
    rng = np.random.default_rng(1)
    J = rng.standard_normal((6, 60))
    A = np.vstack([np.eye(60), rng.standard_normal((20, 60))])
    b = np.full(len(A), 0.05)
    xdot = rng.standard_normal(6)
    assert_close(sns._c_solve(J, xdot, A, -b, b, *TOLERANCES), reference.solve(J, xdot, A, -b, b))
    # and a small problem after it is back on the stack
    assert_close(solve(p.J, p.xdot, p.A, p.b_min, p.b_max), reference.solve(p.J, p.xdot, p.A, p.b_min, p.b_max))


def _overcommits() -> bool:
    """Whether this Linux hands out any allocation (vm.overcommit_memory = 1): then malloc never fails."""
    try:
        return Path("/proc/sys/vm/overcommit_memory").read_text().strip() == "1"
    except OSError:
        return False


@needs_kernel
@pytest.mark.skipif(_overcommits(), reason="malloc never fails here")
def test_work_arrays_that_cannot_be_allocated_are_a_memory_error():
    n = 200_000  # Zt alone: 320 GB
    with pytest.raises(MemoryError):
        solve(np.ones((1, n)), [1.0], np.zeros((0, n)), [], [])


@needs_kernel
def test_a_work_size_beyond_what_int64_counts_is_a_memory_error():
    # Found by review: with m = 2^31, 2 m^2 wrapped negative and the solve wrote past its stack buffer.
    # Refused before any allocation, so it holds where malloc never fails too.
    m = 2**31
    try:
        J, xdot = np.zeros((m, 1)), np.zeros(m)  # 32 GB of untouched zero pages, no RAM
    except MemoryError:
        pytest.skip("this machine does not hand out 32 GB of address space")
    with pytest.raises(MemoryError):
        solve(J, xdot, np.zeros((0, 1)), [], [])


@needs_kernel
@pytest.mark.parametrize("tolerance", [-1.0, 0.0, 1.0, np.nan, np.inf])
def test_the_c_entry_refuses_tolerances_outside_0_1(tolerance):
    # Found by review: a negative dependence_tol let a pass with no free direction left saturate a row
    # through a basis row past the end of Zt; a NaN rank_tol returned OK for dq = 0.
    p = make_problem(0, "plain")
    for position in range(3):
        tolerances = list(TOLERANCES)
        tolerances[position] = tolerance
        with pytest.raises(ValueError, match="must be a number in"):
            sns._c_solve(p.J, p.xdot, p.A, p.b_min, p.b_max, *tolerances)


@needs_kernel
def test_no_constraint_rows_go_through_the_c_entry():
    p = make_problem(5, FAMILIES[0])
    args = (p.J, p.xdot, np.zeros((0, p.J.shape[1])), np.zeros(0), np.zeros(0))
    result = sns._c_solve(*args, *TOLERANCES)
    assert type(result) is SNSResult and result.status is SNSStatus.OK and result.active == ()
    assert_close(result, reference.solve(*args))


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


@needs_kernel
@pytest.mark.parametrize("name", list(_variants()))
def test_arrays_the_c_entry_does_not_take_are_converted(name):
    args = _variants()[name]
    assert sns._c_solve(*args, *TOLERANCES) is None
    expected = sns._c_solve(*[np.require(a, np.float64, ("C", "A")) for a in args], *TOLERANCES)
    assert_identical(solve(*args), expected)


@needs_kernel
@pytest.mark.parametrize(
    ("change", "argument", "refused"),
    [
        (lambda a: a.__setitem__(1, np.full(4, np.nan)), "xdot", (numerics.NAN, 1, 0)),  # a value fault
        (lambda a: a.__setitem__(3, np.array([-1.0, 2.0, -1.0])), "b_min", (numerics.EMPTY_BOX, 3, 1)),
        (lambda a: a.__setitem__(1, np.zeros(5)), "xdot", None),  # a shape that does not match J
        (lambda a: a.__setitem__(4, a[4][:-1]), "b_max", None),
        (lambda a: a.__setitem__(0, np.zeros((0, 3))), "J", None),  # no task rows
    ],
)
def test_inputs_the_c_entry_refuses_are_named_by_the_general_path(change, argument, refused):
    J = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0]])
    args = [J, np.ones(4), np.eye(3), -np.ones(3), np.ones(3)]
    change(args)
    assert sns._c_solve(*args, *TOLERANCES) == refused  # None: shapes, for the general path to name
    with pytest.raises(InputError, match=f"^{argument}:") as error:
        solve(*args)
    assert error.value.argument == argument


def _faulty(rng) -> list[np.ndarray]:
    """A small problem with a few entries set to NaN, infinities, huge values or crossed boxes."""
    m, n, c = rng.integers(1, 4), rng.integers(1, 5), rng.integers(0, 5)
    arrays = [rng.standard_normal((m, n)), rng.standard_normal(m), rng.standard_normal((c, n))]
    low = -rng.uniform(0.0, 1.0, c)
    arrays += [low, -low]
    specials = (np.nan, np.inf, -np.inf, 1e101, -1e150, 1e100, 0.5)
    for _ in range(rng.integers(0, 4)):
        target = arrays[rng.integers(0, 5)]
        if target.size:
            target.flat[rng.integers(0, target.size)] = specials[rng.integers(0, len(specials))]
    return arrays


@needs_kernel
def test_the_kernels_value_scan_is_numpys():
    rng = np.random.default_rng(11)
    faults = set()
    for _ in range(3000):
        arrays = _faulty(rng)
        expected = numerics.value_fault(*arrays)
        got = sns._c_solve(*arrays, *TOLERANCES)
        if expected[0]:
            assert got == expected, arrays
            faults.add(expected[0])
        else:
            assert type(got) is SNSResult, arrays
    assert faults == {numerics.NAN, numerics.TOO_LARGE, numerics.INFINITE, numerics.POSINF_MIN,
                      numerics.NEGINF_MAX, numerics.EMPTY_BOX}  # fmt: skip


@needs_kernel
def test_the_final_check_accepts_a_velocity_inside_and_measures_the_violation():
    A = np.array([[1.0, 0.0], [1.0, 1.0]])
    b_min, b_max, tol = np.array([-1.0, -1.0]), np.array([1.0, 1.0]), np.zeros(2)
    assert sns._entry.inside(A, np.array([0.5, 0.25]), b_min, b_max, tol) == (True, 0.0)
    inside, violation = sns._entry.inside(A, np.array([0.5, 0.75]), b_min, b_max, tol)
    assert not inside and violation == pytest.approx(0.25)
    assert sns._entry.inside(A, np.array([0.5, 0.75]), b_min, b_max, np.array([0.0, 0.3]))[0]  # within tol
    with pytest.raises(ValueError, match="inside"):
        sns._entry.inside(A, np.zeros(3), b_min, b_max, tol)


@needs_kernel
def test_a_tolerance_that_is_not_a_number_is_a_type_error():
    p = make_problem(1, FAMILIES[0])
    with pytest.raises(TypeError):
        sns._c_solve(p.J, p.xdot, p.A, p.b_min, p.b_max, "1e-10", 1e-10, 1e-7)
    with pytest.raises(TypeError):
        sns._c_solve(p.J, p.xdot, p.A, p.b_min, p.b_max)


@needs_kernel
def test_bind_refuses_what_it_cannot_build_results_from():
    bound = (SNSResult, Multipliers, tuple(SNSStatus), SNSOptions, DEFAULT_OPTIONS, sns._refused, "doc")
    with pytest.raises(TypeError, match="tuple subclasses"):
        sns._entry.bind(dict, *bound[1:])
    with pytest.raises(TypeError, match="tuple subclasses"):
        sns._entry.bind(SNSResult, dict, *bound[2:])
    with pytest.raises(ValueError, match="status"):
        sns._entry.bind(*bound[:2], tuple(SNSStatus)[:4], *bound[3:])
    with pytest.raises(TypeError, match="default options and a callable"):
        sns._entry.bind(*bound[:4], SNSOptions, *bound[5:])
    with pytest.raises(TypeError, match="default options and a callable"):
        sns._entry.bind(*bound[:5], None, "doc")
    p = make_problem(2, FAMILIES[0])
    assert type(solve(p.J, p.xdot, p.A, p.b_min, p.b_max)) is SNSResult  # still bound


def _solver_module_without_the_kernel(monkeypatch):
    """A fresh copy of sns_pin.solver.sns, loaded as where the extension was not built."""
    import importlib.util

    import sns_pin.solver

    monkeypatch.delattr(sns_pin.solver, "_entry")
    monkeypatch.setitem(sys.modules, "sns_pin.solver._entry", None)  # the import fails, as without the build
    spec = importlib.util.spec_from_file_location("sns_without_kernel", sns.__file__)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_without_the_kernel_solve_is_the_reference(monkeypatch):
    p = make_problem(2, "near_limit")
    args = (p.J, p.xdot, p.A, p.b_min, p.b_max)
    expected = reference.solve(*args)
    fallback = _solver_module_without_the_kernel(monkeypatch)
    assert not fallback.C_KERNEL and fallback.KERNEL_BUILD is None
    for result in (fallback.solve(*args), fallback.solve(*args, options=None)):
        np.testing.assert_array_equal(result.dq, expected.dq)
        assert (result.status, result.active, result.scale) == (expected.status, expected.active, expected.scale)
    with pytest.raises(InputError, match="^xdot:"):
        fallback.solve(p.J, np.full_like(p.xdot, np.nan), p.A, p.b_min, p.b_max)
    with pytest.raises(TypeError, match="options must be an SNSOptions or None, got 3"):
        fallback.solve(*args, options=3)


@needs_kernel
def test_solve_is_the_c_entry_with_the_signature_and_doc_of_the_python_one(monkeypatch):
    import inspect

    assert type(solve).__name__ == "builtin_function_or_method"  # no Python frame before the kernel
    assert (solve.__name__, solve.__module__) == ("solve", "sns_pin.solver.sns")
    fallback = _solver_module_without_the_kernel(monkeypatch)

    def parameters(function):
        return [(p.name, p.kind, p.default) for p in inspect.signature(function).parameters.values()]

    assert parameters(solve) == parameters(fallback.solve)
    assert solve.__doc__ == fallback.solve.__doc__ == sns.SOLVE_DOC


@needs_kernel
def test_solve_takes_its_arguments_as_a_def_of_its_signature_would():
    p = make_problem(4, "near_limit")
    args = (p.J, p.xdot, p.A, p.b_min, p.b_max)
    expected = solve(*args)
    names = ("J", "xdot", "A", "b_min", "b_max")
    options = SNSOptions(bound_tol=1e-9)
    for result in (
        solve(**dict(zip(names, args, strict=True))),
        solve(*args[:2], **dict(zip(names[2:], args[2:], strict=True))),
        solve(*args, options=None),
        solve(*args, options=DEFAULT_OPTIONS),
    ):
        assert_identical(result, expected)
    assert_identical(solve(*args, options=options), sns._c_solve(*args, 1e-9, 1e-10, 1e-7, 0.0))

    def python_solve(J, xdot, A, b_min, b_max, *, options=None):
        return None

    refused = {
        "too few": ((args[0],), {}),
        "too many": ((*args, options), {}),
        "unknown keyword": (args, {"tol": 1e-9}),
        "twice": (args, {"J": args[0]}),
        "missing by name": (args[:4], {"options": None}),
    }
    for given, keywords in refused.values():
        with pytest.raises(TypeError):
            python_solve(*given, **keywords)
        with pytest.raises(TypeError, match=r"^solve\(\)"):
            solve(*given, **keywords)
    with pytest.raises(TypeError, match="options must be an SNSOptions or None, got 3"):
        solve(*args, options=3)


@needs_kernel
@pytest.mark.parametrize("value", [float("nan"), 2.0, -1.0, 0.0])
def test_options_that_hold_a_tolerance_outside_0_1_are_refused_on_every_path(value):
    """SNSOptions checks its tolerances; one set past the frozen dataclass, or a subclass's, is checked again."""
    p = make_problem(5, "near_limit")
    args = (p.J, p.xdot, p.A, p.b_min, p.b_max)
    broken = SNSOptions()
    object.__setattr__(broken, "rank_tol", value)

    class Loose(SNSOptions):
        def __post_init__(self) -> None:  # no checks
            pass

    for options, name in ((broken, "rank_tol"), (Loose(bound_tol=value), "bound_tol")):
        with pytest.raises(ValueError, match=f"options.{name} must be a number in"):
            solve(*args, options=options)  # plain arrays: the C entry reads the options
        with pytest.raises(ValueError, match="must be a number in"):
            solve(*[a.tolist() for a in args], options=options)  # lists: the handler converts, then the same


@needs_kernel
def test_the_kernels_constants_are_the_pythons():
    """Each tolerance the C side holds is the numpy side's (a bare name: numerics.py's, else module.NAME)."""
    from sns_pin.solver import active_set, exact, stack

    modules = {"exact": exact, "active_set": active_set, "stack": stack}
    built = sns._entry.constants()
    assert {
        name
        for name in ("LARGEST", "TIE", "NOISE", "ROUNDING", "FEW_SQUARES", "TASK_TOL", "CERTIFIED", "CERTIFIED_RANK")
    } < built.keys()
    assert {"exact.SPREAD", "exact.TINY_TASK", "active_set.STEP", "stack.FREE_ROW_TOL"} < built.keys()
    for name, value in built.items():
        module, _, attribute = name.rpartition(".")
        assert getattr(modules[module] if module else numerics, attribute) == value, name


@needs_kernel
def test_the_c_entry_keeps_no_references_and_leaks_nothing():
    p = make_problem(3, "near_limit")
    args = (p.J, p.xdot, p.A, p.b_min, p.b_max)
    faulty = (p.J, np.full_like(p.xdot, np.nan), p.A, p.b_min, p.b_max)

    def solves(count):
        for _ in range(count):
            solve(*args)
            sns._c_solve(*faulty, *TOLERANCES)

    counts = [sys.getrefcount(x) for x in (*args, *SNSStatus)]
    solves(200)
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        solves(2000)
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert grown < 2000 * 8  # a result (dq alone is 96 bytes of data) kept per solve would be far more
    assert [sys.getrefcount(x) for x in (*args, *SNSStatus)] == counts
