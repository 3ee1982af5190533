"""The numbers the SNS kernel (``_kernel.c``) and the numpy reference share, and the scan of the arguments' values.

The C kernel defines the same constants; ``sns_pin.solver.sns`` checks at
import that they match (see ``_entry.constants()``).
"""

from __future__ import annotations

import numpy as np

EPS = float(np.finfo(np.float64).eps)
#: Entries beyond this size are rejected: the tolerances and norms would overflow.
LARGEST = 1e100
#: Two rows tie for "most critical" when their scales (dimensionless) differ by
#: at most this, and their excesses by at most this, relatively (E8); a new
#: candidate scale replaces the best one only when larger by more than this.
TIE = 1e-12
#: A row velocity ``|alpha_h|`` below ``NOISE |A_h| |d_task|`` is rounding: the row does not move with s (E5).
NOISE = 64 * EPS
#: The final check accepts ``ROUNDING |A_h| |dq|`` beyond the tolerance: the rounding of ``A_h dq``
#: (a row held at a box of 1e-12 by the projections of a dq of size 1 is held to about eps |dq|).
ROUNDING = 16 * EPS
#: A sum of squares below this has lost digits to underflow (its terms are below 1e-140): lengths are
#: then taken rescaled, as they are when the sum overflows (J^# xdot may be 1e160 long, A's rows 1e-160).
FEW_SQUARES = 1e-280

#: The task-direction promise: ``|J dq - s xdot| <= TASK_TOL max(|s xdot|, |J|_F |dq| / sqrt(min(m, n)))``
#: (the Frobenius norm over ``sqrt(min(m, n))`` is at most ``|J|_2``). A greedy answer beyond it is solved exactly.
TASK_TOL = 1e-9

#: The certified greedy answer (``exact._Exact._certified``, the kernel's ``prove``): a row within this
#: (relative) of a bound is at it, a multiplier of the other sign within it is 0, a residual within it is none.
CERTIFIED = 1e-10
#: ... and a dependency residual, or a singular value of the (unit) rows, below this (relative) is one.
CERTIFIED_RANK = 1e-9


def length(v: np.ndarray) -> float:
    """``|v|``, rescaled when the sum of squares over- or underflows (numpy's norm squares first)."""
    with np.errstate(over="ignore", under="ignore"):
        total = float(v @ v)
    if FEW_SQUARES <= total < np.inf:
        return float(np.sqrt(total))
    big = float(np.abs(v).max(initial=0.0))
    return big * float(np.linalg.norm(v / big)) if 0.0 < big < np.inf else big


def row_lengths(A: np.ndarray) -> np.ndarray:
    """``|A_h|`` of every row, as :func:`length` takes them (rescaled only where the squares need it)."""
    with np.errstate(over="ignore", under="ignore"):
        squares = np.einsum("ij,ij->i", A, A)
    lengths = np.sqrt(squares)
    for h in np.flatnonzero(~((squares >= FEW_SQUARES) & (squares < np.inf))):
        lengths[h] = length(A[h])
    return lengths


def max_violation(values: np.ndarray, b_min: np.ndarray, b_max: np.ndarray) -> float:
    """The largest excess of ``values`` (``A dq``) over their boxes, in the rows' units; 0 when all hold."""
    return float(np.max(np.maximum(b_min - values, values - b_max), initial=0.0))


def box_sizes(b_min, b_max) -> np.ndarray:
    """``max(|b_min_h|, |b_max_h|)`` of every box over its finite bounds (0 where it has none)."""
    return np.maximum(
        np.where(np.isfinite(b_min), np.abs(b_min), 0.0),
        np.where(np.isfinite(b_max), np.abs(b_max), 0.0),
    )


def row_tolerances(A, b_min, b_max, speed: float, bound_tol: float) -> np.ndarray:
    """Per-row bound tolerance (E17), in the row's units.

    ``tol_h = bound_tol * max(|b_min_h|, |b_max_h|)`` (infinite bounds ignored):
    relative to the row's own box, so it scales with the problem. A row whose
    finite bounds are all 0 (a locked row, or ``[0, inf)``) has no size of its
    own; it gets ``bound_tol * |A_h| * speed``, with ``speed = |J^# xdot|`` the
    size of the unconstrained answer, or 0 (the row is held exactly) when that
    product is not a number (``0 * inf``) or beyond 1e308.
    """
    magnitude = box_sizes(b_min, b_max)
    with np.errstate(over="ignore", invalid="ignore"):
        fallback = bound_tol * row_lengths(A) * speed
    fallback = np.where(fallback < np.inf, fallback, 0.0)  # no size to go by (0 inf, or beyond 1e308): exact
    return np.where(magnitude > 0.0, bound_tol * magnitude, fallback)


#: Fault codes of :func:`value_fault` (and of the C kernel's report).
NAN, TOO_LARGE, INFINITE, POSINF_MIN, NEGINF_MAX, EMPTY_BOX, SHAPE = range(1, 8)


def _scan(values: np.ndarray, array_id: int, finite_only: bool) -> tuple[int, int, int]:
    """First NaN, else first entry beyond LARGEST (else, if ``finite_only``, first infinity); code 0: none."""
    irregular = np.flatnonzero(~(np.abs(values) <= LARGEST))  # NaN, an infinity or a huge entry
    if irregular.size == 0:
        return 0, 0, 0
    nan = np.flatnonzero(np.isnan(values))
    if nan.size:
        return NAN, array_id, int(nan[0])
    huge = np.flatnonzero(np.isfinite(values) & (np.abs(values) > LARGEST))
    if huge.size:
        return TOO_LARGE, array_id, int(huge[0])
    if finite_only:
        return INFINITE, array_id, int(irregular[0])
    return 0, 0, 0


def at_upper(A: np.ndarray, dq: np.ndarray, b_min: np.ndarray, b_max: np.ndarray, active) -> tuple[bool, ...]:
    """``SNSResult.at_upper``: for each row ``h`` of ``active``, whether ``A_h dq`` is nearer ``b_max_h`` than
    ``b_min_h`` (the C entry's ``sides_of``)."""
    rows = list(active)
    value = A[rows] @ dq
    return tuple(bool(u) for u in np.abs(value - b_max[rows]) <= np.abs(value - b_min[rows]))


def misses_direction(J: np.ndarray, xdot: np.ndarray, dq: np.ndarray, scale: float, residual: float) -> bool:
    """Whether ``residual = |J dq - scale xdot|`` breaks the :data:`TASK_TOL` promise (or is not a number)."""
    with np.errstate(over="ignore", invalid="ignore"):
        size = max(scale * length(xdot), length(J.ravel()) * length(dq) / np.sqrt(min(J.shape)))
    return not residual <= TASK_TOL * size


def value_fault(J, xdot, A, b_min, b_max) -> tuple[int, int, int]:
    """First fault of the arguments, as ``(code, argument index in NAMES, flat index)``; code 0: none.

    The arguments are float64 arrays. Checked in this order: shapes; NaN,
    then entries beyond ``LARGEST``, argument by argument (with infinities in
    ``J``, ``xdot``, ``A``); ``+inf`` in ``b_min``; ``-inf`` in ``b_max``;
    ``b_min > b_max``. The C kernel makes the same scan, in the same order.
    """
    m, n = J.shape
    c = A.shape[0]
    if m == 0 or n == 0 or xdot.size != m or A.shape[1] != n or b_min.size != c or b_max.size != c:
        return SHAPE, 0, 0
    faults = (_scan(J.ravel(), 0, True), _scan(xdot, 1, True), _scan(A.ravel(), 2, True))
    for fault in faults:
        if fault[0] and fault[0] != INFINITE:
            return fault
    for fault in (_scan(b_min, 3, False), _scan(b_max, 4, False)):
        if fault[0]:
            return fault
    for fault in faults:
        if fault[0]:
            return fault
    for code, argument, rows in (
        (POSINF_MIN, 3, b_min == np.inf),
        (NEGINF_MAX, 4, b_max == -np.inf),
        (EMPTY_BOX, 3, b_min > b_max),
    ):
        if rows.any():
            return code, argument, int(np.argmax(rows))
    return 0, 0, 0
