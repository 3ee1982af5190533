"""Random SNS problems and an independent LP oracle (tests and benchmarks only)."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import strategies as st
from scipy.optimize import linprog

from sns_pin.solver import sns

#: Test tolerance on bounds and task, relative to the size of the row or task.
TEST_TOL = 1e-9

#: For tests of the C kernel itself (without it, ``sns_pin.solve`` is the reference).
needs_kernel = pytest.mark.skipif(not sns.C_KERNEL, reason="the C kernel was not built (no C compiler at install)")

FAMILIES = (
    "plain",  # random rows and boxes
    "near_limit",  # some boxes have a side at or next to 0
    "dependent",  # Cartesian rows that are multiples of joint rows, duplicated rows
    "alpha_zero",  # rows orthogonal to the task's row space
    "locked",  # rows with b_min = b_max = 0
    "square",  # m = n
    "rank_deficient",  # rank(J) < m, xdot in range(J)
    "out_of_range",  # rank(J) < m, xdot has a component outside range(J)
    "zero_task",  # xdot = 0
    "tiny_twist",  # |xdot| in [1e-10, 1e-4]
    "zero_outside",  # 0 lies outside some boxes (rows violated at rest)
    "twin_rows",  # a joint with a zero Jacobian column at its limit, and two identical rows with one box
    "tiny_boxes",  # boxes like [0, 1e-9] or [-1e-12, inf): below the rounding of a loose tolerance
    "task_aligned",  # rows within 1e-6..1 (or 0) of a task row's combination: saturating them takes task directions
)


#: Families a new user meets (issue 18), where the greedy scale is furthest from the optimum: more
#: Cartesian rows than joints, many tight rows, task speeds from 0.1 to 10 times what the boxes allow.
USER_FAMILIES = (
    "crowded",  # 1-3 times as many Cartesian rows as joints
    "tight",  # most rows have a box of 1-30% of what the unconstrained answer needs
    "fast",  # the task asks 0.1 to 10 times what the boxes allow, every joint bounded
)

#: Boxes that need not contain 0 (issue 18): the box set may be empty, or hold no direction-keeping velocity.
BOX_FAMILIES = (
    "shifted",  # 0 lies outside 0-30% of the boxes, by up to the box's width
    "near_empty",  # boxes of width 1e-12 to 1e-6 of the problem's size, some beside 0
    "face",  # pairs of opposite rows whose boxes meet on a face only (the pair pins A_h dq)
    "acceleration",  # the acceleration level's problems: random states of the shipped planar and Panda files
)


@dataclass(frozen=True)
class Problem:
    """One velocity problem ``J dq = s xdot, b_min <= A dq <= b_max``."""

    family: str
    J: np.ndarray
    xdot: np.ndarray
    A: np.ndarray
    b_min: np.ndarray
    b_max: np.ndarray

    @property
    def zero_in_boxes(self) -> bool:
        return bool(np.all(self.b_min <= 0.0) and np.all(self.b_max >= 0.0))

    @property
    def xdot_in_range(self) -> bool:
        residual = self.xdot - self.J @ np.linalg.lstsq(self.J, self.xdot, rcond=1e-10)[0]
        return bool(np.linalg.norm(residual) <= 1e-9 * max(np.linalg.norm(self.xdot), 1e-300))


#: Joints of the wide problems, for ``make_problem(..., joints=)``: from 8 joints the kernel sums in four
#: partial sums (``dot`` in ``_kernel.c``) and keeps the null-space basis in product form (``in_basis``).
WIDE = (8, 11, 16, 23, 30, 41)


def _user_problem(rng, family: str) -> Problem:
    """A problem of :data:`USER_FAMILIES` or :data:`BOX_FAMILIES`."""
    n = int(rng.integers(3, 10))
    m = int(rng.integers(1, min(n - 1, 3) + 1))
    J = rng.normal(size=(m, n))
    xdot = rng.normal(size=m)
    xdot /= np.linalg.norm(xdot)
    joints = np.eye(n) if family in ("fast", "shifted") else np.eye(n)[rng.random(n) < 0.5]
    cartesian = rng.normal(
        size=(int(rng.integers(n, 3 * n + 1)) if family == "crowded" else int(rng.integers(0, n)), n)
    )
    A = np.vstack([joints, cartesian])
    c = A.shape[0]
    reference = np.abs(A @ np.linalg.pinv(J) @ xdot)
    size = max(reference.max(initial=0.0), 1e-3)
    b_max = size * rng.uniform(0.05, 1.5, size=c)
    b_min = -size * rng.uniform(0.05, 1.5, size=c)
    if family == "tight":
        tight = rng.random(c) < 0.7
        b_max[tight] = reference[tight] * rng.uniform(0.01, 0.3, size=tight.sum()) + 1e-12
        b_min[tight] = -reference[tight] * rng.uniform(0.01, 0.3, size=tight.sum()) - 1e-12
    if family == "fast":  # rescale the task so that it asks 0.1-10 times what the tightest row allows
        need = np.max(reference / np.maximum(np.minimum(b_max, -b_min), 1e-300), initial=1.0)
        xdot *= 10.0 ** rng.uniform(-1, 1) / max(need, 1e-300)
    if family == "shifted":
        for h in np.flatnonzero(rng.random(c) < rng.uniform(0.0, 0.3)):
            width = b_max[h] - b_min[h]
            start = width * rng.uniform(1e-3, 1.0)
            b_min[h], b_max[h] = (start, start + width) if rng.integers(2) else (-start - width, -start)
    if family == "near_empty":
        for h in np.flatnonzero(rng.random(c) < 0.4):
            width = size * 10.0 ** rng.uniform(-12, -6)
            centre = size * rng.uniform(-1.0, 1.0) * rng.integers(0, 2) * 10.0 ** rng.uniform(-3, 0)
            b_min[h], b_max[h] = centre - width / 2, centre + width / 2
    if family == "face":
        pairs = []
        for _ in range(int(rng.integers(1, 3))):
            row = rng.normal(size=n)
            value = size * rng.uniform(-0.5, 0.5)
            factor = rng.uniform(0.5, 2.0)
            pairs.append((row, value, -factor * row, -factor * value))
        A = np.vstack([A] + [np.vstack([a, b]) for a, _, b, _ in pairs])
        b_min = np.concatenate([b_min] + [[v, w] for _, v, _, w in pairs])
        b_max = np.concatenate([b_max] + [[np.inf, np.inf] for _ in pairs])
    return Problem(family, J, xdot, A, b_min, b_max)


@functools.cache
def _acceleration_controller(name: str):
    from sns_pin import Controller

    return Controller.from_yaml(Path(__file__).resolve().parent.parent / "robots" / name)


def _acceleration_problem(rng) -> Problem:
    """``J ddq = s (xddot - J̇ dq)`` in the boxes of ``A ddq`` (drifts, braking, recovery) at a random state of
    ``robots/planar_6r_acceleration.yaml`` or ``robots/panda_acceleration.yaml``: positions anywhere in the
    limits (a tenth beyond), velocities up to 1.2x their limits, task accelerations up to 50 m/s^2."""
    controller = _acceleration_controller(str(rng.choice(["planar_6r_acceleration.yaml", "panda_acceleration.yaml"])))
    model = controller.model
    low, high = model.lowerPositionLimit, model.upperPositionLimit
    q = rng.uniform(low - 0.1 * (high - low), high + 0.1 * (high - low))
    dq = rng.uniform(-1.2, 1.2, model.nv) * np.minimum(model.velocityLimit, 1.0)
    problem = controller.problem(q, dq)
    xddot = rng.uniform(-50.0, 50.0, problem.J.shape[0])
    return Problem("acceleration", problem.J, xddot - problem.task_drift, problem.A, problem.b_min, problem.b_max)


def make_problem(seed: int, family: str, joints: int | None = None) -> Problem:
    """A reproducible random problem of the given family, of 2 to 9 joints (or ``joints``)."""
    rng = np.random.default_rng(seed)
    if family == "acceleration":
        return _acceleration_problem(rng)
    if family in USER_FAMILIES + BOX_FAMILIES:
        return _user_problem(rng, family)
    n = int(rng.integers(2, 10))  # drawn also when joints is given, so that the rest of the draws stay the same
    n = n if joints is None else joints
    m = n if family == "square" else int(rng.integers(1, min(n, 6) + 1))
    if family in ("rank_deficient", "out_of_range"):
        m = max(m, 2)
        n = max(n, m)
        rank = int(rng.integers(1, m))
        J = rng.normal(size=(m, rank)) @ rng.normal(size=(rank, n))
    else:
        J = rng.normal(size=(m, n)) * rng.uniform(0.1, 2.0)

    if family == "zero_task":
        xdot = np.zeros(m)
    else:
        xdot = rng.normal(size=m)
        if family == "rank_deficient":
            xdot = J @ rng.normal(size=n)
        xdot /= np.linalg.norm(xdot)
        exponent = rng.uniform(-10, -4) if family == "tiny_twist" else rng.uniform(-2, 0.5)
        xdot *= 10.0**exponent

    joint_rows = np.eye(n)[np.sort(rng.choice(n, size=int(rng.integers(0, n + 1)), replace=False))]
    extra = rng.normal(size=(int(rng.integers(0, 9)), n))
    rows = [joint_rows, extra]
    if family == "dependent":
        j = int(rng.integers(n))
        rows.append(np.eye(n)[j : j + 1])
        rows.append(rng.uniform(-3, 3) * np.eye(n)[j : j + 1])
        stacked = np.vstack(rows)
        if stacked.shape[0]:
            rows.append(stacked[rng.integers(stacked.shape[0]) : None][:1])
    if family == "twin_rows":
        zero_column = int(rng.integers(n))
        J[:, zero_column] = 0.0
        twin = rng.normal(size=(1, n))
        rows += [np.eye(n)[zero_column : zero_column + 1], twin, twin]
    if family == "alpha_zero":
        null_basis = np.linalg.svd(J)[2][np.linalg.matrix_rank(J) :]
        if null_basis.shape[0]:
            rows.append(rng.normal(size=(int(rng.integers(1, 4)), null_basis.shape[0])) @ null_basis)
    if family == "task_aligned":  # J M^# near rank loss after a saturation: the kernel's downdated QR gives way
        for _ in range(int(rng.integers(1, 4))):
            row = rng.normal(size=m) @ J
            offset = 10.0 ** rng.uniform(-6, 0) * rng.integers(0, 2)
            rows.append((row / np.linalg.norm(row) + offset * rng.normal(size=n) / np.sqrt(n))[None])
    A = np.vstack(rows) if sum(r.shape[0] for r in rows) else np.zeros((0, n))
    c = A.shape[0]

    # Boxes sized against the unconstrained answer so that saturation happens.
    reference = np.abs(A @ np.linalg.pinv(J) @ xdot)
    size = np.maximum(reference.max(initial=0.0), 10.0 ** rng.uniform(-3, 0) * (family != "tiny_twist"))
    if family == "zero_task":
        size = 10.0 ** rng.uniform(-3, 0)
    b_max = size * rng.uniform(0.05, 1.5, size=c)
    b_min = -size * rng.uniform(0.05, 1.5, size=c)
    if family == "near_limit":
        for h in rng.choice(c, size=min(c, int(rng.integers(1, 4))), replace=False) if c else []:
            tiny = size * 10.0 ** rng.uniform(-14, -6) * rng.integers(0, 2)
            if rng.integers(2):
                b_max[h] = tiny
            else:
                b_min[h] = -tiny
    if family == "locked":
        for h in rng.choice(c, size=min(c, int(rng.integers(1, 3))), replace=False) if c else []:
            b_min[h] = b_max[h] = 0.0
    if family == "zero_outside" and c:
        h = int(rng.integers(c))
        shift = size * rng.uniform(0.01, 0.5)
        b_min[h], b_max[h] = (shift, shift + size) if rng.integers(2) else (-shift - size, -shift)
    if family == "tiny_boxes":
        for h in rng.choice(c, size=min(c, int(rng.integers(1, 4))), replace=False) if c else []:
            tiny = 10.0 ** rng.uniform(-12, -8)
            b_min[h], b_max[h] = ((0.0, tiny), (-tiny, 0.0), (-tiny, np.inf))[int(rng.integers(3))]
    unbounded = rng.random(c) < 0.1
    b_max[unbounded & (rng.random(c) < 0.5)] = np.inf
    b_min[unbounded & (rng.random(c) < 0.5)] = -np.inf
    if family == "twin_rows":  # the joint sits at one of its limits; the twins share one box
        joint, first, second = c - 3, c - 2, c - 1
        b_min[joint], b_max[joint] = (0.0, size) if rng.integers(2) else (-size, 0.0)
        b_min[second], b_max[second] = b_min[first], b_max[first]
    return Problem(family, J, xdot, A, b_min, b_max)


@st.composite
def problems(draw, families=FAMILIES) -> Problem:
    """Hypothesis strategy over :func:`make_problem`."""
    return make_problem(draw(st.integers(0, 2**63 - 1)), draw(st.sampled_from(families)))


def bound_tolerance(problem: Problem, relative: float = TEST_TOL, dq: np.ndarray | None = None) -> np.ndarray:
    """Per-row tolerance ``relative * max(|b_min_h|, |b_max_h|)``.

    Rows whose finite bounds are all 0 get ``relative * |A_h| * |J^# xdot|``.
    Given the answer ``dq``, the rounding of ``A_h dq`` is added, ``64 eps |A_h| |dq|``:
    a box of 1e-12 cannot be held closer than that.
    """
    rounding = 0.0
    if dq is not None:
        rounding = 64 * np.finfo(float).eps * np.linalg.norm(problem.A, axis=1) * np.linalg.norm(dq)
    magnitude = np.maximum(
        np.where(np.isfinite(problem.b_min), np.abs(problem.b_min), 0.0),
        np.where(np.isfinite(problem.b_max), np.abs(problem.b_max), 0.0),
    )
    speed = np.linalg.norm(np.linalg.pinv(problem.J, rcond=1e-10) @ problem.xdot)
    fallback = np.linalg.norm(problem.A, axis=1) * speed
    return relative * np.where(magnitude > 0.0, magnitude, fallback) + rounding


def lp_scale(problem: Problem, widen: np.ndarray | float = 0.0, tight: bool = False) -> float | None:
    """Largest ``s`` of ``max s : J dq = s xdot, b_min <= A dq <= b_max, 0 <= s <= 1``.

    Solved with scipy's HiGHS after normalising the problem to unit task speed
    and unit row norms (HiGHS tolerances are absolute). ``None`` if the LP is
    infeasible (0 outside some box and no feasible velocity).
    """
    J, xdot, A = problem.J, problem.xdot, problem.A
    m, n = J.shape
    speed = max(np.linalg.norm(xdot), 1e-300)
    norms = np.maximum(np.linalg.norm(A, axis=1), 1e-300)
    A_n = A / norms[:, None]
    upper = (problem.b_max + widen) / norms / speed
    lower = (problem.b_min - widen) / norms / speed
    objective = np.zeros(n + 1)
    objective[-1] = -1.0
    a_ub = np.vstack([np.hstack([A_n, np.zeros((A.shape[0], 1))]), np.hstack([-A_n, np.zeros((A.shape[0], 1))])])
    b_ub = np.concatenate([upper, -lower])
    finite = np.isfinite(b_ub)
    result = linprog(
        objective,
        A_ub=a_ub[finite] if finite.any() else None,
        b_ub=b_ub[finite] if finite.any() else None,
        A_eq=np.hstack([J, -(xdot / speed)[:, None]]),
        b_eq=np.zeros(m),
        bounds=[(None, None)] * n + [(0.0, 1.0)],
        method="highs",
        options=dict(
            presolve=False,  # presolve misjudges the very thin boxes of locked rows
            **({"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10} if tight else {}),
        ),
    )
    return float(result.x[-1]) if result.status == 0 else None


def box_violation(problem: Problem) -> float:
    """``min_dq max_h`` of ``A_h dq``'s violation of its box (HiGHS): 0 when the boxes intersect."""
    A, n = problem.A, problem.J.shape[1]
    column = np.ones((A.shape[0], 1))
    a_ub = np.vstack([np.hstack([A, -column]), np.hstack([-A, -column])])
    b_ub = np.concatenate([problem.b_max, -problem.b_min])
    finite = np.isfinite(b_ub)
    objective = np.zeros(n + 1)
    objective[-1] = 1.0
    result = linprog(
        objective,
        A_ub=a_ub[finite],
        b_ub=b_ub[finite],
        bounds=[(None, None)] * n + [(0.0, None)],
        method="highs",
        options={"presolve": False, "primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10},
    )
    assert result.status == 0, result.message
    return float(result.x[-1])


def _quadprog(hessian, linear, equalities, targets, problem: Problem):
    """``min 1/2 x^T H x - linear^T x`` s.t. ``equalities x = targets`` and the boxes (quadprog); None: it failed.

    A box of zero width (a row braking at its limit pins ``A_h dq``) is an equality: as a pair of opposite
    inequalities quadprog finds it inconsistent by rounding."""
    import quadprog  # the QP oracle: tests only

    A = problem.A
    pinned = (problem.b_min == problem.b_max) & np.isfinite(problem.b_min)
    upper, lower = np.isfinite(problem.b_max) & ~pinned, np.isfinite(problem.b_min) & ~pinned
    k = hessian.shape[0]
    pad = np.zeros((A.shape[0], k - A.shape[1]))
    rows = np.hstack([A, pad])
    equalities = np.vstack([equalities, rows[pinned]])
    constraint = np.vstack([equalities, -rows[upper], rows[lower]]).T
    bound = np.concatenate([targets, problem.b_min[pinned], -problem.b_max[upper], problem.b_min[lower]])
    try:
        return quadprog.solve_qp(hessian, linear, constraint, bound, equalities.shape[0])[0]
    except ValueError:  # "constraints are inconsistent": a face thinner than quadprog's tolerance
        return None


def _widening(hessian, linear, equalities, targets, problem: Problem) -> np.ndarray | None:
    """:func:`_quadprog` on the boxes, else extrapolated from boxes widened by ``w`` and ``10 w``.

    Where the answer lies on a face (two opposite rows, or the optimal scale's face), quadprog may find the
    constraints inconsistent by rounding. Widened by ``w`` (1e-15, 1e-14... up to 1e-10 of their size), the
    answer moves linearly in ``w`` while the active rows stay the same, so ``(10 x(w) - x(10 w)) / 9`` is the
    answer on the boxes themselves to second order.
    """

    def widened(widen: float) -> np.ndarray | None:
        tol = bound_tolerance(problem, relative=widen) + widen  # the boxes here are of order 1
        wider = Problem(problem.family, problem.J, problem.xdot, problem.A, problem.b_min - tol, problem.b_max + tol)
        return _quadprog(hessian, linear, equalities, targets, wider)

    answer = widened(0.0)
    for widen in (1e-15, 1e-14, 1e-13, 1e-12, 1e-11):
        if answer is not None:
            return answer
        near, far = widened(widen), widened(10 * widen)
        if near is not None:
            answer = near if far is None else (10 * near - far) / 9
    return answer


def qp_min_norm(problem: Problem, scale: float) -> np.ndarray | None:
    """``argmin |dq|`` over ``J dq = scale xdot`` and the boxes (quadprog, :func:`_widening`); None: it failed.

    The task rows are taken as an orthonormal basis of range(J), so that a rank-deficient ``J`` is no
    dependent equality.
    """
    J = problem.J
    u, sigma, _ = np.linalg.svd(J)
    rank = int(np.count_nonzero(sigma > 1e-10 * sigma[0]))
    basis = u[:, :rank].T
    n = J.shape[1]
    return _widening(np.eye(n), np.zeros(n), basis @ J, basis @ (scale * problem.xdot), problem)


def qp_closest(problem: Problem) -> np.ndarray | None:
    """``argmin |J dq - xdot|^2 + 1e-9 |J|^2 |dq|^2`` over the boxes (quadprog): the RELAXED answer.

    The small regularisation makes the problem strictly convex, as quadprog needs; its task error is then
    at least the smallest one, so it bounds the solver's from above.
    """
    J, n = problem.J, problem.J.shape[1]
    hessian = J.T @ J + 1e-9 * np.linalg.norm(J, 2) ** 2 * np.eye(n)
    return _widening(hessian, J.T @ problem.xdot, np.zeros((0, n)), np.zeros(0), problem)
