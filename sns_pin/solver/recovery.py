r"""Paced recovery: rows beyond their position limits move back as fast as the other boxes let them.

At the velocity level a row beyond a position limit gets a box without 0 (:mod:`~sns_pin.constraints.bounds`):
above ``P_max`` it must move back, ``A_h dq <= hi_h < 0``, at the speed that returns it in one period, at
most its velocity limit. Several such rows, or one far outside, can ask for more than the joints' velocity
limits give: the boxes then do not intersect. Rather than break every box by a little (the solver's
``INFEASIBLE`` answer, which passes the joints' velocity limits too), the recovery is paced: every
recovering row's demand is scaled by one factor ``alpha``, the largest in [0, 1] for which the boxes meet,

.. math::

    \alpha^* = \max \alpha \;:\; lo_h \le A_h dq \le \alpha\, hi_h \;(hi_h < 0),\quad
    \alpha\, lo_h \le A_h dq \le hi_h \;(lo_h > 0),\quad b_{min} \le A dq \le b_{max} \text{ (the others)}.

``alpha = 0`` always qualifies (every other box holds 0 at the velocity level), so the paced boxes are never
empty: the joints' velocity limits and every box that holds 0 are kept, and each recovering row moves back
at ``alpha*`` times its demand, none of it faster than its own velocity limit.

``alpha*`` is the scale of one task-scaling problem, solved exactly by the solver's optimal mode: the
variables are ``z = (dq, alpha)``, the task ``alpha = s * 1``, and every row of ``A`` a row of ``z``; a
recovering row gives two, ``[A_h, -hi_h] z <= 0`` and ``A_h dq >= lo_h`` (mirrored below ``P_min``). All of
those boxes hold ``z = 0``. The paced boxes are taken at ``alpha* - PACE_ROOM`` so that they hold a velocity
with room for the rounding of ``alpha*`` (relative ``1e-9``).
"""

from __future__ import annotations

import functools
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from sns_pin.solver import SNSOptions, SNSStatus, solve
from sns_pin.solver.result import DEFAULT_OPTIONS

#: How far below ``alpha*`` the paced boxes are taken (dimensionless): above the optimal scale's rounding.
PACE_ROOM = 1e-8


class Pace(NamedTuple):
    """Boxes with the recovering rows' demands scaled by ``alpha``.

    Attributes:
        alpha: The factor in [0, 1] of every recovering row's demand (1: the boxes met as they were).
        b_min, b_max: The paced boxes, shape (c,), in the rows' units (rad/s or m/s): new read-only arrays
            where ``alpha < 1``, else the arrays given.
        rows: The recovering rows (a box without 0), by index.
    """

    alpha: float
    b_min: np.ndarray
    b_max: np.ndarray
    rows: tuple[int, ...]


def recovering_rows(b_min: np.ndarray, b_max: np.ndarray) -> np.ndarray:
    """Indices of the rows whose box excludes 0 (rows moving back to a position limit)."""
    return np.flatnonzero((b_min > 0.0) | (b_max < 0.0))


def lifted(A: np.ndarray, b_min: np.ndarray, b_max: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, ...]:
    """The task-scaling problem ``(J, xdot, A, b_min, b_max)`` in ``z = (dq, alpha)`` whose optimal scale is
    ``alpha*`` (module docstring) for the recovering ``rows`` (:func:`recovering_rows`); every box holds ``z = 0``."""
    c, n = A.shape
    above = b_max[rows] < 0.0  # else below its limit: b_min > 0
    demand = np.where(above, b_max[rows], b_min[rows])  # the rate asked for, rad/s or m/s
    # A with the recovering boxes opened to 0, then A_h dq - alpha demand_h per recovering row
    rows_z = np.zeros((c + rows.size, n + 1))
    rows_z[:c, :n] = A
    rows_z[c:, :n] = A[rows]
    rows_z[c:, n] = -demand
    lower = np.concatenate([b_min, np.where(above, -np.inf, 0.0)])
    upper = np.concatenate([b_max, np.where(above, 0.0, np.inf)])
    upper[rows[above]] = 0.0  # implied by the lifted row; 0 keeps every box one that holds z = 0
    lower[rows[~above]] = 0.0
    task = np.zeros((1, n + 1))
    task[0, n] = 1.0
    return task, np.ones(1), rows_z, lower, upper


def paced(
    A: np.ndarray, b_min: np.ndarray, b_max: np.ndarray, options: SNSOptions | None = None, *, apart: bool = False
) -> Pace:
    """The recovery of every row whose box excludes 0, paced by the largest ``alpha`` for which the boxes meet.

    Args:
        A: Constraint rows, shape (c, n).
        b_min, b_max: Their velocity boxes, shape (c,), rad/s or m/s; a box without 0 is a recovering row's,
            every other box must hold 0.
        options: The solver's tolerances: whether the boxes meet as they are is the solver's own verdict
            with them (:func:`sns_pin.solve` is not ``INFEASIBLE``); None: the defaults.
        apart: The solver has already answered ``INFEASIBLE`` in these boxes: they are paced without asking it
            again (where some recovering row's box excludes 0).

    Returns:
        The :class:`Pace`: ``alpha == 1`` and the boxes as given where they meet as they are.

    Raises:
        ValueError: A box is empty (``b_min > b_max``): no pace mends it.
    """
    A, b_min, b_max = (np.asarray(x, dtype=float) for x in (A, b_min, b_max))
    options = options or DEFAULT_OPTIONS
    rows = recovering_rows(b_min, b_max)  # an empty box is one of them: it cannot hold 0
    if rows.size == 0:
        return Pace(1.0, b_min, b_max, ())
    empty = rows[b_min[rows] > b_max[rows]]
    if empty.size:
        raise ValueError(f"rows {empty.tolist()} have b_min > b_max: an empty box")
    recovering = tuple(rows.tolist())
    if not apart and solve(np.zeros((1, A.shape[1])), np.zeros(1), A, b_min, b_max, options=options).feasible:
        return Pace(1.0, b_min, b_max, recovering)
    result = solve(*lifted(A, b_min, b_max, rows), options=_optimal(options))
    # OK: the boxes meet at alpha = 1 to the optimal mode's tolerance, not to the solver's verdict: paced by
    # PACE_ROOM all the same. Every lifted box holds z = 0, so the status is OK or SCALED (any other has
    # scale 0, whose boxes hold dq = 0).
    alpha = max(result.scale - PACE_ROOM, 0.0) if result.status in (SNSStatus.OK, SNSStatus.SCALED) else 0.0
    above = b_max[rows] < 0.0  # else below its limit: b_min > 0
    b_min, b_max = b_min.copy(), b_max.copy()
    b_max[rows[above]] *= alpha
    b_min[rows[~above]] *= alpha
    b_min.flags.writeable = b_max.flags.writeable = False
    return Pace(alpha, b_min, b_max, recovering)


@functools.lru_cache(maxsize=8)
def _optimal(options: SNSOptions) -> SNSOptions:
    """``options`` in the optimal mode, undamped."""
    return replace(options, optimal=True, damping=0.0)
