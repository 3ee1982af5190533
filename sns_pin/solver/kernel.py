r"""The compiled SNS loop: the algorithm of :mod:`sns_pin.solver.reference`, without its overhead.

Same passes, same decisions, same answers (to rounding) as the numpy
reference; what changes is how the pseudo-inverse of ``M = J Z`` is applied
(``Z``: orthonormal basis of the null space of the saturated rows, kept as the
rows of ``Zt = Z^T``):

* ``Zt`` and ``M`` are updated with the Householder reflection of each
  saturation (``O(n k)``) instead of being recomputed;
* each pass factors ``M^T = Q R`` (Householder QR, ``O(k m^2)``) and applies
  ``M^# r = Q R^{-T} r``. This is exact when ``M`` has full row rank, which is
  certified by ``1 / |R^{-1}|_F <= sigma_min(M)``: when the bound clears
  ``rank_tol * |J|_F`` (at least the reference's rank threshold
  ``rank_tol * sigma_max(J)``) no singular value can fall below it;
* otherwise (rank in doubt) the pass takes a one-sided Jacobi SVD of ``M`` and
  decides the rank as the reference does, with ``rank_tol * sigma_max(J)``.

The solve itself is ``_solve_into``, which writes into the caller's buffers.
There are two ways in: ``solve_entry``, a C function (numba ``cfunc``) that
the C entry ``sns_pin.solver._entry`` calls with data pointers; and
``solve_kernel``, through numba's dispatcher, for every other call.

Speed comes from doing nothing else: a few allocations per solve (one
workspace carved into views measured 10-20% slower, likely because the compiler
can no longer tell the arrays apart), vectors kept as rows of a handful of 2-D
arrays and addressed by index, sums reassociated (vectorised) in the linear
algebra but never in the decisions.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

EPS = float(np.finfo(np.float64).eps)
MAX_SWEEPS = 60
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

# Fault codes of value_fault.
NAN, TOO_LARGE, INFINITE, POSINF_MIN, NEGINF_MAX, EMPTY_BOX, SHAPE = range(1, 8)


# Status codes, in the order of SNSStatus's members.
OK, SCALED, INFEASIBLE, SINGULAR = range(4)

# Rows of the work arrays: of size m, of size n, of size c (floats) and of size c (ints).
SIGMA, BETAS, DIAGONAL, RHS, TASK = range(5)
Y, U, D_TASK, D_NULL, DQ_NULL, BEST_DQ, DQ = range(7)
ALPHA, BETA, NORM, LOWER, UPPER, TOL, HI, EXCESS = range(8)
ACTIVE, BEST_ACTIVE, FREE, UNIT = range(4)

# error_model="numpy": a division by zero gives inf, as in numpy, caught by the checks; no exception paths.
# _fast (reassociated sums) only for the products and sums of squares of J, A, Z and M: never in the
# factorisations, whose certificates decide, nor where a chain of divisions could be folded into one
# (t / sigma / sigma into t / sigma^2, which underflows at 1e-170).
_jit = nb.njit(cache=True, nogil=True, error_model="numpy")
_fast = nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"reassoc", "contract"})


@_jit
def _irregular(values):
    """How many entries are NaN, infinite or beyond LARGEST in size (a vectorised count)."""
    count = 0
    for i in range(values.size):
        count += not (abs(values[i]) <= LARGEST)
    return count


@_jit
def _bad_boxes(b_min, b_max):
    """How many boxes are not ``b_min <= b_max`` with ends in ``{-inf} U [-LARGEST, LARGEST]``
    and ``[-LARGEST, LARGEST] U {+inf}`` (a vectorised count; NaN counts)."""
    count = 0
    for h in range(b_min.size):
        low, high = b_min[h], b_max[h]
        count += not (
            (low <= high)
            & (low <= LARGEST)
            & (high >= -LARGEST)
            & ((low >= -LARGEST) | (low == -np.inf))
            & ((high <= LARGEST) | (high == np.inf))
        )
    return count


@_jit
def _scan(values, array_id, finite_only):
    """First NaN, else first entry beyond LARGEST (else, if ``finite_only``, first infinity)."""
    suspect = -1
    for i in range(values.size):
        if not abs(values[i]) <= LARGEST:  # NaN, an infinity or a huge entry
            suspect = i
            break
    if suspect < 0:
        return 0, 0, 0
    for i in range(suspect, values.size):
        if np.isnan(values[i]):
            return NAN, array_id, i
    for i in range(suspect, values.size):
        if np.isfinite(values[i]) and abs(values[i]) > LARGEST:
            return TOO_LARGE, array_id, i
    if finite_only:
        return INFINITE, array_id, suspect
    return 0, 0, 0


_ro2 = nb.types.Array(nb.float64, 2, "C", readonly=True)
_ro1 = nb.types.Array(nb.float64, 1, "C", readonly=True)
#: The five arrays ``(J, xdot, A, b_min, b_max)``: C-contiguous float64; writable ones convert.
ARRAYS = (_ro2, _ro1, _ro2, _ro1, _ro1)


@nb.njit([ARRAYS], cache=True, nogil=True, error_model="numpy")
def value_fault(J, xdot, A, b_min, b_max):
    """First fault of the arguments, as ``(code, argument index in NAMES, flat index)``; code 0: none.

    Checked in this order: shapes; NaN, then entries beyond ``LARGEST``,
    argument by argument (with infinities in ``J``, ``xdot``, ``A``); ``+inf``
    in ``b_min``; ``-inf`` in ``b_max``; ``b_min > b_max``.
    """
    m, n = J.shape
    c = A.shape[0]
    if m == 0 or n == 0 or xdot.size != m or A.shape[1] != n or b_min.size != c or b_max.size != c:
        return SHAPE, 0, 0
    if _irregular(J.ravel()) + _irregular(xdot) + _irregular(A.ravel()) + _bad_boxes(b_min, b_max) == 0:
        return 0, 0, 0  # the common case, in one vectorised pass; otherwise find the first fault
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
    for h in range(c):
        if b_min[h] == np.inf:
            return POSINF_MIN, 3, h
    for h in range(c):
        if b_max[h] == -np.inf:
            return NEGINF_MAX, 4, h
    for h in range(c):
        if b_min[h] > b_max[h]:
            return EMPTY_BOX, 3, h
    return 0, 0, 0


@_jit
def jacobi_svd(G, k, V, vm):
    """One-sided Jacobi SVD of ``G[:, :k]`` (m, k), in place; singular values in ``vm[SIGMA]``.

    On return ``G_in = V G_out`` with ``V`` (m, m) orthogonal and the rows of
    ``G_out`` mutually orthogonal: row ``j`` is ``sigma_j u_j^T``, so
    ``G_in = V diag(sigma) U^T``. Singular values have high relative accuracy.
    """
    m = G.shape[0]
    big = 0.0  # G is scaled by its largest entry: no overflow or underflow in the squares
    for i in range(m):
        for j in range(m):
            V[i, j] = 1.0 if i == j else 0.0
        for r in range(k):
            big = max(big, abs(G[i, r]))
    if big == 0.0:
        for j in range(m):
            vm[SIGMA, j] = 0.0
        return
    negligible = 0.0  # a row this small is rounding noise: (EPS |G|_F)^2
    for i in range(m):
        for r in range(k):
            G[i, r] /= big
            negligible += G[i, r] * G[i, r]
    negligible *= EPS * EPS
    for _ in range(MAX_SWEEPS):
        rotated = False
        for i in range(m - 1):
            for j in range(i + 1, m):
                alpha = beta = gamma = 0.0
                for r in range(k):
                    alpha += G[i, r] * G[i, r]
                    beta += G[j, r] * G[j, r]
                    gamma += G[i, r] * G[j, r]
                if alpha <= negligible or beta <= negligible or abs(gamma) <= EPS * math.sqrt(alpha) * math.sqrt(beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                if abs(zeta) > 1e150:
                    t = 0.5 / zeta
                else:
                    t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                cos = 1.0 / math.sqrt(1.0 + t * t)
                sin = cos * t
                for r in range(k):
                    a, b = G[i, r], G[j, r]
                    G[i, r] = cos * a - sin * b
                    G[j, r] = sin * a + cos * b
                for r in range(m):
                    a, b = V[r, i], V[r, j]
                    V[r, i] = cos * a - sin * b
                    V[r, j] = sin * a + cos * b
        if not rotated:
            break
    for j in range(m):  # singular values from the scaled rows, then G back to scale
        total = 0.0
        for r in range(k):
            total += G[j, r] * G[j, r]
            G[j, r] *= big
        vm[SIGMA, j] = math.sqrt(total) * big


@_jit
def _qr_certified(G, k, R_inv, vm, threshold):
    """Householder QR of ``M^T`` from its rows ``G[:, :k]`` (m, k), ``k >= m``, in place.

    Returns True when rank ``m`` is certified: ``1 / |R^{-1}|_F > threshold``
    (False, for the SVD to decide, also when a column's squares underflow).
    Reflector ``j`` stays in ``G[j, j:k]``, of unit length, with ``vm[BETAS, j] = 2``;
    ``R[j, l] = G[l, j]`` for ``l > j`` and ``R[j, j] = vm[DIAGONAL, j]``;
    ``R_inv`` receives ``R^{-1}``.
    """
    m = G.shape[0]
    for j in range(m):
        squares = 0.0
        for r in range(j, k):
            squares += G[j, r] * G[j, r]
        if not squares >= FEW_SQUARES:  # zero, or digits lost to underflow: the SVD decides
            return False
        head = G[j, j]
        vm[DIAGONAL, j] = -math.copysign(math.sqrt(squares), head)
        G[j, j] = head - vm[DIAGONAL, j]  # the reflector v = x - r_jj e_j, then v / |v|:
        vv = 0.0  # no 2 / |v|^2 to overflow when J is 1e-120
        for r in range(j, k):
            vv += G[j, r] * G[j, r]
        inverse = 1.0 / math.sqrt(vv)
        for r in range(j, k):
            G[j, r] *= inverse
        vm[BETAS, j] = 2.0
        for row in range(j + 1, m):
            dot = 0.0
            for r in range(j, k):
                dot += G[j, r] * G[row, r]
            dot *= vm[BETAS, j]
            for r in range(j, k):
                G[row, r] -= dot * G[j, r]
    total = 0.0
    for col in range(m):
        for row in range(col, -1, -1):
            value = 1.0 if row == col else 0.0
            for inner in range(row + 1, col + 1):
                value -= G[inner, row] * R_inv[inner, col]
            R_inv[row, col] = value / vm[DIAGONAL, row]
            total += R_inv[row, col] * R_inv[row, col]
        for row in range(col + 1, m):
            R_inv[row, col] = 0.0
    return 0.0 < total < np.inf and 1.0 / math.sqrt(total) > threshold


@_jit
def _apply_pinv(vm, G, k, R_inv, V, threshold, certified, vn):
    """``vn[Y, :k] = M^# vm[TASK]`` and ``vn[U, :k] = M^# vm[RHS]``.

    From the factors of the pass: QR when certified, else the SVD. Both
    right-hand sides go through the factors together.
    """
    m = G.shape[0]
    for row in range(k):
        vn[Y, row] = 0.0
        vn[U, row] = 0.0
    if certified:
        for i in range(m):  # y = [R^{-T} r; 0]
            task = rhs = 0.0
            for j in range(i + 1):
                task += R_inv[j, i] * vm[TASK, j]
                rhs += R_inv[j, i] * vm[RHS, j]
            vn[Y, i] = task
            vn[U, i] = rhs
        for j in range(m - 1, -1, -1):  # y = Q y = H_0 ... H_{m-1} y
            task = rhs = 0.0
            for row in range(j, k):
                task += G[j, row] * vn[Y, row]
                rhs += G[j, row] * vn[U, row]
            task *= vm[BETAS, j]
            rhs *= vm[BETAS, j]
            for row in range(j, k):
                vn[Y, row] -= task * G[j, row]
                vn[U, row] -= rhs * G[j, row]
        return
    for j in range(m):  # M^# r = sum_j (V_j . r) / sigma_j^2 * (sigma_j u_j)
        sigma = vm[SIGMA, j]
        if sigma > threshold:
            task = rhs = 0.0
            for i in range(m):
                task += V[i, j] * vm[TASK, i]
                rhs += V[i, j] * vm[RHS, i]
            task, rhs = task / sigma, rhs / sigma  # then times u_j = G_j / sigma: no 1 / sigma^2 to overflow
            for row in range(k):
                vn[Y, row] += task * G[j, row] / sigma
                vn[U, row] += rhs * G[j, row] / sigma


@_fast
def _in_basis(Zt, first, vn):
    """``d_task = Z vn[Y]`` and ``d_null = dq_N - Z vn[U]``, with ``Z = Zt[first:]^T``."""
    n = Zt.shape[0]
    for i in range(n):
        vn[D_TASK, i] = 0.0
        vn[D_NULL, i] = vn[DQ_NULL, i]
    for j in range(n - first):
        task, rhs = vn[Y, j], vn[U, j]
        for i in range(n):
            vn[D_TASK, i] += task * Zt[first + j, i]
            vn[D_NULL, i] -= rhs * Zt[first + j, i]


@_fast
def _rows_into(A, vi, vc):
    """``vc[NORM] = |A_h|``; ``vi[UNIT, h] = j`` when row ``h`` is exactly ``e_j`` (a joint row), else -1."""
    c, n = A.shape
    for h in range(c):
        squares = total = 0.0
        count = 0
        for j in range(n):
            squares += A[h, j] * A[h, j]
            total += A[h, j]
            count += A[h, j] != 0.0
        vc[NORM, h] = math.sqrt(squares) if squares >= FEW_SQUARES else _length(A, h, n)
        vi[UNIT, h] = -1
        if count == 1 and total == 1.0:
            for j in range(n):
                if A[h, j] != 0.0:
                    vi[UNIT, h] = j


@_fast
def _row_values(A, vi, vn, vc):
    """``vc[ALPHA] = A d_task`` and ``vc[BETA] = A d_null``, in one pass over A."""
    c, n = A.shape
    for h in range(c):
        unit = vi[UNIT, h]
        if unit >= 0:  # a joint row: the products with its zeros are exact zeros (for finite d)
            vc[ALPHA, h] = vn[D_TASK, unit]
            vc[BETA, h] = vn[D_NULL, unit]
            continue
        alpha = beta = 0.0
        for j in range(n):
            alpha += A[h, j] * vn[D_TASK, j]
            beta += A[h, j] * vn[D_NULL, j]
        vc[ALPHA, h] = alpha
        vc[BETA, h] = beta


@_fast
def _squares(values):
    """``sum(values**2)``."""
    total = 0.0
    for i in range(values.size):
        total += values[i] * values[i]
    return total


@_jit
def _length(matrix, row, count):
    """``|matrix[row, :count]|``, rescaled when the sum of squares over- or underflows (FEW_SQUARES)."""
    total = 0.0
    for i in range(count):
        total += matrix[row, i] * matrix[row, i]
    if FEW_SQUARES <= total < np.inf:
        return math.sqrt(total)
    big = 0.0
    for i in range(count):
        big = max(big, abs(matrix[row, i]))
    if big == 0.0 or not big < np.inf:
        return big
    total = 0.0
    for i in range(count):
        total += (matrix[row, i] / big) ** 2
    return big * math.sqrt(total)


@_fast
def _row_dot(A, h, vn, source):
    """``A[h] . vn[source]``."""
    value = 0.0
    for j in range(A.shape[1]):
        value += A[h, j] * vn[source, j]
    return value


@_fast
def _saturate_basis(Zt, M, first, vn, size):
    """Reflect ``Zt[first:]`` and ``M[:, first:]`` so that basis row ``first`` is ``P a / |P a|``.

    ``vn[Y, :k] = Z^T a`` (norm ``size > 0``) for the entering row ``a``; the
    Householder reflector ``H`` mapping it to ``-sign(y_0)|y| e_0`` gives
    ``Z H``, whose first column is orthogonal to the saturated rows and whose
    other columns span the new null space. The reflector is built from
    ``y / size`` (``|v|^2`` in [2, 4]: no underflow for a row of 1e-160).
    ``vn[Y]`` and ``vn[U]`` are scratch.
    """
    n = Zt.shape[0]
    k = n - first
    for j in range(k):
        vn[Y, j] /= size  # a division: 1 / size overflows when the row is subnormal (1e-310)
    vn[Y, 0] += math.copysign(1.0, vn[Y, 0])
    vv = 0.0
    for j in range(k):
        vv += vn[Y, j] * vn[Y, j]
    scale = 2.0 / vv
    for i in range(n):
        vn[U, i] = 0.0
    for j in range(k):  # u = Z w, then Zt[first + j] -= scale w_j u
        weight = vn[Y, j]
        for i in range(n):
            vn[U, i] += weight * Zt[first + j, i]
    for j in range(k):
        factor = scale * vn[Y, j]
        for i in range(n):
            Zt[first + j, i] -= factor * vn[U, i]
    for row in range(M.shape[0]):
        dot = 0.0
        for j in range(k):
            dot += M[row, first + j] * vn[Y, j]
        dot *= scale
        for j in range(k):
            M[row, first + j] -= dot * vn[Y, j]


@_jit
def _columns_into(M, first, G):
    """``G[:, :k] = M[:, first:]``, ``k = n - first`` (a loop: slicing would bring its error paths)."""
    m, n = M.shape
    for i in range(m):
        for j in range(first, n):
            G[i, j - first] = M[i, j]


@_jit
def _largest_singular_value(J):
    m, n = J.shape
    G = J.copy()
    V = np.empty((m, m))
    vm = np.empty((SIGMA + 1, m))
    jacobi_svd(G, n, V, vm)
    return vm[SIGMA].max()


@_jit
def _inside(A, vi, vn, row, b_min, b_max, vc):
    """Whether ``dq = vn[row]`` is finite and inside the final boxes (E10, E17).

    Final box: ``b_min - tol <= A dq <= b_max + tol``, widened by the rounding
    of ``A_h dq`` (``ROUNDING |A_h| |dq|``). Also returns the largest
    violation of the exact bounds, ``max(b_min - A dq, A dq - b_max, 0)``, in
    the rows' units.
    """
    inside = True
    for i in range(vn.shape[1]):
        if not np.isfinite(vn[row, i]):
            inside = False
    size = _length(vn, row, vn.shape[1])
    violation = 0.0
    for h in range(A.shape[0]):
        unit = vi[UNIT, h]
        value = vn[row, unit] if unit >= 0 else _row_dot(A, h, vn, row)
        slack = vc[TOL, h] + ROUNDING * vc[NORM, h] * size
        # Outside: NaN or inf in A dq (inf - inf), and an allowance that overflowed (|A_h| |dq| > 1e322).
        if not (abs(value) < np.inf and slack < np.inf and b_min[h] - slack <= value <= b_max[h] + slack):
            inside = False
        violation = max(violation, b_min[h] - value, value - b_max[h])
    return inside, violation


# The report of _solve_into: ints[:HEADER] (then the active rows, in the order they entered) and floats.
STATUS, ITERATIONS, TASK_RANK, COUNT, FAULT, FAULT_ARGUMENT, FAULT_INDEX = range(7)
HEADER = 7
SCALE, MAX_VIOLATION, TASK_RESIDUAL = range(3)
FLOATS = 3

_i8, _f8 = nb.int64, nb.float64
_w1 = nb.types.Array(nb.float64, 1, "C")
_wi = nb.types.Array(nb.int64, 1, "C")


@nb.njit([nb.void(*ARRAYS, _f8, _f8, _f8, _w1, _wi, _w1)], cache=True, nogil=True, error_model="numpy")
def _solve_into(J, xdot, A, b_min, b_max, bound_tol, rank_tol, dependence_tol, dq, ints, floats):
    """SNS solve into the caller's buffers; see :func:`sns_pin.solve` for the outputs' meaning.

    Writes ``dq`` (n), ``ints`` (``HEADER + c``: the report, indexed by
    STATUS ... FAULT_INDEX, then the active rows) and ``floats`` (FLOATS: SCALE,
    MAX_VIOLATION, TASK_RESIDUAL). When ``ints[FAULT]`` is nonzero (a
    :func:`value_fault` code) nothing else is meaningful.
    """
    m, n = J.shape
    c = A.shape[0]
    fault, fault_argument, fault_index = value_fault(J, xdot, A, b_min, b_max)
    ints[FAULT], ints[FAULT_ARGUMENT], ints[FAULT_INDEX] = fault, fault_argument, fault_index
    if fault:
        return

    Zt = np.eye(n)  # rows first..n-1: orthonormal basis of null(A_S)
    M = J.copy()  # columns first..n-1: J Z
    G = np.empty((m, n))  # factors of M^T (QR or SVD), first k columns
    V = np.empty((m, m))
    R_inv = np.empty((m, m))
    vm = np.empty((TASK + 1, m))
    vn = np.zeros((DQ + 1, n))
    vc = np.zeros((EXCESS + 1, c))
    vi = np.zeros((UNIT + 1, c), dtype=np.int64)
    for i in range(m):
        vm[TASK, i] = xdot[i]
    frobenius = math.sqrt(_squares(J.ravel()))
    for h in range(c):
        vi[FREE, h] = 1
    _rows_into(A, vi, vc)
    sigma_max = -1.0  # computed only when a pass needs the SVD
    first = 0  # number of saturated rows
    task_rank = m
    singular = False
    best_scale = -1.0  # no candidate yet (E9)
    best_count = 0
    iterations = 0
    scale = 0.0
    solved = False
    while True:  # E1: repeat while a free row is violated; E13: rows enter once
        iterations += 1
        k = n - first
        if iterations > 1 and k < task_rank:
            break  # E12: rank(J Z) <= k, fewer free directions than task rows
        _columns_into(M, first, G)
        certified = k >= m and _qr_certified(G, k, R_inv, vm, rank_tol * frobenius)
        threshold = 0.0
        rank = m
        if not certified:
            if sigma_max < 0.0:
                sigma_max = _largest_singular_value(J)
            threshold = rank_tol * sigma_max
            _columns_into(M, first, G)
            jacobi_svd(G, k, V, vm)
            rank = 0
            for j in range(m):
                if vm[SIGMA, j] > threshold:
                    rank += 1
        if iterations == 1:
            task_rank = rank
            if rank < m:  # E12: the achievable part of xdot, in range(J) = span of V's columns
                for i in range(m):
                    vm[TASK, i] = 0.0
                for j in range(m):
                    if vm[SIGMA, j] > threshold:
                        weight = 0.0
                        for i in range(m):
                            weight += V[i, j] * xdot[i]
                        for i in range(m):
                            vm[TASK, i] += weight * V[i, j]
                outside = size = 0.0
                for i in range(m):
                    outside += (xdot[i] - vm[TASK, i]) ** 2
                    size += xdot[i] ** 2
                singular = math.sqrt(outside) > rank_tol * max(math.sqrt(size), 1e-300)
        elif rank < task_rank:  # E12: the saturated rows took a task direction
            break

        # d_task = (J Z)^# xdot and d_null = dq_N - (J Z)^# J dq_N, through the same factors
        for i in range(m):
            value = 0.0
            for j in range(n):
                value += J[i, j] * vn[DQ_NULL, j]
            vm[RHS, i] = value
        _apply_pinv(vm, G, k, R_inv, V, threshold, certified, vn)
        _in_basis(Zt, first, vn)
        _row_values(A, vi, vn, vc)
        if iterations == 1:  # E17: one tolerance per row, from |J^# xdot|
            speed = _length(vn, Y, k)
            for h in range(c):
                magnitude = 0.0
                if np.isfinite(b_min[h]):
                    magnitude = abs(b_min[h])
                if np.isfinite(b_max[h]):
                    magnitude = max(magnitude, abs(b_max[h]))
                tol = bound_tol * magnitude if magnitude > 0.0 else bound_tol * vc[NORM, h] * speed
                vc[TOL, h] = tol if tol < np.inf else 0.0  # no size to go by (0 inf, or beyond 1e308): exact
                vc[LOWER, h] = b_min[h] - vc[TOL, h] / 2
                vc[UPPER, h] = b_max[h] + vc[TOL, h] / 2

        # Scale intervals of the free rows (E4-E8); saturated rows hold for every s.
        lowest, highest = 0.0, 1.0
        smallest = np.inf  # smallest hi of a violated row
        for h in range(c):
            if not vi[FREE, h]:
                continue
            a, b = vc[ALPHA, h], vc[BETA, h]
            lower, upper = vc[LOWER, h], vc[UPPER, h]
            if a != 0.0:
                to_lower, to_upper = (lower - b) / a, (upper - b) / a
                lo, hi = (to_lower, to_upper) if a > 0.0 else (to_upper, to_lower)
            elif lower <= b <= upper:
                lo, hi = 0.0, 1.0
            else:
                lo, hi = np.inf, -np.inf
            lo, hi = max(lo, 0.0), min(hi, 1.0)
            if lo > hi:
                lo, hi = np.inf, -np.inf
            lowest, highest = max(lowest, lo), min(highest, hi)
            vc[HI, h] = hi
            if hi < 1.0:  # violated at scale 1
                smallest = min(smallest, hi)
        # Most critical (E8): smallest hi, then the largest excess per unit norm,
        # then the lowest index, with the reference's tie tolerance TIE.
        critical, largest = -1, -np.inf
        for h in range(c):
            if vi[FREE, h] and vc[HI, h] < 1.0 and vc[HI, h] <= smallest + TIE:
                at_one = vc[ALPHA, h] + vc[BETA, h]
                excess = max(at_one - vc[UPPER, h], vc[LOWER, h] - at_one) / max(vc[NORM, h], 1e-300)
                vc[EXCESS, h] = excess
                largest = max(largest, excess)
                critical = h
        if critical >= 0:
            for h in range(c):
                tied = vi[FREE, h] and vc[HI, h] < 1.0 and vc[HI, h] <= smallest + TIE
                if tied and vc[EXCESS, h] >= largest - TIE * max(abs(largest), 1.0):
                    critical = h
                    break
        if critical < 0:
            for i in range(n):
                vn[DQ, i] = vn[D_TASK, i] + vn[D_NULL, i]
            scale = 1.0
            solved = True
            break
        if highest >= lowest:  # E6: a scale keeps every row inside
            noise = NOISE * _length(vn, D_TASK, n)  # times |A_h|: alpha_h below it is rounding (E5)
            exact = 1.0  # the largest s <= 1 reaching no exact bound (E17)
            for h in range(c):
                a = vc[ALPHA, h]
                if vi[FREE, h] and abs(a) > noise * vc[NORM, h]:
                    bound = b_max[h] if a > 0.0 else b_min[h]
                    exact = min(exact, (bound - vc[BETA, h]) / a)
            candidate = max(exact, lowest) + 0.0  # no -0.0
            if candidate > best_scale + TIE:  # equal scales: the first candidate stays
                for i in range(n):  # vn[DQ] is scratch until the loop ends
                    vn[DQ, i] = candidate * vn[D_TASK, i] + vn[D_NULL, i]
                if _inside(A, vi, vn, DQ, b_min, b_max, vc)[0]:  # E10: only a candidate that holds every row
                    best_scale = candidate
                    for i in range(n):
                        vn[BEST_DQ, i] = vn[DQ, i]
                    for j in range(first):
                        vi[BEST_ACTIVE, j] = vi[ACTIVE, j]
                    best_count = first

        h = critical
        unit = vi[UNIT, h]
        for j in range(k):  # y = Z^T A_h
            if unit >= 0:
                value = Zt[first + j, unit]
            else:
                value = 0.0
                for i in range(n):
                    value += Zt[first + j, i] * A[h, i]
            vn[Y, j] = value
        size = _length(vn, Y, k)
        if size <= dependence_tol * vc[NORM, h]:
            break  # E11: row h is fixed by the saturated rows, a conflict
        at_one = vc[ALPHA, h] + vc[BETA, h]  # E2, E14: the bound row h crosses
        if at_one > vc[UPPER, h]:
            value = b_max[h]
        elif at_one < vc[LOWER, h]:
            value = b_min[h]
        elif vc[ALPHA, h] > 0.0 or (vc[ALPHA, h] == 0.0 and vc[BETA, h] > 0.0):
            value = b_max[h]
        else:
            value = b_min[h]
        _saturate_basis(Zt, M, first, vn, size)
        # dq_N + t z with z = Zt[first]: the minimum-norm velocity holding row h at its bound too
        if unit >= 0:
            along = Zt[first, unit]
        else:
            along = 0.0
            for i in range(n):
                along += A[h, i] * Zt[first, i]
        start = vn[DQ_NULL, unit] if unit >= 0 else _row_dot(A, h, vn, DQ_NULL)
        step = (value - start) / along
        for i in range(n):
            vn[DQ_NULL, i] += step * Zt[first, i]
        vi[ACTIVE, first] = h
        vi[FREE, h] = 0
        first += 1

    count = first
    if not solved:
        count = best_count
        scale = max(best_scale, 0.0)
        for i in range(n):
            vn[DQ, i] = vn[BEST_DQ, i] if best_scale >= 0.0 else 0.0
        for j in range(count):
            vi[ACTIVE, j] = vi[BEST_ACTIVE, j]
    inside, max_violation = _inside(A, vi, vn, DQ, b_min, b_max, vc)
    if not inside:  # E10, E17: never return a broken bound
        for i in range(n):
            vn[DQ, i] = 0.0
        scale = 0.0
        count = 0
        inside, max_violation = _inside(A, vi, vn, DQ, b_min, b_max, vc)
    if not inside:
        status = INFEASIBLE
    elif singular:
        status = SINGULAR
        scale = 0.0
    else:
        status = OK if scale >= 1.0 else SCALED
    residual = 0.0
    for i in range(m):
        value = -scale * xdot[i]
        for j in range(n):
            value += J[i, j] * vn[DQ, j]
        residual += value * value
    for i in range(n):
        dq[i] = vn[DQ, i]
    for j in range(count):
        ints[HEADER + j] = vi[ACTIVE, j]
    ints[STATUS], ints[ITERATIONS], ints[TASK_RANK], ints[COUNT] = status, iterations, task_rank, count
    floats[SCALE], floats[MAX_VIOLATION], floats[TASK_RESIDUAL] = scale, max_violation, math.sqrt(residual)


_p8, _pi = nb.types.CPointer(nb.float64), nb.types.CPointer(nb.int64)


ENTRY_SIGNATURE = nb.void(_p8, _p8, _p8, _p8, _p8, _i8, _i8, _i8, _f8, _f8, _f8, _p8, _pi, _p8)


@nb.cfunc(ENTRY_SIGNATURE, cache=True, error_model="numpy")
def solve_entry(J, xdot, A, b_min, b_max, m, n, c, bound_tol, rank_tol, dependence_tol, dq, ints, floats):
    """:func:`_solve_into` for C callers (``sns_pin.solver._entry``): data pointers and sizes, no Python objects.

    ``J`` (m, n) and ``A`` (c, n) are C-contiguous; ``ints`` holds ``HEADER + c``.
    """
    _solve_into(
        nb.carray(J, (m, n)),
        nb.carray(xdot, m),
        nb.carray(A, (c, n)),
        nb.carray(b_min, c),
        nb.carray(b_max, c),
        bound_tol,
        rank_tol,
        dependence_tol,
        nb.carray(dq, n),
        nb.carray(ints, HEADER + c),
        nb.carray(floats, FLOATS),
    )


# Compiled once, for C-contiguous float64 arrays (writable ones convert): any
# other argument is a TypeError, which sns_pin.solve answers by converting it.
# The output array comes back read-only, as SNSResult.dq is.
RESULT = nb.types.Tuple((_ro1, _f8, _i8, _i8, _i8, _f8, _f8, _i8, _i8, _i8))
SIGNATURE = RESULT(*ARRAYS, _f8, _f8, _f8)


@nb.njit([SIGNATURE], cache=True, nogil=True, error_model="numpy")
def solve_kernel(J, xdot, A, b_min, b_max, bound_tol, rank_tol, dependence_tol):
    """SNS solve through numba's dispatcher (what :func:`sns_pin.solve` uses without the C entry).

    Returns:
        ``(out, scale, status, iterations, task_rank, max_violation,
        task_residual, fault, fault_argument, fault_index)``: ``out`` holds
        ``dq`` (n) followed by the active rows in the order they entered; the
        last three are :func:`value_fault`'s, and when
        ``fault`` is nonzero nothing else is meaningful.
    """
    n = J.shape[1]
    dq = np.empty(n)
    ints = np.zeros(HEADER + A.shape[0], dtype=np.int64)
    floats = np.zeros(FLOATS)
    _solve_into(J, xdot, A, b_min, b_max, bound_tol, rank_tol, dependence_tol, dq, ints, floats)
    if ints[FAULT]:
        return np.zeros(0), 0.0, INFEASIBLE, 0, 0, 0.0, 0.0, ints[FAULT], ints[FAULT_ARGUMENT], ints[FAULT_INDEX]
    count = ints[COUNT]
    out = np.empty(n + count)  # dq, then the active rows (as floats: one array to box, not two)
    for i in range(n):
        out[i] = dq[i]
    for j in range(count):
        out[n + j] = ints[HEADER + j]
    report = ints[STATUS], ints[ITERATIONS], ints[TASK_RANK], floats[MAX_VIOLATION], floats[TASK_RESIDUAL]
    return (out, floats[SCALE], *report, 0, 0, 0)
