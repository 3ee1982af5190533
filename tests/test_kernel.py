"""The C kernel against the numpy reference: same answers, same decisions."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from hypothesis import given, settings

from sns_pin import InputError
from sns_pin.solver import reference, sns, solve
from sns_pin.solver.result import DEFAULT_OPTIONS
from tests.problems import FAMILIES, WIDE, make_problem, needs_kernel, problems

pytestmark = needs_kernel  # without the C kernel, solve is the reference

IDENTICAL = 1e-9  # the bar for "identical", on dq and scale
#: The settings solve_arrays takes: the three tolerances and the damping.
TOLERANCES = (
    DEFAULT_OPTIONS.bound_tol,
    DEFAULT_OPTIONS.rank_tol,
    DEFAULT_OPTIONS.dependence_tol,
    DEFAULT_OPTIONS.damping,
)


def assert_same(problem):
    """The kernel's answer is the reference loop's, decision by decision; the finished answers agree."""
    args = (problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max)
    fast, slow = sns._c_solve(*args, *TOLERANCES), reference.greedy(*args)
    assert fast.status is slow.status
    assert fast.active == slow.active
    assert fast.limiting == slow.limiting
    assert fast.iterations == slow.iterations
    assert fast.task_rank == slow.task_rank
    assert abs(fast.scale - slow.scale) <= IDENTICAL
    np.testing.assert_allclose(fast.dq, slow.dq, rtol=0.0, atol=IDENTICAL)
    assert fast.max_violation == pytest.approx(slow.max_violation, abs=1e-12)
    # Where the exact solve takes over (INFEASIBLE greedy answers), the C one (_exact.c) and the numpy one
    # (exact.py) may order degenerate working rows differently: tests/test_exact_kernel.py compares them.
    fast, slow = solve(*args), reference.solve(*args)
    assert fast.status is slow.status
    assert abs(fast.scale - slow.scale) <= IDENTICAL
    np.testing.assert_allclose(fast.dq, slow.dq, rtol=0.0, atol=IDENTICAL)


# Boxes of 1e-12 sit below the rounding of A dq: which of two equally valid answers
# comes out is rounding's choice there (3 problems in 1000 differ). Rows within 1e-6
# of the task's rows leave J Z conditioned up to 1e6: velocities differ by up to 3e-5,
# and rounding picks between candidates of one scale (1 problem in 100 differs, as
# with the kernel before it downdated its QR). Those families are held to the
# solver's promises (tests/test_solver_properties.py), not to identity.
DECIDED_BY_ROUNDING = ("tiny_boxes", "task_aligned")
IDENTICAL_FAMILIES = tuple(f for f in FAMILIES if f not in DECIDED_BY_ROUNDING)


@pytest.mark.parametrize("family", IDENTICAL_FAMILIES)
def test_kernel_matches_the_reference_on_every_family(family):
    for seed in range(150):
        assert_same(make_problem(seed, family))


@pytest.mark.parametrize("family", IDENTICAL_FAMILIES)
def test_kernel_matches_the_reference_on_wide_problems(family):
    for seed in range(24):
        assert_same(make_problem(seed, family, joints=WIDE[seed % len(WIDE)]))


@settings(max_examples=300, deadline=None, derandomize=True)
@given(problems(IDENTICAL_FAMILIES))
def test_kernel_matches_the_reference(problem):
    assert_same(problem)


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
    """The kernel shares no state between calls (it releases the GIL when J and A hold more than 500 entries)."""
    # small problems hold the GIL, problems of more than 500 entries in J and A release it: both run in threads
    batch = [make_problem(seed, "near_limit") for seed in range(40)]
    batch += [make_problem(seed, "near_limit", joints=30) for seed in range(10)]
    entries = [p.J.size + p.A.size for p in batch]
    assert min(entries) <= 500 < max(entries)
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


def test_a_control_step_takes_the_c_kernel_as_it_is(monkeypatch):
    """The controller hands the kernel arrays it takes as they are (no conversion,
    and never the reference), and assembles in C (never the numpy path)."""
    from pathlib import Path

    from sns_pin import Controller
    from sns_pin.constraints.assembly import C_ASSEMBLY, Plan
    from sns_pin.solver import sns

    def no_conversion(*args):
        raise AssertionError("solve converted its arguments")

    def no_reference(*args, **kwargs):
        raise AssertionError("solve ran the reference")

    controller = Controller.from_yaml(Path(__file__).parent.parent / "robots" / "planar_6r.yaml")
    monkeypatch.setattr(sns, "coerced", no_conversion)
    monkeypatch.setattr(sns.reference, "solve", no_reference)
    monkeypatch.setattr(Plan, "assemble_numpy", no_reference)
    q = controller.robot.q_reference
    controller.step(q, np.array([0.3, -0.2]))
    controller.solve(controller.problem(q), np.array([0.3, -0.2]))
    assert C_ASSEMBLY == sns.C_KERNEL  # both extensions are built at install, or neither


# Found by review (fuzzing kernel against reference); each once made the two differ or stall.
REVIEW_CASES = {
    "alpha_noise_on_a_bound": (  # a joint at its limit with a zero Jacobian column: scale collapsed to 0
        [[0.0, -2.6, -0.1], [0.0, 1.4, 0.7]],
        [1.5, 0.3],
        np.eye(3),
        [0.0, -0.1, -1.0],
        [0.9, 0.1, 1.0],
    ),
    "twin_rows": (  # two control points whose z rows coincide (gripper arm): the robot stopped
        [
            [0.13301870615951517, 0.2167644979399565, -0.3028657466127831],
            [0.4342084575968799, -0.03320824337044546, -1.9769350873330873],
        ],
        [-1.5508411703808733, -0.14593833503792475],
        [
            [1, 0, 0],
            [0, 1, 0],
            [0, 0, 1],
            [0, 0, 2],
            [0.030616573326171258, 0.2167644979399565, 0.15143287330639155],
            [0.44989642763394905, -0.03320824337044546, 0.9884675436665437],
            [0, -0.44934437239726044, 0],
            [0, -0.44934437239726044, 0],
        ],
        [-2, -1.5, -0.1, -0.1, -74.9896427633949, -26.938342667382873, -81.92934905438649, -71.92934905438648],
        [2, 1.5, 0.1, 0, 0, 33.06165733261712, 0, 0],
    ),
    "tiny_box": ([[1.4, 1.2]], [-0.1], [[-0.5, -0.3], [-0.5, 0.6]], [0.0, -0.7], [1e-9, 0.7]),
    "zero_task_locked_row": (
        [[0.2, -1.7, -0.2]],
        [0.0],
        [[-1.3, 0.6, -1.0], [-1.1, 0.8, -1.8]],
        [0.0, 0.1],
        [0.0, 0.5],
    ),
    "huge_entries": ([[1e80, 0.0], [0.0, 1e80], [1e80, 1e80]], [1.0, 2.0, 0.0], np.zeros((0, 2)), [], []),
    "huge_rank_one": ([[1e78, 2e78], [1e78, 2e78]], [1.0, 1.0], np.zeros((0, 2)), [], []),
    "tiny_entries": ([[3e-170, 1e-170]], [1e-170], np.zeros((0, 2)), [], []),
    # Joint rows (exactly e_j) take the kernel's shortcut; rows that only look like them do not, among them
    # rows whose squares also sum to exactly 1 (-e_0, (0, 0.6, 0.8), (1/3, 2/3, 2/3)).
    "joint_rows_and_lookalikes": (
        [[1.0, 0.5, -0.3], [0.2, 1.0, 0.4]],
        [0.8, -0.6],
        [
            [0, 1, 0],
            [0, 2, 0],
            [-1, 0, 0],
            [0, 0, 1],
            [1e-300, 0, 1],
            [0.5, 0.5, 0],
            [0, 0.6, 0.8],
            [1 / 3, 2 / 3, 2 / 3],
        ],
        [-1.0, -0.05, -0.03, -1.0, -0.1, -1.0, -0.2, -0.3],  # 2 e_1 and -e_0 are the binding rows, asymmetrically
        [1.0, 0.04, 0.5, 1.0, 0.1, 1.0, 0.25, 0.3],
    ),
}


@pytest.mark.parametrize("case", REVIEW_CASES)
def test_review_cases_agree_with_the_reference(case):
    J, xdot, A, b_min, b_max = (np.array(x, dtype=float) for x in REVIEW_CASES[case])
    fast, slow = solve(J, xdot, A, b_min, b_max), reference.solve(J, xdot, A, b_min, b_max)
    assert (fast.status, fast.active, fast.task_rank) == (slow.status, slow.active, slow.task_rank)
    assert fast.scale == pytest.approx(slow.scale, abs=IDENTICAL)
    np.testing.assert_allclose(fast.dq, slow.dq, rtol=1e-9, atol=IDENTICAL * max(1.0, np.abs(slow.dq).max()))
    if slow.status.value in ("ok", "scaled"):
        assert fast.task_residual <= 1e-9 * max(1.0, np.linalg.norm(J) * np.linalg.norm(fast.dq))


def test_an_ill_conditioned_panda_step_keeps_its_best_candidate():
    """|d_task| ~ 3e6 on one pass made its candidate break a row by 1.3e-10
    (tolerance 1e-10): the kernel fell back to dq = 0. Candidates are now
    checked before they are kept (E10), so the earlier one stays."""
    from pathlib import Path

    from sns_pin import Controller

    controller = Controller.from_yaml(Path(__file__).parent.parent / "robots" / "panda.yaml")
    q = np.array([0.4984956690224742, -0.7894766401021699, 0.12322809687153746, -2.4301166610139155,
                  -0.001029861387531035, 1.1974595655898053, 2.8873])  # fmt: skip
    result = controller.step(q, [0.9141970158443814, 0.38685944179933207, -0.3837072281871578])
    assert result.scale == pytest.approx(0.9414, abs=1e-4)
    assert result.max_violation <= 1e-9


@pytest.mark.parametrize(
    ("args", "argument"),
    [
        (([[1.0, 2.0]], 0.5, [[1.0, 0.0]], [-1.0], [1.0]), "xdot"),  # a scalar is not a 1-D array
        (([[1.0, 2.0]], [0.5], [[1.0, 0.0], [1.0]], [-1.0, -1.0], [1.0, 1.0]), "A"),  # ragged
    ],
)
def test_review_input_cases_are_rejected_by_name(args, argument):
    for solver in (solve, reference.solve):
        with pytest.raises(InputError) as error:
            solver(*args)
        assert error.value.argument == argument
