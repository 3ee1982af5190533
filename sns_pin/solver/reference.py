r"""Saturation in the Null Space with generalised inequality constraints: the numpy reference.

Solves, for one control period, the velocity problem

.. math::

    J \dot q = s \dot x, \qquad b_{min} \le A \dot q \le b_{max}, \qquad 0 \le s \le 1,

with ``s`` as large as the greedy SNS loop finds (Algorithms 1 and 2 of
Kazemipour et al., corrected as in ``docs/errata.md``; the E-numbers below refer to it).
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

from sns_pin.solver import exact
from sns_pin.solver.inputs import coerced, raise_fault
from sns_pin.solver.numerics import (
    NOISE,
    ROUNDING,
    TIE,
    at_upper,
    length,
    max_violation,
    row_lengths,
    row_tolerances,
    value_fault,
)
from sns_pin.solver.result import DEFAULT_OPTIONS, SNSOptions, SNSResult, SNSStatus
from sns_pin.solver.warm import seed, warm


def solve(
    J,
    xdot,
    A,
    b_min,
    b_max,
    *,
    options: SNSOptions = DEFAULT_OPTIONS,
    start: SNSResult | None = None,
) -> SNSResult:
    """The numpy reference of :func:`sns_pin.solve`: same contract, same answers.

    It spells the greedy loop out with numpy (one SVD of ``J Z`` per pass): the
    specification the C kernel is checked against (and what
    :func:`sns_pin.solve` runs where the kernel was not built); the exact solve
    (:func:`sns_pin.solver.exact.finished`) follows where it is asked for or
    needed; ``start``: the warm start (:mod:`sns_pin.solver.warm`), tried
    first. Use :func:`sns_pin.solve` in a control loop.
    """
    arrays = coerced(J, xdot, A, b_min, b_max)
    fault = value_fault(*arrays)
    if fault[0]:
        raise_fault(fault, arrays)
    saturation = seed(start, arrays[2].shape[0])
    if saturation is not None and options.damping == 0.0:  # a warm answer is never damped: the loop damps
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            served = warm(*arrays, saturation, options)
        if served is not None:
            return served
    return exact.finished(greedy(*arrays, options), arrays, options)


def greedy(J, xdot, A, b_min, b_max, options: SNSOptions = DEFAULT_OPTIONS) -> SNSResult:
    """The greedy SNS loop alone, on checked float64 arrays: what the C kernel computes."""
    # Lengths beyond 1e308 (|J^# xdot| for entries near 1e-300 and 1e100) are handled by the checks, which
    # count what overflowed as outside its box; numpy's warnings about them would only be noise.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _Solve(J, xdot, A, b_min, b_max, options).run()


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
        self.row_norms = row_lengths(A)

    def run(self) -> SNSResult:
        J, A = self.J, self.A
        n = J.shape[1]
        u, sigma, vt = np.linalg.svd(J, full_matrices=False)
        self.rank_threshold = self.options.rank_tol * sigma[0]
        self.lambda_max = self.options.damping * sigma[0]
        task_rank = int(np.count_nonzero(sigma > self.rank_threshold))
        task, singular = self._achievable_task(u[:, :task_rank])
        speed = length((u[:, :task_rank].T @ task) / sigma[:task_rank])  # |J^# xdot|
        tol = row_tolerances(A, self.b_min, self.b_max, speed, self.options.bound_tol)
        # The loop decides with half the tolerance; the final check accepts all of
        # it, which leaves tol/2 for the rounding of the returned dq.
        self.lower, self.upper = self.b_min - tol / 2, self.b_max + tol / 2
        self.final_lower, self.final_upper = self.b_min - tol, self.b_max + tol

        saturated: list[int] = []
        free = np.ones(A.shape[0], dtype=bool)
        basis = np.eye(n)  # orthonormal basis Z of null(A_S): P = Z Z^T
        dq_null = np.zeros(n)  # A_S^# a_S
        best: tuple[float, np.ndarray, tuple[int, ...], int] | None = None  # E9; the last: the limiting row
        iterations = 0
        while True:  # E1: repeat while a free row is violated; E13: rows enter once
            iterations += 1
            (v, sigma_jz, u_jz), rank = _pinv(J @ basis, self.rank_threshold)
            if rank < task_rank:  # E12: the saturated rows took a task direction
                break
            right = basis @ v  # (J P)^# = Z V diag(1/sigma) U^T
            damping = self._damping(sigma_jz)
            if damping > 0.0:  # an algorithmic singularity: the damped inverse (SNSOptions.damping)
                inverse = sigma_jz / (sigma_jz * sigma_jz + damping)
                d_task = right @ ((u_jz.T @ task) * inverse)
                d_null = dq_null - right @ ((u_jz.T @ (J @ dq_null)) * inverse)
            else:
                d_task = right @ ((u_jz.T @ task) / sigma_jz)
                d_null = dq_null - right @ ((u_jz.T @ (J @ dq_null)) / sigma_jz)
            alpha = A @ d_task
            beta = A @ d_null
            lo, hi = scale_intervals(alpha, beta, self.lower, self.upper)
            lo[~free], hi[~free] = 0.0, 1.0  # E4: saturated rows hold for every s
            violated = free & (hi < 1.0)
            if not violated.any():
                return self._result(d_task + d_null, 1.0, saturated, iterations, task_rank, singular)
            lowest = lo.max()
            if hi.min() >= lowest:  # E6: a scale keeps every row inside
                noise = NOISE * self.row_norms * length(d_task)
                exact, limiting = self._exact_scale(alpha, beta, free, noise)
                s_candidate = max(exact, lowest) + 0.0  # no -0.0
                dq_candidate = s_candidate * d_task + d_null
                better = best is None or s_candidate > best[0] + TIE  # equal scales: the first stays
                if better and self._inside(dq_candidate):  # E10: only a candidate that holds every row
                    best = (s_candidate, dq_candidate, tuple(saturated), limiting)
            k = self._most_critical(violated, hi, alpha + beta)  # E8
            row_in_null = A[k] @ basis  # A_k Z
            size = length(row_in_null)
            if size <= self.options.dependence_tol * self.row_norms[k]:
                break  # E11: row k is fixed by the saturated rows, a conflict
            value = self._crossed_bound(k, alpha[k], beta[k])  # E2, E14
            saturated.append(k)
            free[k] = False
            basis, dq_null = _saturate(basis, dq_null, A[k], row_in_null, size, value)

        if best is not None:
            s, dq, active, limiting = best
            return self._result(dq, s, list(active), iterations, task_rank, singular, limiting)
        return self._result(np.zeros(n), 0.0, [], iterations, task_rank, singular)

    def _damping(self, sigma: np.ndarray) -> float:
        """``lambda^2`` of a pass whose ``J Z`` has the singular values ``sigma`` (above the rank threshold):
        ``(1 - (sigma_min / lambda_max)^2) lambda_max^2`` below ``lambda_max``, else 0 (SNSOptions.damping)."""
        if not sigma.size or not sigma[-1] < self.lambda_max:
            return 0.0
        ratio = sigma[-1] / self.lambda_max
        return (1.0 - ratio * ratio) * self.lambda_max * self.lambda_max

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

    def _exact_scale(self, alpha, beta, free, noise) -> tuple[float, int]:
        """Largest ``s <= 1`` keeping every free row inside its exact box, ignoring lower ends, and its row.

        The row is the first whose exact bound gives the scale (-1 when none does below 1): the result's
        ``limiting`` row.

        The tolerance decides feasibility; candidates aim at the exact bounds.
        A row whose ``|alpha_h|`` is within rounding (``noise_h``) does not move
        with ``s`` (E5): sitting on its bound, it must not pull the scale to 0.
        """
        rows = np.flatnonzero(free)
        a, b = alpha[rows], beta[rows]
        bound = np.where(a > 0.0, self.b_max[rows], self.b_min[rows])
        moving = np.abs(a) > noise[rows]
        reach = (bound[moving] - b[moving]) / a[moving]
        if reach.size == 0 or not reach.min() < 1.0:
            return 1.0, -1
        first = int(np.argmin(reach))
        return float(reach[first]), int(rows[moving][first])

    def _most_critical(self, violated: np.ndarray, hi: np.ndarray, at_one: np.ndarray) -> int:
        """Free violated row with the smallest feasible scale (E8).

        Rows whose ``hi`` is within ``TIE`` of the smallest tie (e.g. two joints
        reaching their limits at the same scale, or rows infeasible at every
        scale, ``hi = -inf``); ties go to the largest violation at scale 1 per
        unit row norm (to a relative ``TIE``), then the lowest index. The
        tolerance keeps the choice from depending on rounding.
        """
        rows = np.flatnonzero(violated)
        smallest = hi[rows].min()
        rows = rows[hi[rows] <= smallest + TIE]
        if rows.size == 1:
            return int(rows[0])
        excess = np.maximum(at_one[rows] - self.upper[rows], self.lower[rows] - at_one[rows])
        excess = excess / np.maximum(self.row_norms[rows], 1e-300)
        largest = excess.max()
        return int(rows[np.argmax(excess >= largest - TIE * max(abs(largest), 1.0))])

    def _result(self, dq, scale, saturated, iterations, task_rank, singular, limiting=-1) -> SNSResult:
        """Final check (E10, E17): fall back to ``dq = 0`` rather than break a bound."""
        violation = self._violation(dq)
        if not (np.isfinite(dq).all() and (violation <= 0.0).all()):
            dq, scale, saturated, limiting = np.zeros_like(dq), 0.0, [], -1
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
        return SNSResult(
            dq=dq,
            scale=float(scale),
            status=status,
            active=tuple(int(k) for k in saturated),
            iterations=iterations,
            task_rank=task_rank,
            max_violation=max_violation(self.A @ dq, self.b_min, self.b_max),
            task_residual=float(np.linalg.norm(self.J @ dq - scale * self.xdot)),
            limiting=(int(limiting),) if status is SNSStatus.SCALED and limiting >= 0 else (),
            at_upper=at_upper(self.A, dq, self.b_min, self.b_max, saturated),
        )

    def _violation(self, dq: np.ndarray) -> np.ndarray:
        """Excess of ``A dq`` over the final boxes (tolerance, plus the rounding of ``A dq``).

        NaN where ``A dq`` overflowed (inf - inf), inf where the rounding allowance
        did (``|A_h| |dq| > 1e322``): both count as outside.
        """
        with np.errstate(over="ignore", invalid="ignore"):
            a_dot = self.A @ dq
            rounding = ROUNDING * self.row_norms * length(dq)
            excess = np.maximum(a_dot - self.final_upper, self.final_lower - a_dot) - rounding
        return np.where(np.isfinite(rounding), excess, np.inf)

    def _inside(self, dq: np.ndarray) -> bool:
        return bool(np.isfinite(dq).all() and (self._violation(dq) <= 0.0).all())


def _saturate(basis, dq_null, row, row_in_null, size, value):
    """Null-space basis and ``A_S^# a_S`` after row ``row`` joins ``S`` at ``value``.

    With ``w = Z^T row`` (``row_in_null``, norm ``size > 0``), the Householder
    reflector ``H`` that maps ``w`` to ``-sign(w_0) |w| e_0`` gives the new
    orthonormal basis ``(Z H)[:, 1:]``; its first column ``z = P row / |P row|``
    is orthogonal to the old rows, so ``dq_N + t z`` with
    ``t = (value - row . dq_N) / (row . z)`` is the minimum-norm velocity
    holding every saturated row, the new one included.
    """
    v = row_in_null / size  # |v|^2 in [2, 4]: no underflow for a row of 1e-160
    v[0] += np.copysign(1.0, v[0])
    reflected = basis - np.outer(basis @ v, v * (2.0 / (v @ v)))  # Z H
    direction = reflected[:, 0]
    step = (value - row @ dq_null) / (row @ direction)
    return reflected[:, 1:], dq_null + step * direction
