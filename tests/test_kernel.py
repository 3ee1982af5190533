"""The compiled kernel against the numpy reference: same answers, same decisions."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from hypothesis import given, settings

from sns_pin.solver import kernel, reference, solve
from tests.problems import FAMILIES, make_problem, problems

IDENTICAL = 1e-9  # the bar for "identical", on dq and scale


def assert_same(problem):
    args = (problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max)
    fast, slow = solve(*args), reference.solve(*args)
    assert fast.status is slow.status
    assert fast.active == slow.active
    assert fast.iterations == slow.iterations
    assert fast.task_rank == slow.task_rank
    assert abs(fast.scale - slow.scale) <= IDENTICAL
    np.testing.assert_allclose(fast.dq, slow.dq, rtol=0.0, atol=IDENTICAL)
    assert fast.max_violation == pytest.approx(slow.max_violation, abs=1e-12)


@pytest.mark.parametrize("family", FAMILIES)
def test_kernel_matches_the_reference_on_every_family(family):
    for seed in range(150):
        assert_same(make_problem(seed, family))


@settings(max_examples=300, deadline=None, derandomize=True)
@given(problems())
def test_kernel_matches_the_reference(problem):
    assert_same(problem)


def test_jacobi_svd_gives_the_singular_values_and_vectors():
    rng = np.random.default_rng(3)
    for m, k in ((1, 4), (3, 7), (5, 5), (6, 3)):  # wide, square and tall (rank k)
        G = rng.normal(size=(m, k)) @ np.diag(10.0 ** rng.uniform(-6, 2, size=k))
        work, V, vm = G.copy(), np.empty((m, m)), np.empty((kernel.TASK + 1, m))
        kernel.jacobi_svd(work, k, V, vm)
        np.testing.assert_allclose(V @ work, G, atol=1e-13 * np.abs(G).max())
        np.testing.assert_allclose(V.T @ V, np.eye(m), atol=1e-13)
        rows = work @ work.T
        np.testing.assert_allclose(rows - np.diag(np.diag(rows)), 0.0, atol=1e-13 * np.abs(G).max() ** 2)
        expected = np.linalg.svd(G, compute_uv=False)
        np.testing.assert_allclose(np.sort(vm[kernel.SIGMA])[::-1][: len(expected)], expected, rtol=1e-10, atol=1e-14)


def test_rank_in_doubt_takes_the_svd_path_and_agrees():
    # sigma_min / sigma_max = 1e-11: below the QR certificate, so the pass decides
    # the rank by SVD, as the reference does (rank 1, xdot off the range: singular).
    J = np.array([[1.0, 0.0, 0.0], [0.0, 1e-11, 0.0]])
    b = np.full(3, 0.5)
    fast = solve(J, [0.1, 1.0], np.eye(3), -b, b)
    slow = reference.solve(J, [0.1, 1.0], np.eye(3), -b, b)
    assert fast.task_rank == slow.task_rank == 1
    assert fast.status is slow.status
    np.testing.assert_allclose(fast.dq, slow.dq, atol=IDENTICAL)


def test_any_array_like_gives_the_same_answer():
    problem = make_problem(5, "plain")
    args = (problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max)
    expected = solve(*args)
    as_lists = solve(*(a.tolist() for a in args))
    fortran = solve(*(np.asfortranarray(a) for a in args))
    read_only = [a.copy() for a in args]
    for a in read_only:
        a.flags.writeable = False
    strided = solve(np.repeat(problem.J, 2, axis=1)[:, ::2], *args[1:])
    for result in (as_lists, fortran, solve(*read_only), strided):
        np.testing.assert_array_equal(result.dq, expected.dq)
        assert result.active == expected.active


def test_solves_run_in_parallel_threads():
    """The kernel releases the GIL and shares no state between calls."""
    batch = [make_problem(seed, "near_limit") for seed in range(40)]
    expected = [solve(p.J, p.xdot, p.A, p.b_min, p.b_max).dq for p in batch]
    answers: dict[int, list] = {}

    def work(worker):
        answers[worker] = [solve(p.J, p.xdot, p.A, p.b_min, p.b_max).dq for p in batch]

    threads = [threading.Thread(target=work, args=(w,)) for w in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for worker in range(4):
        for got, want in zip(answers[worker], expected, strict=True):
            np.testing.assert_array_equal(got, want)


def test_nothing_compiles_inside_a_control_step():
    """Every compiled entry point has its one signature from import time: a
    control step (kinematics, bounds, solve) adds none."""
    from pathlib import Path

    from sns_pin import Controller
    from sns_pin.constraints.bounds import bounds_into
    from sns_pin.solver.inputs import value_fault

    entries = (kernel.solve_kernel, value_fault, bounds_into)
    assert all(len(entry.signatures) == 1 for entry in entries)
    controller = Controller.from_yaml(Path(__file__).parent.parent / "robots" / "planar_6r.yaml")
    q = controller.robot.q_reference
    controller.step(q, np.zeros(len(controller.task_components)))
    controller.solve(controller.problem(q), np.ones(len(controller.task_components)))
    assert all(len(entry.signatures) == 1 for entry in entries)
