r"""Saturation in the Null Space with generalised inequality constraints.

Solves, for one control period, the velocity problem

.. math::

    J \dot q = s \dot x, \qquad b_{min} \le A \dot q \le b_{max}, \qquad 0 \le s \le 1,

with ``s`` as large as the greedy SNS loop finds (Algorithms 1 and 2 of
Kazemipour et al., corrected as in ``ERRATA.md``; the E-numbers below refer to it).
Rows of ``A`` are saturated one at a time, most critical first; the velocity for
a saturated set ``S`` held at the bound values ``a_S`` is

.. math::

    \dot q(s) = s\,(J P)^\# \dot x + \big(I - (J P)^\# J\big) A_S^\# a_S,
    \qquad P = I - A_S^\# A_S,

which keeps every saturated row at its bound for every ``s`` because
``A_S (J P)^\# = 0``. With ``A = I`` this is the joint-space SNS of Flacco,
De Luca and Khatib (T-RO 2015).
"""

from __future__ import annotations

import numpy as np

from sns_pin.exceptions import InputError
from sns_pin.solver.result import SNSOptions, SNSResult, SNSStatus

DEFAULT_OPTIONS = SNSOptions()


def solve(
    J,
    xdot,
    A,
    b_min,
    b_max,
    *,
    options: SNSOptions = DEFAULT_OPTIONS,
) -> SNSResult:
    """Joint velocity that tracks ``xdot`` as far as the bounds ``A dq`` allow.

    Args:
        J: Task Jacobian, shape (m, n), task units per joint unit.
        xdot: Desired task velocity, shape (m,), e.g. m/s.
        A: Constraint rows, shape (c, n): ``[I; J_cp1; ...]`` or any rows.
        b_min: Lower velocity bounds of ``A dq``, shape (c,); ``-inf`` = none.
        b_max: Upper velocity bounds of ``A dq``, shape (c,); ``+inf`` = none.
        options: Tolerances, see :class:`SNSOptions`.

    Returns:
        The immutable :class:`SNSResult`. When ``0`` lies in every box the
        returned ``dq`` satisfies every bound to ``tol_h`` and the status is
        OK, SCALED or SINGULAR; the minimum-norm ``J^# xdot`` is returned with
        scale 1 whenever it is feasible.

    Raises:
        InputError: (a ``ValueError``) naming the argument that has a wrong shape,
            holds NaN, or holds an infinity where none is allowed.
    """
    J, xdot, A, b_min, b_max = _validated(J, xdot, A, b_min, b_max)
    return _Solve(J, xdot, A, b_min, b_max, options).run()


#: Entries beyond this size are rejected: the tolerances and norms would overflow.
LARGEST = 1e100


def _as_array(name: str, value, ndim: int) -> np.ndarray:
    if np.iscomplexobj(value):
        raise InputError(name, "holds complex numbers; expected real ones")
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InputError(name, f"cannot be read as a float array ({error})") from None
    if array.ndim != ndim:
        raise InputError(name, f"expected a {ndim}-D array, got shape {array.shape}")
    if np.isnan(array).any():
        raise InputError(name, f"holds NaN at index {np.argwhere(np.isnan(array))[0].tolist()}")
    finite = array[np.isfinite(array)]
    if finite.size and np.abs(finite).max() > LARGEST:
        raise InputError(name, f"holds {np.abs(finite).max():.3g}; entries beyond {LARGEST:g} are rejected")
    return array


def _validated(J, xdot, A, b_min, b_max):
    J = _as_array("J", J, 2)
    m, n = J.shape
    if m == 0 or n == 0:
        raise InputError("J", f"expected shape (m, n) with m, n >= 1, got {J.shape}")
    xdot = _as_array("xdot", xdot, 1)
    if np.size(A) == 0:  # no constraint rows: [] or an array of shape (0, n)
        A = np.zeros(np.shape(A) if np.ndim(A) == 2 else (0, n))
    else:
        A = _as_array("A", A, 2)
    b_min = _as_array("b_min", b_min, 1)
    b_max = _as_array("b_max", b_max, 1)
    if xdot.shape != (m,):
        raise InputError("xdot", f"expected shape ({m},) to match J {J.shape}, got {xdot.shape}")
    if A.shape[1] != n:
        raise InputError("A", f"expected {n} columns to match J {J.shape}, got shape {A.shape}")
    c = A.shape[0]
    for name, bound in (("b_min", b_min), ("b_max", b_max)):
        if bound.shape != (c,):
            raise InputError(name, f"expected shape ({c},) to match A {A.shape}, got {bound.shape}")
    for name, array in (("J", J), ("xdot", xdot), ("A", A)):
        if not np.isfinite(array).all():
            raise InputError(name, "holds an infinity; only b_min may hold -inf and b_max +inf")
    if np.isposinf(b_min).any():
        raise InputError("b_min", f"holds +inf at row {int(np.argmax(np.isposinf(b_min)))}")
    if np.isneginf(b_max).any():
        raise InputError("b_max", f"holds -inf at row {int(np.argmax(np.isneginf(b_max)))}")
    if (b_min > b_max).any():
        row = int(np.argmax(b_min > b_max))
        raise InputError("b_min", f"b_min > b_max at row {row} ({b_min[row]} > {b_max[row]})")
    return J, xdot, A, b_min, b_max


def row_tolerances(A, b_min, b_max, speed: float, bound_tol: float) -> np.ndarray:
    """Per-row bound tolerance (E17), in the row's units.

    ``tol_h = bound_tol * max(|b_min_h|, |b_max_h|)`` (infinite bounds ignored):
    relative to the row's own box, so it scales with the problem. A row whose
    finite bounds are all 0 (a locked row, or ``[0, inf)``) has no size of its
    own; it gets ``bound_tol * |A_h| * speed``, with ``speed = |J^# xdot|`` the
    size of the unconstrained answer.
    """
    magnitude = np.maximum(
        np.where(np.isfinite(b_min), np.abs(b_min), 0.0),
        np.where(np.isfinite(b_max), np.abs(b_max), 0.0),
    )
    fallback = np.linalg.norm(A, axis=1) * speed
    return bound_tol * np.where(magnitude > 0.0, magnitude, fallback)


def scale_intervals(alpha, beta, lower, upper):
    """Interval of ``s`` in [0, 1] keeping ``s * alpha + beta`` in ``[lower, upper]``.

    This is Algorithm 2 corrected (E5-E8): both ends of every row's interval
    are computed; a row with ``alpha_h = 0`` limits nothing when ``beta_h`` is
    inside its box and is infeasible otherwise. Empty intervals come back as
    ``(+inf, -inf)``.

    Args:
        alpha: Row velocities per unit scale, shape (c,).
        beta: Row velocities at scale 0, shape (c,).
        lower: Lower bounds (tolerance included), shape (c,).
        upper: Upper bounds (tolerance included), shape (c,).

    Returns:
        ``(lo, hi)``, each of shape (c,).
    """
    moving = alpha != 0.0
    safe_alpha = np.where(moving, alpha, 1.0)
    to_lower = (lower - beta) / safe_alpha
    to_upper = (upper - beta) / safe_alpha
    inside_at_zero = (beta >= lower) & (beta <= upper)
    constant_lo = np.where(inside_at_zero, 0.0, np.inf)
    constant_hi = np.where(inside_at_zero, 1.0, -np.inf)
    lo = np.where(moving, np.where(alpha > 0.0, to_lower, to_upper), constant_lo)
    hi = np.where(moving, np.where(alpha > 0.0, to_upper, to_lower), constant_hi)
    lo = np.maximum(lo, 0.0)
    hi = np.minimum(hi, 1.0)
    empty = lo > hi
    return np.where(empty, np.inf, lo), np.where(empty, -np.inf, hi)


def _pinv(matrix: np.ndarray, threshold: float):
    """Pseudo-inverse of ``matrix`` as factors ``(V_r, sigma_r, U_r)`` and its rank.

    Singular values below ``threshold`` are dropped. ``V_r ((U_r^T x) / sigma_r)``
    applies it to a vector without forming the matrix, which keeps the
    accuracy when ``matrix`` is ill-conditioned.
    """
    u, sigma, vt = np.linalg.svd(matrix, full_matrices=False)
    rank = int(np.count_nonzero(sigma > threshold))
    return (vt[:rank].T, sigma[:rank], u[:, :rank]), rank


class _Solve:
    """State of one SNS solve (Algorithm 1 with E1-E17 applied)."""

    def __init__(self, J, xdot, A, b_min, b_max, options: SNSOptions) -> None:
        self.J, self.xdot, self.A = J, xdot, A
        self.b_min, self.b_max = b_min, b_max
        self.options = options
        self.row_norms = np.linalg.norm(A, axis=1)

    def run(self) -> SNSResult:
        J, A = self.J, self.A
        n = J.shape[1]
        u, sigma, vt = np.linalg.svd(J, full_matrices=False)
        self.rank_threshold = self.options.rank_tol * sigma[0]
        task_rank = int(np.count_nonzero(sigma > self.rank_threshold))
        task, singular = self._achievable_task(u[:, :task_rank])
        speed = float(np.linalg.norm((u[:, :task_rank].T @ task) / sigma[:task_rank]))  # |J^# xdot|
        tol = row_tolerances(A, self.b_min, self.b_max, speed, self.options.bound_tol)
        # The loop decides with half the tolerance; the final check accepts all of
        # it, which leaves tol/2 for the rounding of the returned dq.
        self.lower, self.upper = self.b_min - tol / 2, self.b_max + tol / 2
        self.final_lower, self.final_upper = self.b_min - tol, self.b_max + tol

        saturated: list[int] = []
        free = np.ones(A.shape[0], dtype=bool)
        basis = np.eye(n)  # orthonormal basis Z of null(A_S): P = Z Z^T
        dq_null = np.zeros(n)  # A_S^# a_S
        best: tuple[float, np.ndarray, tuple[int, ...]] | None = None  # E9
        iterations = 0
        while True:  # E1: repeat while a free row is violated; E13: rows enter once
            iterations += 1
            (v, sigma_jz, u_jz), rank = _pinv(J @ basis, self.rank_threshold)
            if rank < task_rank:  # E12: the saturated rows took a task direction
                break
            right = basis @ v  # (J P)^# = Z V diag(1/sigma) U^T
            d_task = right @ ((u_jz.T @ task) / sigma_jz)
            d_null = dq_null - right @ ((u_jz.T @ (J @ dq_null)) / sigma_jz)
            alpha = A @ d_task
            beta = A @ d_null
            lo, hi = scale_intervals(alpha, beta, self.lower, self.upper)
            lo[~free], hi[~free] = 0.0, 1.0  # E4: saturated rows hold for every s
            violated = free & (hi < 1.0)
            if not violated.any():
                return self._result(d_task + d_null, 1.0, saturated, iterations, task_rank, task, singular)
            lowest = lo.max()
            if hi.min() >= lowest:  # E6, E10: a scale keeps every row inside
                s_candidate = max(self._exact_scale(alpha, beta, free), lowest)
                if best is None or s_candidate > best[0]:
                    best = (s_candidate, s_candidate * d_task + d_null, tuple(saturated))
            k = self._most_critical(violated, hi, alpha + beta)  # E8
            row_in_null = A[k] @ basis  # A_k Z
            size = np.linalg.norm(row_in_null)
            if size <= self.options.dependence_tol * self.row_norms[k]:
                break  # E11: row k is fixed by the saturated rows, a conflict
            value = self._crossed_bound(k, alpha[k], beta[k])  # E2, E14
            saturated.append(k)
            free[k] = False
            basis, dq_null = _saturate(basis, dq_null, A[k], row_in_null, size, value)

        if best is not None:
            s, dq, active = best
            return self._result(dq, s, list(active), iterations, task_rank, task, singular)
        return self._result(np.zeros(n), 0.0, [], iterations, task_rank, task, singular)

    def _achievable_task(self, range_basis: np.ndarray) -> tuple[np.ndarray, bool]:
        """``xdot``, or its projection on range(J) when it leaves that range (E12).

        Args:
            range_basis: Orthonormal basis of range(J), shape (m, rank).
        """
        if range_basis.shape[1] == self.J.shape[0]:
            return self.xdot, False
        projected = range_basis @ (range_basis.T @ self.xdot)
        outside = np.linalg.norm(self.xdot - projected)
        return projected, bool(outside > self.options.rank_tol * max(np.linalg.norm(self.xdot), 1e-300))

    def _crossed_bound(self, k: int, alpha: float, beta: float) -> float:
        """The bound row ``k`` crosses at scale 1 (E14); by its direction if rounding hides which."""
        at_one = alpha + beta
        if at_one > self.upper[k]:
            return float(self.b_max[k])
        if at_one < self.lower[k]:
            return float(self.b_min[k])
        return float(self.b_max[k] if alpha > 0.0 or (alpha == 0.0 and beta > 0.0) else self.b_min[k])

    def _exact_scale(self, alpha: np.ndarray, beta: np.ndarray, free: np.ndarray) -> float:
        """Largest ``s <= 1`` keeping every free row inside its exact box, ignoring lower ends.

        The tolerance decides feasibility; candidates aim at the exact bounds.
        """
        a, b = alpha[free], beta[free]
        bound = np.where(a > 0.0, self.b_max[free], self.b_min[free])
        moving = a != 0.0
        return float(min(1.0, ((bound[moving] - b[moving]) / a[moving]).min(initial=np.inf)))

    def _most_critical(self, violated: np.ndarray, hi: np.ndarray, at_one: np.ndarray) -> int:
        """Free violated row with the smallest feasible scale (E8).

        Ties (rows infeasible at every scale all have ``hi = -inf``) go to the
        largest violation at scale 1 per unit row norm, then the lowest index.
        """
        rows = np.flatnonzero(violated)
        smallest = hi[rows].min()
        rows = rows[hi[rows] == smallest]
        if rows.size == 1:
            return int(rows[0])
        excess = np.maximum(at_one[rows] - self.upper[rows], self.lower[rows] - at_one[rows])
        return int(rows[np.argmax(excess / np.maximum(self.row_norms[rows], 1e-300))])

    def _result(self, dq, scale, saturated, iterations, task_rank, task, singular) -> SNSResult:
        """Final check (E10, E17): fall back to ``dq = 0`` rather than break a bound."""
        violation = self._violation(dq)
        if not (np.isfinite(dq).all() and (violation <= 0.0).all()):
            dq, scale, saturated = np.zeros_like(dq), 0.0, []
            violation = self._violation(dq)
        if (violation > 0.0).any():
            status = SNSStatus.INFEASIBLE
        elif singular:
            status = SNSStatus.SINGULAR
            scale = 0.0
        else:
            status = SNSStatus.OK if scale >= 1.0 else SNSStatus.SCALED
        dq = np.array(dq)
        dq.flags.writeable = False
        a_dot = self.A @ dq
        max_violation = float(np.max(np.maximum(self.b_min - a_dot, a_dot - self.b_max), initial=0.0))
        return SNSResult(
            dq=dq,
            scale=float(scale),
            status=status,
            active=tuple(int(k) for k in saturated),
            iterations=iterations,
            task_rank=task_rank,
            max_violation=max(max_violation, 0.0),
            task_residual=float(np.linalg.norm(self.J @ dq - scale * self.xdot)),
        )

    def _violation(self, dq: np.ndarray) -> np.ndarray:
        a_dot = self.A @ dq
        return np.maximum(a_dot - self.final_upper, self.final_lower - a_dot)


def _saturate(basis, dq_null, row, row_in_null, size, value):
    """Null-space basis and ``A_S^# a_S`` after row ``row`` joins ``S`` at ``value``.

    With ``w = Z^T row`` (``row_in_null``, norm ``size > 0``), the Householder
    reflector ``H`` that maps ``w`` to ``-sign(w_0) |w| e_0`` gives the new
    orthonormal basis ``(Z H)[:, 1:]``; its first column ``z = P row / |P row|``
    is orthogonal to the old rows, so ``dq_N + t z`` with
    ``t = (value - row . dq_N) / (row . z)`` is the minimum-norm velocity
    holding every saturated row, the new one included.
    """
    v = row_in_null.copy()
    v[0] += np.copysign(size, v[0])
    reflected = basis - np.outer(basis @ v, v * (2.0 / (v @ v)))  # Z H
    direction = reflected[:, 0]
    step = (value - row @ dq_null) / (row @ direction)
    return reflected[:, 1:], dq_null + step * direction
