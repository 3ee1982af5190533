"""The SNS solver's entry point: arguments in, :class:`SNSResult` out.

The loop runs in the compiled :mod:`sns_pin.solver.kernel`; its answers are
those of the numpy :mod:`sns_pin.solver.reference`, which states the algorithm.
Plain arguments (aligned C-contiguous float64 arrays of matching shapes) go
through the C entry ``sns_pin.solver._entry`` when it was built at install;
everything else, and every call without it, through numba's dispatcher:
same kernel, same answers.
"""

from __future__ import annotations

from sns_pin.solver.inputs import coerced, raise_fault
from sns_pin.solver.kernel import FLOATS, HEADER, solve_entry, solve_kernel
from sns_pin.solver.result import DEFAULT_OPTIONS, SNSOptions, SNSResult, SNSStatus

_STATUS = tuple(SNSStatus)  # indexed by the kernel's status codes
_new = tuple.__new__  # builds the SNSResult without its keyword handling

try:
    from sns_pin.solver import _entry
except ImportError:  # built without a C compiler: numba's dispatcher only
    _entry = None
else:
    _entry.bind(solve_entry.address, SNSResult, _STATUS, HEADER, FLOATS)
#: Whether :func:`solve` has the C entry (``False``: the extension was not built at install).
C_ENTRY = _entry is not None
_c_solve = _entry.solve if C_ENTRY else None


def solve(
    J,
    xdot,
    A,
    b_min,
    b_max,
    *,
    options: SNSOptions = DEFAULT_OPTIONS,
) -> SNSResult:
    r"""Joint velocity that tracks ``xdot`` as far as the bounds ``A dq`` allow.

    Solves ``J dq = s xdot``, ``b_min <= A dq <= b_max``, ``0 <= s <= 1`` with
    the SNS loop (Algorithms 1-2 of the paper with ERRATA E1-E17): rows of
    ``A`` are saturated one at a time, most critical first, and ``s`` is the
    largest scale the loop finds.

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
    if _c_solve is not None:
        result = _c_solve(J, xdot, A, b_min, b_max, options.bound_tol, options.rank_tol, options.dependence_tol)
        if result is not None:
            return result
    return _through_numba(J, xdot, A, b_min, b_max, options)


def _through_numba(J, xdot, A, b_min, b_max, options: SNSOptions) -> SNSResult:
    """:func:`solve` through numba's dispatcher: converts or rejects what the C entry does not take."""
    try:  # C-contiguous float64 arrays go straight in
        out = solve_kernel(J, xdot, A, b_min, b_max, options.bound_tol, options.rank_tol, options.dependence_tol)
    except (TypeError, ValueError):  # anything else (lists, ints, views...) is converted or rejected first
        J, xdot, A, b_min, b_max = coerced(J, xdot, A, b_min, b_max)
        out = solve_kernel(J, xdot, A, b_min, b_max, options.bound_tol, options.rank_tol, options.dependence_tol)
    dq, scale, status, iterations, rank, violation, residual, fault, argument, index = out
    if fault:
        raise_fault((fault, argument, index), coerced(J, xdot, A, b_min, b_max))
    n = J.shape[1]
    active = ()
    if len(dq) > n:  # the active rows follow dq
        active = tuple(map(int, dq[n:].tolist()))
        dq = dq[:n]
    return _new(SNSResult, (dq, scale, _STATUS[status], active, iterations, rank, violation, residual))
