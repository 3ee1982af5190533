r"""The warm start: the previous step's saturation set, kept when it still serves (numpy reference).

From one control period to the next the saturated rows rarely change. Given the previous result
(``solve(..., start=previous)``), the solver first holds its rows ``S`` at this problem's bounds, on the
sides they were at (``SNSResult.at_upper``), with the whole task:

.. math::

    \dot q = M^T \nu, \qquad M M^T \nu = \begin{bmatrix} \dot x \\ b_S \end{bmatrix},
    \qquad M = \begin{bmatrix} J \\ A_S \end{bmatrix},

the minimum-norm velocity with ``J dq = xdot`` and ``A_S dq = b_S``. The set serves when

* ``M`` has full row rank (certified on its rows scaled to unit length, ``D M``:
  ``1 / |R^{-1}|_F > CERTIFIED_RANK |D M|_F`` with ``(D M)^T = Q R``);
* every row of ``A`` is inside the loop's box (half the final tolerance, E17, as a pass is held to) and the
  direction promise holds (``numerics.TASK_TOL``);
* every saturated row presses on its bound: its multiplier ``nu_h`` is ``<= 0`` at an upper bound and
  ``>= 0`` at a lower one (releasing it would not shorten ``dq``); a row with ``b_min = b_max`` is held
  whatever its sign.

Then ``dq = J^T lam + A^T mu`` (``lam = nu[:m]``, ``mu`` on ``S``) meets the KKT conditions of
``min |dq|^2`` over ``J dq = xdot`` and the boxes: ``dq`` is the unique optimum at scale 1, the optimal
mode's answer, found with one factorisation instead of the loop's passes (``iterations`` 0). Otherwise the
loop runs from scratch: a warm start never changes what is promised. Only the set of an OK answer is tried (a
scaled answer's set rarely meets the whole task), and none with ``SNSOptions.damping``: a warm answer is
exact, never damped, and the damping is there to keep near-singular steps from their exact answers. The C
kernel's ``sns_warm`` (``_kernel.c``) computes the same.
"""

from __future__ import annotations

import numpy as np

from sns_pin.solver.numerics import (
    CERTIFIED_RANK,
    ROUNDING,
    at_upper,
    length,
    max_violation,
    misses_direction,
    row_lengths,
    row_tolerances,
)
from sns_pin.solver.result import Multipliers, SNSOptions, SNSResult, SNSStatus


def seed(start, rows: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The saturation set ``(rows, upper)`` of ``start`` (an :class:`SNSResult` or None) for a problem of ``rows``
    rows of ``A``; None for none, and for a ``start`` whose status is not OK (its set is not tried).

    Raises:
        TypeError: ``start`` is not an :class:`SNSResult`.
        ValueError: ``start.active`` holds a row that ``A`` does not have, or ``start.at_upper`` does not match it.
    """
    if start is None:
        return None
    if not isinstance(start, SNSResult):
        raise TypeError(f"solve(): start must be the SNSResult of an earlier solve, or None, got {start!r}")
    if len(start.active) != len(start.at_upper):
        raise ValueError("solve(): start.active and start.at_upper must be of one length")
    for h in start.active:
        if not (isinstance(h, (int, np.integer)) and 0 <= h < rows):
            raise ValueError(
                f"solve(): start.active holds {h!r}, which is not a row of A ({rows} rows): "
                "start must be an earlier result of the same rows"
            )
    if start.status is not SNSStatus.OK:
        return None  # a scaled answer's set rarely meets the whole task: not worth the try
    return np.array(start.active, dtype=np.int64), np.array(start.at_upper, dtype=bool)


def warm(J, xdot, A, b_min, b_max, saturation, options: SNSOptions) -> SNSResult | None:
    """The answer of the previous saturation set ``(rows, upper)`` on checked float64 arrays when it serves
    (module docstring), with its :class:`Multipliers` when ``options.optimal``; else None."""
    rows, upper = saturation
    m, n = J.shape
    k = rows.size
    if k == 0 or m + k > n:
        return None
    bounds = np.where(upper, b_max[rows], b_min[rows])
    if not np.isfinite(bounds).all():
        return None
    M = np.vstack([J, A[rows]])
    lengths = row_lengths(M)  # rows of unit length: the same solution, the rank judged whatever the units
    if not np.all((lengths > 0.0) & (lengths < np.inf)):
        return None
    R = np.linalg.qr((M / lengths[:, None]).T, mode="r")
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        R_inv = np.linalg.inv(R) if np.all(np.diag(R) != 0.0) else None
        if R_inv is None or not 1.0 / np.linalg.norm(R_inv) > CERTIFIED_RANK * np.sqrt(M.shape[0]):
            return None
        z = R_inv.T @ (np.concatenate([xdot, bounds]) / lengths)
        nu = (R_inv @ z) / lengths  # the multipliers of the rows as given
    mu = nu[m:]
    sided = b_min[rows] != b_max[rows]  # a row with b_min = b_max is held either way: any sign serves
    if np.any(mu[upper & sided] > 0.0) or np.any(mu[~upper & sided] < 0.0):
        return None  # a saturated row that releasing would shorten dq
    dq = M.T @ nu
    tol = row_tolerances(A, b_min, b_max, length(z[:m]), options.bound_tol) / 2  # the loop's; |z[:m]| = |J^# xdot|
    a_dot = A @ dq
    slack = tol + ROUNDING * row_lengths(A) * length(dq)
    if not (np.isfinite(dq).all() and np.all(b_min - slack <= a_dot) and np.all(a_dot <= b_max + slack)):
        return None
    residual = float(np.linalg.norm(J @ dq - xdot))
    if misses_direction(J, xdot, dq, 1.0, residual):
        return None
    dq.flags.writeable = False
    multipliers = None
    if options.optimal:
        norm_rows = np.zeros(A.shape[0])
        norm_rows[rows] = mu
        multipliers = Multipliers.of(np.zeros(m), np.zeros(A.shape[0]), 1.0, nu[:m], norm_rows)
    return SNSResult(
        dq=dq,
        scale=1.0,
        status=SNSStatus.OK,
        active=tuple(int(h) for h in rows),
        iterations=0,
        task_rank=m,
        max_violation=max_violation(a_dot, b_min, b_max),
        task_residual=residual,
        multipliers=multipliers,
        at_upper=at_upper(A, dq, b_min, b_max, rows),
    )
